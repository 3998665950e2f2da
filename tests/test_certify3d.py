"""Tests of ratmotion.geometry.certify3d, the certified spatial collision check.

Oracles (independent of python-fcl and of the check's own code):
- closed-form contact times (translation through a plate, a rod turning onto a sphere);
- dense sampling of the motion (``motion.matrices``) with manifold3d booleans of the
  *inscribed* meshes: an intersection there is a true collision, and booleans are solid, so a
  body inside a hollow or large obstacle counts;
- witnesses re-verified with *circumscribed* meshes (intersection or a zero gap).
"""

from __future__ import annotations

import manifold3d
import common
import numpy as np
import pytest
import trimesh
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from ratmotion.geometry.certify3d import certify_spatial
from ratmotion.geometry.solids import solid_from_mesh, solid_from_primitive
from ratmotion.errors import InvalidInputError
from ratmotion.motions.spatial import interpolate_spatial

# ---------------------------------------------------------------------------------------------
# helpers: motions from scratch, meshes, oracles


translation, _h, rotation_bezier = common.translation, common.quaternion_h, common.rotation_bezier


def bezier_matrices(breaks, ctrl, t):
    """Independent Bernstein evaluation of (breaks, control) at times t -> normalized (T,4,4)."""
    from math import comb

    t = np.atleast_1d(t)
    k = ctrl.shape[1] - 1
    i = np.clip(np.searchsorted(breaks, t, side="right") - 1, 0, len(breaks) - 2)
    u = (t - breaks[i]) / (breaks[i + 1] - breaks[i])
    B = np.array([[comb(k, j) * x**j * (1 - x) ** (k - j) for j in range(k + 1)] for x in u])
    M = np.einsum("tj,tjab->tab", B, ctrl[i])
    return M / M[:, :1, :1]


def to_manifold(mesh: trimesh.Trimesh) -> manifold3d.Manifold:
    return manifold3d.Manifold(manifold3d.Mesh64(
        vert_properties=np.ascontiguousarray(mesh.vertices, dtype=float),
        tri_verts=np.ascontiguousarray(mesh.faces, dtype=np.uint64)))


def circumscribed(kind, params, pose_m, mesh):
    """A mesh containing the TRUE shape (for witness re-verification)."""
    if kind == "box" or kind == "mesh":
        return mesh
    t = np.eye(4)
    t[:3, :3] = pose_m[1:, 1:]
    t[:3, 3] = pose_m[1:, 0]
    if kind == "sphere":
        ico = trimesh.creation.icosphere(subdivisions=2, radius=1.0)
        inr = np.min(np.einsum("ij,ij->i", ico.face_normals, ico.triangles[:, 0]))
        m = trimesh.Trimesh(ico.vertices * params["radius"] / inr * (1 + 1e-9), ico.faces)
    elif kind == "cylinder":
        r = params["radius"] / np.cos(np.pi / 32) * (1 + 1e-9)
        m = trimesh.creation.cylinder(radius=r, height=params["height"] * (1 + 1e-9), sections=32)
    else:
        ico = trimesh.creation.icosphere(subdivisions=2, radius=1.0)
        inr = np.min(np.einsum("ij,ij->i", ico.face_normals, ico.triangles[:, 0]))
        v = ico.vertices * params["radius"] / inr * (1 + 1e-9)
        h = params["height"] / 2
        m = trimesh.convex.convex_hull(np.vstack([v + [0, 0, h], v - [0, 0, h]]))
    m.apply_transform(t)
    return m


def _placed(mesh, M):
    v = np.asarray(mesh.vertices) @ M[1:, 1:].T + M[1:, 0]
    return trimesh.Trimesh(v, mesh.faces, process=False)


def oracle_hits(body_mesh, obstacle_meshes, Ms, vol_tol=1e-12):
    """(T, N) bool: manifold3d intersection volume > vol_tol of the body at each placement."""
    obs = [to_manifold(m) for m in obstacle_meshes]
    boxes = np.array([m.bounds for m in obstacle_meshes])
    out = np.zeros((len(Ms), len(obs)), dtype=bool)
    for i, M in enumerate(Ms):
        pm = _placed(body_mesh, M)
        lo, hi = pm.bounds
        near = np.flatnonzero(np.all((lo <= boxes[:, 1]) & (hi >= boxes[:, 0]), axis=1))
        if len(near) == 0:
            continue
        b = to_manifold(pm)
        for j in near:
            out[i, j] = (b ^ obs[j]).volume() > vol_tol
    return out


def oracle_gap(body_mesh, obstacle_meshes, Ms, search=10.0):
    """Smallest manifold3d gap between the body and any obstacle over the placements (0 if
    they intersect)."""
    obs = [to_manifold(m) for m in obstacle_meshes]
    best = np.inf
    for M in Ms:
        b = to_manifold(_placed(body_mesh, M))
        for o in obs:
            if (b ^ o).volume() > 0:
                return 0.0
            best = min(best, b.min_gap(o, search))
    return best


def witness_ok(body, obstacle, M, tol=1e-6):
    """Independent re-verification: circumscribed meshes intersect or touch at M."""
    bm = circumscribed(body.kind, body.params, body.pose, body.mesh)
    om = circumscribed(obstacle.kind, obstacle.params, obstacle.pose, obstacle.mesh)
    b = to_manifold(_placed(bm, M))
    o = to_manifold(om)
    return (b ^ o).volume() > 0 or b.min_gap(o, 1.0) <= tol


