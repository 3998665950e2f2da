"""Certified motion validation for OMPL (planning/planner/motion_validator.py and
certified_segments.py), against independent computations.

The oracles never go through ratmotion's geometry classes: OMPL's own
``space.interpolate`` gives the states of a segment (10^4 of them), and shapely (the body
placed by ``shapely.affinity``) or python-fcl objects built here decide contact at each.
A ``free`` answer must never meet a sampled contact; the thin-wall cases are ones that OMPL's
default ``DiscreteMotionValidator`` passes; a deliberately halved growth bound must be caught
calling a colliding segment free.
"""

from __future__ import annotations

import math

import fcl
import numpy as np
import pytest
import shapely
from hypothesis import given, settings
from hypothesis import strategies as st
from ompl import base as ob
from ompl import geometric as og
from ompl import util as ou
from shapely import affinity
from shapely.geometry import Point, Polygon

from ratmotion.errors import InvalidInputError
from ratmotion.planning.planner import certified_segments as cs
from ratmotion.planning.planner.motion_validator import (
    CertifiedMotionValidator,
    CertifiedStateValidityChecker,
    certified_setup,
    scene_state_space,
    state_values,
)
from ratmotion.planning.planner.ompl_adapter import wrap_angle
from ratmotion.planning.scene.loader import parse_scene

ou.setLogLevel(ou.LOG_ERROR)

N_SAMPLES = 10_000

BODY = [[-0.01, -0.2], [0.01, -0.2], [0.01, 0.2], [-0.01, 0.2]]
WALL = [[5.0, 0.0], [5.001, 0.0], [5.001, 7.0], [5.0, 7.0]]  # 1e-3 thick, gap above y = 7
BLOCK = [[2.0, 2.0], [3.0, 2.0], [3.0, 3.5], [2.0, 3.5]]
L_SHAPE = [[6.5, 1.0], [8.5, 1.0], [8.5, 1.4], [7.0, 1.4], [7.0, 3.0], [6.5, 3.0]]
CIRCLE = ((7.5, 7.0), 0.6)


def planar_scene(obstacles=None, body=None, bounds=((0.0, 0.0), (10.0, 10.0))):
    if obstacles is None:
        obstacles = [{"polygon": WALL}, {"polygon": BLOCK}, {"polygon": L_SHAPE},
                     {"circle": {"center": list(CIRCLE[0]), "radius": CIRCLE[1]}}]
    doc = {"format": "ratmotion-scene/1", "name": "mv", "space": "planar",
           "workspace": {"bounds": [list(bounds[0]), list(bounds[1])]},
           "body": {"polygon": BODY} if body is None else body, "obstacles": obstacles}
    return parse_scene(doc, "mv.toml")


def spatial_scene(body=(0.6, 0.3, 0.1)):
    wall = [{"box": [0.2, 4.0, 1.5], "pose": [0.0, 0.0, -1.25, 0, 0, 0, 1]},
            {"box": [0.2, 4.0, 1.5], "pose": [0.0, 0.0, 1.25, 0, 0, 0, 1]},
            {"box": [0.2, 1.5, 1.0], "pose": [0.0, -1.25, 0.0, 0, 0, 0, 1]},
            {"box": [0.2, 1.5, 1.0], "pose": [0.0, 1.25, 0.0, 0, 0, 0, 1]},
            {"box": [0.002, 4.0, 4.0], "pose": [1.5, 0.0, 0.0, 0, 0, 0, 1]},  # a thin plate
            {"sphere": 0.3, "pose": [-1.5, 1.0, 0.5, 0, 0, 0, 1]}]
    doc = {"format": "ratmotion-scene/1", "name": "mv3", "space": "spatial",
           "workspace": {"bounds": [[-3.0, -2.0, -2.0], [3.0, 2.0, 2.0]]},
           "body": {"box": list(body)}, "obstacles": wall}
    return parse_scene(doc, "mv3.toml")


# ---------------------------------------------------------------------------------------------
# the oracles: OMPL's interpolation, shapely / fcl called directly


def ompl_samples(space, s1, s2, n=N_SAMPLES, size=3):
    """(n, size) values of OMPL's own interpolation at t = i / (n - 1)."""
    out = space.allocState()
    rows = np.empty((n, size))
    for i, t in enumerate(np.linspace(0.0, 1.0, n)):
        space.interpolate(s1, s2, float(t), out)
        rows[i] = state_values(out, size)
    return rows


