"""Certified distance lower bounds between convex hulls and obstacle parts, batched in numpy.

For a convex hull ``H = hull(X)`` (a point set) and a convex obstacle part ``O`` the
separating-axis value

    L(n) = min_{o in O} n . o - max_{x in X} n . x        (|n| = 1)

is a lower bound on ``dist(H, O)`` for *every* unit direction n.  The functions here choose
directions for many (hull, part) pairs at once -- a fixed set of 26 directions (the k-DOP of the
axes, face and corner diagonals, with the parts' values precomputed), the direction between
centres, and the directions of GJK (Gilbert, Johnson and Keerthi's distance algorithm) on
``O - H`` -- and evaluate ``L`` exactly with support functions (vertices; closed forms for
spheres, capsules and cylinders, see :class:`~ratmotion.geometry.convex_parts.ObstacleField`).  A
direction only has to be good, never right: a poor one weakens a bound, it cannot make it
wrong.  No fcl object is built.

GJK's points ``v`` start at a point of ``O - H`` (the part's extreme point towards the hull's
centre, found along the direction to the part's box, good for long parts) and stay in it (convex
combinations of its support points), so ``|v| >= dist(H, O)`` up to rounding: a pair whose
``|v|`` is within the reach, or whose simplex holds the origin, is close or overlapping.  Those
answers only lead to subdivision; a ``free`` verdict rests on the values ``L`` alone.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ratmotion.geometry.convex_parts import part_support

__all__ = ["DOP_DIRECTIONS_3D", "part_dop_minima", "hull_dop_maxima", "pair_lower_bounds", "unit_rows"]


@lru_cache(maxsize=1)
def _dop() -> NDArray[np.float64]:
    d = [np.array(v, float) for v in np.ndindex(3, 3, 3)]
    d = [v - 1.0 for v in d if np.any(v != 1)]  # the 26 neighbours of the centre of a cube
    D = np.array([v / np.linalg.norm(v) for v in d])
    D.setflags(write=False)
    return D


#: The 26 unit directions of the 3-D k-DOP: axes, face diagonals, corner diagonals.
DOP_DIRECTIONS_3D = _dop()


def part_dop_minima(field, parts: ArrayLike | None = None) -> NDArray[np.float64]:
    """``min_{o in part} d . o`` for the parts ``parts`` of ``field`` (default all) and the
    directions of :data:`DOP_DIRECTIONS_3D`: (len(parts), 26), with one matrix product over
    the parts' points (minus their rounding, and for cylinders ``r |d - (d.a) a| + h |d.a|``,
    as in :meth:`~ratmotion.geometry.convex_parts.ObstacleField.support`)."""
    idx = np.arange(field.n_parts) if parts is None else np.asarray(parts, dtype=np.int64)
    D = DOP_DIRECTIONS_3D
    if len(idx) == 0:
        return np.zeros((0, len(D)))
    pts = field.part_points[idx]
    out = (pts.reshape(-1, 3) @ D.T).reshape(len(idx), pts.shape[1], len(D)).min(axis=1)
    out -= field.part_rounding[idx][:, None]
    cr = field.part_cyl_radius[idx]
    cyl = np.flatnonzero(cr > 0)
    if len(cyl):
        a = field.part_axis[idx[cyl]]
        da = a @ D.T  # (c, 26)
        radial = np.linalg.norm(D[None, :, :] - da[:, :, None] * a[:, None, :], axis=2)
        out[cyl] -= cr[cyl][:, None] * radial + field.part_cyl_half[idx[cyl]][:, None] * np.abs(da)
    return out


def hull_dop_maxima(points: NDArray) -> NDArray[np.float64]:
    """``max_{x in set} d . x`` for point sets (N, K, 3) and the 26 directions: (N, 26)."""
    X = np.asarray(points, float)
    N, K = X.shape[:2]
    return (X.reshape(N * K, 3) @ DOP_DIRECTIONS_3D.T).reshape(N, K, -1).max(axis=1)


def unit_rows(v: NDArray) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Unit rows of ``v`` (e, 3) and their norms: ``(u, |v|)``, ``u = 0`` where ``v = 0``.

    The rows are scaled by their largest entry first, so no square underflows or overflows:
    a separating-axis value is a bound only along a *unit* direction, and ``v / |v|`` with
    ``|v|^2`` underflowed to 0 (entries near 1e-160) is not one."""
    s = np.abs(v).max(axis=1)
    w = v / np.where(s > 0, s, 1.0)[:, None]
    n = np.sqrt(np.einsum("ej,ej->e", w, w))
    return w / np.where(n > 0, n, 1.0)[:, None], n * s


def _hull_support(X: NDArray, u: NDArray) -> tuple[NDArray, NDArray]:
    """Support values and points of point sets X (E, K, 3) along u (E, 3)."""
    proj = np.einsum("ekj,ej->ek", X, u)
    idx = np.argmax(proj, axis=1)
    e = np.arange(len(X))
    return proj[e, idx], X[e, idx]


