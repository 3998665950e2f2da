"""Certified collision checks of the straight segments OMPL interpolates (no OMPL import).

OMPL moves a body between two states of an SE(2) or SE(3) space by ``StateSpace::interpolate``:

* SE(2): ``x(s) = x1 + s (x2 - x1)`` (so for y), and the yaw turns by the shortest way:
  ``d = yaw2 - yaw1``; if ``|d| > pi`` the turn is ``d - 2 pi`` (``d > 0``) or ``d + 2 pi``,
  and the yaw is wrapped back into [-pi, pi] (:func:`se2_interpolate`);
* SE(3): the position as above, the rotation by OMPL's slerp of the unit quaternions:
  ``theta = acos(|q1 . q2|)``, ``q(s) = (sin((1 - s) theta) q1 +- sin(s theta) q2) /
  sin(theta)`` (the sign of ``q1 . q2``, the shorter arc), and ``q(s) = q1`` for every s when
  ``|q1 . q2| > 1 - 1e-9`` (OMPL's ``MAX_QUATERNION_NORM_ERROR``; the motion then keeps
  ``q1`` and the end state differs from it by a rotation below 1e-4 rad)
  (:func:`se3_interpolate`).

Both have constant speed in the parameter: the translation is linear, and the rotation angle
between the poses at ``s`` and ``s'`` is ``|s - s'| * A`` (``A = |turn|`` planar, ``2 theta``
spatial).  A body point ``p`` therefore moves at most ``|s - s'| (|dt| + A r)`` (``dt`` the
whole translation, ``r >= |p|`` the body's radius about its reference point,
:func:`ratmotion.planning.scene.convert.body_radius`): on a parameter piece ``[a, b]`` the body
lies within the body at the middle pose grown by ``g = (b - a) / 2 (|dt| + A r)``.

:func:`certify_segment` is a certified bisection on that bound, no sampling: a piece is *free*
when the exact distance from the body at its middle pose to the obstacles exceeds ``g`` plus
the required clearance plus a rounding margin
(:func:`ratmotion.motions.tolerances.rounding_margin`); it *collides* when the body at its
middle pose touches an obstacle (or comes within the clearance: an exact test at that pose);
otherwise it is halved, down to a depth limit, beyond which it is *undecided*.  Pieces far
from every obstacle are accepted at once, so a segment in the open costs one distance test.

Distances:

* planar (:class:`PlanarSegments`): shapely's distance queries (``dwithin``, prepared) to the
  union of the polygonal obstacles, and exact circle distances (centre distance minus radius);
* spatial (:class:`SpatialSegments`): certified separating-axis lower bounds of
  :func:`ratmotion.geometry.separation3d.pair_lower_bounds` between the body's convex covers
  (:func:`ratmotion.geometry.prepared3d.prepare_body3d`) and the obstacles' parts
  (:func:`ratmotion.geometry.prepared3d.prepare_scene3d`), after a bounding-sphere test against
  the obstacles' boxes; python-fcl's ``distance`` is never trusted for a free verdict (it can
  overestimate), only fcl's ``collide`` for witnesses
  (:class:`~ratmotion.geometry.exact_scene.ExactScene`, which also tests containment in
  non-convex meshes).

:mod:`ratmotion.planning.planner.motion_validator` wraps these for OMPL; the command
``ratmotion certify-path`` uses them on a path file.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Sequence

import numpy as np
import shapely
from numpy.typing import ArrayLike, NDArray

from ratmotion.errors import InvalidInputError
from ratmotion.motions.tolerances import rounding_margin
from ratmotion.planning.planner.validity import placed_planar
from ratmotion.planning.scene.convert import body_radius

__all__ = [
    "OMPL_QUATERNION_TOL",
    "MAX_DEPTH",
    "MAX_PIECES",
    "BRACKET_TOLERANCE",
    "CANDIDATE_BLOCK",
    "PAIR_BLOCK",
    "SegmentCertificate",
    "se2_interpolate",
    "se3_interpolate",
    "segment_speed",
    "PlanarSegments",
    "SpatialSegments",
    "segment_geometry",
    "certify_segment",
]

#: OMPL's ``MAX_QUATERNION_NORM_ERROR``: its slerp keeps ``q1`` when ``|q1 . q2|`` exceeds
#: ``1 - OMPL_QUATERNION_TOL``.
OMPL_QUATERNION_TOL = 1e-9
#: Bisection levels at most (pieces of width ``2**-MAX_DEPTH`` of the segment).
MAX_DEPTH = 40
#: Pieces at most in one level of the bisection (a grazing segment beyond it is undecided).
MAX_PIECES = 4096
#: Entries (covers x obstacle parts) of one block of :meth:`SpatialSegments.free`'s candidate
#: test, and (cover, part) pairs of one call of its separating-axis bounds: the memory stays a
#: few hundred MB however many parts lie within reach (a long segment near 37k triangles gave
#: 6 million pairs at once, 20 GB).
CANDIDATE_BLOCK = 1 << 21
PAIR_BLOCK = 1 << 16
#: Width (in segment fraction) of the contact bracket at which :func:`certify_segment`
#: stops refining a collision.
BRACKET_TOLERANCE = 1e-9

_TWO_PI = 2.0 * math.pi
_TINY = float(np.finfo(float).tiny)
_HALF = np.array([0.5])
#: Relative allowance on the slerp's angular speed (see :func:`segment_speed`).
_SLERP_ALLOWANCE = 1e-6


# ---------------------------------------------------------------------------------------------
# OMPL's interpolation


def se2_interpolate(a: ArrayLike, b: ArrayLike, s: ArrayLike) -> NDArray:
    """Poses (T, 3) of OMPL's ``SE2StateSpace::interpolate`` from ``a`` to ``b`` (x, y, yaw)
    at the fractions ``s`` (T,), with OMPL's own formulas (linear position; the yaw by the
    shortest turn, wrapped into [-pi, pi] as OMPL does for in-bound yaws)."""
    a = np.asarray(a, dtype=float)
    b = np.asarray(b, dtype=float)
    s = np.atleast_1d(np.asarray(s, dtype=float))
    out = np.empty((len(s), 3))
    out[:, 0] = a[0] + (b[0] - a[0]) * s
    out[:, 1] = a[1] + (b[1] - a[1]) * s
    diff = float(b[2] - a[2])
    if abs(diff) <= math.pi:
        out[:, 2] = a[2] + diff * s
    else:
        diff = _TWO_PI - diff if diff > 0.0 else -_TWO_PI - diff
        yaw = a[2] - diff * s
        yaw = np.where(yaw > math.pi, yaw - _TWO_PI, np.where(yaw < -math.pi, yaw + _TWO_PI, yaw))
        out[:, 2] = yaw
    return out


def _se2_half(a: NDArray, b: NDArray) -> tuple[float, float, float]:
    """:func:`se2_interpolate` at ``s = 0.5`` in scalar arithmetic (the same operations)."""
    a0, a1, a2 = float(a[0]), float(a[1]), float(a[2])
    b0, b1, b2 = float(b[0]), float(b[1]), float(b[2])
    diff = b2 - a2
    if abs(diff) <= math.pi:
        yaw = a2 + diff * 0.5
    else:
        diff = _TWO_PI - diff if diff > 0.0 else -_TWO_PI - diff
        yaw = a2 - diff * 0.5
        yaw = yaw - _TWO_PI if yaw > math.pi else (yaw + _TWO_PI if yaw < -math.pi else yaw)
    return a0 + (b0 - a0) * 0.5, a1 + (b1 - a1) * 0.5, yaw


def _se2_turn(a: NDArray, b: NDArray) -> float:
    """The signed yaw turn of OMPL's SE(2) interpolation from ``a`` to ``b``."""
    diff = float(b[2] - a[2])
    if abs(diff) <= math.pi:
        return diff
    return diff - _TWO_PI if diff > 0.0 else diff + _TWO_PI


