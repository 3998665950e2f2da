"""``ratmotion.geometry``: bodies, obstacles, certified collision checks and swept regions.

Planar (shapely 2):

* :mod:`~ratmotion.geometry.figures`: :class:`PlanarShape` (polygons with holes,
  multipolygons, exact circles), convex decomposition, :class:`ObstacleSet` (STRtree).
* :mod:`~ratmotion.geometry.hulls`: vectorized de Casteljau subdivision of Bezier motion
  pieces and the convex hulls of control positions (Wagner 1995, eq. 11).
* :mod:`~ratmotion.geometry.certify`: :func:`certify_planar` -> :class:`Certificate`
  (``free`` / ``collision`` / ``undecided``), with certified clearance.
* :mod:`~ratmotion.geometry.sweep`: :func:`swept_area` -> :class:`SweptArea`, two-sided
  bounds refined to a relative gap (Wagner, Figure 3).

Imports only :mod:`ratmotion.motions`.  Motions map body coordinates to world coordinates,
points homogeneous with the weight first (see :mod:`ratmotion.motions`).
"""

from __future__ import annotations

from ratmotion._lazy import lazy_exports

#: Where each public name lives; imported on first use (PEP 562), so that importing one
#: submodule (e.g. the errors, for the command line) does not import all of them.
_WHERE = {
    "PlanarShape": "ratmotion.geometry.figures",
    "ObstacleSet": "ratmotion.geometry.figures",
    "circle_polygon": "ratmotion.geometry.figures",
    "convex_decomposition": "ratmotion.geometry.figures",
    "pad_parts": "ratmotion.geometry.figures",
    "place_shape": "ratmotion.geometry.figures",
    "split_pieces": "ratmotion.geometry.hulls",
    "split_uniform": "ratmotion.geometry.hulls",
    "cut_pieces": "ratmotion.geometry.hulls",
    "evaluate_pieces": "ratmotion.geometry.hulls",
    "evaluate_segments": "ratmotion.geometry.hulls",
    "control_positions": "ratmotion.geometry.hulls",
    "part_hulls": "ratmotion.geometry.hulls",
    "hulls_with_scale": "ratmotion.geometry.hulls",
    "control_point_sets": "ratmotion.geometry.hulls",
    "hulls_of": "ratmotion.geometry.hulls",
    "piece_scale": "ratmotion.geometry.hulls",
    "rounding_margin": "ratmotion.geometry.hulls",
    "VERDICTS": "ratmotion.geometry.certify",
    "Certificate": "ratmotion.geometry.certify",
    "CheckStats": "ratmotion.geometry.certify",
    "certify_planar": "ratmotion.geometry.certify",
    "certify_bezier": "ratmotion.geometry.certify",
    "figure_hits": "ratmotion.geometry.certify",
    "SweptArea": "ratmotion.geometry.sweep",
    "swept_area": "ratmotion.geometry.sweep",
    "sweep_bezier": "ratmotion.geometry.sweep",
    "hull_levels": "ratmotion.geometry.sweep",
    "circle_sides_for_gap": "ratmotion.geometry.sweep",
}

__all__ = list(_WHERE)

__getattr__, __dir__ = lazy_exports(__name__, _WHERE)
