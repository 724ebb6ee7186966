"""The versioned library: ingest, versions, tags, time travel, crashes, concurrency, verify."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

from mocapdb.cli import main
from mocapdb.core.errors import InputError, LibraryError
from mocapdb.core.rotations import quat_apply
from mocapdb.ingestion import ingest
from mocapdb.ingestion.align import align
from mocapdb.library.indexes import load_index
from mocapdb.library.schema import list_column
from mocapdb.library.store import Store
from mocapdb.library.verify import verify_tables
from mocapdb.signals.features import FeatureScaler, FeatureSpec, segment_features, segments_features
from mocapdb.synth.library import write_library
from mocapdb.synth.swimmer import SwimParams, synthesize

from .conftest import CMU131, need_data

REPO = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="session")
def ground(tmp_path_factory) -> Path:
    """Synthetic ground clips: 4 subjects × lying, hanging, standing × crawl, 12 s at 60 fps."""
    d = tmp_path_factory.mktemp("ground")
    write_library(d, subjects=4, conditions=("lying", "hanging", "standing"), seconds=12, fps=60, seed=3)
    return d


def files(ground: Path, subject: int, condition: str) -> list[Path]:
    return [ground / f"S{subject:02d}_crawl_{condition}.bvh"]


def build(lib: Path, ground: Path, subjects=(1, 2, 3)) -> None:
    for s in subjects:
        for cond in ("lying", "hanging", "standing"):
            ingest(lib, files(ground, s, cond), cond, f"S{s:02d}")


def query_all(lib: Path, version, probe: np.ndarray) -> dict:
    store = Store.open(lib)
    out = {}
    for part, cond in (("l_arm", "standing"), ("r_leg", "lying"), ("r_arm", "hanging")):
        idx = load_index(store, part, cond, version)
        d, i = idx.search(probe, k=5)
        out[(part, cond)] = ([idx.segment_id(j) for j in i[0]], d[0].tolist())
    return out


@pytest.fixture
def library(tmp_path: Path, ground: Path) -> Path:
    lib = tmp_path / "lib"
    build(lib, ground)
    return lib


def test_round_trip_new_subject_is_a_new_version_and_old_versions_answer_as_before(
    library: Path, ground: Path
):
    store = Store.open(library)
    v9 = store.latest().version
    assert v9 == 9
    assert len(store.table("clips")) == 9
    spec = store.spec
    segs = store.table("segments")
    probe = list_column(segs, "features", spec.dim)[:1]
    before = query_all(library, v9, probe)
    store.tag("three-subjects")
    ingest(library, files(ground, 4, "standing"), "standing", "S04")
    ingest(library, files(ground, 4, "lying"), "lying", "S04")
    assert Store.open(library).latest().version == 11
    assert query_all(library, v9, probe) == before  # pinned by number
    assert query_all(library, "three-subjects", probe) == before  # pinned by tag
    latest = query_all(library, None, probe)
    assert latest[("l_arm", "standing")] != before[("l_arm", "standing")]  # its scaler saw S04 too
    for part, cond in (("l_arm", "standing"), ("r_leg", "lying")):  # S04's clips are in the latest only
        assert len(load_index(store, part, cond)) > len(load_index(store, part, cond, v9))
    assert len(store.table("clips", "three-subjects")) == 9
    assert len(store.table("clips")) == 11
    assert verify_tables(store) == []


def test_tables_are_plain_delta_and_partitioned(library: Path):
    from deltalake import DeltaTable

    dt = DeltaTable(library / "segments")
    assert dt.metadata().partition_columns == ["condition"]
    parts = {p["condition"] for p in dt.partitions()}
    assert parts == {"lying", "hanging", "standing"}
    frames = Store.open(library).table("frames")
    rot = list_column(frames, "rotations", 56)
    np.testing.assert_allclose(np.linalg.norm(rot.reshape(-1, 14, 4), axis=-1), 1.0, atol=1e-9)


def _encodings(parquet_file: Path) -> dict[str, set[str]]:
    """Encodings of each column (dotted path) over a Parquet file's row groups."""
    import pyarrow.parquet as pq

    meta = pq.ParquetFile(parquet_file).metadata
    out: dict[str, set[str]] = {}
    for g in range(meta.num_row_groups):
        for c in range(meta.num_columns):
            col = meta.row_group(g).column(c)
            out.setdefault(col.path_in_schema, set()).update(col.encodings)
    return out


