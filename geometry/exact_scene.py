"""Exact tests of a body at given placements against obstacles: :class:`ExactScene`, fcl's
collision and distance of the exact geometries (:mod:`~ratmotion.geometry.fcl_objects`) plus
containment where a non-convex solid mesh is involved
(:mod:`~ratmotion.geometry.mesh_semantics`), in a power-of-two frame of the obstacles' boxes.
The witnesses of the certified spatial check (:mod:`~ratmotion.geometry.certify3d`) and the
planners' pose tests and distances.
"""

from __future__ import annotations

from typing import Sequence

import fcl
import numpy as np
from numpy.typing import NDArray
from scipy.spatial.transform import Rotation

from ratmotion.geometry.fcl_objects import (
    _bvh,
    _convex,
    _frame_geometry,
    _frame_object_args,
    fcl_transform,
)
from ratmotion.geometry.solids import Solid, _apply, solid_boxes

__all__ = ["ExactScene", "RIGID_EXACT"]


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
        (``Solid.parts``), winding numbers
        (:class:`~ratmotion.geometry.mesh_semantics.VolumeTest`), points outside the other's
        box skipped.  Convex solids and primitives need none (fcl's own shapes are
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
        return self._closest(m, False)[0]

    def nearest(self, m: NDArray) -> tuple[float, NDArray, NDArray]:
        """``(d, p_body, p_obstacle)``: :meth:`min_distance` at placement ``m`` with fcl's
        nearest points of the closest pair (world units); both points are zero when the body
        touches an obstacle (d = 0) and infinite without obstacles."""
        return self._closest(m, True)

    def _closest(self, m: NDArray, points: bool) -> tuple[float, NDArray, NDArray]:
        """:meth:`min_distance` (and with ``points`` the nearest points) at placement ``m``."""
        none = np.zeros(3)
        if not self.obstacles:
            return float(np.inf), none + np.inf, none + np.inf
        obj, mm, stretch = self._body_at(m)
        reach = self._reach * max(1.0, stretch)
        c = mm[1:, 1:] @ self._centre + mm[1:, 0]
        outside = np.maximum(0.0, np.maximum(self._aabb[:, 0] - c, c - self._aabb[:, 1]))
        bound = np.linalg.norm(outside, axis=1) - reach
        for i in np.flatnonzero(bound <= 0.0):  # the obstacles within reach
            if self._hit_one(int(i), obj, mm, 0.0):
                return 0.0, none, none
        best, pb, po = float(np.inf), none, none
        for i in np.argsort(bound, kind="stable"):
            if bound[i] >= best:
                break
            if not points:
                best = min(best, _separated_distance(obj, self._obj(int(i))) * self._k)
                continue
            res = fcl.DistanceResult()
            request = fcl.DistanceRequest(enable_nearest_points=True)
            d = max(float(fcl.distance(obj, self._obj(int(i)), request, res)), 0.0) * self._k
            if d < best:
                best = d
                pb, po = (self._c0 + self._k * np.asarray(v, float) for v in res.nearest_points)
        return best, pb, po
