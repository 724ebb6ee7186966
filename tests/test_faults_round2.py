"""Reliability, second round: nothing read or written outside its place (issue 31)."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from mocapdb.cli import main
from mocapdb.io.recording_files import write_recording
from mocapdb.signals.simulate import simulate
from mocapdb.synth.library import random_subject
from mocapdb.synth.swimmer import synthesize

from .conftest import run_cli


def refused(capsys, *argv, says: str = "") -> str:
    """Run the command; it must exit 2 with one line on stderr (containing ``says``)."""
    code = main([str(a) for a in argv])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2, (argv, code, err)
    assert len(err) == 1, err
    assert says in err[0], err[0]
    return err[0]


@pytest.fixture(scope="module")
def rec(tmp_path_factory) -> Path:
    swim = synthesize(random_subject("crawl", seed=2), "underwater", seconds=8, seed=2)
    return write_recording(
        simulate(swim.motion, "waa006", seed=2), tmp_path_factory.mktemp("r") / "rec.parquet"
    )


@pytest.mark.parametrize("pattern", ["../../../../etc/passwd", "/etc/passwd", "..", "a/../../b.csv", ""])
def test_a_column_maps_file_glob_stays_in_the_recordings_folder(tmp_path: Path, capsys, pattern: str):
    """A map's one-file-per-sensor glob cannot name a file outside the recording's folder:
    refused when the map is read, and nothing of any file is echoed."""
    folder = tmp_path / "export"
    folder.mkdir()
    (folder / "x.csv").write_text("t,a\n0,1\n")
    cmap = tmp_path / "map.toml"
    cmap.write_text(
        'name = "vendor"\ntime = "t"\n[sensors.l_wrist]\n'
        f'file = "{pattern}"\nacc = ["a", "a", "a"]\ngyro = ["a", "a", "a"]\n'
    )
    err = refused(
        capsys,
        "calibrate",
        folder,
        "--format",
        cmap,
        "--out",
        tmp_path / "m.json",
        says="file must be a glob inside",
    )
    assert "root:" not in err and str(cmap) in err


def test_a_link_out_of_the_recordings_folder_is_not_followed(tmp_path: Path, capsys):
    outside = tmp_path / "secret.csv"
    outside.write_text("t,a\nroot:x:0:0,1\n")
    folder = tmp_path / "export"
    folder.mkdir()
    (folder / "l_wrist.csv").symlink_to(outside)
    cmap = tmp_path / "map.toml"
    cmap.write_text(
        'name = "vendor"\ntime = "t"\n[sensors.l_wrist]\n'
        'file = "*.csv"\nacc = ["a", "a", "a"]\ngyro = ["a", "a", "a"]\n'
    )
    err = refused(
        capsys, "calibrate", folder, "--format", cmap, "--out", tmp_path / "m.json", says="no file matches"
    )
    assert "root:" not in err


@pytest.mark.parametrize("name", ["Left Arm", "Left\\nMOTION", "", "a{b}"])
def test_a_rig_joint_that_is_not_a_name_is_refused(tmp_path: Path, rec: Path, capsys, name: str):
    """A joint name with a space, a newline or braces (or none) would write a BVH that
    cannot be read back: the profile is refused, naming the joint, before any work."""
    from mocapdb.io.rigs import __file__ as rigs

    text = (Path(rigs).parent / "mixamo.toml").read_text().replace("mixamorig:LeftArm", name)
    rig = tmp_path / "rig.toml"
    rig.write_text(text)
    refused(
        capsys,
        "reconstruct",
        tmp_path / "lib",
        rec,
        "--out",
        tmp_path / "o.bvh",
        "--rig",
        rig,
        says="is not a name",
    )
    assert not (tmp_path / "o.bvh").exists()


# ------------------------------------------------------------ bit rot in library files


@pytest.fixture(scope="module")
def library(tmp_path_factory) -> tuple[Path, Path, bytes]:
    """A two-version library, a recording, and the BVH a healthy reconstruction gives."""
    from mocapdb.ingestion import ingest
    from mocapdb.synth.library import write_library

    d = tmp_path_factory.mktemp("rot")
    entries = write_library(d / "g", subjects=2, conditions=("lying", "standing"), seconds=8, seed=4)
    for e in entries:
        ingest(d / "lib", [d / "g" / e["bvh"]], e["condition"], e["subject"])
    swim = synthesize(random_subject("crawl", seed=9), "underwater", seconds=6, seed=9)
    rec = write_recording(simulate(swim.motion, "waa006", seed=9), d / "rec.parquet")
    assert main(["reconstruct", str(d / "lib"), str(rec), "--out", str(d / "ok.bvh")]) == 0
    return d / "lib", rec, (d / "ok.bvh").read_bytes()


def _copy(library, tmp_path: Path) -> Path:
    import shutil

    lib = tmp_path / "lib"
    shutil.copytree(library[0], lib)
    return lib


def _data_file(lib: Path, table: str) -> Path:
    return sorted((lib / table).rglob("*.parquet"))[0]


@pytest.mark.parametrize("table", ["frames", "segments", "clips"])
@pytest.mark.parametrize("damage", ["flip", "footer", "swap"])
def test_bit_rot_in_a_data_file_fails_verify_and_every_read(library, tmp_path: Path, capsys, table, damage):
    """A flipped byte in a data page, a damaged footer, or another file of the same
    schema put in its place: each version record keeps every file's size and SHA-256, so
    ``verify`` names the file (exit 2) and a reconstruction refuses it (exit 2), rather
    than answering from it."""
    lib = _copy(library, tmp_path)
    f = _data_file(lib, table)
    data = bytearray(f.read_bytes())
    if damage == "flip":
        data[len(data) // 3] ^= 0x55
    elif damage == "footer":
        data[-12] ^= 0xFF
    else:
        other = sorted((lib / table).rglob("*.parquet"))[-1]
        assert other != f
        data = bytearray(other.read_bytes())
    f.write_bytes(bytes(data))
    refused(capsys, "verify", lib, says=f"table {table}")
    out = tmp_path / "o.bvh"
    code = main(["reconstruct", str(lib), str(library[1]), "--out", str(out)])
    err = capsys.readouterr().err.strip().splitlines()
    if code == 0:  # a table the reconstruction does not read: the same answer
        assert table == "clips" and out.read_bytes() == library[2]
        return
    assert code == 2 and len(err) == 1 and f"table {table}" in err[0], err
    assert "does not hold what was written" in err[0] or "cannot be read" in err[0]
    assert not (tmp_path / "o.bvh").exists()


def test_records_without_checksums_are_read_and_verified_as_before(library, tmp_path: Path, capsys):
    """A library written before files were checksummed (no ``files`` in its records)."""
    import json

    lib = _copy(library, tmp_path)
    for r in (lib / "_mocapdb" / "versions").glob("*.json"):
        d = json.loads(r.read_text())
        d.pop("files", None)
        r.write_text(json.dumps(d))
    assert main(["verify", str(lib)]) == 0
    assert main(["verify", str(lib), "--quick"]) == 0
    capsys.readouterr()


@settings(max_examples=12, deadline=None)
@given(data=st.data())
def test_random_damage_to_any_library_file_is_found_or_harmless(library, tmp_path_factory, data):
    """Random bytes of a random library file damaged: either ``verify`` fails, or a
    reconstruction gives exactly the undamaged library's answer (or refuses in one line)."""
    import contextlib
    import io

    lib = _copy(library, tmp_path_factory.mktemp("fuzz"))
    files = sorted(p for p in lib.rglob("*") if p.is_file() and p.stat().st_size and p.name != ".lock")
    f = data.draw(st.sampled_from(files))
    raw = bytearray(f.read_bytes())
    for _ in range(data.draw(st.integers(1, 4))):
        i = data.draw(st.integers(0, len(raw) - 1))
        raw[i] ^= data.draw(st.integers(1, 255))
    f.write_bytes(bytes(raw))
    quiet = io.StringIO()
    with contextlib.redirect_stdout(quiet), contextlib.redirect_stderr(quiet):
        verified = main(["verify", str(lib)])
        out = lib.parent / "o.bvh"
        code = main(["reconstruct", str(lib), str(library[1]), "--out", str(out)])
    assert verified in (0, 2) and code in (0, 2), quiet.getvalue()[-500:]
    if verified == 0 and code == 0:
        assert out.read_bytes() == library[2], (
            f"{f.relative_to(lib)} damaged, verify said ok, the answer changed"
        )


