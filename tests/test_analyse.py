"""Libraries of labelled recordings: sensor-only clips, laps, turns and styles of a swim."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from mocapdb.analysis.analyse import analyse, label_laps, score_laps
from mocapdb.analysis.studies import recorded_study
from mocapdb.core.skeleton import GRAVITY
from mocapdb.ingestion import ingest
from mocapdb.io.recording_files import read_recording
from mocapdb.library.store import Store
from mocapdb.library.verify import verify_tables
from mocapdb.query import Library
from mocapdb.signals.laps import detect_laps
from mocapdb.signals.simulate import simulate
from mocapdb.synth.library import random_subject
from mocapdb.synth.swimmer import synthesize

from .conftest import BRUNNER, need_data, run_cli

REPO = Path(__file__).resolve().parents[1]
CODES = {"rest": 0, "crawl": 1, "breaststroke": 2, "backstroke": 3, "butterfly": 4, "turn": 5}
RATE = 100.0
MAP = """name = "session"
time = { column = "t", unit = "s" }
label = "label"
[labels]
0 = "rest"
1 = "crawl"
2 = "breaststroke"
3 = "backstroke"
4 = "butterfly"
5 = "turn"
[sensors.l_wrist]
acc = ["ax", "ay", "az"]
gyro = ["gx", "gy", "gz"]
mounting = [1.0, 0.0, 0.0, 0.0]
"""


def _swim(style: str, seconds: float, seed: int, wrist: str = "l_wrist") -> tuple[np.ndarray, np.ndarray]:
    """(acc, gyro) of one wrist swimming ``style``, identity-mounted (bone axes), RATE Hz."""
    from mocapdb.core.body import SENSORS, Mount

    m = synthesize(random_subject(style, seed=seed), "underwater", seconds=seconds, seed=seed).motion
    mount = {wrist: Mount(SENSORS[wrist].mount.bone, SENSORS[wrist].mount.along, (1.0, 0, 0, 0))}
    rec = simulate(m, "waa006", sensors=(wrist,), mounts=mount, rate=RATE, seed=seed)
    return rec.acc[:, 0], rec.gyro[:, 0]


def _still(seconds: float, rng) -> tuple[np.ndarray, np.ndarray]:
    n = int(seconds * RATE)
    acc = np.tile([0.0, GRAVITY, 0.0], (n, 1)) + rng.normal(scale=0.05, size=(n, 3))
    return acc, rng.normal(scale=0.05, size=(n, 3))


def session(path: Path, plan: list[tuple[str, float]], seed: int, wrist: str = "l_wrist") -> Path:
    """A labelled CSV of one wrist following ``plan`` (meaning, seconds): swims, turns, rests."""
    rng = np.random.default_rng(seed)
    accs, gyros, labels = [], [], []
    for k, (what, seconds) in enumerate(plan):
        acc, gyro = (
            _swim(what, seconds, seed * 10 + k, wrist)
            if what in CODES and CODES[what] in (1, 2, 3, 4)
            else _still(seconds, rng)
        )
        accs.append(acc)
        gyros.append(gyro)
        labels.append(np.full(len(acc), CODES[what]))
    acc, gyro, label = np.concatenate(accs), np.concatenate(gyros), np.concatenate(labels)
    t = np.arange(len(acc)) / RATE
    rows = np.column_stack([t, acc, gyro, label])
    np.savetxt(path, rows, delimiter=",", header="t,ax,ay,az,gx,gy,gz,label", comments="", fmt="%.8g")
    return path


PLAN = [
    ("rest", 6),
    ("crawl", 22),
    ("turn", 3),
    ("crawl", 22),
    ("rest", 15),
    ("breaststroke", 22),
    ("rest", 5),
]


@pytest.fixture(scope="module")
def labelled(tmp_path_factory) -> dict:
    d = tmp_path_factory.mktemp("labelled")
    (d / "session.toml").write_text(MAP)
    lib = d / "lib"
    for sw in (1, 2):
        plan = [
            ("rest", 4),
            ("crawl", 25),
            ("turn", 3),
            ("breaststroke", 25),
            ("rest", 4),
            ("backstroke", 25),
        ]
        f = session(d / f"swimmer{sw}.csv", plan, seed=100 + sw)
        r = ingest(lib, [f], None, f"swimmer{sw}", format=d / "session.toml")
        assert r.added and not r.rejected, r.rejected
    test = session(d / "held_out.csv", PLAN, seed=7)
    return {"dir": d, "lib": lib, "map": d / "session.toml", "test": test}


def test_labelled_recordings_become_sensor_only_clips(labelled):
    store = Store.open(labelled["lib"])
    clips = store.table("clips").to_pylist()
    assert {c["condition"] for c in clips} == {"recorded"} and {c["frames"] for c in clips} == {0}
    assert len(store.table("frames")) == 0
    segs = store.table("segments", columns=["stroke", "condition"]).to_pylist()
    assert {s["stroke"] for s in segs} == {"crawl", "breaststroke", "backstroke"}
    assert verify_tables(store) == []
    # they never drive a pose: a swim reconstructed against this library has no ground to copy
    from mocapdb.core.errors import InputError
    from mocapdb.query import ReconstructOptions

    with pytest.raises(InputError, match="unknown condition 'recorded'"):
        ReconstructOptions(policy={"l_arm": "recorded"})


def test_laps_turns_and_styles_of_a_known_session(labelled):
    rec = read_recording(labelled["test"], format=labelled["map"])
    laps, turns, bouts = detect_laps(rec)
    truth = label_laps(rec)
    assert [s for *_, s in truth] == ["crawl", "crawl", "breaststroke"]
    assert len(laps) == 3 and len(turns) == 1 and [len(b) for b in bouts] == [2, 1]
    for (a, b), (ta, tb, _) in zip(laps, truth, strict=True):  # within a second of the labels
        assert abs(a - ta) < 1.5 and abs(b - tb) < 1.5
    out = analyse(Library(labelled["lib"]), rec, pool_length=25.0)
    assert [lap["style"] for lap in out["laps"]] == ["crawl", "crawl", "breaststroke"]
    assert score_laps(out["laps"], truth) == [
        ("crawl", "crawl"),
        ("crawl", "crawl"),
        ("breaststroke", "breaststroke"),
    ]
    for lap in out["laps"]:
        assert lap["vote_share"] > 0.6 and lap["strokes"] > 0
        assert lap["distance_per_stroke_m"] == pytest.approx(25.0 / lap["strokes"], abs=1e-3)
    assert out["rests_s"] == pytest.approx(6 + 15 + 5, abs=3.0)


def test_a_recording_of_rests_only_has_no_laps_and_is_no_library_clip(labelled, tmp_path: Path):
    f = session(tmp_path / "rest.csv", [("rest", 30)], seed=3)
    rec = read_recording(f, format=labelled["map"])
    out = analyse(Library(labelled["lib"]), rec)
    assert out["laps"] == [] and out["turns"] == [] and out["bouts"] == []
    r = ingest(tmp_path / "lib", [f], None, "S1", format=labelled["map"])
    assert r.version is None and "no labelled strokes" in r.rejected[0][1]


def test_bad_label_columns_are_refused_with_the_file_named(labelled, tmp_path: Path):
    f = session(tmp_path / "s.csv", [("crawl", 12)], seed=4)
    no_labels = tmp_path / "nolabels.toml"
    no_labels.write_text(MAP.split("[labels]")[0] + "[sensors.l_wrist]" + MAP.split("[sensors.l_wrist]")[1])
    cases = [
        (["--format", str(no_labels)], "no [labels] table"),
        (["--format", str(labelled["map"]), "--labels", "style"], "no label column 'style' in the file"),
    ]
    text = f.read_text().replace(",1\n", ",9\n", 3)  # three samples of a label the map does not know
    (tmp_path / "odd.csv").write_text(text)
    for extra, says in cases:
        proc = run_cli("ingest", str(tmp_path / "lib"), str(f), "--subject", "S1", *extra)
        assert proc.returncode == 2 and says in proc.stderr and str(f) in proc.stderr, proc.stderr
        assert len(proc.stderr.splitlines()) == 1
    proc = run_cli(
        "ingest",
        str(tmp_path / "lib"),
        str(tmp_path / "odd.csv"),
        "--subject",
        "S1",
        "--format",
        str(labelled["map"]),
    )
    assert proc.returncode == 2 and "label values 9 are not in the column map's [labels]" in proc.stderr
    assert not (tmp_path / "lib").exists()


def test_analyse_cli_gives_the_json_shape(labelled):
    proc = run_cli(
        "analyse",
        str(labelled["lib"]),
        str(labelled["test"]),
        "--format",
        str(labelled["map"]),
        "--pool-length",
        "25",
        "--json",
    )
    assert proc.returncode == 0, proc.stderr
    out = json.loads(proc.stdout)
    assert set(out) >= {"laps", "turns", "bouts"}
    assert {"t0", "t1", "style", "strokes", "stroke_rate_spm", "evidence", "vote_share"} <= set(
        out["laps"][0]
    )


def test_a_library_without_labelled_recordings_cannot_tell_styles(tmp_path: Path, labelled):
    from mocapdb.core.errors import InputError
    from mocapdb.synth.library import write_library

    for e in write_library(tmp_path / "g", subjects=1, conditions=("standing",), seconds=8, seed=1):
        ingest(tmp_path / "lib", [tmp_path / "g" / e["bvh"]], e["condition"], e["subject"])
    rec = read_recording(labelled["test"], format=labelled["map"])
    with pytest.raises(InputError, match="no sensor-only clips"):
        analyse(Library(tmp_path / "lib"), rec)


@pytest.mark.timeout(900)  # five folds of trees, each calibrated on four swimmers
def test_leave_one_swimmer_out_on_the_real_watch_data():
    res = recorded_study(need_data(BRUNNER))
    assert res["swimmers"] == ["swimmer11", "swimmer2", "swimmer4", "swimmer6", "swimmer7"]
    assert res["laps"] > 70
    # the target: 95 % of laps (98.8 % measured, README); every style well recalled
    assert res["per_lap_accuracy"] >= 0.95
    assert min(res["recall"].values()) >= 0.9
    assert res["lap_count_within_one"] >= 0.95
    # the wrist check's threshold chosen in each fold on its library's swimmers
    assert res["wrist_thresholds"] and all(0.5 <= t <= 0.95 for t in res["wrist_thresholds"])
    # one watch: one wrist checked (none in a recording without strokes: swimmer7 has one)
    checked = [[w for w in c["wrist_check"] if w[0] is not None] for c in res["lap_count"]]
    assert max(map(len, checked)) == 1 and sum(map(len, checked)) >= len(checked) - 1
    assert all(0 <= share <= 1 and 0.5 <= t <= 0.95 for c in checked for share, t in c)
    sizes = res["library_size_accuracy"]
    assert sizes["4"] >= sizes["1"]  # more swimmers in the library: no worse
    # each fold's model calibrated on its own training swimmers: every lap has a probability
    assert sum(b["laps"] for b in res["reliability"]) == res["laps"]
    u = res["unsure"]
    assert u["threshold"] == "each fold's own" and 0 <= u["fold_thresholds"][0] <= u["fold_thresholds"][1] < 1
    # four training swimmers: the out-of-fold trees (three swimmers) are weaker than the
    # fold's model, so the calibration is careful (78 % answered, all right, measured)
    assert u["answered_share"] >= 0.7 and u["answered_accuracy"] >= res["per_lap_accuracy"]


def test_the_skeleton_mirror_relates_the_two_wrists_of_a_symmetric_crawl():
    """MIRROR_ACC / MIRROR_GYRO are what a right wrist reads of a left wrist's motion
    mirrored: the synthetic crawl's arms are each other's mirror image half a cycle apart."""
    from mocapdb.core.body import MIRROR_ACC, MIRROR_GYRO

    m = synthesize(random_subject("crawl", seed=3), "underwater", seconds=20, seed=3).motion
    rec = simulate(m, "waa006", seed=0)
    for read, mirror in ((rec.bone_gyro, MIRROR_GYRO), (rec.bone_acc, MIRROR_ACC)):
        left, right = read("l_wrist")[500:-500], read("r_wrist")
        err = {}
        for signs in np.array(np.meshgrid(*[[1, -1]] * 3)).T.reshape(-1, 3):
            shifted = (right[500 + k : len(right) - 500 + k] for k in range(0, 400, 2))
            err[tuple(signs)] = min(np.mean((left * signs - r) ** 2) for r in shifted)
        best = min(err, key=err.get)
        assert best == tuple(mirror)
        assert err[best] < 0.25 * sorted(err.values())[1]  # and by far: no other sign pattern comes close


SIDED_MAP = MAP.replace("[sensors.l_wrist]", "[sensors.wrist]") + (
    'axes = { left = ["x", "y", "z"], right = ["x", "y", "z"] }\n'
)


def test_a_watch_on_the_other_wrist_is_told_and_read_so(labelled, tmp_path: Path):
    """The library holds left wrists; a session swum with the watch on the right wrist but
    read as the left: ``auto`` sees its strokes look like the right's and reads them so."""
    sided = tmp_path / "sided.toml"
    sided.write_text(SIDED_MAP)
    f = session(tmp_path / "right.csv", PLAN, seed=7, wrist="r_wrist")
    rec = read_recording(f, format=sided, wrist="left")
    truth = ["crawl", "crawl", "breaststroke"]
    out = analyse(Library(labelled["lib"]), rec)
    w = out["wrists"]["l_arm"]
    assert w["read_as"] == "left" and w["looks_like"] == "right" and w["styles_from"] == "right"
    assert w["other_wrist_share"] > w["other_wrist_threshold"] >= 0.5  # chosen on the two swimmers
    assert w["other_wrist_share"] > 0.8
    assert [lap["style"] for lap in out["laps"]] == truth
    proc = run_cli("analyse", labelled["lib"], f, "--format", sided, "--wrist", "left")
    assert proc.returncode == 0, proc.stderr
    above = (
        f"look like the right wrist's (read so above {100 * w['other_wrist_threshold']:.0f}%): styles read so"
    )
    assert above in proc.stdout
    as_read = analyse(Library(labelled["lib"]), rec, side="as-read")
    assert as_read["wrists"]["l_arm"]["styles_from"] == "left"
    # told correctly, it needs no turning
    told = analyse(Library(labelled["lib"]), read_recording(f, format=sided, wrist="right"))
    w = told["wrists"]["r_arm"]
    assert w["looks_like"] == "right" and w["other_wrist_share"] < 0.2
    assert [lap["style"] for lap in told["laps"]] == truth
    with pytest.raises(Exception, match="side must be one of auto, as-read"):
        analyse(Library(labelled["lib"]), rec, side="left")


