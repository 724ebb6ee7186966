"""The versioned motion library: Delta Lake tables, library versions, tags, verify.

Layout of a library directory::

    LIB/clips/      Delta table: one row per ingested file
    LIB/frames/     Delta table: per clip and frame, the 14 global bone rotations (swim
                    frame, w-first quaternions, flattened) and joint positions (m)
    LIB/segments/   Delta table: per stroke/kick segment, its features, simulated gyro and
                    the initial poses reconstruction needs
    LIB/indexes/    faiss indexes and their manifest (see :mod:`mocapdb.library.build`)
    LIB/_mocapdb/   library.json (format, feature spec), versions/NNNNNN.json, tags.json,
                    lock

Tables are plain Delta Lake on Parquet, readable by DuckDB, Polars or Spark; ``frames`` and
``segments`` are partitioned by ``condition``. Delta commits one table at a time, so a
**library version** is a record naming the version of each table: an ingest appends to
the tables and then writes the next record with an exclusive create — that write is the
commit point. Readers resolve a library version (latest by default, or pinned by number
or tag) to table versions, so they never see segments without their frames, and list its
data files from the records (:mod:`~.listing`). An ingest
killed before its record leaves the tables ahead of the last record; the next writer
restores them to it before writing. Writers hold an exclusive lock for the whole commit,
so two ingests at once land one after the other (or the second fails cleanly on the
lock timeout).
"""

from __future__ import annotations

import json
import os
import sys
import tempfile
import threading
from collections.abc import Iterator
from contextlib import contextmanager, nullcontext
from pathlib import Path
from typing import TYPE_CHECKING

import pyarrow as pa
from filelock import FileLock, Timeout

from ..core.atomic import library_holding
from ..core.errors import LibraryError
from ..signals.features import FeatureSpec
from .listing import list_files, recorded_files, table_files
from .schema import (
    CONTENT_KEYS,
    FORMAT,
    FORMATS,
    PARTITIONS,
    SCHEMAS_BY_FORMAT,
    TABLES,
)
from .tables import TableFiles
from .versions import VersionRecord, check_name, commit_metadata, now, write_json_atomic

if TYPE_CHECKING:  # deltalake is imported where a Delta log is opened: reads need none
    from deltalake import DeltaTable


#: What reading a damaged version record raises.
_CORRUPT = (json.JSONDecodeError, UnicodeDecodeError, KeyError, TypeError, ValueError, AttributeError)


