"""Segmentation against known answers and against the synthetic swimmer's true labels."""

from __future__ import annotations

from itertools import pairwise

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from mocapdb.core.skeleton import HINGE_AXIS
from mocapdb.signals.parts import rhythm
from mocapdb.signals.segment import (
    Segment,
    _percentile_of_runs,
    arm_boundaries,
    boundary_accuracy,
    estimate_period,
    kick_up_starts,
    leg_boundaries,
    segments_from_boundaries,
)
from mocapdb.signals.simulate import Device, simulate
from mocapdb.synth.library import random_subject
from mocapdb.synth.swimmer import SwimParams, synthesize

RATE = 200.0


def glide_signal(period: float, seconds: float, phase0: float = 0.3) -> tuple[np.ndarray, np.ndarray]:
    """A wrist gyro whose norm has one broad, slow glide per cycle at known times."""
    t = np.arange(int(seconds * RATE)) / RATE
    u = np.mod(t / period + phase0, 1.0)
    # slow glide around u = 0 (broad trough), a brief dip at u = 0.5, fast elsewhere
    speed = (
        6.0 - 5.5 * np.exp(-((np.minimum(u, 1 - u) / 0.08) ** 2)) - 3.0 * np.exp(-(((u - 0.5) / 0.02) ** 2))
    )
    gyro = np.stack([speed * np.cos(3 * t), speed * np.sin(3 * t), np.zeros_like(t)], axis=-1)
    truth = (np.arange(-1, seconds / period + 1) - phase0) * period
    return gyro, truth[(truth > 0) & (truth < seconds)]


@pytest.mark.parametrize("period", [1.0, 1.4, 2.2])
def test_period_of_a_known_signal(period: float):
    gyro, _ = glide_signal(period, 20.0)
    est = estimate_period(np.linalg.norm(gyro, axis=-1), RATE, (0.5, 5.0))
    assert est == pytest.approx(period, rel=0.01)


@pytest.mark.parametrize("period", [1.0, 1.6])
def test_arm_boundaries_at_the_broad_glide_minimum_not_the_sharp_dip(period: float):
    gyro, truth = glide_signal(period, 20.0)
    b, _, _ = arm_boundaries(gyro, RATE)
    found = b / RATE
    acc = boundary_accuracy(found, truth, period, tol=0.01)
    assert acc["recall"] == 1.0 and acc["precision"] == 1.0
    # partial cycles at the ends are dropped: every boundary has a full glide around it
    assert found.min() > 0.1 * period and found.max() < 20.0 - 0.1 * period


def test_kick_up_starts_from_negative_to_positive_with_hysteresis():
    t = np.arange(0, 10, 1 / RATE)
    f = 2.0
    v = np.sin(2 * np.pi * f * t)
    v = v + 0.05 * np.sin(2 * np.pi * 40 * t)  # ripple that crosses zero near each crossing
    starts = kick_up_starts(v, 0.25, int(0.5 * RATE / f))
    np.testing.assert_allclose(t[starts], np.arange(1, 20) / f, atol=0.01)
    # a wiggle about zero that never reaches the threshold starts nothing
    quiet = 0.1 * np.sin(2 * np.pi * 5 * t)
    assert kick_up_starts(quiet, 0.25, 10).size == 0


def test_leg_boundaries_on_a_hinge_rotation():
    t = np.arange(0, 12, 1 / RATE)
    f = 2.5
    hinge = 4.0 * np.sin(2 * np.pi * f * t)  # rad/s about the hinge axis
    gyro = hinge[:, None] * HINGE_AXIS + 0.3 * np.array([1.0, 0.0, 0.0]) * np.cos(7 * t)[:, None]
    b, period, _ = leg_boundaries(gyro, RATE)
    assert period == pytest.approx(1 / f, rel=0.01)
    np.testing.assert_allclose(t[b], np.arange(1, 30) / f, atol=0.01)


