"""The commands that read a recording against a library: ``query`` (its matches),
``reconstruct`` (the whole body), ``analyse`` (laps and styles) and ``calibrate`` (sensor
mountings from a still pose)."""

from __future__ import annotations

import argparse
import json

from ..core.body import PARTS
from ..core.params import add_arguments, from_namespace
from .common import (
    Command,
    Result,
    check_outputs,
    format_options,
    json_option,
    policy,
    policy_option,
    read_rec,
    recording_options,
    version_arg,
    version_option,
)

__all__ = ["COMMANDS"]


def _library(args: argparse.Namespace):
    from ..query import Library

    return Library(args.library, version=version_arg(args.version), mmap=getattr(args, "mmap", False))


# ----------------------------------------------------------------------------- query


def _query(args: argparse.Namespace) -> Result:
    lib = _library(args)
    out = Result()
    rec = read_rec(args, out.warnings)
    matches = lib.query(rec, part=args.part, k=args.k, policy=policy(args))
    out.data = {
        "library": str(args.library),
        "version": lib.version,
        "recording": str(args.recording),
        "parts": {p: [[m.to_json() for m in row] for row in rows] for p, rows in matches.items()},
    }
    for part, rows in matches.items():
        out.lines.append(f"{part}: {len(rows)} segments")
        for row in (r for r in rows if r):
            q = row[0].query
            best = ", ".join(f"{m.subject}/{m.condition} d={m.distance:.3f}" for m in row)
            out.lines.append(f"  {q.t0:7.2f}–{q.t1:7.2f} s  {best}")
    return out


def _query_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("--part", default=None, choices=list(PARTS), help="one part (default: all with a sensor)")
    p.add_argument("--k", type=int, default=5, help="matches per segment, 1–100 (default 5)")


# ----------------------------------------------------------------------- reconstruct


def _reconstruct(args: argparse.Namespace) -> Result:
    from ..core.atomic import atomic_write_text
    from ..query import RECONSTRUCT_PARAMS, ReconstructOptions
    from ..query.report import report_text
    from ..query.result import DISTANCE_PER_STROKE, bvh_rig

    values = from_namespace(RECONSTRUCT_PARAMS, args)
    if args.no_blend:
        values["blend"] = 0.0
    opts = ReconstructOptions(**values, policy=policy(args))
    check_outputs([args.out, args.parquet, args.report], [args.recording])
    rig = bvh_rig(args.rig)  # refused before the work
    DISTANCE_PER_STROKE.check(args.distance_per_stroke)
    lib = _library(args)
    out = Result()
    rec = read_rec(args, out.warnings)
    res = lib.reconstruct(rec, opts)
    wrote = [str(res.to_bvh(args.out, rig=rig, distance_per_stroke=args.distance_per_stroke))]
    if args.parquet:
        wrote.append(str(res.to_parquet(args.parquet)))
    if args.report:
        wrote.append(str(atomic_write_text(args.report, json.dumps(res.report, indent=2))))
    r = res.report
    out.warnings += r["warnings"]  # each once, on stderr
    out.data = {"wrote": wrote, "report": r}
    out.lines = [
        f"{args.recording} → {', '.join(wrote)}",
        f"  library {args.library} v{r['library_version']}, method {opts.method}, {len(res.t)} frames",
        *(f"  {part:<6} {info['source']}, {_segments(info)}" for part, info in r["parts"].items()),
        *(f"  {line}" for line in report_text(r)),
    ]
    return out


def _segments(info: dict) -> str:
    """A part's segments and its match confidence, as the summary shows them."""
    text = f"{info['segments']} segments"
    if info.get("partial_segments"):
        text += f" + {info['partial_segments']} partial"
    c = info.get("confidence_median")
    return text + (
        f", confidence {c:.2f}" if c is not None else ", confidence unknown" if info["segments"] else ""
    )


def _reconstruct_args(p: argparse.ArgumentParser) -> None:
    from ..query import RECONSTRUCT_PARAMS
    from ..query.result import DISTANCE_PER_STROKE

    p.add_argument("--out", required=True, help="output BVH")
    p.add_argument(
        "--rig",
        default="mocapdb",
        help="rig of the output BVH: mocapdb (canonical, default), cmu-mb, mixamo, cmu-3dsmax or a .toml "
        "profile (its joint names and standing T-pose rest, +Y up: retargets like any mocap file)",
    )
    add_arguments(p, [DISTANCE_PER_STROKE])
    p.add_argument("--parquet", default=None, help="also write the reconstruction contract here")
    p.add_argument("--report", default=None, help="also write the JSON report here")
    add_arguments(p, RECONSTRUCT_PARAMS.values())
    p.add_argument("--no-blend", action="store_true", help="the seed's raw per-segment result (--blend 0)")


# --------------------------------------------------------------------------- analyse


