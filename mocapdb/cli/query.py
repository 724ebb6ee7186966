"""The commands that read a recording against a library: ``query`` (its matches),
``reconstruct`` (the whole body), ``analyse`` (laps and styles) and ``calibrate`` (sensor
mountings from a still pose)."""

from __future__ import annotations

import argparse
import json
from dataclasses import fields, replace
from pathlib import Path

from ..core.body import PARTS
from ..core.errors import InputError
from ..core.params import add_arguments, from_namespace
from .common import (
    Command,
    Result,
    check_csv_name,
    check_outputs,
    check_page_name,
    format_options,
    json_option,
    policy,
    policy_option,
    progress,
    read_options,
    read_rec,
    recording_options,
    recordings_options,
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
    from ..query import RECONSTRUCT_PARAMS, ReconstructOptions
    from ..query.batch import reconstruct_file
    from ..query.library import check_rig_for
    from ..query.result import DISTANCE_PER_STROKE, bvh_rig

    values = from_namespace(RECONSTRUCT_PARAMS, args)
    if args.no_blend:
        values["blend"] = 0.0
    opts = ReconstructOptions(**values, policy=policy(args))  # checked before any work
    _check_executor(args)
    many = len(args.recording) > 1 or args.out_dir is not None
    outputs = _planned_outputs(args, many)
    rig = bvh_rig(args.rig)  # refused before the work
    check_rig_for(outputs[0]["bvh"], rig)
    DISTANCE_PER_STROKE.check(args.distance_per_stroke)
    _library(args)  # a library that cannot be opened is refused before the work
    options = {f.name: getattr(opts, f.name) for f in fields(opts)}
    for o in outputs:
        o.update(rig=rig, dps=args.distance_per_stroke)
    if many:
        try:
            Path(args.out_dir).mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise InputError(f"cannot make the output folder ({exc.strerror})", args.out_dir) from None
    version = version_arg(args.version)
    work = [
        (args.library, version, r, read_options(args), options, o, args.mmap)
        for r, o in zip(args.recording, outputs, strict=True)
    ]
    scratch = None
    if args.html and not many and not args.parquet:  # the page is made from the Parquet
        scratch = _scratch_parquet(args.html)
        outputs[0]["parquet"] = scratch
    try:
        done = _run(reconstruct_file, work, args, "reconstruct")
        if scratch is not None and done[0].error and scratch in done[0].error:  # name what the user named
            done[0] = replace(done[0], error=done[0].error.replace(scratch, f"{args.html} (its data)"))
        for d, o in zip(done, outputs, strict=True):
            if d.error is None and o.get("html"):
                _page(d, o, scratch)
    finally:
        if scratch is not None:
            Path(scratch).unlink(missing_ok=True)
    if args.csv and any(d.error is None for d in done):
        _segments_csv(args.csv, done)
    return _reconstructions(done, args, opts) if many else _one_reconstruction(done[0], args, opts)


#: The columns of ``reconstruct --csv``: one row per segment of every part.
SEGMENT_COLUMNS = (
    "recording",
    "part",
    "segment",
    "t0",
    "t1",
    "partial",
    "lap",
    "segment_id",
    "clip_id",
    "subject",
    "condition",
    "stroke",
    "distance",
    "confidence",
)


def _segments_csv(path: str, done: list) -> None:
    """One row per segment of every part of every recording reconstructed: its span, the
    lap it lies in (by its middle; empty outside every lap) and its match's evidence."""
    rows = []
    for d in (d for d in done if d.error is None):
        report = d.data["report"]
        laps = report.get("laps", [])
        for part, info in report["parts"].items():
            for i, m in enumerate(info.get("matches", []), 1):
                mid = (m["t0"] + m["t1"]) / 2
                lap = next((k for k, lp in enumerate(laps, 1) if lp["t0"] <= mid <= lp["t1"]), None)
                rows.append({**m, "recording": d.path, "part": part, "segment": i, "lap": lap})
    _write_csv(path, SEGMENT_COLUMNS, rows)


def _write_csv(path: str, columns: tuple[str, ...], rows: list[dict]) -> None:
    """``rows`` as CSV with ``columns`` (empty where a value is unknown), atomically."""
    import csv
    import io

    from ..core.atomic import atomic_write_text

    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=columns, extrasaction="ignore", lineterminator="\n")
    writer.writeheader()
    writer.writerows({k: r.get(k) for k in columns} for r in rows)
    atomic_write_text(path, buf.getvalue())