def test_only_text_columns_are_dictionary_encoded(library: Path):
    # a float never repeats: a dictionary of them is larger and slower than the values
    for table in ("frames", "segments", "clips"):
        for f in (library / table).rglob("*.parquet"):
            for path, enc in _encodings(f).items():
                dictionary = any("DICTIONARY" in e for e in enc)
                text = path in {"clip_id", "segment_id", "subject", "stroke", "part", "path", "sha256", "rig"}
                if path.split(".")[0] in {"rotations", "positions", "root", "features", "gyro", "t"}:
                    assert not dictionary, (table, path, enc)
                elif text:
                    assert dictionary, (table, path, enc)


def test_reingest_is_a_no_op_and_force_replaces(library: Path, ground: Path):
    f = files(ground, 1, "lying")
    before = Store.open(library).latest().version
    r = ingest(library, f, "lying", "S01")
    assert r.skipped == [str(f[0])] and r.added == [] and r.version == before
    assert Store.open(library).latest().version == before
    r = ingest(library, f, "lying", "S01", force=True)
    assert r.version == before + 1
    store = Store.open(library)
    assert len(store.table("clips")) == 9  # replaced, not duplicated
    assert verify_tables(store) == []


def test_bad_file_is_skipped_unless_strict(library: Path, ground: Path, tmp_path: Path):
    bad = tmp_path / "bad.bvh"
    bad.write_text("HIERARCHY\n")
    good = files(ground, 4, "hanging")
    before = Store.open(library).latest().version
    with pytest.raises(InputError, match="strict ingest: 1 file"):
        ingest(library, [bad, *good], "hanging", "S04", strict=True)
    assert Store.open(library).latest().version == before
    r = ingest(library, [bad, *good], "hanging", "S04")
    assert r.version == before + 1 and len(r.added) == 1
    assert r.rejected[0][0] == str(bad) and "no MOTION section" in r.rejected[0][1]


def test_alignment_estimated_from_data():
    for cond, heading in (("lying", 70.0), ("hanging", -120.0), ("standing", 35.0)):
        m = synthesize(SwimParams(), cond, seconds=6, seed=1, heading_deg=heading).motion
        aligned, a = align(m, cond)
        trunk = quat_apply(aligned.bone("trunk"), [1.0, 0, 0]).mean(axis=0)
        face = quat_apply(aligned.bone("trunk"), [0, -1.0, 0]).mean(axis=0)
        assert np.degrees(np.arccos(trunk[0] / np.linalg.norm(trunk))) < 8  # trunk → +X
        assert face[1] < -0.5  # face → −Y
        assert a.warning == ""
    # a standing clip declared lying is flagged
    m = synthesize(SwimParams(), "standing", seconds=4, seed=1).motion
    assert "really lying" in align(m, "lying")[1].warning


def test_killed_ingest_leaves_the_previous_version_and_the_next_ingest_works(library: Path, ground: Path):
    before = Store.open(library).latest()
    code = textwrap.dedent(
        f"""
        from mocapdb.ingestion import ingest
        ingest({str(library)!r}, [{str(files(ground, 4, "lying")[0])!r}], "lying", "S04", fault="segments")
        """
    )
    proc = subprocess.run([sys.executable, "-c", code], cwd=REPO, capture_output=True, timeout=120)
    assert proc.returncode == -9  # SIGKILL after frames and segments were written
    store = Store.open(library)
    assert store.latest() == before
    assert len(store.table("segments")) == len(store.table("segments", before.version))
    problems = verify_tables(store)
    assert any("ahead of version" in p for p in problems)
    r = ingest(library, files(ground, 4, "lying"), "lying", "S04")
    assert r.version == before.version + 1
    store = Store.open(library)
    assert verify_tables(store) == []
    assert len(store.table("clips")) == 10
    # the killed ingest's rows did not survive: one copy of the new clip's frames
    frames = store.table("frames", columns=["clip_id"])
    cid = store.table("clips").column("clip_id").to_pylist()[-1]
    assert frames.column("clip_id").to_pylist().count(cid) == 12 * 60


