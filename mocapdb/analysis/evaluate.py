"""Accuracy on known truth: metrics, baselines, the ``eval`` run and the studies.

Truth is a motion whose every bone is known (synthetic, or any BVH). Its sensors are
simulated with a device model, the swim is reconstructed by each method, and the result
is compared with the truth at the truth's frames:

* geodesic angle error of each bone's global rotation (deg);
* bone-direction angle error (deg): the angle between true and estimated bone axes;
* joint position error (cm) of each bone's distal joint on the truth's skeleton, root at
  the origin;
* jitter: mean magnitude of the third time-derivative of the distal joint positions
  (m/s³);
* boundary discontinuity: the largest frame-to-frame rotation at a segment boundary,
  over the median frame-to-frame rotation (1 = no jump).

Methods: ``hybrid`` and ``action-capture`` (:mod:`mocapdb.query`), ``gyro-only`` (every
sensor's bone integrated from the true initial pose with no resets — the drift
baseline; other bones keep their initial pose relative to their parent), ``mean-pose``
(every bone held at the library's mean rotation of its policy condition — the floor).
"""

from __future__ import annotations

import json
import shutil
import tempfile
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

if TYPE_CHECKING:
    from sklearn.neighbors import KNeighborsClassifier

from ..core.body import GROUND_CONDITIONS, HORIZONTAL, PARTS, SENSORS, check_policy, part_of_bone
from ..core.errors import InputError
from ..core.rotations import quat_angle, quat_apply, quat_conj, quat_mean, quat_mul, quat_slerp
from ..core.skeleton import BONE_INDEX, BONES, PARENTS, REST_DIRECTIONS, Motion, forward_kinematics
from ..ingest import ingest
from ..ingest.align import align
from ..io.bvh import read_motion, write_bvh
from ..io.recording import Recording
from ..library.schema import FRAME_WIDTH, list_column
from ..library.store import Store
from ..query import Library
from ..query.reconstruct import integrate_exact
from ..signals.features import FeatureScaler, norm_features, norm_groups
from ..signals.parts import part_features, reference_clip, segment_part
from ..signals.simulate import simulate

__all__ = [
    "METHODS",
    "Metrics",
    "StyleClassifier",
    "confusion",
    "evaluate_methods",
    "gyro_only",
    "inter_person_study",
    "leave_cycle_out",
    "mean_pose",
    "metrics",
    "recognise_styles",
    "split_evaluation",
    "split_library",
    "truth_in_swim_frame",
]

Array = NDArray[np.float64]
METHODS: tuple[str, ...] = ("hybrid", "action-capture", "gyro-only", "mean-pose")


@dataclass(frozen=True)
class Metrics:
    """Per-bone means over one sequence (arrays of 14), and the overall means."""

    angle_deg: Array
    direction_deg: Array
    position_cm: Array
    jitter: float
    discontinuity: float
    angle_sd_deg: Array | None = None  #: per-bone spread of the angle error over frames (sd)

    def to_json(self) -> dict:
        """A JSON-serialisable dict with per-bone values and overall means."""
        per = {
            b: {
                "angle_deg": round(float(a), 3),
                "direction_deg": round(float(d), 3),
                "position_cm": round(float(p), 3),
            }
            for b, a, d, p in zip(BONES, self.angle_deg, self.direction_deg, self.position_cm, strict=True)
        }
        if self.angle_sd_deg is not None:
            for b, sd in zip(BONES, self.angle_sd_deg, strict=True):
                per[b]["angle_sd_deg"] = round(float(sd), 3)
        return {
            "per_bone": per,
            "angle_deg": round(float(self.angle_deg.mean()), 3),
            "direction_deg": round(float(self.direction_deg.mean()), 3),
            "position_cm": round(float(self.position_cm.mean()), 3),
            "jitter_m_s3": round(self.jitter, 3),
            "discontinuity": round(self.discontinuity, 3),
        }


def resample_to(t_src: Array, q_src: Array, t_dst: Array) -> Array:
    """Rotations (len(t_dst), B, 4) at times ``t_dst`` by slerp between the nearest samples."""
    pos = np.interp(t_dst, t_src, np.arange(t_src.size))
    lo = np.clip(np.floor(pos).astype(np.int64), 0, t_src.size - 1)
    hi = np.minimum(lo + 1, t_src.size - 1)
    frac = np.broadcast_to((pos - lo)[:, None], (t_dst.size, q_src.shape[1]))
    return quat_slerp(q_src[lo], q_src[hi], frac)


