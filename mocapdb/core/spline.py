"""C² rotation splines of many rotation sequences at once.

:class:`RotationSplines` is scipy's ``RotationSpline`` (the method of its reference,
"Smooth Attitude Interpolation", followed step by step, and with the same solver
tolerance), for key rotations ``(T, ..., 4)`` that share one time axis, e.g. every sensor
bone of a motion. Between keys ``k`` and ``k+1`` the rotation is ``q_k ⊗ exp(r(s))`` with
``r`` a cubic in ``s = t − t_k`` (rad); the body-frame angular rate and acceleration are
continuous at the keys.

Written here rather than called per sequence because scipy's spline takes one sequence at
a time, and its ``Rotation`` products and per-call checks cost more than the maths
(three quarters of ingesting a clip's sensors). Its results agree with scipy's to
rounding (``tests/test_spline.py``). Quaternions are (w, x, y, z), as in
:mod:`mocapdb.core.rotations`.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .rotations import in_blocks, quat_conj, quat_exp, quat_log, quat_mul, vec_cross, vec_dot, vec_norm

__all__ = ["RotationSplines"]

Array = NDArray[np.float64]

#: Fixed-point iterations and relative tolerance of the solve for the key angular rates
#: (scipy's ``RotationSpline.MAX_ITER`` and ``TOL``).
MAX_ITER = 10
TOL = 1e-9
_BAND = 5  # the block-tridiagonal system has 5 sub- and 5 super-diagonals


def _skew_squared(r: Array) -> tuple[Array, Array]:
    """``[r]×`` and ``[r]×²`` (..., 3, 3)."""
    s = np.zeros((*r.shape[:-1], 3, 3))
    x, y, z = r[..., 0], r[..., 1], r[..., 2]
    s[..., 0, 1], s[..., 0, 2], s[..., 1, 2] = -z, y, -x
    s[..., 1, 0], s[..., 2, 0], s[..., 2, 1] = z, -y, x
    return s, s @ s


def _rate_to_rotvec_dot_coef(norm: Array) -> Array:
    """``k`` of ``ṙ = (I + ½[r]× + k[r]×²) ω``."""
    small = norm <= 1e-4
    nm = np.where(small, 1.0, norm)
    return np.where(small, 1 / 12 + norm**2 / 720, (1 - 0.5 * nm / np.tan(0.5 * nm)) / nm**2)


def _rotvec_dot_to_rate_coefs(norm: Array) -> tuple[Array, Array]:
    """``k1, k2`` of ``ω = (I − k1[r]× + k2[r]×²) ṙ``."""
    small = norm <= 1e-4
    nm = np.where(small, 1.0, norm)
    k1 = np.where(small, 0.5 - norm**2 / 24, (1 - np.cos(nm)) / nm**2)
    k2 = np.where(small, 1 / 6 - norm**2 / 120, (nm - np.sin(nm)) / nm**3)
    return k1, k2


def _rotvec_dot_to_rate(r: Array, r_dot: Array) -> Array:
    """Angular rate ω (..., 3) of rotation vectors ``r`` changing at ``r_dot``."""
    return in_blocks(_rate_into, 3, r, r_dot)


def _rate_into(r: Array, r_dot: Array, out: Array) -> None:
    k1, k2 = _rotvec_dot_to_rate_coefs(vec_norm(r))
    c = vec_cross(r, r_dot)
    out[...] = r_dot - k1[..., None] * c + k2[..., None] * vec_cross(r, c)


def _nonlinear_term(r: Array, r_dot: Array) -> Array:
    """The part of the angular acceleration quadratic in ``r_dot`` (the reference's Δβ)."""
    return in_blocks(_nonlinear_into, 3, r, r_dot)


def _nonlinear_into(r: Array, r_dot: Array, out: Array) -> None:
    norm = vec_norm(r)
    small = norm <= 1e-4
    nm = np.where(small, 1.0, norm)
    s, c = np.sin(nm), np.cos(nm)
    k1 = np.where(small, 1 / 12 - norm**2 / 180, (-nm * s - 2 * (c - 1)) / nm**4)
    k2 = np.where(small, -1 / 60 + norm**2 / 12604, (-2 * nm + 3 * s - nm * c) / nm**5)
    k3 = np.where(small, 1 / 6 - norm**2 / 120, (nm - s) / nm**3)
    dp = vec_dot(r, r_dot, keepdims=True)
    cp = vec_cross(r, r_dot)
    out[...] = dp * (k1[..., None] * cp + k2[..., None] * vec_cross(r, cp)) + k3[..., None] * vec_cross(
        r_dot, cp
    )


def _banded(lower: Array, upper: Array, diag: Array) -> Array:
    """LAPACK band storage (2·5+5+1 rows) of independent block-tridiagonal systems.

    ``lower`` and ``upper`` (S, m−1, 3, 3) are the blocks below and above the diagonal of
    each of S systems of m block rows, ``diag`` (S, m) their diagonal blocks ``d·I``. The
    systems follow one another with no coupling, so one factorisation solves them all.
    """
    n_sys, m = diag.shape
    ab = np.zeros((3 * _BAND + 1, n_sys, m, 3))  # band row, system, block column, column in block
    # a[i, j] sits at band row 2·5 + i − j: the diagonal at 10, the block below at 13 + r − c
    # (one block row down), the block above at 7 + r − c
    ab[2 * _BAND] = diag[..., None]
    for r in range(3):
        for c in range(3):
            ab[2 * _BAND + 3 + r - c, :, :-1, c] = lower[..., r, c]
            ab[2 * _BAND - 3 + r - c, :, 1:, c] = upper[..., r, c]
    ab = ab.reshape(3 * _BAND + 1, -1)
    return ab


class RotationSplines:
    """C² splines through key rotations ``q`` (T, ..., 4) at increasing ``times`` (T,), s.

    Every trailing sequence (e.g. one per bone) gets its own spline; they share the times.
    Evaluate with :meth:`rotations` (unit quaternions) and :meth:`rates` (body-frame
    angular rate, rad/s), each at times (N,) → (N, ..., 4) or (N, ..., 3).
    """

    def __init__(self, times: ArrayLike, q: ArrayLike) -> None:
        times = np.asarray(times, dtype=np.float64)
        q = np.asarray(q, dtype=np.float64)
        if times.ndim != 1 or times.shape[0] < 2 or q.shape[:1] != times.shape or q.shape[-1] != 4:
            raise ValueError(
                f"need times (T,) with T >= 2 and rotations (T, ..., 4), got {times.shape}, {q.shape}"
            )
        dt = np.diff(times)
        if np.any(dt <= 0):
            raise ValueError("spline times must increase strictly")
        self.times = times
        self._shape = q.shape[1:-1]
        self._keys = q.reshape(q.shape[0], -1, 4)  # (T, S, 4): one sequence per column
        # rotation vector of each interval, relative to its first key: q_k* ⊗ q_{k+1}
        rotvecs = quat_log(quat_mul(quat_conj(self._keys[:-1]), self._keys[1:]))
        dtc = dt[:, None, None]
        rates = rotvecs / dtc
        if len(times) == 2:
            rotvecs_dot = rates
        else:
            rates, rotvecs_dot = self._solve_for_angular_rates(dt, rates, rotvecs)
        self._coeff = (
            (-2 * rotvecs + dtc * rates + dtc * rotvecs_dot) / dtc**3,
            (3 * rotvecs - 2 * dtc * rates - dtc * rotvecs_dot) / dtc**2,
            rates,
        )

    @staticmethod
    def _solve_for_angular_rates(dt: Array, rates: Array, rotvecs: Array) -> tuple[Array, Array]:
        """Key angular rates (T−1, S, 3) that make the angular acceleration continuous, and
        the rotation-vector rates at the ends of the intervals (the reference's fixed-point
        iteration on a block-tridiagonal system, per sequence until it converges)."""
        # imported here: only ingest fits splines, and scipy.linalg is 0.15–0.2 s of start-up
        # that a reconstruction (which loads this module for the sensor models) never needs
        from scipy.linalg import lapack

        rates = rates.copy()
        first = rates[0].copy()
        norm = vec_norm(rotvecs)
        s, s2 = _skew_squared(rotvecs)
        eye = np.eye(3)
        a = eye + 0.5 * s + _rate_to_rotvec_dot_coef(norm)[..., None, None] * s2  # ω → ṙ
        k1, k2 = _rotvec_dot_to_rate_coefs(norm)
        a_inv = eye - k1[..., None, None] * s + k2[..., None, None] * s2  # ṙ → ω
        inner = dt[1:-1, None, None, None]
        diag = 4 * (1 / dt[:-1] + 1 / dt[1:])
        n_sys = rotvecs.shape[1]
        ab = _banded(
            np.moveaxis(2 * a_inv[1:-1] / inner, 1, 0),
            np.moveaxis(2 * a[1:-1] / inner, 1, 0),
            np.broadcast_to(diag, (n_sys, diag.shape[0])),
        )
        lu, piv, info = lapack.dgbtrf(ab, _BAND, _BAND)
        if info != 0:
            raise ValueError("the rotation spline's system is singular")
        b0 = 6 * (rotvecs[:-1] * dt[:-1, None, None] ** -2 + rotvecs[1:] * dt[1:, None, None] ** -2)
        b0[0] -= 2 / dt[0] * np.einsum("sij,sj->si", a_inv[0], first)
        b0[-1] -= 2 / dt[-1] * np.einsum("sij,sj->si", a[-1], rates[-1])
        active = np.ones(n_sys, dtype=bool)
        for _ in range(MAX_ITER):  # at most 10 solves of every sequence at once
            r_dot = np.einsum("tsij,tsj->tsi", a[:-1], rates[:-1])
            b = b0 - _nonlinear_term(rotvecs[:-1], r_dot)
            x, info = lapack.dgbtrs(lu, _BAND, _BAND, np.moveaxis(b, 1, 0).ravel(), piv)
            new = np.moveaxis(x.reshape(n_sys, -1, 3), 0, 1)
            done = np.all(np.abs(new - rates[:-1]) < TOL * (1 + np.abs(new)), axis=(0, 2))
            rates[:-1, active] = new[:, active]
            active &= ~done
            if not active.any():
                break
        rotvecs_dot = np.einsum("tsij,tsj->tsi", a, rates)
        return np.concatenate([first[None], rates[:-1]]), rotvecs_dot

    def _at(self, t: ArrayLike) -> tuple[NDArray[np.int64], Array, tuple[Array, Array, Array], Array]:
        """Interval k of each time, the time into it s, its cubic's coefficients and the
        rotation vector r(s) (N, S, 3)."""
        t = np.asarray(t, dtype=np.float64)
        k = np.clip(np.searchsorted(self.times, t, side="right") - 1, 0, self.times.shape[0] - 2)
        s = (t - self.times[k])[:, None, None]
        c0, c1, c2 = (c[k] for c in self._coeff)
        return k, s, (c0, c1, c2), ((c0 * s + c1) * s + c2) * s

    def rotations(self, t: ArrayLike) -> Array:
        """Unit quaternions (N, ..., 4) at times ``t`` (N,), s."""
        k, _, _, r = self._at(t)
        q = quat_mul(self._keys[k], quat_exp(r))
        return q.reshape(q.shape[0], *self._shape, 4)

    def rates(self, t: ArrayLike) -> Array:
        """Body-frame angular rates (N, ..., 3), rad/s, at times ``t`` (N,), s."""
        _, s, (c0, c1, c2), r = self._at(t)
        r_dot = (3 * c0 * s + 2 * c1) * s + c2
        w = _rotvec_dot_to_rate(r, r_dot)
        return w.reshape(w.shape[0], *self._shape, 3)
