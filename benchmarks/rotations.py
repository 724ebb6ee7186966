"""The rotation kernels every stage runs, against the whole-array numpy path and scipy.

For stacks of 3.6k to 1M rotations (a 30-s clip of one bone to a long recording of all
bones), the median time of: the quaternion product and the rotation of vectors as mocapdb
runs them (in blocks of :data:`mocapdb.core.rotations.BLOCK` along the first axis), the same
written-out products over the whole array at once (mocapdb's code before, and what a numpy
user writes), and scipy's ``Rotation`` composition and ``apply`` (what a user would pick
instead; the time includes building the ``Rotation`` objects, which normalise). And the
norm over the last axis: ``vec_norm`` against ``np.linalg.norm(v, axis=-1)``. Every result
is checked equal to the whole-array one (bit for bit) before it is timed. One thread.

Run: ``python -m benchmarks.rotations``. Prints a table, writes
``benchmarks/results/rotations.json``.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from benchmarks._common import one_thread, record, table

one_thread()

import numpy as np  # noqa: E402
from scipy.spatial.transform import Rotation  # noqa: E402

from mocapdb.core import rotations as R  # noqa: E402

SIZES = (3_600, 50_400, 200_000, 1_000_000)


def _median_s(fn, args: tuple, repeat: int) -> float:
    fn(*args)
    times = []
    for _ in range(repeat):
        t = time.perf_counter()
        fn(*args)
        times.append(time.perf_counter() - t)
    return float(np.median(times))


def _whole(fn):
    """``fn`` with blocks larger than any array: the whole-array path."""

    def run(*args):
        saved = R.BLOCK
        R.BLOCK = 1 << 62
        try:
            return fn(*args)
        finally:
            R.BLOCK = saved

    return run


def _numpy_norm(v: np.ndarray) -> np.ndarray:
    return np.linalg.norm(v, axis=-1)


def _scipy_mul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return (Rotation.from_quat(a, scalar_first=True) * Rotation.from_quat(b, scalar_first=True)).as_quat(
        scalar_first=True
    )


def _scipy_apply(a: np.ndarray, v: np.ndarray) -> np.ndarray:
    return Rotation.from_quat(a, scalar_first=True).apply(v)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument(
        "--sizes", default=",".join(map(str, SIZES)), help="rotations per stack (comma-separated)"
    )
    ap.add_argument("--repeat", type=int, default=21)
    ap.add_argument("--out", type=Path, default=None)
    args = ap.parse_args()
    rng = np.random.default_rng(0)
    rows = []
    for n in (int(x) for x in args.sizes.split(",")):
        a = R.quat_normalize(rng.normal(size=(n, 4)))
        b = R.quat_normalize(rng.normal(size=(n, 4)))
        v = rng.normal(size=(n, 3))
        repeat = max(3, args.repeat * 50_000 // max(n, 50_000))
        for op, ours, whole, scipy_fn, args_ in (
            ("quat_mul", R.quat_mul, _whole(R.quat_mul), _scipy_mul, (a, b)),
            ("quat_apply", R.quat_apply, _whole(R.quat_apply), _scipy_apply, (a, v)),
            ("vec_norm", R.vec_norm, _numpy_norm, None, (v,)),
        ):
            np.testing.assert_array_equal(ours(*args_), whole(*args_))
            row = {"op": op, "n": n}
            row["ours_ms"] = 1e3 * _median_s(ours, args_, repeat)
            row["whole_ms"] = 1e3 * _median_s(whole, args_, repeat)
            row["scipy_ms"] = 1e3 * _median_s(scipy_fn, args_, repeat) if scipy_fn else None
            row["x_whole"] = row["whole_ms"] / row["ours_ms"]
            row["x_scipy"] = row["scipy_ms"] / row["ours_ms"] if scipy_fn else None
            rows.append(row)
    print(f"blocks of {R.BLOCK} elements along the first axis; median of {args.repeat}+ runs; one thread")
    print(
        table(
            rows,
            [
                ("op", "op", ""),
                ("n", "rotations", ","),
                ("ours_ms", "ours ms", ".3f"),
                ("whole_ms", "whole array ms", ".3f"),
                ("x_whole", "× faster", ".2f"),
                ("scipy_ms", "scipy ms", ".3f"),
                ("x_scipy", "× scipy", ".1f"),
            ],
        )
    )
    print("(vec_norm's 'whole array' column is np.linalg.norm(v, axis=-1); scipy has no such row)")
    record("rotations", {"block": R.BLOCK, "rows": rows}, args.out)


if __name__ == "__main__":
    main()
