"""The shape of the package: imports run one way, project imports sit at the top of
modules, functions stay short, and the body vocabulary is stated once (DESIGN.md)."""

from __future__ import annotations

import ast
from pathlib import Path

import grimp
import numpy as np
import pytest

import mocapdb
from mocapdb.cli import build_parser
from mocapdb.core import body
from mocapdb.core.body import CLIP_STROKES, DEFAULT_POLICY, GROUND_CONDITIONS, PARTS, SENSORS, TILT_SENSORS
from mocapdb.core.skeleton import BONE_INDEX, BONES
from mocapdb.library import build, kinds
from mocapdb.query import RECONSTRUCT_PARAMS, ReconstructOptions
from mocapdb.signals import parts
from mocapdb.signals.simulate import simulate
from mocapdb.synth.swimmer import synthesize

PACKAGE = Path(mocapdb.__file__).parent
SOURCES = sorted(PACKAGE.rglob("*.py"))
#: Optional heavy parts imported where they are used (DESIGN.md): Dask.
LAZY_OK = {"mocapdb.ingestion.dask"}
#: Modules whose functions may import project modules: the command line, whose commands
#: each import the layer they run, so that a command starts without loading the others
#: (``test_a_command_imports_only_what_it_runs``).
LAZY_IMPORTERS = {f"cli/{p.name}" for p in (PACKAGE / "cli").glob("*.py")}

#: The layers, bottom first: each is a folder of the package; a module may import from its
#: own folder (no cycles) or from a folder of a lower layer, never from a higher one.
LAYERS = [
    ["core"],
    ["io"],
    ["signals"],
    ["synth"],
    ["library"],
    ["ingestion"],
    ["query"],
    ["analysis", "viz"],
    ["cli", "__main__"],
]


@pytest.fixture(scope="module")
def graph():
    return grimp.build_graph("mocapdb")


def test_no_import_cycles(graph):
    cycles = []
    for m in sorted(graph.modules):
        for imported in graph.find_modules_directly_imported_by(m):
            if imported != m and graph.chain_exists(imported, m):
                cycles.append((m, imported, graph.find_shortest_chain(imported, m)))
    assert not cycles, cycles[:5]


def test_modules_import_only_downwards(graph):
    rank = {f"mocapdb.{name}": i for i, layer in enumerate(LAYERS) for name in layer}

    def layer_of(module: str) -> int:
        parts_ = module.split(".")
        return rank[".".join(parts_[:2])] if len(parts_) > 1 else -1

    wrong = []
    for m in sorted(graph.modules):
        if m == "mocapdb":
            continue
        for imported in graph.find_modules_directly_imported_by(m):
            if imported == "mocapdb":  # the package itself (its version)
                continue
            if layer_of(imported) > layer_of(m):
                wrong.append(f"{m} imports {imported}")
    assert not wrong, wrong
    unknown = {".".join(m.split(".")[:2]) for m in graph.modules} - set(rank) - {"mocapdb"}
    assert not unknown, f"modules missing from LAYERS: {unknown}"


def test_every_module_sits_in_a_layer_folder():
    flat = sorted(p.name for p in PACKAGE.glob("*.py") if p.name not in ("__init__.py", "__main__.py"))
    assert not flat, f"modules outside the layer folders: {flat}"


def _functions(tree: ast.AST):
    for node in ast.walk(tree):
        if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef):
            yield node


def test_project_imports_sit_at_the_top_of_modules():
    inside = []
    for path in SOURCES:
        if str(path.relative_to(PACKAGE)) in LAZY_IMPORTERS:
            continue
        tree = ast.parse(path.read_text())
        for fn in _functions(tree):
            for node in ast.walk(fn):
                if isinstance(node, ast.ImportFrom) and (
                    node.level > 0 or (node.module or "").startswith("mocapdb")
                ):
                    target = node.module or ""
                    if not any(target.endswith(ok.rsplit(".", 1)[1]) for ok in LAZY_OK):
                        inside.append(
                            f"{path.relative_to(PACKAGE)}:{node.lineno} from {'.' * node.level}{target}"
                        )
    assert not inside, inside


#: The most lines a module, a class and a function may hold (docstrings included).
MAX_MODULE, MAX_CLASS, MAX_FUNCTION = 600, 300, 80


def test_rooms_stay_small():
    """No module over 600 lines, no class over 300, no function over 80."""
    big = []
    for path in SOURCES:
        text = path.read_text()
        where = path.relative_to(PACKAGE)
        if len(text.splitlines()) > MAX_MODULE:
            big.append(f"{where} ({len(text.splitlines())} lines)")
        for node in ast.walk(ast.parse(text)):
            limit = MAX_CLASS if isinstance(node, ast.ClassDef) else MAX_FUNCTION
            if isinstance(node, ast.ClassDef | ast.FunctionDef | ast.AsyncFunctionDef):
                n = node.end_lineno - node.lineno + 1
                if n > limit:
                    big.append(f"{where}:{node.lineno} {node.name} ({n} lines)")
    assert not big, big


#: The maths: modules that take arrays and return arrays, whatever a library is stored in.
MATHS = [
    "mocapdb.core.rotations",
    "mocapdb.core.filters",
    "mocapdb.core.spline",
    "mocapdb.signals.segment",
    "mocapdb.signals.simulate",
    "mocapdb.signals.parts",
    "mocapdb.signals.laps",
    "mocapdb.query.reconstruct",
    "mocapdb.query.tilt",
    "mocapdb.query.limbs",
    "mocapdb.query.pipeline",
]
#: What the maths must not reach, directly or through any module it imports.
STORAGE = ["mocapdb.library", "mocapdb.query.ground", "pyarrow", "deltalake", "faiss"]


