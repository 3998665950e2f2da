"""Spatial bodies and obstacles: trimesh meshes, conservative vertex sets, mesh semantics and
the ONE python-fcl adapter.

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
- the exact python-fcl geometry (:func:`fcl_geometry`): fcl's own primitives for boxes,
  spheres, cylinders and capsules, ``fcl.Convex`` for convex meshes and a BVH (a triangle
  soup) for other meshes.

Mesh semantics (``Solid.is_solid``), chosen per mesh (``solid_from_mesh(mesh, solid=...)``, the
scene key ``solid = true | false``):

- a **solid** (``True``): inside counts.  Two shapes touch when their volumes meet,
  containment included.  The volume of a mesh is the set of points whose generalized winding
  number (:func:`winding_numbers`, the sum of the triangles' solid angles over 4 pi) is at
  least 1/2 in magnitude: exact for any closed, consistently oriented mesh, of any number of
  parts, overlapping shells (winding number 2 where two overlap) and inside-out shells
  included; it never depends on the order of vertices or parts, nor on ray parity.  Only a
  closed (every edge in exactly two triangles), consistently oriented mesh can be a solid;
- a **surface** (``False``): a triangle soup as fcl reads it.  A contact is an intersection of
  two triangles, or of a triangle with a primitive (or convex) solid; a body wholly inside a
  closed surface touches nothing.

The default is solid for a closed, consistently oriented mesh and surface otherwise, with a
:class:`~ratmotion.errors.SceneWarning` naming the mesh.  Primitives are solids.  A mesh is
*convex* (one ``fcl.Convex`` of its hull, one part) only when it is a solid whose faces lie
within ``3 CONVEX_TOL`` of its size of the boundary of its hull (:func:`strictly_convex`):
trimesh's ``is_convex`` is looser (a unit cube with a dent 8e-6 deep passes it), and its hull
is then no stand-in for the real geometry.

Containment, where a solid is involved, is tested for a point of EVERY connected part
(``Solid.parts``) of each shape against the other: two shapes whose surfaces do not meet touch
exactly when a part of one lies inside the other's volume.

python-fcl idioms (flat face lists, (w, x, y, z) quaternions, result objects that accumulate,
callbacks that swallow exceptions) stay inside this module.

Frames: poses are ``[x, y, z, qx, qy, qz, qw]`` (scalar last, as scipy), matrices are
weight-first 4x4 affine maps ``[[1, 0], [t, R]]`` so that ``M @ (1, x, y, z)`` is the image of
a body point (CONTRIBUTING.md).
"""

from __future__ import annotations

import hashlib
import warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import Sequence

import fcl
import numpy as np
import trimesh
from numpy.typing import ArrayLike, NDArray
from scipy.spatial import ConvexHull
from scipy.spatial.transform import Rotation

from ratmotion.errors import InvalidInputError, SceneWarning
from ratmotion.motions.quaternion import quaternion_to_matrix

