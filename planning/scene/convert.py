"""Bodies and obstacles as the checks, sweeps and the planner take them.

One converter for every place that turns a body or obstacles into geometry, so that a scene's
shapes, shapely geometries and trimesh meshes are accepted alike:

* planar: :func:`planar_shape` (a scene ``Shape``, a shapely ``Polygon`` / ``MultiPolygon`` or
  a :class:`~ratmotion.geometry.figures.PlanarShape`) and :func:`planar_obstacles` (an
  :class:`~ratmotion.geometry.figures.ObstacleSet`);
* spatial: :func:`solid` (a scene ``Shape``, a ``trimesh.Trimesh`` or ``trimesh.Scene`` or a
  :class:`~ratmotion.geometry.solids.Solid`) and :func:`solids`; a mesh is a solid or a
  surface (a scene's ``solid = true | false``, :mod:`ratmotion.geometry.mesh_semantics`);
* scenes: :func:`scene_geometry` (the body and obstacles of a planar or spatial scene, every
  message prefixed with the scene path) and :func:`scene_solids` (spatial scenes);
* :func:`body_radius`: the circumradius of a converted body about its reference point (the
  body-frame origin), the factor of the rotation term in the point displacement bound
  ``|dx| + r |dphi|``.

The rules for shapely and trimesh input are those of :mod:`ratmotion.geometry.inputs`, which
the checks and sweeps use themselves; this module adds scene shapes and scenes.  A single
obstacle (one geometry, mesh or solid) counts as a list of one.  Bad input raises
:class:`~ratmotion.errors.InvalidInputError` naming the argument (``body``,
``obstacles[i]``).
"""

from __future__ import annotations

from collections.abc import Callable, Iterable
from typing import TYPE_CHECKING, TypeVar

import numpy as np

from ratmotion.errors import InvalidInputError

if TYPE_CHECKING:
    from shapely.geometry import MultiPolygon, Polygon
    from trimesh import Scene as MeshScene
    from trimesh import Trimesh

    from ratmotion.geometry.figures import ObstacleSet, PlanarShape
    from ratmotion.geometry.prepared3d import PreparedScene3D
    from ratmotion.geometry.solids import Solid
    from ratmotion.planning.scene.types import Scene, Shape

    #: What converts to a planar body or obstacle.
    PlanarInput = Polygon | MultiPolygon | PlanarShape | Shape
    #: What converts to a spatial body or obstacle.
    SpatialInput = Trimesh | MeshScene | Solid | Shape

_T = TypeVar("_T")

__all__ = [
    "planar_shape",
    "planar_obstacles",
    "solid",
    "solids",
    "scene_geometry",
    "scene_figures",
    "scene_solids",
    "body_radius",
]


def planar_shape(shape: PlanarInput, name: str = "body") -> PlanarShape:
    """A :class:`~ratmotion.geometry.figures.PlanarShape` from what
    :func:`ratmotion.geometry.inputs.planar_figure` takes (a shapely ``Polygon`` or
    ``MultiPolygon``, a planar scene shape or a PlanarShape); messages name ``name``."""
    from ratmotion.geometry.inputs import planar_figure

    return planar_figure(shape, name)


def planar_obstacles(obstacles: Iterable[PlanarInput] | PlanarInput | ObstacleSet,
                     name: str = "obstacles") -> ObstacleSet:
    """An :class:`~ratmotion.geometry.figures.ObstacleSet` from what
    :func:`ratmotion.geometry.inputs.planar_obstacles` takes (a sequence of planar shapes, or
    one); ``name[i]`` names obstacle ``i``."""
    from ratmotion.geometry.inputs import planar_obstacles as obstacle_set

    return obstacle_set(obstacles, name)


