"""The canonical 14-bone skeleton, the swim frame, motions on it, and rig profiles.

Swim frame
----------
Right-handed, metres, seconds. +X is the swimming direction, +Y is up (against gravity),
Z = X × Y. A prone swimmer lies along +X with the face towards −Y; +Z is then the
swimmer's right.

Skeleton
--------
Fourteen bones (:data:`BONES`), root ``trunk`` whose proximal joint is the waist (pelvis
centre). Each bone has a proximal and a distal joint (:data:`JOINTS`). In the **rest
pose** — a T-pose lying prone in the swim frame — every global rotation is identity, so
bone ``b`` runs from its proximal joint along ``REST_DIRECTIONS[b]`` for ``lengths[b]``
metres. Each bone's proximal joint sits at ``offsets[b]`` in its parent's frame,
measured from the parent's proximal joint (for the trunk: the origin). A pose is the
array of 14 global rotations (unit quaternions, w first, bone-local → swim frame; see
:mod:`mocapdb.core.rotations`) plus bone lengths.

Rig profiles
------------
A :class:`RigProfile` maps a BVH rig's joints onto the 14 bones: for each bone, the rig
joint at its proximal end, the joint (or ``<joint>.end`` end site) at its distal end, and
the joint whose rotation defines the bone's twist. It also names the rig's up and forward
axes in its zero pose; reading maps rig-up to +X and rig-forward to −Y (a standing
T-pose facing +Z with +Y up becomes the canonical rest pose), and the capture's world up
(``world_up``, default +Y) goes along into :attr:`Motion.up`. Built-in profiles live in
``mocapdb/rigs/*.toml``; a user writes one in the same format.
"""

from __future__ import annotations

import re
import tomllib
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field, replace
from functools import cache, cached_property
from importlib import resources
from pathlib import Path

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .errors import RigError, read_toml
from .rotations import quat_apply, quat_mul, quat_normalize

__all__ = [
    "ATTACHED",
    "BONES",
    "BONE_INDEX",
    "FORWARD",
    "GRAVITY",
    "HINGE_AXIS",
    "JOINTS",
    "LATERAL",
    "PARENTS",
    "REST_DIRECTIONS",
    "UP",
    "BoneMap",
    "Motion",
    "RigProfile",
    "Skeleton",
    "axes_to_swim",
    "builtin_profiles",
    "detect_profile",
    "forward_kinematics",
    "load_profile",
]

Array = NDArray[np.float64]

#: Standard gravity in m/s²; gravity points along −Y in the swim frame.
GRAVITY = 9.81
FORWARD: Array = np.array([1.0, 0.0, 0.0])  #: swimming direction, +X (a prone trunk's long axis)
UP: Array = np.array([0.0, 1.0, 0.0])  #: against gravity, +Y
LATERAL: Array = np.array([0.0, 0.0, 1.0])  #: Z = X × Y, the prone swimmer's right
for _axis in (FORWARD, UP, LATERAL):
    _axis.setflags(write=False)

BONES: tuple[str, ...] = (
    "trunk",
    "head",
    "l_upper_arm",
    "l_forearm",
    "l_hand",
    "r_upper_arm",
    "r_forearm",
    "r_hand",
    "l_thigh",
    "l_calf",
    "l_foot",
    "r_thigh",
    "r_calf",
    "r_foot",
)
BONE_INDEX: dict[str, int] = {b: i for i, b in enumerate(BONES)}

#: Parent bone index of each bone (−1 for the root, ``trunk``).
PARENTS: tuple[int, ...] = (-1, 0, 0, 2, 3, 0, 5, 6, 0, 8, 9, 0, 11, 12)

#: (proximal joint, distal joint) of each bone.
JOINTS: tuple[tuple[str, str], ...] = (
    ("waist", "neck"),
    ("neck", "head_top"),
    ("l_shoulder", "l_elbow"),
    ("l_elbow", "l_wrist"),
    ("l_wrist", "l_fingertip"),
    ("r_shoulder", "r_elbow"),
    ("r_elbow", "r_wrist"),
    ("r_wrist", "r_fingertip"),
    ("l_hip", "l_knee"),
    ("l_knee", "l_ankle"),
    ("l_ankle", "l_toe"),
    ("r_hip", "r_knee"),
    ("r_knee", "r_ankle"),
    ("r_ankle", "r_toe"),
)


