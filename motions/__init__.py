"""Rational B-spline motions: the mathematics of ratmotion (numpy and scipy only).

Frame convention (documented once): a motion maps moving-frame (body) coordinates to
fixed-frame (world) coordinates.  Points are homogeneous with the weight first: a planar body
point (x, y) is ``p = (1, x, y)``, a spatial one ``(1, x, y, z)``, and ``M(t) @ p`` is its world
position at time t (divide by the first entry).  Entry ``[0, 0]`` of every motion matrix is its
weight.  A planar pose (x, y, phi) rotates the body by phi, then translates it by (x, y); a
spatial pose is (x, y, z, qx, qy, qz, qw) with the quaternion's scalar last (as in scipy).
Changing the moving frame maps M(t) to M(t) A, changing the fixed frame maps it to B M(t).

Modules: :mod:`.bspline` (B-spline machinery, the one de Casteljau splitter),
:mod:`.rational` (:class:`RationalMotion`, what planar and spatial motions share, and the
result type of every interpolation scheme), :mod:`.planar` (kinematic mappings,
:class:`PlanarMotion`), :mod:`.interpolate` (schemes by name), :mod:`.quartic` (Wagner's C2
quartic scheme; its steps in :mod:`.quartic_estimate`, :mod:`.quartic_insert`,
:mod:`.quartic_lambda` and :mod:`.quartic_bezier`), :mod:`.quaternion` and :mod:`.spatial` (spherical and spatial motions),
:mod:`.fourbar` (spherical four-bars: dyads, the linkage, its loops and Grashof types; the
paper's problems on it in :mod:`.fourbar_approximation` (problem 1 and its certified bound),
:mod:`.fourbar_synthesis` (problem 2, with normal-distance fitting in :mod:`.fourbar_fit`) and
:mod:`.fourbar_constrained` (problem 3, the constraint residuals); the image curve's
classification in :mod:`.fourbar_classify`), :mod:`.motion_json` (the JSON form),
:mod:`.intersections` (certified trajectory intersections, Remark 2), :mod:`.control_structure`
(control positions from other forms of a motion, Corollary 1; quasi-elliptic maps); errors in
:mod:`ratmotion.errors`.
"""

from __future__ import annotations

from ratmotion._lazy import lazy_exports

#: Where each public name lives; imported on first use (PEP 562), so that importing one
#: submodule (e.g. the errors, for the command line) does not import all of them.
_WHERE = {
    "AbsoluteLineError": "ratmotion.errors",
    "InterpolationError": "ratmotion.errors",
    "InvalidInputError": "ratmotion.errors",
    "KnotVectorError": "ratmotion.errors",
    "MotionJSONError": "ratmotion.errors",
    "RatmotionError": "ratmotion.errors",
    "SchemeNotApplicableError": "ratmotion.errors",
    "InterpolationResult": "ratmotion.motions.rational",
    "interpolate_poses": "ratmotion.motions.interpolate",
    "motion_from_json": "ratmotion.motions.motion_json",
    "motion_to_json": "ratmotion.motions.motion_json",
    "read_motion": "ratmotion.motions.motion_json",
    "write_motion": "ratmotion.motions.motion_json",
    "NurbsCurve": "ratmotion.motions.planar",
    "PlanarMotion": "ratmotion.motions.planar",
    "image_to_matrix": "ratmotion.motions.planar",
    "image_to_pose": "ratmotion.motions.planar",
    "matrix_to_pose": "ratmotion.motions.planar",
    "pose_to_image": "ratmotion.motions.planar",
    "pose_to_matrix": "ratmotion.motions.planar",
    "RationalMotion": "ratmotion.motions.rational",
    "ParameterBrackets": "ratmotion.motions.intersections",
    "TrajectoryMeetings": "ratmotion.motions.intersections",
    "circle_crossings": "ratmotion.motions.intersections",
    "line_crossings": "ratmotion.motions.intersections",
    "line_through": "ratmotion.motions.intersections",
    "trajectory_meetings": "ratmotion.motions.intersections",
    "bv_curve": "ratmotion.motions.control_structure",
    "change_frames": "ratmotion.motions.control_structure",
    "motion_from_bv_curve": "ratmotion.motions.control_structure",
    "motion_from_power_basis": "ratmotion.motions.control_structure",
    "motion_from_rotation_polynomials": "ratmotion.motions.control_structure",
    "quasi_elliptic_map": "ratmotion.motions.control_structure",
}

__all__ = list(_WHERE)

__getattr__, __dir__ = lazy_exports(__name__, _WHERE)
