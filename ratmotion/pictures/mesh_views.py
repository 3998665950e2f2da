"""Triangle meshes drawn in 2-D panels: views (orthographic projections), simplification for
drawing, Lambert-shaded faces in depth order, silhouette and feature edges, and the choice of
an oblique view that shows what matters.

Everything here works on whole arrays (no Python loop per triangle): a mesh of 10^6
triangles is clustered to a drawing budget in well under a second, and a panel of 10^5
shaded triangles is one ``PolyCollection`` (sorted far to near, the painter's algorithm).

A :class:`View` maps world points to ``(right, up, toward)`` coordinates: the first two are
the panel's axes, the third points at the viewer (larger is nearer).  Its rows are an
orthonormal right-handed frame, ``right x up = toward``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Sequence

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ratmotion.pictures import figure_io  # noqa: F401  (the Agg backend first)

__all__ = [
    "View",
    "ORTHOGRAPHIC_VIEWS",
    "oblique_view",
    "DrawMesh",
    "mesh_arrays",
    "simplify_for_drawing",
    "MeshStyle",
    "shaded_faces",
    "outline_segments",
    "GroupAlpha",
    "draw_faces",
    "draw_outlines",
    "choose_oblique",
    "LIGHT",
    "DRAW_FACES",
]

#: Direction of the light in view coordinates (from the upper left, behind the viewer).
LIGHT = np.array([-0.35, 0.5, 1.0]) / np.linalg.norm([-0.35, 0.5, 1.0])
LIGHT.setflags(write=False)
#: Default drawing budget of one mesh (triangles kept by :func:`simplify_for_drawing`).
DRAW_FACES = 40000
_AMBIENT, _DIFFUSE = 0.38, 0.62
_SHARP_COS = np.cos(np.radians(35.0))


@dataclass(frozen=True)
class View:
    """An orthographic view.

    Attributes
    ----------
    title : str
    rotation : (3, 3) float
        Rows: the panel's right and up directions and the direction towards the viewer, in
        world coordinates (orthonormal, right-handed).
    axes : (int, int) or None
        The world axes along right and up for an axis-aligned view (for axis labels), else
        None.
    """

    title: str
    rotation: NDArray
    axes: tuple[int, int] | None = None

    def __post_init__(self) -> None:
        r = np.array(self.rotation, dtype=float)
        r.setflags(write=False)
        object.__setattr__(self, "rotation", r)

    def project(self, points: ArrayLike) -> NDArray:
        """``(..., 3)`` world points -> ``(..., 3)`` view coordinates (right, up, toward)."""
        return np.asarray(points, float) @ self.rotation.T


#: The three axis-aligned views: top (x right, y up, seen from +z), front (x right, z up, seen
#: from -y) and side (y right, z up, seen from +x); each keeps the world's handedness.
ORTHOGRAPHIC_VIEWS = (
    View("top view (x-y)", np.eye(3), (0, 1)),
    View("front view (x-z)", np.array([[1.0, 0, 0], [0, 0, 1.0], [0, -1.0, 0]]), (0, 2)),
    View("side view (y-z)", np.array([[0, 1.0, 0], [0, 0, 1.0], [1.0, 0, 0]]), (1, 2)),
)


def oblique_view(azimuth: float, elevation: float, title: str | None = None) -> View:
    """The view from azimuth and elevation (degrees; z up): the viewer sits in direction
    ``(cos e cos a, cos e sin a, sin e)``, the panel's right is ``(-sin a, cos a, 0)``."""
    a, e = np.radians(azimuth), np.radians(elevation)
    toward = np.array([np.cos(e) * np.cos(a), np.cos(e) * np.sin(a), np.sin(e)])
    right = np.array([-np.sin(a), np.cos(a), 0.0])
    up = np.cross(toward, right)
    if title is None:
        title = f"3-D view (azimuth {azimuth:.0f} deg, elevation {elevation:.0f} deg)"
    return View(title, np.stack([right, up, toward]))


def mesh_arrays(mesh: Any) -> tuple[NDArray, NDArray]:
    """``(vertices (n, 3) float, faces (m, 3) int)`` of a trimesh mesh, a Solid, a
    :class:`DrawMesh` or a ``(vertices, faces)`` pair."""
    if hasattr(mesh, "faces") and hasattr(mesh, "vertices"):
        v, f = mesh.vertices, mesh.faces
    else:
        v, f = mesh
    v = np.asarray(v, dtype=float).reshape(-1, 3)
    f = np.asarray(f, dtype=np.int64).reshape(-1, 3)
    return v, f


