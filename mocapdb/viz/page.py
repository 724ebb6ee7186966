"""The session page (``mocapdb view``, ``reconstruct --html``, ``analyse --html``): one
self-contained HTML file that animates the reconstructed body (or several overlaid) over
time-aligned strips of each part's match confidence and stroke phases, the laps, turns
and rests, the per-bone error against a truth, a laps table and the evidence of every
segment.

The page works offline, opened from disk: its data is embedded (positions as base64
integers) and its drawing is this package's own script (``view.js``: a canvas
projection of line segments, no third-party code, so nothing to license or fetch).

Frames: every body is drawn in the swim frame (+X the swimming direction, +Y up, metres),
sampled on one grid of ``fps`` frames a second from the first body's first time.
"""

from __future__ import annotations

import base64
import json
import math
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
from numpy.typing import NDArray

from .. import __version__
from ..analysis.evaluate import truth_in_swim_frame
from ..core.atomic import atomic_write_text
from ..core.body import PARTS, part_of_bone
from ..core.errors import InputError
from ..core.params import Param
from ..core.rotations import quat_normalize
from ..core.skeleton import BONES, Motion, forward_kinematics
from ..io.motion import read_motion

__all__ = [
    "PAGE_FPS",
    "Body",
    "Signal",
    "body_from_motion",
    "body_from_parquet",
    "build_page",
    "page_html",
    "read_body",
    "read_report",
    "sensor_signals",
    "write_page",
]

Array = NDArray[np.float64]

#: Frames a second of a page's animation (its file grows ~10 kB per second of swim at 30).
PAGE_FPS = Param("fps", 30.0, "frames a second of the page's animation", low=1, high=100, type=float)

#: At most this many animation frames in one page (~90 MB of page at 60 min × 100 fps).
MAX_PAGE_FRAMES = 400_000

#: Body colours: a truth's first (grey), then the others' in the order they are given.
COLOURS = ("#3c4043", "#e8710a", "#1a73e8", "#188038", "#9334e6", "#d01884")


def colour(k: int, truth: bool) -> str:
    """A body's colour: grey for a truth, else the ``k``-th of the others' (orange first)."""
    return COLOURS[0] if truth else COLOURS[1 + k % (len(COLOURS) - 1)]


@dataclass(frozen=True, eq=False)
class Body:
    """One body to draw: ``points`` (T, 14, 2, 3), each bone's proximal and distal joint
    relative to the root, metres, swim frame, at times ``t`` (T,) s; ``root`` (T, 3) the
    waist's position (zeros when it does not travel)."""

    name: str
    t: Array
    points: Array
    root: Array
    travels: bool = False
    source: str = ""
    report: dict | None = field(default=None, repr=False)
    confidence: dict[str, Array] = field(default_factory=dict, repr=False)


def body_from_motion(motion: Motion, name: str, source: str = "") -> Body:
    """A :class:`Body` of a motion (a BVH read onto the canonical skeleton)."""
    points = forward_kinematics(quat_normalize(motion.rotations), motion.skeleton)
    root = np.asarray(motion.root, dtype=np.float64)
    travels = bool(root.size and np.ptp(root, axis=0).max() > 1e-3)
    return Body(name, np.asarray(motion.t, dtype=np.float64), points, root, travels, source)


