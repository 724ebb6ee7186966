"""Errors that mocapdb raises for bad input.

Every bad-input error names the file (when there is one) and the problem in one line;
the CLI prints that line to stderr and exits with status 2.
"""

from __future__ import annotations

from pathlib import Path

__all__ = ["BVHError", "InputError", "RigError"]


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
