"""Scene files: schema, validation and loading (format ``ratmotion-scene/1``).

A scene is a TOML file (or JSON with the same structure) describing a workspace, a moving body,
obstacles and, optionally, a motion to check or sweep and a planning problem.  The full format
is documented in ``scenes/README.md``; this module is its reference implementation.

Validation collects *all* problems of a file before raising one :class:`SceneError` whose
``problems`` are lines ``FILE: field.path: reason`` (``FILE: reason`` for problems of the whole
file).  No input, however malformed, produces another exception type.

Documented limits (module constants):

* ``COORD_LIMIT = 1e9``: every coordinate, pose component, bound, time and size is at most
  this in absolute value (beyond it the rounding margins of the certified checks lose meaning).
* ``LENGTH_MIN = 1e-9``: radii, side lengths and heights are at least this; polygons have an
  area of at least ``LENGTH_MIN ** 2``.
* ``QUATERNION_TOL = 1e-6``: a quaternion whose norm is within this of 1 is normalized (with a
  :class:`SceneWarning`); any other norm is an error.

The implementation is split by what it holds: :mod:`ratmotion.planning.scene.types` (the
constants, errors and value classes), :mod:`ratmotion.planning.scene.fields` (the validation
context and generic field readers) and :mod:`ratmotion.planning.scene.sections` (the section
parsers); this module holds the entry points and re-exports the public names of
:mod:`~ratmotion.planning.scene.types`, so import them from here.
"""

from __future__ import annotations

import difflib
import json
import re
import tomllib
import warnings
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from ratmotion.planning.scene import types as _scene_types
from ratmotion._fields import _Ctx, _DuplicateKey, _check_keys, _describe, _json_object
from ratmotion.planning.scene.fields import _string
from ratmotion.planning.scene.sections import (
    _bounds,
    _check,
    _check_polygons,
    _motion,
    _plan,
    _shape,
)
from ratmotion.planning.scene.types import (  # noqa: F401 - the public names are re-exported
    _NAME_RE,
    _POINT_DIM,
    _TOP_KEYS,
    COORD_LIMIT,
    FORMAT,
    LENGTH_MIN,
    MAX_FILE_BYTES,
    MESH_FORMATS,
    PLANAR_SHAPES,
    QUATERNION_TOL,
    SPACES,
    SPATIAL_SHAPES,
    CheckSection,
    MotionSection,
    PlanSection,
    Scene,
    SceneError,
    SceneWarning,
    Shape,
    scene_to_dict,
)

# the value types re-exported as they are, and the loader's entry points
__all__ = [*_scene_types.__all__, "load_scene", "parse_scene", "dump_scene", "outside_bounds"]


# --------------------------------------------------------------------------------------------
# public entry points


def parse_scene(data: Mapping, path: str | Path) -> Scene:
    """Validate a scene document (the parsed TOML or JSON) and build a :class:`Scene`.

    Parameters
    ----------
    data : Mapping
        The document: a mapping with the keys of ``scenes/README.md``.
    path : str or Path
        The scene file: messages start with ``str(path)`` and relative ``file`` / ``mesh``
        paths resolve against its folder.

    Raises
    ------
    SceneError
        With one ``FILE: field.path: reason`` line per problem found (all of them).
    """
    path = Path(path)
    ctx = _Ctx(str(path), path.parent)
    if not isinstance(data, Mapping):
        ctx.add("", f"expected a table (an object) at the top level, got {_describe(data)}")
        raise SceneError(*ctx.problems)
    hinted = _check_keys(ctx, data, "", _TOP_KEYS)

    if "format" not in data:
        if "format" not in hinted:
            ctx.add("format", f"missing (expected format = {FORMAT!r})")
    else:
        fmt = _string(ctx, data["format"], "format")
        if fmt is not None and fmt != FORMAT:
            ctx.add("format", f"unsupported {fmt!r} (expected {FORMAT!r})")

    default_name = re.sub(r"[^A-Za-z0-9._-]", "_", path.stem).lstrip("._-")[:100] or "scene"
    name = default_name
    if "name" in data:
        n = _string(ctx, data["name"], "name")
        if n is not None and not _NAME_RE.fullmatch(n):
            ctx.add("name", f"{n!r} is not a valid name (letters, digits, '.', '_', '-'; "
                            "starting with a letter or digit; at most 100 characters)")
        elif n is not None:
            name = n
    if "description" in data:
        _string(ctx, data["description"], "description")

    space = "planar"
    if "space" in data:
        s = data["space"]
        if _string(ctx, s, "space", SPACES) is not None:
            space = s
        elif isinstance(s, str):  # keep validating with the nearest space
            close = difflib.get_close_matches(s, SPACES, n=1, cutoff=0.6)
            space = close[0] if close else "planar"
    d = _POINT_DIM[space]

    bounds = _bounds(ctx, data, d)

    body = None
    shapes: list[tuple[str, Shape]] = []
    if "body" in data:
        body = _shape(ctx, data["body"], "body", space)
        if body is not None:
            shapes.append(("body", body))
    obstacles: list[Shape] = []
    if "obstacles" in data:
        value = data["obstacles"]
        if not isinstance(value, list | tuple):
            ctx.add("obstacles", f"expected an array of tables ([[obstacles]]), "
                                 f"got {_describe(value)}")
        else:
            for i, item in enumerate(value):
                s = _shape(ctx, item, f"obstacles[{i}]", space)
                if s is not None:
                    obstacles.append(s)
                    shapes.append((f"obstacles[{i}]", s))
    _check_polygons(ctx, shapes)

    motion = _motion(ctx, data, space)
    check = _check(ctx, data)
    plan = _plan(ctx, data, space, bounds)

    if ctx.problems:
        raise SceneError(*ctx.problems)
    for line in ctx.warnings:
        warnings.warn(line, SceneWarning, stacklevel=3)
    return Scene(path=path, name=name, space=space, bounds=bounds, body=body,
                 obstacles=tuple(obstacles), motion=motion, check=check, plan=plan)


