"""Tests of ratmotion.motions.quaternion against independent computations."""

from __future__ import annotations

from math import comb

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from ratmotion.errors import InvalidInputError
from ratmotion.motions.quaternion import (
    align_signs,
    bezier_control_matrices,
    bezier_motion_matrices,
    h_matrix,
    motion_matrix,
    normalize_quaternions,
    quat_conjugate,
    quat_minus,
    quat_multiply,
    quat_plus,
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
