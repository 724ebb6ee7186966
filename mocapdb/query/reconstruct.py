"""The limbs' equations (seed §III.D); the trunk's and head's, eqs (1)–(2), are in
:mod:`.tilt`. Every equation of the seed lives under its name:

* :func:`integrate_paper` — eqs (3)–(5): ``w' = w A / Freq``, ``R = I + [w']×`` (first
  order), ``A ← A R``; :func:`integrate_exact` — the exponential map
  ``q ← q ⊗ exp(ω̄ Δt)`` with the mean rate of consecutive samples, renormalised,
  evaluated for all segments at once from running products.
* forearms: the matched ground segment's first-frame forearm rotation, then the wrist
  gyro integrated over the underwater segment; beyond the seed, :func:`tilt_to_gravity`
  tilts that start to the wrist accelerometer's gravity at the glide;
* upper arms and hands: the matched ground segment, time-warped onto the underwater
  segment (:func:`warp_linear` in phase, or :func:`warp_dtw` on the gyro); beyond the
  seed, :func:`upper_arm_on_elbow` turns the upper arm onto the reconstructed forearm;
* legs: thigh and foot angles about the hinge axis (:func:`hinge_angle`,
  :func:`hinge_rotation`) from the matched ground segment; the calf from the matched
  initial angle plus the integrated ankle gyro about the hinge axis (minus the trunk's
  own rate about it); beyond the seed, free three-degree-of-freedom legs (the arms'
  chain, in :mod:`.limbs`);
* blending: each segment's result runs on past its end; a cross-fade (slerp) over
  ``blend`` seconds after each boundary (:func:`stitch`) removes the jumps the seed names
  as future work.

Rotations are global bone rotations in the swim frame (:mod:`mocapdb.core.rotations`).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..core.body import PARTS
from ..core.rotations import (
    quat_apply,
    quat_between,
    quat_conj,
    quat_cumprod,
    quat_exp,
    quat_identity,
    quat_mean,
    quat_mul,
    quat_normalize,
    quat_slerp,
    quat_twist_angle,
    vec_dot,
    vec_norm,
)
from ..core.skeleton import BONES, HINGE_AXIS, UP
from ..io.spill import release

__all__ = [
    "PartResult",
    "Spans",
    "Track",
    "Tracks",
    "assemble",
    "fill_saturated",
    "hinge_angle",
    "hinge_rotation",
    "integrate_exact",
    "integrate_paper",
    "sample_frames",
    "saturated",
    "segment_orientation",
    "stitch",
    "tilt_to_gravity",
    "upper_arm_on_elbow",
    "warp_dtw",
    "warp_linear",
    "weighted_ground",
]

Array = NDArray[np.float64]


#: Samples a time-chunked step handles at once.
CHUNK = 1 << 15


def tilt_to_gravity(q0: Array, up_bone: Array) -> Array:
    """The rotation (4,) nearest ``q0`` (bone → swim frame) under which the swim frame's up
    (+Y) reads ``up_bone`` (a unit vector in the bone frame, from a still accelerometer):
    ``q0 ⊗ C`` with ``C`` the shortest rotation taking ``up_bone`` onto ``q0``'s own
    reading of up. Tilt (two degrees of freedom) comes from gravity; heading stays q0's."""
    predicted = quat_apply(quat_conj(q0), UP)
    return quat_normalize(quat_mul(q0, quat_between(np.asarray(up_bone, dtype=np.float64), predicted)))


def upper_arm_on_elbow(
    upper: Array, fore: Array, match_upper: Array, match_fore: Array, rest: Array
) -> Array:
    """Upper-arm rotations (N, 4) turned, each by its shortest rotation, so that the angle
    between upper arm and forearm directions is the match's elbow angle while the upper
    arm stays as near its copied direction as that allows (the chain then agrees with the
    reconstructed ``fore``). ``rest`` (3,) is both bones' direction in the rest pose."""
    u = quat_apply(upper, rest)
    f = quat_apply(fore, rest)
    cos_elbow = np.clip(vec_dot(quat_apply(match_upper, rest), quat_apply(match_fore, rest)), -1, 1)
    sin_elbow = np.sqrt(1.0 - cos_elbow**2)
    side = u - vec_dot(u, f, keepdims=True) * f
    norm = vec_norm(side, keepdims=True)
    ok = norm[:, 0] > 1e-6
    w = np.where(ok[:, None], side / np.where(norm > 1e-6, norm, 1.0), 0.0)
    target = cos_elbow[:, None] * f + sin_elbow[:, None] * w
    turn = quat_between(u, np.where(ok[:, None], target, u))
    return quat_normalize(quat_mul(turn, upper))


