"""Swim analysis of a recording: bouts, turns and laps from the signal, and per lap its
style, strokes and rates, with the evidence.

Laps, turns and bouts come from the wrist signal, never from labels
(:func:`mocapdb.signals.laps.detect_laps`, which a reconstruction report's laps use too).

A lap's style is the vote of its arm strokes, each classified by the library's
:class:`~mocapdb.analysis.style.StyleModel`, which also tells whether a wrist's strokes
read as from the other wrist (a watch worn on the other side than its column map says);
if most do, they are read so.

``strokes`` counts the lap's arm cycles times the style's strokes per cycle
(:attr:`~mocapdb.core.body.Stroke.strokes_per_cycle`), the arms' cycles averaged as a
reconstruction report's bouts count them.
"""

from __future__ import annotations

from itertools import pairwise

import numpy as np
from numpy.typing import NDArray

from ..core.body import PARTS, opposite, parts_of_kind, strokes_per_cycle
from ..core.params import Param, check, table
from ..core.rotations import quat_to_matrix
from ..ingestion.recorded import sample_strokes
from ..io.recording import Recording
from ..library.style import LapCalibration
from ..query import Library
from ..query.report import span_rates
from ..signals.laps import ACTIVE_RAD_S, MIN_LAP_S, MIN_TURN_S, REST_S, TURN_SHARE, WINDOW_S, detect_laps
from ..signals.parts import PartSegments, segment_parts
from ..signals.style import STYLE_FEATURES, canonical_frame, other_wrist_turn, spec_hash, strokes_features
from .style import StyleModel, style_model

__all__ = [
    "ANALYSE_PARAMS",
    "OTHER_WRIST_SHARE",
    "SIDES",
    "analyse",
    "arm_styles",
    "covering_lap",
    "label_laps",
    "score_laps",
]

Array = NDArray[np.float64]

#: How :func:`analyse` takes a one-watch recording's wrist: detected (the stroke
#: classifier's side check), or as the column map read it.
SIDES = {
    "auto": "strokes that look like the other wrist's are read as such",
    "as-read": "the wrist the column map (--wrist) says",
}
#: The options of a swim analysis (``mocapdb analyse``).
ANALYSE_PARAMS: dict[str, Param] = table(
    Param(
        "pool_length",
        None,
        "pool length, m: distance per stroke (0: none)",
        low=5,
        high=100,
        type=float,
        none_below=0,
    ),
    Param("side", "auto", "a one-watch recording's wrist", SIDES),
    Param(
        "unsure",
        0.0,
        "a lap whose calibrated style probability is below this gets style null and its two "
        "candidates (0: every lap answered; the model's own threshold: library.lap_calibration.unsure)",
        low=0,
        high=1,
        type=float,
    ),
)
#: ``side="auto"`` reads a wrist's strokes as the other wrist's when more than this share
#: of them look so. On the real watch data, leave one swimmer out, the watches as worn gave
#: at most 0.31 and the same strokes as the other wrist reads them at least 0.69 with four
#: swimmers in the library; with one to three the two overlap (README), so a share between
#: 0.5 and this is reported, not acted on.
OTHER_WRIST_SHARE = 0.65


