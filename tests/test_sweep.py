"""Swept-area bounds against closed forms and sampled oracles.

Oracles (independent of the bound's code path): N positions of the figure from
``PlanarMotion.matrices`` placed with ``shapely.affinity``; their union lies inside the swept
area, and the union grown by twice the largest displacement of a figure point between
consecutive samples contains it.
"""

from __future__ import annotations

import numpy as np
import pytest
import shapely
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st
from shapely import affinity

from ratmotion.geometry.figures import PlanarShape
from ratmotion.motions.planar import PlanarMotion
from ratmotion.geometry.sweep import circle_sides_for_gap, hull_levels, swept_area
from ratmotion.errors import InterpolationError, InvalidInputError, RatmotionError
from ratmotion.motions.interpolate import interpolate_poses

BODIES = {
    "rect": PlanarShape.from_polygon([[-0.3, -0.2], [0.3, -0.2], [0.3, 0.2], [-0.3, 0.2]]),
    "L": PlanarShape.from_polygon([[0, 0], [0.6, 0], [0.6, 0.2], [0.2, 0.2], [0.2, 0.6], [0, 0.6]]),
    "ring": PlanarShape.from_polygon([[-0.4, -0.4], [0.4, -0.4], [0.4, 0.4], [-0.4, 0.4]],
                                     [[[-0.2, -0.2], [0.2, -0.2], [0.2, 0.2], [-0.2, 0.2]]]),
    "circle": PlanarShape.from_circle([0.1, 0.0], 0.25),
}


def _affine(M):
    return [M[1, 1], M[1, 2], M[2, 1], M[2, 2], M[1, 0], M[2, 0]]


def sampled(motion, body, n):
    """(union of n positions, the same grown to contain the swept area)."""
    t = np.linspace(*motion.t_range, n)
    M = motion.matrices(t)
    M = np.where(np.abs(M) < 1e-290, 0.0, M)  # GEOS's predicates underflow on subnormals
    if body.is_circle:
        c = M[:, 1:, 0] + np.einsum("tij,j->ti", M[:, 1:, 1:], body.center)
        # inscribed 256-gons inside; for the grown bound the exact radius plus the chord error
        inner = shapely.union_all(shapely.buffer(shapely.points(c), body.radius, quad_segs=64))
        pts = c[:, None, :]
        grow_extra = body.radius * (1 / np.cos(np.pi / 256) - 1)
    else:
        placed = [affinity.affine_transform(body.geometry, _affine(m)) for m in M]
        inner = shapely.union_all(placed)
        hull = np.asarray(body.geometry.convex_hull.exterior.coords)
        pts = M[:, None, 1:, 0] + np.einsum("tij,mj->tmi", M[:, 1:, 1:], hull)
        grow_extra = 0.0
    delta = float(np.linalg.norm(np.diff(pts, axis=0), axis=-1).max())
    grow = 2 * delta + grow_extra
    # buffer is inscribed: enlarge its radius so the chords stay outside the true offset
    outer = inner.buffer(grow / np.cos(np.pi / 64), quad_segs=16)
    return inner, outer


@st.composite
def motions(draw):
    n = draw(st.integers(2, 4))
    xy = np.array(draw(st.lists(st.tuples(st.floats(0, 5), st.floats(0, 3)), min_size=n, max_size=n)))
    steps = draw(st.lists(st.floats(-2.0, 2.0).filter(lambda v: abs(v) > 0.05), min_size=n - 1, max_size=n - 1))
    phi = np.concatenate([[0.0], np.cumsum(steps)])
    assume(np.all(np.linalg.norm(np.diff(xy, axis=0), axis=1) > 0.05))
    try:
        return interpolate_poses(np.column_stack([xy, phi])).motion
    except (InterpolationError, InvalidInputError):
        assume(False)


@settings(deadline=None, max_examples=12, suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much])
@given(motions(), st.sampled_from(sorted(BODIES)))
def test_bounds_bracket_sampled_oracles(motion, name):
    body = BODIES[name]
    sw = swept_area(motion, body, rel_gap=0.02)
    inner, outer = sampled(motion, body, 1500)
    assert sw.lower <= outer.area
    assert inner.area <= sw.upper * (1 + 1e-12)
    # the regions themselves, not just the areas
    assert sw.upper_region.buffer(1e-9).contains(inner)
    assert outer.buffer(1e-9).contains(sw.lower_region)
    assert sw.lower <= sw.upper and sw.converged and sw.gap <= 0.02


def test_gap_shrinks_with_refinement():
    motion = interpolate_poses(np.array([[0.0, 0.0, 0.0], [2.0, 1.0, 1.2], [4.0, 0.0, 2.0], [6.0, 1.0, 3.5]])).motion
    body = BODIES["L"]
    inner, outer = sampled(motion, body, 3000)
    prev = None
    for g in (0.1, 0.02, 0.004):
        sw = swept_area(motion, body, rel_gap=g)
        assert sw.converged and sw.gap <= g
        assert sw.lower <= outer.area and inner.area <= sw.upper
        if prev is not None:
            assert sw.upper - sw.lower < prev.upper - prev.lower
            assert sw.pieces >= prev.pieces
        prev = sw