# ------------------------------------------------------------------------ integration


def integrate_exact(gyro: Array, rate: float) -> Array:
    """Running orientation products (N, 4): ``Q[0] = I``, ``Q[j] = Q[j−1] ⊗ exp(ω̄ Δt)``
    with ω̄ the mean body rate of samples j−1 and j. The orientation of a segment that
    starts at sample i with rotation q0 is ``q0 ⊗ Q[i]* ⊗ Q[j]`` (also for j < i)."""
    w = np.asarray(gyro, dtype=np.float64)
    q = np.empty((w.shape[0], 4))
    q[0] = (1.0, 0.0, 0.0, 0.0)
    for a in range(0, w.shape[0] - 1, CHUNK):  # in chunks, each carried on from the last
        b = min(a + CHUNK, w.shape[0] - 1)
        run = quat_cumprod(quat_exp(0.5 * (w[a + 1 : b + 1] + w[a:b]) / rate))
        q[a + 1 : b + 1] = run if a == 0 else quat_normalize(quat_mul(q[a], run))
    return q


def segment_orientation(products: Array, start: int, q0: Array, samples: NDArray[np.int64]) -> Array:
    """Orientation (len(samples), 4) of a segment from running ``products``: rotation
    ``q0`` at sample ``start``."""
    rel = quat_mul(quat_conj(products[start]), products[samples])
    return quat_normalize(quat_mul(q0, rel))


def integrate_paper(gyro: Array, rate: float, a0: Array) -> Array:
    """Eqs (3)–(5) from rotation matrix ``a0`` (3, 3) over gyro samples (N, 3): returns
    the matrices A_1..A_N (N, 3, 3), first order and not re-orthonormalised, as the seed.

    Column-vector form of the seed's row-vector equations: with ``A`` taking forearm
    vectors into the swim frame, ``w' = A ω / Freq`` (eq 3), ``R = I + [w']×`` (eq 4 is
    its transpose for row vectors) and ``A ← R A`` (eq 5, ``A_{i+1} = A_i R_i`` for rows).
    """
    w = np.asarray(gyro, dtype=np.float64) / rate
    out = np.empty((w.shape[0], 3, 3))
    a = [list(map(float, row)) for row in np.asarray(a0, dtype=np.float64)]
    for i in range(w.shape[0]):  # sequential by definition; plain floats, measured
        out[i] = a
        x, y, z = w[i]
        # w' = A w (eq 3)
        px = a[0][0] * x + a[0][1] * y + a[0][2] * z
        py = a[1][0] * x + a[1][1] * y + a[1][2] * z
        pz = a[2][0] * x + a[2][1] * y + a[2][2] * z
        # A ← (I + [w']×) A (eqs 4–5)
        a = [
            [a[0][k] - pz * a[1][k] + py * a[2][k] for k in range(3)],
            [a[1][k] + pz * a[0][k] - px * a[2][k] for k in range(3)],
            [a[2][k] - py * a[0][k] + px * a[1][k] for k in range(3)],
        ]
    return out


# ---------------------------------------------------------------------- time warping


def warp_linear(t_query: Array, t0: float, t1: float, f0: float, f1: float) -> Array:
    """Fractional ground frames for query times: linear in phase, extrapolated."""
    return f0 + (np.asarray(t_query) - t0) / (t1 - t0) * (f1 - f0)


def dtw_path(a: Array, b: Array) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
    """Dynamic-time-warping path between sequences ``a`` (n, d) and ``b`` (m, d).

    Row by row, each row's recurrence ``D[i, j] = c + min(D[i−1, j], D[i−1, j−1], D[i, j−1])``
    is solved with a running minimum (vectorised over j)."""
    cost = np.linalg.norm(a[:, None, :] - b[None, :, :], axis=-1)
    n, m = cost.shape
    d = np.full((n, m), np.inf)
    d[0] = np.cumsum(cost[0])
    for i in range(1, n):
        up = d[i - 1]
        diag = np.concatenate([[np.inf], d[i - 1, :-1]])
        best = np.minimum(up, diag)
        s = np.cumsum(cost[i])
        # D[i, j] = min over k ≤ j of (best[k] + s[j] − s[k−1])
        d[i] = s + np.minimum.accumulate(best - np.concatenate([[0.0], s[:-1]]))
    i, j = n - 1, m - 1
    path = [(i, j)]
    while i > 0 or j > 0:
        options = []
        if i > 0 and j > 0:
            options.append((d[i - 1, j - 1], i - 1, j - 1))
        if i > 0:
            options.append((d[i - 1, j], i - 1, j))
        if j > 0:
            options.append((d[i, j - 1], i, j - 1))
        _, i, j = min(options)
        path.append((i, j))
    p = np.array(path[::-1])
    return p[:, 0], p[:, 1]


