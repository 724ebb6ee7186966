"""IMU recordings: the data contract, CSV and Parquet I/O.

Contract (DESIGN.md): column ``t`` (s), then for each sensor present
``<sensor>.ax .ay .az`` (specific force, m/s², sensor frame) and ``<sensor>.gx .gy .gz``
(body-frame angular velocity, rad/s). Any subset of :data:`~mocapdb.core.body.SENSORS` is allowed. Parquet
keeps the metadata (rate, device, mounting) in its schema; a CSV may carry it in a
sidecar ``<file>.json``.

Other layouts go through a :class:`ColumnMap`: a TOML file naming the time column and
unit, each sensor's columns, units, axis map and mounting, and for one-file-per-sensor
exports each sensor's file (put on one time base within a stated tolerance).
:data:`FORMATS` holds the built-in maps (``mocapdb/formats/*.toml``), e.g.
``brunner2019`` for the smartwatch files of Brunner et al. (one wrist, 30 Hz, Android
axes). A sensor whose mounting nobody states is read as identity (sensor axes = bone
axes, as DESIGN.md's contract says), with a warning in ``meta["warnings"]``. :func:`read_recording`
validates what it reads and repairs what can be repaired, saying so in
``recording.meta["repairs"]``: duplicated timestamps are dropped, short NaN runs and
small gaps are interpolated onto a uniform time base; timestamps that go backwards,
long NaN runs, missing columns and a rate that contradicts the metadata are errors.
:func:`calibrate` finds the neutral pose ``g`` of the seed and the gyro bias.
"""

from __future__ import annotations

import json
import tomllib
from dataclasses import dataclass, field, replace
from importlib import resources
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from ..core.arrow import to_numpy
from ..core.atomic import atomic_write
from ..core.body import SENSORS, STROKES
from ..core.errors import InputError, read_text, read_toml
from ..core.rotations import quat_apply, quat_between, quat_conj, quat_mul, vec_norm
from ..core.skeleton import BONE_INDEX, GRAVITY, REST_DIRECTIONS

__all__ = [
    "AXES",
    "FORMATS",
    "POSES",
    "Calibration",
    "ColumnMap",
    "MountingCalibration",
    "Recording",
    "SensorColumns",
    "builtin_formats",
    "calibrate",
    "calibrate_mounting",
    "column_map",
    "read_mounting",
    "read_recording",
    "write_recording",
]

Array = NDArray[np.float64]

#: Column suffixes per sensor: accelerometer then gyro.
AXES: tuple[str, ...] = ("ax", "ay", "az", "gx", "gy", "gz")
_META_KEY = b"mocapdb"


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

    @classmethod
    def from_pandas(
        cls,
        df,
        rate: float | None = None,
        meta: dict | None = None,
        mounting: str | Path | dict | None = None,
    ) -> Recording:
        """A recording from a DataFrame in the contract's columns (``t`` in s, then
        ``<sensor>.ax..gz``), validated and repaired as :func:`read_recording` does a file;
        ``meta`` (default ``df.attrs``) may state the mounting, or ``mounting`` does."""
        import pyarrow as pa

        where = Path("<DataFrame>")
        info = dict(df.attrs if meta is None else meta)
        try:
            table = pa.Table.from_pandas(df, preserve_index=False)
        except (pa.ArrowInvalid, pa.ArrowTypeError, TypeError, ValueError) as exc:
            raise InputError(f"cannot read the DataFrame ({exc})", where) from None
        t, sensors, data = _read_contract(table, where)
        labels = None
        if "label" in table.column_names:
            labels = np.nan_to_num(_numeric(table, "label", where), nan=-1).astype(np.int64)
        meta_rate = info.pop("rate", None)
        info.pop("sensors", None)
        info = _state_mounting(info, sensors, mounting, where)
        return _validate(where, t, sensors, data, rate or meta_rate, info, labels)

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


def write_recording(rec: Recording, path: str | Path) -> Path:
    """Write ``rec`` as Parquet (``.parquet``) or CSV (``.csv`` plus a ``.json`` sidecar)."""
    import pyarrow as pa

    path = Path(path)
    meta = {"rate": rec.rate, "sensors": list(rec.sensors), **rec.meta}
    table = pa.table(rec.columns())
    if path.suffix == ".parquet":
        import pyarrow.parquet as pq

        table = table.replace_schema_metadata({_META_KEY: json.dumps(meta).encode()})
        atomic_write(path, lambda tmp: pq.write_table(table, tmp))
    elif path.suffix == ".csv":
        import pyarrow.csv as pacsv

        atomic_write(path, lambda tmp: pacsv.write_csv(table, tmp))
        sidecar = path.with_name(path.name + ".json")
        atomic_write(sidecar, lambda tmp: Path(tmp).write_text(json.dumps(meta, indent=2)))
    else:
        raise InputError("recording must be written as .parquet or .csv", path)
    return path


_TIME_UNITS = {"s": 1.0, "ms": 1e-3, "us": 1e-6, "ns": 1e-9}
_ACC_UNITS = {"m/s2": 1.0, "g": GRAVITY}
_GYRO_UNITS = {"rad/s": 1.0, "dps": np.pi / 180.0, "deg/s": np.pi / 180.0}
_AXIS_NAMES = {"x": 0, "y": 1, "z": 2}


