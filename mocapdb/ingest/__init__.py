"""Ingest: BVH files of ground MoCap → one new version of a motion library.

The per-file work (:mod:`.process`: read, align, simulate, segment and featurise with the
same per-part pipeline as a query) runs here, in worker processes with ``jobs > 1``, or on
Dask workers with ``executor="dask"`` (:mod:`.dask`). This client then commits every
accepted file in one library version (:mod:`mocapdb.library.store`) and rebuilds the indexes
(:mod:`mocapdb.library.build`).

A file already in the library (same sha256) is skipped unless ``force``; a bad file is
reported and skipped, unless ``strict``, when nothing is committed.
"""

from __future__ import annotations

import csv
import ctypes
import io
import json
import os
import signal
import sys
import threading
import time
import uuid
from collections.abc import Callable, Sequence
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, field
from datetime import UTC, datetime
from pathlib import Path

import pyarrow as pa

from ..core.body import CLIP_STROKES, GROUND_CONDITIONS, LIBRARY_CONDITIONS, RECORDED
from ..core.errors import InputError, LibraryError, read_text
from ..io.columns import ColumnMap
from ..library.build import build_indexes
from ..library.commit import commit
from ..library.store import Store
from ..library.versions import VersionRecord, check_name
from ..signals.features import FeatureSpec
from .process import LIBRARY_DEVICE, ClipResult, FileError, FileResult, process_clip, process_file
from .recorded import process_recording

__all__ = [
    "EXECUTORS",
    "LIBRARY_DEVICE",
    "ClipResult",
    "FileError",
    "FileResult",
    "IngestReport",
    "LibraryError",
    "ingest",
    "process_clip",
    "process_file",
    "read_manifest",
]

EXECUTORS: tuple[str, ...] = ("local", "dask")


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


def _tables(
    results: list[FileResult], params: dict, ingest_id: str, provenance: dict[str, dict] | None = None
) -> dict[str, pa.Table | None]:
    """The frames, segments and clips tables of one ingest from its accepted results, in
    input order; ``provenance`` (file path → dict) adds to a clip's ``params``."""
    now = datetime.now(UTC).replace(microsecond=0)
    extra = provenance or {}
    clips = [
        {
            **r.clip.to_pylist()[0],
            "params": json.dumps({**params, **extra.get(r.path, {})}),
            "ingest_id": ingest_id,
            "ingested_at": now,
        }
        for r in results
    ]
    segs = [r.segments for r in results if r.segments is not None]
    return {
        "frames": pa.concat_tables(frames)
        if (frames := [r.frames for r in results if len(r.frames)])
        else None,
        "segments": pa.concat_tables(segs) if segs else None,
        "clips": pa.Table.from_pylist(clips) if clips else None,
    }


def die_with_parent() -> None:
    """In a worker process: end when the process that started it ends, even by SIGKILL
    (Linux: the kernel's parent-death signal; elsewhere a watchdog thread)."""
    parent = os.getppid()
    if sys.platform.startswith("linux"):
        try:
            libc = ctypes.CDLL(None, use_errno=True)
            libc.prctl(1, signal.SIGKILL)  # PR_SET_PDEATHSIG
            if os.getppid() != parent:  # the parent died before the call
                os._exit(1)
            return
        except (OSError, AttributeError):
            pass

    def watch() -> None:
        while os.getppid() == parent:
            time.sleep(0.5)
        os._exit(1)

    threading.Thread(target=watch, daemon=True, name="mocapdb-parent-watch").start()


def _run_local(
    args: list[tuple], jobs: int, progress, work: Callable = process_file
) -> list[FileResult | FileError]:
    """``work`` (:func:`process_file`) of every argument tuple, in order: here, or in a
    process pool."""
    results = []
    if jobs > 1 and len(args) > 1:
        with ProcessPoolExecutor(max_workers=min(jobs, len(args)), initializer=die_with_parent) as pool:
            for i, r in enumerate(pool.map(work, *zip(*args, strict=True))):
                results.append(r)
                if progress:
                    progress(i + 1, len(args), Path(r.path).name)
    else:
        for i, a in enumerate(args):
            results.append(work(*a))
            if progress:
                progress(i + 1, len(args), Path(a[0]).name)
    return results


