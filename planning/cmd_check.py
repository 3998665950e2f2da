"""``ratmotion check SCENE [--tolerance T] [--clearance D] [--clearance-gap G] [--json]``: certified
collision check (``--clearance-gap`` refines the clearance bound of a free planar motion to within
G of the true clearance).

Exit codes: 0 free, 1 collision, 2 invalid input, 3 undecided (the verdict alone decides;
``[check] expect`` is for batch checks).  With ``--json`` stdout carries one JSON object only:
``scene, name, verdict, t_free, t_hit, obstacle, min_distance, interpolation, motion, stats,
seconds, seconds_total``; ``min_distance`` is a certified lower bound of the true minimum
distance when free (0 for a collision).  With ``--clearance D > 0`` also ``clearance,
contact, contact_obstacle, contact_t, distance_bounds [lower, upper], t_nearest``: a collision
that is only within D of an obstacle is no contact (``contact: false``), and the true minimum
distance lies in ``distance_bounds`` (certified lower bound, smallest sampled distance).  On
invalid input ``{"scene", "errors"}`` (and the same lines on stderr).

Planar scenes use :func:`ratmotion.geometry.certify.certify_planar`; spatial scenes are handed
to ``ratmotion.planning.spatial_commands.run_spatial_check(scene, args)``, which returns the
same JSON fields (without ``scene``, ``name``, ``seconds_total``) and the exit code.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
from time import perf_counter
from typing import Any

from ratmotion.motions.errors import InvalidInputError, RatmotionError

__all__ = ["add_parser", "run", "scene_motion", "emit_errors", "file_prefixed", "certificate_payload",
           "clearance_fields", "EXIT_CODES"]

#: Exit code per verdict.
EXIT_CODES = {"free": 0, "collision": 1, "undecided": 3}


def add_parser(subparsers: Any) -> argparse.ArgumentParser:
    """Register ``check`` with the top-level parser."""
    p = subparsers.add_parser(
        "check",
        help="certified collision check of a scene's motion",
        description=(
            "Certified collision check of the scene's [motion] for its [body] against its "
            "[[obstacles]] (control-structure hulls, subdivision, exact witnesses). "
            "Exit code 0 free, 1 collision, 2 invalid input, 3 undecided."
        ),
    )
    p.add_argument("scene", metavar="SCENE", help="scene file (TOML or JSON)")
    p.add_argument("--tolerance", type=float, default=None,
                   help="allowed t_hit - t_free as a fraction of the range (default: [check] tolerance)")
    p.add_argument("--clearance", type=float, default=0.0,
                   help="prove at least this distance to every obstacle (default 0)")
    p.add_argument("--clearance-gap", type=float, default=None, metavar="G",
                   help="planar: refine the certified clearance bound of a free motion to within the "
                        "fraction G of the true clearance (0 < G < 1; default: the unrefined bound)")
    p.add_argument("--json", action="store_true", help="print one JSON object on stdout")
    p.set_defaults(run=run)
    return p


def file_prefixed(scene_arg: str, problems: Any) -> list[str]:
    """Problems as ``FILE: field: reason`` lines: a line that does not start with the name of
    a file (the scene, or a motion or mesh file it refers to) gets the scene's."""
    out = []
    for line in problems:
        line = str(line)
        head = line.split(": ", 1)[0]
        if not (line.startswith(f"{scene_arg}:") or (": " in line and os.path.isfile(head))):
            line = f"{scene_arg}: {line}"
        out.append(line)
    return out


def emit_errors(scene_arg: str, error: RatmotionError, as_json: bool) -> int:
    """Print an error's problems, one ``FILE: field: reason`` line each (:func:`file_prefixed`)
    on stderr; also ``{"scene", "errors"}`` on stdout with --json."""
    problems = file_prefixed(scene_arg, getattr(error, "problems", (str(error),)))
    for line in problems:
        print(line, file=sys.stderr)
    if as_json:
        print(json.dumps({"scene": scene_arg, "errors": problems}))
    return 2


