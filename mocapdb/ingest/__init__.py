"""Ingest: BVH files of ground MoCap → one new version of a motion library.

Per file (:func:`process_file`; in worker processes with ``jobs > 1``, or on Dask workers
with ``executor="dask"``, :mod:`.dask`): read the BVH onto the canonical skeleton
(:mod:`mocapdb.bvh`), align it into the swim frame by condition (:mod:`.align`), simulate
its six sensors (:mod:`mocapdb.simulate`: the library device — the WAA-006's ranges and
saturation, no noise), segment arms and legs with the same code as a query
(:mod:`mocapdb.segment`), compute features (:mod:`mocapdb.features`), and return the
file's rows as Arrow tables. The client then commits every accepted file in one library
version (:mod:`mocapdb.store`) and rebuilds the indexes (:mod:`mocapdb.index`).

A file already in the library (same sha256) is skipped unless ``force``; a bad file is
reported and skipped, unless ``strict``, when nothing is committed.
"""

from __future__ import annotations

import hashlib
import json
import time
import uuid
from collections.abc import Callable, Sequence
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np
import pyarrow as pa

from ..errors import InputError
from ..features import FeatureSpec, segment_features
from ..rotations import quat_apply, quat_conj, quat_mul
from ..skeleton import BODY_PARTS, BONE_INDEX, HINGE_AXIS, Motion
from ..store import LibraryError, Store, VersionRecord

__all__ = [
    "CONDITIONS",
    "EXECUTORS",
    "LIBRARY_DEVICE",
    "IngestReport",
    "LibraryError",
    "ingest",
    "process_clip",
    "process_file",
]

CONDITIONS: tuple[str, ...] = ("lying", "hanging", "standing")
EXECUTORS: tuple[str, ...] = ("local", "dask")
STROKES: tuple[str, ...] = ("crawl", "backstroke", "breaststroke", "butterfly", "other")


def _library_device():
    from ..simulate import DEVICES

    return replace(DEVICES["waa006"].ideal(), name="library")


#: The device simulated on ground clips: 333 Hz, no noise, bias, misalignment or range
#: limit. Segmentation and features see the gyro clipped at the WAA-006 ranges
#: (:data:`FEATURE_RANGE`), as a query's gyro is; the stored segment gyro is unclipped,
#: so reconstruction can fill a query's saturated spans from its match.
LIBRARY_DEVICE = _library_device()
FEATURE_RANGE = np.radians([500.0, 500.0, 300.0])


@dataclass
class IngestReport:
    """What an ingest did."""

    version: int | None = None
    added: list[str] = field(default_factory=list)
    skipped: list[str] = field(default_factory=list)
    rejected: list[tuple[str, str]] = field(default_factory=list)
    segments: dict[str, int] = field(default_factory=dict)
    frames: int = 0
    warnings: list[str] = field(default_factory=list)
    seconds: dict[str, float] = field(default_factory=dict)

    def to_json(self) -> dict:
        """A JSON-serialisable dict."""
        return {
            "version": self.version,
            "added": self.added,
            "skipped_unchanged": self.skipped,
            "rejected": [{"file": f, "reason": r} for f, r in self.rejected],
            "segments": self.segments,
            "frames": self.frames,
            "warnings": self.warnings,
            "seconds": {k: round(v, 4) for k, v in self.seconds.items()},
        }


def hinge_axis_in_bone(motion: Motion, calf: str) -> np.ndarray:
    """The legs' hinge axis (line through the hips, :data:`HINGE_AXIS` in the trunk frame)
    in the frame of the ``calf`` bone, averaged over the clip: the seed's fixed axis."""
    rel = quat_mul(quat_conj(motion.bone(calf)), motion.bone("trunk"))
    axis = quat_apply(rel, HINGE_AXIS).mean(axis=0)
    n = np.linalg.norm(axis)
    return axis / n if n > 1e-9 else HINGE_AXIS.copy()


_SEGMENT_COLUMNS = (
    "segment_id",
    "part",
    "index",
    "start_frame",
    "stop_frame",
    "t0",
    "duration",
    "confidence",
    "features",
    "gyro",
    "init_rotation",
    "init_trunk",
)
_SCALAR_COLUMNS = _SEGMENT_COLUMNS[:8]


