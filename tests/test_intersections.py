"""Trajectory intersections (Wagner 1995, Remark 2) against closed forms (rotations: circles;
translations: segments) and dense sampling with root polishing (brentq, Newton)."""

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st
from scipy.optimize import brentq

from ratmotion.errors import InvalidInputError
from ratmotion.motions import intersections as X
from ratmotion.motions.interpolate import interpolate_classical
from ratmotion.motions.planar import PlanarMotion, pose_to_image, pose_to_matrix

TOL = 1e-9
SLACK = 1e-11  # polished roots are accurate to far below the bracket width


# ---- oracles --------------------------------------------------------------------------------
def rotation_about(C, phi_a, phi_b):
    """The rational rotation about C from phi_a to phi_b: a straight image line (degree 1 in
    P3, degree 2 motion), and the parameter of a given angle in closed form."""
    C = np.asarray(C, float)

    def pose(phi):
        R = np.array([[np.cos(phi), -np.sin(phi)], [np.sin(phi), np.cos(phi)]])
        return np.r_[C - R @ C, phi]

    dA, dB = pose_to_image(pose(phi_a)), pose_to_image(pose(phi_b))
    m = PlanarMotion.from_image_curve(1, [0, 0, 1, 1], np.stack([dA, dB]))

    def param(phi):
        # d0(t) cos(phi/2) - d3(t) sin(phi/2) = 0 is linear in t
        gA = dA[0] * np.cos(phi / 2) - dA[3] * np.sin(phi / 2)
        gB = dB[0] * np.cos(phi / 2) - dB[3] * np.sin(phi / 2)
        return gA / (gA - gB)

    return m, param


def circle_circle(c1, r1, c2, r2):
    c1, c2 = np.asarray(c1, float), np.asarray(c2, float)
    d = np.linalg.norm(c2 - c1)
    a = (r1**2 - r2**2 + d**2) / (2 * d)
    h = np.sqrt(max(r1**2 - a**2, 0.0))
    e = (c2 - c1) / d
    base = c1 + a * e
    return [base + h * np.array([-e[1], e[0]]), base - h * np.array([-e[1], e[0]])]


def angles_on(motion_param, C, p, X_pts):
    """Parameters in [0, 1] at which body point p (rotating about C) is at the points X_pts."""
    C, p = np.asarray(C, float), np.asarray(p, float)
    a0 = np.arctan2(*(p - C)[::-1])
    out = []
    for Xp in X_pts:
        t = motion_param(np.arctan2(*(Xp - C)[::-1]) - a0)
        out.append(t if 0 <= t <= 1 else None)
    return out


def covered(x, lo, hi, slack=SLACK):
    return bool(np.any((lo - slack <= x) & (x <= hi + slack)))


def signed_distance(motion, p, line):
    """Vectorized in t: l0 + (l1, l2) . x(t) from the motion's evaluation."""
    return lambda t: line[0] + motion.transform_points(t, [p])[..., 0, :] @ line[1:]


def power(motion, p, c, r):
    return lambda t: np.sum((motion.transform_points(t, [p])[..., 0, :] - c) ** 2, axis=-1) - r * r


def sampled_roots(f, a, b, n=3001):
    """Sign changes of f on a dense grid, polished by brentq."""
    t = np.linspace(a, b, n)
    v = f(t)
    idx = np.flatnonzero(v[:-1] * v[1:] < 0)
    return [brentq(f, t[i], t[i + 1], xtol=1e-15, rtol=4 * np.finfo(float).eps) for i in idx]


def check_scalar(res, f, a, b):
    """Every sampled crossing lies in a CROSSING bracket; every CROSSING bracket has opposite
    signs at its ends (evaluated independently); crossing brackets are at most TOL wide."""
    roots = sampled_roots(f, a, b)
    cr = res.status == X.CROSSING
    for r in roots:
        assert covered(r, res.lo[cr], res.hi[cr]), (r, res.lo, res.hi, res.status)
    for lo, hi in zip(res.lo[cr], res.hi[cr]):
        assert f(max(lo, a)) * f(min(hi, b)) <= 0
        assert hi - lo <= TOL + 1e-13
    return roots


