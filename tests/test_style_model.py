"""The style model stored with each library version: trees kept as arrays predict as
scikit-learn does, a model is fitted once per version at ingest, a damaged one is refused
in one line and rebuilt by ``mocapdb index``."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from mocapdb.analysis.analyse import analyse
from mocapdb.analysis.style import StyleModel, style_model
from mocapdb.core.cores import capped_threads
from mocapdb.core.errors import InputError, LibraryError
from mocapdb.io.recording_files import read_recording
from mocapdb.library.store import Store
from mocapdb.library.style import load_style_model, style_entry, style_manifest, turn_key
from mocapdb.library.trees import TreeEnsemble
from mocapdb.library.verify import verify_library
from mocapdb.query import Library

from .conftest import run_cli
from .test_analyse import labelled  # noqa: F401  (the module's labelled library fixture)


@settings(max_examples=25, deadline=None)
@given(
    seed=st.integers(0, 10_000),
    classes=st.integers(2, 4),
    n=st.integers(20, 200),
    missing=st.booleans(),
)
def test_trees_as_arrays_predict_as_scikit_learn(seed: int, classes: int, n: int, missing: bool):
    from sklearn.ensemble import HistGradientBoostingClassifier

    rng = np.random.default_rng(seed)
    x = rng.normal(size=(n, 6))
    y = (x[:, 0] + 0.5 * x[:, 1] > 0).astype(int) + (classes > 2) * (x[:, 2] > 0.3)
    y = np.array(["back", "breast", "crawl", "fly"])[y % classes]
    if len(set(y)) < 2:
        y[0], y[1] = "back", "breast"
    if missing:
        x[rng.random(x.shape) < 0.1] = np.nan
    with capped_threads(1):  # OpenMP threads on a shared 2-core machine: one is faster
        clf = HistGradientBoostingClassifier(max_iter=20, min_samples_leaf=2, random_state=0).fit(x, y)
    trees = TreeEnsemble.from_sklearn(clf)
    probe = np.vstack([x, rng.normal(size=(50, 6)) * 3])
    assert (trees.predict(probe) == clf.predict(probe)).all()
    np.testing.assert_allclose(trees.scores(probe).ravel(), clf._raw_predict(probe).ravel(), atol=1e-9)
    np.testing.assert_allclose(trees.probabilities(probe), clf.predict_proba(probe), atol=1e-9)
    again = TreeEnsemble.from_arrays(trees.to_arrays("m/"), "m/")
    assert (again.predict(probe) == clf.predict(probe)).all()


def test_trees_of_one_class_always_answer_it():
    from sklearn.ensemble import HistGradientBoostingClassifier

    x = np.random.default_rng(0).normal(size=(40, 3))
    with capped_threads(1):
        clf = HistGradientBoostingClassifier(max_iter=3, random_state=0).fit(x, np.array(["crawl"] * 40))
    trees = TreeEnsemble.from_arrays(TreeEnsemble.from_sklearn(clf).to_arrays(""), "")
    assert list(trees.predict(x[:5])) == list(clf.predict(x[:5])) == ["crawl"] * 5
    assert trees.probabilities(x[:5]).shape == (5, 1) and (trees.probabilities(x[:5]) == 1).all()


def test_tree_arrays_that_loop_or_point_outside_are_refused():
    from sklearn.ensemble import HistGradientBoostingClassifier

    rng = np.random.default_rng(0)
    x = rng.normal(size=(60, 3))
    with capped_threads(1):
        clf = HistGradientBoostingClassifier(max_iter=3, random_state=0).fit(x, x[:, 0] > 0)
    arrays = TreeEnsemble.from_sklearn(clf).to_arrays("")
    outside = {**arrays, "left": arrays["left"] + 10_000}
    with pytest.raises(ValueError, match="do not make an ensemble"):
        TreeEnsemble.from_arrays(outside, "")
    root = int(arrays["roots"][0])
    loop = {**arrays, "left": arrays["left"].copy(), "right": arrays["right"].copy()}
    loop["left"][root] = loop["right"][root] = root  # the root sends every sample to itself
    with pytest.raises(ValueError, match="loop"):
        TreeEnsemble.from_arrays(loop, "").predict(x)


def test_ingest_stores_one_model_per_version_that_predicts_as_a_fresh_fit(labelled):  # noqa: F811
    store = Store.open(labelled["lib"])
    listing = style_manifest(store)
    versions = {str(r.version) for r in store.versions() if r.version > 0}  # 0: the empty library
    assert set(listing["versions"]) == versions
    assert len(listing["entries"]) == len(versions)  # each ingest added strokes
    entry = style_entry(store, store.latest().version)
    assert entry["segments"] > 0 and set(entry["subjects"]) == {"swimmer1", "swimmer2"}
    lib = Library(labelled["lib"])
    stored, note = style_model(lib)
    assert stored.source == "stored" and note is None
    fresh = StyleModel.fit(lib)
    rec = read_recording(labelled["test"], format=labelled["map"])
    a = analyse(lib, rec, model=stored)
    b = analyse(lib, rec, model=fresh)
    assert a["laps"] == b["laps"] and a["library"]["style_model"] == "stored"


def test_a_damaged_model_is_refused_in_one_line_and_rebuilt_by_index(labelled, tmp_path: Path):  # noqa: F811
    import shutil

    lib = tmp_path / "lib"
    shutil.copytree(labelled["lib"], lib)
    store = Store.open(lib)
    entry = style_entry(store, store.latest().version)
    path = lib / "indexes" / entry["file"]
    data = bytearray(path.read_bytes())
    data[len(data) // 2] ^= 0xFF
    path.write_bytes(bytes(data))
    args = ("analyse", lib, labelled["test"], "--format", labelled["map"])
    proc = run_cli(*args)
    assert proc.returncode == 2 and proc.stdout == ""
    assert proc.stderr.count("\n") == 1 and "checksum" in proc.stderr and "mocapdb index" in proc.stderr
    assert any("style model" in p and "checksum" in p for p in verify_library(store))
    assert run_cli("index", lib).returncode == 0
    assert verify_library(store) == []
    proc = run_cli(*args, "--json")
    assert proc.returncode == 0, proc.stderr
    assert json.loads(proc.stdout)["library"]["style_model"] == "stored"


def test_a_library_without_a_stored_model_fits_one_and_says_how_to_store_it(labelled, tmp_path: Path):  # noqa: F811
    import shutil

    lib = tmp_path / "lib"
    shutil.copytree(labelled["lib"], lib)
    (lib / "indexes" / "style.json").unlink()
    assert load_style_model(Store.open(lib), Store.open(lib).latest().version) is None
    proc = run_cli("analyse", lib, labelled["test"], "--format", labelled["map"])
    assert proc.returncode == 0, proc.stderr
    assert "no stored style model" in proc.stderr and f"mocapdb index {lib}" in proc.stderr


def test_an_unreadable_stored_model_with_a_right_checksum_is_refused(labelled, tmp_path: Path):  # noqa: F811
    import hashlib
    import shutil

    lib = tmp_path / "lib"
    shutil.copytree(labelled["lib"], lib)
    store = Store.open(lib)
    listing = style_manifest(store)
    name = listing["versions"][str(store.latest().version)]
    path = lib / "indexes" / listing["entries"][name]["file"]
    path.write_bytes(b"not an npz")
    listing["entries"][name]["sha256"] = hashlib.sha256(b"not an npz").hexdigest()
    (lib / "indexes" / "style.json").write_text(json.dumps(listing))
    with pytest.raises(LibraryError, match="unreadable"):
        load_style_model(store, store.latest().version)


def test_turn_keys_do_not_depend_on_signed_zeros():
    m = np.diag([1.0, -1.0, -1.0])
    assert turn_key(m, m) == turn_key(m * -0.0 + m, m + 0.0 * -1)
    assert turn_key(m, m) != turn_key(np.eye(3), m)


def test_info_of_a_library_counts_what_its_tables_hold(labelled):  # noqa: F811
    store = Store.open(labelled["lib"])
    for version in (None, 1):
        args = ["info", labelled["lib"], "--json"] + ([] if version is None else ["--version", str(version)])
        proc = run_cli(*args)
        assert proc.returncode == 0, proc.stderr
        s = json.loads(proc.stdout)
        want = store.resolve(version).version
        clips = store.table("clips", want).to_pylist()
        assert s["version"] == want and s["clips"] == len(clips)
        assert s["subjects"] == sorted({c["subject"] for c in clips})
        assert s["segments"] == len(store.table("segments", want, columns=["part"]))
        assert s["style_model"]["segments"] == style_entry(store, want)["segments"]
        assert s["motion_frames"] == 0 and s["indexes_problem"] is None
    proc = run_cli("info", labelled["lib"], "--version", "99")
    assert proc.returncode == 2 and proc.stderr.count("\n") == 1


def test_an_unsure_lap_is_answered_null_with_its_two_candidates(labelled):  # noqa: F811
    lib = Library(labelled["lib"])
    model = style_model(lib)[0]
    rec = read_recording(labelled["test"], format=labelled["map"])
    sure = analyse(lib, rec, model=model)
    probs = [lap["style_probability"] for lap in sure["laps"]]
    assert all(0.0 < p <= 1.0 for p in probs)
    for lap in sure["laps"]:  # the voted style is among the two likeliest, with its probability
        assert lap["style"] in [c["style"] for c in lap["candidates"]]
        assert lap["candidates"][0]["probability"] >= lap["candidates"][1]["probability"]
    low = min(probs)
    unsure = analyse(lib, rec, model=model, unsure=low + 1e-3)
    for a, b in zip(sure["laps"], unsure["laps"], strict=True):
        if a["style_probability"] < low + 1e-3:
            assert b["style"] is None and len(b["candidates"]) == 2
        else:
            assert b["style"] == a["style"]
        assert b["strokes"] == a["strokes"] and b["candidates"] == a["candidates"]
    with pytest.raises(InputError, match="unsure"):
        analyse(lib, rec, model=model, unsure=1.5)


def _restamped(lib: Path, data: bytes) -> None:
    """Replace the latest version's stored model file by ``data`` and its checksum to match."""
    import hashlib

    store = Store.open(lib)
    listing = style_manifest(store)
    name = listing["versions"][str(store.latest().version)]
    (lib / "indexes" / listing["entries"][name]["file"]).write_bytes(data)
    listing["entries"][name]["sha256"] = hashlib.sha256(data).hexdigest()
    (lib / "indexes" / "style.json").write_text(json.dumps(listing))


