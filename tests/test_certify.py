"""Certified planar collision checks against an independent dense-sampling oracle.

The oracle places the real figure with ``shapely.affinity`` at dense samples of the motion
evaluated by ``PlanarMotion.matrices`` (the B-spline evaluator, not the Bezier pieces the
check uses).  The largest displacement of any figure point between consecutive samples,
``delta``, bounds how far the figure can get between them: if every sample stays more than
``2 delta`` away from every obstacle, the motion is free; if a sample touches an obstacle, it
collides.
"""

from __future__ import annotations

import numpy as np
import pytest
import shapely
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st
from shapely import affinity
from shapely.geometry import Point, Polygon, box

from ratmotion.geometry.certify import VERDICTS, certify_planar, figure_hits
from ratmotion.geometry.figures import ObstacleSet, PlanarShape
from ratmotion.geometry.hulls import evaluate_segments, part_hulls, split_pieces
from ratmotion.errors import InterpolationError, InvalidInputError, RatmotionError
from ratmotion.motions.interpolate import interpolate_poses

BODIES = {
    "rect": PlanarShape.from_polygon([[-0.3, -0.2], [0.3, -0.2], [0.3, 0.2], [-0.3, 0.2]]),
    "triangle": PlanarShape.from_polygon([[0, 0], [0.5, 0.1], [0.1, 0.4]]),
    "L": PlanarShape.from_polygon([[0, 0], [0.6, 0], [0.6, 0.2], [0.2, 0.2], [0.2, 0.6], [0, 0.6]]),
    "U": PlanarShape.from_polygon([[-0.5, 0], [0.5, 0], [0.5, 0.5], [0.3, 0.5], [0.3, 0.15],
                                   [-0.3, 0.15], [-0.3, 0.5], [-0.5, 0.5]]),
    "ring": PlanarShape.from_polygon([[-0.4, -0.4], [0.4, -0.4], [0.4, 0.4], [-0.4, 0.4]],
                                     [[[-0.2, -0.2], [0.2, -0.2], [0.2, 0.2], [-0.2, 0.2]]]),
    "circle": PlanarShape.from_circle([0.1, 0.0], 0.25),
}


# ---- the oracle --------------------------------------------------------------------------------
def _affine(M):
    return [M[1, 1], M[1, 2], M[2, 1], M[2, 2], M[1, 0], M[2, 0]]


def oracle(motion, body, obstacles, clearance=0.0, n=2000, t=None):
    """(collides_at (n,), min distance per sample (n,), delta, t) from dense samples."""
    a, b = motion.t_range
    t = np.linspace(a, b, n) if t is None else t
    M = motion.matrices(t)
    if body.is_circle:
        c = M[:, 1:, 0] + np.einsum("tij,j->ti", M[:, 1:, 1:], body.center)
        placed = shapely.points(c)
        rad = body.radius * np.sqrt(np.abs(np.linalg.det(M[:, 1:, 1:])))
        pts = c[:, None, :]
    else:
        placed = np.array([affinity.affine_transform(body.geometry, _affine(m)) for m in M], dtype=object)
        rad = np.zeros(len(t))
        hull = np.asarray(body.geometry.convex_hull.exterior.coords)
        pts = M[:, None, 1:, 0] + np.einsum("tij,mj->tmi", M[:, 1:, 1:], hull)
    delta = float(np.linalg.norm(np.diff(pts, axis=0), axis=-1).max()) if len(t) > 1 else 0.0
    dist = np.full(len(t), np.inf)
    hit = np.zeros(len(t), dtype=bool)
    for ob in obstacles:
        core = ob.geometry
        d = shapely.distance(placed, core) - ob.radius - rad
        dist = np.minimum(dist, d)
        if clearance == 0 and ob.radius == 0 and not body.is_circle:
            hit |= shapely.intersects(placed, core)
        else:
            hit |= d <= clearance
    return hit, dist, delta, t


