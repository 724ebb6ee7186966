"""Per-file ingest work for sensor-only clips: a labelled IMU recording → its clip and
segments rows, no frames.

A club, a watch vendor or a study often has labelled recordings and no motion capture.
Such a recording is cut per arm stroke by the same per-part pipeline as a query
(:mod:`mocapdb.signals.parts`); each segment takes the stroke its samples' labels say (the column
map's ``[labels]``; a segment most of whose samples are not one stroke is left out) and
the features of the library's spec. The clip's condition is
:data:`~mocapdb.core.body.RECORDED`: it sits in the same versioned store and indexes, answers
style and lap questions (:mod:`mocapdb.analysis.analyse`), and never drives a pose.
"""

from __future__ import annotations

import hashlib
import time
from pathlib import Path

import numpy as np
import pyarrow as pa

from ..core.body import PARTS, RECORDED, STROKES, parts_of_kind
from ..core.errors import InputError
from ..core.skeleton import BONES
from ..io.columns import ColumnMap
from ..io.recording import Recording
from ..io.recording_files import read_recording
from ..library.tables import SegmentTable
from ..signals.features import FeatureSpec
from ..signals.parts import part_features, segment_parts
from .process import FileError, FileResult

__all__ = ["MIN_SHARE", "process_recording", "sample_strokes"]

#: Share of a segment's samples that must carry one stroke label for it to be kept.
MIN_SHARE = 0.6


def sample_strokes(rec: Recording, where: str | Path) -> np.ndarray:
    """Per sample, the stroke its label means (``""`` for rest, turn or no label), checked
    against the column map's ``[labels]``."""
    if rec.labels is None:
        missing = rec.meta.get("label_column_missing")
        if missing:
            raise InputError(f"no label column {missing!r} in the file (--labels names another)", where)
        raise InputError("no label column: the column map must name one (label = ...)", where)
    names = {int(k): v for k, v in rec.meta.get("label_names", {}).items()}
    if not names:
        raise InputError("the column map has no [labels] table saying what the label values mean", where)
    values = np.unique(rec.labels[rec.labels >= 0])
    unknown = [int(v) for v in values if int(v) not in names]
    if unknown:
        raise InputError(
            f"label values {', '.join(map(str, unknown))} are not in the column map's [labels] "
            f"({', '.join(f'{k}={v}' for k, v in sorted(names.items()))})",
            where,
        )
    lut = {k: (v if v in STROKES else "") for k, v in names.items()}
    out = np.full(rec.n_samples, "", dtype=object)
    for k, v in lut.items():
        out[rec.labels == k] = v
    return out


def _file_digest(path: Path) -> str:
    """sha256 of a recording: its file, or every file of its folder (one per sensor)."""
    h = hashlib.sha256()
    files = sorted(p for p in path.iterdir() if p.is_file()) if path.is_dir() else [path]
    for f in files:
        h.update(f.name.encode() if path.is_dir() else b"")
        h.update(f.read_bytes())
    return h.hexdigest()


