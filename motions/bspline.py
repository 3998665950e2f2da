"""B-spline machinery for scalar, vector and matrix coefficients.

A spline is the triple ``(knots, coeffs, degree)``: ``knots`` a non-decreasing full knot
vector of length ``n + degree + 1``, ``coeffs`` an array of shape ``(n, ...)`` (scalars,
vectors or matrices), and

    s(t) = sum_i N_{i,degree}(t) c_i,        t in [knots[degree], knots[n]]

with the B-spline basis of de Boor's recursion.  "Degree" is the polynomial degree (never
"order").  Knots are never normalized.  Evaluation (the Cox-de Boor basis, The NURBS Book A2.2,
vectorized over the parameters, for coefficient arrays of any trailing shape), knot insertion
(Boehm's algorithm, The NURBS Book A5.1), Bezier extraction, de Casteljau subdivision, degree
elevation and products of splines are written here in numpy; only the collocation solve behind
degree elevation and products uses ``scipy.interpolate.make_interp_spline``, imported when
called.  Every function returns new arrays; inputs are never modified.
"""

from __future__ import annotations

from collections.abc import Callable
from math import comb

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ratmotion.errors import InvalidInputError, KnotVectorError
from .tolerances import MEET_TOL

__all__ = [
    "require_continuous",
    "validate_knots",
    "domain",
    "evaluate",
    "SCIPY_EVALUATION_SIZE",
    "basis",
    "insert_knot",
    "clamp",
    "bezier_segments",
    "from_bezier_segments",
    "subdivide",
    "de_casteljau_split",
    "halve_segments",
    "bezier_elevate",
    "elevate_degree",
    "product",
    "bezier_product",
    "breakpoints",
    "greville",
]

_REL = 1e-12


def validate_knots(knots: ArrayLike, n_coeffs: int, degree: int, name: str = "knots") -> NDArray:
    """Return ``knots`` as a float array after checking it fits ``n_coeffs`` and ``degree``.

    Raises
    ------
    KnotVectorError
        If the length is not ``n_coeffs + degree + 1``, a knot is not finite, the knots
        decrease, an inner knot has multiplicity above ``degree + 1``, or the domain
        ``[knots[degree], knots[n_coeffs]]`` is empty.
    """
    if not isinstance(degree, (int, np.integer)) or degree < 0:
        raise KnotVectorError(f"degree: must be a non-negative integer, got {degree!r}")
    try:
        u = np.asarray(knots, dtype=float)
    except (TypeError, ValueError) as exc:
        raise KnotVectorError(f"{name}: not an array of numbers ({exc})") from None
    if u.ndim != 1:
        raise KnotVectorError(f"{name}: must be one-dimensional, got shape {u.shape}")
    if n_coeffs < degree + 1:
        raise KnotVectorError(
            f"{name}: degree {degree} needs at least {degree + 1} coefficients, got {n_coeffs}"
        )
    if u.size != n_coeffs + degree + 1:
        raise KnotVectorError(
            f"{name}: length {u.size} does not fit {n_coeffs} coefficients of degree {degree} "
            f"(expected {n_coeffs + degree + 1})"
        )
    bad = ~np.isfinite(u)
    if bad.any():
        i = int(np.flatnonzero(bad)[0])
        raise KnotVectorError(f"{name}[{i}]: knot is not finite ({u[i]})")
    dec = np.flatnonzero(np.diff(u) < 0)
    if dec.size:
        i = int(dec[0])
        raise KnotVectorError(
            f"{name}[{i + 1}]: knots must be non-decreasing ({u[i]} > {u[i + 1]})"
        )
    if not u[n_coeffs] > u[degree]:
        raise KnotVectorError(
            f"{name}: empty parameter domain [{u[degree]}, {u[n_coeffs]}]"
        )
    vals, counts = np.unique(u, return_counts=True)
    over = counts > degree + 1
    if over.any():
        v = vals[over][0]
        raise KnotVectorError(
            f"{name}: knot {v} has multiplicity {int(counts[over][0])} above degree + 1 = {degree + 1}"
        )
    return u


