"""Wall time of ``mocapdb`` commands from the shell's view (interpreter start-up, imports,
the work, exit), best of ``--repeat`` runs each, on this tree and with ``--before REV`` on
git revision REV's code too (its tree exported beside, run one after the other in this
run), so that what a command costs before it does anything is measured, not guessed.

The commands: the listing (``--help``) and ``--version``, which do nothing; ``info`` of a
10-s synthetic clip; ``versions`` and ``verify`` of a small library; ``reconstruct`` of a
60-s six-sensor recording against it. Floors beside them: the bare interpreter, and
importing the third-party libraries that ``reconstruct`` needs (numpy, pyarrow's Parquet
reader and compute functions, faiss, filelock) and nothing of ours; those with Delta Lake,
which it imported until cf1c34d; and those it needed until c7e0abd (scipy's linear algebra
and ndimage, pyarrow's datasets, which load pandas, besides).

Run: ``python -m benchmarks.cli_startup [--before REV] [--repeat 5]``. Prints a table,
writes ``benchmarks/results/cli_startup.json``.
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from benchmarks._common import command_env, export_tree, one_thread, record, table

one_thread()

#: What ``reconstruct`` imports from other projects: the floor under its start-up.
THIRD_PARTY = "import numpy, pyarrow.parquet, pyarrow.compute, faiss, filelock"
#: The same with Delta Lake, which every command imported until cf1c34d (reads now list a
#: version's files from its records; only writes and ``verify`` open a Delta log).
THIRD_PARTY_DELTA = THIRD_PARTY + ", deltalake"
#: What a reconstruction imported until c7e0abd: scipy's linear algebra and ndimage, and
#: pyarrow's datasets, which load pandas.
THIRD_PARTY_BEFORE = (
    "import numpy, scipy.linalg, scipy.ndimage, pyarrow.dataset, pyarrow.parquet, deltalake, faiss, filelock"
)


def commands(work: Path) -> dict[str, list[str]]:
    """Name → argv after ``python``, run in ``work``."""
    cli = ["-m", "mocapdb"]
    return {
        "python -c pass": ["-c", "pass"],
        "third-party imports of reconstruct": ["-c", THIRD_PARTY],
        "the same with deltalake (until cf1c34d)": ["-c", THIRD_PARTY_DELTA],
        "the same until c7e0abd (scipy, pandas)": ["-c", THIRD_PARTY_BEFORE],
        "mocapdb --help": [*cli, "--help"],
        "mocapdb --version": [*cli, "--version"],
        "mocapdb info (10-s clip)": [*cli, "info", "clip.bvh"],
        "mocapdb versions": [*cli, "versions", "lib"],
        "mocapdb verify": [*cli, "verify", "lib"],
        "mocapdb reconstruct (60 s)": [*cli, "reconstruct", "lib", "swim.parquet", "--out", "out.bvh"],
    }


def best_wall(argv: list[str], work: Path, tree: str, repeat: int) -> float:
    """The shortest of ``repeat`` wall times (s) of ``python argv`` in ``work``, after one
    run that caches the modules' bytecode (:func:`~benchmarks._common.command_env`)."""
    env = command_env(tree)
    subprocess.run([sys.executable, *argv], check=True, env=env, cwd=work, capture_output=True)
    walls = []
    for _ in range(repeat):
        t = time.perf_counter()
        # run from the work folder: a checkout's own package must not shadow ``tree``
        subprocess.run([sys.executable, *argv], check=True, env=env, cwd=work, capture_output=True)
        walls.append(time.perf_counter() - t)
    return min(walls)


def _prepare(work: Path) -> None:
    """A small library (two subjects, lying and standing), a 10-s clip and a 60-s swim."""
    from mocapdb.ingestion import ingest
    from mocapdb.io.bvh_writer import write_bvh
    from mocapdb.io.recording_files import write_recording
    from mocapdb.signals.simulate import simulate
    from mocapdb.synth.library import random_subject, write_library
    from mocapdb.synth.swimmer import synthesize

    entries = write_library(work / "ground", subjects=2, conditions=("lying", "standing"), seconds=20)
    for e in entries:
        ingest(work / "lib", [work / "ground" / e["bvh"]], e["condition"], e["subject"])
    write_bvh(
        synthesize(random_subject("crawl", seed=3), "lying", seconds=10, seed=3).motion, work / "clip.bvh"
    )
    swim = synthesize(random_subject("crawl", seed=77), "underwater", seconds=60, seed=7)
    write_recording(simulate(swim.motion, "waa006", seed=1), work / "swim.parquet")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--before", default=None, help="also time the commands on this git revision's code")
    ap.add_argument("--repeat", type=int, default=5, help="runs per command and tree (the best is kept)")
    ap.add_argument("--out", type=Path, default=None)
    args = ap.parse_args()
    work = Path(tempfile.mkdtemp())
    _prepare(work)
    this = str(Path(__file__).resolve().parents[1])
    before = export_tree(args.before, work / "before") if args.before else None
    rows = []
    for name, argv in commands(work).items():
        row = {"command": name, "this_s": best_wall(argv, work, this, args.repeat)}
        if before:
            row["before_s"] = best_wall(argv, work, before, args.repeat)
            row["x_faster"] = row["before_s"] / row["this_s"]
        rows.append(row)
        print(
            f"  {name}: {row['this_s']:.3f} s"
            + (f" ({args.before}: {row['before_s']:.3f} s)" if before else "")
        )
    columns = [("command", "command", ""), ("this_s", "this tree s", ".3f")]
    if before:
        columns += [("before_s", f"{args.before} s", ".3f"), ("x_faster", "× faster", ".2f")]
    print(table(rows, columns))
    record("cli_startup", {"before_rev": args.before, "repeat": args.repeat, "rows": rows}, args.out)


if __name__ == "__main__":
    main()