def test_translation_of_a_square_matches_closed_form():
    # pure translation by (L cos th, L sin th): area = s^2 + s L (|cos th| + |sin th|)
    s, L, th = 0.5, 4.0, 0.6
    d = L * np.array([np.cos(th), np.sin(th)])
    poses = np.array([[0.0, 0.0, 0.0], [d[0] / 2, d[1] / 2, 0.0], [d[0], d[1], 0.0]])
    motion = interpolate_poses(poses, scheme="classical").motion
    body = PlanarShape.from_polygon([[-s / 2, -s / 2], [s / 2, -s / 2], [s / 2, s / 2], [-s / 2, s / 2]])
    exact = s * s + s * L * (abs(np.cos(th)) + abs(np.sin(th)))
    sw = swept_area(motion, body, rel_gap=0.005)
    assert sw.lower <= exact * (1 + 1e-12) and exact <= sw.upper * (1 + 1e-12)
    assert sw.gap <= 0.005


def test_circle_rotating_about_its_centre_sweeps_its_disk():
    poses = np.array([[0.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, 0.0, 2.0]])
    motion = interpolate_poses(poses).motion
    body = PlanarShape.from_circle([0.0, 0.0], 1.0)
    sw = swept_area(motion, body, rel_gap=0.01)
    assert sw.lower <= np.pi <= sw.upper
    assert sw.gap <= 0.01


def test_circle_sides_follow_the_gap():
    for g in (0.1, 0.01, 0.001):
        n = circle_sides_for_gap(g)
        x = np.pi / n
        ratio = np.tan(x) / (np.sin(2 * x) / 2)  # circumscribed / inscribed area
        assert ratio - 1 <= g / 4


def test_refinement_limit_is_reported():
    motion = interpolate_poses(np.array([[0.0, 0.0, 0.0], [2.0, 1.0, 1.2], [4.0, 0.0, 2.0]])).motion
    sw = swept_area(motion, BODIES["rect"], rel_gap=1e-4, max_pieces=4)
    assert not sw.converged and sw.gap > 1e-4 and sw.pieces <= 4
    assert sw.lower <= sw.upper


def test_hull_levels_contain_the_positions_and_shrink():
    motion = interpolate_poses(np.array([[0.0, 0.0, 0.0], [2.0, 1.0, 1.2], [4.0, 0.0, 2.0]])).motion
    body = BODIES["L"]
    levels = hull_levels(motion, body, (0, 1, 2))
    inner, _ = sampled(motion, body, 500)
    areas = []
    for lvl in (0, 1, 2):
        u = shapely.union_all(levels[lvl])
        assert u.buffer(1e-9).contains(inner)
        areas.append(u.area)
    assert areas[0] > areas[1] > areas[2]


def test_bad_gap_raises():
    motion = interpolate_poses(np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.4]])).motion
    for g in (0.0, 1.0, float("nan")):
        with pytest.raises(RatmotionError, match="rel_gap"):
            swept_area(motion, BODIES["rect"], rel_gap=g)


def test_subnormal_coordinates_do_not_break_the_bounds():
    # a control position with translation 2.55e-308 (subnormal) makes GEOS's
    # hulls and unions lose area; coordinates below 1e-290 are flushed to 0 before GEOS
    from pathlib import Path

    from numpy import array  # noqa: F401  (used by the stored repr)

    text = (Path(__file__).parent / "data" / "subnormal_motion.txt").read_text()
    motion = eval(text, {"array": array, "PlanarMotion": PlanarMotion})
    motion = motion[0] if isinstance(motion, tuple) else motion
    assert 0 < abs(motion.control[0, 1, 0]) < 1e-300
    body = BODIES["L"]
    sw = swept_area(motion, body, rel_gap=0.02)
    inner, outer = sampled(motion, body, 1500)
    assert inner.area <= sw.upper * (1 + 1e-12) and sw.lower <= outer.area
    assert sw.upper_region.buffer(1e-9).contains(inner)
    from ratmotion.geometry.hulls import hulls_of

    pts = np.array([[[0.0, -0.5], [2.5e-308, 0.6], [-0.49, 0.1], [0.3, 0.0]]])
    hull = hulls_of(pts)[0]
    assert abs(hull.area - shapely.convex_hull(shapely.multipoints(np.where(np.abs(pts[0]) < 1e-290, 0, pts[0]))).area) < 1e-15


def test_the_piece_limit_is_reached_in_few_refinement_steps(monkeypatch):
    # a body far from its reference point sweeps a long thin arc: the refinement runs into
    # max_pieces; near the limit each step halves as many pieces as there is room for (one piece
    # per step, each a union of every piece, is far slower); the bounds bracket the sampled area
    from shapely.geometry import box

    import ratmotion.geometry.sweep as sweep
    from ratmotion.motions.interpolate import interpolate_poses

    m = interpolate_poses([[0, 0, 0], [2, 0.3, 0.8], [4, 0, 1.6]], [0, 0.5, 1]).motion
    body = box(60.0, 60.0, 61.0, 61.0)
    calls = []
    real = sweep._totals
    monkeypatch.setattr(sweep, "_totals", lambda *a: calls.append(1) or real(*a))
    s = swept_area(m, body, rel_gap=1e-4, max_pieces=700)
    assert s.stop_reason == "pieces" and s.pieces == 700 and len(calls) <= 8, len(calls)
    poses = m.poses(np.linspace(0.0, 1.0, 4001))
    placed = [affinity.affine_transform(body, [np.cos(p), -np.sin(p), np.sin(p), np.cos(p), x, y])
              for x, y, p in poses]
    sampled = shapely.union_all(placed).area
    assert s.lower <= sampled <= s.upper
