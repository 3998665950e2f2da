"""Validity of poses and segments for the planner: the body grown by the margin ``delta`` must
not touch any obstacle.

* Planar (:class:`PlanarChecker`): the obstacles are grown by ``delta`` once (one prepared shapely
  geometry, circles exact up to a circumscribing factor), and a pose is valid when the placed
  body misses them.  Spatial (:class:`SpatialChecker`): python-fcl through
  :class:`ratmotion.geometry.exact_scene.ExactScene` with clearance ``delta``.
* Segments: a segment must keep the real body at least ``delta / 2`` from every obstacle, the
  guarantee of checking the grown body at states spaced so that no body point moves more than
  ``delta`` between them (point displacement bound ``|dx| + r |dphi|``, ``r`` the body's
  circumradius about its reference point, :func:`ratmotion.planning.scene.convert.body_radius`;
  spatially ``|dx| + r * angle``).  Planar segments are decided hierarchically
  (:meth:`PlanarChecker.segment_valid`): a sub-segment is accepted at once when the grown body
  at its middle is farther from the grown obstacles than every point can move minus
  ``delta / 2``, so only pieces near obstacles are refined.  The polyline then has clearance and
  a motion close to it is free.  Spatial segments use conservative advancement instead
  (:meth:`SpatialChecker.segment_valid`: from a pose at distance ``c > delta`` the next check is
  ``c - delta / 2`` of point displacement further), with fcl's distances.

Segments follow OMPL's interpolation (straight positions; the shortest yaw turn planar, slerp
spatial), so :mod:`ratmotion.planning.planner.ompl_adapter` calls :meth:`segment_valid` as its motion
validator; nothing here imports OMPL.
"""

from __future__ import annotations

import math
from types import SimpleNamespace
from typing import TYPE_CHECKING, Any, Callable, Sequence

import numpy as np
import shapely
from numpy.typing import ArrayLike, NDArray

from ratmotion.errors import InvalidInputError
from ratmotion.motions.quaternion import rotation_angle
from ratmotion.planning.scene.convert import body_radius

if TYPE_CHECKING:
    from ratmotion.geometry.figures import ObstacleSet, PlanarShape
    from ratmotion.geometry.solids import Solid

__all__ = ["PlanarChecker", "SpatialChecker", "placed_planar", "EXPLORE_GROWTH", "MESH_PROXY"]

#: Growth of the body's exploration proxy, in margins ``delta`` (:class:`_Lean`): on OMPL.app's
#: Easy and cubicles (5 seeds each) the lazy leg's median time was 0.53 / 0.26 / 0.76 s (Easy)
#: and 2.6 / 1.7 / 3.6 s (cubicles) for growths 1 / 2 / 3; without growth a seed of Easy timed
#: out (the simplified path touched the walls, and every gap went to the segment test).
EXPLORE_GROWTH = 2.0
#: The exploration proxy of a non-convex mesh body (:class:`_Lean`): "scaled" about the mean of
#: its vertices, or "sheets" (:func:`_offset_sheets`: the body's triangles and their copies moved
#: to both sides; it holds the body whatever its shape, where a scaled spiral does not).  On
#: OMPL.app's Easy and cubicles (5 seeds, 2 cores shared) the median plan was 0.47 s / 2.14 s
#: scaled and 1.17 s / 2.36 s with sheets (three times the triangles), so "scaled" is the default.
#: Read when a checker makes its exploration objects (on first use).
MESH_PROXY = "scaled"


