"""The limbs: one reconstructor per part kind (:data:`RECONSTRUCTORS`), each taking a
:class:`PartInput` (the recording, the reconstructed trunk, the part's segments, its
matches and the library's arrays they point at) to a :class:`~.reconstruct.PartResult`.

* arms (and ``legs="free"``): a free chain, :func:`reconstruct_chain` — the forearm from
  the wrist gyro integrated from the matched start pose (eqs 3–5, hybrid) or the match
  (action capture); upper arm and hand from the time-warped matches;
* legs: :func:`reconstruct_leg` — thigh and foot on the hinge axis from the matches, the
  calf from the matched initial angle plus the integrated ankle gyro.

The equations are in :mod:`.reconstruct`; nothing here reads a library: the matches'
rotations and gyro come in :class:`~.match.GroundArrays`.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field, replace
from functools import cached_property

import numpy as np
from numpy.typing import NDArray

from ..core.body import TILT_SENSORS, BodyPart
from ..core.rotations import (
    matrix_to_quat,
    quat_apply,
    quat_conj,
    quat_mean,
    quat_mul,
    quat_to_matrix,
    vec_norm,
)
from ..core.skeleton import BONE_INDEX, GRAVITY, HINGE_AXIS, REST_DIRECTIONS
from ..io.calibration import Calibration
from ..io.recording import Recording
from ..signals.parts import PartSegments
from . import reconstruct as R
from .match import GroundArrays, Match, match_weights
from .options import ReconstructOptions

Array = np.ndarray


@dataclass(frozen=True, eq=False)
class PartInput:
    """What a part's reconstructor reads.

    Attributes:
        ground: the library's arrays the matches point at (rotations, gyro).
        rec: the recording.
        gyro: every sensor's bias-corrected gyro in its bone frame (:class:`BoneGyro`).
        trunk: the reconstructed trunk (N, 4), swim frame.
        opts: the options.
        part: the body part.
        cut: its segments in the recording.
        matches: per segment, its best library matches (best first).
        at: the recording samples the part is wanted at (sorted; None: every sample).
        block: the segments ``[lo, hi)`` this input covers (None: all); the
            reconstructors run over blocks of :data:`BLOCK_SEGMENTS` (:func:`blockwise`).
        hinge_cache: matched clip id → its hinge angles (:meth:`hinge_angles`), shared by
            the part's blocks.
        saturation: per sample and axis, whether the part's gyro is pinned at its range
            (:func:`~.reconstruct.saturated`), when found on more than ``rec`` (a window of
            a longer recording); None: found on ``rec``.
    """

    ground: GroundArrays
    rec: Recording
    gyro: BoneGyro
    trunk: Array
    opts: ReconstructOptions
    part: BodyPart
    cut: PartSegments
    matches: list[list[Match]]
    at: NDArray[np.int64] | None = None
    block: tuple[int, int] | None = None
    hinge_cache: dict = field(default_factory=dict)
    saturation: NDArray[np.bool_] | None = None

    @property
    def segments(self) -> tuple:
        """The segments of this input's block."""
        lo, hi = self.block or (0, len(self.cut.segments))
        return self.cut.segments[lo:hi]

    @property
    def sensor_gyro(self) -> Array:
        """The part's sensor's gyro (N, 3), bias-corrected, bone frame, rad/s."""
        return self.gyro(self.part.sensor)

    @cached_property
    def spans(self) -> R.Spans:
        """Samples that each segment's track covers (evaluated at ``at``): from its start
        (the first from the recording's) to the next segment's start plus the blend
        width (the last to the recording's end)."""
        n = self.rec.n_samples
        width = int(round(self.opts.blend * self.rec.rate))
        start = np.array([s.start for s in self.cut.segments], dtype=np.int64)
        a = np.concatenate([[0], start[1:]])
        b = np.minimum(np.append(start[1:] + width, n), n)
        lo, hi = self.block or (0, start.size)
        return R.Spans(a[lo:hi], b[lo:hi], start[lo:hi], self.at)

    @cached_property
    def anchors(self) -> NDArray[np.int64]:
        """Per segment of the block, the sample its match's initial poses belong to
        (:attr:`~mocapdb.signals.segment.Segment.anchor`: its start, or the end of a
        partial cycle the recording's start cuts into)."""
        return np.array([s.anchor for s in self.segments], dtype=np.int64)

    @cached_property
    def ranked(self) -> tuple[list[list[Match]], Array]:
        """The ``opts.k`` best matches by rank: per rank, one match per segment (a
        segment with fewer repeats its best, weighted 0), and their inverse-distance
        weights (ranks, segments)."""
        lo, hi = self.block or (0, len(self.matches))
        best = [row[: self.opts.k] for row in self.matches[lo:hi]]
        ranks = max(len(row) for row in best)
        weights = np.zeros((ranks, len(best)))
        for k, row in enumerate(best):
            weights[: len(row), k] = match_weights([m.distance for m in row])
        return [[row[j] if j < len(row) else row[0] for row in best] for j in range(ranks)], weights

    def hinge_angles(self, clip_id: str) -> Array:
        """Hinge angles (F, 3) of a matched clip's leg (this part), rad, unwrapped: thigh
        and calf relative to the trunk, foot relative to the calf (kept in
        :attr:`hinge_cache`, shared by every block of the part)."""
        if clip_id not in self.hinge_cache:
            q = self.ground.rotations[clip_id]
            th, ca, ft = self.part.bone_indices
            tr = BONE_INDEX["trunk"]
            angles = np.stack(
                [
                    R.hinge_angle(q[:, tr], q[:, th]),
                    R.hinge_angle(q[:, tr], q[:, ca]),
                    R.hinge_angle(q[:, ca], q[:, ft]),
                ],
                axis=1,
            )
            self.hinge_cache[clip_id] = np.unwrap(angles, axis=0)
        return self.hinge_cache[clip_id]

    def warped_frames(self, ms: list[Match], spans: R.Spans | None = None) -> Array:
        """Fractional frames, per track row (of ``spans``, default :attr:`spans`), of each
        segment's match ``ms[k]`` (its clip counted from the clip's first frame): linear in
        phase, or by DTW of the two segments' gyro."""
        sp = self.spans if spans is None else spans
        t = self.rec.t[sp.sample]
        per = np.array(
            [(m.start_frame, m.stop_frame, self.ground.rotations[m.clip_id].shape[0]) for m in ms],
            dtype=np.float64,
        )[sp.owner]
        return R.wrap_frames(self._warp(ms, sp, t), per[:, 0], per[:, 1], per[:, 2])

    def _warp(self, ms: list[Match], sp: R.Spans, t: Array) -> Array:
        """:meth:`warped_frames` before frames outside the clip are carried round."""
        if self.opts.warp == "dtw":
            parts = []
            for k, m in enumerate(ms):
                q, rows = m.query, slice(sp.offset[k], sp.offset[k + 1])
                ground_gyro = self.ground.gyro[m.segment_id]
                if len(ground_gyro) >= 2 and not q.partial:  # grown segments hold no gyro
                    g = self.gyro(self.part.sensor, slice(q.start, q.stop))
                    f = R.warp_dtw(g, ground_gyro, t[rows], q.t0, q.t1, m.start_frame, m.stop_frame)
                else:
                    f = R.warp_linear(t[rows], q.t0, q.t1, m.start_frame, m.stop_frame)
                parts.append(f)
            return np.concatenate(parts)
        per = np.array([(m.query.t0, m.query.t1, m.start_frame, m.stop_frame) for m in ms], dtype=np.float64)
        t0, t1, f0, f1 = per[sp.owner].T
        return R.warp_linear(t, t0, t1, f0, f1)


