"""BVH reading, FK, canonical mapping, writing, and every bad input we handle."""

from __future__ import annotations

import warnings
from pathlib import Path

import bvhio
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import mocapdb
from mocapdb.core.errors import BVHError, RigError
from mocapdb.core.rotations import quat_angle, quat_apply
from mocapdb.core.skeleton import BONE_INDEX, REST_DIRECTIONS, Motion
from mocapdb.io.bvh import read_bvh
from mocapdb.io.bvh_writer import write_bvh
from mocapdb.io.motion import UNITS, read_motion, rig_forward_kinematics

from .conftest import CMU131, TINY_RIG, need_data, random_motion, run_cli


def bvhio_world_positions(path: Path, frames: list[int]) -> dict[str, np.ndarray]:
    """World joint positions by bvhio's own hierarchy (the naive path), per joint name."""
    root = bvhio.readAsHierarchy(str(path))
    layout = [j for j, _, _ in root.layout()]
    out = {j.Name: np.empty((len(frames), 3)) for j in layout}
    for i, f in enumerate(frames):
        root.loadPose(f)
        for j in layout:
            out[j.Name][i] = np.array(j.PositionWorld)
    return out


# ----------------------------------------------------------------------- round trips


@settings(max_examples=15, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(seed=st.integers(0, 10_000), fps=st.sampled_from([24.0, 30.0, 120.0, 333.0]))
def test_write_then_read_gives_the_same_global_rotations(tmp_path_factory, seed, fps):
    m = random_motion(n_frames=40, seed=seed, fps=fps)
    path = write_bvh(m, tmp_path_factory.mktemp("rt") / "m.bvh")
    back = read_motion(path)
    assert back.rig == "mocapdb"
    assert back.scale == 1.0
    assert back.fps == pytest.approx(fps, rel=1e-6)
    assert quat_angle(m.rotations, back.rotations).max() < 1e-4
    np.testing.assert_allclose(back.root, m.root, atol=1e-5)
    np.testing.assert_allclose(back.skeleton.lengths, m.skeleton.lengths, atol=1e-5)
    np.testing.assert_allclose(back.positions, m.positions, atol=1e-4)


def test_written_file_is_read_by_bvhio_with_matching_positions(tmp_path: Path, motion: Motion):
    path = write_bvh(motion, tmp_path / "m.bvh")
    frames = [0, 17, motion.n_frames - 1]
    world = bvhio_world_positions(path, frames)
    ours = motion.positions[frames] + motion.root[frames, None, None, :]
    for b in ("l_forearm", "r_calf", "head"):
        np.testing.assert_allclose(world[b], ours[:, BONE_INDEX[b], 0], atol=1e-5)


@pytest.mark.parametrize("unit", ["cm", "mm", "in"])
def test_units_are_detected_and_scaled_to_metres(tmp_path: Path, motion: Motion, unit: str):
    s = UNITS[unit]
    big = Motion(motion.t, motion.rotations, motion.skeleton.scaled(1 / s), motion.root / s, motion.fps)
    path = write_bvh(big, tmp_path / f"m_{unit}.bvh", precision=8)
    back = read_motion(path)
    assert back.scale == pytest.approx(s)
    np.testing.assert_allclose(back.skeleton.lengths, motion.skeleton.lengths, rtol=1e-6)
    np.testing.assert_allclose(back.root, motion.root, atol=1e-6)
    # a declared unit wins over detection
    assert read_motion(path, scale=unit).scale == pytest.approx(s)
    assert read_motion(path, scale=2 * s).skeleton.lengths[0] == pytest.approx(2 * motion.skeleton.lengths[0])


ROT = ["Xrotation", "Yrotation", "Zrotation"]


def tiny_rig_text(orders: list[tuple[str, ...]], values: np.ndarray, frame_time: float = 0.01) -> str:
    head = TINY_RIG.split("MOTION")[0].splitlines()
    rot_lines = [i for i, ln in enumerate(head) if "CHANNELS" in ln]
    for i, order in zip(rot_lines, orders, strict=True):
        pos = "Xposition Yposition Zposition " if "CHANNELS 6" in head[i] else ""
        n = 6 if pos else 3
        head[i] = f"  CHANNELS {n} {pos}{' '.join(order)}"
    rows = "\n".join(" ".join(f"{x:.6f}" for x in row) for row in values)
    return "\n".join(head) + f"\nMOTION\nFrames: {len(values)}\nFrame Time: {frame_time}\n{rows}\n"


@settings(max_examples=20, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(
    orders=st.lists(st.permutations(ROT), min_size=3, max_size=3),
    seed=st.integers(0, 1000),
)
def test_fk_matches_bvhio_for_any_channel_order(tmp_path_factory, orders, seed):
    rng = np.random.default_rng(seed)
    values = rng.uniform(-180, 180, size=(4, 12))
    values[:, :3] = rng.normal(size=(4, 3)) * 10
    path = tmp_path_factory.mktemp("orders") / "t.bvh"
    path.write_text(tiny_rig_text([tuple(o) for o in orders], values))
    bvh = read_bvh(path)
    _, pos, ends = rig_forward_kinematics(bvh)
    world = bvhio_world_positions(path, list(range(4)))
    for j, name in enumerate(bvh.names):
        np.testing.assert_allclose(pos[:, j], world[name], atol=1e-4)
    assert np.all(np.isfinite(ends[:, 1])) and np.all(np.isnan(ends[:, 0]))


def test_frame_rate_comes_from_frame_time(tiny_rig: Path):
    bvh = read_bvh(tiny_rig)
    assert bvh.fps == pytest.approx(30.0, rel=1e-4)
    assert bvh.n_frames == 3
    assert bvh.values[2, 4] == 20.0


# ------------------------------------------------------------------------- bad input


def good_text(tmp_path: Path) -> str:
    return write_bvh(random_motion(5), tmp_path / "good.bvh").read_text()


def _replace_data_line(text: str, index: int, new: str) -> str:
    lines = text.splitlines()
    start = next(i for i, ln in enumerate(lines) if ln.startswith("Frame Time")) + 1
    lines[start + index] = new
    return "\n".join(lines) + "\n"


def _bad_cases(text: str) -> dict[str, tuple[str, str]]:
    lines = text.splitlines()
    data_start = next(i for i, ln in enumerate(lines) if ln.startswith("Frame Time")) + 1
    first = lines[data_start].split()
    hier_end = next(i for i, ln in enumerate(lines) if ln == "MOTION")
    return {
        "truncated": (
            "\n".join(lines[:-2]) + "\n",
            r"truncated file: 'Frames: 5' declared but only 3",
        ),
        "extra_lines": (text + lines[-1] + "\n", "declared but 6 motion lines"),
        "too_few": (
            _replace_data_line(text, 1, " ".join(first[:-1])),
            "frame 1 has too few numbers: 44, expected 45",
        ),
        "too_many": (
            _replace_data_line(text, 2, " ".join([*first, "1.0"])),
            "frame 2 has too many numbers: 46",
        ),
        "non_numeric": (
            _replace_data_line(text, 3, " ".join(["abc", *first[1:]])),
            "non-numeric value 'abc' in frame 3",
        ),
        "nan": (
            _replace_data_line(text, 0, " ".join(["nan", *first[1:]])),
            "non-finite value nan in frame 0",
        ),
        "inf": (
            _replace_data_line(text, 4, " ".join([*first[:-1], "inf"])),
            "non-finite value inf in frame 4",
        ),
        "channel_count": (
            text.replace("CHANNELS 3 Zrotation", "CHANNELS 4 Zrotation", 1),
            "Channel count mismatch",
        ),
        "unknown_channel": (
            text.replace("CHANNELS 3 Zrotation", "CHANNELS 3 Wrotation", 1),
            "unknown channel 'Wrotation'",
        ),
        "empty": ("", "empty file"),
        "blank": ("\n  \n\n", "empty file"),
        "not_bvh": ("name,value\n1,2\n", "does not start with HIERARCHY"),
        "truncated_hierarchy": ("\n".join(lines[: hier_end // 2]) + "\n", "no MOTION section"),
        "unbalanced": (text.replace("}\n", "\n", 1), "unbalanced braces"),
        "no_frames_line": ("\n".join(lines[: hier_end + 1]) + "\n", "lacks 'Frames:'"),
        "bad_frame_count": (
            text.replace("Frames: 5", "Frames: five"),
            "frame count 'five' is not an integer",
        ),
        "zero_frames": (text.replace("Frames: 5", "Frames: 0"), "frame count must be at least 1"),
        "bad_frame_time": (
            text.replace("Frame Time: ", "Frame Time: -"),
            "frame time must be a positive",
        ),
    }


CASES = [
    "truncated",
    "extra_lines",
    "too_few",
    "too_many",
    "non_numeric",
    "nan",
    "inf",
    "channel_count",
    "unknown_channel",
    "empty",
    "blank",
    "not_bvh",
    "truncated_hierarchy",
    "unbalanced",
    "no_frames_line",
    "bad_frame_count",
    "zero_frames",
    "bad_frame_time",
]


@pytest.mark.timeout(20)
@pytest.mark.parametrize("case", CASES)
def test_bad_bvh_gives_one_clear_error_naming_the_file(tmp_path: Path, case: str):
    text, message = _bad_cases(good_text(tmp_path))[case]
    path = tmp_path / f"{case}.bvh"
    path.write_text(text)
    with pytest.raises(BVHError, match=message) as info:
        read_motion(path)
    assert str(path) in str(info.value)
    assert "\n" not in str(info.value)


def test_a_motion_section_without_lines_is_one_line_on_stderr(tmp_path: Path):
    """Cut right after ``Frame Time``: refused as truncated, without numpy's warning about
    empty input beside the error (found by the fuzz test of tests/test_faults.py)."""
    lines = good_text(tmp_path).splitlines()
    path = tmp_path / "no_lines.bvh"
    path.write_text(
        "\n".join(lines[: next(i for i, ln in enumerate(lines) if ln.startswith("Frame Time")) + 1])
    )
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        with pytest.raises(BVHError, match="'Frames: 5' declared but only 0 motion lines"):
            read_bvh(path)
    p = run_cli("info", path)
    assert p.returncode == 2 and p.stderr.count("\n") == 1 and "declared but only 0" in p.stderr


def test_binary_file_and_missing_file_and_directory(tmp_path: Path):
    binary = tmp_path / "x.bvh"
    binary.write_bytes(b"HIERARCHY\x00\x01\x02")
    with pytest.raises(BVHError, match="binary"):
        read_bvh(binary)
    with pytest.raises(BVHError, match="file not found"):
        read_bvh(tmp_path / "absent.bvh")
    with pytest.raises(BVHError, match="directory"):
        read_bvh(tmp_path)


def test_unknown_rig_lists_unmapped_bones(tiny_rig: Path):
    with pytest.raises(RigError, match=r"unknown rig: no profile fits; closest is .*trunk \(needs") as info:
        read_motion(tiny_rig)
    assert str(tiny_rig) in str(info.value)
    with pytest.raises(RigError, match="unknown rig 'nope'"):
        read_motion(tiny_rig, rig="nope")


@pytest.mark.timeout(60)
def test_large_truncated_file_fails_fast(tmp_path: Path):
    m = random_motion(20_000, seed=3)
    text = write_bvh(m, tmp_path / "big.bvh").read_text()
    cut = tmp_path / "cut.bvh"
    cut.write_text(text[: len(text) // 2].rsplit("\n", 1)[0] + "\n")
    assert cut.stat().st_size > 3_000_000
    with pytest.raises(BVHError, match="truncated file"):
        read_bvh(cut)


def test_user_rig_profile_maps_a_renamed_skeleton(tmp_path: Path, motion: Motion):
    text = write_bvh(motion, tmp_path / "m.bvh").read_text()
    for b in reversed(mocapdb.BONES):  # longest names first so l_forearm is not hit by "arm"
        text = text.replace(f" {b}\n", f" X_{b}\n")
    renamed = tmp_path / "renamed.bvh"
    renamed.write_text(text)
    with pytest.raises(RigError, match="unknown rig"):
        read_motion(renamed)
    prof = Path(mocapdb.__file__).parent.joinpath("io", "rigs", "mocapdb.toml").read_text()
    for b in mocapdb.BONES:
        prof = prof.replace(f'"{b}"', f'"X_{b}"').replace(f'"{b}.end"', f'"X_{b}.end"')
    toml = tmp_path / "renamed.toml"
    toml.write_text(prof.replace('name = "mocapdb"', 'name = "renamed"'))
    back = read_motion(renamed, rig=str(toml))
    assert back.rig == "renamed"
    assert quat_angle(back.rotations, motion.rotations).max() < 1e-4


# ------------------------------------------------------------------------- real data


@pytest.mark.parametrize("name", ["131_01.bvh", "131_02.bvh", "scaled_131_01.bvh"])
def test_real_cmu_files_load_as_3dsmax(name: str):
    m = read_motion(need_data(CMU131) / name)
    assert m.rig == "cmu-3dsmax"
    assert m.fps == pytest.approx(120.0, rel=1e-3)
    assert 1.0 < m.skeleton.height < 2.0
    assert "LeftCollar" in m.unmapped


def test_scaled_and_unscaled_cmu_agree():
    a = read_motion(need_data(CMU131) / "131_01.bvh")
    b = read_motion(CMU131 / "scaled_131_01.bvh")
    assert a.scale == pytest.approx(0.0254 / 0.45)
    assert b.scale == 1.0
    n = min(a.n_frames, b.n_frames)
    da = quat_apply(a.rotations[:n], REST_DIRECTIONS)
    db = quat_apply(b.rotations[:n], REST_DIRECTIONS)
    angle = np.arccos(np.clip(np.sum(da * db, axis=-1), -1, 1))
    assert angle.max() < 1e-4  # radians: bone directions agree
    raw_a = read_motion(CMU131 / "131_01.bvh", scale=1.0).skeleton.lengths
    # lengths differ only by the scale factor (the scaled file rounds to 6 decimals)
    np.testing.assert_allclose(b.skeleton.lengths / raw_a, a.scale, rtol=5e-5)


@pytest.mark.parametrize("name", ["scaled_131_01.bvh", "131_01.bvh"])
def test_rig_fk_agrees_with_bvhio_world_positions(name: str):
    path = need_data(CMU131) / name
    bvh = read_bvh(path)
    scale = 1.0 if name.startswith("scaled") else 0.0254 / 0.45
    _, pos, _ = rig_forward_kinematics(bvh, scale)
    frames = [0, 250, 600, bvh.n_frames - 1]
    world = bvhio_world_positions(path, frames)
    for j, joint in enumerate(bvh.names):
        np.testing.assert_allclose(pos[frames, j], world[joint] * scale, atol=1e-4)


def test_canonical_bones_point_where_the_rig_puts_them():
    path = need_data(CMU131) / "scaled_131_01.bvh"
    m = read_motion(path)
    bvh = read_bvh(path)
    _, pos, _ = rig_forward_kinematics(bvh)
    to_swim = mocapdb.core.skeleton.builtin_profiles()["cmu-3dsmax"].to_swim
    rig = {j: pos[:, bvh.names.index(j)] @ to_swim.T for j in bvh.names}
    world = m.positions + m.root[:, None, None, :]
    # every bone vector (proximal -> distal) is the rig's, exactly
    pairs = {
        "l_forearm": ("LeftElbow", "LeftWrist"),
        "r_calf": ("RightKnee", "RightAnkle"),
        "l_upper_arm": ("LeftShoulder", "LeftElbow"),
    }
    for bone, (a, b) in pairs.items():
        vec = world[:, BONE_INDEX[bone], 1] - world[:, BONE_INDEX[bone], 0]
        np.testing.assert_allclose(vec, rig[b] - rig[a], atol=1e-6)
    # the trunk spans several rig joints: its direction is exact, its length the zero pose's
    neck = rig["Neck"] - rig["Hips"]
    trunk = world[:, BONE_INDEX["trunk"], 1] - world[:, BONE_INDEX["trunk"], 0]
    cos = np.sum(neck * trunk, axis=-1) / np.linalg.norm(neck, axis=-1) / np.linalg.norm(trunk, axis=-1)
    assert np.arccos(np.clip(cos, -1, 1)).max() < 1e-6
    np.testing.assert_allclose(world[:, BONE_INDEX["trunk"], 1], rig["Neck"], atol=5e-3)
    # shoulders and hips ride rigidly on the trunk, so joints further out are off by the
    # rig's clavicle and pelvis motion (a few cm in this walk)
    wrist = np.linalg.norm(world[:, BONE_INDEX["l_forearm"], 1] - rig["LeftWrist"], axis=-1)
    assert wrist.max() < 0.06


def test_synthetic_motion_on_cmu_mb_hierarchy_loads_as_that_rig(tmp_path: Path):
    text = (need_data(CMU131) / "cmu-mb-hierarchy.txt").read_text()
    hierarchy = text[: text.index("MOTION")]
    n_channels = sum(int(ln.split()[1]) for ln in hierarchy.splitlines() if "CHANNELS" in ln)
    rng = np.random.default_rng(7)
    t = np.arange(60) / 120.0
    values = 20 * np.sin(2 * np.pi * 1.5 * t[:, None] + rng.uniform(0, 6, n_channels))
    values[:, :3] = [0, 17, 0]
    body = "\n".join(" ".join(f"{x:.4f}" for x in row) for row in values)
    path = tmp_path / "mb.bvh"
    path.write_text(f"{hierarchy.rstrip()}\nMOTION\nFrames: 60\nFrame Time: 0.0083333\n{body}\n")
    m = read_motion(path)
    assert m.rig == "cmu-mb"
    assert m.scale == pytest.approx(0.0254 / 0.45)
    assert m.n_frames == 60
    # the MB zero pose is a T-pose: with every channel zero the canonical pose is the rest pose
    zero = tmp_path / "zero.bvh"
    zero.write_text(
        f"{hierarchy.rstrip()}\nMOTION\nFrames: 1\nFrame Time: 0.0083333\n"
        + " ".join(["0"] * n_channels)
        + "\n"
    )
    z = read_motion(zero)
    for bone in ("l_upper_arm", "r_forearm", "l_thigh", "r_calf"):
        d = quat_apply(z.rotations[0, BONE_INDEX[bone]], REST_DIRECTIONS[BONE_INDEX[bone]])
        expected = z.positions[0, BONE_INDEX[bone], 1] - z.positions[0, BONE_INDEX[bone], 0]
        np.testing.assert_allclose(d, expected / np.linalg.norm(expected), atol=1e-9)
        assert np.dot(d, REST_DIRECTIONS[BONE_INDEX[bone]]) > 0.9  # close to the canonical T-pose


@settings(max_examples=30, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(
    seps=st.lists(st.sampled_from([" ", "  ", "\t", " \t ", "   "]), min_size=1, max_size=4),
    end=st.sampled_from(["\n", "\r\n", "\r"]),
    blank=st.booleans(),
    trailing=st.sampled_from(["", " ", "\t", "  "]),
)
def test_motion_numbers_parse_alike_whatever_the_whitespace(tmp_path_factory, seps, end, blank, trailing):
    """The C parser reads what a token-by-token reading of the same text gives: any run of
    spaces and tabs, any line end, blank lines between frames, trailing blanks."""
    m = random_motion(n_frames=7, seed=len(seps))
    text = write_bvh(m, tmp_path_factory.mktemp("ws") / "m.bvh").read_text()
    head, motion = text.split("MOTION\n", 1)
    lines = motion.rstrip("\n").split("\n")
    rows = [seps[i % len(seps)].join(line.split()) + trailing for i, line in enumerate(lines[2:])]
    body = ("\n\n" if blank else "\n").join(rows)
    mangled = (head + "MOTION\n" + "\n".join(lines[:2]) + "\n" + body + "\n").replace("\n", end)
    path = tmp_path_factory.mktemp("ws") / "mangled.bvh"
    path.write_bytes(mangled.encode())
    got = read_bvh(path).values
    want = np.array([[float(x) for x in line.split()] for line in lines[2:]])
    np.testing.assert_array_equal(got, want)