def placed_planar(P: NDArray, ring: NDArray | None, geometry: Any, nc: int) -> NDArray:
    """A planar body at poses (T, 3) as shapely geometries (T,), in one vectorized call:
    a simple polygon from its ``ring`` (m, 2) of body coordinates, otherwise ``geometry`` (its
    ``nc`` coordinates) moved by :func:`shapely.transform`."""
    T = len(P)
    c, s = np.cos(P[:, 2]), np.sin(P[:, 2])
    if ring is not None:
        bx, by = ring[:, 0], ring[:, 1]
        out = np.empty((T, len(bx), 2))
        out[..., 0] = P[:, 0, None] + c[:, None] * bx - s[:, None] * by
        out[..., 1] = P[:, 1, None] + s[:, None] * bx + c[:, None] * by
        return shapely.polygons(out)

    def move(xy: NDArray) -> NDArray:
        q = xy.reshape(T, nc, 2)
        x = c[:, None] * q[..., 0] - s[:, None] * q[..., 1] + P[:, None, 0]
        y = s[:, None] * q[..., 0] + c[:, None] * q[..., 1] + P[:, None, 1]
        return np.stack([x, y], axis=-1).reshape(-1, 2)

    return shapely.transform(np.full(T, geometry, dtype=object), move)


class PlanarChecker:
    """Validity of planar poses for the body grown by ``delta`` (vectorized over poses).

    Parameters
    ----------
    body : PlanarShape
        The real body (body frame).
    obstacles : ObstacleSet
    delta : float
        The margin: obstacles are grown by ``delta`` (the Minkowski sum with a disk; shapely's
        round joins are inscribed polygons, so the buffer distance is enlarged by the chord
        factor ``1 / cos(pi / (4 quad_segs))`` to contain the exact sum).
    """

    def __init__(self, body: PlanarShape, obstacles: ObstacleSet, delta: float, *,
                 step: float | None = None, quad_segs: int = 8) -> None:
        from ratmotion.geometry.figures import circle_polygon

        self.delta = float(delta)
        self.step = float(delta if step is None else step)
        if not self.step > 0:
            raise InvalidInputError(f"step: segment check spacing must be > 0, got {step!r}")
        fac = 1.0 / np.cos(np.pi / (4 * quad_segs)) * (1 + 1e-12)
        parts = []
        for s in obstacles.shapes:
            if s.is_circle:
                parts.append(circle_polygon(s.center, s.radius + self.delta, 4 * quad_segs))
            elif self.delta > 0:
                parts.append(s.geometry.buffer(self.delta * fac, quad_segs=quad_segs))
            else:
                parts.append(s.geometry)
        if body.is_circle:
            self._body = circle_polygon(body.center, body.radius, 4 * quad_segs)
        else:
            self._body = body.geometry
        self._grown = shapely.union_all(parts) if parts else shapely.GeometryCollection()
        shapely.prepare(self._grown)
        self._nc = shapely.get_num_coordinates(self._body)
        # a simple polygon (no holes) is rebuilt from its moved ring in one vectorized call
        simple = self._body.geom_type == "Polygon" and not len(self._body.interiors)
        self._ring = np.asarray(self._body.exterior.coords, dtype=float) if simple else None
        self.radius = body_radius(body)

    def valid(self, poses: ArrayLike) -> NDArray:
        """(T,) bool: the grown body at poses (T, 3) misses every obstacle."""
        P = np.asarray(poses, dtype=float).reshape(-1, 3)
        if self._grown.is_empty:
            return np.ones(len(P), dtype=bool)
        return ~shapely.intersects(self._grown, self._placed(P))

    def _placed(self, P: NDArray) -> NDArray:
        """The body at poses (T, 3) as shapely polygons (one vectorized call)."""
        return placed_planar(P, self._ring, self._body, self._nc)

    def segment_valid(self, a: NDArray, b: NDArray, *, split: int = 8) -> bool:
        """Whether the segment from ``a`` to ``b`` (OMPL's SE(2) interpolation) keeps the real
        body at least ``delta - step / 2`` from every obstacle (``delta / 2`` by default), the
        guarantee of checking the grown body at poses ``step`` apart, decided hierarchically.

        A sub-segment of parameter half-width ``h`` moves every body point at most
        ``reach = h * L`` from its position at the sub-segment's middle (``L = |dx| + r |dphi|``
        bounds the point speed).  If the grown body at the middle is farther than
        ``reach - step / 2`` from the grown obstacles, the real body stays more than
        ``delta - step / 2`` from the real ones over the whole sub-segment (the grown
        obstacles contain the obstacles grown by ``delta``): it is accepted without further
        checks.  A middle pose whose grown body touches the grown obstacles rejects the
        segment (as a check at that pose would); other sub-segments are split into ``split``
        parts.  Once ``reach <= step / 2`` the test is the pose test itself, so the recursion
        ends.  Prepared ``dwithin`` queries against the one grown geometry, one call per level.
        """
        if self._grown.is_empty:
            return True
        a = np.asarray(a, dtype=float)
        b = np.asarray(b, dtype=float)
        d = float(b[2] - a[2])
        dphi = d if abs(d) <= math.pi else math.remainder(d, 2.0 * math.pi)  # OMPL's turn
        L = math.hypot(b[0] - a[0], b[1] - a[1]) + self.radius * abs(dphi)
        delta_ = np.array([b[0] - a[0], b[1] - a[1], dphi])
        mids = np.array([0.5])
        half = 0.5
        while True:
            geoms = self._placed(a[None, :] + mids[:, None] * delta_[None, :])
            need = half * L - 0.5 * self.step
            if need <= 0:
                return not bool(shapely.intersects(self._grown, geoms).any())
            near = shapely.dwithin(self._grown, geoms, need)
            if not near.any():
                return True
            if shapely.intersects(self._grown, geoms[near]).any():
                return False
            k = int(split)
            offs = (2.0 * np.arange(k) + 1.0 - k) / k * half
            mids = (mids[near][:, None] + offs[None, :]).ravel()
            half /= k

    def segment_poses(self, a: NDArray, b: NDArray) -> NDArray:
        """Poses from ``a`` to ``b`` (OMPL's SE(2) interpolation: straight position, shortest
        yaw) spaced so that no body point moves more than ``step`` (default ``delta``) between
        neighbours; both ends included."""
        d = float(b[2] - a[2])
        dphi = d if abs(d) <= math.pi else math.remainder(d, 2.0 * math.pi)  # OMPL's turn
        bound = math.hypot(b[0] - a[0], b[1] - a[1]) + self.radius * abs(dphi)
        n = max(1, math.ceil(bound / self.step))
        s = np.arange(n + 1) / n
        out = np.empty((n + 1, 3))
        out[:, 0] = a[0] + s * (b[0] - a[0])
        out[:, 1] = a[1] + s * (b[1] - a[1])
        out[:, 2] = a[2] + s * dphi
        return out


