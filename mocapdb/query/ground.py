"""The ground side of a query: one pinned library version's segments, clips and indexes,
read lazily and cached.

:class:`GroundData` is what matching and reconstruction read from a library (its
:class:`~mocapdb.query.Library` subclass adds the user API): the faiss index of a part and
condition, segment rows by id (:class:`SegmentCache`), a clip's aligned bone rotations and
a leg's hinge angles, and :meth:`GroundData.match`, which searches a recording's segments.
"""

from __future__ import annotations

from collections.abc import Iterable, Iterator, Mapping
from functools import cached_property
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.compute as pc

from ..core.arrow import from_numpy, strings
from ..core.body import PARTS, check_policy
from ..core.errors import LibraryError
from ..core.skeleton import BONE_INDEX, BONES
from ..library.indexes import PartIndex, load_index
from ..library.schema import FRAME_WIDTH, list_column
from ..library.store import Store
from ..library.tables import SegmentRow
from ..signals.parts import PartSegments, part_features
from .match import Match, as_matches
from .reconstruct import hinge_angle

__all__ = ["GroundData", "SegmentCache"]


class SegmentCache(Mapping[str, SegmentRow]):
    """Segment rows of one library version by segment id (:class:`~mocapdb.library.store.SegmentRow`).

    Rows of matched segments come from their index's row file (:meth:`add`: no read of the
    segments table); a segment's stored gyro ((m, 3) rad/s in the bone frame) is read only
    when asked for (:meth:`gyro`), for all rows still without it in one pass; any other
    row, with its features, on first access (:meth:`load`). A library of at most
    :attr:`EAGER` segments is read whole the first time. A million-segment library is
    opened at once and a query reads only its matches.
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

    def add(self, rows: pa.Table) -> None:
        """Rows (:data:`~mocapdb.library.indexes.ROW_COLUMNS`) taken from an index's row file."""
        new = [i for i, sid in enumerate(rows.column("segment_id").to_pylist()) if sid not in self._rows]
        if new:
            self._keep(rows.take(from_numpy(np.asarray(new, dtype=np.int64))))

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
    augmented clip)."""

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
        self._frames: dict[str, np.ndarray] = {}
        self._indexes: dict[tuple[str, str], PartIndex] = {}
        self._excluded: dict[tuple[str, str], np.ndarray] = {}

    @property
    def version(self) -> int:
        """The pinned library version."""
        return self.record.version

    @cached_property
    def segments(self) -> SegmentCache:
        """The pinned version's segment rows by id (read lazily)."""
        return SegmentCache(self.store, self.version, self.spec.dim)

    def clip_rotations(self, clip_id: str) -> np.ndarray:
        """Global rotations (F, 14, 4) of a library clip, swim frame (aligned)."""
        if clip_id not in self._frames:
            t = self.store.table("frames", self.version, ["frame", "rotations"], where={"clip_id": clip_id})
            t = t.sort_by("frame")
            self._frames[clip_id] = list_column(t, "rotations", FRAME_WIDTH).reshape(-1, len(BONES), 4)
        return self._frames[clip_id]

    def clip_hinge_angles(self, clip_id: str, part: str) -> np.ndarray:
        """Hinge angles (F, 3) of a library clip's leg, rad, unwrapped: thigh and calf
        relative to the trunk, foot relative to the calf."""
        key = f"{clip_id}:{part}"
        if key not in self._frames:
            q = self.clip_rotations(clip_id)
            th, ca, ft = PARTS[part].bone_indices
            tr = BONE_INDEX["trunk"]
            angles = np.stack(
                [
                    hinge_angle(q[:, tr], q[:, th]),
                    hinge_angle(q[:, tr], q[:, ca]),
                    hinge_angle(q[:, ca], q[:, ft]),
                ],
                axis=1,
            )
            self._frames[key] = np.unwrap(angles, axis=0)
        return self._frames[key]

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
            self.segments.add(index.rows.take(from_numpy(np.unique(p[p >= 0]))))
            out[part] = as_matches(part, ps.segments, d, p, index, self.segments)
        return out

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
