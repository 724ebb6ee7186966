"""Calibration from a recording: the seed's neutral-pose reading ``g`` and the gyro bias
from the first still period (:func:`calibrate`), and sensor mountings from gravity in a
known pose (:func:`calibrate_mounting`)."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from ..core.body import PARTS, SENSORS, parts_of_kind
from ..core.errors import InputError
from ..core.params import Param, check, table
from ..core.rotations import quat_apply, quat_between, quat_mul
from ..core.skeleton import BONE_INDEX, GRAVITY, REST_DIRECTIONS
from .recording import Recording
from .spill import norms

Array = NDArray[np.float64]

__all__ = [
    "CALIBRATE_PARAMS",
    "POSES",
    "Calibration",
    "MountingCalibration",
    "calibrate",
    "calibrate_mounting",
]


@dataclass(frozen=True)
class Calibration:
    """The seed's neutral-pose reading ``g`` (m/s², sensor frame) and the gyro bias
    (rad/s) per sensor, and where they came from."""

    g: dict[str, tuple[float, float, float]]
    gyro_bias: dict[str, tuple[float, float, float]]
    still: tuple[float, float] | None
    notes: tuple[str, ...] = ()


def calibrate(
    rec: Recording,
    g: dict[str, tuple[float, float, float]] | None = None,
    still_seconds: float = 0.5,
    gyro_still: float = 0.15,
) -> Calibration:
    """Neutral pose ``g`` and gyro bias from the first still period (all sensors' gyro
    norm below ``gyro_still`` rad/s for ``still_seconds``), or given ``g``; nominal
    (+9.81 on Y, zero bias) when the recording has no still period."""
    n = max(int(still_seconds * rec.rate), 2)
    norm = np.zeros(rec.n_samples)  # the largest gyro norm of any sensor, a sensor at a time
    for i in range(len(rec.sensors)):
        np.maximum(norm, norms(rec.gyro[:, i]), out=norm)  # a spilled recording's pages go after
    quiet = norm < gyro_still
    run = np.convolve(quiet.astype(float), np.ones(n), mode="valid") >= n - 0.5
    notes = []
    still = None
    if run.any():
        i = int(np.argmax(run))
        still = (float(rec.t[i]), float(rec.t[i + n - 1]))
        mean_acc = rec.acc[i : i + n].mean(axis=0)
        bias = rec.gyro[i : i + n].mean(axis=0)
        notes.append(f"neutral pose and gyro bias from the still period {still[0]:.2f}–{still[1]:.2f} s")
    else:
        mean_acc = np.tile([0.0, GRAVITY, 0.0], (len(rec.sensors), 1))
        bias = np.zeros((len(rec.sensors), 3))
        notes.append("no still period: nominal neutral pose (+9.81 on Y) and zero gyro bias")
    g_out = {s: tuple(float(x) for x in mean_acc[k]) for k, s in enumerate(rec.sensors)}
    if g:
        g_out.update({s: tuple(float(x) for x in v) for s, v in g.items()})
        notes.append(f"neutral pose given for {', '.join(g)}")
    return Calibration(
        g_out, {s: tuple(float(x) for x in bias[k]) for k, s in enumerate(rec.sensors)}, still, tuple(notes)
    )


#: Calibration poses: bone → its up direction (against gravity) in its own frame; bones
#: not named point up along their trunk-like long axis (+X: the rest pose stood up).
#: ``tpose``: standing, arms out sideways: every bone's frame is the rest pose's turned so
#: +X is up. ``still``: standing, arms hanging at the sides: the arms point down, so up is
#: against their rest direction.
POSES: dict[str, dict[str, tuple[float, float, float]]] = {
    "tpose": {},
    "still": {
        b: tuple(float(x) for x in -REST_DIRECTIONS[BONE_INDEX[b]])
        for p in parts_of_kind("arm")
        for b in PARTS[p].bones
    },
}


#: What each calibration pose is, and each prior for the turn gravity cannot show.
POSE_HELP = {"still": "standing, arms hanging at the sides", "tpose": "standing, arms out sideways"}
PRIORS = {"identity": "sensor axes = bone axes", "default": "the WAA-006 boards' default mount"}
#: The options of a mounting calibration (``mocapdb calibrate``).
CALIBRATE_PARAMS: dict[str, Param] = table(
    Param("pose", "still", "pose held at the start", POSE_HELP),
    Param("prior", "identity", "mounting for what gravity cannot show", PRIORS),
    Param("still", 1.0, "length of the still period, s", low=0.1, high=60, type=float),
)


@dataclass(frozen=True)
class MountingCalibration:
    """Mounting rotations estimated from gravity in a known pose: per sensor the
    rotation (sensor ← bone, w-first), the bone axis that was up (observed), and what
    could not be observed; ``still`` is the period used (s)."""

    pose: str
    still: tuple[float, float]
    mounting: dict[str, dict]
    notes: tuple[str, ...]

    def to_json(self) -> dict:
        """JSON, readable by ``--mounting`` (:func:`read_mounting`)."""
        return {
            "pose": self.pose,
            "still_s": list(self.still),
            "mounting": self.mounting,
            "notes": list(self.notes),
        }


def calibrate_mounting(
    rec: Recording,
    pose: str = "still",
    prior: str = "identity",
    still_seconds: float = 1.0,
    where: str | Path | None = None,
) -> MountingCalibration:
    """Each sensor's mounting from gravity during the first still period of ``rec``,
    held in ``pose`` (:data:`POSES`). Gravity fixes two of a mounting's three degrees of
    freedom: the estimate is the rotation nearest to the ``prior`` (``identity``, or the
    sensor's ``default`` mount) that takes the pose's up axis onto the measured gravity;
    the turn about that axis is the prior's, and says so. Raises
    :class:`~mocapdb.core.errors.InputError` without a still period (naming ``where``, the
    recording's file, default the source its metadata states)."""
    where = Path(where) if where is not None else Path(str(rec.meta.get("source", "<recording>")))
    try:
        check(CALIBRATE_PARAMS, pose=pose, prior=prior, still=still_seconds)
    except InputError as exc:
        raise InputError(exc.problem, where) from None
    if still_seconds * rec.rate > rec.n_samples:
        raise InputError(f"a still period of {still_seconds:g} s is longer than the recording", where)
    cal = calibrate(rec, still_seconds=still_seconds)
    if cal.still is None:
        raise InputError(
            f"no still period of {still_seconds:g} s (every gyro under 0.15 rad/s): hold the pose at "
            "the start",
            where,
        )
    mounting, notes = {}, []
    for s in rec.sensors:
        bone = SENSORS[s].bone
        up = np.asarray(POSES[pose].get(bone, (1.0, 0.0, 0.0)))
        g = np.asarray(cal.g[s])
        size = float(np.linalg.norm(g))
        if abs(size - GRAVITY) > 0.1 * GRAVITY:
            notes.append(f"{s}: the still reading is {size:.2f} m/s², not gravity: was the sensor moving?")
        q0 = np.asarray(SENSORS[s].mount.rotation if prior == "default" else (1.0, 0.0, 0.0, 0.0))
        fix = quat_between(quat_apply(q0, up), g / size)
        q = quat_mul(fix, q0)
        mounting[s] = {
            "rotation": [float(x) for x in q],
            "observed": f"bone axis {list(up)} (up in the {pose} pose) is read along gravity",
            "not_observed": f"the turn about that axis: taken from the {prior} prior",
        }
    notes.append(
        f"gravity gives two of three axes per sensor; the turn about each bone's up axis in the {pose} "
        f"pose is the {prior} mounting's (a second pose with another up axis would fix it)"
    )
    return MountingCalibration(pose, cal.still, mounting, tuple(notes))
