"""The ``mocapdb`` command.

Exit status: 0 on success, 2 on bad input (one line on stderr naming the file and the
problem), 1 on an internal error (set ``MOCAPDB_DEBUG=1`` for the traceback).

Every command is one row of :data:`COMMANDS` (name, help, example, its own options);
options several commands share (``--json``, ``--version``, ``--seed``, ``--device``,
``--rig``, ``--scale``, ``--policy``, the recording options) are declared once, and
choices come from the vocabulary (:mod:`mocapdb.core.body`) and the parameter tables
(:data:`mocapdb.query.RECONSTRUCT_PARAMS`, :data:`mocapdb.library.kinds.KINDS`), so ``--help``
lists the values a flag takes.

A run builds the options of its own command only, and each command imports the layer it
runs when it runs: ``mocapdb --help`` or ``info`` does not load the store, the query layer
or faiss (``benchmarks/cli_startup.py`` times every command from the shell).
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import traceback
from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from .. import __version__
from ..core.atomic import atomic_write_text
from ..core.body import CLIP_STROKES, CONDITIONS, GROUND_CONDITIONS, PARTS, SENSORS, STROKES
from ..core.errors import InputError
from ..core.params import add_arguments
from ..core.skeleton import BONES
from ..io.bvh import read_bvh
from ..io.calibration import POSES, calibrate_mounting
from ..io.columns import FORMATS, column_map
from ..io.motion import UNITS, detect_scale, named_profile, read_motion, resolve_profile, to_motion
from ..io.recording_files import read_recording, write_recording
from ..io.retarget import rig_layout

__all__ = ["COMMANDS", "build_parser", "main"]


class _Parser(argparse.ArgumentParser):
    """An ArgumentParser whose usage errors exit 2 with a single line."""

    def error(self, message: str) -> None:  # type: ignore[override]
        self.exit(2, f"{self.prog}: error: {message}\n")


def _formatter(prog: str) -> argparse.HelpFormatter:
    return argparse.RawDescriptionHelpFormatter(prog, max_help_position=32)


def _scale_arg(text: str) -> float | str:
    try:
        return float(text)
    except ValueError:
        return text


def _check_outputs(outputs: list[Path], inputs: Sequence[str | Path] = ()) -> None:
    """Refuse, before anything is written, an output that is a directory, that repeats
    another output, or that is one of the ``inputs``."""
    seen: set[Path] = set()
    ins = {Path(p).resolve() for p in inputs}
    for out in outputs:
        real = out.resolve()
        if out.is_dir():
            raise InputError("is a directory, not an output file", out)
        if real in ins:
            raise InputError("output would overwrite an input of this command", out)
        if real in seen:
            raise InputError("named twice as an output", out)
        seen.add(real)


def _cmd_info(args: argparse.Namespace) -> int:
    bvh = read_bvh(args.file)
    profile = resolve_profile(args.rig, bvh)
    if args.scale == "auto":
        scale, unit = detect_scale(bvh, profile)
    elif isinstance(args.scale, str):
        if args.scale not in UNITS:
            raise InputError(f"unknown unit {args.scale!r}; use one of {', '.join(UNITS)}", args.file)
        scale, unit = UNITS[args.scale], args.scale
    else:
        scale, unit = float(args.scale), "given"
    motion = to_motion(bvh.head(1), profile, scale)  # the skeleton: every frame was read and checked
    info = {
        "file": str(args.file),
        "rig": profile.name,
        "rig_chosen_by": "auto" if args.rig == "auto" else "user",
        "joints": len(bvh.names),
        "frames": bvh.n_frames,
        "fps": round(bvh.fps, 6),
        "duration_s": round(bvh.n_frames * bvh.frame_time, 6),  # first to last frame plus one period
        "unit": unit,
        "metres_per_unit": scale,
        "height_m": round(motion.skeleton.height, 4),
        "bone_lengths_m": {
            b: round(float(x), 4) for b, x in zip(BONES, motion.skeleton.lengths, strict=True)
        },
        "unmapped_joints": list(motion.unmapped),
    }
    if args.json:
        print(json.dumps(info, indent=2))
        return 0
    print(f"{info['file']}")
    print(f"  rig        {profile.name} ({'chosen automatically' if args.rig == 'auto' else 'as given'})")
    print(f"  frames     {info['frames']} at {bvh.fps:.3f} fps, {info['duration_s']:.3f} s")
    print(f"  unit       {unit} ({scale:.6g} m per unit), height proxy {motion.skeleton.height:.3f} m")
    print("  bones (m)")
    for b, x in info["bone_lengths_m"].items():
        print(f"    {b:<12} {x:.4f}")
    print(f"  unmapped   {', '.join(motion.unmapped) or '(none)'}")
    return 0


def _csv_list(text: str) -> tuple[str, ...]:
    return tuple(x.strip() for x in text.split(",") if x.strip())


def _progress(total: int, desc: str, unit: str = "clip"):
    """A tqdm bar on a terminal, nothing when piped; returns a callback (done, total, name)."""
    if not sys.stderr.isatty():
        return None
    from tqdm import tqdm

    bar = tqdm(total=total, desc=desc, unit=unit, leave=False)

    def update(done: int, _total: int, name: str) -> None:
        if bar.total != _total:
            bar.total = _total
        bar.set_postfix_str(name)
        bar.update(done - bar.n)
        if done >= _total:
            bar.close()

    return update


def _cmd_synth(args: argparse.Namespace) -> int:
    from ..synth.library import write_library

    styles, conditions = _csv_list(args.styles), _csv_list(args.conditions)
    for value, allowed, what in ((styles, STROKES, "style"), (conditions, CONDITIONS, "condition")):
        bad = [v for v in value if v not in allowed]
        if bad or not value:
            raise InputError(f"unknown {what} {', '.join(bad) or '(none)'}; choose from {', '.join(allowed)}")
    if args.subjects < 1:
        raise InputError(f"--subjects must be at least 1, got {args.subjects}")
    if not 1 <= args.seconds <= 3600:
        raise InputError(f"--seconds must be 1–3600, got {args.seconds}")
    if not 10 <= args.fps <= 1000:
        raise InputError(f"--fps must be 10–1000, got {args.fps}")
    n = args.subjects * len(styles) * len(conditions)
    entries = write_library(
        args.out,
        subjects=args.subjects,
        styles=styles,
        conditions=conditions,
        seconds=args.seconds,
        fps=args.fps,
        seed=args.seed,
        progress=_progress(n, "synth"),
        spread=args.spread,
    )
    if args.json:
        print(json.dumps({"out": str(args.out), "clips": entries}, indent=2))
    else:
        for e in entries:
            what = f"{e['subject']} {e['style']} {e['condition']}"
            print(f"{Path(args.out) / e['bvh']}  {e['frames']} frames  {what}")
        print(f"{len(entries)} clips, manifest {Path(args.out) / 'manifest.json'}")
    return 0


def _cmd_simulate(args: argparse.Namespace) -> int:
    from ..signals.simulate import DEVICES, simulate

    out = Path(args.out)
    if out.suffix not in (".parquet", ".csv"):
        raise InputError("output must end in .parquet or .csv", out)
    _check_outputs(
        [out, *([out.with_name(out.name + ".json")] if out.suffix == ".csv" else [])], [args.motion]
    )
    sensors = _csv_list(args.sensors) if args.sensors else tuple(SENSORS)
    bad = [s for s in sensors if s not in SENSORS]
    if bad:
        raise InputError(f"unknown sensors {', '.join(bad)}; sensors are {', '.join(SENSORS)}")
    if not 1 <= args.rate <= 10_000:
        raise InputError(f"--rate must be 1–10000 Hz, got {args.rate}")
    device = DEVICES[args.device]
    switches = {
        "acc_noise": 0.0 if args.no_noise else device.acc_noise,
        "gyro_noise": 0.0 if args.no_noise else device.gyro_noise,
        "acc_bias": 0.0 if args.no_bias else device.acc_bias,
        "gyro_bias": 0.0 if args.no_bias else device.gyro_bias,
        "gyro_drift": 0.0 if args.no_bias else device.gyro_drift,
        "misalignment_deg": 0.0 if args.no_misalignment else device.misalignment_deg,
        "drop_rate": args.drop,
    }
    if not 0 <= args.drop < 0.5:
        raise InputError(f"--drop must be in [0, 0.5), got {args.drop}")
    device = replace(device, **switches)
    motion = read_motion(args.motion, rig=args.rig)
    rec = simulate(motion, device, sensors=tuple(sensors), rate=args.rate, seed=args.seed)
    write_recording(rec, out)
    info = {
        "motion": str(args.motion),
        "out": str(out),
        "device": device.name,
        "rate": rec.rate,
        "samples": rec.n_samples,
        "sensors": list(rec.sensors),
        "seconds": round(float(rec.t[-1] - rec.t[0]), 4),
    }
    if args.json:
        print(json.dumps(info, indent=2))
    else:
        print(
            f"{out}: {rec.n_samples} samples at {rec.rate:g} Hz of {', '.join(rec.sensors)} "
            f"({device.name}) from {args.motion}"
        )
    return 0


def _version_arg(text: str | None) -> int | str | None:
    if text is None:
        return None
    return int(text) if text.lstrip("-").isdigit() else text


def _recording_format(args: argparse.Namespace):
    """The column map of ``ingest --format/--labels``: None for BVH files."""
    if args.format is None and args.labels is None:
        return None
    cmap = column_map(args.format or "contract")
    if cmap is None:
        raise InputError("labelled recordings need a column map: --format brunner2019 or FILE.toml")
    return replace(cmap, label=args.labels) if args.labels else cmap


def _cmd_ingest(args: argparse.Namespace) -> int:
    from ..ingest import ingest, read_manifest

    recordings = _recording_format(args)
    labels, notes = read_manifest(args.manifest) if args.manifest else ({}, [])
    files = [*args.files, *(f for f in labels if f not in args.files)]
    if not files:
        raise InputError("no files to ingest: give BVH files or --manifest FILE")
    report = ingest(
        args.library,
        files,
        condition=args.condition,
        subject=args.subject,
        stroke=args.stroke,
        labels=labels,
        format=recordings,
        wrist=args.wrist,
        rig=args.rig,
        jobs=args.jobs,
        force=args.force,
        strict=args.strict,
        scale=args.scale,
        progress=_progress(len(files), "ingest"),
        executor=args.executor,
        scheduler=args.scheduler,
    )
    report.warnings[:0] = notes
    if args.json:
        print(json.dumps(report.to_json(), indent=2))
    else:
        segs = ", ".join(f"{p} {n}" for p, n in sorted(report.segments.items())) or "none"
        if report.version is None:
            print(f"{args.library}: nothing ingested, no library created")
        else:
            print(f"{args.library}: version {report.version}")
        print(f"  added {len(report.added)} clip(s), {report.frames} frames; segments: {segs}")
        if report.skipped:
            print(f"  skipped {len(report.skipped)} unchanged file(s) (use --force to re-ingest)")
        for w in report.warnings:
            print(f"  warning: {w}")
    if report.rejected and not report.added and not report.skipped:  # one line: the error
        n = len(report.rejected)
        more = f"{n} files rejected; first: " if n > 1 else ""
        print(f"mocapdb: error: {more}{report.rejected[0][1]}", file=sys.stderr)
        return 2
    for _, why in report.rejected:  # some went in: the others' reasons on stderr, one line each
        print(f"mocapdb: rejected: {why}", file=sys.stderr)
    return 0


def _cmd_augment(args: argparse.Namespace) -> int:
    from ..analysis.augment import augment_library, augmented_clips
    from ..library.store import Store

    records = augment_library(
        args.library,
        copies=args.copies,
        seed=args.seed,
        clips=list(_csv_list(args.clips)) if args.clips else None,
    )
    made = augmented_clips(Store.open(args.library))
    if args.json:
        print(json.dumps({"versions": [r.to_json() for r in records], "augmented_clips": made}, indent=2))
    else:
        print(
            f"{args.library}: {len(records)} version(s) up to v{records[-1].version}; "
            f"{len(made)} augmented clip(s) in all (leave them out with Library(path, exclude=...))"
        )
    return 0


def _cmd_versions(args: argparse.Namespace) -> int:
    from ..library.store import Store

    store = Store.open(args.library)
    tags: dict[int, list[str]] = {}
    for name, v in store.tags().items():
        tags.setdefault(v, []).append(name)
    rows = []
    for r in store.versions():
        rows.append({**r.to_json(), "tags": sorted(tags.get(r.version, []))})
    moves = store.tag_moves()
    if args.json:
        print(json.dumps(rows if not moves else {"versions": rows, "tag_moves": moves}, indent=2))
        return 0
    for m in moves:
        print(f"tag {m['tag']!r} moved from v{m['from']} to v{m['to']} at {m['time']}")

    def names(value) -> str:  # one label, or the list a mixed (manifest) ingest records
        return "/".join(value) if isinstance(value, list) else str(value)

    for r in rows:
        a = r["added"]
        labels = ", ".join(names(a.get(k, "?")) for k in ("subject", "condition", "stroke"))
        what = (
            f"+{a.get('clips', 0)} clips ({labels}), +{sum(a.get('segments', {}).values())} segments"
            if a
            else r["note"]
        )
        tag = f"  [{', '.join(r['tags'])}]" if r["tags"] else ""
        print(f"v{r['version']:<4} {r['time']}  {what}{tag}")
    return 0


def _cmd_tag(args: argparse.Namespace) -> int:
    from ..library.store import Store

    v = Store.open(args.library).tag(args.name, _version_arg(args.version), force=args.force)
    print(f"{args.library}: tagged version {v} as {args.name!r}")
    return 0


def _cmd_verify(args: argparse.Namespace) -> int:
    from ..library.store import Store
    from ..library.verify import verify_library

    store = Store.open(args.library)
    problems = verify_library(store)
    if args.json:
        print(json.dumps({"library": str(args.library), "ok": not problems, "problems": problems}, indent=2))
    if problems:
        if not args.json:  # every problem on stdout, the error in one line on stderr
            for p in problems:
                print(f"{args.library}: {p}")
        more = f" (and {len(problems) - 1} more)" if len(problems) > 1 else ""
        print(f"mocapdb: error: {args.library}: {problems[0]}{more}", file=sys.stderr)
        return 2
    if not args.json:
        rec = store.latest()
        print(f"{args.library}: ok (version {rec.version}, tables {rec.tables})")
    return 0


def _cmd_index(args: argparse.Namespace) -> int:
    from ..library.build import build_indexes
    from ..library.manifest import prune_indexes
    from ..library.store import Store

    if args.prune:
        done = prune_indexes(Store.open(args.library))
        if args.json:
            print(json.dumps(done, indent=2))
        else:
            kept = ", ".join(map(str, done["kept_versions"]))
            print(
                f"{args.library}: removed {len(done['removed'])} index(es), {done['bytes'] / 1e6:.1f} MB; "
                f"kept those of version(s) {kept}"
            )
        return 0

    params = {}
    for item in args.param or []:
        key, sep, value = item.partition("=")
        if not sep or not key:
            raise InputError(f"--param items look like efSearch=128, got {item!r}")
        try:
            params[key] = float(value) if "." in value else int(value)
        except ValueError:
            raise InputError(f"--param {key}: {value!r} is not a number") from None
    store = Store.open(args.library)
    try:
        entries = build_indexes(
            store,
            _version_arg(args.version),
            kind=args.kind,
            params=params or None,
            progress=_progress(0, "indexes", "index"),
        )
    except (ValueError, RuntimeError) as exc:
        raise InputError(f"cannot build the indexes ({exc})", args.library) from None
    if args.json:
        print(json.dumps(entries, indent=2))
        return 0
    print(f"{'part':<7}{'condition':<10}{'segments':>9}  {'kind':<6}{'recall@1':>9}{'recall@5':>9}  params")
    for e in entries:
        r = e.get("recall", {})
        par = " ".join(f"{k}={v}" for k, v in e["params"].items()) or "-"
        print(
            f"{e['part']:<7}{e['condition']:<10}{e['n']:>9}  {e['kind']:<6}"
            f"{r.get('recall@1', float('nan')):>9.3f}{r.get('recall@5', float('nan')):>9.3f}  {par}"
        )
    return 0


def _cmd_grow(args: argparse.Namespace) -> int:
    from ..ingest.grow import base_library, grow_library

    if not Path(args.library).exists():
        styles = _csv_list(args.base_styles)
        conditions = _csv_list(args.conditions) if args.conditions else GROUND_CONDITIONS
        n = args.base_subjects * len(styles) * len(conditions)
        base = base_library(
            args.library,
            subjects=args.base_subjects,
            styles=styles,
            conditions=conditions,
            seconds=args.base_seconds,
            seed=args.seed,
            progress=_progress(n, "base library"),
        )
        if not args.json:
            print(f"{args.library}: new base library of {n} synthetic clips (version {base.version})")
    rec = grow_library(
        args.library,
        args.segments,
        seed=args.seed,
        per_subject=args.per_subject,
        parts=tuple(_csv_list(args.parts)) if args.parts else None,
        conditions=tuple(_csv_list(args.conditions)) if args.conditions else None,
        progress=_progress(0, "indexes", "index"),
    )
    if args.json:
        print(json.dumps(rec.to_json(), indent=2))
    else:
        segs = ", ".join(f"{p} {n}" for p, n in sorted(rec.added["segments"].items()))
        print(f"{args.library}: version {rec.version}, grown by {args.segments} segments ({segs})")
    return 0


def _read_rec(args: argparse.Namespace):
    rec = read_recording(args.recording, format=args.format, wrist=args.wrist, mounting=args.mounting)
    for w in rec.meta.get("warnings", []):
        print(f"mocapdb: warning: {w}", file=sys.stderr)
    return rec


def _policy(args: argparse.Namespace) -> dict:
    policy = {}
    for item in _csv_list(getattr(args, "policy", "") or ""):
        if "=" not in item:
            raise InputError(f"--policy items look like l_arm=standing, got {item!r}")
        part, cond = item.split("=", 1)
        policy[part.strip()] = cond.strip()
    return policy


def _cmd_query(args: argparse.Namespace) -> int:
    from ..query import Library

    lib = Library(args.library, version=_version_arg(args.version), mmap=args.mmap)
    rec = _read_rec(args)
    matches = lib.query(rec, part=args.part, k=args.k, policy=_policy(args))
    out = {
        "library": str(args.library),
        "version": lib.version,
        "recording": str(args.recording),
        "parts": {p: [[m.to_json() for m in row] for row in rows] for p, rows in matches.items()},
    }
    if args.json:
        print(json.dumps(out, indent=2))
        return 0
    for part, rows in matches.items():
        print(f"{part}: {len(rows)} segments")
        for row in rows:
            if not row:
                continue
            q = row[0].query
            best = ", ".join(f"{m.subject}/{m.condition} d={m.distance:.3f}" for m in row)
            print(f"  {q.t0:7.2f}–{q.t1:7.2f} s  {best}")
    return 0


def _cmd_reconstruct(args: argparse.Namespace) -> int:
    from ..query import RECONSTRUCT_PARAMS, Library, ReconstructOptions

    lib = Library(args.library, version=_version_arg(args.version), mmap=args.mmap)
    rec = _read_rec(args)
    values = {name: getattr(args, name) for name in RECONSTRUCT_PARAMS}
    if args.no_blend:
        values["blend"] = 0.0
    opts = ReconstructOptions(**values, policy=_policy(args))
    outputs = [Path(p) for p in (args.out, args.parquet, args.report) if p]
    _check_outputs(outputs, [args.recording])
    rig = None if args.rig == "mocapdb" else named_profile(args.rig)  # refused before the work
    if rig is not None:
        rig_layout(rig)
    if args.distance_per_stroke is not None and not 0 < args.distance_per_stroke <= 5:
        raise InputError(f"--distance-per-stroke must be in (0, 5] m, got {args.distance_per_stroke:g}")
    res = lib.reconstruct(rec, opts)
    wrote = [str(res.to_bvh(args.out, rig=rig, distance_per_stroke=args.distance_per_stroke))]
    if args.parquet:
        wrote.append(str(res.to_parquet(args.parquet)))
    if args.report:
        wrote.append(str(atomic_write_text(args.report, json.dumps(res.report, indent=2))))
    for w in res.report["outside_library"]:  # the warning a user must not miss
        print(f"mocapdb: warning: {w}", file=sys.stderr)
    if args.json:
        print(json.dumps({"wrote": wrote, "report": res.report}, indent=2))
        return 0
    r = res.report
    print(f"{args.recording} → {', '.join(wrote)}")
    print(f"  library {args.library} v{r['library_version']}, method {opts.method}, {len(res.t)} frames")
    for part, info in r["parts"].items():
        print(f"  {part:<6} {info['source']}, {info['segments']} segments")
    for line in report_lines(r):
        print(f"  {line}")
    for w in r["warnings"]:
        print(f"  warning: {w}")
    return 0


def _counts(r: dict) -> str:
    """'4 laps in 1 bout, 3 turns' of a report or an analysis."""

    def n(key: str, word: str) -> str:
        return f"{len(r[key])} {word}{'' if len(r[key]) == 1 else 's'}"

    return f"{n('laps', 'lap')} in {n('bouts', 'bout')}, {n('turns', 'turn')}"


def report_lines(r: dict) -> list[str]:
    """The swim metrics of a reconstruction report as a coach reads them; unknown is said."""
    nm = "not measured"
    if r["cycle_rate_cpm"] is None:
        arms = f"arms: {nm}"
    else:
        arms = (
            f"arms ({r['style'] or 'style unknown'}): {r['cycle_rate_cpm']} cycles/min = "
            f"{r['stroke_rate_spm']} strokes/min ({r['strokes_per_cycle']} strokes a cycle)"
        )
    kick = f"{r['kick_cycle_rate_cpm']} leg cycles/min" if r["kick_cycle_rate_cpm"] is not None else nm
    roll = r["body_roll_deg"]
    roll_text = f"mean {roll['mean_abs']}° max {roll['max_abs']}°" if roll else f"{nm} (no waist sensor)"
    lines = [arms, f"kick: {kick}", f"body roll: {roll_text}"]
    for i, b in enumerate(r["laps"], 1):
        rate = f"{b['stroke_rate_spm']} strokes/min" if b["stroke_rate_spm"] is not None else f"rate {nm}"
        dps = f", {b['distance_per_stroke_m']} m a stroke" if b.get("distance_per_stroke_m") else ""
        label = f" {b['label']}" if "label" in b else ""
        lines.append(f"lap {i} {b['t0']:.1f}–{b['t1']:.1f} s{label}: {b['strokes']} strokes, {rate}{dps}")
    if r["laps"]:
        lines.append(_counts(r))
    return lines


def _cmd_calibrate(args: argparse.Namespace) -> int:
    if args.out:
        _check_outputs([Path(args.out)], [args.recording])
    rec = read_recording(args.recording, format=args.format, wrist=args.wrist)
    cal = calibrate_mounting(rec, pose=args.pose, prior=args.prior, still_seconds=args.still)
    out = cal.to_json()
    if args.out:
        atomic_write_text(args.out, json.dumps(out, indent=2))
    if args.json:
        print(json.dumps(out, indent=2))
        return 0
    print(f"{args.recording}: {args.pose} pose held {cal.still[0]:.2f}–{cal.still[1]:.2f} s")
    for s, m in cal.mounting.items():
        print(f"  {s:<8} rotation {[round(x, 4) for x in m['rotation']]}")
    for n in cal.notes:
        print(f"  note: {n}")
    if args.out:
        print(f"  → {args.out} (use with --mounting {args.out})")
    return 0


def _cmd_eval(args: argparse.Namespace) -> int:
    from ..analysis.evaluate import METHODS, table

    methods = _csv_list(args.methods)
    bad = [m for m in methods if m not in METHODS]
    if bad or not methods:
        raise InputError(f"unknown method {', '.join(bad) or '(none)'}; methods are {', '.join(METHODS)}")
    if (args.split is not None or args.leave_cycle_out) and len(args.truth) != 1:
        raise InputError("--split and --leave-cycle-out take one truth (a real take)")
    if args.split is not None and args.leave_cycle_out:
        raise InputError("give --split or --leave-cycle-out, not both")
    out = {"library": str(args.library), "device": args.device, "condition": args.condition, "truths": {}}
    per = []
    tick = _progress(len(args.truth), "eval", "take")
    for i, path in enumerate(args.truth):
        if tick:
            tick(i, len(args.truth), Path(path).name)
        take = read_motion(path)
        if args.seconds:
            take = take.slice(0, min(take.n_frames, int(args.seconds * take.fps)))
        res, truth = _eval_one(args, take, methods)
        per.append(res)
        if tick:
            tick(i + 1, len(args.truth), Path(path).name)
        out["truths"][str(path)] = {m: r.to_json() for m, r in res.items()}
        if not args.json:
            print(
                f"{path} ({truth.duration:.1f} s, {args.device}, swim frame): "
                "mean angle error per bone, degrees"
            )
            print(table(res))
            print()
    summary = {m: round(float(np.mean([r[m].angle_deg.mean() for r in per])), 3) for m in per[0]}
    out["mean_angle_deg"] = summary
    if args.json:
        print(json.dumps(out, indent=2))
    elif len(per) > 1:
        print("mean over sequences: " + ", ".join(f"{m} {v:.2f}°" for m, v in summary.items()))
    return 0


def _eval_one(args: argparse.Namespace, take, methods: tuple[str, ...]):
    """The metrics of one truth: against LIB, a library of its first part (--split), or
    of its other cycles (--leave-cycle-out); and the truth scored."""
    from ..analysis.evaluate import evaluate_methods, truth_in_swim_frame
    from ..analysis.studies import leave_cycle_out, split_library
    from ..query import RECONSTRUCT_PARAMS, Library

    if args.leave_cycle_out:  # the methods that match (the baselines need no library)
        matched = tuple(m for m in methods if m in RECONSTRUCT_PARAMS["method"].choices)
        if not matched:
            raise InputError("--leave-cycle-out scores hybrid and action-capture; give one of them")
        rows = leave_cycle_out(take, args.condition, matched, args.device, (args.seed,))
        return rows[0]["metrics"], take
    truth = truth_in_swim_frame(take, args.condition)
    policy = _policy(args)
    if args.split is not None:
        if Path(args.library).exists():
            raise InputError("exists: --split builds the library afresh from the take", args.library)
        truth, split_policy = split_library(truth, args.split, args.library, args.condition)
        policy = {**split_policy, **policy}
    lib = Library(args.library, version=_version_arg(args.version))
    return evaluate_methods(lib, truth, methods, args.device, args.seed, {"policy": policy}), truth


def _cmd_analyse(args: argparse.Namespace) -> int:
    from ..analysis.analyse import analyse
    from ..query import Library

    lib = Library(args.library, version=_version_arg(args.version))
    rec = _read_rec(args)
    out = analyse(lib, rec, pool_length=args.pool_length, side=args.side)
    if args.json:
        print(json.dumps(out, indent=2))
        return 0
    print(f"{args.recording}: {_counts(out)}")
    for i, lap in enumerate(out["laps"], 1):
        rate = f"{lap['stroke_rate_spm']} strokes/min" if lap["stroke_rate_spm"] else "rate not measured"
        dps = f", {lap['distance_per_stroke_m']} m a stroke" if lap.get("distance_per_stroke_m") else ""
        share = f" ({100 * lap['vote_share']:.0f}% of its strokes)" if lap["vote_share"] else ""
        span = f"{lap['t0']:.1f}–{lap['t1']:.1f} s"
        print(f"  lap {i}: {span} {lap['style']}{share}: {lap['strokes']} strokes, {rate}{dps}")
    for arm, w in out["wrists"].items():
        if w["looks_like"] not in (None, w["read_as"]):
            share = f"{100 * w['other_wrist_share']:.0f}%"
            said = "styles read so" if w["styles_from"] != w["read_as"] else "styles read as --wrist said"
            print(f"  {arm}: {share} of its strokes look like the {w['looks_like']} wrist's: {said}")
    info = out["library"]
    print(f"  styles from {info['recorded_segments']} labelled strokes of {', '.join(info['subjects'])}")
    return 0


def _cmd_study(args: argparse.Namespace) -> int:
    from ..analysis.studies import inter_person_study

    if args.kind != "inter-person":
        raise InputError(f"unknown study {args.kind!r}; studies: inter-person")
    if args.format:
        return _recorded_study(args)
    if not (Path(args.directory) / "manifest.json").is_file():
        raise InputError("no manifest.json: give a directory written by `mocapdb synth`", args.directory)
    res = inter_person_study(
        args.directory,
        device=args.device,
        seed=args.seed,
        real=args.real,
        progress=_progress(0, "study", "library"),
    )
    if args.json:
        print(json.dumps(res, indent=2))
        return 0
    print("leave one subject out: mean angle error (deg), forearms and calves")
    print(f"{'held out':<10}{'method':<16}{'all':>7}{'l_fore':>8}{'r_fore':>8}{'l_calf':>8}{'r_calf':>8}")
    for held, by in res["leave_one_out"].items():
        for m, r in by.items():
            pb = r["per_bone"]
            print(
                f"{held:<10}{m:<16}{r['angle_deg']:>7.2f}{pb['l_forearm']['angle_deg']:>8.2f}"
                f"{pb['r_forearm']['angle_deg']:>8.2f}{pb['l_calf']['angle_deg']:>8.2f}"
                f"{pb['r_calf']['angle_deg']:>8.2f}"
            )
    print(f"\nlibrary size (held out {res['held_out_for_size_and_conditions']}): mean angle error (deg)")
    for k, by in res["library_size"].items():
        print(f"  {k} subject(s): " + ", ".join(f"{m} {r['angle_deg']:.2f}" for m, r in by.items()))
    print("\nconditions (hybrid): mean angle error (deg)")
    for k, r in res["conditions"].items():
        pb = r["per_bone"]
        print(
            f"  {k:<28} all {r['angle_deg']:.2f}  forearms {pb['l_forearm']['angle_deg']:.2f}/"
            f"{pb['r_forearm']['angle_deg']:.2f}  calves {pb['l_calf']['angle_deg']:.2f}/"
            f"{pb['r_calf']['angle_deg']:.2f}"
        )
    if "real" in res:
        print(f"\nreal case {res['real']['take']}: bone-direction error (deg), all bones / forearms")
        for case in ("synthetic library", "its other cycles"):
            for m, r in res["real"][case].items():
                pb = r["per_bone"]
                fore = (pb["l_forearm"]["direction_deg"] + pb["r_forearm"]["direction_deg"]) / 2
                print(f"  {case:<18} {m:<15} {r['direction_deg']:6.2f} / {fore:6.2f}")
    return 0


def _cmd_render(args: argparse.Namespace) -> int:
    from ..viz.figures import render_gif, stick_strip

    if not args.gif and not args.png:
        raise InputError("give --gif FILE and/or --png FILE")
    _check_outputs([Path(p) for p in (args.png, args.gif) if p], [args.motion])
    m = read_motion(args.motion, rig=args.rig, scale=args.scale)
    wrote = []
    if args.png:
        wrote.append(str(stick_strip([(Path(args.motion).stem, m)], None, args.png, phases=args.frames)))
    if args.gif:
        bar = _progress(0, "render", "frame")
        wrote.append(str(render_gif(m, args.gif, seconds=args.seconds, fps=args.fps, progress=bar)))
    print("wrote " + ", ".join(wrote))
    return 0


def _cmd_demo(args: argparse.Namespace) -> int:
    from ..analysis.demo import run_demo

    result = run_demo(Path(args.out), seed=args.seed, log=print if not args.json else None)
    if args.json:
        print(json.dumps(result, indent=2))
    return 0


# ------------------------------------------------------------------------------ parser


#: Adds options to a parser.
Options = Callable[[argparse.ArgumentParser], None]


def _shared(build: Options) -> Options:
    """Marks options that several commands share, declared once here and added to a
    command's parser (:meth:`Command.add_options`) only when that command is built."""
    return build


