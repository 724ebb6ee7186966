"""The body vocabulary, stated once: sensors, body parts, conditions, strokes, policy.

Every other module takes these names from here; none keeps a list of its own.

Sensors
-------
:data:`SENSORS` maps each of the method's six sensors, in the recording contract's
order, to a :class:`Sensor`: the bone it is strapped to, where along that bone (a
fraction of its length from the proximal joint) and its default :class:`Mount` rotation
(sensor frame ← bone frame, w-first). DESIGN.md makes a mount identity unless a
recording says otherwise; the *simulated* WAA-006 boards on wrists and ankles are turned
so that the board's low-range Z gyro axis is normal to the skin (identity put the forearm
twist and the knee hinge on the ±300 dps axis, saturated 22 % and 36 % of a synthetic
crawl). :data:`TILT_SENSORS` names the sensors whose bone's tilt comes from gravity
(trunk from the waist, head from the head).

Body parts
----------
:data:`PARTS` maps each part that is segmented and matched on its own to a
:class:`BodyPart`: its kind (``arm`` or ``leg``: which segmenter in
:mod:`mocapdb.signals.parts` and which reconstructor in :mod:`mocapdb.query.pipeline` serve it),
its side (``left`` or ``right``), its driving sensor, its three bones from the trunk
outwards (the middle one carries the sensor) and the ground condition it is matched from
by default (the seed's policy: arms from standing, legs from lying;
:data:`DEFAULT_POLICY`). :func:`parts_of_kind` and :func:`opposite` find parts by kind
and side.

Conditions and strokes
----------------------
:data:`GROUND_CONDITIONS` are how ground MoCap is captured; ``underwater`` is a real swim
(synthetic truth). :data:`HORIZONTAL` are those in which the body lies along the ground.
:data:`STROKES` are the four strokes the method and the synthetic swimmer know, each a
:class:`Stroke`: whether its arms alternate (crawl, backstroke: one arm's pull is a
stroke, two a cycle) or pull together (breaststroke, butterfly: one stroke a cycle), and
its colour in pictures. :data:`CLIP_STROKES` adds ``other`` for ingested clips of
anything else.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .errors import InputError
from .params import Param
from .rotations import matrix_to_quat
from .skeleton import BONE_INDEX

__all__ = [
    "CLIP_STROKES",
    "CONDITIONS",
    "CONDITION_HELP",
    "DEFAULT_POLICY",
    "GROUND_CONDITIONS",
    "HORIZONTAL",
    "LIBRARY_CONDITIONS",
    "MIRROR_ACC",
    "MIRROR_GYRO",
    "PARTS",
    "PART_KINDS",
    "RECORDED",
    "SENSORS",
    "SIDES",
    "STROKES",
    "TILT_SENSORS",
    "BodyPart",
    "Mount",
    "Sensor",
    "Stroke",
    "check_policy",
    "condition_param",
    "opposite",
    "part_of_bone",
    "parts_of_kind",
    "strokes_per_cycle",
]

Quat = tuple[float, float, float, float]

GROUND_CONDITIONS: tuple[str, ...] = ("lying", "hanging", "standing")
#: The condition of sensor-only clips: labelled recordings with no motion of their own.
#: Their segments carry stroke labels and features (style, laps: ``mocapdb analyse``) and
#: never drive a pose: no policy may name it.
RECORDED = "recorded"
#: Every condition a library's clips may have.
LIBRARY_CONDITIONS: tuple[str, ...] = (*GROUND_CONDITIONS, RECORDED)
#: Every condition, in the order the synthetic swimmer lists them.
CONDITIONS: tuple[str, ...] = ("underwater", *GROUND_CONDITIONS)
#: What each condition is.
CONDITION_HELP: dict[str, str] = {
    "underwater": "a real swim (the truth of a synthetic one)",
    "lying": "mimed prone on a table",
    "hanging": "mimed prone in a harness",
    "standing": "mimed standing",
    RECORDED: "a labelled recording, sensors only (no motion)",
}
#: Conditions in which the body is horizontal (the trunk runs along the ground).
HORIZONTAL: frozenset[str] = frozenset({"lying", "hanging", "underwater"})


@dataclass(frozen=True)
class Stroke:
    """One swimming stroke: its ``name``, whether its arms ``alternate`` (one arm's pull
    is a stroke) or pull together (one pull of both arms is a stroke), and the
    ``colour`` (a matplotlib name) it is drawn in."""

    name: str
    alternating: bool
    colour: str

    @property
    def strokes_per_cycle(self) -> int:
        """Strokes in one arm cycle (hand entry to hand entry of one arm): two for an
        alternating stroke, one for a simultaneous one."""
        return 2 if self.alternating else 1


#: The four strokes the method and the synthetic swimmer know, by name.
STROKES: dict[str, Stroke] = {
    s.name: s
    for s in (
        Stroke("crawl", True, "tab:blue"),
        Stroke("backstroke", True, "tab:orange"),
        Stroke("breaststroke", False, "tab:green"),
        Stroke("butterfly", False, "tab:red"),
    )
}
#: Strokes an ingested clip may be labelled with.
CLIP_STROKES: tuple[str, ...] = (*STROKES, "other")


def strokes_per_cycle(style: str | None) -> int:
    """Strokes in one arm cycle of ``style`` (an alternating stroke's two when the style
    is unknown or not one of :data:`STROKES`)."""
    return STROKES[style].strokes_per_cycle if style in STROKES else 2


#: Part kinds; each has one segmenter and one reconstructor.
PART_KINDS: tuple[str, ...] = ("arm", "leg")
#: The body's sides.
SIDES: tuple[str, ...] = ("left", "right")


@dataclass(frozen=True)
class Mount:
    """Where a sensor sits: on ``bone``, ``along`` its length from the proximal joint
    (0..1), with ``rotation`` (w, x, y, z) taking bone-frame vectors to sensor-frame ones."""

    bone: str
    along: float
    rotation: Quat = (1.0, 0.0, 0.0, 0.0)


def _mount_rotation(x_axis: tuple, z_axis: tuple) -> Quat:
    """The rotation (sensor ← bone) whose sensor X and Z axes lie along bone-frame
    ``x_axis`` and ``z_axis``."""
    x, z = np.asarray(x_axis, dtype=np.float64), np.asarray(z_axis, dtype=np.float64)
    rows = np.stack([x, np.cross(z, x), z])  # sensor axes in bone coordinates
    return tuple(float(v) for v in matrix_to_quat(rows))


@dataclass(frozen=True)
class Sensor:
    """One inertial sensor of the method: its ``name`` and default :class:`Mount`."""

    name: str
    mount: Mount

    @property
    def bone(self) -> str:
        """The bone the sensor is strapped to."""
        return self.mount.bone


#: The six sensors in contract order. Wrists and ankles sit near the distal end of
#: forearm and calf, strapped flat as the seed's WAA-006 would be: the board's Z axis (its
#: ±300 dps gyro axis) normal to the skin — the back of the wrist, the front of the shin —
#: and X along the bone towards the hand or foot, so the forearm's twist and the knee hinge
#: fall on ±500 dps axes. The head and waist sensors lie flat on the back of the head and
#: the lower back, identity mounted (sensor axes = bone axes).
SENSORS: dict[str, Sensor] = {
    s.name: s
    for s in (
        Sensor("l_wrist", Mount("l_forearm", 0.9, _mount_rotation((0, 0, -1), (0, 1, 0)))),
        Sensor("r_wrist", Mount("r_forearm", 0.9, _mount_rotation((0, 0, 1), (0, 1, 0)))),
        Sensor("l_ankle", Mount("l_calf", 0.9, _mount_rotation((-1, 0, 0), (0, -1, 0)))),
        Sensor("r_ankle", Mount("r_calf", 0.9, _mount_rotation((-1, 0, 0), (0, -1, 0)))),
        Sensor("head", Mount("head", 0.5)),
        Sensor("waist", Mount("trunk", 0.1)),
    )
}

#: A right-limb bone's readings of the mirror image of a left-limb motion (mirrored
#: through the body's sagittal plane), as factors on the left bone's: a right bone frame is
#: the mirror of the left's with z (along the bone) reversed, so an accelerometer (a vector)
#: keeps x and y and reverses z, and a gyro (an axial vector) the opposite.
MIRROR_ACC: tuple[float, float, float] = (1.0, 1.0, -1.0)
MIRROR_GYRO: tuple[float, float, float] = (-1.0, -1.0, 1.0)

#: Bone → the sensor whose accelerometer gives that bone's tilt (roll and pitch).
TILT_SENSORS: dict[str, str] = {"trunk": "waist", "head": "head"}


@dataclass(frozen=True)
class BodyPart:
    """A body part matched on its own (see the module doc)."""

    name: str
    kind: str
    side: str
    sensor: str
    bones: tuple[str, str, str]
    condition: str

    @property
    def driven(self) -> str:
        """The bone that carries the part's sensor (forearm or calf)."""
        return SENSORS[self.sensor].bone

    @property
    def bone_indices(self) -> tuple[int, int, int]:
        """Canonical indices of :attr:`bones`."""
        return tuple(BONE_INDEX[b] for b in self.bones)  # type: ignore[return-value]


