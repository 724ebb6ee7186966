"""IMU recordings: the data contract's type.

Contract: column ``t`` (s), then for each sensor present ``<sensor>.ax .ay .az``
(specific force, m/s², sensor frame) and ``<sensor>.gx .gy .gz`` (body-frame angular
velocity, rad/s). Any subset of :data:`~mocapdb.core.body.SENSORS` is allowed. Files are
read and written by :mod:`.recording_files` (other layouts through the column maps of
:mod:`.columns`), checked by :mod:`.checks`, calibrated by :mod:`.calibration`.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from ..core.body import SENSORS
from ..core.rotations import quat_apply, quat_conj
from .spill import release

Array = NDArray[np.float64]


__all__ = ["AXES", "Recording"]


#: Column suffixes per sensor: accelerometer then gyro.
AXES: tuple[str, ...] = ("ax", "ay", "az", "gx", "gy", "gz")


@dataclass(frozen=True, eq=False)
class Recording:
    """Synchronised samples of several inertial sensors.

    Attributes:
        t: sample times (N,), seconds, strictly increasing.
        sensors: sensor names, a subset of :data:`~mocapdb.core.body.SENSORS`, in the order of
            the arrays.
        acc: specific force (N, S, 3), m/s², each sensor's own frame.
        gyro: angular velocity (N, S, 3), rad/s, each sensor's own frame.
        rate: nominal sampling rate, Hz.
        meta: flat metadata (device, mounting, source, repairs, ...), JSON-serialisable.
        labels: optional per-sample integer labels (e.g. the smartwatch style labels).
    """

    t: Array
    sensors: tuple[str, ...]
    acc: Array
    gyro: Array
    rate: float
    meta: dict = field(default_factory=dict)
    labels: NDArray[np.int64] | None = None

    def __post_init__(self) -> None:
        t = np.asarray(self.t, dtype=np.float64)
        acc = np.asarray(self.acc, dtype=np.float64)
        gyro = np.asarray(self.gyro, dtype=np.float64)
        sensors = tuple(self.sensors)
        unknown = [s for s in sensors if s not in SENSORS]
        if unknown:
            raise ValueError(f"unknown sensors {unknown}; sensors are {', '.join(SENSORS)}")
        if len(set(sensors)) != len(sensors):
            raise ValueError("sensor names repeat")
        n = t.shape[0] if t.ndim == 1 else -1
        for name, arr in (("acc", acc), ("gyro", gyro)):
            if arr.shape != (n, len(sensors), 3):
                raise ValueError(f"{name} must have shape ({n}, {len(sensors)}, 3), got {arr.shape}")
        if not (np.isfinite(self.rate) and self.rate > 0):
            raise ValueError(f"rate must be positive, got {self.rate}")
        for name, arr in (("t", t), ("acc", acc), ("gyro", gyro)):
            arr.setflags(write=False)
            object.__setattr__(self, name, arr)
        object.__setattr__(self, "sensors", sensors)
        object.__setattr__(self, "rate", float(self.rate))
        if self.labels is not None:
            labels = np.asarray(self.labels, dtype=np.int64)
            if labels.shape != (n,):
                raise ValueError(f"labels must have shape ({n},), got {labels.shape}")
            object.__setattr__(self, "labels", labels)

    @property
    def n_samples(self) -> int:
        """Number of samples N."""
        return int(self.t.shape[0])

    def sensor(self, name: str) -> tuple[Array, Array]:
        """(acc (N, 3), gyro (N, 3)) of one sensor."""
        if name not in self.sensors:
            raise KeyError(f"sensor {name!r} not in this recording ({', '.join(self.sensors)})")
        i = self.sensors.index(name)
        return self.acc[:, i], self.gyro[:, i]

    def mount(self, name: str) -> Array:
        """Mounting rotation (4,) of sensor ``name`` (sensor ← bone): from the metadata,
        else identity (DESIGN.md: sensor axes = bone axes unless a mounting is stated)."""
        info = self.meta.get("mounting", {}).get(name, {})
        if "rotation" in info:
            return np.asarray(info["rotation"], dtype=np.float64)
        return np.array([1.0, 0.0, 0.0, 0.0])

    def bone_gyro(self, name: str, gyro: Array | None = None) -> Array:
        """Angular velocity (N, 3) of sensor ``name``'s bone in the bone frame, rad/s:
        the gyro turned back through the mounting rotation (``gyro`` overrides the
        recording's own samples of that sensor, e.g. bias-corrected ones)."""
        g = self.sensor(name)[1] if gyro is None else gyro
        return quat_apply(quat_conj(self.mount(name)), g)

    def __repr__(self) -> str:
        seconds = float(self.t[-1] - self.t[0]) if self.t.size > 1 else 0.0
        device = self.meta.get("device") or self.meta.get("format") or "unknown device"
        labels = ", labelled" if self.labels is not None else ""
        return (
            f"Recording({self.n_samples} samples, {seconds:.1f} s at {self.rate:g} Hz, "
            f"sensors {', '.join(self.sensors)}, {device}{labels})"
        )

    def to_pandas(self):
        """The contract's columns as a pandas DataFrame (``t`` in s, m/s², rad/s; a
        ``label`` column when labelled); the metadata in ``df.attrs``."""
        import pandas as pd

        df = pd.DataFrame(self.columns())
        if self.labels is not None:
            df["label"] = self.labels
        df.attrs.update({"rate": self.rate, **self.meta})
        return df

    def release(self) -> None:
        """Drop the samples' pages from the process's memory if they are spilled to disk
        (a long recording, :mod:`.spill`); call after a pass over them. No-op otherwise."""
        release(self.acc, self.gyro)

    def bone_acc(self, name: str) -> Array:
        """Specific force (N, 3) of sensor ``name`` in its bone's frame, m/s²: the
        accelerometer turned back through the mounting rotation."""
        return quat_apply(quat_conj(self.mount(name)), self.sensor(name)[0])

    def columns(self) -> dict[str, Array]:
        """The contract's columns, in order."""
        cols: dict[str, Array] = {"t": self.t}
        for i, s in enumerate(self.sensors):
            for k, ax in enumerate(AXES):
                cols[f"{s}.{ax}"] = self.acc[:, i, k] if k < 3 else self.gyro[:, i, k - 3]
        return cols