_JSON = _shared(lambda p: p.add_argument("--json", action="store_true", help="print machine-readable JSON"))
_SEED = _shared(lambda p: p.add_argument("--seed", type=int, default=0, help="random seed (default 0)"))


def _device_option(p: argparse.ArgumentParser) -> None:
    from ..signals.simulate import DEVICES

    p.add_argument("--device", default="waa006", choices=list(DEVICES), help="sensor model (default waa006)")


_DEVICE = _shared(_device_option)
_VERSION = _shared(
    lambda p: p.add_argument("--version", default=None, help="library version number or tag (default latest)")
)
_POLICY = _shared(
    lambda p: p.add_argument(
        "--policy",
        default="",
        help="ground condition per part, e.g. l_arm=standing,l_leg=lying "
        f"(parts {', '.join(PARTS)}; default arms standing, legs lying, as the seed)",
    )
)
_RIG = _shared(
    lambda p: p.add_argument(
        "--rig",
        default="auto",
        help="rig profile: auto (default), cmu-mb, cmu-3dsmax, mixamo, mocapdb or a .toml file",
    )
)
_SCALE = _shared(
    lambda p: p.add_argument(
        "--scale",
        default="auto",
        type=_scale_arg,
        help=f"metres per file unit, a unit ({', '.join(UNITS)}) or auto (default)",
    )
)


