"""The report of a reconstruction: per part what drove it and how well it matched, and the
swim metrics a coach reads (stroke and kick rates and counts, body roll, and the laps,
turns and bouts found in the wrist signal)."""

from __future__ import annotations

import numpy as np

from ..core.body import PARTS, STROKES, parts_of_kind, strokes_per_cycle
from ..io.calibration import Calibration
from ..io.recording import Recording
from ..signals.laps import detect_laps
from ..signals.parts import PartSegments, Rhythm
from .match import Match
from .options import ReconstructOptions

__all__ = [
    "DEFINITIONS",
    "LOW_CONFIDENCE",
    "build_report",
    "confidence_warnings",
    "counts_text",
    "cycle_rates",
    "laps",
    "report_text",
]


#: What the report's counts and rates mean (written into every report).
DEFINITIONS = {
    "cycle": "one full revolution of one arm (or one kick cycle of one leg), hand entry to hand entry",
    "stroke": "one arm's pull in crawl and backstroke (two strokes a cycle); one pull of both arms in "
    "breaststroke and butterfly (one a cycle)",
    "cycle_rate_cpm": "arm cycles per minute, mean over the measured arms; None (with cycle_rate_reason) "
    "where no arm's motion is well above the sensor noise (rhythm.snr >= 5) and periodic "
    "(rhythm.periodicity, the autocorrelation one period on, >= 0.5)",
    "stroke_rate_spm": "strokes per minute = cycle_rate_cpm x strokes_per_cycle (of the style)",
    "style": "the stroke most of the arms' best library matches have",
    "body_roll_deg": "the trunk's roll about its long axis, from the waist sensor (None: not measured)",
    "confidence": "the probability that the bones a match supplies (upper arm and hand, thigh and "
    "foot; relative to the trunk) lie within 20 deg of the swimmer's, from how often the library's "
    "own matches at that distance did "
    "(calibrated when the index was built; 0: farther than any it checked; None: too few to know)",
}


def cycle_rates(ps: PartSegments) -> dict:
    """A part's whole cycles and their rate (cycles per minute, from the median duration
    of the confident ones); the rate None, with the reason, where no confident cycle was
    found or the motion is not well above the sensor's noise and periodic
    (:attr:`~mocapdb.signals.parts.PartSegments.rhythm`)."""
    whole = [s for s in ps.segments if not s.partial]
    r = ps.rhythm or Rhythm(float("nan"), float("nan"), None)
    d = np.array([s.duration for s in whole if s.confidence > 0.2])
    reason = r.reason or (None if d.size else "no confident cycle")
    return {
        "cycles": len(whole),
        "rate_cpm": None if reason else round(60.0 / float(np.median(d)), 2),
        "rate_reason": reason,
        "snr": None if np.isnan(r.snr) else r.snr,
        "periodicity": None if np.isnan(r.periodicity) else r.periodicity,
        "swing_deg": None if np.isnan(r.swing_deg) else r.swing_deg,
    }


def _mean_rate(rates: dict[str, dict], sensor: str) -> tuple[float | None, str | None]:
    """The mean of the parts' rates, or None and the parts' reasons (no ``sensor``, when
    no part was measured)."""
    known = [v["rate_cpm"] for v in rates.values() if v["rate_cpm"]]
    if known:
        return round(float(np.mean(known)), 2), None
    return None, "; ".join(f"{p}: {v['rate_reason']}" for p, v in rates.items()) or f"no {sensor} sensor"


def _style(matches: dict[str, list[list[Match]]]) -> str | None:
    """The stroke most of the arms' best matches have (None without arm matches); a tie
    goes to the stroke whose matches are nearer (smaller mean distance), then by name:
    the same answer every run."""
    best = [r[0] for p in parts_of_kind("arm") for r in matches.get(p, []) if r and r[0].stroke in STROKES]
    if not best:
        return None
    votes: dict[str, list[float]] = {}
    for m in best:
        votes.setdefault(m.stroke, []).append(m.distance)
    return min(votes, key=lambda s: (-len(votes[s]), float(np.mean(votes[s])), s))