def placed_bodies(poses, body=BODY):
    """The body polygon at poses (T, 3), placed here: ``R(yaw) p + (x, y)``."""
    P = np.asarray(poses, dtype=float).reshape(-1, 3)
    B = np.asarray(body, dtype=float)
    c, s = np.cos(P[:, 2])[:, None], np.sin(P[:, 2])[:, None]
    ring = np.stack([P[:, :1] + c * B[:, 0] - s * B[:, 1], P[:, 1:2] + s * B[:, 0] + c * B[:, 1]], axis=-1)
    return shapely.polygons(ring)


def planar_contacts(poses, obstacles=None, body=BODY, circles=(CIRCLE,)):
    """(T,) bool: the body at poses (T, 3) touches an obstacle (shapely's predicates on each
    obstacle polygon; circles by the exact centre distance)."""
    if obstacles is None:
        obstacles = [WALL, BLOCK, L_SHAPE]
    placed = placed_bodies(poses, body)
    hit = np.zeros(len(placed), dtype=bool)
    for o in obstacles:
        hit |= shapely.intersects(Polygon(o), placed)
    for (c, r) in circles:
        hit |= shapely.distance(Point(c), placed) <= r
    return hit


def test_the_oracle_places_the_body_as_shapely_affinity_does():
    rng = np.random.default_rng(0)
    for p in np.column_stack([rng.uniform(-5, 5, (20, 2)), rng.uniform(-4, 4, 20)]):
        want = affinity.translate(affinity.rotate(Polygon(BODY), p[2], origin=(0, 0), use_radians=True),
                                  p[0], p[1])
        assert shapely.equals_exact(placed_bodies([p])[0], want, tolerance=1e-12)


def spatial_contacts(poses, scene):
    """(T,) bool: fcl.collide of the body box at poses (T, 7) with each obstacle, fcl
    primitives built here."""
    b = scene.body.box
    body = fcl.CollisionObject(fcl.Box(*b), fcl.Transform())
    obs = []
    for s in scene.obstacles:
        q = s.pose[3:]
        tf = fcl.Transform(np.array([q[3], q[0], q[1], q[2]]), np.array(s.pose[:3]))
        geom = fcl.Box(*s.box) if s.kind == "box" else fcl.Sphere(s.radius)
        obs.append(fcl.CollisionObject(geom, tf))
    out = np.zeros(len(poses), dtype=bool)
    for i, p in enumerate(poses):
        q = p[3:] / np.linalg.norm(p[3:])
        body.setTransform(fcl.Transform(np.array([q[3], q[0], q[1], q[2]]), np.array(p[:3])))
        out[i] = any(fcl.collide(body, o, fcl.CollisionRequest(), fcl.CollisionResult()) > 0
                     for o in obs)
    return out


class Setup:
    """A SimpleSetup over the scene's space with the certified checks installed."""

    def __init__(self, scene, clearance=0.0, default=False):
        self.scene = scene
        self.ss = og.SimpleSetup(scene_state_space(scene))
        self.si = self.ss.getSpaceInformation()
        self.space = self.ss.getStateSpace()
        self.checker = CertifiedStateValidityChecker(self.si, scene, clearance=clearance)
        self.mv = CertifiedMotionValidator(self.si, scene, clearance=clearance)
        self.ss.setStateValidityChecker(self.checker)
        if not default:
            self.si.setMotionValidator(self.mv)
        self.si.setup()  # (SimpleSetup.setup without a goal segfaults)

    def state(self, values):
        s = self.space.allocState()
        if len(values) == 3:
            s.setXY(float(values[0]), float(values[1]))
            s.setYaw(float(values[2]))
        else:
            s.setXYZ(*(float(v) for v in values[:3]))
            r = s.rotation()
            q = np.asarray(values[3:], float) / np.linalg.norm(values[3:])
            r.x, r.y, r.z, r.w = (float(v) for v in q)
        return s


# ---------------------------------------------------------------------------------------------
# OMPL's interpolation, reproduced


@settings(max_examples=60, deadline=None)
@given(st.lists(st.floats(-math.pi, math.pi), min_size=2, max_size=2),
       st.lists(st.floats(0.0, 10.0), min_size=4, max_size=4))