#: The legs' hinge axis in the trunk frame: the line through the hips, from the right hip
#: to the left (−Z). A positive rotation about it lifts a prone swimmer's feet (towards
#: the back), so the hinge angular velocity turns positive at the start of a kick up.
HINGE_AXIS: Array = -LATERAL
HINGE_AXIS.setflags(write=False)
#: Unit direction of each bone in the rest pose (= in its own local frame), swim frame.
_F, _U, _L = FORWARD, UP, LATERAL
REST_DIRECTIONS: Array = np.array(
    [_F, _F, -_L, -_L, -_L, _L, _L, _L, -_F, -_F, -_U, -_F, -_F, -_U], dtype=np.float64
)
REST_DIRECTIONS.setflags(write=False)

# Segment lengths as fractions of standing height (after Drillis & Contini, rounded);
# the foot bone runs from the ankle joint to the toe tip.
_PROPORTIONS = {
    "trunk": 0.285,
    "head": 0.17,
    "upper_arm": 0.186,
    "forearm": 0.146,
    "hand": 0.108,
    "thigh": 0.245,
    "calf": 0.246,
    "foot": 0.13,
    "shoulder_half_width": 0.11,
    "shoulder_drop": 0.02,
    "hip_half_width": 0.05,
}


#: Bones whose proximal joint is a free offset in the trunk frame (shoulders, hips);
#: every other non-root bone starts at its parent's distal joint.
ATTACHED: tuple[str, ...] = ("l_upper_arm", "r_upper_arm", "l_thigh", "r_thigh")


def _chain_offsets(lengths: Array, attach: Array) -> Array:
    """Offsets (14, 3): :data:`ATTACHED` bones from ``attach``, the rest chained."""
    offsets = np.array(attach, dtype=np.float64, copy=True)
    for b, p in enumerate(PARENTS):
        if p >= 0 and BONES[b] not in ATTACHED:
            offsets[b] = lengths[p] * REST_DIRECTIONS[p]
    return offsets


@dataclass(frozen=True, eq=False)
class Skeleton:
    """Bone lengths (14,) in metres and proximal-joint offsets (14, 3) in the parent frame."""

    lengths: Array
    offsets: Array

    def __post_init__(self) -> None:
        lengths = np.asarray(self.lengths, dtype=np.float64).copy()
        offsets = np.asarray(self.offsets, dtype=np.float64).copy()
        if lengths.shape != (len(BONES),):
            raise ValueError(f"lengths must have shape (14,), got {lengths.shape}")
        if offsets.shape != (len(BONES), 3):
            raise ValueError(f"offsets must have shape (14, 3), got {offsets.shape}")
        if not (np.all(np.isfinite(lengths)) and np.all(np.isfinite(offsets))):
            raise ValueError("skeleton lengths and offsets must be finite")
        if np.any(lengths <= 0):
            bad = [BONES[i] for i in np.flatnonzero(lengths <= 0)]
            raise ValueError(f"bone lengths must be positive; not so for {', '.join(bad)}")
        lengths.setflags(write=False)
        offsets.setflags(write=False)
        object.__setattr__(self, "lengths", lengths)
        object.__setattr__(self, "offsets", offsets)

    @classmethod
    def from_height(cls, height: float = 1.75, **proportions: float) -> Skeleton:
        """A skeleton of standing ``height`` (m) with segment ``proportions`` of height.

        Keys: trunk, head, upper_arm, forearm, hand, thigh, calf, foot,
        shoulder_half_width, shoulder_drop, hip_half_width.
        """
        unknown = set(proportions) - set(_PROPORTIONS)
        if unknown:
            raise ValueError(f"unknown proportions: {', '.join(sorted(unknown))}")
        if not 0.5 <= height <= 2.8:
            raise ValueError(f"height must be in [0.5, 2.8] m, got {height}")
        p = {**_PROPORTIONS, **proportions}
        h = float(height)
        per_bone = {
            "trunk": p["trunk"],
            "head": p["head"],
            "upper_arm": p["upper_arm"],
            "forearm": p["forearm"],
            "hand": p["hand"],
            "thigh": p["thigh"],
            "calf": p["calf"],
            "foot": p["foot"],
        }
        lengths = np.array([h * per_bone[b.removeprefix("l_").removeprefix("r_")] for b in BONES])
        attach = np.zeros((len(BONES), 3))
        shoulder_x = h * (p["trunk"] - p["shoulder_drop"])
        attach[BONE_INDEX["l_upper_arm"]] = [shoulder_x, 0.0, -h * p["shoulder_half_width"]]
        attach[BONE_INDEX["r_upper_arm"]] = [shoulder_x, 0.0, h * p["shoulder_half_width"]]
        attach[BONE_INDEX["l_thigh"]] = [0.0, 0.0, -h * p["hip_half_width"]]
        attach[BONE_INDEX["r_thigh"]] = [0.0, 0.0, h * p["hip_half_width"]]
        return cls(lengths, _chain_offsets(lengths, attach))

    def scaled(self, factor: float) -> Skeleton:
        """The same skeleton with every length and offset multiplied by ``factor``."""
        return Skeleton(self.lengths * factor, self.offsets * factor)

    @property
    def height(self) -> float:
        """Standing height proxy (m): waist to head top plus hip to ankle (left leg)."""
        b = BONE_INDEX
        leg = self.lengths[b["l_thigh"]] + self.lengths[b["l_calf"]]
        return float(self.lengths[b["trunk"]] + self.lengths[b["head"]] + leg)

    def rest_positions(self) -> Array:
        """Joint positions (14, 2, 3) in the rest pose, metres, root at the origin."""
        return forward_kinematics(np.tile([1.0, 0, 0, 0], (1, len(BONES), 1)), self)[0]


