"""Import OMPL.app problem files (``.cfg`` with Collada ``.dae`` robot and world meshes).

An OMPL.app problem is an INI file with a ``[problem]`` section: ``robot`` and ``world`` mesh
files (relative to the ``.cfg``), ``start.x``, ``start.y``, ``start.theta`` (planar) or
``start.x/y/z``, ``start.axis.x/y/z``, ``start.theta`` (spatial: rotation by theta about the
axis), the same for ``goal``, and optionally ``volume.min.x`` ... ``volume.max.z``.  A
problem without ``start.z`` is planar.  Only ``[problem]`` is read, and for spatial problems
``[benchmark] time_limit``, written as ``[plan] time_limit`` (OMPL.app's own budget for the
problem; planar imports keep the default): other sections (``[planner]``, ...) are ignored,
and a repeated option (OMPL.app's own
``Barriers.cfg`` repeats ``aps`` in ``[planner]``) is accepted as OMPL.app accepts it, the
last value counting.

The robot and world are placed as OMPL.app places them (``RigidBodyGeometry`` with Assimp):

- **Frame**: Assimp turns a Collada file's ``up_axis`` into +y: ``Z_UP`` maps file
  coordinates (x, y, z) to (x, z, -y), ``X_UP`` to (-y, x, z), ``Y_UP`` (the default) keeps
  them.  ``<unit>`` scales are not applied (OMPL.app's problems give states in the files'
  own numbers).  :data:`UP_AXIS_MATRICES` holds the three rotations.
- **Robot shift**: the robot mesh is shifted by the mean of its vertices in that frame
  (``scene::sceneCenter`` in ``computeGeometrySpecification``), computed in float32 as
  Assimp's ``aiVector3D``; in 2-D the out-of-plane (z) component of the shift is zeroed.
  Assimp's vertices are those of every primitive of the file, each primitive's distinct
  vertices: the vertices of ``<lines>`` (the edges SketchUp writes, which collision checking
  never sees) count, and a vertex shared by two primitives counts twice
  (:func:`collada_center_points`).  The body frame of the scene is the shifted robot, so a
  state places that mean.  ``start`` and ``goal`` are therefore taken as they are, and so are
  the states of OMPL.app's solution paths (the ``.path`` files it ships, in
  ``printAsMatrix`` form): they place the same shifted robot, and ``ratmotion certify-path
  SCENE PATHFILE`` reads them unchanged.

Planar problems: the plane of motion is that frame's x-y plane (for OMPL.app's ``Z_UP``
files the files' x-z plane), rotation by ``start.theta`` about +z.  Every triangle is
projected and the union of the projected triangles gives polygons: the robot one polygon
(the body) or, when it projects to several separate polygons (OMPL.app's ``Barriers``), a
body of several polygons (``polygons = [...]``, one rigid body), the world one obstacle per
connected polygon.  Without ``volume`` bounds, the
workspace is the bounding box of the world, start and goal positions, grown by the robot's
circumradius.

Spatial problems: the meshes are referenced as they are (``mesh = "..."`` paths relative to
the written scene) with a ``pose`` that applies the frame change (and, for the robot, the
shift); poses are ``[x, y, z, qx, qy, qz, qw]``.  Without ``volume`` bounds the workspace is
the box of the world, start and goal positions, grown by the robot's circumradius.  OMPL.app
(through FCL) reads every mesh as a triangle soup, and its meshes are seldom closed (an
environment is often hundreds of separate open pieces): a mesh that is not closed and
consistently oriented is written with ``solid = false`` (a surface: a contact is a triangle
crossing, as in OMPL.app), a closed one without the key (a solid: inside counts, which
OMPL.app does not check; see :mod:`ratmotion.geometry.mesh_semantics`).

Keys that a geometric plan cannot honour are reported as a
:class:`~ratmotion.errors.SceneWarning` naming them, never dropped silently: ``control``
(OMPL.app's control-based planning, e.g. ``kinematic_car``; the imported plan is geometric).

The written scene is compact TOML: one line per short array, coordinates that are float32
values of a mesh as the shortest decimal that rounds to that float32 value.

Needs pycollada (trimesh's Collada reader).
"""

