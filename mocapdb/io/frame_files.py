"""Text files of frames (OpenSim's ``.trc`` and ``.mot``) written as the frames come: the
header first, then rows a block at a time, put in place atomically once every frame
announced is in (never half a file)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..core.atomic import AtomicFile

__all__ = ["FrameFile", "write_motion"]


class FrameFile:
    """``n_frames`` rows of numbers under ``header``, tab-separated: :meth:`rows` appends,
    :meth:`close` puts the file in place, :meth:`abort` leaves nothing."""

    def __init__(self, path: str | Path, n_frames: int, header: str) -> None:
        self.n_frames, self.written = n_frames, 0
        self.out = AtomicFile(path)
        try:
            self.f = open(self.out.tmp, "w", encoding="utf-8", newline="\n")
            self.f.write(header)
        except BaseException as exc:
            raise self.out.failed(exc) from None

    def rows(self, values: np.ndarray, fmt: str | list[str], delimiter: str = "\t") -> None:
        """Append rows (F, columns) formatted by ``fmt`` (one for all columns, or one per
        column), separated by ``delimiter``."""
        try:
            np.savetxt(self.f, values, fmt=fmt, delimiter=delimiter)
        except BaseException as exc:
            self._close_quietly()
            raise self.out.failed(exc) from None
        self.written += len(values)

    def close(self) -> Path:
        """Finish the file and put it in place."""
        try:
            self.f.close()
        except BaseException as exc:
            raise self.out.failed(exc) from None
        if self.written != self.n_frames:
            self.out.abort()
            raise RuntimeError(f"{self.out.path.name}: got {self.written} frames, announced {self.n_frames}")
        return self.out.commit()

    def abort(self) -> None:
        """Drop the file."""
        self._close_quietly()
        self.out.abort()

    def _close_quietly(self) -> None:
        """Close the file that is being dropped: what is left in its buffer cannot be
        written either (a full disk), and the error that stopped it is the one to say."""
        try:
            self.f.close()
        except OSError:
            pass


def write_motion(stream, motion) -> Path:
    """Write a whole :class:`~mocapdb.core.skeleton.Motion` through a frame stream (its
    ``write(t, rotations, root)``), dropping the file if it fails."""
    try:
        stream.write(motion.t, motion.rotations, motion.root)
    except BaseException:
        stream.abort()
        raise
    return stream.close()
