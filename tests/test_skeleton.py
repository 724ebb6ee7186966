"""The canonical skeleton, swim-frame conventions, FK and rig profiles."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from mocapdb.core.errors import RigError
from mocapdb.core.rotations import quat_exp, quat_identity
from mocapdb.core.skeleton import (
    BONE_INDEX,
    BONES,
    PARENTS,
    Motion,
    Skeleton,
    axes_to_swim,
    builtin_profiles,
    detect_profile,
    forward_kinematics,
    load_profile,
)


def test_rest_pose_is_a_prone_t_pose_in_the_swim_frame():
    sk = Skeleton.from_height(1.75)
    pos = sk.rest_positions()  # (14, 2, 3)
    d = pos[:, 1] - pos[:, 0]
    unit = d / np.linalg.norm(d, axis=-1, keepdims=True)
    b = BONE_INDEX
    np.testing.assert_allclose(pos[b["trunk"], 0], 0.0)  # root at the origin
    np.testing.assert_allclose(unit[b["head"]], [1, 0, 0])  # head towards +X
    for side, sign in (("l", -1), ("r", 1)):
        for part in ("upper_arm", "forearm", "hand"):
            np.testing.assert_allclose(unit[b[f"{side}_{part}"]], [0, 0, sign])
        for part in ("thigh", "calf"):
            np.testing.assert_allclose(unit[b[f"{side}_{part}"]], [-1, 0, 0])  # legs along -X
        np.testing.assert_allclose(unit[b[f"{side}_foot"]], [0, -1, 0])  # towards the face side
    # chained joints meet: the elbow is the upper arm's distal and the forearm's proximal
    for child, parent in enumerate(PARENTS):
        if parent > 0:
            np.testing.assert_allclose(pos[child, 0], pos[parent, 1], atol=1e-12)
    assert sk.height == pytest.approx(1.75 * (0.285 + 0.17 + 0.245 + 0.246))


def test_fk_known_answer_trunk_pitched_up_and_forearm_bent():
    sk = Skeleton.from_height(1.8)
    q = quat_identity((1, 14))
    q[0, BONE_INDEX["trunk"]] = quat_exp([0, 0, np.pi / 2])  # +X -> +Y: trunk upright
    q[0, BONE_INDEX["head"]] = q[0, BONE_INDEX["trunk"]]
    q[0, BONE_INDEX["r_forearm"]] = quat_exp([0, np.pi / 2, 0])  # +Z -> +X
    pos = forward_kinematics(q, sk)[0]
    lt = sk.lengths[BONE_INDEX["trunk"]]
    np.testing.assert_allclose(pos[BONE_INDEX["trunk"], 1], [0, lt, 0], atol=1e-12)
    elbow = pos[BONE_INDEX["r_forearm"], 0]
    np.testing.assert_allclose(
        pos[BONE_INDEX["r_forearm"], 1],
        elbow + np.array([sk.lengths[BONE_INDEX["r_forearm"]], 0, 0]),
        atol=1e-12,
    )
    # the shoulder rides on the trunk: its rest offset (x, 0, z) rotated by +90° about Z
    off = sk.offsets[BONE_INDEX["r_upper_arm"]]
    np.testing.assert_allclose(pos[BONE_INDEX["r_upper_arm"], 0], [-off[1], off[0], off[2]], atol=1e-12)


def test_fk_vectorised_over_frames_and_root():
    sk = Skeleton.from_height(1.7)
    rng = np.random.default_rng(1)
    q = quat_exp(rng.normal(size=(7, 14, 3)))
    root = rng.normal(size=(7, 3))
    many = forward_kinematics(q, sk, root)
    one = np.stack([forward_kinematics(q[i], sk, root[i]) for i in range(7)])
    np.testing.assert_allclose(many, one, atol=1e-12)
    # bone lengths are preserved by every pose
    np.testing.assert_allclose(
        np.linalg.norm(many[..., 1, :] - many[..., 0, :], axis=-1),
        np.broadcast_to(sk.lengths, (7, 14)),
    )


def test_standing_rig_axes_map_to_swim_frame():
    m = axes_to_swim([0, 1, 0], [0, 0, 1])  # Y up, facing +Z
    np.testing.assert_allclose(m @ [0, 1, 0], [1, 0, 0], atol=1e-12)  # up -> +X
    np.testing.assert_allclose(m @ [0, 0, 1], [0, -1, 0], atol=1e-12)  # forward -> -Y
    np.testing.assert_allclose(m @ [1, 0, 0], [0, 0, -1], atol=1e-12)  # rig left (+X) -> -Z (left arm)
    assert np.linalg.det(m) == pytest.approx(1.0)
    np.testing.assert_allclose(axes_to_swim([1, 0, 0], [0, -1, 0]), np.eye(3), atol=1e-12)


def test_skeleton_and_motion_validation():
    with pytest.raises(ValueError, match="positive"):
        Skeleton(np.zeros(14), np.zeros((14, 3)))
    with pytest.raises(ValueError, match=r"\(14,\)"):
        Skeleton(np.ones(3), np.zeros((14, 3)))
    sk = Skeleton.from_height(1.7)
    with pytest.raises(ValueError, match="increasing"):
        Motion(np.array([0.0, 0.0]), quat_identity((2, 14)), sk, np.zeros((2, 3)), 30.0)
    bad = quat_identity((1, 14))
    bad[0, 3] = np.nan
    with pytest.raises(ValueError, match="finite"):
        Motion(np.zeros(1), bad, sk, np.zeros((1, 3)), 30.0)
    with pytest.raises(ValueError, match="height"):
        Skeleton.from_height(12.0)


def test_builtin_profiles_cover_all_bones():
    profiles = builtin_profiles()
    assert set(profiles) == {"cmu-mb", "cmu-3dsmax", "mixamo", "mocapdb"}
    for prof in profiles.values():
        assert tuple(m.bone for m in prof.bones) == BONES


def test_detect_profile_by_joint_names_and_error_lists_unmapped_bones():
    mocapdb_rig = builtin_profiles()["mocapdb"]
    names = sorted(
        mocapdb_rig.used_joints() | {f"{b}.end" for b in ("head", "l_hand", "r_hand", "l_foot", "r_foot")}
    )
    assert detect_profile(names).name == "mocapdb"
    with pytest.raises(RigError, match=r"unknown rig.*closest is 'mocapdb'.*l_foot \(needs l_foot.end\)"):
        detect_profile([n for n in names if n != "l_foot.end"], where="x.bvh")


def test_user_profile_from_toml(tmp_path: Path):
    text = Path(__file__).resolve().parents[1].joinpath("mocapdb", "io", "rigs", "mocapdb.toml").read_text()
    path = tmp_path / "mine.toml"
    path.write_text(text.replace('name = "mocapdb"', 'name = "mine"'))
    assert load_profile(path).name == "mine"


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("name = [", "not a valid TOML"),
        ('name = "x"\n', r"\[bones\] table"),
        ('name = "x"\n[bones]\ntrunk = { from = "a", to = "b" }\n', "missing bones: head"),
        ('name = "x"\n[bones]\nspleen = { from = "a", to = "b" }\n', "unknown bone 'spleen'"),
        ('name = "x"\nup = "+Q"\n[bones]\n', "up must be an axis"),
    ],
)
def test_bad_profiles_name_the_file(tmp_path: Path, text: str, message: str):
    path = tmp_path / "bad.toml"
    path.write_text(text)
    with pytest.raises(RigError, match=message) as info:
        load_profile(path)
    assert str(path) in str(info.value)
