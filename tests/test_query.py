"""Query and reconstruction: the seed's equations against hand-computed values, the
integrators against known answers, the whole pipeline against known truth."""

from __future__ import annotations

import json
from dataclasses import replace
from itertools import pairwise
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from mocapdb.cli import main
from mocapdb.core.body import PARTS
from mocapdb.core.errors import InputError
from mocapdb.core.rotations import matrix_to_quat, quat_angle, quat_apply, quat_conj, quat_exp, quat_mul
from mocapdb.core.skeleton import BONE_INDEX, BONES, GRAVITY
from mocapdb.ingestion import ingest
from mocapdb.io.recording import Recording
from mocapdb.io.recording_files import read_recording, write_recording
from mocapdb.query import Library, ReconstructOptions
from mocapdb.query import reconstruct as R
from mocapdb.query import tilt as T
from mocapdb.query.report import report_text
from mocapdb.signals.simulate import simulate
from mocapdb.synth.library import random_subject, write_library
from mocapdb.synth.swimmer import SwimParams, synthesize

from .conftest import BRUNNER, SHARED_DATA, need_data

G = GRAVITY


# --------------------------------------------------------------- the seed's equations


def test_eq1_eq2_hand_computed():
    # neutral pose g with a small mounting offset; one sample a
    g = np.array([1.0, 9.81, 1.0])
    a = np.array([[2.0, 9.0, -3.0]])
    gamma, beta = T.roll_pitch_paper(a, g)
    # eq (1): asin(g_z / sqrt(a_y² + a_z²)) − atan(a_z / a_y)
    assert gamma[0] == pytest.approx(np.arcsin(1.0 / np.sqrt(81 + 9)) - np.arctan(-3.0 / 9.0))
    assert gamma[0] == pytest.approx(0.105604 + 0.321751, abs=1e-5)
    # eq (2): asin(a_x / sqrt(g_x² + g_y²)) − atan(g_x / g_y)
    assert beta[0] == pytest.approx(np.arcsin(2.0 / np.sqrt(1 + 9.81**2)) - np.arctan(1.0 / 9.81))
    assert beta[0] == pytest.approx(0.204244 - 0.101589, abs=1e-5)


@settings(max_examples=50)
@given(st.floats(-1.4, 1.4), st.floats(-1.4, 1.4))
def test_eq1_eq2_invert_roll_then_pitch(gamma, beta):
    """With g = (0, G, 0) eqs (1)–(2) return the roll and pitch of Rz(β)·Rx(γ)."""
    q = T.roll_pitch_rotation(np.array([gamma]), np.array([beta]))
    a = quat_apply(quat_conj(q), [0.0, G, 0.0])  # what a motionless sensor reads
    g_hat, b_hat = T.roll_pitch_paper(a, np.array([0.0, G, 0.0]))
    assert g_hat[0] == pytest.approx(gamma, abs=1e-9)
    assert b_hat[0] == pytest.approx(beta, abs=1e-9)


@settings(max_examples=50)
@given(st.floats(-3.1, 3.1), st.floats(-1.5, 1.5))
def test_full_tilt_covers_a_supine_roll(gamma, beta):
    q = T.roll_pitch_rotation(np.array([gamma]), np.array([beta]))
    a = quat_apply(quat_conj(q), [0.0, G, 0.0])
    g_hat, b_hat = T.roll_pitch_full(a, np.array([0.0, G, 0.0]))
    back = T.roll_pitch_rotation(g_hat, b_hat)
    assert quat_angle(back, q)[0] < 1e-9


def test_eq3_to_eq5_one_step_hand_computed():
    a0 = np.eye(3)
    out = R.integrate_paper(np.array([[0.0, 0.0, 1.0], [0.0, 0.0, 1.0]]), 100.0, a0)
    np.testing.assert_allclose(out[0], np.eye(3))
    # w' = (0, 0, 0.01); A1 = (I + [w']×) A0, the column form of eq (4)'s matrix
    expected = np.array([[1.0, -0.01, 0.0], [0.01, 1.0, 0.0], [0.0, 0.0, 1.0]])
    np.testing.assert_allclose(out[1], expected, atol=1e-15)
    # first order: the columns grow by √(1 + (ωΔt)²) per step, as the seed's scheme does
    assert np.linalg.norm(out[1][:, 0]) == pytest.approx(np.sqrt(1 + 1e-4))


def test_eq3_to_eq5_world_frame_rate_from_a_rotated_start():
    """Eq (3) turns the body rate into the swim frame through A: a rate about the
    forearm's own x axis, with the forearm turned 90° about z, moves A about swim y."""
    a0 = R.quat_exp(np.array([0.0, 0.0, np.pi / 2]))
    from mocapdb.core.rotations import quat_to_matrix

    out = R.integrate_paper(np.array([[1.0, 0.0, 0.0]] * 2), 1000.0, quat_to_matrix(a0))
    step = out[1] @ np.linalg.inv(out[0])
    np.testing.assert_allclose(
        step, np.eye(3) + np.array([[0, 0, 1e-3], [0, 0, 0], [-1e-3, 0, 0]]), atol=1e-12
    )