@dataclass(frozen=True)
class SensorColumns:
    """Where one sensor's samples are in a file laid out other than the contract.

    Attributes:
        acc: the accelerometer's x, y, z columns; gyro: the gyro's.
        axes: rows of the rotation taking the file's axes to the sensor frame of the
            recording (ours = axes @ theirs); identity when ``None``.
        mounting: the sensor's mounting rotation (sensor ← bone, w-first); unstated
            (``None``) is read as identity, with a warning.
        file: for a one-file-per-sensor export, the glob (in the recording's folder)
            naming this sensor's file.
        acc_unit, gyro_unit: units when they differ from the map's.
    """

    acc: tuple[str, str, str]
    gyro: tuple[str, str, str]
    axes: tuple[tuple[float, float, float], ...] | None = None
    mounting: tuple[float, float, float, float] | None = None
    file: str | None = None
    acc_unit: str | None = None
    gyro_unit: str | None = None


@dataclass(frozen=True)
class ColumnMap:
    """How to read a recording laid out other than the contract (a vendor export).

    Written as TOML (``--format FILE.toml``; the built-in maps are
    ``mocapdb/formats/*.toml``)::

        name = "my-vendor"
        time = { column = "SampleTimeFine", unit = "us" }   # s, ms, us or ns
        acc_unit = "g"                                     # m/s2 or g
        gyro_unit = "deg/s"                                # rad/s, deg/s (dps)
        label = "label"                                    # optional per-sample labels
        tolerance_s = 0.5          # one file per sensor: starts and ends agree within this
        # rate = 60.0              # one file per sensor: common rate (default: the first file's)

        [sensors.l_wrist]
        file = "*_LeftWrist.csv"   # only for one file per sensor (REC is then the folder)
        acc = ["Acc_X", "Acc_Y", "Acc_Z"]
        gyro = ["Gyr_X", "Gyr_Y", "Gyr_Z"]
        axes = ["-y", "x", "z"]    # sensor-frame x, y, z = file's -y, x, z (or a 3x3 matrix)
        mounting = [1.0, 0.0, 0.0, 0.0]   # sensor <- bone, w-first; unstated: identity + warning

    A sensor named ``wrist`` stands for ``l_wrist`` or ``r_wrist`` by the ``wrist``
    argument (one-watch formats); its ``axes`` may then be ``{left = [...], right = [...]}``.

    Attributes:
        name: the format's name; description: one line about it.
        time: the time column; ``time_unit`` its unit.
        sensors: our sensor name → :class:`SensorColumns`.
        acc_unit, gyro_unit: default units of every sensor.
        label: an optional per-sample label column; ``label_names`` (TOML ``[labels]``) says
            what its integer values mean: a stroke of :data:`~mocapdb.core.body.STROKES`,
            ``rest``, ``turn`` or ``kick`` (legs only: no arm stroke).
        tolerance_s: one file per sensor: largest disagreement of the files' start or end
            times, s. rate: one file per sensor: the common rate, Hz (default: the first
            file's).
    """

    name: str
    time: str
    sensors: dict[str, SensorColumns]
    time_unit: str = "s"
    acc_unit: str = "m/s2"
    gyro_unit: str = "rad/s"
    label: str | None = None
    description: str = ""
    tolerance_s: float = 1.0
    rate: float | None = None
    wrist_axes: dict[str, tuple[tuple[float, float, float], ...]] = field(default_factory=dict)
    label_names: dict[int, str] = field(default_factory=dict)

    @property
    def per_sensor_files(self) -> bool:
        """Whether each sensor comes from a file of its own."""
        return any(c.file for c in self.sensors.values())

    def for_wrist(self, wrist: str) -> ColumnMap:
        """This map with its ``wrist`` sensor (if any) named ``l_wrist`` or ``r_wrist``."""
        if "wrist" not in self.sensors:
            return self
        cols = self.sensors["wrist"]
        axes = self.wrist_axes.get(wrist, cols.axes)
        sensors = {k: v for k, v in self.sensors.items() if k != "wrist"}
        sensors[f"{wrist[0]}_wrist"] = replace(cols, axes=axes)
        return replace(self, sensors=sensors, wrist_axes={})

    @classmethod
    def from_dict(cls, data: dict, where: str | Path = "") -> ColumnMap:
        """A map from parsed TOML ``data`` (``where`` names the file in errors)."""
        return _column_map(data, where)

    @classmethod
    def from_toml(cls, path: str | Path) -> ColumnMap:
        """Read a column map from a TOML file (format in the class doc)."""
        return _column_map(read_toml(path, "column map file"), path)


def _axes(spec, what: str, where) -> tuple[tuple[float, float, float], ...]:
    """A rotation matrix from ``["-y", "x", "z"]`` or a 3×3 list; refused unless a rotation."""
    try:
        if all(isinstance(a, str) for a in spec):
            m = np.zeros((3, 3))
            for row, a in enumerate(spec):
                text = a.strip().lower()
                sign = -1.0 if text.startswith("-") else 1.0
                m[row, _AXIS_NAMES[text.lstrip("+-")]] = sign
        else:
            m = np.asarray(spec, dtype=np.float64)
    except (KeyError, TypeError, ValueError):
        m = np.zeros(0)
    if m.shape != (3, 3) or not np.allclose(m @ m.T, np.eye(3), atol=1e-6):
        raise InputError(f"{what}: axes {spec!r} are not three of x, y, z with signs, or a rotation", where)
    if np.linalg.det(m) < 0:
        raise InputError(f"{what}: axes {spec!r} mirror the frame (det -1): one sign is wrong", where)
    return tuple(tuple(float(x) for x in r) for r in m)


