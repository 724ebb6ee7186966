"""A fitted gradient-boosted tree classifier as plain arrays: stored without pickle, loaded
in milliseconds, predicted without scikit-learn.

Why by hand: a stored :class:`sklearn.ensemble.HistGradientBoostingClassifier` can be kept
safely with skops, but loading the style model and its wrist checks that way took 1.2 s,
and importing scikit-learn another 1.2 s, against an ``analyse`` budget of 1 s. The trees
are fitted by scikit-learn and then kept as their own node arrays (:class:`TreeEnsemble`),
predicted exactly as scikit-learn predicts them (tested against it): a sample goes left at
a node when its feature is ≤ the node's threshold, or is NaN and the node sends missing
values left; a class's score is the baseline plus its trees' leaf values; the class is the
highest score (two classes: the second when its score is > 0).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

__all__ = ["TreeEnsemble"]

#: The node arrays of an ensemble, by name, as stored.
FIELDS = ("feature", "threshold", "missing_left", "left", "right", "leaf", "value")


@dataclass(frozen=True, eq=False)
class TreeEnsemble:
    """Trees of a boosted classifier: nodes of every tree in one flat array each
    (``left``/``right`` index into them), the root of each tree, which class each tree
    scores, the baseline score (classes,) and the class labels."""

    feature: NDArray[np.int64]
    threshold: NDArray[np.float64]
    missing_left: NDArray[np.bool_]
    left: NDArray[np.int64]
    right: NDArray[np.int64]
    leaf: NDArray[np.bool_]
    value: NDArray[np.float64]
    roots: NDArray[np.int64]
    tree_class: NDArray[np.int64]
    baseline: NDArray[np.float64]
    classes: np.ndarray

    @classmethod
    def from_sklearn(cls, clf) -> TreeEnsemble:
        """The trees of a fitted ``HistGradientBoostingClassifier`` (numerical features)."""
        nodes, roots, tree_class, start = [], [], [], 0
        for trees in clf._predictors:  # per iteration, one tree per class score
            for k, tree in enumerate(trees):
                n = tree.nodes
                if n["is_categorical"].any():
                    raise ValueError("categorical splits are not supported")
                nodes.append((n, start))
                roots.append(start)
                tree_class.append(k)
                start += len(n)
        flat = np.concatenate([n for n, _ in nodes]) if nodes else np.zeros(0, dtype=np.float64)
        offset = np.concatenate([np.full(len(n), s) for n, s in nodes]) if nodes else np.zeros(0, np.int64)
        leaf = flat["is_leaf"].astype(bool)
        return cls(
            flat["feature_idx"].astype(np.int64),
            flat["num_threshold"].astype(np.float64),
            flat["missing_go_to_left"].astype(bool),
            np.where(leaf, 0, flat["left"].astype(np.int64) + offset),
            np.where(leaf, 0, flat["right"].astype(np.int64) + offset),
            leaf,
            flat["value"].astype(np.float64),
            np.asarray(roots, dtype=np.int64),
            np.asarray(tree_class, dtype=np.int64),
            np.asarray(clf._baseline_prediction, dtype=np.float64).ravel(),
            np.asarray(clf.classes_),
        )

    def scores(self, x: NDArray[np.float64]) -> NDArray[np.float64]:
        """Raw class scores (samples, trees per iteration) of the rows of ``x``."""
        x = np.atleast_2d(np.asarray(x, dtype=np.float64))
        node = np.broadcast_to(self.roots, (len(x), len(self.roots))).copy()
        rows = np.arange(len(x))[:, None]
        if self.feature.size and x.shape[1] <= self.feature[~self.leaf].max(initial=-1):
            raise ValueError(f"the trees read feature {self.feature.max()}; the samples have {x.shape[1]}")
        # every (sample, tree) pair steps down one level a pass: as many passes as the deepest
        # tree, at most one per node (arrays that loop are refused, not followed forever)
        for _ in range(self.feature.size + 1):
            inner = ~self.leaf[node]
            if not inner.any():
                break
            v = x[np.broadcast_to(rows, node.shape)[inner], self.feature[node[inner]]]
            go_left = np.where(np.isnan(v), self.missing_left[node[inner]], v <= self.threshold[node[inner]])
            node[inner] = np.where(go_left, self.left[node[inner]], self.right[node[inner]])
        else:
            raise ValueError("the trees' nodes loop")
        out = np.zeros((len(x), self.baseline.size))
        np.add.at(out.T, self.tree_class, self.value[node].T)
        return out + self.baseline

    def probabilities(self, x: NDArray[np.float64]) -> NDArray[np.float64]:
        """Each row's probability of each class (samples, classes), as scikit-learn's
        ``predict_proba`` gives them: the softmax of the class scores (two classes: the
        logistic of the one score)."""
        s = self.scores(x)
        if self.classes.size == 1:  # a library of one style: it is always that one
            return np.ones((s.shape[0], 1))
        if s.shape[1] == 1:
            p = 1.0 / (1.0 + np.exp(-s[:, 0]))
            return np.stack([1.0 - p, p], axis=1)
        e = np.exp(s - s.max(axis=1, keepdims=True))
        return e / e.sum(axis=1, keepdims=True)

    def predict(self, x: NDArray[np.float64]) -> np.ndarray:
        """The class label of each row of ``x``."""
        s = self.scores(x)
        if self.classes.size == 1:
            return np.repeat(self.classes, s.shape[0])
        pick = (s[:, 0] > 0).astype(np.int64) if s.shape[1] == 1 else np.argmax(s, axis=1)
        return self.classes[pick]

    def to_arrays(self, prefix: str) -> dict[str, np.ndarray]:
        """The ensemble as named arrays (``prefix`` before each name), for ``np.savez``."""
        names = (*FIELDS, "roots", "tree_class", "baseline")
        out = {f"{prefix}{k}": getattr(self, k) for k in names}
        c = np.asarray(self.classes)
        out[f"{prefix}classes"] = c if c.dtype.kind in "biuf" else c.astype(str)  # never objects
        return out

    @classmethod
    def from_arrays(cls, arrays, prefix: str) -> TreeEnsemble:
        """An ensemble from :meth:`to_arrays`'s arrays (a mapping, e.g. an ``np.load``);
        a :class:`ValueError` when they do not make one."""
        a = {k: np.asarray(arrays[f"{prefix}{k}"]) for k in (*FIELDS, "roots", "tree_class", "baseline")}
        classes = np.asarray(arrays[f"{prefix}classes"])
        n = a["feature"].size
        ok = (
            all(a[k].shape == (n,) for k in FIELDS)
            and a["roots"].ndim == 1
            and a["roots"].shape == a["tree_class"].shape
            and ((a["roots"] >= 0) & (a["roots"] < max(n, 1))).all()
            and ((a["left"] >= 0) & (a["left"] < max(n, 1))).all()
            and ((a["right"] >= 0) & (a["right"] < max(n, 1))).all()
            and ((a["tree_class"] >= 0) & (a["tree_class"] < a["baseline"].size)).all()
            and classes.ndim == 1
            and classes.size in ({1, 2} if a["baseline"].size == 1 else {a["baseline"].size})
            and (a["feature"][~a["leaf"].astype(bool)] >= 0).all()
            and np.isfinite(a["value"]).all()
            and np.isfinite(a["baseline"]).all()
            and not np.isnan(a["threshold"]).any()
        )
        if not ok:
            raise ValueError("the tree arrays do not make an ensemble")
        return cls(
            a["feature"].astype(np.int64),
            a["threshold"].astype(np.float64),
            a["missing_left"].astype(bool),
            a["left"].astype(np.int64),
            a["right"].astype(np.int64),
            a["leaf"].astype(bool),
            a["value"].astype(np.float64),
            a["roots"].astype(np.int64),
            a["tree_class"].astype(np.int64),
            a["baseline"].astype(np.float64),
            classes,
        )
