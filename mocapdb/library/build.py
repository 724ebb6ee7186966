"""Building the faiss indexes of a library version: one per body part and condition,
over that version's segments, on features standardised and weighted by a
:class:`~mocapdb.signals.features.FeatureScaler` fitted on the same segments.

Files live in ``LIB/indexes/``, named
``<spec hash>_<part>_<condition>_<digest of the segment ids>_<kind>`` (so versions with the
same segments share an index): ``.faiss`` (the index), ``.rows.arrow`` (its segments'
:data:`~mocapdb.library.indexes.ROW_COLUMNS` in index order, Arrow IPC, memory-mappable)
and ``.json`` (the scaler); the manifest (:mod:`.manifest`) lists them. Only ingest and
``mocapdb index`` build; reads never do (:func:`~mocapdb.library.indexes.load_index`).

An approximate index built for ``auto`` has its search effort (HNSW ``efSearch``, IVF-PQ
``nprobe``) raised by :func:`~mocapdb.library.recall.tune_search` until its recall@1
against exact search reaches :data:`~mocapdb.library.recall.TARGET_RECALL` on held-out
library segments, or a ceiling; what it reached is recorded.
"""

from __future__ import annotations

import hashlib
import json
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pyarrow as pa

from ..core.atomic import atomic_write, atomic_write_text
from ..core.body import PARTS
from ..signals.features import FeatureScaler, FeatureSpec
from .calibration import ClipFrames, confidence_curve
from .indexes import ROW_COLUMNS
from .kinds import INDEX_KINDS, KINDS, build_index, load_faiss
from .manifest import FILES, checksums, intact, member, read_manifest, update_manifest
from .recall import estimate_recall, tune_search
from .schema import list_column
from .store import Store


def _name(spec: FeatureSpec, part: str, condition: str, digest: str, kind: str) -> str:
    return f"{spec.hash}_{part}_{condition}_{digest}_{kind}"


def _digest(ids: np.ndarray) -> str:
    """12 hex digits naming a set of segment ids (given sorted)."""
    h = hashlib.sha256()
    for block in range(0, len(ids), 65_536):
        h.update("\n".join(ids[block : block + 65_536].tolist()).encode())
        h.update(b"\n")
    return h.hexdigest()[:12]


def _usable(entry: dict | None, folder: Path, kind: str, params: dict | None) -> bool:
    """Whether an existing index serves a request for ``kind`` and ``params``; a request
    for a kind by name also checks the files' checksums (so ``mocapdb index --kind flat``
    rebuilds a damaged index). An index built before confidence curves were calibrated
    does not serve (``mocapdb index`` or the next ingest calibrates it)."""
    return (
        entry is not None
        and "confidence" in entry
        and all(member(folder, entry[f]).is_file() for f in FILES)
        and (kind == "auto" or entry["kind"] == kind)
        and all(entry["params"].get(k) == v for k, v in (params or {}).items())
        and (kind == "auto" or intact(entry, folder))
    )


def build_indexes(
    store: Store,
    version: int | str | None = None,
    kind: str = "auto",
    params: dict | None = None,
    progress: Callable[[int, int, str], None] | None = None,
) -> list[dict]:
    """Build every missing or stale index of a library version; return its manifest
    entries (one per part and condition that has segments). ``kind`` other than ``auto``
    (and any ``params``) rebuilds indexes that differ.

    An index is named by its feature spec, part, condition, kind and a digest of its
    segment ids, so versions whose segments of a part and condition are the same share one
    index: an ingest of lying clips does not rebuild the standing indexes. ``progress`` is
    called (done, total, "part condition") after each.
    """
    if kind not in KINDS:
        raise ValueError(f"index kind must be one of {', '.join(KINDS)}, got {kind!r}")
    rec = store.resolve(version)
    folder = store.path / "indexes"
    manifest = read_manifest(store)
    entries = {e["name"]: e for e in manifest["entries"]}
    known = [entries.get(n) for n in manifest["versions"].get(str(rec.version), [None])]
    if known and all(_usable(e, folder, kind, params) for e in known):
        return known  # type: ignore[return-value]
    todo = _Segments(store, rec.version)
    frames = ClipFrames(store, rec.version)  # the clips' rotations, read once for every part
    wanted, built = [], []
    for done, (part, cond) in enumerate(todo.pairs, 1):
        if progress:
            progress(done - 1, len(todo.pairs), f"{part} {cond}")
        where, digest = todo.of(part, cond)
        key = (store.spec.hash, part, cond, digest)
        same = [
            e
            for e in entries.values()
            if (e["spec_hash"], e["part"], e["condition"], e["digest"]) == key
            and _usable(e, folder, kind, params)
        ]
        if same:
            wanted.append(same[0])
            continue
        entry = _build_one(store, todo, part, cond, where, digest, kind, params, frames)
        entries[entry["name"]] = entry
        built.append(entry)
        wanted.append(entry)
    if progress:
        progress(len(todo.pairs), len(todo.pairs), "done")
    update_manifest(store, built, rec.version, [e["name"] for e in wanted])
    return wanted


