"""Mesh semantics of the spatial checks: solids (inside counts) and surfaces (triangle soups).

Oracles (independent of the check's code):
- python-fcl's discrete ``collide`` of BVH triangle meshes (and primitives) built here from the
  raw vertex and face arrays, at densely sampled poses of an independent Bernstein evaluation
  of the motion: a surface contact;
- closed-form containment: the meshes are unions of boxes or of convex polytopes whose
  half-space form comes from scipy's ConvexHull, so "a point lies in the volume" is a
  membership test in one of the parts (never the winding numbers under test);
- closed-form distances (a ball above a plane).
"""

from __future__ import annotations

import warnings
from math import comb

import common
from common import fcl_bvh
import fcl
import numpy as np
import pytest
import trimesh
from scipy.spatial import ConvexHull
from scipy.spatial.transform import Rotation

from ratmotion.errors import InvalidInputError, SceneWarning
from ratmotion.geometry.certify3d import certify_spatial
from ratmotion.geometry.mesh_semantics import winding_numbers
from ratmotion.geometry.solids import solid_from_mesh, solid_from_primitive

translation, rotation_bezier = common.translation, common.rotation_bezier


# ---------------------------------------------------------------------------------------------
# independent helpers


def box(extents, centre=(0, 0, 0)):
    m = trimesh.creation.box(extents=extents)
    m.apply_translation(centre)
    return m


def concat(parts):
    """The parts as ONE mesh (no processing: overlapping shells stay as they are)."""
    v, f, n = [], [], 0
    for p in parts:
        v.append(np.asarray(p.vertices, float))
        f.append(np.asarray(p.faces) + n)
        n += len(p.vertices)
    return trimesh.Trimesh(np.vstack(v), np.vstack(f), process=False)


def l_shape():
    """An L of two boxes joined into one closed mesh (non-convex): x arm [-1, 1] x [-1, -0.4],
    y arm [-1, -0.4] x [-1, 1], z in [-0.3, 0.3]."""
    import manifold3d

    a = manifold3d.Manifold.cube([2, 0.6, 0.6])
    b = manifold3d.Manifold.cube([0.6, 2, 0.6])
    m = (a + b).translate([-1, -1, -0.3]).to_mesh()
    return trimesh.Trimesh(np.asarray(m.vert_properties)[:, :3], np.asarray(m.tri_verts))


def bezier_matrices(breaks, ctrl, t):
    """Independent Bernstein evaluation of (breaks, control) at times t -> normalized (T,4,4)."""
    t = np.atleast_1d(t)
    k = ctrl.shape[1] - 1
    i = np.clip(np.searchsorted(breaks, t, side="right") - 1, 0, len(breaks) - 2)
    u = (t - breaks[i]) / (breaks[i + 1] - breaks[i])
    B = np.array([[comb(k, j) * x**j * (1 - x) ** (k - j) for j in range(k + 1)] for x in u])
    M = np.einsum("tj,tjab->tab", B, ctrl[i])
    return M / M[:, :1, :1]


def fcl_contacts(body_geom, obstacle_geoms, Ms):
    """(T, n) bool: fcl's discrete collide of the body geometry placed by each M (rigid)."""
    obs = [fcl.CollisionObject(g, fcl.Transform()) for g in obstacle_geoms]
    out = np.zeros((len(Ms), len(obs)), bool)
    o = fcl.CollisionObject(body_geom, fcl.Transform())
    for k, M in enumerate(Ms):
        o.setTransform(fcl.Transform(np.ascontiguousarray(M[1:, 1:]), np.ascontiguousarray(M[1:, 0])))
        for j, ob in enumerate(obs):
            out[k, j] = fcl.collide(o, ob, fcl.CollisionRequest(), fcl.CollisionResult()) > 0
    return out


def halfspaces(parts):
    """Half-space forms (A, b) with ``A x + b <= 0`` of convex parts (scipy's ConvexHull)."""
    return [ConvexHull(np.asarray(p.vertices, float)).equations for p in parts]


