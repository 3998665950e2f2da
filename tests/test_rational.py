"""Tests of ratmotion.motions.rational (the shared motion core) on planar and spatial motions.

References are independent of the library: scipy's ``BSpline`` on the raw (knots, control),
Bernstein sums written out, rotations from scipy, finite differences.
"""

from __future__ import annotations

from math import comb

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.interpolate import BSpline
from scipy.spatial.transform import Rotation

from ratmotion.motions.bspline import de_casteljau_split, halve_segments
from ratmotion.errors import AbsoluteLineError, InvalidInputError, SchemeNotApplicableError
from ratmotion.motions.interpolate import interpolate_poses
from ratmotion.motions.planar import PlanarMotion
from ratmotion.motions.rational import (
    MOTION_FORMAT,
    InterpolationResult,
    NurbsCurve,
    RationalMotion,
    checked_times,
    sorted_unique,
)
from ratmotion.motions.spatial import (
    QuaternionCurve,
    SpatialMotion,
    SphericalMotion,
    interpolate_spatial,
    interpolate_spatial,
)

SEEDS = st.integers(0, 2**31 - 1)


# ---- random motions and independent references ---------------------------------------------


def clamped_knots(rng, degree, n):
    """Clamped knot vector on [0, 1] for n coefficients, inner knots of multiplicity <= degree."""
    inner = np.sort(rng.uniform(0.05, 0.95, n - degree - 1))
    if inner.size >= 2 and degree >= 2 and rng.uniform() < 0.5:
        inner[1] = inner[0]
    return np.concatenate([np.zeros(degree + 1), inner, np.ones(degree + 1)])


def planar_motion(rng, degree=None, weights=None):
    """A random planar motion: equiform control positions [[w,0,0],[a1,b,-c],[a2,c,b]]."""
    degree = int(rng.integers(1, 5)) if degree is None else degree
    n = degree + 1 + int(rng.integers(0, 4))
    w = rng.uniform(0.5, 2.0, n) if weights is None else np.asarray(weights, dtype=float)
    n = len(w)
    a = rng.normal(size=(n, 2)) * 3
    b, c = rng.normal(size=n), rng.normal(size=n)
    ctrl = np.zeros((n, 3, 3))
    ctrl[:, 0, 0] = w
    ctrl[:, 1:, 0] = a
    ctrl[:, 1, 1] = ctrl[:, 2, 2] = b
    ctrl[:, 2, 1], ctrl[:, 1, 2] = c, -c
    return PlanarMotion(degree, clamped_knots(rng, degree, n), ctrl)


def spatial_motion(rng, degree=None, spherical=False):
    """A random spatial (or spherical) motion from random quaternion B-splines."""
    degree = int(rng.integers(1, 4)) if degree is None else degree
    n = degree + 1 + int(rng.integers(0, 3))
    q = Rotation.random(n, random_state=int(rng.integers(1 << 30))).as_quat()
    q *= rng.uniform(0.7, 1.5, (n, 1))
    q *= np.cumprod(np.r_[1.0, np.sign(np.sum(q[:-1] * q[1:], 1))])[:, None]
    knots = clamped_knots(rng, degree, n)
    if spherical:
        return SphericalMotion.from_quaternion_curve(degree, knots, q)
    return SpatialMotion.from_quaternion_curve(degree, knots, q, rng.normal(size=(n, 4)))


def oracle(motion):
    """scipy's BSpline of the motion's raw (knots, control)."""
    return BSpline(np.asarray(motion.knots), np.asarray(motion.control), motion.degree)


def normalized(m):
    return m / m[..., :1, :1]


def bernstein(ctrl, s):
    """Bezier polynomial with control points ctrl (k+1, ...) at local parameters s (m,)."""
    k = ctrl.shape[0] - 1
    s = np.asarray(s, dtype=float)
    extra = (1,) * (ctrl.ndim - 1)
    return sum(
        comb(k, i) * (s**i * (1 - s) ** (k - i)).reshape(s.shape + extra) * ctrl[i]
        for i in range(k + 1)
    )


def any_motion(rng, kind):
    if kind == "planar":
        return planar_motion(rng)
    return spatial_motion(rng, spherical=kind == "spherical")


KINDS = ["planar", "spherical", "spatial"]


def close(a, b, rel=1e-10):
    return np.allclose(a, b, rtol=0, atol=rel * (1.0 + np.abs(b).max()))


# ---- the class hierarchy ---------------------------------------------------------------------


