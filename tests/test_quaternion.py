"""Tests of ratmotion.motions.quaternion against independent computations."""

from __future__ import annotations

import math
from fractions import Fraction
from math import comb

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from ratmotion.errors import InvalidInputError
from ratmotion.motions.quaternion import (
    align_signs,
    arc_angle,
    bezier_control_matrices,
    bezier_motion_matrices,
    h_matrix,
    motion_matrix,
    normalize_quaternions,
    quat_conjugate,
    quat_minus,
    quat_multiply,
    quat_plus,
    quaternion_to_matrix,
    rotation_angle,
    rotation_numerator,
    split_small_steps,
    weight_first_to_last,
    weight_last_to_first,
)


def hamilton(a, b):
    """Naive Hamilton product, scalar last, one pair at a time (reference)."""
    x1, y1, z1, w1 = a
    x2, y2, z2, w2 = b
    return np.array(
        [
            w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
            w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2,
            w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2,
            w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2,
        ]
    )


def bernstein(n, i, t):
    return comb(n, i) * t**i * (1 - t) ** (n - i)


def de_casteljau(ctrl, t):
    pts = [np.asarray(c, dtype=float) for c in ctrl]
    while len(pts) > 1:
        pts = [(1 - t) * a + t * b for a, b in zip(pts[:-1], pts[1:])]
    return pts[0]


quats = st.lists(st.floats(-2, 2), min_size=4, max_size=4).filter(
    lambda v: np.linalg.norm(v) > 1e-3
)


def test_plus_minus_are_multiplication_matrices():
    rng = np.random.default_rng(1)
    for _ in range(20):
        q, p = rng.normal(size=4), rng.normal(size=4)
        conj = np.array([-q[0], -q[1], -q[2], q[3]])
        assert np.allclose(quat_plus(q) @ p, hamilton(q, p), atol=1e-14)
        assert np.allclose(quat_minus(q) @ p, hamilton(p, conj), atol=1e-14)
        assert np.allclose(quat_multiply(q, p), hamilton(q, p), atol=1e-14)
        assert np.allclose(quat_conjugate(q), conj)


def test_h_matrix_against_scipy_rotation():
    q = Rotation.random(200, random_state=3).as_quat()
    h = h_matrix(q)
    r = Rotation.from_quat(q).as_matrix()
    assert h.shape == (200, 4, 4)
    assert np.allclose(h[:, :3, :3], r, atol=1e-14)
    assert np.allclose(h[:, 3, 3], 1.0, atol=1e-14)
    assert np.allclose(h[:, 3, :3], 0.0, atol=1e-14)
    assert np.allclose(h[:, :3, 3], 0.0, atol=1e-14)
    # homogeneous: H(v q) = v^2 H(q)
    v = np.linspace(0.3, 3.0, 200)
    assert np.allclose(h_matrix(v[:, None] * q), v[:, None, None] ** 2 * h, atol=1e-13)
    assert np.allclose(rotation_numerator(q), r, atol=1e-14)


@settings(deadline=None, max_examples=40)
@given(quats, st.lists(st.floats(-5, 5), min_size=3, max_size=3))
def test_h_matrix_rotates_points_as_sandwich(q, x):
    q = np.array(q)
    # H(Q) p = Q p Q* for weight-last p = (x, 1)
    p = np.array([*x, 1.0])
    sandwich = hamilton(hamilton(q, p), np.array([-q[0], -q[1], -q[2], q[3]]))
    assert np.allclose(h_matrix(q) @ p, sandwich, atol=1e-12 * (1 + np.abs(sandwich).max()))


def test_weight_first_conversion():
    q = Rotation.random(10, random_state=4).as_quat() * 1.7
    h = h_matrix(q)
    m = weight_last_to_first(h)
    x = np.random.default_rng(5).normal(size=(10, 3))
    img = np.einsum("nij,nj->ni", m, np.c_[np.ones(10), x])
    r = Rotation.from_quat(q).as_matrix()
    assert np.allclose(img[:, 0], 1.7**2)
    assert np.allclose(img[:, 1:] / img[:, :1], np.einsum("nij,nj->ni", r, x), atol=1e-13)
    assert np.array_equal(weight_first_to_last(m), h)


