"""Plausibility checks and repairs of a recording's samples: what no human swim gives is
refused naming the column and the likely cause (wrong units, a glitch, a gap); what can be
repaired (duplicated timestamps, short NaN runs, small gaps, single spikes) is, and said."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from ..core.errors import InputError
from ..core.skeleton import GRAVITY
from . import spill
from .recording import Recording

Array = NDArray[np.float64]

__all__ = ["LIMITS", "check_mounting", "validate_recording"]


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
            gyro = spill.norms(data[:, s, 3:])
            acc = spill.norms(data[:, s, :3])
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


def check_mounting(path, meta: dict, sensors) -> None:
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


def validate_recording(path, t, sensors, data, rate, meta, labels) -> Recording:
    """A :class:`~.recording.Recording` of samples read from ``path``: times ``t`` (s),
    ``data`` (N, sensors, 6: acc m/s² then gyro rad/s), the stated ``rate`` (Hz, or None),
    ``meta`` and per-sample ``labels``, checked and repaired (see the module doc); what
    was repaired is listed in ``meta["repairs"]``."""
    repairs = list(meta.get("repairs", []))
    check_mounting(path, meta, sensors)
    t, data, labels = _checked_times(path, t, data, labels, repairs)
    rate = _checked_rate(path, t, rate)
    _check_span(path, t)
    _check_plausible(path, t, sensors, data)
    data = _repaired_samples(path, t, data, rate, repairs)
    t, data, labels = _uniform(t, data, labels, rate, repairs)
    repairs += _saturation_notes(sensors, data)
    meta = {**meta, "repairs": repairs}
    # acc and gyro are views of the one read buffer (read-only): no second copy of the samples
    return Recording(t, tuple(sensors), data[..., :3], data[..., 3:], rate, meta, labels)


def _blocks(n: int, size: int = 1 << 16) -> list[slice]:
    """Rows ``[0, n)`` a block at a time (a pass over a long recording makes no
    recording-sized temporaries)."""
    return [slice(a, a + size) for a in range(0, n, size)]


def _checked_times(path, t, data, labels, repairs: list[str]):
    """Times that are finite, at least two, never going backwards, within the limits;
    duplicated instants dropped (said in ``repairs``)."""
    if t.size < 2:
        raise InputError("a recording needs at least two samples", path)
    if not np.all(np.isfinite(t)):
        raise InputError("timestamps 't' hold NaN or infinite values", path)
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
        t, data = t[keep], _rows(data, np.flatnonzero(keep))
        labels = labels[keep] if labels is not None else None
        repairs.append(f"dropped {dup.size} samples with duplicated timestamps")
    return t, data, labels


def _rows(data, rows):
    """``data[rows]`` (N, sensors, 6), spilled again if ``data`` is (:mod:`.spill`)."""
    if not spill.is_spilled(data):
        return data[rows]
    out = spill.channels(rows.size, data.shape[1]).transpose(2, 0, 1)
    for s in range(data.shape[1]):
        for k in range(data.shape[2]):
            out[:, s, k] = data[rows, s, k]
            spill.release(data, out)
    return out


def _checked_rate(path, t, rate) -> float:
    """The sampling rate (Hz): the stated one if the timestamps agree within 5 %, else the
    timestamps'; refused outside the limits, with a hint when the times look like ms or µs."""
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
    return rate


def _check_span(path, t) -> None:
    """No gap longer than the limit (two recordings), no span longer than the limit."""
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


def _repaired_samples(path, t, data, rate: float, repairs: list[str]):
    """Single non-physical samples treated as missing, and runs of missing samples
    interpolated when short (at most 0.1 s, not at an end), else refused."""
    spike = np.zeros(data.shape[:2], dtype=bool)
    for s in range(data.shape[1]):  # a sensor and a block at a time: no recording-sized temporaries
        for b in _blocks(t.size):
            spike[b, s] = (np.abs(data[b, s, 3:]) > LIMITS["gyro_spike_rad_s"]).any(axis=-1) | (
                np.abs(data[b, s, :3]) > LIMITS["acc_spike_m_s2"]
            ).any(axis=-1)
        spill.release(data)
    if spike.any():
        if not spill.is_spilled(data):  # a spilled buffer is the reader's own: repaired in place
            data = data.copy()
        data[spike] = np.nan
        spill.release(data)
        repairs.append(f"{int(spike.any(axis=1).sum())} samples with non-physical values treated as missing")
    bad = np.zeros(t.size, dtype=bool)
    for s in range(data.shape[1]):
        for b in _blocks(t.size):
            bad[b] |= ~np.all(np.isfinite(data[b, s]), axis=1)
        spill.release(data)
    if not bad.any():
        return data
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
            spill.release(data)
    repairs.append(f"interpolated {int(bad.sum())} samples with NaN in {starts.size} runs")
    return data


def _uniform(t, data, labels, rate: float, repairs: list[str]):
    """The samples on a uniform time base at ``rate``: gaps resampled across (linearly;
    labels held from the sample before)."""
    step = 1.0 / rate
    gaps = np.flatnonzero(np.diff(t) > 1.5 * step)
    if not gaps.size:
        return t, data, labels
    longest = float(np.diff(t)[gaps].max())
    grid = t[0] + np.arange(int(np.floor((t[-1] - t[0]) * rate + 1e-6)) + 1) * step
    if spill.is_spilled(data):  # channel by channel onto a new spill
        out = spill.channels(grid.size, data.shape[1]).transpose(2, 0, 1)
        for s in range(data.shape[1]):
            for k in range(data.shape[2]):
                out[:, s, k] = np.interp(grid, t, data[:, s, k])
                spill.release(data, out)
        data = out
    else:
        flat = data.reshape(t.size, -1)
        data = np.stack([np.interp(grid, t, flat[:, c]) for c in range(flat.shape[1])], axis=1).reshape(
            grid.size, *data.shape[1:]
        )
    if labels is not None:
        labels = labels[np.clip(np.searchsorted(t, grid, side="right") - 1, 0, t.size - 1)]
    repairs.append(f"resampled across {gaps.size} gaps onto {rate:g} Hz (longest gap {longest:.3f} s)")
    return grid, data, labels


def _saturation_notes(sensors, data) -> list[str]:
    """One note per sensor whose gyro is pinned at its largest magnitude in more than 0.1 %
    of samples (spans of three or more)."""
    notes = []
    for s, name in enumerate(sensors):
        blocks = _blocks(data.shape[0])
        top = np.max([np.abs(data[b, s, 3:]).max(axis=0) for b in blocks], axis=0)
        pinned = np.concatenate(
            [np.any((np.abs(data[b, s, 3:]) >= 0.999 * top) & (top > 0), axis=1) for b in blocks]
        )
        spill.release(data)
        run = np.convolve(pinned, np.ones(3), mode="same") >= 3
        if run.mean() > 0.001:
            notes.append(
                f"{name}: gyro saturated (pinned at its maximum) in {100 * run.mean():.1f}% of samples"
            )
    return notes
