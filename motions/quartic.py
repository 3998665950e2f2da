"""Wagner's C2 piecewise quartic interpolation of planar positions (Wagner 1995, eqs. 14-35).

The scheme interpolates positions ``D_i = (x_i, y_i, phi_i)`` at times ``t_0 < ... < t_n`` by a
C2 motion whose segments are rational Bezier motions of degree 4, the minimum degree that has
positions of vanishing angular velocity.  It works in the Bottema-Veldkamp image (eq. 14): an
equiform position ``[[w, 0, 0], [w e1, w e4, -w e3], [w e2, w e3, w e4]]`` has image
``e = (e1, e2, e3, e4)``; a given position has image ``(x, y, sin phi, cos phi)`` (eq. 17).

Steps, each a function of its own:

1. :func:`estimate_spline` / :func:`estimate_quartics` -- velocity fields at the positions
   (eq. 23, or Remark 5 for ``frame_independent``), as an :class:`Estimator` that also yields
   positions to insert.
2. :func:`insert_positions` -- positions of vanishing angular velocity (eq. 24, and segments
   whose end velocities both oppose the rotation) and intermediate positions for steps
   ``|Delta phi| >= pi`` (eq. 18), repeated until eqs. 18 and 24 hold.
3. :func:`lambda_system` and :func:`nearest_lambdas` -- the homogeneous tridiagonal system of
   C2 continuity of phi (eqs. 27-29) and its solution nearest to (1, ..., 1) (eqs. 30-31,
   Remark 6; two readings, ``lambda_rule`` "projection" or "chart"), with a sign constraint
   against loops (Figure 7).
4. :func:`rotation_quadratics` (eqs. 16, 21) and :func:`rotation_coefficients` (weights,
   eq. 32).
5. :func:`translation_points` -- outer Bezier points from the end velocities (eq. 33), inner
   ones from C2 continuity (eq. 34) with the free point chosen by eq. 35
   (:func:`free_point_midpoints`) or by the Bessel-like end condition
   (:func:`free_point_bessel`).
6. :func:`quartic_construction` assembles the Bezier control positions (subdividing the
   segments between two inflection positions, where ``w_1 = w_3 = 0``) and certifies the
   result; :func:`interpolate_quartic` wraps it in a :class:`PlanarMotion`.

Closed (periodic) sequences (``closed=True``, derived in :func:`interpolate_quartic`) change
steps 1, 3 and 5: :func:`estimate_periodic_spline`, :func:`closed_lambda_system` /
:func:`closed_lambdas` / :func:`adjust_velocities_closed` and :func:`closed_translation_points`.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property
from typing import TYPE_CHECKING, Callable, Protocol, runtime_checkable

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ratmotion.motions.bspline import halve_segments
from ratmotion.errors import InterpolationError, InvalidInputError, SchemeNotApplicableError
from ratmotion.motions.rational import checked_times, readonly_array, sorted_unique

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

#: |phi_{i+1} - phi_i| below this is a translational segment (Remark 8), which the scheme
#: cannot represent.
TRANSLATION_TOL = 1e-9
_MAX_INSERT_ROUNDS = 40
_MAX_POSITIONS_FACTOR = 8
_MAX_LAMBDA_REPAIRS = 6
_LAMBDA_MARGIN = 0.1
#: The readings of eq. 31 (see :func:`nearest_lambdas`).
LAMBDA_RULES: tuple[str, ...] = ("projection", "chart")
#: The reading :func:`interpolate_quartic` uses unless told (see its docstring for why).
DEFAULT_LAMBDA_RULE = "projection"
_SNAP_ANGLE = 1e-7
# a lambda spreading more than this (max / min) tries the velocity repair first (weights spread
# by the square); if the repair fails the lambda is kept
_CONSTRAINED_SPREAD = 100.0
_NEAREST_SPREAD = 1000.0
_J = np.array([[0.0, -1.0], [1.0, 0.0]])


def _cross(a: NDArray, b: NDArray) -> NDArray:
    """``a0 b1 - a1 b0`` over the last axis."""
    return a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]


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


def half_angle_directions(phi: ArrayLike) -> NDArray:
    """Unit vectors ``v = (cos(phi/2), sin(phi/2))`` of the projection lines (eq. 21), ``(..., 2)``."""
    h = 0.5 * np.asarray(phi, dtype=float)
    return np.stack([np.cos(h), np.sin(h)], axis=-1)


def bernstein_product(f: ArrayLike, g: ArrayLike) -> NDArray:
    """Degree-4 Bernstein coefficients of the product of two quadratics given by Bernstein
    coefficients ``f, g`` of shape ``(..., 3)``: ``c_k = sum_{i+j=k} C(2,i) C(2,j) f_i g_j / C(4,k)``."""
    f = np.asarray(f, dtype=float)
    g = np.asarray(g, dtype=float)
    c0 = f[..., 0] * g[..., 0]
    c1 = (f[..., 0] * g[..., 1] + f[..., 1] * g[..., 0]) / 2.0
    c2 = (f[..., 0] * g[..., 2] + 4.0 * f[..., 1] * g[..., 1] + f[..., 2] * g[..., 0]) / 6.0
    c3 = (f[..., 1] * g[..., 2] + f[..., 2] * g[..., 1]) / 2.0
    c4 = f[..., 2] * g[..., 2]
    return np.stack([c0, c1, c2, c3, c4], axis=-1)


def _real_roots_in(coef: NDArray, lo: float, hi: float) -> NDArray:
    """Real roots of the polynomial ``sum coef[k] x^k`` in the open interval (lo, hi), sorted,
    keeping a margin of 1e-9 (hi - lo) from the ends; empty for the zero polynomial."""
    c = np.asarray(coef, dtype=float)
    scale = np.abs(c).max(initial=0.0)
    if scale == 0.0:
        return np.empty(0)
    c = c / scale
    while c.size > 1 and abs(c[-1]) < 1e-13:
        c = c[:-1]
    if c.size <= 1:
        return np.empty(0)
    r = np.polynomial.polynomial.polyroots(c)
    r = np.real(r[np.abs(np.imag(r)) <= 1e-10 * np.maximum(1.0, np.abs(r))])
    m = 1e-9 * (hi - lo)
    return np.sort(r[(r > lo + m) & (r < hi - m)])


# ---------------------------------------------------------------------------------------------
# step 1: velocity estimation (eq. 23; Remark 5)
# ---------------------------------------------------------------------------------------------
@runtime_checkable
class Estimator(Protocol):
    """What the scheme needs from a velocity-field estimate (eq. 23 or Remark 5).

    ``pose(t)`` and ``velocity(t)`` give ``shape(t) + (3,)`` arrays ``(x, y, phi)`` and
    ``(x', y', phi')`` of the reference point and the rotation; ``angular_roots(a, b)`` the
    parameter values in (a, b) where the estimated angular velocity vanishes, for an interval
    inside one data segment.
    """

    def pose(self, t: ArrayLike) -> NDArray: ...

    def velocity(self, t: ArrayLike) -> NDArray: ...

    def angular_roots(self, a: float, b: float) -> NDArray: ...


@dataclass(frozen=True)
class PiecewiseCubic:
    """A piecewise cubic in local power form: on ``[x_j, x_{j+1}]``

        s(t) = c[0, j] h^3 + c[1, j] h^2 + c[2, j] h + c[3, j],        h = t - x_j,

    ``x`` (m + 1,) strictly increasing, ``c`` (4, m, ...) (the layout of ``scipy.interpolate.
    PPoly``).  A parameter at an inner break uses the piece on its right, the last break the
    last piece; outside ``[x_0, x_m]`` the end pieces are extended.
    """

    x: NDArray
    c: NDArray

    def __call__(self, t: ArrayLike, nu: int = 0) -> NDArray:
        """The values (``nu = 0``) or ``nu``-th derivatives at ``t``: shape
        ``shape(t) + c.shape[2:]``."""
        tt = np.asarray(t, dtype=float)
        j = np.clip(np.searchsorted(self.x, tt, side="right") - 1, 0, self.x.size - 2)
        h = (tt - self.x[j]).reshape(tt.shape + (1,) * (self.c.ndim - 2))
        # derivative of h^m: m! / (m - nu)! h^(m - nu); Horner over the remaining powers
        out = np.zeros(tt.shape + self.c.shape[2:])
        for k in range(4 - int(nu)):
            m = 3 - k
            factor = float(np.prod(np.arange(m - nu + 1, m + 1)))
            out = out * h + factor * self.c[k, j]
        return out


def not_a_knot_cubic(x: ArrayLike, y: ArrayLike) -> PiecewiseCubic:
    """The C2 cubic spline through ``(x_i, y_i)`` (rows of ``y``) with not-a-knot end
    conditions: the third derivative is continuous at ``x_1`` and ``x_{n-2}``.  Three points
    give the parabola through them, two the line.

    The slopes ``s_i`` solve the tridiagonal system of C2 continuity

        dx_i s_{i-1} + 2 (dx_{i-1} + dx_i) s_i + dx_{i-1} s_{i+1}
            = 3 (dx_i m_{i-1} + dx_{i-1} m_i),        m_i = (y_{i+1} - y_i) / dx_i,

    closed by the not-a-knot rows; each piece is then the cubic Hermite interpolant of its end
    values and slopes (the construction of ``scipy.interpolate.CubicSpline``).

    Raises
    ------
    InvalidInputError
        Fewer than 2 points, ``x`` not strictly increasing, or ``y`` of another length.
    """
    xx = np.asarray(x, dtype=float)
    yy = np.asarray(y, dtype=float)
    n = xx.size
    if xx.ndim != 1 or n < 2:
        raise InvalidInputError(
            f"times: at least 2 increasing values are needed, got shape {xx.shape}"
        )
    if yy.shape[:1] != (n,):
        raise InvalidInputError(f"poses: {yy.shape[0] if yy.ndim else 0} rows for {n} times")
    dx = np.diff(xx)
    if not (dx > 0).all():
        raise InvalidInputError("times: must be strictly increasing")
    dxr = dx.reshape((-1,) + (1,) * (yy.ndim - 1))
    slope = np.diff(yy, axis=0) / dxr
    if n == 2:
        s = np.concatenate([slope, slope])
    else:
        A = np.zeros((n, n))
        b = np.empty(yy.shape)
        if n == 3:
            # both not-a-knot conditions coincide: the parabola through the three points
            A[0, :2] = 1.0
            A[1] = dx[1], 2.0 * (dx[0] + dx[1]), dx[0]
            A[2, 1:] = 1.0
            b[0] = 2.0 * slope[0]
            b[1] = 3.0 * (dxr[0] * slope[1] + dxr[1] * slope[0])
            b[2] = 2.0 * slope[1]
        else:
            i = np.arange(1, n - 1)
            A[i, i] = 2.0 * (dx[:-1] + dx[1:])
            A[i, i + 1] = dx[:-1]
            A[i, i - 1] = dx[1:]
            b[1:-1] = 3.0 * (dxr[1:] * slope[:-1] + dxr[:-1] * slope[1:])
            d = xx[2] - xx[0]
            A[0, :2] = dx[1], d
            b[0] = ((dxr[0] + 2.0 * d) * dxr[1] * slope[0] + dxr[0] ** 2 * slope[1]) / d
            d = xx[-1] - xx[-3]
            A[-1, -2:] = d, dx[-2]
            b[-1] = (dxr[-1] ** 2 * slope[-2] + (2.0 * d + dxr[-1]) * dxr[-2] * slope[-1]) / d
        s = np.linalg.solve(A, b.reshape(n, -1)).reshape(yy.shape)
    t = (s[:-1] + s[1:] - 2.0 * slope) / dxr
    c = np.empty((4, n - 1) + yy.shape[1:])
    c[0] = t / dxr
    c[1] = (slope - s[:-1]) / dxr - t
    c[2] = s[:-1]
    c[3] = yy[:-1]
    return PiecewiseCubic(readonly_array(xx), readonly_array(c))


@dataclass(frozen=True)
class SplineEstimator:
    """The C2 (not-a-knot) cubic spline ``m_e(t)`` through ``(x_i, y_i, phi_i)`` (eq. 23).

    Independent of the fixed frame, not of the moving frame (Remark 5).
    """

    spline: PiecewiseCubic

    def pose(self, t: ArrayLike) -> NDArray:
        return self.spline(np.asarray(t, dtype=float))

    def velocity(self, t: ArrayLike) -> NDArray:
        return self.spline(np.asarray(t, dtype=float), 1)

    def angular_roots(self, a: float, b: float) -> NDArray:
        x = self.spline.x
        j = int(np.clip(np.searchsorted(x, 0.5 * (a + b)) - 1, 0, x.size - 2))
        c = self.spline.c[:, j, 2]  # phi(t) = sum c[k] (t - x_j)^(3 - k)
        # phi'(t) = 3 c0 s^2 + 2 c1 s + c2 with s = t - x_j
        roots = _real_roots_in(np.array([c[2], 2.0 * c[1], 3.0 * c[0]]), a - x[j], b - x[j])
        return roots + x[j]


def estimate_spline(poses: ArrayLike, times: ArrayLike) -> SplineEstimator:
    """Estimate velocities from the C2 cubic spline through ``(x_i, y_i, phi_i)`` (eq. 23)."""
    p = np.asarray(poses, dtype=float)
    t = np.asarray(times, dtype=float)
    return SplineEstimator(not_a_knot_cubic(t, p))


@dataclass(frozen=True)
class RationalQuartic:
    """A rational quartic motion (Remark 5) ``r(tau)`` quadratic, weight ``W = |r|^2``,
    rotation ``(W sin phi, W cos phi) = (2 r0 r1, r0^2 - r1^2)`` (eq. 21) and translation
    numerator ``N(tau)`` of degree 4, in the local parameter ``tau = (t - center) / scale``.

    ``rc`` (3, 2) and ``nc`` (5, 2) hold power-basis coefficients (ascending); ``phi_ref`` is
    the angle at ``t_ref``, which fixes the branch of the continuous angle.
    """

    center: float
    scale: float
    rc: NDArray
    nc: NDArray
    t_ref: float
    phi_ref: float

    def _tau(self, t: ArrayLike) -> NDArray:
        return (np.asarray(t, dtype=float) - self.center) / self.scale

    @cached_property
    def _coefficients(self) -> tuple[tuple[NDArray, ...], tuple[NDArray, ...]]:
        P = np.polynomial.polynomial
        rc = (self.rc, P.polyder(self.rc, 1, axis=0), P.polyder(self.rc, 2, axis=0))
        nc = (self.nc, P.polyder(self.nc, 1, axis=0), P.polyder(self.nc, 2, axis=0))
        return rc, nc

    def _r(self, tau: NDArray, nu: int = 0) -> NDArray:
        c = self._coefficients[0][nu]
        return np.moveaxis(np.polynomial.polynomial.polyval(tau, c), 0, -1)

    def _homogeneous(self, t: ArrayLike) -> tuple[NDArray, NDArray, NDArray]:
        """Derivatives 0..2 (in t) of the homogeneous vector (W, Nx, Ny, W sin, W cos), each
        ``shape(t) + (5,)``; the quadratic forms of r are differentiated by the Leibniz rule."""
        tau = self._tau(t)
        r = [self._r(tau, k) for k in range(3)]
        forms = (
            lambda a, b: a[..., 0] * b[..., 0] + a[..., 1] * b[..., 1],  # W = r0^2 + r1^2
            lambda a, b: a[..., 0] * b[..., 1] + a[..., 1] * b[..., 0],  # W sin = 2 r0 r1
            lambda a, b: a[..., 0] * b[..., 0] - a[..., 1] * b[..., 1],  # W cos = r0^2 - r1^2
        )
        terms = ([(1.0, 0, 0)], [(2.0, 0, 1)], [(2.0, 1, 1), (2.0, 0, 2)])
        out = []
        for k in range(3):
            w, s, c = (sum(m * q(r[i], r[j]) for m, i, j in terms[k]) for q in forms)
            nck = self._coefficients[1][k]
            n = np.moveaxis(np.polynomial.polynomial.polyval(tau, nck), 0, -1)
            out.append(np.concatenate([w[..., None], n, s[..., None], c[..., None]], axis=-1) / self.scale**k)
        return out[0], out[1], out[2]

    def image_derivatives(self, t: ArrayLike) -> tuple[NDArray, NDArray, NDArray]:
        """Bottema-Veldkamp image ``e(t)`` (eq. 14) and its first two derivatives, ``(..., 4)`` each."""
        h0, h1, h2 = self._homogeneous(t)
        w0, w1, w2 = h0[..., :1], h1[..., :1], h2[..., :1]
        e = h0[..., 1:] / w0
        e1 = (h1[..., 1:] - w1 * e) / w0
        e2 = (h2[..., 1:] - 2 * w1 * e1 - w2 * e) / w0
        return e, e1, e2

    def pose(self, t: ArrayLike) -> NDArray:
        """``(x, y, phi)`` with phi continuous from ``phi_ref`` at ``t_ref``; ``shape(t) + (3,)``."""
        t = np.asarray(t, dtype=float)
        flat = t.ravel()
        # track the half angle of r along a path from t_ref (r does not vanish on it)
        s = np.linspace(0.0, 1.0, 65)
        path = self.t_ref + s[None, :] * (flat[:, None] - self.t_ref)
        rr = self._r(self._tau(path))
        ang = np.unwrap(np.arctan2(rr[..., 1], rr[..., 0]), axis=-1)
        phi = self.phi_ref + 2.0 * (ang[:, -1] - ang[:, 0])
        e = self.image_derivatives(flat)[0]
        return np.stack([e[:, 0], e[:, 1], phi], axis=-1).reshape(t.shape + (3,))

    def velocity(self, t: ArrayLike) -> NDArray:
        """``(x', y', phi')``: phi' = 2 cross(r, r') / |r|^2 (eq. 21); ``shape(t) + (3,)``."""
        t = np.asarray(t, dtype=float)
        tau = self._tau(t)
        r, r1 = self._r(tau), self._r(tau, 1)
        om = 2.0 * _cross(r, r1) / np.sum(r * r, axis=-1) / self.scale
        e1 = self.image_derivatives(t)[1]
        return np.concatenate([e1[..., :2], om[..., None]], axis=-1)

    def acceleration_field(self, t: float) -> tuple[NDArray, NDArray]:
        """``(u'', R'')`` at ``t``: acceleration of the reference point (2,) and second
        derivative of the rotation matrix (2, 2); body point p accelerates by ``u'' + R'' p``."""
        e2 = self.image_derivatives(np.asarray(t, dtype=float))[2]
        return e2[:2], np.array([[e2[3], -e2[2]], [e2[2], e2[3]]])

    def angular_roots(self, a: float, b: float) -> NDArray:
        """Zeros of phi' in (a, b): roots of the quadratic cross(r, r')."""
        c0, c1, c2 = self.rc
        coef = np.array([_cross(c0, c1), 2.0 * _cross(c0, c2), _cross(c1, c2)])
        lo, hi = (a - self.center) / self.scale, (b - self.center) / self.scale
        return _real_roots_in(coef, lo, hi) * self.scale + self.center


def rational_quartic_through(poses: ArrayLike, times: ArrayLike) -> RationalQuartic:
    """The unique rational quartic motion through five positions at five times (Remark 5).

    The rotation comes from the one-dimensional solution space of ``cross(v_j, r(t_j)) = 0``
    (r quadratic, v_j from eq. 21); the translation numerator interpolates ``W(t_j) (x_j, y_j)``.
    Changing either frame by a rigid displacement changes the quartic accordingly.

    Raises
    ------
    InterpolationError
        If the rotation is not unique (e.g. all angles equal) or r vanishes at a position.
    """
    p = np.asarray(poses, dtype=float)
    t = np.asarray(times, dtype=float)
    center = 0.5 * (t[0] + t[-1])
    scale = 0.5 * (t[-1] - t[0])
    tau = (t - center) / scale
    v = half_angle_directions(p[:, 2])
    powers = tau[:, None] ** np.arange(3)[None, :]  # (5, 3)
    # cross(v_j, r(t_j)) = v0 r1 - v1 r0, unknowns (a00, a01, a10, a11, a20, a21) = coefficient k, component c
    a = np.zeros((5, 6))
    a[:, 0::2] = -v[:, 1:2] * powers
    a[:, 1::2] = v[:, 0:1] * powers
    u, sv, vt = np.linalg.svd(a)
    if sv[-1] <= 1e-10 * sv[0]:  # 5 equations, 6 unknowns: the solution must be unique
        raise InterpolationError(
            "frame_independent: the rational quartic through five positions is not unique"
        )
    rc = vt[-1].reshape(3, 2)
    r = powers @ rc
    lam = np.sum(r * v, axis=1)
    if np.any(np.abs(lam) < 1e-12 * np.abs(lam).max()):
        raise InterpolationError(
            "frame_independent: the rational quartic through five positions passes the absolute line"
        )
    w = np.sum(r * r, axis=1)
    vand = np.vander(tau, 5, increasing=True)
    nc = np.linalg.solve(vand, w[:, None] * p[:, :2])
    return RationalQuartic(
        float(center), float(scale), readonly_array(rc), readonly_array(nc), float(t[0]), float(p[0, 2])
    )


@dataclass(frozen=True)
class QuarticEstimator:
    """Velocity fields of the rational quartics Q_i through five neighbouring positions
    (Remark 5): position i uses Q_i, the quartic through positions i-2..i+2 (the first or last
    five at the ends); inside data segment i the first half uses Q_i and the second half
    Q_{i+1}, so that the estimate near each position agrees with its velocity field.
    Independent of both frames."""

    times: NDArray
    quartics: tuple[RationalQuartic, ...]
    poses_given: NDArray

    def _piece(self, t: NDArray) -> NDArray:
        tt = self.times
        j = np.clip(np.searchsorted(tt, t, side="right") - 1, 0, tt.size - 1)
        jn = np.minimum(j + 1, tt.size - 1)
        right = (jn > j) & (t - tt[j] > 0.5 * (tt[jn] - tt[j]))
        return np.where(right, jn, j)

    def _eval(self, t: ArrayLike, what: str) -> NDArray:
        t = np.asarray(t, dtype=float)
        flat = t.ravel()
        idx = self._piece(flat)
        out = np.empty((flat.size, 3))
        for j in sorted_unique(idx):
            sel = idx == j
            out[sel] = getattr(self.quartics[j], what)(flat[sel])
        if what == "pose":
            # exact data at the data times
            hit = np.isclose(flat, self.times[idx], rtol=0.0, atol=0.0)
            out[hit] = self.poses_given[idx[hit]]
        return out.reshape(t.shape + (3,))

    def pose(self, t: ArrayLike) -> NDArray:
        return self._eval(t, "pose")

    def velocity(self, t: ArrayLike) -> NDArray:
        return self._eval(t, "velocity")

    def angular_roots(self, a: float, b: float) -> NDArray:
        tt = self.times
        j = int(np.clip(np.searchsorted(tt, 0.5 * (a + b), side="right") - 1, 0, tt.size - 2))
        mid = 0.5 * (tt[j] + tt[j + 1])
        left = self.quartics[j].angular_roots(a, min(b, mid)) if a < mid else np.empty(0)
        right = self.quartics[j + 1].angular_roots(max(a, mid), b) if b > mid else np.empty(0)
        return np.concatenate([left, right])


def estimate_quartics(poses: ArrayLike, times: ArrayLike) -> QuarticEstimator:
    """Remark 5 estimate: position i gets the velocity field of the rational quartic through
    positions ``i-2 .. i+2`` (clamped to the first/last five).  Needs at least 5 positions."""
    p = np.asarray(poses, dtype=float)
    t = np.asarray(times, dtype=float)
    m = p.shape[0]
    if m < 5:
        raise InvalidInputError(f"poses: frame_independent needs at least 5 positions, got {m}")
    quartics = []
    for i in range(m):
        s = int(np.clip(i - 2, 0, m - 5))
        q = rational_quartic_through(p[s : s + 5], t[s : s + 5])
        # fix the branch of the angle at position i
        quartics.append(RationalQuartic(q.center, q.scale, q.rc, q.nc, float(t[i]), float(p[i, 2])))
    return QuarticEstimator(readonly_array(t), tuple(quartics), readonly_array(p))


# ---------------------------------------------------------------------------------------------
# step 2: insertion of positions (eqs. 18 and 24, Figure 5)
# ---------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class AugmentedPositions:
    """Positions after insertion: ``times`` (m+1,), ``poses`` (m+1, 3), ``velocities``
    (m+1, 3) [x', y', phi'], ``given`` (m+1,) bool, ``kind`` (m+1,) str ('given',
    'inflection', 'step', 'repair'), ``source`` (m,) data segment of each segment."""

    times: NDArray
    poses: NDArray
    velocities: NDArray
    given: NDArray
    kind: tuple[str, ...]
    source: NDArray


def _angular_tolerance(phi: NDArray, t: NDArray) -> float:
    return 1e-10 * float(np.max(np.abs(np.diff(phi)) / np.diff(t)))


def insert_positions(
    poses: ArrayLike,
    times: ArrayLike,
    estimator: Estimator,
    extra: ArrayLike = (),
) -> AugmentedPositions:
    """Add positions until eqs. 18 and 24 hold on every segment (Figure 5).

    Velocities at the given positions come from ``estimator``.  A segment is *valid* when both
    end angular velocities are zero or have the sign of ``Delta phi`` (this makes all weights of
    eq. 32 non-negative, see :func:`rotation_coefficients`).  An invalid segment gets the zeros
    of the estimated angular velocity inside it (one for ``phi'_i phi'_{i+1} < 0``, eq. 24; two
    where both end velocities oppose ``Delta phi``), with phi' set to 0 there.  A zero within
    1e-7 rad of an end instead sets that end's phi' to 0 (no near-translational sub-segment).
    If the estimate has no zero there (possible only for the quartics of Remark 5), the
    offending end's velocity field is set to zero.  A valid segment with
    ``|Delta phi| >= pi`` (eq. 18) gets its midpoint from the estimator.  ``extra`` are further
    times to insert (lambda repair).  Repeats until nothing changes.

    Raises
    ------
    SchemeNotApplicableError
        For a translational segment ``|Delta phi| < 1e-9`` (Remark 8), naming the data segment.
    InterpolationError
        If the insertion does not terminate.
    """
    p0 = np.asarray(poses, dtype=float)
    t0 = np.asarray(times, dtype=float)
    _refuse_translational(p0, t0)
    rows = _PositionRows(p0, t0, estimator)
    extra = np.sort(np.asarray(extra, dtype=float))
    if extra.size:
        rows.insert(extra, ["repair"] * extra.size, estimator)
    limit = _MAX_POSITIONS_FACTOR * len(rows.T) + 20
    for _ in range(_MAX_INSERT_ROUNDS):
        Ta, Pa, Va = np.array(rows.T), np.array(rows.P), np.array(rows.V)
        src = _data_segments(t0, Ta)
        d = np.diff(Pa[:, 2])
        tiny = np.flatnonzero(np.abs(d) < TRANSLATION_TOL)
        if tiny.size:
            j = int(src[tiny[0]])
            raise InterpolationError(
                f"segment {j} (t in [{t0[j]}, {t0[j + 1]}]): inserted positions would leave a "
                "sub-segment without rotation (Remark 8)"
            )
        pa, pb = Va[:-1, 2] * np.sign(d), Va[1:, 2] * np.sign(d)
        bad = (pa < 0) | (pb < 0)
        big = ~bad & (np.abs(d) >= np.pi)
        new_t: list[float] = []
        new_k: list[str] = []
        snapped = False
        for i in np.flatnonzero(bad | big):
            ts, ks, snap = _repair_segment(rows, int(i), Pa, pa[i], pb[i], bool(bad[i]), estimator)
            new_t += ts
            new_k += ks
            snapped |= snap
        if not new_t and not snapped:
            return AugmentedPositions(
                readonly_array(Ta),
                readonly_array(Pa),
                readonly_array(Va),
                np.array([k == "given" for k in rows.K]),
                tuple(rows.K),
                src,
            )
        if len(rows.T) + len(new_t) > limit:
            break
        rows.insert(np.array(new_t), new_k, estimator)
    raise _insertion_failure(t0, rows)


def _refuse_translational(p0: NDArray, t0: NDArray) -> None:
    """:class:`SchemeNotApplicableError` for the first data segment with ``|Delta phi| <
    TRANSLATION_TOL`` (Remark 8)."""
    d0 = np.diff(p0[:, 2])
    trans = np.flatnonzero(np.abs(d0) < TRANSLATION_TOL)
    if trans.size:
        i = int(trans[0])
        raise SchemeNotApplicableError(
            f"segment {i} (t in [{t0[i]}, {t0[i + 1]}]): translational segment, |phi_{i + 1} - phi_{i}| = "
            f"{abs(d0[i]):.3g} < {TRANSLATION_TOL}; the quartic scheme cannot represent it (Remark 8)",
            segment=i,
        )


def _data_segments(t0: NDArray, t: NDArray) -> NDArray:
    """The data segment (index into ``t0``) holding each segment that starts at ``t[:-1]``."""
    return np.clip(np.searchsorted(t0, t[:-1], side="right") - 1, 0, t0.size - 2)


class _PositionRows:
    """The positions of :func:`insert_positions` while it inserts: times ``T``, poses ``P``,
    velocities ``V`` (arrays (3,) that the repairs change) and kinds ``K``, sorted by time."""

    def __init__(self, p0: NDArray, t0: NDArray, estimator: Estimator) -> None:
        tol = _angular_tolerance(p0[:, 2], t0)
        vel0 = np.array(estimator.velocity(t0), dtype=float)
        vel0[np.abs(vel0[:, 2]) <= tol, 2] = 0.0
        self.T: list[float] = list(t0)
        self.P: list[NDArray] = list(p0)
        self.V: list[NDArray] = list(vel0)
        self.K: list[str] = ["given"] * len(self.T)

    def insert(self, times: NDArray, kinds: list[str], estimator: Estimator) -> None:
        """Insert the estimator's positions at ``times`` (sorted); phi' is 0 at inflections."""
        poses = np.asarray(estimator.pose(times))
        vels = np.array(estimator.velocity(times), dtype=float)
        for tt, pp, vv, kk in zip(times, poses, vels, kinds):
            if kk == "inflection":
                vv[2] = 0.0
            k = int(np.searchsorted(self.T, tt))
            self.T.insert(k, float(tt))
            self.P.insert(k, pp)
            self.V.insert(k, vv)
            self.K.insert(k, kk)


def _repair_segment(
    rows: _PositionRows, i: int, Pa: NDArray, pa: float, pb: float, bad: bool, estimator: Estimator
) -> tuple[list[float], list[str], bool]:
    """What segment i needs (see :func:`insert_positions`): ``(times, kinds, changed)``, the
    positions to insert and whether an end's angular velocity (or velocity field) was set to 0
    in ``rows``.  ``pa, pb`` are the end angular velocities times ``sign(Delta phi)``."""
    a, b = rows.T[i], rows.T[i + 1]
    snap = False
    roots = estimator.angular_roots(a, b) if bad else np.empty(0)
    if roots.size:
        # a zero next to an end (rotation below _SNAP_ANGLE in between): snap that end's
        # angular velocity to 0 instead of inserting a near-translational sub-segment
        pr = np.asarray(estimator.pose(roots))[:, 2]
        near_a = np.abs(pr - Pa[i, 2]) < _SNAP_ANGLE
        near_b = np.abs(Pa[i + 1, 2] - pr) < _SNAP_ANGLE
        if near_a.any() and pa < 0:
            rows.V[i][2] = 0.0
            snap = True
        if near_b.any() and pb < 0:
            rows.V[i + 1][2] = 0.0
            snap = True
        roots = roots[~near_a & ~near_b]
    if roots.size:
        return roots.tolist(), ["inflection"] * roots.size, snap
    if snap:
        return [], [], True
    if bad:
        # the estimate has no zero of phi' here (an estimating quartic turning the other way,
        # Remark 5): stop the offending end (velocity field scaled by 0, which is frame
        # independent); the position then has vanishing angular velocity
        if pa < 0:
            rows.V[i] = np.zeros(3)
        if pb < 0:
            rows.V[i + 1] = np.zeros(3)
        return [], [], True
    return [0.5 * (a + b)], ["step"], False


def _insertion_failure(t0: NDArray, rows: _PositionRows) -> InterpolationError:
    """The error of an insertion that did not terminate, naming the first offending segment."""
    Ta, Pa, Va = np.array(rows.T), np.array(rows.P), np.array(rows.V)
    src = _data_segments(t0, Ta)
    d = np.diff(Pa[:, 2])
    badseg = np.flatnonzero((Va[:-1, 2] * d < 0) | (Va[1:, 2] * d < 0) | (np.abs(d) >= np.pi))
    j = int(src[badseg[0]]) if badseg.size else 0
    return InterpolationError(
        f"segment {j} (t in [{t0[j]}, {t0[j + 1]}]): inserting positions of vanishing angular "
        "velocity did not satisfy eqs. 18 and 24"
    )


# ---------------------------------------------------------------------------------------------
# step 3: the lambda system (eqs. 27-31)
# ---------------------------------------------------------------------------------------------
def _theta2_coefficients(d: NDArray, h: NDArray, om0: NDArray, om1: NDArray) -> tuple[NDArray, ...]:
    """Coefficients of the second derivative of phi/2 (local parameter) at both ends.

    ``lambda_i theta''(0) = a lambda_i + b lambda_{i+1}`` and
    ``lambda_{i+1} theta''(1) = e lambda_{i+1} + f lambda_i`` per segment.
    """
    s = 0.5 * d
    sn, cs = np.sin(s), np.cos(s)
    c0, c1 = h * om0 / 4.0, h * om1 / 4.0
    a = 4.0 * c0 - 8.0 * c0 * c0 * cs / sn
    b = 2.0 * sn - 8.0 * c0 * c1 / sn
    e = -4.0 * c1 + 8.0 * c1 * c1 * cs / sn
    f = -2.0 * sn + 8.0 * c0 * c1 / sn
    return a, b, e, f


def lambda_system(phi: ArrayLike, times: ArrayLike, omega: ArrayLike) -> NDArray:
    """The homogeneous tridiagonal system ``A lambda = 0`` of C2 continuity of phi at the inner
    positions (eqs. 27-29), shape ``(n-1, n+1)``.

    With ``R0 = lambda_i v_i``, ``R2 = lambda_{i+1} v_{i+1}`` and the middle point R1 from the end
    angular velocities, ``(phi/2)''`` at the start of segment i is affine in
    ``lambda_{i+1} / lambda_i`` and at its end affine in ``lambda_i / lambda_{i+1}``.  Rows are
    scaled to unit length.
    """
    phi = np.asarray(phi, dtype=float)
    t = np.asarray(times, dtype=float)
    om = np.asarray(omega, dtype=float)
    n = phi.size - 1
    h = np.diff(t)
    a, b, e, f = _theta2_coefficients(np.diff(phi), h, om[:-1], om[1:])
    A = np.zeros((max(n - 1, 0), n + 1))
    if n >= 2:
        k = np.arange(1, n)
        A[k - 1, k - 1] = f[k - 1] / h[k - 1] ** 2
        A[k - 1, k] = e[k - 1] / h[k - 1] ** 2 - a[k] / h[k] ** 2
        A[k - 1, k + 1] = -b[k] / h[k] ** 2
        nrm = np.linalg.norm(A, axis=1, keepdims=True)
        A /= np.where(nrm > 0, nrm, 1.0)
    return A


def _null_space(A: NDArray, rcond: float = 1e-10) -> NDArray:
    """Orthonormal basis (columns) of the null space of ``A``: the right singular vectors of
    the singular values at most ``rcond`` times the largest (those past the rank included)."""
    _, sv, vt = np.linalg.svd(A, full_matrices=True)
    rank = int(np.count_nonzero(sv > rcond * sv.max(initial=0.0)))
    return vt[rank:].T


def nonnegative_least_squares(A: ArrayLike, b: ArrayLike) -> NDArray:
    """``argmin |A x - b|`` over ``x >= 0`` (Lawson and Hanson's active-set algorithm,
    *Solving Least Squares Problems*, 1974, ch. 23): variables enter the passive set by the
    largest gradient component and leave it when an interpolation step reaches zero.

    The residual ``A x - b`` is unique (the projection of ``b`` onto the cone of A's
    columns); ``x`` is where the algorithm stops when A's columns are dependent.  Raises
    :class:`~ratmotion.errors.InterpolationError` if it does not terminate within
    ``3 n`` inner steps (n the number of unknowns), which exact arithmetic rules out.
    """
    A = np.asarray(A, dtype=float)
    b = np.asarray(b, dtype=float)
    n = A.shape[1]
    x = np.zeros(n)
    passive = np.zeros(n, dtype=bool)
    tol = 10.0 * np.finfo(float).eps * max(A.shape) * max(float(np.abs(A).sum(axis=0).max(initial=0.0)), 1.0)
    w = A.T @ (b - A @ x)
    steps = 0
    while (~passive).any() and w[~passive].max() > tol:
        passive[int(np.argmax(np.where(passive, -np.inf, w)))] = True
        while True:
            steps += 1
            if steps > 3 * n + 3:
                raise InterpolationError("nonnegative least squares did not terminate")
            z = np.zeros(n)
            z[passive] = np.linalg.lstsq(A[:, passive], b, rcond=None)[0]
            if z[passive].min() > tol:
                x = z
                break
            back = passive & (z <= tol)
            alpha = float(np.min(x[back] / (x[back] - z[back])))
            x = x + alpha * (z - x)
            passive &= x > tol
            x[~passive] = 0.0
        w = A.T @ (b - A @ x)
    return x


def _least_distance(G: NDArray, hvec: NDArray) -> NDArray | None:
    """``argmin |y|`` over ``G y >= hvec`` (least-distance programming by NNLS, Lawson and
    Hanson ch. 23: ``u = NNLS([G^T; hvec^T], e_last)``, ``y = -r[:-1] / r[-1]`` with the residual
    r), or None if the constraints are infeasible."""
    E = np.vstack([G.T, hvec[None, :]])
    fvec = np.zeros(E.shape[0])
    fvec[-1] = 1.0
    u = nonnegative_least_squares(E, fvec)
    r = E @ u - fvec
    if abs(r[-1]) < 1e-12:
        return None
    return -r[:-1] / r[-1]


def _check_rule(lambda_rule: str) -> str:
    if lambda_rule not in LAMBDA_RULES:
        raise InvalidInputError(
            f"lambda_rule: unknown rule {lambda_rule!r} (valid: {', '.join(map(repr, LAMBDA_RULES))})"
        )
    return lambda_rule


def chart_point(N: ArrayLike) -> NDArray | None:
    """Remark 6's reading of eq. 31: the point of the solution space ``S = span(N)`` (N with
    orthonormal columns, (m+1, l)) in the chart ``lambda_0 = 1`` nearest to the unit point,
    ``min sum_i (lambda_i - 1)^2`` over ``lambda in S, lambda_0 = 1``; None if every point of S
    has ``lambda_0 = 0`` (no chart).

    With ``lambda = N c``, ``c_0 = N^T 1`` and ``n_0 = N[0]`` (so ``lambda_0 = n_0 . c``), the
    objective is ``|c - c_0|^2 + const`` (orthonormal columns), minimised on the hyperplane
    ``n_0 . c = 1`` at ``c = c_0 + (1 - n_0 . c_0) n_0 / |n_0|^2``: in Remark 6's words the foot
    of the perpendicular from the unit point to the affine subspace ``S ∩ {lambda_0 = 1}``.  The
    result is divided by its own ``lambda_0``, which makes ``lambda_0 == 1`` exactly.
    """
    N = np.asarray(N, dtype=float)
    n0 = N[0]
    nn = float(n0 @ n0)
    if nn <= 1e-20:
        return None
    c0 = N.T @ np.ones(N.shape[0])
    c = c0 + (1.0 - n0 @ c0) * n0 / nn
    lam = N @ c
    return lam / lam[0]


def nearest_lambdas(
    A: ArrayLike, margin: float = _LAMBDA_MARGIN, *, rule: str = DEFAULT_LAMBDA_RULE
) -> tuple[NDArray | None, NDArray, str]:
    """The solution of ``A lambda = 0`` nearest to (1, ..., 1) (eqs. 30-31, Remark 6).

    Two readings of eq. 31 (``rule``):

    ``"projection"``
        ``min sum_{i=0..n} (lambda_i - 1)^2`` over the solution space S in R^(n+1): the
        orthogonal projection ``N N^T 1`` of the unit point onto S (N an orthonormal basis).
    ``"chart"``
        Remark 6: in the chart ``lambda_i / lambda_0`` (``lambda_0 = 1``) the foot of the
        perpendicular from the unit point to S (:func:`chart_point`).

    Returns ``(lam, nearest, how)``: ``nearest`` is the rule's point (projection: sign-normalized
    to a positive sum; chart: ``lambda_0 = 1``, or the projection where S has no chart); if it is
    positive (min/max > 1e-6) it is returned as ``lam`` with ``how = "nearest"``.  Otherwise (a
    sign change: Figure 7's loop) ``lam`` is the rule's nearest point with every
    ``lambda_i >= margin`` (least-distance programming solved by NNLS; the chart rule keeps
    ``lambda_0 = 1``), ``how = "constrained"``; if no such point exists ``lam`` is None and
    ``how = "none"``.  Scaling lambda does not change the motion.
    """
    _check_rule(rule)
    A = np.asarray(A, dtype=float)
    m = A.shape[1]
    ones = np.ones(m)
    N = _null_space(A) if A.shape[0] else np.eye(m)
    c0 = N.T @ ones
    lam = N @ c0
    if lam.sum() < 0:
        lam = -lam
    if rule == "chart":
        ch = chart_point(N)
        if ch is None:
            return None, lam, "none"
        lam = ch
    mx = np.abs(lam).max()
    if mx > 0 and lam.min() > 1e-6 * mx:
        return lam, lam, "nearest"
    if rule == "chart":
        # min |c - c0| on n0 . c = 1 with N c >= margin: c = c_ch + Z y with Z an orthonormal
        # basis of n0's complement, |c - c0|^2 = |c_ch - c0|^2 + |y|^2
        n0 = N[0]
        c_ch = c0 + (1.0 - n0 @ c0) * n0 / (n0 @ n0)
        Z = _null_space(n0[None, :])
        G = N @ Z
        y = _least_distance(G, margin - N @ c_ch) if G.shape[1] else None
        if y is None:  # (no freedom left beside the chart point, or infeasible)
            return None, lam, "none"
        sol = N @ (c_ch + Z @ y)
        sol = sol / sol[0]
    else:
        # least distance: min |c - c0| s.t. N c >= margin, with c = c0 + x
        x = _least_distance(N, margin - N @ c0)
        if x is None:
            return None, lam, "none"
        sol = N @ (c0 + x)
    if sol.min() < margin * (1 - 1e-6) or np.abs(A @ sol).max(initial=0.0) > 1e-8 * np.abs(sol).max():
        return None, lam, "none"
    return sol, lam, "constrained"


def _c2_residual(
    phi: NDArray, t: NDArray, om: NDArray, q: NDArray, jacobian: bool = False
) -> NDArray | tuple[NDArray, NDArray, NDArray]:
    """Jumps of (phi/2)'' (per unit time squared) at the inner positions for angular velocities
    ``om`` and ratios ``lambda_{i+1} / lambda_i = exp(q_i)`` (eqs. 27-29 divided by lambda_i).

    With ``jacobian=True`` also returns the derivatives with respect to ``x`` (where the
    velocities are ``om exp(x)``, at x = 0), shape (m-2, m), and to ``q``, shape (m-2, m-1).
    """
    h = np.diff(t)
    s = 0.5 * np.diff(phi)
    sn, ct = np.sin(s), np.cos(s) / np.sin(s)
    a, b, e, f = _theta2_coefficients(np.diff(phi), h, om[:-1], om[1:])
    eq = np.exp(q)
    r = (e[:-1] + f[:-1] / eq[:-1]) / h[:-1] ** 2 - (a[1:] + b[1:] * eq[1:]) / h[1:] ** 2
    if not jacobian:
        return r
    c0, c1 = h * om[:-1] / 4.0, h * om[1:] / 4.0
    da_c0 = 4.0 - 16.0 * c0 * ct
    db_c0, db_c1 = -8.0 * c1 / sn, -8.0 * c0 / sn
    de_c1 = -4.0 + 16.0 * c1 * ct
    df_c0, df_c1 = 8.0 * c1 / sn, 8.0 * c0 / sn
    k = np.arange(r.size)  # residual k sits at inner position k + 1
    L, Rg = k, k + 1  # left and right segment
    hl2, hr2 = h[L] ** 2, h[Rg] ** 2
    Jx = np.zeros((r.size, om.size))
    Jx[k, k] = df_c0[L] / eq[L] * c0[L] / hl2
    Jx[k, k + 1] = (de_c1[L] + df_c1[L] / eq[L]) * c1[L] / hl2 - (
        da_c0[Rg] + db_c0[Rg] * eq[Rg]
    ) * c0[Rg] / hr2
    Jx[k, k + 2] = -db_c1[Rg] * eq[Rg] * c1[Rg] / hr2
    Jq = np.zeros((r.size, q.size))
    Jq[k, k] = -f[L] / eq[L] / hl2
    Jq[k, k + 1] = -b[Rg] * eq[Rg] / hr2
    return r, Jx, Jq


def _min_norm_fixed_point(
    resid: Callable[[NDArray], tuple[NDArray, NDArray]],
    wts: NDArray,
    nf: int,
    max_change: float,
    iterations: int,
) -> NDArray | None:
    """Minimum-norm Gauss-Newton for ``g(z) = 0`` from ``z = 0`` (``resid`` gives ``(g, J)``):
    iterate to the fixed point ``z = W pinv(J W) (J z - g(z))``, i.e. ``g = 0`` and the first-order
    optimality of ``min |z / W|``, so that the result does not depend on the path (frame
    independence).  None if it diverges, does not reach ``|g| <= 1e-12``, or the first ``nf``
    entries (log velocity factors) exceed ``max_change``."""
    z = np.zeros(wts.size)
    g, J = resid(z)
    for _ in range(iterations):
        Jw = J * wts[None, :]
        z_new = wts * np.linalg.lstsq(Jw, Jw @ (z / wts) - g, rcond=None)[0]
        if (
            not np.all(np.isfinite(z_new))
            or np.abs(z_new[:nf]).max(initial=0.0) > 4 * max_change
            or np.abs(z_new[nf:]).max(initial=0.0) > 30
        ):
            return None  # diverging
        step = np.abs(z_new - z).max()
        z = z_new
        g, J = resid(z)
        if step < 1e-14 * (1.0 + np.abs(z).max()) and np.abs(g).max() < 1e-13:
            break
    if np.abs(g).max() > 1e-12 or np.abs(z[:nf]).max(initial=0.0) > max_change:
        return None
    return z


def adjust_velocities(
    phi: ArrayLike,
    times: ArrayLike,
    omega: ArrayLike,
    *,
    max_change: float = float(np.log(8.0)),
    lambda_cost: float = 1.0,
    iterations: int = 40,
) -> tuple[NDArray, NDArray] | None:
    """Joint repair of velocities and lambda when no same-sign lambda exists (beyond the paper).

    Returns ``(sigma, lam)``: factors ``sigma`` (m+1,) that scale the velocity fields and
    positive ``lam`` (m+1,) with ``A(sigma omega) lam = 0`` (eqs. 27-29), or None.

    Why: ``(phi/2)''`` at a segment end depends on ``lambda_{i+1} / lambda_i`` only at third
    order in the step, so C2 by lambda alone can need O(1) ratio changes that compound along the
    chain into sign changes, while changing the angular velocities needs relative changes of
    the order of the squared step.  With ``lambda_{i+1} / lambda_i = exp(q_i)`` (positive by
    construction) and ``sigma = exp(x)`` (positive, so every sign and eqs. 18 and 24 are kept),
    minimum-norm Gauss-Newton steps from ``x = q = 0`` solve the C2 equations, to first order
    minimising ``sum x_i^2 + sum (q_i / lambda_cost)^2``; ``|x_i| <= max_change``.  Velocities that
    are zero (inflection positions) stay zero.
    """
    phi = np.asarray(phi, dtype=float)
    t = np.asarray(times, dtype=float)
    om = np.asarray(omega, dtype=float)
    m = om.size
    if m < 3:
        return np.ones(m), np.ones(m)
    free = np.flatnonzero(om != 0.0)
    nf, nq = free.size, m - 1
    h = np.diff(t)
    a, b, e, f = _theta2_coefficients(np.diff(phi), h, om[:-1], om[1:])
    scale = (np.abs(e[:-1]) + np.abs(f[:-1])) / h[:-1] ** 2 + (np.abs(a[1:]) + np.abs(b[1:])) / h[1:] ** 2
    scale = np.where(scale > 0, scale, 1.0)
    wts = np.concatenate([np.ones(nf), np.full(nq, lambda_cost)])

    def resid(z: NDArray) -> tuple[NDArray, NDArray]:
        x = np.zeros(m)
        x[free] = z[:nf]
        r, jx, jq = _c2_residual(phi, t, om * np.exp(x), z[nf:], jacobian=True)
        return r / scale, np.concatenate([jx[:, free], jq], axis=1) / scale[:, None]

    z = _min_norm_fixed_point(resid, wts, nf, max_change, iterations)
    if z is None:
        return None
    sigma = np.ones(m)
    sigma[free] = np.exp(z[:nf])
    lam = np.exp(np.concatenate([[0.0], np.cumsum(z[nf:])]))
    return sigma, lam / lam.max()


# ---------------------------------------------------------------------------------------------
# step 4: rotation and weights (eqs. 16, 21, 32)
# ---------------------------------------------------------------------------------------------
def rotation_quadratics(phi: ArrayLike, times: ArrayLike, omega: ArrayLike, lam: ArrayLike) -> NDArray:
    """Bezier points ``(R0, R1, R2)`` of ``r = (r0, r1)`` per segment, shape ``(n, 3, 2)``
    (eqs. 16, 21: ``tan(phi/2) = r1 / r0``, weight ``r0^2 + r1^2``).

    ``R0 = lambda_i v_i``, ``R2 = lambda_{i+1} v_{i+1}`` and R1 solves
    ``cross(v_i, R1) = lambda_i h_i phi'_i / 4``, ``cross(v_{i+1}, R1) = -lambda_{i+1} h_i phi'_{i+1} / 4``.
    """
    phi = np.asarray(phi, dtype=float)
    t = np.asarray(times, dtype=float)
    om = np.asarray(omega, dtype=float)
    lam = np.asarray(lam, dtype=float)
    v = half_angle_directions(phi)
    h = np.diff(t)
    s = 0.5 * np.diff(phi)
    L0, L1 = lam[:-1], lam[1:]
    beta = L0 * h * om[:-1] / 4.0
    alpha = (L0 * h * om[:-1] * np.cos(s) + L1 * h * om[1:]) / (4.0 * np.sin(s))
    v0 = v[:-1]
    v0p = np.stack([-v0[:, 1], v0[:, 0]], axis=-1)
    R1 = alpha[:, None] * v0 + beta[:, None] * v0p
    return np.stack([L0[:, None] * v0, R1, L1[:, None] * v[1:]], axis=1)


def rotation_coefficients(R: ArrayLike) -> tuple[NDArray, NDArray, NDArray]:
    """Degree-4 Bernstein coefficients ``(W, S, C)`` (each (n, 5)) of ``w = r0^2 + r1^2``
    (the weights, eq. 32), ``w sin phi = 2 r0 r1`` and ``w cos phi = r0^2 - r1^2`` (eq. 16).

    In closed form ``w_1 = h lambda_i (lambda_i phi'_i cos(Dphi/2) + lambda_{i+1} phi'_{i+1}) /
    (4 sin(Dphi/2))``: positive when the end velocities have the sign of Dphi (not both zero).
    """
    R = np.asarray(R, dtype=float)
    r0, r1 = R[..., 0], R[..., 1]
    p00, p11, p01 = bernstein_product(r0, r0), bernstein_product(r1, r1), bernstein_product(r0, r1)
    return p00 + p11, 2.0 * p01, p00 - p11


# ---------------------------------------------------------------------------------------------
# step 5: translation part (eqs. 33-35)
# ---------------------------------------------------------------------------------------------
def _known_second_derivative(
    W: NDArray, end: int, P_end: NDArray, P_next: NDArray, u: NDArray, du: NDArray, h: NDArray
) -> NDArray:
    """u''(0) (``end = 0``) or u''(1) (``end = 4``), local parameter, of each segment without
    the ``12 P2 / W_end`` term (eq. 34): with ``P_end, P_next = P0, P1`` (or ``P4, P3``),
    ``(12 (P_end - 2 P_next) - 12 (2nd difference of W at the end) u - 8 (W1 - W0) h u') / W0``
    (``W4 - W3`` at the end)."""
    lo, a = (0, 0) if end == 0 else (2, 3)
    return (
        12.0 * (P_end - 2.0 * P_next)
        - 12.0 * (W[:, lo] - 2.0 * W[:, lo + 1] + W[:, lo + 2])[:, None] * u
        - 8.0 * (W[:, a + 1] - W[:, a])[:, None] * h[:, None] * du
    ) / W[:, end : end + 1]


def translation_points(
    xy: ArrayLike,
    dxy: ArrayLike,
    times: ArrayLike,
    W: ArrayLike,
    free: str | NDArray = "midpoints",
) -> NDArray:
    """Homogeneous Bezier points ``P_k = w_k (e1, e2)_k`` of the reference point's trajectory,
    shape ``(n, 5, 2)``.

    The outer points follow from positions and velocities (eq. 33):
    ``P0 = w0 u_i``, ``P1 = w1 u_i + w0 h u'_i / 4``, ``P3 = w3 u_{i+1} - w4 h u'_{i+1} / 4``,
    ``P4 = w4 u_{i+1}`` (homogeneous, so ``w1 = 0`` is allowed).  C2 continuity of u = N / W
    at the inner positions (eq. 34) fixes ``12 P_{i,2} / h_i^2 = g_0 + D_i`` with a cumulative
    sum D_i and one free vector g_0 (the free inner point of the first segment).

    ``free = "midpoints"`` chooses it by eq. 35 as read here: minimise
    ``sum_i |e_{i,2} - (u_i + u_{i+1}) / 2|^2`` over the (e1, e2) part of the middle Bezier points
    (:func:`free_point_midpoints`); an array gives the target acceleration u''(t_0) (2,)
    (the Bessel-like end condition, :func:`free_point_bessel`).
    """
    u = np.asarray(xy, dtype=float)
    du = np.asarray(dxy, dtype=float)
    t = np.asarray(times, dtype=float)
    W = np.asarray(W, dtype=float)
    h = np.diff(t)
    u0, u1, du0, du1 = u[:-1], u[1:], du[:-1], du[1:]
    P0 = W[:, 0:1] * u0
    P1 = W[:, 1:2] * u0 + W[:, 0:1] * h[:, None] * du0 / 4.0
    P3 = W[:, 3:4] * u1 - W[:, 4:5] * h[:, None] * du1 / 4.0
    P4 = W[:, 4:5] * u1
    Ks = _known_second_derivative(W, 0, P0, P1, u0, du0, h)
    Ke = _known_second_derivative(W, 4, P4, P3, u1, du1, h)
    # C2 at inner position i: 12 P_{i-1,2}/(W_{i-1,4} h_{i-1}^2) + Ke_{i-1}/h_{i-1}^2
    #                       = 12 P_{i,2}/(W_{i,0} h_i^2)       + Ks_i/h_i^2
    delta = Ke[:-1] / h[:-1, None] ** 2 - Ks[1:] / h[1:, None] ** 2  # (n-1, 2)
    D = np.concatenate([np.zeros((1, 2)), np.cumsum(delta * W[1:, 0:1], axis=0)], axis=0)
    # with g_i = 12 P_{i,2} / h_i^2 = W_{i,0} q_i, and W_{i,0} = W_{i-1,4}: g_i = g_0 + D_i
    if isinstance(free, str):
        if free != "midpoints":
            raise InvalidInputError(f"free: expected 'midpoints' or an acceleration (2,), got {free!r}")
        g0 = free_point_midpoints(u, h, W, D)
    else:
        acc = np.asarray(free, dtype=float)
        # u''(0) in local parameter = 12 P2 / W0 + Ks_0 = h_0^2 acc
        P02 = (h[0] ** 2 * acc - Ks[0]) * W[0, 0] / 12.0
        g0 = 12.0 * P02 / h[0] ** 2
    P2 = (g0[None, :] + D) * h[:, None] ** 2 / 12.0
    return np.stack([P0, P1, P2, P3, P4], axis=1)


def free_point_midpoints(u: NDArray, h: NDArray, W: NDArray, D: NDArray) -> NDArray:
    """The free vector g_0 of :func:`translation_points` by eq. 35 (the reading stated there):
    least squares ``min sum_i |c_i (g_0 + D_i) - m_i|^2`` with ``c_i = h_i^2 / (12 w_{i,2})`` and
    midpoints ``m_i``.  Depends on the moving frame (as the paper says), not on the fixed one."""
    m = 0.5 * (u[:-1] + u[1:])
    c = h**2 / (12.0 * W[:, 2])
    return np.sum(c[:, None] * (m - c[:, None] * D), axis=0) / np.sum(c * c)


def free_point_bessel(
    quartic: RationalQuartic,
    poses5: NDArray,
    t0: float,
    omega0: float,
    phi0: float,
    phi_dd0: float,
) -> NDArray:
    """Target acceleration u''(t_0) of the reference point from the Bessel-like end condition.

    The quartic through the first five positions gives an acceleration field
    ``a_Q(p) = u''_Q + R''_Q p`` at t_0; the scheme's rotation has its own phi''(t_0), so the
    two fields cannot agree everywhere.  They are made to agree at the body point p* that moves
    least over the five positions (``min sum_j |D_j p - mean_k D_k p|^2``), which is defined
    independently of both frames; hence ``u''_S = a_Q(p*) - R''_S p*`` with
    ``R''_S = phi'' J R - phi'^2 R``.
    """
    pstar = least_moving_point(poses5)
    uq, Rq = quartic.acceleration_field(t0)
    R0 = np.array([[np.cos(phi0), -np.sin(phi0)], [np.sin(phi0), np.cos(phi0)]])
    Rs = phi_dd0 * _J @ R0 - omega0**2 * R0
    return uq + Rq @ pstar - Rs @ pstar


# ---------------------------------------------------------------------------------------------
# closed (periodic) position sequences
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


def periodic_cubic(x: ArrayLike, y: ArrayLike) -> PiecewiseCubic:
    """The C2 cubic spline through ``(x_i, y_i)``, i = 0..n, with periodic derivatives: the
    first and second derivatives at ``x_n`` equal those at ``x_0``.  ``y_n - y_0`` may be any
    constant (an angle that gains ``2 pi k`` over the period), which adds no condition: only
    differences of y enter.

    The slopes ``s_i`` (``s_n = s_0``) solve the periodic tridiagonal system of C2 continuity at
    every node, indices mod n,

        dx_i s_{i-1} + 2 (dx_{i-1} + dx_i) s_i + dx_{i-1} s_{i+1}
            = 3 (dx_i m_{i-1} + dx_{i-1} m_i),        m_i = (y_{i+1} - y_i) / dx_i,

    (the not-a-knot rows of :func:`not_a_knot_cubic` become the cyclic row of node 0); each
    piece is the cubic Hermite interpolant of its end values and slopes.
    """
    xx = np.asarray(x, dtype=float)
    yy = np.asarray(y, dtype=float)
    n = xx.size - 1
    if xx.ndim != 1 or n < 1 or yy.shape[:1] != (n + 1,):
        raise InvalidInputError(f"times: need matching rows, got {xx.shape} and {yy.shape}")
    dx = np.diff(xx)
    if not (dx > 0).all():
        raise InvalidInputError("times: must be strictly increasing")
    dxr = dx.reshape((-1,) + (1,) * (yy.ndim - 1))
    slope = np.diff(yy, axis=0) / dxr
    i = np.arange(n)
    im, ip = (i - 1) % n, (i + 1) % n
    A = np.zeros((n, n))
    np.add.at(A, (i, im), dx)
    np.add.at(A, (i, i), 2.0 * (dx[im] + dx))
    np.add.at(A, (i, ip), dx[im])
    b = 3.0 * (dxr * slope[im] + dxr[im] * slope)
    s = np.linalg.solve(A, b.reshape(n, -1)).reshape((n,) + yy.shape[1:])
    s = np.concatenate([s, s[:1]])
    tt = (s[:-1] + s[1:] - 2.0 * slope) / dxr
    c = np.empty((4, n) + yy.shape[1:])
    c[0] = tt / dxr
    c[1] = (slope - s[:-1]) / dxr - tt
    c[2] = s[:-1]
    c[3] = yy[:-1]
    return PiecewiseCubic(readonly_array(xx), readonly_array(c))


def estimate_periodic_spline(poses: ArrayLike, times: ArrayLike) -> SplineEstimator:
    """Eq. 23 for a closed sequence: the periodic C2 cubic spline through ``(x_i, y_i, phi_i)``
    (:func:`periodic_cubic`); its velocities at ``t_0`` and ``t_n`` agree."""
    return SplineEstimator(periodic_cubic(np.asarray(times, dtype=float), np.asarray(poses, dtype=float)))


def closed_lambda_system(phi: ArrayLike, times: ArrayLike, omega: ArrayLike) -> tuple[NDArray, NDArray]:
    """C2 continuity of phi for a closed motion: ``(A, Q)``.

    ``A`` (n-1, n+1) is :func:`lambda_system` (eqs. 27-29) at the inner positions 1..n-1, with
    ``lambda_i^+ = lambda_i^- = lambda_i`` there.  At the seam (position n = position 0) the
    end factor ``lambda_n = lambda_n^-`` of the last segment and the start factor
    ``lambda_0 = lambda_0^+`` of the first are independent (Wagner assumes ``lambda^+ =
    lambda^-`` only for motions that are not closed), and C2 there reads

        lambda_0 (e_{n-1} lambda_n + f_{n-1} lambda_{n-1}) / h_{n-1}^2
            = lambda_n (a_0 lambda_0 + b_0 lambda_1) / h_0^2,

    the quadratic form ``lambda^T Q lambda = 0`` with symmetric ``Q`` (n+1, n+1), scaled to unit
    norm.  (Equal seam factors would make the system n periodic tridiagonal rows for n
    unknowns, in general of full rank: only lambda = 0.)
    """
    phi = np.asarray(phi, dtype=float)
    t = np.asarray(times, dtype=float)
    om = np.asarray(omega, dtype=float)
    n = phi.size - 1
    h = np.diff(t)
    a, b, e, f = _theta2_coefficients(np.diff(phi), h, om[:-1], om[1:])
    A = lambda_system(phi, t, om)
    l1 = np.zeros(n + 1)
    l1[n] += e[-1] / h[-1] ** 2
    l1[n - 1] += f[-1] / h[-1] ** 2
    l2 = np.zeros(n + 1)
    l2[0] += a[0] / h[0] ** 2
    l2[1] += b[0] / h[0] ** 2
    Qr = np.outer(np.eye(n + 1)[0], l1) - np.outer(np.eye(n + 1)[n], l2)
    Q = 0.5 * (Qr + Qr.T)
    nrm = np.linalg.norm(Q)
    return A, Q / (nrm if nrm > 0 else 1.0)


def _closed_second_derivatives(
    u: NDArray, du: NDArray, h: NDArray, W: NDArray, P2: NDArray
) -> tuple[NDArray, NDArray]:
    """``u''`` (per unit time squared) at the start and at the end of each segment of a closed
    motion, each (n, c), for positions ``u`` (n+1, c), velocities ``du`` (n, c) (position n is
    position 0) and middle points ``P2`` (n, c); affine in (du, P2) (eq. 34)."""
    u0, u1 = u[:-1], u[1:]
    du0, du1 = du, np.roll(du, -1, axis=0)
    w = [W[:, k : k + 1] for k in range(5)]
    P0 = w[0] * u0
    P1 = w[1] * u0 + w[0] * h[:, None] * du0 / 4.0
    P3 = w[3] * u1 - w[4] * h[:, None] * du1 / 4.0
    P4 = w[4] * u1
    Ks = _known_second_derivative(W, 0, P0, P1, u0, du0, h)
    Ke = _known_second_derivative(W, 4, P4, P3, u1, du1, h)
    return (12.0 * P2 / w[0] + Ks) / h[:, None] ** 2, (12.0 * P2 / w[4] + Ke) / h[:, None] ** 2


def closed_translation_points(
    xy: ArrayLike, dxy: ArrayLike, ddxy: ArrayLike, times: ArrayLike, W: ArrayLike
) -> tuple[NDArray, NDArray]:
    """The translation part of a closed motion: ``(points (n, 5, 2), velocities (n+1, 2))``
    from positions ``xy``, estimated velocities ``dxy`` and accelerations ``ddxy`` (each
    (n+1, 2), the last row the first position's) of the reference point.

    Why eqs. 34-35 change.  In :func:`translation_points` C2 at the n-1 inner positions gives
    ``g_i = g_0 + D_i`` (``g_i = 12 P_{i,2} / h_i^2``) with g_0 free for eq. 35.  A closed motion
    adds C2 at the seam,

        g_0 (1 / w_{n-1,4} - 1 / w_{0,0}) = Ks_0 / h_0^2 - Ke_{n-1} / h_{n-1}^2 - D_{n-1} / w_{n-1,4}

    (Ks, Ke the known parts of u'' at the segment ends, eq. 34): with the velocities fixed no
    free point is left, and g_0 grows without bound as the seam weights ``lambda_n^2`` and
    ``lambda_0^2`` approach each other (equal ones leave the n equations of rank n - 1).  On 100
    random smooth closed motions of a triangle (about 8 across, 6-11 positions) that exact
    solution was useless: median largest vertex error 2.6, control positions up to 4e4 times
    the data's size away.  So the velocities become unknowns too, ``u'_i + delta_i``
    (periodic), and the middle points are chosen by the estimate's accelerations ``a_i`` (the
    second derivatives of the periodic spline of eq. 23, which gave the velocities):

        min  sum_i (h_i^2 / 12)^2 (|u''_i(t_i) - a_i|^2 + |u''_i(t_{i+1}) - a_{i+1}|^2)
             + sum_i ((h_{i-1}^2 + h_i^2) / 16) |delta_i|^2

    subject to C2 of u at every position (per coordinate n linear equations in the n middle
    points and the n velocity changes).  Both terms are distances of Bezier points
    (``h^2 u'' / 12`` moves ``P_2 / w``, ``h delta / 4`` moves ``P_1 / w_0`` and ``P_3 / w_4``),
    so the choice does not depend on the fixed frame.  Solved per coordinate by the KKT system of
    the equality-constrained least squares problem, then refined onto the constraints.  On the
    same motions: median position error 0.15 with 6-11 positions (0.007 with 13-18), where
    eq. 35's midpoint criterion in place of the accelerations gave 0.74 (0.20).

    Raises
    ------
    InterpolationError
        If the constraints cannot be met (a singular system; not seen in practice).
    """
    u = np.asarray(xy, dtype=float)
    du_est = np.asarray(dxy, dtype=float)[:-1]
    acc = np.asarray(ddxy, dtype=float)
    t = np.asarray(times, dtype=float)
    W = np.asarray(W, dtype=float)
    h = np.diff(t)
    n = h.size
    s0, e0 = _closed_second_derivatives(u, du_est, h, W, np.zeros((n, 2)))
    # the linear part, the same for both coordinates (they do not mix): one column per
    # unknown of one coordinate, z = (P2_0..P2_{n-1}, delta_0..delta_{n-1})
    eye = np.eye(2 * n)
    sL, eL = _closed_second_derivatives(np.zeros((n + 1, 2 * n)), eye[n:].copy(), h, W, eye[:n].copy())
    J = np.roll(eL, 1, axis=0) - sL  # jumps u''(t_p^-) - u''(t_p^+) at positions p = 0..n-1
    j0 = np.roll(e0, 1, axis=0) - s0
    c = (h**2 / 12.0)[:, None]
    hv = np.sqrt((np.roll(h, 1) ** 2 + h**2) / 16.0)
    A = np.vstack([c * sL, c * eL, np.concatenate([np.zeros((n, n)), np.diag(hv)], axis=1)])
    b = np.vstack([c * (acc[:-1] - s0), c * (acc[1:] - e0), np.zeros((n, 2))])
    KKT = np.zeros((3 * n, 3 * n))
    KKT[: 2 * n, : 2 * n] = A.T @ A
    KKT[: 2 * n, 2 * n :] = J.T
    KKT[2 * n :, : 2 * n] = J
    z = np.linalg.lstsq(KKT, np.vstack([A.T @ b, -j0]), rcond=None)[0][: 2 * n]
    for _ in range(2):  # refine onto the constraints (minimum-norm corrections)
        z = z - np.linalg.lstsq(J, J @ z + j0, rcond=None)[0]
    P2, du = z[:n], du_est + z[n:]
    start, end = _closed_second_derivatives(u, du, h, W, P2)
    jump = np.roll(end, 1, axis=0) - start
    size = np.abs(j0).max() + np.abs(J).max() * (np.abs(z).max() + 1.0)
    if not np.all(np.isfinite(z)) or np.abs(jump).max() > 1e-10 * size:
        raise InterpolationError("closed: the C2 conditions of the translation cannot be met")
    w = [W[:, k : k + 1] for k in range(5)]
    du1 = np.roll(du, -1, axis=0)
    P0 = w[0] * u[:-1]
    P1 = w[1] * u[:-1] + w[0] * h[:, None] * du / 4.0
    P3 = w[3] * u[1:] - w[4] * h[:, None] * du1 / 4.0
    P4 = w[4] * u[1:]
    return np.stack([P0, P1, P2, P3, P4], axis=1), np.concatenate([du, du[:1]])


def _rule_distance(lam: NDArray, rule: str) -> float:
    """Eq. 31's distance of the ray through ``lam`` from the unit point, by ``rule``."""
    if rule == "chart":
        return float(np.sum((lam / lam[0] - 1.0) ** 2))
    return float(lam.size - lam.sum() ** 2 / (lam @ lam))


def closed_lambdas(
    A: ArrayLike, Q: ArrayLike, *, rule: str = DEFAULT_LAMBDA_RULE
) -> tuple[NDArray | None, tuple[NDArray, ...], str]:
    """The factors of a closed motion: solutions of ``A lambda = 0``, ``lambda^T Q lambda = 0``
    (:func:`closed_lambda_system`) nearest to (1, ..., 1) by eq. 31.

    In general S = null(A) is a plane (n-1 independent rows, n+1 unknowns) and the seam
    condition a quadratic form on it, ``c^T K c = 0`` with ``K = N^T Q N``: two lines
    (eigenvalues of K of opposite signs), one, or none.  The closed problem has no continuum of
    solutions left to minimise over; eq. 31 chooses among the lines, each sign-normalized, the
    one nearest to the unit point by ``rule`` (:func:`nearest_lambdas`): ``"projection"``
    ``n + 1 - (1 . lambda)^2 / |lambda|^2``, ``"chart"`` ``sum (lambda_i / lambda_0 - 1)^2``.
    Only same-sign solutions (no loop, Figure 7) with ``max / min`` below 1000 count.

    Returns ``(lam, candidates, how)``: the chosen lambda (``lambda_0 = 1`` for the chart rule,
    else unit sum of squares) or None, every valid candidate in order of distance, and
    ``how``: ``"nearest"``, ``"free"`` (K vanishes: every point of S closes, chosen as in the open
    case) or ``"none"`` (no real or no same-sign solution, or S of dimension above 2).
    """
    _check_rule(rule)
    A = np.asarray(A, dtype=float)
    Q = np.asarray(Q, dtype=float)
    m = Q.shape[0]
    N = _null_space(A) if A.shape[0] else np.eye(m)
    K = N.T @ Q @ N
    if np.abs(K).max(initial=0.0) <= 1e-13:
        lam, _, how = nearest_lambdas(A, rule=rule)
        return lam, (() if lam is None else (lam,)), ("free" if how == "nearest" else "none")
    if N.shape[1] != 2:
        return None, (), "none"
    mu, V = np.linalg.eigh(0.5 * (K + K.T))
    tol = 1e-12 * np.abs(mu).max()
    if mu[0] > tol or mu[1] < -tol:  # definite: no real solution
        return None, (), "none"
    a0, a1 = np.sqrt(max(-mu[0], 0.0)), np.sqrt(max(mu[1], 0.0))
    # mu0 y0^2 + mu1 y1^2 = 0: y = (a1, +-a0)
    cands = []
    for sgn in (1.0, -1.0):
        lam = N @ (V @ np.array([a1, sgn * a0]))
        lam = lam if lam.sum() >= 0 else -lam
        mx = np.abs(lam).max()
        if mx == 0 or lam.min() <= 1e-6 * mx or mx > _NEAREST_SPREAD * lam.min():
            continue
        lam = lam / lam[0] if rule == "chart" else lam / np.linalg.norm(lam)
        cands.append(lam)
    cands.sort(key=lambda v: _rule_distance(v, rule))
    if not cands:
        return None, (), "none"
    return cands[0], tuple(cands), "nearest"


def _c2_residual_closed(
    phi: NDArray, t: NDArray, om: NDArray, q: NDArray
) -> tuple[NDArray, NDArray, NDArray]:
    """Jumps of (phi/2)'' at the n positions of a closed motion (the seam included) for
    velocities ``om`` (n,) (position n is position 0) and ratios ``lambda_{i+1}^- / lambda_i^+ =
    exp(q_i)`` (n,), with the derivatives with respect to the log velocity factors (n, n) and
    to q (n, n); cf. :func:`_c2_residual`."""
    n = q.size
    h = np.diff(t)
    s = 0.5 * np.diff(phi)
    sn, ct = np.sin(s), np.cos(s) / np.sin(s)
    seg = np.arange(n)
    vs, ve = seg, (seg + 1) % n  # velocity index at each segment's start and end
    a, b, e, f = _theta2_coefficients(np.diff(phi), h, om[vs], om[ve])
    eq = np.exp(q)
    L, R = (seg - 1) % n, seg  # junction p: left and right segment
    hl2, hr2 = h[L] ** 2, h[R] ** 2
    r = (e[L] + f[L] / eq[L]) / hl2 - (a[R] + b[R] * eq[R]) / hr2
    c0, c1 = h * om[vs] / 4.0, h * om[ve] / 4.0
    da_c0 = 4.0 - 16.0 * c0 * ct
    db_c0, db_c1 = -8.0 * c1 / sn, -8.0 * c0 / sn
    de_c1 = -4.0 + 16.0 * c1 * ct
    df_c0, df_c1 = 8.0 * c1 / sn, 8.0 * c0 / sn
    p = seg
    Jx = np.zeros((n, n))
    np.add.at(Jx, (p, vs[L]), df_c0[L] / eq[L] * c0[L] / hl2)
    np.add.at(Jx, (p, ve[L]), (de_c1[L] + df_c1[L] / eq[L]) * c1[L] / hl2)
    np.add.at(Jx, (p, vs[R]), -(da_c0[R] + db_c0[R] * eq[R]) * c0[R] / hr2)
    np.add.at(Jx, (p, ve[R]), -db_c1[R] * eq[R] * c1[R] / hr2)
    Jq = np.zeros((n, n))
    np.add.at(Jq, (p, L), -f[L] / eq[L] / hl2)
    np.add.at(Jq, (p, R), -b[R] * eq[R] / hr2)
    return r, Jx, Jq


def adjust_velocities_closed(
    phi: ArrayLike,
    times: ArrayLike,
    omega: ArrayLike,
    *,
    max_change: float = float(np.log(8.0)),
    lambda_cost: float = 1.0,
    iterations: int = 40,
) -> tuple[NDArray, NDArray] | None:
    """:func:`adjust_velocities` for a closed motion: ``(sigma, lam)`` with periodic factors
    (``sigma_n = sigma_0``) and positive ``lam`` (n+1,) (``lambda_0 = 1``, ``lambda_n`` the seam's
    end factor) that make phi C2 at every position, the seam included, or None.

    The unknowns are the n log velocity factors and the n log ratios ``q_i``; the n C2 equations
    (:func:`_c2_residual_closed`) are solved by the same minimum-norm Gauss-Newton iteration.
    """
    phi = np.asarray(phi, dtype=float)
    t = np.asarray(times, dtype=float)
    om = np.asarray(omega, dtype=float)[:-1]
    n = om.size
    free = np.flatnonzero(om != 0.0)
    nf = free.size
    h = np.diff(t)
    seg = np.arange(n)
    a, b, e, f = _theta2_coefficients(np.diff(phi), h, om, om[(seg + 1) % n])
    L = (seg - 1) % n
    scale = (np.abs(e[L]) + np.abs(f[L])) / h[L] ** 2 + (np.abs(a) + np.abs(b)) / h**2
    scale = np.where(scale > 0, scale, 1.0)
    wts = np.concatenate([np.ones(nf), np.full(n, lambda_cost)])

    def resid(z: NDArray) -> tuple[NDArray, NDArray]:
        x = np.zeros(n)
        x[free] = z[:nf]
        r, jx, jq = _c2_residual_closed(phi, t, om * np.exp(x), z[nf:])
        return r / scale, np.concatenate([jx[:, free], jq], axis=1) / scale[:, None]

    z = _min_norm_fixed_point(resid, wts, nf, max_change, iterations)
    if z is None:
        return None
    sigma = np.ones(n + 1)
    sigma[free] = np.exp(z[:nf])
    sigma[n] = sigma[0]
    lam = np.exp(np.concatenate([[0.0], np.cumsum(z[nf:])]))
    return sigma, lam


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


def least_moving_point(poses: ArrayLike) -> NDArray:
    """The body point p that moves least over the positions: ``min sum_j |D_j p - mean_k D_k p|^2``.

    Defined independently of both frames (it is the same material point whichever frames the
    positions are given in).  Needs two different angles.
    """
    p = np.asarray(poses, dtype=float)
    c, s = np.cos(p[:, 2]), np.sin(p[:, 2])
    R = np.stack([np.stack([c, -s], -1), np.stack([s, c], -1)], -2)
    dR = R - R.mean(axis=0)
    du = p[:, :2] - p[:, :2].mean(axis=0)
    H = np.einsum("jki,jkl->il", dR, dR)
    g = np.einsum("jki,jk->i", dR, du)
    return -np.linalg.solve(H, g)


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
