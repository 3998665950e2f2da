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
"""

from __future__ import annotations

import dataclasses
import difflib
import json
import math
import os
import re
import tomllib
import warnings
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import shapely

from ratmotion.motions.errors import InvalidInputError, RatmotionError

__all__ = [
    "FORMAT",
    "COORD_LIMIT",
    "LENGTH_MIN",
    "QUATERNION_TOL",
    "MAX_FILE_BYTES",
    "SPACES",
    "PLANAR_SHAPES",
    "SPATIAL_SHAPES",
    "MESH_FORMATS",
    "SceneError",
    "SceneWarning",
    "Shape",
    "MotionSection",
    "CheckSection",
    "PlanSection",
    "Scene",
    "load_scene",
    "parse_scene",
    "scene_to_dict",
    "dump_scene",
    "outside_bounds",
]

#: The value of the required top-level ``format`` key.
FORMAT = "ratmotion-scene/1"
#: Largest admissible absolute value of any coordinate, pose component, bound, time or size.
COORD_LIMIT = 1e9
#: Smallest admissible radius, side length or height (polygons: area >= LENGTH_MIN**2).
LENGTH_MIN = 1e-9
#: Quaternions with | |q| - 1 | <= QUATERNION_TOL are normalized with a warning, others rejected.
QUATERNION_TOL = 1e-6
#: Largest scene file read (bytes); larger files are rejected before parsing.
MAX_FILE_BYTES = 64 * 2 ** 20
#: Admissible values of ``space``.
SPACES = ("planar", "spatial")
#: Shape keys of planar scenes, and of spatial scenes.
PLANAR_SHAPES = ("polygon", "circle")
SPATIAL_SHAPES = ("mesh", "box", "sphere", "cylinder", "capsule")
#: Mesh file extensions accepted for ``mesh = "path"`` (those trimesh reads here).
MESH_FORMATS = ("stl", "obj", "ply", "off", "glb", "gltf", "dae")

_SCHEMES = ("auto", "quartic", "classical")
_EXPECT = ("free", "collision")
_POSE_DIM = {"planar": 3, "spatial": 7}
_POINT_DIM = {"planar": 2, "spatial": 3}
_NAME_RE = re.compile(r"[A-Za-z0-9][A-Za-z0-9._-]{0,99}")
_IDENTITY_POSE = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0)

_TOP_KEYS = ("format", "name", "space", "description", "workspace", "body", "obstacles",
             "motion", "check", "plan")
_WORKSPACE_KEYS = ("bounds",)
_MOTION_KEYS = ("poses", "times", "scheme", "file")
_CHECK_KEYS = ("tolerance", "expect")
_PLAN_KEYS = ("start", "goal", "via", "planner", "time_limit", "seed", "planner_iterations",
              "range", "simplify", "margin", "max_keyframes", "max_iterations")
_SECTIONS = ("body", "obstacles", "motion", "plan", "bounds")


class SceneError(RatmotionError):
    """An invalid scene file; ``problems`` holds one ``FILE: field.path: reason`` line each."""


class SceneWarning(UserWarning):
    """A scene was accepted after a harmless correction (e.g. a quaternion normalized)."""


# --------------------------------------------------------------------------------------------
# value objects


def _frozen(a: np.ndarray | None) -> np.ndarray | None:
    if a is None:
        return None
    a = np.array(a, dtype=float)
    a.setflags(write=False)
    return a


def _same(a: Any, b: Any) -> bool:
    if isinstance(a, np.ndarray) or isinstance(b, np.ndarray):
        return (isinstance(a, np.ndarray) and isinstance(b, np.ndarray)
                and a.shape == b.shape and bool(np.array_equal(a, b)))
    if isinstance(a, tuple) and isinstance(b, tuple):
        return len(a) == len(b) and all(_same(x, y) for x, y in zip(a, b))
    return a == b


class _Value:
    """Mixin: field-wise equality that compares numpy arrays by value; arrays stay read-only
    after unpickling."""

    def __eq__(self, other: object) -> bool:
        if type(other) is not type(self):
            return NotImplemented
        return all(_same(getattr(self, f.name), getattr(other, f.name))
                   for f in dataclasses.fields(self))

    __hash__ = None  # type: ignore[assignment]

    def __setstate__(self, state: dict) -> None:
        for key, value in state.items():
            if isinstance(value, np.ndarray):
                value = value.copy()
                value.setflags(write=False)
            elif isinstance(value, tuple):
                value = tuple(_frozen(v) if isinstance(v, np.ndarray) else v for v in value)
            object.__setattr__(self, key, value)


@dataclass(frozen=True, eq=False)
class Shape(_Value):
    """A body or obstacle shape, in its own frame (body) or the world frame (obstacle).

    Attributes
    ----------
    kind : str
        Planar: ``"polygon"`` or ``"circle"``; spatial: ``"mesh"``, ``"box"``, ``"sphere"``,
        ``"cylinder"`` or ``"capsule"``.
    polygon : (n, 2) float or None
        Outer ring without the closing repeat, in the order given.
    holes : tuple of (m, 2) float
        Inner rings of a polygon.
    center : (2,) float or None
        Centre of a planar circle.
    radius : float or None
        Circle, sphere, cylinder and capsule radius.
    mesh_path : Path or None
        Absolute path of a mesh file (existence and format were checked, not its contents).
    box : (3,) float or None
        Full side lengths of a centred box.
    height : float or None
        Cylinder height, or the distance between a capsule's cap centres (as in trimesh).
    pose : (7,) float or None
        Spatial shapes only (always set, identity when omitted): ``[x, y, z, qx, qy, qz, qw]``
        with a unit quaternion, scalar last.
    """

    kind: str
    polygon: np.ndarray | None = None
    holes: tuple[np.ndarray, ...] = ()
    center: np.ndarray | None = None
    radius: float | None = None
    mesh_path: Path | None = None
    box: np.ndarray | None = None
    height: float | None = None
    pose: np.ndarray | None = None

    def __post_init__(self) -> None:
        for name in ("polygon", "center", "box", "pose"):
            object.__setattr__(self, name, _frozen(getattr(self, name)))
        object.__setattr__(self, "holes", tuple(_frozen(h) for h in self.holes))

    def to_shapely(self, quad_segs: int = 16):
        """The planar shape as a shapely geometry (a circle as shapely's *inscribed* buffer:
        geometry code must use the exact circle or a circumscribing polygon for bounds)."""
        if self.kind == "polygon":
            return shapely.Polygon(self.polygon, self.holes)
        if self.kind == "circle":
            return shapely.Point(self.center).buffer(self.radius, quad_segs=quad_segs)
        raise InvalidInputError(f"to_shapely: {self.kind!r} is not a planar shape")


@dataclass(frozen=True, eq=False)
class MotionSection(_Value):
    """``[motion]``: either ``poses`` (n, 3 | 7) with optional ``times`` (n,) strictly
    increasing and an interpolation ``scheme``, or an absolute motion JSON ``file``."""

    poses: np.ndarray | None
    times: np.ndarray | None
    scheme: str
    file: Path | None

    def __post_init__(self) -> None:
        object.__setattr__(self, "poses", _frozen(self.poses))
        object.__setattr__(self, "times", _frozen(self.times))


@dataclass(frozen=True, eq=False)
class CheckSection(_Value):
    """``[check]``: relative witness ``tolerance`` in (0, 1) and the optional ``expect``ed
    verdict (``"free"`` or ``"collision"``), used by batch checks."""

    tolerance: float = 1e-3
    expect: str | None = None


@dataclass(frozen=True, eq=False)
class PlanSection(_Value):
    """``[plan]``: a planning problem from ``start`` to ``goal`` through ``via`` (k, d) poses
    (d = 3 planar, 7 spatial) and the search options (see ``scenes/README.md``)."""

    start: np.ndarray
    goal: np.ndarray
    via: np.ndarray
    planner: str = "RRTConnect"
    time_limit: float = 10.0
    seed: int = 0
    planner_iterations: int | None = None
    range: float | None = None
    simplify: bool = True
    margin: float | None = None
    max_keyframes: int = 100
    max_iterations: int = 20

    def __post_init__(self) -> None:
        for name in ("start", "goal", "via"):
            object.__setattr__(self, name, _frozen(getattr(self, name)))


@dataclass(frozen=True, eq=False)
class Scene(_Value):
    """A validated scene.

    Attributes
    ----------
    path : Path
        The scene file as given to :func:`load_scene` (messages use ``str(path)``).
    name : str
        ``name`` from the file, else the file name's stem (sanitized); matches
        ``[A-Za-z0-9][A-Za-z0-9._-]*`` so that it is safe as a directory name.
    space : str
        ``"planar"`` or ``"spatial"``.
    bounds : (2, d) float or None
        ``[[min...], [max...]]`` from ``[workspace] bounds`` (d = 2 planar, 3 spatial).
    body : Shape or None
    obstacles : tuple of Shape
    motion : MotionSection or None
    check : CheckSection
        Always present (defaults when the file has no ``[check]``).
    plan : PlanSection or None
    """

    path: Path
    name: str
    space: str
    bounds: np.ndarray | None
    body: Shape | None
    obstacles: tuple[Shape, ...]
    motion: MotionSection | None
    check: CheckSection
    plan: PlanSection | None

    def __post_init__(self) -> None:
        object.__setattr__(self, "bounds", _frozen(self.bounds))
        object.__setattr__(self, "obstacles", tuple(self.obstacles))

    @property
    def dim(self) -> int:
        """Dimension of the workspace: 2 (planar) or 3 (spatial)."""
        return _POINT_DIM[self.space]

    def require(self, *sections: str) -> None:
        """Raise :class:`SceneError` with one line ``FILE: SECTION: missing section`` per
        absent section among ``"body"``, ``"obstacles"`` (at least one obstacle),
        ``"motion"``, ``"plan"`` and ``"bounds"`` (``[workspace] bounds``; implied by
        ``"plan"``)."""
        wanted = list(sections)
        if "plan" in wanted and "bounds" not in wanted:
            wanted.append("bounds")
        problems = []
        for section in wanted:
            if section not in _SECTIONS:
                raise InvalidInputError(f"require: unknown section {section!r} "
                                 f"(expected one of {', '.join(_SECTIONS)})")
            missing = {"body": self.body is None, "obstacles": not self.obstacles,
                       "motion": self.motion is None, "plan": self.plan is None,
                       "bounds": self.bounds is None}[section]
            if missing:
                label = "workspace.bounds" if section == "bounds" else section
                note = {"obstacles": " (no [[obstacles]])",
                        "bounds": " (needed by [plan])" if "plan" in sections else ""}
                problems.append(f"{self.path}: {label}: missing section{note.get(section, '')}")
        if problems:
            raise SceneError(*problems)

    def to_dict(self, relative_to: str | Path | None = None) -> dict:
        """The scene as a plain document (see :func:`scene_to_dict`)."""
        return scene_to_dict(self, relative_to)


# --------------------------------------------------------------------------------------------
# validation context and primitive readers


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


def _to_float(v: int | float) -> float:
    try:
        return float(v)
    except OverflowError:  # a huge TOML integer
        return float(np.finfo(float).max) if v > 0 else -float(np.finfo(float).max)


def _check_keys(ctx: _Ctx, table: Mapping, where: str, valid: Sequence[str]) -> set[str]:
    """Report unknown keys with the nearest valid key; return the valid keys suggested (a
    "missing" line for those would repeat the suggestion, so callers skip it)."""
    suggested: set[str] = set()
    for key in table:
        if key in valid:
            continue
        name = f"{where}.{key}" if where else str(key)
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


def _rows(ctx: _Ctx, value: Any, where: str, n: int, what: str, min_rows: int = 0
          ) -> np.ndarray | None:
    """A list of rows, each a list of ``n`` finite numbers; shape (k, n), k >= min_rows."""
    if not isinstance(value, list | tuple):
        ctx.add(where, f"expected an array of {what}, got {_describe(value)}")
        return None
    if len(value) < min_rows:
        ctx.add(where, f"expected at least {min_rows} {what}, got {len(value)}")
        return None
    if _uniform_row_problem(ctx, value, where, n, what, "numbers"):
        return None
    rows = []
    ok = True
    errors = 0
    for i, row in enumerate(value):
        before = len(ctx.problems)
        r = _vector(ctx, row, f"{where}[{i}]", n)
        if r is None:
            ok = False
            errors += 1
            if errors > 3:  # keep the report readable: at most 3 lines per array
                del ctx.problems[before:]
        else:
            rows.append(r)
    if errors > 3:
        ctx.add(where, f"{errors - 3} more invalid entries")
    if not ok:
        return None
    return np.array(rows, dtype=float).reshape(len(rows), n)


# --------------------------------------------------------------------------------------------
# sections


def _file_path(ctx: _Ctx, value: Any, where: str) -> Path | None:
    """A path relative to the scene's folder that names an existing, readable regular file."""
    text = _string(ctx, value, where)
    if text is None:
        return None
    if not text.strip() or "\x00" in text:
        ctx.add(where, "expected a file path, got an empty or invalid string")
        return None
    path = Path(os.path.abspath(ctx.base / Path(text).expanduser()))
    try:
        if not path.exists():
            ctx.add(where, f"file {text!r} does not exist (looked for {path})")
            return None
        if not path.is_file():
            ctx.add(where, f"{text!r} is not a regular file ({path})")
            return None
        with path.open("rb") as stream:
            stream.read(1)
    except OSError as error:
        ctx.add(where, f"cannot read {text!r}: {error.strerror or error}")
        return None
    return path