def scene_motion(scene: Any) -> tuple[Any, dict | None]:
    """The motion of a planar scene's ``[motion]`` section and the interpolation summary
    (None when the motion comes from a file)."""
    from ratmotion.motions.interpolate import interpolate_poses
    from ratmotion.motions.motion_json import read_motion

    sec = scene.motion
    if sec.file is not None:
        return read_motion(sec.file), None
    res = interpolate_poses(sec.poses, sec.times, scheme=sec.scheme)
    return res.motion, res.as_dict()


def certificate_payload(cert: Any, motion: Any, interp: dict | None) -> dict:
    """The ``check --json`` fields of a certificate (planar or spatial), without ``scene``,
    ``name`` and ``seconds_total``."""
    from ratmotion.motions.motion_json import motion_to_json

    return {
        "verdict": cert.verdict,
        "t_free": _finite_or_none(cert.t_free),
        "t_hit": _finite_or_none(cert.t_hit),
        "obstacle": cert.obstacle,
        "min_distance": _finite_or_none(cert.min_distance),
        "interpolation": interp,
        "motion": motion_to_json(motion),
        "stats": cert.stats.as_dict(),
        "seconds": cert.seconds,
    }


def _finite_or_none(x: float | None) -> float | None:
    if x is None:
        return None
    x = float(x)
    return x if x == x and abs(x) != float("inf") else None


def _check_planar(scene: Any, tolerance: float, clearance: float, clearance_gap: float | None = None):
    from ratmotion.geometry.certify import certify_planar
    from ratmotion.geometry.figures import ObstacleSet, PlanarShape

    motion, interp = scene_motion(scene)
    body = PlanarShape.from_shape(scene.body, name=f"{scene.path}: body")
    obstacles = ObstacleSet.from_shapes(scene.obstacles)
    cert = certify_planar(motion, body, obstacles, tolerance=tolerance, clearance=clearance,
                          clearance_gap=clearance_gap)
    return cert, motion, interp


def _spatial(scene: Any, args: argparse.Namespace) -> tuple[dict, int]:
    """The spatial branch: ``ratmotion.planning.spatial_commands.run_spatial_check``."""
    from ratmotion.planning.spatial_commands import run_spatial_check

    return run_spatial_check(scene, args)


def _print_summary(name: str, payload: dict) -> None:
    """The human-readable result (planar and spatial alike) from the JSON payload.

    The header is ``scene NAME: VERDICT``; a collision found only because of ``--clearance D``
    says "within the clearance D of obstacle k at t (not a contact)"; with ``--clearance`` the
    bracket of the true minimum distance follows (certified lower bound, smallest sampled
    distance as upper bound)."""
    knots, p = payload["motion"]["knots"], payload["motion"]["degree"]
    a, b = float(knots[p]), float(knots[len(knots) - p - 1])
    t_free = payload.get("t_free")
    md = payload.get("min_distance")
    clearance = payload.get("clearance") or 0.0
    bracket = payload.get("distance_bounds")
    verdict = payload["verdict"]
    not_contact = verdict == "collision" and bracket is not None and payload.get("contact") is False
    print(f"scene {name}: {verdict}" + (" (clearance not met, no contact)" if not_contact else ""))
    if verdict == "free":
        bound = "no obstacles" if md is None else f"distance >= {md:.6g}, a certified lower bound"
        print(f"  certified free on [{a:g}, {b:g}] ({bound})")
    elif verdict == "collision":
        prefix = f"certified free on [{a:g}, {t_free:.9g}]" if t_free is not None else "no free prefix"
        if not_contact:
            print(f"  within the clearance {clearance:g} of obstacle {payload['obstacle']} at "
                  f"t = {payload['t_hit']:.9g} (not a contact); {prefix} with clearance {clearance:g}")
        else:
            print(f"  hits obstacle {payload['obstacle']} at t = {payload['t_hit']:.9g}; {prefix}")
    else:
        prefix = f"[{a:g}, {t_free:.9g}]" if t_free is not None else "nothing"
        seen = "unknown" if md is None else f"{md:.3g}"
        print(f"  grazing contact below resolution; certified free: {prefix}; smallest distance seen {seen}")
    if bracket is not None:
        lo, hi = bracket
        t_near = payload.get("t_nearest")
        lo_text = "undecided" if lo is None else f"{lo:.6g}"
        hi_text = "unknown" if hi is None else f"{hi:.6g}"
        where = "" if t_near is None else f" (at t = {t_near:.6g})"
        if payload.get("contact"):
            print(f"  a contact: true minimum distance 0 (obstacle {payload.get('contact_obstacle')} "
                  f"at t = {payload.get('contact_t'):.9g})")
        else:
            print(f"  true minimum distance in [{lo_text}, {hi_text}]: certified lower bound, "
                  f"smallest sampled distance{where} as upper bound")
    s = payload.get("stats", {})
    print(f"  {s.get('hull_tests')} hull tests, {s.get('subdivisions')} subdivisions, "
          f"depth {s.get('max_depth')}, {payload.get('seconds', 0.0) * 1e3:.1f} ms")


