"""Whole sessions in windows: a recording longer than 1.5 :data:`WINDOW` s is segmented,
matched and reconstructed a window at a time, so memory follows a window, not the
session, and each window's tempo and range are its own (a training session changes pace
and stroke; one period for an hour would fit none of it).

* :func:`segment_windows`: where the recording is cut and matched, every ``window`` s;
  each window's own cycles are those that start in it, continuing from where the last
  window's last cycle ended (:func:`own_segments`), and the windows' cuts are joined
  (:func:`join_cuts`) into one :class:`~mocapdb.signals.parts.PartSegments` a part;
* :func:`plan_windows`: where it is reconstructed, from those cycles: the seams on arm
  stroke boundaries, each window with every sample its cycles need.

Every window also reads a few seconds either side (:data:`SEGMENT_LEAD`, :data:`LEAD`,
:data:`TAIL`: filters settle over them; no output comes from them). A recording up to
1.5 windows long is one window: exactly what the whole-recording pipeline gives.
"""

from __future__ import annotations

import itertools
from collections import Counter
from dataclasses import dataclass, replace

import numpy as np

from ..core.body import PARTS
from ..core.errors import InputError
from ..io.recording import Recording
from ..io.spill import rows_of
from ..signals.parts import PartSegments, Rhythm
from ..signals.segment import Segment
from . import tilt as T
from .match import Match

__all__ = [
    "LEAD",
    "SEGMENT_LEAD",
    "TAIL",
    "WINDOW",
    "Window",
    "check_window",
    "join_cuts",
    "own_segments",
    "plan_windows",
    "segment_windows",
    "shifted_cut",
    "window_cut",
    "window_recording",
]

Array = np.ndarray

#: Seconds of recording a window holds: a longer recording is cut into windows of about
#: this length (one up to 1.5 windows long is one window).
WINDOW = 60.0

#: Seconds a reconstruction window also reads before its own samples: the trunk's filter
#: settles over them (to within 0.05° of the whole recording's, measured).
LEAD = 10.0

#: Seconds it reads after them (beyond every sample its cycles span): the trunk's yaw
#: average reaches 2 s ahead (``trunk_yaw="gyro"``); the filter itself only looks back.
TAIL = 2.0

#: Seconds a segmentation window also reads either side: its low-pass filters settle
#: within a second, and a cycle that starts near its end is found whole.
SEGMENT_LEAD = 5.0


def check_window(window: float) -> float:
    """``window`` (s) if it is a window length: 0 (whole) or at least 2 :data:`LEAD`."""
    w = float(window)
    if not (w == 0 or (np.isfinite(w) and w >= 2 * LEAD)):
        raise InputError(f"window must be 0 (whole) or at least {2 * LEAD:g} s, got {window!r}")
    return w


@dataclass(frozen=True)
class Window:
    """Recording samples ``[a, b)`` read to give the output of samples ``[core_a, core_b)``."""

    a: int
    core_a: int
    core_b: int
    b: int


def _one(rec: Recording, window: float) -> list[Window] | None:
    """The one window of a recording no longer than 1.5 ``window`` s (0: any), else None."""
    n, step = rec.n_samples, int(round(window * rec.rate))
    return [Window(0, 0, n, n)] if window <= 0 or n <= 1.5 * step else None