def warp_dtw(
    query_gyro: Array,
    ground_gyro: Array,
    t_query: Array,
    t0: float,
    t1: float,
    f0: float,
    f1: float,
    n: int = 48,
) -> Array:
    """Fractional ground frames for query times from a DTW of the two segments' gyro
    (resampled to ``n`` points); linear outside the segment."""

    def resample(g: Array) -> Array:
        src = np.linspace(0, 1, g.shape[0])
        dst = np.linspace(0, 1, n)
        return np.stack([np.interp(dst, src, g[:, k]) for k in range(3)], axis=1)

    qi, gi = dtw_path(resample(query_gyro), resample(ground_gyro))
    phase_q = qi / (n - 1)
    phase_g = gi / (n - 1)
    # a monotone map: average the ground phase over repeated query phases
    uq, inv = np.unique(phase_q, return_inverse=True)
    ug = np.bincount(inv, weights=phase_g) / np.bincount(inv)
    ug = np.maximum.accumulate(ug)
    phase = (np.asarray(t_query) - t0) / (t1 - t0)
    inside = (phase >= 0) & (phase <= 1)
    mapped = np.where(inside, np.interp(phase, uq, ug), phase)
    return f0 + mapped * (f1 - f0)


def wrap_frames(f: Array, f0: ArrayLike, f1: ArrayLike, count: ArrayLike) -> Array:
    """Fractional clip frames ``f`` with those outside the clip (below 0 or past
    ``count − 1``) carried round the matched cycle ``[f0, f1)`` instead: a track that
    runs past its clip's ends repeats the cycle it matched, never holds a frame."""
    f = np.asarray(f, dtype=np.float64)
    f0, f1, count = (np.broadcast_to(np.asarray(x, dtype=np.float64), f.shape) for x in (f0, f1, count))
    out = (f < 0) | (f > count - 1)
    if not out.any():
        return f
    length = np.maximum(f1 - f0, 1.0)
    f = f.copy()
    f[out] = f0[out] + np.mod(f[out] - f0[out], length[out])
    return f


def sample_frames(frames: Array, f: Array, first: ArrayLike = 0, count: ArrayLike | None = None) -> Array:
    """Rotations (len(f), B, 4) at fractional frame numbers ``f`` (clamped), by slerp.

    ``frames`` (F, B, 4) is one clip, or several clips one after another: then ``first``
    and ``count`` (per element of ``f``) say where its clip starts in ``frames`` and how
    many frames it has, and ``f`` counts from that clip's first frame."""
    count = frames.shape[0] if count is None else np.asarray(count)
    f = np.clip(np.asarray(f, dtype=np.float64), 0, count - 1)
    lo = np.floor(f).astype(np.int64)
    hi = np.minimum(lo + 1, count - 1)
    frac = (f - lo)[:, None]
    lo, hi = lo + first, hi + first
    return quat_slerp(frames[lo], frames[hi], np.broadcast_to(frac, frames[lo].shape[:-1]))


def hinge_rotation(angle: Array) -> Array:
    """Quaternions (N, 4) rotating by ``angle`` (rad) about the hinge axis."""
    return quat_exp(np.asarray(angle)[:, None] * HINGE_AXIS)


def hinge_angle(q_parent: Array, q_child: Array) -> Array:
    """Angle (rad) of ``q_child`` relative to ``q_parent`` about the hinge axis."""
    return quat_twist_angle(quat_mul(quat_conj(q_parent), q_child), HINGE_AXIS)


def smoothstep(x: Array) -> Array:
    """3x² − 2x³ on [0, 1]."""
    x = np.clip(x, 0.0, 1.0)
    return x * x * (3 - 2 * x)


@dataclass
class Track:
    """Per-segment rotations of a body part's three bones over samples ``[a, b)``."""

    a: int
    b: int
    start: int
    rotations: Array  # (b − a, 3, 4) rotations, or (b − a, 3) hinge angles
    distance: float
    segment_id: str


