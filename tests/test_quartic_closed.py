"""Closed (periodic) quartic interpolation and the two readings of eq. 31 (motions/quartic.py),
each checked against an independent computation: rational Bezier segments evaluated here with
numpy (Bernstein sums and the quotient rule), finite differences across the seam, polynomial
fits of the homogeneous point path, scipy's periodic cubic spline, and a KKT solve of the
constrained least squares problem of Remark 6."""

from __future__ import annotations

import json
from math import comb

import common
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.interpolate import CubicSpline
from scipy.linalg import null_space

from ratmotion.errors import InterpolationError, InvalidInputError, SceneError
from ratmotion.motions.interpolate import interpolate_poses
from ratmotion.motions.quartic import (
    DEFAULT_LAMBDA_RULE,
    LAMBDA_RULES,
    closed_lambda_system,
    closed_lambdas,
    interpolate_quartic,
    nearest_lambdas,
    periodic_cubic,
    quartic_construction,
)

# ------------------------------------------------------------------------------------------
# independent evaluation of rational Bezier segments
# ------------------------------------------------------------------------------------------


def bern(s, deg: int) -> np.ndarray:
    """Bernstein basis, shape (deg + 1,) + shape(s)."""
    s = np.asarray(s, dtype=float)
    return np.array([comb(deg, k) * (1 - s) ** (deg - k) * s**k for k in range(deg + 1)])


def normalized_derivs(seg: np.ndarray, s: float, h: float):
    """Normalized M / M00 of one Bezier segment (5, 3, 3) and its first two t-derivatives."""
    d1 = 4 * np.diff(seg, axis=0)
    d2 = 3 * np.diff(d1, axis=0)
    M = np.einsum("k,kij->ij", bern(s, 4), seg)
    M1 = np.einsum("k,kij->ij", bern(s, 3), d1) / h
    M2 = np.einsum("k,kij->ij", bern(s, 2), d2) / h**2
    return common.normalized_jets(M, M1, M2)


def evaluate(breaks: np.ndarray, segs: np.ndarray, t) -> np.ndarray:
    """Normalized matrices at t: shape(t) + (3, 3)."""
    t = np.asarray(t, dtype=float)
    j = np.clip(np.searchsorted(breaks, t, side="right") - 1, 0, len(segs) - 1)
    s = (t - breaks[j]) / (breaks[j + 1] - breaks[j])
    M = np.einsum("k...,...kij->...ij", bern(s, 4), segs[j])
    return M / M[..., :1, :1]


def rel_jump(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.abs(a - b).max() / (1.0 + np.abs(a).max()))


def closing(P: np.ndarray, k: int) -> np.ndarray:
    """Rows P plus the closing row: the first position, its angle plus 2 pi k."""
    return np.vstack([P, [P[0, 0], P[0, 1], P[0, 2] + 2 * np.pi * k]])


def noisy_circle(rng, n: int, k: int = 1, noise: float = 0.2) -> np.ndarray:
    th = np.linspace(0, 2 * np.pi, n + 1)[:-1] + rng.uniform(-noise, noise, n)
    xy = np.c_[3 * np.cos(th), 3 * np.sin(th)] + rng.normal(0, noise, (n, 2))
    return closing(np.c_[xy, k * th + rng.normal(0, 0.1, n) + 0.3], k)


def swinging(rng, n: int) -> np.ndarray:
    """A closed sequence that turns back (k = 0): inflection positions get inserted."""
    th = np.linspace(0, 2 * np.pi, n + 1)[:-1]
    P = np.c_[4 * np.cos(th), 2 * np.sin(th), 1.2 * np.sin(th) + rng.normal(0, 0.05, n)]
    return closing(P, 0)