def _sniff_mesh(path: Path) -> str | None:
    """A reason why ``path`` cannot be a mesh of its extension's format, or None.

    A cheap content check (magic numbers, sizes), not a parse: the geometry layer loads it.
    """
    ext = path.suffix.lower().lstrip(".")
    if ext not in MESH_FORMATS:
        return (f"unsupported mesh format {path.suffix or '(no extension)'!r} "
                f"(expected one of {', '.join('.' + e for e in MESH_FORMATS)})")
    size = path.stat().st_size
    if size == 0:
        return "mesh file is empty"
    with path.open("rb") as stream:
        head = stream.read(4096)
    if ext == "stl":
        if size >= 84:
            n = int.from_bytes(head[80:84], "little")
            if size == 84 + 50 * n and n > 0:
                return None
        if head.lstrip().lower().startswith(b"solid") and b"facet" in head.lower():
            return None
        return "not a valid STL file (neither ASCII 'solid ... facet' nor a binary STL size)"
    if ext == "glb":
        return None if head.startswith(b"glTF") else "not a valid GLB file (no 'glTF' magic)"
    if ext == "ply":
        return None if head.startswith(b"ply") else "not a valid PLY file (no 'ply' header)"
    try:
        text = head.decode("utf-8")
    except UnicodeDecodeError:
        if len(head) == 4096:  # a multi-byte character may be cut at the end
            try:
                text = head[:-4].decode("utf-8")
            except UnicodeDecodeError:
                return f"not a valid {ext.upper()} file (not text)"
        else:
            return f"not a valid {ext.upper()} file (not text)"
    stripped = text.lstrip()
    if ext == "off":
        ok = re.match(r"[A-Z]*OFF", stripped) is not None
    elif ext == "obj":
        ok = re.search(r"(?m)^\s*v\s+\S+\s+\S+\s+\S+", text) is not None
    elif ext == "gltf":
        ok = stripped.startswith("{")
    else:  # dae
        ok = stripped.startswith("<")
    return None if ok else f"not a valid {ext.upper()} file"


