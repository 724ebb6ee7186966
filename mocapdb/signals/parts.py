"""One per-part pipeline: a recording's driving sensor → segments → feature vectors.

Ingest runs it on a ground clip's simulated sensors, a query on a swimmer's recording,
so the two sides of a match are computed by the same code (DESIGN.md). For a body part
(:data:`~mocapdb.core.body.PARTS`):

1. :func:`feature_gyro`: the driving sensor's gyro as the library's reference device
   (the WAA-006 on its default mount) reads it — clipped at that device's ranges on the
   default mount's axes — turned into the bone frame, rad/s. A WAA-006 recording on the
   default mount is unchanged by the clipping; a ground clip (simulated without range
   limits) and any other device are brought to the same reading.
2. :func:`segment_part`: the part kind's segmenter (:data:`SEGMENTERS`) cuts that gyro
   into cycles (:mod:`mocapdb.signals.segment`: arm glide minima, leg kick-up starts about the
   hinge axis).
3. :func:`part_features`: each segment's feature vector (:mod:`mocapdb.signals.features`).

The one input that differs between the sides is a leg's hinge axis in the calf frame: a
ground clip's is measured from its motion (:func:`clip_hinge_axes`, the seed's fixed axis
per capture), a recording's is the canonical :data:`~mocapdb.core.skeleton.HINGE_AXIS`.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from ..core.body import PARTS, SENSORS
from ..core.errors import InputError
from ..core.rotations import quat_apply, quat_conj, quat_mul, vec_norm
from ..core.skeleton import HINGE_AXIS, Motion
from ..io.recording import Recording
from .features import FeatureSpec, segments_features
from .segment import Segment, arm_boundaries, leg_boundaries, segments_from_boundaries
from .simulate import WAA006

__all__ = [
    "ACTIVE_RAD_S",
    "FEATURE_RANGE",
    "MIN_LAP_S",
    "MIN_TURN_S",
    "REST_S",
    "SEGMENTERS",
    "TURN_SHARE",
    "WINDOW_S",
    "PartSegments",
    "clip_hinge_axes",
    "detect_laps",
    "feature_gyro",
    "part_features",
    "reference_clip",
    "segment_part",
    "segment_parts",
    "spans",
]

Array = NDArray[np.float64]

#: Gyro range (rad/s, sensor X, Y, Z) that features and segmentation see: the WAA-006's.
FEATURE_RANGE: Array = np.asarray(WAA006.gyro_range, dtype=np.float64)
FEATURE_RANGE.setflags(write=False)

Segmenter = Callable[[Array, float, Array | None], tuple[NDArray[np.int64], float, Array]]


def _segment_arm(
    gyro: Array, rate: float, hinge_axis: Array | None
) -> tuple[NDArray[np.int64], float, Array]:
    return arm_boundaries(gyro, rate)


def _segment_leg(
    gyro: Array, rate: float, hinge_axis: Array | None
) -> tuple[NDArray[np.int64], float, Array]:
    return leg_boundaries(gyro, rate, axis=hinge_axis)  # None: the canonical HINGE_AXIS


#: Part kind → segmenter ``(bone-frame gyro (N, 3), rate, hinge axis or None) →
#: (boundaries, period s, filtered signal)``.
SEGMENTERS: dict[str, Segmenter] = {"arm": _segment_arm, "leg": _segment_leg}


@dataclass(frozen=True, eq=False)
class PartSegments:
    """A body part's cycles in a recording.

    Attributes:
        part: the body part.
        segments: its cycles, in time order.
        period: the cycle period found, s (NaN if none).
        signal: the filtered signal it was cut on (gyro norm for arms, hinge velocity for
            legs), per sample.
        boundaries: sample indices of the cycle boundaries.
        gyro: the driving sensor's gyro (N, 3) as features see it (:func:`feature_gyro`),
            rad/s, bone frame.
    """

    part: str
    segments: tuple[Segment, ...]
    period: float
    signal: Array
    boundaries: NDArray[np.int64]
    gyro: Array


def reference_clip(gyro: Array, sensor: str) -> Array:
    """A bone-frame gyro (N, 3) of ``sensor``, rad/s, clipped at :data:`FEATURE_RANGE` on
    the axes of the sensor's default mount, still in the bone frame."""
    default = np.asarray(SENSORS[sensor].mount.rotation, dtype=np.float64)
    reference = quat_apply(default, np.asarray(gyro, dtype=np.float64))
    return quat_apply(quat_conj(default), np.clip(reference, -FEATURE_RANGE, FEATURE_RANGE))


def feature_gyro(rec: Recording, sensor: str) -> Array:
    """Gyro (N, 3) of ``sensor`` in its bone's frame, rad/s, as features see it
    (:func:`reference_clip`; see the module doc)."""
    default = np.asarray(SENSORS[sensor].mount.rotation, dtype=np.float64)
    if np.array_equal(rec.mount(sensor), default):  # on the reference axes: clip as read
        return rec.bone_gyro(sensor, np.clip(rec.sensor(sensor)[1], -FEATURE_RANGE, FEATURE_RANGE))
    return reference_clip(rec.bone_gyro(sensor), sensor)


