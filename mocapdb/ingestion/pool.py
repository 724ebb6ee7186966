"""Where ingest's per-file work runs: here, or in a local process pool whose workers die
with this process (a killed ingest leaves no orphans)."""

from __future__ import annotations

from collections.abc import Callable
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

from ..core.processes import die_with_parent
from .process import FileError, FileResult, process_file

__all__ = ["die_with_parent", "run_local"]


def run_local(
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
