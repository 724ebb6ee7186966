"""Vendor layouts through TOML column maps, one file per sensor, and mounting."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.transform import Rotation, Slerp

from mocapdb.core.errors import InputError
from mocapdb.core.rotations import quat_angle
from mocapdb.core.skeleton import GRAVITY
from mocapdb.ingestion import ingest
from mocapdb.io.columns import FORMATS, ColumnMap
from mocapdb.io.recording import Recording
from mocapdb.io.recording_files import read_recording, write_recording
from mocapdb.query import Library
from mocapdb.signals.simulate import simulate
from mocapdb.synth.library import random_subject, write_library
from mocapdb.synth.swimmer import synthesize

from .conftest import BRUNNER, need_data, run_cli

REPO = Path(__file__).resolve().parents[1]

# A vendor's board axes, per sensor, as signed permutations: the file reads v = P r for a
# reading r in our sensor frame; the column map then gives axes = P^T (r = P^T v).
VENDOR_AXES = {
    "l_wrist": ["y", "-x", "z"],
    "r_wrist": ["-z", "y", "x"],
    "l_ankle": ["x", "-z", "y"],
    "r_ankle": ["-y", "-x", "-z"],
    "head": ["z", "x", "y"],
    "waist": ["x", "y", "z"],
}
_AX = {"x": 0, "y": 1, "z": 2}
EPOCH_MS = 1.765e12  # the vendor's clock: ms since 1970


def _perm(spec: list[str]) -> np.ndarray:
    m = np.zeros((3, 3))
    for row, a in enumerate(spec):
        m[row, _AX[a[-1]]] = -1.0 if a.startswith("-") else 1.0
    return m


def write_vendor_export(rec: Recording, folder: Path) -> Path:
    """One CSV per sensor, timestamps in ms on a shared clock (each file starting and
    ending a few samples apart), gyro in deg/s, accelerometer in g, the board's own axes;
    the TOML map that reads it back. Returns the map's path."""
    folder.mkdir(parents=True)
    lines = [
        'name = "vendor-test"',
        'time = { column = "SampleTimeFine", unit = "ms" }',
        'acc_unit = "g"',
        'gyro_unit = "deg/s"',
        "tolerance_s = 0.1",
    ]
    for k, s in enumerate(rec.sensors):
        acc, gyro = rec.sensor(s)
        p = _perm(VENDOR_AXES[s])
        keep = slice(k, rec.n_samples - (5 - k))  # starts k samples late, ends 5-k early
        cols = {"SampleTimeFine": EPOCH_MS + 1e3 * rec.t[keep]}
        for name, data, unit in (("Acc", acc, GRAVITY), ("Gyr", gyro, np.pi / 180)):
            v = data[keep] @ p.T / unit
            for i, ax in enumerate("XYZ"):
                cols[f"{name}_{ax}"] = v[:, i]
        header = ",".join(cols)
        rows = np.column_stack(list(cols.values()))
        np.savetxt(
            folder / f"2026-12-15_{s}_export.csv",
            rows,
            delimiter=",",
            header=header,
            comments="",
            fmt="%.17g",
        )
        back = ["xyz"[int(np.flatnonzero(p[:, j])[0])] for j in range(3)]  # rows of P^T
        signs = [p[int(np.flatnonzero(p[:, j])[0]), j] for j in range(3)]
        axes = [("-" if sg < 0 else "") + a for a, sg in zip(back, signs, strict=True)]
        q = rec.mount(s).tolist()
        lines += [
            "",
            f"[sensors.{s}]",
            f'file = "*_{s}_export.csv"',
            'acc = ["Acc_X", "Acc_Y", "Acc_Z"]',
            'gyro = ["Gyr_X", "Gyr_Y", "Gyr_Z"]',
            f"axes = {json.dumps(axes)}",
            f"mounting = {json.dumps(q)}",
        ]
    path = folder.parent / "vendor.toml"
    path.write_text("\n".join(lines) + "\n")
    return path


@pytest.fixture(scope="module")
def small_library(tmp_path_factory) -> Path:
    d = tmp_path_factory.mktemp("flib")
    for e in write_library(d / "ground", subjects=2, seconds=12, seed=3):
        ingest(d / "lib", [d / "ground" / e["bvh"]], e["condition"], e["subject"])
    return d / "lib"


@pytest.fixture(scope="module")
def swim() -> Recording:
    motion = synthesize(
        random_subject("crawl", seed=5), "underwater", seconds=12, seed=5, subject="S05"
    ).motion
    return simulate(motion, seed=5)


