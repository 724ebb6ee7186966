"""Motion-level augmentation: new clips made from a library's real ones, so that a library
of a few real captures covers more swimmers.

An :class:`Augmentation` changes one clip (canonical skeleton, swim frame) by:

* ``tempo``: the clip played faster (> 1) or slower;
* ``warp``: a periodic time warp at the stroke period, ``s = T + w·P/(2π)·sin(2πT/P)``
  (|w| < 1), which lengthens one part of each cycle and shortens the other (the glide);
* ``amplitude``: every limb bone's rotation relative to its parent, scaled about its
  mean over the clip in the rotation-vector (log) sense;
* ``elbow``: the same for the forearms only, on top of ``amplitude`` (more or less bend);
* ``roll``: the trunk's twist about its long axis, scaled about its mean;
* ``asymmetry``: left limbs' amplitude × (1 + a), right × (1 − a).

:func:`augment_library` ingests augmented copies as clips of their own, whose ``params``
record their provenance (``augmented_from``: the source clip id, ``augment``: the
parameters), so they are queried and reconstructed from like any clip and can be left
out (:func:`augmented_clips`, ``Library(path, exclude=...)``).
"""

from __future__ import annotations

import json
import os
import shutil
import tempfile
from collections.abc import Callable
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from ..core.body import HORIZONTAL, PARTS, RECORDED, part_of_bone
from ..core.errors import InputError
from ..core.rotations import (
    quat_between,
    quat_conj,
    quat_exp,
    quat_log,
    quat_mean,
    quat_mul,
    quat_twist_angle,
)
from ..core.skeleton import BONES, FORWARD, PARENTS, UP, Motion, Skeleton
from ..ingestion import ingest
from ..io.bvh_writer import write_bvh
from ..library.schema import FRAME_WIDTH, list_column
from ..library.store import Store
from ..library.versions import VersionRecord
from ..query.reconstruct import sample_frames

__all__ = ["RANGES", "Augmentation", "augment_library", "augment_motion", "augmented_clips"]

Array = NDArray[np.float64]

#: The ranges parameters are drawn from, uniformly (each includes the identity).
RANGES: dict[str, tuple[float, float]] = {
    "tempo": (0.85, 1.15),
    "warp": (-0.25, 0.25),
    "amplitude": (0.85, 1.15),
    "elbow": (0.8, 1.25),
    "roll": (0.5, 1.5),
    "asymmetry": (-0.1, 0.1),
}


@dataclass(frozen=True)
class Augmentation:
    """One augmentation (see the module doc); the defaults change nothing."""

    tempo: float = 1.0
    warp: float = 0.0
    amplitude: float = 1.0
    elbow: float = 1.0
    roll: float = 1.0
    asymmetry: float = 0.0

    def __post_init__(self) -> None:
        if not 0.25 <= self.tempo <= 4.0:
            raise ValueError(f"tempo must be 0.25–4, got {self.tempo}")
        if not -0.9 <= self.warp <= 0.9:
            raise ValueError(f"warp must be -0.9–0.9 (a monotone warp), got {self.warp}")
        for name in ("amplitude", "elbow", "roll"):
            if not 0.0 <= getattr(self, name) <= 3.0:
                raise ValueError(f"{name} must be 0–3, got {getattr(self, name)}")
        if not -0.5 <= self.asymmetry <= 0.5:
            raise ValueError(f"asymmetry must be -0.5–0.5, got {self.asymmetry}")

    @classmethod
    def draw(cls, rng: np.random.Generator, ranges: dict[str, tuple[float, float]] = RANGES) -> Augmentation:
        """Parameters drawn uniformly from ``ranges``."""
        return cls(**{k: round(float(rng.uniform(*ranges[k])), 4) for k in RANGES})


def _scaled_about_mean(q: Array, factor: Array | float) -> Array:
    """Rotations (T, 4) scaled about their mean in the log sense by ``factor``."""
    mean = quat_mean(q)
    dev = quat_log(quat_mul(quat_conj(mean)[None], q))
    return quat_mul(mean[None], quat_exp(dev * np.reshape(factor, (-1, 1))))


