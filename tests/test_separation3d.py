"""Batched separating-axis bounds (geometry/separation3d.py) against independent distances."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings, strategies as st
from scipy.optimize import minimize

from ratmotion.geometry.separation3d import hull_dop_maxima, pair_lower_bounds, part_dop_minima
from ratmotion.geometry.solids import ObstacleField, solid_from_primitive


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
