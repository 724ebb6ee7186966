"""Recordings: formats, every bad input we handle, repairs, calibration."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from mocapdb.core.errors import InputError
from mocapdb.core.skeleton import GRAVITY
from mocapdb.io.calibration import calibrate
from mocapdb.io.recording import Recording
from mocapdb.io.recording_files import read_recording, write_recording

from .conftest import BRUNNER, need_data


def rec(n: int = 400, rate: float = 100.0, sensors=("l_wrist", "waist"), seed: int = 0) -> Recording:
    rng = np.random.default_rng(seed)
    t = np.arange(n) / rate
    acc = np.tile([0.0, GRAVITY, 0.0], (n, len(sensors), 1)) + rng.normal(
        scale=0.01, size=(n, len(sensors), 3)
    )
    gyro = np.sin(2 * np.pi * 1.3 * t)[:, None, None] * np.ones((1, len(sensors), 3))
    return Recording(t, sensors, acc, gyro, rate, {"device": "test"})


def write_csv(path: Path, r: Recording, edit=None) -> Path:
    cols = r.columns()
    if edit:
        edit(cols)
    names = list(cols)
    n = len(next(iter(cols.values())))
    lines = [",".join(names)] + [",".join(repr(float(cols[c][i])) for c in names) for i in range(n)]
    path.write_text("\n".join(lines) + "\n")
    return path


def test_subset_of_sensors_round_trips(tmp_path: Path):
    r = rec(sensors=("r_ankle",))
    back = read_recording(write_recording(r, tmp_path / "a.parquet"))
    assert back.sensors == ("r_ankle",) and back.meta["repairs"] == []
    np.testing.assert_allclose(back.gyro, r.gyro)


def test_missing_columns_named(tmp_path: Path):
    path = write_csv(tmp_path / "m.csv", rec(), edit=lambda c: c.pop("waist.gy"))
    with pytest.raises(InputError, match=r"missing columns: waist.gy") as info:
        read_recording(path)
    assert str(path) in str(info.value)
    none = tmp_path / "n.csv"
    none.write_text("t,x\n0,1\n0.01,2\n")
    with pytest.raises(InputError, match="no sensor columns"):
        read_recording(none)


def test_backwards_timestamps_are_an_error(tmp_path: Path):
    def back(c):
        c["t"] = c["t"].copy()
        c["t"][50] = c["t"][10]

    with pytest.raises(InputError, match="timestamps go backwards at data row 51"):
        read_recording(write_csv(tmp_path / "b.csv", rec(), back))


def test_duplicated_timestamps_are_dropped_and_reported(tmp_path: Path):
    def dup(c):
        for k in c:
            c[k] = np.insert(c[k], 100, c[k][100])

    r = read_recording(write_csv(tmp_path / "d.csv", rec(), dup))
    assert r.n_samples == 400
    assert "dropped 1 samples with duplicated timestamps" in r.meta["repairs"]


def test_short_nan_runs_are_interpolated_long_ones_rejected(tmp_path: Path):
    def short(c):
        c["l_wrist.gx"] = c["l_wrist.gx"].copy()
        c["l_wrist.gx"][200:203] = np.nan

    r = read_recording(write_csv(tmp_path / "s.csv", rec(), short))
    assert any("interpolated 3 samples with NaN" in x for x in r.meta["repairs"])
    assert np.all(np.isfinite(r.gyro))
    expected = np.sin(2 * np.pi * 1.3 * np.arange(200, 203) / 100.0)
    np.testing.assert_allclose(r.gyro[200:203, 0, 0], expected, atol=0.01)

    def long(c):
        c["waist.ax"] = c["waist.ax"].copy()
        c["waist.ax"][100:150] = np.nan

    with pytest.raises(InputError, match=r"50 consecutive samples with NaN from t=1\.000 s"):
        read_recording(write_csv(tmp_path / "l.csv", rec(), long))


def test_gaps_are_resampled_and_reported(tmp_path: Path):
    def gap(c):
        keep = np.ones(400, dtype=bool)
        keep[120:140] = False
        for k in c:
            c[k] = c[k][keep]

    r = read_recording(write_csv(tmp_path / "g.csv", rec(), gap))
    assert r.n_samples == 400
    np.testing.assert_allclose(np.diff(r.t), 0.01, atol=1e-9)
    assert any("resampled across 1 gaps" in x and "0.210 s" in x for x in r.meta["repairs"])


def test_rate_contradicting_the_metadata_is_an_error(tmp_path: Path):
    path = write_recording(rec(), tmp_path / "r.csv")
    sidecar = path.with_name(path.name + ".json")
    meta = json.loads(sidecar.read_text())
    meta["rate"] = 333.0
    sidecar.write_text(json.dumps(meta))
    with pytest.raises(InputError, match="rate in the metadata is 333 Hz but the timestamps say 100 Hz"):
        read_recording(path)


def test_unreadable_and_unknown_format(tmp_path: Path):
    junk = tmp_path / "j.parquet"
    junk.write_bytes(b"not parquet")
    with pytest.raises(InputError, match="cannot read recording"):
        read_recording(junk)
    with pytest.raises(InputError, match="unknown format 'vendorx'"):
        read_recording(write_recording(rec(), tmp_path / "x.csv"), format="vendorx")
    with pytest.raises(InputError, match="not found"):
        read_recording(tmp_path / "absent.csv")


def test_saturated_spans_are_reported(tmp_path: Path):
    r = rec()
    gyro = np.clip(r.gyro * 3, -2.0, 2.0)
    sat = Recording(r.t, r.sensors, r.acc, gyro, r.rate, {})
    back = read_recording(write_recording(sat, tmp_path / "s.parquet"))
    assert any("l_wrist: gyro saturated" in x for x in back.meta["repairs"])


def test_calibration_from_a_still_period():
    r = rec()
    n = r.n_samples
    gyro = np.array(r.gyro)
    gyro[:80] = [0.02, -0.01, 0.005]  # still, with a bias
    acc = np.array(r.acc)
    acc[:80, 1] = [0.3, 9.7, 0.5]  # a tilted mounting at the neutral pose
    cal = calibrate(Recording(r.t, r.sensors, acc, gyro, r.rate, {}))
    assert cal.still is not None and cal.still[0] == 0.0
    np.testing.assert_allclose(cal.g["waist"], [0.3, 9.7, 0.5], atol=0.01)
    np.testing.assert_allclose(cal.gyro_bias["l_wrist"], [0.02, -0.01, 0.005], atol=1e-9)
    moving = calibrate(r)
    assert moving.still is None and "nominal neutral pose" in moving.notes[0]
    assert moving.g["waist"] == (0.0, GRAVITY, 0.0) and n == 400


def test_brunner_files_read_with_the_one_wrist_map():
    files = sorted(need_data(BRUNNER).glob("*/*.csv"))
    assert len(files) == 34
    r = read_recording(files[0], format="brunner2019", wrist="right")
    assert r.sensors == ("r_wrist",)
    assert r.rate == pytest.approx(30.0, rel=0.01)
    assert r.labels is not None and set(np.unique(r.labels)) <= {0, 1, 2, 3, 4, 5}
    # the watch's accelerometer includes gravity: while the wrist is still it reads about g
    still = np.linalg.norm(r.gyro[:, 0], axis=-1) < 0.3
    assert still.sum() > 10
    assert np.median(np.linalg.norm(r.acc[still, 0], axis=-1)) == pytest.approx(GRAVITY, rel=0.05)
