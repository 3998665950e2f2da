"""Control structures from other forms of a planar motion (Wagner 1995, Corollary 1 / eq. 16,
eqs. 14, 15, 20) and the quasi-elliptic maps, against independent evaluations (scipy's BSpline,
numpy's polynomials, closed-form compositions of displacements)."""

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st
from scipy.interpolate import BSpline, make_interp_spline

from common import pose_matrix_eq2
from ratmotion.errors import InvalidInputError, KnotVectorError
from ratmotion.motions import control_structure as CS
from ratmotion.motions.interpolate import interpolate_classical
from ratmotion.motions.planar import (
    PlanarMotion,
    equiform_to_bv,
    image_to_matrix,
    pose_to_image,
    quasi_elliptic_distance,
)

pose_st = st.tuples(st.floats(-5, 5), st.floats(-5, 5), st.floats(-6, 6))


def rigid_part(M):
    """The normalized rotation block of matrices (..., 3, 3)."""
    return M[..., 1:, 1:] / M[..., :1, :1]


def test_bv_curve_gives_the_motion_whose_image_and_trajectories_are_eqs_20_and_15():
    rng = np.random.default_rng(3)
    k, knots = 3, np.r_[[0.0] * 4, 0.3, 0.6, [1.0] * 4]
    e = rng.normal(size=(6, 4))
    w = rng.uniform(0.5, 2.0, 6)
    m = CS.motion_from_bv_curve(k, knots, e, w)
    t = np.linspace(0, 1, 23)
    # the NURBS curve with these points and weights, evaluated by scipy (homogeneous form)
    hom = BSpline(knots, np.c_[w, w[:, None] * e], k)(t)
    e_t = hom[:, 1:] / hom[:, :1]
    assert np.allclose(equiform_to_bv(m(t)), e_t, atol=1e-12)
    # eq. 15: the trajectory of (x, y) is the parallel projection of the image curve
    x, y = 0.7, -1.3
    proj = np.c_[e_t[:, 0] + e_t[:, 3] * x - e_t[:, 2] * y, e_t[:, 1] + e_t[:, 2] * x + e_t[:, 3] * y]
    assert np.allclose(m.transform_points(t, [[x, y]])[:, 0], proj, atol=1e-12)
    # and back: the image of the motion is the curve given
    c = CS.bv_curve(m)
    assert np.allclose(c(t), e_t, atol=1e-12) and np.allclose(c.weights, w)


def test_bv_curve_of_an_interpolated_motion_lies_on_the_cylinder_eq_17():
    poses = np.array([[0, 0, 0], [1, 2, 1], [3, 1, 2.5], [4, -1, 3]])
    m, _, times = interpolate_classical(poses)
    c = CS.bv_curve(m)
    e = c(times)
    assert np.allclose(e, np.c_[poses[:, :2], np.sin(poses[:, 2]), np.cos(poses[:, 2])], atol=1e-9)
    tt = np.linspace(*m.t_range, 50)
    assert np.allclose(np.hypot(c(tt)[:, 2], c(tt)[:, 3]), 1.0, atol=1e-9)
    back = CS.motion_from_bv_curve(m.degree, m.knots, c.points, c.weights)
    assert np.allclose(back(tt), m(tt), atol=1e-9)


