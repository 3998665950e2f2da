"""Bezier points of the segments of Wagner's quartic scheme (Wagner 1995, eqs. 16, 21, 32-35).

Steps 4 and 5 of :mod:`ratmotion.motions.quartic`, for chosen factors lambda:

* rotation: :func:`rotation_quadratics`, the Bezier points of the quadratic ``r = (r0, r1)``
  with ``tan(phi/2) = r1 / r0`` (eqs. 16, 21), and :func:`rotation_coefficients`, the degree-4
  Bernstein coefficients of the weight ``r0^2 + r1^2`` (eq. 32) and of ``w sin phi``,
  ``w cos phi`` (:func:`bernstein_product`);
* translation: :func:`translation_points`, the outer points from the end velocities (eq. 33)
  and the inner ones from C2 continuity (eq. 34), the free point by eq. 35
  (:func:`free_point_midpoints`) or by the Bessel-like end condition
  (:func:`free_point_bessel`, at the body point :func:`least_moving_point`); for closed
  motions :func:`closed_translation_points` (eqs. 33-34 with the seam, no free point).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ratmotion.errors import InterpolationError, InvalidInputError
from ratmotion.motions.quartic_estimate import RationalQuartic, half_angle_directions

__all__ = [
    "bernstein_product",
    "rotation_quadratics",
    "rotation_coefficients",
    "translation_points",
    "free_point_midpoints",
    "free_point_bessel",
    "least_moving_point",
    "closed_translation_points",
]

_J = np.array([[0.0, -1.0], [1.0, 0.0]])


# ---------------------------------------------------------------------------------------------
# step 4: rotation and weights (eqs. 16, 21, 32)
# ---------------------------------------------------------------------------------------------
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


# ---------------------------------------------------------------------------------------------
# closed (periodic) position sequences: the translation with the seam
# ---------------------------------------------------------------------------------------------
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
