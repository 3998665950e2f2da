"""Interpolation of planar poses by rational motions, schemes chosen by name.

Schemes
-------
``"classical"``
    C2 cubic B-spline interpolation of the kinematic images (eq. 7) in R^4, mapped by eq. 8:
    a C2 motion of degree 6 (Wagner, section "classical mapping").
``"quartic"``
    Wagner's C2 piecewise rational quartic scheme (eqs. 14-35), see
    :mod:`ratmotion.motions.quartic`.
``"auto"`` (default)
    ``"quartic"`` for the whole motion where the data allow it, otherwise ``"classical"`` for the
    whole motion (never mixed, which would break C2); the result says which and why.

Closed (periodic) sequences (``closed=True``: the last pose is the first one again, its angle
plus ``2 pi k``) have the quartic scheme only (:func:`ratmotion.motions.quartic.
interpolate_quartic`, C2 across the seam); the classical scheme here interpolates open
sequences (its not-a-knot image spline has no periodic form), so ``"classical"`` refuses
``closed`` and ``"auto"`` does not fall back for it.

Angles are taken as given, never reduced modulo 2 pi: between poses the motion turns by
``phi[i+1] - phi[i]``.  Steps with ``|phi[i+1] - phi[i]| >= pi`` are split by intermediate poses
taken from a C2 cubic through (x, y, phi) (the *estimating spline*), and reported.

Every scheme reports an :class:`~ratmotion.motions.rational.InterpolationResult`; spatial poses
are interpolated by :func:`ratmotion.motions.spatial.interpolate_spatial`, which returns
the same type.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ratmotion.errors import InterpolationError, InvalidInputError, SchemeNotApplicableError
from .bspline import elevate_degree
from .planar import PlanarMotion, pose_to_image
from .rational import InterpolationResult, checked_times

__all__ = [
    "SCHEMES",
    "InterpolationResult",
    "validate_poses",
    "default_times",
    "estimating_spline",
    "split_large_steps",
    "interpolate_classical",
    "interpolate_poses",
]

#: Scheme names accepted by :func:`interpolate_poses`.
SCHEMES: tuple[str, ...] = ("auto", "quartic", "classical")

_TURN_TOL = 1e-6


def default_times(n_poses: int) -> NDArray:
    """Default parameter values t_i = i / n on [0, 1]."""
    return np.linspace(0.0, 1.0, n_poses)


def validate_poses(poses: ArrayLike, times: ArrayLike | None, dim: int = 3) -> tuple[NDArray, NDArray]:
    """Check poses ``(n+1, dim)`` and times ``(n+1,)``; return them as float arrays.

    Raises
    ------
    InvalidInputError
        Fewer than 2 poses, a wrong shape, a NaN or infinite value, times not strictly
        increasing or of the wrong length.
    """
    try:
        p = np.array(poses, dtype=float)
    except (TypeError, ValueError) as exc:
        raise InvalidInputError(f"poses: not an array of numbers ({exc})") from None
    if p.ndim != 2 or p.shape[1] != dim:
        raise InvalidInputError(f"poses: expected shape (n, {dim}), got {p.shape}")
    if p.shape[0] < 2:
        raise InvalidInputError(f"poses: at least 2 poses are needed, got {p.shape[0]}")
    bad = np.argwhere(~np.isfinite(p))
    if bad.size:
        i, j = map(int, bad[0])
        raise InvalidInputError(f"poses[{i}][{j}]: value is not finite ({p[i, j]})")
    t = default_times(p.shape[0]) if times is None else checked_times(times, p.shape[0])
    return p, t


def estimating_spline(times: NDArray, values: NDArray):
    """C2 cubic spline through the rows of ``values`` at ``times`` (not-a-knot from 4 points,
    natural end conditions below that); a ``scipy.interpolate.BSpline``."""
    from scipy.interpolate import make_interp_spline  # scipy.interpolate, when a spline is made

    if len(times) >= 4:
        return make_interp_spline(times, values, k=3)
    if len(times) == 2:
        return make_interp_spline(times, values, k=1)
    return make_interp_spline(times, values, k=3, bc_type="natural")


def _insert_rows(
    times: NDArray, poses: NDArray, new_t: NDArray, new_p: NDArray
) -> tuple[NDArray, NDArray]:
    t = np.concatenate([times, new_t])
    p = np.concatenate([poses, new_p])
    order = np.argsort(t, kind="stable")
    return t[order], p[order]


def split_large_steps(
    times: NDArray, poses: NDArray, limit: float = np.pi, max_rounds: int = 20
) -> tuple[NDArray, NDArray, NDArray]:
    """Split every step with ``|phi[i+1] - phi[i]| >= limit`` by poses of the estimating spline.

    Returns ``(times, poses, inserted)`` with ``inserted`` rows ``[t, x, y, phi]``.
    """
    inserted = []
    est = None  # the estimating spline through the given poses, made when a step is split
    for _ in range(max_rounds):
        dphi = np.abs(np.diff(poses[:, 2]))
        big = np.flatnonzero(dphi >= limit)
        if not big.size:
            break
        if est is None:
            est = estimating_spline(times, poses)
        new_t = []
        for i in big:
            k = int(np.floor(dphi[i] / limit)) + 1
            new_t.extend(times[i] + (times[i + 1] - times[i]) * np.arange(1, k) / k)
        new_t = np.asarray(new_t)
        new_p = est(new_t)
        inserted.append(np.column_stack([new_t, new_p]))
        times, poses = _insert_rows(times, poses, new_t, new_p)
    else:
        raise InterpolationError(
            "poses: could not split the steps of |phi[i+1] - phi[i]| >= pi into smaller ones"
        )
    ins = np.concatenate(inserted) if inserted else np.empty((0, 4))
    return times, poses, ins[np.argsort(ins[:, 0])] if ins.size else ins


def _classical_motion(times: NDArray, poses: NDArray) -> PlanarMotion:
    d = pose_to_image(poses)
    spl = estimating_spline(times, d)
    if spl.k == 1:  # two poses: the image line, degree elevated to a cubic
        u, c = elevate_degree(spl.t, spl.c, 1, times=2)
        return PlanarMotion.from_image_curve(3, u, c)
    return PlanarMotion.from_image_curve(3, spl.t, spl.c)


def interpolate_classical(
    poses: ArrayLike, times: ArrayLike | None = None, max_repairs: int = 10
) -> tuple[PlanarMotion, NDArray, NDArray]:
    """C2 interpolation by a cubic image spline: a degree-6 motion (eqs. 7-8).

    Returns ``(motion, inserted, times)``.  Steps of at least pi are split first; a step where
    the image spline winds around the absolute line (it would turn by an extra 4 pi, seen with
    uneven times) is repaired by inserting a pose of the estimating spline in its middle.

    Raises
    ------
    InterpolationError
        If a step still turns wrongly after ``max_repairs`` insertions.
    """
    p, t = validate_poses(poses, times)
    est = estimating_spline(t, p)
    t, p, ins = split_large_steps(t, p)
    extra = [ins]
    for _ in range(max_repairs + 1):
        motion = _classical_motion(t, p)
        turn = np.diff(motion.angles(t))
        wrong = np.flatnonzero(np.abs(turn - np.diff(p[:, 2])) > _TURN_TOL * (1 + np.abs(turn)))
        if not wrong.size:
            allins = np.concatenate(extra)
            return motion, allins[np.argsort(allins[:, 0], kind="stable")], t
        new_t = 0.5 * (t[wrong] + t[wrong + 1])
        new_p = est(new_t)
        extra.append(np.column_stack([new_t, new_p]))
        t, p = _insert_rows(t, p, new_t, new_p)
    raise InterpolationError(
        f"poses: step {int(wrong[0])} (t = {t[wrong[0]]} to {t[wrong[0] + 1]}) keeps winding "
        f"around the absolute line after {max_repairs} repairs"
    )


def interpolate_poses(
    poses: ArrayLike,
    times: ArrayLike | None = None,
    scheme: str = "auto",
    *,
    frame_independent: bool = False,
    closed: bool = False,
    lambda_rule: str | None = None,
) -> InterpolationResult:
    """Interpolate planar poses (x, y, phi) at ``times`` (default t_i = i/n) by a C2 motion.

    Parameters
    ----------
    poses : (n+1, 3) array_like
        Poses, angles in radians taken as given.
    times : (n+1,) array_like, optional
        Strictly increasing parameter values.
    scheme : {"auto", "quartic", "classical"}
    frame_independent : bool
        Quartic scheme only: velocity estimates from the quartics through five neighbouring
        positions (Wagner, Remark 5).
    closed : bool
        A closed sequence: the last pose repeats the first (x, y equal, phi + 2 pi k); the
        motion is C2 across the seam (quartic scheme only, see above).
    lambda_rule : {"projection", "chart"}, optional
        Quartic scheme only: the reading of eq. 31 (default
        :data:`ratmotion.motions.quartic.DEFAULT_LAMBDA_RULE`, see
        :func:`ratmotion.motions.quartic.nearest_lambdas`).

    Raises
    ------
    InvalidInputError
        For malformed poses or times, an unknown scheme or lambda rule, or ``closed`` /
        ``lambda_rule`` with the classical scheme.
    InterpolationError
        If the requested scheme cannot interpolate the data (the message names the segment).
    """
    if scheme not in SCHEMES:
        raise InvalidInputError(
            f"scheme: unknown scheme {scheme!r} (valid: {', '.join(SCHEMES)})"
        )
    if scheme == "classical" and closed:
        raise InvalidInputError(
            "closed: the classical scheme interpolates open sequences only; use scheme "
            "'quartic' or 'auto' for a closed motion"
        )
    if scheme == "classical" and lambda_rule is not None:
        raise InvalidInputError("lambda_rule: only for the quartic scheme (scheme is 'classical')")
    p, t = validate_poses(poses, times)
    reason = None
    if scheme in ("quartic", "auto"):
        from .quartic import DEFAULT_LAMBDA_RULE, interpolate_quartic  # imported when used

        rule = DEFAULT_LAMBDA_RULE if lambda_rule is None else lambda_rule
        try:
            res = interpolate_quartic(p, t, frame_independent=frame_independent, closed=closed, lambda_rule=rule)
            return InterpolationResult(res.motion, "quartic", scheme, res.inserted, None, res.times)
        except InterpolationError as exc:
            if scheme == "quartic":
                raise
            if closed:
                note = f"{exc} (closed: the classical scheme has no closed form, so 'auto' cannot fall back)"
                if isinstance(exc, SchemeNotApplicableError):
                    raise SchemeNotApplicableError(note, segment=exc.segment) from exc
                raise InterpolationError(note) from exc
            reason = str(exc)
    motion, ins, tt = interpolate_classical(p, t)
    return InterpolationResult(motion, "classical", scheme, ins, reason, tt)

