"""Certified motion validation for OMPL pipelines (the ``ompl`` PyPI wheel, from Python).

OMPL's default ``DiscreteMotionValidator`` checks a segment at states spaced by the validity
resolution and misses obstacles thinner than that spacing.  :class:`CertifiedMotionValidator`
instead certifies *exactly* the motion OMPL executes between two states
(``StateSpace::interpolate``: straight translation, shortest yaw turn in SE(2), slerp in
SE(3)) by the certified bisection of
:func:`ratmotion.planning.planner.certified_segments.certify_segment`: ``checkMotion`` returns
``True`` only when every pose of the segment is proved to keep the body off the obstacles
(farther than the clearance).  :class:`CertifiedStateValidityChecker` is the matching exact
test of one state, and :func:`certified_setup` installs both on a ``SimpleSetup`` for a
ratmotion scene::

    from ompl import geometric as og
    from ratmotion.planning import load_scene, certified_setup, scene_state_space

    scene = load_scene("scenes/plan_thin_wall.toml")
    ss = og.SimpleSetup(scene_state_space(scene))
    certified_setup(ss, scene, planner="RRTConnect")
    start, goal = ss.getStateSpace().allocState(), ss.getStateSpace().allocState()
    start.setXY(2.0, 2.0); start.setYaw(0.0)
    goal.setXY(18.0, 2.0); goal.setYaw(0.0)
    ss.setStartAndGoalStates(start, goal)
    ss.solve(1.0)          # every edge of the tree and of the simplified path is certified

What the wheel allows from Python (see the project's OMPL notes):

* planners call only the two-argument ``checkMotion(s1, s2)`` of a Python subclass, also
  KPIECE1, BKPIECE1 and LBKPIECE1, which use the ``checkMotion(s1, s2, lastValid)`` overload in
  C++: that overload cannot be served from Python, so those planners see no partial motions.
  The last valid state is offered by :meth:`CertifiedMotionValidator.last_valid` instead;
* every answer is a real Python ``bool`` (anything else makes ``solve()`` raise
  ``std::bad_cast``);
* PRM and PRMstar are refused (:data:`~ratmotion.planning.planner.ompl_adapter.REFUSED_PLANNERS`):
  they call Python from a helper thread while ``solve()`` holds the GIL;
* the validators keep the state space, never the ``SpaceInformation`` (a stored
  SpaceInformation makes a reference cycle through C++ that Python cannot collect), and never
  keep the states OMPL passes in (they are borrowed).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from ompl import base as ob
from ompl import geometric as og

from ratmotion.errors import InvalidInputError
from ratmotion.planning.planner.certified_segments import (
    BRACKET_TOLERANCE,
    MAX_DEPTH,
    MAX_PIECES,
    PlanarSegments,
    SegmentCertificate,
    SpatialSegments,
    certify_segment,
    segment_geometry,
)
from ratmotion.planning.planner.ompl_adapter import REFUSED_PLANNERS, check_planner_name

__all__ = [
    "UNIT_QUATERNION_TOL",
    "CertifiedMotionValidator",
    "CertifiedStateValidityChecker",
    "certified_setup",
    "setup_certified",
    "scene_state_space",
    "scene_geometry_for",
    "state_values",
]

#: Largest deviation of a state's quaternion norm from 1 that ``checkMotion`` certifies (OMPL's
#: samplers and interpolation give unit quaternions up to rounding; the slerp's constant speed
#: holds for unit ones).
UNIT_QUATERNION_TOL = 1e-12


def scene_geometry_for(target: Any, obstacles: Any = None, clearance: float = 0.0
                       ) -> PlanarSegments | SpatialSegments:
    """The segment tests of a ratmotion scene (``target`` with ``space``, ``body`` and
    ``obstacles``), of a body and ``obstacles``, or ``target`` itself when it already is
    one."""
    if isinstance(target, (PlanarSegments, SpatialSegments)):
        if obstacles is not None:
            raise InvalidInputError("obstacles: not taken with prepared segment tests")
        if clearance and clearance != target.clearance:
            raise InvalidInputError(f"clearance: the prepared segment tests have clearance "
                                    f"{target.clearance!r}, got {clearance!r}")
        return target
    if hasattr(target, "space") and hasattr(target, "require") and hasattr(target, "obstacles"):
        from ratmotion.planning.scene.convert import scene_geometry

        if obstacles is not None:
            raise InvalidInputError("obstacles: a scene brings its own obstacles")
        body, obs = scene_geometry(target)
        return segment_geometry(body, obs, clearance)
    return segment_geometry(target, () if obstacles is None else obstacles, clearance)


def _space_kind(space: Any) -> int:
    """3 for an SE(2) space, 7 for an SE(3) space; anything else is refused."""
    if isinstance(space, ob.SE2StateSpace):
        return 3
    if isinstance(space, ob.SE3StateSpace):
        return 7
    raise InvalidInputError(f"space: expected an SE2StateSpace or SE3StateSpace, got "
                            f"{type(space).__name__}")


def state_values(state: Any, size: int) -> tuple:
    """The values of an SE(2) ``(x, y, yaw)`` or SE(3) ``(x, y, z, qx, qy, qz, qw)`` state
    (copied: callback states are borrowed)."""
    if size == 3:
        return (state.getX(), state.getY(), state.getYaw())
    r = state.rotation()
    return (state.getX(), state.getY(), state.getZ(), r.x, r.y, r.z, r.w)


def _check_geometry(geometry: Any, size: int) -> None:
    if geometry.pose_size != size:
        want = "planar" if size == 3 else "spatial"
        have = "planar" if geometry.pose_size == 3 else "spatial"
        raise InvalidInputError(f"space: an {'SE2' if size == 3 else 'SE3'} state space needs a "
                                f"{want} body and obstacles, got {have} ones")


class CertifiedMotionValidator(ob.MotionValidator):
    """An OMPL motion validator that certifies OMPL's own interpolation between two states.

    Parameters
    ----------
    si : ompl.base.SpaceInformation
        Of an ``SE2StateSpace`` (planar body) or ``SE3StateSpace`` (spatial body).
    target : Scene, body, PlanarSegments or SpatialSegments
        A ratmotion scene (its body and obstacles), a body (with ``obstacles``) or prepared
        segment tests (:func:`~ratmotion.planning.planner.certified_segments.segment_geometry`),
        which a :class:`CertifiedStateValidityChecker` may share.
    obstacles : sequence, optional
        The obstacles of a body given as ``target``.
    clearance : float
        The distance the body must keep from every obstacle (0: no contact).
    max_depth, max_pieces : int
        Limits of the bisection; a segment not decided within them is not valid.
    tolerance : float
        Bracket width of :meth:`last_valid` and :meth:`certify` (segment fraction).

    Notes
    -----
    ``checkMotion(s1, s2)`` is ``True`` only when both states lie in the space's bounds (and,
    in SE(3), have unit quaternions within :data:`UNIT_QUATERNION_TOL`) and the segment is
    certified free; a collision or an undecided segment gives ``False``.  OMPL's
    ``checkMotion(s1, s2, lastValid)`` overload is not reachable from Python in the wheel;
    :meth:`last_valid` gives the state at the end of the longest certified-free prefix.
    """

    def __init__(self, si: Any, target: Any, obstacles: Any = None, *, clearance: float = 0.0,
                 max_depth: int = MAX_DEPTH, max_pieces: int = MAX_PIECES,
                 tolerance: float = BRACKET_TOLERANCE) -> None:
        super().__init__(si)
        self.space = si.getStateSpace()  # never the SpaceInformation (a cycle through C++)
        self.size = _space_kind(self.space)
        self.geometry = scene_geometry_for(target, obstacles, clearance)
        _check_geometry(self.geometry, self.size)
        self.max_depth = int(max_depth)
        self.max_pieces = int(max_pieces)
        self.tolerance = float(tolerance)
        #: ``[calls, free, tests]``: checkMotion calls, certified-free answers, distance tests
        self.counts = [0, 0, 0]

    def _poses(self, s1: Any, s2: Any) -> tuple[np.ndarray, np.ndarray] | None:
        """The values of both states, or None when one is outside the bounds (or has a
        quaternion that is not unit)."""
        if not (self.space.satisfiesBounds(s1) and self.space.satisfiesBounds(s2)):
            return None
        a = np.array(state_values(s1, self.size))
        b = np.array(state_values(s2, self.size))
        if self.size == 7:
            for q in (a[3:], b[3:]):
                if abs(math.sqrt(float(np.dot(q, q))) - 1.0) > UNIT_QUATERNION_TOL:
                    return None
        return a, b

    def checkMotion(self, s1: Any, s2: Any) -> bool:  # noqa: N802 (OMPL's name)
        """``True`` only when the motion from ``s1`` to ``s2`` is certified free."""
        self.counts[0] += 1
        poses = self._poses(s1, s2)
        if poses is None:
            return False
        cert = certify_segment(self.geometry, poses[0], poses[1], first=False,
                               max_depth=self.max_depth, max_pieces=self.max_pieces)
        self.counts[2] += cert.tests
        if cert.verdict == "free":
            self.counts[1] += 1
            return True
        return False

    def certify(self, s1: Any, s2: Any) -> SegmentCertificate:
        """The full certificate of the motion from ``s1`` to ``s2``, a collision refined to its
        first contact (bracket ``(t_free, t_hit]`` narrower than ``tolerance``).

        Raises
        ------
        InvalidInputError
            A state outside the bounds, or (SE(3)) a quaternion that is not unit.
        """
        poses = self._poses(s1, s2)
        if poses is None:
            raise InvalidInputError("states: outside the space's bounds (or a quaternion that is "
                                    "not unit): the motion is not certified")
        return certify_segment(self.geometry, poses[0], poses[1], first=True,
                               max_depth=self.max_depth, max_pieces=self.max_pieces,
                               tolerance=self.tolerance)

    def last_valid(self, s1: Any, s2: Any, out: Any = None) -> tuple[Any, float]:
        """``(state, fraction)``: the state at the end of the longest certified-free prefix of
        the motion from ``s1`` to ``s2`` (``fraction`` 1 and a copy of ``s2`` when the motion is
        free), never past the first contact.

        ``out`` is written when given (an allocated state of this space); otherwise a new state
        is allocated with ``space.allocState()``.  This stands in for OMPL's
        ``checkMotion(s1, s2, lastValid)``, which the wheel does not let Python serve.
        """
        cert = self.certify(s1, s2)
        state = self.space.allocState() if out is None else out
        if cert.verdict == "free":
            self.space.copyState(state, s2)
            return state, 1.0
        self.space.interpolate(s1, s2, float(cert.t_free), state)
        return state, float(cert.t_free)


class CertifiedStateValidityChecker(ob.StateValidityChecker):
    """The exact state test matching :class:`CertifiedMotionValidator`: a state is valid when
    it lies in the space's bounds and the body there keeps farther than the clearance from
    every obstacle (planar: shapely's exact predicates; spatial: fcl's collision and
    containment; touching is a collision).

    Parameters are those of :class:`CertifiedMotionValidator`.  ``clearance(state)`` returns
    the distance to the nearest obstacle (planar: exact; spatial: fcl's estimate).
    """

    def __init__(self, si: Any, target: Any, obstacles: Any = None, *,
                 clearance: float = 0.0) -> None:
        super().__init__(si)
        self.space = si.getStateSpace()
        self.size = _space_kind(self.space)
        self.geometry = scene_geometry_for(target, obstacles, clearance)
        _check_geometry(self.geometry, self.size)

    def isValid(self, state: Any) -> bool:  # noqa: N802 (OMPL's name)
        """Whether ``state`` lies in the bounds and the body there misses every obstacle."""
        if not self.space.satisfiesBounds(state):
            return False
        pose = np.array(state_values(state, self.size))
        return not bool(self.geometry.hits(pose[None])[0])

    def clearance(self, state: Any) -> float:
        """Distance from the body at ``state`` to the nearest obstacle (0 on contact)."""
        return float(self.geometry.distance(np.array(state_values(state, self.size))))


def scene_state_space(scene: Any) -> Any:
    """An ``SE2StateSpace`` (planar scene) or ``SE3StateSpace`` (spatial) bounded by the
    scene's ``[workspace] bounds``.

    Raises
    ------
    SceneError
        The scene has no ``[workspace] bounds``.
    """
    scene.require("bounds")
    lo, hi = np.asarray(scene.bounds[0], float), np.asarray(scene.bounds[1], float)
    from ratmotion.planning.spaces import space_of

    if space_of(scene).planar:
        space, bounds = ob.SE2StateSpace(), ob.RealVectorBounds(2)
    else:
        space, bounds = ob.SE3StateSpace(), ob.RealVectorBounds(3)
    for i in range(len(lo)):
        bounds.setLow(i, float(lo[i]))
        bounds.setHigh(i, float(hi[i]))
    space.setBounds(bounds)
    return space


def certified_setup(simple_setup: Any, scene: Any, *, clearance: float = 0.0,
                    planner: str | None = None, max_depth: int = MAX_DEPTH,
                    max_pieces: int = MAX_PIECES) -> tuple[CertifiedStateValidityChecker,
                                                           CertifiedMotionValidator]:
    """Install the certified state and motion checks of ``scene`` on an
    ``ompl.geometric.SimpleSetup`` (and, with ``planner``, that planner).

    Parameters
    ----------
    simple_setup : ompl.geometric.SimpleSetup
        Over an ``SE2StateSpace`` (planar scene) or ``SE3StateSpace`` (spatial scene) with
        bounds (:func:`scene_state_space` builds one from the scene).
    scene : Scene
        A ratmotion scene (:func:`ratmotion.planning.load_scene`) with a ``[body]``; its
        obstacles are used as they are.
    clearance : float
        The distance the body must keep from every obstacle.
    planner : str, optional
        A geometric planner of :data:`~ratmotion.planning.planner.ompl_adapter.PLANNERS` to
        set (``"RRTConnect"``, ``"RRTstar"``, ``"BITstar"``, ...).

    Returns
    -------
    (CertifiedStateValidityChecker, CertifiedMotionValidator)
        Both share one prepared geometry; OMPL holds them, so dropping the returned objects is
        safe.

    Raises
    ------
    InvalidInputError
        PRM or PRMstar (given or already set: they deadlock with Python callbacks), an unknown
        planner, a space that does not fit the scene.
    """
    si = simple_setup.getSpaceInformation()
    current = simple_setup.getPlanner()
    if planner is not None:
        check_planner_name(planner, "planner")
    elif current is not None and current.getName() in REFUSED_PLANNERS:
        raise InvalidInputError(f"planner: {REFUSED_PLANNERS[current.getName()]}")
    geometry = scene_geometry_for(scene, None, clearance)
    checker = CertifiedStateValidityChecker(si, geometry)
    validator = CertifiedMotionValidator(si, geometry, max_depth=max_depth, max_pieces=max_pieces)
    simple_setup.setStateValidityChecker(checker)
    si.setMotionValidator(validator)
    if planner is not None:
        simple_setup.setPlanner(getattr(og, planner)(si))
    return checker, validator


#: The same as :func:`certified_setup`.
setup_certified = certified_setup
