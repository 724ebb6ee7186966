"""OpenSim markers out (``reconstruct --out swim.trc``, ``Reconstruction.to_trc``): the
header OpenSim reads (``PathFileType 4``, rates, frame and marker counts, units), and each
marker where the BVH written from the same reconstruction puts its joint."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from mocapdb.core.skeleton import BONE_INDEX
from mocapdb.io.motion import read_motion
from mocapdb.io.trc import MARKERS

from .conftest import run_cli
from .test_retarget import crawls  # noqa: F401  (a library and a synthetic crawl)


def read_trc(path: Path) -> tuple[dict, list[str], np.ndarray]:
    """The header's fields, the marker names and the data rows (frames, 2 + 3 · markers)."""
    lines = path.read_text().split("\n")
    assert lines[0].split("\t")[:2] == ["PathFileType", "4"]
    header = dict(zip(lines[1].split("\t"), lines[2].split("\t"), strict=True))
    names = [n for n in lines[3].split("\t")[2:] if n]
    assert lines[4].split("\t")[2:5] == ["X1", "Y1", "Z1"]
    data = np.loadtxt(path, skiprows=6, delimiter="\t", ndmin=2)
    return header, names, data


def test_the_markers_are_at_the_bvh_joints(crawls, tmp_path: Path):  # noqa: F811
    for name in ("s.trc", "s.bvh"):
        proc = run_cli("reconstruct", crawls["lib"], crawls["synthetic"], "--out", tmp_path / name)
        assert proc.returncode == 0, proc.stderr
    header, names, data = read_trc(tmp_path / "s.trc")
    bvh = read_motion(tmp_path / "s.bvh")
    assert names == list(MARKERS) and int(header["NumMarkers"]) == len(MARKERS)
    assert int(header["NumFrames"]) == bvh.n_frames == data.shape[0] and header["Units"] == "m"
    assert abs(float(header["DataRate"]) - bvh.fps) < 1e-3
    assert (data[:, 0] == np.arange(1, bvh.n_frames + 1)).all()
    np.testing.assert_allclose(data[:, 1], bvh.t - bvh.t[0] + data[0, 1], atol=1e-5)
    joints = bvh.positions + bvh.root[:, None, None]
    for m, (bone, end) in enumerate(MARKERS.values()):
        np.testing.assert_allclose(
            data[:, 2 + 3 * m : 5 + 3 * m], joints[:, BONE_INDEX[bone], end], atol=2e-5
        )


def test_a_reconstruction_writes_trc_from_python(crawls, tmp_path: Path):  # noqa: F811
    from mocapdb.io.recording_files import read_recording
    from mocapdb.query import Library

    res = Library(crawls["lib"]).reconstruct(read_recording(crawls["synthetic"]))
    _, _, data = read_trc(res.to_trc(tmp_path / "s.trc"))
    wrist = list(MARKERS).index("L_WRIST")
    np.testing.assert_allclose(
        data[:, 2 + 3 * wrist : 5 + 3 * wrist], res.motion.positions[:, BONE_INDEX["l_hand"], 0], atol=1e-5
    )


def test_a_trc_on_a_rig_is_refused(crawls, tmp_path: Path):  # noqa: F811
    proc = run_cli(
        "reconstruct", crawls["lib"], crawls["synthetic"], "--out", tmp_path / "s.trc", "--rig", "mixamo"
    )
    assert proc.returncode == 2 and "leave out --rig" in proc.stderr and list(tmp_path.iterdir()) == []


def test_joint_angles_of_known_poses():
    """The rest pose (prone T-pose): shoulders 90, elbows, hips, knees, wrists and neck 0,
    ankles 90, no roll or pitch; then a 90° elbow bend, a 30° roll and a 10° pitch."""
    from mocapdb.core.rotations import quat_about_axis
    from mocapdb.io.mot import joint_angles

    rest = np.tile([1.0, 0.0, 0.0, 0.0], (4, 14, 1))
    rest[1, BONE_INDEX["l_forearm"]] = quat_about_axis("X", np.pi / 2)  # forearm from −Z to +Y
    rest[1, BONE_INDEX["l_hand"]] = rest[1, BONE_INDEX["l_forearm"]]
    rest[2, :] = quat_about_axis("X", np.radians(30))  # the whole body rolled about its long axis
    rest[3, :] = quat_about_axis("Z", np.radians(10))  # pitched head up
    a = joint_angles(rest)
    for name, value in {
        "shoulder_l": 90,
        "elbow_l": 0,
        "wrist_l": 0,
        "hip_r": 0,
        "knee_r": 0,
        "ankle_l": 90,
        "neck": 0,
    }.items():
        assert abs(a[name][0] - value) < 1e-9, name
    assert abs(a["elbow_l"][1] - 90) < 1e-9 and abs(a["wrist_l"][1]) < 1e-9 and abs(a["elbow_r"][1]) < 1e-9
    assert abs(a["body_roll"][2] - 30) < 1e-9 and abs(a["elbow_l"][2]) < 1e-9
    assert abs(a["trunk_pitch"][3] - 10) < 1e-9 and abs(a["body_roll"][3]) < 1e-9


def test_reconstruct_writes_joint_angles(crawls, tmp_path: Path):  # noqa: F811
    from mocapdb.io.mot import ANGLES, BODY_ANGLES, joint_angles

    for name in ("s.mot", "s.bvh"):
        proc = run_cli("reconstruct", crawls["lib"], crawls["synthetic"], "--out", tmp_path / name)
        assert proc.returncode == 0, proc.stderr
    lines = (tmp_path / "s.mot").read_text().split("\n")
    end = lines.index("endheader")
    header = dict(line.split("=") for line in lines[1:end] if "=" in line)
    columns = lines[end + 1].split("\t")
    assert columns == ["time", *ANGLES, *BODY_ANGLES] and header["inDegrees"] == "yes"
    data = np.loadtxt(tmp_path / "s.mot", skiprows=end + 2, delimiter="\t", ndmin=2)
    bvh = read_motion(tmp_path / "s.bvh")
    assert int(header["nRows"]) == data.shape[0] == bvh.n_frames and int(header["nColumns"]) == len(columns)
    expect = joint_angles(bvh.rotations)
    for i, name in enumerate(columns[1:], 1):
        np.testing.assert_allclose(data[:, i], expect[name], atol=2e-3, err_msg=name)


def test_a_frame_file_short_of_its_frames_leaves_nothing(tmp_path: Path):
    import pytest

    from mocapdb.io.mot import MotStream

    q = np.tile([1.0, 0.0, 0.0, 0.0], (3, 14, 1))
    out = MotStream(tmp_path / "a.mot", n_frames=5)
    out.write(np.arange(3) / 100, q)
    with pytest.raises(RuntimeError, match="got 3 frames, announced 5"):
        out.close()
    out = MotStream(tmp_path / "b.mot", n_frames=3)
    out.write(np.arange(3) / 100, q)
    out.abort()
    assert list(tmp_path.iterdir()) == []
