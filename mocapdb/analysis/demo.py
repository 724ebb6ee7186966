"""The built-in demo (``mocapdb demo``, ``make demo``) on synthetic data.

1. Synthesise a small ground library: 3 subjects × lying, hanging, standing × crawl (BVH,
   true labels, manifest).
2. Synthesise an underwater crawl of a fourth subject and simulate its six sensors with
   the seed's WAA-006 device (a Parquet recording in the IMU contract).
3. Ingest the ground library into ``DIR/library`` (one version per subject and
   condition; the first subject's is tagged ``first``).
4. Reconstruct the swim from its six sensors with the hybrid method and the
   action-capture baseline; write BVH, Parquet and a report, and print the per-bone
   error against the true swim.
5. Draw truth, hybrid and action capture as stick figures, and write the session page
   (``swim/S04.html``) of both methods against the truth.
"""

from __future__ import annotations

import json
import shutil
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

from ..core.body import GROUND_CONDITIONS
from ..core.rotations import quat_angle
from ..core.skeleton import BONES, Motion
from ..ingestion import ingest
from ..io.motion import read_motion
from ..io.recording_files import read_recording, write_recording
from ..library.store import Store
from ..query import Library
from ..signals.simulate import simulate
from ..synth.library import random_subject, write_clip, write_library
from ..synth.swimmer import SwimParams, SynthClip, synthesize
from ..viz.figures import overlay_strip
from ..viz.page import body_from_motion, body_from_parquet, page_html, write_page

__all__ = ["run_demo"]


def run_demo(out: Path, seed: int = 0, log: Callable[[str], None] | None = print) -> dict:
    """Run the demo into ``out``; return a summary of what it wrote and measured."""
    say = log or (lambda _msg: None)
    start = time.perf_counter()
    out = Path(out)
    say(f"mocapdb demo → {out}")
    entries, lib_path, versions = _ground_library(out, seed, say)
    params, swim, swim_bvh, rec_path = _underwater_swim(out, seed, say)
    results, errors = _reconstructions(Library(lib_path), rec_path, swim.motion, out, say)
    report = results["hybrid"].report
    say(
        f"  report: {report['cycle_rate_cpm']} arm cycles/min (true {params.stroke_rate:.1f}) = "
        f"{report['stroke_rate_spm']} strokes/min, kick {report['kick_cycle_rate_cpm']} leg cycles/min, "
        f"body roll max {report['body_roll_deg']['max_abs']}°"
    )
    period = 60.0 / params.stroke_rate
    shown = (
        ("truth S04", swim),
        ("hybrid", results["hybrid"]),
        ("action capture", results["action-capture"]),
    )
    picture = overlay_strip(
        [(name, m.motion) for name, m in shown],
        times=np.linspace(4.0, 4.0 + period, 6, endpoint=False),
        path=out / "demo_strip.png",
        title="synthetic crawl over one arm cycle (our own generator: a unit test, not a claim)",
    )
    say(f"  picture → {picture}")
    page = write_page(
        out / "swim" / "S04.html",
        page_html(
            [body_from_motion(swim.motion, "truth")]
            + [body_from_parquet(out / "swim" / f"S04_{m}.parquet") for m in ("hybrid", "action-capture")],
            report,
            "demo: a synthetic crawl, hybrid and action capture against the truth (a unit test, not a claim)",
            truth=0,
        ),
    )
    say(f"  session page → {page} (open it in a browser)")
    summary = {
        "out": str(out),
        "ground_clips": len(entries),
        "library": str(lib_path),
        "library_version": versions,
        "swim_bvh": str(swim_bvh),
        "recording": str(rec_path),
        "reconstruction": str(out / "swim" / "S04_hybrid.bvh"),
        "true_cycle_rate_cpm": round(params.stroke_rate, 2),
        "cycle_rate_cpm": report["cycle_rate_cpm"],
        "stroke_rate_spm": report["stroke_rate_spm"],
        "errors_deg": errors,
        "picture": str(picture),
        "page": str(page),
        "seconds": round(time.perf_counter() - start, 2),
    }
    say(f"  done in {summary['seconds']} s")
    say(
        "  next: open the page in a browser; the README's SQL example needs pip install -e '.[sql]', "
        "the notebooks pip install -e '.[notebooks]'"
    )
    return summary


