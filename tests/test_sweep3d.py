"""Tests of ratmotion.geometry.sweep3d: two-sided swept-volume bounds.

Oracles, all computed here with manifold3d and numpy, independently of the module: closed-form
swept volumes (a translated box, a sphere along a segment: a capsule), and for turning bodies
the union of (a) the body at N samples (inside the swept volume: <= upper) and (b) the body at
N samples grown by the largest point displacement between samples (contains the swept volume:
>= lower, and contains every filler).  Mutation tests break a margin or a cover and check that
these oracles catch it.
"""

from __future__ import annotations

from math import comb

import common
import manifold3d
import numpy as np
import pytest
import trimesh
from scipy.spatial.transform import Rotation

from ratmotion.geometry import sweep3d
from ratmotion.geometry.hulls import split_uniform
from ratmotion.geometry.solids import solid_from_mesh, solid_from_primitive
from ratmotion.geometry.sweep3d import (convex_cover, hull_manifold, piece_fillers, swept_volume,
                                        write_mesh)
from ratmotion.errors import InvalidInputError
from ratmotion.motions.spatial import interpolate_spatial


translation, rotation_bezier = common.translation, common.rotation_bezier


def matrices(breaks, ctrl, t):
    """Poses of a one-segment Bezier motion at t (Bernstein sum, then dehomogenized)."""
    k = ctrl.shape[1] - 1
    B = np.array([[comb(k, j) * x**j * (1 - x) ** (k - j) for j in range(k + 1)] for x in t])
    M = np.einsum("tj,jab->tab", B, ctrl[0])
    return M / M[:, :1, :1]


def _manifold(mesh):
    return manifold3d.Manifold(manifold3d.Mesh64(
        vert_properties=np.ascontiguousarray(mesh.vertices, float),
        tri_verts=np.ascontiguousarray(mesh.faces, np.uint64)))


def _union(ms):
    return manifold3d.Manifold.batch_boolean(ms, manifold3d.OpType.Add)


def _placed(mesh, M):
    return trimesh.Trimesh(np.asarray(mesh.vertices) @ M[1:, 1:].T + M[1:, 0], mesh.faces,
                           process=False)


def _grown_union(mesh, Ms_fine, every):
    """Union of the mesh at Ms_fine[::every], each grown by a cube of half-side delta, the
    largest displacement of a vertex from its nearest sample (cube >= ball: the union contains
    the volume swept over the fine times, and between them up to the 5 % slack)."""
    v = np.asarray(mesh.vertices, float)
    pts = np.einsum("tij,vj->tvi", Ms_fine[:, 1:, 1:], v) + Ms_fine[:, None, 1:, 0]
    idx = np.arange(len(Ms_fine))
    nearest = np.clip(np.round(idx / every) * every, 0, len(Ms_fine) - 1).astype(int)
    delta = np.linalg.norm(pts - pts[nearest], axis=2).max() * 1.05 + 1e-9
    cube = _manifold(trimesh.creation.box(extents=[2 * delta] * 3))
    return _union([_manifold(_placed(mesh, M)).minkowski_sum(cube) for M in Ms_fine[::every]])


def _plain_union(mesh, Ms):
    return _union([_manifold(_placed(mesh, M)) for M in Ms])


def test_translated_box_exact():
    sv = swept_volume(translation([0, 0, 0], [2, 0, 0]), solid_from_primitive("box", extents=[1, 1, 1]))
    assert sv.lower <= 3.0 + 1e-9 <= sv.upper + 2e-9
    assert sv.gap <= 1e-9 and sv.converged and sv.stop_reason == "" and sv.reason == ""
    assert sv.upper_mesh.is_watertight and sv.lower_mesh.is_watertight


def test_diagonal_translation_of_a_box_converges_at_once():
    # sampled positions alone leave a staircase (first-order gap); the filler is exact
    box = solid_from_primitive("box", extents=[0.2, 0.2, 0.2])
    sv = swept_volume(translation([0, 0, 0], [3, 2, 1]), box, rel_gap=1e-6, max_level=0,
                      max_samples=3)
    d = np.array([3.0, 2.0, 1.0])
    exact = 0.2**3 + 0.2**2 * np.abs(d).sum()  # box + |d_i| times the face area across axis i
    assert sv.lower <= exact + 1e-9 and exact <= sv.upper + 1e-9
    assert sv.gap <= 1e-6 and sv.fillers == 1