def _columns3(spec, what: str, where) -> tuple[str, str, str]:
    if not (isinstance(spec, list) and len(spec) == 3 and all(isinstance(c, str) for c in spec)):
        raise InputError(f"{what} must be a list of three column names", where)
    return tuple(spec)


def _unit(value, table: dict, what: str, where) -> str:
    if value not in table:
        raise InputError(f"{what} {value!r} is not one of {', '.join(table)}", where)
    return value


def _quaternion(value, what: str, where) -> tuple[float, float, float, float]:
    try:
        q = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError):
        q = np.zeros(0)
    if q.shape != (4,) or not np.all(np.isfinite(q)) or abs(float(np.linalg.norm(q)) - 1.0) > 1e-3:
        raise InputError(f"{what} {value!r} is not a unit quaternion (w, x, y, z)", where)
    return tuple(float(x) for x in q)


def _sensor_columns(name: str, spec, where) -> tuple[SensorColumns, dict]:
    if not isinstance(spec, dict):
        raise InputError(f"[sensors.{name}] must be a table", where)
    known = {"acc", "gyro", "axes", "mounting", "file", "acc_unit", "gyro_unit"}
    if set(spec) - known:
        raise InputError(f"[sensors.{name}]: unknown keys {', '.join(sorted(set(spec) - known))}", where)
    axes, sides = spec.get("axes"), {}
    if isinstance(axes, dict):
        if name != "wrist" or set(axes) - {"left", "right"}:
            raise InputError(f"[sensors.{name}]: only a 'wrist' sensor has axes per side", where)
        sides = {k: _axes(v, f"[sensors.{name}] {k}", where) for k, v in axes.items()}
        axes = None
    mounting = spec.get("mounting")
    cols = SensorColumns(
        acc=_columns3(spec.get("acc"), f"[sensors.{name}] acc", where),
        gyro=_columns3(spec.get("gyro"), f"[sensors.{name}] gyro", where),
        axes=_axes(axes, f"[sensors.{name}]", where) if axes is not None else None,
        mounting=_quaternion(mounting, f"[sensors.{name}] mounting", where) if mounting is not None else None,
        file=str(spec["file"]) if "file" in spec else None,
        acc_unit=_unit(spec["acc_unit"], _ACC_UNITS, "acc_unit", where) if "acc_unit" in spec else None,
        gyro_unit=_unit(spec["gyro_unit"], _GYRO_UNITS, "gyro_unit", where) if "gyro_unit" in spec else None,
    )
    return cols, sides


_MAP_KEYS = {
    "name",
    "description",
    "time",
    "acc_unit",
    "gyro_unit",
    "label",
    "labels",
    "tolerance_s",
    "rate",
    "sensors",
}
#: What a label value may mean (``[labels]`` of a column map).
LABEL_MEANINGS: tuple[str, ...] = (*STROKES, "rest", "turn", "kick")


def _column_map(data: dict, where) -> ColumnMap:
    if set(data) - _MAP_KEYS:
        raise InputError(f"column map: unknown keys {', '.join(sorted(set(data) - _MAP_KEYS))}", where)
    name = data.get("name")
    if not isinstance(name, str) or not name:
        raise InputError("column map needs a 'name' string", where)
    time = data.get("time")
    if isinstance(time, str):
        time = {"column": time}
    if not isinstance(time, dict) or not isinstance(time.get("column"), str):
        raise InputError('column map needs time = { column = "...", unit = "s" }', where)
    table = data.get("sensors")
    if not isinstance(table, dict) or not table:
        raise InputError("column map needs at least one [sensors.<name>] table", where)
    unknown = [s for s in table if s not in SENSORS and s != "wrist"]
    if unknown:
        raise InputError(f"unknown sensors {unknown}; sensors are {', '.join(SENSORS)} (or wrist)", where)
    sensors, sides = {}, {}
    for s, spec in table.items():
        sensors[s], side = _sensor_columns(s, spec, where)
        sides.update(side)
    files = [c.file for c in sensors.values()]
    if any(files) and not all(files):
        raise InputError("column map: either every sensor names its 'file' or none does", where)
    tol, rate = data.get("tolerance_s", 1.0), data.get("rate")
    if not (isinstance(tol, int | float) and tol >= 0):
        raise InputError(f"tolerance_s {tol!r} must be a number of seconds >= 0", where)
    if rate is not None and not (isinstance(rate, int | float) and rate > 0):
        raise InputError(f"rate {rate!r} must be a positive number of Hz", where)
    names = data.get("labels", {})
    if not isinstance(names, dict):
        raise InputError("[labels] must map label values to meanings", where)
    label_names = {}
    for value, meaning in names.items():
        try:
            key = int(value)
        except ValueError:
            raise InputError(f"[labels]: {value!r} is not an integer label value", where) from None
        if meaning not in LABEL_MEANINGS:
            raise InputError(
                f"[labels] {value} = {meaning!r}: meanings are {', '.join(LABEL_MEANINGS)}", where
            )
        label_names[key] = meaning
    return ColumnMap(
        label_names=label_names,
        name=name,
        time=time["column"],
        sensors=sensors,
        time_unit=_unit(time.get("unit", "s"), _TIME_UNITS, "time unit", where),
        acc_unit=_unit(data.get("acc_unit", "m/s2"), _ACC_UNITS, "acc_unit", where),
        gyro_unit=_unit(data.get("gyro_unit", "rad/s"), _GYRO_UNITS, "gyro_unit", where),
        label=data.get("label"),
        description=str(data.get("description", "")),
        tolerance_s=float(tol),
        rate=float(rate) if rate is not None else None,
        wrist_axes=sides,
    )


