"""Nearest-segment search vs library size: per-query latency (one query at a time, one
thread), recall@1 and @5 against exact search, build time, index size and peak memory, for
faiss exact, HNSW and IVF-PQ (our index kinds) and scikit-learn ``NearestNeighbors``
(brute force and ball tree, what a user would otherwise pick), on the same vectors and
queries in one run; plus the recall/latency trade-off of HNSW ``efSearch`` and IVF-PQ
``nprobe`` at the largest size.

Library vectors: ``l_arm`` standing segments of a real ingested library (6 synthetic
subjects × 4 strokes) grown to 10⁶ by :func:`mocapdb.ingestion.grow.vary_features`, standardised as
the library does. Queries: ``l_arm`` segments of held-out subjects swimming underwater,
through the WAA-006 sensor model — the real query, not a perturbed library vector.
Each (size, method) runs in a fresh process so its peak memory is its own.

Run: ``python benchmarks/index_scale.py [--sizes 1000,10000,100000,1000000]``. Prints a
table, writes ``benchmarks/results/index_scale.json``. ``--data random`` runs the same on
isotropic Gaussian vectors, the hard case for approximate search (no cluster structure),
into ``index_scale_random.json``.
"""

from __future__ import annotations

import argparse
import pickle
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from benchmarks._common import in_fresh_process, one_thread, record, table

one_thread()

import numpy as np  # noqa: E402

METHODS = ("faiss flat", "faiss hnsw", "faiss ivfpq", "sklearn brute", "sklearn ball_tree")
#: Seconds of single queries a method may spend per size (at least MIN_QUERIES are run).
QUERY_BUDGET = 20.0
MIN_QUERIES = 20
SWEEP = {"faiss hnsw": ("efSearch", (16, 32, 64, 128, 256)), "faiss ivfpq": ("nprobe", (8, 16, 32, 64, 128))}


def make_random_data(work: Path, n_max: int, dim: int = 97, seed: int = 0) -> dict:
    """A harder control: library vectors and queries drawn from one isotropic Gaussian
    (no cluster structure at all), written like :func:`make_data`."""
    rng = np.random.default_rng(seed)
    np.save(work / "x.npy", rng.standard_normal((n_max, dim), dtype=np.float32))
    np.save(work / "q.npy", rng.standard_normal((200, dim), dtype=np.float32))
    return {"templates": 0, "queries": 200, "dim": dim, "kind": "random"}


def make_data(work: Path, n_max: int, seed: int = 0) -> dict:
    """Write library vectors ``x.npy`` (n_max, d) and queries ``q.npy`` into ``work``."""
    from mocapdb.ingestion import ingest
    from mocapdb.ingestion.grow import vary_features
    from mocapdb.library.schema import list_column
    from mocapdb.library.store import Store
    from mocapdb.signals.features import FeatureScaler
    from mocapdb.signals.parts import part_features, segment_part
    from mocapdb.signals.simulate import simulate
    from mocapdb.synth.library import random_subject, write_library
    from mocapdb.synth.swimmer import STYLES, synthesize

    entries = write_library(
        work / "g", subjects=6, styles=STYLES, conditions=("standing",), seconds=30, seed=seed
    )
    for e in entries:
        ingest(work / "lib", [work / "g" / e["bvh"]], "standing", e["subject"], stroke=e["style"])
    store = Store.open(work / "lib")
    segs = store.table("segments", columns=["part", "features"])
    arm = np.asarray(segs.column("part").to_pylist()) == "l_arm"
    templates = list_column(segs, "features", store.spec.dim)[arm]
    x, _, _ = vary_features(templates, n_max, store.spec, seed=seed + 1)
    queries = []
    for k, style in enumerate(STYLES * 2):
        swim = synthesize(random_subject(style, seed=900 + k), "underwater", seconds=30, seed=k)
        rec = simulate(swim.motion, "waa006", seed=k)
        queries.append(part_features(segment_part(rec, "l_arm"), store.spec))
    scaler = FeatureScaler.fit(x, store.spec)
    np.save(work / "x.npy", scaler.transform(x))
    q = scaler.transform(np.concatenate(queries))
    np.save(work / "q.npy", q)
    return {"templates": int(arm.sum()), "queries": len(q), "dim": int(x.shape[1])}


