"""How unlike a library's strokes a lap is: the distance of each stroke to its
:data:`NEIGHBOURS`-th nearest training stroke, and a lap's *typicality*, the share of
laps of swimmers the model had not learnt from whose strokes lay at least as far.

A style and a rate should not be given with confidence for a recording unlike anything
in the library (another device, another sport, a synthetic swimmer, a watch worn upside
down): the classifier always answers, and its probabilities say how the library's own
styles compare, not whether the strokes resemble any of them. So each stroke's features
(:func:`~mocapdb.signals.style.strokes_features`) are robustly standardised (median,
scaled median absolute deviation, clipped at ±:data:`CLIP`), projected on the training
strokes' first :data:`AXES` principal axes, whitened, and measured against the training
strokes there. The reference laps come out of fold, as the lap calibration's do
(:mod:`.lap_calibration`): the swimmers in groups, each group's laps measured against a
model of the others, so the typicality says how a lap compares with laps of swimmers
*new to the library*. Below :data:`UNLIKE_TYPICALITY` a lap is called unlike (given
:data:`MIN_REFERENCE_LAPS` reference laps to tell a 1 % tail by).

Written with numpy, not scikit-learn's ``NearestNeighbors``: the stored model must load
and answer without scikit-learn (its import costs ~0.9 s), and a brute-force search of a
few thousand 20-dimensional points is a matrix product.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

__all__ = ["AXES", "CLIP", "MIN_REFERENCE_LAPS", "NEIGHBOURS", "UNLIKE_TYPICALITY", "Novelty", "lap_medians"]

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
#: Reference laps needed to call a lap unlike: a 1 % tail is not known from fewer than
#: 100 laps, so a smaller library gives each lap's typicality and judges none.
MIN_REFERENCE_LAPS = 100


@dataclass(frozen=True, eq=False)
class Novelty:
    """The training strokes in a whitened principal space (``points``, strokes × axes), the
    map into it (``center``, ``scale`` and ``mean`` per feature, ``axes`` features ×
    axes), and ``reference``: the out-of-fold laps' median stroke distances, sorted."""

    center: Array
    scale: Array
    mean: Array
    axes: Array
    points: Array
    reference: Array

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
    def _kth(points: Array, y: Array) -> Array:
        """The distance of each row of ``y`` to its k-th nearest row of ``points``."""
        d2 = (y**2).sum(1)[:, None] - 2.0 * y @ points.T + (points**2).sum(1)[None, :]
        k = min(NEIGHBOURS, len(points)) - 1
        return np.sqrt(np.maximum(np.partition(d2, k, axis=1)[:, k], 0.0))

    @classmethod
    def fit(cls, x: Array, groups: np.ndarray, laps: np.ndarray) -> Novelty | None:
        """From training features ``x``, each stroke's swimmer group and lap; None with
        fewer than two groups (no lap can be measured out of fold)."""
        x = np.asarray(x, dtype=np.float64)
        if len(np.unique(groups)) < 2 or len(x) <= NEIGHBOURS:
            return None
        reference = []
        for g in np.unique(groups):
            train, test = groups != g, groups == g
            if train.sum() <= NEIGHBOURS:
                continue
            m = cls.map_of(x[train])
            d = cls._kth(cls._project(m, x[train]), cls._project(m, x[test]))
            reference.append(lap_medians(d, laps[test]))
        m = cls.map_of(x)
        return cls(*m, cls._project(m, x), np.sort(np.concatenate(reference)))

    def distances(self, x: Array) -> Array:
        """Each stroke's (row of features) distance to its k-th nearest training stroke,
        in whitened units."""
        m = (self.center, self.scale, self.mean, self.axes)
        return self._kth(self.points, self._project(m, x))

    def typicality(self, lap_distance: float) -> float:
        """The share of reference laps whose median distance was at least ``lap_distance``."""
        n = self.reference.size
        return float((n - np.searchsorted(self.reference, lap_distance, side="left")) / n)

    def unlike(self, typicality: float) -> bool | None:
        """Whether a lap of this ``typicality`` is unlike the library (None: too few
        reference laps to tell, :data:`MIN_REFERENCE_LAPS`)."""
        if self.reference.size < MIN_REFERENCE_LAPS:
            return None
        return typicality < UNLIKE_TYPICALITY

    def to_arrays(self, prefix: str) -> dict[str, Array]:
        return {
            f"{prefix}{k}": getattr(self, k)
            for k in ("center", "scale", "mean", "axes", "points", "reference")
        }

    @classmethod
    def from_arrays(cls, arrays, prefix: str) -> Novelty:
        """From :meth:`to_arrays`' arrays; a :class:`ValueError` when they do not fit."""
        a = {k: np.asarray(arrays[f"{prefix}{k}"], dtype=np.float64) for k in cls.__dataclass_fields__}
        f, n = a["center"].shape[0] if a["center"].ndim == 1 else -1, a["axes"].shape[-1]
        shapes_ok = (
            a["scale"].shape == a["mean"].shape == (f,)
            and a["axes"].shape == (f, n)
            and a["points"].ndim == 2
            and a["points"].shape[1] == n
            and a["reference"].ndim == 1
            and a["reference"].size > 0
        )
        if not shapes_ok or not all(np.all(np.isfinite(v)) for v in a.values()) or np.any(a["scale"] <= 0):
            raise ValueError("not a novelty model")
        return cls(**a)


def lap_medians(distances: Array, laps: np.ndarray) -> Array:
    """The median stroke distance of each lap (in the order of ``np.unique(laps)``)."""
    _, inverse = np.unique(laps, return_inverse=True)
    order = np.argsort(inverse, kind="stable")
    cuts = np.flatnonzero(np.diff(inverse[order])) + 1
    return np.array([np.median(chunk) for chunk in np.split(distances[order], cuts)])