def verify_witness(motion, body, obstacle, t_hit, clearance=0.0):
    """Independent re-verification of a witness (to 1e-9 for exactly touching contacts)."""
    M = motion.matrices(np.array([t_hit]))[0]
    if body.is_circle:
        c = M[1:, 0] + M[1:, 1:] @ body.center
        d = shapely.distance(Point(c), obstacle.geometry) - obstacle.radius - body.radius
    else:
        placed = affinity.affine_transform(body.geometry, _affine(M))
        if clearance == 0 and obstacle.radius == 0 and placed.intersects(obstacle.geometry):
            return True
        d = shapely.distance(placed, obstacle.geometry) - obstacle.radius
    return d <= clearance + 1e-9


def check_certificate(motion, body, obstacles, cert, clearance=0.0, tolerance=1e-3):
    assert cert.verdict in VERDICTS
    hit, dist, delta, t = oracle(motion, body, obstacles, clearance)
    a, b = motion.t_range
    if hit.any():
        assert cert.verdict != "free", "false free: a dense sample collides"
    if dist.min() > clearance + 2 * delta + 1e-9:
        assert cert.verdict == "free", "a clearly free motion was not certified"
    if cert.verdict == "free":
        assert cert.t_free == b and cert.t_hit is None and cert.obstacle is None
        assert cert.min_distance >= clearance
        if obstacles:
            assert cert.min_distance <= dist.min() + 1e-12, "clearance bound above the sampled distance"
    elif cert.verdict == "collision":
        assert verify_witness(motion, body, obstacles[cert.obstacle], cert.t_hit, clearance)
        start = a if cert.t_free is None else cert.t_free
        assert a <= start <= cert.t_hit <= b
        assert cert.t_hit - start <= tolerance * (b - a) + 1e-15
        assert cert.min_distance == 0.0
        if cert.t_free is not None:
            assert not hit[t <= cert.t_free].any(), "the certified prefix contains a colliding sample"
    return hit, dist, delta


# ---- random scenes -----------------------------------------------------------------------------
@st.composite
def motions(draw):
    n = draw(st.integers(2, 5))
    xy = np.array(draw(st.lists(st.tuples(st.floats(0, 6), st.floats(0, 4)), min_size=n, max_size=n)))
    steps = draw(st.lists(st.floats(-2.5, 2.5).filter(lambda v: abs(v) > 0.05), min_size=n - 1, max_size=n - 1))
    phi = np.concatenate([[draw(st.floats(-3, 3))], np.cumsum(steps) + 0.0])
    phi[1:] += phi[0]
    poses = np.column_stack([xy, phi])
    assume(np.all(np.linalg.norm(np.diff(xy, axis=0), axis=1) > 0.05))
    scheme = draw(st.sampled_from(["auto", "classical"]))
    try:
        return interpolate_poses(poses, scheme=scheme).motion
    except (InterpolationError, InvalidInputError):
        assume(False)


def _placed(motion, body, t):
    M = motion.matrices(np.array([t]))[0]
    if body.is_circle:
        c = M[1:, 0] + M[1:, 1:] @ body.center
        return Point(c).buffer(body.radius, quad_segs=64)
    return affinity.affine_transform(body.geometry, _affine(M))


