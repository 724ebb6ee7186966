"""Virtual sensors against known answers: constant spin, gravity, circles, integration."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from mocapdb.core.body import SENSORS, Mount
from mocapdb.core.rotations import quat_angle, quat_apply, quat_exp, quat_identity, quat_mul
from mocapdb.core.skeleton import BONE_INDEX, BONES, GRAVITY, Motion, Skeleton
from mocapdb.io.motion import read_motion
from mocapdb.io.recording_files import read_recording, write_recording
from mocapdb.signals.simulate import DEVICES, Device, simulate

from .conftest import CMU131, need_data


def motion_from(rotations: np.ndarray, fps: float, root: np.ndarray | None = None) -> Motion:
    n = rotations.shape[0]
    return Motion(
        t=np.arange(n) / fps,
        rotations=rotations,
        skeleton=Skeleton.from_height(1.75),
        root=np.zeros((n, 3)) if root is None else root,
        fps=fps,
        exact=True,  # built from formulas: no capture noise to low-pass
    )


def spinning(rate: np.ndarray, seconds: float = 2.0, fps: float = 100.0, bone: str = "l_forearm", start=None):
    """Every bone at rest except ``bone``, spinning at body-frame ``rate`` (rad/s)."""
    n = int(seconds * fps)
    t = np.arange(n) / fps
    q = quat_identity((n, len(BONES)))
    q0 = quat_identity(()) if start is None else start
    # constant body rate: R(t) = R0 exp(t [ω]×)
    q[:, BONE_INDEX[bone]] = quat_mul(q0, quat_exp(t[:, None] * rate))
    return motion_from(q, fps)


def test_constant_spin_reads_that_rate_on_the_gyro():
    rate = np.array([0.3, -1.2, 2.0])
    start = quat_exp([0.4, 0.1, -0.7])
    rec = simulate(spinning(rate, start=start), "ideal", rate=250.0)
    gyro = rec.bone_gyro("l_wrist")  # the bone's rate, back through the mounting rotation
    np.testing.assert_allclose(gyro[5:-5], np.broadcast_to(rate, gyro[5:-5].shape), atol=1e-6)
    # in the sensor's own frame it is the same rate turned by the mount
    _, raw = rec.sensor("l_wrist")
    np.testing.assert_allclose(
        raw[5:-5],
        quat_apply(SENSORS["l_wrist"].mount.rotation, rate)[None].repeat(raw.shape[0] - 10, 0),
        atol=1e-6,
    )
    _, still = rec.sensor("r_wrist")
    np.testing.assert_allclose(still, 0.0, atol=1e-9)


def test_motionless_sensor_reads_gravity_rotated_into_its_frame():
    q = quat_identity((50, len(BONES)))
    tilt = quat_exp([0.0, 0.0, 0.5])  # trunk pitched 0.5 rad about Z
    q[:, BONE_INDEX["trunk"]] = tilt
    rec = simulate(motion_from(q, 50.0), "ideal")
    acc, _ = rec.sensor("head")  # head still at identity: reads +9.81 on Y
    np.testing.assert_allclose(acc, np.broadcast_to([0, GRAVITY, 0], acc.shape), atol=1e-9)
    acc, _ = rec.sensor("waist")  # gravity's opposite (+Y) seen in the tilted frame
    expected = quat_apply(np.array([tilt[0], -tilt[1], -tilt[2], -tilt[3]]), [0, GRAVITY, 0])
    np.testing.assert_allclose(acc, np.broadcast_to(expected, acc.shape), atol=1e-9)
    assert expected[0] == pytest.approx(GRAVITY * np.sin(0.5))


def test_sensor_on_a_circle_reads_the_centripetal_acceleration():
    # whole body turning about the vertical (Y) through the waist at ω: a sensor at radius
    # r from the axis feels ω²r towards the axis, plus gravity
    omega, fps = 2.0, 200.0
    n = 400
    t = np.arange(n) / fps
    spin = quat_exp(t[:, None] * np.array([0.0, omega, 0.0]))
    q = np.repeat(spin[:, None], len(BONES), axis=1)
    m = motion_from(q, fps)
    rec = simulate(m, "ideal", sensors=("l_wrist",), mounts={"l_wrist": Mount("l_forearm", 0.5)})
    acc, _ = rec.sensor("l_wrist")
    pos = m.positions[0, BONE_INDEX["l_forearm"]]
    p = pos[0] + 0.5 * (pos[1] - pos[0])
    r = np.hypot(p[0], p[2])  # distance from the Y axis
    # in the body frame the axis is fixed, so the reading is constant
    inward = -np.array([p[0], 0.0, p[2]]) / r
    expected = omega**2 * r * inward + [0, GRAVITY, 0]
    np.testing.assert_allclose(acc[10:-10], np.broadcast_to(expected, acc[10:-10].shape), atol=1e-4)


def test_integrating_the_simulated_gyro_reproduces_the_orientation():
    from mocapdb.synth.swimmer import SwimParams, synthesize

    clip = synthesize(SwimParams(), "underwater", seconds=6.0, fps=120.0, seed=4)
    rec = simulate(clip.motion, "ideal")
    gyro = rec.bone_gyro("l_wrist")
    dt = 1.0 / rec.rate
    q = clip.motion.bone("l_forearm")
    from scipy.spatial.transform import Rotation, RotationSpline

    truth = RotationSpline(clip.motion.t, Rotation.from_quat(q, scalar_first=True))(rec.t).as_quat(
        scalar_first=True
    )
    # exact integrator on a midpoint rule: R_{i+1} = R_i exp(dt ω_{i+½})
    mid = 0.5 * (gyro[1:] + gyro[:-1])
    est = np.empty_like(truth)
    est[0] = truth[0]
    steps = quat_exp(mid * dt)
    for i in range(len(steps)):
        est[i + 1] = quat_mul(est[i], steps[i])
    drift = np.degrees(quat_angle(est, truth))
    # bound stated in the docs: below 0.5° after 6 s of crawl with no noise
    assert drift.max() < 0.5


def test_device_effects_are_seeded_and_switchable():
    m = spinning(np.array([0.0, 0.0, 1.0]))
    a = simulate(m, "waa006", seed=1)
    b = simulate(m, "waa006", seed=1)
    c = simulate(m, "waa006", seed=2)
    np.testing.assert_array_equal(a.gyro, b.gyro)
    assert not np.allclose(a.gyro, c.gyro)
    quiet = replace(DEVICES["waa006"], gyro_noise=0.0, gyro_bias=0.0, gyro_drift=0.0, misalignment_deg=0.0)
    g = simulate(m, quiet).bone_gyro("l_wrist")
    np.testing.assert_allclose(g[5:-5, 2], 1.0, atol=1e-6)


def test_saturation_clips_at_the_device_range():
    fast = spinning(np.array([12.0, 0.0, 8.0]))
    identity = {"l_wrist": Mount("l_forearm", 0.9)}  # sensor axes = bone axes
    _, g = simulate(fast, "waa006", seed=0, mounts=identity).sensor("l_wrist")
    assert np.abs(g[:, 0]).max() == pytest.approx(np.radians(500))
    assert np.abs(g[:, 2]).max() == pytest.approx(np.radians(300))


def test_dropped_samples_leave_gaps_in_time():
    dev = Device(drop_rate=0.1)
    rec = simulate(spinning(np.array([1.0, 0, 0])), dev, seed=3)
    full = int(2.0 * dev.rate)
    assert 0.8 * full < rec.n_samples < 0.97 * full
    assert np.diff(rec.t).max() > 1.5 / dev.rate


@pytest.mark.parametrize("suffix", [".parquet", ".csv"])
def test_recording_round_trip_in_the_contract_layout(tmp_path: Path, suffix: str):
    rec = simulate(spinning(np.array([0.5, 0.2, 0.1])), "waa006", seed=5)
    path = write_recording(rec, tmp_path / f"rec{suffix}")
    back = read_recording(path)
    assert back.sensors == tuple(SENSORS)
    assert back.rate == rec.rate
    assert back.meta["device"] == "waa006"
    np.testing.assert_allclose(back.acc, rec.acc, rtol=1e-12)
    np.testing.assert_allclose(back.gyro, rec.gyro, rtol=1e-12)
    cols = (tmp_path / f"rec{suffix}").read_bytes()[:200] if suffix == ".csv" else b""
    if suffix == ".csv":
        assert cols.startswith(b'"t","l_wrist.ax","l_wrist.ay"')


def test_simulating_a_real_cmu_file_end_to_end(tmp_path: Path):
    m = read_motion(need_data(CMU131) / "131_01.bvh")
    rec = simulate(m, "waa006", seed=0)
    assert rec.n_samples == int((m.t[-1] - m.t[0]) * 333) + 1
    acc, gyro = rec.sensor("waist")
    # a standing walk: the waist sensor's mean specific force is gravity, ~9.8 m/s²
    assert np.linalg.norm(acc.mean(axis=0)) == pytest.approx(GRAVITY, rel=0.05)
    assert np.all(np.isfinite(gyro))
    write_recording(rec, tmp_path / "cmu.parquet")


def test_a_captured_take_reads_plausible_accelerations_from_its_first_sample():
    """A captured motion (not exact) whose root moves at a steady 1 m/s from its first frame,
    its joint angles jittered as a marker capture's are: the virtual accelerometers read
    gravity at the first samples, not the spike that twice differentiating the first
    frames gives (finite differences of a take that starts mid-motion), and the jitter's
    noise is low-passed at :data:`~mocapdb.signals.simulate.CAPTURE_CUTOFF_HZ`; an exact
    motion is differentiated as it is (bit for bit what no smoothing gives)."""
    from mocapdb.signals.simulate import CAPTURE_CUTOFF_HZ

    rng = np.random.default_rng(3)
    fps, n = 120.0, 600
    jitter = quat_exp(rng.normal(scale=np.radians(0.05), size=(n, len(BONES), 3)))  # ~0.3 mm at the hand
    root = np.outer(np.arange(n) / fps, [1.0, 0.0, 0.0])
    captured = Motion(np.arange(n) / fps, jitter, Skeleton.from_height(1.75), root, fps)
    smooth = simulate(captured, "ideal")
    raw = simulate(captured, "ideal", smooth_hz=0)
    for rec in (smooth, raw):
        assert rec.acc.shape == (rec.n_samples, len(SENSORS), 3)
    spread = lambda r: float(np.std(np.linalg.norm(r.acc, axis=-1)))  # noqa: E731
    assert spread(smooth) < 0.05 * spread(raw)  # jitter twice differentiated: 20 m/s² of noise unfiltered
    np.testing.assert_allclose(np.linalg.norm(smooth.acc[:3], axis=-1), GRAVITY, rtol=0.08)
    assert np.linalg.norm(raw.acc[0], axis=-1).max() > 3 * GRAVITY  # the spike at a take's start
    assert 5 <= CAPTURE_CUTOFF_HZ <= 20
    exact = replace(captured, exact=True)
    np.testing.assert_array_equal(simulate(exact, "ideal").acc, simulate(exact, "ideal", smooth_hz=0).acc)
