"""The library's table layouts: the schema of each table in each library format, and
conversions between the flat rows ingest builds and the stored layout."""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np
import pyarrow as pa

from ..core.arrow import to_numpy
from ..core.errors import LibraryError
from ..core.skeleton import BONES

TABLES: tuple[str, ...] = ("frames", "segments", "clips")  # written in this order


#: Library layout written by this version: 2 names per-bone columns and types timestamps;
#: 1 (flat lists, string timestamps) is still read and written in its own layout.
FORMAT = 2


FORMATS: tuple[int, ...] = (1, 2)


PARTITIONS = {"clips": None, "frames": ["condition"], "segments": ["condition"]}


#: The columns that identify a row of each table.
CONTENT_KEYS = {"clips": ["clip_id"], "frames": ["clip_id", "frame"], "segments": ["segment_id"]}


def f64_list() -> pa.DataType:
    return pa.list_(pa.float64())


def f32_list() -> pa.DataType:
    return pa.list_(pa.float32())


SCHEMAS_V1: dict[str, pa.Schema] = {
    "clips": pa.schema(
        [
            ("clip_id", pa.string()),
            ("path", pa.string()),
            ("sha256", pa.string()),
            ("subject", pa.string()),
            ("condition", pa.string()),
            ("stroke", pa.string()),
            ("rig", pa.string()),
            ("fps", pa.float64()),
            ("frames", pa.int64()),
            ("scale", pa.float64()),
            ("bone_lengths", f64_list()),
            ("offsets", f64_list()),
            ("alignment", f64_list()),
            ("params", pa.string()),
            ("ingest_id", pa.string()),
            ("ingested_at", pa.string()),
        ]
    ),
    "frames": pa.schema(
        [
            ("clip_id", pa.string()),
            ("condition", pa.string()),
            ("frame", pa.int32()),
            ("t", pa.float64()),
            ("rotations", f64_list()),
            ("positions", f32_list()),
            ("root", f64_list()),
        ]
    ),
    "segments": pa.schema(
        [
            ("segment_id", pa.string()),
            ("clip_id", pa.string()),
            ("subject", pa.string()),
            ("condition", pa.string()),
            ("stroke", pa.string()),
            ("part", pa.string()),
            ("index", pa.int32()),
            ("start_frame", pa.int32()),
            ("stop_frame", pa.int32()),
            ("t0", pa.float64()),
            ("duration", pa.float64()),
            ("confidence", pa.float64()),
            ("features", f32_list()),
            ("gyro", f32_list()),
            ("gyro_rate", pa.float64()),
            ("init_rotation", f64_list()),
            ("init_trunk", f64_list()),
        ]
    ),
}


if TYPE_CHECKING:  # imported where a table is written: reads need no deltalake
    from deltalake import WriterProperties


def writer_properties(schema: pa.Schema) -> WriterProperties:
    """Parquet settings of a table's data files: dictionary encoding for its text columns
    only. (On by default, it made the frames table's quaternions 30 % larger and their
    writing 2.4 times slower: no two floats repeat.)"""
    from deltalake import ColumnProperties, WriterProperties

    text = [f.name for f in schema if pa.types.is_string(f.type)]
    return WriterProperties(
        default_column_properties=ColumnProperties(dictionary_enabled=False),
        column_properties={name: ColumnProperties(dictionary_enabled=True) for name in text},
    )


def _per_bone(item: pa.DataType) -> pa.DataType:
    return pa.struct([(b, item) for b in BONES])


#: Format 2: per-bone columns are structs with one field per bone (fixed-size lists:
#: rotations w, x, y, z; positions proximal x, y, z then distal x, y, z, m; offsets x, y,
#: z, m), quaternions and points are fixed-size lists, ``ingested_at`` a UTC timestamp.
#: ``features`` and ``gyro`` stay variable lists (the feature vector of the spec; gyro
#: samples x, y, z interleaved, rad/s).
_NAMED = {
    "clips": {
        "bone_lengths": _per_bone(pa.float64()),
        "offsets": _per_bone(pa.list_(pa.float64(), 3)),
        "alignment": pa.list_(pa.float64(), 4),
        "ingested_at": pa.timestamp("us", tz="UTC"),
    },
    "frames": {
        "rotations": _per_bone(pa.list_(pa.float64(), 4)),
        "positions": _per_bone(pa.list_(pa.float32(), 6)),
        "root": pa.list_(pa.float64(), 3),
    },
    "segments": {"init_rotation": pa.list_(pa.float64(), 4), "init_trunk": pa.list_(pa.float64(), 4)},
}


#: Columns format 2 adds: a sensor-only segment's accelerometer samples (m/s², the
#: sensor's bone frame, x, y, z interleaved), empty for a segment of a motion clip.
_ADDED = {"segments": [("acc", f32_list())], "frames": [], "clips": []}