_TRI_I = np.array([0, 0, 1])
_TRI_J = np.array([1, 2, 2])
_EYE3 = np.eye(3)


def _closest_with(S: NDArray, w: NDArray, v: NDArray, size: int = 3) -> tuple[NDArray, NDArray, NDArray]:
    """One simplex step of GJK for many pairs: the point of least norm of ``hull(S + {w})``
    among the faces that contain the new support point ``w`` (Gilbert, Johnson and Keerthi:
    the nearest face always holds it), or the old ``v`` when none is nearer (rounding).

    ``S`` (e, 3, 3) is the old simplex padded by repeating points (a repeated point makes
    degenerate faces, which are skipped), ``w`` and ``v`` (e, 3); ``size`` bounds the number
    of distinct points of the old simplices (1: only the edge, 2: edges and a triangle, 3:
    the tetrahedron too).  Every candidate is ``w + lam . (S - w)`` with weights ``lam`` (3,)
    on the edges from ``w``: the vertex, the edges, the triangles through ``w``; its squared
    norm follows from the Gram matrix without forming the point.  Returns the new point (e, 3),
    the new simplex (e, 3, 3) (the face's points, padded by ``w``) and whether the origin lies
    inside the tetrahedron ``S + {w}`` (the sets overlap; the point is then 0)."""
    e = len(w)
    D = S - w[:, None, :]  # (e, 3, 3) edges from w
    G = np.matmul(D, D.transpose(0, 2, 1))  # Gram matrix of the edges
    wD = np.matmul(D, w[:, :, None])[..., 0]  # w . D_i
    dd = np.einsum("eii->ei", G)
    ww = np.einsum("ej,ej->e", w, w)
    with np.errstate(divide="ignore", invalid="ignore"):
        t = -wD / dd  # (dd = 0: nan, never valid)
        cands = [np.einsum("ej,ej->e", v, v)[:, None], ww[:, None],  # the old point, the vertex w
                 np.where((t > 0) & (t < 1), ww[:, None] + t * wD, np.inf)]  # the edges w S_i
        lams = [np.zeros((e, 2, 3)), t[:, :, None] * _EYE3]
        if size >= 2:
            g00, g11, g01 = dd[:, _TRI_I], dd[:, _TRI_J], G[:, _TRI_I, _TRI_J]
            r0, r1 = -wD[:, _TRI_I], -wD[:, _TRI_J]
            det = g00 * g11 - g01 * g01
            b1, b2 = (r0 * g11 - r1 * g01) / det, (g00 * r1 - g01 * r0) / det
            ok = (det > 1e-12 * g00 * g11) & (b1 > 0) & (b2 > 0) & (b1 + b2 < 1)
            cands.append(np.where(ok, ww[:, None] - b1 * r0 - b2 * r1, np.inf))  # the triangles
            lams.append(b1[:, :, None] * _EYE3[_TRI_I] + b2[:, :, None] * _EYE3[_TRI_J])
    n2 = np.concatenate(cands, axis=1)
    c = np.argmin(n2, axis=1)
    rows = np.arange(e)
    lc = np.concatenate(lams, axis=1)[rows, c]
    out = w + np.matmul(lc[:, None, :], D)[:, 0]
    Snew = np.where((lc > 0)[:, :, None], S, w[:, None, :])
    old = c == 0
    if old.any():
        out[old], Snew[old] = v[old], S[old]
    inside = np.zeros(e, dtype=bool)
    if size >= 3:  # the tetrahedron holds 0 iff -w = D^T b with b in the simplex
        M = D.transpose(0, 2, 1)
        good = np.abs(np.linalg.det(M)) > 1e-12 * np.sqrt(dd.prod(axis=1))
        bt = np.linalg.solve(np.where(good[:, None, None], M, _EYE3), -w[:, :, None])[..., 0]
        inside = good & np.all(bt > 0, axis=1) & (bt.sum(axis=1) < 1)
        out[inside] = 0.0
    return out, Snew, inside