PARTS: dict[str, BodyPart] = {
    p.name: p
    for p in (
        BodyPart("l_arm", "arm", "left", "l_wrist", ("l_upper_arm", "l_forearm", "l_hand"), "standing"),
        BodyPart("r_arm", "arm", "right", "r_wrist", ("r_upper_arm", "r_forearm", "r_hand"), "standing"),
        BodyPart("l_leg", "leg", "left", "l_ankle", ("l_thigh", "l_calf", "l_foot"), "lying"),
        BodyPart("r_leg", "leg", "right", "r_ankle", ("r_thigh", "r_calf", "r_foot"), "lying"),
    )
}

#: The seed's condition policy: arms from standing, legs from lying.
DEFAULT_POLICY: dict[str, str] = {p.name: p.condition for p in PARTS.values()}

_PART_OF_BONE = {b: p.name for p in PARTS.values() for b in p.bones}


def part_of_bone(bone: str) -> str | None:
    """The body part whose bones include ``bone`` (None for trunk and head)."""
    return _PART_OF_BONE.get(bone)


def condition_param(name: str, default: object, help: str, conditions=GROUND_CONDITIONS, **kw) -> Param:
    """A parameter naming one of ``conditions`` (with ``many=True``, several), each with
    what it is (:data:`CONDITION_HELP`)."""
    return Param(name, default, help, {c: CONDITION_HELP[c] for c in conditions}, **kw)


def parts_of_kind(kind: str) -> tuple[str, ...]:
    """The names of the parts of ``kind`` (``arm`` or ``leg``), left first."""
    return tuple(n for n, p in PARTS.items() if p.kind == kind)


def opposite(part: str) -> str:
    """The part of the same kind on the other side (``l_arm`` → ``r_arm``)."""
    p = PARTS[part]
    return next(n for n, q in PARTS.items() if q.kind == p.kind and q.side != p.side)


def check_policy(policy: dict[str, str] | None) -> dict[str, str]:
    """``policy`` (part → ground condition) completed with :data:`DEFAULT_POLICY`.

    Raises :class:`~mocapdb.core.errors.InputError` naming an unknown part or condition.
    """
    out = dict(DEFAULT_POLICY)
    for part, cond in (policy or {}).items():
        if part not in PARTS:
            raise InputError(
                f"unknown body part {part!r} in the condition policy; parts are {', '.join(PARTS)}"
            )
        if cond not in GROUND_CONDITIONS:
            raise InputError(f"unknown condition {cond!r} for {part}; use {', '.join(GROUND_CONDITIONS)}")
        out[part] = cond
    return out
