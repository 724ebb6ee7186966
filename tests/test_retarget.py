"""BVH onto other rigs: joint names, standing rest pose, the same bone directions."""

from __future__ import annotations

from pathlib import Path

import bvhio
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from mocapdb.core.errors import RigError
from mocapdb.core.skeleton import BONE_INDEX, RigProfile, builtin_profiles
from mocapdb.io.motion import read_motion
from mocapdb.io.retarget import rig_layout, world_from_swim, write_rig_bvh

from .conftest import random_motion, run_cli
from .test_bvh import bvhio_world_positions

RIGS = ("cmu-mb", "mixamo", "cmu-3dsmax")


def _angle_deg(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    cos = np.sum(a * b, -1) / np.linalg.norm(a, axis=-1) / np.linalg.norm(b, axis=-1)
    return np.degrees(np.arccos(np.clip(cos, -1.0, 1.0)))


def _distal_joint(profile: RigProfile, bone: str) -> str:
    """The written joint that lies on the bone's far part: an end site's holder, else the
    distal joint itself (bvhio does not list end sites)."""
    return next(m for m in profile.bones if m.bone == bone).distal.removesuffix(".end")


@settings(max_examples=8, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(seed=st.integers(0, 10_000), rig=st.sampled_from(RIGS))
def test_bvhio_reads_the_rig_file_with_the_canonical_bone_directions(tmp_path_factory, seed: int, rig: str):
    m = random_motion(n_frames=12, seed=seed)
    profile = builtin_profiles()[rig]
    path = write_rig_bvh(m, tmp_path_factory.mktemp("rig") / "m.bvh", profile)
    frames = [0, 5, 11]
    world = bvhio_world_positions(path, frames)
    assert set(world) == {j.name for j in rig_layout(profile)}
    assert profile.used_joints() <= set(world)
    w = world_from_swim(profile)
    pos = m.positions[frames]
    for bm in profile.bones:
        b = BONE_INDEX[bm.bone]
        ours = (pos[:, b, 1] - pos[:, b, 0]) @ w.T
        theirs = world[_distal_joint(profile, bm.bone)] - world[bm.proximal]
        assert _angle_deg(ours, theirs).max() < 1e-3, bm.bone


@pytest.mark.parametrize("rig", RIGS)
def test_the_rig_file_rests_in_a_standing_t_pose_with_y_up(tmp_path: Path, rig: str):
    profile = builtin_profiles()[rig]
    path = write_rig_bvh(random_motion(n_frames=3), tmp_path / "m.bvh", profile)
    root = bvhio.readAsHierarchy(str(path))
    root.loadRestPose()
    rest = {j.Name: np.array(j.PositionWorld) for j, _, _ in root.layout()}
    maps = {m.bone: m for m in profile.bones}

    def direction(bone: str) -> np.ndarray:
        d = rest[_distal_joint(profile, bone)] - rest[maps[bone].proximal]
        return d / np.linalg.norm(d)

    up, left = np.array([0.0, 1.0, 0.0]), np.array([1.0, 0.0, 0.0])  # facing +Z, +Y up
    for bone, want in (
        ("trunk", up),
        ("head", up),
        ("l_upper_arm", left),
        ("l_forearm", left),
        ("r_forearm", -left),
        ("l_thigh", -up),
        ("r_calf", -up),
        ("l_foot", np.array([0.0, 0.0, 1.0])),
    ):
        np.testing.assert_allclose(direction(bone), want, atol=1e-6, err_msg=bone)  # bvhio: float32


@pytest.mark.parametrize("rig", RIGS)
def test_our_reader_reads_the_rig_file_back_to_the_same_motion(tmp_path: Path, rig: str):
    m = random_motion(n_frames=20, seed=4)
    profile = builtin_profiles()[rig]
    path = write_rig_bvh(m, tmp_path / "m.bvh", profile)
    back = read_motion(path, rig=rig, scale=1.0)
    assert back.rig == rig and not back.unmapped
    # reading maps the rig's world through to_swim; the file's world is W of the swim frame
    turn = profile.to_swim @ world_from_swim(profile)
    ours = m.positions[..., 1, :] - m.positions[..., 0, :]
    theirs = back.positions[..., 1, :] - back.positions[..., 0, :]
    assert _angle_deg(ours @ turn.T, theirs).max() < 1e-3
    np.testing.assert_allclose(back.skeleton.lengths, m.skeleton.lengths, rtol=1e-5)


def test_travel_moves_the_root_forward_at_the_given_speed(tmp_path: Path):
    m = random_motion(n_frames=30, seed=2, fps=30.0)
    profile = builtin_profiles()["mixamo"]
    path = write_rig_bvh(m, tmp_path / "m.bvh", profile, speed=1.5)
    world = bvhio_world_positions(path, [0, 29])
    hips = world["mixamorig:Hips"]
    forward = np.asarray(profile.forward)
    travelled = (hips[1] - hips[0]) @ forward - (m.root[29] - m.root[0]) @ [1.0, 0, 0]
    assert travelled == pytest.approx(1.5 * (m.t[29] - m.t[0]), abs=1e-5)


def test_a_profile_that_cannot_be_written_is_refused():
    prof = builtin_profiles()["cmu-mb"]
    bones = tuple(
        type(b)(b.bone, b.proximal, "Chest" if b.bone == "trunk" else b.distal, b.frame) for b in prof.bones
    )
    broken = RigProfile("broken", bones, prof.up, prof.forward)
    with pytest.raises(RigError, match="trunk ends at 'Chest' but head starts at 'Neck1'"):
        rig_layout(broken)


def test_reconstruct_writes_a_mixamo_file(tmp_path: Path):
    """End to end through the CLI on the demo-sized path: a library, a swim, --rig mixamo."""
    from mocapdb.ingestion import ingest
    from mocapdb.io.recording_files import write_recording
    from mocapdb.signals.simulate import simulate
    from mocapdb.synth.library import random_subject, write_library
    from mocapdb.synth.swimmer import synthesize

    for e in write_library(tmp_path / "ground", subjects=1, seconds=10, seed=1):
        ingest(tmp_path / "lib", [tmp_path / "ground" / e["bvh"]], e["condition"], e["subject"])
    swim = synthesize(random_subject("crawl", seed=8), "underwater", seconds=10, seed=8).motion
    rec = write_recording(simulate(swim, seed=8), tmp_path / "swim.parquet")
    out = tmp_path / "swim_mixamo.bvh"
    canonical = tmp_path / "swim.bvh"
    for target, extra in ((out, ["--rig", "mixamo"]), (canonical, [])):
        proc = run_cli("reconstruct", str(tmp_path / "lib"), str(rec), "--out", str(target), *extra)
        assert proc.returncode == 0, proc.stderr
    a = read_motion(canonical)
    b = read_motion(out, rig="mixamo", scale=1.0)
    turn = builtin_profiles()["mixamo"].to_swim @ world_from_swim(builtin_profiles()["mixamo"])
    da = (a.positions[..., 1, :] - a.positions[..., 0, :]) @ turn.T
    db = b.positions[..., 1, :] - b.positions[..., 0, :]
    assert _angle_deg(da, db).max() < 1e-2
    bad = run_cli("reconstruct", str(tmp_path / "lib"), str(rec), "--out", str(out), "--rig", "nope")
    assert bad.returncode == 2 and "unknown rig 'nope'" in bad.stderr and len(bad.stderr.splitlines()) == 1


def _largest_step(path: Path) -> tuple[float, int]:
    """The largest change of any rotation channel between consecutive frames of a BVH
    file (deg), and how many changes exceed 90°."""
    from mocapdb.io.bvh import read_bvh

    b = read_bvh(path)
    cols = [
        b.channel_starts[j] + c
        for j, cs in enumerate(b.channels)
        for c, n in enumerate(cs)
        if "rotation" in n
    ]
    step = np.abs(np.diff(b.values[:, cols], axis=0))
    return float(step.max()), int((step > 90).sum())


@pytest.fixture(scope="module")
def crawls(tmp_path_factory) -> dict:
    """A library and two recordings: a synthetic crawl and, with the shared data, the real
    CMU crawl 126_11 (mimed lying) with its sensors simulated."""
    from mocapdb.ingestion import ingest
    from mocapdb.io.recording_files import write_recording
    from mocapdb.signals.simulate import simulate
    from mocapdb.synth.library import random_subject, write_library
    from mocapdb.synth.swimmer import synthesize

    d = tmp_path_factory.mktemp("crawls")
    for e in write_library(d / "ground", subjects=2, seconds=12, seed=3):
        ingest(d / "lib", [d / "ground" / e["bvh"]], e["condition"], e["subject"])
    swim = synthesize(random_subject("crawl", seed=12), "underwater", seconds=12, seed=12).motion
    out = {"lib": d / "lib", "synthetic": write_recording(simulate(swim, seed=2), d / "swim.parquet")}
    real = Path(__file__).resolve().parents[2] / "shared" / "data" / "bvh-cmu126" / "126_11_first_half.bvh"
    if real.exists():
        out["real"] = write_recording(simulate(read_motion(real), "waa006", seed=1), d / "cmu.parquet")
    return out


@pytest.mark.parametrize("take", ["synthetic", "real"])
@pytest.mark.parametrize("rig", ["mocapdb", *RIGS])
def test_no_rotation_channel_flips_between_frames(crawls, tmp_path: Path, take: str, rig: str):
    """A horizontal body on every rig: no Euler channel jumps by more than 90° from one
    frame to the next (the root of a standing rig used to sit at its order's lock and flip
    180° on most strokes), and the file still reads back to the same bone directions."""
    if take not in crawls:
        pytest.skip("real data not present: ../shared/data/bvh-cmu126")
    out = tmp_path / "swim.bvh"
    proc = run_cli("reconstruct", crawls["lib"], crawls[take], "--out", out, "--rig", rig)
    assert proc.returncode == 0, proc.stderr
    largest, flips = _largest_step(out)
    assert flips == 0, f"{flips} steps over 90°, the largest {largest:.1f}°"
    if rig != "mocapdb":
        canonical = tmp_path / "canonical.bvh"
        assert run_cli("reconstruct", crawls["lib"], crawls[take], "--out", canonical).returncode == 0
        a, b = read_motion(canonical), read_motion(out, rig=rig, scale=1.0)
        turn = builtin_profiles()[rig].to_swim @ world_from_swim(builtin_profiles()[rig])
        da = (a.positions[..., 1, :] - a.positions[..., 0, :]) @ turn.T
        db = b.positions[..., 1, :] - b.positions[..., 0, :]
        assert _angle_deg(da, db).max() < 1e-2


def test_a_distance_per_stroke_the_laps_contradict_is_said(crawls, tmp_path: Path):
    """With a pool length the laps give a distance per stroke; a --distance-per-stroke far
    from it is one warning naming both (the root would travel a distance the laps deny),
    one near it none."""
    import json

    args = (
        "reconstruct",
        crawls["lib"],
        crawls["synthetic"],
        "--out",
        tmp_path / "s.bvh",
        "--pool-length",
        "25",
    )
    proc = run_cli(*args, "--json")
    assert proc.returncode == 0, proc.stderr
    laps = [lap["distance_per_stroke_m"] for lap in json.loads(proc.stdout)["report"]["laps"]]
    assert laps and all(laps)
    near = run_cli(*args, "--distance-per-stroke", f"{np.median(laps) * 1.1:.3f}")
    assert near.returncode == 0 and "one of the two is wrong" not in near.stderr
    far = run_cli(*args, "--distance-per-stroke", f"{np.median(laps) * 2:.3f}")
    assert far.returncode == 0
    said = [line for line in far.stderr.splitlines() if "one of the two is wrong" in line]
    assert len(said) == 1 and "m a stroke" in said[0], far.stderr


def test_mixamo_is_written_with_its_whole_chain_and_the_roll_spread_up_the_spine(tmp_path: Path):
    """A Mixamo character's spine, shoulders and toes move: the file has Mixamo's whole
    chain; the chest (Spine2) carries the trunk's rotation, the hips half its roll about
    its long axis and each spine joint a further sixth; shoulders move with the chest."""
    from mocapdb.core.rotations import matrix_to_quat, quat_angle, quat_mul, quat_twist_angle
    from mocapdb.io.bvh import read_bvh
    from mocapdb.io.motion import rig_forward_kinematics

    m = random_motion(n_frames=30, seed=11)
    profile = builtin_profiles()["mixamo"]
    bvh = read_bvh(write_rig_bvh(m, tmp_path / "m.bvh", profile))
    chain = ["Hips", "Spine", "Spine1", "Spine2", "Neck", "Head", "LeftShoulder", "LeftArm", "LeftToeBase"]
    assert all(f"mixamorig:{j}" in bvh.names for j in chain)
    rot, _, _ = rig_forward_kinematics(bvh)
    at = {n: rot[:, i] for i, n in enumerate(bvh.names)}
    w, t = matrix_to_quat(world_from_swim(profile)), matrix_to_quat(profile.to_swim)
    trunk = quat_mul(quat_mul(w, m.bone("trunk")), t)  # the trunk's rotation in the file's world
    assert quat_angle(at["mixamorig:Spine2"], trunk).max() < 1e-6
    assert quat_angle(at["mixamorig:LeftShoulder"], trunk).max() < 1e-6
    roll = np.abs(quat_twist_angle(m.bone("trunk"), [1.0, 0.0, 0.0]))
    for joint, left in (("Hips", 0.5), ("Spine", 1 / 3), ("Spine1", 1 / 6)):
        np.testing.assert_allclose(quat_angle(at[f"mixamorig:{joint}"], trunk), left * roll, atol=1e-6)
    # read back, the trunk is the chest's: the same motion
    back = read_motion(tmp_path / "m.bvh", rig="mixamo", scale=1.0)
    assert not back.unmapped
    turn = profile.to_swim @ world_from_swim(profile)
    assert quat_angle(back.bone("trunk"), quat_mul(matrix_to_quat(turn), m.bone("trunk"))).max() < 1e-5
    d = lambda mo: mo.positions[..., 1, :] - mo.positions[..., 0, :]  # noqa: E731
    assert _angle_deg(d(m) @ turn.T, d(back)).max() < 1e-3
