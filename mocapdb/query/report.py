"""The report of a reconstruction: per part what drove it and how well it matched, and the
swim metrics a coach reads (stroke and kick rates and counts, body roll, and the laps,
turns and bouts found in the wrist signal)."""

from __future__ import annotations

import numpy as np

from ..core.body import PARTS, SENSORS, STROKES, parts_of_kind, strokes_per_cycle
from ..io.calibration import Calibration
from ..io.recording import Recording
from ..signals.laps import detect_laps
from ..signals.parts import PartSegments
from . import reconstruct as R
from .match import Match
from .options import ReconstructOptions

__all__ = [
    "DEFINITIONS",
    "NOVEL",
    "build_report",
    "counts_text",
    "cycle_rates",
    "laps",
    "quality_warnings",
    "report_text",
]


#: What the report's counts and rates mean (written into every report).
DEFINITIONS = {
    "cycle": "one full revolution of one arm (or one kick cycle of one leg), hand entry to hand entry",
    "stroke": "one arm's pull in crawl and backstroke (two strokes a cycle); one pull of both arms in "
    "breaststroke and butterfly (one a cycle)",
    "cycle_rate_cpm": "arm cycles per minute, mean over the measured arms",
    "stroke_rate_spm": "strokes per minute = cycle_rate_cpm x strokes_per_cycle (of the style)",
    "style": "the stroke most of the arms' best library matches have",
    "body_roll_deg": "the trunk's roll about its long axis, from the waist sensor (None: not measured)",
}


def cycle_rates(ps: PartSegments) -> dict:
    """Cycles found in a part and their rate (cycles per minute, from the median duration
    of the confident ones; None if none is)."""
    d = np.array([s.duration for s in ps.segments if s.confidence > 0.2])
    if d.size == 0:
        return {"cycles": len(ps.segments), "rate_cpm": None}
    return {"cycles": len(ps.segments), "rate_cpm": round(60.0 / float(np.median(d)), 2)}


def _style(matches: dict[str, list[list[Match]]]) -> str | None:
    """The stroke most of the arms' best matches have (None without arm matches)."""
    votes = [
        r[0].stroke for p in parts_of_kind("arm") for r in matches.get(p, []) if r and r[0].stroke in STROKES
    ]
    return max(set(votes), key=votes.count) if votes else None


def span_rates(durations: dict[str, np.ndarray], per_cycle: int, pool_length: float | None) -> dict:
    """Cycles, strokes and rates of one span of swimming (a bout, a lap) from each arm's
    cycle durations (s): per arm its cycles (those within 35 % of the median: a glide or a
    turn is no cycle) and rate; the arms' mean cycles times ``per_cycle`` strokes; with
    ``pool_length`` (m) the distance per stroke and per cycle, the span taken as one length."""
    entry: dict = {}
    rates, counts = [], []
    for part, d in durations.items():
        if d.size >= 2:
            med = float(np.median(d))
            d = d[np.abs(d - med) < 0.35 * med]  # drop cycles broken by a turn or a glide
        rate = round(60.0 / float(np.median(d)), 2) if d.size else None
        entry[part] = {"cycles": int(d.size), "cycle_rate_cpm": rate}
        counts.append(int(d.size))
        if rate:
            rates.append(rate)
    cycles = float(np.mean(counts)) if counts else 0.0
    entry["cycles"] = round(cycles, 1)
    entry["strokes"] = int(round(cycles * per_cycle))
    entry["cycle_rate_cpm"] = round(float(np.mean(rates)), 2) if rates else None
    entry["stroke_rate_spm"] = round(float(np.mean(rates)) * per_cycle, 2) if rates else None
    if pool_length is not None:
        entry["length_m"] = pool_length
        entry["distance_per_stroke_m"] = (
            round(pool_length / entry["strokes"], 3) if entry["strokes"] else None
        )
        entry["distance_per_cycle_m"] = round(pool_length / cycles, 3) if cycles else None
    return entry


