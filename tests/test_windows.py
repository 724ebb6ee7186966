"""Whole sessions in windows: a long recording is rebuilt window by window and streamed to
its files; away from the windows' seams the result is the whole recording's."""

from __future__ import annotations

import itertools
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from mocapdb.core.errors import InputError
from mocapdb.core.rotations import quat_angle
from mocapdb.ingestion import ingest
from mocapdb.query import Library
from mocapdb.query import pipeline as P
from mocapdb.query.tilt import correction_block
from mocapdb.signals.simulate import simulate
from mocapdb.synth.library import random_subject, write_library
from mocapdb.synth.swimmer import synthesize

SECONDS = 70.0


@pytest.fixture(scope="module")
def library(tmp_path_factory) -> Path:
    d = tmp_path_factory.mktemp("wlib")
    entries = write_library(d / "ground", subjects=2, conditions=("lying", "standing"), seconds=16, seed=5)
    for e in entries:
        ingest(d / "lib", [d / "ground" / e["bvh"]], e["condition"], e["subject"])
    return d / "lib"


@pytest.fixture(scope="module")
def rec():
    swim = synthesize(random_subject("crawl", seed=808), "underwater", seconds=SECONDS, seed=8)
    return simulate(swim.motion, "waa006", seed=2)


@pytest.fixture(scope="module")
def whole(library: Path, rec):
    return Library(library).reconstruct(rec, window=0)


def _cuts(library: Path, rec):
    lib = Library(library)
    return lib._segmented_and_matched(rec, P.ReconstructOptions(), {})[0]


def test_windows_cover_the_recording_once_with_their_leads(library: Path, rec):
    cuts = _cuts(library, rec)
    windows = P.plan_windows(rec, cuts, 20.0)
    n, block, lead = rec.n_samples, correction_block(rec.rate), int(round(P.LEAD * rec.rate))
    assert len(windows) >= 3
    assert windows[0].core_a == 0 and windows[-1].core_b == n
    for w, nxt in itertools.pairwise(windows):
        assert w.core_b == nxt.core_a  # the cores tile the recording
    for w in windows:
        assert 0 <= w.a <= w.core_a < w.core_b <= w.b <= n
        assert w.a % block == 0  # the trunk filter's blocks fall where the whole's do
        assert w.a == 0 or w.core_a - w.a >= lead
        assert w.b == n or w.b - w.core_b >= lead
    # a seam sits on an arm's stroke boundary when one is within a quarter window
    starts = {s.start for p, c in cuts.items() if p.endswith("arm") for s in c.segments}
    assert all(w.core_a in starts for w in windows[1:])
    # short recordings are one window, as before windows
    assert P.plan_windows(rec, cuts, SECONDS) == [P.Window(0, 0, n, n)]
    assert P.plan_windows(rec, cuts, 0) == [P.Window(0, 0, n, n)]


@pytest.mark.parametrize("window", [-1, 5, float("nan"), float("inf")])
def test_a_window_too_short_to_settle_is_refused(library: Path, rec, window):
    with pytest.raises(InputError, match="window must be"):
        Library(library).reconstruct(rec, window=window)


@settings(max_examples=4, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(window=st.floats(20.0, 40.0))
def test_windowed_and_whole_agree_away_from_the_seams(library: Path, rec, whole, window):
    """Every limb comes from the same segments and matches, integrated from the same
    starts: owners are equal everywhere; the trunk filter, started again in each window
    ten seconds early, has settled to the whole's by the seam (and exactly a few seconds on)."""
    res = Library(library).reconstruct(rec, window=window)
    assert res.rotations.shape == whole.rotations.shape
    np.testing.assert_array_equal(res.t, whole.t)
    for part, owner in whole.owner.items():
        np.testing.assert_array_equal(res.owner[part], owner)
        np.testing.assert_array_equal(res.distance[part], whole.distance[part])
    diff = np.degrees(quat_angle(res.rotations, whole.rotations)).max(axis=1)
    seams = np.array([rec.t[w.core_a] for w in P.plan_windows(rec, _cuts(library, rec), window)[1:]])
    assert seams.size >= 1
    far = np.abs(res.t[:, None] - seams[None]).min(axis=1) > 5.0
    assert diff.max() < 0.2, diff.max()
    assert diff[far].max() < 0.01, diff[far].max()
    assert res.report["laps"] == whole.report["laps"]
    assert res.report["parts"] == whole.report["parts"]


def test_streamed_files_are_the_reconstructions_files(library: Path, rec, tmp_path: Path):
    """``reconstruct_to`` writes window by window what ``reconstruct`` then ``to_bvh`` and
    ``to_parquet`` write from the whole arrays: the same BVH text, the same table."""
    lib = Library(library)
    for rig in ("mocapdb", "mixamo"):
        report, frames = lib.reconstruct_to(
            rec,
            tmp_path / f"s_{rig}.bvh",
            tmp_path / f"s_{rig}.parquet",
            rig=rig,
            distance_per_stroke=1.2,
            window=20,
        )
        res = lib.reconstruct(rec, window=20)
        res.to_bvh(tmp_path / f"w_{rig}.bvh", rig=rig, distance_per_stroke=1.2)
        res.to_parquet(tmp_path / f"w_{rig}.parquet")
        assert frames == res.t.size
        assert (tmp_path / f"s_{rig}.bvh").read_bytes() == (tmp_path / f"w_{rig}.bvh").read_bytes()
        a, b = pq.read_table(tmp_path / f"s_{rig}.parquet"), pq.read_table(tmp_path / f"w_{rig}.parquet")
        assert a.equals(b)
        strip = {k: v for k, v in report.items() if k != "seconds"}
        assert strip == {k: v for k, v in res.report.items() if k != "seconds"}
        stored = pq.ParquetFile(tmp_path / f"s_{rig}.parquet").metadata.metadata[b"mocapdb"]
        assert b'"stroke_rate_spm"' in stored
    assert not list(tmp_path.glob(".*.tmp"))


def test_a_failed_stream_leaves_no_file(library: Path, rec, tmp_path: Path, monkeypatch):
    """A window that fails half way leaves neither output behind, not half of one."""
    calls = []

    def failing(*args, **kwargs):
        calls.append(1)
        if len(calls) == 2:
            raise InputError("boom")
        return real(*args, **kwargs)

    real = P._window
    monkeypatch.setattr(P, "_window", failing)
    with pytest.raises(InputError, match="boom"):
        Library(library).reconstruct_to(rec, tmp_path / "x.bvh", tmp_path / "x.parquet", window=20)
    assert list(tmp_path.iterdir()) == []