def test_a_lost_latest_version_record_is_refused_not_rolled_back(library, tmp_path: Path, capsys):
    """With the latest record gone, the tables look like a killed writer's, but the index
    manifest names that version: an ingest refuses (naming the record) instead of rolling
    every table back and writing a second version of that number; verify says so too."""
    lib = _copy(library, tmp_path)
    latest = sorted((lib / "_mocapdb" / "versions").glob("*.json"))[-1]
    latest.unlink()
    before = sorted(p.name for p in (lib / "frames" / "_delta_log").glob("*.json"))
    from mocapdb.synth.library import write_library

    new = write_library(tmp_path / "new", subjects=1, conditions=("lying",), seconds=5, seed=77)[0]
    bvh = tmp_path / "new" / new["bvh"]
    refused(
        capsys,
        "ingest",
        lib,
        bvh,
        "--condition",
        "lying",
        "--subject",
        "S9",
        says=f"{latest.name} is missing",
    )
    assert (
        sorted(p.name for p in (lib / "frames" / "_delta_log").glob("*.json")) == before
    )  # nothing restored
    refused(capsys, "verify", lib, says=f"{latest.name} is missing")


def test_a_tag_naming_a_version_the_library_lacks_fails_verify(library, tmp_path: Path, capsys):
    import json

    lib = _copy(library, tmp_path)
    (lib / "_mocapdb" / "tags.json").write_text(json.dumps({"paper": 99}))
    refused(capsys, "verify", lib, says="tag 'paper' names version 99")


