"""Trunk and head tilt from the waist and head sensors (seed §III.D, eqs (1)–(2)).

* :func:`roll_pitch_paper` — eqs (1)–(2), roll γ and pitch β of the trunk (or head) from
  the accelerometer ``a`` and the neutral-pose reading ``g``; the rotation is
  ``Rz(β) · Rx(γ)`` (yaw 0), which eqs (1)–(2) invert exactly when ``g = (0, G, 0)``.
* :func:`roll_pitch_full` solves the same tilt over the full range (a supine backstroker
  rolls past ±90°).
* :func:`tilt_fusion` fuses gyro and accelerometer (a complementary, Mahony-style filter
  whose accelerometer gain falls when ``|a|`` is far from ``G``);
* trunk yaw, beyond the seed's zero: :func:`swing_yaw`, the filter's swing about the
  vertical within strokes.

Rotations are global bone rotations in the swim frame (:mod:`mocapdb.core.rotations`).
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from ..core.filters import moving_average
from ..core.rotations import quat_apply, quat_between, quat_conj, quat_exp, quat_mul, quat_normalize, vec_norm
from ..core.skeleton import FORWARD, GRAVITY, LATERAL, UP
from .reconstruct import CHUNK, integrate_exact

__all__ = ["roll_pitch_full", "roll_pitch_paper", "roll_pitch_rotation", "swing_yaw", "tilt_fusion"]

Array = NDArray[np.float64]


def roll_pitch_paper(acc: Array, g: Array) -> tuple[Array, Array]:
    """Eqs (1)–(2): roll γ and pitch β (rad) from accelerometer samples (N, 3) and the
    neutral-pose reading ``g`` (3,), both m/s² in the sensor frame.

    γ = asin(g_z / √(a_y² + a_z²)) − atan(a_z / a_y),  β = asin(a_x / √(g_x² + g_y²)) −
    atan(g_x / g_y). Arguments of asin are clipped to [−1, 1]; the range is the paper's
    (|γ|, |β| < 90°).
    """
    a = np.asarray(acc, dtype=np.float64)
    gx, gy, gz = (float(v) for v in g)
    ax, ay, az = a[:, 0], a[:, 1], a[:, 2]
    with np.errstate(divide="ignore", invalid="ignore"):
        gamma = np.arcsin(np.clip(gz / np.sqrt(ay**2 + az**2), -1, 1)) - np.arctan(az / ay)
        beta = np.arcsin(np.clip(ax / math.sqrt(gx**2 + gy**2), -1, 1)) - math.atan(gx / gy)
    return np.nan_to_num(gamma), np.nan_to_num(beta)


def _mount_fix(g: Array) -> Array:
    """Rotation (4,) taking the neutral reading's direction onto +Y (mounting tilt)."""
    return quat_between(np.asarray(g, dtype=np.float64), UP)


def roll_pitch_full(acc: Array, g: Array) -> tuple[Array, Array]:
    """Roll γ ∈ (−π, π] and pitch β ∈ [−π/2, π/2] (rad) of ``Rz(β)·Rx(γ)`` whose gravity
    reading matches ``acc`` (N, 3), after the mounting tilt that ``g`` shows."""
    a = quat_apply(_mount_fix(g), np.asarray(acc, dtype=np.float64))
    gamma = np.arctan2(-a[:, 2], a[:, 1])
    beta = np.arctan2(a[:, 0], np.hypot(a[:, 1], a[:, 2]))
    return gamma, beta


def roll_pitch_rotation(gamma: Array, beta: Array) -> Array:
    """Quaternions (N, 4) of ``Rz(β) · Rx(γ)``: pitch about the lateral axis, roll about
    the long axis, yaw 0."""
    return quat_mul(
        quat_exp(np.asarray(beta)[:, None] * LATERAL), quat_exp(np.asarray(gamma)[:, None] * FORWARD)
    )


#: Seconds the filter runs backwards from, to settle on the first sample's tilt.
START_SECONDS = 10.0


