"""The python-fcl objects of solids: the exact fcl geometry of a
:class:`~ratmotion.geometry.solids.Solid` (fcl's own primitives, ``fcl.Convex`` of a convex
mesh's hull, a BVH triangle soup of any other mesh) and fcl transforms, in the world or in a
scaled frame ``x -> (x - c0) / k``.

python-fcl idioms (flat face lists, transforms of rotation matrices, result objects that
accumulate) stay here and in the two modules that query fcl:
:mod:`~ratmotion.geometry.exact_scene` (collisions and distances of placed bodies) and
:mod:`~ratmotion.geometry.convex_parts` (tetrahedra against a surface, for volume covers).
Frames: weight-first 4x4 matrices ``[[1, 0], [t, R]]`` (CONTRIBUTING.md).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import fcl
import numpy as np
from numpy.typing import NDArray

from ratmotion.errors import InvalidInputError
from ratmotion.geometry.solids import Solid

if TYPE_CHECKING:
    import trimesh

__all__ = ["fcl_geometry", "fcl_transform"]


def _bvh(mesh: "trimesh.Trimesh | Solid", vertices: NDArray | None = None) -> fcl.BVHModel:
    """fcl's BVH of the triangles of a mesh (or a Solid's ``vertices`` and ``faces``; with
    ``vertices``, those in place of the mesh's), zero-area ones left out (fcl's distance to a
    degenerate triangle is 0 wherever it lies; a triangle without area adds nothing to a
    surface)."""
    v = np.ascontiguousarray(mesh.vertices if vertices is None else vertices, dtype=float)
    f = np.asarray(mesh.faces, np.int64)
    if len(f) == 0 or f.min() < 0 or f.max() >= len(v):  # an empty or bad BVH segfaults
        raise InvalidInputError("mesh: no triangles or face index out of range")
    e1, e2 = v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]]
    area2 = np.linalg.norm(np.cross(e1, e2), axis=1)
    f = f[area2 > 1e-12 * np.linalg.norm(e1, axis=1) * np.linalg.norm(e2, axis=1)]
    if len(f) == 0:
        raise InvalidInputError("mesh: every triangle has zero area")
    b = fcl.BVHModel()
    b.beginModel(len(f), len(v))
    b.addSubModel(v, f)
    b.endModel()
    return b


def _convex(points: NDArray) -> fcl.Convex:
    """``fcl.Convex`` from raw points (no faces: fcl's GJK support function scans all vertices, faces are unused)."""
    p = np.ascontiguousarray(points, dtype=float).reshape(-1, 3)
    return fcl.Convex(p, 0, [])


def fcl_transform(m: NDArray) -> fcl.Transform:
    """fcl transform of a weight-1 weight-first 4x4 rigid matrix."""
    return fcl.Transform(np.ascontiguousarray(m[1:, 1:]), np.ascontiguousarray(m[1:, 0]))


def fcl_geometry(s: Solid) -> tuple[object, NDArray[np.float64]]:
    """The exact fcl geometry of ``s`` and its placement (4x4, weight-first).

    Primitives use fcl's own shapes at the solid's pose; convex meshes an ``fcl.Convex`` of
    their hull vertices; other meshes a BVH (triangle soup; containment separately).
    """
    return _frame_geometry(s, np.zeros(3), 1.0)


def _frame_geometry(s: Solid, c0: NDArray, k: float) -> tuple[object, NDArray[np.float64]]:
    """:func:`fcl_geometry` of ``s`` in the frame ``x -> (x - c0) / k`` (``k`` a power of two,
    so the sizes scale exactly): fcl's tolerances are absolute, and at scales far from 1 its
    contacts were off by a fifth of a radius."""
    p = s.params
    pose = np.array(s.pose, dtype=float)
    pose[1:, 0] = (pose[1:, 0] - c0) / k
    if s.kind == "box":
        return fcl.Box(*(np.asarray(p["extents"], float) / k)), pose
    if s.kind == "sphere":
        return fcl.Sphere(p["radius"] / k), pose
    if s.kind == "cylinder":
        return fcl.Cylinder(p["radius"] / k, p["height"] / k), pose
    if s.kind == "capsule":
        return fcl.Capsule(p["radius"] / k, p["height"] / k), pose
    if s.convex:
        return _convex((np.asarray(s.core, float) - c0) / k), np.eye(4)
    return _bvh(s, (s.vertices - c0) / k), np.eye(4)


def _frame_object_args(s: Solid, c0: NDArray, k: float) -> tuple[object, object]:
    """``(geometry, transform)`` of :func:`_frame_geometry` for ``fcl.CollisionObject``."""
    geom, pose = _frame_geometry(s, c0, k)
    return geom, fcl_transform(pose)