def _bank(tables: dict[str, Array], clips: list[str]) -> tuple[Array, Array, Array]:
    """Per-clip tables (each (F, ...)) one after another, and each of ``clips``' first row
    in it and row count: what :func:`~.reconstruct.sample_frames` reads several clips
    from."""
    names = list(dict.fromkeys(clips))
    sizes = np.array([tables[c].shape[0] for c in names], dtype=np.int64)
    firsts = np.concatenate([[0], np.cumsum(sizes)[:-1]])
    at = {c: i for i, c in enumerate(names)}
    which = np.array([at[c] for c in clips])
    return np.concatenate([tables[c] for c in names]), firsts[which], sizes[which]


def _forearms(inp: PartInput, sat: Array | None) -> Array:
    """The hybrid forearm, per track row: each segment's matches' initial forearm (their
    inverse-distance mean), then the wrist gyro integrated (eqs 3–5) from the segment's
    start, forwards and backwards over its track."""
    opts, rec, sp = inp.opts, inp.rec, inp.spans
    ranks, weights = inp.ranked
    inits = np.array([[m.init_rotation for m in ms] for ms in ranks])  # (ranks, segments, 4)
    if opts.init_frame == "trunk":
        # the match's forearm relative to its own trunk, on the swimmer's trunk
        trunks = np.array([[m.init_trunk for m in ms] for ms in ranks])
        inits = quat_mul(inp.trunk[inp.anchors], quat_mul(quat_conj(trunks), inits))
    q0 = quat_mean(inits, weights) if len(ranks) > 1 else inits[0]
    if opts.forearm_start != "match":
        up, still = _still_up(inp, inp.anchors)
        if opts.forearm_start == "auto":  # the match's own where it is likely right
            still &= ~trusted(ranks[0])
        q0[still] = R.tilt_to_gravity(q0[still], up[still])
    every = sp.dense  # the gyro is integrated over every sample
    g = inp.gyro(inp.part.sensor, every.sample)
    if opts.fill_saturated and sat is not None:
        g = _filled(inp, every, g, sat, ranks[0])
    products = R.integrate_exact(g, rec.rate)  # across tracks too: only relative products are read
    segment = np.arange(sp.a.size)
    at = every.row(sp.sample, sp.owner)
    fore = R.segment_orientation(products, every.row(inp.anchors, segment)[sp.owner], q0[sp.owner], at)
    if opts.integrator == "paper":  # eqs (3)–(5) from each start on, sequential by definition
        for k in segment:
            r0, r1 = every.row(inp.anchors[k], k), every.offset[k + 1]
            rows_k = np.flatnonzero((sp.owner == k) & (at >= r0))
            mats = R.integrate_paper(g[r0:r1], rec.rate, quat_to_matrix(q0[k]))
            fore[rows_k] = matrix_to_quat(mats[at[rows_k] - r0])
    return fore