def l_shape(size):
    a = manifold3d.Manifold.cube([2 * size, 0.6 * size, 0.6 * size])
    b = manifold3d.Manifold.cube([0.6 * size, 2 * size, 0.6 * size])
    m = (a + b).translate([-size, -size, -0.3 * size]).to_mesh()
    return trimesh.Trimesh(np.asarray(m.vert_properties)[:, :3], np.asarray(m.tri_verts))


def hollow_box(outer, wall):
    o = trimesh.creation.box(extents=[outer] * 3)
    i = trimesh.creation.box(extents=[outer - 2 * wall] * 3)
    i.invert()
    return trimesh.util.concatenate([o, i])


# ---------------------------------------------------------------------------------------------
# hand anchors


def test_translation_through_thin_plate_closed_form_and_sampling_misses():
    """A 5 mm cube crossing a 1 mm plate at 20 units per second: 1000 evenly spaced poses all
    miss the plate (closed form), the certified check finds the contact."""
    body = solid_from_primitive("box", extents=[0.005, 0.005, 0.005])
    plate_x = 0.0137  # chosen between samples
    plate = solid_from_primitive("box", extents=[0.001, 1, 1], pose=[plate_x, 0, 0, 0, 0, 0, 1])
    motion = translation([-10, 0, 0], [10, 0, 0])
    ts = np.linspace(0, 1, 1000)
    xs = -10 + 20 * ts
    assert not np.any(np.abs(xs - plate_x) <= 0.003)  # sampling misses: half sizes 0.0025+0.0005
    c = certify_spatial(motion, body, [plate], tolerance=1e-4)
    t_star = (plate_x - 0.003 + 10) / 20
    assert c.verdict == "collision" and c.obstacle == 0
    assert c.t_free <= t_star <= c.t_hit and c.t_hit - c.t_free <= 1e-4
    assert c.t_hit - t_star <= 0.006 / 20  # the witness lies in the true contact interval
    assert c.stats.hull_tests > 0 and c.stats.max_depth > 0


def test_turning_rod_hits_sphere_at_closed_form_time():
    """Rod 2 x 0.1 x 0.1 turning 90 degrees about z by the linear quaternion curve; a sphere
    r = 0.1 at 0.8 (cos 60, sin 60, 0) is first touched when the angle is
    60 deg - asin(0.15 / 0.8); tan(theta / 2) = t s / (1 - t + t c)."""
    s = c = np.sqrt(0.5)
    motion = rotation_bezier([0, 0, 0, 1], [0, 0, s, c])
    rod = solid_from_primitive("box", extents=[2, 0.1, 0.1])
    ball = solid_from_primitive("sphere", radius=0.1,
                                pose=[0.8 * np.cos(np.pi / 3), 0.8 * np.sin(np.pi / 3), 0, 0, 0, 0, 1])
    theta = np.pi / 3 - np.arcsin(0.15 / 0.8)
    th = np.tan(theta / 2)
    t_star = th / (s + th * (1 - c))
    cert = certify_spatial(motion, rod, [ball], tolerance=1e-4)
    assert cert.verdict == "collision"
    assert cert.t_free <= t_star + 1e-9 and cert.t_hit >= t_star - 1e-9
    assert cert.t_hit - cert.t_free <= 1e-4
    # the independent evaluation confirms the angle at t_hit
    M = bezier_matrices(*motion, np.array([cert.t_hit]))[0]
    ang = np.arctan2(M[2, 1], M[1, 1])
    assert ang >= theta - 1e-6
    assert witness_ok(rod, ball, M)


def test_body_inside_hollow_obstacle_free_then_hits_wall():
    shell = solid_from_mesh(hollow_box(4.0, 0.5))  # cavity [-1.5, 1.5]^3
    body = solid_from_primitive("capsule", radius=0.1, height=0.4)
    free = certify_spatial(translation([-1, -1, 0], [1, 1, 0.5]), body, [shell])
    assert free.verdict == "free" and free.t_free == 1.0
    # certified clearance: the capsule's reach is 0.3 in z, 0.1 in x, y -> gap >= 0.4 to walls
    assert 0 < free.min_distance <= 0.4 + 1e-9
    hit = certify_spatial(translation([-1, 0, 0], [2, 0, 0]), body, [shell], tolerance=1e-4)
    t_star = (1.4 + 1) / 3  # x + 0.1 = 1.5
    assert hit.verdict == "collision" and hit.t_free <= t_star <= hit.t_hit
    assert hit.t_hit - hit.t_free <= 1e-4


