"""Scene validation context and generic field readers.

The typed readers of scene values (``_table``, ``_string``, ``_real``, ``_integer``,
``_boolean``, ``_vector``, ``_rows``, ...) on the reader framework of :mod:`ratmotion._fields`
(:class:`~ratmotion._fields._Ctx` collects the problems ``FILE: field.path: reason`` and
warnings of one file; ``_check_keys``, ``_read_text``, ``_json_object`` / ``_DuplicateKey``);
each reader checks one value of a given type and range, reports what is wrong to the context
and returns the value, or None.

They serve :mod:`ratmotion.planning.scene.sections`, :mod:`ratmotion.planning.scene.loader` and the
four-bar file reader (:func:`ratmotion.cli.fourbar.parse_fourbar`); they know nothing
of the scene sections.

See Also
--------
ratmotion.planning.scene.types : the constants and value types used here.
"""

from __future__ import annotations

import difflib
import math
from collections.abc import Mapping, Sequence
from typing import Any, Callable

import numpy as np

from ratmotion._fields import _Ctx, _describe, _int_text, _is_number
from ratmotion.planning.scene.types import COORD_LIMIT

# private helpers of the scene readers (scene_sections, scene)
__all__ = [
    "_to_float",
    "_table",
    "_string",
    "_real",
    "_integer",
    "_boolean",
    "_vector",
    "_plural",
    "_uniform_row_problem",
    "_rows",
]


# --------------------------------------------------------------------------------------------
# typed readers


def _to_float(v: int | float) -> float:
    try:
        return float(v)
    except OverflowError:  # a huge TOML integer
        return float(np.finfo(float).max) if v > 0 else -float(np.finfo(float).max)


def _table(ctx: _Ctx, value: Any, where: str) -> Mapping | None:
    if isinstance(value, Mapping):
        return value
    ctx.add(where, f"expected a table, got {_describe(value)}")
    return None


def _string(ctx: _Ctx, value: Any, where: str, choices: Sequence[str] | None = None
            ) -> str | None:
    if not isinstance(value, str):
        ctx.add(where, f"expected a string, got {_describe(value)}")
        return None
    if choices is not None and value not in choices:
        close = difflib.get_close_matches(value, choices, n=1, cutoff=0.6)
        hint = f"; did you mean {close[0]!r}?" if close else ""
        ctx.add(where, f"unknown value {value!r} (expected one of "
                       f"{', '.join(repr(c) for c in choices)}{hint})")
        return None
    return value


def _real(ctx: _Ctx, value: Any, where: str, *, lo: float | None = None,
          lo_open: bool = False, hi: float | None = None, hi_open: bool = False,
          limit: float = COORD_LIMIT) -> float | None:
    """A finite real number (integers accepted, booleans not) within the given range."""
    if not _is_number(value):
        ctx.add(where, f"expected a number, got {_describe(value)}")
        return None
    if isinstance(value, int) and abs(value) > limit:
        ctx.add(where, f"{_int_text(value)} exceeds the limit |value| <= {limit:g}")
        return None
    x = _to_float(value)
    if not math.isfinite(x):
        ctx.add(where, f"not finite ({x})")
        return None
    if abs(x) > limit:
        ctx.add(where, f"{x:g} exceeds the limit |value| <= {limit:g}")
        return None
    if lo is not None and (x <= lo if lo_open else x < lo):
        ctx.add(where, f"must be {'>' if lo_open else '>='} {lo:g}, got {x:g}")
        return None
    if hi is not None and (x >= hi if hi_open else x > hi):
        ctx.add(where, f"must be {'<' if hi_open else '<='} {hi:g}, got {x:g}")
        return None
    return x


def _integer(ctx: _Ctx, value: Any, where: str, *, lo: int, hi: int | None = None
             ) -> int | None:
    if isinstance(value, bool) or not isinstance(value, int):
        ctx.add(where, f"expected an integer, got {_describe(value)}")
        return None
    if value < lo or (hi is not None and value > hi):
        bound = f">= {lo}" if hi is None else f"in [{lo}, {hi}]"
        ctx.add(where, f"must be {bound}, got {_int_text(value)}")
        return None
    return value