def discontinuity(rotations: Array, owners: dict[str, Array] | None) -> float:
    """Largest frame-to-frame rotation at a segment boundary over the median one."""
    step = quat_angle(rotations[1:], rotations[:-1])  # (T−1, 14)
    # a still estimate (the mean pose) has steps of rounding noise only: over a floor of
    # 1e-9 rad they are 0, not a ratio of two noises
    median = max(float(np.median(step)), 1e-9)
    if not owners:
        return float(step.max() / median)
    worst = 0.0
    for part, owner in owners.items():
        change = np.flatnonzero(np.diff(owner) != 0)
        if change.size == 0:
            continue
        idx = list(PARTS[part].bone_indices)
        worst = max(worst, float(step[np.ix_(change, idx)].max()))
    return worst / median


def frame_errors(est: Array, truth_rotations: Array) -> tuple[Array, Array]:
    """Per frame and bone (T, 14), deg: the geodesic angle between estimated and true
    global rotations, and the angle between their bone directions."""
    angle = np.degrees(quat_angle(est, truth_rotations))
    d_est = quat_apply(est, REST_DIRECTIONS)
    d_true = quat_apply(truth_rotations, REST_DIRECTIONS)
    direction = np.degrees(np.arccos(np.clip(np.sum(d_est * d_true, axis=-1), -1, 1)))
    return angle, direction


def metrics(est: Array, truth: Motion, owners: dict[str, Array] | None = None) -> Metrics:
    """Compare estimated global rotations ``est`` (T, 14, 4), at the truth's frames, with
    ``truth``."""
    angle_frames, direction_frames = frame_errors(est, truth.rotations)
    angle, direction = angle_frames.mean(axis=0), direction_frames.mean(axis=0)
    p_est = forward_kinematics(est, truth.skeleton)[:, :, 1]
    p_true = truth.positions[:, :, 1]
    position = 100 * np.linalg.norm(p_est - p_true, axis=-1).mean(axis=0)
    dt = 1.0 / truth.fps
    jerk = np.diff(p_est, n=3, axis=0) / dt**3 if truth.n_frames > 3 else np.zeros((1, 14, 3))
    jitter = float(np.linalg.norm(jerk, axis=-1).mean())
    return Metrics(angle, direction, position, jitter, discontinuity(est, owners), angle_frames.std(axis=0))


# ------------------------------------------------------------------------ baselines


def gyro_only(rec: Recording, truth: Motion) -> Array:
    """Every sensor's bone integrated from the true initial pose over the whole recording
    (no resets); other bones keep their initial rotation relative to their parent.
    Rotations (N, 14, 4) at the recording's samples."""
    q0 = resample_to(truth.t, truth.rotations, rec.t[:1])[0]  # true pose at the first sample
    n = rec.n_samples
    out = np.empty((n, len(BONES), 4))
    driven = {}
    for sensor in rec.sensors:
        bone = SENSORS[sensor].bone
        products = integrate_exact(rec.bone_gyro(sensor), rec.rate)
        driven[BONE_INDEX[bone]] = quat_mul(q0[BONE_INDEX[bone]], products)
    for b in range(len(BONES)):  # parents come first in BONES order
        if b in driven:
            out[:, b] = driven[b]
        elif PARENTS[b] < 0:
            out[:, b] = q0[b]
        else:
            local = quat_mul(quat_conj(q0[PARENTS[b]]), q0[b])
            out[:, b] = quat_mul(out[:, PARENTS[b]], local)
    return out


