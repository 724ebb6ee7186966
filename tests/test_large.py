"""Large synthetic libraries: the variation model, growing a library, and querying a grown
library through lazily read segment rows."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from mocapdb.cli import main
from mocapdb.core.errors import InputError
from mocapdb.ingestion import ingest
from mocapdb.ingestion.grow import _warp, grow_library, vary_features
from mocapdb.io.recording_files import read_recording, write_recording
from mocapdb.library.store import Store
from mocapdb.library.verify import verify_tables
from mocapdb.query import Library
from mocapdb.signals.features import FeatureSpec
from mocapdb.signals.simulate import simulate
from mocapdb.synth.library import random_subject, write_library
from mocapdb.synth.swimmer import synthesize

SPEC = FeatureSpec()


def test_warp_is_identity_at_zero_and_moves_a_ramp_by_the_warp():
    s = SPEC.n_samples
    u = np.linspace(0, 1, s, dtype=np.float32)
    g = np.broadcast_to(u, (2, 3, s)).copy()
    np.testing.assert_allclose(_warp(g, np.zeros(2)), g, atol=1e-7)
    a = np.array([0.1, -0.1])
    expected = u[None] + a[:, None] * np.sin(np.pi * u)[None]
    np.testing.assert_allclose(_warp(g, a)[:, 0], expected, atol=1e-6)


def test_vary_features_is_seeded_and_keeps_each_subjects_gain():
    rng = np.random.default_rng(0)
    u = np.linspace(0, 1, SPEC.n_samples)
    amp, phase = rng.uniform(1, 5, (40, 3, 1)), rng.uniform(0, 2 * np.pi, (40, 3, 1))
    x = np.empty((40, SPEC.dim), np.float32)  # smooth strokes, as gyro curves are
    x[:, :-1] = (amp * np.sin(2 * np.pi * u + phase)).reshape(40, -1)
    x[:, -1] = rng.uniform(0.8, 1.6, 40)
    a, src, sub = vary_features(x, 5000, SPEC, seed=3, per_subject=500)
    b, _, _ = vary_features(x, 5000, SPEC, seed=3, per_subject=500)
    c, _, _ = vary_features(x, 5000, SPEC, seed=4, per_subject=500)
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a, c)
    assert a.shape == (5000, SPEC.dim) and a.dtype == np.float32
    assert sub.max() == 9 and np.bincount(sub).tolist() == [500] * 10
    assert set(src.tolist()) <= set(range(40)) and len(set(src.tolist())) == 40
    # a subject's segments share its gain: per-subject energy ratios vary between subjects
    # far more than the per-segment spread would explain
    n = SPEC.n_samples
    ratio = np.linalg.norm(a[:, :n], axis=1) / np.linalg.norm(x[src, :n], axis=1)
    per_subject = np.array([np.median(ratio[sub == k]) for k in range(10)])
    assert per_subject.std() > 0.04 and abs(np.median(per_subject) - 1) < 0.1
    # durations: tempo scaled, positive, about the templates'
    d = a[:, -1] / x[src, -1]
    assert (a[:, -1] > 0).all() and abs(np.median(d) - 1) < 0.1 and d.std() > 0.03
    with pytest.raises(ValueError, match="template features must have shape"):
        vary_features(x[:, :5], 10, SPEC)


@pytest.fixture(scope="module")
def grown(tmp_path_factory) -> Path:
    d = tmp_path_factory.mktemp("grow")
    entries = write_library(d / "g", subjects=2, conditions=("lying", "standing"), seconds=20, fps=60, seed=9)
    for e in entries:
        ingest(d / "lib", [d / "g" / e["bvh"]], e["condition"], e["subject"])
    grow_library(d / "lib", 20_000, seed=1, parts=("l_arm", "r_arm"), conditions=("standing",))
    return d / "lib"


def test_grown_library_is_one_valid_version(grown: Path):
    store = Store.open(grown)
    rec = store.latest()
    assert rec.version == 5 and sum(rec.added["segments"].values()) == 20_000
    assert set(rec.added["segments"]) == {"l_arm", "r_arm"}
    assert verify_tables(store) == []
    segs = store.table("segments", columns=["part", "condition", "subject", "gyro"])
    grown_rows = [s.startswith("G") for s in segs.column("subject").to_pylist()]
    assert sum(grown_rows) == 20_000
    conds = {c for c, g in zip(segs.column("condition").to_pylist(), grown_rows, strict=True) if g}
    assert conds == {"standing"}
    # the previous version is untouched
    assert len(store.table("segments", rec.version - 1)) == len(segs) - 20_000


def test_grown_library_reconstructs_and_reads_only_its_matches(grown: Path, tmp_path: Path):
    swim = synthesize(random_subject("crawl", seed=31), "underwater", seconds=12, seed=4)
    rec = read_recording(write_recording(simulate(swim.motion, "waa006", seed=2), tmp_path / "s.parquet"))
    lib = Library(grown, mmap=True)
    res = lib.reconstruct(rec)
    assert np.isfinite(res.rotations).all()
    assert 0 < lib.rows_read < 1000  # the reconstruction read the gyro of matches only, if any
    rows = lib.segments
    assert rows.loaded == 0  # matching takes its rows from the index row files
    assert len(rows) > 20_000
    some = list(rows)[:3]
    assert [rows[s].segment_id for s in some] == some
    assert rows[some[0]].features.shape == (SPEC.dim,)  # a row asked for: read complete
    kick = lib.query(rec, "l_leg")["l_leg"][0][0]  # legs match the lying clips, not grown
    assert rows.gyro(kick.segment_id).shape[1] == 3 and len(rows.gyro(kick.segment_id)) > 10
    with pytest.raises(KeyError):
        rows["no-such-segment"]
    grown_matches = [m for ms in lib.query(rec, "l_arm")["l_arm"] for m in ms if m.subject.startswith("G")]
    assert grown_matches  # the grown segments are found and resolve to their template clip
    assert all(lib.segments.gyro(m.segment_id).shape == (0, 3) for m in grown_matches)


def test_grow_bad_input_is_clear(tmp_path: Path, grown: Path, capsys):
    with pytest.raises(InputError, match="segments must be 1–100000000, got 0"):
        grow_library(grown, 0)
    with pytest.raises(InputError, match="per_subject must be 1–1000000, got 0"):
        grow_library(grown, 10, per_subject=0)
    with pytest.raises(InputError, match="no segments of l_arm hanging"):
        grow_library(grown, 10, parts=("l_arm",), conditions=("hanging",))
    Store.create(tmp_path / "empty")
    assert main(["grow", str(tmp_path / "empty"), "--segments", "10"]) == 2
    assert "no segments to grow from" in capsys.readouterr().err
    (tmp_path / "a_file").write_text("not a library")
    assert main(["grow", str(tmp_path / "a_file"), "--segments", "10"]) == 2


def test_cli_grow_makes_a_base_library_first(tmp_path: Path, capsys):
    lib = tmp_path / "big"
    args = [
        "grow",
        str(lib),
        "--segments",
        "3000",
        "--base-subjects",
        "1",
        "--base-styles",
        "crawl,butterfly",
    ]
    assert main([*args, "--base-seconds", "8", "--conditions", "lying,standing"]) == 0
    out = capsys.readouterr().out
    assert "new base library of synthetic clips (version 4)" in out and "grown by 3000 segments" in out
    store = Store.open(lib)
    assert store.latest().version == 5 and verify_tables(store) == []
    strokes = set(store.table("segments", columns=["stroke"]).column("stroke").to_pylist())
    assert strokes == {"crawl", "butterfly"}
    assert main(["grow", str(tmp_path / "b2"), "--segments", "10", "--conditions", "underwater"]) == 2
    assert "conditions: unknown underwater; choose from lying, hanging, standing" in capsys.readouterr().err
    assert not (tmp_path / "b2").exists()
    assert main(["grow", str(tmp_path / "b3"), "--segments", "10", "--base-styles", "doggy"]) == 2
    assert "base_styles: unknown doggy; choose from crawl, backstroke" in capsys.readouterr().err
    assert main(["grow", str(tmp_path / "b4"), "--segments", "10", "--base-subjects", "0"]) == 2
    assert not (tmp_path / "b3").exists() and not (tmp_path / "b4").exists()