def _slerp_parameters(q1: NDArray, q2: NDArray) -> tuple[float, float, float]:
    """``(dq, theta, rotation)``: OMPL's ``q1 . q2``, its half angle ``theta`` (0 in the
    degenerate case, where OMPL keeps ``q1``), and the rotation angle between ``q1`` and
    ``q2`` (computed by the chord formula, accurate for small angles)."""
    dq = float(np.dot(q1, q2))
    sign = 1.0 if dq >= 0 else -1.0
    rotation = 4.0 * math.atan2(float(np.linalg.norm(q1 - sign * q2)),
                                float(np.linalg.norm(q1 + sign * q2)))
    adq = abs(dq)
    theta = 0.0 if adq > 1.0 - OMPL_QUATERNION_TOL else math.acos(adq)
    return dq, theta, rotation


def se3_interpolate(a: ArrayLike, b: ArrayLike, s: ArrayLike) -> NDArray:
    """Poses (T, 7) ``(x, y, z, qx, qy, qz, qw)`` of OMPL's ``SE3StateSpace::interpolate`` from
    ``a`` to ``b`` at the fractions ``s`` (T,): linear position and OMPL's slerp
    (see the module docstring), with OMPL's own formulas."""
    a = np.asarray(a, dtype=float)
    b = np.asarray(b, dtype=float)
    s = np.atleast_1d(np.asarray(s, dtype=float))
    out = np.empty((len(s), 7))
    out[:, :3] = a[None, :3] + (b[None, :3] - a[None, :3]) * s[:, None]
    q1, q2 = a[3:], b[3:]
    dq, theta, _ = _slerp_parameters(q1, q2)
    if theta > np.finfo(float).eps:
        d = 1.0 / math.sin(theta)
        s0 = np.sin((1.0 - s) * theta)
        s1 = np.sin(s * theta)
        if dq < 0:
            s1 = -s1
        out[:, 3:] = (q1[None] * s0[:, None] + q2[None] * s1[:, None]) * d
    else:
        out[:, 3:] = q1[None]
    return out


