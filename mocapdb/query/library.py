"""The Python API: ``Library(path, version=...)``, ``lib.query(rec)``, ``lib.reconstruct(rec)``.

>>> lib = Library("demo-out/library")                      # doctest: +SKIP
>>> rec = read_recording("demo-out/swim/S04.imu.parquet")  # doctest: +SKIP
>>> res = lib.reconstruct(rec, method="hybrid")            # doctest: +SKIP
>>> res.to_bvh("swim.bvh"); res.report["stroke_rate_cpm"]  # doctest: +SKIP
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from dataclasses import dataclass, field, replace
from functools import cached_property
from itertools import pairwise
from pathlib import Path

import numpy as np
import pyarrow as pa

from .._atomic import atomic_write
from ..errors import InputError
from ..imu import BRUNNER_LABELS, Calibration, Recording, calibrate
from ..index import PartIndex, load_index
from ..rotations import quat_apply, quat_conj, quat_mul, quat_slerp
from ..skeleton import BODY_PARTS, BONE_INDEX, BONES, HINGE_AXIS, Motion, Skeleton
from ..store import Store, list_column
from . import reconstruct as R
from .match import (
    Match,
    PartSegments,
    as_matches,
    check_policy,
    query_features,
    segment_recording,
)

__all__ = ["Library", "ReconstructOptions", "Reconstruction", "SegmentRows"]

METHODS = ("hybrid", "action-capture")
TRUNK_METHODS = ("paper", "tilt", "fusion")
INTEGRATORS = ("paper", "exact")
WARPS = ("linear", "dtw")
ARM_FRAMES = ("global", "trunk")


@dataclass(frozen=True)
class ReconstructOptions:
    """How to reconstruct (validated).

    Attributes:
        method: ``hybrid`` (the seed's method) or ``action-capture`` (Fig. 10(b): every
            limb bone copied from the time-aligned match, no gyro integration).
        trunk: ``paper`` (eqs 1–2), ``tilt`` (full range) or ``fusion`` (gyro + acc).
        integrator: ``exact`` (exponential map) or ``paper`` (eqs 3–5).
        warp: ``linear`` phase or ``dtw`` on the gyro.
        arm_frame: ``global`` copies upper-arm and hand rotations as the seed does;
            ``trunk`` copies the upper arm relative to the trunk and the hand relative
            to the forearm.
        k: number of best matches blended (inverse-distance weights).
        blend: cross-fade after each boundary, seconds (0: the seed's raw result).
        policy: body part → library condition (default arms standing, legs lying).
        fps: output frame rate (None: the recording's).
        height: height of the output skeleton, m.
        fill_saturated: fill saturated wrist-gyro samples from the matched ground
            segment's unclipped gyro before integrating (hybrid only).
        calf_offset: the integrated calf angle starts from the match's ``initial``
            angle (the seed), or is offset to fit the match's ``mean`` over the segment.
        init_frame: the forearm's initial rotation as the match has it in the swim frame
            (``global``, the seed), or relative to the match's trunk and put on the
            swimmer's reconstructed trunk (``trunk``).
    """

    method: str = "hybrid"
    trunk: str = "fusion"
    integrator: str = "exact"
    warp: str = "linear"
    arm_frame: str = "trunk"
    k: int = 1
    blend: float = 0.15
    policy: dict = field(default_factory=dict)
    fps: float | None = 100.0
    height: float = 1.75
    fill_saturated: bool = True
    calf_offset: str = "mean"
    init_frame: str = "global"

    def __post_init__(self) -> None:
        for name, allowed in (
            ("method", METHODS),
            ("trunk", TRUNK_METHODS),
            ("integrator", INTEGRATORS),
            ("warp", WARPS),
            ("arm_frame", ARM_FRAMES),
            ("calf_offset", ("initial", "mean")),
            ("init_frame", ("global", "trunk")),
        ):
            if getattr(self, name) not in allowed:
                raise InputError(f"{name} must be one of {', '.join(allowed)}, got {getattr(self, name)!r}")
        if not 1 <= self.k <= 20:
            raise InputError(f"k must be 1–20, got {self.k}")
        if not 0 <= self.blend <= 1.0:
            raise InputError(f"blend must be 0–1 s, got {self.blend}")
        if self.fps is not None and not 1 <= self.fps <= 1000:
            raise InputError(f"fps must be 1–1000, got {self.fps}")
        if not 0.5 <= self.height <= 2.8:
            raise InputError(f"height must be 0.5–2.8 m, got {self.height}")
        object.__setattr__(self, "policy", check_policy(self.policy))

    def to_json(self) -> dict:
        """A JSON-serialisable dict."""
        return {
            "method": self.method,
            "trunk": self.trunk,
            "integrator": self.integrator,
            "warp": self.warp,
            "arm_frame": self.arm_frame,
            "k": self.k,
            "blend_s": self.blend,
            "policy": self.policy,
            "fps": self.fps,
            "height_m": self.height,
            "fill_saturated": self.fill_saturated,
            "calf_offset": self.calf_offset,
            "init_frame": self.init_frame,
        }


@dataclass(frozen=True, eq=False)
class Reconstruction:
    """A reconstructed swim: global rotations in the swim frame, provenance, report.

    ``owner[part]`` is, per frame, the index of the recording segment that drove the
    part (−1 where none), ``distance[part]`` its match distance, ``segment_ids[part]``
    the matched library segment of each recording segment.
    """

    t: np.ndarray
    rotations: np.ndarray
    skeleton: Skeleton
    owner: dict[str, np.ndarray]
    distance: dict[str, np.ndarray]
    segment_ids: dict[str, list[str]]
    report: dict

    @cached_property
    def motion(self) -> Motion:
        """The reconstruction as a :class:`~mocapdb.skeleton.Motion` (root fixed)."""
        fps = 1.0 / float(np.median(np.diff(self.t))) if self.t.size > 1 else 1.0
        return Motion(
            self.t, self.rotations, self.skeleton, np.zeros((self.t.size, 3)), fps, "reconstruction"
        )

    def to_bvh(self, path: str | Path) -> Path:
        """Write the canonical-skeleton BVH (opens in Blender)."""
        from ..bvh import write_bvh

        return write_bvh(self.motion, path)

    def to_parquet(self, path: str | Path) -> Path:
        """Write the reconstruction contract: ``t``, per bone ``qw..qz`` and joint
        positions ``p0x..p1z`` (m, root at the origin), per part ``segment_id`` and
        ``distance``."""
        import pyarrow.parquet as pq

        path = Path(path)
        cols: dict[str, object] = {"t": self.t}
        pos = self.motion.positions
        for b, bone in enumerate(BONES):
            for k, c in enumerate("wxyz"):
                cols[f"{bone}.q{c}"] = self.rotations[:, b, k]
            for j, end in enumerate(("p0", "p1")):
                for k, c in enumerate("xyz"):
                    cols[f"{bone}.{end}{c}"] = pos[:, b, j, k]
        for part, owner in self.owner.items():
            ids = self.segment_ids.get(part, [])
            cols[f"{part}.segment_id"] = pa.array(
                [ids[o] if 0 <= o < len(ids) else None for o in owner], pa.string()
            )
            cols[f"{part}.distance"] = self.distance[part]
        table = pa.table(cols).replace_schema_metadata({b"mocapdb": json.dumps(self.report).encode()})
        return atomic_write(path, lambda tmp: pq.write_table(table, tmp))


class SegmentRows(Mapping):
    """Segment rows of one library version by segment id, each a dict of its columns.

    Rows of matched segments come from their index's row file (:meth:`add`: no read of the
    segments table); a segment's stored gyro ((m, 3) rad/s in the bone frame) is read only
    when asked for (:meth:`gyro`), for all rows still without it in one pass; any other
    row, with its features, on first access (:meth:`load`). A library of at most
    :attr:`EAGER` segments is read whole the first time. A million-segment library is
    opened at once and a query reads only its matches.
    """

    #: Up to this many segments, the first read takes every row (one read beats many).
    EAGER = 20_000

    def __init__(self, store: Store, version: int, dim: int):
        from deltalake import DeltaTable

        rec = store.resolve(version)
        self._dim = dim
        self._dataset = DeltaTable(
            store.path / "segments", version=rec.tables["segments"]
        ).to_pyarrow_dataset()
        self._rows: dict[str, dict] = {}

    @cached_property
    def _ids(self) -> frozenset[str]:
        return frozenset(self._dataset.to_table(columns=["segment_id"]).column("segment_id").to_pylist())

    def __len__(self) -> int:
        return len(self._ids)

    def __iter__(self):
        return iter(sorted(self._ids))

    def __contains__(self, sid: object) -> bool:
        return sid in self._rows or sid in self._ids

    def __getitem__(self, sid: str) -> dict:
        if sid not in self._rows:
            self.load([sid])
            if sid not in self._rows:
                raise KeyError(sid)
        return self._rows[sid]

    def values(self) -> list[dict]:  # type: ignore[override]
        """Every row, complete (reads them all)."""
        self.load(None)
        return [self._rows[s] for s in sorted(self._rows)]

    def add(self, rows: pa.Table) -> None:
        """Rows (:data:`~mocapdb.index.ROW_COLUMNS`) taken from an index's row file."""
        new = [i for i, sid in enumerate(rows.column("segment_id").to_pylist()) if sid not in self._rows]
        if new:
            self._store_rows(rows.take(pa.array(new, pa.int64())))

    def _store_rows(self, t: pa.Table) -> None:
        init = list_column(t, "init_rotation", 4)
        trunk = list_column(t, "init_trunk", 4)
        feats = list_column(t, "features", self._dim) if "features" in t.column_names else None
        gyro = t.column("gyro").to_pylist() if "gyro" in t.column_names else None
        heavy = {"init_rotation", "init_trunk", "features", "gyro"}
        for i, r in enumerate(t.select([c for c in t.column_names if c not in heavy]).to_pylist()):
            r["init_rotation"] = init[i]
            r["init_trunk"] = trunk[i]
            if feats is not None:
                r["features"] = feats[i]
            if gyro is not None:
                r["gyro"] = np.asarray(gyro[i] or [], dtype=np.float64).reshape(-1, 3)
            self._rows[r["segment_id"]] = r

    def load(self, ids) -> None:
        """Read the complete rows of ``ids`` (None: all) not yet read complete, in one pass."""
        import pyarrow.compute as pc

        if ids is not None and not self._rows and len(self) <= self.EAGER:
            ids = None
        if ids is None:
            self._store_rows(self._dataset.to_table())
            return
        todo = [s for s in ids if "features" not in self._rows.get(s, {})]
        if todo:
            self._store_rows(self._dataset.to_table(filter=pc.field("segment_id").isin(todo)))

    def gyro(self, sid: str) -> np.ndarray:
        """The stored gyro (m, 3) of segment ``sid``, rad/s in the bone frame (empty for
        a grown segment)."""
        import pyarrow.compute as pc

        row = self[sid]
        if "gyro" not in row:
            missing = [s for s, r in self._rows.items() if "gyro" not in r]
            t = self._dataset.to_table(
                columns=["segment_id", "gyro"], filter=pc.field("segment_id").isin(missing)
            )
            for s, g in zip(t.column("segment_id").to_pylist(), t.column("gyro").to_pylist(), strict=True):
                self._rows[s]["gyro"] = np.asarray(g or [], dtype=np.float64).reshape(-1, 3)
        return row["gyro"]


class Library:
    """A motion library opened for queries, pinned to one version (latest by default);
    ``mmap`` memory-maps the indexes instead of reading them into memory."""

    def __init__(self, path: str | Path, version: int | str | None = None, mmap: bool = False):
        self.store = Store.open(path)
        self.record = self.store.resolve(version)
        self.spec = self.store.spec
        self.mmap = mmap
        self._frames: dict[str, np.ndarray] = {}
        self._indexes: dict[tuple[str, str], PartIndex] = {}

    @property
    def version(self) -> int:
        """The pinned library version."""
        return self.record.version

    @cached_property
    def segments(self) -> SegmentRows:
        """The pinned version's segment rows by id (read lazily)."""
        return SegmentRows(self.store, self.version, self.spec.dim)

    def clip_rotations(self, clip_id: str) -> np.ndarray:
        """Global rotations (F, 14, 4) of a library clip, swim frame (aligned)."""
        if clip_id not in self._frames:
            import pyarrow.compute as pc
            from deltalake import DeltaTable

            dt = DeltaTable(self.store.path / "frames", version=self.record.tables["frames"])
            t = dt.to_pyarrow_dataset().to_table(
                columns=["frame", "rotations"], filter=pc.field("clip_id") == clip_id
            )
            t = t.sort_by("frame")
            self._frames[clip_id] = list_column(t, "rotations", 56).reshape(-1, len(BONES), 4)
        return self._frames[clip_id]

    def clip_hinge_angles(self, clip_id: str, part: str) -> np.ndarray:
        """Hinge angles (F, 3) of a library clip's leg, rad, unwrapped: thigh and calf
        relative to the trunk, foot relative to the calf."""
        key = f"{clip_id}:{part}"
        if key not in self._frames:
            q = self.clip_rotations(clip_id)
            th, ca, ft = (BONE_INDEX[b] for b in R.LEG_BONES[part])
            tr = BONE_INDEX["trunk"]
            angles = np.stack(
                [
                    R.hinge_angle(q[:, tr], q[:, th]),
                    R.hinge_angle(q[:, tr], q[:, ca]),
                    R.hinge_angle(q[:, ca], q[:, ft]),
                ],
                axis=1,
            )
            self._frames[key] = np.unwrap(angles, axis=0)
        return self._frames[key]

    def index(self, part: str, condition: str) -> PartIndex:
        """The faiss index of ``part`` from ``condition`` at this version."""
        key = (part, condition)
        if key not in self._indexes:
            self._indexes[key] = load_index(self.store, part, condition, self.version, mmap=self.mmap)
        return self._indexes[key]

    # ---------------------------------------------------------------------- matching
    def match(
        self, rec: Recording, segments: dict[str, PartSegments], k: int = 5, policy: dict | None = None
    ) -> dict[str, list[list[Match]]]:
        """Top-``k`` library matches of every recording segment, per part."""
        policy = check_policy(policy or {})
        out = {}
        for part, ps in segments.items():
            if not ps.segments:
                out[part] = []
                continue
            index = self.index(part, policy[part])
            feats = query_features(rec, ps.segments, BODY_PARTS[part][0], self.spec)
            d, p = index.search(feats, k)
            self.segments.add(index.rows.take(pa.array(np.unique(p[p >= 0]))))
            out[part] = as_matches(part, ps.segments, d, p, index, self.segments)
        return out

    def query(
        self, rec: Recording, part: str | None = None, k: int = 5, policy: dict | None = None
    ) -> dict[str, list[list[Match]]]:
        """Segment ``rec`` and return the top-``k`` matches per segment for ``part`` (or
        every part that has a sensor)."""
        if part is not None and part not in BODY_PARTS:
            raise InputError(f"unknown part {part!r}; parts are {', '.join(BODY_PARTS)}")
        if part is not None and BODY_PARTS[part][0] not in rec.sensors:
            raise InputError(f"the recording has no {BODY_PARTS[part][0]} sensor for {part}")
        segs = segment_recording(rec, None if part is None else (part,))
        return self.match(rec, segs, k, policy)

    # ---------------------------------------------------------------- reconstruction
    def reconstruct(
        self, rec: Recording, options: ReconstructOptions | None = None, **kwargs
    ) -> Reconstruction:
        """Reconstruct the whole body from ``rec`` (see :mod:`mocapdb.query.reconstruct`)."""
        opts = replace(options, **kwargs) if options else ReconstructOptions(**kwargs)
        return _reconstruct(self, rec, opts)


def _bias_corrected(rec: Recording, cal: Calibration) -> np.ndarray:
    """Gyro (N, S, 3) with the calibrated bias removed, turned into each sensor's bone
    frame (the frame every computation below works in)."""
    bias = np.array([cal.gyro_bias[s] for s in rec.sensors])
    raw = rec.gyro - bias[None]
    return np.stack([rec.bone_gyro(s, raw[:, i]) for i, s in enumerate(rec.sensors)], axis=1)


def _trunk_head(rec: Recording, gyro: np.ndarray, cal: Calibration, method: str, warnings: list[str]):
    out = {}
    for sensor in ("waist", "head"):
        if sensor not in rec.sensors:
            out[sensor] = None
            continue
        i = rec.sensors.index(sensor)
        m = rec.mount(sensor)  # accelerometer and neutral reading in the bone frame
        acc = quat_apply(quat_conj(m), rec.acc[:, i])
        g = quat_apply(quat_conj(m), np.asarray(cal.g[sensor]))
        if method == "paper":
            gamma, beta = R.roll_pitch_paper(acc, g)
        elif method == "tilt":
            gamma, beta = R.roll_pitch_full(acc, g)
        else:
            gamma, beta = R.tilt_fusion(acc, gyro[:, i], rec.rate, g)
        out[sensor] = (R.roll_pitch_rotation(gamma, beta), gamma, beta)
    n = rec.n_samples
    if out["waist"] is None:
        warnings.append("no waist sensor: trunk held prone (identity)")
        trunk, roll = np.tile([1.0, 0, 0, 0], (n, 1)), np.zeros(n)
    else:
        trunk, roll = out["waist"][0], out["waist"][1]
    if out["head"] is None:
        warnings.append("no head sensor: head follows the trunk")
        head = trunk
    else:
        head = out["head"][0]
    return trunk, head, roll


def _track_span(k: int, segs, n: int, width: int) -> tuple[int, int]:
    a = 0 if k == 0 else segs[k].start
    b = n if k == len(segs) - 1 else min(segs[k + 1].start + width, n)
    return a, b


def _ground(
    lib: Library,
    m: Match,
    samples: np.ndarray,
    rec: Recording,
    sensor_gyro: np.ndarray,
    opts,
    bones: list[int],
) -> np.ndarray:
    """Ground rotations (len(samples), len(bones), 4) of match ``m`` time-warped onto the
    query segment."""
    frames = lib.clip_rotations(m.clip_id)
    return R.sample_frames(frames[:, bones], _warped_frames(lib, m, samples, rec, sensor_gyro, opts))


def _warped_frames(lib, m: Match, samples, rec, sensor_gyro, opts) -> np.ndarray:
    """Fractional frames of match ``m``'s clip for the recording ``samples``: linear in
    phase, or by DTW of the two segments' gyro."""
    q = m.query
    t = rec.t[samples]
    f0, f1 = float(m.start_frame), float(m.stop_frame)
    ground_gyro = lib.segments.gyro(m.segment_id) if opts.warp == "dtw" else None
    if ground_gyro is not None and len(ground_gyro) >= 2:  # grown libraries hold no segment gyro
        return R.warp_dtw(sensor_gyro[q.start : q.stop], ground_gyro, t, q.t0, q.t1, f0, f1)
    return R.warp_linear(t, q.t0, q.t1, f0, f1)


def _ground_angles(lib, m: Match, samples, rec, sensor_gyro, opts, part: str) -> np.ndarray:
    """Hinge angles (len(samples), 3) of match ``m``'s leg — thigh and calf to the trunk,
    foot to the calf — time-warped onto the query segment (linear in angle)."""
    table = lib.clip_hinge_angles(m.clip_id, part)
    f = np.clip(_warped_frames(lib, m, samples, rec, sensor_gyro, opts), 0, table.shape[0] - 1)
    frames = np.arange(table.shape[0])
    return np.stack([np.interp(f, frames, table[:, k]) for k in range(3)], axis=1)


def _arm_part(lib, rec, gyro, part, ps, matches, trunk, opts, sat) -> R.PartResult:
    ua, fa, hd = (BONE_INDEX[b] for b in R.ARM_BONES[part])
    tr = BONE_INDEX["trunk"]
    n = rec.n_samples
    width = int(round(opts.blend * rec.rate))
    segs = ps.segments
    sensor_gyro = gyro[:, rec.sensors.index(BODY_PARTS[part][0])]
    tracks = []
    for k, seg in enumerate(segs):
        a, b = _track_span(k, segs, n, width)
        samples = np.arange(a, b)
        best = matches[k][: opts.k]
        grounds = [_ground(lib, m, samples, rec, sensor_gyro, opts, [ua, fa, hd, tr]) for m in best]
        dists = [m.distance for m in best]
        g = R.weighted_ground(grounds, dists)
        g_ua, g_fa, g_hd, g_tr = g[:, 0], g[:, 1], g[:, 2], g[:, 3]
        if opts.method == "hybrid":
            inits = np.stack([lib.segments[m.segment_id]["init_rotation"] for m in best])
            if opts.init_frame == "trunk":
                # the match's forearm relative to its own trunk, on the swimmer's trunk
                trunks = np.stack([lib.segments[m.segment_id]["init_trunk"] for m in best])
                inits = quat_mul(trunk[seg.start], quat_mul(quat_conj(trunks), inits))
            w = 1.0 / (np.asarray(dists) + 1e-6)
            from ..rotations import quat_mean

            q0 = quat_mean(inits, w / w.sum()) if len(best) > 1 else inits[0]
            g_track = sensor_gyro[a:b]
            info = lib.segments[best[0].segment_id]
            wants_fill = opts.fill_saturated and sat is not None and sat[a:b].any()
            if wants_fill and len(lib.segments.gyro(best[0].segment_id)) >= 2:
                # fill in the sensor frame, axis by axis, then back to the bone frame
                mount = rec.mount(BODY_PARTS[part][0])
                raw = quat_apply(mount, g_track)
                ground = quat_apply(mount, lib.segments.gyro(best[0].segment_id))
                filled = R.fill_saturated(raw, sat[a:b], rec.t[a:b], seg.t0, seg.t1, ground, info["duration"])
                g_track = quat_apply(quat_conj(mount), filled)
            products = R.integrate_exact(g_track, rec.rate)
            if opts.integrator == "exact":
                fore = R.segment_orientation(products, seg.start - a, q0, samples - a)
            else:
                from ..rotations import matrix_to_quat, quat_to_matrix

                after = R.integrate_paper(g_track[seg.start - a :], rec.rate, quat_to_matrix(q0))
                fore_after = matrix_to_quat(after)
                before = R.segment_orientation(products, seg.start - a, q0, np.arange(0, seg.start - a))
                fore = np.concatenate([before, fore_after])
        else:
            fore = g_fa
        if opts.arm_frame == "global":
            upper, hand = g_ua, g_hd
        else:
            upper = quat_mul(trunk[samples], quat_mul(quat_conj(g_tr), g_ua))
            hand = quat_mul(fore, quat_mul(quat_conj(g_fa), g_hd))
        tracks.append(
            R.Track(a, b, seg.start, np.stack([upper, fore, hand], axis=1), dists[0], best[0].segment_id)
        )
    rot, owner, dist = R.stitch(tracks, n, rec.rate, opts.blend)
    return R.PartResult(
        rot, owner, dist, f"{opts.method} from {opts.policy[part]}", [t.segment_id for t in tracks]
    )


def _leg_part(lib, rec, gyro, part, ps, matches, trunk, opts) -> R.PartResult:
    n = rec.n_samples
    width = int(round(opts.blend * rec.rate))
    segs = ps.segments
    sensor_gyro = gyro[:, rec.sensors.index(BODY_PARTS[part][0])]
    rate_h = sensor_gyro @ HINGE_AXIS
    if "waist" in rec.sensors:  # the calf angle is relative to the trunk: remove its own rate
        rate_h = rate_h - gyro[:, rec.sensors.index("waist")] @ HINGE_AXIS
    cum = np.concatenate([[0.0], np.cumsum(0.5 * (rate_h[1:] + rate_h[:-1]) / rec.rate)])
    tracks = []
    for k, seg in enumerate(segs):
        a, b = _track_span(k, segs, n, width)
        samples = np.arange(a, b)
        best = matches[k][: opts.k]
        dists = [m.distance for m in best]
        w = 1.0 / (np.asarray(dists) + 1e-6)
        w = w / w.sum()
        # hinge angles (thigh, calf to the trunk; foot to the calf) of the matches, warped
        angles = sum(
            wi * _ground_angles(lib, m, samples, rec, sensor_gyro, opts, part)
            for wi, m in zip(w, best, strict=True)
        )
        if opts.method == "hybrid":
            starts = [
                R.hinge_angle(
                    lib.segments[m.segment_id]["init_trunk"][None],
                    lib.segments[m.segment_id]["init_rotation"][None],
                )[0]
                for m in best
            ]
            calf = float(np.sum(w * np.asarray(starts))) + cum[samples] - cum[seg.start]
            if opts.calf_offset == "mean":
                # the offset that best fits the whole matched segment, not just its first frame
                inside = (samples >= seg.start) & (samples < seg.stop)
                calf = calf + float(np.mean((angles[:, 1] - calf)[inside]))
            angles[:, 1] = calf
        tracks.append(R.Track(a, b, seg.start, angles, dists[0], best[0].segment_id))
    angles, owner, dist = R.stitch(tracks, n, rec.rate, opts.blend)
    thigh = quat_mul(trunk, R.hinge_rotation(angles[:, 0]))
    calf = quat_mul(trunk, R.hinge_rotation(angles[:, 1]))
    foot = quat_mul(calf, R.hinge_rotation(angles[:, 2]))
    rot = np.stack([thigh, calf, foot], axis=1)
    return R.PartResult(
        rot, owner, dist, f"{opts.method} from {opts.policy[part]}", [t.segment_id for t in tracks]
    )


def _rates(ps: PartSegments) -> dict:
    d = np.array([s.duration for s in ps.segments if s.confidence > 0.2])
    if d.size == 0:
        return {"cycles": len(ps.segments), "rate_cpm": None}
    return {"cycles": len(ps.segments), "rate_cpm": round(60.0 / float(np.median(d)), 2)}


def _bouts(rec: Recording, segments: dict[str, PartSegments]) -> list[dict]:
    """Swimming bouts (sustained wrist activity) with their stroke rates; per labelled lap
    when the recording carries labels."""
    wrists = [s for s in ("l_wrist", "r_wrist") if s in rec.sensors]
    if not wrists:
        return []
    act = np.max([np.linalg.norm(rec.gyro[:, rec.sensors.index(s)], axis=-1) for s in wrists], axis=0)
    win = max(int(2.0 * rec.rate), 1)
    level = np.convolve(act, np.ones(win) / win, mode="same")
    active = level > 1.0
    edges = np.diff(np.concatenate([[0], active.astype(np.int8), [0]]))
    spans = [
        (a, b)
        for a, b in zip(np.flatnonzero(edges == 1), np.flatnonzero(edges == -1), strict=True)
        if (b - a) / rec.rate >= 8.0
    ]
    if rec.labels is not None:  # laps from the labels: runs of one style label of ≥ 5 s
        lab = rec.labels
        change = np.flatnonzero(np.diff(lab)) + 1
        bounds = np.concatenate([[0], change, [lab.size]])
        spans = [
            (int(a), int(b))
            for a, b in pairwise(bounds)
            if lab[a] in (1, 2, 3, 4) and (b - a) / rec.rate >= 5.0
        ]
    out = []
    for a, b in spans:
        t0, t1 = float(rec.t[a]), float(rec.t[b - 1])
        entry: dict = {"t0": round(t0, 2), "t1": round(t1, 2)}
        if rec.labels is not None:
            entry["label"] = BRUNNER_LABELS.get(int(rec.labels[a]), str(int(rec.labels[a])))
        for part in ("l_arm", "r_arm"):
            if part not in segments:
                continue
            d = np.array([s.duration for s in segments[part].segments if s.t0 >= t0 and s.t1 <= t1])
            if d.size >= 2:
                med = float(np.median(d))
                d = d[np.abs(d - med) < 0.35 * med]  # drop cycles broken by a turn or a glide
            entry[part] = {
                "strokes": int(d.size),
                "stroke_rate_cpm": round(60.0 / float(np.median(d)), 2) if d.size else None,
            }
        out.append(entry)
    return out


def _reconstruct(lib: Library, rec: Recording, opts: ReconstructOptions) -> Reconstruction:
    import time

    timings: dict[str, float] = {}
    t0 = time.perf_counter()
    # input repairs, less the saturation notes (the arms report their own below)
    warnings: list[str] = [w for w in rec.meta.get("repairs", []) if "saturated" not in w]
    cal = calibrate(rec)
    warnings += [n for n in cal.notes if n.startswith("no still")]
    gyro = _bias_corrected(rec, cal)
    trunk, head, roll = _trunk_head(rec, gyro, cal, opts.trunk, warnings)
    timings["trunk"] = time.perf_counter() - t0
    t = time.perf_counter()
    segments = segment_recording(rec)
    timings["segment"] = time.perf_counter() - t
    t = time.perf_counter()
    matches = lib.match(rec, {p: s for p, s in segments.items() if s.segments}, max(opts.k, 1), opts.policy)
    timings["match"] = time.perf_counter() - t
    t = time.perf_counter()
    parts: dict[str, R.PartResult] = {}
    part_report: dict[str, dict] = {}
    for part, (sensor, _) in BODY_PARTS.items():
        bones = R.ARM_BONES.get(part) or R.LEG_BONES[part]
        ps = segments.get(part)
        if ps is None or not ps.segments:
            why = f"no {sensor} sensor" if ps is None else f"no {part} cycles found in the {sensor} signal"
            warnings.append(f"{part}: {why}; neutral pose relative to the trunk")
            n = rec.n_samples
            parts[part] = R.PartResult(
                R.neutral_part(trunk, bones), np.full(n, -1), np.full(n, np.nan), f"neutral ({why})"
            )
            part_report[part] = {"source": parts[part].source, "segments": 0}
            continue
        if part.endswith("arm"):
            sat = R.saturated(rec.sensor(sensor)[1])
            if sat.any():
                warnings.append(
                    f"{sensor}: {100 * sat.any(axis=1).mean():.1f}% of samples saturated"
                    + (
                        "; filled from the matched segments"
                        if opts.fill_saturated and opts.method == "hybrid"
                        else ""
                    )
                )
            parts[part] = _arm_part(lib, rec, gyro, part, ps, matches[part], trunk, opts, sat)
        else:
            parts[part] = _leg_part(lib, rec, gyro, part, ps, matches[part], trunk, opts)
        d = np.array([m[0].distance for m in matches[part] if m])
        part_report[part] = {
            "source": parts[part].source,
            "segments": len(ps.segments),
            "period_s": round(ps.period, 4),
            "distance_median": round(float(np.median(d)), 4),
            "distance_max": round(float(np.max(d)), 4),
            "matched_subjects": sorted({m[0].subject for m in matches[part] if m}),
        }
    timings["reconstruct"] = time.perf_counter() - t
    t = time.perf_counter()
    q = R.assemble(trunk, head, parts)
    out_t = rec.t
    owner = {p: r.owner for p, r in parts.items()}
    dist = {p: r.distance for p, r in parts.items()}
    if opts.fps is not None and abs(opts.fps - rec.rate) > 1e-6:
        out_t = np.arange(rec.t[0], rec.t[-1] + 1e-9, 1.0 / opts.fps)
        pos = (out_t - rec.t[0]) * rec.rate
        lo = np.clip(np.floor(pos).astype(np.int64), 0, rec.n_samples - 1)
        hi = np.minimum(lo + 1, rec.n_samples - 1)
        frac = np.broadcast_to((pos - lo)[:, None], (out_t.size, len(BONES)))
        q = quat_slerp(q[lo], q[hi], frac)
        owner = {p: o[lo] for p, o in owner.items()}
        dist = {p: d[lo] for p, d in dist.items()}
    timings["resample"] = time.perf_counter() - t
    roll_deg = np.degrees(roll)
    arms = {p: _rates(segments[p]) for p in ("l_arm", "r_arm") if p in segments}
    legs = {p: _rates(segments[p]) for p in ("l_leg", "r_leg") if p in segments}
    arm_rates = [v["rate_cpm"] for v in arms.values() if v["rate_cpm"]]
    leg_rates = [v["rate_cpm"] for v in legs.values() if v["rate_cpm"]]
    report = {
        "library": str(lib.store.path),
        "library_version": lib.version,
        "recording": {
            "samples": rec.n_samples,
            "rate_hz": rec.rate,
            "sensors": list(rec.sensors),
            "seconds": round(float(rec.t[-1] - rec.t[0]), 3),
        },
        "parts": part_report,
        "stroke_rate_cpm": round(float(np.mean(arm_rates)), 2) if arm_rates else None,
        "stroke_count": {p: v["cycles"] for p, v in arms.items()},
        "stroke_rate_per_arm_cpm": {p: v["rate_cpm"] for p, v in arms.items()},
        "kick_rate_cpm": round(float(np.mean(leg_rates)), 2) if leg_rates else None,
        "kick_count": {p: v["cycles"] for p, v in legs.items()},
        "body_roll_deg": {
            "mean_abs": round(float(np.mean(np.abs(roll_deg))), 2),
            "max_abs": round(float(np.max(np.abs(roll_deg))), 2),
        },
        "bouts": _bouts(rec, segments),
        "methods": opts.to_json(),
        "calibration": {"g": cal.g, "still": cal.still, "notes": list(cal.notes)},
        "warnings": warnings,
        "seconds": {k: round(v, 4) for k, v in timings.items()},
    }
    return Reconstruction(
        out_t,
        q,
        Skeleton.from_height(opts.height),
        owner,
        dist,
        {p: r.segment_ids for p, r in parts.items()},
        report,
    )
