"""Planar kinematic mappings and PlanarMotion against closed forms and finite differences."""

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from common import bezier_end_derivatives, normalized_jets, pose_matrix_eq2
from ratmotion.errors import AbsoluteLineError, InvalidInputError
from ratmotion.motions.interpolate import interpolate_classical
from ratmotion.motions.planar import (
    PlanarMotion,
    bv_to_equiform,
    equiform_to_bv,
    image_to_matrix,
    image_to_pose,
    matrix_to_pose,
    pose_to_image,
    pose_to_matrix,
    quasi_elliptic_distance,
)

poses_st = st.lists(
    st.tuples(st.floats(-50, 50), st.floats(-50, 50), st.floats(-12, 12)), min_size=1, max_size=6
)


@settings(deadline=None, max_examples=40)
@given(poses=poses_st, lam=st.floats(0.1, 10))
def test_eq8_against_eq2(poses, lam):
    P = np.array(poses)
    d = pose_to_image(P)
    D = image_to_matrix(d)
    for (x, y, phi), Di in zip(P, D):
        assert np.allclose(Di / 4, pose_matrix_eq2(x, y, phi), atol=1e-9 * (1 + abs(x) + abs(y)))
    assert np.allclose(image_to_matrix(lam * d), lam**2 * D, rtol=1e-12, atol=1e-9)
    # the inverse of eq. 7
    back = image_to_pose(d)
    assert np.allclose(back[:, :2], P[:, :2], atol=1e-9)
    assert np.allclose(np.cos(back[:, 2] - P[:, 2]), 1.0)
    assert np.allclose(matrix_to_pose(pose_to_matrix(P))[:, :2], P[:, :2])


def test_quasi_elliptic_distance_and_bv():
    d1 = pose_to_image([1, 2, 0.3])
    d2 = pose_to_image([-4, 0, 1.1])
    assert np.isclose(quasi_elliptic_distance(d1, d2), 0.4)
    assert np.isclose(quasi_elliptic_distance(d1, -d2), 0.4)  # phi/2 is defined modulo pi
    assert np.isclose(quasi_elliptic_distance(pose_to_image([0, 0, 0]), pose_to_image([0, 0, 3.0])), 1.5)
    assert np.isclose(quasi_elliptic_distance(pose_to_image([0, 0, 0]), pose_to_image([0, 0, 3.5])), np.pi - 1.75)
    M = 2.5 * pose_to_matrix([1.0, -2.0, 0.7])
    e = equiform_to_bv(M)
    assert np.allclose(e, [1.0, -2.0, np.sin(0.7), np.cos(0.7)])
    assert np.allclose(bv_to_equiform(e, 2.5), M)


def test_absolute_line_rejected():
    with pytest.raises(AbsoluteLineError, match="absolute line"):
        image_to_matrix([0.0, 1.0, 2.0, 0.0])


def _sample_motion(seed=0, n=6, times=None):
    rng = np.random.default_rng(seed)
    P = np.c_[rng.uniform(-5, 5, (n, 2)), np.cumsum(rng.uniform(-1.5, 1.5, n))]
    motion, _, _ = interpolate_classical(P, times)
    return motion, P


def test_motion_evaluation_and_shapes():
    m, P = _sample_motion()
    t = np.random.default_rng(1).uniform(0, 1, (3, 4, 5))
    assert m(t).shape == (3, 4, 5, 3, 3)
    assert m.poses(t).shape == (3, 4, 5, 3)
    assert m.velocity(t).shape == (3, 4, 5, 2)
    assert m.angular_velocity(t).shape == (3, 4, 5)
    with pytest.raises(InvalidInputError, match="t: "):
        m(1.5)
    assert not m.control.flags.writeable and not m.knots.flags.writeable
    assert eval(repr(m), {"np": np, "PlanarMotion": PlanarMotion}) == m


def test_derivatives_by_finite_differences():
    m, _ = _sample_motion(2)
    t = np.linspace(0.05, 0.95, 13)
    h = 1e-5
    pp, pm, p0 = m.poses(t + h), m.poses(t - h), m.poses(t)
    assert np.allclose(m.velocity(t), (pp - pm)[:, :2] / (2 * h), rtol=1e-6, atol=1e-5)
    assert np.allclose(m.angular_velocity(t), (pp - pm)[:, 2] / (2 * h), rtol=1e-6, atol=1e-5)
    h = 1e-4
    pp, pm = m.poses(t + h), m.poses(t - h)
    assert np.allclose(m.acceleration(t), (pp + pm - 2 * p0)[:, :2] / h**2, rtol=1e-4, atol=1e-2)
    assert np.allclose(m.angular_acceleration(t), (pp + pm - 2 * p0)[:, 2] / h**2, rtol=1e-4, atol=1e-2)


