"""Studies: a real take split in time or cycle by cycle against a library of its own other
parts, leave-one-subject-out over synthetic subjects, and leave-one-swimmer-out over real
labelled recordings (per-lap style, lap counts, library size).

Anything a study chooses from data is chosen on the training side only; the held-out
subject, swimmer or cycle scores it.
"""

from __future__ import annotations

import json
import math
import shutil
import tempfile
from collections.abc import Sequence
from dataclasses import asdict
from itertools import pairwise
from pathlib import Path

import numpy as np

from ..core.body import GROUND_CONDITIONS, HORIZONTAL, PARTS, part_of_bone
from ..core.errors import InputError
from ..core.skeleton import BONE_INDEX, BONES, Motion
from ..ingestion import ingest
from ..io.bvh_writer import write_bvh
from ..io.motion import read_motion
from ..io.recording_files import RECORDING_SUFFIXES, read_recording
from ..library.store import Store
from ..query import Library
from ..signals.laps import choose_thresholds, lap_count_errors
from ..signals.simulate import simulate
from .analyse import analyse, covering_lap, label_laps
from .evaluate import METHODS, Metrics, evaluate_methods, frame_errors, resample_to, truth_in_swim_frame
from .style import StyleModel

__all__ = [
    "build_library",
    "evaluate_takes",
    "inter_person_study",
    "leave_cycle_out",
    "recorded_study",
    "split_evaluation",
    "split_library",
]


def split_library(
    truth: Motion,
    fraction: float,
    library: str | Path,
    condition: str = "lying",
    stroke: str = "crawl",
    first: bool = True,
) -> tuple[Motion, dict[str, str]]:
    """Cut a truth in the swim frame at ``fraction`` of its frames and ingest one side into
    ``library`` (the first part, or the rest when not ``first``) as ``condition`` (``lying``
    for ``underwater``); return the other side and the policy that matches every part from
    that condition."""
    if not 0.1 <= fraction <= 0.9:
        raise InputError(f"the split fraction must be 0.1–0.9, got {fraction}")
    ground = condition if condition in GROUND_CONDITIONS else "lying"
    cut = int(round(fraction * truth.n_frames))
    head, tail = truth.slice(0, cut), truth.slice(cut, truth.n_frames)
    part, rest = (head, tail) if first else (tail, head)
    with tempfile.TemporaryDirectory(prefix="mocapdb-split-") as tmp:
        bvh = write_bvh(part, Path(tmp) / f"{Path(library).name}_library_part.bvh")
        report = ingest(library, [bvh], ground, "REAL", stroke=stroke)
    if report.rejected:
        raise InputError(f"the library part cannot be ingested ({report.rejected[0][1]})", library)
    return rest, dict.fromkeys(PARTS, ground)


def split_evaluation(
    take: Motion,
    condition: str = "lying",
    fraction: float = 0.5,
    methods: tuple[str, ...] = ("hybrid", "action-capture"),
    device: str = "waa006",
    seeds: tuple[int, ...] = (0,),
    options: dict | None = None,
    folds: int = 2,
    stroke: str = "crawl",
) -> list[dict]:
    """A real take split in time: a library of one part (ingested as ``condition``, every
    part matched from it), the other part the truth, in the swim frame. Fold 0 takes the
    first ``fraction`` as the library, fold 1 the rest. Returns one row per fold and seed:
    ``{"fold", "seed", "library_s", "truth_s", "metrics": {method: Metrics}}``."""
    aligned = truth_in_swim_frame(take, condition)
    rows = []
    with tempfile.TemporaryDirectory(prefix="mocapdb-split-") as tmp:
        for fold in range(min(folds, 2)):  # fold 1: the rest is the library
            lib_path = Path(tmp) / f"lib{fold}"
            truth, policy = split_library(aligned, fraction, lib_path, condition, stroke, first=fold == 0)
            lib = Library(lib_path)
            for seed in seeds:
                res = evaluate_methods(
                    lib, truth, methods, device, seed, {"policy": policy, **(options or {})}
                )
                rows.append(
                    {
                        "fold": fold,
                        "seed": seed,
                        "library_s": round(aligned.duration - truth.duration, 3),
                        "truth_s": round(truth.duration, 3),
                        "metrics": res,
                    }
                )
    return rows