def mean_pose(lib, n: int, policy: dict | None = None) -> Array:
    """Every bone at the library's mean global rotation (swim frame) over the frames of
    its part's policy condition; trunk and head over all frames. (n, 14, 4)."""
    policy = check_policy(policy)
    frames = lib.store.table("frames", lib.version, columns=["condition", "rotations"])
    conds = np.asarray(frames.column("condition").to_pylist(), dtype=object)
    rot = list_column(frames, "rotations", FRAME_WIDTH).reshape(-1, len(BONES), 4)
    pose = np.empty((len(BONES), 4))
    for b, bone in enumerate(BONES):
        part = part_of_bone(bone)
        if part is None:  # trunk and head
            rows = np.ones(len(conds), dtype=bool)
        else:
            rows = conds == policy[part]
        if not rows.any():
            rows = np.ones(len(conds), dtype=bool)
        pose[b] = quat_mean(rot[rows, b][::10])
    return np.repeat(pose[None], n, axis=0)


# ----------------------------------------------------------------------------- runs


def evaluate_methods(
    lib,
    truth: Motion,
    methods: tuple[str, ...] = METHODS,
    device: str = "waa006",
    seed: int = 0,
    options: dict | None = None,
) -> dict[str, Metrics]:
    """Simulate ``truth``'s sensors, reconstruct with each method, compare."""
    rec = simulate(truth, device, seed=seed)
    out = {}
    for method in methods:
        owners = None
        if method in ("hybrid", "action-capture"):
            res = lib.reconstruct(rec, method=method, fps=None, **(options or {}))
            est = resample_to(res.t, res.rotations, truth.t)
            owners = {
                p: np.round(np.interp(truth.t, res.t, o)).astype(np.int64) for p, o in res.owner.items()
            }
        elif method == "gyro-only":
            est = resample_to(rec.t, gyro_only(rec, truth), truth.t)
        elif method == "mean-pose":
            est = mean_pose(lib, truth.n_frames, (options or {}).get("policy"))
        else:
            raise ValueError(f"unknown method {method!r}; methods are {', '.join(METHODS)}")
        out[method] = metrics(est, truth, owners)
    return out


