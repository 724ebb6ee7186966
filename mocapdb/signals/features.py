"""Segment → feature vector, with a versioned, hashable feature spec.

A segment's raw feature vector (the same for ground and underwater segments) is:

* group ``gyro``: the driving sensor's gyro (wrist for arms, ankle for legs) turned into
  its bone's frame through the mounting rotation, rad/s, resampled linearly to
  ``n_samples`` points over the segment, axis-major (all x, then all y, then all z);
* group ``duration``: the segment's duration in seconds.

A :class:`FeatureScaler` fitted on a library standardises every dimension (z-score) and
weights each group so that it contributes ``weight`` to the squared distance whatever its
size (each dimension is multiplied by ``weight / sqrt(group size)``), as in
motion-matching practice. The scaler is stored with the index it was fitted for.
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import asdict, dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..core.rotations import vec_norm

__all__ = [
    "FeatureScaler",
    "FeatureSpec",
    "norm_features",
    "norm_groups",
    "segment_features",
    "segments_features",
]

Array = NDArray[np.float64]

#: A dimension's std is floored at this share of its feature group's median (a dimension
#: constant across the library otherwise turns a query's sensor noise in it into distances
#: of 1e6: measured on the demo library, standing arms searched among lying ones; the
#: matches found are the same).
STD_FLOOR = 0.1


@dataclass(frozen=True)
class FeatureSpec:
    """What a feature vector holds (see the module doc). Its :attr:`hash` names indexes."""

    n_samples: int = 32
    gyro_weight: float = 1.0
    duration_weight: float = 0.35
    version: int = 2

    def __post_init__(self) -> None:
        if not 4 <= self.n_samples <= 512:
            raise ValueError(f"n_samples must be 4–512, got {self.n_samples}")
        if self.gyro_weight < 0 or self.duration_weight < 0:
            raise ValueError("feature weights must be non-negative")

    @property
    def dim(self) -> int:
        """Length of a raw feature vector."""
        return 3 * self.n_samples + 1

    @property
    def groups(self) -> dict[str, slice]:
        """Columns of each feature group."""
        return {"gyro": slice(0, 3 * self.n_samples), "duration": slice(3 * self.n_samples, self.dim)}

    @property
    def weights(self) -> dict[str, float]:
        """Weight of each feature group."""
        return {"gyro": self.gyro_weight, "duration": self.duration_weight}

    def to_json(self) -> dict:
        """The spec as a JSON-serialisable dict."""
        return asdict(self)

    @property
    def hash(self) -> str:
        """A stable 12-hex-digit hash of the spec."""
        text = json.dumps(self.to_json(), sort_keys=True)
        return hashlib.sha256(text.encode()).hexdigest()[:12]

    @classmethod
    def from_json(cls, data: dict) -> FeatureSpec:
        """The spec stored by :meth:`to_json`."""
        return cls(**data)


def segment_features(gyro: ArrayLike, duration: float, spec: FeatureSpec) -> Array:
    """Raw feature vector (spec.dim,) of one segment's gyro samples (m, 3), rad/s."""
    g = np.asarray(gyro, dtype=np.float64)
    if g.ndim != 2 or g.shape[1] != 3 or g.shape[0] < 2:
        raise ValueError(f"segment gyro must have shape (m >= 2, 3), got {g.shape}")
    return segments_features(g, np.array([0]), np.array([g.shape[0]]), np.array([duration]), spec)[0]


def segments_features(
    gyro: ArrayLike, starts: ArrayLike, stops: ArrayLike, durations: ArrayLike, spec: FeatureSpec
) -> Array:
    """Raw feature vectors (n, spec.dim) of the segments ``[starts[k], stops[k])`` (each of
    at least 2 samples) of one gyro signal (N, 3), rad/s, with their ``durations`` (s):
    each segment's samples resampled linearly to ``spec.n_samples`` points, all at once."""
    g = np.asarray(gyro, dtype=np.float64)
    a, b = np.asarray(starts, dtype=np.int64), np.asarray(stops, dtype=np.int64)
    if np.any(b - a < 2):
        raise ValueError("every segment needs at least 2 gyro samples")
    # the n points of segment k, as fractional sample numbers of the whole signal
    pos = a[:, None] + np.linspace(0.0, 1.0, spec.n_samples) * (b - a - 1)[:, None]
    samples = np.arange(g.shape[0])
    out = np.empty((a.size, spec.dim))
    for k in range(3):  # axis-major: all x, then all y, then all z
        out[:, k * spec.n_samples : (k + 1) * spec.n_samples] = np.interp(pos, samples, g[:, k])
    out[:, -1] = np.asarray(durations, dtype=np.float64)
    return out