def builtin_formats() -> dict[str, ColumnMap]:
    """The built-in column maps by name (``mocapdb/formats/*.toml``)."""
    out = {}
    for item in sorted(resources.files("mocapdb.io.formats").iterdir(), key=lambda p: p.name):
        if item.name.endswith(".toml"):
            cmap = _column_map(tomllib.loads(item.read_text("utf-8")), item.name)
            out[cmap.name] = cmap
    return out


#: Built-in column maps by name.
FORMATS: dict[str, ColumnMap] = builtin_formats()


def column_map(format: str | Path | ColumnMap) -> ColumnMap | None:
    """The column map ``format`` names: ``None`` for the contract, a built-in name, or a
    ``.toml`` file."""
    if isinstance(format, ColumnMap):
        return format
    text = str(format)
    if text == "contract":
        return None
    if text in FORMATS:
        return FORMATS[text]
    if text.endswith(".toml"):
        return ColumnMap.from_toml(text)
    raise InputError(
        f"unknown format {text!r}; formats are contract, {', '.join(FORMATS)} or a column map .toml file"
    )


#: Style labels of the brunner2019 files.
BRUNNER_LABELS = {0: "null", 1: "freestyle", 2: "breaststroke", 3: "backstroke", 4: "butterfly", 5: "turn"}


class _ParquetColumns:
    """A Parquet file's columns, each read when asked for: a recording's arrays are then
    built a column at a time, without the whole Arrow table beside them (for 10 min of six
    sensors at 333 Hz, 71 MB at peak instead of 234 MB)."""

    def __init__(self, path: Path) -> None:
        import pyarrow.parquet as pq

        self._path = path
        self._file = pq.ParquetFile(path)
        self.schema = self._file.schema_arrow
        self.column_names = self.schema.names

    def column(self, name: str):
        import pyarrow as pa

        try:
            return self._file.read(columns=[name], use_threads=False).column(0)
        except (pa.ArrowInvalid, OSError) as exc:  # a damaged page shows only when it is read
            raise InputError(f"cannot read recording (column {name!r}: {exc})", self._path) from None


def _read_table(path: Path):
    import pyarrow as pa

    meta: dict = {}
    try:
        if path.suffix == ".parquet":
            table = _ParquetColumns(path)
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
    if not isinstance(meta, dict):
        raise InputError(
            f"the metadata (sidecar or Parquet) must be a JSON object, not {type(meta).__name__}", path
        )
    if "rate" in meta and not (isinstance(meta["rate"], int | float) and np.isfinite(meta["rate"])):
        raise InputError(f"the metadata rate {meta['rate']!r} is not a number of Hz", path)
    return table, meta


def _numeric(table, name: str, path: Path) -> Array:
    import pyarrow as pa

    try:
        return np.asarray(to_numpy(table.column(name)), dtype=np.float64)
    except (pa.ArrowInvalid, ValueError, TypeError):
        raise InputError(f"column {name!r} is not numeric", path) from None


def read_recording(
    path: str | Path,
    format: str | Path | ColumnMap = "contract",
    wrist: str = "left",
    rate: float | None = None,
    mounting: str | Path | dict | None = None,
) -> Recording:
    """Read an IMU recording: the contract layout (CSV or Parquet), a built-in format
    (:data:`FORMATS`, e.g. ``brunner2019``, whose one watch is on the ``wrist`` side), a
    column map ``.toml`` file or a :class:`ColumnMap`. With a map whose sensors come one
    file each, ``path`` is their folder (or any file in it).

    ``rate`` (Hz) overrides the nominal rate. ``mounting`` (a JSON file or a dict: sensor
    → ``[w, x, y, z]`` or ``{"rotation": [w, x, y, z]}``, sensor ← bone) overrides the
    mounting the file states; a sensor whose mounting nobody states is read as identity
    (sensor axes = bone axes), with a warning in ``meta["warnings"]``. The result is
    validated and repaired (see the module doc); repairs are listed in ``meta["repairs"]``.
    """
    path = Path(path)
    if wrist not in ("left", "right"):
        raise InputError(f"wrist must be left or right, got {wrist!r}", path)
    cmap = column_map(format)
    one_watch = cmap is not None and "wrist" in cmap.sensors
    other_wrist = _other_wrist_axes(cmap, wrist) if one_watch else None
    cmap = cmap.for_wrist(wrist) if cmap is not None else None
    meta_rate = None
    if cmap is not None and cmap.per_sensor_files:
        t, sensors, data, labels, meta, meta_rate = _read_per_sensor(path, cmap)
    else:
        if not path.is_file():
            raise InputError("not a regular file" if path.exists() else "recording file not found", path)
        table, meta = _read_table(path)
        if cmap is None:
            t, sensors, data = _read_contract(table, path)
            labels, meta_rate = None, meta.get("rate")
            meta = {k: v for k, v in meta.items() if k not in ("rate", "sensors")}
        else:
            t, sensors, data, labels = _read_mapped(table, cmap, path)
            meta = {"format": cmap.name, "source": str(path), "mounting": _map_mounting(cmap)}
            if cmap.label and labels is None:
                meta["label_column_missing"] = cmap.label
            if cmap.label_names:
                meta["label_names"] = {str(k): v for k, v in cmap.label_names.items()}
            t = t - t[0] if t.size else t
    if one_watch:
        meta["wrist"] = wrist
        if other_wrist is not None:
            meta["other_wrist_axes"] = other_wrist
    meta = _state_mounting(meta, sensors, mounting, path)
    return _validate(path, t, sensors, data, rate or meta_rate, meta, labels)