@pytest.mark.timeout(900)  # three labelled ingests, each fitting and calibrating the model
def test_a_real_watch_read_as_the_other_wrist_is_told_and_keeps_its_styles(tmp_path: Path):
    """Real strokes of a held-out swimmer as a watch on the other wrist would read them
    through the same map (the mirror image, then the map's other side): each recording is
    seen as the other wrist's and its labelled laps keep their styles."""
    import dataclasses

    from mocapdb.analysis.style import StyleModel
    from mocapdb.core.body import MIRROR_ACC, MIRROR_GYRO

    data = need_data(BRUNNER)
    for sw in ("swimmer2", "swimmer6", "swimmer7"):
        ingest(tmp_path / "lib", sorted((data / sw).glob("*.csv")), None, sw, format="brunner2019")
    lib = Library(tmp_path / "lib")
    model = StyleModel.fit(lib)
    right = total = 0
    for f in sorted((data / "swimmer4").glob("*.csv"))[:4]:
        rec = read_recording(f, format="brunner2019")
        d = np.asarray(rec.meta["other_wrist_axes"])
        other = dataclasses.replace(
            rec,
            acc=rec.acc @ (d.T @ np.diag(MIRROR_ACC)).T,
            gyro=rec.gyro @ (d.T @ np.diag(MIRROR_GYRO)).T,
        )
        for r, side in ((rec, "left"), (other, "right")):
            out = analyse(lib, r, model=model)
            assert out["wrists"]["l_arm"]["looks_like"] == side, f.name
            pairs = score_laps(out["laps"], label_laps(rec))
            right += sum(t == found for t, found in pairs)
            total += len(pairs)
    assert right >= 0.9 * total


