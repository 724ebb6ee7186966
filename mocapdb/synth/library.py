"""Synthetic libraries: subjects drawn at random around each stroke's defaults
(:func:`random_subject`), their clips written as BVH with true labels and a
``manifest.json`` that ``mocapdb ingest --manifest`` reads (:func:`write_library`, whose
options are the table :data:`SYNTH_PARAMS`)."""

from __future__ import annotations

import json
from dataclasses import asdict, replace
from pathlib import Path

import numpy as np

from ..core.body import CONDITIONS, GROUND_CONDITIONS, STROKES, condition_param
from ..core.errors import InputError
from ..core.params import Param, attributes_doc, options_class, table
from ..io.bvh_writer import write_bvh
from .swimmer import SwimParams, SynthClip, synthesize

__all__ = [
    "SPREADS",
    "SYNTH_PARAMS",
    "SynthOptions",
    "clip_name",
    "random_subject",
    "write_clip",
    "write_library",
]


#: The ranges of :func:`random_subject`: ``narrow`` (the project's swimmer so far) and
#: ``wide``, which covers the real crawl 126_11 mimed lying (arm cycle 2.3 s against
#: 1.4-1.6 s, elbow up to 62-88° against 49-59°, trunk roll -41° to +25° against ±4°,
#: glide 22 % of the cycle against 12-13 %).
SPREADS = ("narrow", "wide")


def random_subject(style: str = "crawl", seed: int = 0, spread: str = "narrow", **overrides) -> SwimParams:
    """A plausible swimmer for ``style``: height, proportions, stroke rate, roll, elbow
    bend, kick and asymmetry drawn around the style's defaults, over the ranges ``spread``
    names (:data:`SPREADS`)."""
    if spread not in SPREADS:
        raise ValueError(f"spread must be one of {', '.join(SPREADS)}, got {spread!r}")
    rng = np.random.default_rng(seed)
    base = SwimParams.for_style(style)
    props = {
        k: float(v * rng.uniform(0.95, 1.05))
        for k, v in {
            "trunk": 0.285,
            "upper_arm": 0.186,
            "forearm": 0.146,
            "thigh": 0.245,
            "calf": 0.246,
        }.items()
    }
    drawn = {
        "height": float(np.clip(rng.normal(1.78, 0.07), 1.55, 2.05)),
        "proportions": tuple(sorted(props.items())),
        "stroke_rate": float(np.clip(base.stroke_rate * rng.uniform(0.88, 1.12), 10, 80)),
        "roll_deg": float(base.roll_deg and np.clip(rng.normal(base.roll_deg, 4), 25, 55)),
        "elbow_bend_deg": float(np.clip(rng.normal(95, 8), 70, 120)),
        "kick_amp_deg": float(np.clip(rng.normal(base.kick_amp_deg, 3), 8, 40)),
        "asymmetry": float(np.clip(rng.normal(0, 0.06), -0.15, 0.15)),
        "breath_every": int(rng.choice([2, 3])) if style == "crawl" else 0,
    }
    if spread == "wide":  # drawn after the narrow ones, so a seed's narrow swimmer is unchanged
        drawn["stroke_rate"] = float(np.clip(base.stroke_rate * rng.uniform(0.6, 1.12), 10, 80))
        drawn["elbow_bend_deg"] = float(np.clip(rng.normal(120, 15), 80, 140))
        drawn["lying_roll"] = float(rng.uniform(0.1, 0.8))
        drawn["glide"] = float(rng.uniform(0.0, 0.6))
    return replace(base, **{**drawn, **overrides})


def clip_name(clip: SynthClip) -> str:
    """File stem of a clip: ``<subject>_<style>_<condition>``."""
    return f"{clip.subject}_{clip.params.style}_{clip.condition}"