def _recording_options(p: argparse.ArgumentParser) -> None:
    p.add_argument("library", help="library directory")
    p.add_argument("recording", help="IMU recording (.parquet or .csv; a folder for one file per sensor)")
    _format_options(p)


def _format_options(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--format",
        default="contract",
        metavar="FORMAT",
        help=f"recording layout: contract (default), {', '.join(FORMATS)}, or a column map FILE.toml "
        "(see mocapdb.io.recording.ColumnMap)",
    )
    p.add_argument(
        "--mounting",
        default=None,
        metavar="FILE.json",
        help="mounting rotations {sensor: [w, x, y, z]} (sensor <- bone); overrides the file's; "
        "unstated mountings are identity, with a warning",
    )
    p.add_argument("--wrist", default="left", choices=["left", "right"], help="wrist of a one-watch format")
    p.add_argument(
        "--mmap", action="store_true", help="memory-map the indexes (large libraries: opens at once, shared)"
    )


_RECORDING = _shared(_recording_options)


def _info_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("file", help="BVH file")


def _synth_args(p: argparse.ArgumentParser) -> None:
    from ..synth.library import SPREADS

    p.add_argument("--out", required=True, type=Path, help="output directory")
    p.add_argument("--subjects", type=int, default=3, help="number of subjects (default 3)")
    p.add_argument("--styles", default="crawl", help=f"comma list of {', '.join(STROKES)} (default crawl)")
    p.add_argument(
        "--conditions",
        default=",".join(GROUND_CONDITIONS),
        help=f"comma list of {', '.join(CONDITIONS)} (default: the three ground ones)",
    )
    p.add_argument("--seconds", type=float, default=20.0, help="clip length, s (default 20)")
    p.add_argument("--fps", type=float, default=120.0, help="frame rate, Hz (default 120)")
    p.add_argument(
        "--spread",
        default="narrow",
        choices=list(SPREADS),
        help="subjects' ranges: narrow (default) or wide (covers the tempo, elbow and lying roll of "
        "the real CMU crawl 126_11)",
    )


