"""Per-file labels of an ingest: a manifest (the JSON that ``mocapdb synth`` writes, or a
CSV ``path,subject,condition[,stroke]``) read into {file: labels}, each label checked."""

from __future__ import annotations

import csv
import io
import json
from pathlib import Path

from ..core.errors import InputError, read_text
from .options import check_labels

__all__ = ["read_manifest"]


def read_manifest(path: str | Path) -> tuple[dict[str, dict[str, str]], list[str]]:
    """Per-file labels from a manifest: JSON as ``mocapdb synth`` writes it (``{"clips":
    [{"bvh", "subject", "condition", "style"}]}``) or CSV with columns
    ``path,subject,condition[,stroke]``; paths relative to the manifest's folder.

    Returns (file path → {subject, condition, stroke}, notes). Entries of underwater swims
    (truth, not ground captures) are left out, with a note; anything else bad is an error.
    """
    path = Path(path)
    text = read_text(path, "manifest file")
    if path.suffix.lower() == ".csv":
        rows = list(csv.DictReader(io.StringIO(text)))
        missing = {"path", "subject", "condition"} - set(rows[0] if rows else {})
        if missing:
            raise InputError(
                f"manifest CSV needs columns path,subject,condition[,stroke]; missing {sorted(missing)}", path
            )
        entries = [(r["path"], r["subject"], r["condition"], r.get("stroke") or "crawl") for r in rows]
    else:
        try:
            clips = json.loads(text)["clips"]
            entries = [
                (c["bvh"], c["subject"], c["condition"], c.get("style", c.get("stroke", "crawl")))
                for c in clips
            ]
        except (json.JSONDecodeError, KeyError, TypeError, RecursionError) as exc:
            raise InputError(
                f"not a manifest: JSON {{'clips': [{{'bvh', 'subject', 'condition', 'style'}}]}} ({exc!r})",
                path,
            ) from None
    labels, swims = {}, 0
    for file, subject, condition, stroke in entries:
        if condition == "underwater":
            swims += 1
            continue
        where = str(path.parent / file)
        what = {
            "subject": str(subject).strip(),
            "condition": str(condition).strip(),
            "stroke": str(stroke).strip(),
        }
        check_labels(what, where)
        labels[where] = what
    notes = [f"{path}: {swims} underwater swim(s) left out (truth, not ground captures)"] if swims else []
    if not labels:
        raise InputError("the manifest lists no ground clips", path)
    return labels, notes
