"""Checking a library: its tables (version records against the tables, Delta logs, tags,
referential integrity) and its indexes (manifest, files, checksums)."""

from __future__ import annotations

import json

import numpy as np
import pyarrow as pa

from ..core.arrow import to_numpy
from ..core.errors import LibraryError
from ..signals.features import FeatureScaler
from .indexes import read_rows
from .kinds import read_index
from .manifest import FILES, intact, member, read_manifest
from .schema import TABLES
from .store import Store
from .style import verify_style
from .versions import VersionRecord

__all__ = ["verify_indexes", "verify_library", "verify_tables"]


def verify_tables(store: Store) -> list[str]:
    """Problems found in the tables (empty if none): version records against the
    tables and referential integrity of the latest version. (The indexes are checked by
    :func:`mocapdb.library.verify.verify_library`.)"""
    problems: list[str] = []
    try:
        records = store.versions()
    except LibraryError as exc:
        return [exc.problem]
    for i, r in enumerate(records):
        if r.version != i:
            problems.append(f"version records are not numbered 0..N (found {r.version} at {i})")
            break
    last = records[-1]
    try:
        store.tags()
    except LibraryError as exc:
        problems.append(exc.problem)
    problems += store.history_problems(last)
    heads = {}
    for name in TABLES:
        try:
            heads[name] = store._delta(name).version()
        except LibraryError as exc:
            problems.append(exc.problem)
    if problems:
        return problems
    for name in TABLES:
        if heads[name] > last.tables[name]:
            problems.append(
                f"table {name} is at v{heads[name]}, ahead of version {last.version} "
                f"(an interrupted ingest; the next ingest restores it)"
            )
    problems += _content_problems(store, records)
    try:
        clips = store.table("clips", columns=["clip_id", "frames"])
        frames = store.table("frames", columns=["clip_id"])
        segs = store.table("segments", columns=["clip_id", "features"])
    except Exception as exc:
        return [*problems, f"latest version cannot be read: {exc}"]
    known = set(clips.column("clip_id").to_pylist())
    orphan = set(segs.column("clip_id").to_pylist()) - known
    if orphan:
        problems.append(f"{len(orphan)} clip ids in segments are not in clips")
    ids, counts = np.unique(
        np.asarray(frames.column("clip_id").to_pylist(), dtype=object), return_counts=True
    )
    have = dict(zip(ids.tolist(), counts.tolist(), strict=True))
    for cid, n in zip(clips.column("clip_id").to_pylist(), clips.column("frames").to_pylist(), strict=True):
        if have.get(cid, 0) != n:
            problems.append(f"clip {cid} has {have.get(cid, 0)} frames rows, expected {n}")
    dim = store.spec.dim
    lengths = to_numpy(segs.column("features").combine_chunks().value_lengths())
    if lengths.size and np.any(lengths != dim):
        problems.append(f"segment feature vectors are not all of length {dim}")
    return problems


def _content_problems(store: Store, records: list[VersionRecord]) -> list[str]:
    """Versions whose tables no longer hold the rows their record counted (a rewritten
    history); records written before row counts were kept are not checked."""
    problems = []
    for r in records:
        if r.rows is None:
            continue
        try:
            rows = store.row_counts(r.tables)
        except LibraryError as exc:
            problems.append(f"version {r.version}: {exc.problem}")
            continue
        for name, n in rows.items():
            if n != r.rows.get(name, n):
                problems.append(
                    f"version {r.version}: table {name} holds {n} rows, its record counted {r.rows[name]}"
                )
    return problems


def verify_indexes(store: Store) -> list[str]:
    """Problems with the index manifest and files: a damaged manifest, missing files,
    unknown versions, wrong sizes, files that no longer hold what was written."""
    problems = []
    folder = store.path / "indexes"
    versions = {r.version for r in store.versions()}
    try:
        manifest = read_manifest(store, strict=True)
    except LibraryError as exc:
        return [exc.problem]
    names = {e["name"] for e in manifest["entries"]}
    for v, listed in manifest["versions"].items():
        if int(v) not in versions:
            problems.append(f"indexes listed for version {v}, which the library does not have")
        for n in listed:
            if n not in names:
                problems.append(f"version {v} lists index {n}, which the manifest does not hold")
    for e in manifest["entries"]:
        if not all(member(folder, e[f]).is_file() for f in FILES):
            problems.append(f"index {e['name']}: file missing")
            continue
        if not intact(e, folder):
            problems.append(f"index {e['name']}: its files changed since they were written (checksum)")
            continue
        try:
            n = read_index(folder / e["file"], mmap=True).ntotal
            n_ids = read_rows(folder / e["rows"], mmap=True).num_rows
            scaler = FeatureScaler.from_json(json.loads(member(folder, e["meta"]).read_text())["scaler"])
        except (RuntimeError, ValueError, OSError, KeyError, TypeError, pa.ArrowException) as exc:
            problems.append(f"index {e['name']}: unreadable ({exc})")
            continue
        if scaler.mean.shape != (store.spec.dim,):
            problems.append(f"index {e['name']}: its scaler is not of the library's feature size")
        if n != e["n"] or n_ids != e["n"]:
            problems.append(f"index {e['name']}: holds {n} vectors and {n_ids} rows, manifest says {e['n']}")
    return problems


def verify_library(store: Store) -> list[str]:
    """Every problem of a library (empty if none): its tables (:meth:`Store.verify`) and
    its indexes (:func:`verify_indexes`)."""
    problems = verify_tables(store)
    try:
        return problems + verify_indexes(store) + verify_style(store, {r.version for r in store.versions()})
    except LibraryError as exc:  # no version records: the tables said so already
        return problems or [exc.problem]
