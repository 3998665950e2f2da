"""The one module that speaks OMPL: state spaces, motion validation, planners, seeds.

Everything OMPL-specific lives here; the keyframe search
(:mod:`ratmotion.planning.planner.keyframes`) only sees numpy arrays of poses, and the validity of poses
and segments is decided by a checker of :mod:`ratmotion.planning.planner.validity` (any object with
``valid(poses) -> (T,) bool`` and ``segment_valid(a, b) -> bool``; the lazy spatial exploration
needs a :class:`~ratmotion.planning.planner.validity.SpatialChecker`: its ``explore_test``, and
``nearest``, ``radius``, ``delta``, ``displacement_bound`` and ``along`` for the retraction).

* SE(2) / SE(3) spaces with the scene's workspace bounds (OMPL's yaw lives in [-pi, pi]; every
  yaw is wrapped into [-pi, pi) by :func:`wrap_angle` before it reaches OMPL).
* Motion validation: OMPL's motion validator calls the checker's ``segment_valid`` (planar
  segments as OMPL interpolates SE(2): straight position, shortest yaw turn); the lazy spatial
  exploration leaves segments to OMPL's own discrete validator in C++ and gives it the
  checker's ``explore_test`` on the state's seven floats (before, a Python validator of each
  segment spent about 200 us of numpy per call around 15 us of fcl: on OMPL.app's spirelli
  it tested 1.1 million poses in 180 s, now 8.4 million).
* Planners by name (``PLANNERS``); PRM and PRMstar are refused (they call Python callbacks
  from a helper thread while ``solve()`` holds the GIL: a deadlock).
* Seeding: ``ou.RNG.setSeed`` before the planner is built (silenced when repeated in one
  process); iteration-count termination combined with the time limit.

OMPL's log level is set to warnings at import (its Debug/Info lines go to C-level stdout).
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass
from time import perf_counter
from typing import Any, Protocol

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ompl import base as ob
from ompl import geometric as og
from ompl import util as ou

from ratmotion.errors import InvalidInputError
from ratmotion.planning.planner.retraction import reduce_doubling, retract_path

__all__ = [
    "PLANNERS",
    "REFUSED_PLANNERS",
    "wrap_angle",
    "shortest_turn",
    "unwrap_from",
    "set_seed",
    "ompl_seed",
    "check_planner_name",
    "StateChecker",
    "LegResult",
    "plan_leg",
    "plan_baseline",
]

ou.setLogLevel(ou.LOG_WARN)


class StateChecker(Protocol):
    """What a query needs of a validity checker (the grown body's checkers of
    :mod:`ratmotion.planning.planner.validity`): a mask of valid poses, and whether the
    segment between two poses is valid."""

    def valid(self, poses: ArrayLike) -> NDArray: ...

    def segment_valid(self, a: NDArray, b: NDArray) -> bool: ...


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


def _read(state: ob.State, dim: int) -> tuple:
    """Values of a state (copied; callback states are borrowed)."""
    if dim == 2:
        return (state.getX(), state.getY(), state.getYaw())
    r = state.rotation()
    return (state.getX(), state.getY(), state.getZ(), r.x, r.y, r.z, r.w)


def _write(state: ob.State, pose: NDArray, dim: int) -> None:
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

    def __init__(self, si: ob.SpaceInformation, checker: StateChecker, dim: int,
                 counter: list) -> None:
        super().__init__(si)
        self.space = si.getStateSpace()
        self.checker = checker
        self.dim = dim
        self.counter = counter

    def checkMotion(self, s1: ob.State, s2: ob.State) -> bool:  # noqa: N802 (OMPL's name)
        a = np.array(_read(s1, self.dim))
        b = np.array(_read(s2, self.dim))
        self.counter[0] += 1
        return bool(self.checker.segment_valid(a, b))


#: Spacing divisor of the lazy exploration's second pass (:func:`_lazy_leg`: a gap between two
#: vertices whose segment failed ``segment_valid``, and whose poses could not be pushed off the
#: walls (:func:`ratmotion.planning.planner.retraction.retract_path`), is explored again at
#: 1/LAZY_FINE of OMPL's spacing, with the proxy, then with fcl's distances; a gap failing
#: again is planned with ``segment_valid`` itself).
LAZY_FINE = 4


def _setup(checker: StateChecker, bounds: NDArray, start: NDArray, goal: NDArray, planner: str,
           counter: list | None) -> tuple:
    """A SimpleSetup for one query: ``(ss, si, motion validator or None, dim)``.

    States are valid when ``checker.valid`` says so.  With a ``counter`` (a one-entry list that
    counts the checks), segments are decided by ``checker.segment_valid`` (the caller keeps the
    returned validator alive while it plans); without one, OMPL's default discrete validator
    checks them at its default resolution.
    """
    check_planner_name(planner)
    dim = 2 if len(start) == 3 else 3
    sp = _make_space(dim, bounds)
    ss = og.SimpleSetup(sp)

    def is_valid(state: ob.State) -> bool:
        if counter is not None:
            counter[0] += 1
        return bool(checker.valid(np.array(_read(state, dim)))[0])

    ss.setStateValidityChecker(is_valid)
    si = ss.getSpaceInformation()
    mv = None
    if counter is not None:
        mv = _SegmentValidator(si, checker, dim, counter)
        si.setMotionValidator(mv)
    s0, s1 = sp.allocState(), sp.allocState()
    _write(s0, start, dim)
    _write(s1, goal, dim)
    ss.setStartAndGoalStates(s0, s1)
    return ss, si, mv, dim


def _states(path: og.PathGeometric, dim: int) -> NDArray:
    """(k, d) values of the states of an owned ``og.PathGeometric``."""
    return np.array([_read(path.getState(i), dim) for i in range(path.getStateCount())], dtype=float)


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


def _set_planner(ss: Any, si: Any, planner: str, range_: float | None) -> None:
    """Give ``ss`` a new planner of class ``planner`` (its range ``range_`` where it has one)
    and set it up."""
    pl = getattr(og, planner)(si)
    if range_ is not None and hasattr(pl, "setRange"):
        pl.setRange(float(range_))
    ss.setPlanner(pl)
    ss.setup()


def _termination(iterations: int | None, deadline: float) -> Any:
    """OMPL's termination condition: ``deadline`` (on ``perf_counter``) passed, or
    ``iterations`` checks of it made."""
    if iterations is None:
        return ob.PlannerTerminationCondition(lambda: bool(perf_counter() > deadline))
    it = itertools.count()
    n = int(iterations)
    return ob.PlannerTerminationCondition(lambda: bool(next(it) >= n or perf_counter() > deadline))


def plan_leg(
    checker: StateChecker,
    bounds: NDArray,
    start: NDArray,
    goal: NDArray,
    *,
    planner: str = "RRTConnect",
    time_limit: float = 10.0,
    iterations: int | None = None,
    range_: float | None = None,
    simplify: bool = True,
    lazy: bool = False,
) -> LegResult:
    """Plan one leg from ``start`` to ``goal`` (planar (3,) or spatial (7,) poses).

    A fresh SimpleSetup per query (old paths after ``clear()`` segfault); the planner stops at
    its first solution (RRT, RRTConnect, FMT, KPIECEs), at ``iterations`` termination checks
    (combined with ``time_limit``) or at ``time_limit``.  Returns a :class:`LegResult`.

    With ``lazy`` (spatial only), the planner and the simplifier explore with OMPL's discrete
    motion validator at its default resolution (states checked by ``checker.explore_test``: the
    grown proxy of the body), and only the segments of the simplified path are then decided by
    ``checker.segment_valid``; each segment that fails it is retracted (its poses pushed off the
    walls, :mod:`ratmotion.planning.planner.retraction`) or else explored again as a gap of
    its own (finer, with the proxy, then with fcl's distances) and, failing that, planned with
    the segment validator (:func:`_lazy_leg`). The returned path satisfies ``segment_valid`` on
    every segment, as without ``lazy``; only the cost of the exploration changes.
    """
    if lazy:
        return _lazy_leg(checker, bounds, start, goal, planner=planner, time_limit=time_limit,
                         iterations=iterations, range_=range_, simplify=simplify)
    counter = [0]
    ss, si, validator, dim = _setup(checker, bounds, start, goal, planner, counter)
    _set_planner(ss, si, planner, range_)
    t0 = perf_counter()
    deadline = t0 + max(float(time_limit), 1e-3)
    ptc = _termination(iterations, deadline)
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
    pts = _states(og.PathGeometric(ss.getSolutionPath()), dim)
    del validator  # (alive until here: OMPL called it)
    return LegResult("exact", pts.reshape(-1, len(start)), t_plan, t_simp, counter[0])


def _lazy_leg(checker: StateChecker, bounds: NDArray, start: NDArray, goal: NDArray, *,
              planner: str, time_limit: float, iterations: int | None, range_: float | None,
              simplify: bool, fine: int = 1) -> LegResult:
    """:func:`plan_leg` with ``lazy``: discrete exploration (:func:`_explore`), first with the
    checker's grown proxy of the body, then (when an end of a gap has no clearance, which
    the ends of a leg planned from valid poses always have, or when a gap of a fine leg
    fails) with fcl's distances; every segment of the simplified path is then decided by
    ``checker.segment_valid``, and a failing segment ``(a, b)`` is replaced by the path of a
    leg from ``a`` to the first vertex from ``b`` on that has the real body's clearance
    (``checker.valid``: vertices the proxy passed but the clearance test refuses are
    bridged): first the gap's poses (its segments sampled at the margin's spacing) pushed up
    fcl's distance gradient to twice the margin and joined by segments that pass
    ``segment_valid`` (:func:`~ratmotion.planning.planner.retraction.retract_path`, then
    :func:`~ratmotion.planning.planner.retraction.reduce_doubling`); where that fails, the
    gap explored again at a finer spacing (``LAZY_FINE``: with the proxy, then with fcl's
    distances), and where that fails planned with the segment validator (within the time
    left).  On OMPL.app's spirelli the shortcut path hugs the spiral's walls (the scaled proxy
    does not hold a spiral): 16 of its 20 segments failed, and the retraction of the whole
    path took 7 s (1,445 poses pushed, 22 kept)."""
    t0 = perf_counter()
    deadline = t0 + max(float(time_limit), 1e-3)
    t_plan = t_simp = 0.0
    checks = 0
    status = "timeout"
    for proxy in (True, False):
        remaining = deadline - perf_counter()
        if remaining <= 0:
            break
        status, pts, tp, ts = _explore(checker, bounds, start, goal, planner=planner,
                                       deadline=deadline, iterations=iterations, range_=range_,
                                       simplify=simplify, proxy=proxy, fine=fine)
        t_plan += tp
        t_simp += ts
        if pts is None:
            remaining = deadline - perf_counter()
            if fine >= LAZY_FINE and not proxy and remaining > 0:  # a fine gap: the last resort
                sub = plan_leg(checker, bounds, start, goal, planner=planner,
                               time_limit=remaining, iterations=iterations, range_=range_,
                               simplify=False)
                return LegResult(sub.status, sub.path, t_plan + sub.plan_seconds, t_simp,
                                 checks + sub.checks)
            return LegResult(status, None, t_plan, t_simp, checks)
        t2 = perf_counter()
        out = [pts[:1]]
        status = "exact"
        i, last = 0, len(pts) - 1
        while i < last:
            a, b = pts[i], pts[i + 1]
            checks += 1
            if checker.segment_valid(a, b):
                out.append(b[None])
                i += 1
                continue
            remaining = deadline - perf_counter()
            if remaining <= 0:
                status = "timeout"
                break
            # the gap ends at the next vertex with clearance (a vertex the proxy passed but
            # the real body's clearance test refuses is bridged, not kept)
            j = i + 1
            while j < last and not checker.valid(pts[j][None])[0]:
                j += 1
            c = pts[j]
            if not checker.valid(np.stack([a, c])).all():  # an end without clearance
                status = "vertex"
                break
            # at most half the time left: the fall-backs below need the rest
            pushed = retract_path(checker, pts[i:j + 1], bounds=bounds,
                                  deadline=min(deadline, perf_counter() + 0.5 * remaining))
            if pushed is not None:  # the gap's poses pushed off the walls (retraction.py)
                out.append(reduce_doubling(checker, pushed, deadline=deadline)[1:])
                i = j
                continue
            remaining = deadline - perf_counter()
            if remaining <= 0:
                status = "timeout"
                break
            if fine < LAZY_FINE:  # the gap explored again, at a finer spacing
                sub = _lazy_leg(checker, bounds, a, c, planner=planner, time_limit=remaining,
                                iterations=iterations, range_=range_, simplify=False,
                                fine=LAZY_FINE)
            elif proxy:  # the fine gap explored again with the real body's clearance
                status = "retry"
                break
            else:
                sub = plan_leg(checker, bounds, a, c, planner=planner, time_limit=remaining,
                               iterations=iterations, range_=range_, simplify=False)
            checks += sub.checks
            if sub.path is None:
                status = sub.status
                break
            t1 = perf_counter()
            sub_path = _reduce_vertices(checker, sub.path, deadline) if simplify else sub.path
            t_simp += perf_counter() - t1
            out.append(sub_path[1:])
            i = j
        t_plan += perf_counter() - t2
        if status == "exact":
            return LegResult("exact", np.concatenate(out), t_plan, t_simp, checks)
        if status not in ("vertex", "retry"):
            break
    return LegResult("timeout" if status in ("vertex", "retry") else status, None, t_plan,
                     t_simp, checks)


def _reduce_vertices(checker: StateChecker, path: NDArray, deadline: float) -> NDArray:
    """Vertices of ``path`` (k, d) removed greedily: from each kept vertex, the farthest later
    vertex that ``checker.segment_valid`` connects to it directly comes next (a path whose
    segments are all valid stays so; its ends are kept)."""
    keep = [0]
    i, last = 0, len(path) - 1
    while i < last:
        j = last
        while j > i + 1 and (perf_counter() > deadline or not checker.segment_valid(path[i], path[j])):
            j -= 1
        keep.append(j)
        i = j
    return path[keep]


def _explore(checker: StateChecker, bounds: NDArray, start: NDArray, goal: NDArray, *,
             planner: str, deadline: float, iterations: int | None, range_: float | None,
             simplify: bool, proxy: bool, fine: int = 1
             ) -> tuple[str, NDArray | None, float, float]:
    """One discrete exploration of :func:`_lazy_leg` (spatial): states by
    ``checker.explore_test``, segments by OMPL's own discrete motion validator (in C++, at
    OMPL's default resolution, ``fine`` times finer when given), with the grown ``proxy`` or
    fcl's distances (at every state OMPL checks); returns ``(status, simplified path (k, 7) or
    None, plan seconds, simplify seconds)``, the path's ends exactly ``start`` and ``goal``."""
    t0 = perf_counter()
    check_planner_name(planner)
    if len(start) != 7:
        raise InvalidInputError(f"start: the lazy exploration is spatial (7 values), "
                                f"got {len(start)}")
    dim = 3
    ss = og.SimpleSetup(_make_space(dim, bounds))
    test = checker.explore_test(proxy)

    def is_valid(state: ob.State) -> bool:  # one call per state OMPL checks: no arrays
        r = state.rotation()
        return bool(test(state.getX(), state.getY(), state.getZ(), r.x, r.y, r.z, r.w))

    ss.setStateValidityChecker(is_valid)
    si = ss.getSpaceInformation()
    if fine > 1:
        si.setStateValidityCheckingResolution(si.getStateValidityCheckingResolution() / fine)
    s0, s1 = ss.getStateSpace().allocState(), ss.getStateSpace().allocState()
    _write(s0, start, dim)
    _write(s1, goal, dim)
    ss.setStartAndGoalStates(s0, s1)
    _set_planner(ss, si, planner, range_)
    ptc = _termination(iterations, deadline)
    status = ss.solve(ptc).asString().lower()
    t_plan = perf_counter() - t0
    if not ss.haveExactSolutionPath():
        kind = "approximate" if "approximate" in status else status
        if kind == "exact solution":
            kind = "approximate"
        return kind, None, t_plan, 0.0
    t_simp = 0.0
    if simplify:
        t1 = perf_counter()
        ss.simplifySolution(ob.PlannerTerminationCondition(lambda: bool(perf_counter() > deadline)))
        t_simp = perf_counter() - t1
    pts = _states(og.PathGeometric(ss.getSolutionPath()), dim).reshape(-1, len(start))
    pts[0], pts[-1] = start, goal
    return "exact", pts, t_plan, t_simp


