"""Tests of ratmotion.motions.fourbar against independent computations: scipy rotations, the
pivot conditions (R p) . m = cos rho, brute-force loop closure, dense sampling, known linkages."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import Phase, given, settings
from hypothesis import strategies as st
from scipy.spatial import cKDTree
from scipy.spatial.transform import Rotation

from ratmotion.errors import InterpolationError, InvalidInputError
from ratmotion.motions.spatial import interpolate_spherical
from ratmotion.motions.fourbar import (
    Dyad,
    SphericalFourBar,
    canonical_dyad,
    crank_by_position_analysis,
    dyad_distance,
    dyad_equivalents,
    dyad_matrix,
    grashof_type,
    image_distance,
    joint_rotatable,
    quat_to_matrix,
    representative_angles,
)
from ratmotion.motions.fourbar_approximation import approximate_fourbar
from ratmotion.motions.fourbar_constrained import WEIGHT_FLOOR, constrained_motion
from ratmotion.motions.fourbar_synthesis import (
    fit_dyads,
    reach_order,
    branch_defects,
    orient_linkage,
    synthesize_from_motion,
    synthesize_fourbar,
    synthesize_resampled,
)

DEG = np.pi / 180.0

#: (driving, coupler, driven, fixed) in degrees, one linkage of each type (planar-like Grashof
#: reasoning: crank-rocker has the driving link shortest, and so on).
TYPES = {
    "crank-rocker": (20.0, 70.0, 50.0, 75.0),
    "rocker-crank": (50.0, 70.0, 20.0, 75.0),
    "double-crank": (50.0, 70.0, 60.0, 20.0),
    "grashof-double-rocker": (60.0, 20.0, 70.0, 75.0),
    "non-grashof-double-rocker": (60.0, 50.0, 45.0, 70.0),
}


def _rand_quat(rng):
    q = rng.standard_normal(4)
    return q / np.linalg.norm(q)


def _linkage(name, seed=0):
    rng = np.random.default_rng(seed)
    a, b, c, g = np.radians(TYPES[name])
    return SphericalFourBar.from_link_angles(a, b, c, g, world=_rand_quat(rng), body=_rand_quat(rng))


def _sample_positions(lk, n, seed=0, frac=0.45):
    """n positions on one branch piece of loop 0, in increasing loop parameter."""
    rng = np.random.default_rng(seed)
    lp = lk.loops()[0]
    u = np.sort(rng.uniform(0.02, frac * lp.period, n))
    return lk.loop_positions(lp, u), u


def _noisy(q, sigma, seed=1):
    """Rotate each displacement by 2 sigma about a random axis: image-space distance sigma."""
    rng = np.random.default_rng(seed)
    v = rng.standard_normal((len(q), 3))
    v *= 2.0 * sigma / np.linalg.norm(v, axis=1, keepdims=True)
    return (Rotation.from_rotvec(v) * Rotation.from_quat(q)).as_quat()


unit3 = st.lists(st.floats(-1, 1), min_size=3, max_size=3).filter(lambda v: np.linalg.norm(v) > 0.1)
quat4 = st.lists(st.floats(-1, 1), min_size=4, max_size=4).filter(lambda v: np.linalg.norm(v) > 0.1)
angle = st.floats(0.05, np.pi - 0.05)


# --- quaternions and the quadric of eq. 18 --------------------------------------------------------


@settings(deadline=None, max_examples=30)
@given(quat4)
def test_quat_to_matrix_matches_scipy(q):
    q = np.array(q)
    assert np.allclose(quat_to_matrix(q), Rotation.from_quat(q).as_matrix(), atol=1e-12)
    # homogeneous: scaling does not change the rotation
    assert np.allclose(quat_to_matrix(3.0 * q), quat_to_matrix(q), atol=1e-12)


@settings(deadline=None, max_examples=40)
@given(unit3, unit3, angle, quat4)
def test_dyad_matrix_is_the_pivot_condition(p, m, rho, q):
    p = np.array(p) / np.linalg.norm(p)
    m = np.array(m) / np.linalg.norm(m)
    q = np.array(q)
    f = dyad_matrix(p, m, rho)
    assert np.allclose(f, f.T)
    r = Rotation.from_quat(q).as_matrix()
    expect = (q @ q) * ((r @ p) @ m - np.cos(rho))
    assert abs(q @ f @ q - expect) < 1e-12
    # the four equivalent descriptions give the same constraint up to sign
    for m2, p2, rho2 in dyad_equivalents(m, p, rho):
        assert abs(abs(q @ dyad_matrix(p2, m2, rho2) @ q) - abs(expect)) < 1e-12


def test_dyad_matrix_broadcasts():
    p = np.tile([1.0, 0.0, 0.0], (3, 4, 1))
    m = np.tile([0.0, 1.0, 0.0], (3, 4, 1))
    assert dyad_matrix(p, m, np.full((3, 4), 0.3)).shape == (3, 4, 4, 4)


@settings(deadline=None, max_examples=30)
@given(unit3, unit3, angle)
def test_canonical_dyad_is_equivalent_and_idempotent(m, p, rho):
    m = np.array(m) / np.linalg.norm(m)
    p = np.array(p) / np.linalg.norm(p)
    cm, cp, cr = canonical_dyad(m, p, rho)
    assert cr <= np.pi / 2 + 1e-15
    assert dyad_distance((m, p, rho), (cm, cp, cr)) < 1e-12
    for e in dyad_equivalents(m, p, rho):
        cm2, cp2, cr2 = canonical_dyad(*e)
        assert np.allclose(cm2, cm) and np.allclose(cp2, cp) and abs(cr2 - cr) < 1e-12


def test_bad_dyad_and_linkage_inputs():
    with pytest.raises(InvalidInputError, match="link_angle"):
        Dyad([0, 0, 1], [1, 0, 0], 0.0)
    with pytest.raises(InvalidInputError, match="fixed_pivot"):
        Dyad([0, 0, 0], [1, 0, 0], 1.0)
    with pytest.raises(InvalidInputError, match="m1, m2"):
        SphericalFourBar([0, 0, 1], [1, 0, 0], 1.0, [0, 0, -1], [0, 1, 0], 1.0)
    with pytest.raises(InvalidInputError, match="a:"):
        SphericalFourBar([0, 0, 1], [1, 0, 0], 4.0, [0, 1, 0], [0, 1, 0], 1.0)


# --- position analysis ------------------------------------------------------------------------------


@pytest.mark.parametrize("name", sorted(TYPES))
def test_sampled_positions_satisfy_both_quadrics_and_pivot_conditions(name):
    lk = _linkage(name, seed=3)
    loops = lk.sample(400)
    assert loops
    a, b, c, g = np.radians(TYPES[name])
    assert np.allclose(lk.link_angles, (a, b, c, g), atol=1e-12)
    for s in loops:
        assert np.all(np.isfinite(s))
        assert np.max(np.abs(lk.quadrics(s))) < 1e-12
        r = Rotation.from_quat(s).as_matrix()
        assert np.allclose((r @ lk.p1) @ lk.m1, np.cos(a), atol=1e-12)
        assert np.allclose((r @ lk.p2) @ lk.m2, np.cos(c), atol=1e-12)
        # a closed, continuous loop: small steps, also from the last sample back to the first
        steps = image_distance(s, np.roll(s, -1, axis=0))
        assert np.max(steps) < 0.1


@settings(deadline=None, max_examples=20)
@given(st.floats(-np.pi, np.pi), st.sampled_from([1, -1]))
def test_positions_have_the_input_angle_and_branch(theta, sigma):
    lk = _linkage("crank-rocker", seed=5)
    q = lk.positions(theta, sigma)
    r = quat_to_matrix(q)
    p1w, p2w = r @ lk.p1, r @ lk.p2
    # independent input angle: atan2 in the tangent frame at m1 with u toward m2
    u = lk.m2 - (lk.m2 @ lk.m1) * lk.m1
    u /= np.linalg.norm(u)
    w = np.cross(lk.m1, u)
    th = np.arctan2(p1w @ w, p1w @ u)
    assert abs(np.angle(np.exp(1j * (th - theta)))) < 1e-9
    assert np.sign(np.linalg.det(np.stack([lk.m2, p1w, p2w]))) == sigma


def test_positions_outside_the_range_are_nan():
    lk = _linkage("non-grashof-double-rocker")
    lo, hi, full = lk.input_range()
    assert not full
    theta = np.array([0.5 * (lo + hi), hi + 0.2 if hi + 0.2 < np.pi else lo - 0.2])
    q = lk.positions(theta)
    assert np.all(np.isfinite(q[0])) and np.all(np.isnan(q[1]))
    # independent: loop closure fails there (no P2 at the right distances exists)
    assert lk.discriminant(theta[1]) < 0 <= lk.discriminant(theta[0])


def test_loops_per_type():
    assert [lp.kind for lp in _linkage("crank-rocker").loops()] == ["crank", "crank"]
    assert [lp.kind for lp in _linkage("double-crank").loops()] == ["crank", "crank"]
    assert [lp.kind for lp in _linkage("grashof-double-rocker").loops()] == ["rocker", "rocker"]
    assert [lp.kind for lp in _linkage("non-grashof-double-rocker").loops()] == ["rocker"]


# --- linkage type: position analysis against the closed-form Grashof criterion --------------------


@pytest.mark.parametrize("name", sorted(TYPES))
def test_type_of_each_example(name):
    lk = _linkage(name)
    assert lk.linkage_type() == name
    assert grashof_type(*lk.link_angles) == name


def _margin(a, b, c, g):
    """Distance of the link angles from every joint's rotatability boundary."""
    out = []
    for x, y, z, w in ((g, a, b, c), (g, c, a, b), (a, b, c, g), (b, c, g, a)):
        out += [abs(abs(x - y) - abs(z - w)), abs(abs(np.pi - x - y) - abs(np.pi - z - w))]
    for s in np.array(np.meshgrid([1, -1], [1, -1], [1, -1])).reshape(3, -1).T:
        r = np.mod(a + s[0] * b + s[1] * c + s[2] * g, 2 * np.pi)
        out.append(min(r, 2 * np.pi - r))  # change points (pivots on one great circle)
    out += [abs(a - g), abs(np.pi - a - g), abs(c - g), abs(np.pi - c - g)]
    return min(out)