@st.composite
def obstacle_lists(draw, motion, body):
    a, b = motion.t_range
    out = []
    for _ in range(draw(st.integers(1, 3))):
        kind = draw(st.sampled_from(["wall", "tiny", "near", "graze", "graze", "graze", "blob"]))
        if kind == "wall":
            w = draw(st.sampled_from([1e-4, 1e-3, 1e-2]))
            L = draw(st.floats(0.5, 3.0))
            g = box(-w / 2, -L / 2, w / 2, L / 2)
            g = affinity.rotate(g, draw(st.floats(0, 180)), origin=(0, 0))
            g = affinity.translate(g, draw(st.floats(0, 6)), draw(st.floats(0, 4)))
            out.append(PlanarShape.from_geometry(g))
        elif kind == "tiny":
            c = (draw(st.floats(0, 6)), draw(st.floats(0, 4)))
            r = draw(st.sampled_from([1e-4, 1e-3, 1e-2]))
            if draw(st.booleans()):
                out.append(PlanarShape.from_circle(c, r))
            else:
                out.append(PlanarShape.from_geometry(box(c[0] - r, c[1] - r, c[0] + r, c[1] + r)))
        elif kind == "near":
            tt = draw(st.floats(a, b))
            fig = _placed(motion, body, tt)
            x0, y0, x1, y1 = fig.bounds
            eps = draw(st.sampled_from([0.0, 1e-9, 1e-6, 1e-3, 3e-2]))
            side = draw(st.sampled_from(["left", "right", "below", "above"]))
            s = draw(st.floats(0.02, 0.5))
            cx, cy = (x0 + x1) / 2, (y0 + y1) / 2
            g = {
                "right": box(x1 + eps, cy - s, x1 + eps + s, cy + s),
                "left": box(x0 - eps - s, cy - s, x0 - eps, cy + s),
                "above": box(cx - s, y1 + eps, cx + s, y1 + eps + s),
                "below": box(cx - s, y0 - eps - s, cx + s, y0 - eps),
            }[side]
            if draw(st.booleans()):
                r = s / 2
                centre = {"right": (x1 + eps + r, cy), "left": (x0 - eps - r, cy),
                          "above": (cx, y1 + eps + r), "below": (cx, y0 - eps - r)}[side]
                out.append(PlanarShape.from_circle(centre, r))
            else:
                out.append(PlanarShape.from_geometry(g))
        elif kind == "graze":
            # just outside the region swept by 300 sampled positions, at distance eps
            region = shapely.union_all([_placed(motion, body, tt) for tt in np.linspace(a, b, 300)])
            ring = shapely.orient_polygons(max(shapely.get_parts(region), key=lambda g: g.area)).exterior
            xy = np.asarray(ring.coords)
            i = draw(st.integers(0, len(xy) - 2))
            f = draw(st.floats(0.0, 1.0))
            p = xy[i] + f * (xy[i + 1] - xy[i])
            d = xy[i + 1] - xy[i]
            normal = np.array([d[1], -d[0]]) / max(np.hypot(*d), 1e-300)
            eps = draw(st.sampled_from([0.0, 1e-7, 1e-4, 1e-2]))
            r = draw(st.sampled_from([1e-3, 0.05, 0.3]))
            if draw(st.booleans()):
                out.append(PlanarShape.from_circle(p + (eps + r) * normal, r))
            else:
                q = p + eps * normal
                tangent = d / max(np.hypot(*d), 1e-300)
                corners = [q + r * tangent, q + r * tangent + r * normal, q - r * tangent + r * normal, q - r * tangent]
                out.append(PlanarShape.from_geometry(Polygon(corners)))
        else:
            c = (draw(st.floats(-1, 7)), draw(st.floats(-1, 5)))
            out.append(PlanarShape.from_circle(c, draw(st.floats(0.05, 0.6))))
    return out


def _random_scene(data):
    """(motion, body, obstacles) drawn for a random-scene test."""
    motion = data.draw(motions())
    body = BODIES[data.draw(st.sampled_from(sorted(BODIES)))]
    return motion, body, data.draw(obstacle_lists(motion, body))


@settings(deadline=None, max_examples=25, suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much])
@given(st.data())
def test_never_a_false_free_on_random_scenes(data):
    motion, body, obstacles = _random_scene(data)
    cert = certify_planar(motion, body, obstacles)
    check_certificate(motion, body, obstacles, cert)