def write_clip(clip: SynthClip, directory: str | Path) -> dict:
    """Write ``<name>.bvh`` and ``<name>.labels.json``; return the manifest entry."""
    directory = Path(directory)
    name = clip_name(clip)
    bvh = write_bvh(clip.motion, directory / f"{name}.bvh")
    entry = {
        "name": name,
        "bvh": bvh.name,
        "labels": f"{name}.labels.json",
        "subject": clip.subject,
        "style": clip.params.style,
        "condition": clip.condition,
        "seed": clip.seed,
        "fps": clip.motion.fps,
        "frames": clip.motion.n_frames,
        "params": {**asdict(clip.params), "proportions": dict(clip.params.proportions)},
    }
    payload = {
        **clip.labels.to_json(),
        **{k: entry[k] for k in ("subject", "style", "condition", "seed")},
    }
    (directory / entry["labels"]).write_text(json.dumps(payload, indent=1))
    return entry


#: The most frames one ``write_library`` call writes (clips × seconds × fps): some 4 GB of
#: BVH text, so a mistyped size is refused before anything is written.
MAX_FRAMES = 10_000_000

#: The options of a synthetic library (``mocapdb synth``).
SYNTH_PARAMS: dict[str, Param] = table(
    Param("subjects", 3, "number of subjects", low=1, high=200, type=int),
    Param("styles", ("crawl",), "strokes", {s: f"{s} swum" for s in STROKES}, many=True),
    condition_param("conditions", GROUND_CONDITIONS, "conditions", CONDITIONS, many=True),
    Param("seconds", 20.0, "clip length, s", low=1, high=3600, type=float),
    Param("fps", 120.0, "frame rate, Hz", low=10, high=1000, type=float),
    Param(
        "spread",
        "narrow",
        "subjects' ranges",
        {
            "narrow": "the project's swimmer",
            "wide": "covers the tempo, elbow and lying roll of the real CMU crawl 126_11",
        },
    ),
    Param("seed", 0, "random seed", type=int),
)


class SynthOptions(
    options_class("SynthOptions", SYNTH_PARAMS, "What :func:`write_library` synthesises.", module=__name__)
):
    """What :func:`write_library` synthesises: subjects × styles × conditions clips of
    ``seconds`` at ``fps``, subjects drawn over ``spread``'s ranges from ``seed``."""

    def __post_init__(self) -> None:
        super().__post_init__()
        frames = self.subjects * len(self.styles) * len(self.conditions) * self.seconds * self.fps
        if frames > MAX_FRAMES:
            raise InputError(
                f"{frames:.3g} frames asked for (subjects × styles × conditions × seconds × fps), more "
                f"than the {MAX_FRAMES:.0e} one library may hold"
            )


SynthOptions.__doc__ = f"{SynthOptions.__doc__}\n\n{attributes_doc(SYNTH_PARAMS)}"


def write_library(
    directory: str | Path,
    options: SynthOptions | None = None,
    *,
    first_subject: int = 1,
    progress=None,
    **kwargs,
) -> list[dict]:
    """Synthesise subjects × styles × conditions into ``directory`` with a
    ``manifest.json`` (entries of other clips already there are kept); return the
    manifest entries of the clips written. ``kwargs`` are :class:`SynthOptions` fields,
    over ``options`` if given."""
    opts = replace(options, **kwargs) if options else SynthOptions(**kwargs)
    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    entries = []
    jobs = [
        (k, style, cond)
        for k in range(first_subject, first_subject + opts.subjects)
        for style in opts.styles
        for cond in opts.conditions
    ]
    seed = opts.seed
    for i, (k, style, cond) in enumerate(jobs):
        params = random_subject(style, seed=seed * 1000 + k, spread=opts.spread)
        clip = synthesize(
            params, cond, opts.seconds, opts.fps, seed=seed * 1000 + k * 10 + i, subject=f"S{k:02d}"
        )
        entries.append(write_clip(clip, directory))
        if progress is not None:
            progress(i + 1, len(jobs), entries[-1]["name"])
    manifest = directory / "manifest.json"
    old = json.loads(manifest.read_text())["clips"] if manifest.is_file() else []
    names = {e["name"] for e in entries}
    merged = [e for e in old if e["name"] not in names] + entries
    manifest.write_text(json.dumps({"clips": merged}, indent=1))
    return entries
