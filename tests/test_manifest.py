"""Per-file labels: ingest --manifest, and re-ingests that would ignore new labels."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from mocapdb.core.errors import InputError
from mocapdb.ingestion import ingest, read_manifest
from mocapdb.library.store import Store
from mocapdb.synth.library import write_library

from .conftest import run_cli

REPO = Path(__file__).resolve().parents[1]


cli = run_cli


@pytest.fixture(scope="module")
def mixed(tmp_path_factory) -> Path:
    d = tmp_path_factory.mktemp("mixed")
    write_library(
        d, subjects=2, styles=("crawl", "backstroke"), conditions=("lying", "underwater"), seconds=8, seed=2
    )
    return d


def test_ingest_manifest_labels_a_mixed_synth_folder(tmp_path: Path, mixed: Path):
    proc = cli("ingest", str(tmp_path / "lib"), "--manifest", str(mixed / "manifest.json"), "--json")
    assert proc.returncode == 0, proc.stderr
    out = json.loads(proc.stdout)
    assert any("4 underwater swim(s) left out" in w for w in out["warnings"])
    clips = Store.open(tmp_path / "lib").table("clips", columns=["path", "subject", "condition", "stroke"])
    got = {
        (Path(s).name, sub, c, st)
        for s, sub, c, st in zip(*(clips.column(k).to_pylist() for k in clips.column_names), strict=True)
    }
    want = {
        (e["bvh"], e["subject"], e["condition"], e["style"])
        for e in json.loads((mixed / "manifest.json").read_text())["clips"]
        if e["condition"] != "underwater"
    }
    assert got == want and {g[3] for g in got} == {"crawl", "backstroke"}


def test_a_csv_manifest_and_its_bad_rows(tmp_path: Path, mixed: Path):
    good = tmp_path / "m.csv"
    good.write_text(f"path,subject,condition,stroke\n{mixed}/S01_backstroke_lying.bvh,K1,lying,backstroke\n")
    labels, notes = read_manifest(good)
    assert labels == {
        str(mixed / "S01_backstroke_lying.bvh"): {
            "subject": "K1",
            "condition": "lying",
            "stroke": "backstroke",
        }
    }
    assert notes == []  # an absolute path stays as it is
    for text, problem in (
        ("path,subject\nx.bvh,K1\n", "needs columns path,subject,condition"),
        ("path,subject,condition\nx.bvh,K1,swimming\n", "condition must be one of"),
        ("path,subject,condition,stroke\nx.bvh,K1,lying,doggy\n", "stroke must be one of"),
        ("path,subject,condition\nx.bvh,K 1,lying\n", "subject id"),
    ):
        bad = tmp_path / "bad.csv"
        bad.write_text(text)
        with pytest.raises(InputError, match=problem):
            read_manifest(bad)
    (tmp_path / "bad.json").write_text('{"clips": [{"bvh": "x.bvh"}]}')
    proc = cli("ingest", str(tmp_path / "lib"), "--manifest", str(tmp_path / "bad.json"))
    assert proc.returncode == 2 and len(proc.stderr.splitlines()) == 1 and "bad.json" in proc.stderr
    assert not (tmp_path / "lib").exists()


def test_re_ingest_of_an_unchanged_file_says_its_new_labels_are_ignored(tmp_path: Path, mixed: Path):
    f = mixed / "S01_crawl_lying.bvh"
    ingest(tmp_path / "lib", [f], "lying", "S01")
    r = ingest(tmp_path / "lib", [f], "standing", "S02")
    assert r.skipped == [str(f)]
    assert any(
        "new labels are ignored: subject S02 (stored: S01), condition standing (stored: lying)" in w
        for w in r.warnings
    )
    same = ingest(tmp_path / "lib", [f], "lying", "S01")
    assert same.warnings == []


def test_files_without_a_subject_or_condition_are_refused(tmp_path: Path, mixed: Path):
    proc = cli("ingest", str(tmp_path / "lib"), str(mixed / "S01_crawl_lying.bvh"), "--condition", "lying")
    assert proc.returncode == 2 and "no subject given" in proc.stderr
