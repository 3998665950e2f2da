"""Tests of ratmotion.motions.spatial against independent computations."""

from __future__ import annotations

import json
import warnings
from math import comb

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.interpolate import BSpline
from scipy.spatial.transform import Rotation

from ratmotion.errors import (
    AbsoluteLineError,
    InterpolationError,
    InvalidInputError,
    MotionJSONError,
)
from ratmotion.motions.spatial import (
    QuaternionCurve,
    QuaternionNormalizedWarning,
    SpatialMotion,
    SphericalMotion,
    StepSplitWarning,
    interpolate_spatial,
    interpolate_spatial,
    interpolate_spherical,
    matrix_to_pose,
    motion3_from_json_dict,
    pose_to_matrix,
)


# ---- independent references ------------------------------------------------------------------


def hamilton(a, b):
    """Hamilton product, scalar last, broadcasting (written out, not the library's)."""
    x1, y1, z1, w1 = np.moveaxis(a, -1, 0)
    x2, y2, z2, w2 = np.moveaxis(b, -1, 0)
    return np.stack(
        [
            w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
            w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2,
            w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2,
            w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2,
        ],
        axis=-1,
    )


def conj(q):
    return q * np.array([-1.0, -1.0, -1.0, 1.0])


def reference_matrices(q, qd=None):
    """Weight-first M from scipy's rotation and the quaternion translation formula."""
    n2 = np.sum(q * q, axis=-1)
    r = Rotation.from_quat(q.reshape(-1, 4)).as_matrix().reshape(q.shape[:-1] + (3, 3))
    m = np.zeros(q.shape[:-1] + (4, 4))
    m[..., 0, 0] = n2
    m[..., 1:, 1:] = n2[..., None, None] * r
    if qd is not None:
        m[..., 1:, 0] = 2 * hamilton(qd, conj(q))[..., :3]
    return m


def bernstein_eval(ctrl, s):
    """Bezier curve with control points ctrl (k+1, ...) at local s (scalar)."""
    k = ctrl.shape[0] - 1
    return sum(comb(k, i) * s**i * (1 - s) ** (k - i) * ctrl[i] for i in range(k + 1))


def random_curve(rng, degree=3, n_ctrl=7, translation=True, repeated=False):
    inner = np.sort(rng.uniform(0.05, 0.95, n_ctrl - degree - 1))
    if repeated and inner.size >= 2:
        inner[1] = inner[0]  # one inner knot of multiplicity 2
    knots = np.concatenate([np.zeros(degree + 1), inner, np.ones(degree + 1)])
    q = Rotation.random(n_ctrl, random_state=rng.integers(1 << 30)).as_quat()
    q = q * rng.uniform(0.5, 2.0, size=(n_ctrl, 1))
    q = np.cumprod(np.r_[1.0, np.sign(np.sum(q[:-1] * q[1:], 1))])[:, None] * q
    d = rng.normal(size=(n_ctrl, 4)) if translation else None
    return degree, knots, q, d


def scene_poses(rng, n):
    q = Rotation.random(n, random_state=rng.integers(1 << 30)).as_quat()
    p = rng.uniform(-3, 3, size=(n, 3))
    return np.c_[p, q]


def rotations_close(q1, q2, atol):
    """Same rotation (sign-insensitive), compared through rotation matrices."""
    r1 = Rotation.from_quat(q1).as_matrix()
    r2 = Rotation.from_quat(q2).as_matrix()
    return np.abs(r1 - r2).max() <= atol


# ---- control structure ----------------------------------------------------------------------


