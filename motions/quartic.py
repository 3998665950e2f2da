"""Wagner's C2 piecewise quartic interpolation of planar positions (Wagner 1995, eqs. 14-35).

The scheme interpolates positions ``D_i = (x_i, y_i, phi_i)`` at times ``t_0 < ... < t_n`` by a
C2 motion whose segments are rational Bezier motions of degree 4, the minimum degree that has
positions of vanishing angular velocity.  It works in the Bottema-Veldkamp image (eq. 14): an
equiform position ``[[w, 0, 0], [w e1, w e4, -w e3], [w e2, w e3, w e4]]`` has image
``e = (e1, e2, e3, e4)``; a given position has image ``(x, y, sin phi, cos phi)`` (eq. 17).

This module is the public entry: it checks the input (:func:`validate_positions`,
:func:`validate_closed_positions`), runs the steps, assembles and certifies the result, and
re-exports every step's public names.  Steps, each a function of its own:

1. :func:`estimate_spline` / :func:`estimate_quartics` -- velocity fields at the positions
   (eq. 23, or Remark 5 for ``frame_independent``), as an :class:`Estimator` that also yields
   positions to insert (:mod:`ratmotion.motions.quartic_estimate`).
2. :func:`insert_positions` -- positions of vanishing angular velocity (eq. 24, and segments
   whose end velocities both oppose the rotation) and intermediate positions for steps
   ``|Delta phi| >= pi`` (eq. 18), repeated until eqs. 18 and 24 hold
   (:mod:`ratmotion.motions.quartic_insert`).
3. :func:`lambda_system` and :func:`nearest_lambdas` -- the homogeneous tridiagonal system of
   C2 continuity of phi (eqs. 27-29) and its solution nearest to (1, ..., 1) (eqs. 30-31,
   Remark 6; two readings, ``lambda_rule`` "projection" or "chart"), with a sign constraint
   against loops (Figure 7) (:mod:`ratmotion.motions.quartic_lambda`).
4. :func:`rotation_quadratics` (eqs. 16, 21) and :func:`rotation_coefficients` (weights,
   eq. 32) (:mod:`ratmotion.motions.quartic_bezier`).
5. :func:`translation_points` -- outer Bezier points from the end velocities (eq. 33), inner
   ones from C2 continuity (eq. 34) with the free point chosen by eq. 35
   (:func:`free_point_midpoints`) or by the Bessel-like end condition
   (:func:`free_point_bessel`) (:mod:`ratmotion.motions.quartic_bezier`).
6. :func:`quartic_construction` assembles the Bezier control positions (subdividing the
   segments between two inflection positions, where ``w_1 = w_3 = 0``) and certifies the
   result; :func:`interpolate_quartic` wraps it in a :class:`PlanarMotion` (here).

Closed (periodic) sequences (``closed=True``, derived in :func:`interpolate_quartic`) change
steps 1, 3 and 5: :func:`estimate_periodic_spline`, :func:`closed_lambda_system` /
:func:`closed_lambdas` / :func:`adjust_velocities_closed` and :func:`closed_translation_points`,
each in the module of its step.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ratmotion.motions.bspline import halve_segments
from ratmotion.errors import InterpolationError, InvalidInputError, SchemeNotApplicableError
from ratmotion.motions.quartic_bezier import (
    bernstein_product,
    closed_translation_points,
    free_point_bessel,
    free_point_midpoints,
    least_moving_point,
    rotation_coefficients,
    rotation_quadratics,
    translation_points,
)
from ratmotion.motions.quartic_estimate import (
    Estimator,
    PiecewiseCubic,
    QuarticEstimator,
    RationalQuartic,
    SplineEstimator,
    _cross,
    estimate_periodic_spline,
    estimate_quartics,
    estimate_spline,
    half_angle_directions,
    not_a_knot_cubic,
    periodic_cubic,
    rational_quartic_through,
)
from ratmotion.motions.quartic_insert import TRANSLATION_TOL, AugmentedPositions, insert_positions
from ratmotion.motions.quartic_lambda import (
    _NEAREST_SPREAD,
    DEFAULT_LAMBDA_RULE,
    LAMBDA_RULES,
    _check_rule,
    _null_space,  # noqa: F401 (imported from here by tests/test_numpy_splines.py)
    _theta2_coefficients,
    adjust_velocities,
    adjust_velocities_closed,
    chart_point,
    closed_lambda_system,
    closed_lambdas,
    lambda_system,
    nearest_lambdas,
    nonnegative_least_squares,
)
from ratmotion.motions.rational import checked_times, readonly_array

if TYPE_CHECKING:  # pragma: no cover
    from ratmotion.motions.planar import PlanarMotion

__all__ = [
    "TRANSLATION_TOL",
    "Estimator",
    "PiecewiseCubic",
    "not_a_knot_cubic",
    "nonnegative_least_squares",
    "SplineEstimator",
    "RationalQuartic",
    "QuarticEstimator",
    "AugmentedPositions",
    "QuarticConstruction",
    "QuarticResult",
    "validate_positions",
    "half_angle_directions",
    "bernstein_product",
    "estimate_spline",
    "rational_quartic_through",
    "estimate_quartics",
    "insert_positions",
    "lambda_system",
    "nearest_lambdas",
    "chart_point",
    "adjust_velocities",
    "rotation_quadratics",
    "rotation_coefficients",
    "translation_points",
    "free_point_midpoints",
    "free_point_bessel",
    "least_moving_point",
    "LAMBDA_RULES",
    "DEFAULT_LAMBDA_RULE",
    "validate_closed_positions",
    "periodic_cubic",
    "estimate_periodic_spline",
    "closed_lambda_system",
    "closed_lambdas",
    "adjust_velocities_closed",
    "closed_translation_points",
    "quartic_construction",
    "interpolate_quartic",
]

_MAX_LAMBDA_REPAIRS = 6
# a lambda spreading more than this (max / min; _NEAREST_SPREAD for a nearest one) tries the
# velocity repair first (weights spread by the square); if the repair fails the lambda is kept
_CONSTRAINED_SPREAD = 100.0


# ---------------------------------------------------------------------------------------------
# input
# ---------------------------------------------------------------------------------------------
def validate_positions(poses: ArrayLike, times: ArrayLike | None = None) -> tuple[NDArray, NDArray]:
    """Check and convert positions ``(n+1, 3)`` [x, y, phi] and times (default ``i / n``).

    Angles are taken as given (never reduced modulo 2 pi).

    Raises
    ------
    InvalidInputError
        Wrong shape, fewer than 2 positions, non-finite values, or times not strictly
        increasing; the message names the index and value.
    """
    try:
        p = np.array(poses, dtype=float)
    except (TypeError, ValueError) as exc:
        raise InvalidInputError(f"poses: not an array of numbers ({exc})") from None
    if p.ndim != 2 or p.shape[1] != 3:
        raise InvalidInputError(f"poses: expected shape (n+1, 3) [x, y, phi], got {p.shape}")
    if p.shape[0] < 2:
        raise InvalidInputError(f"poses: need at least 2 positions, got {p.shape[0]}")
    bad = np.argwhere(~np.isfinite(p))
    if bad.size:
        i, j = bad[0]
        raise InvalidInputError(f"poses[{i}][{j}]: not finite ({p[i, j]})")
    n = p.shape[0] - 1
    t = np.arange(n + 1, dtype=float) / n if times is None else checked_times(times, n + 1)
    p.setflags(write=False)
    t.setflags(write=False)
    return p, t


# ---------------------------------------------------------------------------------------------
# closed (periodic) position sequences: input
# ---------------------------------------------------------------------------------------------
def validate_closed_positions(poses: ArrayLike, times: ArrayLike | None = None) -> tuple[NDArray, NDArray]:
    """Check a closed sequence: :func:`validate_positions`, at least 3 rows, and the last row the
    first position again, ``(x_n, y_n) = (x_0, y_0)`` and ``phi_n = phi_0 + 2 pi k`` for an integer
    k (the number of turns of the closed motion, taken as given like every angle; k = 0 for a
    motion that swings back).  Returns the rows with the last one set exactly to
    ``(x_0, y_0, phi_0 + 2 pi k)``.

    Raises
    ------
    InvalidInputError
        Naming ``poses[n]`` when it does not close the sequence (within 1e-9 relative).
    """
    p, t = validate_positions(poses, times)
    n = p.shape[0] - 1
    if n < 2:
        raise InvalidInputError(
            f"poses: a closed sequence needs at least 3 rows (the last repeats the first), got {n + 1}"
        )
    scale = 1.0 + float(np.abs(p[:, :2]).max())
    turns = (p[n, 2] - p[0, 2]) / (2.0 * np.pi)
    k = float(np.round(turns))
    if np.abs(p[n, :2] - p[0, :2]).max() > 1e-9 * scale or abs(turns - k) > 1e-9 * (1.0 + abs(turns)):
        close = [float(p[0, 0]), float(p[0, 1]), float(p[0, 2] + 2.0 * np.pi * k)]
        raise InvalidInputError(
            f"poses[{n}]: a closed sequence ends at its first position (x, y equal, phi + 2 pi k), "
            f"got {p[n].tolist()}; nearest closing position {close}"
        )
    q = p.copy()
    q[n] = (p[0, 0], p[0, 1], p[0, 2] + 2.0 * np.pi * k)
    return readonly_array(q), t


# ---------------------------------------------------------------------------------------------
# step 6: assembly
# ---------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class QuarticConstruction:
    """Everything the scheme computed, as read-only arrays.

    ``breaks`` (s+1,) and ``segments`` (s, 5, 3, 3): Bezier control positions per span (after
    subdividing segments with ``w_1 = w_3 = 0``); ``positions``: the augmented data (in the
    moving frame the scheme worked in, see ``estimate``); ``lambdas`` (m+1,) and
    ``lambda_how``: 'nearest' (eq. 31), 'constrained' (nearest same-sign lambda) or 'velocity'
    (:func:`adjust_velocities`); ``inserted`` (k, 4) rows [t, x, y, phi]; ``estimate``: 'spline'
    (eq. 23), 'quartics' (Remark 5) or 'canonical' (eq. 23 in the canonical moving frame, see
    :func:`quartic_construction`); ``velocity_scale`` (m+1,): the factors sigma of
    :func:`adjust_velocities` (ones unless ``lambda_how == 'velocity'``); ``closed``: a closed
    motion (:func:`interpolate_quartic`), whose ``estimate`` is 'periodic' (eq. 23 with a
    periodic spline), ``lambdas[-1]`` the seam's end factor and ``lambda_how`` 'nearest',
    'free' or 'velocity' (:func:`closed_lambdas`, :func:`adjust_velocities_closed`).
    """

    breaks: NDArray
    segments: NDArray
    positions: AugmentedPositions
    lambdas: NDArray
    lambda_how: str
    inserted: NDArray
    estimate: str = "spline"
    velocity_scale: NDArray | None = None
    closed: bool = False


def _rotation_certificate(R: NDArray, d: NDArray) -> NDArray:
    """Indices of segments whose rotation is not monotone in the direction of Delta phi.

    phi' = 2 cross(r, r') / |r|^2 and ``cross(r, r')`` has the Bernstein coefficients
    ``2 (cross(R0, R1), cross(R0, R2) / 2, cross(R1, R2))``; all >= 0 (times sign Delta phi)
    with ``cross(R0, R2) > 0`` proves a monotone rotation by exactly Delta phi (no loop).
    """
    sg = np.sign(d)
    c01 = _cross(R[:, 0], R[:, 1]) * sg
    c02 = _cross(R[:, 0], R[:, 2]) * sg
    c12 = _cross(R[:, 1], R[:, 2]) * sg
    scale = np.sum(R * R, axis=(1, 2))
    tol = -1e-12 * scale
    return np.flatnonzero((c01 < tol) | (c12 < tol) | (c02 <= 0))


def _move_body_origin(poses: NDArray, q: NDArray) -> NDArray:
    """Positions D_i T(q) of the moving frame whose origin is the body point q."""
    c, s = np.cos(poses[:, 2]), np.sin(poses[:, 2])
    x = poses[:, 0] + c * q[0] - s * q[1]
    y = poses[:, 1] + s * q[0] + c * q[1]
    return np.column_stack([x, y, poses[:, 2]])


def quartic_construction(
    poses: ArrayLike,
    times: ArrayLike | None = None,
    *,
    frame_independent: bool = False,
    closed: bool = False,
    lambda_rule: str = DEFAULT_LAMBDA_RULE,
) -> QuarticConstruction:
    """Run Wagner's quartic scheme (eqs. 14-35) and return its Bezier control positions.

    With ``frame_independent`` the velocity fields come from the quartics of Remark 5 and the
    free point from the Bessel-like end condition.  Those quartics are poor estimates of
    irregular data; where that scheme fails (an :class:`InterpolationError`) the construction
    falls back to the spline estimate of eq. 23 in the canonical moving frame whose origin is
    :func:`least_moving_point` (cf. the paper's Figure 9, origin at the centre of gravity), which
    is also independent of both frames.  ``estimate`` in the result says which was used.

    See :func:`interpolate_quartic` for the parameters and errors.
    """
    _check_rule(lambda_rule)
    if closed:
        if frame_independent:
            raise InvalidInputError(
                "frame_independent: not available for closed motions (the quartics of Remark 5 "
                "need five positions around each one; closed motions use the periodic spline)"
            )
        return _construct_closed(*validate_closed_positions(poses, times), lambda_rule)
    p, t = validate_positions(poses, times)
    if not frame_independent:
        return _construct(p, t, "spline", lambda_rule)
    if p.shape[0] < 5:
        raise InvalidInputError(f"poses: frame_independent needs at least 5 positions, got {p.shape[0]}")
    d0 = np.diff(p[:, 2])
    if np.any(np.abs(d0) < TRANSLATION_TOL):
        return _construct(p, t, "spline", lambda_rule)  # raises the translational-segment error
    try:
        return _construct(p, t, "quartics", lambda_rule)
    except SchemeNotApplicableError:
        raise
    except InterpolationError:
        pass
    q = least_moving_point(p)
    con = _construct(_move_body_origin(p, q), t, "spline", lambda_rule)
    back = np.eye(3)
    back[1:, 0] = -q
    seg = np.einsum("skij,jl->skil", con.segments, back)
    seg.setflags(write=False)
    ins = con.inserted.copy()
    if ins.size:
        ins[:, 1:4] = _move_body_origin(ins[:, 1:4], -q)
    return QuarticConstruction(
        con.breaks,
        seg,
        con.positions,
        con.lambdas,
        con.lambda_how,
        readonly_array(ins),
        "canonical",
        con.velocity_scale,
    )


def _construct(p: NDArray, t: NDArray, estimate: str, lambda_rule: str = DEFAULT_LAMBDA_RULE) -> QuarticConstruction:
    """The scheme with velocity estimate 'spline' (eq. 23) or 'quartics' (Remark 5)."""
    frame_independent = estimate == "quartics"
    if frame_independent:
        est: Estimator = estimate_quartics(p, t)
    else:
        est = estimate_spline(p, t)
    extra: list[float] = []
    sigma = None
    for attempt in range(_MAX_LAMBDA_REPAIRS + 1):
        aug = insert_positions(p, t, est, extra)
        A = lambda_system(aug.poses[:, 2], aug.times, aug.velocities[:, 2])
        lam, nearest, how = nearest_lambdas(A, rule=lambda_rule)
        spread = _NEAREST_SPREAD if how == "nearest" else _CONSTRAINED_SPREAD
        if lam is not None and lam.max() <= spread * lam.min():
            break
        rep = adjust_velocities(aug.poses[:, 2], aug.times, aug.velocities[:, 2])
        if rep is None and lam is not None:
            break  # a widely spread same-sign lambda is still valid
        if rep is not None:
            sigma, lam = rep
            if lambda_rule == "chart":
                lam = lam / lam[0]
            vel = aug.velocities * sigma[:, None]
            aug = AugmentedPositions(aug.times, aug.poses, readonly_array(vel), aug.given, aug.kind, aug.source)
            how = "velocity"
            break
        flips = np.flatnonzero(nearest[:-1] * nearest[1:] <= 0)
        i = int(flips[0]) if flips.size else int(np.argmin(nearest))
        i = min(i, aug.times.size - 2)
        j = int(aug.source[i])
        if attempt == _MAX_LAMBDA_REPAIRS:
            raise InterpolationError(
                f"segment {j} (t in [{t[j]}, {t[j + 1]}]): the lambda factors of eqs. 27-31 change sign "
                "(a looping segment, Figure 7) and no same-sign solution exists even after inserting "
                f"{len(extra)} positions; try a parameterization closer to uniform"
            )
        extra.append(0.5 * (aug.times[i] + aug.times[i + 1]))
    assert lam is not None
    phi, tt, om = aug.poses[:, 2], aug.times, aug.velocities[:, 2]
    free: str | NDArray = "midpoints"
    if frame_independent:
        a, b, _, _ = _theta2_coefficients(np.diff(phi)[:1], np.diff(tt)[:1], om[:1], om[1:2])
        phi_dd0 = 2.0 * (a[0] + b[0] * lam[1] / lam[0]) / (tt[1] - tt[0]) ** 2
        q0 = rational_quartic_through(p[:5], t[:5])
        free = free_point_bessel(q0, p[:5], float(t[0]), float(om[0]), float(phi[0]), phi_dd0)
    return _assemble(t, aug, lam, how, sigma, estimate, free)


def _assemble(
    t: NDArray,
    aug: AugmentedPositions,
    lam: NDArray,
    how: str,
    sigma: NDArray | None,
    estimate: str,
    free: str | NDArray,
    *,
    closed_acc: NDArray | None = None,
) -> QuarticConstruction:
    """Steps 4-6 for chosen factors ``lam``: rotation (eqs. 16, 21, 32), translation (eqs.
    33-35 with ``free``; for a closed motion, given the estimate's accelerations ``closed_acc``,
    :func:`closed_translation_points`), certificates, subdivision of segments with
    ``w_1 = w_3 = 0``."""
    phi, tt, om = aug.poses[:, 2], aug.times, aug.velocities[:, 2]
    R = rotation_quadratics(phi, tt, om, lam)
    Wc, Sc, Cc = rotation_coefficients(R)
    closed = closed_acc is not None
    if closed_acc is not None:
        Pt, dxy = closed_translation_points(aug.poses[:, :2], aug.velocities[:, :2], closed_acc, tt, Wc)
        vel = np.concatenate([dxy, aug.velocities[:, 2:]], axis=1)
        aug = AugmentedPositions(aug.times, aug.poses, readonly_array(vel), aug.given, aug.kind, aug.source)
    else:
        Pt = translation_points(aug.poses[:, :2], aug.velocities[:, :2], tt, Wc, free)
    m = tt.size - 1
    seg = np.zeros((m, 5, 3, 3))
    seg[:, :, 0, 0] = Wc
    seg[:, :, 1, 0] = Pt[..., 0]
    seg[:, :, 2, 0] = Pt[..., 1]
    seg[:, :, 1, 1] = Cc
    seg[:, :, 2, 2] = Cc
    seg[:, :, 2, 1] = Sc
    seg[:, :, 1, 2] = -Sc
    d = np.diff(phi)
    loop = _rotation_certificate(R, d)
    if loop.size:
        j = int(aug.source[loop[0]])
        raise InterpolationError(
            f"segment {j} (t in [{t[j]}, {t[j + 1]}]): the rotation would not be monotone (a loop)"
        )
    # subdivide segments with vanishing inner weights (between two inflection positions)
    wmax = Wc.max(axis=1, keepdims=True)
    weak = np.any(Wc <= 1e-12 * wmax, axis=1)
    breaks = tt
    if weak.any():
        breaks, seg = halve_segments(tt, seg, weak)
    w = seg[:, :, 0, 0]
    badw = np.flatnonzero(np.any(w <= 1e-12 * w.max(axis=1, keepdims=True), axis=1))
    if badw.size:
        k = int(np.clip(np.searchsorted(t, breaks[badw[0]], side="right") - 1, 0, t.size - 2))
        raise InterpolationError(f"segment {k} (t in [{t[k]}, {t[k + 1]}]): a control weight is not positive")
    ins = ~aug.given
    inserted = np.concatenate([aug.times[ins, None], aug.poses[ins]], axis=1)
    seg.setflags(write=False)
    scale = np.ones(tt.size) if sigma is None else sigma
    return QuarticConstruction(
        readonly_array(breaks),
        seg,
        aug,
        readonly_array(lam),
        how,
        readonly_array(inserted.reshape(-1, 4)),
        estimate,
        readonly_array(scale),
        closed,
    )


def _periodic_seam(aug: AugmentedPositions) -> AugmentedPositions:
    """Make the seam's two velocity fields one: the end row takes the start row's velocity
    (the periodic spline gives both, equal up to rounding), and an angular velocity that
    insertion set to 0 at one side (a zero of the estimate next to the seam) is 0 at both."""
    vel = np.array(aug.velocities)
    zero = vel[0, 2] == 0.0 or vel[-1, 2] == 0.0
    vel[-1] = vel[0]
    if zero:
        vel[[0, -1], 2] = 0.0
    return AugmentedPositions(aug.times, aug.poses, readonly_array(vel), aug.given, aug.kind, aug.source)


def _construct_closed(p: NDArray, t: NDArray, lambda_rule: str) -> QuarticConstruction:
    """The scheme for a closed sequence (see :func:`interpolate_quartic`): periodic spline
    estimate, insertion as in the open case, the closed lambda system with its seam factor,
    velocity repair or midpoint insertion where it has no same-sign solution, the translation's
    seam condition."""
    est = estimate_periodic_spline(p, t)
    extra: list[float] = []
    sigma = None
    for attempt in range(_MAX_LAMBDA_REPAIRS + 1):
        aug = _periodic_seam(insert_positions(p, t, est, extra))
        phi, tt, om = aug.poses[:, 2], aug.times, aug.velocities[:, 2]
        A, Q = closed_lambda_system(phi, tt, om)
        lam, cands, how = closed_lambdas(A, Q, rule=lambda_rule)
        if lam is not None and lam.max() <= _CONSTRAINED_SPREAD * lam.min():
            break
        rep = adjust_velocities_closed(phi, tt, om)
        if rep is None and lam is not None:
            break  # a widely spread same-sign lambda is still valid
        if rep is not None:
            sigma, lam = rep
            lam = lam / lam[0] if lambda_rule == "chart" else lam / np.linalg.norm(lam)
            vel = aug.velocities * sigma[:, None]
            aug = AugmentedPositions(aug.times, aug.poses, readonly_array(vel), aug.given, aug.kind, aug.source)
            cands, how = (lam,), "velocity"
            break
        # no same-sign solution: halve the segment that turns most
        i = int(np.argmax(np.abs(np.diff(phi))))
        j = int(aug.source[i])
        if attempt == _MAX_LAMBDA_REPAIRS:
            raise InterpolationError(
                f"segment {j} (t in [{t[j]}, {t[j + 1]}]): the closed lambda system (eqs. 27-31 with "
                "the seam condition) has no same-sign solution even after inserting "
                f"{len(extra)} positions (a looping segment, Figure 7)"
            )
        extra.append(0.5 * (tt[i] + tt[i + 1]))
    assert lam is not None
    acc = est.spline(aug.times, 2)[:, :2]  # the estimate's accelerations (translation targets)
    last: InterpolationError | None = None
    for cand in cands:
        try:
            return _assemble(t, aug, cand, how, sigma, "periodic", "midpoints", closed_acc=acc)
        except InterpolationError as exc:
            last = exc
    assert last is not None
    raise last


@dataclass(frozen=True)
class QuarticResult:
    """Result of :func:`interpolate_quartic`.

    ``motion``: degree 4, every inner knot of multiplicity 4 (C0 representation of the Bezier
    segments; the normalized motion is C2), control (n, 3, 3) weight first, all weights > 0.
    ``inserted`` (k, 4): rows [t, x, y, phi] of positions the scheme inserted.
    ``times``: parameter values of all interpolated positions (given and inserted).
    ``closed``: the motion is closed (C2 across the seam t_end ~ t_start).
    """

    motion: "PlanarMotion"
    inserted: NDArray
    times: NDArray
    closed: bool = False


def interpolate_quartic(
    poses: ArrayLike,
    times: ArrayLike | None = None,
    *,
    frame_independent: bool = False,
    closed: bool = False,
    lambda_rule: str = DEFAULT_LAMBDA_RULE,
) -> QuarticResult:
    """Interpolate planar positions by Wagner's C2 piecewise rational quartic motion.

    Parameters
    ----------
    poses : (n+1, 3) array
        Positions [x, y, phi], phi in radians taken as given (never reduced mod 2 pi).  For
        ``closed``, the last row is the first position again with ``phi_n = phi_0 + 2 pi k``
        (k the number of turns, 0 for a motion that swings back).
    times : (n+1,) array, optional
        Strictly increasing parameter values; default ``i / n``.  For ``closed`` the period is
        ``t_n - t_0``.
    frame_independent : bool
        Use the velocity fields of the rational quartics through five neighbouring positions
        (Remark 5) and the Bessel-like end condition for the free point, falling back to the
        spline estimate in the canonical moving frame where that fails (see
        :func:`quartic_construction`): the result is independent of both frames (B D_i A gives
        B M(t) A).  Needs >= 5 positions; not with ``closed``.
    closed : bool
        Interpolate a closed sequence by a motion that is C2 across the seam t_n ~ t_0 (below).
    lambda_rule : {"projection", "chart"}
        The reading of eqs. 30-31 (:func:`nearest_lambdas`), default "projection" (below).

    Returns
    -------
    QuarticResult

    Raises
    ------
    InvalidInputError
        Bad positions or times, a last row that does not close a ``closed`` sequence, an
        unknown ``lambda_rule``, or ``frame_independent`` with ``closed``.
    SchemeNotApplicableError
        A translational segment (|Delta phi| < 1e-9, Remark 8); ``segment`` names it.
    InterpolationError
        A looping segment that cannot be repaired (Figure 7), or insertion not terminating.

    Notes
    -----
    **Closed sequences.**  Positions ``D_0 .. D_n`` with ``D_n = D_0`` at times
    ``t_0 < ... < t_n``; the motion M on [t_0, t_n] is wanted with ``M^(k)(t_n) = M^(k)(t_0)``,
    k = 0, 1, 2 (normalized matrices M / M_00).  Segment n-1 from D_{n-1} to D_n is the seam
    segment, position n = position 0 the seam.  Each step of the open scheme, and what changes:

    1. Eq. 23: the not-a-knot cubic spline through ``(x_i, y_i, phi_i)`` becomes the periodic
       one (:func:`periodic_cubic`; the first and second derivatives agree at t_0 and t_n, phi
       gains ``2 pi k``), so the estimated velocity fields at the seam are one.
    2. Eqs. 18, 24: unchanged, segment by segment (the seam segment included); an angular
       velocity set to 0 next to the seam is 0 on both of its sides.
    3. Eqs. 27-31.  With the end points ``lambda_i^+ v_i`` and ``lambda_{i+1}^- v_{i+1}`` of
       parabola i (``v_i = (cos(phi_i / 2), sin(phi_i / 2))``), only the ratios
       ``rho_i = lambda_{i+1}^- / lambda_i^+`` shape the motion.  Wagner assumes
       ``lambda_i^+ = lambda_i^-`` "if the resulting motion is not closed": an open motion
       has n ratios for n-1 C2 equations (27-29), one ratio remains free and eq. 31 picks it
       (the solution space S of ``A lambda = 0``, A tridiagonal (n-1, n+1), is at least a
       plane).  A closed motion has n C2 equations for the same n ratios.  Keeping
       ``lambda^+ = lambda^-`` at the seam too (``lambda_n = lambda_0``) would make A a periodic
       tridiagonal (n, n) matrix, in general regular: only ``lambda = 0``.  So the seam keeps
       two factors, ``lambda_0 = lambda_0^+`` and ``lambda_n = lambda_n^-`` (any ratios can be
       written with the jump at the seam alone), the inner rows stay eqs. 27-29, and C2 at
       the seam, ``(phi/2)''`` at the end of segment n-1 equal to that at the start of
       segment 0, reads

           lambda_0 (e_{n-1} lambda_n + f_{n-1} lambda_{n-1}) / h_{n-1}^2
               = lambda_n (a_0 lambda_0 + b_0 lambda_1) / h_0^2

       (coefficients as in :func:`lambda_system`): homogeneous quadratic, not linear
       (:func:`closed_lambda_system`).  On the plane S it is a binary quadratic form, so there
       are two solution rays, one or none (equivalently: the eigenvectors of the product of
       the 2 x 2 transfer matrices ``(lambda_i, lambda_{i+1}) -> (lambda_{i+1}, lambda_{i+2})``
       around the loop, ``lambda_n / lambda_0`` the eigenvalue).  Nothing continuous is left
       to minimise: eq. 31, in either reading, only chooses the ray nearer to (1, ..., 1)
       (:func:`closed_lambdas`).  Where no same-sign ray with max / min <= 100 exists the
       velocities become unknowns as in the open case (:func:`adjust_velocities_closed`,
       periodic factors), else a midpoint is inserted.
    4. Eq. 32: unchanged; the weights are positive on the same conditions.  The homogeneous
       weight jumps at the seam, ``w(t_n) / w(t_0) = (lambda_n / lambda_0)^2``, which changes
       no position (the B-spline on [t_0, t_n] is not made periodic; its normalized motion is).
    5. Eqs. 33-35: C2 of the translation at the seam too leaves no free point, and the
       fixed-velocity solution is ill-conditioned; the translational velocities become
       unknowns, chosen with the middle points by the estimate's accelerations
       (:func:`closed_translation_points`).

    The result is C2 at every knot and at the seam, of degree 4, with positive weights, and
    interpolates every row.  Measured on 600 random closed sequences (circles with noise,
    k = +-1, +-2 turns, swinging back with k = 0; 3-9 positions): 5 refused with an
    :class:`~ratmotion.errors.InterpolationError`; of the others 23 % took the rays of step 3,
    77 % the velocity repair; C2 jumps at most 3e-8 (relative; above 3e-9 only beside the very
    short segments, down to 2.5e-5 of the period, that inflection insertion can create) and
    the turning of every segment equal to ``phi_{i+1} - phi_i`` to 2e-15.

    **Which reading of eq. 31 (lambda_rule).**  "projection" minimises
    ``sum_{i=0..n} (lambda_i - 1)^2`` in R^(n+1) (the orthogonal projection of the unit point
    onto S); "chart" is Remark 6's construction, in the chart ``lambda_i / lambda_0`` the foot
    of the perpendicular from the unit point to S (``lambda_0 = 1``,
    ``sum_{i>=1} (lambda_i - 1)^2`` minimal).  They differ in general (the chart one favours
    the first position).  The brief for this choice was the paper's Figures 7-9; their data
    are not in the paper's text (only captions: Figure 8 shows 15 positions of a figure at
    uniform times, Figure 9 the same with the origin at the centre of gravity), so they cannot
    be reproduced.  Instead both readings were compared on 900 smooth ground-truth motions
    of a triangle like Figure 8's (5-8 positions, frames arbitrary or centred as in Figures
    8 and 9, uniform and uneven times), by the largest distance between the interpolant's and
    the true vertex positions: "projection" came closer in 551, "chart" in 320 (29 ties),
    mean 0.058 against 0.066 on one set of 300, largest 0.26 against 0.95.  Hence the default
    "projection"; it is also the reading the scheme used before the option existed.
    """
    from ratmotion.motions.planar import PlanarMotion

    con = quartic_construction(
        poses, times, frame_independent=frame_independent, closed=closed, lambda_rule=lambda_rule
    )
    motion = PlanarMotion.from_bezier_segments(con.breaks, con.segments)
    return QuarticResult(motion, con.inserted, readonly_array(con.positions.times), con.closed)
