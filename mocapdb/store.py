"""The versioned motion library: Delta Lake tables, library versions, tags, verify.

Layout of a library directory::

    LIB/clips/      Delta table: one row per ingested file
    LIB/frames/     Delta table: per clip and frame, the 14 global bone rotations (swim
                    frame, w-first quaternions, flattened) and joint positions (m)
    LIB/segments/   Delta table: per stroke/kick segment, its features, simulated gyro and
                    the initial poses reconstruction needs
    LIB/indexes/    faiss indexes and their manifest (see :mod:`mocapdb.index`)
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

import fcntl
import json
import os
import time
import warnings
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from datetime import UTC, datetime
from pathlib import Path

import numpy as np
import pyarrow as pa

from ._atomic import atomic_write_text
from .errors import InputError
from .features import FeatureSpec

__all__ = ["TABLES", "LibraryError", "Store", "VersionRecord", "list_column"]

TABLES: tuple[str, ...] = ("frames", "segments", "clips")  # written in this order
_FORMAT = 1
_PARTITIONS = {"clips": None, "frames": ["condition"], "segments": ["condition"]}
#: The columns that identify a row of each table.
CONTENT_KEYS = {"clips": ["clip_id"], "frames": ["clip_id", "frame"], "segments": ["segment_id"]}


class LibraryError(InputError):
    """A library that is missing, corrupt, busy, or asked for a version it does not have."""


def _f64_list() -> pa.DataType:
    return pa.list_(pa.float64())


def _f32_list() -> pa.DataType:
    return pa.list_(pa.float32())


SCHEMAS: dict[str, pa.Schema] = {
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


def list_column(table: pa.Table, name: str, width: int) -> np.ndarray:
    """A list column of equal-length rows as a 2-D array (rows, width)."""
    col = table.column(name).combine_chunks()
    values = np.asarray(col.flatten())
    if values.size != len(table) * width:
        raise LibraryError(f"column {name!r} does not hold {width} values per row")
    return values.reshape(len(table), width)


@dataclass(frozen=True)
class VersionRecord:
    """One library version: the version of each table, and what the commit added."""

    version: int
    tables: dict[str, int]
    time: str
    added: dict = field(default_factory=dict)
    note: str = ""

    def to_json(self) -> dict:
        """A JSON-serialisable dict."""
        return {
            "version": self.version,
            "tables": self.tables,
            "time": self.time,
            "added": self.added,
            "note": self.note,
        }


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

    # ------------------------------------------------------------------ open / create
    @classmethod
    def create(cls, path: str | Path, spec: FeatureSpec | None = None) -> Store:
        """A new empty library at ``path`` (version 0); an existing one is opened."""
        store = cls(path)
        if (store.meta_dir / "library.json").is_file():
            return cls.open(path)
        if store.path.exists() and any(store.path.iterdir()):
            raise LibraryError("directory exists and is not a mocapdb library", store.path)
        from deltalake import write_deltalake

        spec = spec or FeatureSpec()
        (store.meta_dir / "versions").mkdir(parents=True, exist_ok=True)
        with store.lock():
            if (store.meta_dir / "library.json").is_file():  # created meanwhile
                return cls.open(path)
            for name in TABLES:
                write_deltalake(
                    store.path / name,
                    SCHEMAS[name].empty_table(),
                    mode="error",
                    partition_by=_PARTITIONS[name],
                )
            _write_json_atomic(store.meta_dir / "tags.json", {})
            record = VersionRecord(0, dict.fromkeys(TABLES, 0), _now(), {}, "created")
            _write_json_atomic(store.meta_dir / "versions" / "000000.json", record.to_json(), exclusive=True)
            _write_json_atomic(
                store.meta_dir / "library.json",
                {"format": _FORMAT, "created": record.time, "feature_spec": spec.to_json()},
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
        if info.get("format") != _FORMAT:
            raise LibraryError(f"unsupported library format {info.get('format')!r}", store.path)
        return store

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
                d = json.loads(f.read_text())
            except json.JSONDecodeError:
                raise LibraryError(f"version record {f.name} is corrupt", self.path) from None
            out.append(
                VersionRecord(d["version"], d["tables"], d["time"], d.get("added", {}), d.get("note", ""))
            )
        if not out:
            raise LibraryError("library has no version records", self.path)
        return out

    def latest(self) -> VersionRecord:
        """The newest library version."""
        return self.versions()[-1]

    def tags(self) -> dict[str, int]:
        """Tag name → library version."""
        path = self.meta_dir / "tags.json"
        return json.loads(path.read_text()) if path.is_file() else {}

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

    def tag(self, name: str, version: int | str | None = None) -> int:
        """Name a version (default latest); returns the version tagged."""
        if not name or name.lstrip("-").isdigit() or any(c in name for c in "/\\ "):
            raise LibraryError(f"bad tag name {name!r}: use letters, digits, '.', '_' or '-'", self.path)
        rec = self.resolve(version)
        with self.lock():
            tags = self.tags()
            tags[name] = rec.version
            _write_json_atomic(self.meta_dir / "tags.json", tags)
        return rec.version

    # ------------------------------------------------------------------------- reads
    def table(
        self, name: str, version: int | str | None = None, columns: list[str] | None = None
    ) -> pa.Table:
        """Table ``name`` as of library ``version``."""
        from deltalake import DeltaTable

        rec = self.resolve(version)
        dt = DeltaTable(self.path / name, version=rec.tables[name])
        return dt.to_pyarrow_dataset().to_table(columns=columns)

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
        """Exclusive writer lock on the library (released if the process dies)."""
        self.meta_dir.mkdir(parents=True, exist_ok=True)
        fh = open(self.meta_dir / "lock", "a+")
        deadline = time.monotonic() + timeout
        try:
            while True:
                try:
                    fcntl.flock(fh, fcntl.LOCK_EX | fcntl.LOCK_NB)
                    break
                except BlockingIOError:
                    if time.monotonic() > deadline:
                        raise LibraryError(
                            f"library is busy: another writer held the lock for {timeout:.0f} s", self.path
                        ) from None
                    time.sleep(0.05)
            yield
        finally:
            fcntl.flock(fh, fcntl.LOCK_UN)
            fh.close()

    def _recover(self, last: VersionRecord) -> dict[str, int]:
        """Restore tables that are ahead of the last record (a killed writer); return the
        current version of every table."""
        from deltalake import DeltaTable

        current = {}
        for name in TABLES:
            dt = DeltaTable(self.path / name)
            if dt.version() > last.tables[name]:
                dt.restore(last.tables[name])
                dt = DeltaTable(self.path / name)
            current[name] = dt.version()
        return current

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
        from deltalake import DeltaTable, write_deltalake

        with self.lock():
            last = self.latest()
            self._recover(last)
            if replace_clips:
                ids = ", ".join("'" + c.replace("'", "''") + "'" for c in replace_clips)
                for name in TABLES:
                    DeltaTable(self.path / name).delete(f"clip_id IN ({ids})")
            versions = {}
            for name in TABLES:
                rows = data.get(name)
                if rows is not None and len(rows):
                    rows = rows.select(SCHEMAS[name].names).cast(SCHEMAS[name])
                    with warnings.catch_warnings():
                        warnings.simplefilter("ignore", DeprecationWarning)
                        write_deltalake(self.path / name, rows, mode="append", partition_by=_PARTITIONS[name])
                versions[name] = DeltaTable(self.path / name).version()
                if fault == name:
                    os.kill(os.getpid(), 9)
            record = VersionRecord(last.version + 1, versions, _now(), added, note)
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
        """Problems found (empty if none): version records against tables, referential
        integrity of the latest version, and the index manifest."""
        from deltalake import DeltaTable

        problems: list[str] = []
        try:
            records = self.versions()
        except LibraryError as exc:
            return [exc.problem]
        for i, r in enumerate(records):
            if r.version != i:
                problems.append(f"version records are not numbered 0..N (found {r.version} at {i})")
                break
        heads = {}
        for name in TABLES:
            try:
                heads[name] = DeltaTable(self.path / name).version()
            except Exception as exc:  # a missing or unreadable table
                problems.append(f"table {name!r} cannot be read: {exc}")
        if problems:
            return problems
        last = records[-1]
        for name in TABLES:
            if last.tables[name] > heads[name]:
                problems.append(
                    f"version {last.version} names {name} v{last.tables[name]}, table is at v{heads[name]}"
                )
            elif heads[name] > last.tables[name]:
                problems.append(
                    f"table {name} is at v{heads[name]}, ahead of version {last.version} "
                    f"(an interrupted ingest; the next ingest restores it)"
                )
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
        lengths = segs.column("features").combine_chunks().value_lengths().to_numpy(zero_copy_only=False)
        if lengths.size and np.any(lengths != dim):
            problems.append(f"segment feature vectors are not all of length {dim}")
        from .index import verify_indexes

        problems += verify_indexes(self)
        return problems
