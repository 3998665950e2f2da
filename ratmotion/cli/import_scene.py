"""``ratmotion import FILE.cfg|FILE.scene -o SCENE.toml``: convert an OMPL.app problem or a
MoveIt planning scene into a scene.

A ``.scene`` file (MoveIt's planning-scene text, :mod:`ratmotion.planning.scene.moveit`,
grammar in ``docs/moveit_scene.md``) becomes a spatial scene with one obstacle per shape and
the body of ``--body`` (default ``sphere:0.05``); mesh shapes are written as OBJ files next to
the output.

The robot is placed as OMPL.app places it (Collada up axis as Assimp reads it, the robot
shifted by the mean of its vertices, out of plane component zeroed in 2-D).  Planar problems
become polygon scenes (the x-y plane of that frame projected: the files' x-z plane for
OMPL.app's Z_UP files); spatial problems keep the Collada meshes (paths relative to the
written scene, with a ``pose`` for the frame change and the shift).  See
:mod:`ratmotion.planning.scene.omplapp`.  Exit codes: 0 written, 2 invalid input (one line per
problem on stderr).
"""

from __future__ import annotations

import argparse
import sys
from typing import Any

from ratmotion.errors import InvalidInputError, RatmotionError
from ratmotion.cli.command import check_output_path, subcommand

__all__ = ["add_parser", "run"]


#: The ``--help`` description (argparse reflows it).
_DESCRIPTION = """
    Convert an OMPL.app problem file (.cfg with Collada .dae robot and world) into a
    ratmotion scene with a [plan] section, placing the robot as OMPL.app does (Collada up
    axis as Assimp reads it, robot shifted by the mean of its vertices). Planar problems:
    the x-y plane of that frame (x-z of Z_UP files) is projected into polygons. Spatial
    problems: the meshes are referenced with a pose. Only [problem] is read. A MoveIt .scene
    file becomes a spatial scene with one obstacle per shape (box, sphere, cylinder, mesh;
    cones and planes are refused) and the body of --body. Exit code 0 written, 2 invalid
    input.
"""


def add_parser(subparsers: Any) -> argparse.ArgumentParser:
    """Register ``import`` with the top-level parser."""
    p = subcommand(subparsers, "import", run,
                   "convert an OMPL.app problem (.cfg + .dae meshes) into a scene file",
                   _DESCRIPTION)
    p.add_argument("cfg", metavar="FILE.cfg", help="OMPL.app problem file, or a MoveIt .scene file")
    p.add_argument("--body", metavar="SPEC", default=None,
                   help="for a .scene file: the moving body, box:LX,LY,LZ, sphere:R, cylinder:R,H, "
                        "capsule:R,H or mesh:PATH (default sphere:0.05)")
    p.add_argument("-o", "--out", metavar="SCENE.toml", required=True, help="scene file to write")
    return p


def run(args: argparse.Namespace) -> int:
    """Run ``import``; returns the exit code."""
    from ratmotion.planning.scene.omplapp import import_cfg

    import os

    try:
        check_output_path("-o", args.out)
        if os.path.splitext(args.out)[1].lower() == ".json":  # the scene loader reads it as JSON
            raise InvalidInputError(f"-o: {args.out}: import writes TOML; name the scene file "
                                    "*.toml (a .json scene file is read as JSON)")
        if not args.cfg.strip():
            raise InvalidInputError("FILE.cfg: empty path")
        if os.path.isdir(args.cfg):
            raise InvalidInputError(f"{args.cfg}: a folder, not an OMPL.app problem file")
        if args.cfg.lower().endswith(".scene"):
            from ratmotion.planning.scene.moveit import DEFAULT_BODY, import_moveit

            scene = import_moveit(args.cfg, args.out,  # an empty --body is refused, not the default
                                  body=DEFAULT_BODY if args.body is None else args.body)
        elif args.body is not None:
            raise InvalidInputError("--body: only for a MoveIt .scene file")
        else:
            scene = import_cfg(args.cfg, args.out)
    except RatmotionError as error:
        # problems of the converted scene are prefixed with the path it is parsed as (the
        # output): they are about the input, which they name
        head = f"{args.out}: "
        for line in getattr(error, "problems", (str(error),)):
            line = f"{args.cfg}: converted scene: {line[len(head):]}" if line.startswith(head) else line
            print(line, file=sys.stderr)
        return 2
    except OSError as error:
        # a file that could not be read (the problem, a mesh) is named, not the output
        failed = error.filename if error.filename is not None else args.out
        verb = "cannot write" if os.path.abspath(str(failed)) == os.path.abspath(args.out) else "cannot read"
        print(f"{failed}: {verb}: {error.strerror or error}", file=sys.stderr)
        return 2
    n = len(scene.obstacles)
    tail = f"plan it with: ratmotion plan {args.out}" if scene.plan is not None else "no [plan] section"
    print(f"{args.out}: {scene.space} scene {scene.name!r} with {n} "
          f"obstacle{'' if n == 1 else 's'}; {tail}")
    return 0