def test_body_fully_inside_large_nonconvex_obstacle():
    torus = solid_from_mesh(trimesh.creation.torus(2.0, 0.9, 20, 12))
    body = solid_from_primitive("sphere", radius=0.2)
    # entirely inside the tube for the whole motion: no surface contact at all
    c = certify_spatial(translation([2.0, 0, 0], [0, 2.0, 0.1]), body, [torus])
    assert c.verdict == "collision" and c.t_free is None and c.t_hit == 0.0
    # enters the tube from the hole: contact when the sphere reaches the inner surface
    c = certify_spatial(translation([0, 0, 0], [2.0, 0, 0]), body, [torus], tolerance=1e-4)
    t_star = (2.0 - 0.9 - 0.2) / 2.0
    assert c.verdict == "collision"
    # the mesh's innermost vertex on the x axis lies on the true torus, so contact comes no
    # later than t_star; the chords next to it are a little closer (by the sagitta 1.1 (1 - cos 9
    # deg) = 0.0135): no earlier than (1.1 cos 9 deg - 0.2) / cos 9 deg / 2
    assert c.t_free <= c.t_hit <= t_star + 1e-4
    assert c.t_hit >= (1.1 * np.cos(np.pi / 20) - 0.2) / np.cos(np.pi / 20) / 2 - 1e-4
    M = bezier_matrices(*translation([0, 0, 0], [2.0, 0, 0]), np.array([c.t_hit]))[0]
    assert witness_ok(body, torus, M)


def test_nonconvex_ring_around_rod():
    """A torus ring sliding along a thin rod through its hole: its hull always contains the
    rod, only the surface hierarchy certifies it free; moved sideways it hits the rod."""
    ring = solid_from_mesh(trimesh.creation.torus(0.5, 0.15, 16, 8))
    rod = solid_from_primitive("cylinder", radius=0.05, height=6.0)
    c = certify_spatial(translation([0, 0, -1], [0, 0, 1]), ring, [rod])
    assert c.verdict == "free"
    assert 0 < c.min_distance <= 0.5 - 0.15 - 0.05 + 1e-9
    c = certify_spatial(translation([0, 0, 0], [1, 0, 0]), ring, [rod], tolerance=1e-3)
    assert c.verdict == "collision"
    # contact when the inner rim (radius 0.35, polygon inscribed) reaches the rod's surface
    assert c.t_hit >= (0.35 * np.cos(np.pi / 16) - 0.05) - 1e-9 - 0.0
    M = bezier_matrices(*translation([0, 0, 0], [1, 0, 0]), np.array([c.t_hit]))[0]
    assert witness_ok(ring, rod, M)


def test_obstacle_inside_nonconvex_body_at_start():
    ring = solid_from_mesh(trimesh.creation.torus(0.5, 0.15, 16, 8))
    dot = solid_from_primitive("sphere", radius=0.02, pose=[0.5, 0, 0, 0, 0, 0, 1])
    c = certify_spatial(translation([0, 0, 0], [0, 0, 0.01]), ring, [dot])
    assert c.verdict == "collision" and c.t_hit == 0.0 and c.t_free is None


def test_clearance():
    body = solid_from_primitive("sphere", radius=0.2)
    wall = solid_from_primitive("box", extents=[0.1, 4, 4], pose=[1.0, 0, 0, 0, 0, 0, 1])
    motion = translation([-1, 0, 0], [0.5, 0, 0])  # closest gap 1 - 0.05 - 0.5 - 0.2 = 0.25
    free = certify_spatial(motion, body, [wall], clearance=0.2)
    assert free.verdict == "free" and 0.2 <= free.min_distance <= 0.25 + 1e-9
    close = certify_spatial(motion, body, [wall], clearance=0.3, tolerance=1e-4)
    assert close.verdict == "collision"
    # closer than 0.3 from x + 0.2 + 0.3 = 0.95 on: t = (0.45 + 1) / 1.5
    t_star = 1.45 / 1.5
    assert close.t_free <= t_star + 1e-9 and close.t_hit >= t_star - 1e-4


def test_spatial_motion_object_and_tuple_agree():
    rng = np.random.default_rng(5)
    poses = np.c_[rng.uniform(-1, 1, (4, 3)), Rotation.random(4, random_state=rng).as_quat()]
    motion = interpolate_spatial(poses).motion
    body = solid_from_primitive("box", extents=[0.3, 0.2, 0.1])
    obs = [solid_from_primitive("sphere", radius=0.3, pose=[*poses[1, :3] + 0.2, 0, 0, 0, 1])]
    a = certify_spatial(motion, body, obs)
    b = certify_spatial(motion.with_positive_weights().bezier_segments(), body, obs)
    assert (a.verdict, a.t_hit, a.t_free) == (b.verdict, b.t_hit, b.t_free)


def test_bad_options_raise():
    body = solid_from_primitive("sphere", radius=0.1)
    m = translation([0, 0, 0], [1, 0, 0])
    with pytest.raises(InvalidInputError, match="tolerance"):
        certify_spatial(m, body, [], tolerance=1.5)
    with pytest.raises(InvalidInputError, match="clearance"):
        certify_spatial(m, body, [], clearance=-1)
    br, E = m
    E = E.copy()
    E[0, 0, 0, 0] = -1
    with pytest.raises(InvalidInputError, match="weights"):
        certify_spatial((br, E), body, [])
    free = certify_spatial(m, body, [])
    assert free.verdict == "free" and free.min_distance == np.inf


# ---------------------------------------------------------------------------------------------
# random scenes against the dense-sampling oracle


def _random_body(rng):
    kind = rng.choice(["box", "sphere", "capsule", "cylinder", "L", "ring"])
    s = rng.uniform(0.1, 0.35)
    if kind == "box":
        return solid_from_primitive("box", extents=rng.uniform(0.3, 1, 3) * 2 * s)
    if kind == "sphere":
        return solid_from_primitive("sphere", radius=s)
    if kind in ("capsule", "cylinder"):
        return solid_from_primitive(kind, radius=0.5 * s, height=1.5 * s)
    if kind == "L":
        return solid_from_mesh(l_shape(s))
    return solid_from_mesh(trimesh.creation.torus(s, 0.3 * s, 10, 6))


