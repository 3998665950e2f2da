"""Tests of Wagner's C2 quartic scheme (motions/quartic.py), each against an independent
computation: rational Bezier segments evaluated here with numpy (Bernstein sums), finite
differences, closed forms from /work/shared/MATH.md, and invariants."""

from __future__ import annotations

from math import comb

import common
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.interpolate import CubicSpline

from ratmotion.errors import InterpolationError, InvalidInputError, SchemeNotApplicableError
from ratmotion.motions.quartic import (
    adjust_velocities,
    bernstein_product,
    estimate_spline,
    insert_positions,
    interpolate_quartic,
    lambda_system,
    least_moving_point,
    nearest_lambdas,
    quartic_construction,
    rational_quartic_through,
    rotation_coefficients,
    rotation_quadratics,
)

# ------------------------------------------------------------------------------------------
# independent evaluation of rational Bezier segments
# ------------------------------------------------------------------------------------------


def bern(s: np.ndarray, deg: int) -> np.ndarray:
    """Bernstein basis, shape (deg + 1,) + shape(s)."""
    s = np.asarray(s, dtype=float)
    return np.array([comb(deg, k) * (1 - s) ** (deg - k) * s**k for k in range(deg + 1)])


def seg_eval(seg: np.ndarray, s: np.ndarray) -> np.ndarray:
    """Homogeneous matrices of one Bezier segment (5, 3, 3) at local s: shape(s) + (3, 3)."""
    return np.einsum("k...,kij->...ij", bern(s, 4), seg)


def seg_normalized_derivs(seg: np.ndarray, s: float, h: float):
    """Normalized M/M00 and its first two t-derivatives at local s (quotient rule)."""
    M = seg_eval(seg, s)
    d1 = 4 * np.diff(seg, axis=0)
    d2 = 3 * np.diff(d1, axis=0)
    M1 = np.einsum("k,kij->ij", bern(s, 3), d1) / h
    M2 = np.einsum("k,kij->ij", bern(s, 2), d2) / h**2
    return common.normalized_jets(M, M1, M2)


