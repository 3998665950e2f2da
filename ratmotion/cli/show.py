"""``ratmotion show MOTION.json --png FILE [--weights] [--centres]``: draw a motion (positions
of a figure, trajectories, control structure, like Wagner's Figures 2 and 8; with
``--weights`` the weight positions F_i = E_i + E_{i+1} and weight points of Figure 2, with
``--centres`` the rotation centres of the drawn positions, eq. 4)."""

from __future__ import annotations

import argparse
from typing import Any

from ratmotion.cli.command import subcommand

__all__ = ["add_parser", "run", "MAX_POSITIONS"]

#: The most positions ``--positions`` draws (each is a polygon of the picture).
MAX_POSITIONS = 2000


def add_parser(subparsers: Any) -> argparse.ArgumentParser:
    """Register ``show`` with the top-level parser."""
    p = subcommand(subparsers, "show", run, "draw a planar motion JSON file",
                   "Draw the positions of a figure moved by the motion, the trajectories of its "
                   "vertices and of the reference point, and the control structure.")
    p.add_argument("motion", help="motion JSON file (format ratmotion-motion/1)")
    p.add_argument("--png", required=True, help="output picture (PNG or SVG by suffix)")
    p.add_argument("--scene", help="take the figure and obstacles from this scene")
    p.add_argument("--positions", type=int, default=9, help="number of drawn positions (default 9)")
    p.add_argument("--weights", action="store_true",
                   help="also draw the weight positions F_i = E_i + E_{i+1} of the figure and the weight "
                   "points of the reference point (Wagner, Figure 2)")
    p.add_argument("--centres", action="store_true",
                   help="also draw the rotation centre of every drawn position (Wagner, eq. 4)")
    return p


def run(args: argparse.Namespace) -> int:
    """Run ``show``; returns the exit code."""
    from pathlib import Path

    import numpy as np

    from ratmotion.cli.command import check_output_path
    from ratmotion.errors import InvalidInputError
    from ratmotion.motions.motion_json import read_motion
    from ratmotion.motions.planar import PlanarMotion
    from ratmotion.pictures.drawing import PICTURE_SUFFIXES, draw_planar_motion

    check_output_path("--png", args.png)
    suffix = Path(args.png).suffix.lower()
    if suffix not in PICTURE_SUFFIXES:  # refused before any work, naming the option
        raise InvalidInputError(f"--png: {args.png}: unknown picture format {suffix!r} (expected "
                                f"{', '.join(PICTURE_SUFFIXES)})")
    if args.scene is not None and not args.scene.strip():  # not taken for "no --scene"
        raise InvalidInputError("--scene: empty path")
    motion = read_motion(args.motion)
    if not isinstance(motion, PlanarMotion):
        raise InvalidInputError(f"{args.motion}: show draws planar motions; use 'sweep --png' for spatial ones")
    if not 2 <= args.positions <= MAX_POSITIONS:
        raise InvalidInputError(f"--positions: must be between 2 and {MAX_POSITIONS}, got "
                                f"{args.positions}")
    figure = np.array([[-0.3, -0.2], [0.3, -0.2], [0.3, 0.2], [-0.3, 0.2]])
    obstacles = None
    if args.scene is not None:
        from ratmotion.cli.interpolate import body_outline
        from ratmotion.planning.scene.loader import load_scene
        from ratmotion.planning.spaces import space_of

        scene = load_scene(args.scene)
        space = space_of(scene)
        if not space.planar:
            raise InvalidInputError(f"--scene: {args.scene}: a {space.name} scene (show draws "
                                    "planar motions among planar scenes)")
        # the scene's own shapes: polygons keep their holes (drawn open)
        figure, obstacles = body_outline(scene), list(scene.obstacles)
    else:
        # scale the default figure to the motion's extent
        a, b = motion.t_range
        xy = motion.matrices(np.linspace(a, b, 200))[:, 1:, 0]
        ext = float(np.ptp(xy, axis=0).max()) or 1.0
        figure = figure * (ext / 10.0)
    extra = None
    if args.weights or args.centres:
        from ratmotion.pictures.drawing import draw_weight_positions

        a, b = motion.t_range
        centres = np.linspace(a, b, args.positions) if args.centres else None
        fig_pts = figure if args.weights else np.zeros((0, 2))

        def extra(ax):
            if args.weights:
                draw_weight_positions(ax, motion, fig_pts, centres_at=centres)
            else:
                from ratmotion.motions.planar import pose_rotation_centre

                c = pose_rotation_centre(motion.poses(centres))
                c = c[np.all(np.isfinite(c), axis=1)]
                ax.plot(c[:, 0], c[:, 1], "x", color="tab:orange", ms=6, label="rotation centres")

    title = (f"{Path(args.motion).name}: planar motion, degree {motion.degree}, "
             f"{motion.control.shape[0]} control positions")
    draw_planar_motion(motion, figure, [args.png], n_positions=args.positions, obstacles=obstacles,
                       extra=extra, title=title)
    return 0
