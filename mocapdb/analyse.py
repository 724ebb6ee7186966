"""Swim analysis of a recording: bouts, turns and laps from the signal, and per lap its
style, strokes and rates, with the evidence.

Laps, turns and bouts come from the wrist signal, never from labels
(:func:`mocapdb.parts.detect_laps`, which a reconstruction report's laps use too).

A lap's style is the vote of its arm strokes, each classified by its ``k`` nearest
library segments among the library's sensor-only clips (condition
:data:`~mocapdb.body.RECORDED`, :mod:`mocapdb.ingest.recorded`) on
:func:`style_features`. ``strokes`` counts the lap's arm cycles times the style's strokes
per cycle (:data:`~mocapdb.query.report.STROKES_PER_CYCLE`), the arms' cycles averaged as
a reconstruction report's bouts count them.
"""

from __future__ import annotations

import hashlib
import json
import shutil
import tempfile
from dataclasses import dataclass
from itertools import pairwise
from pathlib import Path

import numpy as np
import pyarrow as pa
from numpy.typing import NDArray
from sklearn.neighbors import KNeighborsClassifier
from sklearn.preprocessing import StandardScaler

from .body import PARTS, RECORDED
from .errors import InputError
from .imu import Recording, read_recording
from .ingest import ingest
from .ingest.recorded import sample_strokes
from .parts import (
    ACTIVE_RAD_S,
    MIN_LAP_S,
    MIN_TURN_S,
    REST_S,
    TURN_SHARE,
    WINDOW_S,
    detect_laps,
    segment_parts,
)
from .query import Library
from .query.report import STROKES_PER_CYCLE, span_rates

__all__ = [
    "STYLE_FEATURES",
    "StyleModel",
    "acc_features",
    "analyse",
    "label_laps",
    "recorded_study",
    "score_laps",
    "style_features",
]

Array = NDArray[np.float64]
ARMS = tuple(name for name, part in PARTS.items() if part.kind == "arm")

#: What :func:`style_features` computes; its hash goes into every analysis.
STYLE_FEATURES = {
    "samples": 16,
    "profiles": ["|w|", "wx", "|wy|", "|wz|"],
    "duration": True,
    "acc": ["|a| profile", "mean direction x, |y|, |z|"],
    "k": 5,
}


def style_features(gyro: Array, duration: float, samples: int = 16) -> Array:
    """Features (4·samples + 1,) of one arm stroke for style: over the stroke resampled to
    ``samples`` points, the gyro norm and the bone-frame components x, |y|, |z| (rad/s),
    then the duration (s). A watch on the other wrist read with this wrist's map reads
    (x, −y, −z) (a half turn about the forearm): these features do not change, so the
    wrist side need not be known. Chosen by leave-one-swimmer-out on the real watch data,
    voting over the labelled laps: 74.7 % of laps right with |z|, 73.5 % with z signed,
    68.7 % with |x| too."""
    g = np.asarray(gyro, dtype=np.float64)
    src = np.linspace(0.0, 1.0, len(g))
    dst = np.linspace(0.0, 1.0, samples)
    profiles = [np.linalg.norm(g, axis=-1), g[:, 0], np.abs(g[:, 1]), np.abs(g[:, 2])]
    return np.concatenate([*(np.interp(dst, src, p) for p in profiles), [duration]])


def acc_features(acc: Array, samples: int = 16) -> Array:
    """Features (samples + 3,) of one arm stroke's accelerometer (m/s², bone frame): its
    norm resampled to ``samples`` points, then the mean direction's x, |y|, |z| (the same
    for a watch on either wrist). With them, leave-one-swimmer-out on the real watch data
    gets 80.7 % of labelled laps right, 74.7 % without (``scripts/style_features.py``)."""
    a = np.asarray(acc, dtype=np.float64)
    norm = np.linalg.norm(a, axis=-1)
    unit = a / np.maximum(norm, 1e-9)[:, None]
    src, dst = np.linspace(0.0, 1.0, len(a)), np.linspace(0.0, 1.0, samples)
    return np.concatenate(
        [np.interp(dst, src, norm), [unit[:, 0].mean(), np.abs(unit[:, 1]).mean(), np.abs(unit[:, 2]).mean()]]
    )


