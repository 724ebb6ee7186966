"""Many recordings in one run: ``analyse LIB RECS...`` and ``reconstruct LIB RECS...
--out-dir DIR``, here or in a process pool or on Dask: the same outputs as one at a time, a
bad file reported and skipped while the rest finish."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from mocapdb.io.recording_files import write_recording
from mocapdb.signals.simulate import simulate
from mocapdb.synth.library import random_subject
from mocapdb.synth.swimmer import synthesize

from .conftest import run_cli
from .test_analyse import labelled  # noqa: F401  (the labelled library fixture)
from .test_query import library  # noqa: F401  (a small motion library)


@pytest.fixture(scope="module")
def swims(tmp_path_factory) -> list[Path]:
    d = tmp_path_factory.mktemp("swims")
    out = []
    for i, style in enumerate(("crawl", "backstroke")):
        m = synthesize(random_subject(style, seed=80 + i), "underwater", seconds=8, seed=80 + i).motion
        path = d / f"swim{i}.imu.parquet"
        write_recording(simulate(m, "waa006", seed=i), path)
        out.append(path)
    return out


def test_analyse_many_gives_each_recordings_own_analysis_and_skips_a_bad_one(labelled, tmp_path: Path):  # noqa: F811
    bad = tmp_path / "bad.csv"
    bad.write_text("t,ax\n0,1\n")
    files = [labelled["test"], bad, labelled["dir"] / "swimmer1.csv"]
    fmt = ("--format", labelled["map"])
    one = [json.loads(run_cli("analyse", labelled["lib"], f, *fmt, "--json").stdout) for f in files[::2]]
    for jobs in ("1", "2"):
        proc = run_cli("analyse", labelled["lib"], *files, *fmt, "--json", "--jobs", jobs)
        assert proc.returncode == 0, proc.stderr
        rows = json.loads(proc.stdout)["recordings"]
        assert [r["recording"] for r in rows] == [str(f) for f in files]
        assert "error" in rows[1] and "bad.csv" in rows[1]["error"]
        assert [r["laps"] for r in rows[::2]] == [o["laps"] for o in one]
        assert "skipped: " in proc.stderr and "bad.csv" in proc.stderr
    proc = run_cli("analyse", labelled["lib"], bad, bad, *fmt)
    assert proc.returncode == 2 and "no recording could be analysed" in proc.stderr


def test_reconstruct_many_into_a_folder_is_each_one_alone(library, swims: list[Path], tmp_path: Path):  # noqa: F811
    alone = tmp_path / "alone.bvh"
    assert run_cli("reconstruct", library, swims[0], "--out", alone).returncode == 0
    missing = tmp_path / "missing.imu.parquet"
    proc = run_cli("reconstruct", library, *swims, missing, "--out-dir", tmp_path / "out", "--jobs", "2")
    assert proc.returncode == 0, proc.stderr
    assert (tmp_path / "out" / "swim0.bvh").read_bytes() == alone.read_bytes()
    assert {p.name for p in (tmp_path / "out").iterdir()} == {
        f"swim{i}.{ext}" for i in (0, 1) for ext in ("bvh", "recon.parquet", "report.json")
    }
    assert "skipped: " in proc.stderr and "missing.imu.parquet" in proc.stderr
    report = json.loads((tmp_path / "out" / "swim1.report.json").read_text())
    assert set(report["parts"]) >= {"l_arm", "r_arm", "l_leg", "r_leg"}


def test_batch_arguments_are_checked_before_any_work(library, swims: list[Path], tmp_path: Path):  # noqa: F811
    twin = tmp_path / "other"
    twin.mkdir()
    (twin / swims[0].name).write_bytes(swims[0].read_bytes())
    cases = {
        ("--out", tmp_path / "x.bvh"): "need --out-dir",
        ("--out-dir", tmp_path / "o", "--out", tmp_path / "x.bvh"): "leave out --out",
        ("--out-dir", tmp_path / "o", "--scheduler", "tcp://127.0.0.1:1"): "needs --executor dask",
    }
    for extra, message in cases.items():
        proc = run_cli("reconstruct", library, *swims, *extra)
        assert proc.returncode == 2 and message in proc.stderr and proc.stderr.count("\n") == 1, proc.stderr
    proc = run_cli("reconstruct", library, swims[0], twin / swims[0].name, "--out-dir", tmp_path / "o")
    assert proc.returncode == 2 and "would both write swim0" in proc.stderr
    assert not (tmp_path / "o").exists()


def test_analyse_on_dask_is_analyse_here(labelled):  # noqa: F811
    files = [labelled["test"], labelled["dir"] / "swimmer2.csv"]
    fmt = ("--format", labelled["map"], "--json")
    here = json.loads(run_cli("analyse", labelled["lib"], *files, *fmt).stdout)
    proc = run_cli("analyse", labelled["lib"], *files, *fmt, "--executor", "dask", "--jobs", "2")
    assert proc.returncode == 0, proc.stderr
    assert json.loads(proc.stdout) == here


def test_an_out_dir_that_is_a_file_a_library_or_cannot_be_made_is_refused(library, swims, tmp_path):  # noqa: F811
    afile = tmp_path / "afile"
    afile.write_text("x")
    for out_dir, says in {
        afile: "is a file",
        afile / "sub": "cannot make",
        library: "inside the library",
    }.items():
        proc = run_cli("reconstruct", library, *swims, "--out-dir", out_dir)
        assert proc.returncode == 2 and says in proc.stderr and proc.stderr.count("\n") == 1, proc.stderr
    assert not list(Path(library).glob("*.bvh"))
    proc = run_cli("analyse", library, *swims, "--executor", "dask", "--scheduler", "garbage")
    assert proc.returncode == 2 and "is not a Dask scheduler address" in proc.stderr


def test_analyse_csv_has_a_row_per_lap_as_the_json_says(labelled, tmp_path: Path):  # noqa: F811
    import csv

    files = [labelled["test"], labelled["dir"] / "swimmer1.csv"]
    out = tmp_path / "laps.csv"
    proc = run_cli("analyse", labelled["lib"], *files, "--format", labelled["map"], "--csv", out, "--json")
    assert proc.returncode == 0, proc.stderr
    rows = list(csv.DictReader(out.open()))
    laps = [(r["recording"], lap) for r in json.loads(proc.stdout)["recordings"] for lap in r["laps"]]
    assert len(rows) == len(laps) > 0
    for row, (rec, lap) in zip(rows, laps, strict=True):
        assert row["recording"] == rec and row["style"] == (lap["style"] or "")
        assert int(row["strokes"]) == lap["strokes"] and float(row["t0"]) == lap["t0"]
    proc = run_cli(
        "analyse", labelled["lib"], *files, "--format", labelled["map"], "--csv", tmp_path / "x.txt"
    )
    assert proc.returncode == 2 and "FILE.csv" in proc.stderr