def test_a_model_that_matches_its_checksum_but_is_no_model_is_refused_and_rebuilt(labelled, tmp_path):  # noqa: F811
    import io
    import shutil

    store = Store.open(labelled["lib"])
    path = labelled["lib"] / "indexes" / style_entry(store, store.latest().version)["file"]
    with np.load(path) as a:
        arrays = {k: a[k] for k in a.files}
    flipped = bytearray(path.read_bytes())
    flipped[len(flipped) // 2] ^= 0xFF
    nan = {k: (np.full_like(v, np.nan) if k.endswith("value") else v) for k, v in arrays.items()}
    buf = io.BytesIO()
    np.savez(buf, **nan)
    for case, data in {"flipped": bytes(flipped), "nan": buf.getvalue()}.items():
        lib = tmp_path / case
        shutil.copytree(labelled["lib"], lib)
        _restamped(lib, data)
        args = ("analyse", lib, labelled["test"], "--format", labelled["map"])
        proc = run_cli(*args)
        assert proc.returncode == 2 and "unreadable" in proc.stderr and proc.stderr.count("\n") == 1, case
        assert any("does not make a model" in p for p in verify_library(Store.open(lib))), case
        assert run_cli("index", lib).returncode == 0
        assert verify_library(Store.open(lib)) == [] and run_cli(*args).returncode == 0, case


def test_a_damaged_style_listing_is_refused_not_taken_as_none(labelled, tmp_path):  # noqa: F811
    import shutil

    for case, text in {"truncated": '{"entries": {', "null": "null", "outside": None}.items():
        lib = tmp_path / case
        shutil.copytree(labelled["lib"], lib)
        listing = lib / "indexes" / "style.json"
        if text is None:
            data = json.loads(listing.read_text())
            for e in data["entries"].values():
                e["file"] = "../x"
            text = json.dumps(data)
        listing.write_text(text)
        proc = run_cli("analyse", lib, labelled["test"], "--format", labelled["map"])
        assert proc.returncode == 2 and "style.json" in proc.stderr and proc.stderr.count("\n") == 1, case
        assert run_cli("index", lib).returncode == 0
        assert run_cli("analyse", lib, labelled["test"], "--format", labelled["map"]).returncode == 0


# ------------------------------------------------------------- calibrated lap probabilities


@settings(max_examples=20, deadline=None)
@given(a=st.floats(-2, 2), b=st.floats(0.3, 3), seed=st.integers(0, 1000))
def test_platt_calibration_recovers_a_known_logistic_relation(a: float, b: float, seed: int):
    """Laps right with probability σ(a + b·logit(raw)): the fit finds a and b, and its
    calibrated probabilities match the share right per band."""
    from mocapdb.library.style import LapCalibration

    rng = np.random.default_rng(seed)
    raw = rng.uniform(0.3, 0.999, 20_000)
    z = np.log(raw / (1 - raw))
    right = rng.random(raw.size) < 1 / (1 + np.exp(-(a + b * z)))
    cal = LapCalibration.fit(raw, right)
    assert cal.laps == raw.size and cal.wrong == int((~right).sum())
    assert abs(cal.a - a) < 0.25 and abs(cal.b - b) < 0.25
    q = cal(raw)
    for lo in (0.3, 0.6, 0.9):
        band = (raw >= lo) & (raw < lo + 0.05)
        assert abs(q[band].mean() - right[band].mean()) < 0.05


def test_a_calibration_of_all_right_laps_stays_finite_and_below_one():
    from mocapdb.library.style import LapCalibration

    few = LapCalibration.fit(np.array([0.9, 0.95, 0.99]), np.ones(3, dtype=bool))
    assert np.isfinite([few.a, few.b]).all() and few.wrong == 0
    q = few(np.array([0.5, 0.9, 0.99]))
    assert np.all(np.diff(q) > 0) and q.max() < 0.95  # three laps cannot make it certain
    many = LapCalibration.fit(np.linspace(0.6, 0.99, 500), np.ones(500, dtype=bool))
    assert many(0.9) > few(0.9)  # more evidence, surer
    identity = LapCalibration()
    np.testing.assert_allclose(identity(np.array([0.2, 0.7, 0.99])), [0.2, 0.7, 0.99], atol=1e-9)
    assert LapCalibration.fit(np.empty(0), np.empty(0, dtype=bool)) == identity
    with pytest.raises(ValueError, match="lap calibration"):
        LapCalibration.from_array(np.array([0.0, np.nan, 1.0, 0.0]))


def test_strokes_make_laps_by_clip_arm_style_and_gap():
    """Consecutive strokes of one clip, arm and label are one lap; a gap over LAP_GAP_S, a
    change of label, arm or clip starts another, whatever order the strokes come in."""
    from mocapdb.library.style import LAP_GAP_S, lap_ids

    t0 = np.array([0.0, 1.0, 2.0, 3.0 + LAP_GAP_S + 0.1, 5.0 + LAP_GAP_S, 0.0, 1.0, 0.0])
    dur = np.full(t0.size, 0.9)
    clips = np.array(["a"] * 7 + ["b"])
    parts = np.array(["l_arm"] * 5 + ["r_arm"] * 2 + ["l_arm"])
    styles = np.array(["crawl"] * 4 + ["backstroke"] + ["crawl"] * 3)
    laps = lap_ids(clips, parts, styles, t0, dur)
    # strokes 0-2 one lap; 3 after the gap; 4 another style; 5-6 the other arm; 7 another clip
    groups = [0, 0, 0, 1, 2, 3, 3, 4]
    assert len(set(laps)) == 5
    assert all((laps[i] == laps[j]) == (groups[i] == groups[j]) for i in range(8) for j in range(8))
    order = np.random.default_rng(0).permutation(8)
    again = lap_ids(clips[order], parts[order], styles[order], t0[order], dur[order])
    assert all(
        (again[i] == again[j]) == (laps[order[i]] == laps[order[j]]) for i in range(8) for j in range(8)
    )


def test_a_lap_votes_by_its_strokes_and_takes_their_mean_probability():
    from mocapdb.library.style import vote_laps

    p = np.array([[0.8, 0.2], [0.6, 0.4], [0.3, 0.7], [0.1, 0.9]])
    ids, voted, raw = vote_laps(p, np.array(["crawl", "fly"]), np.array([5, 5, 5, 9]))
    assert ids.tolist() == [5, 9] and voted.tolist() == ["crawl", "fly"]
    np.testing.assert_allclose(raw, [(0.8 + 0.6 + 0.3) / 3, 0.9])


def test_the_stored_model_keeps_its_calibration_and_analyse_reports_calibrated_laps(labelled):  # noqa: F811
    lib = Library(labelled["lib"])
    stored = style_model(lib)[0]
    fresh = StyleModel.fit(lib)
    assert stored.source == "stored" and stored.calibration == fresh.calibration
    # two swimmers: the calibration learnt from laps of each, voted by trees of the other
    assert stored.calibration.laps >= 4
    assert style_entry(lib.store, lib.version)["calibration"]["laps"] == stored.calibration.laps
    rec = read_recording(labelled["test"], format=labelled["map"])
    out = analyse(lib, rec, model=stored)
    for lap in out["laps"]:
        raw = lap["raw_probability"]  # rounded to 3 digits: the calibration of the interval
        lo, hi = stored.calibration(np.array([raw - 5e-4, min(raw + 5e-4, 1.0)]))
        assert lo - 1e-3 <= lap["style_probability"] <= hi + 1e-3
        assert sum(c["probability"] for c in lap["candidates"]) <= 1.0 + 1e-3
    assert out["library"]["lap_calibration"]["laps"] == stored.calibration.laps


def test_the_unsure_threshold_is_the_lowest_that_keeps_answered_laps_right():
    from mocapdb.library.style import unsure_threshold

    p = np.array([0.99, 0.97, 0.95, 0.9, 0.8, 0.7, 0.6, 0.55])
    right = np.array([True, True, True, True, False, True, False, False])
    # the four likeliest are all right, the fifth is wrong: 4/5 = 0.8 < 0.98
    assert unsure_threshold(p, right, 0.98) == 0.9
    assert unsure_threshold(p, right, 0.8) == 0.7  # 5 right of the 6 likeliest: 0.83
    assert unsure_threshold(p, np.ones(8, dtype=bool), 0.98) == 0.0  # all right: answer all
    assert unsure_threshold(p, ~right, 0.98) == 1.0  # none passes: answer none
    assert unsure_threshold(np.empty(0), np.empty(0, dtype=bool)) == 0.0


def test_a_model_stored_before_lap_calibration_is_whole_and_reads_raw(labelled, tmp_path):  # noqa: F811
    """A model file without the calibration array (written before there was one) is not
    damage: verify passes it and it reads with raw probabilities."""
    import io
    import shutil

    from mocapdb.library.style import LapCalibration

    lib = tmp_path / "old"
    shutil.copytree(labelled["lib"], lib)
    store = Store.open(lib)
    path = lib / "indexes" / style_entry(store, store.latest().version)["file"]
    with np.load(path) as a:
        arrays = {k: a[k] for k in a.files if k != "calibration"}
    buf = io.BytesIO()
    np.savez(buf, **arrays)
    _restamped(lib, buf.getvalue())
    assert verify_library(Store.open(lib)) == []
    model = load_style_model(Store.open(lib), store.latest().version)
    assert model is not None and model.calibration == LapCalibration()


def test_the_wrist_checks_threshold_is_stored_with_its_trees_and_a_bad_one_refused(labelled, tmp_path):  # noqa: F811
    import io
    import shutil

    from mocapdb.library.style import store_style_model
    from mocapdb.library.wrist_check import THRESHOLD_GRID

    lib = tmp_path / "turned"
    shutil.copytree(labelled["lib"], lib)
    store = Store.open(lib)
    version = store.latest().version
    turn = (np.diag([1.0, -1.0, -1.0]), np.diag([1.0, -1.0, -1.0]))
    entry = store_style_model(store, version, [turn])
    key = turn_key(*turn)
    # two swimmers: two groups, each read by a check learnt on the other
    assert entry["wrist_thresholds"][key] in THRESHOLD_GRID
    stored = load_style_model(store, version)
    assert stored.wrist_thresholds == entry["wrist_thresholds"]
    fresh = StyleModel.fit(Library(lib))
    x = fresh.training().features[:20]
    assert stored.wrist_check(x, *turn) == fresh.wrist_check(x, *turn)  # the same learnt now
    path = lib / "indexes" / entry["file"]
    with np.load(path) as a:
        arrays = {k: a[k] for k in a.files}
    name = f"wrist_threshold/{key}"
    for bad in (np.array(2.0), np.array(np.nan), np.array([0.7]), np.array("0.7"), np.array(1)):
        buf = io.BytesIO()
        np.savez(buf, **{**arrays, name: bad})
        _restamped(lib, buf.getvalue())
        with pytest.raises(LibraryError, match=r"unreadable.*wrist_threshold"):
            load_style_model(Store.open(lib), version)
        assert any("does not make a model" in p for p in verify_library(Store.open(lib))), bad
    # a model stored before thresholds were chosen (none stored): whole, at the old 0.65
    buf = io.BytesIO()
    np.savez(buf, **{k: v for k, v in arrays.items() if k != name})
    _restamped(lib, buf.getvalue())
    assert load_style_model(Store.open(lib), version).wrist_thresholds == {key: 0.65}
    assert verify_library(Store.open(lib)) == []
