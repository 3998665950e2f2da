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
  (:mod:`ratmotion.geometry.mesh_semantics`);
* as obstacles: a sequence (any iterable) of those, or a single one; a shapely
  ``GeometryCollection`` stands for its members.

Anything else raises :class:`~ratmotion.errors.InvalidInputError` naming the argument
(``figure``, ``body``, ``obstacles[i]``, ``motion``) and what was given.  Planar functions do
not import trimesh.

The option checks all entry points share are here too: :func:`check_number` (a real number,
never a string or a bool, finite and within bounds), :func:`check_t_range` (exactly two
finite numbers ``a < b`` within the motion's range), :func:`check_keywords` (unknown keyword
options refused with a did-you-mean, as scene files do) and :func:`check_time_limit`.
"""

from __future__ import annotations

import difflib
import math
from collections.abc import Iterable, Mapping
from typing import Any

import numpy as np
import shapely
from shapely.geometry import GeometryCollection
from shapely.geometry.base import BaseGeometry

from ratmotion.geometry.figures import ObstacleSet, PlanarShape
from ratmotion.errors import InvalidInputError

__all__ = [
    "check_number",
    "check_integer",
    "check_t_range",
    "check_keywords",
    "check_time_limit",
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


def check_number(name: str, value: Any, *, low: float | None = None, high: float | None = None,
                 low_open: bool = False, high_open: bool = False, finite: bool = True) -> float:
    """``value`` as a float when it is a real number (not a string, a bool or an array) that is
    finite (unless ``finite`` is False: then +inf is allowed, NaN never) and within
    ``[low, high]`` (``low_open`` / ``high_open``: the bound excluded); otherwise
    :class:`~ratmotion.errors.InvalidInputError` naming ``name``."""
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise InvalidInputError(f"{name}: expected a number, got {_type_name(value)} {value!r}")
    x = float(value)
    if math.isnan(x) or (finite and not math.isfinite(x)) or (not finite and x == -math.inf):
        raise InvalidInputError(f"{name}: expected a finite number, got {value!r}")
    if low is not None and (x < low or (low_open and x == low)):
        raise InvalidInputError(f"{name}: must be {'>' if low_open else '>='} {low:g}, got {value!r}")
    if high is not None and (x > high or (high_open and x == high)):
        raise InvalidInputError(f"{name}: must be {'<' if high_open else '<='} {high:g}, got {value!r}")
    return x


def check_integer(name: str, value: Any, *, low: int | None = None) -> int:
    """``value`` as an int when it is an integer (not a bool, a float or a string) ``>= low``;
    otherwise InvalidInputError naming ``name``."""
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
        raise InvalidInputError(f"{name}: expected an integer, got {_type_name(value)} {value!r}")
    if low is not None and value < low:
        raise InvalidInputError(f"{name}: must be an integer >= {low}, got {value!r}")
    return int(value)


def check_t_range(t_range: Any, lo: float, hi: float, name: str = "t_range") -> tuple[float, float]:
    """``(a, b)`` from ``t_range``: exactly two finite numbers with ``lo <= a < b <= hi`` (the
    motion's range); None stands for ``(lo, hi)``.  A third value, strings, a mapping or a
    reversed or empty range raise InvalidInputError naming ``name``."""
    if t_range is None:
        return float(lo), float(hi)
    if isinstance(t_range, (str, bytes, Mapping)) or not isinstance(t_range, (tuple, list, np.ndarray)):
        raise InvalidInputError(f"{name}: expected two numbers (a, b), got {_type_name(t_range)} {t_range!r}")
    if len(t_range) != 2:
        raise InvalidInputError(f"{name}: expected exactly two numbers (a, b), got {len(t_range)}: {t_range!r}")
    a = check_number(f"{name}[0]", t_range[0])
    b = check_number(f"{name}[1]", t_range[1])
    if not (lo <= a < b <= hi):
        raise InvalidInputError(f"{name}: must satisfy {lo:g} <= a < b <= {hi:g}, got ({a!r}, {b!r})")
    return a, b


def check_keywords(options: Mapping[str, Any], allowed: Iterable[str], where: str) -> None:
    """Refuse keyword options of ``where`` (a function name) not in ``allowed``: one
    InvalidInputError naming each unknown one, with the closest allowed name when there is one
    (difflib), e.g. ``max_sped: unknown option of time_scale (did you mean max_speed?)``."""
    allowed = sorted(allowed)
    problems = []
    for key in options:
        if key in allowed:
            continue
        close = difflib.get_close_matches(str(key), allowed, n=1)
        hint = f" (did you mean {close[0]}?)" if close else f" (known: {', '.join(allowed)})"
        problems.append(f"{key}: unknown option of {where}{hint}")
    if problems:
        raise InvalidInputError(*problems)


def check_time_limit(time_limit: Any, name: str = "time_limit") -> float:
    """A time budget in seconds: a number > 0 (``inf`` allowed: no budget)."""
    return check_number(name, time_limit, low=0.0, low_open=True, finite=False)


def _is_motion(motion: Any, dim: int) -> bool:
    """Whether ``motion`` is a rational motion with ``dim`` x ``dim`` control matrices."""
    control = getattr(motion, "control", None)
    return (control is not None and np.shape(control)[-2:] == (dim, dim)
            and hasattr(motion, "bezier_segments"))


def obstacle_list(obstacles: Any, single: tuple[type, ...], name: str = "obstacles") -> list:
    """``obstacles`` as a list: one item of a ``single`` type (or a scene shape, which has a
    ``kind``) is a list of one, a shapely ``GeometryCollection`` (bare or in the sequence) the
    list of its members."""
    if isinstance(obstacles, GeometryCollection) and obstacles.geom_type == "GeometryCollection":
        return list(obstacles.geoms)
    if isinstance(obstacles, single) or getattr(obstacles, "kind", None) is not None:
        return [obstacles]
    if isinstance(obstacles, (str, bytes, Mapping)):
        raise InvalidInputError(f"{name}: expected a sequence of shapes (or one shape), got a "
                                f"{_type_name(obstacles)}")
    try:
        items = list(obstacles)
    except TypeError:
        raise InvalidInputError(f"{name}: expected a sequence of shapes (or one shape), got "
                                f"{_type_name(obstacles)}") from None
    # a collection inside the sequence stands for its members, as a bare one does
    out: list = []
    for item in items:
        if isinstance(item, GeometryCollection) and item.geom_type == "GeometryCollection":
            out.extend(item.geoms)
        else:
            out.append(item)
    return out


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
