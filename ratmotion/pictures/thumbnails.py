"""The pictures of a batch run's rows, drawn in its workers and returned as PNG bytes."""

from __future__ import annotations

import os
import tempfile
from typing import Any

from ratmotion.planning.batch.workers import scratch_folder

__all__ = ["batch_picture"]


def batch_picture(scene: Any, motion: Any, title: str, result: Any = None) -> bytes:
    """A PNG of one batch row.

    ``result`` is what the row's task returned, when the runner passes it:

    * ``(problem, result)`` of a plan row: ``ratmotion plan``'s own picture;
    * a check's ``SceneCheck``: :func:`~ratmotion.pictures.task_pictures.draw_check` (a
      collision shows the body at t_free and t_hit, the contact witness and the obstacle hit;
      planar contacts small against the scene get a zoomed panel);
    * a sweep's ``SceneSweep``: :func:`~ratmotion.pictures.task_pictures.draw_sweep_result`
      (the swept region);
    * None: the scene's thumbnail, its motion among its obstacles (planar: positions,
      trajectories, control structure, holes open; spatial: four views), or without a motion
      the obstacles and, with a ``[plan]``, the body at its start, via and goal poses.

    Check and sweep pictures carry their own titles (the verdict with the contact's times,
    the bounds); ``title`` titles the others.  Spatial pictures are laid out in a 2 x 2 grid.
    Drawing prints nothing.
    """
    from ratmotion.pictures.drawing import draw_plan, draw_scene_thumbnail

    with tempfile.TemporaryDirectory(prefix="ratmotion-thumb-", dir=scratch_folder()) as tmp:
        target = os.path.join(tmp, "picture.png")
        if isinstance(result, tuple):
            draw_plan(result[0], result[1], target)
        elif hasattr(result, "certificate"):
            from ratmotion.pictures.task_pictures import draw_check

            draw_check([target], scene, result, layout="grid", progress=False)
        elif hasattr(result, "measure"):
            from ratmotion.pictures.task_pictures import draw_sweep_result

            draw_sweep_result([target], scene, result, layout="grid", progress=False)
        else:
            draw_scene_thumbnail(target, scene, motion, title=title)
        with open(target, "rb") as fh:
            return fh.read()