def _filled(inp: PartInput, sp: R.Spans, g: Array, sat: Array, best: list[Match]) -> Array:
    """Track rows' gyro ``g`` (bone frame, rows as ``sp``) with the saturated samples of
    each segment filled from its best match's gyro, in the sensor frame axis by axis
    (segments with nothing saturated, or whose match holds no gyro, are left as they are)."""
    rec = inp.rec
    pinned = sat[sp.sample]
    ground = [inp.ground.gyro[m.segment_id] for m in best]
    wants = np.array([len(gg) >= 2 for gg in ground]) & (
        np.add.reduceat(pinned.any(axis=1), sp.offset[:-1]) > 0
    )
    if not wants.any():
        return g
    use = wants[sp.owner]
    mount = rec.mount(inp.part.sensor)
    bank, first, count = _bank(
        {m.segment_id: gg for m, gg in zip(best, ground, strict=True)}, [m.segment_id for m in best]
    )
    per = np.array([(m.query.t0, m.query.t1, m.duration) for m in best])[sp.owner[use]]
    raw = quat_apply(mount, g[use])
    filled = R.fill_saturated(
        raw,
        pinned[use],
        rec.t[sp.sample[use]],
        per[:, 0],
        per[:, 1],
        quat_apply(mount, bank),
        per[:, 2],
        first[sp.owner[use]],
        count[sp.owner[use]],
    )
    g = g.copy()
    g[use] = quat_apply(quat_conj(mount), filled)
    return g


#: Half-width of the window around a segment's start whose wrist accelerometer gives the
#: forearm's tilt (s), and how far its mean magnitude may be from g (fraction of g).
STILL_WINDOW, STILL_TOLERANCE = 0.04, 0.1


#: ``auto`` options take a segment's match as it is where its confidence is at least this
#: (more likely right than not), and correct it from the swimmer's sensors elsewhere.
TRUST = 0.5


def trusted(best: list[Match]) -> NDArray[np.bool_]:
    """Per segment, whether its best match is more likely right than not (confidence at
    least :data:`TRUST`; unknown confidence is not trust)."""
    c = np.array([m.confidence for m in best], dtype=np.float64)
    return np.nan_to_num(c, nan=0.0) >= TRUST


def _still_up(inp: PartInput, starts: Array) -> tuple[Array, Array]:
    """Up (unit, bone frame) read by the part's accelerometer around each of samples
    ``starts`` (the glide, when the wrist is nearly still), and whether it is near 1 g
    there (where not, up is meaningless)."""
    rec = inp.rec
    half = max(int(round(STILL_WINDOW * rec.rate)), 1)
    window = starts[:, None] + np.arange(-half, half + 1)
    inside = (window >= 0) & (window < rec.n_samples)
    acc = rec.sensor(inp.part.sensor)[0][np.clip(window, 0, rec.n_samples - 1)]
    mean = (acc * inside[..., None]).sum(axis=1) / inside.sum(axis=1)[:, None]
    mean = quat_apply(quat_conj(rec.mount(inp.part.sensor)), mean)
    norm = vec_norm(mean)
    still = np.abs(norm - GRAVITY) <= STILL_TOLERANCE * GRAVITY
    return mean / np.where(norm > 0, norm, 1.0)[:, None], still