@pytest.mark.parametrize("rate", [100.0, 333.0])
def test_constant_rate_integrates_to_the_known_angle(rate: float):
    n = int(rate) + 1  # one second
    gyro = np.tile([0.0, 0.0, 2.0], (n, 1))
    q = R.integrate_exact(gyro, rate)
    np.testing.assert_allclose(quat_angle(q[-1], quat_exp([0.0, 0.0, 2.0])), 0.0, atol=1e-9)
    paper = matrix_to_quat(R.integrate_paper(gyro, rate, np.eye(3)))
    assert np.degrees(quat_angle(paper[-1], quat_exp([0.0, 0.0, 2.0]))) < 0.5  # first-order error


def test_a_constant_rate_integrates_to_its_angle_across_chunks():
    """Longer than the chunks integrate_exact works in: each chunk carries the last one's
    orientation on, so a constant rate still ends at rate × time, and every sample on the way."""
    rate, n = 1000.0, 3 * R.CHUNK + 7
    q = R.integrate_exact(np.tile([0.0, 0.0, 0.5], (n, 1)), rate)
    angles = 0.5 * np.arange(n) / rate
    np.testing.assert_allclose(quat_angle(q, quat_exp(angles[:, None] * [0.0, 0.0, 1.0])), 0.0, atol=1e-9)


def test_a_ramping_rate_integrates_to_half_alpha_t_squared():
    """ω(t) = α t about a fixed axis turns ½ α t²: the mean rate of consecutive samples (the
    midpoint rule) is exact on a linear rate; the left endpoint would be off by α t Δt / 2."""
    rate, alpha = 200.0, 0.8
    t = np.arange(2001) / rate
    gyro = np.outer(alpha * t, [0.6, 0.0, 0.8])
    q = R.integrate_exact(gyro, rate)
    np.testing.assert_allclose(
        quat_angle(q, quat_exp(np.outer(0.5 * alpha * t**2, [0.6, 0.0, 0.8]))), 0, atol=1e-9
    )
    assert quat_angle(q[-1], quat_exp(0.5 * alpha * t[-1] ** 2 * np.array([0.6, 0.0, 0.8]))) < 1e-9


def test_segment_orientation_runs_backwards_too():
    rate = 100.0
    gyro = np.tile([0.5, 0.0, 0.0], (201, 1))
    q = R.integrate_exact(gyro, rate)
    q0 = quat_exp([0.0, 1.0, 0.0])
    out = R.segment_orientation(q, 100, q0, np.array([0, 100, 200]))
    np.testing.assert_allclose(quat_angle(out[1], q0), 0, atol=1e-12)
    np.testing.assert_allclose(quat_angle(out[0], q0), 0.5, atol=1e-9)  # one second before
    np.testing.assert_allclose(quat_angle(out[2], q0), 0.5, atol=1e-9)


def test_dtw_recovers_a_known_warp():
    x = np.linspace(0, 1, 60)
    a = np.stack([np.sin(2 * np.pi * x), np.cos(2 * np.pi * x), x], axis=1)
    warped = x**1.5
    b = np.stack([np.sin(2 * np.pi * warped), np.cos(2 * np.pi * warped), warped], axis=1)
    i, j = R.dtw_path(a, b)
    assert i[0] == j[0] == 0 and i[-1] == j[-1] == 59
    assert np.all(np.diff(i) >= 0) and np.all(np.diff(j) >= 0)
    # b[j] ≈ a[i] along the path: warped[j] ≈ x[i]
    assert np.abs(warped[j] - x[i]).max() < 0.05


def test_blending_removes_the_jump_at_a_boundary():
    n, rate = 200, 100.0
    a = R.Track(0, 130, 0, np.repeat(quat_exp(np.zeros((130, 3)))[:, None], 3, axis=1), 1.0, "a")
    b_rot = np.repeat(quat_exp(np.tile([0.0, 0.0, 0.4], (100, 1)))[:, None], 3, axis=1)
    b = R.Track(100, 200, 100, b_rot, 1.0, "b")
    raw, _, _ = R.stitch([a, b], n, rate, 0.0)
    smooth, owner, _ = R.stitch([a, b], n, rate, 0.2)
    jump_raw = quat_angle(raw[100, 0], raw[99, 0])
    jump_smooth = np.max(quat_angle(smooth[1:, 0], smooth[:-1, 0]))
    assert jump_raw == pytest.approx(0.4) and jump_smooth < 0.05
    assert owner[99] == 0 and owner[100] == 1


