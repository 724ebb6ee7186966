"""Ingest on Dask workers: the same library as the local executor, bad files, clear errors."""

from __future__ import annotations

import sys
import time
from pathlib import Path

import pytest
from distributed import LocalCluster

from mocapdb.cli import main
from mocapdb.core.errors import InputError
from mocapdb.ingestion import ingest
from mocapdb.ingestion.dask import local_cluster
from mocapdb.library.schema import TABLES
from mocapdb.library.store import Store
from mocapdb.library.verify import verify_tables
from mocapdb.synth.library import write_library


@pytest.fixture(scope="module")
def ground(tmp_path_factory) -> list[Path]:
    d = tmp_path_factory.mktemp("ground")
    entries = write_library(d, subjects=3, conditions=("lying",), seconds=8, fps=60, seed=11)
    return [d / e["bvh"] for e in entries]


@pytest.fixture(scope="module")
def cluster():
    with local_cluster(2) as c:
        yield c


def test_dask_ingest_gives_exactly_the_local_library(tmp_path: Path, ground: list[Path], cluster):
    local = ingest(tmp_path / "local", ground, "lying", "S")
    remote = ingest(
        tmp_path / "dask", ground, "lying", "S", executor="dask", scheduler=cluster.scheduler_address
    )
    assert remote.rejected == [] and len(remote.added) == 3 and remote.segments == local.segments
    a, b = Store.open(tmp_path / "local").content(), Store.open(tmp_path / "dask").content()
    for name in TABLES:
        assert a[name].num_rows > 0
        assert a[name].schema.equals(b[name].schema), name
        assert a[name].equals(b[name]), name
    assert verify_tables(Store.open(tmp_path / "dask")) == []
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
    a, b = Store.open(lib).content(), Store.open(tmp_path / "local").content()
    assert all(a[n].equals(b[n]) for n in TABLES)


def test_unreachable_scheduler_is_a_clear_error_not_a_hang(tmp_path: Path, ground: list[Path], monkeypatch):
    import mocapdb.ingestion.dask as dask_exec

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
    import mocapdb.ingestion.dask as dask_exec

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


def test_our_workers_keep_one_thread_but_not_dasks_malloc_trim(cluster):
    from distributed import Client

    with Client(cluster.scheduler_address) as c:
        env = c.run(
            lambda: {
                k: __import__("os").environ.get(k) for k in ("OMP_NUM_THREADS", "MALLOC_TRIM_THRESHOLD_")
            }
        )
    assert len(env) == 2 and all(
        e == {"OMP_NUM_THREADS": "1", "MALLOC_TRIM_THRESHOLD_": None} for e in env.values()
    )
