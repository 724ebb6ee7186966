"""Column maps: how to read a recording laid out other than the contract (a vendor
export, the Brunner smartwatch files), written as TOML (``mocapdb/io/formats/*.toml`` are
the built-in ones, :data:`FORMATS`): the time column and unit, each sensor's columns,
units, axis map and mounting, for one-file-per-sensor exports each sensor's file, and what
the label values mean (``[labels]``: the one statement of a format's label map).
"""

from __future__ import annotations

import tomllib
from dataclasses import dataclass, field, replace
from importlib import resources
from pathlib import Path, PurePosixPath

import numpy as np
from numpy.typing import NDArray

from ..core.body import SENSORS, STROKES
from ..core.errors import InputError, read_toml
from ..core.skeleton import GRAVITY

Array = NDArray[np.float64]


__all__ = ["FORMATS", "LABEL_MEANINGS", "ColumnMap", "SensorColumns", "builtin_formats", "column_map"]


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


def unit_quaternion(value, what: str, where) -> tuple[float, float, float, float]:
    try:
        q = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError):
        q = np.zeros(0)
    if q.shape != (4,) or not np.all(np.isfinite(q)) or abs(float(np.linalg.norm(q)) - 1.0) > 1e-3:
        raise InputError(f"{what} {value!r} is not a unit quaternion (w, x, y, z)", where)
    return tuple(float(x) for x in q)


def _file_glob(pattern, name: str, where) -> str:
    """A sensor's ``file`` glob: a pattern within the recording's folder (relative, no
    ``..``), so a map cannot read files elsewhere."""
    p = PurePosixPath(str(pattern))
    if not isinstance(pattern, str) or not pattern or p.is_absolute() or ".." in p.parts or "\\" in pattern:
        raise InputError(
            f"[sensors.{name}] file must be a glob inside the recording's folder (relative, no '..'), "
            f"got {str(pattern)[:80]!r}",
            where,
        )
    return pattern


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
        mounting=unit_quaternion(mounting, f"[sensors.{name}] mounting", where)
        if mounting is not None
        else None,
        file=_file_glob(spec["file"], name, where) if "file" in spec else None,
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
