"""What a picture takes from its inputs: the contact a result reports, and a scene's body and
obstacles as the arrays of its space.

Shared by the animation (:mod:`ratmotion.pictures.animation`) and the 3-D viewer
(:mod:`ratmotion.pictures.viewer`).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import numpy as np

from ratmotion.errors import InvalidInputError

__all__ = ["reported_contact", "scene_arrays"]


# ---------------------------------------------------------------------------------------------
# what a result says about a contact


def _checked_pair(t: Any, ob: Any) -> tuple[float, int | None]:
    """``(t_hit, obstacle)`` checked: a finite time and a non-negative obstacle index or None."""
    if isinstance(t, bool) or not isinstance(t, (int, float, np.number)) or not math.isfinite(t):
        raise InvalidInputError(f"result: t_hit: expected a finite number, got {t!r}")
    if ob is not None and (isinstance(ob, bool) or not isinstance(ob, (int, np.integer)) or ob < 0):
        raise InvalidInputError(f"result: obstacle: expected an index >= 0, got {ob!r}")
    return float(t), None if ob is None else int(ob)


def reported_contact(result: Any) -> tuple[float, int | None] | None:
    """``(t_hit, obstacle)`` of the first contact a result reports, or None: a certificate or a
    scene check with a ``collision`` verdict, a plan result that is not free (its first
    collision, which belongs to its best motion), or a mapping: ``check --json``'s payload
    (``t_hit`` and ``obstacle`` with a ``collision`` verdict), a plan's ``result.json`` (its
    first ``collisions`` entry when not free) or a plain ``{"t_hit", "obstacle"}``."""
    if result is None:
        return None
    if isinstance(result, Mapping):
        verdict = result.get("verdict")
        if "collisions" in result:
            if verdict == "free":
                return None
            first = next((c for c in result["collisions"] or () if c.get("t_hit") is not None), None)
            return None if first is None else _checked_pair(first["t_hit"], first.get("obstacle"))
        if verdict not in (None, "collision") or result.get("t_hit") is None:
            return None
        return _checked_pair(result["t_hit"], result.get("obstacle"))
    cert = getattr(result, "certificate", result)
    verdict = getattr(cert, "verdict", None)
    collisions = getattr(cert, "collisions", None)
    if collisions is not None:  # a plan result
        if verdict == "free":
            return None
        first = next(((t, o) for t, o in collisions if t is not None), None)
        return None if first is None else _checked_pair(*first)
    if verdict == "collision" and getattr(cert, "t_hit", None) is not None:
        return _checked_pair(cert.t_hit, getattr(cert, "obstacle", None))
    return None


# ---------------------------------------------------------------------------------------------
# geometry: the body and the obstacles as arrays


def scene_arrays(scene: Any) -> tuple[Any, Any, Any]:
    """``(space, body, obstacles)`` converted (:mod:`ratmotion.planning.spaces`) from a scene
    (its ``[body]`` and ``[[obstacles]]``) or from anything with ``space``, ``body`` and
    ``obstacles`` (a plan problem)."""
    from ratmotion.planning.scene.types import Scene
    from ratmotion.planning.spaces import space_of

    space = space_of(scene)
    if isinstance(scene, Scene):
        body, obstacles = space.scene_geometry(scene)
    else:
        body, obstacles = space.convert(scene.body, scene.obstacles)
    return space, body, obstacles
