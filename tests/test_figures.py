"""Tests of ratmotion.geometry.figures against independent computations."""

from __future__ import annotations

import numpy as np
import pytest
import shapely
from hypothesis import given, settings
from hypothesis import strategies as st
from shapely import affinity
from shapely.geometry import Point, Polygon

from ratmotion.geometry.figures import (
    ObstacleSet,
    PlanarShape,
    circle_polygon,
    convex_decomposition,
    pad_parts,
    place_shape,
)
from ratmotion.errors import InvalidInputError, RatmotionError


def _star(rng: np.random.Generator, n: int) -> np.ndarray:
    ang = np.sort(rng.uniform(0, 2 * np.pi, n))
    r = rng.uniform(0.2, 1.0, n)
    return np.stack([r * np.cos(ang), r * np.sin(ang)], axis=1)


def _check_decomposition(poly, parts):
    hulls = [Polygon(p).convex_hull for p in parts]
    for p, h in zip(parts, hulls):
        piece = Polygon(p)
        # every piece is convex: it equals its own hull
        assert abs(h.area - piece.area) <= 1e-9 * max(h.area, 1e-12)
    # the pieces tile the polygon: areas add up and their union is the polygon
    assert sum(h.area for h in hulls) == pytest.approx(poly.area, rel=1e-9)
    union = shapely.union_all(hulls)
    assert union.symmetric_difference(poly).area <= 1e-9 * poly.area


@settings(deadline=None, max_examples=30)
@given(st.integers(0, 10_000), st.integers(3, 14))
def test_convex_decomposition_tiles_random_star_polygons(seed, n):
    rng = np.random.default_rng(seed)
    poly = Polygon(_star(rng, n))
    if not poly.is_valid or poly.area < 1e-3:
        return
    parts = convex_decomposition(poly)
    _check_decomposition(poly, parts)
    assert len(parts) <= max(1, n - 2)  # never more pieces than triangles


def test_convex_decomposition_merges_an_l_shape_into_two_pieces():
    poly = Polygon([(0, 0), (2, 0), (2, 1), (1, 1), (1, 2), (0, 2)])
    parts = convex_decomposition(poly)
    _check_decomposition(poly, parts)
    assert len(parts) == 2


def test_convex_decomposition_respects_holes():
    poly = Polygon([(0, 0), (4, 0), (4, 4), (0, 4)], [[(1, 1), (3, 1), (3, 3), (1, 3)]])
    parts = convex_decomposition(poly)
    _check_decomposition(poly, parts)
    assert not any(Polygon(p).contains(Point(2, 2)) for p in parts)


def test_convex_polygon_is_one_part():
    parts = PlanarShape.from_polygon([[0, 0], [1, 0], [1, 1], [0, 1]]).convex_parts()
    assert parts.shape == (1, 4, 2)


def test_pad_parts_repeats_last_vertex():
    a = np.array([[0.0, 0], [1, 0], [0, 1]])
    b = np.array([[0.0, 0], [1, 0], [1, 1], [0, 1]])
    P = pad_parts([a, b])
    assert P.shape == (2, 4, 2)
    assert np.array_equal(P[0, 3], a[-1])
    assert not P.flags.writeable


@pytest.mark.parametrize("sides", [3, 5, 12, 64])
def test_circle_polygons_bound_the_disk(sides):
    c, r = np.array([1.5, -2.0]), 0.7
    outer = circle_polygon(c, r, sides, kind="outer")
    inner = circle_polygon(c, r, sides, kind="inner")
    # every edge of the outer polygon is at distance >= r from the centre (it contains the disk)
    assert shapely.distance(Point(c), outer.exterior) >= r
    assert outer.contains(Point(c))
    # the inner polygon's vertices are on the circle, so it lies inside the disk
    d = np.hypot(*(np.asarray(inner.exterior.coords) - c).T)
    assert np.allclose(d, r, rtol=1e-14)
    # areas: closed forms of regular polygons
    assert inner.area == pytest.approx(0.5 * sides * r * r * np.sin(2 * np.pi / sides), rel=1e-12)
    assert outer.area == pytest.approx(sides * r * r * np.tan(np.pi / sides), rel=1e-12)


def test_circle_polygon_rejects_bad_kind():
    with pytest.raises(InvalidInputError, match="kind"):
        circle_polygon([0, 0], 1.0, 8, kind="middle")


def test_invalid_polygon_names_the_reason():
    with pytest.raises(InvalidInputError, match="Self-intersection"):
        PlanarShape.from_polygon([[0, 0], [1, 1], [1, 0], [0, 1]], name="body")
    with pytest.raises(RatmotionError, match="radius"):
        PlanarShape.from_circle([0, 0], -1.0)
    with pytest.raises(InvalidInputError, match="finite"):
        PlanarShape.from_polygon([[0, 0], [np.nan, 0], [0, 1]])


