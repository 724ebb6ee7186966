"""Joint angles as an OpenSim storage file (``.mot``): per frame the angles between the
segments that swimming biomechanics reads (elbow, knee, shoulder, hip, wrist, ankle, neck),
the body's roll about its long axis and the trunk's pitch, in degrees.

These are angles between segment directions of the canonical skeleton, the same for any
musculoskeletal model; they are not a model's generalised coordinates (for those, fit the
model to the joint markers of :mod:`mocapdb.io.trc` with OpenSim's inverse kinematics).
Each column is defined in :data:`ANGLES`.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from ..core.rotations import quat_apply, quat_normalize, quat_twist_angle
from ..core.skeleton import BONE_INDEX, REST_DIRECTIONS, Motion
from .frame_files import FrameFile, write_motion

__all__ = ["ANGLES", "MotStream", "joint_angles", "write_mot"]

Array = NDArray[np.float64]

#: The columns: name → (first bone, second bone, what the angle is). A pair's angle is the
#: one between their directions (proximal to distal joint), 0 when they line up; the
#: trunk's direction points to the head, so a shoulder is 0 with the arm overhead in line
#: with the body and 180 along its side, a hip 0 with the thigh in line with the trunk.
ANGLES: dict[str, tuple[str, str, str]] = {
    **{
        f"{name}_{s}": (f"{s}_{a}" if a != "trunk" else "trunk", f"{s}_{b}", doc)
        for s in ("l", "r")
        for name, (a, b, doc) in {
            "shoulder": (
                "trunk",
                "upper_arm",
                "upper arm from the trunk's axis to the head (0 overhead, 90 T-pose)",
            ),
            "elbow": ("upper_arm", "forearm", "elbow bend (0 straight)"),
            "wrist": ("forearm", "hand", "wrist bend (0 straight)"),
            "hip": ("trunk", "thigh", "thigh from the trunk's axis, continued past the hips (0 in line)"),
            "knee": ("thigh", "calf", "knee bend (0 straight)"),
            "ankle": ("calf", "foot", "foot from the calf's line (0 pointed, 90 standing)"),
        }.items()
    },
    "neck": ("trunk", "head", "head from the trunk's axis (0 in line)"),
}
#: The two that are not between segments.
BODY_ANGLES = {
    "body_roll": "the trunk's twist about its long axis, signed (0 prone, ±180 supine)",
    "trunk_pitch": "the trunk's axis above the horizontal, signed (positive head up)",
}


def joint_angles(rotations: Array) -> dict[str, Array]:
    """Every column of :data:`ANGLES` and :data:`BODY_ANGLES` (deg) of global rotations
    (F, 14, 4)."""
    q = quat_normalize(np.asarray(rotations, dtype=np.float64))
    d = quat_apply(q, REST_DIRECTIONS)  # (F, 14, 3) unit bone directions
    out = {}
    for name, (a, b, _) in ANGLES.items():
        u, v = d[:, BONE_INDEX[a]], d[:, BONE_INDEX[b]]
        if a == "trunk" and name.startswith("hip"):
            u = -u  # the thigh against the trunk continued past the hips
        out[name] = np.degrees(np.arccos(np.clip(np.sum(u * v, axis=-1), -1.0, 1.0)))
    trunk = q[:, BONE_INDEX["trunk"]]
    out["body_roll"] = np.degrees(quat_twist_angle(trunk, REST_DIRECTIONS[BONE_INDEX["trunk"]]))
    axis = d[:, BONE_INDEX["trunk"]]
    out["trunk_pitch"] = np.degrees(np.arcsin(np.clip(axis[:, 1], -1.0, 1.0)))
    return out


class MotStream(FrameFile):
    """A ``.mot`` file of ``n_frames`` frames written as they come (:meth:`write`) and put
    in place by :meth:`close` (never half a file)."""

    def __init__(self, path: str | Path, n_frames: int, precision: int = 4) -> None:
        self.fmt = f"%.{precision}f"
        columns = ["time", *ANGLES, *BODY_ANGLES]
        super().__init__(
            path,
            n_frames,
            f"{Path(path).stem}\nversion=1\nnRows={n_frames}\nnColumns={len(columns)}\ninDegrees=yes\n\n"
            "Angles between segment directions of the canonical skeleton, degrees (see mocapdb.io.mot).\n"
            "endheader\n" + "\t".join(columns) + "\n",
        )

    def write(self, t: Array, rotations: Array, root: Array | None = None) -> None:
        """Append frames: times (F,) s and global rotations (F, 14, 4) (``root`` unused)."""
        angles = joint_angles(rotations)
        self.rows(np.column_stack([t, *angles.values()]), ["%.6f", *[self.fmt] * len(angles)])


def write_mot(motion: Motion, path: str | Path) -> Path:
    """Write ``motion``'s joint angles as an OpenSim ``.mot`` file, atomically."""
    return write_motion(MotStream(path, motion.n_frames), motion)