def _random_pose_near(rng, centre, spread):
    return np.r_[centre + rng.uniform(-spread, spread, 3), Rotation.random(random_state=rng).as_quat()]


def _random_scene(rng):
    kind = rng.choice(["clutter", "cavity", "inside"])
    body = _random_body(rng)
    obstacles = []
    if kind == "clutter":
        poses = np.c_[rng.uniform(-1.5, 1.5, (3, 3)), Rotation.random(3, random_state=rng).as_quat()]
        motion = interpolate_spatial(poses).motion
        path = motion.matrices(np.linspace(0, 1, 7))[:, 1:, 0]
        for _ in range(4):
            c = path[rng.integers(len(path))]
            pose = _random_pose_near(rng, c, 0.6)
            ok = rng.choice(["box", "plate", "sphere", "capsule", "cylinder", "torus"])
            if ok == "box":
                obstacles.append(solid_from_primitive("box", extents=rng.uniform(0.1, 0.6, 3), pose=pose))
            elif ok == "plate":
                obstacles.append(solid_from_primitive("box", extents=[rng.uniform(0.002, 0.01), 1.5, 1.5],
                                                      pose=pose))
            elif ok == "sphere":
                obstacles.append(solid_from_primitive("sphere", radius=rng.uniform(0.05, 0.4), pose=pose))
            elif ok in ("capsule", "cylinder"):
                obstacles.append(solid_from_primitive(ok, radius=rng.uniform(0.03, 0.2),
                                                      height=rng.uniform(0.2, 1.0), pose=pose))
            else:
                obstacles.append(solid_from_mesh(trimesh.creation.torus(0.5, 0.12, 12, 6), pose=pose))
    elif kind == "cavity":
        poses = np.c_[rng.uniform(-1.9, 1.9, (3, 3)), Rotation.random(3, random_state=rng).as_quat()]
        motion = interpolate_spatial(poses).motion
        obstacles.append(solid_from_mesh(hollow_box(5.0, 0.3)))  # cavity [-2.2, 2.2]^3
        obstacles.append(solid_from_primitive("box", extents=[0.004, 2, 2],
                                              pose=_random_pose_near(rng, np.zeros(3), 1.0)))
    else:
        # positions near the torus' core circle (radius 2): inside the tube or crossing it
        a = rng.uniform(0, 2 * np.pi, 3)
        rad = 2.0 + rng.uniform(-1.2, 1.2, 3)
        pos = np.c_[rad * np.cos(a), rad * np.sin(a), rng.uniform(-0.8, 0.8, 3)]
        poses = np.c_[pos, Rotation.random(3, random_state=rng).as_quat()]
        motion = interpolate_spatial(poses).motion
        obstacles.append(solid_from_mesh(trimesh.creation.torus(2.0, 0.9, 16, 8)))
    return kind, motion, body, obstacles


@settings(max_examples=20, deadline=None)
@given(seed=st.integers(0, 2**32 - 1))
def test_never_false_free_against_dense_oracle(seed):
    rng = np.random.default_rng(seed)
    kind, motion, body, obstacles = _random_scene(rng)
    tol = 1e-3
    cert = certify_spatial(motion, body, obstacles, tolerance=tol)
    ts = np.linspace(0, 1, 241)
    Ms = motion.matrices(ts)
    hits = oracle_hits(body.mesh, [o.mesh for o in obstacles], Ms)
    any_hit = hits.any(axis=1)
    if any_hit.any():
        s = ts[np.argmax(any_hit)]
        assert cert.verdict != "free", (kind, s)
        if cert.verdict == "collision":
            assert cert.t_free is None or cert.t_free <= s + 1e-12
    if cert.verdict == "collision":
        assert cert.t_hit is not None and 0 <= cert.obstacle < len(obstacles)
        M = motion.matrices(np.array([cert.t_hit]))[0]
        assert witness_ok(body, obstacles[cert.obstacle], M), (kind, cert)
        if cert.t_free is None:
            assert cert.t_hit - 0.0 <= tol + 1e-12
        else:
            assert 0 < cert.t_free <= cert.t_hit and cert.t_hit - cert.t_free <= tol + 1e-12
    elif cert.verdict == "free":
        assert cert.t_free == 1.0 and cert.t_hit is None and cert.obstacle is None
        assert cert.min_distance >= 0
        # certified lower bound <= the gap of the inscribed meshes at a few samples
        few = motion.matrices(np.linspace(0, 1, 9))
        assert cert.min_distance <= oracle_gap(body.mesh, [o.mesh for o in obstacles], few) + 1e-9


# ---------------------------------------------------------------------------------------------
# bundled scenes and the scene adapter


def _scene_files():
    from pathlib import Path

    return sorted((Path(__file__).resolve().parent.parent / "scenes").glob("spatial_*.toml"))


@pytest.mark.parametrize("path", _scene_files(), ids=lambda p: p.stem)
def test_bundled_spatial_scenes_meet_expectations(path):
    from ratmotion.planning.scene.convert import scene_solids
    from ratmotion.planning.tasks.results import check_scene
    from ratmotion.planning.scene.loader import load_scene

    scene = load_scene(path)
    check = check_scene(scene, tolerance=scene.check.tolerance)
    cert, motion, interp = check.certificate, check.motion, check.interpolation
    assert cert.verdict == scene.check.expect
    assert interp is not None and interp["scheme"] == "classical"
    if cert.verdict == "collision":
        body, obstacles = scene_solids(scene)
        M = motion.matrices(np.array([cert.t_hit]))[0]
        assert witness_ok(body, obstacles[cert.obstacle], M)