def in_parts(hs, pts, tol=1e-9):
    """(n,) whether points lie in the union of convex parts ``hs`` (closed form)."""
    pts = np.atleast_2d(pts)
    out = np.zeros(len(pts), bool)
    for eq in hs:
        out |= np.all(pts @ eq[:, :3].T + eq[:, 3] <= tol, axis=1)
    return out


def _place(M, pts):
    return pts @ M[1:, 1:].T + M[1:, 0]


def _unplace(M, pts):
    return (pts - M[1:, 0]) @ M[1:, 1:]  # rotation inverse = transpose


# ---------------------------------------------------------------------------------------------
# 1. a multi-part obstacle with a part inside the body, both part orders


@pytest.mark.parametrize("order", [0, 1])
def test_obstacle_part_inside_the_body_is_a_contact_in_either_order(order):
    inner = box([0.1] * 3, [0.0, -0.7, 0.0])  # in the L's x arm, far from its surface
    far = box([0.3] * 3, [3, 3, 0])
    parts = [far, inner] if order == 0 else [inner, far]
    body = solid_from_mesh(l_shape())
    ob = solid_from_mesh(concat(parts))
    hs = halfspaces([box([2, 0.6, 0.6], [0, -0.7, 0]), box([0.6, 2, 0.6], [-0.7, 0, 0])])
    assert in_parts(hs, np.asarray(inner.vertices)).all()  # the oracle: inner lies in the L
    c = certify_spatial(translation([0, 0, 0], [0.01, 0, 0]), body, [ob])
    assert c.verdict == "collision" and c.t_hit == 0.0 and c.t_free is None
    # as a surface the L catches nothing inside it: free, and fcl's triangles agree
    surf = solid_from_mesh(l_shape(), solid=False)
    c = certify_spatial(translation([0, 0, 0], [0.01, 0, 0]), surf, [ob])
    Ms = bezier_matrices(*translation([0, 0, 0], [0.01, 0, 0]), np.linspace(0, 1, 200))
    assert not fcl_contacts(fcl_bvh(l_shape()), [fcl_bvh(concat(parts))], Ms).any()
    assert c.verdict == "free"


def test_body_part_inside_a_multi_part_obstacle_in_either_order():
    """A body of two parts, one of them in a non-convex solid obstacle's material."""
    obstacle = solid_from_mesh(l_shape())
    for parts in ([box([0.1] * 3, [3, 0, 0]), box([0.1] * 3, [0, -0.7, 0])],
                  [box([0.1] * 3, [0, -0.7, 0]), box([0.1] * 3, [3, 0, 0])]):
        body = solid_from_mesh(concat(parts))
        c = certify_spatial(translation([0, 0, 0], [0, 0, 0.05]), body, [obstacle])
        assert c.verdict == "collision" and c.t_hit == 0.0


# ---------------------------------------------------------------------------------------------
# 2. overlapping shells (one closed mesh of two overlapping boxes)


def test_winding_numbers_of_overlapping_shells_match_box_membership():
    rng = np.random.default_rng(7)
    for _ in range(4):
        parts = [box(rng.uniform(0.5, 2, 3), rng.uniform(-0.5, 0.5, 3)) for _ in range(3)]
        m = concat(parts)
        assert m.is_watertight and m.is_winding_consistent
        p = rng.uniform(-1.2, 1.2, (3000, 3))
        truth = in_parts(halfspaces(parts), p, tol=0.0)
        # points within 1e-6 of a face are left out (either answer is right there)
        lo = np.array([q.bounds[0] for q in parts])
        hi = np.array([q.bounds[1] for q in parts])
        gap = np.minimum(np.abs(p[:, None] - lo[None]), np.abs(p[:, None] - hi[None])).min(axis=(1, 2))
        keep = gap > 1e-6
        w = winding_numbers(np.asarray(m.triangles), p[keep])
        assert np.array_equal(np.abs(w) >= 0.5, truth[keep])
        # the number of shells around a point, exactly (up to rounding)
        count = sum(in_parts([e], p[keep], tol=0.0).astype(int) for e in halfspaces(parts))
        assert np.allclose(w, count, atol=1e-9)


