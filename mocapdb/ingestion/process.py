"""Per-file ingest work: one BVH file → its clip, frames and segments rows.

:func:`process_file` reads a BVH onto the canonical skeleton (:mod:`mocapdb.io.bvh`),
:func:`process_clip` aligns it into the swim frame by condition (:mod:`.align`),
simulates its wrist and ankle sensors with :data:`LIBRARY_DEVICE`, and runs the per-part
pipeline that a query runs too (:mod:`mocapdb.signals.parts`: segments and features). The result
holds only Arrow tables and plain values, so it runs in a worker process or on a Dask
worker and goes back cheaply to the client that commits it (:func:`mocapdb.ingestion.ingest`).
"""

from __future__ import annotations

import hashlib
import time
from dataclasses import dataclass, replace

import numpy as np
import pyarrow as pa

from ..core.body import PARTS, STROKES
from ..core.errors import InputError
from ..core.skeleton import BONE_INDEX, Motion
from ..io.bvh import read_limited
from ..io.motion import read_motion
from ..library.schema import fixed_list_array
from ..library.tables import SegmentTable
from ..signals.features import FeatureSpec
from ..signals.parts import clip_hinge_axes, part_features, segment_part
from ..signals.simulate import WAA006, simulate
from .align import Alignment, align

__all__ = [
    "LIBRARY_DEVICE",
    "ClipResult",
    "FileError",
    "FileResult",
    "frames_table",
    "process_clip",
    "process_file",
]

#: The device simulated on ground clips: the WAA-006's 333 Hz with no noise, bias,
#: misalignment or range limit. Segmentation and features see the gyro clipped at the
#: WAA-006 ranges (:func:`mocapdb.signals.parts.feature_gyro`), as a query's gyro is; the stored
#: segment gyro is unclipped, so reconstruction can fill a query's saturated spans from
#: its match.
LIBRARY_DEVICE = replace(WAA006.ideal(), name="library")


@dataclass(frozen=True, eq=False)
class ClipResult:
    """One motion aligned into the swim frame, and the segments it adds."""

    aligned: Motion
    alignment: Alignment
    segments: SegmentTable
    timings: dict[str, float]


@dataclass(frozen=True, eq=False)
class FileResult:
    """Everything one file adds to a library: Arrow tables (``clip``: one row without the
    ingest's own columns; ``frames``; ``segments`` or None) and plain values, so it is
    cheap to send from a worker to the client that commits it."""

    path: str
    sha256: str
    clip_id: str
    clip: pa.Table
    frames: pa.Table
    segments: pa.Table | None
    warning: str
    segments_n: dict[str, int]
    timings: dict[str, float]

    @property
    def frames_n(self) -> int:
        """Frames of the clip."""
        return len(self.frames)


@dataclass(frozen=True)
class FileError:
    """A file that could not be ingested, and why (one line naming the file)."""

    path: str
    error: str


#: How far (m) the root of a ground capture of mimed strokes may travel over the floor.
MAX_TRAVEL = 1.0


def _check_in_place(motion: Motion, stroke: str, where: str) -> None:
    """Refuse a clip labelled with a stroke whose root travels across the floor (mimed
    strokes are captured in place: a walk is not a crawl)."""
    if stroke not in STROKES:
        return
    up = motion.up / np.linalg.norm(motion.up)
    flat = motion.root - np.outer(motion.root @ up, up)
    travel = float(np.linalg.norm(np.ptp(flat, axis=0)))
    if travel > MAX_TRAVEL:
        raise InputError(
            f"the root travels {travel:.1f} m across the floor, more than {MAX_TRAVEL:g} m: mimed strokes "
            f"are captured in place (is this walking?); ingest it with stroke 'other' to keep it",
            where,
        )