def test_all_motions_are_rational_motions_with_their_dimension():
    rng = np.random.default_rng(0)
    for kind, dim in zip(KINDS, (2, 3, 3)):
        m = any_motion(rng, kind)
        assert isinstance(m, RationalMotion)
        assert m.dim == dim and m.control.shape[1:] == (dim + 1, dim + 1)
        assert not m.knots.flags.writeable and not m.control.flags.writeable
        with pytest.raises(AttributeError):
            m.degree = 7  # frozen


# ---- evaluation against scipy's BSpline ------------------------------------------------------


@settings(deadline=None, max_examples=20)
@given(SEEDS, st.sampled_from(KINDS))
def test_evaluation_and_derivatives_equal_scipy_bspline(seed, kind):
    rng = np.random.default_rng(seed)
    m = any_motion(rng, kind)
    t = rng.uniform(0, 1, (3, 7))
    ref = oracle(m)
    for nu in range(3):
        assert m(t, nu=nu).shape == t.shape + m.control.shape[1:]
        assert close(m(t, nu=nu), ref(t, nu=nu))
    assert close(m.matrices(t), normalized(ref(t)))
    assert close(m.weight(t), ref(t)[..., 0, 0])
    # the normalized motion's derivatives against central differences of scipy's values
    ti = rng.uniform(0.1, 0.9, 9)
    h = 1e-5
    fd1 = (normalized(ref(ti + h)) - normalized(ref(ti - h))) / (2 * h)
    fd2 = (normalized(ref(ti + h)) - 2 * normalized(ref(ti)) + normalized(ref(ti - h))) / h**2
    d1, d2 = m.derivative_matrices(ti, 1), m.derivative_matrices(ti, 2)
    knot_near = np.min(np.abs(ti[:, None] - m.knots[None, :]), axis=1) > 2 * h  # smooth there
    assert np.allclose(d1[knot_near], fd1[knot_near], rtol=1e-5, atol=1e-5 * (1 + np.abs(fd1).max()))
    assert np.allclose(d2[knot_near], fd2[knot_near], rtol=1e-3, atol=1e-3 * (1 + np.abs(fd2).max()))
    assert np.allclose(m.velocity(ti), d1[:, 1:, 0]) and np.allclose(m.acceleration(ti), d2[:, 1:, 0])


def test_parameters_outside_the_domain_or_not_finite_are_refused():
    rng = np.random.default_rng(1)
    for kind in KINDS:
        m = any_motion(rng, kind)
        for bad in (1.5, -0.1, np.nan, [0.2, np.inf]):
            with pytest.raises(InvalidInputError, match=r"t: parameter values must be finite"):
                m(bad)
        assert m(1.0 + 1e-14).shape == m.control.shape[1:]  # rounding at the end is clipped


# ---- points: trajectories, figure control points, transform ----------------------------------


@settings(deadline=None, max_examples=15)
@given(SEEDS, st.sampled_from(KINDS))
def test_trajectory_figure_points_and_transform_against_matrices(seed, kind):
    rng = np.random.default_rng(seed)
    m = any_motion(rng, kind)
    d = m.dim
    pts = rng.normal(size=(4, d)) * 2
    t = rng.uniform(0, 1, 11)
    hom = np.concatenate([np.ones((4, 1)), pts], axis=1)
    world = np.einsum("tij,mj->tmi", oracle(m)(t), hom)
    world = world[..., 1:] / world[..., :1]
    assert close(m.transform_points(t, pts), world)
    traj = m.trajectory(pts[0])
    assert isinstance(traj, NurbsCurve) and traj.points.shape == (len(m.control), d)
    assert close(traj(t), world[:, 0])
    fc = m.figure_control_points(pts)
    img = np.einsum("nij,mj->nmi", np.asarray(m.control), hom)
    assert close(fc, img[..., 1:] / img[..., :1])
    with pytest.raises(InvalidInputError, match=r"point: expected"):
        m.trajectory(np.zeros(d + 1))
    with pytest.raises(InvalidInputError, match=r"points: expected shape"):
        m.figure_control_points(np.zeros((3, d + 1)))


# ---- control structure: knots, subdivision, Bezier form --------------------------------------


@settings(deadline=None, max_examples=20)
@given(SEEDS, st.sampled_from(KINDS))
def test_insert_knot_and_subdivide_keep_the_motion(seed, kind):
    rng = np.random.default_rng(seed)
    m = any_motion(rng, kind)
    ref = oracle(m)
    t = np.linspace(0, 1, 101)
    x = float(rng.uniform(0.1, 0.9))
    r = int(rng.integers(1, m.degree + 1))
    mi = m.insert_knot(x, r)
    assert type(mi) is type(m) and len(mi.control) == len(m.control) + r
    assert close(mi(t), ref(t))
    left, right = m.subdivide(x)
    assert type(left) is type(m) and type(right) is type(m)
    assert left.t_range == (0.0, x) and right.t_range == (x, 1.0)
    tl, tr = np.linspace(0, x, 41), np.linspace(x, 1, 41)
    assert close(left(tl), ref(tl)) and close(right(tr), ref(tr))
    if getattr(m, "generator", None) is not None:  # the generator is split with the motion
        assert close(left.generator.motion_matrices(tl), ref(tl))
        assert close(right.generator.motion_matrices(tr), ref(tr))


