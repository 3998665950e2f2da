"""The results of one scene's check and sweep, as ``ratmotion check`` / ``sweep`` print them and
``ratmotion batch`` turns them into rows.

* :func:`scene_motion` (of :mod:`ratmotion.planning.scene.motion`): the motion of a scene's
  ``[motion]`` (planar: the scheme of ``[motion] scheme``; spatial: the C2 quaternion scheme)
  and its interpolation summary.
* :func:`check_scene` -> :class:`SceneCheck`: the certificate of a planar or spatial scene
  (:meth:`~ratmotion.planning.spaces.PlanarSpace.certify`: ``certify_planar`` or
  ``certify_spatial``), with the clearance bracket of a clearance D > 0;
  :func:`certificate_payload` and :meth:`SceneCheck.payload` give the ``check --json`` fields.
* :func:`sweep_scene` -> :class:`SceneSweep`: the two-sided bound of the swept area (planar,
  :func:`ratmotion.geometry.sweep.swept_area`) or volume (spatial,
  :func:`ratmotion.geometry.sweep3d.swept_volume`).

The side of a scene is its :func:`~ratmotion.planning.spaces.space_of`; each scene's geometry
and motion are built once and handed to the clearance bracket.  Bad arguments raise
:class:`~ratmotion.errors.InvalidInputError` naming the argument (``tolerance``,
``clearance``, ``clearance_gap``, ``rel_gap``; the command line names its options instead);
scene problems raise the loader's and the geometry's errors.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

from ratmotion.errors import InvalidInputError
from ratmotion.planning.scene.motion import scene_motion

if TYPE_CHECKING:
    from typing import SupportsFloat

    from ratmotion.geometry.certify import Certificate
    from ratmotion.geometry.figures import ObstacleSet, PlanarShape
    from ratmotion.geometry.solids import Solid
    from ratmotion.geometry.sweep import SweptArea
    from ratmotion.geometry.sweep3d import SweptVolume
    from ratmotion.motions.planar import PlanarMotion
    from ratmotion.motions.spatial import SphericalMotion, SpatialMotion
    from ratmotion.planning.scene.types import Scene
    from ratmotion.planning.spaces import Space

    Motion = PlanarMotion | SpatialMotion | SphericalMotion

__all__ = [
    "EXIT_CODES",
    "SceneCheck",
    "SceneSweep",
    "finite_or_none",
    "scene_motion",
    "certificate_payload",
    "clearance_fields",
    "check_scene",
    "sweep_scene",
    "require_rel_gap",
]

#: Exit code per verdict of ``ratmotion check``.
EXIT_CODES = {"free": 0, "collision": 1, "undecided": 3}


def finite_or_none(x: SupportsFloat | None) -> float | None:
    """``float(x)``, or None for None, NaN and infinities (JSON has no such numbers)."""
    if x is None:
        return None
    x = float(x)
    return x if math.isfinite(x) else None


def certificate_payload(cert: Certificate, motion: Motion, interp: dict | None) -> dict:
    """The ``check --json`` fields of a certificate (planar or spatial), without ``scene``,
    ``name`` and ``seconds_total``."""
    from ratmotion.motions.motion_json import motion_to_json

    return {
        "verdict": cert.verdict,
        "t_free": finite_or_none(cert.t_free),
        "t_hit": finite_or_none(cert.t_hit),
        "obstacle": cert.obstacle,
        "min_distance": finite_or_none(cert.min_distance),
        "interpolation": interp,
        "motion": motion_to_json(motion),
        "stats": cert.stats.as_dict(),
        "seconds": cert.seconds,
    }


def clearance_fields(motion: Motion, body: PlanarShape | Solid, obstacles: ObstacleSet | list[Solid],
                     certificate: Certificate, *, space: Space | str, tolerance: float | None,
                     clearance: float) -> dict:
    """Payload fields of ``check --clearance D`` (D > 0) for the ``certificate`` of the check
    with clearance D of ``motion`` (``body`` and ``obstacles`` as converted for that check):
    ``clearance``, ``contact`` (a clearance-0 certified check found a contact; None when the
    certificate is free), ``contact_obstacle``, ``contact_t``, ``distance_bounds`` ``[lower,
    upper]`` of the true minimum distance
    (:func:`ratmotion.planning.tasks.clearance_bracket.clearance_bracket`) and ``t_nearest``
    (where the upper bound was sampled)."""
    from ratmotion.planning.tasks.clearance_bracket import clearance_bracket

    br = clearance_bracket(motion, body, obstacles, tolerance=tolerance, space=space)
    return {"clearance": clearance,
            "contact": None if certificate.verdict == "free" else br["contact"],
            "contact_obstacle": br["obstacle"], "contact_t": br["t_hit"],
            "distance_bounds": [br["lower"], br["upper"]], "t_nearest": br["t_upper"]}


@dataclass(frozen=True)
class SceneCheck:
    """The certified check of one scene.

    Attributes
    ----------
    certificate : Certificate
        Of :func:`~ratmotion.geometry.certify.certify_planar` or
        :func:`~ratmotion.geometry.certify3d.certify_spatial`.
    motion : PlanarMotion or SpatialMotion
        The checked motion.
    interpolation : dict or None
        The interpolation summary (None for a motion file).
    clearance : dict or None
        :func:`clearance_fields` (with a clearance > 0 and a free or collision verdict).
    """

    certificate: Certificate
    motion: Motion
    interpolation: dict | None
    clearance: dict | None = None

    @property
    def verdict(self) -> str:
        return self.certificate.verdict

    @property
    def exit_code(self) -> int:
        """``ratmotion check``'s exit code: 0 free, 1 collision, 3 undecided."""
        return EXIT_CODES[self.certificate.verdict]

    def payload(self) -> dict:
        """The ``check --json`` fields, without ``scene``, ``name`` and ``seconds_total``."""
        out = certificate_payload(self.certificate, self.motion, self.interpolation)
        if self.clearance is not None:
            out.update(self.clearance)
        return out


