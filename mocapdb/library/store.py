"""The versioned motion library: Delta Lake tables, library versions, tags, verify.

Layout of a library directory::

    LIB/clips/      Delta table: one row per ingested file
    LIB/frames/     Delta table: per clip and frame, the 14 global bone rotations (swim
                    frame, w-first quaternions, flattened) and joint positions (m)
    LIB/segments/   Delta table: per stroke/kick segment, its features, simulated gyro and
                    the initial poses reconstruction needs
    LIB/indexes/    faiss indexes and their manifest (see :mod:`mocapdb.library.index`)
    LIB/_mocapdb/   library.json (format, feature spec), versions/NNNNNN.json, tags.json,
                    lock

Tables are plain Delta Lake on Parquet, readable by DuckDB, Polars or Spark; ``frames`` and
``segments`` are partitioned by ``condition``. Delta commits one table at a time, so a
**library version** is a record naming the version of each table: an ingest appends to
the tables and then writes the next record with an exclusive create — that write is the
commit point. Readers resolve a library version (latest by default, or pinned by number
or tag) to table versions, so they never see segments without their frames. An ingest
killed before its record leaves the tables ahead of the last record; the next writer
restores them to it before writing. Writers hold an exclusive lock for the whole commit,
so two ingests at once land one after the other (or the second fails cleanly on the
lock timeout).
"""

from __future__ import annotations

import bisect
import json
import os
import re
import warnings
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass, field, fields
from datetime import UTC, datetime
from pathlib import Path
from urllib.parse import unquote

import numpy as np
import pyarrow as pa
import pyarrow.compute as pc
from deltalake import ColumnProperties, CommitProperties, DeltaTable, WriterProperties, write_deltalake
from filelock import FileLock, Timeout
from numpy.typing import NDArray

from ..core.arrow import array_of, from_numpy, strings, to_numpy
from ..core.atomic import atomic_write_text
from ..core.errors import InputError
from ..core.skeleton import BONES
from ..signals.features import FeatureSpec

__all__ = [
    "FRAME_WIDTH",
    "SCHEMAS",
    "TABLES",
    "LibraryError",
    "SegmentRow",
    "SegmentTable",
    "Store",
    "VersionRecord",
    "check_name",
    "conform",
    "fixed_list_array",
    "flat_values",
    "list_column",
]

TABLES: tuple[str, ...] = ("frames", "segments", "clips")  # written in this order
#: Library layout written by this version: 2 names per-bone columns and types timestamps;
#: 1 (flat lists, string timestamps) is still read and written in its own layout.
_FORMAT = 2
FORMATS: tuple[int, ...] = (1, 2)
_PARTITIONS = {"clips": None, "frames": ["condition"], "segments": ["condition"]}
#: The columns that identify a row of each table.
CONTENT_KEYS = {"clips": ["clip_id"], "frames": ["clip_id", "frame"], "segments": ["segment_id"]}


class LibraryError(InputError):
    """A library that is missing, corrupt, busy, or asked for a version it does not have."""


