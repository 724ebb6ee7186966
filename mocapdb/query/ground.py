"""The ground side of a query: one pinned library version's indexes, matches and the
arrays a reconstruction reads, read from the store and cached.

:class:`GroundData` is everything a query reads from a library (its
:class:`~mocapdb.query.Library` subclass adds the user API): :meth:`GroundData.match`
searches a recording's segments in the faiss index of each part's policy condition and
returns :class:`~mocapdb.query.match.Match` objects built from the index's row file;
:meth:`GroundData.prefetch` reads the matched clips' rotations (and, when the options ask,
the matched segments' gyro) into :class:`~mocapdb.query.match.GroundArrays`, which the
maths takes as plain arrays. Segment rows by id (:class:`SegmentCache`) are for users.
"""

from __future__ import annotations

from collections.abc import Iterable, Iterator, Mapping
from dataclasses import replace
from functools import cached_property
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.compute as pc

from ..core.arrow import from_numpy, strings, to_numpy
from ..core.body import PARTS, check_policy
from ..core.errors import LibraryError
from ..core.skeleton import BONE_INDEX, BONES
from ..library.indexes import PartIndex, load_index
from ..library.schema import FRAME_WIDTH, flat_values, list_column
from ..library.store import Store
from ..library.tables import SegmentRow
from ..signals.parts import PartSegments, part_features
from ..signals.segment import Segment
from .match import GroundArrays, Match

#: The shortest cut-off cycle at a recording's end (start) taken as a partial segment, as
#: a share of the last (first) whole cycle; shorter, that cycle's track runs on over it.
TAIL_MIN = HEAD_MIN = 0.25


def _end_distance(mine: np.ndarray, theirs: np.ndarray, share: float, n: int = 32, end: bool = True) -> float:
    """Mean squared difference (rad²/s²) of a partial cycle's gyro ``mine`` and the last
    (``end``; else the first) ``share`` of a library segment's gyro ``theirs``, both
    resampled to ``n`` samples; inf when the library segment holds no gyro."""
    if theirs.shape[0] < 4 or mine.shape[0] < 2:
        return float("inf")
    cut = int(round(share * (theirs.shape[0] - 1)))
    part = theirs[max(theirs.shape[0] - 1 - cut, 0) :] if end else theirs[: max(cut, 1) + 1]
    grid = np.linspace(0.0, 1.0, n)

    def resampled(g: np.ndarray) -> np.ndarray:
        src = np.linspace(0.0, 1.0, g.shape[0])
        return np.stack([np.interp(grid, src, g[:, k]) for k in range(3)], axis=1)

    return float(np.mean((resampled(mine) - resampled(part)) ** 2))


__all__ = ["GroundData", "SegmentCache", "as_matches"]


class SegmentCache(Mapping[str, SegmentRow]):
    """Segment rows of one library version by segment id (:class:`~mocapdb.library.store.SegmentRow`).

    A row, with its features, is read on first access (:meth:`load`); a segment's stored
    gyro ((m, 3) rad/s in the bone frame) only when asked for (:meth:`gyro`), for all rows
    still without it in one pass. A library of at most :attr:`EAGER` segments is read
    whole the first time. (Matching and reconstruction read none of this: they take their
    rows from the index's row file and :meth:`GroundData.prefetch`.)
    """

    #: Up to this many segments, the first read takes every row (one read beats many).
    EAGER = 20_000

    def __init__(self, store: Store, version: int, dim: int):
        self._dim = dim
        self._store = store
        self._files = store.files("segments", version)
        self._rows: dict[str, SegmentRow] = {}
        self._gyro: dict[str, np.ndarray] = {}

    @cached_property
    def _ids(self) -> frozenset[str]:
        return frozenset(self._read(columns=["segment_id"]).column("segment_id").to_pylist())

    def _read(self, columns: list[str] | None = None, where: dict[str, object] | None = None) -> pa.Table:
        return self._files.read(columns, where)

    def __len__(self) -> int:
        return len(self._ids)

    def __iter__(self) -> Iterator[str]:
        return iter(sorted(self._ids))

    def __contains__(self, sid: object) -> bool:
        return sid in self._rows or sid in self._ids

    def __getitem__(self, sid: str) -> SegmentRow:
        if sid not in self._rows:
            self.load([sid])
            if sid not in self._rows:
                raise KeyError(sid)
        return self._rows[sid]

    @property
    def loaded(self) -> int:
        """How many rows have been read so far."""
        return len(self._rows)

    def values(self) -> list[SegmentRow]:  # type: ignore[override]
        """Every row, complete with its features (reads them all)."""
        self.load(None)
        return [self._rows[s] for s in sorted(self._rows)]

    def _keep(self, t: pa.Table) -> None:
        for row in SegmentRow.from_arrow(t, self._dim):
            self._rows[row.segment_id] = row
        if "gyro" in t.column_names:
            self._keep_gyro(t)

    def _keep_gyro(self, t: pa.Table) -> None:
        for sid, g in zip(t.column("segment_id").to_pylist(), t.column("gyro").to_pylist(), strict=True):
            self._gyro[sid] = np.asarray(g or [], dtype=np.float64).reshape(-1, 3)

    def load(self, ids: Iterable[str] | None) -> None:
        """Read the complete rows of ``ids`` (None: all) not yet read complete, in one pass."""
        if ids is not None and not self._rows and len(self) <= self.EAGER:
            ids = None
        if ids is None:
            self._keep(self._read())
            return
        todo = [s for s in ids if s not in self._rows or self._rows[s].features is None]
        if todo:
            self._keep(self._read(where={"segment_id": todo}))

    def gyro(self, sid: str) -> np.ndarray:
        """The stored gyro (m, 3) of segment ``sid``, rad/s in the bone frame (empty for
        a segment with no motion of its own, e.g. a grown one)."""
        self[sid]
        if sid not in self._gyro:
            missing = [s for s in self._rows if s not in self._gyro]
            self._keep_gyro(self._read(["segment_id", "gyro"], {"segment_id": missing}))
        return self._gyro[sid]