def test_volume_grid_of_a_large_mesh_matches_box_membership():
    """VolumeTest (a grid of winding-number regions) on a union of 40 overlapping boxes (480
    triangles, above the grid threshold) against closed-form membership, at random points and
    at points 1e-7 off the boxes' faces (where the grid hands over to the exact sum)."""
    from ratmotion.geometry.mesh_semantics import GRID_TRIANGLES, VolumeTest

    rng = np.random.default_rng(11)
    parts = [box(rng.uniform(0.2, 0.8, 3), rng.uniform(-1, 1, 3)) for _ in range(40)]
    m = concat(parts)
    assert len(m.faces) > GRID_TRIANGLES
    test = VolumeTest(np.asarray(m.triangles))
    assert test.labels is not None
    p = rng.uniform(-1.6, 1.6, (4000, 3))
    lo = np.array([q.bounds[0] for q in parts])
    hi = np.array([q.bounds[1] for q in parts])
    k = rng.integers(len(parts), size=1000)
    face = np.where(rng.uniform(size=(1000, 3)) < 0.5, lo[k], hi[k])
    axis = rng.integers(3, size=1000)
    q = rng.uniform(lo[k], hi[k])
    q[np.arange(1000), axis] = face[np.arange(1000), axis] + rng.choice([-1e-7, 1e-7], 1000)
    p = np.vstack([p, q])
    gap = np.minimum(np.abs(p[:, None] - lo[None]), np.abs(p[:, None] - hi[None])).min(axis=(1, 2))
    p = p[gap > 1e-8]
    count = sum(in_parts([e], p, tol=0.0).astype(int) for e in halfspaces(parts))
    w = test.winding(p)
    assert np.allclose(w, count, atol=1e-6)
    assert np.array_equal(test.inside(p), count > 0)


def test_body_inside_overlapping_shells_is_a_contact_everywhere():
    parts = [box([2, 2, 2], [0, 0, 0]), box([2, 2, 2], [0.5, 0, 0])]
    shells = solid_from_mesh(concat(parts))
    assert shells.is_solid and not shells.convex
    cube = solid_from_primitive("box", extents=[0.1] * 3)
    hs = halfspaces(parts)
    rng = np.random.default_rng(3)
    pts = rng.uniform([-0.8, -0.8, -0.8], [1.3, 0.8, 0.8], (12, 3))
    pts = np.vstack([pts, [[0.3, 0.2, 0.6], [0.25, 0, 0], [0.0, 0.5, -0.3]]])
    assert in_parts(hs, pts).all()  # (each well inside the union: >= 0.2 from its surface)
    for p in pts:
        c = certify_spatial(translation(p, p + [0.05, 0, 0]), cube, [shells])
        assert c.verdict == "collision" and c.t_hit == 0.0, p
    # outside the union (beside it): free, fcl agrees along the way
    p = np.array([0.25, 1.3, 0.0])
    motion = translation(p, p + [0.5, 0, 0])
    c = certify_spatial(motion, cube, [shells])
    assert c.verdict == "free"
    Ms = bezier_matrices(*motion, np.linspace(0, 1, 400))
    assert not fcl_contacts(fcl.Box(0.1, 0.1, 0.1), [fcl_bvh(concat(parts))], Ms).any()


# ---------------------------------------------------------------------------------------------
# 3. meshes changed in place after a check


def test_obstacle_mesh_moved_in_place_is_checked_again():
    obstacle = box([1, 1, 1], [5, 0, 0])
    cube = trimesh.creation.box(extents=[0.2] * 3)
    motion = translation([0, 0, 0], [1, 0, 0])
    assert certify_spatial(motion, cube, [obstacle]).verdict == "free"
    obstacle.apply_translation([-4.5, 0, 0])  # now across the path (x in [0, 1])
    assert certify_spatial(motion, cube, [obstacle]).verdict == "collision"
    np.asarray(obstacle.vertices)[:] += [4.5, 0, 0]  # a write trimesh's own hash does not see
    assert certify_spatial(motion, cube, [obstacle]).verdict == "free"
    obstacle.vertices[:, 0] -= 4.5
    assert certify_spatial(motion, cube, [obstacle]).verdict == "collision"


