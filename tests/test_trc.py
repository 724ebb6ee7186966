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
