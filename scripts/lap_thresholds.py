"""How the lap detector's thresholds were chosen, on the real smartwatch data: a grid of
activity window, pause share, shortest turn and an accelerometer weight, scored by the lap
count of every recording against its labels; then chosen on four swimmers and scored on
the fifth (the honest figure).

Run: ``python scripts/lap_thresholds.py`` (needs ../shared/data).
"""

from __future__ import annotations

import itertools
from pathlib import Path

import numpy as np

from mocapdb.analysis.analyse import label_laps
from mocapdb.core.skeleton import GRAVITY
from mocapdb.io.recording_files import read_recording
from mocapdb.signals.laps import spans

DATA = Path(__file__).resolve().parents[2] / "shared" / "data" / "swim-imu-brunner2019"
GRID = list(itertools.product([0.5, 1.0, 1.5], [0.3, 0.4, 0.5, 0.6], [0.3, 0.6, 1.0], [0.0, 0.3, 0.6, 1.0]))


def count_laps(rec, window: float, share: float, min_turn: float, weight: float, min_lap: float = 8.0) -> int:
    act = np.linalg.norm(rec.gyro[:, 0], axis=-1) + weight * np.abs(
        np.linalg.norm(rec.acc[:, 0], axis=-1) - GRAVITY
    )
    win = max(int(window * rec.rate), 1)
    level = np.convolve(act, np.ones(win) / win, mode="same")
    moving = level[level > 1.0]
    active = level > (max(1.0, share * float(np.median(moving))) if moving.size else 1.0)
    for a, b in spans(~active):
        if 0 < a and b < active.size and (b - a) / rec.rate < min_turn:
            active[a:b] = True
    return sum((b - a) / rec.rate >= min_lap for a, b in spans(active))


def main() -> None:
    files = sorted(DATA.glob("*/*.csv"))
    recs = [read_recording(f, format="brunner2019") for f in files]
    names = np.array([f.parent.name for f in files])
    truth = np.array([len(label_laps(r)) for r in recs])
    errors = {p: np.array([count_laps(r, *p) for r in recs]) - truth for p in GRID}

    def score(p, mask):
        return (np.mean(np.abs(errors[p][mask]) <= 1), np.mean(errors[p][mask] == 0))

    everyone = np.ones(len(recs), dtype=bool)
    top = max(score(p, everyone) for p in GRID)
    tied = [p for p in GRID if score(p, everyone) == top]
    print(
        f"best on all five: within ±1 {top[0]:.0%}, exact {top[1]:.0%}, for (window, share, min_turn, weight)"
    )
    print(f"  {tied} (mocapdb.analysis.analyse uses (1.5, 0.6, 1.0, 0.0))")
    held = []
    for name in sorted(set(names)):
        p = max(GRID, key=lambda p: score(p, names != name))
        held += list(errors[p][names == name])
        print(f"  without {name}: chose {p}; its recordings' errors {errors[p][names == name].tolist()}")
    held = np.array(held)
    near, exact = np.mean(np.abs(held) <= 1), np.mean(held == 0)
    print(f"chosen on four, scored on the fifth: within ±1 {near:.0%}, exact {exact:.0%}")


if __name__ == "__main__":
    main()