@settings(deadline=None, max_examples=60)
@given(angle, angle, angle, angle)
def test_grashof_criterion_matches_rotatability_from_position_analysis(a, b, c, g):
    if _margin(a, b, c, g) < 1e-3:
        return  # too close to a boundary for the dense grid of the brute-force check
    # brute force: input crank iff loop closure holds at all input angles, 7201 of them
    assert crank_by_position_analysis(g, a, b, c) == bool(joint_rotatable(g, a, b, c))
    assert crank_by_position_analysis(g, c, b, a) == bool(joint_rotatable(g, c, a, b))
    try:
        lk = SphericalFourBar.from_link_angles(a, b, c, g)
    except InvalidInputError:
        # cannot assemble: no input angle closes the loop
        th = np.linspace(-np.pi, np.pi, 7201)
        from ratmotion.motions.fourbar import loop_discriminant

        assert np.all(loop_discriminant(g, a, b, c, th) < 0)
        return
    assert lk.linkage_type() == grashof_type(a, b, c, g)


def test_change_point_detected_by_both():
    a, b, c = np.radians([40.0, 70.0, 55.0])
    g = a + b - c  # four pivots on one great circle at theta = 0
    lk = SphericalFourBar.from_link_angles(a, b, c, g)
    assert grashof_type(a, b, c, g) == "change-point"
    assert lk.linkage_type() == "change-point"
    assert abs(lk.discriminant(0.0)) < 1e-12


