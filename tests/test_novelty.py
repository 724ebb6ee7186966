"""How unlike a library's strokes a lap is (:mod:`mocapdb.library.novelty`), and what an
analysis says of a lap unlike them (issue 31 item 8: a style and a rate were given with
full confidence for a recording unlike anything in the library)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st
from scipy.spatial.distance import cdist

from mocapdb.analysis.analyse import analyse
from mocapdb.analysis.style import StyleModel, style_model
from mocapdb.io.recording_files import read_recording
from mocapdb.library.novelty import MAX_PIECE, MIN_REFERENCE_LAPS, NEIGHBOURS, Novelty, lap_medians
from mocapdb.query import Library

from .conftest import run_cli
from .test_analyse import labelled  # noqa: F401  (the module's labelled library fixture)


def _swimmers(rng, groups: int = 4, laps: int = 40, strokes: int = 5, features: int = 30):
    """Gaussian stroke features of ``groups`` swimmer groups: (x, group, lap) per stroke."""
    n = groups * laps * strokes
    x = rng.normal(size=(n, features)) * rng.uniform(0.5, 3.0, size=features) + rng.normal(size=features)
    group = np.repeat(np.arange(groups), laps * strokes)
    lap = np.repeat(np.arange(groups * laps), strokes)
    return x, group, lap


@settings(max_examples=30, deadline=None)
@given(seed=st.integers(0, 10_000), n=st.integers(NEIGHBOURS, 60), q=st.integers(1, 20), f=st.integers(1, 8))
def test_the_kth_nearest_distance_is_the_brute_force_one(seed: int, n: int, q: int, f: int):
    rng = np.random.default_rng(seed)
    points, y = rng.normal(size=(n, f)), rng.normal(size=(q, f)) * 2
    want = np.sort(cdist(y, points), axis=1)[:, NEIGHBOURS - 1]
    np.testing.assert_allclose(Novelty._kth(points, y), want, rtol=1e-7, atol=1e-7)


def _typicality(model: Novelty, d: np.ndarray, lap: np.ndarray) -> np.ndarray:
    """Each lap's typicality (its median distance against pieces of as many strokes)."""
    sizes = np.unique(lap, return_counts=True)[1]
    return np.array([model.typicality(m, n) for m, n in zip(lap_medians(d, lap), sizes, strict=True)])


def test_laps_of_the_library_s_kind_are_typical_and_far_ones_are_unlike():
    x, group, lap = _swimmers(np.random.default_rng(3), groups=8)
    train, new = group < 4, group >= 4  # four groups in the library, four new to it
    model = Novelty.fit(x[train], group[train], lap[train])
    assert model is not None and model.pieces(5).size == 160 >= MIN_REFERENCE_LAPS
    # laps of swimmers of the same kind: typicality spread over (0, 1], few unlike
    typical = _typicality(model, model.distances(x[new]), lap[new])
    assert 0.3 < np.median(typical) < 0.8
    assert np.mean([model.unlike(t, 5) for t in typical]) <= 0.05
    # a lap whose strokes lie ten spreads off in three features: unlike
    far = x[new][:5].copy()
    far[:, :3] += 10 * x.std(0)[:3]
    t = model.typicality(float(np.median(model.distances(far))), 5)
    assert t == 0.0 and model.unlike(t, 5) is True


@pytest.mark.parametrize("strokes", [1, 2, 4, 8, 16])
def test_a_lap_is_judged_against_pieces_of_as_many_strokes(strokes: int):
    """A median of few strokes spreads wider than one of many: judged against whole laps
    of eight, new laps of one stroke were called unlike 16 % of the time, not 1 %."""
    x, group, lap = _swimmers(np.random.default_rng(8), groups=8, laps=60, strokes=8)
    train, new = group < 4, group >= 4
    model = Novelty.fit(x[train], group[train], lap[train])
    cut = np.arange(new.sum()) // strokes  # the new swimmers' strokes in laps of `strokes`
    typical = _typicality(model, model.distances(x[new]), cut)
    assert np.mean([model.unlike(t, strokes) for t in typical]) <= 0.03


def test_typicality_counts_pieces_as_far_and_runs_from_one_to_none():
    rng = np.random.default_rng(5)
    x, group, lap = _swimmers(rng, laps=10)  # 40 reference laps of five strokes
    model = Novelty.fit(x, group, lap)
    ref = model.pieces(5)
    assert model.typicality(-np.inf, 5) == 1.0 and model.typicality(np.inf, 5) == 0.0
    assert model.typicality(float(ref[-1]), 5) == 1 / ref.size  # the farthest piece is as far
    grid = np.linspace(0, ref.max() * 1.5, 50)
    assert np.all(np.diff([model.typicality(d, 5) for d in grid]) <= 0)
    assert model.unlike(0.0, 5) is None  # 40 pieces < MIN_REFERENCE_LAPS: a 1 % tail is not known
    assert model.unlike(0.5, 1) is False and model.unlike(0.0, 1) is True  # 200 pieces of one stroke
    assert Novelty.fit(x, np.zeros(len(x)), lap) is None  # one group: nothing out of fold
    tiny = _swimmers(rng, groups=2, laps=1, strokes=3)  # no fold has strokes enough to measure by
    assert Novelty.fit(*tiny) is None