def motion_eval(breaks: np.ndarray, segs: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Normalized matrices at t from Bezier segments: shape(t) + (3, 3)."""
    t = np.asarray(t, dtype=float)
    j = np.clip(np.searchsorted(breaks, t, side="right") - 1, 0, len(segs) - 1)
    s = (t - breaks[j]) / (breaks[j + 1] - breaks[j])
    B = bern(s, 4)  # (5, ...)
    M = np.einsum("k...,...kij->...ij", B, segs[j])
    return M / M[..., :1, :1]


def dense_angle(breaks, segs, t0, t1, n=4001):
    """Unwrapped rotation angle on [t0, t1] from dense samples of the rotation block."""
    ts = np.linspace(t0, t1, n)
    M = motion_eval(breaks, segs, ts)
    return ts, np.unwrap(np.arctan2(M[:, 2, 1], M[:, 1, 1]))


def random_monotone(rng, n_pos, max_step=2.5, min_step=0.0, sign=None):
    n = n_pos - 1
    steps = rng.uniform(min_step, max_step, n)
    steps = np.maximum(steps, 1e-3)
    sgn = sign if sign is not None else rng.choice([-1.0, 1.0])
    phi = rng.uniform(-3, 3) + sgn * np.concatenate([[0.0], np.cumsum(steps)])
    xy = rng.uniform(-5, 5, (n + 1, 2))
    return np.column_stack([xy, phi])


def check_valid(res, poses, times):
    """All the properties a returned quartic motion must have; independent evaluation."""
    m = res.motion
    assert m.degree == 4
    br, segs = m.bezier_segments()
    assert segs.shape[1:] == (5, 3, 3)
    assert np.all(m.weights > 0)
    # inner knots of multiplicity 4, control count 4 s + 1
    k = np.asarray(m.knots)
    inner = k[5:-5]
    vals, counts = np.unique(inner, return_counts=True)
    assert np.all(counts == 4)
    assert m.control.shape[0] == 4 * (len(vals) + 1) + 1
    # interpolation at the given times
    M = motion_eval(br, segs, times)
    scale = 1 + np.abs(poses[:, :2]).max()
    assert np.abs(M[:, 1, 0] - poses[:, 0]).max() < 1e-10 * scale
    assert np.abs(M[:, 2, 0] - poses[:, 1]).max() < 1e-10 * scale
    assert np.abs(M[:, 1, 1] - np.cos(poses[:, 2])).max() < 1e-10
    assert np.abs(M[:, 2, 1] - np.sin(poses[:, 2])).max() < 1e-10
    # C2 of the normalized motion at the inner knots (analytic one-sided derivatives)
    for j in range(1, len(segs)):
        a = seg_normalized_derivs(segs[j - 1], 1.0, br[j] - br[j - 1])
        b = seg_normalized_derivs(segs[j], 0.0, br[j + 1] - br[j])
        for k in range(3):
            assert np.abs(a[k] - b[k]).max() < 1e-7 * (1 + np.abs(a[k]).max())
    # no loops: the turning over each given segment equals Delta phi exactly
    for i in range(len(times) - 1):
        _, ang = dense_angle(br, segs, times[i], times[i + 1], 801)
        assert abs((ang[-1] - ang[0]) - (poses[i + 1, 2] - poses[i, 2])) < 1e-8


# ------------------------------------------------------------------------------------------
# input validation and errors
# ------------------------------------------------------------------------------------------


def test_invalid_input_messages():
    with pytest.raises(InvalidInputError, match="at least 2"):
        interpolate_quartic([[0, 0, 0]])
    with pytest.raises(InvalidInputError, match=r"poses\[1\]\[2\]"):
        interpolate_quartic([[0, 0, 0], [1, 1, np.nan]])
    with pytest.raises(InvalidInputError, match=r"times\[2\]"):
        interpolate_quartic([[0, 0, 0], [1, 1, 1], [2, 0, 2]], [0, 1, 1])
    with pytest.raises(InvalidInputError, match=r"times\[1\]: not finite"):
        interpolate_quartic([[0, 0, 0], [1, 1, 1]], [0, np.inf])
    with pytest.raises(InvalidInputError, match="shape"):
        interpolate_quartic(np.zeros((4, 2)))
    with pytest.raises(InvalidInputError, match="at least 5"):
        interpolate_quartic([[0, 0, 0], [1, 0, 1], [2, 0, 2], [3, 0, 3]], frame_independent=True)


def test_translational_segment_raises_with_segment():
    poses = [[0, 0, 0.0], [1, 0, 0.5], [2, 1, 0.5], [3, 1, 1.0]]
    with pytest.raises(SchemeNotApplicableError) as exc:
        interpolate_quartic(poses)
    assert exc.value.segment == 1
    assert "segment 1" in str(exc.value)


# ------------------------------------------------------------------------------------------
# the steps, each on its own
# ------------------------------------------------------------------------------------------


def test_bernstein_product_against_polynomials():
    rng = np.random.default_rng(0)
    f, g = rng.normal(size=3), rng.normal(size=3)
    s = np.linspace(0, 1, 7)
    lhs = np.einsum("k,ks->s", bernstein_product(f, g), bern(s, 4))
    rhs = (f @ bern(s, 2)) * (g @ bern(s, 2))
    assert np.allclose(lhs, rhs, atol=1e-14)


def test_rotation_quadratic_end_conditions():
    """r(t) = sum B_k R_k: direction phi/2 at both ends (eq. 21), angular velocity phi' there
    (finite differences of 2 atan2(r1, r0)), weights = Bernstein coefficients of |r|^2."""
    phi = np.array([0.3, 1.5, 2.0])
    t = np.array([0.0, 0.4, 1.0])
    om = np.array([2.0, 1.5, 0.0])
    lam = np.array([1.0, 0.7, 1.3])
    R = rotation_quadratics(phi, t, om, lam)
    W, S, C = rotation_coefficients(R)
    for i in range(2):
        h = t[i + 1] - t[i]
        ang = lambda s: 2 * np.arctan2(*(np.einsum("ks,kc->sc", bern(np.atleast_1d(s), 2), R[i]).T[::-1]))
        assert np.isclose(ang(0.0)[0], phi[i])
        assert np.isclose(np.angle(np.exp(1j * (ang(1.0)[0] - phi[i + 1]))), 0.0, atol=1e-12)
        e = 1e-6
        assert np.isclose((ang(e)[0] - ang(0.0)[0]) / e / h, om[i], rtol=1e-4, atol=1e-4)
        assert np.isclose((ang(1.0)[0] - ang(1 - e)[0]) / e / h, om[i + 1], rtol=1e-4, atol=1e-4)
        s = np.linspace(0, 1, 9)
        r = np.einsum("ks,kc->sc", bern(s, 2), R[i])
        assert np.allclose(W[i] @ bern(s, 4), (r**2).sum(1))
        assert np.allclose(S[i] @ bern(s, 4), 2 * r[:, 0] * r[:, 1])
        assert np.allclose(C[i] @ bern(s, 4), r[:, 0] ** 2 - r[:, 1] ** 2)


def test_weights_closed_form_and_math_md_example():
    """w_1 from MATH.md step 4, and its example Delta phi = 1, phi' = -0.5 at both ends,
    lambda = (1, 1): weights (1, -0.49, 0.46, -0.49, 1); zero end velocities give w1 = w3 = 0."""
    rng = np.random.default_rng(1)
    phi = np.array([0.2, 1.1])
    t = np.array([0.0, 0.7])
    om = np.array([1.3, 0.4])
    lam = np.array([0.8, 1.2])
    W, _, _ = rotation_coefficients(rotation_quadratics(phi, t, om, lam))
    s = 0.45
    w1 = 0.7 * 0.8 * (0.8 * 1.3 * np.cos(s) + 1.2 * 0.4) / (4 * np.sin(s))
    assert np.isclose(W[0, 1], w1)
    W, _, _ = rotation_coefficients(rotation_quadratics([0.0, 1.0], [0.0, 1.0], [-0.5, -0.5], [1.0, 1.0]))
    assert np.allclose(W[0], [1, -0.49, 0.46, -0.49, 1], atol=0.006)
    W, _, _ = rotation_coefficients(rotation_quadratics([0.0, 1.0], [0.0, 1.0], [0.0, 0.0], [1.0, 1.0]))
    assert W[0, 1] == 0 and W[0, 3] == 0 and W[0, 2] > 0


def test_lambda_null_space_gives_c2_rotation():
    """Any lambda in the null space of eqs. 27-29 makes phi C2: compare phi'' from both sides
    by second differences of the rotation angle of r (independent of the system)."""
    rng = np.random.default_rng(2)
    phi = np.cumsum(rng.uniform(0.3, 1.2, 6))
    t = np.cumsum(rng.uniform(0.5, 1.0, 6))
    om = rng.uniform(0.8, 1.6, 6) * np.diff(phi).mean() / np.diff(t).mean()
    A = lambda_system(phi, t, om)
    assert A.shape == (4, 6)
    from scipy.linalg import null_space

    N = null_space(A)
    assert N.shape[1] == 2
    for lam in (N[:, 0], N[:, 0] + 0.3 * N[:, 1]):
        R = rotation_quadratics(phi, t, om, lam)
        e = 1e-4
        s = np.array([0, e, 2 * e])
        for i in range(1, 5):
            def ang(j, ss):
                r = np.einsum("ks,kc->sc", bern(ss, 2), R[j])
                return np.unwrap(2 * np.arctan2(r[:, 1], r[:, 0]))
            aL = ang(i - 1, 1 - s)
            aR = ang(i, s)
            hL, hR = t[i] - t[i - 1], t[i + 1] - t[i]
            dL = (aL[0] - 2 * aL[1] + aL[2]) / (e * hL) ** 2
            dR = (aR[0] - 2 * aR[1] + aR[2]) / (e * hR) ** 2
            assert abs(dL - dR) < 2e-2 * (1 + abs(dL))


def test_nearest_lambda_is_projection_of_unit_point():
    rng = np.random.default_rng(3)
    A = rng.normal(size=(3, 5))
    lam, near, how = nearest_lambdas(A)
    assert np.allclose(A @ near, 0, atol=1e-12)
    # independent: least squares over a basis of the null space from an SVD
    _, _, vt = np.linalg.svd(A)
    Nb = vt[3:].T
    c = np.linalg.lstsq(Nb, np.ones(5), rcond=None)[0]
    ref = Nb @ c
    ref = ref if ref.sum() > 0 else -ref
    assert np.allclose(near, ref)


def test_least_moving_point_is_a_minimiser_and_material():
    from ratmotion.motions.planar import pose_to_matrix

    rng = np.random.default_rng(8)
    P = random_monotone(rng, 6)
    q = least_moving_point(P)

    def spread(pt):
        w = pose_to_matrix(P) @ np.array([1.0, *pt])
        return ((w[:, 1:] - w[:, 1:].mean(0)) ** 2).sum()

    for dq in rng.normal(0, 0.1, (5, 2)):
        assert spread(q) <= spread(q + dq)
    A = pose_to_matrix(np.array([1.0, -2.0, 0.4]))
    D = pose_to_matrix(P) @ A
    qa = least_moving_point(np.column_stack([D[:, 1, 0], D[:, 2, 0], P[:, 2] + 0.4]))
    assert np.allclose(A @ np.array([1.0, *qa]), [1.0, *q])  # the same material point


def test_spline_velocity_estimates_match_scipy():
    rng = np.random.default_rng(4)
    P = random_monotone(rng, 7, max_step=1.0, min_step=0.3)
    t = np.linspace(0, 1, 7)
    est = estimate_spline(P, t)
    cs = CubicSpline(t, P, axis=0)
    assert np.allclose(est.velocity(t), cs(t, 1))


def test_rational_quartic_through_five_positions():
    rng = np.random.default_rng(5)
    P = random_monotone(rng, 5, max_step=1.2, min_step=0.4)
    t = np.sort(rng.uniform(0, 3, 5))
    q = rational_quartic_through(P, t)
    pose = q.pose(t)
    assert np.allclose(pose, P, atol=1e-9)
    # velocity by central differences of the poses
    tm = 0.5 * (t[1] + t[2])
    e = 1e-6
    fd = (q.pose(tm + e) - q.pose(tm - e)) / (2 * e)
    assert np.allclose(q.velocity(tm), fd, rtol=1e-5, atol=1e-5)


def test_adjust_velocities_gives_c2_with_positive_lambda():
    """The joint velocity/lambda repair: C2 of phi by independent second differences."""
    phi = np.concatenate([[0.0], np.cumsum([1, 1, 1, 2, 1, 1, 1])])
    t = np.linspace(0, 1, 8)
    P = np.column_stack([np.zeros((8, 2)), phi])
    aug = insert_positions(P, t, estimate_spline(P, t))
    om = aug.velocities[:, 2]
    lam, _, how = nearest_lambdas(lambda_system(phi, t, om))
    assert lam is None and how == "none"  # the paper's eq. 31 has no same-sign solution here
    sigma, lam = adjust_velocities(phi, t, om)
    assert np.all(lam > 0) and np.all(sigma > 0)
    R = rotation_quadratics(phi, t, om * sigma, lam)
    e = 1e-4
    s = np.array([0, e, 2 * e])
    for i in range(1, 7):
        def ang(j, ss):
            r = np.einsum("ks,kc->sc", bern(ss, 2), R[j])
            return np.unwrap(2 * np.arctan2(r[:, 1], r[:, 0]))
        aL, aR = ang(i - 1, 1 - s), ang(i, s)
        h = t[1] - t[0]
        dL = (aL[0] - 2 * aL[1] + aL[2]) / (e * h) ** 2
        dR = (aR[0] - 2 * aR[1] + aR[2]) / (e * h) ** 2
        assert abs(dL - dR) < 2e-2 * (1 + abs(dL))


# ------------------------------------------------------------------------------------------
# the whole scheme
# ------------------------------------------------------------------------------------------


def test_interpolation_structure_and_c2():
    rng = np.random.default_rng(6)
    P = random_monotone(rng, 8, max_step=1.5, min_step=0.4)
    t = np.linspace(0, 1, 8)
    res = interpolate_quartic(P)
    check_valid(res, P, t)
    assert set(np.round(t, 12)) <= set(np.round(res.times, 12))
    br, segs = res.motion.bezier_segments()
    # C2 of the normalized motion at inner knots: analytic one-sided derivatives ...
    for j in range(1, len(segs)):
        hL, hR = br[j] - br[j - 1], br[j + 1] - br[j]
        a = seg_normalized_derivs(segs[j - 1], 1.0, hL)
        b = seg_normalized_derivs(segs[j], 0.0, hR)
        for k in range(3):
            assert np.abs(a[k] - b[k]).max() < 1e-8 * (1 + np.abs(a[k]).max())
        # ... and finite differences on both sides (O(e) accurate)
        e = 1e-4 * min(hL, hR)
        tt = br[j] + e * np.array([-2, -1, 0, 1, 2])
        M = motion_eval(br, segs, tt)
        d2L = (M[2] - 2 * M[1] + M[0]) / e**2
        d2R = (M[4] - 2 * M[3] + M[2]) / e**2
        assert np.abs(d2L - d2R).max() < 1e-2 * (1 + np.abs(d2L).max())
    # the lead's PlanarMotion agrees with the independent evaluation
    ts = np.linspace(0, 1, 57)
    assert np.allclose(res.motion.matrices(ts), motion_eval(br, segs, ts), atol=1e-10)


def test_inflection_inserted_where_end_velocities_oppose_rotation():
    """Data whose spline velocities oppose Delta phi at both ends of a segment (two extrema)
    or have opposite signs (eq. 24): the motion has vanishing angular velocity inside it."""
    phi = np.array([0.0, 1.0, 3.0, 2.9, 5.0, 6.0])
    P = np.column_stack([np.linspace(0, 5, 6), np.sin(np.arange(6)), phi])
    t = np.linspace(0, 1, 6)
    cs = CubicSpline(t, phi)
    w = cs(t, 1)
    d = np.diff(phi)
    bad = np.flatnonzero((w[:-1] * d < 0) | (w[1:] * d < 0))
    both = np.flatnonzero((w[:-1] * d < 0) & (w[1:] * d < 0))
    assert both.size > 0 and bad.size > both.size  # the data have both kinds of segments
    res = interpolate_quartic(P, t)
    check_valid(res, P, t)
    m = res.motion
    for i in bad:
        ts = np.linspace(t[i], t[i + 1], 2001)
        om = m.angular_velocity(ts)
        assert om.min() <= 1e-9 and om.max() >= -1e-9  # a zero of phi' inside
        assert np.any((res.inserted[:, 0] > t[i]) & (res.inserted[:, 0] < t[i + 1]))
    # inserted inflection positions have vanishing angular velocity in the final motion
    con = quartic_construction(P, t)
    infl = [tt for tt, kk in zip(con.positions.times, con.positions.kind) if kk == "inflection"]
    assert infl and np.allclose(m.angular_velocity(np.array(infl)), 0.0, atol=1e-8)


def test_large_steps_get_intermediate_positions():
    P = np.array([[0, 0, 0.0], [1, 0, 3.5], [2, 1, 4.0], [3, 0, 7.5]])
    res = interpolate_quartic(P)
    t = np.linspace(0, 1, 4)
    check_valid(res, P, t)
    full = np.concatenate([P[:, 2], res.inserted[:, 3]])
    tt = np.concatenate([t, res.inserted[:, 0]])
    assert np.all(np.abs(np.diff(full[np.argsort(tt)])) < np.pi)


def test_frame_independence():
    """Interpolating B D_i A gives B M(t) A for rigid B, A (frame_independent=True)."""
    from ratmotion.motions.planar import pose_to_matrix

    rng = np.random.default_rng(7)
    done = 0
    for _ in range(6):
        # smooth data (the quartics of Remark 5 are poor estimates of irregular data)
        t = np.linspace(0, 1, 7) + np.r_[0, rng.uniform(-0.03, 0.03, 5), 0]
        a, b = rng.uniform(3, 6), rng.uniform(-2, 2)
        phi = rng.uniform(-3, 3) + rng.choice([-1, 1]) * (a * t + b * t**2)
        cx, cy = rng.normal(0, 3, 3), rng.normal(0, 3, 3)
        P = np.column_stack([np.polyval(cx, t), np.polyval(cy, t), phi])
        res = interpolate_quartic(P, t, frame_independent=True)
        assert quartic_construction(P, t, frame_independent=True).estimate == "quartics"
        aB, aA = rng.uniform(-3, 3, 2)
        B = pose_to_matrix(np.array([*rng.uniform(-4, 4, 2), aB]))
        A = pose_to_matrix(np.array([*rng.uniform(-4, 4, 2), aA]))
        D = B @ pose_to_matrix(P) @ A
        P2 = np.column_stack([D[:, 1, 0], D[:, 2, 0], P[:, 2] + aA + aB])
        res2 = interpolate_quartic(P2, t, frame_independent=True)
        ts = np.linspace(0, 1, 301)
        M1 = B @ res.motion.matrices(ts) @ A
        M2 = res2.motion.matrices(ts)
        assert np.abs(M1 - M2).max() < 1e-9 * (1 + np.abs(M1).max())
        check_valid(res2, P2, t)
        done += 1
    assert done == 6
    # irregular data: Remark 5 fails on some, the canonical-frame fallback keeps independence
    used = set()
    for _ in range(8):
        P = random_monotone(rng, 8, max_step=2.5, min_step=0.05)
        t = np.linspace(0, 1, 8)
        try:
            con = quartic_construction(P, t, frame_independent=True)
        except InterpolationError:
            continue
        used.add(con.estimate)
        res = interpolate_quartic(P, t, frame_independent=True)
        aB, aA = rng.uniform(-3, 3, 2)
        B = pose_to_matrix(np.array([*rng.uniform(-4, 4, 2), aB]))
        A = pose_to_matrix(np.array([*rng.uniform(-4, 4, 2), aA]))
        D = B @ pose_to_matrix(P) @ A
        P2 = np.column_stack([D[:, 1, 0], D[:, 2, 0], P[:, 2] + aA + aB])
        res2 = interpolate_quartic(P2, t, frame_independent=True)
        ts = np.linspace(0, 1, 301)
        M1 = B @ res.motion.matrices(ts) @ A
        M2 = res2.motion.matrices(ts)
        assert np.abs(M1 - M2).max() < 1e-8 * (1 + np.abs(M1).max())
        check_valid(res2, P2, t)
    assert "canonical" in used
    # the default (spline) estimate depends on the moving frame: not frame independent
    P = random_monotone(rng, 7, max_step=1.3, min_step=0.4)
    r1 = interpolate_quartic(P)
    A = pose_to_matrix(np.array([3.0, -2.0, 0.7]))
    D = pose_to_matrix(P) @ A
    r2 = interpolate_quartic(np.column_stack([D[:, 1, 0], D[:, 2, 0], P[:, 2] + 0.7]))
    ts = np.linspace(0, 1, 101)
    assert np.abs(r1.motion.matrices(ts) @ A - r2.motion.matrices(ts)).max() > 1e-6


@pytest.mark.parametrize(
    "steps, times",
    [
        ([1.12, 0.86, 0.57, 1.07], [0.0, 0.29, 1.04, 6.71, 7.21]),
        ([1.14, 0.31, 0.35, 0.48], [0.0, 0.37, 0.73, 2.65, 3.02]),
        ([0.37, 0.30, 0.53, 0.71], [0.0, 0.94, 8.24, 8.82, 9.38]),
    ],
)
def test_figure7_loop_repaired_or_refused(steps, times):
    """Uneven times where lambda nearest to (1..1) changes sign (Figure 7): that lambda would
    loop (checked by dense sampling of its rotation); the scheme repairs or refuses."""
    phi = np.concatenate([[0.0], np.cumsum(steps)])
    t = np.array(times)
    P = np.column_stack([np.cos(phi) * 3, np.arange(5.0), phi])
    aug = insert_positions(P, t, estimate_spline(P, t))
    lam, near, how = nearest_lambdas(lambda_system(aug.poses[:, 2], aug.times, aug.velocities[:, 2]))
    assert how != "nearest"
    R = rotation_quadratics(aug.poses[:, 2], aug.times, aug.velocities[:, 2], near)
    s = np.linspace(0, 1, 2001)
    turns = []
    for i in range(len(R)):
        r = np.einsum("ks,kc->sc", bern(s, 2), R[i])
        a = np.unwrap(2 * np.arctan2(r[:, 1], r[:, 0]))
        turns.append(a[-1] - a[0])
    assert np.any(np.abs(np.array(turns) - np.diff(aug.poses[:, 2])) > 6.0)  # a 2 pi loop
    try:
        res = interpolate_quartic(P, t)
    except InterpolationError as exc:
        assert "segment" in str(exc)
        return
    check_valid(res, P, t)
    # rotation monotone on every Bezier segment (dense angular velocity)
    br, segs = res.motion.bezier_segments()
    for j in range(len(segs)):
        ts = np.linspace(br[j], br[j + 1], 401)
        om = res.motion.angular_velocity(ts)
        assert np.all(om * np.sign(om.sum()) >= -1e-9 * np.abs(om).max())


@settings(max_examples=25, deadline=None)
@given(
    seed=st.integers(0, 2**31 - 1),
    n_pos=st.integers(3, 9),
    uneven=st.booleans(),
    frame=st.booleans(),
)
def test_random_monotone_data_valid_or_clean_error(seed, n_pos, uneven, frame):
    rng = np.random.default_rng(seed)
    P = random_monotone(rng, n_pos, max_step=2.5, min_step=0.05)
    t = np.linspace(0, 1, n_pos)
    if uneven:
        t = np.cumsum(np.concatenate([[0.0], rng.uniform(0.5, 2.0, n_pos - 1)]))
    try:
        res = interpolate_quartic(P, t, frame_independent=frame and n_pos >= 5)
    except InterpolationError as exc:
        assert "segment" in str(exc)
        return
    check_valid(res, P, t)
    # inserted rows lie on the returned motion
    if len(res.inserted):
        M = res.motion.matrices(res.inserted[:, 0])
        assert np.allclose(M[:, 1:, 0], res.inserted[:, 1:3], atol=1e-9)
        assert np.allclose(M[:, 2, 1], np.sin(res.inserted[:, 3]), atol=1e-9)


def test_success_share_on_random_data():
    """Share of valid quartic motions on 100 random sets (6-10 positions, monotone steps up to
    2.5 rad, uniform times): at least 90 % (the benchmark measures 1000 sets)."""
    rng = np.random.default_rng(20261213)
    ok = 0
    for _ in range(100):
        n_pos = int(rng.integers(6, 11))
        P = random_monotone(rng, n_pos)
        try:
            res = interpolate_quartic(P)
        except InterpolationError:
            continue
        assert np.all(res.motion.weights > 0)
        ok += 1
    assert ok >= 90


def test_figure8_picture(tmp_path):
    """A picture like Wagner's Figure 8: moving figure, control structure, reference point's
    trajectory, for a quartic interpolant (the file is produced and not blank)."""
    from matplotlib.image import imread

    from ratmotion.pictures.drawing import draw_planar_motion

    P = np.array([[0, 0, 0.0], [3, 1, 0.8], [6, 0, 1.4], [9, 2, 2.4], [12, 1, 3.0], [15, 3, 3.6]])
    res = interpolate_quartic(P)
    out = tmp_path / "figure8.png"
    tri = np.array([[-0.8, -0.5], [1.0, -0.5], [0.0, 0.9]])
    draw_planar_motion(res.motion, tri, [out], poses=P, n_positions=15)
    assert out.exists() and out.stat().st_size > 10_000
    img = imread(out)
    assert img.shape[0] > 100 and img.shape[1] > 100
    assert np.std(img[..., :3]) > 0.05  # not a blank canvas
