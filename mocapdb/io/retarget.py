"""Write a canonical motion onto another rig: its joint names, its standing rest pose.

Animators retarget from files whose joints have the names of a known rig (CMU, Mixamo)
and whose zero pose is that rig's T-pose, standing, +Y up. :func:`write_rig_bvh` writes a
:class:`~mocapdb.core.skeleton.Motion` that way, through a
:class:`~mocapdb.core.skeleton.RigProfile` (the same profiles that read BVH files).

Frames. ``T`` = ``profile.to_swim`` takes the rig's rest-pose axes onto the canonical rest
pose (rig up → +X, rig forward → −Y). ``W`` takes the swim frame onto the file's world:
swim +Y (against gravity) → the rig's ``world_up``, swim +X (the swimming direction) →
the rig's ``forward``. A bone with canonical global rotation ``Q`` (bone → swim frame)
gets, in the file, the global rotation ``G = W · Q · T`` on every rig joint that carries
it; rest-pose offsets are ``Tᵀ`` of the canonical ones. Then every rig bone points where
the canonical bone points (mapped by ``W``), the rest pose is the rig's standing T-pose,
and a prone swimmer lies along the rig's forward axis, face down.

Hierarchy. From each bone's ``from``, ``frame`` and ``to`` joints: the ``from`` joint at
the bone's proximal end, the ``frame`` joint (when another) half way along, a ``to`` end
site (``<joint>.end``) at the distal end (on a joint of its own half way along when the
profile names one), or a ``to`` joint that is the next bone's ``from``. Shoulders and
thighs hang from the trunk's joint nearest to them (the frame joint and the root). Joints
the profile does not name (CMU's LeftShoulder, Mixamo's Spine2) are not written: the
14-bone model has no motion for them.
"""

from __future__ import annotations

from dataclasses import dataclass
from io import StringIO
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from ..core.body import PARTS, part_of_bone
from ..core.errors import RigError
from ..core.rotations import matrix_to_quat, quat_conj, quat_exp, quat_mul, quat_to_euler, quat_twist_angle
from ..core.skeleton import ATTACHED, BONES, PARENTS, REST_DIRECTIONS, Motion, RigProfile, Skeleton
from .bvh_writer import BvhLayout, write_layout

__all__ = ["RigJoint", "rig_bvh_layout", "rig_layout", "world_from_swim", "write_rig_bvh"]

Array = NDArray[np.float64]

#: Euler order of the rig files' joints' rotation channels: ``XYZ``, whose middle angle
#: stays furthest from the ±90° lock over a crawl's arm circle on a standing T-pose rig
#: (measured on the demo swim and the real CMU crawl: the upper arm's at most 68°, where
#: the CMU files' own ``ZXY`` reaches 75° and flipped 180° between frames).
ROTATION_ORDER = "XYZ"
#: Euler order of the root's: a swimmer lies horizontal, so the rig's standing root is
#: pitched about 90° about its lateral axis, which in ``ZXY`` is the middle axis, where the
#: decomposition locks (the root's Z and Y jumped 180° on most strokes). In ``ZYX`` the
#: middle angle is the heading off the swimming direction, near 0 in a pool.
ROOT_ORDER = "ZYX"


@dataclass(frozen=True)
class RigJoint:
    """One joint of a written rig: its name, parent (index, −1 for the root), the bone it
    sits on and where (fraction of its length from the proximal joint); ``end`` is the
    fraction of its End Site (``None``: no end site). It carries the rotation of bone
    ``carries`` (−1: its own) with ``share`` of that bone's twist about its own axis (the
    rest of the twist comes from the joints below it in a chain)."""

    name: str
    parent: int
    bone: int
    at: float
    end: float | None = None
    carries: int = -1
    share: float = 1.0


#: The share of the trunk's twist about its long axis (body roll) the root joint carries
#: when the rig has a spine chain: the pelvis rolls less than the chest; the chain's joints
#: add the rest in equal steps, its last carrying the trunk's whole rotation.
ROOT_TWIST_SHARE = 0.5

#: Where a joint written before a bone sits (a shoulder): this fraction of that bone's
#: length before its proximal joint, towards the body's middle.
BEFORE_AT = -0.4


