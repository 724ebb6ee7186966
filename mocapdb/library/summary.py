"""What a library holds, at one version (``mocapdb info LIB``): its clips by condition,
subject and stroke, their motion in frames and seconds, the segments per part and
condition, the indexes (kind, size, recall, whether match confidence is calibrated) and
the stored style model, and the bytes on disk."""

from __future__ import annotations

from collections import Counter
from pathlib import Path

import numpy as np

from ..core.errors import LibraryError
from .indexes import version_entries
from .store import Store
from .style import style_entry

__all__ = ["library_summary"]


def _disk_bytes(path: Path) -> int:
    return sum(p.stat().st_size for p in path.rglob("*") if p.is_file())


def library_summary(store: Store, version: int | str | None = None) -> dict:
    """A JSON-ready summary of ``store`` at ``version`` (default the latest; a tag names one)."""
    rec = store.resolve(version)
    clips = store.table(
        "clips", rec.version, columns=["clip_id", "subject", "condition", "stroke", "fps", "frames"]
    ).to_pydict()
    seg = store.table("segments", rec.version, columns=["part", "condition"]).to_pydict()
    frames, fps = np.asarray(clips["frames"], dtype=np.float64), np.asarray(clips["fps"], dtype=np.float64)
    motion = frames > 0  # sensor-only clips (labelled recordings) hold no frames
    by_part: dict[str, dict[str, int]] = {}
    for (part, cond), n in sorted(Counter(zip(seg["part"], seg["condition"], strict=True)).items()):
        by_part.setdefault(part, {})[cond] = n
    try:
        entries, missing = version_entries(store, rec.version), None
    except LibraryError as exc:
        entries, missing = [], exc.problem
    indexes = [
        {
            "part": e["part"],
            "condition": e["condition"],
            "kind": e["kind"],
            "segments": e["n"],
            "recall@1": e.get("recall", {}).get("recall@1"),
            "confidence_calibrated": e.get("confidence") is not None,
        }
        for e in entries
    ]
    style = style_entry(store, rec.version)
    return {
        "library": str(store.path),
        "version": rec.version,
        "latest_version": store.latest().version,
        "versions": len(store.versions()),
        "tags": {t: v for t, v in store.tags().items()},
        "created": rec.time,
        "clips": len(clips["clip_id"]),
        "clips_by_condition": dict(sorted(Counter(clips["condition"]).items())),
        "clips_by_stroke": dict(sorted(Counter(clips["stroke"]).items())),
        "subjects": sorted(set(clips["subject"])),
        "motion_frames": int(frames[motion].sum()),
        "motion_seconds": round(float((frames[motion] / np.maximum(fps[motion], 1e-9)).sum()), 2),
        "segments": len(seg["part"]),
        "segments_by_part": by_part,
        "indexes": indexes,
        "indexes_problem": missing,
        "style_model": None
        if style is None
        else {k: style.get(k) for k in ("file", "segments", "subjects", "bytes", "sklearn")},
        "disk_bytes": _disk_bytes(store.path),
    }
