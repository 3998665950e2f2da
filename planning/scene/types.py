"""Scene value types: the format's constants, its errors and the immutable scene objects.

The validated form of a scene file (format ``ratmotion-scene/1``): the documented limits and
key tuples, :class:`SceneError` and :class:`SceneWarning`, the frozen value classes
(:class:`Shape`, :class:`MotionSection`, :class:`CheckSection`, :class:`PlanSection`,
:class:`Scene`) whose numpy arrays are read-only and compare by value, and
:func:`scene_to_dict`, their plain-document form (it lives here because
:meth:`Scene.to_dict` calls it).

Nothing here validates input; the readers are in :mod:`ratmotion.planning.scene.fields` and
:mod:`ratmotion.planning.scene.sections`.  Import these names from
:mod:`ratmotion.planning.scene.loader`, which re-exports them.

See Also
--------
ratmotion.planning.scene.loader : loading, parsing and writing scene files.
"""

from __future__ import annotations

import dataclasses
import os
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Sequence

import numpy as np
import shapely

from ratmotion.errors import InvalidInputError, RatmotionError, SceneError, SceneWarning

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
    "multipolygon_parts",
    "MotionSection",
    "CheckSection",
    "PlanSection",
    "Scene",
    "scene_to_dict",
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
PLANAR_SHAPES = ("polygon", "polygons", "circle")
SPATIAL_SHAPES = ("mesh", "box", "sphere", "cylinder", "capsule")
#: Mesh file extensions accepted for ``mesh = "path"`` (those trimesh reads here).
MESH_FORMATS = ("stl", "obj", "ply", "off", "glb", "gltf", "dae")

_SCHEMES = ("auto", "quartic", "classical")
#: ``[motion] lambda_rule`` values: the readings of Wagner's eq. 31 (the same tuple as
#: ``ratmotion.motions.quartic.LAMBDA_RULES``, kept here so that reading a scene imports no
#: interpolation code).
_LAMBDA_RULES = ("projection", "chart")
_EXPECT = ("free", "collision")
_POSE_DIM = {"planar": 3, "spatial": 7}
_POINT_DIM = {"planar": 2, "spatial": 3}
_NAME_RE = re.compile(r"[A-Za-z0-9][A-Za-z0-9._-]{0,99}")
_IDENTITY_POSE = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0)

_TOP_KEYS = ("format", "name", "space", "description", "workspace", "body", "obstacles",
             "motion", "check", "plan")
_WORKSPACE_KEYS = ("bounds",)
_MOTION_KEYS = ("poses", "times", "scheme", "file", "closed", "lambda_rule")
_CHECK_KEYS = ("tolerance", "expect")
_PLAN_KEYS = ("start", "goal", "via", "planner", "time_limit", "seed", "planner_iterations",
              "range", "simplify", "margin", "max_keyframes", "max_iterations", "scheme",
              "max_speed", "max_acceleration", "max_angular_speed", "max_angular_acceleration",
              "timing")
_SECTIONS = ("body", "obstacles", "motion", "plan", "bounds")


# --------------------------------------------------------------------------------------------
# value objects


def _frozen(a: np.ndarray | None) -> np.ndarray | None:
    if a is None:
        return None
    a = np.array(a, dtype=float)
    a.setflags(write=False)
    return a


def multipolygon_parts(shells: Sequence[np.ndarray], holes: Sequence[np.ndarray]
                       ) -> list[shapely.Polygon]:
    """The polygons of a body of several polygons: each shell with the holes that lie inside
    it (a hole goes to the first shell containing a point of it within the shell; a hole
    inside no shell is kept with the first, where shapely reports it as invalid)."""
    shells_p = [shapely.Polygon(s) for s in shells]
    own: list[list[np.ndarray]] = [[] for _ in shells]
    for h in holes:
        probe = shapely.Polygon(h).representative_point() if len(h) >= 3 else None
        k = next((i for i, sp in enumerate(shells_p)
                  if probe is not None and sp.is_valid and sp.contains(probe)), 0)
        own[k].append(h)
    return [shapely.Polygon(s, own[i]) for i, s in enumerate(shells)]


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
        Inner rings of a polygon (of a body of several polygons: every hole, each inside one
        of ``parts``).
    parts : tuple of (n, 2) float
        The outer rings of a body of several polygons (``polygons = [...]``, one rigid body;
        ``polygon`` is then the first of them); empty for a single polygon.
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
    solid : bool or None
        A mesh's ``solid = true | false``: a solid (inside counts) or a surface (a triangle
        soup); None when not given (a solid when the mesh is closed and consistently
        oriented, see :mod:`ratmotion.geometry.mesh_semantics`).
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
    solid: bool | None = None
    parts: tuple[np.ndarray, ...] = ()

    def __post_init__(self) -> None:
        for name in ("polygon", "center", "box", "pose"):
            object.__setattr__(self, name, _frozen(getattr(self, name)))
        object.__setattr__(self, "holes", tuple(_frozen(h) for h in self.holes))
        object.__setattr__(self, "parts", tuple(_frozen(p) for p in self.parts))

    def to_shapely(self, quad_segs: int = 16):
        """The planar shape as a shapely geometry (a circle as shapely's *inscribed* buffer:
        geometry code must use the exact circle or a circumscribing polygon for bounds)."""
        if self.kind == "polygon" and self.parts:
            return shapely.MultiPolygon(multipolygon_parts(self.parts, self.holes))
        if self.kind == "polygon":
            return shapely.Polygon(self.polygon, self.holes)
        if self.kind == "circle":
            return shapely.Point(self.center).buffer(self.radius, quad_segs=quad_segs)
        raise InvalidInputError(f"to_shapely: {self.kind!r} is not a planar shape")


@dataclass(frozen=True, eq=False)
class MotionSection(_Value):
    """``[motion]``: either ``poses`` (n, 3 | 7) with optional ``times`` (n,) strictly
    increasing and an interpolation ``scheme``, or an absolute motion JSON ``file``.

    ``closed``: the poses form a closed sequence (the last repeats the first, its angle plus
    2 pi k) interpolated by a motion that is C2 across the seam (planar, quartic scheme);
    ``lambda_rule``: the quartic scheme's reading of eq. 31 (``"projection"`` or ``"chart"``,
    None for the scheme's default)."""

    poses: np.ndarray | None
    times: np.ndarray | None
    scheme: str
    file: Path | None
    closed: bool = False
    lambda_rule: str | None = None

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
    scheme: str = "best"
    max_speed: float | None = None
    max_acceleration: float | None = None
    max_angular_speed: float | None = None
    max_angular_acceleration: float | None = None
    timing: str = "uniform"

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
# plain-document form (read back by parse_scene)


def _pose_list(p: np.ndarray) -> list:
    return [float(x) for x in p]


def _shape_dict(s: Shape, rel) -> dict:
    if s.kind == "polygon":
        out: dict = ({"polygons": [p.tolist() for p in s.parts]} if s.parts
                     else {"polygon": s.polygon.tolist()})
        if s.holes:
            out["holes"] = [h.tolist() for h in s.holes]
        return out
    if s.kind == "circle":
        return {"circle": {"center": s.center.tolist(), "radius": s.radius}}
    if s.kind == "mesh":
        out = {"mesh": rel(s.mesh_path)}
        if s.solid is not None:
            out["solid"] = s.solid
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
            if m.closed:
                doc["motion"]["closed"] = True
            if m.lambda_rule is not None:
                doc["motion"]["lambda_rule"] = m.lambda_rule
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