@dataclass(frozen=True, eq=False)
class TableFiles:
    """The data files of one version of a table, as its Delta log lists them, each with
    its partition values (column → text, from its hive-style directories), and the
    table's schema, of the library at ``library``."""

    name: str
    files: tuple[tuple[str, dict[str, str]], ...]
    schema: pa.Schema
    library: Path

    def count_rows(self) -> int:
        """Rows in all the files (from their footers)."""
        import pyarrow.parquet as pq

        return sum(pq.ParquetFile(f).metadata.num_rows for f, _ in self.files)

    def read(self, columns: Sequence[str] | None = None, where: dict[str, object] | None = None) -> pa.Table:
        """``columns`` (default all) of the rows whose columns equal the values of
        ``where`` (a value that is a list, set or tuple: any of them), in the table's
        schema; files and row groups that cannot hold such rows (by their partition values
        and column statistics) are not read. A data file found damaged only now, when it
        is read, is one :class:`LibraryError` line naming it."""
        want = pa.schema([self.schema.field(c) for c in (columns or self.schema.names)])
        keys = {
            c: sorted(set(v)) if isinstance(v, list | set | tuple | frozenset) else [v]
            for c, v in (where or {}).items()
        }
        parts = []
        for path, partition in self.files:
            try:
                part = self._read_file(path, partition, want, keys)
            except (OSError, pa.ArrowException) as exc:
                first = (str(exc).strip().splitlines() or [type(exc).__name__])[0]
                raise LibraryError(
                    f"table {self.name} cannot be read ({Path(path).name}: {first[:300]})", self.library
                ) from None
            if part is not None:
                parts.append(part)
        return pa.concat_tables(parts) if parts else want.empty_table()

    def _read_file(
        self,
        path: str,
        partition: dict[str, str],
        want: pa.Schema,
        keys: dict[str, list],
    ) -> pa.Table | None:
        """The rows of one data file that :meth:`read` asks for: the columns of ``want``,
        each column of ``keys`` equal to one of its (sorted) values (None: the file cannot
        hold any)."""
        import pyarrow.parquet as pq

        if any(c in partition and partition[c] not in {str(v) for v in vs} for c, vs in keys.items()):
            return None
        pf = pq.ParquetFile(path)
        stored = {c: vs for c, vs in keys.items() if c not in partition}
        groups = _row_groups_holding(pf, stored)
        if not groups:
            return None
        names = set(pf.schema_arrow.names)
        read = [c for c in dict.fromkeys([*want.names, *stored]) if c in names]
        t = pf.read_row_groups(groups, columns=read)
        if stored:
            keep = [
                pc.is_in(t.column(c), value_set=array_of(vs, t.schema.field(c).type))
                if c in names
                else pa.nulls(t.num_rows, pa.bool_())  # a column the file lacks is null: no match
                for c, vs in stored.items()
            ]
            mask = keep[0]
            for k in keep[1:]:
                mask = pc.and_kleene(mask, k)
            t = t.filter(mask)
        every = from_numpy(np.zeros(t.num_rows, dtype=np.int32))
        cols = [
            strings([partition[f.name]]).take(every)
            if f.name in partition
            else t.column(f.name)
            if f.name in names
            else pa.nulls(t.num_rows, f.type)
            for f in want
        ]
        return pa.Table.from_arrays(cols, names=want.names).cast(want)


def _row_groups_holding(pf, keys: dict[str, list]) -> list[int]:
    """The row groups of Parquet file ``pf`` whose column statistics (min and max) allow
    a row with each column of ``keys`` equal to one of its values (sorted); a column
    without statistics, or whose values are not of its statistics' type, rules none out."""
    meta = pf.metadata
    leaf = {meta.schema.column(j).path: j for j in range(meta.num_columns)}
    out = []
    for i in range(meta.num_row_groups):
        group = meta.row_group(i)
        possible = True
        for c, values in keys.items():
            stats = group.column(leaf[c]).statistics if c in leaf else None
            if stats is None or not stats.has_min_max or not values:
                continue
            if not all(type(v) is type(stats.min) for v in values):
                continue
            at = bisect.bisect_left(values, stats.min)  # the first value ≥ min; is it ≤ max?
            if at == len(values) or values[at] > stats.max:
                possible = False
                break
        if possible:
            out.append(i)
    return out


def _f64_list() -> pa.DataType:
    return pa.list_(pa.float64())


def _f32_list() -> pa.DataType:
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
            ("bone_lengths", _f64_list()),
            ("offsets", _f64_list()),
            ("alignment", _f64_list()),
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
            ("rotations", _f64_list()),
            ("positions", _f32_list()),
            ("root", _f64_list()),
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
            ("features", _f32_list()),
            ("gyro", _f32_list()),
            ("gyro_rate", pa.float64()),
            ("init_rotation", _f64_list()),
            ("init_trunk", _f64_list()),
        ]
    ),
}


def _writer_properties(schema: pa.Schema) -> WriterProperties:
    """Parquet settings of a table's data files: dictionary encoding for its text columns
    only. (On by default, it made the frames table's quaternions 30 % larger and their
    writing 2.4 times slower: no two floats repeat.)"""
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
_ADDED = {"segments": [("acc", _f32_list())], "frames": [], "clips": []}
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


def conform(table: pa.Table, name: str, format: int = _FORMAT) -> pa.Table:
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


def _ragged_list_array(rows: Sequence[np.ndarray], dtype: pa.DataType) -> pa.ListArray:
    """Rows of varying length → a list<dtype> Arrow column."""
    lengths = np.fromiter((r.size for r in rows), dtype=np.int64, count=len(rows))
    offsets = pa.array(np.concatenate([[0], np.cumsum(lengths)]).astype(np.int32))
    flat = np.concatenate([np.ravel(r) for r in rows]) if len(rows) else np.zeros(0)
    return pa.ListArray.from_arrays(offsets, pa.array(flat, type=dtype))


