"""Metrics against known answers; baselines; eval, study and render commands."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from mocapdb.analysis.evaluate import gyro_only, metrics
from mocapdb.analysis.studies import inter_person_study
from mocapdb.cli import main
from mocapdb.core.rotations import quat_exp, quat_mul
from mocapdb.core.skeleton import BONE_INDEX
from mocapdb.io.bvh_writer import write_bvh
from mocapdb.signals.simulate import simulate
from mocapdb.synth.library import random_subject, write_library
from mocapdb.synth.swimmer import SwimParams, synthesize

from .conftest import SHARED_DATA


@pytest.fixture(scope="module")
def truth():
    return synthesize(SwimParams(), "underwater", seconds=8, seed=3).motion


def test_metrics_zero_for_the_truth_and_known_for_a_known_offset(truth):
    m = metrics(truth.rotations, truth)
    assert m.angle_deg.max() < 1e-6 and m.position_cm.max() < 1e-6
    est = np.array(truth.rotations)
    fa = BONE_INDEX["l_forearm"]
    est[:, fa] = quat_mul(est[:, fa], quat_exp([0.0, 0.0, np.radians(10.0)]))  # 10° about its own axis
    m = metrics(est, truth)
    assert m.angle_deg[fa] == pytest.approx(10.0, abs=1e-6)
    # a twist about the bone's own axis (the forearm runs along local ∓Z) moves no joint
    assert m.direction_deg[fa] < 1e-6 and m.position_cm[fa] < 1e-6
    est = np.array(truth.rotations)
    est[:, fa] = quat_mul(est[:, fa], quat_exp([np.radians(10.0), 0.0, 0.0]))  # a swing
    m = metrics(est, truth)
    length = truth.skeleton.lengths[fa]
    assert m.direction_deg[fa] == pytest.approx(10.0, abs=1e-6)
    assert m.position_cm[fa] == pytest.approx(100 * 2 * length * np.sin(np.radians(5.0)), rel=1e-6)


def test_gyro_only_drifts_more_over_a_longer_swim():
    clip = synthesize(SwimParams(), "underwater", seconds=60, seed=8)
    rec = simulate(clip.motion, "waa006", seed=2)
    est = gyro_only(rec, clip.motion)
    from mocapdb.analysis.evaluate import resample_to
    from mocapdb.core.rotations import quat_angle

    err = np.degrees(quat_angle(resample_to(rec.t, est, clip.motion.t), clip.motion.rotations))
    fa = BONE_INDEX["l_forearm"]
    first, last = err[: 10 * 120, fa].mean(), err[-10 * 120 :, fa].mean()
    assert last > first


def test_eval_command_prints_every_method(tmp_path: Path, capsys):
    lib = tmp_path / "lib"
    ground = tmp_path / "g"
    entries = write_library(ground, subjects=2, conditions=("lying", "standing"), seconds=12, seed=1)
    from mocapdb.ingestion import ingest

    for e in entries:
        ingest(lib, [ground / e["bvh"]], e["condition"], e["subject"])
    swim = synthesize(random_subject("crawl", seed=321), "underwater", seconds=12, seed=2)
    path = write_bvh(swim.motion, tmp_path / "swim.bvh")
    assert main(["eval", str(lib), str(path), "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    res = out["truths"][str(path)]
    assert set(res) == {"hybrid", "action-capture", "gyro-only", "mean-pose"}
    assert res["hybrid"]["angle_deg"] < res["mean-pose"]["angle_deg"]
    assert res["action-capture"]["angle_deg"] < res["mean-pose"]["angle_deg"]
    assert main(["eval", str(lib), str(path), "--methods", "hybrid,magic"]) == 2
    assert "unknown method magic" in capsys.readouterr().err


def test_inter_person_study_runs_and_reports_every_table(tmp_path: Path):
    write_library(
        tmp_path, subjects=3, conditions=("underwater", "lying", "hanging", "standing"), seconds=10, seed=5
    )
    take = SHARED_DATA / "bvh-cmu126" / "126_11_first_half.bvh"
    real = take if take.is_file() else None  # the real case beside the synthetic ones, when present
    ticks = []
    res = inter_person_study(
        tmp_path, sizes=(1, 2), real=real, progress=lambda d, n, name: ticks.append((d, n))
    )
    total = 3 + 2 + 6 + (real is not None)  # held out, library sizes, conditions, the real take
    assert ticks == [(k, total) for k in range(1, total + 1)]
    if real is not None:
        r = res["real"]
        assert (
            r["its other cycles"]["hybrid"]["direction_deg"]
            < r["synthetic library"]["hybrid"]["direction_deg"]
        )
    assert set(res["leave_one_out"]) == {"S01", "S02", "S03"}
    assert set(res["library_size"]) == {"1", "2"}
    assert len(res["conditions"]) == 6
    for by in res["leave_one_out"].values():
        assert by["hybrid"]["angle_deg"] < 30


def test_the_confidence_strip_colours_each_part_by_its_confidence():
    import matplotlib.pyplot as plt

    from mocapdb.viz.figures import confidence_strip

    t = np.linspace(0.0, 2.0, 5)
    conf = {"l_arm": np.zeros(5), "r_arm": np.array([1.0, 1.0, np.nan, 1.0, 1.0])}
    fig, ax = plt.subplots()
    confidence_strip(ax, t, conf, marks=[1.0])
    image = ax.images[0]
    data = image.get_array()
    assert data.shape == (2, 5) and data.mask[1, 2] and not data.mask[0].any()
    rgba = image.to_rgba(data)
    assert rgba[0, 0, 0] > 2 * rgba[0, 0, 1]  # 0: red
    assert rgba[1, 0, 1] > 2 * rgba[1, 0, 0]  # 1: green
    assert np.ptp(rgba[1, 2, :3]) < 0.05  # unknown: grey
    assert image.get_extent()[:2] == [0.0, 2.0]  # seconds from the first sample
    assert [tick.get_text() for tick in ax.get_yticklabels()] == ["l_arm", "r_arm"]
    plt.close(fig)


def test_render_png_and_gif(tmp_path: Path, capsys, truth):
    path = write_bvh(truth, tmp_path / "m.bvh")
    assert (
        main(
            [
                "render",
                str(path),
                "--png",
                str(tmp_path / "m.png"),
                "--gif",
                str(tmp_path / "m.gif"),
                "--seconds",
                "1",
            ]
        )
        == 0
    )
    assert (tmp_path / "m.png").stat().st_size > 5000
    assert (tmp_path / "m.gif").read_bytes()[:6] in (b"GIF89a", b"GIF87a")
    assert main(["render", str(path)]) == 2
    from mocapdb.viz.figures import render_gif

    ticks = []
    render_gif(
        truth, tmp_path / "p.gif", seconds=0.5, fps=10, progress=lambda d, n, name: ticks.append((d, n))
    )
    assert ticks == [(k, 5) for k in range(1, 6)]


def test_style_recognition_on_held_out_synthetic_swimmers(tmp_path: Path):
    """The style model fitted on a synthetic library's standing arm segments (gyro only:
    motion clips hold no accelerometer) tells held-out synthetic swimmers' strokes apart."""
    from mocapdb.analysis.analyse import arm_styles
    from mocapdb.analysis.style import StyleModel, confusion
    from mocapdb.ingestion import ingest
    from mocapdb.query import Library
    from mocapdb.signals.parts import segment_parts
    from mocapdb.synth.swimmer import STYLES

    entries = write_library(
        tmp_path / "g", subjects=2, styles=STYLES, conditions=("standing",), seconds=12, seed=2
    )
    for e in entries:
        ingest(tmp_path / "lib", [tmp_path / "g" / e["bvh"]], "standing", e["subject"], stroke=e["style"])
    model = StyleModel.fit(Library(tmp_path / "lib"), condition="standing")
    assert not model.uses_acc and model.subjects == ("S01", "S02")
    truth, pred = [], []
    for style in STYLES:
        swim = synthesize(random_subject(style, seed=77), "underwater", seconds=12, seed=1)
        rec = simulate(swim.motion, "waa006", seed=1)
        for name, cut in segment_parts(rec, ("l_arm", "r_arm")).items():
            found = arm_styles(model, rec, name, cut, "as-read")[1]
            truth += [style] * len(found)
            pred += [s for _, _, _, s, *_ in found]
    c = confusion(truth, pred, tuple(STYLES))
    assert c["accuracy"] > 0.75 and c["segments"] > 20