def check_closed(con, P: np.ndarray, t: np.ndarray, c2_tol: float = 1e-9) -> None:
    """Interpolation, positive weights, C2 at every knot and at the seam, and no loops."""
    br, segs = np.asarray(con.breaks), np.asarray(con.segments)
    assert np.all(segs[:, :, 0, 0] > 0)
    M = evaluate(br, segs, t)
    scale = 1 + np.abs(P[:, :2]).max()
    assert np.abs(M[:, 1:, 0] - P[:, :2]).max() < 1e-12 * scale
    assert np.abs(M[:, 1, 1] - np.cos(P[:, 2])).max() < 1e-12
    assert np.abs(M[:, 2, 1] - np.sin(P[:, 2])).max() < 1e-12
    # C2 at the inner knots and at the seam (end of the last span against start of the first)
    spans = len(segs)
    for j in range(spans):
        left = normalized_derivs(segs[j - 1], 1.0, br[j if j else spans] - br[(j or spans) - 1])
        right = normalized_derivs(segs[j], 0.0, br[j + 1] - br[j])
        for k in range(3):
            assert rel_jump(left[k], right[k]) < c2_tol, (j, k)
    # each given segment turns by exactly phi_{i+1} - phi_i (dense samples)
    for i in range(len(t) - 1):
        ts = np.linspace(t[i], t[i + 1], 401)
        R = evaluate(br, segs, ts)
        ang = np.unwrap(np.arctan2(R[:, 2, 1], R[:, 1, 1]))
        assert abs((ang[-1] - ang[0]) - (P[i + 1, 2] - P[i, 2])) < 1e-9


# ------------------------------------------------------------------------------------------
# closed interpolation
# ------------------------------------------------------------------------------------------


def closed_cases():
    rng = np.random.default_rng(30)
    cases = [(noisy_circle(rng, 6), None), (noisy_circle(rng, 8, k=2), None), (swinging(rng, 7), None)]
    P = noisy_circle(rng, 7, k=-1)
    cases.append((P, np.r_[0, np.cumsum(rng.uniform(0.6, 1.6, 7))]))
    for _ in range(4):
        cases.append((noisy_circle(rng, int(rng.integers(4, 9)), noise=0.35), None))
    return cases


def test_closed_interpolates_c2_at_every_knot_and_the_seam():
    hows = set()
    for rule in LAMBDA_RULES:
        for P, t in closed_cases():
            tt = np.linspace(0, 1, len(P)) if t is None else t
            con = quartic_construction(P, t, closed=True, lambda_rule=rule)
            assert con.closed and con.estimate == "periodic"
            check_closed(con, P, tt)
            hows.add(con.lambda_how)
            if rule == "chart":
                assert con.lambdas[0] == 1.0
    # both ways of step 3 are exercised: the rays of the seam condition and the velocity repair
    assert {"nearest", "velocity"} <= hows


def test_periodicity_up_to_second_order():
    """M, M' and M'' at t_end equal those at t_start: exact one-sided derivatives of the first
    and last Bezier spans, and second differences across the seam of the periodic extension."""
    rng = np.random.default_rng(4)
    P = noisy_circle(rng, 7)
    res = interpolate_quartic(P, closed=True)
    assert res.closed
    br, segs = res.motion.bezier_segments()
    a = normalized_derivs(segs[-1], 1.0, br[-1] - br[-2])
    b = normalized_derivs(segs[0], 0.0, br[1] - br[0])
    for k in range(3):
        assert rel_jump(a[k], b[k]) < 1e-9
    # the library's own derivative evaluation agrees at both ends
    for k in (1, 2):
        d = res.motion.derivative_matrices(np.array([br[0], br[-1]]), k)
        assert rel_jump(d[0], d[1]) < 1e-9
    T = br[-1] - br[0]

    def periodic(tt):
        return evaluate(br, segs, br[0] + np.mod(np.asarray(tt) - br[0], T))

    e = 1e-5 * T  # central differences across the seam: O(e^2) errors
    M = periodic(br[0] + e * np.array([-1.0, 0.0, 1.0]))
    assert rel_jump((M[2] - M[0]) / (2 * e), b[1]) < 1e-7
    # second differences straddle the seam, where the third derivative jumps: O(e) errors,
    # removed by Richardson extrapolation
    e = 1e-4 * T
    M = periodic(br[0] + e * np.array([-1.0, -0.5, 0.0, 0.5, 1.0]))
    D1 = (M[0] - 2 * M[2] + M[4]) / e**2
    D2 = (M[1] - 2 * M[2] + M[3]) / (e / 2) ** 2
    assert rel_jump(2 * D2 - D1, b[2]) < 1e-3 < rel_jump(D1, b[2])