def test_stitching_many_tracks_at_once_is_stitching_them_one_by_one():
    """The batched stitch against a plain per-segment reference: each segment owns
    [start, next start), and each boundary fades from the previous track into the next."""
    rng = np.random.default_rng(3)
    n, rate, blend = 400, 100.0, 0.1
    starts = np.array([0, 37, 90, 150, 151, 260, 390])
    width = int(round(blend * rate))
    tracks = []
    for k, st_ in enumerate(starts):
        a = 0 if k == 0 else st_
        b = n if k == len(starts) - 1 else min(starts[k + 1] + width, n)
        rot = quat_exp(rng.normal(size=(b - a, 3, 3)) * 0.3)
        tracks.append(R.Track(a, b, st_, rot, float(k), f"s{k}"))
    out, owner, dist = R.stitch(tracks, n, rate, blend)
    want = np.empty_like(out)
    for k, tr in enumerate(tracks):
        hi = n if k == len(tracks) - 1 else tracks[k + 1].start
        want[tr.start if k else 0 : hi] = tr.rotations[(tr.start if k else 0) - tr.a : hi - tr.a]
        assert (owner[tr.start if k else 0 : hi] == k).all() and (dist[tr.start if k else 0 : hi] == k).all()
    for k in range(1, len(tracks)):
        prev, cur = tracks[k - 1], tracks[k]
        hi = min(cur.start + width, prev.b, n, cur.b)
        for i in range(cur.start, hi):
            x = (i - cur.start + 1) / width
            ramp = x * x * (3 - 2 * x)
            want[i] = R.quat_slerp(prev.rotations[i - prev.a], cur.rotations[i - cur.a], ramp)
    np.testing.assert_allclose(quat_angle(out, want), 0.0, atol=1e-12)


def test_sampling_and_filling_several_clips_at_once_is_one_clip_at_a_time():
    """``sample_frames`` and ``fill_saturated`` on clips laid one after another (with
    ``first`` and ``count``) give what each clip gives alone, clamped at its own ends."""
    rng = np.random.default_rng(5)
    clips = [quat_exp(rng.normal(size=(m, 2, 3))) for m in (5, 9, 2)]
    bank = np.concatenate(clips)
    first, count = np.array([0, 5, 14]), np.array([5, 9, 2])
    f = rng.uniform(-2, 11, size=(3, 20))
    which = np.repeat(np.arange(3), 20)
    got = R.sample_frames(bank, f.ravel(), first[which], count[which])
    want = np.concatenate([R.sample_frames(c, fk) for c, fk in zip(clips, f, strict=True)])
    np.testing.assert_allclose(got, want, atol=1e-12)

    grounds = [rng.normal(size=(m, 3)) * 20 for m in (7, 12, 4)]
    gb, gf, gc = np.concatenate(grounds), np.array([0, 7, 19]), np.array([7, 12, 4])
    t = np.linspace(0, 3, 90)
    gyro = rng.normal(size=(90, 3)) * 5
    pinned = rng.random((90, 3)) < 0.4
    seg = np.repeat(np.arange(3), 30)
    t0, t1, dur = np.array([0.1, 1.0, 2.05]), np.array([0.9, 2.0, 2.9]), np.array([0.7, 1.2, 0.8])
    got = R.fill_saturated(gyro, pinned, t, t0[seg], t1[seg], gb, dur[seg], gf[seg], gc[seg])
    for k in range(3):
        rows = seg == k
        one = R.fill_saturated(gyro[rows], pinned[rows], t[rows], t0[k], t1[k], grounds[k], dur[k])
        np.testing.assert_allclose(got[rows], one, atol=1e-12)
    assert not np.allclose(got, gyro)  # something was filled


# ------------------------------------------------------------------- the pipeline


@pytest.fixture(scope="session")
def library(tmp_path_factory) -> Path:
    d = tmp_path_factory.mktemp("qlib")
    entries = write_library(
        d / "ground", subjects=3, conditions=("lying", "hanging", "standing"), seconds=16, seed=7
    )
    for e in entries:
        ingest(d / "lib", [d / "ground" / e["bvh"]], e["condition"], e["subject"])
    return d / "lib"


@pytest.fixture(scope="session")
def swim():
    return synthesize(random_subject("crawl", seed=4044), "underwater", seconds=20, seed=44, subject="S09")


def errors(res, truth) -> dict[str, float]:
    t = res.t
    frames = np.clip(np.searchsorted(t, truth.t - 1e-9), 0, t.size - 1)
    err = np.degrees(quat_angle(res.rotations[frames], truth.rotations)).mean(axis=0)
    return dict(zip(BONES, err, strict=True))


