"""Virtual inertial sensors on a :class:`~mocapdb.core.skeleton.Motion`.

Each sensor of :data:`~mocapdb.core.body.SENSORS` is attached to a bone at a fraction of the
bone's length from its proximal joint, with a mounting rotation (sensor frame ← bone
frame): its default :class:`~mocapdb.core.body.Mount`, or one given per sensor. With ``R``
rotating sensor vectors into the motion's frame:

* gyro: body-frame angular velocity ``ω`` (rad/s) with ``dR/dt = R [ω]×``;
* accelerometer: specific force ``Rᵀ (p̈ + g·up)`` (m/s²), ``g`` = 9.81 and ``up`` the
  motion's direction against gravity; motionless in the rest pose it reads +9.81 on Y.

Rotations are resampled to the output rate with a C² rotation spline
(:class:`~mocapdb.core.spline.RotationSplines`, scipy's ``RotationSpline`` for every sensor bone
at once, which also gives the angular rate analytically) and sensor positions with a cubic
spline, so no frame is repeated. A :class:`Device` adds range limits with
saturation, white noise, bias and bias drift, mounting misalignment and dropped
samples, each switchable, all seeded.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
from numpy.typing import NDArray

from ..core.body import SENSORS, Mount
from ..core.filters import butter_lowpass, sosfiltfilt
from ..core.params import Param, attributes_doc, options_class, table
from ..core.rotations import quat_apply, quat_conj, quat_exp, quat_mul, vec_norm
from ..core.skeleton import BONE_INDEX, GRAVITY, REST_DIRECTIONS, Motion
from ..core.spline import RotationSplines
from ..io.recording import Recording

__all__ = [
    "DEVICES",
    "SIMULATE_PARAMS",
    "WAA006",
    "Device",
    "SimulateOptions",
    "bone_angular_velocity",
    "simulate",
]

Array = NDArray[np.float64]


@dataclass(frozen=True)
class Device:
    """An inertial sensor model. Ranges per axis; noise and bias as standard deviations.

    Attributes:
        name: device name, recorded in the output metadata.
        rate: output sampling rate, Hz.
        acc_range: accelerometer full scale per axis, m/s² (``inf``: no saturation).
        gyro_range: gyro full scale on X, Y, Z, rad/s.
        acc_noise, gyro_noise: white noise per sample, m/s² and rad/s.
        acc_bias, gyro_bias: constant bias per axis, drawn once per sensor.
        gyro_drift: bias random walk, rad/s per √s.
        misalignment_deg: mounting misalignment, random rotation of this size (deg).
        drop_rate: fraction of samples dropped at random (the rows are removed).
    """

    name: str = "waa006"
    rate: float = 333.0
    acc_range: float = 4 * GRAVITY
    gyro_range: tuple[float, float, float] = tuple(np.radians([500.0, 500.0, 300.0]))
    acc_noise: float = 0.03
    gyro_noise: float = 0.01
    acc_bias: float = 0.05
    gyro_bias: float = 0.01
    gyro_drift: float = 0.002
    misalignment_deg: float = 2.0
    drop_rate: float = 0.0

    def __post_init__(self) -> None:
        if not (np.isfinite(self.rate) and self.rate > 0):
            raise ValueError(f"device rate must be positive, got {self.rate}")
        if not 0.0 <= self.drop_rate < 0.5:
            raise ValueError(f"drop_rate must be in [0, 0.5), got {self.drop_rate}")
        for f in (
            "acc_noise",
            "gyro_noise",
            "acc_bias",
            "gyro_bias",
            "gyro_drift",
            "misalignment_deg",
        ):
            if getattr(self, f) < 0:
                raise ValueError(f"{f} must be non-negative")

    def ideal(self) -> Device:
        """The same rate with no noise, bias, misalignment, saturation or drops."""
        return Device(
            name="ideal",
            rate=self.rate,
            acc_range=np.inf,
            gyro_range=(np.inf,) * 3,
            acc_noise=0.0,
            gyro_noise=0.0,
            acc_bias=0.0,
            gyro_bias=0.0,
            gyro_drift=0.0,
            misalignment_deg=0.0,
        )

    def with_rate(self, rate: float) -> Device:
        """The same device sampling at ``rate`` Hz."""
        return replace(self, rate=float(rate))


#: The seed's device: 333 Hz, ±4 G, ±500/500/300 dps (the defaults of :class:`Device`).
WAA006 = Device()
#: Built-in devices by name: the WAA-006 and an ideal one.
DEVICES: dict[str, Device] = {"waa006": WAA006, "ideal": WAA006.ideal()}
DEVICE_HELP = {
    "waa006": (
        "Takahashi & Kuriyama 2011's WAA-006: 333 Hz, ±4 G, ±500/500/300 dps, noise, bias, drift, "
        "misalignment"
    ),
    "ideal": "no noise, bias, misalignment, range limit or drops",
}

#: The options of simulated sensors (``mocapdb simulate``): the device, its rate, which
#: sensors, and which of the device's effects are on.
SIMULATE_PARAMS: dict[str, Param] = table(
    Param("device", "waa006", "sensor model", DEVICE_HELP),
    Param("rate", 333.0, "output rate, Hz", low=1, high=10_000, type=float),
    Param(
        "sensors", tuple(SENSORS), "sensors", {n: f"on the {v.bone}" for n, v in SENSORS.items()}, many=True
    ),
    Param("noise", True, "white noise (--no-noise: off)", type=bool, flag="--no-noise"),
    Param("bias", True, "bias and bias drift (--no-bias: off)", type=bool, flag="--no-bias"),
    Param(
        "misalignment",
        True,
        "mounting misalignment (--no-misalignment: off)",
        type=bool,
        flag="--no-misalignment",
    ),
    Param("drop", 0.0, "fraction of samples dropped at random", low=0, high=0.5, below=True, type=float),
    Param("seed", 0, "random seed of every effect", type=int),
)


class SimulateOptions(
    options_class("SimulateOptions", SIMULATE_PARAMS, "Virtual sensors to simulate.", module=__name__)
):
    """Virtual sensors to simulate: ``device`` (:data:`DEVICES`) at ``rate`` Hz, the
    ``sensors`` named, with the device's noise, bias and misalignment switched on or off,
    ``drop`` of the samples dropped, every effect drawn from ``seed``."""

    @property
    def model(self) -> Device:
        """The device with the effects these options switch off switched off."""
        d = DEVICES[self.device]
        return replace(
            d,
            acc_noise=d.acc_noise if self.noise else 0.0,
            gyro_noise=d.gyro_noise if self.noise else 0.0,
            acc_bias=d.acc_bias if self.bias else 0.0,
            gyro_bias=d.gyro_bias if self.bias else 0.0,
            gyro_drift=d.gyro_drift if self.bias else 0.0,
            misalignment_deg=d.misalignment_deg if self.misalignment else 0.0,
            drop_rate=self.drop,
        )

    def run(self, motion: Motion) -> Recording:
        """The readings of these sensors on ``motion`` (:func:`simulate`)."""
        return simulate(motion, self.model, sensors=self.sensors, rate=self.rate, seed=self.seed)


SimulateOptions.__doc__ = f"{SimulateOptions.__doc__}\n\n{attributes_doc(SIMULATE_PARAMS)}"


def _uniform_times(motion: Motion, rate: float) -> Array:
    t0, t1 = float(motion.t[0]), float(motion.t[-1])
    n = int(np.floor((t1 - t0) * rate + 1e-9)) + 1
    return t0 + np.arange(n) / rate


def bone_angular_velocity(motion: Motion, bone: str, t: Array | None = None) -> Array:
    """Body-frame angular velocity (N, 3), rad/s, of ``bone`` at times ``t`` (default:
    the motion's frames), from a C² rotation spline through the frames."""
    if motion.n_frames < 2:
        raise ValueError("angular velocity needs at least two frames")
    return RotationSplines(motion.t, motion.bone(bone)).rates(motion.t if t is None else t)


def sensor_positions(motion: Motion, mount: Mount) -> Array:
    """Sensor positions (T, 3) at the motion's frames, metres, motion frame (root included)."""
    b = BONE_INDEX[mount.bone]
    along = mount.along * motion.skeleton.lengths[b] * REST_DIRECTIONS[b]
    return motion.root + motion.positions[:, b, 0] + quat_apply(motion.rotations[:, b], along)


#: Low-pass cut-off (Hz) of a captured motion's sensor positions before they are
#: differentiated twice for the accelerometer: marker jitter, amplified by each derivative,
#: would otherwise read as metres per second squared. Chosen on the real CMU take 126_11 by
#: Winter's residual analysis of its six sensor positions (``scripts/capture_cutoff.py``):
#: the residual meets the noise floor at 11.5–14 Hz, 13.5 Hz the median.
CAPTURE_CUTOFF_HZ = 13.0


def captured_positions(motion: Motion, positions: Array, cutoff_hz: float) -> Array:
    """Sensor ``positions`` (T, ..., 3) of ``motion`` as the accelerometer differentiates
    them: as they are for a generator's exact motion (or ``cutoff_hz`` 0), else low-passed
    at ``cutoff_hz`` (zero phase; each end extended through its last sample so its slope,
    not its position, carries on: a take that starts mid-stroke starts at its own pace)."""
    if motion.exact or not cutoff_hz or cutoff_hz >= 0.45 * motion.fps or motion.n_frames < 8:
        return positions
    pad = min(motion.n_frames - 1, int(round(motion.fps)))
    return sosfiltfilt(butter_lowpass(4, cutoff_hz, motion.fps), positions, pad, odd=True)


def simulate(
    motion: Motion,
    device: Device | str = "waa006",
    sensors: tuple[str, ...] | None = None,
    mounts: dict[str, Mount] | None = None,
    rate: float | None = None,
    seed: int = 0,
    smooth_hz: float | None = None,
) -> Recording:
    """The readings of virtual sensors on ``motion`` (see the module doc).

    Args:
        motion: the motion; its ``up`` gives the direction of gravity.
        device: a :class:`Device` or a name from :data:`DEVICES`.
        sensors: which sensors to simulate (default every one of
            :data:`~mocapdb.core.body.SENSORS`).
        mounts: per-sensor :class:`~mocapdb.core.body.Mount` overrides (default: each sensor's
            own, :data:`~mocapdb.core.body.SENSORS`).
        rate: output rate in Hz (default: the device's).
        seed: seed of every random effect.
    """
    if isinstance(device, str):
        if device not in DEVICES:
            raise ValueError(f"unknown device {device!r}; devices are {', '.join(DEVICES)}")
        device = DEVICES[device]
    if rate is not None:
        device = device.with_rate(rate)
    if motion.n_frames < 4:
        raise ValueError("simulating sensors needs a motion of at least 4 frames")
    sensors = tuple(SENSORS) if sensors is None else tuple(sensors)
    mounts = {**{n: SENSORS[n].mount for n in sensors}, **(mounts or {})}
    rng = np.random.default_rng(seed)
    t = _uniform_times(motion, device.rate)
    n, s = t.shape[0], len(sensors)
    gravity_up = GRAVITY * motion.up
    bones = [BONE_INDEX[mounts[name].bone] for name in sensors]
    spline = RotationSplines(motion.t, motion.rotations[:, bones])
    q_bone = spline.rotations(t)
    w_bone = spline.rates(t)
    mount_q = np.array([mounts[name].rotation for name in sensors], dtype=np.float64)
    if device.misalignment_deg > 0:
        axes = rng.normal(size=(s, 3))  # one random axis per sensor
        axes /= vec_norm(axes, keepdims=True)
        mount_q = quat_mul(quat_exp(np.radians(device.misalignment_deg) * axes), mount_q)
    q_sensor = quat_mul(q_bone, quat_conj(mount_q))  # sensor → motion frame
    positions = np.stack([sensor_positions(motion, mounts[name]) for name in sensors], axis=1)
    # imported here: the query layer takes the device models from this module but never
    # simulates, and scipy.interpolate would add 0.06 s to every command's start-up
    from scipy.interpolate import CubicSpline

    positions = captured_positions(motion, positions, CAPTURE_CUTOFF_HZ if smooth_hz is None else smooth_hz)
    specific = CubicSpline(motion.t, positions, axis=0)(t, 2) + gravity_up
    acc = quat_apply(quat_conj(q_sensor), specific)
    gyro = quat_apply(mount_q, w_bone)
    acc, gyro = _device_effects(acc, gyro, t, device, rng)
    keep = np.ones(n, dtype=bool)
    if device.drop_rate > 0:
        keep = rng.random(n) >= device.drop_rate
        keep[[0, -1]] = True
    meta = {
        "device": device.name,
        "source": motion.source,
        "seed": seed,
        "mounting": {
            k: {"bone": mounts[k].bone, "along": mounts[k].along, "rotation": list(mounts[k].rotation)}
            for k in sensors
        },
    }
    return Recording(t[keep], tuple(sensors), acc[keep], gyro[keep], device.rate, meta)


def _device_effects(
    acc: Array, gyro: Array, t: Array, device: Device, rng: np.random.Generator
) -> tuple[Array, Array]:
    """Bias, drift, white noise and saturation on (N, S, 3) readings."""
    n, s, _ = acc.shape
    dt = 1.0 / device.rate
    if device.acc_bias > 0:
        acc = acc + rng.normal(scale=device.acc_bias, size=(1, s, 3))
    if device.gyro_bias > 0:
        gyro = gyro + rng.normal(scale=device.gyro_bias, size=(1, s, 3))
    if device.gyro_drift > 0:
        walk = np.cumsum(rng.normal(scale=device.gyro_drift * np.sqrt(dt), size=(n, s, 3)), axis=0)
        gyro = gyro + walk
    if device.acc_noise > 0:
        acc = acc + rng.normal(scale=device.acc_noise, size=acc.shape)
    if device.gyro_noise > 0:
        gyro = gyro + rng.normal(scale=device.gyro_noise, size=gyro.shape)
    acc = np.clip(acc, -device.acc_range, device.acc_range)
    limit = np.asarray(device.gyro_range, dtype=np.float64)
    gyro = np.clip(gyro, -limit, limit)
    return acc, gyro
