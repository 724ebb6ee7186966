"""Ingest throughput: clips and frames per second for the whole ingest, on one process and
with ``jobs=2``, and where the time goes (parse, align, simulate, segment, features,
tables, write, index).

Run: ``python benchmarks/ingest.py [--clips N] [--seconds S]``. Prints a table, writes
``benchmarks/results/ingest.json``.
"""

from __future__ import annotations

import argparse
import json
import platform
import tempfile
import time
from pathlib import Path

from mocapdb.ingest import ingest
from mocapdb.synth import write_library

HERE = Path(__file__).resolve().parent
STAGES = ("parse", "align", "simulate", "segment", "features", "tables", "write", "index")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--clips", type=int, default=8, help="clips per run (default 8)")
    ap.add_argument("--seconds", type=float, default=30.0, help="seconds per clip (default 30)")
    ap.add_argument("--out", type=Path, default=HERE / "results" / "ingest.json")
    args = ap.parse_args()
    tmp = Path(tempfile.mkdtemp())
    entries = write_library(
        tmp / "ground", subjects=args.clips, conditions=("lying",), seconds=args.seconds, fps=120
    )
    files = [tmp / "ground" / e["bvh"] for e in entries]
    frames = sum(e["frames"] for e in entries)
    rows = []
    for jobs in (1, 2):
        t = time.perf_counter()
        report = ingest(tmp / f"lib{jobs}", files, "lying", "S", jobs=jobs)
        wall = time.perf_counter() - t
        rows.append(
            {
                "jobs": jobs,
                "clips": len(files),
                "frames": frames,
                "wall_s": wall,
                "clips_per_s": len(files) / wall,
                "frames_per_s": frames / wall,
                "stage_s": {k: report.seconds.get(k, 0.0) for k in STAGES},
            }
        )
    print(f"{len(files)} clips × {args.seconds:g} s at 120 fps = {frames} frames")
    print(f"{'jobs':>4}{'wall s':>9}{'clips/s':>9}{'frames/s':>10}   " + " ".join(f"{s:>8}" for s in STAGES))
    for r in rows:
        print(
            f"{r['jobs']:>4}{r['wall_s']:>9.2f}{r['clips_per_s']:>9.2f}{r['frames_per_s']:>10.0f}   "
            + " ".join(f"{r['stage_s'][s]:>8.2f}" for s in STAGES)
        )
    print("(stage seconds are summed over files; with jobs=2 the per-file stages overlap)")
    print(f"speed-up with 2 jobs: {rows[0]['wall_s'] / rows[1]['wall_s']:.2f}×")
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps({"machine": platform.platform(), "rows": rows}, indent=2))
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