def _scratch_parquet(html: str | Path) -> str:
    """A temporary path beside the page ``html`` for the reconstruction's Parquet that the
    page is made from, when its own was not asked for (removed after)."""
    import os
    import tempfile

    try:
        fd, name = tempfile.mkstemp(prefix=f".{Path(html).name}.", suffix=".parquet", dir=Path(html).parent)
    except OSError as exc:
        raise InputError(f"cannot write there ({exc.strerror})", html) from None
    os.close(fd)
    return name


def _page(done, outputs: dict, scratch: str | None) -> None:
    """Write the session page of one reconstruction (``outputs["html"]``) from its Parquet;
    a scratch Parquet is not named among what was written."""
    from ..viz.page import build_page, write_page

    page = build_page(
        [outputs["parquet"]], report=done.data["report"], title=f"mocapdb · {Path(done.path).name}"
    )
    wrote = [w for w in done.data["wrote"] if w != str(scratch)]
    done.data["wrote"] = [*wrote, str(write_page(outputs["html"], page))]


def _planned_outputs(args: argparse.Namespace, many: bool) -> list[dict]:
    """Per recording, the files ``reconstruct`` writes (``bvh``, ``parquet``, ``report``,
    ``html``), each refused before any work when it cannot be written (see
    :func:`~.common.check_outputs`); ``--csv`` too."""
    from ..query.batch import output_names
    from ..query.library import MOTION_FORMATS

    if many:
        if args.out_dir is None:
            raise InputError("many recordings need --out-dir DIR (one --out is for one recording)")
        if args.out or args.parquet or args.report or isinstance(args.html, str):
            raise InputError(
                "--out-dir names every output: leave out --out, --parquet and --report (and give --html "
                "without a file name for NAME.html)"
            )
        out_dir = Path(args.out_dir)
        if out_dir.exists() and not out_dir.is_dir():
            raise InputError("--out-dir is a file, not a folder", out_dir)
        outputs = output_names(args.recording, args.out_dir, html=bool(args.html))
        check_outputs([out_dir / "x", *(p for o in outputs for p in o.values()), args.csv], args.recording)
    else:
        if args.out is None:
            raise InputError("give --out FILE.bvh (or --out-dir DIR)")
        if args.html is True:
            raise InputError("give the page's file: --html FILE.html")
        outputs = [{"bvh": args.out, "parquet": args.parquet, "report": args.report, "html": args.html}]
        check_outputs([*outputs[0].values(), args.csv], args.recording)
        if Path(args.out).suffix.lower() not in MOTION_FORMATS:  # the format follows the name
            raise InputError(f"--out writes {', '.join(MOTION_FORMATS.values())}: no other format", args.out)
        check_page_name(args.html)
    check_csv_name(args.csv)
    return outputs


def _check_executor(args: argparse.Namespace) -> None:
    from ..query.batch import check_run

    check_run(args.jobs, args.executor, args.scheduler)


def _run(work, items: list[tuple], args: argparse.Namespace, what: str) -> list:
    from ..query.batch import run_many

    return run_many(
        work, items, args.jobs, args.executor, args.scheduler, progress(len(items), what, "recording")
    )


def _one_reconstruction(done, args: argparse.Namespace, opts) -> Result:
    from ..query.report import report_text

    out = Result(warnings=list(done.warnings))
    if done.error is not None:
        out.error = done.error
        return out
    r, wrote, n = done.data["report"], done.data["wrote"], done.data["frames"]
    out.data = done.data
    out.lines = [
        f"{done.path} → {', '.join(wrote)}",
        f"  library {args.library} v{r['library_version']}, method {opts.method}, {n} frames",
        *(f"  {part:<6} {info['source']}, {_segments(info)}" for part, info in r["parts"].items()),
        *(f"  {line}" for line in report_text(r)),
    ]
    return out


