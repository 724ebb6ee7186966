"""Rotation maths against known answers and as properties (hypothesis)."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays
from scipy.spatial.transform import Rotation  # at import: a first example would pay for it (deadline)

from mocapdb.core import rotations as R

finite = st.floats(-1e3, 1e3, allow_nan=False, allow_infinity=False)


@st.composite
def unit_quats(draw, n: int = 1):
    v = draw(arrays(np.float64, (n, 4), elements=st.floats(-1, 1, allow_nan=False)))
    norms = np.linalg.norm(v, axis=-1, keepdims=True)
    v = np.where(norms < 1e-3, np.array([1.0, 0, 0, 0]), v)
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


def rot_x(a):
    c, s = np.cos(a), np.sin(a)
    return np.array([[1, 0, 0], [0, c, -s], [0, s, c]])


def rot_y(a):
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])


def rot_z(a):
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])


ELEMENTARY = {"X": rot_x, "Y": rot_y, "Z": rot_z}
ORDERS = ["".join(p) for p in itertools.permutations("XYZ")] + [
    "ZXZ",
    "XYX",
    "YZY",
    "ZYZ",
    "XZX",
    "YXY",
]


def test_quarter_turn_about_z_takes_x_to_y():
    q = R.quat_exp([0.0, 0.0, np.pi / 2])
    np.testing.assert_allclose(R.quat_apply(q, [1.0, 0, 0]), [0, 1, 0], atol=1e-12)
    np.testing.assert_allclose(q, [np.cos(np.pi / 4), 0, 0, np.sin(np.pi / 4)], atol=1e-12)


def test_product_order_applies_right_factor_first():
    a = R.quat_exp([0, 0, np.pi / 2])  # about Z
    b = R.quat_exp([np.pi / 2, 0, 0])  # about X
    # b first: Y -> Z; then a leaves Z alone
    np.testing.assert_allclose(R.quat_apply(R.quat_mul(a, b), [0, 1.0, 0]), [0, 0, 1], atol=1e-12)


@given(unit_quats(8), unit_quats(8))
def test_product_matches_matrix_product(a, b):
    ab = R.quat_to_matrix(R.quat_mul(a, b))
    np.testing.assert_allclose(ab, R.quat_to_matrix(a) @ R.quat_to_matrix(b), atol=1e-9)


@given(unit_quats(8), arrays(np.float64, (8, 3), elements=finite))
def test_apply_matches_matrix(q, v):
    np.testing.assert_allclose(R.quat_apply(q, v), np.einsum("nij,nj->ni", R.quat_to_matrix(q), v), atol=1e-7)


@given(unit_quats(8))
def test_matrix_round_trip_and_inverse(q):
    back = R.matrix_to_quat(R.quat_to_matrix(q))
    assert np.all(R.quat_angle(q, back) < 1e-7)
    ident = R.quat_mul(q, R.quat_inv(q))
    np.testing.assert_allclose(R.quat_canonical(ident), R.quat_identity((8,)), atol=1e-12)
    np.testing.assert_allclose(R.quat_inv(q), R.quat_conj(q), atol=1e-12)


@given(arrays(np.float64, (8, 3), elements=st.floats(-3.0, 3.0)))
def test_exp_log_round_trip(v):
    v = v[np.linalg.norm(v, axis=-1) < np.pi - 1e-3]
    q = R.quat_exp(v)
    np.testing.assert_allclose(R.quat_log(q), v, atol=1e-9)
    np.testing.assert_allclose(R.quat_angle(q), np.linalg.norm(v, axis=-1), atol=1e-9)


@pytest.mark.parametrize("order", ORDERS)
def test_euler_is_intrinsic_in_channel_order(order):
    angles = np.array([0.3, -0.7, 1.1])
    expected = (
        ELEMENTARY[order[0]](angles[0]) @ ELEMENTARY[order[1]](angles[1]) @ ELEMENTARY[order[2]](angles[2])
    )
    got = R.quat_to_matrix(R.quat_from_euler(angles, order))
    np.testing.assert_allclose(got, expected, atol=1e-12)


@pytest.mark.parametrize("order", ORDERS)
@settings(max_examples=25)
@given(q=unit_quats(6))
def test_euler_round_trip_any_order(order, q):
    e = R.quat_to_euler(q, order, degrees=True)
    back = R.quat_from_euler(e, order, degrees=True)
    assert np.all(R.quat_angle(q, back) < 1e-6)


def test_euler_round_trip_at_gimbal_lock():
    q = R.quat_from_euler([[0.4, np.pi / 2, -0.2], [1.0, -np.pi / 2, 0.5]], "ZYX")
    back = R.quat_from_euler(R.quat_to_euler(q, "ZYX"), "ZYX")
    assert np.all(R.quat_angle(q, back) < 1e-6)


@given(unit_quats(6), unit_quats(6), st.floats(0, 1))
def test_slerp_moves_at_constant_rate_on_the_short_arc(a, b, t):
    total = R.quat_angle(a, b)
    mid = R.quat_slerp(a, b, t)
    np.testing.assert_allclose(R.quat_angle(a, mid), t * total, atol=1e-6)
    np.testing.assert_allclose(R.quat_angle(mid, b), (1 - t) * total, atol=1e-6)
    assert np.all(total <= np.pi + 1e-9)


def test_slerp_endpoints_and_broadcasting():
    a = R.quat_exp(np.zeros((5, 1, 3)))
    b = R.quat_exp(np.tile([0, 0, 1.0], (3, 1)))
    out = R.quat_slerp(a, b, np.linspace(0, 1, 3))
    assert out.shape == (5, 3, 4)
    np.testing.assert_allclose(R.quat_angle(out[0, 0]), 0.0, atol=1e-12)
    np.testing.assert_allclose(R.quat_angle(out[0, 2]), 1.0, atol=1e-12)


@given(unit_quats(6), unit_quats(6))
def test_geodesic_angle_is_symmetric_and_sign_blind(a, b):
    np.testing.assert_allclose(R.quat_angle(a, b), R.quat_angle(b, a), atol=1e-9)
    np.testing.assert_allclose(R.quat_angle(a, -b), R.quat_angle(a, b), atol=1e-9)
    rel = R.quat_mul(R.quat_conj(a), b)
    np.testing.assert_allclose(R.quat_angle(a, b), np.linalg.norm(R.quat_log(rel), axis=-1), atol=1e-6)


@given(
    arrays(np.float64, (6, 3), elements=st.floats(-1, 1)),
    arrays(np.float64, (6, 3), elements=st.floats(-1, 1)),
)
def test_between_takes_u_onto_v(u, v):
    keep = (np.linalg.norm(u, axis=-1) > 1e-2) & (np.linalg.norm(v, axis=-1) > 1e-2)
    u, v = u[keep], v[keep]
    q = R.quat_between(u, v)
    uu = u / np.linalg.norm(u, axis=-1, keepdims=True)
    vv = v / np.linalg.norm(v, axis=-1, keepdims=True)
    np.testing.assert_allclose(R.quat_apply(q, uu), vv, atol=1e-7)
    # shortest arc: the angle is the angle between the directions
    cos = np.clip(np.sum(uu * vv, axis=-1), -1, 1)
    np.testing.assert_allclose(R.quat_angle(q), np.arccos(cos), atol=1e-6)


def test_between_opposite_directions():
    q = R.quat_between([[1.0, 0, 0], [0, 0, 2.0]], [[-1.0, 0, 0], [0, 0, -1.0]])
    np.testing.assert_allclose(
        R.quat_apply(q, [[1.0, 0, 0], [0, 0, 1.0]]), [[-1, 0, 0], [0, 0, -1]], atol=1e-12
    )


def test_between_mixes_parallel_and_general_rows():
    u = np.array([[1.0, 0, 0], [0, 3.0, 0], [0.3, -0.2, 0.9], [0, 0, 1.0]])
    v = np.array([[-2.0, 0, 0], [0, 1.0, 0], [0.1, 0.8, -0.2], [0, 1.0, 0]])
    q = R.quat_between(u, v)
    unit = v / np.linalg.norm(v, axis=-1, keepdims=True)
    np.testing.assert_allclose(
        R.quat_apply(q, u / np.linalg.norm(u, axis=-1, keepdims=True)), unit, atol=1e-12
    )
    np.testing.assert_allclose(R.quat_angle(q), [np.pi, 0.0, R.quat_angle(q[2]), np.pi / 2], atol=1e-12)


@given(arrays(np.float64, (6, 3), elements=finite), arrays(np.float64, (6, 3), elements=finite))
def test_vec_cross_is_numpys(a, b):
    np.testing.assert_array_equal(R.vec_cross(a, b), np.cross(a, b))
    np.testing.assert_array_equal(R.vec_cross(a[:1], b), np.cross(a[:1], b))  # broadcasting


def test_bad_shapes_and_zero_norm_raise():
    with pytest.raises(ValueError, match="length 4"):
        R.quat_mul(np.zeros(3), np.zeros(4))
    with pytest.raises(ValueError, match="zero norm"):
        R.quat_normalize(np.zeros(4))
    with pytest.raises(ValueError, match="Euler order"):
        R.quat_from_euler([0, 0, 0], "ZZY")
    with pytest.raises(ValueError, match="Euler order"):
        R.quat_from_euler([0, 0, 0], "zyx")


@settings(max_examples=40, deadline=None)
@given(unit_quats(n=12), arrays(np.float64, (3, 4), elements=st.floats(0.01, 1.0)))
def test_mean_with_per_frame_weights_is_the_mean_of_each_frame(q, w):
    """Weights (k, frames): each frame's mean is the mean of that frame alone."""
    q = q.reshape(3, 4, 4)  # 3 rotations per frame, 4 frames
    batched = R.quat_mean(q, w)
    for f in range(4):
        np.testing.assert_allclose(batched[f], R.quat_mean(q[:, f], w[:, f]), atol=1e-12)