from __future__ import annotations

import configparser
import json
import math
import os
import re
import warnings
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import shapely

if TYPE_CHECKING:
    import trimesh
    from shapely.geometry import MultiPolygon, Polygon

    from ratmotion.planning.scene.types import Scene

from ratmotion.errors import InvalidInputError, SceneWarning

__all__ = ["UP_AXIS_MATRICES", "IGNORED_KEYS", "read_cfg", "benchmark_time_limit", "up_axis",
           "assimp_vertices", "robot_shift", "collada_center_points", "project_mesh",
           "cfg_to_scene_dict", "scene_toml", "import_cfg"]

#: Assimp's Collada up-axis conversion (file coordinates -> Assimp's y-up frame), row-major.
UP_AXIS_MATRICES: dict[str, np.ndarray] = {
    "Y_UP": np.eye(3),
    "Z_UP": np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, -1.0, 0.0]]),
    "X_UP": np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]]),
}
for _m in UP_AXIS_MATRICES.values():
    _m.setflags(write=False)

# quaternions (qx, qy, qz, qw) of UP_AXIS_MATRICES
_UP_AXIS_QUATERNIONS = {"Y_UP": [0.0, 0.0, 0.0, 1.0],
                        "Z_UP": [-math.sqrt(0.5), 0.0, 0.0, math.sqrt(0.5)],
                        "X_UP": [0.0, 0.0, math.sqrt(0.5), math.sqrt(0.5)]}


def read_cfg(path: str | Path) -> dict[str, str]:
    """The ``[problem]`` section of an OMPL.app ``.cfg`` as a dict of strings.

    Other sections are not interpreted; repeated options and sections are accepted (the last
    value counts), as OMPL.app accepts them.

    Raises
    ------
    InvalidInputError
        Unreadable file, INI syntax error, or no ``[problem]`` section.
    """
    path = Path(path)
    cp = configparser.ConfigParser(interpolation=None, strict=False)
    try:
        with open(path, encoding="utf-8") as fh:
            cp.read_file(fh)
    except FileNotFoundError:
        raise InvalidInputError(f"{path}: no such file") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise InvalidInputError(f"{path}: cannot read: {exc}") from None
    except configparser.Error as exc:
        msg = str(exc).splitlines()[0]
        raise InvalidInputError(f"{path}: not an OMPL.app problem file ({msg})") from None
    if not cp.has_section("problem"):
        raise InvalidInputError(f"{path}: no [problem] section")
    return dict(cp.items("problem"))


def benchmark_time_limit(path: str | Path) -> float | None:
    """The ``[benchmark] time_limit`` of an OMPL.app ``.cfg`` (seconds), or None when it is
    missing, unreadable or not a finite positive number.  Spatial imports write it as
    ``[plan] time_limit``, the budget OMPL.app's own benchmark gives the problem."""
    cp = configparser.ConfigParser(interpolation=None, strict=False)
    try:
        with open(path, encoding="utf-8") as fh:
            cp.read_file(fh)
        value = float(cp.get("benchmark", "time_limit"))
    except (OSError, UnicodeDecodeError, configparser.Error, ValueError):
        return None
    return value if math.isfinite(value) and value > 0 else None


def _number(prob: dict, key: str, label: str, default: float | None = None) -> float:
    if key not in prob:
        if default is not None:
            return default
        raise InvalidInputError(f"{label}: problem.{key}: missing")
    try:
        v = float(prob[key])
    except ValueError:
        raise InvalidInputError(f"{label}: problem.{key}: not a number ({prob[key]!r})") from None
    if not math.isfinite(v):
        raise InvalidInputError(f"{label}: problem.{key}: not finite ({prob[key]!r})")
    return v


