"""Normal-distance fitting of spherical four-bars (ASME 1998, problem 2, after Ravani & Roth):
the normal residual against the true distance to the constraint surface on S^3 (a constrained
minimisation), its tangent gradient against finite differences, and the synthesis with
``residual="normal"``: noise-free recovery, frame independence, more starts never worse, and
on noisy data a mean true distance (by dense independent sampling of the coupler motion) no
worse than the algebraic fit's."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.optimize import minimize
from scipy.spatial.transform import Rotation

from ratmotion.errors import InvalidInputError
from ratmotion.motions.fourbar import dyad_distance, dyad_matrix
from ratmotion.motions.fourbar_constrained import normal_constraint_residual
from ratmotion.motions.fourbar_fit import (
    dyad_normal_residual,
    dyad_surface_distance,
    quadric_normal_residual,
    refine_normal,
)
from ratmotion.motions.fourbar_synthesis import fit_dyads, synthesize_fourbar, synthesize_from_motion, synthesize_resampled
from ratmotion.motions.spatial import interpolate_spherical
from test_fourbar_frames import link_angles_match, random_cases, rotate_body, rotate_world

_CASES = random_cases(20, seed=0)
_NOISY = random_cases(3, seed=1, sigma=1e-2, positions=20)


def _unit(v):
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


def _random_dyad(rng):
    return _unit(rng.standard_normal(3)), _unit(rng.standard_normal(3)), rng.uniform(0.3, 2.8)


def _on_surface(m, p, rho, rng):
    """A unit quaternion q with angle(R(q) p, m) = rho: a random rotation followed by the
    rotation about x x m that puts x = R p at the angle rho from m."""
    r0 = Rotation.from_quat(_unit(rng.standard_normal(4)))
    x = r0.apply(p)
    alpha = np.arccos(np.clip(x @ m, -1, 1))
    axis = _unit(np.cross(x, m))
    return (Rotation.from_rotvec(axis * (alpha - rho)) * r0).as_quat()


def _tangent(q, rng):
    d = rng.standard_normal(4)
    d -= (d @ q) * q
    return _unit(d)


def _true_distance(f, q):
    """Image-space distance of q to {r : r^T F r = 0, |r| = 1} by constrained minimisation of
    the chord |r - q|^2 (SLSQP), as the angle 2 arcsin(|r - q| / 2)."""
    res = minimize(lambda r: np.sum((r - q) ** 2), q, jac=lambda r: 2 * (r - q), method="SLSQP",
                   constraints=[{"type": "eq", "fun": lambda r: r @ f @ r, "jac": lambda r: 2 * f @ r},
                                {"type": "eq", "fun": lambda r: r @ r - 1.0, "jac": lambda r: 2 * r}],
                   options={"ftol": 1e-16, "maxiter": 200})
    r = res.x
    assert abs(r @ f @ r) < 1e-10 and abs(r @ r - 1) < 1e-10
    return 2.0 * np.arcsin(min(np.linalg.norm(r - q) / 2.0, 1.0))


def test_tangent_gradient_against_finite_differences():
    """|grad_T f| of the quadric form on S^3, against central differences of f(q) along an
    orthonormal basis of the tangent space, and the closed form (cos a - cos rho)/(2 sin a)."""
    rng = np.random.default_rng(3)
    for _ in range(5):
        m, p, rho = _random_dyad(rng)
        f = dyad_matrix(p, m, rho)
        q = _unit(rng.standard_normal(4))
        basis = np.linalg.svd(np.eye(4) - np.outer(q, q))[0][:, :3]  # tangent space at q
        h = 1e-6

        def form(r):
            r = r / np.linalg.norm(r)
            return r @ f @ r

        g = np.array([(form(q + h * e) - form(q - h * e)) / (2 * h) for e in basis.T])
        want = form(q) / np.linalg.norm(g)
        assert quadric_normal_residual(f, q) == pytest.approx(want, rel=1e-7)
        assert dyad_normal_residual(m, p, rho, q) == pytest.approx(want, rel=1e-7)


def test_normal_residual_is_the_distance_to_first_order():
    """Points moved off the surface by t along a random tangent direction: the normal residual
    over the true distance (a constrained minimisation on S^3) tends to 1, the gap shrinking
    like t; the closed-form distance |alpha - rho| / 2 agrees with the minimisation."""
    rng = np.random.default_rng(7)
    for _ in range(4):
        m, p, rho = _random_dyad(rng)
        f = dyad_matrix(p, m, rho)
        q0 = _on_surface(m, p, rho, rng)
        d = _tangent(q0, rng)
        gaps = []
        for t in (1e-1, 1e-2, 1e-3):
            q = np.cos(t) * q0 + np.sin(t) * d
            true = _true_distance(f, q)
            assert dyad_surface_distance(m, p, rho, q) == pytest.approx(true, rel=1e-6)
            ratio = abs(quadric_normal_residual(f, q)) / true
            gaps.append(abs(ratio - 1.0))
        assert gaps[2] < 2e-2 and gaps[2] < 0.2 * gaps[1] + 1e-9 and gaps[1] < 0.2 * gaps[0] + 1e-9


def test_linkage_normal_residuals():
    lk = _CASES[2][0]
    q = _NOISY[0][2]
    got = normal_constraint_residual(lk, q)
    for k, d in enumerate((lk.driving, lk.driven)):
        f = dyad_matrix(d.moving_pivot, d.fixed_pivot, d.link_angle)
        assert np.allclose(got[:, k], quadric_normal_residual(f, q), rtol=1e-9, atol=1e-15)


def test_refine_normal_lowers_the_cost_and_keeps_held_pivots():
    """Each start's cost is the closed-form normal cost and it only decreases; a held pivot is
    unchanged; the result of a start does not depend on the other starts of the batch."""
    lk, _, qn, _, _ = _NOISY[1]
    rot = Rotation.from_quat(qn).as_matrix()
    rng = np.random.default_rng(0)
    p0 = _unit(lk.p1 + 0.05 * rng.standard_normal((3, 3)))
    m0 = _unit(lk.m1 + 0.05 * rng.standard_normal((3, 3)))

    def cost(p, m, c):
        a = (rot @ p) @ m
        return np.sum(((a[:, None] - np.atleast_1d(c)) / (2 * np.sqrt(1 - a * a))[:, None]) ** 2, axis=0)

    p, m, c, e = refine_normal(rot, p0, m0, hold=[0, 1, 2])
    for k in range(3):
        assert e[k] == pytest.approx(cost(p[k], m[k], c[k])[0], rel=1e-12)
        # from the start, the best c alone already gives a cost >= the refined one
        assert e[k] <= np.min(cost(p0[k], m0[k], np.linspace(-1, 1, 20001))) * (1 + 1e-9)
    assert np.allclose(p[1], p0[1], atol=0) and np.allclose(m[2], m0[2], atol=0)
    alone = refine_normal(rot, p0[:1], m0[:1])
    assert np.allclose(alone[0][0], p[0], atol=1e-12) and alone[3][0] == pytest.approx(e[0], rel=1e-12)


@pytest.mark.parametrize("i", [0, 15])
def test_noise_free_positions_give_the_linkage_back(i):
    lk, q, _, _, _ = _CASES[i]
    res = synthesize_fourbar(q, residual="normal")
    assert res.residual == "normal"
    assert link_angles_match(res.link_angles_deg, lk, 1e-6)
    assert res.average_error_rad < 1e-9


def test_normal_fit_rotates_with_both_frames():
    lk, _, qn, body, world = _CASES[4]
    res = synthesize_fourbar(qn, starts=8, residual="normal")
    moved = synthesize_fourbar(rotate_world(rotate_body(qn, body), world), starts=8, residual="normal")
    assert np.allclose(moved.link_angles_deg, res.link_angles_deg, rtol=1e-6, atol=0)
    v, w = body.as_matrix(), world.as_matrix()
    for name, f in (("m1", w), ("m2", w), ("p1", v.T), ("p2", v.T)):
        assert np.allclose(getattr(moved.linkage, name), f @ getattr(res.linkage, name), atol=1e-6), name


def test_more_starts_never_give_a_worse_normal_fit():
    _, _, qn, _, _ = _CASES[1]
    dyads = {n: fit_dyads(qn, starts=n, residual="normal") for n in (4, 8, 24)}
    for n, m in ((4, 8), (8, 24)):
        for d, _ in dyads[n]:
            dist = [dyad_distance((d.fixed_pivot, d.moving_pivot, d.link_angle),
                                  (e.fixed_pivot, e.moving_pivot, e.link_angle)) for e, _ in dyads[m]]
            assert min(dist) < 1e-12
    errs = [synthesize_fourbar(qn, starts=n, residual="normal").average_error_rad for n in (4, 8, 24)]
    assert errs[1] <= errs[0] * (1 + 1e-12) and errs[2] <= errs[1] * (1 + 1e-12)


def _coupler_samples(lk, n=6000):
    """Dense sample of the coupler motion (unit quaternions), by a position analysis written
    here: sweeps of the input angle theta and of the output angle psi, solving the loop
    closure P1 . P2 = cos b for the other angle (both roots), so that the sample is dense also
    near the limit positions of either link."""
    b = np.arccos(np.clip(lk.p1 @ lk.p2, -1, 1))

    def circle(center, radius, ang):
        t1 = _unit(np.cross(center, [0.3, 0.5, 0.8]))
        t2 = np.cross(center, t1)
        return (np.cos(radius) * center + np.sin(radius) * (np.cos(ang)[:, None] * t1 + np.sin(ang)[:, None] * t2),
                np.cos(radius) * center, np.sin(radius) * t1, np.sin(radius) * t2)

    ang = np.linspace(0, 2 * np.pi, n, endpoint=False)
    pairs = []
    for first, second in (((lk.m1, lk.a), (lk.m2, lk.c)), ((lk.m2, lk.c), (lk.m1, lk.a))):
        x, c0, c1, c2 = circle(*first, ang)
        _, d0, d1, d2 = circle(second[0], second[1], np.zeros(1))
        # x . (d0 + cos(phi) d1 + sin(phi) d2) = cos b
        aa, bb, cc = x @ d1, x @ d2, np.cos(b) - x @ d0
        r = np.hypot(aa, bb)
        ok = np.abs(cc) <= r
        base = np.arctan2(bb, aa)
        delta = np.arccos(np.clip(cc / np.where(r > 0, r, 1), -1, 1))
        for s in (1, -1):
            phi = (base + s * delta)[ok]
            y = d0 + np.cos(phi)[:, None] * d1 + np.sin(phi)[:, None] * d2
            pairs.append((x[ok], y) if first[0] is lk.m1 else (y, x[ok]))
    big1 = np.concatenate([p[0] for p in pairs])
    big2 = np.concatenate([p[1] for p in pairs])
    # the coupler rotation maps the frame of (p1, p2) onto that of (P1, P2)
    def frames(u, v):
        v = _unit(v - np.sum(u * v, -1, keepdims=True) * u)
        return np.stack([u, v, np.cross(u, v)], -1)
    rot = frames(big1, big2) @ np.swapaxes(frames(lk.p1[None], lk.p2[None]), -1, -2)
    return Rotation.from_matrix(rot).as_quat()


def _mean_true_distance(lk, quats):
    s = _coupler_samples(lk)
    return float(np.mean(np.arccos(np.clip(np.max(np.abs(quats @ s.T), axis=1), -1, 1))))


def test_noisy_normal_fit_is_no_worse_than_the_algebraic_one():
    """Noisy positions (image-space noise 1e-2, 20 positions, three random linkages): the mean
    over the cases of the mean true distance of the positions to the coupler motion (dense
    independent sampling) is no larger with the normal fit than with the algebraic one, and
    neither is the mean distance to the two dyads' constraint surfaces (closed form), which is
    what the normal fit minimises to first order."""
    alg, nor, alg_s, nor_s = [], [], [], []
    for _, _, qn, _, _ in _NOISY:
        for res, out, out_s in ((synthesize_fourbar(qn, starts=4), alg, alg_s),
                                (synthesize_fourbar(qn, starts=4, residual="normal"), nor, nor_s)):
            lk = res.linkage
            out.append(_mean_true_distance(lk, qn))
            # the sampled distance agrees with the library's nearest-position search
            assert out[-1] == pytest.approx(res.average_error_rad, rel=2e-3)
            out_s.append(np.mean([dyad_surface_distance(d.fixed_pivot, d.moving_pivot, d.link_angle, qn)
                                  for d in (lk.driving, lk.driven)]))
    assert np.mean(nor) <= np.mean(alg)
    assert np.mean(nor_s) <= np.mean(alg_s)


def test_synthesis_from_motion_with_the_normal_residual():
    """A spline motion through 12 noise-free coupler positions (so off the coupler motion in
    between): the continuous normal fit's linkage is as close to the motion's samples as the
    linkage the positions came from (within 1 %)."""
    lk, q, _, _, _ = _CASES[0]
    motion = interpolate_spherical(lk.loop_positions(lk.loops()[0], np.linspace(0.02, 0.9, 12)))
    res = synthesize_from_motion(motion, fit="continuous", residual="normal", starts=16)
    assert res.residual == "normal"
    assert res.average_error_rad <= 1.01 * lk.average_error(res.evaluated)


@pytest.mark.parametrize("entry, residual", [("resampled", "algebraic"), ("continuous", "normal")])
def test_other_entry_points_rotate_with_both_frames(entry, residual):
    """synthesize_resampled and synthesize_from_motion (continuous fit) fit in the canonical
    frames too: displacements in rotated body and fixed frames give the same link angles (the
    quaternion spline through them is the rotated spline)."""
    _, _, qn, body, world = _CASES[18]
    moved = rotate_world(rotate_body(qn, body), world)
    if entry == "resampled":
        res, res2 = (synthesize_resampled(x, 13, starts=8, residual=residual) for x in (qn, moved))
    else:
        res, res2 = (synthesize_from_motion(interpolate_spherical(x), fit="continuous", per_span=4, starts=8,
                                            residual=residual) for x in (qn, moved))
    assert res.residual == residual
    assert np.allclose(res2.link_angles_deg, res.link_angles_deg, rtol=1e-6, atol=0)
    w = world.as_matrix()
    assert np.allclose(res2.linkage.m1, w @ res.linkage.m1, atol=1e-6)


def test_bad_residual_is_refused():
    q = _CASES[0][1]
    for call in (lambda: fit_dyads(q, residual="geometric"),
                 lambda: synthesize_fourbar(q, residual="x")):
        with pytest.raises(InvalidInputError, match="residual"):
            call()
    rot = Rotation.from_quat(q).as_matrix()
    e = np.eye(3)[:1]
    for kwargs, name in (({"rot": rot[:, :2]}, "rot"), ({"p": np.ones((2, 3))}, "p, m"),
                         ({"weights": -np.ones(len(q))}, "weights"), ({"hold": [3]}, "hold")):
        args = {"rot": rot, "p": e, "m": e, **kwargs}
        with pytest.raises(InvalidInputError, match=name):
            refine_normal(**args)
    with pytest.raises(InvalidInputError, match="f"):
        quadric_normal_residual(np.eye(3), q)