def test_the_study_picture(tmp_path: Path):
    import matplotlib.image as mpimg

    from mocapdb.viz.figures import recorded_study_figure

    res = {
        "per_lap_accuracy": 0.5,
        "confusion": {
            "rows_truth": ["crawl", "butterfly"],
            "columns_found": ["crawl", "butterfly", "missed"],
            "matrix": [[3, 0, 0], [2, 1, 0]],
        },
        "library_size_accuracy": {"1": 0.4, "2": 0.5},
    }
    assert mpimg.imread(recorded_study_figure(res, tmp_path / "s.png")).shape[1] > 600


def test_augment_and_reconstruct_leave_sensor_only_clips_alone(labelled, tmp_path: Path):
    import shutil

    from mocapdb.analysis.augment import augment_library
    from mocapdb.core.errors import InputError

    lib = tmp_path / "lib"
    shutil.copytree(labelled["lib"], lib)
    before = Store.open(lib).latest().version
    with pytest.raises(InputError, match="no real clips to augment"):
        augment_library(lib, copies=1)
    assert Store.open(lib).latest().version == before
    rec = read_recording(labelled["test"], format=labelled["map"])
    with pytest.raises(
        InputError, match=r"no l_arm segments from standing; it has \[\('l_arm', 'recorded'\)\]"
    ):
        Library(lib).reconstruct(rec)  # a pose needs ground clips: the labelled strokes never give one