@dataclass(frozen=True, eq=False)
class SegmentTable:
    """Rows of the ``segments`` table, column by column (n rows): what ingest and
    :mod:`mocapdb.ingest.grow` add to a library. Strings are sequences of n, numbers arrays of n;
    ``features`` (n, dim) raw feature vectors; ``gyro`` n arrays (m, 3), the segment's
    driving gyro in the bone frame, rad/s (empty for a segment with no motion of its
    own); ``init_rotation`` and ``init_trunk`` (n, 4) the driven bone's and the trunk's
    global rotations at the segment's first frame (w-first, swim frame); ``acc`` n arrays
    (m, 3), a sensor-only segment's accelerometer in the bone frame, m/s² (None: none)."""

    segment_id: Sequence[str]
    clip_id: Sequence[str]
    subject: Sequence[str]
    condition: Sequence[str]
    stroke: Sequence[str]
    part: Sequence[str]
    index: NDArray[np.int64]
    start_frame: NDArray[np.int64]
    stop_frame: NDArray[np.int64]
    t0: NDArray[np.float64]
    duration: NDArray[np.float64]
    confidence: NDArray[np.float64]
    features: NDArray[np.float32]
    gyro: Sequence[np.ndarray]
    gyro_rate: NDArray[np.float64]
    init_rotation: NDArray[np.float64]
    init_trunk: NDArray[np.float64]
    acc: Sequence[np.ndarray] | None = None

    def __len__(self) -> int:
        return len(self.segment_id)

    def to_arrow(self) -> pa.Table:
        """The rows as an Arrow table of the ``segments`` schema."""
        schema = SCHEMAS_V1["segments"]  # the flat layout ingest builds; the store conforms it
        cols: dict[str, pa.Array] = {}
        for f in fields(self):
            value = getattr(self, f.name)
            if f.name == "acc":
                empty = [np.zeros(0, np.float32)] * len(self)
                cols["acc"] = _ragged_list_array(empty if value is None else value, pa.float32())
                continue
            kind = schema.field(f.name).type
            if f.name in ("features", "init_rotation", "init_trunk"):
                cols[f.name] = fixed_list_array(np.asarray(value), kind.value_type)
            elif f.name == "gyro":
                cols[f.name] = _ragged_list_array(value, kind.value_type)
            else:
                cols[f.name] = pa.array(value, type=kind)
        names = [*schema.names, "acc"]
        return pa.table(cols).select(names).cast(pa.schema([*schema, pa.field("acc", _f32_list())]))


@dataclass(frozen=True, eq=False)
class SegmentRow:
    """One library segment, as matching and reconstruction read it: where it lies
    (clip, frames ``start_frame`` to ``stop_frame``, ``duration`` s), what it is (part,
    condition, stroke, subject), and the initial poses ``init_rotation`` and
    ``init_trunk`` (4,) of the driven bone and the trunk (w-first, swim frame). ``features``
    (dim,) is read only when asked for."""

    segment_id: str
    clip_id: str
    subject: str
    condition: str
    stroke: str
    part: str
    start_frame: int
    stop_frame: int
    duration: float
    gyro_rate: float
    init_rotation: np.ndarray
    init_trunk: np.ndarray
    features: np.ndarray | None = None

    #: Columns a row is built from (``features`` optional).
    COLUMNS = (
        "segment_id",
        "clip_id",
        "subject",
        "condition",
        "stroke",
        "part",
        "start_frame",
        "stop_frame",
        "duration",
        "gyro_rate",
        "init_rotation",
        "init_trunk",
    )

    @classmethod
    def from_arrow(cls, table: pa.Table, dim: int | None = None) -> list[SegmentRow]:
        """The rows of ``table`` (at least :attr:`COLUMNS`; ``features`` of ``dim`` values
        too when present and ``dim`` is given)."""
        init = list_column(table, "init_rotation", 4)
        trunk = list_column(table, "init_trunk", 4)
        feats = (
            list_column(table, "features", dim)
            if dim is not None and "features" in table.column_names
            else None
        )
        plain = table.select([c for c in cls.COLUMNS if c not in ("init_rotation", "init_trunk")]).to_pylist()
        return [
            cls(**r, init_rotation=init[i], init_trunk=trunk[i], features=None if feats is None else feats[i])
            for i, r in enumerate(plain)
        ]