def test_two_ingests_at_once_both_land(library: Path, ground: Path):
    before = Store.open(library).latest().version
    procs = []
    for cond in ("lying", "standing"):
        code = (
            "from mocapdb.ingestion import ingest; "
            f"ingest({str(library)!r}, [{str(files(ground, 4, cond)[0])!r}], {cond!r}, 'S04')"
        )
        procs.append(subprocess.Popen([sys.executable, "-c", code], cwd=REPO, stderr=subprocess.PIPE))
    for p in procs:
        assert p.wait(timeout=180) == 0, p.stderr.read().decode()
    store = Store.open(library)
    assert store.latest().version == before + 2
    assert len(store.table("clips")) == 11
    assert verify_tables(store) == []


def test_verify_names_the_problem(library: Path, capsys):
    store = Store.open(library)
    index_file = next((library / "indexes").glob("*.faiss"))
    index_file.unlink()
    assert main(["verify", str(library)]) == 2
    err = capsys.readouterr().err
    assert "file missing" in err and str(library) in err
    # a version record that names a table version beyond the table
    rec = store.latest()
    path = library / "_mocapdb" / "versions" / f"{rec.version:06d}.json"
    data = json.loads(path.read_text())
    data["tables"]["segments"] += 5
    path.write_text(json.dumps(data))
    problems = verify_tables(Store.open(library))
    assert any("table segments is at" in p and "behind version" in p for p in problems), problems


def test_missing_library_and_unknown_version_are_clear(tmp_path: Path, library: Path):
    with pytest.raises(LibraryError, match="not a mocapdb library"):
        Store.open(tmp_path / "nothing")
    with pytest.raises(LibraryError, match="no version 99; versions are 0–9"):
        Store.open(library).resolve(99)
    with pytest.raises(LibraryError, match="unknown tag 'nope'"):
        Store.open(library).resolve("nope")
    other = tmp_path / "notalib"
    other.mkdir()
    (other / "x.txt").write_text("x")
    with pytest.raises(LibraryError, match="not a mocapdb library"):
        Store.create(other)


def test_cli_ingest_versions_tag(tmp_path: Path, ground: Path, capsys):
    lib = tmp_path / "cli-lib"
    argv = [
        "ingest",
        str(lib),
        *map(str, files(ground, 1, "lying")),
        "--condition",
        "lying",
        "--subject",
        "S01",
    ]
    assert main([*argv, "--json"]) == 0
    report = json.loads(capsys.readouterr().out)
    assert report["version"] == 1 and report["segments"]["l_leg"] > 5
    assert main(["tag", str(lib), "base"]) == 0
    assert main(["versions", str(lib), "--json"]) == 0
    rows = json.loads(capsys.readouterr().out.split("\n", 1)[1])
    assert rows[1]["tags"] == ["base"] and rows[1]["added"]["condition"] == "lying"
    assert (
        main(["ingest", str(lib), str(tmp_path / "none.bvh"), "--condition", "lying", "--subject", "S"]) == 2
    )
    assert (
        main(
            ["ingest", str(lib), *map(str, files(ground, 1, "lying")), "--condition", "wet", "--subject", "S"]
        )
        == 2
    )


def test_parallel_ingest_gives_the_same_library(tmp_path: Path, ground: Path):
    fs = [ground / f"S0{k}_crawl_lying.bvh" for k in (1, 2, 3)]
    ingest(tmp_path / "a", fs, "lying", "S")
    ingest(tmp_path / "b", fs, "lying", "S", jobs=2)
    a, b = Store.open(tmp_path / "a").content(), Store.open(tmp_path / "b").content()
    assert set(a) == {"clips", "frames", "segments"}
    for name, t in a.items():
        assert t.num_rows > 0 and t.equals(b[name]), name
    assert "ingest_id" not in a["clips"].column_names  # which ingest wrote a row is not content
    raw = Store.open(tmp_path / "a").table("clips")
    assert (
        raw.column("ingest_id").to_pylist()
        != Store.open(tmp_path / "b").table("clips").column("ingest_id").to_pylist()
    )


