"""Checking a library: its tables (version records against the tables, Delta logs, tags,
referential integrity) and its indexes (manifest, files, checksums)."""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np
import pyarrow as pa

from ..core.arrow import to_numpy
from ..core.errors import LibraryError
from ..signals.features import FeatureScaler
from .indexes import read_rows
from .kinds import read_index
from .listing import file_sums, held_by_version, rel_path
from .manifest import FILES, intact, member, read_manifest
from .schema import TABLES
from .store import Store
from .style import verify_style
from .tables import sha256_of
from .versions import VersionRecord

__all__ = ["verify_indexes", "verify_library", "verify_tables"]


def verify_tables(store: Store, quick: bool = False) -> list[str]:
    """Problems found in the tables (empty if none): version records against the
    tables, every data file of every version against the size and SHA-256 its record
    keeps (not with ``quick``), and referential integrity of the latest version. (The
    indexes are checked by :func:`mocapdb.library.verify.verify_library`.)"""
    problems: list[str] = []
    store.forget_listings()  # the disk as it is now, not as this store listed it before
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
        known = {r.version for r in records}
        problems += [
            f"tag {t!r} names version {v}, which the library does not have"
            for t, v in store.tags().items()
            if v not in known
        ]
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
    ahead = [n for n in TABLES if heads[n] > last.tables[n]]
    if ahead and not _writer_busy(store):  # a writer at work is ahead until its record is written
        problems += [
            f"table {n} is at v{heads[n]}, ahead of version {last.version} "
            f"(an interrupted ingest; the next ingest restores it)"
            for n in ahead
        ]
    problems += _content_problems(store, records)
    if not quick:
        problems += _file_problems(store, records)
    problems += _listing_problems(store, records)
    try:
        # the tables as the last record pins them (a commit meanwhile is not half seen)
        clips = store.table("clips", last.version, columns=["clip_id", "frames"])
        frames = store.table("frames", last.version, columns=["clip_id"])
        segs = store.table("segments", last.version, columns=["clip_id", "features"])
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


def _writer_busy(store: Store) -> bool:
    """Whether another process holds the library's writer lock (an ingest at work)."""
    try:
        with store.lock(timeout=0):
            return False
    except LibraryError:
        return True


def _file_problems(store: Store, records: list[VersionRecord]) -> list[str]:
    """Data files of any version that do not hold what was written: each file every
    version's tables list, once, against the size and SHA-256 its version record keeps
    (files of versions written before checksums were kept are not checked)."""
    problems, seen = [], set()
    for name in TABLES:
        sums = file_sums(store, name)
        base = (store.path / name).resolve()
        for r in records:
            try:
                files = store._files(name, r.tables[name]).files
            except LibraryError as exc:
                problems.append(exc.problem)
                continue
            for f, _ in files:
                rel = Path(f).resolve().relative_to(base).as_posix()
                if rel in seen or rel not in sums:
                    continue
                seen.add(rel)
                size, sha = sums[rel]
                if os.path.getsize(f) != size or sha256_of(f) != sha:
                    problems.append(
                        f"table {name}: data file {rel} does not hold what was written (size or checksum)"
                    )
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


def _listing_problems(store: Store, records: list[VersionRecord]) -> list[str]:
    """Versions whose table's Delta log holds a file a later version added (its record
    moved onto a later table), or lists other data files than their records (which reads
    follow, :mod:`~.listing`; versions whose records do not name what they removed are
    read from the log)."""
    problems = []
    for name in TABLES:
        base = (store.path / name).resolve()
        added_by = {f: r.version for r in reversed(records) for f in ((r.files or {}).get(name) or {})}
        for r, held in zip(records, held_by_version(records, name), strict=True):
            try:
                uris = store._delta(name, r.tables[name]).file_uris()
                logged = {rel_path(f, base) for f in uris}
            except LibraryError as exc:
                problems.append(f"version {r.version}: {exc.problem}")
                continue
            except ValueError:  # a path outside the table
                problems.append(f"version {r.version}: table {name} lists a data file outside the table")
                continue
            later = [f for f in sorted(logged) if added_by.get(f, -1) > r.version]
            if later:  # its pointer was moved onto a later version's table
                problems.append(
                    f"version {r.version}: table {name} v{r.tables[name]} holds {later[0]}, which "
                    f"version {added_by[later[0]]} added: its record does not name its own table"
                )
            elif held is not None and held != logged:
                only_log, only_records = sorted(logged - held), sorted(held - logged)
                problems.append(
                    f"version {r.version}: table {name} v{r.tables[name]}: its Delta log lists "
                    f"{len(only_log)} data file(s) its version records do not and lacks "
                    f"{len(only_records)} they name (e.g. {(only_log or only_records)[0]})"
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
        if e.get("spec_hash") != store.spec.hash:
            problems.append(
                f"index {e['name']}: built for feature spec {e.get('spec_hash')}, library.json states "
                f"{store.spec.hash} (its feature_spec was edited)"
            )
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


def verify_library(store: Store, quick: bool = False) -> list[str]:
    """Every problem of a library (empty if none): its tables (:func:`verify_tables`;
    ``quick``: without reading every data file) and its indexes (:func:`verify_indexes`)."""
    problems = verify_tables(store, quick)
    try:
        return problems + verify_indexes(store) + verify_style(store, {r.version for r in store.versions()})
    except LibraryError as exc:  # no version records: the tables said so already
        return problems or [exc.problem]