def body_from_parquet(path: str | Path, name: str | None = None, fps: float | None = None) -> Body:
    """A :class:`Body` of a reconstruction's Parquet (``reconstruct --parquet``): its bone
    end points, per-part confidence and the report in its metadata; with ``fps``, only the
    frames nearest a grid of that rate (read a row group at a time: an hour's file is
    not held whole)."""
    path = Path(path)
    if not path.is_file():
        raise InputError("no such file" if not path.exists() else "not a regular file", path)
    try:
        f = pq.ParquetFile(path)
        names = f.schema_arrow.names
        need = ["t"] + [f"{b}.{e}{c}" for b in BONES for e in ("p0", "p1") for c in "xyz"]
        missing = [c for c in need if c not in names]
        if missing:
            raise InputError(
                f"is not a mocapdb reconstruction (no {missing[0]} column; reconstruct --parquet writes one)",
                path,
            )
        parts = [p for p in PARTS if f"{p}.confidence" in names]
        numbers = need + [f"{p}.confidence" for p in parts]
        twice = sorted({c for c in numbers if names.count(c) > 1})
        if twice:
            raise InputError(f"its column {twice[0]} is there twice", path)
        wrong = [c for c in numbers if not pa.types.is_floating(f.schema_arrow.field(c).type)]
        if wrong:
            raise InputError(
                f"its column {wrong[0]} is {f.schema_arrow.field(wrong[0]).type}, not a number", path
            )
        t = f.read(columns=["t"]).column("t").to_numpy().astype(np.float64)
        if t.size == 0 or not np.isfinite(t).all() or (np.diff(t) <= 0).any():
            raise InputError("its t column is not increasing finite seconds", path)
        keep = _nearest_rows(t, fps) if fps else np.arange(t.size)
        cols = need[1:] + [f"{p}.confidence" for p in parts]
        out = np.empty((keep.size, len(cols)))
        first = 0
        for g in range(f.num_row_groups):
            rows = f.metadata.row_group(g).num_rows
            at = keep[(keep >= first) & (keep < first + rows)] - first
            if at.size:
                block = f.read_row_group(g, columns=cols).take(pa.array(at))
                lo = int(np.searchsorted(keep, first))
                for j, c in enumerate(cols):
                    out[lo : lo + at.size, j] = block.column(c).to_numpy(zero_copy_only=False)
            first += rows
        meta = f.metadata.metadata or {}
    except (OSError, pa.ArrowException) as exc:
        raise InputError(f"cannot be read as Parquet ({type(exc).__name__})", path) from None
    points = out[:, : 14 * 6].reshape(-1, 14, 2, 3)
    if not np.isfinite(points).all():
        raise InputError("its bone positions are not all finite numbers", path)
    conf = {p: out[:, 14 * 6 + i] for i, p in enumerate(parts)}
    report = None
    if b"mocapdb" in meta:
        try:
            report = json.loads(meta[b"mocapdb"])
        except (ValueError, RecursionError):
            raise InputError("its mocapdb report metadata is not JSON", path) from None
        if not isinstance(report, dict):
            raise InputError("its mocapdb report metadata is not a report", path)
    label = name or str(((report or {}).get("methods") or {}).get("method") or path.stem)
    return Body(label, t[keep], points, np.zeros((keep.size, 3)), False, str(path), report, conf)


def read_report(path: str | Path) -> dict:
    """A JSON report (``reconstruct --report``, ``analyse --json``)."""
    path = Path(path)
    if not path.is_file():
        raise InputError("no such file" if not path.exists() else "not a regular file", path)
    try:
        report = json.loads(path.read_text(encoding="utf-8"))
    except (UnicodeDecodeError, ValueError):
        raise InputError("is not a JSON report", path) from None
    except RecursionError:
        raise InputError("is not a JSON report this reader takes (nested too deeply)", path) from None
    if not isinstance(report, dict):
        raise InputError("is not a JSON report (not an object)", path)
    return report


def _nearest_rows(t: Array, fps: float) -> NDArray[np.int64]:
    """Row numbers (sorted, unique) of the samples nearest a grid of ``fps`` over ``t``."""
    grid = _grid(float(t[0]), float(t[-1]), fps)
    return np.unique(_nearest(t, grid))


def _grid(t0: float, t1: float, fps: float) -> Array:
    span = (t1 - t0) * fps
    n = int(math.floor(span + 1e-9)) + 1 if math.isfinite(span) else MAX_PAGE_FRAMES + 1
    if n > MAX_PAGE_FRAMES:
        raise InputError(
            f"{n} animation frames at {fps:g} fps is more than a page holds ({MAX_PAGE_FRAMES}): "
            "give a lower --fps",
            "view",
        )
    return t0 + np.arange(n) / fps


def _nearest(t: Array, grid: Array) -> NDArray[np.int64]:
    """Index of the sample of ``t`` nearest each time of ``grid``."""
    hi = np.clip(np.searchsorted(t, grid), 1, max(t.size - 1, 1))
    lo = hi - 1
    if t.size == 1:
        return np.zeros(grid.size, dtype=np.int64)
    return np.where(np.abs(t[hi] - grid) < np.abs(grid - t[lo]), hi, lo).astype(np.int64)


def _on_grid(body: Body, grid: Array) -> tuple[Array, Array, dict[str, Array], Array]:
    """The body's points, root and confidence at the grid's times (linear between samples;
    confidence from the nearest sample), and which grid times it covers."""
    inside = (grid >= body.t[0] - 1e-9) & (grid <= body.t[-1] + 1e-9)
    pos = np.interp(grid, body.t, np.arange(body.t.size))
    lo = np.clip(np.floor(pos).astype(np.int64), 0, body.t.size - 1)
    hi = np.minimum(lo + 1, body.t.size - 1)
    w = (pos - lo)[:, None, None, None]
    points = body.points[lo] * (1 - w) + body.points[hi] * w
    root = body.root[lo] * (1 - w[:, 0, 0]) + body.root[hi] * w[:, 0, 0]
    near = _nearest(body.t, grid)
    conf = {p: np.where(inside, c[near], np.nan) for p, c in body.confidence.items()}
    return points, root, conf, inside


