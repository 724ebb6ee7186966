"""Swim analysis of a recording: bouts, turns and laps from the signal, and per lap its
style, strokes and rates, with the evidence.

Laps, turns and bouts come from the wrist signal, never from labels
(:func:`mocapdb.signals.parts.detect_laps`, which a reconstruction report's laps use too).

A lap's style is the vote of its arm strokes, each classified on
:func:`stroke_features` by gradient-boosted trees learnt from the library's sensor-only
clips (condition :data:`~mocapdb.core.body.RECORDED`, :mod:`mocapdb.ingest.recorded`). A
second classifier tells whether a wrist's strokes read as from the other wrist (a watch
worn on the other side than its column map says), and if most do they are read so.

``strokes`` counts the lap's arm cycles times the style's strokes per cycle
(:data:`~mocapdb.query.report.STROKES_PER_CYCLE`), the arms' cycles averaged as a
reconstruction report's bouts count them.
"""

from __future__ import annotations

import hashlib
import json
import shutil
import tempfile
from dataclasses import dataclass, field
from itertools import pairwise
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
import pyarrow as pa
from numpy.typing import NDArray

if TYPE_CHECKING:
    from sklearn.ensemble import HistGradientBoostingClassifier

from ..core.body import MIRROR_ACC, MIRROR_GYRO, PARTS, RECORDED
from ..core.errors import InputError
from ..core.rotations import quat_to_matrix
from ..ingest import ingest
from ..ingest.recorded import sample_strokes
from ..io.recording import Recording, read_recording
from ..query import Library
from ..query.report import STROKES_PER_CYCLE, span_rates
from ..signals.parts import (
    ACTIVE_RAD_S,
    MIN_LAP_S,
    MIN_TURN_S,
    REST_S,
    TURN_SHARE,
    WINDOW_S,
    detect_laps,
    segment_parts,
)

__all__ = [
    "STYLE_FEATURES",
    "StyleModel",
    "analyse",
    "label_laps",
    "recorded_study",
    "score_laps",
    "stroke_features",
    "strokes_features",
]

Array = NDArray[np.float64]
ARMS = tuple(name for name, part in PARTS.items() if part.kind == "arm")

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

#: How :func:`analyse` takes a one-watch recording's wrist: detected (the stroke
#: classifier's side check), or as the column map read it.
SIDES = ("auto", "as-read")
_SIDE_NAME = {"l_arm": "left", "r_arm": "right"}
#: ``side="auto"`` reads a wrist's strokes as the other wrist's when more than this share
#: of them look so. On the real watch data, leave one swimmer out, the watches as worn gave
#: at most 0.31 and the same strokes as the other wrist reads them at least 0.69 with four
#: swimmers in the library; with one to three the two overlap (README), so a share between
#: 0.5 and this is reported, not acted on.
OTHER_WRIST_SHARE = 0.65


def _canonical(part: str) -> tuple[Array, Array]:
    """(gyro, acc) matrices taking ``part``'s bone-frame readings to a left arm's: a right
    arm's strokes are read as the mirror image of a left arm's (:data:`~mocapdb.core.body.MIRROR_GYRO`)."""
    if part == "l_arm":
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