def test_c2_at_inner_knots_one_sided():
    m, _ = _sample_motion(3, n=7, times=[0, 0.1, 0.35, 0.4, 0.7, 0.8, 1.0])
    br, seg = m.bezier_segments()
    for j in range(1, len(br) - 1):
        left = normalized_jets(*bezier_end_derivatives(seg[j - 1], br[j] - br[j - 1], 1))
        right = normalized_jets(*bezier_end_derivatives(seg[j], br[j + 1] - br[j], 0))
        for a, b in zip(left, right):
            assert np.allclose(a, b, rtol=1e-7, atol=1e-7 * (1 + np.abs(a).max()))


def test_trajectory_equals_matrix_times_point():
    m, _ = _sample_motion(4)
    t = np.random.default_rng(4).uniform(0, 1, 30)
    p = np.array([0.7, -1.3])
    traj = m.trajectory(p)
    direct = (m(t) @ np.r_[1.0, p])
    assert np.allclose(traj(t), direct[:, 1:] / direct[:, :1])
    assert np.allclose(m.figure_control_points(p[None])[:, 0], traj.points)


@settings(deadline=None, max_examples=25)
@given(seed=st.integers(0, 10**6), x=st.floats(0.02, 0.98))
def test_knot_insertion_and_subdivision_keep_motion(seed, x):
    m, _ = _sample_motion(seed % 1000)
    t = np.random.default_rng(seed).uniform(0, 1, 25)
    assert np.allclose(m.insert_knot(x, 2)(t), m(t), atol=1e-10)
    left, right = m.subdivide(x)
    tl, tr = t[t <= x], t[t >= x]
    assert np.allclose(left(tl), m(tl), atol=1e-10) and np.allclose(right(tr), m(tr), atol=1e-10)
    br, seg = m.bezier_segments()
    assert np.allclose(PlanarMotion.from_bezier_segments(br, seg)(t), m(t), atol=1e-10)


def test_positive_weight_refinement():
    # an image curve passing near the absolute line gives negative control weights
    d = np.array([[1.0, 0, 0, 0.1], [-1.0, 0.3, 0.2, 0.2], [0.1, 0, 0, 1.0]])
    m = PlanarMotion.from_image_curve(2, [0, 0, 0, 1, 1, 1], d)
    assert not m.has_positive_weights()
    mp = m.with_positive_weights()
    assert mp.has_positive_weights()
    t = np.linspace(0, 1, 101)
    assert np.allclose(mp.matrices(t), m.matrices(t), atol=1e-9)
    # a curve through the absolute line: the weight function vanishes at t = 1/2
    d = np.array([[1.0, 0, 0, 0], [0.0, 1.0, 1.0, 0.0], [-1.0, 0, 0, 0]])
    bad = PlanarMotion.from_image_curve(2, [0, 0, 0, 1, 1, 1], d)
    with pytest.raises(AbsoluteLineError):
        bad.with_positive_weights()


def test_invalid_motions():
    with pytest.raises(InvalidInputError, match="equiform"):
        PlanarMotion(1, [0, 0, 1, 1], np.stack([np.eye(3), np.diag([1.0, 2.0, 1.0])]))
    with pytest.raises(InvalidInputError, match="knots"):
        PlanarMotion(1, [0, 0, 1], np.stack([np.eye(3), np.eye(3)]))
    with pytest.raises(InvalidInputError, match="shape"):
        PlanarMotion(1, [0, 0, 1, 1], np.eye(3))


def _E(w, x, y, cs, sn):
    return np.array([[w, 0, 0], [w * x, cs, -sn], [w * y, sn, cs]])


def test_a_jumping_motion_is_refused():
    # knot multiplicity degree + 1 at t = 1 where the pieces do not meet: the body would jump
    ctrl = np.array([_E(1, 0, 0, 1, 0), _E(1, 1, 0, 1, .2), _E(1, 2, 0, 1, .1), _E(1, 3, 1, 1, .3),
                     _E(1, 10, 5, 1, -1), _E(1, 11, 5, 1, 0), _E(1, 12, 6, 1, .2), _E(1, 13, 6, 1, .1)])
    with pytest.raises(InvalidInputError, match=r"knots: inner knot 1 .*jumps"):
        PlanarMotion(3, [0, 0, 0, 0, 1, 1, 1, 1, 2, 2, 2, 2], ctrl)
    # the same knots with pieces that meet (the same displacement, any weight) are accepted
    ctrl[4] = 2.5 * ctrl[3]
    m = PlanarMotion(3, [0, 0, 0, 0, 1, 1, 1, 1, 2, 2, 2, 2], ctrl)
    assert np.allclose(m.matrices([1 - 1e-12]), m.matrices([1.0]), atol=1e-9)


