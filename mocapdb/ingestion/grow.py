"""Large synthetic libraries for scale tests: many subjects' worth of segments, varied from
the real segments of a library, written as features without full motion.

A real library of a few ingested clips holds a few hundred segments per body part and
condition. :func:`vary_features` turns them into ``n`` segments of ``n / per_subject``
synthetic subjects; each subject plays the library's strokes with its own gyro gain per
axis, tempo (segment duration) and phase warp, and each segment adds its own small gain,
warp and sensor-like noise. The result keeps the cluster structure of real libraries
(many near-duplicate strokes per subject, subjects close to each other), which is what
makes approximate search easy or hard, unlike uniform random vectors.

:func:`grow_library` commits such segments to a library as one version. A grown segment
points at its template's clip and frames and keeps its template's initial poses, so a
grown library can be queried and reconstructed from; it stores no segment gyro, so
saturation fill and DTW warping fall back to their plain forms on grown matches.
"""

from __future__ import annotations

import uuid
from pathlib import Path

import numpy as np
import pyarrow as pa
from numpy.typing import NDArray

from ..core.body import GROUND_CONDITIONS, PARTS, STROKES, condition_param
from ..core.errors import InputError
from ..core.params import Param, check, table
from ..library.build import build_indexes
from ..library.commit import commit
from ..library.schema import list_column
from ..library.store import Store
from ..library.tables import SegmentTable
from ..library.versions import VersionRecord
from ..signals.features import FeatureSpec
from ..synth.library import write_library
from . import ingest

__all__ = ["VARIATION", "base_library", "grow_library", "vary_features"]

#: Spread of the variation (standard deviations, or half-ranges for the warps).
VARIATION: dict[str, float] = {
    "subject_gain": 0.10,  # gyro gain per axis
    "subject_tempo": 0.08,  # log segment duration
    "subject_warp": 0.12,  # phase warp u → u + a·sin(πu)
    "segment_gain": 0.03,
    "segment_tempo": 0.03,
    "segment_warp": 0.03,
    "noise": 0.05,  # white noise, a fraction of each gyro dimension's library std
}


def _warp(g: NDArray[np.float32], a: NDArray[np.float64]) -> NDArray[np.float32]:
    """Resample curves ``g`` (n, 3, S) at phases u + a·sin(πu) (a (n,), |a| < 1/π keeps it
    monotone), linearly."""
    s = g.shape[-1]
    u = np.linspace(0.0, 1.0, s)
    pos = np.clip(u[None] + a[:, None] * np.sin(np.pi * u)[None], 0.0, 1.0) * (s - 1)  # (n, S)
    i0 = np.minimum(np.floor(pos).astype(np.int64), s - 2)
    f = (pos - i0).astype(np.float32)[:, None, :]
    idx = np.broadcast_to(i0[:, None, :], g.shape)
    lo = np.take_along_axis(g, idx, axis=2)
    hi = np.take_along_axis(g, idx + 1, axis=2)
    return lo * (1.0 - f) + hi * f


