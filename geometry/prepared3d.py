"""Prepared spatial scenes and bodies: what a certified 3-D check builds once and reuses.

A :class:`PreparedScene3D` holds the obstacles in one well-conditioned frame ``x -> (x -
centre) / scale`` (centre and extent of the scene's bounds, ``scale`` a power of two so that
scaling is exact; fcl's tolerances are absolute), their parts with boxes, k-DOP values and a
k-d tree over the parts (the broad phase), and -- built on first use -- fcl objects and the exact
witness scene per body.  A :class:`PreparedBody3D` holds the body's hierarchy of convex covers,
built once per body *content* (a cache keyed by a hash of its geometry).  Solids are value
objects: a scene prepared from them (or cached by their identity in
:func:`~ratmotion.geometry.certify3d.certify_spatial`) assumes that their meshes are not
changed in place afterwards.

:func:`ratmotion.geometry.certify3d.certify_spatial` accepts either, and prepares (and caches)
them itself when given plain solids: a one-shot check pays the preparation once, a planner or a
batch worker that checks many motions in the same scene pays it once per scene.  Both objects
pickle by their inputs (fcl objects do not pickle) and are rebuilt in a worker.

The body cover
--------------
A convex body is one part (its hull vertices grown by its rounding).  A non-convex mesh body
is covered by its *surface* triangles in a complete binary hierarchy (triangles ordered along
a Morton curve of their centroids; each inner node covered by the box of its triangles'
vertices along their principal axes, or by the vertices themselves when there are at most
eight): every node's cover contains the surface of its subtree, so a free verdict for all
leaves proves that the body's surface never meets an obstacle, and the check's containment
test at the start (an obstacle inside the body, or the body inside an obstacle, at one time)
completes the proof for the volume.  The hierarchy costs one sort and one batched
eigen-decomposition per level, no convex hull.
"""

from __future__ import annotations

import hashlib
from collections import OrderedDict
from dataclasses import dataclass, field
from typing import Any, Sequence

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.spatial import cKDTree

from ratmotion.geometry.separation3d import part_dop_minima
from ratmotion.geometry.solids import ExactScene, ObstacleField, Solid, as_solid, solid_boxes

__all__ = ["PreparedBody3D", "PreparedScene3D", "prepare_body3d", "prepare_scene3d", "body_key"]

#: Bodies kept in the preparation cache (least recently used dropped first).
BODY_CACHE_SIZE = 64
#: Witness scenes (one per body geometry) kept by a prepared scene.
EXACT_CACHE_SIZE = 8


def body_key(s: Solid) -> str:
    """A hash of a solid's geometry (kind, pose, parameters, core, rounding, mesh)."""
    h = hashlib.blake2b(digest_size=16)
    h.update(s.kind.encode())
    for a in (s.pose, s.core, np.array([s.rounding, float(s.convex), float(s.watertight)])):
        h.update(np.ascontiguousarray(a, dtype=float).tobytes())
    for key in sorted(s.params):
        h.update(key.encode())
        h.update(np.ascontiguousarray(s.params[key], dtype=float).tobytes())
    if s.kind == "mesh":
        h.update(np.ascontiguousarray(s.mesh.vertices, dtype=float).tobytes())
        h.update(np.ascontiguousarray(s.mesh.faces, dtype=np.int64).tobytes())
    return h.hexdigest()


@dataclass(frozen=True, eq=False)
class PreparedBody3D:
    """The body's hierarchy of convex covers, in the body frame (world units).

    Attributes
    ----------
    solid : Solid
    points : (N, m, 3)
        Node covers (point sets, padded by repetition); node 0 is the root.
    children : (N, 2)
        Child nodes, ``(-1, -1)`` for leaves.
    centres, sizes : (N, 3), (N,)
        Mean cover point and largest box side per node.
    rounding : float
        Radius added to every cover (spheres, capsules).
    solid_cover : bool
        Whether the leaves cover the volume (convex bodies) or only the surface.
    key : str
        :func:`body_key` of the solid.
    """

    solid: Solid
    points: NDArray[np.float64]
    children: NDArray[np.int64]
    centres: NDArray[np.float64]
    sizes: NDArray[np.float64]
    rounding: float
    solid_cover: bool
    key: str

    def __reduce__(self):
        return (prepare_body3d, (self.solid,))