def _other_wrist_axes(cmap: ColumnMap, wrist: str) -> list[list[float]] | None:
    """For a one-watch map with axes per side: the rotation (3×3, sensor frame) taking
    what this ``wrist``'s axes read to what the other side's would read from the same
    samples, as a list of rows; None when the map has one set of axes."""
    other = "right" if wrist == "left" else "left"
    sides = cmap.wrist_axes
    if wrist not in sides or other not in sides:
        return None
    this, that = np.asarray(sides[wrist], dtype=np.float64), np.asarray(sides[other], dtype=np.float64)
    return (that @ this.T).tolist()


def _read_contract(table, path: Path) -> tuple[Array, list[str], Array]:
    names = table.column_names
    if "t" not in names:
        raise InputError("no 't' column (seconds)", path)
    sensors = [s for s in SENSORS if any(c.startswith(f"{s}.") for c in names)]
    if not sensors:
        raise InputError(f"no sensor columns such as 'l_wrist.ax'; sensors are {', '.join(SENSORS)}", path)
    missing = [f"{s}.{a}" for s in sensors for a in AXES if f"{s}.{a}" not in names]
    if missing:
        raise InputError(f"missing columns: {', '.join(missing)}", path)
    t = _numeric(table, "t", path)
    data = np.empty((t.size, len(sensors), len(AXES)))
    for i, s in enumerate(sensors):  # a column at a time: no second copy of the samples
        for j, a in enumerate(AXES):
            data[:, i, j] = _numeric(table, f"{s}.{a}", path)
    return t, sensors, data


def _sensor_block(table, name: str, cols: SensorColumns, cmap: ColumnMap, path: Path) -> Array:
    """One sensor's (N, 6) acc (m/s²) and gyro (rad/s) in the recording's sensor frame."""
    need = [*cols.acc, *cols.gyro]
    missing = [c for c in need if c not in table.column_names]
    if missing:
        raise InputError(f"missing columns of {name} for format {cmap.name}: {', '.join(missing)}", path)
    axes = np.asarray(cols.axes if cols.axes is not None else np.eye(3), dtype=np.float64)
    acc = (
        np.stack([_numeric(table, c, path) for c in cols.acc], -1)
        * _ACC_UNITS[cols.acc_unit or cmap.acc_unit]
    )
    gyr = (
        np.stack([_numeric(table, c, path) for c in cols.gyro], -1)
        * _GYRO_UNITS[cols.gyro_unit or cmap.gyro_unit]
    )
    return np.concatenate([acc @ axes.T, gyr @ axes.T], axis=-1)


def _read_mapped(table, cmap: ColumnMap, path: Path):
    if cmap.time not in table.column_names:
        raise InputError(f"missing time column {cmap.time!r} for format {cmap.name}", path)
    t = _numeric(table, cmap.time, path) * _TIME_UNITS[cmap.time_unit]
    data = np.stack([_sensor_block(table, s, c, cmap, path) for s, c in cmap.sensors.items()], axis=1)
    labels = None
    if cmap.label and cmap.label in table.column_names:
        labels = np.nan_to_num(_numeric(table, cmap.label, path), nan=-1).astype(np.int64)
    return t, list(cmap.sensors), data, labels


def _map_mounting(cmap: ColumnMap) -> dict:
    return {s: {"rotation": list(c.mounting)} for s, c in cmap.sensors.items() if c.mounting is not None}


def _sensor_file(folder: Path, name: str, pattern: str) -> Path:
    found = sorted(p for p in folder.glob(pattern) if p.is_file())
    if len(found) != 1:
        what = "no file matches" if not found else f"{len(found)} files match"
        raise InputError(f"{what} {pattern!r} (sensor {name}) in this folder", folder)
    return found[0]


def _mean_rate(t: Array) -> float:
    """Sampling rate (Hz) from the mean step, dropped samples (steps over 1.5 the median)
    left out: precise even when the timestamps are rounded."""
    dt = np.diff(t)
    return 1.0 / float(dt[dt < 1.5 * np.median(dt)].mean())