def check_scene(scene: Scene, tolerance: float | None = None, clearance: float = 0.0,
                clearance_gap: float | None = None, time_limit: float | None = None) -> SceneCheck:
    """Certified collision check of a scene's ``[motion]`` for its ``[body]`` against its
    ``[[obstacles]]``.

    Parameters
    ----------
    scene : Scene
        A loaded scene with ``[body]`` and ``[motion]``.
    tolerance : float, optional
        Allowed ``t_hit - t_free`` as a fraction of the range, 0 < T < 1 (default
        ``[check] tolerance``).
    clearance : float
        Distance to prove to every obstacle (finite, >= 0); with D > 0 the result also holds
        the bracket of the true minimum distance (:func:`clearance_fields`).
    clearance_gap : float, optional
        Planar scenes: refine the certified clearance bound of a free motion to within this
        fraction of the true clearance (0 < G < 1).
    time_limit : float, optional
        Time budget of the check in seconds (> 0; default: the check's own): past it the
        verdict is ``undecided`` with the prefix certified so far.

    Raises
    ------
    InvalidInputError
        A bad ``tolerance``, ``clearance`` or ``clearance_gap`` (the message names it), a
        ``clearance_gap`` for a spatial scene, or a shape that does not convert.
    """
    from ratmotion.geometry.inputs import check_number, check_time_limit
    from ratmotion.planning.spaces import CheckOptions, space_of

    scene.require("body", "motion")
    for name, value in (("tolerance", tolerance), ("clearance", clearance), ("clearance_gap", clearance_gap)):
        if value is not None:
            check_number(name, value)
    if time_limit is not None:
        time_limit = check_time_limit(time_limit)
    options = CheckOptions(tolerance=scene.check.tolerance if tolerance is None else tolerance,
                           clearance=clearance, clearance_gap=clearance_gap, time_limit=time_limit)
    space = space_of(scene)
    if clearance_gap is not None and not space.refines_clearance:
        raise InvalidInputError(f"clearance_gap: planar scenes only ({scene.path} is {space.name})")
    body, obstacles = space.scene_geometry(scene)
    motion, interp = space.scene_motion(scene)
    cert = space.certify(motion, body, obstacles, options)
    fields = None
    if options.clearance > 0 and cert.verdict in ("free", "collision"):
        fields = clearance_fields(motion, body, obstacles, cert, space=space,
                                  tolerance=options.tolerance, clearance=options.clearance)
    return SceneCheck(certificate=cert, motion=motion, interpolation=interp, clearance=fields)