def test_body_mesh_changed_in_place_is_checked_again():
    wall = box([0.1, 4, 4], [1.0, 0, 0])
    body = trimesh.creation.box(extents=[0.2] * 3)
    motion = translation([0, 0, 0], [0.5, 0, 0])
    assert certify_spatial(motion, body, [wall]).verdict == "free"
    np.asarray(body.vertices)[:, 0] *= 6.0  # 1.2 long: reaches the wall (x = 0.95) at t = 0.7
    assert certify_spatial(motion, body, [wall]).verdict == "collision"


def test_a_solid_is_a_snapshot_of_its_mesh():
    mesh = box([1, 1, 1], [5, 0, 0])
    s = solid_from_mesh(mesh)
    mesh.apply_translation([-4.5, 0, 0])  # the solid copied it
    cube = solid_from_primitive("box", extents=[0.2] * 3)
    motion = translation([0, 0, 0], [1, 0, 0])
    assert certify_spatial(motion, cube, [s]).verdict == "free"
    with pytest.raises(ValueError):
        s.vertices[0, 0] = 0.0  # its geometry is read-only
    assert certify_spatial(motion, cube, [solid_from_mesh(mesh)]).verdict == "collision"


# ---------------------------------------------------------------------------------------------
# 4. open meshes and near-convex meshes


def _open_box(extents=(1, 1, 1), centre=(0, 0, 0)):
    b = box(extents, centre)
    return trimesh.Trimesh(b.vertices, b.faces[1:], process=False)  # one triangle missing


def test_open_body_is_a_surface_with_a_warning_and_solid_true_is_refused():
    with pytest.warns(SceneWarning, match=r"^body\.mesh: the mesh is not closed \(3 boundary edges\).*surface"):
        s = solid_from_mesh(_open_box(), name="body")
    assert not s.is_solid and not s.convex and not s.watertight
    with pytest.raises(InvalidInputError, match=r"^body\.mesh: solid = true, but the mesh is not closed"):
        solid_from_mesh(_open_box(), name="body", solid=True)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # an explicit choice is silent
        s = solid_from_mesh(_open_box(), name="body", solid=False)
        closed = solid_from_mesh(box([1, 1, 1]), name="body")
    assert closed.is_solid and closed.convex
    # a ball inside the open box: no triangle meets it (fcl agrees), so free as a surface
    ball = solid_from_primitive("sphere", radius=0.1)
    motion = translation([0, 0, 0], [0.1, 0.05, 0])
    c = certify_spatial(motion, s, [ball])
    Ms = bezier_matrices(*motion, np.linspace(0, 1, 300))
    assert not fcl_contacts(fcl_bvh(_open_box()), [fcl.Sphere(0.1)], Ms).any()
    assert c.verdict == "free"
    # the closed box as a solid: the ball inside is a contact
    assert certify_spatial(motion, closed, [ball]).verdict == "collision"


def test_inconsistently_oriented_closed_mesh_is_a_surface():
    b = box([1, 1, 1])
    f = np.asarray(b.faces).copy()
    f[0] = f[0, ::-1]
    m = trimesh.Trimesh(b.vertices, f, process=False)
    assert m.is_watertight and not m.is_winding_consistent
    with pytest.warns(SceneWarning, match="not consistently oriented"):
        assert not solid_from_mesh(m, name="o").is_solid
    with pytest.raises(InvalidInputError, match=r"^o\.mesh: solid = true, but .*oriented"):
        solid_from_mesh(m, name="o", solid=True)