def _ground_library(out: Path, seed: int, say: Callable[[str], None]) -> tuple[list[dict], Path, int]:
    """The ground clips (3 synthetic subjects × lying, hanging, standing × crawl) and their
    library, one version per clip (v3 tagged ``first``): (manifest entries, library, last version)."""
    ground = out / "ground"
    entries = write_library(ground, subjects=3, conditions=GROUND_CONDITIONS, seconds=20, seed=seed)
    say(f"  ground library: {len(entries)} clips (3 subjects × lying, hanging, standing × crawl) in {ground}")
    lib_path = out / "library"
    if lib_path.exists():
        shutil.rmtree(lib_path)
    versions = 0
    for e in entries:
        r = ingest(lib_path, [ground / e["bvh"]], e["condition"], e["subject"], stroke=e["style"])
        versions = r.version
    Store.open(lib_path).tag("first", 3)
    say(
        f"  library: {len(entries)} clips ingested as versions 1–{versions} in {lib_path} (v3 tagged 'first')"
    )
    return entries, lib_path, versions


def _underwater_swim(
    out: Path, seed: int, say: Callable[[str], None]
) -> tuple[SwimParams, SynthClip, Path, Path]:
    """A fourth subject's 30-s underwater crawl and its six simulated WAA-006 sensors:
    (its parameters, the clip, its BVH, its recording)."""
    params: SwimParams = random_subject("crawl", seed=seed * 1000 + 4)
    swim = synthesize(params, "underwater", seconds=30, fps=120, seed=seed * 1000 + 44, subject="S04")
    swim_bvh = out / "swim" / write_clip(swim, out / "swim")["bvh"]
    rec = simulate(swim.motion, "waa006", seed=seed)
    rec_path = write_recording(rec, out / "swim" / "S04_crawl_underwater.imu.parquet")
    say(
        f"  underwater swim: subject S04, {params.stroke_rate:.1f} arm cycles/min, "
        f"{swim.motion.duration:.0f} s → {swim_bvh}"
    )
    say(f"  six sensors simulated (waa006, {rec.rate:.0f} Hz, {rec.n_samples} samples) → {rec_path}")
    return params, swim, swim_bvh, rec_path


def _reconstructions(
    lib: Library, rec_path: Path, truth: Motion, out: Path, say: Callable[[str], None]
) -> tuple[dict, dict]:
    """The swim reconstructed by the hybrid method and by action capture (BVH, Parquet and
    report each), and each one's mean angle error per bone against ``truth`` (deg), as
    read back from its BVH."""
    rec = read_recording(rec_path)
    results, errors = {}, {}
    for method in ("hybrid", "action-capture"):
        res = lib.reconstruct(rec, method=method)
        stem = out / "swim" / f"S04_{method}"
        res.to_bvh(stem.with_suffix(".bvh"))
        res.to_parquet(stem.with_suffix(".parquet"))
        (stem.with_suffix(".report.json")).write_text(json.dumps(res.report, indent=2))
        results[method] = res
        back = read_motion(stem.with_suffix(".bvh"))
        frames = np.clip(np.searchsorted(back.t, truth.t - truth.t[0]), 0, back.n_frames - 1)
        err = np.degrees(quat_angle(back.rotations[frames], truth.rotations)).mean(axis=0)
        errors[method] = {b: round(float(x), 2) for b, x in zip(BONES, err, strict=True)}
    say(f"  reconstructed S04 from six sensors → {out / 'swim'}/S04_hybrid.bvh (+ .parquet, .report.json)")
    say("  mean angle error per bone vs the true swim (degrees):")
    say(f"    {'bone':<12}{'hybrid':>8}{'action capture':>16}")
    for b in BONES:
        say(f"    {b:<12}{errors['hybrid'][b]:>8.1f}{errors['action-capture'][b]:>16.1f}")
    return results, errors