@settings(max_examples=40, deadline=None)
@given(st.integers(1, 300), st.integers(1, 3), st.integers(0, 2**32 - 1))
def test_quat_cumprod_is_the_running_product(n, width, seed):
    """Every length around the scan's block size and its multiples, with a trailing axis
    of ``width`` independent sequences: the running product taken one step at a time."""
    steps = R.quat_exp(np.random.default_rng(seed).normal(scale=0.8, size=(n, width, 3)))
    want = np.empty_like(steps)
    want[0] = steps[0]
    for k in range(1, n):
        want[k] = R.quat_mul(want[k - 1], steps[k])
    got = R.quat_cumprod(steps)
    assert got.shape == steps.shape
    assert np.max(R.quat_angle(got, want)) < 1e-12
    np.testing.assert_allclose(np.linalg.norm(got, axis=-1), 1.0, atol=1e-15)


#: leading shapes that broadcast together, including size-1 and missing axes
_BROADCASTING = st.sampled_from(
    [
        ((37,), (37,)),
        ((37, 5), (37, 5)),
        ((37, 1), (1, 5)),
        ((1, 5), (37, 5)),
        ((5,), (37, 5)),
        ((), (37, 2)),
        ((37, 2, 3), (2, 3)),
        ((0, 3), (0, 3)),
    ]
)