def dented_cube(depth):
    """A unit cube whose top face is a fan of four triangles around its centre, pushed down
    by ``depth`` (trimesh calls it convex for small depths)."""
    full = box([1, 1, 1])
    V, F = np.asarray(full.vertices), np.asarray(full.faces)
    top = np.all(np.isclose(V[F][:, :, 2], 0.5), axis=1)
    ring = [i for i in range(8) if np.isclose(V[i, 2], 0.5)]
    ring = [ring[i] for i in np.argsort(np.arctan2(V[ring, 1], V[ring, 0]))]
    fan = [[ring[i], ring[(i + 1) % 4], 8] for i in range(4)]
    return trimesh.Trimesh(np.vstack([V, [0, 0, 0.5 - depth]]), np.vstack([F[~top], fan]), process=False)


def test_dented_cube_is_not_taken_for_its_hull():
    dent = dented_cube(8e-6)
    assert dent.is_watertight and dent.is_winding_consistent and dent.is_convex  # (trimesh)
    s = solid_from_mesh(dent)
    assert s.is_solid and not s.convex
    assert solid_from_mesh(box([1, 1, 1])).convex
    assert solid_from_mesh(trimesh.creation.icosphere(subdivisions=3)).convex
    r = 0.01
    # the ball's lowest point 4e-6 above the dent's bottom: its gap to the cone-shaped dent
    # surface z = 0.5 - 8e-6 (1 - 2 max(|x|, |y|)) is >= 4e-6 - 1.6e-5 rho + rho^2 / (2 r) > 0
    z0 = 0.5 - 8e-6 + 4e-6 + r
    ball = solid_from_primitive("sphere", radius=r)
    up = translation([0, 0, z0], [0, 0, z0 + 0.1])
    c = certify_spatial(up, ball, [s])
    assert c.verdict == "free", c
    # dense sampling of the real mesh agrees: fcl finds no contact at 2000 poses
    Ms = bezier_matrices(*up, np.linspace(0, 1, 2000))
    assert not fcl_contacts(fcl.Sphere(r), [fcl_bvh(dent)], Ms).any()
    # 4e-6 below the dent's bottom: a real contact at the start
    z1 = 0.5 - 8e-6 - 4e-6 + r
    c = certify_spatial(translation([0, 0, z1], [0, 0, z1 + 0.1]), ball, [s])
    assert c.verdict == "collision" and c.t_hit == 0.0
    # the dented cube as the moving body, the ball fixed above its dent
    ball_above = solid_from_primitive("sphere", radius=r, pose=[0, 0, z0, 0, 0, 0, 1])
    c = certify_spatial(translation([0, 0, 0], [0, 0, -0.1]), s, [ball_above])
    assert c.verdict == "free", c


@pytest.mark.parametrize("depth", [1e-3, 1e-6, 1e-9])
def test_dents_of_any_depth_above_the_tolerance_are_the_real_geometry(depth):
    """A ball half the dent's depth above the dent's bottom (inside the hull, clear of the
    mesh): never a collision, free when certified, and fcl's 2000 samples of the real mesh
    agree; a dent of 1e-14 (below CONVEX_TOL) leaves the cube convex."""
    from ratmotion.geometry.mesh_semantics import CONVEX_TOL

    assert depth > CONVEX_TOL
    s = solid_from_mesh(dented_cube(depth))
    assert not s.convex
    r = 0.01
    z0 = 0.5 - depth / 2 + r
    ball = solid_from_primitive("sphere", radius=r)
    up = translation([0, 0, z0], [0.05, 0, z0 + 0.1])
    c = certify_spatial(up, ball, [s])
    Ms = bezier_matrices(*up, np.linspace(0, 1, 2000))
    assert not fcl_contacts(fcl.Sphere(r), [fcl_bvh(dented_cube(depth))], Ms).any()
    assert c.verdict != "collision"
    assert c.verdict == "free" or depth < 1e-8, c  # (at 1e-9 the gap may be below resolution)
    assert solid_from_mesh(dented_cube(1e-14)).convex


# ---------------------------------------------------------------------------------------------
# 5. surface obstacles: open triangle soups of many pieces


