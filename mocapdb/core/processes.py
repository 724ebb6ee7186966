"""Where many files' work runs (:data:`EXECUTORS`), and worker processes that end with the
process that started them (a killed run leaves no orphans)."""

from __future__ import annotations

import ctypes
import os
import signal
import sys
import threading
import time

__all__ = ["EXECUTORS", "die_with_parent"]

#: Where the per-file work of a command over many files runs (ingest, analyse, reconstruct).
EXECUTORS: dict[str, str] = {
    "local": "in this process, or a pool of --jobs local processes",
    "dask": "on Dask workers (needs mocapdb[dask]): the cluster at --scheduler, or a local one "
    "of --jobs workers",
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
