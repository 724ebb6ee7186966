"""BVH files: read (any rig, channel order, unit and frame rate), forward kinematics,
mapping onto the canonical skeleton, and writing a :class:`~mocapdb.core.skeleton.Motion`.

Reading is in two layers:

* :func:`read_bvh` parses a file into a :class:`BVH` (the rig's hierarchy and the raw
  channel values, in the file's own units and degrees). bvhio parses the hierarchy, after
  a guard that makes sure it cannot run past the end of the file (bvhio loops forever on
  a truncated file); the motion block is parsed and validated here with numpy, because
  bvhio builds Python objects per joint per frame.
* :func:`to_motion` maps a :class:`BVH` through a :class:`~mocapdb.core.skeleton.RigProfile`
  onto the 14 canonical bones in the swim frame, in metres. :func:`read_motion` does
  both, choosing the rig and the unit when asked to.

A bone's canonical rotation takes its direction from the rig's joint positions (proximal
→ distal) and its twist from the rotation of the profile's ``frame`` joint, corrected for
the rig's zero pose by the shortest arc from the canonical rest direction to the rig's
zero-pose bone direction. Every bone therefore points exactly where the rig's proximal →
distal joints point; a bone spanning one rig joint keeps the rig's vector exactly, one
spanning a chain (the CMU spine) keeps its zero-pose length. Shoulders and hips ride
rigidly on the trunk, as the 14-bone model has it: the rig's clavicle and pelvis motion
relative to the trunk is not kept.
"""

from __future__ import annotations

import io
import math
import re
import tempfile
from collections.abc import Callable
from dataclasses import dataclass, replace
from functools import cached_property
from io import StringIO
from pathlib import Path
from typing import NoReturn

import numpy as np
from numpy.typing import NDArray

from ..core import errors
from ..core.atomic import atomic_write
from ..core.errors import BVHError, RigError
from ..core.rotations import (
    matrix_to_quat,
    quat_about_axis,
    quat_apply,
    quat_between,
    quat_canonical,
    quat_conj,
    quat_mul,
    quat_to_euler,
    vec_norm,
)
from ..core.skeleton import (
    BONE_INDEX,
    BONES,
    PARENTS,
    REST_DIRECTIONS,
    Motion,
    RigProfile,
    Skeleton,
    builtin_profiles,
    detect_profile,
    load_profile,
)

__all__ = [
    "BVH",
    "UNITS",
    "detect_scale",
    "named_profile",
    "read_bvh",
    "read_motion",
    "rig_forward_kinematics",
    "to_motion",
    "write_bvh",
]

Array = NDArray[np.float64]

#: Length units a BVH file may use, in metres per unit. ``cmu`` is the CMU mocap unit
#: (inches / 0.45), used by the CMU BVH conversions.
UNITS: dict[str, float] = {
    "m": 1.0,
    "cm": 0.01,
    "mm": 0.001,
    "in": 0.0254,
    "ft": 0.3048,
    "cmu": 0.0254 / 0.45,
}
# Plausible height proxy (waist→head top + hip→ankle) of a human, metres, and a typical one.
_HEIGHT_RANGE = (0.9, 2.4)
_TYPICAL_HEIGHT = 1.6

_CHANNELS = ("Xposition", "Yposition", "Zposition", "Xrotation", "Yrotation", "Zrotation")
_CHANNEL_LOOKUP = {c.lower(): c for c in _CHANNELS}
_MAX_BYTES = 512 * 1024 * 1024
#: Plausible frame times (s): 1 to 10 000 frames per second.
MIN_FRAME_TIME, MAX_FRAME_TIME = 1e-4, 1.0
#: Largest magnitude of a rotation channel (degrees) and of a position channel (file
#: units) that a capture holds; beyond, the numbers are not angles or positions.
MAX_ANGLE_DEG, MAX_POSITION = 1e5, 1e7