@settings(deadline=None, max_examples=30)
@given(quats, st.lists(st.floats(-3, 3), min_size=3, max_size=3))
def test_motion_matrix_translates_by_p(q, p):
    q = np.array(q)
    qd = 0.5 * hamilton(np.array([*p, 0.0]), q)
    m = motion_matrix(q, qd)
    n = m / m[0, 0]
    assert np.allclose(n[1:, 0], p, atol=1e-12 * (1 + np.abs(p).max()))
    assert np.allclose(n[1:, 1:], Rotation.from_quat(q).as_matrix(), atol=1e-12)
    assert np.all(n[0, 1:] == 0.0)


@settings(deadline=None, max_examples=30)
@given(
    st.integers(1, 4),
    st.integers(0, 2**31 - 1),
    st.floats(0.0, 1.0),
)
def test_eq11_control_matrices_against_direct_product(n, seed, t):
    rng = np.random.default_rng(seed)
    qb = rng.normal(size=(n + 1, 4))
    h = bezier_control_matrices(qb, weight_first=False)
    assert h.shape == (2 * n + 1, 4, 4)
    q_t = de_casteljau(qb, t)
    direct = h_matrix(q_t)
    via = sum(bernstein(2 * n, k, t) * h[k] for k in range(2 * n + 1))
    assert np.allclose(via, direct, atol=1e-12 * (1 + np.abs(direct).max()))
    # eq. 11 term by term for one k
    k = n
    hk = sum(
        comb(n, i) * comb(n, k - i) * quat_plus(qb[i]) @ quat_minus(qb[k - i])
        for i in range(max(0, k - n), min(n, k) + 1)
    ) / comb(2 * n, k)
    assert np.allclose(h[k], hk, atol=1e-13)
    # weight-first form and the spatial version
    assert np.allclose(bezier_control_matrices(qb), weight_last_to_first(h), atol=1e-13)
    qd = rng.normal(size=(n + 1, 4))
    mk = bezier_motion_matrices(qb, qd)
    direct_m = motion_matrix(q_t, de_casteljau(qd, t))
    via_m = sum(bernstein(2 * n, k, t) * mk[k] for k in range(2 * n + 1))
    assert np.allclose(via_m, direct_m, atol=1e-12 * (1 + np.abs(direct_m).max()))


def test_control_matrices_vectorized_over_segments():
    rng = np.random.default_rng(7)
    qb = rng.normal(size=(5, 3, 4, 4))  # (5, 3) batches of cubic Bezier quaternions
    out = bezier_control_matrices(qb)
    assert out.shape == (5, 3, 7, 4, 4)
    assert np.allclose(out[2, 1], bezier_control_matrices(qb[2, 1]))


def test_align_signs():
    rng = np.random.default_rng(8)
    q = Rotation.random(50, random_state=9).as_quat() * rng.choice([-1, 1], size=(50, 1))
    a = align_signs(q)
    assert np.all(np.sum(a[:-1] * a[1:], axis=1) >= 0)
    assert np.array_equal(a[0], q[0])
    # each entry is +-q_i (same rotation); reference loop
    ref = q.copy()
    for i in range(1, len(ref)):
        if ref[i - 1] @ ref[i] < 0:
            ref[i] = -ref[i]
    assert np.array_equal(a, ref)


def test_split_small_steps():
    q0 = np.array([0.0, 0.0, 0.0, 1.0])
    q1 = np.array([1.0, 0.0, 0.0, 0.0])  # half turn about x: dot 0
    q2 = Rotation.from_rotvec([np.pi + 0.3, 0, 0]).as_quat()
    q = align_signs(np.array([q0, q1, q2]))
    t = np.array([0.0, 1.0, 3.0])
    p = np.array([[0.0, 0, 0], [2, 0, 0], [2, 2, 0]])
    qs, ts, ps, ins = split_small_steps(q, t, p)
    assert np.array_equal(ins, [False, True, False, False])
    assert np.allclose(ts, [0.0, 0.5, 1.0, 3.0])
    assert np.allclose(ps[1], [1.0, 0, 0])
    assert np.allclose(np.linalg.norm(qs, axis=1), 1.0)
    assert np.all(np.sum(qs[:-1] * qs[1:], axis=1) >= np.cos(np.pi / 4) - 1e-12)
    # the inserted orientation is the half-way rotation (slerp midpoint)
    mid = Rotation.from_quat(q0) * Rotation.from_rotvec([np.pi / 2, 0, 0])
    assert np.allclose(Rotation.from_quat(qs[1]).as_matrix(), mid.as_matrix(), atol=1e-12)
    assert np.array_equal(qs[~ins], q)


