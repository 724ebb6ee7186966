"""Matches: library segments found for a recording's segments, and their weights.

A recording is cut per body part by the same pipeline as ingest (:mod:`mocapdb.signals.parts`);
each segment's features are searched in the index of its part under the condition policy
(:mod:`mocapdb.library.build`, :func:`mocapdb.core.body.check_policy`). :func:`as_matches` turns faiss
answers into :class:`Match` objects; :func:`match_weights` is the one inverse-distance
weighting of the k best matches used wherever they are blended.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..library.indexes import PartIndex
from ..library.tables import SegmentRow
from ..signals.segment import Segment

__all__ = ["Match", "as_matches", "match_weights"]


@dataclass(frozen=True)
class Match:
    """One library segment matched to one recording segment.

    ``query`` is the recording segment; ``rank`` 0 is the best; ``distance`` the squared
    distance of standardised features; the rest locate the library segment; ``quality``
    in [0, 1] says how usual that distance is for the library (the fraction of its own
    segments whose nearest other segment is farther; 0: outside what it has seen; NaN:
    not known, see :meth:`~mocapdb.library.indexes.PartIndex.quality`).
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
    quality: float = float("nan")
    novelty: float = float("nan")  #: distance over the library's median distance between subjects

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
            "quality": None if np.isnan(self.quality) else round(self.quality, 4),
            "novelty": None if np.isnan(self.novelty) else round(self.novelty, 2),
        }


def match_weights(distances: ArrayLike) -> NDArray[np.float64]:
    """Normalised inverse-distance weights of matches at squared feature ``distances``."""
    w = 1.0 / (np.asarray(distances, dtype=np.float64) + 1e-6)
    return w / w.sum()


def as_matches(
    part: str,
    segments: Sequence[Segment],
    distances: np.ndarray,
    positions: np.ndarray,
    index: PartIndex,
    rows: Mapping[str, SegmentRow],
) -> list[list[Match]]:
    """Matches per query segment from faiss results (distances and index positions, (n,
    k)) and the library's segment rows by id."""
    out = []
    quality, novelty = index.quality(distances), index.novelty(distances)
    for q, (d_row, p_row, q_row, n_row) in zip(
        segments, zip(distances, positions, quality, novelty, strict=True), strict=True
    ):
        row = []
        for rank, (d, p, qual, nov) in enumerate(zip(d_row, p_row, q_row, n_row, strict=True)):
            if p < 0:
                continue
            sid = index.segment_id(p)
            info = rows[sid]
            row.append(
                Match(
                    part,
                    q,
                    rank,
                    float(d),
                    sid,
                    info.clip_id,
                    info.subject,
                    info.condition,
                    info.stroke,
                    int(info.start_frame),
                    int(info.stop_frame),
                    float(info.duration),
                    float(qual),
                    float(nov),
                )
            )
        out.append(row)
    return out
