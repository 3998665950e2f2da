"""Velocity estimation for Wagner's quartic scheme (Wagner 1995, eqs. 21-23, Remark 5).

Step 1 of :mod:`ratmotion.motions.quartic`: velocity fields ``(x', y', phi')`` at the given
positions, as an :class:`Estimator` that also yields positions to insert (its poses and the
zeros of its angular velocity, used by :mod:`ratmotion.motions.quartic_insert`).

* :func:`estimate_spline` -- eq. 23: the C2 cubic spline through ``(x_i, y_i, phi_i)``
  (:func:`not_a_knot_cubic`, a :class:`PiecewiseCubic`), as a :class:`SplineEstimator`;
  independent of the fixed frame only.
* :func:`estimate_quartics` -- Remark 5: the velocity fields of the rational quartics
  (:class:`RationalQuartic`, eq. 21: ``tan(phi/2) = r1 / r0``) through five neighbouring positions
  (:func:`rational_quartic_through`), as a :class:`QuarticEstimator`; independent of both frames.
* :func:`estimate_periodic_spline` -- eq. 23 for a closed sequence: the periodic C2 cubic spline
  (:func:`periodic_cubic`).

Also :func:`half_angle_directions`, the directions ``(cos(phi/2), sin(phi/2))`` of the
projection lines (eq. 21) that the rotation part shares.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property
from typing import Protocol, runtime_checkable

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ratmotion.errors import InterpolationError, InvalidInputError
from ratmotion.motions.rational import readonly_array, sorted_unique

__all__ = [
    "Estimator",
    "PiecewiseCubic",
    "not_a_knot_cubic",
    "periodic_cubic",
    "SplineEstimator",
    "estimate_spline",
    "estimate_periodic_spline",
    "RationalQuartic",
    "rational_quartic_through",
    "QuarticEstimator",
    "estimate_quartics",
    "half_angle_directions",
]


def _cross(a: NDArray, b: NDArray) -> NDArray:
    """``a0 b1 - a1 b0`` over the last axis."""
    return a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]


def half_angle_directions(phi: ArrayLike) -> NDArray:
    """Unit vectors ``v = (cos(phi/2), sin(phi/2))`` of the projection lines (eq. 21), ``(..., 2)``."""
    h = 0.5 * np.asarray(phi, dtype=float)
    return np.stack([np.cos(h), np.sin(h)], axis=-1)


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
# closed (periodic) position sequences: eq. 23 with a periodic spline
# ---------------------------------------------------------------------------------------------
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