def _simulate_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("motion", help="BVH file")
    p.add_argument("--out", required=True, help="output recording, .parquet or .csv")
    p.add_argument("--rate", type=float, default=333.0, help="output rate in Hz (default 333)")
    p.add_argument("--sensors", default="", help=f"comma list of {', '.join(SENSORS)} (default all six)")
    p.add_argument("--no-noise", action="store_true", help="switch off white noise")
    p.add_argument("--no-bias", action="store_true", help="switch off bias and bias drift")
    p.add_argument("--no-misalignment", action="store_true", help="switch off mounting misalignment")
    p.add_argument("--drop", type=float, default=0.0, help="fraction of samples to drop (default 0)")


def _ingest_args(p: argparse.ArgumentParser) -> None:
    from ..ingest import EXECUTORS

    p.add_argument("library", help="library directory")
    p.add_argument("files", nargs="*", help="BVH files")
    p.add_argument(
        "--manifest",
        default=None,
        metavar="FILE",
        help="per-file labels: manifest.json as synth writes it, or CSV path,subject,condition[,stroke] "
        "(paths relative to it; its files are ingested too)",
    )
    p.add_argument(
        "--condition", default=None, choices=list(GROUND_CONDITIONS), help="capture condition (or --manifest)"
    )
    p.add_argument("--subject", default=None, help="subject id (or --manifest)")
    p.add_argument("--stroke", default="crawl", choices=list(CLIP_STROKES), help="stroke (default crawl)")
    p.add_argument(
        "--jobs",
        type=int,
        default=1,
        help="worker processes (default 1); with --executor dask and no --scheduler, the workers "
        "of a local Dask cluster",
    )
    p.add_argument(
        "--executor",
        choices=list(EXECUTORS),
        default="local",
        help="where the per-file work runs: local processes (default) or Dask workers (needs mocapdb[dask])",
    )
    p.add_argument(
        "--scheduler",
        default=None,
        metavar="ADDRESS",
        help="Dask scheduler address, e.g. tcp://host:8786 (files must be readable there at the same paths)",
    )
    p.add_argument(
        "--format",
        default=None,
        metavar="FORMAT",
        help=f"the files are labelled IMU recordings in this layout ({', '.join(FORMATS)} or a column map "
        "FILE.toml with [labels]): sensor-only clips (condition recorded) for style and laps",
    )
    p.add_argument(
        "--labels", default=None, metavar="COLUMN", help="the recordings' label column (default: the map's)"
    )
    p.add_argument("--wrist", default="left", choices=["left", "right"], help="wrist of a one-watch format")
    p.add_argument("--force", action="store_true", help="re-ingest files already in the library")
    p.add_argument("--strict", action="store_true", help="fail the whole ingest on any bad file")


