"""MoveIt planning-scene text files (``.scene``): import as spatial obstacles, and export.

MoveIt writes and reads these files with ``PlanningScene::saveGeometryToStream`` and
``PlanningScene::loadGeometryFromStream`` (shape text by geometric_shapes' ``saveAsText`` and
``constructShapeFromText``).  The grammar read here, both of its versions, is written down in
``docs/moveit_scene.md``.  In short::

    scene name                      (one line, any text)
    * object id                     (one line per object: "*" then the id, the rest of the line)
    x y z                           (object pose; new format only)
    qx qy qz qw
    N                               (number of shapes)
    <shape>                         (N times: a shape, its pose relative to the object, a colour)
    x y z
    qx qy qz qw
    r g b a
    M                               (number of subframes; new format only)
    <name> x y z qx qy qz qw        (M times)
    .                               (end of the geometry)

with ``<shape>`` one of ``box lx ly lz``, ``sphere r``, ``cylinder r length``, ``cone r
length``, ``plane a b c d`` and ``mesh V T`` followed by V vertices ``x y z`` and T triangles
``i j k`` (0-based).  Values are separated by any white space, as a C++ stream reads them.

Every shape becomes one obstacle with the pose ``object_pose * shape_pose``.  Boxes, spheres
and cylinders map to the scene primitives of the same name (MoveIt's cylinder is along z,
centred, ``length`` its full height, as in ratmotion); meshes are written as OBJ files next
to the scene.  Cones and planes have no ratmotion counterpart and are refused with one line
naming the shape.  Colours and subframes are read and dropped.

The export :func:`scene_to_moveit` writes the new format (object pose = obstacle pose, one
shape per object at the identity, colour ``0 0 0 0``, no subframes); capsules have no MoveIt
counterpart and are refused.
"""

from __future__ import annotations

import re
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ratmotion.errors import InvalidInputError, SceneError

__all__ = ["MoveItShape", "MoveItObject", "MoveItScene", "DEFAULT_BODY", "QUATERNION_TOL",
           "parse_moveit_scene", "read_moveit_scene", "quaternion_multiply", "compose_poses", "parse_body_spec", "moveit_to_scene_dict",
           "import_moveit", "scene_to_moveit"]

#: The body of an imported scene when none is given: a sphere of radius 0.05 (MoveIt scenes
#: carry no moving body).
DEFAULT_BODY = "sphere:0.05"
#: Largest deviation of a quaternion's norm from 1 that is accepted (and normalized): MoveIt
#: prints six significant digits, which leaves up to about 1e-6.
QUATERNION_TOL = 1e-5
#: Largest vertex or triangle count of one mesh accepted (a guard against garbage counts).
MAX_MESH_COUNT = 10_000_000

_SHAPE_ARITY = {"box": 3, "sphere": 1, "cylinder": 2, "cone": 2, "plane": 4}
_IDENTITY = np.array([0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0])


@dataclass(frozen=True)
class MoveItShape:
    """One shape of a MoveIt object.

    Attributes
    ----------
    kind : str
        ``"box"``, ``"sphere"``, ``"cylinder"``, ``"cone"``, ``"plane"`` or ``"mesh"``.
    values : tuple of float
        The numbers after the type as written (box sizes, radius, radius and length, plane
        coefficients); empty for a mesh.
    pose : (7,) float
        ``[x, y, z, qx, qy, qz, qw]`` relative to the object (unit quaternion).
    line : int
        1-based line of the type word.
    vertices : (V, 3) float or None
        Mesh vertices.
    triangles : (T, 3) int or None
        Mesh triangles (0-based vertex indices).
    """

    kind: str
    values: tuple[float, ...]
    pose: np.ndarray
    line: int
    vertices: np.ndarray | None = None
    triangles: np.ndarray | None = None


@dataclass(frozen=True)
class MoveItObject:
    """A MoveIt collision object: an id, its pose (identity in the old format) and shapes."""

    id: str
    pose: np.ndarray
    shapes: tuple[MoveItShape, ...]
    line: int