def test_se2_interpolation_is_the_wheels(yaws, xy):
    space = scene_state_space(planar_scene())
    a = np.array([xy[0], xy[1], yaws[0]])
    b = np.array([xy[2], xy[3], yaws[1]])
    s1, s2, out = space.allocState(), space.allocState(), space.allocState()
    for s, v in ((s1, a), (s2, b)):
        s.setXY(float(v[0]), float(v[1]))
        s.setYaw(float(v[2]))
    t = np.linspace(0.0, 1.0, 33)
    mine = cs.se2_interpolate(a, b, t)
    for i, ti in enumerate(t):
        space.interpolate(s1, s2, float(ti), out)
        assert np.array_equal(mine[i], state_values(out, 3)), (a, b, ti)
    assert cs.PlanarSegments.interpolate_half(a, b) == tuple(cs.se2_interpolate(a, b, [0.5])[0])


def test_se2_interpolation_wraps_through_pi_like_the_wheel():
    space = scene_state_space(planar_scene())
    s1, s2, out = space.allocState(), space.allocState(), space.allocState()
    for y1, y2 in ((3.0, -3.0), (-3.1, 3.1), (0.2, -2.9), (-math.pi, math.pi - 1e-9), (1.0, 1.0 - math.pi)):
        s1.setXY(1, 1)
        s1.setYaw(y1)
        s2.setXY(2, 3)
        s2.setYaw(y2)
        for t in (0.0, 0.3, 0.5, 0.77, 1.0):
            space.interpolate(s1, s2, t, out)
            assert np.array_equal(cs.se2_interpolate([1, 1, y1], [2, 3, y2], [t])[0],
                                  state_values(out, 3)), (y1, y2, t)


def _random_quaternion(rng):
    q = rng.normal(size=4)
    return q / np.linalg.norm(q)


@pytest.mark.parametrize("case", ["random", "opposite", "close", "tiny", "identical"])
def test_se3_interpolation_is_the_wheels(case):
    space = scene_state_space(spatial_scene())
    rng = np.random.default_rng(7)
    s1, s2, out = space.allocState(), space.allocState(), space.allocState()
    for _ in range(20):
        q1 = _random_quaternion(rng)
        if case == "random":
            q2 = _random_quaternion(rng)
        elif case == "opposite":  # q1 . q2 < 0: the shorter arc goes to -q2
            q2 = _random_quaternion(rng)
            q2 = -q2 if np.dot(q1, q2) > 0 else q2
        else:
            angle = {"close": 1e-3, "tiny": 1e-5, "identical": 0.0}[case]
            axis = rng.normal(size=3)
            axis /= np.linalg.norm(axis)
            dq = np.r_[axis * math.sin(angle / 2), math.cos(angle / 2)]
            x1, y1, z1, w1 = q1
            x2, y2, z2, w2 = dq
            q2 = np.array([w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2, w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2,
                           w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2, w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2])
        a = np.r_[rng.uniform(-1, 1, 3), q1]
        b = np.r_[rng.uniform(-1, 1, 3), q2]
        for s, v in ((s1, a), (s2, b)):
            s.setXYZ(*(float(x) for x in v[:3]))
            r = s.rotation()
            r.x, r.y, r.z, r.w = (float(x) for x in v[3:])
        t = np.linspace(0.0, 1.0, 17)
        mine = cs.se3_interpolate(a, b, t)
        for i, ti in enumerate(t):
            space.interpolate(s1, s2, float(ti), out)
            assert np.allclose(mine[i], state_values(out, 7), rtol=0, atol=4e-16), (case, ti)


def test_degenerate_slerp_keeps_q1_and_the_bound_covers_the_end_state():
    # OMPL keeps q1 for |q1 . q2| > 1 - 1e-9 (even at t = 1); the end state's rotation then
    # differs, and the jump term of the growth covers it
    a = np.array([0.0, 0, 0, 0, 0, 0, 1])
    b = np.array([1.0, 0, 0, 0, 0, math.sin(5e-6), math.cos(5e-6)])
    P = cs.se3_interpolate(a, b, [0.0, 0.5, 1.0])
    assert np.array_equal(P[:, 3:], np.tile(a[3:], (3, 1)))
    L, jump = cs.segment_speed(a, b, 2.0)
    assert L == pytest.approx(1.0) and jump == pytest.approx(2.0 * 1e-5, rel=1e-5)


# ---------------------------------------------------------------------------------------------
# verdicts against dense sampling


def _segments(rng, n):
    out = []
    for _ in range(n):
        a = np.r_[rng.uniform(0.3, 9.7, 2), rng.uniform(-math.pi, math.pi)]
        if rng.random() < 0.5:  # short segments near obstacles as well as long ones
            b = np.r_[np.clip(a[:2] + rng.normal(scale=1.5, size=2), 0.3, 9.7), rng.uniform(-math.pi, math.pi)]
        else:
            b = np.r_[rng.uniform(0.3, 9.7, 2), rng.uniform(-math.pi, math.pi)]
        out.append((a, b))
    return out


