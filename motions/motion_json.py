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

from ratmotion._fields import _Ctx, _DuplicateKey, _is_number, _json_object, _read_text

from ratmotion.errors import MotionJSONError, RatmotionError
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

#: Size of the control matrices of each JSON ``space`` (the admissible values, in order).
_CONTROL_SIZE = {"planar": 3, "spherical": 4, "spatial": 4}
_SPACES = tuple(_CONTROL_SIZE)
#: Name of the class in :mod:`ratmotion.motions.spatial` of each space it reads.
_SPATIAL_CLASSES = {"spherical": "SphericalMotion", "spatial": "SpatialMotion"}
_KEYS = {"format", "space", "degree", "knots", "control", "generator"}


def motion_to_json(motion: Any) -> dict:
    """The JSON-ready dict of a motion (planar, spherical or spatial): its ``to_json_dict()``."""
    if hasattr(motion, "to_json_dict"):
        return motion.to_json_dict()
    raise MotionJSONError(f"motion: cannot write an object of type {type(motion).__name__}")


def is_motion_json(obj: Any) -> bool:
    """True for a JSON object with ``knots`` and ``control`` (the motion JSON form)."""
    return isinstance(obj, Mapping) and "knots" in obj and "control" in obj


def _number_list(ctx: _Ctx, value: Any, where: str) -> list[float] | None:
    """The finite numbers of a non-empty JSON list, or None after reporting its first
    problem."""
    if not isinstance(value, list) or not value:
        ctx.add(where, "expected a non-empty list of numbers")
        return None
    out = []
    for i, v in enumerate(value):
        if not _is_number(v):
            ctx.add(f"{where}[{i}]", f"expected a number, got {json.dumps(v)[:40]}")
            return None
        try:
            f = float(v)
        except OverflowError:
            ctx.add(f"{where}[{i}]", "number out of range")
            return None
        if not math.isfinite(f):
            ctx.add(f"{where}[{i}]", f"value is not finite ({v})")
            return None
        out.append(f)
    return out


def _matrices(ctx: _Ctx, value: Any, where: str, size: int) -> np.ndarray | None:
    """A non-empty JSON list of ``size`` x ``size`` matrices of finite numbers as an array
    ``(n, size, size)``, or None after reporting its first problem."""
    if not isinstance(value, list) or not value:
        ctx.add(where, f"expected a non-empty list of {size}x{size} matrices")
        return None
    out = np.empty((len(value), size, size))
    for i, m in enumerate(value):
        if not isinstance(m, list) or len(m) != size:
            ctx.add(f"{where}[{i}]", f"expected a {size}x{size} matrix (list of {size} rows)")
            return None
        for j, row in enumerate(m):
            if not isinstance(row, list) or len(row) != size:
                ctx.add(f"{where}[{i}][{j}]", f"expected a row of {size} numbers")
                return None
            numbers = _number_list(ctx, row, f"{where}[{i}][{j}]")
            if numbers is None:
                return None
            out[i, j] = numbers
    return out


def _header(ctx: _Ctx, obj: Any) -> str | None:
    """The ``space`` of a motion JSON object after checking its keys, ``format`` and required
    fields; None after reporting the first problem."""
    if not isinstance(obj, Mapping):
        ctx.add("", f"expected a JSON object, got {type(obj).__name__}")
        return None
    unknown = sorted(set(obj) - _KEYS)
    if unknown:
        ctx.add("", f"unknown field {unknown[0]!r}")
        return None
    fmt = obj.get("format", MOTION_FORMAT)
    if fmt != MOTION_FORMAT:
        ctx.add("format", f"expected {MOTION_FORMAT!r}, got {fmt!r}")
        return None
    for key in ("knots", "control"):
        if key not in obj:
            ctx.add(key, "missing field")
            return None
    space = obj.get("space", "planar")
    if space not in _SPACES:
        ctx.add("space", f"expected one of {', '.join(_SPACES)}, got {space!r}")
        return None
    return space


def _degree(ctx: _Ctx, obj: Mapping, n_knots: int, n_control: int) -> int | None:
    """The ``degree`` given (an integer >= 1) or implied by the counts, checked against them;
    None after reporting the problem."""
    if "degree" in obj:
        degree = obj["degree"]
        if isinstance(degree, bool) or not isinstance(degree, int) or degree < 1:
            ctx.add("degree", f"expected an integer >= 1, got {degree!r}")
            return None
    else:
        degree = n_knots - n_control - 1
    if n_knots != n_control + degree + 1:
        ctx.add("knots", f"{n_knots} knots do not fit {n_control} control positions "
                         f"of degree {degree} (expected {n_control + degree + 1})")
        return None
    return degree


