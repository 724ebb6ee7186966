"""IMU recordings as files: read (CSV or Parquet in the contract layout, or any layout
through a column map) and written (Parquet with its metadata, or CSV with a sidecar
``<file>.json``).

A sensor whose mounting nobody states is read as identity (sensor axes = bone axes, as
the contract says), with a warning in ``meta["warnings"]``. What is read is validated and
repaired by :func:`~.checks.validate_recording`, which says what it repaired in
``recording.meta["repairs"]``.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from ..core.arrow import to_numpy
from ..core.atomic import atomic_write
from ..core.body import SENSORS
from ..core.errors import InputError, read_text
from . import spill
from .checks import validate_recording
from .columns import (
    _ACC_UNITS,
    _GYRO_UNITS,
    _TIME_UNITS,
    ColumnMap,
    SensorColumns,
    column_map,
    unit_quaternion,
)
from .recording import AXES, Recording

Array = NDArray[np.float64]

__all__ = ["read_dataframe", "read_mounting", "read_recording", "recording_outputs", "write_recording"]


_META_KEY = b"mocapdb"


#: The endings of a recording in one file (the contract or a column map's layout).
RECORDING_SUFFIXES = (".csv", ".parquet")


def recording_outputs(path: str | Path) -> list[Path]:
    """The files :func:`write_recording` writes for ``path``: itself (``.parquet``), or it
    and its ``.json`` sidecar (``.csv``); any other ending is refused."""
    path = Path(path)
    if path.suffix == ".parquet":
        return [path]
    if path.suffix == ".csv":
        return [path, path.with_name(path.name + ".json")]
    raise InputError("a recording is written as .parquet or .csv: output must end in .parquet or .csv", path)


def write_recording(rec: Recording, path: str | Path) -> Path:
    """Write ``rec`` as Parquet (``.parquet``) or CSV (``.csv`` plus a ``.json`` sidecar)."""
    import pyarrow as pa

    path = recording_outputs(path)[0]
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
    return path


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
    except RecursionError:
        raise InputError("cannot read recording (its metadata is nested too deeply)", path) from None
    except (pa.ArrowInvalid, OSError, json.JSONDecodeError, UnicodeDecodeError) as exc:
        # the parser quotes the bytes it choked on: binary read as CSV would fill the line
        text = "".join(c if c.isprintable() else "?" for c in str(exc).splitlines()[0])
        raise InputError(
            f"cannot read recording ({text[:160]}{'…' if len(text) > 160 else ''})", path
        ) from None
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


def read_dataframe(
    df,
    rate: float | None = None,
    meta: dict | None = None,
    mounting: str | Path | dict | None = None,
) -> Recording:
    """A recording from a pandas DataFrame in the contract's columns (``t`` in s, then
    ``<sensor>.ax..gz``; a ``label`` column optional), validated and repaired as
    :func:`read_recording` does a file; ``meta`` (default ``df.attrs``, as
    :meth:`~.recording.Recording.to_pandas` writes it) may state the rate and mounting,
    or ``mounting`` does."""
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
    return validate_recording(where, t, sensors, data, rate or meta_rate, info, labels)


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
        if path.suffix.lower() == ".bvh":
            raise InputError(
                f"is a BVH motion, not a sensor recording (make one from it: mocapdb simulate {path.name} "
                "--out REC.parquet)",
                path,
            )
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
    return validate_recording(path, t, sensors, data, rate or meta_rate, meta, labels)


def other_wrist_maps(cmap: ColumnMap) -> list[tuple[str, Array, Array]]:
    """Per wrist of a one-watch map with axes per side: (its sensor, e.g. ``l_wrist``; the
    mounting (4,) w-first that a recording read with it states, sensor ← bone; the rotation
    (3×3) taking that wrist's axes to the other's, as ``meta["other_wrist_axes"]``). Empty
    for any other map."""
    if "wrist" not in cmap.sensors:
        return []
    out = []
    for wrist in ("left", "right"):
        axes = _other_wrist_axes(cmap, wrist)
        if axes is not None:
            mount = cmap.sensors["wrist"].mounting
            mount = np.array([1.0, 0.0, 0.0, 0.0]) if mount is None else np.asarray(mount, dtype=np.float64)
            out.append((f"{wrist[0]}_wrist", mount, np.asarray(axes)))
    return out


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
    # (N, sensors, 6), each channel contiguous, on disk when long (:mod:`.spill`)
    data = spill.channels(t.size, len(sensors), path).transpose(2, 0, 1)
    for i, s in enumerate(sensors):  # a column at a time: no second copy of the samples
        for j, a in enumerate(AXES):
            data[:, i, j] = _numeric(table, f"{s}.{a}", path)
            spill.release(data)
    if spill.is_spilled(data):  # Arrow's pool keeps what it read for the next read: there is none
        import pyarrow as pa

        pa.default_memory_pool().release_unused()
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
    inside = folder.resolve()
    # the map's glob is relative (:func:`~.columns.ColumnMap`); a link out of the folder is not followed
    found = sorted(p for p in folder.glob(pattern) if p.is_file() and p.resolve().is_relative_to(inside))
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
        except RecursionError:
            raise InputError(
                "not a JSON mounting file this reader takes (nested too deeply)", where
            ) from None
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
        out[name] = {"rotation": list(unit_quaternion(q, f"mounting of {name}", where))}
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
