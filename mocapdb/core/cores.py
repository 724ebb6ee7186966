"""The cores this process may use, and native thread pools (OpenMP, BLAS) capped to them.

A library's OpenMP pool starts one thread per core the machine has, not per core the
process is allowed (a CPU affinity mask, a container's CPU quota), and again in every worker
of a process pool: on a shared 2-core machine that over-subscription made a gradient-boosted
fit 5-8x slower. :func:`capped_threads` caps every such pool for a block of work.
"""

from __future__ import annotations

import math
import os
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

__all__ = ["available_cores", "capped_threads"]


def _cgroup_quota() -> float | None:
    """The CPU quota of this process's cgroup (v2 ``cpu.max``), in cores; None if unlimited
    or unknown."""
    try:
        quota, period = Path("/sys/fs/cgroup/cpu.max").read_text().split()[:2]
        return None if quota == "max" else int(quota) / int(period)
    except (OSError, ValueError):
        return None


def available_cores() -> int:
    """The cores this process may run on: its CPU affinity, less a cgroup quota (≥ 1)."""
    try:
        n = len(os.sched_getaffinity(0))
    except (AttributeError, OSError):  # not on Linux
        n = os.cpu_count() or 1
    quota = _cgroup_quota()
    if quota is not None:
        n = min(n, max(1, math.ceil(quota)))
    return max(1, n)


@contextmanager
def capped_threads(n: int | None = None) -> Iterator[None]:
    """Native thread pools (OpenMP, BLAS) at ``n`` threads (default
    :func:`available_cores`) while the block runs."""
    # imported here: threadpoolctl inspects every loaded native library when first used
    from threadpoolctl import threadpool_limits

    with threadpool_limits(limits=n or available_cores()):
        yield