def segment_windows(rec: Recording, window: float = WINDOW) -> list[Window]:
    """The windows ``rec`` is segmented and matched in: every ``window`` s (the last
    takes a remainder under half a window), each with :data:`SEGMENT_LEAD` s either side."""
    one = _one(rec, window)
    if one is not None:
        return one
    n, step, lead = rec.n_samples, int(round(window * rec.rate)), int(round(SEGMENT_LEAD * rec.rate))
    edges = [*range(0, n - step // 2, step), n]
    return [Window(max(a - lead, 0), a, b, min(b + lead, n)) for a, b in itertools.pairwise(edges)]


def own_segments(
    cut: PartSegments, w: Window, rate: float, after: int | None, last: bool
) -> tuple[Segment, ...]:
    """The cycles of ``cut`` (cut from window ``w``'s samples, at ``rate`` Hz) that are the
    window's own: those that start in its core, or, after a window whose last cycle ended
    at sample ``after``, from there on (within 0.3 period: the same boundary found again);
    all to the recording's end in the ``last`` window."""
    tol = 0.3 * cut.period * rate if np.isfinite(cut.period) else 0.0
    first = w.core_a if after is None else after
    return tuple(
        s for s in cut.segments if s.start + w.a >= first - tol and (last or s.start + w.a < w.core_b)
    )


def _shift(seg: Segment, by: int) -> Segment:
    return replace(seg, start=seg.start + by, stop=seg.stop + by)


def shifted_cut(
    cut: PartSegments, rows: list[list[Match]], by: int
) -> tuple[PartSegments, list[list[Match]]]:
    """``cut`` and its ``rows`` of matches ``by`` samples on (a window's into the recording's)."""
    if by == 0:
        return cut, rows
    segs = tuple(_shift(s, by) for s in cut.segments)
    # a match's query is its row's segment: the shifted one is shared, not copied
    same = {id(s): t for s, t in zip(cut.segments, segs, strict=True)}
    moved = [[replace(m, query=same.get(id(m.query)) or _shift(m.query, by)) for m in row] for row in rows]
    return replace(cut, segments=segs, boundaries=cut.boundaries + by), moved


def join_cuts(pieces: list[tuple[PartSegments, list[list[Match]]]]) -> tuple[PartSegments, list[list[Match]]]:
    """The windows' cuts of one part (in the recording's samples, in order) as one: their
    cycles and matches one after another, the median of their periods, their rhythm
    joined (:func:`join_rhythms`)."""
    if len(pieces) == 1:
        return pieces[0]
    cuts = [c for c, _ in pieces]
    periods = np.array([c.period for c in cuts if np.isfinite(c.period)])
    joined = replace(
        cuts[0],
        segments=tuple(s for c in cuts for s in c.segments),
        period=float(np.median(periods)) if periods.size else float("nan"),
        boundaries=np.concatenate([c.boundaries for c in cuts]),
        rhythm=join_rhythms([c.rhythm for c in cuts if c.rhythm is not None]),
    )
    return joined, [row for _, rows in pieces for row in rows]


def join_rhythms(rhythms: list[Rhythm]) -> Rhythm | None:
    """One rhythm of a part from its windows': the medians of their figures; no reason
    when at least half the windows have none, else the most common reason."""
    if not rhythms:
        return None

    def median(xs: list[float]) -> float:
        x = np.array(xs, dtype=np.float64)
        x = x[np.isfinite(x)]
        return float(np.median(x)) if x.size else float("nan")

    reasons = [r.reason for r in rhythms if r.reason is not None]
    reason = None
    if 2 * len(reasons) > len(rhythms):
        common = Counter(r.split(" (")[0] for r in reasons).most_common(1)[0][0]
        reason = f"in {len(reasons)} of {len(rhythms)} windows: " + next(
            r for r in reasons if r.startswith(common)
        )
    return Rhythm(
        round(median([r.snr for r in rhythms]), 2),
        round(median([r.periodicity for r in rhythms]), 3),
        reason,
        round(median([r.swing_deg for r in rhythms]), 2),
    )


def _owner_of(starts: Array, sample: int) -> int:
    """The segment (index into ``starts``, increasing) that owns ``sample``: the last to
    start at or before it (the first from the recording's start; :func:`~.reconstruct.stitch`)."""
    return int(np.searchsorted(starts[1:], sample, side="right"))


def _window_segments(cut: PartSegments, w: Window) -> tuple[int, int]:
    """The segments ``[lo, hi)`` of ``cut`` a window must rebuild for its own samples: their
    owners, and the one before the first (whose track fades into it)."""
    return max(_owner_of(cut.starts, w.core_a) - 1, 0), _owner_of(cut.starts, w.core_b - 1) + 1


def plan_windows(rec: Recording, cuts: dict[str, PartSegments], window: float = WINDOW) -> list[Window]:
    """The windows ``rec`` is reconstructed in: one for a recording up to 1.5 ``window``
    seconds long; else cut about every ``window`` s, each cut moved to the nearest arm
    stroke boundary within a quarter window. Each window reads :data:`LEAD` seconds before
    its own samples and :data:`TAIL` after, and every sample its segments span (at least a
    second before the first), and starts on a correction block of the trunk filter
    (:func:`~.tilt.correction_block`).
    """
    one = _one(rec, window)
    if one is not None:
        return one
    n, step = rec.n_samples, int(round(window * rec.rate))
    arms = [[s.start for s in c.segments] for p, c in cuts.items() if PARTS[p].kind == "arm"]
    boundaries = np.unique(np.concatenate(arms or [[]])).astype(np.int64)
    cuts_at: list[int] = []
    for c in range(step, n - step // 2, step):
        near = boundaries[np.abs(boundaries - c) <= step // 4] if boundaries.size else boundaries
        c = int(near[np.argmin(np.abs(near - c))]) if near.size else c
        if c > (cuts_at[-1] if cuts_at else 0) and c < n:
            cuts_at.append(c)
    edges = [0, *cuts_at, n]
    lead, tail, second = (int(round(x * rec.rate)) for x in (LEAD, TAIL, 1.0))
    block = T.correction_block(rec.rate)
    windows = []
    for ca, cb in itertools.pairwise(edges):
        a, b = ca - lead, cb + tail
        for cut in cuts.values():
            if cut.segments:
                lo, hi = _window_segments(cut, Window(ca, ca, cb, cb))
                a = min(a, cut.segments[lo].start - second)
                b = max(b, *(s.stop for s in cut.segments[lo:hi]))
        a = max(a, 0) // block * block  # the trunk filter's correction blocks as the whole's
        windows.append(Window(a, ca, cb, min(b, n)))
    return windows


def window_cut(
    cut: PartSegments, rows: list[list[Match]], w: Window
) -> tuple[PartSegments, list[list[Match]], int]:
    """A part's segments and matches that window ``w`` rebuilds, in the window's samples,
    and the index of the first among the recording's."""
    lo, hi = _window_segments(cut, w)
    part, moved = shifted_cut(
        replace(cut, segments=cut.segments[lo:hi], boundaries=cut.boundaries[:0]), rows[lo:hi], -w.a
    )
    return part, moved, lo


def window_recording(rec: Recording, w: Window) -> Recording:
    """Samples ``[w.a, w.b)`` of ``rec``: views, or of a spilled recording copies made a
    channel at a time (:func:`~mocapdb.io.spill.rows_of`)."""
    if (w.a, w.b) == (0, rec.n_samples):
        return rec
    rows = slice(w.a, w.b)
    return Recording(
        rec.t[rows], rec.sensors, rows_of(rec.acc, rows), rows_of(rec.gyro, rows), rec.rate, rec.meta
    )