def domain(knots: NDArray, degree: int) -> tuple[float, float]:
    """The parameter domain ``(knots[degree], knots[-degree-1])``."""
    return float(knots[degree]), float(knots[len(knots) - degree - 1])


def _spans(u: NDArray, degree: int, x: NDArray) -> NDArray:
    """Index ``l`` of the knot span ``[u[l], u[l + 1])`` holding each parameter: the last ``l``
    with ``u[l] <= x``, kept in ``[degree, n - 1]`` (``n = len(u) - degree - 1``), so that the
    right end of the domain and parameters beyond it use the last span and parameters before
    the domain the first (extrapolation by the end pieces)."""
    n = len(u) - degree - 1
    return np.clip(np.searchsorted(u, x, side="right") - 1, degree, n - 1)


def basis(knots: ArrayLike, degree: int, t: ArrayLike) -> tuple[NDArray, NDArray]:
    """The ``degree + 1`` B-splines that may be non-zero at each parameter (Cox-de Boor's
    recursion in the triangular form of The NURBS Book, A2.2, eq. 2.5).

    Returns ``(first, values)``: ``first`` of shape ``shape(t)``, the index of the first of
    them (``l - degree`` for the span ``l`` chosen as in :func:`evaluate`), and ``values`` of
    shape ``shape(t) + (degree + 1,)``, ``values[..., j] = N_{first + j, degree}(t)``.  The
    knots must have non-empty first and last spans ``[knots[degree], knots[degree + 1])`` and
    ``[knots[n - 1], knots[n])`` (true of clamped knots of multiplicity at most ``degree + 1``).
    """
    u = np.asarray(knots, dtype=float)
    x = np.asarray(t, dtype=float)
    p = int(degree)
    span = _spans(u, p, x)
    N = np.empty(x.shape + (p + 1,))
    N[..., 0] = 1.0
    # left[j] = x - u[l + 1 - j], right[j] = u[l + j] - x, j = 1..p
    j = np.arange(1, p + 1)
    left = x[..., None] - u[span[..., None] + 1 - j]
    right = u[span[..., None] + j] - x[..., None]
    for q in range(1, p + 1):
        saved = np.zeros(x.shape)
        for r in range(q):
            temp = N[..., r] / (right[..., r] + left[..., q - r - 1])
            N[..., r] = saved + right[..., r] * temp
            saved = left[..., q - r - 1] * temp
        N[..., q] = saved
    return span - p, N


def _derivative(u: NDArray, c: NDArray, degree: int) -> tuple[NDArray, NDArray]:
    """Knots and coefficients of the derivative, a spline of degree ``degree - 1`` on
    ``u[1:-1]`` with ``c'_i = degree (c_{i+1} - c_i) / (u_{i+degree+1} - u_{i+1})`` (The NURBS
    Book, eq. 3.10); a coefficient whose B-spline is zero everywhere (an empty support) is 0."""
    n = len(u) - degree - 1
    h = u[degree + 1 : n + degree] - u[1:n]
    scale = degree / np.where(h > 0, h, 1.0)
    scale = np.where(h > 0, scale, 0.0).reshape((-1,) + (1,) * (c.ndim - 1))
    return u[1:-1], scale * (c[1:n] - c[: n - 1])


#: Parameter counts from which :func:`evaluate` hands the work to scipy's compiled BSpline
#: (imported then; small evaluations, e.g. a check's witnesses, stay in numpy).
SCIPY_EVALUATION_SIZE = 64