def test_planar_check_motion_never_true_where_sampling_finds_a_contact():
    p = Setup(planar_scene())
    rng = np.random.default_rng(11)
    seen = {"free": 0, "contact": 0}
    for a, b in _segments(rng, 60):
        s1, s2 = p.state(a), p.state(b)
        verdict = p.mv.checkMotion(s1, s2)
        assert type(verdict) is bool
        S = ompl_samples(p.space, s1, s2)
        hit = planar_contacts(S)
        if hit.any():
            seen["contact"] += 1
            assert verdict is False, (a, b)
            state, frac = p.mv.last_valid(s1, s2)
            first = np.flatnonzero(hit)[0] / (N_SAMPLES - 1)
            assert frac <= first, (a, b, frac, first)
            # the returned state is OMPL's own interpolation at the fraction, and valid when > 0
            want = p.space.allocState()
            p.space.interpolate(s1, s2, frac, want)
            assert np.array_equal(state_values(state, 3), state_values(want, 3))
            if not planar_contacts([state_values(s1, 3)])[0]:
                assert not planar_contacts([state_values(state, 3)])[0]
            cert = p.mv.certify(s1, s2)
            assert cert.verdict == "collision" and cert.t_free <= first
            assert cert.t_free < first or first == 0  # (t = 0 collides: nothing is certified)
            assert planar_contacts(cs.se2_interpolate(a, b, [cert.t_hit]))[0]
        elif verdict:
            seen["free"] += 1
    assert seen["free"] >= 5 and seen["contact"] >= 20, seen


_CORNERS = np.array([p for o in (WALL, BLOCK, L_SHAPE) for p in o], dtype=float)


@settings(max_examples=30, deadline=None)
@given(st.integers(0, len(_CORNERS) - 1), st.floats(-0.03, 0.03), st.floats(0, 2 * math.pi),
       st.floats(0.05, 3.0), st.floats(-math.pi, math.pi), st.floats(-math.pi, math.pi),
       st.floats(0.0, 1.0))
def test_grazing_segments_past_corners(corner, offset, direction, length, yaw, turn, where):
    # a segment whose reference point passes an obstacle corner at `offset` (the body reaches
    # 0.2 from it), turning on the way: near misses and shallow contacts
    p = Setup(planar_scene())
    c = _CORNERS[corner]
    u = np.array([math.cos(direction), math.sin(direction)])
    n = np.array([-u[1], u[0]])
    mid = c + n * (0.2 + offset)
    a = np.r_[np.clip(mid - where * length * u, 0.0, 10.0), float(wrap_angle(yaw))]
    b = np.r_[np.clip(mid + (1 - where) * length * u, 0.0, 10.0), float(wrap_angle(yaw + turn))]  # [-pi, pi)
    s1, s2 = p.state(a), p.state(b)
    verdict = p.mv.checkMotion(s1, s2)
    hit = planar_contacts(ompl_samples(p.space, s1, s2))
    if hit.any():
        assert verdict is False
        assert p.mv.last_valid(s1, s2)[1] <= np.flatnonzero(hit)[0] / (N_SAMPLES - 1)


def test_thin_wall_passed_by_the_discrete_validator_is_refused():
    scene = planar_scene(obstacles=[{"polygon": WALL}])
    certified = Setup(scene)
    discrete = Setup(scene, default=True)  # OMPL's DiscreteMotionValidator, default resolution
    a, b = (1.0, 3.0, 0.0), (9.0, 3.3, 0.1)
    d1, d2 = discrete.state(a), discrete.state(b)
    assert discrete.si.isValid(d1) and discrete.si.isValid(d2)
    assert discrete.si.checkMotion(d1, d2) is True  # it steps over the 1e-3 wall
    S = ompl_samples(discrete.space, d1, d2)
    hit = planar_contacts(S, [WALL], circles=())
    assert hit.any()  # the motion does cross the wall
    c1, c2 = certified.state(a), certified.state(b)
    assert certified.mv.checkMotion(c1, c2) is False
    state, frac = certified.mv.last_valid(c1, c2)
    assert 0 < frac <= np.flatnonzero(hit)[0] / (N_SAMPLES - 1)
    assert state_values(state, 3)[0] + 0.0101 < 5.0  # the plate is still before the wall