def pair_lower_bounds(field, hulls: NDArray, pair_hull: NDArray, pair_part: NDArray,
                      reach: NDArray, *, dop_hull: NDArray | None = None,
                      dop_part: NDArray | None = None,
                      iterations: int = 24) -> tuple[NDArray, NDArray]:
    """Certified lower bounds on ``dist(hull(hulls[pair_hull[e]]), part pair_part[e])``.

    Parameters
    ----------
    field : ObstacleField
        Provides the parts' data (``part_points``, ...), ``support``, ``lo``, ``hi`` and
        ``centre``.
    hulls : (N, K, 3)
        Point sets (padded by repetition).
    pair_hull, pair_part : (E,) int
        The pairs.
    reach : (E,) float
        A pair is settled once its bound exceeds its reach, or its GJK point is within it;
        iterations stop for it.
    dop_hull, dop_part : optional
        :func:`hull_dop_maxima` of ``hulls`` and :func:`part_dop_minima` of ``field``.
    iterations : int
        GJK steps at most.

    Returns
    -------
    bound : (E,)
        The best separating-axis value found (>= 0 not guaranteed: a negative value is no
        separation).
    upper : (E,)
        ``|v|`` of the last GJK point, about an upper bound on the distance (0 where the
        origin was found inside a simplex: overlap; inf where the iteration did not run).
        Only ``bound`` is certified; ``upper`` may decide that a pair needs subdivision.
    """
    E = len(pair_hull)
    bound = np.full(E, -np.inf)
    upper = np.full(E, np.inf)
    if E == 0:
        return bound, upper
    reach = np.broadcast_to(np.asarray(reach, float), (E,))
    if dop_hull is not None and dop_part is not None:
        bound = (dop_part[pair_part] - dop_hull[pair_hull]).max(axis=1)
        bound[np.isnan(bound)] = -np.inf  # a row not computed proves nothing
    todo = np.flatnonzero(~(bound > reach))
    if len(todo) == 0:
        return bound, upper
    X = np.asarray(hulls, float)[pair_hull[todo]]  # (e, K, 3)
    parts = pair_part[todo]
    # a first direction: from the hull's centre to the nearest point of the part's box (good
    # for long parts, a rod beside a hull), or between centres when the box holds the centre;
    # then GJK on O - H from it (any direction gives a valid bound)
    ch = X.mean(axis=1)
    near_box = np.clip(ch, field.lo[parts], field.hi[parts])
    inside = np.all(near_box == ch, axis=1)
    v = np.where(inside[:, None], field.centre[parts] - ch, near_box - ch)
    u0, _ = unit_rows(v)
    v = field.support(parts, -u0)[1] - ch  # a point of O - H: |v| >= the distance
    # the state of the active pairs, compacted when some finish
    st = _PairState(X, field, parts, v, bound[todo].copy(), reach[todo])
    best = st.best.copy()
    ub = np.full(len(todo), np.inf)
    size = 1  # distinct points of the simplices at most
    for _ in range(iterations):
        if st.n == 0:
            break
        u, nv = unit_rows(st.v)  # (v = 0: u = 0, whose value -rounding proves nothing; done)
        hx, xh = _hull_support(st.X, u)
        so, xo = st.support(-u)
        low = -so - hx  # L(u), exact
        st.best = np.maximum(st.best, low)
        st.ub = np.minimum(st.ub, nv)
        done = (st.best > st.reach) | (nv <= st.reach) | (nv - low <= 1e-12 * (1.0 + nv))
        if not done.all():
            v_new, S_new, overlap = _closest_with(st.S, xo - xh, st.v, size)  # w: support of O - H along -u
            st.v, st.S = v_new, S_new
            st.ub[overlap] = 0.0
            done |= overlap
            size = min(size + 1, 3)
        if done.any():
            best[st.idx[done]] = st.best[done]
            ub[st.idx[done]] = st.ub[done]
            st.keep(~done)
    best[st.idx] = st.best
    ub[st.idx] = st.ub
    bound[todo] = best
    upper[todo] = ub
    return bound, upper


class _PairState:
    """The pairs still iterating in :func:`pair_lower_bounds`: their hulls, their parts'
    support data (gathered once), GJK's points and simplices, best bounds, upper bounds and
    reaches, and their positions ``idx`` among the pairs."""

    def __init__(self, X: NDArray, field, parts: NDArray, v: NDArray, best: NDArray, reach: NDArray) -> None:
        self.idx = np.arange(len(parts))
        self.X, self.v, self.best, self.reach = X, v, best, reach
        self.S = np.repeat(v[:, None, :], 3, axis=1)
        self.ub = np.full(len(parts), np.inf)
        self.pp = field.part_points[parts]
        self.rnd = field.part_rounding[parts]
        self.cr = field.part_cyl_radius[parts]
        self.ch = field.part_cyl_half[parts]
        self.axis = field.part_axis[parts]

    @property
    def n(self) -> int:
        return len(self.idx)

    def keep(self, mask: NDArray) -> None:
        for name in ("idx", "X", "v", "best", "reach", "S", "ub", "pp", "rnd", "cr", "ch", "axis"):
            setattr(self, name, getattr(self, name)[mask])

    def support(self, n: NDArray) -> tuple[NDArray, NDArray]:
        """Support values and points of the parts along unit directions ``n`` (e, 3)
        (:func:`~ratmotion.geometry.convex_parts.part_support`)."""
        return part_support(self.pp, self.rnd, self.cr, self.ch, self.axis, n)
