"""The Python API: ``Library(path, version=...)``, ``lib.query(rec)``, ``lib.reconstruct(rec)``.

>>> lib = Library("demo-out/library")                                      # doctest: +SKIP
>>> res = lib.reconstruct("demo-out/swim/S04_crawl_underwater.imu.parquet")  # doctest: +SKIP
>>> res.to_bvh("swim.bvh", rig="mixamo"); res.report["stroke_rate_spm"]      # doctest: +SKIP

A recording may be a :class:`~mocapdb.io.recording.Recording`, a path (read with
:func:`~mocapdb.io.recording.read_recording`, ``format``/``wrist``/``mounting`` as there) or a
pandas DataFrame in the contract's columns (:meth:`~mocapdb.io.recording.Recording.from_pandas`).
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

from ..core.body import PARTS
from ..core.errors import InputError
from ..io.recording import Recording, read_recording
from ..signals.parts import segment_parts
from .ground import GroundData
from .match import Match
from .options import ReconstructOptions
from .pipeline import reconstruct
from .result import Reconstruction

__all__ = ["Library", "as_recording"]


class Library(GroundData):
    """A motion library opened for queries, pinned to one version (latest by default);
    ``mmap`` memory-maps the indexes instead of reading them into memory."""

    def __repr__(self) -> str:
        n = len(self.segments)
        return f"Library({str(self.store.path)!r}, version {self.version}, {n} segments)"

    def query(
        self, rec: Recording | str | Path, part: str | None = None, k: int = 5, policy: dict | None = None
    ) -> dict[str, list[list[Match]]]:
        """Segment ``rec`` and return the top-``k`` matches per segment for ``part`` (or
        every part that has a sensor)."""
        rec = as_recording(rec)
        if part is not None and part not in PARTS:
            raise InputError(f"unknown part {part!r}; parts are {', '.join(PARTS)}")
        if part is not None and PARTS[part].sensor not in rec.sensors:
            raise InputError(f"the recording has no {PARTS[part].sensor} sensor for {part}")
        if not 1 <= k <= 100:
            raise InputError(f"k must be 1–100, got {k}")
        return self.match(segment_parts(rec, None if part is None else (part,)), k, policy)

    def reconstruct(
        self,
        rec: Recording | str | Path,
        options: ReconstructOptions | None = None,
        *,
        format: str = "contract",
        wrist: str = "left",
        mounting: str | Path | dict | None = None,
        **kwargs,
    ) -> Reconstruction:
        """Reconstruct the whole body from ``rec`` (see :mod:`mocapdb.query.pipeline`): a
        recording, a path read with ``format``, ``wrist`` and ``mounting``, or a DataFrame;
        ``kwargs`` are :class:`ReconstructOptions` fields, over ``options`` if given."""
        opts = replace(options, **kwargs) if options else ReconstructOptions(**kwargs)
        return reconstruct(self, as_recording(rec, format=format, wrist=wrist, mounting=mounting), opts)


def as_recording(
    rec, format: str = "contract", wrist: str = "left", mounting: str | Path | dict | None = None
) -> Recording:
    """``rec`` as a :class:`~mocapdb.io.recording.Recording`: itself, read from a path, or from a
    pandas DataFrame in the contract's columns."""
    if isinstance(rec, Recording):
        return rec
    if isinstance(rec, str | Path):
        return read_recording(rec, format=format, wrist=wrist, mounting=mounting)
    if hasattr(rec, "columns") and hasattr(rec, "attrs"):  # a pandas DataFrame
        return Recording.from_pandas(rec, mounting=mounting)
    raise InputError(f"a recording is a Recording, a path or a pandas DataFrame, not {type(rec).__name__}")
