"""Which wrist a one-watch recording's strokes look like: the classifier that tells a
library's strokes (as worn) from the same strokes as a watch on the other wrist reads them,
and the share of a recording's strokes above which ``analyse --side auto`` reads them as
the other wrist's, chosen from the library's own swimmers.

The threshold is chosen as the lap calibration is (:mod:`.lap_calibration`): the library's
swimmers dealt into :data:`~.lap_calibration.CALIBRATION_GROUPS` groups, each group's laps
read by a classifier fitted on the other groups, as worn (their share should be low) and
turned to the other wrist (high). Of the thresholds in :data:`THRESHOLD_GRID`, the one that
misreads fewest of those laps; among equals, the middle of the widest run of them (the
largest margin). A library of fewer than two swimmers keeps :data:`OTHER_WRIST_SHARE`.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from numpy.typing import NDArray

from ..core.cores import capped_threads
from .trees import TreeEnsemble

__all__ = [
    "OTHER_WRIST_SHARE",
    "THRESHOLD_GRID",
    "choose_wrist_threshold",
    "fit_wrist_check",
    "stored_threshold",
]

Array = NDArray[np.float64]

#: The threshold of a library too small to choose one (fewer than two swimmers): chosen by
#: hand on the first five shared swimmers (with four in a library, the watches as worn gave
#: at most 0.31 of their strokes as the other wrist's, their images at least 0.69).
OTHER_WRIST_SHARE = 0.65
#: The thresholds a library chooses among: above half (a recording is read as the other
#: wrist's only when most of its strokes look so), in steps of 0.01.
THRESHOLD_GRID = np.round(np.arange(0.50, 0.951, 0.01), 2)


def choose_wrist_threshold(as_worn: Array, turned: Array) -> float:
    """The share of strokes above which a recording is read as the other wrist's, from
    out-of-fold shares of laps as worn (``as_worn``: read as the other wrist's when above)
    and of the same laps turned to the other wrist (``turned``: misread when not above):
    the point of :data:`THRESHOLD_GRID` with the fewest misread laps, the middle of the
    widest run of such points (ties: the lower). No laps: :data:`OTHER_WRIST_SHARE`; a
    share that is not a finite number in [0, 1]: :class:`ValueError`."""
    a, b = np.asarray(as_worn, dtype=np.float64), np.asarray(turned, dtype=np.float64)
    if a.size == 0 and b.size == 0:
        return OTHER_WRIST_SHARE
    if not all(np.isfinite(x).all() and ((x >= 0) & (x <= 1)).all() for x in (a, b)):
        raise ValueError("lap shares must be finite shares in [0, 1]")
    grid = THRESHOLD_GRID
    errors = (a[None, :] > grid[:, None]).sum(1) + (b[None, :] <= grid[:, None]).sum(1)
    best = errors == errors.min()
    # runs of consecutive best points: (start, length); the widest, its middle
    edges = np.flatnonzero(np.diff(np.concatenate([[0], best.astype(np.int8), [0]])))
    starts, stops = edges[::2], edges[1::2]
    k = int(np.argmax(stops - starts))
    return float(grid[(starts[k] + stops[k] - 1) // 2])


def fit_wrist_check(
    features: Array,
    turned: Array,
    groups: np.ndarray,
    laps: np.ndarray,
    classifier: Callable[[int], object],
) -> tuple[TreeEnsemble, float]:
    """The wrist check of a library's strokes: (trees telling ``features`` (strokes,
    features: as worn) from ``turned`` (the same strokes as the other wrist reads them),
    the threshold :func:`choose_wrist_threshold` picks from each group's laps read by trees
    fitted on the other groups). ``groups`` and ``laps`` give each stroke's swimmer group
    (-1 for all: laps unknown, the default threshold) and lap; ``classifier(n)`` is an
    unfitted scikit-learn classifier for ``n`` training rows."""
    both = np.vstack([features, turned])
    label = np.repeat([0, 1], len(features))
    with capped_threads():
        trees = TreeEnsemble.from_sklearn(classifier(len(both)).fit(both, label))
        names = np.unique(groups[groups >= 0])
        if names.size < 2:
            return trees, OTHER_WRIST_SHARE
        worn, other = [], []
        for g in names:
            train = np.tile(groups != g, 2)
            fold = TreeEnsemble.from_sklearn(classifier(int(train.sum())).fit(both[train], label[train]))
            test = groups == g
            for x, out in ((features[test], worn), (turned[test], other)):
                read = fold.predict(x).astype(np.float64)
                _, inverse = np.unique(laps[test], return_inverse=True)
                out.append(np.bincount(inverse, weights=read) / np.bincount(inverse))
    return trees, choose_wrist_threshold(np.concatenate(worn), np.concatenate(other))


def stored_threshold(arrays, key: str) -> float:
    """The threshold of turn ``key`` a stored model's arrays (an ``np.load`` of it) hold
    (:data:`OTHER_WRIST_SHARE` when none is stored: a model stored before thresholds were
    chosen, whose other spec hash makes analyses refit it); a :class:`ValueError` when it
    is not one float share in [0.5, 1]."""
    name = f"wrist_threshold/{key}"
    if name not in arrays.files:
        return OTHER_WRIST_SHARE
    v = np.asarray(arrays[name])
    if v.dtype.kind != "f" or v.shape != () or not 0.5 <= float(v) <= 1.0:  # NaN fails too
        raise ValueError(f"{name} is not a share in [0.5, 1]")
    return float(v)
