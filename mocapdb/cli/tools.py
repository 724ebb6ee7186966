"""The commands of single files and built-in data: ``info`` (a BVH file), ``synth`` (the
synthetic swimmer), ``simulate`` (virtual sensors), ``render`` (pictures) and ``demo``."""

from __future__ import annotations

import argparse
from pathlib import Path

from ..core.params import add_arguments, from_namespace
from .common import (
    Command,
    Result,
    check_output_dir,
    check_outputs,
    check_page_name,
    json_option,
    progress,
    rig_option,
    scale_option,
    seed_option,
    version_arg,
)

__all__ = ["COMMANDS"]


# ------------------------------------------------------------------------------ info


def _info(args: argparse.Namespace) -> Result:
    from ..io.motion import bvh_summary

    if Path(args.file).is_dir() and (Path(args.file) / "_mocapdb").is_dir():
        return _library_info(args)
    info = bvh_summary(args.file, rig=args.rig, scale=args.scale)
    chosen = "chosen automatically" if info["rig_chosen_by"] == "auto" else "as given"
    lines = [
        info["file"],
        f"  rig        {info['rig']} ({chosen})",
        f"  frames     {info['frames']} at {info['fps']:.3f} fps, {info['duration_s']:.3f} s",
        f"  unit       {info['unit']} ({info['metres_per_unit']:.6g} m per unit), "
        f"height proxy {info['height_m']:.3f} m",
        "  bones (m)",
        *(f"    {b:<12} {x:.4f}" for b, x in info["bone_lengths_m"].items()),
        f"  unmapped   {', '.join(info['unmapped_joints']) or '(none)'}",
    ]
    return Result(info, lines)


def _library_info(args: argparse.Namespace) -> Result:
    from ..library.store import Store
    from ..library.summary import library_summary

    s = library_summary(Store.open(args.file), version_arg(args.version))
    tags = ", ".join(f"{t}=v{v}" for t, v in s["tags"].items()) or "none"
    lines = [
        f"{s['library']}: version {s['version']} of {s['latest_version']} (tags: {tags}), {s['created']}",
        f"  clips      {s['clips']} of {len(s['subjects'])} subject(s): "
        + ", ".join(f"{k} {v}" for k, v in s["clips_by_condition"].items()),
        "  strokes    " + ", ".join(f"{k} {v}" for k, v in s["clips_by_stroke"].items()),
        f"  motion     {s['motion_frames']} frames, {s['motion_seconds']:.1f} s",
        f"  segments   {s['segments']}: "
        + "; ".join(
            f"{p} " + ", ".join(f"{c} {n}" for c, n in by.items()) for p, by in s["segments_by_part"].items()
        ),
    ]
    if s["indexes_problem"]:
        lines.append(f"  indexes    {s['indexes_problem']}")
    for e in s["indexes"]:
        r = e["recall@1"]
        lines.append(
            f"  index      {e['part']:<6} {e['condition']:<9} {e['kind']:<6} {e['segments']:>7} segments"
            + (f", recall@1 {r:.3f}" if r is not None else "")
            + ("" if e["confidence_calibrated"] else ", confidence not calibrated")
        )
    m = s["style_model"]
    if m:
        lines.append(
            f"  style      {m['segments']} labelled strokes of {len(m['subjects'])} subject(s) ({m['file']})"
        )
    lines.append(f"  disk       {s['disk_bytes'] / 1e6:.1f} MB")
    return Result(s, lines)


def _info_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("file", help="BVH file, or a library directory (a summary of what it holds)")
    p.add_argument("--version", default=None, help="of a library: the version or tag (default latest)")


# ----------------------------------------------------------------------------- synth


def _synth(args: argparse.Namespace) -> Result:
    from ..synth.library import SYNTH_PARAMS, SynthOptions, write_library

    opts = SynthOptions(**from_namespace(SYNTH_PARAMS, args))
    check_output_dir(args.out)
    n = opts.subjects * len(opts.styles) * len(opts.conditions)
    entries = write_library(args.out, opts, progress=progress(n, "synth"))
    lines = [
        f"{Path(args.out) / e['bvh']}  {e['frames']} frames  {e['subject']} {e['style']} {e['condition']}"
        for e in entries
    ]
    lines.append(f"{len(entries)} clips, manifest {Path(args.out) / 'manifest.json'}")
    return Result({"out": str(args.out), "clips": entries}, lines)