def truth_in_swim_frame(motion: Motion, condition: str = "underwater") -> Motion:
    """A truth motion of any rig and capture rotated into the swim frame by the same
    condition-aware alignment as ingest (a studio's Y-up frame scores every trunk ~90° off)."""
    return align(motion, condition)[0]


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
    complete cycle). Returns one row per seed: ``{"seed", "metrics": {method: Metrics}}``,
    the metrics frame-weighted over the scored frames (position, jitter, discontinuity 0)."""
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
            for lib, scored in held:
                for method in methods:
                    res = lib.reconstruct(rec, method=method, fps=None, policy=policy, **(options or {}))
                    err = np.stack(frame_errors(resample_to(res.t, res.rotations, truth.t), truth.rotations))
                    totals[method][0] += (err * scored).sum(axis=1)
                    totals[method][1] += scored.sum(axis=0)
            zero = np.zeros(len(BONES))
            res_m = {
                m: Metrics(s[0] / np.maximum(n, 1), s[1] / np.maximum(n, 1), zero, 0.0, 0.0)
                for m, (s, n) in totals.items()
            }
            rows.append({"seed": seed, "metrics": res_m})
    return rows


def table(results: dict[str, Metrics], bones: tuple[str, ...] = BONES) -> str:
    """A text table: mean angle error per bone (rows) and method (columns), then overall
    angle, direction, position, jitter and discontinuity."""
    methods = list(results)
    width = max(14, *(len(m) + 2 for m in methods))
    lines = [f"{'bone':<13}" + "".join(f"{m:>{width}}" for m in methods)]
    for b in bones:
        i = BONE_INDEX[b]
        lines.append(f"{b:<13}" + "".join(f"{results[m].angle_deg[i]:>{width}.1f}" for m in methods))
    rows = [
        ("mean angle°", lambda r: r.angle_deg.mean()),
        ("direction°", lambda r: r.direction_deg.mean()),
        ("position cm", lambda r: r.position_cm.mean()),
        ("jitter m/s³", lambda r: r.jitter),
        ("discontinuity", lambda r: r.discontinuity),
    ]
    lines.append("-" * len(lines[0]))
    for name, f in rows:
        lines.append(f"{name:<13}" + "".join(f"{f(results[m]):>{width}.1f}" for m in methods))
    return "\n".join(lines)


# -------------------------------------------------------------------------- studies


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
    entries = json.loads((directory / "manifest.json").read_text())["clips"]
    subjects = sorted({e["subject"] for e in entries})
    swims = {e["subject"]: directory / e["bvh"] for e in entries if e["condition"] == "underwater"}
    if len(subjects) < 2 or not swims:
        raise ValueError("the study needs at least two subjects and their underwater swims")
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


# ------------------------------------------------------------------ style recognition

#: The smartwatch labels (Brunner et al.) as our stroke names.
STYLE_OF_LABEL = {1: "crawl", 2: "breaststroke", 3: "backstroke", 4: "butterfly"}


@dataclass(frozen=True, eq=False)
class StyleClassifier:
    """k-nearest-neighbour vote (scikit-learn's ``KNeighborsClassifier``, exact search)
    over a library's arm segments of one condition, on the library's standardised and
    group-weighted features (:class:`~mocapdb.signals.features.FeatureScaler`)."""

    styles: tuple[str, ...]
    knn: KNeighborsClassifier  # scikit-learn's (imported when fitted)
    scaler: object
    invariant: bool
    k: int
    spec: object = None

    @classmethod
    def fit(cls, lib, condition: str = "standing", invariant: bool = False, k: int = 5) -> StyleClassifier:
        """From the arm segments of ``condition`` in library ``lib``: their features
        (``invariant``: :func:`~mocapdb.signals.features.norm_features` of their gyro as the
        reference device reads it)."""
        rows = [r for r in lib.segments.values() if PARTS[r.part].kind == "arm" and r.condition == condition]
        if not rows:
            raise ValueError(f"the library has no arm segments from {condition}")
        styles = tuple(sorted({r.stroke for r in rows}))
        if invariant:  # the stored gyro is unclipped: clip it as a sensor would
            x = np.stack(
                [
                    norm_features(
                        reference_clip(lib.segments.gyro(r.segment_id), PARTS[r.part].sensor), r.duration
                    )
                    for r in rows
                ]
            )
            spec = None
            scaler = FeatureScaler.fit_groups(x, *norm_groups())
        else:
            spec = lib.spec
            x = np.stack([r.features for r in rows])
            scaler = FeatureScaler.fit(x, spec)
        from sklearn.neighbors import KNeighborsClassifier  # here: scikit-learn's import is slow

        knn = KNeighborsClassifier(n_neighbors=min(k, len(rows)), algorithm="brute")
        knn.fit(scaler.transform(x), [r.stroke for r in rows])
        return cls(styles, knn, scaler, invariant, k, spec)

    def predict(self, features: Array) -> list[str]:
        """The majority style of the ``k`` nearest library segments of each row."""
        return [str(s) for s in self.knn.predict(self.scaler.transform(features))]


def recognise_styles(clf: StyleClassifier, rec: Recording, sensor: str = "l_wrist") -> tuple[list, list[str]]:
    """(segments, predicted style of each) of one wrist of a recording."""
    part = next(name for name, p in PARTS.items() if p.sensor == sensor and p.kind == "arm")
    cut = segment_part(rec, part)
    if not cut.segments:
        return [], []
    if clf.invariant:
        x = np.stack([norm_features(cut.gyro[s.start : s.stop], s.duration) for s in cut.segments])
    else:
        x = part_features(cut, clf.spec)
    return list(cut.segments), clf.predict(x)


def confusion(truth: list[str], predicted: list[str], styles: tuple[str, ...]) -> dict:
    """Accuracy, per-style recall and the confusion matrix (rows truth, columns predicted;
    pairs naming another style are left out)."""
    idx = {s: i for i, s in enumerate(styles)}
    pairs = [(t, p) for t, p in zip(truth, predicted, strict=True) if t in idx and p in idx]
    if pairs:
        from sklearn.metrics import confusion_matrix  # here: its import is slow (~0.9 s)

        m = confusion_matrix([t for t, _ in pairs], [p for _, p in pairs], labels=list(styles))
    else:
        m = np.zeros((len(styles), len(styles)), dtype=np.int64)
    total = m.sum()
    return {
        "styles": list(styles),
        "accuracy": round(float(np.trace(m) / total), 4) if total else None,
        "recall": {
            s: (round(float(m[i, i] / m[i].sum()), 4) if m[i].sum() else None) for s, i in idx.items()
        },
        "matrix": m.tolist(),
        "segments": int(total),
    }