def up_axis(path: str | Path) -> str:
    """The Collada ``<up_axis>`` of ``path`` ("X_UP", "Y_UP" or "Z_UP"; "Y_UP" when absent,
    as the Collada specification and Assimp default)."""
    try:
        with open(path, "rb") as fh:
            head = fh.read(1 << 16).decode("utf-8", "replace")
    except OSError:
        return "Y_UP"
    m = re.search(r"<up_axis>\s*([XYZ])_UP\s*</up_axis>", head)
    return f"{m.group(1)}_UP" if m else "Y_UP"


def _load_mesh(path: Path, label: str):
    """The mesh of ``path`` as trimesh loads it (as the scene loader will), or one line
    naming the file: not found, empty, unreadable, or without triangles."""
    import trimesh

    if not path.is_file():
        raise InvalidInputError(f"{label}: mesh file {path} not found")
    try:
        empty = path.stat().st_size == 0
    except OSError as exc:
        raise InvalidInputError(f"{label}: cannot read mesh file {path}: "
                                f"{exc.strerror or exc}") from None
    if empty:
        raise InvalidInputError(f"{label}: mesh file {path} is empty")
    try:
        mesh = trimesh.load(str(path), force="mesh")
    except Exception as exc:  # trimesh raises many types for bad files
        why = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        why = re.sub(r"^(?:\w+(?:Error|Exception): )+", "", why)  # (pycollada repeats its class)
        raise InvalidInputError(f"{label}: mesh file {path} is not a readable "
                                f"{path.suffix.lstrip('.').upper() or 'mesh'} file ({why})") from None
    if not isinstance(mesh, trimesh.Trimesh) or len(mesh.faces) == 0:
        raise InvalidInputError(f"{label}: mesh file {path} has no triangles")
    return mesh


#: ``[problem]`` keys that a geometric plan cannot honour: reported, never dropped silently.
IGNORED_KEYS = {"control": "the plan is geometric: OMPL.app's control-based planning "
                           "(a car or a dynamic system) is not imported"}


def _surface_key(mesh: Any) -> dict:
    """``{"solid": False}`` for a mesh that is not closed and consistently oriented (OMPL.app's
    triangle soups), else nothing (a solid by default)."""
    from ratmotion.geometry.mesh_semantics import closure_problem

    return {"solid": False} if closure_problem(mesh) is not None else {}


def assimp_vertices(mesh: trimesh.Trimesh, axis: str) -> np.ndarray:
    """The mesh's vertices (n, 3) in Assimp's frame (:data:`UP_AXIS_MATRICES`), float32 as
    Assimp stores them."""
    v = np.asarray(mesh.vertices, dtype=np.float64) @ UP_AXIS_MATRICES[axis].T
    return v.astype(np.float32)


def robot_shift(vertices: np.ndarray, planar: bool) -> np.ndarray:
    """OMPL.app's robot shift: the mean of the vertices (float32), z zeroed when ``planar``."""
    c = np.asarray(vertices, dtype=np.float64).mean(axis=0).astype(np.float32)
    if planar:
        c[2] = 0.0
    return c


def collada_center_points(path: str | Path) -> np.ndarray | None:
    """The points whose mean is Assimp's ``sceneCenter`` of a Collada file, in the file's
    coordinates (node transforms applied, no up-axis change): for every primitive of every
    placed geometry (triangles, polygons *and lines*), its distinct vertices.

    Assimp keeps each primitive a mesh of its own (line sets included) and joins identical
    vertices within a mesh only, so a vertex shared by two primitives counts twice and the
    vertices of lines (SketchUp's edges, which fcl never sees) count too.  ``None`` when
    pycollada cannot read the scene (the caller falls back to the mesh's own vertices)."""
    with warnings.catch_warnings():  # (pycollada's numpy.matrix use warns; nothing to report)
        warnings.simplefilter("ignore")
        return _collada_center_points(path)


