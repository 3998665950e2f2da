"""Planar kinematic mappings and PlanarMotion against closed forms and finite differences."""

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from common import bezier_end_derivatives, normalized_jets, pose_matrix_eq2
from ratmotion.motions.errors import AbsoluteLineError, InvalidInputError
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
