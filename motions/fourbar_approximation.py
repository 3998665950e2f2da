"""Problem 1 of §5 (ASME 1998): a spherical four-bar's coupler motion approximated by a NURBS
motion, with a certified bound of the error.

:func:`approximate_fourbar` fits a C2 cubic quaternion B-spline (eq. 13) to a coupler loop of a
:class:`~ratmotion.motions.fourbar.SphericalFourBar` (position analysis, parameterised by
image-space arc length), doubling the spans until a requested image-space error is met
(:class:`FourBarApproximation`).  :func:`approximation_bound` certifies the error over every
parameter, not only at the checks (:class:`ApproximationBound`): the paper's error estimate by
the convex hull and subdivision of the B-spline quaternion curve (Bezier spans split by de
Casteljau, the degree-6 rational Bezier motion of eq. 11 for body points), against the linkage
side's speed and acceleration bounds (:func:`coupler_speed_bound`,
:func:`coupler_acceleration_bound`), by branch and bound.  The approximation and its bound live
together because each needs the other (the result carries its bound, the bound reads the
result).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.interpolate import make_interp_spline

from ratmotion.errors import InterpolationError, InvalidInputError
from .bspline import de_casteljau_split
from .fourbar import _TWO_PI, Loop, SphericalFourBar, _loop_closure, _ro, image_distance
from .fourbar_fit import _cross, _unit
from .quaternion import align_signs, bezier_motion_matrices, quat_conjugate, quat_multiply, quaternion_to_matrix
from .spatial import SphericalMotion
from .tolerances import EPS, rounding_margin

__all__ = [
    "BOUND_REL_GAP",
    "BOUND_MAX_DEPTH",
    "BOUND_MAX_INTERVALS",
    "BOUND_METRICS",
    "FourBarApproximation",
    "approximate_fourbar",
    "ApproximationBound",
    "coupler_speed_bound",
    "coupler_acceleration_bound",
    "approximation_bound",
]


# ------------------------------------------------------------------------------------------------
# The approximation: a C2 cubic quaternion B-spline through the coupler loop


#: Refinement of :func:`approximation_bound` stops where every interval's upper bound is within
#: this relative gap of the largest distance found.
BOUND_REL_GAP = 0.05
#: Deepest bisection of a Bezier span in :func:`approximation_bound`.
BOUND_MAX_DEPTH = 40
#: Largest number of intervals refined at once by :func:`approximation_bound`.
BOUND_MAX_INTERVALS = 1 << 18
#: The metrics of :func:`approximation_bound`.
BOUND_METRICS: tuple[str, ...] = ("image", "points", "radius")


@dataclass(frozen=True, eq=False)
class FourBarApproximation:
    """Problem 1 result: ``motion`` (a spherical motion of a C2 cubic quaternion B-spline,
    parameter ``t`` in ``[0, L]``, ``L`` the image-space length of the loop) approximates loop
    ``loop`` of ``linkage``.  The coupler position matched with ``motion(t)`` is the loop position
    at ``u = loop_parameter(t)`` (piecewise linear through ``table_t``, ``table_u``: ``t`` is
    the arc length of the sampled loop).  ``error_rad``: max image-space distance between the
    two over ``check_points`` parameters (a sampled figure); ``segments``: number of spline
    spans.  ``bound``: the certified image-space bound of :func:`approximation_bound` (over
    every parameter, not only the checks), ``error_bound_rad`` its upper value
    (``error_rad <= error_bound_rad``); ``point_bound``: the bound for the body points or the
    radius asked for (None otherwise)."""

    linkage: SphericalFourBar
    loop: Loop
    motion: SphericalMotion
    error_rad: float
    tolerance_rad: float
    segments: int
    check_points: int
    table_t: NDArray
    table_u: NDArray
    bound: ApproximationBound | None = None
    point_bound: ApproximationBound | None = None

    @property
    def error_bound_rad(self) -> float:
        """The certified upper bound of the image-space error (radians), NaN if not computed."""
        return float("nan") if self.bound is None else self.bound.upper

    def loop_parameter(self, t: ArrayLike) -> NDArray:
        """Loop parameter ``u`` matched with motion parameter ``t``."""
        return np.interp(np.asarray(t, dtype=float), self.table_t, self.table_u)


def approximate_fourbar(
    linkage: SphericalFourBar,
    tolerance_rad: float = 1e-3,
    *,
    loop: int = 0,
    start_segments: int = 8,
    max_segments: int = 4096,
    check_factor: int = 16,
    table_size: int = 8192,
    certify: bool = True,
    certified: bool = False,
    points: ArrayLike | None = None,
    radius: float | None = None,
    rel_gap: float = BOUND_REL_GAP,
) -> FourBarApproximation:
    """Problem 1 (§5): a C2 cubic quaternion B-spline motion approximating a coupler loop within
    ``tolerance_rad`` (image-space angle), doubling the number of spans until met.

    The loop (position analysis, :meth:`~ratmotion.motions.fourbar.SphericalFourBar.loop_positions`) is parameterised by
    image-space arc length; the spline interpolates sign-aligned positions at uniform arc
    length (periodic when the quaternion loop closes with the same sign, not-a-knot ends
    otherwise), and the error is checked at ``check_factor`` parameters per span against the
    position analysis.  With ``certify`` (default) the result carries the certified bound of
    :func:`approximation_bound` (``bound``, ``error_bound_rad``) and, with ``points`` or
    ``radius``, the body-point bound (``point_bound``); with ``certified`` the spans are
    doubled until the certified bound, not only the sampled error, meets the tolerance.
    Raises :class:`InterpolationError` if ``max_segments`` spans do not suffice.
    """
    if not (np.isfinite(tolerance_rad) and tolerance_rad > 0):
        raise InvalidInputError(f"tolerance_rad: {tolerance_rad!r} must be > 0")
    loops = linkage.loops()
    if not (0 <= loop < len(loops)):
        raise InvalidInputError(f"loop: {loop} not in [0, {len(loops)})")
    if points is not None and radius is not None:
        raise InvalidInputError("points, radius: give one of them, not both")
    lp = loops[loop]
    tu = np.linspace(0.0, lp.period, int(table_size) + 1)
    tq = align_signs(linkage.loop_positions(lp, tu))
    tt = np.concatenate([[0.0], np.cumsum(image_distance(tq[1:], tq[:-1]))])
    length = float(tt[-1])

    def exact(t):
        return linkage.loop_positions(lp, np.interp(t, tt, tu))

    m = int(start_segments)
    err = np.inf
    while m <= max_segments:
        t = np.linspace(0.0, length, m + 1)
        q = align_signs(exact(t))
        periodic = bool(q[-1] @ q[0] > 0.0)
        if periodic:
            q[-1] = q[0]
        spl = make_interp_spline(t, q, k=3, bc_type="periodic" if periodic else None)
        tc = np.linspace(0.0, length, check_factor * m + 1)
        err = float(np.max(image_distance(_unit(spl(tc)), exact(tc))))
        if err <= tolerance_rad:
            motion = SphericalMotion.from_quaternion_curve(3, spl.t, spl.c)
            res = FourBarApproximation(
                linkage, lp, motion, err, float(tolerance_rad), m, len(tc), _ro(tt), _ro(tu)
            )
            if not (certify or certified):
                return res
            bnd = approximation_bound(res, rel_gap=rel_gap)
            if not certified or bnd.upper <= tolerance_rad:
                pb = None
                if points is not None or radius is not None:
                    pb = approximation_bound(res, points=points, radius=radius, rel_gap=rel_gap)
                return FourBarApproximation(**{**res.__dict__, "bound": bnd, "point_bound": pb})
            err = bnd.upper
        m *= 2
    raise InterpolationError(
        f"tolerance_rad: {tolerance_rad!r} not met with {max_segments} spans (error {err:.3g})"
    )


# ------------------------------------------------------------------------------------------------
# Certified approximation error of problem 1


@dataclass(frozen=True)
class ApproximationBound:
    """A certified bound of the distance between a coupler loop and its NURBS motion
    (:func:`approximation_bound`).

    ``upper`` bounds, over the whole parameter range, the distance between ``motion(t)`` and
    the coupler position matched with it (``FourBarApproximation.loop_parameter``); it bounds
    both one-sided (Hausdorff) distances between the two motions too, as the matching maps the
    motion's range onto the whole loop.  ``metric``: ``"image"`` (radians, the elliptic metric
    of the image space, ``arccos |q . r|``), ``"points"`` (the largest distance of the given
    body points, in their unit) or ``"radius"`` (every body point within ``radius`` of the
    origin).  ``lower``: the largest distance found, at the centres of the final intervals (a
    lower bound of the same supremum).  ``intervals``: final intervals; ``depth``: the deepest
    bisection below a Bezier span; ``converged``: ``upper <= (1 + rel_gap) lower`` was reached
    (else the refinement stopped at :data:`BOUND_MAX_DEPTH` or
    :data:`BOUND_MAX_INTERVALS`, and ``upper`` still holds).
    """

    metric: str
    upper: float
    lower: float
    intervals: int
    depth: int
    converged: bool


def _cos_range(x0: NDArray, x1: NDArray) -> tuple[NDArray, NDArray]:
    """``(min, max)`` of ``cos`` over the intervals ``[x0, x1]`` (elementwise, ``x0 <= x1``)."""
    c0, c1 = np.cos(x0), np.cos(x1)
    has_max = np.ceil(x0 / _TWO_PI) * _TWO_PI <= x1
    has_min = np.ceil((x0 - np.pi) / _TWO_PI) * _TWO_PI + np.pi <= x1
    return np.where(has_min, -1.0, np.minimum(c0, c1)), np.where(has_max, 1.0, np.maximum(c0, c1))


def _abs_sin_max(x0: NDArray, x1: NDArray) -> NDArray:
    """The maximum of ``|sin|`` over the intervals ``[x0, x1]``."""
    peak = np.ceil((x0 - np.pi / 2) / np.pi) * np.pi + np.pi / 2 <= x1
    return np.where(peak, 1.0, np.maximum(np.abs(np.sin(x0)), np.abs(np.sin(x1))))


def _sinc(x: NDArray) -> NDArray:
    """``sin x / x`` (1 at 0), decreasing on ``[0, pi]``."""
    return np.sinc(np.asarray(x, dtype=float) / np.pi)


def _rocker_h_lower(linkage: SphericalFourBar, loop: Loop, ta: NDArray, tb: NDArray) -> NDArray:
    """A lower bound of ``H = G / ((theta - lo)(hi - theta))`` over input angles
    ``[ta, tb]`` of a rocker loop with limits ``lo, hi`` (``loop.lo``, ``loop.hi``).

    ``G = det[m2, P1, P2]^2 = (d - cos(b + c)) (cos(b - c) - d)`` with the diagonal cosine
    ``d = cos g cos a + sin g sin a cos theta`` (the Gram determinant: the loop closes iff
    ``G >= 0``); each factor is ``B (cos theta - cos theta_e)`` up to sign, ``B = sin g sin a``,
    and vanishes at the limits.  Written with ``cos x - cos y = 2 sin((y + x)/2) sin((y - x)/2)``
    the quotient is a product of sines of half sums and ``sinc`` of half differences (all
    arguments in ``[0, pi]``): the sines are concave there (their minimum over an interval is at
    an end) and ``sinc`` decreases (its minimum is at the largest argument).  A factor that does
    not vanish (the loop passes through theta = 0 or pi) is bounded by the range of
    ``cos theta``.
    """
    a, b, c, g = linkage.link_angles
    bb = np.sin(g) * np.sin(a)
    lo_c = (np.cos(b + c) - np.cos(g) * np.cos(a)) / bb
    hi_c = (np.cos(b - c) - np.cos(g) * np.cos(a)) / bb
    cmin, cmax = _cos_range(ta, tb)
    if loop.lo < 0.0 < loop.hi:  # limits -h, h (through theta = 0): d - cos(b + c) vanishes at both
        h = loop.hi
        f1 = 0.5 * bb * _sinc((h + tb) / 2.0) * _sinc((h - ta) / 2.0)
        f2 = bb * (hi_c - cmax)
    elif loop.hi > np.pi:  # limits lo, 2 pi - lo (through pi): cos(b - c) - d vanishes at both
        lo = loop.lo
        f1 = bb * (cmin - lo_c)
        f2 = 0.5 * bb * _sinc((tb - lo) / 2.0) * _sinc((_TWO_PI - lo - ta) / 2.0)
    else:  # limits lo < hi in [0, pi] (or the mirror loop in [-pi, 0]: use |theta|)
        lo, hi = sorted((abs(loop.lo), abs(loop.hi)))
        pa, pb = np.minimum(np.abs(ta), np.abs(tb)), np.maximum(np.abs(ta), np.abs(tb))
        f2 = bb * np.minimum(np.sin((pa + lo) / 2.0), np.sin((pb + lo) / 2.0)) * _sinc((pb - lo) / 2.0)
        f1 = bb * np.minimum(np.sin((hi + pa) / 2.0), np.sin((hi + pb) / 2.0)) * _sinc((hi - pa) / 2.0)
    return np.maximum(f1, 0.0) * np.maximum(f2, 0.0)


def coupler_speed_bound(linkage: SphericalFourBar, loop: Loop, u0: ArrayLike, u1: ArrayLike) -> NDArray:
    """An upper bound of the image-space speed ``|dX/du|`` of the coupler positions ``X(u)``
    (unit quaternions) of a loop over the loop parameters ``[u0, u1]`` (arrays, ``u0 <= u1``).

    From the loop closure's derivative: the coupler's angular velocity per unit input angle is
    ``w = m1 + alpha P1`` (it rotates ``P1`` about ``m1``, and ``P2`` about ``m2``), with
    ``alpha = -det[m1, P2, m2] / det[P1, P2, m2]``; ``|det[m1, P2, m2]| <= sin c sin g`` (``P2``
    is ``cos c m2`` plus ``sin c`` times a unit vector normal to ``m2``) and
    ``det[P1, P2, m2]^2 = G`` (see :func:`_rocker_h_lower`), so
    ``|w| = sqrt(1 + 2 alpha cos a + alpha^2) <= sqrt(1 + 2 A |cos a| + A^2)`` with
    ``A = sin c sin g / sqrt(min G)``; and ``|dX/du| = |w| |d theta / du| / 2``.  A crank loop
    has ``d theta / du = 2 pi`` and ``G > 0``: its minimum over the interval is at an end of
    the range of ``d`` (``G`` is concave in ``d``).  A rocker loop has
    ``d theta / du = (hi - lo) (pi / 2) sin(pi u)`` and
    ``G = (hi - lo)^2 sin^2(pi u) / 4 H``, so that ``|alpha| |d theta / du| <= sin c sin g pi /
    sqrt(min H)`` stays bounded through the limit positions.  Returns ``inf`` where the bound
    degenerates (a change point).
    """
    a, b, c, g = linkage.link_angles
    u0 = np.asarray(u0, dtype=float)
    u1 = np.asarray(u1, dtype=float)
    num = np.sin(c) * np.sin(g)
    ca = abs(np.cos(a))
    if loop.kind == "crank":
        bb, a0 = np.sin(g) * np.sin(a), np.cos(g) * np.cos(a)
        cmin, cmax = _cos_range(-np.pi + _TWO_PI * u0, -np.pi + _TWO_PI * u1)

        def gram(d):
            return (d - np.cos(b + c)) * (np.cos(b - c) - d)

        gmin = np.minimum(gram(a0 + bb * cmin), gram(a0 + bb * cmax))
        with np.errstate(divide="ignore", invalid="ignore"):
            y = np.where(gmin > 0.0, num / np.sqrt(gmin), np.inf)
        return np.pi * np.sqrt(1.0 + 2.0 * ca * y + y * y)
    span = loop.hi - loop.lo
    cmin, cmax = _cos_range(np.pi * u0, np.pi * u1)
    ta = loop.lo + span * (1.0 - cmax) / 2.0
    tb = loop.lo + span * (1.0 - cmin) / 2.0
    dmax = span * (np.pi / 2.0) * _abs_sin_max(np.pi * u0, np.pi * u1)
    hmin = _rocker_h_lower(linkage, loop, ta, tb)
    with np.errstate(divide="ignore", invalid="ignore"):
        y = np.where(hmin > 0.0, num * np.pi / np.sqrt(hmin), np.inf)
    return 0.5 * np.sqrt(dmax * dmax + 2.0 * ca * dmax * y + y * y)


#: The largest slope of ``sinc x = sin x / x`` on ``[0, pi]`` (at x = 2.08), rounded up.
_SINC_SLOPE = 0.4362


def _rocker_h_slope(linkage: SphericalFourBar, loop: Loop) -> float:
    """A crude upper bound of ``|dH / d theta|`` over a whole rocker loop (``H`` of
    :func:`_rocker_h_lower`): each factor there is ``B`` times a sine and a ``sinc`` of
    ``(±theta + const) / 2`` (values <= 1, slopes <= 1/2 and ``_SINC_SLOPE / 2``), or ``B``
    times ``const - cos theta`` (slope <= 1); the product rule gives the rest."""
    a, b, c, g = linkage.link_angles
    bb = np.sin(g) * np.sin(a)
    lo_c = (np.cos(b + c) - np.cos(g) * np.cos(a)) / bb
    hi_c = (np.cos(b - c) - np.cos(g) * np.cos(a)) / bb
    s = _SINC_SLOPE / 2.0
    if loop.lo < 0.0 < loop.hi:
        return float(0.5 * bb * 2.0 * s * bb * (abs(hi_c) + 1.0) + 0.5 * bb * bb)
    if loop.hi > np.pi:
        return float(0.5 * bb * 2.0 * s * bb * (1.0 + abs(lo_c)) + 0.5 * bb * bb)
    return float(2.0 * bb * (0.5 + s) * bb)


def coupler_acceleration_bound(linkage: SphericalFourBar, loop: Loop, u0: ArrayLike, u1: ArrayLike) -> NDArray:
    """An upper bound of ``|d^2 X / du^2|`` of the coupler positions (unit quaternions) over
    loop parameters ``[u0, u1]``: with ``X' = w X / 2`` (``w`` the angular velocity per unit
    ``u``), ``|X''| <= |w'| / 2 + |w|^2 / 4``, ``|w| = 2 |X'|`` from
    :func:`coupler_speed_bound`.  Crank: ``w = 2 pi (m1 + alpha P1)`` and
    ``d alpha / d theta = -N' / D + N D' / D^2`` (``N = det[m1, P2, m2]``,
    ``D = det[P1, P2, m2]``, ``|N'| <= |w_theta| sin g``, ``|D'| <= sin a + |w_theta|``).
    Rocker: ``w = theta' m1 + beta P1`` with ``beta = theta' alpha = -pi N / sqrt(H)``, smooth
    through the limit positions, ``beta' = -pi (N_u / sqrt(H) - N H_u / (2 H^(3/2)))``,
    ``|N_u| <= |w| sin g`` and ``|H_u| <= |dH / d theta| |theta'|`` (:func:`_rocker_h_slope`).
    The bound is crude (it only enters the second-order term of the error bound)."""
    a, b, c, g = linkage.link_angles
    u0 = np.asarray(u0, dtype=float)
    u1 = np.asarray(u1, dtype=float)
    num = np.sin(c) * np.sin(g)
    ca, sa = abs(np.cos(a)), np.sin(a)
    om = 2.0 * coupler_speed_bound(linkage, loop, u0, u1)
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        if loop.kind == "crank":
            bb, a0 = np.sin(g) * np.sin(a), np.cos(g) * np.cos(a)
            cmin, cmax = _cos_range(-np.pi + _TWO_PI * u0, -np.pi + _TWO_PI * u1)
            gram = [(d - np.cos(b + c)) * (np.cos(b - c) - d) for d in (a0 + bb * cmin, a0 + bb * cmax)]
            s = np.sqrt(np.maximum(np.minimum(*gram), 0.0))
            y = num / s
            w = np.sqrt(1.0 + 2.0 * ca * y + y * y)
            dw = _TWO_PI**2 * (w * np.sin(g) / s + num * (sa + w) / (s * s) + y * sa)
        else:
            span = loop.hi - loop.lo
            cmin, cmax = _cos_range(np.pi * u0, np.pi * u1)
            ta = loop.lo + span * (1.0 - cmax) / 2.0
            tb = loop.lo + span * (1.0 - cmin) / 2.0
            thp = span * (np.pi / 2.0) * _abs_sin_max(np.pi * u0, np.pi * u1)
            thpp = span * (np.pi**2 / 2.0) * np.maximum(np.abs(cmin), np.abs(cmax))
            h = _rocker_h_lower(linkage, loop, ta, tb)
            beta = np.pi * num / np.sqrt(h)
            dbeta = np.pi * (om * np.sin(g) / np.sqrt(h) + thp * num * _rocker_h_slope(linkage, loop) / (2.0 * h**1.5))
            dw = thpp + dbeta + beta * thp * sa
        out = 0.5 * dw + 0.25 * om * om
    return np.where(np.isfinite(out), out, np.inf)


def _second_order_image_bound(linkage, loop, ctrl, u0, u1, u_dev, speed):
    """Upper bounds of ``d(Q(t), X(u(t)))`` over intervals ``[t0, t1]`` whose matched
    parameters ``u(t)`` (piecewise linear, the arc-length table) stay within ``u_dev`` of the
    linear ``u_lin(t)`` from ``u0`` to ``u1``: ``L(t)``, the chord from ``X(u0)`` to ``X(u1)``
    along ``u_lin``, is within ``A (u1 - u0)^2 / 8 + speed u_dev`` of ``X(u(t))`` (``A`` from
    :func:`coupler_acceleration_bound`, ``speed`` from :func:`coupler_speed_bound`: the
    interpolation error of a chord, and the chord length of a path); ``mu(t)``, the quadratic through the radial
    components ``Q . L / |L|^2`` at the ends and the middle; then
    ``sin d <= |Q - mu X| / |Q| <= (max_k |c_k| + max |mu| A (u1 - u0)^2 / 8) / min |Q|`` with
    ``c_k`` the cubic Bezier control points of ``Q - mu L`` and ``min |Q|`` from the hull of the
    control points along ``X(u0) + X(u1)``.  Every term is of second order in the interval's
    length once ``Q`` follows ``X`` (the first-order bound of :func:`_interval_bounds` grows
    with the length itself)."""
    x0, x1 = linkage.loop_positions(loop, u0), linkage.loop_positions(loop, u1)
    ref = np.sum(ctrl, axis=1)
    x0 = x0 * np.where(np.sum(x0 * ref, 1) < 0.0, -1.0, 1.0)[:, None]
    x1 = x1 * np.where(np.sum(x1 * ref, 1) < 0.0, -1.0, 1.0)[:, None]
    lh = 0.5 * (x0 + x1)
    qh = de_casteljau_split(ctrl, 0.5, axis=1)[0][:, -1]
    v0 = np.sum(ctrl[:, 0] * x0, 1) / np.sum(x0 * x0, 1)
    v1 = np.sum(ctrl[:, 3] * x1, 1) / np.sum(x1 * x1, 1)
    vh = np.sum(qh * lh, 1) / np.sum(lh * lh, 1)
    m0, m2 = v0, v1
    m1 = 2.0 * vh - 0.5 * (v0 + v1)  # Bernstein coefficients of the quadratic mu
    ml = np.stack([m0[:, None] * x0, (m0[:, None] * x1 + 2.0 * m1[:, None] * x0) / 3.0,
                   (2.0 * m1[:, None] * x1 + m2[:, None] * x0) / 3.0, m2[:, None] * x1], 1)
    dev = np.linalg.norm(ctrl - ml, axis=-1).max(axis=1)
    rho = coupler_acceleration_bound(linkage, loop, u0, u1) * (u1 - u0) ** 2 / 8.0 + speed * u_dev
    mu = np.max(np.abs(np.stack([m0, m1, m2])), axis=0)
    e = _unit(x0 + x1)
    qmin = np.min(np.einsum("kji,ki->kj", ctrl, e), axis=1)
    with np.errstate(divide="ignore", invalid="ignore"):
        s = (dev + mu * rho) / qmin
        bound = np.where((qmin > 0.0) & (s < 1.0), np.arcsin(np.minimum(s, 1.0)), np.pi / 2)
    return bound, rho, qmin, x0, x1


def _table_variation(table_t: NDArray, table_u: NDArray) -> NDArray:
    """Prefix sums ``C`` of the variation of the slopes of the piecewise linear ``u(t)``: the
    slopes of cells ``i..j`` lie in a range of width at most ``C[j] - C[i]``."""
    s = np.diff(table_u) / np.diff(table_t)
    return np.concatenate([[0.0], np.cumsum(np.abs(np.diff(s)))])


def _interval_bounds(linkage, loop, table_t, table_u, ctrl, t0, t1, metric, pts, variation):
    """Upper bounds and the values at the centres for intervals ``[t0, t1]`` (K,) of the
    quaternion curve with cubic Bezier control points ``ctrl`` (K, 4, 4).

    Two bounds of the image-space distance, the smaller kept: first order (the hull of the
    control points against the coupler position at the centre, plus the coupler's motion
    over the interval, :func:`coupler_speed_bound`) and second order
    (:func:`_second_order_image_bound`).  ``u(t)`` is piecewise linear; a function with slopes
    in a range of width ``w`` stays within ``(t1 - t0) w / 4`` of its chord."""
    tc = 0.5 * (t0 + t1)
    u0, uc, u1 = (np.interp(x, table_t, table_u) for x in (t0, tc, t1))
    xc = linkage.loop_positions(loop, uc)  # (K, 4) coupler positions at the centres
    dots = np.einsum("kji,ki->kj", ctrl, xc)
    sign = np.where(np.sum(dots, axis=1) < 0.0, -1.0, 1.0)
    xc, dots = xc * sign[:, None], dots * sign[:, None]
    qc = de_casteljau_split(ctrl, 0.5, axis=1)[0][:, -1]  # the curve at the centre
    du = np.maximum(uc - u0, u1 - uc)
    speed = coupler_speed_bound(linkage, loop, u0, u1)
    with np.errstate(invalid="ignore"):
        coupler = np.where(np.isfinite(speed), speed * du, np.inf)  # >= d(X(u), X(uc))
    # Q(t) is a convex combination of the control points: its component normal to X_c is at
    # most the largest of theirs, its component along X_c at least the smallest
    perp = np.linalg.norm(ctrl - dots[..., None] * xc[:, None, :], axis=-1).max(axis=1)
    den = dots.min(axis=1)
    with np.errstate(divide="ignore", invalid="ignore"):
        image = np.minimum(np.where(den > 0.0, np.arctan2(perp, den), np.pi / 2) + coupler, np.pi / 2)
    last = len(table_t) - 2
    i0 = np.clip(np.searchsorted(table_t, t0, side="right") - 1, 0, last)
    i1 = np.clip(np.searchsorted(table_t, t1, side="left") - 1, 0, last)
    u_dev = (t1 - t0) * (variation[i1] - variation[i0]) / 4.0
    second, rho, qmin, x0, x1 = _second_order_image_bound(linkage, loop, ctrl, u0, u1, u_dev, speed)
    image = np.minimum(image, second)
    if metric == "image":
        return image, image_distance(qc, xc), np.ones(len(t0))
    # second order for body points: with e = X^-1 Q / |Q| = (v, w), R(Q) x - R(X) x has the
    # length of R(e) x - x = 2 w (v x x) + 2 v x (v x x), at most 2 (1 + |v|) |v x x|, with
    # |v| = sin(image distance) and v within rho of vec(L^* Q) / |Q| (a degree-4 Bezier
    # polynomial: the product of the chord's conjugate and the cubic)
    lc0, lc1 = quat_conjugate(x0), quat_conjugate(x1)
    b = [ctrl[:, j] for j in range(4)]
    gam = np.stack([quat_multiply(lc0, b[0]), (3.0 * quat_multiply(lc0, b[1]) + quat_multiply(lc1, b[0])) / 4.0,
                    (quat_multiply(lc0, b[2]) + quat_multiply(lc1, b[1])) / 2.0,
                    (quat_multiply(lc0, b[3]) + 3.0 * quat_multiply(lc1, b[2])) / 4.0, quat_multiply(lc1, b[3])], 1)
    cross = np.linalg.norm(_cross(gam[:, :, None, :3], pts[None, None, :, :]), axis=-1).max(axis=1)  # (K, P)
    # body points: the rotation block of the degree-6 Bezier motion (eq. 11) over its weight;
    # with positive weights, R(t) x lies in the convex hull of N_j x / w_j
    mats = bezier_motion_matrices(ctrl)  # (K, 7, 4, 4) weight first
    w = mats[..., 0, 0]
    ok = np.min(w, axis=1) > 0.0
    wsafe = np.where(w > 0.0, w, 1.0)
    hull_pts = np.einsum("kjab,pb->kjpa", mats[..., 1:, 1:], pts) / wsafe[:, :, None, None]
    rc = quaternion_to_matrix(xc)  # (K, 3, 3)
    at_c = np.einsum("kab,pb->kpa", rc, pts)
    hull = np.linalg.norm(hull_pts - at_c[:, None], axis=-1).max(axis=1)  # (K, P)
    radii = np.linalg.norm(pts, axis=1)
    # per point, the hull bound or the image bound (a rotation by 2 delta moves x by at most
    # 2 |x| sin delta), whichever is smaller
    with np.errstate(divide="ignore", invalid="ignore"):
        second_pts = np.where((qmin > 0.0)[:, None], 2.0 * (1.0 + np.sin(image))[:, None] * (
            cross / qmin[:, None] + rho[:, None] * radii[None, :]), np.inf)
    per_point = np.minimum(np.minimum(np.where(ok[:, None], hull + 2.0 * radii[None, :] * coupler[:, None], np.inf),
                                      2.0 * radii[None, :] * np.sin(image)[:, None]), second_pts)
    upper = np.max(per_point, axis=1)
    value = np.max(np.linalg.norm(np.einsum("kab,pb->kpa", quaternion_to_matrix(qc), pts) - at_c, axis=-1), axis=1)
    ratio = np.where(ok, np.max(w, axis=1) / np.where(ok, np.min(w, axis=1), 1.0), 1.0)
    return upper, value, ratio * max(float(np.max(radii)), 1e-300)


def _position_rounding(linkage: SphericalFourBar, loop: Loop, u: NDArray) -> float:
    """A bound of the image-space error of the computed coupler positions on a loop (sampled at
    ``u``, the arc-length table).  The discriminant ``k`` of the loop closure is computed with
    an error of at most ``16 eps (1 + |alpha| + |beta|)^2``; near a limit position (``k`` near
    0) ``sqrt(k)`` turns it into an error of up to its square root in ``P2``, which turns the
    coupler by at most that over ``sin b`` (folded), i.e. half of it in image space."""
    theta, _ = loop.theta_sigma(u)
    _, al, be, _, _ = _loop_closure(linkage.m1, linkage.m2, linkage.a, linkage.b, linkage.c, theta)
    scale = float(np.nanmax((1.0 + np.abs(al) + np.abs(be)) ** 2))
    b = linkage.b
    return float(np.sqrt(16.0 * EPS * scale) / (2.0 * np.sin(min(b, np.pi - b))) + 64.0 * EPS)


def _certify_loop(linkage, loop, generator, table_t, table_u, metric, pts, rel_gap, max_depth):
    """Branch and bound over the Bezier spans of ``generator``: an interval is final when its
    upper bound (:func:`_interval_bounds`, before the rounding margins, which no bisection
    reduces) is within ``1 + rel_gap`` of the largest value found, else it is bisected (de
    Casteljau); the result is the largest final upper bound plus the margins, an
    :class:`ApproximationBound`."""
    breaks, ctrl = generator.bezier_quaternions()[:2]
    t0, t1 = breaks[:-1], breaks[1:]
    variation = _table_variation(table_t, table_u)
    pos_margin = _position_rounding(linkage, loop, table_u)
    if metric != "image":  # a coupler position off by delta moves x by 2 |x| delta at most
        pos_margin *= 2.0 * float(np.max(np.linalg.norm(pts, axis=1)))
    kept_upper = 0.0
    lower = 0.0
    kept = 0
    depth = 0
    converged = True
    while True:
        core, value, scale = _interval_bounds(linkage, loop, table_t, table_u, ctrl, t0, t1, metric, pts, variation)
        upper = core + rounding_margin(scale, degree=6 if metric != "image" else 3, depth=depth) + pos_margin
        lower = max(lower, float(np.max(value)))
        done = core <= (1.0 + rel_gap) * lower
        kept_upper = max(kept_upper, float(np.max(upper[done], initial=0.0)))
        kept += int(np.sum(done))
        rest = ~done
        if not np.any(rest):
            break
        if depth >= max_depth or 2 * int(np.sum(rest)) > BOUND_MAX_INTERVALS:
            kept_upper = max(kept_upper, float(np.max(upper[rest])))
            kept += int(np.sum(rest))
            converged = False
            break
        left, right = de_casteljau_split(ctrl[rest], 0.5, axis=1)
        tm = 0.5 * (t0[rest] + t1[rest])
        ctrl = np.concatenate([left, right])
        t0, t1 = np.concatenate([t0[rest], tm]), np.concatenate([tm, t1[rest]])
        depth += 1
    return ApproximationBound(metric, kept_upper, lower, kept, depth, converged)


def approximation_bound(
    approximation: FourBarApproximation,
    *,
    points: ArrayLike | None = None,
    radius: float | None = None,
    rel_gap: float = BOUND_REL_GAP,
    max_depth: int = BOUND_MAX_DEPTH,
) -> ApproximationBound:
    """A certified upper bound of the distance between the NURBS motion of a problem-1 result
    and the coupler motion (the paper's error estimate of §5 by the convex hull and
    subdivision of the B-spline quaternion curve).

    Metric: the image space's elliptic one (radians, default); with ``points`` (P, 3) body
    points, the largest distance between where the motion and the linkage put them; with
    ``radius``, the same for every body point within ``radius`` of the origin.

    Over an interval ``[t0, t1]`` of a Bezier span of the quaternion curve (eq. 13, de Boor
    points to Bezier points, then bisected by de Casteljau), with the matched loop parameters
    ``[u0, u1]`` and the coupler position ``X_c`` at the centre, the triangle inequality gives
    ``d(Q(t), X(u(t))) <= d(Q(t), X_c) + d(X_c, X(u(t)))``.  The first term is at most
    ``arctan(max_k |b_k - (b_k . X_c) X_c| / min_k b_k . X_c)`` for control points ``b_k`` (the
    convex hull of the curve); the second at most :func:`coupler_speed_bound` times the
    largest ``|u - u_c|``.  For body points ``x`` the hull is that of the degree-6 rational
    Bezier motion's control positions ``N_j x / w_j`` (eq. 11, positive weights), and a rotation
    by ``2 delta`` moves ``x`` by at most ``2 |x| delta``; for a radius ``r`` the bound is
    ``2 r sin(image bound)`` (attained by a point normal to the axis of the rotation between
    the two).  Intervals whose bound exceeds ``1 + rel_gap`` times the largest distance found
    at interval centres are bisected (branch and bound); the bound returned is the largest over
    the final intervals, plus the rounding margin of :func:`ratmotion.motions.tolerances.rounding_margin`.
    """
    if not isinstance(approximation, FourBarApproximation):
        raise InvalidInputError(f"approximation: expected a FourBarApproximation, got {type(approximation).__name__}")
    if not (np.isfinite(rel_gap) and rel_gap > 0):
        raise InvalidInputError(f"rel_gap: {rel_gap!r} must be > 0")
    if points is not None and radius is not None:
        raise InvalidInputError("points, radius: give one of them, not both")
    gen = approximation.motion.generator
    args = (approximation.linkage, approximation.loop, gen, approximation.table_t, approximation.table_u)
    if points is None:
        img = _certify_loop(*args, "image", None, rel_gap, int(max_depth))
        if radius is None:
            return img
        r = float(radius)
        if not (np.isfinite(r) and r > 0):
            raise InvalidInputError(f"radius: {radius!r} must be a positive number")
        up = 2.0 * r * np.sin(min(img.upper, np.pi / 2))
        return ApproximationBound("radius", float(up), float(2.0 * r * np.sin(img.lower)), img.intervals,
                                  img.depth, img.converged)
    pts = np.asarray(points, dtype=float)
    if pts.ndim != 2 or pts.shape[1] != 3 or len(pts) == 0 or not np.all(np.isfinite(pts)):
        raise InvalidInputError(f"points: expected finite body points of shape (P, 3), got shape {pts.shape}")
    return _certify_loop(*args, "points", pts, rel_gap, int(max_depth))