def process_clip(
    motion: Motion,
    condition: str,
    spec: FeatureSpec,
    clip_id: str,
    subject: str,
    stroke: str,
) -> dict:
    """Align, simulate, segment and featurise one motion; the rows it adds (numpy arrays)."""
    from ..segment import arm_boundaries, leg_boundaries, segments_from_boundaries
    from ..simulate import simulate
    from .align import align

    timings = {}
    t = time.perf_counter()
    aligned, alignment = align(motion, condition)
    timings["align"] = time.perf_counter() - t
    t = time.perf_counter()
    rec = simulate(aligned, LIBRARY_DEVICE, sensors=("l_wrist", "r_wrist", "l_ankle", "r_ankle"))
    timings["simulate"] = time.perf_counter() - t
    t = time.perf_counter()
    segments = []
    for part, (sensor, bone) in BODY_PARTS.items():
        _, raw = rec.sensor(sensor)
        full = rec.bone_gyro(sensor)  # features and segmentation work in the bone frame
        gyro = rec.bone_gyro(sensor, np.clip(raw, -FEATURE_RANGE, FEATURE_RANGE))
        if part.endswith("arm"):
            b, period, signal = arm_boundaries(gyro, rec.rate)
        else:
            b, period, signal = leg_boundaries(gyro, rec.rate, axis=hinge_axis_in_bone(aligned, bone))
        for k, s in enumerate(segments_from_boundaries(part, b, rec.t, period, signal)):
            segments.append((part, k, s, gyro[s.start : s.stop], full[s.start : s.stop], bone))
    timings["segment"] = time.perf_counter() - t
    t = time.perf_counter()
    seg_rows: dict[str, list] = {k: [] for k in _SEGMENT_COLUMNS}
    t0 = float(aligned.t[0])
    for part, k, s, g, g_full, bone in segments:
        f0 = int(np.clip(round((s.t0 - t0) * aligned.fps), 0, aligned.n_frames - 1))
        f1 = int(np.clip(round((s.t1 - t0) * aligned.fps), f0 + 1, aligned.n_frames))
        seg_rows["segment_id"].append(f"{clip_id}:{part}:{k:03d}")
        seg_rows["part"].append(part)
        seg_rows["index"].append(k)
        seg_rows["start_frame"].append(f0)
        seg_rows["stop_frame"].append(f1)
        seg_rows["t0"].append(s.t0 - t0)
        seg_rows["duration"].append(s.duration)
        seg_rows["confidence"].append(s.confidence)
        seg_rows["features"].append(segment_features(g, s.duration, spec).astype(np.float32))
        seg_rows["gyro"].append(g_full.astype(np.float32).ravel())
        seg_rows["init_rotation"].append(aligned.rotations[f0, BONE_INDEX[bone]])
        seg_rows["init_trunk"].append(aligned.rotations[f0, 0])
    timings["features"] = time.perf_counter() - t
    return {
        "aligned": aligned,
        "alignment": alignment,
        "segments": seg_rows,
        "gyro_rate": rec.rate,
        "timings": timings,
    }


def process_file(
    path: str,
    condition: str,
    subject: str,
    stroke: str,
    rig: str,
    spec_json: dict,
    scale: float | str = "auto",
) -> dict:
    """Everything one file adds to a library, or ``{"error": reason, "path": path}``.

    Safe in a worker process or on a Dask worker: the result holds only Arrow tables
    (``frames``, ``segments`` or None) and plain values (``clip`` row, ``sha256``,
    ``clip_id``, ``path``, ``warning``, ``frames_n``, ``segments_n`` per part, ``timings``),
    so it is cheap to send back to the client that commits it.
    """
    from ..bvh import read_motion

    try:
        t = time.perf_counter()
        raw = Path(path).read_bytes()
        sha = hashlib.sha256(raw).hexdigest()
        motion = read_motion(path, rig=rig, scale=scale)
        parse = time.perf_counter() - t
        if motion.n_frames < 8:
            raise InputError(f"only {motion.n_frames} frames: too short to segment", path)
        spec = FeatureSpec.from_json(spec_json)
        clip_id = sha[:16]
        out = process_clip(motion, condition, spec, clip_id, subject, stroke)
        t = time.perf_counter()
        tables = file_tables(out, clip_id, condition, subject, stroke)
        clip = {
            "clip_id": clip_id,
            "path": str(path),
            "sha256": sha,
            "subject": subject,
            "condition": condition,
            "stroke": stroke,
            "rig": motion.rig,
            "fps": out["aligned"].fps,
            "frames": out["aligned"].n_frames,
            "scale": motion.scale,
            "bone_lengths": out["aligned"].skeleton.lengths.tolist(),
            "offsets": out["aligned"].skeleton.offsets.ravel().tolist(),
            "alignment": list(out["alignment"].rotation),
        }
        timings = {"parse": parse, **out["timings"], "tables": time.perf_counter() - t}
        parts: dict[str, int] = {}
        for p in out["segments"]["part"]:
            parts[p] = parts.get(p, 0) + 1
        return {
            "path": str(path),
            "sha256": sha,
            "clip_id": clip_id,
            "clip": clip,
            "warning": out["alignment"].warning,
            "frames_n": out["aligned"].n_frames,
            "segments_n": parts,
            "timings": timings,
            **tables,
        }
    except InputError as exc:
        return {"error": str(exc), "path": str(path)}
    except (ValueError, RuntimeError) as exc:  # e.g. a motion too degenerate to simulate
        return {"error": f"{path}: cannot process ({exc})", "path": str(path)}