def random_motion(poses, seed):
    rng = np.random.default_rng(seed)
    times = np.cumsum(rng.uniform(0.5, 1.5, len(poses)))
    return interpolate_classical(np.array(poses), times)[0]


poses_st = st.lists(st.tuples(st.floats(-3, 3), st.floats(-3, 3), st.floats(-2.5, 2.5)),
                    min_size=3, max_size=4)


# ---- closed forms ---------------------------------------------------------------------------
def test_translation_meets_a_line_at_the_closed_form_parameter():
    u0, u1 = np.array([0.0, 0.0]), np.array([4.0, 1.0])
    m = PlanarMotion(1, [0, 0, 1, 1], pose_to_matrix(np.array([[*u0, 0], [*u1, 0]])))
    p = np.array([0.5, 0.3])
    line = X.line_through([1.5, -5], [2.5, 5])
    n, c = line[1:], -line[0]
    t_star = (c - n @ (p + u0)) / (n @ (u1 - u0))
    res = X.line_crossings(m, p, line, tol=TOL)
    assert list(res.status) == [X.CROSSING] and res.simple[0]
    assert res.lo[0] <= t_star <= res.hi[0] and res.hi[0] - res.lo[0] <= TOL


def test_translation_along_the_line_is_coincident_and_parallel_line_is_never_met():
    m = PlanarMotion(1, [0, 0, 1, 1], pose_to_matrix(np.array([[0, 0, 0], [4, 0, 0]])))
    res = X.line_crossings(m, [0.5, 0.3], X.line_through([0, 0.3], [1, 0.3]))
    assert list(res.status) == [X.COINCIDENT] and res.lo[0] <= 0 and res.hi[0] >= 1
    assert len(X.line_crossings(m, [0.5, 0.3], X.line_through([0, 0.31], [1, 0.31]))) == 0


def test_rotation_trajectory_meets_a_circle_where_two_circles_meet():
    C, p = np.array([1.0, 2.0]), np.array([3.0, 2.5])
    m, param = rotation_about(C, -0.5, 2.8)
    c2, r2 = np.array([1.0, 4.5]), 1.2
    expect = [t for t in angles_on(param, C, p, circle_circle(C, np.linalg.norm(p - C), c2, r2)) if t is not None]
    assert len(expect) == 2  # the example meets the circle twice
    res = X.circle_crossings(m, p, c2, r2, tol=TOL)
    assert list(res.status) == [X.CROSSING] * 2 and res.simple.all()
    for t in expect:
        assert covered(t, res.lo, res.hi)
    # the trajectory's own circle is met everywhere
    own = X.circle_crossings(m, p, C, np.linalg.norm(p - C))
    assert list(own.status) == [X.COINCIDENT]


def test_rotation_trajectory_meets_a_line_in_closed_form():
    C, p = np.array([1.0, 2.0]), np.array([3.0, 2.5])
    m, param = rotation_about(C, 0.3, 4.0)
    rho = np.linalg.norm(p - C)
    # the line y = 2.8 meets the circle at x = 1 +- sqrt(rho^2 - 0.64)
    h = np.sqrt(rho**2 - 0.8**2)
    pts = [np.array([1 + h, 2.8]), np.array([1 - h, 2.8])]
    expect = [t for t in angles_on(param, C, p, pts) if t is not None]
    res = X.line_crossings(m, p, X.line_through([0, 2.8], [1, 2.8]), tol=TOL)
    assert len(expect) == len(res) >= 1 and set(res.status) == {X.CROSSING}
    for t in expect:
        assert covered(t, res.lo, res.hi)


