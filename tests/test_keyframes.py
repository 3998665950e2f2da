"""Tests of the OMPL adapter and the keyframe search against independent computations.

The collision oracle here is the test's own: the body is placed (by its own rotation and
translation formulas) at dense parameter values whose spacing is bounded by the maximal point
speed, and its shapely distance to the obstacles (circles exact: centre distance minus radius)
must exceed what any point can move between neighbouring samples.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import shapely
from hypothesis import given, settings
from hypothesis import strategies as st

from common import bezier_end_derivatives, cox_de_boor, normalized_jets
from ratmotion.errors import InvalidInputError
from ratmotion.planning.planner import ompl_adapter as oa
from ratmotion.planning.planner import validity
from ratmotion.planning.planner.keyframes import keyframe_times, plan_scene, polyline_at
from ratmotion.planning.scene.loader import load_scene

ROOT = Path(__file__).resolve().parents[1]
PLAN_SCENES = sorted(p.name for p in (ROOT / "scenes").glob("plan_*.toml")
                     if "spatial" not in p.name) + ["default.toml"]


# ---- oracles ------------------------------------------------------------------------------
def _body_points(shape):
    """Body vertices (m, 2) in the body frame; a circle as its centre (radius separately)."""
    if shape.kind == "circle":
        return np.asarray(shape.center, float)[None], float(shape.radius)
    return np.asarray(shape.polygon, float), 0.0


def _place(points, poses):
    """World positions (T, m, 2) of body points at poses (T, 3): R(phi) p + (x, y)."""
    c, s = np.cos(poses[:, 2]), np.sin(poses[:, 2])
    x = c[:, None] * points[None, :, 0] - s[:, None] * points[None, :, 1] + poses[:, None, 0]
    y = s[:, None] * points[None, :, 0] + c[:, None] * points[None, :, 1] + poses[:, None, 1]
    return np.stack([x, y], axis=-1)


def _obstacle_distance(scene, world, body_radius):
    """(T,) smallest distance from the body (world vertices (T, m, 2)) to every obstacle;
    negative or zero where it touches.  Polygons through shapely, circles exactly."""
    T = world.shape[0]
    if body_radius > 0:
        geoms = shapely.points(world[:, 0])
    else:
        geoms = shapely.polygons(world)
    best = np.full(T, np.inf)
    for ob in scene.obstacles:
        if ob.kind == "circle":
            d = shapely.distance(geoms, shapely.Point(ob.center)) - ob.radius
        else:
            poly = shapely.Polygon(ob.polygon, ob.holes)
            d = shapely.distance(geoms, poly)
            d = np.where(shapely.intersects(geoms, poly), -1.0, d)
        best = np.minimum(best, d - body_radius)
    return best


def dense_free(scene, pose_fn, t0=0.0, t1=1.0, slack=1e-9):
    """True if the body at ``pose_fn(t)`` misses every obstacle for all t in [t0, t1]:
    samples at spacing h with (max point speed) * h below the smallest sampled distance."""
    F, r = _body_points(scene.body)
    t = np.linspace(t0, t1, 4001)
    W = _place(F, pose_fn(t))
    v = np.linalg.norm(np.diff(W, axis=0), axis=-1).max() / (t[1] - t[0])
    P = pose_fn(t)
    v = max(v, 0.0) + r * np.abs(np.diff(P[:, 2])).max() / (t[1] - t[0])
    d = _obstacle_distance(scene, W, r)
    if d.min() <= 0:
        return False
    target = 0.25 * d.min()
    n = int(min(400_000, max(4001, np.ceil(2.0 * v * (t1 - t0) / target))))
    t = np.linspace(t0, t1, n)
    P = pose_fn(t)
    W = _place(F, P)
    step = np.linalg.norm(np.diff(W, axis=0), axis=-1).max() + r * np.abs(np.diff(P[:, 2])).max()
    d = _obstacle_distance(scene, W, r)
    # any intermediate position is within step/2 (x a safety factor 2 for curvature) of a sample
    return bool(d.min() > step + slack)


def poses_of(motion):
    """Pose function of a planar motion from its normalized matrices."""
    def f(t):
        M = motion.matrices(np.asarray(t, float))
        return np.column_stack([M[:, 1, 0], M[:, 2, 0], np.arctan2(M[:, 2, 1], M[:, 1, 1])])
    return f


def assert_c2(motion, rtol=1e-7):
    """Normalized motion C2 at every inner break: one-sided derivatives from the Bezier end
    formulas of neighbouring segments agree."""
    breaks, ctrl = motion.bezier_segments()
    scale = np.abs(ctrl).max()
    for i in range(1, len(breaks) - 1):
        hL, hR = breaks[i] - breaks[i - 1], breaks[i + 1] - breaks[i]
        L = bezier_end_derivatives(ctrl[i - 1], hL, 1)
        R = bezier_end_derivatives(ctrl[i], hR, 0)
        NL = normalized_jets(*L)
        NR = normalized_jets(*R)
        for k in range(3):
            ref = max(1.0, np.abs(NL[k]).max())
            assert np.allclose(NL[k], NR[k], rtol=0, atol=rtol * ref * max(1.0, scale)), (i, k)


# ---- results for every bundled planar planning scene (computed once) --------------------
@pytest.fixture(scope="module")
def planned():
    out = {}
    for name in PLAN_SCENES:
        scene = load_scene(ROOT / "scenes" / name)
        out[name] = (scene,) + plan_scene(scene)
    return out


@pytest.mark.parametrize("name", PLAN_SCENES)
def test_bundled_scene_motion(planned, name):
    scene, prob, res = planned[name]
    assert res.verdict == "free", res.message
    m = res.motion
    # starts at start, ends at goal (yaws modulo 2 pi)
    p0, p1 = poses_of(m)(np.array([0.0, 1.0]))
    assert np.allclose(p0[:2], scene.plan.start[:2], atol=1e-9, rtol=0)
    assert np.allclose(p1[:2], scene.plan.goal[:2], atol=1e-9, rtol=0)
    for got, want in ((p0[2], scene.plan.start[2]), (p1[2], scene.plan.goal[2])):
        assert abs(np.angle(np.exp(1j * (got - want)))) < 1e-9
    # exact start yaw, not only modulo 2 pi
    assert abs(m.poses(np.array([0.0]))[0, 2] - scene.plan.start[2]) < 1e-9
    assert_c2(m)
    assert dense_free(scene, poses_of(m))
    # the matrices the oracle used agree with an independent Cox-de Boor evaluation
    ts = np.array([0.0, 0.3, 0.77, 1.0])
    M = cox_de_boor(m.knots, m.control, m.degree, ts)
    assert np.allclose(M / M[:, :1, :1], m.matrices(ts), atol=1e-9)
    # keyframes: start and goal, times increasing on [0, 1], the motion through every keyframe
    # (fairing moves keyframes off the planner polyline)
    kf = res.keyframes
    assert kf[0, 0] == 0.0 and kf[-1, 0] == 1.0 and np.all(np.diff(kf[:, 0]) > 0)
    assert np.allclose(m.poses(kf[:, 0])[:, :2], kf[:, 1:3], atol=1e-9)
    assert res.min_distance is not None and res.min_distance > 0
    assert set(res.stage_seconds) == {"plan", "simplify", "interpolate", "certify", "prune",
                                      "fair", "time_scale"}
    # fairing never makes the motion less fair than the repaired one (invariant)
    f = res.report["fairness"]
    assert f["faired"] <= f["pruned"] <= f["repaired"] * (1 + 1e-12)
    assert len(kf) <= f["repaired_keyframes"]


@pytest.mark.parametrize("name", ["plan_thin_wall.toml", "plan_narrow.toml"])
def test_polyline_has_clearance(planned, name):
    """The planner polyline (segment validator for the grown body) keeps the real body at
    least margin / 2 from the obstacles, by the dense oracle with that clearance."""
    scene, prob, res = planned[name]
    T, P = res.polyline[:, 0], res.polyline[:, 1:]
    F, r = _body_points(scene.body)
    t = np.linspace(0, 1, 200_001)
    W = _place(F, polyline_at(T, P, t))
    d = _obstacle_distance(scene, W, r)
    step = np.linalg.norm(np.diff(W, axis=0), axis=-1).max()
    assert d.min() >= prob.delta / 2 - step


def _variant(tmp_path, name, old, new):
    """The bundled scene ``name`` with the text ``old`` replaced by ``new``."""
    text = (ROOT / "scenes" / name).read_text()
    assert old in text
    path = tmp_path / f"variant_{name}"
    path.write_text(text.replace(old, new))
    return load_scene(path)


def test_margin_reduced_by_start_clearance(tmp_path):
    text = (ROOT / "scenes" / "plan_thin_wall.toml").read_text()
    text = text.replace("start = [2.0, 2.0, 0.0]", "start = [9.96, 2.0, 0.0]")  # 0.01 from the wall
    path = tmp_path / "near.toml"
    path.write_text(text)
    from ratmotion.planning.planner.keyframes import PlanProblem

    prob = PlanProblem.from_scene(load_scene(path))
    assert prob.delta == pytest.approx(0.5 * 0.01, rel=1e-6)
    assert prob.margin_requested == pytest.approx(0.01 * np.hypot(0.06, 0.5))


@pytest.mark.parametrize("override, message", [
    ({"planner": "Foo"}, "planner: unknown planner 'Foo'"),
    ({"time_limit": -1.0}, "time_limit: must be finite and > 0, got -1.0"),
    ({"seed": 2**32}, f"seed: must be in [0, 2**32 - 1], got {2**32}"),
    ({"limits": {"max_speed": -2.0}}, "max_speed: must be finite and > 0, got -2.0"),
])
def test_overrides_are_refused_by_argument_name(override, message):
    # the library names the argument; the command line names its option (test_cmd_plan)
    from ratmotion.planning.planner.keyframes import PlanProblem

    with pytest.raises(InvalidInputError) as info:
        PlanProblem.from_scene(load_scene(ROOT / "scenes" / "plan_cluttered.toml"), **override)
    assert len(info.value.problems) == 1 and info.value.problems[0].startswith(message)


def test_via_poses_are_interpolated(tmp_path):
    scene = _variant(tmp_path, "plan_cluttered.toml", 'planner = "RRTConnect"',
                     'planner = "RRTConnect"\nvia = [[5.0, 7.5, 1.0]]')
    _, res = plan_scene(scene)
    assert res.verdict == "free"
    kf = res.keyframes
    row = kf[np.argmin(np.abs(kf[:, 1] - 5.0) + np.abs(kf[:, 2] - 7.5))]
    assert np.allclose(row[1:3], [5.0, 7.5], atol=0)
    assert abs(np.angle(np.exp(1j * (row[3] - 1.0)))) < 1e-12
    p = res.motion.poses(np.array([row[0]]))[0]
    assert np.allclose(p[:2], [5.0, 7.5], atol=1e-9)
    assert dense_free(scene, poses_of(res.motion))


def test_same_seed_same_motion_in_process():
    scene = load_scene(ROOT / "scenes" / "plan_cluttered.toml")
    from ratmotion.motions.motion_json import dumps_motion

    a = dumps_motion(plan_scene(scene)[1].motion)
    b = dumps_motion(plan_scene(scene)[1].motion)
    assert a == b


# ---- adapter units -------------------------------------------------------------------------
def test_wrap_angle_boundaries():
    w = oa.wrap_angle(np.array([np.pi, -np.pi, 3 * np.pi, 0.0, -3.0, 7.0]))
    assert np.all(w >= -np.pi) and np.all(w < np.pi)
    assert w[0] == -np.pi and w[1] == -np.pi
    assert np.allclose(np.exp(1j * w), np.exp(1j * np.array([np.pi, -np.pi, 3 * np.pi, 0, -3, 7])))


@settings(max_examples=40, deadline=None)
@given(st.floats(-10, 10), st.lists(st.floats(-np.pi, np.pi - 1e-6), min_size=1, max_size=8))
def test_unwrap_from_shortest_steps(phi0, rest):
    wrapped = np.array([oa.wrap_angle(phi0)] + rest)
    out = oa.unwrap_from(phi0, wrapped)
    assert out[0] == phi0
    # same angles modulo 2 pi, every step at most pi
    assert np.allclose(np.exp(1j * out), np.exp(1j * wrapped), atol=1e-9)
    assert np.all(np.abs(np.diff(out)) <= np.pi + 1e-12)


def test_refused_and_unknown_planners():
    for name in ("PRM", "PRMstar"):
        with pytest.raises(InvalidInputError, match="deadlock"):
            oa.check_planner_name(name)
    with pytest.raises(InvalidInputError, match="unknown planner 'Foo'"):
        oa.check_planner_name("Foo")
    assert oa.check_planner_name("RRTstar") == "RRTstar"


def test_keyframe_times_by_arc_length():
    P = np.array([[0, 0, 0], [3, 4, 0], [3, 4, 1.0], [3, 5, 1.0]], float)
    t = keyframe_times(P, radius=2.0)
    s = np.array([0, 5, 7, 8.0])
    assert np.allclose(t, s / 8, atol=1e-8)
    assert t[0] == 0 and t[-1] == 1


@settings(max_examples=25, deadline=None)
@given(st.lists(st.tuples(st.floats(-5, 5), st.floats(-5, 5), st.floats(-2, 2)), min_size=2, max_size=6),
       st.floats(0.05, 1.0))
def test_segment_poses_step_bound(pts, delta):
    """No body point moves more than the step between neighbouring checked poses (the body's
    vertices, measured directly)."""
    scene = load_scene(ROOT / "scenes" / "plan_cluttered.toml")
    from ratmotion.geometry.figures import ObstacleSet, PlanarShape

    body = PlanarShape.from_shape(scene.body)
    ch = validity.PlanarChecker(body, ObstacleSet.from_shapes(scene.obstacles), delta)
    F = np.asarray(scene.body.polygon, float)
    P = np.array(pts)
    for a, b in zip(P[:-1], P[1:]):
        S = ch.segment_poses(a, b)
        assert np.allclose(S[0], a) and np.allclose(S[-1, :2], b[:2])
        assert abs(np.angle(np.exp(1j * (S[-1, 2] - b[2])))) < 1e-9
        W = _place(F, S)
        assert np.linalg.norm(np.diff(W, axis=0), axis=-1).max() <= delta * (1 + 1e-9)


@settings(max_examples=60, deadline=None)
@given(st.tuples(st.floats(0.5, 9.5), st.floats(0.5, 7.5), st.floats(-3, 3)),
       st.tuples(st.floats(0.5, 9.5), st.floats(0.5, 7.5), st.floats(-3, 3)),
       st.sampled_from([0.02, 0.05, 0.1]))
def test_hierarchical_segment_test_against_dense_distances(a, b, delta):
    """The hierarchical segment test against the real body's distances at dense poses (the
    body's vertices move at most delta / 20 between them): accepted segments keep the real body
    at least delta / 2 (minus the dense spacing) away from every obstacle; rejected ones come
    within delta (times the circumscribing factor of the grown obstacles) somewhere."""
    scene = load_scene(ROOT / "scenes" / "plan_cluttered.toml")
    from ratmotion.geometry.figures import ObstacleSet, PlanarShape

    body = PlanarShape.from_shape(scene.body)
    ch = validity.PlanarChecker(body, ObstacleSet.from_shapes(scene.obstacles), delta)
    a = np.array(a)
    b = a + 0.3 * (np.array(b) - a)  # short segments: both outcomes occur
    fine = validity.PlanarChecker(body, ObstacleSet.from_shapes(scene.obstacles), delta, step=delta / 20)
    S = fine.segment_poses(a, b)
    d = _obstacle_distance(scene, _place(np.asarray(scene.body.polygon, float), S), 0.0)
    if ch.segment_valid(a, b):
        assert d.min() >= delta / 2 - delta / 40 - 1e-9
    else:
        assert d.min() <= delta * 1.01


def test_checker_validity_matches_distance_oracle():
    scene = load_scene(ROOT / "scenes" / "plan_cluttered.toml")
    from ratmotion.geometry.figures import ObstacleSet, PlanarShape

    delta = 0.05
    body = PlanarShape.from_shape(scene.body)
    ch = validity.PlanarChecker(body, ObstacleSet.from_shapes(scene.obstacles), delta)
    rng = np.random.default_rng(0)
    P = rng.uniform([0, 0, -np.pi], [10, 8, np.pi], size=(3000, 3))
    ok = ch.valid(P)
    d = _obstacle_distance(scene, _place(np.asarray(scene.body.polygon, float), P), 0.0)
    # valid => the real body is farther than delta (the grown body misses); and far poses valid
    assert np.all(d[ok] > delta * (1 - 1e-9))
    assert np.all(ok[d > delta * 1.01])
    assert ok.sum() > 100 and (~ok).sum() > 100


# ---- spatial scenes: oracle by fcl collide of the grown body at dense times -------------------------
SPATIAL_SCENES = sorted(p.name for p in (ROOT / "scenes").glob("plan_spatial_*.toml"))


def _fcl_shape(shape, grow=0.0):
    """A python-fcl primitive for a scene shape, grown by ``grow`` (a box by ``grow`` on every
    side contains its Minkowski sum with a ball of radius ``grow``)."""
    import fcl

    if shape.kind == "box":
        return fcl.Box(*(np.asarray(shape.box, float) + 2 * grow))
    if shape.kind == "sphere":
        return fcl.Sphere(shape.radius + grow)
    if shape.kind == "cylinder":
        return fcl.Cylinder(shape.radius + grow, shape.height + 2 * grow)
    if shape.kind == "capsule":
        return fcl.Capsule(shape.radius + grow, shape.height)
    raise AssertionError(shape.kind)


def _corners(shape):
    """Body points whose displacement bounds every body point's (extreme points)."""
    if shape.kind == "box":
        h = np.asarray(shape.box, float) / 2
        return np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)]) * h
    r, hh = shape.radius, shape.height / 2 + shape.radius  # capsule: its bounding box corners
    return np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)]) * [r, r, hh]