def world_from_swim(profile: RigProfile) -> Array:
    """Rotation matrix (3, 3) ``W`` from the swim frame to the rig file's world: swim +Y →
    the profile's ``world_up``, swim +X → its ``forward``."""
    up = np.asarray(profile.world_up, dtype=np.float64)
    fwd = np.asarray(profile.forward, dtype=np.float64)
    if abs(float(up @ fwd)) > 1e-6:
        raise RigError(f"rig profile {profile.name!r}: forward lies along world_up; cannot write onto it")
    return np.column_stack([fwd, up, np.cross(fwd, up)])  # columns: swim X, Y, Z in the rig's world


def rig_layout(profile: RigProfile) -> list[RigJoint]:
    """The joints of ``profile`` to write, parents first (see the module doc)."""
    maps = {m.bone: m for m in profile.bones}
    starts = {maps[b].proximal: i for i, b in enumerate(BONES)}
    joints: list[RigJoint] = []
    index: dict[str, int] = {}
    chain: dict[int, list[int]] = {}  # bone → indices of its joints, proximal first

    chains, before = dict(profile.chains), dict(profile.before)

    def add(
        name: str,
        parent: int,
        bone: int,
        at: float,
        end: float | None = None,
        carries: int = -1,
        share: float = 1.0,
    ) -> int:
        if name in index:
            raise RigError(f"rig profile {profile.name!r}: joint {name!r} would be written twice")
        index[name] = len(joints)
        joints.append(RigJoint(name, parent, bone, at, end, carries, share))
        if carries < 0:
            chain.setdefault(bone, []).append(index[name])
        return index[name]

    for b, bone in enumerate(BONES):
        m = maps[bone]
        p = PARENTS[b]
        if p < 0:
            parent = -1
        elif bone in ATTACHED:  # shoulders near the trunk's far end, hips at its root
            near = chain[p][-1] if PARTS[part_of_bone(bone)].kind == "arm" else chain[p][0]
            parent = near
        else:
            if maps[BONES[p]].distal != m.proximal:
                raise RigError(
                    f"rig profile {profile.name!r}: {BONES[p]} ends at {maps[BONES[p]].distal!r} but "
                    f"{bone} starts at {m.proximal!r}; cannot write a chain"
                )
            parent = chain[p][-1]
        if bone in before:  # a shoulder: rigid with the parent bone, towards the body's middle
            parent = add(before[bone], parent, b, BEFORE_AT, carries=p)
        along = chains.get(bone, ())
        spread = p < 0 and bool(along)  # the root's twist spread along the spine
        last = add(m.proximal, parent, b, 0.0, share=ROOT_TWIST_SHARE if spread else 1.0)
        for k, name in enumerate(along, 1):
            share = ROOT_TWIST_SHARE + (1 - ROOT_TWIST_SHARE) * k / len(along) if spread else 1.0
            last = add(name, last, b, k / (len(along) + 1), share=share)
        if along and m.frame not in (m.proximal, along[-1]):
            raise RigError(
                f"rig profile {profile.name!r}: {bone}'s frame joint must be the last of its chain "
                f"({along[-1]!r}), which carries the bone's whole rotation"
            )
        if m.frame != m.proximal and m.frame not in along:
            last = add(m.frame, last, b, 0.5)
        distal = m.distal
        if distal.endswith(".end"):
            holder = distal.removesuffix(".end")
            if holder in index and index[holder] in chain[b]:
                joints[index[holder]] = _with_end(joints[index[holder]], 1.0)
            else:
                add(holder, last, b, 0.75 if m.frame != m.proximal else 0.5, 1.0)
        elif distal not in starts:  # a terminal joint (Mixamo's HeadTop_End): its own end site
            add(distal, last, b, 1.0, 1.1)
    return joints


def _with_end(j: RigJoint, end: float) -> RigJoint:
    return RigJoint(j.name, j.parent, j.bone, j.at, end, j.carries, j.share)


def _rest_points(joints: list[RigJoint], skeleton: Skeleton) -> tuple[Array, Array]:
    """Rest positions (J, 3) of the joints and (J, 3) of their end sites, swim frame, m."""
    prox = skeleton.rest_positions()[:, 0]
    b = np.array([j.bone for j in joints])
    along = skeleton.lengths[b, None] * REST_DIRECTIONS[b]
    at = prox[b] + np.array([j.at for j in joints])[:, None] * along
    end = prox[b] + np.array([j.end if j.end is not None else 0.0 for j in joints])[:, None] * along
    return at, end


