"""Stroke-style recognition by the style model (:class:`mocapdb.analysis.style.StyleModel`)
fitted on a synthetic library's standing arm segments (gyro only: motion clips hold no
accelerometer): per-stroke and per-swim accuracy on held-out synthetic swimmers, and per
stroke on the real smartwatch recordings of ../shared/data/swim-imu-brunner2019 against
their labels (how far a synthetic library transfers to real swimmers), with confusion
matrices.

Run: ``python benchmarks/style.py``. Prints the tables, writes
``benchmarks/results/style.json``.
"""

from __future__ import annotations

import json
import tempfile
from pathlib import Path

from mocapdb.analysis.analyse import arm_styles
from mocapdb.analysis.style import StyleModel, confusion
from mocapdb.core.body import parts_of_kind
from mocapdb.ingestion import ingest
from mocapdb.ingestion.recorded import sample_strokes
from mocapdb.io.recording_files import read_recording
from mocapdb.query import Library
from mocapdb.signals.parts import segment_parts
from mocapdb.signals.simulate import simulate
from mocapdb.synth.library import random_subject, write_library
from mocapdb.synth.swimmer import STYLES, synthesize

HERE = Path(__file__).resolve().parent
BRUNNER = HERE.parents[1] / "shared" / "data" / "swim-imu-brunner2019"


def show(name: str, c: dict) -> None:
    print(f"{name}: accuracy {c['accuracy']}, {c['segments']} segments")
    print("  truth \\ predicted  " + " ".join(f"{s[:6]:>7}" for s in c["styles"]))
    for s, row in zip(c["styles"], c["matrix"], strict=True):
        print(f"  {s:<18}" + " ".join(f"{v:>7}" for v in row))


def strokes(model: StyleModel, rec) -> list[tuple]:
    """(part, t0, duration, style, probabilities, distance, segment) of every arm stroke of
    ``rec``, as read."""
    out = []
    for name, cut in segment_parts(rec, parts_of_kind("arm")).items():
        if cut.segments:
            out += [
                (*s, seg)
                for s, seg in zip(arm_styles(model, rec, name, cut, "as-read")[1], cut.segments, strict=True)
            ]
    return out


def main() -> None:
    work = Path(tempfile.mkdtemp())
    entries = write_library(
        work / "g", subjects=3, styles=STYLES, conditions=("standing",), seconds=20, seed=2
    )
    for e in entries:
        ingest(work / "lib", [work / "g" / e["bvh"]], "standing", e["subject"], stroke=e["style"])
    model = StyleModel.fit(Library(work / "lib"), condition="standing")
    truth, pred, swim_t, swim_p = [], [], [], []
    for s in range(3):
        for style in STYLES:
            swim = synthesize(random_subject(style, seed=900 + s), "underwater", seconds=20, seed=s)
            p = [st for _, _, _, st, *_ in strokes(model, simulate(swim.motion, "waa006", seed=s))]
            truth += [style] * len(p)
            pred += p
            swim_t.append(style)
            swim_p.append(max(set(p), key=p.count))
    out = {
        "synthetic": {"strokes": confusion(truth, pred, STYLES), "swims": confusion(swim_t, swim_p, STYLES)}
    }
    show("synthetic (per stroke)", out["synthetic"]["strokes"])
    print(f"  per swim: accuracy {out['synthetic']['swims']['accuracy']}")
    if BRUNNER.is_dir():
        truth, pred = [], []
        for f in sorted(BRUNNER.glob("*/*.csv")):
            rec = read_recording(f, format="brunner2019")
            labelled = sample_strokes(rec, f)
            for _, _, _, style, *_, seg in strokes(model, rec):
                label = labelled[(seg.start + seg.stop) // 2]
                if label:
                    truth.append(label)
                    pred.append(style)
        out["smartwatch"] = confusion(truth, pred, STYLES)
        show("smartwatch (real, synthetic library)", out["smartwatch"])
    path = HERE / "results" / "style.json"
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(out, indent=2))
    print(f"wrote {path}")


if __name__ == "__main__":
    main()