@dataclass(frozen=True, eq=False)
class BVH:
    """A parsed BVH file in the file's own units.

    Attributes:
        path: the file read.
        names: joint names (J,), depth-first; end sites are not joints.
        parents: parent index of each joint (J,), −1 for the root.
        offsets: joint offsets (J, 3) in the parent's frame, file units.
        channels: channel labels of each joint, e.g. ``("Zrotation", "Yrotation", ...)``.
        end_sites: end-site offset (J, 3) of each joint, NaN where a joint has none.
        frame_time: seconds per frame.
        values: channel values (T, C) in file order; rotations in degrees.
    """

    path: str
    names: tuple[str, ...]
    parents: NDArray[np.int64]
    offsets: Array
    channels: tuple[tuple[str, ...], ...]
    end_sites: Array
    frame_time: float
    values: Array

    @property
    def n_frames(self) -> int:
        """Number of frames T."""
        return int(self.values.shape[0])

    @property
    def fps(self) -> float:
        """Frames per second."""
        return 1.0 / self.frame_time

    @property
    def channel_starts(self) -> NDArray[np.int64]:
        """Column of each joint's first channel in :attr:`values` (J,)."""
        sizes = np.array([len(c) for c in self.channels], dtype=np.int64)
        return np.concatenate([[0], np.cumsum(sizes)[:-1]])

    def head(self, n: int) -> BVH:
        """The same file cut to its first ``n`` frames (the rest pose and skeleton are the
        file's: what ``info`` needs without mapping every frame)."""
        return replace(self, values=self.values[:n])

    def joint_names(self) -> list[str]:
        """Joint names plus ``<joint>.end`` for each end site (names a profile can use)."""
        ends = [f"{n}.end" for n, e in zip(self.names, self.end_sites, strict=True) if np.isfinite(e[0])]
        return [*self.names, *ends]


# ------------------------------------------------------------------------------ parsing


def _header_guard(text: str, path: str) -> tuple[int, float, int]:
    """Check the structure bvhio relies on, so that it cannot run past the end of the file;
    return (frames, frame time, 0-based index of the first motion data line)."""
    lines = text.split("\n")
    first = next((i for i, ln in enumerate(lines) if ln.strip()), None)
    if first is None:
        raise BVHError("empty file", path)
    if lines[first].split()[0] != "HIERARCHY":
        raise BVHError("not a BVH file: it does not start with HIERARCHY", path, first + 1)
    motion = next((i for i, ln in enumerate(lines) if ln.strip() == "MOTION"), None)
    if motion is None:
        raise BVHError("no MOTION section (the hierarchy is truncated or malformed)", path)
    tokens = " ".join(lines[first:motion]).split()
    depth = 0
    for tok in tokens:
        depth += (tok == "{") - (tok == "}")
        if depth < 0:
            break
    if depth != 0 or tokens.count("{") == 0:
        raise BVHError("unbalanced braces in the HIERARCHY section", path)
    rest = [(i, ln.split()) for i, ln in enumerate(lines[motion + 1 :], start=motion + 1)]
    rest = [(i, tok) for i, tok in rest if tok]
    if len(rest) < 2:
        raise BVHError("the MOTION section lacks 'Frames:' and 'Frame Time:' lines", path)
    (i_frames, t_frames), (i_time, t_time) = rest[0], rest[1]
    if len(t_frames) != 2 or t_frames[0] != "Frames:":
        raise BVHError("expected 'Frames: N' after MOTION", path, i_frames + 1)
    try:
        frames = int(t_frames[1])
    except ValueError:
        raise BVHError(f"frame count {t_frames[1]!r} is not an integer", path, i_frames + 1) from None
    if frames < 1:
        raise BVHError(f"frame count must be at least 1, got {frames}", path, i_frames + 1)
    if len(t_time) != 3 or t_time[:2] != ["Frame", "Time:"]:
        raise BVHError("expected 'Frame Time: SECONDS' after 'Frames:'", path, i_time + 1)
    try:
        frame_time = float(t_time[2])
    except ValueError:
        raise BVHError(f"frame time {t_time[2]!r} is not a number", path, i_time + 1) from None
    if not (math.isfinite(frame_time) and frame_time > 0):
        raise BVHError(f"frame time must be a positive number, got {t_time[2]}", path, i_time + 1)
    if not MIN_FRAME_TIME <= frame_time <= MAX_FRAME_TIME:
        raise BVHError(
            f"frame time {t_time[2]} s is outside {MIN_FRAME_TIME:g}–{MAX_FRAME_TIME:g} s "
            f"({1 / MAX_FRAME_TIME:g}–{1 / MIN_FRAME_TIME:g} fps)",
            path,
            i_time + 1,
        )
    return frames, frame_time, i_time + 1


