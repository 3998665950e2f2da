"""Prepared spatial scenes and bodies: what a certified 3-D check builds once and reuses.

A :class:`PreparedScene3D` holds the obstacles in one well-conditioned frame ``x -> (x -
centre) / scale`` (centre and extent of the scene's bounds, ``scale`` a power of two so that
scaling is exact; fcl's tolerances are absolute), their parts with boxes, k-DOP values and a
k-d tree over the parts (the broad phase), and -- built on first use -- the exact witness scene
(fcl objects) per body.  A :class:`PreparedBody3D` holds the body's hierarchy of convex covers.

Caches are keyed by content, never by object identity: a prepared body by :func:`body_key` (a
hash of the solid's kind, pose, parameters, semantics and its vertex and face bytes), a
trimesh mesh given as it is by :func:`~ratmotion.geometry.mesh_semantics.mesh_digest` of its arrays
(taken once per call, about 1 ms per MB of vertices and faces: a mesh changed in place, by
``apply_translation`` or by a write through any numpy view, is prepared anew), the witness
scenes of a prepared scene by :func:`body_key`, and the scenes that
:func:`~ratmotion.geometry.certify3d.certify_spatial` prepares for plain sequences by
:func:`scene_key`.  A :class:`~ratmotion.geometry.solids.Solid` is itself a snapshot (its own
read-only vertex and face arrays, copied when it is made), so a prepared scene or body is a
snapshot of the content it was prepared from; pass one to skip the hashing.

:func:`ratmotion.geometry.certify3d.certify_spatial` accepts either, and prepares (and caches)
them itself when given plain solids: a one-shot check pays the preparation once, a planner or a
batch worker that checks many motions in the same scene pays it once per scene.  Both objects
pickle by their inputs (fcl objects do not pickle) and are rebuilt in a worker.

The body cover
--------------
A convex body (a primitive, or a solid mesh that is exactly convex) is one part (its hull
vertices grown by its rounding).  Any other mesh body (a non-convex solid, or a surface) is
covered by its triangles in a complete binary hierarchy: a top-down median split
(each group halved along its longest box side, so every node is a compact patch; the runs of
a Morton order can straddle octants, and their boxes then span the hole of a ring), each inner node
covered by the smaller of two boxes of its triangles' vertices (along its principal axes, or
along an approximate diameter and the widest direction normal to it: principal axes of an
arc of a tube fall anywhere in the plane of its tied variances), or by the vertices
themselves when there are at most eight.  Every node's cover contains the surface of its
subtree, so a free verdict for all leaves proves that the body's surface never meets an
obstacle, and the check's containment test at the start (a part of an obstacle inside a solid
body, or a part of the body inside a solid obstacle, at one time) completes the proof for the
volume.  The split costs one sort per level; covers are computed on first use, only for the
nodes a check reaches.
"""

from __future__ import annotations

import hashlib
from collections import OrderedDict
from itertools import chain
from dataclasses import dataclass, field
from typing import Any, Sequence

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.spatial import cKDTree

from ratmotion.geometry.convex_parts import ObstacleField
from ratmotion.geometry.exact_scene import ExactScene
from ratmotion.geometry.inputs import obstacle_solids
from ratmotion.geometry.mesh_semantics import mesh_digest
from ratmotion.geometry.separation3d import DOP_DIRECTIONS_3D, part_dop_minima
from ratmotion.geometry.solids import Solid, as_solid, solid_boxes

__all__ = ["PreparedBody3D", "PreparedScene3D", "prepare_body3d", "prepare_scene3d", "body_key",
           "scene_key"]

#: Bodies kept in the preparation cache (least recently used dropped first).
BODY_CACHE_SIZE = 64
#: Witness scenes (one per body geometry) kept by a prepared scene.
EXACT_CACHE_SIZE = 8


def body_key(s: Solid) -> str:
    """A hash (SHA-256) of a solid's geometry and semantics (kind, pose, parameters, core,
    rounding, convexity, closedness, ``is_solid``, parts, and for meshes the vertex and face
    bytes).  A Solid's arrays are read-only copies, so its key is computed once and kept on
    it."""
    key = s.__dict__.get("_body_key")
    if key is None:
        key = _content_key(s)
        object.__setattr__(s, "_body_key", key)  # (frozen dataclass: not a field)
    return key


