"""Approximate vs exact faiss search on library-like features: recall@1 and @5 of HNSW
against IndexFlatL2, and per-query latency of both, at a few library sizes.

The vectors are real segment features of a synthetic library, standardised as the
library does, multiplied into a larger library by small perturbations (a realistic
cluster structure: many near-duplicate strokes). Run: ``python benchmarks/index_recall.py``.
Prints a table, writes ``benchmarks/results/index_recall.json``.
"""

from __future__ import annotations

import json
import tempfile
import time
from pathlib import Path

import numpy as np

from mocapdb.features import FeatureScaler
from mocapdb.index import build_index, recall_at_k
from mocapdb.ingest import ingest
from mocapdb.store import Store, list_column
from mocapdb.synth import write_library

HERE = Path(__file__).resolve().parent


def main() -> None:
    work = Path(tempfile.mkdtemp())
    entries = write_library(work / "g", subjects=3, conditions=("standing",), seconds=30)
    for e in entries:
        ingest(work / "lib", [work / "g" / e["bvh"]], "standing", e["subject"])
    store = Store.open(work / "lib")
    segs = store.table("segments", columns=["features"])
    base = list_column(segs, "features", store.spec.dim)
    scaler = FeatureScaler.fit(base, store.spec)
    z = scaler.transform(base)
    rng = np.random.default_rng(0)
    rows = []
    for n in (10_000, 100_000):
        x = z[rng.integers(0, len(z), n)] + rng.normal(scale=0.05, size=(n, z.shape[1])).astype(np.float32)
        queries = z[rng.integers(0, len(z), 500)] + rng.normal(scale=0.05, size=(500, z.shape[1])).astype(
            np.float32
        )
        exact, _, _ = build_index(x, "flat")
        approx, _, params = build_index(x, "hnsw")
        timing = {}
        for name, idx in (("flat", exact), ("hnsw", approx)):
            t = time.perf_counter()
            for q in queries[:200]:
                idx.search(q[None], 1)
            timing[name] = (time.perf_counter() - t) / 200 * 1e3
        rows.append(
            {
                "segments": n,
                "hnsw": params,
                "recall@1": recall_at_k(approx, exact, queries, 1),
                "recall@5": recall_at_k(approx, exact, queries, 5),
                "latency_ms": timing,
            }
        )
    print(f"{'segments':>9}{'recall@1':>10}{'recall@5':>10}{'flat ms':>10}{'hnsw ms':>10}")
    for r in rows:
        print(
            f"{r['segments']:>9}{r['recall@1']:>10.3f}{r['recall@5']:>10.3f}"
            f"{r['latency_ms']['flat']:>10.3f}{r['latency_ms']['hnsw']:>10.3f}"
        )
    out = HERE / "results" / "index_recall.json"
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(rows, indent=2))
    print(f"wrote {out}")


if __name__ == "__main__":
    main()