def tile_wall(x, n=12, size=2.0, gap=0.02, rng=None):
    """An open wall at ``x`` of n x n separate square tiles (two triangles each, a gap of
    ``gap`` between tiles), jittered in x by up to 0.01."""
    rng = rng or np.random.default_rng(0)
    step = size / n
    V, F = [], []
    for i in range(n):
        for j in range(n):
            y0, z0 = -size / 2 + i * step, -size / 2 + j * step
            xx = x + rng.uniform(-0.01, 0.01)
            q = np.array([[xx, y0, z0], [xx, y0 + step - gap, z0],
                          [xx, y0 + step - gap, z0 + step - gap], [xx, y0, z0 + step - gap]])
            k = len(V) * 4
            V.append(q)
            F += [[k, k + 1, k + 2], [k, k + 2, k + 3]]
    return trimesh.Trimesh(np.vstack(V), np.array(F), process=False)


@pytest.mark.filterwarnings("ignore::ratmotion.errors.SceneWarning")
def test_surface_obstacle_across_the_path_and_beside_it_against_fcl_sampling():
    wall = tile_wall(1.0)
    with pytest.warns(SceneWarning, match=r"^obstacles\[0\]\.mesh: the mesh is not closed"):
        c = certify_spatial(translation([0, 0, 0], [2, 0.3, 0.1]), trimesh.creation.box(extents=[0.2, 0.3, 0.1]),
                            [wall], tolerance=1e-4)
    body = fcl.Box(0.2, 0.3, 0.1)
    # across: the box crosses the wall; the witness is a true contact and no earlier sample hits
    motion = translation([0, 0, 0], [2, 0.3, 0.1])
    Ms = bezier_matrices(*motion, np.linspace(0, 1, 2000))
    hits = fcl_contacts(body, [fcl_bvh(wall)], Ms)[:, 0]
    assert hits.any() and c.verdict == "collision"
    first = np.linspace(0, 1, 2000)[np.argmax(hits)]
    assert c.t_free <= first + 1e-9
    Mw = bezier_matrices(*motion, np.array([c.t_hit]))
    assert fcl_contacts(body, [fcl_bvh(wall)], Mw).all()
    # beside: the wall spans y, z in [-1, 1]; a turning box passes at y = 1.2
    motion = rotation_bezier([0, 0, 0, 1], [0, 0, np.sin(0.4), np.cos(0.4)], shift=(1.0, 1.25, 0))
    c = certify_spatial(motion, trimesh.creation.box(extents=[0.2, 0.3, 0.1]), [wall])
    Ms = bezier_matrices(*motion, np.linspace(0, 1, 2000))
    assert not fcl_contacts(body, [fcl_bvh(wall)], Ms).any()
    assert c.verdict == "free"
    # through a gap between tiles: the thin rod fits (fcl agrees), so free
    rod = trimesh.creation.box(extents=[0.6, 0.01, 0.01])
    y = -1 + 2 * (2 / 12) - 0.01  # the middle of a gap
    motion = translation([0, y, y], [2, y, y])
    c = certify_spatial(motion, rod, [wall])
    Ms = bezier_matrices(*motion, np.linspace(0, 1, 2000))
    assert not fcl_contacts(fcl.Box(0.6, 0.01, 0.01), [fcl_bvh(wall)], Ms).any()
    assert c.verdict == "free"


# ---------------------------------------------------------------------------------------------
# 6. randomized: multi-part meshes, both semantics, every free confirmed by dense sampling


def _random_part(rng, centre, s):
    kind = rng.integers(3)
    if kind == 0:
        m = box(rng.uniform(0.4, 1.0, 3) * s)
    elif kind == 1:
        m = trimesh.creation.icosphere(subdivisions=1, radius=0.5 * s)
    else:
        m = trimesh.convex.convex_hull(rng.normal(size=(12, 3)) * 0.4 * s)
    m.apply_transform(trimesh.transformations.random_rotation_matrix(rng.uniform(size=3)))
    m.apply_translation(centre)
    return m


def _random_multipart(rng, centre, spread, s, n):
    parts = [_random_part(rng, centre + rng.uniform(-spread, spread, 3), s) for _ in range(n)]
    return parts, concat(parts)


