"""The README's examples run verbatim, in order, as a newcomer runs them after `make demo`.

Fenced blocks: ``sh`` blocks run in bash, ``python`` blocks in this interpreter, ``toml``
blocks must be valid column maps; a block right after ``<!-- not run: why -->`` is left out
(the Dask configuration: it needs a cluster). Of the quick start, ``make demo`` runs here;
``make test`` is the command that runs this test, so CI runs it verbatim.
"""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest

from mocapdb.io.columns import ColumnMap

REPO = Path(__file__).resolve().parents[1]
README = (REPO / "README.md").read_text(encoding="utf-8")
FENCE = re.compile(r"(<!-- not run: [^>]*-->\s*)?^( *)```(\w+)\n(.*?)^\2```", re.S | re.M)


def blocks(language: str) -> list[str]:
    out = []
    for skip, indent, lang, body in FENCE.findall(README):
        if lang == language and not skip:
            out.append("\n".join(line.removeprefix(indent) for line in body.splitlines()))
    return out


def quick_start() -> list[str]:
    first = blocks("sh")[0]
    return [line.split("#")[0].strip() for line in first.splitlines() if line.strip()]


def env() -> dict[str, str]:
    bin_dir = str(Path(sys.executable).parent)
    return {**os.environ, "PATH": bin_dir + os.pathsep + os.environ.get("PATH", ""), "MPLBACKEND": "Agg"}


def test_the_quick_start_is_the_two_make_commands():
    assert quick_start() == ["make demo", "make test"]


def test_every_toml_example_is_a_valid_column_map():
    maps = blocks("toml")
    assert maps, "the README shows a column map"
    for text in maps:
        ColumnMap.from_dict(tomllib.loads(text), "README.md")


@pytest.mark.skipif(shutil.which("make") is None, reason="needs make, as the quick start does")
def test_readme_examples_run_verbatim_after_make_demo():
    demo = subprocess.run(["make", "demo"], cwd=REPO, capture_output=True, text=True, env=env(), timeout=600)
    assert demo.returncode == 0, demo.stderr[-2000:]
    assert (REPO / "demo-out" / "library").is_dir()
    for i, script in enumerate(blocks("sh")[1:], 1):
        proc = subprocess.run(
            ["bash", "-e", "-c", script], cwd=REPO, capture_output=True, text=True, env=env()
        )
        assert proc.returncode == 0, f"sh example {i}:\n{script}\n{proc.stderr[-2000:]}"
    for i, code in enumerate(blocks("python"), 1):
        proc = subprocess.run(
            [sys.executable, "-c", code], cwd=REPO, capture_output=True, text=True, env=env()
        )
        assert proc.returncode == 0, f"python example {i}:\n{code}\n{proc.stderr[-2000:]}"
