"""Spatial bodies and obstacles: the :class:`Solid` value object and its constructors (from
trimesh meshes, primitives and the plain fields of a scene shape), poses and mesh files.

A :class:`Solid` is a body or an obstacle in its own frame (an obstacle's frame is the world).
It carries three descriptions of the same set, each used where it is safe:

- ``mesh``: a trimesh mesh *inscribed* in the shape (trimesh primitives put their vertices on
  the surface), for pictures, volumes and inner bounds; ``vertices`` and ``faces`` are the
  solid's own read-only copy of it, which every check reads (a Solid is a snapshot: changing
  ``mesh`` in place, or the mesh it was made from, changes no check);
- ``core`` and ``rounding``: a point set whose convex hull grown by the ball of radius
  ``rounding`` *contains* the shape (circumscribing polygons for cylinders, centre + radius
  for spheres, cap centres + radius for capsules).  Affine control positions map the hull of
  ``core`` onto the hull of the mapped points (Wagner, Remark 3), so the hulls of the mapped
  ``core`` grown by ``rounding`` bound the swept set;
- the exact python-fcl geometry (:func:`~ratmotion.geometry.fcl_objects.fcl_geometry`): fcl's
  own primitives for boxes, spheres, cylinders and capsules, ``fcl.Convex`` for convex meshes
  and a BVH (a triangle soup) for other meshes.

A mesh is a solid (inside counts) or a surface (a triangle soup), chosen per mesh
(``solid_from_mesh(mesh, solid=...)``, the scene key ``solid = true | false``; by default a
solid when it is closed and consistently oriented, else a surface with a
:class:`~ratmotion.errors.SceneWarning`); primitives are solids.  What that means, and when a
mesh is convex, is :mod:`~ratmotion.geometry.mesh_semantics` (imported here).  On this module:
:mod:`~ratmotion.geometry.fcl_objects` (the fcl geometries), then
:mod:`~ratmotion.geometry.convex_parts` (part hierarchies, the obstacle field) and
:mod:`~ratmotion.geometry.exact_scene` (exact pose tests).

Frames: poses are ``[x, y, z, qx, qy, qz, qw]`` (scalar last, as scipy), matrices are
weight-first 4x4 affine maps ``[[1, 0], [t, R]]`` so that ``M @ (1, x, y, z)`` is the image of
a body point (CONTRIBUTING.md).
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import Sequence

import numpy as np
import trimesh
from numpy.typing import ArrayLike, NDArray
from scipy.spatial import ConvexHull

from ratmotion.errors import InvalidInputError, SceneWarning
from ratmotion.geometry.mesh_semantics import (
    VolumeTest,
    _edge_counts,
    closure_problem,
    component_points,
    strictly_convex,
)
from ratmotion.motions.quaternion import quaternion_to_matrix

__all__ = [
    "Solid",
    "pose_matrix",
    "load_mesh",
    "solid_from_mesh",
    "as_solid",
    "solid_from_primitive",
    "solids_from_primitives",
    "solid_from_params",
    "solid_boxes",
]

_KINDS = ("mesh", "box", "sphere", "cylinder", "capsule")
#: Sections of the circumscribing polygon of cylinders (inradius = radius).
_CYL_SECTIONS = 24


# ---------------------------------------------------------------------------------------------
# poses and meshes


def pose_matrix(pose: ArrayLike | None, name: str = "pose") -> NDArray[np.float64]:
    """Weight-first 4x4 matrix ``[[1, 0], [t, R]]`` of a pose ``[x, y, z, qx, qy, qz, qw]``.

    The quaternion must be finite and within 1e-6 of unit length (it is then normalized);
    ``None`` gives the identity.
    """
    m = np.eye(4)
    if pose is None:
        return m
    p = np.asarray(pose, dtype=float)
    if p.shape != (7,) or not np.all(np.isfinite(p)):
        raise InvalidInputError(f"{name}: expected 7 finite numbers [x, y, z, qx, qy, qz, qw]")
    q = p[3:]
    nq = float(np.linalg.norm(q))
    if abs(nq - 1.0) > 1e-6:
        raise InvalidInputError(f"{name}: quaternion has norm {nq:.9g}, expected 1")
    m[1:, 0] = p[:3]
    m[1:, 1:] = quaternion_to_matrix(q, name)
    return m


def _apply(m: NDArray, pts: NDArray) -> NDArray:
    """Apply the weight-first affine 4x4 ``m`` (weight 1) to points (..., 3)."""
    return pts @ m[1:, 1:].T + m[1:, 0]


def load_mesh(path: str | Path, name: str = "mesh") -> trimesh.Trimesh:
    """Load one triangle mesh from any file trimesh reads (STL, OBJ, PLY, GLB, OFF, ...).

    Raises :class:`InvalidInputError` naming ``name`` and the path when the file is missing,
    unreadable or holds no triangles.
    """
    p = Path(path)
    if not p.is_file():
        raise InvalidInputError(f"{name}: mesh file {str(p)!r} does not exist")
    try:
        mesh = trimesh.load(str(p), force="mesh")
    except Exception as exc:  # trimesh raises many unrelated types for bad files
        raise InvalidInputError(f"{name}: cannot read mesh {str(p)!r}: {exc}") from None
    if not isinstance(mesh, trimesh.Trimesh) or len(mesh.faces) == 0:
        raise InvalidInputError(f"{name}: mesh file {str(p)!r} holds no triangles")
    if not np.all(np.isfinite(mesh.vertices)):
        raise InvalidInputError(f"{name}: mesh file {str(p)!r} has non-finite vertices")
    return mesh


def _hull_vertices(pts: NDArray) -> NDArray:
    """The vertices of the convex hull of ``pts`` (all unique points if degenerate)."""
    u = np.unique(np.asarray(pts, float).reshape(-1, 3), axis=0)
    if len(u) <= 4:
        return u
    try:
        return u[ConvexHull(u).vertices]
    except Exception:  # qhull: flat or collinear sets keep every point (still a valid cover)
        return u


# ---------------------------------------------------------------------------------------------
# Solid


@dataclass(frozen=True, eq=False)
class Solid:
    """A spatial shape, already placed by its pose.

    Attributes
    ----------
    kind : str
        ``"mesh"``, ``"box"``, ``"sphere"``, ``"cylinder"`` or ``"capsule"``.
    mesh : trimesh.Trimesh
        Inscribed triangle mesh (primitives) or the mesh itself, in the placed frame.
    core : (m, 3) float
        Points whose convex hull grown by ``rounding`` contains the (convex) shape; for a
        non-convex mesh, the vertices of its convex hull.
    rounding : float
        Radius of the ball added to ``hull(core)``.
    convex : bool
        Whether the shape is convex (primitives; solid meshes that pass
        :func:`~ratmotion.geometry.mesh_semantics.strictly_convex`): its hull is then its
        exact geometry.
    watertight : bool
        Whether ``mesh`` is closed (every edge in exactly two triangles; primitives are).
    pose : (4, 4) float
        The placement, weight-first (identity when none was given).
    params : dict
        ``extents`` (box), ``radius``, ``height`` for primitives.
    is_solid : bool
        The semantics (:mod:`~ratmotion.geometry.mesh_semantics`): True, inside counts
        (primitives, closed consistently oriented meshes by default); False, a surface (a
        triangle soup).
    parts : (k, 3) float
        A point of every connected part of the shape (mesh vertices; a primitive's centre),
        for containment tests.
    vertices, faces : (n, 3) float, (m, 3) int
        Read-only copies of ``mesh``'s arrays taken when the Solid is made: the geometry every
        check uses (``triangles`` is ``vertices[faces]``).
    """

    kind: str
    mesh: trimesh.Trimesh
    core: NDArray[np.float64]
    rounding: float
    convex: bool
    watertight: bool
    pose: NDArray[np.float64]
    params: dict = field(default_factory=dict)
    is_solid: bool = True
    parts: NDArray[np.float64] | None = None
    vertices: NDArray[np.float64] = field(init=False, repr=False)
    faces: NDArray[np.int64] = field(init=False, repr=False)

    def __post_init__(self) -> None:
        for name in ("core", "pose"):
            a = np.array(getattr(self, name), dtype=float)
            a.setflags(write=False)
            object.__setattr__(self, name, a)
        v = np.array(self.mesh.vertices, dtype=float)
        f = np.array(self.mesh.faces, dtype=np.int64)
        if self.parts is None:
            parts = component_points(v, f) if self.kind == "mesh" else self.pose[1:, 0][None]
        else:
            parts = np.array(self.parts, dtype=float).reshape(-1, 3)
        for name, a in (("vertices", v), ("faces", f), ("parts", parts)):
            a.setflags(write=False)
            object.__setattr__(self, name, a)
        object.__setattr__(self, "is_solid", bool(self.is_solid))
        params = {}
        for key, value in self.params.items():
            if isinstance(value, np.ndarray):
                value = value.copy()
                value.setflags(write=False)
            params[key] = value
        object.__setattr__(self, "params", params)

    def __getstate__(self) -> dict:
        """The fields and the content key (:func:`~ratmotion.geometry.prepared3d.body_key`);
        the volume test is rebuilt on first use."""
        state = dict(self.__dict__)
        state.pop("_volume_test", None)
        return state

    def __setstate__(self, state: dict) -> None:
        """Unpickled arrays are read-only again (a Solid is a snapshot)."""
        for key, value in state.items():
            if isinstance(value, np.ndarray):
                value.setflags(write=False)
            object.__setattr__(self, key, value)

    @property
    def triangles(self) -> NDArray[np.float64]:
        """(m, 3, 3) the triangles of :attr:`vertices` and :attr:`faces`."""
        return self.vertices[self.faces]

    def volume_test(self) -> "VolumeTest":
        """The :class:`~ratmotion.geometry.mesh_semantics.VolumeTest` of the triangles (built
        on first use and kept: the geometry is read-only)."""
        test = self.__dict__.get("_volume_test")
        if test is None:
            test = VolumeTest(self.triangles)
            object.__setattr__(self, "_volume_test", test)  # (frozen dataclass: not a field)
        return test

    @property
    def reference_point(self) -> NDArray[np.float64]:
        """A point of the shape (primitive centre or first mesh vertex); containment tests
        use :attr:`parts`, a point of every connected part."""
        if self.kind == "mesh":
            return self.vertices[0].copy()
        return self.pose[1:, 0].copy()

    @property
    def diameter(self) -> float:
        """An upper bound on the shape's diameter."""
        c = self.core
        return float(np.ptp(c, axis=0).max(initial=0.0) * np.sqrt(3) + 2 * self.rounding)

    @property
    def aabb(self) -> NDArray[np.float64]:
        """(2, 3) axis-aligned box containing the shape."""
        return np.array([self.core.min(0) - self.rounding, self.core.max(0) + self.rounding])


def _capsule_mesh(radius: float, height: float, subdivisions: int) -> trimesh.Trimesh:
    """Inscribed capsule mesh: the hull of two icospheres (vertices on the true surface);
    trimesh's own capsule loses watertightness for small radii."""
    ico = np.asarray(trimesh.creation.icosphere(subdivisions=subdivisions, radius=radius).vertices)
    h = height / 2
    return trimesh.convex.convex_hull(np.vstack([ico + [0, 0, h], ico - [0, 0, h]]))


def _check_positive(value, name: str) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise InvalidInputError(f"{name}: expected a positive number, got {value!r}") from None
    if not np.isfinite(v) or v <= 0:
        raise InvalidInputError(f"{name}: expected a positive number, got {value!r}")
    return v


def _surface_notice(label: str, reason: str) -> str:
    return (f"{label}: {reason}; treated as a surface (solid = false: a contact is a triangle "
            f"crossing, and a body wholly inside it touches nothing); give solid = false to "
            f"accept that, or close the mesh")


def solid_from_mesh(mesh: trimesh.Trimesh, pose: ArrayLike | None = None,
                    name: str = "mesh", *, solid: bool | None = None,
                    label: str | None = None) -> Solid:
    """A mesh shape, placed by ``pose``, with the semantics ``solid``
    (:mod:`~ratmotion.geometry.mesh_semantics`).

    Parameters
    ----------
    mesh : trimesh.Trimesh
        Copied: changing it later changes nothing of the Solid.
    pose : (7,) optional
        ``[x, y, z, qx, qy, qz, qw]``.
    name : str
        Names the shape in messages (``body``, ``obstacles[3]``).
    solid : bool or None
        True: a solid (inside counts); the mesh must be closed and consistently oriented.
        False: a surface (a triangle soup).  None (default): a solid when the mesh is closed
        and consistently oriented, else a surface with a
        :class:`~ratmotion.errors.SceneWarning` naming it.
    label : str, optional
        What messages call the mesh (default ``NAME.mesh``; scene files add the file name).

    Raises
    ------
    InvalidInputError
        No triangles, non-finite vertices, a face index out of range, only zero-area
        triangles, or ``solid=True`` for a mesh that cannot be a solid (naming why).
    """
    m = pose_matrix(pose, f"{name}.pose")
    if label is None:
        label = "mesh" if name == "mesh" else f"{name}.mesh"
    if solid is not None and not isinstance(solid, (bool, np.bool_)):
        raise InvalidInputError(f"{label}: solid: expected True, False or None, got {solid!r}")
    if len(mesh.faces) == 0 or len(mesh.vertices) == 0 or not np.all(np.isfinite(mesh.vertices)):
        raise InvalidInputError(f"{name}: mesh holds no triangles or has non-finite vertices")
    f = np.asarray(mesh.faces)
    if f.min() < 0 or f.max() >= len(mesh.vertices):
        raise InvalidInputError(f"{name}: mesh has a face index out of range")
    if not np.any(mesh.area_faces > 0):
        raise InvalidInputError(f"{name}: mesh: every triangle has zero area")
    mesh = mesh.copy()
    if pose is not None:
        t = np.eye(4)
        t[:3, :3] = m[1:, 1:]
        t[:3, 3] = m[1:, 0]
        mesh.apply_transform(t)
    v = np.asarray(mesh.vertices, dtype=float)
    f = np.asarray(mesh.faces, dtype=np.int64)
    watertight = bool(np.all(_edge_counts(f) == 2))
    reason = closure_problem(mesh)
    if solid is None:
        solid = reason is None
        if not solid:
            warnings.warn(_surface_notice(label, reason), SceneWarning, stacklevel=2)
    elif solid and reason is not None:
        raise InvalidInputError(f"{label}: solid = true, but {reason} (a solid needs a closed, "
                                f"consistently oriented mesh; give solid = false for a surface)")
    solid = bool(solid)
    try:
        hull = ConvexHull(v)
        core = v[hull.vertices]
    except Exception:  # qhull: flat or collinear sets keep every point (still a valid cover)
        hull, core = None, _hull_vertices(v)
    convex = solid and hull is not None and strictly_convex(v, f, hull)
    return Solid("mesh", mesh, core, 0.0, convex, watertight, m, {}, solid, component_points(v, f))


def as_solid(shape: "Solid | trimesh.Trimesh | trimesh.Scene", name: str = "body", *,
             obstacle: bool = False, solid: bool | None = None) -> Solid:
    """A :class:`Solid` (returned as it is), or a trimesh mesh as one (:func:`solid_from_mesh`
    with the semantics ``solid``; a ``trimesh.Scene`` is its meshes as one mesh, as
    :func:`load_mesh` loads files).  ``obstacle`` is accepted for callers that name the role;
    bodies and obstacles take the same meshes.

    Raises
    ------
    InvalidInputError
        Anything else (naming ``name`` and the type given), a mesh without triangles or with
        non-finite vertices, ``solid=True`` for a mesh that is not closed and consistently
        oriented, or ``solid`` given with a Solid of the other semantics.
    """
    if isinstance(shape, Solid):
        if solid is not None and bool(solid) != shape.is_solid:
            raise InvalidInputError(f"{name}: solid={solid!r}, but the Solid given is a "
                                    f"{'solid' if shape.is_solid else 'surface'} (make it with "
                                    f"solid_from_mesh(mesh, solid=...))")
        return shape
    if isinstance(shape, trimesh.Scene):
        if not shape.geometry:
            raise InvalidInputError(f"{name}: the trimesh.Scene holds no mesh")
        shape = shape.to_mesh() if hasattr(shape, "to_mesh") else shape.dump(concatenate=True)
    if not isinstance(shape, trimesh.Trimesh):
        raise InvalidInputError(f"{name}: expected a trimesh.Trimesh, a trimesh.Scene or a Solid, "
                                f"got {type(shape).__name__}")
    return solid_from_mesh(shape, name=name, solid=solid)


def solid_from_primitive(kind: str, *, extents: ArrayLike | None = None,
                         radius: float | None = None, height: float | None = None,
                         pose: ArrayLike | None = None, name: str = "shape",
                         sections: int = 32, subdivisions: int = 2) -> Solid:
    """A primitive solid: ``box`` (full side lengths ``extents``, centred), ``sphere``
    (``radius``), ``cylinder`` and ``capsule`` (``radius``, ``height`` along z; a capsule's
    height is the distance between its cap centres, as in trimesh), placed by ``pose``."""
    m = pose_matrix(pose, f"{name}.pose")
    if kind == "box":
        e = np.asarray(extents, dtype=float) if extents is not None else None
        if e is None or e.shape != (3,) or not np.all(np.isfinite(e)) or np.any(e <= 0):
            raise InvalidInputError(f"{name}.box: expected 3 positive side lengths")
        v, f = _unit_mesh("box", 0)
        v = v * e  # the unit cube [-1/2, 1/2]^3 scaled
        core = _CUBE_CORNERS * e / 2
        rounding, params = 0.0, {"extents": e.copy()}
    elif kind == "sphere":
        r = _check_positive(radius, f"{name}.sphere")
        v, f = _unit_mesh("sphere", subdivisions)
        v = v * r
        core, rounding, params = np.zeros((1, 3)), r, {"radius": r}
    elif kind == "cylinder":
        r = _check_positive(radius, f"{name}.cylinder.radius")
        h = _check_positive(height, f"{name}.cylinder.height")
        v, f = _unit_mesh("cylinder", sections)
        v = v * [r, r, h]
        a = 2 * np.pi * np.arange(_CYL_SECTIONS) / _CYL_SECTIONS
        rc = r / np.cos(np.pi / _CYL_SECTIONS)  # circumscribing polygon
        ring = np.c_[rc * np.cos(a), rc * np.sin(a)]
        core = np.vstack([np.c_[ring, np.full(len(a), -h / 2)], np.c_[ring, np.full(len(a), h / 2)]])
        rounding, params = 0.0, {"radius": r, "height": h}
    elif kind == "capsule":
        r = _check_positive(radius, f"{name}.capsule.radius")
        h = _check_positive(height, f"{name}.capsule.height")
        mesh = _capsule_mesh(r, h, subdivisions)
        v, f = np.asarray(mesh.vertices, float), np.asarray(mesh.faces)
        core = np.array([[0.0, 0.0, -h / 2], [0.0, 0.0, h / 2]])
        rounding, params = r, {"radius": r, "height": h}
    else:
        raise InvalidInputError(f"{name}: unknown primitive {kind!r} "
                                f"(expected one of box, sphere, cylinder, capsule)")
    mesh = trimesh.Trimesh(_apply(m, v), f, process=False)
    return Solid(kind, mesh, _apply(m, core), rounding, True, True, m, params)


def _rows(value: ArrayLike | None, n: int, width: int, name: str) -> NDArray[np.float64]:
    """``value`` as an (n, width) float array (a single row is repeated), refused with a
    message naming ``name`` unless every entry is finite and positive."""
    try:
        a = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise InvalidInputError(f"{name}: expected positive numbers, got {value!r}") from None
    shape = (width,) if width > 1 else ()
    if a.shape == shape:
        a = np.broadcast_to(a, (n,) + shape)
    if a.shape != (n,) + shape:
        raise InvalidInputError(f"{name}: expected shape {(n,) + shape} (or {shape}), got {a.shape}")
    bad = np.flatnonzero(~np.all((np.isfinite(a) & (a > 0)).reshape(len(a), -1), axis=1))
    if len(bad):
        raise InvalidInputError(f"{name}[{int(bad[0])}]: expected positive numbers, got {a[bad[0]]!r}")
    return a


def solids_from_primitives(kind: str, *, extents: ArrayLike | None = None,
                           radius: ArrayLike | None = None, height: ArrayLike | None = None,
                           poses: ArrayLike | None = None, name: str = "shapes",
                           sections: int = 32, subdivisions: int = 2) -> list[Solid]:
    """Many primitive solids of one kind at once: row i is the :class:`Solid` that
    :func:`solid_from_primitive` makes of ``kind`` with row i of ``extents`` (n, 3) (boxes),
    ``radius`` (n,) and ``height`` (n,) (a single value is used for every row) placed by
    ``poses[i]`` (n, 7) ``[x, y, z, qx, qy, qz, qw]`` (None: all at the origin).

    The inputs are checked, and the placement matrices built (:func:`pose_matrix`'s checks and
    :func:`~ratmotion.motions.quaternion.quaternion_to_matrix`, elementwise, so the very same
    numbers), in one array operation each; per solid only its mesh and its :class:`Solid`
    are made, with the same placement of the unit mesh as the one-at-a-time constructor, so
    the solids are equal field by field (and have the same content keys).  About a third of
    the time of :func:`solid_from_primitive` per box.  Capsules (one mesh per size) are made
    one by one.  Bad input raises :class:`~ratmotion.errors.InvalidInputError` naming the row
    (``name[i].pose``, ``name.extents[i]``, ...)."""
    if kind not in ("box", "sphere", "cylinder", "capsule"):
        raise InvalidInputError(f"{name}: unknown primitive {kind!r} "
                                f"(expected one of box, sphere, cylinder, capsule)")
    size = {"box": ("extents",), "sphere": ("radius",)}.get(kind, ("radius", "height"))
    given = {"extents": extents, "radius": radius, "height": height}
    for key in size:
        if given[key] is None:
            raise InvalidInputError(f"{name}.{key}: missing (needed for {kind})")
    if poses is not None:
        P = np.asarray(poses, dtype=float)
        if P.ndim != 2 or P.shape[1] != 7:
            raise InvalidInputError(f"{name}.poses: expected shape (n, 7) [x, y, z, qx, qy, qz, qw], "
                                    f"got {P.shape}")
        n = len(P)
    else:  # (the number of solids: that of the first size given per row)
        lead = [np.shape(given[key]) for key in size]
        rows = [sh[0] for key, sh in zip(size, lead) if len(sh) == (2 if key == "extents" else 1)]
        n = rows[0] if rows else 1
    dims = {key: _rows(given[key], n, 3 if key == "extents" else 1, f"{name}.{key}") for key in size}
    M = np.zeros((n, 4, 4))
    M[:, 0, 0] = 1.0
    if poses is None:
        M[:, 1:, 1:] = np.eye(3)
    else:
        bad = np.flatnonzero(~np.all(np.isfinite(P), axis=1))
        if len(bad):
            raise InvalidInputError(f"{name}[{int(bad[0])}].pose: expected 7 finite numbers "
                                    f"[x, y, z, qx, qy, qz, qw]")
        nq = np.linalg.norm(P[:, 3:], axis=1)
        bad = np.flatnonzero(np.abs(nq - 1.0) > 1e-6)
        if len(bad):
            raise InvalidInputError(f"{name}[{int(bad[0])}].pose: quaternion has norm "
                                    f"{float(nq[bad[0]]):.9g}, expected 1")
        M[:, 1:, 0] = P[:, :3]
        M[:, 1:, 1:] = quaternion_to_matrix(P[:, 3:], f"{name}.poses")
    if kind == "capsule":
        return [solid_from_primitive("capsule", radius=float(r), height=float(h), pose=None if poses is None else P[i],
                                     name=f"{name}[{i}]", subdivisions=subdivisions)
                for i, (r, h) in enumerate(zip(dims["radius"], dims["height"]))]
    out = []
    if kind == "box":
        v, f = _unit_mesh("box", 0)
        for i, e in enumerate(np.array(dims["extents"])):
            m = M[i]
            out.append(Solid("box", trimesh.Trimesh(_apply(m, v * e), f, process=False),
                             _apply(m, _CUBE_CORNERS * e / 2), 0.0, True, True, m, {"extents": e}))
    elif kind == "sphere":
        v, f = _unit_mesh("sphere", subdivisions)
        for i, r in enumerate(dims["radius"].tolist()):
            m = M[i]
            out.append(Solid("sphere", trimesh.Trimesh(_apply(m, v * r), f, process=False),
                             _apply(m, np.zeros((1, 3))), r, True, True, m, {"radius": r}))
    else:
        v, f = _unit_mesh("cylinder", sections)
        a = 2 * np.pi * np.arange(_CYL_SECTIONS) / _CYL_SECTIONS
        for i, (r, h) in enumerate(zip(dims["radius"].tolist(), dims["height"].tolist())):
            m = M[i]
            rc = r / np.cos(np.pi / _CYL_SECTIONS)
            ring = np.c_[rc * np.cos(a), rc * np.sin(a)]
            core = np.vstack([np.c_[ring, np.full(len(a), -h / 2)], np.c_[ring, np.full(len(a), h / 2)]])
            out.append(Solid("cylinder", trimesh.Trimesh(_apply(m, v * [r, r, h]), f, process=False),
                             _apply(m, core), 0.0, True, True, m, {"radius": r, "height": h}))
    return out


_CUBE_CORNERS = np.array([[i, j, k] for i in (-1, 1) for j in (-1, 1) for k in (-1, 1)], float)
_UNIT_MESHES: dict[tuple[str, int], tuple[NDArray[np.float64], NDArray[np.int64]]] = {}


def _unit_mesh(kind: str, detail: int) -> tuple[NDArray[np.float64], NDArray[np.int64]]:
    """Read-only (vertices, faces) of trimesh's unit primitive: the cube of side 1, the
    icosphere of radius 1 (``detail`` subdivisions), the cylinder of radius 1 and height 1
    (``detail`` sections), all centred; a primitive's mesh is this one scaled and placed, the
    mesh trimesh's own constructor gives for its size, without rebuilding it per solid."""
    key = (kind, int(detail))
    hit = _UNIT_MESHES.get(key)
    if hit is None:
        if kind == "box":
            mesh = trimesh.creation.box(extents=[1.0, 1.0, 1.0])
        elif kind == "sphere":
            mesh = trimesh.creation.icosphere(subdivisions=detail, radius=1.0)
        else:
            mesh = trimesh.creation.cylinder(radius=1.0, height=1.0, sections=detail)
        v = np.array(mesh.vertices, dtype=float)
        f = np.array(mesh.faces, dtype=np.int64)
        v.setflags(write=False)
        f.setflags(write=False)
        hit = _UNIT_MESHES[key] = (v, f)
    return hit


def solid_from_params(kind: str, *, mesh_path: str | Path | None = None,
                      box: ArrayLike | None = None, radius: float | None = None,
                      height: float | None = None, pose: ArrayLike | None = None,
                      name: str = "shape", solid: bool | None = None) -> Solid:
    """A :class:`Solid` from the plain fields of a scene shape (``kind`` in mesh | box |
    sphere | cylinder | capsule; ``solid`` is a mesh's semantics, see
    :func:`solid_from_mesh`); geometry never imports the scene module."""
    if kind not in _KINDS:
        raise InvalidInputError(f"{name}: unknown shape kind {kind!r} "
                                f"(expected one of {', '.join(_KINDS)})")
    if kind == "mesh":
        if mesh_path is None:
            raise InvalidInputError(f"{name}.mesh: missing mesh path")
        label = f"{name}.mesh ({Path(mesh_path).name})"
        return solid_from_mesh(load_mesh(mesh_path, f"{name}.mesh"), pose, name, solid=solid,
                               label=label)
    if solid is False:
        raise InvalidInputError(f"{name}.solid: only a mesh can be a surface (a {kind} is solid)")
    return solid_from_primitive(kind, extents=box, radius=radius, height=height, pose=pose,
                                name=name)


def solid_boxes(obstacles: Sequence[Solid]) -> NDArray[np.float64]:
    """(n, 2, 3) boxes of the obstacles (their cores grown by their rounding): one stacked
    reduction per core size, no loop of array operations per obstacle."""
    out = np.empty((len(obstacles), 2, 3))
    cores = [s.core for s in obstacles]
    sizes = np.fromiter(map(len, cores), dtype=np.int64, count=len(cores))
    rounding = np.fromiter((s.rounding for s in obstacles), dtype=float, count=len(cores))
    for m in np.unique(sizes):
        idx = np.flatnonzero(sizes == m)
        C = np.array([cores[i] for i in idx], dtype=float)
        r = rounding[idx][:, None]
        out[idx, 0] = C.min(axis=1) - r
        out[idx, 1] = C.max(axis=1) + r
    return out
