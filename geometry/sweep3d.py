"""Two-sided bounds on the volume swept by a moving solid (Wagner 1995, Remark 3 and Figure 3,
carried to 3-D).

*Outer bound*: on every Bezier piece with positive weights each convex part ``P`` of a cover
of the body stays in the hull of its control positions ``E_j P / w_j`` (affine maps preserve
hulls), so the union of these hulls over the pieces of a refinement contains the swept
volume; uniform de Casteljau refinement makes it converge to the volume swept by the parts.
A convex body is its own part (circumscribing polytopes for spheres, cylinders and capsules);
a non-convex watertight body is cut by planes into pieces (:func:`convex_cover`) whose hulls
cover it.

*Inner bound*: the union of the body's *inscribed* mesh at many parameter values (each position
lies in the swept volume) and, for a convex body, of one *filler* per piece
(:func:`piece_fillers`): the inscribed body at the piece's start, shrunk by a certified
margin and translated along the piece's displacement.  A filler lies in the swept volume by a
crossing argument (see :func:`piece_fillers`), and it is exact for straight translations,
where sampled positions alone need a spacing below the body's length.

Both unions are watertight manifold3d meshes computed in float64 (``Mesh64``; trimesh's
boolean path casts to float32); the outer union is formed piece by piece (the hulls of one
piece first), which keeps the boolean cheap.  The refinement stops when the gap is reached,
at ``max_level``, at ``max_hulls``, or when the next level would exceed ``time_limit``; the
result says which (``stop_reason``) and why (``reason``).  :func:`write_mesh` writes the meshes
to STL, GLB, OBJ or PLY.
"""

from __future__ import annotations

import heapq
import warnings
from collections import OrderedDict
from dataclasses import dataclass
from math import comb
from pathlib import Path
from time import perf_counter
from typing import Any

import manifold3d
import numpy as np
import trimesh
from numpy.typing import NDArray
from scipy.spatial import ConvexHull, QhullError

from ratmotion.geometry.certify3d import control_points3d
from ratmotion.geometry.hulls import evaluate_segments, split_pieces
from ratmotion.geometry.pieces import checked_segments
from ratmotion.geometry.prepared3d import body_key
from ratmotion.geometry.inputs import check_integer, check_number, check_time_limit, spatial_segments
from ratmotion.geometry.solids import Solid, as_solid
from ratmotion.errors import InvalidInputError
from ratmotion.motions.rational import readonly_array
from ratmotion.motions.tolerances import require_in_range

__all__ = [
    "DEFAULT_TIME_LIMIT",
    "SweptVolume",
    "swept_volume",
    "sweep_bezier3d",
    "sweep_parts",
    "convex_cover",
    "piece_fillers",
    "rigid_pieces",
    "inner_mesh",
    "write_mesh",
    "manifold_from_mesh",
    "hull_manifold",
    "mesh_from_manifold",
]

#: Relative rounding margin of the fillers (times the largest coordinate plus the body's
#: diameter): covers the evaluation of control points, inverses and hulls in float64.
FILLER_MARGIN = 1e-9


@dataclass(frozen=True, eq=False)
class SweptVolume:
    """Two-sided bound on a swept volume.

    Attributes
    ----------
    lower, upper : float
        Volumes of the inner and outer bound (``lower <= swept volume <= upper``).
    gap : float
        ``(upper - lower) / upper`` (0 when both vanish).
    lower_mesh, upper_mesh : trimesh.Trimesh
        The two unions, watertight.
    converged : bool
        Whether ``gap <= rel_gap`` was reached.
    level : int
        Bisection level of the final outer bound (pieces per Bezier segment: 2**level).
    hulls : int
        Hulls in the final outer union.
    samples : int
        Body positions in the final inner union.
    seconds : float
    stop_reason : str
        ``""`` when converged, else why the refinement side with the larger last gain could not
        go on (the other side could not either): ``"levels"`` (``max_level`` reached),
        ``"hulls"`` (the next level would exceed ``max_hulls``), ``"samples"`` (doubling the
        positions would exceed ``max_samples``) or ``"time"`` (the next step would end past
        ``time_limit``).
    reason : str
        One sentence: the gap reached and why the refinement stopped (empty when converged).
    fillers : int
        Filler hulls in the final inner union.
    """

    lower: float
    upper: float
    gap: float
    lower_mesh: trimesh.Trimesh
    upper_mesh: trimesh.Trimesh
    converged: bool
    level: int
    hulls: int
    samples: int
    seconds: float
    stop_reason: str = ""
    reason: str = ""
    fillers: int = 0

    #: What the bounds measure (the planar sweep reports "area").
    measure = "volume"