@pytest.mark.parametrize("degree,repeated", [(1, False), (2, True), (3, False), (3, True)])
def test_motion_spline_equals_direct_product(degree, repeated):
    rng = np.random.default_rng(degree + 10 * repeated)
    deg, knots, q, d = random_curve(rng, degree, 8, True, repeated)
    m = SpatialMotion.from_quaternion_curve(deg, knots, q, d)
    assert m.degree == 2 * degree
    t = rng.uniform(0, 1, 200)
    qt = BSpline(knots, q, degree)(t)
    dt = BSpline(knots, d, degree)(t)
    ref = reference_matrices(qt, dt)
    assert np.allclose(m(t), ref, atol=1e-11 * np.abs(ref).max())
    # structural zeros exact
    assert np.all(m.control[:, 0, 1:] == 0.0)
    s = SphericalMotion.from_quaternion_curve(deg, knots, q)
    assert np.all(s.control[:, 1:, 0] == 0.0)
    assert np.allclose(s(t), reference_matrices(qt), atol=1e-11 * np.abs(ref).max())


@settings(deadline=None, max_examples=15)
@given(st.integers(1, 3), st.integers(0, 2**31 - 1))
def test_eq11_bezier_control_matrices_against_direct_product(degree, seed):
    rng = np.random.default_rng(seed)
    deg, knots, q, d = random_curve(rng, degree, degree + 4, True)
    for m, dd in (
        (SphericalMotion.from_quaternion_curve(deg, knots, q), None),
        (SpatialMotion.from_quaternion_curve(deg, knots, q, d), d),
    ):
        br, ctrl = m.bezier_control_matrices()
        assert ctrl.shape == (len(br) - 1, 2 * degree + 1, 4, 4)
        j = rng.integers(len(br) - 1)
        s = rng.uniform()
        t = br[j] + s * (br[j + 1] - br[j])
        qt = BSpline(knots, q, degree)(t)
        ref = reference_matrices(qt, None if dd is None else BSpline(knots, dd, degree)(t))
        got = bernstein_eval(ctrl[j], s)
        assert np.allclose(got, ref, atol=1e-11 * (1 + np.abs(ref).max()))
        # the same Bezier matrices as the motion spline's own Bezier extraction
        br2, ctrl2 = m.bezier_segments()
        assert np.allclose(br2, br)
        assert np.allclose(ctrl2, ctrl, atol=1e-10 * np.abs(ctrl).max())


def test_spherical_trajectories_lie_on_spheres():
    rng = np.random.default_rng(21)
    deg, knots, q, _ = random_curve(rng, 3, 9, False)
    m = SphericalMotion.from_quaternion_curve(deg, knots, q)
    t = np.linspace(0, 1, 501)
    for p in rng.normal(size=(5, 3)) * 3:
        traj = m.trajectory(p)
        assert traj.degree == 6
        pts = traj(t)
        assert np.allclose(np.linalg.norm(pts, axis=-1), np.linalg.norm(p), atol=1e-12)
        # and it is the body point's path
        assert np.allclose(pts, m.transform_points(t, p[None])[:, 0], atol=1e-12)


@settings(deadline=None, max_examples=20)
@given(st.integers(1, 3), st.integers(0, 2**31 - 1))
def test_random_quaternion_curves_are_rigid_and_spherical(degree, seed):
    rng = np.random.default_rng(seed)
    deg, knots, q, d = random_curve(rng, degree, degree + 1 + rng.integers(0, 5), True)
    t = np.linspace(0, 1, 257)
    m = SpatialMotion.from_quaternion_curve(deg, knots, q, d)
    n = m.matrices(t)
    r = n[:, 1:, 1:]
    assert np.allclose(r @ np.swapaxes(r, 1, 2), np.eye(3), atol=1e-12)
    assert np.allclose(np.linalg.det(r), 1.0, atol=1e-12)
    # the translation is vec(2 Q_d Q*) / |Q|^2, computed here independently
    qt, dt = BSpline(knots, q, deg)(t), BSpline(knots, d, deg)(t)
    ref = 2 * hamilton(dt, conj(qt))[:, :3] / np.sum(qt * qt, axis=1)[:, None]
    assert np.allclose(n[:, 1:, 0], ref, atol=1e-11 * (1 + np.abs(ref).max()))
    s = SphericalMotion.from_quaternion_curve(deg, knots, q)
    p = rng.normal(size=3)
    assert np.allclose(np.linalg.norm(s.trajectory(p)(t), axis=-1), np.linalg.norm(p), atol=1e-12)
    # a matrix-only copy passes the exact rigidity check
    assert SpatialMotion(m.degree, m.knots, m.control) == m


