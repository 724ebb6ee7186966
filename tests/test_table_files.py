"""Reading a table version's data files (mocapdb.library.store.TableFiles): partition values from
the directories, rows chosen by ``where``, row groups skipped by their statistics."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from mocapdb.core.errors import LibraryError
from mocapdb.library.listing import list_files
from mocapdb.library.tables import TableFiles, _row_groups_holding

SCHEMA = pa.schema(
    [("clip_id", pa.string()), ("condition", pa.string()), ("frame", pa.int64()), ("t", pa.float64())]
)


def _write(tmp: Path, rows: list[tuple[str, str, int]], group: int) -> TableFiles:
    """One file per condition under ``condition=…/``, ``group`` rows per row group."""
    files = []
    for cond in sorted({r[1] for r in rows}):
        mine = [r for r in rows if r[1] == cond]
        d = tmp / "t" / f"condition={cond.replace(' ', '%20')}"
        d.mkdir(parents=True, exist_ok=True)
        t = pa.table(
            {
                "clip_id": [r[0] for r in mine],
                "frame": pa.array([r[2] for r in mine], pa.int64()),
                "t": [r[2] / 10 for r in mine],
            }
        )
        path = d / "part-0.parquet"
        pq.write_table(t, path, row_group_size=group)
        files.append((str(path), {"condition": cond}))
    return TableFiles("t", tuple(files), SCHEMA, tmp)


ROWS = st.lists(
    st.tuples(
        st.sampled_from("abcde"), st.sampled_from(["lying", "standing", "on back"]), st.integers(0, 50)
    ),
    min_size=1,
    max_size=60,
)


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(
    ROWS,
    st.integers(1, 8),
    st.one_of(st.none(), st.sampled_from("abcdef"), st.lists(st.sampled_from("abcdef"), max_size=3)),
    st.one_of(st.none(), st.sampled_from(["lying", "on back", "hanging"])),
    st.one_of(st.none(), st.lists(st.integers(0, 50), max_size=4)),
)
def test_where_reads_exactly_the_rows_that_match(tmp_path_factory, rows, group, clip, cond, frames):
    tf = _write(tmp_path_factory.mktemp("tf"), rows, group)
    where = {k: v for k, v in {"clip_id": clip, "condition": cond, "frame": frames}.items() if v is not None}

    def match(r) -> bool:
        for k, v in where.items():
            x = {"clip_id": r[0], "condition": r[1], "frame": r[2]}[k]
            if not (x in v if isinstance(v, list) else x == v):
                return False
        return True

    got = tf.read(where=where)
    assert got.schema == SCHEMA
    # files are read one condition after another, rows in file order
    want = sorted((r for r in rows if match(r)), key=lambda r: r[1])
    assert list(
        zip(*[got.column(c).to_pylist() for c in ("clip_id", "condition", "frame")], strict=True)
    ) == [tuple(r) for r in want] or (not want and got.num_rows == 0)
    assert tf.count_rows() == len(rows)


def test_row_groups_that_cannot_hold_the_rows_are_skipped(tmp_path: Path):
    rows = [(c, "lying", i) for i, c in enumerate("aaabbbcccddd")]
    tf = _write(tmp_path, rows, group=3)  # one clip per row group
    pf = pq.ParquetFile(tf.files[0][0])
    assert _row_groups_holding(pf, {"clip_id": ["c"]}) == [2]
    assert _row_groups_holding(pf, {"clip_id": ["a", "d"]}) == [0, 3]
    assert _row_groups_holding(pf, {"clip_id": ["bb"]}) == []  # after b, before c
    assert _row_groups_holding(pf, {"frame": [4, 11]}) == [1, 3]
    assert _row_groups_holding(pf, {"frame": ["4"]}) == [0, 1, 2, 3]  # of another type: no pruning
    assert tf.read(["frame"], {"clip_id": "c"}).column("frame").to_pylist() == [6, 7, 8]
    wide = _write(tmp_path / "wide", rows, group=6)  # a-b, then c-d: "ab" may be in the first
    assert _row_groups_holding(pq.ParquetFile(wide.files[0][0]), {"clip_id": ["ab"]}) == [0]
    assert wide.read(where={"clip_id": "ab"}).num_rows == 0


def test_columns_chosen_and_a_column_a_file_lacks_is_null(tmp_path: Path):
    tf = _write(tmp_path, [("a", "lying", 1), ("b", "lying", 2)], group=10)
    wider = pa.schema([*SCHEMA, pa.field("extra", pa.float64())])
    tf = TableFiles("t", tf.files, wider, tmp_path)
    got = tf.read(["extra", "condition", "clip_id"])
    assert got.schema.names == ["extra", "condition", "clip_id"]
    assert got.column("extra").null_count == 2 and got.column("condition").to_pylist() == ["lying"] * 2
    assert tf.read(where={"extra": [1.0]}).num_rows == 0
    assert tf.read(where={"clip_id": []}).num_rows == 0


def test_a_damaged_file_is_one_line_naming_it(tmp_path: Path):
    tf = _write(tmp_path, [("a", "lying", 1)], group=10)
    path = Path(tf.files[0][0])
    path.write_bytes(path.read_bytes()[:20])
    with pytest.raises(LibraryError, match=r"table t cannot be read \(part-0\.parquet: .*magic"):
        tf.read()
    np.testing.assert_equal(tf.files[0][1], {"condition": "lying"})


def test_the_files_of_a_library_version_and_one_listed_outside_its_table(tmp_path: Path, monkeypatch):
    from mocapdb.ingestion import ingest
    from mocapdb.io.bvh_writer import write_bvh
    from mocapdb.library.store import Store
    from mocapdb.synth.library import random_subject
    from mocapdb.synth.swimmer import synthesize

    clip = synthesize(random_subject("crawl", seed=1), "lying", seconds=8, fps=60, seed=1)
    ingest(tmp_path / "lib", [write_bvh(clip.motion, tmp_path / "c.bvh")], "lying", "S1")
    store = Store(tmp_path / "lib")
    frames = store.files("frames")
    assert [p for _, p in frames.files] == [{"condition": "lying"}]
    assert frames.count_rows() == clip.motion.n_frames == frames.read(["frame"]).num_rows
    outside = tmp_path / "elsewhere.parquet"
    outside.write_bytes(Path(frames.files[0][0]).read_bytes())
    # a version record naming a file outside the table (reads follow the records)
    path = tmp_path / "lib" / "_mocapdb" / "versions" / "000001.json"
    record = json.loads(path.read_text())
    record["files"]["frames"] = {"../../elsewhere.parquet": next(iter(record["files"]["frames"].values()))}
    path.write_text(json.dumps(record))
    with pytest.raises(LibraryError, match="lists a data file outside the table"):
        Store(tmp_path / "lib").files("frames")  # a new store: the first one listed them already
    # and a Delta log doing so (read where records do not name what they removed)
    delta = type(store._delta("frames"))
    monkeypatch.setattr(delta, "file_uris", lambda self: [str(outside)])
    with pytest.raises(LibraryError, match="lists a data file outside the table"):
        list_files(Store(tmp_path / "lib"), "frames", 1)