def leave_cycle_out(
    take: Motion,
    condition: str = "lying",
    methods: tuple[str, ...] = ("hybrid", "action-capture"),
    device: str = "waa006",
    seeds: tuple[int, ...] = (0,),
    options: dict | None = None,
    folds: int = 2,
) -> list[dict]:
    """Each cycle of a real take reconstructed from a library of the take's *other*
    cycles: the take is ingested (as ``condition``, every part matched from it) and its
    sensors simulated; in fold f the library segments with index ≡ f (mod ``folds``) of
    every part are excluded and each part's bones are scored on the frames of its excluded
    segments (trunk and head, which no match drives, on every frame). A split in time for
    a take too short to cut in halves (3 arm cycles per side in CMU 126_11: a half holds no
    complete cycle). Returns one row per seed: ``{"seed", "metrics": {method: Metrics},
    "direction_per_frame": {method: (frames, 14) deg}}``, the metrics frame-weighted over
    the scored frames (position, jitter, discontinuity 0), the per-frame bone-direction
    errors NaN where a bone was not scored."""
    truth = truth_in_swim_frame(take, condition)
    policy = dict.fromkeys(PARTS, condition)
    rows = []
    with tempfile.TemporaryDirectory(prefix="mocapdb-lco-") as tmp:
        bvh = write_bvh(truth, Path(tmp) / "take.bvh")
        ingest(Path(tmp) / "lib", [bvh], condition, "REAL")
        segs = Store.open(Path(tmp) / "lib").table(
            "segments", columns=["segment_id", "part", "index", "start_frame", "stop_frame"]
        )
        segs = segs.to_pylist()
        axial = [BONE_INDEX[b] for b in BONES if part_of_bone(b) is None]
        held = []  # per fold: the library without its segments, and the frames they score
        for fold in range(folds):
            out = [s for s in segs if s["index"] % folds == fold]
            scored = np.zeros((truth.n_frames, len(BONES)), dtype=bool)
            scored[:, axial] = fold == 0  # trunk and head: every frame, once
            for s in out:
                scored[s["start_frame"] : s["stop_frame"], list(PARTS[s["part"]].bone_indices)] = True
            held.append((Library(Path(tmp) / "lib", exclude=[s["segment_id"] for s in out]), scored))
        for seed in seeds:
            rec = simulate(truth, device, seed=seed)
            totals = {m: [np.zeros((2, len(BONES))), np.zeros(len(BONES))] for m in methods}
            per_frame = {m: np.full((truth.n_frames, len(BONES)), np.nan) for m in methods}
            for lib, scored in held:
                for method in methods:
                    res = lib.reconstruct(rec, method=method, fps=None, policy=policy, **(options or {}))
                    err = np.stack(frame_errors(resample_to(res.t, res.rotations, truth.t), truth.rotations))
                    totals[method][0] += (err * scored).sum(axis=1)
                    totals[method][1] += scored.sum(axis=0)
                    per_frame[method][scored] = err[1][scored]  # each frame's bone scored in one fold
            zero = np.zeros(len(BONES))
            res_m = {
                m: Metrics(s[0] / np.maximum(n, 1), s[1] / np.maximum(n, 1), zero, 0.0, 0.0)
                for m, (s, n) in totals.items()
            }
            rows.append({"seed": seed, "metrics": res_m, "direction_per_frame": per_frame})
    return rows


#: The fewest frames a truth may have (its sensors are simulated by a spline through them).
MIN_TRUTH_FRAMES = 4