def test_real_cmu_files_ingest(tmp_path: Path):
    data = need_data(CMU131)
    r = ingest(
        tmp_path / "cmu", [data / "131_01.bvh", data / "131_02.bvh"], "standing", "C131", stroke="other"
    )
    assert r.rejected == [] and len(r.added) == 2
    store = Store.open(tmp_path / "cmu")
    assert verify_tables(store) == []
    clips = store.table("clips")
    assert set(clips.column("rig").to_pylist()) == {"cmu-3dsmax"}


def test_features_of_many_segments_at_once_are_each_segments_own():
    """Segments of one signal featurised together give each segment's own vector, and a
    ramp resamples to the ramp (linear interpolation is exact on it)."""
    spec = FeatureSpec(n_samples=8)
    rng = np.random.default_rng(2)
    g = rng.normal(size=(300, 3))
    starts, stops = np.array([0, 40, 41, 250]), np.array([40, 43, 200, 300])
    many = segments_features(g, starts, stops, np.array([0.4, 0.02, 1.6, 0.5]), spec)
    for k, (a, b) in enumerate(zip(starts, stops, strict=True)):
        np.testing.assert_allclose(many[k], segment_features(g[a:b], many[k, -1], spec), atol=1e-12)
    ramp = np.stack([np.arange(11.0)] * 3, axis=1)
    np.testing.assert_allclose(segment_features(ramp, 1.0, spec)[:8], np.linspace(0, 10, 8), atol=1e-12)
    with pytest.raises(ValueError, match="at least 2"):
        segments_features(g, np.array([5]), np.array([6]), np.array([0.1]), spec)


def test_feature_spec_hash_and_scaler():
    a, b = FeatureSpec(), FeatureSpec(n_samples=16)
    assert a.hash == FeatureSpec().hash and a.hash != b.hash and len(a.hash) == 12
    rng = np.random.default_rng(0)
    g = rng.normal(size=(50, 3))
    f = segment_features(g, 1.3, a)
    assert f.shape == (a.dim,) and f[-1] == 1.3
    np.testing.assert_allclose(f[: a.n_samples][[0, -1]], g[[0, -1], 0])  # endpoints kept
    x = rng.normal(loc=5, scale=[3.0] * (a.dim - 1) + [0.2], size=(400, a.dim))
    s = FeatureScaler.fit(x, a)
    z = s.transform(x)
    # each group contributes its weight² to the mean squared distance from the mean
    gyro = (z[:, : 3 * a.n_samples] ** 2).sum(axis=1).mean()
    dur = (z[:, -1] ** 2).mean()
    assert gyro == pytest.approx(a.gyro_weight**2, rel=0.05)
    assert dur == pytest.approx(a.duration_weight**2, rel=0.05)
    back = FeatureScaler.from_json(json.loads(json.dumps(s.to_json())))
    np.testing.assert_array_equal(back.transform(x[:3]), z[:3])


def test_a_dimension_the_library_holds_constant_is_floored_at_a_tenth_of_its_groups_median():
    spec = FeatureSpec()
    rng = np.random.default_rng(4)
    x = rng.normal(scale=[2.0] * (spec.dim - 1) + [0.05], size=(500, spec.dim))
    x[:, 7] = 1.5  # one gyro sample never varies across the library
    s = FeatureScaler.fit(x, spec)
    gyro_median = float(np.median(s.std[: 3 * spec.n_samples]))
    assert s.std[7] == pytest.approx(0.1 * gyro_median)
    assert s.std[-1] == pytest.approx(0.05, rel=0.1)  # the duration has its own median: kept
    # a query 0.2 rad/s off in that sample: 20 of its group's floors, not 2e8 (1e-9 floored)
    q = x[:1].copy()
    q[0, 7] += 0.2
    z = s.transform(q) - s.transform(x[:1])
    assert float(z[0, 7]) == pytest.approx(0.2 / s.std[7] * s.scale[7], rel=1e-5)
    assert abs(float(z[0, 7])) < 0.2


def test_library_copy_is_self_contained(library: Path, tmp_path: Path):
    copy = tmp_path / "copy"
    shutil.copytree(library, copy)
    assert verify_tables(Store.open(copy)) == []
    assert os.path.isdir(copy / "indexes")