def _ground_rotations(inp: PartInput, bones: list[int]) -> Array:
    """The matches' rotations of ``bones`` (M, len(bones), 4) per track row, time-warped
    onto the segments and blended with the match weights."""
    ranks, weights = inp.ranked
    clips = [m.clip_id for ms in ranks for m in ms]
    tables = {c: inp.ground.rotations[c][:, bones] for c in dict.fromkeys(clips)}
    bank, first, count = _bank(tables, clips)
    n_seg, owner = len(ranks[0]), inp.spans.owner
    per_rank = [
        R.sample_frames(bank, inp.warped_frames(ms), first[j * n_seg + owner], count[j * n_seg + owner])
        for j, ms in enumerate(ranks)
    ]
    return R.weighted_ground(per_rank, weights[:, owner])


#: Segments rebuilt at a time: the transient arrays grow with a block, not the recording.
BLOCK_SEGMENTS = 64


def blockwise(inp: PartInput, tracks_of: Callable[[PartInput], R.Tracks]) -> tuple[Array, Array, Array]:
    """A part's values at ``inp.at`` (every sample if None), the owning segment and its
    match distance per sample: ``tracks_of`` run on blocks of :data:`BLOCK_SEGMENTS`
    segments (each with the segment before it, whose track fades into its first) and
    stitched (:func:`~.reconstruct.stitch`) into one array."""
    rec, segs = inp.rec, inp.cut.segments
    at = np.arange(rec.n_samples) if inp.at is None else inp.at
    out, owner, dist = None, np.empty(at.size, dtype=np.int64), np.empty(at.size)
    for k0 in range(0, len(segs), BLOCK_SEGMENTS):
        k1 = min(k0 + BLOCK_SEGMENTS, len(segs))
        lead = max(k0 - 1, 0)
        lo = 0 if k0 == 0 else int(np.searchsorted(at, segs[k0].start))  # the block's own samples
        hi = at.size if k1 == len(segs) else int(np.searchsorted(at, segs[k1].start))
        tracks = tracks_of(replace(inp, block=(lead, k1)))
        v, o, d = R.stitch(tracks, rec.n_samples, rec.rate, inp.opts.blend, at[lo:hi])
        if out is None:
            out = np.empty((at.size, *v.shape[1:]))
        out[lo:hi], owner[lo:hi], dist[lo:hi] = v, o + lead, d
    return out, owner, dist


def reconstruct_chain(inp: PartInput) -> R.PartResult:
    """The three bones of a part as a free chain — an arm (upper arm, forearm, hand), or a
    leg with ``legs="free"`` (thigh, calf, foot): the middle bone, which carries the
    sensor, from its gyro integrated from the matched start pose (hybrid) or from the
    match (action capture); the first bone and the last from the time-warped matches
    (relative to the trunk and to the middle bone, with ``arm_frame="trunk"``)."""
    opts = inp.opts
    own = inp.saturation is None
    sat = R.saturated(inp.rec.sensor(inp.part.sensor)[1]) if own else inp.saturation
    notes = [saturation_note(inp.part.sensor, sat, opts)] if own and sat.any() else []
    rot, owner, dist = blockwise(inp, lambda block: _chain_tracks(block, sat if sat.any() else None))
    source = f"{opts.method} from {opts.policy[inp.part.name]}"
    return R.PartResult(rot, owner, dist, source, [row[0].segment_id for row in inp.matches], tuple(notes))