def test_normalize_quaternions():
    q = np.array([[0.0, 0, 0, 1 + 5e-7], [0.6, 0, 0, 0.8]])
    u, changed = normalize_quaternions(q)
    assert np.allclose(np.linalg.norm(u, axis=1), 1.0, atol=1e-15)
    assert changed.tolist() == [True, False]
    with pytest.raises(InvalidInputError, match=r"quaternions\[1\].*non-unit"):
        normalize_quaternions([[0, 0, 0, 1.0], [0, 0, 0, 1.001]])
    with pytest.raises(InvalidInputError, match=r"q\[0\].*zero"):
        normalize_quaternions([[0, 0, 0, 0.0]], name="q")
    with pytest.raises(InvalidInputError, match=r"\[2\].*non-finite"):
        normalize_quaternions([[0, 0, 0, 1.0]] * 2 + [[np.nan, 0, 0, 1.0]])
    with pytest.raises(InvalidInputError, match="shape"):
        normalize_quaternions([0, 0, 0, 1.0])


# ---------------------------------------------------------------------------------------------
# the one rotation matrix, rotation angle and sign alignment


def exact_matrix(q):
    """R(q / |q|) in exact rational arithmetic from the float entries of ``q`` (reference)."""
    x, y, z, w = (Fraction(float(v)) for v in q)
    n = x * x + y * y + z * z + w * w
    r = [
        [w * w + x * x - y * y - z * z, 2 * (x * y - z * w), 2 * (x * z + y * w)],
        [2 * (x * y + z * w), w * w - x * x + y * y - z * z, 2 * (y * z - x * w)],
        [2 * (x * z - y * w), 2 * (y * z + x * w), w * w - x * x - y * y + z * z],
    ]
    return [[e / n for e in row] for row in r]


def exact_matrix_angle(qa, qb):
    """Angle of R_a^T R_b from the matrices: ``arccos((trace - 1) / 2)`` with the trace exact.

    ``c = (trace - 1) / 2`` is an exact rational; the angle is evaluated through the half-angle
    identities ``1 - c = 2 sin^2(theta / 2)`` (for ``c >= 0``) and ``1 + c = 2 cos^2(theta / 2)``
    (for ``c < 0``), whose float arguments are correctly rounded, so the result is accurate to a
    few ulps at every angle (a float ``arccos`` of the trace loses half the digits near 0 and
    near pi).
    """
    a, b = exact_matrix(qa), exact_matrix(qb)
    c = (sum(a[i][j] * b[i][j] for i in range(3) for j in range(3)) - 1) / 2
    if c >= 0:
        return 2.0 * math.asin(math.sqrt(float((1 - c) / 2)))
    return math.pi - 2.0 * math.asin(math.sqrt(float((1 + c) / 2)))


def exact_vector_angle(a, b):
    """``atan2(|a ^ b|, a . b)`` with ``|a|^2 |b|^2 - (a . b)^2`` and ``a . b`` exact (reference)."""
    fa = [Fraction(float(v)) for v in a]
    fb = [Fraction(float(v)) for v in b]
    dot = sum(x * y for x, y in zip(fa, fb))
    wedge2 = sum(x * x for x in fa) * sum(y * y for y in fb) - dot * dot
    return math.atan2(math.sqrt(float(wedge2)), float(dot))


def turned(q, axis, angle):
    """Unit ``q`` composed with the rotation by ``angle`` about ``axis`` (naive product)."""
    axis = np.asarray(axis, float) / np.linalg.norm(axis)
    step = np.array([*(np.sin(angle / 2) * axis), np.cos(angle / 2)])
    out = hamilton(np.asarray(q, float), step)
    return out / np.linalg.norm(out)


def unit(v):
    v = np.asarray(v, float)
    return v / np.linalg.norm(v)


axes = st.lists(st.floats(-1, 1), min_size=3, max_size=3).filter(
    lambda v: np.linalg.norm(v) > 1e-3
)
# rotation angles from 1e-10 to pi, dense near 0 and near pi
angles = st.one_of(
    st.floats(-10.0, 0.5).map(lambda e: 10.0**e),
    st.floats(-10.0, -1.0).map(lambda e: math.pi - 10.0**e),
    st.just(math.pi),
)


@settings(deadline=None, max_examples=50)
@given(quats, st.floats(-3, 3))
def test_quaternion_to_matrix_matches_scipy_and_is_homogeneous(q, lead):
    q = np.array(q)
    r = quaternion_to_matrix(q)
    assert r.shape == (3, 3)
    assert np.allclose(r, Rotation.from_quat(q).as_matrix(), atol=1e-13)
    assert np.allclose(r, np.array(exact_matrix(q), dtype=float), atol=1e-15)
    if abs(lead) > 1e-3:  # any nonzero multiple is the same rotation
        assert np.allclose(quaternion_to_matrix(lead * q), r, atol=1e-13)