def test_rigidity_at_dense_t():
    rng = np.random.default_rng(22)
    deg, knots, q, d = random_curve(rng, 3, 10, True, repeated=True)
    m = SpatialMotion.from_quaternion_curve(deg, knots, q, d)
    n = m.matrices(np.linspace(0, 1, 2001))
    r = n[:, 1:, 1:]
    assert np.allclose(r @ np.swapaxes(r, 1, 2), np.eye(3), atol=1e-13)
    assert np.allclose(np.linalg.det(r), 1.0, atol=1e-13)
    assert np.allclose(n[:, 0], [1, 0, 0, 0], atol=0)


def test_figure_control_points_bound_the_body():
    rng = np.random.default_rng(23)
    deg, knots, q, d = random_curve(rng, 2, 6, True)
    m = SpatialMotion.from_quaternion_curve(deg, knots, q, d).with_positive_weights()
    P = rng.normal(size=(4, 3))
    fc = m.figure_control_points(P)
    assert fc.shape == (m.control.shape[0], 4, 3)
    ref = np.einsum("nij,mj->nmi", m.control, np.c_[np.ones(4), P])
    assert np.allclose(fc, ref[..., 1:] / ref[..., :1])
    # the convex combination with basis weights N_i w_i / w reproduces the positions
    t = np.linspace(0, 1, 37)
    basis = BSpline.design_matrix(t, m.knots, m.degree).toarray()
    lam = basis * m.weights[None, :]
    lam /= lam.sum(axis=1, keepdims=True)
    assert np.all(lam >= -1e-15)
    assert np.allclose(np.einsum("tn,nmi->tmi", lam, fc), m.transform_points(t, P), atol=1e-11)


# ---- evaluation and derivatives --------------------------------------------------------------


def test_shapes_and_poses():
    rng = np.random.default_rng(24)
    m = interpolate_spatial(scene_poses(rng, 5)).motion
    t = rng.uniform(0, 1, size=(3, 4, 5))
    assert m(t).shape == (3, 4, 5, 4, 4)
    assert m.matrices(t).shape == (3, 4, 5, 4, 4)
    p = m.poses(t)
    assert p.shape == (3, 4, 5, 7)
    n = m.matrices(t)
    assert np.allclose(Rotation.from_quat(p[..., 3:].reshape(-1, 4)).as_matrix(),
                       n[..., 1:, 1:].reshape(-1, 3, 3), atol=1e-13)
    assert np.allclose(p[..., :3], n[..., 1:, 0])
    assert m.velocity(t).shape == (3, 4, 5, 3)
    assert m.angular_velocity(t).shape == (3, 4, 5, 3)
    with pytest.raises(InvalidInputError, match="t:"):
        m(1.5)
    # poses' quaternions are continuous along t
    ts = np.linspace(0, 1, 400)
    qs = m.poses(ts)[:, 3:]
    assert np.all(np.sum(qs[:-1] * qs[1:], axis=1) > 0.9)