def file_tables(out: dict, clip_id: str, condition: str, subject: str, stroke: str) -> dict:
    """The ``frames`` and ``segments`` Arrow tables of one processed clip (segments None
    when it has none)."""
    m: Motion = out["aligned"]
    n = m.n_frames
    frames = pa.table(
        {
            "clip_id": pa.array([clip_id] * n),
            "condition": pa.array([condition] * n),
            "frame": pa.array(np.arange(n, dtype=np.int32)),
            "t": pa.array(m.t - m.t[0]),
            "rotations": pa.array(list(m.rotations.reshape(n, -1))),
            "positions": pa.array(list(m.positions.reshape(n, -1).astype(np.float32))),
            "root": pa.array(list(m.root)),
        }
    )
    s = out["segments"]
    k = len(s["segment_id"])
    if not k:
        return {"frames": frames, "segments": None}
    segments = pa.table(
        {
            **{c: pa.array(s[c]) for c in _SCALAR_COLUMNS},
            "clip_id": pa.array([clip_id] * k),
            "subject": pa.array([subject] * k),
            "condition": pa.array([condition] * k),
            "stroke": pa.array([stroke] * k),
            "features": pa.array([list(x) for x in s["features"]], type=pa.list_(pa.float32())),
            "gyro": pa.array([list(x) for x in s["gyro"]], type=pa.list_(pa.float32())),
            "gyro_rate": pa.array([out["gyro_rate"]] * k),
            "init_rotation": pa.array([list(x) for x in s["init_rotation"]]),
            "init_trunk": pa.array([list(x) for x in s["init_trunk"]]),
        }
    )
    return {"frames": frames, "segments": segments}


def _tables(results: list[dict], params: dict, ingest_id: str) -> dict:
    """The frames, segments and clips tables of one ingest from its accepted results, in
    input order."""
    from datetime import UTC, datetime

    now = datetime.now(UTC).isoformat(timespec="seconds")
    clips = [
        {**r["clip"], "params": json.dumps(params), "ingest_id": ingest_id, "ingested_at": now}
        for r in results
    ]
    segs = [r["segments"] for r in results if r["segments"] is not None]
    return {
        "frames": pa.concat_tables([r["frames"] for r in results]) if results else None,
        "segments": pa.concat_tables(segs) if segs else None,
        "clips": pa.Table.from_pylist(clips) if clips else None,
    }


def _run_local(args: list[tuple], jobs: int, progress) -> list[dict]:
    """:func:`process_file` of every argument tuple, in order: here, or in a process pool."""
    results = []
    if jobs > 1 and len(args) > 1:
        with ProcessPoolExecutor(max_workers=min(jobs, len(args))) as pool:
            for i, r in enumerate(pool.map(process_file, *zip(*args, strict=True))):
                results.append(r)
                if progress:
                    progress(i + 1, len(args), Path(r["path"]).name)
    else:
        for i, a in enumerate(args):
            results.append(process_file(*a))
            if progress:
                progress(i + 1, len(args), Path(a[0]).name)
    return results