def test_the_maths_reaches_no_store_index_or_arrow():
    graph = grimp.build_graph("mocapdb", include_external_packages=True)
    reached = []
    for m in MATHS:
        for target in STORAGE:
            targets = [t for t in graph.modules if t == target or t.startswith(target + ".")]
            for t in targets:
                if graph.chain_exists(m, t):
                    reached.append(" → ".join(graph.find_shortest_chain(m, t)))
    assert not reached, reached


# ------------------------------------------------------------------ the vocabulary


def test_the_vocabulary_agrees_with_itself_and_the_skeleton():
    assert list(SENSORS) == ["l_wrist", "r_wrist", "l_ankle", "r_ankle", "head", "waist"]  # contract order
    for s in SENSORS.values():
        assert s.bone in BONE_INDEX and 0 <= s.mount.along <= 1
    for p in PARTS.values():
        assert p.kind in body.PART_KINDS and p.sensor in SENSORS and p.condition in GROUND_CONDITIONS
        assert all(b in BONES for b in p.bones) and p.driven == p.bones[1]
        assert [body.part_of_bone(b) for b in p.bones] == [p.name] * 3
    assert {b for p in PARTS.values() for b in p.bones} | set(TILT_SENSORS) == set(BONES)
    assert DEFAULT_POLICY == {"l_arm": "standing", "r_arm": "standing", "l_leg": "lying", "r_leg": "lying"}


def test_every_module_takes_its_names_from_the_vocabulary():
    assert set(build.build_indexes.__globals__["PARTS"]) == set(PARTS)
    assert set(parts.SEGMENTERS) == set(body.PART_KINDS)
    from mocapdb.query.limbs import RECONSTRUCTORS

    assert set(RECONSTRUCTORS) == set(body.PART_KINDS)
    assert ReconstructOptions().policy == DEFAULT_POLICY
    rec = simulate(synthesize(seconds=2).motion, "ideal")
    assert rec.sensors == tuple(SENSORS)
    # the command line offers exactly the vocabulary's and the tables' values
    sub = next(a for a in build_parser()._actions if a.dest == "command").choices
    flags = {a.dest: a for a in sub["ingest"]._actions}
    assert tuple(flags["condition"].choices) == GROUND_CONDITIONS
    assert tuple(flags["stroke"].choices) == CLIP_STROKES
    recon = {a.dest: a for a in sub["reconstruct"]._actions}
    for name, p in RECONSTRUCT_PARAMS.items():
        assert name in recon, name
        if p.choices:
            assert list(recon[name].choices) == list(p.choices)
            assert all(v in recon[name].help for v in p.choices)  # --help lists the values
    assert tuple(next(a for a in sub["index"]._actions if a.dest == "kind").choices) == kinds.KINDS


def test_a_seventh_sensor_is_one_entry_in_the_vocabulary(tmp_path, monkeypatch):
    """A sacrum-mounted second trunk sensor: declared in body.SENSORS only, it is simulated,
    written and read in the contract layout, and a reconstruction runs with it present."""
    from mocapdb.core.body import Mount, Sensor
    from mocapdb.ingestion import ingest
    from mocapdb.io.bvh_writer import write_bvh
    from mocapdb.io.recording_files import read_recording, write_recording
    from mocapdb.query import Library
    from mocapdb.synth.library import random_subject

    monkeypatch.setitem(SENSORS, "sacrum", Sensor("sacrum", Mount("trunk", 0.0)))
    for cond in ("standing", "lying"):
        clip = synthesize(random_subject("crawl", seed=1), cond, seconds=8, seed=1)
        ingest(tmp_path / "lib", [write_bvh(clip.motion, tmp_path / f"{cond}.bvh")], cond, "S01")
    swim = synthesize(random_subject("crawl", seed=2), "underwater", seconds=8, seed=2)
    rec = read_recording(write_recording(simulate(swim.motion, "waa006"), tmp_path / "seven.parquet"))
    assert rec.sensors[-1] == "sacrum" and len(rec.sensors) == 7
    res = Library(tmp_path / "lib").reconstruct(rec)
    assert np.isfinite(res.rotations).all() and not any("sacrum" in w for w in res.report["warnings"])


def test_the_wrist_and_ankle_boards_sit_as_documented():
    """The documented mounting, pinned (simulation and reconstruction read the same table,
    so a wrong entry would cancel out everywhere else): a wrist board's X runs along its
    forearm towards the hand and its Z (the ±300 dps axis) out of the back of the wrist,
    which faces up (+Y) in the prone rest pose; an ankle board's X runs along the calf
    towards the foot, its Z out of the front of the shin (−Y at rest). The right wrist's is
    the mirror image of the left's (forearms along −Z and +Z)."""
    from mocapdb.core.rotations import quat_apply, quat_conj
    from mocapdb.core.skeleton import REST_DIRECTIONS

    up, down = np.array([0.0, 1.0, 0.0]), np.array([0.0, -1.0, 0.0])
    for name, normal in (("l_wrist", up), ("r_wrist", up), ("l_ankle", down), ("r_ankle", down)):
        s = SENSORS[name]
        bone_from_sensor = quat_conj(np.asarray(s.mount.rotation))
        along = REST_DIRECTIONS[BONE_INDEX[s.bone]]
        np.testing.assert_allclose(quat_apply(bone_from_sensor, [1.0, 0.0, 0.0]), along, atol=1e-12)
        np.testing.assert_allclose(quat_apply(bone_from_sensor, [0.0, 0.0, 1.0]), normal, atol=1e-12)
    left, right = (
        quat_apply(quat_conj(np.asarray(SENSORS[w].mount.rotation)), [1.0, 0, 0])
        for w in ("l_wrist", "r_wrist")
    )
    np.testing.assert_allclose(left * [1, 1, -1], right, atol=1e-12)