@settings(deadline=None, max_examples=20)
@given(seed=st.integers(0, 2**16), lr=st.integers(1, 2), lu=st.integers(1, 4), l3=st.integers(0, 2))
def test_eq16_against_scipy_evaluation_of_the_factors(seed, lr, lu, l3):
    rng = np.random.default_rng(seed)

    def spline(k, inner):
        u = np.r_[[0.0] * (k + 1), inner, [2.0] * (k + 1)]
        return u, rng.normal(size=len(u) - k - 1), k

    r0, r1 = spline(lr, [0.5]), spline(lr, [1.2])
    u1, u2 = spline(lu, [0.5, 1.5]), spline(lu, [])
    u3k = spline(l3, [0.7] if l3 else [])  # continuous factors: a motion must not jump
    u3 = (u3k[0], np.abs(u3k[1]) + 0.5, l3)  # positive coefficients: u3 > 0
    m = CS.motion_from_rotation_polynomials(r0, r1, u1, u2, u3)
    assert m.degree == max(l3 + 2 * lr, lu)
    t = np.linspace(0, 2, 31)
    R0, R1, U1, U2, U3 = (BSpline(*f)(t) for f in (r0, r1, u1, u2, u3))
    ref = np.zeros((t.size, 3, 3))
    ref[:, 0, 0] = U3 * (R0**2 + R1**2)
    ref[:, 1, 0], ref[:, 2, 0] = U1, U2
    ref[:, 1, 1] = ref[:, 2, 2] = U3 * (R0**2 - R1**2)
    ref[:, 2, 1], ref[:, 1, 2] = 2 * U3 * R0 * R1, -2 * U3 * R0 * R1
    assert np.allclose(m(t), ref, atol=1e-10 * (1 + np.abs(ref).max()))
    # a Euclidean motion: the normalized rotation block is a rotation by 2 atan2(r1, r0)
    ok = np.hypot(R0, R1) > 1e-3
    Rn = rigid_part(m(t))[ok]
    phi = 2 * np.arctan2(R1, R0)[ok]
    assert np.allclose(Rn[:, 0, 0], np.cos(phi), atol=1e-9) and np.allclose(Rn[:, 1, 0], np.sin(phi), atol=1e-9)


def test_eq16_with_u3_one_is_the_image_curve_motion_of_eq8():
    """r0 = d3, r1 = d0, u1 = 2 (d0 d1 + d2 d3), u2 = 2 (d0 d2 - d1 d3) of a cubic image curve."""
    rng = np.random.default_rng(7)
    knots = np.r_[[0.0] * 4, 0.4, [1.0] * 4]
    d = rng.normal(size=(5, 4))
    ref = PlanarMotion.from_image_curve(3, knots, d)
    tt = np.linspace(0, 1, 13)
    dd = BSpline(knots, d, 3)(tt)

    def product_spline(vals_fn):  # the degree-6 products by interpolation, C2 at 0.4 as the factors
        u = np.r_[[0.0] * 7, [0.4] * 4, [1.0] * 7]
        x = np.linspace(0, 1, len(u) - 7) * 0.999 + 0.0005
        spl = make_interp_spline(x, vals_fn(BSpline(knots, d, 3)(x)), k=6, t=u)
        return u, spl.c, 6

    d_sp = lambda i: (knots, d[:, i], 3)  # noqa: E731
    u1 = product_spline(lambda v: 2 * (v[:, 0] * v[:, 1] + v[:, 2] * v[:, 3]))
    u2 = product_spline(lambda v: 2 * (v[:, 0] * v[:, 2] - v[:, 1] * v[:, 3]))
    m = CS.motion_from_rotation_polynomials(d_sp(3), d_sp(0), u1, u2)
    assert np.allclose(m(tt), ref(tt), atol=1e-8)
    assert np.allclose(m(tt), image_to_matrix(dd), atol=1e-8)


def test_power_basis_against_numpy_polynomials():
    rng = np.random.default_rng(11)
    A = rng.normal(size=(5, 3, 3))
    A[:, 0, 1:] = 0
    A[:, 1, 1], A[:, 1, 2] = A[:, 2, 2], -A[:, 2, 1]
    A[0, 0, 0] = 10.0  # weight away from zero
    m = CS.motion_from_power_basis(A, (-0.5, 1.5))
    t = np.linspace(-0.5, 1.5, 17)
    ref = np.stack([[np.polynomial.polynomial.polyval(t, A[:, i, j]) for j in range(3)] for i in range(3)])
    assert np.allclose(m(t), np.moveaxis(ref, -1, 0), atol=1e-11)


