"""mocapdb: a motion-matching database for swimming.

Ground motion capture (BVH) of mimed strokes goes in; six inertial sensors worn by a
swimmer come in as a query; out comes a full-body animation in the swim frame. See
``DESIGN.md`` for the conventions (swim frame, skeleton, sensors).
"""

from .core.errors import BVHError, InputError, RigError
from .core.skeleton import BONES, Motion, RigProfile, Skeleton, detect_profile, load_profile
from .io.bvh import read_bvh
from .io.bvh_writer import write_bvh
from .io.motion import read_motion

__version__ = "0.1.0"

#: Names the package hands out on first use (the query layer loads faiss and Delta Lake,
#: so ``import mocapdb`` stays light): name → module.
_LAZY = {
    "Library": "mocapdb.query",
    "ReconstructOptions": "mocapdb.query",
    "Reconstruction": "mocapdb.query",
    "Recording": "mocapdb.io.recording",
    "ColumnMap": "mocapdb.io.columns",
    "read_recording": "mocapdb.io.recording_files",
    "write_recording": "mocapdb.io.recording_files",
    "ingest": "mocapdb.ingest",
}


def __getattr__(name: str):
    if name in _LAZY:
        import importlib

        return getattr(importlib.import_module(_LAZY[name]), name)
    raise AttributeError(f"module 'mocapdb' has no attribute {name!r}")


__all__ = [
    "BONES",
    "BVHError",
    "ColumnMap",
    "InputError",
    "Library",
    "Motion",
    "ReconstructOptions",
    "Reconstruction",
    "Recording",
    "RigError",
    "RigProfile",
    "Skeleton",
    "__version__",
    "detect_profile",
    "ingest",
    "load_profile",
    "read_bvh",
    "read_motion",
    "read_recording",
    "write_bvh",
    "write_recording",
]