class Store:
    """A library directory (see the module doc). Use :meth:`create` or :meth:`open`."""

    def __init__(self, path: str | Path):
        self.path = Path(path)
        self.meta_dir = self.path / "_mocapdb"
        self._held = 0  # depth of this store's writer lock
        self._format: int | None = None
        # (table, its version, the stamps of the records it was listed by, or "log" and its
        # Delta log commit's) → its data files (None: the records cannot say). A recorded
        # version never changes; the stamps tell a library rebuilt at the same path. A
        # reconstruction reads the frames table once per matched clip
        self._listed: dict[tuple, TableFiles | None] = {}
        # version record file → (its inode, mtime and size, the record): read once
        self._records: dict[str, tuple[tuple[int, int, int] | None, VersionRecord]] = {}

    # ------------------------------------------------------------------ open / create
    @classmethod
    def create(cls, path: str | Path, spec: FeatureSpec | None = None, format: int = FORMAT) -> Store:
        """A new empty library at ``path`` (version 0) in layout ``format`` (default the
        current one; 1 only to test old libraries); an existing one is opened."""
        if format not in FORMATS:
            raise LibraryError(f"unknown library format {format!r}; formats are {FORMATS}", path)
        store = cls(path)
        if (store.meta_dir / "library.json").is_file():
            return cls.open(path)
        _make_folder(store)
        spec = spec or FeatureSpec()
        with store.lock():
            if (store.meta_dir / "library.json").is_file():  # created meanwhile
                return cls.open(path)
            try:
                _create_tables(store, spec, format)
            except BaseException:
                _unmake(store)  # a disk that filled, a kill: the next create starts clean
                raise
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
            if not isinstance(info, dict):
                raise TypeError("not a JSON object")
        except (json.JSONDecodeError, UnicodeDecodeError, TypeError) as exc:
            raise LibraryError(f"library.json is corrupt ({type(exc).__name__})", store.path) from None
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
        return read_spec(self)

    # ---------------------------------------------------------------------- versions
    def versions(self) -> list[VersionRecord]:
        """Every library version, oldest first."""
        out = []
        for f in sorted((self.meta_dir / "versions").glob("[0-9]*.json")):
            try:
                stamp = _stamp(f)
                if stamp is None or self._records.get(f.name, (None,))[0] != stamp:
                    self._records[f.name] = (stamp, VersionRecord.from_json(json.loads(f.read_text())))
                out.append(self._records[f.name][1])
            except _CORRUPT:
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
                move = {"tag": name, "from": old, "to": rec.version, "time": now()}
                with open(self.meta_dir / "tag_moves.jsonl", "a", encoding="utf-8") as fh:
                    fh.write(json.dumps(move) + "\n")
            tags[name] = rec.version
            write_json_atomic(self.meta_dir / "tags.json", tags)
        return rec.version

    # ------------------------------------------------------------------------- reads
    def files(self, name: str, version: int | str | None = None) -> TableFiles:
        """Table ``name`` as of library ``version``: its data files (by the version records,
        or the Delta log of a library whose records do not name what they removed), each
        with its partition values, to read from.

        Read by pyarrow's Parquet reader file by file, not through pyarrow's datasets
        (importing them loads pandas: 0.2 s of every command that reads a table) nor
        ``DeltaTable.to_pyarrow_dataset`` (it reads through a Python filesystem handler
        whose threads outlive the interpreter and abort it at exit, SIGABRT, in about half
        of the runs of a plain read script, measured here)."""
        rec = self.resolve(version)
        return self._files(name, rec.tables[name])

    def _files(self, name: str, table_version: int) -> TableFiles:
        """The data files of table ``name`` at its ``table_version``: by the version records
        when one names that version and every record up to it names what it removed
        (:func:`~.listing.recorded_files`: no Delta log opened), else by its Delta log
        (:func:`~.listing.list_files`); listed once per store (see ``_listed``)."""
        records = self.versions()
        naming = next((r for r in records if r.tables[name] == table_version), None)
        if naming is not None:  # keyed by every record it follows (as read: inode, mtime, size)
            key = (name, table_version, tuple(self._records[f"{r.version:06d}.json"][0] for r in records))
            if key not in self._listed:
                held = recorded_files(records, name, naming.version)  # None: kept, to go to the log
                self._listed[key] = None if held is None else table_files(self, name, table_version, held)
            if self._listed[key] is not None:
                return self._listed[key]
        stamp = _stamp(self.path / name / "_delta_log" / f"{table_version:020d}.json")
        key = (name, table_version, "log", stamp)
        listed = self._listed.get(key) or list_files(self, name, table_version)
        if stamp is not None:  # a log cleaned up to a checkpoint: listed every time
            self._listed[key] = listed
        return listed

    def forget_listings(self) -> None:
        """Drop the data-file listings this store keeps, so that reads list the disk again
        (``verify`` does, to see a history rewritten under an open store)."""
        self._listed.clear()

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

    def history_problems(self, last: VersionRecord) -> list[str]:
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
        return problems + lost_record(self, last)

    def row_counts(self, versions: dict[str, int]) -> dict[str, int]:
        """Rows of every table at the given table versions."""
        out = {}
        for n, v in versions.items():
            try:
                # not kept: a commit counts its table versions before its record names them
                out[n] = list_files(self, n, v).count_rows()
            except (OSError, pa.ArrowException) as exc:
                raise LibraryError(f"table {n} v{v} cannot be read ({exc})", self.path) from None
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
        with native_errors(
            f"table {name}{'' if version is None else f' at v{version}'} cannot be read", self.path
        ):
            from deltalake import DeltaTable

            return DeltaTable(self.path / name, version=version)

    def _log_versions(self, name: str) -> list[int]:
        """The commit numbers whose JSON the table's Delta log holds, sorted."""
        log = self.path / name / "_delta_log"
        return sorted(int(p.stem) for p in log.glob("*.json") if p.stem.isdigit())


