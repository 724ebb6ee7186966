"""Compare two `mocapdb demo` output folders: same library content, same reconstructions.

    python scripts/compare_demo.py BEFORE_DIR AFTER_DIR [--tol 1e-9]

Prints the largest difference of every reconstructed column (rotations, positions,
distances), whether each library table holds the same rows (ingest ids and times aside),
and whether the reports agree (timings aside). Exit 1 when anything differs beyond
``--tol``. Used to show that a refactor kept behaviour.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq

from mocapdb.library.schema import flat_values
from mocapdb.library.store import Store


def _strip(report: dict) -> dict:
    return {k: v for k, v in report.items() if k not in ("seconds", "library")}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("before", type=Path)
    ap.add_argument("after", type=Path)
    ap.add_argument("--tol", type=float, default=1e-9)
    args = ap.parse_args()
    ok = True
    for method in ("hybrid", "action-capture"):
        a = pq.read_table(args.before / "swim" / f"S04_{method}.parquet")
        b = pq.read_table(args.after / "swim" / f"S04_{method}.parquet")
        missing = [c for c in a.column_names if c not in b.column_names]
        added = [c for c in b.column_names if c not in a.column_names]
        if missing or len(a) != len(b):
            print(f"{method}: rows or columns differ (missing {missing})")
            ok = False
            continue
        if added:
            print(f"{method}: new columns {', '.join(added)}")
        worst, where = 0.0, ""
        for c in a.column_names:
            if c.endswith("segment_id"):
                same = a.column(c).to_pylist() == b.column(c).to_pylist()
                if not same:
                    print(f"{method}: {c} differs")
                    ok = False
                continue
            x = a.column(c).to_numpy(zero_copy_only=False).astype(float)
            b_c = b.column(c)
            y = b_c.to_numpy(zero_copy_only=False).astype(float)
            d = float(np.nanmax(np.abs(x - y))) if x.size else 0.0
            if not np.array_equal(np.isnan(x), np.isnan(y)):
                d = np.inf
            if d > worst:
                worst, where = d, c
        print(f"{method}: largest difference {worst:.3g} ({where or '-'})")
        ok &= worst <= args.tol
        ra = json.loads((args.before / "swim" / f"S04_{method}.report.json").read_text())
        rb = json.loads((args.after / "swim" / f"S04_{method}.report.json").read_text())
        if _strip(ra) != _strip(rb):
            keys = [k for k in _strip(ra) if _strip(ra).get(k) != _strip(rb).get(k)]
            print(f"{method}: report differs in {keys} (new keys: {sorted(set(rb) - set(ra))})")
            ok = False
    ca = Store.open(args.before / "library").content()
    cb = Store.open(args.after / "library").content()
    for name in ca:
        ta, tb = ca[name].drop_columns(["path"]) if name == "clips" else ca[name], cb[name]
        if name == "clips":
            tb = tb.drop_columns(["path"])
        common = [c for c in ta.column_names if c in tb.column_names]  # a newer format adds columns
        same = len(ta) == len(tb) and bool(common)
        worst, where = 0.0, ""
        for col in common if same else ():
            a, b = ta.column(col).combine_chunks(), tb.column(col).combine_chunks()
            if a.type == b.type and a.equals(b):
                continue
            try:  # numbers (also in another library format, named per-bone columns): how far apart?
                x, y = flat_values(a).astype(float), flat_values(b).astype(float)
            except (TypeError, ValueError, AttributeError):
                same = False
                continue
            if x.shape != y.shape or not np.array_equal(np.isnan(x), np.isnan(y)):
                same = False
                continue
            d = float(np.nanmax(np.abs(x - y))) if x.size else 0.0
            if d > worst:
                worst, where = d, col
        same &= worst <= args.tol
        exact = f"largest difference {worst:.3g} ({where})" if worst else "identical"
        print(
            f"library table {name}: {'same' if same else 'DIFFERENT'} ({len(ta)} vs {len(tb)} rows; {exact})"
        )
        ok &= same
    print("same" if ok else "DIFFERENT")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