def manifold_from_mesh(vertices: NDArray, faces: NDArray) -> manifold3d.Manifold:
    """A float64 manifold3d solid from a watertight triangle mesh."""
    return manifold3d.Manifold(manifold3d.Mesh64(
        vert_properties=np.ascontiguousarray(vertices, dtype=np.float64),
        tri_verts=np.ascontiguousarray(faces, dtype=np.uint64)))


def mesh_from_manifold(m: manifold3d.Manifold) -> trimesh.Trimesh:
    """The triangle mesh of a manifold3d solid (float64)."""
    mm = m.to_mesh64()
    v = np.asarray(mm.vert_properties, dtype=float)[:, :3]
    f = np.asarray(mm.tri_verts, dtype=np.int64).reshape(-1, 3)
    return trimesh.Trimesh(v, f, process=False)


def hull_manifold(points: NDArray) -> manifold3d.Manifold:
    """The convex hull of ``points`` as a float64 manifold3d solid, triangulated by Qhull in
    double precision (manifold3d's own ``hull_points`` works to float precision and can lose
    a few percent of a thin hull far from the origin); flat point sets give the empty solid."""
    P = np.ascontiguousarray(points, dtype=float)
    try:
        h = ConvexHull(P)
    except QhullError:  # coplanar or too few points: no volume
        return manifold3d.Manifold()
    tri = h.simplices
    x = P[tri]
    nrm = np.cross(x[:, 1] - x[:, 0], x[:, 2] - x[:, 0])
    tri = np.where((np.einsum("ij,ij->i", nrm, h.equations[:, :3]) < 0)[:, None], tri[:, ::-1], tri)
    used, inv = np.unique(tri, return_inverse=True)
    return manifold_from_mesh(P[used], inv.reshape(-1, 3))


def _vertices(m: manifold3d.Manifold) -> NDArray[np.float64]:
    return np.asarray(m.to_mesh64().vert_properties, dtype=float)[:, :3]


def _circumscribed_sphere(radius: float, subdivisions: int) -> NDArray:
    ico = trimesh.creation.icosphere(subdivisions=subdivisions, radius=1.0)
    inr = np.min(np.einsum("ij,ij->i", ico.face_normals, ico.triangles[:, 0]))
    return np.asarray(ico.vertices) * (radius / inr) * (1 + 1e-12)


def sweep_parts(body: Solid, resolution: int = 4) -> list[NDArray[np.float64]]:
    """Convex vertex sets whose hulls cover a *convex* body's volume, with finer circumscribing
    polytopes than the certified check uses (``resolution``: icosphere subdivisions of sphere
    covers; cylinders get ``16 * 2**resolution // 2`` sections)."""
    kind, p = body.kind, body.params
    m = body.pose
    place = lambda x: x @ m[1:, 1:].T + m[1:, 0]  # noqa: E731
    if kind == "sphere":
        return [place(_circumscribed_sphere(p["radius"], resolution))]
    if kind == "capsule":
        s = _circumscribed_sphere(p["radius"], resolution)
        h = p["height"] / 2
        return [place(np.vstack([s + [0, 0, h], s - [0, 0, h]]))]
    if kind == "cylinder":
        n = 8 * 2**resolution
        a = 2 * np.pi * np.arange(n) / n
        rc = p["radius"] / np.cos(np.pi / n) * (1 + 1e-12)
        ring = np.c_[rc * np.cos(a), rc * np.sin(a)]
        h = p["height"] / 2
        return [place(np.vstack([np.c_[ring, np.full(n, -h)], np.c_[ring, np.full(n, h)]]))]
    return [np.asarray(body.core, float)]


def _split_planes(v: NDArray, planes: NDArray) -> list[tuple[NDArray, float]]:
    """Candidate cutting planes of a piece with vertices ``v``: its three principal
    directions and the three axes through the vertex mean, and the piece's own face planes
    (``planes``: unit normal, offset) when there are at most 32 of them."""
    c = v.mean(axis=0)
    _, vec = np.linalg.eigh(np.cov((v - c).T))
    dirs = np.vstack([vec.T, np.eye(3)])
    out = [(d, float(d @ c)) for d in dirs]
    if len(planes) <= 32:
        out += [(pl[:3], float(pl[3])) for pl in planes]
    return out


def _face_planes(m: manifold3d.Manifold) -> NDArray[np.float64]:
    """(q, 4) distinct face planes (unit normal, offset) of a manifold, rounded to 1e-9."""
    mesh = mesh_from_manifold(m)
    n = np.asarray(mesh.face_normals, float)
    off = np.einsum("ij,ij->i", n, np.asarray(mesh.triangles, float)[:, 0])
    scale = max(1.0, float(np.abs(mesh.vertices).max()))
    keys = np.round(np.c_[n, off / scale], 9)
    _, idx = np.unique(keys, axis=0, return_index=True)
    return np.c_[n[idx], off[idx]]


