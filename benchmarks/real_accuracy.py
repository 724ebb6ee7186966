"""Accuracy on real human motion: the CMU front crawl 126_11 mimed lying (the only real
swimming motion we have, ../shared/data/bvh-cmu126), its sensors simulated with the
WAA-006 model, scored in the swim frame by bone direction (the angle between true and
reconstructed bone axes, deg; twist-free, so rig conventions cannot bias it).

Cases, each for the hybrid method and action capture, over noise seeds (mean ± sd over
seeds and folds):

1. ``synthetic library → real``: the built-in demo library (3 synthetic subjects × lying,
   hanging, standing × crawl) queried with the real take, default policy;
2. ``real, other cycles``: each cycle of the take reconstructed from a library of the
   take's other cycles (lying, every part from it; :func:`mocapdb.analysis.studies.leave_cycle_out`,
   2 folds). A split in halves is degenerate here: a 3.8-s half of this take holds no
   complete arm cycle (measured: 0 arm segments), so the library would have no arms;
3. ``self, ideal``: the whole take in the library and as the truth, ideal sensors (what
   the method loses even with the very motion in the library);
4. the demo library's generator at its wide spread (``synth --spread wide``), and (current
   defaults only) the demo library with 4 augmented copies of each clip.

Each case runs under every configuration of :data:`CONFIGS`: the seed's choices, the
current defaults (``auto``: per segment, the forearm's start pose and the upper arm from
the match where its calibrated confidence is at least 0.5, from the swimmer's sensors
elsewhere), each fixed pair of choices, and other options. Under the current defaults the
hybrid's error is also shown second by second over the first and last two seconds of the
take (partial strokes and start-up), beside the seconds between.

Run: ``python benchmarks/real_accuracy.py [--seeds 0,1,2] [--tag NAME --options JSON]``.
Prints the table, writes ``benchmarks/results/real_accuracy.json``. Skips (exit 0, says
so) without ../shared/data.
"""

from __future__ import annotations

import argparse
import json
import shutil
import sys
import tempfile
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from benchmarks._common import one_thread, record

one_thread()

TAKE = Path(__file__).resolve().parents[2] / "shared" / "data" / "bvh-cmu126" / "126_11_first_half.bvh"
GROUPS = {
    "forearm": ("l_forearm", "r_forearm"),
    "upper arm": ("l_upper_arm", "r_upper_arm"),
    "hand": ("l_hand", "r_hand"),
    "thigh": ("l_thigh", "r_thigh"),
    "calf": ("l_calf", "r_calf"),
    "foot": ("l_foot", "r_foot"),
    "trunk": ("trunk",),
    "head": ("head",),
}
METHODS = ("hybrid", "action-capture")
#: The configurations compared by default: the seed's choices, today's defaults (``auto``:
#: each segment's forearm start and upper arm from the match where its confidence is at
#: least 0.5, from the swimmer's sensors elsewhere), every fixed pair, and other options.
CONFIGS = {
    "seed (forearm start from the match, upper arm copied)": {"forearm_start": "match", "upper_arm": "copy"},
    "current defaults (auto)": {},
    "fixed: forearm start on gravity, upper arm copied": {"forearm_start": "gravity", "upper_arm": "copy"},
    "fixed: forearm start on gravity, upper arm on the elbow": {
        "forearm_start": "gravity",
        "upper_arm": "elbow",
    },
    "fixed: forearm start from the match, upper arm on the elbow": {
        "forearm_start": "match",
        "upper_arm": "elbow",
    },
    "+ trunk yaw from the gyro": {"trunk_yaw": "gyro"},
    "+ free legs (3 DOF)": {"legs": "free"},
    "+ kick scaled to the ankle": {"kick_scale": "gyro"},
}
#: Seconds at each end of the take whose error is shown second by second.
EDGE_SECONDS = 2