def _time_queries(search, q: np.ndarray, budget: float) -> tuple[np.ndarray, list[float]]:
    found, times = [], []
    start = time.perf_counter()
    for i in range(len(q)):
        t = time.perf_counter()
        found.append(search(q[i : i + 1]))
        times.append(time.perf_counter() - t)
        if i + 1 >= MIN_QUERIES and time.perf_counter() - start > budget:
            break
    return np.concatenate(found), times


def _recall(found: np.ndarray, truth: np.ndarray, k: int) -> float:
    hits = sum(len(set(f[:k].tolist()) & set(t[:k].tolist())) for f, t in zip(found, truth, strict=False))
    return hits / (len(found) * k)


def case(work: str, n: int, method: str) -> dict:
    """Build ``method`` over the first ``n`` library vectors and time single queries."""
    import faiss
    from threadpoolctl import threadpool_limits

    from mocapdb.library.kinds import build_index

    faiss.omp_set_num_threads(1)
    x = np.array(np.load(Path(work) / "x.npy", mmap_mode="r")[:n])
    q = np.load(Path(work) / "q.npy")
    truth_path = Path(work) / f"truth_{n}.npy"
    rows = []
    with threadpool_limits(1):
        t = time.perf_counter()
        if method.startswith("faiss"):
            index, kind, params = build_index(x, method.split()[1])
            size = len(faiss.serialize_index(index))

            def search(v):
                return index.search(v, 5)[1]
        else:
            from sklearn.neighbors import NearestNeighbors

            kind, params = method.split()[1], {}
            nn = NearestNeighbors(n_neighbors=5, algorithm=kind).fit(x)
            size = x.nbytes if kind == "brute" else len(pickle.dumps(nn))

            def search(v):
                return nn.kneighbors(v, return_distance=False)

        build = time.perf_counter() - t
        if method == "faiss flat":
            truth = index.search(q, 5)[1]  # exact: the reference for every method
            np.save(truth_path, truth)
        truth = np.load(truth_path)
        settings = [(None, None)]
        if method in SWEEP and n == int(np.load(Path(work) / "x.npy", mmap_mode="r").shape[0]):
            name, values = SWEEP[method]
            settings += [(name, v) for v in values if v != params.get(name)]
        if method in SWEEP:
            settings.append(("tuned", None))
        for name, value in settings:
            if name == "tuned":  # what an auto index does: raise the effort to 0.95 recall
                from mocapdb.library.recall import tune_search

                knob = SWEEP[method][0]
                params, _ = tune_search(index, kind, x, {**params, knob: params[knob]})
                name, value = f"tuned {knob}", params[knob]
            elif name == "efSearch":
                index.hnsw.efSearch = value
            elif name == "nprobe":
                faiss.extract_index_ivf(index).nprobe = value
            found, times = _time_queries(search, q, QUERY_BUDGET)
            ms = np.asarray(times) * 1e3
            rows.append(
                {
                    "segments": n,
                    "method": method,
                    "setting": f"{name}={value}" if name else "default",
                    "params": params if name is None or name.startswith("tuned") else {**params, name: value},
                    "build_s": round(build, 3),
                    "index_mb": round(size / 1e6, 2),
                    "queries": len(found),
                    "median_ms": round(float(np.median(ms)), 4),
                    "p95_ms": round(float(np.percentile(ms, 95)), 4),
                    "recall@1": round(_recall(found, truth, 1), 4),
                    "recall@5": round(_recall(found, truth, 5), 4),
                }
            )
    if method.startswith("faiss"):
        mapped = _mapped_footprint(index, q, Path(work) / f"{kind}_{n}.faiss")
        for r in rows:
            r.update(mapped)
    return {"rows": rows}


