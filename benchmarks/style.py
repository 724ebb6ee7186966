"""Stroke-style recognition by a vote of the k nearest library segments: per-segment and
per-swim accuracy on held-out synthetic swimmers (full gyro features and the
rotation-invariant gyro-norm variant), and on the real smartwatch recordings of
../shared/data/swim-imu-brunner2019 against their labels (invariant features only: the
watch's axes and wrist are unknown), with confusion matrices.

Run: ``python benchmarks/style.py``. Prints the tables, writes
``benchmarks/results/style.json``.
"""

from __future__ import annotations

import json
import tempfile
from pathlib import Path

from mocapdb.analysis.evaluate import STYLE_OF_LABEL, StyleClassifier, confusion, recognise_styles
from mocapdb.ingest import ingest
from mocapdb.io.recording import read_recording
from mocapdb.query import Library
from mocapdb.signals.simulate import simulate
from mocapdb.synth.swimmer import STYLES, random_subject, synthesize, write_library

HERE = Path(__file__).resolve().parent
BRUNNER = HERE.parents[1] / "shared" / "data" / "swim-imu-brunner2019"


def show(name: str, c: dict) -> None:
    print(f"{name}: accuracy {c['accuracy']}, {c['segments']} segments")
    print("  truth \\ predicted  " + " ".join(f"{s[:6]:>7}" for s in c["styles"]))
    for s, row in zip(c["styles"], c["matrix"], strict=True):
        print(f"  {s:<18}" + " ".join(f"{v:>7}" for v in row))


def main() -> None:
    work = Path(tempfile.mkdtemp())
    entries = write_library(
        work / "g", subjects=3, styles=STYLES, conditions=("standing",), seconds=20, seed=2
    )
    for e in entries:
        ingest(work / "lib", [work / "g" / e["bvh"]], "standing", e["subject"], stroke=e["style"])
    lib = Library(work / "lib")
    out = {}
    for invariant in (False, True):
        clf = StyleClassifier.fit(lib, invariant=invariant)
        truth, pred, swim_t, swim_p = [], [], [], []
        for s in range(3):
            for style in STYLES:
                swim = synthesize(random_subject(style, seed=900 + s), "underwater", seconds=20, seed=s)
                _, p = recognise_styles(clf, simulate(swim.motion, "waa006", seed=s))
                truth += [style] * len(p)
                pred += p
                swim_t.append(style)
                swim_p.append(max(set(p), key=p.count))
        name = "synthetic, " + ("invariant features" if invariant else "full gyro features")
        out[name] = {
            "segments": confusion(truth, pred, clf.styles),
            "swims": confusion(swim_t, swim_p, clf.styles),
        }
        show(name + " (per segment)", out[name]["segments"])
        print(f"  per swim: accuracy {out[name]['swims']['accuracy']}")
    if BRUNNER.is_dir():
        clf = StyleClassifier.fit(lib, invariant=True)
        truth, pred = [], []
        for f in sorted(BRUNNER.glob("*/*.csv")):
            rec = read_recording(f, format="brunner2019")
            segs, p = recognise_styles(clf, rec)
            for seg, ps in zip(segs, p, strict=True):
                label = int(rec.labels[(seg.start + seg.stop) // 2])
                if label in STYLE_OF_LABEL:
                    truth.append(STYLE_OF_LABEL[label])
                    pred.append(ps)
        out["smartwatch, invariant features"] = confusion(truth, pred, clf.styles)
        show(
            "smartwatch (real, synthetic library), invariant features", out["smartwatch, invariant features"]
        )
    path = HERE / "results" / "style.json"
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(out, indent=2))
    print(f"wrote {path}")


if __name__ == "__main__":
    main()