def forward_kinematics(rotations: ArrayLike, skeleton: Skeleton, root: ArrayLike | None = None) -> Array:
    """Joint positions (..., 14, 2, 3) (proximal, distal) in the swim frame, metres.

    ``rotations`` are global bone rotations (..., 14, 4); ``root`` (..., 3) is the
    waist position (default: the origin).
    """
    q = np.asarray(rotations, dtype=np.float64)
    if q.shape[-2:] != (len(BONES), 4):
        raise ValueError(f"rotations must end in (14, 4), got {q.shape}")
    lead = q.shape[:-2]
    proximal = np.empty((*lead, len(BONES), 3))
    proximal[..., 0, :] = 0.0 if root is None else np.asarray(root, dtype=np.float64)
    for b in range(1, len(BONES)):  # 13 bones, each step vectorised over all frames
        p = PARENTS[b]
        proximal[..., b, :] = proximal[..., p, :] + quat_apply(q[..., p, :], skeleton.offsets[b])
    distal = proximal + quat_apply(q, skeleton.lengths[:, None] * REST_DIRECTIONS)
    return np.stack([proximal, distal], axis=-2)


@dataclass(frozen=True, eq=False)
class Motion:
    """A motion on the canonical skeleton in the swim frame.

    Attributes:
        t: frame times (T,), seconds, increasing.
        rotations: global bone rotations (T, 14, 4), unit quaternions (w, x, y, z),
            bone-local → swim frame.
        skeleton: bone lengths and offsets, metres.
        root: waist position (T, 3), metres, swim frame (zeros when the root is fixed).
        fps: frame rate, Hz.
        source: where the motion came from (a path, or a generator's name).
        rig: the rig profile it was mapped through.
        scale: metres per unit of the source file.
        unmapped: source joints that no canonical bone uses.
        up: unit vector against gravity in this motion's frame: +Y in the swim frame; a
            BVH read keeps the capture's up, mapped with the rig (a standing CMU take
            read onto the canonical rest pose has up = +X).
        exact: its positions are exact (a generator's), not captured: virtual sensors
            differentiate them as they are, where a capture's are low-passed first
            (:func:`~mocapdb.signals.simulate.simulate`).
    """

    t: Array
    rotations: Array
    skeleton: Skeleton
    root: Array
    fps: float
    source: str = ""
    rig: str = ""
    scale: float = 1.0
    unmapped: tuple[str, ...] = field(default=())
    up: Array = field(default_factory=lambda: UP.copy())
    exact: bool = False

    def __post_init__(self) -> None:
        t = np.asarray(self.t, dtype=np.float64)
        q = np.asarray(self.rotations, dtype=np.float64)
        root = np.asarray(self.root, dtype=np.float64)
        n = t.shape[0] if t.ndim == 1 else -1
        if t.ndim != 1 or n < 1:
            raise ValueError(f"t must be a non-empty 1-D array, got shape {t.shape}")
        if q.shape != (n, len(BONES), 4):
            raise ValueError(f"rotations must have shape ({n}, 14, 4), got {q.shape}")
        if root.shape != (n, 3):
            raise ValueError(f"root must have shape ({n}, 3), got {root.shape}")
        if not (np.all(np.isfinite(t)) and np.all(np.isfinite(q)) and np.all(np.isfinite(root))):
            raise ValueError("motion values must be finite")
        if n > 1 and np.any(np.diff(t) <= 0):
            raise ValueError("motion times must be strictly increasing")
        if not (np.isfinite(self.fps) and self.fps > 0):
            raise ValueError(f"fps must be positive, got {self.fps}")
        q = quat_normalize(q)
        up = np.asarray(self.up, dtype=np.float64).reshape(3)
        if not np.all(np.isfinite(up)) or np.linalg.norm(up) < 1e-9:
            raise ValueError("up must be a finite non-zero 3-vector")
        up = up / np.linalg.norm(up)
        for name, arr in (("t", t), ("rotations", q), ("root", root), ("up", up)):
            arr.setflags(write=False)
            object.__setattr__(self, name, arr)
        object.__setattr__(self, "fps", float(self.fps))
        object.__setattr__(self, "unmapped", tuple(self.unmapped))

    @property
    def n_frames(self) -> int:
        """Number of frames T."""
        return int(self.t.shape[0])

    @property
    def duration(self) -> float:
        """Time from the first to the last frame plus one frame period, seconds."""
        return float(self.t[-1] - self.t[0] + 1.0 / self.fps)

    @cached_property
    def positions(self) -> Array:
        """Joint positions (T, 14, 2, 3), proximal and distal, metres, root at the origin."""
        pos = forward_kinematics(self.rotations, self.skeleton)
        pos.setflags(write=False)
        return pos

    def bone(self, name: str) -> Array:
        """Global rotations (T, 4) of bone ``name``."""
        return self.rotations[:, BONE_INDEX[name]]

    def slice(self, start: int, stop: int) -> Motion:
        """Frames ``start:stop`` as a new motion (times kept)."""
        if not 0 <= start < stop <= self.n_frames:
            raise ValueError(f"bad frame range {start}:{stop} for {self.n_frames} frames")
        return replace(
            self,
            t=self.t[start:stop],
            rotations=self.rotations[start:stop],
            root=self.root[start:stop],
        )

    def rotated(self, q: ArrayLike) -> Motion:
        """The same motion with the whole world rotated by unit quaternion ``q`` (4,):
        rotations, root and up all turn together."""
        q = quat_normalize(np.asarray(q, dtype=np.float64))
        return replace(
            self,
            rotations=quat_mul(q, self.rotations),
            root=quat_apply(q, self.root),
            up=quat_apply(q, self.up),
        )