def evaluate(knots: ArrayLike, coeffs: ArrayLike, degree: int, t: ArrayLike, nu: int = 0) -> NDArray:
    """Evaluate the spline (or its ``nu``-th derivative) at ``t``.

    Returns an array of shape ``shape(t) + coeffs.shape[1:]``.  Values at the right end of the
    domain come from the last polynomial piece (left limit); at an inner knot from the piece on
    its right; outside the domain the end pieces are extended.  The derivative is the spline
    of the differenced coefficients (The NURBS Book, eq. 3.10) evaluated with :func:`basis`;
    from :data:`SCIPY_EVALUATION_SIZE` parameters on, scipy's compiled ``BSpline`` evaluates
    instead (the same values to rounding; importing scipy.interpolate costs more than a small
    evaluation, so a check's few witness times never pay it).
    """
    u = np.asarray(knots, dtype=float)
    c = np.asarray(coeffs, dtype=float)
    nu = int(nu)
    if nu < 0:
        raise InvalidInputError(f"nu: derivative order must be non-negative, got {nu}")
    if not (np.all(u[: degree + 1] == u[degree]) and np.all(u[len(u) - degree - 1 :] == u[-1])):
        # unclamped ends: the right end would fall on an empty span
        u, c = clamp(u, c, degree)
    x = np.asarray(t, dtype=float)
    p = int(degree)
    if x.size >= SCIPY_EVALUATION_SIZE:
        from scipy.interpolate import BSpline

        return BSpline(u, c[: len(u) - p - 1], p, extrapolate=True)(x, nu=nu)
    if nu > p:
        return np.zeros(x.shape + c.shape[1:])
    c = c[: len(u) - p - 1]
    for _ in range(nu):
        u, c = _derivative(u, c, p)
        p -= 1
    first, N = basis(u, p, x)
    idx = first[..., None] + np.arange(p + 1)
    cf = c.reshape(c.shape[0], -1)
    out = np.einsum("...j,...jk->...k", N, cf[idx])
    return out.reshape(x.shape + c.shape[1:])


def insert_knot(
    knots: ArrayLike, coeffs: ArrayLike, degree: int, x: float, r: int = 1
) -> tuple[NDArray, NDArray]:
    """Insert the knot ``x`` ``r`` times (Boehm's algorithm; The NURBS Book, A5.1).

    The spline is unchanged.  ``x`` must lie in the domain and its final multiplicity may not
    exceed ``degree + 1``.  Returns new ``(knots, coeffs)``.
    """
    u = np.asarray(knots, dtype=float)
    c = np.asarray(coeffs, dtype=float)
    p = degree
    a, b = u[p], u[len(u) - p - 1]
    x = float(x)
    if not (a <= x <= b):
        raise InvalidInputError(f"x: knot {x} outside the domain [{a}, {b}]")
    for _ in range(int(r)):
        n = c.shape[0]
        s = int(np.count_nonzero(u == x))
        if s + 1 > p + 1:
            raise InvalidInputError(f"x: knot {x} would exceed multiplicity degree + 1 = {p + 1}")
        if x == b:  # the span ending at b
            k = int(np.searchsorted(u, x, side="left")) - 1
        else:
            k = int(np.searchsorted(u, x, side="right")) - 1
        k = min(max(k, p), n - 1)
        new = np.empty((n + 1,) + c.shape[1:])
        lo = k - p + 1
        new[:lo] = c[:lo]
        new[k + 1 :] = c[k:]
        idx = np.arange(lo, k + 1)
        denom = u[idx + p] - u[idx]
        safe = np.where(denom > 0, denom, 1.0)
        alpha = np.where(denom > 0, (x - u[idx]) / safe, 0.0)
        alpha = alpha.reshape((-1,) + (1,) * (c.ndim - 1))
        cpad = np.concatenate([c, np.zeros((1,) + c.shape[1:])])
        new[lo : k + 1] = alpha * cpad[idx] + (1.0 - alpha) * cpad[idx - 1]
        u = np.insert(u, k + 1, x)
        c = new
    return u, c