def _bounds(ctx: _Ctx, data: Mapping, d: int) -> np.ndarray | None:
    ws = data.get("workspace", _MISSING)
    if ws is _MISSING:
        return None
    ws = _table(ctx, ws, "workspace")
    if ws is None:
        return None
    hinted = _check_keys(ctx, ws, "workspace", _WORKSPACE_KEYS)
    if "bounds" not in ws:
        if "bounds" not in hinted:
            ctx.add("workspace.bounds", "missing")
        return None
    value = ws["bounds"]
    if not isinstance(value, list | tuple) or len(value) != 2:
        ctx.add("workspace.bounds", f"expected [[min {d} numbers], [max {d} numbers]], "
                                    f"got {_describe(value)}"
                + (f" of length {len(value)}" if isinstance(value, list | tuple) else ""))
        return None
    b = _rows(ctx, value, "workspace.bounds", d, "corners")
    if b is None:
        return None
    if np.any(b[0] >= b[1]):
        axis = int(np.argmax(b[0] >= b[1]))
        ctx.add("workspace.bounds", f"min must be < max on every axis "
                                    f"(axis {axis}: {b[0, axis]:g} >= {b[1, axis]:g})")
        return None
    return b


def _ring(ctx: _Ctx, value: Any, where: str) -> np.ndarray | None:
    pts = _rows(ctx, value, where, 2, "points")
    if pts is None:
        return None
    if len(pts) > 1 and np.array_equal(pts[0], pts[-1]):
        pts = pts[:-1]
    if len(pts) < 3:
        ctx.add(where, f"a polygon ring needs at least 3 distinct points, got {len(pts)}")
        return None
    return pts