#: Convex covers kept by :func:`convex_cover` (by body geometry and options; least recently
#: used dropped first).
COVER_CACHE_SIZE = 32
_COVER_CACHE: "OrderedDict[tuple, tuple[NDArray, ...]]" = OrderedDict()


def convex_cover(body: Solid, *, max_parts: int = 48, rel_excess: float = 1e-3,
                 resolution: int = 4) -> list[NDArray[np.float64]]:
    """Convex vertex sets whose hulls cover the body's volume (read-only arrays).

    A convex body gives :func:`sweep_parts`.  A non-convex watertight body is cut by planes
    (manifold3d, exact pieces of the body); the piece whose hull exceeds it most is cut next,
    by the candidate plane (principal directions, axes, the piece's own face planes) that
    leaves the least total excess, until the hulls exceed the body by at most ``rel_excess``
    of its volume or there are ``max_parts`` pieces.  The pieces tile the body, so the hulls
    of their vertices cover it (a looser cover only loosens the outer bound).  A cover is
    computed once per body geometry (:func:`~ratmotion.geometry.prepared3d.body_key`) and
    options, and kept for later sweeps of the same body.
    """
    key = (body_key(body), int(max_parts), float(rel_excess), int(resolution))
    hit = _COVER_CACHE.get(key)
    if hit is None:
        hit = tuple(readonly_array(p) for p in _convex_cover(body, max_parts, rel_excess, resolution))
        _COVER_CACHE[key] = hit
        while len(_COVER_CACHE) > COVER_CACHE_SIZE:
            _COVER_CACHE.popitem(last=False)
    _COVER_CACHE.move_to_end(key)
    return list(hit)


def _convex_cover(body: Solid, max_parts: int, rel_excess: float, resolution: int) -> list[NDArray[np.float64]]:
    """:func:`convex_cover`, computed."""
    if body.convex:
        return sweep_parts(body, resolution)
    if not body.watertight:
        raise InvalidInputError("body: mesh is not watertight, so it has no volume to sweep")
    whole = manifold_from_mesh(body.mesh.vertices, body.mesh.faces)
    total = float(whole.volume())

    def entry(m: manifold3d.Manifold) -> tuple[float, NDArray]:
        # the excess only steers the cuts: manifold3d's float-precision hull is enough here
        v = _vertices(m)
        return max(0.0, float(manifold3d.Manifold.hull_points(v).volume()) - float(m.volume())), v

    heap: list = []
    count = 0
    for m in whole.decompose():
        if m.volume() > 0:
            ex, hv = entry(m)
            heap.append((-ex, count, m, hv))
            count += 1
    heapq.heapify(heap)
    while len(heap) < max_parts and -sum(h[0] for h in heap) > rel_excess * total:
        neg, _, m, hv = heapq.heappop(heap)
        best = None
        for n, off in _split_planes(_vertices(m), _face_planes(m)):
            a, b = m.split_by_plane(n, off)
            kids = [q for side in (a, b) for q in side.decompose() if q.volume() > 0]
            if len(kids) < 2:
                continue
            scored = [entry(q) + (q,) for q in kids]
            ex = sum(s[0] for s in scored)
            if best is None or ex < best[0]:
                best = (ex, scored)
        if best is None or best[0] > -neg * (1 + 1e-9):
            heapq.heappush(heap, (0.0, count, m, hv))  # every cut adds excess: keep the piece
            count += 1
            if all(h[0] == 0.0 for h in heap):
                break
            continue
        for ex, hv2, q in best[1]:
            heapq.heappush(heap, (-ex, count, q, hv2))
            count += 1
    return [_vertices(hull_manifold(h[3])) for h in sorted(heap, key=lambda h: h[1])]


def inner_mesh(body: Solid, resolution: int = 4) -> trimesh.Trimesh:
    """A mesh inscribed in the body (vertices on its surface), finer for round primitives."""
    kind, p = body.kind, body.params
    if kind == "sphere":
        mesh = trimesh.creation.icosphere(subdivisions=resolution, radius=p["radius"])
    elif kind == "capsule":
        ico = np.asarray(trimesh.creation.icosphere(subdivisions=resolution, radius=p["radius"]).vertices)
        h = p["height"] / 2
        mesh = trimesh.convex.convex_hull(np.vstack([ico + [0, 0, h], ico - [0, 0, h]]))
    elif kind == "cylinder":
        mesh = trimesh.creation.cylinder(radius=p["radius"], height=p["height"],
                                         sections=8 * 2**resolution)
    else:
        return body.mesh
    t = np.eye(4)
    t[:3, :3] = body.pose[1:, 1:]
    t[:3, 3] = body.pose[1:, 0]
    mesh.apply_transform(t)
    return mesh