def tilt_fusion(
    acc: Array,
    gyro: Array,
    rate: float,
    g: Array,
    gain: float = 2.0,
    correct_hz: float = 50.0,
    yaw_window: float | None = None,
    settle: float = START_SECONDS,
) -> tuple[Array, ...]:
    """Roll and pitch (rad) from a complementary filter: the gyro integrated, pulled
    towards the accelerometer's gravity direction with a gain (1/s) that falls when
    ``|a|`` departs from ``G`` (swimming's own accelerations). Yaw is dropped, or with
    ``yaw_window`` (s) returned third as the filter's swing about the vertical
    (:func:`swing_yaw`).

    A recording is whole before it is reconstructed, so the filter does not start cold:
    it is first run backwards in time over the first ``settle`` seconds, and its estimate
    at the first sample starts the forward run (0: start from the first sample's
    accelerometer, the online filter's way, which a take that begins mid-stroke throws
    off for a second or more).

    The gyro is integrated exactly at the sample rate; the accelerometer correction is
    applied ``correct_hz`` times a second (a gain of a few 1/s needs no more), so the
    sequential loop runs over blocks, not samples.
    """
    fix = _mount_fix(g)
    acc = np.asarray(acc, dtype=np.float64)
    gyro = np.asarray(gyro, dtype=np.float64)
    n = acc.shape[0]
    q0 = _settled_start(acc, gyro, rate, fix, gain, correct_hz, settle) if settle > 0 else None
    products, starts, counts, q_start, block = _fusion_pass(acc, gyro, rate, fix, gain, correct_hz, q0)
    # every sample: its block's start estimate, then the gyro on from there (in chunks)
    gamma, beta = np.empty(n), np.empty(n)
    out = np.empty((n, 4)) if yaw_window is not None else None
    for rows, blocks in _chunks(n, block):
        owner = np.repeat(blocks, counts[blocks])
        q = quat_mul(q_start[owner], quat_mul(quat_conj(products[starts[owner]]), products[rows]))
        gamma[rows], beta[rows] = roll_pitch_full(quat_apply(quat_conj(q), UP), UP)
        if out is not None:
            out[rows] = q
    if out is None:
        return gamma, beta
    return gamma, beta, swing_yaw(out, rate, yaw_window)


def _fusion_pass(
    acc: Array, gyro: Array, rate: float, fix: Array, gain: float, correct_hz: float, q0: Array | None
) -> tuple[Array, NDArray[np.int64], NDArray[np.int64], Array, int]:
    """One run of the filter over the samples, from ``q0`` at the first (None: the first
    sample's accelerometer tilt): the gyro's running products, the correction blocks'
    first samples and sizes, the estimate at each block's first sample, the block size."""
    n = acc.shape[0]
    block = correction_block(rate, correct_hz)
    products = integrate_exact(quat_apply(fix, gyro), rate)  # the gyro alone
    starts = np.arange(0, n, block)
    counts = np.diff(np.append(starts, n))
    table = _block_table(acc, products, starts, counts, block, fix, rate, gain)
    if q0 is None:
        gam0, bet0 = roll_pitch_full(quat_apply(fix, acc[:1]), UP * GRAVITY)
        q0 = roll_pitch_rotation(gam0, bet0)[0]
    return products, starts, counts, _corrected_starts(table, q0), block


def _settled_start(
    acc: Array, gyro: Array, rate: float, fix: Array, gain: float, correct_hz: float, seconds: float
) -> Array:
    """The filter's estimate (4,) at the first sample, from a run backwards in time over
    the first ``seconds`` (time reversed: the samples in reverse order, the gyro negated)."""
    m = max(min(acc.shape[0], int(round(seconds * rate))), 2)
    products, starts, _, q_start, _ = _fusion_pass(
        acc[:m][::-1], -gyro[:m][::-1], rate, fix, gain, correct_hz, None
    )
    last = int(starts[-1])
    return quat_normalize(quat_mul(q_start[-1], quat_mul(quat_conj(products[last]), products[m - 1])))


def correction_block(rate: float, correct_hz: float = 50.0) -> int:
    """Samples per accelerometer correction of :func:`tilt_fusion` at ``rate`` Hz (blocks
    start at the first sample: a window of a recording that starts at a multiple of this
    gives the same blocks as the whole)."""
    return max(int(round(rate / correct_hz)), 1)


def _block_table(
    acc: Array,
    products: Array,
    starts: NDArray[np.int64],
    counts: NDArray[np.int64],
    block: int,
    fix: Array,
    rate: float,
    gain: float,
) -> Array:
    """Per correction block, one row of plain numbers for the filter's loop: the gyro's
    rotation over the block (4), the accelerometer's mean direction (3), the pull (mean
    gain × block length) and the gyro's rotation on to the next block's first sample (4)."""
    n = acc.shape[0]
    ends = np.minimum(starts + block, n) - 1
    within = quat_mul(quat_conj(products[starts]), products[ends])  # over each block
    nxt = np.minimum(ends + 1, n - 1)
    between = quat_mul(quat_conj(products[ends]), products[nxt])  # to the next block
    # the accelerometer's mean direction and the gain it earns (rows in chunks of whole
    # blocks: no recording-long temporaries)
    mean_unit, trust_sum = np.empty((starts.size, 3)), np.empty(starts.size)
    for rows, blocks in _chunks(n, block):
        a = quat_apply(fix, acc[rows])
        norm = vec_norm(a)
        trust = gain * np.exp(-(((norm - GRAVITY) / (0.15 * GRAVITY)) ** 2))
        unit = a / np.where(norm > 1e-9, norm, 1.0)[:, None]
        local = starts[blocks] - rows.start
        mean_unit[blocks] = np.add.reduceat(unit, local, axis=0) / counts[blocks, None]
        trust_sum[blocks] = np.add.reduceat(trust, local)
    pull = trust_sum / counts * (counts / rate)  # mean gain × block length
    return np.concatenate([within, mean_unit, pull[:, None], between], axis=1)


