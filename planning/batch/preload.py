"""The modules that the rows of a batch need, by task: a pool's workers import them once, in
the fork server they are forked from (:mod:`ratmotion.planning.batch.workers`).

This module imports nothing, so that ``ratmotion batch`` can launch that server before it
imports anything else.
"""

from __future__ import annotations

__all__ = ["preload_modules"]

#: Modules every row needs (besides the module of the workers' job function, which a pool
#: preloads itself).
_ROWS = ("ratmotion.planning.scene.loader", "ratmotion.planning.tasks.results",
         "ratmotion.planning.scene.convert", "ratmotion.motions.motion_json",
         "ratmotion.planning.spaces")
#: Wagner's quartic scheme (``ratmotion.motions.interpolate`` imports it when used): the modules
#: of its steps, then its public entry.
_QUARTIC = ("ratmotion.motions.quartic_estimate", "ratmotion.motions.quartic_insert",
            "ratmotion.motions.quartic_lambda", "ratmotion.motions.quartic_bezier",
            "ratmotion.motions.quartic")
#: Modules the rows of each task need besides.
_TASKS = {
    "check": ("ratmotion.geometry.certify", "ratmotion.motions.interpolate", *_QUARTIC),
    "sweep": ("ratmotion.geometry.sweep", "ratmotion.motions.interpolate", *_QUARTIC),
    "plan": ("ratmotion.planning.planner.keyframes", "ratmotion.planning.planner.ompl_adapter"),
}


def preload_modules(task: str | None = None) -> tuple[str, ...]:
    """The modules that the rows of ``task`` (``"check"``, ``"sweep"`` or ``"plan"``;
    default: every task) need, in import order, without repeats."""
    names = list(_ROWS)
    for t in _TASKS if task is None else (task,):
        names += _TASKS.get(t, ())
    return tuple(dict.fromkeys(names))
