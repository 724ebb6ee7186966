"""Errors that mocapdb raises for bad input.

Every bad-input error names the file (when there is one) and the problem in one line;
the CLI prints that line to stderr and exits with status 2.
"""

from __future__ import annotations

import tomllib
from pathlib import Path

__all__ = [
    "SMALL_FILE",
    "BVHError",
    "InputError",
    "LibraryError",
    "RigError",
    "read_limited",
    "read_text",
    "read_toml",
]


class InputError(ValueError):
    """Bad user input: a file that cannot be read as what it claims to be, or a bad value."""

    def __init__(self, problem: str, path: str | Path | None = None, line: int | None = None):
        # one line, whatever a library's message inside it holds (e.g. a decoder's newlines)
        self.problem = " ".join(str(problem).split())
        self.path = None if path is None else str(path)
        self.line = line
        where = ""
        if self.path is not None:
            where = f"{self.path}:{line}: " if line is not None else f"{self.path}: "
        super().__init__(f"{where}{self.problem}")


class BVHError(InputError):
    """A BVH file that is malformed, truncated or holds values that are not finite numbers."""


class RigError(InputError):
    """A skeleton that no rig profile maps onto the canonical 14 bones, or a bad profile."""


class LibraryError(InputError):
    """A library that is missing, corrupt, busy, or asked for a version it does not have."""


#: The largest settings file (column map, rig profile, mounting, manifest) read, bytes.
SMALL_FILE = 16 * 1024 * 1024


def read_limited(
    path: str | Path, limit: int, what: str = "file", error: type[InputError] = InputError
) -> bytes:
    """The bytes of ``path`` read once, whatever kind of file it is (a pipe, a FIFO, a
    device), refusing more than ``limit`` bytes or binary data (a NUL byte) as soon as
    they are seen; ``error`` names the file and says it is not a ``what``."""
    chunks, total = [], 0
    try:
        with open(path, "rb") as fh:
            while True:
                chunk = fh.read(1 << 20)
                if not chunk:
                    break
                if b"\x00" in chunk:
                    raise error(f"not a {what}: it holds binary data", path)
                total += len(chunk)
                if total > limit:
                    raise error(f"larger than the {limit} byte limit for a {what}", path)
                chunks.append(chunk)
    except FileNotFoundError:
        raise error(f"{what} not found", path) from None
    except IsADirectoryError:
        raise error(f"is a directory, not a {what}", path) from None
    except PermissionError:
        raise error("permission denied", path) from None
    except OSError as exc:
        raise error(f"cannot read the {what} ({exc.strerror or exc})", path) from None
    return b"".join(chunks)


def read_text(path: str | Path, what: str, error: type[InputError] = InputError) -> str:
    """A small text file (at most :data:`SMALL_FILE` bytes, UTF-8) read once, as
    :func:`read_limited` reads it."""
    try:
        return read_limited(path, SMALL_FILE, what, error).decode("utf-8")
    except UnicodeDecodeError as exc:
        raise error(f"not a UTF-8 {what} ({exc})", path) from None


def read_toml(path: str | Path, what: str, error: type[InputError] = InputError) -> dict:
    """The parsed TOML file ``path`` (a ``what``: "column map file", ...), or an
    ``error`` naming the file: missing, unreadable, too large, or not TOML."""
    text = read_text(path, what, error)
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise error(f"not a valid TOML {what} ({exc})", path) from None
    except RecursionError:
        raise error(f"not a TOML {what} this reader takes (nested too deeply)", path) from None