def segment_part(rec: Recording, part: str, hinge_axis: Array | None = None) -> PartSegments:
    """The cycles of ``part`` in ``rec`` (whose sensors must include the part's), cut by
    its kind's segmenter; ``hinge_axis`` (calf frame) for a leg, default
    :data:`~mocapdb.core.skeleton.HINGE_AXIS`."""
    spec = PARTS[part]
    gyro = feature_gyro(rec, spec.sensor)
    b, period, signal = SEGMENTERS[spec.kind](gyro, rec.rate, hinge_axis)
    segs = segments_from_boundaries(part, b, rec.t, period, signal)
    return PartSegments(part, tuple(segs), period, signal, b, gyro)


def segment_parts(
    rec: Recording, parts: Iterable[str] | None = None, hinge_axes: dict[str, Array] | None = None
) -> dict[str, PartSegments]:
    """:func:`segment_part` of every part (or of ``parts``) whose sensor ``rec`` has."""
    wanted = PARTS if parts is None else {p: PARTS[p] for p in parts}
    axes = hinge_axes or {}
    return {
        name: segment_part(rec, name, axes.get(name)) for name, p in wanted.items() if p.sensor in rec.sensors
    }


def part_features(ps: PartSegments, spec: FeatureSpec) -> Array:
    """Raw feature vectors (len(ps.segments), spec.dim) of a part's segments."""
    if not ps.segments:
        return np.zeros((0, spec.dim))
    starts = [s.start for s in ps.segments]
    stops = [s.stop for s in ps.segments]
    return segments_features(ps.gyro, starts, stops, [s.duration for s in ps.segments], spec)


def clip_hinge_axes(motion: Motion) -> dict[str, Array]:
    """Per leg part, the hinge axis (:data:`~mocapdb.core.skeleton.HINGE_AXIS` in the trunk
    frame, the line through the hips) in the frame of the calf, averaged over the clip:
    the seed's fixed axis of one capture."""
    out = {}
    for name, p in PARTS.items():
        if p.kind != "leg":
            continue
        rel = quat_mul(quat_conj(motion.bone(p.driven)), motion.bone("trunk"))
        axis = quat_apply(rel, HINGE_AXIS).mean(axis=0)
        n = np.linalg.norm(axis)
        out[name] = axis / n if n > 1e-9 else HINGE_AXIS.copy()
    return out


# ------------------------------------------------------------ laps of a swim

WINDOW_S = 1.5  #: activity is the arm gyro norm averaged over this window, s
ACTIVE_RAD_S = 1.0  #: activity above this may be swimming, rad/s
TURN_SHARE = 0.6  #: activity below this share of the recording's median swimming activity pauses
MIN_TURN_S = 1.0  #: a shorter pause is part of a stroke (a glide), s
# WINDOW_S, TURN_SHARE and MIN_TURN_S were chosen on the five swimmers of Brunner et al.
# (a grid of 144): chosen on four and scored on the fifth, lap counts are within one in
# 33 of 34 recordings and exact in 28 (README).
MIN_LAP_S = 8.0  #: the shortest lap, s (shorter active spans are not laps)
REST_S = 10.0  #: a pause between laps at least this long is a rest, shorter a turn, s


def spans(mask: NDArray[np.bool_]) -> list[tuple[int, int]]:
    """(start, stop) sample indices of each run of True in ``mask``."""
    edges = np.diff(np.concatenate([[0], mask.astype(np.int8), [0]]))
    return list(zip(np.flatnonzero(edges == 1).tolist(), np.flatnonzero(edges == -1).tolist(), strict=True))


Laps = list[tuple[float, float]]


def detect_laps(rec: Recording) -> tuple[Laps, Laps, list[list[int]]]:
    """(laps, turns, bouts) of a swim from its arm sensors' activity, never from labels:
    laps and turns as (t0, t1) s from the recording's start, bouts as lists of lap indices.

    Activity is the arm gyro norm (rad/s) averaged over :data:`WINDOW_S`; it is active
    above :data:`ACTIVE_RAD_S` and above :data:`TURN_SHARE` of its median while active; a
    pause shorter than :data:`MIN_TURN_S` belongs to the stroke around it (a glide); an
    active span of at least :data:`MIN_LAP_S` is a lap; a pause between two laps shorter
    than :data:`REST_S` is a turn, a longer one a rest; a bout is a run of laps joined by
    turns. A rest is not a lap and a turn is not a stroke."""
    wrists = [PARTS[p].sensor for p in PARTS if PARTS[p].kind == "arm" and PARTS[p].sensor in rec.sensors]
    if not wrists:
        raise InputError("the recording has no wrist sensor: no laps to find")
    act = np.max([vec_norm(rec.sensor(s)[1]) for s in wrists], axis=0)
    win = max(int(WINDOW_S * rec.rate), 1)
    level = np.convolve(act, np.ones(win) / win, mode="same")
    moving = level[level > ACTIVE_RAD_S]
    floor = max(ACTIVE_RAD_S, TURN_SHARE * float(np.median(moving))) if moving.size else ACTIVE_RAD_S
    active = level > floor
    for a, b in spans(~active):  # a dip within a stroke (a glide) is not a turn
        if 0 < a and b < active.size and (b - a) / rec.rate < MIN_TURN_S:
            active[a:b] = True
    t = rec.t - rec.t[0]
    laps = [(float(t[a]), float(t[b - 1])) for a, b in spans(active) if (b - a) / rec.rate >= MIN_LAP_S]
    turns, bouts = [], []
    for i, lap in enumerate(laps):
        if i and lap[0] - laps[i - 1][1] < REST_S:
            turns.append((laps[i - 1][1], lap[0]))
            bouts[-1].append(i)
        else:
            bouts.append([i])
    return laps, turns, bouts
