"""The commands that measure: ``eval`` (every method on known truth) and ``study``
(inter-person reuse on synthetic subjects or real labelled recordings)."""

from __future__ import annotations

import argparse
from pathlib import Path

from ..core.body import PARTS
from ..core.errors import InputError
from . import common
from .common import Command, Result, check_outputs, check_page_name, policy, progress, version_arg

__all__ = ["COMMANDS"]


def _eval(args: argparse.Namespace) -> Result:
    from ..analysis.evaluate import table
    from ..analysis.studies import evaluate_takes

    if args.html:
        check_page_name(args.html)
        check_outputs([args.html], args.truth)
        if len(args.truth) != 1 or args.leave_cycle_out:
            raise InputError(
                "--html writes the page of one truth scored as a whole: give one truth, no --leave-cycle-out"
            )

    runs = evaluate_takes(
        args.library,
        args.truth,
        methods=tuple(m.strip() for m in args.methods.split(",") if m.strip()),
        device=args.device,
        seed=args.seed,
        condition=args.condition,
        seconds=args.seconds,
        split=args.split,
        by_cycle=args.leave_cycle_out,
        policy=policy(args),
        version=version_arg(args.version),
        progress=progress(len(args.truth), "eval", "take"),
    )
    data = {"library": str(args.library), "device": args.device, "condition": args.condition, "truths": {}}
    lines = []
    for path, truth, res in runs:
        data["truths"][path] = {m: r.to_json() for m, r in res.items()}
        lines += [
            f"{path} ({truth.duration:.1f} s, {args.device}, swim frame): mean angle error per bone, degrees",
            table(res),
            "",
        ]
    if args.html:
        lines.append(f"wrote {_eval_page(args.html, *runs[0])}")
    methods = list(runs[0][2])
    summary = {m: round(sum(float(r[m].angle_deg.mean()) for *_, r in runs) / len(runs), 3) for m in methods}
    data["mean_angle_deg"] = summary
    if len(runs) > 1:
        lines.append("mean over sequences: " + ", ".join(f"{m} {v:.2f}°" for m, v in summary.items()))
    return Result(data, lines)


def _eval_page(html: str, path: str, truth, results: dict) -> Path:
    """The session page of every method's estimate of one truth, overlaid on it, each
    with its per-bone error over time."""
    import numpy as np

    from ..core.skeleton import Motion
    from ..viz.page import body_from_motion, page_html, write_page

    bodies = [body_from_motion(truth, "truth")]
    for method, r in results.items():
        if r.estimate is not None:
            est = Motion(
                truth.t, r.estimate, truth.skeleton, np.zeros((truth.n_frames, 3)), truth.fps, method
            )
            bodies.append(body_from_motion(est, method))
    title = f"mocapdb eval · {Path(path).name}: every method against the truth"
    return write_page(html, page_html(bodies, None, title, truth=0))


def _eval_args(p: argparse.ArgumentParser) -> None:
    from ..analysis.evaluate import METHODS
    from ..core.body import CONDITIONS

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
        "--html",
        default=None,
        metavar="FILE",
        help="also write the session page of one truth: every method overlaid on it, each with its "
        "per-bone error over time",
    )
    p.add_argument(
        "--leave-cycle-out",
        action="store_true",
        help="score each cycle of the take against a library of its other cycles (LIB unused)",
    )


def _synthetic_study(args: argparse.Namespace) -> Result:
    from ..analysis.studies import inter_person_study

    res = inter_person_study(
        args.directory,
        device=args.device,
        seed=args.seed,
        real=args.real,
        progress=progress(0, "study", "library"),
    )
    parts = tuple(p.driven for p in PARTS.values())  # the bones the sensors drive
    lines = [
        "leave one subject out: mean angle error (deg), forearms and calves",
        f"{'held out':<10}{'method':<16}{'all':>7}" + "".join(f"{b:>11}" for b in parts),
    ]
    for held, by in res["leave_one_out"].items():
        for m, r in by.items():
            pb = r["per_bone"]
            lines.append(
                f"{held:<10}{m:<16}{r['angle_deg']:>7.2f}"
                + "".join(f"{pb[b]['angle_deg']:>11.2f}" for b in parts)
            )
    lines.append(
        f"\nlibrary size (held out {res['held_out_for_size_and_conditions']}): mean angle error (deg)"
    )
    for k, by in res["library_size"].items():
        lines.append(f"  {k} subject(s): " + ", ".join(f"{m} {r['angle_deg']:.2f}" for m, r in by.items()))
    lines.append("\nconditions (hybrid): mean angle error (deg)")
    for k, r in res["conditions"].items():
        pb = r["per_bone"]
        bones = "  ".join(f"{b} {pb[b]['angle_deg']:.2f}" for b in parts)
        lines.append(f"  {k:<28} all {r['angle_deg']:.2f}  {bones}")
    if "real" in res:
        lines.append(f"\nreal case {res['real']['take']}: bone-direction error (deg), all bones / forearms")
        for case in ("synthetic library", "its other cycles"):
            for m, r in res["real"][case].items():
                fore = sum(r["per_bone"][b]["direction_deg"] for b in parts[:2]) / 2
                lines.append(f"  {case:<18} {m:<15} {r['direction_deg']:6.2f} / {fore:6.2f}")
    return Result(res, lines)