def _union(ms: list[manifold3d.Manifold]) -> manifold3d.Manifold:
    ms = [m for m in ms if not m.is_empty()]
    if not ms:
        return manifold3d.Manifold()
    return manifold3d.Manifold.batch_boolean(ms, manifold3d.OpType.Add)


def _product_weights(k: int) -> NDArray[np.float64]:
    """(k+1, k+1, 2k+1) coefficients of the product of two degree-k Bernstein forms:
    ``B^k_a B^k_b = C(k, a) C(k, b) / C(2k, a+b) B^{2k}_{a+b}``."""
    out = np.zeros((k + 1, k + 1, 2 * k + 1))
    for a in range(k + 1):
        for b in range(k + 1):
            out[a, b, a + b] = comb(k, a) * comb(k, b) / comb(2 * k, a + b)
    return out


def rigid_pieces(ctrl: NDArray, tol: float = 1e-9) -> bool:
    """Whether the Bezier pieces are rigid motions: ``A(u)^T A(u) = w(u)^2 I`` as polynomials
    (compared coefficient by coefficient in the degree-2k Bernstein basis, relative ``tol``)."""
    k = ctrl.shape[1] - 1
    cab = _product_weights(k)
    w = ctrl[:, :, 0, 0]
    A = ctrl[:, :, 1:, 1:]
    AtA = np.einsum("abj,naki,nbkl->njil", cab, A, A)
    W2 = np.einsum("abj,na,nb->nj", cab, w, w)
    err = np.abs(AtA - W2[:, :, None, None] * np.eye(3)).max()
    return bool(err <= tol * max(1.0, float(np.abs(W2).max())))


def _filler_bounds(k: int, w: NDArray, d: NDArray, A: NDArray, R0: NDArray, p0: NDArray,
                   R1: NDArray, p1: NDArray, D: NDArray, L: NDArray,
                   box: NDArray) -> tuple[NDArray, NDArray]:
    """``(eps, lam)`` of :func:`piece_fillers` for each piece (before the rounding margin):
    the largest deviation of body-frame paths across ``e`` and the least advance along it,
    over the vertices of ``M_0 box + [0, 1] D``."""
    Dn = D / L[:, None]
    e = -np.einsum("nji,nj->ni", R0, Dn)  # body-frame direction -R0^T D/|D|
    X0 = np.einsum("nij,vj->nvi", R0, box) + p0[:, None]
    X = np.concatenate([X0, X0 + D[:, None]], axis=1)  # (n, 16, 3): region vertices
    y0 = np.einsum("nji,nvj->nvi", R0, X - p0[:, None])
    y1 = np.einsum("nji,nvj->nvi", R1, X - p1[:, None])
    lam = np.minimum(np.einsum("nvi,ni->nv", y1 - y0, e).min(axis=1), L)
    cab = _product_weights(k)
    Ax = np.einsum("naji,nvj->navi", A, X)  # A_a^T x
    Ad = np.einsum("naji,nbj->nabi", A, d)  # A_a^T d_b
    N = np.einsum("abj,nb,navi->njvi", cab, w, Ax) - np.einsum("abj,nabi->nji", cab, Ad)[:, :, None]
    W2 = np.einsum("abj,na,nb->nj", cab, w, w)
    dev = N - W2[:, :, None, None] * y0[:, None]
    dev -= np.einsum("njvi,ni->njv", dev, e)[..., None] * e[:, None, None]
    eps = (np.linalg.norm(dev, axis=3) / W2[:, :, None]).max(axis=(1, 2))
    return eps, lam


