"""Ingest's per-file work on a Dask cluster (the optional extra ``mocapdb[dask]``).

:func:`run_dask` submits :func:`mocapdb.ingestion.process_file` for every file to the
workers of a ``dask.distributed`` cluster and gathers the per-file results (Arrow tables
and plain values) back in input order; the client commits them exactly as after a local
run, so a library is the same whichever executor built it.
"""

from __future__ import annotations

import logging
from collections.abc import Callable
from pathlib import Path

from ..core.errors import InputError
from .process import FileError, process_file

__all__ = ["WORKER_ENVIRON", "local_cluster", "run_dask"]

#: Seconds to wait for a scheduler before giving up with a clear error.
CONNECT_TIMEOUT = 10


def _distributed():
    try:
        import distributed
    except ImportError:
        raise InputError(
            "executor 'dask' needs the optional extra dask[distributed]: pip install 'mocapdb[dask]'"
        ) from None
    return distributed


#: Environment of our workers: one thread per numerical library, as Dask sets, but not
#: Dask's ``MALLOC_TRIM_THRESHOLD_=65536``, which fixes glibc's mmap threshold and made
#: the per-file work 1.6× slower in our measurement (many medium-size numpy temporaries).
WORKER_ENVIRON = {"OMP_NUM_THREADS": 1, "MKL_NUM_THREADS": 1, "OPENBLAS_NUM_THREADS": 1}


def local_cluster(workers: int, **kwargs):
    """A ``LocalCluster`` of ``workers`` single-threaded worker processes set up for
    ingest (:data:`WORKER_ENVIRON`), quiet, its dashboard on any free port."""
    import dask

    distributed = _distributed()
    options = {
        "n_workers": workers,
        "threads_per_worker": 1,
        "processes": True,
        "dashboard_address": ":0",  # any free port: never clash with a running cluster
        "silence_logs": logging.ERROR,
        **kwargs,
    }
    with dask.config.set({"distributed.nanny.pre-spawn-environ": WORKER_ENVIRON}):
        return distributed.LocalCluster(**options)


def run_dask(
    args: list[tuple],
    scheduler: str | None,
    workers: int,
    progress: Callable[[int, int, str], None] | None = None,
    work: Callable = process_file,
    failed: Callable[[tuple, str], object] | None = None,
) -> list:
    """:func:`~mocapdb.ingestion.process.process_file` of every argument tuple on Dask workers, in
    input order: on the cluster at ``scheduler``, or on a ``LocalCluster`` of ``workers``
    single-threaded worker processes started (and stopped) for this call. A file whose
    task fails on its worker comes back as a :class:`FileError` like any rejected file.

    ``work`` is another function to run so (its arguments' first item a path, or its third
    with ``failed``, which makes the result of a task whose worker failed from its
    arguments and the reason)."""
    distributed = _distributed()
    cluster = None
    if scheduler is None:
        cluster = local_cluster(workers)
        address = cluster.scheduler_address
    else:
        address = scheduler_address(scheduler)
    try:
        try:
            client = distributed.Client(address, timeout=CONNECT_TIMEOUT, set_as_default=False)
        except (OSError, TimeoutError, ValueError) as exc:  # ValueError: not an address at all
            raise InputError(f"cannot reach the Dask scheduler at {address} ({exc})") from None
        try:
            _check_workers(client, address)
            with client.as_current():
                return _gather(client, distributed, args, progress, work, failed)
        finally:
            client.close()
    finally:
        if cluster is not None:
            cluster.close()


def scheduler_address(text: str) -> str:
    """``text`` checked as a Dask scheduler address (``[tcp://]host:port``) before any
    connection is tried: a client made of a malformed one fails, and its clean-up at exit
    waits 20 s and prints a traceback."""
    from distributed.comm.addressing import parse_address, parse_host_port

    try:
        scheme, location = parse_address(text)
        if scheme in ("tcp", "tls", "ws", "wss"):
            _, port = parse_host_port(location)
            if port is None or not 0 < int(port) < 65536:
                raise ValueError(f"port must be 1–65535, got {port}")
    except (ValueError, TypeError) as exc:
        raise InputError(f"--scheduler {text!r} is not a Dask scheduler address ({exc})") from None
    return text


def _worker_version() -> str:
    import mocapdb

    return mocapdb.__version__


def _check_workers(client, address: str) -> None:
    """Refuse a cluster with no workers (the tasks would wait for ever) or whose workers
    run another mocapdb (the library would mix two feature pipelines)."""
    import mocapdb

    try:
        client.wait_for_workers(1, timeout=CONNECT_TIMEOUT)
    except TimeoutError:
        raise InputError(f"the Dask scheduler at {address} has no workers") from None
    try:
        versions = client.run(_worker_version)
    except ImportError:
        raise InputError(f"the Dask workers at {address} cannot import mocapdb: install it there") from None
    other = {w: v for w, v in versions.items() if v != mocapdb.__version__}
    if other:
        w, v = next(iter(other.items()))
        raise InputError(
            f"Dask worker {w} runs mocapdb {v}, this client {mocapdb.__version__}: "
            "install the same version on every worker"
        )


def _gather(client, distributed, args: list[tuple], progress, work: Callable, failed) -> list:
    futures = client.map(work, *zip(*args, strict=True), pure=False)
    position = {f.key: i for i, f in enumerate(futures)}
    results: list = [None] * len(args)
    for done, future in enumerate(distributed.as_completed(futures), start=1):
        i = position[future.key]
        path = str(args[i][0] if failed is None else args[i][2])
        try:
            results[i] = future.result()
        except Exception as exc:  # the worker died or could not run the task
            why = f"Dask worker failed ({type(exc).__name__}: {exc})"
            results[i] = FileError(path, f"{path}: {why}") if failed is None else failed(args[i], why)
        if progress:
            progress(done, len(args), Path(path).name)
    return results
