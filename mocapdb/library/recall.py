"""How good an index is: recall against exact search (measured on held-out library
vectors, and raised by :func:`tune_search` for approximate kinds)."""

from __future__ import annotations

import numpy as np

from .kinds import index_kind, load_faiss

#: Library vectors drawn as queries when a built index's recall is measured.
RECALL_QUERIES = 256


#: Recall@1 against exact search that an ``auto`` approximate index is tuned to reach.
TARGET_RECALL = 0.95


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
        faiss = load_faiss()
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
    spec = index_kind(kind)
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