def stroke_rate(cuts: dict[str, PartSegments], matches: dict[str, list[list[Match]]]) -> float | None:
    """Strokes a minute of a recording's arms (the report's ``stroke_rate_spm``), from their
    segments and matches alone (None when no arm was measured)."""
    arms = {p: cycle_rates(c) for p, c in cuts.items() if PARTS[p].kind == "arm"}
    rate = _mean_rate(arms, "wrist")[0]
    return round(rate * strokes_per_cycle(_style(matches)), 2) if rate else None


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
    t = None if rec.labels is None else rec.t - rec.t[0]  # an hour at 333 Hz: 9.6 MB
    rows = []
    for t0, t1 in found:
        entry: dict = {"t0": round(t0, 2), "t1": round(t1, 2)}
        if t is not None:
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


def _part_entry(source: str, cut: PartSegments | None, matches: list[list[Match]] | None) -> dict:
    """What drove one part: its source, its segments (whole cycles and the partial ones at
    the recording's ends), their matches' distances and confidences, and per segment its
    evidence (which library segment, clip and subject, at what distance and confidence)."""
    if cut is None or not cut.segments or matches is None:
        return {"source": source, "segments": 0, "partial_segments": 0}
    whole = [r for s, r in zip(cut.segments, matches, strict=True) if r and not s.partial]
    d = np.array([r[0].distance for r in whole]) if whole else np.zeros(0)
    c = np.array([r[0].confidence for r in whole]) if whole else np.zeros(0)
    known = c[np.isfinite(c)]
    return {
        "source": source,
        "segments": len(whole),
        "partial_segments": sum(s.partial for s in cut.segments),
        "period_s": round(cut.period, 4),
        "distance_median": round(float(np.median(d)), 4) if d.size else None,
        "distance_max": round(float(np.max(d)), 4) if d.size else None,
        "confidence_median": round(float(np.median(known)), 4) if known.size else None,
        "confident_share": round(float(np.mean(known >= LOW_CONFIDENCE)), 4) if known.size else None,
        "matched_subjects": sorted({r[0].subject for r in matches if r}),
        "matches": [_evidence(s, r[0]) for s, r in zip(cut.segments, matches, strict=True) if r],
    }


def _evidence(seg, m: Match) -> dict:
    """One segment's evidence: its span, whether partial, and its best match."""
    return {
        "t0": round(max(seg.t0, -1e9), 3),
        "t1": round(seg.t1, 3),
        "partial": seg.partial,
        "segment_id": m.segment_id,
        "clip_id": m.clip_id,
        "subject": m.subject,
        "condition": m.condition,
        "stroke": m.stroke,
        "distance": round(m.distance, 6),
        "confidence": None if np.isnan(m.confidence) else round(m.confidence, 4),
    }


#: A part whose median match confidence is below this is warned of: by the library's own
#: matches at such distances, the bones the matches supply are more likely off than within 20°.
LOW_CONFIDENCE = 0.5


#: How far (relative) a given distance per stroke may lie from the laps' before it is said.
TRAVEL_TOLERANCE = 0.25


def travel_warning(report: dict, distance_per_stroke: float, seconds: float) -> str | None:
    """A warning when the distance per stroke a file's root travels by (m) contradicts the
    one the laps of a known pool length give (their median), by more than
    :data:`TRAVEL_TOLERANCE`; ``seconds`` the output's length."""
    per_lap = [
        lap["distance_per_stroke_m"] for lap in report.get("laps", []) if lap.get("distance_per_stroke_m")
    ]
    if not per_lap or not report.get("stroke_rate_spm"):
        return None
    laps_dps = float(np.median(per_lap))
    if abs(distance_per_stroke - laps_dps) <= TRAVEL_TOLERANCE * laps_dps:
        return None
    moved = distance_per_stroke * report["stroke_rate_spm"] / 60.0 * seconds
    pool = report["methods"].get("pool_length_m")
    n = len(per_lap)
    laps_say = f"{n} laps of a {pool:g} m pool give" if n > 1 else f"1 lap of a {pool:g} m pool gives"
    return (
        f"--distance-per-stroke {distance_per_stroke:g} m moves the root {moved:.1f} m in {seconds:.1f} s, "
        f"but {laps_say} {laps_dps:.3g} m a stroke: one of the two is wrong"
    )