def evaluate_takes(
    library: str | Path,
    truths: list[str | Path],
    methods: tuple[str, ...] = METHODS,
    device: str = "waa006",
    seed: int = 0,
    condition: str = "underwater",
    seconds: float = 0.0,
    split: float | None = None,
    by_cycle: bool = False,
    policy: dict | None = None,
    version: int | str | None = None,
    progress=None,
) -> list[tuple[str, Motion, dict[str, Metrics]]]:
    """Every method on each truth (``mocapdb eval``): (path, the truth as scored, its
    metrics by method) per truth, read from any rig and brought into the swim frame as
    ingest aligns ``condition`` (its first ``seconds`` only, if given). Scored against
    ``library``; with ``split`` (one take), against a library made at ``library`` from its
    first ``split`` of it; with ``by_cycle`` (one take), each cycle against a
    library of its other cycles (``library`` unused)."""
    if not (math.isfinite(seconds) and seconds >= 0):
        raise InputError(f"--seconds must be 0 (the whole take) or more, got {seconds}")
    methods = tuple(methods)
    bad = [m for m in methods if m not in METHODS]
    if bad or not methods:
        raise InputError(f"unknown method {', '.join(bad) or '(none)'}; methods are {', '.join(METHODS)}")
    if (split is not None or by_cycle) and len(truths) != 1:
        raise InputError("--split and --leave-cycle-out take one truth (a real take)")
    if split is not None and by_cycle:
        raise InputError("give --split or --leave-cycle-out, not both")
    if split is not None and Path(library).exists():
        raise InputError("exists: --split builds the library afresh from the take", library)
    out = []
    for i, path in enumerate(truths):
        if progress:
            progress(i, len(truths), Path(path).name)
        if not Path(path).is_file():  # a FIFO with no writer would be waited on for ever
            raise InputError("no such file" if not Path(path).exists() else "not a regular file", path)
        take = read_motion(path)
        if seconds:
            take = take.slice(0, min(take.n_frames, max(1, int(seconds * take.fps))))
        if take.n_frames < MIN_TRUTH_FRAMES:
            raise InputError(
                f"{take.n_frames} frames{' in its first --seconds' if seconds else ''}: a truth needs "
                f"at least {MIN_TRUTH_FRAMES} to simulate its sensors from",
                path,
            )
        if by_cycle:  # the methods that match (the baselines need no library)
            matched = tuple(m for m in methods if m in ("hybrid", "action-capture"))
            if not matched:
                raise InputError("--leave-cycle-out scores hybrid and action-capture; give one of them")
            out.append(
                (str(path), take, leave_cycle_out(take, condition, matched, device, (seed,))[0]["metrics"])
            )
            continue
        truth, parts = truth_in_swim_frame(take, condition), dict(policy or {})
        if split is not None:
            truth, split_policy = split_library(truth, split, library, condition)
            parts = {**split_policy, **parts}
        lib = Library(library, version=version)
        out.append((str(path), truth, evaluate_methods(lib, truth, methods, device, seed, {"policy": parts})))
    if progress:
        progress(len(truths), len(truths), "done")
    return out


def build_library(
    path: Path,
    ground_dir: Path,
    entries: list[dict],
    subjects: set[str],
    conditions: tuple[str, ...] = GROUND_CONDITIONS,
) -> Path:
    """Ingest the manifest ``entries`` of ``subjects`` and ``conditions`` into ``path``."""
    for e in entries:
        if e["subject"] in subjects and e["condition"] in conditions:
            ingest(path, [ground_dir / e["bvh"]], e["condition"], e["subject"], stroke=e["style"])
    return path