def _parse_hierarchy(header: str, path: str) -> tuple[list, list[int]]:
    """The joints of the file, depth-first, as parsed by bvhio from the ``header`` text
    (HIERARCHY to the ``Frame Time:`` line), and their parents."""
    import bvhio

    # bvhio opens a path itself: hand it the header we already read, so a pipe or a FIFO
    # is read once and a file cannot change between the two reads
    with tempfile.TemporaryDirectory(prefix="mocapdb-bvh-") as tmp:
        copy = Path(tmp) / "header.bvh"
        copy.write_text(header, encoding="utf-8")
        try:
            container = bvhio.readAsBvh(str(copy), loadKeyFrames=False)
        except SyntaxError as exc:
            info = exc.args[1] if len(exc.args) > 1 and isinstance(exc.args[1], tuple) else ()
            line = info[1] if len(info) > 1 and isinstance(info[1], int) else None
            raise BVHError(f"malformed hierarchy: {exc.args[0]}", path, line) from None
        except RecursionError:
            raise BVHError("the hierarchy is nested too deeply", path) from None
        except (ValueError, IndexError, TypeError, UnicodeDecodeError) as exc:
            raise BVHError(f"malformed hierarchy: {exc}", path) from None
    joints, parents = [], []
    stack = [(container.Root, -1)]
    while stack:
        joint, parent = stack.pop()
        parents.append(parent)
        joints.append(joint)
        me = len(joints) - 1
        stack.extend((child, me) for child in reversed(joint.Children))
    return joints, parents


#: Byte values a BVH motion block separates numbers with (ASCII whitespace).
_WHITESPACE = np.zeros(256, dtype=bool)
_WHITESPACE[[9, 10, 11, 12, 13, 32]] = True


def _token_counts(block: bytes) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
    """(tokens per non-blank line, 0-based line index within ``block``) of the motion
    bytes, with no Python loop over lines and no per-byte index arrays."""
    b = np.frombuffer(block, dtype=np.uint8)
    if b.size == 0:
        return np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64)
    space = _WHITESPACE[b]
    starts = np.empty(b.size, dtype=bool)  # a token starts where a space ends
    starts[0] = not space[0]
    np.greater(space[:-1], space[1:], out=starts[1:])
    del space
    tokens = np.flatnonzero(starts)  # where each token starts
    del starts
    line_starts = np.concatenate([[0], np.flatnonzero(b == 10) + 1])
    line_starts = line_starts[line_starts < b.size]
    counts = np.diff(np.searchsorted(tokens, np.append(line_starts, b.size)))
    nonblank = np.flatnonzero(counts)
    return counts[nonblank], nonblank


_MOTION_LINE = re.compile(rb"^[ \t]*MOTION[ \t]*\r?$", re.M)


def _split_header(raw: bytes, path: str) -> tuple[str, int]:
    """(the text up to and including the ``Frame Time:`` line, with line ends made \\n;
    the byte offset where the motion numbers start). Only the header is decoded: the
    motion block stays bytes."""
    match = _MOTION_LINE.search(raw)
    if match is None:
        return _decode(raw), len(raw)  # the guard names what is missing
    end, found = match.end(), 0
    while found < 2 and end < len(raw):  # the Frames: and Frame Time: lines
        stop = raw.find(b"\n", end + 1)
        stop = len(raw) if stop < 0 else stop
        if raw[end + 1 : stop].strip():
            found += 1
        end = stop
    return _decode(raw[:end]), min(end + 1, len(raw))


def _decode(raw: bytes) -> str:
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError:
        text = raw.decode("latin-1")
    return text.replace("\r\n", "\n").replace("\r", "\n")


