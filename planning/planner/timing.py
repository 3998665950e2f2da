"""Certified derivative bounds, uniform time scaling to limits, and quality figures of motions.

A rational motion (planar ``PlanarMotion`` or spatial ``SpatialMotion``) is ``N(t) = M(t) /
w(t)`` with the polynomial matrix ``M`` of Wagner's eq. 9 (weight ``w = M[0, 0]`` first).  On a
Bezier segment of length ``h`` (local parameter ``u``, ``d/dt = (1/h) d/du``), Leibniz's rule
for ``M = N w`` gives

    N'  = (M' w - M w') / w^2                                                   (T1)
    N'' = (M'' w^2 - 2 M' w' w - M w'' w + 2 M w'^2) / w^3                       (T2)

with polynomial numerators ``P1`` (degree ``2n - 1``) and ``P2`` (degree ``3n - 2``) whose
Bernstein coefficients follow from products of Bernstein polynomials (``c_k = sum_{i+j=k}
C(m, i) C(l, j) / C(m+l, k) a_i b_j``) and the derivative rule.  Each bounded quantity is a
ratio ``|Q(u)| / D(u)`` of a polynomial (vector or matrix) ``Q`` and a power ``D = w^j`` of the
weight.  With both written in Bernstein form of one degree (elevation) and positive
coefficients ``D_k`` (products of the positive weights of ``with_positive_weights``),

    Q / D = sum_k (b_k D_k / sum_i b_i D_i) (Q_k / D_k),  so  |Q / D| <= max_k |Q_k| / D_k    (T4)

for any norm (a convex combination of the points ``Q_k / D_k``).  With ``A = M[1:, 1:]`` the
rotation block (``R = A / w``) the quantities are:

* reference-point (body-frame origin) speed ``|x'| = |P1[1:, 0]| / (h w^2)`` and
  acceleration ``|x''| = |P2[1:, 0]| / (h^2 w^3)``;
* angular speed ``|omega| = |R'|_F / sqrt(2) = |P1[1:, 1:]|_F / (sqrt(2) h w^2)``
  (``R' R^T`` is skew with axial vector ``omega``; planar: ``|phi'|``);
* angular acceleration ``|omega'|``: ``Omega' = R'' R^T + R' R'^T`` with the second term
  symmetric, so ``Omega'`` is the skew part of ``R'' R^T = P2[1:, 1:] A^T / (h^2 w^4)`` and

      |omega'| = |skew(P2[1:, 1:] A^T)|_F / (sqrt(2) h^2 w^4)                           (T5)

  (planar: ``|phi''|``; the body-frame angular acceleration ``R^T omega'`` has the same norm).

Pieces whose bound exceeds the largest known value by more than ``rtol`` are split by de
Casteljau at their middle and bounded again; the largest known value is the maximum of dense
samples and of the exact end values ``|Q_0| / D_0`` and ``|Q_d| / D_d`` of every piece met.
The bounds converge to the true maxima, so they are certified upper bounds that are tight to
``rtol`` (or to what ``max_depth`` levels reach).  These are bounds on the motion as given;
floating-point rounding of the coefficient sums is covered by a relative margin of ``1e-9``.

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
from numpy.typing import ArrayLike, NDArray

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
    "Retiming",
    "path_jets",
    "optimal_retiming",
    "RETIME_INTERVALS",
    "RETIME_MARGIN",
]

#: ``[plan]`` keys of the limits, in the order of :class:`DerivativeBounds`' fields.
LIMIT_KEYS = ("max_speed", "max_acceleration", "max_angular_speed", "max_angular_acceleration")
_ROUND = 1e-9
#: Relative size below which a second-derivative bound counts as zero in :func:`time_scale`.
_NEGLIGIBLE = 1e-7
#: Most pieces the refinement of :func:`derivative_bounds` holds at once.
MAX_PIECES = 20000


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


def _ratio_bound(num: NDArray, den: NDArray) -> tuple[NDArray, NDArray, NDArray]:
    """``(bound, value at u=0, value at u=1)`` per piece of ``|num(u)| / den(u)`` (Frobenius
    norm over num's trailing axes) for Bernstein polynomials ``num (s, p+1, ...)`` and
    ``den (s, q+1)`` with positive coefficients: both are elevated to one degree ``d``, and
    ``num / den = sum_k (b_k den_k / sum_j b_j den_j) (num_k / den_k)`` is a convex combination,
    so ``|num / den| <= max_k |num_k| / den_k`` (eq. T4)."""
    d = max(num.shape[1], den.shape[1]) - 1
    num, den = _elevate(num, d), _elevate(den, d)
    mag = np.sqrt(np.sum(num.reshape(num.shape[:2] + (-1,)) ** 2, axis=-1)) / den
    return mag.max(axis=1), mag[:, 0], mag[:, -1]


def _piece_bounds(C: NDArray, h: NDArray) -> tuple[NDArray, NDArray]:
    """``(bounds, values)`` per piece: (s, 4) certified bounds of ``[|x'|, |x''|, |omega|,
    |omega'|]`` (eqs. T1, T2, T4, T5) and (s, 4) the exact values at the piece's larger
    end value (a lower bound of the piece's maximum)."""
    P1, P2, w = _numerators(C)
    if np.any(w.min(axis=1) <= 0):
        raise InvalidInputError("motion: a piece has a non-positive control weight")
    w2 = _bern_mul(w, w)
    w3 = _bern_mul(w2, w)
    w4 = _bern_mul(w2, w2)
    A = C[:, :, 1:, 1:]
    # R'' R^T = P2rot A^T / w^4; its skew part is Omega' (R' R'^T is symmetric)
    prod = _bern_mul(P2[:, :, 1:, 1:][:, :, :, None, :], A[:, :, None, :, :]).sum(axis=-1)
    skew = 0.5 * (prod - np.swapaxes(prod, -1, -2))
    parts = [(P1[:, :, 1:, 0], w2, h), (P2[:, :, 1:, 0], w3, h**2),
             (P1[:, :, 1:, 1:] / math.sqrt(2), w2, h), (skew / math.sqrt(2), w4, h**2)]
    bounds, values = [], []
    for num, den, scale in parts:
        b, v0, v1 = _ratio_bound(num, den)
        bounds.append(b / scale)
        values.append(np.maximum(v0, v1) / scale)
    return np.column_stack(bounds) * (1 + _ROUND), np.column_stack(values)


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


def derivative_bounds(motion: RationalMotion, *, rtol: float = 0.004, max_depth: int = 24,
                      samples: int = 16) -> DerivativeBounds:
    """Certified upper bounds of the reference point's speed and acceleration and of the
    angular speed ``|omega|`` and angular acceleration ``|omega'|`` (planar: ``|phi'|``,
    ``|phi''|``) over the motion's parameter range (module docstring, eqs. T1-T5), refined by
    bisection of the pieces whose bound exceeds ``1 + rtol`` times the largest value found
    (``samples`` per Bezier piece, and the exact end values of every refined piece), or
    ``max_depth`` levels.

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
    low = np.where(np.isfinite(low), low, 0.0)
    best = np.zeros(4)
    pieces, hh = C, h
    for depth in range(max_depth + 1):
        b, vals = _piece_bounds(pieces, hh)
        low = np.maximum(low, vals.max(axis=0))
        # a piece is settled per quantity once its bound is within rtol of the best value
        # found anywhere; it is split while any of its four bounds is not
        # (an absolute floor settles a quantity that vanishes, e.g. the angular ones of a
        # translation, whose bounds are rounding noise above a zero value)
        floor = 1e-9 * max(float(low.max()), 1e-300)
        tight = np.all(b <= low * (1 + rtol) + floor, axis=1)
        if (~tight).sum() > MAX_PIECES // 2:  # refinement budget spent: keep these bounds
            depth = max_depth
        if tight.any():
            best = np.maximum(best, b[tight].max(axis=0))
        if tight.all() or depth == max_depth:
            if (~tight).any():
                best = np.maximum(best, b[~tight].max(axis=0))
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
    motion is returned as it is; so is a motion whose only limited quantities vanish (an
    acceleration bound below ``1e-7`` of the speed bound over the range, as for a straight
    motion at constant speed, sets no duration)."""
    from collections.abc import Mapping

    from ratmotion.geometry.inputs import check_keywords, check_number

    if not isinstance(limits, Mapping):
        raise InvalidInputError(f"limits: expected a mapping of {', '.join(LIMIT_KEYS)}, "
                                f"got {type(limits).__name__}")
    check_keywords(limits, LIMIT_KEYS, "time_scale")
    lims = [None if limits.get(k) is None else check_number(k, limits[k], finite=False)
            for k in LIMIT_KEYS]
    for k, v in zip(LIMIT_KEYS, lims):
        if v is not None and not (math.isfinite(v) and v > 0):
            raise InvalidInputError(f"{k}: must be finite and > 0, got {v!r}")
    a, b = motion.t_range
    tau = b - a
    if all(v is None for v in lims):
        return TimeScaling(motion, float(tau), dict(zip(LIMIT_KEYS, lims)), None, None)
    B = derivative_bounds(motion)
    vals = [B.speed, B.acceleration, B.angular_speed, B.angular_acceleration]
    # a second derivative that is rounding noise (e.g. the acceleration of a constant-speed
    # straight motion) sets no duration: its scaling would shrink the motion to nothing
    negligible = [False, vals[1] * tau <= _NEGLIGIBLE * vals[0],
                  False, vals[3] * tau <= _NEGLIGIBLE * vals[2] or vals[3] * tau**2 <= 1e-12]
    need = []
    for i, (val, lim) in enumerate(zip(vals, lims)):
        if lim is None or negligible[i] or val <= 0:
            need.append(0.0)
        else:
            need.append(val / lim if i % 2 == 0 else math.sqrt(val / lim))
    s = max(need)
    binding = LIMIT_KEYS[int(np.argmax(need))]
    if s > 0 and not (math.isfinite(s) and math.isfinite(tau * s * s) and tau * s * s > 0):
        too = "small" if s > 1 else "large"
        raise InvalidInputError(f"{binding}: too {too} for this motion: its duration of "
                                f"{tau * s:.3g} cannot be represented (limit "
                                f"{lims[LIMIT_KEYS.index(binding)]!r})")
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


#: Grid intervals of :func:`optimal_retiming` and its relative discretization margin: the
#: limits are applied at the grid points reduced by ``RETIME_MARGIN``, which covers their
#: variation inside the intervals.
RETIME_INTERVALS = 2000
RETIME_MARGIN = 0.01
#: Largest parameter rate of :func:`optimal_retiming` over the uniform scaling's rate.
RETIME_RATE_CAP = 100.0


@dataclass(frozen=True)
class Retiming:
    """A re-timing ``s(t)`` of a motion's parameter: at the grid parameters ``s`` (n+1,) the
    times ``t``, the rates ``sdot`` and, per interval, the constant ``sddot`` (n,): inside
    interval ``i``, ``s(t) = s_i + sdot_i (t - t_i) + sddot_i (t - t_i)^2 / 2``.  ``duration``
    is ``t[-1]``; ``uniform`` says the uniform scaling was kept (it was no slower)."""

    t: NDArray
    s: NDArray
    sdot: NDArray
    sddot: NDArray
    duration: float
    uniform: bool

    def at(self, times: ArrayLike) -> tuple[NDArray, NDArray, NDArray]:
        """``(s, sdot, sddot)`` at ``times`` in ``[0, duration]``."""
        tt = np.clip(np.asarray(times, float), 0.0, self.duration)
        i = np.clip(np.searchsorted(self.t, tt, side="right") - 1, 0, len(self.sddot) - 1)
        tau = tt - self.t[i]
        u = self.sddot[i]
        return self.s[i] + self.sdot[i] * tau + 0.5 * u * tau**2, self.sdot[i] + u * tau, u

    def as_dict(self) -> dict:
        return {"t": self.t.tolist(), "s": self.s.tolist(), "sdot": self.sdot.tolist(),
                "sddot": self.sddot.tolist(), "duration": self.duration,
                "uniform": self.uniform}


def path_jets(motion: RationalMotion, s: NDArray) -> dict:
    """Path derivatives with respect to the motion's parameter at ``s``: ``p_s, p_ss`` (n, d)
    of the reference point and ``w_s, w_ss`` (n, k) of the rotation (planar ``phi_s, phi_ss``
    with k = 1; spatial the axial vectors of ``R_s R^T`` and of the skew part of
    ``R_ss R^T``), so that under ``s(t)`` the velocity is ``p_s sdot``, the acceleration
    ``p_s sddot + p_ss sdot^2``, the angular velocity ``w_s sdot`` and the angular
    acceleration ``w_s sddot + w_ss sdot^2`` (module docstring, T5)."""
    R = motion.matrices(s)[:, 1:, 1:]
    D1 = motion.derivative_matrices(s, 1)
    D2 = motion.derivative_matrices(s, 2)
    if R.shape[-1] == 2:
        c, sn = R[:, 0, 0], R[:, 1, 0]
        ws = (c * D1[:, 2, 1] - sn * D1[:, 1, 1])[:, None]
        wss = (c * D2[:, 2, 1] - sn * D2[:, 1, 1])[:, None]
    else:
        Rt = np.swapaxes(R, 1, 2)

        def axial(X: NDArray) -> NDArray:
            return np.stack([X[:, 2, 1] - X[:, 1, 2], X[:, 0, 2] - X[:, 2, 0],
                             X[:, 1, 0] - X[:, 0, 1]], axis=1) / 2

        ws, wss = axial(D1[:, 1:, 1:] @ Rt), axial(D2[:, 1:, 1:] @ Rt)
    return {"p_s": D1[:, 1:, 0], "p_ss": D2[:, 1:, 0], "w_s": ws, "w_ss": wss}


def _u_interval(al: NDArray, be: NDArray, lim: NDArray, x: NDArray) -> tuple[NDArray, NDArray]:
    """Bounds ``[lo, hi]`` (m, c) of ``u`` with ``|al_c u + be_c x_m| <= lim_c`` for each
    candidate ``x`` (m,) and constraint ``c`` (``al, be`` (c, d)); empty where lo > hi."""
    aa = np.sum(al * al, axis=1)
    ab = np.sum(al * be, axis=1)
    bb = np.sum(be * be, axis=1)
    X = x[:, None]
    disc = aa * lim**2 - X**2 * (aa * bb - ab**2)
    with np.errstate(divide="ignore", invalid="ignore"):
        root = np.sqrt(np.maximum(disc, 0.0))
        lo = np.where(aa > 0, (-ab * X - root) / aa, -np.inf)
        hi = np.where(aa > 0, (-ab * X + root) / aa, np.inf)
    bad = np.where(aa > 0, disc < 0, np.sqrt(bb) * X > lim)
    return np.where(bad, np.inf, lo), np.where(bad, -np.inf, hi)


def optimal_retiming(motion: RationalMotion, limits: dict, *,
                     intervals: int = RETIME_INTERVALS, margin: float = RETIME_MARGIN
                     ) -> Retiming:
    """The fastest re-timing ``s(t)`` of ``motion``'s path under ``limits`` (keys
    ``LIMIT_KEYS``; the same quantities as :func:`time_scale`), by reachability analysis on a
    grid of ``intervals`` equal parameter intervals with piecewise-constant ``sddot`` (the
    TOPP-RA recursion): with ``x = sdot^2``, ``x_{i+1} = x_i + 2 ds u_i``, the limits are
    ``|p_s|^2 x <= v^2``, ``|w_s|^2 x <= w^2``, ``|p_s u + p_ss x| <= a`` and
    ``|w_s u + w_ss x| <= alpha``, each imposed at both ends of every interval (with its
    ``u_i``) and reduced by ``margin``.  A backward pass gives the largest controllable
    ``x_i``, a forward pass the greatest feasible ``u_i``.  The start and end rates are at
    most the uniform scaling's (so the motion starts and ends no faster than the uniformly
    scaled one, which need not start at rest; free end rates would let a limit on the
    acceleration alone start a straight stretch at any speed).  Rates are capped at
    ``RETIME_RATE_CAP`` times the uniform one.  When the uniform scaling is no slower, it is
    returned instead (``uniform`` True), so the result is never slower.

    Raises
    ------
    InvalidInputError
        Bad limits (as :func:`time_scale`), or no limit at all.
    """
    ts = time_scale(motion, limits)
    if ts.binding is None:
        raise InvalidInputError("timing: 'optimal' needs at least one of " + ", ".join(LIMIT_KEYS))
    a, b = motion.t_range
    s = np.linspace(a, b, intervals + 1)
    ds = (b - a) / intervals
    J = path_jets(motion, s)
    f = 1.0 - margin
    v, acc, w, alpha = (None if limits.get(k) is None else f * float(limits[k]) for k in LIMIT_KEYS)
    cap = np.full(len(s), np.inf)
    with np.errstate(divide="ignore"):
        if v is not None:
            cap = np.minimum(cap, v**2 / np.sum(J["p_s"] ** 2, axis=1))
        if w is not None:
            cap = np.minimum(cap, w**2 / np.sum(J["w_s"] ** 2, axis=1))
    pairs = []  # (alpha (n+1, d), beta (n+1, d), limit) of the acceleration constraints
    if acc is not None:
        pairs.append((J["p_s"], J["p_ss"], acc))
    if alpha is not None:
        pairs.append((J["w_s"], J["w_ss"], alpha))
    d = max([1] + [p[0].shape[1] for p in pairs])

    def pad(x: NDArray) -> NDArray:
        return np.pad(x, ((0, 0), (0, d - x.shape[1])))

    AL = np.stack([pad(p[0]) for p in pairs], axis=1) if pairs else np.zeros((len(s), 0, d))
    BE = np.stack([pad(p[1]) for p in pairs], axis=1) if pairs else np.zeros((len(s), 0, d))
    LIM = np.array([p[2] for p in pairs])
    # the MVC: x where each acceleration constraint leaves some u
    for c in range(len(pairs)):
        al, be = AL[:, c], BE[:, c]
        aa, ab, bb = (np.sum(al * al, 1), np.sum(al * be, 1), np.sum(be * be, 1))
        cross = np.maximum(aa * bb - ab**2, 0.0)
        with np.errstate(divide="ignore", invalid="ignore"):
            xm = np.where(aa > 0, np.sqrt(aa / cross) * LIM[c], LIM[c] / np.sqrt(bb))
        cap = np.minimum(cap, np.where(np.isnan(xm), np.inf, xm))
    # where no limit bounds x by itself (a scalar acceleration constraint leaves a u for every
    # x), the rate is capped at RETIME_RATE_CAP times the uniform scaling's rate
    big = (RETIME_RATE_CAP * (b - a) / ts.duration) ** 2
    cap = np.minimum(np.where(np.isfinite(cap), cap, big), big)

    def u_range(i: int, x: NDArray, xnext_max: float) -> tuple[NDArray, NDArray]:
        lo = -x / (2 * ds)
        hi = (xnext_max - x) / (2 * ds)
        if len(LIM):
            al2 = AL[i + 1] + 2 * ds * BE[i + 1]
            l1, h1 = _u_interval(AL[i], BE[i], LIM, x)
            l2, h2 = _u_interval(al2, BE[i + 1], LIM, x)
            lo = np.maximum(lo, np.maximum(l1.max(axis=1), l2.max(axis=1)))
            hi = np.minimum(hi, np.minimum(h1.min(axis=1), h2.min(axis=1)))
        return lo, hi

    x_end = ((b - a) / ts.duration) ** 2  # the uniform scaling's (constant) rate, squared
    xmax = np.zeros(len(s))
    xmax[-1] = min(cap[-1], x_end)
    grid = np.linspace(0.0, 1.0, 33)
    for i in range(intervals - 1, -1, -1):
        lo_x, hi_x = 0.0, float(cap[i])
        lo_r, hi_r = u_range(i, np.array([hi_x]), xmax[i + 1])
        if lo_r[0] <= hi_r[0]:
            xmax[i] = hi_x
            continue
        for _ in range(8):  # 32-way bisection to a relative 1e-6 (or eight rounds)
            if hi_x - lo_x <= 1e-6 * hi_x:
                break
            xs = lo_x + (hi_x - lo_x) * grid
            lo_r, hi_r = u_range(i, xs, xmax[i + 1])
            ok = np.flatnonzero(lo_r <= hi_r)
            k = int(ok.max()) if len(ok) else 0
            lo_x, hi_x = float(xs[k]), float(xs[min(k + 1, len(xs) - 1)])
        xmax[i] = lo_x
    x = np.zeros(len(s))
    u = np.zeros(intervals)
    x[0] = min(xmax[0], x_end)
    for i in range(intervals):
        lo_r, hi_r = u_range(i, np.array([x[i]]), xmax[i + 1])
        u[i] = max(min(hi_r[0], (xmax[i + 1] - x[i]) / (2 * ds)), -x[i] / (2 * ds))
        x[i + 1] = max(x[i] + 2 * ds * u[i], 0.0)
    sd = np.sqrt(x)
    with np.errstate(divide="ignore"):
        dt = np.where(sd[1:] + sd[:-1] > 0, 2 * ds / (sd[1:] + sd[:-1]), np.inf)
    t = np.concatenate([[0.0], np.cumsum(dt)])
    # the uniform scaling as a re-timing of the same parameter: sdot = (b - a) / duration
    if not np.isfinite(t[-1]) or t[-1] >= ts.duration:
        r = (b - a) / ts.duration
        return Retiming(np.linspace(0.0, ts.duration, intervals + 1), s, np.full(len(s), r),
                        np.zeros(intervals), float(ts.duration), True)
    u = np.diff(x) / (2 * ds)  # exactly consistent with the rates
    return Retiming(t, s, sd, u, float(t[-1]), False)
