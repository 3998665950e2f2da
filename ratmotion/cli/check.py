"""``ratmotion check SCENE [--tolerance T] [--clearance D] [--clearance-gap G] [--time-limit S] [--json]``: certified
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

The check itself is :func:`ratmotion.planning.tasks.results.check_scene` (planar scenes:
:func:`ratmotion.geometry.certify.certify_planar`, spatial ones
:func:`ratmotion.geometry.certify3d.certify_spatial`); this module prints its result.
"""

from __future__ import annotations

import argparse
import json
import sys
from time import perf_counter
from typing import Any

from ratmotion.errors import InvalidInputError, RatmotionError
from ratmotion.cli.command import (check_output_path, emit_errors, file_prefixed, scene_argument,
                                   subcommand)
from ratmotion.cli.media import add_media_options, media_problems, write_media
from ratmotion.planning.tasks.results import (
    EXIT_CODES,
    certificate_payload,
    check_scene,
    clearance_fields,
    scene_motion,
)

# the shared names are re-exported: scene_motion, emit_errors, file_prefixed,
# certificate_payload, clearance_fields and EXIT_CODES live in results and command
__all__ = ["add_parser", "run", "scene_motion", "emit_errors", "file_prefixed", "certificate_payload",
           "clearance_fields", "EXIT_CODES"]


def add_parser(subparsers: Any) -> argparse.ArgumentParser:
    """Register ``check`` with the top-level parser."""
    p = subcommand(subparsers, "check", run, "certified collision check of a scene's motion",
                   "Certified collision check of the scene's [motion] for its [body] against its "
                   "[[obstacles]] (control-structure hulls, subdivision, exact witnesses). "
                   "Exit code 0 free, 1 collision, 2 invalid input, 3 undecided.")
    scene_argument(p)
    p.add_argument("--tolerance", type=float, default=None,
                   help="allowed t_hit - t_free as a fraction of the range (default: [check] tolerance)")
    p.add_argument("--clearance", type=float, default=0.0,
                   help="prove at least this distance to every obstacle (default 0)")
    p.add_argument("--clearance-gap", type=float, default=None, metavar="G",
                   help="planar: refine the certified clearance bound of a free motion to within the "
                        "fraction G of the true clearance (0 < G < 1; default: the unrefined bound)")
    p.add_argument("--time-limit", type=float, default=None, dest="time_limit", metavar="S",
                   help="time budget in seconds (default 30); past it the verdict is undecided with "
                        "the prefix certified so far (exit code 3)")
    p.add_argument("--json", action="store_true", help="print one JSON object on stdout")
    p.add_argument("--png", metavar="FILE", default=None,
                   help="write a picture of the result: the motion among the obstacles and, for a "
                        "collision, the body at t_free and t_hit, the contact and the obstacle hit")
    p.add_argument("--svg", metavar="FILE", default=None, help="the same picture as SVG")
    add_media_options(p)
    return p


def _pictures(args: argparse.Namespace, scene: Any, result: Any) -> None:
    """The pictures, animations and 3-D view that ``args`` ask for, of a check's result."""
    if args.png or args.svg:
        from ratmotion.pictures.task_pictures import draw_check

        draw_check([args.png, args.svg], scene, result)
    write_media(args, scene, result.motion, result=result, witness=result)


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
        print(f"  not decided (a grazing contact below resolution, or the time budget ran out); "
              f"certified free: {prefix}; smallest distance seen {seen}")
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


def run(args: argparse.Namespace) -> int:
    """Run ``check``; returns the exit code."""
    t0 = perf_counter()
    from ratmotion.planning.scene.loader import load_scene, outside_bounds

    given = {"tolerance": args.tolerance, "clearance": args.clearance,
             "clearance_gap": getattr(args, "clearance_gap", None),
             "time_limit": getattr(args, "time_limit", None)}
    try:
        problems = media_problems(args)
        for flag, suffix in (("png", ".png"), ("svg", ".svg")):
            path = getattr(args, flag, None)
            check_output_path(f"--{flag}", path)
            if path is not None and not path.lower().endswith(suffix):
                problems.append(f"--{flag}: {path!r}: expected a file name ending in {suffix}")
        if problems:
            raise InvalidInputError(*problems)
        scene = load_scene(args.scene)
        problems = media_problems(args, scene)
        if problems:
            raise InvalidInputError(*problems)
        result = check_scene(scene, **given)
        payload = result.payload()
        _pictures(args, scene, result)
    except RatmotionError as error:
        return emit_errors(args.scene, error, args.json,
                           flags=[k for k, v in given.items() if v is not None])
    for line in outside_bounds(scene):
        print(f"warning: {line}", file=sys.stderr)
    if args.json:
        out = {"scene": args.scene, "name": scene.name, **payload, "seconds_total": perf_counter() - t0}
        print(json.dumps(out))
        return result.exit_code
    _print_summary(scene.name, payload)
    return result.exit_code
