"""The Python API: ``Library(path, version=...)``, ``lib.query(rec)``, ``lib.reconstruct(rec)``.

>>> lib = Library("demo-out/library")                                      # doctest: +SKIP
>>> res = lib.reconstruct("demo-out/swim/S04_crawl_underwater.imu.parquet")  # doctest: +SKIP
>>> res.to_bvh("swim.bvh", rig="mixamo"); res.report["stroke_rate_spm"]      # doctest: +SKIP

A recording may be a :class:`~mocapdb.io.recording.Recording`, a path (read with
:func:`~mocapdb.io.recording.read_recording`, ``format``/``wrist``/``mounting`` as there) or a
pandas DataFrame in the contract's columns (:func:`~mocapdb.io.recording_files.read_dataframe`).
"""

from __future__ import annotations

import time
from dataclasses import fields, replace
from pathlib import Path

import numpy as np

from ..core.body import PARTS
from ..core.errors import InputError
from ..io.recording import Recording
from ..io.recording_files import read_dataframe, read_recording
from ..signals.parts import PartSegments, segment_part, segment_parts
from .ground import GroundData
from .limbs import reads_ground_gyro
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
        rec = as_recording(rec, format=format, wrist=wrist, mounting=mounting)
        timings: dict[str, float] = {}
        cuts, matches = self._segmented_and_matched(rec, opts, timings)
        t = time.perf_counter()
        ground = self.prefetch(matches, [p for p in cuts if reads_ground_gyro(rec, opts, PARTS[p])])
        timings["read"] = time.perf_counter() - t
        est = reconstruct(rec, opts, cuts, matches, ground, (str(self.store.path), self.version), timings)
        return Reconstruction(**{f.name: getattr(est, f.name) for f in fields(est)})

    def _segmented_and_matched(
        self, rec: Recording, opts: ReconstructOptions, timings: dict[str, float]
    ) -> tuple[dict[str, PartSegments], dict[str, list[list[Match]]]]:
        """Every part's cycles in ``rec`` and their library matches, a part at a time: its
        features' gyro is read by matching only, and goes before the next part is cut, with
        the filtered signal it was cut on (a plot's, :mod:`mocapdb.viz.figures`; the
        reconstruction never reads it)."""
        cuts, matches = {}, {}
        timings["segment"] = timings["match"] = 0.0
        for name, part in PARTS.items():
            if part.sensor not in rec.sensors:
                continue
            t = time.perf_counter()
            cut = segment_part(rec, name)
            timings["segment"] += time.perf_counter() - t
            t = time.perf_counter()
            if cut.segments:
                rows = self.match({name: cut}, max(opts.k, 1), opts.policy)[name]
                cut, rows = self.with_head(cut, rows, rec.t)
                cut, matches[name] = self.with_tail(cut, rows, rec.t, opts.policy)
            cuts[name] = replace(cut, gyro=np.empty((0, 3)), signal=np.empty(0))
            timings["match"] += time.perf_counter() - t
        return cuts, matches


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
        return read_dataframe(rec, mounting=mounting)
    raise InputError(f"a recording is a Recording, a path or a pandas DataFrame, not {type(rec).__name__}")
