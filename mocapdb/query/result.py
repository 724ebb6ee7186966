"""A reconstructed swim and its outputs: BVH, and the Parquet reconstruction contract."""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from .._atomic import atomic_write
from ..bvh import write_bvh
from ..skeleton import BONES, Motion, Skeleton

__all__ = ["Reconstruction"]


@dataclass(frozen=True, eq=False)
class Reconstruction:
    """A reconstructed swim: global rotations in the swim frame, provenance, report.

    ``owner[part]`` is, per frame, the index of the recording segment that drove the
    part (−1 where none), ``distance[part]`` its match distance, ``quality[part]`` that
    match's quality (:attr:`~mocapdb.query.Match.quality`), ``segment_ids[part]`` the
    matched library segment of each recording segment.
    """

    t: np.ndarray
    rotations: np.ndarray
    skeleton: Skeleton
    owner: dict[str, np.ndarray]
    distance: dict[str, np.ndarray]
    segment_ids: dict[str, list[str]]
    report: dict
    quality: dict[str, np.ndarray] = field(default_factory=dict)

    @cached_property
    def motion(self) -> Motion:
        """The reconstruction as a :class:`~mocapdb.skeleton.Motion` (root fixed)."""
        fps = 1.0 / float(np.median(np.diff(self.t))) if self.t.size > 1 else 1.0
        return Motion(
            self.t, self.rotations, self.skeleton, np.zeros((self.t.size, 3)), fps, "reconstruction"
        )

    def to_bvh(self, path: str | Path) -> Path:
        """Write the canonical-skeleton BVH (opens in Blender)."""
        return write_bvh(self.motion, path)

    def to_parquet(self, path: str | Path) -> Path:
        """Write the reconstruction contract: ``t``, per bone ``qw..qz`` and joint
        positions ``p0x..p1z`` (m, root at the origin), per part ``segment_id`` and
        ``distance``."""
        path = Path(path)
        cols: dict[str, object] = {"t": self.t}
        pos = self.motion.positions
        for b, bone in enumerate(BONES):
            for k, c in enumerate("wxyz"):
                cols[f"{bone}.q{c}"] = self.rotations[:, b, k]
            for j, end in enumerate(("p0", "p1")):
                for k, c in enumerate("xyz"):
                    cols[f"{bone}.{end}{c}"] = pos[:, b, j, k]
        for part, owner in self.owner.items():
            ids = self.segment_ids.get(part, [])
            cols[f"{part}.segment_id"] = pa.array(
                [ids[o] if 0 <= o < len(ids) else None for o in owner], pa.string()
            )
            cols[f"{part}.distance"] = self.distance[part]
            if part in self.quality:
                cols[f"{part}.quality"] = self.quality[part]
        table = pa.table(cols).replace_schema_metadata({b"mocapdb": json.dumps(self.report).encode()})
        return atomic_write(path, lambda tmp: pq.write_table(table, tmp))