def test_degree_four_by_rational_fit():
    """On each span the homogeneous point path w(t) p(t) (normalized positions times the
    motion's weight function) is a polynomial of degree 4 and not of degree 3."""
    rng = np.random.default_rng(5)
    P = noisy_circle(rng, 6)
    m = interpolate_quartic(P, closed=True).motion
    assert m.degree == 4
    br, _ = m.bezier_segments()
    body = np.array([1.0, 0.7, -0.4])
    exact_deg3 = 0
    for j in range(len(br) - 1):
        s = np.linspace(0.0, 1.0, 13)
        ts = br[j] + s * (br[j + 1] - br[j])
        w = m(ts)[:, 0, 0]
        p = m.matrices(ts) @ body  # normalized world positions (1, x, y)
        f = w[:, None] * p
        V4, V3 = np.vander(s, 5), np.vander(s, 4)
        r4 = f - V4 @ np.linalg.lstsq(V4, f, rcond=None)[0]
        r3 = f - V3 @ np.linalg.lstsq(V3, f, rcond=None)[0]
        assert np.abs(r4).max() < 1e-11 * np.abs(f).max()
        exact_deg3 += np.abs(r3).max() < 1e-6 * np.abs(f).max()
    assert exact_deg3 == 0


def test_inserted_positions_lie_on_the_motion_and_inflections_stop_rotating():
    rng = np.random.default_rng(6)
    P = swinging(rng, 7)
    con = quartic_construction(P, closed=True)
    res = interpolate_quartic(P, closed=True)
    assert len(res.inserted)
    M = res.motion.matrices(res.inserted[:, 0])
    assert np.allclose(M[:, 1:, 0], res.inserted[:, 1:3], atol=1e-12)
    assert np.allclose(M[:, 2, 1], np.sin(res.inserted[:, 3]), atol=1e-12)
    infl = np.array([tt for tt, kk in zip(con.positions.times, con.positions.kind) if kk == "inflection"])
    assert infl.size
    e = 1e-6
    ang = lambda tt: np.arctan2(res.motion.matrices(tt)[..., 2, 1], res.motion.matrices(tt)[..., 1, 1])
    omega = (ang(infl + e) - ang(infl - e)) / (2 * e)
    assert np.abs(omega).max() < 1e-6


def test_periodic_spline_matches_scipy():
    """Step 1 for closed data: the periodic cubic through phi with a gain of 2 pi k equals
    scipy's periodic spline of phi minus a linear drift, plus the drift."""
    rng = np.random.default_rng(7)
    for n in (2, 3, 6):
        t = np.r_[0, np.cumsum(rng.uniform(0.3, 1.5, n))]
        y = rng.normal(size=(n + 1, 3))
        y[-1] = y[0] + [0.0, 0.0, 4 * np.pi]
        drift = 4 * np.pi * (t - t[0]) / (t[-1] - t[0])
        cs = CubicSpline(t, y - np.c_[0 * t, 0 * t, drift], bc_type="periodic")
        ts = np.linspace(t[0], t[-1], 37)
        pc = periodic_cubic(t, y)
        ref = cs(ts) + np.c_[0 * ts, 0 * ts, 4 * np.pi * (ts - t[0]) / (t[-1] - t[0])]
        assert np.allclose(pc(ts), ref, atol=1e-12)
        assert np.allclose(pc(ts, 2), cs(ts, 2), atol=1e-10)