@settings(deadline=None, max_examples=50)
@given(quats, st.lists(st.floats(-5, 5), min_size=3, max_size=3))
def test_quaternion_to_matrix_rotates_as_sandwich(q, x):
    q = unit(q)
    want = hamilton(hamilton(q, np.array([*x, 0.0])), np.array([-q[0], -q[1], -q[2], q[3]]))
    got = quaternion_to_matrix(q) @ np.array(x)
    assert np.allclose(got, want[:3], atol=1e-13 * (1 + np.abs(x).max()))
    assert abs(want[3]) <= 1e-13 * (1 + np.abs(x).max())


def test_quaternion_to_matrix_vectorized_and_checked():
    rng = np.random.default_rng(21)
    q = rng.normal(size=(2, 3, 4))
    r = quaternion_to_matrix(q)
    assert r.shape == (2, 3, 3, 3)
    want = Rotation.from_quat(q.reshape(-1, 4)).as_matrix().reshape(2, 3, 3, 3)
    assert np.allclose(r, want, atol=1e-13)
    assert np.allclose(r @ np.swapaxes(r, -1, -2), np.eye(3), atol=1e-13)
    assert np.allclose(np.linalg.det(r), 1.0, atol=1e-13)
    q[1, 2] = 0.0
    with pytest.raises(InvalidInputError, match=r"displacements\[1, 2\]: zero quaternion"):
        quaternion_to_matrix(q, "displacements")
    with pytest.raises(InvalidInputError, match=r"q: expected shape \(\.\.\., 4\)"):
        quaternion_to_matrix(np.ones((2, 3)))


def test_one_rotation_matrix_everywhere():
    """The other public entry points return quaternion_to_matrix's matrices exactly."""
    from ratmotion.geometry.solids import pose_matrix
    from ratmotion.motions.fourbar import quat_to_matrix
    from ratmotion.motions.spatial import pose_to_matrix

    q = Rotation.random(6, random_state=22).as_quat()
    r = quaternion_to_matrix(q)
    assert np.array_equal(quat_to_matrix(q), r)
    assert np.allclose(rotation_numerator(3.0 * q), 9.0 * r, atol=1e-13)
    poses = np.column_stack([np.arange(18.0).reshape(6, 3), q])
    m = pose_to_matrix(poses)
    assert np.array_equal(m[:, 1:, 1:], r)
    assert np.array_equal(m[:, 0], np.tile([1.0, 0.0, 0.0, 0.0], (6, 1)))
    assert np.array_equal(m[:, 1:, 0], poses[:, :3])
    for i in range(6):
        assert np.array_equal(pose_matrix(poses[i]), m[i])


@settings(deadline=None, max_examples=50)
@given(quats, axes, angles)
def test_rotation_angle_against_exact_matrix_angle(q, axis, angle):
    qa = unit(q)
    qb = turned(qa, axis, angle)
    ref = exact_matrix_angle(qa, qb)
    got = float(rotation_angle(qa, qb))
    # accurate relative to the angle at tiny angles, to rounding near pi
    assert abs(got - ref) <= 1e-9 * ref + 4e-15
    # q and -q are one rotation; the angle is symmetric
    for a, b in ((qa, -qb), (-qa, qb), (-qa, -qb), (qb, qa)):
        assert float(rotation_angle(a, b)) == got
    # homogeneous quaternions: a nonzero multiple is the same rotation
    assert abs(float(rotation_angle(3.0 * qa, -0.25 * qb)) - ref) <= 1e-9 * ref + 4e-15


