"""The bracket of a motion's true minimum distance that ``ratmotion check --clearance D``
reports.

A check with clearance D > 0 proves "every distance > D" or finds a time where the body comes
within D of an obstacle.  The second is not a contact: :func:`clearance_bracket` says which it
is by a certified check with clearance 0, and brackets the true minimum distance over the
motion:

- ``lower``: the certified lower bound (``Certificate.distance_lower_bound`` of the
  clearance-0 check; planar checks refined with ``clearance_gap = 0.01``); 0 for a contact;
- ``upper``: the smallest distance at ``samples`` evenly spaced parameter values, of the
  inscribed polygons of circles (planar, shapely, so each sample is a true distance of a
  subset and bounds the minimum from above) or fcl's distance of the exact solids (spatial;
  an estimate, fcl may overestimate in symmetric poses), with its time ``t_upper``.

It takes the motion and the converted geometry of the check it brackets
(:func:`ratmotion.planning.tasks.results.check_scene` builds them once); the clearance-0 check
is not the check with clearance D, whose certificate says nothing about contact, so it runs
here.  The two sides differ only through the space object
(:mod:`ratmotion.planning.spaces`): its check, its sampled distances and their cap.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from ratmotion.planning.spaces import PLANAR, CheckOptions, space_of

if TYPE_CHECKING:
    from numpy.typing import ArrayLike

    from ratmotion.geometry.figures import ObstacleSet, PlanarShape
    from ratmotion.geometry.solids import Solid
    from ratmotion.motions.planar import PlanarMotion
    from ratmotion.motions.spatial import SphericalMotion, SpatialMotion
    from ratmotion.planning.spaces import Space

__all__ = ["clearance_bracket", "sampled_distances_planar", "BRACKET_CLEARANCE_GAP"]

#: ``clearance_gap`` of the clearance-0 check where the space refines its clearance bound
#: (planar): the lower bound is within 1 % of the true minimum distance.
BRACKET_CLEARANCE_GAP = 0.01


def sampled_distances_planar(motion: PlanarMotion, body: PlanarShape, obstacles: ObstacleSet,
                             ts: ArrayLike) -> np.ndarray:
    """Distances (len(ts), n_obstacles) from the body at ``motion(ts)`` to each obstacle:
    exact for polygons, inscribed 64-gons for circles (so never below the true distance)
    (:meth:`~ratmotion.planning.spaces.PlanarSpace.sampled_distances`).

    ``body`` a :class:`~ratmotion.geometry.figures.PlanarShape`, ``obstacles`` an
    :class:`~ratmotion.geometry.figures.ObstacleSet`.
    """
    return PLANAR.sampled_distances(motion, body, obstacles, ts)


def clearance_bracket(motion: PlanarMotion | SpatialMotion | SphericalMotion,
                      body: PlanarShape | Solid, obstacles: ObstacleSet | list[Solid], *,
                      tolerance: float | None, space: Space | str, samples: int = 2001) -> dict:
    """Contact or not, and the bracket of the true minimum distance of ``motion``.

    Parameters
    ----------
    motion, body, obstacles
        The motion and the converted geometry of the check
        (:meth:`~ratmotion.planning.spaces.PlanarSpace.scene_geometry`).
    tolerance : float or None
        Of the clearance-0 certified check (None: its default).
    space : Space or str
        The side (:func:`~ratmotion.planning.spaces.space_of`).
    samples : int
        Evenly spaced parameter values of the upper bound (at most the space's
        ``max_distance_samples``).

    Returns
    -------
    dict
        ``contact`` (bool: the clearance-0 certified check found a collision),
        ``obstacle``, ``t_hit`` (of that contact, else None), ``lower`` (certified lower
        bound of the minimum distance, 0 for a contact, None when undecided), ``upper``
        (smallest sampled distance), ``t_upper`` and ``obstacle_upper`` (where it was seen).
    """
    space = space_of(space)
    gap = BRACKET_CLEARANCE_GAP if space.refines_clearance else None
    cert = space.certify(motion, body, obstacles,
                         CheckOptions(tolerance=tolerance, clearance=0.0, clearance_gap=gap))
    a, b = motion.t_range
    cap = space.max_distance_samples
    ts = np.linspace(a, b, samples if cap is None else min(samples, cap))
    d = space.sampled_distances(motion, body, obstacles, ts)
    contact = cert.verdict == "collision"
    out: dict = {"contact": contact, "obstacle": cert.obstacle if contact else None,
                 "t_hit": cert.t_hit if contact else None,
                 "lower": 0.0 if contact else (float(cert.distance_lower_bound)
                                               if cert.verdict == "free" else None),
                 "upper": None, "t_upper": None, "obstacle_upper": None}
    if d.size:
        i, k = np.unravel_index(int(np.argmin(d)), d.shape)
        out.update(upper=0.0 if contact else float(d[i, k]), t_upper=float(ts[i]),
                   obstacle_upper=int(k))
        if out["lower"] is not None and out["upper"] < out["lower"]:  # fcl's estimate below a proof
            out["upper"] = out["lower"]
    if contact:
        out["t_upper"], out["obstacle_upper"] = cert.t_hit, cert.obstacle
    return out