def _content_key(s: Solid) -> str:
    h = hashlib.sha256()
    h.update(s.kind.encode())
    flags = np.array([s.rounding, float(s.convex), float(s.watertight), float(s.is_solid)])
    for a in (s.pose, s.core, flags, s.parts):
        h.update(np.ascontiguousarray(a, dtype=float).tobytes())
    for key in sorted(s.params):
        h.update(key.encode())
        h.update(np.ascontiguousarray(s.params[key], dtype=float).tobytes())
    if s.kind == "mesh":
        h.update(mesh_digest(s.vertices, s.faces).encode())
    return h.hexdigest()


def _input_key(shape: Any) -> str | None:
    """The content key of a body or obstacle as given: :func:`body_key` of a Solid, the
    :func:`~ratmotion.geometry.mesh_semantics.mesh_digest` of a trimesh mesh (converted with the
    default semantics, which depend on its content only), None for anything else (not
    cached)."""
    import trimesh

    if isinstance(shape, Solid):
        return "solid:" + body_key(shape)
    if type(shape) is trimesh.Trimesh:
        return "trimesh:" + mesh_digest(shape.vertices, shape.faces)
    return None


def scene_key(obstacles: Sequence[Any]) -> tuple[str, ...] | None:
    """The content key of a sequence of obstacles as given (Solids or trimesh meshes), None
    when one of them has none (it is then prepared every time)."""
    keys = tuple(_input_key(o) for o in obstacles)
    return None if any(k is None for k in keys) else keys


@dataclass(frozen=True, eq=False)
class PreparedBody3D:
    """The body's hierarchy of convex covers, in the body frame (world units).

    Covers are computed on first use, node by node (:meth:`covers`), and kept: a check
    descends only where obstacles are near, so most of a large mesh's hierarchy is never
    built.

    Attributes
    ----------
    solid : Solid
    children : (N, 2)
        Child nodes in heap order (children of ``i``: ``2i + 1``, ``2i + 2``), ``(-1, -1)``
        for leaves; node 0 is the root.
    rounding : float
        Radius added to every cover (spheres, capsules).
    solid_cover : bool
        Whether the leaves cover the volume (convex bodies) or only the surface.
    key : str
        :func:`body_key` of the solid.
    """

    solid: Solid
    children: NDArray[np.int64]
    rounding: float
    solid_cover: bool
    key: str
    _tris: NDArray[np.float64] | None = field(repr=False, default=None)
    _store: dict = field(repr=False, default_factory=dict)

    def __reduce__(self):
        return (prepare_body3d, (self.solid,))

    def covers(self, nodes: ArrayLike) -> tuple[NDArray, NDArray, NDArray]:
        """``(points (n, m, 3), centres (n, 3), sizes (n,))`` of ``nodes``: the cover point
        sets (padded by repetition), their mean points and largest box sides."""
        nodes = np.asarray(nodes, dtype=np.int64)
        st = self._store
        lack = ~st["have"][nodes]
        if lack.any():
            missing = np.unique(nodes[lack])
            st["points"][missing] = _node_covers(self._tris, missing)
            pts = st["points"][missing]
            st["centres"][missing] = pts.mean(axis=1)
            st["sizes"][missing] = np.ptp(pts, axis=1).max(axis=1)
            st["have"][missing] = True
        return st["points"][nodes], st["centres"][nodes], st["sizes"][nodes]

    @property
    def points(self) -> NDArray[np.float64]:
        """Covers of all nodes (N, m, 3) (builds the whole hierarchy)."""
        return self.covers(np.arange(len(self.children)))[0]

    @property
    def centres(self) -> NDArray[np.float64]:
        """Mean cover points of all nodes (N, 3)."""
        return self.covers(np.arange(len(self.children)))[1]

    @property
    def sizes(self) -> NDArray[np.float64]:
        """Largest box sides of all node covers (N,)."""
        return self.covers(np.arange(len(self.children)))[2]