def piece_fillers(ctrl: NDArray, inner_vertices: NDArray, scale: float) -> list[NDArray[np.float64]]:
    """Convex vertex sets inside the volume swept by a convex body on each Bezier piece.

    Parameters
    ----------
    ctrl : (n, k+1, 4, 4) array
        Weight-first Bezier control matrices of rigid pieces, all weights > 0.
    inner_vertices : (m, 3) array
        Vertices of a convex polytope ``K`` inside the body (body frame).
    scale : float
        Largest coordinate plus the body's diameter (for the rounding margin).

    Returns
    -------
    list of (2m, 3) arrays (pieces whose filler is empty are left out).

    Notes
    -----
    For a world point ``x`` let ``y(u) = M(u)^{-1} x = A(u)^T (w(u) x - d(u)) / w(u)^2`` be its
    path in the body frame (``M = [[w, 0], [d, A]] / w``, ``A^T A = w^2 I``).  Let ``e`` be the
    body-frame direction in which world points move at the start (``-R_0^T`` times the
    displacement ``D`` of the centre of ``K``), ``lam <= e . (y(1) - y(0))`` and ``eps >=
    |P (y(u) - y(0))|`` for all ``u`` (``P`` projects orthogonally to ``e``).  For ``s`` in
    ``[0, lam]`` the path crosses the plane ``e . (z - y(0)) = s`` (continuity) within
    ``eps`` of ``c_s = y(0) + s e``; so if ``c_s`` lies in ``K`` shrunk by ``eps``, the path
    meets ``K`` and ``x`` is swept.  These ``x`` form ``M_0 (K - eps) + [0, lam] D / |D|``.
    Both bounds are taken over the vertices of the region ``M_0 box(K) + [0, 1] D`` that
    contains the filler (``e . (y(1) - y(0))`` is affine in ``x``, the projected deviation is
    convex in ``x``); the deviation over ``u`` is bounded by the Bernstein coefficients of its
    numerator (degree 2k) over those of ``w^2`` (all positive).  ``K - eps`` contains ``K``
    scaled by ``1 - eps / r`` about its centre ``c`` (``r``: distance from ``c`` to the
    nearest face plane of ``K``).
    """
    C = np.asarray(ctrl, dtype=float)
    n, k1 = C.shape[:2]
    k = k1 - 1
    K = np.asarray(inner_vertices, dtype=float)
    hull = ConvexHull(K)
    c = K[hull.vertices].mean(axis=0)
    r = float(np.min(-(hull.equations[:, :3] @ c + hull.equations[:, 3])))
    if not r > 0:
        return []
    lo, hi = K.min(axis=0), K.max(axis=0)
    box = np.array([[(lo, hi)[i][0], (lo, hi)[j][1], (lo, hi)[l][2]]
                    for i in (0, 1) for j in (0, 1) for l in (0, 1)])
    w = C[:, :, 0, 0]
    d = C[:, :, 1:, 0]
    A = C[:, :, 1:, 1:]
    R0, p0 = A[:, 0] / w[:, :1, None], d[:, 0] / w[:, :1]
    R1, p1 = A[:, -1] / w[:, -1:, None], d[:, -1] / w[:, -1:]
    D = (c @ R1.transpose(0, 2, 1) + p1) - (c @ R0.transpose(0, 2, 1) + p0)  # (n, 3)
    L = np.linalg.norm(D, axis=1)
    ok = L > 1e-12 * scale
    if not np.any(ok):
        return []
    sel = np.flatnonzero(ok)
    w, d, A, R0, p0, R1, p1, D, L = (a[sel] for a in (w, d, A, R0, p0, R1, p1, D, L))
    Dn = D / L[:, None]
    eps, lam = _filler_bounds(k, w, d, A, R0, p0, R1, p1, D, L, box)
    eps = eps + FILLER_MARGIN * scale
    out = []
    for i in np.flatnonzero((eps < r) & (lam > 0)):
        Ki = c + (1 - eps[i] / r) * (K - c)
        P = Ki @ R0[i].T + p0[i]
        out.append(np.vstack([P, P + lam[i] * Dn[i]]))
    return out


@dataclass(frozen=True, eq=False)
class _Sweep3D:
    """What one spatial sweep works with: the checked segments, the body's convex cover
    (parts padded to one size), its inscribed mesh, and the filler sets (the inscribed body
    of a convex body under a rigid motion, else none)."""

    br: NDArray
    C: NDArray
    parts: list
    V: NDArray
    iv: NDArray
    iff: NDArray
    fill_parts: list
    scale: float

    @classmethod
    def prepare(cls, breaks: NDArray, control: NDArray, body: Solid, resolution: int) -> "_Sweep3D":
        """Check the segments and the body (messages name the argument) and build the covers."""
        body = as_solid(getattr(body, "solid", body))  # a PreparedBody3D: its solid
        if not body.watertight:
            raise InvalidInputError("body: mesh is not watertight, so the swept volume is undefined")
        if body.kind == "mesh" and body.mesh.volume < 0:
            raise InvalidInputError("body: mesh is inside out (its faces point inwards: negative "
                                    "volume; trimesh's mesh.invert() turns it)")
        br, C = checked_segments(breaks, control, 4)
        with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
            big = float((np.abs(C).max(axis=(2, 3)) / C[:, :, 0, 0]).max())
        require_in_range(big)
        parts = convex_cover(body, resolution=resolution)
        inner = inner_mesh(body, resolution)
        iv, iff = np.asarray(inner.vertices, float), np.asarray(inner.faces)
        fill_parts = [iv] if body.convex and rigid_pieces(C) else []
        scale = big + float(np.ptp(iv, axis=0).max()) + float(np.abs(iv).max())
        m_max = max(len(p) for p in parts)
        V = np.array([np.vstack([p, np.repeat(p[:1], m_max - len(p), axis=0)]) for p in parts])
        return cls(br, C, parts, V, iv, iff, fill_parts, scale)

    def outer(self, ctrl: NDArray) -> manifold3d.Manifold:
        """Hull of every (piece, part), united piece by piece, then over the pieces."""
        n, k = len(ctrl), len(self.parts)
        P = control_points3d(np.repeat(ctrl, k, axis=0), np.tile(self.V, (n, 1, 1))).reshape(n, k, -1, 3)
        return _union([_union([hull_manifold(x) for x in Pi]) for Pi in P])

    def positions(self, ts: NDArray) -> list[manifold3d.Manifold]:
        """The inscribed body at the times ``ts``."""
        Ms = evaluate_segments(self.br, self.C, ts)
        placed = np.einsum("tij,vj->tvi", Ms[:, 1:, 1:], self.iv) + Ms[:, None, 1:, 0]
        return [manifold_from_mesh(x, self.iff) for x in placed]

    def filler_union(self, ctrl: NDArray) -> tuple[manifold3d.Manifold, int]:
        """Union of the fillers of the pieces ``ctrl`` and how many there are."""
        fs = [f for K in self.fill_parts for f in piece_fillers(ctrl, K, self.scale)]
        return _union([hull_manifold(f) for f in fs]), len(fs)


