"""Pictures of a demo run (``make demo`` first): the seed's Figs. 6–7 for the swim, error
per bone for every method, and the truth / hybrid / action-capture strip.
Run: ``python scripts/eval_pictures.py [DEMO_OUT] [OUT_DIR]``."""

from __future__ import annotations

import shutil
import sys
from pathlib import Path

from mocapdb.bvh import read_motion
from mocapdb.evaluate import evaluate_methods
from mocapdb.imu import read_recording
from mocapdb.query import Library
from mocapdb.viz import error_bars, segmentation_figure


def main(demo: Path, out: Path) -> None:
    rec = read_recording(demo / "swim" / "S04_crawl_underwater.imu.parquet")
    print(segmentation_figure(rec, out / "fig6_7_segmentation.png"))
    truth = read_motion(demo / "swim" / "S04_crawl_underwater.bvh")
    results = evaluate_methods(Library(demo / "library"), truth, seed=1)
    print(
        error_bars(
            results, out / "error_per_bone.png", "held-out S04, front crawl, WAA-006 noise and saturation"
        )
    )
    print(shutil.copy(demo / "demo_strip.png", out / "truth_hybrid_action_capture.png"))


if __name__ == "__main__":
    args = sys.argv[1:]
    main(Path(args[0] if args else "demo-out"), Path(args[1] if len(args) > 1 else "docs"))
