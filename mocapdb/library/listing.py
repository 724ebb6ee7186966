"""Which data files a table version holds: from the version records, which name every
file each commit added and removed, or (for versions written before records named what
they removed) from the table's Delta log.

A read follows the records: it needs no Delta log (opening one costs ~3 ms and, on first
use, some 30 MB of deltalake's code paged in). ``mocapdb verify`` checks that every
version's records and its Delta log list the same files.
"""

from __future__ import annotations

import itertools
import os
import posixpath
from collections.abc import Iterator
from pathlib import Path
from typing import Protocol
from urllib.parse import unquote

from ..core.errors import LibraryError
from .schema import SCHEMAS_BY_FORMAT
from .tables import TableFiles, sha256_of
from .versions import VersionRecord


class Store(Protocol):
    """What listing needs of a :class:`~.store.Store` (which imports this module)."""

    path: Path

    @property
    def format(self) -> int: ...

    def versions(self) -> list[VersionRecord]: ...

    def _delta(self, name: str, version: int | None = None): ...


__all__ = [
    "changed_files",
    "file_sums",
    "held_by_version",
    "list_files",
    "recorded_files",
    "table_files",
]


def rel_path(path: str, base: Path) -> str:
    """A data file's path in its table's folder (POSIX), as version records name it."""
    return Path(path).resolve().relative_to(base).as_posix()


def list_files(store: Store, name: str, table_version: int) -> TableFiles:
    """Table ``name`` at its own ``table_version``: the data files its Delta log lists, read
    from the disk now (:meth:`Store.files` keeps them), or a clear :class:`LibraryError`."""
    return table_files(store, name, table_version, store._delta(name, table_version).file_uris())


def recorded_files(records: list[VersionRecord], name: str, version: int) -> list[str] | None:
    """The data files (paths in the table's folder) of table ``name`` at library ``version``
    by the version ``records`` (all of them, oldest first): what the records up to it
    added less what they removed, newest version's first (as the Delta log lists them, so
    reads see the rows in the same order either way); None, to be listed from the log,
    when one of them was written before records named what was removed, or the records
    are not every version from 0 with the table's version never going back (a lost or
    edited record: ``verify`` names it)."""
    if [r.version for r in records] != list(range(len(records))) or version >= len(records):
        return None
    table = [r.tables[name] for r in records]
    if any(b < a for a, b in itertools.pairwise(table)):
        return None
    held = next(itertools.islice(held_by_version(records, name), version, None))
    if held is None:
        return None
    return [f for r in reversed(records[: version + 1]) for f in (r.files or {}).get(name) or {} if f in held]


def held_by_version(records: list[VersionRecord], name: str) -> Iterator[set[str] | None]:
    """The data files of table ``name`` by the version ``records`` (oldest first), version
    after version: what they added less what they removed (None from the first record
    written before records named what was removed)."""
    held: set[str] | None = set()
    for r in records:
        if held is None or r.files is None or r.removed is None:
            held = None
        else:
            held = (held - set(r.removed.get(name, ()))) | set(r.files.get(name) or {})
        yield held


def table_files(store: Store, name: str, table_version: int, files: list[str]) -> TableFiles:
    """:class:`TableFiles` of table ``name`` v``table_version`` holding data ``files``
    (absolute paths, or paths in the table's folder), each checked to be there and inside
    the table, with its partition values and its record's checksum."""
    base = (store.path / name).resolve()
    odd = [f for f in files if not os.path.isabs(f) and posixpath.normpath(f) != f]
    if odd:  # a record names its files as rel_path writes them: one spelling, one checksum
        raise LibraryError(f"table {name} v{table_version}: a version record names {odd[0]!r}", store.path)
    paths = [str(base / f) if not os.path.isabs(f) else f for f in files]
    missing = [f for f in paths if not os.path.isfile(f)]
    if missing:
        raise LibraryError(
            f"table {name} v{table_version} lists {len(missing)} data file(s) that are gone, "
            f"e.g. {Path(missing[0]).name}",
            store.path,
        )
    listed = []
    for f in paths:  # partition values from the hive-style directories (key=value)
        path = Path(f).resolve()
        if not path.is_relative_to(base):
            raise LibraryError(
                f"table {name} v{table_version} lists a data file outside the table: {f}", store.path
            )
        rel = path.relative_to(base).parts[:-1]
        listed.append((f, dict(unquote(p).split("=", 1) for p in rel if "=" in p)))
    sums = file_sums(store, name)
    known = {f: sums[rel_path(f, base)] for f, _ in listed if rel_path(f, base) in sums}
    return TableFiles(name, tuple(listed), SCHEMAS_BY_FORMAT[store.format][name], store.path, known)


def file_sums(store: Store, name: str) -> dict[str, tuple[int, str]]:
    """Each data file of table ``name`` that a version record checksummed (its path in
    the table's folder) → (bytes, sha256): every version's files as written."""
    out: dict[str, tuple[int, str]] = {}
    for r in store.versions():
        for f, (size, sha) in ((r.files or {}).get(name) or {}).items():
            out[f] = (size, sha)
    return out


def changed_files(store: Store, name: str, before: int, after: int) -> tuple[dict[str, list], list[str]]:
    """What table ``name`` gained and lost from Delta version ``before`` to ``after`` (a
    version record's share): the data files added, each → [bytes, sha256], and the data
    files removed (paths in the table's folder, sorted)."""
    base = (store.path / name).resolve()
    old = {rel_path(f, base) for f in store._delta(name, before).file_uris()} if before >= 0 else set()
    new = {rel_path(f, base): f for f in store._delta(name, after).file_uris()}
    added = {rel: [os.path.getsize(f), sha256_of(f)] for rel, f in new.items() if rel not in old}
    return added, sorted(old - set(new))