class _Segments:
    """The segments of one library version as index building reads them: the row columns
    (:data:`~mocapdb.library.indexes.ROW_COLUMNS`) at once, the features only if an index
    must be built."""

    def __init__(self, store: Store, version: int) -> None:
        self.store, self.version = store, version
        self.rows = store.table("segments", version, columns=list(ROW_COLUMNS))  # what the row files hold
        self.parts = np.asarray(self.rows.column("part").to_pylist(), dtype=object)
        self.conds = np.asarray(self.rows.column("condition").to_pylist(), dtype=object)
        self.ids = np.asarray(self.rows.column("segment_id").to_pylist(), dtype=object)
        self.pairs = [
            (part, cond) for part in PARTS for cond in sorted(set(self.conds[self.parts == part].tolist()))
        ]
        self._features: np.ndarray | None = None

    def of(self, part: str, cond: str) -> tuple[np.ndarray, str]:
        """Rows of ``part`` from ``cond`` in a stable order (by segment id), and their digest."""
        where = np.flatnonzero((self.parts == part) & (self.conds == cond))
        where = where[np.argsort(self.ids[where], kind="stable")]
        return where, _digest(self.ids[where])

    @property
    def features(self) -> np.ndarray:
        """Every row's raw feature vector (n, dim), read on first use."""
        if self._features is None:
            table = self.store.table("segments", self.version, columns=["features"])
            self._features = list_column(table, "features", self.store.spec.dim)
        return self._features


def _build_one(
    store: Store,
    segs: _Segments,
    part: str,
    cond: str,
    where: np.ndarray,
    digest: str,
    kind: str,
    params: dict | None,
    frames: ClipFrames,
) -> dict:
    """Build, tune and write the index of ``part`` from ``cond`` over rows ``where``; its
    manifest entry (its confidence calibrated on clip rotations read by ``frames``)."""
    spec, folder = store.spec, store.path / "indexes"
    folder.mkdir(parents=True, exist_ok=True)
    x = segs.features[where]
    scaler = FeatureScaler.fit(x, spec)
    z = scaler.transform(x)
    index, used, full = build_index(z, kind, **(params or {}))
    if INDEX_KINDS[used].knob is None:  # exact
        recall = {"recall@1": 1.0, "recall@5": 1.0}
    elif INDEX_KINDS[used].knob in (params or {}):  # asked for: measured, not changed
        recall = estimate_recall(index, z)
    else:
        full, recall = tune_search(index, used, z, full)
    name = _name(spec, part, cond, digest, used)
    faiss = load_faiss()
    atomic_write(folder / f"{name}.faiss", lambda tmp: faiss.write_index(index, tmp))
    rows = segs.rows.take(pa.array(where))
    atomic_write(folder / f"{name}.rows.arrow", lambda tmp: _write_arrow(tmp, rows))
    atomic_write_text(folder / f"{name}.json", json.dumps({"scaler": scaler.to_json()}))
    entry = {
        "name": name,
        "file": f"{name}.faiss",
        "rows": f"{name}.rows.arrow",
        "meta": f"{name}.json",
        "part": part,
        "condition": cond,
        "digest": digest,
        "spec_hash": spec.hash,
        "n": len(where),
        "kind": used,
        "params": full,
        "recall": recall,
    }
    mine = np.flatnonzero(segs.parts == part)  # calibration queries: the part's segments of every condition
    entry["confidence"] = confidence_curve(
        store,
        segs.version,
        index,
        scaler,
        rows,
        segs.rows.take(pa.array(mine)),
        segs.features[mine],
        part,
        frames=frames,
    )
    entry["sha256"] = checksums(folder, entry)
    entry["bytes"] = {f: member(folder, entry[f]).stat().st_size for f in FILES}
    return entry


def _write_arrow(tmp: str, table: pa.Table) -> None:
    with pa.OSFile(tmp, "wb") as sink, pa.ipc.new_file(sink, table.schema) as writer:
        writer.write_table(table)