def test_overlay_and_bout_pictures(tmp_path: Path, truth):
    import matplotlib.image as mpimg

    from mocapdb.io.recording import Recording
    from mocapdb.signals.simulate import simulate
    from mocapdb.viz.figures import bouts_figure, overlay_strip

    path = overlay_strip(
        [("truth", truth), ("shifted", truth.slice(5, truth.n_frames))], [0.0, 0.5], tmp_path / "o.png"
    )
    img = mpimg.imread(path)
    assert img.shape[0] > 300 and img.shape[1] > 300
    # the two motions differ, so both colours are drawn: black (truth) and blue
    rgb = img[..., :3]
    assert (rgb.max(axis=-1) < 0.15).sum() > 100  # black strokes
    assert ((rgb[..., 2] > 0.6) & (rgb[..., 0] < 0.3)).sum() > 100  # tab:blue strokes
    rec = simulate(truth, seed=0)
    wrists = Recording(rec.t, ("l_wrist",), rec.acc[:, :1], rec.gyro[:, :1], rec.rate, rec.meta)
    report = {"laps": [{"t0": 0.0, "t1": 1.0, "stroke_rate_spm": 60.0, "strokes": 1}]}
    assert mpimg.imread(bouts_figure(wrists, report, tmp_path / "b.png")).shape[1] > 500


