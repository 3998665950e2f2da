"""Spatial planning's lazy exploration (``plan_leg(lazy=True)``) on small self-made scenes:
the lean fcl tests against closed forms, the returned polyline against dense fcl distances,
and the importer's ``[benchmark] time_limit``."""

from __future__ import annotations


import fcl
import numpy as np
import pytest
import trimesh
from common import fcl_bvh, polyline_poses
from scipy.spatial.transform import Rotation, Slerp

from ratmotion.geometry.solids import solid_from_mesh
from ratmotion.planning.planner import ompl_adapter as oa
from ratmotion.planning.planner.keyframes import PlanProblem
from ratmotion.planning.planner.validity import EXPLORE_GROWTH
from ratmotion.planning.scene.loader import load_scene


def _box_distance(p: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """Euclidean distance from points (n, 3) to the box [lo, hi] (0 inside)."""
    return np.linalg.norm(np.maximum(0.0, np.maximum(lo - p, p - hi)), axis=1)


def _sphere_problem(radius=0.2):
    lo, hi = np.array([1.0, -0.5, -0.5]), np.array([1.6, 0.5, 0.5])
    body = trimesh.primitives.Sphere(radius=radius)
    box = trimesh.creation.box(extents=hi - lo)
    box.apply_translation(0.5 * (lo + hi))
    prob = PlanProblem.from_geometry(body, [box], [-1, 0, 0, 0, 0, 0, 1], [3, 0, 0, 0, 0, 0, 1],
                                     bounds=[[-2, -2, -2], [4, 2, 2]])
    return prob, lo, hi, radius


def test_lean_pose_tests_match_closed_form_distances():
    """A sphere body and a box obstacle: the proxy is the sphere grown by EXPLORE_GROWTH delta
    exactly, the distance test is the body's clearance delta; both against the point-box
    distance of the centre (poses within 1e-6 of either threshold are left out)."""
    prob, lo, hi, r = _sphere_problem()
    ch, d = prob.checker, prob.delta
    assert d > 0
    rng = np.random.default_rng(3)
    P = np.column_stack([rng.uniform([0.5, -1, -1], [2.1, 1, 1], (400, 3)), rng.normal(size=(400, 4))])
    gap = _box_distance(P[:, :3], lo, hi) - r
    for proxy, c in ((True, EXPLORE_GROWTH * d), (False, d)):
        keep = np.abs(gap - c) > 1e-6
        got = np.array([ch.explore_valid(p, proxy) for p in P[keep]])
        assert np.array_equal(got, gap[keep] > c)
        assert 0 < got.sum() < len(got)  # both answers occur


def test_mesh_proxy_holds_the_body_and_meets_walls_within_the_growth(monkeypatch):
    """With ``MESH_PROXY = "sheets"``, a torus (a non-convex mesh, as a surface: a solid's
    containment is tested exactly, not by the lean tests) near a wall (the half-space x >=
    2, a large box): the distance is the smallest gap of a vertex (a mesh's nearest point to
    a plane is a vertex). The proxy (its offset sheets) is free where the gap exceeds the
    growth g (every proxy point lies within g of the body), hits where the body crosses the
    wall (it holds the body's triangles) and where the gap is under 0.7 g (the faces near
    the nearest vertex are within 20 degrees of the wall's normal)."""
    from ratmotion.planning.planner import validity

    monkeypatch.setattr(validity, "MESH_PROXY", "sheets")
    torus = trimesh.creation.torus(major_radius=1.0, minor_radius=0.25, major_sections=48,
                                   minor_sections=24)
    wall = trimesh.creation.box(extents=[10.0, 40.0, 40.0])
    wall.apply_translation([7.0, 0.0, 0.0])
    prob = PlanProblem.from_geometry(solid_from_mesh(torus, solid=False), [wall],
                                     [-3, 0, 0, 0, 0, 0, 1], [-3, 2, 0, 0, 0, 0, 1],
                                     bounds=[[-6, -6, -6], [6, 6, 6]])
    ch = prob.checker
    g = EXPLORE_GROWTH * prob.delta
    test = ch.explore_test(True)
    rng = np.random.default_rng(11)
    rots = Rotation.random(400, random_state=rng)
    seen = {"far": 0, "cross": 0, "near": 0}
    for rot in rots:
        top = float(rot.apply(torus.vertices)[:, 0].max())
        gap = rng.choice([rng.uniform(-0.3, 0.0), rng.uniform(0.0, 0.7 * g), rng.uniform(g, 3 * g)])
        x = 2.0 - top - gap  # the body's reference point so that its largest x is 2 - gap
        got = test(x, 0.0, 0.0, *(float(v) for v in rot.as_quat()))
        if gap > g * (1 + 1e-6):
            assert got, gap
            seen["far"] += 1
        elif gap < 0:
            assert not got, gap
            seen["cross"] += 1
        elif 1e-9 < gap < 0.7 * g:
            assert not got, gap
            seen["near"] += 1
    assert min(seen.values()) >= 80


def test_lean_pose_test_of_a_turning_box_matches_the_closed_form():
    """A box body turning and moving past a sphere obstacle: ``explore_test`` without the
    proxy (the body's clearance ``delta`` by fcl's distance) at the poses of OMPL's
    interpolation (slerp by scipy) equals the closed-form box-sphere distance in the box's
    frame against ``delta`` (poses within 2e-4 of it left out: fcl's box-sphere distance is
    GJK's, seen 8e-5 too large)."""
    ext = np.array([0.8, 0.2, 0.2])
    body = trimesh.primitives.Box(extents=ext)
    ball_c, ball_r = np.array([2.0, 0.45, 0.0]), 0.2
    ball = trimesh.primitives.Sphere(radius=ball_r, center=ball_c)
    prob = PlanProblem.from_geometry(body, [ball], [0, 0, 0, 0, 0, 0, 1], [4, 0, 0, 0, 0, 0, 1],
                                     bounds=[[-1, -2, -2], [5, 2, 2]])
    ch, d = prob.checker, prob.delta
    test = ch.explore_test(False)
    rng = np.random.default_rng(5)
    decided = wrong = hits = 0
    for _ in range(60):
        a = np.concatenate([[rng.uniform(0, 1.5)], rng.uniform(-0.3, 0.3, 2),
                            Rotation.random(random_state=rng).as_quat()])
        b = np.concatenate([[rng.uniform(2.5, 4)], rng.uniform(-0.3, 0.3, 2),
                            Rotation.random(random_state=rng).as_quat()])
        s = np.arange(1, 25) / 24
        rots = Slerp([0, 1], Rotation.from_quat([a[3:], b[3:]]))(s)
        x = a[:3] + s[:, None] * (b[:3] - a[:3])
        local = rots.inv().apply(ball_c - x)  # the ball's centre in the box's frame
        dist = _box_distance(local, -ext / 2, ext / 2) - ball_r
        P = np.column_stack([x, rots.as_quat()])
        for p, g in zip(P, dist):
            if abs(g - d) < 2e-4:
                continue  # too close to call for fcl's GJK distance (seen 8e-5 above the truth)
            got = test(*(float(v) for v in p))
            decided += 1
            wrong += got != (g > d)
            hits += g <= d
    assert wrong == 0 and decided >= 1000 and 20 <= hits <= decided - 20


def test_lazy_leg_explores_a_failing_gap_finer_then_with_distances_then_plans_it(monkeypatch):
    """The order of the lazy leg's fall-backs, with the explorations, the retraction, the
    segment test and the planner stubbed: the leg's first segment fails the segment test, so
    the gap's poses are pushed off the walls (the retraction fails); the gap is explored at
    1/LAZY_FINE spacing with the proxy; its segment fails again (and its retraction), so the
    gap is explored with fcl's distances; that finds nothing, so the gap is planned with the
    segment validator, and the leg is that plan followed by its last segment."""
    prob, *_ = _sphere_problem()
    s, g = prob.poses[0], prob.poses[1]
    m = np.array([1.3, 1.5, 0.0, 0.0, 0.0, 0.0, 1.0])  # beside the box: valid
    explored, planned = [], []

    def explore(checker, bounds, start, goal, *, proxy, fine, **kw):
        explored.append((proxy, fine))
        if not proxy:
            return "timeout", None, 0.0, 0.0
        path = np.stack([start, m, goal]) if fine == 1 else np.stack([start, goal])
        return "exact", path, 0.0, 0.0

    def plan(checker, bounds, a, b, **kw):
        planned.append((a.copy(), b.copy()))
        return oa.LegResult("exact", np.stack([a, b]), 0.0, 0.0, 1)

    retracted = []

    def retract(checker, path, **kw):
        retracted.append(len(path))
        return None

    fails = iter([True, True])
    monkeypatch.setattr(oa, "retract_path", retract)
    monkeypatch.setattr(oa, "_explore", explore)
    monkeypatch.setattr(oa, "plan_leg", plan)
    monkeypatch.setattr(prob.checker, "segment_valid", lambda a, b: not next(fails, False))
    leg = oa._lazy_leg(prob.checker, prob.bounds, s, g, planner="RRTConnect", time_limit=10.0,
                       iterations=None, range_=None, simplify=False)
    assert explored == [(True, 1), (True, oa.LAZY_FINE), (False, oa.LAZY_FINE)]
    assert retracted == [2, 2]  # the failing gap s-m, then the fine gap s-m
    assert len(planned) == 1 and np.array_equal(planned[0][0], s) and np.array_equal(planned[0][1], m)
    assert leg.status == "exact" and np.array_equal(leg.path, np.stack([s, m, g]))


def _tiles(x, half, tile, window):
    """An open wall in the plane x of separate square tiles (two triangles each) with a square
    window |y|, |z| < ``window`` left open."""
    V, F = [], []
    for y0 in np.arange(-half, half, tile):
        for z0 in np.arange(-half, half, tile):
            y1, z1 = y0 + tile - 0.01, z0 + tile - 0.01
            if y1 > -window and y0 < window and z1 > -window and z0 < window:
                continue
            k = 4 * len(V)
            V.append([[x, y0, z0], [x, y1, z0], [x, y1, z1], [x, y0, z1]])
            F += [[k, k + 1, k + 2], [k, k + 2, k + 3]]
    return trimesh.Trimesh(np.reshape(V, (-1, 3)), np.array(F), process=False)


def _window_scene(tmp_path):
    wall = _tiles(2.0, 1.5, 0.25, 0.45)
    robot = trimesh.creation.box(extents=[0.6, 0.2, 0.2])
    robot = trimesh.Trimesh(robot.vertices, robot.faces[:-2], process=False)  # open: a surface
    wall.export(tmp_path / "wall.stl")
    robot.export(tmp_path / "robot.stl")
    (tmp_path / "w.toml").write_text(
        'format = "ratmotion-scene/1"\nname = "w"\nspace = "spatial"\n\n'
        "[workspace]\nbounds = [[-1.0, -1.5, -1.5], [5.0, 1.5, 1.5]]\n\n"
        '[body]\nmesh = "robot.stl"\nsolid = false\n\n'
        '[[obstacles]]\nmesh = "wall.stl"\nsolid = false\n\n'
        "[plan]\nstart = [0.0, 1.0, 0.8, 0.0, 0.0, 0.7071067811865476, 0.7071067811865476]\n"
        "goal = [4.0, 1.0, 0.8, 0.0, 0.0, 0.0, 1.0]\nseed = 1\nmargin = 0.1\n")
    return tmp_path / "w.toml", wall, robot


@pytest.mark.parametrize("retraction", [True, False])
def test_lazy_leg_polyline_keeps_half_the_margin_by_dense_fcl(tmp_path, monkeypatch, retraction):
    """A bar (an open box: a surface) must pass a window in a wall of separate tiles, start and
    goal on either side away from the window's axis.  Every segment of the lazy leg's polyline
    keeps the real robot more than delta / 2 from the wall at poses spaced delta / 2 apart
    (python-fcl collision and distance on BVHs built here from the meshes).  The proxy is
    the body itself (no growth), so the simplified path touches the tiles and only the
    segment test stands between it and the polyline.  Its vertices that lack the real body's
    clearance are bridged: by the retraction of the gap, or (with the retraction made to
    fail) by sub-legs explored at the fine spacing (the leg is never explored again as a whole
    with fcl's distances: only a gap that failed at the fine spacing with the proxy is)."""
    from ratmotion.planning.planner import validity

    monkeypatch.setattr(validity, "EXPLORE_GROWTH", 0.0)
    explored = []
    explore = oa._explore

    def recording(*args, **kwargs):
        explored.append((kwargs["proxy"], kwargs.get("fine", 1)))
        return explore(*args, **kwargs)

    monkeypatch.setattr(oa, "_explore", recording)
    pushed = []
    retract = oa.retract_path

    def retracting(*args, **kwargs):
        got = retract(*args, **kwargs) if retraction else None
        pushed.append(got is not None)
        return got

    monkeypatch.setattr(oa, "retract_path", retracting)
    path, wall, robot = _window_scene(tmp_path)
    prob = PlanProblem.from_scene(load_scene(path))
    d = prob.delta
    oa.set_seed(1)
    leg = oa.plan_leg(prob.checker, prob.bounds, prob.poses[0], prob.poses[1], lazy=True,
                      time_limit=20.0)
    assert leg.status == "exact"
    # a gap was retracted, or else explored again (first with the proxy); with fcl's distances
    # only a fine gap
    assert explored[0] == (True, 1) and pushed
    if retraction:
        assert any(pushed)
    else:
        assert explored[1] == (True, oa.LAZY_FINE)
    assert all(proxy or fine == oa.LAZY_FINE for proxy, fine in explored)
    P = leg.path
    assert np.allclose(P[0], prob.poses[0]) and np.allclose(P[-1], prob.poses[1])

    env = fcl.CollisionObject(fcl_bvh(wall), fcl.Transform())
    rob = fcl.CollisionObject(fcl_bvh(robot), fcl.Transform())
    r = float(np.linalg.norm(robot.vertices, axis=1).max())
    worst = np.inf
    for pose in polyline_poses(P, r, 0.5 * d):
        x, q = pose[:3], pose[3:]
        rob.setTransform(fcl.Transform(np.array([q[3], q[0], q[1], q[2]]), x))
        assert fcl.collide(rob, env, fcl.CollisionRequest(), fcl.CollisionResult()) == 0
        worst = min(worst, fcl.distance(rob, env, fcl.DistanceRequest(), fcl.DistanceResult()))
    assert worst >= 0.5 * d - 1e-9
    # the straight line is blocked: the planner had to go round the tiles
    assert len(P) >= 3


def test_spatial_import_writes_the_benchmark_time_limit(tmp_path):
    from ratmotion.planning.scene.omplapp import benchmark_time_limit, import_cfg

    robot = trimesh.creation.box(extents=[0.3, 0.3, 0.3])
    env = trimesh.creation.box(extents=[0.3, 3.0, 3.0])
    env.apply_translation([2.0, 0.0, 0.0])
    for name, m in (("robot.dae", robot), ("env.dae", env)):
        (tmp_path / name).write_bytes(trimesh.exchange.dae.export_collada(m))
    base = ("[problem]\nrobot=robot.dae\nworld=env.dae\n"
            "start.x=0\nstart.y=0\nstart.z=0\nstart.theta=0\nstart.axis.x=0\nstart.axis.y=0\nstart.axis.z=1\n"
            "goal.x=4\ngoal.y=0\ngoal.z=0\ngoal.theta=0\ngoal.axis.x=0\ngoal.axis.y=0\ngoal.axis.z=1\n"
            "volume.min.x=-1\nvolume.min.y=-3\nvolume.min.z=-3\nvolume.max.x=5\nvolume.max.y=3\nvolume.max.z=3\n")
    cfg = tmp_path / "p.cfg"
    cfg.write_text(base + "[benchmark]\ntime_limit=7.5\nrun_count=3\n")
    assert benchmark_time_limit(cfg) == 7.5
    assert import_cfg(cfg, tmp_path / "p.toml").plan.time_limit == 7.5
    for bad in ("", "[benchmark]\nrun_count=3\n", "[benchmark]\ntime_limit=-1\n",
                "[benchmark]\ntime_limit=inf\n", "[benchmark]\ntime_limit=soon\n"):
        cfg.write_text(base + bad)
        assert benchmark_time_limit(cfg) is None
        import_cfg(cfg, tmp_path / "q.toml")
        assert "time_limit" not in (tmp_path / "q.toml").read_text()