def vary_features(
    features: np.ndarray,
    n: int,
    spec: FeatureSpec,
    seed: int = 0,
    per_subject: int = 200,
    batch: int = 100_000,
) -> tuple[NDArray[np.float32], NDArray[np.int64], NDArray[np.int64]]:
    """``n`` raw feature vectors (n, spec.dim) varied from ``features`` (m, spec.dim) of a
    real library (gyro rad/s in the bone frame, duration s), with the template row and the
    synthetic subject (0 .. n / per_subject) of each. Deterministic for a seed."""
    x = np.asarray(features, dtype=np.float32)
    if x.ndim != 2 or x.shape[1] != spec.dim or len(x) < 1:
        raise ValueError(f"template features must have shape (m >= 1, {spec.dim}), got {x.shape}")
    if n < 1 or per_subject < 1:
        raise ValueError(f"n and per_subject must be positive, got {n} and {per_subject}")
    v = VARIATION
    rng = np.random.default_rng(seed)
    s = spec.n_samples
    n_subjects = -(-n // per_subject)
    sub_gain = rng.normal(1.0, v["subject_gain"], size=(n_subjects, 3)).astype(np.float32)
    sub_tempo = rng.normal(0.0, v["subject_tempo"], size=n_subjects)
    sub_warp = rng.uniform(-v["subject_warp"], v["subject_warp"], size=n_subjects)
    subject = np.repeat(np.arange(n_subjects, dtype=np.int64), per_subject)[:n]
    source = rng.integers(0, len(x), size=n)
    noise = (v["noise"] * x[:, : 3 * s].std(axis=0)).astype(np.float32)
    out = np.empty((n, spec.dim), dtype=np.float32)
    for a in range(0, n, batch):
        b = min(n, a + batch)
        sub, src = subject[a:b], source[a:b]
        g = x[src, : 3 * s].reshape(-1, 3, s)
        warp = sub_warp[sub] + rng.uniform(-v["segment_warp"], v["segment_warp"], size=b - a)
        g = _warp(g, warp)
        gain = sub_gain[sub] * rng.normal(1.0, v["segment_gain"], size=(b - a, 1)).astype(np.float32)
        g = g * gain[:, :, None]
        g = g.reshape(b - a, 3 * s) + rng.standard_normal((b - a, 3 * s), dtype=np.float32) * noise
        tempo = np.exp(sub_tempo[sub] + rng.normal(0.0, v["segment_tempo"], size=b - a))
        out[a:b, : 3 * s] = g
        out[a:b, 3 * s] = x[src, 3 * s] * tempo
    return out, source, subject


#: The options of growing a library (``mocapdb grow``), and of the base library a new one
#: starts from.
GROW_PARAMS: dict[str, Param] = table(
    Param("segments", 1000, "how many segments to add", low=1, high=100_000_000, type=int),
    Param(
        "parts",
        None,
        "grow only these parts",
        {p: f"the {p} segments" for p in PARTS},
        many=True,
        optional=True,
    ),
    condition_param("conditions", None, "grow only these conditions", many=True, optional=True),
    Param("per_subject", 200, "segments per synthetic subject", low=1, high=1_000_000, type=int),
    Param("base_subjects", 3, "a new library: synthetic subjects to start from", low=1, high=200, type=int),
    Param(
        "base_styles",
        tuple(STROKES),
        "a new library: strokes to start from",
        {s: s for s in STROKES},
        many=True,
    ),
    Param("base_seconds", 20.0, "a new library: seconds per clip", low=4, high=3600, type=float),
    Param("seed", 0, "random seed", type=int),
)


def grow_library(
    library: str | Path,
    segments: int,
    seed: int = 0,
    per_subject: int = 200,
    parts: tuple[str, ...] | None = None,
    conditions: tuple[str, ...] | None = None,
    index: bool = True,
    progress=None,
) -> VersionRecord:
    """Add ``segments`` synthetic segments, varied from the latest version's own (of
    ``parts`` and ``conditions`` if given), to ``library`` as one new version; each part and
    condition grows in proportion to what the library has; ``progress`` (done, total, name)
    follows the index builds. Returns the version record."""
    v = check(GROW_PARAMS, segments=segments, per_subject=per_subject, parts=parts, conditions=conditions)
    segments, per_subject, parts, conditions = (
        v[k] for k in ("segments", "per_subject", "parts", "conditions")
    )
    store = Store.open(library)
    spec = store.spec
    light = ["segment_id", "clip_id", "condition", "stroke", "part", "index", "start_frame", "stop_frame"]
    light += ["t0", "confidence", "gyro_rate"]
    t = store.table("segments", columns=[*light, "features", "init_rotation", "init_trunk"])
    if parts is not None or conditions is not None:
        import pyarrow.compute as pc

        keep = pc.and_(
            pc.is_in(t.column("part"), pa.array(list(parts or t.column("part").unique().to_pylist()))),
            pc.is_in(
                t.column("condition"),
                pa.array(list(conditions or t.column("condition").unique().to_pylist())),
            ),
        )
        t = t.filter(keep)
    if len(t) == 0:
        what = (
            f" of {', '.join(parts or ())} {', '.join(conditions or ())}".rstrip()
            if parts or conditions
            else ""
        )
        raise InputError(
            f"the library has no segments{what} to grow from; ingest some clips first", store.path
        )
    feats = list_column(t, "features", spec.dim)
    x, src, subject = vary_features(feats, segments, spec, seed=seed, per_subject=per_subject)
    tag = uuid.uuid4().hex[:8]
    part = np.asarray(t.column("part").to_pylist(), dtype=object)[src]
    base = t.select(light).take(pa.array(src))
    rows = _grown_rows(t, base, x, src, subject, part, tag)
    counts: dict[str, int] = {}
    for p in part:
        counts[p] = counts.get(p, 0) + 1
    added = {
        "clips": 0,
        "segments": counts,
        "subject": f"{-(-segments // per_subject)} synthetic",
        "condition": ",".join(sorted(set(base.column("condition").to_pylist()))),
        "stroke": ",".join(sorted(set(base.column("stroke").to_pylist()))),
        "grown": {"from_version": store.latest().version, "seed": seed, "per_subject": per_subject},
    }
    rec = commit(store, {"segments": rows}, added, note=f"grow {tag}: +{segments} varied segments")
    if index:
        build_indexes(store, rec.version, progress=progress)
    return rec


def _grown_rows(t, base, x: np.ndarray, src: np.ndarray, subject: np.ndarray, part: np.ndarray, tag: str):
    """The segments rows (Arrow) of grown segments: varied features ``x`` of template rows
    ``src`` of ``t`` (``base`` those rows' light columns), each of a synthetic ``subject``;
    no gyro of their own."""
    segments = len(src)
    ids = [f"grown-{tag}:{p}:{k:09d}" for p, k in zip(part, np.arange(segments), strict=True)]

    def col(name: str) -> np.ndarray:
        return base.column(name).to_numpy()

    return SegmentTable(
        segment_id=ids,
        clip_id=base.column("clip_id").to_pylist(),
        subject=[f"G{tag}-{s:06d}" for s in subject],
        condition=base.column("condition").to_pylist(),
        stroke=base.column("stroke").to_pylist(),
        part=base.column("part").to_pylist(),
        index=col("index"),
        start_frame=col("start_frame"),
        stop_frame=col("stop_frame"),
        t0=col("t0"),
        duration=x[:, -1].astype(np.float64),
        confidence=col("confidence"),
        features=x,
        gyro=[np.zeros(0, np.float32)] * segments,
        gyro_rate=col("gyro_rate"),
        init_rotation=list_column(t, "init_rotation", 4)[src],
        init_trunk=list_column(t, "init_trunk", 4)[src],
    ).to_arrow()


def base_library(
    library: str | Path,
    subjects: int = 3,
    styles: tuple[str, ...] | None = None,
    conditions: tuple[str, ...] | None = None,
    seconds: float = 20.0,
    seed: int = 0,
    progress=None,
) -> VersionRecord:
    """A new library of real synthetic clips to grow from: ``subjects`` × ``styles`` (all
    four strokes by default) × ground ``conditions``, ``seconds`` each, synthesised
    (:mod:`mocapdb.synth.swimmer`) and ingested one subject, stroke and condition per version.
    Returns the last version record."""
    import tempfile

    if Path(library).exists():
        raise InputError("exists already; grow it instead of making a base", Path(library))
    v = check(
        GROW_PARAMS,
        base_subjects=subjects,
        base_styles=styles or tuple(STROKES),
        conditions=conditions or GROUND_CONDITIONS,
        base_seconds=seconds,
    )
    subjects, styles, conditions, seconds = (
        v[k] for k in ("base_subjects", "base_styles", "conditions", "base_seconds")
    )
    with tempfile.TemporaryDirectory() as tmp:
        entries = write_library(
            tmp, subjects=subjects, styles=styles, conditions=conditions, seconds=seconds, seed=seed
        )
        for i, e in enumerate(entries):
            ingest(library, [Path(tmp) / e["bvh"]], e["condition"], e["subject"], stroke=e["style"])
            if progress:
                progress(i + 1, len(entries), e["bvh"])
    return Store.open(library).latest()