def _loaded(block: bytes, frames: int, n_channels: int) -> Array | None:
    """The motion numbers (frames, n_channels), parsed in C (``np.loadtxt``: 1.5× faster
    than ``np.fromstring`` here, the same values), or None unless they are exactly that
    table. Blank lines are skipped; every other line must hold ``n_channels`` numbers."""
    if not block.strip():  # no motion lines (``frames`` ≥ 1): loadtxt would warn on stderr
        return None
    try:
        values = np.loadtxt(io.BytesIO(block), dtype=np.float64, comments=None, ndmin=2)
    except ValueError:
        return None
    return values if values.shape == (frames, n_channels) else None


class _MotionLines:
    """The 1-based file line of each frame's motion line (blank lines skipped), counted
    when first asked for."""

    def __init__(self, block: bytes, data_start: int) -> None:
        self.block, self.data_start = block, data_start

    @cached_property
    def _counted(self) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
        return _token_counts(self.block)

    @property
    def counts(self) -> NDArray[np.int64]:
        """Numbers on each non-blank motion line."""
        return self._counted[0]

    def __call__(self, frame: int) -> int:
        return self.data_start + int(self._counted[1][frame]) + 1


def _explain_motion(frames: int, n_channels: int, path: str, line: _MotionLines) -> None:
    """Raise the first problem of the motion lines' count or of the numbers on a line."""
    counts = line.counts
    if len(counts) < frames:
        raise BVHError(
            f"truncated file: 'Frames: {frames}' declared but only {len(counts)} motion lines present",
            path,
        )
    if len(counts) > frames:
        raise BVHError(
            f"'Frames: {frames}' declared but {len(counts)} motion lines present", path, line(frames)
        )
    bad = np.flatnonzero(counts != n_channels)
    if bad.size:
        k = int(bad[0])
        how = "few" if counts[k] < n_channels else "many"
        raise BVHError(
            f"motion line for frame {k} has too {how} numbers: {counts[k]}, expected {n_channels}",
            path,
            line(k),
        )


def _refuse_numbers(block: bytes, n_channels: int, path: str, line: _MotionLines) -> NoReturn:
    """Every line holds the right count but numpy's reader refused the numbers: raise,
    naming the offending token."""
    tokens = block.split()
    for k, tok in enumerate(tokens):
        try:
            float(tok)
        except ValueError:
            frame = k // n_channels
            raise BVHError(
                f"non-numeric value {tok.decode('latin-1')!r} in frame {frame}", path, line(frame)
            ) from None
    raise BVHError("the motion numbers cannot be read", path)


def read_limited(path: str | Path, limit: int = _MAX_BYTES) -> bytes:
    """The bytes of a BVH file read once, whatever kind of file it is (a pipe, a FIFO, a
    device), refusing more than ``limit`` bytes or binary data as soon as they are seen."""
    return errors.read_limited(str(path), limit, "BVH file", BVHError)  # "BVH file not found", ...


