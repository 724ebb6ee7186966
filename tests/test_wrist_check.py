"""The wrist check's threshold: chosen on a library's own swimmers, out of fold, to misread
the fewest laps with the widest margin (:mod:`mocapdb.library.wrist_check`)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from mocapdb.library.style import _classifier
from mocapdb.library.wrist_check import (
    OTHER_WRIST_SHARE,
    THRESHOLD_GRID,
    choose_wrist_threshold,
    fit_wrist_check,
)


def _misread(t: float, worn: np.ndarray, turned: np.ndarray) -> int:
    return int((worn > t).sum() + (turned <= t).sum())


def test_separated_laps_give_the_middle_of_the_gap_and_overlapping_ones_the_widest_run():
    # every lap as worn at most 0.3, every turned one at least 0.8: 0.50 … 0.79 misread
    # none; the middle of those 30 points
    assert choose_wrist_threshold(np.array([0.0, 0.1, 0.3]), np.array([0.8, 0.95, 1.0])) == 0.64
    # one lap as worn at 0.7, one turned at 0.6: below 0.6 and from 0.7 to 0.89 one lap
    # is misread (the best); the wider run (0.70 … 0.89) wins, its middle
    assert choose_wrist_threshold(np.array([0.2, 0.7]), np.array([0.9, 0.6])) == 0.79
    assert choose_wrist_threshold(np.empty(0), np.empty(0)) == OTHER_WRIST_SHARE
    for bad in ([np.nan], [1.5], [-0.1]):  # no share: refused, not counted as right
        with pytest.raises(ValueError, match="finite shares"):
            choose_wrist_threshold(np.array(bad), np.array([0.9]))


@settings(max_examples=60, deadline=None)
@given(
    worn=st.lists(st.floats(0, 1), max_size=30),
    turned=st.lists(st.floats(0, 1), max_size=30),
)
def test_the_chosen_threshold_misreads_no_more_laps_than_any_other(worn, turned):
    w, t = np.array(worn), np.array(turned)
    chosen = choose_wrist_threshold(w, t)
    if w.size + t.size == 0:
        assert chosen == OTHER_WRIST_SHARE
        return
    assert chosen in THRESHOLD_GRID
    assert _misread(chosen, w, t) == min(_misread(g, w, t) for g in THRESHOLD_GRID)


def test_a_check_learnt_from_grouped_swimmers_tells_the_wrists_apart_and_chooses_its_threshold():
    rng = np.random.default_rng(3)
    n = 240
    worn = rng.normal(0.0, 1.0, (n, 4))
    turned = worn.copy()
    turned[:, 0] += 4.0  # the other wrist reads one feature far off
    groups = np.repeat(np.arange(4), n // 4)
    laps = np.arange(n) // 10
    trees, threshold = fit_wrist_check(worn, turned, groups, laps, _classifier)
    assert np.mean(trees.predict(worn)) < 0.05 and np.mean(trees.predict(turned)) > 0.95
    # out of fold the laps separate: the threshold is the middle of a wide gap
    assert 0.6 <= threshold <= 0.8
    # laps not known (-1) or one group only: no out-of-fold laps, the default
    assert fit_wrist_check(worn, turned, np.full(n, -1), laps, _classifier)[1] == OTHER_WRIST_SHARE
    assert fit_wrist_check(worn, turned, np.zeros(n, dtype=int), laps, _classifier)[1] == OTHER_WRIST_SHARE