def _collada_center_points(path: str | Path) -> np.ndarray | None:
    import collada

    try:
        col = collada.Collada(str(path), ignore=[collada.common.DaeUnsupportedError,
                                                 collada.common.DaeBrokenRefError])
    except Exception:  # pycollada raises many types for bad files
        return None
    if col.scene is None:
        return None
    pts = []
    try:
        for bound in col.scene.objects("geometry"):
            for prim in bound.primitives():
                vertex, index = getattr(prim, "vertex", None), getattr(prim, "vertex_index", None)
                if vertex is None or index is None or np.size(index) == 0:
                    continue
                try:
                    flat = np.asarray(index, dtype=np.int64).ravel()
                except ValueError:  # polygons of several sizes: one index array each
                    flat = np.concatenate([np.asarray(i, dtype=np.int64).ravel() for i in index])
                idx = np.unique(flat)
                pts.append(np.asarray(vertex, dtype=np.float64).reshape(-1, 3)[idx])
    except Exception:  # a scene pycollada binds only in part
        return None
    if not pts:
        return None
    return np.vstack(pts)


def project_mesh(vertices: np.ndarray, faces: np.ndarray) -> Polygon | MultiPolygon:
    """Union of the triangles ``vertices[faces]`` projected to the x-y plane (a shapely
    Polygon or MultiPolygon; triangles seen edge-on are dropped, collinear vertices removed)."""
    tri = np.asarray(vertices, dtype=np.float64)[np.asarray(faces)][:, :, :2]
    a = tri[:, 1] - tri[:, 0]
    b = tri[:, 2] - tri[:, 0]
    area = 0.5 * np.abs(a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0])
    scale = float(np.abs(tri).max()) if tri.size else 1.0
    keep = area > 1e-12 * max(scale, 1e-300) ** 2
    polys = shapely.polygons(tri[keep])
    union = shapely.union_all(polys)
    return shapely.simplify(union, 0.0)


def _polygon_dict(poly: Polygon) -> dict:
    poly = shapely.orient_polygons(poly)
    out: dict = {"polygon": np.asarray(poly.exterior.coords)[:-1].tolist()}
    if len(poly.interiors):
        out["holes"] = [np.asarray(r.coords)[:-1].tolist() for r in poly.interiors]
    return out


def _polygons_dict(polys: list[Polygon]) -> dict:
    """``polygons`` (and every part's ``holes``) of a body of several polygons."""
    parts = [_polygon_dict(p) for p in polys]
    out: dict = {"polygons": [d["polygon"] for d in parts]}
    holes = [h for d in parts for h in d.get("holes", [])]
    if holes:
        out["holes"] = holes
    return out


def _axis_angle_quaternion(prob: dict, which: str, label: str) -> list[float]:
    ax = np.array([_number(prob, f"{which}.axis.{c}", label, 0.0) for c in "xyz"])
    theta = _number(prob, f"{which}.theta", label, 0.0)
    n = float(np.linalg.norm(ax))
    if n == 0:
        if theta != 0:
            raise InvalidInputError(f"{label}: problem.{which}.axis: zero axis with theta {theta:g}")
        return [0.0, 0.0, 0.0, 1.0]
    v = ax / n * math.sin(theta / 2)
    return [float(v[0]), float(v[1]), float(v[2]), math.cos(theta / 2)]


def _volume(prob: dict, label: str, dims: str) -> tuple[list, list] | None:
    if not any(f"volume.{s}.{c}" in prob for s in ("min", "max") for c in dims):
        return None
    return ([_number(prob, f"volume.min.{c}", label) for c in dims],
            [_number(prob, f"volume.max.{c}", label) for c in dims])