def test_seam_condition_rays_make_phi_c2_at_the_seam():
    """Every ray of the closed lambda system (not only the chosen one) is C2 at the inner
    positions and at the seam: phi'' from both sides by second differences of the angle of
    the parabolas r (independent of the system)."""
    from ratmotion.motions.quartic import rotation_quadratics

    phi = np.array([0.0, 1.1, 2.0, 3.3, 4.4, 2 * np.pi])
    t = np.array([0.0, 0.2, 0.45, 0.6, 0.8, 1.0])
    om = np.full(6, 2 * np.pi) * np.array([1.0, 0.9, 1.1, 1.0, 0.95, 1.0])
    A, Q = closed_lambda_system(phi, t, om)
    N = null_space(A)
    K = N.T @ Q @ N
    mu, V = np.linalg.eigh(K)
    assert mu[0] < 0 < mu[1]
    for sgn in (1, -1):
        lam = N @ (V @ [np.sqrt(mu[1]), sgn * np.sqrt(-mu[0])])
        assert abs(lam @ Q @ lam) < 1e-12 * (lam @ lam)
        R = rotation_quadratics(phi, t, om, lam)
        e = 1e-4
        s = np.array([0, e, 2 * e])

        def ang(j, ss):
            r = np.einsum("ks,kc->sc", bern(ss, 2), R[j])
            return np.unwrap(2 * np.arctan2(r[:, 1], r[:, 0]))

        for i in range(5):  # i = 0: the seam (end of the last segment, start of the first)
            aL, aR = ang(i - 1, 1 - s), ang(i, s)
            hL, hR = t[i] - t[i - 1] if i else t[-1] - t[-2], t[i + 1] - t[i]
            dL = (aL[0] - 2 * aL[1] + aL[2]) / (e * hL) ** 2
            dR = (aR[0] - 2 * aR[1] + aR[2]) / (e * hR) ** 2
            assert abs(dL - dR) < 2e-2 * (1 + abs(dL))
    lam, cands, how = closed_lambdas(A, Q)
    if lam is not None:
        assert how == "nearest" and np.all(lam > 0)


@settings(max_examples=12, deadline=None)
@given(seed=st.integers(0, 2**31 - 1), n=st.integers(3, 9), k=st.sampled_from([-2, -1, 0, 1, 1, 2]))
def test_random_closed_valid_or_clean_error(seed, n, k):
    rng = np.random.default_rng(seed)
    if k == 0:
        P = closing(np.c_[rng.uniform(-5, 5, (n, 2)), rng.uniform(-1.5, 1.5, n)], 0)
    else:
        steps = rng.uniform(0.2, 1.0, n)
        steps *= 2 * np.pi * abs(k) / steps.sum()
        phi = rng.uniform(-3, 3) + np.sign(k) * np.r_[0, np.cumsum(steps)[:-1]]
        P = closing(np.c_[rng.uniform(-5, 5, (n, 2)), phi], k)
    t = np.r_[0, np.cumsum(rng.uniform(0.5, 2.0, n))]
    try:
        con = quartic_construction(P, t, closed=True)
    except InterpolationError as exc:
        assert "segment" in str(exc) or "closed" in str(exc)
        return
    # random data can make very short sub-segments next to inserted inflections: C2 to 1e-7
    check_closed(con, P, t, c2_tol=1e-7)