def test_free_answers_for_segments_in_the_open_and_near_misses():
    p = Setup(planar_scene())
    # a long free segment, a near miss above the wall's top (plate end 2e-3 above it), a turn
    # in place next to the block
    cases = [((0.5, 9.0, 0.0), (9.5, 9.5, 0.3)),
             ((4.0, 7.202, 0.0), (6.0, 7.202, 0.0)),
             ((2.5, 1.5, math.pi / 2), (2.5, 1.5, -math.pi / 2 + 0.3))]
    for a, b in cases:
        s1, s2 = p.state(a), p.state(b)
        S = ompl_samples(p.space, s1, s2)
        assert not planar_contacts(S).any()
        assert p.mv.checkMotion(s1, s2) is True, (a, b)
        assert p.mv.last_valid(s1, s2)[1] == 1.0


def test_clearance_is_certified():
    c = 0.05
    p = Setup(planar_scene(), clearance=c)
    rng = np.random.default_rng(5)
    obstacles = [Polygon(o) for o in (WALL, BLOCK, L_SHAPE)]
    proved = 0
    for a, b in _segments(rng, 40):
        s1, s2 = p.state(a), p.state(b)
        if not p.mv.checkMotion(s1, s2):
            continue
        proved += 1
        S = ompl_samples(p.space, s1, s2, n=2000)
        placed = placed_bodies(S)
        d = min(min(shapely.distance(o, placed).min() for o in obstacles),
                (shapely.distance(Point(CIRCLE[0]), placed) - CIRCLE[1]).min())
        assert d > c, (a, b, d)
    assert proved >= 5


def test_a_halved_growth_bound_calls_a_colliding_segment_free(monkeypatch):
    # the body is 0.02 wide; from x = 0 to 10 it crosses the wall at x = 8: at the middle pose
    # (x = 5) the wall is 2.99 away, less than the true growth 5 and more than half of it
    scene = planar_scene(obstacles=[{"polygon": [[8.0, 0.0], [8.001, 0.0], [8.001, 10.0], [8.0, 10.0]]}],
                         bounds=((-1.0, 0.0), (11.0, 10.0)))
    a, b = (0.0, 5.0, 0.0), (10.0, 5.0, 0.0)
    p = Setup(scene)
    s1, s2 = p.state(a), p.state(b)
    assert planar_contacts(ompl_samples(p.space, s1, s2), [scene.obstacles[0].polygon], circles=()).any()
    assert p.mv.checkMotion(s1, s2) is False
    true_speed = cs.segment_speed
    monkeypatch.setattr(cs, "segment_speed", lambda a, b, r: tuple(0.5 * v for v in true_speed(a, b, r)))
    assert p.mv.checkMotion(s1, s2) is True  # the broken bound certifies a collision as free
    monkeypatch.undo()
    assert p.mv.checkMotion(s1, s2) is False


def test_circle_body_and_holes():
    # a disk body, an obstacle with a hole: inside the hole is free, crossing its rim is not
    ring = {"polygon": [[3, 3], [7, 3], [7, 7], [3, 7]], "holes": [[[4, 4], [6, 4], [6, 6], [4, 6]]]}
    scene = planar_scene(obstacles=[ring], body={"circle": {"center": [0.1, 0.0], "radius": 0.3}})
    p = Setup(scene)
    inside = ((4.6, 4.6, 0.0), (5.2, 5.4, 2.0))
    across = ((5.0, 5.0, 0.0), (8.5, 5.0, 0.0))
    s1, s2 = p.state(inside[0]), p.state(inside[1])
    assert p.mv.checkMotion(s1, s2) is True
    t1, t2 = p.state(across[0]), p.state(across[1])
    assert p.mv.checkMotion(t1, t2) is False
    S = ompl_samples(p.space, t1, t2)
    shell = Polygon(ring["polygon"], ring["holes"])
    c, s = np.cos(S[:, 2]), np.sin(S[:, 2])
    centres = shapely.points(np.column_stack([S[:, 0] + 0.1 * c, S[:, 1] + 0.1 * s]))
    first = np.flatnonzero(shapely.distance(shell, centres) <= 0.3)[0] / (N_SAMPLES - 1)
    assert p.mv.last_valid(t1, t2)[1] <= first