def _stamp(path: Path) -> tuple[int, int, int] | None:
    """A file's inode, modification time (ns) and size, None if it is not there."""
    try:
        st = os.stat(path)
    except OSError:
        return None
    return st.st_ino, st.st_mtime_ns, st.st_size


@contextmanager
def native_errors(what: str, where: Path, writing: bool = False) -> Iterator[None]:
    """Turn what deltalake raises — its own error types and Rust panics (a
    ``BaseException``) — into one :class:`LibraryError` line. ``writing``: also hold back
    what its Rust threads print on the process's stderr meanwhile (a full disk makes a
    worker panic "Already shut down" with a backtrace beside the error), and pass it on
    only if the write succeeds."""
    try:
        with _native_stderr_held() if writing else nullcontext():
            yield
    except (KeyboardInterrupt, SystemExit, GeneratorExit, LibraryError):
        raise
    except BaseException as exc:
        text = str(exc).strip()
        first = text.splitlines()[0] if text else type(exc).__name__
        if "No space left on device" in text:
            first = "the disk is full"
        elif "File too large" in text:
            first = "a file would pass the process's file size limit"
        raise LibraryError(f"{what} ({first[:200]})", where) from None


#: One hold of fd 2 at a time for the whole process (threads of one process share it):
#: the outermost :func:`_native_stderr_held` swaps it, the ones inside it share its hold.
_HOLD = threading.RLock()
_held_depth = 0


@contextmanager
def _native_stderr_held() -> Iterator[None]:
    """File descriptor 2 pointed at an unnamed temporary file while the block runs (Rust
    writes there, not through ``sys.stderr``); its text is written to the real stderr
    when the block succeeds and dropped when it raises (the error says it in one line).
    A temporary file, not a pipe: a pipe's buffer could fill and stall the writer. Other
    threads' stderr meanwhile goes the same way."""
    global _held_depth
    with _HOLD:
        if _held_depth:  # held already by an outer block
            _held_depth += 1
            try:
                yield
            finally:
                _held_depth -= 1
            return
        sys.stderr.flush()
        try:
            held = tempfile.TemporaryFile()
        except OSError:  # no room for it either: let the block print as it would
            yield
            return
        try:
            saved = os.dup(2)
        except OSError:
            held.close()
            yield
            return
        os.dup2(held.fileno(), 2)
        _held_depth = 1
        ok = False
        try:
            yield
            ok = True
        finally:
            _held_depth = 0
            sys.stderr.flush()
            os.dup2(saved, 2)
            os.close(saved)
            if ok:
                held.seek(0)
                text = memoryview(held.read())
                while text:
                    text = text[os.write(2, text) :]
            held.close()


def _create_tables(store: Store, spec: FeatureSpec, format: int) -> None:
    """Version 0 of a new library: its empty tables, tags, record and ``library.json``
    (written last: a library is there once it is)."""
    from deltalake import write_deltalake

    for name in TABLES:
        with native_errors(f"table {name} cannot be created", store.path, writing=True):
            write_deltalake(
                store.path / name,
                SCHEMAS_BY_FORMAT[format][name].empty_table(),
                mode="error",
                partition_by=PARTITIONS[name],
                commit_properties=commit_metadata(0, "created", {}),
            )
    write_json_atomic(store.meta_dir / "tags.json", {})
    empty = dict.fromkeys(TABLES, 0)
    record = VersionRecord(
        0, empty, now(), {}, "created", empty, {n: {} for n in TABLES}, {n: [] for n in TABLES}
    )
    write_json_atomic(store.meta_dir / "versions" / "000000.json", record.to_json(), exclusive=True)
    write_json_atomic(
        store.meta_dir / "library.json",
        {"format": format, "created": record.time, "feature_spec": spec.to_json()},
    )