def test_closed_input_errors():
    P = np.array([[3.0, 0, 0], [0, 3, 2], [-3, 0, 4], [3, 0, 2 * np.pi]])
    with pytest.raises(InvalidInputError, match=r"poses\[3\].*nearest closing position"):
        interpolate_quartic(P + [0, 0, 0.01] * (np.arange(4) == 3)[:, None], closed=True)
    with pytest.raises(InvalidInputError, match=r"poses\[3\]"):
        interpolate_quartic(P + [0, 1e-3, 0] * (np.arange(4) == 3)[:, None], closed=True)
    with pytest.raises(InvalidInputError, match="at least 3"):
        interpolate_quartic(P[[0, 3]], closed=True)
    with pytest.raises(InvalidInputError, match="frame_independent"):
        interpolate_quartic(P, closed=True, frame_independent=True)
    with pytest.raises(InvalidInputError, match="lambda_rule"):
        interpolate_quartic(P, closed=True, lambda_rule="foot")
    # the classical scheme has no closed form; 'auto' takes the quartic scheme
    with pytest.raises(InvalidInputError, match="closed: the classical scheme"):
        interpolate_poses(P, scheme="classical", closed=True)
    with pytest.raises(InvalidInputError, match="lambda_rule: only for the quartic"):
        interpolate_poses(P[:3], scheme="classical", lambda_rule="chart")
    res = interpolate_poses(P, closed=True)
    assert res.scheme == "quartic" and res.fallback_reason is None
    a = normalized_derivs(res.motion.bezier_segments()[1][-1], 1.0, 1.0)[1]
    b = normalized_derivs(res.motion.bezier_segments()[1][0], 0.0, 1.0)[1]
    assert rel_jump(a, b) < 1e-9  # equal spans: the seam's velocity matches
    # the last row is snapped exactly onto the first position
    con = quartic_construction(P + [1e-12, 0, 1e-12] * (np.arange(4) == 3)[:, None], closed=True)
    assert con.positions.poses[-1, 0] == 3.0 and con.positions.poses[-1, 2] == 2 * np.pi


# ------------------------------------------------------------------------------------------
# the two readings of eq. 31
# ------------------------------------------------------------------------------------------


def kkt_chart(A: np.ndarray) -> np.ndarray:
    """min sum (lambda_i - 1)^2 s.t. A lambda = 0, lambda_0 = 1, by its KKT system."""
    m = A.shape[1]
    C = np.vstack([A, np.eye(m)[:1]])
    K = np.block([[2 * np.eye(m), C.T], [C, np.zeros((C.shape[0], C.shape[0]))]])
    rhs = np.concatenate([2 * np.ones(m), np.zeros(A.shape[0]), [1.0]])
    return np.linalg.solve(K, rhs)[:m]


def test_chart_rule_is_remark6_constrained_least_squares():
    rng = np.random.default_rng(11)
    for _ in range(5):
        A = rng.normal(size=(3, 6))
        lam, near, how = nearest_lambdas(A, rule="chart")
        assert near[0] == 1.0
        ref = kkt_chart(A)
        assert np.allclose(near, ref, atol=1e-12)
        assert np.abs(A @ near).max() < 1e-12
        # optimality: feasible perturbations (A d = 0, d_0 = 0) do not decrease the objective
        D = null_space(np.vstack([A, np.eye(6)[:1]]))
        f = lambda v: np.sum((v - 1) ** 2)
        for c in rng.normal(size=(6, D.shape[1])):
            assert f(near + 0.1 * D @ c) >= f(near)
        # the projection reading: N N^T 1 from scipy's null space, sign-normalized
        _, nproj, _ = nearest_lambdas(A, rule="projection")
        N = null_space(A)
        p = N @ (N.T @ np.ones(6))
        assert np.allclose(nproj, p if p.sum() > 0 else -p, atol=1e-12)
        # the two readings differ (as rays, not only by scale)
        assert np.abs(nproj / np.linalg.norm(nproj) - near / np.linalg.norm(near)).max() > 1e-6


