"""``ratmotion sweep SCENE [--rel-gap G] [--time-limit S] [--json] [--png FILE] [--svg FILE] [--stl F] [--glb F]``:
swept area (planar) or volume (spatial).

Prints the lower and upper bound of the area swept by the scene's body under its motion and
their relative gap; draws Wagner's Figure 3 (positions, control structure, hulls at levels 0,
1, 2, the two bounds) with ``--png`` / ``--svg``.  ``--json`` prints only
``{scene, name, measure: "area", lower, upper, gap, regions: {lower, upper} (GeoJSON),
seconds, seconds_total}``.  Exit 0 when gap <= rel-gap, 2 on invalid input, 3 when the
refinement stops first (the bounds are still reported and still valid); then one line on
stderr says why: the refinement limit, the subdivision depth limit, the time budget
(``--time-limit``), or the rounding margins
(which grow with the coordinates' size relative to the figure) leaving a gap close to or
above the requested one, with the gap reached and the part that the margins alone cause;
spatial scenes: the sweep's own sentence (level, hulls, positions, seconds and the limit or
time budget that stopped it, :attr:`~ratmotion.geometry.sweep3d.SweptVolume.reason`).

The sweep itself is :func:`ratmotion.planning.tasks.results.sweep_scene`; spatial scenes
(``measure = "volume"``, ``regions = None``) write their meshes and pictures with
:func:`ratmotion.cli.spatial_output.write_spatial_sweep`.
"""

from __future__ import annotations

import argparse
import json
import sys
from time import perf_counter
from typing import Any

from ratmotion.errors import InvalidInputError, RatmotionError
from ratmotion.cli.command import check_output_path, emit_errors, scene_argument, subcommand
from ratmotion.cli.media import add_media_options, media_problems, write_media

__all__ = ["add_parser", "run", "picture_data"]


def add_parser(subparsers: Any) -> argparse.ArgumentParser:
    """Register ``sweep`` with the top-level parser."""
    p = subcommand(subparsers, "sweep", run, "two-sided bound on the area (planar) or volume (spatial) swept by a scene's body",
                   "Lower and upper bound of the area (planar) or volume (spatial) swept by the "
                   "scene's [body] under its [motion], refined until (upper - lower) / upper <= "
                   "--rel-gap. Exit code 0 converged, 2 invalid input, 3 stopped first (a "
                   "refinement limit or the time budget (--time-limit), or the rounding margins "
                   "make the requested gap unreachable; the bounds are still valid).")
    scene_argument(p)
    p.add_argument("--rel-gap", type=float, default=0.01, dest="rel_gap",
                   help="requested relative gap (upper - lower) / upper (default 0.01)")
    p.add_argument("--time-limit", type=float, default=None, dest="time_limit", metavar="S",
                   help="time budget in seconds (default: 30 planar, 25 spatial); past it the "
                        "bounds reached so far are reported (exit code 3)")
    p.add_argument("--json", action="store_true", help="print one JSON object on stdout")
    p.add_argument("--png", metavar="FILE", default=None, help="write the picture as PNG")
    p.add_argument("--svg", metavar="FILE", default=None, help="write the picture as SVG")
    p.add_argument("--stl", metavar="FILE", default=None,
                   help="spatial scenes: write the outer swept-volume bound as STL")
    add_media_options(p)
    p.add_argument("--glb", metavar="FILE", default=None,
                   help="spatial scenes: write the outer swept-volume bound as GLB")
    return p


def picture_data(motion: Any, body: Any, obstacles: Any, sweep: Any, *, n_positions: int = 7) -> dict:
    """Geometries for :func:`ratmotion.pictures.drawing.draw_sweep`: obstacles (circles as
    fine polygons), figure positions, control structure and hulls at levels 0, 1, 2."""
    import numpy as np

    from ratmotion.geometry.figures import place_shape
    from ratmotion.geometry.sweep import hull_levels

    a, b = motion.t_range
    t = np.linspace(a, b, n_positions)
    sides = 64 if body.is_circle else None
    positions, _ = place_shape(body, motion.matrices(t), sides=sides)
    _, ctrl = motion.with_positive_weights().bezier_segments()
    E = ctrl.reshape(-1, 3, 3)
    control, _ = place_shape(body, E / E[:, :1, :1], sides=sides)
    return {
        "obstacles": [s.region(kind="inner", sides=128) for s in obstacles],
        "positions": list(positions),
        "control_positions": list(control),
        "hulls_by_level": hull_levels(motion, body, (0, 1, 2)),
        "lower_region": sweep.lower_region,
        "upper_region": sweep.upper_region,
    }