# --------------------------------------------------------------------------- rig profiles

_AXES = {"X": 0, "Y": 1, "Z": 2}


def _parse_axis(text: str, what: str, where: str) -> Array:
    s = str(text).strip().upper()
    sign = -1.0 if s.startswith("-") else 1.0
    s = s.lstrip("+-")
    if s not in _AXES:
        raise RigError(f"{what} must be an axis such as '+Y' or '-Z', got {text!r}", where)
    v = np.zeros(3)
    v[_AXES[s]] = sign
    return v


def axes_to_swim(up: ArrayLike, forward: ArrayLike) -> Array:
    """Rotation matrix (3, 3) taking a rig's ``up`` to +X and its ``forward`` to −Y."""
    u = np.asarray(up, dtype=np.float64)
    f = np.asarray(forward, dtype=np.float64)
    u = u / np.linalg.norm(u)
    f = f - np.dot(f, u) * u
    if np.linalg.norm(f) < 1e-9:
        raise ValueError("up and forward axes must not be parallel")
    f /= np.linalg.norm(f)
    rig = np.stack([u, f, np.cross(u, f)], axis=1)  # columns: up, forward, up × forward
    swim = np.stack([FORWARD, -UP, -LATERAL], axis=1)  # where they go: +X, −Y, +X × −Y = −Z
    return swim @ rig.T