def test_segments_between_boundaries_with_confidence():
    t = np.arange(1000) / 100.0
    segs = segments_from_boundaries("l_arm", [100, 220, 340, 700], t, period=1.2)
    assert [(s.start, s.stop) for s in segs] == [(100, 220), (220, 340), (340, 700)]
    assert segs[0].duration == pytest.approx(1.2)
    assert segs[0].confidence == pytest.approx(1.0)
    assert segs[2].confidence < 0.01  # three times the period: an implausible cycle


CASES = [
    # style, stroke rate, device noise scale
    ("crawl", 38.0, 1.0),
    ("crawl", 55.0, 2.0),
    ("backstroke", 45.0, 1.0),
    ("butterfly", 50.0, 1.0),
]


@pytest.mark.parametrize(("style", "rate", "noise"), CASES)
def test_boundaries_match_truth_on_synthetic_swimmers(style: str, rate: float, noise: float):
    """≥ 95 % of arm and kick boundaries within ±3 % of the cycle period, over subjects.

    Arms on the lying table are left out: their truncated, mimed pull puts the glide
    minimum a systematic ~3 % of the period off (benchmarks/segmentation.py reports it);
    the default policy takes arms from standing."""
    hits = total = found = 0
    for subject in range(3):
        params = random_subject(style, seed=10 + subject, stroke_rate=rate)
        for cond in ("underwater", "standing", "lying", "hanging"):
            clip = synthesize(params, cond, seconds=25, seed=subject)
            dev = Device(gyro_noise=0.01 * noise, acc_noise=0.03 * noise)
            rec = simulate(clip.motion, dev, seed=subject)
            for part, sensor in (("l_arm", "l_wrist"), ("r_arm", "r_wrist"), ("l_leg", "l_ankle")):
                g = rec.bone_gyro(sensor)
                if part.endswith("arm"):
                    if cond == "lying":
                        continue
                    b, _, _ = arm_boundaries(g, rec.rate)
                    truth, period = clip.labels.arms[part], 60 / rate
                else:
                    if cond == "standing":
                        continue
                    b, _, _ = leg_boundaries(g, rec.rate)
                    truth, period = clip.labels.legs[part], 60 / clip.labels.kick_rate
                acc = boundary_accuracy(rec.t[b], truth, period, tol=0.03)
                hits += round(acc["recall"] * acc["truth"])
                total += acc["truth"]
                found += acc["found"]
    assert hits / total >= 0.95
    assert hits / found >= 0.95


def test_breaststroke_finds_one_boundary_per_cycle():
    clip = synthesize(SwimParams.for_style("breaststroke"), "underwater", seconds=30, seed=1)
    rec = simulate(clip.motion, "waa006", seed=1)
    for sensor, truth in (("l_wrist", clip.labels.arms["l_arm"]), ("l_ankle", clip.labels.legs["l_leg"])):
        g = rec.bone_gyro(sensor)
        b, _, _ = arm_boundaries(g, rec.rate) if sensor == "l_wrist" else leg_boundaries(g, rec.rate)
        acc = boundary_accuracy(rec.t[b], truth, 60 / clip.params.stroke_rate, tol=0.05)
        assert acc["recall"] >= 0.9 and acc["precision"] >= 0.9


@pytest.mark.parametrize("n", [9989, 10007, 12288])  # prime-ish, prime, smooth lengths
def test_period_of_a_sine_whatever_the_length(n: int):
    """The autocorrelation is padded to a length the FFT is fast at: the period of a sine
    comes out the same for any number of samples."""
    t = np.arange(n) / RATE
    est = estimate_period(np.sin(2 * np.pi * t / 1.3), RATE, (0.5, 5.0))
    assert est == pytest.approx(1.3, rel=2e-3)