def write_rig_bvh(
    motion: Motion, path: str | Path, profile: RigProfile, speed: float = 0.0, precision: int = 6
) -> Path:
    """Write ``motion`` (canonical, swim frame) as BVH onto ``profile``'s joint names and
    standing rest pose, metres; the root travels at ``speed`` m/s along the swimming
    direction (+X of the swim frame, the rig's forward) on top of ``motion.root``."""
    t0 = float(motion.t[0]) if motion.n_frames else 0.0
    return write_layout(
        motion, path, rig_bvh_layout(profile, motion.skeleton, speed, t0, precision), precision
    )


def rig_bvh_layout(
    profile: RigProfile, skeleton: Skeleton, speed: float = 0.0, t0: float = 0.0, precision: int = 6
) -> BvhLayout:
    """``profile``'s BVH layout for motion on ``skeleton``: its joint names and standing
    rest pose, metres; the root travels at ``speed`` m/s from time ``t0`` (s) along the
    swimming direction (+X of the swim frame, the rig's forward) on top of the motion's
    root."""
    joints = rig_layout(profile)
    w = world_from_swim(profile)
    t_rest = profile.to_swim  # rig rest axes → canonical rest axes
    at, end = _rest_points(joints, skeleton)
    to_rig = t_rest.T  # canonical rest coordinates → rig rest coordinates
    fmt = f"%.{precision}f"
    out = StringIO()
    children: dict[int, list[int]] = {i: [] for i in range(len(joints))}
    for i, j in enumerate(joints):
        if j.parent >= 0:
            children[j.parent].append(i)
    names = " ".join(f"{a}rotation" for a in ROTATION_ORDER)
    root_names = " ".join(f"{a}rotation" for a in ROOT_ORDER)

    def vec(v: Array) -> str:
        return " ".join(fmt % x for x in v)

    def write(i: int, depth: int) -> None:
        j, pad = joints[i], "\t" * depth
        offset = np.zeros(3) if j.parent < 0 else to_rig @ (at[i] - at[j.parent])
        out.write(
            f"{pad}{'ROOT' if j.parent < 0 else 'JOINT'} {j.name}\n{pad}{{\n{pad}\tOFFSET {vec(offset)}\n"
        )
        n = "6 Xposition Yposition Zposition" if j.parent < 0 else "3"
        out.write(f"{pad}\tCHANNELS {n} {root_names if j.parent < 0 else names}\n")
        for c in children[i]:
            write(c, depth + 1)
        if j.end is not None:
            out.write(
                f"{pad}\tEnd Site\n{pad}\t{{\n{pad}\t\tOFFSET {vec(to_rig @ (end[i] - at[i]))}\n{pad}\t}}\n"
            )
        out.write(f"{pad}}}\n")

    out.write("HIERARCHY\n")
    write(0, 0)
    carries = np.array([j.bone if j.carries < 0 else j.carries for j in joints])
    parent = np.array([j.parent for j in joints])
    roots = parent < 0
    untwist = np.array([1.0 - j.share for j in joints])
    axes = REST_DIRECTIONS[carries]
    w_q, t_q = matrix_to_quat(w), matrix_to_quat(t_rest)

    def channels(t: np.ndarray, q: np.ndarray, root: np.ndarray) -> np.ndarray:
        # per joint the rotation it carries, less its unshared twist; G = W · Q · T (module
        # doc), then each joint's rotation relative to its parent joint's
        qj = q[:, carries]
        if untwist.any():
            qj = quat_mul(qj, quat_exp(-(untwist * quat_twist_angle(qj, axes))[..., None] * axes))
        g = quat_mul(quat_mul(w_q, qj), t_q)  # (frames, joints, 4)
        local = quat_mul(quat_conj(g[:, np.maximum(parent, 0)]), g)
        local[:, roots] = g[:, roots]
        euler = quat_to_euler(local, ROTATION_ORDER, degrees=True)
        euler[:, roots] = quat_to_euler(local[:, roots], ROOT_ORDER, degrees=True)
        root = root + np.outer(t - t0, [speed, 0.0, 0.0])
        return np.concatenate([root @ w.T, euler.reshape(len(t), -1)], axis=1)

    return BvhLayout(out.getvalue(), channels)