def _cluster(v: NDArray, f: NDArray, lo: NDArray, cell: float) -> tuple[NDArray, NDArray]:
    """Vertex clustering on a grid of ``cell``: every vertex moves to the mean of its cell's
    vertices; faces that collapse are dropped, duplicates kept once."""
    q = np.floor((v - lo) / cell).astype(np.int64)
    dims = q.max(axis=0) + 1
    key = (q[:, 0] * dims[1] + q[:, 1]) * dims[2] + q[:, 2]
    _, inv = np.unique(key, return_inverse=True)
    inv = inv.reshape(-1)
    n = int(inv.max()) + 1
    count = np.bincount(inv, minlength=n).astype(float)
    vn = np.stack([np.bincount(inv, weights=v[:, k], minlength=n) for k in range(3)], 1)
    vn /= np.maximum(count, 1.0)[:, None]
    fn = inv[f]
    ok = (fn[:, 0] != fn[:, 1]) & (fn[:, 1] != fn[:, 2]) & (fn[:, 0] != fn[:, 2])
    fn, src = fn[ok], np.flatnonzero(ok)
    s = np.sort(fn, axis=1)
    if n < 2_000_000:
        k = (s[:, 0] * n + s[:, 1]) * n + s[:, 2]
        _, first = np.unique(k, return_index=True)
    else:
        _, first = np.unique(s, axis=0, return_index=True)
    first = np.sort(first)
    fn, src = fn[first], src[first]
    # a face whose corners moved across each other turns over: give it back the orientation
    # of the face it came from (else its silhouette would show as a stray dash)
    new_n = np.cross(vn[fn[:, 1]] - vn[fn[:, 0]], vn[fn[:, 2]] - vn[fn[:, 0]])
    old_n = np.cross(v[f[src, 1]] - v[f[src, 0]], v[f[src, 2]] - v[f[src, 0]])
    flip = np.einsum("ij,ij->i", new_n, old_n) < 0
    fn[flip] = fn[flip][:, [0, 2, 1]]
    return vn, fn


def simplify_for_drawing(vertices: ArrayLike, faces: ArrayLike, max_faces: int = DRAW_FACES
                         ) -> tuple[NDArray, NDArray]:
    """A mesh of at most ``max_faces`` triangles that looks like the given one (for pictures
    only): vertex clustering on a uniform grid whose cell is grown until the budget holds
    (usually one or two passes).  A mesh within the budget is returned as is.

    Parameters
    ----------
    vertices : (n, 3) float
    faces : (m, 3) int
    max_faces : int

    Returns
    -------
    vertices (n', 3), faces (m', 3) with m' <= max_faces
    """
    v = np.asarray(vertices, float)
    f = np.asarray(faces, np.int64)
    if len(f) <= max_faces:
        return v, f
    lo = v.min(axis=0)
    tri = v[f]
    area = 0.5 * np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1).sum()
    extent = float(np.ptp(v, axis=0).max()) or 1.0
    cell = max(np.sqrt(2.0 * area / max_faces), 1e-6 * extent)
    vn, fn = v, f
    for _ in range(12):
        vn, fn = _cluster(v, f, lo, cell)
        if len(fn) <= max_faces:
            break
        cell *= max(np.sqrt(len(fn) / max_faces), 1.05) * 1.05
    return vn, fn


def _unit_normals(tri: NDArray) -> NDArray:
    n = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    length = np.linalg.norm(n, axis=1, keepdims=True)
    return np.where(length > 0, n / np.where(length > 0, length, 1.0), 0.0)