def test_derivatives_against_finite_differences():
    rng = np.random.default_rng(25)
    m = interpolate_spatial(scene_poses(rng, 6)).motion
    t = rng.uniform(0.05, 0.95, 20)
    h = 1e-5
    n = m.matrices
    d1 = (n(t + h) - n(t - h)) / (2 * h)
    d2 = (n(t + h) - 2 * n(t) + n(t - h)) / h**2
    assert np.allclose(m.derivative_matrices(t, 1), d1, atol=1e-5 * (1 + np.abs(d1).max()))
    assert np.allclose(m.derivative_matrices(t, 2), d2, atol=1e-3 * (1 + np.abs(d2).max()))
    assert np.allclose(m.velocity(t), d1[:, 1:, 0], atol=1e-5 * (1 + np.abs(d1).max()))
    # angular velocity: R(t + h) ~ exp(h [w]) R(t)
    r = n(t)[:, 1:, 1:]
    rel = Rotation.from_matrix(n(t + h)[:, 1:, 1:] @ np.swapaxes(n(t - h)[:, 1:, 1:], 1, 2))
    w_fd = rel.as_rotvec() / (2 * h)
    w = m.angular_velocity(t)
    assert np.allclose(w, w_fd, atol=1e-5 * (1 + np.abs(w).max()))
    # and as a rotation-invariant check: R' = [w]x R
    wx = np.zeros((len(t), 3, 3))
    wx[:, 0, 1], wx[:, 0, 2], wx[:, 1, 2] = -w[:, 2], w[:, 1], -w[:, 0]
    wx -= np.swapaxes(wx, 1, 2)
    dr = m.derivative_matrices(t, 1)[:, 1:, 1:]
    assert np.allclose(wx @ r, dr, atol=1e-10 * (1 + np.abs(w).max()))
    dw = (m.angular_velocity(t + h) - m.angular_velocity(t - h)) / (2 * h)
    assert np.allclose(m.angular_acceleration(t), dw, atol=1e-4 * (1 + np.abs(dw).max()))
    a_fd = (m.velocity(t + h) - m.velocity(t - h)) / (2 * h)
    assert np.allclose(m.acceleration(t), a_fd, atol=1e-4 * (1 + np.abs(a_fd).max()))


def _one_sided_normalized_derivatives(seg, h, end):
    """N, N', N'' at one end of a Bezier piece (degree k, span length h) by the Bernstein
    end-derivative formulas and the quotient rule; independent of spline evaluation."""
    k = seg.shape[0] - 1
    if end == "right":
        seg = seg[::-1]
        h = -h
    m0 = seg[0]
    m1 = k / h * (seg[1] - seg[0])
    m2 = k * (k - 1) / h**2 * (seg[2] - 2 * seg[1] + seg[0])
    w0, w1, w2 = m0[0, 0], m1[0, 0], m2[0, 0]
    n0 = m0 / w0
    n1 = (m1 - w1 * n0) / w0
    n2 = (m2 - 2 * w1 * n1 - w2 * n0) / w0
    return np.stack([n0, n1, n2])


@pytest.mark.parametrize("n_poses", [3, 5, 8])
def test_interpolant_is_c2_at_inner_knots(n_poses):
    rng = np.random.default_rng(26 + n_poses)
    times = np.sort(np.r_[0.0, rng.uniform(0.1, 1.9, n_poses - 2), 2.0])
    m = interpolate_spatial(scene_poses(rng, n_poses), times).motion
    br, seg = m.bezier_segments()
    assert len(br) >= 3
    for j in range(1, len(br) - 1):
        left = _one_sided_normalized_derivatives(seg[j - 1], br[j] - br[j - 1], "right")
        right = _one_sided_normalized_derivatives(seg[j], br[j + 1] - br[j], "left")
        scale = 1 + np.abs(left).max(axis=(1, 2))
        assert np.all(np.abs(left - right).max(axis=(1, 2)) <= 1e-8 * scale), j
    # the check detects a C1 joint: a quaternion curve with a double inner knot
    deg, knots, q, d = random_curve(rng, 3, 7, True, repeated=True)
    c1 = SpatialMotion.from_quaternion_curve(deg, knots, q, d)
    br, seg = c1.bezier_segments()
    j = int(np.flatnonzero(np.isclose(br, knots[4]))[0])
    left = _one_sided_normalized_derivatives(seg[j - 1], br[j] - br[j - 1], "right")
    right = _one_sided_normalized_derivatives(seg[j], br[j + 1] - br[j], "left")
    assert np.abs(left[:2] - right[:2]).max() <= 1e-8 * (1 + np.abs(left).max())
    assert np.abs(left[2] - right[2]).max() > 1e-3
    # the orientation alone, spherical
    s = interpolate_spherical(scene_poses(rng, n_poses)[:, 3:], times)
    br, seg = s.bezier_segments()
    for j in range(1, len(br) - 1):
        left = _one_sided_normalized_derivatives(seg[j - 1], br[j] - br[j - 1], "right")
        right = _one_sided_normalized_derivatives(seg[j], br[j + 1] - br[j], "left")
        assert np.abs(left - right).max() <= 1e-8 * (1 + np.abs(left).max())