def _spec_hash() -> str:
    return hashlib.sha256(json.dumps(STYLE_FEATURES, sort_keys=True).encode()).hexdigest()[:12]


@dataclass(frozen=True, eq=False)
class StyleModel:
    """k-nearest-neighbour style of arm strokes over a library's sensor-only segments."""

    knn: KNeighborsClassifier
    scaler: StandardScaler
    segments: int
    subjects: tuple[str, ...]
    uses_acc: bool = False  #: the library holds every stroke's accelerometer (format 2)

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
        durations = t.column("duration").to_numpy()
        x = np.stack([style_features(g, d) for g, d in zip(gyro, durations, strict=True)])
        acc = _per_row(t.column("acc")) if has_acc else []
        uses_acc = bool(acc) and all(len(a) == len(g) and len(a) for a, g in zip(acc, gyro, strict=True))
        if uses_acc:
            x = np.hstack([x, np.stack([acc_features(a) for a in acc])])
        scaler = StandardScaler().fit(x)
        knn = KNeighborsClassifier(n_neighbors=min(STYLE_FEATURES["k"], len(t))).fit(
            scaler.transform(x), t.column("stroke").to_pylist()
        )
        return cls(knn, scaler, len(t), tuple(sorted(set(t.column("subject").to_pylist()))), uses_acc)

    def predict(self, x: Array) -> list[str]:
        """The style of each row of features."""
        return [str(s) for s in self.knn.predict(self.scaler.transform(np.atleast_2d(x)))]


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
    lib: Library, rec: Recording, pool_length: float | None = None, model: StyleModel | None = None
) -> dict:
    """Bouts, turns and laps of ``rec`` and, per lap, its style (the vote of its arm
    strokes against ``lib``'s sensor-only clips), cycles, strokes, rates (and with
    ``pool_length``, m, the distance per stroke): JSON-ready (see the module doc)."""
    if pool_length is not None and not 5 <= pool_length <= 100:
        raise InputError(f"pool length must be 5–100 m, got {pool_length:g}")
    model = model or StyleModel.fit(lib)
    laps, turns, bouts = detect_laps(rec)
    strokes: list[tuple[str, float, float, str]] = []
    t_start = float(rec.t[0])
    for name, cut in segment_parts(rec, ARMS).items():
        if not cut.segments:
            continue
        full = rec.bone_gyro(PARTS[name].sensor)
        x = np.stack([style_features(full[s.start : s.stop], s.duration) for s in cut.segments])
        if model.uses_acc:
            acc = rec.bone_acc(PARTS[name].sensor)
            x = np.hstack([x, np.stack([acc_features(acc[s.start : s.stop]) for s in cut.segments])])
        for s, style in zip(cut.segments, model.predict(x), strict=True):
            strokes.append((name, s.t0 - t_start, s.duration, style))
    lap_rows = [_lap_entry(a, b, strokes, pool_length) for a, b in laps]
    return {
        "laps": lap_rows,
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
    directory: str | Path, format: str = "brunner2019", wrist: str = "left", progress=None
) -> dict:
    """Leave one swimmer out over a directory of labelled recordings (one folder per
    swimmer): per-lap style accuracy, per-style recall and confusion, lap-count error per
    recording, and the effect of library size (1…N−1 other swimmers, in name order)."""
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
                found = analyse(sub, rec, model=model)["laps"]
                truth = label_laps(rec)
                pairs += score_laps(found, truth)
                counts.append(
                    {
                        "recording": Path(str(rec.meta.get("source"))).name,
                        "laps": len(truth),
                        "found": len(found),
                    }
                )
            if progress:
                progress(min(next(step), total), total, held)
            return pairs, counts

        loo_pairs, loo_counts, sizes = [], [], {}
        for held in names:
            pairs, counts = run(held, [s for s in names if s != held])
            loo_pairs += [(held, *p) for p in pairs]
            loo_counts += [{"swimmer": held, **c} for c in counts]
        for k in range(1, len(names) - 1):
            right = total_laps = 0
            for held in names:
                pairs, _ = run(held, [s for s in names if s != held][:k])
                right += sum(t == f for t, f in pairs)
                total_laps += len(pairs)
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
    }