def _augment_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("library", help="library directory")
    p.add_argument("--copies", type=int, default=4, help="augmented copies of each real clip (default 4)")
    p.add_argument("--clips", default=None, help="only these clip ids (comma list; default every real clip)")


def _library_arg(p: argparse.ArgumentParser) -> None:
    p.add_argument("library", help="library directory")


def _tag_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("library", help="library directory")
    p.add_argument("name", help="tag name: letters, digits, '.', '_' or '-'")
    p.add_argument(
        "--force",
        action="store_true",
        help="move a tag that names another version already (the move is recorded)",
    )


def _index_args(p: argparse.ArgumentParser) -> None:
    from ..library.kinds import KINDS

    p.add_argument("library", help="library directory")
    p.add_argument("--kind", choices=list(KINDS), default="auto", help="index kind (default auto: by size)")
    p.add_argument(
        "--param",
        action="append",
        metavar="NAME=VALUE",
        help="index parameter (hnsw: M, efConstruction, efSearch; ivfpq: nlist, M, nbits, nprobe, k_factor)",
    )
    p.add_argument(
        "--prune",
        action="store_true",
        help="delete index files neither the latest nor a tagged version uses (another version "
        "answers again after `mocapdb index LIB --version N`)",
    )


def _grow_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("library", help="library directory")
    p.add_argument("--segments", type=int, required=True, help="how many segments to add")
    p.add_argument("--parts", default=None, help=f"grow only these parts (comma list of {', '.join(PARTS)})")
    p.add_argument("--conditions", default=None, help="grow only these conditions (comma list)")
    p.add_argument(
        "--per-subject", type=int, default=200, help="segments per synthetic subject (default 200)"
    )
    p.add_argument(
        "--base-subjects",
        type=int,
        default=3,
        help="a new library: synthetic subjects to start from (default 3)",
    )
    p.add_argument(
        "--base-styles",
        default=",".join(STROKES),
        help="a new library: strokes to start from (default all four)",
    )
    p.add_argument(
        "--base-seconds", type=float, default=20.0, help="a new library: seconds per clip (default 20)"
    )


