"""IMU recordings: the data contract, CSV and Parquet I/O.

Contract (DESIGN.md): column ``t`` (s), then for each sensor present
``<sensor>.ax .ay .az`` (specific force, m/s², sensor frame) and ``<sensor>.gx .gy .gz``
(body-frame angular velocity, rad/s). Any subset of :data:`SENSORS` is allowed. Parquet
keeps the metadata (rate, device, mounting) in its schema; a CSV may carry it in a
sidecar ``<file>.json``.
"""

from __future__ import annotations

import json
import os
import tempfile
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from .errors import InputError

__all__ = ["AXES", "SENSORS", "Recording", "read_recording", "write_recording"]

Array = NDArray[np.float64]

#: The six sensors of the method, in contract order.
SENSORS: tuple[str, ...] = ("l_wrist", "r_wrist", "l_ankle", "r_ankle", "head", "waist")
#: Column suffixes per sensor: accelerometer then gyro.
AXES: tuple[str, ...] = ("ax", "ay", "az", "gx", "gy", "gz")
_META_KEY = b"mocapdb"


@dataclass(frozen=True, eq=False)
class Recording:
    """Synchronised samples of several inertial sensors.

    Attributes:
        t: sample times (N,), seconds, strictly increasing.
        sensors: sensor names, a subset of :data:`SENSORS`, in the order of the arrays.
        acc: specific force (N, S, 3), m/s², each sensor's own frame.
        gyro: angular velocity (N, S, 3), rad/s, each sensor's own frame.
        rate: nominal sampling rate, Hz.
        meta: flat metadata (device, mounting, source, ...), JSON-serialisable.
    """

    t: Array
    sensors: tuple[str, ...]
    acc: Array
    gyro: Array
    rate: float
    meta: dict = field(default_factory=dict)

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

    def columns(self) -> dict[str, Array]:
        """The contract's columns, in order."""
        cols: dict[str, Array] = {"t": self.t}
        for i, s in enumerate(self.sensors):
            for k, ax in enumerate(AXES):
                cols[f"{s}.{ax}"] = self.acc[:, i, k] if k < 3 else self.gyro[:, i, k - 3]
        return cols


def _atomic_write(path: Path, write) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    os.close(fd)
    try:
        write(tmp)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def write_recording(rec: Recording, path: str | Path) -> Path:
    """Write ``rec`` as Parquet (``.parquet``) or CSV (``.csv`` plus a ``.json`` sidecar)."""
    import pyarrow as pa

    path = Path(path)
    meta = {"rate": rec.rate, "sensors": list(rec.sensors), **rec.meta}
    table = pa.table(rec.columns())
    if path.suffix == ".parquet":
        import pyarrow.parquet as pq

        table = table.replace_schema_metadata({_META_KEY: json.dumps(meta).encode()})
        _atomic_write(path, lambda tmp: pq.write_table(table, tmp))
    elif path.suffix == ".csv":
        import pyarrow.csv as pacsv

        _atomic_write(path, lambda tmp: pacsv.write_csv(table, tmp))
        sidecar = path.with_name(path.name + ".json")
        _atomic_write(sidecar, lambda tmp: Path(tmp).write_text(json.dumps(meta, indent=2)))
    else:
        raise InputError("recording must be written as .parquet or .csv", path)
    return path


def read_recording(path: str | Path) -> Recording:
    """Read a recording in the contract layout (CSV or Parquet)."""
    import pyarrow as pa

    path = Path(path)
    if not path.is_file():
        raise InputError("recording file not found", path)
    meta: dict = {}
    try:
        if path.suffix == ".parquet":
            import pyarrow.parquet as pq

            table = pq.read_table(path)
            raw = (table.schema.metadata or {}).get(_META_KEY)
            meta = json.loads(raw) if raw else {}
        else:
            import pyarrow.csv as pacsv

            table = pacsv.read_csv(path)
            sidecar = path.with_name(path.name + ".json")
            if sidecar.is_file():
                meta = json.loads(sidecar.read_text())
    except (pa.ArrowInvalid, OSError, json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise InputError(f"cannot read recording ({exc})", path) from None
    names = table.column_names
    if "t" not in names:
        raise InputError("no 't' column (seconds)", path)
    sensors = [s for s in SENSORS if any(c.startswith(f"{s}.") for c in names)]
    if not sensors:
        raise InputError(f"no sensor columns such as 'l_wrist.ax'; sensors are {', '.join(SENSORS)}", path)
    missing = [f"{s}.{a}" for s in sensors for a in AXES if f"{s}.{a}" not in names]
    if missing:
        raise InputError(f"missing columns: {', '.join(missing)}", path)
    try:
        t = table.column("t").to_numpy().astype(np.float64)
        data = np.stack(
            [
                np.stack([table.column(f"{s}.{a}").to_numpy().astype(np.float64) for a in AXES], -1)
                for s in sensors
            ],
            axis=1,
        )
    except (pa.ArrowInvalid, ValueError, TypeError) as exc:
        raise InputError(f"non-numeric recording columns ({exc})", path) from None
    if t.size < 2:
        raise InputError("a recording needs at least two samples", path)
    if not np.all(np.isfinite(t)) or np.any(np.diff(t) <= 0):
        raise InputError("timestamps 't' must be finite and strictly increasing", path)
    rate = float(meta.get("rate", 1.0 / np.median(np.diff(t))))
    meta = {k: v for k, v in meta.items() if k not in ("rate", "sensors")}
    return Recording(t, tuple(sensors), data[..., :3], data[..., 3:], rate, meta)