def _planar_motion(ctx: _Ctx, obj: Mapping, space: str, degree: int, knots: list[float],
                   control: np.ndarray) -> Any:
    """A planar motion of checked fields (the classes' own checks raise)."""
    if "generator" in obj:
        ctx.add("generator", "only spherical and spatial motions carry one")
        return None
    from .planar import PlanarMotion  # planar motions, when read

    return PlanarMotion(degree, np.array(knots), control)


def _spatial_motion(ctx: _Ctx, obj: Mapping, space: str, degree: int, knots: list[float],
                    control: np.ndarray) -> Any:
    """A spherical or spatial motion of checked fields, or None after reporting why its class
    refuses it (each problem prefixed by the source unless it already is)."""
    from . import spatial  # spherical and spatial motions (scipy.spatial), when read

    cls = getattr(spatial, _SPATIAL_CLASSES[space])
    try:
        return cls.from_json_dict(dict(obj))
    except (OverflowError, TypeError) as exc:
        ctx.add("", f"malformed {space} motion ({exc})")
        return None
    except RatmotionError as exc:
        for p in exc.problems:
            if p.startswith(ctx.label):
                ctx.problems.append(p)
            else:
                ctx.add("", p)
        return None


#: The reader of each JSON ``space``.
_READERS = {"planar": _planar_motion, "spherical": _spatial_motion, "spatial": _spatial_motion}


def _motion(ctx: _Ctx, obj: Mapping, space: str, degree: int, knots: list[float],
            control: np.ndarray) -> Any:
    """The motion of checked fields, or None after reporting why the motion classes refuse
    it (their problems, each prefixed by the source unless it already is)."""
    try:
        return _READERS[space](ctx, obj, space, degree, knots, control)
    except RatmotionError as exc:
        for p in exc.problems:
            ctx.add("", p)
        return None


def motion_from_json(obj: Any, source: str = "motion") -> Any:
    """Rebuild a motion from its JSON form; ``source`` prefixes error messages.

    The fields are read in order (keys, ``format``, ``knots`` and ``control`` present,
    ``space``, ``knots``, ``control``, ``degree``, then the motion itself) and the first
    problem is reported.

    Raises
    ------
    MotionJSONError
        For missing or malformed fields (named in the message), an unknown ``format`` or
        ``space``, or a knot vector that does not fit the control count and degree.
    """
    ctx = _Ctx(source, Path())
    motion = None
    space = _header(ctx, obj)
    if space is not None:
        knots = _number_list(ctx, obj["knots"], "knots")
        control = (None if knots is None
                   else _matrices(ctx, obj["control"], "control", _CONTROL_SIZE[space]))
        degree = (None if control is None
                  else _degree(ctx, obj, len(knots), len(control)))
        if degree is not None:
            motion = _motion(ctx, obj, space, degree, knots, control)
    if ctx.problems:
        raise MotionJSONError(*ctx.problems)
    return motion


def dumps_motion(motion: Any, indent: int | None = None) -> str:
    """The JSON text of a motion (deterministic: same motion, same bytes)."""
    return json.dumps(motion_to_json(motion), indent=indent, allow_nan=False)


def write_motion(motion: Any, path: str | Path) -> None:
    """Write the JSON form of ``motion`` to ``path``."""
    Path(path).write_text(dumps_motion(motion, indent=1) + "\n", encoding="utf-8")


def read_motion(path: str | Path) -> Any:
    """Read a motion JSON file.

    Raises
    ------
    MotionJSONError
        Naming the file: unreadable, not JSON, or not a valid motion.
    """
    path = Path(path)
    text = _read_text(path, str(path), MotionJSONError, "motion file")
    try:
        obj = json.loads(text, object_pairs_hook=_json_object)
    except _DuplicateKey as dup:
        raise MotionJSONError(f"{path}: duplicate key {dup.key!r}") from None
    except json.JSONDecodeError as exc:
        raise MotionJSONError(f"{path}: not valid JSON: {exc.msg} (line {exc.lineno}, column {exc.colno})") from None
    except RecursionError:
        raise MotionJSONError(f"{path}: not a motion: JSON nested too deeply") from None
    except ValueError as exc:  # an integer literal beyond Python's digit limit
        raise MotionJSONError(f"{path}: not valid JSON: {exc}") from None
    return motion_from_json(obj, source=str(path))
