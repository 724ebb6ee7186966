"""Which stroke features tell swimming styles apart on the real smartwatch data: each
feature set scored by leave-one-swimmer-out, the styles of each labelled lap voted by its
strokes' 5 nearest neighbours among the other swimmers' strokes. ``gyro`` is what
``mocapdb.analyse.style_features`` computes (the library stores each stroke's gyro);
``acc`` adds the accelerometer's norm profile and mean gravity direction, which the
library does not store yet.

Run: ``python scripts/style_features.py`` (needs ../shared/data).
"""

from __future__ import annotations

from collections import Counter
from pathlib import Path

import numpy as np
from sklearn.neighbors import KNeighborsClassifier
from sklearn.preprocessing import StandardScaler

from mocapdb.analyse import label_laps, style_features
from mocapdb.imu import read_recording
from mocapdb.ingest.recorded import MIN_SHARE, sample_strokes
from mocapdb.parts import segment_part

DATA = Path(__file__).resolve().parents[2] / "shared" / "data" / "swim-imu-brunner2019"


def strokes() -> list[tuple]:
    """(gyro, acc, duration, style, swimmer, lap) of every arm stroke inside a labelled lap."""
    out = []
    for f in sorted(DATA.glob("*/*.csv")):
        rec = read_recording(f, format="brunner2019")
        labels = sample_strokes(rec, f)
        cut, laps = segment_part(rec, "l_arm"), label_laps(rec)
        gyro, acc = rec.bone_gyro("l_wrist"), rec.acc[:, 0]
        for s in cut.segments:
            names, counts = np.unique(labels[s.start : s.stop], return_counts=True)
            best = int(np.argmax(counts))
            t0 = s.t0 - rec.t[0]
            lap = next((i for i, (a, b, _) in enumerate(laps) if a <= t0 <= b), -1)
            if names[best] and counts[best] >= MIN_SHARE * counts.sum() and lap >= 0:
                g, a = gyro[s.start : s.stop], acc[s.start : s.stop]
                out.append((g, a, s.duration, names[best], f.parent.name, f"{f.name}:{lap}"))
    return out


def acc_features(a: np.ndarray, samples: int = 16) -> np.ndarray:
    norm = np.linalg.norm(a, axis=-1)
    unit = a / norm[:, None]
    src, dst = np.linspace(0, 1, len(a)), np.linspace(0, 1, samples)
    return np.concatenate(
        [np.interp(dst, src, norm), [unit[:, 0].mean(), np.abs(unit[:, 1]).mean(), np.abs(unit[:, 2]).mean()]]
    )


def per_lap_accuracy(x: np.ndarray, style: np.ndarray, swimmer: np.ndarray, lap: np.ndarray) -> float:
    right = total = 0
    for held in sorted(set(swimmer)):
        train, test = swimmer != held, swimmer == held
        scaler = StandardScaler().fit(x[train])
        knn = KNeighborsClassifier(5).fit(scaler.transform(x[train]), style[train])
        found = knn.predict(scaler.transform(x[test]))
        for one in set(lap[test]):
            m = lap[test] == one
            right += Counter(found[m]).most_common(1)[0][0] == Counter(style[test][m]).most_common(1)[0][0]
            total += 1
    return right / total


def main() -> None:
    rows = strokes()
    style, swimmer, lap = (np.array([r[k] for r in rows]) for k in (3, 4, 5))
    gyro = np.stack([style_features(g, d) for g, _, d, *_ in rows])
    acc = np.stack([acc_features(a) for _, a, *_ in rows])
    for name, x in (("gyro", gyro), ("gyro + acc", np.hstack([gyro, acc]))):
        score = per_lap_accuracy(x, style, swimmer, lap)
        print(f"{name:<11} per labelled lap, leave one swimmer out: {score:.1%}")


if __name__ == "__main__":
    main()