def _planar_shape(ctx: _Ctx, table: Mapping, where: str) -> Shape | None:
    hinted = _check_keys(ctx, table, where,
                         ("polygon", "holes", "circle") + SPATIAL_SHAPES + ("pose",))
    for key in SPATIAL_SHAPES + ("pose",):
        if key in table:
            ctx.add(f"{where}.{key}", "not a planar shape key (space is 'planar'; planar "
                                      "shapes: polygon with optional holes, or circle)")
    given = [k for k in PLANAR_SHAPES if k in table]
    if len(given) != 1:
        if not any(k in table for k in SPATIAL_SHAPES) and not (
                given == [] and hinted & set(PLANAR_SHAPES)):
            ctx.add(where, "give exactly one of polygon, circle"
                           + (f" (got {' and '.join(given)})" if given else ""))
        return None
    if given[0] == "circle":
        if "holes" in table:
            ctx.add(f"{where}.holes", "only a polygon may have holes")
        circle = _table(ctx, table["circle"], f"{where}.circle")
        if circle is None:
            return None
        hinted = _check_keys(ctx, circle, f"{where}.circle", ("center", "radius"))
        center = radius = None
        for key in ("center", "radius"):
            if key not in circle and key not in hinted:
                ctx.add(f"{where}.circle.{key}", "missing")
        if "center" in circle:
            center = _vector(ctx, circle["center"], f"{where}.circle.center", 2)
        if "radius" in circle:
            radius = _real(ctx, circle["radius"], f"{where}.circle.radius", lo=0.0,
                           lo_open=True)
            if radius is not None and radius < LENGTH_MIN:
                ctx.add(f"{where}.circle.radius", f"{radius:g} is below the smallest "
                                                  f"admissible size {LENGTH_MIN:g}")
                radius = None
        if center is None or radius is None:
            return None
        if np.abs(center).max() + radius > COORD_LIMIT:
            ctx.add(f"{where}.circle", f"extends beyond the coordinate limit {COORD_LIMIT:g}")
            return None
        return Shape("circle", center=center, radius=radius)
    shell = _ring(ctx, table["polygon"], f"{where}.polygon")
    holes: list[np.ndarray] = []
    holes_ok = True
    if "holes" in table:
        value = table["holes"]
        if not isinstance(value, list | tuple):
            ctx.add(f"{where}.holes", f"expected an array of rings, got {_describe(value)}")
            holes_ok = False
        else:
            for i, ring in enumerate(value):
                h = _ring(ctx, ring, f"{where}.holes[{i}]")
                holes_ok &= h is not None
                if h is not None:
                    holes.append(h)
    if shell is None or not holes_ok:
        return None
    return Shape("polygon", polygon=shell, holes=tuple(holes))