def test_sphere_along_a_segment_brackets_the_capsule():
    r = 0.5
    sv = swept_volume(translation([0, 0, 0], [2, 0, 0]), solid_from_primitive("sphere", radius=r),
                      rel_gap=0.05, resolution=2)
    exact = 4 / 3 * np.pi * r**3 + np.pi * r**2 * 2
    assert sv.lower <= exact <= sv.upper
    assert sv.gap <= 0.05 and sv.converged


def test_thin_fast_capsule_converges_through_fillers():
    # a 6 mm capsule over 20 units: positions alone would need thousands of samples
    cap = solid_from_primitive("capsule", radius=0.002, height=0.002,
                               pose=[0, 0, 0, 0, np.sqrt(0.5), 0, np.sqrt(0.5)])
    sv = swept_volume(translation([-10, 0, 0], [10, 0, 0]), cap, rel_gap=0.01)
    exact = np.pi * 0.002**2 * 20.002 + 4 / 3 * np.pi * 0.002**3
    assert sv.lower <= exact <= sv.upper
    assert sv.converged and sv.gap <= 0.01 and sv.seconds < 10


def _turning_rod():
    s = np.sqrt(0.5)
    motion = rotation_bezier([0, 0, 0, 1], [0, 0, s, s], shift=(0.3, 0, 0))
    ext = np.array([2.0, 0.2, 0.2])
    return motion, ext, solid_from_primitive("box", extents=ext)


def test_turning_rod_brackets_sampled_unions_and_converges():
    motion, ext, rod = _turning_rod()
    gaps = []
    for level in range(0, 4):
        sv = swept_volume(motion, rod, rel_gap=1e-6, max_level=level, max_samples=2 * 2**level + 1)
        gaps.append(sv.gap)
        assert sv.stop_reason in ("levels", "samples") and f"{sv.gap:.3g}" in sv.reason
    assert all(b <= a + 1e-9 for a, b in zip(gaps, gaps[1:]))
    assert gaps[-1] < 0.1 and gaps[-1] < gaps[0] / 4
    box = trimesh.creation.box(extents=ext)
    fine = matrices(*motion, np.linspace(0, 1, 161))
    assert _plain_union(box, fine).volume() <= sv.upper + 1e-9
    assert sv.lower <= _grown_union(box, fine, every=8).volume() + 1e-9


def test_spatial_motion_box_brackets():
    rng = np.random.default_rng(2)
    poses = np.c_[rng.uniform(-1, 1, (3, 3)), Rotation.random(3, random_state=rng).as_quat()]
    motion = interpolate_spatial(poses).motion
    ext = np.array([0.5, 0.3, 0.2])
    sv = swept_volume(motion, solid_from_primitive("box", extents=ext), rel_gap=0.03)
    box = trimesh.creation.box(extents=ext)
    fine = motion.matrices(np.linspace(0, 1, 201))
    assert _plain_union(box, fine).volume() <= sv.upper + 1e-9
    assert sv.lower <= _grown_union(box, fine, every=5).volume() + 1e-9
    assert sv.converged and sv.gap <= 0.03


def _filler_excess(motion, body_mesh, levels=3):
    """Volume of the fillers outside the grown union of dense samples (0 when sound)."""
    breaks, C = motion
    ctrl = split_uniform(C, levels).reshape(-1, *C.shape[1:])
    v = np.asarray(body_mesh.vertices, float)
    scale = float(np.abs(C[..., 1:, 0] / C[..., :1, :1][..., 0]).max()) + np.ptp(v, axis=0).max()
    fillers = piece_fillers(ctrl, v, scale)
    if not fillers:
        return 0.0, 0.0
    F = _union([manifold3d.Manifold.hull_points(f) for f in fillers])
    G = _grown_union(body_mesh, matrices(breaks, C, np.linspace(0, 1, 1601)), every=4)
    return (F - G).volume(), F.volume()


