"""The files ``ratmotion sweep`` writes for a spatial scene (``space = "spatial"``).

:func:`write_spatial_sweep` writes the outer bound of a swept volume
(:class:`ratmotion.planning.tasks.results.SceneSweep` of a spatial scene; a watertight mesh) as STL
or GLB, and :func:`draw_scene_sweep` the picture: obstacles, sampled body positions and the
outer bound.  The sweep itself is :func:`ratmotion.planning.tasks.results.sweep_scene`.
"""

from __future__ import annotations

from typing import Any

import numpy as np

__all__ = ["write_spatial_sweep", "draw_scene_sweep"]


def draw_scene_sweep(paths: list, scene: Any, motion: Any, body: Any, obstacles: list,
                     result: Any, n_positions: int = 7) -> None:
    """Picture of a spatial sweep: obstacles, ``n_positions`` body positions, outer bound."""
    from ratmotion.geometry.sweep3d import inner_mesh
    from ratmotion.pictures.drawing import draw_spatial_sweep

    a, b = motion.t_range
    mesh = inner_mesh(body, 2)
    v = np.asarray(mesh.vertices, float)
    Ms = motion.matrices(np.linspace(a, b, n_positions))
    positions = [(v @ M[1:, 1:].T + M[1:, 0], mesh.faces) for M in Ms]
    draw_spatial_sweep(paths, obstacles=[o.mesh for o in obstacles], positions=positions,
                       swept=result.upper_mesh,
                       title=f"{scene.name}: swept volume {result.lower:.6g} .. {result.upper:.6g}")


def write_spatial_sweep(scene: Any, sweep: Any, *, stl: str | None = None, glb: str | None = None,
                        png: str | None = None, svg: str | None = None) -> None:
    """Write the outer bound of a spatial scene's sweep (``sweep.result.upper_mesh``) to the
    ``stl`` / ``glb`` paths given, and its picture (:func:`draw_scene_sweep`) to ``png`` /
    ``svg``."""
    from ratmotion.geometry.sweep3d import write_mesh
    from ratmotion.planning.scene.convert import scene_solids

    for path in (stl, glb):
        if path:
            write_mesh(sweep.result.upper_mesh, path)
    pictures = [p for p in (png, svg) if p]
    if pictures:
        _, obstacles = scene_solids(scene)
        draw_scene_sweep(pictures, scene, sweep.motion, sweep.body, obstacles, sweep.result)