def test_representative_of_the_paper_linkage():
    (a, b, c, g), signs = representative_angles(*np.radians([141.57, 125.15, 44.12, 67.76]))
    assert np.allclose(np.degrees([a, b, c, g]), [38.43, 54.85, 44.12, 67.76], atol=1e-9)
    assert signs[0] == 1


@pytest.mark.parametrize("name", ["crank-rocker", "non-grashof-double-rocker"])
def test_representative_has_the_same_motion(name):
    lk = _linkage(name, seed=2)
    a, b, c, g = lk.link_angles
    flipped = SphericalFourBar(-lk.m1, lk.p1, np.pi - a, lk.m2, -lk.p2, np.pi - c)  # same motion
    rep = flipped.representative()
    ra, rb, rc, rg = rep.link_angles
    assert max(ra, rb, rg) <= np.pi / 2
    for s in lk.sample(100):
        assert np.max(np.abs(rep.quadrics(s))) < 1e-12
    assert rep.linkage_type() == lk.linkage_type()


# --- nearest positions, order and branch ----------------------------------------------------------


def test_nearest_recovers_sampled_positions():
    lk = _linkage("non-grashof-double-rocker", seed=4)
    q, u = _sample_positions(lk, 9, seed=4, frac=0.9)
    near = lk.nearest(q)
    assert np.max(near.distance) < 1e-9
    assert np.allclose(near.u, u, atol=1e-6)
    # perturbed positions: the distance is at most the perturbation
    qn = _noisy(q, 1e-3)
    assert np.all(lk.nearest(qn).distance <= 1e-3 + 1e-9)