@dataclass(frozen=True)
class MoveItScene:
    """A parsed ``.scene`` file: its name, its objects and whether it uses the new format
    (object poses and subframes)."""

    name: str
    objects: tuple[MoveItObject, ...]
    new_format: bool = True
    source: str = "<string>"
    extra: dict = field(default_factory=dict)


class _Tokens:
    """White-space separated tokens with their 1-based line numbers, read as a C++ stream
    reads them; ``rest_of_line`` gives what ``std::getline`` would after a token."""

    def __init__(self, lines: list[str], start: int, source: str) -> None:
        self.lines = lines
        self.source = source
        self.items: list[tuple[str, int, int]] = []  # token, line index, end column
        for i in range(start, len(lines)):
            for m in re.finditer(r"\S+", lines[i]):
                self.items.append((m.group(), i, m.end()))
        self.pos = 0

    def error(self, line: int, reason: str) -> SceneError:
        return SceneError(f"{self.source}:{line}: {reason}")

    def last_line(self) -> int:
        if self.pos < len(self.items):
            return self.items[self.pos][1] + 1
        return len(self.lines)

    def word(self, what: str) -> tuple[str, int]:
        if self.pos >= len(self.items):
            raise self.error(len(self.lines), f"unexpected end of file: expected {what} "
                             "(a MoveIt scene ends with a line '.')")
        tok, i, _ = self.items[self.pos]
        self.pos += 1
        return tok, i + 1

    def number(self, what: str) -> float:
        tok, line = self.word(what)
        try:
            x = float(tok)
        except ValueError:
            raise self.error(line, f"{what}: expected a number, found {tok!r}") from None
        if not np.isfinite(x):
            raise self.error(line, f"{what}: not finite ({tok})")
        return x

    def count(self, what: str, limit: int = MAX_MESH_COUNT) -> int:
        tok, line = self.word(what)
        if not re.fullmatch(r"\+?\d+", tok):
            raise self.error(line, f"{what}: expected a non-negative integer, found {tok!r}")
        n = int(tok)
        if n > limit:
            raise self.error(line, f"{what}: {n} is more than {limit}")
        return n

    def rest_of_line(self) -> tuple[str, int]:
        """The rest of the line of the last token read (stripped); skips its other tokens."""
        _, i, end = self.items[self.pos - 1]
        while self.pos < len(self.items) and self.items[self.pos][1] == i:
            self.pos += 1
        return self.lines[i][end:].strip(), i + 1

    def pose(self, what: str) -> np.ndarray:
        line = self.last_line()
        v = np.array([self.number(f"{what} {c}") for c in ("x", "y", "z", "qx", "qy", "qz", "qw")])
        n = float(np.linalg.norm(v[3:]))
        if abs(n - 1.0) > QUATERNION_TOL:
            raise self.error(line, f"{what}: quaternion (qx qy qz qw) {v[3:].tolist()} has norm "
                             f"{n:.9g}, not 1 (within {QUATERNION_TOL:g})")
        v[3:] = _unit(v[3:])
        return v


def _unit(q: np.ndarray) -> np.ndarray:
    """``q`` scaled to norm 1, repeated until the scene loader's own normalization leaves it
    unchanged (so that an imported pose loads without a normalization warning)."""
    q = np.asarray(q, float)
    for _ in range(8):
        n = float(np.linalg.norm(q))
        if n == 1.0 or np.array_equal(q / n, q):
            break
        q = q / n
    return q