def _unmake(store: Store) -> None:
    """Remove what a failed :meth:`Store.create` made (its folder was empty or absent),
    keeping only ``_mocapdb/`` and its lock, which :func:`_make_folder` accepts again."""
    import shutil

    for name in TABLES:
        shutil.rmtree(store.path / name, ignore_errors=True)
    for name in ("library.json", "tags.json", "versions/000000.json"):
        (store.meta_dir / name).unlink(missing_ok=True)


def check_new_library(path: str | Path) -> None:
    """Refuse, in one line, a place a new library cannot be made: a dangling symbolic
    link, a file, a folder holding something else (not what a failed create leaves), or
    a folder inside another library."""
    path = Path(path)
    if path.is_symlink() and not path.exists():
        raise LibraryError(f"is a symbolic link to {os.readlink(path)}, which does not exist", path)
    if path.exists() and not path.is_dir():
        raise LibraryError("is a file, not a library folder", path)
    if path.exists() and any(path.iterdir()) and not _unmade(Store(path)):
        raise LibraryError("directory exists and is not a mocapdb library", path)
    holder = library_holding(path, itself=False)
    if holder is not None:
        raise LibraryError(f"is inside the library {holder}: a library cannot hold another", path)


def _make_folder(store: Store) -> None:
    """The new library's folders (:func:`check_new_library`), or one line on why they
    cannot be made here: no room or no permission."""
    check_new_library(store.path)
    try:
        (store.meta_dir / "versions").mkdir(parents=True, exist_ok=True)
    except OSError as exc:  # read-only, no room, a parent that is a file
        raise LibraryError(f"cannot make the library here ({exc.strerror or exc})", store.path) from None


def _unmade(store: Store) -> bool:
    """Whether ``store``'s folder holds only what a failed create leaves (``_mocapdb/``
    with its lock and no version record)."""
    if [p.name for p in store.path.iterdir()] != ["_mocapdb"]:
        return False
    left = {p.relative_to(store.meta_dir).as_posix() for p in store.meta_dir.rglob("*")}
    return left <= {"lock", "versions"}


def read_spec(store: Store) -> FeatureSpec:
    """The feature spec ``library.json`` states (one line if it cannot be read)."""
    try:
        info = json.loads((store.meta_dir / "library.json").read_text())
        return FeatureSpec.from_json(info["feature_spec"])
    except (OSError, ValueError, KeyError, TypeError, AttributeError) as exc:
        raise LibraryError(
            f"library.json's feature_spec is corrupt ({type(exc).__name__})", store.path
        ) from None


def lost_record(store: Store, last: VersionRecord) -> list[str]:
    """The problem, if any, of a latest version record that was written and then lost: a
    later version named by the tags or the index manifest (writing now would roll the
    tables back to ``last`` and reuse the lost version's number)."""
    later = named_after(store, last.version)
    if later is None:
        return []
    return [
        f"version record {later[0]:06d}.json is missing, but {later[1]} names version {later[0]} "
        f"(the latest record is {last.version}): restore the record from a backup; writing now "
        "would roll its tables back"
    ]


def named_after(store: Store, version: int) -> tuple[int, str] | None:
    """A library version after ``version`` that the tags or the index manifest name
    (so its record was written, then lost), and which names it; None if none."""
    named: list[tuple[int, str]] = []
    try:
        named += [(v, f"tag {t!r}") for t, v in store.tags().items()]
    except LibraryError:
        pass  # a damaged tags file is verify's to name
    try:
        manifest = json.loads((store.path / "indexes" / "manifest.json").read_text())
        named += [(int(v), "the index manifest") for v in manifest.get("versions", {})]
    except (OSError, ValueError, TypeError, AttributeError):
        pass
    after = sorted(x for x in named if x[0] > version)
    return after[0] if after else None