@settings(deadline=None, max_examples=20)
@given(st.floats(-5, 5), st.floats(-5, 5), st.floats(-7, 7))
def test_place_shape_matches_shapely_affinity(x, y, phi):
    poly = Polygon([(0, 0), (2, 0), (2, 1), (1, 1), (1, 2), (0, 2)], [[(0.2, 0.2), (0.5, 0.2), (0.5, 0.5)]])
    shape = PlanarShape.from_geometry(poly)
    c, s = np.cos(phi), np.sin(phi)
    M = np.array([[[1, 0, 0], [x, c, -s], [y, s, c]]], dtype=float)
    placed, radii = place_shape(shape, np.repeat(M, 3, axis=0))
    ref = affinity.affine_transform(poly, [c, -s, s, c, x, y])
    for g in placed:
        assert g.symmetric_difference(ref).area < 1e-12
    assert np.all(radii == 0)
    circle = PlanarShape.from_circle([1.0, 2.0], 0.5)
    S = M.copy()
    S[:, 1:, 1:] *= 2.0  # a normalized equiform position with scale 2
    centres, r = place_shape(circle, S)
    np.testing.assert_allclose(np.asarray(centres[0].coords[0]), [x + c * 2 - s * 4, y + s * 2 + c * 4], atol=1e-12)
    assert r[0] == pytest.approx(1.0)


def test_obstacle_set_keeps_circles_exact():
    obs = ObstacleSet.from_shapes([PlanarShape.from_circle([0, 0], 1.0), Polygon([(3, 0), (4, 0), (4, 1)])])
    assert len(obs) == 2
    assert list(obs.radii) == [1.0, 0.0]
    assert obs.cores[0].geom_type == "Point"
    assert obs.max_abs == pytest.approx(4.0)
    assert obs.max_radius == 1.0


def test_from_shape_duck_typing():
    class S:
        kind = "polygon"
        polygon = np.array([[0, 0], [1, 0], [0, 1]], dtype=float)
        holes = ()

    class C:
        kind = "circle"
        center = np.array([1.0, 1.0])
        radius = 0.25

    assert PlanarShape.from_shape(S()).area == pytest.approx(0.5)
    assert PlanarShape.from_shape(C()).area == pytest.approx(np.pi / 16)


# ---- k-DOP pair filter: a lower bound of the exact distance ----------------------------------------
@settings(deadline=None, max_examples=40)
@given(st.integers(0, 10_000), st.integers(1, 80), st.sampled_from([0.0, 0.05, 0.5, 3.0]))
def test_dop_pairs_bound_the_exact_hull_distances(seed, n_sets, grow):
    """Every gap is at most the exact shapely distance between the set's convex hull and the
    core (circles: the centre), no pair closer than ``grow`` is left out, and the support
    values are the brute-force maxima.  Small and large problems (the broadcast and the
    STRtree paths)."""
    from ratmotion.geometry.figures import DOP_DIRECTIONS, dop_support

    rng = np.random.default_rng(seed)
    shapes = []
    for c in rng.uniform(0, 10, (int(rng.integers(1, 120)), 2)):
        if rng.uniform() < 0.3:
            shapes.append(PlanarShape.from_circle(c, float(rng.uniform(0.05, 0.4))))
        else:
            ring = shapely.convex_hull(shapely.multipoints(c + rng.normal(scale=0.4, size=(8, 2))))
            shapes.append(PlanarShape.from_geometry(ring))
    obs = ObstacleSet.from_shapes(shapes)
    centres = rng.uniform(0, 10, (n_sets, 1, 2))
    pts = centres + rng.normal(scale=rng.uniform(0.01, 1.0), size=(n_sets, int(rng.integers(1, 12)), 2))
    cols = np.ascontiguousarray(pts.transpose(1, 0, 2))
    h = dop_support(cols)
    brute = np.array([[max(float(np.dot(p, u)) for p in s) for s in pts] for u in DOP_DIRECTIONS])
    assert np.allclose(h, brute, rtol=0, atol=1e-12)
    i, j, gap = obs.dop_pairs(cols, grow)
    hulls = shapely.convex_hull(shapely.multipoints(pts))
    exact = shapely.distance(hulls[:, None], obs.cores[None, :])  # (n, m)
    assert np.all(gap <= exact[i, j] + 1e-12)
    listed = np.zeros(exact.shape, dtype=bool)
    listed[i, j] = True
    assert not np.any(~listed & (exact <= grow))
    assert np.all(np.diff(i) >= 0)
