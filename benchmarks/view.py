"""The session page against recording length: the time to build it from a reconstruction's
Parquet (``mocapdb view``'s work, in this process), its size, and in a headless Chromium
(when one is installed) the time to load it from disk, the animation's draws a second
while playing, and a seek's time. Six synthetic WAA-006 sensors at 333 Hz against a
3-subject synthetic library (our own generator: a test of the page's cost, not of
accuracy).

Run: ``python benchmarks/view.py [--lengths 30,180,600]``. Prints a table, writes
``benchmarks/results/view.json``.
"""

from __future__ import annotations

import argparse
import shutil
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from benchmarks._common import record, table


def in_browser(page: Path) -> dict:
    """Load ``page`` from disk in headless Chromium, play it 2 s, seek: the seconds to
    load, draws a second, milliseconds a seek (empty without a browser)."""
    exe = shutil.which("chromium") or shutil.which("chromium-browser")
    try:
        from playwright.sync_api import sync_playwright
    except ImportError:
        return {}
    if not exe:
        return {}
    with sync_playwright() as p:
        browser = p.chromium.launch(executable_path=exe, args=["--no-sandbox"])
        tab = browser.new_page(viewport={"width": 1280, "height": 900})
        t = time.perf_counter()
        tab.goto(page.resolve().as_uri())
        tab.wait_for_function("window.mocapdbView !== undefined")
        load = time.perf_counter() - t
        before = tab.evaluate("window.mocapdbView.drawn")
        tab.click("#play")
        tab.wait_for_timeout(2000)
        tab.click("#play")
        draws = (tab.evaluate("window.mocapdbView.drawn") - before) / 2.0
        t = time.perf_counter()
        tab.evaluate("window.mocapdbView.seek(window.mocapdbView.t0 + 7.3)")
        seek = time.perf_counter() - t
        browser.close()
    return {"load_s": load, "draws_per_s": draws, "seek_ms": seek * 1e3}


def main() -> None:
    from mocapdb.ingestion import ingest
    from mocapdb.query import Library
    from mocapdb.signals.simulate import simulate
    from mocapdb.synth.library import random_subject, write_library
    from mocapdb.synth.swimmer import synthesize
    from mocapdb.viz.page import build_page, write_page

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--lengths", default="30,180,600", help="recording lengths, s (comma-separated)")
    args = ap.parse_args()
    work = Path(tempfile.mkdtemp())
    for e in write_library(work / "ground", subjects=3, conditions=("lying", "standing"), seconds=20):
        ingest(work / "lib", [work / "ground" / e["bvh"]], e["condition"], e["subject"])
    lib = Library(work / "lib")
    rows = []
    for s in (float(x) for x in args.lengths.split(",")):
        swim = synthesize(random_subject("crawl", seed=77), "underwater", seconds=s, seed=7)
        rec = simulate(swim.motion, "waa006", seed=1)
        parquet = work / f"swim_{s:g}.recon.parquet"
        lib.reconstruct_to(rec, work / f"swim_{s:g}.bvh", parquet)
        t = time.perf_counter()
        page = write_page(work / f"swim_{s:g}.html", build_page([parquet]))
        build = time.perf_counter() - t
        row = {"seconds": s, "build_s": build, "mb": page.stat().st_size / 1e6, **in_browser(page)}
        rows.append(row)
        print(f"  {s:g} s: built in {build:.2f} s, {row['mb']:.1f} MB", flush=True)
    cols = [
        ("seconds", "recording s", ".0f"),
        ("build_s", "build s", ".2f"),
        ("mb", "page MB", ".1f"),
        ("load_s", "browser load s", ".2f"),
        ("draws_per_s", "draws/s playing", ".0f"),
        ("seek_ms", "seek ms", ".1f"),
    ]
    print(table(rows, cols))
    record("view", {"rows": rows})
    shutil.rmtree(work, ignore_errors=True)


if __name__ == "__main__":
    main()