@pytest.mark.parametrize(
    "options", [{}, {"fps": None}, {"integrator": "paper", "k": 3}, {"legs": "free", "blend": 0.3}]
)
def test_segments_rebuilt_in_blocks_give_the_same_swim(library: Path, swim, monkeypatch, options):
    """Blocks of one or two segments (each with its neighbour's track for the fade) give
    what one block of all segments gives: the blocks only bound the memory."""
    from mocapdb.query import limbs

    rec = simulate(swim.motion, "waa006", seed=3)
    lib = Library(library)
    whole = lib.reconstruct(rec, **options)
    for size in (1, 2):
        monkeypatch.setattr(limbs, "BLOCK_SEGMENTS", size)
        blocks = lib.reconstruct(rec, **options)
        np.testing.assert_allclose(quat_angle(blocks.rotations, whole.rotations), 0.0, atol=1e-9)
        for part, owner in whole.owner.items():
            np.testing.assert_array_equal(blocks.owner[part], owner)


def test_hybrid_beats_action_capture_on_forearms_and_calves(library: Path, swim):
    rec = simulate(swim.motion, "waa006", seed=3)
    lib = Library(library)
    hy = errors(lib.reconstruct(rec, method="hybrid", fps=None), swim.motion)
    ac = errors(lib.reconstruct(rec, method="action-capture", fps=None), swim.motion)
    for side in ("l", "r"):
        assert hy[f"{side}_forearm"] < ac[f"{side}_forearm"]
        assert hy[f"{side}_calf"] < ac[f"{side}_calf"]
    assert hy["trunk"] < 3.0  # the fusion filter rejects the swim's accelerations


def test_same_motion_in_library_noise_off_reproduces_it(tmp_path: Path):
    """No convention errors: a swim ingested as the library, queried with its own ideal
    sensors, comes back within a stated bound."""
    params = SwimParams(speed=0.0, period_jitter=0.0, amp_jitter=0.0)  # no root accelerations
    clip = synthesize(params, "underwater", seconds=16, seed=2)
    from mocapdb.io.bvh_writer import write_bvh

    path = write_bvh(clip.motion, tmp_path / "swim.bvh")
    ingest(tmp_path / "self", [path], "lying", "S00")
    rec = simulate(clip.motion, "ideal")
    opts = ReconstructOptions(policy={"l_arm": "lying", "r_arm": "lying"}, trunk="tilt", fps=None, blend=0.0)
    res = Library(tmp_path / "self").reconstruct(rec, opts)
    err = errors(res, clip.motion)
    # trunk and head from the accelerometer of a still-rooted swimmer: centripetal terms only
    assert err["trunk"] < 1.0 and err["head"] < 2.0
    for b in ("l_upper_arm", "l_forearm", "l_hand", "r_forearm", "l_thigh", "l_calf", "r_foot"):
        assert err[b] < 1.5, (b, err[b])


def test_missing_sensors_fall_back_and_say_so(library: Path, swim):
    full = simulate(swim.motion, "waa006", seed=1)
    keep = ("l_wrist", "waist")
    idx = [full.sensors.index(s) for s in keep]
    rec = Recording(full.t, keep, full.acc[:, idx], full.gyro[:, idx], full.rate, full.meta)
    res = Library(library).reconstruct(rec)
    parts = res.report["parts"]
    assert parts["l_arm"]["segments"] > 5
    assert parts["r_arm"]["source"].startswith("neutral (no r_wrist sensor")
    assert "no head sensor: head follows the trunk" in res.report["warnings"]
    np.testing.assert_allclose(res.rotations[:, BONE_INDEX["head"]], res.rotations[:, BONE_INDEX["trunk"]])


def test_a_wrist_only_report_says_what_it_did_not_measure(library: Path, swim):
    full = simulate(swim.motion, "waa006", seed=1)
    keep = ("l_wrist", "r_wrist")
    idx = [full.sensors.index(s) for s in keep]
    rec = Recording(full.t, keep, full.acc[:, idx], full.gyro[:, idx], full.rate, full.meta)
    r = Library(library).reconstruct(rec, ReconstructOptions(pool_length=25.0)).report
    assert r["body_roll_deg"] is None and r["kick_cycle_rate_cpm"] is None and r["kick_cycles"] == {}
    lines = report_text(r)
    assert (
        "kick: not measured (no ankle sensor)" in lines
        and "body roll: not measured (no waist sensor)" in lines
    )
    assert r["cycle_rate_cpm"] == pytest.approx(swim.params.stroke_rate, rel=0.05)
    (bout,) = r["laps"]  # one 20 s swim, no rests
    assert r["bouts"] == [{"t0": bout["t0"], "t1": bout["t1"], "laps": 1}] and r["turns"] == []
    assert bout["strokes"] == round(bout["cycles"] * 2) and bout["strokes"] > 20
    assert bout["distance_per_stroke_m"] == pytest.approx(25.0 / bout["strokes"], abs=1e-3)
    assert bout["stroke_rate_spm"] == pytest.approx(2 * bout["cycle_rate_cpm"], rel=1e-3)