def dense_free_spatial(scene, motion, target):
    """fcl collide (exact for primitives, see the fcl notes) of the body grown by the largest
    point displacement between neighbouring sample times, at times dense enough that the
    displacement is below ``target``: every position in between lies in a grown sample."""
    import fcl
    from scipy.spatial.transform import Rotation

    C = _corners(scene.body)
    n = 2001
    while True:
        t = np.linspace(0, 1, n)
        M = motion.matrices(t)
        W = M[:, None, 1:, 0] + np.einsum("tij,pj->tpi", M[:, 1:, 1:], C)
        step = float(np.linalg.norm(np.diff(W, axis=0), axis=-1).max())
        if step <= target or n >= 100_000:
            break
        n = int(min(100_000, n * max(2.0, 1.5 * step / target)))
    body = fcl.CollisionObject(_fcl_shape(scene.body, step), fcl.Transform())
    obs = []
    for s in scene.obstacles:
        p = np.asarray(s.pose, float)
        obs.append(fcl.CollisionObject(_fcl_shape(s), fcl.Transform(Rotation.from_quat(p[3:]).as_matrix(), p[:3])))
    for m in M:
        body.setTransform(fcl.Transform(m[1:, 1:], m[1:, 0]))
        for o in obs:
            if fcl.collide(body, o, fcl.CollisionRequest(), fcl.CollisionResult()) > 0:
                return False, n
    return True, n