@settings(max_examples=60, deadline=None)
@given(
    st.lists(st.integers(1, 40), min_size=1, max_size=12),
    st.integers(0, 2**31 - 1),
    st.sampled_from([5, 50, 90, 95]),
)
def test_percentile_of_runs_is_numpys_percentile_of_each_run(lengths, seed, q):
    x = np.random.default_rng(seed).normal(size=sum(lengths)).round(1)  # with ties
    got = _percentile_of_runs(x, np.asarray(lengths), q)
    edges = np.concatenate([[0], np.cumsum(lengths)])
    want = [np.percentile(x[a:b], q) for a, b in pairwise(edges)]
    np.testing.assert_allclose(got, want, rtol=0, atol=1e-12)


# ------------------------------------------------------------ rhythm: no rate from noise


def _cycles(n: int, length: int) -> list[Segment]:
    return [Segment("l_leg", k * length, (k + 1) * length, k * 0.4, (k + 1) * 0.4, 1.0) for k in range(n)]


def test_a_sine_well_above_the_noise_is_periodic_and_swings_its_known_angle():
    rate, f, amp = 100.0, 2.5, np.radians(12.0)  # a calf swinging ±12° at 2.5 Hz
    t = np.arange(1000) / rate
    w = amp * 2 * np.pi * f * np.cos(2 * np.pi * f * t)  # the hinge rate of amp·sin(2πft)
    noise = np.random.default_rng(0).normal(scale=0.01, size=(t.size, 3))
    gyro = noise + np.outer(w, HINGE_AXIS)
    r = rhythm(w, gyro, 1 / f, rate, _cycles(24, 40), relative=w)
    assert r.reason is None and r.periodicity > 0.99
    assert r.snr > 100  # a 3.3 rad/s rms swing over 0.01 rad/s of noise
    assert r.swing_deg == pytest.approx(24.0, abs=0.5)  # peak to peak: twice the amplitude


def test_noise_alone_gives_no_rate():
    rng = np.random.default_rng(1)
    gyro = rng.normal(scale=0.01, size=(1000, 3))
    signal = gyro @ HINGE_AXIS
    r = rhythm(signal, gyro, 0.4, 100.0, _cycles(24, 40))
    assert r.snr < 2 and r.reason.startswith("motion only")


def test_motion_that_does_not_repeat_gives_no_rate():
    rng = np.random.default_rng(2)
    walk = np.convolve(rng.normal(size=1200), np.ones(25) / 5, mode="same")  # smooth, large, aperiodic
    gyro = np.outer(walk, HINGE_AXIS) + rng.normal(scale=0.01, size=(1200, 3))
    r = rhythm(walk, gyro, 0.4, 100.0, _cycles(24, 40))
    assert r.snr > 10 and r.reason.startswith("not periodic")


def test_a_calf_that_swings_with_the_body_only_gives_no_kick():
    rate, f = 100.0, 2.5
    t = np.arange(1000) / rate
    body = np.radians(20.0) * 2 * np.pi * f * np.cos(2 * np.pi * f * t)  # the trunk pitching
    gyro = np.outer(body, HINGE_AXIS) + np.random.default_rng(3).normal(scale=0.01, size=(t.size, 3))
    r = rhythm(body, gyro, 1 / f, rate, _cycles(24, 40), relative=gyro @ HINGE_AXIS - body)
    assert r.swing_deg < 1.0 and r.reason.startswith("the calf swings only")
    assert rhythm(body, gyro, 1 / f, rate, _cycles(1, 40)).reason == "1 whole cycle found"


def test_a_slow_recording_is_not_gated_on_noise_its_second_differences_cannot_tell():
    from mocapdb.signals.parts import SNR_MIN

    rate, f = 30.0, 4.0  # a watch at 30 Hz: a fast motion's own curvature fills its second differences
    t = np.arange(900) / rate
    w = 2.0 * np.sin(2 * np.pi * f * t)
    gyro = np.stack([w, 0.5 * w, 0.2 * w], axis=1)
    r = rhythm(w, gyro, 1 / f, rate, _cycles(20, 12))
    assert r.snr < SNR_MIN  # noise-free, yet it reads as if near the noise
    assert r.reason is None, r
