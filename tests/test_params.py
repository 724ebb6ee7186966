"""Declarative parameter tables: validation messages and the command-line options built
from them."""

from __future__ import annotations

import argparse

import pytest
from hypothesis import given
from hypothesis import strategies as st

from mocapdb.core.errors import InputError
from mocapdb.core.params import Param, add_arguments, validate
from mocapdb.query import RECONSTRUCT_PARAMS, ReconstructOptions

TABLE = (
    Param("mode", "a", "a choice", {"a": "first", "b": "second"}),
    Param("k", 3, "a count", low=1, high=9, type=int),
    Param("rate", 10.0, "a rate, Hz", low=1, high=100, type=float, none_below=0),
    Param("fill", True, "do not fill", type=bool, flag="--no-fill"),
)


class Values:
    def __init__(self, **kw):
        self.__dict__.update({p.name: p.default for p in TABLE} | kw)


def test_valid_values_pass_and_each_bad_one_is_named():
    validate(TABLE, Values())
    validate(TABLE, Values(rate=None, k=9, mode="b", fill=False))
    for bad, message in (
        (Values(mode="c"), "mode must be one of a, b, got 'c'"),
        (Values(k=0), "k must be 1–9, got 0"),
        (Values(k=2.5), "k must be 1–9, got 2.5"),
        (Values(rate=float("nan")), "rate must be 1–100, got nan"),
        (Values(fill="yes"), "fill must be true or false"),
    ):
        with pytest.raises(InputError, match=message):
            validate(TABLE, bad)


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
    add_arguments(parser, TABLE)
    assert vars(parser.parse_args([])) == {"mode": "a", "k": 3, "rate": 10.0, "fill": True}
    got = vars(parser.parse_args(["--mode", "b", "--k", "4", "--rate", "0", "--no-fill"]))
    assert got == {"mode": "b", "k": 4, "rate": None, "fill": False}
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
