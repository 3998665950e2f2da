"""Obstacles as exact convex parts: the :class:`ObstacleField` with their support functions
(:func:`part_support`), from which :mod:`~ratmotion.geometry.separation3d` computes certified
separating-axis distance lower bounds.
"""

from __future__ import annotations

from typing import Sequence

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ratmotion.errors import InvalidInputError
from ratmotion.geometry.mesh_semantics import winding_numbers
from ratmotion.geometry.solids import Solid

__all__ = ["ObstacleField", "part_support"]


# ---------------------------------------------------------------------------------------------
# obstacles as exact convex parts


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
    witnesses only (:class:`~ratmotion.geometry.exact_scene.ExactScene`).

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