def segment_speed(a: ArrayLike, b: ArrayLike, radius: float) -> tuple[float, float]:
    """``(L, jump)`` for the segment from ``a`` to ``b`` (3 values planar, 7 spatial): every
    point of a body of radius ``radius`` moves at most ``L |s - s'|`` between the fractions
    ``s`` and ``s'`` of OMPL's interpolation, ``L = |dt| + A radius``; ``jump`` is the extra
    displacement of OMPL's degenerate slerp (it keeps ``q1`` up to ``s = 1``, and the end
    state has ``q2``: ``radius`` times their rotation angle), 0 otherwise."""
    a = np.asarray(a, dtype=float)
    b = np.asarray(b, dtype=float)
    if len(a) == 3:
        return math.hypot(b[0] - a[0], b[1] - a[1]) + abs(_se2_turn(a, b)) * radius, 0.0
    dt = float(np.linalg.norm(b[:3] - a[:3]))
    _, theta, rotation = _slerp_parameters(a[3:], b[3:])
    if theta > np.finfo(float).eps:
        # the slerp's angle 2 theta equals the rotation angle for unit quaternions; the larger
        # one, with a relative allowance for quaternions off unit length by rounding, is taken
        # so that neither rounding can shrink the bound
        return dt + max(2.0 * theta, rotation) * (1.0 + _SLERP_ALLOWANCE) * radius, 0.0
    return dt, rotation * (1.0 + _SLERP_ALLOWANCE) * radius


# ---------------------------------------------------------------------------------------------
# the verdict


@dataclass(frozen=True)
class SegmentCertificate:
    """The verdict on one segment of OMPL's interpolation.

    Attributes
    ----------
    verdict : {"free", "collision", "undecided"}
        ``free`` is a proof: every pose of the segment keeps the body farther than
        ``clearance`` from every obstacle.  ``collision``: the body at the fraction ``t_hit``
        touches an obstacle (or comes within ``clearance``), an exact test at that pose.
        ``undecided``: neither was proved within the depth or piece limits.
    t_free : float
        The end of the certified-free prefix: ``[0, t_free]`` is certified free when
        ``t_free > 0`` (1.0 when free; 0 certifies nothing, e.g. when the first pose itself
        collides).  For a collision the first contact lies in ``(t_free, t_hit]`` (in
        ``[0, t_hit]`` when ``t_free`` is 0).  A check that stops at the first collision it
        finds (``first=False``) still reports a valid prefix, though not the longest.
    t_hit : float or None
        The fraction of a colliding pose (collision only).
    clearance : float
        The clearance the verdict is about (0: contact).
    tests : int
        Distance tests made (one per piece).
    depth : int
        The deepest bisection level reached (0: the whole segment at once).
    """

    verdict: str
    t_free: float
    t_hit: float | None
    clearance: float
    tests: int
    depth: int

    @property
    def free(self) -> bool:
        """Whether the segment is certified free."""
        return self.verdict == "free"

    def as_dict(self) -> dict:
        """The fields as a plain dictionary (JSON-ready)."""
        return {"verdict": self.verdict, "t_free": self.t_free, "t_hit": self.t_hit,
                "clearance": self.clearance, "tests": self.tests, "depth": self.depth}


# ---------------------------------------------------------------------------------------------
# planar geometry