def test_reach_order_and_defects():
    lk = _linkage("non-grashof-double-rocker", seed=4)
    lp = lk.loops()[0]
    u = np.linspace(0.1, 0.8, 8)
    q = lk.loop_positions(lp, u)
    order, od, bd = reach_order(lk, lk.nearest(q))
    assert order == tuple(range(8)) and not od and not bd
    order, od, bd = reach_order(lk, lk.nearest(q[::-1]))
    assert order == tuple(range(8)) and not od  # reached in the opposite direction
    perm = [0, 1, 2, 5, 4, 3, 6, 7]
    order, od, bd = reach_order(lk, lk.nearest(q[perm]))
    assert od and order == (0, 1, 2, 5, 4, 3, 6, 7)
    # positions on both assembly branches of the rocker loop: branch defect
    q2 = lk.loop_positions(lp, np.array([0.2, 0.5, 0.8, 1.3, 1.6]))
    _, _, bd = reach_order(lk, lk.nearest(q2))
    assert bd


# --- problem 2: synthesis ----------------------------------------------------------------------


def _assert_recovers(res, lk, tol_rad):
    got = [res.linkage.driving, res.linkage.driven]
    want = [lk.driving, lk.driven]

    def dd(x, y):
        return dyad_distance((x.fixed_pivot, x.moving_pivot, x.link_angle),
                             (y.fixed_pivot, y.moving_pivot, y.link_angle))

    err = min(max(dd(got[0], want[0]), dd(got[1], want[1])),
              max(dd(got[0], want[1]), dd(got[1], want[0])))
    assert err < tol_rad


@pytest.mark.parametrize("name", sorted(TYPES))
def test_synthesis_recovers_noise_free_linkage(name):
    lk = _linkage(name, seed=7)
    q, _ = _sample_positions(lk, 10, seed=7)
    res = synthesize_fourbar(q, starts=12, seed=0)
    assert res is not None
    _assert_recovers(res, lk, 1e-6 * DEG)
    ref = np.degrees(representative_angles(*lk.link_angles)[0])
    alt = np.degrees(representative_angles(*lk.swapped().link_angles)[0])
    assert np.allclose(res.link_angles_deg, ref, atol=1e-6) or np.allclose(res.link_angles_deg, alt, atol=1e-6)
    assert res.type == (name if name != "rocker-crank" else "crank-rocker")  # drives the crank
    assert res.average_error_rad < 1e-9
    assert not res.order_defect and not res.branch_defect


@pytest.mark.parametrize("name", ["crank-rocker", "grashof-double-rocker", "non-grashof-double-rocker"])
def test_synthesis_with_noise_has_error_of_the_noise_order(name):
    sigma = 1e-3
    lk = _linkage(name, seed=8)
    q, _ = _sample_positions(lk, 12, seed=8)
    qn = _noisy(q, sigma, seed=9)
    res = synthesize_fourbar(qn, starts=12, seed=0)
    assert res is not None
    # the true linkage has error <= sigma; the least-squares one is at most of that order
    assert 0.05 * sigma < res.average_error_rad <= 1.5 * sigma
    assert res.average_error_rad <= lk.average_error(qn) + 1e-9 or res.average_error_rad < sigma


def test_synthesis_is_deterministic_given_the_seed():
    lk = _linkage("crank-rocker", seed=10)
    q = _noisy(_sample_positions(lk, 8, seed=10)[0], 2e-3, seed=11)
    r1 = synthesize_fourbar(q, starts=10, seed=3)
    r2 = synthesize_fourbar(q, starts=10, seed=3)
    assert r1.link_angles_deg == r2.link_angles_deg and r1.average_error_rad == r2.average_error_rad
    assert np.array_equal(r1.linkage.m1, r2.linkage.m1)


def test_fit_dyads_residuals_and_inputs():
    lk = _linkage("double-crank", seed=12)
    q, _ = _sample_positions(lk, 7, seed=12)
    dyads = fit_dyads(q, starts=8)
    best = dyads[0][0]
    assert dyads[0][1] < 1e-12
    assert np.max(np.abs(best.residual(q))) < 1e-12  # eq. 16 holds at every displacement
    with pytest.raises(InvalidInputError, match="at least 5"):
        fit_dyads(q[:4])
    with pytest.raises(InvalidInputError, match=r"quats\[1\]"):
        fit_dyads(np.array([[0, 0, 0, 1.0], [0, 0, 0, 0], [0, 0, 0, 1], [0, 0, 0, 1], [0, 0, 0, 1]]))


def test_no_linkage_for_rotations_about_one_axis():
    ang = np.linspace(0.0, 1.5, 8)
    q = np.stack([np.zeros(8), np.zeros(8), np.sin(ang / 2), np.cos(ang / 2)], axis=1)
    assert synthesize_fourbar(q, starts=6) is None  # every dyad has its fixed pivot on the axis


# --- problem 1: NURBS approximation of a four-bar motion --------------------------------------------


