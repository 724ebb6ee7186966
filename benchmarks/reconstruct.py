"""Reconstruction speed and memory vs recording length, and what the sequential options
cost.

1. Length sweep: six WAA-006 sensors at 333 Hz, 10 s to 30 min of crawl, reconstructed
   with the default options (load, trunk, segment, match, reconstruct, resample, write
   BVH and Parquet), each length in a fresh process: seconds per second of recording
   (should be constant: every stage is linear), multiple of real time, warm (the
   reconstruction alone, again in the same process: the median of three), peak memory
   above the process's start (imports and the library's open included), and of it what
   the recording itself adds (read, reconstruct, write, above the opened library); time
   and memory fitted against length (exponent; 1 is linear). With ``--before REV`` the
   same cases run on the code of git revision REV too (its tree exported beside), one
   after the other in this run, and the CLI end to end (start-up, read, reconstruct,
   write BVH) of the options length on both.
2. Options at one length: the default (fusion trunk, exact integrator), the ``tilt``
   trunk (no filter loop) and the paper's first-order integrator (a loop per sample).
3. The same recording against the library grown to a million arm segments
   (:mod:`mocapdb.ingestion.grow`), indexes memory-mapped: the first call and a second one.

Run: ``python benchmarks/reconstruct.py [--lengths 10,30,60,180,600,1800] [--before REV]``.
Prints tables, writes ``benchmarks/results/reconstruct.json``.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from benchmarks._common import export_tree, in_fresh_process, one_thread, record, table

one_thread()

#: Longest recording (s) whose heap peak is also traced.
TRACED_UP_TO = 600.0

OPTIONS = {
    "default (fusion trunk, exact)": {},
    "tilt trunk, exact": {"trunk": "tilt"},
    "fusion trunk, paper integrator": {"integrator": "paper"},
}


def case(work: str, recording: str, options: str, tree: str = "") -> dict:
    """Reconstruct one recording against the library in ``work/lib``, timed by stage (with
    the mocapdb of source ``tree``, default this one)."""
    if tree:
        sys.path.insert(0, tree)
    from benchmarks._common import peak_rss_mb, reset_peak, rss_mb
    from mocapdb.io.recording_files import read_recording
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
    t1 = time.perf_counter()
    if hasattr(lib, "reconstruct_to"):  # streamed window by window to its files, as the CLI
        report, _ = lib.reconstruct_to(
            rec, Path(work) / "out.bvh", Path(work) / "out.parquet", **OPTIONS[options]
        )
        writing = time.perf_counter() - t1 - sum(report["seconds"].values())  # what is left is writing
    else:  # before windows: whole, then written
        res = lib.reconstruct(rec, **OPTIONS[options])
        t2 = time.perf_counter()
        res.to_bvh(Path(work) / "out.bvh")
        res.to_parquet(Path(work) / "out.parquet")
        report, writing = res.report, time.perf_counter() - t2
        del res
    stages = {"load": load, **report["seconds"], "write": writing}
    seconds = float(rec.t[-1] - rec.t[0])
    total = sum(stages.values())
    recording_peak = peak_rss_mb() - opened
    again = []
    for _ in range(3):  # warm: the reconstruction alone, in a process that has done one
        t2 = time.perf_counter()
        lib.reconstruct(rec, **OPTIONS[options])
        again.append(time.perf_counter() - t2)
    warm = sorted(again)[1]
    process_peak = peak_rss_mb()  # the process's peak: before the traced pass below adds its own
    samples = rec.n_samples
    del rec
    cli_peak = _cli_peak_mb(work, recording, tree)
    # traced (tracemalloc slows every allocation: two minutes for 30 min of recording) up to
    # TRACED_UP_TO seconds of recording
    traced = _traced_peak_mb(lib, recording, options, Path(work)) if seconds <= TRACED_UP_TO else None
    import mocapdb

    return {
        "tree": "before" if tree else "this",
        "code": str(Path(mocapdb.__file__).parent),
        "warm_s": warm,
        "x_warm": seconds / warm,
        "library_open_mb": round(opened - before, 1),  # after the imports: the opened library
        "recording_peak_mb": round(recording_peak, 1),  # read, reconstruct, write: above all that
        "traced_peak_mb": None
        if traced is None
        else round(traced, 1),  # the same, as the heap's peak (no allocator slack)
        "process_peak_mb": process_peak,
        "cli_peak_mb": cli_peak,  # `mocapdb reconstruct` with --parquet: its whole peak RSS
        "seconds": round(seconds, 2),
        "samples": samples,
        "options": options,
        "stages_s": {k: round(v, 4) for k, v in stages.items()},
        "total_s": total,
        "s_per_s": total / seconds,
        "x_real_time": seconds / total,
    }


def _cli_peak_mb(work: str, recording: str, tree: str = "") -> float:
    """Peak RSS (MB) of ``mocapdb reconstruct LIB REC --out --parquet`` in its own process:
    its own ``VmHWM`` at exit (a child's ``ru_maxrss`` would count the forking parent's
    pages, which Linux carries over the exec)."""
    import subprocess

    from benchmarks._common import command_env

    env = command_env(tree or str(Path(__file__).resolve().parents[1]))
    out = Path(work) / "peak"
    argv = ["mocapdb", "reconstruct", str(Path(work) / "lib"), recording]
    argv += ["--out", str(out.with_suffix(".bvh")), "--parquet", str(out.with_suffix(".parquet"))]
    probe = (
        "import runpy, sys\n"
        f"sys.argv = {argv!r}\n"
        "try:\n    runpy.run_module('mocapdb', run_name='__main__')\n"
        "finally:\n"
        "    hwm = [l for l in open('/proc/self/status') if l.startswith('VmHWM')][0].split()[1]\n"
        "    print('VmHWM', hwm, file=sys.stderr)\n"
    )
    done = subprocess.run([sys.executable, "-c", probe], env=env, cwd=work, capture_output=True, text=True)
    line = next(x for x in reversed(done.stderr.splitlines()) if x.startswith("VmHWM"))
    if done.returncode != 0:
        raise RuntimeError(done.stderr[-500:])
    return round(int(line.split()[1]) / 1024, 1)


def _traced_peak_mb(lib, recording: str, options: str, work: Path) -> float:
    """Peak of what Python and numpy hold (tracemalloc: arrays and objects, not Arrow's own
    buffers or the allocator's free memory) while reading, reconstructing and writing the
    recording once more, MB; the recording's own arrays included."""
    import tracemalloc

    from mocapdb.io.recording_files import read_recording

    tracemalloc.start()
    try:
        rec = read_recording(recording)
        res = lib.reconstruct(rec, **OPTIONS[options])
        res.to_bvh(work / "out.bvh")
        res.to_parquet(work / "out.parquet")
        return tracemalloc.get_traced_memory()[1] / 1e6
    finally:
        tracemalloc.stop()


def case_cli(work: str, recording: str, tree: str = "") -> dict:
    """``python -m mocapdb reconstruct`` of one recording, wall time from the shell's view:
    start-up, imports, read, reconstruct, BVH written (the best of three, bytecode cached:
    :func:`~benchmarks._common.command_env`)."""
    import subprocess

    from benchmarks._common import command_env

    env = command_env(tree or str(Path(__file__).resolve().parents[1]))
    cmd = [sys.executable, "-m", "mocapdb", "reconstruct", str(Path(work) / "lib"), recording]
    walls = []
    for _ in range(4):  # the first writes the bytecode cache: not counted
        t = time.perf_counter()
        # run from the work folder: a checkout's own package must not shadow ``tree``
        subprocess.run(
            [*cmd, "--out", str(Path(work) / "cli.bvh")], check=True, env=env, cwd=work, capture_output=True
        )
        walls.append(time.perf_counter() - t)
    walls = walls[1:]
    t = time.perf_counter()
    subprocess.run([sys.executable, "-c", "import mocapdb.cli, mocapdb.query"], check=True, env=env, cwd=work)
    startup = time.perf_counter() - t
    return {"tree": "before" if tree else "this", "wall_s": min(walls), "startup_s": startup}


def _fit(x: list[float], y: list[float]) -> float:
    """Exponent p of y ∝ x^p (least squares in log–log; NaN with fewer than two points)."""
    import numpy as np

    if len(x) < 2:
        return float("nan")
    return float(np.polyfit(np.log(x), np.log(np.maximum(y, 1e-9)), 1)[0])


def case_grown(library: str, recording: str) -> dict:
    """Reconstruct one recording against a grown library, memory-mapped: the first call
    (opens the indexes, reads the segment ids) and a second one."""
    from mocapdb.io.recording_files import read_recording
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
        "rows_read": lib.rows_read,
        "first_s": cold,
        "again_s": warm,
        "x_real_time": seconds / warm,
        "kinds": sorted({i.kind for i in lib._indexes.values()}),
        "matches_grown": sum(s.startswith("grown-") for s in first.segment_ids["l_arm"]),
    }