def test_fillers_lie_in_the_swept_volume_and_a_dropped_margin_is_caught(monkeypatch):
    # a box turning by 60 degrees about z while moving along x: the fillers must shrink
    q1 = np.array([0, 0, np.sin(np.pi / 6), np.cos(np.pi / 6)])
    breaks, C = rotation_bezier([0, 0, 0, 1], q1)
    C = C.copy()
    C[0, :, 1:, 0] = C[0, :, :1, 0] * np.array([[0.0, 0, 0], [0.6, 0, 0], [1.2, 0.2, 0]])
    motion = (breaks, C)
    box = trimesh.creation.box(extents=[0.4, 0.3, 0.2])
    for levels in (3, 4):
        excess, total = _filler_excess(motion, box, levels)
        assert total > 0 and excess <= 1e-9 * total
    # mutation: without the deviation margin the fillers leave the swept volume
    real = sweep3d._filler_bounds
    monkeypatch.setattr(sweep3d, "_filler_bounds", lambda *a: (0 * real(*a)[0], real(*a)[1]))
    excess, total = _filler_excess(motion, box, 2)
    assert excess > 1e-3 * total


def test_shrunk_outer_cover_is_caught(monkeypatch):
    # mutation: covers 2 % too small about their centre; the sampled union leaves the outer bound
    motion, ext, rod = _turning_rod()
    real = sweep3d.convex_cover

    def shrunk(body, **kw):
        return [p.mean(axis=0) + 0.98 * (p - p.mean(axis=0)) for p in real(body, **kw)]

    monkeypatch.setattr(sweep3d, "convex_cover", shrunk)
    plain = _plain_union(trimesh.creation.box(extents=ext), matrices(*motion, np.linspace(0, 1, 161)))
    try:  # either the oracle or the module's own bracket check catches it
        caught = plain.volume() > swept_volume(motion, rod, rel_gap=1e-6, max_level=5,
                                               max_samples=17).upper
    except InvalidInputError as error:
        caught = "fell below" in str(error)
    assert caught


def test_nonconvex_body_brackets_and_its_cover():
    mesh = trimesh.creation.torus(0.5, 0.15, 12, 8)
    ring = solid_from_mesh(mesh)
    parts = convex_cover(ring, max_parts=24)
    assert 1 < len(parts) <= 24
    hulls = _union([manifold3d.Manifold.hull_points(p) for p in parts])
    body = _manifold(mesh)
    assert (body - hulls).volume() <= 1e-9 * body.volume()
    motion = (np.array([0.0, 1.0]), rotation_bezier([0, 0, 0, 1], [0, 0, 0.2, 1],
                                                      shift=(0.1, 0, 0))[1])
    motion[1][0, :, 1:, 0] += motion[1][0, :, :1, 0] * np.array([[0, 0, 0], [0.3, 0.1, 0], [0.6, 0.2, 0]])
    sv = swept_volume(motion, ring, rel_gap=0.02, max_level=3, max_samples=65)
    fine = matrices(*motion, np.linspace(0, 1, 65))
    assert _plain_union(mesh, fine[::2]).volume() <= sv.upper + 1e-9
    assert sv.lower <= _grown_union(mesh, fine, every=4).volume() + 1e-9
    assert sv.lower <= sv.upper and sv.fillers == 0


def test_covers_are_kept_per_body_geometry():
    """A cover is computed once per body geometry: the same (or an equal) body gets the same
    read-only arrays, a body moved by 0.1 gets its own cover, which still covers it."""
    mesh = trimesh.creation.torus(0.5, 0.15, 12, 8)
    first = convex_cover(solid_from_mesh(mesh), max_parts=12)
    again = convex_cover(solid_from_mesh(mesh.copy()), max_parts=12)
    assert all(a is b for a, b in zip(first, again)) and not first[0].flags.writeable
    moved = mesh.copy()
    moved.apply_translation([0.1, 0, 0])
    other = convex_cover(solid_from_mesh(moved), max_parts=12)
    assert not any(a is b for a, b in zip(first, other))
    hulls = _union([manifold3d.Manifold.hull_points(p) for p in other])
    body = _manifold(moved)
    assert (body - hulls).volume() <= 1e-9 * body.volume()


