"""The built-in demo (``mocapdb demo``, ``make demo``) on synthetic data.

1. Synthesise a small ground library: 3 subjects × lying, hanging, standing × crawl (BVH,
   true labels, manifest).
2. Synthesise an underwater crawl of a fourth subject and simulate its six sensors with
   the seed's WAA-006 device (a Parquet recording in the IMU contract).
3. Read every BVH back onto the canonical skeleton and check it, and draw the swim and
   one ground clip as stick figures.

Ingest and reconstruction join the demo as those stages land.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

from .bvh import read_motion
from .imu import write_recording
from .rotations import quat_angle
from .simulate import simulate
from .synth import SwimParams, random_subject, synthesize, write_clip, write_library

__all__ = ["run_demo"]


def run_demo(out: Path, seed: int = 0, log: Callable[[str], None] | None = print) -> dict:
    """Run the demo into ``out``; return a summary of what it wrote and measured."""
    say = log or (lambda _msg: None)
    start = time.perf_counter()
    out = Path(out)
    ground = out / "ground"
    say(f"mocapdb demo → {out}")
    entries = write_library(
        ground, subjects=3, conditions=("lying", "hanging", "standing"), seconds=20, seed=seed
    )
    say(f"  ground library: {len(entries)} clips (3 subjects × lying, hanging, standing × crawl) in {ground}")

    params: SwimParams = random_subject("crawl", seed=seed * 1000 + 4)
    swim = synthesize(params, "underwater", seconds=30, fps=120, seed=seed * 1000 + 44, subject="S04")
    swim_entry = write_clip(swim, out / "swim")
    rec = simulate(swim.motion, "waa006", seed=seed)
    rec_path = write_recording(rec, out / "swim" / "S04_crawl_underwater.imu.parquet")
    say(
        f"  underwater swim: subject S04, {params.stroke_rate:.1f} strokes/min, "
        f"{swim.motion.duration:.0f} s → {out / 'swim' / swim_entry['bvh']}"
    )
    say(f"  six sensors simulated (waa006, {rec.rate:.0f} Hz, {rec.n_samples} samples) → {rec_path}")

    # read everything back through the BVH reader, as a user's files would be
    worst = 0.0
    for e in entries:
        m = read_motion(ground / e["bvh"])
        assert m.rig == "mocapdb" and m.n_frames == e["frames"]
    back = read_motion(out / "swim" / swim_entry["bvh"])
    worst = float(np.degrees(quat_angle(back.rotations, swim.motion.rotations).max()))
    say(f"  read back {len(entries) + 1} BVH files; swim round trip within {worst:.2e}°")

    from .viz import stick_strip

    period = 60.0 / params.stroke_rate
    lying = read_motion(ground / entries[0]["bvh"])
    picture = stick_strip(
        [("underwater S04", back), ("lying S01", lying)],
        times=np.linspace(2.0, 2.0 + period, 6, endpoint=False),
        path=out / "demo_strip.png",
        title="synthetic crawl: one arm cycle",
    )
    say(f"  picture → {picture}")
    labels = swim.labels
    summary = {
        "out": str(out),
        "ground_clips": len(entries),
        "swim_bvh": str(out / "swim" / swim_entry["bvh"]),
        "recording": str(rec_path),
        "stroke_rate_cpm": round(60.0 / float(np.diff(labels.arms["l_arm"]).mean()), 2),
        "strokes_left_arm": len(labels.arms["l_arm"]),
        "round_trip_max_deg": worst,
        "picture": str(picture),
        "seconds": round(time.perf_counter() - start, 2),
    }
    say(f"  true stroke rate {summary['stroke_rate_cpm']} cycles/min; done in {summary['seconds']} s")
    return summary
