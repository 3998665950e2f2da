"""The reader framework of ratmotion's input files (scene, four-bar and motion files).

:class:`_Ctx` collects the problems (``FILE: field.path: reason``) and warnings of one file; a
field reader ``reader(ctx, value, where, ...)`` checks one value, reports what is wrong to the
context and returns the value, or None.  Here are the parts that know no file format:
the context, value descriptions for messages, the unknown-key check, reading a file's text, and
:func:`json.loads` hooks that reject duplicate keys.  The scene readers
(:mod:`ratmotion.planning.scene.fields`) add typed, range-checked readers on top.

It imports nothing of ratmotion, so every layer (motions, geometry, planning) may use it.
"""

from __future__ import annotations

import difflib
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

__all__ = [
    "_Missing",
    "_MISSING",
    "_Ctx",
    "_int_text",
    "_describe",
    "_is_number",
    "_check_keys",
    "_read_text",
    "_json_object",
    "_DuplicateKey",
]


class _Missing:
    def __repr__(self) -> str:
        return "<missing>"


_MISSING = _Missing()


class _Ctx:
    """Collects problems of one file; ``label`` prefixes every line."""

    def __init__(self, label: str, base: Path) -> None:
        self.label = label
        self.base = base
        self.problems: list[str] = []
        self.warnings: list[str] = []

    def add(self, where: str, reason: str) -> None:
        self.problems.append(f"{self.label}: {where}: {reason}" if where
                             else f"{self.label}: {reason}")

    def warn(self, where: str, reason: str) -> None:
        self.warnings.append(f"{self.label}: {where}: {reason}")


def _int_text(v: int) -> str:
    if abs(v) < 10 ** 30:
        return str(v)
    return f"{'-' if v < 0 else ''}~1e{int(abs(v).bit_length() * 0.30103)}"


def _describe(value: Any) -> str:
    if isinstance(value, int) and not isinstance(value, bool) and abs(value) >= 10 ** 30:
        return f"integer {_int_text(value)}"
    kind = {bool: "boolean", int: "integer", float: "float", str: "string"}.get(type(value))
    if kind is None:
        if isinstance(value, Mapping):
            return "a table"
        if isinstance(value, list | tuple):
            return "an array"
        return type(value).__name__
    text = repr(value)
    if len(text) > 40:
        text = text[:37] + "..."
    return f"{kind} {text}"


def _is_number(v: Any) -> bool:
    return isinstance(v, int | float) and not isinstance(v, bool)


def _check_keys(ctx: _Ctx, table: Mapping, where: str, valid: Sequence[str],
                listing: str | None = None) -> set[str]:
    """Report unknown keys with the nearest valid key; return the valid keys suggested (a
    "missing" line for those would repeat the suggestion, so callers skip it).  With
    ``listing``, every unknown key is reported as ``unknown key (valid: LISTING)`` instead
    and nothing is suggested."""
    suggested: set[str] = set()
    for key in table:
        if key in valid:
            continue
        name = f"{where}.{key}" if where else str(key)
        if listing is not None:
            ctx.add(name, f"unknown key (valid: {listing})")
            continue
        if not isinstance(key, str):
            ctx.add(where, f"key {key!r} is not a string")
            continue
        close = difflib.get_close_matches(key, valid, n=1, cutoff=0.6)
        if close:
            suggested.add(close[0])
        hint = (f"did you mean {close[0]!r}?" if close
                else f"valid keys: {', '.join(valid)}")
        ctx.add(name, f"unknown key ({hint})")
    return suggested


def _read_text(path: Path, label: str, error: type[Exception], what: str = "file") -> str:
    """The UTF-8 text of a file; ``error("LABEL: cannot read WHAT (ExcType: message)")`` when it
    cannot be read or decoded."""
    try:
        return path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise error(f"{label}: cannot read {what} ({exc.__class__.__name__}: {exc})") from None


def _json_object(pairs: list[tuple[str, Any]]) -> dict:
    out: dict = {}
    for key, value in pairs:
        if key in out:
            raise _DuplicateKey(key)
        out[key] = value
    return out


class _DuplicateKey(Exception):
    def __init__(self, key: str) -> None:
        super().__init__(key)
        self.key = key