@dataclass(frozen=True)
class BoneMap:
    """How one canonical bone is found in a rig.

    ``proximal`` and ``frame`` are joint names; ``distal`` is a joint name or
    ``"<joint>.end"`` for that joint's end site. ``frame`` is the joint whose rotation
    gives the bone's twist about its own axis.
    """

    bone: str
    proximal: str
    distal: str
    frame: str

    def joints(self) -> tuple[str, ...]:
        """The rig joints this bone needs (end sites named ``<joint>.end``)."""
        return (self.proximal, self.distal, self.frame)


#: A joint name a BVH file can hold: one word (BVH separates tokens by white space).
_JOINT_NAME = re.compile(r"[A-Za-z0-9_.:|\-]+")


@dataclass(frozen=True)
class RigProfile:
    """A map from a rig's joint names onto the canonical skeleton (see module doc)."""

    name: str
    bones: tuple[BoneMap, ...]
    up: tuple[float, float, float] = (0.0, 1.0, 0.0)
    forward: tuple[float, float, float] = (0.0, 0.0, 1.0)
    description: str = ""
    world_up: tuple[float, float, float] = (0.0, 1.0, 0.0)
    #: joints written along a bone between its own (a rig's finer chain: Mixamo's Spine,
    #: Spine1, Spine2 along the trunk, its toe base along the foot), proximal to distal
    chains: tuple[tuple[str, tuple[str, ...]], ...] = ()
    #: a joint written before a bone, between it and its parent (a rig's shoulder)
    before: tuple[tuple[str, str], ...] = ()

    def __post_init__(self) -> None:
        names = [m.bone for m in self.bones]
        if sorted(names) != sorted(BONES):
            missing = [b for b in BONES if b not in names]
            extra = sorted(set(names) - set(BONES))
            msg = []
            if missing:
                msg.append(f"missing bones: {', '.join(missing)}")
            if extra:
                msg.append(f"unknown bones: {', '.join(extra)}")
            raise RigError(f"rig profile {self.name!r}: {'; '.join(msg) or 'duplicate bones'}")
        extra = [j for _, js in self.chains for j in js] + [j for _, j in self.before]
        for bone in [b for b, _ in self.chains] + [b for b, _ in self.before]:
            if bone not in BONE_INDEX:
                raise RigError(
                    f"rig profile {self.name!r}: unknown bone {bone!r} (bones are {', '.join(BONES)})"
                )
        for j in dict.fromkeys([*(j for m in self.bones for j in m.joints()), *extra]):
            if not _JOINT_NAME.fullmatch(j):  # a space or a newline would break the BVH it writes
                raise RigError(
                    f"rig profile {self.name!r}: joint name {j!r} is not a name (letters, digits, "
                    "and _ . : - |, no spaces)"
                )
        order = {b: i for i, b in enumerate(BONES)}
        object.__setattr__(self, "bones", tuple(sorted(self.bones, key=lambda m: order[m.bone])))

    @property
    def to_swim(self) -> Array:
        """Rotation matrix (3, 3) from the rig's world axes to the swim frame."""
        return axes_to_swim(self.up, self.forward)

    def missing(self, available: Iterable[str]) -> dict[str, list[str]]:
        """For each bone, the joints it needs that are not in ``available`` (empty if none)."""
        have = set(available)
        out: dict[str, list[str]] = {}
        for m in self.bones:
            lost = [j for j in dict.fromkeys(m.joints()) if j not in have]
            if lost:
                out[m.bone] = lost
        return out

    def used_joints(self) -> set[str]:
        """Every joint name (end sites stripped to their joint) the profile refers to: its
        bones', and the chain and shoulder joints it writes, whose motion the bones carry."""
        extra = {j for _, js in self.chains for j in js} | {j for _, j in self.before}
        return {j.removesuffix(".end") for m in self.bones for j in m.joints()} | extra

    @classmethod
    def from_dict(cls, data: dict, where: str = "") -> RigProfile:
        """A profile from parsed TOML ``data`` (``where`` names the file in errors)."""
        name = data.get("name")
        if not isinstance(name, str) or not name:
            raise RigError("rig profile needs a 'name' string", where)
        table = data.get("bones")
        if not isinstance(table, dict):
            raise RigError("rig profile needs a [bones] table", where)
        maps = []
        for bone, spec in table.items():
            if bone not in BONE_INDEX:
                raise RigError(f"unknown bone {bone!r} (bones are {', '.join(BONES)})", where)
            if not isinstance(spec, dict) or not {"from", "to"} <= set(spec):
                raise RigError(f"bone {bone!r} needs 'from' and 'to' joint names", where)
            maps.append(
                BoneMap(bone, str(spec["from"]), str(spec["to"]), str(spec.get("frame", spec["from"])))
            )
        up = _parse_axis(data.get("up", "+Y"), "up", where)
        forward = _parse_axis(data.get("forward", "+Z"), "forward", where)
        if abs(float(np.dot(up, forward))) > 0.5:
            raise RigError("up and forward must be different axes", where)
        world_up = _parse_axis(data.get("world_up", "+Y"), "world_up", where)
        chains = data.get("chains", {})
        before = data.get("before", {})
        if not isinstance(chains, dict) or not all(
            isinstance(v, list) and all(isinstance(j, str) for j in v) for v in chains.values()
        ):
            raise RigError("[chains] maps a bone to a list of joint names", where)
        if not isinstance(before, dict) or not all(isinstance(v, str) for v in before.values()):
            raise RigError("[before] maps a bone to a joint name", where)
        try:
            return cls(
                name,
                tuple(maps),
                tuple(up),
                tuple(forward),
                str(data.get("description", "")),
                tuple(world_up),
                tuple((b, tuple(v)) for b, v in chains.items()),
                tuple(before.items()),
            )
        except RigError as exc:
            raise RigError(exc.problem, where) from None


