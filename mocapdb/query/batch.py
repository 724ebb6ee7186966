"""Many recordings in one run: each reconstructed (:func:`reconstruct_file`; or analysed,
:func:`mocapdb.analysis.batch.analyse_file`) here, in a local process pool, or on Dask
workers (:func:`run_many`). A recording that cannot be read or answered is reported with its
problem and skipped; the others finish. One recording at a time and many in a pool run the
same function, so their outputs are the same.

Each worker opens the library once (and its stored style model once) and caps its native
thread pools to its share of the cores (:func:`~mocapdb.core.cores.capped_threads`), so
``--jobs 2`` on two cores runs two single-threaded workers, not two workers of two threads.
"""

from __future__ import annotations

import json
from collections.abc import Callable
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path

from ..core.atomic import atomic_write_text
from ..core.cores import available_cores, capped_threads
from ..core.errors import InputError
from ..core.processes import EXECUTORS, die_with_parent
from ..io.recording_files import read_recording
from .library import Library
from .options import ReconstructOptions

__all__ = ["Outcome", "check_run", "library", "output_names", "read", "reconstruct_file", "run_many"]


@dataclass(frozen=True)
class Outcome:
    """What one recording gave: its result (JSON-ready), or the problem that skipped it,
    and the warnings reading and answering it raised."""

    path: str
    data: dict | None = None
    error: str | None = None
    warnings: list[str] = field(default_factory=list)


@lru_cache(maxsize=4)
def library(path: str, version: int | str | None, mmap: bool) -> Library:
    """The library at ``path`` pinned to ``version``, opened once per worker process."""
    return Library(path, version=version, mmap=mmap)


def read(path: str, options: dict, warnings: list[str]):
    """The recording at ``path`` read with ``options``; its warnings go into ``warnings``."""
    rec = read_recording(path, **options)
    warnings += rec.meta.get("warnings", [])
    return rec


def reconstruct_file(
    lib: str,
    version: int | str | None,
    path: str,
    read_options: dict,
    options: dict,
    outputs: dict,
    mmap: bool = False,
    threads: int | None = None,
) -> Outcome:
    """Reconstruct the recording at ``path`` (read with ``read_options``) against the library ``lib``
    at ``version`` with ``options`` (:class:`~mocapdb.query.ReconstructOptions` fields) and
    write ``outputs`` as it goes (:meth:`~mocapdb.query.Library.reconstruct_to`): ``bvh``
    (with ``rig`` and ``distance_per_stroke``), and optionally ``parquet`` and ``report``
    paths. The result is ``{"wrote": [...], "frames": n, "report": {...}}``."""
    warnings: list[str] = []
    try:
        with capped_threads(threads):
            rec = read(path, read_options, warnings)
            report, frames = library(str(lib), version, mmap).reconstruct_to(
                rec,
                outputs["bvh"],
                outputs.get("parquet"),
                rig=outputs.get("rig"),
                distance_per_stroke=outputs.get("dps"),
                options=ReconstructOptions(**options),
            )
            wrote = [str(outputs["bvh"]), *([str(outputs["parquet"])] if outputs.get("parquet") else [])]
            if outputs.get("report"):
                wrote.append(str(atomic_write_text(outputs["report"], json.dumps(report, indent=2))))
        data = {"wrote": wrote, "frames": frames, "report": report}
        return Outcome(path, data, None, warnings + report["warnings"])
    except InputError as exc:
        return Outcome(path, None, str(exc), warnings)


def output_names(recordings: list[str], out_dir: str | Path, html: bool = False) -> list[dict]:
    """Per recording, the files a batch reconstruction writes in ``out_dir``:
    ``<name>.bvh``, ``<name>.recon.parquet`` and ``<name>.report.json`` (and with
    ``html``, the session page ``<name>.html``, which the command line makes from the
    Parquet), ``<name>`` the recording's file name less its extension (a folder's own
    name); two recordings of the same name are an :class:`InputError` (one would
    overwrite the other)."""
    out_dir = Path(out_dir)
    names: dict[str, str] = {}
    out = []
    for r in recordings:
        p = Path(r)
        stem = p.name if p.is_dir() else p.name.split(".")[0] or p.stem
        if stem in names:
            raise InputError(f"{r} and {names[stem]} would both write {stem}.* into {out_dir}")
        names[stem] = r
        out.append(
            {
                "bvh": out_dir / f"{stem}.bvh",
                "parquet": out_dir / f"{stem}.recon.parquet",
                "report": out_dir / f"{stem}.report.json",
                **({"html": out_dir / f"{stem}.html"} if html else {}),
            }
        )
    return out


#: The most processes a batch starts.
MAX_JOBS = 256


def check_run(jobs: int, executor: str, scheduler: str | None) -> None:
    """Refuse a batch's ``jobs``, ``executor`` and ``scheduler`` that cannot run (before any
    work: a command checks them before it writes anything)."""
    if executor not in EXECUTORS:
        raise InputError(f"executor must be one of {', '.join(EXECUTORS)}, got {executor!r}")
    if scheduler is not None and executor != "dask":
        raise InputError("a scheduler address needs --executor dask")
    if not 1 <= jobs <= MAX_JOBS:
        raise InputError(f"--jobs must be 1-{MAX_JOBS}, got {jobs}")


def run_many(
    work: Callable[..., Outcome],
    args: list[tuple],
    jobs: int = 1,
    executor: str = "local",
    scheduler: str | None = None,
    progress: Callable[[int, int, str], None] | None = None,
) -> list[Outcome]:
    """``work`` (:func:`reconstruct_file`, or :func:`~mocapdb.analysis.batch.analyse_file`)
    of each argument tuple (its third item the recording's path), in input order: here
    (``jobs=1``), in a local pool of ``jobs`` processes, or on Dask workers
    (``executor="dask"``, the cluster at ``scheduler`` or a local one of ``jobs`` workers).
    Each worker's native threads are capped to its share of the cores."""
    check_run(jobs, executor, scheduler)
    threads = max(1, available_cores() // max(1, jobs))
    args = [(*a, threads) for a in args]
    if executor == "dask":
        from ..ingestion.dask import run_dask

        return run_dask(args, scheduler, jobs, progress, work=work, failed=_failed)
    if jobs > 1 and len(args) > 1:
        out = []
        with ProcessPoolExecutor(max_workers=min(jobs, len(args)), initializer=die_with_parent) as pool:
            for i, r in enumerate(pool.map(work, *zip(*args, strict=True))):
                out.append(r)
                if progress:
                    progress(i + 1, len(args), Path(r.path).name)
        return out
    out = []
    for i, a in enumerate(args):
        out.append(work(*a))
        if progress:
            progress(i + 1, len(args), Path(a[2]).name)
    return out


def _failed(args: tuple, why: str) -> Outcome:
    """The outcome of a task whose worker failed."""
    return Outcome(str(args[2]), None, f"{args[2]}: {why}")
