"""Vectorised rotation maths.

Convention (stated once, obeyed everywhere in mocapdb)
------------------------------------------------------
* A quaternion is an array ``(..., 4)`` ordered **(w, x, y, z)**, scalar first.
* Rotations are **active**: ``quat_apply(q, v) = q ⊗ (0, v) ⊗ q*``; the matching matrix
  ``R = quat_to_matrix(q)`` acts on column vectors, ``v' = R @ v``.
* A bone's global rotation rotates **bone-local vectors into the swim frame**.
* Composition: ``quat_mul(a, b)`` applies ``b`` first, then ``a`` (same as ``Ra @ Rb``).
  A child's global rotation is ``quat_mul(parent_global, child_local)``.
* Rotation vectors (axis × angle, radians) are the exponential-map coordinates:
  ``quat_exp(v)`` is the rotation by ``|v|`` radians about ``v / |v|``.
* Euler angles follow BVH: a channel order such as ``"ZYX"`` means **intrinsic** rotations
  applied in that order, i.e. ``R = Rz(a0) @ Ry(a1) @ Rx(a2)``. Angles are radians unless
  ``degrees=True``.
* Every function broadcasts over leading axes; none loops over them in Python.

Everything here is written on numpy, not taken from ``scipy.spatial.transform``: scipy
composes only equal-length stacks and interpolates only along one key-frame axis, where
mocapdb needs numpy broadcasting (e.g. one parent rotation against many frames); and
importing ``scipy.spatial`` loads its k-d trees, sparse matrices and convex hulls (0.2 s
of every command's start-up, for four conversions). The matrix and Euler conversions
follow the methods scipy uses and agree with it to 1e-12 (``tests/test_rotations.py``).
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = [
    "in_blocks",
    "matrix_to_quat",
    "quat_about_axis",
    "quat_angle",
    "quat_apply",
    "quat_between",
    "quat_canonical",
    "quat_conj",
    "quat_cumprod",
    "quat_exp",
    "quat_from_euler",
    "quat_identity",
    "quat_inv",
    "quat_log",
    "quat_mean",
    "quat_mean_spread",
    "quat_mul",
    "quat_normalize",
    "quat_slerp",
    "quat_to_euler",
    "quat_to_matrix",
    "quat_twist_angle",
    "unwrap_euler",
    "vec_cross",
    "vec_dot",
    "vec_norm",
]

Array = NDArray[np.float64]
_EPS = 1e-12


def _as_quat(q: ArrayLike) -> Array:
    q = np.asarray(q, dtype=np.float64)
    if q.shape[-1:] != (4,):
        raise ValueError(f"quaternions must have a last axis of length 4 (w, x, y, z), got {q.shape}")
    return q


def _as_vec3(v: ArrayLike, what: str = "vectors") -> Array:
    v = np.asarray(v, dtype=np.float64)
    if v.shape[-1:] != (3,):
        raise ValueError(f"{what} must have a last axis of length 3, got {v.shape}")
    return v


def quat_identity(shape: tuple[int, ...] = ()) -> Array:
    """Identity rotations of the given leading shape, ``shape + (4,)``."""
    q = np.zeros((*shape, 4))
    q[..., 0] = 1.0
    return q


def quat_normalize(q: ArrayLike) -> Array:
    """Unit quaternions in the direction of ``q``; raises ``ValueError`` on a zero norm."""
    q = _as_quat(q)
    n = vec_norm(q, keepdims=True)
    if np.any(n < _EPS):
        raise ValueError("cannot normalise a quaternion of zero norm")
    return q / n


def quat_canonical(q: ArrayLike) -> Array:
    """The same rotations with ``w >= 0`` (q and -q are one rotation)."""
    q = _as_quat(q)
    return np.where(q[..., :1] < 0.0, -q, q)


def quat_conj(q: ArrayLike) -> Array:
    """Conjugate ``(w, -x, -y, -z)``: the inverse rotation of a unit quaternion."""
    q = _as_quat(q)
    return q * np.array([1.0, -1.0, -1.0, -1.0])


def quat_inv(q: ArrayLike) -> Array:
    """Multiplicative inverse ``q* / |q|²`` (equals the conjugate for unit quaternions)."""
    q = _as_quat(q)
    return quat_conj(q) / vec_dot(q, q, keepdims=True)


def quat_mul(a: ArrayLike, b: ArrayLike) -> Array:
    """Hamilton product ``a ⊗ b`` (rotation ``b`` first, then ``a``), broadcasting."""
    return in_blocks(_mul_into, 4, _as_quat(a), _as_quat(b))


def _mul_into(a: Array, b: Array, out: Array) -> None:
    aw, ax, ay, az = a[..., 0], a[..., 1], a[..., 2], a[..., 3]
    bw, bx, by, bz = b[..., 0], b[..., 1], b[..., 2], b[..., 3]
    out[..., 0] = aw * bw - ax * bx - ay * by - az * bz
    out[..., 1] = aw * bx + ax * bw + ay * bz - az * by
    out[..., 2] = aw * by - ax * bz + ay * bw + az * bx
    out[..., 3] = aw * bz + ax * by - ay * bx + az * bw


def quat_apply(q: ArrayLike, v: ArrayLike) -> Array:
    """Rotate vectors ``v`` (..., 3) by unit quaternions ``q`` (..., 4), broadcasting."""
    return in_blocks(_apply_into, 3, _as_quat(q), _as_vec3(v))


def _apply_into(q: Array, v: Array, out: Array) -> None:
    w, x, y, z = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    vx, vy, vz = v[..., 0], v[..., 1], v[..., 2]
    # v + w t + u × t with t = 2 u × v (u the vector part), the cross products written out
    tx, ty, tz = 2.0 * (y * vz - z * vy), 2.0 * (z * vx - x * vz), 2.0 * (x * vy - y * vx)
    out[..., 0] = vx + w * tx + (y * tz - z * ty)
    out[..., 1] = vy + w * ty + (z * tx - x * tz)
    out[..., 2] = vz + w * tz + (x * ty - y * tx)


#: Rotations (or vectors) per block of the written-out products. Each product makes some
#: thirty temporaries the size of its operands; blocks of this many keep them within a
#: core's L2 cache, where whole arrays of a long recording spill to memory (2–3× slower
#: from about 50k rotations; ``python -m benchmarks.rotations``).
BLOCK = 8192


def in_blocks(kernel: Callable[..., None], width: int, *xs: Array) -> Array:
    """``kernel(*xs, out)`` into a new ``out`` (the broadcast leading shape of ``xs``,
    then ``width``), run over slices of the first axis of about :data:`BLOCK` elements
    each when larger. ``kernel`` must compute each element from the same elements of
    ``xs`` (no reductions along the first axis)."""
    lead = np.broadcast_shapes(*(x.shape[:-1] for x in xs))
    out = np.empty((*lead, width))
    rows = max(1, BLOCK // max(math.prod(lead[1:]), 1))
    if not lead or lead[0] <= rows:
        kernel(*xs, out)
        return out
    xs = tuple(x.reshape((1,) * (len(lead) + 1 - x.ndim) + x.shape) for x in xs)
    for s in range(0, lead[0], rows):  # a loop over blocks, not over rotations
        kernel(*(x if x.shape[0] == 1 else x[s : s + rows] for x in xs), out[s : s + rows])
    return out


def quat_to_matrix(q: ArrayLike) -> Array:
    """Rotation matrices ``(..., 3, 3)`` of quaternions ``(..., 4)`` (normalised first)."""
    q = _as_quat(q)
    return in_blocks(_matrix_into, 9, q).reshape((*q.shape[:-1], 3, 3))


def _matrix_into(q: Array, out: Array) -> None:
    q = q / vec_norm(q, keepdims=True)
    w, x, y, z = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    ww, xx, yy, zz = w * w, x * x, y * y, z * z
    xy, zw, xz, yw, yz, xw = x * y, z * w, x * z, y * w, y * z, x * w
    out[..., 0], out[..., 1], out[..., 2] = ww + xx - yy - zz, 2 * (xy - zw), 2 * (xz + yw)
    out[..., 3], out[..., 4], out[..., 5] = 2 * (xy + zw), ww - xx + yy - zz, 2 * (yz - xw)
    out[..., 6], out[..., 7], out[..., 8] = 2 * (xz - yw), 2 * (yz + xw), ww - xx - yy + zz


def matrix_to_quat(m: ArrayLike) -> Array:
    """Unit quaternions ``(..., 4)`` with ``w >= 0`` of rotation matrices ``(..., 3, 3)``.

    A matrix that is not orthogonal (to 1e-12) is first replaced by the nearest
    orthogonal one (``U Vᵀ`` of its SVD); a determinant ≤ 0 (a reflection or a
    degenerate frame) raises ``ValueError``.
    """
    m = np.array(m, dtype=np.float64)  # a copy: rows may be orthogonalised in place
    if m.shape[-2:] != (3, 3):
        raise ValueError(f"rotation matrices must end in (3, 3), got {m.shape}")
    a, b, c, d, e, f, g, h, i = np.moveaxis(m.reshape(*m.shape[:-2], 9), -1, 0)
    bad = a * (e * i - f * h) - b * (d * i - f * g) + c * (d * h - e * g) <= 0  # the determinant
    if np.any(bad):
        raise ValueError(f"not a rotation matrix (determinant <= 0): {m[bad][0].tolist()}")
    # how far m mᵀ is from the identity: its three diagonal and three upper entries
    worst = np.abs(a * a + b * b + c * c - 1)
    for x in (d * d + e * e + f * f - 1, g * g + h * h + i * i - 1, a * d + b * e + c * f):
        worst = np.maximum(worst, np.abs(x))
    for x in (a * g + b * h + c * i, d * g + e * h + f * i):
        worst = np.maximum(worst, np.abs(x))
    off = worst > 1e-12
    if np.any(off):
        u, _, vt = np.linalg.svd(m[off])
        m[off] = u @ vt
    return quat_canonical(_orthogonal_to_quat(m))


def _orthogonal_to_quat(m: Array) -> Array:
    """Quaternions (..., 4) of orthogonal matrices: from whichever of 4w², 4x², 4y², 4z²
    is largest (the best conditioned), then normalised (Markley, "Unit quaternion from
    rotation matrix", J. Guidance 31(2), 2008)."""
    flat = m.reshape(-1, 3, 3)
    trace = flat[:, 0, 0] + flat[:, 1, 1] + flat[:, 2, 2]
    pick = np.argmax(np.stack([flat[:, 0, 0], flat[:, 1, 1], flat[:, 2, 2], trace], axis=-1), axis=-1)
    q = np.empty((flat.shape[0], 4))
    for case in range(4):  # over the four cases, each on its own rows
        rows = np.flatnonzero(pick == case)
        if not rows.size:
            continue
        r, tr = flat[rows], trace[rows]
        out = np.empty((rows.size, 4))
        if case == 3:  # w largest: (1 + tr, m21 − m12, m02 − m20, m10 − m01)
            out[:, 0] = 1 + tr
            out[:, 1] = r[:, 2, 1] - r[:, 1, 2]
            out[:, 2] = r[:, 0, 2] - r[:, 2, 0]
            out[:, 3] = r[:, 1, 0] - r[:, 0, 1]
        else:  # axis i largest: its own component from the diagonal
            i = case
            j, k = (i + 1) % 3, (i + 2) % 3
            out[:, 0] = r[:, k, j] - r[:, j, k]
            out[:, 1 + i] = 1 - tr + 2 * r[:, i, i]
            out[:, 1 + j] = r[:, j, i] + r[:, i, j]
            out[:, 1 + k] = r[:, k, i] + r[:, i, k]
        q[rows] = out
    return (q / vec_norm(q, keepdims=True)).reshape((*m.shape[:-2], 4))


def quat_exp(v: ArrayLike) -> Array:
    """Exponential map: rotation vectors ``(..., 3)`` (radians) to unit quaternions."""
    # written out rather than through scipy: it runs once per segment in reconstruction,
    # where scipy's per-call overhead dominated; the small-angle branch keeps it exact
    return in_blocks(_exp_into, 4, _as_vec3(v, "rotation vectors"))


def _exp_into(v: Array, out: Array) -> None:
    theta = vec_norm(v, keepdims=True)
    half = 0.5 * theta
    small = theta < 1e-6
    k = np.where(small, 0.5 - theta**2 / 48.0, np.sin(half) / np.where(small, 1.0, theta))
    out[..., :1] = np.cos(half)
    out[..., 1:] = k * v


def quat_log(q: ArrayLike) -> Array:
    """Logarithm map: unit quaternions to rotation vectors ``(..., 3)`` with angle in [0, π]."""
    # scipy's as_rotvec written out (the same series below 1e-3 rad): it runs on every
    # interval of every sensor bone when a clip is ingested, where building a scipy
    # Rotation cost more than the maths
    return in_blocks(_log_into, 3, _as_quat(q))


def _log_into(q: Array, out: Array) -> None:
    q = q / vec_norm(q, keepdims=True)
    q = np.where(q[..., :1] < 0.0, -q, q)
    angle = 2.0 * np.arctan2(vec_norm(q[..., 1:], keepdims=True), q[..., :1])
    small = angle <= 1e-3
    a2 = angle * angle
    scale = np.where(small, 2.0 + a2 / 12.0 + 7.0 * a2 * a2 / 2880.0, angle / (np.sin(0.5 * angle) + small))
    out[...] = scale * q[..., 1:]


def _check_order(order: str) -> str:
    if len(order) != 3 or set(order.upper()) - set("XYZ") or order != order.upper():
        raise ValueError(f"Euler order must be three of 'X', 'Y', 'Z' such as 'ZYX', got {order!r}")
    if order[0] == order[1] or order[1] == order[2]:
        raise ValueError(f"Euler order {order!r} repeats an axis on consecutive rotations")
    return order


def quat_from_euler(angles: ArrayLike, order: str, degrees: bool = False) -> Array:
    """Unit quaternions of intrinsic Euler angles ``(..., 3)`` in channel ``order``.

    ``order="ZYX"`` gives ``Rz(angles[..., 0]) @ Ry(angles[..., 1]) @ Rx(angles[..., 2])``.
    """
    _check_order(order)
    a = _as_vec3(angles, "Euler angles")
    a = np.radians(a) if degrees else a
    q = quat_about_axis(order[0], a[..., 0])
    for c in (1, 2):  # intrinsic: each rotation about the axis the ones before it moved
        q = quat_mul(q, quat_about_axis(order[c], a[..., c]))
    return q


def quat_about_axis(axis: str, radians: ArrayLike) -> Array:
    """Rotations (..., 4) by ``radians`` (...) about the basis ``axis`` "X", "Y" or "Z",
    right-handed (an elementary rotation: one BVH rotation channel)."""
    radians = np.asarray(radians, dtype=np.float64)
    q = np.zeros((*np.shape(radians), 4))
    q[..., 0] = np.cos(0.5 * radians)
    q[..., 1 + "XYZ".index(axis)] = np.sin(0.5 * radians)
    return q


#: Middle angles (rad) this close to 0 or π (their nominal values, for orders whose first
#: and last axes differ: ±π/2) are gimbal lock (scipy's threshold).
_GIMBAL = 1e-7


def quat_to_euler(q: ArrayLike, order: str, degrees: bool = False) -> Array:
    """Intrinsic Euler angles ``(..., 3)`` in channel ``order`` of unit quaternions, each
    in [−π, π] (the middle one in [−π/2, π/2] for orders of three different axes).

    At gimbal lock the decomposition is not unique: the last angle is set to 0, and the
    returned angles still compose back to the same rotation. Written here from Bernardes
    and Viollet, "Quaternion to Euler angles conversion: a direct, general and
    computationally efficient method", PLoS ONE 17(11), 2022 (the method scipy uses), so
    that reading rotations needs no ``scipy.spatial`` (0.2 s to import: it loads the
    k-d trees, sparse matrices and convex hulls).
    """
    _check_order(order)
    q = _as_quat(q)
    # the intrinsic order is the extrinsic one reversed: axes i (first applied), j, k
    i, j, k = ("XYZ".index(c) for c in reversed(order))
    proper = i == k  # e.g. ZXZ: the first and last axes are one
    if proper:
        k = 3 - i - j
    sign = (i - j) * (j - k) * (k - i) // 2  # +1 for an even permutation of XYZ, −1 odd
    w, qi, qj, qk = q[..., 0], q[..., 1 + i], q[..., 1 + j], sign * q[..., 1 + k]
    if proper:
        a, b, c, d = w, qi, qj, qk
    else:  # a quarter turn about j makes the sequence proper
        a, b, c, d = w - qj, qi + qk, qj + w, qk - qi
    middle = 2 * np.arctan2(np.hypot(c, d), np.hypot(a, b))
    half_sum, half_diff = np.arctan2(b, a), np.arctan2(d, c)
    first = half_sum - half_diff  # about i
    last = half_sum + half_diff  # about k
    at_zero, at_pi = np.abs(middle) <= _GIMBAL, np.abs(middle - np.pi) <= _GIMBAL
    first = np.where(at_zero | at_pi, 0.0, first)
    last = np.where(at_zero, 2 * half_sum, np.where(at_pi, 2 * half_diff, last))
    if not proper:
        last = sign * last
        middle = middle - np.pi / 2
    e = np.stack([last, middle, first], axis=-1)  # back in the intrinsic order
    e = np.where(e < -np.pi, e + 2 * np.pi, np.where(e > np.pi, e - 2 * np.pi, e))
    return np.degrees(e) if degrees else e


def unwrap_euler(angles: ArrayLike, previous: ArrayLike | None = None, degrees: bool = False) -> Array:
    """Tait–Bryan Euler angles ``(T, ..., 3)`` (any one order of three different axes, as
    :func:`quat_to_euler` gives them) made continuous along the first axis, the rotations
    unchanged: every frame takes, of its two equivalent triples ``(a, b, c)`` and
    ``(a + π, π − b, c + π)`` and their whole turns, the one nearest the frame before.
    ``previous`` ``(..., 3)`` is the frame before the first (a file written in blocks
    passes its last written frame); without it the first frame is kept as it is.

    The choice of triple depends only on each pair of consecutive frames (which of the two
    lies nearer the frame before), so it is found for all frames at once: a running count
    of the changes of branch, then :func:`numpy.unwrap` for the whole turns.
    """
    half = 180.0 if degrees else np.pi
    a = np.asarray(angles, dtype=np.float64)
    if a.shape[-1] != 3 or a.ndim < 2:
        raise ValueError(f"angles must have shape (T, ..., 3), got {a.shape}")
    alt = np.stack([a[..., 0] + half, half - a[..., 1], a[..., 2] + half], axis=-1)

    def gap(x: Array, y: Array) -> Array:  # the sum of the three angles' differences, whole turns off
        return np.abs((x - y + half) % (2 * half) - half).sum(axis=-1)

    # a change of branch between consecutive frames: the other triple lies nearer
    flips = np.zeros(a.shape[:-1], dtype=np.int64)
    flips[1:] = gap(alt[1:], a[:-1]) < gap(a[1:], a[:-1])
    if previous is not None:
        prev = np.asarray(previous, dtype=np.float64)
        flips[0] = gap(alt[0], prev) < gap(a[0], prev)
    branch = (np.cumsum(flips, axis=0) % 2).astype(bool)
    chosen = np.where(branch[..., None], alt, a)
    if previous is None:
        return np.unwrap(chosen, axis=0, period=2 * half)
    return np.unwrap(np.concatenate([prev[None], chosen]), axis=0, period=2 * half)[1:]


def quat_angle(a: ArrayLike, b: ArrayLike | None = None) -> Array:
    """Geodesic angle in radians, in [0, π]: of ``a`` alone, or between ``a`` and ``b``."""
    a = _as_quat(a)
    d = a if b is None else quat_mul(quat_conj(a), _as_quat(b))
    return 2.0 * np.arctan2(vec_norm(d[..., 1:]), np.abs(d[..., 0]))


def quat_slerp(a: ArrayLike, b: ArrayLike, t: ArrayLike) -> Array:
    """Spherical linear interpolation from ``a`` (t=0) to ``b`` (t=1) on the short arc.

    ``t`` broadcasts against the leading axes of ``a`` and ``b``.
    """
    t = np.asarray(t, dtype=np.float64)[..., None]
    return in_blocks(_slerp_into, 4, _as_quat(a), _as_quat(b), t)


def _slerp_into(a: Array, b: Array, t: Array, out: Array) -> None:
    dot = vec_dot(a, b, keepdims=True)
    b = np.where(dot < 0.0, -b, b)
    dot = np.abs(dot)
    theta = np.arccos(np.clip(dot, -1.0, 1.0))
    sin_theta = np.sin(theta)
    small = sin_theta < 1e-9
    safe = np.where(small, 1.0, sin_theta)
    wa = np.where(small, 1.0 - t, np.sin((1.0 - t) * theta) / safe)
    wb = np.where(small, t, np.sin(t * theta) / safe)
    out[...] = quat_normalize(wa * a + wb * b)


def quat_between(u: ArrayLike, v: ArrayLike) -> Array:
    """The shortest-arc unit quaternions rotating directions ``u`` onto ``v`` (..., 3).

    For opposite directions the rotation is by π about an axis perpendicular to ``u``.
    """
    u = _as_vec3(u)
    v = _as_vec3(v)
    nu = vec_norm(u, keepdims=True)
    nv = vec_norm(v, keepdims=True)
    if np.any(nu < _EPS) or np.any(nv < _EPS):
        raise ValueError("quat_between needs non-zero directions")
    u, v = np.broadcast_arrays(u / nu, v / nv)
    cross = vec_cross(u, v)
    sin = vec_norm(cross, keepdims=True)
    angle = np.arctan2(sin, vec_dot(u, v, keepdims=True))
    # axis from the cross product (accurate even near ±180°); where the directions are
    # (anti)parallel any axis perpendicular to u: cross u with its least-aligned basis vector
    parallel = sin[..., 0] <= 1e-15
    axis = cross / np.where(parallel[..., None], 1.0, sin)
    # only opposite directions need the axis: where they agree the angle is 0 (or below
    # 1e-15 rad), and the rotation the same whatever the axis
    opposite = parallel & (angle[..., 0] > 1.0)
    if opposite.any():
        w = u[opposite]
        perp = vec_cross(w, np.eye(3)[np.argmin(np.abs(w), axis=-1)])
        axis[opposite] = perp / vec_norm(perp, keepdims=True)
    out = np.empty((*angle.shape[:-1], 4))
    out[..., :1] = np.cos(angle / 2)
    out[..., 1:] = np.sin(angle / 2) * axis
    return out


def vec_cross(a: Array, b: Array) -> Array:
    """``a × b`` over the last axis (..., 3), broadcasting, written out (np.cross
    moves axes and checks shapes on every call)."""
    return in_blocks(_cross_into, 3, a, b)


def _cross_into(a: Array, b: Array, out: Array) -> None:
    out[..., 0] = a[..., 1] * b[..., 2] - a[..., 2] * b[..., 1]
    out[..., 1] = a[..., 2] * b[..., 0] - a[..., 0] * b[..., 2]
    out[..., 2] = a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]


