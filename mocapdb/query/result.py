"""A reconstructed swim and its outputs: BVH, and the Parquet reconstruction contract."""

from __future__ import annotations

import json
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from ..core.arrow import from_numpy, strings
from ..core.atomic import AtomicFile
from ..core.errors import InputError
from ..core.params import Param
from ..core.rotations import quat_normalize
from ..core.skeleton import BONES, Motion, RigProfile, Skeleton, forward_kinematics
from ..io.bvh_writer import write_bvh
from ..io.gltf import write_glb
from ..io.mot import write_mot
from ..io.motion import named_profile
from ..io.retarget import rig_layout, write_rig_bvh
from ..io.trc import write_trc
from .pipeline import Estimate, Piece, join_pieces

__all__ = ["DISTANCE_PER_STROKE", "Reconstruction", "bvh_rig", "read_confidence"]


@dataclass(frozen=True, eq=False)
class Reconstruction(Estimate):
    """A reconstructed swim (:class:`~mocapdb.query.pipeline.Estimate`: global rotations in
    the swim frame, provenance, report) and its files: BVH, Parquet, pandas."""

    @cached_property
    def motion(self) -> Motion:
        """The reconstruction as a :class:`~mocapdb.core.skeleton.Motion` (root fixed)."""
        return self._motion()

    def _motion(self) -> Motion:
        """:attr:`motion`, made again unless it is kept already (writing a file does not
        keep a normalised copy of every rotation beside the reconstruction)."""
        if "motion" in self.__dict__:
            return self.__dict__["motion"]
        return Motion(
            self.t,
            self.rotations,
            self.skeleton,
            np.zeros((self.t.size, 3)),
            frame_rate(self.t),
            "reconstruction",
        )

    def to_bvh(
        self, path: str | Path, rig: str | RigProfile | None = None, distance_per_stroke: float | None = None
    ) -> Path:
        """Write BVH: on the canonical skeleton (``rig`` None or ``"mocapdb"``), or on a rig
        profile's joint names and standing rest pose (``"cmu-mb"``, ``"mixamo"``, a
        profile or its ``.toml`` file; see :mod:`mocapdb.io.retarget`). With
        ``distance_per_stroke`` (m) the root travels forward at that distance times the
        report's stroke rate (strokes per minute / 60)."""
        profile = bvh_rig(rig)
        speed = 0.0
        if DISTANCE_PER_STROKE.check(distance_per_stroke) is not None:
            rate = self.report.get("stroke_rate_spm")
            if not rate:
                raise InputError("no stroke rate was measured: cannot travel by the distance per stroke")
            speed = float(distance_per_stroke) * rate / 60.0
        if profile is None:
            if not speed:
                return write_bvh(self._motion(), path)
            root = np.outer(self.t - self.t[0], [speed, 0.0, 0.0])  # normalised once, as the rest
            return write_bvh(
                Motion(self.t, self.rotations, self.skeleton, root, frame_rate(self.t), "reconstruction"),
                path,
            )
        return write_rig_bvh(self._motion(), path, profile, speed=speed)

    def to_glb(self, path: str | Path) -> Path:
        """Write glTF 2.0 binary (:mod:`mocapdb.io.gltf`): a skinned body on the canonical
        skeleton with the animation, metres, +Y up; it opens in Blender and three.js."""
        return write_glb(self._motion(), path)

    def to_trc(self, path: str | Path) -> Path:
        """Write OpenSim markers (:mod:`mocapdb.io.trc`): a virtual marker at each joint, m,
        the swim frame (OpenSim's ground frame: +Y up), for OpenSim's inverse kinematics."""
        return write_trc(self._motion(), path)

    def to_mot(self, path: str | Path) -> Path:
        """Write joint angles (:mod:`mocapdb.io.mot`: elbows, knees, shoulders, hips, wrists,
        ankles, neck, body roll, trunk pitch; degrees) as an OpenSim ``.mot`` file."""
        return write_mot(self._motion(), path)

    def __repr__(self) -> str:
        r = self.report
        seconds = float(self.t[-1] - self.t[0]) if self.t.size else 0.0
        return (
            f"Reconstruction({self.t.size} frames, {seconds:.1f} s, {len(BONES)} bones, "
            f"method {r.get('methods', {}).get('method')!r}, cycle rate {r.get('cycle_rate_cpm')} /min, "
            f"library {r.get('library')!r} v{r.get('library_version')})"
        )

    def to_pandas(self):
        """The reconstruction contract (see :meth:`to_parquet`) as a pandas DataFrame."""
        return self._table().to_pandas()

    def to_parquet(self, path: str | Path) -> Path:
        """Write the reconstruction contract: ``t``, per bone ``qw..qz`` and joint
        positions ``p0x..p1z`` (m, root at the origin), per part ``segment_id``,
        ``distance`` and ``confidence`` (one row group per :data:`WRITE_BLOCK` frames,
        each built as it is written), the report in the file's ``mocapdb`` metadata."""
        out = ParquetStream(path, self.skeleton, self.segment_ids)
        try:
            out.write(self)
        except BaseException:
            out.abort()
            raise
        return out.close(self.report)

    def _table(self, frames: slice = slice(None)) -> pa.Table:
        """The contract's columns for ``frames``."""
        return contract_table(self, self.skeleton, self.segment_ids, frames)