@settings(max_examples=60, deadline=None)
@given(_BROADCASTING, st.integers(1, 40), st.integers(0, 2**32 - 1))
def test_products_in_blocks_equal_the_whole_array_products(shapes, block, seed):
    """The products (and slerp, exp and log) run over slices of the first axis once an array holds more than
    :data:`R.BLOCK` elements; with a small block every shape takes that path, and the
    result is the whole-array product bit for bit (the same operations on each element)."""
    sa, sb = shapes
    rng = np.random.default_rng(seed)
    a, b = rng.normal(size=(*sa, 4)), rng.normal(size=(*sb, 4))
    va, vb = rng.normal(size=(*sa, 3)), rng.normal(size=(*sb, 3))
    ua, ub = a / np.linalg.norm(a, axis=-1, keepdims=True), b / np.linalg.norm(b, axis=-1, keepdims=True)
    t = rng.uniform(size=np.broadcast_shapes(sa, sb))

    def products():
        return (
            R.quat_mul(a, b),
            R.quat_apply(a, vb),
            R.vec_cross(va, vb),
            R.quat_slerp(ua, ub, t),
            R.quat_exp(va),
            R.quat_log(ua),
        )

    whole = products()
    saved = R.BLOCK
    R.BLOCK = block
    try:
        blocked = products()
    finally:
        R.BLOCK = saved
    for w, g in zip(whole, blocked, strict=True):
        assert g.shape == w.shape
        np.testing.assert_array_equal(g, w)
    # and the whole-array product is the definition, written per element
    if a.size and b.size:
        x, y = np.broadcast_arrays(a, b)
        i = np.unravel_index(rng.integers(x[..., 0].size), x.shape[:-1])
        aw, ax, ay, az = x[i]
        bw, bx, by, bz = y[i]
        want = [
            aw * bw - ax * bx - ay * by - az * bz,
            aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw,
        ]
        np.testing.assert_allclose(whole[0][i], want, rtol=1e-15, atol=1e-15)