def ingest(
    library: str | Path,
    files: Sequence[str | Path],
    condition: str | None,
    subject: str | None,
    stroke: str = "crawl",
    rig: str = "auto",
    jobs: int = 1,
    force: bool = False,
    strict: bool = False,
    scale: float | str = "auto",
    progress: Callable[[int, int, str], None] | None = None,
    fault: str | None = None,
    index: bool = True,
    executor: str = "local",
    scheduler: str | None = None,
    provenance: dict[str, dict] | None = None,
    labels: dict[str, dict[str, str]] | None = None,
    format: str | ColumnMap | None = None,
    wrist: str = "left",
) -> IngestReport:
    """Ingest ``files`` of one subject and condition into ``library`` as one version.

    ``labels`` maps a file's path to its own ``subject``, ``condition`` and ``stroke``
    (any of them), over the arguments (:func:`read_manifest` makes it from a manifest).

    With a recording ``format`` (``brunner2019``, a column map ``.toml``; ``wrist`` for a
    one-watch format), ``files`` are labelled IMU recordings and become sensor-only clips
    of condition :data:`~mocapdb.core.body.RECORDED` (:mod:`.recorded`): their segments carry
    the labels' strokes, and no motion.

    The per-file work runs in this process (``jobs=1``), a local process pool
    (``jobs > 1``), or on Dask workers (``executor="dask"``: the cluster at ``scheduler``,
    an address such as ``tcp://host:8786``, or without one a ``LocalCluster`` of ``jobs``
    worker processes). Files must be readable at the same paths on the workers. Whatever
    the executor, the client commits all accepted files in one transaction, so the
    library content is the same.

    ``provenance`` maps a file's path to what its clip's ``params`` should also record
    (e.g. the source and parameters of an augmented copy).

    Creates the library if it does not exist. Returns an :class:`IngestReport`; raises
    :class:`~mocapdb.core.errors.InputError` on bad arguments, or with ``strict`` on the first
    rejected file (nothing is then committed).
    """
    if format is not None:
        if executor != "local":
            raise InputError("recordings are ingested by local processes (executor='local')")
        condition = RECORDED
    _check_arguments(condition, stroke, subject, jobs, files, executor, scheduler)
    default = {"subject": subject, "condition": condition, "stroke": stroke}
    per_file = {str(f): {**default, **(labels or {}).get(str(f), {})} for f in files}
    for f, what in per_file.items():
        _check_labels(what, f)
        if format is not None:
            what["stroke"] = None  # a recording's strokes are its labels', not an argument
    report = IngestReport()
    started = time.perf_counter()
    store = _existing(library)  # created only at the commit: a failed first ingest leaves none
    spec = store.spec if store is not None else FeatureSpec()
    todo = []
    for f in dict.fromkeys(str(x) for x in files):
        if not Path(f).is_file() and not (format is not None and Path(f).is_dir()):
            why = "not a regular file" if Path(f).exists() else "file not found"
            report.rejected.append((f, f"{f}: {why}"))
            continue
        todo.append(f)
    args = [
        (
            f,
            per_file[f]["condition"],
            per_file[f]["subject"],
            per_file[f]["stroke"],
            rig,
            spec.to_json(),
            scale,
        )
        for f in todo
    ]
    if format is not None:
        args = [(f, per_file[f]["subject"], format, wrist, spec.to_json()) for f in todo]
        results = _run_local(args, jobs, progress, process_recording)
    elif executor == "dask":
        from .dask import run_dask  # optional: needs mocapdb[dask]

        results = run_dask(args, scheduler, jobs, progress)
    else:
        results = _run_local(args, jobs, progress)
    accepted, replace_ids, timings = _sort_results(results, _known_files(store), force, report, per_file)
    if strict and report.rejected:
        raise InputError(
            f"strict ingest: {len(report.rejected)} file(s) rejected; first: {report.rejected[0][1]}"
        )
    if accepted:
        params = {"rig": rig, "scale": scale, "device": LIBRARY_DEVICE.name, "spec": spec.hash}
        store = store if store is not None else Store.create(library, spec)
        with store.lock():  # check again under the lock: another writer may have added them
            accepted = _drop_known(accepted, replace_ids, _known_files(store), report)
            what = _what(r.clip.to_pylist()[0] for r in accepted)  # as stored
            rec = (
                _commit(store, accepted, replace_ids, what, params, report, timings, fault, provenance)
                if accepted
                else None
            )
        if rec is not None and index:
            t = time.perf_counter()
            build_indexes(store, rec.version)
            timings["index"] = time.perf_counter() - t
    if report.version is None and store is not None:
        report.version = store.latest().version
    timings["total"] = time.perf_counter() - started
    report.seconds = timings
    return report


