"""Laps, turns and bouts of a swim from its arm sensors' activity, never from labels
(:func:`detect_laps`): what ``mocapdb analyse`` and a reconstruction report's laps read."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from ..core.body import PARTS, parts_of_kind
from ..core.errors import InputError
from ..io.recording import Recording
from ..io.spill import norms

__all__ = [
    "ACTIVE_RAD_S",
    "MIN_LAP_S",
    "MIN_TURN_S",
    "REST_S",
    "TURN_SHARE",
    "WINDOW_S",
    "detect_laps",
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
    edges = np.diff(np.concatenate([[0], mask.astype(np.int8), [0]]))
    return list(zip(np.flatnonzero(edges == 1).tolist(), np.flatnonzero(edges == -1).tolist(), strict=True))


Laps = list[tuple[float, float]]


def detect_laps(rec: Recording) -> tuple[Laps, Laps, list[list[int]]]:
    """(laps, turns, bouts) of a swim from its arm sensors' activity, never from labels:
    laps and turns as (t0, t1) s from the recording's start, bouts as lists of lap indices.

    Activity is the arm gyro norm (rad/s) averaged over :data:`WINDOW_S`; it is active
    above :data:`ACTIVE_RAD_S` and above :data:`TURN_SHARE` of its median while active; a
    pause shorter than :data:`MIN_TURN_S` belongs to the stroke around it (a glide); an
    active span of at least :data:`MIN_LAP_S` is a lap; a pause between two laps shorter
    than :data:`REST_S` is a turn, a longer one a rest; a bout is a run of laps joined by
    turns. A rest is not a lap and a turn is not a stroke."""
    wrists = [PARTS[p].sensor for p in parts_of_kind("arm") if PARTS[p].sensor in rec.sensors]
    if not wrists:
        raise InputError("the recording has no wrist sensor: no laps to find")
    act = norms(rec.sensor(wrists[0])[1])
    for s in wrists[1:]:  # the larger of the wrists', a wrist at a time
        np.maximum(act, norms(rec.sensor(s)[1]), out=act)
    win = max(int(WINDOW_S * rec.rate), 1)
    level = np.convolve(act, np.ones(win) / win, mode="same")
    moving = level[level > ACTIVE_RAD_S]
    floor = max(ACTIVE_RAD_S, TURN_SHARE * float(np.median(moving))) if moving.size else ACTIVE_RAD_S
    active = level > floor
    for a, b in spans(~active):  # a dip within a stroke (a glide) is not a turn
        if 0 < a and b < active.size and (b - a) / rec.rate < MIN_TURN_S:
            active[a:b] = True
    t = rec.t - rec.t[0]
    laps = [(float(t[a]), float(t[b - 1])) for a, b in spans(active) if (b - a) / rec.rate >= MIN_LAP_S]
    turns, bouts = [], []
    for i, lap in enumerate(laps):
        if i and lap[0] - laps[i - 1][1] < REST_S:
            turns.append((laps[i - 1][1], lap[0]))
            bouts[-1].append(i)
        else:
            bouts.append([i])
    return laps, turns, bouts
