"""Index kinds (exact, HNSW, IVF-PQ), automatic choice, recall measurement, memory-mapped
loading, and the index manifest of a library."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from mocapdb.core.errors import LibraryError
from mocapdb.ingestion import ingest
from mocapdb.library import kinds as ix
from mocapdb.library.build import build_indexes
from mocapdb.library.indexes import load_index
from mocapdb.library.kinds import build_index, choose_kind, read_index
from mocapdb.library.recall import estimate_recall, recall_at_k
from mocapdb.library.schema import list_column
from mocapdb.library.store import Store
from mocapdb.library.verify import verify_library, verify_tables
from mocapdb.synth.library import write_library


def clustered(n: int, d: int = 97, centres: int = 200, seed: int = 0) -> np.ndarray:
    """Vectors around ``centres`` cluster centres: near-duplicate strokes, as a library has."""
    rng = np.random.default_rng(seed)
    c = rng.normal(size=(centres, d)).astype(np.float32)
    return c[rng.integers(0, centres, n)] + 0.3 * rng.normal(size=(n, d)).astype(np.float32)


def test_auto_kind_follows_size():
    assert choose_kind(1000) == "flat" and choose_kind(ix.FLAT_MAX) == "flat"
    assert choose_kind(ix.FLAT_MAX + 1) == "hnsw" and choose_kind(ix.HNSW_MAX) == "hnsw"
    assert choose_kind(ix.HNSW_MAX + 1) == "ivfpq"
    with pytest.raises(ValueError, match="index kind must be one of"):
        build_index(clustered(10), "annoy")


def test_ivfpq_finds_the_exact_neighbours_with_exact_distances():
    x = clustered(20_000)
    q = clustered(300, seed=1)
    exact, _, _ = build_index(x, "flat")
    approx, kind, params = build_index(x, "ivfpq")
    assert kind == "ivfpq" and params["M"] == 25 and params["nlist"] == 512  # 4·√20000 → 512
    assert recall_at_k(approx, exact, q, 1) >= 0.95
    assert recall_at_k(approx, exact, q, 5) >= 0.9
    # re-ranked by exact distances: the zero padding to 100 dims changed nothing
    d_a, i_a = approx.search(q, 1)
    d_e, i_e = exact.search(q, 1)
    same = i_a[:, 0] == i_e[:, 0]
    np.testing.assert_allclose(d_a[same, 0], d_e[same, 0], rtol=1e-4)


def test_estimate_recall_is_one_for_exact_and_low_for_a_bad_index():
    x = clustered(3000)
    exact, _, _ = build_index(x, "flat")
    assert estimate_recall(exact, x) == {"recall@1": 1.0, "recall@5": 1.0}

    class Random:  # answers at random: recall ≈ k / n
        def search(self, q, k):
            rng = np.random.default_rng(0)
            return np.zeros((len(q), k), np.float32), rng.integers(0, len(x), (len(q), k))

    r = estimate_recall(Random(), x)
    assert r["recall@1"] < 0.02 and r["recall@5"] < 0.02
    poor, _, _ = build_index(x, "hnsw", M=4, efSearch=1, efConstruction=4)
    good, _, _ = build_index(x, "hnsw")
    assert estimate_recall(poor, x)["recall@1"] < estimate_recall(good, x)["recall@1"]


@pytest.mark.parametrize("kind", ["flat", "hnsw", "ivfpq"])
def test_memory_mapped_index_answers_the_same(kind: str, tmp_path: Path):
    import faiss

    x = clustered(12_000)
    q = clustered(50, seed=2)
    built, _, _ = build_index(x, kind)
    path = tmp_path / f"{kind}.faiss"
    faiss.write_index(built, str(path))
    plain, mapped = read_index(path), read_index(path, mmap=True)
    for k in (1, 5):
        d0, i0 = plain.search(q, k)
        d1, i1 = mapped.search(q, k)
        np.testing.assert_array_equal(i0, i1)
        np.testing.assert_array_equal(d0, d1)


@pytest.fixture(scope="module")
def library(tmp_path_factory) -> Path:
    d = tmp_path_factory.mktemp("ix")
    entries = write_library(d / "g", subjects=2, conditions=("standing",), seconds=40, fps=60, seed=5)
    for e in entries:
        ingest(d / "lib", [d / "g" / e["bvh"]], "standing", e["subject"])
    return d / "lib"


def test_a_segments_own_features_come_back_first_at_distance_zero(library: Path):
    """Searched with its own stored features, every library segment finds itself at rank 0
    at distance ≈ 0 (an off-by-one in the ranks, or a search that skips the nearest, fails)."""
    store = Store.open(library)
    build_indexes(store, kind="flat")
    index = load_index(store, "l_arm", "standing")
    ids = index.ids.to_pylist()
    segs = store.table("segments", columns=["segment_id", "features"], where={"segment_id": ids[:40]})
    x = list_column(segs, "features", store.spec.dim)
    d, p = index.search(x, k=3)
    assert [index.segment_id(j) for j in p[:, 0]] == segs.column("segment_id").to_pylist()
    np.testing.assert_allclose(d[:, 0], 0.0, atol=1e-3)
    assert np.all(d[:, 1] > d[:, 0])  # and the next is another segment, farther


def test_manifest_records_kind_params_and_recall(library: Path):
    store = Store.open(library)
    auto = build_indexes(store)
    assert {e["kind"] for e in auto} == {"flat"}
    assert all(e["recall"] == {"recall@1": 1.0, "recall@5": 1.0} for e in auto)
    hnsw = build_indexes(store, kind="hnsw", params={"efSearch": 128})
    assert {e["kind"] for e in hnsw} == {"hnsw"}
    assert all(e["params"]["efSearch"] == 128 and e["params"]["M"] == 32 for e in hnsw)
    assert all(0.5 <= e["recall"]["recall@1"] <= 1.0 for e in hnsw)
    manifest = json.loads((library / "indexes" / "manifest.json").read_text())
    current = set(manifest["versions"][str(store.latest().version)])
    assert {e["kind"] for e in manifest["entries"] if e["name"] in current} == {"hnsw"}
    # auto accepts what is there; a named kind that differs rebuilds
    assert [e["name"] for e in build_indexes(store)] == [e["name"] for e in hnsw]
    assert {e["kind"] for e in build_indexes(store)} == {"hnsw"}
    ticks = []
    ivf = build_indexes(store, kind="ivfpq", progress=lambda d, n, name: ticks.append((d, n, name)))
    assert ticks[-1] == (len(ivf), len(ivf), "done") and [t[0] for t in ticks] == list(range(len(ivf) + 1))
    assert {e["kind"] for e in ivf} == {"ivfpq"} and verify_tables(store) == []
    part = load_index(store, "l_arm", "standing", mmap=True)
    plain = load_index(store, "l_arm", "standing")
    feats = np.asarray(store.table("segments", columns=["features"]).column("features").to_pylist()[:20])
    d0, i0 = part.search(feats, 3)
    d1, i1 = plain.search(feats, 3)
    np.testing.assert_array_equal(i0, i1)
    np.testing.assert_array_equal(d0, d1)
    assert part.kind == "ivfpq" and part.segment_id(i0[0, 0]) == plain.segment_id(i1[0, 0])
    build_indexes(store, kind="flat")


def test_verify_names_a_corrupt_rows_file(library: Path, tmp_path: Path):
    import shutil

    lib = tmp_path / "copy"
    shutil.copytree(library, lib)
    store = Store.open(lib)
    entry = build_indexes(store)[0]
    (lib / "indexes" / entry["rows"]).write_bytes(b"not arrow")
    assert not verify_tables(store)  # the tables are fine
    problems = verify_library(store)
    assert any(entry["name"] in p and ("unreadable" in p or "checksum" in p) for p in problems), problems


def test_cli_index_lists_kind_and_recall(library: Path, tmp_path: Path, capsys):
    import shutil

    from mocapdb.cli import main

    lib = tmp_path / "copy"
    shutil.copytree(library, lib)
    assert main(["index", str(lib), "--kind", "hnsw", "--param", "efSearch=96"]) == 0
    out = capsys.readouterr().out
    assert "l_arm" in out and "hnsw" in out and "efSearch=96" in out
    assert main(["index", str(lib), "--json"]) == 0
    entries = json.loads(capsys.readouterr().out)
    assert {e["kind"] for e in entries} == {"hnsw"} and all("recall@1" in e["recall"] for e in entries)
    assert main(["index", str(lib), "--param", "efSearch"]) == 2
    assert "index parameters look like efSearch=128, got 'efSearch'" in capsys.readouterr().err
    assert main(["index", str(lib), "--kind", "ivfpq", "--param", "nlist=100000"]) == 2
    assert "nlist must be 1–65536, got 100000" in capsys.readouterr().err
    assert main(["index", str(lib), "--kind", "ivfpq", "--param", "nlist=4096"]) == 2  # more than the vectors
    assert "ivfpq nlist=4096 is more than the" in capsys.readouterr().err
    assert main(["index", str(lib), "--kind", "flat", "--param", "efSearch=128"]) == 2
    assert "a flat index takes no parameters, got efSearch" in capsys.readouterr().err


def test_an_ingest_rebuilds_only_the_indexes_whose_segments_changed(tmp_path: Path):
    g = tmp_path / "g"
    entries = write_library(g, subjects=2, conditions=("lying", "standing"), seconds=12, fps=60, seed=8)
    by = {(e["subject"], e["condition"]): g / e["bvh"] for e in entries}
    lib = tmp_path / "lib"
    ingest(lib, [by[("S01", "standing")]], "standing", "S01")
    ingest(lib, [by[("S01", "lying")]], "lying", "S01")
    store = Store.open(lib)
    v2 = {(e["part"], e["condition"]): e["name"] for e in build_indexes(store, 2)}
    standing_file = lib / "indexes" / f"{v2[('l_arm', 'standing')]}.faiss"
    stamp = standing_file.stat().st_mtime_ns
    ingest(lib, [by[("S02", "lying")]], "lying", "S02")
    v3 = {(e["part"], e["condition"]): e["name"] for e in build_indexes(store, 3)}
    assert ("l_leg", "standing") not in v2  # still legs of a standing clip are not kicks
    for part in ("l_arm", "r_arm"):
        assert v3[(part, "standing")] == v2[(part, "standing")]  # shared, not rebuilt
    for part in ("l_arm", "r_arm", "l_leg", "r_leg"):
        assert v3[(part, "lying")] != v2[(part, "lying")]  # new lying segments: a new index
    assert standing_file.stat().st_mtime_ns == stamp
    # each version still answers with its own index
    assert len(load_index(store, "l_arm", "lying", 2)) < len(load_index(store, "l_arm", "lying", 3))
    assert verify_tables(store) == []


def test_tuning_raises_search_effort_only_where_recall_needs_it():
    from mocapdb.library.recall import tune_search

    easy = clustered(20_000)
    index, kind, params = build_index(easy, "hnsw")
    tuned, recall = tune_search(index, kind, easy, params)
    assert tuned["efSearch"] == 64 and recall["recall@1"] >= 0.95  # library-like data: left alone
    rng = np.random.default_rng(0)
    hard = rng.standard_normal((20_000, 64), dtype=np.float32)  # no structure: the hard case
    index, kind, params = build_index(hard, "hnsw", M=8)
    before = estimate_recall(index, hard)["recall@1"]
    tuned, recall = tune_search(index, kind, hard, params)
    assert before < 0.95 and tuned["efSearch"] > 64
    assert recall["recall@1"] > before and (recall["recall@1"] >= 0.95 or tuned["efSearch"] == 1024)
    assert index.hnsw.efSearch == tuned["efSearch"]  # set on the index it returns
    index, kind, params = build_index(hard, "ivfpq", nprobe=2)
    tuned, recall = tune_search(index, kind, hard, params)
    assert tuned["nprobe"] > 2 and tuned["nprobe"] <= params["nlist"]


def test_prune_keeps_latest_and_tagged_indexes_and_others_are_rebuilt_by_index(tmp_path: Path, capsys):
    from mocapdb.cli import main
    from mocapdb.library.manifest import prune_indexes

    g = tmp_path / "g"
    entries = write_library(g, subjects=3, conditions=("standing",), seconds=10, fps=60, seed=4)
    lib = tmp_path / "lib"
    for e in entries:  # versions 1, 2, 3: each changes every standing index
        ingest(lib, [g / e["bvh"]], "standing", e["subject"])
    store = Store.open(lib)
    store.tag("first", 1)
    names = {v: {e["name"] for e in build_indexes(store, v)} for v in (1, 2, 3)}
    files = lambda: {p.name for p in (lib / "indexes").iterdir() if p.name != "manifest.json"}  # noqa: E731
    kept = {f for f in files() if any(f.startswith(n + ".") for n in names[1] | names[3])}
    stamps = {f: (lib / "indexes" / f).stat().st_mtime_ns for f in kept}
    done = prune_indexes(store)
    assert set(done["removed"]) == names[2] - names[1] - names[3] and done["bytes"] > 0
    assert done["kept_versions"] == [1, 3] and files() == kept
    assert {f: (lib / "indexes" / f).stat().st_mtime_ns for f in kept} == stamps
    assert verify_tables(store) == []
    # version 2 no longer answers (a read never builds), and says how to make it answer
    with pytest.raises(LibraryError, match=r"mocapdb index .* --version 2"):
        load_index(store, "l_arm", "standing", 2)
    assert {e["name"] for e in build_indexes(store, 2)} == names[2]
    assert len(load_index(store, "l_arm", "standing", 2)) > 0
    assert main(["index", str(lib), "--prune"]) == 0
    assert "removed 2 index(es)" in capsys.readouterr().out  # the arms: a standing clip has no kicks
