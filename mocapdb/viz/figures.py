"""Pictures of motions (matplotlib, imported only here and only when drawing)."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from ..core.atomic import atomic_write
from ..core.body import PART_KINDS, PARTS, STROKES, part_of_bone, parts_of_kind
from ..core.params import Param, options_class, table
from ..core.rotations import quat_apply
from ..core.skeleton import BONE_INDEX, BONES, Motion
from ..signals.parts import segment_parts

__all__ = [
    "RENDER_PARAMS",
    "RenderOptions",
    "bouts_figure",
    "confidence_strip",
    "error_bars",
    "overlay_strip",
    "recorded_study_figure",
    "render",
    "render_gif",
    "stick_strip",
    "view_axes",
]

Array = NDArray[np.float64]


def _colour(bone: str) -> str:
    """Left blue, right red (legs lighter), trunk and head black."""
    part = part_of_bone(bone)
    if part is None:
        return "black"
    return {
        ("left", "arm"): "tab:blue",
        ("right", "arm"): "tab:red",
        ("left", "leg"): "lightskyblue",
        ("right", "leg"): "salmon",
    }[(PARTS[part].side, PARTS[part].kind)]


def _save(fig, path: Path, layout: bool = True) -> Path:
    """Lay out (unless laid out already), write a PNG at 90 dpi (atomically: never half
    a picture) and close ``fig``."""
    import matplotlib.pyplot as plt

    if layout:
        fig.tight_layout()
    try:
        kind = Path(path).suffix.lstrip(".").lower() or "png"  # the temporary name has no suffix
        return atomic_write(path, lambda tmp: fig.savefig(tmp, dpi=90, format=kind))
    finally:
        plt.close(fig)


def view_axes(motion: Motion) -> tuple[Array, Array, Array]:
    """(horizontal, up, lateral) unit axes of a side view of ``motion``.

    ``up`` is the motion's up; ``horizontal`` the mean trunk direction flattened to the
    ground when the body is horizontal, otherwise the mean facing direction (standing).
    """
    up = motion.up
    trunk = quat_apply(motion.bone("trunk"), np.array([1.0, 0.0, 0.0])).mean(axis=0)
    face = quat_apply(motion.bone("trunk"), np.array([0.0, -1.0, 0.0])).mean(axis=0)
    flat = trunk - np.dot(trunk, up) * up
    if np.linalg.norm(flat) < 0.5 * np.linalg.norm(trunk):
        flat = face - np.dot(face, up) * up
    h = flat / np.linalg.norm(flat)
    return h, up, np.cross(h, up)


def _draw(ax, pos: Array, a: Array, b: Array) -> None:
    for i, bone in enumerate(BONES):
        p = pos[i] @ np.stack([a, b], axis=1)
        ax.plot(p[:, 0], p[:, 1], color=_colour(bone), lw=2.2 if bone[0] in "lr" else 3.0)
    # shoulder and hip girdles
    for kind in PART_KINDS:
        left, right = (PARTS[p].bone_indices[0] for p in parts_of_kind(kind))
        seg = np.stack([pos[left, 0], pos[right, 0]]) @ np.stack([a, b], axis=1)
        ax.plot(seg[:, 0], seg[:, 1], color="grey", lw=1.5)
    head = pos[BONE_INDEX["head"], 1] @ np.stack([a, b], axis=1)
    ax.plot(*head, "o", color="black", ms=5)


def _square(ax, reach: float) -> None:
    """An equal-aspect view ±``reach`` m without ticks, the ground line faint."""
    ax.set_xlim(-reach, reach)
    ax.set_ylim(-reach, reach)
    ax.set_aspect("equal")
    ax.set_xticks([])
    ax.set_yticks([])
    ax.axhline(0, color="lightgrey", lw=0.5, zorder=0)


def stick_strip(
    motions: Sequence[tuple[str, Motion]],
    times: Sequence[float] | None = None,
    path: str | Path = "strip.png",
    phases: int = 6,
    title: str = "",
    confidence: tuple[Array, dict[str, Array]] | None = None,
) -> Path:
    """A PNG grid of stick figures: one row per (label, motion), side and front view at
    each of ``times`` (default: ``phases`` instants over the first second); with
    ``confidence`` (times in s and per part the match confidence per frame, as
    :func:`~mocapdb.query.result.read_confidence` reads them) a confidence strip under it,
    the instants drawn marked."""
    plt = _plt()
    path = Path(path)
    n_t = len(times) if times is not None else phases
    rows = 2 * len(motions)
    heights = [1.8] * rows + ([0.35 * len(confidence[1]) + 0.5] if confidence else [])
    fig = plt.figure(figsize=(1.9 * n_t, sum(heights)))
    grid = fig.add_gridspec(len(heights), n_t, height_ratios=heights)
    for r, (label, m) in enumerate(motions):
        ts = np.asarray(times if times is not None else np.linspace(0, 1.0, phases, endpoint=False)) + m.t[0]
        frames = np.clip(np.searchsorted(m.t, ts), 0, m.n_frames - 1)
        h, up, lat = view_axes(m)
        reach = 1.1 * float(m.skeleton.lengths[[0, 2, 3, 4]].sum())
        for c, f in enumerate(frames):
            for k, (a, b, name) in enumerate(((h, up, "side"), (lat, up, "front"))):
                ax = fig.add_subplot(grid[2 * r + k, c])
                _draw(ax, m.positions[f], a, b)
                _square(ax, reach)
                if c == 0:
                    ax.set_ylabel(f"{label}\n{name}", fontsize=8)
                if r == 0 and k == 0:
                    ax.set_title(f"t={m.t[f] - m.t[0]:.2f}s", fontsize=8)
    if confidence:
        marks = [float(m.t[f] - m.t[0]) for f in frames] if motions else []
        confidence_strip(fig.add_subplot(grid[rows, :]), *confidence, marks=marks)
    if title:
        fig.suptitle(title, fontsize=10)
    return _save(fig, path)


def confidence_strip(ax, t: Array, confidence: dict[str, Array], marks: Sequence[float] = ()) -> None:
    """Per part a band along time (s from the first sample) coloured by the match
    confidence, red 0 to green 1, grey where unknown; ``marks`` drawn as ticks."""
    import matplotlib as mpl

    parts = list(confidence)
    image = np.ma.masked_invalid(np.stack([np.asarray(confidence[p], dtype=np.float64) for p in parts]))
    cmap = mpl.colormaps["RdYlGn"].with_extremes(bad="lightgrey")
    t0 = float(t[0]) if t.size else 0.0
    end = float(t[-1] - t0) if t.size > 1 else 1.0
    shown = ax.imshow(
        image, aspect="auto", cmap=cmap, vmin=0.0, vmax=1.0, interpolation="nearest",
        extent=(0.0, end, len(parts) - 0.5, -0.5),
    )  # fmt: skip
    ax.set_yticks(range(len(parts)), parts, fontsize=7)
    ax.set_xlabel("time (s); match confidence: the chance the matched bones are within 20°", fontsize=7)
    ax.tick_params(axis="x", labelsize=7)
    for y in np.arange(len(parts) - 1) + 0.5:
        ax.axhline(y, color="white", lw=1.5)
    for x in marks:
        ax.axvline(x, color="black", lw=0.8)
    bar = ax.figure.colorbar(shown, ax=ax, fraction=0.025, pad=0.01)
    bar.ax.tick_params(labelsize=6)


#: How each motion of an overlay is drawn: colour, line style, width.
_OVERLAY = (("black", "-", 2.6), ("tab:blue", "-", 1.8), ("tab:orange", "--", 1.8), ("tab:green", ":", 1.8))


def overlay_strip(
    motions: Sequence[tuple[str, Motion]],
    times: Sequence[float],
    path: str | Path = "overlay.png",
    title: str = "",
    scale_m: float = 0.5,
) -> Path:
    """A PNG of several motions drawn over each other (the first, e.g. the truth, in
    black), side and front view at each of ``times`` (s from each motion's start), with a
    legend and a ``scale_m`` metre scale bar; views are those of the first motion."""
    from matplotlib.lines import Line2D

    plt = _plt()
    path = Path(path)
    ref = motions[0][1]
    h, up, lat = view_axes(ref)
    reach = 1.1 * float(ref.skeleton.lengths[[0, 2, 3, 4]].sum())
    fig, axes = plt.subplots(2, len(times), figsize=(2.0 * len(times), 4.4), squeeze=False)
    for c, t in enumerate(times):
        for k, (a, b, name) in enumerate(((h, up, "side"), (lat, up, "front"))):
            ax = axes[k, c]
            for (_, m), (colour, style, width) in zip(motions, _OVERLAY, strict=False):
                f = int(np.clip(np.searchsorted(m.t, m.t[0] + t), 0, m.n_frames - 1))
                for i in range(len(BONES)):
                    p = m.positions[f, i] @ np.stack([a, b], axis=1)
                    ax.plot(p[:, 0], p[:, 1], color=colour, ls=style, lw=width, solid_capstyle="round")
            _square(ax, reach)
            if c == 0:
                ax.set_ylabel(name, fontsize=8)
                x0, y0 = -0.9 * reach, -0.9 * reach  # the scale bar
                ax.plot([x0, x0 + scale_m], [y0, y0], color="dimgrey", lw=2)
                ax.text(x0 + scale_m / 2, y0 + 0.04 * reach, f"{scale_m:g} m", ha="center", fontsize=7)
            if k == 0:
                ax.set_title(f"t={t:.2f}s", fontsize=8)
    handles = [
        Line2D([0], [0], color=c, ls=s, lw=w) for (_, _), (c, s, w) in zip(motions, _OVERLAY, strict=False)
    ]
    fig.legend(handles, [label for label, _ in motions], loc="lower center", ncol=len(motions), fontsize=8)
    if title:
        fig.suptitle(title, fontsize=10)
    fig.tight_layout(rect=(0, 0.06, 1, 1))
    return _save(fig, path, layout=False)


def bouts_figure(rec, report: dict, path: str | Path, title: str = "") -> Path:
    """A PNG of a recording's laps (``report["laps"]``, of a reconstruction report or an
    analysis): the wrist gyro norm with each lap shaded, coloured by its label or style,
    and each lap's stroke rate (strokes per minute)."""
    plt = _plt()
    path = Path(path)
    wrists = [PARTS[p].sensor for p in PARTS if PARTS[p].kind == "arm" and PARTS[p].sensor in rec.sensors]
    fig, (top, bottom) = plt.subplots(2, 1, figsize=(10, 4.6), sharex=True)
    t = rec.t - rec.t[0]
    for s in wrists:
        top.plot(t, np.linalg.norm(rec.sensor(s)[1], axis=-1), lw=0.5, label=s)
    seen = set()
    for b in report["laps"]:
        name = b.get("label") or b.get("style") or "lap"
        colour = STROKES[name].colour if name in STROKES else "tab:purple"
        top.axvspan(b["t0"], b["t1"], color=colour, alpha=0.15, lw=0)
        if b["stroke_rate_spm"] is not None:
            bottom.plot(
                [b["t0"], b["t1"]],
                [b["stroke_rate_spm"]] * 2,
                color=colour,
                lw=3,
                label=name if name not in seen else None,
            )
            seen.add(name)
            strokes = f"{b['stroke_rate_spm']:.1f}/min, {b['strokes']} strokes"
            bottom.annotate(
                strokes,
                ((b["t0"] + b["t1"]) / 2, b["stroke_rate_spm"]),
                ha="center",
                va="bottom",
                xytext=(0, 3),
                textcoords="offset points",
                fontsize=7,
            )
    top.set_ylabel("wrist gyro |ω| (rad/s)")
    top.legend(fontsize=7, loc="upper right")
    bottom.set_ylabel("strokes per minute")
    bottom.set_xlabel("time (s)")
    if seen:
        bottom.legend(fontsize=7, loc="upper right")
    if title:
        top.set_title(title, fontsize=9)
    return _save(fig, path)