def process_clip(
    motion: Motion, condition: str, spec: FeatureSpec, clip_id: str, subject: str, stroke: str
) -> ClipResult:
    """Align, simulate, segment and featurise one motion (:mod:`mocapdb.signals.parts`)."""
    timings = {}
    t = time.perf_counter()
    aligned, alignment = align(motion, condition)
    timings["align"] = time.perf_counter() - t
    t = time.perf_counter()
    rec = simulate(aligned, LIBRARY_DEVICE, sensors=tuple(p.sensor for p in PARTS.values()))
    timings["simulate"] = time.perf_counter() - t
    t = time.perf_counter()
    axes = clip_hinge_axes(aligned)
    cut = {name: segment_part(rec, name, axes.get(name)) for name in PARTS}
    timings["segment"] = time.perf_counter() - t
    t = time.perf_counter()
    segs = [(name, k, seg) for name, ps in cut.items() for k, seg in enumerate(ps.segments)]
    n = len(segs)
    part = [name for name, _, _ in segs]
    index = np.array([k for _, k, _ in segs], dtype=np.int64)
    seg_t0 = np.array([seg.t0 for _, _, seg in segs]) - float(aligned.t[0])
    seg_t1 = np.array([seg.t1 for _, _, seg in segs]) - float(aligned.t[0])
    f0 = np.clip(np.round(seg_t0 * aligned.fps), 0, aligned.n_frames - 1).astype(np.int64)
    f1 = np.clip(np.round(seg_t1 * aligned.fps), f0 + 1, aligned.n_frames).astype(np.int64)
    full = {name: rec.bone_gyro(PARTS[name].sensor) for name in cut}  # unclipped: for fill and DTW
    driven = np.array([BONE_INDEX[PARTS[p].driven] for p in part], dtype=np.int64)
    segments = SegmentTable(
        segment_id=[f"{clip_id}:{p}:{k:03d}" for p, k in zip(part, index, strict=True)],
        clip_id=[clip_id] * n,
        subject=[subject] * n,
        condition=[condition] * n,
        stroke=[stroke] * n,
        part=part,
        index=index,
        start_frame=f0,
        stop_frame=f1,
        t0=seg_t0,
        duration=np.array([seg.duration for _, _, seg in segs]),
        confidence=np.array([seg.confidence for _, _, seg in segs]),
        features=np.concatenate([part_features(ps, spec) for ps in cut.values()]).astype(np.float32),
        gyro=[full[name][seg.start : seg.stop].astype(np.float32) for name, _, seg in segs],
        gyro_rate=np.full(n, rec.rate),
        init_rotation=aligned.rotations[f0, driven],
        init_trunk=aligned.rotations[f0, BONE_INDEX["trunk"]],
    )
    timings["features"] = time.perf_counter() - t
    return ClipResult(aligned, alignment, segments, timings)


def process_file(
    path: str,
    condition: str,
    subject: str,
    stroke: str,
    rig: str,
    spec_json: dict,
    scale: float | str = "auto",
) -> FileResult | FileError:
    """Everything one file adds to a library (:class:`FileResult`), or why not
    (:class:`FileError`). Safe in a worker process or on a Dask worker."""
    try:
        t = time.perf_counter()
        raw = read_limited(path)  # read once: the hash and the motion come from the same bytes
        sha = hashlib.sha256(raw).hexdigest()
        motion = read_motion(path, rig=rig, scale=scale, data=raw)
        parse = time.perf_counter() - t
        if motion.n_frames < 8:
            raise InputError(f"only {motion.n_frames} frames: too short to segment", path)
        _check_in_place(motion, stroke, path)
        spec = FeatureSpec.from_json(spec_json)
        clip_id = sha[:16]
        out = process_clip(motion, condition, spec, clip_id, subject, stroke)
        t = time.perf_counter()
        m = out.aligned
        clip = pa.Table.from_pylist(
            [
                {
                    "clip_id": clip_id,
                    "path": str(path),
                    "sha256": sha,
                    "subject": subject,
                    "condition": condition,
                    "stroke": stroke,
                    "rig": motion.rig,
                    "fps": m.fps,
                    "frames": m.n_frames,
                    "scale": motion.scale,
                    "bone_lengths": m.skeleton.lengths.tolist(),
                    "offsets": m.skeleton.offsets.ravel().tolist(),
                    "alignment": list(out.alignment.rotation),
                }
            ]
        )
        frames = frames_table(m, clip_id, condition)
        segments = out.segments.to_arrow() if len(out.segments) else None
        timings = {"parse": parse, **out.timings, "tables": time.perf_counter() - t}
        parts: dict[str, int] = {}
        for p in out.segments.part:
            parts[p] = parts.get(p, 0) + 1
        return FileResult(
            str(path), sha, clip_id, clip, frames, segments, out.alignment.warning, parts, timings
        )
    except InputError as exc:
        return FileError(str(path), str(exc))
    except (ValueError, RuntimeError) as exc:  # e.g. a motion too degenerate to simulate
        return FileError(str(path), f"{path}: cannot process ({exc})")


def frames_table(m: Motion, clip_id: str, condition: str) -> pa.Table:
    """The ``frames`` rows of one aligned clip."""
    n = m.n_frames
    return pa.table(
        {
            "clip_id": pa.array([clip_id] * n),
            "condition": pa.array([condition] * n),
            "frame": pa.array(np.arange(n, dtype=np.int32)),
            "t": pa.array(m.t - m.t[0]),
            "rotations": fixed_list_array(m.rotations.reshape(n, -1), pa.float64()),
            "positions": fixed_list_array(m.positions.reshape(n, -1).astype(np.float32), pa.float32()),
            "root": fixed_list_array(m.root, pa.float64()),
        }
    )