def test_chart_rule_with_sign_constraint_matches_scipy():
    """Figure 7's situation (uneven times, the chart point changes sign): the constrained chart
    solution (lambda_0 = 1, lambda_i >= 0.1) equals scipy's SLSQP on the same problem."""
    from scipy.optimize import minimize

    from ratmotion.motions.quartic import estimate_spline, insert_positions, lambda_system

    phi = np.concatenate([[0.0], np.cumsum([1.14, 0.31, 0.35, 0.48])])
    t = np.array([0.0, 0.37, 0.73, 2.65, 3.02])
    P = np.column_stack([np.cos(phi) * 3, np.arange(5.0), phi])
    aug = insert_positions(P, t, estimate_spline(P, t))
    A = lambda_system(aug.poses[:, 2], aug.times, aug.velocities[:, 2])
    lam, near, how = nearest_lambdas(A, rule="chart")
    assert how == "constrained" and near.min() < 0 and lam[0] == 1.0
    m = A.shape[1]
    ref = minimize(
        lambda v: np.sum((v - 1) ** 2), np.ones(m), jac=lambda v: 2 * (v - 1), method="SLSQP",
        constraints=[{"type": "eq", "fun": lambda v: np.r_[A @ v, v[0] - 1]},
                     {"type": "ineq", "fun": lambda v: v - 0.1}],
        options={"ftol": 1e-14, "maxiter": 500},
    )
    assert ref.success and np.allclose(lam, ref.x, atol=1e-6)
    with pytest.raises(InvalidInputError, match="lambda_rule: unknown rule 'foot'"):
        nearest_lambdas(A, rule="foot")


def test_both_rules_give_c2_interpolants_that_differ():
    rng = np.random.default_rng(12)
    differ = by_eq31 = 0
    for _ in range(6):
        n = int(rng.integers(5, 9))
        steps = rng.uniform(0.4, 1.2, n - 1)
        P = np.c_[rng.uniform(-4, 4, (n, 2)), np.r_[0, np.cumsum(steps)]]
        t = np.linspace(0, 1, n)
        ms, hows = {}, set()
        for rule in LAMBDA_RULES:
            con = quartic_construction(P, lambda_rule=rule)
            br, segs = np.asarray(con.breaks), np.asarray(con.segments)
            assert np.all(segs[:, :, 0, 0] > 0)
            M = evaluate(br, segs, t)
            assert np.abs(M[:, 1:, 0] - P[:, :2]).max() < 1e-10 * (1 + np.abs(P).max())
            for j in range(1, len(segs)):
                a = normalized_derivs(segs[j - 1], 1.0, br[j] - br[j - 1])
                b = normalized_derivs(segs[j], 0.0, br[j + 1] - br[j])
                for k in range(3):
                    assert rel_jump(a[k], b[k]) < 1e-8
            if rule == "chart":
                assert con.lambdas[0] == 1.0
            ms[rule] = evaluate(br, segs, np.linspace(0, 1, 101))
            hows.add(con.lambda_how)
        if hows <= {"nearest", "constrained"}:  # lambda by eq. 31 (not the velocity repair)
            by_eq31 += 1
            differ += np.abs(ms["projection"] - ms["chart"]).max() > 1e-6
    assert by_eq31 >= 2 and differ == by_eq31
    assert DEFAULT_LAMBDA_RULE == "projection"
    assert interpolate_poses(P, lambda_rule="chart").scheme == "quartic"


# ------------------------------------------------------------------------------------------
# scene files and the interpolate command
# ------------------------------------------------------------------------------------------

SCENE = """format = "ratmotion-scene/1"
name = "loop"
space = "planar"
[body]
polygon = [[-0.5, -0.25], [0.5, -0.25], [0.5, 0.25], [-0.5, 0.25]]
[motion]
poses = [[3.0, 0.0, 1.5], [0.2, 3.0, 3.1], [-3.0, 0.1, 4.6], [0.0, -2.8, 6.4],
         [3.0, 0.0, 7.783185307179586]]
"""