@pytest.mark.parametrize("name,loop", [("crank-rocker", 1), ("non-grashof-double-rocker", 0)])
def test_nurbs_approximation_meets_the_requested_error(name, loop):
    tol = 1e-3
    lk = _linkage(name, seed=13)
    ap = approximate_fourbar(lk, tol, loop=loop)
    assert ap.error_rad <= tol
    a0, a1 = ap.motion.t_range
    # independent check: dense position analysis at random input angles of the loop against
    # the motion sampled densely (nearest neighbour over both quaternion signs)
    lp = lk.loops()[loop]
    rng = np.random.default_rng(0)
    exact = lk.loop_positions(lp, rng.uniform(0, lp.period, 3000))
    dense = ap.motion.quaternions(np.linspace(a0, a1, 100001))
    tree = cKDTree(np.concatenate([dense, -dense]))
    chord, _ = tree.query(exact)
    dist = 2.0 * np.arcsin(np.clip(chord / 2.0, 0.0, 1.0))
    spacing = np.max(image_distance(dense[1:], dense[:-1]))
    assert np.max(dist) <= tol + spacing
    # and the motion's matrices are rotations carrying p1 onto the driving circle at its knots
    r = quat_to_matrix(dense[::5000])
    assert np.allclose(np.einsum("nij,nkj->nik", r, r), np.eye(3), atol=1e-12)


def test_nurbs_approximation_refines_and_fails_cleanly():
    lk = _linkage("double-crank", seed=14)
    coarse = approximate_fourbar(lk, 1e-2)
    fine = approximate_fourbar(lk, 1e-5)
    assert fine.segments > coarse.segments and fine.error_rad <= 1e-5
    with pytest.raises(InterpolationError, match="tolerance_rad"):
        approximate_fourbar(lk, 1e-12, max_segments=16)
    with pytest.raises(InvalidInputError, match="loop"):
        approximate_fourbar(lk, 1e-3, loop=5)


# --- problem 3 and the paper-like example ------------------------------------------------------------

#: Ten displacements shaped like the paper's example (docs/fourbar.md): problem 2 on them has
#: an order defect, problem 3 with 37 samples of the C2 quaternion spline does not.
PAPER_LIKE = np.array([
    [0.6002718453, 0.5989392977, 0.4551669975, -0.2716034493],
    [0.6290147594, 0.5959590417, 0.4462796792, -0.2236240170],
    [0.6676988116, 0.6104284121, 0.3922402130, -0.1664423801],
    [0.6985714170, 0.6444808119, 0.2952550806, -0.0972979744],
    [0.7051713560, 0.6855709500, 0.1773822601, -0.0355157009],
    [0.6861446976, 0.7238734610, 0.0707760941, -0.0142622218],
    [0.6501251483, 0.7580149738, 0.0001295789, -0.0524459175],
    [0.6026618161, 0.7855077116, -0.0265915003, -0.1380915005],
    [0.5482575953, 0.8014608569, -0.0210005392, -0.2379770606],
    [0.4975443597, 0.8051674131, -0.0072285743, -0.3226496470],
])


def _brute_force_circuit_params(lk, q):
    """Nearest coupler-loop parameters of each displacement by brute force (20000 samples per
    loop): (loop index per displacement, parameters on the best loop, its period)."""
    best = []
    for lp in lk.loops():
        u = np.linspace(0, lp.period, 20001)[:-1]
        d = image_distance(q[:, None, :], lk.loop_positions(lp, u)[None, :, :])
        best.append((d.min(axis=1), u[np.argmin(d, axis=1)], lp.period))
    which = np.argmin(np.stack([b[0] for b in best]), axis=0)
    return which, best


def test_paper_like_example_verdicts_match_brute_force():
    """Problem 2 and the resampled problem (37 samples) on the paper-like displacements: the
    reported order and branch verdicts against brute force, the average error against the
    nearest of 20000 samples per loop."""
    q = PAPER_LIKE / np.linalg.norm(PAPER_LIKE, axis=1, keepdims=True)
    r2 = synthesize_fourbar(q, starts=16)
    r3 = synthesize_resampled(q, 37, starts=16)
    assert len(r3.fitted) == 37 and len(r3.evaluated) == 10
    for r in (r2, r3):
        which, best = _brute_force_circuit_params(r.linkage, q)
        assert np.all(which == which[0])  # one circuit
        d, uj, period = best[which[0]]
        # the reported error is the mean distance to the nearest position (brute force is
        # only as fine as its grid)
        assert np.mean(d) - 1e-3 <= r.average_error_rad <= np.mean(d) + 1e-12
        rel = np.mod(uj - uj[0], period)
        in_order = bool(np.all(np.diff(rel) > 0) or np.all(np.diff(np.mod(-rel, period))[1:] > 0))
        assert in_order == (not r.order_defect)
        assert _brute_force_branch_defect(r.linkage, q) == ("driving" not in r.free_inputs)
    # below the linkage (29.12 / 83.90 / 29.21 / 83.74 degrees, 0.00876 rad, an order defect)
    # found while the search looked at moving pivots only
    assert r2.average_error_rad < 0.0085 and r3.average_error_rad < 0.01