@dataclass(frozen=True)
class VersionRecord:
    """One library version: the version of each table, and what the commit added."""

    version: int
    tables: dict[str, int]
    time: str
    added: dict = field(default_factory=dict)
    note: str = ""
    rows: dict[str, int] | None = None  #: rows of each table at this version (None: not recorded)

    def to_json(self) -> dict:
        """A JSON-serialisable dict."""
        out = {
            "version": self.version,
            "tables": self.tables,
            "time": self.time,
            "added": self.added,
            "note": self.note,
        }
        if self.rows is not None:
            out["rows"] = self.rows
        return out

    @classmethod
    def from_json(cls, d: dict) -> VersionRecord:
        """The record stored by :meth:`to_json` (``KeyError``/``TypeError``/``ValueError``
        if it is not one)."""
        tables = {str(k): int(v) for k, v in d["tables"].items()}
        if set(tables) != set(TABLES):
            raise ValueError("tables")
        rows = d.get("rows")
        return cls(
            int(d["version"]),
            tables,
            str(d["time"]),
            dict(d.get("added", {})),
            str(d.get("note", "")),
            None if rows is None else {str(k): int(v) for k, v in rows.items()},
        )


#: What a subject id or a tag may be: 1–64 letters, digits, '.', '_' or '-', not starting
#: with '.' or '-' (so no path, no control or direction characters, no option lookalike).
NAME = re.compile(r"[A-Za-z0-9_][A-Za-z0-9._-]{0,63}")


def check_name(what: str, name: object, where: str | Path | None = None) -> str:
    """``name`` if it is a valid subject id or tag (:data:`NAME`), else one clear error."""
    if not isinstance(name, str) or not NAME.fullmatch(name):
        shown = repr(name) if len(repr(name)) <= 40 else repr(name)[:37] + "..."
        raise LibraryError(
            f"bad {what} {shown}: use 1–64 letters, digits, '.', '_' or '-', starting with a letter or digit",
            where,
        )
    return name


def _commit_metadata(version: int, note: str, added: dict) -> CommitProperties:
    """What a Delta commit of library version ``version`` says of itself (``DeltaTable.history()``)."""
    what = {k: added[k] for k in ("subject", "condition", "stroke", "clips") if k in added}
    return CommitProperties(
        custom_metadata={
            "mocapdb.library_version": str(version),
            "mocapdb.note": note,
            "mocapdb.added": json.dumps(what),
        }
    )


def _now() -> str:
    return datetime.now(UTC).isoformat(timespec="seconds")


def _write_json_atomic(path: Path, data: dict, exclusive: bool = False) -> None:
    """Write JSON atomically; ``exclusive`` raises ``FileExistsError`` if ``path`` exists
    (the temporary file is hard-linked into place: an atomic create-if-absent)."""
    text = json.dumps(data, indent=1)
    if not exclusive:
        atomic_write_text(path, text)
        return
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    tmp.write_text(text)
    try:
        os.link(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)