def vec_dot(a: ArrayLike, b: ArrayLike, keepdims: bool = False) -> Array:
    """Dot products over the last axis, broadcasting: ``np.sum(a * b, axis=-1)`` bit for
    bit (the products summed left to right, as numpy does for so few terms), written out
    because numpy's reduction over a last axis of 3 or 4 is 3–5 times slower."""
    a = np.asarray(a, dtype=np.float64)
    b = np.asarray(b, dtype=np.float64)
    if a.shape[-1:] != b.shape[-1:] or not a.shape[-1:] or a.shape[-1] > 7:
        raise ValueError(f"need two stacks of 1–7 components, got {a.shape} and {b.shape}")
    s = a[..., 0] * b[..., 0]
    for i in range(1, a.shape[-1]):  # over the components (left to right, as numpy sums)
        s += a[..., i] * b[..., i]
    return s[..., None] if keepdims else s


def vec_norm(v: ArrayLike, keepdims: bool = False) -> Array:
    """Euclidean norms over the last axis: ``np.linalg.norm(v, axis=-1)`` bit for bit
    (see :func:`vec_dot`)."""
    return np.sqrt(vec_dot(v, v, keepdims))


#: Rotations per block of :func:`quat_cumprod`'s scan (measured fastest of 8–64).
_SCAN_BLOCK = 8