__all__ = [
    "CONVEX_TOL",
    "Solid",
    "PartTree",
    "ObstacleField",
    "ExactScene",
    "pose_matrix",
    "load_mesh",
    "solid_from_mesh",
    "as_solid",
    "solid_from_primitive",
    "solids_from_primitives",
    "solid_from_params",
    "fcl_geometry",
    "fcl_transform",
    "body_parts",
    "solid_parts",
    "solid_boxes",
    "part_support",
    "winding_numbers",
    "VolumeTest",
    "GRID_TRIANGLES",
    "mesh_digest",
    "closure_problem",
    "strictly_convex",
    "component_points",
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
# mesh semantics: closedness, strict convexity, connected parts, winding numbers

#: A closed mesh is convex when its faces lie within 3 times this fraction of its size (largest
#: box side) of the boundary of its hull (:func:`strictly_convex`): the hull then differs from
#: it by rounding only, and stands for it exactly.
CONVEX_TOL = 1e-12
#: Triangles whose doubled area is at most this fraction of the product of two edge lengths
#: have no reliable plane (and add no area to a surface).
_SLIVER = 1e-12
#: Entries of the (points x triangles) blocks of :func:`winding_numbers` and of the (hull
#: vertices x faces) blocks of :func:`strictly_convex` (a few MB of temporaries each).
_WINDING_BLOCK = 1 << 16


def mesh_digest(vertices: ArrayLike, faces: ArrayLike) -> str:
    """A content hash (SHA-256) of a mesh's vertex and face arrays, as float64 and int64 with
    their shapes: equal for equal content, whatever the objects.  Hashes the bytes (about 1 ms
    per MB), so every in-place change counts, including writes through plain numpy views that
    trimesh's own cached hash does not see."""
    h = hashlib.sha256()
    for a, dt in ((vertices, np.float64), (faces, np.int64)):
        a = np.ascontiguousarray(a, dtype=dt)
        h.update(np.array(a.shape, dtype=np.int64).tobytes())
        h.update(memoryview(a).cast("B"))
    return h.hexdigest()


def _edge_keys(faces: NDArray, directed: bool = False) -> NDArray[np.int64]:
    """One int64 per edge of each triangle of ``faces`` (m, 3), in face order (3 per face):
    ``i * n + j`` for the edge from vertex i to j (sorted, unless ``directed``)."""
    e = faces[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2).astype(np.int64)
    if not directed:
        e = np.sort(e, axis=1)
    return e[:, 0] * (int(faces.max(initial=0)) + 1) + e[:, 1]


def _edge_counts(faces: NDArray) -> NDArray[np.int64]:
    """How many triangles hold each distinct undirected edge of ``faces`` (m, 3)."""
    return np.unique(_edge_keys(faces), return_counts=True)[1]


def closure_problem(mesh: trimesh.Trimesh) -> str | None:
    """Why ``mesh`` is not a closed, consistently oriented manifold (the meshes that can be
    solids), or None: boundary edges (in one triangle only), edges in more than two
    triangles, or neighbouring triangles of opposite orientation."""
    f = np.asarray(mesh.faces, dtype=np.int64)
    counts = _edge_counts(f)
    open_edges, shared = int((counts == 1).sum()), int((counts > 2).sum())
    if open_edges or shared:
        what = []
        if open_edges:
            what.append(f"{open_edges} boundary edge{'' if open_edges == 1 else 's'}")
        if shared:
            what.append(f"{shared} edge{'' if shared == 1 else 's'} in more than two triangles")
        return f"the mesh is not closed ({', '.join(what)})"
    # closed: every directed edge must appear once (neighbours traverse an edge oppositely)
    d = _edge_keys(f, directed=True)
    if len(np.unique(d)) != len(d):
        return "the mesh's triangles are not consistently oriented"
    return None


def _plane_normals(tris: NDArray) -> tuple[NDArray, NDArray]:
    """Unit normals of triangles (m, 3, 3) and whether each has a reliable plane."""
    e1, e2 = tris[:, 1] - tris[:, 0], tris[:, 2] - tris[:, 0]
    n = np.cross(e1, e2)
    nn = np.linalg.norm(n, axis=1)
    ok = nn > _SLIVER * np.linalg.norm(e1, axis=1) * np.linalg.norm(e2, axis=1)
    return n / np.where(nn > 0, nn, 1.0)[:, None], ok


def strictly_convex(vertices: ArrayLike, faces: ArrayLike, hull: ConvexHull | None = None) -> bool:
    """Whether a closed, consistently oriented mesh is its own convex hull ``H``, to within
    ``3 CONVEX_TOL`` of its size (largest box side).

    Sufficient conditions, all tested: every face has a reliable plane; the centroid of every
    face lies within ``tol = CONVEX_TOL * size`` of the plane of a facet of ``H`` (that plane
    supports ``H``, and the face's vertices lie in ``H``, so the whole face lies within
    ``3 tol`` of the boundary of ``H``); and the mesh's signed volume is between half and
    one and a half times that of ``H`` (so the closed surface winds once around ``H``: its
    volume is ``H`` up to the ``3 tol`` shell).  Neighbouring faces whose far vertices lie
    beyond each other's planes are rejected first (cheap; most non-convex meshes fail there).
    Each centroid is tested against the planes of its 8 nearest facets (a k-d tree of facet
    centroids), and only the faces left against all facets: a convex mesh costs about one
    hull and one tree query.  A mesh that fails is simply not convex (it is then checked
    through its triangles, which is always right, only slower).  ``hull``: scipy's hull of
    ``vertices`` when already computed."""
    from scipy.spatial import cKDTree

    v = np.asarray(vertices, dtype=float)
    f = np.asarray(faces, dtype=np.int64)
    if len(f) < 4:
        return False
    tris = v[f]
    n, ok = _plane_normals(tris)
    if not ok.all():
        return False
    size = float(np.ptp(v, axis=0).max())
    tol = CONVEX_TOL * size
    off = np.einsum("ij,ij->i", n, tris[:, 0])
    # local: the far vertex of each neighbouring face (a quick rejection)
    key = _edge_keys(f)
    order = np.argsort(key, kind="stable")
    same = key[order[1:]] == key[order[:-1]]
    a, b = order[:-1][same] // 3, order[1:][same] // 3  # faces sharing an edge
    if np.any(np.einsum("ikj,ij->ik", tris[b], n[a]) - off[a][:, None] > tol) or \
            np.any(np.einsum("ikj,ij->ik", tris[a], n[b]) - off[b][:, None] > tol):
        return False
    if hull is None:
        try:
            hull = ConvexHull(v)
        except Exception:  # qhull: a flat or degenerate vertex set
            return False
    eq = np.asarray(hull.equations, dtype=float)  # unit normals: A x + b <= 0 in H
    c = tris.mean(axis=1)
    k = min(8, len(eq))
    _, idx = cKDTree(v[hull.simplices].mean(axis=1)).query(c, k=k)
    idx = np.asarray(idx).reshape(len(c), k)
    near = (np.einsum("fkj,fj->fk", eq[idx, :3], c) + eq[idx, 3]).max(axis=1) >= -tol
    rest = np.flatnonzero(~near)
    step = max(1, _WINDING_BLOCK // len(eq))
    for i in range(0, len(rest), step):
        r = rest[i:i + step]
        near[r] = (c[r] @ eq[:, :3].T + eq[:, 3]).max(axis=1) >= -tol
    if not near.all():
        return False
    volume = float(np.einsum("ij,ij->i", tris[:, 0], np.cross(tris[:, 1], tris[:, 2])).sum()) / 6
    return bool(0.5 * hull.volume <= volume <= 1.5 * hull.volume)


def component_points(vertices: ArrayLike, faces: ArrayLike) -> NDArray[np.float64]:
    """One vertex of every connected part of a mesh (triangles joined through shared
    vertices; triangles without area are left out, as in fcl's BVH): (k, 3).  Every point of
    a part lies inside a solid exactly when this one does, if the surfaces do not meet."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    v = np.asarray(vertices, dtype=float)
    f = np.asarray(faces, dtype=np.int64)
    _, ok = _plane_normals(v[f])
    f = f[ok] if ok.any() else f
    e = f[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2)
    g = coo_matrix((np.ones(len(e), dtype=np.int8), (e[:, 0], e[:, 1])), shape=(len(v), len(v)))
    _, labels = connected_components(g, directed=False)
    used = np.unique(f)
    _, first = np.unique(labels[used], return_index=True)
    return v[used[first]]


def winding_numbers(triangles: ArrayLike, points: ArrayLike) -> NDArray[np.float64]:
    """Generalized winding numbers of points (P, 3) with respect to triangles (F, 3, 3): the
    sum of the triangles' signed solid angles (Van Oosterom and Strackee: ``tan(Omega / 2) =
    a . (b x c) / (|a||b||c| + (a.b)|c| + (b.c)|a| + (c.a)|b|)`` with ``a, b, c`` the vertices
    less the point) over 4 pi, vectorized in blocks.

    For a closed, consistently oriented mesh it is the number of times the surface winds
    around the point (an integer up to rounding off the surface): 1 inside one outward shell,
    2 where two overlap, -1 inside an inside-out shell, 0 outside.  A point lies in the mesh's
    volume when ``|w| >= 1/2``.  Points on the surface get half-integers."""
    T = np.asarray(triangles, dtype=float).reshape(-1, 3, 3)
    P = np.asarray(points, dtype=float).reshape(-1, 3)
    out = np.zeros(len(P))
    if len(T) == 0 or len(P) == 0:
        return out
    v = [np.ascontiguousarray(T[:, i, j]) for i in range(3) for j in range(3)]  # coordinates
    step = max(1, _WINDING_BLOCK // len(T))
    for i in range(0, len(P), step):  # (points x triangles) blocks, one array per coordinate
        px, py, pz = (P[i:i + step, j:j + 1] for j in range(3))
        ax, ay, az = v[0] - px, v[1] - py, v[2] - pz
        bx, by, bz = v[3] - px, v[4] - py, v[5] - pz
        cx, cy, cz = v[6] - px, v[7] - py, v[8] - pz
        la = np.sqrt(ax * ax + ay * ay + az * az)
        lb = np.sqrt(bx * bx + by * by + bz * bz)
        lc = np.sqrt(cx * cx + cy * cy + cz * cz)
        det = ax * (by * cz - bz * cy) + ay * (bz * cx - bx * cz) + az * (bx * cy - by * cx)
        den = (la * lb * lc + (ax * bx + ay * by + az * bz) * lc
               + (bx * cx + by * cy + bz * cz) * la + (cx * ax + cy * ay + cz * az) * lb)
        out[i:i + step] = np.arctan2(det, den).sum(axis=1) / (2 * np.pi)
    return out


#: Meshes with more triangles than this get a :class:`VolumeTest` grid; smaller ones sum every
#: solid angle for every point.
GRID_TRIANGLES = 256


class VolumeTest:
    """Exact "inside the volume" (``|winding number| >= 1/2``) for many points against one
    mesh, fast for large meshes.

    A grid of ``g^3`` cells over the mesh's box (``g`` about twice the cube root of the
    number of triangles, at most 64) marks every cell that a triangle's box reaches, and one
    more layer around them (so that rounding of a point's cell index never matters).  The
    winding number is constant on each connected region of unmarked cells (no surface crosses
    it), so it is computed once per region, exactly, at one cell centre; a point in an
    unmarked cell takes its region's value, a point in a marked cell gets the exact sum
    (:func:`winding_numbers`), a point outside the box is outside (winding number 0).  Meshes
    of at most :data:`GRID_TRIANGLES` triangles take the exact sum for every point."""

    def __init__(self, triangles: ArrayLike) -> None:
        from scipy import ndimage

        T = np.asarray(triangles, dtype=float).reshape(-1, 3, 3)
        self.triangles = T
        self.lo = T.min(axis=(0, 1)) if len(T) else np.zeros(3)
        self.hi = T.max(axis=(0, 1)) if len(T) else np.zeros(3)
        self.labels = None
        if len(T) <= GRID_TRIANGLES:
            return
        g = int(min(64, max(4, np.ceil(2 * len(T) ** (1 / 3)))))
        span = np.maximum(self.hi - self.lo, 1e-300)
        self.cell = span / g
        self.g = g
        surface = np.zeros((g, g, g), dtype=bool)
        a = self._index(T.min(axis=1))
        b = self._index(T.max(axis=1))
        n = np.prod(b - a + 1, axis=1)
        big = n > 64
        for t in np.flatnonzero(big):  # (few: triangles much larger than a cell)
            surface[a[t, 0]:b[t, 0] + 1, a[t, 1]:b[t, 1] + 1, a[t, 2]:b[t, 2] + 1] = True
        small = np.flatnonzero(~big)
        if len(small):
            ns, ext = n[small], (b - a + 1)[small]
            rows = np.repeat(np.arange(len(small)), ns)
            k = np.arange(int(ns.sum())) - np.repeat(np.cumsum(ns) - ns, ns)
            nz, ny = ext[rows, 2], ext[rows, 1]
            ijk = a[small][rows] + np.stack([k // (ny * nz), (k // nz) % ny, k % nz], axis=1)
            surface[ijk[:, 0], ijk[:, 1], ijk[:, 2]] = True
        surface = ndimage.binary_dilation(surface, structure=np.ones((3, 3, 3), bool))
        labels, count = ndimage.label(~surface)
        self.labels = labels
        self.value = np.full(count + 1, np.nan)
        if count:
            first = ndimage.minimum_position(labels, labels, index=np.arange(1, count + 1))
            centres = self.lo + (np.asarray(first, dtype=float).reshape(-1, 3) + 0.5) * self.cell
            self.value[1:] = winding_numbers(T, centres)

    def _index(self, p: NDArray) -> NDArray[np.int64]:
        return np.clip(np.floor((p - self.lo) / self.cell), 0, self.g - 1).astype(np.int64)

    def winding(self, points: ArrayLike) -> NDArray[np.float64]:
        """Winding numbers of ``points`` (n, 3): exact up to rounding (a grid region's value
        is an integer)."""
        P = np.asarray(points, dtype=float).reshape(-1, 3)
        out = np.zeros(len(P))
        box = np.all((self.lo <= P) & (P <= self.hi), axis=1)
        if self.labels is None:
            out[box] = winding_numbers(self.triangles, P[box])
            return out
        idx = np.flatnonzero(box)
        ijk = self._index(P[idx])
        v = self.value[self.labels[ijk[:, 0], ijk[:, 1], ijk[:, 2]]]
        exact = np.isnan(v)
        if exact.any():
            v[exact] = winding_numbers(self.triangles, P[idx[exact]])
        out[idx] = v
        return out

    def inside(self, points: ArrayLike) -> NDArray[np.bool_]:
        """Whether ``points`` (n, 3) lie in the volume: ``|winding number| >= 1/2``."""
        return np.abs(self.winding(points)) >= 0.5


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
        :func:`strictly_convex`): its hull is then its exact geometry.
    watertight : bool
        Whether ``mesh`` is closed (every edge in exactly two triangles; primitives are).
    pose : (4, 4) float
        The placement, weight-first (identity when none was given).
    params : dict
        ``extents`` (box), ``radius``, ``height`` for primitives.
    is_solid : bool
        The semantics (module docstring): True, inside counts (primitives, closed
        consistently oriented meshes by default); False, a surface (a triangle soup).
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
        """The :class:`VolumeTest` of the triangles (built on first use and kept: the
        geometry is read-only)."""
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
    """A mesh shape, placed by ``pose``, with the semantics ``solid`` (module docstring).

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


# ---------------------------------------------------------------------------------------------
# parts: a hierarchy of convex covers of a body


@dataclass(frozen=True, eq=False)
class PartTree:
    """A binary hierarchy of convex covers of a body.

    Node ``i`` has the vertex set ``vertices[i]`` (a convex cover of the node's cells),
    ``children[i]`` (two node indices or ``(-1, -1)`` for a leaf) and ``depth[i]``; node 0 is
    the root.  ``solid`` tells whether the leaves cover the body's volume (convex solids, or a
    solid decomposition) or only its surface (surface triangles of a non-convex mesh: a
    containment test at the start completes the check).
    """

    vertices: tuple[NDArray[np.float64], ...]
    children: NDArray[np.int64]
    depth: NDArray[np.int64]
    rounding: float
    solid: bool

    @property
    def centres(self) -> NDArray[np.float64]:
        """(N, 3) mean vertex of each node."""
        return np.array([v.mean(axis=0) for v in self.vertices])

    @property
    def sizes(self) -> NDArray[np.float64]:
        """(N,) largest side of each node's bounding box."""
        return np.array([np.ptp(v, axis=0).max() for v in self.vertices])

    @property
    def leaves(self) -> NDArray[np.int64]:
        """Indices of the leaf nodes."""
        return np.flatnonzero(self.children[:, 0] < 0)

    def padded(self, nodes: NDArray) -> NDArray[np.float64]:
        """(len(nodes), m_max, 3) vertex sets, short sets padded by repeating a vertex."""
        vs = [self.vertices[i] for i in nodes]
        m = max(len(v) for v in vs)
        out = np.empty((len(vs), m, 3))
        for k, v in enumerate(vs):  # one row copy per node, not per point
            out[k, :len(v)] = v
            out[k, len(v):] = v[0]
        return out


def _tree_from_cells(cells: Sequence[NDArray], rounding: float, solid: bool,
                     leaf_size: int = 1) -> PartTree:
    """Median-split hierarchy over convex cells (each an (m, 3) vertex set)."""
    cent = np.array([np.mean(c, axis=0) for c in cells])
    verts: list[NDArray] = []
    children: list[list[int]] = []
    depth: list[int] = []

    def build(idx: NDArray, d: int) -> int:
        me = len(verts)
        verts.append(_hull_vertices(np.vstack([cells[i] for i in idx])))
        children.append([-1, -1])
        depth.append(d)
        if len(idx) > leaf_size:
            c = cent[idx]
            axis = int(np.argmax(np.ptp(c, axis=0)))
            order = idx[np.argsort(c[:, axis], kind="stable")]
            half = len(order) // 2
            left = build(order[:half], d + 1)
            right = build(order[half:], d + 1)
            children[me] = [left, right]
        return me

    build(np.arange(len(cells)), 0)
    tv = tuple(np.array(v, dtype=float) for v in verts)
    for v in tv:
        v.setflags(write=False)
    ch = np.array(children, dtype=np.int64)
    dp = np.array(depth, dtype=np.int64)
    ch.setflags(write=False)
    dp.setflags(write=False)
    return PartTree(tv, ch, dp, float(rounding), bool(solid))


def body_parts(body: Solid) -> PartTree:
    """Parts for the certified check: one solid convex part for a convex body; for a
    non-convex body a hierarchy over its surface triangles (the root is the body's hull), so
    that with a containment test at the start the surface alone decides the check."""
    if body.convex:
        return _tree_from_cells([body.core], body.rounding, True)
    return _tree_from_cells(list(body.triangles), 0.0, False)


def solid_parts(body: Solid) -> PartTree:
    """Parts covering the body's *volume* (for swept volumes): the body itself when convex;
    else the tetrahedra of a Delaunay tetrahedralization of its vertices that meet the body
    (the tetrahedra tile the hull, so those kept cover the body).  Needs a solid (a surface
    has no volume); "inside" is the winding number's (:func:`winding_numbers`)."""
    if body.convex:
        return _tree_from_cells([body.core], body.rounding, True)
    if not body.is_solid:
        raise InvalidInputError("body: the mesh is a surface (solid = false), so it has no volume "
                                "to sweep")
    from scipy.spatial import Delaunay

    v = np.asarray(body.vertices, float)
    tets = v[Delaunay(v).simplices]  # (n, 4, 3)
    vol = np.abs(np.einsum("ni,ni->n", np.cross(tets[:, 1] - tets[:, 0], tets[:, 2] - tets[:, 0]),
                           tets[:, 3] - tets[:, 0])) / 6
    tets = tets[vol > 1e-14 * max(1.0, body.diameter) ** 3]
    inside = np.abs(winding_numbers(body.triangles, tets.mean(axis=1))) >= 0.5
    keep = inside.copy()
    # tetrahedra whose centroid is outside may still reach into the body: keep those that meet
    # its surface (fcl: solid tetrahedron against the triangle soup)
    if not np.all(inside):
        bvh = fcl.CollisionObject(_bvh(body), fcl.Transform())
        for i in np.flatnonzero(~inside):
            o = fcl.CollisionObject(fcl.Convex(tets[i], 0, []), fcl.Transform())
            keep[i] = fcl.collide(o, bvh, fcl.CollisionRequest(), fcl.CollisionResult()) > 0
    return _tree_from_cells(list(tets[keep]), 0.0, True, leaf_size=1)


# ---------------------------------------------------------------------------------------------
# python-fcl adapter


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


def _scene_frame(boxes: NDArray, size: float) -> tuple[NDArray, float]:
    """Centre of the boxes (n, 2, 3) and a power of two near their extent (at least
    ``size``): the frame of :class:`ExactScene`'s fcl queries."""
    if len(boxes) == 0:
        return np.zeros(3), 1.0
    lo, hi = boxes[:, 0].min(axis=0), boxes[:, 1].max(axis=0)
    extent = max(float((hi - lo).max()), float(size))
    if not (np.isfinite(extent) and extent > 0):
        return np.zeros(3), 1.0
    return 0.5 * (lo + hi), float(2.0 ** np.round(np.log2(extent)))


class ObstacleField:
    """Obstacles as exact parts, for certified distance lower bounds to convex hulls.

    Parts: one per primitive or convex mesh, one per triangle of any other mesh (a solid or a
    surface; a solid also keeps its triangles for :meth:`inside`).  For a convex hull
    ``H`` (a point set) and a part ``O`` the separating-axis value

        L(n) = min_{o in O} n . o - max_{x in H} n . x        (|n| = 1)

    is a lower bound on ``dist(H, O)`` for *every* direction n (a separating plane).  The field
    evaluates it exactly with support functions (:meth:`support`: vertices, and closed forms
    for spheres, capsules and cylinders); the directions come from
    :func:`~ratmotion.geometry.separation3d.pair_lower_bounds` (k-DOP, GJK), so a poor
    direction can only make a bound weaker, never wrong.  No fcl object is made: fcl tests
    witnesses only (:class:`ExactScene`).

    Parameters
    ----------
    obstacles : sequence of Solid
        Any semantics (a certified check adds containment at its start, see
        :mod:`~ratmotion.geometry.certify3d`).
    """

    def __init__(self, obstacles: Sequence[Solid], frame: tuple[ArrayLike, float] | None = None) -> None:
        """Parts of ``obstacles`` in the frame ``x -> (x - centre) / scale`` (``frame``;
        default the identity), built with one array operation per kind of shape."""
        self.obstacles = tuple(obstacles)
        c0 = np.zeros(3) if frame is None else np.asarray(frame[0], dtype=float).reshape(3)
        k = 1.0 if frame is None else float(frame[1])
        if not (np.isfinite(k) and k > 0) or not np.all(np.isfinite(c0)):
            raise InvalidInputError(f"frame: expected a finite centre and scale > 0, got {c0}, {k}")
        self.frame = (c0, k)
        self.containment: dict[int, NDArray[np.float64]] = {}
        kinds = np.array([s.kind for s in self.obstacles], dtype=object)
        groups: list[tuple[NDArray, NDArray, NDArray, NDArray, NDArray, NDArray]] = []
        # (points (n, m, 3) world, owner (n,), rounding (n,), cyl radius (n,), cyl half (n,), axis (n, 3))

        def add(points, owner, rounding=None, cr=None, ch=None, axis=None):
            n = len(owner)
            z = np.zeros(n)
            groups.append((points, np.asarray(owner, np.int64), z if rounding is None else rounding,
                           z if cr is None else cr, z if ch is None else ch,
                           np.zeros((n, 3)) if axis is None else axis))

        idx = {kind: np.flatnonzero(kinds == kind) for kind in ("box", "sphere", "capsule", "cylinder")}
        if len(idx["box"]):
            add(np.array([self.obstacles[i].core for i in idx["box"]], dtype=float), idx["box"])
        for kind in ("sphere", "capsule"):
            if len(idx[kind]):
                add(np.array([self.obstacles[i].core for i in idx[kind]], dtype=float), idx[kind],
                    np.array([self.obstacles[i].rounding for i in idx[kind]]))
        if len(idx["cylinder"]):
            cy = [self.obstacles[i] for i in idx["cylinder"]]
            add(np.stack([s.pose[1:, 0][None] for s in cy]), idx["cylinder"], None,
                np.array([s.params["radius"] for s in cy]), np.array([s.params["height"] / 2 for s in cy]),
                np.stack([s.pose[1:, 3] for s in cy]))
        for i in map(int, np.flatnonzero(kinds == "mesh")):
            s = self.obstacles[i]
            if s.convex:
                add(np.asarray(s.core, float)[None], [i])
            else:
                tris = s.triangles
                add(tris, np.full(len(tris), i))
                if s.is_solid:
                    self.containment[i] = (tris - c0) / k
        n = sum(len(g[1]) for g in groups)
        m = max((g[0].shape[1] for g in groups), default=1)
        self.part_points = np.zeros((n, m, 3))
        rows = 0
        owner, rnd, cr, chh, ax = [], [], [], [], []
        for pts, ow, r, cyr, cyh, axis in groups:
            q = len(ow)
            block = self.part_points[rows:rows + q]
            block[:, :pts.shape[1]] = (pts - c0) / k
            block[:, pts.shape[1]:] = block[:, :1]
            rows += q
            owner.append(ow); rnd.append(r / k); cr.append(cyr / k); chh.append(cyh / k); ax.append(axis)
        cat = (lambda xs, empty: np.concatenate(xs) if xs else empty)  # noqa: E731
        self.part_obstacle = cat(owner, np.zeros(0, np.int64))
        self.part_rounding = cat(rnd, np.zeros(0))
        self.part_cyl_radius = cat(cr, np.zeros(0))
        self.part_cyl_half = cat(chh, np.zeros(0))
        self.part_axis = cat(ax, np.zeros((0, 3)))
        pad = self.part_rounding + np.hypot(self.part_cyl_radius, self.part_cyl_half)
        self.lo = self.part_points.min(axis=1) - pad[:, None]
        self.hi = self.part_points.max(axis=1) + pad[:, None]
        self.centre = self.part_points.mean(axis=1)
        ob = np.full((len(self.obstacles), 2, 3), np.nan)
        if n:
            ob[:, 0] = np.inf
            ob[:, 1] = -np.inf
            order = np.argsort(self.part_obstacle, kind="stable")
            owners, first = np.unique(self.part_obstacle[order], return_index=True)
            ob[owners, 0] = np.minimum.reduceat(self.lo[order], first, axis=0)
            ob[owners, 1] = np.maximum.reduceat(self.hi[order], first, axis=0)
        self.obstacle_aabb = ob

    @property
    def n_parts(self) -> int:
        return len(self.part_obstacle)

    def __reduce__(self):  # rebuilt from the obstacles (cheap; the triangles kept for containment)
        return (type(self), (self.obstacles, self.frame))

    def candidates(self, lo: NDArray, hi: NDArray, reach: float) -> NDArray[np.bool_]:
        """(n, P) whether box ``[lo[i], hi[i]]`` grown by ``reach`` overlaps part box j."""
        return (np.all(lo[:, None, :] - reach <= self.hi[None], axis=2)
                & np.all(hi[:, None, :] + reach >= self.lo[None], axis=2))

    def box_distance(self, lo: NDArray, hi: NDArray) -> NDArray[np.float64]:
        """(n, P) distance between box ``[lo[i], hi[i]]`` and part box j (a lower bound)."""
        gap = np.maximum(np.maximum(self.lo[None] - hi[:, None], lo[:, None] - self.hi[None]), 0.0)
        return np.sqrt(np.einsum("ijk,ijk->ij", gap, gap))

    def support(self, parts: NDArray, n: NDArray) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Support values ``max_{o in part} n . o`` and extreme points of the parts ``parts``
        (k,) along unit directions ``n`` (k, 3): :func:`part_support` of their data."""
        return part_support(self.part_points[parts], self.part_rounding[parts], self.part_cyl_radius[parts],
                            self.part_cyl_half[parts], self.part_axis[parts], n)

    def inside(self, obstacle: int, points: NDArray) -> NDArray[np.bool_]:
        """Whether ``points`` (n, 3, frame units) lie in the volume of the non-convex solid mesh
        obstacle ``obstacle`` (winding number at least 1/2 in magnitude)."""
        w = winding_numbers(self.containment[obstacle], points)
        return np.abs(w) >= 0.5


def part_support(points: NDArray, rounding: NDArray, cyl_radius: NDArray, cyl_half: NDArray,
                 axis: NDArray, n: NDArray) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Support values and extreme points of convex parts along unit directions ``n`` (k, 3).

    Part i is ``hull(points[i]) + ball(rounding[i])`` (+ a cylinder of radius
    ``cyl_radius[i]`` and half height ``cyl_half[i]`` about ``axis[i]`` when the radius is
    positive).  The value is the closed form ``max_p n . p + rounding + r |n - (n.a) a| + h
    |n.a|`` (the radial part computed directly: ``sqrt(1 - (n.a)^2)`` cancels and can
    underestimate it by ~1e-8 near the axis, and a lower bound would then overshoot); the
    point attains it.  Returns ``(values (k,), points (k, 3))``."""
    proj = np.matmul(points, n[:, :, None])[..., 0]
    k = np.argmax(proj, axis=1)
    rows = np.arange(len(k))
    h = proj[rows, k] + rounding
    out = points[rows, k] + rounding[:, None] * n
    if np.any(cyl_radius > 0):
        na = np.einsum("kj,kj->k", n, axis)
        rad = n - na[:, None] * axis
        nr = np.linalg.norm(rad, axis=1)
        h = h + cyl_radius * nr + cyl_half * np.abs(na)
        unit = np.where((nr > 1e-15)[:, None], rad / np.where(nr > 1e-15, nr, 1.0)[:, None], 0.0)
        out = out + cyl_radius[:, None] * unit + (cyl_half * np.sign(na))[:, None] * axis
    return h, out


#: Placements whose linear block has singular values within this of 1 are moved as rigid
#: transforms in :class:`ExactScene` (fcl assumes a rotation); others map the vertices.
RIGID_EXACT = 1e-12


def _separated_distance(o1: object, o2: object) -> float:
    """fcl's *unsigned* distance (GJK, iteration capped; the signed query's EPA is not, see
    ``_fcl_direction``), >= 0; call for pairs ``fcl.collide`` found apart."""
    d = fcl.distance(o1, o2, fcl.DistanceRequest(), fcl.DistanceResult())
    return max(float(d), 0.0)


class ExactScene:
    """Exact tests of a body at given placements against obstacles (no growth): fcl's
    collision of the exact geometries (a mesh that is not convex is a triangle soup to fcl),
    plus containment where a non-convex *solid* mesh is involved (:meth:`contained`): a point
    of every connected part of the body against the volume of each such obstacle, and a point
    of every part of each obstacle against the volume of such a body.  Surfaces take no
    containment.  Touching counts as collision.

    fcl runs in the frame ``x -> (x - c0) / k`` of the obstacles' boxes (``k`` a power of
    two near their extent, at least the body's diameter): its tolerances are absolute.
    Placements, clearances and distances are given and returned in world units."""

    def __init__(self, body: Solid, obstacles: Sequence[Solid], aabb: NDArray | None = None) -> None:
        self.body = body
        self.obstacles = tuple(obstacles)
        self._objs: list[object] = [None] * len(self.obstacles)  # fcl objects, built on first use
        self._body_volume = body.kind == "mesh" and body.is_solid and not body.convex
        self._body_bounds = np.array([body.vertices.min(axis=0), body.vertices.max(axis=0)])
        self._aabb = np.asarray(solid_boxes(self.obstacles) if aabb is None else aabb,
                                dtype=float).reshape(-1, 2, 3)
        self._reach = body.diameter + body.rounding
        self._centre = body.core.mean(axis=0)
        self._c0, self._k = _scene_frame(self._aabb, body.diameter)
        geom, self._body_pose = _frame_geometry(body, np.zeros(3), self._k)
        self._body_obj = fcl.CollisionObject(geom, fcl.Transform())

    def _to_frame(self, x: NDArray) -> NDArray:
        return (np.asarray(x, float) - self._c0) / self._k

    def _body_at(self, m: NDArray) -> tuple[object, NDArray, float]:
        """The fcl object of the body at placement ``m`` (any weight), the normalized
        placement and the largest singular value of its linear block.

        A rigid placement (singular values 1 within ``RIGID_EXACT``, det > 0) moves the exact
        body by a transform.  Under any other affine placement (a nearly rigid matrix as
        given; fcl's primitives and transforms assume a rotation) a sphere becomes the exact
        ellipsoid ``U diag(sigma) r`` (SVD of the linear block), a capsule the capsule on the
        mapped axis with radius ``sigma_min r`` (inside the true image), other bodies map the
        vertices of their *inscribed* mesh exactly, so a collision found is one of the body
        under the matrix as given."""
        mm = np.asarray(m, float)
        mm = mm / mm[0, 0]
        lin = mm[1:, 1:]
        u, sv, _ = np.linalg.svd(lin)
        k = self._k
        if np.abs(sv - 1.0).max() <= RIGID_EXACT and np.linalg.det(lin) > 0:
            return self._rigid_body(mm), mm, float(sv[0])
        if self.body.kind == "sphere" and sv[-1] > 0:  # L ball = U diag(sv) ball: an ellipsoid
            if np.linalg.det(u) < 0:
                u = u * np.array([1.0, 1.0, -1.0])
            r = self.body.params["radius"]
            geom = fcl.Ellipsoid(*(r * sv / k))
            centre = self._to_frame(_apply(mm, self.body.pose[1:, 0]))
            return fcl.CollisionObject(geom, fcl.Transform(u, centre)), mm, float(sv[0])
        if self.body.kind == "capsule" and sv[-1] > 0:
            # L (segment + ball r) contains L segment + ball(sigma_min r): a capsule
            ends = _apply(mm, self.body.core)  # the cap centres (core is in the body frame)
            axis = ends[1] - ends[0]
            length = float(np.linalg.norm(axis))
            if length > 0:
                rot = Rotation.align_vectors([axis / length], [[0.0, 0.0, 1.0]])[0].as_matrix()
                geom = fcl.Capsule(self.body.params["radius"] * sv[-1] / k, length / k)
                tf = fcl.Transform(rot, self._to_frame(0.5 * (ends[0] + ends[1])))
                return fcl.CollisionObject(geom, tf), mm, float(sv[0])
        w = self._to_frame(_apply(mm, self.body.vertices))
        if self.body.convex:
            geom = _convex(w)
        else:
            geom = _bvh(self.body, w)
        return fcl.CollisionObject(geom, fcl.Transform()), mm, float(sv[0])

    def _rigid_body(self, mm: NDArray) -> object:
        """The body's fcl object moved to the rigid normalized placement ``mm`` (in fcl's frame)."""
        mf = mm.copy()
        mf[1:, 0] = self._to_frame(mm[1:, 0])
        self._body_obj.setTransform(fcl_transform(mf @ self._body_pose))
        return self._body_obj

    def _near(self, M: NDArray, stretch: NDArray, clearance: float) -> NDArray[np.bool_]:
        """(T, n): whether obstacle i's box lies within the body's reach (grown by the
        placement's largest singular value ``stretch``) plus ``clearance`` of the body's
        centre under the normalized placements ``M`` (T, 4, 4)."""
        r = (self._reach * np.maximum(1.0, stretch))[:, None, None] + clearance
        c = (np.matmul(M[:, 1:, 1:], self._centre) + M[:, 1:, 0])[:, None]
        return np.all((self._aabb[None, :, 0] - r <= c) & (c <= self._aabb[None, :, 1] + r), axis=2)

    def first_hit(self, ms: NDArray, clearance: float = 0.0) -> tuple[int, int]:
        """``(k, i)``: the first placement ``ms[k]`` (T, 4, 4) at which the body touches an
        obstacle (or comes within ``clearance``), and the least such obstacle ``i``; ``(-1,
        -1)`` when none does.  The same tests as :meth:`hits`, with the normalization, the
        rigidity test and the box filter batched over the placements."""
        M = np.asarray(ms, float)
        if len(M) == 0:
            return -1, -1
        M = M / M[:, :1, :1]
        lin = M[:, 1:, 1:]
        sv = np.linalg.svd(lin, compute_uv=False)
        rigid = (np.abs(sv - 1.0).max(axis=1) <= RIGID_EXACT) & (np.linalg.det(lin) > 0)
        near = self._near(M, sv[:, 0], clearance)
        for k in np.flatnonzero(near.any(axis=1) | ~rigid):
            if not rigid[k]:
                hit = self.hits(M[k], clearance)
                if hit:
                    return int(k), min(hit)
                continue
            obj = self._rigid_body(M[k])
            for i in np.flatnonzero(near[k]):
                if self._hit_one(int(i), obj, M[k], clearance):
                    return int(k), int(i)
        return -1, -1

    def hits(self, m: NDArray, clearance: float = 0.0) -> list[int]:
        """Indices of obstacles that the body at placement ``m`` (4x4 weight-first, any
        weight) touches (or comes within ``clearance`` of)."""
        obj, mm, stretch = self._body_at(m)
        out = []
        for i in np.flatnonzero(self._near(mm[None], np.array([stretch]), clearance)[0]):
            if self._hit_one(int(i), obj, mm, clearance):
                out.append(int(i))
        return out

    def _obj(self, i: int) -> object:
        o = self._objs[i]
        if o is None:
            o = self._objs[i] = fcl.CollisionObject(*_frame_object_args(self.obstacles[i], self._c0, self._k))
        return o

    def _hit_one(self, i: int, obj: object, mm: NDArray, clearance: float) -> bool:
        o = self._obj(i)
        if fcl.collide(obj, o, fcl.CollisionRequest(), fcl.CollisionResult()) > 0:
            return True
        if self.contained(i, mm):
            return True
        if clearance > 0:
            return _separated_distance(obj, o) * self._k <= clearance
        return False

    def contained(self, i: int, mm: NDArray) -> bool:
        """Whether, at the normalized placement ``mm``, a connected part of the body lies in
        the volume of obstacle ``i`` (a non-convex solid mesh) or a part of obstacle ``i`` lies
        in the volume of the body (a non-convex solid mesh): one point per part
        (``Solid.parts``), winding numbers (:class:`VolumeTest`), points outside the
        other's box skipped.  Convex solids and primitives need none (fcl's own shapes are
        solid); surfaces take none."""
        s = self.obstacles[i]
        if s.kind == "mesh" and s.is_solid and not s.convex:  # the body inside the obstacle
            p = _apply(mm, self.body.parts)
            p = p[np.all((self._aabb[i, 0] <= p) & (p <= self._aabb[i, 1]), axis=1)]
            if len(p) and s.volume_test().inside(p).any():
                return True
        if self._body_volume:  # the obstacle inside the body
            try:
                local = np.linalg.solve(mm[1:, 1:], (s.parts - mm[1:, 0]).T).T
            except np.linalg.LinAlgError:
                return False
            b = self._body_bounds
            local = local[np.all((b[0] <= local) & (local <= b[1]), axis=1)]
            if len(local) and self.body.volume_test().inside(local).any():
                return True
        return False

    def distance_one(self, i: int, m: NDArray) -> float:
        """fcl's distance from the body at ``m`` to obstacle ``i`` (0 if they collide;
        python-fcl's distance can overestimate in symmetric poses, so use only as a witness or
        an estimate)."""
        obj, _, _ = self._body_at(m)
        if fcl.collide(obj, self._obj(i), fcl.CollisionRequest(), fcl.CollisionResult()) > 0:
            return 0.0
        return _separated_distance(obj, self._obj(i)) * self._k

    def min_distance(self, m: NDArray) -> float:
        """Smallest fcl distance to any obstacle at placement ``m`` (an estimate; 0 when the
        body touches one, as :meth:`hits` decides).

        The body is placed once.  Obstacles are visited by increasing lower bound (the
        distance from the body's centre to the obstacle's box, less the body's reach), and
        the visit stops when that bound reaches the smallest distance found: an obstacle
        skipped is at least that far (its box contains it)."""
        if not self.obstacles:
            return float(np.inf)
        obj, mm, stretch = self._body_at(m)
        reach = self._reach * max(1.0, stretch)
        c = mm[1:, 1:] @ self._centre + mm[1:, 0]
        outside = np.maximum(0.0, np.maximum(self._aabb[:, 0] - c, c - self._aabb[:, 1]))
        bound = np.linalg.norm(outside, axis=1) - reach
        for i in np.flatnonzero(bound <= 0.0):  # the obstacles within reach
            if self._hit_one(int(i), obj, mm, 0.0):
                return 0.0
        best = float(np.inf)
        for i in np.argsort(bound, kind="stable"):
            if bound[i] >= best:
                break
            best = min(best, _separated_distance(obj, self._obj(int(i))) * self._k)
        return best