def process_recording(
    path: str, subject: str, format: str | ColumnMap, wrist: str, spec_json: dict
) -> FileResult | FileError:
    """Everything one labelled recording adds to a library (:class:`FileResult` with no
    frames), or why not (:class:`FileError`)."""
    try:
        t = time.perf_counter()
        where = Path(path)
        rec = read_recording(where, format=format, wrist=wrist)
        sha = _file_digest(where)
        strokes = sample_strokes(rec, where)
        if not (strokes != "").any():
            raise InputError("no labelled strokes: every sample is rest, turn or unlabelled", where)
        parse = time.perf_counter() - t
        t = time.perf_counter()
        clip_id = sha[:16]
        rows = _labelled_strokes(rec, strokes, FeatureSpec.from_json(spec_json))
        if not rows:
            raise InputError("no arm stroke whose samples are mostly one labelled stroke", where)
        kept: dict[str, int] = {}
        for r in rows:
            kept[r[0]] = kept.get(r[0], 0) + 1
        segments = _segment_table(rows, clip_id, subject, rec)
        styles, counts = np.unique([r[5] for r in rows], return_counts=True)
        clip = pa.Table.from_pylist(
            [
                {
                    "clip_id": clip_id,
                    "path": str(path),
                    "sha256": sha,
                    "subject": subject,
                    "condition": RECORDED,
                    "stroke": str(styles[int(np.argmax(counts))]),
                    "rig": f"recording:{rec.meta.get('format', 'contract')}",
                    "fps": rec.rate,
                    "frames": 0,
                    "scale": 1.0,
                    "bone_lengths": [0.0] * len(BONES),
                    "offsets": [0.0] * (3 * len(BONES)),
                    "alignment": [1.0, 0.0, 0.0, 0.0],
                }
            ]
        )
        frames = pa.table({"clip_id": pa.array([], pa.string())})  # none: no motion
        timings = {"parse": parse, "segment": time.perf_counter() - t}
        warning = "; ".join(rec.meta.get("warnings", []))
        return FileResult(str(path), sha, clip_id, clip, frames, segments.to_arrow(), warning, kept, timings)
    except InputError as exc:
        return FileError(str(path), str(exc))
    except (ValueError, RuntimeError) as exc:
        return FileError(str(path), f"{path}: cannot process ({exc})")


def _labelled_strokes(rec: Recording, strokes: np.ndarray, spec: FeatureSpec) -> list[tuple]:
    """Each arm stroke most of whose samples (at least :data:`MIN_SHARE`) carry one stroke
    label: (part, index, segment, features, bone-frame gyro, stroke, bone-frame acc)."""
    rows = []
    for name, cut in segment_parts(rec, parts_of_kind("arm")).items():
        if not cut.segments:
            continue
        feats = part_features(cut, spec)
        full = rec.bone_gyro(PARTS[name].sensor)
        acc = rec.bone_acc(PARTS[name].sensor)
        for k, seg in enumerate(cut.segments):
            labels, counts = np.unique(strokes[seg.start : seg.stop], return_counts=True)
            best = int(np.argmax(counts))
            if labels[best] == "" or counts[best] < MIN_SHARE * counts.sum():
                continue
            span = slice(seg.start, seg.stop)
            rows.append((name, k, seg, feats[k], full[span], str(labels[best]), acc[span]))
    return rows


def _segment_table(rows: list[tuple], clip_id: str, subject: str, rec: Recording) -> SegmentTable:
    """The segments rows of a recording's labelled strokes (:func:`_labelled_strokes`)."""
    n = len(rows)
    t0 = float(rec.t[0])
    return SegmentTable(
        segment_id=[f"{clip_id}:{p}:{k:03d}" for p, k, *_ in rows],
        clip_id=[clip_id] * n,
        subject=[subject] * n,
        condition=[RECORDED] * n,
        stroke=[r[5] for r in rows],
        part=[r[0] for r in rows],
        index=np.array([r[1] for r in rows], dtype=np.int64),
        start_frame=np.array([r[2].start for r in rows], dtype=np.int64),  # samples: no frames
        stop_frame=np.array([r[2].stop for r in rows], dtype=np.int64),
        t0=np.array([r[2].t0 - t0 for r in rows]),
        duration=np.array([r[2].duration for r in rows]),
        confidence=np.array([r[2].confidence for r in rows]),
        features=np.stack([r[3] for r in rows]).astype(np.float32),
        gyro=[r[4].astype(np.float32) for r in rows],
        gyro_rate=np.full(n, rec.rate),
        init_rotation=np.tile([1.0, 0.0, 0.0, 0.0], (n, 1)),  # no motion: no initial pose
        init_trunk=np.tile([1.0, 0.0, 0.0, 0.0], (n, 1)),
        acc=[r[6].astype(np.float32) for r in rows],
    )