#: Default time budget of :func:`swept_volume` in seconds.
DEFAULT_TIME_LIMIT = 25.0

#: The clock of the time budget (seconds); tests replace it by a deterministic one.
_now = perf_counter


def _time_budget(time_limit: float | None, max_seconds: float | None) -> float:
    """The time budget from ``time_limit`` or its deprecated alias ``max_seconds`` (a
    DeprecationWarning; both at once are refused)."""
    if max_seconds is not None:
        if time_limit is not None:
            raise InvalidInputError("max_seconds: a deprecated alias of time_limit; give time_limit only")
        warnings.warn("max_seconds is deprecated: use time_limit", DeprecationWarning, stacklevel=3)
        return check_time_limit(max_seconds, "max_seconds")
    return check_time_limit(DEFAULT_TIME_LIMIT if time_limit is None else time_limit)


def _check_sweep_options(rel_gap: float, samples_per_piece: int, max_level: int, start_level: int,
                         max_hulls: int, resolution: int, max_samples: int) -> None:
    """Refuse options of :func:`sweep_bezier3d` that cannot work, naming the argument
    (numbers must be numbers: a string is refused)."""
    check_number("rel_gap", rel_gap, low=0.0, high=1.0, low_open=True, high_open=True)
    check_integer("samples_per_piece", samples_per_piece, low=1)
    check_integer("max_level", max_level, low=0)
    check_integer("start_level", start_level, low=0)
    check_integer("max_hulls", max_hulls, low=1)
    check_integer("resolution", resolution, low=0)
    check_integer("max_samples", max_samples, low=1)


def _halve(ctrl: NDArray) -> NDArray:
    """Both halves of every piece (de Casteljau at the midpoint), in order."""
    L, R = split_pieces(ctrl, 0.5)
    return np.stack([L, R], axis=1).reshape((2 * len(ctrl),) + ctrl.shape[1:])


def _bracket(upper_m: manifold3d.Manifold, lower_m: manifold3d.Manifold) -> tuple[float, float, float]:
    """``(upper, lower, gap)`` volumes of the two bounds; an outer bound below the inner one
    (degenerate hulls at this scale) is no answer and raises."""
    up, lo = float(upper_m.volume()), float(lower_m.volume())
    if not lo <= up * (1 + 1e-9) + 1e-300:
        raise InvalidInputError(
            f"sweep: the outer bound ({up:.6g}) fell below the inner one ({lo:.6g}): the "
            "hulls are degenerate at this scale (no valid bracket)")
    return up, lo, (up - lo) / up if up > 0 else 0.0


def _blocked(level: int, max_level: int, hulls: int, max_hulls: int, samples: int, max_samples: int,
             costs: tuple[float, float], max_seconds: float, left: float) -> dict:
    """Which refinement cannot run, and why: ``{"outer" | "inner": (stop_reason, sentence)}``
    for the next outer level (level, hull limit, or an estimated 2.5 times the last level's
    cost past the time left) and the next doubling of the positions (sample limit, or 2.2
    times the last doubling's cost past the time left)."""
    cost_out, cost_in = costs
    blocked = {}
    if level >= max_level:
        blocked["outer"] = ("levels", f"the refinement limit max_level={max_level} was reached")
    elif hulls > max_hulls:
        blocked["outer"] = ("hulls", f"the next level would need {hulls} hulls (max_hulls={max_hulls})")
    elif 2.5 * cost_out > left:
        blocked["outer"] = ("time", f"the next level would take about {2.5 * cost_out:.0f} s, "
                                    f"past the time budget of {max_seconds:g} s")
    if samples > max_samples:
        blocked["inner"] = ("samples", f"doubling the positions would exceed max_samples={max_samples}")
    elif 2.2 * cost_in > left:
        blocked["inner"] = ("time", f"doubling the positions would take about {2.2 * cost_in:.0f} s, "
                                    f"past the time budget of {max_seconds:g} s")
    return blocked