def inter_person_study(
    directory: str | Path,
    methods: tuple[str, ...] = ("hybrid", "action-capture"),
    device: str = "waa006",
    seed: int = 0,
    sizes: tuple[int, ...] = (1, 2, 4),
    real: str | Path | None = None,
    real_condition: str = "lying",
    progress=None,
) -> dict:
    """Leave-one-subject-out over a synthetic directory (``mocapdb synth`` with the
    underwater condition among its conditions): for each subject, a library of the
    others, queried with that subject's underwater swim; then the effect of library size
    (first ``sizes`` other subjects), and the condition question (arms from standing,
    lying or hanging; legs from lying or hanging) on the first held-out subject. A
    ``real`` take (a BVH of real motion captured as ``real_condition``) is the real case
    beside them: scored against the library of the synthetic subjects, and against a
    library of its own other cycles (:func:`leave_cycle_out`). ``progress`` (done, total,
    name) follows the libraries built and scored."""
    directory = Path(directory)
    if not (directory / "manifest.json").is_file():
        raise InputError("no manifest.json: give a directory written by `mocapdb synth`", directory)
    entries = json.loads((directory / "manifest.json").read_text())["clips"]
    subjects = sorted({e["subject"] for e in entries})
    swims = {e["subject"]: directory / e["bvh"] for e in entries if e["condition"] == "underwater"}
    if len(subjects) < 2 or not swims:
        raise InputError("the study needs at least two subjects and their underwater swims", directory)
    tmp = Path(tempfile.mkdtemp(prefix="mocapdb-study-"))
    out: dict = {"leave_one_out": {}, "library_size": {}, "conditions": {}}
    n_cond = len(GROUND_CONDITIONS) * len([c for c in GROUND_CONDITIONS if c in HORIZONTAL])
    total = len(swims) + len([k for k in sizes if k < len(subjects)]) + n_cond + (real is not None)
    step = iter(range(1, total + 1))

    def tick(name: str) -> None:
        if progress:
            progress(min(next(step), total), total, name)

    try:
        for held in subjects:
            if held not in swims:
                continue
            tick(f"leave out {held}")
            lib_path = build_library(tmp / f"loo_{held}", directory, entries, set(subjects) - {held})
            res = evaluate_methods(Library(lib_path), read_motion(swims[held]), methods, device, seed)
            out["leave_one_out"][held] = {m: r.to_json() for m, r in res.items()}
        held = next(s for s in subjects if s in swims)
        others = [s for s in subjects if s != held]
        truth = read_motion(swims[held])
        for k in sizes:
            if k > len(others):
                continue
            tick(f"library of {k}")
            lib_path = build_library(tmp / f"size_{k}", directory, entries, set(others[:k]))
            res = evaluate_methods(Library(lib_path), truth, methods, device, seed)
            out["library_size"][str(k)] = {m: r.to_json() for m, r in res.items()}
        lib = Library(build_library(tmp / "all", directory, entries, set(others)))
        for arms in GROUND_CONDITIONS:
            for legs in (c for c in GROUND_CONDITIONS if c in HORIZONTAL):  # legs lie along the ground
                tick(f"arms {arms}, legs {legs}")
                policy = {p: arms if PARTS[p].kind == "arm" else legs for p in PARTS}
                res = evaluate_methods(lib, truth, ("hybrid",), device, seed, {"policy": policy})
                out["conditions"][f"arms={arms},legs={legs}"] = res["hybrid"].to_json()
        out["held_out_for_size_and_conditions"] = held
        if real is not None:
            tick("real take")
            take = read_motion(real)
            truth = truth_in_swim_frame(take, real_condition)
            synthetic = evaluate_methods(lib, truth, methods, device, seed)
            own = leave_cycle_out(take, real_condition, methods, device, (seed,))[0]["metrics"]
            out["real"] = {
                "take": str(real),
                "synthetic library": {m: r.to_json() for m, r in synthetic.items()},
                "its other cycles": {m: r.to_json() for m, r in own.items()},
            }
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    return out


def _recordings_in(folder: Path) -> list[Path]:
    """What a swimmer's folder holds: its recordings (a README or BVH takes are none)."""
    return sorted(
        p
        for p in folder.iterdir()
        if p.is_file() and p.suffix.lower() in RECORDING_SUFFIXES and not p.name.startswith(".")
    )


def swimmer_folders(directories: str | Path | Sequence[str | Path]) -> dict[str, list[Path]]:
    """The swimmers of one or more folders of labelled recordings: each folder is one
    swimmer's (it holds recording files), holds one folder per swimmer, or is a parent of
    such folders (e.g. ``../shared/data`` holding both Brunner folders). {swimmer: files}, by
    name; a swimmer named in two folders is an :class:`InputError`."""
    dirs = [Path(directories)] if isinstance(directories, str | Path) else [Path(d) for d in directories]
    swimmers: dict[str, list[Path]] = {}
    where: dict[str, Path] = {}
    for top in dirs:
        if not top.is_dir():
            raise InputError("is not a folder of swimmer folders", top)
        subfolders = sorted(d for d in top.iterdir() if d.is_dir() and not d.name.startswith("."))
        # a folder of recordings alone is one swimmer's; one with folders, their parent (a
        # README beside them is no recording)
        children = subfolders or [top]
        for d in children:
            files = _recordings_in(d)
            folders = [d] if files else sorted(x for x in d.iterdir() if x.is_dir())
            for f in folders:
                got = _recordings_in(f)
                if not got:
                    continue
                if f.name in swimmers:
                    raise InputError(f"swimmer {f.name} is in both {where[f.name]} and {f.parent}", top)
                swimmers[f.name], where[f.name] = got, f.parent
    if len(swimmers) < 2:
        raise InputError("the study needs at least two swimmer folders of labelled recordings", dirs[0])
    return dict(sorted(swimmers.items()))


