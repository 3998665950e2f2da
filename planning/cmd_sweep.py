"""``ratmotion sweep SCENE [--rel-gap G] [--json] [--png FILE] [--svg FILE] [--stl F] [--glb F]``:
swept area (planar) or volume (spatial).

Prints the lower and upper bound of the area swept by the scene's body under its motion and
their relative gap; draws Wagner's Figure 3 (positions, control structure, hulls at levels 0,
1, 2, the two bounds) with ``--png`` / ``--svg``.  ``--json`` prints only
``{scene, name, measure: "area", lower, upper, gap, regions: {lower, upper} (GeoJSON),
seconds, seconds_total}``.  Exit 0 when gap <= rel-gap, 2 on invalid input, 3 when the
refinement stops first (the bounds are still reported and still valid); then one line on
stderr says why: the refinement limit, the subdivision depth limit, or the rounding margins
(which grow with the coordinates' size relative to the figure) leaving a gap close to or
above the requested one, with the gap reached and the part that the margins alone cause.

Spatial scenes are handed to ``ratmotion.planning.spatial_commands.run_spatial_sweep(scene,
args)``, which returns the JSON fields (``measure = "volume"``, ``regions = None``) and the exit
code, and writes the pictures itself.
"""

from __future__ import annotations

import argparse
import json
import sys
from time import perf_counter
from typing import Any

from ratmotion.motions.errors import InvalidInputError, RatmotionError
from ratmotion.planning.cmd_check import emit_errors, scene_motion

__all__ = ["add_parser", "run", "picture_data"]


def add_parser(subparsers: Any) -> argparse.ArgumentParser:
    """Register ``sweep`` with the top-level parser."""
    p = subparsers.add_parser(
        "sweep",
        help="two-sided bound on the area swept by a scene's body",
        description=(
            "Lower and upper bound of the area swept by the scene's [body] under its [motion], "
            "refined until (upper - lower) / upper <= --rel-gap. Exit code 0 converged, "
            "2 invalid input, 3 stopped first (refinement limit, or the rounding margins make "
            "the requested gap unreachable; the bounds are still valid)."
        ),
    )
    p.add_argument("scene", metavar="SCENE", help="scene file (TOML or JSON)")
    p.add_argument("--rel-gap", type=float, default=0.01, dest="rel_gap",
                   help="requested relative gap (upper - lower) / upper (default 0.01)")
    p.add_argument("--json", action="store_true", help="print one JSON object on stdout")
    p.add_argument("--png", metavar="FILE", default=None, help="write the picture as PNG")
    p.add_argument("--svg", metavar="FILE", default=None, help="write the picture as SVG")
    p.add_argument("--stl", metavar="FILE", default=None,
                   help="spatial scenes: write the outer swept-volume bound as STL")
    p.add_argument("--glb", metavar="FILE", default=None,
                   help="spatial scenes: write the outer swept-volume bound as GLB")
    p.set_defaults(run=run)
    return p


def picture_data(motion: Any, body: Any, obstacles: Any, sweep: Any, *, n_positions: int = 7) -> dict:
    """Geometries for :func:`ratmotion.planning.pictures.draw_sweep`: obstacles (circles as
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


def run(args: argparse.Namespace) -> int:
    """Run ``sweep``; returns the exit code."""
    t0 = perf_counter()
    import shapely

    from ratmotion.planning.scene import load_scene, outside_bounds

    try:
        scene = load_scene(args.scene)
        scene.require("body", "motion")
        rel_gap = float(args.rel_gap)
        if not (0 < rel_gap < 1):
            raise InvalidInputError(f"--rel-gap: must satisfy 0 < G < 1, got {rel_gap!r}")
        if scene.space != "spatial" and (args.stl or args.glb):
            raise InvalidInputError("--stl/--glb: meshes of the swept volume exist for spatial scenes only")
        if scene.space == "spatial":
            from ratmotion.planning.spatial_commands import run_spatial_sweep

            payload, code = run_spatial_sweep(scene, args)
            stop = None if code == 0 else {"stopped": "pieces", "gap": payload.get("gap")}
        else:
            from ratmotion.geometry.figures import PlanarShape
            from ratmotion.geometry.sweep import swept_area

            motion, _ = scene_motion(scene)
            body = PlanarShape.from_shape(scene.body, name=f"{scene.path}: body")
            res = swept_area(motion, body, rel_gap)
            code = 0 if res.converged else 3
            payload = {
                "measure": "area",
                "lower": res.lower,
                "upper": res.upper,
                "gap": res.gap,
                "regions": {
                    "lower": json.loads(shapely.to_geojson(res.lower_region)),
                    "upper": json.loads(shapely.to_geojson(res.upper_region)),
                },
                "seconds": res.seconds,
            }
            stop = None if res.converged else {"stopped": res.stop_reason, "margin": res.margin,
                                                "margin_gap": res.margin_gap, "gap": res.gap}
            if args.png or args.svg:
                from ratmotion.planning.pictures import draw_sweep

                obstacles = [PlanarShape.from_shape(s) for s in scene.obstacles]
                data = picture_data(motion, body, obstacles, res)
                draw_sweep([args.png, args.svg],
                           title=f"{scene.name}: swept area {res.lower:.6g} .. {res.upper:.6g}", **data)
    except RatmotionError as error:
        return emit_errors(args.scene, error, args.json)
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


def _stop_message(stop: dict) -> str:
    """Why the refinement stopped before reaching the requested gap."""
    reason = stop.get("stopped")
    gap = stop.get("gap")
    reached = f"reached gap {gap:.3g}" if isinstance(gap, (int, float)) else "gap not reached"
    if reason == "rounding":
        return (f"requested gap unreachable: the rounding margins alone give a gap of "
                f"{stop['margin_gap']:.3g} (margin {stop['margin']:.3g} in scene units; {reached})")
    if reason == "depth":
        return f"subdivision depth limit reached ({reached})"
    return f"refinement limit reached ({reached})"