def recorded_study_figure(res: dict, path: str | Path, title: str = "") -> Path:
    """A PNG of a real-swimmer study (:func:`mocapdb.analysis.analyse.recorded_study`): the per-lap
    confusion matrix (rows: labels) and per-lap style accuracy against library size."""
    plt = _plt()
    path = Path(path)
    c = res["confusion"]
    m = np.asarray(c["matrix"], dtype=float)
    fig, (left, right) = plt.subplots(1, 2, figsize=(10, 3.8), gridspec_kw={"width_ratios": [1.3, 1]})
    left.imshow(m / np.maximum(m.sum(axis=1, keepdims=True), 1), cmap="Blues", vmin=0, vmax=1)
    for i in range(m.shape[0]):
        for j in range(m.shape[1]):
            left.text(j, i, f"{int(m[i, j])}", ha="center", va="center", fontsize=8)
    left.set_xticks(range(len(c["columns_found"])), c["columns_found"], rotation=30, ha="right", fontsize=8)
    left.set_yticks(range(len(c["rows_truth"])), c["rows_truth"], fontsize=8)
    left.set_xlabel("style found", fontsize=8)
    left.set_ylabel("labelled style", fontsize=8)
    left.set_title(f"laps, leave one swimmer out ({100 * res['per_lap_accuracy']:.0f}% right)", fontsize=9)
    sizes = res["library_size_accuracy"]
    k = [int(x) for x in sizes]
    right.plot(k, [100 * sizes[str(x)] for x in k], "o-")
    right.set_xticks(k)
    right.set_xlabel("swimmers in the library", fontsize=8)
    right.set_ylabel("laps with the right style (%)", fontsize=8)
    right.set_ylim(0, 100)
    right.axhline(95, color="grey", ls=":", lw=1)
    right.text(k[0], 96, "target 95%", fontsize=7, color="grey")
    if title:
        fig.suptitle(title, fontsize=10)
    return _save(fig, path)


