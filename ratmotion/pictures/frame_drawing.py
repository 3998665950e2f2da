"""What the animations draw their frames with: the drawing plane and the layers.

* the drawing plane: shapely regions as matplotlib paths with open holes (:func:`_ring_path`),
  body points placed by motion matrices for all poses at once (``M(t) @ p``, :func:`_place`),
  the orthographic view of a spatial scene (:func:`view_basis`) along a direction chosen to
  show the motion (:func:`view_direction`: among a grid on the upper half sphere, the direction
  along which the body's positions spread least, tie-broken towards an oblique default view),
  meshes simplified for drawing (:func:`decimate`) and two-sided Lambert shading;
* the layers: a transparent overlay figure with the background's data transform
  (:func:`_overlay`), its pixel map, artists drawn on it without being added to it, the union
  of projected triangles as one path, and straight-alpha compositing of the overlay over the
  background inside the rectangle that changed (:func:`_composite`).
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

__all__ = ["view_basis", "view_direction", "decimate"]


# ---------------------------------------------------------------------------------------------
# the drawing plane: regions as paths, placement, views, meshes for drawing


def _ring_path(geom) -> tuple[NDArray, NDArray]:
    """Vertices (m, 2) and matplotlib path codes (m,) of a (multi)polygon, shells
    counter-clockwise and holes clockwise, so that the nonzero rule leaves the holes open
    and a path of several placed copies fills their union."""
    import shapely
    from matplotlib.path import Path as MPath

    verts, codes = [], []
    for part in shapely.get_parts(shapely.orient_polygons(geom)):
        if part.geom_type != "Polygon" or part.is_empty:
            continue
        for ring in (part.exterior, *part.interiors):
            xy = np.asarray(ring.coords, dtype=float)
            verts.append(xy)
            codes.append(np.r_[MPath.MOVETO, np.full(len(xy) - 2, MPath.LINETO), MPath.CLOSEPOLY])
    if not verts:
        return np.zeros((0, 2)), np.zeros(0, dtype=np.uint8)
    return np.concatenate(verts), np.concatenate(codes).astype(np.uint8)


def _place(matrices: NDArray, points: NDArray) -> NDArray:
    """World positions (n, m, d) of body points ``points`` (m, d) under motion matrices
    ``matrices`` (n, d+1, d+1), weight first: ``M @ (1, p)`` divided by its first entry."""
    M = np.asarray(matrices, dtype=float)
    M = M / M[:, :1, :1]
    return np.einsum("nij,mj->nmi", M[:, 1:, 1:], points) + M[:, None, 1:, 0]


def view_basis(direction: NDArray) -> NDArray:
    """Rows ``(e1, e2, d)`` (3, 3) of the orthographic view looking along ``-d``: screen right
    ``e1``, screen up ``e2`` (the world's z axis as seen, or y when looking along z), with
    ``e1 x e2 = d`` pointing to the viewer."""
    d = np.asarray(direction, dtype=float)
    d = d / np.linalg.norm(d)
    up = np.array([0.0, 0.0, 1.0]) if abs(d[2]) < 0.99 else np.array([0.0, 1.0, 0.0])
    e2 = up - (up @ d) * d
    e2 /= np.linalg.norm(e2)
    return np.stack([np.cross(e2, d), e2, d])


#: The oblique default view direction (elevation 30 degrees, azimuth -60 degrees).
_DEFAULT_VIEW = np.array([math.cos(math.radians(30)) * math.cos(math.radians(-60)),
                          math.cos(math.radians(30)) * math.sin(math.radians(-60)),
                          math.sin(math.radians(30))])


def view_direction(points: NDArray, *, candidates: int = 600, prefer: float = 0.15) -> NDArray:
    """A view direction (unit, z >= 0) that shows how ``points`` (k, 3) spread: among
    ``candidates`` directions of a Fibonacci grid on the upper half sphere, the one minimizing
    ``d^T C d / tr C + prefer (1 - d . d0)`` (``C`` the points' covariance, ``d0`` the oblique
    default view), i.e. the plane across which the motion spreads most, seen as obliquely as it
    allows."""
    P = np.asarray(points, dtype=float).reshape(-1, 3)
    C = np.cov(P.T) if len(P) > 1 else np.zeros((3, 3))
    tr = float(np.trace(C))
    k = np.arange(candidates) + 0.5
    z = k / candidates  # uniform in z on the upper half sphere
    r = np.sqrt(1 - z**2)
    phi = np.pi * (3 - math.sqrt(5)) * k
    D = np.stack([r * np.cos(phi), r * np.sin(phi), z], axis=1)
    spread = np.einsum("ki,ij,kj->k", D, C, D) / tr if tr > 0 else np.zeros(len(D))
    score = spread + prefer * (1 - D @ _DEFAULT_VIEW)
    return D[int(np.argmin(score))]


def decimate(vertices: NDArray, faces: NDArray, max_faces: int) -> tuple[NDArray, NDArray]:
    """A mesh of at most about ``max_faces`` triangles for drawing (vertex clustering): the
    vertices are snapped to the finest grid of 2**k cells a side (k <= 10) that leaves at most
    ``max_faces`` non-degenerate triangles, one vertex (the mean) per cell, degenerate and
    repeated triangles dropped.  A mesh that is small enough is returned as it is.  Pictures
    only: the result neither contains nor is contained in the mesh."""
    V = np.asarray(vertices, dtype=float)
    F = np.asarray(faces, dtype=np.int64)
    if len(F) <= max_faces:
        return V, F
    lo = V.min(axis=0)
    span = float(max(V.max(axis=0) - lo)) or 1.0
    unit = (V - lo) / span  # in [0, 1]

    def cluster(cells: int) -> tuple[NDArray, NDArray]:
        k = np.minimum(np.floor(unit * cells).astype(np.int64), cells - 1)
        _, inverse = np.unique((k[:, 0] * cells + k[:, 1]) * cells + k[:, 2], return_inverse=True)
        f = inverse.ravel()[F]
        return inverse.ravel(), f[(f[:, 0] != f[:, 1]) & (f[:, 1] != f[:, 2]) & (f[:, 0] != f[:, 2])]

    chosen = None
    for cells in (2**k for k in range(3, 11)):
        inverse, f = cluster(cells)
        if len(f) > max_faces and chosen is not None:
            break
        chosen = inverse, f
    inverse, f = chosen
    if len(f):  # one of each repeated triangle, in its own orientation
        f = f[np.sort(np.unique(np.sort(f, axis=1), axis=0, return_index=True)[1])]
    count = np.bincount(inverse)[:, None]
    verts = np.zeros((len(count), 3))
    np.add.at(verts, inverse, V)
    return verts / np.maximum(count, 1), f


def _normals(V: NDArray, F: NDArray) -> NDArray:
    """Unit face normals (f, 3) of triangles ``V[F]`` (zero for degenerate ones)."""
    t = V[F]
    n = np.cross(t[:, 1] - t[:, 0], t[:, 2] - t[:, 0])
    return n / np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-300)


def _shade(normals: NDArray, light: NDArray) -> NDArray:
    """Two-sided Lambert shading in [0.45, 1] of unit ``normals`` (..., 3) lit along ``light``."""
    return 0.45 + 0.55 * np.abs(normals @ light)


# ---------------------------------------------------------------------------------------------
# the layers: a transparent overlay with the data transform of the background, compositing


def _composite(base: NDArray, over: NDArray) -> NDArray:
    """``base`` (h, w, 3) uint8 with the straight-alpha RGBA ``over`` (h, w, 4) uint8 laid over
    it, computed inside the rectangle where ``over`` is not transparent."""
    out = base.copy()
    box = _nonzero_box(over[..., 3])
    if box is not None:
        r0, r1, c0, c1 = box
        o = over[r0:r1, c0:c1].astype(np.float32) / 255.0
        a = o[..., 3:]
        region = out[r0:r1, c0:c1].astype(np.float32) * (1 - a) + o[..., :3] * (255.0 * a)
        out[r0:r1, c0:c1] = np.clip(region + 0.5, 0, 255).astype(np.uint8)
    return out


def _overlay(figsize: tuple, dpi: float, position: tuple, xlim: tuple, ylim: tuple):
    """A transparent figure whose axes have the data transform of the given ones:
    ``(figure, axes, blank region)``."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=figsize, dpi=dpi)
    FigureCanvasAgg(fig)
    fig.patch.set_alpha(0.0)
    ax = fig.add_axes(position)
    ax.set_xlim(*xlim)
    ax.set_ylim(*ylim)
    ax.set_axis_off()
    ax.patch.set_visible(False)
    fig.canvas.draw()
    return fig, ax, fig.canvas.copy_from_bbox(fig.bbox)


def _pixel_map(ax, height: int) -> NDArray:
    """The affine map (2, 3) from ``ax``'s data coordinates to pixel (column, row from the
    top) coordinates."""
    o = ax.transData.transform([[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]])
    return np.array([[o[1, 0] - o[0, 0], o[2, 0] - o[0, 0], o[0, 0]],
                     [-(o[1, 1] - o[0, 1]), -(o[2, 1] - o[0, 1]), height - o[0, 1]]])


def _adopt(artist, ax) -> None:
    """Make ``artist`` drawable by ``ax.draw_artist`` without adding it to ``ax``."""
    artist.set_figure(ax.figure)
    artist.axes = ax
    artist.set_transform(ax.transData)


def _union_path(tri: NDArray):
    """One matplotlib path of triangles (t, 3, 2), each turned counter-clockwise, so that the
    nonzero rule fills their union (the silhouette of a projected mesh)."""
    from matplotlib.path import Path as MPath

    tri = np.array(tri, dtype=float)
    a, b = tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]
    cw = a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0] < 0
    tri[cw] = tri[cw][:, ::-1]
    V = np.concatenate([tri, tri[:, :1]], axis=1).reshape(-1, 2)
    codes = np.tile(np.array([MPath.MOVETO, MPath.LINETO, MPath.LINETO, MPath.CLOSEPOLY],
                             dtype=np.uint8), len(tri))
    return MPath(V, codes)


def _nonzero_box(a: NDArray) -> tuple[int, int, int, int] | None:
    """``(row0, row1, col0, col1)`` of the smallest rectangle holding every non-zero entry of
    the 2-D array ``a`` (half-open), or None when all are zero."""
    rows = np.flatnonzero(a.any(axis=1))
    if not len(rows):
        return None
    cols = np.flatnonzero(a.any(axis=0))
    return int(rows[0]), int(rows[-1]) + 1, int(cols[0]), int(cols[-1]) + 1
