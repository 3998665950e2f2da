"""``ratmotion sweep SCENE [--rel-gap G] [--json] [--png FILE] [--svg FILE]``: swept area.

Prints the lower and upper bound of the area swept by the scene's body under its motion and
their relative gap; draws Wagner's Figure 3 (positions, control structure, hulls at levels 0,
1, 2, the two bounds) with ``--png`` / ``--svg``.  ``--json`` prints only
``{scene, name, measure: "area", lower, upper, gap, regions: {lower, upper} (GeoJSON),
seconds, seconds_total}``.  Exit 0 when gap <= rel-gap, 2 on invalid input, 3 when the
refinement limit stops first (the bounds are still reported).

Spatial scenes are handed to ``ratmotion.geometry.sweep3d.sweep_scene(scene, rel_gap=)``,
which returns an object with ``lower, upper, gap, converged, seconds`` and ``measure``.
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
            "2 invalid input, 3 refinement limit reached first."
        ),
    )
    p.add_argument("scene", metavar="SCENE", help="scene file (TOML or JSON)")
    p.add_argument("--rel-gap", type=float, default=0.01, dest="rel_gap",
                   help="requested relative gap (upper - lower) / upper (default 0.01)")
    p.add_argument("--json", action="store_true", help="print one JSON object on stdout")
    p.add_argument("--png", metavar="FILE", default=None, help="write the picture as PNG")
    p.add_argument("--svg", metavar="FILE", default=None, help="write the picture as SVG")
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
        if scene.space == "spatial":
            try:
                from ratmotion.geometry import sweep3d
            except ImportError:
                raise InvalidInputError(
                    f"{scene.path}: space: spatial scenes are not supported by this version") from None
            res = sweep3d.sweep_scene(scene, rel_gap=rel_gap)
            measure, regions, pictures = getattr(res, "measure", "volume"), None, None
        else:
            from ratmotion.geometry.figures import PlanarShape
            from ratmotion.geometry.sweep import swept_area

            motion, _ = scene_motion(scene)
            body = PlanarShape.from_shape(scene.body, name=f"{scene.path}: body")
            res = swept_area(motion, body, rel_gap)
            measure = "area"
            regions = {
                "lower": json.loads(shapely.to_geojson(res.lower_region)),
                "upper": json.loads(shapely.to_geojson(res.upper_region)),
            }
            pictures = (motion, body)
    except RatmotionError as error:
        return emit_errors(args.scene, error, args.json)
    for line in outside_bounds(scene):
        print(f"warning: {line}", file=sys.stderr)
    if (args.png or args.svg) and pictures is not None:
        from ratmotion.geometry.figures import PlanarShape
        from ratmotion.planning.pictures import draw_sweep

        obstacles = [PlanarShape.from_shape(s) for s in scene.obstacles]
        data = picture_data(*pictures, obstacles, res)
        draw_sweep([args.png, args.svg], title=f"{scene.name}: swept area {res.lower:.6g} .. {res.upper:.6g}", **data)
    code = 0 if res.converged else 3
    if args.json:
        print(json.dumps({
            "scene": args.scene,
            "name": scene.name,
            "measure": measure,
            "lower": res.lower,
            "upper": res.upper,
            "gap": res.gap,
            "regions": regions,
            "seconds": res.seconds,
            "seconds_total": perf_counter() - t0,
        }))
        return code
    state = "converged" if res.converged else "refinement limit reached"
    print(f"{scene.name}: swept {measure} in [{res.lower:.8g}, {res.upper:.8g}], "
          f"gap {res.gap:.3%} ({state}; requested {rel_gap:.3%})")
    print(f"  {res.seconds * 1e3:.1f} ms")
    return code