@settings(deadline=None, max_examples=20, suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much])
@given(st.data())
def test_clearance_is_certified_on_random_scenes(data):
    motion, body, obstacles = _random_scene(data)
    D = data.draw(st.sampled_from([1e-3, 0.05, 0.3]))
    cert = certify_planar(motion, body, obstacles, clearance=D)
    check_certificate(motion, body, obstacles, cert, clearance=D)


@settings(deadline=None, max_examples=15, suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much])
@given(st.data())
def test_refined_clearance_is_certified_and_within_the_gap(data):
    """``clearance_gap``: the verdict unchanged; a free motion's refined bound is never above
    the densely sampled distance (it is certified), never below the unrefined bound, and
    within the gap of the true clearance (at least ``(1 - gap) (sampled - 2 delta)``)."""
    motion = data.draw(motions())
    body = BODIES[data.draw(st.sampled_from(sorted(BODIES)))]
    obstacles = data.draw(obstacle_lists(motion, body))
    D = data.draw(st.sampled_from([0.0, 0.05]))
    gap = data.draw(st.sampled_from([0.2, 0.05, 0.01]))
    plain = certify_planar(motion, body, obstacles, clearance=D)
    cert = certify_planar(motion, body, obstacles, clearance=D, clearance_gap=gap)
    assert cert.verdict == plain.verdict and cert.t_free == plain.t_free and cert.t_hit == plain.t_hit
    check_certificate(motion, body, obstacles, cert, clearance=D)
    if cert.verdict == "free" and obstacles:
        _, dist, delta, _ = oracle(motion, body, obstacles, D)
        assert cert.min_distance >= plain.min_distance
        assert cert.min_distance >= (1 - gap) * (dist.min() - 2 * delta) - 1e-9


@pytest.mark.parametrize("gap", [0.1, 0.01])
def test_refined_clearance_with_the_nearest_obstacle_between_samples(gap):
    """A tiny circle 0.05 beside a long straight translation, between two of the evenly spaced
    poses that give the first upper bound (which is then far too large): the refined bound
    must still be certified, equal to the closed form 0.05 within the gap."""
    from ratmotion.motions.planar import PlanarMotion, pose_to_matrix

    from ratmotion.geometry.certify import REFINE_SAMPLES

    ctrl = pose_to_matrix(np.array([[0.0, 0.0, 0.0], [100.0, 0.0, 0.0]]))
    motion = PlanarMotion.from_control_positions(1, [0.0, 0.0, 1.0, 1.0], ctrl)
    body = PlanarShape.from_polygon([[-0.1, -0.1], [0.1, -0.1], [0.1, 0.1], [-0.1, 0.1]])
    x0 = 100.0 * 10.5 / (REFINE_SAMPLES - 1)  # halfway between two samples
    dot = PlanarShape.from_circle([x0, 0.1 + 0.05 + 0.01], 0.01)
    far = PlanarShape.from_geometry(box(40.0, 5.0, 41.0, 6.0))
    cert = certify_planar(motion, body, [dot, far], clearance_gap=gap)
    assert cert.verdict == "free"
    assert (1 - gap) * 0.05 - 1e-12 <= cert.min_distance <= 0.05 + 1e-12


def test_clearance_gap_is_checked():
    motion = interpolate_poses(np.array([[0.0, 0.0, 0.0], [5.0, 0.0, 0.5]])).motion
    for bad in (0.0, 1.0, -0.1, float("nan")):
        with pytest.raises(InvalidInputError, match="clearance_gap"):
            certify_planar(motion, BODIES["rect"], [box(10, 10, 11, 11)], clearance_gap=bad)


