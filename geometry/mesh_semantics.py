"""Mesh semantics of the spatial checks: closedness, strict convexity, connected parts, winding
numbers and content digests of triangle meshes (numpy and scipy on the arrays; no other
ratmotion module is imported).

Each mesh is a solid or a surface (``Solid.is_solid``), chosen per mesh
(:func:`~ratmotion.geometry.solids.solid_from_mesh`'s ``solid=...``, the scene key
``solid = true | false``):

- a **solid** (``True``): inside counts.  Two shapes touch when their volumes meet,
  containment included.  The volume of a mesh is the set of points whose generalized winding
  number (:func:`winding_numbers`, the sum of the triangles' solid angles over 4 pi) is at
  least 1/2 in magnitude: exact for any closed, consistently oriented mesh, of any number of
  parts, overlapping shells (winding number 2 where two overlap) and inside-out shells
  included; it never depends on the order of vertices or parts, nor on ray parity.  Only a
  closed (every edge in exactly two triangles), consistently oriented mesh can be a solid
  (:func:`closure_problem` says why another cannot);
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
(``Solid.parts``, :func:`component_points`) of each shape against the other's volume
(:class:`VolumeTest`; the tests in :class:`~ratmotion.geometry.exact_scene.ExactScene`): two
shapes whose surfaces do not meet touch exactly when a part of one lies inside the other's
volume.  :func:`mesh_digest` is the content key of a mesh's arrays
(:mod:`~ratmotion.geometry.prepared3d`).
"""

from __future__ import annotations

import hashlib
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.spatial import ConvexHull

if TYPE_CHECKING:
    import trimesh

__all__ = [
    "CONVEX_TOL",
    "GRID_TRIANGLES",
    "VolumeTest",
    "closure_problem",
    "component_points",
    "mesh_digest",
    "strictly_convex",
    "winding_numbers",
]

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
