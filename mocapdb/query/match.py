"""Segment a recording and match each segment against the library.

The recording is segmented with the same code as ingest (:mod:`mocapdb.segment`), each
segment's features are computed with the library's feature spec
(:mod:`mocapdb.features`), and the index of its body part under the condition policy is
searched (:mod:`mocapdb.index`). The default policy is the seed's: arms from
``standing``, legs from ``lying``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import InputError
from ..features import segment_features
from ..imu import Recording
from ..segment import Segment, arm_boundaries, leg_boundaries, segments_from_boundaries
from ..skeleton import BODY_PARTS, HINGE_AXIS

__all__ = [
    "DEFAULT_POLICY",
    "Match",
    "PartSegments",
    "as_matches",
    "check_policy",
    "query_features",
    "segment_recording",
]

#: The seed's condition policy: arms from standing, legs from lying.
DEFAULT_POLICY: dict[str, str] = {
    "l_arm": "standing",
    "r_arm": "standing",
    "l_leg": "lying",
    "r_leg": "lying",
}


@dataclass(frozen=True)
class Match:
    """One library segment matched to one recording segment.

    ``query`` is the recording segment; ``rank`` 0 is the best; ``distance`` the squared
    distance of standardised features; the rest locate the library segment.
    """

    part: str
    query: Segment
    rank: int
    distance: float
    segment_id: str
    clip_id: str
    subject: str
    condition: str
    stroke: str
    start_frame: int
    stop_frame: int
    duration: float

    def to_json(self) -> dict:
        """A JSON-serialisable dict."""
        return {
            "part": self.part,
            "query_t0": round(self.query.t0, 4),
            "query_t1": round(self.query.t1, 4),
            "rank": self.rank,
            "distance": round(self.distance, 6),
            "segment_id": self.segment_id,
            "clip_id": self.clip_id,
            "subject": self.subject,
            "condition": self.condition,
            "stroke": self.stroke,
            "frames": [self.start_frame, self.stop_frame],
            "duration": round(self.duration, 4),
        }


@dataclass(frozen=True, eq=False)
class PartSegments:
    """A body part's segments in a recording, the period found, and the filtered signal
    it was cut on (gyro norm for arms, hinge velocity for legs)."""

    part: str
    segments: tuple[Segment, ...]
    period: float
    signal: np.ndarray
    boundaries: np.ndarray


def segment_recording(
    rec: Recording, parts: tuple[str, ...] | None = None, hinge_axes: dict[str, np.ndarray] | None = None
) -> dict[str, PartSegments]:
    """Segments of every body part whose sensor is in ``rec`` (or of ``parts``)."""
    out = {}
    for part, (sensor, _) in BODY_PARTS.items():
        if parts is not None and part not in parts:
            continue
        if sensor not in rec.sensors:
            continue
        gyro = rec.bone_gyro(sensor)
        if part.endswith("arm"):
            b, period, signal = arm_boundaries(gyro, rec.rate)
        else:
            axis = (hinge_axes or {}).get(part, HINGE_AXIS)
            b, period, signal = leg_boundaries(gyro, rec.rate, axis=axis)
        segs = segments_from_boundaries(part, b, rec.t, period, signal)
        out[part] = PartSegments(part, tuple(segs), period, signal, b)
    return out


def query_features(rec: Recording, segments: tuple[Segment, ...], sensor: str, spec) -> np.ndarray:
    """Raw features (n, spec.dim) of recording segments, from ``sensor``'s gyro turned
    into its bone's frame."""
    gyro = rec.bone_gyro(sensor)
    if not segments:
        return np.zeros((0, spec.dim))
    return np.stack([segment_features(gyro[s.start : s.stop], s.duration, spec) for s in segments])


def check_policy(policy: dict[str, str]) -> dict[str, str]:
    """``policy`` completed with the defaults; raises on an unknown part or condition."""
    out = dict(DEFAULT_POLICY)
    for part, cond in policy.items():
        if part not in DEFAULT_POLICY:
            raise InputError(
                f"unknown body part {part!r} in the condition policy; parts are {', '.join(DEFAULT_POLICY)}"
            )
        if cond not in ("lying", "hanging", "standing"):
            raise InputError(f"unknown condition {cond!r} for {part}; use lying, hanging or standing")
        out[part] = cond
    return out


def as_matches(part: str, segments, distances, positions, index, seg_table_rows: dict) -> list[list[Match]]:
    """Matches per query segment from faiss results and the library's segment rows."""
    out = []
    for q, (d_row, p_row) in zip(segments, zip(distances, positions, strict=True), strict=True):
        row = []
        for rank, (d, p) in enumerate(zip(d_row, p_row, strict=True)):
            if p < 0:
                continue
            sid = index.segment_id(p)
            info = seg_table_rows[sid]
            row.append(
                Match(
                    part,
                    q,
                    rank,
                    float(d),
                    sid,
                    info["clip_id"],
                    info["subject"],
                    info["condition"],
                    info["stroke"],
                    int(info["start_frame"]),
                    int(info["stop_frame"]),
                    float(info["duration"]),
                )
            )
        out.append(row)
    return out
