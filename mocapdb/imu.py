"""IMU recordings: the data contract, CSV and Parquet I/O.

Contract (DESIGN.md): column ``t`` (s), then for each sensor present
``<sensor>.ax .ay .az`` (specific force, m/s², sensor frame) and ``<sensor>.gx .gy .gz``
(body-frame angular velocity, rad/s). Any subset of :data:`~mocapdb.body.SENSORS` is allowed. Parquet
keeps the metadata (rate, device, mounting) in its schema; a CSV may carry it in a
sidecar ``<file>.json``.

Other layouts go through a :class:`ColumnMap` (columns, units, an axis map onto the
sensor frame); :data:`FORMATS` has the built-in ``brunner2019`` map for the smartwatch
files of Brunner et al. (one wrist, 30 Hz, Android axes). :func:`read_recording`
validates what it reads and repairs what can be repaired, saying so in
``recording.meta["repairs"]``: duplicated timestamps are dropped, short NaN runs and
small gaps are interpolated onto a uniform time base; timestamps that go backwards,
long NaN runs, missing columns and a rate that contradicts the metadata are errors.
:func:`calibrate` finds the neutral pose ``g`` of the seed and the gyro bias.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from ._atomic import atomic_write
from .body import SENSORS
from .errors import InputError
from .rotations import quat_apply, quat_conj
from .skeleton import GRAVITY

__all__ = [
    "AXES",
    "FORMATS",
    "Calibration",
    "ColumnMap",
    "Recording",
    "calibrate",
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
        sensors: sensor names, a subset of :data:`~mocapdb.body.SENSORS`, in the order of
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
        else the sensor's default (:data:`~mocapdb.body.SENSORS`)."""
        info = self.meta.get("mounting", {}).get(name, {})
        if "rotation" in info:
            return np.asarray(info["rotation"], dtype=np.float64)
        return np.asarray(SENSORS[name].mount.rotation, dtype=np.float64)

    def bone_gyro(self, name: str, gyro: Array | None = None) -> Array:
        """Angular velocity (N, 3) of sensor ``name``'s bone in the bone frame, rad/s:
        the gyro turned back through the mounting rotation (``gyro`` overrides the
        recording's own samples of that sensor, e.g. bias-corrected ones)."""
        g = self.sensor(name)[1] if gyro is None else gyro
        return quat_apply(quat_conj(self.mount(name)), g)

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


@dataclass(frozen=True)
class ColumnMap:
    """How to read a layout other than the contract's.

    Attributes:
        name: the format's name.
        time: the time column; ``time_unit`` its unit (``s``, ``ms``, ``us`` or ``ns``).
        sensors: our sensor name → (acc columns x, y, z; gyro columns x, y, z).
        acc_unit: ``m/s2`` or ``g``; gyro_unit: ``rad/s`` or ``dps``.
        axes: rows of the 3×3 matrix taking the file's axes to the axes of the sensor's
            bone (ours = axes @ theirs), per sensor (default identity); the recording's
            mounting is then identity.
        label: an optional per-sample label column.
    """

    name: str
    time: str
    sensors: dict[str, tuple[tuple[str, str, str], tuple[str, str, str]]]
    time_unit: str = "s"
    acc_unit: str = "m/s2"
    gyro_unit: str = "rad/s"
    axes: dict[str, tuple[tuple[float, ...], ...]] = field(default_factory=dict)
    label: str | None = None


_TIME_UNITS = {"s": 1.0, "ms": 1e-3, "us": 1e-6, "ns": 1e-9}
_ACC_UNITS = {"m/s2": 1.0, "g": GRAVITY}
_GYRO_UNITS = {"rad/s": 1.0, "dps": np.pi / 180.0}

# Android watch axes on the wrist: x towards 3 o'clock (towards the hand along the
# forearm), y towards 12 o'clock (across the wrist), z out of the face (the back of the
# wrist). Our forearm frame (left arm, rest pose): -z along the forearm to the hand, +x the
# back of the wrist. So ours = (z_w, y_w, -x_w) on the left wrist; on the right wrist the
# forearm points along +z and the watch is mirrored: ours = (z_w, -y_w, x_w).
_WATCH_LEFT = ((0.0, 0.0, 1.0), (0.0, 1.0, 0.0), (-1.0, 0.0, 0.0))
_WATCH_RIGHT = ((0.0, 0.0, 1.0), (0.0, -1.0, 0.0), (1.0, 0.0, 0.0))


def _brunner(wrist: str) -> ColumnMap:
    sensor = {"left": "l_wrist", "right": "r_wrist"}[wrist]
    return ColumnMap(
        name="brunner2019",
        time="timestamp",
        time_unit="ns",
        sensors={sensor: (("ACC_0", "ACC_1", "ACC_2"), ("GYRO_0", "GYRO_1", "GYRO_2"))},
        axes={sensor: _WATCH_LEFT if wrist == "left" else _WATCH_RIGHT},
        label="label",
    )