def test_a_vendor_export_one_file_per_sensor_reconstructs_as_the_native_recording(
    tmp_path: Path, small_library: Path, swim: Recording
):
    native = tmp_path / "native.parquet"
    write_recording(swim, native)
    cmap = write_vendor_export(swim, tmp_path / "export")
    vendor = read_recording(tmp_path / "export", format=cmap)
    assert vendor.sensors == swim.sensors and vendor.meta["warnings"] == []
    assert vendor.rate == pytest.approx(swim.rate, rel=1e-6)
    # the readings come back in our units and frame on the common span (to the ms clock's rounding)
    i0 = int(np.searchsorted(swim.t, swim.t[len(swim.sensors) - 1] - 1e-9))
    acc, gyro = swim.sensor("l_wrist")
    np.testing.assert_allclose(vendor.sensor("l_wrist")[1][:100], gyro[i0 : i0 + 100], atol=1e-3)
    np.testing.assert_allclose(vendor.sensor("l_wrist")[0][:100], acc[i0 : i0 + 100], atol=1e-3)
    lib = Library(small_library)
    a = lib.reconstruct(read_recording(native))
    b = lib.reconstruct(vendor)
    t_b = b.t + vendor.meta["clock_start_s"] - EPOCH_MS / 1e3  # on the native recording's time
    inner = (t_b > 1.0) & (t_b < a.t[-1] - 1.0)
    at_b = np.stack(
        [
            Slerp(a.t, Rotation.from_quat(a.rotations[:, k], scalar_first=True))(t_b[inner]).as_quat(
                scalar_first=True
            )
            for k in range(a.rotations.shape[1])
        ],
        axis=1,
    )
    err = np.degrees(quat_angle(at_b, b.rotations[inner]))
    assert err.mean() < 1.0, err.mean(axis=0)


def test_unstated_mounting_is_identity_with_a_warning(tmp_path: Path, swim: Recording):
    bare = Recording(swim.t, swim.sensors, swim.acc, swim.gyro, swim.rate, {"device": "x"})
    path = write_recording(bare, tmp_path / "bare.parquet")
    r = read_recording(path)
    assert [w for w in r.meta["warnings"] if "no mounting stated" in w]
    for s in r.sensors:
        np.testing.assert_array_equal(r.mount(s), [1.0, 0.0, 0.0, 0.0])
    # --mounting states it: no warning, the given rotations
    mounting = {s: swim.mount(s).tolist() for s in swim.sensors}
    (tmp_path / "m.json").write_text(json.dumps(mounting))
    r2 = read_recording(path, mounting=tmp_path / "m.json")
    assert r2.meta["warnings"] == []
    np.testing.assert_allclose(r2.mount("l_wrist"), swim.mount("l_wrist"))
    # the stated-in-file recording needs neither
    assert read_recording(write_recording(swim, tmp_path / "s.parquet")).meta["warnings"] == []


def test_the_cli_prints_the_mounting_warning_in_one_line(
    tmp_path: Path, small_library: Path, swim: Recording
):
    bare = Recording(swim.t, swim.sensors, swim.acc, swim.gyro, swim.rate, {})
    path = write_recording(bare, tmp_path / "bare.parquet")
    proc = run_cli("query", str(small_library), str(path), "--part", "l_arm", "--json")
    assert proc.returncode == 0, proc.stderr
    warn = [line for line in proc.stderr.splitlines() if "no mounting stated" in line]
    assert len(warn) == 1 and str(path) in warn[0]


def test_the_brunner_map_is_a_shipped_toml_file():
    cmap = FORMATS["brunner2019"]
    assert cmap.time == "timestamp" and cmap.time_unit == "ns" and cmap.label == "label"
    left, right = cmap.for_wrist("left"), cmap.for_wrist("right")
    assert list(left.sensors) == ["l_wrist"] and list(right.sensors) == ["r_wrist"]
    assert left.sensors["l_wrist"].axes == ((0, 0, 1), (0, 1, 0), (-1, 0, 0))
    assert right.sensors["r_wrist"].axes == ((0, 0, 1), (0, -1, 0), (1, 0, 0))


def test_a_brunner_file_reads_the_same_through_a_copy_of_its_toml(tmp_path: Path):
    f = sorted(need_data(BRUNNER).glob("*/*.csv"))[0]
    copy = tmp_path / "copy.toml"
    copy.write_text((REPO / "mocapdb" / "io" / "formats" / "brunner2019.toml").read_text())
    a = read_recording(f, format="brunner2019", wrist="right")
    b = read_recording(f, format=copy, wrist="right")
    np.testing.assert_array_equal(a.gyro, b.gyro)
    assert a.meta["wrist"] == "right" and a.meta["warnings"] == []


