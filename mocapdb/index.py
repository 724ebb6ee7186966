"""faiss indexes of library segments, one per body part and condition.

An index is built for one library version and feature spec from that version's
segments of one part (``l_arm``, ``r_arm``, ``l_leg``, ``r_leg``) and condition, on features
standardised and weighted by a :class:`~mocapdb.features.FeatureScaler` fitted on the same
segments. Files live in ``LIB/indexes/``, named ``v<version>_<spec hash>_<part>_<condition>``
(``.faiss`` plus ``.json`` holding the segment ids in index order and the scaler), and are
listed in ``LIB/indexes/manifest.json``. :func:`ensure_indexes` builds what is missing or
stale. Exact search (``IndexFlatL2``) by default; HNSW above :data:`HNSW_THRESHOLD`
segments or on request, with its recall against exact search measured by
:func:`recall_at_k`.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from ._atomic import atomic_write, atomic_write_text
from .features import FeatureScaler, FeatureSpec

if TYPE_CHECKING:
    from .store import Store

__all__ = ["HNSW_THRESHOLD", "PartIndex", "build_index", "ensure_indexes", "recall_at_k", "verify_indexes"]

#: Above this many segments an index is HNSW rather than exact, unless asked otherwise.
HNSW_THRESHOLD = 200_000
PARTS: tuple[str, ...] = ("l_arm", "r_arm", "l_leg", "r_leg")


@dataclass(frozen=True, eq=False)
class PartIndex:
    """A loaded index: faiss object, segment ids in index order, scaler, and its identity."""

    part: str
    condition: str
    version: int
    spec_hash: str
    kind: str
    ids: tuple[str, ...]
    scaler: FeatureScaler
    index: object

    def search(self, features: np.ndarray, k: int = 5) -> tuple[NDArray[np.float32], NDArray[np.int64]]:
        """Squared L2 distances and positions (n, k) of the k nearest segments to raw
        ``features`` (n, dim)."""
        q = self.scaler.transform(features)
        k = min(k, len(self.ids))
        return self.index.search(np.ascontiguousarray(q), k)


def _faiss():
    import faiss

    faiss.omp_set_num_threads(1)
    return faiss


def build_index(vectors: np.ndarray, kind: str = "auto", hnsw_m: int = 32, ef_search: int = 64):
    """A faiss index over standardised ``vectors`` (n, d) float32; ``kind`` is ``flat``,
    ``hnsw`` or ``auto`` (HNSW above :data:`HNSW_THRESHOLD`). Returns (index, kind, params)."""
    faiss = _faiss()
    x = np.ascontiguousarray(vectors, dtype=np.float32)
    if kind == "auto":
        kind = "hnsw" if x.shape[0] > HNSW_THRESHOLD else "flat"
    if kind == "flat":
        index = faiss.IndexFlatL2(x.shape[1])
        params: dict = {}
    elif kind == "hnsw":
        index = faiss.IndexHNSWFlat(x.shape[1], hnsw_m)
        index.hnsw.efSearch = ef_search
        params = {"M": hnsw_m, "efSearch": ef_search}
    else:
        raise ValueError(f"index kind must be flat, hnsw or auto, got {kind!r}")
    index.add(x)
    return index, kind, params


def recall_at_k(approx, exact, queries: np.ndarray, k: int = 1) -> float:
    """Fraction of the exact k nearest neighbours that ``approx`` also returns."""
    q = np.ascontiguousarray(queries, dtype=np.float32)
    _, a = approx.search(q, k)
    _, e = exact.search(q, k)
    hits = sum(len(set(a[i]) & set(e[i])) for i in range(q.shape[0]))
    return hits / float(q.shape[0] * k)


def _manifest_path(store: Store) -> Path:
    return store.path / "indexes" / "manifest.json"


def _read_manifest(store: Store) -> dict:
    path = _manifest_path(store)
    if not path.is_file():
        return {"entries": []}
    try:
        return json.loads(path.read_text())
    except json.JSONDecodeError:
        return {"entries": []}


def _name(version: int, spec: FeatureSpec, part: str, condition: str) -> str:
    return f"v{version}_{spec.hash}_{part}_{condition}"


def ensure_indexes(store: Store, version: int | str | None = None, kind: str = "auto") -> list[dict]:
    """Build every missing or stale index of a library version; return its manifest
    entries (one per part and condition that has segments)."""
    faiss = _faiss()
    from .store import list_column

    rec = store.resolve(version)
    spec = store.spec
    segs = store.table("segments", rec.version, columns=["segment_id", "part", "condition", "features"])
    manifest = _read_manifest(store)
    entries = {e["name"]: e for e in manifest["entries"]}
    wanted = []
    parts = np.asarray(segs.column("part").to_pylist(), dtype=object)
    conds = np.asarray(segs.column("condition").to_pylist(), dtype=object)
    feats = list_column(segs, "features", spec.dim) if len(segs) else np.zeros((0, spec.dim))
    ids = np.asarray(segs.column("segment_id").to_pylist(), dtype=object)
    changed = False
    for part in PARTS:
        for cond in sorted(set(conds[parts == part].tolist())):
            name = _name(rec.version, spec, part, cond)
            rows = (parts == part) & (conds == cond)
            folder = store.path / "indexes"
            entry = entries.get(name)
            fresh = (
                entry is not None
                and (folder / entry["file"]).is_file()
                and (folder / entry["meta"]).is_file()
                and entry["n"] == int(rows.sum())
                and (kind == "auto" or entry["kind"] == kind)
            )
            if not fresh:
                folder.mkdir(parents=True, exist_ok=True)
                order = np.argsort(ids[rows])  # a stable order: by segment id
                x = feats[rows][order]
                scaler = FeatureScaler.fit(x, spec)
                index, used, params = build_index(scaler.transform(x), kind)
                atomic_write(folder / f"{name}.faiss", lambda tmp, ix=index: faiss.write_index(ix, tmp))
                meta = {"ids": ids[rows][order].tolist(), "scaler": scaler.to_json()}
                atomic_write_text(folder / f"{name}.json", json.dumps(meta))
                entry = {
                    "name": name,
                    "file": f"{name}.faiss",
                    "meta": f"{name}.json",
                    "part": part,
                    "condition": cond,
                    "version": rec.version,
                    "spec_hash": spec.hash,
                    "n": int(rows.sum()),
                    "kind": used,
                    "params": params,
                }
                entries[name] = entry
                changed = True
            wanted.append(entry)
    if changed:
        listing = {"entries": sorted(entries.values(), key=lambda e: e["name"])}
        atomic_write_text(_manifest_path(store), json.dumps(listing, indent=1))
    return wanted


def load_index(store: Store, part: str, condition: str, version: int | str | None = None) -> PartIndex:
    """The index of ``part`` and ``condition`` for a library version (built if needed)."""
    faiss = _faiss()
    from .store import LibraryError

    rec = store.resolve(version)
    entries = ensure_indexes(store, rec.version)
    for e in entries:
        if e["part"] == part and e["condition"] == condition:
            folder = store.path / "indexes"
            meta = json.loads((folder / e["meta"]).read_text())
            return PartIndex(
                part,
                condition,
                rec.version,
                e["spec_hash"],
                e["kind"],
                tuple(meta["ids"]),
                FeatureScaler.from_json(meta["scaler"]),
                faiss.read_index(str(folder / e["file"])),
            )
    have = sorted({(e["part"], e["condition"]) for e in entries})
    raise LibraryError(
        f"version {rec.version} has no {part} segments from {condition}; it has {have or 'none'}", store.path
    )


def verify_indexes(store: Store) -> list[str]:
    """Problems with the index manifest: missing files, unknown versions, wrong sizes."""
    faiss = _faiss()
    problems = []
    folder = store.path / "indexes"
    versions = {r.version for r in store.versions()}
    for e in _read_manifest(store)["entries"]:
        f = folder / e["file"]
        if not f.is_file() or not (folder / e["meta"]).is_file():
            problems.append(f"index {e['name']}: file missing")
            continue
        if e["version"] not in versions:
            problems.append(
                f"index {e['name']}: built for version {e['version']}, which the library does not have"
            )
            continue
        try:
            n = faiss.read_index(str(f)).ntotal
        except RuntimeError as exc:
            problems.append(f"index {e['name']}: unreadable ({exc})")
            continue
        if n != e["n"]:
            problems.append(f"index {e['name']}: holds {n} vectors, manifest says {e['n']}")
    return problems