def test_tangential_touching_is_possible_never_a_certified_crossing():
    """The unit circle (rotation of (1, 0) about the origin) touches y = 1 and the circle of
    radius 1 about (0, 2) at angle pi/2; a line slightly lower is crossed twice."""
    m, param = rotation_about([0, 0], 0.0, np.pi)
    t_touch = param(np.pi / 2)
    for res in (X.line_crossings(m, [1, 0], X.line_through([0, 1], [1, 1])),
                X.circle_crossings(m, [1, 0], [0, 2], 1.0)):
        # f stays within rounding of zero over a stretch of width ~ sqrt(eps): one bracket
        assert list(res.status) == [X.POSSIBLE] and not res.simple.any()
        assert res.lo[0] <= t_touch <= res.hi[0] and res.hi[0] - res.lo[0] < 1e-6
    low = X.line_crossings(m, [1, 0], X.line_through([0, 1 - 1e-3], [1, 1 - 1e-3]))
    expect = [param(np.pi / 2 - a) for a in (np.arccos(1 - 1e-3), -np.arccos(1 - 1e-3))]
    assert list(low.status) == [X.CROSSING] * 2 and low.resolved
    for t in expect:
        assert covered(t, low.lo, low.hi)


def test_two_rotations_meet_where_their_circles_meet():
    C1, p = np.array([0.0, 0.0]), np.array([2.0, 0.0])
    C2, q = np.array([2.5, 0.5]), np.array([1.0, 0.0])
    m1, par1 = rotation_about(C1, -1.0, 2.0)
    m2, par2 = rotation_about(C2, -0.5, 3.5)
    pts = circle_circle(C1, np.linalg.norm(p - C1), C2, np.linalg.norm(q - C2))
    s, t = angles_on(par1, C1, p, pts), angles_on(par2, C2, q, pts)
    expect = [(a, b) for a, b in zip(s, t) if a is not None and b is not None]
    assert expect
    res = X.trajectory_meetings(m1, p, q, other=m2, tol=TOL)
    assert len(res) == len(expect) and set(res.status) == {X.CROSSING} and res.resolved
    for a, b in expect:
        assert any(s0 - SLACK <= a <= s1 + SLACK and t0 - SLACK <= b <= t1 + SLACK
                   for (s0, s1), (t0, t1) in zip(res.s, res.t))


def test_tangent_trajectories_give_possible_boxes_that_cover_the_touching_point():
    m1, par1 = rotation_about([0, 0], -1.0, 1.0)  # (1, 0) on the unit circle about the origin
    m2, par2 = rotation_about([2, 0], -1.0, 1.0)  # (1, 0) on the unit circle about (2, 0)
    res = X.trajectory_meetings(m1, [1, 0], [1, 0], other=m2, max_pairs=1024)
    s, t = par1(0.0), par2(0.0)
    assert len(res) >= 1 and set(res.status) == {X.POSSIBLE}
    assert np.any((res.s[:, 0] <= s) & (s <= res.s[:, 1]) & (res.t[:, 0] <= t) & (t <= res.t[:, 1]))


def test_concentric_trajectories_never_meet_and_equal_ones_are_covered():
    C = np.array([1.0, 2.0])
    m, _ = rotation_about(C, -0.5, 2.5)
    assert len(X.trajectory_meetings(m, [3, 2], [1, 0.5])) == 0  # radii 2 and 1.5
    # radii 2 and 2: the circles coincide; phi(t) = phi(s) + pi/2 on the overlap
    res = X.trajectory_meetings(m, [3, 2], [1, 0], max_pairs=512)
    assert not res.resolved and set(res.status) == {X.POSSIBLE}
    # world angles: p's is phi(s), q's is phi(t) - pi/2
    grid = np.linspace(0, 1, 20001)
    phis = m.angles(grid)
    s = np.linspace(0, 1, 101)
    target = m.angles(s) + np.pi / 2
    inside = target <= phis[-1]
    t = np.interp(target[inside], phis, grid)
    assert inside.sum() > 10
    for si, ti in zip(s[inside], t):
        assert np.any((res.s[:, 0] <= si) & (si <= res.s[:, 1]) & (res.t[:, 0] - 1e-6 <= ti) & (ti <= res.t[:, 1] + 1e-6))


# ---- random motions: dense sampling ---------------------------------------------------------
@settings(deadline=None, max_examples=12)
@given(poses=poses_st, seed=st.integers(0, 2**16), p=st.tuples(st.floats(-2, 2), st.floats(-2, 2)),
       a=st.tuples(st.floats(-3, 3), st.floats(-3, 3)), ang=st.floats(0, np.pi))