@dataclass(frozen=True)
class SceneSweep:
    """The swept-area (planar) or swept-volume (spatial) bound of one scene.

    Attributes
    ----------
    result : SweptArea or SweptVolume
        Of :func:`~ratmotion.geometry.sweep.swept_area` or
        :func:`~ratmotion.geometry.sweep3d.swept_volume`.
    motion : PlanarMotion or SpatialMotion
        The swept motion.
    body : PlanarShape or Solid
        The swept body.
    measure : str
        ``"area"`` or ``"volume"``.
    """

    result: SweptArea | SweptVolume
    motion: Motion
    body: PlanarShape | Solid
    measure: str

    @property
    def exit_code(self) -> int:
        """``ratmotion sweep``'s exit code: 0 converged, 3 stopped first."""
        return 0 if self.result.converged else 3

    @property
    def stop(self) -> dict | None:
        """Why the refinement stopped first (None when it converged): ``stopped`` (planar:
        pieces, depth or rounding; spatial: levels, hulls, samples or time), ``gap`` and,
        planar, ``margin`` and ``margin_gap``, spatial, ``reason`` (one sentence)."""
        res = self.result
        if res.converged:
            return None
        if self.measure == "volume":
            return {"stopped": res.stop_reason or "pieces", "gap": res.gap, "reason": res.reason}
        return {"stopped": res.stop_reason, "margin": res.margin, "margin_gap": res.margin_gap,
                "gap": res.gap}


def require_rel_gap(rel_gap: SupportsFloat) -> float:
    """``float(rel_gap)``, a requested relative gap 0 < G < 1 (else InvalidInputError naming
    ``rel_gap``; a string is refused)."""
    from ratmotion.geometry.inputs import check_number

    rel_gap = check_number("rel_gap", rel_gap)
    if not (0 < rel_gap < 1):
        raise InvalidInputError(f"rel_gap: must satisfy 0 < G < 1, got {rel_gap!r}")
    return rel_gap


def sweep_scene(scene: Scene, rel_gap: float = 0.01, time_limit: float | None = None) -> SceneSweep:
    """Two-sided bound on the area (planar) or volume (spatial) swept by a scene's ``[body]``
    under its ``[motion]``, refined until ``(upper - lower) / upper <= rel_gap`` (0 < G < 1,
    :func:`require_rel_gap`), a refinement limit or the time budget ``time_limit`` (seconds,
    > 0; default: the sweep's own), past which the bracket reached is returned.

    Raises
    ------
    InvalidInputError
        A bad ``rel_gap``, a shape that does not convert, or a spatial body mesh that is not
        watertight (no volume to sweep).
    """
    from ratmotion.geometry.inputs import check_time_limit
    from ratmotion.planning.spaces import space_of

    scene.require("body", "motion")
    rel_gap = require_rel_gap(rel_gap)
    options = {} if time_limit is None else {"time_limit": check_time_limit(time_limit)}
    space = space_of(scene)
    body, _ = space.scene_geometry(scene)
    space.require_sweepable(body, f"{scene.path}: body")
    motion, _ = space.scene_motion(scene)
    return SceneSweep(result=space.sweep(motion, body, rel_gap=rel_gap, **options), motion=motion, body=body,
                      measure=space.measure)
