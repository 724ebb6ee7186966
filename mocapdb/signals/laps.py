"""Laps, turns and bouts of a swim from its arm sensors' activity, never from labels
(:func:`detect_laps`): what ``mocapdb analyse`` and a reconstruction report's laps read."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from ..core.body import PARTS, parts_of_kind
from ..core.errors import InputError
from ..io.recording import Recording
from ..io.spill import norms

__all__ = [
    "ACTIVE_RAD_S",
    "DEFAULT_THRESHOLDS",
    "MIN_LAP_S",
    "MIN_TURN_S",
    "REST_S",
    "THRESHOLD_GRID",
    "TURN_SHARE",
    "WINDOW_S",
    "LapThresholds",
    "activity",
    "choose_thresholds",
    "detect_laps",
    "lap_count_errors",
    "spans",
]


WINDOW_S = 1.5  #: activity is the arm gyro norm averaged over this window, s


ACTIVE_RAD_S = 1.0  #: activity above this may be swimming, rad/s


TURN_SHARE = 0.6  #: activity below this share of the recording's median swimming activity pauses


MIN_TURN_S = 1.0  #: a shorter pause is part of a stroke (a glide), s


# WINDOW_S, TURN_SHARE and MIN_TURN_S were chosen on the five swimmers of Brunner et al.
# (a grid of 144): chosen on four and scored on the fifth, lap counts are within one in
# 33 of 34 recordings and exact in 28 (README).
MIN_LAP_S = 8.0  #: the shortest lap, s (shorter active spans are not laps)


REST_S = 10.0  #: a pause between laps at least this long is a rest, shorter a turn, s


def spans(mask: NDArray[np.bool_]) -> list[tuple[int, int]]:
    """(start, stop) sample indices of each run of True in ``mask``."""
    padded = np.zeros(mask.size + 2, dtype=np.int8)  # a byte a sample, an hour at 333 Hz 1.2 MB
    padded[1:-1] = mask
    edges = np.diff(padded)
    return list(zip(np.flatnonzero(edges == 1).tolist(), np.flatnonzero(edges == -1).tolist(), strict=True))


#: Samples of activity worked out at a time (a block's wrist norms, then its level).
BLOCK = 1 << 18


@dataclass(frozen=True)
class LapThresholds:
    """The lap detector's thresholds that are chosen from data (:func:`choose_thresholds`;
    the defaults are :data:`WINDOW_S`, :data:`TURN_SHARE` and :data:`MIN_TURN_S`)."""

    window_s: float = WINDOW_S  #: activity's averaging window, s
    turn_share: float = TURN_SHARE  #: a pause is below this share of the median swimming activity
    min_turn_s: float = MIN_TURN_S  #: a shorter pause is a glide, s


#: The thresholds a lap detection uses unless given others.
DEFAULT_THRESHOLDS = LapThresholds()

#: The thresholds :func:`choose_thresholds` chooses among (the grid the defaults came from,
#: less the accelerometer weight they set to 0): 3 windows × 4 shares × 3 shortest turns.
THRESHOLD_GRID = tuple(
    LapThresholds(w, s, m) for w in (0.5, 1.0, 1.5) for s in (0.3, 0.4, 0.5, 0.6) for m in (0.3, 0.6, 1.0)
)


def activity(rec: Recording, wrists: list[str], window_s: float = WINDOW_S) -> NDArray[np.float64]:
    """The activity (N,) of ``rec``: the larger of the ``wrists``' gyro norms (rad/s),
    averaged over ``window_s`` centred on each sample: the window's sum over its whole
    length, samples beyond the recording's ends counting as zeros (``np.convolve`` in
    ``"same"`` mode; N values also when the recording is shorter than the window),
    worked out a block of :data:`BLOCK` samples and its window's margins at a time, the
    spilled gyro's pages released after each: an hour holds one array of N, not five."""
    n = rec.n_samples
    win = max(int(window_s * rec.rate), 1)
    kernel, half = np.ones(win) / win, (win - 1) // 2
    level = np.empty(n)
    for s in range(0, n, BLOCK):
        e = min(s + BLOCK, n)
        a0, a1 = max(0, s + half - win + 1), min(n, e + half)  # the samples outputs s..e read
        act = np.zeros(a1 - a0)
        for w in wrists:  # norms releases a spilled gyro's pages after
            np.maximum(act, norms(rec.sensor(w)[1][a0:a1]), out=act)
        level[s:e] = np.convolve(act, kernel, mode="full")[s + half - a0 : e + half - a0]
    return level


