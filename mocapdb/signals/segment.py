"""Stroke and kick segmentation of inertial signals (the seed's Figs. 6 and 7).

One code path for ground MoCap (simulated sensors) and underwater recordings.

* **Arms** (:func:`arm_boundaries`): the seed cuts "at the timing where the norm of the
  angular velocity becomes minimum after sinking of the arms, at which one arm is
  stretched out for a short while". Made robust: the stroke period is estimated by
  autocorrelation of the wrist gyro norm; the norm is low-passed (zero phase); each cycle's
  largest speed peak (the recovery and entry) is found with a minimum spacing; the
  boundary is the deepest minimum in the following 0.55 period (the glide after the arm
  sinks), refined on a lightly filtered norm. Segments run from one boundary to the next,
  so partial cycles at the ends are dropped.
* **Legs** (:func:`leg_boundaries`): the seed sets boundaries "at which the angular
  velocity changes from negative to positive", the start of the kick up, on the hinge
  axis (:data:`~mocapdb.core.skeleton.HINGE_AXIS`: right hip → left hip, so positive lifts the
  feet towards the back). Made robust: zero-phase low-pass, hysteresis (a crossing counts
  only as the start of a rise above +h, so wiggles about zero in a glide start nothing),
  minimum duration.

Supported strokes: crawl, backstroke, butterfly (arm boundaries within ±3 % of the period
for ≥ 95 % of synthetic cycles) and breaststroke, whose glide is long and flat, so its
arm boundary is found once per cycle but placed less precisely inside the glide (the
note with the benchmark figures says how much).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..core.filters import butter_lowpass, find_peaks, moving_average, next_fast_len, sosfiltfilt
from ..core.rotations import vec_norm
from ..core.skeleton import HINGE_AXIS

__all__ = [
    "Segment",
    "arm_boundaries",
    "boundary_accuracy",
    "estimate_period",
    "kick_up_starts",
    "leg_boundaries",
    "segments_from_boundaries",
]

Array = NDArray[np.float64]

#: Plausible arm-cycle periods, seconds (75 down to 12 cycles per minute).
ARM_PERIOD_RANGE = (0.8, 5.0)
#: Plausible kick periods of one leg, seconds.
KICK_PERIOD_RANGE = (0.2, 5.0)
#: Below these rates (rad/s) a limb is taken to be still and is not cut into cycles: the
#: 95th percentile of an arm's gyro norm, the 90th of a leg's hinge velocity (a kick
#: reaches several rad/s; a standing body's sway a few tenths).
STILL_ARM, STILL_LEG = 0.5, 0.5


@dataclass(frozen=True)
class Segment:
    """One stroke or kick cycle of a body part: samples ``start`` to ``stop`` (exclusive)
    of the signal it was cut from, times ``t0`` to ``t1`` (s), and a confidence in [0, 1].
    A ``partial`` segment is the part of a cycle that the recording cuts off: at its end,
    it starts at a boundary and its ``t1`` is where the cycle would end, past the
    recording; at its start (``ends``), it ends at a boundary and its ``t0`` is where the
    cycle began, before the recording."""

    part: str
    start: int
    stop: int
    t0: float
    t1: float
    confidence: float
    partial: bool = False
    ends: bool = False

    @property
    def anchor(self) -> int:
        """The sample at a boundary where the segment's pose is known from its match: its
        start, or its end for a partial cycle that ends at a boundary."""
        return self.stop if self.ends else self.start

    @property
    def duration(self) -> float:
        """Seconds from the start boundary to the end boundary."""
        return self.t1 - self.t0


def _lowpass(x: Array, cutoff: float, rate: float) -> Array:
    """Zero-phase 4th-order Butterworth low-pass (no-op when the cutoff is near Nyquist)."""
    if cutoff >= 0.45 * rate or x.size < 30:
        return x
    # even padding over a second keeps the ends from bending towards zero
    pad = min(x.shape[0] - 1, int(rate))
    return sosfiltfilt(butter_lowpass(4, cutoff, rate), x, pad)


def estimate_period(signal: ArrayLike, rate: float, period_range: tuple[float, float]) -> float:
    """Dominant period (s) of ``signal`` by autocorrelation, within ``period_range``.

    The first autocorrelation peak at least 0.8 × the highest in range wins, so a
    multiple of the period is not taken for the period. NaN if none is found.
    """
    x = np.asarray(signal, dtype=np.float64)
    x = x - x.mean()
    n = x.size
    # lags up to 3/4 of the signal: a recording of fewer than two cycles still has a period
    # (the unbiased autocorrelation below keeps long lags comparable)
    lo, hi = int(period_range[0] * rate), min(int(period_range[1] * rate), (3 * n) // 4)
    if hi <= lo + 2 or not np.any(x):
        return float("nan")
    size = next_fast_len(2 * n - 1)  # no wrap-around; a length the FFT is fast at
    f = np.fft.rfft(x, size)
    ac = np.fft.irfft(f * np.conj(f), size)[:n]
    ac /= ac[0]
    ac = ac / (1.0 - np.arange(n) / n)  # unbiased: longer lags average fewer products
    peaks = find_peaks(ac[: hi + 1])
    peaks = peaks[(peaks >= lo) & (peaks <= hi)]
    if peaks.size == 0:
        return float("nan")
    best = ac[peaks].max()
    if best < 0.2:
        return float("nan")
    first = peaks[np.argmax(ac[peaks] >= 0.8 * best)]
    # parabolic refinement of the peak lag
    if 0 < first < n - 1:
        a, b, c = ac[first - 1], ac[first], ac[first + 1]
        denom = a - 2 * b + c
        shift = 0.5 * (a - c) / denom if denom != 0 else 0.0
    else:
        shift = 0.0
    return float((first + shift) / rate)


def arm_boundaries(
    gyro: ArrayLike, rate: float, period: float | None = None
) -> tuple[NDArray[np.int64], float, Array]:
    """Sample indices of arm-cycle boundaries (glide minima) in a wrist gyro (N, 3).

    Returns (boundaries, period in s, filtered gyro norm). ``period`` skips estimation.
    """
    g = np.asarray(gyro, dtype=np.float64)
    norm = vec_norm(g)
    if norm.size == 0 or float(np.percentile(norm, 95)) < STILL_ARM:  # a still arm has no strokes
        return np.zeros(0, dtype=np.int64), float("nan"), norm
    if period is None:
        period = estimate_period(_lowpass(norm, 6.0, rate), rate, ARM_PERIOD_RANGE)
    if not np.isfinite(period):
        return np.zeros(0, dtype=np.int64), float("nan"), norm
    smooth = _lowpass(norm, max(2.0, 3.5 / period), rate)
    fine = _lowpass(norm, 25.0, rate)
    # the glide is the broadest slow stretch of the cycle: minima of a moving average over
    # 0.15 period, one per cycle, then the exact minimum of the finely filtered norm
    broad = moving_average(smooth, max(int(0.15 * period * rate), 1))
    span = float(np.ptp(broad)) if broad.size else 0.0
    minima = find_peaks(-broad, distance=max(int(0.7 * period * rate), 1), prominence=0.1 * span)
    refine = max(int(0.1 * period * rate), 1)
    found = []
    for m in minima:
        lo, hi = max(m - refine, 0), min(m + refine + 1, fine.size)
        if lo == 0 or hi == fine.size:  # a glide cut off by the ends of the recording
            continue
        found.append(lo + int(np.argmin(fine[lo:hi])))
    b = np.unique(np.asarray(found, dtype=np.int64))
    if b.size > 1:  # enforce a minimum spacing, keeping the deeper of two close minima
        keep = [b[0]]
        for x in b[1:]:
            if x - keep[-1] < 0.6 * period * rate:
                if fine[x] < fine[keep[-1]]:
                    keep[-1] = x
            else:
                keep.append(x)
        b = np.asarray(keep, dtype=np.int64)
    return b, float(period), smooth


def hinge_velocity(gyro: ArrayLike, axis: ArrayLike | None = None) -> Array:
    """Angular velocity (N,) about the hinge ``axis`` (sensor frame, default
    :data:`HINGE_AXIS`, right for the default mounting) of an ankle gyro (N, 3), rad/s."""
    a = HINGE_AXIS if axis is None else np.asarray(axis, dtype=np.float64)
    a = a / np.linalg.norm(a)
    return np.asarray(gyro, dtype=np.float64) @ a


def kick_up_starts(velocity: ArrayLike, threshold: float, min_gap: int) -> NDArray[np.int64]:
    """Indices where a hinge velocity turns from − to + at the start of a kick up.

    A kick up is a rise above ``threshold``; its start is the last − → + zero crossing
    before that rise. Starts closer than ``min_gap`` samples keep the first. Small
    wiggles about zero that never reach ``threshold`` start nothing.
    """
    v = np.asarray(velocity, dtype=np.float64)
    rises = np.flatnonzero((v[:-1] <= threshold) & (v[1:] > threshold)) + 1
    zeros = np.flatnonzero((v[:-1] < 0) & (v[1:] >= 0)) + 1
    found: list[int] = []
    for r in rises:
        k = np.searchsorted(zeros, r, side="right") - 1
        if k < 0:
            continue
        z = int(zeros[k])
        if found and (z <= found[-1] or z - found[-1] < min_gap):
            continue
        found.append(z)
    return np.asarray(found, dtype=np.int64)


def leg_boundaries(
    gyro: ArrayLike,
    rate: float,
    axis: ArrayLike | None = None,
    hysteresis: float = 0.25,
    period: float | None = None,
) -> tuple[NDArray[np.int64], float, Array]:
    """Sample indices where the hinge velocity crosses from − to + (start of the kick up).

    The velocity is low-passed (zero phase); a crossing counts when the velocity then
    rises above ``hysteresis`` × its 90th-percentile magnitude (:func:`kick_up_starts`),
    and boundaries are at least 0.5 period apart. Returns (boundaries, period, velocity).
    """
    w = hinge_velocity(gyro, axis)
    if w.size == 0 or float(np.percentile(np.abs(w), 90)) < STILL_LEG:  # still legs do not kick
        return np.zeros(0, dtype=np.int64), float("nan"), w
    if period is None:
        period = estimate_period(_lowpass(w, 8.0, rate), rate, KICK_PERIOD_RANGE)
    if not np.isfinite(period):
        return np.zeros(0, dtype=np.int64), float("nan"), w
    v = _lowpass(w, max(6.0, 8.0 / period), rate)
    h = hysteresis * float(np.percentile(np.abs(v), 90))
    return kick_up_starts(v, h, int(0.5 * period * rate)), float(period), v


def segments_from_boundaries(
    part: str, boundaries: ArrayLike, t: ArrayLike, period: float, signal: ArrayLike | None = None
) -> list[Segment]:
    """Segments between consecutive boundaries, with a confidence from how close each
    duration is to the period (and, given the filtered ``signal``, how clear its
    boundaries are)."""
    b = np.asarray(boundaries, dtype=np.int64)
    t = np.asarray(t, dtype=np.float64)
    if b.size < 2:
        return []
    a, z = b[:-1], b[1:]
    dur = t[z] - t[a]
    conf = np.exp(-((((dur / period) - 1.0) / 0.2) ** 2)) if np.isfinite(period) else np.zeros(a.size)
    if signal is not None:
        s = np.asarray(signal, dtype=np.float64)
        span = float(np.percentile(s, 95) - np.percentile(s, 5)) or 1.0
        clarity = (_percentile_of_runs(s[b[0] : b[-1]], z - a, 90) - 0.5 * (s[a] + s[z])) / span
        conf = conf * np.clip(clarity, 0.0, 1.0)
    return [
        Segment(part, int(i), int(j), float(t[i]), float(t[j]), round(float(c), 4))
        for i, j, c in zip(a, z, conf, strict=True)
    ]


def _percentile_of_runs(x: Array, lengths: NDArray[np.int64], q: float) -> Array:
    """The ``q``-th percentile (numpy's linear method) of each of the consecutive runs of
    ``x`` of ``lengths`` (each ≥ 1), in one sort."""
    run = np.repeat(np.arange(lengths.size), lengths)
    ranked = x[np.lexsort((x, run))]  # each run's values in order, runs in order
    first = np.concatenate([[0], np.cumsum(lengths)[:-1]])
    pos = q / 100 * (lengths - 1)
    lo = np.floor(pos).astype(np.int64)
    frac = pos - lo
    below, above = ranked[first + lo], ranked[first + np.minimum(lo + 1, lengths - 1)]
    step = above - below
    return np.where(frac >= 0.5, above - step * (1 - frac), below + step * frac)


def boundary_accuracy(found: ArrayLike, truth: ArrayLike, period: float, tol: float = 0.03) -> dict:
    """Precision and recall of ``found`` boundary times against ``truth`` (s): a match is
    within ``tol`` × ``period``, each truth matched at most once."""
    f = np.sort(np.asarray(found, dtype=np.float64))
    tr = np.sort(np.asarray(truth, dtype=np.float64))
    # only judge the span both cover, so truncated ends are not counted as misses
    if f.size == 0 or tr.size == 0:
        return {"precision": 0.0, "recall": 0.0, "found": int(f.size), "truth": int(tr.size), "errors": []}
    lo, hi = max(f[0], tr[0]) - 0.5 * period, min(f[-1], tr[-1]) + 0.5 * period
    f = f[(f >= lo) & (f <= hi)]
    tr = tr[(tr >= lo) & (tr <= hi)]
    used = np.zeros(f.size, dtype=bool)
    errors = []
    hits = 0
    for x in tr:
        d = np.abs(f - x)
        d[used] = np.inf
        k = int(np.argmin(d)) if d.size else -1
        if k >= 0 and d[k] <= tol * period:
            used[k] = True
            hits += 1
        if k >= 0:
            errors.append(float((f[k] - x) / period))
    return {
        "precision": hits / max(f.size, 1),
        "recall": hits / max(tr.size, 1),
        "found": int(f.size),
        "truth": int(tr.size),
        "errors": errors,
    }
