"""Cost of ``mocapdb info`` (read and check every frame, map the skeleton) against BVH
length, each case a fresh ``mocapdb info`` process (start-up included, its peak memory from
the OS), on the real CMU take 126_11 repeated to length (or a synthetic crawl without
../shared/data). Fits time ∝ frames^k and memory likewise.

Run: ``python benchmarks/bvh_info.py [--frames 25000,50000,100000,200000]``. Prints a
table, writes ``benchmarks/results/bvh_info.json``.
"""

from __future__ import annotations

import argparse
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from benchmarks._common import record, table

HERE = Path(__file__).resolve().parent
TAKE = HERE.parents[1] / "shared" / "data" / "bvh-cmu126" / "126_11_first_half.bvh"


def source_text() -> str:
    if TAKE.is_file():
        return TAKE.read_text()
    from mocapdb.io.bvh_writer import write_bvh
    from mocapdb.synth.swimmer import SwimParams, synthesize

    with tempfile.TemporaryDirectory() as tmp:
        clip = synthesize(SwimParams(), "lying", seconds=8, seed=0)
        return write_bvh(clip.motion, Path(tmp) / "c.bvh").read_text()


def long_bvh(text: str, frames: int, path: Path) -> Path:
    """``text``'s motion lines repeated to ``frames`` frames."""
    head, motion = text.split("MOTION\n", 1)
    lines = motion.split("\n")
    data = [ln for ln in lines[2:] if ln.strip()]
    body = "\n".join((data * (frames // len(data) + 1))[:frames])
    path.write_text(f"{head}MOTION\nFrames: {frames}\n{lines[1]}\n{body}\n")
    return path


def run_info(path: Path) -> tuple[float, float]:
    """(seconds, peak MB) of one ``mocapdb info`` process."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss
    t = time.perf_counter()
    proc = subprocess.run(
        [sys.executable, "-m", "mocapdb", "info", str(path)], capture_output=True, text=True
    )
    seconds = time.perf_counter() - t
    if proc.returncode:
        raise RuntimeError(proc.stderr)
    peak = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss
    return seconds, max(peak, before) / 1e3


def fit(x: list[float], y: list[float]) -> float:
    return float(np.polyfit(np.log(x), np.log(np.maximum(y, 1e-9)), 1)[0])


def startup() -> float:
    """Seconds of a ``mocapdb --version`` process: the start-up every command pays."""
    best = np.inf
    for _ in range(3):
        t = time.perf_counter()
        subprocess.run([sys.executable, "-m", "mocapdb", "--version"], capture_output=True, check=True)
        best = min(best, time.perf_counter() - t)
    return float(best)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--frames", default="25000,50000,100000,200000")
    ap.add_argument("--out", type=Path, default=HERE / "results" / "bvh_info.json")
    args = ap.parse_args()
    sizes = [int(x) for x in args.frames.split(",")]
    text = source_text()
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for n in sizes:  # largest last: ru_maxrss of children only grows
            path = long_bvh(text, n, Path(tmp) / f"{n}.bvh")
            seconds, peak = run_info(path)
            rows.append(
                {"frames": n, "mb_file": path.stat().st_size / 1e6, "seconds": seconds, "peak_mb": peak}
            )
            path.unlink()
    start = startup()
    for r in rows:
        r["work_s"] = r["seconds"] - start
    k_time = fit([r["frames"] for r in rows], [r["work_s"] for r in rows])
    k_mem = fit([r["frames"] for r in rows], [r["peak_mb"] for r in rows])
    columns = [("frames", "frames", ","), ("mb_file", "file MB", ".0f"), ("seconds", "s", ".2f")]
    columns += [("work_s", "s less start-up", ".2f"), ("peak_mb", "peak MB", ".0f")]
    print(table(rows, columns))
    print(f"start-up {start:.2f} s; beyond it time ∝ frames^{k_time:.2f}; peak memory ∝ frames^{k_mem:.2f}")
    data = {
        "source": str(TAKE if TAKE.is_file() else "synthetic"),
        "startup_s": round(start, 3),
        "rows": rows,
    }
    data |= {"time_exponent": round(k_time, 3), "memory_exponent": round(k_mem, 3)}
    record("bvh_info", data, args.out)


if __name__ == "__main__":
    main()