def test_positive_weight_refinement_keeps_a_c0_joint():
    # a C^0 joint at t = 1 (knot multiplicity degree + 1, the pieces meet with different
    # weights) and a negative weight before it
    ctrl = np.array([_E(1, 0, 0, 1, 0), _E(-0.5, 1, 0, .3, .2), _E(1, 2, 0, 1, .1), _E(1, 3, 1, 1, .3),
                     _E(3, 3, 1, 3, .9), _E(1, 11, 5, 1, 0), _E(1, 12, 6, 1, .2), _E(1, 13, 6, 1, .1)])
    m = PlanarMotion(3, [0, 0, 0, 0, 1, 1, 1, 1, 2, 2, 2, 2], ctrl)
    mp = m.with_positive_weights()
    assert mp.has_positive_weights()
    t = np.linspace(0, 2, 41)
    # independent evaluation: each Bernstein segment directly
    from common import bernstein_eval

    direct = np.where(t[:, None, None] < 1, bernstein_eval(ctrl[:4], np.minimum(t, 1)),
                      bernstein_eval(ctrl[4:], np.maximum(t - 1, 0)))
    direct = direct / direct[:, :1, :1]
    assert np.allclose(mp.matrices(t), direct, atol=1e-10)


def test_angles_are_exact_near_the_absolute_line():
    # the image line passes at 1e-3 from the absolute line: a full turn in a short interval
    d = np.array([[1.0, .2, .1, 1e-3], [-0.7, .3, -.2, 1e-3]])
    m = PlanarMotion.from_image_curve(1, [0, 0, 1, 1], d)
    tt = np.linspace(0, 1, 400001)
    M = m.matrices(tt)
    dense = np.unwrap(np.arctan2(M[:, 2, 1], M[:, 1, 1]))
    assert abs(np.diff(m.angles([0.0, 1.0]))[0] - (dense[-1] - dense[0])) < 1e-6
    assert abs(dense[-1] - dense[0]) > 6  # a whole turn, which sampling at 64 points misses
    t = np.random.default_rng(0).uniform(0, 1, 50)  # unsorted queries
    assert np.allclose(m.angles(t), np.interp(t, tt, dense), atol=1e-3)


def test_negated_matrices_are_the_same_motion():
    m, _ = _sample_motion(6)
    neg = PlanarMotion(m.degree, m.knots, -m.control)
    t = np.linspace(0, 1, 31)
    assert np.allclose(neg.poses(t), m.poses(t), atol=1e-12)
    assert np.allclose(matrix_to_pose(-pose_to_matrix([1.0, 2.0, 0.5])), [1.0, 2.0, 0.5])


def test_c2_by_finite_differences_of_point_trajectories():
    m, _ = _sample_motion(7, n=6, times=[0, 0.15, 0.3, 0.6, 0.7, 1.0])
    p = np.array([[0.4, -0.3], [-1.0, 0.8]])
    br = np.unique(m.knots)[1:-1]
    h = 1e-4
    for x in br:
        left = m.transform_points(x - np.array([0, h, 2 * h]), p)
        right = m.transform_points(x + np.array([0, h, 2 * h]), p)
        v_l, v_r = (left[0] - left[1]) / h, (right[1] - right[0]) / h
        a_l = (left[0] - 2 * left[1] + left[2]) / h**2
        a_r = (right[0] - 2 * right[1] + right[2]) / h**2
        scale = 1 + np.abs(v_l).max()
        assert np.allclose(v_l, v_r, atol=1e-2 * scale)  # one-sided FD: O(h) error times jerk
        assert np.allclose(a_l, a_r, atol=5e-2 * (1 + np.abs(a_l).max()))
        # a C1-only function would show an O(1) jump in a: check the test can see one
    kink = PlanarMotion(1, [0, 0, 0.5, 1, 1], pose_to_matrix([[0, 0, 0], [1, 0, 0.1], [1, 1, 0.2]]))
    l = kink.transform_points(0.5 - np.array([0, h]), p)
    r = kink.transform_points(0.5 + np.array([0, h]), p)
    assert not np.allclose((l[0] - l[1]) / h, (r[1] - r[0]) / h, atol=1e-2)


def test_trajectory_domain_checked():
    m, _ = _sample_motion(8)
    with pytest.raises(InvalidInputError, match="t: "):
        m.trajectory([0.0, 0.0])(1.5)