def test_labelled_strokes_keep_their_accelerometer_and_old_libraries_do_without(labelled, tmp_path: Path):
    from mocapdb.analysis.style import StyleModel

    segs = Store.open(labelled["lib"]).table("segments", columns=["gyro", "acc"])
    gyro, acc = (segs.column(c).combine_chunks().value_lengths().to_numpy() for c in ("gyro", "acc"))
    assert (acc == gyro).all() and (acc > 0).all()
    rec = read_recording(labelled["test"], format=labelled["map"])
    assert analyse(Library(labelled["lib"]), rec)["library"]["style_features"]["uses_acc"]
    Store.create(tmp_path / "old", format=1)  # a library made before the accelerometer was kept
    f = session(tmp_path / "s.csv", [("crawl", 25), ("rest", 4), ("breaststroke", 25)], seed=11)
    ingest(tmp_path / "old", [f], None, "S1", format=labelled["map"])
    model = StyleModel.fit(Library(tmp_path / "old"))
    assert not model.uses_acc
    styles = [lap["style"] for lap in analyse(Library(tmp_path / "old"), rec, model=model)["laps"]]
    assert styles == ["crawl", "crawl", "breaststroke"]


def test_a_lap_seen_by_both_wrists_counts_each_cycle_once():
    from mocapdb.analysis.analyse import _lap_entry

    both = [
        (p, 2.0 * k + (0.5 if p == "r_arm" else 0.0), 2.0, "crawl", {"crawl": 0.9, "butterfly": 0.1}, 0.0)
        for p in ("l_arm", "r_arm")
        for k in range(10)
    ]
    lap = _lap_entry(0.0, 21.0, both, pool_length=25.0)
    assert lap["cycles"] == 10 and lap["strokes"] == 20  # two strokes a crawl cycle, not four
    assert lap["cycle_rate_cpm"] == 30.0 and lap["stroke_rate_spm"] == 60.0
    assert lap["distance_per_stroke_m"] == 1.25 and lap["style"] == "crawl" and lap["vote_share"] == 1.0
    assert lap["style_probability"] == 0.9 and [c["style"] for c in lap["candidates"]] == [
        "crawl",
        "butterfly",
    ]


