"""Which stroke features and classifier tell swimming styles apart on the real smartwatch
data, scored by leave one swimmer out: each labelled lap's style is the vote of its arm
strokes, each classified by a model learnt from the other four swimmers' strokes.

Rows:

* ``profiles, kNN``: what ``mocapdb analyse`` used before (the gyro norm and x, |y|, |z|,
  resampled to 16 points over the stroke, the duration, the accelerometer norm profile and
  mean direction; the 5 nearest strokes vote);
* ``stroke_features, kNN``: :func:`mocapdb.analysis.analyse.stroke_features` (statistics, spectra
  and cross-correlations of the gyro and accelerometer), 5 nearest strokes;
* ``stroke_features, trees``: the same, gradient-boosted trees (what ``analyse`` uses);
* ``gyro only, trees``: without the accelerometer (a format-1 library).

Then the wrist check: the same strokes as a watch on the other wrist would read them,
told apart from the library's by a second classifier (recordings right).

Run: ``python scripts/style_features.py`` (needs ../shared/data).
"""

from __future__ import annotations

from collections import Counter
from pathlib import Path

import numpy as np
from sklearn.neighbors import KNeighborsClassifier
from sklearn.pipeline import make_pipeline
from sklearn.preprocessing import StandardScaler

from mocapdb.analysis.analyse import _classifier, label_laps
from mocapdb.analysis.style import stroke_features
from mocapdb.core.body import MIRROR_ACC, MIRROR_GYRO
from mocapdb.ingestion.recorded import MIN_SHARE, sample_strokes
from mocapdb.io.recording_files import read_recording
from mocapdb.signals.parts import segment_part

DATA = Path(__file__).resolve().parents[2] / "shared" / "data" / "swim-imu-brunner2019"


def strokes() -> list[tuple]:
    """(gyro, acc, duration, style, swimmer, lap, other-wrist turn) of every arm stroke
    inside a labelled lap; the turn is (gyro, acc) 3×3 matrices taking the left wrist's
    reading to what a watch on the right wrist read through the same map gives."""
    out = []
    for f in sorted(DATA.glob("*/*.csv")):
        rec = read_recording(f, format="brunner2019")
        labels = sample_strokes(rec, f)
        cut, laps = segment_part(rec, "l_arm"), label_laps(rec)
        gyro, acc = rec.bone_gyro("l_wrist"), rec.bone_acc("l_wrist")
        d = np.asarray(rec.meta["other_wrist_axes"])
        turn = (d.T @ np.diag(MIRROR_GYRO), d.T @ np.diag(MIRROR_ACC))
        for s in cut.segments:
            names, counts = np.unique(labels[s.start : s.stop], return_counts=True)
            best = int(np.argmax(counts))
            t0 = s.t0 - rec.t[0]
            lap = next((i for i, (a, b, _) in enumerate(laps) if a <= t0 <= b), -1)
            if names[best] and counts[best] >= MIN_SHARE * counts.sum() and lap >= 0:
                g, a = gyro[s.start : s.stop], acc[s.start : s.stop]
                out.append((g, a, s.duration, names[best], f.parent.name, f"{f.name}:{lap}", turn))
    return out


def profiles(g: np.ndarray, a: np.ndarray, duration: float, samples: int = 16) -> np.ndarray:
    """The features ``analyse`` used before: resampled gyro and accelerometer profiles."""
    src, dst = np.linspace(0, 1, len(g)), np.linspace(0, 1, samples)
    norm = np.linalg.norm(a, axis=-1)
    unit = a / norm[:, None]
    gyro = [np.linalg.norm(g, axis=-1), g[:, 0], np.abs(g[:, 1]), np.abs(g[:, 2])]
    return np.concatenate(
        [
            *(np.interp(dst, src, p) for p in gyro),
            [duration],
            np.interp(dst, src, norm),
            [unit[:, 0].mean(), np.abs(unit[:, 1]).mean(), np.abs(unit[:, 2]).mean()],
        ]
    )


def per_lap(x: np.ndarray, style, swimmer, lap, model) -> tuple[float, dict]:
    """Leave one swimmer out: share of labelled laps whose vote is right, recall per style."""
    right, seen = Counter(), Counter()
    for held in sorted(set(swimmer)):
        train, test = swimmer != held, swimmer == held
        found = model(int(train.sum())).fit(x[train], style[train]).predict(x[test])
        for one in set(lap[test]):
            m = lap[test] == one
            truth = Counter(style[test][m]).most_common(1)[0][0]
            right[truth] += Counter(found[m]).most_common(1)[0][0] == truth
            seen[truth] += 1
    return sum(right.values()) / sum(seen.values()), {str(s): f"{right[s]}/{seen[s]}" for s in sorted(seen)}


def main() -> None:
    rows = strokes()
    style, swimmer, lap = (np.array([r[k] for r in rows]) for k in (3, 4, 5))
    knn = lambda n: make_pipeline(StandardScaler(), KNeighborsClassifier(5))  # noqa: E731
    x = np.stack([stroke_features(g, a, d) for g, a, d, *_ in rows])
    cases = {
        "profiles, kNN": (np.stack([profiles(g, a, d) for g, a, d, *_ in rows]), knn),
        "stroke_features, kNN": (x, knn),
        "stroke_features, trees": (x, _classifier),
        "gyro only, trees": (np.stack([stroke_features(g, None, d) for g, _, d, *_ in rows]), _classifier),
    }
    print(f"{len(rows)} strokes in {len(set(lap))} labelled laps of {len(set(swimmer))} swimmers")
    for name, (feats, model) in cases.items():
        score, recall = per_lap(feats, style, swimmer, lap, model)
        print(f"  {name:<24} per labelled lap, leave one swimmer out: {score:6.1%}  {recall}")
    other = np.stack(
        [stroke_features(g @ tg.T, a @ ta.T, d) for g, a, d, *_, (tg, ta) in rows]
    )  # the same strokes, as the other wrist reads them
    recording = np.array([lp.split(":")[0] for lp in lap])
    told = total = 0
    for held in sorted(set(swimmer)):
        train, test = swimmer != held, swimmer == held
        both = np.vstack([x[train], other[train]])
        side = _classifier(len(both)).fit(both, np.repeat([0, 1], int(train.sum())))
        for feats, truth in ((x, 0), (other, 1)):
            found = side.predict(feats[test])
            for r in set(recording[test]):
                told += (found[recording[test] == r].mean() > 0.5) == truth
                total += 1
    print(f"  wrist check: {told}/{total} recordings (each as worn and as the other wrist) told right")


if __name__ == "__main__":
    main()