def _check_polygons(ctx: _Ctx, shapes: list[tuple[str, Shape]]) -> None:
    """Shapely validity and the minimum area for all polygons at once (vectorized)."""
    polys = [(w, s) for w, s in shapes if s.kind == "polygon"]
    if not polys:
        return
    geoms = np.array([shapely.Polygon(s.polygon, s.holes) for _, s in polys], dtype=object)
    valid = shapely.is_valid(geoms)
    areas = shapely.area(geoms)
    for i in np.flatnonzero(~valid):
        ctx.add(f"{polys[i][0]}.polygon",
                f"invalid polygon: {shapely.is_valid_reason(geoms[i])}")
    for i in np.flatnonzero(valid & (areas < LENGTH_MIN ** 2)):
        ctx.add(f"{polys[i][0]}.polygon", f"polygon area {areas[i]:g} is too small "
                                          f"(at least {LENGTH_MIN ** 2:g})")


def _quaternion_pose(ctx: _Ctx, pose: np.ndarray, where: str) -> np.ndarray | None:
    """Check (and normalize within QUATERNION_TOL) the quaternion part of a 7-vector pose."""
    q = pose[3:]
    norm = float(np.linalg.norm(q))
    if norm == 0.0:
        ctx.add(where, "zero quaternion [qx, qy, qz, qw] (expected a unit quaternion)")
        return None
    if abs(norm - 1.0) > QUATERNION_TOL:
        ctx.add(where, f"not a unit quaternion (norm {norm:.9g}; expected 1 within "
                       f"{QUATERNION_TOL:g})")
        return None
    if norm != 1.0:
        normalized = q / norm
        if not np.array_equal(normalized, q):
            ctx.warn(where, f"quaternion normalized (norm was {norm:.17g})")
        pose = np.concatenate([pose[:3], normalized])
    return pose


def _pose(ctx: _Ctx, value: Any, where: str, space: str) -> np.ndarray | None:
    n = _POSE_DIM[space]
    what = "numbers [x, y, phi]" if n == 3 else "numbers [x, y, z, qx, qy, qz, qw]"
    p = _vector(ctx, value, where, n, what)
    if p is not None and n == 7:
        p = _quaternion_pose(ctx, p, where)
    return p


def _poses(ctx: _Ctx, value: Any, where: str, space: str, min_rows: int) -> np.ndarray | None:
    n = _POSE_DIM[space]
    if not isinstance(value, list | tuple):
        ctx.add(where, f"expected an array of poses, got {_describe(value)}")
        return None
    if len(value) < min_rows:
        ctx.add(where, f"expected at least {min_rows} poses, got {len(value)}")
        return None
    item = "numbers [x, y, phi]" if n == 3 else "numbers [x, y, z, qx, qy, qz, qw]"
    if _uniform_row_problem(ctx, value, where, n, "poses", item):
        return None
    rows, errors = [], 0
    for i, row in enumerate(value):
        before = len(ctx.problems)
        p = _pose(ctx, row, f"{where}[{i}]", space)
        if p is None:
            errors += 1
            if errors > 3:
                del ctx.problems[before:]
        else:
            rows.append(p)
    if errors > 3:
        ctx.add(where, f"{errors - 3} more invalid poses")
    return None if errors else np.array(rows, dtype=float).reshape(len(rows), n)


def _same_pose(a: np.ndarray, b: np.ndarray) -> bool:
    if len(a) == 3:
        return bool(np.array_equal(a, b))
    return bool(np.array_equal(a[:3], b[:3]) and abs(abs(float(a[3:] @ b[3:])) - 1.0) <= 1e-15)


def _repeats(ctx: _Ctx, poses: np.ndarray, names: Sequence[str]) -> bool:
    """Report consecutive equal poses (and an entirely stationary sequence); True if any."""
    same = [i for i in range(1, len(poses)) if _same_pose(poses[i - 1], poses[i])]
    if not same:
        return False
    if len(same) == len(poses) - 1:
        ctx.add(names[0].split("[")[0], "all poses are equal (a zero-length motion)")
    else:
        for i in same:
            ctx.add(names[i], f"repeats the previous pose {names[i - 1]} (consecutive poses "
                              "must differ)")
    return True