SCHEMAS: dict[str, pa.Schema] = {
    name: pa.schema([(f.name, _NAMED[name].get(f.name, f.type)) for f in schema] + _ADDED[name])
    for name, schema in SCHEMAS_V1.items()
}


SCHEMAS_BY_FORMAT: dict[int, dict[str, pa.Schema]] = {1: SCHEMAS_V1, 2: SCHEMAS}


#: Values per frame of the ``rotations`` column: 14 bones × (w, x, y, z).
FRAME_WIDTH = 4 * len(BONES)


def _fixed(values: np.ndarray, target: pa.DataType) -> pa.FixedSizeListArray:
    """(n, w) values → a fixed-size-list column of type ``target``."""
    flat = pa.array(np.ascontiguousarray(values).ravel(), type=target.value_type)
    return pa.FixedSizeListArray.from_arrays(flat, target.list_size)


def _named(column: pa.Array, target: pa.DataType) -> pa.Array:
    """A flat list column in the named layout ``target``: a fixed-size list, or a struct of
    one field per bone (each a fixed-size list or a scalar)."""
    if pa.types.is_fixed_size_list(target):
        return _fixed(np.asarray(column.flatten()).reshape(len(column), target.list_size), target)
    item = target.field(0).type
    width = item.list_size if pa.types.is_fixed_size_list(item) else 1
    values = np.asarray(column.flatten()).reshape(len(column), len(BONES), width)
    children = [
        _fixed(values[:, b], item) if width > 1 else pa.array(values[:, b, 0], type=item)
        for b in range(len(BONES))
    ]
    return pa.StructArray.from_arrays(children, fields=list(target))


def conform(table: pa.Table, name: str, format: int = FORMAT) -> pa.Table:
    """``table`` (rows of table ``name`` as ingest builds them: flat lists, UTC
    timestamps) in the layout of library ``format``."""
    schema = SCHEMAS_BY_FORMAT[format][name]
    for col, kind in _ADDED[name]:  # rows built without an added column hold it empty
        if col in schema.names and col not in table.column_names:
            table = table.append_column(col, pa.array([[]] * len(table), type=kind))
    table = table.select(schema.names)
    for col, target in _NAMED[name].items():
        current = table.column(col).combine_chunks()
        if pa.types.is_timestamp(current.type) and format < 2:  # format 1: ISO text
            current = pa.array([d.isoformat(timespec="seconds") for d in current.to_pylist()], pa.string())
        elif format >= 2 and not pa.types.is_timestamp(target) and current.type != target:
            current = _named(current, target)
        table = table.set_column(table.schema.get_field_index(col), col, current)
    return table.cast(schema)


def flat_values(col: pa.Array) -> np.ndarray:
    """Every value of a list, fixed-size-list or per-bone struct column, row by row (the
    same numbers whichever library format holds them)."""
    if pa.types.is_struct(col.type):  # one field per bone, in bone order
        parts = [flat_values(col.field(i)).reshape(len(col), -1) for i in range(col.type.num_fields)]
        return np.concatenate(parts, axis=1).ravel() if parts else np.zeros(0)
    if (
        pa.types.is_list(col.type)
        or pa.types.is_fixed_size_list(col.type)
        or pa.types.is_large_list(col.type)
    ):
        return to_numpy(col.flatten())
    return to_numpy(col)


def list_column(table: pa.Table, name: str, width: int) -> np.ndarray:
    """A list column of equal-length rows as a 2-D array (rows, width); per-bone struct
    columns (format 2) give their bones' values in bone order."""
    col = table.column(name).combine_chunks()
    values = flat_values(col)
    if values.size != len(table) * width:
        raise LibraryError(f"column {name!r} does not hold {width} values per row")
    return values.reshape(len(table), width)


def fixed_list_array(values: np.ndarray, dtype: pa.DataType) -> pa.ListArray:
    """(n, w) → a list<dtype> Arrow column of n rows of w values, without a Python loop."""
    n, w = values.shape
    offsets = pa.array(np.arange(0, (n + 1) * w, w, dtype=np.int32))
    return pa.ListArray.from_arrays(offsets, pa.array(values.ravel(), type=dtype))


def ragged_list_array(rows: Sequence[np.ndarray], dtype: pa.DataType) -> pa.ListArray:
    """Rows of varying length → a list<dtype> Arrow column."""
    lengths = np.fromiter((r.size for r in rows), dtype=np.int64, count=len(rows))
    offsets = pa.array(np.concatenate([[0], np.cumsum(lengths)]).astype(np.int32))
    flat = np.concatenate([np.ravel(r) for r in rows]) if len(rows) else np.zeros(0)
    return pa.ListArray.from_arrays(offsets, pa.array(flat, type=dtype))
