"""Matches: library segments found for a recording's segments, their weights, and the
library's arrays they point at.

A recording is cut per body part by the same pipeline as ingest
(:mod:`mocapdb.signals.parts`); each segment's features are searched in the index of its
part under the condition policy (:mod:`mocapdb.query.ground`). A :class:`Match` says which
library segment was found and where it lies; :class:`GroundArrays` holds what the
reconstruction reads of the library, prefetched as plain arrays so the maths never reads
a store; :func:`match_weights` is the one inverse-distance weighting of the k best
matches used wherever they are blended.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..signals.segment import Segment

__all__ = ["MATCH_COLUMNS", "GroundArrays", "Match", "Matches", "match_weights"]


@dataclass(frozen=True)
class Match:
    """One library segment matched to one recording segment.

    ``query`` is the recording segment; ``rank`` 0 is the best; ``distance`` the squared
    distance of standardised features; the rest locate the library segment (its clip,
    frames ``start_frame`` to ``stop_frame``, ``duration`` s) and give its initial poses
    (``init_rotation``: the driven bone's, ``init_trunk``: the trunk's, w-first, swim
    frame); ``confidence`` in [0, 1] is the probability, calibrated on the library, that
    the bones the match supplies (upper arm and hand, thigh and foot) lie within 20° of
    the swimmer's (0: farther than any match the library checked; NaN: not known, see
    :meth:`~mocapdb.library.indexes.PartIndex.confidence`).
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
    confidence: float = float("nan")
    init_rotation: tuple[float, float, float, float] = (1.0, 0.0, 0.0, 0.0)
    init_trunk: tuple[float, float, float, float] = (1.0, 0.0, 0.0, 0.0)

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
            "confidence": None if np.isnan(self.confidence) else round(self.confidence, 4),
        }


#: The columns of :meth:`Matches.to_pandas`.
MATCH_COLUMNS = (
    "part",
    "segment",
    "rank",
    "query_t0",
    "query_t1",
    "distance",
    "confidence",
    "segment_id",
    "clip_id",
    "subject",
    "condition",
    "stroke",
    "start_frame",
    "stop_frame",
    "duration",
)


class Matches(dict):
    """Library matches per part: part → one list per recording segment (in time order) of
    its top-k :class:`Match` (best first); a dict, with :meth:`to_pandas` for a table."""

    def to_pandas(self):
        """One row per match: the part, the recording segment's number (from 1) and span (s),
        the match's rank (0 best), distance, confidence and the library segment it is."""
        import pandas as pd

        rows = []
        for per_segment in self.values():
            for i, row in enumerate(per_segment, 1):
                for m in row:
                    js = m.to_json()
                    start, stop = js.pop("frames")
                    rows.append({**js, "segment": i, "start_frame": start, "stop_frame": stop})
        return pd.DataFrame(rows, columns=list(MATCH_COLUMNS))


@dataclass(frozen=True, eq=False)
class GroundArrays:
    """What a reconstruction reads of the library, read by the query layer before the
    maths runs (:meth:`~mocapdb.query.ground.GroundData.prefetch`).

    Attributes:
        rotations: matched clip id → its global bone rotations (F, 14, 4), swim frame.
        gyro: matched segment id → its stored driving gyro (m, 3), rad/s, bone frame
            (empty: the segment holds none, e.g. a grown one); only for the parts that
            read it (:func:`~mocapdb.query.limbs.reads_ground_gyro`).
    """

    rotations: Mapping[str, NDArray[np.float64]] = field(default_factory=dict)
    gyro: Mapping[str, NDArray[np.float64]] = field(default_factory=dict)


def match_weights(distances: ArrayLike) -> NDArray[np.float64]:
    """Normalised inverse-distance weights of matches at squared feature ``distances``."""
    w = 1.0 / (np.asarray(distances, dtype=np.float64) + 1e-6)
    return w / w.sum()