# ---- fixed scenes ------------------------------------------------------------------------------
def _thin_wall_scene():
    motion = interpolate_poses(np.array([[0.0, 0.0, 0.0], [50.0, 0.5, 0.1], [100.0, 0.0, 0.2]])).motion
    body = PlanarShape.from_polygon([[-0.025, -0.1], [0.025, -0.1], [0.025, 0.1], [-0.025, 0.1]])
    t = np.linspace(*motion.t_range, 1000)
    placed = np.array([affinity.affine_transform(body.geometry, _affine(m)) for m in motion.matrices(t)])
    # put a thin wall into the widest gap between consecutive sampled positions near x = 30
    xs = np.array([g.bounds for g in placed])
    i = int(np.argmin(np.abs(xs[:, 0] - 30.0)))
    gap_lo, gap_hi = xs[i, 2], xs[i + 1, 0]
    assert gap_hi - gap_lo > 0.01
    mid = 0.5 * (gap_lo + gap_hi)
    wall = PlanarShape.from_geometry(box(mid - 0.002, -2.0, mid + 0.002, 2.0))
    return motion, body, wall, placed


def test_thin_wall_missed_by_1000_samples_is_found():
    motion, body, wall, placed = _thin_wall_scene()
    assert not shapely.intersects(placed, wall.geometry).any(), "the sampling check should miss the wall"
    cert = certify_planar(motion, body, [wall])
    assert cert.verdict == "collision"
    assert cert.obstacle == 0
    assert verify_witness(motion, body, wall, cert.t_hit)
    check_certificate(motion, body, [wall], cert)


def test_collision_at_start_has_no_free_prefix():
    motion = interpolate_poses(np.array([[0.0, 0.0, 0.0], [3.0, 0.0, 0.5], [6.0, 1.0, 1.0]])).motion
    body = BODIES["rect"]
    ob = PlanarShape.from_geometry(box(0.3, -1, 1.0, 1))  # touches the body's right edge at t = 0
    cert = certify_planar(motion, body, [ob])
    assert cert.verdict == "collision"
    assert cert.t_hit == motion.t_range[0] and cert.t_free is None


def test_nonconvex_body_around_a_post_is_free():
    # the post sits in the U's notch: inside the body's convex hull throughout, never touching
    body = BODIES["U"]
    motion = interpolate_poses(np.array([[0.0, 0.0, 0.0], [0.02, 0.03, 0.05], [0.0, 0.05, 0.1]])).motion
    post = PlanarShape.from_circle([0.0, 0.35], 0.1)
    cert = certify_planar(motion, body, [post])
    assert cert.verdict == "free"
    check_certificate(motion, body, [post], cert)


def test_sub_range_certifies_only_that_range():
    motion = interpolate_poses(np.array([[0.0, 0.0, 0.0], [3.0, 0.0, 0.5], [6.0, 1.0, 1.0]])).motion
    ob = PlanarShape.from_circle([0.0, 0.0], 0.1)  # inside the body at the start only
    assert certify_planar(motion, BODIES["rect"], [ob]).verdict == "collision"
    sub = certify_planar(motion, BODIES["rect"], [ob], t_range=(0.5, 1.0))
    assert sub.verdict == "free" and sub.t_range == (0.5, 1.0)


def test_grazing_contact_below_resolution_is_undecided():
    motion = interpolate_poses(np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [2.0, 0.0, 0.0]]), scheme="classical").motion
    body = BODIES["rect"]
    top = 0.2
    # a tiny square a few ulps above the body's top edge: never touched, never separable
    lo = np.nextafter(np.nextafter(top, 1.0), 1.0)
    ob = PlanarShape.from_geometry(box(0.99, lo, 1.01, 0.5))
    hit, dist, _, _ = oracle(motion, body, [ob])
    assert not hit.any() and 0 < dist.min() < 1e-14
    cert = certify_planar(motion, body, [ob], max_depth=25)
    assert cert.verdict == "undecided"
    assert cert.t_hit is None and 0 <= cert.min_distance < 1e-12
    assert cert.t_free is not None and cert.t_free < 0.5


def test_no_obstacles_is_free_with_infinite_clearance():
    motion = interpolate_poses(np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.4]])).motion
    cert = certify_planar(motion, BODIES["L"], [])
    assert cert.verdict == "free" and cert.min_distance == np.inf
    assert cert.as_dict()["min_distance"] is None


