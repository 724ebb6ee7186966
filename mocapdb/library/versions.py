"""Library versions: the record naming each table's version, names of subjects and tags,
and the JSON files of the store written atomically."""

from __future__ import annotations

import json
import os
import re
from dataclasses import dataclass, field
from datetime import UTC, datetime
from pathlib import Path
from typing import TYPE_CHECKING

from ..core.atomic import atomic_write_text
from ..core.errors import LibraryError
from .schema import TABLES

if TYPE_CHECKING:
    from deltalake import CommitProperties


@dataclass(frozen=True)
class VersionRecord:
    """One library version: the version of each table, and what the commit added."""

    version: int
    tables: dict[str, int]
    time: str
    added: dict = field(default_factory=dict)
    note: str = ""
    rows: dict[str, int] | None = None  #: rows of each table at this version (None: not recorded)
    #: per table, each data file this version added (path in the table's folder) → its
    #: [bytes, sha256] (None: written before files were checksummed)
    files: dict[str, dict[str, list]] | None = None
    #: per table, the data files this version removed (a forced re-ingest's rewrite; paths
    #: in the table's folder); None: written before records named them, so the files of
    #: this version and later ones are read from the Delta log
    removed: dict[str, list[str]] | None = None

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
        if self.files is not None:
            out["files"] = self.files
        if self.removed is not None:
            out["removed"] = self.removed
        return out

    @classmethod
    def from_json(cls, d: dict) -> VersionRecord:
        """The record stored by :meth:`to_json` (``KeyError``/``TypeError``/``ValueError``
        if it is not one)."""
        tables = {str(k): int(v) for k, v in d["tables"].items()}
        if set(tables) != set(TABLES):
            raise ValueError("tables")
        rows, files, removed = d.get("rows"), d.get("files"), d.get("removed")
        return cls(
            int(d["version"]),
            tables,
            str(d["time"]),
            dict(d.get("added", {})),
            str(d.get("note", "")),
            None if rows is None else {str(k): int(v) for k, v in rows.items()},
            None
            if files is None
            else {str(t): {str(f): [int(v[0]), str(v[1])] for f, v in fs.items()} for t, fs in files.items()},
            None if removed is None else {str(t): [_path(f) for f in _list(fs)] for t, fs in removed.items()},
        )


def _list(x: object) -> list:
    """``x`` if it is a JSON list (a record's ``removed`` of a table), else ValueError."""
    if not isinstance(x, list):
        raise ValueError("not a list")
    return x


def _path(x: object) -> str:
    """``x`` if it is a text (a data file's path in a record), else ValueError."""
    if not isinstance(x, str):
        raise ValueError("not a path")
    return x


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


def commit_metadata(version: int, note: str, added: dict) -> CommitProperties:
    """What a Delta commit of library version ``version`` says of itself (``DeltaTable.history()``)."""
    what = {k: added[k] for k in ("subject", "condition", "stroke", "clips") if k in added}
    from deltalake import CommitProperties

    return CommitProperties(
        custom_metadata={
            "mocapdb.library_version": str(version),
            "mocapdb.note": note,
            "mocapdb.added": json.dumps(what),
        }
    )


def now() -> str:
    return datetime.now(UTC).isoformat(timespec="seconds")


def write_json_atomic(path: Path, data: dict, exclusive: bool = False) -> None:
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