def _median_split_order(c: NDArray, L: int) -> NDArray[np.int64]:
    """An order of the points ``c`` (T, 3), padded to ``2**L`` by repeating some, in
    which every aligned run of ``2**(L - lv)`` is one group of a top-down split: each group
    is halved at the median of its coordinates along its longest box side (batched over the
    groups of a level), so the groups of every level are compact (a Morton order's runs can
    straddle octants, and their boxes then span the holes of ring-like bodies)."""
    T = len(c)
    order = np.arange(T, dtype=np.int64)
    if 2**L > T:  # duplicates spread evenly (each sorts beside its original)
        order = np.sort(np.concatenate([order, np.arange(2**L - T, dtype=np.int64) * T // (2**L - T)]))
    for lv in range(L):
        G = 2**lv
        P = c[order].reshape(G, -1, 3)
        axis = np.argmax(np.ptp(P, axis=1), axis=1)  # the group's longest box side
        within = np.argsort(P[np.arange(G), :, axis], axis=1, kind="stable")
        order = order.reshape(G, -1)[np.arange(G)[:, None], within].ravel()
    return order


_CORNERS = np.array([[i, j, k] for i in (0, 1) for j in (0, 1) for k in (0, 1)], dtype=float)


def _diameter_frames(Q: NDArray) -> NDArray:
    """Orthonormal frames (G, 3, 3), columns as axes, of centred point groups Q (G, m, 3):
    the first axis from a point farthest from the centroid to the point farthest from it (an
    approximate diameter), the second likewise within the plane normal to the first, the
    third their cross product.  Groups whose principal variances nearly tie (arcs of a
    tube) get boxes along their chords this way, where principal axes fall anywhere."""
    G = len(Q)
    g = np.arange(G)

    def far_pair(X: NDArray) -> NDArray:
        p = X[g, np.argmax((X * X).sum(axis=2), axis=1)]
        D = X - p[:, None, :]
        d = D[g, np.argmax((D * D).sum(axis=2), axis=1)]
        n = np.linalg.norm(d, axis=1, keepdims=True)
        return np.where(n > 0, d / np.where(n > 0, n, 1.0), np.eye(3)[:1])

    a = far_pair(Q)
    R = Q - np.matmul(Q, a[:, :, None]) * a[:, None, :]
    b = far_pair(R)
    b -= np.einsum("gi,gi->g", b, a)[:, None] * a
    nb = np.linalg.norm(b, axis=1, keepdims=True)
    fallback = np.cross(a, np.eye(3)[np.argmin(np.abs(a), axis=1)])
    b = np.where(nb > 1e-6, b / np.where(nb > 0, nb, 1.0), fallback / np.linalg.norm(fallback, axis=1, keepdims=True))
    return np.stack([a, b, np.cross(a, b)], axis=2)


#: Points of a group used to choose its box frame (a strided sample of larger groups; the
#: box itself always contains every point).
FRAME_SAMPLE = 192


def _obb_corners(P: NDArray) -> NDArray:
    """Corners (G, 8, 3) of boxes containing point groups P (G, m, 3): of the box along the
    group's principal axes (batched eigh of the covariances) and the one along its
    :func:`_diameter_frames` (both chosen on at most :data:`FRAME_SAMPLE` of its points), the
    one of least volume.  A box contains its group whatever the axes, so rounding of the axes
    only loosens it; the corners are pushed out by a relative 1e-12 of the group's size
    against the rounding of the projections."""
    G, m = P.shape[:2]
    PT = np.ascontiguousarray(P.transpose(0, 2, 1))  # (G, 3, m): reductions along the last axis
    c = PT.mean(axis=2)
    QT = PT - c[:, :, None]
    S = np.ascontiguousarray(QT[:, :, :: -(-m // FRAME_SAMPLE)].transpose(0, 2, 1)) if m > FRAME_SAMPLE \
        else QT.transpose(0, 2, 1)
    _, V1 = np.linalg.eigh(np.matmul(S.transpose(0, 2, 1), S))  # columns: axes
    F = np.concatenate([V1, _diameter_frames(S)], axis=2)  # (G, 3, 6)
    proj = np.matmul(F.transpose(0, 2, 1), QT)  # (G, 6, m)
    lo, hi = proj.min(axis=2), proj.max(axis=2)
    vol = np.prod((hi - lo).reshape(G, 2, 3), axis=2)
    k = (vol[:, 1] < vol[:, 0]).astype(np.int64)[:, None] * 3 + np.arange(3)  # (G, 3)
    g = np.arange(G)[:, None]
    V, lo, hi = F.transpose(0, 2, 1)[g, k].transpose(0, 2, 1), lo[g, k], hi[g, k]
    pad = 1e-12 * (np.maximum(np.abs(lo), np.abs(hi)).max(axis=1) + np.abs(c).max(axis=1))[:, None]
    lo, hi = lo - pad, hi + pad
    box = lo[:, None, :] + _CORNERS[None] * (hi - lo)[:, None, :]
    return c[:, None, :] + np.matmul(box, V.transpose(0, 2, 1))


def _surface_order(tris: NDArray) -> tuple[NDArray, NDArray]:
    """Triangles (2^L, 3, 3) in the order of :func:`_median_split_order` and the children
    (2^(L+1) - 1, 2) of the complete binary hierarchy over them (heap order, root first)."""
    T = len(tris)
    L = int(np.ceil(np.log2(max(T, 1))))
    V = np.ascontiguousarray(tris[_median_split_order(tris.mean(axis=1), L)])
    N = 2 ** (L + 1) - 1
    children = np.full((N, 2), -1, dtype=np.int64)
    inner = np.arange(2**L - 1)
    children[inner, 0] = 2 * inner + 1
    children[inner, 1] = 2 * inner + 2
    return V, children


def _node_covers(tris: NDArray | None, nodes: NDArray) -> NDArray:
    """Covers (n, 8, 3) of hierarchy nodes over ordered triangles ``tris`` (2^L, 3, 3): a
    node at depth d holds the run of ``2^(L-d)`` triangles at ``(i + 1 - 2^d) 2^(L-d)``;
    nodes of one or two triangles are covered by their vertices, larger ones by
    :func:`_obb_corners` of their vertices (batched per depth)."""
    L = int(np.log2(len(tris)))
    depth = np.frexp((nodes + 1).astype(float))[1] - 1
    out = np.empty((len(nodes), 8, 3))
    for d in np.unique(depth):
        sel = np.flatnonzero(depth == d)
        g = 2 ** (L - int(d))
        start = (nodes[sel] + 1 - 2 ** int(d)) * g
        P = tris[start[:, None] + np.arange(g)].reshape(len(sel), 3 * g, 3)
        if 3 * g <= 8:
            out[sel] = np.concatenate([P, P[:, :1].repeat(8 - 3 * g, axis=1)], axis=1)
        else:
            out[sel] = _obb_corners(P)
    return out


def _surface_tree(tris: NDArray) -> tuple[NDArray, NDArray]:
    """Covers (N, 8, 3) and children (N, 2) of the whole hierarchy over triangles (T, 3, 3)
    (:func:`_surface_order`, :func:`_node_covers`), root first."""
    V, children = _surface_order(tris)
    return _node_covers(V, np.arange(len(children))), children


_BODY_CACHE: "OrderedDict[str, PreparedBody3D]" = OrderedDict()


def prepare_body3d(body: Solid | PreparedBody3D) -> PreparedBody3D:
    """The prepared body (from the cache when a body of the same content was prepared: the
    same :func:`body_key`, or a trimesh mesh of the same vertex and face bytes)."""
    if isinstance(body, PreparedBody3D):
        return body
    raw = _input_key(body) if not isinstance(body, Solid) else None
    hit = _BODY_CACHE.get(raw) if raw is not None else None
    if hit is not None:
        _BODY_CACHE.move_to_end(raw)
        return hit
    body = as_solid(body)
    key = body_key(body)
    hit = _BODY_CACHE.get(key)
    if hit is not None:
        _BODY_CACHE.move_to_end(key)
        if raw is not None:
            _BODY_CACHE[raw] = hit
        return hit
    if body.convex:
        pts = np.asarray(body.core, float)[None]
        children = np.full((1, 2), -1, dtype=np.int64)
        store = {"points": pts, "have": np.ones(1, bool), "centres": pts.mean(axis=1),
                 "sizes": np.ptp(pts, axis=1).max(axis=1)}
        prep = PreparedBody3D(body, children, float(body.rounding), True, key, None, store)
    else:
        V, children = _surface_order(body.triangles)
        N = len(children)
        store = {"points": np.empty((N, 8, 3)), "have": np.zeros(N, bool),
                 "centres": np.empty((N, 3)), "sizes": np.empty(N)}
        prep = PreparedBody3D(body, children, 0.0, False, key, V, store)
    children.setflags(write=False)
    _BODY_CACHE[key] = prep
    if raw is not None:
        _BODY_CACHE[raw] = prep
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
        :func:`~ratmotion.geometry.separation3d.part_dop_minima` of the parts (the whole
        table; a check asks :meth:`dop_rows` for the parts it meets, computed on first use).
    world_abs : float
        Largest absolute world coordinate of the obstacles (for rounding margins).
    world_boxes : (n, 2, 3)
        The obstacles' boxes in the world frame.
    bounds : (2, 3) or None
        The bounds the frame was made from, besides the obstacles.
    classes : tuple of (cKDTree, (p,) int array, float)
        The parts split by size (:data:`SIZE_SPLIT`): each class's k-d tree over its box
        centres, its parts' indices and its largest half diagonal, so that a broad-phase query
        grows its radius by its own class's largest part only (:meth:`near_pairs`).
    """

    obstacles: tuple[Solid, ...]
    centre: NDArray[np.float64]
    scale: float
    field: ObstacleField
    kdtree: Any
    part_half: NDArray[np.float64]
    max_half: float
    world_abs: float
    world_boxes: NDArray[np.float64]
    bounds: NDArray[np.float64] | None = None
    classes: tuple = ()
    _exact: dict = field(default_factory=dict, repr=False)
    _dop: dict = field(default_factory=dict, repr=False)

    def near_pairs(self, rows: NDArray, mid: NDArray, extra: NDArray) -> tuple[NDArray, NDArray]:
        """Broad phase: ``(pi, pj)``, every (row, part) pair where the part's box centre lies
        within ``extra + h`` of the row's centre ``mid``, ``h`` the largest half diagonal of the
        part's size class.  A part left out is farther from ``mid`` than ``extra`` beyond its
        own half diagonal, so its box is farther than ``extra - (the row's half diagonal)``
        from a box of centre ``mid``, as with one tree queried with the largest part's."""
        rows = np.asarray(rows, dtype=np.int64)
        pis, pjs = [np.empty(0, np.int64)], [np.empty(0, np.int64)]
        for tree, index, top in self.classes:
            lists = tree.query_ball_point(mid, extra + top)
            counts = np.fromiter(map(len, lists), dtype=np.int64, count=len(rows))
            pis.append(np.repeat(rows, counts))
            pjs.append(index[np.fromiter(chain.from_iterable(lists), dtype=np.int64, count=int(counts.sum()))])
        return np.concatenate(pis), np.concatenate(pjs)

    def count_near(self, mid: NDArray, extra: NDArray) -> NDArray:
        """How many parts :meth:`near_pairs` would return for each centre."""
        total = np.zeros(len(mid), dtype=np.int64)
        for tree, _, top in self.classes:
            total += np.asarray(tree.query_ball_point(mid, extra + top, return_length=True), dtype=np.int64)
        return total

    def dop_rows(self, parts: ArrayLike) -> NDArray[np.float64]:
        """The (P, 26) k-DOP table with the rows of ``parts`` computed (others are NaN until
        asked for: a NaN bound never settles a pair)."""
        st = self._dop
        if not st:
            st["table"] = np.full((self.field.n_parts, len(DOP_DIRECTIONS_3D)), np.nan)
            st["have"] = np.zeros(self.field.n_parts, bool)
        parts = np.asarray(parts, dtype=np.int64)
        lack = ~st["have"][parts]
        if lack.any():
            missing = np.unique(parts[lack])
            st["table"][missing] = part_dop_minima(self.field, missing)
            st["have"][missing] = True
        return st["table"]

    @property
    def dop(self) -> NDArray[np.float64]:
        return self.dop_rows(np.arange(self.field.n_parts)).copy()

    def exact(self, body: Solid, key: str | None = None) -> ExactScene:
        """The exact witness scene of ``body`` among the obstacles (world frame), built once
        per body content (``key``: its :func:`body_key`, computed when not given)."""
        key = body_key(body) if key is None else key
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
    obs = tuple(obstacle_solids(obstacles))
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
                           world_abs, boxes, b, _size_classes(mid if fld.n_parts else None, half, tree))


#: Parts above this quantile of the half diagonals form a size class of their own when the
#: split at least halves the other parts' largest half diagonal (a few floor and wall
#: triangles spanning an OMPL.app apartment made every hull's query return half the scene).
SIZE_SPLIT = 0.95


def _size_classes(mid: NDArray | None, half: NDArray, tree: Any) -> tuple:
    if mid is None or len(half) == 0:
        return ()
    top = float(half.max())
    cut = float(np.quantile(half, SIZE_SPLIT)) if len(half) >= 64 else top
    if not cut < 0.5 * top:
        return ((tree, np.arange(len(half)), top),)
    out = []
    for sel in (half <= cut, half > cut):
        index = np.flatnonzero(sel)
        out.append((cKDTree(mid[index]), index, float(half[index].max())))
    return tuple(out)