def _lap_entry(
    t0: float,
    t1: float,
    strokes: list[tuple[str, float, float, str, dict]],
    pool_length: float | None,
    unsure: float = 0.0,
    calibration: LapCalibration | None = None,
) -> dict:
    """One lap's style vote and its probability of being right (``calibration`` of the
    mean over its strokes of the classifier's probability of that style; the raw mean is
    ``raw_probability``); below ``unsure`` the style is None. ``candidates`` are the voted
    style and the runner-up by raw mean, which shares what the first leaves in proportion
    to the raw means (at most the first's). Then its cycles, strokes and rates as a report's bouts count them
    (:func:`~mocapdb.query.report.span_rates`), from its arm strokes (part, t0, duration,
    style, probability per style)."""
    calibration = calibration or LapCalibration()
    inside = [(p, d, s, q) for p, start, d, s, q in strokes if start >= t0 and start + d <= t1 + 1e-9]
    entry: dict = {
        "t0": round(t0, 2),
        "t1": round(t1, 2),
        "style": None,
        "vote_share": None,
        "style_probability": None,
        "raw_probability": None,
        "candidates": [],
        "evidence": {},
    }
    if inside:
        styles, votes = np.unique([s for _, _, s, _ in inside], return_counts=True)
        style = str(styles[int(np.argmax(votes))])
        mean = {k: float(np.mean([q[k] for *_, q in inside])) for k in inside[0][3]}
        right = float(calibration(mean[style]))
        rest = sum(v for k, v in mean.items() if k != style)
        others = sorted((k for k in mean if k != style), key=lambda k: -mean[k])
        # the voted style first; the runner-up shares what it leaves, never above it
        entry["candidates"] = [{"style": style, "probability": round(right, 3)}] + [
            {
                "style": k,
                "probability": round(min(right, (1 - right) * mean[k] / rest), 3) if rest > 0 else 0.0,
            }
            for k in others[:1]
        ]
        entry["style_probability"] = round(right, 3)
        entry["raw_probability"] = round(mean[style], 3)
        entry["style"] = style if right >= unsure else None
        entry["vote_share"] = round(float(votes.max() / votes.sum()), 3)
        entry["evidence"] = {str(s): int(v) for s, v in zip(styles, votes, strict=True)}
    durations = {
        p: np.array([d for q, d, *_ in inside if q == p]) for p in dict.fromkeys(q for q, *_ in inside)
    }
    # strokes are counted by the voted style, answered or not
    voted = max(entry["evidence"], key=entry["evidence"].get) if entry["evidence"] else None
    return {**entry, **span_rates(durations, strokes_per_cycle(voted), pool_length)}


def arm_styles(
    model: StyleModel, rec: Recording, name: str, cut: PartSegments, side: str
) -> tuple[dict, list]:
    """One arm's strokes classified: (what the wrist check found, (part, t0 s from the
    recording's start, duration s, style, probability per style) per stroke). With a
    one-watch map that has axes
    per side, the strokes are also read as the other wrist would read them, and read so
    when more than :data:`OTHER_WRIST_SHARE` look like it (``side="auto"``)."""
    sensor = PARTS[name].sensor
    gyro, acc = rec.bone_gyro(sensor), rec.bone_acc(sensor) if model.uses_acc else None
    cuts = [slice(s.start, s.stop) for s in cut.segments]
    durations = [s.duration for s in cut.segments]

    def features(part: str, frame: Array) -> Array:
        """The strokes as ``part`` reads them, the bone-frame vectors times ``frame`` first."""
        cg, ca = canonical_frame(part)
        g, a = gyro @ (cg @ frame).T, None if acc is None else acc @ (ca @ frame).T
        return strokes_features([g[c] for c in cuts], [None if a is None else a[c] for c in cuts], durations)

    x = features(name, np.eye(3))
    here = PARTS[name].side
    wrist: dict = {"read_as": here, "looks_like": None, "other_wrist_share": None, "styles_from": here}
    other_axes = rec.meta.get("other_wrist_axes")
    if other_axes is not None and sum(p.sensor in rec.sensors for p in PARTS.values()) == 1:
        other = opposite(name)
        share = model.other_wrist_share(x, *other_wrist_turn(rec.mount(sensor), other_axes, name))
        flip = side == "auto" and share > OTHER_WRIST_SHARE
        if flip:
            # the other wrist's map, in the bone frame
            m = quat_to_matrix(rec.mount(sensor))
            x = features(other, m.T @ np.asarray(other_axes) @ m)
        wrist["looks_like"] = PARTS[other if share > 0.5 else name].side
        wrist["other_wrist_share"] = round(share, 3)
        wrist["styles_from"] = PARTS[other if flip else name].side
    t_start = float(rec.t[0])
    styles, p = model.probabilities(x)
    return wrist, [
        (name, s.t0 - t_start, s.duration, style, dict(zip(styles, row.tolist(), strict=True)))
        for s, style, row in zip(cut.segments, model.predict(x), p, strict=True)
    ]