def _read_per_sensor(path: Path, cmap: ColumnMap):
    """Sensors exported one file each, put on one time base: the span all files cover,
    at the map's rate (default: the first file's, see :func:`_mean_rate`), linearly interpolated; ``t``
    starts at 0 and ``meta["clock_start_s"]`` is that start on the files' clock."""
    folder = path if path.is_dir() else path.parent
    if not folder.is_dir():
        raise InputError("recording folder not found", path)
    files, times, blocks, labels, repairs = {}, [], [], None, []
    for name, cols in cmap.sensors.items():
        f = _sensor_file(folder, name, cols.file)
        table, _ = _read_table(f)
        if cmap.time not in table.column_names:
            raise InputError(f"missing time column {cmap.time!r} for format {cmap.name}", f)
        t = _numeric(table, cmap.time, f) * _TIME_UNITS[cmap.time_unit]
        if t.size < 2 or not np.all(np.isfinite(t)):
            raise InputError("timestamps must be finite, at least two", f)
        back = np.flatnonzero(np.diff(t) < 0)
        if back.size:
            i = int(back[0])
            raise InputError(f"timestamps go backwards at data row {i + 2} ({t[i]:.6g} → {t[i + 1]:.6g})", f)
        block = _sensor_block(table, name, cols, cmap, f)
        keep = np.concatenate([[True], np.diff(t) > 0])
        if not keep.all():  # a clock rounded coarser than the rate: keep each instant's first sample
            repairs.append(f"{f.name}: dropped {int((~keep).sum())} samples with repeated timestamps")
            t, block = t[keep], block[keep]
        files[name] = f
        times.append(t)
        blocks.append(block)
        if labels is None and cmap.label and cmap.label in table.column_names:
            labels = (t, np.nan_to_num(_numeric(table, cmap.label, f), nan=-1).astype(np.int64)[keep])
    starts = np.array([t[0] for t in times])
    ends = np.array([t[-1] for t in times])
    t0, t1 = float(starts.max()), float(ends.min())
    names = list(files)
    if t1 <= t0:
        spans = ", ".join(
            f"{files[n].name} {a:.3f}–{b:.3f} s" for n, a, b in zip(names, starts, ends, strict=True)
        )
        raise InputError(f"the sensor files do not overlap in time ({spans})", folder)
    for edge, values in (("starts", starts), ("ends", ends)):
        if values.max() - values.min() > cmap.tolerance_s:
            late, early = int(np.argmax(values)), int(np.argmin(values))
            raise InputError(
                f"{files[names[late]].name} {edge} {values[late] - values[early]:.3f} s after "
                f"{files[names[early]].name}, more than the column map's tolerance_s {cmap.tolerance_s:g} s "
                "(are the sensors on one clock?)",
                folder,
            )
    rate = cmap.rate or _mean_rate(times[0])
    grid = np.arange(int(np.floor((t1 - t0) * rate + 1e-9)) + 1) / rate  # from t0: clocks can be large
    data = np.stack(
        [
            np.stack([np.interp(grid, t - t0, b[:, k]) for k in range(6)], -1)
            for t, b in zip(times, blocks, strict=True)
        ],
        axis=1,
    )
    if labels is not None:
        lt, lv = labels
        labels = lv[np.clip(np.searchsorted(lt - t0, grid, side="right") - 1, 0, lv.size - 1)]
    meta = {
        "format": cmap.name,
        "source": str(folder),
        "files": {n: f.name for n, f in files.items()},
        "clock_start_s": t0,
        "repairs": repairs,
        **({"label_names": {str(k): v for k, v in cmap.label_names.items()}} if cmap.label_names else {}),
        "mounting": _map_mounting(cmap),
    }
    return grid, names, data, labels, meta, rate


def read_mounting(source: str | Path | dict, where: str | Path = "") -> dict[str, dict]:
    """Mounting rotations (sensor → ``{"rotation": [w, x, y, z]}``, sensor ← bone) from a
    JSON file or a dict whose values are quaternions or such objects."""
    if not isinstance(source, dict):
        where = Path(source)
        try:
            source = json.loads(read_text(where, "mounting file"))
        except json.JSONDecodeError as exc:
            raise InputError(f"not a JSON mounting file ({exc})", where) from None
    if isinstance(source, dict) and isinstance(source.get("mounting"), dict):
        source = source["mounting"]  # a calibration written by `mocapdb calibrate`
    if not isinstance(source, dict):
        raise InputError("mounting must map sensors to [w, x, y, z]", where)
    out = {}
    for name, value in source.items():
        if name not in SENSORS:
            raise InputError(
                f"mounting names unknown sensor {name!r}; sensors are {', '.join(SENSORS)}", where
            )
        q = value.get("rotation") if isinstance(value, dict) else value
        out[name] = {"rotation": list(_quaternion(q, f"mounting of {name}", where))}
    return out


def _state_mounting(meta: dict, sensors, mounting, path: Path) -> dict:
    """Every sensor's mounting stated: given ones first, then the file's, else identity
    with a warning."""
    stated = meta.get("mounting", {})
    if not isinstance(stated, dict):
        raise InputError("metadata 'mounting' must map sensors to {'rotation': [w, x, y, z]}", path)
    merged = {k: v for k, v in stated.items() if isinstance(v, dict) and "rotation" in v}
    if mounting is not None:
        merged.update(read_mounting(mounting))
    unstated = [s for s in sensors if s not in merged]
    warnings = list(meta.get("warnings", []))
    if unstated:
        warnings.append(
            f"{path}: no mounting stated for {', '.join(unstated)}: read as identity (sensor axes = bone "
            "axes); state it with --mounting FILE.json or `mocapdb calibrate`"
        )
        merged.update({s: {"rotation": [1.0, 0.0, 0.0, 0.0]} for s in unstated})
    for s in unstated:
        merged[s] = {**merged[s], "assumed": True}
    return {**meta, "mounting": {**stated, **merged}, "warnings": warnings}


