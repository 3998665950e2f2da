"""Tests of ratmotion.geometry.solids (shapes, conservative covers), fcl_objects and exact_scene
(the fcl adapter, exact pose tests) and convex_parts (part hierarchies, the obstacle field).

Oracles: closed-form shapes (points sampled inside primitives), scipy rotations, manifold3d
booleans, and hand distances; never the adapter's own earlier output.
"""

from __future__ import annotations

import numpy as np
import pytest
import trimesh
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial import ConvexHull
from scipy.spatial.transform import Rotation

from ratmotion.geometry.convex_parts import ObstacleField
from ratmotion.geometry.exact_scene import ExactScene
from ratmotion.geometry.separation3d import pair_lower_bounds
from ratmotion.geometry.solids import (
    load_mesh,
    pose_matrix,
    solid_from_mesh,
    solid_from_params,
    solid_from_primitive,
)
from ratmotion.errors import InvalidInputError, RatmotionError


def _random_pose(rng):
    return np.r_[rng.uniform(-1, 1, 3), Rotation.random(random_state=rng).as_quat()]


def _sample_primitive(kind, params, rng, n=400):
    """Points sampled in the TRUE primitive (closed form), in its own frame."""
    if kind == "box":
        return rng.uniform(-0.5, 0.5, (n, 3)) * params["extents"]
    r = params["radius"]
    d = rng.normal(size=(n, 3))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    ball = d * r * rng.uniform(0, 1, (n, 1)) ** (1 / 3)
    surf = d * r
    if kind == "sphere":
        return np.vstack([ball, surf])
    h = params["height"]
    if kind == "capsule":
        z = rng.uniform(-h / 2, h / 2, (2 * n, 1))
        return np.vstack([ball, surf]) + np.c_[np.zeros((2 * n, 2)), z]
    # cylinder: disk x height, plus the rim
    a = rng.uniform(0, 2 * np.pi, n)
    rho = r * np.sqrt(rng.uniform(0, 1, n))
    z = rng.uniform(-h / 2, h / 2, n)
    rim = np.c_[r * np.cos(a), r * np.sin(a), np.sign(z) * h / 2]
    return np.vstack([np.c_[rho * np.cos(a), rho * np.sin(a), z], rim])


def _in_rounded_hull(core, rounding, pts, tol=1e-9):
    """Whether every point lies in hull(core) + ball(rounding) (support-function test on the
    hull facets for rounding 0, distance to the core segment/point otherwise)."""
    if rounding == 0:
        h = ConvexHull(core)
        return np.all(pts @ h.equations[:, :3].T + h.equations[:, 3] <= tol)
    if len(core) == 1:
        return np.all(np.linalg.norm(pts - core[0], axis=1) <= rounding + tol)
    a, b = core
    u = np.clip((pts - a) @ (b - a) / ((b - a) @ (b - a)), 0, 1)
    return np.all(np.linalg.norm(pts - (a + u[:, None] * (b - a)), axis=1) <= rounding + tol)


def test_pose_matrix_matches_scipy_and_is_weight_first():
    rng = np.random.default_rng(3)
    for _ in range(5):
        p = _random_pose(rng)
        m = pose_matrix(p)
        assert m[0, 0] == 1 and np.all(m[0, 1:] == 0)
        x = rng.normal(size=3)
        expect = Rotation.from_quat(p[3:]).apply(x) + p[:3]
        assert np.allclose(m @ np.r_[1, x], np.r_[1, expect])


@pytest.mark.parametrize("q", [[0, 0, 0, 0], [0, 0, 0, 2], [np.nan, 0, 0, 1]])
def test_pose_matrix_rejects_bad_quaternions(q):
    with pytest.raises(InvalidInputError, match="pose"):
        pose_matrix([0, 0, 0, *q])


@settings(max_examples=20, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), kind=st.sampled_from(["box", "sphere", "cylinder", "capsule"]))
def test_primitive_cover_contains_true_shape_and_mesh_is_inscribed(seed, kind):
    rng = np.random.default_rng(seed)
    kw = {"extents": rng.uniform(0.1, 2, 3)} if kind == "box" else {
        "radius": rng.uniform(0.1, 1), "height": rng.uniform(0.1, 2)}
    pose = _random_pose(rng)
    s = solid_from_primitive(kind, pose=pose, **kw)
    params = {"extents": kw.get("extents"), **kw}
    pts = _sample_primitive(kind, params, rng)
    world = pts @ pose_matrix(pose)[1:, 1:].T + pose[:3]
    assert _in_rounded_hull(s.core, s.rounding, world)
    # the display mesh is inscribed: its vertices lie in the true shape
    local = (np.asarray(s.mesh.vertices) - pose[:3]) @ pose_matrix(pose)[1:, 1:]
    if kind == "box":
        assert np.all(np.abs(local) <= params["extents"] / 2 + 1e-9)
    elif kind == "sphere":
        assert np.all(np.linalg.norm(local, axis=1) <= kw["radius"] + 1e-9)
    elif kind == "cylinder":
        assert np.all(np.hypot(local[:, 0], local[:, 1]) <= kw["radius"] + 1e-9)
        assert np.all(np.abs(local[:, 2]) <= kw["height"] / 2 + 1e-9)
    else:
        z = np.clip(local[:, 2], -kw["height"] / 2, kw["height"] / 2)
        assert np.all(np.linalg.norm(local - np.c_[0 * z, 0 * z, z], axis=1) <= kw["radius"] + 1e-9)
    assert s.mesh.is_watertight and s.convex
    # the AABB contains every sampled point
    assert np.all((world >= s.aabb[0] - 1e-12) & (world <= s.aabb[1] + 1e-12))


