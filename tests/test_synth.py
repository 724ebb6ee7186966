"""The synthetic swimmer: parameters measured back from the motion, labels, conditions."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from mocapdb.core.rotations import quat_angle, quat_apply
from mocapdb.core.skeleton import BONE_INDEX
from mocapdb.io.motion import read_motion
from mocapdb.signals.simulate import bone_angular_velocity
from mocapdb.synth.library import random_subject, write_library
from mocapdb.synth.swimmer import CONDITIONS, STYLES, SwimParams, synthesize


def trunk_roll_deg(motion) -> np.ndarray:
    """Roll of the trunk about its long axis: angle of the lateral axis out of the horizontal."""
    lateral = quat_apply(motion.bone("trunk"), np.array([0.0, 0.0, 1.0]))
    return np.degrees(np.arcsin(np.clip(lateral @ motion.up, -1, 1)))


@pytest.mark.parametrize("roll", [30.0, 45.0])
def test_roll_amplitude_matches_the_parameter(roll: float):
    clip = synthesize(SwimParams(roll_deg=roll, amp_jitter=0.0), "underwater", seconds=12, seed=1)
    r = trunk_roll_deg(clip.motion)
    assert np.percentile(r, 99.5) == pytest.approx(roll, abs=1.5)
    assert np.percentile(r, 0.5) == pytest.approx(-roll, abs=1.5)


@pytest.mark.parametrize(
    ("style", "rate"),
    [("crawl", 52.0), ("backstroke", 40.0), ("breaststroke", 30.0), ("butterfly", 45.0)],
)
def test_stroke_and_kick_rates_measured_back(style: str, rate: float):
    p = SwimParams.for_style(style, stroke_rate=rate)
    clip = synthesize(p, "underwater", seconds=30, seed=3)
    # stroke rate from the spectrum of the forearm angular speed, independent of the labels
    w = np.linalg.norm(bone_angular_velocity(clip.motion, "l_forearm"), axis=-1)
    spec = np.abs(np.fft.rfft(w - w.mean()))
    freqs = np.fft.rfftfreq(w.size, 1 / clip.motion.fps) * 60
    band = (freqs > 0.6 * rate) & (freqs < 1.4 * rate)
    assert freqs[band][np.argmax(spec[band])] == pytest.approx(rate, rel=0.05)
    # and from the labels
    for part in ("l_arm", "r_arm"):
        assert 60 / np.diff(clip.labels.arms[part]).mean() == pytest.approx(rate, rel=0.03)
    kick = rate * {"crawl": 3, "backstroke": 3, "breaststroke": 1, "butterfly": 2}[style]
    assert clip.labels.kick_rate == pytest.approx(kick)
    for part in ("l_leg", "r_leg"):
        assert 60 / np.diff(clip.labels.legs[part]).mean() == pytest.approx(kick, rel=0.03)


def test_arm_labels_sit_at_glide_minima_and_alternate():
    clip = synthesize(SwimParams(), "underwater", seconds=15, seed=2)
    m = clip.motion
    speed = np.linalg.norm(bone_angular_velocity(m, "l_forearm"), axis=-1)
    speed = np.convolve(speed, np.ones(5) / 5, mode="same")  # the 40 ms average at 120 fps
    period = 60 / clip.params.stroke_rate
    for t in clip.labels.arms["l_arm"]:
        i = int(round(t * m.fps))
        win = slice(max(i - int(0.1 * period * m.fps), 0), i + int(0.1 * period * m.fps))
        assert speed[i] == pytest.approx(speed[win].min())
        # at the glide the forearm points forward, within 35° of +X
        d = quat_apply(m.bone("l_forearm")[i], [0.0, 0.0, -1.0])
        assert np.degrees(np.arccos(d[0])) < 35
    left, right = np.array(clip.labels.arms["l_arm"]), np.array(clip.labels.arms["r_arm"])
    lag = np.median([np.min(np.abs(right - t)) for t in left]) / period
    assert lag == pytest.approx(0.5, abs=0.1)


def test_kick_labels_are_upward_zero_crossings_of_the_hinge_velocity():
    clip = synthesize(SwimParams(), "lying", seconds=8, seed=5)
    m = clip.motion
    ankle_y = (m.positions[:, BONE_INDEX["l_calf"], 1] - m.positions[:, BONE_INDEX["l_calf"], 0]) @ m.up
    v = np.gradient(ankle_y, 1 / m.fps)
    for t in clip.labels.legs["l_leg"][1:-1]:
        i = int(round(t * m.fps))
        # just after the crossing the ankle rises relative to the knee, just before it sank
        assert v[min(i + 4, v.size - 1)] > 0 > v[max(i - 4, 0)]


def test_conditions_as_the_capture_sees_them():
    p = SwimParams()
    stand = synthesize(p, "standing", seconds=4, seed=1).motion
    trunk_up = quat_apply(stand.bone("trunk"), [1.0, 0, 0]) @ stand.up
    assert trunk_up.min() > 0.95  # standing is vertical
    legs = stand.bone("l_calf")
    assert quat_angle(legs, legs[0]).max() < 1e-9  # legs stand still
    assert np.ptp(trunk_roll_deg_vertical(stand)) > 50  # free trunk roll
    lying = synthesize(p, "lying", seconds=8, seed=1).motion
    assert np.abs(trunk_roll_deg(lying)).max() < 6  # roll suppressed on the table
    hanging = synthesize(p, "hanging", seconds=8, seed=1).motion
    assert 6 < np.abs(trunk_roll_deg(hanging)).max() < 16  # damped

    # hanging swings in yaw with the arms; lying does not
    def yaw(m):
        fwd = quat_apply(m.bone("trunk"), [1.0, 0, 0])
        return np.degrees(np.unwrap(np.arctan2(fwd[:, 2], fwd[:, 0])))

    assert np.ptp(yaw(hanging)) > 8 > np.ptp(yaw(lying))

    # the lying table keeps the pulling hand near the height of the shoulder
    def depth(m):
        rel = m.positions[:, BONE_INDEX["l_hand"], 1] - m.positions[:, BONE_INDEX["l_upper_arm"], 0]
        return np.percentile(rel @ m.up, 2)

    under = synthesize(p, "underwater", seconds=8, seed=1).motion
    assert depth(lying) > 0.7 * depth(under)


def trunk_roll_deg_vertical(motion) -> np.ndarray:
    lateral = quat_apply(motion.bone("trunk"), np.array([0.0, 0.0, 1.0]))
    return np.degrees(np.unwrap(np.arctan2(lateral[:, 2], lateral[:, 0])))


@pytest.mark.parametrize("style", STYLES)
def test_every_style_and_condition_synthesises(style: str):
    for cond in CONDITIONS:
        clip = synthesize(SwimParams.for_style(style), cond, seconds=4, fps=60, seed=0)
        assert clip.motion.n_frames == 240
        assert len(clip.labels.arms["l_arm"]) >= 2


def test_bad_parameters_are_rejected_clearly():
    with pytest.raises(ValueError, match="stroke_rate must be 10–80"):
        SwimParams(stroke_rate=200)
    with pytest.raises(ValueError, match="style must be one of"):
        SwimParams.for_style("doggy")
    with pytest.raises(ValueError, match="condition must be one of"):
        synthesize(SwimParams(), "flying")


def test_library_files_round_trip(tmp_path: Path):
    entries = write_library(tmp_path, subjects=2, conditions=("lying", "standing"), seconds=3, fps=60)
    manifest = json.loads((tmp_path / "manifest.json").read_text())
    assert [e["name"] for e in manifest["clips"]] == [e["name"] for e in entries]
    assert len(entries) == 4
    e = entries[0]
    labels = json.loads((tmp_path / e["labels"]).read_text())
    assert set(labels["arms"]) == {"l_arm", "r_arm"}
    m = read_motion(tmp_path / e["bvh"])
    assert m.rig == "mocapdb"
    np.testing.assert_allclose(m.up, [0, 1, 0])
    # subjects differ in anthropometrics
    a, b = random_subject(seed=1), random_subject(seed=2)
    assert a.height != b.height


def test_the_wide_spread_covers_the_real_crawls_tempo_and_leaves_narrow_swimmers_alone():
    from mocapdb.synth.library import random_subject

    narrow = [random_subject("crawl", seed=s) for s in range(40)]
    wide = [random_subject("crawl", seed=s, spread="wide") for s in range(40)]
    for a, b in zip(narrow, wide, strict=True):  # the narrow draws are made first and kept
        assert (a.height, a.roll_deg, a.kick_amp_deg) == (b.height, b.roll_deg, b.kick_amp_deg)
    assert min(w.stroke_rate for w in wide) < 60 / 2.0 < max(w.stroke_rate for w in wide)  # 126_11: 2.3 s
    assert min(n.stroke_rate for n in narrow) > 60 / 1.8
    assert max(w.lying_roll for w in wide) > 0.5 and all(n.lying_roll == 0.1 for n in narrow)
    with pytest.raises(ValueError, match="spread must be one of"):
        random_subject("crawl", spread="huge")


def test_a_longer_glide_keeps_the_arm_still_longer():
    from mocapdb.signals.simulate import simulate
    from mocapdb.synth.library import random_subject

    def still_share(glide: float) -> float:
        p = random_subject("crawl", seed=4, glide=glide, period_jitter=0.0, amp_jitter=0.0)
        rec = simulate(synthesize(p, "underwater", seconds=20, seed=4).motion, "ideal", sensors=("l_wrist",))
        w = np.linalg.norm(rec.gyro[:, 0], axis=1)
        return float(np.mean(w < 0.2 * np.percentile(w, 95)))

    assert still_share(0.5) > still_share(0.0) + 0.03
    with pytest.raises(ValueError, match=r"glide must be 0–0\.8"):
        random_subject("crawl", glide=0.9)