def _spec_hash() -> str:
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
    def fit(cls, lib: Library) -> StyleModel:
        """From every arm segment of ``lib``'s sensor-only clips (less ``lib.exclude``)."""
        columns = ["segment_id", "clip_id", "subject", "stroke", "part", "duration", "gyro"]
        has_acc = lib.store.format >= 2
        t = lib.store.table(
            "segments",
            lib.version,
            columns=[*columns, "acc"] if has_acc else columns,
            where={"condition": RECORDED},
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
            raise InputError(
                "the library has no sensor-only clips to tell styles by: ingest labelled recordings "
                "(mocapdb ingest LIB REC... --format FORMAT)",
                lib.store.path,
            )
        gyro = _per_row(t.column("gyro"))
        acc = _per_row(t.column("acc")) if has_acc else []
        uses_acc = bool(acc) and all(len(a) == len(g) and len(a) for a, g in zip(acc, gyro, strict=True))
        accs: list = acc if uses_acc else [None] * len(gyro)
        for i, part in enumerate(t.column("part").to_pylist()):
            cg, ca = _canonical(part)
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


def _lap_entry(
    t0: float, t1: float, strokes: list[tuple[str, float, float, str]], pool_length: float | None
) -> dict:
    """One lap's style vote, then its cycles, strokes and rates as a report's bouts count
    them (:func:`~mocapdb.query.report.span_rates`), from its arm strokes (part, t0,
    duration, style)."""
    inside = [(p, d, s) for p, start, d, s in strokes if start >= t0 and start + d <= t1 + 1e-9]
    entry: dict = {"t0": round(t0, 2), "t1": round(t1, 2), "style": None, "vote_share": None, "evidence": {}}
    if inside:
        styles, votes = np.unique([s for *_, s in inside], return_counts=True)
        entry["style"] = str(styles[int(np.argmax(votes))])
        entry["vote_share"] = round(float(votes.max() / votes.sum()), 3)
        entry["evidence"] = {str(s): int(v) for s, v in zip(styles, votes, strict=True)}
    durations = {
        p: np.array([d for q, d, _ in inside if q == p]) for p in dict.fromkeys(q for q, *_ in inside)
    }
    per_cycle = STROKES_PER_CYCLE.get(entry["style"] or "crawl", 2)
    return {**entry, **span_rates(durations, per_cycle, pool_length)}


def analyse(
    lib: Library,
    rec: Recording,
    pool_length: float | None = None,
    model: StyleModel | None = None,
    side: str = "auto",
) -> dict:
    """Bouts, turns and laps of ``rec`` and, per lap, its style (the vote of its arm
    strokes against ``lib``'s sensor-only clips), cycles, strokes, rates (and with
    ``pool_length``, m, the distance per stroke): JSON-ready (see the module doc).

    ``side``: ``"auto"`` reads each wrist's strokes as from the other wrist when more than
    :data:`OTHER_WRIST_SHARE` of them look so (a watch worn on the other wrist than
    ``--wrist`` said); ``"as-read"``
    trusts the column map's side. ``wrists`` says, per arm, the side read, the side its
    strokes look like and the share that look like the other (one-watch formats whose
    map has axes per side), and the side whose reading gave the styles."""
    if pool_length is not None and not 5 <= pool_length <= 100:
        raise InputError(f"pool length must be 5–100 m, got {pool_length:g}")
    if side not in SIDES:
        raise InputError(f"side must be one of {', '.join(SIDES)}, got {side!r}")
    model = model or StyleModel.fit(lib)
    laps, turns, bouts = detect_laps(rec)
    strokes: list[tuple[str, float, float, str]] = []
    sides: dict[str, dict] = {}
    t_start = float(rec.t[0])
    other_axes = rec.meta.get("other_wrist_axes")
    for name, cut in segment_parts(rec, ARMS).items():
        if not cut.segments:
            continue
        sensor = PARTS[name].sensor
        gyro, acc = rec.bone_gyro(sensor), rec.bone_acc(sensor) if model.uses_acc else None
        cuts = [slice(s.start, s.stop) for s in cut.segments]
        durations = [s.duration for s in cut.segments]

        def features(part: str, frame: Array, gyro=gyro, acc=acc, cuts=cuts, durations=durations) -> Array:
            """The strokes as ``part`` reads them, the bone-frame vectors times ``frame`` first."""
            cg, ca = _canonical(part)
            g, a = gyro @ (cg @ frame).T, None if acc is None else acc @ (ca @ frame).T
            accs = [None if a is None else a[c] for c in cuts]
            return strokes_features([g[c] for c in cuts], accs, durations)

        x = features(name, np.eye(3))
        wrist: dict = {"read_as": _SIDE_NAME[name], "looks_like": None, "other_wrist_share": None}
        wrist["styles_from"] = wrist["read_as"]
        if other_axes is not None and sum(p.sensor in rec.sensors for p in PARTS.values()) == 1:
            # the other wrist's map, in the bone frame; its strokes' turn as a left arm reads them
            m = quat_to_matrix(rec.mount(sensor))
            d = m.T @ np.asarray(other_axes) @ m
            other = "r_arm" if name == "l_arm" else "l_arm"
            cg, ca = _canonical(name)
            og, oa = _canonical(other)
            share = model.other_wrist_share(x, cg @ d.T @ og, ca @ d.T @ oa)
            flip = side == "auto" and share > OTHER_WRIST_SHARE
            if flip:
                x = features(other, d)
            wrist["looks_like"] = _SIDE_NAME[other if share > 0.5 else name]
            wrist["other_wrist_share"] = round(share, 3)
            wrist["styles_from"] = _SIDE_NAME[other if flip else name]
        sides[name] = wrist
        for s, style in zip(cut.segments, model.predict(x), strict=True):
            strokes.append((name, s.t0 - t_start, s.duration, style))
    lap_rows = [_lap_entry(a, b, strokes, pool_length) for a, b in laps]
    return {
        "laps": lap_rows,
        "wrists": sides,
        "turns": [{"t0": round(a, 2), "t1": round(b, 2)} for a, b in turns],
        "bouts": [{"t0": lap_rows[b[0]]["t0"], "t1": lap_rows[b[-1]]["t1"], "laps": len(b)} for b in bouts],
        "rests_s": round(
            float(rec.t[-1] - rec.t[0]) - sum(b - a for a, b in laps) - sum(b - a for a, b in turns), 2
        ),
        "library": {
            "path": str(lib.store.path),
            "version": lib.version,
            "recorded_segments": model.segments,
            "subjects": list(model.subjects),
            "style_features": {**STYLE_FEATURES, "hash": _spec_hash(), "uses_acc": model.uses_acc},
        },
        "method": {
            "side": side,
            "window_s": WINDOW_S,
            "active_rad_s": ACTIVE_RAD_S,
            "turn_share": TURN_SHARE,
            "min_turn_s": MIN_TURN_S,
            "min_lap_s": MIN_LAP_S,
            "rest_s": REST_S,
        },
    }


# ------------------------------------------------------------ inter-person, real swimmers


def label_laps(rec: Recording) -> list[tuple[float, float, str]]:
    """The laps the labels say (for scoring only): runs of one stroke label of ≥ 5 s, as
    (t0, t1, stroke), s from the recording's start."""
    strokes = sample_strokes(rec, str(rec.meta.get("source", "<recording>")))
    change = np.flatnonzero(strokes[1:] != strokes[:-1]) + 1
    bounds = np.concatenate([[0], change, [strokes.size]])
    t = rec.t - rec.t[0]
    return [
        (float(t[a]), float(t[b - 1]), str(strokes[a]))
        for a, b in pairwise(bounds)
        if strokes[a] and (t[b - 1] - t[a]) >= 5.0
    ]


def score_laps(found: list[dict], truth: list[tuple[float, float, str]]) -> list[tuple[str, str | None]]:
    """(true style, found style) per labelled lap: the style of the found lap that covers
    most of it, None when no found lap covers half of it (merged laps share a style)."""
    out = []
    for a, b, style in truth:
        overlap = [max(0.0, min(b, lap["t1"]) - max(a, lap["t0"])) for lap in found]
        best = int(np.argmax(overlap)) if overlap else -1
        hit = best >= 0 and overlap[best] >= 0.5 * (b - a)
        out.append((style, found[best]["style"] if hit else None))
    return out


def recorded_study(
    directory: str | Path,
    format: str = "brunner2019",
    wrist: str = "left",
    progress=None,
    side: str = "auto",
) -> dict:
    """Leave one swimmer out over a directory of labelled recordings (one folder per
    swimmer): per-lap style accuracy, per-style recall and confusion, lap-count error per
    recording, and the effect of library size (1…N−1 other swimmers, in name order).
    ``side`` is :func:`analyse`'s; ``read_as_other_wrist`` counts, per library size, the
    recordings its wrist check read as the other wrist's."""
    directory = Path(directory)
    swimmers = {
        d.name: sorted(p for p in d.iterdir() if p.is_file())
        for d in sorted(directory.iterdir())
        if d.is_dir()
    }
    swimmers = {k: v for k, v in swimmers.items() if v}
    if len(swimmers) < 2:
        raise InputError("the study needs at least two swimmer folders of labelled recordings", directory)
    tmp = Path(tempfile.mkdtemp(prefix="mocapdb-rstudy-"))
    try:
        for name, files in swimmers.items():
            ingest(tmp / "lib", files, None, name, format=format, wrist=wrist)
        lib = Library(tmp / "lib")
        clips = lib.store.table("clips", lib.version, columns=["clip_id", "subject"]).to_pylist()
        by_subject: dict[str, set[str]] = {}
        for c in clips:
            by_subject.setdefault(c["subject"], set()).add(c["clip_id"])
        recs = {n: [read_recording(f, format=format, wrist=wrist) for f in fs] for n, fs in swimmers.items()}
        names = list(swimmers)
        total = len(names) * len(names)
        step = iter(range(1, total + 1))

        def run(held: str, library_of: list[str]) -> tuple[list, list]:
            keep = set(library_of)
            excluded = set().union(*(by_subject[s] for s in names if s not in keep))
            sub = Library(tmp / "lib", exclude=excluded)
            model = StyleModel.fit(sub)
            pairs, counts = [], []
            for rec in recs[held]:
                out = analyse(sub, rec, model=model, side=side)
                found, truth = out["laps"], label_laps(rec)
                pairs += score_laps(found, truth)
                counts.append(
                    {
                        "recording": Path(str(rec.meta.get("source"))).name,
                        "laps": len(truth),
                        "found": len(found),
                        "read_as_other_wrist": any(
                            w["styles_from"] != w["read_as"] for w in out["wrists"].values()
                        ),
                    }
                )
            if progress:
                progress(min(next(step), total), total, held)
            return pairs, counts

        loo_pairs, loo_counts, sizes, flipped = [], [], {}, {}
        for held in names:
            pairs, counts = run(held, [s for s in names if s != held])
            loo_pairs += [(held, *p) for p in pairs]
            loo_counts += [{"swimmer": held, **c} for c in counts]
        for k in range(1, len(names) - 1):
            right = total_laps = 0
            for held in names:
                pairs, counts = run(held, [s for s in names if s != held][:k])
                right += sum(t == f for t, f in pairs)
                total_laps += len(pairs)
                flipped[str(k)] = flipped.get(str(k), 0) + sum(c["read_as_other_wrist"] for c in counts)
            sizes[str(k)] = round(right / total_laps, 4) if total_laps else None
        sizes[str(len(names) - 1)] = (
            round(float(np.mean([t == f for _, t, f in loo_pairs])), 4) if loo_pairs else None
        )
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    styles = sorted({t for _, t, _ in loo_pairs})
    cols = [*styles, "missed"]
    matrix = [
        [sum(1 for _, t, f in loo_pairs if t == s and (f or "missed") == c) for c in cols] for s in styles
    ]
    errors = [c["found"] - c["laps"] for c in loo_counts]
    return {
        "swimmers": names,
        "laps": len(loo_pairs),
        "per_lap_accuracy": round(float(np.mean([t == f for _, t, f in loo_pairs])), 4)
        if loo_pairs
        else None,
        "recall": {s: round(float(np.mean([f == s for _, t, f in loo_pairs if t == s])), 4) for s in styles},
        "confusion": {"rows_truth": styles, "columns_found": cols, "matrix": matrix},
        "per_swimmer_accuracy": {
            h: round(float(np.mean([t == f for s, t, f in loo_pairs if s == h])), 4)
            for h in names
            if any(s == h for s, _, _ in loo_pairs)
        },
        "lap_count": loo_counts,
        "lap_count_within_one": round(float(np.mean(np.abs(errors) <= 1)), 4) if errors else None,
        "lap_count_exact": round(float(np.mean(np.asarray(errors) == 0)), 4) if errors else None,
        "library_size_accuracy": sizes,
        # recordings the wrist check read as from the other wrist (all were worn as read)
        "read_as_other_wrist": {
            **flipped,
            str(len(names) - 1): sum(c["read_as_other_wrist"] for c in loo_counts),
        },
    }
