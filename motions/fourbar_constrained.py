"""Problem 3 of §5 (ASME 1998): a NURBS motion through given displacements that keeps a
spherical four-bar's constraints, and the constraint residuals.

:func:`constrained_motion` gives a cubic quaternion B-spline (eq. 13) more control points than
interpolation needs and chooses the extra ones by least squares on the residuals of the two
dyad quadrics (eqs. 16-17, :func:`constraint_residual`), keeping the weight ``|Q|^2`` away from
0 (:data:`WEIGHT_FLOOR`; :class:`ConstrainedMotion`).  The paper's first way of estimating the
error (points on the B-spline quaternion curve, their distance to the image curve):
:func:`motion_constraint_residual` (sampled) and :func:`normal_constraint_residual` (Ravani and
Roth's normal distances, first order).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ratmotion.errors import InvalidInputError
from .fourbar import SphericalFourBar, _normalize_quats, _ro
from .fourbar_fit import dyad_normal_residual
from .quaternion import align_signs
from .spatial import SphericalMotion, interpolate_spherical

__all__ = [
    "RESIDUAL_SAMPLES",
    "WEIGHT_FLOOR",
    "constraint_residual",
    "normal_constraint_residual",
    "motion_constraint_residual",
    "ConstrainedMotion",
    "constrained_motion",
]


def constraint_residual(linkage: SphericalFourBar, quats: ArrayLike) -> NDArray:
    """The two dyad quadrics of eq. 16, ``(R(q) p_k) . m_k - cos rho_k`` (k = driving, driven),
    on unit quaternions (..., 4): shape (..., 2).  Zero iff ``q`` is a coupler position
    (eq. 17: ``Q^T F_k Q / |Q|^2``)."""
    q = np.asarray(quats, dtype=float)
    return linkage.quadrics(q) / np.sum(q * q, axis=-1)[..., None]


def normal_constraint_residual(linkage: SphericalFourBar, quats: ArrayLike) -> NDArray:
    """The normal residuals of the two dyads (Ravani and Roth's normal distance): the residuals
    of :func:`constraint_residual` divided by the norms of their gradients on the unit sphere of
    quaternions, ``(cos alpha_k - cos rho_k) / (2 sin alpha_k)`` with
    ``alpha_k = angle(R(q) p_k, m_k)``, the first-order image-space distances of ``q`` to the
    two constraint surfaces (:func:`ratmotion.motions.fourbar_fit.dyad_normal_residual`).
    Quaternions (..., 4) -> (..., 2)."""
    q = np.asarray(quats, dtype=float)
    return np.stack([dyad_normal_residual(d.fixed_pivot, d.moving_pivot, d.link_angle, q)
                     for d in (linkage.driving, linkage.driven)], -1)


def motion_constraint_residual(linkage: SphericalFourBar, motion: SphericalMotion, per_span: int = 64) -> float:
    """Max over dense samples (``per_span`` per knot span, ends included) of the constraint
    residual (:func:`constraint_residual`) on the motion's unit quaternions."""
    u = np.unique(motion.knots)
    s = np.linspace(0.0, 1.0, int(per_span) + 1)[:-1]
    t = np.concatenate([(u[:-1, None] + np.diff(u)[:, None] * s).ravel(), u[-1:]])
    return float(np.max(np.abs(constraint_residual(linkage, motion.quaternions(t)))))


@dataclass(frozen=True, eq=False)
class ConstrainedMotion:
    """Result of :func:`constrained_motion`: ``motion`` (cubic quaternion B-spline, degree 6)
    through the displacements at ``times``, whose extra control points minimise the linkage's
    constraint residual; ``residual`` R and ``interpolant_residual`` R0 (the same for the plain
    C2 interpolant ``interpolant``, :func:`ratmotion.motions.spatial.interpolate_spherical`),
    the maximum found by :func:`_max_residual` (:data:`RESIDUAL_SAMPLES` samples per knot span,
    every local maximum of the samples refined by a bounded scalar search: a lower bound of
    the true maximum that equals it when the residual has at most one local maximum between
    neighbouring samples); ``lower_bound``: the residual at the displacements themselves (no
    motion through them does better).  ``min_weight``: the smallest ``|Q|^2`` (the motion's
    weight) at those samples, ``weight_ok`` whether it stayed above :data:`WEIGHT_FLOOR` / 4
    (else the fit could not keep the weight away from 0: the motion turns fast where it dips,
    and the residual there is only as good as the sampling)."""

    motion: SphericalMotion
    times: NDArray
    residual: float
    interpolant_residual: float
    interpolant: SphericalMotion
    lower_bound: float
    extra_knots: int
    min_weight: float = 1.0
    weight_ok: bool = True


#: Samples per knot span of :func:`_max_residual` (before the local refinement).
RESIDUAL_SAMPLES = 256
#: The fit of :func:`constrained_motion` keeps ``|Q|^2`` at or above this (the displacements
#: are unit quaternions, so the plain interpolant is near 1).
WEIGHT_FLOOR = 0.25


def _max_residual(linkage: SphericalFourBar, motion: SphericalMotion,
                  per_span: int = RESIDUAL_SAMPLES) -> tuple[float, float]:
    """``(max residual, min |Q|^2)`` of a quaternion B-spline motion: the largest
    :func:`constraint_residual` over ``per_span`` uniform samples per knot span (ends
    included), every local maximum of the samples refined by a bounded Brent search between
    its neighbouring samples (a maximum between samples counts), and the smallest squared
    norm of the quaternion curve at the samples."""
    from scipy.optimize import minimize_scalar

    u = np.unique(motion.knots)
    s = np.linspace(0.0, 1.0, int(per_span) + 1)[:-1]
    t = np.concatenate([(u[:-1, None] + np.diff(u)[:, None] * s).ravel(), u[-1:]])
    gen = motion.generator(t)
    w = np.sum(gen * gen, axis=1)
    r = np.max(np.abs(constraint_residual(linkage, gen)), axis=1)
    best = float(r.max())
    inner = np.flatnonzero((r[1:-1] >= r[:-2]) & (r[1:-1] >= r[2:])) + 1
    # the largest local maxima (a smooth residual peaks near its samples' largest values)
    inner = inner[np.argsort(-r[inner])][:16]
    inner = inner[r[inner] >= 0.5 * best]
    for i in inner:
        f = lambda x: -float(np.max(np.abs(constraint_residual(linkage, motion.generator(np.array([x]))))))  # noqa: E731
        opt = minimize_scalar(f, bounds=(float(t[i - 1]), float(t[i + 1])), method="bounded",
                              options={"xatol": 1e-13 * (float(u[-1]) - float(u[0]))})
        best = max(best, -float(opt.fun))
    return best, float(w.min())


def constrained_motion(
    linkage: SphericalFourBar,
    quats: ArrayLike,
    times: ArrayLike | None = None,
    *,
    extra_knots: int = 3,
    per_span: int = 12,
    regularization: float = 1e-3,
) -> ConstrainedMotion:
    """Problem 3 of §5: a NURBS motion through displacements (N, 4) at ``times`` keeping the
    kinematic constraints of ``linkage`` (eqs. 16-17).

    As the paper proposes, the motion first gets more control points than interpolation needs:
    a cubic quaternion B-spline (eq. 13) with clamped ends and ``extra_knots`` inner knots
    spaced evenly inside each interval ``[t_i, t_i+1]`` (``N + (N - 1) extra_knots + 1``
    control points).  The interpolation conditions ``Q(t_i) = q_i`` (sign-aligned unit
    quaternions) are linear, so the control points are ``C = C_0 + Z Y`` with ``Z`` a basis of
    their null space; the free ``Y`` (the extra control points) are chosen by Gauss-Newton
    least squares on the constraint residuals ``Q^T F_k Q / |Q|^2`` (eq. 17) at ``per_span``
    points of every span, with a small term ``regularization (|Q|^2 - 1)`` and a one-sided
    penalty that keeps the weight ``|Q|^2`` at or above :data:`WEIGHT_FLOOR` on a four times
    finer grid when the fit without it lets the weight dip below a quarter of the floor
    (made stronger, up to twice, while it still dips; ``weight_ok`` says whether that
    worked), starting from the least-squares copy of the
    plain C2 interpolant.  The motion reproduces every displacement exactly (up to
    rounding), whatever the fit does.  The residuals reported are the maxima found by
    :func:`_max_residual` (dense samples refined at their local maxima).
    """
    from scipy.interpolate import BSpline
    from scipy.optimize import least_squares

    q = align_signs(_normalize_quats(quats))
    n = len(q)
    if n < 2:
        raise InvalidInputError(f"quats: need at least 2 displacements, got {n}")
    k_extra = int(extra_knots)
    if k_extra < 1:
        raise InvalidInputError(f"extra_knots: {extra_knots!r} must be >= 1")
    plain = interpolate_spherical(q, times)
    t = np.linspace(0.0, 1.0, n) if times is None else np.asarray(times, dtype=float)
    frac = np.arange(k_extra + 1) / (k_extra + 1)
    breaks = np.concatenate([(t[:-1, None] + np.diff(t)[:, None] * frac).ravel(), t[-1:]])
    knots = np.concatenate([np.full(3, t[0]), breaks, np.full(3, t[-1])])
    m = len(knots) - 4
    b_data = BSpline.design_matrix(t, knots, 3).toarray()
    # the interpolation conditions B C = q: particular solution and null space
    c0 = np.linalg.lstsq(b_data, q, rcond=None)[0]
    _, sv, vt = np.linalg.svd(b_data)
    z = vt[int(np.sum(sv > 1e-12 * sv[0])):].T  # (m, m - n)
    s = np.linspace(0.0, 1.0, int(per_span) + 1)[:-1]
    ts = np.concatenate([(breaks[:-1, None] + np.diff(breaks)[:, None] * s).ravel(), breaks[-1:]])
    b_s = BSpline.design_matrix(ts, knots, 3).toarray()
    bz = b_s @ z
    q_s0 = b_s @ c0
    f = np.stack([linkage.driving.matrix(), linkage.driven.matrix()])  # (2, 4, 4), eq. 18
    mu = float(regularization)
    # the weight |Q|^2 is held above WEIGHT_FLOOR on a grid four times finer than the fit's
    # (a one-sided penalty, zero where the floor holds): where it dips towards 0 the motion
    # turns fast and the residual between the fit's points is not controlled
    sw = np.linspace(0.0, 1.0, 4 * int(per_span) + 1)[:-1]
    tw = np.concatenate([(breaks[:-1, None] + np.diff(breaks)[:, None] * sw).ravel(), breaks[-1:]])
    b_w = BSpline.design_matrix(tw, knots, 3).toarray()
    bzw, q_w0 = b_w @ z, b_w @ c0

    def fit(y0: NDArray, beta: float) -> NDArray:
        def residuals(y):
            yy = y.reshape(-1, 4)
            qq = q_s0 + bz @ yy
            nn = np.sum(qq * qq, axis=1)
            r = np.einsum("si,kij,sj->sk", qq, f, qq) / nn[:, None]
            if not beta:
                return np.concatenate([r.ravel(), mu * (nn - 1.0)])
            qw = q_w0 + bzw @ yy
            low = np.maximum(WEIGHT_FLOOR - np.sum(qw * qw, axis=1), 0.0)
            return np.concatenate([r.ravel(), mu * (nn - 1.0), beta * low])

        def jacobian(y):
            yy = y.reshape(-1, 4)
            qq = q_s0 + bz @ yy
            nn = np.sum(qq * qq, axis=1)
            fq = np.einsum("kij,sj->ski", f, qq)
            r = np.einsum("si,ski->sk", qq, fq) / nn[:, None]
            g = 2.0 * (fq - r[..., None] * qq[:, None, :]) / nn[:, None, None]  # d r / d Q
            jr = np.einsum("sj,ska->skja", bz, g).reshape(len(ts) * 2, -1)
            jn = np.einsum("sj,sa->sja", bz, 2.0 * mu * qq).reshape(len(ts), -1)
            if not beta:
                return np.concatenate([jr, jn])
            qw = q_w0 + bzw @ yy
            active = (np.sum(qw * qw, axis=1) < WEIGHT_FLOOR)[:, None]
            jw = np.einsum("sj,sa->sja", bzw, -2.0 * beta * qw * active).reshape(len(tw), -1)
            return np.concatenate([jr, jn, jw])

        return least_squares(residuals, y0, jac=jacobian, method="lm", xtol=1e-15, ftol=1e-15, gtol=1e-15,
                             max_nfev=200).x

    # start: the extra control points that copy the plain interpolant best
    y = np.linalg.lstsq(bz, plain.generator(ts) - q_s0, rcond=None)[0].ravel()
    for beta in (0.0, 1.0, 10.0, 100.0):  # the floor only while the weight dips, stronger each time
        y = fit(y, beta)
        motion = SphericalMotion.from_quaternion_curve(3, knots, c0 + z @ y.reshape(-1, 4))
        res, w_min = _max_residual(linkage, motion)
        if w_min >= WEIGHT_FLOOR / 4:
            break
    if w_min < WEIGHT_FLOOR / 4:
        import warnings

        warnings.warn(f"constrained_motion: the fitted weight |Q|^2 dips to {w_min:.3g} (below "
                      f"{WEIGHT_FLOOR / 4:g}); the motion turns fast there and its residual is "
                      "only as good as the sampling", stacklevel=2)
    res0, _ = _max_residual(linkage, plain)
    lower = float(np.max(np.abs(constraint_residual(linkage, q))))
    return ConstrainedMotion(motion, _ro(t), res, res0, plain, lower, k_extra, w_min, bool(w_min >= WEIGHT_FLOOR / 4))