def _plt():
    """pyplot, leaving the backend as it is (headless, matplotlib picks Agg by itself; in a
    notebook the inline backend stays, so the caller's own plots still show)."""
    import matplotlib.pyplot as plt

    return plt


def render_gif(
    motion: Motion, path: str | Path, seconds: float = 4.0, fps: float = 15.0, progress=None
) -> Path:
    """An animated GIF of ``motion`` (side and front view) over its first ``seconds``;
    ``progress`` (done, total, name) follows the frames."""
    from matplotlib.animation import FuncAnimation, PillowWriter

    plt = _plt()
    path = Path(path)
    h, up, lat = view_axes(motion)
    reach = 1.1 * float(motion.skeleton.lengths[[0, 2, 3, 4]].sum())
    times = motion.t[0] + np.arange(0, min(seconds, motion.duration), 1.0 / fps)
    frames = np.clip(np.searchsorted(motion.t, times), 0, motion.n_frames - 1)
    fig, axes = plt.subplots(1, 2, figsize=(6, 3))

    def draw(k: int):
        for ax, (a, b, name) in zip(axes, ((h, up, "side"), (lat, up, "front")), strict=True):
            ax.clear()
            _draw(ax, motion.positions[frames[k]], a, b)
            ax.set_xlim(-reach, reach)
            ax.set_ylim(-reach, reach)
            ax.set_aspect("equal")
            ax.set_xticks([])
            ax.set_yticks([])
            ax.set_title(f"{name}  t={times[k] - motion.t[0]:.2f}s", fontsize=8)
        return []

    anim = FuncAnimation(fig, draw, frames=len(frames), blit=False)
    done = (lambda i, n: progress(i + 1, n, "frame")) if progress else None
    try:  # the temporary name ends in .gif: Pillow takes the format from it
        return atomic_write(
            path, lambda tmp: anim.save(tmp, writer=PillowWriter(fps=fps), progress_callback=done), ".tmp.gif"
        )
    finally:
        plt.close(fig)


