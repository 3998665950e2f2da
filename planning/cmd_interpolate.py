"""``ratmotion interpolate SCENE [-o motion.json] [--png FILE] [--json]``: interpolate the
scene's ``[motion]`` poses and write the motion JSON form (and a picture)."""

from __future__ import annotations

import argparse
import json
import sys
from typing import Any

__all__ = ["add_parser", "run", "body_outline", "obstacle_outlines"]


def add_parser(subparsers: Any) -> argparse.ArgumentParser:
    p = subparsers.add_parser(
        "interpolate",
        help="interpolate a scene's [motion] poses by a C2 rational motion",
        description="Interpolate the poses of the scene's [motion] section (scheme auto, "
        "quartic or classical) and write the motion JSON form.",
    )
    p.add_argument("scene", help="scene file (TOML or JSON)")
    p.add_argument("-o", "--output", help="write the motion JSON here (default: stdout)")
    p.add_argument("--png", help="write a picture of the motion (PNG or SVG by suffix)")
    p.add_argument("--json", action="store_true",
                   help="print {scene, name, interpolation, motion} as one JSON object")
    p.set_defaults(run=run)
    return p


def body_outline(scene: Any):
    """Vertices (m, 2) of the scene's planar body outline (a unit square without a body)."""
    import numpy as np

    body = scene.body
    if body is None:
        return np.array([[-0.3, -0.2], [0.3, -0.2], [0.3, 0.2], [-0.3, 0.2]])
    if body.kind == "circle":
        a = np.linspace(0, 2 * np.pi, 33)[:-1]
        return body.center + body.radius * np.c_[np.cos(a), np.sin(a)]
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


def run(args: argparse.Namespace) -> int:
    from ratmotion.motions.motion_json import dumps_motion, motion_to_json
    from ratmotion.planning.cmd_check import scene_motion
    from ratmotion.planning.scene import load_scene

    scene = load_scene(args.scene)
    scene.require("motion")
    if scene.space != "planar" and args.png:
        print(f"{args.scene}: --png: pictures of spatial motions are drawn by 'sweep --png'",
              file=sys.stderr)
    motion, info = scene_motion(scene)
    if args.output:
        from pathlib import Path

        from ratmotion.motions.errors import InvalidInputError

        try:
            Path(args.output).parent.mkdir(parents=True, exist_ok=True)
            Path(args.output).write_text(dumps_motion(motion, indent=1) + "\n", encoding="utf-8")
        except OSError as exc:
            raise InvalidInputError(f"-o: cannot write {args.output} ({exc.strerror or exc})") from None
    if args.png and scene.space == "planar":
        from ratmotion.planning.pictures import draw_planar_motion

        poses = scene.motion.poses if scene.motion.poses is not None else None
        draw_planar_motion(motion, body_outline(scene), [args.png], poses=poses,
                           obstacles=obstacle_outlines(scene),
                           title=f"{scene.name}: {info['scheme'] if info else 'motion file'}")
    if args.json:
        print(json.dumps({"scene": args.scene, "name": scene.name, "interpolation": info,
                          "motion": motion_to_json(motion)}))
    elif not args.output:
        print(dumps_motion(motion, indent=1))
    if info and info.get("fallback_reason"):
        print(f"{args.scene}: scheme {info['requested']} used {info['scheme']}: "
              f"{info['fallback_reason']}", file=sys.stderr)
    return 0
