"""The style of arm strokes from a wrist's gyro and accelerometer: the one style model.

:class:`StyleModel` learns gradient-boosted trees on :func:`stroke_features` of a
library's arm segments of one condition (by default its sensor-only clips, condition
:data:`~mocapdb.core.body.RECORDED`: labelled recordings, :mod:`mocapdb.ingestion.recorded`),
each stroke read as a left wrist reads it (a right arm's as the mirror image,
:data:`~mocapdb.core.body.MIRROR_GYRO`). A second classifier per turn of the axes tells
whether a recording's strokes look like the other wrist's (a watch worn on the other side
than its column map says). :func:`confusion` scores predictions against labels.
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np
import pyarrow as pa
from numpy.typing import NDArray

if TYPE_CHECKING:
    from sklearn.ensemble import HistGradientBoostingClassifier

from ..core.body import MIRROR_ACC, MIRROR_GYRO, PARTS, RECORDED, parts_of_kind
from ..core.errors import InputError
from ..query import Library

__all__ = [
    "STYLE_FEATURES",
    "StyleModel",
    "canonical_frame",
    "confusion",
    "spec_hash",
    "stroke_features",
    "strokes_features",
]

Array = NDArray[np.float64]


#: What :func:`stroke_features` computes and how strokes are classified; its hash goes
#: into every analysis. Chosen by leave-one-swimmer-out on the real watch data
#: (``python scripts/style_features.py``): 100 % of the 83 labelled laps right (94.7 % of
#: strokes), against 80.7 % for the k-nearest vote on resampled gyro and accelerometer
#: profiles it replaced, and 78.3 % without the accelerometer.
STYLE_FEATURES = {
    "rate_hz": 30.0,
    "signals": ["w x,y,z", "|w|", "a x,y,z", "|a|"],
    "stats": ["mean", "std", "p10", "p50", "p90"],
    "spectrum": {"n": 128, "bins": [1, 22], "normalised": True},
    "correlations": "w and a components, pairwise",
    "duration": True,
    "classifier": "HistGradientBoostingClassifier(min_samples_leaf=clip(n // 10, 1, 20), random_state=0)",
    "side": "the other wrist reads (x, -y, -z); told apart by a second classifier",
}


def canonical_frame(part: str) -> tuple[Array, Array]:
    """(gyro, acc) matrices taking ``part``'s bone-frame readings to a left arm's: a right
    arm's strokes are read as the mirror image of a left arm's (:data:`~mocapdb.core.body.MIRROR_GYRO`)."""
    if PARTS[part].side == "left":
        return np.eye(3), np.eye(3)
    return np.diag(MIRROR_GYRO), np.diag(MIRROR_ACC)


def _turn(signals: list, m: Array) -> list:
    """Each (k, 3) signal (or None) with its vectors times ``m``."""
    return [None if x is None else x @ m.T for x in signals]


def stroke_features(gyro: Array, acc: Array | None, duration: float) -> Array:
    """Style features of one arm stroke: its gyro (rad/s) and accelerometer (m/s², with
    gravity), both (m, 3) in the bone frame over the stroke, and its duration (s).

    Each signal (the three components and the norm of each) is resampled to
    ``rate_hz`` over the stroke; per signal: mean, standard deviation, the 10th, 50th and
    90th percentiles, and the magnitude spectrum (``n``-point, bins 1–22, 0.23–5.2 Hz)
    normalised to sum 1; then the correlation of every pair of the six components, and the
    duration. Without an accelerometer (``acc`` None: a format-1 library) the gyro's alone.
    """
    return strokes_features([gyro], [acc], [duration])[0]


def strokes_features(gyro: list[Array], acc: list[Array | None], durations) -> Array:
    """:func:`stroke_features` of many strokes, (n, features): the strokes resampled to
    one length are computed together. ``acc`` is all arrays or all None."""
    spec, rate = STYLE_FEATURES["spectrum"], STYLE_FEATURES["rate_hz"]
    durations = np.asarray(durations, dtype=np.float64)
    with_acc = len(acc) > 0 and acc[0] is not None
    resampled, corr = [], np.empty((len(gyro), 15))
    for i, (g, a, d) in enumerate(zip(gyro, acc, durations, strict=True)):
        x = np.asarray(g, dtype=np.float64)
        x = np.hstack([x, np.linalg.norm(x, axis=-1, keepdims=True)])
        if with_acc:
            y = np.asarray(a, dtype=np.float64)
            x = np.hstack([x, y, np.linalg.norm(y, axis=-1, keepdims=True)])
            z = x[:, [0, 1, 2, 4, 5, 6]]
            z = z - z.mean(0)
            with np.errstate(invalid="ignore", divide="ignore"):
                c = (z.T @ z) / np.sqrt(np.outer((z * z).sum(0), (z * z).sum(0)))
            corr[i] = c[np.triu_indices(6, 1)]
        m = max(2, round(d * rate))
        src, dst = np.linspace(0.0, 1.0, len(x)), np.linspace(0.0, 1.0, m)
        resampled.append(np.stack([np.interp(dst, src, c) for c in x.T], axis=1))
    blocks = [(0, 3), (3, 4), (4, 7), (7, 8)] if with_acc else [(0, 3), (3, 4)]
    width = 1 + sum((b - a) * (5 + spec["bins"][1] - spec["bins"][0] + 1) for a, b in blocks)
    out = np.empty((len(gyro), width + (15 if with_acc else 0)))
    out[:, 0] = durations
    lengths = np.array([len(x) for x in resampled])
    for m in np.unique(lengths):
        rows = np.flatnonzero(lengths == m)
        x = np.stack([resampled[i] for i in rows])  # (strokes, m, channels)
        mean = x.mean(1)
        spectrum = np.abs(np.fft.rfft(x - mean[:, None], n=spec["n"], axis=1))
        spectrum = spectrum[:, spec["bins"][0] : spec["bins"][1] + 1]
        spectrum /= np.maximum(spectrum.sum(1, keepdims=True), 1e-12)
        stats = [mean, x.std(1), *np.percentile(x, [10, 50, 90], axis=1)]
        parts = []
        for a, b in blocks:  # per signal: mean, std, percentiles (pct, channel), spectrum (bin, channel)
            parts += [stats[0][:, a:b], stats[1][:, a:b]]
            parts.append(np.stack([p[:, a:b] for p in stats[2:]], axis=1).reshape(len(rows), -1))
            parts.append(spectrum[:, :, a:b].reshape(len(rows), -1))
        out[rows, 1:width] = np.hstack(parts)
    if with_acc:
        out[:, width:] = corr
    return np.nan_to_num(out)


def spec_hash() -> str:
    return hashlib.sha256(json.dumps(STYLE_FEATURES, sort_keys=True).encode()).hexdigest()[:12]


def _classifier(n: int) -> HistGradientBoostingClassifier:
    """Gradient-boosted trees for ``n`` training strokes: sklearn's defaults, but leaves of
    fewer strokes in a small library (the default 20 would allow no split below 40)."""
    # imported here: scikit-learn's import (~0.9 s) is paid only by the commands that classify
    from sklearn.ensemble import HistGradientBoostingClassifier

    return HistGradientBoostingClassifier(min_samples_leaf=int(np.clip(n // 10, 1, 20)), random_state=0)


@dataclass(frozen=True, eq=False)
class StyleModel:
    """The style of arm strokes, learnt from a library's sensor-only segments (each read as
    a left wrist reads it), and a check of which wrist a recording's watch is on."""

    classifier: HistGradientBoostingClassifier
    segments: int
    subjects: tuple[str, ...]
    uses_acc: bool  #: the library holds every stroke's accelerometer (format 2)
    gyro: list[Array]  #: the library's strokes, rad/s, as a left wrist's bone frame reads them
    acc: list[Array | None]  #: their accelerometer, m/s², the same frame (None: not stored)
    durations: Array  #: s
    features: Array  #: :func:`stroke_features` of each
    _sides: dict = field(default_factory=dict, repr=False)

    @classmethod
    def fit(cls, lib: Library, condition: str = RECORDED) -> StyleModel:
        """From every arm segment of ``lib``'s clips of ``condition`` (default its
        sensor-only clips; less ``lib.exclude``). Clips of motion capture hold their
        simulated gyro and no accelerometer: the model then reads the gyro alone."""
        columns = ["segment_id", "clip_id", "subject", "stroke", "part", "duration", "gyro"]
        has_acc = lib.store.format >= 2
        t = lib.store.table(
            "segments",
            lib.version,
            columns=[*columns, "acc"] if has_acc else columns,
            where={"condition": condition, "part": list(parts_of_kind("arm"))},
        )
        keep = [
            i
            for i, (s, c) in enumerate(
                zip(t.column("segment_id").to_pylist(), t.column("clip_id").to_pylist(), strict=True)
            )
            if s not in lib.exclude and c not in lib.exclude
        ]
        t = t.take(pa.array(keep, type=pa.int64()))
        if len(t) == 0:
            what = (
                "sensor-only clips to tell styles by: ingest labelled recordings "
                "(mocapdb ingest LIB REC... --format FORMAT)"
                if condition == RECORDED
                else f"arm segments from {condition} to tell styles by"
            )
            raise InputError(f"the library has no {what}", lib.store.path)
        gyro = _per_row(t.column("gyro"))
        acc = _per_row(t.column("acc")) if has_acc else []
        uses_acc = bool(acc) and all(len(a) == len(g) and len(a) for a, g in zip(acc, gyro, strict=True))
        accs: list = acc if uses_acc else [None] * len(gyro)
        for i, part in enumerate(t.column("part").to_pylist()):
            cg, ca = canonical_frame(part)
            gyro[i], accs[i] = gyro[i] @ cg.T, None if accs[i] is None else accs[i] @ ca.T
        durations = t.column("duration").to_numpy()
        x = strokes_features(gyro, accs, durations)
        classifier = _classifier(len(x)).fit(x, np.asarray(t.column("stroke").to_pylist()))
        subjects = tuple(sorted(set(t.column("subject").to_pylist())))
        return cls(classifier, len(t), subjects, uses_acc, gyro, accs, durations, x)

    def predict(self, x: Array) -> list[str]:
        """The style of each row of :func:`stroke_features`."""
        return [str(s) for s in self.classifier.predict(np.atleast_2d(x))]

    def other_wrist_share(self, x: Array, gyro_turn: Array, acc_turn: Array) -> float:
        """The share of strokes (rows of :func:`stroke_features`, as a left wrist reads
        them) that look like the library's strokes with their gyro and accelerometer
        vectors times ``gyro_turn`` and ``acc_turn`` (3×3): what a watch on the other
        wrist gives. The classifier that tells the two apart is learnt once per turn."""
        key = (np.round(gyro_turn, 9).tobytes(), np.round(acc_turn, 9).tobytes())
        if key not in self._sides:
            turned = strokes_features(_turn(self.gyro, gyro_turn), _turn(self.acc, acc_turn), self.durations)
            both = np.vstack([self.features, turned])
            self._sides[key] = _classifier(len(both)).fit(both, np.repeat([0, 1], len(turned)))
        return float(np.mean(self._sides[key].predict(np.atleast_2d(x))))