def library_sizes(n: int) -> list[int]:
    """The library sizes a study measures with ``n`` swimmers to learn from: 1, 2, 4, 8, …
    below ``n`` (but not within a quarter of it), then ``n`` (17 of the 18 shared swimmers:
    1, 2, 4, 8, 17)."""
    sizes, k = [], 1
    while k < n and (k <= 0.75 * n or k < 4):  # a size next to n adds nothing to n's figure
        sizes.append(k)
        k *= 2
    return [*sizes, n]


def recorded_study(
    directory: str | Path | Sequence[str | Path],
    format: str = "brunner2019",
    wrist: str = "left",
    progress=None,
    side: str = "auto",
    unsure: float | None = None,
) -> dict:
    """Leave one swimmer out over folders of labelled recordings (one folder per swimmer,
    :func:`swimmer_folders`): per-lap style accuracy, per-style recall and confusion, lap-count error per
    recording, and the effect of library size (:func:`library_sizes` of the N−1 other
    swimmers, the first k in name order).
    ``side`` is :func:`analyse`'s; ``read_as_other_wrist`` counts, per library size, the
    recordings its wrist check read as the other wrist's.

    Nested: each fold's model, and its lap calibration (out-of-fold laps of the fold's own
    training swimmers, :class:`~mocapdb.library.style.LapCalibration`), learn from the
    training swimmers alone; the held swimmer is scored only. Every lap is answered for
    ``per_lap_accuracy``; ``unsure`` gives the share of laps whose calibrated probability
    reaches a threshold, and the accuracy on those: ``unsure`` if given, else each fold
    model's own (:attr:`~mocapdb.library.style.LapCalibration.unsure`, chosen on its
    training swimmers' out-of-fold laps); ``reliability`` the share right per band of
    probability."""
    swimmers = swimmer_folders(directory)
    tmp = Path(tempfile.mkdtemp(prefix="mocapdb-rstudy-"))
    try:
        # one ingest, one version: every fold below leaves swimmers out of it
        labels = {str(f): {"subject": name} for name, files in swimmers.items() for f in files}
        files = [f for fs in swimmers.values() for f in fs]
        ingest(tmp / "lib", files, None, None, format=format, wrist=wrist, labels=labels)
        folds = _SwimmerFolds(tmp / "lib", swimmers, format, wrist, side, progress)
        names = list(swimmers)
        loo_pairs, loo_counts, sizes, flipped = [], [], {}, {}
        for held in names:
            pairs, counts = folds.run(held, [s for s in names if s != held])
            loo_pairs += [(held, *p) for p in pairs]
            loo_counts += [{"swimmer": held, **c} for c in counts]
        for k in library_sizes(len(names) - 1)[:-1]:  # the last is the leave-one-out above
            right = total_laps = 0
            for held in names:
                # every lap answered: no calibration needed
                pairs, counts = folds.run(held, [s for s in names if s != held][:k], calibrate=False)
                right += sum(t == f for t, f, *_ in pairs)
                total_laps += len(pairs)
                flipped[str(k)] = flipped.get(str(k), 0) + sum(c["read_as_other_wrist"] for c in counts)
            sizes[str(k)] = round(right / total_laps, 4) if total_laps else None
        sizes[str(len(names) - 1)] = (
            round(float(np.mean([t == f for _, t, f, *_ in loo_pairs])), 4) if loo_pairs else None
        )
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    flipped[str(len(names) - 1)] = sum(c["read_as_other_wrist"] for c in loo_counts)
    return _recorded_summary(names, loo_pairs, loo_counts, sizes, flipped, unsure)


