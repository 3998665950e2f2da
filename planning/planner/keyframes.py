"""Keyframe search: certified C2 rational motions around obstacles (planar and spatial).

The search (:func:`plan_scene`, or :func:`plan_problem` on a :class:`PlanProblem` made
from a scene or from geometry):

0. **straight**: without via poses, the interpolant of the two keyframes start and goal (the
   straight segment in pose space; a straight line of the reference point when the body does
   not turn) is taken as it is when it is certified free with clearance ``delta / 2`` (what
   the planner's polyline guarantees) inside the workspace bounds; steps 1-8 are skipped;
1. **plan** every leg start -> via... -> goal with an OMPL planner for the body grown by the
   margin ``delta`` (:mod:`ratmotion.planning.planner.ompl_adapter`, with the segment checks of
   :mod:`ratmotion.planning.planner.validity`); the segment validator gives the
   polyline a clearance of at least ``delta / 2`` for the real body.  Spatially the planner
   explores lazily (``plan_leg(lazy=True)``): OMPL's discrete validator at its default
   resolution with lean fcl tests of a grown proxy of the body, and only the simplified
   path's segments are decided by the segment validator (a failing gap's poses are pushed
   off the walls, :mod:`ratmotion.planning.planner.retraction`; where that fails it is
   explored again at a finer spacing, with the proxy, then with fcl's distances, then planned
   with the segment validator itself), so the polyline has the same guarantee;
2. **simplify** each leg (OMPL's shortcutting with the same validator; spatially with the
   exploration's tests, before the segments are decided);
3. take the polyline's vertices as **keyframes**, with times by cumulative arc length
   ``|dx| + r_body |dphi|`` (``r_body`` the body's circumradius about its reference point;
   spatially ``r_body`` times the rotation angle) normalized to [0, 1]; segments turning by
   more than ``MAX_TURN`` are split by polyline poses;
4. **interpolate** (planar: :func:`ratmotion.motions.interpolate.interpolate_poses` with the
   ``[plan] scheme``; the default "best" takes "classical" (the C2 cubic image spline) or
   "auto" (the quartic scheme where it applies), whichever interpolates the initial keyframes
   with the smaller fairness measure: the classical scheme follows long polylines far more
   closely, e.g. 15 instead of 29 keyframes and a seventh of the peak acceleration on the
   maze; spatial: the C2 quaternion scheme :func:`ratmotion.motions.spatial.interpolate_spatial`);
5. **certify** with the real body (:func:`ratmotion.geometry.certify.certify_planar`,
   :func:`ratmotion.geometry.certify3d.certify_spatial`): the certificate's first hit locates
   a colliding keyframe interval, the rest of the motion after that interval is certified
   again, so that one round finds every colliding interval;
6. **repair**: insert the polyline's pose at the middle of every colliding interval (the
   polyline has clearance, so the interpolant converges to a free motion as the keyframes
   get denser), re-interpolate and re-certify, until free or the budget is spent
   (``max_iterations`` rounds, ``max_keyframes`` keyframes, ``time_limit``); intervals where
   the reference point leaves the workspace bounds are refined the same way;
7. **prune**: remove inner keyframes one at a time (never start, goal or via poses) while the
   motion stays certified free with the required clearance (below), inside the workspace,
   below ``MAX_TURN`` per interval and no less fair than the repaired motion (the fairness
   measure ``J`` of :func:`fairness`); fewer keyframes give a smoother motion;
8. **fair** (:meth:`_Search.fair`): lower ``J`` by moving keyframes and times, each step
   accepted only when ``J`` decreases and the certified check of the new motion is ``free``
   with the required clearance ``c = min(delta / 2, clearance bound of the repaired motion)``
   (so fairing never lowers the clearance below the repaired motion's, beyond the planner's
   guarantee ``delta / 2``).  Steps: re-timing for even body speed (knot intervals
   proportional to the body's arc length ``int |x'| + r_body |omega|`` over each interval of
   the current motion), and moving an inner keyframe toward the pose its neighbours predict
   (linear in time between them: ``FAIR_MOVES``, 0.2 of the way), the ``FAIR_KEYFRAMES`` (4)
   keyframes nearest the peak of ``J`` in each pass, nearest first (on the 42 generated scenes of
   ``benchmarks/gen_scenes.py`` the steps of 0.5 and the keyframes ranked 5th and 6th were
   accepted in 4 % and 3 % of their trials and cost 45 % of the trials).  A step is taken when it lowers ``J`` by at least ``FAIR_GAIN``; a keyframe
   whose moves failed is not tried again until a step moves a keyframe within two of it (or
   re-times the motion), one already where its neighbours predict is not tried, and the
   re-timing is not tried again until a keyframe moves.  The number of trial motions is
   bounded (``FAIR_TRIALS``), so the result is deterministic.  The faired motion is certified
   again (with the clearance bound) at the end, unless pruning and fairing left the repaired
   motion as it was, and has ``J`` at most the repaired motion's;
9. **time-scale** (:func:`ratmotion.planning.planner.timing.time_scale`): with limits on speed,
   acceleration, angular speed or angular acceleration, the motion's range becomes the
   shortest uniform scaling ``[0, duration]`` that respects them (certified bounds from the
   Bezier control structure); keyframe times follow.  With ``[plan] timing = "optimal"``
   the report also holds the fastest re-timing of the same path under the same limits
   (:func:`ratmotion.planning.planner.timing.optimal_retiming`) as samples; the motion, its
   geometry and its certificate stay those of the uniform scaling.

Yaws are wrapped into [-pi, pi) for OMPL and unwrapped by the shortest step afterwards, from
the given start yaw, so the motion starts exactly at the start pose.  The search is
deterministic for a given scene and seed (OMPL's generator is seeded before the first planner
is built; planners stop at their first solution or at an iteration count), unless the time
limit cuts a stage short (spatially, pruning and fairing also stop on a clock,
:data:`POLISH_TIME`).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from dataclasses import dataclass, field
from time import perf_counter
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ratmotion.errors import InterpolationError, InvalidInputError, RatmotionError
from ratmotion.planning.spaces import SPACES, CheckOptions, space_of

if TYPE_CHECKING:
    from collections.abc import Iterable

    from ratmotion.geometry.certify import Certificate
    from ratmotion.geometry.figures import ObstacleSet, PlanarShape
    from ratmotion.geometry.solids import Solid
    from ratmotion.motions.planar import PlanarMotion
    from ratmotion.motions.spatial import SpatialMotion
    from ratmotion.planning.planner.validity import PlanarChecker, SpatialChecker
    from ratmotion.planning.scene.convert import PlanarInput, SpatialInput
    from ratmotion.planning.scene.types import PlanSection, Scene

    #: A motion of the search (planar, or spatial from the C2 quaternion scheme).
    Motion = PlanarMotion | SpatialMotion
    #: A converted body, and converted obstacles (planar or spatial).
    Body = PlanarShape | Solid
    Obstacles = ObstacleSet | list[Solid]
from ratmotion.motions.quaternion import align_signs, rotation_angle

__all__ = [
    "VERDICTS",
    "RESULT_FORMAT",
    "DEFAULT_MARGIN_FRACTION",
    "MAX_TURN",
    "PlanProblem",
    "PlanResult",
    "keyframe_times",
    "turn_angles",
    "split_turns",
    "polyline_at",
    "fairness",
    "FAIR_TRIALS",
    "FAIR_GAIN",
    "FAIR_MOVES",
    "FAIR_KEYFRAMES",
    "POLISH_TIME",
    "Progress",
    "plan_problem",
    "plan_scene",
]

#: What a search tells as each stage ends: ``progress(stage, line)`` (:func:`plan_problem`).
Progress = Callable[[str, str], None]

#: ``format`` of ``result.json`` (:meth:`PlanResult.as_dict`).
RESULT_FORMAT = "ratmotion-plan-result/1"
#: Verdicts of a search: a certified motion, no path from the planner, budget spent.
VERDICTS = ("free", "no_path", "budget")
#: Default margin as a fraction of the body's (circumscribing) diameter.
DEFAULT_MARGIN_FRACTION = 0.01
#: Largest rotation between consecutive keyframes (radians).  A rational motion turning by a
#: large angle between two poses swings about the pole of that displacement, far from the
#: polyline; the initial keyframes are split and pruning keeps every interval below this.
MAX_TURN = np.pi / 2
#: Reference-point samples per keyframe interval for the workspace-bounds test.
BOUNDS_SAMPLES = 32

#: Witness tolerance of the yes/no checks of pruning and fairing (a fraction of the range).
ACCEPT_TOLERANCE = 0.5
#: Samples per keyframe interval for the fairness measure and the re-timing.
FAIR_SAMPLES = 24
#: Bound on the trial motions of the fairing stage: ``FAIR_TRIALS[0] + FAIR_TRIALS[1] * k`` for
#: ``k`` keyframes (each trial is one interpolation; only improving trials are certified).
FAIR_TRIALS = (6, 2)
#: Smallest relative decrease of ``J`` for which the fairing stage takes a step (smaller gains
#: cost a trial round each and change the motion by less than the sampling of ``J`` resolves).
FAIR_GAIN = 0.005
#: Fractions of the way toward its neighbours' prediction that a keyframe is moved by, tried
#: in turn, and how many keyframes (nearest the peak of ``J`` first) a pass tries: the
#: generated scenes' plan time over OMPL's fell from 1.34 to 1.07 (median) when 0.5 and the
#: 5th and 6th keyframes were dropped, the peak-acceleration ratio rose from 0.45 to 0.55.
FAIR_MOVES = (0.2,)
FAIR_KEYFRAMES = 4
#: Spatial searches: pruning and fairing together stop after ``max(POLISH_TIME[0] s,
#: POLISH_TIME[1] x the search's time so far)``, and ``POLISH_TIME[2]`` of the time limit before
#: it, pruning at half that time (:func:`_polish_deadline`): on OMPL.app's cubicles they took
#: 1.3-5.5 s after a plan of 1-4 s.  Planar searches polish until the time limit (their trial
#: bound ends them first).  Either way no trial starts unless it and the final check, each as
#: slow as the slowest certified check so far, end before the stage's deadline
#: (:meth:`_Search.time_for_trial`): on spirelli one check took 7-15 s, and pruning ran 23 s
#: past a limit of 180 s before.
POLISH_TIME = (0.25, 0.25, 0.05)
#: Weight of the root-mean-square term of the fairness measure (:func:`fairness`).
FAIR_RMS_WEIGHT = 0.2

_STAGES = ("plan", "simplify", "interpolate", "certify", "prune", "fair", "time_scale")


def fairness(motion: Motion, times: NDArray, radius: float, samples: int = FAIR_SAMPLES) -> float:
    """Fairness measure ``J`` of a motion (smaller is fairer), sampled at ``samples`` values
    per keyframe interval of ``times``:

        a(t) = |x''(t)| + r |omega'(t)|,    J = T^2 (max a + w_rms rms a) / L

    with ``x`` the reference point, ``omega'`` the angular acceleration (bounded by
    ``|R''|_F / sqrt(2)`` of the rotation block), ``r`` the body's circumradius, ``T`` the time
    range, ``L`` the reference path length (plus ``r`` times the total turning, so that a
    motion turning in place has a finite measure) and ``w_rms = FAIR_RMS_WEIGHT``.  ``J`` is
    dimensionless and invariant under uniform time scaling; its first term is the largest body
    point acceleration, the benchmark's peak acceleration when the body does not turn.
    """
    t, a, v = _sampled(motion, times, radius, samples)
    return _fairness_of(t, a, v)


def _sampled(motion: Motion, times: NDArray, radius: float, samples: int = FAIR_SAMPLES) -> tuple:
    """``(t, a, v)``: the parameters of :func:`fairness` (the first time, ``samples`` per keyframe
    interval at the midpoint rule's positions, the last time, in order) and the body point
    acceleration and speed bounds ``a = |x''| + r |omega'|``, ``v = |x'| + r |omega|`` there."""
    from ratmotion.planning.planner.timing import derivatives

    times = np.asarray(times, float)
    u = (np.arange(samples) + 0.5) / samples
    t = np.concatenate([times[:1], (times[:-1, None] + np.diff(times)[:, None] * u[None]).ravel(),
                        times[-1:]])
    D1, D2 = derivatives(motion, t)
    a = (np.linalg.norm(D2[:, 1:, 0], axis=1)
         + radius * np.linalg.norm(D2[:, 1:, 1:], axis=(1, 2)) / np.sqrt(2.0))
    v = np.linalg.norm(D1[:, 1:, 0], axis=1) + radius * np.linalg.norm(D1[:, 1:, 1:], axis=(1, 2)) / np.sqrt(2.0)
    return t, a, v


def _fairness_of(t: NDArray, a: NDArray, v: NDArray) -> float:
    """``J`` from the samples of :func:`_sampled` (trapezoid rule for ``L`` and the rms)."""
    dt = np.diff(t)
    L = float(np.sum(0.5 * (v[1:] + v[:-1]) * dt))
    T = float(t[-1] - t[0])
    if not L > 0:
        return 0.0
    rms = float(np.sqrt(np.sum(0.5 * (a[1:] ** 2 + a[:-1] ** 2) * dt) / T))
    return T**2 * (float(a.max()) + FAIR_RMS_WEIGHT * rms) / L


# ---------------------------------------------------------------------------------------------
# polyline helpers (pure numpy)


def keyframe_times(poses: NDArray, radius: float) -> NDArray:
    """Times on [0, 1] by cumulative arc length ``|dx| + radius |dphi|`` of a polyline.

    ``poses`` (k, 3) planar with unwrapped yaws, or (k, 7) spatial (rotation angle between
    consecutive unit quaternions).  Steps of zero length get a tiny positive share so that the
    times stay strictly increasing.
    """
    P = np.asarray(poses, dtype=float)
    if P.shape[1] == 3:
        step = np.hypot(*np.diff(P[:, :2], axis=0).T) + radius * np.abs(np.diff(P[:, 2]))
    else:
        step = (np.linalg.norm(np.diff(P[:, :3], axis=0), axis=1)
                + radius * rotation_angle(P[:-1, 3:], P[1:, 3:]))
    total = float(step.sum())
    step = step + 1e-9 * max(total, 1e-300) + (total == 0)
    s = np.concatenate([[0.0], np.cumsum(step)])
    t = s / s[-1]
    t[-1] = 1.0
    return t


def turn_angles(poses: NDArray) -> NDArray:
    """Rotation between consecutive poses: ``|dphi|`` (planar, unwrapped yaws) or the angle
    of the relative rotation (spatial unit quaternions)."""
    P = np.asarray(poses, dtype=float)
    if P.shape[1] == 3:
        return np.abs(np.diff(P[:, 2]))
    return rotation_angle(P[:-1, 3:], P[1:, 3:])


def split_turns(times: NDArray, poses: NDArray, max_turn: float = MAX_TURN) -> tuple[NDArray, NDArray]:
    """Keyframes ``(times, poses)`` of a polyline with every segment that turns by more than
    ``max_turn`` split evenly by polyline poses."""
    T = np.asarray(times, dtype=float)
    P = np.asarray(poses, dtype=float)
    k = np.ceil(turn_angles(P) / max_turn).astype(int)
    new = [T[i] + (T[i + 1] - T[i]) * np.arange(1, k[i]) / k[i] for i in np.flatnonzero(k > 1)]
    if not new:
        return T.copy(), P.copy()
    nt = np.concatenate(new)
    allt = np.concatenate([T, nt])
    allp = np.concatenate([P, polyline_at(T, P, nt)])
    order = np.argsort(allt, kind="stable")
    return allt[order], allp[order]


def polyline_at(times: NDArray, poses: NDArray, t: NDArray) -> NDArray:
    """Poses of the polyline (vertices ``poses`` at ``times``) at parameters ``t``.

    Planar: linear in (x, y, phi) with unwrapped yaws (OMPL's SE(2) interpolation).  Spatial:
    linear positions, slerp of sign-aligned quaternions.  Vertices are returned exactly.
    """
    T = np.asarray(times, dtype=float)
    P = np.asarray(poses, dtype=float)
    t = np.atleast_1d(np.asarray(t, dtype=float))
    i = np.clip(np.searchsorted(T, t, side="right") - 1, 0, len(T) - 2)
    s = ((t - T[i]) / (T[i + 1] - T[i]))[:, None]
    a, b = P[i], P[i + 1]
    if P.shape[1] == 3:
        out = a + s * (b - a)
    else:
        qa, qb = a[:, 3:], b[:, 3:].copy()
        neg = np.sum(qa * qb, axis=1) < 0
        qb[neg] *= -1
        half = 0.5 * rotation_angle(qa, qb)[:, None]
        small = half < 1e-9
        sh = np.where(small, 1.0, np.sin(half))
        wa = np.where(small, 1 - s, np.sin((1 - s) * half) / sh)
        wb = np.where(small, s, np.sin(s * half) / sh)
        q = wa * qa + wb * qb
        q /= np.linalg.norm(q, axis=1, keepdims=True)
        out = np.column_stack([a[:, :3] + s * (b[:, :3] - a[:, :3]), q])
    exact = np.isin(t, T)
    if exact.any():
        out[exact] = P[np.searchsorted(T, t[exact])]
    return out


def _blend(a: NDArray, b: NDArray, s: float, planar: bool) -> NDArray:
    """The pose ``s`` of the way from ``a`` to ``b``: linear in (x, y, phi) planar; linear
    position and normalized linear blend of sign-aligned quaternions spatial (the sign of
    ``a``'s quaternion kept)."""
    if planar:
        return a + s * (b - a)
    qb = b[3:] if np.dot(a[3:], b[3:]) >= 0 else -b[3:]
    q = (1 - s) * a[3:] + s * qb
    return np.concatenate([a[:3] + s * (b[:3] - a[:3]), q / np.linalg.norm(q)])


def _readonly(a: ArrayLike) -> NDArray:
    """A read-only float copy of ``a``."""
    out = np.array(a, dtype=float)
    out.setflags(write=False)
    return out


# ---------------------------------------------------------------------------------------------
# the problem


@dataclass(frozen=True, eq=False)
class PlanProblem:
    """A prepared planning problem: body, obstacles, bounds, poses and options.

    Build with :meth:`from_scene` (a scene file's ``[plan]``) or :meth:`from_geometry` (shapely
    or trimesh bodies and obstacles); ``space`` is "planar" or "spatial"; ``poses`` (k, d) the
    sequence start, via..., goal with their scene names ``names``; ``delta`` the margin in use
    and ``clearances`` the real body's clearance at each pose; ``limits`` maps
    :data:`ratmotion.planning.planner.timing.LIMIT_KEYS` to a limit or None.
    """

    space: str
    scene_path: str
    name: str
    body: Body
    obstacles: Obstacles
    bounds: NDArray
    poses: NDArray
    names: tuple[str, ...]
    planner: str
    time_limit: float
    seed: int
    planner_iterations: int | None
    range: float | None
    simplify: bool
    delta: float
    margin_requested: float
    clearances: NDArray
    radius: float
    max_keyframes: int
    max_iterations: int
    checker: PlanarChecker | SpatialChecker = field(repr=False)
    limits: dict = field(default_factory=dict)
    scheme: str = "best"
    timing: str = "uniform"

    @classmethod
    def from_scene(cls, scene: Scene, *, planner: str | None = None, time_limit: float | None = None,
                   seed: int | None = None, limits: dict | None = None) -> "PlanProblem":
        """Prepare the scene's ``[plan]`` (command-line overrides for planner, time limit,
        seed and, in ``limits``, the keys of :data:`ratmotion.planning.planner.timing.LIMIT_KEYS`).

        Raises
        ------
        SceneError
            A missing ``[body]``, ``[plan]`` or ``[workspace] bounds``.
        InvalidInputError
            An unknown or refused planner, a bad override, a start, goal or via pose whose real
            body touches an obstacle (the message names the pose and the obstacle).
        """
        from ratmotion.planning.scene.convert import scene_geometry

        scene.require("body", "plan")
        body, obstacles = scene_geometry(scene)
        return cls._prepare(scene.space, str(scene.path), scene.name, body, obstacles,
                            np.asarray(scene.bounds, float), scene.plan,
                            _Overrides(planner, time_limit, seed, limits))

    @classmethod
    def from_geometry(cls, body: PlanarInput | SpatialInput,
                      obstacles: Iterable[PlanarInput | SpatialInput] | PlanarInput | SpatialInput,
                      start: ArrayLike, goal: ArrayLike, *, bounds: ArrayLike, via: ArrayLike = (),
                      name: str = "plan", **options: Any) -> "PlanProblem":
        """Prepare a planning problem from geometry, without a scene file.

        Parameters
        ----------
        body : shapely Polygon or MultiPolygon, trimesh.Trimesh, PlanarShape or Solid
            The moving body in its own frame (the reference point is its origin); planar or
            spatial by the length of ``start``.
        obstacles : iterable of (or one) shapely polygon, PlanarShape, trimesh.Trimesh or Solid
            In the world frame (obstacle meshes must be watertight).
        start, goal : (3,) planar ``(x, y, phi)`` or (7,) spatial ``(x, y, z, qx, qy, qz, qw)``
        bounds : (2, 2) or (2, 3)
            The workspace ``[[min...], [max...]]`` of the reference point.
        via : (k, 3) or (k, 7), optional
            Poses to pass through in order.
        name : str
            The problem's name (pictures, messages).
        **options
            The other ``[plan]`` keys of a scene file (``planner``, ``time_limit``, ``seed``,
            ``planner_iterations``, ``range``, ``simplify``, ``margin``, ``max_keyframes``,
            ``max_iterations``, ``scheme``, ``max_speed``, ``max_acceleration``,
            ``max_angular_speed``, ``max_angular_acceleration``, ``timing``;
            ``scenes/README.md``), with the
            same defaults.

        Raises
        ------
        InvalidInputError
            A body or obstacle that does not convert (named ``body`` / ``obstacles[i]``); a bad
            pose, bound or option, one line per problem, named as the ``[plan]`` key of a scene
            file (``plan.start``, ``plan.time_limit``, ...); a start, goal or via pose where the
            body touches an obstacle.
        """
        from ratmotion.planning.scene.loader import SceneError, parse_scene

        by_size = {s.pose_size: s for s in SPACES}
        dim = np.size(start)
        if dim not in by_size:
            raise InvalidInputError(f"start: expected a planar (x, y, phi) or spatial "
                                    f"(x, y, z, qx, qy, qz, qw) pose, got {dim} values")
        space = by_size[dim]
        label = "PlanProblem.from_geometry"
        body, obstacles = space.convert(body, obstacles)
        plan = {"start": _plain(start), "goal": _plain(goal)} | {k: _plain(v) for k, v in options.items()}
        if np.size(via):
            plan["via"] = _plain(via)
        doc = {"format": "ratmotion-scene/1", "space": space.name,
               "workspace": {"bounds": _plain(bounds)}, "plan": plan}
        try:
            scene = parse_scene(doc, label)
        except SceneError as error:
            raise InvalidInputError(*error.problems) from None
        return cls._prepare(space.name, label, name, body, obstacles,
                            np.asarray(scene.bounds, float), scene.plan, _Overrides())

    @classmethod
    def _prepare(cls, space: str, label: str, name: str, body: Body, obstacles: Obstacles,
                 bounds: NDArray, p: PlanSection, over: "_Overrides") -> "PlanProblem":
        """The problem of a validated ``[plan]`` section ``p`` for converted geometry (margin,
        clearances of the given poses, the checker of the grown body)."""
        from ratmotion.planning.planner import ompl_adapter as oa

        sp = space_of(space)
        planner = p.planner if over.planner is None else over.planner
        oa.check_planner_name(planner, "planner" if over.planner is not None
                              else f"{label}: plan.planner")
        tl, sd, lims = over.apply(p)
        poses = np.vstack([p.start[None], p.via, p.goal[None]]).astype(float)
        names = ("plan.start",) + tuple(f"plan.via[{i}]" for i in range(len(p.via))) + ("plan.goal",)
        clear, hit, diam, radius = sp.pose_clearances(body, obstacles, poses)
        problems = [f"{label}: {names[i]}: the body at pose ({', '.join(f'{v:g}' for v in poses[i])}) "
                    f"collides with obstacles[{int(hit[i])}]" for i in np.flatnonzero(hit >= 0)]
        if problems:
            raise InvalidInputError(*problems)
        margin = DEFAULT_MARGIN_FRACTION * diam if p.margin is None else float(p.margin)
        cmin = float(np.min(clear)) if len(clear) else np.inf
        delta = min(margin, 0.5 * cmin) if np.isfinite(cmin) else margin
        checker = sp.checker_class(body, obstacles, delta, step=_step(delta, diam))
        return cls(space, label, name, body, obstacles, bounds, poses, names, planner, tl, sd,
                   p.planner_iterations, p.range, p.simplify, float(delta), float(margin), clear,
                   float(radius), p.max_keyframes, p.max_iterations, checker, lims, p.scheme,
                   p.timing)


def _plain(value: Any) -> Any:
    """``value`` with numpy arrays and scalars as lists and Python numbers (a scene document)."""
    if isinstance(value, np.ndarray | np.generic):
        return value.tolist()
    if isinstance(value, list | tuple):
        return [_plain(v) for v in value]
    return value


@dataclass(frozen=True)
class _Overrides:
    """Overrides of a ``[plan]`` section, the arguments of :func:`plan_scene` (None: the
    section's value); a bad one is refused naming the argument (``time_limit``, ``seed``, a
    key of ``limits``), which the command line writes as its option."""

    planner: str | None = None
    time_limit: float | None = None
    seed: int | None = None
    limits: dict | None = None

    def apply(self, p: PlanSection) -> tuple[float, int, dict]:
        """``(time limit, seed, limits)`` of section ``p`` with the overrides (validated)."""
        from ratmotion.planning.planner.timing import LIMIT_KEYS

        tl = p.time_limit if self.time_limit is None else float(self.time_limit)
        if not (np.isfinite(tl) and tl > 0):
            raise InvalidInputError(f"time_limit: must be finite and > 0, got {self.time_limit!r}")
        sd = p.seed if self.seed is None else int(self.seed)
        if not (0 <= sd <= 2**32 - 1):
            raise InvalidInputError(f"seed: must be in [0, 2**32 - 1], got {self.seed!r}")
        lims = {k: getattr(p, k, None) for k in LIMIT_KEYS}
        for k, v in (self.limits or {}).items():
            if k not in LIMIT_KEYS:
                raise InvalidInputError(f"limits: unknown key {k!r}")
            if v is not None:
                if not (np.isfinite(v) and v > 0):
                    raise InvalidInputError(f"{k}: must be finite and > 0, got {v!r}")
                lims[k] = float(v)
        return tl, sd, lims


def _step(delta: float, diam: float) -> float:
    """Segment check spacing: the margin, or 0.1 % of the body's diameter without one."""
    return delta if delta > 0 else 1e-3 * diam


# ---------------------------------------------------------------------------------------------
# the result


@dataclass(frozen=True, eq=False)
class PlanResult:
    """The outcome of a keyframe search (see the module docstring for the stages).

    Attributes
    ----------
    verdict : {"free", "no_path", "budget"}
    message : str
        One line saying what happened.
    motion : PlanarMotion, SpatialMotion or None
        The certified free motion (None unless ``verdict == "free"``).
    best_motion : motion or None
        The last motion tried (the certified one on success; None without a path).
    collisions : tuple of (t_hit, obstacle)
        Colliding intervals found in the last round (``obstacle`` None where undecided).
    keyframes : (k, 1 + d) array
        Rows ``[t, pose...]`` of the final keyframes.
    polyline : (m, 1 + d) array
        Rows ``[t, pose...]`` of the planner's simplified polyline (unwrapped yaws).
    min_distance : float or None
        Certified lower bound on the clearance of ``motion``.
    planner, seed, margin, iterations, seconds, stage_seconds
        Planner name, seed, margin delta used, repair rounds, total seconds of the search and
        seconds per stage (plan, simplify, interpolate, certify, prune).
    scheme : str or None
        Interpolation scheme of the final motion.
    report : dict
        ``quality`` of ``motion`` (keyframes, control positions, path length, dimensionless peak
        acceleration, speed ratio, clearance bound; :func:`_quality`), ``fairness`` (``J``
        before and after the fairing stage, trials, accepted steps, required clearance), and
        the time scaling (``duration``, ``limits``, certified ``peaks``, ``binding`` limit)
        and ``timing``: the ``mode`` ("uniform" or "optimal"), ``uniform_duration``, and for
        "optimal" the ``optimal_duration`` and the ``retiming`` of the (uniformly scaled)
        motion's parameter as samples (:class:`ratmotion.planning.planner.timing.Retiming`).
    """

    verdict: str
    message: str
    motion: Motion | None
    best_motion: Motion | None
    collisions: tuple
    keyframes: NDArray
    polyline: NDArray
    min_distance: float | None
    planner: str
    seed: int
    margin: float
    iterations: int
    seconds: float
    stage_seconds: dict
    scheme: str | None
    report: dict = field(default_factory=dict)

    def __post_init__(self) -> None:
        object.__setattr__(self, "keyframes", _readonly(self.keyframes))
        object.__setattr__(self, "polyline", _readonly(self.polyline))

    @property
    def exit_code(self) -> int:
        """0 for a certified motion, 1 otherwise."""
        return 0 if self.verdict == "free" else 1

    def as_dict(self, scene: str, name: str) -> dict:
        """The ``result.json`` document."""
        from ratmotion.motions.motion_json import motion_to_json

        md = self.min_distance
        return {
            "format": RESULT_FORMAT,
            "scene": scene,
            "name": name,
            "verdict": self.verdict,
            "message": self.message,
            "motion": motion_to_json(self.motion) if self.motion is not None else None,
            "best_motion": motion_to_json(self.best_motion) if self.best_motion is not None else None,
            "collisions": [{"t_hit": t, "obstacle": o} for t, o in self.collisions],
            "keyframes": self.keyframes.tolist(),
            "polyline": self.polyline.tolist(),
            "scheme": self.scheme,
            "min_distance": float(md) if md is not None and np.isfinite(md) else None,
            "planner": self.planner,
            "seed": self.seed,
            "margin": self.margin,
            "seconds": self.seconds,
            "stage_seconds": dict(self.stage_seconds),
            "iterations": self.iterations,
            "duration": self.report.get("duration"),
            "limits": self.report.get("limits"),
            "peaks": self.report.get("peaks"),
            "binding_limit": self.report.get("binding"),
            "quality": self.report.get("quality"),
            "fairness": self.report.get("fairness"),
            "timing": self.report.get("timing"),
        }


# ---------------------------------------------------------------------------------------------
# the search


class _Search:
    """Interpolation and certification of keyframe sets for one problem (timed by stage)."""

    def __init__(self, prob: PlanProblem, stages: dict,
                 progress: Progress | None = None) -> None:
        self.prob = prob
        self.stages = stages
        self.say = progress or (lambda stage, line: None)
        self._known: tuple | None = None  # (times, poses, interpolation) of choose_scheme
        self.longest_certify = 0.0  # seconds of the slowest certified check so far
        self.space = space_of(prob)
        # prepared once per problem: every certified check of the search reuses them
        self._body, self._obstacles = self.space.prepare(prob.body, prob.obstacles)

    def choose_scheme(self, times: NDArray, poses: NDArray) -> None:
        """For ``scheme = "best"`` (planar): the scheme ("classical" or "auto") whose
        interpolant of the initial keyframes has the smaller fairness measure, kept for the
        whole search."""
        self.scheme = "classical" if self.prob.scheme == "best" else self.prob.scheme
        if len(self.space.best_schemes) < 2 or self.prob.scheme != "best":
            return
        best = None
        for name in self.space.best_schemes:
            self.scheme = name
            try:
                got = self.interpolate(times, poses)
            except InterpolationError:
                continue
            J = self.fairness(got[0], times)
            if best is None or J < best[0]:
                best = (J, name, got)
        self.scheme = "classical" if best is None else best[1]
        if best is not None:  # the first repair round interpolates these keyframes again
            self._known = (np.array(times), np.array(poses), best[2])

    def interpolate(self, times: NDArray, poses: NDArray, stage: str = "interpolate"):
        """``(motion, scheme used)`` interpolating the keyframes with the chosen scheme."""
        known = self._known
        if known is not None and np.array_equal(known[0], times) and np.array_equal(known[1], poses):
            return known[2]
        t0 = perf_counter()
        try:
            return self.space.interpolate(poses, times, getattr(self, "scheme", "classical"))
        finally:
            self.stages[stage] += perf_counter() - t0

    def certify(self, motion: Motion, stage: str = "certify",
                **options: float | bool | tuple[float, float] | None) -> Certificate:
        """The certified check of ``motion`` with the :class:`~ratmotion.planning.spaces.CheckOptions`
        fields ``options`` (timed as ``stage``)."""
        t0 = perf_counter()
        try:
            return self.space.certify(motion, self._body, self._obstacles, CheckOptions(**options))
        finally:
            dt = perf_counter() - t0
            self.stages[stage] += dt
            self.longest_certify = max(self.longest_certify, dt)

    def time_for_trial(self, deadline: float) -> bool:
        """Whether a polishing trial (one certified check) and the final certified check of
        the polished motion, each as slow as the slowest check so far, end before
        ``deadline``: pruning and fairing stop when not, so that the search keeps its
        time limit (on OMPL.app's spirelli one check took 7-15 s)."""
        return perf_counter() + 2.0 * self.longest_certify < deadline

    def outside(self, motion: Motion, times: NDArray) -> NDArray:
        """Keyframe intervals where the reference point leaves the workspace bounds (tested at
        ``BOUNDS_SAMPLES`` parameter values per interval; a quality test, not a certificate)."""
        u = np.linspace(0.0, 1.0, BOUNDS_SAMPLES + 1)[1:-1]
        t = (times[:-1, None] + np.diff(times)[:, None] * u[None]).ravel()
        x = motion.matrices(t)[:, 1:, 0]
        b = self.prob.bounds
        out = np.any((x < b[0]) | (x > b[1]), axis=1).reshape(len(times) - 1, -1).any(axis=1)
        return np.flatnonzero(out)

    def fairness(self, motion: Motion, times: NDArray) -> float:
        return fairness(motion, times, self.prob.radius)

    def measure(self, motion: Motion, times: NDArray) -> tuple[float, float, NDArray]:
        """``(J, peak, lengths)`` of a motion from one set of samples: the fairness measure,
        the sample time of the largest body point acceleration (midpoint positions), and the
        (k-1,) arc length ``int |x'| + r_body |omega|`` of each keyframe interval (midpoint
        rule, ``FAIR_SAMPLES`` per interval)."""
        t, a, v = _sampled(motion, times, self.prob.radius)
        h = np.diff(times)
        peak = float(t[1:-1][int(np.argmax(a[1:-1]))])
        return _fairness_of(t, a, v), peak, v[1:-1].reshape(len(h), -1).mean(axis=1) * h

    def acceptable(self, motion: Motion, times: NDArray, clearance: float, stage: str) -> bool:
        """Certified free with ``clearance`` and inside the workspace bounds (sampled).

        Only the verdict counts, so the check stops at its first witness of a contact
        (``ACCEPT_TOLERANCE``: a ``free`` verdict never depends on the tolerance, which only
        says how closely a contact is located)."""
        if len(self.outside(motion, times)):
            return False
        return self.certify(motion, stage, clearance=clearance, bound_clearance=False,
                            tolerance=ACCEPT_TOLERANCE).verdict == "free"

    def fair(self, K: NDArray, P: NDArray, motion: Motion, scheme: str | None, fixed: NDArray,
             clearance: float, deadline: float) -> tuple:
        """The fairing stage (module docstring, step 8) on keyframes ``K, P`` (``motion`` their
        interpolant) whose entries ``fixed`` (bool mask) are start, via and goal poses (never
        moved): returns ``(K, P,
        motion, scheme, J, trials, accepted)``; every accepted motion is certified free with
        ``clearance``."""
        J, peak, lens = self.measure(motion, K)
        budget = FAIR_TRIALS[0] + FAIR_TRIALS[1] * len(K)
        trials = accepted = 0
        planar = self.space.planar
        stale: set[int] = set()  # keyframes whose moves failed, nothing near them moved since
        retime_stale = False  # the re-timing failed and nothing moved since

        def attempt(K2: NDArray, P2: NDArray) -> bool:
            """One trial: take ``(K2, P2)`` when its motion is fairer by ``FAIR_GAIN`` and
            acceptable."""
            nonlocal trials, accepted, K, P, motion, scheme, J, peak, lens
            trials += 1
            if np.any(np.diff(K2) <= 0) or np.any(turn_angles(P2) > MAX_TURN):
                return False
            try:
                m2, s2 = self.interpolate(K2, P2, stage="fair")
            except InterpolationError:
                return False
            got = self.measure(m2, K2)
            if not got[0] < J * (1 - FAIR_GAIN) or not self.acceptable(m2, K2, clearance, "fair"):
                return False
            K, P, motion, scheme = K2, P2, m2, s2
            J, peak, lens = got
            accepted += 1
            self.say("fair", f"step {accepted} accepted (trial {trials}): fairness J {J:.4g}")
            return True

        improved = True
        while improved and trials < budget and self.time_for_trial(deadline):
            improved = False
            if not retime_stale:  # (a) re-time for even body speed
                c = np.concatenate([[0.0], np.cumsum(np.maximum(lens, 1e-12 * lens.sum()))])
                K2 = K[0] + (K[-1] - K[0]) * c / c[-1]
                K2[-1] = K[-1]
                improved = not np.allclose(K2, K, rtol=0, atol=1e-6) and attempt(K2, P)
                retime_stale = not improved
                if improved:  # every keyframe's target moved with the times
                    stale.clear()
            # (b) keyframes toward their neighbours' prediction, nearest the peak first
            inner = [i for i in range(1, len(K) - 1) if not fixed[i] and i not in stale]
            inner.sort(key=lambda i: abs(float(K[i]) - peak))
            for i in inner[:FAIR_KEYFRAMES]:
                if trials >= budget or not self.time_for_trial(deadline):
                    break
                s_ = (K[i] - K[i - 1]) / (K[i + 1] - K[i - 1])
                target = _blend(P[i - 1], P[i + 1], s_, planar)
                span = self.pose_steps(P[i - 1:i + 2]).sum()
                if self.pose_steps(np.stack([P[i], target]))[0] <= 1e-6 * span:
                    stale.add(i)  # already where its neighbours predict: no trial
                    continue
                for f in FAIR_MOVES:
                    P2 = P.copy()
                    P2[i] = _blend(P[i], target, f, planar)
                    if attempt(K, P2):
                        improved, retime_stale = True, False
                        stale.difference_update(range(i - 2, i + 3))
                        break
                else:
                    stale.add(i)
        return K, P, motion, scheme, J, trials, accepted

    def pose_steps(self, poses: NDArray) -> NDArray:
        """Point displacement bounds ``|dx| + r_body |dphi|`` (spatially ``r_body`` times the
        rotation angle) between consecutive poses."""
        P = np.asarray(poses, dtype=float)
        d = self.space.dim
        return np.linalg.norm(np.diff(P[:, :d], axis=0), axis=1) + self.prob.radius * turn_angles(P)

    def collisions(self, motion: Motion, times: NDArray, stage: str = "certify"
                   ) -> tuple[list[tuple[int, float, int | None]], Certificate | None]:
        """Colliding keyframe intervals ``[(interval, t_hit, obstacle)]`` and the certificate of
        the whole motion when it is free (else None)."""
        out = []
        a = float(times[0])
        end = float(times[-1])
        first = True
        while a < end:
            cert = self.certify(motion, stage, t_range=None if first else (a, end),
                                bound_clearance=first)
            if cert.verdict == "free":
                return out, (cert if first else None)
            first = False
            t = cert.t_hit if cert.verdict == "collision" else (cert.t_free if cert.t_free is not None else a)
            i = int(np.clip(np.searchsorted(times, t, side="right") - 1, 0, len(times) - 2))
            out.append((i, float(t), None if cert.obstacle is None else int(cert.obstacle)))
            a = float(times[i + 1])
        return out, None


def _polyline(prob: PlanProblem, stages: dict) -> tuple[NDArray | None, list, str]:
    """Plan and simplify every leg; return the unwrapped polyline (m, d) (or None), the
    indices of the given poses in it, and a note."""
    from ratmotion.planning.planner import ompl_adapter as oa

    oa.set_seed(prob.seed)
    deadline = perf_counter() + prob.time_limit
    legs = []
    for k in range(len(prob.poses) - 1):
        remaining = deadline - perf_counter()
        if remaining <= 0:
            return None, [], f"time limit of {prob.time_limit:g} s spent before leg {k}"
        leg = oa.plan_leg(prob.checker, prob.bounds, prob.poses[k], prob.poses[k + 1],
                          planner=prob.planner, time_limit=remaining,
                          iterations=prob.planner_iterations, range_=prob.range,
                          simplify=prob.simplify, lazy=not space_of(prob).planar)
        stages["plan"] += leg.plan_seconds
        stages["simplify"] += leg.simplify_seconds
        if leg.path is None:
            return None, [], (f"{prob.planner} found no path from {prob.names[k]} to "
                          f"{prob.names[k + 1]} ({leg.status})")
        path = np.array(leg.path)
        path[0], path[-1] = prob.poses[k], prob.poses[k + 1]
        legs.append(path if k == 0 else path[1:])
    P = np.concatenate(legs)
    fixed = [0] + list(np.cumsum([len(leg) for leg in legs]) - 1)
    if space_of(prob).planar:
        P[:, 2] = oa.unwrap_from(prob.poses[0, 2], P[:, 2])
    else:
        P[:, 3:] /= np.linalg.norm(P[:, 3:], axis=1, keepdims=True)
        P[:, 3:] = align_signs(P[:, 3:])
        P[0, 3:] = prob.poses[0, 3:]
    return P, fixed, ""


class _Run:
    """Clock, stage times and the result of one search."""

    def __init__(self, prob: PlanProblem) -> None:
        self.prob = prob
        self.t_start = perf_counter()
        self.stages = {s: 0.0 for s in _STAGES}
        self.deadline = self.t_start + prob.time_limit
        self.empty = np.zeros((0, 1 + prob.poses.shape[1]))
        self.polyrows = self.empty

    def result(self, verdict: str, message: str, motion: Motion | None = None,
               best: Motion | None = None,
               collisions: Iterable[tuple[float, int | None]] = (), K: NDArray | None = None, P: NDArray | None = None,
               md: float | None = None, iterations: int = 0, scheme: str | None = None,
               report: dict | None = None) -> PlanResult:
        prob = self.prob
        kf = self.empty if K is None else np.column_stack([K, P])
        if report is None:
            report = {"duration": None, "limits": dict(prob.limits), "peaks": None,
                      "binding": None, "fairness": None,
                      "quality": None if best is None else _quality(best, len(kf), None)}
        return PlanResult(verdict, message, motion, best, tuple(collisions), kf, self.polyrows,
                          md, prob.planner, prob.seed, prob.delta, iterations,
                          perf_counter() - self.t_start, self.stages, scheme, report)


@dataclass(frozen=True)
class _Repaired:
    """The outcome of the repair loop: keyframes, their last motion, and either the
    certificate of the free motion (``cert_free``) or the reason the budget ran out
    (``failure``)."""

    K: NDArray
    P: NDArray
    motion: Motion | None
    scheme: str | None
    cert_free: Certificate | None
    iterations: int
    collisions: list
    failure: str | None = None


def _repair(prob: PlanProblem, search: "_Search", T: NDArray, poly: NDArray, K: NDArray,
            P: NDArray, deadline: float) -> _Repaired:
    """Steps 4-6 of the module docstring: interpolate, certify, and insert polyline poses in
    the middle of every colliding interval (or one leaving the bounds) until free or the budget
    is spent."""
    iterations = 0
    collisions: list = []
    motion = scheme = None
    while True:
        try:
            motion, scheme = search.interpolate(K, P)
        except InterpolationError as exc:
            return _Repaired(K, P, motion, scheme, None, iterations, collisions,
                             f"interpolation failed: {exc}")
        found, cert_free = search.collisions(motion, K)
        collisions = [(t, o) for _, t, o in found]
        away = [int(i) for i in search.outside(motion, K) if i not in {f[0] for f in found}]
        if not found and not away:
            search.say("repair", f"certified free with {len(K)} keyframes after {iterations} "
                                 f"repair round{'' if iterations == 1 else 's'}")
            return _Repaired(K, P, motion, scheme, cert_free, iterations, collisions)
        search.say("repair", f"round {iterations + 1}: {len(found)} colliding interval"
                             f"{'' if len(found) == 1 else 's'}"
                             + (f", {len(away)} leaving the bounds" if away else "")
                             + f" among {len(K) - 1} (keyframes added)")
        reason = None
        if iterations >= prob.max_iterations:
            reason = f"{prob.max_iterations} repair rounds"
        elif len(K) >= prob.max_keyframes:
            reason = f"{prob.max_keyframes} keyframes"
        elif perf_counter() > deadline:
            reason = f"the time limit of {prob.time_limit:g} s"
        if reason is not None:
            what = (f"still colliding after {reason} ({len(found)} colliding intervals)"
                    if found else f"still leaving the workspace bounds after {reason}")
            return _Repaired(K, P, motion, scheme, None, iterations, collisions, what)
        iterations += 1
        idx = sorted({i for i, _, _ in found} | set(away))
        idx = idx[:max(prob.max_keyframes - len(K), 1)]
        new_t = 0.5 * (K[idx] + K[np.asarray(idx) + 1])
        K = np.concatenate([K, new_t])
        P = np.concatenate([P, polyline_at(T, poly, new_t)])
        order = np.argsort(K, kind="stable")
        K, P = K[order], P[order]


def _prune(search: "_Search", rep: _Repaired, fixed_t: set, J0: float, c_req: float,
           deadline: float) -> tuple:
    """Step 7: remove inner keyframes (never those at ``fixed_t``) one at a time while the
    motion stays acceptable with clearance ``c_req`` and no less fair than ``J0``; returns
    ``(K, P, motion, scheme)``."""
    K, P, motion, scheme = rep.K, rep.P, rep.motion, rep.scheme
    j = 1
    while j < len(K) - 1 and search.time_for_trial(deadline):
        if float(K[j]) in fixed_t:
            j += 1
            continue
        K2, P2 = np.delete(K, j), np.delete(P, j, axis=0)
        if turn_angles(P2[j - 1:j + 1])[0] > MAX_TURN:
            j += 1
            continue
        try:
            m2, s2 = search.interpolate(K2, P2, stage="prune")
        except InterpolationError:
            j += 1
            continue
        if search.fairness(m2, K2) > J0 or not search.acceptable(m2, K2, c_req, "prune"):
            j += 1
            continue
        K, P, motion, scheme = K2, P2, m2, s2
    search.say("prune", f"{len(K)} keyframes kept of {len(rep.K)}")
    return K, P, motion, scheme


def _required_clearance(prob: PlanProblem, cert_free: Certificate | None) -> float:
    """``min(delta / 2, 0.9 x the repaired motion's clearance bound)``: what pruning and
    fairing must keep."""
    c_req = 0.5 * prob.delta
    md0 = None if cert_free is None else cert_free.min_distance
    if md0 is not None and np.isfinite(md0):
        c_req = min(c_req, 0.9 * float(md0))
    return c_req


def _straight(prob: PlanProblem, search: "_Search") -> tuple | None:
    """Step 0: ``(K, P, motion, scheme, certificate)`` of the interpolant of the two
    keyframes start and goal (the straight segment in pose space: a straight line of the
    reference point for a pure translation) when it is certified free with clearance
    ``delta / 2`` (the planner's guarantee) and stays inside the workspace bounds; None
    otherwise, or with via poses, or when start and goal differ by more than ``MAX_TURN``."""
    if len(prob.poses) != 2:
        return None
    K = np.array([0.0, 1.0])
    P = np.array(prob.poses, dtype=float)
    if turn_angles(P)[0] > MAX_TURN or search.pose_steps(P)[0] <= 0:
        return None
    search.scheme = "classical" if prob.scheme == "best" else prob.scheme
    try:
        motion, scheme = search.interpolate(K, P)
    except InterpolationError:
        return None
    c = 0.5 * prob.delta
    if not search.acceptable(motion, K, c, "certify"):
        return None
    cert = search.certify(motion, "certify", clearance=c)
    if cert.verdict != "free":
        return None
    return K, P, motion, scheme, cert


def _polish_deadline(prob: PlanProblem, run: "_Run") -> tuple[float, float]:
    """``(prune, fair)``: when pruning (step 7) and fairing (step 8) stop.  Planar: both at
    the time limit.  Spatial: fairing after ``max(POLISH_TIME[0], POLISH_TIME[1] x the time
    spent so far)`` and ``POLISH_TIME[2]`` of the limit before the limit (the faired motion's
    final certificate), pruning halfway there (so that fairing gets its share)."""
    if space_of(prob).planar:
        return run.deadline, run.deadline
    now = perf_counter()
    floor, share, reserve = POLISH_TIME
    end = min(run.deadline - reserve * prob.time_limit, now + max(floor, share * (now - run.t_start)))
    return now + 0.5 * max(end - now, 0.0), end


def plan_problem(prob: PlanProblem, progress: Progress | None = None) -> PlanResult:
    """Run the keyframe search on a prepared problem (see the module docstring).

    ``progress(stage, line)``, when given, is told what each stage did as it ends: ``straight``,
    ``polyline``, ``repair`` (each round), ``prune`` and ``fair`` (each accepted step, then a
    summary), for a command to print; it must not raise."""
    run = _Run(prob)
    search = _Search(prob, run.stages, progress)
    got = _straight(prob, search)
    search.say("straight", "the straight motion is certified free: no planner needed"
               if got is not None else "no certified straight motion (or via poses): planning")
    if got is not None:
        K, P, motion, scheme, cert_free = got
        run.polyrows = np.column_stack([K, P])
        J = search.fairness(motion, K)
        report = {"fairness": {"repaired": J, "pruned": J, "faired": J, "trials": 0,
                               "accepted": 0, "required_clearance": 0.5 * prob.delta,
                               "repaired_keyframes": 2}}
        motion, K, timing = _time_scale(prob, motion, K, run.stages)
        report.update(timing)
        report["quality"] = _quality(motion, len(K), cert_free.min_distance)
        return run.result("free", "certified free straight motion from start to goal "
                          "(2 keyframes, no planner needed)", motion, motion, (), K, P,
                          cert_free.min_distance, 0, scheme, report)
    poly, fixed, note = _polyline(prob, run.stages)
    if poly is None:
        search.say("polyline", f"no path: {note}")
        return run.result("no_path", note)
    search.say("polyline", f"OMPL {prob.planner}: {len(poly)} poses (planning "
                           f"{run.stages['plan']:.2f} s, simplifying {run.stages['simplify']:.2f} s)")
    T = keyframe_times(poly, prob.radius)
    run.polyrows = np.column_stack([T, poly])
    K, P = split_turns(T, poly, MAX_TURN)
    fixed_t = {float(T[i]) for i in fixed}  # start, vias, goal: never pruned or moved
    search.choose_scheme(K, P)
    rep = _repair(prob, search, T, poly, K, P, run.deadline)
    if rep.failure is not None:
        return run.result("budget", rep.failure, None, rep.motion, rep.collisions, rep.K, rep.P,
                          None, rep.iterations, rep.scheme)
    J0 = search.fairness(rep.motion, rep.K)
    c_req = _required_clearance(prob, rep.cert_free)
    prune_end, polish = _polish_deadline(prob, run)
    K, P, motion, scheme = _prune(search, rep, fixed_t, J0, c_req, prune_end)
    fixed = np.array([float(t) in fixed_t for t in K])
    J_pruned = J0 if motion is rep.motion else search.fairness(motion, K)
    K, P, motion, scheme, J1, trials, accepted = search.fair(K, P, motion, scheme, fixed, c_req,
                                                             polish)
    search.say("fair", f"{accepted} of {trials} trials accepted: fairness J {J_pruned:.4g} -> "
                       f"{J1:.4g}")
    # the repaired motion, unchanged by pruning and fairing, keeps its certificate
    cert_free = rep.cert_free if motion is rep.motion else search.certify(motion, "fair")
    if cert_free.verdict != "free":  # cannot happen: the same motion was certified free
        raise RatmotionError("internal: a faired motion lost its certificate")
    report = {"fairness": {"repaired": J0, "pruned": J_pruned, "faired": J1, "trials": trials,
                           "accepted": accepted, "required_clearance": c_req,
                           "repaired_keyframes": len(rep.K)}}
    motion, K, timing = _time_scale(prob, motion, K, run.stages)
    report.update(timing)
    report["quality"] = _quality(motion, len(K), cert_free.min_distance)
    return run.result("free", f"certified free motion through {len(K)} keyframes "
                      f"({rep.iterations} repair rounds)", motion, motion, (), K, P,
                      cert_free.min_distance, rep.iterations, scheme, report)


def _time_scale(prob: PlanProblem, motion: Motion, K: NDArray, stages: dict) -> tuple:
    """Time scaling to the problem's limits: ``(motion, keyframe times, report entries)``."""
    from ratmotion.planning.planner.timing import time_scale

    t0 = perf_counter()
    ts = time_scale(motion, prob.limits)
    a, b = motion.t_range
    K2 = (np.asarray(K, float) - a) * (ts.duration / (b - a)) if ts.binding else np.asarray(K, float)
    timing = {"mode": prob.timing, "uniform_duration": ts.duration, "optimal_duration": None,
              "retiming": None}
    if prob.timing == "optimal" and ts.binding is not None:
        from ratmotion.planning.planner.timing import optimal_retiming

        rt = optimal_retiming(ts.motion, prob.limits)
        timing.update(optimal_duration=rt.duration, retiming=rt.as_dict())
    stages["time_scale"] += perf_counter() - t0
    return ts.motion, K2, {"duration": ts.duration, "limits": dict(ts.limits),
                           "peaks": None if ts.peaks is None else ts.peaks.as_dict(),
                           "binding": ts.binding, "timing": timing}


def _quality(motion: Motion, keyframes: int, min_distance: float | None) -> dict:
    """The ``quality`` entry of ``result.json`` (:func:`ratmotion.planning.planner.timing.quality`)."""
    from ratmotion.planning.planner.timing import quality

    q = {"keyframes": int(keyframes), "control_positions": int(len(motion.control))}
    q.update(quality(motion))
    md = min_distance
    q["min_clearance_bound"] = float(md) if md is not None and np.isfinite(md) else None
    return q


def plan_scene(scene: Scene, *, planner: str | None = None, time_limit: float | None = None,
               seed: int | None = None, limits: dict | None = None,
               progress: Progress | None = None) -> tuple[PlanProblem, PlanResult]:
    """Prepare ``scene``'s ``[plan]`` and run the keyframe search; returns (problem, result).
    ``progress``: see :func:`plan_problem`.

    Raises
    ------
    SceneError, InvalidInputError
        See :meth:`PlanProblem.from_scene`.
    """
    t0 = perf_counter()
    prob = PlanProblem.from_scene(scene, planner=planner, time_limit=time_limit, seed=seed,
                                  limits=limits)
    res = plan_problem(prob, progress)
    return prob, dataclasses.replace(res, seconds=perf_counter() - t0)