def test_bad_options_raise():
    motion = interpolate_poses(np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.4]])).motion
    for kw in ({"tolerance": 0.0}, {"tolerance": 1.5}, {"clearance": -1.0}, {"max_depth": -1}):
        with pytest.raises(RatmotionError):
            certify_planar(motion, BODIES["L"], [], **kw)


# ---- the pieces underneath ---------------------------------------------------------------------
def test_bezier_evaluation_and_split_match_the_bspline_evaluator():
    motion = interpolate_poses(np.array([[0.0, 0.0, 0.0], [2.0, 1.0, 1.0], [4.0, 0.0, 2.5], [5.0, 2.0, 3.0]])).motion
    br, ctrl = motion.with_positive_weights().bezier_segments()
    t = np.linspace(*motion.t_range, 101)
    np.testing.assert_allclose(evaluate_segments(br, ctrl, t), motion.matrices(t), atol=1e-12)
    L, R = split_pieces(ctrl, 0.5)
    mid = 0.5 * (br[:-1] + br[1:])
    br2 = np.sort(np.concatenate([br, mid]))
    ctrl2 = np.stack([L, R], axis=1).reshape((-1,) + ctrl.shape[1:])
    np.testing.assert_allclose(evaluate_segments(br2, ctrl2, t), motion.matrices(t), atol=1e-12)


@settings(deadline=None, max_examples=15, suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much])
@given(motions(), st.sampled_from(["L", "U", "ring", "triangle"]), st.integers(0, 3))
def test_part_hulls_contain_every_position(motion, name, level):
    # Wagner eq. 11: the figure at any time of a piece lies in the union of its parts' hulls
    body = BODIES[name]
    br, ctrl = motion.with_positive_weights().bezier_segments()
    for _ in range(level):
        L, R = split_pieces(ctrl, 0.5)
        br = np.sort(np.concatenate([br, 0.5 * (br[:-1] + br[1:])]))
        ctrl = np.stack([L, R], axis=1).reshape((-1,) + ctrl.shape[1:])
    hulls = part_hulls(ctrl, body.convex_parts())
    u = np.linspace(0, 1, 7)
    for i in range(len(ctrl)):
        region = shapely.union_all(hulls[i]).buffer(1e-9)
        for tt in br[i] + u * (br[i + 1] - br[i]):
            assert region.contains(_placed(motion, body, tt))


def test_figure_hits_touching_counts():
    body = PlanarShape.from_polygon([[0, 0], [1, 0], [1, 1], [0, 1]])
    obs = ObstacleSet.from_shapes([box(1.0, 0.0, 2.0, 1.0), PlanarShape.from_circle([-1.0, 0.5], 1.0)])
    M = np.eye(3)[None]
    hit, ob = figure_hits(body, obs, M)
    assert hit[0] and ob[0] == 0
    shifted = M.copy()
    shifted[0, 1, 0] = -1e-3  # away from the box, into the circle
    hit, ob = figure_hits(body, obs, shifted)
    assert hit[0] and ob[0] == 1
    far = M.copy()
    far[0, 2, 0] = 5.0
    assert not figure_hits(body, obs, far)[0][0]
    assert figure_hits(body, obs, far, clearance=4.0)[0][0]


def test_cut_pieces_reparametrize_the_sub_range():
    from ratmotion.geometry.hulls import cut_pieces, evaluate_pieces

    motion = interpolate_poses(np.array([[0.0, 0.0, 0.0], [2.0, 1.0, 1.0], [4.0, 0.0, 2.5]])).motion
    br, ctrl = motion.with_positive_weights().bezier_segments()
    u0, u1 = np.array([0.2, 0.0]), np.array([0.7, 0.35])
    sub = cut_pieces(ctrl, u0, u1)
    s = np.linspace(0, 1, 9)
    got = evaluate_pieces(sub, np.tile(s, (2, 1)))
    t = br[:-1, None] + (u0[:, None] + s[None, :] * (u1 - u0)[:, None]) * np.diff(br)[:, None]
    want = motion(t)
    np.testing.assert_allclose(got / got[..., :1, :1], want / want[..., :1, :1], atol=1e-12)