def test_a_re_ingested_recording_is_not_said_to_change_its_labelled_strokes(labelled, tmp_path: Path):
    import shutil

    lib = tmp_path / "lib"
    shutil.copytree(labelled["lib"], lib)
    r = ingest(lib, [labelled["dir"] / "swimmer1.csv"], None, "swimmer1", format=labelled["map"])
    assert r.skipped and r.warnings == []
    r = ingest(lib, [labelled["dir"] / "swimmer1.csv"], None, "other", format=labelled["map"])
    assert any("subject other (stored: swimmer1)" in w for w in r.warnings)
    assert not any("stroke" in w for w in r.warnings)


def test_stroke_features_of_known_signals():
    """A 1.5 Hz sine on the gyro's x over a 2 s stroke at 30 Hz: its spectrum peaks in the
    bin of 1.5 Hz, its mean is ~0 and its percentiles are the sine's; x and a copy of it on
    the accelerometer's x correlate 1. Many strokes of mixed lengths give the same rows as
    one at a time."""
    from mocapdb.analysis.style import STYLE_FEATURES, stroke_features, strokes_features

    t = np.arange(60) / 30.0
    g = np.zeros((60, 3))
    g[:, 0] = np.sin(2 * np.pi * 1.5 * t)
    g[:, 1] = 0.3 * np.cos(2 * np.pi * 0.5 * t)
    a = np.column_stack([g[:, 0], np.full(60, 9.81), 0.1 * t])
    f = stroke_features(g, a, 2.0)
    spec = STYLE_FEATURES["spectrum"]
    nbins = spec["bins"][1] - spec["bins"][0] + 1
    assert f[0] == 2.0
    mean, std, pct = f[1:4], f[4:7], f[7:16].reshape(3, 3)
    assert abs(mean[0]) < 0.05 and std[0] == pytest.approx(np.sqrt(0.5), rel=0.05)
    assert pct[0, 0] == pytest.approx(-pct[2, 0], abs=0.05)  # 10th and 90th percentiles of a sine
    spectrum = f[16 : 16 + 3 * nbins].reshape(nbins, 3)
    peak_hz = (np.argmax(spectrum[:, 0]) + spec["bins"][0]) * STYLE_FEATURES["rate_hz"] / spec["n"]
    assert abs(peak_hz - 1.5) < STYLE_FEATURES["rate_hz"] / spec["n"]
    assert spectrum[:, 0].sum() == pytest.approx(1.0)
    corr = f[-15:]  # gyro x, y, z, acc x, y, z pairwise: (gx, ax) is the 3rd
    assert corr[2] == pytest.approx(1.0)
    assert corr[1] == 0.0  # gz is flat: no correlation, not NaN
    rng = np.random.default_rng(0)
    strokes = [(rng.normal(size=(n, 3)), rng.normal(size=(n, 3)), n / 30.0) for n in (20, 45, 45, 61)]
    many = strokes_features(*zip(*strokes, strict=True))
    one = np.stack([stroke_features(*s) for s in strokes])
    np.testing.assert_array_equal(many, one)
    per_channel = 5 + nbins  # mean, std, three percentiles, the spectrum
    assert len(f) == 1 + 8 * per_channel + 15  # gyro x, y, z, |w|, acc x, y, z, |a|; correlations
    assert strokes_features([g], [None], [2.0]).shape[1] == 1 + 4 * per_channel  # gyro alone