def _scaled_about_mean(v: NDArray, g: float) -> NDArray:
    """Points ``v`` (n, 3) scaled about their mean so that the farthest moves out by ``g``."""
    c = v.mean(axis=0)
    rho = float(np.linalg.norm(v - c, axis=1).max())
    return c + (v - c) * (1.0 + g / rho if rho > 0 else 1.0)


def _offset_sheets(v: NDArray, f: NDArray, g: float, k: float) -> Any:
    """A triangle soup (``vertices``, ``faces``) in the frame ``x -> x / k``: the triangles
    ``v[f]`` of a mesh, and their copies moved by ``g`` and by ``-g`` along each triangle's
    own unit normal (no orientation needed; zero-area triangles keep no copies)."""
    T = v[f]  # (F, 3, 3)
    n = np.cross(T[:, 1] - T[:, 0], T[:, 2] - T[:, 0])
    ln = np.linalg.norm(n, axis=1)
    ok = ln > 0
    n = n[ok] / ln[ok, None] * g
    sheets = np.concatenate([T, T[ok] + n[:, None], T[ok] - n[:, None]]) / k
    return SimpleNamespace(vertices=sheets.reshape(-1, 3),
                           faces=np.arange(3 * len(sheets)).reshape(-1, 3))


class _Lean:
    """fcl objects for lean pose tests in the frame of an :class:`ExactScene`'s fcl queries
    (``x -> (x - c0) / k``): the body, a proxy of the body grown by about ``growth``, and the
    obstacles (behind one broad-phase manager when there are more than 8).

    The proxy: primitives grown exactly (a sphere, capsule or cylinder by the radius, a box by
    the extents), meshes scaled about the mean of their vertices so that the farthest vertex
    moves out by ``growth`` (points nearer the mean by less), or with ``MESH_PROXY = "sheets"``
    a non-convex mesh's own triangles with each triangle's copies moved by ``growth`` along its
    normal to both sides (:func:`_offset_sheets`: it holds the body whatever the shape, and a
    wall nearer than ``growth`` to a face meets a sheet; a scaled spiral does not hold the
    body: on OMPL.app's spirelli its exploration's path had vertices where the body touched).
    A heuristic of the exploration either way, never of a verdict. ``exact`` is False where a
    solid non-convex mesh takes part (a containment test the lean tests do not make)."""

    def __init__(self, scene: Any, growth: float) -> None:
        import fcl

        from ratmotion.geometry.fcl_objects import _bvh, _convex

        self.k = float(scene._k)
        self.c0 = [float(v) for v in scene._c0]
        self.request = fcl.CollisionRequest()
        self.pose = np.asarray(scene._body_pose, float)
        self.rigid_identity = bool(np.array_equal(self.pose, np.eye(4)))
        self.body = scene._body_obj
        self.objs = [scene._obj(i) for i in range(len(scene.obstacles))]
        self.exact = not (scene._body_volume or any(
            o.kind == "mesh" and o.is_solid and not o.convex for o in scene.obstacles))
        b, k, g = scene.body, self.k, float(growth)
        p = b.params
        if b.kind == "sphere":
            geom = fcl.Sphere((p["radius"] + g) / k)
        elif b.kind == "capsule":
            geom = fcl.Capsule((p["radius"] + g) / k, p["height"] / k)
        elif b.kind == "cylinder":
            geom = fcl.Cylinder((p["radius"] + g) / k, (p["height"] + 2 * g) / k)
        elif b.kind == "box":
            geom = fcl.Box(*((np.asarray(p["extents"], float) + 2 * g) / k))
        elif b.convex:
            geom = _convex(_scaled_about_mean(np.asarray(b.core, float), g) / k)
        elif MESH_PROXY not in ("scaled", "sheets"):
            raise InvalidInputError(f"MESH_PROXY: expected 'scaled' or 'sheets', "
                                    f"got {MESH_PROXY!r}")
        elif MESH_PROXY == "scaled":
            geom = _bvh(b, _scaled_about_mean(np.asarray(b.vertices, float), g) / k)
        else:
            geom = _bvh(_offset_sheets(np.asarray(b.vertices, float), np.asarray(b.faces), g, k))
        self.grown = fcl.CollisionObject(geom, fcl.Transform())
        self.manager = None
        if len(self.objs) > 8:
            self.manager = fcl.DynamicAABBTreeCollisionManager()
            self.manager.registerObjects(self.objs)
            self.manager.setup()

    def transform(self, p: Sequence[float]) -> Any:
        """fcl's transform of the body (or proxy) at pose ``p`` = [x, y, z, qx, qy, qz, qw]
        (plain floats: this runs once per tested pose)."""
        import fcl

        x, y, z, qx, qy, qz, qw = p
        c0, ik = self.c0, 1.0 / self.k
        n = 1.0 / math.sqrt(qx * qx + qy * qy + qz * qz + qw * qw)
        q = np.array((qw * n, qx * n, qy * n, qz * n))
        t = np.array(((x - c0[0]) * ik, (y - c0[1]) * ik, (z - c0[2]) * ik))
        if self.rigid_identity:
            return fcl.Transform(q, t)
        R = fcl.Transform(q).getRotation()
        return fcl.Transform(R @ self.pose[1:, 1:], R @ self.pose[1:, 0] + t)

    def hits(self, obj: Any, p: Sequence[float]) -> bool:
        """Whether ``obj`` (the body or the proxy) at pose ``p`` touches an obstacle."""
        import fcl

        obj.setTransform(self.transform(p))
        if self.manager is not None:
            data = fcl.CollisionData()
            self.manager.collide(obj, data, fcl.defaultCollisionCallback)
            return bool(data.result.is_collision)
        req = self.request
        for o in self.objs:
            if fcl.collide(obj, o, req, fcl.CollisionResult()) > 0:
                return True
        return False

    def within(self, p: Sequence[float], clearance: float) -> bool:
        """Whether the body, placed at ``p`` by :meth:`hits` just before, comes within
        ``clearance`` of an obstacle by fcl's distance."""
        import fcl

        if not clearance > 0:
            return False
        if self.manager is not None:
            data = fcl.DistanceData()
            self.manager.distance(self.body, data, fcl.defaultDistanceCallback)
            return data.result.min_distance * self.k <= clearance
        return any(fcl.distance(self.body, o, fcl.DistanceRequest(), fcl.DistanceResult()) * self.k
                   <= clearance for o in self.objs)