@given(
    st.integers(1, 7),
    st.sampled_from([(), (1,), (9,), (4, 3)]),
    st.sampled_from(["contiguous", "sliced", "transposed"]),
    st.integers(0, 2**32 - 1),
)
def test_vec_dot_and_norm_are_numpys_bit_for_bit(width, lead, layout, seed):
    rng = np.random.default_rng(seed)
    scale = 10.0 ** rng.integers(-8, 9, size=(*lead, width + 1))
    x = rng.normal(size=(*lead, width + 1)) * scale
    y = rng.normal(size=(*lead, width + 1))
    if layout == "sliced":  # a strided view, as q[..., 1:] is
        x, y = x[..., 1:], y[..., 1:]
    else:
        x, y = x[..., :width], y[..., :width]
        if layout == "transposed" and x.ndim > 1:
            x, y = np.asfortranarray(x), np.asfortranarray(y)
    np.testing.assert_array_equal(R.vec_dot(x, y), np.sum(x * y, axis=-1))
    np.testing.assert_array_equal(R.vec_norm(x), np.linalg.norm(x, axis=-1))
    np.testing.assert_array_equal(R.vec_norm(x, keepdims=True), np.linalg.norm(x, axis=-1, keepdims=True))
    if lead:  # broadcasting
        np.testing.assert_array_equal(R.vec_dot(x[:1], y), np.sum(x[:1] * y, axis=-1))


def test_vec_dot_known_answers_and_refusals():
    assert R.vec_dot([1.0, 2.0, 3.0], [4.0, -5.0, 6.0]) == 12.0
    assert R.vec_norm([3.0, 4.0]) == 5.0
    np.testing.assert_array_equal(R.vec_norm([[3.0, 4.0, 12.0]], keepdims=True), [[13.0]])
    with pytest.raises(ValueError, match="components"):
        R.vec_dot(np.zeros(3), np.zeros(4))
    with pytest.raises(ValueError, match="components"):
        R.vec_dot(np.zeros(8), np.zeros(8))


# The conversions are written by hand (no scipy.spatial at import); scipy's Rotation, the
# reference they were written against, checks them here.
def _scipy_rotation(q):
    return Rotation.from_quat(np.asarray(q).reshape(-1, 4), scalar_first=True)


@settings(max_examples=60)
@given(unit_quats(16))
def test_matrix_conversions_are_scipys(q):
    m = _scipy_rotation(q).as_matrix()
    np.testing.assert_allclose(R.quat_to_matrix(q), m, rtol=0, atol=2e-15)
    np.testing.assert_allclose(R.quat_to_matrix(3.0 * q), m, rtol=0, atol=2e-15)  # normalised first
    want = R.quat_canonical(Rotation.from_matrix(m).as_quat(scalar_first=True))
    np.testing.assert_allclose(R.matrix_to_quat(m), want, rtol=0, atol=2e-15)
    assert np.all(R.matrix_to_quat(m)[:, 0] >= 0)


@settings(max_examples=30)
@given(unit_quats(8), st.integers(0, 2**32 - 1))
def test_a_nearly_orthogonal_matrix_is_orthogonalised_as_scipy_does(q, seed):
    m = _scipy_rotation(q).as_matrix() + np.random.default_rng(seed).normal(scale=1e-5, size=(8, 3, 3))
    want = R.quat_canonical(Rotation.from_matrix(m).as_quat(scalar_first=True))
    np.testing.assert_allclose(R.matrix_to_quat(m), want, rtol=0, atol=1e-14)


