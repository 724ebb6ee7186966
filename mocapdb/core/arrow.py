"""Numbers between numpy and Arrow without pyarrow's own conversions.

Why by hand: pyarrow's ``pa.array``, ``Array.to_numpy`` and ``np.asarray(array)`` import
pandas on their first call when it is installed (to check for pandas objects), 0.2 s of
every command that reads a recording or builds an Arrow column, a fifth of a 60-s
reconstruction from the command line (``benchmarks/cli_startup.py``). For the fixed-width
numbers we exchange (integers and floats, no nulls) both directions are the values
buffer itself, zero-copy, and text is its offsets and UTF-8 bytes; anything else takes
pyarrow's path. Tested against pyarrow's conversions (``tests/test_arrow.py``).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    import pyarrow as pa

__all__ = ["array_of", "from_numpy", "strings", "to_numpy"]


def _numpy_dtype(t: pa.DataType) -> np.dtype | None:
    """The numpy dtype of a fixed-width integer or floating Arrow type, else None."""
    import pyarrow as pa

    if pa.types.is_floating(t):
        return np.dtype(f"<f{t.bit_width // 8}")
    if pa.types.is_signed_integer(t):
        return np.dtype(f"<i{t.bit_width // 8}")
    if pa.types.is_unsigned_integer(t):
        return np.dtype(f"<u{t.bit_width // 8}")
    return None


def to_numpy(col: pa.Array | pa.ChunkedArray) -> np.ndarray:
    """The values of an Arrow column as numpy: integers and floats without nulls as a
    read-only view of the values buffer (one chunk; several are combined first), floats
    with nulls as a copy with NaN there; other types (and integers with nulls, which
    become float64 with NaN) as ``to_numpy(zero_copy_only=False)`` gives them."""
    import pyarrow as pa

    arr = col.combine_chunks() if isinstance(col, pa.ChunkedArray) else col
    dtype = _numpy_dtype(arr.type)
    if dtype is None or (arr.null_count and dtype.kind != "f"):
        return arr.to_numpy(zero_copy_only=False)
    validity, data = arr.buffers()[:2]
    n = len(arr)
    if n == 0:
        return np.zeros(0, dtype=dtype)
    values = np.frombuffer(data, dtype=dtype, count=n, offset=arr.offset * dtype.itemsize)
    if not arr.null_count:
        values.flags.writeable = False  # Arrow's memory, maybe shared: never written through
        return values
    bits = np.unpackbits(np.frombuffer(validity, dtype=np.uint8), bitorder="little")
    out = values.copy()
    out[bits[arr.offset : arr.offset + n] == 0] = np.nan
    return out


def from_numpy(
    values: np.ndarray, type: pa.DataType | None = None, null: np.ndarray | None = None
) -> pa.Array:
    """A 1-D numpy array of integers or floats as an Arrow array of ``type`` (default
    the array's own), sharing its memory when no conversion is needed; null where the
    boolean ``null`` (same length) is true."""
    import pyarrow as pa

    values = np.asarray(values)
    if values.ndim != 1:
        raise ValueError(f"need a 1-D array, got shape {values.shape}")
    if type is None:
        type = pa.from_numpy_dtype(values.dtype)
    dtype = _numpy_dtype(type)
    if dtype is None:
        raise TypeError(f"only integer and floating Arrow types, not {type}")
    values = np.ascontiguousarray(values, dtype=dtype)
    validity = None
    if null is not None and np.any(null):
        validity = pa.py_buffer(np.packbits(~np.asarray(null, dtype=bool), bitorder="little"))
    return pa.Array.from_buffers(type, values.size, [validity, pa.py_buffer(values)])


def strings(values: Sequence[str]) -> pa.StringArray:
    """Python strings as an Arrow string array (no nulls)."""
    import pyarrow as pa

    encoded = [v.encode("utf-8") for v in values]
    offsets = np.zeros(len(encoded) + 1, dtype=np.int32)
    np.cumsum([len(b) for b in encoded], out=offsets[1:])
    return pa.Array.from_buffers(
        pa.string(), len(encoded), [None, pa.py_buffer(offsets), pa.py_buffer(b"".join(encoded))]
    )


def array_of(values: Sequence[object], type: pa.DataType) -> pa.Array:
    """Python values as an Arrow array of ``type``: text and fixed-width numbers without
    pyarrow's conversion, anything else with it."""
    import pyarrow as pa

    if pa.types.is_string(type) and all(isinstance(v, str) for v in values):
        return strings(values)  # type: ignore[arg-type]
    dtype = _numpy_dtype(type)
    numbers = int | float if dtype is not None and dtype.kind == "f" else int
    if dtype is not None and all(isinstance(v, numbers) for v in values):
        return from_numpy(np.asarray(values, dtype=dtype), type)
    return pa.array(list(values), type)