def clamp(knots: ArrayLike, coeffs: ArrayLike, degree: int) -> tuple[NDArray, NDArray]:
    """Equivalent spline on the same domain whose end knots have multiplicity ``degree + 1``.

    Knot vectors with unclamped ends are valid; this converts them (by inserting the domain
    ends) so that the first and last coefficients are the end values.
    """
    u = np.asarray(knots, dtype=float)
    c = np.asarray(coeffs, dtype=float)
    p = degree
    a, b = domain(u, p)
    # left end: bring multiplicity of a (counted on the whole vector) to p
    s = int(np.count_nonzero(u == a))
    if s < p:
        u, c = insert_knot(u, c, p, a, p - s)
    s = int(np.count_nonzero(u == b))
    if s < p:
        u, c = insert_knot(u, c, p, b, p - s)
    # with a of multiplicity >= p, the coefficient (last index of a) - p is the value at a;
    # with b of multiplicity >= p, the coefficient (first index of b) - 1 is the value at b
    first = int(np.searchsorted(u, a, side="right")) - 1 - p
    last = int(np.searchsorted(u, b, side="left")) - 1
    cc = c[first : last + 1]
    inner = u[(u > a) & (u < b)]
    uu = np.concatenate([np.full(p + 1, a), inner, np.full(p + 1, b)])
    return uu, np.array(cc)


def breakpoints(knots: ArrayLike, degree: int) -> NDArray:
    """Distinct knot values inside and at the ends of the domain, ascending."""
    u = np.asarray(knots, dtype=float)
    a, b = domain(u, degree)
    v = np.unique(u)
    return v[(v >= a) & (v <= b)]


def _min_run(sorted_values: NDArray) -> int:
    """Shortest run of equal values in a sorted array (the smallest knot multiplicity)."""
    ends = np.flatnonzero(sorted_values[1:] != sorted_values[:-1])
    return int(np.diff(np.concatenate(([-1], ends, [len(sorted_values) - 1]))).min())


def bezier_segments(knots: ArrayLike, coeffs: ArrayLike, degree: int) -> tuple[NDArray, NDArray]:
    """Bezier form of every non-empty knot span.

    Returns ``(breaks, segments)``: ``breaks`` of shape ``(m + 1,)`` and ``segments`` of shape
    ``(m, degree + 1) + coeffs.shape[1:]``, segment ``j`` being the Bezier control points of
    the piece on ``[breaks[j], breaks[j + 1]]``.

    The Bezier points of span [a, b] are the blossom values P_k = s[a^(degree-k), b^k]
    (Ramshaw's blossoming; de Boor's algorithm with the arguments varied level by level,
    which performs the same convex combinations as knot insertion).  All spans and all k are
    computed at once: ``degree`` vectorized steps, no loop over knots.
    """
    u = np.asarray(knots, dtype=float)
    c = np.asarray(coeffs, dtype=float)
    p = degree
    n = c.shape[0]
    inner = u[p + 1 : n]
    if p > 0 and (n - 1) % p == 0 and u[0] == u[p] and u[n] == u[-1]:
        # fastest path, the usual Bezier form: every inner break of multiplicity exactly p (the
        # inner knots in rows of p equal values), breaks strictly increasing; segment j is
        # c[j p : j p + p + 1]
        br = np.concatenate((u[p : p + 1], inner[::p], u[n : n + 1]))
        if (inner[::p] == inner[p - 1 :: p]).all() and (br[1:] > br[:-1]).all():
            m = (n - 1) // p
            seg = np.empty((m, p + 1) + c.shape[1:])
            seg[:, :p] = c[: m * p].reshape((m, p) + c.shape[1:])
            seg[:, p] = c[p::p]
            return br, seg
    L = np.arange(p, n)
    L = L[u[L] < u[L + 1]]  # non-empty spans inside the domain
    a, b = u[L], u[L + 1]
    m = L.size
    # fast path: already in Bezier form (clamped ends, every inner break of multiplicity >= p)
    if u[0] == u[p] and u[n] == u[-1] and (inner.size == 0 or _min_run(inner) >= p):
        take = (L - p)[:, None] + np.arange(p + 1)[None, :]
        return np.concatenate([a, b[-1:]]), c[take]
    k = np.arange(p + 1)
    r = np.arange(1, p + 1)
    # X[j, k, r-1]: the r-th blossom argument, a for r <= p - k, b otherwise
    X = np.where(r[None, None, :] <= (p - k)[None, :, None], a[:, None, None], b[:, None, None])
    idx = L[:, None] - p + np.arange(p + 1)[None, :]  # (m, p+1) global indices of c
    D = np.broadcast_to(c[idx][:, None], (m, p + 1, p + 1) + c.shape[1:]).copy()
    extra = (1,) * (c.ndim - 1)
    for lev in range(1, p + 1):
        ii = np.arange(lev, p + 1)  # local indices updated at this level
        gi = idx[:, ii]  # (m, q) global i
        lo, hi = u[gi], u[gi + p + 1 - lev]
        alpha = (X[:, :, lev - 1][:, :, None] - lo[:, None, :]) / (hi - lo)[:, None, :]
        alpha = alpha.reshape(alpha.shape + extra)
        D[:, :, ii] = (1.0 - alpha) * D[:, :, ii - 1] + alpha * D[:, :, ii]
    segments = D[:, :, p]
    breaks = np.concatenate([a, b[-1:]])
    return breaks, segments