def _chain_tracks(inp: PartInput, sat: Array | None) -> R.Tracks:
    """The chain's three bones (upper, middle, last) over the tracks of ``inp``'s block."""
    opts, sp = inp.opts, inp.spans
    ua, fa, hd = inp.part.bone_indices
    g = _ground_rotations(inp, [ua, fa, hd, BONE_INDEX["trunk"]])
    g_ua, g_fa, g_hd, g_tr = g[:, 0], g[:, 1], g[:, 2], g[:, 3]
    fore = _forearms(inp, sat) if opts.method == "hybrid" else g_fa
    if opts.arm_frame == "global":
        upper, hand = g_ua, g_hd
    else:
        upper = quat_mul(inp.trunk[sp.sample], quat_mul(quat_conj(g_tr), g_ua))
        hand = quat_mul(fore, quat_mul(quat_conj(g_fa), g_hd))
    best = inp.ranked[0][0]
    if opts.upper_arm != "copy" and opts.method == "hybrid":
        elbow = R.upper_arm_on_elbow(upper, fore, g_ua, g_fa, REST_DIRECTIONS[ua])
        if opts.upper_arm == "auto":  # the match's own where it is likely right
            upper = np.where(trusted(best)[sp.owner][:, None], upper, elbow)
        else:
            upper = elbow
    values = np.stack([upper, fore, hand], axis=1)
    return R.Tracks(sp, values, np.array([m.distance for m in best]))


def saturation_note(sensor: str, sat: NDArray[np.bool_], opts: ReconstructOptions) -> str:
    """The warning for a chain whose ``sensor``'s gyro is pinned at ``sat`` (samples, axes)."""
    fill = opts.fill_saturated and opts.method == "hybrid"
    return f"{sensor}: {100 * sat.any(axis=1).mean():.1f}% of samples saturated" + (
        "; filled from the matched segments" if fill else ""
    )


#: The seed's arms are free chains.
reconstruct_arm = reconstruct_chain


def reconstruct_leg(inp: PartInput) -> R.PartResult:
    """Thigh, calf and foot of a leg part on the hinge axis (the seed): thigh and foot from
    the time-warped matches; the calf (hybrid) from the matches' initial angle plus the
    ankle gyro integrated about the hinge axis (minus the trunk's own rate about it). With
    ``kick_scale="gyro"`` the matched thigh and foot swing is scaled to the swimmer's own
    kick (the ratio of the ankle's hinge rates, query over match). With ``legs="free"``,
    the leg is a free chain (:func:`reconstruct_chain`)."""
    if inp.opts.legs == "free":  # started relative to the trunk, as the hinge legs are
        return reconstruct_chain(replace(inp, opts=replace(inp.opts, init_frame="trunk")))
    opts, rec = inp.opts, inp.rec
    rate_h = inp.sensor_gyro @ HINGE_AXIS
    if TILT_SENSORS["trunk"] in rec.sensors:  # the calf angle is relative to the trunk
        rate_h = rate_h - inp.gyro(TILT_SENSORS["trunk"]) @ HINGE_AXIS
    cum = np.concatenate([[0.0], np.cumsum(0.5 * (rate_h[1:] + rate_h[:-1]) / rec.rate)])
    angles, owner, dist = blockwise(inp, lambda block: _leg_tracks(block, cum))
    at = np.arange(rec.n_samples) if inp.at is None else inp.at
    legs = np.empty((at.size, 3, 4))  # thigh, calf, foot; a block of rows at a time
    for a in range(0, at.size, R.CHUNK):
        rows = slice(a, a + R.CHUNK)
        trunk = inp.trunk[at[rows]]
        legs[rows, 0] = quat_mul(trunk, R.hinge_rotation(angles[rows, 0]))
        legs[rows, 1] = quat_mul(trunk, R.hinge_rotation(angles[rows, 1]))
        legs[rows, 2] = quat_mul(legs[rows, 1], R.hinge_rotation(angles[rows, 2]))
    source = f"{opts.method} from {opts.policy[inp.part.name]}"
    ids = [row[0].segment_id for row in inp.matches]
    return R.PartResult(legs, owner, dist, source, ids)