_GROUPS = {
    "trunk": ["trunk"],
    "head": ["head"],
    "upper arm": ["l_upper_arm", "r_upper_arm"],
    "forearm": ["l_forearm", "r_forearm"],
    "hand": ["l_hand", "r_hand"],
    "thigh": ["l_thigh", "r_thigh"],
    "calf": ["l_calf", "r_calf"],
    "foot": ["l_foot", "r_foot"],
}


def _ends_and_middle(res, truth) -> np.ndarray:
    """Per bone group (rows: first second, the seconds between, last second) the mean
    bone-direction error, deg."""
    from mocapdb.analysis.evaluate import frame_errors, resample_to

    _, d = frame_errors(resample_to(res.t, res.rotations, truth.t), truth.rotations)
    t = truth.t - truth.t[0]
    spans = (t < 1.0, (t >= 1.0) & (t <= t[-1] - 1.0), t > t[-1] - 1.0)
    return np.array(
        [[d[m][:, [BONE_INDEX[b] for b in bones]].mean() for bones in _GROUPS.values()] for m in spans]
    )


def test_swims_cut_mid_stroke_are_as_right_at_their_ends_as_between(library: Path):
    """Synthetic swims cut at random frames (a unit test: our generator on both sides):
    start-up and the partial strokes at both ends cost at most 1.5x the middle's error,
    for every bone group, over four swims."""
    rng = np.random.default_rng(5)
    lib = Library(library)
    errs = []
    for k in range(4):
        swim = synthesize(random_subject("crawl", seed=7000 + k), "underwater", seconds=16, seed=70 + k)
        fps = swim.motion.fps
        cut = swim.motion.slice(
            int(rng.uniform(1, 3) * fps), swim.motion.n_frames - int(rng.uniform(1, 3) * fps)
        )
        errs.append(_ends_and_middle(lib.reconstruct(simulate(cut, "waa006", seed=k), fps=None), cut))
    first, middle, last = np.mean(errs, axis=0)
    assert np.all(first <= 1.5 * middle), dict(zip(_GROUPS, (first / middle).round(2), strict=True))
    assert np.all(last <= 1.5 * middle), dict(zip(_GROUPS, (last / middle).round(2), strict=True))


def test_the_real_take_is_upright_from_its_first_frame(library: Path):
    """The shared CMU crawl starts mid-stroke: its trunk and head in the first second are
    as right as in the rest (the fusion filter starts from its own backward run)."""
    from mocapdb.analysis.evaluate import truth_in_swim_frame
    from mocapdb.io.motion import read_motion

    take = need_data(SHARED_DATA / "bvh-cmu126" / "126_11_first_half.bvh")
    truth = truth_in_swim_frame(read_motion(take), "lying")
    first, middle, _ = _ends_and_middle(
        Library(library).reconstruct(simulate(truth, "waa006", seed=0), fps=None), truth
    )
    for g in ("trunk", "head"):
        k = list(_GROUPS).index(g)
        assert first[k] <= 1.5 * middle[k], (g, first[k], middle[k])


def test_legs_that_do_not_kick_give_no_kick_rate_and_say_why(library: Path):
    params = replace(random_subject("crawl", seed=4044), kick_amp_deg=0.5, knee_bend_deg=0.5)
    swim = synthesize(params, "underwater", seconds=20, seed=44, subject="S09")
    r = Library(library).reconstruct(simulate(swim.motion, "waa006", seed=1)).report
    assert r["kick_cycle_rate_cpm"] is None
    for leg in ("l_leg", "r_leg"):
        why = r["parts"][leg]["rhythm"]["rate_reason"]
        assert why.startswith(("the calf swings only", "0 whole cycles", "1 whole cycle")), why
        assert why in r["kick_rate_reason"]
    assert f"kick: not measured ({r['kick_rate_reason']})" in report_text(r)
    assert r["cycle_rate_cpm"] == pytest.approx(params.stroke_rate, rel=0.05)  # the arms still count