def read_manifest(path: str | Path) -> tuple[dict[str, dict[str, str]], list[str]]:
    """Per-file labels from a manifest: JSON as ``mocapdb synth`` writes it (``{"clips":
    [{"bvh", "subject", "condition", "style"}]}``) or CSV with columns
    ``path,subject,condition[,stroke]``; paths relative to the manifest's folder.

    Returns (file path → {subject, condition, stroke}, notes). Entries of underwater swims
    (truth, not ground captures) are left out, with a note; anything else bad is an error.
    """
    path = Path(path)
    text = read_text(path, "manifest file")
    if path.suffix.lower() == ".csv":
        rows = list(csv.DictReader(io.StringIO(text)))
        missing = {"path", "subject", "condition"} - set(rows[0] if rows else {})
        if missing:
            raise InputError(
                f"manifest CSV needs columns path,subject,condition[,stroke]; missing {sorted(missing)}", path
            )
        entries = [(r["path"], r["subject"], r["condition"], r.get("stroke") or "crawl") for r in rows]
    else:
        try:
            clips = json.loads(text)["clips"]
            entries = [
                (c["bvh"], c["subject"], c["condition"], c.get("style", c.get("stroke", "crawl")))
                for c in clips
            ]
        except (json.JSONDecodeError, KeyError, TypeError) as exc:
            raise InputError(
                f"not a manifest: JSON {{'clips': [{{'bvh', 'subject', 'condition', 'style'}}]}} ({exc!r})",
                path,
            ) from None
    labels, swims = {}, 0
    for file, subject, condition, stroke in entries:
        if condition == "underwater":
            swims += 1
            continue
        where = str(path.parent / file)
        what = {
            "subject": str(subject).strip(),
            "condition": str(condition).strip(),
            "stroke": str(stroke).strip(),
        }
        _check_labels(what, where)
        labels[where] = what
    notes = [f"{path}: {swims} underwater swim(s) left out (truth, not ground captures)"] if swims else []
    if not labels:
        raise InputError("the manifest lists no ground clips", path)
    return labels, notes


def _what(labels) -> dict:
    """A version's subject, condition and stroke: the one value, or the sorted list of them."""
    seen: dict[str, set] = {"subject": set(), "condition": set(), "stroke": set()}
    for what in labels:
        for k in seen:
            seen[k].add(what[k])
    return {k: next(iter(v)) if len(v) == 1 else sorted(v) for k, v in seen.items()}


def _check_labels(what: dict, where: str | None = None, given: bool = True) -> None:
    """Refuse a bad subject, condition or stroke with one line; a missing subject or
    condition is an error for a file (``given``), not for an argument left to a manifest."""
    for k in ("subject", "condition"):
        if what[k] is None and given:
            raise InputError(f"no {k} given for this file (--{k}, or a manifest entry)", where)
    if what["condition"] is not None and what["condition"] not in LIBRARY_CONDITIONS:
        raise InputError(
            f"condition must be one of {', '.join(GROUND_CONDITIONS)}, got {what['condition']!r}", where
        )
    if what["stroke"] not in CLIP_STROKES:
        raise InputError(f"stroke must be one of {', '.join(CLIP_STROKES)}, got {what['stroke']!r}", where)
    if what["subject"] is not None:
        try:
            check_name("subject id", what["subject"])
        except InputError as exc:
            raise InputError(exc.problem, where) from None


def _check_arguments(condition, stroke, subject, jobs, files, executor, scheduler) -> None:
    """Refuse bad arguments of :func:`ingest` with one line."""
    _check_labels({"condition": condition, "stroke": stroke, "subject": subject}, given=False)
    if jobs < 1:
        raise InputError(f"jobs must be at least 1, got {jobs}")
    if not files:
        raise InputError("no files to ingest")
    if executor not in EXECUTORS:
        raise InputError(f"executor must be one of {', '.join(EXECUTORS)}, got {executor!r}")
    if scheduler is not None and executor != "dask":
        raise InputError("a scheduler address needs executor='dask' (--executor dask)")


def _existing(library: str | Path) -> Store | None:
    """The library at ``library``, None if there is none yet; refuses anything else there."""
    path = Path(library)
    if (path / "_mocapdb" / "library.json").is_file():
        return Store.open(library)
    if path.exists() and (not path.is_dir() or any(path.iterdir())):
        raise LibraryError("exists and is not a mocapdb library", path)
    return None