def _morton(c: NDArray) -> NDArray[np.int64]:
    lo, hi = c.min(axis=0), c.max(axis=0)
    q = np.floor((c - lo) / np.where(hi > lo, hi - lo, 1.0) * 1023.0).astype(np.int64)
    code = np.zeros(len(c), dtype=np.int64)
    for bit in range(10):
        for ax in range(3):
            code |= ((q[:, ax] >> bit) & 1) << (3 * bit + ax)
    return code


_CORNERS = np.array([[i, j, k] for i in (0, 1) for j in (0, 1) for k in (0, 1)], dtype=float)


def _obb_corners(P: NDArray) -> NDArray:
    """Corners (G, 8, 3) of boxes containing point groups P (G, m, 3), aligned with each
    group's principal axes (batched eigh of the covariances): a box contains its group
    whatever the axes, so rounding of the axes only loosens it; the corners are pushed out by
    a relative 1e-12 of the group's size against the rounding of the projections."""
    c = P.mean(axis=1)
    Q = P - c[:, None, :]
    cov = np.einsum("gmi,gmj->gij", Q, Q)
    _, V = np.linalg.eigh(cov)  # columns: axes
    proj = np.einsum("gmi,gij->gmj", Q, V)
    lo, hi = proj.min(axis=1), proj.max(axis=1)
    pad = 1e-12 * (np.abs(proj).max(axis=(1, 2)) + np.abs(c).max(axis=1))[:, None] + 0.0
    lo, hi = lo - pad, hi + pad
    box = lo[:, None, :] + _CORNERS[None] * (hi - lo)[:, None, :]
    return c[:, None, :] + np.einsum("gkj,gij->gki", box, V)


