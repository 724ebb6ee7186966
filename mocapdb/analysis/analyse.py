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

from ..core.body import PARTS, STROKES, opposite, parts_of_kind, strokes_per_cycle
from ..core.params import Param, check, table
from ..core.rotations import quat_to_matrix
from ..ingestion.recorded import sample_strokes
from ..io.recording import Recording
from ..library.novelty import UNLIKE_TYPICALITY, Novelty
from ..library.style import LapCalibration
from ..query import Library
from ..query.report import span_rates
from ..signals.laps import ACTIVE_RAD_S, DEFAULT_THRESHOLDS, MIN_LAP_S, REST_S, LapThresholds, detect_laps
from ..signals.parts import PartSegments, segment_parts
from ..signals.style import STYLE_FEATURES, canonical_frame, other_wrist_turn, spec_hash, strokes_features
from .style import StyleModel, style_model

__all__ = [
    "ALTERNATE_PHASE",
    "ANALYSE_PARAMS",
    "MIN_ARM_CORRELATION",
    "SIDES",
    "analyse",
    "arm_phase",
    "arm_styles",
    "covering_lap",
    "label_laps",
    "lap_arm_phases",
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
#: A lap's arms alternate when their strokes start more than this many cycles apart (see
#: :func:`arm_phase`; together is 0, alternating 0.5): halfway, not fitted.
ALTERNATE_PHASE = 0.25
#: The least correlation (normalised, at the best lag) of the two wrists' gyros for a
#: phase to be told (a wrist held still, or arms doing unrelated things, give none).
MIN_ARM_CORRELATION = 0.3


#: One classified arm stroke: (part, t0 s from the recording's start, duration s, style,
#: probability per style, distance to the library's strokes (:class:`~mocapdb.library.novelty.Novelty`;
#: nan when the model has none)).
Stroke = tuple[str, float, float, str, dict, float]


def _lap_entry(
    t0: float,
    t1: float,
    strokes: list[Stroke],
    pool_length: float | None,
    unsure: float = 0.0,
    calibration: LapCalibration | None = None,
    novelty: Novelty | None = None,
    phase: float | None = None,
) -> dict:
    """One lap's style vote and its probability of being right (``calibration`` of the
    mean over its strokes of the classifier's probability of that style; the raw mean is
    ``raw_probability``); below ``unsure`` the style is None. ``candidates`` are the voted
    style and the runner-up by raw mean, which shares what the first leaves in proportion
    to the raw means (at most the first's). ``typicality`` (with ``novelty``) is the share
    of laps of swimmers new to the library that lay at least as far from its strokes; a
    lap below :data:`~mocapdb.library.novelty.UNLIKE_TYPICALITY` is ``unlike`` and its
    style None whatever its probability (``unlike`` None: not judged, too few reference
    laps or no novelty model). With both arms seen, ``arm_phase`` (:func:`arm_phase`)
    tells alternating arms from arms that pull together: a vote it contradicts
    (``arms_disagree``) gives no style either, and the strokes are counted as the arms
    move. Then its cycles, strokes and rates as a report's
    bouts count them (:func:`~mocapdb.query.report.span_rates`), from its arm strokes
    (:data:`Stroke`)."""
    calibration = calibration or LapCalibration()
    inside = _inside(strokes, t0, t1)
    entry: dict = {
        "t0": round(t0, 2),
        "t1": round(t1, 2),
        "style": None,
        "vote_share": None,
        "style_probability": None,
        "raw_probability": None,
        "typicality": None,
        "unlike": None,
        "arm_phase": phase,
        "arms_disagree": False,
        "candidates": [],
        "evidence": {},
    }
    if inside and novelty is not None:
        typical = novelty.typicality(float(np.median([k for *_, k in inside])), len(inside))
        entry["typicality"] = round(typical, 4)
        entry["unlike"] = novelty.unlike(typical, len(inside))
    if inside:
        styles, votes = np.unique([s for *_, s, _, _ in inside], return_counts=True)
        style = str(styles[int(np.argmax(votes))])
        mean = {k: float(np.mean([q[k] for *_, q, _ in inside])) for k in inside[0][4]}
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
        entry["arms_disagree"] = _arms_disagree(style, entry["arm_phase"])
        given = right >= unsure and not entry["unlike"] and not entry["arms_disagree"]
        entry["style"] = style if given else None
        entry["vote_share"] = round(float(votes.max() / votes.sum()), 3)
        entry["evidence"] = {str(s): int(v) for s, v in zip(styles, votes, strict=True)}
    durations = {
        p: np.array([d for q, _, d, *_ in inside if q == p]) for p in dict.fromkeys(q for q, *_ in inside)
    }
    # strokes are counted as the arms move when both are seen, else by the voted style
    voted = max(entry["evidence"], key=entry["evidence"].get) if entry["evidence"] else None
    per_cycle = strokes_per_cycle(voted) if phase is None else 2 if phase > ALTERNATE_PHASE else 1
    return {**entry, **span_rates(durations, per_cycle, pool_length)}


def arm_phase(left: Array, right: Array, rate: float, period: float) -> float | None:
    """How far apart two arms move, in cycles folded to 0–0.5 (0: they pull together, 0.5:
    half a cycle apart): the lag, within half a ``period`` (s) either way, at which the
    left wrist's gyro (n, 3) best matches the right's (n, 3, both read as a left arm reads
    them: a mirror-image stroke matches at no lag), sampled at ``rate`` Hz; None when no
    lag correlates them by :data:`MIN_ARM_CORRELATION`."""
    a, b = left - left.mean(0), right - right.mean(0)
    n = len(a)
    fa, fb = np.fft.rfft(a, 2 * n, axis=0), np.fft.rfft(b, 2 * n, axis=0)
    cc = np.fft.irfft((fa * np.conj(fb)).sum(axis=1), 2 * n)  # cc[k]: a shifted by k against b
    reach = max(1, min(n - 1, int(round(0.5 * period * rate))))
    lags = np.arange(-reach, reach + 1)
    # each lag's correlation over the samples it overlaps, normalised by their own energy
    # (not the whole recording's): an overlap ending part-way through a cycle holds more
    # or less than its share of it, enough to move the peak by a few samples
    ea, eb = (np.concatenate([[0.0], np.cumsum((x**2).sum(1))]) for x in (a, b))
    ahead, behind = np.maximum(lags, 0), np.maximum(-lags, 0)
    energy = (ea[n - behind] - ea[ahead]) * (eb[n - ahead] - eb[behind])
    r = cc[lags % (2 * n)] / np.sqrt(np.maximum(energy, 1e-24))
    k = int(np.argmax(r))
    if r[k] < MIN_ARM_CORRELATION:  # a still or unrelated wrist: no phase to tell
        return None
    frac = np.mod(lags[k] / rate / period, 1.0)
    return round(float(min(frac, 1.0 - frac)), 3)


def lap_arm_phases(
    rec: Recording, laps: list[tuple[float, float]], strokes: list[Stroke]
) -> list[float | None]:
    """:func:`arm_phase` of each lap (s from the recording's start) whose strokes include
    both arms', None for the others (one wrist worn, or one arm's strokes only)."""
    arms = [p for p in parts_of_kind("arm") if PARTS[p].sensor in rec.sensors]
    if len(arms) < 2:
        return [None] * len(laps)
    (left,) = [p for p in arms if PARTS[p].side == "left"]
    (right,) = [p for p in arms if PARTS[p].side == "right"]
    signals = {}
    for part in (left, right):
        cg, _ = canonical_frame(part)
        signals[part] = rec.bone_gyro(PARTS[part].sensor) @ cg.T
    t = rec.t - rec.t[0]
    out: list[float | None] = []
    for t0, t1 in laps:
        inside = _inside(strokes, t0, t1)
        periods = [d for p, _, d, *_ in inside if p == left]
        if not periods or not any(p == right for p, *_ in inside):
            out.append(None)
            continue
        m = (t >= t0) & (t <= t1)
        out.append(arm_phase(signals[left][m], signals[right][m], rec.rate, float(np.median(periods))))
    return out


def _inside(strokes: list[Stroke], t0: float, t1: float) -> list[Stroke]:
    """The strokes that start and end within the lap ``t0``–``t1`` (s)."""
    return [x for x in strokes if x[1] >= t0 and x[1] + x[2] <= t1 + 1e-9]


def _arms_disagree(style: str, phase: float | None) -> bool:
    """Whether the arms' phase contradicts ``style`` (alternating arms for a stroke that
    pulls both together, or the other way round); False when the phase is not known."""
    if phase is None or style not in STROKES:
        return False
    return STROKES[style].alternating != (phase > ALTERNATE_PHASE)


def arm_styles(
    model: StyleModel, rec: Recording, name: str, cut: PartSegments, side: str
) -> tuple[dict, list]:
    """One arm's strokes classified: (what the wrist check found, (part, t0 s from the
    recording's start, duration s, style, probability per style) per stroke). With a
    one-watch map that has axes
    per side, the strokes are also read as the other wrist would read them, and read so
    when more than the model's threshold look like it (``side="auto"``; chosen on the
    library's swimmers, :mod:`~mocapdb.library.wrist_check`)."""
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
    wrist: dict = {
        "read_as": here,
        "looks_like": None,
        "other_wrist_share": None,
        "other_wrist_threshold": None,
        "styles_from": here,
    }
    other_axes = rec.meta.get("other_wrist_axes")
    if other_axes is not None and sum(p.sensor in rec.sensors for p in PARTS.values()) == 1:
        other = opposite(name)
        share, threshold = model.wrist_check(x, *other_wrist_turn(rec.mount(sensor), other_axes, name))
        flip = side == "auto" and share > threshold
        if flip:
            # the other wrist's map, in the bone frame
            m = quat_to_matrix(rec.mount(sensor))
            x = features(other, m.T @ np.asarray(other_axes) @ m)
        wrist["looks_like"] = PARTS[other if share > 0.5 else name].side
        wrist["other_wrist_share"] = round(share, 3)
        wrist["other_wrist_threshold"] = threshold
        wrist["styles_from"] = PARTS[other if flip else name].side
    t_start = float(rec.t[0])
    styles, p = model.probabilities(x)
    far = model.novelty.distances(x) if model.novelty is not None else np.full(len(x), np.nan)
    return wrist, [
        (name, s.t0 - t_start, s.duration, style, dict(zip(styles, row.tolist(), strict=True)), float(k))
        for s, style, row, k in zip(cut.segments, model.predict(x), p, far, strict=True)
    ]


def analyse(
    lib: Library,
    rec: Recording,
    pool_length: float | None = None,
    model: StyleModel | None = None,
    side: str = "auto",
    unsure: float = 0.0,
    lap_thresholds: LapThresholds = DEFAULT_THRESHOLDS,
) -> dict:
    """Bouts, turns and laps of ``rec`` (found with ``lap_thresholds``) and, per lap, its
    style (the vote of its arm strokes against ``lib``'s sensor-only clips), cycles,
    strokes, rates (and with ``pool_length``, m, the distance per stroke): JSON-ready (see
    the module doc).

    ``side``: ``"auto"`` reads each wrist's strokes as from the other wrist when more than
    the style model's threshold of them look so (a watch worn on the other wrist than
    ``--wrist`` said; the threshold chosen on the library's swimmers,
    :func:`~mocapdb.library.wrist_check.choose_wrist_threshold`); ``"as-read"`` trusts the
    column map's side. ``wrists`` says, per arm, the side read, the side its strokes look
    like, the share that look like the other and the threshold (one-watch formats whose map
    has axes per side), and the side whose reading
    gave the styles. The style model is the library version's stored one
    (:func:`~mocapdb.analysis.style.style_model`; one fitted now, with a warning, where
    none is stored) unless ``model`` is given."""
    check(ANALYSE_PARAMS, pool_length=pool_length, side=side, unsure=unsure)
    note = None
    if model is None:
        model, note = style_model(lib)
    laps, turns, bouts = detect_laps(rec, lap_thresholds)
    strokes: list[Stroke] = []
    sides: dict[str, dict] = {}
    for name, cut in segment_parts(rec, parts_of_kind("arm")).items():
        if cut.segments:
            sides[name], found = arm_styles(model, rec, name, cut, side)
            strokes += found
    phases = lap_arm_phases(rec, laps, strokes)
    lap_rows = [
        _lap_entry(a, b, strokes, pool_length, unsure, model.calibration, model.novelty, phase)
        for (a, b), phase in zip(laps, phases, strict=True)
    ]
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
            "novelty": None
            if model.novelty is None
            else {
                "reference_strokes": int(model.novelty.reference.size),
                "reference_laps": int(np.unique(model.novelty.reference_laps).size),
                "unlike_below": UNLIKE_TYPICALITY,
            },
        },
        "warnings": _lap_warnings(lap_rows, note),
        "method": {"side": side, "unsure": unsure, **_lap_method(lap_thresholds)},
    }


