"""Declarative parameter tables: one place states a parameter's default, allowed values,
range and help; the options class, its validation, its JSON and the command line's flags
and ``--help`` are all made from it.

After scikit-learn's ``_parameter_constraints``: a :class:`Param` is a choice among named
values (each with a one-line meaning, so ``--help`` lists them), a number in a closed
range, a switch, free text, or a comma list of choices (``many``). :func:`options_class`
makes a frozen dataclass of a table whose construction validates every field (one
:class:`~mocapdb.core.errors.InputError` line naming the parameter, what it may be and
what it got) and whose ``to_json`` gives every field; :func:`check` validates keyword
values against a table where a function takes them directly; :func:`add_arguments` adds
the matching ``argparse`` options and :func:`from_namespace` reads them back.
"""

from __future__ import annotations

import argparse
import dataclasses
import math
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from typing import Any

from .errors import InputError

__all__ = ["Param", "add_arguments", "attributes_doc", "check", "from_namespace", "options_class", "table"]


@dataclass(frozen=True)
class Param:
    """One parameter.

    Attributes:
        name: the Python name (``arm_frame``); its flag is ``--arm-frame`` unless ``flag``.
        default: the default value.
        help: what it means, with its unit.
        choices: value → one-line meaning, for a choice (or for each item, with ``many``).
        low, high: the closed range of a number (None: unbounded on that side).
        type: ``str``, ``int``, ``float`` or ``bool`` (a switch).
        flag: the CLI flag, when not ``--`` + name with dashes.
        none_below: a number at or below this on the command line means None (e.g. ``--fps
            0`` for "the recording's rate").
        many: a comma list on the command line, a tuple of choices in Python (at least one).
        json: the parameter's key in ``to_json`` (default its name), e.g. ``blend_s``.
        optional: None is allowed (free text or a number that may be left out).
        below: the range's upper end is open (``low <= value < high``).
    """

    name: str
    default: object
    help: str
    choices: Mapping[str, str] | None = None
    low: float | None = None
    high: float | None = None
    type: type = str
    flag: str | None = None
    none_below: float | None = None
    many: bool = False
    json: str | None = None
    optional: bool = False
    below: bool = False

    @property
    def cli_flag(self) -> str:
        """The command-line flag."""
        return self.flag or "--" + self.name.replace("_", "-")

    def check(self, value: object) -> object:
        """``value`` if it is allowed (a ``many`` list as a tuple), else one
        :class:`InputError` line."""
        if value is None and (self.optional or self.none_below is not None):
            return None
        if self.many:
            return self._check_many(value)
        if self.choices is not None:
            if value not in self.choices:
                raise InputError(f"{self.name} must be one of {', '.join(self.choices)}, got {value!r}")
            return value
        if self.type is bool:
            if not isinstance(value, bool):
                raise InputError(f"{self.name} must be true or false, got {value!r}")
            return value
        if self.type is str:
            if not isinstance(value, str):
                raise InputError(f"{self.name} must be text, got {value!r}")
            return value
        ok = isinstance(value, int | float) and not isinstance(value, bool) and math.isfinite(value)
        if self.type is int:
            ok = ok and float(value).is_integer()  # type: ignore[arg-type]
        lo = -math.inf if self.low is None else self.low
        hi = math.inf if self.high is None else self.high
        inside = ok and lo <= value and (value < hi if self.below else value <= hi)  # type: ignore[operator]
        if not inside:
            raise InputError(f"{self.name} must be {self._range()}, got {value!r}")
        return int(value) if self.type is int else value  # type: ignore[call-overload]

    def _check_many(self, value: object) -> tuple:
        items = tuple(x.strip() for x in value.split(",") if x.strip()) if isinstance(value, str) else value
        if not isinstance(items, tuple | list) or not items:
            raise InputError(f"{self.name} must be a list of one or more of {', '.join(self.choices or ())}")
        bad = [x for x in items if self.choices is not None and x not in self.choices]
        if bad:
            allowed = ", ".join(self.choices or ())
            raise InputError(f"{self.name}: unknown {', '.join(map(str, bad))}; choose from {allowed}")
        return tuple(items)

    def _range(self) -> str:
        kind = "a whole number" if self.type is int else "a number"
        lo, hi = _number(self.low), _number(self.high)
        if self.low is not None and self.high is not None:
            return f"at least {lo} and under {hi}" if self.below else f"{lo}–{hi}"
        if self.low is not None:
            return f"{kind} ≥ {lo}"
        if self.high is not None:
            return f"{kind} < {hi}" if self.below else f"{kind} ≤ {hi}"
        return kind

    def describe(self) -> str:
        """The help line: meaning, allowed values and default."""
        if self.choices is not None:
            values = "; ".join(f"{k}: {v}" for k, v in self.choices.items())
            default = ",".join(self.default) if self.many and self.default else self.default  # type: ignore[arg-type]
            return f"{self.help} ({'comma list of ' if self.many else ''}{values}; default {default})"
        if self.type is bool or self.default is None or self.type is str:
            return (
                self.help
                if self.type is not str or self.default is None
                else f"{self.help} (default {self.default})"
            )
        rng = f"{self._range()}, " if self.low is not None or self.high is not None else ""
        return f"{self.help} ({rng}default {_number(self.default)})"