def test_rotation_angle_against_scipy_magnitude_and_vectorized():
    qa = Rotation.random(40, random_state=23).as_quat()
    qb = Rotation.random(30, random_state=24).as_quat()
    got = rotation_angle(qa[:, None, :], qb[None, :, :])
    assert got.shape == (40, 30)
    ra, rb = Rotation.from_quat(qa), Rotation.from_quat(qb)
    for i in (0, 17, 39):
        want = (ra[i].inv() * rb).magnitude()
        assert np.allclose(got[i], want, rtol=1e-12, atol=1e-14)
    assert np.all((got >= 0.0) & (got <= np.pi))
    assert np.array_equal(rotation_angle(qa, qa), np.zeros(40))
    # exact half turns: 4 atan2(x, x) is pi to the last bit
    half = np.array([[1.0, 0.0, 0.0, 0.0], [0.0, 0.0, 1.0, 0.0]])
    assert np.array_equal(rotation_angle([0.0, 0.0, 0.0, 1.0], half), [np.pi, np.pi])
    with pytest.raises(InvalidInputError, match=r"qb\[1\]: zero quaternion"):
        rotation_angle(qa[:2], [[0.0, 0.0, 0.0, 1.0], [0.0, 0.0, 0.0, 0.0]])
    with pytest.raises(InvalidInputError, match=r"qa: expected shape"):
        rotation_angle([1.0, 0.0, 0.0], [0.0, 0.0, 0.0, 1.0])


@pytest.mark.parametrize("seed", range(8))
def test_atan2_form_is_accurate_where_arccos_is_not(seed):
    rng = np.random.default_rng(seed)
    qa = Rotation.random(random_state=seed).as_quat()
    angle = 1e-9
    qb = turned(qa, rng.normal(size=3), angle)
    ref = exact_matrix_angle(qa, qb)
    assert abs(ref - angle) <= 1e-6 * angle  # the construction itself is accurate enough
    arccos_form = 2.0 * np.arccos(min(1.0, abs(float(np.dot(qa, qb)))))
    atan2_form = float(rotation_angle(qa, qb))
    # q_a . q_b = cos(angle / 2) rounds to 1 or to 1 - k eps / 2: 2 arccos gives 0 or >= 3e-8
    assert abs(arccos_form - ref) > 1e-9 * ref
    assert abs(atan2_form - ref) < 1e-6 * ref
    assert abs(atan2_form - ref) < 1e-9 * ref  # in fact far better


@settings(deadline=None, max_examples=50)
@given(
    st.lists(st.floats(-2, 2), min_size=3, max_size=3).filter(lambda v: np.linalg.norm(v) > 1e-3),
    axes,
    angles,
    st.floats(0.1, 10.0),
)
def test_arc_angle_against_exact_wedge_and_dot(a, axis, angle, scale):
    a = unit(a)
    b = quaternion_to_matrix(turned([0.0, 0.0, 0.0, 1.0], axis, angle)) @ a
    ref = exact_vector_angle(a, b)
    got = float(arc_angle(a, scale * b))
    assert abs(got - ref) <= 1e-9 * ref + 4e-15
    assert float(arc_angle(a, b)) == float(arc_angle(b, a))


def test_arc_angle_checked():
    with pytest.raises(InvalidInputError, match=r"b\[1\]: zero vector"):
        arc_angle([1.0, 0.0, 0.0], [[0.0, 1.0, 0.0], [0.0, 0.0, 0.0]])
    with pytest.raises(InvalidInputError, match=r"lengths 3 and 4"):
        arc_angle([1.0, 0.0, 0.0], [0.0, 0.0, 0.0, 1.0])


sequences = st.integers(0, 2**31 - 1).flatmap(
    lambda seed: st.tuples(st.just(seed), st.integers(1, 30), st.integers(1, 3))
)


@settings(deadline=None, max_examples=50)
@given(sequences)
def test_align_signs_invariants(spec):
    seed, n, m = spec
    rng = np.random.default_rng(seed)
    # random walks of small and large steps, random signs, some exact repeats and negations
    q = rng.normal(size=(m, n, 4))
    q[:, 1::3] = -q[:, 0:-1:3]
    a = align_signs(q)
    assert a.shape == q.shape
    assert np.all(np.sum(a[:, :-1] * a[:, 1:], axis=-1) >= 0.0)
    same = np.all(a == q, axis=-1)
    flipped = np.all(a == -q, axis=-1)
    assert np.all(same | flipped)  # each row exactly +-its input
    assert np.all(same[:, 0])  # the first keeps its sign
    for k in range(m):  # leading axes are independent sequences
        assert np.array_equal(align_signs(q[k]), a[k])


def test_align_signs_zero_dot_keeps_relative_sign():
    """``sign(0) = 1``: after a zero dot product the running sign is kept."""
    a = np.array([0.0, 0.0, 0.0, 1.0])
    b = np.array([1.0, 0.0, 0.0, 0.0])
    out = align_signs(np.array([a, -a, b]))
    assert np.array_equal(out, [a, a, -b])
    with pytest.raises(InvalidInputError, match="expected shape"):
        align_signs([0.0, 0.0, 0.0, 1.0])
