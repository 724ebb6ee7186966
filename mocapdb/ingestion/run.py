"""Ingest: files → one new version of a motion library.

The per-file work (:mod:`.process`: read, align, simulate, segment and featurise with the
same per-part pipeline as a query; :mod:`.recorded` for labelled recordings) runs here, in
worker processes with ``jobs > 1`` (:mod:`.pool`), or on Dask workers with
``executor="dask"`` (:mod:`.dask`). This client then commits every accepted file in one
library version (:func:`mocapdb.library.commit.commit`) and builds the indexes
(:mod:`mocapdb.library.build`).

A file already in the library (same sha256) is skipped unless ``force``; a bad file is
reported and skipped, unless ``strict``, when nothing is committed. The options are the
table :data:`INGEST_PARAMS`.
"""

from __future__ import annotations

import json
import time
import uuid
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, replace
from datetime import UTC, datetime
from pathlib import Path

import pyarrow as pa

from ..core.body import RECORDED
from ..core.errors import InputError
from ..core.params import check
from ..io.columns import ColumnMap, column_map
from ..io.recording_files import RECORDING_SUFFIXES
from ..library.build import build_indexes
from ..library.commit import commit
from ..library.store import Store, check_new_library
from ..library.style import store_style_model
from ..library.versions import VersionRecord
from ..signals.features import FeatureSpec
from .options import EXECUTORS, INGEST_PARAMS, check_labels
from .pool import run_local
from .process import LIBRARY_DEVICE, FileError, FileResult
from .recorded import process_recording

__all__ = ["EXECUTORS", "INGEST_PARAMS", "IngestReport", "ingest"]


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


def ingest(
    library: str | Path,
    files: Sequence[str | Path],
    condition: str | None = None,
    subject: str | None = None,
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
    label_column: str | None = None,
) -> IngestReport:
    """Ingest ``files`` of one subject and condition into ``library`` as one version
    (created if absent); the options are :data:`INGEST_PARAMS`.

    ``labels`` maps a file's path to its own ``subject``, ``condition`` and ``stroke``
    (any of them), over the arguments (:func:`~.manifest.read_manifest` makes it). With a
    recording ``format`` (a column map; ``wrist`` for a one-watch format, ``label_column``
    another label column than the map's), ``files`` are labelled IMU recordings and become
    sensor-only clips of condition :data:`~mocapdb.core.body.RECORDED` (:mod:`.recorded`).
    The per-file work runs here (``jobs=1``), in a local process pool, or on Dask workers
    (``executor="dask"``, the cluster at ``scheduler`` or a local one); whatever the
    executor, all accepted files are committed in one transaction. ``provenance`` maps a
    file's path to what its clip's ``params`` also record (an augmented copy's source).

    Returns an :class:`IngestReport`; raises :class:`~mocapdb.core.errors.InputError` on bad
    arguments, or with ``strict`` on the first rejected file (nothing is then committed).
    """
    opts = check(
        INGEST_PARAMS,
        condition=condition,
        subject=subject,
        stroke=stroke,
        jobs=jobs,
        executor=executor,
        scheduler=scheduler,
        force=force,
        strict=strict,
        wrist=wrist,
    )
    if not files:
        raise InputError("no files to ingest: give files or --manifest FILE")
    if scheduler is not None and executor != "dask":
        raise InputError("a scheduler address needs executor='dask' (--executor dask)")
    cmap = _recording_map(format, label_column, executor)
    report = IngestReport()
    files = _expand_folders(files, cmap, report)
    per_file = _per_file_labels(files, opts, labels, recordings=cmap is not None)
    started = time.perf_counter()
    store = _existing(library)  # created only at the commit: a failed first ingest leaves none
    spec = store.spec if store is not None else FeatureSpec()
    todo = _readable(files, report, recordings=cmap is not None)
    results = _process(todo, per_file, spec, rig, scale, cmap, opts, progress)
    accepted, replace_ids, timings = _sort_results(results, _known_files(store), force, report, per_file)
    if strict and report.rejected:
        raise InputError(
            f"strict ingest: {len(report.rejected)} file(s) rejected; first: {report.rejected[0][1]}"
        )
    if accepted:
        params = {"rig": rig, "scale": scale, "device": LIBRARY_DEVICE.name, "spec": spec.hash}
        store = store if store is not None else Store.create(library, spec)
        rec = _commit_accepted(store, accepted, replace_ids, params, report, timings, fault, provenance)
        if rec is not None and index:
            _index(store, rec.version, cmap is not None, timings)
    if report.version is None and store is not None:
        report.version = store.latest().version
    timings["total"] = time.perf_counter() - started
    report.seconds = timings
    return report


def _index(store: Store, version: int, recordings: bool, timings: dict[str, float]) -> None:
    """The new version's indexes and, for labelled ``recordings``, its style model; when
    writing them fails (a full disk), the error says the version is committed and how to
    finish it."""
    try:
        t = time.perf_counter()
        build_indexes(store, version)
        timings["index"] = time.perf_counter() - t
        if recordings:
            t = time.perf_counter()
            store_style_model(store, version)
            timings["style_model"] = time.perf_counter() - t
    except OSError as exc:
        raise InputError(
            f"version {version} is committed, but writing its indexes failed ({exc.strerror or exc}); "
            f"make room and run `mocapdb index {store.path} --version {version}`",
            store.path,
        ) from None