def test_a_still_estimate_has_no_discontinuity_and_a_jump_is_counted():
    """The largest boundary step over the median step: a constant pose (the mean-pose
    baseline, whose steps are rounding noise) scores 0, not noise over noise; a jump of
    0.3 rad at an owner change among steps of 0.01 rad scores 30."""
    from mocapdb.analysis.evaluate import discontinuity
    from mocapdb.core.rotations import quat_exp, quat_normalize

    pose = quat_normalize(np.random.default_rng(0).normal(size=(14, 4)))
    still = np.repeat(pose[None], 500, axis=0)
    assert discontinuity(still, None) < 1e-6
    angles = 0.01 * np.arange(200.0)
    angles[100:] += 0.3 - 0.01  # one step of 0.3 rad between frames 99 and 100
    moving = np.repeat(quat_exp(angles[:, None] * np.array([0.0, 0.0, 1.0]))[:, None], 14, axis=1)
    owner = np.where(np.arange(200) < 100, 0, 1)
    assert discontinuity(moving, {"l_arm": owner}) == pytest.approx(30.0, rel=1e-6)


def test_the_mean_pose_is_the_same_whatever_order_the_frames_are_read_in():
    """The mean-pose baseline over a library's frames (arms sweeping whole circles) does
    not move with the order its rows come in (a multi-file ingest's is not fixed)."""
    import pyarrow as pa

    from mocapdb.analysis.evaluate import mean_pose
    from mocapdb.core.skeleton import BONES
    from mocapdb.library.schema import FRAME_WIDTH

    rng = np.random.default_rng(3)
    n = 400
    angles = rng.uniform(-np.pi, np.pi, (n, len(BONES), 1))  # every bone turning all the way round
    axes = rng.normal(size=(n, len(BONES), 3)) * [0.3, 1.0, 0.3]
    axes /= np.linalg.norm(axes, axis=-1, keepdims=True)
    rot = quat_exp(0.5 * angles * axes).reshape(n, FRAME_WIDTH)
    conds = rng.choice(["lying", "standing"], n).tolist()

    class Lib:
        version = 0

        def __init__(self, rows):
            self.rows = rows

        @property
        def store(self):
            rows = self.rows

            class Store:
                def table(self, name, version, columns):
                    return pa.table(
                        {
                            "condition": [conds[i] for i in rows],
                            "rotations": pa.array(list(rot[rows]), pa.list_(pa.float32())),
                        }
                    )

            return Store()

    order = np.arange(n)
    a, b = mean_pose(Lib(order), 1)[0], mean_pose(Lib(order[::-1]), 1)[0]
    dots = np.abs(np.sum(a * b, axis=-1))
    assert np.all(dots > 1 - 1e-6), np.degrees(2 * np.arccos(np.minimum(dots, 1)))