@pytest.mark.parametrize("name", SPATIAL_SCENES)
def test_spatial_scene_motion(name):
    scene = load_scene(ROOT / "scenes" / name)
    _, res = plan_scene(scene)
    assert res.verdict == "free", res.message
    m = res.motion
    p = m.poses(np.array([0.0, 1.0]))
    for got, want in ((p[0], scene.plan.start), (p[1], scene.plan.goal)):
        assert np.allclose(got[:3], want[:3], atol=1e-9, rtol=0)
        assert abs(abs(np.dot(got[3:], want[3:])) - 1) < 1e-9  # same rotation (q ~ -q)
    # C2 of the normalized 4x4 motion at inner breaks (Bezier end formulas)
    breaks, ctrl = m.bezier_segments()
    for i in range(1, len(breaks) - 1):
        L = normalized_jets(*bezier_end_derivatives(ctrl[i - 1], breaks[i] - breaks[i - 1], 1))
        R = normalized_jets(*bezier_end_derivatives(ctrl[i], breaks[i + 1] - breaks[i], 0))
        for k in range(3):
            assert np.allclose(L[k], R[k], rtol=0, atol=1e-7 * max(1.0, np.abs(L[k]).max())), (i, k)
    assert res.min_distance > 0
    ok, n = dense_free_spatial(scene, m, 0.5 * res.min_distance)
    assert ok, n