def _random_case(rng, kind):
    """A multi-part body and obstacle and a motion (breaks, control): ``inside`` starts the
    body deep in a large obstacle part, ``around`` starts it around a small obstacle part,
    ``across`` moves it through the obstacle region."""
    if kind == "inside":
        big = box(rng.uniform(1.2, 1.6, 3))
        oparts = [big] + _random_multipart(rng, np.zeros(3), 1.5, 0.5, int(rng.integers(1, 3)))[0]
        bparts = _random_multipart(rng, np.zeros(3), 0.1, 0.2, int(rng.integers(1, 3)))[0]
        start, travel = rng.uniform(-0.2, 0.2, 3), 0.3
    elif kind == "around":
        bparts = [box(rng.uniform(1.0, 1.4, 3))] + _random_multipart(rng, np.zeros(3), 0.6, 0.3, 1)[0]
        oparts = ([_random_part(rng, rng.uniform(-0.15, 0.15, 3), 0.2)]
                  + _random_multipart(rng, np.zeros(3), 2.0, 0.4, int(rng.integers(1, 3)))[0])
        start, travel = np.zeros(3), 0.2
    else:
        bparts = _random_multipart(rng, np.zeros(3), 0.25, 0.35, int(rng.integers(1, 4)))[0]
        oparts = _random_multipart(rng, np.zeros(3), 0.6, 0.5, int(rng.integers(2, 5)))[0]
        u = rng.normal(size=3)
        start, travel = 1.8 * u / np.linalg.norm(u), 0.6
    q1 = Rotation.random(random_state=rng).as_quat()
    q1 = q1 * np.sign(q1[3])
    br, E = rotation_bezier([0, 0, 0, 1], q1 * 0.5 + [0, 0, 0, 0.5], shift=start)
    E = E.copy()
    end = rng.uniform(-travel, travel, 3) - (2 * start if kind == "across" else 0.0)
    E[0, -1, 1:, 0] += E[0, -1, 0, 0] * end  # a moving end (across: to the other side)
    return bparts, concat(bparts), oparts, concat(oparts), (br, E)


@pytest.mark.filterwarnings("ignore::ratmotion.errors.SceneWarning")
def test_random_multipart_meshes_free_verdicts_hold_under_both_semantics():
    """Random unions of convex parts (overlapping or not) as body and obstacle, each pair
    under the four semantics (solid or surface each): every ``free`` is confirmed at 600
    sampled poses by fcl's triangles and, where a solid is involved, by the closed-form
    containment of every vertex of the other mesh in its parts; every ``collision`` has a
    witness the same oracle confirms and no sampled contact before ``t_free``."""
    rng = np.random.default_rng(20240)
    T = np.linspace(0, 1, 600)
    checked = {"free": 0, "collision": 0}
    differs = 0
    kinds = ["inside", "around", "across"] * 5
    for case, kind in enumerate(kinds):
        bparts, bmesh, oparts, omesh, (br, E) = _random_case(rng, kind)
        motion = (br, E)
        Ms = bezier_matrices(br, E, T)
        contact = fcl_contacts(fcl_bvh(bmesh), [fcl_bvh(omesh)], Ms)[:, 0]
        bh, oh = halfspaces(bparts), halfspaces(oparts)
        bv, ov = np.asarray(bmesh.vertices), np.asarray(omesh.vertices)
        verdicts = set()
        for bs in (True, False):
            for os_ in (True, False):
                body = solid_from_mesh(bmesh, solid=bs)
                ob = solid_from_mesh(omesh, solid=os_)
                c = certify_spatial(motion, body, [ob], tolerance=1e-3)
                # the oracle: triangles meet, or a point of one lies in the other's volume
                inside = np.zeros(len(T), bool)
                for k, M in enumerate(Ms):
                    if os_:
                        inside[k] |= in_parts(oh, _place(M, bv)).any()
                    if bs:
                        inside[k] |= in_parts(bh, _unplace(M, ov)).any()
                truth = contact | inside
                checked[c.verdict] = checked.get(c.verdict, 0) + 1
                verdicts.add((c.verdict, c.t_hit))
                if c.verdict == "free":
                    assert not truth.any(), (case, bs, os_)
                elif c.verdict == "collision":
                    Mw = bezier_matrices(br, E, np.array([c.t_hit]))[0]
                    hit = fcl_contacts(fcl_bvh(bmesh), [fcl_bvh(omesh)], Mw[None])[0, 0]
                    if os_:
                        hit |= in_parts(oh, _place(Mw, bv), tol=1e-7).any()
                    if bs:
                        hit |= in_parts(bh, _unplace(Mw, ov), tol=1e-7).any()
                    assert hit, (case, bs, os_, c)
                    assert not truth[T < (c.t_free or 0.0) - 1e-9].any(), (case, bs, os_)
        differs += len(verdicts) > 1
    assert checked["free"] >= 12 and checked["collision"] >= 12, checked
    assert differs >= 6, differs  # cases where only containment (a solid) makes the contact