def test_the_real_takes_kick_rate_and_swing_are_its_calves(tmp_path: Path):
    """The shared CMU crawl's legs kick small but real: the calves swing 23-24° a cycle
    relative to the trunk at 2.5 Hz (their elevation's peaks in the capture). The rate and
    swing read from the simulated ankle and waist sensors are those."""
    from scipy.signal import find_peaks

    from mocapdb.analysis.evaluate import truth_in_swim_frame
    from mocapdb.core.skeleton import REST_DIRECTIONS
    from mocapdb.io.motion import read_motion

    take = need_data(SHARED_DATA / "bvh-cmu126" / "126_11_first_half.bvh")
    truth = truth_in_swim_frame(read_motion(take), "lying")
    ingest(tmp_path / "lib", [take], "lying", "S126")
    r = (
        Library(tmp_path / "lib")
        .reconstruct(simulate(truth, "waa006", seed=0), policy=dict.fromkeys(PARTS, "lying"))
        .report
    )
    trunk = truth.rotations[:, BONE_INDEX["trunk"]]
    for side in "lr":
        calf = quat_apply(
            quat_mul(quat_conj(trunk), truth.rotations[:, BONE_INDEX[f"{side}_calf"]]),
            REST_DIRECTIONS[BONE_INDEX[f"{side}_calf"]],
        )
        up = np.degrees(np.arctan2(calf[:, 1], np.hypot(calf[:, 0], calf[:, 2])))
        peaks, _ = find_peaks(up, distance=int(0.2 * truth.fps), prominence=5)
        period = float(np.median(np.diff(peaks))) / truth.fps
        swing = float(np.median([np.ptp(up[a:b]) for a, b in pairwise(peaks)]))
        got = r["parts"][f"{side}_leg"]["rhythm"]
        assert got["rate_reason"] is None
        assert got["rate_cpm"] == pytest.approx(60 / period, rel=0.03)
        assert got["swing_deg"] == pytest.approx(swing, abs=3.0)


def test_pinned_version_answers_as_before(library: Path, swim, tmp_path: Path):
    import shutil

    lib_copy = tmp_path / "copy"
    shutil.copytree(library, lib_copy)
    rec = simulate(swim.motion, "waa006", seed=5)
    before = Library(lib_copy).query(rec, part="l_arm", k=3)
    v = Library(lib_copy).version
    extra = synthesize(random_subject("crawl", seed=99), "standing", seconds=12, seed=9)
    from mocapdb.io.bvh_writer import write_bvh

    ingest(lib_copy, [write_bvh(extra.motion, tmp_path / "x.bvh")], "standing", "S99")
    again = Library(lib_copy, version=v).query(rec, part="l_arm", k=3)
    assert [[m.segment_id for m in row] for row in again["l_arm"]] == [
        [m.segment_id for m in row] for row in before["l_arm"]
    ]