def _corrected_starts(table: Array, q0: Array) -> Array:
    """The filter's estimate (blocks, 4) at each block's first sample, from ``q0`` at the
    first: the block's gyro, pulled towards its accelerometer's up, then on to the next.

    Sequential over correction blocks, on plain floats with the products written out
    (measured in benchmarks/reconstruct.py). The rows become Python floats
    :data:`LOOP_ROWS` at a time: all at once, their objects' memory outlived the loop
    (Python's allocator keeps an arena while any object in it lives), some 6 MB for 10
    minutes of two sensors, held through the limbs."""
    qw, qx, qy, qz = q0.tolist()
    q_start = np.empty((table.shape[0], 4))
    for a in range(0, table.shape[0], LOOP_ROWS):
        done: list[tuple[float, float, float, float]] = []
        for bw, bx, by, bz, ux, uy, uz, k, cw, cx, cy, cz in table[a : a + LOOP_ROWS].tolist():
            done.append((qw, qx, qy, qz))
            # l = q ⊗ within: the block's gyro on the estimate at its start
            lw = qw * bw - qx * bx - qy * by - qz * bz
            lx = qw * bx + qx * bw + qy * bz - qz * by
            ly = qw * by - qx * bz + qy * bw + qz * bx
            lz = qw * bz + qx * by - qy * bx + qz * bw
            # predicted up in the sensor frame: R^T Y; the error to the accelerometer's, × gain
            vx, vy, vz = (
                2 * (lx * ly + lw * lz),
                lw * lw - lx * lx + ly * ly - lz * lz,
                2 * (ly * lz - lw * lx),
            )
            ex, ey, ez = (uy * vz - uz * vy) * k, (uz * vx - ux * vz) * k, (ux * vy - uy * vx) * k
            th = math.sqrt(ex * ex + ey * ey + ez * ez)
            sk = 0.5 if th < 1e-9 else math.sin(th / 2) / th
            dw, dx, dy, dz = math.cos(th / 2), ex * sk, ey * sk, ez * sk
            # m = l ⊗ correction, then q = m ⊗ between (on to the next block's first sample)
            mw = lw * dw - lx * dx - ly * dy - lz * dz
            mx = lw * dx + lx * dw + ly * dz - lz * dy
            my = lw * dy - lx * dz + ly * dw + lz * dx
            mz = lw * dz + lx * dy - ly * dx + lz * dw
            qw = mw * cw - mx * cx - my * cy - mz * cz
            qx = mw * cx + mx * cw + my * cz - mz * cy
            qy = mw * cy - mx * cz + my * cw + mz * cx
            qz = mw * cz + mx * cy - my * cx + mz * cw
            inv = 1.0 / math.sqrt(qw * qw + qx * qx + qy * qy + qz * qz)
            qw, qx, qy, qz = qw * inv, qx * inv, qy * inv, qz * inv
        q_start[a : a + len(done)] = done
    return q_start


#: Correction blocks of the fusion filter's loop turned into Python floats at a time.
LOOP_ROWS = 4096


def _chunks(n: int, block: int):
    """Sample slices of at most about :data:`CHUNK` samples made of whole ``block``-sample
    blocks, with the slice of block numbers each covers."""
    per = max(CHUNK // block, 1) * block
    for a in range(0, n, per):
        b = min(a + per, n)
        yield slice(a, b), np.arange(a // block, -(-b // block))


def swing_yaw(q: Array, rate: float, window: float) -> Array:
    """The yaw (rad, about +Y) of orientations ``q`` (N, 4) less its moving average over
    ``window`` seconds: the swing about the vertical within strokes, without the drift of
    integrated gyro and without a heading (the swim direction is +X by definition)."""
    x = quat_apply(q, FORWARD)
    psi = np.unwrap(np.arctan2(-x[:, 2], x[:, 0]))
    width = max(int(round(window * rate)), 1)
    return psi - moving_average(psi, width)
