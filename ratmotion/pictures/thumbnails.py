"""The pictures of a batch run's rows, drawn in its workers and returned as PNG bytes."""

from __future__ import annotations

import os
import tempfile
from typing import Any

from ratmotion.planning.batch.workers import scratch_folder

__all__ = ["batch_picture"]


def batch_picture(scene: Any, motion: Any, title: str, plan: tuple | None = None) -> bytes:
    """A PNG of one batch row.

    With ``plan`` (``(problem, result)`` of a plan row): ``ratmotion plan``'s own picture.
    Otherwise the scene's thumbnail: its motion among its obstacles (planar: positions,
    trajectories, control structure, holes open; spatial: three orthographic views), or
    without a motion the obstacles and, with a ``[plan]``, the body at its start, via and
    goal poses.
    """
    from ratmotion.pictures.drawing import draw_plan, draw_scene_thumbnail

    with tempfile.TemporaryDirectory(prefix="ratmotion-thumb-", dir=scratch_folder()) as tmp:
        target = os.path.join(tmp, "picture.png")
        if plan is not None:
            draw_plan(plan[0], plan[1], target)
        else:
            draw_scene_thumbnail(target, scene, motion, title=title)
        with open(target, "rb") as fh:
            return fh.read()
