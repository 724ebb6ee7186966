"""The benchmark suite's summary: rendered from result files, put between the README's
markers and nowhere else. (Timings are measured by the benchmarks, never asserted here.)"""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from benchmarks import __main__ as bench


def test_summary_renders_results_and_replaces_only_the_marked_text(tmp_path: Path, monkeypatch):
    results = tmp_path / "results"
    results.mkdir()
    ingest = {
        "machine": "test-machine",
        "clips": 2,
        "seconds_per_clip": 5.0,
        "frames": 1200,
        "rows": [
            {
                "mode": "1 process",
                "frames_per_s": 1000.0,
                "speedup": 1.0,
                "memory_mb": 300.0,
                "same_library": True,
            },
            {
                "mode": "dask 2 workers",
                "frames_per_s": 1500.0,
                "speedup": 1.5,
                "memory_mb": 200.0,
                "same_library": False,
            },
        ],
    }
    (results / "ingest.json").write_text(json.dumps(ingest))
    readme = tmp_path / "README.md"
    readme.write_text(f"# title\n\nbefore\n{bench.START}\nold table\n{bench.END}\nafter\n")
    monkeypatch.setattr(bench, "RESULTS", results)
    monkeypatch.setattr(bench, "README", readme)
    text = bench.summary()
    assert "| dask 2 workers | 1,500 | 1.50 | 200 | **no** |" in text and "test-machine" in text
    assert "Search" not in text  # no index results: no index table
    bench.update_readme(text)
    out = readme.read_text()
    assert out.startswith("# title\n\nbefore\n") and out.endswith(f"{bench.END}\nafter\n")
    assert "old table" not in out and "| 1 process | 1,000 |" in out
    readme.write_text("no markers\n")
    with pytest.raises(SystemExit, match="no <!-- benchmarks:start -->"):
        bench.update_readme(text)