def direction_error_deg(points: Array, truth: Array) -> Array:
    """Per frame and bone (T, 14): the angle (deg) between the bone directions (distal
    minus proximal joint) of two bodies."""
    a = points[:, :, 1] - points[:, :, 0]
    b = truth[:, :, 1] - truth[:, :, 0]
    cos = np.sum(a * b, axis=-1) / np.maximum(np.linalg.norm(a, axis=-1) * np.linalg.norm(b, axis=-1), 1e-12)
    return np.degrees(np.arccos(np.clip(cos, -1.0, 1.0)))


def _b64(a: NDArray) -> str:
    return base64.b64encode(np.ascontiguousarray(a).tobytes()).decode("ascii")


def _bytes_of(values: Array, scale: float, top: int = 254) -> str:
    """``values`` × ``scale`` rounded into 0–``top`` bytes, 255 where unknown (NaN)."""
    v = np.asarray(values, dtype=np.float64) * scale
    out = np.where(np.isfinite(v), np.clip(np.rint(np.nan_to_num(v)), 0, top), 255).astype(np.uint8)
    return _b64(out)


#: The report's fields that hold lists of spans (each an object with numbers t0, t1).
_SPANS = ("laps", "turns", "bouts")
#: Its fields the page reads as objects.
_OBJECTS = ("recording", "methods", "body_roll_deg", "wrists", "counts")


def check_report(report: dict, where: str | Path = "report") -> dict:
    """``report`` as the page reads it, or one line on the first field of the wrong shape
    (a list that is not one, a span without numbers); numbers that are not finite become
    null (JSON has no NaN)."""
    clean = json.loads(json.dumps(report, default=str), parse_constant=lambda _: None)

    def wrong(what: str) -> InputError:
        return InputError(f"its report's {what}: not a mocapdb report", where)

    for key in (*_SPANS, "warnings", "low_confidence"):
        if key in clean and not isinstance(clean[key], list):
            raise wrong(f"{key} is not a list")
    spans = [(k, x) for k in _SPANS for x in clean.get(k, [])]
    parts = clean.get("parts", {})
    if not isinstance(parts, dict) or not all(isinstance(v, dict) for v in parts.values()):
        raise wrong("parts is not an object of parts")
    for p, info in parts.items():
        if not isinstance(info.get("matches", []), list):
            raise wrong(f"{p} matches is not a list")
        spans += [(f"{p} matches", m) for m in info.get("matches", [])]
    for key, x in spans:
        if not isinstance(x, dict) or not all(isinstance(x.get(t), int | float) for t in ("t0", "t1")):
            raise wrong(f"{key} holds an entry without t0 and t1 seconds")
    for key in _OBJECTS:
        if key in clean and not isinstance(clean[key], dict | None):
            raise wrong(f"{key} is not an object")
    if "library" in clean and not isinstance(clean["library"], str | dict | None):
        raise wrong("library is neither a path nor an object")
    return clean


def _summary(report: dict | None) -> dict:
    """The report's fields the page shows (JSON-safe, small)."""
    if not report:
        return {}
    report = check_report(report)
    keep = (
        "library",
        "library_version",
        "recording",
        "style",
        "strokes_per_cycle",
        "cycle_rate_cpm",
        "stroke_rate_spm",
        "kick_cycle_rate_cpm",
        "body_roll_deg",
        "laps",
        "turns",
        "bouts",
        "rests_s",
        "warnings",
        "low_confidence",
        "methods",
        "wrists",
        "counts",
    )
    out = {k: report[k] for k in keep if k in report}
    parts = {}
    for p, info in (report.get("parts") or {}).items():
        if isinstance(info, dict):
            parts[p] = {k: v for k, v in info.items() if k not in ("rhythm",)}
    out["parts"] = parts
    return out


@dataclass(frozen=True, eq=False)
class Signal:
    """A sensor signal drawn as a strip: ``values`` at times ``t`` (s), in ``unit``."""

    name: str
    t: Array
    values: Array
    unit: str


def sensor_signals(rec, fps: float = 30.0) -> list[Signal]:
    """Each sensor's angular speed ``|gyro|`` (deg/s) of a recording, at the samples nearest
    a grid of ``fps`` (only those rows are read: a spilled recording is not paged in)."""
    rows = _nearest_rows(np.asarray(rec.t), fps)
    t = np.asarray(rec.t)[rows]
    out = []
    for i, name in enumerate(rec.sensors):
        g = np.asarray(rec.gyro[rows, i], dtype=np.float64)
        out.append(
            Signal(f"{name.replace('_', ' ')} |gyro|", t, np.degrees(np.linalg.norm(g, axis=1)), "deg/s")
        )
    return out