class Store:
    """A library directory (see the module doc). Use :meth:`create` or :meth:`open`."""

    def __init__(self, path: str | Path):
        self.path = Path(path)
        self.meta_dir = self.path / "_mocapdb"
        self._held = 0  # depth of this store's writer lock
        self._format: int | None = None

    # ------------------------------------------------------------------ open / create
    @classmethod
    def create(cls, path: str | Path, spec: FeatureSpec | None = None, format: int = _FORMAT) -> Store:
        """A new empty library at ``path`` (version 0) in layout ``format`` (default the
        current one; 1 only to test old libraries); an existing one is opened."""
        if format not in FORMATS:
            raise LibraryError(f"unknown library format {format!r}; formats are {FORMATS}", path)
        store = cls(path)
        if (store.meta_dir / "library.json").is_file():
            return cls.open(path)
        if store.path.exists() and any(store.path.iterdir()):
            raise LibraryError("directory exists and is not a mocapdb library", store.path)
        spec = spec or FeatureSpec()
        (store.meta_dir / "versions").mkdir(parents=True, exist_ok=True)
        with store.lock():
            if (store.meta_dir / "library.json").is_file():  # created meanwhile
                return cls.open(path)
            for name in TABLES:
                write_deltalake(
                    store.path / name,
                    SCHEMAS_BY_FORMAT[format][name].empty_table(),
                    mode="error",
                    partition_by=_PARTITIONS[name],
                    commit_properties=_commit_metadata(0, "created", {}),
                )
            _write_json_atomic(store.meta_dir / "tags.json", {})
            record = VersionRecord(
                0, dict.fromkeys(TABLES, 0), _now(), {}, "created", dict.fromkeys(TABLES, 0)
            )
            _write_json_atomic(store.meta_dir / "versions" / "000000.json", record.to_json(), exclusive=True)
            _write_json_atomic(
                store.meta_dir / "library.json",
                {"format": format, "created": record.time, "feature_spec": spec.to_json()},
            )
        return store

    @classmethod
    def open(cls, path: str | Path) -> Store:
        """An existing library; raises :class:`LibraryError` if ``path`` is none."""
        store = cls(path)
        meta = store.meta_dir / "library.json"
        if not meta.is_file():
            raise LibraryError("not a mocapdb library (no _mocapdb/library.json)", store.path)
        try:
            info = json.loads(meta.read_text())
        except json.JSONDecodeError as exc:
            raise LibraryError(f"library.json is corrupt ({exc})", store.path) from None
        if info.get("format") not in FORMATS:
            raise LibraryError(
                f"unsupported library format {info.get('format')!r} (this mocapdb reads {FORMATS})",
                store.path,
            )
        store._format = int(info["format"])
        return store

    @property
    def format(self) -> int:
        """The library's layout (:data:`FORMATS`)."""
        if self._format is None:
            self._format = int(json.loads((self.meta_dir / "library.json").read_text())["format"])
        return self._format

    @property
    def spec(self) -> FeatureSpec:
        """The library's feature spec."""
        info = json.loads((self.meta_dir / "library.json").read_text())
        return FeatureSpec.from_json(info["feature_spec"])

    # ---------------------------------------------------------------------- versions
    def versions(self) -> list[VersionRecord]:
        """Every library version, oldest first."""
        out = []
        for f in sorted((self.meta_dir / "versions").glob("[0-9]*.json")):
            try:
                out.append(VersionRecord.from_json(json.loads(f.read_text())))
            except (
                json.JSONDecodeError,
                UnicodeDecodeError,
                KeyError,
                TypeError,
                ValueError,
                AttributeError,
            ):
                raise LibraryError(f"version record {f.name} is corrupt", self.path) from None
        if not out:
            raise LibraryError("library has no version records", self.path)
        return out

    def latest(self) -> VersionRecord:
        """The newest library version."""
        return self.versions()[-1]

    def tags(self) -> dict[str, int]:
        """Tag name → library version."""
        path = self.meta_dir / "tags.json"
        if not path.is_file():
            return {}
        try:
            data = json.loads(path.read_text())
            if not isinstance(data, dict):
                raise TypeError("not an object")
            return {check_name("tag", k): int(v) for k, v in data.items()}
        except (json.JSONDecodeError, UnicodeDecodeError, TypeError, ValueError, LibraryError) as exc:
            raise LibraryError(f"tags.json is corrupt ({exc})", self.path) from None

    def tag_moves(self) -> list[dict]:
        """Every tag that was moved from one version to another: ``{"tag", "from", "to",
        "time"}``, oldest first."""
        path = self.meta_dir / "tag_moves.jsonl"
        if not path.is_file():
            return []
        return [json.loads(line) for line in path.read_text().splitlines() if line.strip()]

    def resolve(self, version: int | str | None = None) -> VersionRecord:
        """The record of ``version``: latest (None), a number, or a tag name."""
        records = self.versions()
        if version is None:
            return records[-1]
        if isinstance(version, str) and not version.lstrip("-").isdigit():
            tags = self.tags()
            if version not in tags:
                known = ", ".join(sorted(tags)) or "none"
                raise LibraryError(f"unknown tag {version!r} (tags: {known})", self.path)
            version = tags[version]
        v = int(version)
        for r in records:
            if r.version == v:
                return r
        raise LibraryError(f"no version {v}; versions are 0–{records[-1].version}", self.path)

    def tag(self, name: str, version: int | str | None = None, force: bool = False) -> int:
        """Name a version (default latest); returns the version tagged. A tag that names
        another version already is moved only with ``force``, and the move is recorded
        (:meth:`tag_moves`): results pinned to a tag must not change unnoticed."""
        check_name("tag", name, self.path)
        if name.isdigit():
            raise LibraryError(
                f"bad tag {name!r}: a tag cannot be a number (numbers are versions)", self.path
            )
        rec = self.resolve(version)
        with self.lock():
            tags = self.tags()
            old = tags.get(name)
            if old is not None and old != rec.version:
                if not force:
                    raise LibraryError(
                        f"tag {name!r} already names version {old}; give --force to move it to {rec.version}",
                        self.path,
                    )
                move = {"tag": name, "from": old, "to": rec.version, "time": _now()}
                with open(self.meta_dir / "tag_moves.jsonl", "a", encoding="utf-8") as fh:
                    fh.write(json.dumps(move) + "\n")
            tags[name] = rec.version
            _write_json_atomic(self.meta_dir / "tags.json", tags)
        return rec.version

    # ------------------------------------------------------------------------- reads
    def files(self, name: str, version: int | str | None = None) -> TableFiles:
        """Table ``name`` as of library ``version``: the data files its Delta log lists for
        that version, each with its partition values, to read from.

        Read by pyarrow's Parquet reader file by file, not through pyarrow's datasets
        (importing them loads pandas: 0.2 s of every command that reads a table) nor
        ``DeltaTable.to_pyarrow_dataset`` (it reads through a Python filesystem handler
        whose threads outlive the interpreter and abort it at exit, SIGABRT, in about half
        of the runs of a plain read script, measured here)."""
        rec = self.resolve(version)
        return self._files(name, rec.tables[name])

    def _files(self, name: str, table_version: int) -> TableFiles:
        base = (self.path / name).resolve()
        files = self._delta(name, table_version).file_uris()
        missing = [f for f in files if not os.path.isfile(f)]
        if missing:
            raise LibraryError(
                f"table {name} v{table_version} lists {len(missing)} data file(s) that are gone, "
                f"e.g. {Path(missing[0]).name}",
                self.path,
            )
        listed = []
        for f in files:  # partition values from the hive-style directories (key=value)
            path = Path(f).resolve()
            if not path.is_relative_to(base):
                raise LibraryError(
                    f"table {name} v{table_version} lists a data file outside the table: {f}", self.path
                )
            rel = path.relative_to(base).parts[:-1]
            listed.append((f, dict(unquote(p).split("=", 1) for p in rel if "=" in p)))
        return TableFiles(name, tuple(listed), SCHEMAS_BY_FORMAT[self.format][name], self.path)

    def table(
        self,
        name: str,
        version: int | str | None = None,
        columns: list[str] | None = None,
        where: dict[str, object] | None = None,
    ) -> pa.Table:
        """Table ``name`` as of library ``version``: ``columns`` (default all) of the rows
        whose columns equal the values of ``where`` (a value that is a list, set or tuple:
        any of them)."""
        return self.files(name, version).read(columns, where)

    def content(self, version: int | str | None = None) -> dict[str, pa.Table]:
        """What a library version holds, comparable across libraries: each table sorted by
        its key, without the columns that only say which ingest wrote a row and when
        (``ingest_id``, ``ingested_at``). Two libraries built from the same files hold
        equal content whatever executor built them."""
        out = {}
        for name in TABLES:
            t = self.table(name, version)
            t = t.sort_by([(k, "ascending") for k in CONTENT_KEYS[name]])
            out[name] = t.drop_columns([c for c in ("ingest_id", "ingested_at") if c in t.column_names])
        return out

    # ------------------------------------------------------------------------ writes
    @contextmanager
    def lock(self, timeout: float = 120.0) -> Iterator[None]:
        """Exclusive writer lock on the library (released if the process dies); re-entrant
        within one :class:`Store`, so a writer can check and commit under one lock."""
        if self._held:
            self._held += 1
            try:
                yield
            finally:
                self._held -= 1
            return
        self.meta_dir.mkdir(parents=True, exist_ok=True)
        # filelock: an OS lock (flock on Unix, msvcrt on Windows) the OS drops when the process dies
        lock = FileLock(self.meta_dir / "lock", timeout=timeout, poll_interval=0.05)
        try:
            lock.acquire()
        except Timeout:
            raise LibraryError(
                f"library is busy: another writer held the lock for {timeout:.0f} s", self.path
            ) from None
        except OSError as exc:
            raise LibraryError(f"cannot take the writer lock ({exc.strerror or exc})", self.path) from None
        self._held = 1
        try:
            yield
        finally:
            self._held = 0
            lock.release()

    def _delta(self, name: str, version: int | None = None) -> DeltaTable:
        """Delta table ``name`` (at its own ``version``), or a clear :class:`LibraryError`."""
        with _native_errors(
            f"table {name}{'' if version is None else f' at v{version}'} cannot be read", self.path
        ):
            return DeltaTable(self.path / name, version=version)

    def _log_versions(self, name: str) -> list[int]:
        """The commit numbers whose JSON the table's Delta log holds, sorted."""
        log = self.path / name / "_delta_log"
        return sorted(int(p.stem) for p in log.glob("*.json") if p.stem.isdigit())

    def _history_problems(self, last: VersionRecord) -> list[str]:
        """Tables whose Delta log lost a commit, or that stand behind the last version
        record: writing on top of them would rewrite what pinned versions hold."""
        problems = []
        for name in TABLES:
            have = self._log_versions(name)
            checkpoints = [
                int(p.name.split(".")[0])
                for p in (self.path / name / "_delta_log").glob("*.checkpoint*.parquet")
            ]
            start = max(checkpoints, default=0)
            head = have[-1] if have else -1
            missing = sorted(set(range(start, head + 1)) - set(have))
            if missing:
                shown = ", ".join(map(str, missing[:5])) + (" ..." if len(missing) > 5 else "")
                problems.append(f"table {name}: its Delta log lacks commit(s) {shown} (lost or deleted)")
            if head < last.tables[name]:
                problems.append(
                    f"table {name} is at v{head}, behind version {last.version}, which names "
                    f"v{last.tables[name]}: a commit of its log was lost"
                )
        return problems

    def _recover(self, last: VersionRecord) -> dict[str, int]:
        """Refuse tables with a damaged history (:meth:`_history_problems`); restore tables
        that are ahead of the last record (a killed writer); return the current version of
        every table."""
        problems = self._history_problems(last)
        if problems:
            raise LibraryError(f"refusing to write: {problems[0]}; run mocapdb verify", self.path)
        current = {}
        for name in TABLES:
            dt = self._delta(name)
            if dt.version() > last.tables[name]:
                with _native_errors(f"table {name}: cannot restore it to v{last.tables[name]}", self.path):
                    dt.restore(last.tables[name])
                dt = self._delta(name)
            current[name] = dt.version()
        return current

    def _rows(self, versions: dict[str, int]) -> dict[str, int]:
        """Rows of every table at the given table versions."""
        out = {}
        for n, v in versions.items():
            try:
                out[n] = self._files(n, v).count_rows()
            except (OSError, pa.ArrowException) as exc:
                raise LibraryError(f"table {n} v{v} cannot be read ({exc})", self.path) from None
        return out

    def commit(
        self,
        data: dict[str, pa.Table],
        added: dict,
        note: str = "",
        replace_clips: list[str] | None = None,
        fault: str | None = None,
    ) -> VersionRecord:
        """Append ``data`` (table name → rows) as one new library version.

        ``replace_clips`` are clip ids whose old rows are deleted first (a forced
        re-ingest). ``fault`` is a test hook: the process kills itself after writing that
        table, before the version record.
        """
        with self.lock():
            last = self.latest()
            self._recover(last)
            failed = f"cannot write (the library stays at version {last.version}; the next writer tidies up)"
            if replace_clips:
                ids = ", ".join("'" + c.replace("'", "''") + "'" for c in replace_clips)
                for name in TABLES:
                    with _native_errors(f"table {name}: {failed}", self.path):
                        self._delta(name).delete(
                            f"clip_id IN ({ids})",
                            writer_properties=_writer_properties(SCHEMAS_BY_FORMAT[self.format][name]),
                            commit_properties=_commit_metadata(
                                last.version + 1, f"{note} (replaced clips)", added
                            ),
                        )
            versions = {}
            for name in TABLES:
                rows = data.get(name)
                if rows is not None and len(rows):
                    rows = conform(rows, name, self.format)
                    with warnings.catch_warnings(), _native_errors(f"table {name}: {failed}", self.path):
                        warnings.simplefilter("ignore", DeprecationWarning)
                        write_deltalake(
                            self.path / name,
                            rows,
                            mode="append",
                            partition_by=_PARTITIONS[name],
                            writer_properties=_writer_properties(SCHEMAS_BY_FORMAT[self.format][name]),
                            commit_properties=_commit_metadata(last.version + 1, note, added),
                        )
                versions[name] = self._delta(name).version()
                if fault == name:
                    os.kill(os.getpid(), 9)
            record = VersionRecord(last.version + 1, versions, _now(), added, note, self._rows(versions))
            path = self.meta_dir / "versions" / f"{record.version:06d}.json"
            try:
                _write_json_atomic(path, record.to_json(), exclusive=True)
            except FileExistsError:
                raise LibraryError(
                    f"version {record.version} was written by another writer", self.path
                ) from None
            return record

    # ------------------------------------------------------------------------ verify
    def verify(self) -> list[str]:
        """Problems found in the tables (empty if none): version records against the
        tables and referential integrity of the latest version. (The indexes are checked by
        :func:`mocapdb.library.index.verify_library`.)"""
        problems: list[str] = []
        try:
            records = self.versions()
        except LibraryError as exc:
            return [exc.problem]
        for i, r in enumerate(records):
            if r.version != i:
                problems.append(f"version records are not numbered 0..N (found {r.version} at {i})")
                break
        last = records[-1]
        try:
            self.tags()
        except LibraryError as exc:
            problems.append(exc.problem)
        problems += self._history_problems(last)
        heads = {}
        for name in TABLES:
            try:
                heads[name] = self._delta(name).version()
            except LibraryError as exc:
                problems.append(exc.problem)
        if problems:
            return problems
        for name in TABLES:
            if heads[name] > last.tables[name]:
                problems.append(
                    f"table {name} is at v{heads[name]}, ahead of version {last.version} "
                    f"(an interrupted ingest; the next ingest restores it)"
                )
        problems += self._content_problems(records)
        try:
            clips = self.table("clips", columns=["clip_id", "frames"])
            frames = self.table("frames", columns=["clip_id"])
            segs = self.table("segments", columns=["clip_id", "features"])
        except Exception as exc:
            return [*problems, f"latest version cannot be read: {exc}"]
        known = set(clips.column("clip_id").to_pylist())
        orphan = set(segs.column("clip_id").to_pylist()) - known
        if orphan:
            problems.append(f"{len(orphan)} clip ids in segments are not in clips")
        ids, counts = np.unique(
            np.asarray(frames.column("clip_id").to_pylist(), dtype=object), return_counts=True
        )
        have = dict(zip(ids.tolist(), counts.tolist(), strict=True))
        for cid, n in zip(
            clips.column("clip_id").to_pylist(), clips.column("frames").to_pylist(), strict=True
        ):
            if have.get(cid, 0) != n:
                problems.append(f"clip {cid} has {have.get(cid, 0)} frames rows, expected {n}")
        dim = self.spec.dim
        lengths = to_numpy(segs.column("features").combine_chunks().value_lengths())
        if lengths.size and np.any(lengths != dim):
            problems.append(f"segment feature vectors are not all of length {dim}")
        return problems

    def _content_problems(self, records: list[VersionRecord]) -> list[str]:
        """Versions whose tables no longer hold the rows their record counted (a rewritten
        history); records written before row counts were kept are not checked."""
        problems = []
        for r in records:
            if r.rows is None:
                continue
            try:
                rows = self._rows(r.tables)
            except LibraryError as exc:
                problems.append(f"version {r.version}: {exc.problem}")
                continue
            for name, n in rows.items():
                if n != r.rows.get(name, n):
                    problems.append(
                        f"version {r.version}: table {name} holds {n} rows, its record counted {r.rows[name]}"
                    )
        return problems


@contextmanager
def _native_errors(what: str, where: Path) -> Iterator[None]:
    """Turn what deltalake raises — its own error types and Rust panics (a
    ``BaseException``) — into one :class:`LibraryError` line."""
    try:
        yield
    except (KeyboardInterrupt, SystemExit, GeneratorExit, LibraryError):
        raise
    except BaseException as exc:
        text = str(exc).strip()
        first = text.splitlines()[0] if text else type(exc).__name__
        raise LibraryError(f"{what} ({first[:200]})", where) from None
