"""BVH onto the canonical skeleton: forward kinematics of a rig, the file's length unit,
and the mapping of a :class:`~mocapdb.io.bvh.BVH` through a
:class:`~mocapdb.core.skeleton.RigProfile` onto the 14 canonical bones in the swim frame,
in metres (:func:`to_motion`; :func:`read_motion` reads a file and does both, choosing the
rig and the unit when asked to).

A bone's canonical rotation takes its direction from the rig's joint positions (proximal
→ distal) and its twist from the rotation of the profile's ``frame`` joint, corrected for
the rig's zero pose by the shortest arc from the canonical rest direction to the rig's
zero-pose bone direction. Every bone therefore points exactly where the rig's proximal →
distal joints point; a bone spanning one rig joint keeps the rig's vector exactly, one
spanning a chain (the CMU spine) keeps its zero-pose length. Shoulders and hips ride
rigidly on the trunk, as the 14-bone model has it: the rig's clavicle and pelvis motion
relative to the trunk is not kept.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from ..core.errors import BVHError, RigError
from ..core.rotations import (
    matrix_to_quat,
    quat_about_axis,
    quat_apply,
    quat_between,
    quat_canonical,
    quat_conj,
    quat_mul,
    vec_norm,
)
from ..core.skeleton import (
    BONE_INDEX,
    BONES,
    PARENTS,
    REST_DIRECTIONS,
    Motion,
    RigProfile,
    Skeleton,
    builtin_profiles,
    detect_profile,
    load_profile,
)
from .bvh import BVH, read_bvh

__all__ = [
    "UNITS",
    "bvh_summary",
    "detect_scale",
    "named_profile",
    "read_motion",
    "resolve_profile",
    "resolve_scale",
    "rig_forward_kinematics",
    "to_motion",
]

Array = NDArray[np.float64]


#: Length units a BVH file may use, in metres per unit. ``cmu`` is the CMU mocap unit
#: (inches / 0.45), used by the CMU BVH conversions.
UNITS: dict[str, float] = {
    "m": 1.0,
    "cm": 0.01,
    "mm": 0.001,
    "in": 0.0254,
    "ft": 0.3048,
    "cmu": 0.0254 / 0.45,
}


# Plausible height proxy (waist→head top + hip→ankle) of a human, metres, and a typical one.
_HEIGHT_RANGE = (0.9, 2.4)


_TYPICAL_HEIGHT = 1.6


def rig_forward_kinematics(bvh: BVH, scale: float = 1.0, rest: bool = False) -> tuple[Array, Array, Array]:
    """Global joint rotations (T, J, 4) (unit quaternions, w first), joint positions
    (T, J, 3) and end-site positions (T, J, 3) (NaN where none) of the rig, in the file's
    world axes, with lengths multiplied by ``scale``.

    Position channels replace the matching offset component (as bvhio reads them).
    With ``rest=True`` the single zero pose is returned (T = 1): every channel zero,
    every joint at its offset.
    """
    values = np.zeros((1, bvh.values.shape[1])) if rest else bvh.values
    n = values.shape[0]
    n_joints = len(bvh.names)
    rot = np.empty((n, n_joints, 4))
    pos = np.empty((n, n_joints, 3))
    starts = bvh.channel_starts
    for j in range(n_joints):  # loop over joints; every step is vectorised over frames
        local = None  # identity until the first rotation channel
        trans = np.broadcast_to(bvh.offsets[j], (n, 3)).copy()
        for c, label in enumerate(bvh.channels[j]):
            col = values[:, starts[j] + c]
            if label.endswith("rotation"):
                step = quat_about_axis(label[0], np.radians(col))
                local = step if local is None else quat_mul(local, step)
            elif not rest:
                trans[:, "XYZ".index(label[0])] = col
        if local is None:
            local = np.broadcast_to(np.array([1.0, 0.0, 0.0, 0.0]), (n, 4))
        trans *= scale
        p = bvh.parents[j]
        if p < 0:
            rot[:, j] = local
            pos[:, j] = trans
        else:
            rot[:, j] = quat_mul(rot[:, p], local)
            pos[:, j] = pos[:, p] + quat_apply(rot[:, p], trans)
    ends = pos + quat_apply(rot, np.nan_to_num(bvh.end_sites, nan=0.0) * scale)
    ends[:, ~np.isfinite(bvh.end_sites[:, 0])] = np.nan
    return rot, pos, ends


def _lookup(bvh: BVH, name: str) -> tuple[int, bool]:
    """(joint index, is end site) of a profile joint name."""
    end = name.endswith(".end")
    base = name.removesuffix(".end") if end else name
    try:
        j = bvh.names.index(base)
    except ValueError:
        raise RigError(f"joint {base!r} not in the file", bvh.path) from None
    if end and not np.isfinite(bvh.end_sites[j, 0]):
        raise RigError(f"joint {base!r} has no end site", bvh.path)
    return j, end


def _bone_endpoints(bvh: BVH, profile: RigProfile, pos: Array, ends: Array) -> tuple[Array, Array]:
    """Proximal and distal positions (T, 14, 3) of each canonical bone, rig world axes."""
    prox = np.empty((pos.shape[0], len(BONES), 3))
    dist = np.empty_like(prox)
    for b, m in enumerate(profile.bones):
        j, _ = _lookup(bvh, m.proximal)
        prox[:, b] = pos[:, j]
        k, is_end = _lookup(bvh, m.distal)
        dist[:, b] = ends[:, k] if is_end else pos[:, k]
    return prox, dist


def _height_proxy(lengths: Array) -> float:
    b = BONE_INDEX
    return float(lengths[b["trunk"]] + lengths[b["head"]] + lengths[b["l_thigh"]] + lengths[b["l_calf"]])


def detect_scale(bvh: BVH, profile: RigProfile) -> tuple[float, str]:
    """(metres per file unit, unit name) that makes the skeleton human-sized.

    Among :data:`UNITS`, the one putting the waist-to-head-top plus hip-to-ankle height
    in 0.9–2.4 m, closest to 1.6 m. Raises :class:`BVHError` when none does.
    """
    _, pos, ends = rig_forward_kinematics(bvh, rest=True)
    prox, dist = _bone_endpoints(bvh, profile, pos, ends)
    h = _height_proxy(np.linalg.norm(dist[0] - prox[0], axis=-1))
    fits = [(u, s) for u, s in UNITS.items() if _HEIGHT_RANGE[0] <= h * s <= _HEIGHT_RANGE[1]]
    if not fits:
        raise BVHError(
            f"cannot tell the length unit: the skeleton is {h:.4g} units tall "
            f"(waist to head top plus hip to ankle); give the scale in metres per unit",
            bvh.path,
        )
    unit, s = min(fits, key=lambda us: abs(math.log(h * us[1] / _TYPICAL_HEIGHT)))
    return s, unit


def to_motion(bvh: BVH, profile: RigProfile, scale: float = 1.0) -> Motion:
    """Map a parsed BVH onto the canonical skeleton in the swim frame, in metres.

    ``scale`` is metres per file unit. The rig's up axis goes to +X and its forward axis
    to −Y (see :class:`~mocapdb.core.skeleton.RigProfile`).
    """
    if not (math.isfinite(scale) and scale > 0):
        raise BVHError(f"scale must be a positive number of metres per unit, got {scale}", bvh.path)
    missing = profile.missing(bvh.joint_names())
    if missing:
        detail = "; ".join(f"{b} (needs {', '.join(j)})" for b, j in missing.items())
        raise RigError(f"rig profile {profile.name!r} does not fit: unmapped bones: {detail}", bvh.path)
    to_swim = profile.to_swim
    rot, pos, ends = rig_forward_kinematics(bvh, scale)
    rot0, pos0, ends0 = rig_forward_kinematics(bvh, scale, rest=True)

    prox, dist = _bone_endpoints(bvh, profile, pos, ends)
    prox0, dist0 = _bone_endpoints(bvh, profile, pos0, ends0)
    d0 = (dist0[0] - prox0[0]) @ to_swim.T  # zero-pose bone vectors, swim axes (14, 3)
    lengths = vec_norm(d0)
    if np.any(lengths < 1e-6):
        short = [BONES[i] for i in np.flatnonzero(lengths < 1e-6)]
        raise RigError(f"zero-length bones under profile {profile.name!r}: {', '.join(short)}", bvh.path)
    rest_fix = quat_between(REST_DIRECTIONS, d0)  # canonical rest → rig zero pose (14, 4)

    frames = [_lookup(bvh, m.frame)[0] for m in profile.bones]
    # frame joint rotation relative to its zero pose, expressed in swim axes
    q_swim = matrix_to_quat(to_swim)
    rel = quat_mul(rot[:, frames], quat_conj(rot0[:, frames]))
    rel = quat_mul(quat_mul(q_swim, rel), quat_conj(q_swim))
    twist = quat_mul(quat_canonical(rel), rest_fix)
    d = (dist - prox) @ to_swim.T
    swing = quat_between(quat_apply(twist, REST_DIRECTIONS), d)
    rotations = quat_mul(swing, twist)

    parent_fix = rest_fix[np.maximum(np.asarray(PARENTS), 0)]
    rel0 = (prox0[0] - prox0[0][np.maximum(np.asarray(PARENTS), 0)]) @ to_swim.T
    offsets = quat_apply(quat_conj(parent_fix), rel0)
    offsets[0] = 0.0
    root = prox[:, BONE_INDEX["trunk"]] @ to_swim.T
    n = bvh.n_frames
    used = profile.used_joints()
    return Motion(
        t=np.arange(n) * bvh.frame_time,
        rotations=rotations,
        skeleton=Skeleton(lengths, offsets),
        root=root,
        fps=bvh.fps,
        source=bvh.path,
        rig=profile.name,
        scale=scale,
        unmapped=tuple(j for j in bvh.names if j not in used),
        up=to_swim @ np.asarray(profile.world_up, dtype=np.float64),
    )


def read_motion(
    path: str | Path,
    rig: str | RigProfile = "auto",
    scale: float | str = "auto",
    data: bytes | None = None,
) -> Motion:
    """Read a BVH file onto the canonical skeleton.

    Args:
        path: the BVH file.
        rig: ``"auto"`` (choose among the built-in profiles by joint names), a built-in
            profile name, a path to a TOML profile, or a :class:`RigProfile`.
        scale: metres per file unit, a unit name from :data:`UNITS`, or ``"auto"``.
        data: the file's bytes, when they have been read already.

    The chosen profile is ``motion.rig``; the scale used is ``motion.scale``.
    """
    bvh = read_bvh(path, data)
    profile = resolve_profile(rig, bvh)
    return to_motion(bvh, profile, resolve_scale(scale, bvh, profile)[0])


def resolve_scale(scale: float | str, bvh: BVH, profile: RigProfile) -> tuple[float, str]:
    """(metres per file unit, the unit's name) that ``scale`` means for ``bvh``: a number
    (``"given"``), a unit of :data:`UNITS`, or ``"auto"`` (:func:`detect_scale`)."""
    if not isinstance(scale, str):
        return float(scale), "given"
    if scale == "auto":
        return detect_scale(bvh, profile)
    if scale in UNITS:
        return UNITS[scale], scale
    raise BVHError(f"unknown unit {scale!r}; use one of {', '.join(UNITS)} or auto", bvh.path)


def bvh_summary(path: str | Path, rig: str | RigProfile = "auto", scale: float | str = "auto") -> dict:
    """What a BVH file holds, read onto the canonical skeleton: the rig profile chosen
    (and whether automatically), joints, frames, fps, duration (s), unit and metres per
    unit, height proxy (m), bone lengths (m) and the rig's joints no bone uses."""
    bvh = read_bvh(path)
    profile = resolve_profile(rig, bvh)
    metres, unit = resolve_scale(scale, bvh, profile)
    motion = to_motion(bvh.head(1), profile, metres)  # the skeleton: every frame was read and checked
    return {
        "file": str(path),
        "rig": profile.name,
        "rig_chosen_by": "auto" if rig == "auto" else "user",
        "joints": len(bvh.names),
        "frames": bvh.n_frames,
        "fps": round(bvh.fps, 6),
        "duration_s": round(bvh.n_frames * bvh.frame_time, 6),  # first to last frame plus one period
        "unit": unit,
        "metres_per_unit": metres,
        "height_m": round(motion.skeleton.height, 4),
        "bone_lengths_m": {
            b: round(float(x), 4) for b, x in zip(BONES, motion.skeleton.lengths, strict=True)
        },
        "unmapped_joints": list(motion.unmapped),
    }


def resolve_profile(rig: str | RigProfile, bvh: BVH) -> RigProfile:
    """The profile ``rig`` names for ``bvh`` (``"auto"``, a built-in name or a TOML path)."""
    if isinstance(rig, RigProfile):
        return rig
    if rig == "auto":
        return detect_profile(bvh.joint_names(), where=bvh.path)
    return named_profile(rig)


def named_profile(rig: str) -> RigProfile:
    """The profile ``rig`` names: a built-in name or a TOML path."""
    builtin = builtin_profiles()
    if rig in builtin:
        return builtin[rig]
    if rig.endswith(".toml") or Path(rig).is_file():
        return load_profile(rig)
    raise RigError(f"unknown rig {rig!r}; built-in rigs are {', '.join(builtin)}, or give a .toml file")