def test_capsule_height_is_cap_centre_distance_in_fcl_and_trimesh():
    s = solid_from_primitive("capsule", radius=0.3, height=1.0)
    assert np.allclose(s.mesh.bounds[:, 2], [-0.8, 0.8])
    probe = solid_from_primitive("sphere", radius=0.1, pose=[0, 0, 0.8 + 0.5 + 0.1, 0, 0, 0, 1])
    sc = ExactScene(probe, [s])
    # the probe as the body at the identity: distance 0.5 to the capsule's tip
    assert sc.distance_one(0, np.eye(4)) == pytest.approx(0.5, abs=1e-5)


def test_load_mesh_errors(tmp_path):
    with pytest.raises(InvalidInputError, match="does not exist"):
        load_mesh(tmp_path / "nope.stl", "body.mesh")
    bad = tmp_path / "bad.stl"
    bad.write_bytes(b"solid x\n this is not an stl\n")
    with pytest.raises(RatmotionError, match="bad.stl"):
        load_mesh(bad, "body.mesh")


def test_mesh_round_trip_and_convexity(tmp_path):
    ico = trimesh.creation.icosphere(subdivisions=1, radius=0.5)
    p = tmp_path / "ico.stl"
    ico.export(p)
    s = solid_from_params("mesh", mesh_path=p)
    assert s.convex and s.watertight
    assert s.mesh.volume == pytest.approx(ico.volume, rel=1e-6)
    tor = solid_from_mesh(trimesh.creation.torus(1.0, 0.3, 12, 8))
    assert tor.watertight and not tor.convex


def test_open_obstacle_is_a_surface_and_cannot_be_a_solid():
    soup = trimesh.creation.box(extents=[1, 1, 1])
    soup = trimesh.Trimesh(soup.vertices, soup.faces[:-2], process=False)  # open box
    with pytest.warns(UserWarning, match=r"^obstacles\[0\]\.mesh: the mesh is not closed"):
        s = solid_from_mesh(soup, name="obstacles[0]")
    assert not s.watertight and not s.is_solid
    with pytest.raises(InvalidInputError, match=r"^obstacles\[0\]\.mesh: solid = true, but the mesh is not closed"):
        solid_from_mesh(soup, name="obstacles[0]", solid=True)
    field = ObstacleField([s])  # a surface: its triangles, no containment
    assert field.n_parts == len(soup.faces) and not field.containment
    scene = ExactScene(solid_from_primitive("sphere", radius=0.1), [s])
    assert scene.hits(np.eye(4)) == []  # inside the open box, no triangle met
    m = np.eye(4)
    m[1:, 0] = [-0.45, 0, 0]  # crossing the wall x = -0.5
    assert scene.hits(m) == [0]
    m[1:, 0] = [0.45, 0, 0]  # where the wall x = 0.5 is missing
    assert scene.hits(m) == []


def _point_distance(kind, params, p):
    """Closed-form distance from a point (own frame) to a TRUE primitive (0 inside)."""
    if kind == "sphere":
        return max(np.linalg.norm(p) - params["radius"], 0.0)
    if kind == "capsule":
        z = np.clip(p[2], -params["height"] / 2, params["height"] / 2)
        return max(np.linalg.norm(p - [0, 0, z]) - params["radius"], 0.0)
    if kind == "box":
        q = np.maximum(np.abs(p) - params["extents"] / 2, 0.0)
        return float(np.linalg.norm(q))
    dr = max(np.hypot(p[0], p[1]) - params["radius"], 0.0)
    dz = max(abs(p[2]) - params["height"] / 2, 0.0)
    return float(np.hypot(dr, dz))