def _boolean(ctx: _Ctx, value: Any, where: str) -> bool | None:
    if not isinstance(value, bool):
        ctx.add(where, f"expected true or false, got {_describe(value)}")
        return None
    return value


def _vector(ctx: _Ctx, value: Any, where: str, n: int, what: str = "numbers"
            ) -> np.ndarray | None:
    """A list of exactly ``n`` finite numbers with |x| <= COORD_LIMIT."""
    if not isinstance(value, list | tuple):
        ctx.add(where, f"expected an array of {n} {what}, got {_describe(value)}")
        return None
    if len(value) != n:
        ctx.add(where, f"expected {n} {what}, got {len(value)}")
        return None
    bad = [(i, v) for i, v in enumerate(value) if not _is_number(v)]
    if bad:
        i, v = bad[0]
        ctx.add(f"{where}[{i}]", f"expected a number, got {_describe(v)}")
        return None
    big = [(i, v) for i, v in enumerate(value) if isinstance(v, int) and abs(v) > COORD_LIMIT]
    if big:
        i, v = big[0]
        ctx.add(f"{where}[{i}]", f"{_int_text(v)} exceeds the limit |value| <= {COORD_LIMIT:g}")
        return None
    x = np.array([_to_float(v) for v in value], dtype=float)
    finite = np.isfinite(x)
    if not finite.all():
        i = int(np.argmin(finite))
        ctx.add(f"{where}[{i}]", f"not finite ({x[i]})")
        return None
    big = np.abs(x) > COORD_LIMIT
    if big.any():
        i = int(np.argmax(big))
        ctx.add(f"{where}[{i}]", f"{x[i]:g} exceeds the limit |value| <= {COORD_LIMIT:g}")
        return None
    return x


def _plural(value: Any) -> str:
    if isinstance(value, Mapping):
        return "tables"
    kind = {bool: "booleans", int: "integers", float: "floats", str: "strings"}.get(type(value))
    return kind or f"{type(value).__name__} values"


def _uniform_row_problem(ctx: _Ctx, value: list | tuple, where: str, n: int, what: str,
                         item: str) -> bool:
    """One line for an array whose rows all share a shape error (instead of one per row)."""
    if len(value) < 2:
        return False
    if not any(isinstance(v, list | tuple) for v in value):
        ctx.add(where, f"expected an array of {what} (each an array of {n} {item}), "
                       f"got an array of {_plural(value[0])}")
        return True
    lengths = {len(v) if isinstance(v, list | tuple) else -1 for v in value}
    if len(lengths) == 1 and lengths != {n}:
        ctx.add(where, f"expected {what} of {n} {item} each, got {lengths.pop()} each")
        return True
    return False


def _rows(ctx: _Ctx, value: Any, where: str, n: int, what: str, min_rows: int = 0, *,
          item: str = "numbers", row: Callable[[_Ctx, Any, str], np.ndarray | None] | None = None,
          noun: str = "entries") -> np.ndarray | None:
    """A list of rows, each a list of ``n`` finite numbers; shape (k, n), k >= min_rows.

    ``row(ctx, value, where)`` validates one row (default: :func:`_vector` of ``n`` numbers;
    ``item`` describes its entries); at most 3 invalid rows are reported, then
    "N more invalid ``noun``"."""
    if not isinstance(value, list | tuple):
        ctx.add(where, f"expected an array of {what}, got {_describe(value)}")
        return None
    if len(value) < min_rows:
        ctx.add(where, f"expected at least {min_rows} {what}, got {len(value)}")
        return None
    if _uniform_row_problem(ctx, value, where, n, what, item):
        return None
    rows = []
    errors = 0
    for i, entry in enumerate(value):
        before = len(ctx.problems)
        r = _vector(ctx, entry, f"{where}[{i}]", n) if row is None else row(ctx, entry, f"{where}[{i}]")
        if r is None:
            errors += 1
            if errors > 3:  # keep the report readable: at most 3 lines per array
                del ctx.problems[before:]
        else:
            rows.append(r)
    if errors > 3:
        ctx.add(where, f"{errors - 3} more invalid {noun}")
    if errors:
        return None
    return np.array(rows, dtype=float).reshape(len(rows), n)