def _query_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("--part", default=None, choices=list(PARTS), help="one part (default: all with a sensor)")
    p.add_argument("--k", type=int, default=5, help="matches per segment, 1–100 (default 5)")


def _reconstruct_args(p: argparse.ArgumentParser) -> None:
    from ..query import RECONSTRUCT_PARAMS

    p.add_argument("--out", required=True, help="output BVH")
    p.add_argument(
        "--rig",
        default="mocapdb",
        help="rig of the output BVH: mocapdb (canonical, default), cmu-mb, mixamo, cmu-3dsmax or a .toml "
        "profile (its joint names and standing T-pose rest, +Y up: retargets like any mocap file)",
    )
    p.add_argument(
        "--distance-per-stroke",
        type=float,
        default=None,
        metavar="M",
        help="move the root forward by M metres a stroke at the measured stroke rate (default: fixed root)",
    )
    p.add_argument("--parquet", default=None, help="also write the reconstruction contract here")
    p.add_argument("--report", default=None, help="also write the JSON report here")
    add_arguments(p, RECONSTRUCT_PARAMS.values())
    p.add_argument("--no-blend", action="store_true", help="the seed's raw per-segment result (--blend 0)")


def _eval_args(p: argparse.ArgumentParser) -> None:
    from ..analysis.evaluate import METHODS

    p.add_argument("library", help="library directory (with --split: made from the take)")
    p.add_argument("truth", nargs="+", help="truth motions (BVH of any rig)")
    p.add_argument("--methods", default=",".join(METHODS), help=f"comma list of {', '.join(METHODS)}")
    p.add_argument("--seconds", type=float, default=0.0, help="use only the first S seconds of each truth")
    p.add_argument(
        "--condition",
        default="underwater",
        choices=list(CONDITIONS),
        help="how the truth was captured: it is aligned into the swim frame as ingest aligns that "
        "condition (default underwater)",
    )
    p.add_argument(
        "--split",
        type=float,
        default=None,
        metavar="F",
        help="build LIB from the first F (0.1–0.9) of the take and score the rest",
    )
    p.add_argument(
        "--leave-cycle-out",
        action="store_true",
        help="score each cycle of the take against a library of its other cycles (LIB unused)",
    )


def _study_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("kind", choices=["inter-person"], help="the study")
    p.add_argument(
        "directory",
        help="a `mocapdb synth` directory with underwater swims; with --format, a directory of labelled "
        "recordings, one folder per swimmer",
    )
    p.add_argument(
        "--format",
        default=None,
        metavar="FORMAT",
        help="the study is on real labelled recordings in this layout (e.g. brunner2019): leave one swimmer "
        "out, per-lap style, lap counts, library size",
    )
    p.add_argument(
        "--real",
        default=None,
        metavar="TAKE.bvh",
        help="a real take (captured lying) as the real case: against the synthetic subjects and "
        "against its own other cycles",
    )
    _side_arg(p)