def from_bezier_segments(breaks: ArrayLike, segments: ArrayLike, degree: int) -> tuple[NDArray, NDArray]:
    """Spline with knot multiplicity ``degree`` at every inner break from Bezier segments.

    Consecutive segments must share their joint control point (C0); the shared points are
    averaged to absorb rounding.  Returns ``(knots, coeffs)``.
    """
    br = np.asarray(breaks, dtype=float)
    seg = np.asarray(segments, dtype=float)
    p = degree
    m = seg.shape[0]
    if m == 0:
        raise InvalidInputError("segments: at least one Bezier segment is needed")
    scale = max(1.0, float(np.abs(seg).max()))
    flat = seg.reshape(m, p + 1, -1)
    jump = np.abs(flat[:-1, p] - flat[1:, 0]).max(axis=1, initial=0.0) > 1e-9 * scale
    # coefficients: segment 0 whole, then each later segment without its first point unless
    # the joint is a jump (multiplicity p + 1 keeps both points)
    parts = [seg[0]]
    knots = [np.full(p + 1, br[0])]
    for j in range(1, m):
        if jump[j - 1]:
            parts.append(seg[j])
            knots.append(np.full(p + 1, br[j]))
        else:
            parts[-1] = parts[-1].copy()
            parts[-1][-1] = 0.5 * (seg[j - 1, p] + seg[j, 0])
            parts.append(seg[j, 1:])
            knots.append(np.full(p, br[j]))
    knots.append(np.full(p + 1, br[-1]))
    return np.concatenate(knots), np.concatenate(parts)


def subdivide(
    knots: ArrayLike, coeffs: ArrayLike, degree: int, x: float
) -> tuple[tuple[NDArray, NDArray], tuple[NDArray, NDArray]]:
    """Split the spline at an inner parameter ``x`` into two clamped splines."""
    u, c = clamp(knots, coeffs, degree)
    p = degree
    a, b = domain(u, p)
    if not (a < x < b):
        raise InvalidInputError(f"x: subdivision parameter {x} must lie inside ({a}, {b})")
    s = int(np.count_nonzero(u == x))
    if s < p:
        u, c = insert_knot(u, c, p, x, p - s)
    last = int(np.searchsorted(u, x, side="right"))  # one past the last x
    first = int(np.searchsorted(u, x, side="left"))  # first x
    left_c = c[:first]  # c[first - 1] is the left limit at x
    right_c = c[last - 1 - p :]  # c[last - 1 - p] is the right limit at x
    left_u = np.concatenate([u[:first], np.full(p + 1, x)])
    right_u = np.concatenate([np.full(p + 1, x), u[last:]])
    return (left_u, np.array(left_c)), (right_u, np.array(right_c))


