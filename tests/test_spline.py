"""The batched C² rotation spline against scipy's ``RotationSpline`` and known answers."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation, RotationSpline

from mocapdb.core.rotations import quat_cumprod, quat_exp
from mocapdb.core.spline import RotationSplines


def _random_sequences(
    rng: np.random.Generator, n: int, seqs: int, step: float
) -> tuple[np.ndarray, np.ndarray]:
    times = np.cumsum(rng.uniform(0.002, 0.03, n))
    steps = rng.normal(scale=step, size=(n, seqs, 3))
    steps[:, 0] *= 1e-6  # one sequence barely moves: the small-angle series
    return times, quat_cumprod(quat_exp(steps))


@settings(max_examples=40, deadline=None)
@given(
    n=st.integers(2, 40),
    seqs=st.integers(1, 4),
    step=st.floats(0.01, 1.2),
    seed=st.integers(0, 2**31 - 1),
)
def test_every_sequence_is_scipys_spline(n, seqs, step, seed):
    rng = np.random.default_rng(seed)
    times, q = _random_sequences(rng, n, seqs, step)
    at = np.concatenate([times, rng.uniform(times[0], times[-1], 3 * n)])
    ours = RotationSplines(times, q)
    q_at, w_at = ours.rotations(at), ours.rates(at)
    for s in range(seqs):
        ref = RotationSpline(times, Rotation.from_quat(q[:, s], scalar_first=True))
        np.testing.assert_allclose(q_at[:, s], ref(at).as_quat(scalar_first=True), atol=1e-12)
        w = ref(at, 1)
        np.testing.assert_allclose(w_at[:, s], w, atol=1e-9 * (1 + np.abs(w).max()))


def test_the_keys_are_passed_through():
    rng = np.random.default_rng(3)
    times, q = _random_sequences(rng, 30, 3, 0.3)
    np.testing.assert_allclose(RotationSplines(times, q).rotations(times), q, atol=1e-13)


def test_a_uniform_spin_has_a_constant_rate():
    # 2 rad/s about a fixed axis, keys at uneven times: the spline reads that rate everywhere
    axis = np.array([1.0, -2.0, 0.5]) / np.linalg.norm([1.0, -2.0, 0.5])
    times = np.cumsum(np.random.default_rng(1).uniform(0.005, 0.02, 200))
    q = quat_exp(2.0 * (times - times[0])[:, None] * axis)
    at = np.linspace(times[0], times[-1], 1000)
    np.testing.assert_allclose(
        RotationSplines(times, q).rates(at), np.broadcast_to(2.0 * axis, (1000, 3)), atol=1e-9
    )


def test_leading_shapes_are_kept():
    rng = np.random.default_rng(5)
    times, q = _random_sequences(rng, 12, 6, 0.2)
    sp = RotationSplines(times, q.reshape(12, 2, 3, 4))
    assert sp.rotations(times[:5]).shape == (5, 2, 3, 4)
    assert sp.rates(times[:5]).shape == (5, 2, 3, 3)
    np.testing.assert_allclose(
        sp.rates(times[:5]).reshape(5, 6, 3), RotationSplines(times, q).rates(times[:5])
    )


@pytest.mark.parametrize(
    "times, shape, problem",
    [
        ([0.0], (1, 1, 4), "T >= 2"),
        ([0.0, 0.0, 1.0], (3, 1, 4), "increase"),
        ([0.0, 1.0], (2, 1, 3), "(T, ..., 4)"),
    ],
)
def test_bad_keys_are_refused(times, shape, problem):
    q = np.zeros(shape)
    q[..., 0] = 1.0
    with pytest.raises(ValueError, match=problem.replace("(", r"\(").replace(")", r"\)")):
        RotationSplines(times, q)
