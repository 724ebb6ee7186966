"""Swim analysis throughput on the real smartwatch data: a library of all five swimmers'
labelled recordings, then ``analyse`` of every recording (laps, turns, per-lap style).
Skips itself without ../shared/data.

Run: ``python benchmarks/analyse.py``. Prints a table, writes ``benchmarks/results/analyse.json``.
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import numpy as np

from benchmarks._common import one_thread, record, table

one_thread()
from mocapdb.analysis.analyse import analyse  # noqa: E402  (after one_thread)
from mocapdb.analysis.style import StyleModel  # noqa: E402  (after one_thread)
from mocapdb.ingestion import ingest  # noqa: E402  (after one_thread)
from mocapdb.io.recording_files import read_recording  # noqa: E402  (after one_thread)
from mocapdb.query import Library  # noqa: E402  (after one_thread)

HERE = Path(__file__).resolve().parent
DATA = HERE.parents[1] / "shared" / "data" / "swim-imu-brunner2019"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=HERE / "results" / "analyse.json")
    args = ap.parse_args()
    if not DATA.is_dir():
        print(f"skipped: no {DATA}")
        return
    swimmers = {d.name: sorted(d.glob("*.csv")) for d in sorted(DATA.iterdir()) if d.is_dir()}
    with tempfile.TemporaryDirectory() as tmp:
        t = time.perf_counter()
        for name, files in swimmers.items():
            ingest(Path(tmp) / "lib", files, None, name, format="brunner2019")
        ingest_s = time.perf_counter() - t
        t = time.perf_counter()
        lib = Library(Path(tmp) / "lib")
        model = StyleModel.fit(lib)
        open_s = time.perf_counter() - t
        # the wrist check's classifier is learnt at the first one-watch recording
        t = time.perf_counter()
        analyse(lib, read_recording(swimmers[next(iter(swimmers))][0], format="brunner2019"), model=model)
        first_s = time.perf_counter() - t
        rows = []
        for name, files in swimmers.items():
            for f in files:
                rec = read_recording(f, format="brunner2019")
                t = time.perf_counter()
                out = analyse(lib, rec, model=model)
                seconds = time.perf_counter() - t
                span = float(rec.t[-1] - rec.t[0])
                rows.append(
                    {
                        "swimmer": name,
                        "file": f.name,
                        "minutes": span / 60,
                        "seconds": seconds,
                        "laps": len(out["laps"]),
                    }
                )
    hours = sum(r["minutes"] for r in rows) / 60
    total = sum(r["seconds"] for r in rows)
    summary = {
        "recordings": len(rows),
        "hours_of_recording": round(hours, 3),
        "analyse_s": round(total, 3),
        "hours_per_second": round(hours / total, 3),
        "median_ms_per_recording": round(1e3 * float(np.median([r["seconds"] for r in rows])), 2),
        "library_segments": model.segments,
        "library_open_and_fit_s": round(open_s, 3),
        "first_recording_with_wrist_check_fit_s": round(first_s, 3),
        "ingest_s": round(ingest_s, 3),
    }
    print(
        table(
            rows[:8],
            [
                ("swimmer", "swimmer", ""),
                ("file", "file", ""),
                ("minutes", "min", ".1f"),
                ("seconds", "s", ".3f"),
                ("laps", "laps", "d"),
            ],
        )
    )
    print(summary)
    record("analyse", {"summary": summary, "rows": rows}, args.out)


if __name__ == "__main__":
    main()
