"""``ratmotion interpolate SCENE [-o motion.json] [--png FILE] [--json]``: interpolate the
scene's ``[motion]`` poses and write the motion JSON form (and a picture).

Planar scenes: the scheme of ``[motion] scheme`` with ``closed`` and ``lambda_rule``
(:func:`ratmotion.motions.interpolate.interpolate_poses`; the command has no flags for them,
the scene file holds the scheme options), a picture like Wagner's Figures 2 and 8.  Spatial scenes: the C2
quaternion scheme (:func:`ratmotion.motions.spatial.interpolate_spatial`), spatial motion
JSON, a picture in three orthographic views (obstacles, body positions, trajectory, given
poses).  Invalid input: one ``FILE: field: reason`` line per problem, exit code 2.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from typing import Any

from ratmotion.errors import InvalidInputError, RatmotionError
from ratmotion.cli.command import check_output_path, emit_errors, input_path, subcommand
from ratmotion.cli.media import add_media_options, media_problems, write_media

__all__ = ["add_parser", "run", "body_outline", "obstacle_outlines"]


def add_parser(subparsers: Any) -> argparse.ArgumentParser:
    """Register ``interpolate`` with the top-level parser."""
    p = subcommand(subparsers, "interpolate", run,
                   "interpolate a scene's [motion] poses by a C2 rational motion",
                   "Interpolate the poses of the scene's [motion] section (scheme auto, quartic "
                   "or classical) and write the motion JSON form.")
    p.add_argument("scene", type=input_path, help="scene file (TOML or JSON)")
    p.add_argument("-o", "--output", help="write the motion JSON here (default: stdout)")
    p.add_argument("--png", help="write a picture of the motion (PNG or SVG by suffix; spatial "
                   "scenes: three orthographic views)")
    p.add_argument("--json", action="store_true",
                   help="print {scene, name, interpolation, motion} as one JSON object")
    add_media_options(p)
    p.add_argument("--export", metavar="FILE", help="also write the motion sampled at 201 poses: "
                   "FILE.csv (t and pose columns) or FILE.path (OMPL's printAsMatrix text)")
    return p


def body_outline(scene: Any):
    """Vertices (m, 2) of the scene's planar body outline (a unit square without a body; a
    body of several polygons: the list of their outer rings)."""
    import numpy as np

    body = scene.body
    if body is None:
        return np.array([[-0.3, -0.2], [0.3, -0.2], [0.3, 0.2], [-0.3, 0.2]])
    if body.kind == "circle":
        a = np.linspace(0, 2 * np.pi, 33)[:-1]
        return body.center + body.radius * np.c_[np.cos(a), np.sin(a)]
    if getattr(body, "parts", ()):
        return [np.asarray(p) for p in body.parts]
    return np.asarray(body.polygon)


def obstacle_outlines(scene: Any) -> list:
    """Outlines (m, 2) of the scene's planar obstacles (circles drawn as 64-gons)."""
    import numpy as np

    out = []
    for ob in scene.obstacles:
        if ob.kind == "circle":
            a = np.linspace(0, 2 * np.pi, 65)[:-1]
            out.append(ob.center + ob.radius * np.c_[np.cos(a), np.sin(a)])
        elif ob.polygon is not None:
            out.append(np.asarray(ob.polygon))
    return out


def _draw_spatial(scene: Any, motion: Any, path: str, title: str, n_positions: int = 7) -> None:
    """Three orthographic views of a spatial scene's motion (``pictures.draw_spatial_views``)."""
    import numpy as np

    from ratmotion.planning.scene.convert import scene_solids
    from ratmotion.pictures.drawing import draw_spatial_views

    body, obstacles = scene_solids(scene)
    a, b = motion.t_range
    v = np.asarray(body.mesh.vertices, float)
    Ms = motion.matrices(np.linspace(a, b, n_positions))
    positions = [(v @ M[1:, 1:].T + M[1:, 0], body.mesh.faces) for M in Ms]
    ref = motion.matrices(np.linspace(a, b, 400))[:, 1:, 0]
    poses = scene.motion.poses
    draw_spatial_views([path], obstacles=[o.mesh for o in obstacles], positions=positions,
                       trajectory=ref, poses=poses, title=title)


def _scheme_title(scene: Any, info: dict | None) -> str:
    """The picture title's scheme part: ``quartic``, ``quartic, closed``, ``motion file``."""
    if not info:
        return "motion file"
    return info["scheme"] + (", closed" if scene.motion.closed else "")


def run(args: argparse.Namespace) -> int:
    """Run ``interpolate``; returns the exit code."""
    try:
        return _run(args)
    except RatmotionError as error:
        return emit_errors(args.scene, error, False)


def _run(args: argparse.Namespace) -> int:
    from ratmotion.motions.motion_json import dumps_motion, motion_to_json
    from ratmotion.planning.scene.loader import load_scene
    from ratmotion.planning.spaces import space_of

    for flag, path in (("-o", args.output), ("--png", args.png), ("--export", getattr(args, "export", None))):
        check_output_path(flag, path)
    problems = media_problems(args)
    if args.png and os.path.splitext(args.png)[1].lower() not in (".png", ".svg"):
        problems.append(f"--png: {args.png!r}: expected a file name ending in .png or .svg")
    if problems:
        raise InvalidInputError(*problems)
    scene = load_scene(args.scene)
    scene.require("motion")
    problems = media_problems(args, scene)
    if problems:
        raise InvalidInputError(*problems)
    space = space_of(scene)
    motion, info = space.scene_motion(scene)
    write_media(args, scene, motion)
    if getattr(args, "export", None):  # (planning.tasks.trajectory: samples as CSV or OMPL text)
        from ratmotion.planning.tasks.trajectory import export_trajectory

        export_trajectory(args.export, motion)
    if args.output:
        from pathlib import Path

        try:
            Path(args.output).write_text(dumps_motion(motion, indent=1) + "\n", encoding="utf-8")
        except OSError as exc:
            raise InvalidInputError(f"-o: cannot write {args.output} ({exc.strerror or exc})") from None
    if args.png and space.planar:
        from ratmotion.pictures.drawing import draw_planar_motion

        poses = scene.motion.poses if scene.motion.poses is not None else None
        draw_planar_motion(motion, body_outline(scene), [args.png], poses=poses,
                           obstacles=list(scene.obstacles),  # scene shapes: holes drawn open
                           title=f"{scene.name}: {_scheme_title(scene, info)}")
    elif args.png:
        scheme = info.get("scheme", "C2 quaternion") if info else "motion file"
        _draw_spatial(scene, motion, args.png, f"{scene.name}: spatial motion ({scheme})")
    if args.json:
        print(json.dumps({"scene": args.scene, "name": scene.name, "interpolation": info,
                          "motion": motion_to_json(motion)}))
    elif not args.output:
        print(dumps_motion(motion, indent=1))
    if info and info.get("fallback_reason") and "requested" in info:
        print(f"{args.scene}: scheme {info['requested']} used {info['scheme']}: "
              f"{info['fallback_reason']}", file=sys.stderr)
    return 0