@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 2**32 - 1))
def test_pair_lower_bounds_are_certified_and_tight(seed):
    """Separating-axis bounds (directions from GJK) never exceed the closed-form distance of
    a probe point to each primitive (in any pose, axis-aligned ones included), settle any
    reach 1e-4 (relative) below the distance, and a probe within 0.9 reach of the surface is never certified
    beyond the reach (GJK's point, an upper bound, says it is near)."""
    rng = np.random.default_rng(seed)
    pose = np.r_[rng.uniform(-3, 3, 3), Rotation.random(random_state=rng).as_quat()]
    if rng.uniform() < 0.3:  # axis-aligned poses: symmetric cases
        pose[3:] = [0, 0, 0, 1]
    kinds = ["box", "sphere", "cylinder", "capsule"]
    obstacles, params = [], []
    for kind in kinds:
        kw = {"extents": rng.uniform(0.1, 2, 3)} if kind == "box" else {
            "radius": rng.uniform(0.1, 1), "height": rng.uniform(0.1, 2)}
        obstacles.append(solid_from_primitive(kind, pose=pose, **kw))
        params.append(kw)
    obstacles.append(solid_from_mesh(trimesh.creation.box(extents=params[0]["extents"]), pose=pose))
    kinds.append("box")
    params.append(params[0])
    field = ObstacleField(obstacles)
    m = pose_matrix(pose)
    for j, (kind, kw) in enumerate(zip(kinds, params)):
        parts = np.flatnonzero(field.part_obstacle == j)
        for _ in range(4):
            local = rng.normal(size=3) * rng.uniform(0.5, 3)
            true = _point_distance(kind, kw, local)
            w = m[1:, 1:] @ local + m[1:, 0]
            probe = (w + 1e-9 * np.eye(4, 3))[None]
            ph = np.zeros(len(parts), dtype=np.int64)
            if true > 1e-6:  # any reach a little below the distance is certified
                below = np.full(len(parts), true - max(1e-5, 1e-4 * true))
                lb, ub = pair_lower_bounds(field, probe, ph, parts, below)
                assert lb.max() <= true + 1e-9, (kind, lb, true)
                assert lb.max() > below[0], (kind, lb, true)
            reach = np.full(len(parts), 0.05)
            lb, ub = pair_lower_bounds(field, probe, ph, parts, reach)
            if true <= 0.9 * 0.05:
                assert np.all(lb <= reach) and np.any(ub <= reach + 1e-9), (kind, lb, ub, true)


def test_mesh_obstacle_parts_are_its_triangles():
    tor = solid_from_mesh(trimesh.creation.torus(1.0, 0.3, 10, 6))
    field = ObstacleField([tor])
    assert field.n_parts == len(tor.mesh.faces) and 0 in field.containment
    inside = field.inside(0, np.array([[1.0, 0, 0], [0, 0, 0]]))
    assert inside.tolist() == [True, False]


def test_exact_scene_containment_both_ways():
    torus = solid_from_mesh(trimesh.creation.torus(2.0, 0.8, 16, 10))
    small = solid_from_primitive("box", extents=[0.2, 0.2, 0.2])
    scene = ExactScene(small, [torus])
    m = np.eye(4)
    m[1:, 0] = [2.0, 0, 0]  # inside the tube: no surface contact, still a collision
    assert scene.hits(m) == [0]
    m[1:, 0] = [0.0, 0, 0]  # in the hole
    assert scene.hits(m) == []
    # a small obstacle inside a non-convex body
    ring = solid_from_mesh(trimesh.creation.torus(2.0, 0.8, 16, 10))
    scene = ExactScene(ring, [solid_from_primitive("sphere", radius=0.1, pose=[2, 0, 0, 0, 0, 0, 1])])
    assert scene.hits(np.eye(4)) == [0]
    m = np.eye(4)
    m[1:, 0] = [0, 0, 5.0]
    assert scene.hits(m) == []


@pytest.mark.parametrize("seed", range(3))
def test_min_distance_is_the_nearest_obstacle_and_closed_form_for_spheres(seed):
    """min_distance visits obstacles by a box lower bound and stops early: it must equal the
    smallest distance over every obstacle (each measured alone), and for a sphere body among
    sphere obstacles the closed form |c_i - c| - r_i - r (fcl's GJK to 1e-6)."""
    rng = np.random.default_rng(seed)
    centres = rng.uniform(-6, 6, (12, 3))
    radii = rng.uniform(0.1, 0.8, 12)
    obstacles = [solid_from_primitive("sphere", radius=float(r), pose=[*c, 0, 0, 0, 1])
                 for c, r in zip(centres, radii)]
    body_r = 0.3
    body = solid_from_primitive("sphere", radius=body_r)
    box = solid_from_primitive("box", extents=[0.4, 0.9, 0.2])
    for placed in (body, box):
        scene = ExactScene(placed, obstacles)
        for _ in range(20):
            m = pose_matrix(_random_pose(rng) * np.r_[6, 6, 6, 1, 1, 1, 1])
            got = scene.min_distance(m)
            each = [scene.distance_one(i, m) for i in range(len(obstacles))]
            want = 0.0 if scene.hits(m) else min(each)
            assert got == pytest.approx(want, abs=1e-9)
            if placed is body:
                closed = np.linalg.norm(centres - m[1:, 0], axis=1) - radii - body_r
                assert got == pytest.approx(max(0.0, closed.min()), abs=1e-6)
    assert ExactScene(body, []).min_distance(np.eye(4)) == np.inf


def test_empty_mesh_is_refused_naming_the_argument():
    # a torus at 1e-4 makes trimesh merge every vertex: refused up front, not an IndexError later
    tiny = trimesh.creation.torus(1e-4, 2e-5, 12, 6)
    empty = trimesh.Trimesh(np.zeros((0, 3)), np.zeros((0, 3), dtype=np.int64))
    for mesh in (empty,) + ((tiny,) if len(tiny.faces) == 0 else ()):
        with pytest.raises(InvalidInputError, match="body: mesh holds no triangles"):
            solid_from_mesh(mesh, name="body")