def de_casteljau_split(ctrl: ArrayLike, s: ArrayLike = 0.5, axis: int = 0) -> tuple[NDArray, NDArray]:
    """Split Bezier control points at local parameter ``s`` (de Casteljau).

    ``ctrl`` holds the ``degree + 1`` control points along ``axis``; any other axes are batch or
    coefficient axes.  ``s`` is a scalar or an array broadcasting against the axes *before*
    ``axis`` (one parameter per batch entry).  Returns ``(left, right)`` of ``ctrl``'s shape.
    """
    P = np.moveaxis(np.asarray(ctrl, dtype=float), axis, 0)
    s = np.asarray(s, dtype=float)
    if s.ndim:
        # batch axes were before `axis`: after moveaxis they follow the control axis
        s = s.reshape(s.shape + (1,) * (P.ndim - 1 - s.ndim))
    p = P.shape[0] - 1
    left = [P[0]]
    right = [P[p]]
    Q = P
    for _ in range(p):
        Q = (1.0 - s) * Q[:-1] + s * Q[1:]
        left.append(Q[0])
        right.append(Q[-1])
    axis = axis % (P.ndim)
    return np.stack(left, axis=axis), np.stack(right[::-1], axis=axis)


def halve_segments(
    breaks: ArrayLike, segments: ArrayLike, mask: ArrayLike
) -> tuple[NDArray, NDArray]:
    """Halve the Bezier segments selected by ``mask`` (de Casteljau at 1/2).

    ``segments`` (m, degree + 1, ...) on the spans of ``breaks`` (m + 1,); ``mask`` (m,) bool.
    Returns ``(breaks, segments)`` of the same spline with every selected span replaced by its
    two halves, spans in increasing order.
    """
    br = np.asarray(breaks, dtype=float)
    seg = np.asarray(segments, dtype=float)
    bad = np.asarray(mask, dtype=bool)
    left, right = de_casteljau_split(seg[bad], 0.5, axis=1)
    mid = 0.5 * (br[:-1][bad] + br[1:][bad])
    starts = np.concatenate([br[:-1][~bad], br[:-1][bad], mid])
    segs = np.concatenate([seg[~bad], left, right])
    order = np.argsort(starts, kind="stable")
    return np.concatenate([starts[order], br[-1:]]), segs[order]


def bezier_elevate(ctrl: ArrayLike, axis: int = 0) -> NDArray:
    """Raise the degree of Bezier control points by one (same curve)."""
    P = np.moveaxis(np.asarray(ctrl, dtype=float), axis, 0)
    p = P.shape[0] - 1
    i = np.arange(1, p + 1).reshape((-1,) + (1,) * (P.ndim - 1)) / (p + 1)
    Q = np.concatenate([P[:1], i * P[:-1] + (1 - i) * P[1:], P[-1:]])
    return np.moveaxis(Q, 0, axis)


def greville(knots: ArrayLike, degree: int) -> NDArray:
    """Greville abscissae (knot averages) of the basis; valid collocation sites."""
    u = np.asarray(knots, dtype=float)
    n = len(u) - degree - 1
    if degree == 0:
        return 0.5 * (u[:-1] + u[1:])
    win = np.lib.stride_tricks.sliding_window_view(u[1:-1], degree)[:n]
    return win.mean(axis=1)


def _collocate(knots: NDArray, degree: int, values_at: Callable[[NDArray], NDArray]) -> NDArray:
    """Coefficients on ``knots`` of the spline whose values are ``values_at(x)``.

    Exact (up to rounding) when the function lies in the spline space: collocation at the
    Greville abscissae satisfies the Schoenberg-Whitney conditions.
    """
    x = greville(knots, degree)
    a, b = domain(knots, degree)
    x = np.clip(x, a, b)
    y = np.asarray(values_at(x), dtype=float)
    from scipy.interpolate import make_interp_spline  # the banded collocation solver, when used

    return make_interp_spline(x, y, k=degree, t=knots).c