def ingest(
    library: str | Path,
    files: Sequence[str | Path],
    condition: str,
    subject: str,
    stroke: str = "crawl",
    rig: str = "auto",
    jobs: int = 1,
    force: bool = False,
    strict: bool = False,
    scale: float | str = "auto",
    progress: Callable[[int, int, str], None] | None = None,
    fault: str | None = None,
    build_indexes: bool = True,
    executor: str = "local",
    scheduler: str | None = None,
) -> IngestReport:
    """Ingest ``files`` of one subject and condition into ``library`` as one version.

    The per-file work runs in this process (``jobs=1``), a local process pool
    (``jobs > 1``), or on Dask workers (``executor="dask"``: the cluster at ``scheduler``,
    an address such as ``tcp://host:8786``, or without one a ``LocalCluster`` of ``jobs``
    worker processes). Files must be readable at the same paths on the workers. Whatever
    the executor, the client commits all accepted files in one transaction, so the
    library content is the same.

    Creates the library if it does not exist. Returns an :class:`IngestReport`; raises
    :class:`~mocapdb.errors.InputError` on bad arguments, or with ``strict`` on the first
    rejected file (nothing is then committed).
    """
    if condition not in CONDITIONS:
        raise InputError(f"condition must be one of {', '.join(CONDITIONS)}, got {condition!r}")
    if stroke not in STROKES:
        raise InputError(f"stroke must be one of {', '.join(STROKES)}, got {stroke!r}")
    if not subject or any(c in subject for c in "/\\'\""):
        raise InputError(f"bad subject id {subject!r}")
    if jobs < 1:
        raise InputError(f"jobs must be at least 1, got {jobs}")
    if not files:
        raise InputError("no files to ingest")
    if executor not in EXECUTORS:
        raise InputError(f"executor must be one of {', '.join(EXECUTORS)}, got {executor!r}")
    if scheduler is not None and executor != "dask":
        raise InputError("a scheduler address needs executor='dask' (--executor dask)")
    report = IngestReport()
    started = time.perf_counter()
    # a new library is created only when there is something to commit, so a failed first
    # ingest leaves no empty library behind
    store: Store | None = None
    if (Path(library) / "_mocapdb" / "library.json").is_file():
        store = Store.open(library)
    elif Path(library).exists() and (not Path(library).is_dir() or any(Path(library).iterdir())):
        raise LibraryError("exists and is not a mocapdb library", Path(library))
    spec = store.spec if store is not None else FeatureSpec()
    known = {}
    if store is not None and len(store.table("clips", columns=["clip_id"])):
        clips = store.table("clips", columns=["clip_id", "sha256", "condition"])
        known = dict(
            zip(clips.column("sha256").to_pylist(), clips.column("clip_id").to_pylist(), strict=True)
        )
    todo = []
    for f in dict.fromkeys(str(x) for x in files):
        if not Path(f).is_file():
            report.rejected.append((f, f"{f}: file not found"))
            continue
        todo.append(f)
    args = [(f, condition, subject, stroke, rig, spec.to_json(), scale) for f in todo]
    if executor == "dask":
        from .dask import run_dask

        results = run_dask(args, scheduler, jobs, progress)
    else:
        results = _run_local(args, jobs, progress)
    accepted, replace_ids = [], []
    batch: dict[str, str] = {}
    timings: dict[str, float] = {}
    for r in results:
        if "error" in r:
            report.rejected.append((r["path"], r["error"]))
            continue
        for k, v in r["timings"].items():
            timings[k] = timings.get(k, 0.0) + v
        if r["sha256"] in known and not force:
            report.skipped.append(r["path"])
            continue
        if r["sha256"] in known:
            replace_ids.append(known[r["sha256"]])
        if r["sha256"] in batch:
            report.skipped.append(r["path"])
            report.warnings.append(f"{r['path']}: same content as {batch[r['sha256']]}; ingested once")
            continue
        batch[r["sha256"]] = r["path"]
        if r["warning"]:
            report.warnings.append(f"{r['path']}: {r['warning']}")
        accepted.append(r)
    if strict and report.rejected:
        raise InputError(
            f"strict ingest: {len(report.rejected)} file(s) rejected; first: {report.rejected[0][1]}"
        )
    if accepted:
        ingest_id = uuid.uuid4().hex[:12]
        params = {"rig": rig, "scale": scale, "device": LIBRARY_DEVICE.name, "spec": spec.hash}
        t = time.perf_counter()
        tables = _tables(accepted, params, ingest_id)
        timings["tables"] = timings.get("tables", 0.0) + time.perf_counter() - t
        seg_parts: dict[str, int] = {}
        for r in accepted:
            for p, n in r["segments_n"].items():
                seg_parts[p] = seg_parts.get(p, 0) + n
        added = {
            "clips": len(accepted),
            "frames": int(sum(r["frames_n"] for r in accepted)),
            "segments": seg_parts,
            "subject": subject,
            "condition": condition,
            "stroke": stroke,
            "files": [Path(r["path"]).name for r in accepted],
            "replaced": len(replace_ids),
        }
        t = time.perf_counter()
        if store is None:
            store = Store.create(library, spec)
        rec: VersionRecord = store.commit(
            tables, added, note=f"ingest {ingest_id}", replace_clips=replace_ids, fault=fault
        )
        timings["write"] = time.perf_counter() - t
        report.version = rec.version
        report.added = [r["path"] for r in accepted]
        report.segments = seg_parts
        report.frames = added["frames"]
        if build_indexes:
            from ..index import ensure_indexes

            t = time.perf_counter()
            ensure_indexes(store, rec.version)
            timings["index"] = time.perf_counter() - t
    else:
        report.version = store.latest().version if store is not None else None
    timings["total"] = time.perf_counter() - started
    report.seconds = timings
    return report
