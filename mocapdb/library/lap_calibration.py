"""Calibrated lap probabilities of the style model: which strokes make a lap
(:func:`lap_ids`), a lap's vote (:func:`vote_laps`), Platt scaling of its raw probability
into the chance that its style is right (:class:`LapCalibration`) and the threshold below
which a model leaves a lap unanswered (:func:`unsure_threshold`). The out-of-fold fits
that feed them are :mod:`mocapdb.library.style`'s."""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = [
    "CALIBRATION_GROUPS",
    "CALIBRATION_PRIOR",
    "LAP_GAP_S",
    "UNSURE_TARGET",
    "LapCalibration",
    "lap_ids",
    "unsure_threshold",
    "vote_laps",
]

Array = NDArray[np.float64]


#: The laps a model's calibration learns from: consecutive strokes of one clip, one arm
#: and one label, none more than this apart (s, one stroke's end to the next's start). A
#: labelled lap's strokes follow one another; a turn, a rest or a change of style parts them.
LAP_GAP_S = 4.0
#: How many groups of swimmers the out-of-fold fits of the calibration leave out in turn.
CALIBRATION_GROUPS = 4
#: The weight of the calibration's pull towards the raw probability (a = 0, b = 1): as
#: much as one lap's evidence, so that a few laps cannot make it certain.
CALIBRATION_PRIOR = 1.0


def lap_ids(
    clips: np.ndarray, parts: np.ndarray, styles: np.ndarray, t0: Array, durations: Array
) -> np.ndarray:
    """A lap number per stroke (see :data:`LAP_GAP_S`), strokes in any order."""
    order = np.lexsort((t0, parts, clips))
    c, p, s = clips[order], parts[order], styles[order]
    start, end = t0[order], t0[order] + durations[order]
    new = np.ones(len(order), dtype=bool)
    new[1:] = (c[1:] != c[:-1]) | (p[1:] != p[:-1]) | (s[1:] != s[:-1]) | (start[1:] - end[:-1] > LAP_GAP_S)
    out = np.empty(len(order), dtype=np.int64)
    out[order] = np.cumsum(new) - 1
    return out


@dataclass(frozen=True)
class LapCalibration:
    """The probability that a lap's voted style is right, from its raw probability (the
    mean over its strokes of the trees' probability of that style): Platt scaling,
    ``1 / (1 + exp(-(a + b·logit(raw))))``, fitted on laps of the training swimmers that
    the trees classifying them had not learnt from (out of fold). ``a = 0, b = 1`` is
    the raw probability itself (a library of one swimmer has nothing to calibrate on)."""

    a: float = 0.0
    b: float = 1.0
    laps: int = 0  #: the out-of-fold laps it was fitted on
    wrong: int = 0  #: of them, those whose vote was wrong
    #: the lowest calibrated probability at which, on those laps, the laps answered were
    #: right at least :data:`UNSURE_TARGET` of the time (0: all of them were)
    unsure: float = 0.0

    def __call__(self, raw: ArrayLike) -> Array:
        """Calibrated probabilities of raw ones (any shape), in (0, 1)."""
        z = _logit(np.asarray(raw, dtype=np.float64))
        return 1.0 / (1.0 + np.exp(-(self.a + self.b * z)))

    @classmethod
    def fit(cls, raw: Array, right: np.ndarray) -> LapCalibration:
        """Platt's fit of ``right`` (bool per lap) on ``raw``, with his smoothed targets
        ((n₊ + 1)/(n₊ + 2) and 1/(n₋ + 2)) and a weak pull (:data:`CALIBRATION_PRIOR`)
        towards the raw probability itself, which keeps it finite when every lap is right."""
        # by hand: scikit-learn's LogisticRegression takes no soft targets, and
        # CalibratedClassifierCV refits the trees; two parameters, a few Newton steps
        raw, right = np.asarray(raw, dtype=np.float64), np.asarray(right, dtype=bool)
        n_pos, n_neg = int(right.sum()), int((~right).sum())
        if raw.size == 0:
            return cls()
        target = np.where(right, (n_pos + 1) / (n_pos + 2), 1 / (n_neg + 2))
        x = np.stack([np.ones_like(raw), _logit(raw)], axis=1)
        prior = np.array([0.0, 1.0])

        def loss(w: Array) -> float:
            z = x @ w
            # the cross-entropy of the targets, log(1 + e^z) written stably
            return float(
                np.sum(np.logaddexp(0.0, z) - target * z) + 0.5 * CALIBRATION_PRIOR * np.sum((w - prior) ** 2)
            )

        w = prior.copy()
        for _ in range(100):
            p = 1.0 / (1.0 + np.exp(-np.clip(x @ w, -500, 500)))
            grad = x.T @ (p - target) + CALIBRATION_PRIOR * (w - prior)
            hess = x.T @ (x * (p * (1 - p))[:, None]) + CALIBRATION_PRIOR * np.eye(2)
            step, t = np.linalg.solve(hess, grad), 1.0
            while loss(w - t * step) > loss(w) and t > 1e-6:  # halve until it descends
                t *= 0.5
            w -= t * step
            if np.abs(t * step).max() < 1e-10:
                break
        fitted = cls(float(w[0]), float(w[1]), int(raw.size), n_neg)
        return replace(fitted, unsure=unsure_threshold(fitted(raw), right))

    def to_array(self) -> Array:
        return np.array([self.a, self.b, self.laps, self.wrong, self.unsure], dtype=np.float64)

    @classmethod
    def from_array(cls, a: Array) -> LapCalibration:
        a = np.asarray(a, dtype=np.float64)
        if a.shape != (5,) or not np.all(np.isfinite(a)) or not 0 <= a[4] <= 1:
            raise ValueError("not a lap calibration")
        return cls(float(a[0]), float(a[1]), int(a[2]), int(a[3]), float(a[4]))


#: The share of answered laps a model's own unsure threshold aims at being right.
UNSURE_TARGET = 0.98


def unsure_threshold(probability: Array, right: np.ndarray, target: float = UNSURE_TARGET) -> float:
    """The lowest threshold on ``probability`` at which the laps at or above it are right
    at least ``target`` of the time (0 when all laps pass; 1, answering none, when no
    threshold does)."""
    p, ok = np.asarray(probability, dtype=np.float64), np.asarray(right, dtype=bool)
    if p.size == 0 or ok.mean() >= target:
        return 0.0
    order = np.argsort(-p, kind="stable")
    share = np.cumsum(ok[order]) / np.arange(1, p.size + 1)  # right among the k likeliest
    passing = np.flatnonzero(share >= target)
    if passing.size == 0:
        return 1.0
    k = passing.max()
    return float(p[order][k])


def _logit(p: Array) -> Array:
    p = np.clip(p, 1e-6, 1 - 1e-6)
    return np.log(p / (1 - p))


def vote_laps(p: Array, classes: np.ndarray, laps: np.ndarray) -> tuple[np.ndarray, np.ndarray, Array]:
    """Each lap's vote: (lap ids, voted class, raw probability of it: the mean of its
    strokes' probability) from per-stroke probabilities ``p`` (strokes, classes)."""
    ids, inverse = np.unique(laps, return_inverse=True)
    votes = np.zeros((ids.size, len(classes)))
    np.add.at(votes, (inverse, p.argmax(1)), 1.0)
    sums = np.zeros((ids.size, len(classes)))
    np.add.at(sums, inverse, p)
    k = votes.argmax(1)
    counts = np.bincount(inverse, minlength=ids.size)
    return ids, np.asarray(classes)[k], sums[np.arange(ids.size), k] / counts