def test_spatial_oracle_sees_a_collision():
    """The oracle itself: the straight motion from start to goal of the window scene hits the
    wall above the window."""
    from ratmotion.motions.spatial import interpolate_spatial

    scene = load_scene(ROOT / "scenes" / "plan_spatial_window.toml")
    m = interpolate_spatial(np.vstack([scene.plan.start, scene.plan.goal]), [0.0, 1.0]).motion
    ok, _ = dense_free_spatial(scene, m, 0.01)
    assert not ok


def test_planar_oracle_sees_a_collision():
    from ratmotion.motions.interpolate import interpolate_poses

    scene = load_scene(ROOT / "scenes" / "plan_narrow.toml")
    m = interpolate_poses(np.vstack([scene.plan.start, scene.plan.goal]), [0.0, 1.0]).motion
    assert not dense_free(scene, poses_of(m))


def test_iteration_count_makes_optimizing_planner_deterministic(tmp_path):
    scene = _variant(tmp_path, "plan_cluttered.toml", 'planner = "RRTConnect"',
                     'planner = "RRTstar"\nplanner_iterations = 300')
    from ratmotion.motions.motion_json import dumps_motion

    a, b = plan_scene(scene)[1], plan_scene(scene)[1]
    assert a.verdict == b.verdict == "free"
    assert dumps_motion(a.motion) == dumps_motion(b.motion)
    assert np.array_equal(a.polyline, b.polyline)
    assert dense_free(scene, poses_of(a.motion))


def test_ompl_seed_avoids_zero():
    # OMPL replaces a seed of 0 by 1, which would make seeds 0 and 1 equal
    assert oa.ompl_seed(0) == 1 and oa.ompl_seed(1) == 2 and oa.ompl_seed(2**32 - 1) == 2**32 - 1


def test_shortest_turn_matches_ompl_so2_interpolation():
    """OMPL's SO(2) interpolation turns by the difference itself when |d| <= pi; check against
    OMPL directly, including turns of exactly +-pi."""
    from ompl import base as ob

    sp = ob.SO2StateSpace()
    a, b, c = sp.allocState(), sp.allocState(), sp.allocState()
    for x, y in [(0.0, np.pi), (np.pi, 0.0), (-np.pi, 0.0), (3.0, -3.0), (-3.0, 3.0), (1.0, -2.0),
                 (-np.pi, np.pi), (2.5, -1.0)]:
        a.value, b.value = x, y
        sp.interpolate(a, b, 0.25, c)
        d = float(oa.shortest_turn(y - x))
        assert np.isclose(np.exp(1j * (x + 0.25 * d)), np.exp(1j * c.value)), (x, y)
