"""The commands of a library as a whole: ``versions``, ``tag``, ``verify`` and ``index``."""

from __future__ import annotations

import argparse

from .common import Command, Result, json_option, library_arg, progress, version_arg, version_option

__all__ = ["COMMANDS"]


def _names(value) -> str:
    """One label, or the list a mixed (manifest) ingest records."""
    return "/".join(value) if isinstance(value, list) else str(value)


def _versions(args: argparse.Namespace) -> Result:
    from ..library.store import Store

    store = Store.open(args.library)
    tags: dict[int, list[str]] = {}
    for name, v in store.tags().items():
        tags.setdefault(v, []).append(name)
    rows = [{**r.to_json(), "tags": sorted(tags.get(r.version, []))} for r in store.versions()]
    moves = store.tag_moves()
    lines = [f"tag {m['tag']!r} moved from v{m['from']} to v{m['to']} at {m['time']}" for m in moves]
    for r in rows:
        a = r["added"]
        labels = ", ".join(_names(a.get(k, "?")) for k in ("subject", "condition", "stroke"))
        what = (
            f"+{a.get('clips', 0)} clips ({labels}), +{sum(a.get('segments', {}).values())} segments"
            if a
            else r["note"]
        )
        tag = f"  [{', '.join(r['tags'])}]" if r["tags"] else ""
        lines.append(f"v{r['version']:<4} {r['time']}  {what}{tag}")
    return Result(rows if not moves else {"versions": rows, "tag_moves": moves}, lines)


def _tag(args: argparse.Namespace) -> Result:
    from ..library.store import Store

    v = Store.open(args.library).tag(args.name, version_arg(args.version), force=args.force)
    return Result(
        {"library": str(args.library), "tag": args.name, "version": v},
        [f"{args.library}: tagged version {v} as {args.name!r}"],
    )


def _tag_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("library", help="library directory")
    p.add_argument("name", help="tag name: letters, digits, '.', '_' or '-'")
    p.add_argument(
        "--force",
        action="store_true",
        help="move a tag that names another version already (the move is recorded)",
    )


def _verify_args(p: argparse.ArgumentParser) -> None:
    library_arg(p)
    p.add_argument(
        "--quick", action="store_true", help="skip reading every data file for its checksum (large libraries)"
    )


def _verify(args: argparse.Namespace) -> Result:
    from ..library.store import Store
    from ..library.verify import verify_library

    store = Store.open(args.library)
    problems = verify_library(store, quick=args.quick)
    data = {"library": str(args.library), "ok": not problems, "problems": problems}
    if problems:  # every problem on stdout, the error in one line on stderr
        more = f" (and {len(problems) - 1} more)" if len(problems) > 1 else ""
        return Result(
            data, [f"{args.library}: {p}" for p in problems], error=f"{args.library}: {problems[0]}{more}"
        )
    rec = store.latest()
    tables = ", ".join(f"{k} v{v}" for k, v in rec.tables.items())
    return Result(data, [f"{args.library}: ok (version {rec.version}; tables {tables})"])


def _index(args: argparse.Namespace) -> Result:
    from ..library.build import build_indexes
    from ..library.kinds import parse_params
    from ..library.manifest import prune_indexes
    from ..library.store import Store
    from ..library.style import prune_style, store_style_model

    store = Store.open(args.library)
    if args.prune:
        done = prune_indexes(store)
        style = prune_style(store, set(done["kept_versions"]))
        done = {
            **done,
            "removed": done["removed"] + style["removed"],
            "bytes": done["bytes"] + style["bytes"],
        }
        kept = ", ".join(map(str, done["kept_versions"]))
        line = (
            f"{args.library}: removed {len(done['removed'])} index(es), {done['bytes'] / 1e6:.1f} MB; "
            f"kept those of version(s) {kept}"
        )
        return Result(done, [line])
    params = parse_params(args.param or [], args.kind)
    entries = build_indexes(
        store,
        version_arg(args.version),
        kind=args.kind,
        params=params,
        progress=progress(0, "indexes", "index"),
    )
    version = store.resolve(version_arg(args.version)).version
    style = store_style_model(store, version)
    lines = [
        f"{'part':<7}{'condition':<10}{'segments':>9}  {'kind':<6}{'recall@1':>9}{'recall@5':>9}  params"
    ]
    for e in entries:
        r = e.get("recall", {})
        par = " ".join(f"{k}={v}" for k, v in e["params"].items()) or "-"
        lines.append(
            f"{e['part']:<7}{e['condition']:<10}{e['n']:>9}  {e['kind']:<6}"
            f"{r.get('recall@1', float('nan')):>9.3f}{r.get('recall@5', float('nan')):>9.3f}  {par}"
        )
    if style is not None:
        lines.append(
            f"style model: {style['segments']} labelled strokes of {len(style['subjects'])} subject(s), "
            f"{len(style['turns'])} wrist check(s), {style['bytes'] / 1e6:.1f} MB ({style['file']})"
        )
    return Result(entries, lines)


def _index_args(p: argparse.ArgumentParser) -> None:
    from ..library.kinds import INDEX_KINDS, KINDS

    p.add_argument("library", help="library directory")
    p.add_argument("--kind", choices=list(KINDS), default="auto", help="index kind (default auto: by size)")
    ranges = "; ".join(
        f"{k.name}: " + ", ".join(f"{q.name} {q._range()}" for q in k.params.values())
        for k in INDEX_KINDS.values()
        if k.params
    )
    p.add_argument("--param", action="append", metavar="NAME=VALUE", help=f"index parameter ({ranges})")
    p.add_argument(
        "--prune",
        action="store_true",
        help="delete index files neither the latest nor a tagged version uses (another version "
        "answers again after `mocapdb index LIB --version N`)",
    )


COMMANDS = {
    "versions": Command(
        "versions",
        _versions,
        "list library versions and what each added",
        "List the versions of a library, with what each added and its tags.",
        "mocapdb versions lib --json",
        library_arg,
        (json_option,),
    ),
    "tag": Command(
        "tag",
        _tag,
        "name a library version",
        "Name a library version (default: the latest) so reads can pin it by name.",
        "mocapdb tag lib paper-v1 --version 3",
        _tag_args,
        (version_option, json_option),
    ),
    "verify": Command(
        "verify",
        _verify,
        "check that tables, versions and indexes agree",
        "Check the library: version records against the tables, every data file of every "
        "version against the size and SHA-256 its version record keeps (--quick: not), "
        "referential integrity of the latest version, and the index files. Exit 2 naming the "
        "problem if any.",
        "mocapdb verify lib\n  mocapdb verify lib --quick",
        _verify_args,
        (json_option,),
    ),
    "index": Command(
        "index",
        _index,
        "build the faiss indexes of a version and show their kind and recall",
        "Build (or rebuild) the faiss index of every part and condition of a library version "
        "and list each with its kind, parameters and recall@1/@5 against exact search (measured "
        "on held-out library segments when built). Kinds: auto (by size: flat, then hnsw, then "
        "ivfpq), flat, hnsw, ivfpq. Only ingest and this command build indexes; a query never does.",
        "mocapdb index lib\n  mocapdb index lib --kind hnsw --param efSearch=128\n"
        "  mocapdb index lib --prune",
        _index_args,
        (version_option, json_option),
    ),
}
