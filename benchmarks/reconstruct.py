"""Reconstruction speed: seconds to reconstruct 60 s of six sensors at 333 Hz (load,
trunk, segment, match, reconstruct, resample, write), as a multiple of real time, per
stage, on one core; and the same with the sequential options (fusion trunk filter, the
paper's integrator) to show what their loops cost.

Run: ``python benchmarks/reconstruct.py [--seconds S]``. Prints a table, writes
``benchmarks/results/reconstruct.json``.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import tempfile
import time
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")

from mocapdb.imu import read_recording, write_recording
from mocapdb.ingest import ingest
from mocapdb.query import Library
from mocapdb.simulate import simulate
from mocapdb.synth import random_subject, synthesize, write_library

HERE = Path(__file__).resolve().parent


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=60.0)
    ap.add_argument("--out", type=Path, default=HERE / "results" / "reconstruct.json")
    args = ap.parse_args()
    tmp = Path(tempfile.mkdtemp())
    entries = write_library(tmp / "ground", subjects=3, conditions=("lying", "standing"), seconds=20)
    for e in entries:
        ingest(tmp / "lib", [tmp / "ground" / e["bvh"]], e["condition"], e["subject"])
    swim = synthesize(random_subject("crawl", seed=77), "underwater", seconds=args.seconds, seed=7)
    rec_path = write_recording(simulate(swim.motion, "waa006", seed=1), tmp / "swim.parquet")
    lib = Library(tmp / "lib")
    lib.reconstruct(read_recording(rec_path))  # warm the caches (frames of matched clips, indexes)
    rows = []
    for label, kw in (
        ("default (fusion trunk, exact)", {}),
        ("tilt trunk, exact", {"trunk": "tilt"}),
        ("fusion trunk, paper integrator", {"integrator": "paper"}),
    ):
        t0 = time.perf_counter()
        rec = read_recording(rec_path)
        load = time.perf_counter() - t0
        res = lib.reconstruct(rec, **kw)
        t1 = time.perf_counter()
        res.to_bvh(tmp / "out.bvh")
        res.to_parquet(tmp / "out.parquet")
        write = time.perf_counter() - t1
        stages = {"load": load, **res.report["seconds"], "write": write}
        total = sum(stages.values())
        rows.append(
            {"options": label, "stages_s": stages, "total_s": total, "x_real_time": args.seconds / total}
        )
    names = list(rows[0]["stages_s"])
    print(f"{args.seconds:g} s of six sensors at 333 Hz ({rec.n_samples} samples); output at 100 fps")
    print(f"{'options':<32}" + "".join(f"{n:>12}" for n in names) + f"{'total s':>10}{'× real time':>13}")
    for r in rows:
        print(
            f"{r['options']:<32}"
            + "".join(f"{r['stages_s'][n]:>12.3f}" for n in names)
            + f"{r['total_s']:>10.3f}{r['x_real_time']:>13.0f}"
        )
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(
        json.dumps({"machine": platform.platform(), "seconds": args.seconds, "rows": rows}, indent=2)
    )
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
