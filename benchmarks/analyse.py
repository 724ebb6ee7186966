"""Swim analysis on the real smartwatch data: a library of all 18 shared swimmers' labelled
recordings (both Brunner folders, one ingest, one version), then ``analyse`` of every
recording (laps, turns, per-lap style). Skips itself without ../shared/data.

Side by side in one run, on the recording nearest 3 minutes: what ``analyse`` did until
the style model was stored (fit the model and its wrist check, then analyse: every call),
the stored model loaded and analysed, the same warm (model in hand), and the CLI end to end
(interpreter, imports, library, model, read, analyse; best of three).

Run: ``python benchmarks/analyse.py``. Prints tables, writes ``benchmarks/results/analyse.json``.
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from benchmarks._common import command_env, one_thread, record, table

one_thread()
from mocapdb.analysis.analyse import analyse  # noqa: E402  (after one_thread)
from mocapdb.analysis.style import StyleModel, style_model  # noqa: E402  (after one_thread)
from mocapdb.ingestion import ingest  # noqa: E402  (after one_thread)
from mocapdb.io.recording_files import read_recording  # noqa: E402  (after one_thread)
from mocapdb.query import Library  # noqa: E402  (after one_thread)

HERE = Path(__file__).resolve().parent
DATA = HERE.parents[1] / "shared" / "data"
FOLDERS = ("swim-imu-brunner2019", "swim-imu-brunner2019-more")


def _best(f, n: int = 3) -> float:
    out = []
    for _ in range(n):
        t = time.perf_counter()
        f()
        out.append(time.perf_counter() - t)
    return min(out)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=HERE / "results" / "analyse.json")
    args = ap.parse_args()
    if not (DATA / FOLDERS[0]).is_dir():
        print(f"skipped: no {DATA / FOLDERS[0]}")
        return
    swimmers = {
        d.name: sorted(d.glob("*.csv"))
        for f in FOLDERS
        if (DATA / f).is_dir()
        for d in sorted((DATA / f).iterdir())
    }
    swimmers = {k: v for k, v in swimmers.items() if v}
    files = [f for fs in swimmers.values() for f in fs]
    labels = {str(f): {"subject": name} for name, fs in swimmers.items() for f in fs}
    with tempfile.TemporaryDirectory() as tmp:
        lib_path = Path(tmp) / "lib"
        t = time.perf_counter()
        report = ingest(lib_path, files, None, None, format="brunner2019", labels=labels)
        ingest_s = time.perf_counter() - t
        lib = Library(lib_path)
        recs = {f: read_recording(f, format="brunner2019") for f in files}
        spans = {f: float(r.t[-1] - r.t[0]) for f, r in recs.items()}
        probe = min(files, key=lambda f: abs(spans[f] - 180.0))
        rec = recs[probe]

        def fit_then_analyse() -> None:  # until the model was stored: every analyse did this
            analyse(lib, rec, model=StyleModel.fit(lib))

        def load_then_analyse() -> None:
            analyse(Library(lib_path), rec, model=style_model(Library(lib_path))[0])

        model = style_model(lib)[0]
        env = command_env(str(HERE.parent))
        cmd = [
            sys.executable,
            "-m",
            "mocapdb",
            "analyse",
            str(lib_path),
            str(probe),
            "--format",
            "brunner2019",
        ]
        subprocess.run(cmd, check=True, env=env, capture_output=True)  # bytecode cached
        side = {
            "recording": probe.name,
            "minutes": round(spans[probe] / 60, 2),
            "fit_then_analyse_s": round(_best(fit_then_analyse, 1), 3),
            "stored_model_then_analyse_s": round(_best(load_then_analyse), 3),
            "warm_analyse_s": round(_best(lambda: analyse(lib, rec, model=model)), 4),
            "cli_s": round(_best(lambda: subprocess.run(cmd, check=True, env=env, capture_output=True)), 3),
        }
        side["speed-up"] = round(side["fit_then_analyse_s"] / side["stored_model_then_analyse_s"], 1)
        rows = []
        for name, fs in swimmers.items():
            for f in fs:
                t = time.perf_counter()
                out = analyse(lib, recs[f], model=model)
                seconds = time.perf_counter() - t
                rows.append(
                    {
                        "swimmer": name,
                        "file": f.name,
                        "minutes": spans[f] / 60,
                        "seconds": seconds,
                        "laps": len(out["laps"]),
                    }
                )
    hours = sum(r["minutes"] for r in rows) / 60
    total = sum(r["seconds"] for r in rows)
    summary = {
        "swimmers": len(swimmers),
        "recordings": len(rows),
        "hours_of_recording": round(hours, 3),
        "analyse_s": round(total, 3),
        "hours_per_second": round(hours / total, 3),
        "median_ms_per_recording": round(1e3 * float(np.median([r["seconds"] for r in rows])), 2),
        "library_segments": model.segments,
        "ingest_s": round(ingest_s, 3),
        "ingest_style_model_s": round(report.seconds.get("style_model", float("nan")), 3),
    }
    print(
        table(
            [side],
            [
                ("recording", "recording", ""),
                ("minutes", "min", ".2f"),
                ("fit_then_analyse_s", "fit+analyse s", ".3f"),
                ("stored_model_then_analyse_s", "stored+analyse s", ".3f"),
                ("speed-up", "x", ".1f"),
                ("warm_analyse_s", "warm s", ".4f"),
                ("cli_s", "CLI s", ".3f"),
            ],
        )
    )
    print(summary)
    record("analyse", {"summary": summary, "side_by_side": side, "rows": rows}, args.out)


if __name__ == "__main__":
    main()
