"""Segmentation accuracy on synthetic swimmers with known boundaries: precision and recall
of arm and kick boundaries within ±3 % of the cycle period, per stroke and condition,
over subjects, stroke rates and noise levels.

Run: ``python benchmarks/segmentation.py``. Prints a table, writes
``benchmarks/results/segmentation.json``.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from mocapdb.core.body import PARTS
from mocapdb.signals.parts import segment_part
from mocapdb.signals.segment import boundary_accuracy
from mocapdb.signals.simulate import Device, simulate
from mocapdb.synth.library import random_subject
from mocapdb.synth.swimmer import CONDITIONS, STYLES, synthesize

HERE = Path(__file__).resolve().parent


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--subjects", type=int, default=3)
    ap.add_argument("--seconds", type=float, default=30.0)
    ap.add_argument("--out", type=Path, default=HERE / "results" / "segmentation.json")
    args = ap.parse_args()
    rows = []
    for style in STYLES:
        for cond in CONDITIONS:
            acc = {"arm": [0, 0, 0, []], "leg": [0, 0, 0, []]}
            for s in range(args.subjects):
                for noise in (1.0, 3.0):
                    params = random_subject(style, seed=100 + s)
                    rate = params.stroke_rate * (0.85 + 0.15 * s)
                    params = random_subject(style, seed=100 + s, stroke_rate=float(np.clip(rate, 10, 80)))
                    clip = synthesize(params, cond, seconds=args.seconds, seed=s)
                    dev = Device(gyro_noise=0.01 * noise, acc_noise=0.03 * noise, gyro_bias=0.01 * noise)
                    rec = simulate(clip.motion, dev, seed=s)
                    for part, spec in PARTS.items():
                        kind = spec.kind
                        if kind == "leg" and cond == "standing":
                            continue
                        b = segment_part(rec, part).boundaries
                        if kind == "arm":
                            truth, period = clip.labels.arms[part], 60 / params.stroke_rate
                        else:
                            truth, period = clip.labels.legs[part], 60 / clip.labels.kick_rate
                        r = boundary_accuracy(rec.t[b], truth, period, tol=0.03)
                        a = acc[kind]
                        a[0] += round(r["recall"] * r["truth"])
                        a[1] += r["truth"]
                        a[2] += r["found"]
                        a[3] += r["errors"]
            for kind, (hits, truth, found, errors) in acc.items():
                if truth == 0:
                    continue
                e = np.abs(errors)
                rows.append(
                    {
                        "style": style,
                        "condition": cond,
                        "part": kind,
                        "cycles": truth,
                        "recall": hits / truth,
                        "precision": hits / max(found, 1),
                        "median_abs_error_of_period": float(np.median(e)),
                        "p95_abs_error_of_period": float(np.percentile(e, 95)),
                    }
                )
    print(
        f"{'style':<13}{'condition':<11}{'part':<5}{'cycles':>7}{'recall':>8}"
        f"{'precision':>10}{'med |err|':>10}{'p95':>7}"
    )
    for r in rows:
        print(
            f"{r['style']:<13}{r['condition']:<11}{r['part']:<5}{r['cycles']:>7}{r['recall']:>8.3f}"
            f"{r['precision']:>10.3f}{r['median_abs_error_of_period']:>10.3f}"
            f"{r['p95_abs_error_of_period']:>7.3f}"
        )
    print("(errors as fractions of the cycle period; a hit is within ±3 %; noise ×1 and ×3 of WAA-006)")
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(rows, indent=2))
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
