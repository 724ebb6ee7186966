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

from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

if TYPE_CHECKING:
    pass

from ..core.body import PARTS, SENSORS, check_policy, part_of_bone
from ..core.rotations import quat_angle, quat_apply, quat_conj, quat_mean_spread, quat_mul, quat_slerp
from ..core.skeleton import BONE_INDEX, BONES, PARENTS, REST_DIRECTIONS, Motion, forward_kinematics
from ..ingestion.align import align
from ..io.recording import Recording
from ..library.schema import FRAME_WIDTH, list_column
from ..query.reconstruct import integrate_exact
from ..signals.simulate import simulate

__all__ = [
    "METHODS",
    "Metrics",
    "evaluate_methods",
    "gyro_only",
    "mean_pose",
    "metrics",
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
    #: the estimate scored: global rotations (T, 14, 4) at the truth's frames (not in JSON)
    estimate: Array | None = field(default=None, repr=False, compare=False)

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
    return Metrics(
        angle, direction, position, jitter, discontinuity(est, owners), angle_frames.std(axis=0), estimate=est
    )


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
    """Every bone at the library's mean global rotation (swim frame; the eigenvector mean,
    :func:`~mocapdb.core.rotations.quat_mean_spread`, whatever order the frames are read
    in) over the frames of its part's policy condition; trunk and head over all frames.
    (n, 14, 4)."""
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
        pose[b] = quat_mean_spread(rot[rows, b])  # every frame: the order they are read in is no matter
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


# ------------------------------------------------------------------ style recognition