def test_scene_adapter_takes_an_open_obstacle_mesh_as_a_surface(tmp_path):
    from ratmotion.errors import SceneWarning
    from ratmotion.planning.tasks.results import check_scene
    from ratmotion.planning.scene.loader import load_scene

    box = trimesh.creation.box(extents=[1, 1, 1])
    trimesh.Trimesh(box.vertices, box.faces[:-2], process=False).export(tmp_path / "open.stl")
    head = ('format = "ratmotion-scene/1"\nspace = "spatial"\n[body]\nsphere = 0.1\n'
            '[[obstacles]]\nmesh = "open.stl"\n')
    motion = '[motion]\nposes = [[-2, 0, 0, 0, 0, 0, 1], [2, 0, 0, 0, 0, 0, 1]]\n'
    (tmp_path / "s.toml").write_text(head + motion)
    scene = load_scene(tmp_path / "s.toml")
    with pytest.warns(SceneWarning, match=r"obstacles\[0\]\.mesh \(open\.stl\): the mesh is not closed"):
        result = check_scene(scene)
    # the sphere (r = 0.1) meets the wall x = -0.5 when its centre reaches x = -0.6
    cert = result.certificate
    assert cert.verdict == "collision"
    x_free, x_hit = result.motion.poses(np.array([cert.t_free, cert.t_hit]))[:, 0]
    assert x_free <= -0.6 <= x_hit <= -0.6 + 4e-3
    (tmp_path / "s.toml").write_text(head + "solid = true\n" + motion)
    with pytest.raises(InvalidInputError, match=r"s\.toml: obstacles\[0\]\.mesh \(open\.stl\): "
                                                r"solid = true, but the mesh is not closed"):
        check_scene(load_scene(tmp_path / "s.toml"))


# ---------------------------------------------------------------------------------------------
# early contacts: exact tests narrow the bracket, the loop starts from pieces graded toward it


def _early_bracket_ok(c, t_star, tol):
    """The documented result of a collision whose first contact is at ``t_star``: a witness at
    or after it, a certified prefix ending at or before it, within the tolerance."""
    assert c.verdict == "collision"
    assert c.t_free is not None and c.t_free <= t_star + 1e-12 <= c.t_hit + 2e-12
    assert c.t_hit - c.t_free <= tol + 1e-12


@pytest.mark.parametrize("frac, tol", [(0.02, 1e-3), (0.05, 1e-3), (0.3, 1e-4), (0.93, 1e-3)])
def test_early_contact_bracket_holds_closed_form_contact(frac, tol):
    """A cube (half side 0.25) translating from x = -3 to 3 meets a wall of half thickness 0.25
    when its centre reaches x_w - 0.5: t* = frac exactly by the wall's placement."""
    body = solid_from_primitive("box", extents=[0.5, 0.5, 0.5])
    x_w = -3 + 6 * frac + 0.5
    wall = solid_from_primitive("box", extents=[0.5, 2, 2], pose=[x_w, 0, 0, 0, 0, 0, 1])
    c = certify_spatial(translation([-3, 0, 0], [3, 0, 0]), body, [wall], tolerance=tol)
    _early_bracket_ok(c, frac, tol)
    assert c.obstacle == 0 and c.stats.hull_tests > 0 and c.stats.max_depth > 0


def _rotating_scene():
    body = solid_from_primitive("box", extents=[0.6, 0.3, 0.2])
    plate = solid_from_primitive("box", extents=[0.05, 1.5, 1.5],
                                 pose=np.r_[-1.6, 0.1, 0.0, Rotation.from_euler("zy", [0.3, 0.2]).as_quat()])
    poses = np.array([[-3, 0, 0, 0, 0, 0, 1], [0, 0.2, 0.1, *Rotation.from_euler("z", 1.2).as_quat()],
                      [3, 0, 0, *Rotation.from_euler("zx", [2.0, 0.7]).as_quat()]])
    return interpolate_spatial(poses).motion, body, plate


def test_early_contact_of_a_turning_body_against_dense_sampling():
    """A turning box meets a tilted plate early: manifold3d's booleans of the inscribed meshes
    (independent of fcl) find no contact on [t_start, t_free] (dense samples) and one at the
    first sampled contact, which lies in [t_free, t_hit]; the witness is re-verified."""
    motion, body, plate = _rotating_scene()
    tol = 1e-3
    c = certify_spatial(motion, body, [plate], tolerance=tol)
    assert c.verdict == "collision" and c.t_hit < 0.3
    ts = np.r_[np.linspace(0.0, c.t_free, 120), np.linspace(c.t_free, c.t_hit, 41)]
    hits = oracle_hits(body.mesh, [plate.mesh], motion.matrices(ts))[:, 0]
    assert not hits[:120].any()  # the certified prefix is free
    first = ts[np.argmax(hits)] if hits.any() else c.t_hit  # (a grazing first contact: the witness)
    _early_bracket_ok(c, first, tol)
    assert witness_ok(body, plate, motion.matrices(np.array([c.t_hit]))[0])
    # the same over a sub-range starting after the early contact's bracket
    sub = certify_spatial(motion, body, [plate], tolerance=tol, t_range=(0.5 * c.t_free, 0.9))
    assert sub.verdict == "collision" and sub.t_free <= first + 1e-12 <= sub.t_hit + 2e-12
    assert sub.t_hit - sub.t_free <= tol * (0.9 - 0.5 * c.t_free) + 1e-12


