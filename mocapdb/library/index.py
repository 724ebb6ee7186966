"""faiss indexes of library segments, one per body part and condition.

An index is built for one library version and feature spec from that version's
segments of one part (``l_arm``, ``r_arm``, ``l_leg``, ``r_leg``) and condition, on features
standardised and weighted by a :class:`~mocapdb.signals.features.FeatureScaler` fitted on the same
segments. Files live in ``LIB/indexes/``, named
``<spec hash>_<part>_<condition>_<digest of the segment ids>_<kind>`` (so versions with the
same segments share an index): ``.faiss`` (the index), ``.rows.arrow`` (its segments'
:data:`ROW_COLUMNS` in index order, Arrow IPC, memory-mappable) and ``.json`` (the
scaler). ``LIB/indexes/manifest.json`` lists every index with its kind, parameters and
recall against exact search measured when it was built, and which indexes each library
version uses.
:func:`ensure_indexes` builds what is missing or stale.

Kinds (:data:`INDEX_KINDS`, one :class:`IndexKind` each: parameters, build, search
setting; :func:`choose_kind` picks one by size unless asked):

* ``flat``: exact search (``IndexFlatL2``), up to :data:`FLAT_MAX` segments;
* ``hnsw``: a graph (``IndexHNSWFlat``), up to :data:`HNSW_MAX` segments;
* ``ivfpq``: inverted lists of product-quantised codes re-ranked by exact distances
  (``IndexRefineFlat`` over ``IndexIVFPQ``), above that.

An approximate index built for ``auto`` has its search effort (HNSW ``efSearch``, IVF-PQ
``nprobe``) raised by :func:`tune_search` until its recall@1 against exact search reaches
:data:`TARGET_RECALL` on held-out library segments, or a ceiling; what it reached is
recorded, so a library whose vectors are hard to search says so.

Loading can memory-map the stored vectors (``mmap=True``), so many large indexes can be
open at once and only the pages a search touches are read.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pyarrow as pa
from numpy.typing import NDArray

from ..core.atomic import atomic_write, atomic_write_text
from ..core.body import PARTS
from ..signals.features import FeatureScaler, FeatureSpec
from .store import LibraryError, SegmentRow, Store, list_column

__all__ = [
    "FLAT_MAX",
    "HNSW_MAX",
    "INDEX_KINDS",
    "KINDS",
    "ROW_COLUMNS",
    "IndexKind",
    "PartIndex",
    "build_index",
    "choose_kind",
    "ensure_indexes",
    "estimate_recall",
    "load_index",
    "neighbour_spread",
    "prune_indexes",
    "read_index",
    "read_rows",
    "recall_at_k",
    "tune_search",
    "verify_indexes",
    "verify_library",
]

#: Up to this many segments an ``auto`` index is exact.
FLAT_MAX = 200_000
#: Up to this many segments an ``auto`` index is HNSW; above, IVF-PQ (HNSW holds every
#: vector and its graph in memory: about 0.65 kB per segment).
HNSW_MAX = 2_000_000
#: Library vectors drawn as queries when a built index's recall is measured.
RECALL_QUERIES = 256
#: Recall@1 against exact search that an ``auto`` approximate index is tuned to reach.
TARGET_RECALL = 0.95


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
    spread: tuple[float, ...] | None = (
        None  #: quantiles 0, 5, …, 100 % of the library's own nearest-neighbour distances
    )

    def quality(self, distances: np.ndarray) -> np.ndarray:
        """How usual a match at squared feature ``distances`` is for this library, in [0, 1]:
        the fraction of the library's own segments whose nearest other segment is farther
        (1: closer than any; 0: farther than all — outside what the library has seen). NaN
        when the index does not know its spread (built before it was kept)."""
        d = np.asarray(distances, dtype=np.float64)
        if self.spread is None:
            return np.full(d.shape, np.nan)
        q = np.asarray(self.spread)
        return 1.0 - np.interp(d, q, np.linspace(0.0, 1.0, q.size), left=0.0, right=1.0)

    def novelty(self, distances: np.ndarray) -> np.ndarray:
        """Squared feature ``distances`` over the library's median distance between its
        subjects' segments (1: as far as one library subject from another); NaN unknown."""
        d = np.asarray(distances, dtype=np.float64)
        if self.spread is None:
            return np.full(d.shape, np.nan)
        median = self.spread[len(self.spread) // 2]
        return d / median if median > 0 else np.full(d.shape, np.inf)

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


def _faiss(threads: int = 1):
    import faiss

    faiss.omp_set_num_threads(threads)
    return faiss


def _pow2(x: float) -> int:
    return 1 << max(0, round(math.log2(max(x, 1.0))))


def _flat_params(n: int, d: int) -> dict:
    return {}


def _hnsw_params(n: int, d: int) -> dict:
    return {"M": 32, "efConstruction": 80, "efSearch": 64}


def _ivfpq_params(n: int, d: int) -> dict:
    # faiss wants >= 39 training points per list and 2**nbits per sub-quantiser
    nlist = int(max(1, min(_pow2(4 * math.sqrt(n)), 65536, n // 39)))
    nbits = int(max(1, min(8, math.floor(math.log2(max(n / 39, 2))))))
    dsub = 4  # dimensions per sub-quantiser; the input is zero-padded to a multiple
    return {"nlist": nlist, "M": math.ceil(d / dsub), "nbits": nbits, "nprobe": 32, "k_factor": 16}


def _build_flat(faiss, x: np.ndarray, p: dict, seed: int):
    index = faiss.IndexFlatL2(x.shape[1])
    index.add(x)
    return index


def _build_hnsw(faiss, x: np.ndarray, p: dict, seed: int):
    index = faiss.IndexHNSWFlat(x.shape[1], int(p["M"]))
    index.hnsw.efConstruction = int(p["efConstruction"])
    index.add(x)
    index.hnsw.efSearch = int(p["efSearch"])
    return index


def _build_ivfpq(faiss, x: np.ndarray, p: dict, seed: int):
    n, d = x.shape
    m = int(p["M"])
    padded = m * math.ceil(d / m)
    # zero-padding to a multiple of the sub-quantisers leaves every distance as it was
    pad = faiss.RemapDimensionsTransform(d, padded, False)
    ivf = faiss.IndexIVFPQ(faiss.IndexFlatL2(padded), padded, int(p["nlist"]), m, int(p["nbits"]))
    ivf.cp.seed = seed
    ivf.pq.cp.seed = seed
    index = faiss.IndexRefineFlat(faiss.IndexPreTransform(pad, ivf))
    rng = np.random.default_rng(seed)
    sample = min(n, max(64 * int(p["nlist"]), 100_000))
    train = x if sample == n else x[np.sort(rng.choice(n, sample, replace=False))]
    index.train(train)
    index.add(x)
    ivf.nprobe = int(p["nprobe"])
    index.k_factor = float(p["k_factor"])
    return index


def _set_ef_search(index, value: int) -> None:
    index.hnsw.efSearch = value


def _set_nprobe(index, value: int) -> None:
    _faiss().extract_index_ivf(index).nprobe = value


@dataclass(frozen=True)
class IndexKind:
    """One kind of faiss index: what ``auto`` picks it for, its parameters, how it is
    built, and the search setting that trades speed for recall."""

    name: str
    description: str
    max_segments: float  #: ``auto`` picks the first kind whose maximum is not exceeded
    default_params: Callable[[int, int], dict]  #: (n vectors, d dims) → parameters
    build: Callable[..., object]  #: (faiss, vectors, parameters, seed) → index
    knob: str | None = None  #: the search setting :func:`tune_search` raises
    ceiling: Callable[[dict], int] | None = None  #: parameters → the knob's largest value
    set_knob: Callable[[object, int], None] | None = None


#: The index kinds (``auto`` chooses among them by size, in this order).
INDEX_KINDS: dict[str, IndexKind] = {
    k.name: k
    for k in (
        IndexKind("flat", "exact search (IndexFlatL2)", FLAT_MAX, _flat_params, _build_flat),
        IndexKind(
            "hnsw",
            "graph search (IndexHNSWFlat)",
            HNSW_MAX,
            _hnsw_params,
            _build_hnsw,
            "efSearch",
            lambda p: 1024,
            _set_ef_search,
        ),
        IndexKind(
            "ivfpq",
            "inverted lists of product-quantised codes, re-ranked exactly",
            math.inf,
            _ivfpq_params,
            _build_ivfpq,
            "nprobe",
            lambda p: min(1024, int(p["nlist"])),
            _set_nprobe,
        ),
    )
}
KINDS: tuple[str, ...] = ("auto", *INDEX_KINDS)


def _kind(name: str) -> IndexKind:
    if name not in INDEX_KINDS:
        raise ValueError(f"index kind must be one of {', '.join(KINDS)}, got {name!r}")
    return INDEX_KINDS[name]


def choose_kind(n: int) -> str:
    """The ``auto`` index kind for ``n`` segments."""
    return next(k.name for k in INDEX_KINDS.values() if n <= k.max_segments)


def default_params(kind: str, n: int, d: int) -> dict:
    """Build and search parameters of an index ``kind`` for ``n`` vectors of ``d`` dims."""
    return _kind(kind).default_params(n, d)


def build_index(vectors: np.ndarray, kind: str = "auto", seed: int = 0, **params):
    """A faiss index over standardised ``vectors`` (n, d) float32.

    ``kind`` is one of :data:`KINDS`; ``params`` override :func:`default_params`
    (``M``, ``efConstruction``, ``efSearch`` for HNSW; ``nlist``, ``M``, ``nbits``,
    ``nprobe``, ``k_factor`` for IVF-PQ). Built on every core, searched on one.
    Returns (index, kind, params).
    """
    faiss = _faiss(os.cpu_count() or 1)
    try:
        x = np.ascontiguousarray(vectors, dtype=np.float32)
        n, d = x.shape
        spec = _kind(choose_kind(n) if kind == "auto" else kind)
        full = {**spec.default_params(n, d), **params}
        return spec.build(faiss, x, full, seed), spec.name, full
    finally:
        faiss.omp_set_num_threads(1)


def read_index(path: str | Path, mmap: bool = False):
    """A faiss index from ``path``; ``mmap`` maps its stored vectors read-only instead
    of reading them into memory."""
    faiss = _faiss()
    flags = (faiss.IO_FLAG_MMAP_IFC | faiss.IO_FLAG_READ_ONLY) if mmap else 0
    return faiss.read_index(str(path), flags)


def recall_at_k(approx, exact, queries: np.ndarray, k: int = 1) -> float:
    """Fraction of the exact k nearest neighbours that ``approx`` also returns."""
    q = np.ascontiguousarray(queries, dtype=np.float32)
    _, a = approx.search(q, k)
    _, e = exact.search(q, k)
    return _overlap(a, e, k)


def _overlap(a: np.ndarray, e: np.ndarray, k: int) -> float:
    hits = sum(len(set(a[i, :k].tolist()) & set(e[i, :k].tolist()) - {-1}) for i in range(len(a)))
    return hits / float(len(a) * k)


class _RecallProbe:
    """Held-out library queries and their exact neighbours, computed once, to measure
    the recall of an index (or of one search setting of it) against exact search."""

    def __init__(self, vectors: np.ndarray, kmax: int = 5, n_queries: int = RECALL_QUERIES, seed: int = 0):
        faiss = _faiss()
        x = np.ascontiguousarray(vectors, dtype=np.float32)
        self.k = min(kmax + 1, x.shape[0])
        rng = np.random.default_rng(seed)
        self.pick = np.sort(rng.choice(x.shape[0], min(n_queries, x.shape[0]), replace=False))
        self.queries = x[self.pick]
        self.exact = self._drop_self(faiss.knn(self.queries, x, self.k)[1])

    def _drop_self(self, rows: np.ndarray) -> np.ndarray:
        out = np.full((len(rows), self.k - 1), -1, dtype=np.int64)
        for i, (row, own) in enumerate(zip(rows, self.pick, strict=True)):
            rest = row[row != own][: self.k - 1]
            out[i, : len(rest)] = rest
        return out

    def recall(self, index, ks: tuple[int, ...] = (1, 5)) -> dict[str, float]:
        if self.k < 2:
            return {f"recall@{k}": 1.0 for k in ks}
        found = self._drop_self(index.search(self.queries, self.k)[1])
        return {f"recall@{k}": round(_overlap(found, self.exact, min(k, self.k - 1)), 4) for k in ks}


#: Library vectors drawn to measure the spread of nearest-neighbour distances.
SPREAD_SAMPLE = 2000


def neighbour_spread(
    index, vectors: np.ndarray, subjects: np.ndarray, clips: np.ndarray, seed: int = 0, k: int = 64
) -> list[float] | None:
    """Quantiles 0, 5, …, 100 % of the squared distance from library vectors (up to
    :data:`SPREAD_SAMPLE` of them, searched in ``index``) to their nearest vector of
    another subject — what a new swimmer's segment meets — or, where the library has one
    subject, of another clip, or else any other segment: the yardstick a query's match
    distance is read against. None for a library of one segment."""
    x = np.ascontiguousarray(vectors, dtype=np.float32)
    n = x.shape[0]
    if n < 2:
        return None
    rng = np.random.default_rng(seed)
    pick = np.sort(rng.choice(n, min(SPREAD_SAMPLE, n), replace=False))
    d, p = index.search(x[pick], min(k, n))
    valid = p >= 0
    safe = np.where(valid, p, 0)
    nearest = np.full(pick.size, np.nan)
    for others in (
        subjects[safe] != subjects[pick][:, None],
        clips[safe] != clips[pick][:, None],
        safe != pick[:, None],
    ):
        ok = valid & others
        found = ok.any(axis=1) & np.isnan(nearest)
        first = np.argmax(ok, axis=1)
        nearest[found] = d[found, first[found]]
    nearest = nearest[np.isfinite(nearest) & (nearest >= 0)]
    if nearest.size == 0:
        return None
    return [round(float(v), 6) for v in np.percentile(nearest, np.arange(0, 101, 5))]


def estimate_recall(
    index, vectors: np.ndarray, ks: tuple[int, ...] = (1, 5), n_queries: int = RECALL_QUERIES, seed: int = 0
) -> dict[str, float]:
    """Recall@k of ``index`` against exact search over the ``vectors`` it holds, with
    ``n_queries`` of those vectors as queries and each query's own entry left out of both
    answers (so a query is a new segment like the library's, not a copy of one)."""
    return _RecallProbe(vectors, max(ks), n_queries, seed).recall(index, ks)


def tune_search(index, kind: str, vectors: np.ndarray, params: dict, target: float = TARGET_RECALL):
    """Raise the search effort of an approximate index (HNSW ``efSearch``, IVF-PQ
    ``nprobe``), doubling from ``params``, until its recall@1 against exact search on
    held-out library vectors reaches ``target`` or the kind's ceiling (:data:`INDEX_KINDS`).
    Returns (params with the value chosen, its recall); sets it on ``index``."""
    spec = _kind(kind)
    if spec.knob is None or spec.ceiling is None or spec.set_knob is None:
        raise ValueError(f"a {kind} index has no search setting to tune")
    name, ceiling = spec.knob, spec.ceiling(params)
    probe = _RecallProbe(vectors)
    value = int(params[name])
    while True:
        spec.set_knob(index, value)
        recall = probe.recall(index)
        if recall["recall@1"] >= target or value >= ceiling:
            return {**params, name: value}, recall
        value = min(2 * value, ceiling)


def _manifest_path(store: Store) -> Path:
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


def _member(folder: Path, name: object) -> Path:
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
            _member(folder, e[f])
    except LibraryError as exc:
        return f"index {e.get('name')!r}: {exc.problem}"
    if e["kind"] not in INDEX_KINDS or not isinstance(e["params"], dict) or not isinstance(e["n"], int):
        return f"index {e.get('name')!r}: malformed entry"
    return None


def _read_manifest(store: Store, strict: bool = False) -> dict:
    """The index manifest. Entries that cannot be trusted (malformed, or naming a path
    outside ``indexes/``) are left out, to be rebuilt; with ``strict`` a damaged manifest
    is an error instead (for commands that delete files by it, and for verify)."""
    path = _manifest_path(store)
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


def _checksums(folder: Path, entry: dict) -> dict[str, str]:
    """sha256 of each file of an index entry."""
    out = {}
    for f in FILES:
        h = hashlib.sha256()
        with open(_member(folder, entry[f]), "rb") as fh:
            for block in iter(lambda: fh.read(1 << 20), b""):
                h.update(block)
        out[f] = h.hexdigest()
    return out


def _intact(entry: dict, folder: Path) -> bool:
    """Whether an entry's files hold what was written (entries without checksums, from
    before they were kept, count as intact)."""
    sums = entry.get("sha256")
    if not sums:
        return True
    try:
        return _checksums(folder, entry) == sums
    except OSError:
        return False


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
    rebuilds a damaged index)."""
    return (
        entry is not None
        and all(_member(folder, entry[f]).is_file() for f in FILES)
        and (kind == "auto" or entry["kind"] == kind)
        and all(entry["params"].get(k) == v for k, v in (params or {}).items())
        and (kind == "auto" or _intact(entry, folder))
    )


def ensure_indexes(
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
    faiss = _faiss()
    if kind not in KINDS:
        raise ValueError(f"index kind must be one of {', '.join(KINDS)}, got {kind!r}")
    rec = store.resolve(version)
    spec = store.spec
    folder = store.path / "indexes"
    manifest = _read_manifest(store)
    entries = {e["name"]: e for e in manifest["entries"]}
    known = [entries.get(n) for n in manifest["versions"].get(str(rec.version), [None])]
    if known and all(_usable(e, folder, kind, params) for e in known):
        return known  # type: ignore[return-value]
    segs = store.table("segments", rec.version, columns=list(ROW_COLUMNS))  # what the row files hold
    parts = np.asarray(segs.column("part").to_pylist(), dtype=object)
    conds = np.asarray(segs.column("condition").to_pylist(), dtype=object)
    ids = np.asarray(segs.column("segment_id").to_pylist(), dtype=object)
    feats = None  # read only if something must be built
    wanted, built = [], []
    pairs = [(part, cond) for part in PARTS for cond in sorted(set(conds[parts == part].tolist()))]
    for done, (part, cond) in enumerate(pairs, 1):
        if progress:
            progress(done - 1, len(pairs), f"{part} {cond}")
        where = np.flatnonzero((parts == part) & (conds == cond))
        where = where[np.argsort(ids[where], kind="stable")]  # a stable order: by segment id
        digest = _digest(ids[where])
        same = [
            e
            for e in entries.values()
            if (e["spec_hash"], e["part"], e["condition"], e["digest"]) == (spec.hash, part, cond, digest)
            and _usable(e, folder, kind, params)
        ]
        if same:
            wanted.append(same[0])
            continue
        if feats is None:
            feats = list_column(
                store.table("segments", rec.version, columns=["features"]), "features", spec.dim
            )
        folder.mkdir(parents=True, exist_ok=True)
        x = feats[where]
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
        atomic_write(folder / f"{name}.faiss", lambda tmp, ix=index: faiss.write_index(ix, tmp))
        rows = segs.take(pa.array(where))
        atomic_write(folder / f"{name}.rows.arrow", lambda tmp, t=rows: _write_arrow(tmp, t))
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
        subjects, clips = (
            np.asarray(rows.column(c).to_pylist(), dtype=object) for c in ("subject", "clip_id")
        )
        entry["spread"] = neighbour_spread(index, z, subjects, clips)
        entry["sha256"] = _checksums(folder, entry)
        entries[name] = entry
        built.append(entry)
        wanted.append(entry)
    if progress:
        progress(len(pairs), len(pairs), "done")
    _update_manifest(store, built, rec.version, [e["name"] for e in wanted])
    return wanted


def _update_manifest(store: Store, built: list[dict], version: int, names: list[str]) -> None:
    """Add ``built`` entries and the index names of ``version`` to the manifest, re-read
    under the library's writer lock so concurrent builders do not drop each other's."""
    with store.lock():
        manifest = _read_manifest(store)
        entries = {e["name"]: e for e in manifest["entries"]}
        entries.update({e["name"]: e for e in built})
        if not built and manifest["versions"].get(str(version)) == names:
            return
        manifest["versions"][str(version)] = names
        listing = {
            "entries": sorted(entries.values(), key=lambda e: e["name"]),
            "versions": dict(sorted(manifest["versions"].items(), key=lambda kv: int(kv[0]))),
        }
        atomic_write_text(_manifest_path(store), json.dumps(listing, indent=1))


def _write_arrow(tmp: str, table: pa.Table) -> None:
    with pa.OSFile(tmp, "wb") as sink, pa.ipc.new_file(sink, table.schema) as writer:
        writer.write_table(table)


def read_rows(path: str | Path, mmap: bool = False) -> pa.Table:
    """An index's segment rows (``.rows.arrow``); ``mmap`` maps them without copying."""
    source = pa.memory_map(str(path)) if mmap else pa.OSFile(str(path))
    return pa.ipc.open_file(source).read_all()


def load_index(
    store: Store, part: str, condition: str, version: int | str | None = None, mmap: bool = False
) -> PartIndex:
    """The index of ``part`` and ``condition`` for a library version (built if needed);
    ``mmap`` maps its vectors and segment rows from disk instead of reading them."""
    rec = store.resolve(version)
    entries = ensure_indexes(store, rec.version)
    for e in entries:
        if e["part"] == part and e["condition"] == condition:
            folder = store.path / "indexes"
            try:
                meta = json.loads(_member(folder, e["meta"]).read_text())
                scaler = FeatureScaler.from_json(meta["scaler"])
                rows = read_rows(_member(folder, e["rows"]), mmap=mmap)
                index = read_index(_member(folder, e["file"]), mmap=mmap)
            except (OSError, RuntimeError, ValueError, KeyError, TypeError, pa.ArrowException) as exc:
                raise LibraryError(
                    f"index {e['name']} is damaged ({type(exc).__name__}); rebuild it with "
                    f"`mocapdb index {store.path} --kind {e['kind']}`",
                    store.path,
                ) from None
            if index.ntotal != e["n"] or rows.num_rows != e["n"] or scaler.mean.shape != (store.spec.dim,):
                raise LibraryError(
                    f"index {e['name']} does not match its manifest entry; rebuild it with "
                    f"`mocapdb index {store.path} --kind {e['kind']}`",
                    store.path,
                )
            spread = e.get("spread")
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
                tuple(spread) if isinstance(spread, list) and len(spread) >= 2 else None,
            )
    have = sorted({(e["part"], e["condition"]) for e in entries})
    raise LibraryError(
        f"version {rec.version} has no {part} segments from {condition}; it has {have or 'none'}", store.path
    )


def prune_indexes(store: Store, keep: set[int] | None = None) -> dict:
    """Delete the index files that no kept version uses: by default the latest version's
    and tagged versions' indexes stay. Another version still answers afterwards; its
    indexes are rebuilt when it is next queried. Returns what was removed (names, bytes)."""
    keep = set(keep) if keep is not None else {store.latest().version, *store.tags().values()}
    folder = store.path / "indexes"
    with store.lock():
        manifest = _read_manifest(store, strict=True)  # it says what to delete: trust it whole or not at all
        versions = {v: names for v, names in manifest["versions"].items() if int(v) in keep}
        used = {n for names in versions.values() for n in names}
        dropped = [e for e in manifest["entries"] if e["name"] not in used]
        listing = {"entries": [e for e in manifest["entries"] if e["name"] in used], "versions": versions}
        atomic_write_text(_manifest_path(store), json.dumps(listing, indent=1))
        freed = 0
        for e in dropped:  # after the manifest no longer lists them; open readers keep their maps
            for f in FILES:
                path = _member(folder, e[f])
                if path.is_file():
                    freed += path.stat().st_size
                    path.unlink()
    return {"removed": [e["name"] for e in dropped], "bytes": freed, "kept_versions": sorted(keep)}


def verify_indexes(store: Store) -> list[str]:
    """Problems with the index manifest and files: a damaged manifest, missing files,
    unknown versions, wrong sizes, files that no longer hold what was written."""
    problems = []
    folder = store.path / "indexes"
    versions = {r.version for r in store.versions()}
    try:
        manifest = _read_manifest(store, strict=True)
    except LibraryError as exc:
        return [exc.problem]
    names = {e["name"] for e in manifest["entries"]}
    for v, listed in manifest["versions"].items():
        if int(v) not in versions:
            problems.append(f"indexes listed for version {v}, which the library does not have")
        for n in listed:
            if n not in names:
                problems.append(f"version {v} lists index {n}, which the manifest does not hold")
    for e in manifest["entries"]:
        if not all(_member(folder, e[f]).is_file() for f in FILES):
            problems.append(f"index {e['name']}: file missing")
            continue
        if not _intact(e, folder):
            problems.append(f"index {e['name']}: its files changed since they were written (checksum)")
            continue
        try:
            n = read_index(folder / e["file"], mmap=True).ntotal
            n_ids = read_rows(folder / e["rows"], mmap=True).num_rows
            scaler = FeatureScaler.from_json(json.loads(_member(folder, e["meta"]).read_text())["scaler"])
        except (RuntimeError, ValueError, OSError, KeyError, TypeError, pa.ArrowException) as exc:
            problems.append(f"index {e['name']}: unreadable ({exc})")
            continue
        if scaler.mean.shape != (store.spec.dim,):
            problems.append(f"index {e['name']}: its scaler is not of the library's feature size")
        if n != e["n"] or n_ids != e["n"]:
            problems.append(f"index {e['name']}: holds {n} vectors and {n_ids} rows, manifest says {e['n']}")
    return problems


def verify_library(store: Store) -> list[str]:
    """Every problem of a library (empty if none): its tables (:meth:`Store.verify`) and
    its indexes (:func:`verify_indexes`)."""
    problems = store.verify()
    try:
        return problems + verify_indexes(store)
    except LibraryError as exc:  # no version records: the tables said so already
        return problems or [exc.problem]