class SpatialChecker:
    """Validity of spatial poses (x, y, z, qx, qy, qz, qw) for the body grown by ``delta``
    (python-fcl through ExactScene with clearance ``delta``)."""

    def __init__(self, body: Solid, obstacles: Sequence[Solid], delta: float, *,
                 step: float | None = None) -> None:
        from ratmotion.geometry.exact_scene import ExactScene

        self.delta = float(delta)
        self.step = float(delta if step is None else step)
        if not self.step > 0:
            raise InvalidInputError(f"step: segment check spacing must be > 0, got {step!r}")
        self._scene = ExactScene(body, obstacles)
        self.radius = body_radius(body)
        self._lean: _Lean | None = None  # fcl objects of the exploration tests, made on first use

    def _lean_objects(self) -> "_Lean":
        """The fcl objects of :meth:`explore_test` (made on first use)."""
        if self._lean is None:
            self._lean = _Lean(self._scene, EXPLORE_GROWTH * self.delta)
        return self._lean

    def explore_test(self, proxy: bool = True) -> Callable[..., bool]:
        """The lean pose test of the planner's exploration (:func:`plan_leg` with ``lazy``), as
        a function of the seven floats ``x, y, z, qx, qy, qz, qw`` of a pose (OMPL's state
        values: no arrays on the way in, as it runs once per state OMPL checks): with
        ``proxy``, the body grown approximately by ``EXPLORE_GROWTH * delta`` (:class:`_Lean`)
        misses every obstacle; without, the body misses every obstacle by more than ``delta``
        (fcl's collision and distance).  Not a certificate (the proxy is a heuristic, fcl's
        distance can overestimate): the segments of the final path are decided by
        :meth:`segment_valid`; where a solid non-convex mesh takes part (a containment test)
        it is :meth:`valid`."""
        lean = self._lean_objects()
        if not lean.exact:
            return lambda *p: bool(self.valid(np.array(p, float).reshape(1, 7))[0])
        if not proxy:
            delta = self.delta
            return lambda *p: not lean.hits(lean.body, p) and not lean.within(p, delta)
        obj = lean.grown
        if not (lean.rigid_identity and lean.manager is None):
            return lambda *p: not lean.hits(obj, p)
        import fcl

        Transform, collide, Result = fcl.Transform, fcl.collide, fcl.CollisionResult
        objs, req, ik = tuple(lean.objs), lean.request, 1.0 / lean.k
        cx, cy, cz = lean.c0
        array, sqrt = np.array, math.sqrt

        def test(x: float, y: float, z: float, qx: float, qy: float, qz: float, qw: float) -> bool:
            n = 1.0 / sqrt(qx * qx + qy * qy + qz * qz + qw * qw)
            obj.setTransform(Transform(array((qw * n, qx * n, qy * n, qz * n)),
                                       array(((x - cx) * ik, (y - cy) * ik, (z - cz) * ik))))
            for o in objs:
                if collide(obj, o, req, Result()) > 0:
                    return False
            return True

        return test

    def nearest(self, pose: ArrayLike) -> tuple[float, NDArray, NDArray]:
        """``(d, p_body, p_obstacle)``: fcl's distance from the real body at ``pose`` (7,) to
        the nearest obstacle, with its nearest points (world; zero when they touch, d = 0).
        An estimate, as fcl's distances are: a direction for the retraction
        (:mod:`ratmotion.planning.planner.retraction`), never a verdict."""
        from ratmotion.motions.spatial import pose_to_matrix

        return self._scene.nearest(pose_to_matrix(np.asarray(pose, float).reshape(1, 7))[0])

    def explore_valid(self, pose: ArrayLike, proxy: bool = True) -> bool:
        """:meth:`explore_test` of one pose (7,)."""
        return bool(self.explore_test(proxy)(*(float(v) for v in np.asarray(pose).ravel())))

    def valid(self, poses: ArrayLike) -> NDArray:
        from ratmotion.motions.spatial import pose_to_matrix

        P = np.asarray(poses, dtype=float).reshape(-1, 7)
        M = pose_to_matrix(P)
        return np.array([not self._scene.hits(m, self.delta) for m in M], dtype=bool)

    def segment_valid(self, a: NDArray, b: NDArray) -> bool:
        """Whether the segment from ``a`` to ``b`` keeps the real body more than ``delta / 2``
        from every obstacle, by conservative advancement: at a checked pose with distance
        ``c > delta`` every pose within point displacement ``c - delta / 2`` is at least
        ``delta / 2`` away, so the next check is that far along (displacement bound
        ``|dx| + r * angle``, linear along the segment).  Distances are fcl's (it can overestimate
        in symmetric poses); the motion is certified exactly afterwards."""
        from scipy.spatial.transform import Rotation

        length = self.displacement_bound(a, b)
        qa, qb, half = self._slerp_ends(a, b)
        x0, dx = a[:3], b[:3] - a[:3]
        m = np.eye(4)
        s = 0.0
        while True:  # one pose at a time: scipy's rotation of the slerp quaternion (as along)
            if half < 1e-9:
                q = qa * (1 - s) + qb * s
            else:
                q = (math.sin((1 - s) * half) * qa + math.sin(s * half) * qb) / math.sin(half)
            m[1:, 1:] = Rotation.from_quat(q).as_matrix()
            m[1:, 0] = x0 + s * dx
            c = self._scene.min_distance(m)
            if not c > self.delta:
                return False
            if s >= 1.0 or length == 0:
                return True
            s = min(1.0, s + (c - 0.5 * self.delta) / length)

    def displacement_bound(self, a: NDArray, b: NDArray) -> float:
        """Point displacement bound ``|dx| + r * angle`` of the segment from ``a`` to ``b``."""
        theta = float(rotation_angle(a[3:], b[3:]))
        return float(np.linalg.norm(b[:3] - a[:3])) + self.radius * theta

    def segment_poses(self, a: NDArray, b: NDArray) -> NDArray:
        """Poses from ``a`` to ``b`` (straight position, slerp of the shortest rotation) spaced
        so that no body point moves more than ``step`` between neighbours."""
        n = max(1, int(np.ceil(self.displacement_bound(a, b) / self.step)))
        return self.along(a, b, np.linspace(0.0, 1.0, n + 1))

    @staticmethod
    def _slerp_ends(a: NDArray, b: NDArray) -> tuple[NDArray, NDArray, float]:
        """The unit quaternions of ``a`` and ``b`` on one side (shortest arc) and half the
        angle between them: the constants of OMPL's slerp from ``a`` to ``b``."""
        qa, qb = a[3:] / np.linalg.norm(a[3:]), b[3:] / np.linalg.norm(b[3:])
        if float(np.dot(qa, qb)) < 0:
            qb = -qb
        return qa, qb, 0.5 * float(rotation_angle(qa, qb))

    def along(self, a: NDArray, b: NDArray, s: NDArray) -> NDArray:
        """Poses (len(s), 7) at fractions ``s`` of the segment from ``a`` to ``b`` (OMPL's
        interpolation: straight position, slerp of the shortest rotation)."""
        qa, qb, half = self._slerp_ends(a, b)
        if half < 1e-9:
            q = qa[None] * (1 - s[:, None]) + qb[None] * s[:, None]
        else:
            q = (np.sin((1 - s) * half)[:, None] * qa + np.sin(s * half)[:, None] * qb) / np.sin(half)
        q /= np.linalg.norm(q, axis=1, keepdims=True)
        x = a[:3][None] + s[:, None] * (b[:3] - a[:3])[None]
        return np.column_stack([x, q])
