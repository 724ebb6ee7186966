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
from functools import cached_property

import numpy as np
from numpy.typing import NDArray

from ..core.body import PARTS, SENSORS
from ..core.rotations import quat_apply, quat_conj, quat_mul
from ..core.skeleton import HINGE_AXIS, Motion
from ..io.recording import Recording
from .features import FeatureSpec, segments_features
from .segment import Segment, arm_boundaries, hinge_velocity, leg_boundaries, segments_from_boundaries
from .simulate import WAA006

__all__ = [
    "FEATURE_RANGE",
    "MIN_SWING_DEG",
    "PERIODIC_MIN",
    "SEGMENTERS",
    "SNR_MIN",
    "PartSegments",
    "Rhythm",
    "clip_hinge_axes",
    "feature_gyro",
    "part_features",
    "reference_clip",
    "rhythm",
    "segment_part",
    "segment_parts",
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
        rhythm: whether the cycles are motion above the noise and periodic (:func:`rhythm`,
            measured when they were cut).
    """

    part: str
    segments: tuple[Segment, ...]
    period: float
    signal: Array
    boundaries: NDArray[np.int64]
    gyro: Array
    rhythm: Rhythm | None = None

    @cached_property
    def starts(self) -> NDArray[np.int64]:
        """Its cycles' first samples (increasing), an array."""
        return np.array([s.start for s in self.segments], dtype=np.int64)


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
    waist = next((s for s, v in SENSORS.items() if v.bone == "trunk"), None)
    relative = None
    if spec.kind == "leg" and waist in rec.sensors:  # the hinge rate less the trunk's about the hips
        relative = hinge_velocity(gyro, hinge_axis) - hinge_velocity(rec.bone_gyro(waist))
    found = rhythm(signal, gyro, period, rec.rate, segs, relative)
    return PartSegments(part, tuple(segs), period, signal, b, gyro, found)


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


#: A part's cycle rate is reported only where its cut signal's rms is at least this many
#: times the gyro's white noise ...
SNR_MIN = 5.0
#: ... and the signal repeats: its autocorrelation one period on is at least this; a
#: leg's rate also needs its calf to swing at least this far (deg, peak to peak, median of
#: its cycles) relative to the trunk, where a waist sensor says how the trunk turns (the
#: ankles of a swimmer who does not kick still swing with the body's roll and pitch).
PERIODIC_MIN = 0.5
MIN_SWING_DEG = 5.0
#: Below this rate (Hz) second differences hold the motion itself, not the noise (the
#: shared 30 Hz watch files read 3.9-5.9x for real swimming): no noise gate there.
NOISE_RATE_MIN = 100.0


@dataclass(frozen=True)
class Rhythm:
    """How far a part's cycles are real motion rather than noise.

    Attributes:
        snr: rms of the cut signal about its median over the gyro's white-noise sd (from
            its second differences, which smooth motion barely reaches).
        periodicity: the cut signal's autocorrelation one period on (NaN: no period found).
        reason: why no rate should be read from the cycles (None: it can).
        swing_deg: a leg's calf swing about the hinge relative to the trunk, deg peak to
            peak, median over its cycles (NaN: an arm, or no waist sensor).
    """

    snr: float
    periodicity: float
    reason: str | None
    swing_deg: float = float("nan")


def rhythm(
    signal: Array,
    gyro: Array,
    period: float,
    rate: float,
    cycles: list[Segment],
    relative: Array | None = None,
) -> Rhythm:
    """Whether ``cycles`` cut from ``signal`` (per sample, at ``rate`` Hz, its period
    ``period`` s) of a sensor's ``gyro`` (N, 3), rad/s, are motion well above the sensor's
    noise and periodic (:data:`SNR_MIN`, :data:`PERIODIC_MIN`), and, given a leg's hinge
    rate ``relative`` to the trunk (rad/s per sample), swing far enough
    (:data:`MIN_SWING_DEG`)."""
    x = signal - np.median(signal) if signal.size else signal
    g = np.diff(gyro, n=2, axis=0)
    # white noise of sd s gives second differences of sd s·√6; their median absolute
    # deviation is 0.6745 of that sd
    mad = np.median(np.abs(g - np.median(g, axis=0)), axis=0) if g.shape[0] else np.zeros(1)
    noise = float(np.mean(mad)) / 0.6745 / np.sqrt(6.0)
    snr = float(np.sqrt(np.mean(x**2)) / max(noise, 1e-9)) if x.size else 0.0
    lag = int(round(period * rate)) if np.isfinite(period) else 0
    periodicity = float("nan")
    if 0 < lag < x.size // 2 and np.std(x[:-lag]) > 0 and np.std(x[lag:]) > 0:
        periodicity = float(np.corrcoef(x[:-lag], x[lag:])[0, 1])
    swing = float("nan")
    if relative is not None and cycles:
        angles = [np.cumsum(relative[c.start : c.stop]) / rate for c in cycles if c.stop - c.start > 1]
        swing = float(np.degrees(np.median([np.ptp(a - np.linspace(0, a[-1], a.size)) for a in angles])))
    if len(cycles) < 2:
        reason = f"{len(cycles)} whole cycle{'s' * (len(cycles) != 1)} found"
    elif snr < SNR_MIN and rate >= NOISE_RATE_MIN:
        reason = f"motion only {snr:.1f}x the sensor noise (needs {SNR_MIN:g}x)"
    elif not periodicity >= PERIODIC_MIN:
        reason = f"not periodic (autocorrelation {periodicity:.2f} one period on, needs {PERIODIC_MIN:g})"
    elif swing < MIN_SWING_DEG:
        reason = (
            f"the calf swings only {swing:.1f} deg a cycle relative to the trunk (needs {MIN_SWING_DEG:g})"
        )
    else:
        reason = None
    return Rhythm(round(snr, 2), round(periodicity, 3), reason, round(swing, 2))