def test_line_crossings_cover_every_sampled_crossing(poses, seed, p, a, ang):
    m = random_motion(poses, seed)
    line = X.line_through(a, np.array(a) + [np.cos(ang), np.sin(ang)])
    res = X.line_crossings(m, p, line, tol=TOL)
    check_scalar(res, signed_distance(m, np.array(p), line), *m.t_range)


@settings(deadline=None, max_examples=12)
@given(poses=poses_st, seed=st.integers(0, 2**16), p=st.tuples(st.floats(-2, 2), st.floats(-2, 2)),
       c=st.tuples(st.floats(-3, 3), st.floats(-3, 3)), r=st.floats(0.3, 4))
def test_circle_crossings_cover_every_sampled_crossing(poses, seed, p, c, r):
    m = random_motion(poses, seed)
    res = X.circle_crossings(m, p, c, r, tol=TOL)
    check_scalar(res, power(m, np.array(p), np.array(c), r), *m.t_range)


def sampled_meetings(m1, p, m2, q, n=400):
    """Meetings of two trajectories from dense sampling: pairs of polyline segments whose
    boxes, grown by half a segment, overlap, polished by Newton's method on P(s) - Q(t) with
    the motions' own derivatives (converged roots only, repeats within 1e-9 merged)."""
    s = np.linspace(*m1.t_range, n)
    t = np.linspace(*m2.t_range, n)
    P, Q = m1.transform_points(s, [p])[:, 0], m2.transform_points(t, [q])[:, 0]
    gp = 0.5 * np.linalg.norm(np.diff(P, axis=0), axis=1)[:, None]
    gq = 0.5 * np.linalg.norm(np.diff(Q, axis=0), axis=1)[:, None]
    plo, phi = np.minimum(P[:-1], P[1:]) - gp, np.maximum(P[:-1], P[1:]) + gp
    qlo, qhi = np.minimum(Q[:-1], Q[1:]) - gq, np.maximum(Q[:-1], Q[1:]) + gq
    near = np.all((plo[:, None] <= qhi[None]) & (qlo[None] <= phi[:, None]), axis=-1)
    cells = np.argwhere(near)

    x = np.stack([0.5 * (s[cells[:, 0]] + s[cells[:, 0] + 1]), 0.5 * (t[cells[:, 1]] + t[cells[:, 1] + 1])], -1)
    hom_p, hom_q = np.r_[1.0, p], np.r_[1.0, q]
    for _ in range(30):  # Newton on P(s) - Q(t) = 0, all candidates at once
        x[:, 0] = np.clip(x[:, 0], *m1.t_range)
        x[:, 1] = np.clip(x[:, 1], *m2.t_range)
        F = m1.matrices(x[:, 0])[:, 1:] @ hom_p - m2.matrices(x[:, 1])[:, 1:] @ hom_q
        Jp = m1.derivative_matrices(x[:, 0], 1)[:, 1:] @ hom_p
        Jq = -(m2.derivative_matrices(x[:, 1], 1)[:, 1:] @ hom_q)
        det = Jp[:, 0] * Jq[:, 1] - Jp[:, 1] * Jq[:, 0]
        det = np.where(np.abs(det) > 1e-300, det, 1e-300)
        x = x - np.stack([(Jq[:, 1] * F[:, 0] - Jq[:, 0] * F[:, 1]) / det,
                          (Jp[:, 0] * F[:, 1] - Jp[:, 1] * F[:, 0]) / det], -1)
    ok = ((m1.t_range[0] <= x[:, 0]) & (x[:, 0] <= m1.t_range[1]) & (m2.t_range[0] <= x[:, 1])
          & (x[:, 1] <= m2.t_range[1]))
    x = x[ok]
    F = m1.transform_points(x[:, 0], [p])[:, 0] - m2.transform_points(x[:, 1], [q])[:, 0]
    x = x[np.abs(F).max(axis=1) < 1e-11]
    return x[np.unique(np.round(x, 9), axis=0, return_index=True)[1]] if len(x) else x