def test_hnsw_recall_against_exact_search():
    from mocapdb.library.kinds import build_index
    from mocapdb.library.recall import recall_at_k

    rng = np.random.default_rng(0)
    centres = rng.normal(size=(50, 16)).astype(np.float32)
    x = centres[rng.integers(0, 50, 5000)] + 0.1 * rng.normal(size=(5000, 16)).astype(np.float32)
    q = centres[rng.integers(0, 50, 200)] + 0.1 * rng.normal(size=(200, 16)).astype(np.float32)
    exact, kind, _ = build_index(x, "auto")
    assert kind == "flat"
    approx, kind, params = build_index(x, "hnsw")
    assert kind == "hnsw" and params["M"] == 32
    assert recall_at_k(exact, exact, q, 5) == 1.0
    assert recall_at_k(approx, exact, q, 1) > 0.9


def test_new_libraries_name_their_columns_and_old_ones_still_work(tmp_path: Path, ground: Path):
    import pyarrow as pa
    from deltalake import DeltaTable

    from mocapdb.core.skeleton import BONES
    from mocapdb.query import Library

    f = files(ground, 4, "lying")[:1]
    ingest(tmp_path / "new", f, "lying", "S04")
    Store.create(tmp_path / "old", format=1)  # the layout of the libraries made before format 2
    ingest(tmp_path / "old", f, "lying", "S04")
    new, old = Store.open(tmp_path / "new"), Store.open(tmp_path / "old")
    assert (new.format, old.format) == (2, 1)
    frames = new.table("frames")
    rot = frames.schema.field("rotations").type
    assert pa.types.is_struct(rot) and [rot.field(i).name for i in range(rot.num_fields)] == list(BONES)
    assert rot.field("l_forearm").type == pa.list_(pa.float64(), 4)
    assert new.table("clips").schema.field("ingested_at").type == pa.timestamp("us", tz="UTC")
    assert pa.types.is_list(old.table("frames").schema.field("rotations").type)
    assert old.table("clips").schema.field("ingested_at").type == pa.string()
    # the same numbers in either layout, and the same answers
    for table, col, width in (
        ("frames", "rotations", 56),
        ("frames", "positions", 84),
        ("clips", "offsets", 42),
    ):
        a = list_column(new.table(table).sort_by("clip_id"), col, width)
        b = list_column(old.table(table).sort_by("clip_id"), col, width)
        np.testing.assert_array_equal(a, b)
    q = np.asarray(
        frames.sort_by("frame").column("rotations").combine_chunks().field("l_forearm").to_pylist()[0]
    )
    np.testing.assert_array_equal(q, list_column(frames.sort_by("frame"), "rotations", 56)[0, 12:16])
    seg_new = Library(tmp_path / "new").segments
    seg_old = Library(tmp_path / "old").segments
    rows = sorted(seg_new.values(), key=lambda r: r.segment_id)
    rows_old = sorted(seg_old.values(), key=lambda r: r.segment_id)
    for a, b in zip(rows, rows_old, strict=True):
        np.testing.assert_array_equal(a.init_rotation, b.init_rotation)
        np.testing.assert_array_equal(a.features, b.features)
    # every Delta commit says which library version it belongs to
    history = list(DeltaTable(tmp_path / "new" / "frames").history())
    assert {h.get("mocapdb.library_version") for h in history} >= {"0", "1"}
    assert verify_tables(new) == [] and verify_tables(old) == []


def test_a_store_lists_each_table_versions_files_once_and_verify_sees_the_disk(library: Path, monkeypatch):
    import mocapdb.library.store as store_module

    store = Store.open(library)
    opened, listed = [], []
    delta, table_files = store._delta, store_module.table_files
    monkeypatch.setattr(store, "_delta", lambda name, v=None: opened.append((name, v)) or delta(name, v))
    monkeypatch.setattr(
        store_module, "table_files", lambda s, n, *a: listed.append(n) or table_files(s, n, *a)
    )
    first = store.table("clips")
    for clip in first.column("clip_id").to_pylist():  # as a reconstruction reads: a clip at a time
        store.table("frames", columns=["frame"], where={"clip_id": clip})
    store.table("clips")
    assert opened == []  # reads follow the version records: no Delta log opened
    assert listed == ["clips", "frames"]  # each table version's files listed once
    # a data file gone after it was listed: verify, with the same store, reads the disk again
    gone = Path(store.files("frames").files[0][0])
    gone.unlink()
    assert any("frames" in p and "gone" in p for p in verify_tables(store)), verify_tables(store)
    with pytest.raises(LibraryError, match="frames"):
        store.table("frames")