def _per_row(column: pa.ChunkedArray) -> list[Array]:
    """A list column of x, y, z samples as one (m, 3) array per row."""
    col = column.combine_chunks()
    offsets, flat = col.offsets.to_numpy(), np.asarray(col.values)
    return [flat[offsets[i] : offsets[i + 1]].reshape(-1, 3) for i in range(len(col))]


def confusion(truth: list[str], predicted: list[str], styles: tuple[str, ...]) -> dict:
    """Accuracy, per-style recall and the confusion matrix (rows truth, columns predicted;
    pairs naming another style are left out)."""
    idx = {s: i for i, s in enumerate(styles)}
    pairs = [(t, p) for t, p in zip(truth, predicted, strict=True) if t in idx and p in idx]
    if pairs:
        from sklearn.metrics import confusion_matrix  # here: its import is slow (~0.9 s)

        m = confusion_matrix([t for t, _ in pairs], [p for _, p in pairs], labels=list(styles))
    else:
        m = np.zeros((len(styles), len(styles)), dtype=np.int64)
    total = m.sum()
    return {
        "styles": list(styles),
        "accuracy": round(float(np.trace(m) / total), 4) if total else None,
        "recall": {
            s: (round(float(m[i, i] / m[i].sum()), 4) if m[i].sum() else None) for s, i in idx.items()
        },
        "matrix": m.tolist(),
        "segments": int(total),
    }