def _mapped_footprint(index, q: np.ndarray, path: Path) -> dict:
    """Loading the stored index and answering the queries, read into memory vs
    memory-mapped: load seconds, and growth of anonymous (process-owned) and file-backed
    (page cache, shared between processes, reclaimable) resident memory, MB."""
    import faiss

    from benchmarks._common import status_mb
    from mocapdb.library.kinds import read_index

    faiss.write_index(index, str(path))
    out = {}
    for label, mmap in (("read", False), ("mmap", True)):
        anon, file = status_mb("RssAnon"), status_mb("RssFile")
        t = time.perf_counter()
        ix = read_index(path, mmap=mmap)
        out[f"{label}_load_s"] = round(time.perf_counter() - t, 3)
        for i in range(len(q)):
            ix.search(q[i : i + 1], 5)
        out[f"{label}_anon_mb"] = round(status_mb("RssAnon") - anon, 1)
        out[f"{label}_file_mb"] = round(status_mb("RssFile") - file, 1)
        del ix
    path.unlink()
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", default="1000,10000,100000,1000000", help="library sizes (comma-separated)")
    ap.add_argument("--methods", default=",".join(METHODS), help="methods (comma-separated)")
    ap.add_argument(
        "--data",
        choices=("library", "random"),
        default="library",
        help="library-like vectors (default) or an isotropic Gaussian control (into index_scale_random)",
    )
    ap.add_argument("--out", type=Path, default=None)
    args = ap.parse_args()
    sizes = sorted(int(s) for s in args.sizes.split(","))
    methods = [m for m in METHODS if m in args.methods.split(",")]
    work = Path(tempfile.mkdtemp())
    t = time.perf_counter()
    data = make_data(work, sizes[-1]) if args.data == "library" else make_random_data(work, sizes[-1])
    print(f"data: {data} in {time.perf_counter() - t:.0f} s")
    rows = []
    for n in sizes:
        for method in ["faiss flat", *[m for m in methods if m != "faiss flat"]]:
            out = in_fresh_process(case, str(work), n, method)
            for r in out["rows"]:
                r["peak_mb"] = out["peak_mb"]
                rows.append(r)
                print(
                    f"  {n:>8} {method:<18} {r['setting']:<13} build {r['build_s']:>8.2f} s  "
                    f"median {r['median_ms']:>9.3f} ms  recall@1 {r['recall@1']:.3f}  "
                    f"peak {r['peak_mb']:.0f} MB",
                    flush=True,
                )
    brute = {r["segments"]: r["median_ms"] for r in rows if r["method"] == "sklearn brute"}
    for r in rows:
        r["speedup_vs_sklearn_brute"] = round(brute[r["segments"]] / r["median_ms"], 1) if brute else None
    cols = [
        ("segments", "segments", "d"),
        ("method", "method", "s"),
        ("setting", "setting", "s"),
        ("build_s", "build s", ".2f"),
        ("index_mb", "index MB", ".1f"),
        ("peak_mb", "peak MB", ".0f"),
        ("read_anon_mb", "read: own MB", ".0f"),
        ("mmap_anon_mb", "mmap: own MB", ".0f"),
        ("mmap_file_mb", "mmap: cache MB", ".0f"),
        ("read_load_s", "read s", ".3f"),
        ("mmap_load_s", "mmap s", ".3f"),
        ("median_ms", "median ms", ".3f"),
        ("p95_ms", "p95 ms", ".3f"),
        ("recall@1", "recall@1", ".3f"),
        ("recall@5", "recall@5", ".3f"),
        ("speedup_vs_sklearn_brute", "× sklearn brute", ".1f"),
    ]
    print(table(rows, cols))
    name = "index_scale" if args.data == "library" else "index_scale_random"
    record(name, {"data": data, "rows": rows}, args.out)


if __name__ == "__main__":
    main()