@dataclass(frozen=True)
class Spans:
    """Where the tracks of a part's segments run, many segments at once: segment k's
    track covers recording samples ``[a[k], b[k])`` and its segment starts at
    ``start[k]`` (increasing). Tracks are evaluated at the samples ``at`` (sorted; None:
    every sample). Concatenated, the tracks' rows are ``[offset[k], offset[k + 1])``;
    per row, ``owner`` is its segment and ``sample`` its recording sample."""

    a: NDArray[np.int64]
    b: NDArray[np.int64]
    start: NDArray[np.int64]
    at: NDArray[np.int64] | None = None

    def _index(self, sample: ArrayLike) -> NDArray[np.int64]:
        """Position of recording samples among ``at`` (samples that are in it)."""
        return np.asarray(sample) if self.at is None else np.searchsorted(self.at, sample)

    @cached_property
    def first(self) -> NDArray[np.int64]:
        return self._index(self.a)

    @cached_property
    def offset(self) -> NDArray[np.int64]:
        return np.concatenate([[0], np.cumsum(self._index(self.b) - self.first)]).astype(np.int64)

    @cached_property
    def owner(self) -> NDArray[np.int64]:
        return np.repeat(np.arange(self.a.size), np.diff(self.offset))

    @cached_property
    def sample(self) -> NDArray[np.int64]:
        i = np.arange(self.offset[-1]) - self.offset[self.owner] + self.first[self.owner]
        return i if self.at is None else self.at[i]

    def row(self, sample: ArrayLike, k: ArrayLike) -> NDArray[np.int64]:
        """Rows of recording ``sample`` (among ``at``) in the tracks of segments ``k``."""
        return self.offset[k] + self._index(sample) - self.first[k]

    @property
    def dense(self) -> Spans:
        """The same tracks at every sample."""
        return Spans(self.a, self.b, self.start)


@dataclass
class Tracks:
    """Every segment's track of a part, concatenated as ``spans`` says: ``values`` (M, 3,
    4) rotations or (M, 3) hinge angles; per segment the best match's distance."""

    spans: Spans
    values: Array
    distance: Array

    @classmethod
    def of(cls, tracks: list[Track]) -> Tracks:
        """The same tracks, concatenated."""
        spans = Spans(
            *(np.array([getattr(t, k) for t in tracks], dtype=np.int64) for k in ("a", "b", "start"))
        )
        return cls(
            spans, np.concatenate([t.rotations for t in tracks]), np.array([t.distance for t in tracks])
        )


def stitch(
    tracks: Tracks | list[Track], n: int, rate: float, blend: float, samples: ArrayLike | None = None
) -> tuple[Array, Array, Array]:
    """Combine segment tracks (rotations (m, 3, 4) or hinge angles (m, 3)) into one array
    over the recording's n samples (or over ``samples``, where the tracks were evaluated),
    the owning segment per sample and its match distance; cross-fade (slerp, or linear
    for angles) for ``blend`` seconds after each boundary. Segment k owns the samples from
    its start to the next one's (the first from 0, the last to n)."""
    if not isinstance(tracks, Tracks):
        tracks = Tracks.of(tracks)
    sp, values = tracks.spans, tracks.values
    i = np.arange(n) if samples is None else np.asarray(samples, dtype=np.int64)
    owner = np.searchsorted(sp.start[1:], i, side="right")
    out = values[sp.row(i, owner)]
    width = int(round(blend * rate))
    if width > 1 and sp.a.size > 1:
        # the fade after boundary k: [start k, start k + width), within both tracks
        k = owner[owner > 0]
        hi = np.minimum.reduce([sp.start[k] + width, sp.b[k - 1], sp.b[k]])
        fading = np.flatnonzero(owner > 0)[i[owner > 0] < hi]
        k, at = owner[fading], i[fading]
        ramp = smoothstep((at - sp.start[k] + 1) / width)
        a, b = values[sp.row(at, k - 1)], values[sp.row(at, k)]
        if values.shape[-1] == 4:  # rotations: slerp
            out[fading] = quat_slerp(a, b, ramp[:, None])
        else:  # hinge angles: linear
            out[fading] = a + (b - a) * ramp[:, None]
    return out, owner.astype(np.int64), tracks.distance[owner]


@dataclass
class PartResult:
    """How one body part was reconstructed."""

    rotations: Array  # (n, 3, 4)
    owner: NDArray[np.int64]
    distance: Array
    source: str
    segment_ids: list[str] = field(default_factory=list)
    notes: tuple[str, ...] = ()  #: warnings about the part's input (e.g. saturation)


