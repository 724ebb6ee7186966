"""Do two revisions reconstruct the same swims? (issue 16: nothing less accurate)

    python scripts/same_swims.py REV [--seconds 60] [--tol 1e-6]

Builds a small synthetic library (3 subjects, lying and standing) and two simulated swims
(5 s and ``--seconds``), reconstructs both with every option set of :data:`OPTIONS` on this
checkout's code and on revision REV's (its tree exported with ``git archive``, run in a
subprocess), and prints, per swim and option set, the largest angle (rad) between the two
reconstructions' bone rotations and whether every frame's owning segment is the same.
Exit 1 when an angle exceeds ``--tol`` or an owner differs. The swims are our own
generator's: this checks that a change kept behaviour, it measures no accuracy.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

#: The option sets compared: the defaults, and every choice the pipeline branches on.
OPTIONS: dict[str, dict] = {
    "default": {},
    "action-capture": {"method": "action-capture"},
    "paper integrator": {"integrator": "paper"},
    "dtw": {"warp": "dtw"},
    "k 3": {"k": 3},
    "global arm frame": {"arm_frame": "global"},
    "elbow": {"upper_arm": "elbow"},
    "free legs": {"legs": "free"},
    "kick scale": {"kick_scale": "gyro"},
    "tilt trunk": {"trunk": "tilt"},
    "paper trunk": {"trunk": "paper"},
    "trunk yaw": {"trunk_yaw": "gyro"},
    "init frame trunk": {"init_frame": "trunk"},
    "forearm start match": {"forearm_start": "match"},
    "calf offset initial": {"calf_offset": "initial"},
    "recording rate": {"fps": None},
    "no blend": {"blend": 0.0},
    "no fill": {"fill_saturated": False},
    "k 3, free legs, trunk frame": {"k": 3, "legs": "free", "init_frame": "trunk"},
}


def _worker(work: Path, out: Path) -> None:
    """Reconstruct every swim with every option set, with the mocapdb first on sys.path."""
    import numpy as np

    from mocapdb.io.recording_files import read_recording
    from mocapdb.query import Library

    lib = Library(work / "lib")
    arrays = {}
    for swim in sorted(work.glob("swim_*.parquet")):
        rec = read_recording(swim)
        for name, opts in OPTIONS.items():
            r = lib.reconstruct(rec, **opts)
            arrays[f"{swim.stem}|{name}|rotations"] = r.rotations
            arrays[f"{swim.stem}|{name}|owner"] = np.stack([r.owner[p] for p in sorted(r.owner)])
    np.savez(out, **arrays)


def _build(work: Path, seconds: float) -> None:
    from mocapdb.ingestion import ingest
    from mocapdb.io.recording_files import write_recording
    from mocapdb.signals.simulate import simulate
    from mocapdb.synth.library import random_subject, write_library
    from mocapdb.synth.swimmer import synthesize

    for e in write_library(work / "ground", subjects=3, conditions=("lying", "standing"), seconds=20):
        ingest(work / "lib", [work / "ground" / e["bvh"]], e["condition"], e["subject"])
    for s in (5.0, seconds):
        swim = synthesize(random_subject("crawl", seed=77), "underwater", seconds=s, seed=7)
        write_recording(simulate(swim.motion, "waa006", seed=1), work / f"swim_{s:g}.parquet")


def _run(tree: Path, work: Path, out: Path) -> None:
    env = {**os.environ, "PYTHONPATH": str(tree)}
    cmd = [sys.executable, str(Path(__file__).resolve()), "--worker", str(work), str(out)]
    subprocess.run(cmd, check=True, env=env, cwd=work)  # from work/: no checkout shadows ``tree``


def main() -> int:
    if len(sys.argv) == 4 and sys.argv[1] == "--worker":
        _worker(Path(sys.argv[2]), Path(sys.argv[3]))
        return 0
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("rev", help="the git revision to compare with")
    ap.add_argument("--seconds", type=float, default=60.0, help="length of the longer swim, s")
    ap.add_argument("--tol", type=float, default=1e-6, help="largest angle allowed, rad")
    args = ap.parse_args()
    import numpy as np

    from mocapdb.core.rotations import quat_angle

    work = Path(tempfile.mkdtemp())
    _build(work, args.seconds)
    before = work / "before"
    before.mkdir()
    archive = subprocess.run(["git", "-C", str(ROOT), "archive", args.rev], check=True, capture_output=True)
    subprocess.run(["tar", "-x", "-C", str(before)], input=archive.stdout, check=True)
    _run(ROOT, work, work / "this.npz")
    _run(before, work, work / "before.npz")
    a, b = np.load(work / "this.npz"), np.load(work / "before.npz")
    ok = True
    for key in sorted(k for k in a.files if k.endswith("|rotations")):
        swim, name, _ = key.split("|")
        angle = float(np.nanmax(quat_angle(a[key], b[key])))
        same = bool(np.array_equal(a[f"{swim}|{name}|owner"], b[f"{swim}|{name}|owner"]))
        ok &= angle <= args.tol and same
        print(f"{swim:<10} {name:<28} largest angle {angle:.2e} rad, owners {'same' if same else 'DIFFER'}")
    print("same swims" if ok else "DIFFERENT")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
