"""Pictures of motions (matplotlib, imported only here and only when drawing)."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from .body import PARTS, part_of_bone
from .parts import segment_parts
from .rotations import quat_apply
from .skeleton import BONE_INDEX, BONES, Motion

__all__ = ["stick_strip", "view_axes"]

Array = NDArray[np.float64]


def _colour(bone: str) -> str:
    """Left blue, right red (legs lighter), trunk and head black."""
    part = part_of_bone(bone)
    if part is None:
        return "black"
    return {
        ("l", "arm"): "tab:blue",
        ("r", "arm"): "tab:red",
        ("l", "leg"): "lightskyblue",
        ("r", "leg"): "salmon",
    }[(part[0], PARTS[part].kind)]


def _save(fig, path: Path) -> Path:
    """Lay out, write a PNG at 90 dpi and close ``fig``."""
    import matplotlib.pyplot as plt

    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=90)
    plt.close(fig)
    return path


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
    for left, right in (("l_upper_arm", "r_upper_arm"), ("l_thigh", "r_thigh")):
        seg = np.stack([pos[BONE_INDEX[left], 0], pos[BONE_INDEX[right], 0]]) @ np.stack([a, b], axis=1)
        ax.plot(seg[:, 0], seg[:, 1], color="grey", lw=1.5)
    head = pos[BONE_INDEX["head"], 1] @ np.stack([a, b], axis=1)
    ax.plot(*head, "o", color="black", ms=5)


def stick_strip(
    motions: Sequence[tuple[str, Motion]],
    times: Sequence[float] | None = None,
    path: str | Path = "strip.png",
    phases: int = 6,
    title: str = "",
) -> Path:
    """A PNG grid of stick figures: one row per (label, motion), side and front view at
    each of ``times`` (default: ``phases`` instants over the first second)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    path = Path(path)
    n_t = len(times) if times is not None else phases
    fig, axes = plt.subplots(2 * len(motions), n_t, figsize=(1.9 * n_t, 3.6 * len(motions)), squeeze=False)
    for r, (label, m) in enumerate(motions):
        ts = np.asarray(times if times is not None else np.linspace(0, 1.0, phases, endpoint=False)) + m.t[0]
        frames = np.clip(np.searchsorted(m.t, ts), 0, m.n_frames - 1)
        h, up, lat = view_axes(m)
        reach = 1.1 * float(m.skeleton.lengths[[0, 2, 3, 4]].sum())
        for c, f in enumerate(frames):
            for k, (a, b, name) in enumerate(((h, up, "side"), (lat, up, "front"))):
                ax = axes[2 * r + k, c]
                _draw(ax, m.positions[f], a, b)
                ax.set_xlim(-reach, reach)
                ax.set_ylim(-reach, reach)
                ax.set_aspect("equal")
                ax.set_xticks([])
                ax.set_yticks([])
                ax.axhline(0, color="lightgrey", lw=0.5, zorder=0)
                if c == 0:
                    ax.set_ylabel(f"{label}\n{name}", fontsize=8)
                if r == 0 and k == 0:
                    ax.set_title(f"t={m.t[f] - m.t[0]:.2f}s", fontsize=8)
    if title:
        fig.suptitle(title, fontsize=10)
    return _save(fig, path)


def _plt():
    import matplotlib

    matplotlib.use("Agg")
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
    path.parent.mkdir(parents=True, exist_ok=True)
    done = (lambda i, n: progress(i + 1, n, "frame")) if progress else None
    anim.save(path, writer=PillowWriter(fps=fps), progress_callback=done)
    plt.close(fig)
    return path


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
    """Mean angle error per bone (deg) as grouped bars, one colour per method; ``results``
    maps a method to an object with ``angle_deg`` (14,) (see :mod:`mocapdb.evaluate`)."""
    plt = _plt()
    path = Path(path)
    methods = list(results)
    x = np.arange(len(BONES))
    w = 0.8 / len(methods)
    fig, ax = plt.subplots(figsize=(10, 3.5))
    for k, m in enumerate(methods):
        ax.bar(x + (k - (len(methods) - 1) / 2) * w, results[m].angle_deg, w, label=m)
    ax.set_xticks(x)
    ax.set_xticklabels(BONES, rotation=45, ha="right", fontsize=8)
    ax.set_ylabel("mean angle error (°)")
    ax.set_yscale("log")
    ax.legend(fontsize=8)
    if title:
        ax.set_title(title, fontsize=9)
    return _save(fig, path)
