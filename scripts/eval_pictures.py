"""Pictures of a demo run (``make demo`` first): the seed's Figs. 6–7 for the swim, error
per bone with its spread for every method, truth / hybrid / action capture overlaid, and
the stroke rate per bout of a real smartwatch recording (when ../shared/data is there).
Run: ``python scripts/eval_pictures.py [DEMO_OUT] [OUT_DIR]``."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

from mocapdb.analysis.evaluate import evaluate_methods
from mocapdb.analysis.studies import recorded_study
from mocapdb.io.motion import read_motion
from mocapdb.io.recording_files import read_recording
from mocapdb.query import Library
from mocapdb.viz.figures import (
    bouts_figure,
    error_bars,
    overlay_strip,
    recorded_study_figure,
    segmentation_figure,
)

WATCH = Path(__file__).resolve().parents[1].parent / "shared" / "data" / "swim-imu-brunner2019"


def main(demo: Path, out: Path) -> None:
    rec = read_recording(demo / "swim" / "S04_crawl_underwater.imu.parquet")
    print(segmentation_figure(rec, out / "fig6_7_segmentation.png"))
    truth = read_motion(demo / "swim" / "S04_crawl_underwater.bvh")
    lib = Library(demo / "library")
    results = evaluate_methods(lib, truth, seed=1)
    title = "held-out S04, synthetic front crawl (a unit test, not a claim), WAA-006 noise and saturation"
    print(error_bars(results, out / "error_per_bone.png", title))
    hybrid = lib.reconstruct(rec, method="hybrid").motion
    ac = lib.reconstruct(rec, method="action-capture").motion
    period = 60.0 / lib.reconstruct(rec).report["cycle_rate_cpm"]
    print(
        overlay_strip(
            [("truth S04", truth), ("hybrid", hybrid), ("action capture", ac)],
            np.linspace(4.0, 4.0 + period, 6, endpoint=False),
            out / "truth_hybrid_action_capture.png",
            "synthetic crawl over one arm cycle (our own generator: a unit test, not a claim)",
        )
    )
    watch_file = WATCH / "swimmer7" / "Freestyle_1527679104993.csv"  # four labelled laps
    if watch_file.is_file():  # a real watch file: a swimmer's stroke rate lap by lap
        watch = read_recording(watch_file, format="brunner2019")
        report = lib.reconstruct(watch, pool_length=25.0).report
        name = f"real smartwatch recording (Brunner et al. 2019) {watch_file.parent.name}/{watch_file.name}"
        print(bouts_figure(watch, report, out / "stroke_rate_per_bout.png", name))
        study = recorded_study(WATCH)
        title = "real smartwatch data, five swimmers (Brunner et al. 2019): style per lap"
        print(recorded_study_figure(study, out / "real_swimmers_style.png", title))


if __name__ == "__main__":
    args = sys.argv[1:]
    main(Path(args[0] if args else "demo-out"), Path(args[1] if len(args) > 1 else "docs"))