def laps(
    rec: Recording, segments: dict[str, PartSegments], per_cycle: int = 2, pool_length: float | None = None
) -> dict:
    """The laps, turns and bouts of a recording from its wrist signal
    (:func:`~mocapdb.signals.laps.detect_laps`), and per lap its cycles and strokes (``per_cycle``
    strokes an arm cycle), cycle and stroke rates, with ``pool_length`` (m) the distance
    per stroke and per cycle, and its most common label when the recording is labelled."""
    if not any(PARTS[p].sensor in rec.sensors for p in parts_of_kind("arm")):
        return {"laps": [], "turns": [], "bouts": []}
    found, turns, bouts = detect_laps(rec)
    names = {int(k): v for k, v in rec.meta.get("label_names", {}).items()}  # the format's [labels]
    t = rec.t - rec.t[0]
    rows = []
    for t0, t1 in found:
        entry: dict = {"t0": round(t0, 2), "t1": round(t1, 2)}
        if rec.labels is not None:
            inside = rec.labels[(t >= t0) & (t <= t1)]
            common = int(np.bincount(inside[inside >= 0]).argmax()) if (inside >= 0).any() else -1
            entry["label"] = names.get(common, str(common))
        start = float(rec.t[0])
        durations = {
            part: np.array(
                [s.duration for s in segments[part].segments if s.t0 - start >= t0 and s.t1 - start <= t1]
            )
            for part in parts_of_kind("arm")
            if part in segments
        }
        entry.update(span_rates(durations, per_cycle, pool_length))
        rows.append(entry)
    return {
        "laps": rows,
        "turns": [{"t0": round(a, 2), "t1": round(b, 2)} for a, b in turns],
        "bouts": [{"t0": rows[b[0]]["t0"], "t1": rows[b[-1]]["t1"], "laps": len(b)} for b in bouts],
    }


def _part_entry(result: R.PartResult, cut: PartSegments | None, matches: list[list[Match]] | None) -> dict:
    if cut is None or not cut.segments or matches is None:
        return {"source": result.source, "segments": 0}
    d = np.array([m[0].distance for m in matches if m])
    q = np.array([m[0].quality for m in matches if m])
    known = q[np.isfinite(q)]
    return {
        "source": result.source,
        "segments": len(cut.segments),
        "period_s": round(cut.period, 4),
        "distance_median": round(float(np.median(d)), 4),
        "distance_max": round(float(np.max(d)), 4),
        "quality_median": round(float(np.median(known)), 4) if known.size else None,
        "outside_library": round(float(np.mean(known == 0.0)), 4) if known.size else None,
        "novelty_median": _novelty(matches),
        "matched_subjects": sorted({m[0].subject for m in matches if m}),
    }


#: A part whose median match distance exceeds this many times the library's own median
#: distance between subjects is reported as outside what the library has seen. Measured
#: (the demo library): arms of the synthetic held-out swim 18-28×, of the real CMU crawl
#: 1600-2900×; legs 114-129× and 117-400× (legs do not separate; the hinge legs err
#: 1.6° on the synthetic swim and 12-24° on the real one).
NOVEL = 200.0


def _novelty(matches: list[list[Match]]) -> float | None:
    v = np.array([r[0].novelty for r in matches if r])
    v = v[np.isfinite(v)]
    return round(float(np.median(v)), 2) if v.size else None


def quality_warnings(matches: dict[str, list[list[Match]]]) -> list[str]:
    """One line per part whose matches lie outside what the library has seen."""
    out = []
    for part, rows in matches.items():
        novelty = _novelty(rows)
        if novelty is not None and novelty > NOVEL:
            out.append(
                f"{part}: matches lie outside what the library has seen (median distance {novelty:.0f}× "
                "the library's own between subjects); expect large errors, or add clips like this swimmer's"
            )
    return out