# ---------------------------------------------------------------------------------------------
# 7. the scene key ``solid = true | false``


def _scene(tmp_path, obstacle, motion="[[-2, 0, 0, 0, 0, 0, 1], [2, 0, 0, 0, 0, 0, 1]]"):
    (tmp_path / "s.toml").write_text(
        'format = "ratmotion-scene/1"\nspace = "spatial"\n[body]\nsphere = 0.1\n'
        f'[[obstacles]]\n{obstacle}\n[motion]\nposes = {motion}\n')
    return tmp_path / "s.toml"


def test_scene_solid_key_is_validated_and_round_trips(tmp_path):
    from ratmotion.errors import SceneError
    from ratmotion.planning.scene.loader import load_scene, parse_scene

    _open_box().export(tmp_path / "open.stl")
    with pytest.raises(SceneError, match=r"obstacles\[0\]\.solid: expected true or false"):
        load_scene(_scene(tmp_path, 'mesh = "open.stl"\nsolid = "no"'))
    with pytest.raises(SceneError, match=r"obstacles\[0\]\.solid: only a mesh takes solid"):
        load_scene(_scene(tmp_path, "box = [1, 1, 1]\nsolid = true"))
    scene = load_scene(_scene(tmp_path, 'mesh = "open.stl"\nsolid = false'))
    assert scene.obstacles[0].solid is False
    doc = scene.to_dict()
    assert doc["obstacles"][0]["solid"] is False
    assert parse_scene(doc, scene.path) == scene
    assert load_scene(_scene(tmp_path, 'mesh = "open.stl"')).obstacles[0].solid is None


@pytest.mark.filterwarnings("default")  # (the command prints warnings)
def test_cli_check_warns_once_for_an_open_mesh_and_refuses_solid_true(tmp_path, capsys):
    from ratmotion.cli.main import main

    _open_box().export(tmp_path / "open.stl")
    # the sphere crosses the box's wall x = -0.5 (the missing triangle is elsewhere)
    path = _scene(tmp_path, 'mesh = "open.stl"')
    assert main(["check", str(path)]) == 1
    err = capsys.readouterr().err.splitlines()
    warn = [line for line in err if line.startswith("warning: ")]
    assert len(warn) == 1 and "obstacles[0].mesh (open.stl): the mesh is not closed" in warn[0], err
    assert main(["check", str(_scene(tmp_path, 'mesh = "open.stl"\nsolid = false'))]) == 1
    assert not capsys.readouterr().err.strip()
    assert main(["check", str(_scene(tmp_path, 'mesh = "open.stl"\nsolid = true'))]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "obstacles[0].mesh (open.stl): solid = true, but the mesh is not closed" in err[0]
    # a sphere inside the closed box: a contact as a solid, none as a surface
    box([1, 1, 1]).export(tmp_path / "closed.stl")
    inside = "[[0, 0, 0, 0, 0, 0, 1], [0.1, 0, 0, 0, 0, 0, 1]]"
    assert main(["check", str(_scene(tmp_path, 'mesh = "closed.stl"', inside))]) == 1
    assert main(["check", str(_scene(tmp_path, 'mesh = "closed.stl"\nsolid = false', inside))]) == 0
