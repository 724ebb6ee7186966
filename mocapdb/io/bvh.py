"""BVH files parsed (any rig, channel order, unit and frame rate) into a :class:`BVH`: the
rig's hierarchy and the raw channel values, in the file's own units and degrees
(:func:`read_bvh`). bvhio parses the hierarchy, after a guard that makes sure it cannot
run past the end of the file (bvhio loops forever on a truncated file); the motion block
is parsed and validated here with numpy, because bvhio builds Python objects per joint
per frame. :mod:`.motion` maps a BVH onto the canonical skeleton; :mod:`.bvh_writer`
writes one.
"""

from __future__ import annotations

import io
import math
import re
import tempfile
from dataclasses import dataclass, replace
from functools import cached_property
from pathlib import Path
from typing import NoReturn

import numpy as np
from numpy.typing import NDArray

from ..core import errors
from ..core.errors import BVHError, InputError

__all__ = ["BVH", "read_bvh", "read_limited"]

Array = NDArray[np.float64]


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
    scratch = None
    try:
        scratch = tempfile.TemporaryDirectory(prefix="mocapdb-bvh-")
        copy = Path(scratch.name) / "header.bvh"
        copy.write_text(header, encoding="utf-8")
    except OSError as exc:  # a full or read-only scratch folder: not the file's fault
        if scratch is not None:
            scratch.cleanup()
        raise InputError(
            f"cannot be read: no room for a scratch copy of its header in {tempfile.gettempdir()} "
            f"({exc.strerror or exc}; TMPDIR names another folder)",
            path,
        ) from None
    with scratch:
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


# ----------------------------------------------------------------- canonical mapping
