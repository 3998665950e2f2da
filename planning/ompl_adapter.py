"""The one module that speaks OMPL: state spaces, validity, motion validation, planners, seeds.

Everything OMPL-specific lives here; the keyframe search
(:mod:`ratmotion.planning.keyframes`) only sees numpy arrays of poses.

* SE(2) / SE(3) spaces with the scene's workspace bounds (OMPL's yaw lives in [-pi, pi]; every
  yaw is wrapped into [-pi, pi) by :func:`wrap_angle` before it reaches OMPL).
* Validity: the body grown by the margin ``delta`` must not touch any obstacle.  Planar:
  the obstacles are grown by ``delta`` once (one prepared shapely geometry, circles exact up to
  a circumscribing factor), and a state is valid when the placed body misses them.  Spatial:
  python-fcl through :class:`ratmotion.geometry.solids.ExactScene` with clearance ``delta``.
* Motion validation: a segment must keep the real body at least ``delta / 2`` from every
  obstacle, the guarantee of checking the grown body at states spaced so that no body point
  moves more than ``delta`` between them (point displacement bound ``|dx| + r |dphi|``, ``r``
  the body's circumradius about its reference point; spatially ``|dx| + r * angle``).  Planar
  segments are decided hierarchically (:meth:`PlanarChecker.segment_valid`): a sub-segment is
  accepted at once when the grown body at its middle is farther from the grown obstacles than
  every point can move minus ``delta / 2``, so only pieces near obstacles are refined.  The
  polyline then has clearance and a motion close to it is free.  Spatial segments use
  conservative advancement instead (:meth:`SpatialChecker.segment_valid`: from a pose at
  distance ``c > delta`` the next check is ``c - delta / 2`` of point displacement further),
  with fcl's distances.
* Planners by name (``PLANNERS``); PRM and PRMstar are refused (they call Python callbacks
  from a helper thread while ``solve()`` holds the GIL: a deadlock).
* Seeding: ``ou.RNG.setSeed`` before the planner is built (silenced when repeated in one
  process); iteration-count termination combined with the time limit.

OMPL's log level is set to warnings at import (its Debug/Info lines go to C-level stdout).
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass
from time import perf_counter
from typing import Any, Sequence

import numpy as np
import shapely
from numpy.typing import ArrayLike, NDArray

from ompl import base as ob
from ompl import geometric as og
from ompl import util as ou

from ratmotion.motions.errors import InvalidInputError

__all__ = [
    "PLANNERS",
    "REFUSED_PLANNERS",
    "wrap_angle",
    "shortest_turn",
    "unwrap_from",
    "set_seed",
    "ompl_seed",
    "check_planner_name",
    "PlanarChecker",
    "SpatialChecker",
    "LegResult",
    "plan_leg",
    "plan_baseline",
]

ou.setLogLevel(ou.LOG_WARN)

#: Geometric planners of this OMPL build that the adapter accepts.
PLANNERS: tuple[str, ...] = (
    "RRT", "RRTConnect", "RRTstar", "InformedRRTstar", "SORRTstar", "AORRTC", "BITstar",
    "FMT", "BFMT", "KPIECE1", "BKPIECE1", "LBKPIECE1",
)
#: Planners refused, with the reason.
REFUSED_PLANNERS: dict[str, str] = {
    name: (f"{name} is not supported: it calls the Python termination condition from a helper "
           "thread while solve() holds the GIL and deadlocks, and its roadmap thread makes it "
           "non-deterministic")
    for name in ("PRM", "PRMstar")
}

_TWO_PI = 2.0 * np.pi


def wrap_angle(phi: ArrayLike) -> NDArray:
    """Angles reduced into [-pi, pi) (never exactly pi: a goal yaw of pi made RRTConnect fail
    on every seed)."""
    p = np.asarray(phi, dtype=float)
    w = np.mod(p + np.pi, _TWO_PI) - np.pi
    return np.where(w >= np.pi, w - _TWO_PI, w)


def shortest_turn(d: ArrayLike) -> NDArray:
    """The turn OMPL's SO(2) interpolation makes for an angle difference ``d``: ``d`` itself
    when ``|d| <= pi`` (a turn of exactly pi keeps its sign), else reduced into [-pi, pi]."""
    d = np.asarray(d, dtype=float)
    r = np.mod(d + np.pi, _TWO_PI) - np.pi
    return np.where(np.abs(d) <= np.pi, d, np.where(r == -np.pi, np.copysign(np.pi, d), r))


def unwrap_from(phi0: float, phis: ArrayLike) -> NDArray:
    """Angles ``phis`` (any branch) unwrapped by the shortest step, starting from ``phi0``.

    Returns an array whose first entry is exactly ``phi0`` and whose steps
    ``out[i+1] - out[i]`` are ``shortest_turn(phis[i+1] - phis[i])`` (the way OMPL
    interpolates SO(2)); ``phis[0]`` is taken to equal ``phi0`` modulo 2 pi.
    """
    p = np.asarray(phis, dtype=float)
    steps = shortest_turn(np.diff(p))
    out = np.concatenate([[float(phi0)], float(phi0) + np.cumsum(steps)])
    return out


def ompl_seed(seed: int) -> int:
    """OMPL's seed for a scene seed in [0, 2**32 - 1]: ``seed + 1`` (OMPL ignores a seed of 0
    and would draw a random one), with 2**32 - 1 mapped to 2**32 - 1."""
    return min(int(seed) + 1, 2**32 - 1)


def set_seed(seed: int) -> None:
    """Seed OMPL's random generator with :func:`ompl_seed` (a repeated seed in one process
    logs an OMPL error that is harmless for newly built planners; it is silenced)."""
    ou.setLogLevel(ou.LOG_NONE)
    try:
        ou.RNG.setSeed(ompl_seed(seed))
    finally:
        ou.setLogLevel(ou.LOG_WARN)


def check_planner_name(name: str, where: str = "plan.planner") -> str:
    """Return ``name`` if the adapter can use it; raise InvalidInputError otherwise."""
    if name in REFUSED_PLANNERS:
        raise InvalidInputError(f"{where}: {REFUSED_PLANNERS[name]}")
    if name not in PLANNERS:
        raise InvalidInputError(f"{where}: unknown planner {name!r} (available: "
                                f"{', '.join(PLANNERS)})")
    return name


# ---------------------------------------------------------------------------------------------
# validity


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

    def __init__(self, body: Any, obstacles: Any, delta: float, *, step: float | None = None,
                 quad_segs: int = 8) -> None:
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
        T = len(P)
        c, s = np.cos(P[:, 2]), np.sin(P[:, 2])
        if self._ring is not None:
            bx, by = self._ring[:, 0], self._ring[:, 1]
            ring = np.empty((T, len(bx), 2))
            ring[..., 0] = P[:, 0, None] + c[:, None] * bx - s[:, None] * by
            ring[..., 1] = P[:, 1, None] + s[:, None] * bx + c[:, None] * by
            return shapely.polygons(ring)
        nc = self._nc

        def move(xy: NDArray) -> NDArray:
            q = xy.reshape(T, nc, 2)
            x = c[:, None] * q[..., 0] - s[:, None] * q[..., 1] + P[:, None, 0]
            y = s[:, None] * q[..., 0] + c[:, None] * q[..., 1] + P[:, None, 1]
            return np.stack([x, y], axis=-1).reshape(-1, 2)

        return shapely.transform(np.full(T, self._body, dtype=object), move)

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


def body_radius(body: Any) -> float:
    """Circumradius of a planar body about its reference point (the body-frame origin)."""
    if body.is_circle:
        return float(np.hypot(*body.center) + body.radius)
    xy = shapely.get_coordinates(body.geometry)
    return float(np.sqrt((xy**2).sum(axis=1)).max())


class SpatialChecker:
    """Validity of spatial poses (x, y, z, qx, qy, qz, qw) for the body grown by ``delta``
    (python-fcl through ExactScene with clearance ``delta``)."""

    def __init__(self, body: Any, obstacles: Sequence[Any], delta: float, *,
                 step: float | None = None) -> None:
        from ratmotion.geometry.solids import ExactScene

        self.delta = float(delta)
        self.step = float(delta if step is None else step)
        if not self.step > 0:
            raise InvalidInputError(f"step: segment check spacing must be > 0, got {step!r}")
        self._scene = ExactScene(body, obstacles)
        # circumradius of the body about its reference point (the body-frame origin)
        pts = np.asarray(body.core, dtype=float)
        self.radius = float(np.sqrt((pts**2).sum(axis=1)).max() + body.rounding)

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
        from ratmotion.motions.spatial import pose_to_matrix

        length = self._bound(a, b)
        s = 0.0
        while True:
            c = self._scene.min_distance(pose_to_matrix(self._at(a, b, np.array([s])))[0])
            if not c > self.delta:
                return False
            if s >= 1.0 or length == 0:
                return True
            s = min(1.0, s + (c - 0.5 * self.delta) / length)

    def _bound(self, a: NDArray, b: NDArray) -> float:
        qa, qb = a[3:] / np.linalg.norm(a[3:]), b[3:] / np.linalg.norm(b[3:])
        theta = 2.0 * np.arccos(min(1.0, abs(float(np.dot(qa, qb)))))
        return float(np.linalg.norm(b[:3] - a[:3])) + self.radius * theta

    def segment_poses(self, a: NDArray, b: NDArray) -> NDArray:
        """Poses from ``a`` to ``b`` (straight position, slerp of the shortest rotation) spaced
        so that no body point moves more than ``step`` between neighbours."""
        n = max(1, int(np.ceil(self._bound(a, b) / self.step)))
        return self._at(a, b, np.linspace(0.0, 1.0, n + 1))

    def _at(self, a: NDArray, b: NDArray, s: NDArray) -> NDArray:
        qa, qb = a[3:] / np.linalg.norm(a[3:]), b[3:] / np.linalg.norm(b[3:])
        d = float(np.dot(qa, qb))
        if d < 0:
            qb, d = -qb, -d
        theta = 2.0 * np.arccos(min(1.0, d))
        half = theta / 2
        if half < 1e-9:
            q = qa[None] * (1 - s[:, None]) + qb[None] * s[:, None]
        else:
            q = (np.sin((1 - s) * half)[:, None] * qa + np.sin(s * half)[:, None] * qb) / np.sin(half)
        q /= np.linalg.norm(q, axis=1, keepdims=True)
        x = a[:3][None] + s[:, None] * (b[:3] - a[:3])[None]
        return np.column_stack([x, q])


# ---------------------------------------------------------------------------------------------
# OMPL glue


def _make_space(dim: int, bounds: NDArray):
    if dim == 2:
        sp = ob.SE2StateSpace()
        b = ob.RealVectorBounds(2)
    else:
        sp = ob.SE3StateSpace()
        b = ob.RealVectorBounds(3)
    for i in range(dim):
        b.setLow(i, float(bounds[0][i]))
        b.setHigh(i, float(bounds[1][i]))
    sp.setBounds(b)
    return sp


def _read(state: Any, dim: int) -> tuple:
    """Values of a state (copied; callback states are borrowed)."""
    if dim == 2:
        return (state.getX(), state.getY(), state.getYaw())
    r = state.rotation()
    return (state.getX(), state.getY(), state.getZ(), r.x, r.y, r.z, r.w)


def _write(state: Any, pose: NDArray, dim: int) -> None:
    if dim == 2:
        state.setXY(float(pose[0]), float(pose[1]))
        state.setYaw(float(wrap_angle(pose[2])))
    else:
        state.setXYZ(float(pose[0]), float(pose[1]), float(pose[2]))
        q = np.asarray(pose[3:], dtype=float)
        q = q / np.linalg.norm(q)
        r = state.rotation()
        r.x, r.y, r.z, r.w = (float(v) for v in q)


class _SegmentValidator(ob.MotionValidator):
    """Segment check for OMPL (stores the space, never the SpaceInformation)."""

    def __init__(self, si: Any, checker: Any, dim: int, counter: list) -> None:
        super().__init__(si)
        self.space = si.getStateSpace()
        self.checker = checker
        self.dim = dim
        self.counter = counter

    def checkMotion(self, s1: Any, s2: Any) -> bool:  # noqa: N802 (OMPL's name)
        a = np.array(_read(s1, self.dim))
        b = np.array(_read(s2, self.dim))
        self.counter[0] += 1
        return bool(self.checker.segment_valid(a, b))


@dataclass(frozen=True)
class LegResult:
    """One planner query: ``status`` ("exact", "approximate", "timeout", "invalid start",
    "invalid goal", ...), the simplified polyline ``path`` (k, d) (yaws wrapped, as OMPL gives
    them) or None, and times of the plan and simplify stages."""

    status: str
    path: NDArray | None
    plan_seconds: float
    simplify_seconds: float
    checks: int


def plan_leg(
    checker: Any,
    bounds: NDArray,
    start: NDArray,
    goal: NDArray,
    *,
    planner: str = "RRTConnect",
    time_limit: float = 10.0,
    iterations: int | None = None,
    range_: float | None = None,
    simplify: bool = True,
) -> LegResult:
    """Plan one leg from ``start`` to ``goal`` (planar (3,) or spatial (7,) poses).

    A fresh SimpleSetup per query (old paths after ``clear()`` segfault); the planner stops at
    its first solution (RRT, RRTConnect, FMT, KPIECEs), at ``iterations`` termination checks
    (combined with ``time_limit``) or at ``time_limit``.  Returns a :class:`LegResult`.
    """
    check_planner_name(planner)
    dim = 2 if len(start) == 3 else 3
    d = len(start)
    sp = _make_space(dim, bounds)
    ss = og.SimpleSetup(sp)
    counter = [0]

    def is_valid(state: Any) -> bool:
        counter[0] += 1
        return bool(checker.valid(np.array(_read(state, dim)))[0])

    ss.setStateValidityChecker(is_valid)
    si = ss.getSpaceInformation()
    mv = _SegmentValidator(si, checker, dim, counter)
    si.setMotionValidator(mv)
    s0, s1 = sp.allocState(), sp.allocState()
    _write(s0, start, dim)
    _write(s1, goal, dim)
    ss.setStartAndGoalStates(s0, s1)
    pl = getattr(og, planner)(si)
    if range_ is not None and hasattr(pl, "setRange"):
        pl.setRange(float(range_))
    ss.setPlanner(pl)
    ss.setup()
    t0 = perf_counter()
    deadline = t0 + max(float(time_limit), 1e-3)
    if iterations is not None:
        it = itertools.count()
        n = int(iterations)
        ptc = ob.PlannerTerminationCondition(lambda: bool(next(it) >= n or perf_counter() > deadline))
    else:
        ptc = ob.PlannerTerminationCondition(lambda: bool(perf_counter() > deadline))
    status = ss.solve(ptc).asString().lower()
    t_plan = perf_counter() - t0
    t_simp = 0.0
    exact = ss.haveExactSolutionPath()
    if not exact:
        kind = "approximate" if "approximate" in status else status
        if kind == "exact solution":
            kind = "approximate"
        return LegResult(kind, None, t_plan, 0.0, counter[0])
    if simplify:
        t1 = perf_counter()
        # runs to convergence (deterministic) unless the time limit comes first
        ss.simplifySolution(ob.PlannerTerminationCondition(lambda: bool(perf_counter() > deadline)))
        t_simp = perf_counter() - t1
    path = og.PathGeometric(ss.getSolutionPath())
    pts = np.array([_read(path.getState(i), dim) for i in range(path.getStateCount())], dtype=float)
    del path
    return LegResult("exact", pts.reshape(-1, d), t_plan, t_simp, counter[0])


def plan_baseline(
    checker: Any,
    bounds: NDArray,
    start: NDArray,
    goal: NDArray,
    *,
    planner: str = "RRTConnect",
    time_limit: float = 10.0,
    smooth: bool = False,
) -> tuple[str, NDArray | None, NDArray | None, float]:
    """OMPL alone, for comparisons: the validity checker only (``checker.valid`` on states),
    OMPL's default discrete motion validator at its default resolution, ``simplifySolution``,
    and with ``smooth`` also ``PathSimplifier.smoothBSpline`` on a copy.

    Returns ``(status, polyline (k, d) or None, smoothed (m, d) or None, seconds)`` (seconds of
    plan + simplify, plus smoothing when asked).
    """
    check_planner_name(planner)
    dim = 2 if len(start) == 3 else 3
    sp = _make_space(dim, bounds)
    ss = og.SimpleSetup(sp)
    ss.setStateValidityChecker(lambda st: bool(checker.valid(np.array(_read(st, dim)))[0]))
    si = ss.getSpaceInformation()
    s0, s1 = sp.allocState(), sp.allocState()
    _write(s0, start, dim)
    _write(s1, goal, dim)
    ss.setStartAndGoalStates(s0, s1)
    ss.setPlanner(getattr(og, planner)(si))
    ss.setup()
    t0 = perf_counter()
    deadline = t0 + float(time_limit)
    ss.solve(ob.PlannerTerminationCondition(lambda: bool(perf_counter() > deadline)))
    if not ss.haveExactSolutionPath():
        return "failed", None, None, perf_counter() - t0
    ss.simplifySolution()
    path = og.PathGeometric(ss.getSolutionPath())
    pts = np.array([_read(path.getState(i), dim) for i in range(path.getStateCount())], dtype=float)
    smoothed = None
    if smooth:
        og.PathSimplifier(si).smoothBSpline(path)
        smoothed = np.array([_read(path.getState(i), dim) for i in range(path.getStateCount())],
                            dtype=float)
    seconds = perf_counter() - t0
    del path
    return "exact", pts, smoothed, seconds