def sweep_bezier3d(
    breaks: NDArray,
    control: NDArray,
    body: Solid,
    *,
    rel_gap: float = 0.01,
    max_level: int = 8,
    start_level: int = 2,
    max_hulls: int = 20000,
    samples_per_piece: int = 2,
    resolution: int = 4,
    max_samples: int = 4097,
    time_limit: float | None = None,
    progress: bool | None = None,
    max_seconds: float | None = None,
) -> SweptVolume:
    """Swept-volume bounds of the motion given by Bezier segments (functional core).

    Parameters
    ----------
    breaks : (s+1,) array
    control : (s, k+1, 4, 4) array
        Weight-first Bezier control matrices, all weights > 0.
    body : Solid
        Must be watertight (a volume).
    rel_gap : float
        Stop once ``(upper - lower) / upper <= rel_gap``, in (0, 1).
    max_level : int
        Largest bisection level of the outer bound.
    start_level : int
        Bisection level of the first outer bound (at most ``max_level``): the coarser levels
        cost little but teach the refinement nothing it needs.
    max_hulls : int
        Stop before a level would need more hulls than this.
    samples_per_piece : int
        Inner-bound positions per piece of the first level (plus one; at least 1); the
        positions are doubled whenever the inner bound's last doubling gained more than the
        outer bound's last level.
    max_samples : int
        Stop doubling the positions before they would exceed this many.
    resolution : int
        Fineness of the circumscribing/inscribed meshes of round primitives.
    time_limit : float, optional
        Stop before a level whose estimated cost (2.5 times the last level's) would end past
        this many seconds from the start (> 0; ``inf`` for no limit; default
        :data:`DEFAULT_TIME_LIMIT`); the bracket reached is returned (``converged`` False,
        ``stop_reason = "time"``).
    max_seconds : float, optional
        Deprecated alias of ``time_limit``.
    progress : bool, optional
        Show a progress bar (tqdm on stderr, one step per refinement level, with the gap
        reached); default: when stderr is a terminal.
    """
    start = _now()
    max_seconds = _time_budget(time_limit, max_seconds)
    _check_sweep_options(rel_gap, samples_per_piece, max_level, start_level, max_hulls, resolution, max_samples)
    sw = _Sweep3D.prepare(breaks, control, body, resolution)
    rf = _Refinement.first(sw, max(0, min(int(start_level), int(max_level))), samples_per_piece)
    bar = _progress(max_level + 1, progress, rf.level)
    while True:
        lower_m = _union([rf.samples_m, rf.fill_m])
        up, lo, gap = _bracket(rf.upper_m, lower_m)
        if bar is not None:
            bar.set_postfix_str(f"gap {gap:.4f}")
        if gap <= rel_gap:
            stop = ""
            break
        # refine the side whose last refinement gained more (first-order convergence: the
        # last gain estimates what is left); a side that is at its limit or would end past
        # the time budget yields to the other
        blocked = _blocked(rf.level, max_level, 2 * len(rf.ctrl) * len(sw.parts), max_hulls, 2 * rf.ns - 1,
                           max_samples, (rf.cost_out, rf.cost_in), max_seconds,
                           max_seconds - (_now() - start))
        order = ["outer", "inner"] if rf.gain_out >= rf.gain_in else ["inner", "outer"]
        action = next((a for a in order if a not in blocked), None)
        if action is None:
            stop, why = blocked[order[0]]
            break
        if action == "outer" or (rf.gain_out == np.inf and "outer" not in blocked):
            rf.refine_outer(up, lo)
            if bar is not None:
                bar.update(1)
        if action == "inner" or (rf.gain_in == np.inf and "inner" not in blocked):
            rf.refine_inner(lo)
    if bar is not None:
        bar.close()
    hulls = len(rf.ctrl) * len(sw.parts)
    reason = "" if not stop else (
        f"reached gap {gap:.3g} (requested {rel_gap:g}) at level {rf.level} with {hulls} hulls and "
        f"{rf.ns} positions in {_now() - start:.1f} s: {why}")
    return SweptVolume(lo, up, gap, mesh_from_manifold(lower_m), mesh_from_manifold(rf.upper_m),
                       not stop, rf.level, hulls, rf.ns, _now() - start, stop, reason, rf.nfill)


