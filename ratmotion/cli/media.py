"""The animation and 3-D view options shared by the commands: ``--gif FILE``, ``--mp4 FILE``
(:func:`ratmotion.pictures.animation.write_animation`) and ``--html FILE``
(:func:`ratmotion.pictures.viewer.write_viewer`, spatial scenes).

A command adds them with :func:`add_media_options`, refuses bad paths before any work with
:func:`media_problems` (one line per problem: an empty path, a wrong suffix, a folder where a
file is expected, a folder that does not exist or cannot be written, ``--html`` on a planar
scene) and writes them once its result exists with :func:`write_media`.
"""

from __future__ import annotations

import argparse
import os
from typing import Any

from ratmotion.errors import InvalidInputError

__all__ = ["MEDIA_SUFFIXES", "add_media_options", "media_problems", "write_media"]

#: Each option's file suffix.
MEDIA_SUFFIXES = {"gif": ".gif", "mp4": ".mp4", "html": ".html"}


def add_media_options(p: argparse.ArgumentParser, *, html: bool = True) -> None:
    """Add ``--gif``, ``--mp4`` and (with ``html``) ``--html`` to a command's parser."""
    p.add_argument("--gif", metavar="FILE", default=None,
                   help="write an animation of the motion (the body over the obstacles with the "
                        "trail of its swept region, at the motion's own timing) as GIF")
    p.add_argument("--mp4", metavar="FILE", default=None,
                   help="the same animation as MP4 (H.264, by imageio-ffmpeg)")
    if html:
        p.add_argument("--html", metavar="FILE", default=None,
                       help="spatial scenes: write an interactive 3-D view (one self-contained "
                            "HTML file: switchable objects, a motion slider)")


def media_problems(args: argparse.Namespace, scene: Any = None) -> list[str]:
    """One line per bad media option of ``args`` (before any work; with the loaded
    ``scene``, also ``--html`` on a planar one)."""
    from ratmotion.cli.command import check_output_path

    problems = []
    for name, suffix in MEDIA_SUFFIXES.items():
        path = getattr(args, name, None)
        if path is None:
            continue
        flag = f"--{name}"
        try:
            check_output_path(flag, path)
        except InvalidInputError as error:
            problems.append(str(error))
            continue
        if os.path.splitext(path)[1].lower() != suffix:
            problems.append(f"{flag}: {path!r}: expected a file name ending in {suffix}")
    if scene is not None and getattr(args, "html", None) and getattr(scene, "space", "") != "spatial":
        problems.append("--html: the interactive 3-D view is for spatial scenes (use --gif for "
                        "a planar one)")
    return problems


def write_media(args: argparse.Namespace, scene: Any, motion: Any, *, result: Any = None,
                swept: Any = None, witness: Any = None) -> None:
    """Write the animations and 3-D view that ``args`` ask for (``motion``: the one drawn;
    ``result``: the command's result, whose timing and contacts the animation shows;
    ``swept`` and ``witness``: what the 3-D view adds).  Problems raise InvalidInputError
    naming the option."""
    if motion is None:
        asked = [f"--{n}" for n in MEDIA_SUFFIXES if getattr(args, n, None)]
        if asked:
            raise InvalidInputError(f"{asked[0]}: no motion to show (the command found none)")
        return
    for name in ("gif", "mp4"):
        path = getattr(args, name, None)
        if path:
            from ratmotion.pictures.animation import write_animation

            try:
                write_animation(path, scene, motion, result=result)
            except InvalidInputError as error:
                raise InvalidInputError(*(f"--{name}: {line}" for line in error.problems)
                                        ) from None
    path = getattr(args, "html", None)
    if path:
        from ratmotion.pictures.viewer import write_viewer

        try:
            write_viewer(path, scene, motion, swept=swept, witness=witness)
        except InvalidInputError as error:
            raise InvalidInputError(*(f"--html: {line}" for line in error.problems)) from None