def test_a_body_with_a_hole_around_a_rod():
    # a square frame (hole 0.6 wide) around a 0.04 rod: small moves keep the rod in the hole
    shell = [[-0.5, -0.5], [0.5, -0.5], [0.5, 0.5], [-0.5, 0.5]]
    hole = [[-0.3, -0.3], [0.3, -0.3], [0.3, 0.3], [-0.3, 0.3]]
    rod = [[4.98, 4.98], [5.02, 4.98], [5.02, 5.02], [4.98, 5.02]]
    scene = planar_scene(obstacles=[{"polygon": rod}], body={"polygon": shell, "holes": [hole]})
    p = Setup(scene)
    rng = np.random.default_rng(4)
    seen = {"free": 0, "contact": 0}
    for _ in range(40):
        a = np.r_[5 + rng.uniform(-0.2, 0.2, 2), rng.uniform(-1.0, 1.0)]
        b = np.r_[5 + rng.uniform(-0.3, 0.3, 2), rng.uniform(-1.0, 1.0)]
        s1, s2 = p.state(a), p.state(b)
        verdict = p.mv.checkMotion(s1, s2)
        S = ompl_samples(p.space, s1, s2, n=3000)
        c, s_ = np.cos(S[:, 2])[:, None], np.sin(S[:, 2])[:, None]

        def ring(pts):  # the frame's ring at every sampled pose, by the rotation matrices
            pts = np.asarray(pts, float)
            return shapely.linearrings(np.stack([c * pts[:, 0] - s_ * pts[:, 1] + S[:, :1],
                                                 s_ * pts[:, 0] + c * pts[:, 1] + S[:, 1:2]], axis=-1))

        placed = shapely.polygons(ring(shell), holes=ring(hole)[:, None])
        hit = shapely.intersects(Polygon(rod), placed)
        if hit.any():
            seen["contact"] += 1
            assert verdict is False
            assert p.mv.last_valid(s1, s2)[1] <= np.flatnonzero(hit)[0] / 2999
        elif verdict:
            seen["free"] += 1
    assert seen["free"] >= 5 and seen["contact"] >= 5, seen


def test_out_of_bounds_states_are_not_valid():
    p = Setup(planar_scene())
    s1 = p.state((1.0, 9.0, 0.0))
    s2 = p.state((11.0, 9.0, 0.0))  # outside the workspace
    assert p.mv.checkMotion(s1, s2) is False
    assert p.checker.isValid(s2) is False and p.checker.isValid(s1) is True
    with pytest.raises(InvalidInputError, match="bounds"):
        p.mv.certify(s1, s2)


def test_spatial_check_motion_against_fcl_sampling():
    scene = spatial_scene()
    p = Setup(scene)
    rng = np.random.default_rng(3)
    seen = {"free": 0, "contact": 0}
    for _ in range(24):
        a = np.r_[rng.uniform([-2.8, -1.8, -1.8], [2.8, 1.8, 1.8]), _random_quaternion(rng)]
        if rng.random() < 0.5:
            b = np.r_[np.clip(a[:3] + rng.normal(scale=0.6, size=3), -1.8, 1.8), _random_quaternion(rng)]
        else:
            b = np.r_[rng.uniform([-2.8, -1.8, -1.8], [2.8, 1.8, 1.8]), _random_quaternion(rng)]
        s1, s2 = p.state(a), p.state(b)
        verdict = p.mv.checkMotion(s1, s2)
        assert type(verdict) is bool
        S = ompl_samples(p.space, s1, s2, n=2000, size=7)
        hit = spatial_contacts(S, scene)
        if hit.any():
            seen["contact"] += 1
            assert verdict is False
            frac = p.mv.last_valid(s1, s2)[1]
            assert frac <= np.flatnonzero(hit)[0] / 1999
        elif verdict:
            seen["free"] += 1
    assert seen["free"] >= 3 and seen["contact"] >= 5, seen


def test_spatial_thin_plate_passed_by_the_discrete_validator_is_refused():
    scene = spatial_scene(body=(0.01, 0.3, 0.3))  # thin along x, like the plate
    certified, discrete = Setup(scene), Setup(scene, default=True)
    a = (1.0, 0.0, 1.8, 0, 0, 0, 1)
    b = (2.0, 0.3, 1.8, 0, 0, 0.2, 0.98)
    d1, d2 = discrete.state(a), discrete.state(b)
    assert discrete.si.isValid(d1) and discrete.si.isValid(d2)
    assert discrete.si.checkMotion(d1, d2) is True
    S = ompl_samples(discrete.space, d1, d2, n=N_SAMPLES, size=7)
    hit = spatial_contacts(S, scene)
    assert hit.any()
    c1, c2 = certified.state(a), certified.state(b)
    assert certified.mv.checkMotion(c1, c2) is False
    assert certified.mv.last_valid(c1, c2)[1] <= np.flatnonzero(hit)[0] / (N_SAMPLES - 1)
    free_a, free_b = (-2.5, -1.5, 1.7, 0, 0, 0, 1), (-2.0, 1.5, -1.7, 0.3, 0, 0, 0.95)
    f1, f2 = certified.state(free_a), certified.state(free_b)
    assert not spatial_contacts(ompl_samples(certified.space, f1, f2, n=2000, size=7), scene).any()
    assert certified.mv.checkMotion(f1, f2) is True


