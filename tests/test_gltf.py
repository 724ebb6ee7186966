"""glTF 2.0 binary out (``reconstruct --out swim.glb``, ``Reconstruction.to_glb``): read
back by pygltflib, its joints' world positions over the animation are the BVH's within
0.1 mm, its skin and mesh are well formed, and a name it cannot write is refused."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pygltflib
import pytest

from mocapdb.core.rotations import quat_apply, quat_mul
from mocapdb.core.skeleton import BONES, PARENTS
from mocapdb.io.motion import read_motion

from .conftest import run_cli
from .test_retarget import crawls  # noqa: F401  (a library and a synthetic crawl)

_TYPES = {"SCALAR": 1, "VEC3": 3, "VEC4": 4, "MAT4": 16}
_COMPONENTS = {5126: np.float32, 5123: np.uint16, 5121: np.uint8, 5125: np.uint32}


def accessor(doc: pygltflib.GLTF2, i: int) -> np.ndarray:
    a = doc.accessors[i]
    view = doc.bufferViews[a.bufferView]
    blob = doc.binary_blob()
    raw = blob[view.byteOffset + (a.byteOffset or 0) : view.byteOffset + view.byteLength]
    out = np.frombuffer(raw, dtype=_COMPONENTS[a.componentType])[: a.count * _TYPES[a.type]]
    return out.reshape(a.count, _TYPES[a.type]).astype(np.float64)


def joint_world_positions(doc: pygltflib.GLTF2) -> tuple[np.ndarray, np.ndarray]:
    """Each joint node's world position (T, 14, 3) at the animation's frames, composed
    from the nodes' translations and the animated rotations and root translation."""
    anim = doc.animations[0]
    t = accessor(doc, anim.samplers[0].input)[:, 0]
    rot = np.tile([1.0, 0.0, 0.0, 0.0], (t.size, len(BONES), 1))
    trans = np.array([doc.nodes[b].translation for b in range(len(BONES))], dtype=np.float64)
    trans = np.broadcast_to(trans, (t.size, len(BONES), 3)).copy()
    for ch in anim.channels:
        values = accessor(doc, anim.samplers[ch.sampler].output)
        if ch.target.path == "rotation":
            rot[:, ch.target.node] = values[:, [3, 0, 1, 2]]  # glTF's x, y, z, w → w first
        else:
            trans[:, ch.target.node] = values
    world_q = np.empty_like(rot)
    world_p = np.empty_like(trans)
    for b, p in enumerate(PARENTS):
        if p < 0:
            world_q[:, b], world_p[:, b] = rot[:, b], trans[:, b]
        else:
            world_q[:, b] = quat_mul(world_q[:, p], rot[:, b])
            world_p[:, b] = world_p[:, p] + quat_apply(world_q[:, p], trans[:, b])
    return t, world_p


@pytest.fixture(scope="module")
def written(crawls, tmp_path_factory) -> dict:  # noqa: F811
    d = tmp_path_factory.mktemp("gltf")
    for name in ("swim.glb", "swim.bvh"):
        proc = run_cli("reconstruct", crawls["lib"], crawls["synthetic"], "--out", d / name)
        assert proc.returncode == 0, proc.stderr
    return {"glb": d / "swim.glb", "bvh": d / "swim.bvh"}


def test_the_glb_joints_are_where_the_bvh_puts_them(written):
    doc = pygltflib.GLTF2().load(str(written["glb"]))
    t, world = joint_world_positions(doc)
    bvh = read_motion(written["bvh"])
    assert t.size == bvh.n_frames
    np.testing.assert_allclose(t, bvh.t - bvh.t[0] + t[0], atol=1e-5)
    assert np.abs(world - bvh.positions[:, :, 0] - bvh.root[:, None]).max() < 1e-4


def test_the_glb_is_a_skinned_body_with_its_animation(written):
    doc = pygltflib.GLTF2().load(str(written["glb"]))
    assert doc.asset.version == "2.0" and len(doc.scenes[doc.scene].nodes) == 2
    skin = doc.skins[0]
    assert skin.joints == list(range(len(BONES))) and [doc.nodes[j].name for j in skin.joints] == list(BONES)
    prim = doc.meshes[0].primitives[0]
    pos = accessor(doc, prim.attributes.POSITION)
    a = doc.accessors[prim.attributes.POSITION]
    np.testing.assert_allclose(a.min, pos.min(axis=0), atol=1e-6)  # glTF requires POSITION bounds
    np.testing.assert_allclose(a.max, pos.max(axis=0), atol=1e-6)
    assert doc.accessors[prim.indices].count == 14 * 12 * 3  # a box of 12 triangles per bone
    weights = accessor(doc, prim.attributes.WEIGHTS_0)
    assert np.allclose(weights.sum(axis=1), 1.0)
    # every triangle faces outwards (glTF's front faces are counter-clockwise)
    tri = pos[accessor(doc, prim.indices)[:, 0].astype(int).reshape(-1, 3)]
    box = accessor(doc, prim.attributes.JOINTS_0)[:, 0][accessor(doc, prim.indices)[:, 0].astype(int)][::3]
    centres = np.array([pos[8 * b : 8 * b + 8].mean(axis=0) for b in range(len(BONES))])
    normal = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    assert (np.einsum("ij,ij->i", normal, tri.mean(axis=1) - centres[box.astype(int)]) > 0).all()
    # the inverse bind matrices undo each joint's rest position
    ibm = accessor(doc, skin.inverseBindMatrices).reshape(-1, 4, 4)
    assert np.allclose(ibm[:, :3, :3], np.eye(3))
    times = accessor(doc, doc.animations[0].samplers[0].input)[:, 0]
    assert (np.diff(times) > 0).all()


def test_a_reconstruction_writes_glb_from_python(crawls, tmp_path: Path):  # noqa: F811
    from mocapdb.io.recording_files import read_recording
    from mocapdb.query import Library

    res = Library(crawls["lib"]).reconstruct(read_recording(crawls["synthetic"]))
    path = res.to_glb(tmp_path / "s.glb")
    _, world = joint_world_positions(pygltflib.GLTF2().load(str(path)))
    assert np.abs(world - res.motion.positions[:, :, 0]).max() < 1e-4


@pytest.mark.parametrize(
    "extra, message",
    [
        (["--out", "{d}/swim.fbx"], "no other format"),
        (["--out", "{d}/swim.glb", "--rig", "mixamo"], "leave out --rig"),
    ],
)
def test_an_output_it_cannot_write_is_refused(crawls, tmp_path: Path, extra, message):  # noqa: F811
    proc = run_cli("reconstruct", crawls["lib"], crawls["synthetic"], *(a.format(d=tmp_path) for a in extra))
    assert proc.returncode == 2 and message in proc.stderr and len(proc.stderr.splitlines()) == 1
    assert list(tmp_path.iterdir()) == []
