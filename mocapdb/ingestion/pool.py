"""Where ingest's per-file work runs: here, or in a local process pool whose workers die
with this process (a killed ingest leaves no orphans)."""

from __future__ import annotations

import ctypes
import os
import signal
import sys
import threading
import time
from collections.abc import Callable
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

from .process import FileError, FileResult, process_file

__all__ = ["die_with_parent", "run_local"]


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