def _synth_args(p: argparse.ArgumentParser) -> None:
    from ..synth.library import SYNTH_PARAMS

    p.add_argument("--out", required=True, type=Path, help="output directory")
    add_arguments(p, (v for k, v in SYNTH_PARAMS.items() if k != "seed"))


# -------------------------------------------------------------------------- simulate


def _simulate(args: argparse.Namespace) -> Result:
    from ..io.motion import read_motion
    from ..io.recording_files import recording_outputs, write_recording
    from ..signals.simulate import SIMULATE_PARAMS, SimulateOptions

    opts = SimulateOptions(**from_namespace(SIMULATE_PARAMS, args))
    out = Path(args.out)
    check_outputs(recording_outputs(out), [args.motion])
    rec = opts.run(read_motion(args.motion, rig=args.rig))
    write_recording(rec, out)
    info = {
        "motion": str(args.motion),
        "out": str(out),
        "device": opts.device,
        "rate": rec.rate,
        "samples": rec.n_samples,
        "sensors": list(rec.sensors),
        "seconds": round(float(rec.t[-1] - rec.t[0]), 4),
    }
    line = (
        f"{out}: {rec.n_samples} samples at {rec.rate:g} Hz of {', '.join(rec.sensors)} "
        f"({opts.device}) from {args.motion}"
    )
    return Result(info, [line])


def _simulate_args(p: argparse.ArgumentParser) -> None:
    from ..signals.simulate import SIMULATE_PARAMS

    p.add_argument("motion", help="BVH file")
    p.add_argument("--out", required=True, help="output recording, .parquet or .csv")
    add_arguments(p, (v for k, v in SIMULATE_PARAMS.items() if k != "seed"))


# ---------------------------------------------------------------------------- render


def _render(args: argparse.Namespace) -> Result:
    from ..io.motion import read_motion
    from ..viz.figures import RENDER_PARAMS, RenderOptions, render

    opts = RenderOptions(**from_namespace(RENDER_PARAMS, args))
    outputs = check_outputs(
        [args.png, args.gif], [args.motion, *([args.confidence] if args.confidence else [])]
    )
    if not outputs:
        return Result(error="give --gif FILE and/or --png FILE")
    if args.confidence and not args.png:
        return Result(error="--confidence draws under the --png strip: give --png FILE too")
    confidence = None
    if args.confidence:
        from ..query.result import read_confidence

        confidence = read_confidence(args.confidence)
    motion = read_motion(args.motion, rig=args.rig, scale=args.scale)
    if confidence is not None:
        span, frame = float(confidence[0][-1] - confidence[0][0]), 1.0 / motion.fps
        length = float(motion.t[-1] - motion.t[0]) if len(motion.t) else 0.0
        if abs(span - length) > 1.5 * frame + 1e-6:
            return Result(
                error=f"{args.confidence}: covers {span:.2f} s, the BVH {length:.2f} s: "
                "not the reconstruction this BVH was written from"
            )
    wrote = render(
        motion,
        opts,
        png=args.png,
        gif=args.gif,
        progress=progress(0, "render", "frame"),
        confidence=confidence,
    )
    return Result({"wrote": [str(w) for w in wrote]}, ["wrote " + ", ".join(map(str, wrote))])


def _render_args(p: argparse.ArgumentParser) -> None:
    from ..viz.figures import RENDER_PARAMS

    p.add_argument("motion", help="BVH file")
    p.add_argument("--gif", default=None, help="write an animated GIF here")
    p.add_argument("--png", default=None, help="write a stick-figure strip here")
    p.add_argument(
        "--confidence",
        default=None,
        metavar="PARQUET",
        help="a reconstruction's Parquet (reconstruct --parquet): draw its per-frame match "
        "confidence under the --png strip",
    )
    add_arguments(p, RENDER_PARAMS.values())


# ------------------------------------------------------------------------------ view


def _view(args: argparse.Namespace) -> Result:
    from ..viz.page import PAGE_FPS, build_page, write_page

    check_page_name(args.out)
    ins = [*args.motion, *([args.truth] if args.truth else []), *([args.report] if args.report else [])]
    check_outputs([args.out], ins)
    PAGE_FPS.check(args.fps)
    names = [n.strip() for n in args.names.split(",")] if args.names else None
    page = build_page(
        args.motion,
        truth=args.truth,
        report=args.report,
        names=names,
        fps=args.fps,
        title=args.title or "",
        condition=args.condition,
        rig=args.rig,
        scale=args.scale,
    )
    wrote = write_page(args.out, page)
    size = wrote.stat().st_size / 1e6
    return Result({"wrote": str(wrote), "bytes": wrote.stat().st_size}, [f"wrote {wrote} ({size:.1f} MB)"])