def groups(m) -> dict[str, float]:
    """Mean bone-direction error (deg) per group of bones, and over all 14 bones."""
    from mocapdb.core.skeleton import BONE_INDEX

    out = {g: float(np.mean([m.direction_deg[BONE_INDEX[b]] for b in bones])) for g, bones in GROUPS.items()}
    out["all bones"] = float(np.mean(m.direction_deg))
    return out


def edge_curve(direction: np.ndarray, t: np.ndarray) -> dict:
    """Mean bone-direction error (deg) per group in each of the first and last
    :data:`EDGE_SECONDS` seconds of the take, and in the seconds between (``direction``:
    (frames, 14), NaN where a bone was not scored; ``t``: frame times from 0)."""
    from mocapdb.core.skeleton import BONE_INDEX

    end = float(t[-1])
    spans = {f"{k}-{k + 1} s": (k, k + 1) for k in range(EDGE_SECONDS)}
    spans["middle"] = (EDGE_SECONDS, end - EDGE_SECONDS)
    spans |= {f"end-{k + 1}..end-{k} s": (end - k - 1, end - k + 1e-9) for k in reversed(range(EDGE_SECONDS))}
    out = {}
    for name, (a, b) in spans.items():
        rows = direction[(t >= a) & (t < b)]
        cols = {g: [BONE_INDEX[x] for x in bones] for g, bones in GROUPS.items()}
        cols["all bones"] = list(range(direction.shape[1]))
        out[name] = {g: _mean(rows[:, c]) for g, c in cols.items()}
    return out


def _mean(x: np.ndarray) -> float | None:
    """The mean of the scored (finite) values, None where none was scored."""
    x = x[np.isfinite(x)]
    return round(float(x.mean()), 2) if x.size else None


def summarise(rows: list[dict]) -> dict:
    """Per method and group: mean and sd over rows (seeds × folds)."""
    out = {}
    for method in METHODS:
        per = [groups(r["metrics"][method]) for r in rows]
        out[method] = {
            g: {
                "mean": round(float(np.mean([p[g] for p in per])), 2),
                "sd": round(float(np.std([p[g] for p in per])), 2),
            }
            for g in per[0]
        }
    return out


def run(seeds: tuple[int, ...], options: dict) -> dict:
    from mocapdb.analysis.augment import augment_library
    from mocapdb.analysis.evaluate import evaluate_methods, truth_in_swim_frame
    from mocapdb.analysis.studies import leave_cycle_out
    from mocapdb.ingestion import ingest
    from mocapdb.io.motion import read_motion
    from mocapdb.query import Library
    from mocapdb.synth.library import write_library

    take = read_motion(TAKE)
    truth = truth_in_swim_frame(take, "lying")
    cases, edges = {}, {}
    with tempfile.TemporaryDirectory(prefix="mocapdb-real-") as tmp:
        ground = Path(tmp) / "ground"
        entries = write_library(ground, subjects=3, seconds=20, seed=0)  # the demo's library
        for e in entries:
            ingest(Path(tmp) / "synth", [ground / e["bvh"]], e["condition"], e["subject"])
        lib = Library(Path(tmp) / "synth")
        rows = [{"metrics": evaluate_methods(lib, truth, METHODS, "waa006", s, options)} for s in seeds]
        cases["synthetic library → real"] = summarise(rows)
        wide = Path(tmp) / "wide"
        for e in write_library(wide, subjects=3, seconds=20, seed=0, spread="wide"):
            ingest(Path(tmp) / "synth-wide", [wide / e["bvh"]], e["condition"], e["subject"])
        lib = Library(Path(tmp) / "synth-wide")
        rows = [{"metrics": evaluate_methods(lib, truth, METHODS, "waa006", s, options)} for s in seeds]
        cases["wide synthetic library → real"] = summarise(rows)
        if not options:  # the current defaults: also the demo library with augmented copies
            shutil.copytree(Path(tmp) / "synth", Path(tmp) / "synth-aug")
            augment_library(Path(tmp) / "synth-aug", copies=4, seed=0)
            lib = Library(Path(tmp) / "synth-aug")
            rows = [{"metrics": evaluate_methods(lib, truth, METHODS, "waa006", s, options)} for s in seeds]
            cases["synthetic library + 4 augmented copies each → real"] = summarise(rows)
        lco = leave_cycle_out(take, "lying", METHODS, "waa006", seeds, options)
        cases["real, other cycles → cycle"] = summarise(lco)
        if not options:  # the current defaults: the error second by second at the take's ends
            t = truth.t - truth.t[0]
            lib = Library(Path(tmp) / "synth")
            per = [_frame_directions(lib, truth, s, options) for s in seeds]
            edges["synthetic library → real"] = edge_curve(np.mean(per, axis=0), t)
            stack = np.stack([r["direction_per_frame"]["hybrid"] for r in lco])
            scored = np.isfinite(stack).sum(axis=0)
            mean = np.where(scored > 0, np.nansum(stack, axis=0) / np.maximum(scored, 1), np.nan)
            edges["real, other cycles → cycle"] = edge_curve(mean, t)
        ingest(Path(tmp) / "self", [TAKE], "lying", "S126")
        policy = {"policy": {p: "lying" for p in ("l_arm", "r_arm", "l_leg", "r_leg")}, **options}
        rows = [
            {"metrics": evaluate_methods(Library(Path(tmp) / "self"), truth, METHODS, "ideal", 0, policy)}
        ]
        cases["self, ideal sensors"] = summarise(rows)
    return cases, edges