# ---- interpolation --------------------------------------------------------------------------


@settings(deadline=None, max_examples=25)
@given(st.integers(2, 7), st.integers(0, 2**31 - 1), st.booleans())
def test_interpolation_reproduces_poses(n, seed, default_times):
    rng = np.random.default_rng(seed)
    poses = scene_poses(rng, n)
    poses[:, 3:] *= rng.choice([-1.0, 1.0], size=(n, 1))  # random signs: same rotations
    times = None if default_times else np.cumsum(rng.uniform(0.2, 2.0, n))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", StepSplitWarning)
        m = interpolate_spatial(poses, times).motion
    t = np.linspace(0, 1, n) if default_times else times
    assert m.t_range == pytest.approx((t[0], t[-1]))
    got = m.poses(t)
    assert np.abs(got[:, :3] - poses[:, :3]).max() <= 1e-10
    assert rotations_close(got[:, 3:], poses[:, 3:], 1e-10)
    # matrices rigid at dense t, weight positive (Q never vanishes)
    ts = np.linspace(t[0], t[-1], 301)
    r = m.matrices(ts)[:, 1:, 1:]
    assert np.allclose(r @ np.swapaxes(r, 1, 2), np.eye(3), atol=1e-12)
    assert np.allclose(np.linalg.det(r), 1.0, atol=1e-12)
    assert np.all(m.weight(ts) > 0)
    # the generator describes the same motion
    assert np.allclose(m.generator.motion_matrices(ts), m(ts), atol=1e-10 * np.abs(m.control).max())


def test_interpolate_spherical_exact_and_on_sphere():
    rng = np.random.default_rng(30)
    q = Rotation.random(6, random_state=31).as_quat()
    m = interpolate_spherical(q)
    assert isinstance(m, SphericalMotion) and m.degree == 6
    t = np.linspace(0, 1, 6)
    assert rotations_close(m.poses(t)[:, 3:], q, 1e-12)
    assert np.allclose(m.poses(t)[:, :3], 0.0)
    p = rng.normal(size=3)
    assert np.allclose(np.linalg.norm(m.trajectory(p)(np.linspace(0, 1, 200)), axis=-1),
                       np.linalg.norm(p), atol=1e-12)


def test_interpolation_input_validation():
    good = np.c_[np.zeros((3, 3)), np.tile([0, 0, 0, 1.0], (3, 1))]
    with pytest.raises(InvalidInputError, match=r"poses.*\(n, 7\)"):
        interpolate_spatial(np.zeros((3, 6)))
    bad = good.copy()
    bad[1, 6] = 1.01
    with pytest.raises(InvalidInputError, match=r"\[1\].*non-unit"):
        interpolate_spatial(bad)
    bad = good.copy()
    bad[2, 3:] = 0
    with pytest.raises(InvalidInputError, match=r"\[2\].*zero"):
        interpolate_spatial(bad)
    bad = good.copy()
    bad[0, 1] = np.nan
    with pytest.raises(InvalidInputError, match=r"poses\[0, 1\].*not finite"):
        interpolate_spatial(bad)
    with pytest.raises(InvalidInputError, match=r"times\[2\]"):
        interpolate_spatial(good, [0.0, 1.0, 1.0])
    with pytest.raises(InvalidInputError, match=r"times.*shape"):
        interpolate_spatial(good, [0.0, 1.0])
    with pytest.raises(InterpolationError, match="at least 2"):
        interpolate_spherical([[0, 0, 0, 1.0]])
    near = good.copy()
    near[1, 3:] = [0, 0, 0, 1 + 4e-7]
    with pytest.warns(QuaternionNormalizedWarning, match=r"\[1\]"):
        m = interpolate_spatial(near).motion
    assert np.allclose(m.poses(0.5)[3:], [0, 0, 0, 1], atol=1e-12) or np.allclose(
        m.poses(0.5)[3:], [0, 0, 0, -1], atol=1e-12
    )