def confidence_warnings(parts: dict[str, dict]) -> list[str]:
    """One line per part whose matches' median confidence is low (see :data:`LOW_CONFIDENCE`)
    or unknown."""
    out = []
    for part, entry in parts.items():
        c = entry.get("confidence_median")
        if c is None and entry.get("segments"):
            out.append(
                f"{part}: match confidence unknown (the index holds no calibration: too few library "
                "cycles of this part, or built before calibration; `mocapdb index LIB` calibrates it)"
            )
        if c is not None and c < LOW_CONFIDENCE:
            out.append(
                f"{part}: low match confidence (median {c:.2f}: the chance, by the library's own "
                "matches, that the matched bones are within 20°); expect large errors, or add clips "
                "like this swimmer's"
            )
    return out


def build_report(
    library: tuple[str, int],
    rec: Recording,
    opts: ReconstructOptions,
    cuts: dict[str, PartSegments],
    matches: dict[str, list[list[Match]]],
    sources: dict[str, str],
    roll_deg: tuple[float, float] | None,
    cal: Calibration,
    warnings: list[str],
    timings: dict[str, float],
) -> dict:
    """The JSON report of one reconstruction against ``library`` (its path and version;
    see :data:`DEFINITIONS`); ``sources`` says how each part was rebuilt, ``roll_deg`` is the
    trunk's mean and largest absolute roll, deg (None when no waist sensor measured it).
    ``low_confidence`` holds the warnings of parts whose matches the library's own say
    are unlikely right (:func:`confidence_warnings`); they are among ``warnings`` too."""
    part_entries = {p: _part_entry(src, cuts.get(p), matches.get(p)) for p, src in sources.items()}
    novel = confidence_warnings(part_entries)
    rates = {p: cycle_rates(c) for p, c in cuts.items()}
    for p, v in rates.items():
        part_entries[p]["rhythm"] = v
    arms = {p: v for p, v in rates.items() if PARTS[p].kind == "arm"}
    legs = {p: v for p, v in rates.items() if PARTS[p].kind == "leg"}
    style = _style(matches)
    per_cycle = strokes_per_cycle(style)
    cycle_rate, cycle_why = _mean_rate(arms, "wrist")
    kick_rate, kick_why = _mean_rate(legs, "ankle")
    return {
        "library": str(library[0]),
        "library_version": library[1],
        "recording": {
            "samples": rec.n_samples,
            "rate_hz": rec.rate,
            "sensors": list(rec.sensors),
            "seconds": round(float(rec.t[-1] - rec.t[0]), 3),
        },
        "parts": part_entries,
        "definitions": DEFINITIONS,
        "style": style,
        "strokes_per_cycle": per_cycle,
        "cycle_rate_cpm": cycle_rate,
        "cycle_rate_reason": cycle_why,
        "stroke_rate_spm": round(cycle_rate * per_cycle, 2) if cycle_rate else None,
        "cycles": {p: v["cycles"] for p, v in arms.items()},
        "cycle_rate_per_arm_cpm": {p: v["rate_cpm"] for p, v in arms.items()},
        "kick_cycle_rate_cpm": kick_rate,
        "kick_rate_reason": kick_why,
        "kick_cycles": {p: v["cycles"] for p, v in legs.items()},
        "body_roll_deg": None
        if roll_deg is None
        else {"mean_abs": round(roll_deg[0], 2), "max_abs": round(roll_deg[1], 2)},
        **laps(rec, cuts, per_cycle, opts.pool_length),
        "methods": opts.to_json(),
        "calibration": {"g": cal.g, "still": cal.still, "notes": list(cal.notes)},
        "warnings": [*warnings, *novel],
        "low_confidence": novel,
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
        arms = f"arms: {nm}" + (f" ({r['cycle_rate_reason']})" if r.get("cycle_rate_reason") else "")
    else:
        arms = (
            f"arms ({r['style'] or 'style unknown'}): {r['cycle_rate_cpm']} cycles/min = "
            f"{r['stroke_rate_spm']} strokes/min ({r['strokes_per_cycle']} strokes a cycle)"
        )
    kick = f"{r['kick_cycle_rate_cpm']} leg cycles/min" if r["kick_cycle_rate_cpm"] is not None else nm
    if r["kick_cycle_rate_cpm"] is None and r.get("kick_rate_reason"):
        kick += f" ({r['kick_rate_reason']})"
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