@dataclass(eq=False)
class _Refinement:
    """The state of :func:`sweep_bezier3d`'s two bounds (internal, mutable): the pieces of
    the outer bound at bisection ``level``, ``ns`` evenly spaced inner positions, the bounds'
    manifolds, and the cost and volume gain of each side's last refinement."""

    sw: _Sweep3D
    ctrl: NDArray
    level: int
    ns: int
    upper_m: manifold3d.Manifold
    fill_m: manifold3d.Manifold
    nfill: int
    samples_m: manifold3d.Manifold
    cost_out: float
    cost_in: float
    gain_out: float = np.inf
    gain_in: float = np.inf

    @classmethod
    def first(cls, sw: _Sweep3D, level: int, samples_per_piece: int) -> "_Refinement":
        """The first level: ``level`` bisections of the Bezier segments, and
        ``samples_per_piece * n + 1`` evenly spaced positions."""
        ctrl = sw.C
        for _ in range(level):
            ctrl = _halve(ctrl)
        ns = max(1, int(samples_per_piece)) * len(ctrl) + 1
        t0 = perf_counter()
        upper_m = sw.outer(ctrl)
        fill_m, nfill = sw.filler_union(ctrl)
        cost_out = perf_counter() - t0
        t0 = perf_counter()
        samples_m = _union(sw.positions(np.linspace(float(sw.br[0]), float(sw.br[-1]), ns)))
        return cls(sw, ctrl, level, ns, upper_m, fill_m, nfill, samples_m, cost_out, perf_counter() - t0)

    def refine_outer(self, up: float, lo: float) -> None:
        """One more bisection level of the outer bound (and the fillers, which join the
        inner one); its gain counts both bounds' volume changes from ``up``, ``lo``."""
        t0 = perf_counter()
        self.ctrl = _halve(self.ctrl)
        self.level += 1
        self.upper_m = self.sw.outer(self.ctrl)
        self.fill_m, self.nfill = self.sw.filler_union(self.ctrl)
        up2 = float(self.upper_m.volume())
        lo2 = float(_union([self.samples_m, self.fill_m]).volume()) if self.sw.fill_parts else lo
        self.gain_out = max(0.0, up - up2) + max(0.0, lo2 - lo)
        self.cost_out = perf_counter() - t0

    def refine_inner(self, lo: float) -> None:
        """Twice the inner positions (the old times are every other new one)."""
        t0 = perf_counter()
        ts = np.linspace(float(self.sw.br[0]), float(self.sw.br[-1]), 2 * self.ns - 1)
        self.samples_m = _union([self.samples_m] + self.sw.positions(ts[1::2]))
        self.ns = len(ts)
        self.gain_in = max(0.0, float(_union([self.samples_m, self.fill_m]).volume()) - lo)
        self.cost_in = perf_counter() - t0


def _progress(total: int, progress: bool | None, initial: int = 0):
    """A tqdm bar on stderr (when it is a terminal, or when asked), else None."""
    import sys

    if progress is None:
        progress = sys.stderr.isatty()
    if not progress:
        return None
    from tqdm import tqdm

    return tqdm(total=total, initial=initial, desc="swept volume", unit="level", leave=False,
                file=sys.stderr)


def swept_volume(motion: Any, body: Solid, *, rel_gap: float = 0.01, max_level: int = 8,
                 start_level: int = 2, max_hulls: int = 20000, samples_per_piece: int = 2,
                 resolution: int = 4, max_samples: int = 4097, time_limit: float | None = None,
                 progress: bool | None = None, max_seconds: float | None = None) -> SweptVolume:
    """Two-sided bound on the volume swept by ``body`` under a spatial motion.

    ``motion``: a ``SpatialMotion``/``SphericalMotion`` (made equal with positive weights and
    split into Bezier segments first) or a ``(breaks, control)`` pair.  See
    :func:`sweep_bezier3d` for the options (``time_limit``: the time budget in seconds;
    ``max_seconds`` is its deprecated alias).
    """
    time_limit = _time_budget(time_limit, max_seconds)
    breaks, ctrl = spatial_segments(motion)
    return sweep_bezier3d(breaks, ctrl, body, rel_gap=rel_gap, max_level=max_level,
                          start_level=start_level, max_hulls=max_hulls,
                          samples_per_piece=samples_per_piece, resolution=resolution,
                          max_samples=max_samples, time_limit=time_limit, progress=progress)


def write_mesh(mesh: trimesh.Trimesh, path: str | Path) -> None:
    """Write a mesh; the format follows the suffix (``.stl``, ``.glb``, ``.obj``, ``.ply``)."""
    p = Path(path)
    suffix = p.suffix.lower().lstrip(".")
    if suffix not in ("stl", "glb", "obj", "ply"):
        raise InvalidInputError(f"{p}: unsupported mesh format {p.suffix!r} (use .stl, .glb, .obj or .ply)")
    try:
        p.parent.mkdir(parents=True, exist_ok=True)
        mesh.export(str(p), file_type=suffix)
    except OSError as error:
        raise InvalidInputError(f"{p}: cannot write ({error.strerror or error})") from None