def test_verify_with_a_store_that_has_read_sees_a_history_rewritten_under_it(library: Path):
    store = Store.open(library)
    for name in ("clips", "frames", "segments"):
        store.table(name)
    assert verify_tables(store) == []
    # the frames log's last commit loses its files, its inode and mtime kept (in place)
    log = sorted((library / "frames" / "_delta_log").glob("*.json"))[-1]
    st = log.stat()
    log.write_text("".join(x for x in log.read_text().splitlines(keepends=True) if '"add"' not in x))
    os.utime(log, ns=(st.st_atime_ns, st.st_mtime_ns))
    problems = verify_tables(store)
    assert any("table frames holds" in p and "its record counted" in p for p in problems), problems


def test_the_store_that_commits_a_version_reads_its_new_files_checksummed(
    tmp_path: Path, ground: Path, monkeypatch
):
    """An ingest builds the new version's indexes with the store that committed it: the
    files it reads are listed with the checksums the new record keeps (not as the commit
    counted them, before there was a record)."""
    import mocapdb.ingestion.run as run

    seen = {}
    index = run._index

    def spy(store, version, recordings, timings):
        rec = store.resolve(version)
        for name in ("frames", "segments"):
            listed = store._files(name, rec.tables[name])
            seen[name] = (len(listed.files), len(listed.sums))
        return index(store, version, recordings, timings)

    lib = tmp_path / "lib"
    ingest(lib, files(ground, 1, "lying"), "lying", "S01")
    monkeypatch.setattr(run, "_index", spy)
    ingest(lib, files(ground, 2, "lying"), "lying", "S02")
    assert seen == {"frames": (2, 2), "segments": (2, 2)}, seen


def test_a_store_open_across_a_rebuild_of_its_library_reads_the_new_one(tmp_path: Path, ground: Path):
    lib = tmp_path / "lib"
    ingest(lib, files(ground, 1, "lying"), "lying", "S01", index=False)
    store = Store.open(lib)
    before = store.table("frames", columns=["clip_id"])
    shutil.rmtree(lib)  # as `mocapdb demo` rebuilds its library: the same table versions again
    ingest(lib, files(ground, 2, "lying"), "lying", "S02", index=False)
    after = store.table("frames", columns=["clip_id"])
    assert after.equals(Store.open(lib).table("frames", columns=["clip_id"]))
    assert set(after.column("clip_id").to_pylist()).isdisjoint(before.column("clip_id").to_pylist())


def test_reads_follow_the_version_records_through_a_forced_reingest_and_verify_checks_them(
    tmp_path: Path, ground: Path, monkeypatch
):
    from mocapdb.library.listing import list_files

    lib = tmp_path / "lib"
    ingest(lib, files(ground, 1, "lying"), "lying", "S01", index=False)
    ingest(lib, files(ground, 2, "standing"), "standing", "S02", index=False)
    ingest(lib, files(ground, 1, "lying"), "lying", "S01", index=False, force=True)  # rewrites files
    ingest(lib, files(ground, 3, "lying"), "lying", "S03", index=False)
    records = Store.open(lib).versions()
    assert any(r.removed and any(r.removed.values()) for r in records)  # the forced one removed some
    store = Store.open(lib)
    opened = []
    delta = store._delta
    monkeypatch.setattr(store, "_delta", lambda name, v=None: opened.append(name) or delta(name, v))
    for r in records:
        for name in ("clips", "frames", "segments"):
            mine = [f for f, _ in store._files(name, r.tables[name]).files]
            # the same files in the same order (so rows are read in the same order) as the log's
            assert mine == [f for f, _ in list_files(Store.open(lib), name, r.tables[name]).files], (r, name)
    content = {n: t.sort_by("clip_id") for n, t in store.content().items() if "clip_id" in t.column_names}
    assert opened == []  # every version read without a Delta log
    assert verify_tables(Store.open(lib)) == []
    # records written before they named what they removed: read from the log, the same
    path = lib / "_mocapdb" / "versions" / "000003.json"
    forced = json.loads(path.read_text())
    gone = {n: fs for n, fs in forced.pop("removed").items() if fs}
    path.write_text(json.dumps(forced))
    old = Store.open(lib)
    assert {n: t.sort_by("clip_id") for n, t in old.content().items() if n in content} == content
    assert verify_tables(old) == []
    # a record that does not name a file the commit removed: verify names the difference
    forced["removed"] = {n: [] for n in ("clips", "frames", "segments")}
    path.write_text(json.dumps(forced))
    problems = verify_tables(Store.open(lib))
    name = next(iter(gone))
    assert any(f"table {name}" in p and "lacks 1 they name" in p for p in problems), (gone, problems)