def _plate_before_wall():
    """A 5 mm cube crossing a 1 mm plate between every two exact samples, then a wall the
    early samples hit: the first contact (closed form) lies inside a graded piece."""
    body = solid_from_primitive("box", extents=[0.005, 0.005, 0.005])
    plate = solid_from_primitive("box", extents=[0.001, 1, 1], pose=[0.0137, 0, 0, 0, 0, 0, 1])
    wall = solid_from_primitive("box", extents=[0.5, 2, 2], pose=[5.0, 0, 0, 0, 0, 0, 1])
    return translation([-10, 0, 0], [10, 0, 0]), body, [wall, plate], (0.0137 - 0.003 + 10) / 20


def test_thin_obstacle_before_the_sampled_contact_is_the_first_contact():
    motion, body, obstacles, t_star = _plate_before_wall()
    ts = np.linspace(0, 1, 33)
    assert not np.any(np.abs(-10 + 20 * ts - 0.0137) <= 0.003)  # the early samples miss the plate
    for tol in (1e-3, 1e-5):
        c = certify_spatial(motion, body, obstacles, tolerance=tol)
        _early_bracket_ok(c, t_star, tol)
        assert c.obstacle == 1


def test_early_contact_checks_fail_when_the_certificate_is_broken(monkeypatch):
    """The bracket assertions above can fail: a hull test whose margin is broken (obstacles
    shrunk by 0.01, so hulls pass through the plate) certifies past the first contact, and a
    loop that takes items up to three tolerances before the witness as moot leaves the bracket
    too wide."""
    from ratmotion.geometry import certify3d

    motion, body, obstacles, t_star = _plate_before_wall()
    _early_bracket_ok(certify_spatial(motion, body, obstacles), t_star, 1e-3)
    real_test = certify3d._test_level

    def broken_margin(scene, cover, body_round, ctrl, clearance, margin, *rest):
        return real_test(scene, cover, body_round, ctrl, clearance, margin - 0.01 / scene.scale, *rest)

    monkeypatch.setattr(certify3d, "_test_level", broken_margin)
    with pytest.raises(AssertionError):
        _early_bracket_ok(certify_spatial(motion, body, obstacles), t_star, 1e-3)
    monkeypatch.setattr(certify3d, "_test_level", real_test)
    body = solid_from_primitive("box", extents=[0.5, 0.5, 0.5])
    wall = solid_from_primitive("box", extents=[0.5, 2, 2], pose=[-2.2, 0, 0, 0, 0, 0, 1])
    motion = translation([-3, 0, 0], [3, 0, 0])
    _early_bracket_ok(certify_spatial(motion, body, [wall]), 0.05, 1e-3)
    monkeypatch.setattr(certify3d, "_moot_start", lambda pb, a, t_w: t_w - a <= 3 * pb.tolerance * pb.span)
    with pytest.raises(AssertionError):
        _early_bracket_ok(certify_spatial(motion, body, [wall]), 0.05, 1e-3)


def test_graded_pieces_partition_the_prefix_and_are_the_motion_on_their_ranges():
    """The pieces graded toward an early witness: sorted, contiguous from the range's start to
    the first moot start (within the tolerance before the witness), each at most its own length
    before ``t_lo`` or at most a quarter tolerance long, and each the motion itself on its
    range (independent Bernstein evaluation of the segments at global times)."""
    from ratmotion.geometry import certify3d
    from ratmotion.geometry.inputs import spatial_segments

    motion, body, plate = _rotating_scene()
    breaks, ctrl = spatial_segments(motion)
    tol = 1e-3
    pb, items = certify3d._problem3d(breaks, ctrl, body, [plate],
                                     dict(tolerance=tol, clearance=0.0, max_depth=30, max_items=20000,
                                          t_range=None, deadline=np.inf))
    t_w, t_lo = 0.1234, 0.1230
    g, open_from, halvings, depth = certify3d._graded_items(pb, items, t_w, t_lo)
    a, b = g.pieces.a, g.pieces.b
    assert a[0] == 0.0 and np.all(b[:-1] == a[1:]) and b[-1] == open_from
    assert t_w - tol <= open_from < t_w and np.all(t_w - a > tol)
    length = b - a
    assert np.all((length <= 0.25 * tol) | ((b <= t_lo) & (length <= t_lo - b)))
    assert halvings > 0 and depth == g.pieces.depth.max() and len(g) < 40
    seg = np.searchsorted(breaks, a, side="right") - 1
    h = breaks[seg + 1] - breaks[seg]
    assert np.array_equal(g.pieces.depth, np.round(np.log2(h / length)).astype(int))
    for u in (0.0, 0.37, 1.0):
        from math import comb

        k = g.pieces.control.shape[1] - 1
        B = np.array([comb(k, j) * u**j * (1 - u) ** (k - j) for j in range(k + 1)])
        M = np.einsum("j,njab->nab", B, g.pieces.control)
        M = M / M[:, :1, :1]
        ref = bezier_matrices(breaks, ctrl, a + u * length)
        ref[:, 1:, 0] = (ref[:, 1:, 0] - pb.scene.centre) / pb.fs  # (the pieces are in the check's frame)
        assert np.allclose(M, ref, atol=1e-12, rtol=0)


