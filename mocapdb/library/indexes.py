"""A library version's faiss index of one part and condition, loaded for search
(:func:`load_index`, read-only: it never builds or writes), and what a search returns.

Loading can memory-map the stored vectors (``mmap=True``), so many large indexes can be
open at once and only the pages a search touches are read.
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pyarrow as pa
from numpy.typing import NDArray

from ..core.errors import LibraryError
from ..signals.features import FeatureScaler
from .calibration import confidence_at
from .kinds import deserialize_index, read_index
from .manifest import FILES, member, read_manifest
from .store import Store
from .tables import SegmentRow

#: Columns of a segment kept beside its index, in index order (``.rows.arrow``): what a
#: match needs (a :class:`~mocapdb.library.store.SegmentRow`), readable by position without
#: touching the segments table.
ROW_COLUMNS: tuple[str, ...] = SegmentRow.COLUMNS


@dataclass(frozen=True, eq=False)
class PartIndex:
    """A loaded index: faiss object, its segments' rows in index order (:data:`ROW_COLUMNS`,
    an Arrow table), scaler, and its identity."""

    part: str
    condition: str
    version: int
    spec_hash: str
    kind: str
    rows: pa.Table
    scaler: FeatureScaler
    index: object
    params: dict | None = None
    curve: dict | None = None  #: the confidence curve (:func:`~mocapdb.library.calibration.confidence_curve`)

    def confidence(self, distances: np.ndarray) -> np.ndarray:
        """The probability-like confidence in [0, 1] of matches at squared feature
        ``distances``: how often the library's own matches at such a distance had their
        bones within :data:`~mocapdb.library.calibration.WITHIN_DEG` of the truth
        (:mod:`mocapdb.library.calibration`); NaN when the index has no curve (built before
        it was kept, or of sensor-only clips)."""
        return confidence_at(self.curve, distances)

    @property
    def ids(self) -> pa.ChunkedArray:
        """Segment ids in index order."""
        return self.rows.column("segment_id")

    def __len__(self) -> int:
        return self.rows.num_rows

    def search(self, features: np.ndarray, k: int = 5) -> tuple[NDArray[np.float32], NDArray[np.int64]]:
        """Squared L2 distances and positions (n, k) of the k nearest segments to raw
        ``features`` (n, dim); position -1 where fewer than k were found."""
        q = self.scaler.transform(features)
        k = min(k, len(self))
        return self.index.search(np.ascontiguousarray(q), k)

    def segment_id(self, position: int) -> str:
        """The segment id at an index position."""
        return self.ids[int(position)].as_py()


def read_rows(path: str | Path, mmap: bool = False) -> pa.Table:
    """An index's segment rows (``.rows.arrow``); ``mmap`` maps them without copying."""
    source = pa.memory_map(str(path)) if mmap else pa.OSFile(str(path))
    return pa.ipc.open_file(source).read_all()


def _rebuild(store: Store, version: int) -> str:
    return f"`mocapdb index {store.path} --version {version}`"


def version_entries(store: Store, version: int | str | None = None) -> list[dict]:
    """The manifest entries of the indexes library ``version`` uses (one per part and
    condition that has segments), read without writing anything: a version whose indexes
    were never built, or whose files are gone, is a :class:`LibraryError` naming the
    ``mocapdb index`` command that builds them."""
    rec = store.resolve(version)
    manifest = read_manifest(store)
    names = manifest["versions"].get(str(rec.version))
    if names is None:
        if rec.rows is not None and rec.rows.get("segments") == 0:
            return []  # nothing to index
        raise LibraryError(
            f"version {rec.version} has no indexes built; build them with {_rebuild(store, rec.version)}",
            store.path,
        )
    entries = {e["name"]: e for e in manifest["entries"]}
    folder = store.path / "indexes"
    for n in names:
        e = entries.get(n)
        if e is None or not all(member(folder, e[f]).is_file() for f in FILES):
            raise LibraryError(
                f"index {n} of version {rec.version} is missing; rebuild it with "
                f"{_rebuild(store, rec.version)}",
                store.path,
            )
    return [entries[n] for n in names]