def test_a_version_record_moved_onto_a_later_table_fails_verify(library, tmp_path: Path, capsys):
    """Version 1's record edited to name version 2's frames table (and its row counts
    removed): version 1 would read 2's clips; the files' record says whose they are."""
    import json

    lib = _copy(library, tmp_path)
    path = lib / "_mocapdb" / "versions"
    one, two = (json.loads((path / f"00000{i}.json").read_text()) for i in (1, 2))
    one["tables"]["frames"] = two["tables"]["frames"]
    one.pop("rows")
    (path / "000001.json").write_text(json.dumps(one))
    refused(capsys, "verify", lib, says="its record does not name its own table")


def test_a_newline_in_a_files_own_metadata_cannot_forge_a_message(rec: Path, tmp_path: Path, capsys):
    """``calibrate`` names the file it read, not the source its metadata claims, and no
    text read from a file can put a second line on stderr."""
    import json

    import pyarrow.parquet as pq

    t = pq.read_table(rec)
    meta = json.loads(t.schema.metadata[b"mocapdb"])
    meta["source"] = "evil\nmocapdb: error: forged"
    bad = tmp_path / "src.parquet"
    pq.write_table(t.replace_schema_metadata({b"mocapdb": json.dumps(meta).encode()}), bad)
    err = refused(capsys, "calibrate", bad, "--out", tmp_path / "m.json", "--still", "100", says=str(bad))
    assert "forged" not in err


def test_an_input_nested_thousands_deep_is_one_line(library, tmp_path: Path, capsys):
    deep = tmp_path / "deep.json"
    deep.write_text("[" * 100_000)
    out = tmp_path / "o.bvh"
    lib, rec = library[0], library[1]
    err = refused(capsys, "reconstruct", lib, rec, "--mounting", deep, "--out", out, says="nested too deeply")
    assert str(deep) in err and not out.exists()  # the file is named
    nested = "{" + '"a": {' * 100_000 + "}" * 100_001
    deep.write_text(nested)
    for args in (["view", library[0].parent / "ok.bvh", "--report", deep, "--out", tmp_path / "p.html"],):
        assert str(deep) in refused(capsys, *args, says="nested too deeply")
    toml = tmp_path / "deep.toml"
    toml.write_text("a = " + "[" * 100_000 + "]" * 100_000)
    assert str(toml) in refused(
        capsys, "info", library[0].parent / "ok.bvh", "--rig", toml, says="nested too deeply"
    )