def _recorded_study(args: argparse.Namespace) -> int:
    from ..analysis.studies import recorded_study

    res = recorded_study(
        args.directory, format=args.format, progress=_progress(0, "study", "fold"), side=args.side
    )
    if args.json:
        print(json.dumps(res, indent=2))
        return 0
    print(f"leave one swimmer out over {len(res['swimmers'])} swimmers, {res['laps']} labelled laps")
    print(f"  per-lap style accuracy {100 * res['per_lap_accuracy']:.1f}%")
    print("  recall: " + ", ".join(f"{s} {100 * r:.0f}%" for s, r in res["recall"].items()))
    c = res["confusion"]
    print("  confusion (rows: labels; columns: found): " + " ".join(f"{x:>12}" for x in c["columns_found"]))
    for s, row in zip(c["rows_truth"], c["matrix"], strict=True):
        print(f"    {s:<12}" + " ".join(f"{x:>12}" for x in row))
    print(
        f"  lap count: exact in {100 * res['lap_count_exact']:.0f}% of recordings, within ±1 in "
        f"{100 * res['lap_count_within_one']:.0f}%"
    )
    sizes = ", ".join(f"{k} swimmer(s) {100 * v:.1f}%" for k, v in res["library_size_accuracy"].items())
    print(f"  library size → accuracy: {sizes}")
    flips = ", ".join(f"{k} swimmer(s) {v}" for k, v in res["read_as_other_wrist"].items())
    print(f"  recordings read as the other wrist (--side {args.side}): {flips}")
    return 0


def _side_arg(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--side",
        default="auto",
        choices=["auto", "as-read"],
        help="a one-watch recording's wrist: auto (default) reads strokes that look like the other "
        "wrist's as such; as-read trusts --wrist",
    )


def _analyse_args(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--pool-length", type=float, default=None, metavar="M", help="pool length, m: distance per stroke"
    )
    _side_arg(p)


def _render_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("motion", help="BVH file")
    p.add_argument("--gif", default=None, help="write an animated GIF here")
    p.add_argument("--png", default=None, help="write a stick-figure strip here")
    p.add_argument("--frames", type=int, default=6, help="figures in the strip (default 6)")
    p.add_argument("--seconds", type=float, default=4.0, help="length of the GIF, s (default 4)")
    p.add_argument("--fps", type=float, default=15.0, help="GIF frame rate (default 15)")


def _calibrate_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("recording", help="IMU recording that starts with the pose held still")
    p.add_argument(
        "--pose", default="still", choices=list(POSES), help="pose held at the start (default still)"
    )
    p.add_argument(
        "--prior",
        default="identity",
        choices=["identity", "default"],
        help="mounting for what gravity cannot show: identity (default) or default (the WAA-006 mount)",
    )
    p.add_argument("--still", type=float, default=1.0, help="length of the still period, s (default 1)")
    p.add_argument("--out", default=None, help="write the mounting JSON here (for --mounting)")
    p.add_argument(
        "--format",
        default="contract",
        metavar="FORMAT",
        help=f"recording layout: contract (default), {', '.join(FORMATS)}, or a column map FILE.toml",
    )
    p.add_argument("--wrist", default="left", choices=["left", "right"], help="wrist of a one-watch format")


def _demo_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("--out", default="demo-out", help="output directory (default: demo-out)")


@dataclass(frozen=True)
class Command:
    """One ``mocapdb`` command: what it does, an example, its own options and the shared
    ones it takes."""

    name: str
    run: Callable[[argparse.Namespace], int]
    help: str
    description: str
    example: str
    options: Options
    shared: tuple[Options, ...] = ()

    def add_options(self, p: argparse.ArgumentParser) -> None:
        """Add the shared options, then the command's own, to its parser ``p``."""
        for build in self.shared:
            build(p)
        self.options(p)