def frame_rate(t: np.ndarray) -> float:
    """Frames a second of output frames at times ``t`` (s)."""
    return 1.0 / float(np.median(np.diff(t))) if t.size > 1 else 1.0


def contract_table(
    frames_of, skeleton: Skeleton, segment_ids: dict[str, list[str]], frames: slice
) -> pa.Table:
    """The reconstruction contract's columns (:meth:`Reconstruction.to_parquet`) for
    ``frames`` of ``frames_of`` (a :class:`~.pipeline.Piece` or an estimate: ``t``,
    ``rotations``, per part ``owner``, ``distance``, ``confidence``)."""
    q = frames_of.rotations[frames]
    cols: dict[str, pa.Array] = {"t": from_numpy(frames_of.t[frames], pa.float64())}
    pos = forward_kinematics(quat_normalize(q), skeleton)  # as :attr:`Reconstruction.motion` has them
    for b, bone in enumerate(BONES):
        for k, c in enumerate("wxyz"):
            cols[f"{bone}.q{c}"] = from_numpy(q[:, b, k], pa.float64())
        for j, end in enumerate(("p0", "p1")):
            for k, c in enumerate("xyz"):
                cols[f"{bone}.{end}{c}"] = from_numpy(pos[:, b, j, k], pa.float64())
    for part, owner in frames_of.owner.items():
        ids = strings(segment_ids.get(part, []))
        owner = owner[frames]
        unowned = (owner < 0) | (owner >= len(ids))  # frames no segment drove: null
        at = from_numpy(np.where(unowned, 0, owner), pa.int64(), null=unowned)
        cols[f"{part}.segment_id"] = ids.take(at)
        cols[f"{part}.distance"] = from_numpy(frames_of.distance[part][frames], pa.float64())
        if part in frames_of.confidence:
            cols[f"{part}.confidence"] = from_numpy(frames_of.confidence[part][frames], pa.float64())
    return pa.table(cols)