class PlanarSegments:
    """A planar body among planar obstacles: exact pose tests and distance tests for
    :func:`certify_segment` (poses ``(x, y, yaw)``: ``world = R(yaw) body + (x, y)``).

    Parameters
    ----------
    body : PlanarShape
        The body in its own frame (:func:`ratmotion.planning.scene.convert.planar_shape`).
    obstacles : ObstacleSet
        (:func:`ratmotion.planning.scene.convert.planar_obstacles`).
    clearance : float
        The distance the body must keep from every obstacle (>= 0; 0 forbids contact only).
    """

    pose_size = 3
    interpolate = staticmethod(se2_interpolate)

    @staticmethod
    def interpolate_half(a: NDArray, b: NDArray) -> tuple[float, float, float]:
        """The pose of :func:`se2_interpolate` at ``s = 0.5`` (the same arithmetic, scalar)."""
        return _se2_half(a, b)

    def __init__(self, body: Any, obstacles: Any, clearance: float = 0.0) -> None:
        self.clearance = _clearance(clearance)
        self.body = body
        self.obstacles = obstacles
        self.radius = body_radius(body)
        shapes = list(obstacles.shapes)
        polys = [s.geometry for s in shapes if not s.is_circle]
        self._index = np.array([i for i, s in enumerate(shapes) if not s.is_circle], dtype=np.int64)
        self._union = shapely.union_all(polys) if polys else None
        if self._union is not None:
            shapely.prepare(self._union)
        circles = [(i, s) for i, s in enumerate(shapes) if s.is_circle]
        self._circle_index = np.array([i for i, _ in circles], dtype=np.int64)
        self._centres = np.array([np.asarray(s.center, float) for _, s in circles]).reshape(-1, 2)
        self._centre_points = shapely.points(self._centres) if circles else np.zeros(0, object)
        self._radii = np.array([s.radius for _, s in circles], dtype=float)
        self._polys = np.array(polys, dtype=object)
        self.is_circle = bool(body.is_circle)
        if self.is_circle:
            self._bc = np.asarray(body.center, float)
            self._br = float(body.radius)
            self._ring = None
        else:
            g = body.geometry
            simple = g.geom_type == "Polygon" and not len(g.interiors)
            self._ring = np.asarray(g.exterior.coords, dtype=float) if simple else None
            self._geometry = g
            self._nc = int(shapely.get_num_coordinates(g))
            if self._ring is not None:
                self._scratch = np.array([shapely.polygons(self._ring)], dtype=object)
                self._buffer = np.empty_like(self._ring)
        self._rot = np.empty((2, 2))
        self.empty = self._union is None and not len(self._radii)
        #: the size of the coordinates that enter a distance (for the rounding margin)
        self.scale_base = 2.0 * self.radius + float(getattr(obstacles, "max_abs", 0.0))

    # -- placement ------------------------------------------------------------------------------
    def _placed(self, P: NDArray) -> NDArray:
        """The polygonal body at poses (T, 3) as shapely geometries (T,)."""
        return placed_planar(P, self._ring, self._geometry, self._nc)

    def _placed_one(self, pose: NDArray) -> Any:
        """The polygonal body at one pose as an array of one geometry (for simple polygons a
        reused one, moved in place: valid until the next call)."""
        if self._ring is None:
            return self._placed(np.asarray(pose, dtype=float).reshape(1, 3))
        c, s = math.cos(pose[2]), math.sin(pose[2])
        R = self._rot
        R[0, 0], R[0, 1], R[1, 0], R[1, 1] = c, s, -s, c
        buf = self._buffer
        np.matmul(self._ring, R, out=buf)
        buf[:, 0] += pose[0]
        buf[:, 1] += pose[1]
        shapely.set_coordinates(self._scratch, buf)
        return self._scratch

    def _centres_at(self, P: NDArray) -> NDArray:
        """Centres (T, 2) of a circle body at poses (T, 3)."""
        c, s = np.cos(P[:, 2]), np.sin(P[:, 2])
        x, y = self._bc
        return np.column_stack([P[:, 0] + c * x - s * y, P[:, 1] + s * x + c * y])

    # -- tests ------------------------------------------------------------------------------------
    def within_one(self, pose: Sequence[float], distance: float) -> bool:
        """Whether the body at one pose comes within ``distance`` of an obstacle (``distance``
        <= 0: touches one; shapely's exact predicate is used then)."""
        if self.empty:
            return False
        d = float(distance)
        if self.is_circle:
            c, s = math.cos(pose[2]), math.sin(pose[2])
            x, y = self._bc
            cx, cy = pose[0] + c * x - s * y, pose[1] + s * x + c * y
            reach = max(d, 0.0) + self._br
            if self._union is not None and shapely.dwithin(self._union, shapely.Point(cx, cy), reach):
                return True
            if len(self._radii):
                gap = np.hypot(cx - self._centres[:, 0], cy - self._centres[:, 1])
                return bool((gap <= self._radii + reach).any())
            return False
        G = self._placed_one(pose)[0]
        if self._union is not None:
            if d <= 0:
                if shapely.intersects(self._union, G):
                    return True
            elif shapely.dwithin(self._union, G, d):
                return True
        if len(self._radii):
            return bool(shapely.dwithin(self._centre_points, G, self._radii + max(d, 0.0)).any())
        return False

    def within(self, poses: ArrayLike, distance: ArrayLike) -> NDArray:
        """(T,) bool: the body at poses (T, 3) comes within ``distance`` (T,) of an obstacle
        (``distance`` <= 0: touches one; shapely's exact predicate is used then)."""
        P = np.asarray(poses, dtype=float).reshape(-1, 3)
        d = np.broadcast_to(np.asarray(distance, dtype=float), (len(P),))
        if len(P) == 1:
            return np.array([self.within_one(P[0], float(d[0]))])
        out = np.zeros(len(P), dtype=bool)
        if self.empty or not len(P):
            return out
        if self.is_circle:
            C = self._centres_at(P)
            reach = np.maximum(d, 0.0) + self._br
            if self._union is not None:
                out |= shapely.dwithin(self._union, shapely.points(C), reach)
            if len(self._radii):
                gap = np.hypot(C[:, None, 0] - self._centres[None, :, 0],
                               C[:, None, 1] - self._centres[None, :, 1])
                out |= (gap <= (self._radii[None, :] + reach[:, None])).any(axis=1)
            return out
        G = self._placed(P)
        zero = d <= 0
        if self._union is not None:
            if zero.all():
                out |= shapely.intersects(self._union, G)
            else:
                out |= np.where(zero, shapely.intersects(self._union, G),
                                shapely.dwithin(self._union, G, d))
        if len(self._radii):
            out |= shapely.dwithin(self._centre_points[:, None], G[None, :],
                                   self._radii[:, None] + np.maximum(d, 0.0)[None, :]).any(axis=0)
        return out

    def hits(self, poses: ArrayLike) -> NDArray:
        """(T,) bool: the body at poses (T, 3) touches an obstacle or comes within the
        clearance of one (an exact test at each pose)."""
        P = np.asarray(poses, dtype=float).reshape(-1, 3)
        return self.within(P, np.full(len(P), self.clearance))

    def hit_one(self, pose: Sequence[float]) -> bool:
        """:meth:`hits` of one pose."""
        return self.within_one(pose, self.clearance)

    def first_hit(self, poses: ArrayLike) -> int:
        """The index of the first of poses (T, 3) that :meth:`hits`, or -1."""
        h = self.hits(poses)
        return int(np.argmax(h)) if h.any() else -1

    def free(self, poses: ArrayLike, need: ArrayLike) -> NDArray:
        """(T,) bool: the body at poses (T, 3) is farther than ``need`` (T,) from every
        obstacle."""
        P = np.asarray(poses, dtype=float).reshape(-1, 3)
        need = np.asarray(need, dtype=float)
        return ~self.within(P, np.maximum(need, _TINY))

    def free_one(self, pose: Sequence[float], need: float) -> bool:
        """:meth:`free` of one pose."""
        return not self.within_one(pose, max(float(need), _TINY))

    def obstacles_hit(self, pose: ArrayLike, distance: float | None = None) -> list[int]:
        """Indices of the obstacles the body at ``pose`` touches (or comes within
        ``distance``, default the clearance, of)."""
        P = np.asarray(pose, dtype=float).reshape(1, 3)
        d = self.clearance if distance is None else float(distance)
        out: list[int] = []
        if self.is_circle:
            C = self._centres_at(P)
            if len(self._polys):
                near = shapely.dwithin(self._polys, shapely.points(C)[0], d + self._br)
                out += [int(i) for i in self._index[near]]
            if len(self._radii):
                gap = np.hypot(C[0, 0] - self._centres[:, 0], C[0, 1] - self._centres[:, 1])
                out += [int(i) for i in self._circle_index[gap <= self._radii + self._br + d]]
            return sorted(out)
        G = self._placed(P)[0]
        if len(self._polys):
            near = shapely.intersects(self._polys, G) if d <= 0 else shapely.dwithin(self._polys, G, d)
            out += [int(i) for i in self._index[near]]
        if len(self._radii):
            out += [int(i) for i in self._circle_index[shapely.dwithin(self._centre_points, G,
                                                                       self._radii + d)]]
        return sorted(out)

    def distance(self, pose: ArrayLike) -> float:
        """The distance from the body at ``pose`` to the nearest obstacle (0 when they touch;
        inf without obstacles)."""
        P = np.asarray(pose, dtype=float).reshape(1, 3)
        if self.empty:
            return math.inf
        if self.is_circle:
            C = self._centres_at(P)[0]
            best = math.inf
            if self._union is not None:
                best = float(shapely.distance(self._union, shapely.Point(C))) - self._br
            if len(self._radii):
                best = min(best, float((np.hypot(*(C - self._centres).T) - self._radii).min()) - self._br)
            return max(best, 0.0)
        G = self._placed(P)[0]
        best = math.inf
        if self._union is not None:
            best = float(shapely.distance(self._union, G))
        if len(self._radii):
            best = min(best, float((shapely.distance(self._centre_points, G) - self._radii).min()))
        return max(best, 0.0)

    def coordinate_size(self, a: NDArray, b: NDArray) -> float:
        """The size of the coordinates of the segment's poses and the scene (the scale of the
        rounding margin)."""
        return float(max(abs(a[0]), abs(a[1]), abs(b[0]), abs(b[1]))) + self.scale_base


