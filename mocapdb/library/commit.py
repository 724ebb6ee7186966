"""Writing a library version: one commit of every table, then the version record.

Delta commits one table at a time; a library version is the record naming each table's
version, written last with an exclusive create (the commit point). A writer killed before
its record leaves tables ahead of the last record: the next writer restores them first
(:func:`recover`). Writers hold the library's lock for the whole commit.
"""

from __future__ import annotations

import os
import warnings

import pyarrow as pa

from ..core.errors import LibraryError
from .listing import changed_files
from .schema import PARTITIONS, SCHEMAS_BY_FORMAT, TABLES, conform, writer_properties
from .store import Store, native_errors
from .versions import VersionRecord, commit_metadata, now, write_json_atomic

__all__ = ["commit", "recover"]


def commit(
    store: Store,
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
    from deltalake import write_deltalake

    with store.lock():
        last = store.latest()
        recover(store, last)
        failed = f"cannot write (the library stays at version {last.version}; the next writer tidies up)"
        if replace_clips:
            ids = ", ".join("'" + c.replace("'", "''") + "'" for c in replace_clips)
            for name in TABLES:
                with native_errors(f"table {name}: {failed}", store.path, writing=True):
                    store._delta(name).delete(
                        f"clip_id IN ({ids})",
                        writer_properties=writer_properties(SCHEMAS_BY_FORMAT[store.format][name]),
                        commit_properties=commit_metadata(
                            last.version + 1, f"{note} (replaced clips)", added
                        ),
                    )
        versions = {}
        for name in TABLES:
            rows = data.get(name)
            if rows is not None and len(rows):
                rows = conform(rows, name, store.format)
                with (
                    warnings.catch_warnings(),
                    native_errors(f"table {name}: {failed}", store.path, writing=True),
                ):
                    warnings.simplefilter("ignore", DeprecationWarning)
                    write_deltalake(
                        store.path / name,
                        rows,
                        mode="append",
                        partition_by=PARTITIONS[name],
                        writer_properties=writer_properties(SCHEMAS_BY_FORMAT[store.format][name]),
                        commit_properties=commit_metadata(last.version + 1, note, added),
                    )
            versions[name] = store._delta(name).version()
            if fault == name:
                os.kill(os.getpid(), 9)
        changed = {name: changed_files(store, name, last.tables[name], versions[name]) for name in TABLES}
        files, removed = ({n: c[i] for n, c in changed.items()} for i in (0, 1))
        rows = store.row_counts(versions)
        record = VersionRecord(last.version + 1, versions, now(), added, note, rows, files, removed)
        path = store.meta_dir / "versions" / f"{record.version:06d}.json"
        try:
            write_json_atomic(path, record.to_json(), exclusive=True)
        except FileExistsError:
            raise LibraryError(
                f"version {record.version} was written by another writer", store.path
            ) from None
        return record


def recover(store: Store, last: VersionRecord) -> dict[str, int]:
    """Refuse tables with a damaged history (:meth:`Store.history_problems`); restore tables
    that are ahead of the last record (a killed writer); return the current version of
    every table."""
    problems = store.history_problems(last)
    if problems:
        raise LibraryError(f"refusing to write: {problems[0]}; run mocapdb verify", store.path)
    current = {}
    for name in TABLES:
        dt = store._delta(name)
        if dt.version() > last.tables[name]:
            with native_errors(
                f"table {name}: cannot restore it to v{last.tables[name]}", store.path, writing=True
            ):
                dt.restore(last.tables[name])
            dt = store._delta(name)
        current[name] = dt.version()
    return current