def _raised_knots(knots: NDArray, degree: int, new_degree: int, cont: dict[float, int]) -> NDArray:
    a, b = domain(knots, degree)
    inner = []
    for x, k in sorted(cont.items()):
        m = new_degree - k
        if m > 0:
            inner.extend([x] * m)
    return np.concatenate([np.full(new_degree + 1, a), inner, np.full(new_degree + 1, b)])


def _continuity(knots: NDArray, degree: int) -> dict[float, int]:
    """Continuity order C^k at each inner break (k = degree - multiplicity)."""
    u = np.asarray(knots, dtype=float)
    a, b = domain(u, degree)
    vals, counts = np.unique(u[(u > a) & (u < b)], return_counts=True)
    return {float(v): degree - int(m) for v, m in zip(vals, counts)}


def _jumps(knots: NDArray, degree: int) -> list[float]:
    """Inner breaks where the spline may jump (multiplicity degree + 1)."""
    return [x for x, k in _continuity(knots, degree).items() if k < 0]


def _split_at(knots: NDArray, coeffs: NDArray, degree: int, xs: list[float]) -> list[tuple[NDArray, NDArray]]:
    pieces = []
    u, c = clamp(knots, coeffs, degree)
    for x in sorted(xs):
        (ul, cl), (u, c) = subdivide(u, c, degree, x)
        pieces.append((ul, cl))
    pieces.append((u, c))
    return pieces


def _join(pieces: list[tuple[NDArray, NDArray]], degree: int) -> tuple[NDArray, NDArray]:
    """Concatenate clamped splines on consecutive domains (a jump at each joint)."""
    u = pieces[0][0][: -(degree + 1)]
    c = [pieces[0][1]]
    for k, (uk, ck) in enumerate(pieces[1:], start=1):
        u = np.concatenate([u, uk[: len(uk) - (degree + 1) if k < len(pieces) - 1 else len(uk)]])
        c.append(ck)
    return u, np.concatenate(c)


def elevate_degree(knots: ArrayLike, coeffs: ArrayLike, degree: int, times: int = 1) -> tuple[NDArray, NDArray]:
    """Represent the spline with degree ``degree + times`` (each inner knot's multiplicity grows
    by ``times``, so the continuity is kept).  Returns ``(knots, coeffs)``."""
    u, c = clamp(knots, coeffs, degree)
    jumps = _jumps(u, degree)
    if jumps:
        pieces = [elevate_degree(uk, ck, degree, times) for uk, ck in _split_at(u, c, degree, jumps)]
        return _join(pieces, degree + times)
    q = degree + times
    cont = _continuity(u, degree)
    uu = _raised_knots(u, degree, q, cont)
    coeffs_new = _collocate(uu, q, lambda x: evaluate(u, c, degree, x))
    return uu, coeffs_new


