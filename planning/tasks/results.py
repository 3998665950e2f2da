"""The results of one scene's check and sweep, as ``ratmotion check`` / ``sweep`` print them and
``ratmotion batch`` turns them into rows.

* :func:`scene_motion` (of :mod:`ratmotion.planning.scene.motion`): the motion of a scene's
  ``[motion]`` (planar: the scheme of ``[motion] scheme``; spatial: the C2 quaternion scheme)
  and its interpolation summary.
* :func:`check_scene` -> :class:`SceneCheck`: the certificate of a planar or spatial scene
  (:func:`ratmotion.geometry.certify.certify_planar`,
  :func:`ratmotion.geometry.certify3d.certify_spatial`), with the clearance bracket of
  ``--clearance D > 0``; :func:`certificate_payload` and :meth:`SceneCheck.payload` give the
  ``check --json`` fields.
* :func:`sweep_scene` -> :class:`SceneSweep`: the two-sided bound of the swept area (planar,
  :func:`ratmotion.geometry.sweep.swept_area`) or volume (spatial,
  :func:`ratmotion.geometry.sweep3d.swept_volume`).

Bad arguments raise :class:`~ratmotion.errors.InvalidInputError` naming the command
line option they come from (``--tolerance``, ``--clearance``, ``--clearance-gap``,
``--rel-gap``); scene problems raise the loader's and the geometry's errors.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

from ratmotion.errors import InvalidInputError
from ratmotion.planning.scene.motion import scene_motion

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


def finite_or_none(x: Any) -> float | None:
    """``float(x)``, or None for None, NaN and infinities (JSON has no such numbers)."""
    if x is None:
        return None
    x = float(x)
    return x if math.isfinite(x) else None


def certificate_payload(cert: Any, motion: Any, interp: dict | None) -> dict:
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


def clearance_fields(scene: Any, tolerance: float, clearance: float, verdict: str) -> dict:
    """Payload fields of ``check --clearance D`` (D > 0): ``clearance``, ``contact`` (a
    clearance-0 certified check found a contact; None when the verdict is free),
    ``contact_obstacle``, ``contact_t``, ``distance_bounds`` ``[lower, upper]`` of the true
    minimum distance (:func:`ratmotion.planning.tasks.clearance_bracket.clearance_bracket`) and
    ``t_nearest`` (where the upper bound was sampled)."""
    from ratmotion.planning.tasks.clearance_bracket import clearance_bracket

    br = clearance_bracket(scene, tolerance)
    return {"clearance": clearance,
            "contact": None if verdict == "free" else br["contact"],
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

    certificate: Any
    motion: Any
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


def check_scene(scene: Any, tolerance: float | None = None, clearance: float = 0.0,
                clearance_gap: float | None = None) -> SceneCheck:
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
    """
    scene.require("body", "motion")
    tolerance = scene.check.tolerance if tolerance is None else float(tolerance)
    if not (0 < tolerance < 1):
        raise InvalidInputError(f"--tolerance: must satisfy 0 < T < 1, got {tolerance!r}")
    clearance = float(clearance)
    if not (clearance >= 0 and clearance != float("inf")):
        raise InvalidInputError(f"--clearance: must be finite and >= 0, got {clearance!r}")
    if clearance_gap is not None and not (math.isfinite(clearance_gap) and 0 < clearance_gap < 1):
        raise InvalidInputError(f"--clearance-gap: must satisfy 0 < G < 1, got {clearance_gap!r}")
    if scene.space == "spatial":
        if clearance_gap is not None:
            raise InvalidInputError(f"--clearance-gap: planar scenes only ({scene.path} is spatial)")
        from ratmotion.geometry.certify3d import certify_spatial
        from ratmotion.planning.scene.convert import scene_geometry

        body, obstacles = scene_geometry(scene)
        motion, interp = scene_motion(scene)
        cert = certify_spatial(motion, body, obstacles, tolerance=tolerance, clearance=clearance)
    else:
        from ratmotion.geometry.certify import certify_planar
        from ratmotion.planning.scene.convert import scene_geometry

        motion, interp = scene_motion(scene)
        body, obstacles = scene_geometry(scene)
        cert = certify_planar(motion, body, obstacles, tolerance=tolerance, clearance=clearance,
                              clearance_gap=clearance_gap)
    fields = None
    if clearance > 0 and cert.verdict in ("free", "collision"):
        fields = clearance_fields(scene, tolerance, clearance, cert.verdict)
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

    result: Any
    motion: Any
    body: Any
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


def require_rel_gap(rel_gap: Any) -> float:
    """``float(rel_gap)``, a requested relative gap 0 < G < 1 (else InvalidInputError)."""
    rel_gap = float(rel_gap)
    if not (0 < rel_gap < 1):
        raise InvalidInputError(f"--rel-gap: must satisfy 0 < G < 1, got {rel_gap!r}")
    return rel_gap


def sweep_scene(scene: Any, rel_gap: float = 0.01) -> SceneSweep:
    """Two-sided bound on the area (planar) or volume (spatial) swept by a scene's ``[body]``
    under its ``[motion]``, refined until ``(upper - lower) / upper <= rel_gap`` (0 < G < 1,
    :func:`require_rel_gap`) or a refinement limit."""
    scene.require("body", "motion")
    rel_gap = require_rel_gap(rel_gap)
    if scene.space == "spatial":
        from ratmotion.geometry.sweep3d import swept_volume
        from ratmotion.planning.scene.convert import scene_geometry

        body, _ = scene_geometry(scene)
        if not body.watertight:
            raise InvalidInputError(f"{scene.path}: body.mesh: mesh is not watertight, so it has "
                                    f"no volume to sweep")
        motion, _ = scene_motion(scene)
        return SceneSweep(result=swept_volume(motion, body, rel_gap=rel_gap), motion=motion,
                          body=body, measure="volume")
    from ratmotion.geometry.sweep import swept_area
    from ratmotion.planning.scene.convert import planar_shape

    motion, _ = scene_motion(scene)
    body = planar_shape(scene.body, f"{scene.path}: body")
    return SceneSweep(result=swept_area(motion, body, rel_gap), motion=motion, body=body,
                      measure="area")