def cfg_to_scene_dict(cfg: str | Path, out: str | Path) -> dict:
    """The scene document (``ratmotion-scene/1``) for OMPL.app problem ``cfg``, with mesh
    paths relative to the folder of ``out``.

    Raises
    ------
    InvalidInputError
        A missing key or mesh, a robot that projects to no polygon, and the like.
    """
    cfg = Path(cfg)
    label = str(cfg)
    prob = read_cfg(cfg)
    for key in ("robot", "world"):
        if key not in prob:
            raise InvalidInputError(f"{label}: problem.{key}: missing")
    for key, why in IGNORED_KEYS.items():
        if key in prob:
            warnings.warn(f"{label}: problem.{key} = {prob[key]}: ignored ({why})", SceneWarning,
                          stacklevel=2)
    robot_path = (cfg.parent / prob["robot"]).resolve()
    world_path = (cfg.parent / prob["world"]).resolve()
    raw = prob.get("name", cfg.stem)
    name = re.sub(r"[^A-Za-z0-9._-]", "_", raw).lstrip("._-")[:100] or "ompl_problem"
    spatial = "start.z" in prob or "goal.z" in prob
    doc: dict = {"format": "ratmotion-scene/1", "name": name,
                 "space": "spatial" if spatial else "planar",
                 "description": f"imported from OMPL.app problem {cfg.name}"}
    robot_mesh = _load_mesh(robot_path, f"{label}: problem.robot")
    world_mesh = _load_mesh(world_path, f"{label}: problem.world")
    robot_axis, world_axis = up_axis(robot_path), up_axis(world_path)
    rv = assimp_vertices(robot_mesh, robot_axis)
    wv = assimp_vertices(world_mesh, world_axis)
    centre_pts = collada_center_points(robot_path)
    shift = robot_shift(rv if centre_pts is None else
                        (centre_pts @ UP_AXIS_MATRICES[robot_axis].T).astype(np.float32),
                        planar=not spatial)
    body_v = rv - shift  # float32 arithmetic, as OMPL.app's `j -= center[i]`
    in_space = body_v.astype(np.float64)[:, : 3 if spatial else 2]
    radius = float(np.sqrt((in_space ** 2).sum(axis=1)).max())
    if not spatial:
        robot = project_mesh(body_v, robot_mesh.faces)
        robot_parts = [g for g in shapely.get_parts(robot) if g.geom_type == "Polygon" and g.area > 0]
        if not robot_parts:
            raise InvalidInputError(f"{label}: problem.robot: the robot projects to no polygon")
        world = project_mesh(wv, world_mesh.faces)
        parts = [g for g in shapely.get_parts(world) if g.geom_type == "Polygon" and g.area > 0]
        start = [_number(prob, f"start.{c}", label) for c in ("x", "y", "theta")]
        goal = [_number(prob, f"goal.{c}", label) for c in ("x", "y", "theta")]
        box = _volume(prob, label, "xy")
        if box is None:  # the box of the world, start and goal, grown by the robot's circumradius
            pts = np.vstack([np.reshape(world.bounds, (2, 2)), [start[:2], goal[:2]]])
            box = ((pts.min(axis=0) - radius).tolist(), (pts.max(axis=0) + radius).tolist())
        doc["workspace"] = {"bounds": [list(box[0]), list(box[1])]}
        doc["body"] = (_polygon_dict(robot_parts[0]) if len(robot_parts) == 1
                       else _polygons_dict(robot_parts))
        doc["obstacles"] = [_polygon_dict(g) for g in parts]
    else:
        rel = Path(os.path.abspath(Path(out).parent))
        start = ([_number(prob, f"start.{c}", label) for c in "xyz"]
                 + _axis_angle_quaternion(prob, "start", label))
        goal = ([_number(prob, f"goal.{c}", label) for c in "xyz"]
                + _axis_angle_quaternion(prob, "goal", label))
        box = _volume(prob, label, "xyz")
        if box is None:
            w = wv.astype(np.float64)
            pts = np.vstack([w.min(axis=0), w.max(axis=0), start[:3], goal[:3]])
            box = ((pts.min(axis=0) - radius).tolist(), (pts.max(axis=0) + radius).tolist())
        doc["workspace"] = {"bounds": [list(box[0]), list(box[1])]}
        # body point = R v - shift (R the up-axis rotation): the pose [-shift, q(R)]
        body: dict = {"mesh": Path(os.path.relpath(robot_path, rel)).as_posix(),
                      **_surface_key(robot_mesh)}
        if robot_axis != "Y_UP" or shift.any():
            body["pose"] = [float(-s) for s in shift] + _UP_AXIS_QUATERNIONS[robot_axis]
        obstacle: dict = {"mesh": Path(os.path.relpath(world_path, rel)).as_posix(),
                          **_surface_key(world_mesh)}
        if world_axis != "Y_UP":
            obstacle["pose"] = [0.0, 0.0, 0.0] + _UP_AXIS_QUATERNIONS[world_axis]
        doc["body"] = body
        doc["obstacles"] = [obstacle]
    doc["plan"] = {"start": start, "goal": goal, "planner": "RRTConnect"}
    limit = benchmark_time_limit(cfg) if spatial else None
    if limit is not None:  # the search's budget: OMPL.app's own benchmark limit
        doc["plan"]["time_limit"] = limit
    return doc