def build_report(
    library: tuple[str, int],
    rec: Recording,
    opts: ReconstructOptions,
    cuts: dict[str, PartSegments],
    matches: dict[str, list[list[Match]]],
    parts: dict[str, R.PartResult],
    roll: np.ndarray,
    cal: Calibration,
    warnings: list[str],
    timings: dict[str, float],
) -> dict:
    """The JSON report of one reconstruction against ``library`` (its path and version;
    see :data:`DEFINITIONS`; roll in deg, None when no waist sensor measured it).
    ``outside_library`` holds the warnings of parts whose matches lie far outside the
    library (:func:`quality_warnings`); they are among ``warnings`` too."""
    novel = quality_warnings(matches)
    rates = {p: cycle_rates(c) for p, c in cuts.items()}
    arms = {p: v for p, v in rates.items() if PARTS[p].kind == "arm"}
    legs = {p: v for p, v in rates.items() if PARTS[p].kind == "leg"}
    arm_rates = [v["rate_cpm"] for v in arms.values() if v["rate_cpm"]]
    leg_rates = [v["rate_cpm"] for v in legs.values() if v["rate_cpm"]]
    style = _style(matches)
    per_cycle = strokes_per_cycle(style)
    cycle_rate = round(float(np.mean(arm_rates)), 2) if arm_rates else None
    waist = next((s for s, v in SENSORS.items() if v.bone == "trunk"), None)
    roll_deg = np.degrees(roll) if waist in rec.sensors else None
    return {
        "library": str(library[0]),
        "library_version": library[1],
        "recording": {
            "samples": rec.n_samples,
            "rate_hz": rec.rate,
            "sensors": list(rec.sensors),
            "seconds": round(float(rec.t[-1] - rec.t[0]), 3),
        },
        "parts": {p: _part_entry(r, cuts.get(p), matches.get(p)) for p, r in parts.items()},
        "definitions": DEFINITIONS,
        "style": style,
        "strokes_per_cycle": per_cycle,
        "cycle_rate_cpm": cycle_rate,
        "stroke_rate_spm": round(cycle_rate * per_cycle, 2) if cycle_rate else None,
        "cycles": {p: v["cycles"] for p, v in arms.items()},
        "cycle_rate_per_arm_cpm": {p: v["rate_cpm"] for p, v in arms.items()},
        "kick_cycle_rate_cpm": round(float(np.mean(leg_rates)), 2) if leg_rates else None,
        "kick_cycles": {p: v["cycles"] for p, v in legs.items()},
        "body_roll_deg": None
        if roll_deg is None
        else {
            "mean_abs": round(float(np.mean(np.abs(roll_deg))), 2),
            "max_abs": round(float(np.max(np.abs(roll_deg))), 2),
        },
        **laps(rec, cuts, per_cycle, opts.pool_length),
        "methods": opts.to_json(),
        "calibration": {"g": cal.g, "still": cal.still, "notes": list(cal.notes)},
        "warnings": [*warnings, *novel],
        "outside_library": novel,
        "seconds": {k: round(v, 4) for k, v in timings.items()},
    }


# ---------------------------------------------------------------------------- as text


def counts_text(r: dict) -> str:
    """'4 laps in 1 bout, 3 turns' of a report or an analysis."""

    def n(key: str, word: str) -> str:
        return f"{len(r[key])} {word}{'' if len(r[key]) == 1 else 's'}"

    return f"{n('laps', 'lap')} in {n('bouts', 'bout')}, {n('turns', 'turn')}"


def report_text(r: dict) -> list[str]:
    """The swim metrics of a reconstruction report as a coach reads them; unknown is said."""
    nm = "not measured"
    if r["cycle_rate_cpm"] is None:
        arms = f"arms: {nm}"
    else:
        arms = (
            f"arms ({r['style'] or 'style unknown'}): {r['cycle_rate_cpm']} cycles/min = "
            f"{r['stroke_rate_spm']} strokes/min ({r['strokes_per_cycle']} strokes a cycle)"
        )
    kick = f"{r['kick_cycle_rate_cpm']} leg cycles/min" if r["kick_cycle_rate_cpm"] is not None else nm
    roll = r["body_roll_deg"]
    roll_text = f"mean {roll['mean_abs']}° max {roll['max_abs']}°" if roll else f"{nm} (no waist sensor)"
    lines = [arms, f"kick: {kick}", f"body roll: {roll_text}"]
    for i, b in enumerate(r["laps"], 1):
        rate = f"{b['stroke_rate_spm']} strokes/min" if b["stroke_rate_spm"] is not None else f"rate {nm}"
        dps = f", {b['distance_per_stroke_m']} m a stroke" if b.get("distance_per_stroke_m") else ""
        label = f" {b['label']}" if "label" in b else ""
        lines.append(f"lap {i} {b['t0']:.1f}–{b['t1']:.1f} s{label}: {b['strokes']} strokes, {rate}{dps}")
    if r["laps"]:
        lines.append(counts_text(r))
    return lines
