"""How the geometry entry points take bodies, obstacles and motions.

Every public check and sweep (and through :mod:`ratmotion.planning.scene.convert` the planner)
accepts

* as a planar body or obstacle: a shapely ``Polygon`` or ``MultiPolygon`` (holes allowed), a
  :class:`~ratmotion.geometry.figures.PlanarShape` or a planar scene shape (``kind`` polygon or
  circle);
* as a spatial body or obstacle: a ``trimesh.Trimesh``, a ``trimesh.Scene`` (its meshes as one
  mesh, as scene files load them) or a :class:`~ratmotion.geometry.solids.Solid`; a mesh is a
  solid (inside counts) when closed and consistently oriented, else a surface (a triangle
  soup) with a warning, and ``solid_from_mesh(mesh, solid=...)`` chooses
  (:mod:`ratmotion.geometry.solids`);
* as obstacles: a sequence (any iterable) of those, or a single one; a shapely
  ``GeometryCollection`` stands for its members.

Anything else raises :class:`~ratmotion.errors.InvalidInputError` naming the argument
(``figure``, ``body``, ``obstacles[i]``, ``motion``) and what was given.  Planar functions do
not import trimesh.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np
import shapely
from shapely.geometry import GeometryCollection
from shapely.geometry.base import BaseGeometry

from ratmotion.geometry.figures import ObstacleSet, PlanarShape
from ratmotion.errors import InvalidInputError

__all__ = [
    "obstacle_list",
    "planar_figure",
    "planar_obstacles",
    "planar_motion",
    "spatial_segments",
    "spatial_obstacle_list",
    "obstacle_solids",
]


def _type_name(value: Any) -> str:
    return type(value).__name__


def _is_motion(motion: Any, dim: int) -> bool:
    """Whether ``motion`` is a rational motion with ``dim`` x ``dim`` control matrices."""
    control = getattr(motion, "control", None)
    return (control is not None and np.shape(control)[-2:] == (dim, dim)
            and hasattr(motion, "bezier_segments"))


def obstacle_list(obstacles: Any, single: tuple[type, ...], name: str = "obstacles") -> list:
    """``obstacles`` as a list: one item of a ``single`` type (or a scene shape, which has a
    ``kind``) is a list of one, a shapely ``GeometryCollection`` the list of its members."""
    if isinstance(obstacles, GeometryCollection) and obstacles.geom_type == "GeometryCollection":
        return list(obstacles.geoms)
    if isinstance(obstacles, single) or getattr(obstacles, "kind", None) is not None:
        return [obstacles]
    if isinstance(obstacles, (str, bytes, Mapping)):
        raise InvalidInputError(f"{name}: expected a sequence of shapes (or one shape), got a "
                                f"{_type_name(obstacles)}")
    try:
        return list(obstacles)
    except TypeError:
        raise InvalidInputError(f"{name}: expected a sequence of shapes (or one shape), got "
                                f"{_type_name(obstacles)}") from None


def planar_figure(shape: Any, name: str = "figure") -> PlanarShape:
    """A :class:`PlanarShape` from a shapely ``Polygon`` / ``MultiPolygon`` (validated), a planar
    scene shape or a PlanarShape (returned as it is)."""
    if isinstance(shape, PlanarShape):
        return shape
    if isinstance(shape, BaseGeometry):
        if shape.geom_type not in ("Polygon", "MultiPolygon"):
            raise InvalidInputError(f"{name}: expected a shapely Polygon or MultiPolygon, got a "
                                    f"{shape.geom_type}")
        if shape.has_z:  # the plane's (x, y); z is dropped
            shape = shapely.force_2d(shape)
        return PlanarShape.from_geometry(shape, name=name)
    if getattr(shape, "kind", None) in ("polygon", "circle"):
        return PlanarShape.from_shape(shape, name=name)
    raise InvalidInputError(f"{name}: expected a shapely Polygon or MultiPolygon, a PlanarShape "
                            f"or a planar scene shape, got {_type_name(shape)}")


def planar_obstacles(obstacles: Any, name: str = "obstacles") -> ObstacleSet:
    """An :class:`ObstacleSet` (returned as it is) from what :func:`obstacle_list` takes, each
    obstacle what :func:`planar_figure` takes (``name[i]`` names obstacle ``i``)."""
    if isinstance(obstacles, ObstacleSet):
        return obstacles
    items = obstacle_list(obstacles, (BaseGeometry, PlanarShape), name)
    return ObstacleSet.from_shapes([planar_figure(s, f"{name}[{i}]") for i, s in enumerate(items)])


def planar_motion(motion: Any, name: str = "motion") -> Any:
    """``motion`` itself if it is a planar rational motion (3 x 3 control matrices, Wagner
    1995 eq. 11); otherwise InvalidInputError naming ``name`` (e.g. a spatial motion)."""
    if not _is_motion(motion, 3):
        raise InvalidInputError(f"{name}: expected a planar motion (PlanarMotion, 3 x 3 control "
                                f"matrices), got {_type_name(motion)}")
    return motion


def spatial_segments(motion: Any, name: str = "motion") -> tuple[Any, Any]:
    """``(breaks, control)`` of a spatial or spherical motion (made equal with positive weights
    first) or of a ``(breaks, control)`` pair (used as given); otherwise InvalidInputError
    naming ``name`` (e.g. a planar motion: 3 x 3 control matrices)."""
    if isinstance(motion, tuple):
        if len(motion) != 2:
            raise InvalidInputError(f"{name}: expected a spatial motion or a (breaks, control) "
                                    f"pair, got a tuple of {len(motion)}")
        return motion
    if not _is_motion(motion, 4):
        raise InvalidInputError(f"{name}: expected a spatial or spherical motion (4 x 4 control "
                                f"matrices) or a (breaks, control) pair, got {_type_name(motion)}")
    return motion.with_positive_weights().bezier_segments()


def spatial_obstacle_list(obstacles: Any, name: str = "obstacles") -> list:
    """:func:`obstacle_list` of spatial obstacles (a single Solid, mesh, trimesh scene or shapely
    geometry is a list of one), unconverted."""
    import trimesh

    from ratmotion.geometry.solids import Solid

    # every trimesh geometry (a point cloud, a path) is one obstacle, refused by as_solid
    return obstacle_list(obstacles, (Solid, trimesh.parent.Geometry, BaseGeometry), name)


def obstacle_solids(obstacles: Any, name: str = "obstacles") -> list:
    """Obstacle solids (world frame) from what :func:`spatial_obstacle_list` takes, each what
    :func:`~ratmotion.geometry.solids.as_solid` takes: a ``trimesh.Trimesh``, a ``trimesh.Scene``
    or a Solid (``name[i]`` names obstacle ``i``).  A mesh is a solid when it is closed and
    consistently oriented, else a surface with a warning naming it; a Solid made by
    :func:`~ratmotion.geometry.solids.solid_from_mesh` carries the semantics chosen there."""
    from ratmotion.geometry.solids import as_solid

    return [as_solid(o, f"{name}[{i}]", obstacle=True)
            for i, o in enumerate(spatial_obstacle_list(obstacles, name))]
