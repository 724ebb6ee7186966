"""The low-pass cut-off of captured positions before virtual accelerometers differentiate
them (``mocapdb.signals.simulate.CAPTURE_CUTOFF_HZ``), by Winter's residual analysis of
the real CMU take 126_11 (../shared/data/bvh-cmu126): per sensor, the RMS residual between
its raw and low-passed position against the cut-off; a line fitted to the residual above
15 Hz (where only noise is left) gives the noise level; the optimal cut-off is the lowest
at which the residual falls to it. A criterion of the signal alone: no reconstruction
error was looked at.

    python scripts/capture_cutoff.py
"""

from pathlib import Path

import numpy as np

from mocapdb.analysis.evaluate import truth_in_swim_frame
from mocapdb.core.body import SENSORS
from mocapdb.core.filters import butter_lowpass, sosfiltfilt
from mocapdb.io.motion import read_motion
from mocapdb.signals.simulate import sensor_positions

TAKE = Path(__file__).resolve().parents[2] / "shared" / "data" / "bvh-cmu126" / "126_11_first_half.bvh"
if not TAKE.is_file():
    raise SystemExit(f"real data not present ({TAKE})")
m = truth_in_swim_frame(read_motion(TAKE), "lying")
fcs = np.arange(1.0, 30.5, 0.5)
for name in SENSORS:
    p = sensor_positions(m, SENSORS[name].mount)
    res = []
    for fc in fcs:
        f = sosfiltfilt(butter_lowpass(4, fc, m.fps), p, 120, odd=True)
        res.append(np.sqrt(np.mean((p - f) ** 2)))
    res = np.array(res)
    tail = fcs >= 15
    slope, icpt = np.polyfit(fcs[tail], res[tail], 1)
    opt = fcs[np.argmax(res <= icpt)]
    at6 = res[fcs == 6][0] * 1000
    print(f"{name:8s} noise level {icpt * 1000:.2f} mm, optimal cut-off {opt:.1f} Hz; at 6 Hz {at6:.2f} mm")