def load_profile(path: str | Path) -> RigProfile:
    """Read a user rig profile from a TOML file (same format as ``mocapdb/rigs/*.toml``)."""
    return RigProfile.from_dict(read_toml(path, "rig profile file", RigError), str(path))


def builtin_profiles() -> dict[str, RigProfile]:
    """The built-in rig profiles by name: ``cmu-mb``, ``cmu-3dsmax``, ``mixamo``, ``mocapdb``."""
    return dict(_builtin_profiles())


@cache
def _builtin_profiles() -> dict[str, RigProfile]:
    """The package's profile files, read once per process (every BVH read consults them)."""
    out = {}
    for item in sorted(resources.files("mocapdb.io.rigs").iterdir(), key=lambda p: p.name):
        if item.name.endswith(".toml"):
            prof = RigProfile.from_dict(tomllib.loads(item.read_text("utf-8")), item.name)
            out[prof.name] = prof
    return out


def detect_profile(
    joint_names: Sequence[str], profiles: Iterable[RigProfile] | None = None, where: str = ""
) -> RigProfile:
    """The profile whose every bone is found among ``joint_names`` (end sites included).

    When several fit, the one using the most joints wins. Raises :class:`RigError`
    naming the closest profile and its unmapped bones when none fits.
    """
    candidates = list(builtin_profiles().values() if profiles is None else profiles)
    if not candidates:
        raise RigError("no rig profiles to choose from", where)
    names = list(joint_names)
    fits = [p for p in candidates if not p.missing(names)]
    if fits:
        return max(fits, key=lambda p: len(p.used_joints() & set(names)))
    closest = min(candidates, key=lambda p: len(p.missing(names)))
    lost = closest.missing(names)
    detail = "; ".join(f"{b} (needs {', '.join(j)})" for b, j in lost.items())
    raise RigError(
        f"unknown rig: no profile fits; closest is {closest.name!r} with unmapped bones: {detail}",
        where,
    )
