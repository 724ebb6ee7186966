"""Style features of arm strokes from a wrist's gyro and accelerometer (the maths of the
style model, :class:`mocapdb.library.style.StyleModel`): what a stroke looks like as a
left wrist reads it, and how the other wrist's watch would read the same motion.
"""

from __future__ import annotations

import hashlib
import json

import numpy as np
from numpy.typing import NDArray

from ..core.body import MIRROR_ACC, MIRROR_GYRO, PARTS, opposite
from ..core.rotations import quat_to_matrix

__all__ = [
    "STYLE_FEATURES",
    "canonical_frame",
    "other_wrist_turn",
    "spec_hash",
    "stroke_features",
    "strokes_features",
    "turn_signals",
]

Array = NDArray[np.float64]


#: What :func:`stroke_features` computes and how strokes are classified; its hash goes
#: into every analysis. Chosen by leave-one-swimmer-out on the first five shared swimmers
#: (100 % of their 83 labelled laps, against 80.7 % for the k-nearest vote on resampled
#: profiles it replaced); then kept against the variants of ``python scripts/style_study.py``
#: (turning each stroke about the forearm to its mean gravity, per recording or per
#: sample, training on strokes turned ±25°, tempo-normalised durations, stronger
#: regularisation, logistic regression, both averaged), none of which did better on the
#: swimmers it was chosen on. Leave one swimmer out over all 18: README.
STYLE_FEATURES = {
    "rate_hz": 30.0,
    "signals": ["w x,y,z", "|w|", "a x,y,z", "|a|"],
    "stats": ["mean", "std", "p10", "p50", "p90"],
    "spectrum": {"n": 128, "bins": [1, 22], "normalised": True},
    "correlations": "w and a components, pairwise",
    "duration": True,
    "classifier": "HistGradientBoostingClassifier(min_samples_leaf=clip(n // 10, 1, 20), random_state=0)",
    "side": "the other wrist reads (x, -y, -z); told apart by a second classifier, read so above a share "
    "chosen on out-of-fold laps (swimmers in 4 groups): the fewest misread, the widest margin",
    "lap_probability": "the vote's mean stroke probability, Platt-calibrated on out-of-fold laps "
    "(swimmers in 4 groups)",
    "novelty": "median over a lap's strokes of the 5th-nearest training stroke's distance (robust z, "
    "clipped at 20, 20 whitened principal axes), against pieces of as many strokes (at most 8) of the "
    "same groups' out-of-fold laps",
}


def canonical_frame(part: str) -> tuple[Array, Array]:
    """(gyro, acc) matrices taking ``part``'s bone-frame readings to a left arm's: a right
    arm's strokes are read as the mirror image of a left arm's (:data:`~mocapdb.core.body.MIRROR_GYRO`)."""
    if PARTS[part].side == "left":
        return np.eye(3), np.eye(3)
    return np.diag(MIRROR_GYRO), np.diag(MIRROR_ACC)


def turn_signals(signals: list, m: Array) -> list:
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
    """12 hex digits naming :data:`STYLE_FEATURES` (what a stored style model was learnt on)."""
    return hashlib.sha256(json.dumps(STYLE_FEATURES, sort_keys=True).encode()).hexdigest()[:12]


def other_wrist_turn(mount: Array, other_axes: Array, part: str) -> tuple[Array, Array]:
    """(gyro, acc) turns (3×3) taking ``part``'s strokes, as a left wrist reads them
    (:func:`canonical_frame`), to what a watch on the other wrist reads from the same
    samples, as that wrist's arm reads them: the watch's mounting ``mount`` (4,) w-first,
    sensor ← bone, and ``other_axes`` (3×3, sensor frame), the rotation taking this wrist's
    axes to the other's (a one-watch column map's ``other_wrist_axes``)."""
    m = quat_to_matrix(np.asarray(mount, dtype=np.float64))
    d = m.T @ np.asarray(other_axes, dtype=np.float64) @ m
    cg, ca = canonical_frame(part)
    og, oa = canonical_frame(opposite(part))
    return cg @ d.T @ og, ca @ d.T @ oa