#: Built-in column maps by name; each takes the wrist side (``left`` or ``right``).
FORMATS = {"brunner2019": _brunner}

#: Style labels of the brunner2019 files.
BRUNNER_LABELS = {0: "null", 1: "freestyle", 2: "breaststroke", 3: "backstroke", 4: "butterfly", 5: "turn"}


def _read_table(path: Path):
    import pyarrow as pa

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
        return table.column(name).to_numpy().astype(np.float64)
    except (pa.ArrowInvalid, ValueError, TypeError):
        raise InputError(f"column {name!r} is not numeric", path) from None


def read_recording(
    path: str | Path, format: str | ColumnMap = "contract", wrist: str = "left", rate: float | None = None
) -> Recording:
    """Read an IMU recording: the contract layout (CSV or Parquet), a built-in format
    (``brunner2019``, whose one watch is on the ``wrist`` side), or a :class:`ColumnMap`.

    ``rate`` overrides the nominal rate. The result is validated and repaired (see the
    module doc); repairs are listed in ``meta["repairs"]``.
    """
    path = Path(path)
    if not path.is_file():
        raise InputError("not a regular file" if path.exists() else "recording file not found", path)
    if wrist not in ("left", "right"):
        raise InputError(f"wrist must be left or right, got {wrist!r}", path)
    if isinstance(format, str) and format not in ("contract", *FORMATS):
        raise InputError(f"unknown format {format!r}; formats are contract, {', '.join(FORMATS)}", path)
    table, meta = _read_table(path)
    names = table.column_names
    labels = None
    if format == "contract":
        if "t" not in names:
            raise InputError("no 't' column (seconds)", path)
        sensors = [s for s in SENSORS if any(c.startswith(f"{s}.") for c in names)]
        if not sensors:
            raise InputError(
                f"no sensor columns such as 'l_wrist.ax'; sensors are {', '.join(SENSORS)}", path
            )
        missing = [f"{s}.{a}" for s in sensors for a in AXES if f"{s}.{a}" not in names]
        if missing:
            raise InputError(f"missing columns: {', '.join(missing)}", path)
        t = _numeric(table, "t", path)
        data = np.stack(
            [np.stack([_numeric(table, f"{s}.{a}", path) for a in AXES], -1) for s in sensors], axis=1
        )
        meta_rate = meta.get("rate")
        meta = {k: v for k, v in meta.items() if k not in ("rate", "sensors")}
    else:
        cmap = FORMATS[format](wrist) if isinstance(format, str) else format
        need = [cmap.time, *(c for acc, gyr in cmap.sensors.values() for c in (*acc, *gyr))]
        missing = [c for c in need if c not in names]
        if missing:
            raise InputError(f"missing columns for format {cmap.name}: {', '.join(missing)}", path)
        t = _numeric(table, cmap.time, path) * _TIME_UNITS[cmap.time_unit]
        sensors = list(cmap.sensors)
        blocks = []
        for s, (acc_cols, gyro_cols) in cmap.sensors.items():
            axes = np.asarray(cmap.axes.get(s, np.eye(3)), dtype=np.float64)
            acc = np.stack([_numeric(table, c, path) for c in acc_cols], -1) * _ACC_UNITS[cmap.acc_unit]
            gyr = np.stack([_numeric(table, c, path) for c in gyro_cols], -1) * _GYRO_UNITS[cmap.gyro_unit]
            blocks.append(np.concatenate([acc @ axes.T, gyr @ axes.T], axis=-1))
        data = np.stack(blocks, axis=1)
        if cmap.label and cmap.label in names:
            labels = np.nan_to_num(_numeric(table, cmap.label, path), nan=-1).astype(np.int64)
        meta_rate = None
        identity = {"rotation": [1.0, 0.0, 0.0, 0.0]}  # the axis map already gives bone axes
        meta = {
            "format": cmap.name,
            "wrist": wrist,
            "source": str(path),
            "mounting": dict.fromkeys(sensors, identity),
        }
        t = t - t[0] if t.size else t
    return _validate(path, t, sensors, data, rate or meta_rate, meta, labels)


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
            gyro = np.linalg.norm(data[:, s, 3:], axis=-1)
            acc = np.linalg.norm(data[:, s, :3], axis=-1)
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
    repairs = []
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
    spike = (np.abs(data[..., 3:]) > LIMITS["gyro_spike_rad_s"]).any(axis=-1) | (
        np.abs(data[..., :3]) > LIMITS["acc_spike_m_s2"]
    ).any(axis=-1)
    if spike.any():
        data = data.copy()
        data[spike] = np.nan
        repairs.append(f"{int(spike.any(axis=1).sum())} samples with non-physical values treated as missing")
    # NaN runs: short ones interpolated, long ones are an error
    bad = ~np.all(np.isfinite(data), axis=(1, 2))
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
    return Recording(t, tuple(sensors), data[..., :3].copy(), data[..., 3:].copy(), rate, meta, labels)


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
    norm = np.linalg.norm(rec.gyro, axis=-1).max(axis=1)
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