def test_matrix_to_quat_known_answers_and_refusals():
    quarter_z = [[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]]
    np.testing.assert_allclose(R.matrix_to_quat(quarter_z), [np.sqrt(0.5), 0, 0, np.sqrt(0.5)], atol=1e-15)
    half_x = np.diag([1.0, -1.0, -1.0])  # w = 0: taken from the x diagonal
    np.testing.assert_allclose(R.matrix_to_quat(half_x), [0, 1, 0, 0], atol=1e-15)
    with pytest.raises(ValueError, match="determinant"):
        R.matrix_to_quat(np.diag([1.0, 1.0, -1.0]))  # a reflection
    with pytest.raises(ValueError, match="determinant"):
        R.matrix_to_quat(np.zeros((2, 3, 3)))
    with pytest.raises(ValueError, match="3, 3"):
        R.matrix_to_quat(np.eye(4))


@pytest.mark.parametrize("order", ORDERS)
@pytest.mark.filterwarnings("ignore:Gimbal lock detected")
@settings(max_examples=40)
@given(q=unit_quats(12))
def test_euler_conversions_are_scipys(order, q):

    e = R.quat_to_euler(q, order)
    assert np.all(np.abs(e) <= np.pi)
    turns = (e - _scipy_rotation(q).as_euler(order)) / (2 * np.pi)  # −π and π are one angle
    np.testing.assert_allclose(turns, np.round(turns), rtol=0, atol=1e-12)
    middle = e[:, 1]
    assert np.all(np.abs(middle) <= np.pi / 2 + 1e-12) if order[0] != order[2] else np.all(middle >= 0)
    want = Rotation.from_euler(order, e).as_quat(scalar_first=True)
    np.testing.assert_allclose(
        R.quat_canonical(R.quat_from_euler(e, order)), R.quat_canonical(want), atol=1e-15
    )
    np.testing.assert_allclose(R.quat_to_euler(q, order, degrees=True), np.degrees(e), rtol=0, atol=1e-10)


@pytest.mark.parametrize("order", ORDERS)
@pytest.mark.parametrize("lock", [0.0, np.pi, np.pi / 2, -np.pi / 2])
def test_euler_at_gimbal_lock_sets_the_last_angle_to_zero(order, lock):
    proper = order[0] == order[2]
    if proper != (lock in (0.0, np.pi)):
        return  # a proper order locks at 0 and π, the others at ±π/2
    q = R.quat_from_euler([[0.4, lock, -0.2], [-2.5, lock, 1.0]], order)
    e = R.quat_to_euler(q, order)
    np.testing.assert_array_equal(e[:, 2], 0.0)
    assert np.all(R.quat_angle(R.quat_from_euler(e, order), q) < 1e-12)


@pytest.mark.parametrize("axis", ["X", "Y", "Z"])
def test_quat_about_axis_is_the_elementary_rotation(axis):
    angles = np.array([[0.3, -1.2], [2.0, np.pi]])
    q = R.quat_about_axis(axis, angles)
    assert q.shape == (2, 2, 4)
    np.testing.assert_allclose(R.quat_to_matrix(q[0, 0]), ELEMENTARY[axis](0.3), atol=1e-15)
    np.testing.assert_allclose(R.quat_angle(q), np.abs(angles), atol=1e-15)
    assert R.quat_about_axis(axis, 0.5).shape == (4,)


TAIT_BRYAN = ORDERS[:6]


def test_a_turn_through_the_lock_unwraps_to_a_steady_angle():
    """A steady turn about X: in ZXY (middle X) the decomposition bounces at ±90° with the
    other two angles jumping 180°; unwrapped, X climbs steadily past 90° and the others
    stay at 0."""
    t = np.linspace(0.0, 1.9 * np.pi, 200)
    q = R.quat_about_axis("X", t)
    e = R.quat_to_euler(q, "ZXY")
    assert np.abs(np.diff(e, axis=0)).max() > 3  # the raw angles jump
    u = R.unwrap_euler(e)
    np.testing.assert_allclose(u[:, 1], t, atol=1e-9)
    np.testing.assert_allclose(u[:, [0, 2]], 0.0, atol=1e-9)