class _SwimmerFolds:
    """The folds of a study over labelled recordings: the library of every swimmer's
    recordings at ``lib``, and a fold that leaves some swimmers out of it."""

    def __init__(
        self, lib: Path, swimmers: dict[str, list[Path]], format: str, wrist: str, side: str, progress
    ):
        self.lib, self.side, self.progress = lib, side, progress
        library = Library(lib)
        clips = library.store.table("clips", library.version, columns=["clip_id", "subject"]).to_pylist()
        self.by_subject: dict[str, set[str]] = {}
        for c in clips:
            self.by_subject.setdefault(c["subject"], set()).add(c["clip_id"])
        self.recs = {
            n: [read_recording(f, format=format, wrist=wrist) for f in fs] for n, fs in swimmers.items()
        }
        # each recording's lap count against its labels under every threshold of the grid:
        # a fold chooses the lap thresholds on its library's swimmers' rows
        self.lap_errors = {
            n: lap_count_errors(rs, [len(label_laps(r)) for r in rs]) for n, rs in self.recs.items()
        }
        self.names = list(swimmers)
        self.total = len(self.names) ** 2
        self.done = 0

    def run(self, held: str, library_of: list[str], calibrate: bool = True) -> tuple[list, list]:
        """(true style, found style, whether the lap was unlike the library, calibrated
        probability, the model's unsure threshold) per labelled lap of swimmer ``held``
        against a library of the swimmers ``library_of``, and per recording its lap counts."""
        keep = set(library_of)
        excluded = set().union(*(self.by_subject[s] for s in self.names if s not in keep))
        sub = Library(self.lib, exclude=excluded)
        model = StyleModel.fit(sub, calibrate=calibrate)
        chosen = choose_thresholds(np.concatenate([self.lap_errors[s] for s in library_of]))
        pairs, counts = [], []
        for rec in self.recs[held]:
            out = analyse(sub, rec, model=model, side=self.side, lap_thresholds=chosen)
            found, truth = out["laps"], label_laps(rec)
            for a, b, style in truth:
                k = covering_lap(found, a, b)
                # analysed with every lap answered: the voted style (given or not: an unlike
                # lap's, or one whose arms disagree, is not), whether it was withheld so,
                # its calibrated probability
                lap = found[k] if k is not None else {"candidates": [], "style_probability": None}
                voted = lap["candidates"][0]["style"] if lap["candidates"] else None
                p = lap["style_probability"] or 0.0
                withheld = bool(lap.get("unlike")) or bool(lap.get("arms_disagree"))
                pairs.append((style, voted, withheld, float(p), model.calibration.unsure))
            counts.append(
                {
                    "recording": Path(str(rec.meta.get("source"))).name,
                    "laps": len(truth),
                    "found": len(found),
                    "read_as_other_wrist": any(
                        w["styles_from"] != w["read_as"] for w in out["wrists"].values()
                    ),
                    "lap_thresholds": asdict(chosen),
                    # per wrist checked: (share of strokes like the other wrist's, the fold's threshold)
                    "wrist_check": [
                        (w["other_wrist_share"], w["other_wrist_threshold"]) for w in out["wrists"].values()
                    ],
                }
            )
        self.done += 1
        if self.progress:
            self.progress(min(self.done, self.total), self.total, held)
        return pairs, counts


#: The calibrated lap probabilities a study's reliability table groups laps by.
RELIABILITY_BANDS = (0.0, 0.5, 0.7, 0.8, 0.9, 0.95, 1.0)


def reliability(probability: np.ndarray, right: np.ndarray) -> list[dict]:
    """Per band of :data:`RELIABILITY_BANDS`: its laps, the share right and their mean
    probability (calibrated probabilities match the share right)."""
    out = []
    for lo, hi in pairwise(RELIABILITY_BANDS):
        m = (probability >= lo) & ((probability < hi) if hi < 1.0 else (probability <= hi))
        if m.any():
            out.append(
                {
                    "band": [lo, hi],
                    "laps": int(m.sum()),
                    "right": round(float(right[m].mean()), 4),
                    "mean_probability": round(float(probability[m].mean()), 4),
                }
            )
    return out