def _analyse(args: argparse.Namespace) -> Result:
    from ..analysis.analyse import ANALYSE_PARAMS, analyse
    from ..query.report import counts_text

    lib = _library(args)
    res = Result()
    rec = read_rec(args, res.warnings)
    out = analyse(lib, rec, **from_namespace(ANALYSE_PARAMS, args))
    res.data = out
    res.lines.append(f"{args.recording}: {counts_text(out)}")
    for i, lap in enumerate(out["laps"], 1):
        rate = f"{lap['stroke_rate_spm']} strokes/min" if lap["stroke_rate_spm"] else "rate not measured"
        dps = f", {lap['distance_per_stroke_m']} m a stroke" if lap.get("distance_per_stroke_m") else ""
        share = f" ({100 * lap['vote_share']:.0f}% of its strokes)" if lap["vote_share"] else ""
        span = f"{lap['t0']:.1f}–{lap['t1']:.1f} s"
        res.lines.append(f"  lap {i}: {span} {lap['style']}{share}: {lap['strokes']} strokes, {rate}{dps}")
    for arm, w in out["wrists"].items():
        if w["looks_like"] not in (None, w["read_as"]):
            share = f"{100 * w['other_wrist_share']:.0f}%"
            said = "styles read so" if w["styles_from"] != w["read_as"] else "styles read as --wrist said"
            res.lines.append(
                f"  {arm}: {share} of its strokes look like the {w['looks_like']} wrist's: {said}"
            )
    info = out["library"]
    res.lines.append(
        f"  styles from {info['recorded_segments']} labelled strokes of {', '.join(info['subjects'])}"
    )
    return res


def _analyse_args(p: argparse.ArgumentParser) -> None:
    from ..analysis.analyse import ANALYSE_PARAMS

    add_arguments(p, ANALYSE_PARAMS.values())


# ------------------------------------------------------------------------- calibrate


def _calibrate(args: argparse.Namespace) -> Result:
    from ..core.atomic import atomic_write_text
    from ..io.calibration import calibrate_mounting

    check_outputs([args.out], [args.recording])
    res = Result()
    rec = read_rec(args, res.warnings)
    cal = calibrate_mounting(rec, pose=args.pose, prior=args.prior, still_seconds=args.still)
    res.data = cal.to_json()
    if args.out:
        atomic_write_text(args.out, json.dumps(res.data, indent=2))
    res.lines = [
        f"{args.recording}: {args.pose} pose held {cal.still[0]:.2f}–{cal.still[1]:.2f} s",
        *(f"  {s:<8} rotation {[round(x, 4) for x in m['rotation']]}" for s, m in cal.mounting.items()),
        *(f"  note: {n}" for n in cal.notes),
    ]
    if args.out:
        res.lines.append(f"  → {args.out} (use with --mounting {args.out})")
    return res


def _calibrate_args(p: argparse.ArgumentParser) -> None:
    from ..io.calibration import CALIBRATE_PARAMS

    p.add_argument("recording", help="IMU recording that starts with the pose held still")
    add_arguments(p, CALIBRATE_PARAMS.values())
    p.add_argument("--out", default=None, help="write the mounting JSON here (for --mounting)")
    format_options(p, mounting=False)


COMMANDS = {
    "calibrate": Command(
        "calibrate",
        _calibrate,
        "estimate sensor mountings from a still pose at the start of a recording",
        "From gravity during the first still period, held in a known pose (still: standing, arms "
        "at the sides; tpose: standing, arms out), estimate each sensor's mounting rotation. "
        "Gravity fixes two of its three axes; the turn about each bone's up axis is the prior's, "
        "and the output says so.",
        "mocapdb calibrate swim.csv --pose still --out mounting.json\n"
        "  mocapdb reconstruct lib swim.csv --mounting mounting.json --out swim.bvh",
        _calibrate_args,
        (json_option,),
    ),
    "analyse": Command(
        "analyse",
        _analyse,
        "laps, turns and per-lap style, strokes and rates of a recording",
        "Find the swimming bouts, turns and laps of a recording from its wrist signal (not its "
        "labels), and per lap its style (the vote of its strokes against the library's labelled "
        "recordings), strokes and rates; with --pool-length the distance per stroke.",
        "mocapdb ingest lib rec/*.csv --format brunner2019 --subject swimmer2\n"
        "  mocapdb analyse lib swim.csv --format brunner2019 --pool-length 25 --json",
        _analyse_args,
        (recording_options, version_option, json_option),
    ),
    "query": Command(
        "query",
        _query,
        "segment a recording and list the best library matches",
        "Segment an IMU recording per stroke and kick and list the k best library segments of "
        "each, under the condition policy.",
        "mocapdb query lib swim.parquet --part l_arm --k 5 --json",
        _query_args,
        (recording_options, version_option, policy_option, json_option),
    ),
    "reconstruct": Command(
        "reconstruct",
        _reconstruct,
        "reconstruct the whole body from a recording",
        "Reconstruct all 14 bones from a recording and the library (Takahashi & Kuriyama 2011's "
        "hybrid method, or action capture); write BVH, optionally the Parquet contract and a JSON report.",
        "mocapdb reconstruct lib swim.parquet --out swim.bvh --parquet swim.recon.parquet "
        "--report report.json",
        _reconstruct_args,
        (recording_options, version_option, policy_option, json_option),
    ),
}