def test_half_turn_step_is_split_and_poses_kept():
    poses = np.array(
        [[0, 0, 0, 0, 0, 0, 1.0], [1, 0, 0, 0, 0, 1.0, 0], [1, 1, 0, 0, 0, 0, 1.0]]
    )  # two half turns about z
    with pytest.warns(StepSplitWarning, match="2 half-turn"):
        m = interpolate_spatial(poses).motion
    t = np.array([0.0, 0.5, 1.0])
    got = m.poses(t)
    assert np.abs(got[:, :3] - poses[:, :3]).max() <= 1e-10
    assert rotations_close(got[:, 3:], poses[:, 3:], 1e-10)
    # the rotation in between is a quarter turn at the inserted time
    ang = Rotation.from_quat(m.poses(0.25)[3:]).magnitude()
    assert ang == pytest.approx(np.pi / 2, abs=1e-10)
    assert m.weight(np.linspace(0, 1, 500)).min() > 0.3
    with pytest.warns(StepSplitWarning):
        res = interpolate_spatial(poses)
    assert res.scheme == "classical" and res.requested == "auto"
    assert res.inserted.shape == (2, 8)
    assert np.allclose(res.inserted[:, 0], [0.25, 0.75])
    assert np.allclose(res.inserted[:, 1:4], [[0.5, 0, 0], [1, 0.5, 0]])
    assert np.allclose(res.times, [0, 0.25, 0.5, 0.75, 1.0])
    assert np.allclose(res.motion(t), m(t))


# ---- refinement, subdivision ----------------------------------------------------------------


def test_knot_insertion_and_subdivision_keep_the_motion():
    rng = np.random.default_rng(40)
    m = interpolate_spatial(scene_poses(rng, 5)).motion
    t = np.linspace(0, 1, 333)
    ref = m(t)
    for x, r in ((0.33, 1), (0.5, 2), (0.123, 6)):
        mi = m.insert_knot(x, r)
        assert isinstance(mi, SpatialMotion)
        assert len(mi.control) == len(m.control) + r
        assert np.allclose(mi(t), ref, atol=1e-12 * np.abs(ref).max())
    left, right = m.subdivide(0.4)
    assert left.t_range == (0.0, 0.4) and right.t_range == (0.4, 1.0)
    tl, tr = np.linspace(0, 0.4, 50), np.linspace(0.4, 1, 50)
    assert np.allclose(left(tl), m(tl), atol=1e-12 * np.abs(ref).max())
    assert np.allclose(right(tr), m(tr), atol=1e-12 * np.abs(ref).max())
    # generators split consistently
    assert np.allclose(left.generator.motion_matrices(tl), m(tl), atol=1e-11 * np.abs(ref).max())
    assert np.allclose(right.generator.motion_matrices(tr), m(tr), atol=1e-11 * np.abs(ref).max())
    with pytest.raises(InvalidInputError):
        m.subdivide(1.0)


def test_with_positive_weights():
    # a degree-1 quaternion curve whose ends have a negative dot product: the middle Bezier
    # weight q0 . q1 is negative, the weight function |Q(t)|^2 is not
    q0 = np.array([0.0, 0, 0, 1])
    q1 = Rotation.from_rotvec([0, 0, 2 * np.pi * 0.8]).as_quat()
    q1 = -q1 if q1 @ q0 > 0 else q1
    assert q0 @ q1 < -0.5
    m = SphericalMotion.from_quaternion_curve(1, [0, 0, 1, 1], [q0, q1])
    assert not m.has_positive_weights()
    mp = m.with_positive_weights()
    assert mp.has_positive_weights()
    t = np.linspace(0, 1, 257)
    assert np.allclose(mp(t), m(t), atol=1e-13)
    assert mp.generator is m.generator
    # a curve through the zero quaternion: no positive representation
    z = SphericalMotion.from_quaternion_curve(1, [0, 0, 1, 1], [q0, -q0])
    with pytest.raises(AbsoluteLineError):
        z.with_positive_weights()
    # interpolants of random scenes: refinement works and keeps the motion
    rng = np.random.default_rng(41)
    for _ in range(5):
        mi = interpolate_spatial(scene_poses(rng, 6)).motion
        mr = mi.with_positive_weights()
        assert mr.has_positive_weights()
        assert np.allclose(mr(t), mi(t), atol=1e-11 * np.abs(mi.control).max())