def _threshold(u: dict) -> str:
    if u["fold_thresholds"] is None:
        return f"probability {u['threshold']:.2f}"
    lo, hi = u["fold_thresholds"]
    return f"each fold model's own threshold ({lo:.2f}–{hi:.2f}, chosen on its training swimmers)"


def _recorded_study(args: argparse.Namespace) -> Result:
    from ..analysis.studies import recorded_study

    res = recorded_study(
        args.directory, format=args.format, progress=progress(0, "study", "fold"), side=args.side
    )
    c = res["confusion"]
    lines = [
        f"leave one swimmer out over {len(res['swimmers'])} swimmers, {res['laps']} labelled laps",
        f"  per-lap style accuracy {100 * res['per_lap_accuracy']:.1f}%",
        "  recall: " + ", ".join(f"{s} {100 * r:.0f}%" for s, r in res["recall"].items()),
        "  confusion (rows: labels; columns: found): " + " ".join(f"{x:>12}" for x in c["columns_found"]),
        *(
            f"    {s:<12}" + " ".join(f"{x:>12}" for x in row)
            for s, row in zip(c["rows_truth"], c["matrix"], strict=True)
        ),
        f"  with laps below {_threshold(res['unsure'])} unanswered: "
        f"{100 * res['unsure']['answered_share']:.1f}% answered, "
        f"{100 * (res['unsure']['answered_accuracy'] or 0):.1f}% of them right",
        f"  unlike the library (style not given): {res['unlike']['laps']} laps",
        "  reliability (calibrated probability: laps, right): "
        + ", ".join(
            f"{b['band'][0]:.2f}–{b['band'][1]:.2f}: {b['laps']}, {100 * b['right']:.0f}%"
            for b in res["reliability"]
        ),
        f"  lap count: exact in {100 * res['lap_count_exact']:.0f}% of recordings, within ±1 in "
        f"{100 * res['lap_count_within_one']:.0f}% (thresholds chosen in each fold: "
        + "; ".join(
            f"window {c['window_s']:g} s, pause below {c['turn_share']:g}, turns ≥ {c['min_turn_s']:g} s "
            f"for {c['swimmers']}"
            for c in res.get("lap_thresholds", [])
        )
        + ")",
        "  library size → accuracy: "
        + ", ".join(f"{k} swimmer(s) {100 * v:.1f}%" for k, v in res["library_size_accuracy"].items()),
        f"  recordings read as the other wrist (--side {args.side}): "
        + ", ".join(f"{k} swimmer(s) {v}" for k, v in res["read_as_other_wrist"].items())
        + (
            f" (leaving one swimmer out, above a share chosen in each fold: "
            f"{', '.join(f'{t:g}' for t in res['wrist_thresholds'])})"
            if res.get("wrist_thresholds")
            else ""
        ),
    ]
    return Result(res, lines)


def _study(args: argparse.Namespace) -> Result:
    if args.format:
        return _recorded_study(args)
    if len(args.directory) > 1:
        raise InputError("a synthetic study reads one `mocapdb synth` directory")
    args.directory = args.directory[0]
    return _synthetic_study(args)


def _study_args(p: argparse.ArgumentParser) -> None:
    from ..analysis.analyse import ANALYSE_PARAMS
    from ..core.params import add_arguments

    p.add_argument("kind", choices=["inter-person"], help="the study")
    p.add_argument(
        "directory",
        nargs="+",
        help="a `mocapdb synth` directory with underwater swims; with --format, folders of labelled "
        "recordings, one folder per swimmer (or parents of such folders)",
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
    add_arguments(p, [ANALYSE_PARAMS["side"]])


COMMANDS = {
    "eval": Command(
        "eval",
        _eval,
        "measure every method on known truth",
        "Simulate the sensors of each truth motion, reconstruct with each method, compare with "
        "the truth; print a table per truth (mean angle error per bone) and write JSON.",
        "mocapdb eval lib swim.bvh --device waa006 "
        "--methods hybrid,action-capture,gyro-only,mean-pose --seed 1",
        _eval_args,
        (
            common.device_option,
            common.seed_option,
            common.version_option,
            common.policy_option,
            common.json_option,
        ),
    ),
    "study": Command(
        "study",
        _study,
        "inter-person reuse study on synthetic subjects or real labelled recordings",
        "Leave one subject out (library from the others, query the held-out swimmer), the effect "
        "of library size, and the condition question; with --format, on real labelled recordings "
        "(one folder per swimmer): per-lap style, confusion, lap counts, library size.",
        "mocapdb synth --out subj --subjects 4 --conditions underwater,lying,hanging,standing\n"
        "  mocapdb study inter-person subj\n"
        "  mocapdb study inter-person ../shared/data/swim-imu-brunner2019 --format brunner2019",
        _study_args,
        (common.device_option, common.seed_option, common.json_option),
    ),
}