def _lap_method(th: LapThresholds) -> dict:
    """The lap detector's settings, as the analysis reports them."""
    return {
        "window_s": th.window_s,
        "active_rad_s": ACTIVE_RAD_S,
        "turn_share": th.turn_share,
        "min_turn_s": th.min_turn_s,
        "min_lap_s": MIN_LAP_S,
        "rest_s": REST_S,
    }


def _lap_warnings(lap_rows: list[dict], note: str | None) -> list[str]:
    """The analysis's warnings: ``note`` (a model fitted now), and the laps given no style
    for being unlike the library or for arms that contradict their vote."""
    unlike = sum(bool(lap["unlike"]) for lap in lap_rows)
    disagree = sum(lap["arms_disagree"] for lap in lap_rows)
    warnings = [note] if note else []
    if disagree:
        warnings.append(
            f"{disagree} of {len(lap_rows)} laps: the strokes read as a style whose arms move otherwise "
            "than these arms do (alternating or together): no style is given for them, strokes counted "
            "as the arms move"
        )
    if unlike:
        warnings.append(
            f"{unlike} of {len(lap_rows)} laps are unlike the library's strokes (further from them than "
            f"{100 * (1 - UNLIKE_TYPICALITY):.0f}% of laps of swimmers new to it): no style is given for them"
        )
    return warnings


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
