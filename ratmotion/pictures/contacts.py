"""Where a collision happens, for its picture: the contact of a check's certificate.

A :class:`~ratmotion.geometry.certify.Certificate` of a collision names the end ``t_free`` of
the certified-free prefix, the witness time ``t_hit`` (the body at ``t_hit`` touches the
obstacle) and the obstacle hit, but no point.  :func:`contact_of` finds the witness point for
the picture: planar, a point of the placed body's intersection with the obstacle (or, where
they only touch within the rounding margins, the middle of their shortest connecting
segment); spatial, the mean of fcl's contact points of the placed body mesh and the
obstacle's mesh (through trimesh's collision manager), or the middle of their nearest points
where the meshes drawn do not meet (a primitive touched on its exact surface, or within the
margins), or the body's centre where it lies wholly inside the obstacle.  Pictures only: no
verdict depends on it.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

__all__ = ["Contact", "contact_of", "planar_contact_point", "spatial_contact_point",
           "placed_solid_mesh"]


@dataclass(frozen=True)
class Contact:
    """What a collision picture marks.

    Attributes
    ----------
    verdict : str
        The certificate's verdict.
    t_free, t_hit : float or None
        The certificate's bracket of the first contact: certified free up to ``t_free``, in
        contact at ``t_hit``.
    obstacle : int or None
        Index of the obstacle hit.
    point : (2,) or (3,) float or None
        The contact witness (None without a collision).
    """

    verdict: str
    t_free: float | None
    t_hit: float | None
    obstacle: int | None
    point: NDArray | None

    def __post_init__(self) -> None:
        if self.point is not None:
            p = np.array(self.point, dtype=float)
            p.setflags(write=False)
            object.__setattr__(self, "point", p)


def planar_contact_point(motion: Any, body: Any, obstacle: Any, t: float) -> NDArray:
    """A point where the planar ``body`` (a ``PlanarShape``) at time ``t`` of ``motion`` meets
    ``obstacle`` (a ``PlanarShape``): inside their intersection when it has area or length,
    else the middle of their shortest connecting segment."""
    import shapely

    from ratmotion.geometry.figures import place_shape

    m = motion.matrices(np.array([float(t)]))
    placed = place_shape(body, m / m[:, :1, :1], sides=256)[0][0]
    region = obstacle.region(kind="outer", sides=256)
    both = shapely.intersection(placed, region)
    if not both.is_empty:
        return np.asarray(shapely.point_on_surface(both).coords[0], float)
    line = np.asarray(shapely.shortest_line(placed, region).coords, float)
    return line.mean(axis=0)


def placed_solid_mesh(body: Any, matrix: NDArray) -> tuple[NDArray, NDArray]:
    """(vertices, faces) of a Solid's mesh at a spatial motion matrix (4 x 4, weight first)."""
    m = np.asarray(matrix, float)
    m = m / m[0, 0]
    v = np.asarray(body.mesh.vertices, float) @ m[1:, 1:].T + m[1:, 0]
    return v, np.asarray(body.mesh.faces)


def spatial_contact_point(motion: Any, body: Any, obstacle: Any, t: float) -> NDArray:
    """A point where the spatial ``body`` (a ``Solid``) at time ``t`` of ``motion`` meets
    ``obstacle`` (a ``Solid``): the mean of the contact points of their meshes, else the middle
    of their nearest points, else (the body inside the obstacle) the body's centre."""
    from trimesh.collision import CollisionManager

    m = motion.matrices(np.array([float(t)]))[0]
    m = m / m[0, 0]
    transform = np.eye(4)
    transform[:3, :3], transform[:3, 3] = m[1:, 1:], m[1:, 0]
    manager = CollisionManager()
    manager.add_object("obstacle", obstacle.mesh)
    hit, contacts = manager.in_collision_single(body.mesh, transform=transform, return_data=True)
    if hit and contacts:
        return np.mean([np.asarray(c.point, float) for c in contacts], axis=0)
    distance, _, data = manager.min_distance_single(body.mesh, transform=transform,
                                                    return_name=True, return_data=True)
    if distance > 0:
        return 0.5 * (np.asarray(data.point("obstacle"), float)
                      + np.asarray(data.point("__external"), float))
    v, _ = placed_solid_mesh(body, m)
    return v.mean(axis=0)


def contact_of(certificate: Any, motion: Any, body: Any, obstacles: Any, *, planar: bool) -> Contact:
    """The :class:`Contact` of a check's ``certificate`` for ``motion``, ``body`` and
    ``obstacles`` as the check took them (planar: a ``PlanarShape`` and an ``ObstacleSet``;
    spatial: a ``Solid`` and a list of Solids)."""
    t_hit, k = certificate.t_hit, certificate.obstacle
    point = None
    if certificate.verdict == "collision" and t_hit is not None and k is not None:
        shapes = list(obstacles)
        find = planar_contact_point if planar else spatial_contact_point
        point = find(motion, body, shapes[int(k)], float(t_hit))
    return Contact(certificate.verdict, certificate.t_free, t_hit, k, point)