def test_cli_query_and_reconstruct(library: Path, swim, tmp_path: Path, capsys):
    rec_path = write_recording(simulate(swim.motion, "waa006", seed=2), tmp_path / "swim.parquet")
    assert main(["query", str(library), str(rec_path), "--part", "l_arm", "--k", "5", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    rows = out["parts"]["l_arm"]
    assert len(rows) > 5 and all(len(r) == 5 for r in rows)
    assert rows[0][0]["condition"] == "standing" and rows[0][0]["rank"] == 0
    assert rows[0][0]["distance"] <= rows[0][1]["distance"]
    # memory-mapped indexes answer exactly the same
    assert (
        main(["query", str(library), str(rec_path), "--part", "l_arm", "--k", "5", "--json", "--mmap"]) == 0
    )
    assert json.loads(capsys.readouterr().out)["parts"]["l_arm"] == rows
    args = ["reconstruct", str(library), str(rec_path), "--out", str(tmp_path / "r.bvh")]
    args += ["--parquet", str(tmp_path / "r.parquet"), "--report", str(tmp_path / "r.json")]
    assert main(args) == 0
    capsys.readouterr()
    report = json.loads((tmp_path / "r.json").read_text())
    assert report["cycle_rate_cpm"] == pytest.approx(swim.params.stroke_rate, rel=0.05)
    assert report["style"] == "crawl" and report["strokes_per_cycle"] == 2
    assert report["stroke_rate_spm"] == pytest.approx(2 * report["cycle_rate_cpm"], rel=1e-3)
    assert report["kick_cycle_rate_cpm"] == pytest.approx(swim.labels.kick_rate, rel=0.05)
    assert 30 < report["body_roll_deg"]["max_abs"] < 60
    import pyarrow.parquet as pq

    table = pq.read_table(tmp_path / "r.parquet")
    assert {"t", "l_forearm.qw", "r_calf.p1z", "l_arm.segment_id", "r_leg.distance"} <= set(
        table.column_names
    )
    meta = pq.ParquetFile(tmp_path / "r.parquet").metadata.row_group(0)
    encodings = {meta.column(c).path_in_schema: meta.column(c).encodings for c in range(meta.num_columns)}
    # a dictionary for the repeating segment ids only: no two floats repeat
    assert any("DICTIONARY" in e for e in encodings["l_arm.segment_id"])
    assert not any("DICTIONARY" in e for e in encodings["l_forearm.qw"] + encodings["r_leg.distance"])
    from mocapdb.io.motion import read_motion

    assert read_motion(tmp_path / "r.bvh").rig == "mocapdb"


def test_cli_reconstruct_bad_inputs_exit_2(library: Path, tmp_path: Path, capsys):
    bad = tmp_path / "bad.csv"
    bad.write_text("t,foo\n0,1\n")
    assert main(["reconstruct", str(library), str(bad), "--out", str(tmp_path / "x.bvh")]) == 2
    assert "no sensor columns" in capsys.readouterr().err
    good = write_recording(simulate(synthesize(seconds=4).motion, "ideal"), tmp_path / "g.parquet")
    assert (
        main(["reconstruct", str(library), str(good), "--out", str(tmp_path / "x.bvh"), "--method", "magic"])
        == 2
    )
    assert "invalid choice: 'magic'" in capsys.readouterr().err
    assert main(["query", str(tmp_path), str(good)]) == 2
    assert "not a mocapdb library" in capsys.readouterr().err


def test_options_are_validated():
    with pytest.raises(InputError, match="integrator must be one of"):
        ReconstructOptions(integrator="rk4")
    with pytest.raises(InputError, match="unknown condition 'wet' for l_arm"):
        ReconstructOptions(policy={"l_arm": "wet"})


def test_smartwatch_recordings_reconstruct_with_plausible_stroke_rates(library: Path):
    files = sorted(need_data(BRUNNER).glob("*/Freestyle*.csv"))[:4]
    lib = Library(library)
    rates = []
    for f in files:
        rec = read_recording(f, format="brunner2019")
        res = lib.reconstruct(rec)
        assert res.report["parts"]["l_arm"]["segments"] > 0
        for bout in res.report["laps"]:
            r = bout.get("l_arm", {}).get("cycle_rate_cpm")
            if bout.get("label") == "crawl" and r:
                rates.append(r)
    assert len(rates) >= 4
    assert 15 < np.median(rates) < 70


def test_trunk_relative_initial_pose_rescues_arms_from_the_lying_table(library: Path, swim):
    """Arms matched from lying carry the table's missing roll in their initial pose; taking
    it relative to the match's trunk and putting it on the swimmer's trunk removes most
    of that (the seed's reason for standing arms, measured)."""
    rec = simulate(swim.motion, "waa006", seed=3)
    lib = Library(library)
    policy = {"l_arm": "lying", "r_arm": "lying"}
    glob = errors(lib.reconstruct(rec, policy=policy, fps=None), swim.motion)
    rel = errors(lib.reconstruct(rec, policy=policy, fps=None, init_frame="trunk"), swim.motion)
    for side in ("l", "r"):
        assert rel[f"{side}_forearm"] < 0.7 * glob[f"{side}_forearm"]


def test_output_frames_span_the_recording_at_the_output_rate(library: Path, swim):
    """At the default 100 fps the frames start at the recording's first sample, step 1/100 s
    and end within one frame of its last (no frame dropped), and each holds the pose the
    recording's own rate gives at that instant (frames placed by the recording's rate,
    not the output's)."""
    rec = simulate(swim.motion, "waa006", seed=3)
    lib = Library(library)
    out = lib.reconstruct(rec)  # fps 100, the default
    native = lib.reconstruct(rec, fps=None)
    assert out.t[0] == rec.t[0] and rec.t[-1] - 0.01 < out.t[-1] <= rec.t[-1]
    np.testing.assert_allclose(np.diff(out.t), 0.01, atol=1e-9)
    assert out.rotations.shape[0] == out.t.size == int(np.floor((rec.t[-1] - rec.t[0]) * 100 + 1e-9)) + 1
    from mocapdb.analysis.evaluate import resample_to

    there = resample_to(native.t, native.rotations, out.t)
    assert float(np.degrees(quat_angle(out.rotations, there)).max()) < 1.0
    # and scored at the default rate, the swim is as good as at the recording's
    assert (
        np.mean(list(errors(out, swim.motion).values()))
        < np.mean(list(errors(native, swim.motion).values())) + 0.5
    )


def test_the_fusion_filter_rejects_swimming_accelerations():
    """A sensor held still at a 30° roll and 10° pitch whose accelerometer adds bursts of
    0.8 g forward acceleration (0.5 s on, 0.5 s off, as a pull's surge): the filter trusts
    the accelerometer only near 1 g, so its tilt stays within 2° of the truth; a filter
    that trusted every sample would lean some 20° into each burst."""
    from mocapdb.core.skeleton import FORWARD, UP

    rate, n = 100.0, 2000
    truth = T.roll_pitch_rotation(np.radians([30.0]), np.radians([10.0]))[0]
    t = np.arange(n) / rate
    surge = np.where((t % 1.0) >= 0.5, 0.8 * G, 0.0)
    world = surge[:, None] * FORWARD + G * UP  # specific force: the surge plus gravity
    acc = quat_apply(quat_conj(np.tile(truth, (n, 1))), world)
    gamma, beta = T.tilt_fusion(acc, np.zeros((n, 3)), rate, np.array([0.0, G, 0.0]))
    err = np.degrees(quat_angle(T.roll_pitch_rotation(gamma, beta), truth))
    assert err.max() < 2.0
    raw = np.degrees(
        quat_angle(T.roll_pitch_rotation(*T.roll_pitch_full(acc, np.array([0.0, G, 0.0]))), truth)
    )
    assert raw.max() > 20.0  # the bursts are strong: the accelerometer alone leans into them


def _files(folder: Path) -> dict:
    """Every file under ``folder``: its size, modification time and SHA-256."""
    import hashlib

    return {
        p.relative_to(folder): (
            p.stat().st_size,
            p.stat().st_mtime_ns,
            hashlib.sha256(p.read_bytes()).hexdigest(),
        )
        for p in folder.rglob("*")
        if p.is_file()
    }


def test_reads_never_write(library: Path, swim, tmp_path: Path, monkeypatch):
    """A query and a reconstruction of a library on a read-only share succeed and change
    nothing: no file is written, touched or added, and the writer lock is never taken."""
    import os
    import shutil

    import filelock

    copy = tmp_path / "share"
    shutil.copytree(library, copy)
    before = _files(copy)

    def no_lock(*args, **kwargs):
        raise AssertionError("a read took the library's writer lock")

    monkeypatch.setattr(filelock.FileLock, "acquire", no_lock)
    for p in [copy, *copy.rglob("*")]:
        os.chmod(p, 0o555 if p.is_dir() else 0o444)
    try:
        rec = simulate(swim.motion, "waa006", seed=3)
        lib = Library(copy, version=1)
        assert lib.query(rec, "l_arm", policy={"l_arm": "lying"})["l_arm"]  # v1: lying clips only
        assert np.isfinite(Library(copy).reconstruct(rec, method="action-capture").rotations).all()
        assert np.isfinite(lib.reconstruct(rec, policy=dict.fromkeys(PARTS, "lying")).rotations).all()
    finally:
        for p in [copy, *copy.rglob("*")]:
            os.chmod(p, 0o755 if p.is_dir() else 0o644)
    assert _files(copy) == before


def test_a_version_without_indexes_is_an_error_naming_the_command_that_builds_them(
    library: Path, tmp_path: Path
):
    import json
    import shutil

    from mocapdb.core.errors import LibraryError

    copy = tmp_path / "noindex"
    shutil.copytree(library, copy)
    manifest = copy / "indexes" / "manifest.json"
    data = json.loads(manifest.read_text())
    data["versions"].pop("2")
    manifest.write_text(json.dumps(data))
    before = _files(copy)
    with pytest.raises(
        LibraryError, match=r"version 2 has no indexes built; build them with `mocapdb index .* --version 2`"
    ):
        Library(copy, version=2).query(simulate(synthesize(seconds=8).motion, "ideal"), "l_arm")
    assert _files(copy) == before


def test_the_reported_style_is_the_majority_and_a_tie_goes_to_the_nearer_matches():
    """Votes of the arms' best matches; with as many for two strokes, the stroke whose
    matches are nearer wins, whatever order the votes came in (not hash order)."""
    from mocapdb.query.match import Match
    from mocapdb.query.report import _style
    from mocapdb.signals.segment import Segment

    def m(stroke: str, d: float) -> list[Match]:
        seg = Segment("l_arm", 0, 10, 0.0, 1.0, 1.0)
        return [Match("l_arm", seg, 0, d, "s", "c", "S1", "lying", stroke, 0, 10, 1.0)]

    rows = [m("crawl", 2.0), m("butterfly", 1.0), m("crawl", 2.0), m("butterfly", 1.0)]
    for order in (rows, rows[::-1], rows[1:] + rows[:1]):
        assert _style({"l_arm": order}) == "butterfly"
    assert _style({"l_arm": [*rows, m("crawl", 9.0)]}) == "crawl"  # the majority first
    assert _style({"l_arm": []}) is None


def test_query_gives_a_table_of_its_matches(library: Path, swim):
    """``Library.query`` is still a dict of matches per part; ``to_pandas`` is one row per
    match with the recording segment it answers and the library segment it is."""
    from mocapdb.query.match import MATCH_COLUMNS

    q = Library(library).query(simulate(swim.motion, seed=1), k=3)
    assert isinstance(q, dict) and set(q) == {"l_arm", "r_arm", "l_leg", "r_leg"}
    df = q.to_pandas()
    assert list(df.columns) == list(MATCH_COLUMNS)
    assert len(df) == sum(len(row) for rows in q.values() for row in rows)
    first = q["l_arm"][0][0]
    row = df[(df.part == "l_arm") & (df.segment == 1) & (df["rank"] == 0)].iloc[0]
    assert (row.segment_id, row.subject, row.start_frame) == (
        first.segment_id,
        first.subject,
        first.start_frame,
    )
    assert (df.groupby(["part", "segment"])["distance"].apply(lambda d: d.is_monotonic_increasing)).all()