@pytest.mark.parametrize("edit", [{"gyro_weight": 1e308}, {"version": 99}, {"duration_weight": 0.0}])
def test_an_edited_feature_spec_is_refused_not_used(library, tmp_path: Path, edit: dict):
    """The indexes were built from the library's features; a library.json whose
    feature_spec was edited afterwards (still a valid spec) would match recordings by other
    features than theirs: reconstruct refuses it in one line and verify names it."""
    import json

    copy = _copy(library, tmp_path)
    meta = copy / "_mocapdb" / "library.json"
    info = json.loads(meta.read_text())
    info["feature_spec"] = {**info["feature_spec"], **edit}
    meta.write_text(json.dumps(info))
    proc = run_cli("reconstruct", copy, library[1], "--out", tmp_path / "o.bvh")
    assert proc.returncode == 2 and "feature_spec was edited" in proc.stderr, proc.stderr
    assert len(proc.stderr.strip().splitlines()) == 1 and not (tmp_path / "o.bvh").exists()
    proc = run_cli("verify", copy)
    assert proc.returncode == 2 and "feature_spec was edited" in proc.stderr


def test_a_dangling_symlink_library_is_one_line(tmp_path: Path):
    from mocapdb.io.bvh_writer import write_bvh

    from .conftest import random_motion

    (tmp_path / "lib").symlink_to(tmp_path / "nowhere")
    bvh = write_bvh(random_motion(20, fps=50.0), tmp_path / "m.bvh")
    proc = run_cli("ingest", tmp_path / "lib", bvh, "--condition", "lying", "--subject", "S1")
    assert proc.returncode == 2 and "symbolic link" in proc.stderr and len(proc.stderr.splitlines()) == 1
    assert not (tmp_path / "nowhere").exists()


def _tree(lib: Path) -> dict[str, bytes | None]:
    """Every file (its bytes) and folder (None) under ``lib``."""
    return {str(f.relative_to(lib)): f.read_bytes() if f.is_file() else None for f in sorted(lib.rglob("*"))}


@pytest.mark.parametrize(
    ("says", "argv"),
    [
        ("is the library", ("synth", "--out", "{lib}", "--subjects", "1", "--seconds", "2")),
        ("inside the library", ("synth", "--out", "{lib}/clips", "--subjects", "1", "--seconds", "2")),
        ("inside the library", ("synth", "--out", "{lib}/_mocapdb/new", "--subjects", "1")),
        ("is the library", ("demo", "--out", "{lib}")),
        ("inside the library", ("demo", "--out", "{lib}/frames")),
        (
            "cannot hold another",
            ("ingest", "{lib}/frames/new", "{bvh}", "--condition", "lying", "--subject", "S9"),
        ),
        (
            "cannot hold another",
            ("ingest", "{lib}/clips/a/b", "{bvh}", "--condition", "lying", "--subject", "S9"),
        ),
    ],
)
def test_no_command_writes_a_folder_inside_a_library(library, tmp_path: Path, capsys, says, argv):
    """An output folder (``synth``, ``demo``) or a new library given inside an existing
    library wrote there with exit 0 (the re-audit of item 3); now one line, nothing written."""
    from mocapdb.io.bvh_writer import write_bvh

    from .conftest import random_motion

    lib = _copy(library, tmp_path)
    bvh = write_bvh(random_motion(20, fps=50.0), tmp_path / "m.bvh")
    before = _tree(lib)
    refused(capsys, *(a.format(lib=lib, bvh=bvh) for a in argv), says=says)
    assert _tree(lib) == before


def test_an_output_folder_that_is_a_file_is_one_line(tmp_path: Path, capsys):
    (tmp_path / "f").write_text("x")
    refused(
        capsys, "synth", "--out", tmp_path / "f", "--subjects", "1", says="is a file, not an output folder"
    )
    assert (tmp_path / "f").read_text() == "x"


def _limited(size: int):
    """For a child process: files may not grow past ``size`` bytes (as a full disk, the
    write fails; without root, where no small disk can be mounted)."""
    import resource
    import signal

    def limit() -> None:
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
        resource.setrlimit(resource.RLIMIT_FSIZE, (size, size))

    return limit


def _run_limited(size: int, *argv) -> subprocess.CompletedProcess:
    """``mocapdb ARGV`` in a child whose files may not grow past ``size`` bytes."""
    return subprocess.run(
        [sys.executable, "-m", "mocapdb", *map(str, argv)],
        preexec_fn=_limited(size),
        capture_output=True,
        text=True,
        timeout=300,
    )


def _one_line(proc: subprocess.CompletedProcess, says: str) -> None:
    assert proc.returncode == 2, proc.stderr
    assert proc.stderr.count("\n") == 1 and "panicked" not in proc.stderr, proc.stderr
    assert says in proc.stderr, proc.stderr