def _reconstructions(done: list, args: argparse.Namespace, opts) -> Result:
    out = Result()
    rows = []
    for d in done:
        if d.error is not None:
            out.warnings.append(f"skipped: {d.error}")
            rows.append({"recording": d.path, "error": d.error})
            continue
        out.warnings += [f"{d.path}: {w}" for w in d.warnings]
        r = d.data["report"]
        rows.append({"recording": d.path, **d.data})
        conf = [i["confidence_median"] for i in r["parts"].values() if i.get("confidence_median") is not None]
        low = f", lowest part confidence {min(conf):.2f}" if conf else ""
        out.lines.append(f"{d.path} → {d.data['wrote'][0]} ({d.data['frames']} frames{low})")
    ok = sum(d.error is None for d in done)
    out.lines.append(
        f"{ok} of {len(done)} recordings reconstructed into {args.out_dir} (method {opts.method})"
    )
    out.data = {"recordings": rows}
    if not ok:
        out.error = f"no recording could be reconstructed; first: {done[0].error}"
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

    p.add_argument(
        "--out",
        default=None,
        help="output motion (one recording): FILE.bvh, FILE.glb (glTF 2.0 binary: a skinned body, "
        "metres, +Y up; opens in Blender and three.js), FILE.trc (OpenSim markers at the joints, "
        "for OpenSim's inverse kinematics) or FILE.mot (joint angles, degrees, OpenSim's storage format)",
    )
    p.add_argument(
        "--out-dir",
        default=None,
        help="write NAME.bvh, NAME.recon.parquet and NAME.report.json of each recording here",
    )
    p.add_argument(
        "--rig",
        default="mocapdb",
        help="rig of the output BVH: mocapdb (canonical, default), cmu-mb, mixamo, cmu-3dsmax or a .toml "
        "profile (its joint names and standing T-pose rest, +Y up: retargets like any mocap file)",
    )
    add_arguments(p, [DISTANCE_PER_STROKE])
    p.add_argument("--parquet", default=None, help="also write the reconstruction contract here")
    p.add_argument("--report", default=None, help="also write the JSON report here")
    p.add_argument(
        "--csv",
        default=None,
        metavar="FILE",
        help="also write one row per segment of every part here (.csv): its span, lap, library clip, "
        "subject, distance and confidence",
    )
    p.add_argument(
        "--html",
        nargs="?",
        const=True,
        default=None,
        metavar="FILE",
        help="also write the session page here (one HTML file: the body animated over each part's "
        "confidence, phases and laps; with --out-dir: --html alone writes NAME.html)",
    )
    add_arguments(p, RECONSTRUCT_PARAMS.values())
    p.add_argument(
        "--no-blend",
        action="store_true",
        help="Takahashi & Kuriyama 2011's raw per-segment result (--blend 0)",
    )


# --------------------------------------------------------------------------- analyse


def _analyse(args: argparse.Namespace) -> Result:
    from ..analysis.analyse import ANALYSE_PARAMS
    from ..analysis.batch import analyse_file
    from ..core.params import check

    options = check(ANALYSE_PARAMS, **from_namespace(ANALYSE_PARAMS, args))  # before any work
    _check_executor(args)
    check_outputs([args.csv, args.html], args.recording)
    check_csv_name(args.csv)
    check_page_name(args.html)
    if args.html and len(args.recording) > 1:
        raise InputError("--html writes the page of one recording: give one recording (or run once per file)")
    _library(args)  # a library that cannot be opened is refused before the work
    version = version_arg(args.version)
    work = [(args.library, version, r, read_options(args), options, args.html) for r in args.recording]
    done = _run(analyse_file, work, args, "analyse")
    if args.csv and any(d.error is None for d in done):
        _laps_csv(args.csv, done)
    if len(done) == 1:
        d = done[0]
        return Result(d.data, _analysis_lines(d.path, d.data) if d.data else [], list(d.warnings), d.error)
    res = Result()
    for d in done:
        if d.error is not None:
            res.warnings.append(f"skipped: {d.error}")
        else:
            res.warnings += [f"{d.path}: {w}" for w in d.warnings]
            res.lines += _analysis_lines(d.path, d.data)
    ok = sum(d.error is None for d in done)
    res.lines.append(f"{ok} of {len(done)} recordings analysed")
    res.data = {
        "recordings": [
            {"recording": d.path, **d.data} if d.error is None else {"recording": d.path, "error": d.error}
            for d in done
        ]
    }
    if not ok:
        res.error = f"no recording could be analysed; first: {done[0].error}"
    return res