@settings(deadline=None, max_examples=20)
@given(SEEDS, st.sampled_from(KINDS))
def test_bezier_segments_are_the_pieces_and_rebuild_the_motion(seed, kind):
    rng = np.random.default_rng(seed)
    m = any_motion(rng, kind)
    br, seg = m.bezier_segments()
    assert seg.shape == (len(br) - 1, m.degree + 1) + m.control.shape[1:]
    ref = oracle(m)
    s = np.linspace(0, 1, 9)
    for j in range(len(br) - 1):
        assert close(bernstein(seg[j], s), ref(br[j] + s * (br[j + 1] - br[j])))
    back = type(m).from_bezier_segments(br, seg)
    assert type(back) is type(m)
    t = np.linspace(0, 1, 77)
    assert close(back(t), ref(t))
    with pytest.raises(InvalidInputError, match=r"control: expected shape"):
        type(m).from_bezier_segments(br, seg[..., :-1, :-1] if m.dim == 3 else np.zeros(seg.shape[:2] + (4, 4)))


@settings(deadline=None, max_examples=25)
@given(SEEDS, st.integers(1, 6), st.floats(0.05, 0.95))
def test_de_casteljau_halves_are_the_curve_on_both_sides(seed, degree, s):
    rng = np.random.default_rng(seed)
    ctrl = rng.normal(size=(5, degree + 1, 3, 2))  # 5 pieces, control axis 1
    u = rng.uniform(0.05, 0.95, 5)
    for split_at in (s, u):
        left, right = de_casteljau_split(ctrl, split_at, axis=1)
        at = np.broadcast_to(split_at, (5,))
        v = np.linspace(0, 1, 7)
        for i in range(5):
            assert np.allclose(bernstein(left[i], v), bernstein(ctrl[i], at[i] * v))
            assert np.allclose(bernstein(right[i], v), bernstein(ctrl[i], at[i] + (1 - at[i]) * v))
    # control axis first: the same split
    l0, r0 = de_casteljau_split(np.moveaxis(ctrl, 1, 0), s, axis=0)
    l1, r1 = de_casteljau_split(ctrl, s, axis=1)
    assert np.array_equal(np.moveaxis(l0, 0, 1), l1) and np.array_equal(np.moveaxis(r0, 0, 1), r1)


def test_halve_segments_keeps_the_spline_and_orders_the_spans():
    rng = np.random.default_rng(3)
    br = np.array([0.0, 0.3, 0.5, 1.0])
    seg = rng.normal(size=(3, 4, 2))
    mask = np.array([True, False, True])
    nb, ns = halve_segments(br, seg, mask)
    assert np.allclose(nb, [0.0, 0.15, 0.3, 0.5, 0.75, 1.0]) and ns.shape == (5, 4, 2)
    for j in range(5):
        parent = int(np.searchsorted(br, nb[j], side="right") - 1)
        v = np.linspace(0, 1, 5)
        t = nb[j] + v * (nb[j + 1] - nb[j])
        local = (t - br[parent]) / (br[parent + 1] - br[parent])
        assert np.allclose(bernstein(ns[j], v), bernstein(seg[parent], local))


# ---- positive weights ------------------------------------------------------------------------


def test_with_positive_weights_refines_negative_control_weights_planar():
    rng = np.random.default_rng(4)
    # Bezier weights (1, -0.2, 1): the weight function (1-t)^2 - 0.4 t (1-t) + t^2 >= 0.4
    m = planar_motion(rng, degree=2, weights=[1.0, -0.2, 1.0])
    assert not m.has_positive_weights()
    p = m.with_positive_weights()
    assert p.has_positive_weights() and type(p) is PlanarMotion
    t = np.linspace(0, 1, 201)
    assert close(normalized(p(t)), normalized(oracle(m)(t)))
    # the same motion with every sign flipped: -M is the same motion
    neg = PlanarMotion(m.degree, m.knots, -np.asarray(m.control))
    pn = neg.with_positive_weights()
    assert pn.has_positive_weights() and close(normalized(pn(t)), normalized(oracle(m)(t)))
    # a weight function with a zero: no positive representation
    with pytest.raises(AbsoluteLineError, match="weight function reaches zero"):
        planar_motion(rng, degree=2, weights=[1.0, -1.0, 1.0]).with_positive_weights()


