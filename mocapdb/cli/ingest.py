"""The commands that add to a library: ``ingest`` (files, or labelled recordings),
``augment`` (copies of its real clips) and ``grow`` (synthetic segments, for scale)."""

from __future__ import annotations

import argparse
from pathlib import Path

from ..core.params import add_arguments, from_namespace
from .common import Command, Result, json_option, progress, rig_option, scale_option, seed_option

__all__ = ["COMMANDS"]


def _ingest(args: argparse.Namespace) -> Result:
    from ..ingestion import INGEST_PARAMS, ingest, read_manifest

    labels, notes = read_manifest(args.manifest) if args.manifest else ({}, [])
    files = [*args.files, *(f for f in labels if f not in args.files)]
    report = ingest(
        args.library,
        files,
        labels=labels,
        format=args.format,
        label_column=args.labels,
        rig=args.rig,
        scale=args.scale,
        progress=progress(len(files), "ingest"),
        **from_namespace(INGEST_PARAMS, args),
    )
    report.warnings[:0] = notes
    segs = ", ".join(f"{p} {n}" for p, n in sorted(report.segments.items())) or "none"
    if report.version is None:
        lines = [f"{args.library}: nothing ingested, no library created"]
    else:
        lines = [f"{args.library}: version {report.version}"]
    lines.append(f"  added {len(report.added)} clip(s), {report.frames} frames; segments: {segs}")
    if report.skipped:
        lines.append(f"  skipped {len(report.skipped)} unchanged file(s) (use --force to re-ingest)")
    lines += [f"  warning: {w}" for w in report.warnings]
    out = Result(report.to_json(), lines)
    if report.rejected and not report.added and not report.skipped:  # one line: the error
        n = len(report.rejected)
        out.error = f"{n} files rejected; first: {report.rejected[0][1]}" if n > 1 else report.rejected[0][1]
    else:  # some went in: the others' reasons on stderr, one line each
        out.warnings += [f"rejected: {why}" for _, why in report.rejected]
    return out


def _ingest_args(p: argparse.ArgumentParser) -> None:
    from ..ingestion import INGEST_PARAMS

    p.add_argument("library", help="library directory")
    p.add_argument("files", nargs="*", help="BVH files (or, with --format, labelled recordings)")
    p.add_argument(
        "--manifest",
        default=None,
        metavar="FILE",
        help="per-file labels: manifest.json as synth writes it, or CSV path,subject,condition[,stroke] "
        "(paths relative to it; its files are ingested too)",
    )
    add_arguments(p, (v for k, v in INGEST_PARAMS.items() if k != "wrist"))
    p.add_argument(
        "--format",
        default=None,
        metavar="FORMAT",
        help="the files are labelled IMU recordings in this layout (brunner2019 or a column map "
        "FILE.toml with [labels]): sensor-only clips (condition recorded) for style and laps",
    )
    p.add_argument(
        "--labels", default=None, metavar="COLUMN", help="the recordings' label column (default: the map's)"
    )
    p.add_argument("--wrist", default="left", choices=["left", "right"], help="wrist of a one-watch format")


def _augment(args: argparse.Namespace) -> Result:
    from ..analysis.augment import augment_library, augmented_clips
    from ..library.store import Store

    clips = [c.strip() for c in args.clips.split(",") if c.strip()] if args.clips else None
    records = augment_library(args.library, copies=args.copies, seed=args.seed, clips=clips)
    made = augmented_clips(Store.open(args.library))
    line = (
        f"{args.library}: version {records[-1].version} adds the copies; {len(made)} augmented clip(s) "
        "in all (leave them out with Library(path, exclude=...))"
    )
    return Result({"versions": [r.to_json() for r in records], "augmented_clips": made}, [line])


def _augment_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("library", help="library directory")
    p.add_argument("--copies", type=int, default=4, help="augmented copies of each real clip (default 4)")
    p.add_argument("--clips", default=None, help="only these clip ids (comma list; default every real clip)")


def _grow(args: argparse.Namespace) -> Result:
    from ..ingestion.grow import GROW_PARAMS, base_library, grow_library

    v = from_namespace(GROW_PARAMS, args)
    lines = []
    if not Path(args.library).exists():
        base = base_library(
            args.library,
            subjects=v["base_subjects"],
            styles=v["base_styles"],
            conditions=v["conditions"],
            seconds=v["base_seconds"],
            seed=v["seed"],
            progress=progress(0, "base library"),
        )
        lines.append(f"{args.library}: new base library of synthetic clips (version {base.version})")
    rec = grow_library(
        args.library,
        v["segments"],
        seed=v["seed"],
        per_subject=v["per_subject"],
        parts=v["parts"],
        conditions=v["conditions"],
        progress=progress(0, "indexes", "index"),
    )
    segs = ", ".join(f"{p} {n}" for p, n in sorted(rec.added["segments"].items()))
    lines.append(f"{args.library}: version {rec.version}, grown by {args.segments} segments ({segs})")
    return Result(rec.to_json(), lines)


def _grow_args(p: argparse.ArgumentParser) -> None:
    from ..ingestion.grow import GROW_PARAMS

    p.add_argument("library", help="library directory")
    add_arguments(p, (v for k, v in GROW_PARAMS.items() if k != "seed"))


COMMANDS = {
    "ingest": Command(
        "ingest",
        _ingest,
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
        (rig_option, scale_option, json_option),
    ),
    "augment": Command(
        "augment",
        _augment,
        "add augmented copies of a library's real clips",
        "Make new clips from each real clip by tempo, a periodic time warp (glide length), stroke "
        "amplitude, elbow bend, roll and asymmetry drawn within mocapdb.analysis.augment.RANGES, and "
        "ingest them with their provenance (source clip and parameters) in their params.",
        "mocapdb augment lib --copies 4 --seed 1",
        _augment_args,
        (seed_option, json_option),
    ),
    "grow": Command(
        "grow",
        _grow,
        "add many synthetic segments varied from a library's own (scale tests)",
        "Add N synthetic segments to a library as one version: synthetic subjects who play the "
        "library's strokes with their own gyro gain, tempo and phase warp, plus noise. Grown "
        "segments point at their template's clip (so they can be matched and reconstructed "
        "from) but hold no gyro of their own. A library that does not exist is first made from "
        "synthetic clips (--base-*). For index-scale tests.",
        "mocapdb grow lib --segments 1000000 --parts l_arm --conditions standing\n"
        "  mocapdb grow big --segments 4000000 --base-subjects 4   # a new library",
        _grow_args,
        (seed_option, json_option),
    ),
}