def _view_args(p: argparse.ArgumentParser) -> None:
    from ..core.body import CONDITIONS
    from ..viz.page import PAGE_FPS

    p.add_argument(
        "motion",
        nargs="+",
        help="reconstructions (.parquet from reconstruct --parquet, with their report) or motions (.bvh), "
        "drawn overlaid",
    )
    p.add_argument("--out", required=True, help="the page to write (.html)")
    p.add_argument(
        "--truth", default=None, help="a true motion (.bvh or .parquet): drawn too, the others scored"
    )
    p.add_argument(
        "--condition",
        default="underwater",
        choices=list(CONDITIONS),
        help="how a BVH truth was captured, to align it into the swim frame as eval does "
        "(default underwater)",
    )
    p.add_argument("--report", default=None, help="a JSON report (default: the first reconstruction's own)")
    p.add_argument("--names", default=None, help="comma list: a legend name per motion (default: the method)")
    p.add_argument("--title", default=None, help="the page's title")
    add_arguments(p, [PAGE_FPS])


# ------------------------------------------------------------------------------ demo


def _demo(args: argparse.Namespace) -> Result:
    from ..analysis.demo import run_demo

    log = None if args.json else print  # the demo tells its steps as it goes
    return Result(run_demo(check_output_dir(args.out), seed=args.seed, log=log))


def _demo_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("--out", default="demo-out", help="output directory (default: demo-out)")


COMMANDS = {
    "info": Command(
        "info",
        _info,
        "summarise a BVH file (rig, frames, fps, unit, bone lengths) or a library",
        "Read a BVH file onto the canonical skeleton and summarise it; or summarise a library: its "
        "clips, motion, segments per part, indexes and style model at a version.",
        "mocapdb info 131_01.bvh\n  mocapdb info take.bvh --rig my_rig.toml --scale cm --json\n"
        "  mocapdb info lib --version 3",
        _info_args,
        (rig_option, scale_option, json_option),
    ),
    "synth": Command(
        "synth",
        _synth,
        "synthesise swimmers: BVH + true labels + manifest",
        "Synthesise subjects × styles × conditions with the parametric swimmer.",
        "mocapdb synth --out lib --subjects 3 --styles crawl --conditions lying,hanging,standing --seed 1",
        _synth_args,
        (seed_option, json_option),
    ),
    "simulate": Command(
        "simulate",
        _simulate,
        "simulate the six inertial sensors on a BVH motion",
        "Simulate virtual sensors (gyro, accelerometer) on a BVH file and write an IMU recording "
        "in the contract layout.",
        "mocapdb simulate swim.bvh --out swim.parquet --rate 333 --device waa006 --seed 1",
        _simulate_args,
        (rig_option, seed_option, json_option),
    ),
    "render": Command(
        "render",
        _render,
        "draw a BVH motion: stick-figure strip (PNG) or animation (GIF)",
        "Render a BVH motion of any rig (mapped onto the canonical skeleton) as a PNG strip of "
        "stick figures (side and front) spread over the whole take, or an animated GIF.",
        "mocapdb render swim.bvh --gif swim.gif --png swim.png",
        _render_args,
        (rig_option, scale_option, json_option),
    ),
    "view": Command(
        "view",
        _view,
        "the session page: one HTML file to look at a swim in a browser",
        "Write one self-contained HTML page (opens from disk, no server, no network) of one or more "
        "reconstructions: the body animated in 3D (orbit, zoom, play, scrub, speed, follow), several "
        "overlaid with a legend, over time-aligned strips of each part's match confidence and "
        "stroke or kick segments, laps, turns and rests, the per-bone error against a --truth, a "
        "laps table with the stroke rate per lap, and each segment's evidence (library clip, "
        "subject, distance, confidence). Click a strip or a table row to go there.",
        "mocapdb view swim.recon.parquet --out swim.html\n"
        "  mocapdb view hybrid.parquet action.parquet --truth swim.bvh --out compare.html",
        _view_args,
        (rig_option, scale_option, json_option),
    ),
    "demo": Command(
        "demo",
        _demo,
        "run the main job on built-in synthetic data",
        "The built-in demo: synthesise a small ground library and an underwater swim, simulate "
        "its sensors, read everything back and draw it.",
        "mocapdb demo --out demo-out",
        _demo_args,
        (seed_option, json_option),
    ),
}