def neutral_part(trunk: Array, bones: tuple[str, ...]) -> Array:
    """The rest pose relative to the trunk for a part's bones: (n, 3, 4)."""
    return np.repeat(trunk[:, None, :], len(bones), axis=1)


def bone_tracks(trunk: Array, head: Array, parts: dict[str, PartResult]) -> dict[int, Array]:
    """Each driven bone's rotations (n, 4) by bone index, from the trunk, head and each
    part's three bones (views: nothing is copied)."""
    tracks = {BONES.index("trunk"): trunk, BONES.index("head"): head}
    for part, res in parts.items():
        for k, b in enumerate(PARTS[part].bone_indices):
            tracks[b] = res.rotations[:, k]
    return tracks


def assemble(trunk: Array, head: Array, parts: dict[str, PartResult]) -> Array:
    """Global rotations (n, 14, 4) from the trunk, head and each part's three bones."""
    n = trunk.shape[0]
    q = quat_identity((n, len(BONES)))
    for b, track in bone_tracks(trunk, head, parts).items():
        q[:, b] = track
    return q


def weighted_ground(tracks_per_match: list[Array], weights: Array) -> Array:
    """The k best matches' rotations (each (m, B, 4)) blended with ``weights`` (k,)."""
    if len(tracks_per_match) == 1:
        return tracks_per_match[0]
    return quat_mean(np.stack(tracks_per_match), weights, axis=0)


def _abs_max(g: Array, rows: slice) -> Array:
    """Per axis, the largest magnitude of ``g[rows]``, its pages released after if spilled."""
    top = np.abs(g[rows]).max(axis=0)
    release(g)
    return top


def saturated(gyro: Array) -> NDArray[np.bool_]:
    """Per axis (N, 3): samples of a sensor-frame gyro (N, 3) pinned at that axis's
    largest magnitude (its range limit), on axes pinned at least three times."""
    g = np.asarray(gyro, dtype=np.float64)
    blocks = [slice(a, a + CHUNK) for a in range(0, g.shape[0], CHUNK)]  # no (N, 3) temporaries
    top = np.max([_abs_max(g, b) for b in blocks], axis=0) if blocks else np.zeros(3)
    pinned = np.empty(g.shape, dtype=bool)
    for b in blocks:
        pinned[b] = (np.abs(g[b]) >= 0.995 * top) & (top > 0)
        release(g)  # a spilled gyro's pages a block at a time (:func:`~mocapdb.io.spill.rows_of`)
    pinned[:, pinned.sum(axis=0) < 3] = False
    return pinned


def fill_saturated(
    gyro: Array,
    pinned: NDArray[np.bool_],
    t: Array,
    t0: ArrayLike,
    t1: ArrayLike,
    ground: Array,
    ground_duration: ArrayLike,
    first: ArrayLike = 0,
    count: ArrayLike | None = None,
) -> Array:
    """A sensor-frame ``gyro`` (n, 3) whose pinned samples (n, 3) are replaced, axis by
    axis, by the larger of the range limit and the matched ground segment's unclipped
    rate ``ground`` (m, 3, same sensor frame) time-warped linearly onto [t0, t1] and
    rescaled by the ratio of durations, keeping the measured sign. Samples outside the
    segment stay as measured.

    Several segments at once: ``t0``, ``t1`` and ``ground_duration`` per sample, and
    ``ground`` the ground segments one after another, each sample's starting at
    ``first`` with ``count`` rows."""
    out = np.array(gyro, dtype=np.float64, copy=True)
    t0, t1 = np.asarray(t0, dtype=np.float64), np.asarray(t1, dtype=np.float64)
    phase = (np.asarray(t) - t0) / (t1 - t0)
    inside = (phase >= 0) & (phase <= 1)
    count = ground.shape[0] if count is None else np.asarray(count)
    use = pinned & (inside & (count >= 2))[:, None]  # a ground segment of < 2 rows holds no gyro
    if not use.any():
        return out
    pos = np.clip(phase, 0, 1) * (count - 1) + first
    src = np.arange(ground.shape[0])
    scale = np.broadcast_to(np.asarray(ground_duration) / (t1 - t0), phase.shape)
    pos = np.broadcast_to(pos, phase.shape)
    for k in range(3):
        rows = use[:, k]
        if rows.any():
            g = np.interp(pos[rows], src, ground[:, k]) * scale[rows]
            out[rows, k] = np.sign(out[rows, k]) * np.maximum(np.abs(out[rows, k]), np.abs(g))
    return out
