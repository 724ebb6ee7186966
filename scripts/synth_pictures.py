"""Draw the synthetic swimmer: one PNG per stroke, six phases of one arm cycle, side and
front view, for each condition. Run: ``python scripts/synth_pictures.py [OUT_DIR]``."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

from mocapdb.synth.swimmer import CONDITIONS, STYLES, SwimParams, synthesize
from mocapdb.viz.figures import stick_strip


def main(out: Path) -> None:
    for style in STYLES:
        params = SwimParams.for_style(style, period_jitter=0.0, amp_jitter=0.0)
        clips = [(c, synthesize(params, c, seconds=5, seed=2).motion) for c in CONDITIONS]
        period = 60.0 / params.stroke_rate
        times = np.linspace(1.0, 1.0 + period, 6, endpoint=False)
        path = stick_strip(clips, times, out / f"synth_{style}.png", title=f"{style}, one arm cycle")
        print(path)


if __name__ == "__main__":
    main(Path(sys.argv[1] if len(sys.argv) > 1 else "docs"))