def _spatial_shape(ctx: _Ctx, table: Mapping, where: str) -> Shape | None:
    hinted = _check_keys(ctx, table, where,
                         SPATIAL_SHAPES + ("pose",) + PLANAR_SHAPES + ("holes",))
    for key in PLANAR_SHAPES + ("holes",):
        if key in table:
            ctx.add(f"{where}.{key}", "not a spatial shape key (space is 'spatial'; spatial "
                                      "shapes: mesh, box, sphere, cylinder, capsule)")
    pose = np.array(_IDENTITY_POSE)
    if "pose" in table:
        pose = _pose(ctx, table["pose"], f"{where}.pose", "spatial")
    given = [k for k in SPATIAL_SHAPES if k in table]
    if len(given) != 1:
        if not any(k in table for k in PLANAR_SHAPES + ("holes",)) and not (
                given == [] and hinted & set(SPATIAL_SHAPES)):
            ctx.add(where, "give exactly one of mesh, box, sphere, cylinder, capsule"
                           + (f" (got {' and '.join(given)})" if given else ""))
        return None
    kind = given[0]
    value = table[kind]
    here = f"{where}.{kind}"
    shape = None

    def size(v: Any, w: str) -> float | None:
        x = _real(ctx, v, w, lo=0.0, lo_open=True)
        if x is not None and x < LENGTH_MIN:
            ctx.add(w, f"{x:g} is below the smallest admissible size {LENGTH_MIN:g}")
            return None
        return x

    if kind == "mesh":
        path = _file_path(ctx, value, here)
        if path is not None:
            reason = _sniff_mesh(path)
            if reason is not None:
                ctx.add(here, f"{value!r}: {reason}")
            else:
                shape = Shape("mesh", mesh_path=path)
    elif kind == "box":
        b = _vector(ctx, value, here, 3, "side lengths [lx, ly, lz]")
        if b is not None:
            small = b < LENGTH_MIN
            if small.any():
                i = int(np.argmax(small))
                ctx.add(f"{here}[{i}]", f"side length must be >= {LENGTH_MIN:g}, got {b[i]:g}")
            else:
                shape = Shape("box", box=b)
    elif kind == "sphere":
        r = size(value, here)
        if r is not None:
            shape = Shape("sphere", radius=r)
    else:  # cylinder, capsule
        t = _table(ctx, value, here)
        if t is not None:
            hinted = _check_keys(ctx, t, here, ("radius", "height"))
            r = h = None
            for key in ("radius", "height"):
                if key not in t and key not in hinted:
                    ctx.add(f"{here}.{key}", "missing")
            if "radius" in t:
                r = size(t["radius"], f"{here}.radius")
            if "height" in t:
                h = size(t["height"], f"{here}.height")
            if r is not None and h is not None:
                shape = Shape(kind, radius=r, height=h)
    if shape is None or pose is None:
        return None
    return dataclasses.replace(shape, pose=pose)


def _shape(ctx: _Ctx, value: Any, where: str, space: str) -> Shape | None:
    table = _table(ctx, value, where)
    if table is None:
        return None
    if space == "planar":
        return _planar_shape(ctx, table, where)
    return _spatial_shape(ctx, table, where)


def _motion(ctx: _Ctx, data: Mapping, space: str) -> MotionSection | None:
    if "motion" not in data:
        return None
    m = _table(ctx, data["motion"], "motion")
    if m is None:
        return None
    hinted = _check_keys(ctx, m, "motion", _MOTION_KEYS)
    has_poses, has_file = "poses" in m, "file" in m
    if has_poses == has_file and not (not has_poses and hinted & {"poses", "file"}):
        ctx.add("motion", "give exactly one of poses, file"
                          + (" (got both)" if has_poses else " (got neither)"))
    scheme = "auto"
    if "scheme" in m:
        scheme = _string(ctx, m["scheme"], "motion.scheme", _SCHEMES)
        if scheme is not None and space == "spatial" and scheme != "auto":
            ctx.add("motion.scheme", f"spatial scenes take scheme 'auto' only, got {scheme!r}")
            scheme = None
        if has_file and not has_poses:
            ctx.add("motion.scheme", "only with poses (a motion file is not interpolated)")
    if "times" in m and has_file and not has_poses:
        ctx.add("motion.times", "only with poses (a motion file carries its own knots)")
    poses = times = path = None
    ok = has_poses != has_file and scheme is not None
    if has_poses:
        poses = _poses(ctx, m["poses"], "motion.poses", space, 2)
        if poses is not None and _repeats(
                ctx, poses, [f"motion.poses[{i}]" for i in range(len(poses))]):
            poses = None
        ok &= poses is not None
        if "times" in m:
            value = m["times"]
            if not isinstance(value, list | tuple):
                ctx.add("motion.times", f"expected an array of numbers, got {_describe(value)}")
                ok = False
            else:
                n = len(value) if poses is None else len(poses)
                times = _vector(ctx, value, "motion.times", n, "times (one per pose)")
                if times is not None and np.any(np.diff(times) <= 0):
                    i = int(np.argmax(np.diff(times) <= 0)) + 1
                    ctx.add(f"motion.times[{i}]", f"times must be strictly increasing "
                                                  f"({times[i - 1]:g} then {times[i]:g})")
                    times = None
                ok &= times is not None
    if has_file and not has_poses:
        path = _file_path(ctx, m["file"], "motion.file")
        if path is not None:
            _check_motion_file(ctx, path, space)
        ok &= path is not None
    if not ok:
        return None
    return MotionSection(poses=poses, times=times, scheme=scheme, file=path)