def read_bvh(path: str | Path, data: bytes | None = None) -> BVH:
    """Parse a BVH file (or its bytes ``data``, already read), validating its structure
    and values.

    Raises :class:`~mocapdb.core.errors.BVHError` naming the file (and line) for: an empty or
    non-BVH file, a truncated hierarchy, bad channel declarations, a ``Frames:`` count
    that does not match the motion lines, a motion line with too few or too many
    numbers, non-numeric values, NaN or infinite values.
    """
    path = str(path)
    raw = read_limited(path) if data is None else data
    if b"\x00" in raw:
        raise BVHError("not a BVH file: it holds binary data", path)
    if b"\n" not in raw and b"\r" in raw:  # old Mac line ends (a copy only then)
        raw = raw.replace(b"\r", b"\n")
    text, offset = _split_header(raw, path)
    frames, frame_time, data_start = _header_guard(text, path)
    lines = text.split("\n")
    joints, parents = _parse_hierarchy("\n".join(lines[:data_start]) + "\n", path)
    names, channels, offsets, ends = [], [], [], []
    for joint in joints:
        labels = []
        for label in joint.Channels:
            canon = _CHANNEL_LOOKUP.get(label.lower())
            if canon is None:
                raise BVHError(f"joint {joint.Name!r} has an unknown channel {label!r}", path)
            labels.append(canon)
        if len(set(labels)) != len(labels):
            raise BVHError(f"joint {joint.Name!r} repeats a channel: {' '.join(labels)}", path)
        names.append(str(joint.Name))
        channels.append(tuple(labels))
        offsets.append(tuple(joint.Offset))
        ends.append(tuple(joint.EndSite) if not joint.Children else (np.nan,) * 3)
    if len(set(names)) != len(names):
        dup = sorted({n for n in names if names.count(n) > 1})
        raise BVHError(f"duplicate joint names: {', '.join(dup)}", path)
    if not np.all(np.isfinite(offsets)):
        raise BVHError("a joint OFFSET is not finite", path)
    n_channels = sum(len(c) for c in channels)
    block = raw[offset:]
    del raw  # the motion numbers are all that is left to read
    values = _loaded(block, frames, n_channels)
    line = _MotionLines(block, data_start)  # a frame's file line: counted only to name a problem
    if values is None:  # the numbers do not make the declared table: say where and why
        _explain_motion(frames, n_channels, path, line)
        _refuse_numbers(block, n_channels, path, line)
    if not np.all(np.isfinite(values)):
        frame, col = (int(x[0]) for x in np.nonzero(~np.isfinite(values)))
        raise BVHError(
            f"non-finite value {values[frame, col]} in frame {frame}, channel {col}", path, line(frame)
        )
    _check_ranges(values, channels, path, line)
    return BVH(
        path=path,
        names=tuple(names),
        parents=np.asarray(parents, dtype=np.int64),
        offsets=np.asarray(offsets, dtype=np.float64),
        channels=tuple(channels),
        end_sites=np.asarray(ends, dtype=np.float64),
        frame_time=frame_time,
        values=values,
    )


def _check_ranges(values: Array, channels: list, path: str, line: _MotionLines) -> None:
    """Refuse rotation channels beyond :data:`MAX_ANGLE_DEG` and positions beyond
    :data:`MAX_POSITION`, naming the frame and channel."""
    labels = [c for joint in channels for c in joint]
    rot = np.array([c.endswith("rotation") for c in labels], dtype=bool)
    limit = np.where(rot, MAX_ANGLE_DEG, MAX_POSITION)
    over = np.abs(values) > limit
    if over.any():
        frame, col = (int(x[0]) for x in np.nonzero(over))
        what = "degrees: not an angle" if rot[col] else "units: not a position"
        raise BVHError(
            f"channel {col} ({labels[col]}) holds {values[frame, col]:.3g} in frame {frame} ({what})",
            path,
            line(frame),
        )


# ------------------------------------------------------------------- forward kinematics


def rig_forward_kinematics(bvh: BVH, scale: float = 1.0, rest: bool = False) -> tuple[Array, Array, Array]:
    """Global joint rotations (T, J, 4) (unit quaternions, w first), joint positions
    (T, J, 3) and end-site positions (T, J, 3) (NaN where none) of the rig, in the file's
    world axes, with lengths multiplied by ``scale``.

    Position channels replace the matching offset component (as bvhio reads them).
    With ``rest=True`` the single zero pose is returned (T = 1): every channel zero,
    every joint at its offset.
    """
    values = np.zeros((1, bvh.values.shape[1])) if rest else bvh.values
    n = values.shape[0]
    n_joints = len(bvh.names)
    rot = np.empty((n, n_joints, 4))
    pos = np.empty((n, n_joints, 3))
    starts = bvh.channel_starts
    for j in range(n_joints):  # loop over joints; every step is vectorised over frames
        local = None  # identity until the first rotation channel
        trans = np.broadcast_to(bvh.offsets[j], (n, 3)).copy()
        for c, label in enumerate(bvh.channels[j]):
            col = values[:, starts[j] + c]
            if label.endswith("rotation"):
                step = quat_about_axis(label[0], np.radians(col))
                local = step if local is None else quat_mul(local, step)
            elif not rest:
                trans[:, "XYZ".index(label[0])] = col
        if local is None:
            local = np.broadcast_to(np.array([1.0, 0.0, 0.0, 0.0]), (n, 4))
        trans *= scale
        p = bvh.parents[j]
        if p < 0:
            rot[:, j] = local
            pos[:, j] = trans
        else:
            rot[:, j] = quat_mul(rot[:, p], local)
            pos[:, j] = pos[:, p] + quat_apply(rot[:, p], trans)
    ends = pos + quat_apply(rot, np.nan_to_num(bvh.end_sites, nan=0.0) * scale)
    ends[:, ~np.isfinite(bvh.end_sites[:, 0])] = np.nan
    return rot, pos, ends