# ---- construction and JSON ------------------------------------------------------------------


def test_matrix_only_validation():
    rng = np.random.default_rng(50)
    m = interpolate_spatial(scene_poses(rng, 4)).motion
    # a valid matrix-only motion is accepted
    mo = SpatialMotion(m.degree, m.knots, m.control)
    assert mo.generator is None and mo == m
    ts = np.linspace(0, 1, 40)
    assert np.allclose(mo(ts), m(ts))
    # its quaternions are those of the rotation (up to the sign)
    assert rotations_close(mo.quaternions(ts), m.quaternions(ts), 1e-12)
    # perturbing one control position breaks rigidity
    c = np.array(m.control)
    c[2, 1, 2] += 1e-3 * np.abs(c).max()
    with pytest.raises(InvalidInputError, match="not a rigid motion"):
        SpatialMotion(m.degree, m.knots, c)
    c = np.array(m.control)
    c[1, 0, 2] = 0.5
    with pytest.raises(InvalidInputError, match=r"control\[1\]"):
        SpatialMotion(m.degree, m.knots, c)
    # a spatial control with translation is not spherical
    with pytest.raises(InvalidInputError, match="spherical|form"):
        SphericalMotion(m.degree, m.knots, m.control)
    # a generator that describes another motion is rejected
    other = interpolate_spatial(scene_poses(rng, 4)).motion
    with pytest.raises(InvalidInputError, match="generator"):
        SpatialMotion(m.degree, m.knots, m.control, other.generator)
    # a reflection (det -1) is not a rigid motion
    c = np.array(m.control)
    c[:, 1:, 1] *= -1
    with pytest.raises(InvalidInputError, match="rigid"):
        SpatialMotion(m.degree, m.knots, c)
    assert m.control.flags.writeable is False
    with pytest.raises(ValueError):
        m.control[0, 0, 0] = 2.0


def test_json_round_trip_exact():
    rng = np.random.default_rng(60)
    for m in (
        interpolate_spatial(scene_poses(rng, 5), [0.0, 0.3, 1.1, 1.2, 2.5]).motion,
        interpolate_spherical(scene_poses(rng, 4)[:, 3:]),
        interpolate_spatial(scene_poses(rng, 5)).motion.insert_knot(0.3).with_positive_weights(),
    ):
        d = m.to_json_dict()
        assert d["format"] == "ratmotion-motion/1"
        assert d["space"] == m.space
        text = json.dumps(d)
        back = type(m).from_json_dict(json.loads(text))
        assert back == m
        assert np.array_equal(back.generator.quaternions, m.generator.quaternions)
        assert back.to_json_dict() == d
        assert json.dumps(back.to_json_dict()) == text
        # readers that get only the matrices
        d2 = json.loads(text)
        d2.pop("generator")
        mo = motion3_from_json_dict(d2)
        assert type(mo) is type(m) and mo.generator is None and mo == m
        assert mo.to_json_dict() == d2


def test_motion_json_module_round_trip(tmp_path):
    from ratmotion.motions.motion_json import (
        motion_from_json,
        motion_to_json,
        read_motion,
        write_motion,
    )

    rng = np.random.default_rng(62)
    m = interpolate_spatial(scene_poses(rng, 4)).motion
    path = tmp_path / "m.json"
    write_motion(m, path)
    back = read_motion(path)
    assert isinstance(back, SpatialMotion) and back == m
    assert motion_to_json(back) == motion_to_json(m)
    d = motion_to_json(interpolate_spherical(scene_poses(rng, 3)[:, 3:]))
    d.pop("degree")  # derived from the counts
    assert isinstance(motion_from_json(d), SphericalMotion)