def page_html(
    bodies: list[Body],
    report: dict | None = None,
    title: str = "",
    fps: float = 30.0,
    truth: int | None = None,
    duration: tuple[float, float] | None = None,
    signals: list[Signal] = (),
) -> str:
    """The session page (HTML text) of ``bodies`` (drawn overlaid, in :data:`COLOURS`) and
    a report (its parts' matches, laps, turns, bouts, warnings); ``truth`` the index of
    the body the others are scored against (per-bone direction error over time);
    ``signals`` drawn as strips too. With no body (``analyse --html``), ``duration``
    (s, s) spans the strips."""
    if bodies:  # every body's span: a short truth does not cut the reconstruction
        t0, t1 = min(float(b.t[0]) for b in bodies), max(float(b.t[-1]) for b in bodies)
    elif duration is not None:
        t0, t1 = duration
    else:
        raise InputError("nothing to show: give a reconstruction or a report with laps", "view")
    grid = _grid(t0, t1, fps)
    on = [_on_grid(b, grid) for b in bodies]
    # the strips show the confidence of the first body that is not the truth and has one
    main = next((i for i, b in enumerate(bodies) if i != truth and b.confidence), None)
    data = {
        "title": title,
        "version": __version__,
        "t0": t0,
        "t1": t1,
        "fps": fps,
        "frames": int(grid.size),
        "bones": [[bone, part_of_bone(bone) or ""] for bone in BONES],
        "bodies": [
            _drawn(b, on[i][0], on[i][1], on[i][3], i - (truth is not None), i == truth)
            for i, b in enumerate(bodies)
        ],
        "travels": bool(bodies) and all(b.travels for b in bodies),
        "confidence": {p: _bytes_of(c, 100.0, 100) for p, c in on[main][2].items()}
        if main is not None
        else {},
        "errors": _errors(bodies, on, truth) if truth is not None else [],
        "signals": [_signal_strip(sig, grid) for sig in signals],
        "report": _summary(report),
    }
    text = json.dumps(data, separators=(",", ":"), allow_nan=False)
    # no "<" at all in the data: nothing in it can close the script element or open a
    # comment that changes how the rest is parsed (JSON reads \u003c back as "<")
    text = text.replace("<", "\\u003c")
    template = resources.files(__package__).joinpath("view.html").read_text(encoding="utf-8")
    script = resources.files(__package__).joinpath("view.js").read_text(encoding="utf-8")
    page = template.replace("/*MOCAPDB_SCRIPT*/", script)
    page = page.replace("<!--MOCAPDB_TITLE-->", _escape(title or "mocapdb session"))
    return page.replace("/*MOCAPDB_DATA*/", text)


def _drawn(b: Body, points: Array, root: Array, inside: Array, k: int, truth: bool) -> dict:
    """A body as the page draws it: joints in whole millimetres from the root (int16),
    the root's track (float32, when it travels), which frames it covers."""
    mm = np.rint(np.clip(points, -32.0, 32.0) * 1000).astype("<i2")
    return {
        "name": b.name,
        "colour": colour(k, truth),
        "truth": truth,
        "points": _b64(mm),
        "root": _b64(root.astype("<f4")) if b.travels else None,
        "covers": _b64(inside.astype(np.uint8)),
        "source": b.source,
    }


def _errors(bodies: list[Body], on: list, truth: int) -> list[dict]:
    """Per body but the truth: its bone-direction error against the truth per frame (deg;
    all bones, arms, legs) and its mean."""
    tp, _, _, tin = on[truth]
    groups = {"all bones": list(range(14))}
    for kind in ("arm", "leg"):
        groups[f"{kind}s"] = [k for k, bone in enumerate(BONES) if (part_of_bone(bone) or "").endswith(kind)]
    out = []
    for i, (b, (points, _, _, inside)) in enumerate(zip(bodies, on, strict=True)):
        if i == truth:
            continue
        err = direction_error_deg(points, tp)
        err[~(inside & tin)] = np.nan
        if not np.isfinite(err).any():  # the two never overlap in time: nothing to score
            continue
        out.append(
            {
                "name": b.name,
                "colour": colour(i - (i > truth), False),
                "mean_deg": round(float(np.nanmean(err)), 2) if np.isfinite(err).any() else None,
                "per_bone_deg": [
                    round(float(e[np.isfinite(e)].mean()), 2) if np.isfinite(e).any() else None for e in err.T
                ],
                "series": {g: _bytes_of(_frame_means(err[:, k]), 1.0, 180) for g, k in groups.items()},
            }
        )
    return out