_HEAD = 'name = "x"\ntime = "t"\n'
_WRIST = '[sensors.l_wrist]\nacc=["a","b","c"]\ngyro=["d","e","f"]\n'
BAD_MAPS = [
    ('name = "x"\n', "time"),
    (_HEAD, "at least one"),
    (_HEAD + _WRIST.replace("l_wrist", "l_elbow"), "unknown sensors"),
    (_HEAD + _WRIST.replace('"a","b","c"', '"a","b"'), "three column names"),
    (_HEAD + _WRIST + 'axes=["x","x","z"]\n', "not three of x, y, z"),
    (_HEAD + _WRIST + 'axes=["-x","y","z"]\n', "mirror"),
    ('name = "x"\ntime = { column = "t", unit = "min" }\n' + _WRIST, "time unit"),
    (_HEAD + _WRIST + "mounting=[1,1,0,0]\n", "unit quaternion"),
    (_HEAD + 'gyro_units = "dps"\n' + _WRIST, "unknown keys"),
    ("name = [", "not a valid TOML"),
]


@pytest.mark.parametrize(("text", "problem"), BAD_MAPS)
def test_bad_column_maps_are_named(tmp_path: Path, text: str, problem: str):
    path = tmp_path / "bad.toml"
    path.write_text(text)
    with pytest.raises(InputError, match=problem) as info:
        ColumnMap.from_toml(path)
    assert str(path) in str(info.value)


def _two_files(folder: Path, shift_s: float) -> Path:
    folder.mkdir()
    t = np.arange(200) / 100.0
    for k, s in enumerate(("l_wrist", "r_wrist")):
        tt = t + (shift_s if k else 0.0)
        rows = np.column_stack([tt, np.zeros((200, 2)), np.full(200, GRAVITY), np.zeros((200, 3))])
        np.savetxt(folder / f"{s}.csv", rows, delimiter=",", header="t,ax,ay,az,gx,gy,gz", comments="")
    cmap = folder.parent / "two.toml"
    cmap.write_text(
        'name = "two"\ntime = "t"\ntolerance_s = 0.5\n'
        + "".join(
            f'[sensors.{s}]\nfile = "{s}.csv"\nacc = ["ax","ay","az"]\ngyro = ["gx","gy","gz"]\n'
            for s in ("l_wrist", "r_wrist")
        )
    )
    return cmap


def test_files_that_do_not_overlap_or_disagree_beyond_the_tolerance_are_refused(tmp_path: Path):
    cmap = _two_files(tmp_path / "far", 5.0)
    with pytest.raises(InputError, match="do not overlap"):
        read_recording(tmp_path / "far", format=cmap)
    cmap = _two_files(tmp_path / "off", 1.0)
    with pytest.raises(InputError, match=r"r_wrist.csv starts 1.000 s after l_wrist.csv.*tolerance_s 0.5"):
        read_recording(tmp_path / "off", format=cmap)
    cmap = _two_files(tmp_path / "near", 0.2)
    r = read_recording(tmp_path / "near", format=cmap)
    assert r.t[-1] == pytest.approx(1.99 - 0.2) and r.meta["files"] == {
        "l_wrist": "l_wrist.csv",
        "r_wrist": "r_wrist.csv",
    }
    (tmp_path / "near" / "r_wrist.csv").rename(tmp_path / "near" / "other.csv")
    with pytest.raises(InputError, match=r"no file matches 'r_wrist\.csv'"):
        read_recording(tmp_path / "near", format=cmap)


def _still_recording(
    mount: dict[str, np.ndarray], pose: str, seconds: float = 2.0, seed: int = 0
) -> Recording:
    """A recording of a held ``pose``: each sensor reads gravity through its ``mount``."""
    from mocapdb.core.body import SENSORS
    from mocapdb.core.rotations import quat_apply
    from mocapdb.io.calibration import POSES

    rng = np.random.default_rng(seed)
    rate = 100.0
    n = int(seconds * rate)
    sensors = tuple(mount)
    up = [GRAVITY * np.asarray(POSES[pose].get(SENSORS[s].bone, (1.0, 0, 0))) for s in sensors]
    acc = np.stack(
        [np.tile(quat_apply(mount[s], u), (n, 1)) for s, u in zip(sensors, up, strict=True)], axis=1
    )
    acc = acc + rng.normal(scale=0.02, size=(n, len(sensors), 3))
    gyro = rng.normal(scale=0.01, size=(n, len(sensors), 3))
    return Recording(np.arange(n) / rate, sensors, acc, gyro, rate, {})


