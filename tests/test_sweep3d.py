"""Tests of ratmotion.geometry.sweep3d: two-sided swept-volume bounds.

Oracles: closed-form swept volumes (translated box and sphere), and unions computed here with
manifold3d of (a) the body at N samples (inside the swept volume: <= upper) and (b) the body
at N samples grown by the largest point displacement between samples (contains the swept
volume: >= lower).
"""

from __future__ import annotations

import manifold3d
import common
import numpy as np
import pytest
import trimesh
from scipy.spatial.transform import Rotation

from ratmotion.geometry.solids import solid_from_mesh, solid_from_primitive
from ratmotion.geometry.sweep3d import swept_volume, write_mesh
from ratmotion.motions.errors import InvalidInputError
from ratmotion.motions.spatial import interpolate_spatial


translation, _h, rotation_bezier = common.translation, common.quaternion_h, common.rotation_bezier


def matrices(breaks, ctrl, t):
    from math import comb

    k = ctrl.shape[1] - 1
    B = np.array([[comb(k, j) * x**j * (1 - x) ** (k - j) for j in range(k + 1)] for x in t])
    M = np.einsum("tj,jab->tab", B, ctrl[0])
    return M / M[:, :1, :1]


def _union_volume(meshes):
    ms = [manifold3d.Manifold(manifold3d.Mesh64(
        vert_properties=np.ascontiguousarray(m.vertices, float),
        tri_verts=np.ascontiguousarray(m.faces, np.uint64))) for m in meshes]
    return manifold3d.Manifold.batch_boolean(ms, manifold3d.OpType.Add).volume()


def _placed(mesh, M):
    return trimesh.Trimesh(np.asarray(mesh.vertices) @ M[1:, 1:].T + M[1:, 0], mesh.faces,
                           process=False)


def _bracket(Ms_fine, box_extents, every):
    """Volumes of the union of a box body at the samples Ms_fine[::every] (plain) and grown by
    the largest vertex displacement from the nearest sample (box extents + 2 delta contains
    box + ball(delta))."""
    corners = np.array([[i, j, k] for i in (-1, 1) for j in (-1, 1) for k in (-1, 1)]) * box_extents / 2
    pts = np.einsum("tij,vj->tvi", Ms_fine[:, 1:, 1:], corners) + Ms_fine[:, None, 1:, 0]
    idx = np.arange(len(Ms_fine))
    nearest = np.clip(np.round(idx / every) * every, 0, len(Ms_fine) - 1).astype(int)
    delta = np.linalg.norm(pts - pts[nearest], axis=2).max() * 1.05 + 1e-9
    samples = Ms_fine[::every]
    plain = _union_volume([_placed(trimesh.creation.box(extents=box_extents), M) for M in samples])
    grown = _union_volume([_placed(trimesh.creation.box(extents=box_extents + 2 * delta), M)
                           for M in samples])
    return plain, grown


def test_translated_box_exact():
    sv = swept_volume(translation([0, 0, 0], [2, 0, 0]), solid_from_primitive("box", extents=[1, 1, 1]))
    assert sv.lower <= 3.0 + 1e-9 <= sv.upper + 2e-9
    assert sv.gap <= 1e-9 and sv.converged
    assert sv.upper_mesh.is_watertight and sv.lower_mesh.is_watertight


def test_translated_sphere_brackets_closed_form():
    r = 0.5
    sv = swept_volume(translation([0, 0, 0], [2, 0, 0]), solid_from_primitive("sphere", radius=r),
                      rel_gap=0.05, resolution=2)
    exact = 4 / 3 * np.pi * r**3 + np.pi * r**2 * 2
    assert sv.lower <= exact <= sv.upper
    assert sv.gap <= 0.05


def test_turning_rod_brackets_sampled_unions_and_converges():
    s = np.sqrt(0.5)
    motion = rotation_bezier([0, 0, 0, 1], [0, 0, s, s], shift=(0.3, 0, 0))
    ext = np.array([2.0, 0.2, 0.2])
    rod = solid_from_primitive("box", extents=ext)
    gaps = []
    for level in range(0, 5):
        sv = swept_volume(motion, rod, rel_gap=1e-6, max_level=level)
        gaps.append(sv.gap)
    assert all(b <= a + 1e-9 for a, b in zip(gaps, gaps[1:]))
    assert gaps[-1] < 0.05 and gaps[-1] < gaps[0] / 4
    fine = matrices(*motion, np.linspace(0, 1, 161))
    plain, grown = _bracket(fine, ext, every=8)
    assert plain <= sv.upper + 1e-9
    assert sv.lower <= grown + 1e-9


def test_spatial_motion_box_brackets():
    rng = np.random.default_rng(2)
    poses = np.c_[rng.uniform(-1, 1, (3, 3)), Rotation.random(3, random_state=rng).as_quat()]
    motion = interpolate_spatial(poses)
    ext = np.array([0.5, 0.3, 0.2])
    sv = swept_volume(motion, solid_from_primitive("box", extents=ext), rel_gap=0.03, max_level=6)
    assert sv.lower <= sv.upper
    fine = motion.matrices(np.linspace(0, 1, 201))
    plain, grown = _bracket(fine, ext, every=10)
    assert plain <= sv.upper + 1e-9 and sv.lower <= grown + 1e-9
    assert sv.converged and sv.gap <= 0.03


def test_nonconvex_body_brackets():
    ring = solid_from_mesh(trimesh.creation.torus(0.5, 0.15, 10, 6))
    motion = translation([0, 0, 0], [0.6, 0.2, 0])
    sv = swept_volume(motion, ring, rel_gap=1e-3, max_level=2)
    ts = np.linspace(0, 1, 33)
    plain = _union_volume([_placed(ring.mesh, M) for M in matrices(*motion, ts)])
    assert plain <= sv.upper + 1e-9
    assert sv.lower <= sv.upper
    # lower is itself a union of placements: no more than the union of (far) more samples
    fine = _union_volume([_placed(ring.mesh, M) for M in matrices(*motion, np.linspace(0, 1, 65))])
    assert sv.lower <= fine + 1e-9


def test_non_watertight_body_and_bad_options():
    soup = trimesh.creation.box(extents=[1, 1, 1])
    soup = trimesh.Trimesh(soup.vertices, soup.faces[:-2], process=False)
    with pytest.raises(InvalidInputError, match="watertight"):
        swept_volume(translation([0, 0, 0], [1, 0, 0]), solid_from_mesh(soup))
    with pytest.raises(InvalidInputError, match="rel_gap"):
        swept_volume(translation([0, 0, 0], [1, 0, 0]), solid_from_primitive("sphere", radius=1),
                     rel_gap=0)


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
