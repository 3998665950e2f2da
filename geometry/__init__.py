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

from ratmotion.geometry.certify import VERDICTS, Certificate, CheckStats, certify_bezier, certify_planar, figure_hits
from ratmotion.geometry.figures import (
    ObstacleSet,
    PlanarShape,
    circle_polygon,
    convex_decomposition,
    pad_parts,
    place_shape,
)
from ratmotion.geometry.hulls import (
    control_point_sets,
    control_positions,
    cut_pieces,
    evaluate_pieces,
    evaluate_segments,
    hulls_of,
    hulls_with_scale,
    part_hulls,
    piece_scale,
    rounding_margin,
    split_pieces,
    split_uniform,
)
from ratmotion.geometry.sweep import SweptArea, circle_sides_for_gap, hull_levels, sweep_bezier, swept_area

__all__ = [
    # figures
    "PlanarShape",
    "ObstacleSet",
    "circle_polygon",
    "convex_decomposition",
    "pad_parts",
    "place_shape",
    # hulls
    "split_pieces",
    "split_uniform",
    "cut_pieces",
    "evaluate_pieces",
    "evaluate_segments",
    "control_positions",
    "part_hulls",
    "hulls_with_scale",
    "control_point_sets",
    "hulls_of",
    "piece_scale",
    "rounding_margin",
    # certify
    "VERDICTS",
    "Certificate",
    "CheckStats",
    "certify_planar",
    "certify_bezier",
    "figure_hits",
    # sweep
    "SweptArea",
    "swept_area",
    "sweep_bezier",
    "hull_levels",
    "circle_sides_for_gap",
]