# ----------------------------------------------------------------- canonical mapping


def _lookup(bvh: BVH, name: str) -> tuple[int, bool]:
    """(joint index, is end site) of a profile joint name."""
    end = name.endswith(".end")
    base = name.removesuffix(".end") if end else name
    try:
        j = bvh.names.index(base)
    except ValueError:
        raise RigError(f"joint {base!r} not in the file", bvh.path) from None
    if end and not np.isfinite(bvh.end_sites[j, 0]):
        raise RigError(f"joint {base!r} has no end site", bvh.path)
    return j, end


def _bone_endpoints(bvh: BVH, profile: RigProfile, pos: Array, ends: Array) -> tuple[Array, Array]:
    """Proximal and distal positions (T, 14, 3) of each canonical bone, rig world axes."""
    prox = np.empty((pos.shape[0], len(BONES), 3))
    dist = np.empty_like(prox)
    for b, m in enumerate(profile.bones):
        j, _ = _lookup(bvh, m.proximal)
        prox[:, b] = pos[:, j]
        k, is_end = _lookup(bvh, m.distal)
        dist[:, b] = ends[:, k] if is_end else pos[:, k]
    return prox, dist


def _height_proxy(lengths: Array) -> float:
    b = BONE_INDEX
    return float(lengths[b["trunk"]] + lengths[b["head"]] + lengths[b["l_thigh"]] + lengths[b["l_calf"]])


def detect_scale(bvh: BVH, profile: RigProfile) -> tuple[float, str]:
    """(metres per file unit, unit name) that makes the skeleton human-sized.

    Among :data:`UNITS`, the one putting the waist-to-head-top plus hip-to-ankle height
    in 0.9–2.4 m, closest to 1.6 m. Raises :class:`BVHError` when none does.
    """
    _, pos, ends = rig_forward_kinematics(bvh, rest=True)
    prox, dist = _bone_endpoints(bvh, profile, pos, ends)
    h = _height_proxy(np.linalg.norm(dist[0] - prox[0], axis=-1))
    fits = [(u, s) for u, s in UNITS.items() if _HEIGHT_RANGE[0] <= h * s <= _HEIGHT_RANGE[1]]
    if not fits:
        raise BVHError(
            f"cannot tell the length unit: the skeleton is {h:.4g} units tall "
            f"(waist to head top plus hip to ankle); give the scale in metres per unit",
            bvh.path,
        )
    unit, s = min(fits, key=lambda us: abs(math.log(h * us[1] / _TYPICAL_HEIGHT)))
    return s, unit