#: Plausibility limits of a recording (see :func:`read_recording`).
LIMITS = {
    "rate_hz": (20.0, 10_000.0),  # strokes need ~20 samples a cycle; above: not an IMU
    "gap_s": 60.0,  # longest gap that is resampled across; longer: two recordings
    "hours": 24.0,  # longest recording
    "gyro_p99_rad_s": 50.0,  # a human limb turns slower (a pitcher's arm peaks near 120 rad/s)
    "gyro_spike_rad_s": 500.0,  # a single sample above is a glitch, treated as missing
    "acc_spike_m_s2": 2000.0,
    "acc_median_m_s2": (
        0.35 * GRAVITY,
        10.0 * GRAVITY,
    ),  # gravity plus swimming's own (a kicking ankle: ~3 G)
}


def _check_plausible(path, t, sensors, data) -> None:
    """Refuse readings no human swim gives, naming the column and the likely cause."""
    for s, name in enumerate(sensors):
        with np.errstate(over="ignore", invalid="ignore"):  # absurd samples are judged below
            gyro = vec_norm(data[:, s, 3:])
            acc = vec_norm(data[:, s, :3])
        ok = np.isfinite(gyro) & np.isfinite(acc) & (gyro < LIMITS["gyro_spike_rad_s"])
        if ok.sum() < 2:
            continue
        p99 = float(np.percentile(gyro[ok], 99))
        if p99 > LIMITS["gyro_p99_rad_s"]:
            hint = " (the gyro looks like deg/s: give it in rad/s, or read it with a column map in dps)"
            raise InputError(
                f"{name}.gx..gz reach {p99:.0f} rad/s (99th percentile), more than any human motion "
                f"({LIMITS['gyro_p99_rad_s']:g} rad/s){hint if p99 < 60 * LIMITS['gyro_p99_rad_s'] else ''}",
                path,
            )
        med = float(np.median(acc[ok]))
        lo, hi = LIMITS["acc_median_m_s2"]
        if not lo <= med <= hi:
            if 0.3 < med < 3.0:
                why = " (the accelerometer looks like g: give it in m/s², or read it with a column map in g)"
            elif med < 1e-6:
                why = " (all zero: no accelerometer data?)"
            else:
                why = ""
            raise InputError(
                f"{name}.ax..az read {med:.3g} m/s² (median magnitude); with gravity a worn sensor reads "
                f"{lo:.1f}–{hi:.1f}{why}",
                path,
            )


def _check_mounting(path, meta: dict, sensors) -> None:
    """Every mounting rotation the metadata states must be a unit quaternion (w, x, y, z)."""
    mounting = meta.get("mounting", {})
    if not isinstance(mounting, dict):
        raise InputError("metadata 'mounting' must map sensors to {'rotation': [w, x, y, z]}", path)
    for name, info in mounting.items():
        if name not in sensors or not isinstance(info, dict) or "rotation" not in info:
            continue
        try:
            q = np.asarray(info["rotation"], dtype=np.float64)
        except (TypeError, ValueError):
            q = np.zeros(0)
        if q.shape != (4,) or not np.all(np.isfinite(q)) or abs(float(np.linalg.norm(q)) - 1.0) > 1e-3:
            raise InputError(
                f"mounting rotation of {name} is {info['rotation']!r}: not a unit quaternion (w, x, y, z)",
                path,
            )


