"""Put one-line bugs into a copy of the package, one at a time, and check that the test
meant to catch each one fails (the tests must catch wrong answers, not only crashes).

    python scripts/mutations.py            # every mutation; exit 1 if one survives
    python scripts/mutations.py left ranks # some of them

Each mutation names the file, the line as it is, the line as the bug would have it, and
the test that must fail. The copy lives in a temporary folder; the tree is not touched.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

#: name → (file, as it is, as the bug has it, the test that must fail)
MUTATIONS = {
    "left": (
        "mocapdb/query/reconstruct.py",
        "quat_exp(0.5 * (w[a + 1 : b + 1] + w[a:b]) / rate)",
        "quat_exp(w[a:b] / rate)",
        "tests/test_query.py::test_a_ramping_rate_integrates_to_half_alpha_t_squared",
    ),
    "ranks": (
        "mocapdb/library/indexes.py",
        "        return self.index.search(np.ascontiguousarray(q), k)",
        "        d, p = self.index.search(np.ascontiguousarray(q), k + 1)\n        return d[:, 1:], p[:, 1:]",
        "tests/test_index.py::test_a_segments_own_features_come_back_first_at_distance_zero",
    ),
    "lap-floor": (
        "mocapdb/signals/laps.py",
        "floor = max(ACTIVE_RAD_S, TURN_SHARE * float(np.median(moving)))",
        "floor = min(ACTIVE_RAD_S, TURN_SHARE * float(np.median(moving)))",
        "tests/test_analyse.py::test_turns_that_keep_moving_still_end_laps",
    ),
    "right-mount": (
        "mocapdb/core/body.py",
        'Sensor("r_wrist", Mount("r_forearm", 0.9, _mount_rotation((0, 0, 1), (0, 1, 0)))),',
        'Sensor("r_wrist", Mount("r_forearm", 0.9, _mount_rotation((0, 0, -1), (0, 1, 0)))),',
        "tests/test_architecture.py::test_the_wrist_and_ankle_boards_sit_as_documented",
    ),
    "last-frame": (
        "mocapdb/query/pipeline.py",
        "out_t = np.arange(rec.t[0], rec.t[-1] + 1e-9, 1.0 / fps)",
        "out_t = np.arange(rec.t[0], rec.t[-1] + 1e-9, 1.0 / fps)[:-1]",
        "tests/test_query.py::test_output_frames_span_the_recording_at_the_output_rate",
    ),
    "frames-by-fps": (
        "mocapdb/query/pipeline.py",
        "pos = (out_t - rec.t[0]) * rec.rate",
        "pos = (out_t - rec.t[0]) * fps",
        "tests/test_query.py::test_output_frames_span_the_recording_at_the_output_rate",
    ),
    "no-rejection": (
        "mocapdb/query/tilt.py",
        "trust = gain * np.exp(-(((norm - GRAVITY) / (0.15 * GRAVITY)) ** 2))",
        "trust = gain * np.ones_like(norm)",
        "tests/test_query.py::test_the_fusion_filter_rejects_swimming_accelerations",
    ),
}


def survives(name: str) -> bool:
    """Whether the test of mutation ``name`` still passes with the bug in (it should not)."""
    file, old, new, test = MUTATIONS[name]
    with tempfile.TemporaryDirectory(prefix=f"mocapdb-mut-{name}-") as tmp:
        for part in ("mocapdb", "tests"):
            shutil.copytree(ROOT / part, Path(tmp) / part, ignore=shutil.ignore_patterns("__pycache__"))
        shutil.copy(ROOT / "pyproject.toml", tmp)
        target = Path(tmp) / file
        text = target.read_text()
        if old not in text:
            raise SystemExit(f"{name}: the line is no longer in {file}: {old!r}")
        target.write_text(text.replace(old, new, 1))
        env = {**os.environ, "PYTHONPATH": tmp}
        run = subprocess.run(
            [sys.executable, "-m", "pytest", "-q", "-x", "-p", "no:cacheprovider", test],
            cwd=tmp,
            env=env,
            capture_output=True,
            text=True,
        )
        return run.returncode == 0


def main() -> int:
    names = sys.argv[1:] or list(MUTATIONS)
    alive = []
    for name in names:
        ok = not survives(name)
        print(f"{name:<14} {'caught' if ok else 'SURVIVES'} by {MUTATIONS[name][3].split('::')[1]}")
        if not ok:
            alive.append(name)
    return 1 if alive else 0


if __name__ == "__main__":
    sys.exit(main())
