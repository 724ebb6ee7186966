"""The per-part pipeline: ingest and query compute the same segments and features."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from mocapdb.core.body import PARTS, SENSORS
from mocapdb.core.rotations import quat_apply, quat_conj, quat_exp
from mocapdb.ingestion import LIBRARY_DEVICE, ingest
from mocapdb.ingestion.align import align
from mocapdb.io.bvh_writer import write_bvh
from mocapdb.io.motion import read_motion
from mocapdb.io.recording import Recording
from mocapdb.library.schema import list_column
from mocapdb.library.store import Store
from mocapdb.query import Library
from mocapdb.signals.parts import FEATURE_RANGE, feature_gyro, part_features, reference_clip, segment_parts
from mocapdb.signals.simulate import simulate
from mocapdb.synth.library import random_subject
from mocapdb.synth.swimmer import synthesize

from .conftest import SHARED_DATA, need_data

CMU126 = SHARED_DATA / "bvh-cmu126" / "126_11_first_half.bvh"


def _stored(lib: Path) -> dict[str, tuple[np.ndarray, np.ndarray, np.ndarray]]:
    store = Store.open(lib)
    t = store.table("segments").sort_by("segment_id")
    feats = list_column(t, "features", store.spec.dim)
    part = np.asarray(t.column("part").to_pylist())
    t0, dur = t.column("t0").to_numpy(), t.column("duration").to_numpy()
    return {p: (feats[part == p], t0[part == p], dur[part == p]) for p in set(part.tolist())}


def _the_recording_ingest_saw(bvh: Path, condition: str) -> Recording:
    aligned, _ = align(read_motion(bvh), condition)
    return simulate(aligned, LIBRARY_DEVICE, sensors=tuple(p.sensor for p in PARTS.values()))


def test_the_query_side_recomputes_exactly_what_ingest_stored(tmp_path: Path):
    clip = synthesize(random_subject("crawl", seed=5), "lying", seconds=12, seed=2)
    bvh = write_bvh(clip.motion, tmp_path / "lying.bvh")
    ingest(tmp_path / "lib", [bvh], "lying", "S01")
    stored = _stored(tmp_path / "lib")
    rec = _the_recording_ingest_saw(bvh, "lying")
    cuts = segment_parts(rec)  # what a query runs
    assert set(stored) == set(PARTS) and all(len(c.segments) >= 4 for c in cuts.values())
    for part, (feats, t0, dur) in stored.items():
        mine = part_features(cuts[part], Store.open(tmp_path / "lib").spec).astype(np.float32)
        np.testing.assert_array_equal(mine, feats, err_msg=part)  # the very same vectors
        np.testing.assert_array_equal([s.t0 - rec.t[0] for s in cuts[part].segments], t0)
        np.testing.assert_array_equal([s.duration for s in cuts[part].segments], dur)
    # and through the query API: each segment finds itself, at distance 0
    matches = Library(tmp_path / "lib").query(rec, k=1, policy=dict.fromkeys(PARTS, "lying"))
    for part, rows in matches.items():
        ids = [row[0].segment_id for row in rows]
        assert ids == [f"{row[0].clip_id}:{part}:{k:03d}" for k, row in enumerate(rows)]
        assert max(row[0].distance for row in rows) < 1e-6


def test_a_real_take_gives_the_same_arm_segments_on_both_sides(tmp_path: Path):
    bvh = need_data(CMU126)
    ingest(tmp_path / "lib", [bvh], "lying", "S126")
    stored = _stored(tmp_path / "lib")
    cuts = segment_parts(_the_recording_ingest_saw(bvh, "lying"), ("l_arm", "r_arm"))
    spec = Store.open(tmp_path / "lib").spec
    for part in ("l_arm", "r_arm"):
        assert len(cuts[part].segments) >= 2
        np.testing.assert_array_equal(part_features(cuts[part], spec).astype(np.float32), stored[part][0])


def test_features_see_the_reference_device_whatever_the_mounting():
    rec = simulate(synthesize(seconds=6).motion, "ideal", sensors=("l_wrist",))  # unclipped, default mount
    clipped = feature_gyro(rec, "l_wrist")
    sensor = quat_apply(SENSORS["l_wrist"].mount.rotation, clipped)
    assert np.all(np.abs(sensor) <= FEATURE_RANGE + 1e-9)
    raw = rec.sensor("l_wrist")[1]
    assert np.any(np.abs(raw) > FEATURE_RANGE)  # the crawl does exceed the range: the clip acts
    # the same motion read through another mounting: the same features (to rounding)
    turn = quat_exp(np.array([0.3, -1.1, 0.7]))
    bone = rec.bone_gyro("l_wrist")
    other = Recording(
        rec.t, rec.sensors, rec.acc, quat_apply(turn, bone)[:, None], rec.rate,
        {"mounting": {"l_wrist": {"rotation": turn.tolist()}}},
    )  # fmt: skip
    np.testing.assert_allclose(feature_gyro(other, "l_wrist"), clipped, atol=1e-9)
    np.testing.assert_allclose(reference_clip(bone, "l_wrist"), clipped, atol=1e-9)
    back = quat_apply(quat_conj(turn), quat_apply(turn, bone))
    np.testing.assert_allclose(back, bone, atol=1e-12)


@pytest.mark.parametrize("part", list(PARTS))
def test_a_missing_sensor_gives_no_part(part: str):
    sensors = tuple(s for s in SENSORS if s != PARTS[part].sensor)
    rec = simulate(synthesize(seconds=4).motion, "ideal", sensors=sensors)
    assert part not in segment_parts(rec) and len(segment_parts(rec)) == len(PARTS) - 1
