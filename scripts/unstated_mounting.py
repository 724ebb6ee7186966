"""What reading an unstated mounting as identity changes on a real take: the CMU crawl
126_11 (mimed lying), its six sensors simulated identity-mounted (sensor axes = bone axes,
as a third-party recording may be), the mounting left out of the recording; forearm
bone-direction error against the truth, reconstructed with the demo library, when the
reader assumes the WAA-006 default mount (before) or identity (now).

Run after ``make demo``: ``python scripts/unstated_mounting.py [DEMO_OUT]``.
"""

from __future__ import annotations

import sys
from pathlib import Path

from mocapdb.analysis.evaluate import frame_errors, resample_to, truth_in_swim_frame
from mocapdb.core.body import SENSORS, Mount
from mocapdb.core.skeleton import BONE_INDEX
from mocapdb.io.motion import read_motion
from mocapdb.io.recording import Recording
from mocapdb.query import Library
from mocapdb.signals.simulate import simulate

TAKE = Path(__file__).resolve().parents[2] / "shared" / "data" / "bvh-cmu126" / "126_11_first_half.bvh"


def forearm_error(lib: Library, rec: Recording, truth) -> float:
    res = lib.reconstruct(rec, fps=None)
    _, d = frame_errors(resample_to(res.t, res.rotations, truth.t), truth.rotations)
    return float((d[:, BONE_INDEX["l_forearm"]].mean() + d[:, BONE_INDEX["r_forearm"]].mean()) / 2)


def main(demo: Path) -> None:
    truth = truth_in_swim_frame(read_motion(TAKE), "lying")
    identity = {s: Mount(v.mount.bone, v.mount.along, (1.0, 0.0, 0.0, 0.0)) for s, v in SENSORS.items()}
    rec = simulate(truth, "waa006", mounts=identity, seed=0)
    lib = Library(demo / "library")
    default = {s: {"rotation": list(SENSORS[s].mount.rotation)} for s in rec.sensors}
    before = Recording(rec.t, rec.sensors, rec.acc, rec.gyro, rec.rate, {"mounting": default})
    now = Recording(rec.t, rec.sensors, rec.acc, rec.gyro, rec.rate, {})
    print(f"read as the default WAA-006 mount (before): forearm {forearm_error(lib, before, truth):.1f} deg")
    print(f"read as identity (now, with a warning):    forearm {forearm_error(lib, now, truth):.1f} deg")


if __name__ == "__main__":
    main(Path(sys.argv[1] if len(sys.argv) > 1 else "demo-out"))