def clearance_fields(scene: Any, tolerance: float, clearance: float, verdict: str) -> dict:
    """Payload fields of ``check --clearance D`` (D > 0): ``clearance``, ``contact`` (a
    clearance-0 certified check found a contact; None when the verdict is free),
    ``contact_obstacle``, ``contact_t``, ``distance_bounds`` ``[lower, upper]`` of the true
    minimum distance (:func:`ratmotion.planning.clearance_bracket.clearance_bracket`) and
    ``t_nearest`` (where the upper bound was sampled)."""
    from ratmotion.planning.clearance_bracket import clearance_bracket

    br = clearance_bracket(scene, tolerance)
    return {"clearance": clearance,
            "contact": None if verdict == "free" else br["contact"],
            "contact_obstacle": br["obstacle"], "contact_t": br["t_hit"],
            "distance_bounds": [br["lower"], br["upper"]], "t_nearest": br["t_upper"]}


def run(args: argparse.Namespace) -> int:
    """Run ``check``; returns the exit code."""
    t0 = perf_counter()
    from ratmotion.planning.scene import load_scene, outside_bounds

    try:
        scene = load_scene(args.scene)
        scene.require("body", "motion")
        tolerance = scene.check.tolerance if args.tolerance is None else float(args.tolerance)
        if not (0 < tolerance < 1):
            raise InvalidInputError(f"--tolerance: must satisfy 0 < T < 1, got {tolerance!r}")
        clearance = float(args.clearance)
        if not (clearance >= 0 and clearance != float("inf")):
            raise InvalidInputError(f"--clearance: must be finite and >= 0, got {clearance!r}")
        gap = getattr(args, "clearance_gap", None)
        if gap is not None and not (math.isfinite(gap) and 0 < gap < 1):
            raise InvalidInputError(f"--clearance-gap: must satisfy 0 < G < 1, got {gap!r}")
        if scene.space == "spatial":
            if gap is not None:
                raise InvalidInputError(f"--clearance-gap: planar scenes only ({scene.path} is spatial)")
            payload, code = _spatial(scene, args)
        else:
            cert, motion, interp = _check_planar(scene, tolerance, clearance, gap)
            code = EXIT_CODES[cert.verdict]
            payload = certificate_payload(cert, motion, interp)
        if clearance > 0 and payload["verdict"] in ("free", "collision"):
            payload.update(clearance_fields(scene, tolerance, clearance, payload["verdict"]))
    except RatmotionError as error:
        return emit_errors(args.scene, error, args.json)
    for line in outside_bounds(scene):
        print(f"warning: {line}", file=sys.stderr)
    if args.json:
        out = {"scene": args.scene, "name": scene.name, **payload, "seconds_total": perf_counter() - t0}
        print(json.dumps(out))
        return code
    _print_summary(scene.name, payload)
    return code
