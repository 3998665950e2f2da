"""Normal-distance fitting of spherical RR dyads (ASME 1998, problem 2; Ravani & Roth 1983/84).

The dyad constraint of eq. 16 is the quadric ``f(Q) = Q^T [F] Q = 0`` of eqs. 17-18 in the image
space.  :func:`ratmotion.motions.fourbar_synthesis.fit_dyads` fits dyads by least squares on the
*algebraic* residual ``f(q)`` (``q`` a unit quaternion).  Ravani and Roth fit by the *normal*
distance instead: the residual of a displacement ``q`` is its first-order geometric distance to
the constraint surface ``f = 0`` on the unit sphere ``S^3`` of quaternions,

    ``n(q) = f(q) / |grad_T f(q)|``,   ``grad_T f(q) = 2 ([F] q - (q^T [F] q) q)``,

the algebraic residual divided by the norm of its gradient restricted to the tangent space of
``S^3`` at ``q`` (:func:`quadric_normal_residual`).  Distances on ``S^3`` are the image-space
distances of the paper (``arccos |q . r|``, half a rotation angle), so ``n`` is, to first order
in the distance, the image-space distance of ``q`` to the dyad's surface.

For a dyad ``(m, p, rho)`` the gradient has a closed form: with ``x = R(q) p`` and
``alpha = angle(x, m)``, ``f = cos alpha - cos rho`` and a rotation of ``q`` by the image-space
distance ``d`` (rotation angle ``2 d``) moves ``x`` by at most the angle ``2 d``, exactly that
much toward ``m`` about the axis ``x x m``; so ``|grad_T f| = 2 sin alpha`` and

    ``n(q) = (cos alpha - cos rho) / (2 sin alpha)``   (:func:`dyad_normal_residual`),

while the exact image-space distance to the surface is ``|alpha - rho| / 2``
(:func:`dyad_surface_distance`); both agree to first order as ``alpha -> rho``.

:func:`refine_normal` minimises ``sum_i w_i n_i^2`` over dyads from given starts (the
algebraic fit's minima, see ``fit_dyads(..., residual="normal")``).  The residual is
invariant under rotations of the fixed and of the body frame (it is a distance), and each
start is refined on its own, so the fit keeps both the frame independence and the "more
starts are never worse" property of the algebraic one.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ratmotion.errors import InvalidInputError

from .quaternion import quaternion_to_matrix

__all__ = [
    "FIT_RESIDUALS",
    "quadric_normal_residual",
    "dyad_normal_residual",
    "dyad_surface_distance",
    "check_residual",
    "refine_normal",
]

#: The residuals a dyad fit can minimise: ``"algebraic"`` (eq. 16 / 17 itself, ``Q^T F Q`` on
#: unit quaternions) or ``"normal"`` (its first-order distance on ``S^3``, Ravani & Roth).
FIT_RESIDUALS: tuple[str, ...] = ("algebraic", "normal")

#: ``sin alpha`` below this is taken as this (the displacement puts the moving pivot on the
#: fixed pivot or its antipode, where the constraint surface is farthest away).
_SIN_FLOOR = 1e-12


def check_residual(residual: str) -> str:
    """``residual`` if it is one of :data:`FIT_RESIDUALS`, else :class:`InvalidInputError`."""
    if residual not in FIT_RESIDUALS:
        raise InvalidInputError(f"residual: {residual!r} not one of {', '.join(FIT_RESIDUALS)}")
    return residual


def quadric_normal_residual(f: ArrayLike, quats: ArrayLike) -> NDArray:
    """Normal (first-order geometric) residual of quaternions on a quadric of the image space.

    Parameters
    ----------
    f : array_like, shape (..., 4, 4)
        Symmetric quadric matrices, e.g. ``[F(p, m, rho)]`` of eq. 18
        (:func:`ratmotion.motions.fourbar.dyad_matrix`), scalar last.
    quats : array_like, shape (..., 4)
        Quaternions (normalized here), broadcast against ``f``.

    Returns
    -------
    ndarray, shape broadcast(...)
        ``q^T F q / |grad_T|`` with ``grad_T = 2 (F q - (q^T F q) q)``, the gradient of the
        quadric's form on the unit sphere ``S^3`` (its component tangent to the sphere): a
        signed first-order distance (radians of ``S^3``, i.e. image-space distance) of ``q``
        to the surface ``q^T F q = 0`` on ``S^3``.  ``inf`` (with the residual's sign) where the
        tangent gradient vanishes off the surface.
    """
    f = np.asarray(f, dtype=float)
    q = np.asarray(quats, dtype=float)
    if f.shape[-2:] != (4, 4):
        raise InvalidInputError(f"f: expected shape (..., 4, 4), got {f.shape}")
    if q.shape[-1:] != (4,) or not np.all(np.isfinite(q)) or np.any(np.linalg.norm(q, axis=-1) == 0):
        raise InvalidInputError(f"quats: expected finite nonzero quaternions (..., 4), got shape {q.shape}")
    q = q / np.linalg.norm(q, axis=-1, keepdims=True)
    fq = np.einsum("...ij,...j->...i", f, q)
    val = np.sum(q * fq, axis=-1)
    grad = 2.0 * (fq - val[..., None] * q)
    norm = np.linalg.norm(grad, axis=-1)
    with np.errstate(divide="ignore", invalid="ignore"):
        out = val / norm
    return np.where(norm > 0, out, np.where(val == 0, 0.0, np.copysign(np.inf, val)))


def _angles(m: NDArray, p: NDArray, quats: ArrayLike) -> tuple[NDArray, NDArray, NDArray]:
    """``cos alpha``, ``sin alpha`` and ``alpha`` of ``x = R(q) p`` against ``m``."""
    x = quaternion_to_matrix(quats) @ p
    cos_a = np.clip(x @ m, -1.0, 1.0)
    sin_a = np.linalg.norm(np.cross(x, m), axis=-1)
    return cos_a, sin_a, np.arctan2(sin_a, cos_a)


def _dyad_args(m: ArrayLike, p: ArrayLike, rho: float) -> tuple[NDArray, NDArray, float]:
    m = np.asarray(m, dtype=float)
    p = np.asarray(p, dtype=float)
    if m.shape != (3,) or p.shape != (3,) or np.linalg.norm(m) < 1e-12 or np.linalg.norm(p) < 1e-12:
        raise InvalidInputError("m, p: expected nonzero 3-vectors")
    rho = float(rho)
    if not (0.0 < rho < np.pi):
        raise InvalidInputError(f"rho: {rho!r} not in (0, pi)")
    return m / np.linalg.norm(m), p / np.linalg.norm(p), rho


def dyad_normal_residual(m: ArrayLike, p: ArrayLike, rho: float, quats: ArrayLike) -> NDArray:
    """Normal residual of displacements for the dyad ``(m, p, rho)``, in closed form.

    ``(cos alpha - cos rho) / (2 sin alpha)`` with ``alpha = angle(R(q) p, m)``: the algebraic
    residual of eq. 16 divided by its tangent gradient ``2 sin alpha`` on ``S^3`` (module
    docstring); equal to :func:`quadric_normal_residual` of ``[F(p, m, rho)]`` (eq. 18).
    ``quats`` (..., 4) -> (...).
    """
    m, p, rho = _dyad_args(m, p, rho)
    cos_a, sin_a, _ = _angles(m, p, quats)
    return (cos_a - np.cos(rho)) / (2.0 * np.maximum(sin_a, _SIN_FLOOR))


def dyad_surface_distance(m: ArrayLike, p: ArrayLike, rho: float, quats: ArrayLike) -> NDArray:
    """Exact image-space distance of displacements to the surface of the dyad ``(m, p, rho)``.

    ``|alpha - rho| / 2``: the displacements of the dyad (eq. 16) put ``R p`` on the circle of
    angular radius ``rho`` about ``m``; a rotation by the angle ``psi`` moves ``x = R(q) p`` by
    at most ``psi``, and the rotation about ``x x m`` by ``|alpha - rho|`` reaches the circle,
    so the nearest displacement is that far in rotation angle, half of it in image space.
    ``quats`` (..., 4) -> (...).
    """
    m, p, rho = _dyad_args(m, p, rho)
    _, _, alpha = _angles(m, p, quats)
    return np.abs(alpha - rho) / 2.0


def _cross(u: NDArray, v: NDArray) -> NDArray:
    """Cross product over the last axis (broadcast), cheaper than np.cross for small arrays."""
    u = np.asarray(u, dtype=float)
    v = np.asarray(v, dtype=float)
    return np.stack(
        [u[..., 1] * v[..., 2] - u[..., 2] * v[..., 1],
         u[..., 2] * v[..., 0] - u[..., 0] * v[..., 2],
         u[..., 0] * v[..., 1] - u[..., 1] * v[..., 0]],
        axis=-1,
    )


def _unit(v: NDArray, axis: int = -1) -> NDArray:
    return v / np.linalg.norm(v, axis=axis, keepdims=True)


def _tangent_basis(v: NDArray) -> NDArray:
    """Orthonormal tangent bases (..., 3, 2) at unit vectors ``v`` (..., 3)."""
    ax = np.where(np.abs(v[..., :1]) < 0.9, np.array([1.0, 0.0, 0.0]), np.array([0.0, 1.0, 0.0]))
    t1 = _unit(_cross(v, ax))
    t2 = _cross(v, t1)
    return np.stack([t1, t2], -1)


def _damping_step(ok: NDArray, e: NDArray, en: NDArray, lam: NDArray,
                  active: NDArray) -> tuple[NDArray, NDArray, NDArray]:
    """The bookkeeping of one batched Levenberg-Marquardt step (this module's and
    ``fourbar_synthesis``'s pivot refinements): the costs ``e`` where the trial ``en`` was accepted
    (``ok``), the damping ``lam`` divided by 3 there and multiplied by 4 elsewhere (within
    [1e-12, 1e12]), and the problems still ``active`` (neither stalled nor at the largest
    damping)."""
    small = np.abs(e - en) <= 1e-30 + 1e-15 * np.abs(e)
    lam = np.clip(np.where(ok, lam / 3.0, lam * 4.0), 1e-12, 1e12)
    return np.where(ok, en, e), lam, active & ~(small | (lam >= 1e12))


def _normal_cost(rot: NDArray, p: NDArray, m: NDArray, w: NDArray):
    """For K dyads with pivots ``p, m`` (K, 3): ``a = (R_i p) . m`` (K, N), ``s = sin alpha``,
    the best ``c = cos rho`` (K,) in closed form and the cost ``sum_i w_i n_i^2`` (K,).

    ``n_i = (a_i - c) / (2 s_i)`` is linear in ``c``, so the best ``c`` is the mean of the
    ``a_i`` with weights ``w_i / s_i^2`` (it stays in [-1, 1])."""
    x = np.einsum("nij,kj->kni", rot, p)
    a = np.clip(np.einsum("kni,ki->kn", x, m), -1.0, 1.0)
    s = np.maximum(np.sqrt(np.maximum(1.0 - a * a, 0.0)), _SIN_FLOOR)
    v = w / (s * s)
    c = np.sum(v * a, axis=1) / np.sum(v, axis=1)
    r = (a - c[:, None]) / (2.0 * s)
    return x, a, s, c, np.einsum("n,kn->k", w, r * r)


def refine_normal(
    rot: ArrayLike,
    p: ArrayLike,
    m: ArrayLike,
    weights: ArrayLike | None = None,
    iters: int = 200,
    hold: ArrayLike | None = None,
) -> tuple[NDArray, NDArray, NDArray, NDArray]:
    """Dyads minimising the weighted sum of squared normal residuals, from K starts.

    Parameters
    ----------
    rot : array_like, shape (N, 3, 3)
        Rotation matrices ``R_i`` of the displacements.
    p, m : array_like, shape (K, 3)
        Starting moving and fixed pivots (unit vectors), e.g. the algebraic fit's minima.
    weights : array_like, shape (N,), optional
        Positive weights ``w_i`` (default 1).
    iters : int
        Largest number of Levenberg-Marquardt steps.
    hold : array_like of int, shape (K,), optional
        Per start: 0 refines both pivots (default), 1 keeps ``p`` as given (only ``m`` and
        ``rho`` are fitted), 2 keeps ``m`` as given.

    Returns
    -------
    p, m : ndarray, shape (K, 3)
    c : ndarray, shape (K,)
        ``cos rho``.
    cost : ndarray, shape (K,)
        ``sum_i w_i n_i^2`` with ``n_i = ((R_i p) . m - c) / (2 sin alpha_i)``
        (:func:`dyad_normal_residual`).

    Notes
    -----
    Variable projection: ``c`` is eliminated in closed form (:func:`_normal_cost`), and
    Levenberg-Marquardt runs on ``(p, m)`` in their tangent planes with Kaufman's Jacobian,
    ``d n_i / d a_i = (1 - a_i c) / (2 s_i^3)`` times ``d a_i = (R_i^T m) . dp + (R_i p) . dm``,
    projected off ``d n_i / d c = -1 / (2 s_i)``.  Each start stops on its own once its cost no
    longer decreases, so its result does not depend on the other starts of the batch, and a
    start's cost never increases (a step is taken only if it lowers it).
    """
    rot = np.asarray(rot, dtype=float)
    if rot.ndim != 3 or rot.shape[1:] != (3, 3) or not np.all(np.isfinite(rot)):
        raise InvalidInputError(f"rot: expected finite rotation matrices (N, 3, 3), got shape {rot.shape}")
    p = np.asarray(p, dtype=float)
    m = np.asarray(m, dtype=float)
    if p.ndim != 2 or p.shape[1] != 3 or m.shape != p.shape:
        raise InvalidInputError(f"p, m: expected two arrays of shape (K, 3), got {p.shape} and {m.shape}")
    if p.size and (np.any(np.linalg.norm(p, axis=1) == 0) or np.any(np.linalg.norm(m, axis=1) == 0)):
        raise InvalidInputError("p, m: zero pivot")
    p, m = _unit(p), _unit(m)
    n = rot.shape[0]
    w = np.ones(n) if weights is None else np.asarray(weights, dtype=float)
    if w.shape != (n,) or not np.all(np.isfinite(w)) or not np.all(w > 0):
        raise InvalidInputError(f"weights: expected {n} finite positive numbers")
    k = len(p)
    if k == 0:
        return p, m, np.zeros(0), np.zeros(0)
    held = np.zeros(k, dtype=int) if hold is None else np.asarray(hold)
    if held.shape != (k,) or not np.all(np.isin(held, (0, 1, 2))):
        raise InvalidInputError(f"hold: expected {k} values of 0, 1 or 2")
    held = held.astype(int)
    # 1 where a coordinate of the step (dp: 0, 1; dm: 2, 3) is free
    free = np.stack([held != 1, held != 1, held != 2, held != 2], -1).astype(float)
    sw = np.sqrt(w)
    lam = np.full(k, 1e-3)
    x, a, s, c, e = _normal_cost(rot, p, m, w)
    active = np.ones(k, dtype=bool)
    ridge = 1e-30 * np.eye(4)
    for _ in range(int(iters)):
        r = sw * (a - c[:, None]) / (2.0 * s)
        tp, tm = _tangent_basis(p), _tangent_basis(m)
        dn = sw * (1.0 - a * c[:, None]) / (2.0 * s ** 3)  # d n_i / d a_i (weighted)
        ja = np.concatenate([np.einsum("nji,kj,kia->kna", rot, m, tp),  # d a / d p: R_i^T m
                             np.einsum("kni,kia->kna", x, tm)], 2)  # d a / d m: R_i p
        jt = dn[..., None] * ja * free[:, None, :]
        jc = -(sw / (2.0 * s))[..., None]  # d n / d c, (K, N, 1)
        coef = np.einsum("kna,knb->kab", jc, jt) / np.maximum(np.einsum("kna,kna->k", jc, jc), 1e-300)[:, None, None]
        jr = jt - jc * coef
        jtj = np.einsum("kna,knb->kab", jr, jr)
        jtr = np.einsum("kna,kn->ka", jr, r)
        h = jtj + lam[:, None, None] * (np.eye(4) * np.einsum("kaa->ka", jtj)[:, :, None]) + ridge
        h = h + np.eye(4) * (1.0 - free)[:, :, None]  # a held coordinate: a zero step
        step = -np.linalg.solve(h, jtr[..., None])[..., 0] * free
        pn = _unit(p + np.einsum("kia,ka->ki", tp, step[:, :2]))
        mn = _unit(m + np.einsum("kia,ka->ki", tm, step[:, 2:]))
        xn, an, sn, cn, en = _normal_cost(rot, pn, mn, w)
        ok = (en < e) & active
        p = np.where(ok[:, None], pn, p)
        m = np.where(ok[:, None], mn, m)
        x = np.where(ok[:, None, None], xn, x)
        a = np.where(ok[:, None], an, a)
        s = np.where(ok[:, None], sn, s)
        c = np.where(ok, cn, c)
        e, lam, active = _damping_step(ok, e, en, lam, active)
        if not np.any(active):
            break
    return p, m, c, e