def _check_motion_file(ctx: _Ctx, path: Path, space: str) -> None:
    """Parse the motion JSON file so that a garbage motion file is reported at load time."""
    try:
        raw = path.read_bytes()
        doc = json.loads(raw.decode("utf-8"), object_pairs_hook=_json_object)
    except UnicodeDecodeError:
        ctx.add("motion.file", f"{path.name}: not UTF-8 text (expected a motion JSON file)")
        return
    except _DuplicateKey as dup:
        ctx.add("motion.file", f"{path.name}: invalid JSON: duplicate key {dup.key!r}")
        return
    except json.JSONDecodeError as error:
        ctx.add("motion.file", f"{path.name}: invalid JSON: {error.msg} "
                               f"(at line {error.lineno}, column {error.colno})")
        return
    except (OSError, RecursionError, ValueError) as error:
        ctx.add("motion.file", f"{path.name}: cannot read: {error}")
        return
    if not isinstance(doc, dict):
        ctx.add("motion.file", f"{path.name}: expected a JSON object (a motion), "
                               f"got {_describe(doc)}")
        return
    file_space = doc.get("space", "planar")
    fits = {"planar": ("planar",), "spatial": ("spatial", "spherical")}[space]
    if isinstance(file_space, str) and file_space in ("planar", "spherical", "spatial") \
            and file_space not in fits:
        ctx.add("motion.file", f"{path.name}: a {file_space!r} motion does not fit a "
                               f"{space!r} scene")
        return
    from ratmotion.motions.motion_json import motion_from_json

    try:
        motion_from_json(doc, source=path.name)
    except RatmotionError as error:
        for line in error.problems:
            ctx.add("motion.file", line)
    except ImportError:  # the spatial motion module is not available: checked when used
        pass
    except (TypeError, KeyError, IndexError, AttributeError) as error:
        ctx.add("motion.file", f"{path.name}: not a valid motion JSON document ({error})")


def _check(ctx: _Ctx, data: Mapping) -> CheckSection:
    if "check" not in data:
        return CheckSection()
    c = _table(ctx, data["check"], "check")
    if c is None:
        return CheckSection()
    _check_keys(ctx, c, "check", _CHECK_KEYS)
    tol = 1e-3
    if "tolerance" in c:
        tol = _real(ctx, c["tolerance"], "check.tolerance", lo=0.0, lo_open=True, hi=1.0,
                    hi_open=True)
        if tol is not None and tol < 1e-12:
            ctx.add("check.tolerance", f"{tol:g} is below the smallest admissible 1e-12")
        tol = 1e-3 if tol is None else tol
    expect = None
    if "expect" in c:
        expect = _string(ctx, c["expect"], "check.expect", _EXPECT)
    return CheckSection(tolerance=tol, expect=expect)


