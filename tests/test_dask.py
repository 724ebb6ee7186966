"""Ingest on Dask workers: the same library as the local executor, bad files, clear errors."""

from __future__ import annotations

import sys
import time
from pathlib import Path

import pytest
from distributed import LocalCluster

from mocapdb.cli import main
from mocapdb.errors import InputError
from mocapdb.ingest import ingest
from mocapdb.store import Store
from mocapdb.synth import write_library

#: Columns that differ between any two ingests (when and which ingest), not content.
VOLATILE = ("ingest_id", "ingested_at")
SORT = {"clips": ["clip_id"], "frames": ["clip_id", "frame"], "segments": ["segment_id"]}


@pytest.fixture(scope="module")
def ground(tmp_path_factory) -> list[Path]:
    d = tmp_path_factory.mktemp("ground")
    entries = write_library(d, subjects=3, conditions=("lying",), seconds=8, fps=60, seed=11)
    return [d / e["bvh"] for e in entries]


@pytest.fixture(scope="module")
def cluster():
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=":0") as c:
        yield c


def content(lib: Path) -> dict:
    store = Store.open(lib)
    out = {}
    for name, keys in SORT.items():
        t = store.table(name).sort_by([(k, "ascending") for k in keys])
        out[name] = t.drop_columns([c for c in VOLATILE if c in t.column_names])
    return out


def test_dask_ingest_gives_exactly_the_local_library(tmp_path: Path, ground: list[Path], cluster):
    local = ingest(tmp_path / "local", ground, "lying", "S")
    remote = ingest(
        tmp_path / "dask", ground, "lying", "S", executor="dask", scheduler=cluster.scheduler_address
    )
    assert remote.rejected == [] and len(remote.added) == 3 and remote.segments == local.segments
    a, b = content(tmp_path / "local"), content(tmp_path / "dask")
    for name in SORT:
        assert a[name].num_rows > 0
        assert a[name].schema.equals(b[name].schema), name
        assert a[name].equals(b[name]), name
    assert Store.open(tmp_path / "dask").verify() == []
    # a second Dask ingest of the same files is the same no-op as locally
    again = ingest(
        tmp_path / "dask", ground, "lying", "S", executor="dask", scheduler=cluster.scheduler_address
    )
    assert again.added == [] and len(again.skipped) == 3 and again.version == remote.version


def test_dask_rejects_a_bad_file_and_strict_commits_nothing(tmp_path: Path, ground: list[Path], cluster):
    bad = tmp_path / "bad.bvh"
    bad.write_text("HIERARCHY\nROOT hip\n{\n")
    lib = tmp_path / "lib"
    ingest(lib, ground[:1], "lying", "S")
    with pytest.raises(InputError, match="strict ingest: 1 file"):
        ingest(
            lib,
            [bad, ground[1]],
            "lying",
            "S",
            executor="dask",
            scheduler=cluster.scheduler_address,
            strict=True,
        )
    assert Store.open(lib).latest().version == 1
    r = ingest(lib, [bad, ground[1]], "lying", "S", executor="dask", scheduler=cluster.scheduler_address)
    assert r.version == 2 and r.added == [str(ground[1])]
    assert r.rejected[0][0] == str(bad) and str(bad) in r.rejected[0][1]


def test_cli_dask_with_its_own_local_cluster(tmp_path: Path, ground: list[Path]):
    lib = tmp_path / "lib"
    args = ["ingest", str(lib), *map(str, ground), "--condition", "lying", "--subject", "S"]
    assert main([*args, "--executor", "dask", "--jobs", "2"]) == 0
    ingest(tmp_path / "local", ground, "lying", "S")
    a, b = content(lib), content(tmp_path / "local")
    assert all(a[n].equals(b[n]) for n in SORT)


def test_unreachable_scheduler_is_a_clear_error_not_a_hang(tmp_path: Path, ground: list[Path], monkeypatch):
    import mocapdb.ingest.dask as dask_exec

    monkeypatch.setattr(dask_exec, "CONNECT_TIMEOUT", 2)
    t = time.perf_counter()
    with pytest.raises(InputError, match=r"cannot reach the Dask scheduler at tcp://127\.0\.0\.1:9"):
        ingest(tmp_path / "lib", ground[:1], "lying", "S", executor="dask", scheduler="tcp://127.0.0.1:9")
    assert time.perf_counter() - t < 30
    assert not (tmp_path / "lib" / "segments").exists()  # nothing written


def test_missing_dask_names_the_extra(tmp_path: Path, ground: list[Path], monkeypatch, capsys):
    monkeypatch.setitem(sys.modules, "distributed", None)  # import distributed → ImportError
    with pytest.raises(InputError, match=r"pip install 'mocapdb\[dask\]'"):
        ingest(tmp_path / "lib", ground[:1], "lying", "S", executor="dask")
    code = main(
        [
            "ingest",
            str(tmp_path / "l2"),
            str(ground[0]),
            "--condition",
            "lying",
            "--subject",
            "S",
            "--executor",
            "dask",
        ]
    )
    assert code == 2 and "mocapdb[dask]" in capsys.readouterr().err


def test_executor_arguments_are_checked(tmp_path: Path, ground: list[Path]):
    with pytest.raises(InputError, match="executor must be one of local, dask"):
        ingest(tmp_path / "lib", ground[:1], "lying", "S", executor="spark")
    with pytest.raises(InputError, match="needs executor='dask'"):
        ingest(tmp_path / "lib", ground[:1], "lying", "S", scheduler="tcp://127.0.0.1:8786")


def test_a_cluster_without_workers_is_refused_not_waited_for(tmp_path: Path, ground: list[Path], monkeypatch):
    import mocapdb.ingest.dask as dask_exec

    monkeypatch.setattr(dask_exec, "CONNECT_TIMEOUT", 2)
    with LocalCluster(n_workers=0, processes=False, dashboard_address=":0") as empty:
        t = time.perf_counter()
        with pytest.raises(InputError, match="has no workers"):
            ingest(
                tmp_path / "lib", ground[:1], "lying", "S", executor="dask", scheduler=empty.scheduler_address
            )
        assert time.perf_counter() - t < 30
    assert not (tmp_path / "lib").exists()


def test_workers_running_another_mocapdb_are_refused(tmp_path: Path, ground: list[Path], monkeypatch):
    import mocapdb

    monkeypatch.setattr(mocapdb, "__version__", "0.0.0-client")  # the workers keep the real one
    with pytest.raises(InputError, match=r"runs mocapdb .*, this client 0\.0\.0-client"):
        with LocalCluster(n_workers=1, processes=True, dashboard_address=":0") as c:
            ingest(tmp_path / "lib", ground[:1], "lying", "S", executor="dask", scheduler=c.scheduler_address)