def _leg_tracks(inp: PartInput, cum: Array) -> R.Tracks:
    """Hinge angles (thigh, calf, foot) over the tracks of ``inp``'s block; ``cum`` is
    the integrated hinge rate (rad) at every sample. The angles are found at every
    sample of the tracks (the segment means below are over all of them), then kept at
    the tracks' rows."""
    opts, sp = inp.opts, inp.spans
    every = sp.dense
    ranks, weights = inp.ranked
    owner, n_seg = every.owner, sp.a.size
    # hinge angles (thigh, calf to the trunk; foot to the calf) of the matches, warped
    angles = sum(weights[j, owner, None] * _ground_angles(inp, ms, every) for j, ms in enumerate(ranks))
    stop = np.array([s.stop for s in inp.segments])
    inside = (every.sample >= sp.start[owner]) & (every.sample < stop[owner])
    counts = np.bincount(owner[inside], minlength=n_seg)

    def segment_mean(x: Array) -> Array:  # per segment, over its own samples
        return np.bincount(owner[inside], weights=x[inside], minlength=n_seg) / counts

    if opts.kick_scale == "gyro":
        ratio = np.array([_kick_ratio(inp, seg, m) for seg, m in zip(inp.segments, ranks[0], strict=True)])
        scaled = ~np.isnan(ratio[owner])
        for col in (0, 2):  # thigh and foot swing about their mean over the segment
            mean = segment_mean(angles[:, col])[owner]
            angles[scaled, col] = (mean + ratio[owner] * (angles[:, col] - mean))[scaled]
    if opts.method == "hybrid":
        init = [
            R.hinge_angle(np.array([m.init_trunk for m in ms]), np.array([m.init_rotation for m in ms]))
            for ms in ranks
        ]
        calf = np.sum(weights * np.array(init), axis=0)[owner] + cum[every.sample] - cum[inp.anchors[owner]]
        if opts.calf_offset == "mean":
            # the offset that best fits the whole matched segment, not just its first frame
            calf = calf + segment_mean(angles[:, 1] - calf)[owner]
        angles[:, 1] = calf
    values = angles[every.row(sp.sample, sp.owner)]
    return R.Tracks(sp, values, np.array([m.distance for m in ranks[0]]))


#: The largest factor by which a matched kick is scaled up to the swimmer's.
MAX_KICK_RATIO = 1.5


def _kick_ratio(inp: PartInput, seg, m: Match) -> float:
    """RMS hinge rate of the swimmer's ankle over the segment over that of the matched
    ground segment (NaN when the match holds no gyro)."""
    ground = inp.ground.gyro[m.segment_id]
    if len(ground) < 2:
        return float("nan")
    mine = float(np.sqrt(np.mean((inp.gyro(inp.part.sensor, slice(seg.start, seg.stop)) @ HINGE_AXIS) ** 2)))
    theirs = float(np.sqrt(np.mean((ground @ HINGE_AXIS) ** 2)))
    return float(np.clip(mine / theirs, 0.0, MAX_KICK_RATIO)) if theirs > 1e-9 else float("nan")


def _ground_angles(inp: PartInput, ms: list[Match], spans: R.Spans) -> Array:
    """Hinge angles (M, 3) per row of ``spans`` of each segment's match ``ms[k]``'s leg —
    thigh and calf to the trunk, foot to the calf — time-warped onto the segment (linear
    in angle)."""
    clips = [m.clip_id for m in ms]
    tables = {c: inp.hinge_angles(c) for c in dict.fromkeys(clips)}
    bank, first, count = _bank(tables, clips)
    owner = spans.owner
    f = np.clip(inp.warped_frames(ms, spans), 0, count[owner] - 1) + first[owner]
    frames = np.arange(bank.shape[0])
    return np.stack([np.interp(f, frames, bank[:, k]) for k in range(3)], axis=1)


def reads_ground_gyro(rec: Recording, opts: ReconstructOptions, part: BodyPart) -> bool:
    """Whether reconstructing ``part`` of ``rec`` with ``opts`` reads its matches' stored
    gyro: to time-warp them by DTW, to fill a saturated wrist gyro (hybrid chains), or to
    scale a hinge leg's kick to the ankle's; the query layer prefetches it only then."""
    if opts.warp == "dtw":
        return True
    if part.kind == "arm" or opts.legs == "free":  # a chain
        saturated = bool(R.saturated(rec.sensor(part.sensor)[1]).any())
        rec.release()
        return opts.method == "hybrid" and opts.fill_saturated and saturated
    return opts.kick_scale == "gyro"


#: Part kind → reconstructor (:class:`PartInput` → :class:`~.reconstruct.PartResult`).
RECONSTRUCTORS: dict[str, Callable[[PartInput], R.PartResult]] = {
    "arm": reconstruct_arm,
    "leg": reconstruct_leg,
}


@dataclass(frozen=True, eq=False)
class BoneGyro:
    """Every sensor's gyro with the calibrated bias removed, turned into its bone's frame
    (the frame every computation below works in), rad/s: ``gyro(sensor, rows)`` gives
    (len(rows), 3), computed when asked for rather than held for all sensors at once."""

    rec: Recording
    cal: Calibration

    def __call__(self, sensor: str, rows: slice | NDArray[np.int64] = slice(None)) -> Array:
        i = self.rec.sensors.index(sensor)
        return self.rec.bone_gyro(sensor, self.rec.gyro[rows, i] - np.asarray(self.cal.gyro_bias[sensor]))
