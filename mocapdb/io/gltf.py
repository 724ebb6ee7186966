"""glTF 2.0 binary (``.glb``) of a motion on the canonical skeleton, via pygltflib: one
node per bone (its proximal joint; translation the bone's offset in its parent, rotation
the bone's rotation relative to its parent), a skinned mesh of one box per bone so that
Blender, three.js and glTF viewers show a body, and one animation (each node's rotation,
the root's translation) sampled at the motion's frames.

Units and axes are glTF's own, which are the swim frame's: metres, +Y up (the swimmer
travels along +X). The rest pose (every bone's global rotation identity) is the bind
pose. pygltflib is imported when a file is written.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from ..core.atomic import AtomicFile
from ..core.rotations import quat_conj, quat_mul, quat_normalize
from ..core.skeleton import BONES, PARENTS, REST_DIRECTIONS, Motion, Skeleton, forward_kinematics

__all__ = ["GlbStream", "write_glb"]

Array = NDArray[np.float64]

#: Half the width (m) of each bone's box in the skinned mesh: trunk, head, limbs.
BOX_HALF_WIDTH = {"trunk": 0.09, "head": 0.08}
LIMB_HALF_WIDTH = 0.035

_FLOAT, _USHORT = 5126, 5123
_ARRAY, _ELEMENTS = 34962, 34963


def _local_rotations(q: Array) -> Array:
    """Each bone's rotation relative to its parent's (the root's global), (T, 14, 4)."""
    parents = np.maximum(np.asarray(PARENTS), 0)
    local = quat_mul(quat_conj(q[:, parents]), q)
    local[:, 0] = q[:, 0]
    return quat_normalize(local)


def _boxes(skeleton: Skeleton) -> tuple[Array, NDArray[np.uint16], NDArray[np.uint16]]:
    """The bind-pose mesh: per bone a box from its proximal joint along its rest direction
    (8 corners, 12 triangles), positions (14·8, 3) m, the joint of each vertex, indices."""
    rest = forward_kinematics(np.tile([1.0, 0.0, 0.0, 0.0], (len(BONES), 1)), skeleton)
    verts, joints, tris = [], [], []
    corner = np.array([[i, j, k] for i in (0, 1) for j in (-1, 1) for k in (-1, 1)], dtype=np.float64)
    # two triangles a side, outward: the ends (x = 0, x = 1), then y = -1, y = 1, z = -1, z = 1
    faces = np.array(
        [[0, 2, 3], [0, 3, 1], [4, 5, 7], [4, 7, 6], [0, 1, 5], [0, 5, 4],
         [2, 6, 7], [2, 7, 3], [0, 4, 6], [0, 6, 2], [1, 3, 7], [1, 7, 5]]
    )  # fmt: skip
    for b, bone in enumerate(BONES):
        d = REST_DIRECTIONS[b]
        u = np.cross(d, [0.0, 1.0, 0.0] if abs(d[1]) < 0.9 else [1.0, 0.0, 0.0])
        u /= np.linalg.norm(u)
        v = np.cross(d, u)
        w = BOX_HALF_WIDTH.get(bone, LIMB_HALF_WIDTH)
        start, length = rest[b, 0], skeleton.lengths[b]
        verts.append(start + corner[:, :1] * length * d + corner[:, 1:2] * w * u + corner[:, 2:] * w * v)
        joints.append(np.full(8, b))
        tris.append(faces[:, ::-1] + 8 * b)  # counter-clockwise seen from outside, as glTF's front faces
    return (
        np.concatenate(verts),
        np.concatenate(joints).astype(np.uint16),
        np.concatenate(tris).astype(np.uint16),
    )


class _Buffer:
    """The file's one binary buffer and its views and accessors, added an array at a time."""

    def __init__(self, g) -> None:
        self.g, self.blob, self.views, self.accessors = g, bytearray(), [], []

    def add(
        self, data: NDArray, kind: str, component: int, target: int | None = None, bounds: bool = False
    ) -> int:
        """Append ``data`` (count, ...) as an accessor of ``kind``; its index."""
        raw = np.ascontiguousarray(data).tobytes()
        self.views.append(
            self.g.BufferView(buffer=0, byteOffset=len(self.blob), byteLength=len(raw), target=target)
        )
        self.blob.extend(raw + b"\0" * (-len(raw) % 4))  # every view 4-byte aligned
        flat = data.reshape(data.shape[0], -1)
        self.accessors.append(
            self.g.Accessor(
                bufferView=len(self.views) - 1,
                componentType=component,
                count=data.shape[0],
                type=kind,
                min=flat.min(axis=0).tolist() if bounds else None,
                max=flat.max(axis=0).tolist() if bounds else None,
            )
        )
        return len(self.accessors) - 1


def _mesh(g, buf: _Buffer, skeleton: Skeleton) -> tuple[object, object]:
    """The skinned body (one box per bone, each bound wholly to its bone's node) and its
    skin, whose inverse bind matrices undo each joint's rest position."""
    n = len(BONES)
    positions, joint_of, indices = _boxes(skeleton)
    weights = np.zeros((positions.shape[0], 4), dtype=np.float32)
    weights[:, 0] = 1.0
    joints4 = np.zeros((positions.shape[0], 4), dtype=np.uint16)
    joints4[:, 0] = joint_of
    attributes = g.Attributes(
        POSITION=buf.add(positions.astype(np.float32), "VEC3", _FLOAT, _ARRAY, bounds=True),
        JOINTS_0=buf.add(joints4, "VEC4", _USHORT, _ARRAY),
        WEIGHTS_0=buf.add(weights, "VEC4", _FLOAT, _ARRAY),
    )
    mesh = g.Mesh(
        name="body",
        primitives=[
            g.Primitive(
                attributes=attributes, indices=buf.add(indices.reshape(-1), "SCALAR", _USHORT, _ELEMENTS)
            )
        ],
    )
    rest = forward_kinematics(np.tile([1.0, 0.0, 0.0, 0.0], (n, 1)), skeleton)[:, 0]
    ibm = np.tile(np.eye(4, dtype=np.float32), (n, 1, 1))
    ibm[:, 3, :3] = -rest  # column-major: the inverse bind is a translation to the joint
    skin = g.Skin(
        name="mocapdb",
        joints=list(range(n)),
        skeleton=0,
        inverseBindMatrices=buf.add(ibm.reshape(n, 16), "MAT4", _FLOAT),
    )
    return mesh, skin


def glb_bytes(t: Array, rotations: Array, root: Array, skeleton: Skeleton) -> bytes:
    """The ``.glb`` file of frames at times ``t`` (T,) s: global bone rotations (T, 14, 4)
    (w, x, y, z; swim frame) and the root's position (T, 3) m."""
    import pygltflib as g

    n = len(BONES)
    xyzw = _local_rotations(np.asarray(rotations, dtype=np.float64))[..., [1, 2, 3, 0]].astype(np.float32)
    root = np.asarray(root, dtype=np.float64)
    buf = _Buffer(g)
    mesh, skin = _mesh(g, buf, skeleton)
    time_acc = buf.add(np.asarray(t, dtype=np.float32), "SCALAR", _FLOAT, bounds=True)
    outputs = [buf.add(xyzw[:, b], "VEC4", _FLOAT) for b in range(n)] + [
        buf.add(root.astype(np.float32), "VEC3", _FLOAT)
    ]
    targets = [(b, "rotation") for b in range(n)] + [(0, "translation")]
    children = {b: [c for c in range(n) if PARENTS[c] == b] for b in range(n)}
    nodes = [
        g.Node(
            name=bone,
            translation=(root[0] if b == 0 else skeleton.offsets[b]).astype(float).tolist(),
            rotation=xyzw[0, b].astype(float).tolist(),
            children=children[b] or None,
        )
        for b, bone in enumerate(BONES)
    ]
    animation = g.Animation(
        name="swim",
        samplers=[g.AnimationSampler(input=time_acc, output=o, interpolation="LINEAR") for o in outputs],
        channels=[
            g.AnimationChannel(sampler=i, target=g.AnimationChannelTarget(node=node, path=path))
            for i, (node, path) in enumerate(targets)
        ],
    )
    doc = g.GLTF2(
        asset=g.Asset(generator="mocapdb", version="2.0"),
        scene=0,
        scenes=[g.Scene(nodes=[0, n])],
        nodes=[*nodes, g.Node(name="body", mesh=0, skin=0)],
        meshes=[mesh],
        skins=[skin],
        animations=[animation],
        accessors=buf.accessors,
        bufferViews=buf.views,
        buffers=[g.Buffer(byteLength=len(buf.blob))],
    )
    doc.set_binary_blob(bytes(buf.blob))
    return b"".join(doc.save_to_bytes())


def write_glb(motion: Motion, path: str | Path) -> Path:
    """Write ``motion`` as a ``.glb`` file, atomically."""
    out = GlbStream(path, motion.skeleton)
    out.write(motion.t, motion.rotations, motion.root)
    return out.close()


class GlbStream:
    """A ``.glb`` file written as its frames come (:meth:`write`, in order) and put in
    place by :meth:`close`. A glTF file's animation is one binary buffer, so the frames
    are kept until then, as float32 (about 90 MB an hour at 100 frames a second: for
    whole sessions BVH, streamed, holds a window)."""

    def __init__(self, path: str | Path, skeleton: Skeleton) -> None:
        self.out, self.skeleton = AtomicFile(path), skeleton
        self.blocks: list[tuple[NDArray, NDArray, NDArray]] = []
        self.written = 0

    def write(self, t: Array, rotations: Array, root: Array) -> None:
        """Append frames: times (F,) s, global rotations (F, 14, 4), root (F, 3) m."""
        self.blocks.append(
            (np.asarray(t, np.float64), np.asarray(rotations, np.float32), np.asarray(root, np.float32))
        )
        self.written += len(t)

    def close(self) -> Path:
        """Write the file and put it in place."""
        try:
            t, q, root = (np.concatenate(x) for x in zip(*self.blocks, strict=True))
            data = glb_bytes(t, q.astype(np.float64), root.astype(np.float64), self.skeleton)
            with open(self.out.tmp, "wb") as f:
                f.write(data)
        except BaseException as exc:
            raise self.out.failed(exc) from None
        return self.out.commit()

    def abort(self) -> None:
        """Drop the file."""
        self.out.abort()