def _number_text(x: float) -> str:
    """Shortest text of ``x``: the float32 shortest decimal when ``x`` is a float32 value
    (a mesh coordinate), else Python's shortest repr of the float64."""
    x = float(x)
    if x == 0.0:
        return "0.0"
    if abs(x) < 3.4e38 and float(np.float32(x)) == x:
        text = np.format_float_positional(np.float32(x), unique=True, trim="0")
        sci = np.format_float_scientific(np.float32(x), unique=True, trim="0")
        text = sci if len(sci) < len(text) else text
    else:
        text = repr(x)
    if "e" in text and "." not in text.split("e")[0]:
        mant, exp = text.split("e")
        text = f"{mant}.0e{exp}"
    return text


def _value_text(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, (int, np.integer)):
        return str(int(v))
    if isinstance(v, (float, np.floating)):
        return _number_text(float(v))
    if isinstance(v, str):
        return json.dumps(v, ensure_ascii=False)
    if isinstance(v, dict):
        return "{ " + ", ".join(f"{k} = {_value_text(x)}" for k, x in v.items()) + " }"
    return "[" + ", ".join(_value_text(x) for x in v) + "]"


def _array_text(key: str, v: list, width: int = 100) -> list[str]:
    one = f"{key} = {_value_text(v)}"
    if len(one) <= width or not v or not isinstance(v[0], (list, tuple)):
        return [one]
    lines, line = [f"{key} = ["], "   "
    for item in v:  # inner arrays packed into lines of at most `width` characters
        piece = " " + _value_text(item) + ","
        if len(line) + len(piece) > width and line.strip():
            lines.append(line)
            line = "   "
        line += piece
    lines.append(line)
    lines.append("]")
    return lines


def scene_toml(doc: dict) -> str:
    """Compact TOML text of an imported scene document: scalars and short arrays on one line,
    long arrays of points packed into lines of about 100 characters, tables for sections and
    ``[[obstacles]]`` for lists of tables."""
    def body(table: dict) -> list[str]:
        out = []
        for k, v in table.items():
            if isinstance(v, (list, tuple)):
                out.extend(_array_text(k, list(v)))
            else:
                out.append(f"{k} = {_value_text(v)}")
        return out

    top = {k: v for k, v in doc.items()
           if not isinstance(v, dict) and not (isinstance(v, list) and v and isinstance(v[0], dict))}
    lines = body(top)
    for k, v in doc.items():
        if isinstance(v, dict):
            lines += ["", f"[{k}]", *body(v)]
        elif isinstance(v, list) and v and isinstance(v[0], dict):
            for item in v:
                lines += ["", f"[[{k}]]", *body(item)]
    return "\n".join(lines) + "\n"


def import_cfg(cfg: str | Path, out: str | Path) -> Scene:
    """Convert OMPL.app problem ``cfg`` into the scene file ``out`` (TOML) and return the
    loaded :class:`~ratmotion.planning.scene.loader.Scene`.

    The document is validated by the scene loader before anything is written, and the
    written text is read back to the same scene.

    Raises
    ------
    InvalidInputError, SceneError
    """
    from ratmotion.planning.scene.loader import parse_scene

    out = Path(out)
    doc = cfg_to_scene_dict(cfg, out)
    text = scene_toml(doc)
    import tomllib

    scene = parse_scene(tomllib.loads(text), out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(text, encoding="utf-8")
    return scene