def _commit_accepted(
    store: Store,
    accepted: list[FileResult],
    replace_ids: list[str],
    params: dict,
    report: IngestReport,
    timings: dict[str, float],
    fault: str | None,
    provenance: dict[str, dict] | None,
) -> VersionRecord | None:
    """Commit the accepted files under the writer lock, less those another writer added
    meanwhile (checked again under the lock); None when nothing is left."""
    with store.lock():
        accepted = _drop_known(accepted, replace_ids, _known_files(store), report)
        if not accepted:
            return None
        what = _what(r.clip.to_pylist()[0] for r in accepted)  # as stored
        return _commit(store, accepted, replace_ids, what, params, report, timings, fault, provenance)


def _recording_map(
    format: str | ColumnMap | None, label_column: str | None, executor: str
) -> ColumnMap | None:
    """The column map of labelled recordings (``format``, its label column
    ``label_column`` if given); None for BVH files."""
    if format is None and label_column is None:
        return None
    if executor != "local":
        raise InputError("recordings are ingested by local processes (executor='local')")
    cmap = column_map(format or "contract")
    if cmap is None:
        raise InputError("labelled recordings need a column map: --format brunner2019 or FILE.toml")
    return replace(cmap, label=label_column) if label_column else cmap


def _per_file_labels(files, opts: dict, labels: dict | None, recordings: bool) -> dict[str, dict]:
    """Each file's subject, condition and stroke: the arguments, under its own labels
    (a manifest's), checked; a recording's condition is recorded and its strokes its
    labels'."""
    condition = RECORDED if recordings else opts["condition"]
    default = {"subject": opts["subject"], "condition": condition, "stroke": opts["stroke"]}
    per_file = {str(f): {**default, **(labels or {}).get(str(f), {})} for f in files}
    for f, what in per_file.items():
        check_labels(what, f)
        if recordings:
            what["stroke"] = None  # a recording's strokes are its labels', not an argument
    return per_file


#: The files a folder given to ingest stands for: motion capture, or recordings of a
#: one-file-per-recording format.
FOLDER_FILES = {"motion": (".bvh",), "recordings": RECORDING_SUFFIXES}


def _expand_folders(files, cmap: ColumnMap | None, report: IngestReport) -> list:
    """``files`` with each folder replaced by the files it holds, at any depth, in name
    order (``.bvh``; with a recording format, ``.csv`` and ``.parquet``; hidden files left
    out): except with a format of one file per sensor, whose recording is a folder. A
    folder with none is rejected in ``report``."""
    if cmap is not None and cmap.per_sensor_files:
        return list(files)
    kinds = FOLDER_FILES["motion" if cmap is None else "recordings"]
    out: list = []
    for f in files:
        path = Path(f)
        if not path.is_dir():
            out.append(f)
            continue
        found = sorted(
            p
            for p in path.rglob("*")
            if p.is_file()
            and p.suffix.lower() in kinds
            and not any(x.startswith(".") for x in p.relative_to(path).parts)
        )
        if not found:
            report.rejected.append((str(f), f"{f}: a folder with no {' or '.join(kinds)} files"))
        out += [str(p) for p in found]
    return out


def _readable(files, report: IngestReport, recordings: bool) -> list[str]:
    """The files (once each, in order) that can be read; the others rejected in ``report``
    (a recording may be a folder of one file per sensor)."""
    todo = []
    for f in dict.fromkeys(str(x) for x in files):
        if not Path(f).is_file() and not (recordings and Path(f).is_dir()):
            why = "not a regular file" if Path(f).exists() else "file not found"
            report.rejected.append((f, f"{f}: {why}"))
            continue
        todo.append(f)
    return todo


def _process(
    todo: list[str],
    per_file: dict[str, dict],
    spec: FeatureSpec,
    rig: str,
    scale: float | str,
    cmap: ColumnMap | None,
    opts: dict,
    progress,
) -> list:
    """The per-file results (or errors) of ``todo``, in order, wherever the options run them."""
    if cmap is not None:
        args = [(f, per_file[f]["subject"], cmap, opts["wrist"], spec.to_json()) for f in todo]
        return run_local(args, opts["jobs"], progress, process_recording)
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
    if opts["executor"] == "dask":
        from .dask import run_dask  # optional: needs mocapdb[dask]

        return run_dask(args, opts["scheduler"], opts["jobs"], progress)
    return run_local(args, opts["jobs"], progress)


def _what(labels) -> dict:
    """A version's subject, condition and stroke: the one value, or the sorted list of them."""
    seen: dict[str, set] = {"subject": set(), "condition": set(), "stroke": set()}
    for what in labels:
        for k in seen:
            seen[k].add(what[k])
    return {k: next(iter(v)) if len(v) == 1 else sorted(v) for k, v in seen.items()}


def _existing(library: str | Path) -> Store | None:
    """The library at ``library``, None if there is none yet; refuses anything else there."""
    path = Path(library)
    if (path / "_mocapdb" / "library.json").is_file():
        return Store.open(library)
    check_new_library(path)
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
