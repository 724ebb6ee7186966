"""The reconstruction pipeline: a recording, its segments and their matches → trunk and
head → limbs → one swim (seed §III.D; the equations are in :mod:`.reconstruct` and
:mod:`.tilt`, the limbs in :mod:`.limbs`).

1. calibration (neutral pose, gyro bias) and the gyro turned into each bone's frame;
2. trunk and head tilt from the waist and head sensors (:data:`~mocapdb.core.body.TILT_SENSORS`);
3. every part rebuilt by its kind's reconstructor (:data:`~.limbs.RECONSTRUCTORS`) from
   its segments and matches (cut and matched by the query layer,
   :meth:`~mocapdb.query.Library.reconstruct`);
4. bones assembled, resampled to the output rate, and reported (:mod:`.report`).

Everything here takes arrays: the library's side comes in as
:class:`~.match.GroundArrays`, read before by the query layer.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field, replace

import numpy as np

from ..core.body import PARTS, TILT_SENSORS
from ..core.rotations import quat_apply, quat_conj, quat_exp, quat_mul, quat_slerp
from ..core.skeleton import BONE_INDEX, BONES, UP, Skeleton
from ..io.calibration import Calibration, calibrate
from ..io.recording import Recording
from ..signals.parts import PartSegments
from . import reconstruct as R
from . import tilt as T
from .limbs import RECONSTRUCTORS, BoneGyro, PartInput
from .match import GroundArrays, Match
from .options import ReconstructOptions
from .report import build_report

__all__ = ["Estimate", "reconstruct"]

Array = np.ndarray


@dataclass(frozen=True, eq=False)
class Estimate:
    """A reconstructed swim: global rotations in the swim frame, provenance, report.

    ``t`` (T,) s; ``rotations`` (T, 14, 4) w-first, swim frame; ``owner[part]`` is, per
    frame, the index of the recording segment that drove the part (−1 where none),
    ``distance[part]`` its match distance, ``confidence[part]`` that match's confidence
    (:attr:`~mocapdb.query.Match.confidence`), ``segment_ids[part]`` the matched library
    segment of each recording segment. (:class:`~mocapdb.query.Reconstruction` adds
    its files.)
    """

    t: np.ndarray
    rotations: np.ndarray
    skeleton: Skeleton
    owner: dict[str, np.ndarray]
    distance: dict[str, np.ndarray]
    segment_ids: dict[str, list[str]]
    report: dict
    confidence: dict[str, np.ndarray] = field(default_factory=dict)


# ------------------------------------------------------------------ trunk and head


#: Window (s) over which the trunk's and head's gyro yaw is centred (``trunk_yaw="gyro"``):
#: longer than a stroke cycle, so the swing within strokes stays and the drift goes.
YAW_WINDOW = 4.0


def _tilt(
    rec: Recording, gyro: BoneGyro, cal: Calibration, sensor: str, method: str, yaw: str = "zero"
) -> tuple[Array, Array]:
    """Tilt rotation (N, 4) and roll (N,) rad of ``sensor``'s bone by eqs (1)–(2), the
    full-range solver, or the fusion filter; with ``yaw="gyro"`` (fusion only) the swing
    about the vertical from the filter too."""
    i = rec.sensors.index(sensor)
    m = rec.mount(sensor)  # accelerometer and neutral reading in the bone frame
    acc = quat_apply(quat_conj(m), rec.acc[:, i])
    g = quat_apply(quat_conj(m), np.asarray(cal.g[sensor]))
    if method == "paper":
        gamma, beta = T.roll_pitch_paper(acc, g)
    elif method == "tilt":
        gamma, beta = T.roll_pitch_full(acc, g)
    elif yaw == "gyro":
        gamma, beta, psi = T.tilt_fusion(acc, gyro(sensor), rec.rate, g, yaw_window=YAW_WINDOW)
        return quat_mul(quat_exp(psi[:, None] * UP), T.roll_pitch_rotation(gamma, beta)), gamma
    else:
        gamma, beta = T.tilt_fusion(acc, gyro(sensor), rec.rate, g)
    return T.roll_pitch_rotation(gamma, beta), gamma


def _trunk_head(
    rec: Recording, gyro: BoneGyro, cal: Calibration, method: str, warnings: list[str], yaw: str = "zero"
) -> tuple[Array, Array, Array]:
    """Trunk (N, 4), head (N, 4) and the trunk's roll (N,) rad; a missing sensor is
    replaced (trunk prone, head with the trunk) with a warning."""
    n = rec.n_samples
    waist, head_sensor = TILT_SENSORS["trunk"], TILT_SENSORS["head"]
    if waist in rec.sensors:
        trunk, roll = _tilt(rec, gyro, cal, waist, method, yaw)
    else:
        warnings.append(f"no {waist} sensor: trunk held prone (identity)")
        trunk, roll = np.tile([1.0, 0, 0, 0], (n, 1)), np.zeros(n)
    if head_sensor in rec.sensors:
        head = _tilt(rec, gyro, cal, head_sensor, method, yaw)[0]
    else:
        warnings.append(f"no {head_sensor} sensor: head follows the trunk")
        head = trunk
    return trunk, head, roll


# -------------------------------------------------------------------------- the run


def reconstruct(
    rec: Recording,
    opts: ReconstructOptions,
    cuts: dict[str, PartSegments],
    matches: dict[str, list[list[Match]]],
    ground: GroundArrays,
    library: tuple[str, int],
    timings: dict[str, float] | None = None,
) -> Estimate:
    """The whole body from ``rec``, its parts' segments ``cuts`` and their ``matches`` in
    the library (``library``: its path and version, for the report), whose arrays
    ``ground`` holds (see the module doc). ``timings`` (s by stage) go into the report."""
    timings = dict(timings or {})
    t = time.perf_counter()
    # input repairs, less the saturation notes (the arms report their own)
    warnings: list[str] = [w for w in rec.meta.get("repairs", []) if "saturated" not in w]
    cal = calibrate(rec)
    warnings += [n for n in cal.notes if n.startswith("no still")]
    gyro = BoneGyro(rec, cal)
    trunk, head, roll = _trunk_head(rec, gyro, cal, opts.trunk, warnings, opts.trunk_yaw)
    # the output's rotations: the head's on the output frames now (the trunk is read at the
    # recording's samples by the limbs), each body part's as it is done
    grid = _output_grid(rec, opts.fps)
    q = np.empty((rec.n_samples if grid is None else grid[0].size, len(BONES), 4))
    _resample_into(q[:, BONE_INDEX["head"]], head, grid)
    del head
    timings["trunk"] = time.perf_counter() - t
    t = time.perf_counter()
    # the parts are wanted only at the samples the output frames fall between
    at = None if grid is None else np.unique(np.concatenate(grid[1:3]))
    part_grid = None if grid is None else (grid[0], *(np.searchsorted(at, x) for x in grid[1:3]), grid[3])
    parts: dict[str, R.PartResult] = {}
    for name, part in PARTS.items():
        cut = cuts.get(name)
        if cut is None or not cut.segments:
            still = "no kick" if part.kind == "leg" else f"no {name} cycles"  # e.g. still legs
            why = f"no {part.sensor} sensor" if cut is None else f"{still} in the {part.sensor} signal"
            warnings.append(f"{name}: {why}; neutral pose relative to the trunk")
            n = rec.n_samples if at is None else at.size
            res = R.PartResult(
                R.neutral_part(trunk if at is None else trunk[at], part.bones),
                np.full(n, -1),
                np.full(n, np.nan),
                f"neutral ({why})",
            )
        else:
            res = RECONSTRUCTORS[part.kind](
                PartInput(ground, rec, gyro, trunk, opts, part, cut, matches[name], at)
            )
            warnings += res.notes
        # at the output rate at once, into the output: no part keeps rotations of its own
        bones = slice(part.bone_indices[0], part.bone_indices[-1] + 1)  # a part's bones are consecutive
        _resample_into(q[:, bones], res.rotations, part_grid)
        parts[name] = replace(res, rotations=q[:, bones])
        del res  # the part's rotations at the recording's samples go before the next part's come
    timings["reconstruct"] = time.perf_counter() - t
    t = time.perf_counter()
    _resample_into(q[:, BONE_INDEX["trunk"]], trunk, grid)
    out_t, owner, dist = _resample(rec, parts, grid, part_grid)
    confidence = {p: _per_sample_confidence(o, matches.get(p, [])) for p, o in owner.items()}
    timings["resample"] = time.perf_counter() - t
    report = build_report(library, rec, opts, cuts, matches, parts, roll, cal, warnings, timings)
    return Estimate(
        out_t,
        q,
        Skeleton.from_height(opts.height),
        owner,
        dist,
        {p: r.segment_ids for p, r in parts.items()},
        report,
        confidence,
    )


def _per_sample_confidence(owner: Array, matches: list[list[Match]]) -> Array:
    """Per sample, the confidence of the best match of the segment that drove it (NaN where
    none did)."""
    per_segment = np.array([row[0].confidence if row else np.nan for row in matches] + [np.nan])
    return per_segment[np.where(owner >= 0, owner, len(per_segment) - 1)]


#: Where output frames fall among the recording's samples: (times, lower sample, upper
#: sample, fraction between them); None when the output is at the recording's rate.
OutputGrid = tuple[Array, np.ndarray, np.ndarray, Array]


def _output_grid(rec: Recording, fps: float | None) -> OutputGrid | None:
    """The output frames at ``fps`` (None, or the recording's rate: its own samples)."""
    if fps is None or abs(fps - rec.rate) <= 1e-6:
        return None
    out_t = np.arange(rec.t[0], rec.t[-1] + 1e-9, 1.0 / fps)
    pos = (out_t - rec.t[0]) * rec.rate
    lo = np.clip(np.floor(pos).astype(np.int64), 0, rec.n_samples - 1)
    hi = np.minimum(lo + 1, rec.n_samples - 1)
    return out_t, lo, hi, pos - lo


def _resample_into(out: Array, rotations: Array, grid: OutputGrid | None) -> None:
    """Rotations (N, ..., 4) at the recording's samples slerped onto ``grid``'s frames,
    written into ``out`` (frames, ..., 4) a block of frames at a time (no output-long
    temporaries)."""
    if grid is None:
        out[:] = rotations
        return
    _, lo, hi, frac = grid
    frac = frac.reshape(-1, *([1] * (rotations.ndim - 2)))
    for a in range(0, lo.size, RESAMPLE_BLOCK):
        f = slice(a, a + RESAMPLE_BLOCK)
        out[f] = quat_slerp(rotations[lo[f]], rotations[hi[f]], frac[f])


#: Output frames slerped at a time.
RESAMPLE_BLOCK = 8192


def _resample(
    rec: Recording, parts: dict[str, R.PartResult], grid: OutputGrid | None, part_grid: OutputGrid | None
) -> tuple[Array, dict[str, Array], dict[str, Array]]:
    """Times and per-part owner and distance on ``grid`` (None: the recording's samples);
    the parts' owner and distance are at the samples ``part_grid`` counts among."""
    owner = {p: r.owner for p, r in parts.items()}
    dist = {p: r.distance for p, r in parts.items()}
    if grid is None or part_grid is None:
        return rec.t, owner, dist
    lo = part_grid[1]
    return grid[0], {p: o[lo] for p, o in owner.items()}, {p: d[lo] for p, d in dist.items()}