class GroundData:
    """A motion library opened for reading at one version (latest by default); ``mmap``
    memory-maps the indexes instead of reading them into memory; ``exclude`` names
    segment ids or clip ids that matching must not return (a held-out cycle, an
    augmented clip). Nothing here writes: a version whose indexes are missing is an
    error naming ``mocapdb index``."""

    def __init__(
        self,
        path: str | Path,
        version: int | str | None = None,
        mmap: bool = False,
        exclude: Iterable[str] = (),
    ):
        self.store = Store.open(path)
        self.record = self.store.resolve(version)
        self.spec = self.store.spec
        self.mmap = mmap
        self.exclude = frozenset(exclude)
        self.rows_read = 0  #: segment rows read from the table (not the index row files)
        self._frames: dict[str, np.ndarray] = {}
        self._gyro: dict[str, np.ndarray] = {}
        self._indexes: dict[tuple[str, str], PartIndex] = {}
        self._excluded: dict[tuple[str, str], np.ndarray] = {}
        # per index, the library segments' facts matches share (:func:`as_matches`)
        self._facts: dict[tuple[str, str], dict[int, Facts]] = {}

    @property
    def version(self) -> int:
        """The pinned library version."""
        return self.record.version

    @cached_property
    def segments(self) -> SegmentCache:
        """The pinned version's segment rows by id (read lazily)."""
        return SegmentCache(self.store, self.version, self.spec.dim)

    def index(self, part: str, condition: str) -> PartIndex:
        """The faiss index of ``part`` from ``condition`` at this version."""
        key = (part, condition)
        if key not in self._indexes:
            self._indexes[key] = load_index(self.store, part, condition, self.version, mmap=self.mmap)
        return self._indexes[key]

    def match(
        self, segments: dict[str, PartSegments], k: int = 5, policy: dict | None = None
    ) -> dict[str, list[list[Match]]]:
        """Top-``k`` library matches of every recording segment, per part, each part from
        the index of its policy condition."""
        policy = check_policy(policy)
        out = {}
        for part, ps in segments.items():
            if not ps.segments:
                out[part] = []
                continue
            index = self.index(part, policy[part])
            d, p = self._search(index, part_features(ps, self.spec), k)
            facts = self._facts.setdefault((part, policy[part]), {})
            out[part] = as_matches(part, ps.segments, d, p, index, facts)
        return out

    def with_head(
        self, cut: PartSegments, rows: list[list[Match]], t: np.ndarray
    ) -> tuple[PartSegments, list[list[Match]]]:
        """``cut`` and its ``rows`` of matches with the cycle the recording's start cuts
        into (samples before the first boundary, times ``t``) as a partial segment first.
        It is matched as the end of a cycle: among the library segments matched to any of
        the part's whole cycles, the one whose last stretch (as long, in phase, as the
        partial cycle) reads the nearest gyro (both resampled to the same length); its
        track ends at the boundary, at that segment's end, and starts from its pose where
        the partial cycle starts."""
        if not cut.segments or not rows or not rows[0] or cut.gyro.shape[0] < t.shape[0]:
            return cut, rows
        first = cut.segments[0]
        length = first.duration
        share = (float(t[first.start]) - float(t[0])) / length
        if share < HEAD_MIN or first.start < 4:
            return cut, rows
        candidates = list({m.segment_id: m for row in rows for m in row}.values())
        self._read_gyro(sorted(m.segment_id for m in candidates if m.segment_id not in self._gyro))
        mine = cut.gyro[: first.start]
        scores = [_end_distance(mine, self._gyro[m.segment_id], min(share, 1.0)) for m in candidates]
        if not np.isfinite(np.min(scores)):
            return cut, rows
        best = candidates[int(np.argmin(scores))]
        t1 = float(t[first.start])
        head = Segment(cut.part, 0, first.start, t1 - length, t1, 0.0, partial=True, ends=True)
        return replace(cut, segments=(head, *cut.segments)), [[self._at_head(best, head, t)], *rows]

    def _at_head(self, m: Match, head: Segment, t: np.ndarray) -> Match:
        """``m`` for the partial ``head`` segment, its poses taken at its end (the frame
        where its cycle ends, the partial cycle's anchor), not at its start."""
        self._read_clips([m.clip_id] if m.clip_id not in self._frames else [])
        q = self._frames[m.clip_id]
        pose = q[min(m.stop_frame, q.shape[0] - 1)]
        driven = BONE_INDEX[PARTS[m.part].driven]
        return replace(
            m,
            query=head,
            rank=0,
            init_rotation=tuple(float(x) for x in pose[driven]),
            init_trunk=tuple(float(x) for x in pose[BONE_INDEX["trunk"]]),
        )

    def with_tail(
        self, cut: PartSegments, rows: list[list[Match]], t: np.ndarray, policy: dict | None = None
    ) -> tuple[PartSegments, list[list[Match]]]:
        """``cut`` and its ``rows`` of matches with the cycle the recording's end cuts off
        (samples after the last boundary, times ``t``) as one more, partial, segment. It
        is matched as the beginning of a cycle: among the last whole cycle's matches
        followed into their clips' next cycles (the library segment that starts where it
        stops; the same one again where the clip has none or it is excluded) and every
        library segment matched to any of the part's whole cycles, the one whose first
        stretch (as long, in phase, as the partial cycle) reads the nearest gyro; its track
        starts afresh at the boundary, from that segment's start pose."""
        if not cut.segments or not rows or not rows[-1] or cut.gyro.shape[0] < t.shape[0]:
            return cut, rows
        last = cut.segments[-1]
        n = t.shape[0]
        if n - last.stop < TAIL_MIN * (last.stop - last.start):
            return cut, rows
        t0 = float(t[last.stop])
        tail = Segment(cut.part, last.stop, n, t0, t0 + last.duration, 0.0, partial=True)
        index = self.index(cut.part, check_policy(policy)[cut.part])
        follow = [self._next_cycle(index, m, tail) for m in rows[-1]]
        starts = [replace(m, query=tail) for row in rows for m in row]  # any matched cycle's start
        candidates = list({m.segment_id: m for m in (*follow, *starts)}.values())
        self._read_gyro(sorted(m.segment_id for m in candidates if m.segment_id not in self._gyro))
        share = min((t[-1] - t0) / last.duration, 1.0)
        mine = cut.gyro[last.stop :]
        scores = [_end_distance(mine, self._gyro[m.segment_id], share, end=False) for m in candidates]
        best = candidates[int(np.argmin(scores))] if np.isfinite(np.min(scores)) else follow[0]
        return replace(cut, segments=(*cut.segments, tail)), [*rows, [replace(best, rank=0)]]

    def _next_cycle(self, index: PartIndex, m: Match, tail: Segment) -> Match:
        """The match that follows ``m`` in its clip, for the partial segment ``tail``."""
        rows = index.rows
        # value sets, not scalars: a pyarrow scalar made from a Python value loads pandas
        same = pc.and_(
            pc.is_in(rows.column("clip_id"), strings([m.clip_id])),
            pc.is_in(rows.column("start_frame"), from_numpy(np.array([m.stop_frame], dtype=np.int64))),
        )
        found = np.flatnonzero(to_numpy(pc.cast(same.combine_chunks(), "int8")) > 0)
        candidates = (
            SegmentRow.from_arrow(rows.take(from_numpy(found.astype(np.int64)))) if found.size else []
        )
        for info in candidates:
            if info.segment_id in self.exclude or info.clip_id in self.exclude:
                continue
            return replace(
                m,
                query=tail,
                segment_id=info.segment_id,
                start_frame=int(info.start_frame),
                stop_frame=int(info.stop_frame),
                duration=float(info.duration),
                init_rotation=tuple(float(x) for x in info.init_rotation),
                init_trunk=tuple(float(x) for x in info.init_trunk),
            )
        return replace(m, query=tail)

    def prefetch(self, matches: dict[str, list[list[Match]]], gyro_parts: Iterable[str] = ()) -> GroundArrays:
        """The arrays a reconstruction reads of the library for ``matches``: every matched
        clip's global rotations and, for the parts of ``gyro_parts``, every matched
        segment's stored gyro, each read once (and kept for the next reconstruction)."""
        clips = {m.clip_id for rows in matches.values() for row in rows for m in row}
        self._read_clips(sorted(c for c in clips if c not in self._frames))
        wanted = {m.segment_id for p in gyro_parts for row in matches.get(p, []) for m in row}
        self._read_gyro(sorted(s for s in wanted if s not in self._gyro))
        return GroundArrays({c: self._frames[c] for c in clips}, {s: self._gyro[s] for s in wanted})

    def _read_clips(self, clips: list[str]) -> None:
        for clip_id in clips:  # a clip at a time: each read keeps to its own files and row groups
            t = self.store.table("frames", self.version, ["frame", "rotations"], where={"clip_id": clip_id})
            t = t.sort_by("frame")
            self._frames[clip_id] = list_column(t, "rotations", FRAME_WIDTH).reshape(-1, len(BONES), 4)

    def _read_gyro(self, ids: list[str]) -> None:
        if not ids:
            return
        t = self.store.table("segments", self.version, ["segment_id", "gyro"], where={"segment_id": ids})
        self.rows_read += len(t)
        col = t.column("gyro").combine_chunks()
        offsets, flat = to_numpy(col.offsets), flat_values(col).astype(np.float64)
        for i, sid in enumerate(t.column("segment_id").to_pylist()):
            self._gyro[sid] = flat[offsets[i] : offsets[i + 1]].reshape(-1, 3)

    def _excluded_rows(self, index: PartIndex) -> np.ndarray:
        """The rows of ``index`` whose segment or clip is excluded."""
        rows = index.rows
        hit = pc.or_(
            pc.is_in(rows.column("segment_id"), strings(sorted(self.exclude))),
            pc.is_in(rows.column("clip_id"), strings(sorted(self.exclude))),
        )
        return np.flatnonzero(hit.to_numpy(zero_copy_only=False))

    def _search(self, index: PartIndex, features: np.ndarray, k: int) -> tuple[np.ndarray, np.ndarray]:
        """The ``k`` nearest segments of ``index`` that are not excluded."""
        key = (index.part, index.condition)
        if key not in self._excluded:
            self._excluded[key] = self._excluded_rows(index) if self.exclude else np.zeros(0, dtype=np.int64)
        gone = self._excluded[key]
        if gone.size >= len(index):
            raise LibraryError(
                f"every {index.part} segment from {index.condition} is excluded; nothing is left to match",
                self.store.path,
            )
        d, p = index.search(features, k + gone.size)
        if gone.size:
            p = np.where(np.isin(p, gone), -1, p)
            order = np.argsort(p < 0, axis=1, kind="stable")  # the kept ones first, in rank order
            d, p = np.take_along_axis(d, order, 1), np.take_along_axis(p, order, 1)
        return d[:, :k], p[:, :k]