def test_reads_go_to_the_delta_log_when_the_records_are_not_whole(tmp_path: Path, ground: Path):
    """A record lost, or one naming a later table version than the next (edited): the
    records cannot say which files a version holds, so reads list the Delta log (and
    verify names the damage); a record whose ``removed`` is no list, or that names a
    file by another spelling of its path, is refused."""
    lib = tmp_path / "lib"
    for s in (1, 2, 3):
        ingest(lib, files(ground, s, "lying"), "lying", f"S{s:02d}", index=False)
    want = Store.open(lib).table("clips", columns=["clip_id"]).column("clip_id").to_pylist()
    path = lib / "_mocapdb" / "versions"
    (path / "000002.json").rename(tmp_path / "2.json")
    store = Store.open(lib)
    assert store.table("clips", columns=["clip_id"]).column("clip_id").to_pylist() == want
    assert any("not numbered" in p for p in verify_tables(store))
    (tmp_path / "2.json").rename(path / "000002.json")
    saved = (path / "000001.json").read_text()
    one = json.loads(saved)
    one["tables"]["clips"] = json.loads((path / "000003.json").read_text())["tables"]["clips"]
    (path / "000001.json").write_text(json.dumps(one))  # the latest version's files as they are
    assert Store.open(lib).table("clips", columns=["clip_id"]).column("clip_id").to_pylist() == want
    (path / "000001.json").write_text(saved)
    three = json.loads((path / "000003.json").read_text())
    (path / "000003.json").write_text(json.dumps(dict(three, removed={"clips": "x.parquet"})))
    with pytest.raises(LibraryError, match=r"version record 000003\.json is corrupt"):
        Store.open(lib).table("clips")
    odd = {n: {f.replace("/", "/./", 1): v for f, v in fs.items()} for n, fs in three["files"].items()}
    (path / "000003.json").write_text(json.dumps(dict(three, files=odd)))
    with pytest.raises(LibraryError, match=r"a version record names 'condition=lying/\./"):
        Store.open(lib).table("frames")


def test_a_selective_read_runs_on_the_calling_thread(tmp_path: Path, ground: Path, monkeypatch):
    """Reading a few clips' rows (what a reconstruction reads) decodes them on the calling
    thread: Arrow's reader threads allocate from heaps of their own that stay resident
    while the threads idle. A whole table may use the threads. The rows are the same."""
    import pyarrow.parquet as pq

    lib = tmp_path / "lib"
    ingest(lib, files(ground, 1, "lying"), "lying", "S01")
    store = Store.open(lib)
    seen: list[bool] = []
    read = pq.ParquetFile.read_row_groups

    def noted(self, *args, **kwargs):
        seen.append(kwargs.get("use_threads", True))
        return read(self, *args, **kwargs)

    monkeypatch.setattr(pq.ParquetFile, "read_row_groups", noted)
    whole = store.table("frames", 1, columns=["clip_id", "frame"])
    assert seen and all(seen)
    seen.clear()
    clip = whole.column("clip_id")[0].as_py()
    some = store.table("frames", 1, columns=["clip_id", "frame"], where={"clip_id": [clip]})
    assert seen and not any(seen)
    assert some.num_rows == whole.num_rows  # one clip: all its rows
