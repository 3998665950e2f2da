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
"""

from __future__ import annotations

from typing import Any

import numpy as np
import shapely

__all__ = ["clearance_bracket", "sampled_distances_planar"]


def sampled_distances_planar(motion: Any, body: Any, obstacles: Any,
                             ts: np.ndarray) -> np.ndarray:
    """Distances (len(ts), n_obstacles) from the body at ``motion(ts)`` to each obstacle:
    exact for polygons, inscribed 64-gons for circles (so never below the true distance).

    ``body`` a :class:`~ratmotion.geometry.figures.PlanarShape`, ``obstacles`` an
    :class:`~ratmotion.geometry.figures.ObstacleSet`; vectorized over ``ts`` (one
    ``shapely.transform`` over copies of the body, one ``shapely.distance`` call).
    """
    region = body.region(kind="inner", sides=64)
    n = len(shapely.get_coordinates(region))
    M = motion.matrices(np.asarray(ts, float))  # (T, 3, 3), weight 1

    def place(xy: np.ndarray) -> np.ndarray:
        p = xy.reshape(len(M), n, 2)
        out = np.einsum("tij,tnj->tni", M[:, 1:, 1:], p) + M[:, None, 1:, 0]
        return out.reshape(-1, 2)

    placed = shapely.transform(np.full(len(M), region, dtype=object), place)
    obs = np.array([s.region(kind="inner", sides=64) for s in obstacles.shapes], dtype=object)
    if obs.size == 0:
        return np.full((len(M), 0), np.inf)
    return shapely.distance(placed[:, None], obs[None, :])


def clearance_bracket(scene: Any, tolerance: float, samples: int = 2001) -> dict:
    """Contact or not, and the bracket of the true minimum distance of the scene's motion.

    Returns
    -------
    dict
        ``contact`` (bool: the clearance-0 certified check found a collision),
        ``obstacle``, ``t_hit`` (of that contact, else None), ``lower`` (certified lower
        bound of the minimum distance, 0 for a contact, None when undecided), ``upper``
        (smallest sampled distance), ``t_upper`` and ``obstacle_upper`` (where it was seen).
    """
    from ratmotion.planning.scene.convert import scene_geometry
    from ratmotion.planning.scene.motion import scene_motion

    if scene.space == "spatial":
        from ratmotion.geometry.certify3d import certify_spatial
        from ratmotion.geometry.solids import ExactScene

        body, obstacles = scene_geometry(scene)
        motion, _ = scene_motion(scene)
        cert = certify_spatial(motion, body, obstacles, tolerance=tolerance, clearance=0.0)
        a, b = motion.t_range
        ts = np.linspace(a, b, min(samples, 501))
        exact = ExactScene(body, obstacles)
        Ms = motion(ts)
        d = np.array([[exact.distance_one(i, m) for i in range(len(obstacles))] for m in Ms])
    else:
        from ratmotion.geometry.certify import certify_planar

        motion, _ = scene_motion(scene)
        body, obstacles = scene_geometry(scene)
        cert = certify_planar(motion, body, obstacles, tolerance=tolerance, clearance=0.0,
                              clearance_gap=0.01)
        a, b = motion.t_range
        ts = np.linspace(a, b, samples)
        d = sampled_distances_planar(motion, body, obstacles, ts)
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