def _number(x: float | None) -> str:
    """A range's end as text: whole numbers in full (100000000, not 1e+08)."""
    if x is None:
        return ""
    return str(int(x)) if float(x).is_integer() and abs(x) < 1e15 else f"{x:g}"


def table(*params: Param) -> dict[str, Param]:
    """Parameters by name, in order."""
    return {p.name: p for p in params}


def check(params: Mapping[str, Param], **values: Any) -> dict[str, Any]:
    """``values`` checked against their table entries (unknown names refused); returns
    them as checked (``many`` lists as tuples)."""
    unknown = [k for k in values if k not in params]
    if unknown:
        raise InputError(f"unknown parameter {', '.join(unknown)}; parameters are {', '.join(params)}")
    return {k: params[k].check(v) for k, v in values.items()}


def options_class(
    name: str,
    params: Mapping[str, Param],
    doc: str,
    extra: Iterable[tuple[str, type, dataclasses.Field]] = (),
    module: str | None = None,
) -> type:
    """A frozen dataclass with one field per parameter of ``params`` (its default the
    table's), then the ``extra`` fields (name, type, field); constructing it validates
    every table field (:meth:`Param.check`), and ``to_json()`` gives every field under its
    JSON name. Its docstring is ``doc`` followed by each parameter's help. A subclass may
    check more in its own ``__post_init__`` after calling this one's."""

    def post_init(self) -> None:
        for p in params.values():
            object.__setattr__(self, p.name, p.check(getattr(self, p.name)))

    def to_json(self) -> dict:
        """A JSON-serialisable dict of every option."""
        out = {}
        for f in dataclasses.fields(self):
            value = getattr(self, f.name)
            key = params[f.name].json or f.name if f.name in params else f.name
            out[key] = list(value) if isinstance(value, tuple) else value
        return out

    fields = [(p.name, _annotation(p), dataclasses.field(default=p.default)) for p in params.values()]
    cls = dataclasses.make_dataclass(
        name,
        [*fields, *extra],
        namespace={"__post_init__": post_init, "to_json": to_json, "PARAMS": params},
        frozen=True,
    )
    cls.__doc__ = f"{doc}\n\n{attributes_doc(params)}"
    if module is not None:
        cls.__module__ = module
    return cls


def _annotation(p: Param) -> object:
    kind = tuple if p.many else p.type
    return kind | None if (p.optional or p.none_below is not None or p.default is None) else kind


def attributes_doc(params: Mapping[str, Param]) -> str:
    """An ``Attributes:`` section of a docstring: each parameter and its help."""
    return "    Attributes:\n" + "\n".join(f"        {p.name}: {p.describe()}" for p in params.values())


def add_arguments(parser: argparse.ArgumentParser, params: Iterable[Param]) -> None:
    """Add one option per parameter: ``choices`` listed in ``--help``, numbers typed, a
    switch whose default is True as ``--no-…`` (stored False), a ``many`` list as comma
    text (checked by the options, not here: one check, one message)."""
    for p in params:
        if p.type is bool:
            action = "store_false" if p.default else "store_true"
            parser.add_argument(p.cli_flag, dest=p.name, action=action, help=p.describe())
        elif p.many:
            default = ",".join(p.default) if p.default else None  # type: ignore[arg-type]
            parser.add_argument(p.cli_flag, dest=p.name, default=default, help=p.describe())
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


def from_namespace(params: Mapping[str, Param], args: argparse.Namespace) -> dict[str, Any]:
    """The values of ``params`` that ``args`` holds (as :func:`add_arguments` added them)."""
    return {name: getattr(args, name) for name in params if hasattr(args, name)}