def analyse(
    lib: Library,
    rec: Recording,
    pool_length: float | None = None,
    model: StyleModel | None = None,
    side: str = "auto",
    unsure: float = 0.0,
) -> dict:
    """Bouts, turns and laps of ``rec`` and, per lap, its style (the vote of its arm
    strokes against ``lib``'s sensor-only clips), cycles, strokes, rates (and with
    ``pool_length``, m, the distance per stroke): JSON-ready (see the module doc).

    ``side``: ``"auto"`` reads each wrist's strokes as from the other wrist when more than
    :data:`OTHER_WRIST_SHARE` of them look so (a watch worn on the other wrist than
    ``--wrist`` said); ``"as-read"`` trusts the column map's side. ``wrists`` says, per
    arm, the side read, the side its strokes look like and the share that look like the
    other (one-watch formats whose map has axes per side), and the side whose reading
    gave the styles. The style model is the library version's stored one
    (:func:`~mocapdb.analysis.style.style_model`; one fitted now, with a warning, where
    none is stored) unless ``model`` is given."""
    check(ANALYSE_PARAMS, pool_length=pool_length, side=side, unsure=unsure)
    note = None
    if model is None:
        model, note = style_model(lib)
    laps, turns, bouts = detect_laps(rec)
    strokes: list[tuple[str, float, float, str, dict]] = []
    sides: dict[str, dict] = {}
    for name, cut in segment_parts(rec, parts_of_kind("arm")).items():
        if cut.segments:
            sides[name], found = arm_styles(model, rec, name, cut, side)
            strokes += found
    lap_rows = [_lap_entry(a, b, strokes, pool_length, unsure, model.calibration) for a, b in laps]
    return {
        "laps": lap_rows,
        "wrists": sides,
        "turns": [{"t0": round(a, 2), "t1": round(b, 2)} for a, b in turns],
        "bouts": [{"t0": lap_rows[b[0]]["t0"], "t1": lap_rows[b[-1]]["t1"], "laps": len(b)} for b in bouts],
        "rests_s": round(
            float(rec.t[-1] - rec.t[0]) - sum(b - a for a, b in laps) - sum(b - a for a, b in turns), 2
        ),
        "library": {
            "path": str(lib.store.path),
            "version": lib.version,
            "recorded_segments": model.segments,
            "subjects": list(model.subjects),
            "style_features": {**STYLE_FEATURES, "hash": spec_hash(), "uses_acc": model.uses_acc},
            "style_model": model.source,
            "lap_calibration": {
                "a": round(model.calibration.a, 4),
                "b": round(model.calibration.b, 4),
                "laps": model.calibration.laps,
                "wrong": model.calibration.wrong,
                "unsure": round(model.calibration.unsure, 4),
            },
        },
        "warnings": [note] if note else [],
        "method": {
            "side": side,
            "unsure": unsure,
            "window_s": WINDOW_S,
            "active_rad_s": ACTIVE_RAD_S,
            "turn_share": TURN_SHARE,
            "min_turn_s": MIN_TURN_S,
            "min_lap_s": MIN_LAP_S,
            "rest_s": REST_S,
        },
    }


# ------------------------------------------------------------ inter-person, real swimmers


def label_laps(rec: Recording) -> list[tuple[float, float, str]]:
    """The laps the labels say (for scoring only): runs of one stroke label of ≥ 5 s, as
    (t0, t1, stroke), s from the recording's start."""
    strokes = sample_strokes(rec, str(rec.meta.get("source", "<recording>")))
    change = np.flatnonzero(strokes[1:] != strokes[:-1]) + 1
    bounds = np.concatenate([[0], change, [strokes.size]])
    t = rec.t - rec.t[0]
    return [
        (float(t[a]), float(t[b - 1]), str(strokes[a]))
        for a, b in pairwise(bounds)
        if strokes[a] and (t[b - 1] - t[a]) >= 5.0
    ]


def covering_lap(found: list[dict], t0: float, t1: float) -> int | None:
    """The index of the found lap that covers most of the span ``t0``–``t1`` (s), None
    when none covers half of it."""
    overlap = [max(0.0, min(t1, lap["t1"]) - max(t0, lap["t0"])) for lap in found]
    best = int(np.argmax(overlap)) if overlap else -1
    return best if best >= 0 and overlap[best] >= 0.5 * (t1 - t0) else None


def score_laps(found: list[dict], truth: list[tuple[float, float, str]]) -> list[tuple[str, str | None]]:
    """(true style, found style) per labelled lap: the style of the found lap that covers
    most of it (:func:`covering_lap`), None when none covers half of it (merged laps share
    a style)."""
    out = []
    for a, b, style in truth:
        k = covering_lap(found, a, b)
        out.append((style, None if k is None else found[k]["style"]))
    return out