def test_scene_motion_closed_and_lambda_rule(tmp_path):
    import tomllib

    from ratmotion.planning.scene.loader import parse_scene
    from ratmotion.planning.scene.motion import scene_motion
    from ratmotion.planning.scene.types import _LAMBDA_RULES

    assert _LAMBDA_RULES == LAMBDA_RULES
    doc = tomllib.loads(SCENE + 'scheme = "quartic"\nclosed = true\nlambda_rule = "chart"\n')
    scene = parse_scene(doc, tmp_path / "loop.toml")
    assert scene.motion.closed and scene.motion.lambda_rule == "chart"
    again = parse_scene(scene.to_dict(), tmp_path / "loop.toml")
    assert again == scene
    motion, info = scene_motion(scene)
    assert info["scheme"] == "quartic"
    br, segs = motion.bezier_segments()
    a = normalized_derivs(segs[-1], 1.0, br[-1] - br[-2])
    b = normalized_derivs(segs[0], 0.0, br[1] - br[0])
    assert all(rel_jump(a[k], b[k]) < 1e-9 for k in range(3))
    plain = parse_scene(tomllib.loads(SCENE), tmp_path / "loop.toml")
    assert not plain.motion.closed and plain.motion.lambda_rule is None
    assert "closed" not in plain.to_dict()["motion"]

    def problems(extra: str, text: str = SCENE) -> str:
        with pytest.raises(SceneError) as exc:
            parse_scene(tomllib.loads(text + extra), tmp_path / "loop.toml")
        return str(exc.value)

    assert "motion.closed: the classical scheme" in problems('scheme = "classical"\nclosed = true\n')
    assert "motion.lambda_rule: only for the quartic" in problems('scheme = "classical"\nlambda_rule = "chart"\n')
    assert "motion.lambda_rule: unknown value 'chrt'" in problems('lambda_rule = "chrt"\n')
    assert "motion.closed: expected true or false" in problems("closed = 1\n")
    bad = SCENE.replace("7.783185307179586", "7.78")
    assert "motion.poses[4]: a closed motion ends at its first pose" in problems("closed = true\n", bad)
    spatial = """format = "ratmotion-scene/1"
name = "s"
space = "spatial"
[body]
box = [0.4, 0.2, 0.1]
[motion]
poses = [[0, 0, 0, 0, 0, 0, 1], [1, 0, 0, 0, 0, 0.38268343236509, 0.92387953251129],
         [0, 0, 0, 0, 0, 0, 1]]
"""
    assert "motion.closed: spatial scenes have no closed scheme" in problems("closed = true\n", spatial)
    (tmp_path / "m.json").write_text(json.dumps({"x": 1}))
    file_scene = SCENE.split("[motion]")[0] + '[motion]\nfile = "m.json"\nclosed = true\n'
    assert "motion.closed: only with poses" in problems("", file_scene)


def test_interpolate_command_on_a_closed_scene(tmp_path, capsys):
    from ratmotion.cli.main import main
    from ratmotion.motions.motion_json import read_motion

    scene = tmp_path / "loop.toml"
    scene.write_text(SCENE + "closed = true\n")
    out = tmp_path / "m.json"
    assert main(["interpolate", str(scene), "-o", str(out)]) == 0
    m = read_motion(out)
    br, segs = m.bezier_segments()
    a = normalized_derivs(segs[-1], 1.0, br[-1] - br[-2])
    b = normalized_derivs(segs[0], 0.0, br[1] - br[0])
    assert all(rel_jump(a[k], b[k]) < 1e-9 for k in range(3))
    assert np.all(m.weights > 0) and m.degree == 4
    bad = tmp_path / "bad.toml"
    bad.write_text(SCENE.replace("7.783185307179586", "7.8") + "closed = true\n")
    capsys.readouterr()
    assert main(["interpolate", str(bad)]) == 2
    err = capsys.readouterr().err
    assert "bad.toml: motion.poses[4]: a closed motion ends at its first pose" in err
    assert "Traceback" not in err
