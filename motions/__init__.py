"""Rational B-spline motions: the mathematics of ratmotion (numpy and scipy only).

Frame convention (documented once): a motion maps moving-frame (body) coordinates to
fixed-frame (world) coordinates.  Points are homogeneous with the weight first: a planar body
point (x, y) is ``p = (1, x, y)``, a spatial one ``(1, x, y, z)``, and ``M(t) @ p`` is its world
position at time t (divide by the first entry).  Entry ``[0, 0]`` of every motion matrix is its
weight.  A planar pose (x, y, phi) rotates the body by phi, then translates it by (x, y); a
spatial pose is (x, y, z, qx, qy, qz, qw) with the quaternion's scalar last (as in scipy).
Changing the moving frame maps M(t) to M(t) A, changing the fixed frame maps it to B M(t).

Modules: :mod:`.bspline` (B-spline machinery), :mod:`.planar` (kinematic mappings,
:class:`PlanarMotion`), :mod:`.interpolate` (schemes by name), :mod:`.quartic` (Wagner's C2
quartic scheme), :mod:`.quaternion` and :mod:`.spatial` (spherical and spatial motions),
:mod:`.fourbar` (spherical four-bars), :mod:`.motion_json` (the JSON form), :mod:`.errors`.
"""

from .errors import (
    AbsoluteLineError,
    InterpolationError,
    InvalidInputError,
    KnotVectorError,
    MotionJSONError,
    RatmotionError,
    SchemeNotApplicableError,
)
from .interpolate import InterpolationResult, interpolate_poses
from .motion_json import motion_from_json, motion_to_json, read_motion, write_motion
from .planar import (
    NurbsCurve,
    PlanarMotion,
    image_to_matrix,
    image_to_pose,
    matrix_to_pose,
    pose_to_image,
    pose_to_matrix,
)

__all__ = [
    "AbsoluteLineError",
    "InterpolationError",
    "InvalidInputError",
    "KnotVectorError",
    "MotionJSONError",
    "RatmotionError",
    "SchemeNotApplicableError",
    "InterpolationResult",
    "interpolate_poses",
    "motion_from_json",
    "motion_to_json",
    "read_motion",
    "write_motion",
    "NurbsCurve",
    "PlanarMotion",
    "image_to_matrix",
    "image_to_pose",
    "matrix_to_pose",
    "pose_to_image",
    "pose_to_matrix",
]