@pytest.fixture(scope="module")
def ground_bvh(tmp_path_factory) -> Path:
    from mocapdb.synth.library import write_library

    d = tmp_path_factory.mktemp("g")
    return d / write_library(d, subjects=1, conditions=("lying",), seconds=20, seed=3)[0]["bvh"]


def test_a_write_that_fails_in_deltalakes_threads_is_one_line(ground_bvh, tmp_path: Path):
    """A Delta write failing for want of room made a Rust worker thread print a panic
    and a backtrace on stderr beside the error (item 7); now only the one line, and the
    library stays as it was."""
    lib = tmp_path / "lib"
    proc = _run_limited(60_000, "ingest", lib, ground_bvh, "--condition", "lying", "--subject", "S1")
    _one_line(proc, "file size limit")
    assert "stays at version 0" in proc.stderr
    assert run_cli("verify", lib).returncode == 0


def test_a_library_whose_creation_failed_can_be_made_again(ground_bvh, tmp_path: Path):
    """No room for the new library's empty tables: one line, and what was made is taken
    away, so the next ingest makes the library (it said "directory exists and is not a
    mocapdb library")."""
    lib = tmp_path / "lib"
    _one_line(
        _run_limited(4_000, "ingest", lib, ground_bvh, "--condition", "lying", "--subject", "S1"),
        "cannot be created",
    )
    assert sorted(p.name for p in lib.rglob("*")) == ["_mocapdb", "lock", "versions"]
    assert run_cli("ingest", lib, ground_bvh, "--condition", "lying", "--subject", "S1").returncode == 0
    assert run_cli("verify", lib).returncode == 0


def test_no_room_for_a_bvh_headers_scratch_copy_is_one_line(ground_bvh, tmp_path: Path):
    proc = _run_limited(1_500, "info", ground_bvh)
    _one_line(proc, f"{ground_bvh}: cannot be read: no room for a scratch copy")


@pytest.mark.parametrize(
    ("name", "extra"),
    [("o.bvh", ()), ("o.trc", ()), ("strip.png", ("--png",)), ("anim.gif", ("--gif",))],
)
def test_an_output_that_finds_no_room_is_one_line_and_leaves_nothing(library, tmp_path: Path, name, extra):
    """A full disk while a BVH or a picture was written: exit 1 "internal error" (the BVH
    writer's close flushed again inside its error path; the pictures were not written
    through a temporary file) and half a GIF left; now one line and no file."""
    out = tmp_path / "out"
    out.mkdir()
    if extra:
        argv = ["render", library[0].parent / "ok.bvh", *extra, out / name]
    else:
        argv = ["reconstruct", library[0], library[1], "--out", out / name]
    _one_line(_run_limited(20_000, *argv), f"{out / name}: cannot write")
    assert list(out.iterdir()) == []


def test_what_deltalakes_threads_print_is_passed_on_when_the_write_succeeds(capfd):
    """Held back only while the write runs: text printed on fd 2 by a write that succeeds
    still reaches stderr; a write that fails keeps only its one-line error."""
    import os

    from mocapdb.core.errors import LibraryError
    from mocapdb.library.store import native_errors

    with native_errors("table frames: cannot write", Path("lib"), writing=True):
        os.write(2, b"a native warning\n")
    assert capfd.readouterr().err == "a native warning\n"
    with pytest.raises(LibraryError, match=r"cannot write \(the disk is full\)"):
        with native_errors("table frames: cannot write", Path("lib"), writing=True):
            os.write(2, b"thread panicked\n")
            raise OSError("Unable to copy data to file: No space left on device (os error 28)")
    os.write(2, b"after\n")  # fd 2 is the real stderr again
    assert capfd.readouterr().err == "after\n"


@pytest.mark.parametrize("address", ["notaurl::::", "tcp://10.0.0.1:99999", "tcp://host"])
def test_a_malformed_scheduler_address_is_refused_at_once(address: str):
    """Not a Dask address: one line, before any client is made (a half-made client's
    clean-up at exit waited 20 s and printed a traceback)."""
    pytest.importorskip("distributed")
    from mocapdb.core.errors import InputError
    from mocapdb.ingestion.dask import scheduler_address

    with pytest.raises(InputError, match="is not a Dask scheduler address"):
        scheduler_address(address)
    assert scheduler_address("tcp://127.0.0.1:8786") == "tcp://127.0.0.1:8786"