@pytest.mark.parametrize("pose", ["still", "tpose"])
def test_calibration_recovers_the_two_axes_gravity_shows(pose: str):
    from scipy.spatial.transform import Rotation as Rot

    from mocapdb.core.body import SENSORS
    from mocapdb.core.rotations import quat_apply, quat_conj, quat_mul
    from mocapdb.io.calibration import POSES, calibrate_mounting

    true = {s: Rot.random(random_state=k).as_quat(scalar_first=True) for k, s in enumerate(SENSORS)}
    cal = calibrate_mounting(_still_recording(true, pose), pose=pose)
    for s, q_true in true.items():
        q = np.asarray(cal.mounting[s]["rotation"])
        up = np.asarray(POSES[pose].get(SENSORS[s].bone, (1.0, 0, 0)))
        # the estimate reads gravity where the true mount does: the up axis is exact ...
        np.testing.assert_allclose(quat_apply(q, up), quat_apply(q_true, up), atol=0.01)
        # ... and the difference is a turn about that axis only (what gravity cannot see)
        diff = quat_mul(quat_conj(q_true), q)
        np.testing.assert_allclose(quat_apply(diff, up), up, atol=0.01)
    assert any("two of three axes" in n for n in cal.notes)


def test_calibration_output_feeds_mounting_and_a_moving_start_is_refused(tmp_path: Path):
    from mocapdb.core.body import SENSORS

    true = {s: np.asarray(SENSORS[s].mount.rotation) for s in ("l_wrist", "waist")}
    rec = write_recording(_still_recording(true, "still"), tmp_path / "still.parquet")
    out = tmp_path / "mounting.json"
    args = ["calibrate", str(rec), "--pose", "still", "--prior", "default", "--out", str(out)]
    proc = run_cli(*args)
    assert proc.returncode == 0, proc.stderr
    r = read_recording(rec, mounting=out)
    assert r.meta["warnings"] == []
    for s, q in true.items():  # with the default prior and the default mounts, it comes back whole
        np.testing.assert_allclose(np.abs(r.mount(s) @ q), 1.0, atol=1e-4)
    n = 300
    moving = Recording(
        np.arange(n) / 100.0, ("l_wrist",), np.tile([0, GRAVITY, 0], (n, 1, 1)), np.ones((n, 1, 3)), 100.0, {}
    )
    bad = write_recording(moving, tmp_path / "moving.parquet")
    proc = run_cli("calibrate", str(bad))
    assert proc.returncode == 2 and "no still period" in proc.stderr and len(proc.stderr.splitlines()) == 1


def test_repeated_timestamps_of_a_coarse_clock_are_dropped_and_backwards_ones_refused(tmp_path: Path):
    cmap = _two_files(tmp_path / "d", 0.0)
    f = tmp_path / "d" / "l_wrist.csv"
    rows = np.loadtxt(f, delimiter=",", skiprows=1)
    rows[10, 0] = rows[9, 0]  # a clock that rounds: two samples at one instant
    np.savetxt(f, rows, delimiter=",", header="t,ax,ay,az,gx,gy,gz", comments="")
    r = read_recording(tmp_path / "d", format=cmap)
    assert any("l_wrist.csv: dropped 1 samples with repeated timestamps" in x for x in r.meta["repairs"])
    rows[10, 0] = rows[8, 0] - 0.001
    np.savetxt(f, rows, delimiter=",", header="t,ax,ay,az,gx,gy,gz", comments="")
    with pytest.raises(InputError, match="timestamps go backwards at data row 11") as info:
        read_recording(tmp_path / "d", format=cmap)
    assert "l_wrist.csv" in str(info.value)


def test_a_column_map_with_the_wrong_units_is_refused_with_the_likely_cause(tmp_path: Path, swim: Recording):
    cmap = write_vendor_export(swim, tmp_path / "export")
    cmap.write_text(cmap.read_text().replace('gyro_unit = "deg/s"', 'gyro_unit = "rad/s"'))
    with pytest.raises(InputError, match="looks like deg/s"):
        read_recording(tmp_path / "export", format=cmap)
    cmap.write_text(
        cmap.read_text()
        .replace('gyro_unit = "rad/s"', 'gyro_unit = "deg/s"')
        .replace('acc_unit = "g"', 'acc_unit = "m/s2"')
    )
    with pytest.raises(InputError, match="looks like g"):
        read_recording(tmp_path / "export", format=cmap)