#: The options of ``mocapdb render``: every size bounded, so no picture asks for more
#: than a machine draws in seconds.
RENDER_PARAMS: dict[str, Param] = table(
    Param("frames", 6, "stick figures in the strip, spread over the whole take", low=1, high=24, type=int),
    Param("seconds", 4.0, "length of the GIF from the take's start, s", low=0.1, high=120, type=float),
    Param("fps", 15.0, "GIF frame rate", low=1, high=60, type=float),
)
RenderOptions = options_class("RenderOptions", RENDER_PARAMS, "How a motion is drawn.", module=__name__)


def render(
    motion: Motion,
    options=None,
    png: str | Path | None = None,
    gif: str | Path | None = None,
    progress=None,
    confidence: tuple[Array, dict[str, Array]] | None = None,
) -> list[Path]:
    """Draw ``motion`` (:class:`RenderOptions`): a stick-figure strip of ``frames``
    instants spread over the whole take to ``png`` (with ``confidence``, per frame and
    part as :func:`~mocapdb.query.result.read_confidence` reads it, a confidence strip
    under it), and an animation of its first ``seconds`` to ``gif``; returns the files
    written."""
    opts = options or RenderOptions()
    wrote = []
    if png:
        times = np.linspace(0.0, motion.duration - 1.0 / motion.fps, opts.frames)  # from the take's start
        label = Path(motion.source or "motion").stem
        wrote.append(stick_strip([(label, motion)], times, png, confidence=confidence))
    if gif:
        wrote.append(render_gif(motion, gif, seconds=opts.seconds, fps=opts.fps, progress=progress))
    return wrote