def test_repr_rebuilds():
    rng = np.random.default_rng(63)
    m = interpolate_spatial(scene_poses(rng, 3)).motion
    ns = {"np": np, "SpatialMotion": SpatialMotion, "QuaternionCurve": QuaternionCurve}
    back = eval(repr(m), ns)  # noqa: S307 - our own repr
    assert back == m
    assert np.array_equal(back.generator.translation, m.generator.translation)


def test_json_errors():
    rng = np.random.default_rng(61)
    d = interpolate_spatial(scene_poses(rng, 3)).motion.to_json_dict()
    with pytest.raises(MotionJSONError, match="space"):
        SphericalMotion.from_json_dict(d)
    with pytest.raises(MotionJSONError, match="format"):
        motion3_from_json_dict({**d, "format": "other/2"})
    with pytest.raises(MotionJSONError, match="control: missing"):
        motion3_from_json_dict({k: v for k, v in d.items() if k != "control"})
    with pytest.raises(MotionJSONError, match="generator.quaternions"):
        motion3_from_json_dict({**d, "generator": {**d["generator"], "quaternions": [[1, 2]]}})
    with pytest.raises(MotionJSONError, match="knots"):
        motion3_from_json_dict({**d, "knots": d["knots"][:-1]})
    bad = json.loads(json.dumps(d))
    bad["control"][1][2][3] += 0.1
    with pytest.raises(MotionJSONError, match="rigid|generator"):
        motion3_from_json_dict(bad)


def test_generator_curve_operations():
    rng = np.random.default_rng(70)
    deg, knots, q, d = random_curve(rng, 3, 7, True)
    g = QuaternionCurve(deg, knots, q, d)
    t = np.linspace(0, 1, 101)
    gi = g.insert_knot(0.5, 2)
    assert np.allclose(gi(t), g(t))
    assert np.allclose(gi.translation_quaternion(t), g.translation_quaternion(t))
    br, qb, db = g.bezier_quaternions()
    j = 1
    s = 0.3
    tt = br[j] + s * (br[j + 1] - br[j])
    assert np.allclose(bernstein_eval(qb[j], s), BSpline(knots, q, deg)(tt))
    assert np.allclose(bernstein_eval(db[j], s), BSpline(knots, d, deg)(tt))
    assert QuaternionCurve.from_dict(json.loads(json.dumps(g.to_dict()))).to_dict() == g.to_dict()
    with pytest.raises(InvalidInputError, match="translation"):
        QuaternionCurve(deg, knots, q, d[:-1])
    with pytest.raises(InvalidInputError, match="knots"):
        QuaternionCurve(deg, knots[:-1], q)
    sp = SpatialMotion.from_spherical(SphericalMotion.from_quaternion_curve(deg, knots, q))
    assert np.allclose(sp.matrices(t)[:, 1:, 0], 0.0)


def test_pose_matrix_conversions():
    rng = np.random.default_rng(80)
    poses = scene_poses(rng, 24).reshape(2, 3, 4, 7)
    m = pose_to_matrix(poses)
    assert m.shape == (2, 3, 4, 4, 4)
    flat = poses.reshape(-1, 7)
    x = rng.normal(size=(len(flat), 3))
    world = Rotation.from_quat(flat[:, 3:]).apply(x) + flat[:, :3]
    img = np.einsum("nij,nj->ni", m.reshape(-1, 4, 4), np.c_[np.ones(len(x)), x])
    assert np.allclose(img[:, 0], 1.0) and np.allclose(img[:, 1:], world, atol=1e-12)
    back = matrix_to_pose(3.0 * m)
    assert np.allclose(back[..., :3], poses[..., :3], atol=1e-12)
    assert rotations_close(back[..., 3:].reshape(-1, 4), flat[:, 3:], 1e-12)
    with pytest.raises(InvalidInputError, match="zero quaternion"):
        pose_to_matrix([[0, 0, 0, 0, 0, 0, 0.0]])