def test_refined_witness_touches_and_its_bracket_is_narrow():
    """``_refine_witness`` returns a witness at or after the closed-form contact (the real body
    touches there), the last free test before it, and a bracket within half the tolerance."""
    from ratmotion.geometry import certify3d
    from ratmotion.geometry.inputs import spatial_segments

    body = solid_from_primitive("box", extents=[0.5, 0.5, 0.5])
    wall = solid_from_primitive("box", extents=[0.5, 2, 2], pose=[-2.2, 0, 0, 0, 0, 0, 1])
    breaks, ctrl = spatial_segments(translation([-3, 0, 0], [3, 0, 0]))
    for tol in (1e-3, 1e-5):
        pb, _ = certify3d._problem3d(breaks, ctrl, body, [wall],
                                     dict(tolerance=tol, clearance=0.0, max_depth=30, max_items=20000,
                                          t_range=None, deadline=np.inf))
        t_w, ob, t_lo = certify3d._refine_witness(pb, 1 / 32, 2 / 32, 0)
        assert ob == 0 and 1 / 32 <= t_lo < 0.05 <= t_w <= 2 / 32
        assert t_w - t_lo <= certify3d.REFINE_FRACTION * tol


# ---------------------------------------------------------------------------------------------
# many primitives at once


def test_solids_from_primitives_equal_the_one_at_a_time_constructor():
    """Row i of ``solids_from_primitives`` is ``solid_from_primitive`` of row i, field by field
    (the same placement of the unit mesh, so the same content key), and its mesh is the box,
    sphere or cylinder placed by scipy's rotation of the pose (independent of the library)."""
    from ratmotion.geometry.prepared3d import scene_key
    from ratmotion.geometry.solids import solids_from_primitives

    rng = np.random.default_rng(5)
    n = 6
    P = np.c_[rng.uniform(-3, 3, (n, 3)), Rotation.random(n, random_state=rng).as_quat()]
    E, R, H = rng.uniform(0.1, 1, (n, 3)), rng.uniform(0.1, 1, n), rng.uniform(0.1, 2, n)
    cases = [("box", dict(extents=E), lambda i: dict(extents=E[i])),
             ("sphere", dict(radius=R), lambda i: dict(radius=R[i])),
             ("cylinder", dict(radius=R, height=H), lambda i: dict(radius=R[i], height=H[i])),
             ("capsule", dict(radius=R[:2], height=H[:2]), lambda i: dict(radius=R[i], height=H[i]))]
    for kind, many, one in cases:
        m = len(next(iter(many.values())))
        got = solids_from_primitives(kind, poses=P[:m], **many)
        ref = [solid_from_primitive(kind, pose=P[i], **one(i)) for i in range(m)]
        assert len(got) == m and scene_key(got) == scene_key(ref)
        for i, (a, b) in enumerate(zip(got, ref)):
            assert a.kind == b.kind == kind and a.rounding == b.rounding and a.convex and a.is_solid
            for f in ("vertices", "faces", "core", "pose", "parts"):
                assert np.array_equal(getattr(a, f), getattr(b, f)), (kind, f)
            assert a.params.keys() == b.params.keys()
            assert all(np.array_equal(a.params[k], b.params[k]) for k in a.params)
            rot = Rotation.from_quat(P[i, 3:]).as_matrix()
            local = (a.vertices - P[i, :3]) @ rot
            if kind == "box":  # the corners of the box of extents E[i]
                assert np.allclose(np.abs(local), E[i] / 2, atol=1e-12)
            elif kind == "sphere":
                assert np.allclose(np.linalg.norm(local, axis=1), R[i], atol=1e-12)
    # a single size for every row, and no poses: at the origin
    two = solids_from_primitives("cylinder", radius=[0.5, 0.7], height=2.0)
    assert [s.params["height"] for s in two] == [2.0, 2.0]
    assert np.array_equal(two[1].pose, np.eye(4))


@pytest.mark.parametrize("kwargs, match", [
    (dict(kind="box", extents=[[1, 1, 1], [1, -2, 1]]), r"shapes\.extents\[1\]: expected positive"),
    (dict(kind="box", extents=[1, 1, 1], poses=[[0, 0, 0, 0, 0, 0, 1], [0, 0, 0, 0, 0, 0, 2]]),
     r"shapes\[1\]\.pose: quaternion has norm 2"),
    (dict(kind="box", extents=[1, 1, 1], poses=[[0, 0, np.nan, 0, 0, 0, 1]]), r"shapes\[0\]\.pose: expected 7 finite"),
    (dict(kind="box", extents=[1, 1], poses=[[0, 0, 0, 0, 0, 0, 1]]), r"shapes\.extents: expected shape"),
    (dict(kind="sphere", poses=[[0, 0, 0, 0, 0, 0, 1]]), r"shapes\.radius: missing"),
    (dict(kind="cone", radius=1.0), r"shapes: unknown primitive 'cone'"),
    (dict(kind="box", extents=[1, 1, 1], poses=np.zeros((2, 6))), r"shapes\.poses: expected shape \(n, 7\)"),
])
def test_solids_from_primitives_name_the_bad_row(kwargs, match):
    from ratmotion.geometry.solids import solids_from_primitives

    kind = kwargs.pop("kind")
    with pytest.raises(InvalidInputError, match=match):
        solids_from_primitives(kind, **kwargs)


