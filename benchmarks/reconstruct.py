"""Reconstruction speed and memory vs recording length, and what the sequential options
cost.

1. Length sweep: six WAA-006 sensors at 333 Hz, 10 s to 10 min of crawl, reconstructed
   with the default options (load, trunk, segment, match, reconstruct, resample, write
   BVH and Parquet), each length in a fresh process: seconds per second of recording
   (should be constant: every stage is linear), multiple of real time, peak memory above
   the process's start (imports and the library's open included), and of it what the
   recording itself adds (read, reconstruct, write, above the opened library).
2. Options at one length: the default (fusion trunk, exact integrator), the ``tilt``
   trunk (no filter loop) and the paper's first-order integrator (a loop per sample).
3. The same recording against the library grown to a million arm segments
   (:mod:`mocapdb.large`), indexes memory-mapped: the first call and a second one.

Run: ``python benchmarks/reconstruct.py [--lengths 10,30,60,180,600]``. Prints tables,
writes ``benchmarks/results/reconstruct.json``.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from benchmarks._common import in_fresh_process, one_thread, record, table

one_thread()

OPTIONS = {
    "default (fusion trunk, exact)": {},
    "tilt trunk, exact": {"trunk": "tilt"},
    "fusion trunk, paper integrator": {"integrator": "paper"},
}


def case(work: str, recording: str, options: str) -> dict:
    """Reconstruct one recording against the library in ``work/lib``, timed by stage."""
    from benchmarks._common import peak_rss_mb, reset_peak, rss_mb
    from mocapdb.imu import read_recording
    from mocapdb.query import Library

    before = rss_mb()
    lib = Library(Path(work) / "lib")
    warm = read_recording(Path(work) / "warm.parquet")
    lib.reconstruct(warm)  # indexes and the library's clips read once, as in a long session
    del warm
    opened = rss_mb()
    reset_peak()
    t0 = time.perf_counter()
    rec = read_recording(recording)
    load = time.perf_counter() - t0
    res = lib.reconstruct(rec, **OPTIONS[options])
    t1 = time.perf_counter()
    res.to_bvh(Path(work) / "out.bvh")
    res.to_parquet(Path(work) / "out.parquet")
    stages = {"load": load, **res.report["seconds"], "write": time.perf_counter() - t1}
    seconds = float(rec.t[-1] - rec.t[0])
    total = sum(stages.values())
    recording_peak = peak_rss_mb() - opened
    return {
        "library_open_mb": round(opened - before, 1),  # after the imports: the opened library
        "recording_peak_mb": round(recording_peak, 1),  # read, reconstruct, write: above all that
        "seconds": round(seconds, 2),
        "samples": rec.n_samples,
        "options": options,
        "stages_s": {k: round(v, 4) for k, v in stages.items()},
        "total_s": total,
        "s_per_s": total / seconds,
        "x_real_time": seconds / total,
    }


def case_grown(library: str, recording: str) -> dict:
    """Reconstruct one recording against a grown library, memory-mapped: the first call
    (opens the indexes, reads the segment ids) and a second one."""
    from mocapdb.imu import read_recording
    from mocapdb.query import Library

    rec = read_recording(recording)
    t = time.perf_counter()
    lib = Library(library, mmap=True)
    first = lib.reconstruct(rec)
    cold = time.perf_counter() - t
    t = time.perf_counter()
    lib.reconstruct(rec)
    warm = time.perf_counter() - t
    seconds = float(rec.t[-1] - rec.t[0])
    return {
        "seconds": round(seconds, 2),
        "segments": len(lib.segments),
        "rows_read": lib.segments.loaded,
        "first_s": cold,
        "again_s": warm,
        "x_real_time": seconds / warm,
        "kinds": sorted({i.kind for i in lib._indexes.values()}),
        "matches_grown": sum(s.startswith("grown-") for s in first.segment_ids["l_arm"]),
    }


def main() -> None:
    from mocapdb.imu import write_recording
    from mocapdb.ingest import ingest
    from mocapdb.simulate import simulate
    from mocapdb.synth import random_subject, synthesize, write_library

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--lengths", default="10,30,60,180,600", help="recording lengths, s (comma-separated)")
    ap.add_argument("--options-at", type=float, default=60.0, help="length of the options comparison, s")
    ap.add_argument(
        "--grown",
        type=int,
        default=1_000_000,
        help="also reconstruct against the library grown by this many arm segments (0: skip)",
    )
    ap.add_argument("--out", type=Path, default=None)
    args = ap.parse_args()
    lengths = [float(x) for x in args.lengths.split(",")]
    work = Path(tempfile.mkdtemp())
    entries = write_library(work / "ground", subjects=3, conditions=("lying", "standing"), seconds=20)
    for e in entries:
        ingest(work / "lib", [work / "ground" / e["bvh"]], e["condition"], e["subject"])
    files = {}
    for s in sorted({*lengths, args.options_at, 5.0}):
        swim = synthesize(random_subject("crawl", seed=77), "underwater", seconds=s, seed=7)
        name = "warm" if s == 5.0 else f"swim_{s:g}"
        files[s] = write_recording(simulate(swim.motion, "waa006", seed=1), work / f"{name}.parquet")
    sweep = []
    for s in lengths:
        r = in_fresh_process(case, str(work), str(files[s]), "default (fusion trunk, exact)")
        sweep.append(r)
        print(
            f"  {s:>6g} s: {r['total_s']:.2f} s, {r['x_real_time']:.0f}× real time, "
            f"peak {r['peak_mb']:.0f} MB"
        )
    options = [in_fresh_process(case, str(work), str(files[args.options_at]), o) for o in OPTIONS]
    spread = max(r["s_per_s"] for r in sweep) / min(r["s_per_s"] for r in sweep)
    import numpy as np

    length = np.array([r["seconds"] for r in sweep])
    total = np.array([r["total_s"] for r in sweep])
    # time ∝ length^p: p = 1 is linear growth
    exponent = float(np.polyfit(np.log(length), np.log(total), 1)[0]) if len(sweep) > 1 else float("nan")
    print("length sweep (default options):")
    cols = [
        ("seconds", "recording s", ".0f"),
        ("samples", "samples", "d"),
        ("total_s", "total s", ".3f"),
        ("s_per_s", "ms per s", ".2f"),
        ("x_real_time", "× real time", ".0f"),
        ("peak_mb", "peak MB", ".0f"),
        ("recording_peak_mb", "of it the recording's", ".0f"),
    ]
    print(table([{**r, "s_per_s": r["s_per_s"] * 1e3} for r in sweep], cols))
    print(f"time per second of recording: max / min = {spread:.2f}; time ∝ length^{exponent:.2f}")
    names = list(options[0]["stages_s"])
    print(f"options at {args.options_at:g} s (stage seconds):")
    print(
        table(
            [{"options": r["options"], **r["stages_s"], "x": r["x_real_time"]} for r in options],
            [("options", "options", "s"), *[(n, n, ".3f") for n in names], ("x", "× real time", ".0f")],
        )
    )
    grown = None
    if args.grown:
        import shutil

        from mocapdb.large import grow_library

        shutil.copytree(work / "lib", work / "grown")
        t = time.perf_counter()
        grow_library(work / "grown", args.grown, parts=("l_arm", "r_arm"), conditions=("standing",))
        build = time.perf_counter() - t
        grown = in_fresh_process(case_grown, str(work / "grown"), str(files[args.options_at]))
        grown["grow_and_index_s"] = build
        print(
            f"against a library grown by {args.grown} arm segments ({grown['segments']} in all, "
            f"indexes {', '.join(grown['kinds'])}, memory-mapped): first reconstruction "
            f"{grown['first_s']:.2f} s, again {grown['again_s']:.2f} s "
            f"({grown['x_real_time']:.0f}× real time), {grown['rows_read']} segment rows read, "
            f"peak {grown['peak_mb']:.0f} MB; {grown['matches_grown']} l_arm matches are grown segments"
        )
    data = {"sweep": sweep, "spread": spread, "exponent": exponent, "options": options, "grown": grown}
    record("reconstruct", data, args.out)


if __name__ == "__main__":
    main()