def _read_checked(path: Path, entry: dict, key: str, mmap: bool) -> bytes | None:
    """The bytes of an index file, checked against the SHA-256 the manifest recorded
    (None with ``mmap``: the file is mapped, not read, and only its size is checked)."""
    size = entry.get("bytes", {}).get(key)
    if mmap:
        if size is not None and path.stat().st_size != size:
            raise ValueError(f"{path.name} is {path.stat().st_size} bytes, the manifest says {size}")
        return None
    data = path.read_bytes()
    want = entry.get("sha256", {}).get(key)
    if want is not None and hashlib.sha256(data).hexdigest() != want:
        raise ValueError(f"{path.name} does not hold what was written (checksum)")
    return data


def _open(store: Store, e: dict, mmap: bool) -> tuple[FeatureScaler, pa.Table, object]:
    """The scaler, rows and faiss index of manifest entry ``e``, each file checked
    (:func:`_read_checked`)."""
    folder = store.path / "indexes"
    meta = _read_checked(member(folder, e["meta"]), e, "meta", False)
    scaler = FeatureScaler.from_json(json.loads(meta)["scaler"])
    rows_path, index_path = member(folder, e["rows"]), member(folder, e["file"])
    rows_data = _read_checked(rows_path, e, "rows", mmap)
    rows = read_rows(rows_path, mmap=True) if rows_data is None else pa.ipc.open_file(rows_data).read_all()
    index_data = _read_checked(index_path, e, "file", mmap)
    index = read_index(index_path, mmap=True) if index_data is None else deserialize_index(index_data)
    return scaler, rows, index


def load_index(
    store: Store, part: str, condition: str, version: int | str | None = None, mmap: bool = False
) -> PartIndex:
    """The index of ``part`` and ``condition`` for a library version, read-only (it is
    built by ingest and ``mocapdb index``, never here); ``mmap`` maps its vectors and
    segment rows from disk instead of reading them. Files whose checksum (or, mapped,
    whose size) disagrees with the manifest are refused, naming the command that rebuilds
    them."""
    rec = store.resolve(version)
    entries = version_entries(store, rec.version)
    e = next((e for e in entries if e["part"] == part and e["condition"] == condition), None)
    if e is None:
        have = sorted({(e["part"], e["condition"]) for e in entries})
        raise LibraryError(
            f"version {rec.version} has no {part} segments from {condition}; it has {have or 'none'}",
            store.path,
        )
    rebuild = f"rebuild it with `mocapdb index {store.path} --version {rec.version} --kind {e['kind']}`"
    if e["spec_hash"] != store.spec.hash:  # features the index was not built from: wrong answers
        raise LibraryError(
            f"index {e['name']} was built for feature spec {e['spec_hash']}, but library.json states "
            f"{store.spec.hash}: its feature_spec was edited; restore it",
            store.path,
        )
    try:
        scaler, rows, index = _open(store, e, mmap)
    except (OSError, RuntimeError, ValueError, KeyError, TypeError, pa.ArrowException) as exc:
        why = str(exc) if isinstance(exc, ValueError) else type(exc).__name__
        raise LibraryError(f"index {e['name']} is damaged ({why}); {rebuild}", store.path) from None
    if index.ntotal != e["n"] or rows.num_rows != e["n"] or scaler.mean.shape != (store.spec.dim,):
        raise LibraryError(f"index {e['name']} does not match its manifest entry; {rebuild}", store.path)
    return PartIndex(
        part,
        condition,
        rec.version,
        e["spec_hash"],
        e["kind"],
        rows,
        scaler,
        index,
        e["params"],
        e.get("confidence") if isinstance(e.get("confidence"), dict) else None,
    )