def test_graze_just_before_the_moot_band_is_located_by_narrowing_the_witness():
    """A cylinder body in clutter whose first witness (0.26855) lies a little more than the
    tolerance after a stretch where its hulls graze a cylinder without any exact contact
    (0.26755): items within the tolerance before the witness are never tested, so the loop
    must bring the witness itself closer to the first contact (exact tests in its bracket);
    without that the graze was bisected to the depth limit (30,000 hulls, undecided).  The
    certified prefix is free by dense manifold3d sampling and the witness is re-verified."""
    kind, motion, body, obstacles = _random_scene(np.random.default_rng(1000))
    c = certify_spatial(motion, body, obstacles, tolerance=1e-3)
    assert kind == "clutter" and c.verdict == "collision" and c.stats.hull_tests < 500
    assert c.t_hit - c.t_free <= 1e-3 and 0.26 < c.t_free < 0.27
    ts = np.linspace(c.t_free - 0.02, c.t_free, 41)
    assert not oracle_hits(body.mesh, [o.mesh for o in obstacles], motion.matrices(ts)).any()
    assert witness_ok(body, obstacles[c.obstacle], motion.matrices(np.array([c.t_hit]))[0])


def test_balanced_exact_times_lie_inside_the_pieces_and_buy_the_level_time():
    """_balanced_times: after a level of expensive hull tests, about as many exact poses as
    the level's time buys at the measured cost per pose, evenly inside each touching piece;
    none after a cheap level."""
    from ratmotion.geometry import certify3d as c3
    from ratmotion.geometry.pieces import BezierPieces

    a = np.array([0.0, 0.25, 0.5])
    b = np.array([0.25, 0.5, 0.75])
    pieces = BezierPieces(np.zeros((3, 2, 1)), a, b, np.ones(3, dtype=np.int64))
    assert c3._balanced_times(pieces, 0.5 * c3.BALANCE_SECONDS, 1e-6).size == 0  # a cheap level
    ts = c3._balanced_times(pieces, 2.0, 0.1)  # 2 s buys 20 poses: 6 per piece, 3 of them anyway
    assert ts.size == 9
    per = ts.reshape(3, 3)
    assert np.all((per > a[:, None]) & (per < b[:, None]))
    np.testing.assert_allclose(np.diff(per, axis=1), 0.0625)  # evenly: (b - a) / 4
    capped = c3._balanced_times(pieces, 1e6, 1e-6)
    assert capped.size == 3 * c3.BALANCE_SAMPLES
    assert c3._balanced_times(pieces, 2.0, 0.1, left_s=0.0).size == 0  # the budget is spent
    assert c3._balanced_times(pieces, 2.0, 0.125, left_s=1.875).size == 3 * 2  # 15 poses: 5 a piece, 3 anyway
    many = BezierPieces(np.zeros((1000, 2, 1)), np.arange(1000.0), np.arange(1000.0) + 1,
                        np.ones(1000, dtype=np.int64))
    assert 0 < c3._balanced_times(many, 1e6, 1e-6).size <= c3.BALANCE_MAX


def test_balanced_exact_tests_keep_the_collision_certificate(monkeypatch):
    """A thin plate crossed by a small box between the early samples, the hull levels made
    expensive on an injected clock so that balanced exact tests run: the verdict is collision,
    the witness lies where the box really touches the plate (closed form), and the certified
    prefix ends before the first contact, within the tolerance of it."""
    from ratmotion.geometry import certify3d as c3

    clock = [0.0]

    def now():  # each reading 1 s later, a hull-test level 100 s long
        clock[0] += 1.0
        return clock[0]

    real_level, real_times = c3._test_level, c3._balanced_times
    extra = []

    def slow_level(*args, **kw):
        clock[0] += 100.0
        return real_level(*args, **kw)

    def spy(*args):
        ts = real_times(*args)
        extra.append(ts.size)
        return ts

    monkeypatch.setattr(c3, "_now", now)
    monkeypatch.setattr(c3, "_test_level", slow_level)
    monkeypatch.setattr(c3, "_balanced_times", spy)
    box = solid_from_primitive("box", extents=[0.01, 0.01, 0.01])
    # the plate's faces at x = 0.27 +- 0.0005: the box (half 0.005) moving from x = 0 to 1 touches
    # it for t in [0.2645, 0.2755], between the early samples 8/32 = 0.25 and 9/32 = 0.281
    plate = solid_from_primitive("box", extents=[0.001, 1.0, 1.0], pose=[0.27, 0, 0, 0, 0, 0, 1])
    cert = certify_spatial(common.translation([0, 0, 0], [1, 0, 0]), box, [plate], time_limit=1e9,
                           tolerance=1e-3)
    assert max(extra) > 0  # balanced exact tests ran
    assert cert.verdict == "collision"
    assert 0.2645 - 1e-9 <= cert.t_hit <= 0.2755 + 1e-9
    assert cert.t_free <= 0.2645 + 1e-12 and cert.t_hit - cert.t_free <= 1e-3 + 1e-12