def test_resampling_keeps_exact_four_bar_data():
    lk = _linkage("crank-rocker", seed=15)
    q, _ = _sample_positions(lk, 8, seed=15)
    res = synthesize_resampled(q, 22, starts=12)
    assert res is not None
    assert len(res.fitted) == 22 and len(res.evaluated) == 8
    # the spline between four-bar positions is not a four-bar motion, but it stays close
    assert res.average_error_rad < 2e-2
    assert not res.order_defect


@pytest.mark.parametrize("name", ["crank-rocker", "grashof-double-rocker", "non-grashof-double-rocker"])
def test_branches_cover_the_input_range(name):
    lk = _linkage(name, seed=16)
    br = lk.branches(200)
    lo, hi, full = lk.input_range()
    assert len(br) == (2 if full or lo < 0 or hi > np.pi else 4)
    for theta, sigma, q in br:
        assert np.all(np.isfinite(q)) and np.max(np.abs(lk.quadrics(q))) < 1e-12
        p1w = quat_to_matrix(q) @ lk.p1
        p2w = quat_to_matrix(q) @ lk.p2
        det = np.linalg.det(np.stack([np.broadcast_to(lk.m2, p1w.shape), p1w, p2w], axis=1))
        inner = slice(1, -1) if not full else slice(None)
        assert np.all(np.sign(det[inner]) == sigma)
    if not full:  # the branches meet at the limit positions
        assert image_distance(br[0][2][0], br[1][2][0]) < 1e-6
        assert image_distance(br[0][2][-1], br[1][2][-1]) < 1e-6


@settings(deadline=None, max_examples=10)
@given(angle, angle, angle, angle, st.integers(0, 1000))
def test_nearest_matches_brute_force(a, b, c, g, seed):
    try:
        lk = SphericalFourBar.from_link_angles(a, b, c, g)
    except InvalidInputError:
        return
    rng = np.random.default_rng(seed)
    q = rng.standard_normal((6, 4))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    near = lk.nearest(q)
    # brute force over the input angle: 40001 angles on each assembly branch
    th = np.linspace(-np.pi, np.pi, 40001)
    dense = np.concatenate([lk.positions(th, 1), lk.positions(th, -1)])
    dense = dense[np.all(np.isfinite(dense), axis=1)]
    d = image_distance(q[:, None, :], dense[None, :, :]).min(axis=1)
    assert np.all(near.distance <= d + 1e-9)
    assert np.all(near.distance >= d - 2e-3)  # brute force is only as fine as its grid


# --- label-free defect verdicts ------------------------------------------------------------------


def _brute_force_branch_defect(lk, q, n=8001):
    """Branch defect with the driving dyad of ``lk`` as the input, by brute force: the input
    angle on a grid of ``n`` values, both assembly branches; a branch piece is one sign
    ``sigma`` on one connected run of assembling input angles (wrapping around at pi); each
    displacement belongs to the piece of its nearest grid position."""
    th = np.linspace(-np.pi, np.pi, n)[:-1]
    pieces, quats = [], []
    for sigma in (1, -1):
        pos = lk.positions(th, sigma)
        ok = np.all(np.isfinite(pos), axis=1)
        run = np.cumsum(np.concatenate([[ok[0]], ok[1:] & ~ok[:-1]]))
        if ok[0] and ok[-1] and not ok.all():  # the run through theta = pi wraps around
            run[run == run[-1]] = 1
        pieces.append(np.where(ok, run + (0 if sigma == 1 else 1000), -1)[ok])
        quats.append(pos[ok])
    pieces, quats = np.concatenate(pieces), np.concatenate(quats)
    j = np.argmin(image_distance(q[:, None, :], quats[None, :, :]), axis=1)
    return len(np.unique(pieces[j])) > 1