# ---------------------------------------------------------------------------------------------
# planners, set-up, refusals


def _solve(scene, planner, seconds, start, goal, size):
    ss = og.SimpleSetup(scene_state_space(scene))
    checker, mv = certified_setup(ss, scene, planner=planner)
    space = ss.getStateSpace()
    s0, s1 = space.allocState(), space.allocState()
    for s, v in ((s0, start), (s1, goal)):
        if size == 3:
            s.setXY(*v[:2])
            s.setYaw(v[2])
        else:
            s.setXYZ(*v[:3])
            r = s.rotation()
            r.x, r.y, r.z, r.w = v[3:]
    ss.setStartAndGoalStates(s0, s1)
    ss.solve(seconds)
    if not ss.haveExactSolutionPath():
        return None, mv
    ss.simplifySolution(0.5)
    path = og.PathGeometric(ss.getSolutionPath())
    states = [state_values(path.getState(i), size) for i in range(path.getStateCount())]
    return np.array(states), mv


@pytest.mark.parametrize("planner", ["RRTConnect", "RRT", "RRTstar", "BITstar", "KPIECE1", "LBKPIECE1"])
def test_planners_solve_a_thin_wall_scene_with_certified_paths(planner):
    scene = planar_scene(obstacles=[{"polygon": WALL}])
    path, mv = _solve(scene, planner, 0.6, (1.0, 3.0, 0.0), (9.0, 3.0, 0.0), 3)
    assert mv.counts[0] > 0  # OMPL called the Python validator
    assert path is not None, planner
    space = scene_state_space(scene)
    a, b = space.allocState(), space.allocState()
    for p, q in zip(path[:-1], path[1:]):
        for s, v in ((a, p), (b, q)):
            s.setXY(float(v[0]), float(v[1]))
            s.setYaw(float(v[2]))
        assert not planar_contacts(ompl_samples(space, a, b, n=4000), [WALL], circles=()).any()
    assert path[:, 1].max() > 7.0  # it went over the wall's top, not through it


def test_a_spatial_scene_is_solved_with_certified_paths():
    scene = spatial_scene()
    path, mv = _solve(scene, "RRTConnect", 20.0, (-2.0, -1.0, 0.2, 0, 0, 0, 1),
                      (1.0, 0.5, 0.0, 0, 0, 0.7071067811865476, 0.7071067811865476), 7)
    assert path is not None
    space = scene_state_space(scene)
    a, b = space.allocState(), space.allocState()
    for p, q in zip(path[:-1], path[1:]):
        for s, v in ((a, p), (b, q)):
            s.setXYZ(*(float(x) for x in v[:3]))
            r = s.rotation()
            r.x, r.y, r.z, r.w = (float(x) for x in v[3:])
        assert not spatial_contacts(ompl_samples(space, a, b, n=1500, size=7), scene).any()


@pytest.mark.parametrize("name", ["PRM", "PRMstar"])
def test_prm_is_refused(name):
    scene = planar_scene()
    ss = og.SimpleSetup(scene_state_space(scene))
    with pytest.raises(InvalidInputError, match="GIL"):
        certified_setup(ss, scene, planner=name)
    ss.setPlanner(getattr(og, name)(ss.getSpaceInformation()))
    with pytest.raises(InvalidInputError, match="deadlock"):
        certified_setup(ss, scene)


def test_setup_refuses_a_space_that_does_not_fit_the_scene():
    ss = og.SimpleSetup(scene_state_space(spatial_scene()))
    with pytest.raises(InvalidInputError, match="planar"):
        certified_setup(ss, planar_scene())
    rv = ob.RealVectorStateSpace(2)
    b = ob.RealVectorBounds(2)
    b.setLow(0.0)
    b.setHigh(1.0)
    rv.setBounds(b)
    with pytest.raises(InvalidInputError, match="SE2StateSpace"):
        certified_setup(og.SimpleSetup(rv), planar_scene())
    with pytest.raises(InvalidInputError, match="clearance"):
        certified_setup(og.SimpleSetup(scene_state_space(planar_scene())), planar_scene(), clearance=-1.0)