def test_turns_that_keep_moving_still_end_laps():
    """A turn is a pause relative to the swimming (under 60 % of its median activity), not
    an absolute stillness: three 20-s laps joined by 4-s turns in which the wrist still
    turns at 1.6 rad/s (above the 1 rad/s floor, well under 60 % of the swimming's ~4 rad/s)
    are three laps and two turns (a floor taken as the smaller of the two would merge them)."""
    laps, turns, bouts = detect_laps(_three_laps_turning_at(1.6))
    assert len(laps) == 3 and len(turns) == 2 and bouts == [[0, 1, 2]]
    np.testing.assert_allclose([a for a, _ in laps], [0.0, 24.0, 48.0], atol=1.0)


def _three_laps_turning_at(turn_speed: float):
    """Three 20-s laps of a wrist at 4 ± 3 rad/s joined by 4-s turns at ``turn_speed``."""
    from mocapdb.io.recording import Recording

    rate = 30.0
    t = np.arange(int(68 * rate)) / rate
    turning = ((t >= 20) & (t < 24)) | ((t >= 44) & (t < 48))
    speed = np.where(turning, turn_speed, 4.0 + 3.0 * np.sin(2 * np.pi * t / 1.5))
    gyro = np.stack([speed, np.zeros_like(t), np.zeros_like(t)], axis=1)[:, None, :]
    acc = np.tile([0.0, GRAVITY, 0.0], (t.size, 1))[:, None, :]
    return Recording(t, ("l_wrist",), acc, gyro, rate)


def test_lap_thresholds_are_the_detectors_and_its_grid_counts_them():
    from mocapdb.signals import laps as L

    rec = _three_laps_turning_at(1.6)
    assert len(L.detect_laps(rec)[0]) == 3  # turns below 60 % of the ~4 rad/s swimming
    # a pause share of 0.3 (1.2 rad/s) takes the turns at 1.6 rad/s for swimming: one lap
    assert len(L.detect_laps(rec, L.LapThresholds(turn_share=0.3))[0]) == 1
    errors = L.lap_count_errors([rec], [3])
    for j, th in enumerate(L.THRESHOLD_GRID):
        assert errors[0, j] == len(L.detect_laps(rec, th)[0]) - 3
    assert {0, -2} <= set(errors[0].tolist())  # the grid holds both readings of the turns


