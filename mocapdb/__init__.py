"""mocapdb: a motion-matching database for swimming.

Ground motion capture (BVH) of mimed strokes goes in; six inertial sensors worn by a
swimmer come in as a query; out comes a full-body animation in the swim frame. See
``DESIGN.md`` for the conventions (swim frame, skeleton, sensors).
"""

from .bvh import read_bvh, read_motion, write_bvh
from .errors import BVHError, InputError, RigError
from .skeleton import BONES, Motion, RigProfile, Skeleton, detect_profile, load_profile

__version__ = "0.1.0"

__all__ = [
    "BONES",
    "BVHError",
    "InputError",
    "Motion",
    "RigError",
    "RigProfile",
    "Skeleton",
    "__version__",
    "detect_profile",
    "load_profile",
    "read_bvh",
    "read_motion",
    "write_bvh",
]