def _one_input_free_cases():
    """Positions on one circuit of double rockers that one input reaches on one branch and the
    other does not (brute force), with the true linkage."""
    cases = []
    for name in ("grashof-double-rocker", "non-grashof-double-rocker"):
        for seed in range(5):
            rng = np.random.default_rng(seed)
            a, b, c, g = np.radians(TYPES[name])
            lk = SphericalFourBar.from_link_angles(a, b, c, g, world=_rand_quat(rng), body=_rand_quat(rng))
            lp = lk.loops()[0]
            u = np.sort(np.mod(rng.uniform(0, 2) + np.linspace(0.0, 0.7, 10), 2.0))
            q = lk.loop_positions(lp, u)
            da, db = _brute_force_branch_defect(lk, q), _brute_force_branch_defect(lk.swapped(), q)
            if da != db:
                cases.append((lk, q, da, db))
    return cases


_CASES: list = []


def _cases():
    if not _CASES:
        _CASES.extend(_one_input_free_cases())
    return _CASES


def test_branch_defects_try_both_inputs():
    cases = _cases()
    assert len(cases) >= 4
    for lk, q, da, db in cases:
        assert branch_defects(lk, q) == (da, db)
        assert branch_defects(lk.swapped(), q) == (db, da)
        oriented, defects = orient_linkage(lk, q)
        assert defects == (False, True)  # the free input drives
        # the same linkage: both quadrics vanish on its coupler motion
        for s in lk.sample(50):
            assert np.max(np.abs(oriented.quadrics(s))) < 1e-12


def _rotate_linkage(lk, r0):
    return SphericalFourBar(r0 @ lk.m1, lk.p1, lk.a, r0 @ lk.m2, lk.p2, lk.c)


_BASE: dict = {}


# no shrinking: every example costs two syntheses
@settings(deadline=None, max_examples=8, phases=(Phase.explicit, Phase.reuse, Phase.generate))
@given(st.integers(0, 100), quat4, st.sampled_from([24, 32, 48]))
def test_verdicts_and_linkage_invariant_under_frame_rotation_and_starts(case, world, starts):
    """24 starts are the minimum that recovers every case's linkage; the result must not
    change with more starts nor with a rotation of the fixed frame."""
    cases = _cases()
    i = case % len(cases)
    lk, q, _, _ = cases[i]
    r0 = Rotation.from_quat(np.array(world) / np.linalg.norm(world))
    qr = (r0 * Rotation.from_quat(q)).as_quat()
    res = synthesize_fourbar(qr, starts=starts, seed=0)
    if i not in _BASE:
        _BASE[i] = synthesize_fourbar(q, starts=24, seed=0)
    base = _BASE[i]
    # the verdicts of the linkage itself (brute force): one input reaches them on one branch
    assert not res.branch_defect and not base.branch_defect
    assert res.free_inputs == ("driving",) == base.free_inputs
    assert not res.order_defect and res.order == tuple(range(len(q)))
    # the linkage: the rotated true linkage, and exactly the rotated unrotated result
    _assert_recovers(res, _rotate_linkage(lk, r0.as_matrix()), 1e-6)
    want = _rotate_linkage(base.linkage, r0.as_matrix())
    for name in ("m1", "p1", "m2", "p2"):
        assert np.allclose(getattr(res.linkage, name), getattr(want, name), atol=1e-7), name
    assert np.allclose(res.link_angles_deg, base.link_angles_deg, atol=1e-6)
    assert res.type == base.type
    # the driving dyad is the free one: brute force on the result itself
    assert not _brute_force_branch_defect(res.linkage, qr)
    assert _brute_force_branch_defect(res.linkage.swapped(), qr)


# --- the third problem: a NURBS motion through the displacements keeping the four-bar constraints --


def _dense_constraint_residual(lk, motion, n=20001):
    """Independent residual of eq. 16 on the motion's matrices (not its quaternion generator):
    ``max |(R(t) p_k) . m_k - cos rho_k|`` over ``n`` uniform parameters."""
    a, b = motion.t_range
    r = motion.matrices(np.linspace(a, b, n))[:, 1:, 1:]
    r1 = (r @ lk.p1) @ lk.m1 - np.cos(lk.a)
    r2 = (r @ lk.p2) @ lk.m2 - np.cos(lk.c)
    return float(max(np.max(np.abs(r1)), np.max(np.abs(r2))))


