"""Batched separating-axis bounds (geometry/separation3d.py) against independent distances."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings, strategies as st
from scipy.optimize import minimize

from ratmotion.geometry.convex_parts import ObstacleField
from ratmotion.geometry.separation3d import hull_dop_maxima, pair_lower_bounds, part_dop_minima
from ratmotion.geometry.solids import solid_from_primitive


def _pose(rng, centre):
    q = rng.normal(size=4)
    return [*np.asarray(centre, float), *(q / np.linalg.norm(q))]  # x, y, z, qx, qy, qz, qw


def _solid(kind, rng, centre):
    pose = _pose(rng, centre)
    if kind == "box":
        return solid_from_primitive("box", extents=rng.uniform(0.2, 1.5, 3), pose=pose)
    if kind == "sphere":
        return solid_from_primitive("sphere", radius=rng.uniform(0.2, 1.0), pose=pose)
    return solid_from_primitive(kind, radius=rng.uniform(0.2, 0.7), height=rng.uniform(0.2, 1.5), pose=pose)


def _exact_distance(X, solid):
    """dist(hull(X), solid) by a QP over convex weights of X and the solid's own description
    (independent of the support functions under test)."""
    K = len(X)

    def point(lam):
        lam = np.abs(lam) / np.abs(lam).sum()
        return lam @ X

    m = solid.pose
    R, c = m[1:, 1:], m[1:, 0]
    p = solid.params

    def dist_to_solid(x):
        y = R.T @ (x - c)  # in the solid's frame
        if solid.kind == "box":
            q = np.abs(y) - p["extents"] / 2
            return np.linalg.norm(np.maximum(q, 0.0)) + min(q.max(), 0.0)
        if solid.kind == "sphere":
            return np.linalg.norm(y) - p["radius"]
        h = p["height"] / 2
        if solid.kind == "capsule":
            z = np.clip(y[2], -h, h)
            return np.linalg.norm(y - [0, 0, z]) - p["radius"]
        dr, dz = np.hypot(y[0], y[1]) - p["radius"], abs(y[2]) - h  # cylinder
        return np.hypot(max(dr, 0), max(dz, 0)) + min(max(dr, dz), 0.0)

    best = np.inf
    rng = np.random.default_rng(0)
    for start in [np.ones(K)] + [rng.uniform(0.01, 1, K) for _ in range(2)]:
        r = minimize(lambda l: dist_to_solid(point(l)), start, method="Nelder-Mead",
                     options={"xatol": 1e-10, "fatol": 1e-12, "maxiter": 4000})
        best = min(best, float(r.fun))
    return best


@settings(deadline=None, max_examples=12)
@given(st.integers(0, 2**31), st.sampled_from(["box", "sphere", "capsule", "cylinder"]),
       st.floats(0.05, 4.0))
def test_bounds_never_exceed_the_distance_and_settle_separated_pairs(seed, kind, gap):
    rng = np.random.default_rng(seed)
    solid = _solid(kind, rng, np.zeros(3))
    field = ObstacleField([solid])
    d = rng.normal(size=3)
    d /= np.linalg.norm(d)
    X = d * (2.5 + gap) + rng.normal(size=(6, 3)) * 0.4  # a hull off in direction d
    true = _exact_distance(X, solid)
    hulls = X[None]
    bound, upper = pair_lower_bounds(field, hulls, np.array([0]), np.array([0]), np.array([0.0]),
                                     dop_hull=hull_dop_maxima(hulls), dop_part=part_dop_minima(field),
                                     iterations=200)
    assert bound[0] <= true + 1e-9
    if true > 0:
        assert bound[0] > 0  # separated pairs are settled (reach 0)
    assert upper[0] >= true - 1e-9 or not np.isfinite(upper[0])


def test_many_pairs_at_once_match_one_at_a_time():
    rng = np.random.default_rng(3)
    solids = [_solid(k, rng, rng.uniform(-5, 5, 3)) for k in ["box", "sphere", "capsule", "cylinder"] * 3]
    field = ObstacleField(solids)
    hulls = rng.uniform(-6, 6, (5, 1, 3)) + rng.normal(size=(5, 8, 3)) * 0.3
    ph, pp = np.meshgrid(np.arange(5), np.arange(field.n_parts), indexing="ij")
    ph, pp = ph.ravel(), pp.ravel()
    reach = np.full(len(ph), 0.1)
    kw = dict(dop_hull=hull_dop_maxima(hulls), dop_part=part_dop_minima(field))
    b_all, _ = pair_lower_bounds(field, hulls, ph, pp, reach, **kw)
    for e in range(len(ph)):
        b1, _ = pair_lower_bounds(field, hulls, ph[e:e + 1], pp[e:e + 1], reach[e:e + 1], **kw)
        assert b1[0] == b_all[e] or (b1[0] > 0.1 and b_all[e] > 0.1)
    for e in range(0, len(ph), 13):  # and never above the distance
        true = _exact_distance(hulls[ph[e]], solids[field.part_obstacle[pp[e]]])
        assert b_all[e] <= true + 1e-9


def test_overlapping_pairs_are_never_separated():
    rng = np.random.default_rng(5)
    for kind in ["box", "sphere", "capsule", "cylinder"]:
        solid = _solid(kind, rng, np.zeros(3))
        field = ObstacleField([solid])
        X = rng.normal(size=(6, 3)) * 0.1  # around the solid's centre: overlapping
        bound, upper = pair_lower_bounds(field, X[None], np.array([0]), np.array([0]), np.array([0.0]),
                                         dop_hull=hull_dop_maxima(X[None]), dop_part=part_dop_minima(field))
        assert bound[0] <= 0


@settings(deadline=None, max_examples=15)
@given(seed=st.integers(0, 2**32 - 1))
def test_lazy_dop_rows_are_the_parts_minima(seed):
    """The prepared scene's k-DOP rows, computed on first use in any order, are
    ``min_{o in part} d . o`` of each part: checked against points sampled densely on the
    solids (every sample lies in its part, so no row may exceed the samples' minimum, and the
    rows are attained within the sampling resolution)."""
    from ratmotion.geometry.prepared3d import prepare_scene3d
    from ratmotion.geometry.separation3d import DOP_DIRECTIONS_3D

    rng = np.random.default_rng(seed)
    kinds = rng.choice(["box", "sphere", "capsule", "cylinder"], size=6)
    obstacles = [_solid(k, rng, rng.uniform(-5, 5, 3)) for k in kinds]
    scene = prepare_scene3d(obstacles)
    c0, k = scene.centre, scene.scale
    asked = rng.permutation(scene.field.n_parts)[: rng.integers(1, scene.field.n_parts + 1)]
    for batch in np.array_split(asked, 2):
        table = scene.dop_rows(batch)
    assert np.all(np.isnan(np.delete(table, asked, axis=0)))
    for j in asked:
        s = obstacles[int(scene.field.part_obstacle[j])]
        pts = (_surface_samples(s, rng) - c0) / k
        proj = (pts @ DOP_DIRECTIONS_3D.T).min(axis=0)
        assert np.all(table[j] <= proj + 1e-12)
        assert np.all(proj - table[j] <= 0.02 * s.diameter / k)


def _surface_samples(solid, rng, n=20000):
    """Points on (or in) a primitive solid from its own parameters, in the world frame."""
    p, m = solid.params, solid.pose
    u = rng.normal(size=(n, 3))
    u /= np.linalg.norm(u, axis=1, keepdims=True)
    if solid.kind == "box":
        e = np.asarray(p["extents"], float) / 2
        x = u / np.abs(u / e).max(axis=1, keepdims=True)  # on the box surface
    elif solid.kind == "sphere":
        x = p["radius"] * u
    else:
        h = p["height"] / 2
        z = rng.uniform(-h, h, n)
        ang = rng.uniform(0, 2 * np.pi, n)
        rim = np.c_[p["radius"] * np.cos(ang), p["radius"] * np.sin(ang)]
        if solid.kind == "cylinder":
            z = np.where(rng.random(n) < 0.3, np.sign(z) * h, z)
            x = np.c_[rim, z]
        else:  # capsule: a cylinder side plus two hemispheres
            x = np.where((rng.random(n) < 0.5)[:, None], np.c_[rim, z],
                         p["radius"] * u + np.c_[np.zeros((n, 2)), np.sign(u[:, 2]) * h])
    return x @ m[1:, 1:].T + m[1:, 0]


def _hull_distance_qp(X, Y):
    """dist(hull X, hull Y) by SLSQP over convex weights (independent of GJK)."""
    from scipy.optimize import minimize

    K, L = len(X), len(Y)

    def f(z):
        d = z[:K] @ X - z[K:] @ Y
        return d @ d

    cons = [{"type": "eq", "fun": lambda z: z[:K].sum() - 1}, {"type": "eq", "fun": lambda z: z[K:].sum() - 1}]
    best = np.inf
    rng = np.random.default_rng(1)
    for _ in range(3):
        z0 = np.r_[rng.dirichlet(np.ones(K)), rng.dirichlet(np.ones(L))]
        r = minimize(f, z0, method="SLSQP", bounds=[(0, 1)] * (K + L), constraints=cons,
                     options={"ftol": 1e-16, "maxiter": 500})
        best = min(best, float(np.sqrt(max(r.fun, 0.0))))
    return best


@settings(deadline=None, max_examples=40)
@given(st.integers(0, 2**31), st.floats(-0.6, 1.5), st.integers(4, 12))
def test_gjk_finds_the_distance_of_polytopes_and_their_overlaps(seed, gap, k):
    """GJK with its simplex (not plain Gilbert steps) settles polytope pairs to the distance a
    QP computes: a reach just below the distance is certified (``bound`` above it), a reach
    just above it is found near (``upper`` within it); an overlapping pair ends with its
    simplex around the origin (``upper`` exactly 0) and no separation.  A step that kept only
    the new support point (no simplex) fails this test."""
    rng = np.random.default_rng(seed)
    box = solid_from_primitive("box", extents=rng.uniform(0.3, 2.0, 3), pose=_pose(rng, np.zeros(3)))
    field = ObstacleField([box])
    corners = np.asarray(box.core, float)  # (the obstacle's vertices, world frame)
    d = rng.normal(size=3)
    d /= np.linalg.norm(d)
    X = rng.normal(size=(k, 3)) * rng.uniform(0.05, 0.6)
    X = X - (X @ d).min() * d + (float((corners @ d).max()) + gap) * d  # lowest point gap beyond the box
    true = _hull_distance_qp(X, corners)
    one = (np.array([0]), np.array([0]))

    def run(reach):
        b, u = pair_lower_bounds(field, X[None], *one, np.array([reach]), iterations=64)
        return b[0], u[0]

    if true > 1e-3:
        below, above = true * (1 - 1e-6) - 1e-9, true * (1 + 1e-6) + 1e-9
        b, u = run(below)
        assert below < b <= true + 1e-9
        b, u = run(above)
        assert b <= true + 1e-9 and u <= above
    elif true < 1e-9:
        b, u = run(0.0)
        assert b <= 1e-9 and u == 0.0