def augment_motion(motion: Motion, aug: Augmentation, period: float) -> Motion:
    """``motion`` changed by ``aug``; ``period`` is its stroke period (s), for the warp."""
    q = motion.rotations
    local = np.empty_like(q)  # each bone relative to its parent (the trunk: global)
    for b, p in enumerate(PARENTS):
        local[:, b] = q[:, b] if p < 0 else quat_mul(quat_conj(q[:, p]), q[:, b])
    for b, bone in enumerate(BONES):
        part = part_of_bone(bone)
        if part is None:
            continue
        factor = aug.amplitude * (1.0 + aug.asymmetry if part.startswith("l_") else 1.0 - aug.asymmetry)
        if bone.endswith("forearm"):
            factor *= aug.elbow
        if factor != 1.0:
            local[:, b] = _scaled_about_mean(local[:, b], factor)
    if aug.roll != 1.0:  # the trunk's twist about its long axis, scaled about its mean
        mean = quat_mean(local[:, 0])
        rel = quat_mul(quat_conj(mean)[None], local[:, 0])
        twist = quat_twist_angle(rel, FORWARD)
        fix = quat_exp(np.outer((aug.roll - 1.0) * (twist - np.mean(twist)), FORWARD))
        local[:, 0] = quat_mul(local[:, 0], fix)
    out = np.empty_like(local)
    for b, p in enumerate(PARENTS):
        out[:, b] = local[:, b] if p < 0 else quat_mul(out[:, p], local[:, b])
    # time: frame T of the new clip shows the source at time s(T)
    span = motion.t[-1] - motion.t[0]
    n = max(int(np.floor(span / aug.tempo * motion.fps)) + 1, 4)
    new_t = np.arange(n) / motion.fps
    s = aug.tempo * new_t + aug.warp * period / (2 * np.pi) * np.sin(2 * np.pi * aug.tempo * new_t / period)
    frames = np.clip(s * motion.fps, 0, motion.n_frames - 1)
    rot = sample_frames(out, frames)
    root = np.stack([np.interp(frames, np.arange(motion.n_frames), motion.root[:, k]) for k in range(3)], 1)
    return Motion(
        new_t, rot, motion.skeleton, root, motion.fps, f"{motion.source}+augmented", motion.rig, up=motion.up
    )


def augmented_clips(store: Store, version: int | str | None = None) -> list[str]:
    """Clip ids of a library version that :func:`augment_library` made."""
    t = store.table("clips", version, columns=["clip_id", "params"])
    out = []
    for cid, params in zip(t.column("clip_id").to_pylist(), t.column("params").to_pylist(), strict=True):
        if "augmented_from" in json.loads(params or "{}"):
            out.append(cid)
    return out


def _clip_motion(store: Store, clip: dict) -> Motion:
    """A library clip as stored (aligned into the swim frame), with its capture's up: +Y
    for a horizontal condition, +X standing (the alignment takes up to the trunk axis)."""
    frames = store.table("frames", columns=["frame", "t", "rotations"], where={"clip_id": clip["clip_id"]})
    frames = frames.sort_by("frame")
    rot = list_column(frames, "rotations", FRAME_WIDTH).reshape(-1, len(BONES), 4)
    shape = store.table("clips", columns=["bone_lengths", "offsets"], where={"clip_id": clip["clip_id"]})
    skeleton = Skeleton(
        list_column(shape, "bone_lengths", len(BONES))[0],
        list_column(shape, "offsets", 3 * len(BONES))[0].reshape(len(BONES), 3),
    )
    t = frames.column("t").to_numpy()
    up = UP if clip["condition"] in HORIZONTAL else FORWARD
    return Motion(t, rot, skeleton, np.zeros((len(t), 3)), clip["fps"], clip["path"], clip["rig"], up=up)