def norm_features(gyro: ArrayLike, duration: float, n_samples: int = 32) -> Array:
    """Rotation-invariant features (n_samples + 1,) of one segment: the gyro norm (rad/s)
    resampled to ``n_samples`` points, then the duration (s). They survive unknown sensor
    axes and wrist side."""
    norm = vec_norm(gyro)
    src = np.linspace(0.0, 1.0, norm.size)
    return np.concatenate([np.interp(np.linspace(0.0, 1.0, n_samples), src, norm), [duration]])


def norm_groups(
    n_samples: int = 32, duration_weight: float = 0.35
) -> tuple[dict[str, slice], dict[str, float]]:
    """Feature groups and weights of :func:`norm_features` vectors, for
    :meth:`FeatureScaler.fit_groups`."""
    groups = {"norm": slice(0, n_samples), "duration": slice(n_samples, n_samples + 1)}
    return groups, {"norm": 1.0, "duration": duration_weight}


def _blocks(x: np.ndarray, rows: int = 65_536):
    """Row blocks of ``x`` as float64 arrays."""
    for a in range(0, x.shape[0], rows):
        yield np.asarray(x[a : a + rows], dtype=np.float64)


@dataclass(frozen=True, eq=False)
class FeatureScaler:
    """Per-dimension mean and std fitted on a library, and per-dimension group weights.

    Written here rather than scikit-learn's ``StandardScaler`` because the search needs
    what it lacks: each feature group weighted and divided by the square root of its size
    (so groups count by weight, not by width), a std floor relative to each group's
    median (a dimension constant across the library keeps its noise small instead of
    unit), and float32 output in row blocks (a million-segment library is scaled without
    a float64 copy).
    """

    mean: Array
    std: Array
    scale: Array

    @classmethod
    def fit(cls, features: ArrayLike, spec: FeatureSpec) -> FeatureScaler:
        """Fit on raw library features (n, spec.dim)."""
        x = np.asarray(features)
        if x.ndim != 2 or x.shape[1] != spec.dim or x.shape[0] < 1:
            raise ValueError(f"features must have shape (n >= 1, {spec.dim}), got {x.shape}")
        return cls.fit_groups(x, spec.groups, spec.weights)

    @classmethod
    def fit_groups(
        cls, features: ArrayLike, groups: dict[str, slice], weights: dict[str, float]
    ) -> FeatureScaler:
        """Fit on raw features (n, d) whose columns form ``groups`` (name → columns), each
        weighted by ``weights[name]``."""
        x = np.asarray(features)
        mean = x.mean(axis=0, dtype=np.float64)  # accumulated in float64, without a copy
        std = np.sqrt(sum(((b - mean) ** 2).sum(axis=0) for b in _blocks(x)) / x.shape[0])
        # dimensions that barely vary across the library: each std is floored at a tenth of
        # its group's median (groups have their own units), so that a query's noise in them
        # does not outweigh every other dimension
        scale = np.empty(x.shape[1])
        for name, cols in groups.items():
            size = cols.stop - cols.start
            std[cols] = np.maximum(std[cols], max(float(np.median(std[cols])) * STD_FLOOR, 1e-9))
            scale[cols] = weights[name] / np.sqrt(size)
        return cls(mean, std, scale)

    def transform(self, features: ArrayLike) -> NDArray[np.float32]:
        """Standardised, weighted features (n, dim) as float32 for faiss."""
        x = np.atleast_2d(np.asarray(features))
        factor = self.scale / self.std
        out = np.empty(x.shape, dtype=np.float32)
        start = 0
        for b in _blocks(x):  # in blocks: a million rows need no float64 copy of them all
            out[start : start + len(b)] = (b - self.mean) * factor
            start += len(b)
        return out

    def to_json(self) -> dict:
        """JSON-serialisable arrays."""
        return {"mean": self.mean.tolist(), "std": self.std.tolist(), "scale": self.scale.tolist()}

    @classmethod
    def from_json(cls, data: dict) -> FeatureScaler:
        """The scaler stored by :meth:`to_json`."""
        return cls(np.asarray(data["mean"]), np.asarray(data["std"]), np.asarray(data["scale"]))
