"""Ingest: files of ground motion capture (BVH, any rig) or labelled recordings → one new
version of a motion library (:func:`ingest`, in :mod:`.run`).

Modules: :mod:`.run` (the commit of one ingest), :mod:`.process` (one BVH file: read,
align, simulate, segment, featurise), :mod:`.recorded` (one labelled recording),
:mod:`.align` (the condition-aware alignment into the swim frame), :mod:`.manifest`
(per-file labels), :mod:`.pool` and :mod:`.dask` (where the per-file work runs),
:mod:`.grow` (synthetic segments for scale tests).
"""

from .manifest import read_manifest
from .process import LIBRARY_DEVICE, ClipResult, FileError, FileResult, process_clip, process_file
from .run import EXECUTORS, INGEST_PARAMS, IngestReport, ingest

__all__ = [
    "EXECUTORS",
    "INGEST_PARAMS",
    "LIBRARY_DEVICE",
    "ClipResult",
    "FileError",
    "FileResult",
    "IngestReport",
    "ingest",
    "process_clip",
    "process_file",
    "read_manifest",
]