def main() -> None:
    from mocapdb.ingestion import ingest
    from mocapdb.io.recording_files import write_recording
    from mocapdb.signals.simulate import simulate
    from mocapdb.synth.library import random_subject, write_library
    from mocapdb.synth.swimmer import synthesize

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument(
        "--lengths", default="10,60,180,600,1800,3600", help="recording lengths, s (comma-separated)"
    )
    ap.add_argument("--before", default=None, help="also run the sweep on this git revision's code")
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
    before_tree = export_tree(args.before, work / "before") if args.before else ""
    sweep, before = [], []
    for s in lengths:
        r = in_fresh_process(case, str(work), str(files[s]), "default (fusion trunk, exact)")
        sweep.append(r)
        line = (
            f"  {s:>6g} s: {r['total_s']:.2f} s, {r['x_real_time']:.0f}× real time, warm "
            f"{r['x_warm']:.0f}×, peak {r['peak_mb']:.0f} MB (the recording's {r['recording_peak_mb']:.0f})"
        )
        if before_tree:
            b = in_fresh_process(case, str(work), str(files[s]), "default (fusion trunk, exact)", before_tree)
            before.append(b)
            line += (
                f"; {args.before}: {b['total_s']:.2f} s, warm {b['x_warm']:.0f}×, peak {b['peak_mb']:.0f} MB"
            )
        print(line)
    cli = [case_cli(str(work), str(files[args.options_at]))]
    if before_tree:
        cli.append(case_cli(str(work), str(files[args.options_at]), before_tree))
    for c in cli:
        c["seconds"] = args.options_at
        c["x_real_time"] = args.options_at / c["wall_s"]
    options = [in_fresh_process(case, str(work), str(files[args.options_at]), o) for o in OPTIONS]
    spread = max(r["s_per_s"] for r in sweep) / min(r["s_per_s"] for r in sweep)
    length = [r["seconds"] for r in sweep]
    exponent = _fit(length, [r["total_s"] for r in sweep])  # time ∝ length^p: p = 1 is linear growth
    warm_exponent = _fit(length, [r["warm_s"] for r in sweep])
    memory_exponent = _fit(length, [r["recording_peak_mb"] for r in sweep])
    # past one window (60 s) memory should stop growing with length
    past = [r for r in sweep if r["seconds"] > 90]
    window_exponent = _fit([r["seconds"] for r in past], [r["recording_peak_mb"] for r in past])
    cli_exponent = _fit([r["seconds"] for r in past], [r["cli_peak_mb"] for r in past])
    # memory growth per minute of recording (the two longest), against the output's own size
    # per minute: rotations (14 bones × 4 × 8 bytes) at 100 frames a second
    long = sorted(sweep, key=lambda r: r["seconds"])[-2:]
    growth = (long[1]["recording_peak_mb"] - long[0]["recording_peak_mb"]) / (
        (long[1]["seconds"] - long[0]["seconds"]) / 60
    )
    traced = sorted((r for r in sweep if r["traced_peak_mb"] is not None), key=lambda r: r["seconds"])
    traced_exponent = _fit([r["seconds"] for r in traced], [r["traced_peak_mb"] for r in traced])
    traced_growth = (
        (traced[-1]["traced_peak_mb"] - traced[-2]["traced_peak_mb"])
        / ((traced[-1]["seconds"] - traced[-2]["seconds"]) / 60)
        if len(traced) > 1
        else float("nan")
    )
    output_per_minute = 100 * 60 * 14 * 4 * 8 / 1e6
    print("length sweep (default options):")
    cols = [
        ("seconds", "recording s", ".0f"),
        ("samples", "samples", "d"),
        ("total_s", "total s", ".3f"),
        ("s_per_s", "ms per s", ".2f"),
        ("x_real_time", "× real time", ".0f"),
        ("x_warm", "× real time warm", ".0f"),
        ("peak_mb", "peak MB", ".0f"),
        ("recording_peak_mb", "of it the recording's", ".0f"),
        ("traced_peak_mb", "traced heap peak", ".0f"),
        ("cli_peak_mb", "CLI peak RSS MB", ".0f"),
    ]
    print(table([{**r, "s_per_s": r["s_per_s"] * 1e3} for r in sweep], cols))
    if before:
        print(f"the same on {args.before}:")
        print(table([{**r, "s_per_s": r["s_per_s"] * 1e3} for r in before], cols))
    print(
        f"time per second of recording: max / min = {spread:.2f}; time ∝ length^{exponent:.2f}, warm "
        f"∝ length^{warm_exponent:.2f}; the recording's memory ∝ length^{memory_exponent:.2f}, "
        f"{growth:.1f} MB per minute (the output's rotations: {output_per_minute:.1f} MB per minute); "
        f"the traced heap peak ∝ length^{traced_exponent:.2f}, {traced_growth:.1f} MB per minute; "
        f"past one window the recording's memory ∝ length^{window_exponent:.2f}, the CLI's peak RSS "
        f"∝ length^{cli_exponent:.2f}"
    )
    print(
        table(
            cli,
            [
                ("tree", "code", "s"),
                ("wall_s", "CLI wall s", ".2f"),
                ("startup_s", "of it start-up s", ".2f"),
                ("x_real_time", "× real time", ".0f"),
            ],
        )
    )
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

        from mocapdb.ingestion.grow import grow_library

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
    data = {
        "sweep": sweep,
        "before": before,
        "before_rev": args.before,
        "cli": cli,
        "spread": spread,
        "exponent": exponent,
        "warm_exponent": warm_exponent,
        "memory_exponent": memory_exponent,
        "memory_exponent_past_one_window": window_exponent,
        "cli_peak_exponent_past_one_window": cli_exponent,
        "memory_mb_per_minute": growth,
        "traced_exponent": traced_exponent,
        "traced_mb_per_minute": traced_growth,
        "output_mb_per_minute": output_per_minute,
        "options": options,
        "grown": grown,
    }
    record("reconstruct", data, args.out)


if __name__ == "__main__":
    main()
