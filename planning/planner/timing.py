"""Certified derivative bounds, uniform time scaling to limits, and quality figures of motions.

A rational motion (planar ``PlanarMotion`` or spatial ``SpatialMotion``) is ``N(t) = M(t) /
w(t)`` with the polynomial matrix ``M`` of Wagner's eq. 9 (weight ``w = M[0, 0]`` first).  On a
Bezier segment of length ``h`` (local parameter ``u``, ``d/dt = (1/h) d/du``), Leibniz's rule
for ``M = N w`` gives

    N'  = (M' w - M w') / w^2                                                   (T1)
    N'' = (M'' w^2 - 2 M' w' w - M w'' w + 2 M w'^2) / w^3                       (T2)

with polynomial numerators ``P1`` (degree ``2n - 1``) and ``P2`` (degree ``3n - 2``) whose
Bernstein coefficients follow from products of Bernstein polynomials (``c_k = sum_{i+j=k}
C(m, i) C(l, j) / C(m+l, k) a_i b_j``) and the derivative rule.  A Bernstein polynomial is a
convex combination of its coefficients, so ``|P(u)| <= max_k |P_k|`` for any norm, and ``w(u)
>= min_k w_k > 0`` once the weights are positive (``with_positive_weights``).  Hence, on a piece:

* reference-point speed ``|x'| <= max_k |P1_k[1:, 0]| / (h (min w)^2)``, acceleration
  ``|x''| <= max_k |P2_k[1:, 0]| / (h^2 (min w)^3)``;
* angular speed ``|omega| = |R'|_F / sqrt(2)`` (``R'R^T`` is skew) and angular acceleration
  ``|omega'| <= |R''|_F / sqrt(2)`` (``omega'`` is the axial vector of the skew part of
  ``R''R^T``; planar: ``|R''|_F^2 = 2 (phi''^2 + phi'^4)``), bounded like the above from the
  rotation block ``[1:, 1:]`` of ``P1`` and ``P2``.

Pieces whose bound exceeds the largest sampled value by more than ``rtol`` are split by de
Casteljau at their middle and bounded again (the bounds converge to the true maximum), so the
bounds are certified upper bounds that are tight to ``rtol`` (or to what ``max_depth`` levels
reach).  These are bounds on the motion as given; floating-point rounding of the coefficient
sums is covered by a relative margin of ``1e-9``.

Uniform time scaling ``t' = a + (t - a) s`` multiplies speeds by ``1/s`` and accelerations by
``1/s^2``; the shortest scaling that respects limits ``v, a, w, alpha`` (any subset) is

    s = max(V / v, sqrt(A / a), W / w, sqrt(Al / alpha))                          (T3)

for the certified bounds ``V, A, W, Al`` of the unscaled motion.  The motion's control
positions are kept and its knots scaled (the same curve of poses), so the motion JSON form is
unchanged and its times are seconds.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from math import comb
from typing import TYPE_CHECKING, TypeVar

import numpy as np
from numpy.typing import NDArray

from ratmotion.motions import bspline as bs
from ratmotion.errors import InvalidInputError

if TYPE_CHECKING:
    from ratmotion.motions.rational import RationalMotion

#: A motion type kept by :func:`scale_motion` (planar, spherical or spatial).
_M = TypeVar("_M", bound="RationalMotion")

__all__ = [
    "LIMIT_KEYS",
    "DerivativeBounds",
    "derivative_bounds",
    "scale_motion",
    "time_scale",
    "TimeScaling",
    "derivatives",
    "quality",
]

#: ``[plan]`` keys of the limits, in the order of :class:`DerivativeBounds`' fields.
LIMIT_KEYS = ("max_speed", "max_acceleration", "max_angular_speed", "max_angular_acceleration")
_ROUND = 1e-9


@dataclass(frozen=True)
class DerivativeBounds:
    """Certified upper bounds over the whole motion (reference point: the body-frame origin)."""

    speed: float
    acceleration: float
    angular_speed: float
    angular_acceleration: float

    def as_dict(self) -> dict:
        return {"speed": self.speed, "acceleration": self.acceleration,
                "angular_speed": self.angular_speed,
                "angular_acceleration": self.angular_acceleration}


def _bern_mul(a: NDArray, b: NDArray) -> NDArray:
    """Product of Bernstein polynomials ``a (s, m+1, ...)`` and ``b (s, l+1, ...)`` (b's
    trailing axes broadcast against a's) -> ``(s, m+l+1, ...)``."""
    m, l_ = a.shape[1] - 1, b.shape[1] - 1
    shape = np.broadcast_shapes(a.shape[2:], b.shape[2:])
    out = np.zeros((a.shape[0], m + l_ + 1) + shape)
    for i in range(m + 1):
        for j in range(l_ + 1):
            out[:, i + j] += (comb(m, i) * comb(l_, j) / comb(m + l_, i + j)) * a[:, i] * b[:, j]
    return out


def _bern_diff(a: NDArray) -> NDArray:
    """Derivative with respect to the local parameter: ``n (a_{i+1} - a_i)``, degree n - 1."""
    n = a.shape[1] - 1
    if n == 0:
        return np.zeros_like(a)
    return n * np.diff(a, axis=1)


def _elevate(a: NDArray, degree: int) -> NDArray:
    """Degree elevation of Bernstein coefficients to ``degree``."""
    n = a.shape[1] - 1
    if degree == n:
        return a
    ones = np.ones((a.shape[0], degree - n + 1))
    return _bern_mul(a, ones.reshape(ones.shape + (1,) * (a.ndim - 2)))


def _numerators(C: NDArray) -> tuple[NDArray, NDArray, NDArray]:
    """``(P1, P2, w)`` of eqs. T1-T2 per Bezier piece ``C (s, n+1, D, D)`` (unit parameter)."""
    w = C[:, :, 0, 0]
    W = w[..., None, None]
    d1, d2 = _bern_diff(C), _bern_diff(_bern_diff(C))
    w1, w2 = _bern_diff(W), _bern_diff(_bern_diff(W))
    P1a, P1b = _bern_mul(d1, W), _bern_mul(C, w1)
    deg1 = max(P1a.shape[1], P1b.shape[1]) - 1
    P1 = _elevate(P1a, deg1) - _elevate(P1b, deg1)
    terms = [(1.0, _bern_mul(_bern_mul(d2, W), W)), (-2.0, _bern_mul(_bern_mul(d1, w1), W)),
             (-1.0, _bern_mul(_bern_mul(C, w2), W)), (2.0, _bern_mul(_bern_mul(C, w1), w1))]
    deg2 = max(t.shape[1] for _, t in terms) - 1
    P2 = sum(c * _elevate(t, deg2) for c, t in terms)
    return P1, P2, w


def _piece_bounds(C: NDArray, h: NDArray) -> NDArray:
    """(s, 4) bounds ``[|x'|, |x''|, |omega|, |omega'|]`` per piece (eqs. T1-T2)."""
    P1, P2, w = _numerators(C)
    wmin = w.min(axis=1)
    if np.any(wmin <= 0):
        raise InvalidInputError("motion: a piece has a non-positive control weight")
    tr1 = np.linalg.norm(P1[:, :, 1:, 0], axis=-1).max(axis=1)
    tr2 = np.linalg.norm(P2[:, :, 1:, 0], axis=-1).max(axis=1)
    ro1 = np.linalg.norm(P1[:, :, 1:, 1:], axis=(-2, -1)).max(axis=1) / math.sqrt(2)
    ro2 = np.linalg.norm(P2[:, :, 1:, 1:], axis=(-2, -1)).max(axis=1) / math.sqrt(2)
    out = np.column_stack([tr1 / (h * wmin**2), tr2 / (h**2 * wmin**3),
                           ro1 / (h * wmin**2), ro2 / (h**2 * wmin**3)])
    return out * (1 + _ROUND)


def _sampled(motion: RationalMotion, t: NDArray) -> NDArray:
    """(len(t), 4) sampled ``[|x'|, |x''|, |omega|, |omega'|]``."""
    D1 = motion.derivative_matrices(t, 1)
    D2 = motion.derivative_matrices(t, 2)
    R = motion.matrices(t)[:, 1:, 1:]
    om = D1[:, 1:, 1:] @ np.swapaxes(R, -1, -2)
    al = D2[:, 1:, 1:] @ np.swapaxes(R, -1, -2)
    skew = lambda a: 0.5 * (a - np.swapaxes(a, -1, -2))  # noqa: E731
    return np.column_stack([np.linalg.norm(D1[:, 1:, 0], axis=1),
                            np.linalg.norm(D2[:, 1:, 0], axis=1),
                            np.linalg.norm(skew(om), axis=(1, 2)) / math.sqrt(2),
                            np.linalg.norm(skew(al), axis=(1, 2)) / math.sqrt(2)])


def derivative_bounds(motion: RationalMotion, *, rtol: float = 0.05, max_depth: int = 10,
                      samples: int = 16) -> DerivativeBounds:
    """Certified upper bounds of the reference point's speed and acceleration and of the
    angular speed and acceleration over the motion's parameter range (module docstring,
    eqs. T1-T2), refined by bisection until within ``rtol`` of the sampled maxima (``samples``
    per Bezier piece) or ``max_depth`` levels.

    Raises
    ------
    InvalidInputError
        A weight function that reaches zero.
    """
    m = motion.with_positive_weights()
    breaks, C = m.bezier_segments()
    a = np.asarray(breaks[:-1], float)
    h = np.diff(np.asarray(breaks, float))
    u = (np.arange(samples) + 0.5) / samples
    t = np.concatenate([(a[:, None] + h[:, None] * u[None]).ravel(), [breaks[0], breaks[-1]]])
    low = _sampled(m, np.clip(t, breaks[0], breaks[-1])).max(axis=0)
    best = np.zeros(4)
    pieces, hh = C, h
    for depth in range(max_depth + 1):
        b = _piece_bounds(pieces, hh)
        low = np.maximum(low, 0.0)
        tight = np.all(b <= low * (1 + rtol) + 1e-300, axis=1)
        best = np.maximum(best, b[tight].max(axis=0) if tight.any() else 0.0)
        if tight.all() or depth == max_depth:
            best = np.maximum(best, b[~tight].max(axis=0) if (~tight).any() else 0.0)
            break
        L, R = bs.de_casteljau_split(pieces[~tight], 0.5, axis=1)
        pieces = np.concatenate([L, R])
        hh = np.concatenate([hh[~tight], hh[~tight]]) * 0.5
    return DerivativeBounds(*(float(v) for v in best))


def scale_motion(motion: _M, duration: float, start: float = 0.0) -> _M:
    """The same curve of poses on ``[start, start + duration]``: knots mapped affinely,
    control positions kept (a spatial motion's quaternion generator mapped alike)."""
    a, b = motion.t_range
    s = float(duration) / (b - a)

    def remap(knots: NDArray) -> NDArray:
        return start + (np.asarray(knots, float) - a) * s

    if hasattr(motion, "generator"):
        g = motion.generator
        if g is not None:
            from ratmotion.motions.spatial import QuaternionCurve

            g = QuaternionCurve(g.degree, remap(g.knots), np.asarray(g.quaternions),
                                None if g.translation is None else np.asarray(g.translation))
        return type(motion)(motion.degree, remap(motion.knots), np.asarray(motion.control), g)
    return type(motion)(motion.degree, remap(motion.knots), np.asarray(motion.control))


@dataclass(frozen=True)
class TimeScaling:
    """A time-scaled motion: ``motion`` on ``[0, duration]``, the ``limits`` used (None where
    unset), the certified ``peaks`` of the scaled motion (each at most its limit; None without
    limits, when the motion is returned unscaled) and the ``binding`` limit's key (None without
    limits)."""

    motion: RationalMotion
    duration: float
    limits: dict
    peaks: DerivativeBounds | None
    binding: str | None


def time_scale(motion: RationalMotion, limits: dict) -> TimeScaling:
    """The shortest uniform time scaling of ``motion`` respecting ``limits`` (keys
    ``LIMIT_KEYS``, values > 0 or None), eq. T3 with certified bounds.  Without any limit the
    motion is returned as it is."""
    lims = [limits.get(k) for k in LIMIT_KEYS]
    for k, v in zip(LIMIT_KEYS, lims):
        if v is not None and not (math.isfinite(v) and v > 0):
            raise InvalidInputError(f"{k}: must be finite and > 0, got {v!r}")
    a, b = motion.t_range
    tau = b - a
    if all(v is None for v in lims):
        return TimeScaling(motion, float(tau), dict(zip(LIMIT_KEYS, lims)), None, None)
    B = derivative_bounds(motion)
    vals = [B.speed, B.acceleration, B.angular_speed, B.angular_acceleration]
    need = []
    for i, (val, lim) in enumerate(zip(vals, lims)):
        if lim is None:
            need.append(0.0)
        else:
            need.append(val / lim if i % 2 == 0 else math.sqrt(val / lim))
    s = max(need)
    binding = LIMIT_KEYS[int(np.argmax(need))]
    if s <= 0:  # a motion that neither moves nor turns: keep its range
        s, binding = 1.0, None
    m2 = scale_motion(motion, tau * s, 0.0)
    peaks = DerivativeBounds(vals[0] / s, vals[1] / s**2, vals[2] / s, vals[3] / s**2)
    return TimeScaling(m2, float(tau * s), dict(zip(LIMIT_KEYS, lims)), peaks, binding)


def derivatives(motion: RationalMotion, t: NDArray) -> tuple[NDArray, NDArray]:
    """First and second derivatives ``(N', N'')`` of the normalized motion ``N = M / w`` at
    ``t``, from one evaluation each of ``M``, ``M'`` and ``M''`` (Leibniz's rule for
    ``M = N w``, eqs. T1-T2 in matrix form; the values of ``derivative_matrices``)."""
    m0, m1, m2 = (motion(t, nu=j) for j in range(3))
    w0, w1, w2 = m0[..., :1, :1], m1[..., :1, :1], m2[..., :1, :1]
    n0 = m0 / w0
    n1 = (m1 - n0 * w1) / w0
    return n1, (m2 - n0 * w2 - 2 * n1 * w1) / w0


def quality(motion: RationalMotion, *, samples: int = 4001) -> dict:
    """Sampled quality figures of a motion's reference point (the body-frame origin) at
    ``samples`` evenly spaced parameters: ``path_length`` L (trapezoid rule on the speed),
    ``peak_acceleration`` ``max|p''| T^2 / L`` (dimensionless, invariant under uniform time
    scaling; T the time range) and ``speed_ratio`` ``max|p'| / min|p'|`` (None where the
    point stops, or for a motion that does not translate)."""
    a, b = motion.t_range
    t = np.linspace(a, b, samples)
    d1, d2 = derivatives(motion, t)
    v = np.linalg.norm(d1[..., 1:, 0], axis=-1)
    acc = np.linalg.norm(d2[..., 1:, 0], axis=-1)
    L = float(np.sum(0.5 * (v[1:] + v[:-1]) * np.diff(t)))
    T = b - a
    return {"path_length": L,
            "peak_acceleration": float(acc.max() * T**2 / L) if L > 0 else None,
            "speed_ratio": float(v.max() / v.min()) if v.min() > 0 else None}