@st.composite
def smooth_walks(draw, n: int = 60):
    """A smooth random rotation path: steps of at most ~0.1 rad from a random start."""
    start = draw(unit_quats(1))
    steps = draw(arrays(np.float64, (n, 3), elements=st.floats(-0.06, 0.06)))
    return R.quat_mul(start, R.quat_cumprod(R.quat_exp(steps)))


#: a walk that starts exactly at gimbal lock of XYZ (Y = 90°) and creeps away from it
_CREEP = np.tile([-2.6e-9, 1e-9, 0.0], (60, 1))
_AT_LOCK = R.quat_mul([0.5, 0.5, 0.5, 0.5], R.quat_cumprod(R.quat_exp(_CREEP)))


@given(smooth_walks(), st.sampled_from(TAIT_BRYAN), st.integers(1, 59))
@example(_AT_LOCK, "XYZ", 1)
@settings(deadline=None, max_examples=60)
def test_unwrapped_angles_are_the_same_rotations_and_do_not_jump(q, order, cut):
    e = R.quat_to_euler(q, order, degrees=True)
    u = R.unwrap_euler(e, degrees=True)
    # the same rotations as the raw angles (which are q within the decomposition's own
    # accuracy, ~1e-7 rad next to gimbal lock: test_euler_round_trip_any_order)
    raw_q = R.quat_from_euler(e, order, degrees=True)
    assert np.all(R.quat_angle(R.quat_from_euler(u, order, degrees=True), raw_q) < 1e-9)
    assert np.all(R.quat_angle(raw_q, q) < 1e-6)
    # never a larger step between frames than the raw angles' (taken modulo whole turns)
    raw = np.abs((np.diff(e, axis=0) + 180) % 360 - 180).sum(axis=-1)
    assert np.all(np.abs(np.diff(u, axis=0)).sum(axis=-1) <= raw + 1e-6)
    # written in two blocks, the second continued from the first's last frame: the same angles
    first = R.unwrap_euler(e[:cut], degrees=True)
    np.testing.assert_allclose(
        np.concatenate([first, R.unwrap_euler(e[cut:], first[-1], degrees=True)]), u, atol=1e-9
    )


@settings(max_examples=60, deadline=None)
@given(unit_quats(n=9), st.randoms(use_true_random=False))
def test_mean_of_spread_rotations_is_the_same_in_any_order_and_sign(q, rnd):
    """Rotations spread over any range: their mean is the same rotation whatever order
    they come in and whichever of each one's two quaternions is given."""
    order = list(range(len(q)))
    rnd.shuffle(order)
    signs = np.array([rnd.choice([-1.0, 1.0]) for _ in order])[:, None]
    a, b = R.quat_mean_spread(q), R.quat_mean_spread(q[order] * signs)
    # a tie of the two largest eigenvalues has no one mean: skip those draws
    ev = np.linalg.eigvalsh(q.T @ q)
    if ev[-1] - ev[-2] > 1e-6:
        assert abs(float(np.dot(a, b))) > 1 - 1e-9


@settings(max_examples=60, deadline=None)
@given(unit_quats(n=1), arrays(np.float64, (4, 3), elements=st.floats(-0.9, 0.9)))
def test_mean_of_rotations_about_a_centre_in_pairs_is_the_centre(centre, v):
    """Rotations turned from c by ±v_i (up to 89° each way; beyond 90° the centre is no
    longer the nearest to them all), given with mixed signs, average to c."""
    c = centre[0]
    turns = np.concatenate([R.quat_exp(v / 2), R.quat_exp(-v / 2)])
    m = R.quat_mean_spread(R.quat_mul(c, turns) * np.array([[1], [-1]] * 4))
    assert abs(float(np.dot(m, c))) > 1 - 1e-9


@pytest.mark.parametrize("q", [np.zeros((0, 4)), np.array([[1.0, 0, 0, 0], [np.nan, 0, 0, 1]])])
def test_no_mean_of_no_rotations_or_of_garbage(q):
    """An empty set has no mean, nor has a set with a non-finite quaternion: refused, not
    a made-up rotation."""
    with pytest.raises(ValueError, match="no "):
        R.quat_mean_spread(q)
