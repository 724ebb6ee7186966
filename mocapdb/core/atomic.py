"""One way to write a file so a reader never sees half of it."""

from __future__ import annotations

import os
import tempfile
from collections.abc import Callable
from pathlib import Path

from .errors import InputError

__all__ = ["atomic_write", "atomic_write_text", "file_mode"]


def file_mode() -> int:
    """The mode a plainly created file gets under the process's umask (0o666 & ~umask)."""
    mask = os.umask(0)
    os.umask(mask)
    return 0o666 & ~mask


def atomic_write(path: str | Path, write: Callable[[str], object]) -> Path:
    """Call ``write(tmp_path)`` on a temporary file beside ``path``, then rename it onto
    ``path`` (atomic on POSIX); the temporary file is removed if writing fails. The file
    gets the mode the umask gives a new file (not mkstemp's 0600)."""
    path = Path(path)
    if path.is_dir():
        raise InputError("is a directory, not an output file", path)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    except OSError as exc:
        raise InputError(f"cannot write here ({exc.strerror or exc})", path) from None
    os.close(fd)
    try:
        os.chmod(tmp, file_mode())  # mkstemp makes 0600; a library is shared like its Parquet parts
        write(tmp)
        os.chmod(tmp, file_mode())  # writers that recreate the file get the same
        os.replace(tmp, path)
    except BaseException as exc:
        Path(tmp).unlink(missing_ok=True)
        if isinstance(exc, OSError) and exc.errno is not None:  # disk full, read-only, ...
            raise InputError(f"cannot write ({exc.strerror or exc})", path) from None
        raise
    return path


def atomic_write_text(path: str | Path, text: str) -> Path:
    """Write ``text`` (UTF-8) to ``path`` atomically."""
    return atomic_write(path, lambda tmp: Path(tmp).write_text(text, encoding="utf-8"))