# ---------------------------------------------------------------------------------------------
# spatial geometry


class SpatialSegments:
    """A spatial body among spatial obstacles: exact pose tests and certified distance tests
    for :func:`certify_segment` (poses ``(x, y, z, qx, qy, qz, qw)``, unit quaternions).

    Parameters
    ----------
    body : Solid
        The body in its own frame (:func:`ratmotion.planning.scene.convert.solid`).
    obstacles : sequence of Solid
        World frame (mesh obstacles watertight).
    clearance : float
        The distance the body must keep from every obstacle (>= 0).
    """

    pose_size = 7
    interpolate = staticmethod(se3_interpolate)

    @staticmethod
    def interpolate_half(a: NDArray, b: NDArray) -> NDArray:
        """The pose of :func:`se3_interpolate` at ``s = 0.5``."""
        return se3_interpolate(a, b, _HALF)[0]

    def __init__(self, body: Any, obstacles: Sequence[Any], clearance: float = 0.0) -> None:
        from ratmotion.geometry.prepared3d import prepare_body3d, prepare_scene3d

        self.clearance = _clearance(clearance)
        self.body = body
        self.obstacles = tuple(obstacles)
        self.radius = body_radius(body)
        self.scene = prepare_scene3d(self.obstacles)
        self.prepared = prepare_body3d(body)
        self.empty = len(self.obstacles) == 0
        self._exact = None if self.empty else self.scene.exact(body)
        self._boxes = np.asarray(self.scene.world_boxes, dtype=float).reshape(-1, 2, 3)
        # surfaces only (a non-convex body or obstacle mesh): a free piece also needs no
        # containment at one of its poses
        self._containment = (not body.convex) or any(
            s.kind == "mesh" and not s.convex for s in self.obstacles)
        self.scale_base = float(body.diameter) + float(self.scene.world_abs)

    @staticmethod
    def matrices(poses: ArrayLike) -> NDArray:
        """Weight-first 4x4 placements ``[[1, 0], [t, R(q / |q|)]]`` (T, 4, 4) of poses (T, 7)
        (the rotation of a quaternion, scalar last, in the homogeneous form
        ``R = I + s [[-(y2 + z2), xy - zw, xz + yw], ...]`` with ``s = 2 / |q|^2``)."""
        P = np.asarray(poses, dtype=float).reshape(-1, 7)
        x, y, z, w = P[:, 3], P[:, 4], P[:, 5], P[:, 6]
        s = 2.0 / (x * x + y * y + z * z + w * w)
        M = np.zeros((len(P), 4, 4))
        M[:, 0, 0] = 1.0
        M[:, 1:, 0] = P[:, :3]
        M[:, 1, 1] = 1.0 - s * (y * y + z * z)
        M[:, 1, 2] = s * (x * y - z * w)
        M[:, 1, 3] = s * (x * z + y * w)
        M[:, 2, 1] = s * (x * y + z * w)
        M[:, 2, 2] = 1.0 - s * (x * x + z * z)
        M[:, 2, 3] = s * (y * z - x * w)
        M[:, 3, 1] = s * (x * z - y * w)
        M[:, 3, 2] = s * (y * z + x * w)
        M[:, 3, 3] = 1.0 - s * (x * x + y * y)
        return M

    def within(self, poses: ArrayLike, distance: float) -> NDArray:
        """(T,) bool: the body at poses (T, 7) touches an obstacle or comes within
        ``distance`` of one (fcl's collision and containment; ``distance > 0`` uses fcl's
        distance, an estimate)."""
        P = np.asarray(poses, dtype=float).reshape(-1, 7)
        if self.empty or not len(P):
            return np.zeros(len(P), dtype=bool)
        M = self.matrices(P)
        return np.array([bool(self._exact.hits(m, float(distance))) for m in M], dtype=bool)

    def hits(self, poses: ArrayLike) -> NDArray:
        """(T,) bool: the body at poses (T, 7) touches an obstacle or comes within the
        clearance of one."""
        return self.within(poses, self.clearance)

    def first_hit(self, poses: ArrayLike) -> int:
        """The index of the first of poses (T, 7) that :meth:`hits`, or -1 (the tests of
        :meth:`~ratmotion.geometry.exact_scene.ExactScene.first_hit`, batched)."""
        if self.empty:
            return -1
        P = np.asarray(poses, dtype=float).reshape(-1, 7)
        return int(self._exact.first_hit(self.matrices(P), self.clearance)[0])

    def hit_one(self, pose: Sequence[float]) -> bool:
        """:meth:`hits` of one pose."""
        return self.first_hit(np.asarray(pose, dtype=float)[None]) >= 0

    def free_one(self, pose: Sequence[float], need: float) -> bool:
        """:meth:`free` of one pose."""
        return bool(self.free(np.asarray(pose, dtype=float)[None], np.array([float(need)]))[0])

    def obstacles_hit(self, pose: ArrayLike, distance: float | None = None) -> list[int]:
        """Indices of the obstacles the body at ``pose`` touches (or comes within
        ``distance``, default the clearance, of)."""
        if self.empty:
            return []
        d = self.clearance if distance is None else float(distance)
        return sorted(self._exact.hits(self.matrices(pose)[0], d))

    def distance(self, pose: ArrayLike) -> float:
        """fcl's distance from the body at ``pose`` to the nearest obstacle (0 on contact;
        an estimate: fcl's distance can overestimate)."""
        if self.empty:
            return math.inf
        return float(self._exact.min_distance(self.matrices(pose)[0]))

    def coordinate_size(self, a: NDArray, b: NDArray) -> float:
        """The size of the coordinates of the segment's poses and the scene."""
        return float(max(np.abs(a[:3]).max(), np.abs(b[:3]).max())) + self.scale_base

    def free(self, poses: ArrayLike, need: ArrayLike) -> NDArray:
        """(T,) bool: the body at poses (T, 7) is certified farther than ``need`` (T,) from
        every obstacle.

        First the body's bounding sphere (centre the reference point, radius
        :attr:`radius`) against the obstacles' boxes; then, for poses near a box, the
        separating-axis lower bounds between the body's convex covers (descending the cover
        hierarchy of a non-convex body) and the candidate obstacle parts; where only surfaces
        are covered, also no containment at the pose (exact test)."""
        from ratmotion.geometry.separation3d import hull_dop_maxima, pair_lower_bounds

        P = np.asarray(poses, dtype=float).reshape(-1, 7)
        need = np.broadcast_to(np.asarray(need, dtype=float), (len(P),))
        out = np.ones(len(P), dtype=bool)
        if self.empty or not len(P):
            return out
        t = P[:, :3]
        B = self._boxes
        gap = np.maximum(np.maximum(B[None, :, 0] - t[:, None], t[:, None] - B[None, :, 1]), 0.0)
        box_d = np.sqrt(np.einsum("tnk,tnk->tn", gap, gap))
        near = (box_d <= (self.radius + need)[:, None]).any(axis=1)
        idx = np.flatnonzero(near)
        if not len(idx):
            return out
        sc = self.scene
        fld = sc.field
        k = sc.scale
        M = self.matrices(P[idx])
        R, tt = M[:, 1:, 1:], M[:, 1:, 0]
        ok = np.ones(len(idx), dtype=bool)
        # (pose, node) pairs to prove; a node's cover is a point set in the body frame
        pose_of = np.arange(len(idx))
        node = np.zeros(len(idx), dtype=np.int64)
        children = self.prepared.children
        rounding = self.prepared.rounding
        step = max(1, CANDIDATE_BLOCK // max(fld.n_parts, 1))  # (items per candidate block)
        while len(pose_of):
            pts, _, _ = self.prepared.covers(node)
            W = np.einsum("aij,amj->ami", R[pose_of], pts) + tt[pose_of][:, None, :]
            F = (W - sc.centre) / k
            reach = (need[idx[pose_of]] + rounding) / k
            lo, hi = F.min(axis=1), F.max(axis=1)
            dop_hull = hull_dop_maxima(F)
            leaf = children[node, 0] < 0
            bad_item = np.zeros(len(pose_of), dtype=bool)
            # blocks of items and of pairs (bounded memory however many parts are in reach);
            # items of a pose already refused by a leaf are moot
            for i0 in range(0, len(pose_of), step):
                rows = np.arange(i0, min(i0 + step, len(pose_of)))
                rows = rows[ok[pose_of[rows]]]
                if not len(rows):
                    continue
                pe, pp = np.nonzero(fld.candidates(lo[rows], hi[rows], reach[rows][:, None, None]))
                pe = rows[pe]
                for s0 in range(0, len(pe), PAIR_BLOCK):
                    e, q = pe[s0:s0 + PAIR_BLOCK], pp[s0:s0 + PAIR_BLOCK]
                    live = ~bad_item[e] & ok[pose_of[e]]
                    e, q = e[live], q[live]
                    if not len(e):
                        continue
                    bound, _ = pair_lower_bounds(fld, F, e, q, reach[e], dop_hull=dop_hull,
                                                 dop_part=sc.dop_rows(q))
                    bad = np.unique(e[~(bound > reach[e])])
                    bad_item[bad] = True
                    ok[pose_of[bad[leaf[bad]]]] = False
            grow = bad_item & ~leaf & ok[pose_of]
            pose_of = np.repeat(pose_of[grow], 2)
            node = children[node[grow]].ravel()
        if self._containment:
            for j in np.flatnonzero(ok):
                if self._exact.hits(M[j], 0.0):
                    ok[j] = False
        out[idx] = ok
        return out


def _clearance(value: Any) -> float:
    try:
        c = float(value)
    except (TypeError, ValueError):
        raise InvalidInputError(f"clearance: expected a number >= 0, got {value!r}") from None
    if not (math.isfinite(c) and c >= 0):
        raise InvalidInputError(f"clearance: expected a finite number >= 0, got {value!r}")
    return c


def segment_geometry(body: Any, obstacles: Any, clearance: float = 0.0) -> PlanarSegments | SpatialSegments:
    """The segment tests for a body and obstacles: :class:`PlanarSegments` for a planar body
    (a PlanarShape, shapely polygon or planar scene shape), :class:`SpatialSegments` for a
    spatial one (a Solid, trimesh mesh or spatial scene shape); converted by
    :mod:`ratmotion.planning.scene.convert`."""
    from ratmotion.geometry.figures import ObstacleSet, PlanarShape
    from ratmotion.planning.scene import convert

    kind = getattr(body, "kind", None)
    planar = isinstance(body, PlanarShape) or kind in ("polygon", "circle") or \
        getattr(body, "geom_type", None) in ("Polygon", "MultiPolygon")
    if planar:
        b = convert.planar_shape(body)
        obs = obstacles if isinstance(obstacles, ObstacleSet) else convert.planar_obstacles(list(obstacles))
        return PlanarSegments(b, obs, clearance)
    return SpatialSegments(convert.solid(body), convert.solids(obstacles), clearance)


# ---------------------------------------------------------------------------------------------
# the bisection


def certify_segment(geometry: PlanarSegments | SpatialSegments, a: ArrayLike, b: ArrayLike, *,
                    first: bool = True, max_depth: int = MAX_DEPTH, max_pieces: int = MAX_PIECES,
                    tolerance: float = BRACKET_TOLERANCE, growth_factor: float = 1.0
                    ) -> SegmentCertificate:
    """Certify the segment of OMPL's interpolation from pose ``a`` to pose ``b``.

    A certified bisection (see the module docstring): level by level, each piece ``[lo, hi]``
    is tested at its middle pose; it is free when the body there is farther than
    ``g + clearance + margin`` from every obstacle (``g = (hi - lo) / 2 * L + jump``, from
    :func:`segment_speed`), a witness of collision when the body there touches an obstacle
    (or comes within the clearance), and halved otherwise.

    Parameters
    ----------
    geometry : PlanarSegments or SpatialSegments
    a, b : (3,) or (7,) float
        The end poses (unit quaternions for SE(3)).
    first : bool
        Refine a collision to its first contact: pieces after the earliest witness are
        dropped, and the bisection goes on until the bracket ``(t_free, t_hit]`` is narrower
        than ``tolerance`` (or the depth limit).  With ``first=False`` the check stops at the
        first witness it meets (the end pose is tested first): the fast yes/no answer.
    max_depth : int
        Levels at most; pieces still open below are undecided.
    max_pieces : int
        Open pieces at most in one level (beyond it the segment is undecided).
    tolerance : float
        Bracket width at which a collision is reported (``first=True``).
    growth_factor : float
        Factor applied to the growth ``g`` (1; smaller values make the test unsound, for
        tests that show that the bound matters).

    Returns
    -------
    SegmentCertificate
    """
    a = np.asarray(a, dtype=float).reshape(-1)
    b = np.asarray(b, dtype=float).reshape(-1)
    if a.shape != (geometry.pose_size,) or b.shape != a.shape:
        raise InvalidInputError(f"poses: expected two poses of {geometry.pose_size} values, got "
                                f"shapes {a.shape} and {b.shape}")
    if not (math.isfinite(float(a.sum())) and math.isfinite(float(b.sum()))):
        raise InvalidInputError("poses: values must be finite")
    c = geometry.clearance
    if geometry.empty:
        return SegmentCertificate("free", 1.0, None, c, 0, 0)
    L, jump = segment_speed(a, b, geometry.radius)
    size = geometry.coordinate_size(a, b)
    interp = geometry.interpolate
    # level 0: the whole segment, one pose (the common case of a segment in the open)
    mid0 = geometry.interpolate_half(a, b)
    tests = 1
    margin0 = float(rounding_margin(size, degree=1, depth=1, iterative=True))
    if geometry.free_one(mid0, growth_factor * (0.5 * L + jump) + c + margin0):
        return SegmentCertificate("free", 1.0, None, c, tests, 0)
    t_hit = math.inf
    if not first:
        tests += 1
        if geometry.hit_one(b):
            return SegmentCertificate("collision", 0.0, 1.0, c, tests, 0)
    tests += 1
    if geometry.hit_one(mid0):
        if not first:
            return SegmentCertificate("collision", 0.0, 0.5, c, tests, 0)
        t_hit = 0.5
    margins = rounding_margin(size, degree=1, depth=np.arange(1, int(max_depth) + 2), iterative=True)
    lo = np.array([0.0, 0.5])
    hi = np.array([0.5, 1.0])
    keep = lo < t_hit
    lo, hi = lo[keep], hi[keep]
    depth = 0
    for depth in range(1, int(max_depth) + 1):
        mid = 0.5 * (lo + hi)
        poses = interp(a, b, mid)
        need = growth_factor * (0.5 * (hi - lo) * L + jump) + c + float(margins[depth])
        tests += len(mid)
        open_ = ~geometry.free(poses, need)
        if open_.any():
            # the first open piece whose middle pose collides: pieces are disjoint and in
            # order, so every later one lies beyond its middle and is dropped below
            k = geometry.first_hit(poses[open_])
            tests += int(open_.sum()) if k < 0 else k + 1
            if k >= 0:
                t_hit = min(t_hit, float(mid[open_][k]))
                if not first:
                    return SegmentCertificate("collision", float(lo[open_].min()), t_hit, c,
                                              tests, depth)
        lo, hi, mid = lo[open_], hi[open_], mid[open_]
        if not len(lo):
            break
        t_free = min(float(lo.min()), t_hit)
        if t_hit < math.inf and t_hit - t_free <= tolerance:
            return SegmentCertificate("collision", t_free, t_hit, c, tests, depth)
        if depth == max_depth:
            break
        lo = np.column_stack([lo, mid]).ravel()
        hi = np.column_stack([mid, hi]).ravel()
        keep = lo < t_hit
        lo, hi = lo[keep], hi[keep]
        if len(lo) > max_pieces:
            break
    if not len(lo) and t_hit == math.inf:
        return SegmentCertificate("free", 1.0, None, c, tests, depth)
    t_free = min(float(lo.min()) if len(lo) else t_hit, t_hit)
    if t_hit < math.inf:
        return SegmentCertificate("collision", t_free, t_hit, c, tests, depth)
    return SegmentCertificate("undecided", t_free, None, c, tests, depth)