def _frame_means(err: Array) -> Array:
    """The mean of each frame's bones (NaN where none is scored), without numpy's warning
    for the empty ones."""
    n = np.isfinite(err).sum(axis=1)
    return np.where(n > 0, np.nansum(err, axis=1) / np.maximum(n, 1), np.nan)


def _signal_strip(sig: Signal, grid: Array) -> dict:
    """A signal on the page's grid (nearest sample) in bytes of its 99.5th percentile."""
    v = np.where(np.isfinite(sig.values), sig.values, np.nan)
    top = max(float(np.nanpercentile(v, 99.5)) if np.isfinite(v).any() else 1.0, 1e-9)
    at = _nearest(sig.t, grid)
    inside = (grid >= sig.t[0] - 1e-9) & (grid <= sig.t[-1] + 1e-9)
    values = _bytes_of(np.where(inside, v[at], np.nan) * (254 / top), 1.0)
    return {"name": sig.name, "unit": sig.unit, "top": round(top, 3), "values": values}


def _escape(text: str) -> str:
    return text.replace("&", "&amp;").replace("<", "&lt;").replace(">", "&gt;")


def write_page(path: str | Path, html: str) -> Path:
    """Write the page atomically."""
    return atomic_write_text(path, html)


def read_body(
    path: str | Path,
    name: str | None = None,
    fps: float | None = None,
    rig: str = "auto",
    scale: float | str = "auto",
    condition: str | None = None,
) -> Body:
    """A :class:`Body` of a reconstruction's Parquet or of a BVH file (any rig, mapped onto
    the canonical skeleton); with ``condition``, a BVH truth is first aligned into the swim
    frame as ``eval`` aligns it (``underwater``: a studio's Y-up capture)."""
    path = Path(path)
    if path.suffix.lower() == ".parquet":
        return body_from_parquet(path, name, fps)
    if path.suffix.lower() != ".bvh":
        raise InputError("the page shows a reconstruction (.parquet) or a motion (.bvh)", path)
    if not path.is_file():  # a FIFO with no writer would be waited on for ever
        raise InputError("no such file" if not path.exists() else "not a regular file", path)
    motion = read_motion(path, rig=rig, scale=scale)
    if condition is not None:
        motion = truth_in_swim_frame(motion, condition)
    return body_from_motion(motion, name or path.stem, str(path))


def build_page(
    inputs: list[str | Path],
    truth: str | Path | None = None,
    report: str | Path | dict | None = None,
    names: list[str] | None = None,
    fps: float = 30.0,
    title: str = "",
    condition: str = "underwater",
    rig: str = "auto",
    scale: float | str = "auto",
) -> str:
    """The session page of reconstructions or motions ``inputs`` (``.parquet`` from
    ``reconstruct --parquet``, or ``.bvh``), overlaid, with a ``truth`` (BVH or Parquet,
    scored against) drawn first; the report is ``report`` (a JSON file or a dict), else the
    first input's own (a reconstruction Parquet carries it)."""
    names = list(names or [])
    if names and len(names) != len(inputs):
        raise InputError(f"{len(names)} names for {len(inputs)} inputs: give one name per input", "--names")
    bodies = []
    if truth is not None:
        bodies.append(read_body(truth, "truth", fps, rig, scale, condition))
    for i, p in enumerate(inputs):
        bodies.append(read_body(p, names[i] if names else None, fps, rig, scale))
    if isinstance(report, dict):
        rep = report
    elif report is not None:
        rep = read_report(report)
    else:
        rep = next((b.report for b in bodies if b.report), None)
    if rep is not None:  # a report of the wrong shape is one line, not a page that fails to load
        where = report if isinstance(report, str | Path) else next((b.source for b in bodies if b.report), "")
        check_report(rep, where or "report")
    seen: dict[str, int] = {}
    for i, b in enumerate(bodies):  # two inputs of one method: tell them apart
        if b.name in seen:
            bodies[i] = Body(
                f"{b.name} ({Path(b.source).stem})",
                b.t,
                b.points,
                b.root,
                b.travels,
                b.source,
                b.report,
                b.confidence,
            )
        seen[b.name] = i
    if not title:
        title = "mocapdb · " + ", ".join(Path(p).name for p in inputs)
    return page_html(bodies, rep, title, fps, truth=0 if truth is not None else None)