def plan_baseline(checker: StateChecker, bounds: NDArray, start: NDArray, goal: NDArray, *,
                  planner: str = "RRTConnect", time_limit: float = 10.0, smooth: bool = False
                  ) -> tuple[str, NDArray | None, NDArray | None, float]:
    """OMPL alone, for comparisons: the validity checker only (``checker.valid`` on states),
    OMPL's default discrete motion validator at its default resolution, ``simplifySolution``,
    and with ``smooth`` also ``PathSimplifier.smoothBSpline`` on a copy.

    Returns ``(status, polyline (k, d) or None, smoothed (m, d) or None, seconds)`` (seconds of
    plan + simplify, plus smoothing when asked).
    """
    ss, si, _, dim = _setup(checker, bounds, start, goal, planner, None)
    ss.setPlanner(getattr(og, planner)(si))
    ss.setup()
    t0 = perf_counter()
    deadline = t0 + float(time_limit)
    ss.solve(ob.PlannerTerminationCondition(lambda: bool(perf_counter() > deadline)))
    if not ss.haveExactSolutionPath():
        return "failed", None, None, perf_counter() - t0
    ss.simplifySolution()
    path = og.PathGeometric(ss.getSolutionPath())
    pts = _states(path, dim)
    smoothed = None
    if smooth:
        og.PathSimplifier(si).smoothBSpline(path)
        smoothed = _states(path, dim)
    seconds = perf_counter() - t0
    del path
    return "exact", pts, smoothed, seconds