@settings(deadline=None, max_examples=25)
@given(st.integers(0, 10_000), st.integers(1, 120), st.integers(1, 60))
def test_clearance_search_matches_brute_force(seed, n_geoms, n_obs):
    """The nearest-obstacle clearance search against all pairs (circles of different radii:
    the nearest core is not always the nearest obstacle)."""
    from ratmotion.geometry.certify import _clearance_nearest, _clearance_sets

    rng = np.random.default_rng(seed)
    pts = rng.uniform(0, 10, (n_geoms, 1, 2)) + rng.uniform(-0.5, 0.5, (n_geoms, 6, 2))
    geoms = shapely.convex_hull(shapely.linestrings(pts))
    shapes = []
    for c in rng.uniform(-5, 15, (n_obs, 2)):
        if rng.random() < 0.4:
            shapes.append(PlanarShape.from_circle(c, rng.uniform(0.01, 0.5)))
        else:
            s = rng.uniform(0.01, 0.5)
            shapes.append(PlanarShape.from_geometry(box(c[0] - s, c[1] - s, c[0] + s, c[1] + s)))
    obs = ObstacleSet.from_shapes(shapes)
    off = rng.uniform(0, 0.1, n_geoms)
    brute = min(
        float(shapely.distance(g, sh.geometry)) - sh.radius - o for g, o in zip(geoms, off) for sh in shapes
    )
    assert _clearance_nearest(obs, geoms, off) == pytest.approx(brute, abs=1e-12)
    # the same from the point sets (k-DOP branch and bound for few pairs, nearest search else)
    cols = np.ascontiguousarray(pts.transpose(1, 0, 2))
    assert _clearance_sets(obs, cols, off, 0.0) == pytest.approx(brute, abs=1e-12)


@settings(deadline=None, max_examples=25)
@given(st.integers(0, 10_000), st.integers(1, 6), st.integers(1, 4), st.integers(1, 3))
def test_control_point_columns_are_the_control_positions_of_eq_11(seed, n, k, p):
    """Column layout against a plain loop over pieces, control matrices, parts and vertices:
    point (j, v) of set (piece i, part q) is E_ij (1, x, y) dehomogenized by its weight
    (Wagner eq. 11); scales are max |coordinate| times max w / min w per piece."""
    from ratmotion.geometry.hulls import control_point_columns

    rng = np.random.default_rng(seed)
    m = 4
    C = rng.normal(size=(n, k + 1, 3, 3))
    C[:, :, 0, 0] = rng.uniform(0.3, 3.0, (n, k + 1))
    C[:, :, 0, 1:] = 0.0
    parts = rng.normal(size=(p, m, 2))
    cols, scale = control_point_columns(C, parts)
    assert cols.shape == ((k + 1) * m, n * p, 2)
    for i in range(n):
        coords = []
        for q in range(p):
            got = cols[:, i * p + q]
            want = []
            for j in range(k + 1):
                for v in parts[q]:
                    h = C[i, j] @ np.array([1.0, v[0], v[1]])
                    want.append(h[1:] / h[0])
            coords.extend(want)
            d = np.linalg.norm(got[:, None, :] - np.array(want)[None, :, :], axis=2)
            assert d.min(axis=0).max() < 1e-9 and d.min(axis=1).max() < 1e-9  # the same point sets
        w = C[i, :, 0, 0]
        assert scale[i] == pytest.approx(np.abs(coords).max() * w.max() / w.min(), rel=1e-12)