@settings(deadline=None, max_examples=10)
@given(poses=poses_st, seed=st.integers(0, 2**16), p=st.tuples(st.floats(-2, 2), st.floats(-2, 2)),
       q=st.tuples(st.floats(-2, 2), st.floats(-2, 2)))
def test_trajectory_meetings_cover_sampled_meetings_and_points_coincide(poses, seed, p, q):
    m = random_motion(poses, seed)
    p, q = np.array(p), np.array(q)
    if np.linalg.norm(p - q) < 1e-3:
        return
    res = X.trajectory_meetings(m, p, q, tol=TOL)
    for s, t in sampled_meetings(m, p, m, q):
        assert any(s0 - 1e-10 <= s <= s1 + 1e-10 and t0 - 1e-10 <= t <= t1 + 1e-10
                   for (s0, s1), (t0, t1) in zip(res.s, res.t)), (s, t, res.s, res.t)
    grid = np.linspace(*m.t_range, 2001)
    pts = m.transform_points(grid, [p, q])
    speed = (np.linalg.norm(np.diff(pts, axis=0), axis=-1) / np.diff(grid)[:, None]).max()
    for s, t in res.crossings:
        gap = np.linalg.norm(m.transform_points(s, [p])[0] - m.transform_points(t, [q])[0])
        assert gap <= 2 * (2 * speed + 1) * TOL


# ---- the oracles can fail: a shrunk bound loses crossings ------------------------------------
def test_a_shrunk_rounding_bound_loses_a_line_crossing(monkeypatch):
    """With the coefficient bound replaced by a negative one (hulls shrunk), pieces holding a
    crossing are pruned and the sampling oracle catches it."""
    C, p = np.array([1.0, 2.0]), np.array([3.0, 2.5])
    m, _ = rotation_about(C, 0.3, 4.0)
    line = X.line_through([0, 2.8], [1, 2.8])
    f = signed_distance(m, p, line)
    check_scalar(X.line_crossings(m, p, line), f, 0, 1)
    monkeypatch.setattr(X, "rounding_margin", lambda scale, **kw: -0.05 * np.asarray(scale))
    with pytest.raises(AssertionError):
        check_scalar(X.line_crossings(m, p, line), f, 0, 1)


def test_a_shrunk_hull_margin_loses_a_trajectory_meeting(monkeypatch):
    C1, p = np.array([0.0, 0.0]), np.array([2.0, 0.0])
    C2, q = np.array([2.5, 0.5]), np.array([1.0, 0.0])
    m1, _ = rotation_about(C1, -1.0, 2.0)
    m2, _ = rotation_about(C2, -0.5, 3.5)
    assert len(X.trajectory_meetings(m1, p, q, other=m2)) == 1
    monkeypatch.setattr(X, "rounding_margin", lambda scale, **kw: -0.05 * np.asarray(scale))
    assert len(X.trajectory_meetings(m1, p, q, other=m2)) == 0


# ---- values and bad input -------------------------------------------------------------------
def test_results_are_read_only_and_bad_input_is_named():
    m, _ = rotation_about([0, 0], 0.0, 2.0)
    res = X.line_crossings(m, [1, 0], X.line_through([0, 0.5], [1, 0.5]))
    with pytest.raises(ValueError):
        res.lo[0] = 0.0
    with pytest.raises(AttributeError):
        res.tolerance = 1.0  # type: ignore[misc]
    for call, match in [
        (lambda: X.line_crossings(m, [1, 0], [1, 0, 0]), "line"),
        (lambda: X.line_crossings(m, [1, 0], [0, 1, 0], tol=0), "tol"),
        (lambda: X.circle_crossings(m, [1, 0], [0, 0], -1), "radius"),
        (lambda: X.circle_crossings(m, [1, 0, 2], [0, 0], 1), "point"),
        (lambda: X.trajectory_meetings(m, [1, 0], [1, 0]), "q"),
        (lambda: X.trajectory_meetings("m", [1, 0], [1, 0]), "motion"),
        (lambda: X.line_through([1, 1], [1, 1]), "b"),
    ]:
        with pytest.raises(InvalidInputError, match=match):
            call()
