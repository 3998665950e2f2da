"""The certified error bound of problem 1 (ASME 1998, §5: a NURBS motion approximating a
four-bar motion): the coupler's speed and acceleration bounds against finite differences of the
position analysis, every interval's bound against dense sampling inside it, and the final
bound against the dense-sampled error (20001 samples and a local refinement of the largest),
in the image-space metric, for body points and for a radius."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from ratmotion.errors import InvalidInputError
from ratmotion.motions import fourbar_approximation as fa
from ratmotion.motions.bspline import de_casteljau_split
from ratmotion.motions.fourbar import SphericalFourBar
from ratmotion.motions.fourbar_approximation import approximate_fourbar, approximation_bound
from ratmotion.motions.quaternion import align_signs

DEG = np.pi / 180.0


def _linkage(angles, seed=13):
    rng = np.random.default_rng(seed)
    w, b = rng.standard_normal(4), rng.standard_normal(4)
    return SphericalFourBar.from_link_angles(*(np.asarray(angles) * DEG), world=w / np.linalg.norm(w),
                                             body=b / np.linalg.norm(b))


#: One loop of every kind: cranks, rockers with limits in (0, pi) (and the mirror loop), a rocker
#: through input angle 0 and one through pi.
LOOPS = {
    "crank-rocker": ((20.0, 70.0, 50.0, 75.0), 0),
    "double-crank": ((50.0, 70.0, 60.0, 20.0), 1),
    "grashof-double-rocker": ((60.0, 20.0, 70.0, 75.0), 1),
    "non-grashof-double-rocker": ((60.0, 50.0, 45.0, 70.0), 0),
    "rocker through 0": ((77.8, 128.8, 147.4, 27.3), 0),
    "rocker through pi": ((24.7, 48.1, 135.4, 101.5), 0),
}


def _loop(name):
    angles, index = LOOPS[name]
    lk = _linkage(angles)
    return lk, lk.loops()[index]


def _fd_ratios(lk, lp, n=1000, sub=20):
    """(speed bound / finite-difference speed, acceleration bound / finite-difference
    acceleration) on ``n`` intervals of the loop, from ``sub`` samples per interval (the grid
    offset so that no sample falls on a limit position, where the computed positions carry
    the square root of rounding)."""
    edges = np.linspace(0.0, lp.period, n + 1)
    uu = np.linspace(0.0, lp.period, sub * n + 1) + 0.37 * lp.period / (sub * n)
    h = uu[1] - uu[0]
    q = align_signs(lk.loop_positions(lp, uu))
    # chords of the quaternion path divided by the step: below the speed in between
    speed = np.linalg.norm(np.diff(q, axis=0), axis=1) / h
    acc = np.linalg.norm(q[2:] - 2.0 * q[1:-1] + q[:-2], axis=1) / h**2
    cell = np.minimum((uu[:-1] / lp.period * n).astype(int), n - 1)  # interval of each step
    fd_speed = np.zeros(n)
    np.maximum.at(fd_speed, cell, speed)
    fd_acc = np.zeros(n)
    np.maximum.at(fd_acc, cell[1:], acc)  # the second difference centred at uu[1:-1]
    # a step may reach into the next interval: bound it by both neighbours
    sb = fa.coupler_speed_bound(lk, lp, edges[:-1], edges[1:])
    ab = fa.coupler_acceleration_bound(lk, lp, edges[:-1], edges[1:])
    sb2 = np.maximum(sb, np.roll(sb, -1))
    ab2 = np.maximum(ab, np.maximum(np.roll(ab, -1), np.roll(ab, 1)))
    return sb2 / np.maximum(fd_speed, 1e-300), ab2 / np.maximum(fd_acc, 1e-300)


@pytest.mark.parametrize("name", sorted(LOOPS))
def test_coupler_speed_and_acceleration_bounds_hold(name):
    lk, lp = _loop(name)
    rs, ra = _fd_ratios(lk, lp)
    assert np.all(rs >= 1.0), f"speed bound below the finite differences by {rs.min():.3f}"
    assert np.all(ra >= 1.0), f"acceleration bound below the finite differences by {ra.min():.3f}"
    assert np.all(np.isfinite(rs)) and np.all(np.isfinite(ra))


def test_halved_bounds_are_caught(monkeypatch):
    """The checks above are sharp enough to catch a bound off by a factor 2: the speed bound
    is attained to within 10 % on the double crank, the acceleration bound to within a factor
    1.9 on the rocker through 0."""
    lk, lp = _loop("double-crank")
    speed = fa.coupler_speed_bound
    monkeypatch.setattr(fa, "coupler_speed_bound", lambda *a: 0.5 * speed(*a))
    rs, _ = _fd_ratios(lk, lp)
    assert rs.min() < 1.0
    monkeypatch.undo()
    lk, lp = _loop("rocker through 0")
    acc = fa.coupler_acceleration_bound
    monkeypatch.setattr(fa, "coupler_acceleration_bound", lambda *a: 0.5 * acc(*a))
    _, ra = _fd_ratios(lk, lp)
    assert ra.min() < 1.0


def _matched(ap, t):
    """Independent: the motion's rotation matrices (degree-6 rational B-spline, eq. 11-13),
    converted by scipy, and the coupler positions at the matched loop parameters."""
    qm = Rotation.from_matrix(ap.motion.matrices(t)[..., 1:, 1:]).as_quat()
    return qm, ap.linkage.loop_positions(ap.loop, ap.loop_parameter(t))


def _dense_max(ap, f, n=20001, refine=4, iters=40):
    """The largest ``f(t)`` over ``n`` uniform parameters, the ``refine`` largest local maxima
    refined by golden-section search between their neighbours (all at once)."""
    a, b = ap.motion.t_range
    t = np.linspace(a, b, n)
    v = f(t)
    best = float(v.max())
    inner = np.flatnonzero((v[1:-1] >= v[:-2]) & (v[1:-1] >= v[2:])) + 1
    top = inner[np.argsort(-v[inner])][:refine]
    lo, hi = t[top - 1], t[top + 1]
    r = (np.sqrt(5.0) - 1.0) / 2.0
    for _ in range(iters):
        x1, x2 = hi - r * (hi - lo), lo + r * (hi - lo)
        right = f(x1) < f(x2)  # the maximum lies in [x1, hi]
        lo, hi = np.where(right, x1, lo), np.where(right, hi, x2)
    return max(best, float(np.max(f(0.5 * (lo + hi)), initial=0.0)))


def _image_error(ap):
    def f(t):
        qm, qx = _matched(ap, t)
        return 2.0 * np.arctan2(np.linalg.norm(qm - np.sign(np.sum(qm * qx, -1))[:, None] * qx, axis=-1),
                                np.linalg.norm(qm + np.sign(np.sum(qm * qx, -1))[:, None] * qx, axis=-1))

    return f


def _point_error(ap, pts):
    def f(t):
        qm, qx = _matched(ap, t)
        rm, rx = Rotation.from_quat(qm).as_matrix(), Rotation.from_quat(qx).as_matrix()
        return np.max(np.linalg.norm(np.einsum("tab,pb->tpa", rm - rx, pts), axis=-1), axis=1)

    return f


def _radius_error(ap, r):
    def f(t):
        qm, qx = _matched(ap, t)
        return r * np.linalg.norm(Rotation.from_quat(qm).as_matrix() - Rotation.from_quat(qx).as_matrix(), ord=2,
                                  axis=(1, 2))

    return f


@pytest.mark.parametrize("name, tol", [("crank-rocker", 1e-3), ("rocker through 0", 1e-3)])
def test_certified_bound_covers_the_dense_error(name, tol):
    lk, lp = _loop(name)
    ap = approximate_fourbar(lk, tol, loop=lk.loops().index(lp), points=[[1.0, 0.0, 0.0], [0.3, -2.0, 0.5]])
    dense = _dense_max(ap, _image_error(ap))
    b = ap.bound
    assert b.metric == "image" and b.converged
    assert ap.error_rad <= dense * (1 + 1e-9) <= b.upper
    assert b.upper <= 1.1 * dense  # measured: 1.04-1.05 (rel_gap 0.05)
    assert b.lower <= dense * (1 + 1e-9)
    pts = np.array([[1.0, 0.0, 0.0], [0.3, -2.0, 0.5]])
    dense_p = _dense_max(ap, _point_error(ap, pts))
    assert ap.point_bound.metric == "points"
    assert dense_p <= ap.point_bound.upper <= 1.1 * dense_p
    rb = approximation_bound(ap, radius=2.5)
    dense_r = _dense_max(ap, _radius_error(ap, 2.5))
    assert dense_r <= rb.upper <= 1.1 * dense_r


@pytest.mark.parametrize("name", ["double-crank", "grashof-double-rocker"])
def test_every_interval_bound_holds(name):
    """Each span bisected 6 times (about 900 intervals): the bound of every interval against 40
    samples inside it (the image metric and two body points); where the error is largest the
    bound is within 30 % of the samples (it converges as the square of the interval length), so
    a bound off by a factor of 2 fails here."""
    lk, lp = _loop(name)
    ap = approximate_fourbar(lk, 1e-3, loop=lk.loops().index(lp), certify=False)
    br, ctrl = ap.motion.generator.bezier_quaternions()[:2]
    t0, t1 = br[:-1], br[1:]
    for _ in range(6):
        left, right = de_casteljau_split(ctrl, 0.5, axis=1)
        tm = 0.5 * (t0 + t1)
        ctrl, t0, t1 = np.concatenate([left, right]), np.concatenate([t0, tm]), np.concatenate([tm, t1])
    var = fa._table_variation(ap.table_t, ap.table_u)
    pts = np.array([[0.0, 0.0, 1.0], [1.5, 0.5, 0.0]])
    up_i, _, _ = fa._interval_bounds(lk, ap.loop, ap.table_t, ap.table_u, ctrl, t0, t1, "image", None, var)
    up_p, _, _ = fa._interval_bounds(lk, ap.loop, ap.table_t, ap.table_u, ctrl, t0, t1, "points", pts, var)
    s = np.linspace(0.0, 1.0, 40)
    t = (t0[:, None] + (t1 - t0)[:, None] * s).ravel()
    di = _image_error(ap)(t).reshape(len(t0), -1).max(axis=1)
    dp = _point_error(ap, pts)(t).reshape(len(t0), -1).max(axis=1)
    assert np.all(di <= up_i) and np.all(dp <= up_p)
    for d, up in ((di, up_i), (dp, up_p)):
        big = d >= 0.8 * d.max()
        assert np.max(up[big] / d[big]) < 1.3


def test_bound_inputs():
    lk, lp = _loop("double-crank")
    ap = approximate_fourbar(lk, 1e-2, certify=False)
    assert ap.bound is None and np.isnan(ap.error_bound_rad)
    with pytest.raises(InvalidInputError, match="points, radius"):
        approximation_bound(ap, points=[[1.0, 0, 0]], radius=1.0)
    with pytest.raises(InvalidInputError, match="radius"):
        approximation_bound(ap, radius=-1.0)
    with pytest.raises(InvalidInputError, match="points"):
        approximation_bound(ap, points=[[1.0, 0.0]])
    with pytest.raises(InvalidInputError, match="rel_gap"):
        approximation_bound(ap, rel_gap=0.0)
    # certified: the spans are doubled until the bound, not only the samples, meets it
    cert = approximate_fourbar(lk, 6.0e-3, certified=True)
    assert cert.error_bound_rad <= 6.0e-3 and cert.bound.upper >= cert.error_rad