#: The columns of ``analyse --csv``: one row per lap.
LAP_COLUMNS = (
    "recording",
    "lap",
    "t0",
    "t1",
    "style",
    "style_probability",
    "typicality",
    "unlike",
    "arm_phase",
    "arms_disagree",
    "vote_share",
    "cycles",
    "strokes",
    "cycle_rate_cpm",
    "stroke_rate_spm",
    "distance_per_stroke_m",
)


def _laps_csv(path: str, done: list) -> None:
    """One row per lap of every recording analysed (empty where a value is unknown)."""
    rows = [
        {**lap, "recording": d.path, "lap": i}
        for d in done
        if d.error is None
        for i, lap in enumerate(d.data["laps"], 1)
    ]
    _write_csv(path, LAP_COLUMNS, rows)


def _analysis_lines(path: str, out: dict) -> list[str]:
    """What ``analyse`` prints of one recording's analysis."""
    from ..analysis.analyse import ALTERNATE_PHASE
    from ..query.report import counts_text

    lines = [f"{path}: {counts_text(out)}"]
    for i, lap in enumerate(out["laps"], 1):
        rate = f"{lap['stroke_rate_spm']} strokes/min" if lap["stroke_rate_spm"] else "rate not measured"
        dps = f", {lap['distance_per_stroke_m']} m a stroke" if lap.get("distance_per_stroke_m") else ""
        share = f" ({100 * lap['vote_share']:.0f}% of its strokes)" if lap["vote_share"] else ""
        if lap["style"] is None and lap.get("candidates"):
            why = f"unlike the library, typicality {lap['typicality']:.4f}; " if lap.get("unlike") else ""
            if lap.get("arms_disagree"):
                arms = "alternate" if lap["arm_phase"] > ALTERNATE_PHASE else "pull together"
                why += f"the arms {arms}, {lap['candidates'][0]['style']}'s do not; "
            share = (
                f" ({why or 'unsure: '}"
                + " or ".join(f"{c['style']} {c['probability']:.2f}" for c in lap["candidates"])
                + ")"
            )
        span = f"{lap['t0']:.1f}–{lap['t1']:.1f} s"
        given = lap.get("unlike") or lap.get("arms_disagree")
        style = lap["style"] or ("style not given" if given else "style unsure")
        lines.append(f"  lap {i}: {span} {style}{share}: {lap['strokes']} strokes, {rate}{dps}")
    for arm, w in out["wrists"].items():
        if w["looks_like"] not in (None, w["read_as"]):
            share = f"{100 * w['other_wrist_share']:.0f}%"
            t = w.get("other_wrist_threshold")
            above = "" if t is None else f" (read so above {100 * t:.0f}%)"
            said = "styles read so" if w["styles_from"] != w["read_as"] else "styles read as --wrist said"
            lines.append(
                f"  {arm}: {share} of its strokes look like the {w['looks_like']} wrist's{above}: {said}"
            )
    info = out["library"]
    lines.append(
        f"  styles from {info['recorded_segments']} labelled strokes of {', '.join(info['subjects'])}"
    )
    return lines


def _analyse_args(p: argparse.ArgumentParser) -> None:
    from ..analysis.analyse import ANALYSE_PARAMS

    add_arguments(p, ANALYSE_PARAMS.values())
    p.add_argument("--csv", default=None, help="also write one row per lap of every recording here (.csv)")
    p.add_argument(
        "--html",
        default=None,
        metavar="FILE",
        help="also write the session page of the recording here (laps, turns, rests, styles, each "
        "sensor's angular speed; one recording)",
    )


# ------------------------------------------------------------------------- calibrate


def _calibrate(args: argparse.Namespace) -> Result:
    from ..core.atomic import atomic_write_text
    from ..io.calibration import calibrate_mounting

    check_outputs([args.out], [args.recording])
    res = Result()
    rec = read_rec(args, res.warnings)
    cal = calibrate_mounting(
        rec, pose=args.pose, prior=args.prior, still_seconds=args.still, where=args.recording
    )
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
        (recordings_options, version_option, json_option),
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
        (recordings_options, version_option, policy_option, json_option),
    ),
}