def test_a_novelty_model_keeps_its_arrays_and_refuses_damaged_ones():
    rng = np.random.default_rng(6)
    model = Novelty.fit(*_swimmers(rng, laps=5))
    arrays = model.to_arrays("novelty/")
    back = Novelty.from_arrays(arrays, "novelty/")
    for k in model.__dataclass_fields__:
        np.testing.assert_array_equal(getattr(back, k), getattr(model, k))
    x = rng.normal(size=(7, model.center.size))
    np.testing.assert_array_equal(back.distances(x), model.distances(x))
    for key, bad in [
        ("novelty/points", np.full_like(arrays["novelty/points"], np.nan)),
        ("novelty/points", arrays["novelty/points"][:0]),
        ("novelty/axes", arrays["novelty/axes"][:-1]),
        ("novelty/axes", np.float64(1.0)),
        ("novelty/scale", -arrays["novelty/scale"]),
        ("novelty/reference", np.empty(0)),
        ("novelty/reference_laps", arrays["novelty/reference_laps"][::-1]),
    ]:
        with pytest.raises(ValueError, match="not a novelty model"):
            Novelty.from_arrays({**arrays, key: bad}, "novelty/")


def test_a_stored_model_whose_novelty_is_damaged_is_refused_in_one_line(labelled, tmp_path):  # noqa: F811
    import io
    import shutil

    from mocapdb.core.errors import LibraryError
    from mocapdb.library.store import Store
    from mocapdb.library.style import load_style_model, style_manifest

    from .test_style_model import _restamped

    lib = tmp_path / "lib"
    shutil.copytree(labelled["lib"], lib)
    store = Store.open(lib)
    entry = style_manifest(store)["entries"][style_manifest(store)["versions"][str(store.latest().version)]]
    with np.load(lib / "indexes" / entry["file"], allow_pickle=False) as f:
        arrays = {k: f[k] for k in f.files}
    arrays["novelty/axes"] = np.float64(2.0)  # no longer a matrix
    buf = io.BytesIO()
    np.savez(buf, **arrays)
    _restamped(lib, buf.getvalue())
    with pytest.raises(LibraryError, match="unreadable"):
        load_style_model(store, store.latest().version)


def test_the_stored_model_keeps_its_novelty_and_every_lap_gets_a_typicality(labelled):  # noqa: F811
    lib = Library(labelled["lib"])
    stored, fresh = style_model(lib)[0], StyleModel.fit(lib)
    assert stored.source == "stored" and stored.novelty is not None
    np.testing.assert_array_equal(stored.novelty.reference, fresh.novelty.reference)
    np.testing.assert_array_equal(stored.novelty.points, fresh.novelty.points)
    rec = read_recording(labelled["test"], format=labelled["map"])
    out = analyse(lib, rec, model=stored)
    # two swimmers' laps are too few to judge: a typicality each, no lap called unlike
    assert all(0.0 <= lap["typicality"] <= 1.0 and lap["unlike"] is None for lap in out["laps"])
    info = out["library"]["novelty"]
    assert info["reference_strokes"] == stored.novelty.reference.size == stored.segments
    assert info["reference_laps"] == np.unique(stored.novelty.reference_laps).size < MIN_REFERENCE_LAPS
    assert [lap["style"] for lap in out["laps"]] == ["crawl", "crawl", "breaststroke"]


def test_a_lap_unlike_the_library_gets_no_style_and_a_warning(labelled, capsys):  # noqa: F811
    """A library whose out-of-fold laps all lay nearer than any lap of this recording: every
    lap is unlike it, and none is given a style, whatever the trees' probability."""
    lib = Library(labelled["lib"])
    model = style_model(lib)[0]
    n = MIN_REFERENCE_LAPS * MAX_PIECE  # pieces enough of any length, every one at no distance
    near = dataclasses.replace(
        model.novelty, reference=np.zeros(n), reference_laps=np.arange(n, dtype=float) // MAX_PIECE
    )
    rec = read_recording(labelled["test"], format=labelled["map"])
    out = analyse(lib, rec, model=dataclasses.replace(model, novelty=near))
    sure = analyse(lib, rec, model=model)
    for a, b in zip(sure["laps"], out["laps"], strict=True):
        assert b["unlike"] is True and b["typicality"] == 0.0 and b["style"] is None
        assert b["candidates"] == a["candidates"] and b["strokes"] == a["strokes"]
    assert any("3 of 3 laps are unlike the library's strokes" in w for w in out["warnings"])