def _validate(path, t, sensors, data, rate, meta, labels) -> Recording:
    """Check and repair samples; see the module doc."""
    repairs = list(meta.get("repairs", []))
    if t.size < 2:
        raise InputError("a recording needs at least two samples", path)
    if not np.all(np.isfinite(t)):
        raise InputError("timestamps 't' hold NaN or infinite values", path)
    _check_mounting(path, meta, sensors)
    dt = np.diff(t)
    back = np.flatnonzero(dt < 0)
    if back.size:
        i = int(back[0])
        raise InputError(f"timestamps go backwards at data row {i + 2} ({t[i]:.6g} → {t[i + 1]:.6g})", path)
    if t.size > 3600 * LIMITS["hours"] * LIMITS["rate_hz"][1]:
        raise InputError(f"{t.size} samples: more than {LIMITS['hours']:g} h at the highest rate", path)
    dup = np.flatnonzero(dt == 0)
    if dup.size:
        keep = np.ones(t.size, dtype=bool)
        keep[dup + 1] = False
        t, data = t[keep], data[keep]
        labels = labels[keep] if labels is not None else None
        repairs.append(f"dropped {dup.size} samples with duplicated timestamps")
    measured = 1.0 / float(np.median(np.diff(t)))
    if rate is not None and abs(measured - float(rate)) > 0.05 * float(rate):
        raise InputError(
            f"rate in the metadata is {float(rate):g} Hz but the timestamps say {measured:.4g} Hz", path
        )
    rate = float(rate) if rate is not None else measured
    lo, hi = LIMITS["rate_hz"]
    if not lo <= rate <= hi:
        hint = ""
        if lo <= 1e3 * rate <= hi:
            hint = " (are the timestamps 't' in ms? they must be seconds)"
        elif lo <= 1e6 * rate <= hi:
            hint = " (are the timestamps 't' in µs? they must be seconds)"
        raise InputError(f"sampling rate {rate:.4g} Hz is outside {lo:g}–{hi:g} Hz{hint}", path)
    gap = float(np.max(np.diff(t)))
    if gap > LIMITS["gap_s"]:
        i = int(np.argmax(np.diff(t)))
        raise InputError(
            f"a gap of {gap:.4g} s after t={t[i]:.3f} s (more than {LIMITS['gap_s']:g} s): "
            "split the recording",
            path,
        )
    span = float(t[-1] - t[0])
    if span > 3600 * LIMITS["hours"]:
        raise InputError(f"the recording spans {span / 3600:.1f} h, more than {LIMITS['hours']:g} h", path)
    _check_plausible(path, t, sensors, data)
    # single non-physical samples are glitches: treated as missing (repaired below if short)
    spike = np.zeros(data.shape[:2], dtype=bool)
    for s in range(data.shape[1]):  # a sensor at a time: no recording-sized temporaries
        spike[:, s] = (np.abs(data[:, s, 3:]) > LIMITS["gyro_spike_rad_s"]).any(axis=-1) | (
            np.abs(data[:, s, :3]) > LIMITS["acc_spike_m_s2"]
        ).any(axis=-1)
    if spike.any():
        data = data.copy()
        data[spike] = np.nan
        repairs.append(f"{int(spike.any(axis=1).sum())} samples with non-physical values treated as missing")
    # NaN runs: short ones interpolated, long ones are an error
    bad = np.zeros(t.size, dtype=bool)
    for s in range(data.shape[1]):
        bad |= ~np.all(np.isfinite(data[:, s]), axis=1)
    if bad.any():
        edges = np.diff(np.concatenate([[0], bad.astype(np.int8), [0]]))
        starts, stops = np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)
        longest = int((stops - starts).max())
        if longest > max(int(0.1 * rate), 3) or bad[0] or bad[-1]:
            i = int(starts[np.argmax(stops - starts)])
            raise InputError(
                f"{longest} consecutive samples with NaN from t={t[i]:.3f} s (more than 0.1 s, or at an end)",
                path,
            )
        good = ~bad
        for s in range(data.shape[1]):
            for k in range(6):
                data[bad, s, k] = np.interp(t[bad], t[good], data[good, s, k])
        repairs.append(f"interpolated {int(bad.sum())} samples with NaN in {starts.size} runs")
    # gaps: resample onto a uniform grid
    step = 1.0 / rate
    gaps = np.flatnonzero(np.diff(t) > 1.5 * step)
    if gaps.size:
        longest = float(np.diff(t)[gaps].max())
        grid = t[0] + np.arange(int(np.floor((t[-1] - t[0]) * rate + 1e-6)) + 1) * step
        flat = data.reshape(t.size, -1)
        data = np.stack([np.interp(grid, t, flat[:, c]) for c in range(flat.shape[1])], axis=1).reshape(
            grid.size, *data.shape[1:]
        )
        if labels is not None:
            labels = labels[np.clip(np.searchsorted(t, grid, side="right") - 1, 0, t.size - 1)]
        t = grid
        repairs.append(f"resampled across {gaps.size} gaps onto {rate:g} Hz (longest gap {longest:.3f} s)")
    # saturation: spans pinned at the largest magnitude
    for s, name in enumerate(sensors):
        g = np.abs(data[:, s, 3:])
        top = g.max(axis=0)
        pinned = np.any((g >= 0.999 * top) & (top > 0), axis=1)
        run = np.convolve(pinned, np.ones(3), mode="same") >= 3
        if run.mean() > 0.001:
            repairs.append(
                f"{name}: gyro saturated (pinned at its maximum) in {100 * run.mean():.1f}% of samples"
            )
    meta = {**meta, "repairs": repairs}
    # acc and gyro are views of the one read buffer (read-only): no second copy of the samples
    return Recording(t, tuple(sensors), data[..., :3], data[..., 3:], rate, meta, labels)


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
        np.maximum(norm, vec_norm(rec.gyro[:, i]), out=norm)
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
        for b in ("l_upper_arm", "l_forearm", "l_hand", "r_upper_arm", "r_forearm", "r_hand")
    },
}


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
    rec: Recording, pose: str = "still", prior: str = "identity", still_seconds: float = 1.0
) -> MountingCalibration:
    """Each sensor's mounting from gravity during the first still period of ``rec``,
    held in ``pose`` (:data:`POSES`). Gravity fixes two of a mounting's three degrees of
    freedom: the estimate is the rotation nearest to the ``prior`` (``identity``, or the
    sensor's ``default`` mount) that takes the pose's up axis onto the measured gravity;
    the turn about that axis is the prior's, and says so. Raises
    :class:`~mocapdb.core.errors.InputError` without a still period."""
    where = Path(str(rec.meta.get("source", "<recording>")))
    if pose not in POSES:
        raise InputError(f"pose must be one of {', '.join(POSES)}, got {pose!r}", where)
    if prior not in ("identity", "default"):
        raise InputError(f"prior must be identity or default, got {prior!r}", where)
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