COMMANDS: tuple[Command, ...] = (
    Command(
        "info",
        _cmd_info,
        "summarise a BVH file: rig, frames, fps, unit, bone lengths",
        "Read a BVH file onto the canonical skeleton and summarise it.",
        "mocapdb info 131_01.bvh\n  mocapdb info take.bvh --rig my_rig.toml --scale cm --json",
        _info_args,
        (_RIG, _SCALE, _JSON),
    ),
    Command(
        "synth",
        _cmd_synth,
        "synthesise swimmers: BVH + true labels + manifest",
        "Synthesise subjects × styles × conditions with the parametric swimmer.",
        "mocapdb synth --out lib --subjects 3 --styles crawl --conditions lying,hanging,standing --seed 1",
        _synth_args,
        (_SEED, _JSON),
    ),
    Command(
        "simulate",
        _cmd_simulate,
        "simulate the six inertial sensors on a BVH motion",
        "Simulate virtual sensors (gyro, accelerometer) on a BVH file and write an IMU recording "
        "in the contract layout.",
        "mocapdb simulate swim.bvh --out swim.parquet --rate 333 --device waa006 --seed 1",
        _simulate_args,
        (_DEVICE, _RIG, _SEED, _JSON),
    ),
    Command(
        "ingest",
        _cmd_ingest,
        "ingest BVH files (or labelled recordings: --format) into a library",
        "Read, align, simulate, segment and featurise BVH files, and commit them as one new "
        "library version (created if absent); indexes are rebuilt. With --format, the files are "
        "labelled IMU recordings: sensor-only clips whose strokes carry the labels' styles.",
        "mocapdb ingest lib S01_lying.bvh --condition lying --subject S01 --stroke crawl\n"
        "  mocapdb ingest lib --manifest ground/manifest.json\n"
        "  mocapdb ingest lib swimmer2/*.csv --format brunner2019 --subject swimmer2\n"
        "  mocapdb ingest lib clips/*.bvh --condition standing --subject S02 --executor dask "
        "--scheduler tcp://scheduler:8786",
        _ingest_args,
        (_RIG, _SCALE, _JSON),
    ),
    Command(
        "augment",
        _cmd_augment,
        "add augmented copies of a library's real clips",
        "Make new clips from each real clip by tempo, a periodic time warp (glide length), stroke "
        "amplitude, elbow bend, roll and asymmetry drawn within mocapdb.analysis.augment.RANGES, and ingest "
        "them with their provenance (source clip and parameters) in their params.",
        "mocapdb augment lib --copies 4 --seed 1",
        _augment_args,
        (_SEED, _JSON),
    ),
    Command(
        "versions",
        _cmd_versions,
        "list library versions and what each added",
        "List the versions of a library, with what each added and its tags.",
        "mocapdb versions lib --json",
        _library_arg,
        (_JSON,),
    ),
    Command(
        "tag",
        _cmd_tag,
        "name a library version",
        "Name a library version (default: the latest) so reads can pin it by name.",
        "mocapdb tag lib paper-v1 --version 3",
        _tag_args,
        (_VERSION,),
    ),
    Command(
        "verify",
        _cmd_verify,
        "check that tables, versions and indexes agree",
        "Check the library: version records against the tables, referential integrity of the "
        "latest version, and the index files. Exit 2 naming the problem if any.",
        "mocapdb verify lib",
        _library_arg,
        (_JSON,),
    ),
    Command(
        "index",
        _cmd_index,
        "build the faiss indexes of a version and show their kind and recall",
        "Build (or rebuild) the faiss index of every part and condition of a library version "
        "and list each with its kind, parameters and recall@1/@5 against exact search (measured "
        "on held-out library segments when built). Kinds: auto (by size: flat, then hnsw, then "
        "ivfpq), flat, hnsw, ivfpq.",
        "mocapdb index lib\n  mocapdb index lib --kind hnsw --param efSearch=128\n"
        "  mocapdb index lib --prune",
        _index_args,
        (_VERSION, _JSON),
    ),
    Command(
        "grow",
        _cmd_grow,
        "add many synthetic segments varied from a library's own (scale tests)",
        "Add N synthetic segments to a library as one version: synthetic subjects who play the "
        "library's strokes with their own gyro gain, tempo and phase warp, plus noise. Grown "
        "segments point at their template's clip (so they can be matched and reconstructed "
        "from) but hold no gyro of their own. A library that does not exist is first made from "
        "synthetic clips (--base-*). For index-scale tests.",
        "mocapdb grow lib --segments 1000000 --parts l_arm --conditions standing\n"
        "  mocapdb grow big --segments 4000000 --base-subjects 4   # a new library",
        _grow_args,
        (_SEED, _JSON),
    ),
    Command(
        "calibrate",
        _cmd_calibrate,
        "estimate sensor mountings from a still pose at the start of a recording",
        "From gravity during the first still period, held in a known pose (still: standing, arms "
        "at the sides; tpose: standing, arms out), estimate each sensor's mounting rotation. "
        "Gravity fixes two of its three axes; the turn about each bone's up axis is the prior's, "
        "and the output says so.",
        "mocapdb calibrate swim.csv --pose still --out mounting.json\n"
        "  mocapdb reconstruct lib swim.csv --mounting mounting.json --out swim.bvh",
        _calibrate_args,
        (_JSON,),
    ),
    Command(
        "analyse",
        _cmd_analyse,
        "laps, turns and per-lap style, strokes and rates of a recording",
        "Find the swimming bouts, turns and laps of a recording from its wrist signal (not its "
        "labels), and per lap its style (the vote of its strokes against the library's labelled "
        "recordings), strokes and rates; with --pool-length the distance per stroke.",
        "mocapdb ingest lib rec/*.csv --format brunner2019 --subject swimmer2\n"
        "  mocapdb analyse lib swim.csv --format brunner2019 --pool-length 25 --json",
        _analyse_args,
        (_RECORDING, _VERSION, _JSON),
    ),
    Command(
        "query",
        _cmd_query,
        "segment a recording and list the best library matches",
        "Segment an IMU recording per stroke and kick and list the k best library segments of "
        "each, under the condition policy.",
        "mocapdb query lib swim.parquet --part l_arm --k 5 --json",
        _query_args,
        (_RECORDING, _VERSION, _POLICY, _JSON),
    ),
    Command(
        "reconstruct",
        _cmd_reconstruct,
        "reconstruct the whole body from a recording",
        "Reconstruct all 14 bones from a recording and the library; write BVH, optionally the "
        "Parquet contract and a JSON report.",
        "mocapdb reconstruct lib swim.parquet --out swim.bvh --parquet swim.recon.parquet "
        "--report report.json",
        _reconstruct_args,
        (_RECORDING, _VERSION, _POLICY, _JSON),
    ),
    Command(
        "eval",
        _cmd_eval,
        "measure every method on known truth",
        "Simulate the sensors of each truth motion, reconstruct with each method, compare with "
        "the truth; print a table per truth (mean angle error per bone) and write JSON.",
        "mocapdb eval lib swim.bvh --device waa006 "
        "--methods hybrid,action-capture,gyro-only,mean-pose --seed 1",
        _eval_args,
        (_DEVICE, _SEED, _VERSION, _POLICY, _JSON),
    ),
    Command(
        "study",
        _cmd_study,
        "inter-person reuse study on synthetic subjects or real labelled recordings",
        "Leave one subject out (library from the others, query the held-out swimmer), the effect "
        "of library size, and the condition question; with --format, on real labelled recordings "
        "(one folder per swimmer): per-lap style, confusion, lap counts, library size.",
        "mocapdb synth --out subj --subjects 4 --conditions underwater,lying,hanging,standing\n"
        "  mocapdb study inter-person subj\n"
        "  mocapdb study inter-person ../shared/data/swim-imu-brunner2019 --format brunner2019",
        _study_args,
        (_DEVICE, _SEED, _JSON),
    ),
    Command(
        "render",
        _cmd_render,
        "draw a BVH motion: stick-figure strip (PNG) or animation (GIF)",
        "Render a BVH motion of any rig (mapped onto the canonical skeleton) as a PNG strip of "
        "stick figures (side and front) or an animated GIF.",
        "mocapdb render swim.bvh --gif swim.gif --png swim.png",
        _render_args,
        (_RIG, _SCALE),
    ),
    Command(
        "demo",
        _cmd_demo,
        "run the main job on built-in synthetic data",
        "The built-in demo: synthesise a small ground library and an underwater swim, simulate "
        "its sensors, read everything back and draw it.",
        "mocapdb demo --out demo-out",
        _demo_args,
        (_SEED, _JSON),
    ),
)


def build_parser(command: str | None = None) -> argparse.ArgumentParser:
    """The argument parser of the ``mocapdb`` command (one subcommand per :data:`COMMANDS`);
    with ``command``, only that subcommand gets its options (the others, and all of them
    when ``command`` is ``""``, are listed by name and help), so a run imports only what its
    command needs."""
    parser = _Parser(
        prog="mocapdb", description="Motion-matching database for swimming.", formatter_class=_formatter
    )
    parser.add_argument("--version", action="version", version=f"mocapdb {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    sub.required = True
    for c in COMMANDS:
        p = sub.add_parser(
            c.name,
            help=c.help,
            description=c.description,
            epilog=f"example{'s' if chr(10) in c.example else ''}:\n  {c.example}",
            formatter_class=_formatter,
        )
        if command is None or c.name == command:
            c.add_options(p)
        p.set_defaults(func=c.run)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line; return the exit status."""
    argv = sys.argv[1:] if argv is None else list(argv)
    # the command is the first word that is not an option (the top level's only options,
    # --help and --version, take no value)
    parser = build_parser(next((a for a in argv if not a.startswith("-")), ""))
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:  # usage error (one line on stderr, exit 2), --help or --version
        return int(exc.code or 0)
    func: Callable[[argparse.Namespace], int] = args.func
    try:
        return func(args)
    except InputError as exc:
        print(f"mocapdb: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("mocapdb: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:  # output piped into head or less, which closed early
        sys.stderr.close()
        return 0
    except SystemExit:
        raise
    except BaseException as exc:  # internal error (a native panic too): one line, traceback on request
        if os.environ.get("MOCAPDB_DEBUG"):
            traceback.print_exc()
        print(f"mocapdb: internal error: {type(exc).__name__}: {exc}", file=sys.stderr)
        return 1


if __name__ == "__main__":
    sys.exit(main())