@dataclass(frozen=True, eq=False)
class DrawMesh:
    """A mesh prepared for drawing: its arrays (simplified to a budget), unit face normals,
    whether it is closed (then faces turned away from the viewer are culled), and its edges
    with the one or two faces each borders (for silhouettes) and whether it is sharp (for
    feature lines).

    Attributes
    ----------
    vertices : (n, 3) float
    faces : (m, 3) int
    normals : (m, 3) float
    closed : bool
        Every edge of the mesh as given borders exactly two faces.
    edges : (e, 2) int
        Vertex pairs.
    edge_faces : (e, 2) int
        The faces each edge borders (the second -1 on a boundary, -2 where more than two
        faces meet).
    sharp : (e,) bool
        The edge's faces meet at more than 35 degrees.
    source_faces : int
        Triangles of the mesh as given.
    """

    vertices: NDArray
    faces: NDArray
    normals: NDArray
    closed: bool
    edges: NDArray
    edge_faces: NDArray
    sharp: NDArray
    source_faces: int

    @classmethod
    def from_mesh(cls, mesh: Any, max_faces: int = DRAW_FACES) -> "DrawMesh":
        """Prepare ``mesh`` (anything :func:`mesh_arrays` takes), simplified to at most
        ``max_faces`` triangles (:func:`simplify_for_drawing`)."""
        if isinstance(mesh, DrawMesh):
            return mesh
        v, f = mesh_arrays(mesh)
        closed_given = _closed(f)
        vs, fs = simplify_for_drawing(v, f, max_faces)
        edges, edge_faces, counts = _edge_table(fs)
        normals = _unit_normals(vs[fs]) if len(fs) else np.zeros((0, 3))
        f2 = np.maximum(edge_faces[:, 1], 0)
        sharp = (counts == 2) & (np.einsum("ij,ij->i", normals[edge_faces[:, 0]], normals[f2])
                                 < _SHARP_COS) if len(edges) else np.zeros(0, bool)
        return cls(vs, fs, normals, closed_given, edges, edge_faces, sharp, len(f))

    def placed(self, matrix: ArrayLike) -> "DrawMesh":
        """The mesh moved by a spatial motion matrix (4 x 4, weight first: ``[[w, 0], [a,
        R]]``, normalized here), normals by the inverse transpose; topology shared."""
        m = np.asarray(matrix, float)
        m = m / m[0, 0]
        r, a = m[1:, 1:], m[1:, 0]
        v = self.vertices @ r.T + a
        n = self.normals @ np.linalg.inv(r)  # (R^-T n) as rows
        length = np.linalg.norm(n, axis=1, keepdims=True)
        n = np.where(length > 0, n / np.where(length > 0, length, 1.0), 0.0)
        return DrawMesh(v, self.faces, n, self.closed, self.edges, self.edge_faces, self.sharp,
                        self.source_faces)

    def bounds(self) -> NDArray:
        """(2, 3) lower and upper corner of the vertices used by faces."""
        used = self.vertices[self.faces.reshape(-1)] if len(self.faces) else self.vertices
        return np.stack([used.min(axis=0), used.max(axis=0)])


def _closed(f: NDArray) -> bool:
    if not len(f):
        return False
    _, _, counts = _edge_table(f)
    return bool(np.all(counts == 2))


def _edge_table(f: NDArray) -> tuple[NDArray, NDArray, NDArray]:
    """Undirected edges (e, 2), the faces each borders (e, 2; the second -1 on a boundary, -2
    where more than two faces meet), and how many."""
    if not len(f):
        return np.zeros((0, 2), np.int64), np.zeros((0, 2), np.int64), np.zeros(0, np.int64)
    e = f[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2)
    fid = np.repeat(np.arange(len(f)), 3)
    lo, hi = e.min(axis=1), e.max(axis=1)
    key = lo * (int(f.max()) + 1) + hi
    order = np.argsort(key, kind="stable")
    ks = key[order]
    starts = np.concatenate([[0], np.flatnonzero(np.diff(ks)) + 1])
    counts = np.diff(np.concatenate([starts, [len(ks)]]))
    second = np.minimum(starts + 1, len(ks) - 1)
    f1 = fid[order[starts]]
    f2 = np.where(counts == 2, fid[order[second]], np.where(counts > 2, -2, -1))
    edges = np.stack([lo[order[starts]], hi[order[starts]]], axis=1)
    return edges, np.stack([f1, f2], axis=1), counts


@dataclass(frozen=True)
class MeshStyle:
    """How one mesh is drawn: base colour, opacity, whether faces turned away are culled
    (closed meshes), outline colour (None: no outline), feature lines, a group for the
    artists' ``gid`` (``"faces:<group>"``, ``"outline:<group>"``)."""

    color: Any
    alpha: float = 1.0
    outline: Any = None
    features: bool = False
    group: str = ""
    outline_width: float = 0.7