def solid(shape: SpatialInput, name: str = "body") -> Solid:
    """A :class:`~ratmotion.geometry.solids.Solid` from a ``trimesh.Trimesh`` or
    ``trimesh.Scene`` (in its own frame: a body's frame, or the world for an obstacle), a
    spatial scene ``Shape`` (``kind`` mesh | box | sphere | cylinder | capsule, placed by its
    ``pose``) or a Solid (returned as it is).

    Raises
    ------
    InvalidInputError
        Anything else, a mesh without triangles or with non-finite vertices, or a scene shape
        with bad parameters (the message names ``name``).
    """
    from ratmotion.geometry.solids import Solid, as_solid, solid_from_params

    if not isinstance(shape, Solid) and getattr(shape, "kind", None) in (
            "mesh", "box", "sphere", "cylinder", "capsule"):  # a scene shape
        return solid_from_params(shape.kind, mesh_path=shape.mesh_path, box=shape.box,
                                 radius=shape.radius, height=shape.height, pose=shape.pose,
                                 name=name, solid=getattr(shape, "solid", None))
    return as_solid(shape, name)


def solids(obstacles: Iterable[SpatialInput] | SpatialInput | PreparedScene3D,
           name: str = "obstacles") -> list[Solid]:
    """Obstacle solids (world frame) from a sequence of what :func:`solid` takes, or one such
    shape, or a prepared scene (:class:`~ratmotion.geometry.prepared3d.PreparedScene3D`, its
    solids); ``name[i]`` names obstacle ``i``.

    Raises
    ------
    InvalidInputError
        What :func:`solid` raises (meshes may be solids or surfaces, see
        :mod:`ratmotion.geometry.mesh_semantics`).
    """
    from ratmotion.geometry.inputs import spatial_obstacle_list
    from ratmotion.geometry.prepared3d import PreparedScene3D

    if isinstance(obstacles, PreparedScene3D):
        return list(obstacles.obstacles)
    return [solid(s, f"{name}[{i}]") for i, s in enumerate(spatial_obstacle_list(obstacles, name))]


def _prefixed(scene: Scene, convert: Callable[..., _T], *args: object) -> _T:
    """``convert(*args)`` with the messages of its InvalidInputError prefixed by the scene path."""
    try:
        return convert(*args)
    except InvalidInputError as error:
        raise InvalidInputError(*(f"{scene.path}: {p}" for p in error.problems)) from None


def scene_solids(scene: Scene) -> tuple[Solid, list[Solid]]:
    """Body and obstacle solids of a spatial scene (``scene.path``, ``scene.body``,
    ``scene.obstacles``); messages are prefixed with the scene path."""
    return _prefixed(scene, solid, scene.body, "body"), _prefixed(scene, solids, scene.obstacles)


def scene_figures(scene: Scene) -> tuple[PlanarShape, ObstacleSet]:
    """Body and obstacles of a planar scene (``scene.path``, ``scene.body``,
    ``scene.obstacles``); messages are prefixed with the scene path."""
    return (_prefixed(scene, planar_shape, scene.body, "body"),
            _prefixed(scene, planar_obstacles, scene.obstacles))


#: The converter of each scene ``space`` (:data:`~ratmotion.planning.scene.types.SPACES`).
_SCENE_CONVERTERS = {"planar": scene_figures, "spatial": scene_solids}


def scene_geometry(scene: Scene) -> tuple[PlanarShape, ObstacleSet] | tuple[Solid, list[Solid]]:
    """The body and obstacles of a scene: ``(PlanarShape, ObstacleSet)`` for a planar scene
    (:func:`scene_figures`), ``(Solid, list of Solid)`` for a spatial one
    (:func:`scene_solids`), by ``scene.space``.

    Raises
    ------
    SceneError
        The scene has no ``[body]``.
    InvalidInputError
        A shape that does not convert (prefixed with the scene path).
    """
    scene.require("body")
    return _SCENE_CONVERTERS[scene.space](scene)


def body_radius(body: PlanarShape | Solid) -> float:
    """Circumradius of a converted body about its reference point (the body-frame origin):
    planar :class:`~ratmotion.geometry.figures.PlanarShape` (exact for circles, over the
    vertices for polygons) or spatial :class:`~ratmotion.geometry.solids.Solid` (over its core,
    plus its rounding)."""
    import shapely

    from ratmotion.geometry.figures import PlanarShape

    if not isinstance(body, PlanarShape):
        pts = np.asarray(body.core, dtype=float)
        return float(np.sqrt((pts**2).sum(axis=1)).max() + body.rounding)
    if body.is_circle:
        return float(np.hypot(*body.center) + body.radius)
    xy = shapely.get_coordinates(body.geometry)
    return float(np.sqrt((xy**2).sum(axis=1)).max())