def _surface_tree(tris: NDArray) -> tuple[NDArray, NDArray]:
    """Covers (N, 8, 3) and children (N, 2) of a complete binary hierarchy over triangles
    (T, 3, 3) in Morton order (padded to a power of two by repeating the last), root first:
    leaves are the triangles, nodes of two triangles their six vertices, larger nodes the
    box of their vertices along their principal axes."""
    order = np.argsort(_morton(tris.mean(axis=1)), kind="stable")
    T = len(order)
    L = int(np.ceil(np.log2(max(T, 1))))
    full = np.concatenate([order, np.full(2**L - T, order[-1])]) if 2**L > T else order
    V = tris[full]  # (2^L, 3, 3)
    levels = []  # covers per level, leaves first
    for lv in range(L + 1):
        g = 2**lv
        P = V.reshape(2**L // g, 3 * g, 3)
        if 3 * g <= 8:
            cov = np.concatenate([P, P[:, :1].repeat(8 - 3 * g, axis=1)], axis=1)
        else:
            cov = _obb_corners(P)
        levels.append(cov)
    points = np.concatenate(levels[::-1], axis=0)  # root first: level sizes 1, 2, 4, ...
    N = len(points)
    children = np.full((N, 2), -1, dtype=np.int64)
    inner = np.arange(2**L - 1)  # heap order: children of i are 2i + 1, 2i + 2
    children[inner, 0] = 2 * inner + 1
    children[inner, 1] = 2 * inner + 2
    return points, children


_BODY_CACHE: "OrderedDict[str, PreparedBody3D]" = OrderedDict()


def prepare_body3d(body: Solid | PreparedBody3D) -> PreparedBody3D:
    """The prepared body (from the cache when a body of the same geometry was prepared)."""
    if isinstance(body, PreparedBody3D):
        return body
    body = as_solid(body)
    key = body_key(body)
    hit = _BODY_CACHE.get(key)
    if hit is not None:
        _BODY_CACHE.move_to_end(key)
        return hit
    if body.convex:
        pts = np.asarray(body.core, float)[None]
        children = np.full((1, 2), -1, dtype=np.int64)
        rounding, solid_cover = float(body.rounding), True
    else:
        pts, children = _surface_tree(np.asarray(body.mesh.triangles, float))
        rounding, solid_cover = 0.0, False
    for a in (pts, children):
        a.setflags(write=False)
    centres = pts.mean(axis=1)
    sizes = np.ptp(pts, axis=1).max(axis=1)
    centres.setflags(write=False)
    sizes.setflags(write=False)
    prep = PreparedBody3D(body, pts, children, centres, sizes, rounding, solid_cover, key)
    _BODY_CACHE[key] = prep
    while len(_BODY_CACHE) > BODY_CACHE_SIZE:
        _BODY_CACHE.popitem(last=False)
    return prep


@dataclass(frozen=True, eq=False)
class PreparedScene3D:
    """Obstacles prepared for certified checks (see the module docstring).

    Attributes
    ----------
    obstacles : tuple of Solid
        In the world frame.
    centre, scale : (3,), float
        The frame ``x -> (x - centre) / scale``.
    field : ObstacleField
        The obstacles' parts in the frame.
    kdtree : scipy.spatial.cKDTree or None
        Over the parts' box centres (frame units).
    part_half : (P,)
        Half diagonals of the parts' boxes (frame units); ``max_half`` their largest.
    dop : (P, 26)
        :func:`~ratmotion.geometry.separation3d.part_dop_minima` of the parts.
    world_abs : float
        Largest absolute world coordinate of the obstacles (for rounding margins).
    world_boxes : (n, 2, 3)
        The obstacles' boxes in the world frame.
    bounds : (2, 3) or None
        The bounds the frame was made from, besides the obstacles.
    """

    obstacles: tuple[Solid, ...]
    centre: NDArray[np.float64]
    scale: float
    field: ObstacleField
    kdtree: Any
    part_half: NDArray[np.float64]
    max_half: float
    dop: NDArray[np.float64]
    world_abs: float
    world_boxes: NDArray[np.float64]
    bounds: NDArray[np.float64] | None = None
    _exact: dict = field(default_factory=dict, repr=False)

    def exact(self, body: Solid) -> ExactScene:
        """The exact witness scene of ``body`` among the obstacles (world frame), built once
        per body geometry."""
        key = body_key(body)
        sc = self._exact.pop(key, None)
        if sc is None:
            sc = ExactScene(body, self.obstacles, aabb=self.world_boxes)
        self._exact[key] = sc  # (most recent last; the oldest dropped beyond EXACT_CACHE_SIZE)
        while len(self._exact) > EXACT_CACHE_SIZE:
            self._exact.pop(next(iter(self._exact)))
        return sc

    def __reduce__(self):
        return (prepare_scene3d, (self.obstacles, self.bounds))

    def __len__(self) -> int:
        return len(self.obstacles)


def prepare_scene3d(obstacles: Sequence[Solid] | PreparedScene3D,
                    bounds: ArrayLike | None = None) -> PreparedScene3D:
    """Prepare obstacles (world frame) for certified checks; ``bounds`` ((2, 3), e.g. the
    workspace) joins the obstacles' bounds in the choice of the frame."""
    if isinstance(obstacles, PreparedScene3D):
        return obstacles
    obs = tuple(as_solid(o, f"obstacles[{i}]", obstacle=True) for i, o in enumerate(obstacles))
    b = None if bounds is None else np.asarray(bounds, dtype=float).reshape(2, 3)
    boxes = solid_boxes(obs)
    parts = [boxes] if len(obs) else []
    if b is not None:
        parts.append(b[None])
    if parts:
        B = np.concatenate(parts)
        lo, hi = B[:, 0].min(axis=0), B[:, 1].max(axis=0)
        centre = 0.5 * (lo + hi)
        extent = float((hi - lo).max())
        scale = float(2.0 ** np.round(np.log2(extent))) if np.isfinite(extent) and extent > 0 else 1.0
    else:
        centre, scale = np.zeros(3), 1.0
    fld = ObstacleField(obs, frame=(centre, scale))
    if fld.n_parts:
        mid = 0.5 * (fld.lo + fld.hi)
        half = 0.5 * np.linalg.norm(fld.hi - fld.lo, axis=1)
        tree = cKDTree(mid)
    else:
        half, tree = np.zeros(0), None
    world_abs = float(np.abs(boxes).max()) if len(obs) else 0.0
    return PreparedScene3D(obs, centre, scale, fld, tree, half, float(half.max(initial=0.0)),
                           part_dop_minima(fld), world_abs, boxes, b)
