"""Declarative parameter tables: one place states a parameter's default, allowed values,
range and help; options classes validate against it and the CLI builds its flags from it.

After scikit-learn's ``_parameter_constraints``: a :class:`Param` is either a choice among
named values (each with a one-line meaning, so ``--help`` lists them) or a number in a
closed range, or a switch. :func:`validate` raises :class:`~mocapdb.core.errors.InputError`
with one line naming the parameter, what it may be, and what it got;
:func:`add_arguments` adds the matching ``argparse`` options.
"""

from __future__ import annotations

import argparse
import math
from collections.abc import Iterable
from dataclasses import dataclass

from .errors import InputError

__all__ = ["Param", "add_arguments", "validate"]


@dataclass(frozen=True)
class Param:
    """One parameter.

    Attributes:
        name: the Python name (``arm_frame``); its flag is ``--arm-frame`` unless ``flag``.
        default: the default value.
        help: what it means, with its unit.
        choices: value → one-line meaning, for a choice.
        low, high: the closed range of a number (None: unbounded on that side).
        type: ``str``, ``int``, ``float`` or ``bool`` (a switch).
        flag: the CLI flag, when not ``--`` + name with dashes.
        none_below: a number at or below this on the command line means None (e.g. ``--fps
            0`` for "the recording's rate").
    """

    name: str
    default: object
    help: str
    choices: dict[str, str] | None = None
    low: float | None = None
    high: float | None = None
    type: type = str
    flag: str | None = None
    none_below: float | None = None

    @property
    def cli_flag(self) -> str:
        """The command-line flag."""
        return self.flag or "--" + self.name.replace("_", "-")

    def check(self, value: object) -> None:
        """Raise :class:`InputError` if ``value`` is not allowed."""
        if self.choices is not None:
            if value not in self.choices:
                raise InputError(f"{self.name} must be one of {', '.join(self.choices)}, got {value!r}")
            return
        if self.type is bool:
            if not isinstance(value, bool):
                raise InputError(f"{self.name} must be true or false, got {value!r}")
            return
        if value is None and self.none_below is not None:
            return
        if self.type in (int, float):
            ok = isinstance(value, int | float) and not isinstance(value, bool) and math.isfinite(value)
            if self.type is int:
                ok = ok and float(value).is_integer()
            lo = -math.inf if self.low is None else self.low
            hi = math.inf if self.high is None else self.high
            if not ok or not lo <= value <= hi:  # type: ignore[operator]
                raise InputError(f"{self.name} must be {self._range()}, got {value!r}")

    def _range(self) -> str:
        kind = "a whole number" if self.type is int else "a number"
        if self.low is not None and self.high is not None:
            return f"{self.low:g}–{self.high:g}"
        if self.low is not None:
            return f"{kind} ≥ {self.low:g}"
        if self.high is not None:
            return f"{kind} ≤ {self.high:g}"
        return kind

    def describe(self) -> str:
        """The help line: meaning, allowed values and default."""
        if self.choices is not None:
            values = "; ".join(f"{k}: {v}" for k, v in self.choices.items())
            return f"{self.help} ({values}; default {self.default})"
        if self.type is bool:
            return self.help
        rng = f"{self._range()}, " if self.low is not None or self.high is not None else ""
        return f"{self.help} ({rng}default {self.default:g})" if self.default is not None else self.help


def validate(params: Iterable[Param], values: object) -> None:
    """Check every parameter's value (an attribute of ``values``) against its table entry."""
    for p in params:
        p.check(getattr(values, p.name))


def add_arguments(parser: argparse.ArgumentParser, params: Iterable[Param]) -> None:
    """Add one option per parameter: ``choices`` listed in ``--help``, numbers typed, a
    switch whose default is True as ``--no-…`` (stored False)."""
    for p in params:
        if p.type is bool:
            action = "store_false" if p.default else "store_true"
            parser.add_argument(p.cli_flag, dest=p.name, action=action, help=p.describe())
        elif p.choices is not None:
            parser.add_argument(
                p.cli_flag, dest=p.name, default=p.default, choices=list(p.choices), help=p.describe()
            )
        else:
            kind = p.type
            if p.none_below is not None:
                floor = p.none_below

                def kind(text: str, _t=p.type, _f=floor):  # type: ignore[misc]
                    value = _t(text)
                    return None if value <= _f else value

            parser.add_argument(p.cli_flag, dest=p.name, default=p.default, type=kind, help=p.describe())