def test_analyse_prints_and_tables_the_typicality(labelled, tmp_path):  # noqa: F811
    proc = run_cli(
        "analyse",
        labelled["lib"],
        labelled["test"],
        "--format",
        labelled["map"],
        "--csv",
        tmp_path / "laps.csv",
    )
    assert proc.returncode == 0, proc.stderr
    header = (tmp_path / "laps.csv").read_text().splitlines()[0].split(",")
    assert "typicality" in header


# ------------------------------------------------- the arms' phase against the voted style


@settings(max_examples=50, deadline=None)
@given(offset=st.floats(0.0, 0.999), period=st.floats(0.8, 3.0), seconds=st.floats(10.0, 40.0))
@example(offset=0.4765625, period=2.0, seconds=10.0)  # normalised by the whole recording: 0.5
def test_the_arm_phase_of_two_wrists_a_known_fraction_of_a_cycle_apart(
    offset: float, period: float, seconds: float
):
    """Two wrists moving alike (three axes of a few harmonics), one ``offset`` cycles
    behind the other: their phase is that offset folded to 0–0.5, to a sample."""
    from mocapdb.analysis.analyse import arm_phase

    rate = 50.0
    t = np.arange(0, seconds, 1 / rate)

    def wrist(t: np.ndarray) -> np.ndarray:
        w = 2 * np.pi * t / period
        return np.column_stack([np.sin(w) + 0.5 * np.sin(2 * w + 1), np.cos(w + 0.3), 0.7 * np.sin(3 * w)])

    phase = arm_phase(wrist(t), wrist(t - offset * period), rate, period)
    assert phase == pytest.approx(min(offset, 1 - offset), abs=1.5 / (rate * period) + 2e-3)


def test_a_still_or_unrelated_wrist_has_no_arm_phase():
    from mocapdb.analysis.analyse import arm_phase

    rng = np.random.default_rng(2)
    t = np.arange(0, 20, 0.02)
    moving = np.column_stack([np.sin(2 * np.pi * t / 1.5), np.cos(2 * np.pi * t / 1.5), 0 * t])
    assert arm_phase(moving, np.zeros_like(moving), 50.0, 1.5) is None
    assert arm_phase(moving, rng.normal(size=moving.shape), 50.0, 1.5) is None


def _stroke(part: str, t: float, style: str) -> tuple:
    p = {"butterfly": 0.9, "crawl": 0.1} if style == "butterfly" else {"butterfly": 0.1, "crawl": 0.9}
    return (part, t, 1.5, style, p, 0.0)


@pytest.mark.parametrize(
    ("offset", "voted", "given", "per_cycle"),
    [
        (0.75, "butterfly", None, 2),  # alternating arms read as butterfly: not given, two strokes a cycle
        (0.75, "crawl", "crawl", 2),
        (0.0, "butterfly", "butterfly", 1),
        (0.0, "crawl", None, 1),  # arms together read as crawl: not given, one stroke a cycle
    ],
)
def test_a_vote_the_arms_contradict_gives_no_style_and_strokes_count_as_the_arms_move(
    offset: float, voted: str, given: str | None, per_cycle: int
):
    from mocapdb.analysis.analyse import _lap_entry

    strokes = [_stroke("l_arm", 1.5 * k, voted) for k in range(10)]
    strokes += [_stroke("r_arm", 1.5 * k + offset, voted) for k in range(10)]
    lap = _lap_entry(0.0, 16.0, strokes, None, phase=offset / 1.5)  # strokes 1.5 s long
    assert lap["style"] == given and lap["arms_disagree"] is (given is None)
    assert lap["candidates"][0]["style"] == voted
    assert lap["strokes"] == 10 * per_cycle and lap["stroke_rate_spm"] == pytest.approx(40.0 * per_cycle)


@pytest.mark.parametrize(
    ("style", "alternating"),
    [("crawl", True), ("backstroke", True), ("butterfly", False), ("breaststroke", False)],
)
def test_a_six_sensor_swim_has_the_arm_phase_of_its_style(labelled, style: str, alternating: bool):  # noqa: F811
    """Our own swimmer (a unit test of the phase on both wrists, not a claim about real
    swimmers): crawl's arms half a cycle apart, butterfly's together."""
    from mocapdb.signals.simulate import simulate
    from mocapdb.synth.library import random_subject
    from mocapdb.synth.swimmer import synthesize

    swim = synthesize(random_subject(style, seed=21), "underwater", seconds=30, seed=21)
    out = analyse(Library(labelled["lib"]), simulate(swim.motion, "waa006", seed=21))
    (lap,) = out["laps"]
    assert (lap["arm_phase"] > 0.45) if alternating else (lap["arm_phase"] < 0.05)
    per_cycle = 2 if alternating else 1
    assert lap["strokes"] == round(lap["cycles"] * per_cycle)