@pytest.mark.parametrize("name", ["crank-rocker", "double-crank", "non-grashof-double-rocker"])
def test_constrained_motion_keeps_the_four_bar_constraints(name):
    lk = _linkage(name, seed=7)
    q, _ = _sample_positions(lk, 10, seed=7)
    times = np.concatenate([[0.0], np.cumsum(np.linspace(1.0, 2.0, 9))])  # uneven
    cm = constrained_motion(lk, q, times)
    # through the displacements at the times (rotation matrices against scipy's)
    r = cm.motion.matrices(times)[:, 1:, 1:]
    assert np.max(np.abs(r - Rotation.from_quat(q).as_matrix())) < 1e-9
    assert np.array_equal(cm.times, times)
    # the residual, independently: dense sampling of the matrices
    dense = _dense_constraint_residual(lk, cm.motion)
    dense0 = _dense_constraint_residual(lk, interpolate_spherical(q, times))
    # (the reported maximum is refined between samples: it may exceed the samples' by a little)
    assert dense <= (1 + 1e-6) * cm.residual + 1e-12 and cm.residual <= dense * (1 + 1e-3) + 1e-12
    assert abs(dense0 - cm.interpolant_residual) <= 0.05 * dense0
    assert cm.residual <= 0.01 * cm.interpolant_residual
    assert cm.motion.degree == 6 and len(cm.motion.generator.quaternions) > len(q) + 2


def test_constrained_motion_on_positions_no_four_bar_reaches():
    lk = _linkage("crank-rocker", seed=8)
    q = _noisy(_sample_positions(lk, 8, seed=8)[0], 0.01, seed=3)
    cm = constrained_motion(lk, q)
    r = Rotation.from_quat(q).as_matrix()
    lower = max(np.max(np.abs((r @ lk.p1) @ lk.m1 - np.cos(lk.a))), np.max(np.abs((r @ lk.p2) @ lk.m2 - np.cos(lk.c))))
    assert abs(cm.lower_bound - lower) < 1e-12
    # a motion through the displacements cannot do better than the displacements themselves
    assert cm.residual >= lower - 1e-12
    assert cm.residual <= cm.interpolant_residual * (1 + 1e-9)
    assert np.max(image_distance(cm.motion.quaternions(cm.times), q)) < 1e-9
    with pytest.raises(InvalidInputError, match="extra_knots"):
        constrained_motion(lk, q, extra_knots=0)


@pytest.mark.parametrize("name, seed", [("crank-rocker", 1)])
def test_constrained_motion_reports_the_dense_maximum_and_keeps_its_weight(name, seed):
    # positions no four-bar reaches (random rotations): the unconstrained fit lets |Q|^2 dip
    # towards 0 between its points, where the motion turns fast and the residual peaks
    lk = _linkage(name, seed=seed)
    q = Rotation.random(6, random_state=seed).as_quat()
    cm = constrained_motion(lk, q)
    dense = _dense_constraint_residual(lk, cm.motion, n=200001)
    # the residual reported is the maximum (refined between samples: it may exceed the
    # 200,001 samples' maximum by a little, never fall below it by more than rounding)
    assert dense <= cm.residual * (1 + 1e-6) + 1e-12
    assert cm.residual <= dense * (1 + 1e-3)
    a, b = cm.motion.t_range
    gen = cm.motion.generator(np.linspace(a, b, 200001))
    w = np.sum(gen * gen, axis=1)
    assert cm.weight_ok and w.min() >= WEIGHT_FLOOR / 8
    assert abs(cm.min_weight - w.min()) <= 0.05 * w.min() + 1e-3
    assert np.max(image_distance(cm.motion.quaternions(cm.times), q)) < 1e-9


# --- the second problem with a NURBS motion as input ---------------------------------------------


def test_weighted_fit_equals_repeated_displacements():
    lk = _linkage("double-crank", seed=12)
    q = _noisy(_sample_positions(lk, 7, seed=12)[0], 3e-3, seed=2)
    w = np.array([1, 2, 1, 3, 1, 1, 2])
    dw = fit_dyads(q, starts=8, weights=w)[0][0]
    dr = fit_dyads(np.repeat(q, w, axis=0), starts=8)[0][0]
    assert dyad_distance((dw.fixed_pivot, dw.moving_pivot, dw.link_angle),
                         (dr.fixed_pivot, dr.moving_pivot, dr.link_angle)) < 1e-7


@pytest.mark.parametrize("fit", ["samples", "continuous"])
def test_synthesis_from_a_nurbs_motion(fit):
    lk = _linkage("crank-rocker", seed=13)
    ap = approximate_fourbar(lk, 1e-3)  # a planned closed NURBS motion near a four-bar's
    res = synthesize_from_motion(ap.motion, samples=24, fit=fit, starts=12)
    assert len(res.evaluated) == 24
    # a closed motion: the end sample (= the first) is left out
    assert image_distance(res.evaluated[0], res.evaluated[-1]) > 1e-3
    ref = np.degrees(representative_angles(*lk.link_angles)[0])
    assert np.allclose(res.link_angles_deg, ref, atol=0.05)
    assert res.average_error_rad < 1e-3 and not res.order_defect and not res.branch_defect
    if fit == "continuous":
        assert len(res.fitted) == 8 * (len(np.unique(ap.motion.knots)) - 1)
