"""The Python API: ``Library(path, version=...)``, ``lib.query(rec)``, ``lib.reconstruct(rec)``.

>>> lib = Library("demo-out/library")                      # doctest: +SKIP
>>> rec = read_recording("demo-out/swim/S04.imu.parquet")  # doctest: +SKIP
>>> res = lib.reconstruct(rec, method="hybrid")            # doctest: +SKIP
>>> res.to_bvh("swim.bvh"); res.report["stroke_rate_cpm"]  # doctest: +SKIP
"""

from __future__ import annotations

from dataclasses import replace

from ..body import PARTS
from ..errors import InputError
from ..imu import Recording
from ..parts import segment_parts
from .ground import GroundData
from .match import Match
from .options import ReconstructOptions
from .pipeline import reconstruct
from .result import Reconstruction

__all__ = ["Library"]


class Library(GroundData):
    """A motion library opened for queries, pinned to one version (latest by default);
    ``mmap`` memory-maps the indexes instead of reading them into memory."""

    def query(
        self, rec: Recording, part: str | None = None, k: int = 5, policy: dict | None = None
    ) -> dict[str, list[list[Match]]]:
        """Segment ``rec`` and return the top-``k`` matches per segment for ``part`` (or
        every part that has a sensor)."""
        if part is not None and part not in PARTS:
            raise InputError(f"unknown part {part!r}; parts are {', '.join(PARTS)}")
        if part is not None and PARTS[part].sensor not in rec.sensors:
            raise InputError(f"the recording has no {PARTS[part].sensor} sensor for {part}")
        if not 1 <= k <= 100:
            raise InputError(f"k must be 1–100, got {k}")
        return self.match(segment_parts(rec, None if part is None else (part,)), k, policy)

    def reconstruct(
        self, rec: Recording, options: ReconstructOptions | None = None, **kwargs
    ) -> Reconstruction:
        """Reconstruct the whole body from ``rec`` (see :mod:`mocapdb.query.pipeline`);
        ``kwargs`` are :class:`ReconstructOptions` fields, over ``options`` if given."""
        opts = replace(options, **kwargs) if options else ReconstructOptions(**kwargs)
        return reconstruct(self, rec, opts)
