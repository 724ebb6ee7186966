"""How unlike a library's strokes a lap is: the distance of each stroke to its
:data:`NEIGHBOURS`-th nearest training stroke, and a lap's *typicality*, the share of
laps of as many strokes, of swimmers the model had not learnt from, whose strokes lay at
least as far (by the median).

A style and a rate should not be given with confidence for a recording unlike anything
in the library (another device, another sport, a synthetic swimmer, a watch worn upside
down): the classifier always answers, and its probabilities say how the library's own
styles compare, not whether the strokes resemble any of them. So each stroke's features
(:func:`~mocapdb.signals.style.strokes_features`) are robustly standardised (median,
scaled median absolute deviation, clipped at ±:data:`CLIP`), projected on the training
strokes' first :data:`AXES` principal axes, whitened, and measured against the training
strokes there. The reference strokes come out of fold, as the lap calibration's laps do
(:mod:`.lap_calibration`): the swimmers in groups, each group's strokes measured against
a model of the others, so the typicality says how a lap compares with laps of swimmers
*new to the library*. A median over few strokes spreads wider than one over many, so a
lap of n strokes is compared with the reference laps cut in pieces of n strokes (n at
most :data:`MAX_PIECE`: a longer lap is compared with pieces of that many, which only
makes it look more typical). Below :data:`UNLIKE_TYPICALITY` a lap is called unlike
(given :data:`MIN_REFERENCE_LAPS` pieces to tell a 1 % tail by).

Written with numpy, not scikit-learn's ``NearestNeighbors``: the stored model must load
and answer without scikit-learn (its import costs ~0.9 s), and a brute-force search of a
few thousand 20-dimensional points is a matrix product.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

__all__ = [
    "AXES",
    "CLIP",
    "MAX_PIECE",
    "MIN_REFERENCE_LAPS",
    "NEIGHBOURS",
    "UNLIKE_TYPICALITY",
    "Novelty",
    "lap_medians",
]

Array = NDArray[np.float64]

#: The k of the k-th nearest training stroke.
NEIGHBOURS = 5
#: Principal axes kept (at most; fewer for fewer strokes or features).
AXES = 20
#: Standardised features are clipped at ± this many scaled MADs (one wild feature, say a
#: near-constant one, must not decide alone).
CLIP = 20.0
#: A lap less typical than this (a share of out-of-fold laps at least as far) is unlike
#: the library.
UNLIKE_TYPICALITY = 0.01
#: Reference pieces needed to call a lap unlike: a 1 % tail is not known from fewer than
#: 100, so a smaller library gives each lap's typicality and judges none.
MIN_REFERENCE_LAPS = 100
#: The most strokes a lap is compared by (see the module doc).
MAX_PIECE = 8


@dataclass(frozen=True, eq=False)
class Novelty:
    """The training strokes in a whitened principal space (``points``, strokes × axes), the
    map into it (``center``, ``scale`` and ``mean`` per feature, ``axes`` features ×
    axes), and ``reference``: each training stroke's out-of-fold distance, grouped by lap
    (``reference_laps``, non-decreasing)."""

    center: Array
    scale: Array
    mean: Array
    axes: Array
    points: Array
    reference: Array
    reference_laps: Array

    @classmethod
    def map_of(cls, x: Array) -> tuple[Array, Array, Array, Array]:
        """(center, scale, mean, axes) of the training features ``x`` (strokes × features)."""
        center = np.median(x, axis=0)
        scale = np.median(np.abs(x - center), axis=0) * 1.4826
        scale = np.where(scale > 1e-12, scale, 1.0)
        z = np.clip((x - center) / scale, -CLIP, CLIP)
        mean = z.mean(axis=0)
        _, s, vt = np.linalg.svd(z - mean, full_matrices=False)
        n = min(AXES, len(s), max(1, len(x) - 1))
        spread = np.maximum(s[:n] / np.sqrt(len(x)), 1e-12)
        return center, scale, mean, vt[:n].T / spread

    @staticmethod
    def _project(m: tuple[Array, Array, Array, Array], x: Array) -> Array:
        center, scale, mean, axes = m
        return (np.clip((np.atleast_2d(x) - center) / scale, -CLIP, CLIP) - mean) @ axes

    @staticmethod
    def _kth(points: Array, y: Array, block: int = 1024) -> Array:
        """The distance of each row of ``y`` to its k-th nearest row of ``points`` (``block``
        rows of ``y`` at a time: the distance matrix stays block × points)."""
        k = min(NEIGHBOURS, len(points)) - 1
        p2 = (points**2).sum(1)[None, :]
        out = np.empty(len(y))
        for a in range(0, len(y), block):
            q = y[a : a + block]
            d2 = (q**2).sum(1)[:, None] - 2.0 * q @ points.T + p2
            out[a : a + block] = np.sqrt(np.maximum(np.partition(d2, k, axis=1)[:, k], 0.0))
        return out

    @classmethod
    def fit(cls, x: Array, groups: np.ndarray, laps: np.ndarray) -> Novelty | None:
        """From training features ``x``, each stroke's swimmer group and lap; None when no
        stroke can be measured out of fold (fewer than two groups, or too few strokes)."""
        x = np.asarray(x, dtype=np.float64)
        if len(np.unique(groups)) < 2 or len(x) <= NEIGHBOURS:
            return None
        reference = np.full(len(x), np.nan)
        for g in np.unique(groups):
            train, test = groups != g, groups == g
            if train.sum() <= NEIGHBOURS:
                continue
            m = cls.map_of(x[train])
            reference[test] = cls._kth(cls._project(m, x[train]), cls._project(m, x[test]))
        known = np.isfinite(reference)
        if not known.any():
            return None
        order = np.argsort(laps[known], kind="stable")
        m = cls.map_of(x)
        lap_of = np.asarray(laps[known][order], dtype=np.float64)
        return cls(*m, cls._project(m, x), reference[known][order], lap_of)

    def distances(self, x: Array) -> Array:
        """Each stroke's (row of features) distance to its k-th nearest training stroke,
        in whitened units."""
        m = (self.center, self.scale, self.mean, self.axes)
        return self._kth(self.points, self._project(m, x))

    def pieces(self, strokes: int) -> Array:
        """The median distance of each piece of ``strokes`` consecutive strokes (at most
        :data:`MAX_PIECE`) of the reference laps, sorted."""
        n = int(np.clip(strokes, 1, MAX_PIECE))
        laps = self.reference_laps
        first = np.flatnonzero(np.r_[True, laps[1:] != laps[:-1]])
        size = np.diff(np.r_[first, laps.size])
        pos = np.arange(laps.size) - np.repeat(first, size)  # place of each stroke in its lap
        whole = pos < np.repeat(size // n * n, size)  # strokes of whole pieces only
        return np.sort(np.median(self.reference[whole].reshape(-1, n), axis=1))

    def typicality(self, lap_distance: float, strokes: int) -> float:
        """The share of reference pieces of ``strokes`` strokes whose median distance was at
        least ``lap_distance`` (a lap's median; 1.0 when there is no piece)."""
        ref = self.pieces(strokes)
        if not ref.size:
            return 1.0
        return float((ref.size - np.searchsorted(ref, lap_distance, side="left")) / ref.size)

    def unlike(self, typicality: float, strokes: int) -> bool | None:
        """Whether a lap of ``strokes`` strokes and this ``typicality`` is unlike the
        library (None: fewer than :data:`MIN_REFERENCE_LAPS` reference pieces to tell by)."""
        if self.pieces(strokes).size < MIN_REFERENCE_LAPS:
            return None
        return typicality < UNLIKE_TYPICALITY

    def to_arrays(self, prefix: str) -> dict[str, Array]:
        return {f"{prefix}{k}": getattr(self, k) for k in self.__dataclass_fields__}

    @classmethod
    def from_arrays(cls, arrays, prefix: str) -> Novelty:
        """From :meth:`to_arrays`' arrays; a :class:`ValueError` when they do not fit."""
        a = {k: np.asarray(arrays[f"{prefix}{k}"], dtype=np.float64) for k in cls.__dataclass_fields__}
        ok = a["center"].ndim == 1 and a["axes"].ndim == 2 and a["points"].ndim == 2
        if ok:
            f, n = a["center"].size, a["axes"].shape[1]
            ok = (
                a["scale"].shape == a["mean"].shape == (f,)
                and a["axes"].shape[0] == f
                and a["points"].shape[1] == n
                and len(a["points"]) > 0
                and a["reference"].ndim == a["reference_laps"].ndim == 1
                and a["reference"].size == a["reference_laps"].size > 0
                and all(bool(np.all(np.isfinite(v))) for v in a.values())
                and bool(np.all(a["scale"] > 0))
                and bool(np.all(np.diff(a["reference_laps"]) >= 0))
            )
        if not ok:
            raise ValueError("not a novelty model")
        return cls(**a)


def lap_medians(distances: Array, laps: np.ndarray) -> Array:
    """The median stroke distance of each lap (in the order of ``np.unique(laps)``)."""
    _, inverse = np.unique(laps, return_inverse=True)
    order = np.argsort(inverse, kind="stable")
    cuts = np.flatnonzero(np.diff(inverse[order])) + 1
    return np.array([np.median(chunk) for chunk in np.split(distances[order], cuts)])
