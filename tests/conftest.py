"""Shared fixtures: paths to the real third-party data, random motions, small BVH files."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from mocapdb.core.rotations import quat_exp, quat_mul
from mocapdb.core.skeleton import BONES, Motion, Skeleton

SHARED_DATA = Path(__file__).resolve().parents[1].parent / "shared" / "data"
CMU131 = SHARED_DATA / "bvh-cmu131"
BRUNNER = SHARED_DATA / "swim-imu-brunner2019"


REPO = Path(__file__).resolve().parents[1]


def run_cli(*args: object) -> subprocess.CompletedProcess:
    """``mocapdb ARGS...`` in a fresh process from the repo: its exit code, stdout, stderr."""
    argv = [sys.executable, "-m", "mocapdb", *map(str, args)]
    return subprocess.run(argv, capture_output=True, text=True, cwd=REPO)


def need_data(path: Path) -> Path:
    """Skip the calling test when the real data folder is absent (a fresh clone)."""
    if not path.exists():
        pytest.skip(f"real data not present: {path}")
    return path


def random_motion(n_frames: int = 50, seed: int = 0, fps: float = 60.0, height: float = 1.7) -> Motion:
    """A smooth random motion: each bone's global rotation random-walks in rotation vector."""
    rng = np.random.default_rng(seed)
    start = quat_exp(rng.normal(scale=1.0, size=(len(BONES), 3)))
    steps = quat_exp(rng.normal(scale=0.05, size=(n_frames, len(BONES), 3)))
    q = np.empty((n_frames, len(BONES), 4))
    q[0] = start
    for i in range(1, n_frames):
        q[i] = quat_mul(steps[i], q[i - 1])
    root = np.cumsum(rng.normal(scale=0.01, size=(n_frames, 3)), axis=0)
    return Motion(
        t=np.arange(n_frames) / fps,
        rotations=q,
        skeleton=Skeleton.from_height(height),
        root=root,
        fps=fps,
        source="random",
    )


@pytest.fixture
def motion() -> Motion:
    return random_motion()


# A small rig that is none of the built-in ones: names chosen to match no profile.
TINY_RIG = """HIERARCHY
ROOT pelvis
{
  OFFSET 0 0 0
  CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation
  JOINT spine
  {
    OFFSET 0 10 0
    CHANNELS 3 Xrotation Yrotation Zrotation
    End Site
    {
      OFFSET 0 10 0
    }
  }
  JOINT leg
  {
    OFFSET 5 -2 0
    CHANNELS 3 Yrotation Zrotation Xrotation
    End Site
    {
      OFFSET 0 -20 0
    }
  }
}
MOTION
Frames: 3
Frame Time: 0.033333
0 90 0 0 0 0 10 0 0 0 0 5
1 90 0 0 10 0 10 0 0 0 0 5
2 90 0 0 20 0 10 0 0 0 0 5
"""


@pytest.fixture
def tiny_rig(tmp_path: Path) -> Path:
    path = tmp_path / "tiny.bvh"
    path.write_text(TINY_RIG)
    return path
