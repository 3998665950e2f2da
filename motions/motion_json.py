"""The JSON form of a motion, read and written exactly (round trip).

Planar::

    {"format": "ratmotion-motion/1", "space": "planar", "degree": k,
     "knots": [...], "control": [[[w, 0, 0], [a1, b, -c], [a2, c, b]], ...]}

``knots`` is the full knot vector (any valid knot vector, repeated inner knots included);
``control`` the equiform control positions, weight first.  ``"spherical"`` and ``"spatial"``
motions carry 4x4 control matrices, weight first, and may carry a ``generator`` (see
:mod:`ratmotion.motions.spatial`).  Writers always emit ``format``; readers accept it when
absent (meaning ratmotion-motion/1) and reject any other value.  Floats are written with
Python's shortest round-trip representation, so reading gives the same bits.
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from .errors import MotionJSONError, RatmotionError
from .planar import PlanarMotion
from .rational import MOTION_FORMAT

__all__ = [
    "MOTION_FORMAT",
    "motion_to_json",
    "motion_from_json",
    "is_motion_json",
    "dumps_motion",
    "read_motion",
    "write_motion",
]

_SPACES = ("planar", "spherical", "spatial")
_KEYS = {"format", "space", "degree", "knots", "control", "generator"}


def motion_to_json(motion: Any) -> dict:
    """The JSON-ready dict of a motion (planar, spherical or spatial): its ``to_json_dict()``."""
    if hasattr(motion, "to_json_dict"):
        return motion.to_json_dict()
    raise MotionJSONError(f"motion: cannot write an object of type {type(motion).__name__}")


def is_motion_json(obj: Any) -> bool:
    """True for a JSON object with ``knots`` and ``control`` (the motion JSON form)."""
    return isinstance(obj, Mapping) and "knots" in obj and "control" in obj


def _number_list(value: Any, where: str) -> list[float]:
    if not isinstance(value, list) or not value:
        raise MotionJSONError(f"{where}: expected a non-empty list of numbers")
    out = []
    for i, v in enumerate(value):
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            raise MotionJSONError(f"{where}[{i}]: expected a number, got {json.dumps(v)[:40]}")
        try:
            f = float(v)
        except OverflowError:
            raise MotionJSONError(f"{where}[{i}]: number out of range") from None
        if not math.isfinite(f):
            raise MotionJSONError(f"{where}[{i}]: value is not finite ({v})")
        out.append(f)
    return out


def _matrices(value: Any, size: int, where: str) -> np.ndarray:
    if not isinstance(value, list) or not value:
        raise MotionJSONError(f"{where}: expected a non-empty list of {size}x{size} matrices")
    out = np.empty((len(value), size, size))
    for i, m in enumerate(value):
        if not isinstance(m, list) or len(m) != size:
            raise MotionJSONError(f"{where}[{i}]: expected a {size}x{size} matrix (list of {size} rows)")
        for j, row in enumerate(m):
            if not isinstance(row, list) or len(row) != size:
                raise MotionJSONError(f"{where}[{i}][{j}]: expected a row of {size} numbers")
            out[i, j] = _number_list(row, f"{where}[{i}][{j}]")
    return out


def motion_from_json(obj: Any, source: str = "motion") -> Any:
    """Rebuild a motion from its JSON form; ``source`` prefixes error messages.

    Raises
    ------
    MotionJSONError
        For missing or malformed fields (named in the message), an unknown ``format`` or
        ``space``, or a knot vector that does not fit the control count and degree.
    """
    if not isinstance(obj, Mapping):
        raise MotionJSONError(f"{source}: expected a JSON object, got {type(obj).__name__}")
    unknown = sorted(set(obj) - _KEYS)
    if unknown:
        raise MotionJSONError(f"{source}: unknown field {unknown[0]!r}")
    fmt = obj.get("format", MOTION_FORMAT)
    if fmt != MOTION_FORMAT:
        raise MotionJSONError(f"{source}: format: expected {MOTION_FORMAT!r}, got {fmt!r}")
    for key in ("knots", "control"):
        if key not in obj:
            raise MotionJSONError(f"{source}: {key}: missing field")
    space = obj.get("space", "planar")
    if space not in _SPACES:
        raise MotionJSONError(
            f"{source}: space: expected one of {', '.join(_SPACES)}, got {space!r}"
        )
    knots = _number_list(obj["knots"], f"{source}: knots")
    size = 3 if space == "planar" else 4
    control = _matrices(obj["control"], size, f"{source}: control")
    if "degree" in obj:
        degree = obj["degree"]
        if isinstance(degree, bool) or not isinstance(degree, int) or degree < 1:
            raise MotionJSONError(f"{source}: degree: expected an integer >= 1, got {degree!r}")
    else:
        degree = len(knots) - len(control) - 1
    if len(knots) != len(control) + degree + 1:
        raise MotionJSONError(
            f"{source}: knots: {len(knots)} knots do not fit {len(control)} control positions "
            f"of degree {degree} (expected {len(control) + degree + 1})"
        )
    try:
        if space == "planar":
            if "generator" in obj:
                raise MotionJSONError(f"{source}: generator: only spherical and spatial motions carry one")
            return PlanarMotion(degree, np.array(knots), control)
        from . import spatial  # spherical and spatial motions (scipy.spatial), when read

        cls = spatial.SphericalMotion if space == "spherical" else spatial.SpatialMotion
        try:
            return cls.from_json_dict(dict(obj))
        except (OverflowError, TypeError) as exc:
            raise MotionJSONError(f"{source}: malformed {space} motion ({exc})") from None
        except RatmotionError as exc:
            raise MotionJSONError(*(p if p.startswith(source) else f"{source}: {p}"
                                    for p in exc.problems)) from None
    except MotionJSONError:
        raise
    except RatmotionError as exc:
        raise MotionJSONError(*(f"{source}: {p}" for p in exc.problems)) from None


def dumps_motion(motion: Any, indent: int | None = None) -> str:
    """The JSON text of a motion (deterministic: same motion, same bytes)."""
    return json.dumps(motion_to_json(motion), indent=indent, allow_nan=False)


def write_motion(motion: Any, path: str | Path) -> None:
    """Write the JSON form of ``motion`` to ``path``."""
    Path(path).write_text(dumps_motion(motion, indent=1) + "\n", encoding="utf-8")


def _reject_duplicates(pairs):
    out = {}
    for k, v in pairs:
        if k in out:
            raise MotionJSONError(f"duplicate key {k!r}")
        out[k] = v
    return out


def read_motion(path: str | Path) -> Any:
    """Read a motion JSON file.

    Raises
    ------
    MotionJSONError
        Naming the file: unreadable, not JSON, or not a valid motion.
    """
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise MotionJSONError(f"{path}: cannot read motion file ({exc.__class__.__name__}: {exc})") from None
    try:
        obj = json.loads(text, object_pairs_hook=_reject_duplicates)
    except MotionJSONError as exc:
        raise MotionJSONError(f"{path}: {exc}") from None
    except json.JSONDecodeError as exc:
        raise MotionJSONError(f"{path}: not valid JSON: {exc.msg} (line {exc.lineno}, column {exc.colno})") from None
    except RecursionError:
        raise MotionJSONError(f"{path}: not a motion: JSON nested too deeply") from None
    return motion_from_json(obj, source=str(path))