@settings(deadline=None, max_examples=20)
@given(d=st.lists(st.floats(-3, 3), min_size=8, max_size=8), fixed=pose_st, moving=pose_st)
def test_quasi_elliptic_map_is_the_change_of_frames_in_the_image(d, fixed, moving):
    d = np.reshape(d, (2, 4))
    if np.any(d[:, 0] ** 2 + d[:, 3] ** 2 < 1e-2):
        return
    Q = CS.quasi_elliptic_map(fixed, moving)
    B, A = pose_matrix_eq2(*fixed), pose_matrix_eq2(*moving)  # eq. 2 (tests/common)
    Qd = d @ Q.T
    assert np.allclose(image_to_matrix(Qd), 16 * B @ image_to_matrix(d) @ A, atol=1e-9 * (1 + np.abs(Qd).max() ** 2))
    # a quasi-elliptic motion: it preserves the quasi-elliptic distance and the absolute line
    assert np.isclose(quasi_elliptic_distance(Qd[0], Qd[1]), quasi_elliptic_distance(d[0], d[1]), atol=1e-7)
    line = np.array([0.0, d[0, 1], d[0, 2], 0.0]) @ Q.T
    assert abs(line[0]) + abs(line[3]) <= 1e-12 * (1 + np.abs(line).max())


def test_image_product_is_the_composition_of_displacements():
    p1, p2 = np.array([1.0, -2.0, 0.7]), np.array([0.5, 3.0, -2.1])
    R1 = pose_matrix_eq2(*p1)[1:, 1:]
    x = p1[:2] + R1 @ p2[:2]  # D1 D2: first p2, then p1
    composed = pose_to_image(np.r_[x, p1[2] + p2[2]])
    got = CS.image_product(pose_to_image(p1), pose_to_image(p2))
    assert np.allclose(got, 2 * composed)  # eq. 7 images have |(d0, d3)| = 2


def test_change_frames_maps_body_points_through_both_frames():
    poses = np.array([[0, 0, 0], [1, 2, 1], [3, 1, 2.5]])
    m = interpolate_classical(poses)[0]
    fixed, moving = np.array([2.0, -1.0, 0.4]), np.array([0.3, 0.2, -1.1])
    n = CS.change_frames(m, fixed=fixed, moving=moving)
    t = np.linspace(*m.t_range, 9)
    pts = np.array([[0.5, -0.2], [1.0, 1.0]])
    A, B = pose_matrix_eq2(*moving), pose_matrix_eq2(*fixed)
    inner = pts @ A[1:, 1:].T + A[1:, 0]  # A p
    world = m.transform_points(t, inner) @ B[1:, 1:].T + B[1:, 0]
    assert np.allclose(n.transform_points(t, pts), world, atol=1e-9)
    # and in the image: the classical motion of Q d_i is the motion in the new frames
    d = pose_to_image(poses)
    Q = CS.quasi_elliptic_map(fixed, moving)
    img = PlanarMotion.from_image_curve(1, [0, 0, 1, 2, 2], d @ Q.T)
    plain = CS.change_frames(PlanarMotion.from_image_curve(1, [0, 0, 1, 2, 2], d), fixed, moving)
    tt = np.linspace(0, 2, 7)
    assert np.allclose(img.matrices(tt), plain.matrices(tt), atol=1e-9)


def test_bad_input_is_named():
    k3 = np.r_[[0.0] * 4, [1.0] * 4]
    for call, err, match in [
        (lambda: CS.motion_from_bv_curve(1, [0, 0, 1, 1], np.zeros((2, 3)), [1, 1]), InvalidInputError, "points"),
        (lambda: CS.motion_from_bv_curve(1, [0, 0, 1, 1], np.zeros((2, 4)), [1, 0]), InvalidInputError, "weights"),
        (lambda: CS.motion_from_bv_curve(1, [0, 1, 1], np.zeros((2, 4)), [1, 1]), KnotVectorError, "knots"),
        (lambda: CS.motion_from_power_basis(np.zeros((3, 3, 3)), (1, 0)), InvalidInputError, "t_range"),
        (lambda: CS.motion_from_power_basis(np.zeros((3, 2, 2)), (0, 1)), InvalidInputError, "coeffs"),
        (lambda: CS.motion_from_rotation_polynomials((k3, np.ones(4), 3), (k3, np.ones(4), 3), (k3, np.ones(4), 3),
                                                     ([0, 0, 2, 2], [1.0, 1.0], 1)), InvalidInputError, "u2"),
        (lambda: CS.motion_from_rotation_polynomials("r0", None, None, None), InvalidInputError, "r0"),
        (lambda: CS.change_frames("m"), InvalidInputError, "motion"),
    ]:
        with pytest.raises(err, match=match):
            call()
