"""Declarative parameter tables: validation messages and the command-line options built
from them."""

from __future__ import annotations

import argparse

import pytest
from hypothesis import given
from hypothesis import strategies as st

from mocapdb.core.errors import InputError
from mocapdb.core.params import Param, add_arguments, check, from_namespace, options_class, table
from mocapdb.query import RECONSTRUCT_PARAMS, ReconstructOptions

TABLE = table(
    Param("mode", "a", "a choice", {"a": "first", "b": "second"}),
    Param("k", 3, "a count", low=1, high=9, type=int),
    Param("rate", 10.0, "a rate, Hz", low=1, high=100, type=float, none_below=0, json="rate_hz"),
    Param("fill", True, "do not fill", type=bool, flag="--no-fill"),
    Param("parts", ("x",), "parts", {"x": "the x", "y": "the y"}, many=True),
    Param("share", 0.0, "a share", low=0, high=0.5, below=True, type=float),
)
Options = options_class("Options", TABLE, "Test options.")


def test_valid_values_pass_and_each_bad_one_is_named():
    Options()
    assert Options(rate=None, k=9, mode="b", fill=False, parts="y, x").parts == ("y", "x")
    for bad, message in (
        ({"mode": "c"}, "mode must be one of a, b, got 'c'"),
        ({"k": 0}, "k must be 1–9, got 0"),
        ({"k": 2.5}, "k must be 1–9, got 2.5"),
        ({"rate": float("nan")}, "rate must be 1–100, got nan"),
        ({"fill": "yes"}, "fill must be true or false"),
        ({"parts": "x,z"}, "parts: unknown z; choose from x, y"),
        ({"parts": ""}, "parts must be a list of one or more of x, y"),
        ({"share": 0.5}, "share must be at least 0 and under 0.5, got 0.5"),
    ):
        with pytest.raises(InputError, match=message):
            Options(**bad)
        with pytest.raises(InputError, match=message):
            check(TABLE, **bad)
    with pytest.raises(InputError, match="unknown parameter colour"):
        check(TABLE, colour="red")


def test_options_json_names_every_field_once():
    got = Options(k=2, parts=("x", "y")).to_json()
    assert got == {"mode": "a", "k": 2, "rate_hz": 10.0, "fill": True, "parts": ["x", "y"], "share": 0.0}
    assert Options(k=2.0).k == 2 and isinstance(Options(k=2.0).k, int)  # a whole number, as an int
    assert "k: a count (1–9, default 3)" in Options.__doc__


@given(st.floats(allow_nan=False, allow_infinity=True))
def test_a_number_is_accepted_exactly_inside_its_range(x: float):
    p = Param("v", 1.0, "v", low=-2.0, high=5.0, type=float)
    if -2.0 <= x <= 5.0:
        p.check(x)
    else:
        with pytest.raises(InputError):
            p.check(x)


def test_the_command_line_follows_the_table():
    parser = argparse.ArgumentParser()
    add_arguments(parser, TABLE.values())
    defaults = {"mode": "a", "k": 3, "rate": 10.0, "fill": True, "parts": "x", "share": 0.0}
    assert vars(parser.parse_args([])) == defaults
    got = vars(parser.parse_args(["--mode", "b", "--k", "4", "--rate", "0", "--no-fill", "--parts", "x,y"]))
    assert got == {**defaults, "mode": "b", "k": 4, "rate": None, "fill": False, "parts": "x,y"}
    assert Options(**from_namespace(TABLE, parser.parse_args(["--parts", "y"]))).parts == ("y",)
    with pytest.raises(SystemExit):
        parser.parse_args(["--mode", "c"])
    text = parser.format_help()
    assert "a: first; b: second" in text and "1–9" in text


def test_reconstruct_options_defaults_are_the_tables():
    opts = ReconstructOptions()
    assert all(getattr(opts, n) == p.default for n, p in RECONSTRUCT_PARAMS.items())
    with pytest.raises(InputError, match="k must be 1–20, got 0"):
        ReconstructOptions(k=0)
    with pytest.raises(InputError, match="warp must be one of linear, dtw"):
        ReconstructOptions(warp="cubic")