def _period(store: Store, clip_id: str) -> float:
    """The clip's arm-cycle period (median segment duration, s; 2 s when it has none)."""
    arms = [name for name, p in PARTS.items() if p.kind == "arm"]
    segs = store.table("segments", columns=["duration"], where={"clip_id": clip_id, "part": arms})
    d = segs.column("duration").to_numpy()
    return float(np.median(d)) if d.size else 2.0


def augment_library(
    library: str | Path,
    copies: int = 4,
    seed: int = 0,
    ranges: dict[str, tuple[float, float]] = RANGES,
    clips: list[str] | None = None,
    progress: Callable[[int, int, str], None] | None = None,
) -> list[VersionRecord]:
    """Add ``copies`` augmented copies of each real clip of the latest version (or of
    ``clips``) to ``library`` as **one** version (a run killed half way adds nothing), each
    copy a clip of subject ``<subject>-aug`` in the source's condition and stroke, with its
    provenance in its ``params``. Sensor-only clips (condition recorded) are left alone.
    Returns the version record (in a list, as it was when each clip made its own)."""
    store = Store.open(library)
    if copies < 1 or copies > 100:
        raise InputError(f"copies must be 1–100, got {copies}", store.path)
    rows = [  # motion clips only: a sensor-only (recorded) clip has no motion to vary
        r
        for r in store.table("clips").to_pylist()
        if "augmented_from" not in json.loads(r["params"] or "{}") and r["condition"] != RECORDED
    ]
    if clips is not None:
        unknown = sorted(set(clips) - {r["clip_id"] for r in rows})
        if unknown:
            raise InputError(f"no real clip {unknown[0]!r} in the library", store.path)
        rows = [r for r in rows if r["clip_id"] in clips]
    if not rows:
        raise InputError("the library has no real clips to augment", store.path)
    rng = np.random.default_rng(seed)
    _sweep_leftovers()
    with tempfile.TemporaryDirectory(prefix=f"{SCRATCH_PREFIX}{os.getpid()}-") as tmp:
        paths, provenance, labels = [], {}, {}
        for i, clip in enumerate(rows):
            motion, period = _clip_motion(store, clip), _period(store, clip["clip_id"])
            for k in range(copies):
                aug = Augmentation.draw(rng, ranges)
                new = augment_motion(motion, aug, period)
                new = new.rotated(quat_between(new.up, UP))  # a BVH's world is Y-up: ingest aligns it again
                path = str(write_bvh(new, Path(tmp) / f"{clip['clip_id']}_aug{k}.bvh"))
                paths.append(path)
                provenance[path] = {"augmented_from": clip["clip_id"], "augment": asdict(aug), "seed": seed}
                labels[path] = {
                    "subject": f"{clip['subject']}-aug"[:64],
                    "condition": clip["condition"],
                    "stroke": clip["stroke"],
                }
            if progress:
                progress(i + 1, len(rows), clip["clip_id"])
        try:  # strict: one copy refused is nothing committed
            ingest(library, paths, provenance=provenance, labels=labels, strict=True)
        except InputError as exc:
            raise InputError(
                f"an augmented copy was rejected ({exc.problem}); nothing added", store.path
            ) from None
    return [Store.open(library).latest()]


#: The temporary folders of a run: ``<tmp>/mocapdb-augment-<pid>-…`` (the pid tells a
#: killed run's from a running one's).
SCRATCH_PREFIX = "mocapdb-augment-"


def _sweep_leftovers() -> None:
    """Remove the temporary folders of augment runs that were killed (their process is
    gone): a kill skips the clean-up a normal exit does."""
    for d in Path(tempfile.gettempdir()).glob(f"{SCRATCH_PREFIX}*"):
        pid = d.name.removeprefix(SCRATCH_PREFIX).split("-", 1)[0]
        if pid.isdigit() and int(pid) != os.getpid() and not _alive(int(pid)):
            shutil.rmtree(d, ignore_errors=True)


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # someone else's
        return True
    return True
