"""The lambda factors of Wagner's quartic scheme (Wagner 1995, eqs. 27-31, Remark 6, Figure 7).

Step 3 of :mod:`ratmotion.motions.quartic`.  The end points of the parabola of segment i lie on
the projection lines at signed distances ``lambda_i``, ``lambda_{i+1}``; C2 continuity of phi
is a homogeneous system in them:

* open motions: :func:`lambda_system` (eqs. 27-29, tridiagonal) and :func:`nearest_lambdas`, its
  solution nearest to (1, ..., 1) (eqs. 30-31) by either reading of eq. 31 (``LAMBDA_RULES``:
  "projection", or Remark 6's "chart", :func:`chart_point`), with a sign constraint against
  loops (Figure 7) solved by least-distance programming on :func:`nonnegative_least_squares`;
* closed motions: :func:`closed_lambda_system` (eqs. 27-29 plus the quadratic seam condition)
  and :func:`closed_lambdas` (eq. 31 choosing among the solution rays);
* where no same-sign lambda exists: :func:`adjust_velocities` and
  :func:`adjust_velocities_closed` change the angular velocities and lambda together
  (beyond the paper).
"""

from __future__ import annotations

from typing import Callable

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ratmotion.errors import InterpolationError, InvalidInputError

__all__ = [
    "LAMBDA_RULES",
    "DEFAULT_LAMBDA_RULE",
    "lambda_system",
    "nonnegative_least_squares",
    "chart_point",
    "nearest_lambdas",
    "adjust_velocities",
    "closed_lambda_system",
    "closed_lambdas",
    "adjust_velocities_closed",
]

_LAMBDA_MARGIN = 0.1
#: The readings of eq. 31 (see :func:`nearest_lambdas`).
LAMBDA_RULES: tuple[str, ...] = ("projection", "chart")
#: The reading :func:`~ratmotion.motions.quartic.interpolate_quartic` uses unless told (see its
#: docstring for why).
DEFAULT_LAMBDA_RULE = "projection"
# the largest spread (max / min) of a nearest lambda that the scheme takes without trying the
# velocity repair first (weights spread by the square); closed_lambdas drops rays spread more
_NEAREST_SPREAD = 1000.0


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
# closed (periodic) position sequences: the seam condition
# ---------------------------------------------------------------------------------------------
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