def segmentation_figure(rec, path: str | Path, seconds: float | None = 8.0) -> Path:
    """The seed's Figs. 6 and 7 for a recording: each wrist's gyro norm with the arm
    boundaries (glide minima), and each ankle's hinge velocity with the kick-up starts."""
    plt = _plt()
    path = Path(path)
    segs = segment_parts(rec)
    parts = list(segs)
    fig, axes = plt.subplots(len(parts), 1, figsize=(9, 2.2 * len(parts)), squeeze=False)
    t = rec.t - rec.t[0]
    end = t[-1] if seconds is None else min(seconds, t[-1])
    show = t <= end
    for ax, part in zip(axes[:, 0], parts, strict=True):
        ps = segs[part]
        sig = np.degrees(ps.signal)
        ax.plot(t[show], sig[show], lw=1, color="tab:blue")
        b = ps.boundaries[t[ps.boundaries] <= end] if ps.boundaries.size else ps.boundaries
        ax.plot(t[b], sig[b], "o", color="tab:red", ms=5, label="boundary")
        if PARTS[part].kind == "leg":
            ax.axhline(0, color="grey", lw=0.6)
            ax.set_ylabel(f"{part}\nhinge vel. °/s", fontsize=8)
        else:
            ax.set_ylabel(f"{part}\n|gyro| °/s", fontsize=8)
        ax.set_title(f"{part}: {len(ps.segments)} cycles, period {ps.period:.2f} s", fontsize=8)
        ax.legend(fontsize=7, loc="upper right")
    axes[-1, 0].set_xlabel("time (s)")
    return _save(fig, path)


def error_bars(results: dict, path: str | Path, title: str = "") -> Path:
    """Mean angle error per bone (deg) as grouped bars, one colour per method, with the
    spread over frames (± one sd, where known) as whiskers; ``results`` maps a method to
    an object with ``angle_deg`` (14,) and ``angle_sd_deg`` (see :mod:`mocapdb.analysis.evaluate`)."""
    plt = _plt()
    path = Path(path)
    methods = list(results)
    x = np.arange(len(BONES))
    w = 0.8 / len(methods)
    fig, ax = plt.subplots(figsize=(10, 3.8))
    for k, m in enumerate(methods):
        mean = np.asarray(results[m].angle_deg)
        sd = getattr(results[m], "angle_sd_deg", None)
        err = None if sd is None else np.stack([np.minimum(sd, mean), sd])  # whiskers stop at 0
        ax.bar(x + (k - (len(methods) - 1) / 2) * w, mean, w, yerr=err, capsize=2, label=m, ecolor="grey")
    ax.set_xticks(x)
    ax.set_xticklabels(BONES, rotation=45, ha="right", fontsize=8)
    ax.set_ylabel("angle error (°)\nmean, whisker ± 1 sd", fontsize=8)
    ax.set_ylim(bottom=0)
    ax.legend(fontsize=8)
    if title:
        ax.set_title(title, fontsize=9)
    return _save(fig, path)
