"""BVH files written from a :class:`~mocapdb.core.skeleton.Motion`: the canonical skeleton
(:func:`write_bvh`), or any joint layout's text (:func:`write_motion_text`, which the rig
profiles of :mod:`.retarget` write through), atomically, a block of frames at a time."""

from __future__ import annotations

from collections.abc import Callable
from io import StringIO
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from ..core.atomic import atomic_write
from ..core.rotations import (
    quat_conj,
    quat_mul,
    quat_to_euler,
)
from ..core.skeleton import (
    BONES,
    PARENTS,
    REST_DIRECTIONS,
    Motion,
)

__all__ = ["write_bvh", "write_motion_text"]

Array = NDArray[np.float64]


_ROT_ORDER = "ZYX"


def write_bvh(motion: Motion, path: str | Path, precision: int = 6) -> Path:
    """Write ``motion`` as BVH on the canonical skeleton (the ``mocapdb`` rig), atomically.

    Coordinates are the swim frame in metres (+Y up, as Blender's BVH importer expects);
    the root ``trunk`` carries the waist position; rotations are ZYX Euler, degrees.
    Frames are written at ``motion.fps``.
    """
    path = Path(path)
    sk = motion.skeleton
    fmt = f"%.{precision}f"
    out = StringIO()
    out.write("HIERARCHY\n")
    children: dict[int, list[int]] = {b: [] for b in range(len(BONES))}
    for b, p in enumerate(PARENTS):
        if p >= 0:
            children[p].append(b)
    rot_channels = " ".join(f"{a}rotation" for a in _ROT_ORDER)

    def vec(v: Array) -> str:
        return " ".join(fmt % x for x in v)

    def joint(b: int, depth: int) -> None:
        pad = "\t" * depth
        kind = "ROOT" if PARENTS[b] < 0 else "JOINT"
        out.write(f"{pad}{kind} {BONES[b]}\n{pad}{{\n")
        out.write(f"{pad}\tOFFSET {vec(sk.offsets[b])}\n")
        if PARENTS[b] < 0:
            out.write(f"{pad}\tCHANNELS 6 Xposition Yposition Zposition {rot_channels}\n")
        else:
            out.write(f"{pad}\tCHANNELS 3 {rot_channels}\n")
        for c in children[b]:
            joint(c, depth + 1)
        if not children[b]:
            out.write(f"{pad}\tEnd Site\n{pad}\t{{\n")
            out.write(f"{pad}\t\tOFFSET {vec(sk.lengths[b] * REST_DIRECTIONS[b])}\n{pad}\t}}\n")
        out.write(f"{pad}}}\n")

    joint(0, 0)

    def rows(frames: slice) -> Array:
        q = motion.rotations[frames]
        local = quat_mul(quat_conj(q[:, np.maximum(np.asarray(PARENTS), 0)]), q)
        local[:, 0] = q[:, 0]
        euler = quat_to_euler(local, _ROT_ORDER, degrees=True)  # (frames, 14, 3)
        return np.concatenate([motion.root[frames], euler.reshape(len(q), -1)], axis=1)

    return write_motion_text(path, out.getvalue(), motion.n_frames, motion.fps, rows, precision)


#: Frames formatted at a time when a BVH file is written.
WRITE_BLOCK = 4096


def write_motion_text(
    path: str | Path,
    hierarchy: str,
    n_frames: int,
    fps: float,
    rows: Callable[[slice], Array],
    precision: int = 6,
) -> Path:
    """Write a BVH file atomically: ``hierarchy`` (the text up to ``MOTION``), then the
    motion section, whose channel values ``rows(frames)`` gives for a slice of frames;
    :data:`WRITE_BLOCK` frames at a time, so the text is never all in memory."""
    fmt = f"%.{precision}f"

    def write(tmp: str) -> None:
        with open(tmp, "w", encoding="utf-8") as f:
            f.write(hierarchy)
            f.write(f"MOTION\nFrames: {n_frames}\nFrame Time: {1.0 / fps:.9g}\n")
            for a in range(0, n_frames, WRITE_BLOCK):
                np.savetxt(f, rows(slice(a, min(a + WRITE_BLOCK, n_frames))), fmt=fmt, delimiter=" ")

    return atomic_write(Path(path), write)