def product(
    knots_a: ArrayLike,
    coeffs_a: ArrayLike,
    degree_a: int,
    knots_b: ArrayLike,
    coeffs_b: ArrayLike,
    degree_b: int,
    op: Callable[[NDArray, NDArray], NDArray] | None = None,
) -> tuple[NDArray, NDArray, int]:
    """Product of two splines on the same domain under a bilinear ``op``.

    ``op(A, B)`` maps values of shape ``(N,) + coeffs_a.shape[1:]`` and
    ``(N,) + coeffs_b.shape[1:]`` to the product's values (default: elementwise ``A * B``); it
    must be bilinear, as the matrix products and quadratic maps of kinematics are.  The
    product has degree ``degree_a + degree_b`` and, at every break, the lower continuity of the
    two factors.  Returns ``(knots, coeffs, degree)``.
    """
    ua, ca = clamp(knots_a, coeffs_a, degree_a)
    ub, cb = clamp(knots_b, coeffs_b, degree_b)
    da, db = domain(ua, degree_a), domain(ub, degree_b)
    if not np.allclose(da, db, rtol=_REL, atol=0):
        raise InvalidInputError(f"product: factor domains differ ({da} and {db})")
    op = op or (lambda A, B: A * B)
    q = degree_a + degree_b
    jumps = sorted(set(_jumps(ua, degree_a)) | set(_jumps(ub, degree_b)))
    if jumps:
        pa = _split_at(ua, ca, degree_a, jumps)
        pb = _split_at(ub, cb, degree_b, jumps)
        pieces = [product(ka, cka, degree_a, kb, ckb, degree_b, op)[:2] for (ka, cka), (kb, ckb) in zip(pa, pb)]
        return (*_join(pieces, q), q)
    conta, contb = _continuity(ua, degree_a), _continuity(ub, degree_b)
    cont: dict[float, int] = {}
    for x in set(conta) | set(contb):
        cont[x] = min(conta.get(x, degree_a + 99), contb.get(x, degree_b + 99))
    cont = {x: min(k, q) for x, k in cont.items()}
    uu = _raised_knots(ua, degree_a, q, cont)
    coeffs = _collocate(
        uu, q, lambda x: op(evaluate(ua, ca, degree_a, x), evaluate(ub, cb, degree_b, x))
    )
    return uu, coeffs, q


def bezier_product(
    ctrl_a: ArrayLike, ctrl_b: ArrayLike, op: Callable[[NDArray, NDArray], NDArray], axis: int = 0
) -> NDArray:
    """Bezier control points of the product of two Bezier curves under a bilinear ``op``:

        E_k = (1 / C(m + n, k)) sum_{i + j = k} C(m, i) C(n, j) op(P_i, Q_j)

    (the product formula behind Wagner's eq. 8 motions and eq. 11 of the quaternion paper).
    """
    A = np.moveaxis(np.asarray(ctrl_a, dtype=float), axis, 0)
    B = np.moveaxis(np.asarray(ctrl_b, dtype=float), axis, 0)
    m, n = A.shape[0] - 1, B.shape[0] - 1
    out = []
    for k in range(m + n + 1):
        acc = None
        for i in range(max(0, k - n), min(m, k) + 1):
            term = comb(m, i) * comb(n, k - i) * op(A[i], B[k - i])
            acc = term if acc is None else acc + term
        out.append(acc / comb(m + n, k))
    return np.moveaxis(np.stack(out), 0, axis)


def require_continuous(u: NDArray, c: NDArray, k: int) -> None:
    """Refuse a motion that jumps: for weight-first control matrices ``c`` (n, d, d) on knots
    ``u`` of degree ``k``, an inner knot of multiplicity ``k + 1`` is accepted only where the
    pieces on both sides meet (the same displacement, ``c / c[0, 0]``, up to
    :data:`~ratmotion.motions.tolerances.MEET_TOL` relative to the entries).

    Raises
    ------
    InvalidInputError
        Naming the knot and the two control positions."""
    vals, first, counts = np.unique(u, return_index=True, return_counts=True)
    a, b = u[k], u[len(c)]
    jumps = np.flatnonzero((counts > k) & (vals > a) & (vals < b))
    for v, s, m in zip(vals[jumps], first[jumps], counts[jumps]):
        left, right = c[s - 1], c[s]
        wl, wr = left[0, 0], right[0, 0]
        if wl != 0 and wr != 0:
            nl, nr = left / wl, right / wr
            size = max(1.0, float(np.abs(nl).max()), float(np.abs(nr).max()))
            if float(np.abs(nl - nr).max()) <= MEET_TOL * size:
                continue
        raise InvalidInputError(
            f"knots: inner knot {v:g} has multiplicity {int(m)} = degree + 1 and the pieces do not "
            f"meet there (control[{int(s) - 1}] and control[{int(s)}] are different positions): "
            "the motion jumps; a motion must be continuous in position (multiplicity <= degree)"
        )