def shaded_faces(mesh: DrawMesh, view: View, style: MeshStyle) -> tuple[NDArray, NDArray, NDArray]:
    """The faces of ``mesh`` seen in ``view``: projected triangles (k, 3, 2), RGBA colours
    (k, 4) by Lambert's law on the face normal (ambient + diffuse max(0, n . light); the
    faces of an open mesh are lit from whichever side faces the viewer), and depths (k,)
    (mean toward coordinate).  Faces turned away from the viewer are culled for closed
    meshes, edge-on faces always."""
    from matplotlib.colors import to_rgb

    if not len(mesh.faces):
        return np.zeros((0, 3, 2)), np.zeros((0, 4)), np.zeros(0)
    p = view.project(mesh.vertices)
    n = mesh.normals @ view.rotation.T
    nz = n[:, 2]
    keep = nz > 1e-9 if mesh.closed else np.abs(nz) > 1e-9
    n = n[keep] * np.sign(nz[keep])[:, None]
    tri = p[mesh.faces[keep]]
    lam = np.clip(n @ LIGHT, 0.0, 1.0)
    shade = _AMBIENT + _DIFFUSE * lam
    rgb = np.clip(np.asarray(to_rgb(style.color))[None, :] * shade[:, None]
                  + 0.12 * lam[:, None] ** 8, 0.0, 1.0)
    rgba = np.concatenate([rgb, np.full((len(rgb), 1), style.alpha)], axis=1)
    return tri[:, :, :2], rgba, tri[:, :, 2].mean(axis=1)


def outline_segments(mesh: DrawMesh, view: View, features: bool = False) -> NDArray:
    """Projected line segments (s, 2, 2) of the mesh's outline in ``view``: its silhouette
    (edges between a face turned to the viewer and one turned away) and its boundary edges,
    plus with ``features`` the sharp edges of faces turned to the viewer."""
    if not len(mesh.edges):
        return np.zeros((0, 2, 2))
    nz = mesh.normals @ view.rotation[2]
    front = nz > 1e-9
    f1, f2 = mesh.edge_faces[:, 0], mesh.edge_faces[:, 1]
    f2c = np.maximum(f2, 0)
    pick = (f2 >= 0) & (front[f1] != front[f2c])
    if not mesh.closed:  # an open surface shows its border (a closed mesh simplified for
        pick |= f2 == -1  # drawing may have gaps: those are no border)
    if features:
        pick |= mesh.sharp & (front[f1] | front[f2c])
    p = view.project(mesh.vertices)[:, :2]
    return p[mesh.edges[pick]]


class GroupAlpha:
    """An Agg filter that fades a whole artist to opacity ``alpha`` after it is drawn opaque
    (group opacity: a translucent mesh shows its shading, and its folds do not darken where
    its faces overlap), and with ``edge`` draws the outline of what it covers in that colour,
    ``width`` pixels wide (the outline of the projection, found on the raster: exact to a
    pixel, and free of the folds that a mesh's own silhouette edges show)."""

    def __init__(self, alpha: float, edge: Any = None, width: int = 2) -> None:
        from matplotlib.colors import to_rgb

        self.alpha = float(alpha)
        self.edge = None if edge is None else np.asarray(to_rgb(edge), float)
        self.width = int(width)

    def __call__(self, image: NDArray, dpi: float) -> tuple[NDArray, int, int]:
        out = np.array(image, dtype=float, copy=True)
        covered = out[..., 3] > 0.5
        out[..., 3] *= self.alpha
        if self.edge is not None and covered.any():
            c = np.pad(covered, 1)  # outside the cropped image is uncovered
            inner = c[1:-1, 1:-1] & c[:-2, 1:-1] & c[2:, 1:-1] & c[1:-1, :-2] & c[1:-1, 2:]
            rim = covered & ~inner
            for _ in range(self.width - 1):  # grow inwards by a pixel
                grown = rim.copy()
                grown[1:, :] |= rim[:-1, :]
                grown[:-1, :] |= rim[1:, :]
                grown[:, 1:] |= rim[:, :-1]
                grown[:, :-1] |= rim[:, 1:]
                rim = grown & covered
            out[rim, :3] = self.edge
            out[rim, 3] = 1.0
        return out, 0, 0


def draw_faces(ax, items: Sequence[tuple[DrawMesh, MeshStyle]], view: View, *,
               zorder: float = 1.0, gid: str = "faces", group_alpha: float | None = None,
               group_edge: Any = None):
    """All faces of ``items`` in one ``PolyCollection``, far to near; opaque faces get a thin
    edge of their own colour (no seams), translucent ones none.  With ``group_alpha`` the
    collection is drawn opaque and then faded as a whole, outlined in ``group_edge``
    (:class:`GroupAlpha`).  Returns the
    collection (or None when nothing faces the viewer)."""
    from matplotlib.collections import PolyCollection

    parts = [shaded_faces(m, view, s) for m, s in items]
    parts = [p for p in parts if len(p[0])]
    if not parts:
        return None
    tri = np.concatenate([p[0] for p in parts])
    rgba = np.concatenate([p[1] for p in parts])
    depth = np.concatenate([p[2] for p in parts])
    order = np.argsort(depth, kind="stable")
    tri, rgba = tri[order], rgba[order]
    opaque = rgba[:, 3] >= 0.999
    edge = rgba.copy()
    edge[~opaque, 3] = 0.0
    coll = PolyCollection(tri, facecolors=rgba, edgecolors=edge,
                          linewidths=np.where(opaque, 0.35, 0.0), zorder=zorder,
                          antialiaseds=True)
    coll.set_gid(gid)
    if group_alpha is not None:
        coll.set_agg_filter(GroupAlpha(group_alpha, group_edge))
    ax.add_collection(coll, autolim=False)
    return coll


