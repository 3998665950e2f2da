"""Import OMPL.app problem files (``.cfg`` with Collada ``.dae`` robot and world meshes).

An OMPL.app problem is an INI file with a ``[problem]`` section: ``robot`` and ``world`` mesh
files (relative to the ``.cfg``), ``start.x``, ``start.y``, ``start.theta`` (planar) or
``start.x/y/z``, ``start.axis.x/y/z``, ``start.theta`` (spatial: rotation by theta about the
axis), the same for ``goal``, and optionally ``volume.min.x`` ... ``volume.max.z``.  A
problem without ``start.z`` is planar.

Planar problems: OMPL.app's planar ``.dae`` files, as trimesh loads them, have the plane of
motion in the mesh's x-z plane (y is the extrusion height).  Scene (x, y) = mesh (x, z); every
triangle is projected and the union of the projected triangles gives polygons: the robot one
polygon (the body), the world one obstacle per connected polygon.  ``start.theta`` is the yaw
in that plane.  Without ``volume`` bounds, the workspace is the bounding box of the world,
start and goal positions, grown by the robot's circumradius.

Spatial problems: the robot and world meshes are used as they are (``mesh = "..."`` paths
relative to the written scene), poses as ``[x, y, z, qx, qy, qz, qw]``.

Needs pycollada (trimesh's Collada reader).
"""

from __future__ import annotations

import configparser
import math
import os
import re
from pathlib import Path
from typing import Any

import numpy as np
import shapely

from ratmotion.motions.errors import InvalidInputError

__all__ = ["read_cfg", "project_mesh", "cfg_to_scene_dict", "import_cfg"]


def read_cfg(path: str | Path) -> dict[str, str]:
    """The ``[problem]`` section of an OMPL.app ``.cfg`` as a dict of strings.

    Raises
    ------
    InvalidInputError
        Unreadable file, INI syntax error, or no ``[problem]`` section.
    """
    path = Path(path)
    cp = configparser.ConfigParser(interpolation=None)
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


def _load_mesh(path: Path, label: str):
    import trimesh

    if not path.is_file():
        raise InvalidInputError(f"{label}: mesh file {path} not found")
    try:
        mesh = trimesh.load(str(path), force="mesh")
    except Exception as exc:  # trimesh raises many types for bad files
        raise InvalidInputError(f"{label}: cannot read mesh {path.name}: {exc}") from None
    if not isinstance(mesh, trimesh.Trimesh) or len(mesh.faces) == 0:
        raise InvalidInputError(f"{label}: mesh {path.name} has no triangles")
    return mesh


def project_mesh(mesh: Any) -> Any:
    """Union of the mesh's triangles projected to the plane (x, z) -> (x, y) (a shapely
    Polygon or MultiPolygon; triangles seen edge-on are dropped, collinear vertices removed)."""
    tri = np.asarray(mesh.vertices, dtype=float)[np.asarray(mesh.faces)][:, :, [0, 2]]
    a = tri[:, 1] - tri[:, 0]
    b = tri[:, 2] - tri[:, 0]
    area = 0.5 * np.abs(a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0])
    scale = float(np.abs(tri).max()) if tri.size else 1.0
    keep = area > 1e-12 * max(scale, 1e-300) ** 2
    polys = shapely.polygons(tri[keep])
    union = shapely.union_all(polys)
    return shapely.simplify(union, 0.0)


def _polygon_dict(poly: Any) -> dict:
    poly = shapely.orient_polygons(poly)
    out: dict = {"polygon": np.asarray(poly.exterior.coords)[:-1].tolist()}
    if len(poly.interiors):
        out["holes"] = [np.asarray(r.coords)[:-1].tolist() for r in poly.interiors]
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