def to_motion(bvh: BVH, profile: RigProfile, scale: float = 1.0) -> Motion:
    """Map a parsed BVH onto the canonical skeleton in the swim frame, in metres.

    ``scale`` is metres per file unit. The rig's up axis goes to +X and its forward axis
    to −Y (see :class:`~mocapdb.core.skeleton.RigProfile`).
    """
    if not (math.isfinite(scale) and scale > 0):
        raise BVHError(f"scale must be a positive number of metres per unit, got {scale}", bvh.path)
    missing = profile.missing(bvh.joint_names())
    if missing:
        detail = "; ".join(f"{b} (needs {', '.join(j)})" for b, j in missing.items())
        raise RigError(f"rig profile {profile.name!r} does not fit: unmapped bones: {detail}", bvh.path)
    to_swim = profile.to_swim
    rot, pos, ends = rig_forward_kinematics(bvh, scale)
    rot0, pos0, ends0 = rig_forward_kinematics(bvh, scale, rest=True)

    prox, dist = _bone_endpoints(bvh, profile, pos, ends)
    prox0, dist0 = _bone_endpoints(bvh, profile, pos0, ends0)
    d0 = (dist0[0] - prox0[0]) @ to_swim.T  # zero-pose bone vectors, swim axes (14, 3)
    lengths = vec_norm(d0)
    if np.any(lengths < 1e-6):
        short = [BONES[i] for i in np.flatnonzero(lengths < 1e-6)]
        raise RigError(f"zero-length bones under profile {profile.name!r}: {', '.join(short)}", bvh.path)
    rest_fix = quat_between(REST_DIRECTIONS, d0)  # canonical rest → rig zero pose (14, 4)

    frames = [_lookup(bvh, m.frame)[0] for m in profile.bones]
    # frame joint rotation relative to its zero pose, expressed in swim axes
    q_swim = matrix_to_quat(to_swim)
    rel = quat_mul(rot[:, frames], quat_conj(rot0[:, frames]))
    rel = quat_mul(quat_mul(q_swim, rel), quat_conj(q_swim))
    twist = quat_mul(quat_canonical(rel), rest_fix)
    d = (dist - prox) @ to_swim.T
    swing = quat_between(quat_apply(twist, REST_DIRECTIONS), d)
    rotations = quat_mul(swing, twist)

    parent_fix = rest_fix[np.maximum(np.asarray(PARENTS), 0)]
    rel0 = (prox0[0] - prox0[0][np.maximum(np.asarray(PARENTS), 0)]) @ to_swim.T
    offsets = quat_apply(quat_conj(parent_fix), rel0)
    offsets[0] = 0.0
    root = prox[:, BONE_INDEX["trunk"]] @ to_swim.T
    n = bvh.n_frames
    used = profile.used_joints()
    return Motion(
        t=np.arange(n) * bvh.frame_time,
        rotations=rotations,
        skeleton=Skeleton(lengths, offsets),
        root=root,
        fps=bvh.fps,
        source=bvh.path,
        rig=profile.name,
        scale=scale,
        unmapped=tuple(j for j in bvh.names if j not in used),
        up=to_swim @ np.asarray(profile.world_up, dtype=np.float64),
    )


def read_motion(
    path: str | Path,
    rig: str | RigProfile = "auto",
    scale: float | str = "auto",
    data: bytes | None = None,
) -> Motion:
    """Read a BVH file onto the canonical skeleton.

    Args:
        path: the BVH file.
        rig: ``"auto"`` (choose among the built-in profiles by joint names), a built-in
            profile name, a path to a TOML profile, or a :class:`RigProfile`.
        scale: metres per file unit, a unit name from :data:`UNITS`, or ``"auto"``.
        data: the file's bytes, when they have been read already.

    The chosen profile is ``motion.rig``; the scale used is ``motion.scale``.
    """
    bvh = read_bvh(path, data)
    profile = resolve_profile(rig, bvh)
    if isinstance(scale, str):
        if scale == "auto":
            s, _ = detect_scale(bvh, profile)
        elif scale in UNITS:
            s = UNITS[scale]
        else:
            raise BVHError(f"unknown unit {scale!r}; use one of {', '.join(UNITS)} or auto", path)
    else:
        s = float(scale)
    return to_motion(bvh, profile, s)


def resolve_profile(rig: str | RigProfile, bvh: BVH) -> RigProfile:
    """The profile ``rig`` names for ``bvh`` (``"auto"``, a built-in name or a TOML path)."""
    if isinstance(rig, RigProfile):
        return rig
    if rig == "auto":
        return detect_profile(bvh.joint_names(), where=bvh.path)
    return named_profile(rig)


def named_profile(rig: str) -> RigProfile:
    """The profile ``rig`` names: a built-in name or a TOML path."""
    builtin = builtin_profiles()
    if rig in builtin:
        return builtin[rig]
    if rig.endswith(".toml") or Path(rig).is_file():
        return load_profile(rig)
    raise RigError(f"unknown rig {rig!r}; built-in rigs are {', '.join(builtin)}, or give a .toml file")


# ------------------------------------------------------------------------------ writing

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
