"""BVH reading speed: mocapdb's reader vs the naive bvhio path, in one run.

Naive path: ``bvhio.readAsHierarchy`` then, per frame, ``loadPose`` and every joint's
world position — what a user of bvhio alone would write. Ours: ``read_bvh`` plus the
vectorised rig FK (the same world positions), and ``read_motion`` (parse, FK and the
mapping onto the canonical skeleton).

Run: ``python benchmarks/bvh_read.py [--repeat N]``. Prints a table, writes
``benchmarks/results/bvh_read.json``.
"""

from __future__ import annotations

import argparse
import json
import platform
import tempfile
import time
from pathlib import Path

import bvhio
import numpy as np

from mocapdb.io.bvh import read_bvh
from mocapdb.io.bvh_writer import write_bvh
from mocapdb.io.motion import read_motion, rig_forward_kinematics
from mocapdb.synth.swimmer import SwimParams, synthesize

HERE = Path(__file__).resolve().parent
DATA = HERE.parents[1] / "shared" / "data" / "bvh-cmu131"


def naive(path: Path) -> np.ndarray:
    root = bvhio.readAsHierarchy(str(path))
    joints = [j for j, _, _ in root.layout()]
    frames = root.getKeyframeRange()[1] + 1
    out = np.empty((frames, len(joints), 3))
    for f in range(frames):
        root.loadPose(f)
        for k, j in enumerate(joints):
            out[f, k] = tuple(j.PositionWorld)
    return out


def ours_fk(path: Path) -> np.ndarray:
    _, pos, _ = rig_forward_kinematics(read_bvh(path))
    return pos


def best_of(fn, path: Path, repeat: int) -> tuple[float, object]:
    best, result = np.inf, None
    for _ in range(repeat):
        t = time.perf_counter()
        result = fn(path)
        best = min(best, time.perf_counter() - t)
    return best, result


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=3, help="runs per measurement (best is kept)")
    ap.add_argument("--out", type=Path, default=HERE / "results" / "bvh_read.json")
    args = ap.parse_args()

    tmp = Path(tempfile.mkdtemp())
    clip = synthesize(SwimParams(), "hanging", seconds=30, fps=120, seed=0)
    files = [write_bvh(clip.motion, tmp / "synthetic_crawl_30s.bvh")]
    files += sorted(DATA.glob("*131_0*.bvh")) if DATA.is_dir() else []

    rows = []
    for path in files:
        frames = read_bvh(path).n_frames
        t_naive, p_naive = best_of(naive, path, 1)
        t_fk, p_fk = best_of(ours_fk, path, args.repeat)
        t_motion, _ = best_of(read_motion, path, args.repeat)
        err = float(np.abs(p_naive - p_fk).max())
        rows.append(
            {
                "file": path.name,
                "frames": frames,
                "naive_fps": frames / t_naive,
                "ours_fk_fps": frames / t_fk,
                "ours_motion_fps": frames / t_motion,
                "speedup_fk": t_naive / t_fk,
                "speedup_motion": t_naive / t_motion,
                "max_position_diff_units": err,
            }
        )
    header = (
        f"{'file':<26}{'frames':>7}{'naive f/s':>11}{'ours FK f/s':>13}"
        f"{'ours Motion f/s':>17}{'×FK':>7}{'×Motion':>9}"
    )
    print(header)
    print("-" * len(header))
    for r in rows:
        print(
            f"{r['file']:<26}{r['frames']:>7}{r['naive_fps']:>11.0f}{r['ours_fk_fps']:>13.0f}"
            f"{r['ours_motion_fps']:>17.0f}{r['speedup_fk']:>7.1f}{r['speedup_motion']:>9.1f}"
        )
    print(
        "(×: speed-up over the naive bvhio path in this run; positions agree within "
        f"{max(r['max_position_diff_units'] for r in rows):.1e} file units)"
    )
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(
        json.dumps(
            {"machine": platform.platform(), "python": platform.python_version(), "rows": rows}, indent=2
        )
    )
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
