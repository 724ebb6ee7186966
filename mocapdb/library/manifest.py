"""The index manifest, ``LIB/indexes/manifest.json``: every index file with its kind,
parameters, recall, confidence curve and checksums, and which indexes each library version uses.
Read without the lock (it is replaced atomically); changed only under the library's
writer lock."""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

from ..core.atomic import atomic_write_text
from ..core.errors import LibraryError
from .kinds import INDEX_KINDS
from .store import Store


def manifest_path(store: Store) -> Path:
    return store.path / "indexes" / "manifest.json"


#: The files of an index entry, by manifest key.
FILES = ("file", "meta", "rows")


_ENTRY_KEYS = {
    "name",
    "file",
    "meta",
    "rows",
    "part",
    "condition",
    "digest",
    "spec_hash",
    "n",
    "kind",
    "params",
}


def member(folder: Path, name: object) -> Path:
    """``folder / name`` for a plain file name of ``folder`` that the manifest gives; a
    :class:`LibraryError` for anything that could reach outside it."""
    if not isinstance(name, str) or name in ("", ".", "..") or "/" in name or "\\" in name or "\x00" in name:
        raise LibraryError(
            f"the index manifest names {name!r}, which is not a file of indexes/", folder.parent
        )
    return folder / name


def _entry_problem(e: object, folder: Path) -> str | None:
    """Why a manifest entry cannot be trusted (None if it can)."""
    if not isinstance(e, dict) or not _ENTRY_KEYS <= set(e):
        return "an index entry of the manifest is malformed"
    try:
        for f in FILES:
            member(folder, e[f])
    except LibraryError as exc:
        return f"index {e.get('name')!r}: {exc.problem}"
    if e["kind"] not in INDEX_KINDS or not isinstance(e["params"], dict) or not isinstance(e["n"], int):
        return f"index {e.get('name')!r}: malformed entry"
    return None


def read_manifest(store: Store, strict: bool = False) -> dict:
    """The index manifest. Entries that cannot be trusted (malformed, or naming a path
    outside ``indexes/``) are left out, to be rebuilt; with ``strict`` a damaged manifest
    is an error instead (for commands that delete files by it, and for verify)."""
    path = manifest_path(store)
    empty: dict = {"entries": [], "versions": {}}
    if not path.is_file():
        return empty
    try:
        data = json.loads(path.read_text())
        if not isinstance(data, dict) or not isinstance(data.get("entries", []), list):
            raise ValueError("not a manifest")
        versions = data.get("versions", {})
        if not isinstance(versions, dict) or not all(isinstance(v, list) for v in versions.values()):
            raise ValueError("malformed version lists")
    except (json.JSONDecodeError, UnicodeDecodeError, ValueError) as exc:
        if strict:
            raise LibraryError(f"the index manifest is corrupt ({exc})", store.path) from None
        return empty
    folder = store.path / "indexes"
    entries = []
    for e in data.get("entries", []):
        problem = _entry_problem(e, folder)
        if problem and strict:
            raise LibraryError(problem, store.path)
        # entries of the layout before indexes were shared between versions are rebuilt
        if problem is None and "digest" in e:
            entries.append(e)
    return {"entries": entries, "versions": versions}


def checksums(folder: Path, entry: dict) -> dict[str, str]:
    """sha256 of each file of an index entry."""
    out = {}
    for f in FILES:
        h = hashlib.sha256()
        with open(member(folder, entry[f]), "rb") as fh:
            for block in iter(lambda: fh.read(1 << 20), b""):
                h.update(block)
        out[f] = h.hexdigest()
    return out


def intact(entry: dict, folder: Path) -> bool:
    """Whether an entry's files hold what was written (entries without checksums, from
    before they were kept, count as intact)."""
    sums = entry.get("sha256")
    if not sums:
        return True
    try:
        return checksums(folder, entry) == sums
    except OSError:
        return False


def update_manifest(store: Store, built: list[dict], version: int, names: list[str]) -> None:
    """Add ``built`` entries and the index names of ``version`` to the manifest, re-read
    under the library's writer lock so concurrent builders do not drop each other's."""
    with store.lock():
        manifest = read_manifest(store)
        entries = {e["name"]: e for e in manifest["entries"]}
        entries.update({e["name"]: e for e in built})
        if not built and manifest["versions"].get(str(version)) == names:
            return
        manifest["versions"][str(version)] = names
        listing = {
            "entries": sorted(entries.values(), key=lambda e: e["name"]),
            "versions": dict(sorted(manifest["versions"].items(), key=lambda kv: int(kv[0]))),
        }
        atomic_write_text(manifest_path(store), json.dumps(listing, indent=1))


def prune_indexes(store: Store, keep: set[int] | None = None) -> dict:
    """Delete the index files that no kept version uses: by default the latest version's
    and tagged versions' indexes stay. Another version answers again once its
    indexes are rebuilt by ``mocapdb index LIB --version N``: a read never builds. Returns
    what was removed (names, bytes)."""
    keep = set(keep) if keep is not None else {store.latest().version, *store.tags().values()}
    folder = store.path / "indexes"
    with store.lock():
        manifest = read_manifest(store, strict=True)  # it says what to delete: trust it whole or not at all
        versions = {v: names for v, names in manifest["versions"].items() if int(v) in keep}
        used = {n for names in versions.values() for n in names}
        dropped = [e for e in manifest["entries"] if e["name"] not in used]
        listing = {"entries": [e for e in manifest["entries"] if e["name"] in used], "versions": versions}
        atomic_write_text(manifest_path(store), json.dumps(listing, indent=1))
        freed = 0
        for e in dropped:  # after the manifest no longer lists them; open readers keep their maps
            for f in FILES:
                path = member(folder, e[f])
                if path.is_file():
                    freed += path.stat().st_size
                    path.unlink()
    return {"removed": [e["name"] for e in dropped], "bytes": freed, "kept_versions": sorted(keep)}