def test_lap_thresholds_are_chosen_within_one_then_exact_then_the_defaults():
    from mocapdb.signals import laps as L

    grid = (L.LapThresholds(1.0, 0.3, 0.3), L.DEFAULT_THRESHOLDS, L.LapThresholds(0.5, 0.4, 0.6))
    # the first: all within one, none exact; the others: two within one, both exact
    errors = np.array([[1, 0, 0], [1, 0, 0], [-1, 3, 3]])
    assert L.choose_thresholds(errors, grid) == grid[0]
    errors[2] = [-1, 1, 1]  # now all within one for all three: the exact ones win, the default first
    assert L.choose_thresholds(errors, grid) == L.DEFAULT_THRESHOLDS
    errors[:, 1] = [2, 2, 2]
    assert L.choose_thresholds(errors, grid) == grid[2]
    assert L.choose_thresholds(np.zeros((0, 3), dtype=np.int64), grid) == L.DEFAULT_THRESHOLDS
    others = (grid[0], grid[2])  # a full tie without the defaults: the later
    assert L.choose_thresholds(np.zeros((3, 2), dtype=np.int64), others) == grid[2]


@pytest.mark.parametrize("n", [7, 150, 2_000])
def test_activity_a_block_at_a_time_is_the_whole_recordings_moving_average(n: int, monkeypatch):
    """The activity worked out in blocks of 64 samples (windows of 45) equals the larger
    wrist norm's moving average over the whole recording (``np.convolve``, zeros beyond
    its ends: ``"same"`` mode when the recording is longer than a window)."""
    from mocapdb.io.recording import Recording
    from mocapdb.signals import laps as L

    rate = 30.0
    rng = np.random.default_rng(n)
    gyro = rng.normal(scale=3.0, size=(n, 2, 3))
    acc = np.tile([0.0, GRAVITY, 0.0], (n, 2, 1))
    rec = Recording(np.arange(n) / rate, ("l_wrist", "r_wrist"), acc, gyro, rate)
    act = np.linalg.norm(gyro, axis=-1).max(axis=1)
    win = int(L.WINDOW_S * rate)
    want = np.convolve(act, np.ones(win) / win, mode="full")[(win - 1) // 2 :][:n]
    monkeypatch.setattr(L, "BLOCK", 64)
    got = L.activity(rec, ["l_wrist", "r_wrist"])
    np.testing.assert_allclose(got, want, rtol=1e-12, atol=1e-12)
    if n > win:
        np.testing.assert_allclose(got, np.convolve(act, np.ones(win) / win, mode="same"), rtol=1e-12)


@given(st.lists(st.booleans(), max_size=200))
@settings(max_examples=100, deadline=None)
def test_spans_are_the_runs_of_true(mask: list[bool]):
    from itertools import groupby

    from mocapdb.signals.laps import spans

    want, at = [], 0
    for value, run in groupby(mask):
        k = len(list(run))
        if value:
            want.append((at, at + k))
        at += k
    assert spans(np.array(mask, dtype=bool)) == want


def test_library_sizes_double_up_to_all_the_others():
    from itertools import pairwise

    from mocapdb.analysis.studies import library_sizes

    assert library_sizes(17) == [1, 2, 4, 8, 17]
    assert library_sizes(4) == [1, 2, 4] and library_sizes(1) == [1]
    for n in range(1, 40):
        s = library_sizes(n)
        assert s[-1] == n and s == sorted(set(s)) and all(b <= 2 * a or b == n for a, b in pairwise(s))


def test_swimmer_folders_from_a_parent_its_children_or_the_swimmers_themselves(tmp_path: Path):
    from mocapdb.analysis.studies import swimmer_folders
    from mocapdb.core.errors import InputError

    for group, names in {"a": ("s1", "s2"), "b": ("s3",)}.items():
        for n in names:
            (tmp_path / "data" / group / n).mkdir(parents=True)
            (tmp_path / "data" / group / n / "x.csv").write_text("t\n")
    (tmp_path / "data" / "README.md").write_text("not a swimmer")
    (tmp_path / "data" / "takes").mkdir()
    (tmp_path / "data" / "takes" / "t.bvh").write_text("HIERARCHY")  # BVH: no recordings
    d = tmp_path / "data"
    assert list(swimmer_folders(d)) == ["s1", "s2", "s3"]
    assert list(swimmer_folders([d / "a", d / "b"])) == ["s1", "s2", "s3"]
    assert list(swimmer_folders([d / "a" / "s1", d / "b" / "s3"])) == ["s1", "s3"]
    (d / "b" / "s1").mkdir()
    (d / "b" / "s1" / "y.csv").write_text("t\n")
    with pytest.raises(InputError, match="swimmer s1 is in both"):
        swimmer_folders([d / "a", d / "b"])
    with pytest.raises(InputError, match="at least two"):
        swimmer_folders(d / "a" / "s2")