def _read_document(path: Path, label: str) -> Any:
    """Read and parse the file; raise SceneError with one line for any failure."""
    try:
        if path.is_dir():
            raise SceneError(f"{label}: is a directory, not a scene file")
        if path.exists() and not path.is_file():
            raise SceneError(f"{label}: not a regular file")
        size = path.stat().st_size
        if size > MAX_FILE_BYTES:
            raise SceneError(f"{label}: too large for a scene file ({size} bytes; at most "
                             f"{MAX_FILE_BYTES})")
        raw = path.read_bytes()
    except FileNotFoundError:
        raise SceneError(f"{label}: no such file") from None
    except OSError as error:
        raise SceneError(f"{label}: cannot read: {error.strerror or error}") from None
    if not raw.strip():
        raise SceneError(f"{label}: empty file" if not raw
                         else f"{label}: empty file (only whitespace)")
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as error:
        raise SceneError(f"{label}: not UTF-8 text (byte 0x{raw[error.start]:02x} at offset "
                         f"{error.start}); a scene is a TOML or JSON text file") from None
    text = text.removeprefix("\ufeff")
    suffix = path.suffix.lower()
    as_json = suffix == ".json" or (suffix != ".toml" and text.lstrip().startswith("{"))
    if as_json:
        try:
            return json.loads(text, object_pairs_hook=_json_object)
        except _DuplicateKey as dup:
            matches = list(re.finditer(r'"' + re.escape(json.dumps(dup.key)[1:-1]) + r'"\s*:',
                                       text))
            where = (f" (at line {text.count(chr(10), 0, matches[1].start()) + 1})"
                     if len(matches) > 1 else "")
            raise SceneError(f"{label}: invalid JSON: duplicate key {dup.key!r}{where}") from None
        except json.JSONDecodeError as error:
            raise SceneError(f"{label}: invalid JSON: {error.msg} (at line {error.lineno}, "
                             f"column {error.colno})") from None
        except RecursionError:
            raise SceneError(f"{label}: invalid JSON: nested too deeply") from None
        except ValueError as error:  # e.g. an integer literal beyond Python's digit limit
            raise SceneError(f"{label}: invalid JSON: {error}") from None
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as error:
        raise SceneError(f"{label}: invalid TOML: {error}") from None
    except RecursionError:
        raise SceneError(f"{label}: invalid TOML: nested too deeply") from None
    except ValueError as error:  # e.g. an integer literal beyond Python's digit limit
        raise SceneError(f"{label}: invalid TOML: {error}") from None


def load_scene(path: str | Path) -> Scene:
    """Load and validate a scene file.

    ``*.json`` files are JSON (duplicate keys rejected), ``*.toml`` and other files TOML (other
    files starting with ``{`` are read as JSON).  Relative ``[motion] file`` and ``mesh`` paths
    resolve against the scene's folder.

    Raises
    ------
    SceneError
        One line for an unreadable file (missing, a directory, empty, not UTF-8, a TOML or JSON
        syntax error with the parser's message and line), else one line per invalid field.
    """
    path = Path(path)
    data = _read_document(path, str(path))
    try:
        return parse_scene(data, path)
    except RecursionError:  # a pathologically nested document
        raise SceneError(f"{path}: nested too deeply") from None


def dump_scene(scene: Scene, path: str | Path) -> None:
    """Write ``scene`` to ``path`` as TOML (``*.json``: JSON), paths relative to its folder."""
    import tomli_w

    path = Path(path)
    doc = scene_to_dict(scene, relative_to=path.parent)
    if path.suffix.lower() == ".json":
        text = json.dumps(doc, indent=2) + "\n"
    else:
        text = tomli_w.dumps(doc)
    path.write_text(text, encoding="utf-8")


def outside_bounds(scene: Scene) -> tuple[str, ...]:
    """Warning lines ``FILE: motion.poses[i]: position (...) outside workspace.bounds`` for
    the given motion poses outside the workspace (check and sweep only warn about these)."""
    if scene.bounds is None or scene.motion is None or scene.motion.poses is None:
        return ()
    pos = scene.motion.poses[:, :scene.dim]
    outside = np.any((pos < scene.bounds[0]) | (pos > scene.bounds[1]), axis=1)
    return tuple(f"{scene.path}: motion.poses[{i}]: position "
                 f"({', '.join(f'{c:g}' for c in pos[i])}) outside workspace.bounds"
                 for i in np.flatnonzero(outside))