def test_depth_zero_still_finds_a_witness():
    """With max_depth=0 there is no subdivision level: the whole segments are tested for a
    witness, so a motion that starts inside an obstacle is a collision at t = 0 (checked
    against shapely at the start pose); one that first touches later cannot locate the contact
    within the tolerance and is undecided with distance 0, never a collision with a coarse
    prefix."""
    body = PlanarShape.from_polygon([[-0.2, -0.1], [0.2, -0.1], [0.2, 0.1], [-0.2, 0.1]])
    motion = interpolate_poses(np.array([[0.0, 0.0, 0.0], [2.0, 1.0, 0.5], [4.0, 0.0, 1.0]])).motion
    wall = box(-0.5, -0.5, 0.5, 0.5)
    cert = certify_planar(motion, body, [PlanarShape.from_geometry(wall)], max_depth=0)
    assert cert.verdict == "collision" and cert.t_hit == 0.0 and cert.obstacle == 0
    assert affinity.translate(body.geometry, 0.0, 0.0).intersects(wall)

    late = box(3.8, -0.5, 4.5, 0.5)  # touched only near the end
    cert = certify_planar(motion, body, [PlanarShape.from_geometry(late)], max_depth=0)
    assert cert.verdict == "undecided" and cert.min_distance == 0.0 and cert.t_hit is None
    cert = certify_planar(motion, body, [PlanarShape.from_geometry(late)])
    assert cert.verdict == "collision" and cert.t_hit - cert.t_free <= 1e-3


@settings(deadline=None, max_examples=20)
@given(st.integers(0, 10_000), st.sampled_from([1e-3, 0.05, 0.3, 1.5, 40.0]), st.sampled_from([1, 30, 3000]),
       st.integers(1, 4))
def test_clearance_bound_is_exact_for_a_straight_translation(seed, gap, n_obs, degree):
    """A translation along a straight segment with control positions on it, in order: the
    hulls of the control positions of a convex figure are exactly the regions it sweeps, so
    the certified clearance bound must equal the closed form (the gap to the nearest
    obstacle, minus the rounding margin), whatever search found it: the first level's wide
    probe, the deeper probe or the far search, among 1 to 3000 obstacles."""
    from ratmotion.motions.planar import PlanarMotion, pose_to_matrix

    rng = np.random.default_rng(seed)
    x = np.sort(rng.uniform(0.0, 10.0, degree + 1))
    x[0], x[-1] = 0.0, 10.0
    ctrl = pose_to_matrix(np.column_stack([x, np.zeros(degree + 1), np.zeros(degree + 1)]))
    motion = PlanarMotion.from_control_positions(degree, np.r_[np.zeros(degree + 1), np.ones(degree + 1)], ctrl)
    body = PlanarShape.from_polygon([[-0.5, -0.5], [0.5, -0.5], [0.5, 0.5], [-0.5, 0.5]])
    # swept region: [-0.5, 10.5] x [-0.5, 0.5]; the nearest obstacle lies `gap` above it, the
    # others (boxes and circles) at least 2 gap + 0.1 away
    shapes = [PlanarShape.from_geometry(box(3.0, 0.5 + gap, 3.5, 1.0 + gap))]
    far = 2 * gap + 0.1
    for c in rng.uniform([-20.0, 0.8 + far], [30.0, 60.0 + far], (n_obs - 1, 2)) * [1.0, rng.choice([-1.0, 1.0])]:
        if rng.random() < 0.3:
            shapes.append(PlanarShape.from_circle(c, 0.3))
        else:
            shapes.append(PlanarShape.from_geometry(box(c[0] - 0.3, c[1] - 0.3, c[0] + 0.3, c[1] + 0.3)))
    cert = certify_planar(motion, body, shapes)
    assert cert.verdict == "free"
    assert cert.min_distance <= gap
    assert cert.min_distance == pytest.approx(gap, abs=1e-9)