def _payload(sweep: Any) -> dict:
    """The ``sweep --json`` fields of a sweep, without ``scene``, ``name``, ``seconds_total``
    (planar: the two regions as GeoJSON)."""
    res = sweep.result
    regions = None
    if sweep.measure == "area":
        import shapely

        regions = {"lower": json.loads(shapely.to_geojson(res.lower_region)),
                   "upper": json.loads(shapely.to_geojson(res.upper_region))}
    return {"measure": sweep.measure, "lower": res.lower, "upper": res.upper, "gap": res.gap,
            "regions": regions, "seconds": res.seconds}


def run(args: argparse.Namespace) -> int:
    """Run ``sweep``; returns the exit code."""
    t0 = perf_counter()
    from ratmotion.planning.tasks.results import require_rel_gap, sweep_scene
    from ratmotion.planning.scene.loader import load_scene, outside_bounds

    from ratmotion.planning.spaces import space_of

    time_limit = getattr(args, "time_limit", None)
    try:
        for flag, path in (("--png", args.png), ("--svg", args.svg), ("--stl", args.stl), ("--glb", args.glb)):
            check_output_path(flag, path)
        _check_picture_suffixes({"--png": args.png, "--svg": args.svg})
        problems = media_problems(args)
        if problems:
            raise InvalidInputError(*problems)
        scene = load_scene(args.scene)
        problems = media_problems(args, scene)
        if problems:
            raise InvalidInputError(*problems)
        scene.require("body", "motion")
        rel_gap = require_rel_gap(args.rel_gap)
        space = space_of(scene)
        if space.planar and (args.stl or args.glb):
            raise InvalidInputError("--stl/--glb: meshes of the swept volume exist for spatial scenes only")
        sweep = sweep_scene(scene, rel_gap, time_limit=time_limit)
        res = sweep.result
        if not space.planar:
            from ratmotion.cli.spatial_output import write_spatial_sweep

            write_spatial_sweep(scene, sweep, stl=args.stl, glb=args.glb, png=args.png, svg=args.svg)
        elif args.png or args.svg:
            from ratmotion.geometry.figures import PlanarShape
            from ratmotion.pictures.drawing import draw_sweep

            obstacles = [PlanarShape.from_shape(s) for s in scene.obstacles]
            data = picture_data(sweep.motion, sweep.body, obstacles, res)
            draw_sweep([args.png, args.svg],
                       title=f"{scene.name}: swept area {res.lower:.6g} .. {res.upper:.6g}", **data)
        write_media(args, scene, sweep.motion, swept=None if space.planar else res)
        payload = _payload(sweep)
    except RatmotionError as error:
        return emit_errors(args.scene, error, args.json,
                           flags=["rel_gap"] + (["time_limit"] if time_limit is not None else []))
    code, stop = sweep.exit_code, sweep.stop
    for line in outside_bounds(scene):
        print(f"warning: {line}", file=sys.stderr)
    if code == 3 and stop is not None:
        print(f"{args.scene}: stopped: {_stop_message(stop)}; the bounds are still valid", file=sys.stderr)
    if args.json:
        print(json.dumps({"scene": args.scene, "name": scene.name, **payload,
                          "seconds_total": perf_counter() - t0}))
        return code
    state = "converged" if code == 0 or stop is None else _stop_message(stop)
    print(f"{scene.name}: swept {payload['measure']} in [{payload['lower']:.8g}, {payload['upper']:.8g}], "
          f"gap {payload['gap']:.3%} ({state}; requested {rel_gap:.3%})")
    print(f"  {payload['seconds'] * 1e3:.1f} ms")
    return code


def _check_picture_suffixes(paths: dict[str, str | None]) -> None:
    """Refuse, before any work, a picture path (option -> path, None: not given) whose
    suffix names no picture format (InvalidInputError naming the option)."""
    given = {flag: path for flag, path in paths.items() if path is not None}
    if not given:
        return
    import os

    from ratmotion.pictures.drawing import PICTURE_SUFFIXES

    for flag, path in given.items():
        suffix = os.path.splitext(path)[1].lower()
        if suffix not in PICTURE_SUFFIXES:
            raise InvalidInputError(f"{flag}: {path}: unknown picture format {suffix!r} "
                                    f"(expected {', '.join(PICTURE_SUFFIXES)})")


def _stop_message(stop: dict) -> str:
    """Why the refinement stopped before reaching the requested gap."""
    if stop.get("reason"):
        return stop["reason"]
    reason = stop.get("stopped")
    gap = stop.get("gap")
    reached = f"reached gap {gap:.3g}" if isinstance(gap, (int, float)) else "gap not reached"
    if reason == "rounding":
        return (f"requested gap unreachable: the rounding margins alone give a gap of "
                f"{stop['margin_gap']:.3g} (margin {stop['margin']:.3g} in scene units; {reached})")
    if reason == "depth":
        return f"subdivision depth limit reached ({reached})"
    if reason == "time":
        return f"time budget reached ({reached}; raise it with --time-limit)"
    return f"refinement limit reached ({reached})"
