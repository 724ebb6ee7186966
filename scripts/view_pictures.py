"""Screenshots of the session page (``mocapdb view``) for the README and docs/, taken in a
headless Chromium (``apt-get install chromium``; playwright from the test extra):

- ``docs/view_demo.png``: the demo's synthetic swim (``make demo`` first), hybrid and
  action capture against the truth (our own generator: a unit test, not a claim);
- ``docs/view_cmu_crawl.png``: the real CMU front crawl mimed lying (126_11, with
  ``../shared/data``), its six sensors simulated, reconstructed against the demo's
  synthetic library and drawn against the take itself.

Run: ``python scripts/view_pictures.py [DEMO_OUT] [OUT_DIR]``.
"""

from __future__ import annotations

import shutil
import sys
import tempfile
from pathlib import Path

from mocapdb.io.motion import read_motion
from mocapdb.io.recording_files import write_recording
from mocapdb.query import Library
from mocapdb.signals.simulate import simulate
from mocapdb.viz.page import build_page, write_page

CMU = Path(__file__).resolve().parents[1].parent / "shared" / "data" / "bvh-cmu126" / "126_11_first_half.bvh"


def shoot(page: Path, png: Path, at: float) -> Path:
    """A screenshot of ``page`` at time ``at`` (s), the whole page."""
    from playwright.sync_api import sync_playwright

    exe = shutil.which("chromium") or shutil.which("chromium-browser")
    with sync_playwright() as p:
        browser = p.chromium.launch(executable_path=exe, args=["--no-sandbox"])
        tab = browser.new_page(viewport={"width": 1280, "height": 900}, device_scale_factor=1)
        tab.goto(page.resolve().as_uri())
        tab.wait_for_function("window.mocapdbView !== undefined")
        tab.evaluate(f"window.mocapdbView.seek({at})")
        tab.screenshot(path=str(png), full_page=True)
        browser.close()
    return png


def main(demo: Path, out: Path) -> None:
    swim = demo / "swim"
    page = write_page(
        out / "view_demo.html",
        build_page(
            [swim / "S04_hybrid.parquet", swim / "S04_action-capture.parquet"],
            truth=swim / "S04_crawl_underwater.bvh",
            title="demo: a synthetic crawl (our own generator: a unit test, not a claim)",
        ),
    )
    print(shoot(page, out / "view_demo.png", 5.2))
    page.unlink()
    if not CMU.exists():
        print(f"skipped the real take: {CMU} is not here")
        return
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        rec = simulate(read_motion(CMU), "waa006", seed=1)
        write_recording(rec, tmp / "cmu.imu.parquet")
        Library(demo / "library").reconstruct(rec).to_parquet(tmp / "cmu.recon.parquet")
        page = write_page(
            tmp / "cmu.html",
            build_page(
                [tmp / "cmu.recon.parquet"],
                truth=CMU,
                condition="lying",
                title="real CMU front crawl 126_11 mimed lying, sensors simulated, synthetic library",
            ),
        )
        print(shoot(page, out / "view_cmu_crawl.png", 3.3))


if __name__ == "__main__":
    main(
        Path(sys.argv[1] if len(sys.argv) > 1 else "demo-out"),
        Path(sys.argv[2] if len(sys.argv) > 2 else "docs"),
    )
