"""OpenSim marker files (``.trc``) of a motion: one virtual marker at each joint of the
canonical skeleton, so that OpenSim's inverse kinematics fits any musculoskeletal model to
the reconstruction and gives that model's own joint angles.

Axes are the swim frame's, which are OpenSim's ground frame: +X the swimming direction,
+Y up, +Z = X × Y (a prone swimmer's right); metres. The file is tab-separated, with OpenSim's
``PathFileType 4`` header, written a block of frames at a time and put in place
atomically.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from ..core.rotations import quat_normalize
from ..core.skeleton import BONE_INDEX, Motion, Skeleton, forward_kinematics
from .frame_files import FrameFile, write_motion

__all__ = ["MARKERS", "TrcStream", "write_trc"]

Array = NDArray[np.float64]

#: The markers: name → (bone, end: 0 its proximal joint, 1 its distal).
MARKERS: dict[str, tuple[str, int]] = {
    "WAIST": ("trunk", 0),
    "NECK": ("trunk", 1),
    "HEAD_TOP": ("head", 1),
    **{
        f"{s.upper()}_{name}": (f"{s}_{bone}", end)
        for s in ("l", "r")
        for name, (bone, end) in {
            "SHOULDER": ("upper_arm", 0),
            "ELBOW": ("forearm", 0),
            "WRIST": ("hand", 0),
            "FINGER_TIP": ("hand", 1),
            "HIP": ("thigh", 0),
            "KNEE": ("calf", 0),
            "ANKLE": ("foot", 0),
            "TOE_TIP": ("foot", 1),
        }.items()
    },
}

_BONE = np.array([BONE_INDEX[b] for b, _ in MARKERS.values()])
_END = np.array([e for _, e in MARKERS.values()])


def marker_positions(rotations: Array, skeleton: Skeleton, root: Array) -> Array:
    """The markers' positions (F, M, 3), m, swim frame, of global rotations (F, 14, 4) and
    root positions (F, 3)."""
    joints = forward_kinematics(quat_normalize(rotations), skeleton, root)  # (F, 14, 2, 3)
    return joints[:, _BONE, _END]


class TrcStream(FrameFile):
    """A ``.trc`` file of ``n_frames`` frames at ``fps`` written as they come
    (:meth:`write`, in order) and put in place by :meth:`close` (never half a file)."""

    def __init__(self, path: str | Path, skeleton: Skeleton, n_frames: int, fps: float, precision: int = 5):
        self.skeleton, self.fmt = skeleton, f"%.{precision}f"
        names = "\t\t\t".join(MARKERS)
        axes = "\t".join(f"X{i}\tY{i}\tZ{i}" for i in range(1, len(MARKERS) + 1))
        rate = f"{fps:.6g}"
        super().__init__(
            path,
            n_frames,
            f"PathFileType\t4\t(X/Y/Z)\t{Path(path).name}\n"
            "DataRate\tCameraRate\tNumFrames\tNumMarkers\tUnits\tOrigDataRate\tOrigDataStartFrame\tOrigNumFrames\n"
            f"{rate}\t{rate}\t{n_frames}\t{len(MARKERS)}\tm\t{rate}\t1\t{n_frames}\n"
            f"Frame#\tTime\t{names}\t\t\n"
            f"\t\t{axes}\n"
            "\n",
        )

    def write(self, t: Array, rotations: Array, root: Array) -> None:
        """Append frames: times (F,) s, global rotations (F, 14, 4), root positions (F, 3) m."""
        pos = marker_positions(np.asarray(rotations), self.skeleton, np.asarray(root)).reshape(len(t), -1)
        frame = np.arange(self.written + 1, self.written + len(t) + 1, dtype=np.float64)
        self.rows(np.column_stack([frame, t, pos]), ["%d", "%.6f", *[self.fmt] * pos.shape[1]])


def write_trc(motion: Motion, path: str | Path) -> Path:
    """Write ``motion``'s joints as OpenSim markers (``.trc``), atomically."""
    return write_motion(TrcStream(path, motion.skeleton, motion.n_frames, motion.fps), motion)
