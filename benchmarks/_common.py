"""What every benchmark shares: running one case in a fresh process to measure its peak
memory, one thread for numerical libraries, a plain-text table, the JSON record, and a git
revision's tree exported to run the same case on its code."""

from __future__ import annotations

import json
import os
import platform
import resource
from collections.abc import Callable, Sequence
from concurrent.futures import ProcessPoolExecutor
from multiprocessing import get_all_start_methods, get_context
from pathlib import Path

HERE = Path(__file__).resolve().parent
_DEFAULT_START = get_all_start_methods()[0]  # the platform's default comes first
RESULTS = HERE / "results"


def rss_mb() -> float:
    """Resident set size of this process now, MB."""
    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * os.sysconf("SC_PAGE_SIZE") / 1e6


def status_mb(field: str) -> float:
    """A memory field of /proc/self/status (VmRSS, RssAnon, RssFile, VmHWM ...), MB."""
    with open("/proc/self/status") as f:
        for line in f:
            if line.startswith(field + ":"):
                return int(line.split()[1]) / 1e3  # kB
    raise RuntimeError(f"no {field} in /proc/self/status")


def reset_peak() -> None:
    """Start measuring peak RSS from now (Linux: the high-water mark is reset to the
    current RSS)."""
    with open("/proc/self/clear_refs", "w") as f:
        f.write("5")


def peak_rss_mb() -> float:
    """Peak resident set size of this process since start or :func:`reset_peak`, MB.
    (Not ``ru_maxrss``: that survives ``exec`` and so reports a spawning parent's peak.)"""
    return status_mb("VmHWM")


def children_peak_mb() -> float:
    """Peak RSS of the largest child process this process waited for, MB."""
    return resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss / 1e3  # kB on Linux


def _measured(fn: Callable[..., dict], args: tuple) -> dict:
    import multiprocessing

    # a spawned process would make every pool inside it spawn too (re-importing everything
    # per worker); give the case the platform's own start method, as a user's process has
    multiprocessing.set_start_method(_DEFAULT_START, force=True)
    base = rss_mb()
    reset_peak()
    out = fn(*args)
    # a case that measures more after its own run (e.g. traced) hands over its peak before that
    out["peak_mb"] = round(out.pop("process_peak_mb", peak_rss_mb()) - base, 1)
    out["children_peak_mb"] = round(children_peak_mb(), 1)
    return out


def in_fresh_process(fn: Callable[..., dict], *args) -> dict:
    """``fn(*args)`` (a module-level function returning a dict) run in a new process, with
    ``peak_mb``: its peak RSS above what the process held before the call (so the imports
    ``fn`` makes itself are included), and ``children_peak_mb``: the largest child it
    waited for."""
    with ProcessPoolExecutor(max_workers=1, mp_context=get_context("spawn")) as pool:
        return pool.submit(_measured, fn, args).result()


def command_env(tree: str) -> dict[str, str]:
    """The environment of a timed command run from the shell on source ``tree``: as an
    installed package runs, its modules' bytecode cached (pip compiles it at install, an
    editable checkout writes ``__pycache__`` at its first import). This workplace sets
    ``PYTHONDONTWRITEBYTECODE=1``, under which every run compiled our 70 modules from source
    again (0.1 s of a reconstruction's start-up, measured), a cost no user pays."""
    env = {**os.environ, "PYTHONPATH": tree}
    env.pop("PYTHONDONTWRITEBYTECODE", None)
    return env


def one_thread() -> None:
    """One thread for BLAS, OpenMP and faiss in this process (call before heavy imports)."""
    for var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
        os.environ[var] = "1"


def table(rows: Sequence[dict], columns: Sequence[tuple[str, str, str]]) -> str:
    """Rows as a fixed-width table; columns are (key, heading, format spec)."""
    cells = [[h for _, h, _ in columns]]
    for r in rows:
        cells.append([format(r[k], f) if r.get(k) is not None else "-" for k, _, f in columns])
    widths = [max(len(c[i]) for c in cells) for i in range(len(columns))]
    lines = ["  ".join(c[i].rjust(widths[i]) for i in range(len(columns))) for c in cells]
    lines.insert(1, "  ".join("-" * w for w in widths))
    return "\n".join(lines)


def record(name: str, data: dict, out: Path | None = None) -> Path:
    """Write ``data`` with the machine's description to ``benchmarks/results/<name>.json``."""
    path = out or RESULTS / f"{name}.json"
    path.parent.mkdir(parents=True, exist_ok=True)
    info = {"machine": platform.platform(), "python": platform.python_version(), "cpus": os.cpu_count()}
    path.write_text(json.dumps({**info, **data}, indent=2))
    print(f"wrote {path}")
    return path


def export_tree(rev: str, into: Path) -> str:
    """The source tree of git revision ``rev`` of this checkout, exported into ``into``."""
    import subprocess

    into.mkdir(parents=True)
    root = Path(__file__).resolve().parents[1]
    archive = subprocess.run(["git", "-C", str(root), "archive", rev], check=True, capture_output=True).stdout
    subprocess.run(["tar", "-x", "-C", str(into)], input=archive, check=True)
    return str(into)
