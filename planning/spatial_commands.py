"""The spatial branch of ``ratmotion check`` and ``ratmotion sweep`` (``space = "spatial"``).

``cmd_check`` / ``cmd_sweep`` call one function each and print the payload:

- :func:`run_spatial_check` ``(scene, args) -> (payload, exit code)``: the JSON fields of the
  planar check (``verdict, t_free, t_hit, obstacle, min_distance, interpolation, motion, stats,
  seconds``; the caller adds ``scene``, ``name``, ``seconds_total``); exit 0 free, 1 collision,
  3 undecided.
- :func:`run_spatial_sweep` ``(scene, args) -> (payload, exit code)``: ``measure = "volume"``,
  ``lower, upper, gap, regions = None, seconds``; writes ``args.stl`` / ``args.glb`` (the outer
  bound, a watertight mesh) and ``args.png`` / ``args.svg`` (obstacles, sampled body positions
  and the outer bound) when those attributes are set; exit 0 when the gap reached
  ``args.rel_gap``, else 3.

Invalid input raises :class:`~ratmotion.motions.errors.RatmotionError` (one line per problem,
prefixed with the scene path); the caller prints it and exits with 2.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ratmotion.geometry.certify3d import certify_spatial, scene_motion3d, scene_solids
from ratmotion.geometry.sweep3d import inner_mesh, swept_volume, write_mesh
from ratmotion.motions.errors import InvalidInputError

__all__ = ["run_spatial_check", "run_spatial_sweep", "draw_scene_sweep", "EXIT_CODES"]

from ratmotion.planning.cmd_check import EXIT_CODES, certificate_payload  # noqa: E402


def run_spatial_check(scene: Any, args: Any) -> tuple[dict, int]:
    """Certified check of a spatial scene; ``args.tolerance`` (None: ``[check] tolerance``) and
    ``args.clearance`` (default 0)."""
    tol = getattr(args, "tolerance", None)
    tolerance = scene.check.tolerance if tol is None else float(tol)
    clearance = float(getattr(args, "clearance", 0.0) or 0.0)
    body, obstacles = scene_solids(scene)
    motion, interp = scene_motion3d(scene)
    cert = certify_spatial(motion, body, obstacles, tolerance=tolerance, clearance=clearance)
    payload = certificate_payload(cert, motion, interp)
    return payload, EXIT_CODES[cert.verdict]


def draw_scene_sweep(paths: list, scene: Any, motion: Any, body: Any, obstacles: list,
                     result: Any, n_positions: int = 7) -> None:
    """Picture of a spatial sweep: obstacles, ``n_positions`` body positions, outer bound."""
    from ratmotion.planning.pictures import draw_spatial_sweep

    a, b = motion.t_range
    mesh = inner_mesh(body, 2)
    v = np.asarray(mesh.vertices, float)
    Ms = motion.matrices(np.linspace(a, b, n_positions))
    positions = [(v @ M[1:, 1:].T + M[1:, 0], mesh.faces) for M in Ms]
    draw_spatial_sweep(paths, obstacles=[o.mesh for o in obstacles], positions=positions,
                       swept=result.upper_mesh,
                       title=f"{scene.name}: swept volume {result.lower:.6g} .. {result.upper:.6g}")


def run_spatial_sweep(scene: Any, args: Any) -> tuple[dict, int]:
    """Swept-volume bounds of a spatial scene; ``args.rel_gap`` and optional ``args.stl``,
    ``args.glb``, ``args.png``, ``args.svg`` output paths."""
    rel_gap = float(getattr(args, "rel_gap", 0.01))
    body, obstacles = scene_solids(scene)
    if not body.watertight:
        raise InvalidInputError(f"{scene.path}: body.mesh: mesh is not watertight, so it has no "
                                f"volume to sweep")
    motion, _ = scene_motion3d(scene)
    res = swept_volume(motion, body, rel_gap=rel_gap)
    for key in ("stl", "glb"):
        path = getattr(args, key, None)
        if path:
            write_mesh(res.upper_mesh, path)
    pics = [getattr(args, k, None) for k in ("png", "svg")]
    if any(pics):
        draw_scene_sweep([p for p in pics if p], scene, motion, body, obstacles, res)
    payload = {"measure": "volume", "lower": res.lower, "upper": res.upper, "gap": res.gap,
               "regions": None, "seconds": res.seconds}
    return payload, 0 if res.converged else 3
