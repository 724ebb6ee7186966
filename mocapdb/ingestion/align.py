"""Condition-aware alignment of a ground capture into the swim frame, from the data.

* ``lying``, ``hanging`` (and ``underwater``): the body is horizontal; the rotation takes
  the capture's up to +Y and the mean trunk direction, flattened to the ground, to +X.
* ``standing``: the body is vertical; the rotation takes the capture's up to +X (the
  trunk axis) and the mean facing direction, flattened, to −Y — the seed's "coordinates
  defined in the condition (c) transformed to match those defined in Fig. 1".

The estimate also reports how well the data fit the condition (the mean angle of the
trunk to the vertical), so a clip captured standing but labelled lying is flagged.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..core.body import HORIZONTAL
from ..core.rotations import matrix_to_quat, quat_apply
from ..core.skeleton import FORWARD, UP, Motion

__all__ = ["Alignment", "align", "estimate_alignment"]


@dataclass(frozen=True)
class Alignment:
    """The rotation (w, x, y, z) applied to a clip, and the trunk's mean tilt from the
    vertical in degrees (≈ 90 for a horizontal body, ≈ 0 standing)."""

    rotation: tuple[float, float, float, float]
    trunk_tilt_deg: float
    warning: str = ""


def _flat(v: np.ndarray, up: np.ndarray) -> np.ndarray:
    f = v - np.dot(v, up) * up
    n = np.linalg.norm(f)
    return f / n if n > 1e-6 else np.zeros(3)


def estimate_alignment(motion: Motion, condition: str) -> Alignment:
    """The rotation taking ``motion`` into the swim frame for ``condition``."""
    up = motion.up
    trunk = quat_apply(motion.bone("trunk"), FORWARD)
    face = quat_apply(motion.bone("trunk"), -UP)
    tilt = float(np.degrees(np.arccos(np.clip(np.mean(trunk @ up), -1.0, 1.0))))
    if condition in HORIZONTAL:
        fwd = _flat(trunk.mean(axis=0), up)
        if not fwd.any():
            fwd = _flat(-face.mean(axis=0), up)  # head-down? fall back on the face
        src = np.stack([fwd, up, np.cross(fwd, up)], axis=1)
        dst = np.eye(3)
        warn = (
            ""
            if tilt > 50
            else f"the trunk is within {tilt:.0f}° of vertical: is this clip really {condition}?"
        )
    elif condition == "standing":
        fwd = _flat(face.mean(axis=0), up)  # facing direction → −Y
        src = np.stack([up, -fwd, np.cross(up, -fwd)], axis=1)
        dst = np.eye(3)
        warn = "" if tilt < 40 else f"the trunk is {tilt:.0f}° from vertical: is this clip really standing?"
    else:
        raise ValueError(f"unknown condition {condition!r}")
    if not np.linalg.norm(src[:, 2]) > 0.5:
        return Alignment((1.0, 0.0, 0.0, 0.0), tilt, "cannot estimate the heading: alignment skipped")
    m = dst @ np.linalg.inv(src)
    u, _, vt = np.linalg.svd(m)  # nearest rotation
    m = u @ vt
    return Alignment(tuple(matrix_to_quat(m).tolist()), tilt, warn)


def align(motion: Motion, condition: str) -> tuple[Motion, Alignment]:
    """``motion`` rotated into the swim frame (see :func:`estimate_alignment`)."""
    a = estimate_alignment(motion, condition)
    return motion.rotated(np.asarray(a.rotation)), a