def test_exported_from_the_planning_package():
    from ratmotion.planning import CertifiedMotionValidator as exported
    from ratmotion.planning import certified_setup as setup

    assert exported is CertifiedMotionValidator and setup is certified_setup
    assert issubclass(exported, ob.MotionValidator)


def test_state_checker_against_shapely():
    p = Setup(planar_scene())
    rng = np.random.default_rng(2)
    P = np.column_stack([rng.uniform(0.3, 9.7, 400), rng.uniform(0.3, 9.7, 400),
                         rng.uniform(-math.pi, math.pi, 400)])
    want = planar_contacts(P)
    got = np.array([not p.checker.isValid(p.state(q)) for q in P])
    assert np.array_equal(got, want) and want.any() and not want.all()
    s = p.state(P[0])
    assert type(p.checker.isValid(s)) is bool
    base = Polygon(BODY)
    placed = affinity.translate(affinity.rotate(base, P[0][2], origin=(0, 0), use_radians=True), *P[0][:2])
    d = min(min(shapely.distance(Polygon(o), placed) for o in (WALL, BLOCK, L_SHAPE)),
            shapely.distance(Point(CIRCLE[0]), placed) - CIRCLE[1])
    assert p.checker.clearance(s) == pytest.approx(max(d, 0.0), abs=1e-12)


def test_spatial_free_test_works_in_bounded_blocks(monkeypatch):
    """``SpatialSegments.free`` bounds its work per call of the separating-axis bounds by
    ``PAIR_BLOCK`` pairs (a long segment near a 37k-triangle environment asked for 6 million
    pairs at once and 20 GB): with tiny blocks no call gets more pairs than a block, and the
    answers equal those of one block for everything; where it says free, python-fcl's distance
    of the meshes at that pose exceeds the need."""
    import trimesh

    from ratmotion.geometry import separation3d
    from ratmotion.geometry.solids import solid_from_mesh
    from common import fcl_bvh

    wall = trimesh.creation.icosphere(subdivisions=3, radius=2.0)  # 1280 triangles, a surface
    wall = trimesh.Trimesh(wall.vertices, wall.faces[:-40], process=False)
    torus = trimesh.creation.torus(0.35, 0.1, 12, 6)
    geom = cs.segment_geometry(solid_from_mesh(torus, solid=True),
                               [solid_from_mesh(wall, name="wall", solid=False)])
    rng = np.random.default_rng(5)
    n = 16
    P = np.column_stack([rng.normal(size=(n, 3)) * 0.6, [_random_quaternion(rng) for _ in range(n)]])
    need = rng.uniform(0.0, 1.2, n)  # (up to most of the sphere in reach)
    sizes = []
    real = separation3d.pair_lower_bounds

    def recording(field, hulls, pair_hull, *args, **kwargs):
        sizes.append(len(pair_hull))
        return real(field, hulls, pair_hull, *args, **kwargs)

    monkeypatch.setattr(separation3d, "pair_lower_bounds", recording)
    monkeypatch.setattr(cs, "PAIR_BLOCK", 1 << 40)
    monkeypatch.setattr(cs, "CANDIDATE_BLOCK", 1 << 40)
    whole = geom.free(P, need)
    assert max(sizes) > 500  # (the test asks for many pairs at once)
    sizes.clear()
    monkeypatch.setattr(cs, "PAIR_BLOCK", 97)
    monkeypatch.setattr(cs, "CANDIDATE_BLOCK", 3000)
    blocked = geom.free(P, need)
    assert max(sizes) <= 97
    assert np.array_equal(whole, blocked)
    assert 3 <= whole.sum() <= n - 3, whole.sum()
    body = fcl.CollisionObject(fcl_bvh(torus), fcl.Transform())
    env = fcl.CollisionObject(fcl_bvh(wall), fcl.Transform())
    for p, d, f in zip(P, need, blocked):
        if f:
            q = p[3:] / np.linalg.norm(p[3:])
            body.setTransform(fcl.Transform(np.array([q[3], q[0], q[1], q[2]]), p[:3]))
            assert fcl.distance(body, env, fcl.DistanceRequest(), fcl.DistanceResult()) > d