def test_hulls_keep_thin_slabs_far_from_the_origin():
    # a 1e-4 thick slab of points at 100 from the origin: Qhull's volume in double precision
    from scipy.spatial import ConvexHull

    rng = np.random.default_rng(7)
    for _ in range(20):
        P = rng.normal(size=(120, 3)) * [3.0, 2.0, 1e-4] + rng.uniform(-100, 100, 3)
        m = hull_manifold(P)
        assert m.volume() == pytest.approx(ConvexHull(P).volume, rel=1e-9)
        assert mesh_is_closed(m)
    assert hull_manifold(np.c_[rng.normal(size=(9, 2)), np.zeros(9)]).is_empty()


def mesh_is_closed(m):
    return sweep3d.mesh_from_manifold(m).is_watertight


def test_l_shaped_body_cover_is_exact():
    a = trimesh.creation.box(extents=[0.8, 0.2, 0.2])
    b = trimesh.creation.box(extents=[0.2, 0.8, 0.2])
    b.apply_translation([-0.3, 0.3, 0])
    L = _manifold(a) + _manifold(b)
    m = L.to_mesh64()
    mesh = trimesh.Trimesh(np.asarray(m.vert_properties)[:, :3], np.asarray(m.tri_verts), process=False)
    parts = convex_cover(solid_from_mesh(mesh))
    hv = sum(manifold3d.Manifold.hull_points(p).volume() for p in parts)
    assert len(parts) <= 4 and hv == pytest.approx(L.volume(), rel=1e-9)


def test_stops_with_a_reason():
    motion, ext, rod = _turning_rod()
    sv = swept_volume(motion, rod, rel_gap=1e-6, max_level=1, max_samples=5)
    assert not sv.converged and sv.stop_reason in ("levels", "samples")
    assert sv.reason.startswith(f"reached gap {sv.gap:.3g}") and "max_" in sv.reason
    assert sv.lower <= sv.upper


def test_time_budget_stops_with_the_gap_reached():
    motion, ext, rod = _turning_rod()
    sv = swept_volume(motion, rod, rel_gap=1e-6, time_limit=1e-3)
    assert not sv.converged and sv.stop_reason == "time" and "time budget of 0.001 s" in sv.reason
    assert sv.reason.startswith(f"reached gap {sv.gap:.3g} (requested 1e-06) at level 2")
    assert sv.lower <= sv.upper


def test_non_watertight_body_and_bad_options():
    soup = trimesh.creation.box(extents=[1, 1, 1])
    soup = trimesh.Trimesh(soup.vertices, soup.faces[:-2], process=False)
    with pytest.raises(InvalidInputError, match="watertight"):
        swept_volume(translation([0, 0, 0], [1, 0, 0]), solid_from_mesh(soup))
    ball = solid_from_primitive("sphere", radius=1)
    with pytest.raises(InvalidInputError, match="rel_gap"):
        swept_volume(translation([0, 0, 0], [1, 0, 0]), ball, rel_gap=0)
    with pytest.raises(InvalidInputError, match="time_limit"):
        swept_volume(translation([0, 0, 0], [1, 0, 0]), ball, time_limit=0)
    with pytest.warns(DeprecationWarning, match="max_seconds"), pytest.raises(InvalidInputError, match="max_seconds"):
        swept_volume(translation([0, 0, 0], [1, 0, 0]), ball, max_seconds=0)
    with pytest.raises(InvalidInputError, match="samples_per_piece"):
        swept_volume(translation([0, 0, 0], [1, 0, 0]), ball, samples_per_piece=0)


@pytest.mark.parametrize("suffix", [".stl", ".glb"])
def test_write_mesh_round_trip(tmp_path, suffix):
    sv = swept_volume(translation([0, 0, 0], [1, 0, 0]), solid_from_primitive("box", extents=[1, 1, 1]))
    p = tmp_path / f"sweep{suffix}"
    write_mesh(sv.upper_mesh, p)
    back = trimesh.load(p, force="mesh")
    assert back.is_watertight
    assert back.volume == pytest.approx(sv.upper, rel=1e-6)
    with pytest.raises(InvalidInputError, match="format"):
        write_mesh(sv.upper_mesh, tmp_path / "x.txt")