def cfg_to_scene_dict(cfg: str | Path, out: str | Path) -> dict:
    """The scene document (``ratmotion-scene/1``) for OMPL.app problem ``cfg``, with mesh
    paths relative to the folder of ``out``.

    Raises
    ------
    InvalidInputError
        A missing key or mesh, a robot that projects to several polygons, and the like.
    """
    cfg = Path(cfg)
    label = str(cfg)
    prob = read_cfg(cfg)
    for key in ("robot", "world"):
        if key not in prob:
            raise InvalidInputError(f"{label}: problem.{key}: missing")
    robot_path = (cfg.parent / prob["robot"]).resolve()
    world_path = (cfg.parent / prob["world"]).resolve()
    raw = prob.get("name", cfg.stem)
    name = re.sub(r"[^A-Za-z0-9._-]", "_", raw).lstrip("._-")[:100] or "ompl_problem"
    spatial = "start.z" in prob or "goal.z" in prob
    doc: dict = {"format": "ratmotion-scene/1", "name": name,
                 "space": "spatial" if spatial else "planar",
                 "description": f"imported from OMPL.app problem {cfg.name}"}
    if not spatial:
        robot = project_mesh(_load_mesh(robot_path, f"{label}: problem.robot"))
        if robot.geom_type != "Polygon":
            raise InvalidInputError(f"{label}: problem.robot: the robot projects to "
                                    f"{len(robot.geoms)} separate polygons (one is needed)")
        world = project_mesh(_load_mesh(world_path, f"{label}: problem.world"))
        parts = [g for g in shapely.get_parts(world) if g.geom_type == "Polygon" and g.area > 0]
        start = [_number(prob, f"start.{c}", label) for c in ("x", "y", "theta")]
        goal = [_number(prob, f"goal.{c}", label) for c in ("x", "y", "theta")]
        if "volume.min.x" in prob or "volume.max.x" in prob:
            lo = [_number(prob, f"volume.min.{c}", label) for c in "xy"]
            hi = [_number(prob, f"volume.max.{c}", label) for c in "xy"]
        else:  # the box of the world, start and goal, grown by the robot's circumradius
            r = float(np.sqrt((shapely.get_coordinates(robot) ** 2).sum(axis=1)).max())
            pts = np.vstack([np.reshape(world.bounds, (2, 2)), [start[:2], goal[:2]]])
            lo = (pts.min(axis=0) - r).tolist()
            hi = (pts.max(axis=0) + r).tolist()
        doc["workspace"] = {"bounds": [lo, hi]}
        doc["body"] = _polygon_dict(robot)
        doc["obstacles"] = [_polygon_dict(g) for g in parts]
    else:
        rel = Path(os.path.abspath(Path(out).parent))
        _load_mesh(robot_path, f"{label}: problem.robot")
        _load_mesh(world_path, f"{label}: problem.world")
        if "volume.min.x" in prob or "volume.max.x" in prob:
            lo = [_number(prob, f"volume.min.{c}", label) for c in "xyz"]
            hi = [_number(prob, f"volume.max.{c}", label) for c in "xyz"]
        else:
            import trimesh

            b = trimesh.load(str(world_path), force="mesh").bounds
            lo, hi = b[0].tolist(), b[1].tolist()
        doc["workspace"] = {"bounds": [lo, hi]}
        doc["body"] = {"mesh": Path(os.path.relpath(robot_path, rel)).as_posix()}
        doc["obstacles"] = [{"mesh": Path(os.path.relpath(world_path, rel)).as_posix()}]
        start = ([_number(prob, f"start.{c}", label) for c in "xyz"]
                 + _axis_angle_quaternion(prob, "start", label))
        goal = ([_number(prob, f"goal.{c}", label) for c in "xyz"]
                + _axis_angle_quaternion(prob, "goal", label))
    doc["plan"] = {"start": start, "goal": goal, "planner": "RRTConnect"}
    return doc


def import_cfg(cfg: str | Path, out: str | Path) -> Any:
    """Convert OMPL.app problem ``cfg`` into the scene file ``out`` (TOML) and return the
    loaded :class:`~ratmotion.planning.scene.Scene`.

    The document is validated by the scene loader before anything is written.

    Raises
    ------
    InvalidInputError, SceneError
    """
    import tomli_w

    from ratmotion.planning.scene import parse_scene

    out = Path(out)
    doc = cfg_to_scene_dict(cfg, out)
    scene = parse_scene(doc, out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(tomli_w.dumps(doc), encoding="utf-8")
    return scene
