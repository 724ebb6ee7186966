"""numpy ↔ Arrow without pyarrow's conversions (mocapdb.core.arrow), against pyarrow's own."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pyarrow as pa
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from mocapdb.core.arrow import array_of, from_numpy, strings, to_numpy

NUMERIC = [pa.int8(), pa.int32(), pa.int64(), pa.uint16(), pa.uint64(), pa.float32(), pa.float64()]


@settings(deadline=None)
@given(
    st.sampled_from(NUMERIC),
    st.lists(st.one_of(st.none(), st.integers(0, 100)), max_size=40),
    st.integers(0, 5),
    st.integers(1, 3),
)
def test_to_numpy_is_pyarrows(type, values, cut, chunks):
    """Nulls, a sliced array (a non-zero offset) and several chunks included."""
    arr = pa.array(values, type)[cut:]
    col = pa.chunked_array([arr] * chunks, type)
    for x in (arr, col):
        want = x.to_numpy(zero_copy_only=False)
        got = to_numpy(x)
        np.testing.assert_array_equal(got, want)
        assert got.dtype == want.dtype


def test_to_numpy_is_a_view_without_nulls_and_falls_back_for_other_types():
    arr = pa.array(np.arange(10.0))
    view = to_numpy(arr[3:])
    assert not view.flags.writeable and view.base is not None
    np.testing.assert_array_equal(view, np.arange(3.0, 10.0))
    np.testing.assert_array_equal(to_numpy(pa.array(["a", "b"])), np.array(["a", "b"], dtype=object))
    np.testing.assert_array_equal(to_numpy(pa.array([True, None, False])), [True, None, False])


@given(st.sampled_from(NUMERIC), st.lists(st.integers(0, 100), max_size=30))
def test_from_numpy_is_pa_array(type, values):
    dtype = np.dtype(type.to_pandas_dtype())
    got = from_numpy(np.asarray(values, dtype=dtype), type)
    assert got.equals(pa.array(values, type))
    assert from_numpy(np.asarray(values, dtype=dtype)).type == type


def test_from_numpy_refuses_what_it_cannot_hold():
    with pytest.raises(ValueError, match="1-D"):
        from_numpy(np.zeros((2, 2)))
    with pytest.raises(TypeError, match="integer and floating"):
        from_numpy(np.zeros(2), pa.string())


@given(st.lists(st.text(max_size=8), max_size=20))
def test_strings_is_pa_array(values):
    got = strings(values)
    assert got.equals(pa.array(values, pa.string()))
    assert got.to_pylist() == values


def test_array_of_takes_pyarrows_path_for_the_rest():
    assert array_of(["x", "y"], pa.string()).equals(pa.array(["x", "y"]))
    assert array_of([1, 2], pa.float64()).equals(pa.array([1.0, 2.0]))
    assert array_of([1, 2], pa.int64()).equals(pa.array([1, 2]))
    assert array_of([1.5], pa.int64()).equals(pa.array([1.5], pa.int64()))  # whatever pyarrow does
    assert array_of(["x", None], pa.string()).equals(pa.array(["x", None]))


def test_none_of_it_loads_pandas():
    code = (
        "import sys, numpy as np\n"
        "from mocapdb.core.arrow import array_of, from_numpy, strings, to_numpy\n"
        "a = from_numpy(np.arange(5.0)); to_numpy(a); to_numpy(a.slice(1))\n"
        "strings(['a', 'b']); array_of([1, 2], a.type)\n"
        "print('pandas' in sys.modules)\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"


@given(st.lists(st.tuples(st.integers(0, 9), st.booleans()), max_size=40), st.integers(0, 3))
def test_from_numpy_with_nulls_is_pa_array_with_a_mask(pairs, cut):
    values = np.array([v for v, _ in pairs], dtype=np.int64)[cut:]
    null = np.array([n for _, n in pairs], dtype=bool)[cut:]
    got = from_numpy(values, pa.int64(), null=null)
    assert got.equals(pa.array(values, pa.int64(), mask=null))
    assert got.null_count == int(null.sum())
    ids = strings(["s0", "s1", "s2", "s3", "s4", "s5", "s6", "s7", "s8", "s9"])
    assert ids.take(got).to_pylist() == [None if n else f"s{v}" for v, n in zip(values, null, strict=True)]