def _plan(ctx: _Ctx, data: Mapping, space: str, bounds: np.ndarray | None
          ) -> PlanSection | None:
    if "plan" not in data:
        return None
    p = _table(ctx, data["plan"], "plan")
    if p is None:
        return None
    before = len(ctx.problems)
    hinted = _check_keys(ctx, p, "plan", _PLAN_KEYS)
    values: dict[str, Any] = {}
    for key in ("start", "goal"):
        if key not in p:
            if key not in hinted:
                ctx.add(f"plan.{key}", "missing")
        else:
            values[key] = _pose(ctx, p[key], f"plan.{key}", space)
    d = _POSE_DIM[space]
    via = np.zeros((0, d))
    if "via" in p:
        via = _poses(ctx, p["via"], "plan.via", space, 0)
    values["via"] = via
    if "planner" in p:
        name = _string(ctx, p["planner"], "plan.planner")
        if name is not None and not re.fullmatch(r"[A-Za-z][A-Za-z0-9_]*", name):
            ctx.add("plan.planner", f"{name!r} is not an OMPL planner name")
        values["planner"] = name
    if "time_limit" in p:
        values["time_limit"] = _real(ctx, p["time_limit"], "plan.time_limit", lo=0.0,
                                     lo_open=True, hi=1e6)
    if "seed" in p:
        values["seed"] = _integer(ctx, p["seed"], "plan.seed", lo=0, hi=2 ** 32 - 1)
    if "planner_iterations" in p:
        values["planner_iterations"] = _integer(ctx, p["planner_iterations"],
                                                "plan.planner_iterations", lo=1)
    if "range" in p:
        values["range"] = _real(ctx, p["range"], "plan.range", lo=0.0, lo_open=True)
    if "simplify" in p:
        values["simplify"] = _boolean(ctx, p["simplify"], "plan.simplify")
    if "margin" in p:
        values["margin"] = _real(ctx, p["margin"], "plan.margin", lo=0.0)
    if "max_keyframes" in p:
        values["max_keyframes"] = _integer(ctx, p["max_keyframes"], "plan.max_keyframes", lo=2)
    if "max_iterations" in p:
        values["max_iterations"] = _integer(ctx, p["max_iterations"], "plan.max_iterations",
                                            lo=0)
    if len(ctx.problems) > before:
        return None
    # the sequence start, via..., goal: in bounds and without consecutive repeats
    seq = np.vstack([values["start"][None], via, values["goal"][None]])
    names = ["plan.start"] + [f"plan.via[{i}]" for i in range(len(via))] + ["plan.goal"]
    if bounds is not None:
        dim = bounds.shape[1]
        pos = seq[:, :dim]
        outside = np.any((pos < bounds[0]) | (pos > bounds[1]), axis=1)
        for i in np.flatnonzero(outside):
            coords = ", ".join(f"{c:g}" for c in pos[i])
            ctx.add(names[i], f"position ({coords}) outside workspace.bounds")
    same = [i for i in range(1, len(seq)) if _same_pose(seq[i - 1], seq[i])]
    for i in same:
        ctx.add(names[i], f"equals the previous pose {names[i - 1]}")
    if len(ctx.problems) > before:
        return None
    return PlanSection(**values)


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


def _pose_list(p: np.ndarray) -> list:
    return [float(x) for x in p]


def _shape_dict(s: Shape, rel) -> dict:
    if s.kind == "polygon":
        out: dict = {"polygon": s.polygon.tolist()}
        if s.holes:
            out["holes"] = [h.tolist() for h in s.holes]
        return out
    if s.kind == "circle":
        return {"circle": {"center": s.center.tolist(), "radius": s.radius}}
    if s.kind == "mesh":
        out = {"mesh": rel(s.mesh_path)}
    elif s.kind == "box":
        out = {"box": s.box.tolist()}
    elif s.kind == "sphere":
        out = {"sphere": s.radius}
    else:
        out = {s.kind: {"radius": s.radius, "height": s.height}}
    if s.pose is not None and not np.array_equal(s.pose, _IDENTITY_POSE):
        out["pose"] = _pose_list(s.pose)
    return out


def scene_to_dict(scene: Scene, relative_to: str | Path | None = None) -> dict:
    """The scene as a plain document that :func:`parse_scene` reads back to an equal scene.

    Absent optional values are omitted (TOML has no null).  File paths (motion file, meshes)
    are written relative to ``relative_to`` (default: the scene's folder), so that writing the
    document next to ``scene.path`` keeps them valid.
    """
    base = Path(os.path.abspath(scene.path.parent if relative_to is None else relative_to))

    def rel(p: Path) -> str:
        return Path(os.path.relpath(p, base)).as_posix()

    doc: dict = {"format": FORMAT, "name": scene.name, "space": scene.space}
    if scene.bounds is not None:
        doc["workspace"] = {"bounds": scene.bounds.tolist()}
    if scene.body is not None:
        doc["body"] = _shape_dict(scene.body, rel)
    if scene.obstacles:
        doc["obstacles"] = [_shape_dict(s, rel) for s in scene.obstacles]
    if scene.motion is not None:
        m = scene.motion
        if m.file is not None:
            doc["motion"] = {"file": rel(m.file)}
        else:
            doc["motion"] = {"poses": m.poses.tolist(), "scheme": m.scheme}
            if m.times is not None:
                doc["motion"]["times"] = m.times.tolist()
    check: dict = {"tolerance": scene.check.tolerance}
    if scene.check.expect is not None:
        check["expect"] = scene.check.expect
    doc["check"] = check
    if scene.plan is not None:
        p = scene.plan
        plan: dict = {"start": _pose_list(p.start), "goal": _pose_list(p.goal)}
        if len(p.via):
            plan["via"] = p.via.tolist()
        for f in dataclasses.fields(p):
            if f.name in ("start", "goal", "via"):
                continue
            value = getattr(p, f.name)
            if value is not None:
                plan[f.name] = value
        doc["plan"] = plan
    return doc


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