class ParquetStream:
    """The reconstruction contract (:meth:`Reconstruction.to_parquet`) written as frames
    come (:meth:`write` a piece or estimate at a time, :data:`WRITE_BLOCK` frames a row
    group) and put in place with the report by :meth:`close` (never half a file)."""

    def __init__(self, path: str | Path, skeleton: Skeleton, segment_ids: dict[str, list[str]]) -> None:
        self.skeleton, self.segment_ids = skeleton, segment_ids
        self.out = AtomicFile(path)
        self.writer: pq.ParquetWriter | None = None
        self._pending: list = []
        self._count = 0

    def write(self, frames_of) -> None:
        """Append the frames of a :class:`~.pipeline.Piece` (or an estimate); row groups
        are :data:`WRITE_BLOCK` frames counted from the file's first (as
        :meth:`Reconstruction.to_parquet` writes them)."""
        if not isinstance(frames_of, Piece):  # an estimate: its frames as a piece (views)
            f = frames_of
            frames_of = Piece(f.t, f.rotations, f.owner, f.distance, f.confidence)
        self._pending.append(frames_of)
        self._count += frames_of.t.size
        if self._count >= WRITE_BLOCK:
            self._flush(final=False)

    def _flush(self, final: bool) -> None:
        try:
            frames_of = self._pending[0] if len(self._pending) == 1 else join_pieces(self._pending)
            n = frames_of.t.size
            cut = n if final else n // WRITE_BLOCK * WRITE_BLOCK
            for a in range(0, max(cut, 1 if final else 0), WRITE_BLOCK):
                f = slice(a, min(a + WRITE_BLOCK, cut))
                block = contract_table(frames_of, self.skeleton, self.segment_ids, f)
                if self.writer is None:
                    # dictionary-encoded: the segment ids only (no two floats repeat)
                    ids = [c for c in block.column_names if c.endswith(".segment_id")]
                    self.writer = pq.ParquetWriter(self.out.tmp, block.schema, use_dictionary=ids)
                self.writer.write_table(block)
        except BaseException as exc:
            self.abort()
            raise self.out.failed(exc) from None
        self._pending = [frames_of[cut:]] if cut < n else []
        self._count = n - cut

    def close(self, report: dict) -> Path:
        """Finish the file with ``report`` in its ``mocapdb`` metadata and put it in place."""
        try:
            if self._pending or self.writer is None:
                self._flush(final=True)
            self.writer.add_key_value_metadata({"mocapdb": json.dumps(report)})
            self.writer.close()
        except BaseException as exc:
            raise self.out.failed(exc) from None
        return self.out.commit()

    def abort(self) -> None:
        """Drop the file."""
        if self.writer is not None:
            try:
                self.writer.close()
            except (OSError, pa.ArrowException):
                pass
        self.out.abort()


#: How far the root of a written BVH travels each stroke, m (None: it stays put).
DISTANCE_PER_STROKE = Param(
    "distance_per_stroke",
    None,
    "move the root forward by M metres a stroke at the measured stroke rate (default: a fixed root)",
    low=0.05,
    high=5,
    type=float,
    optional=True,
)


def bvh_rig(rig: str | RigProfile | None) -> RigProfile | None:
    """The rig profile a reconstruction's BVH is written on (None or ``"mocapdb"``: the
    canonical skeleton, returned as None), its joint layout checked (so a command can
    refuse it before any work)."""
    if rig is None or rig == "mocapdb":
        return None
    profile = rig if isinstance(rig, RigProfile) else named_profile(str(rig))
    rig_layout(profile)
    return profile


#: Frames built and written at a time (one Parquet row group each).
WRITE_BLOCK = 8192


def read_confidence(path: str | Path) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    """The per-frame match confidence of a reconstruction Parquet (:meth:`Reconstruction.to_parquet`):
    its times (s) and, per part that has the column, ``<part>.confidence`` (NaN where no
    match drove the frame or the library could not say)."""
    where = Path(path)
    if not where.exists():
        raise InputError("no such file", path)
    if not where.is_file():  # a FIFO or a device would be read for ever
        raise InputError("not a regular file", path)
    try:
        schema = pq.read_schema(path)
        parts = [c.removesuffix(".confidence") for c in schema.names if c.endswith(".confidence")]
        if "t" not in schema.names or not parts:
            raise InputError("is not a mocapdb reconstruction (no t and <part>.confidence columns)", path)
        columns = ["t", *(f"{p}.confidence" for p in parts)]
        wrong = [c for c in columns if not pa.types.is_floating(schema.field(c).type)]
        if wrong:
            raise InputError(f"column {wrong[0]} is {schema.field(wrong[0]).type}, not a number", path)
        table = pq.read_table(path, columns=columns)
    except (OSError, pa.ArrowException) as exc:
        raise InputError(f"cannot be read as Parquet ({type(exc).__name__})", path) from None
    t = table.column("t").to_numpy(zero_copy_only=False).astype(np.float64)
    if t.size == 0 or not np.isfinite(t).all() or (np.diff(t) <= 0).any():
        raise InputError("its t column is not increasing finite seconds", path)
    conf = {
        p: table.column(f"{p}.confidence").to_numpy(zero_copy_only=False).astype(np.float64) for p in parts
    }
    for p, c in conf.items():
        if ((c < 0) | (c > 1)).any():  # NaN (unknown) is allowed
            raise InputError(f"{p}.confidence holds values outside 0–1: not a match confidence", path)
    return t, conf