def _chosen_thresholds(counts: list[dict]) -> list[dict]:
    """Each distinct choice of lap thresholds among the folds, with its held-out swimmers."""
    held: dict[tuple, set[str]] = {}
    for c in counts:
        if "lap_thresholds" in c:
            held.setdefault(tuple(sorted(c["lap_thresholds"].items())), set()).add(c["swimmer"])
    return [{**dict(k), "swimmers": len(v)} for k, v in sorted(held.items(), key=lambda kv: -len(kv[1]))]


def _recorded_summary(
    names: list[str], loo_pairs: list, loo_counts: list, sizes: dict, flipped: dict, unsure: float | None
) -> dict:
    """The study's figures from the leave-one-out laps (swimmer, true, found, unlike,
    calibrated probability, the fold model's unsure threshold) and counts."""
    styles = sorted({t for _, t, *_ in loo_pairs})
    cols = [*styles, "missed"]
    matrix = [
        [sum(1 for _, t, f, *_ in loo_pairs if t == s and (f or "missed") == c) for c in cols] for s in styles
    ]
    errors = [c["found"] - c["laps"] for c in loo_counts]
    right = np.array([t == f for _, t, f, *_ in loo_pairs], dtype=bool)
    prob = np.array([p for *_, p, _ in loo_pairs], dtype=np.float64)
    chosen = np.array([u for *_, u in loo_pairs], dtype=np.float64)
    unlike = np.array([x[3] for x in loo_pairs], dtype=bool)
    answered = (prob >= (chosen if unsure is None else unsure)) & ~unlike
    truth = np.array([t for _, t, *_ in loo_pairs], dtype=object)
    return {
        "swimmers": names,
        "laps": len(loo_pairs),
        "per_lap_accuracy": round(float(right.mean()), 4) if loo_pairs else None,
        "recall": {
            s: round(float(np.mean([f == s for _, t, f, *_ in loo_pairs if t == s])), 4) for s in styles
        },
        "confusion": {"rows_truth": styles, "columns_found": cols, "matrix": matrix},
        "per_swimmer_accuracy": {
            h: round(float(np.mean([t == f for s, t, f, *_ in loo_pairs if s == h])), 4)
            for h in names
            if any(s == h for s, *_ in loo_pairs)
        },
        # laps whose calibrated probability is below `unsure` are left unanswered
        "unsure": {
            "threshold": unsure if unsure is not None else "each fold's own",
            "fold_thresholds": [round(float(chosen.min()), 3), round(float(chosen.max()), 3)]
            if unsure is None and loo_pairs
            else None,
            "answered_share": round(float(answered.mean()), 4) if loo_pairs else None,
            "answered_accuracy": round(float(right[answered].mean()), 4) if answered.any() else None,
            "recall_answered": {
                st: round(float(right[answered & (truth == st)].mean()), 4)
                for st in styles
                if (answered & (truth == st)).any()
            },
        },
        # laps of the held-out swimmer called unlike the library (style not given)
        "unlike": {
            "laps": int(unlike.sum()),
            "share": round(float(unlike.mean()), 4) if loo_pairs else None,
            "right_if_answered": round(float(right[unlike].mean()), 4) if unlike.any() else None,
        },
        "reliability": reliability(prob, right),
        "lap_count": loo_counts,
        "lap_count_within_one": round(float(np.mean(np.abs(errors) <= 1)), 4) if errors else None,
        "lap_count_exact": round(float(np.mean(np.asarray(errors) == 0)), 4) if errors else None,
        # the lap thresholds each fold chose on its library's swimmers (held swimmers per choice)
        "lap_thresholds": _chosen_thresholds(loo_counts),
        "wrist_thresholds": sorted(
            {t for c in loo_counts for _, t in c.get("wrist_check", []) if t is not None}
        ),
        "library_size_accuracy": sizes,
        # recordings the wrist check read as from the other wrist (all were worn as read)
        "read_as_other_wrist": flipped,
    }