def _known_files(store: Store | None) -> dict[str, dict[str, str]]:
    """sha256 → clip id, subject, condition and stroke of every clip the latest version holds."""
    if store is None:
        return {}
    clips = store.table("clips", columns=["clip_id", "sha256", "subject", "condition", "stroke"]).to_pylist()
    return {c["sha256"]: c for c in clips}


def _ignored_labels(path: str, known: dict[str, str], wanted: dict[str, str]) -> str | None:
    """The warning for an unchanged file skipped although asked for with other labels."""
    diff = [
        f"{k} {wanted[k]} (stored: {known[k]})"
        for k in ("subject", "condition", "stroke")
        if wanted[k] is not None and known[k] != wanted[k]  # None: not asked for (a recording's stroke)
    ]
    if not diff:
        return None
    return (
        f"{path}: unchanged since clip {known['clip_id']}, skipped; its new labels are ignored: "
        f"{', '.join(diff)} (--force re-ingests it with them)"
    )


def _sort_results(
    results: list[FileResult | FileError],
    known: dict[str, dict[str, str]],
    force: bool,
    report: IngestReport,
    labels: dict[str, dict[str, str]],
) -> tuple[list[FileResult], list[str], dict[str, float]]:
    """The results to commit, the clip ids they replace, and the summed per-file timings;
    rejected, unchanged and repeated files go into ``report``."""
    accepted, replace_ids = [], []
    batch: dict[str, str] = {}
    timings: dict[str, float] = {}
    for r in results:
        if isinstance(r, FileError):
            report.rejected.append((r.path, r.error))
            continue
        for k, v in r.timings.items():
            timings[k] = timings.get(k, 0.0) + v
        if r.sha256 in known and not force:
            report.skipped.append(r.path)
            ignored = _ignored_labels(r.path, known[r.sha256], labels[r.path])
            if ignored:
                report.warnings.append(ignored)
            continue
        if r.sha256 in known:
            replace_ids.append(known[r.sha256]["clip_id"])
        if r.sha256 in batch:
            report.skipped.append(r.path)
            report.warnings.append(f"{r.path}: same content as {batch[r.sha256]}; ingested once")
            continue
        batch[r.sha256] = r.path
        if r.warning:
            report.warnings.append(f"{r.path}: {r.warning}")
        accepted.append(r)
    return accepted, replace_ids, timings


def _commit(
    store: Store,
    accepted: list[FileResult],
    replace_ids: list[str],
    what: dict,
    params: dict,
    report: IngestReport,
    timings: dict[str, float],
    fault: str | None,
    provenance: dict[str, dict] | None = None,
) -> VersionRecord:
    """Commit the accepted files as one library version."""
    ingest_id = uuid.uuid4().hex[:12]
    t = time.perf_counter()
    tables = _tables(accepted, params, ingest_id, provenance)
    timings["tables"] = timings.get("tables", 0.0) + time.perf_counter() - t
    seg_parts: dict[str, int] = {}
    for r in accepted:
        for p, n in r.segments_n.items():
            seg_parts[p] = seg_parts.get(p, 0) + n
    added = {
        "clips": len(accepted),
        "frames": int(sum(r.frames_n for r in accepted)),
        "segments": seg_parts,
        **what,
        "files": [Path(r.path).name for r in accepted],
        "replaced": len(replace_ids),
    }
    t = time.perf_counter()
    rec = commit(store, tables, added, note=f"ingest {ingest_id}", replace_clips=replace_ids, fault=fault)
    timings["write"] = time.perf_counter() - t
    report.version = rec.version
    report.added = [r.path for r in accepted]
    report.segments = seg_parts
    report.frames = added["frames"]
    return rec


def _drop_known(
    accepted: list[FileResult], replace_ids: list[str], known: dict[str, dict[str, str]], report: IngestReport
) -> list[FileResult]:
    """``accepted`` less the files the library holds by now (another writer's commit),
    except those this ingest replaces; the dropped ones are reported as skipped."""
    keep = []
    for r in accepted:
        if r.sha256 in known and known[r.sha256]["clip_id"] not in replace_ids:
            report.skipped.append(r.path)
            report.warnings.append(f"{r.path}: ingested meanwhile by another writer; skipped")
        else:
            keep.append(r)
    return keep