def test_with_positive_weights_spatial_keeps_the_generator():
    rng = np.random.default_rng(5)
    m = spatial_motion(rng, degree=2)
    neg = SpatialMotion(m.degree, m.knots, -np.asarray(m.control))  # matrix-only, weights < 0
    assert not neg.has_positive_weights() and neg.generator is None
    p = neg.with_positive_weights()
    t = np.linspace(0, 1, 101)
    assert p.has_positive_weights() and close(normalized(p(t)), normalized(oracle(m)(t)))
    # Q0 . Q1 < 0 gives a negative middle control weight; |Q(t)|^2 > 0 (Q never passes 0)
    q = np.array([[0.0, 0, 0, 1], [0, 0, 1, -0.3]])
    g = SpatialMotion.from_quaternion_curve(1, [0, 0, 1, 1], q, rng.normal(size=(2, 4)))
    assert not g.has_positive_weights()
    gp = g.with_positive_weights()
    assert gp.has_positive_weights() and gp.generator is g.generator
    assert close(gp(t), oracle(g)(t)) and close(gp.generator.motion_matrices(t), gp(t))


# ---- equality, repr, JSON --------------------------------------------------------------------


def test_eq_repr_and_json_form_are_shared():
    rng = np.random.default_rng(6)
    for kind in KINDS:
        m = any_motion(rng, kind)
        same = eval(repr(m), {"np": np, type(m).__name__: type(m), "QuaternionCurve": QuaternionCurve})
        assert same == m and type(same) is type(m)
        assert m != m.insert_knot(0.5) and m != 3
        d = m.to_json_dict()
        assert d["format"] == MOTION_FORMAT and d["space"] == kind and d["degree"] == m.degree
        assert d["knots"] == [float(v) for v in m.knots] and np.array_equal(d["control"], m.control)
        with pytest.raises(TypeError):
            hash(m)


# ---- interpolation: one result type ----------------------------------------------------------


def test_planar_and_spatial_interpolation_return_the_same_result_type():
    rng = np.random.default_rng(7)
    planar = interpolate_poses([[0, 0, 0], [1, 0.5, 1.0], [2, 0, 2.0]])
    q = Rotation.random(3, random_state=7).as_quat()
    poses = np.c_[rng.normal(size=(3, 3)), q]
    spatial = interpolate_spatial(poses)
    assert type(planar) is InterpolationResult and type(spatial) is InterpolationResult
    assert isinstance(spatial.motion, SpatialMotion) and spatial.scheme == "classical"
    t = np.linspace(0, 1, 3)
    got = spatial.motion.poses(t)
    assert np.allclose(got[:, :3], poses[:, :3], atol=1e-10)
    r = Rotation.from_quat(got[:, 3:]).as_matrix()
    assert np.allclose(r, Rotation.from_quat(q).as_matrix(), atol=1e-10)
    assert spatial.motion == interpolate_spatial(poses).motion
    assert interpolate_spatial(poses, scheme="classical").requested == "classical"
    assert set(spatial.as_dict()) == set(planar.as_dict())
    with pytest.raises(SchemeNotApplicableError, match="planar poses only"):
        interpolate_spatial(poses, scheme="quartic")
    with pytest.raises(InvalidInputError, match="unknown scheme"):
        interpolate_spatial(poses, scheme="cubic")


def test_checked_times_names_the_bad_entry():
    assert np.array_equal(checked_times([0, 1, 3], 3), [0.0, 1.0, 3.0])
    with pytest.raises(InvalidInputError, match=r"times: expected shape \(3,\)"):
        checked_times([0, 1], 3)
    with pytest.raises(InvalidInputError, match=r"times\[1\]: not finite"):
        checked_times([0, np.nan, 1], 3)
    with pytest.raises(InvalidInputError, match=r"times\[2\]: times must be strictly increasing"):
        checked_times([0, 1, 1], 3)
    with pytest.raises(InvalidInputError, match=r"times: not an array of numbers"):
        checked_times([0, "x", 1], 3)


@settings(max_examples=60, deadline=None)
@given(st.lists(st.one_of(st.integers(-5, 5), st.floats(-3, 3, allow_nan=False)), max_size=30))
def test_sorted_unique_is_numpys_unique(values):
    a = np.asarray(values, dtype=float)
    assert np.array_equal(sorted_unique(a), np.unique(a))
    ints = np.asarray([int(v) for v in values], dtype=np.intp)
    got = sorted_unique(ints)
    assert got.dtype == ints.dtype and np.array_equal(got, np.unique(ints))
    assert np.array_equal(sorted_unique(a.reshape(-1, 1)), np.unique(a))  # flattened