def quat_cumprod(q: ArrayLike) -> Array:
    """Running products along the first axis: ``out[k] = q[0] ⊗ q[1] ⊗ … ⊗ q[k]``,
    renormalised.

    A blocked scan of vectorised products: each block of :data:`_SCAN_BLOCK` rotations is
    scanned in ⌈log₂ B⌉ array operations, the block totals are scanned the same way
    (recursively), and each block then takes its predecessors' product in one more; about
    five passes over N rotations in all, where a plain log-depth scan takes ⌈log₂ N⌉.
    """
    return quat_normalize(_scan(np.array(_as_quat(q), dtype=np.float64, copy=True)))


def _scan(x: Array) -> Array:
    """:func:`quat_cumprod` of ``x`` (N, ..., 4) without the renormalisation, in place."""
    n = x.shape[0]
    if n <= 2 * _SCAN_BLOCK:  # a log-depth (Hillis–Steele) scan
        step = 1
        while step < n:
            x[step:] = quat_mul(x[:-step], x[step:])
            step *= 2
        return x
    blocks = -(-n // _SCAN_BLOCK)
    padded = np.empty((blocks * _SCAN_BLOCK, *x.shape[1:]))
    padded[:n] = x
    padded[n:] = (1.0, 0.0, 0.0, 0.0)  # identities fill the last block
    b = padded.reshape(blocks, _SCAN_BLOCK, *x.shape[1:])
    step = 1
    while step < _SCAN_BLOCK:  # within every block at once
        b[:, step:] = quat_mul(b[:, :-step], b[:, step:])
        step *= 2
    before = _scan(b[:-1, -1].copy())  # the product of all blocks before each block
    b[1:] = quat_mul(before[:, None], b[1:])
    x[:] = padded[:n]
    return x


def quat_mean(q: ArrayLike, weights: ArrayLike | None = None, axis: int = 0) -> Array:
    """Weighted mean rotation along ``axis``: signs aligned to the first, then the
    normalised weighted sum (accurate for rotations within a few tens of degrees).

    ``weights`` is (k,) for the k rotations along ``axis``, or (k, ...) with one weight
    per rotation over the leading axes that follow it (e.g. per frame)."""
    q = np.moveaxis(_as_quat(q), axis, 0)
    w = np.ones(q.shape[0]) if weights is None else np.asarray(weights, dtype=np.float64)
    w = w.reshape(w.shape + (1,) * (q.ndim - w.ndim))
    sign = np.where(vec_dot(q, q[:1], keepdims=True) < 0, -1.0, 1.0)
    return quat_normalize(np.sum(w * sign * q, axis=0))


def quat_mean_spread(q: ArrayLike) -> Array:
    """Mean rotation (4,) of rotations (k, 4) spread over any range: the unit quaternion m
    maximising Σ (q_i · m)², the leading eigenvector of Σ q_i q_iᵀ (Markley et al. 2007,
    "Averaging quaternions"); the same whatever the order or signs of the q_i, where
    :func:`quat_mean` (signs aligned to the first) holds only for rotations a few tens of
    degrees apart. Its sign is chosen with w ≥ 0."""
    q = _as_quat(q).reshape(-1, 4)
    if not q.shape[0] or not np.all(np.isfinite(q)):
        raise ValueError(
            f"no mean of {q.shape[0]} rotations, some not finite" if q.size else "no rotations to average"
        )
    m = np.linalg.eigh(q.T @ q)[1][:, -1]
    return m if m[0] >= 0 else -m


def quat_twist_angle(q: ArrayLike, axis: ArrayLike) -> Array:
    """Signed angle (rad) of the twist of ``q`` about unit ``axis`` (swing-twist
    decomposition): for a pure rotation about ``axis`` it is that rotation's angle."""
    q = _as_quat(q)
    a = np.asarray(axis, dtype=np.float64)
    a = a / vec_norm(a, keepdims=True)
    proj = vec_dot(q[..., 1:], a)
    angle = 2.0 * np.arctan2(proj, q[..., 0])
    return (angle + np.pi) % (2 * np.pi) - np.pi