def quaternion_multiply(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Hamilton product of two quaternions ``[x, y, z, w]`` (scalar last)."""
    ax, ay, az, aw = a
    bx, by, bz, bw = b
    return np.array([aw * bx + ax * bw + ay * bz - az * by,
                     aw * by - ax * bz + ay * bw + az * bx,
                     aw * bz + ax * by - ay * bx + az * bw,
                     aw * bw - ax * bx - ay * by - az * bz])


def _rotate(q: np.ndarray, v: np.ndarray) -> np.ndarray:
    u, w = q[:3], q[3]
    return v + 2.0 * np.cross(u, np.cross(u, v) + w * v)


def compose_poses(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """The pose ``a * b`` (``b`` given in the frame of ``a``), both ``[x, y, z, qx, qy, qz, qw]``."""
    q = _unit(quaternion_multiply(a[3:], b[3:]))
    return np.concatenate([a[:3] + _rotate(a[3:], b[:3]), q])


def _shape(tok: _Tokens, where: str) -> MoveItShape:
    kind, line = tok.word(f"{where} type")
    if kind in _SHAPE_ARITY:
        values = tuple(tok.number(f"{where} ({kind}) value {k + 1}") for k in range(_SHAPE_ARITY[kind]))
        verts = tris = None
    elif kind == "mesh":
        nv = tok.count(f"{where} (mesh) vertex count")
        nt = tok.count(f"{where} (mesh) triangle count")
        verts = np.array([tok.number(f"{where} (mesh) vertex {i} coordinate")
                          for i in range(3 * nv)]).reshape(nv, 3)
        tris = np.array([tok.count(f"{where} (mesh) triangle {i // 3} index")
                         for i in range(3 * nt)], dtype=np.int64).reshape(nt, 3)
        if nt and int(tris.max()) >= nv:
            raise tok.error(line, f"{where} (mesh): triangle index {int(tris.max())} >= vertex "
                            f"count {nv}")
        values = ()
    else:
        known = ", ".join([*_SHAPE_ARITY, "mesh"])
        raise tok.error(line, f"{where}: unknown shape type {kind!r} (MoveIt's are {known})")
    pose = tok.pose(f"{where} pose")
    for c in ("r", "g", "b", "a"):
        tok.number(f"{where} colour {c}")
    return MoveItShape(kind, values, pose, line, verts, tris)


def parse_moveit_scene(text: str, source: str = "<string>") -> MoveItScene:
    """Parse the text of a MoveIt ``.scene`` file (either format version).

    Parameters
    ----------
    text : str
        The file's text.
    source : str
        The name used in error messages (``SOURCE:LINE: reason``).

    Raises
    ------
    SceneError
        One line naming the file, the line and the reason, for the first problem.
    """
    lines = text.lstrip("\ufeff").splitlines()
    if not lines:
        raise SceneError(f"{source}:1: empty file (a MoveIt scene starts with its name)")
    name = lines[0].strip()
    # MoveIt's own test: the line after the first '*' line holds spaces in the new format
    # (an object position) and a shape count in the old one
    new_format = True
    for i in range(1, len(lines)):
        if lines[i][:1] == "*":
            nxt = lines[i + 1].strip() if i + 1 < len(lines) else ""
            new_format = " " in nxt or "\t" in nxt
            break
    tok = _Tokens(lines, 1, source)
    objects = []
    while True:
        marker, line = tok.word("'*' (an object) or '.' (the end)")
        if marker == ".":
            break
        if marker != "*":
            raise tok.error(line, f"unknown marker {marker!r}: expected '*' (an object) or '.' "
                            "(the end)")
        oid, _ = tok.rest_of_line()
        if not oid:
            raise tok.error(line, "object without an id after '*'")
        where = f"object {oid!r}"
        pose = tok.pose(f"{where} pose") if new_format else _IDENTITY.copy()
        n = tok.count(f"{where} shape count", 1_000_000)
        shapes = tuple(_shape(tok, f"{where} shape {k}") for k in range(n))
        if new_format:
            for k in range(tok.count(f"{where} subframe count", 1_000_000)):
                tok.word(f"{where} subframe {k} name")
                tok.pose(f"{where} subframe {k} pose")
        objects.append(MoveItObject(oid, pose, shapes, line))
    if tok.pos < len(tok.items):
        _, i, _ = tok.items[tok.pos]
        raise tok.error(i + 1, "text after the end marker '.'")
    return MoveItScene(name, tuple(objects), new_format, source)


def read_moveit_scene(path: str | Path) -> MoveItScene:
    """Read and parse a ``.scene`` file (see :func:`parse_moveit_scene`).

    Raises
    ------
    SceneError, OSError
    """
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except UnicodeDecodeError as error:
        raise SceneError(f"{path}:1: not UTF-8 text ({error.reason})") from None
    return parse_moveit_scene(text, str(path))


def parse_body_spec(spec: str) -> dict:
    """A scene body table from ``box:LX,LY,LZ``, ``sphere:R``, ``cylinder:R,H``,
    ``capsule:R,H`` or ``mesh:PATH``.

    Raises
    ------
    InvalidInputError
        Naming ``--body`` and the reason.
    """
    kind, _, rest = spec.partition(":")
    kind = kind.strip().lower()
    if kind == "mesh":
        if not rest.strip():
            raise InvalidInputError("--body: mesh:PATH needs a path")
        return {"mesh": rest.strip()}
    arity = {"box": 3, "sphere": 1, "cylinder": 2, "capsule": 2}
    if kind not in arity:
        raise InvalidInputError(f"--body: {spec!r}: expected box:LX,LY,LZ, sphere:R, cylinder:R,H, "
                                "capsule:R,H or mesh:PATH")
    try:
        v = [float(x) for x in rest.split(",")]
    except ValueError:
        raise InvalidInputError(f"--body: {spec!r}: the values must be numbers") from None
    if len(v) != arity[kind] or not all(np.isfinite(x) and x > 0 for x in v):
        raise InvalidInputError(f"--body: {spec!r}: {kind} takes {arity[kind]} positive number(s)")
    if kind == "box":
        return {"box": v}
    if kind == "sphere":
        return {"sphere": v[0]}
    return {kind: {"radius": v[0], "height": v[1]}}


def _pose_list(p: np.ndarray) -> list[float]:
    return [float(x) for x in p]


def _write_obj(path: Path, vertices: np.ndarray, triangles: np.ndarray) -> None:
    lines = [f"v {x!r} {y!r} {z!r}" for x, y, z in vertices.tolist()]
    lines += [f"f {a + 1} {b + 1} {c + 1}" for a, b, c in triangles.tolist()]
    path.write_text("\n".join(lines) + "\n", encoding="ascii")


def moveit_to_scene_dict(ms: MoveItScene, out: str | Path | None = None, *,
                         body: str = DEFAULT_BODY, write_meshes: bool = True) -> dict:
    """A ``ratmotion-scene/1`` document (spatial) with one obstacle per MoveIt shape.

    Meshes are written as ``<out stem>.<object index>.<shape index>.obj`` next to ``out``
    (when ``write_meshes``) and referenced by name.

    Raises
    ------
    SceneError
        For a cone or plane, or a mesh without triangles, naming the file, line and shape.
    InvalidInputError
        For a bad ``body``.
    """
    out = Path(out) if out is not None else None
    name = re.sub(r"[^A-Za-z0-9._-]", "_", ms.name.strip())[:100].lstrip("._-")
    if not name and out is not None:
        name = re.sub(r"[^A-Za-z0-9._-]", "_", out.stem)[:100].lstrip("._-")
    doc: dict = {"format": "ratmotion-scene/1", "name": name or "moveit", "space": "spatial",
                 "description": f"imported from the MoveIt scene {Path(ms.source).name}"
                                f" ({ms.name.strip() or 'unnamed'})"}
    doc["body"] = parse_body_spec(body)
    obstacles = []
    for i, obj in enumerate(ms.objects):
        for j, s in enumerate(obj.shapes):
            where = f"{ms.source}:{s.line}: object {obj.id!r} shape {j}"
            pose = compose_poses(obj.pose, s.pose)
            if s.kind in ("cone", "plane"):
                raise SceneError(f"{where}: a {s.kind} cannot be imported (ratmotion scenes have "
                                 "box, sphere, cylinder, capsule and mesh obstacles only)")
            if s.kind != "mesh" and not all(x > 0 for x in s.values):
                raise SceneError(f"{where}: {s.kind} dimensions must be positive, got "
                                 f"{list(s.values)}")
            if s.kind == "box":
                o: dict = {"box": list(s.values)}
            elif s.kind == "sphere":
                o = {"sphere": s.values[0]}
            elif s.kind == "cylinder":
                o = {"cylinder": {"radius": s.values[0], "height": s.values[1]}}
            else:
                if len(s.triangles) == 0:
                    raise SceneError(f"{where}: a mesh without triangles")
                if out is None:
                    raise InvalidInputError("out: a mesh shape needs an output path for its OBJ file")
                mesh_path = out.with_name(f"{out.stem}.{i}.{j}.obj")
                if write_meshes:
                    out.parent.mkdir(parents=True, exist_ok=True)
                    _write_obj(mesh_path, s.vertices, s.triangles)
                o = {"mesh": mesh_path.name}
            if not np.allclose(pose, _IDENTITY, rtol=0.0, atol=0.0):
                o["pose"] = _pose_list(pose)
            obstacles.append(o)
    doc["obstacles"] = obstacles
    return doc


def import_moveit(path: str | Path, out: str | Path, *, body: str = DEFAULT_BODY) -> Any:
    """Convert the MoveIt scene ``path`` into the scene file ``out`` (TOML, plus one OBJ file
    per mesh shape next to it) and return the loaded scene.  ``body`` is a
    :func:`parse_body_spec` text; a ``mesh:PATH`` body is taken relative to the current folder.

    Raises
    ------
    SceneError, InvalidInputError, OSError
    """
    import tomllib

    from ratmotion.planning.scene.loader import parse_scene
    from ratmotion.planning.scene.omplapp import scene_toml

    import os

    out = Path(out)
    ms = read_moveit_scene(path)
    if body.strip().lower().startswith("mesh:"):  # a body mesh path is taken relative to here
        given = body.split(":", 1)[1].strip()
        body = "mesh:" + os.path.relpath(os.path.abspath(given), os.path.abspath(out.parent or "."))
    doc = moveit_to_scene_dict(ms, out, body=body)
    text = scene_toml(doc)
    scene = parse_scene(tomllib.loads(text), out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(text, encoding="utf-8")
    return scene


def _num(x: float) -> str:
    return repr(float(x))


def _pose_text(p: np.ndarray) -> list[str]:
    return [" ".join(_num(x) for x in p[:3]), " ".join(_num(x) for x in p[3:])]


def _shape_lines(s: Any, where: str) -> Iterator[str]:
    if s.kind == "box":
        yield "box"
        yield " ".join(_num(x) for x in s.box)
    elif s.kind == "sphere":
        yield "sphere"
        yield _num(s.radius)
    elif s.kind == "cylinder":
        yield "cylinder"
        yield f"{_num(s.radius)} {_num(s.height)}"
    elif s.kind == "mesh":
        import trimesh

        m = trimesh.load(s.mesh_path, force="mesh", process=False)
        yield "mesh"
        yield f"{len(m.vertices)} {len(m.faces)}"
        yield from (" ".join(_num(x) for x in v) for v in np.asarray(m.vertices, float))
        yield from (" ".join(str(int(i)) for i in f) for f in np.asarray(m.faces))
    else:
        raise InvalidInputError(f"{where}: a {s.kind} cannot be exported (MoveIt scenes have "
                                "box, sphere, cylinder, cone, plane and mesh shapes)")


#: The scene spaces MoveIt's format holds (its shapes are 3-D).
_EXPORTABLE_SPACES = ("spatial",)


def scene_to_moveit(scene: Any) -> str:
    """The obstacles of a spatial scene as MoveIt ``.scene`` text (new format): one object
    ``obstacle_<i>`` per obstacle with the obstacle's pose, one shape at the identity,
    colour ``0 0 0 0`` and no subframes.  Numbers are written in full precision.

    Raises
    ------
    InvalidInputError
        For a planar scene or a capsule obstacle (naming ``obstacles[i]``).
    """
    if scene.space not in _EXPORTABLE_SPACES:
        raise InvalidInputError(f"scene: a {scene.space} scene cannot be exported to MoveIt "
                                "(spatial scenes only)")
    lines = [scene.name]
    for i, s in enumerate(scene.obstacles):
        shape = list(_shape_lines(s, f"obstacles[{i}]"))
        pose = s.pose if s.pose is not None else _IDENTITY
        lines += [f"* obstacle_{i}", *_pose_text(np.asarray(pose, float)), "1", *shape,
                  *_pose_text(_IDENTITY), "0 0 0 0", "0"]
    lines.append(".")
    return "\n".join(lines) + "\n"