def draw_outlines(ax, mesh: DrawMesh, style: MeshStyle, view: View, *, zorder: float = 3.0):
    """The outline (:func:`outline_segments`) of one mesh as a ``LineCollection`` with gid
    ``"outline:<group>"``; None without an outline colour or segments."""
    from matplotlib.collections import LineCollection

    if style.outline is None:
        return None
    seg = outline_segments(mesh, view, features=style.features)
    if not len(seg):
        return None
    coll = LineCollection(seg, colors=[style.outline], linewidths=style.outline_width,
                          zorder=zorder, capstyle="round")
    coll.set_gid(f"outline:{style.group}")
    ax.add_collection(coll, autolim=False)
    return coll


#: Candidate oblique views (azimuth, elevation) in degrees, the classic one first.
_CANDIDATES = tuple((az, el) for el in (30.0, 55.0) for az in (-60.0, -15.0, 30.0, 75.0, 120.0,
                                                                  165.0, 210.0, 255.0))


def _occluded(points: NDArray, tri: NDArray) -> NDArray:
    """Which view-space ``points`` (k, 3) lie behind some view-space triangle of ``tri``
    (t, 3, 3): inside it in projection, and the triangle nearer (its farthest corner in front
    of the point)."""
    if not len(tri) or not len(points):
        return np.zeros(len(points), bool)
    a, b, c = tri[:, 0, :2], tri[:, 1, :2], tri[:, 2, :2]
    v0, v1 = b - a, c - a
    den = v0[:, 0] * v1[:, 1] - v0[:, 1] * v1[:, 0]
    ok = np.abs(den) > 1e-15
    a, v0, v1, den = a[ok], v0[ok], v1[ok], den[ok]
    near = tri[ok, :, 2].min(axis=1)
    d = points[:, None, :2] - a[None]
    u = (d[..., 0] * v1[:, 1] - d[..., 1] * v1[:, 0]) / den
    w = (v0[:, 0] * d[..., 1] - v0[:, 1] * d[..., 0]) / den
    inside = (u >= 0) & (w >= 0) & (u + w <= 1)
    return np.any(inside & (near[None, :] > points[:, 2:3] + 1e-9), axis=1)


def choose_oblique(focus: ArrayLike, occluders: Sequence[DrawMesh] = (), *,
                   max_points: int = 64, max_faces: int = 3000) -> View:
    """An oblique view that shows the ``focus`` points (body positions, the swept region, a
    contact): among 16 azimuth / elevation pairs, the one where the fewest focus points are
    hidden behind the ``occluders`` (opaque obstacles), ties broken by the larger spread of
    the projected focus (area of its bounding box), then by order (the classic azimuth -60,
    elevation 30 first).  Each candidate is scored on at most ``max_points`` points and
    ``max_faces`` occluder triangles (coarsened copies), all candidates in whole-array
    steps."""
    pts = np.asarray(focus, float).reshape(-1, 3)
    if len(pts) > max_points:
        pts = pts[np.linspace(0, len(pts) - 1, max_points).round().astype(int)]
    tris = []
    budget = max(max_faces // max(len(occluders), 1), 50)
    for m in occluders:
        v, f = simplify_for_drawing(m.vertices, m.faces, budget)
        if len(f):
            tris.append(v[f])
    tri = np.concatenate(tris) if tris else np.zeros((0, 3, 3))
    views = [oblique_view(az, el) for az, el in _CANDIDATES]
    if not len(pts):
        return views[0]
    visible, spread = [], []
    for view in views:
        p = view.project(pts)
        visible.append(1.0 - _occluded(p, view.project(tri)).mean())
        spread.append(float(np.prod(np.ptp(p[:, :2], axis=0))))
    spread_n = np.asarray(spread) / max(max(spread), 1e-300)
    score = np.round(np.asarray(visible), 3) + 0.1 * spread_n
    return views[int(np.argmax(score))]