def _frame_directions(lib, truth, seed: int, options: dict) -> np.ndarray:
    """Per-frame bone-direction errors (frames, 14), deg, of the hybrid reconstruction of
    ``truth``'s simulated sensors (noise ``seed``) against ``lib``."""
    from mocapdb.analysis.evaluate import frame_errors, resample_to
    from mocapdb.signals.simulate import simulate

    res = lib.reconstruct(simulate(truth, "waa006", seed=seed), fps=None, **options)
    return frame_errors(resample_to(res.t, res.rotations, truth.t), truth.rotations)[1]


def show(cases: dict) -> None:
    cols = [*GROUPS, "all bones"]
    print(f"{'case':<34}{'method':<16}" + "".join(f"{c:>11}" for c in cols))
    for case, by in cases.items():
        for method, g in by.items():
            cells = "".join(f"{g[c]['mean']:>6.1f}±{g[c]['sd']:<4.1f}" for c in cols)
            print(f"{case:<34}{method:<16}{cells}")


def show_edges(edges: dict) -> None:
    """The per-second error at the take's ends, hybrid, current defaults."""
    cols = [*GROUPS, "all bones"]
    for case, spans in edges.items():
        print(f"-- {case}: hybrid, per second at the take's ends (mean over seeds)")
        print(f"{'span':<20}" + "".join(f"{c:>11}" for c in cols))
        for span, g in spans.items():
            print(
                f"{span:<20}" + "".join(f"{g[c]:>11.1f}" if g[c] is not None else f"{'-':>11}" for c in cols)
            )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", default="0,1,2", help="sensor-noise seeds (default 0,1,2)")
    ap.add_argument("--tag", default=None, help="run only --options, under this name")
    ap.add_argument("--options", default="{}", help="reconstruction options as JSON, e.g. '{\"k\": 3}'")
    args = ap.parse_args()
    if not TAKE.is_file():
        print(f"real data not present ({TAKE}): nothing measured")
        return
    seeds = tuple(int(s) for s in args.seeds.split(","))
    configs = {args.tag: json.loads(args.options)} if args.tag else dict(CONFIGS)
    runs = {}
    for tag, options in configs.items():
        print(f"-- {tag}: {options or 'defaults'}")
        cases, edges = run(seeds, options)
        show(cases)
        runs[tag] = {"seeds": list(seeds), "options": options, "cases": cases}
        if edges:
            show_edges(edges)
            runs[tag]["edges"] = edges
    record(
        "real_accuracy",
        {"metric": "bone direction error, deg (mean ± sd over seeds and folds)", "runs": runs},
    )


if __name__ == "__main__":
    main()
