"""Methods added for real swimmers, each on a case whose answer is known by construction,
and the evaluation on real motion (skipped without ../shared/data)."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from mocapdb.analysis.evaluate import evaluate_methods, truth_in_swim_frame
from mocapdb.analysis.studies import leave_cycle_out
from mocapdb.cli import main
from mocapdb.core.body import PARTS
from mocapdb.core.rotations import quat_angle, quat_apply, quat_conj, quat_exp, quat_mul
from mocapdb.core.skeleton import BONE_INDEX, UP
from mocapdb.ingestion import ingest
from mocapdb.io.bvh_writer import write_bvh
from mocapdb.io.motion import read_motion
from mocapdb.query import Library
from mocapdb.query import reconstruct as R
from mocapdb.query import tilt as T
from mocapdb.signals.simulate import simulate
from mocapdb.synth.library import random_subject
from mocapdb.synth.swimmer import synthesize

from .conftest import SHARED_DATA, need_data

CMU126 = SHARED_DATA / "bvh-cmu126" / "126_11_first_half.bvh"
rotvec = st.lists(st.floats(-3.0, 3.0), min_size=3, max_size=3).map(np.array)


@settings(max_examples=50, deadline=None)
@given(rotvec, rotvec)
def test_tilt_to_gravity_reads_the_measured_up_and_keeps_the_heading(true_rv, yaw_err):
    q_true = quat_exp(true_rv)
    up_bone = quat_apply(quat_conj(q_true), UP)  # what a still accelerometer would read
    # a heading error (about the vertical) leaves the tilt right: nothing to correct
    q_yawed = quat_mul(quat_exp(UP * yaw_err[0]), q_true)
    assert np.allclose(quat_apply(quat_conj(R.tilt_to_gravity(q_yawed, up_bone)), UP), up_bone, atol=1e-9)
    assert quat_angle(R.tilt_to_gravity(q_yawed, up_bone), q_yawed) < 1e-6
    # a tilt error about a bone-frame axis normal to up is undone exactly
    axis = np.cross(up_bone, yaw_err + np.array([0.3, 0.1, -0.2]))
    if np.linalg.norm(axis) > 1e-3:
        axis /= np.linalg.norm(axis)
        q_tilted = quat_mul(q_true, quat_exp(0.4 * axis))
        assert quat_angle(R.tilt_to_gravity(q_tilted, up_bone), q_true) < 1e-6


def test_upper_arm_on_elbow_keeps_a_consistent_arm_and_fixes_a_broken_one():
    rng = np.random.default_rng(0)
    rest = np.array([0.0, 0.0, 1.0])  # the right arm's rest direction
    upper = quat_exp(rng.normal(size=(200, 3)))
    elbow = rng.uniform(0.1, 2.0, size=200)
    fore = quat_mul(upper, quat_exp(np.outer(elbow, [1.0, 0.0, 0.0])))  # flexion about the bone's X
    # the match's own arm, with the reconstructed forearm being the match's: unchanged
    same = R.upper_arm_on_elbow(upper, fore, upper, fore, rest)
    assert np.all(quat_angle(same, upper) < 1e-6)
    # a forearm turned about the upper arm's direction keeps the elbow: the upper arm stays
    spin = quat_exp(quat_apply(upper, rest) * 0.7)
    assert np.all(
        quat_angle(R.upper_arm_on_elbow(upper, quat_mul(spin, fore), upper, fore, rest), upper) < 1e-6
    )
    # any copied upper arm comes out at the match's elbow angle to the forearm
    other = quat_exp(rng.normal(size=(200, 3)))
    out = R.upper_arm_on_elbow(other, fore, upper, fore, rest)
    got = np.arccos(np.clip(np.sum(quat_apply(out, rest) * quat_apply(fore, rest), axis=-1), -1, 1))
    assert np.allclose(got, elbow, atol=1e-6)


def test_swing_yaw_keeps_the_swing_and_drops_drift_and_heading():
    rate, t = 100.0, np.arange(0, 20, 0.01)
    swing = np.radians(8) * np.sin(2 * np.pi * 0.7 * t)
    drift = 0.02 * t + 0.5  # a gyro's drift and an unknown heading
    q = quat_exp((swing + drift)[:, None] * UP)
    got = T.swing_yaw(q, rate, 4.0)
    inner = slice(400, -400)  # away from the ends of the moving average
    assert np.abs(got[inner] - swing[inner]).max() < np.radians(0.8)


def _repeating_take(tmp_path: Path):
    """A synthetic lying crawl whose cycles are all alike (no jitter): each cycle is known
    exactly from the others."""
    params = random_subject("crawl", seed=3, period_jitter=0.0, amp_jitter=0.0, asymmetry=0.0)
    return synthesize(params, "lying", seconds=14, fps=100, seed=3).motion


def test_leave_cycle_out_on_identical_cycles_finds_the_answer(tmp_path: Path):
    take = _repeating_take(tmp_path)
    rows = leave_cycle_out(take, "lying", ("hybrid",), "ideal", (0,))
    m = rows[0]["metrics"]["hybrid"]
    for bone in ("l_forearm", "r_forearm", "l_upper_arm", "r_upper_arm"):
        assert m.direction_deg[BONE_INDEX[bone]] < 3.0, bone


def test_excluded_segments_are_never_matched(tmp_path: Path):
    take = _repeating_take(tmp_path)
    ingest(tmp_path / "lib", [write_bvh(take, tmp_path / "t.bvh")], "lying", "S1")
    rec = simulate(take, "ideal")
    policy = dict.fromkeys(PARTS, "lying")
    best = Library(tmp_path / "lib").query(rec, "l_arm", k=1, policy=policy)["l_arm"]
    own = {row[0].segment_id for row in best[::2]}  # every other segment's own match
    again = Library(tmp_path / "lib", exclude=own).query(rec, "l_arm", k=2, policy=policy)["l_arm"]
    assert all(m.segment_id not in own for row in again for m in row) and all(len(r) == 2 for r in again)
    clip = best[0][0].clip_id
    with pytest.raises(Exception, match="every l_arm segment from lying is excluded"):
        Library(tmp_path / "lib", exclude=[clip]).query(rec, "l_arm", k=1, policy=policy)


def test_a_truth_in_any_heading_scores_the_same(tmp_path: Path):
    take = _repeating_take(tmp_path)
    ingest(tmp_path / "lib", [write_bvh(take, tmp_path / "t.bvh")], "lying", "S1")
    lib = Library(tmp_path / "lib")
    policy = {"policy": dict.fromkeys(PARTS, "lying")}
    turned = take.rotated(quat_exp(np.array([0.0, 2.1, 0.0])))  # the studio faces elsewhere
    a = evaluate_methods(lib, truth_in_swim_frame(take, "lying"), ("hybrid",), "ideal", 0, policy)["hybrid"]
    b = evaluate_methods(lib, truth_in_swim_frame(turned, "lying"), ("hybrid",), "ideal", 0, policy)["hybrid"]
    assert np.allclose(a.direction_deg, b.direction_deg, atol=0.05)


def test_matches_carry_a_calibrated_confidence(tmp_path: Path):
    take = _repeating_take(tmp_path)
    ingest(tmp_path / "lib", [write_bvh(take, tmp_path / "t.bvh")], "lying", "S1")
    lib = Library(tmp_path / "lib")
    policy = dict.fromkeys(PARTS, "lying")
    res = lib.reconstruct(simulate(take, "ideal"), policy=policy)
    for part in PARTS:
        entry = res.report["parts"][part]
        # more likely right than not (the library's own pairs lie at 0 and, shifted, far off:
        # a query between them reads between)
        assert entry["confidence_median"] is not None and entry["confidence_median"] >= 0.5, part
        assert np.isfinite(res.confidence[part]).all()
        assert all(0.0 <= m["confidence"] <= 1.0 for m in entry["matches"])
    assert res.report["low_confidence"] == []
    # the same take backwards: every gyro sample negated, the arms sweep the other way
    back = replace(take, rotations=take.rotations[::-1].copy(), root=take.root[::-1].copy())
    res = lib.reconstruct(simulate(back, "ideal"), policy=policy)
    for part in ("l_arm", "r_arm"):
        assert res.report["parts"][part]["confidence_median"] < 0.5, part
    assert any(w.startswith("l_arm: low match confidence") for w in res.report["low_confidence"])


def test_auto_options_take_the_match_where_it_is_trusted_and_the_sensors_elsewhere(tmp_path: Path):
    take = _repeating_take(tmp_path)
    ingest(tmp_path / "lib", [write_bvh(take, tmp_path / "t.bvh")], "lying", "S1")
    lib = Library(tmp_path / "lib")
    policy = dict.fromkeys(PARTS, "lying")
    back = replace(take, rotations=take.rotations[::-1].copy(), root=take.root[::-1].copy())
    arms = [BONE_INDEX[b] for b in ("l_upper_arm", "l_forearm", "r_upper_arm", "r_forearm")]
    for motion, trusted, fixed in (
        (take, True, {"forearm_start": "match", "upper_arm": "copy"}),
        (back, False, {"forearm_start": "gravity", "upper_arm": "elbow"}),
    ):
        rec = simulate(motion, "ideal")
        auto = lib.reconstruct(rec, policy=policy)
        for part in ("l_arm", "r_arm"):
            c = [m["confidence"] for m in auto.report["parts"][part]["matches"]]
            assert all((x >= 0.5) == trusted for x in c), (part, c)
        same = lib.reconstruct(rec, policy=policy, **fixed)
        other = lib.reconstruct(
            rec,
            policy=policy,
            forearm_start="gravity" if trusted else "match",
            upper_arm="elbow" if trusted else "copy",
        )
        np.testing.assert_allclose(auto.rotations[:, arms], same.rotations[:, arms], atol=1e-12)
        assert np.abs(auto.rotations[:, arms] - other.rotations[:, arms]).max() > 1e-3


def test_trust_is_a_confidence_of_at_least_a_half_and_unknown_is_not_trust():
    from mocapdb.query.limbs import trusted

    ms = [R_match(c) for c in (0.9, 0.5, 0.49, float("nan"))]
    assert trusted(ms).tolist() == [True, True, False, False]


def R_match(confidence: float):
    from mocapdb.query.match import Match
    from mocapdb.signals.segment import Segment

    seg = Segment("l_arm", 0, 10, 0.0, 1.0, 1.0)
    return Match("l_arm", seg, 0, 1.0, "s", "c", "S1", "lying", "crawl", 0, 10, 1.0, confidence)


# ---------------------------------------------------------------- the real take


def test_eval_cli_scores_a_real_take_in_the_swim_frame(tmp_path: Path, capsys):
    import json

    take = need_data(CMU126)
    # a half of this take holds no complete arm cycle: --split says so in one line
    assert main(["eval", str(tmp_path / "lib"), str(take), "--split", "0.5", "--condition", "lying"]) == 2
    assert "no l_arm segments" in capsys.readouterr().err
    argv = ["eval", str(tmp_path / "other"), str(take), "--leave-cycle-out", "--condition", "lying", "--json"]
    assert main(argv) == 0
    out = json.loads(capsys.readouterr().out)
    trunk = out["truths"][str(take)]["hybrid"]["per_bone"]["trunk"]["direction_deg"]
    assert trunk < 30  # in the studio frame it scored ~90°


def test_on_the_real_take_hybrid_forearms_beat_action_capture():
    rows = leave_cycle_out(
        read_motion(need_data(CMU126)), "lying", ("hybrid", "action-capture"), "waa006", (0,)
    )
    m = rows[0]["metrics"]
    fore = [BONE_INDEX["l_forearm"], BONE_INDEX["r_forearm"]]
    assert m["hybrid"].direction_deg[fore].mean() < m["action-capture"].direction_deg[fore].mean()
    assert m["hybrid"].direction_deg.mean() < 25


def test_free_legs_on_identical_cycles_find_the_answer(tmp_path: Path):
    take = _repeating_take(tmp_path)
    rows = leave_cycle_out(take, "lying", ("hybrid",), "ideal", (0,), {"legs": "free"})
    m = rows[0]["metrics"]["hybrid"]
    for bone in ("l_thigh", "l_calf", "l_foot", "r_thigh", "r_calf", "r_foot"):
        assert m.direction_deg[BONE_INDEX[bone]] < 3.0, bone


def test_a_smaller_kick_is_scaled_down_to_the_swimmers_own(tmp_path: Path):
    base = dict(period_jitter=0.0, amp_jitter=0.0, asymmetry=0.0)
    big = synthesize(
        random_subject("crawl", seed=3, kick_amp_deg=30.0, **base), "lying", seconds=14, fps=100, seed=3
    )
    small = synthesize(
        random_subject("crawl", seed=3, kick_amp_deg=12.0, **base), "lying", seconds=14, fps=100, seed=3
    )
    ingest(tmp_path / "lib", [write_bvh(big.motion, tmp_path / "big.bvh")], "lying", "S1")
    lib = Library(tmp_path / "lib")
    rec = simulate(truth_in_swim_frame(small.motion, "lying"), "ideal")
    policy = dict.fromkeys(PARTS, "lying")
    swing = {}
    for scale in ("match", "gyro"):
        res = lib.reconstruct(rec, fps=None, policy=policy, kick_scale=scale)
        q = res.rotations
        thigh = R.hinge_angle(q[:, BONE_INDEX["trunk"]], q[:, BONE_INDEX["l_thigh"]])
        swing[scale] = np.ptp(thigh[200:-200])
    truth = truth_in_swim_frame(small.motion, "lying")
    true = R.hinge_angle(truth.bone("trunk"), truth.bone("l_thigh"))
    assert swing["gyro"] < 0.75 * swing["match"]  # the library's big kick is not handed on
    assert abs(swing["gyro"] - np.ptp(true[200:-200])) < abs(swing["match"] - np.ptp(true[200:-200]))


def test_a_split_take_of_identical_cycles_is_recovered(tmp_path: Path):
    from mocapdb.analysis.studies import split_evaluation

    rows = split_evaluation(_repeating_take(tmp_path), "lying", 0.5, ("hybrid",), "ideal", (0,))
    assert [r["fold"] for r in rows] == [0, 1] and all(r["truth_s"] > 6 for r in rows)
    for r in rows:
        m = r["metrics"]["hybrid"]
        assert (
            m.direction_deg[BONE_INDEX["l_forearm"]] < 3.0 and m.direction_deg[BONE_INDEX["r_forearm"]] < 3.0
        )


# ------------------------------------------------------------------- augmentation


def test_the_identity_augmentation_changes_nothing_and_tempo_scales_the_gyro(tmp_path: Path):
    from mocapdb.analysis.augment import Augmentation, augment_motion

    take = truth_in_swim_frame(_repeating_take(tmp_path), "lying")
    same = augment_motion(take, Augmentation(), 1.5)
    assert same.n_frames == take.n_frames and np.all(quat_angle(same.rotations, take.rotations) < 1e-6)
    fast = augment_motion(take, Augmentation(tempo=1.25), 1.5)
    assert abs(fast.duration - take.duration / 1.25) < 2 / take.fps
    w0 = np.linalg.norm(simulate(take, "ideal", sensors=("l_wrist",)).gyro[:, 0], axis=1)
    w1 = np.linalg.norm(simulate(fast, "ideal", sensors=("l_wrist",)).gyro[:, 0], axis=1)
    assert abs(np.percentile(w1, 90) / np.percentile(w0, 90) - 1.25) < 0.03  # the same motion, faster


def test_amplitude_and_elbow_scale_the_bend_about_its_mean(tmp_path: Path):
    from mocapdb.analysis.augment import Augmentation, augment_motion

    take = truth_in_swim_frame(_repeating_take(tmp_path), "lying")

    def elbow(m):
        u = quat_apply(m.bone("l_upper_arm"), [0.0, 0.0, -1.0])
        f = quat_apply(m.bone("l_forearm"), [0.0, 0.0, -1.0])
        return np.degrees(np.arccos(np.clip(np.sum(u * f, axis=1), -1, 1)))

    base, more = elbow(take), elbow(augment_motion(take, Augmentation(elbow=1.3), 1.5))
    assert 1.15 < np.ptp(more) / np.ptp(base) < 1.45  # a 1.3× swing of the forearm about its mean
    left = augment_motion(take, Augmentation(asymmetry=0.1), 1.5)
    assert np.ptp(elbow(left)) > np.ptp(base)  # left limbs × 1.1


def test_augment_library_records_provenance_and_can_be_left_out(tmp_path: Path):
    from mocapdb.analysis.augment import augment_library, augmented_clips
    from mocapdb.library.store import Store

    take = _repeating_take(tmp_path)
    ingest(tmp_path / "lib", [write_bvh(take, tmp_path / "t.bvh")], "lying", "S1")
    assert main(["augment", str(tmp_path / "lib"), "--copies", "2", "--seed", "3"]) == 0
    store = Store.open(tmp_path / "lib")
    made = augmented_clips(store)
    clips = store.table("clips").to_pylist()
    assert len(clips) == 3 and len(made) == 2
    import json

    source = next(c["clip_id"] for c in clips if c["clip_id"] not in made)
    for c in clips:
        if c["clip_id"] in made:
            p = json.loads(c["params"])
            assert p["augmented_from"] == source and set(p["augment"]) == {
                "tempo", "warp", "amplitude", "elbow", "roll", "asymmetry"
            }  # fmt: skip
            assert c["subject"] == "S1-aug"
    rec = simulate(take, "ideal")
    policy = dict.fromkeys(PARTS, "lying")
    lib = Library(tmp_path / "lib", exclude=made)
    matched = {m.clip_id for rows in lib.query(rec, k=5, policy=policy).values() for row in rows for m in row}
    assert matched == {source}
    with_aug = Library(tmp_path / "lib").query(rec, k=10, policy=policy)
    assert {m.clip_id for rows in with_aug.values() for row in rows for m in row} & set(made)
    assert augment_library(tmp_path / "lib", copies=1, clips=[source])  # real clips only are augmented
    with pytest.raises(Exception, match="no real clip"):
        augment_library(tmp_path / "lib", copies=1, clips=[made[0]])


def test_augment_is_one_version_and_a_killed_runs_scratch_is_swept(tmp_path: Path, monkeypatch):
    """Every copy of every clip lands in one version (a kill half way adds nothing); the
    scratch folder a killed run left (its process gone) is removed by the next run, a live
    one's is not."""
    import os
    import subprocess
    import tempfile

    from mocapdb.analysis import augment as A
    from mocapdb.library.store import Store

    monkeypatch.setenv("TMPDIR", str(tmp_path / "tmp"))
    (tmp_path / "tmp").mkdir()
    monkeypatch.setattr(tempfile, "tempdir", None)  # TMPDIR read again
    for i, subject in enumerate(("S1", "S2")):
        take = synthesize(random_subject("crawl", seed=20 + i), "lying", seconds=8, fps=60, seed=i).motion
        ingest(tmp_path / "lib", [write_bvh(take, tmp_path / f"{subject}.bvh")], "lying", subject)
    before = Store.open(tmp_path / "lib").latest().version
    dead = subprocess.Popen(["true"])
    dead.wait()
    stale = tmp_path / "tmp" / f"{A.SCRATCH_PREFIX}{dead.pid}-x"
    live = tmp_path / "tmp" / f"{A.SCRATCH_PREFIX}{os.getppid()}-y"
    stale.mkdir()
    live.mkdir()
    records = A.augment_library(tmp_path / "lib", copies=2, seed=1)
    store = Store.open(tmp_path / "lib")
    assert len(records) == 1 and store.latest().version == before + 1
    assert len(A.augmented_clips(store)) == 2 * 2
    assert not stale.exists() and live.exists()
    assert not [p for p in (tmp_path / "tmp").iterdir() if p != live]  # its own scratch is gone too