#: A library segment's facts as a :class:`Match` holds them, in its fields' order from
#: ``segment_id`` to ``duration``, then ``init_rotation`` and ``init_trunk``.
Facts = tuple


def as_matches(
    part: str,
    segments: tuple[Segment, ...] | list[Segment],
    distances: np.ndarray,
    positions: np.ndarray,
    index: PartIndex,
    facts: dict[int, Facts] | None = None,
) -> list[list[Match]]:
    """Matches per query segment from faiss results (distances and index positions, (n,
    k)), each library segment's facts read from the index's row file once: ``facts``
    (index position → :data:`Facts`) keeps them between calls, so every match of one
    library segment shares its strings and poses (an hour's session matches a few hundred
    library segments tens of thousands of times)."""
    facts = {} if facts is None else facts
    confidence = index.confidence(distances)
    found = np.unique(positions[positions >= 0])
    new = found[[int(p) not in facts for p in found.tolist()]] if found.size else found
    if new.size:
        rows = SegmentRow.from_arrow(index.rows.take(from_numpy(new.astype(np.int64))))
        for p, info in zip(new.tolist(), rows, strict=True):
            facts[p] = (
                info.segment_id,
                info.clip_id,
                info.subject,
                info.condition,
                info.stroke,
                int(info.start_frame),
                int(info.stop_frame),
                float(info.duration),
                tuple(float(x) for x in info.init_rotation),
                tuple(float(x) for x in info.init_trunk),
            )
    out = []
    for q, d_row, p_row, c_row in zip(
        segments, distances.tolist(), positions.tolist(), confidence.tolist(), strict=True
    ):
        row = []
        for rank, (d, p, c) in enumerate(zip(d_row, p_row, c_row, strict=True)):
            if p < 0:
                continue
            f = facts[p]
            row.append(Match(part, q, rank, float(d), *f[:8], float(c), *f[8:]))
        out.append(row)
    return out