Laps = list[tuple[float, float]]


def detect_laps(
    rec: Recording, thresholds: LapThresholds = DEFAULT_THRESHOLDS
) -> tuple[Laps, Laps, list[list[int]]]:
    """(laps, turns, bouts) of a swim from its arm sensors' activity, never from labels:
    laps and turns as (t0, t1) s from the recording's start, bouts as lists of lap indices.

    Activity is the arm gyro norm (rad/s) averaged over ``thresholds.window_s``; it is
    active above :data:`ACTIVE_RAD_S` and above ``thresholds.turn_share`` of its median
    while active; a pause shorter than ``thresholds.min_turn_s`` belongs to the stroke
    around it (a glide); an active span of at least :data:`MIN_LAP_S` is a lap; a pause
    between two laps shorter than :data:`REST_S` is a turn, a longer one a rest; a bout is
    a run of laps joined by turns. A rest is not a lap and a turn is not a stroke."""
    return _laps_of(activity(rec, _wrists(rec), thresholds.window_s), rec, thresholds)


def _wrists(rec: Recording) -> list[str]:
    wrists = [PARTS[p].sensor for p in parts_of_kind("arm") if PARTS[p].sensor in rec.sensors]
    if not wrists:
        raise InputError("the recording has no wrist sensor: no laps to find")
    return wrists


def _laps_of(
    level: NDArray[np.float64], rec: Recording, th: LapThresholds
) -> tuple[Laps, Laps, list[list[int]]]:
    """:func:`detect_laps` from the recording's activity ``level`` (left as it is)."""
    moving = level[level > ACTIVE_RAD_S]
    floor = ACTIVE_RAD_S
    if moving.size:
        floor = max(ACTIVE_RAD_S, th.turn_share * float(np.median(moving, overwrite_input=True)))
    del moving
    active = level > floor
    for a, b in spans(~active):  # a dip within a stroke (a glide) is not a turn
        if 0 < a and b < active.size and (b - a) / rec.rate < th.min_turn_s:
            active[a:b] = True
    t0 = rec.t[0]
    laps = [
        (float(rec.t[a] - t0), float(rec.t[b - 1] - t0))
        for a, b in spans(active)
        if (b - a) / rec.rate >= MIN_LAP_S
    ]
    turns, bouts = [], []
    for i, lap in enumerate(laps):
        if i and lap[0] - laps[i - 1][1] < REST_S:
            turns.append((laps[i - 1][1], lap[0]))
            bouts[-1].append(i)
        else:
            bouts.append([i])
    return laps, turns, bouts


def lap_count_errors(
    recs: Sequence[Recording], truth: Sequence[int], grid: Sequence[LapThresholds] = THRESHOLD_GRID
) -> NDArray[np.int64]:
    """(recordings, grid) laps found by :func:`detect_laps` with each of ``grid``'s
    thresholds less the ``truth`` (laps labelled) of each recording."""
    out = np.zeros((len(recs), len(grid)), dtype=np.int64)
    for i, rec in enumerate(recs):
        levels = {w: activity(rec, _wrists(rec), w) for w in sorted({g.window_s for g in grid})}
        out[i] = [len(_laps_of(levels[g.window_s], rec, g)[0]) - truth[i] for g in grid]
    return out


def choose_thresholds(
    errors: NDArray[np.int64], grid: Sequence[LapThresholds] = THRESHOLD_GRID
) -> LapThresholds:
    """The thresholds of ``grid`` whose lap counts (``errors``: :func:`lap_count_errors` of
    some recordings) are within one lap of the labels on the most recordings, then exact on
    the most; ties go to the defaults, then to the later in ``grid``."""
    if errors.shape[0] == 0:
        return DEFAULT_THRESHOLDS
    near, exact = (np.abs(errors) <= 1).mean(axis=0), (errors == 0).mean(axis=0)
    default = np.array([g == DEFAULT_THRESHOLDS for g in grid])
    return grid[int(np.lexsort((default, exact, near))[-1])]
