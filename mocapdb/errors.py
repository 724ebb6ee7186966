"""Errors that mocapdb raises for bad input.

Every bad-input error names the file (when there is one) and the problem in one line;
the CLI prints that line to stderr and exits with status 2.
"""

from __future__ import annotations

import tomllib
from pathlib import Path

__all__ = ["BVHError", "InputError", "RigError", "read_toml"]


class InputError(ValueError):
    """Bad user input: a file that cannot be read as what it claims to be, or a bad value."""

    def __init__(self, problem: str, path: str | Path | None = None, line: int | None = None):
        self.problem = problem
        self.path = None if path is None else str(path)
        self.line = line
        where = ""
        if self.path is not None:
            where = f"{self.path}:{line}: " if line is not None else f"{self.path}: "
        super().__init__(f"{where}{problem}")


class BVHError(InputError):
    """A BVH file that is malformed, truncated or holds values that are not finite numbers."""


class RigError(InputError):
    """A skeleton that no rig profile maps onto the canonical 14 bones, or a bad profile."""


def read_toml(path: str | Path, what: str, error: type[InputError] = InputError) -> dict:
    """The parsed TOML file ``path`` (a ``what``: "column map", "rig profile"), or an
    ``error`` naming the file: missing, unreadable, or not TOML."""
    path = Path(path)
    try:
        return tomllib.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise error(f"{what} file not found", path) from None
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise error(f"not a valid TOML {what} ({exc})", path) from None
    except OSError as exc:
        raise error(f"cannot read the {what} ({exc.strerror or exc})", path) from None
