"""The control structure of a planar rational motion given in another form (Wagner 1995,
Corollary 1 / eq. 16, eqs. 8, 14, 20), and the quasi-elliptic maps of the kinematic image.

A planar rational B-spline motion is represented by its control structure: control positions
``E_i`` (equiform matrices, weight ``w_i = E_i[0, 0]`` first) on a knot vector (eq. 9), the
:class:`~ratmotion.motions.planar.PlanarMotion`.  What gives it from other forms:

* a B-spline (or NURBS, in homogeneous coordinates) curve in the Blaschke-Gruenwald image P3:
  :meth:`PlanarMotion.from_image_curve <ratmotion.motions.planar.PlanarMotion.from_image_curve>`
  (eq. 8 and the product formula, already in :mod:`ratmotion.motions.planar`);
* a NURBS curve in the Bottema-Veldkamp image (eq. 14): :func:`motion_from_bv_curve`, whose
  control positions are the images of its control points under the inverse of eq. 14 with the
  curve's weights (eq. 20); :func:`bv_curve` is the converse;
* the representation formula of Corollary 1 (eq. 16), polynomials ``r0, r1`` (degree l),
  ``u1, u2`` (degree k) and ``u3`` (degree k - 2l):
  :func:`motion_from_rotation_polynomials` (products of Bezier pieces, eq. 16);
* a matrix polynomial ``M(t) = sum_j A_j t^j`` on an interval: :func:`motion_from_power_basis`
  (the Bernstein form of the matrix entries);
* the same motion seen from other frames, ``B M(t) A``: :func:`change_frames`.

Not implemented: the existence part of Corollary 1, the decomposition of a given motion into
``r0, r1, u1, u2, u3``.  It needs the root multiplicities of the complex polynomial
``b + i c = u3 (r0 + i r1)^2`` of the rotation block (``u3`` takes the conjugate root pairs
shared by ``b + i c`` and its conjugate, ``r0 + i r1`` the square root of the rest), which is
ill-posed in floating point (a root cluster of width ``eps^(1/m)`` cannot be told from a root of
multiplicity m).  The library builds its motions in eq. 16 form directly where it needs it
(:func:`ratmotion.motions.quartic.rotation_quadratics`), and an image curve of eq. 8 is eq. 16
with ``u3 = 1``, ``r0 = d3``, ``r1 = d0``.

Quasi-elliptic motions (a decision)
-----------------------------------
The quasi-elliptic motions of P3 (Wagner, after eq. 8) are the projective maps of the image
space induced by changes of the fixed and the moving frame, ``D -> B D A``; they preserve the
absolute line ``d0 = d3 = 0`` and the quasi-elliptic distance
(:func:`~ratmotion.motions.planar.quasi_elliptic_distance`).  :func:`quasi_elliptic_map` gives
the 4x4 matrix of one such map.  They are *not* a motion type of the motion base
(:class:`~ratmotion.motions.rational.RationalMotion`): that base holds weight-first matrices
``[[w, 0], [a, L]]`` acting on points of the moved plane or space, whose weight row makes point
paths NURBS curves and control positions bound swept regions (the convex-hull property behind
every check).  A quasi-elliptic map acts on the image space, not on a moved body; it fixes a
line, not a plane at infinity, so it has no weight row, its "trajectories" are curves in P3 that
no check consumes, and a one-parameter family of them is, in the plane, just the change of
frames ``B(t) M(t) A(t)`` of a planar motion, which :class:`PlanarMotion` already represents
(for rational ``B``, ``A``: the product's control positions, :func:`change_frames` for constant
frames).
"""

from __future__ import annotations

from math import comb

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ratmotion.errors import InvalidInputError
from . import bspline as bs
from .planar import PlanarMotion, bv_to_equiform, equiform_to_bv, pose_to_image, pose_to_matrix
from .rational import NurbsCurve, float_array, require_finite

__all__ = [
    "motion_from_bv_curve",
    "bv_curve",
    "motion_from_rotation_polynomials",
    "motion_from_power_basis",
    "change_frames",
    "image_product",
    "quasi_elliptic_map",
]

Spline = tuple[ArrayLike, ArrayLike, int]


def motion_from_bv_curve(degree: int, knots: ArrayLike, points: ArrayLike, weights: ArrayLike) -> PlanarMotion:
    """The motion whose Bottema-Veldkamp image (eq. 14) is the NURBS curve with control points
    ``points`` (n, 4) = ``(e1, e2, e3, e4)`` and weights ``weights`` (n,) (eq. 20).

    The control positions are ``E_i = w_i [[1, 0, 0], [e1, e4, -e3], [e2, e3, e4]]``.  A curve
    on the cylinder ``e3^2 + e4^2 = 1`` gives a Euclidean motion; any other curve gives an
    equiform one (the moving plane changes its size).
    """
    e = float_array(points, "points")
    if e.ndim != 2 or e.shape[1] != 4:
        raise InvalidInputError(f"points: expected shape (n, 4), got {e.shape}")
    require_finite(e, "points")
    w = float_array(weights, "weights")
    if w.shape != (e.shape[0],):
        raise InvalidInputError(f"weights: expected shape ({e.shape[0]},) (one per point), got {w.shape}")
    require_finite(w, "weights")
    if np.any(w == 0):
        raise InvalidInputError(f"weights[{int(np.flatnonzero(w == 0)[0])}]: must not be zero")
    return PlanarMotion(degree, np.asarray(knots, dtype=float), bv_to_equiform(e, w))


def bv_curve(motion: PlanarMotion) -> NurbsCurve:
    """The Bottema-Veldkamp image of a motion as a NURBS curve in R^4 (eqs. 14, 20): control
    points ``equiform_to_bv(E_i)``, weights ``w_i``, the motion's knots."""
    if not isinstance(motion, PlanarMotion):
        raise InvalidInputError(f"motion: expected a PlanarMotion, got {type(motion).__name__}")
    if np.any(motion.weights == 0):
        raise InvalidInputError("motion: a control weight is zero (no Bottema-Veldkamp control point)")
    return NurbsCurve(motion.degree, motion.knots, equiform_to_bv(motion.control), motion.weights.copy())


def _spline(f: Spline, name: str) -> tuple[NDArray, NDArray, int]:
    try:
        u, c, k = f
    except (TypeError, ValueError):
        raise InvalidInputError(f"{name}: expected a (knots, coeffs, degree) triple") from None
    c = float_array(c, name)
    if c.ndim != 1:
        raise InvalidInputError(f"{name}: coefficients must be one-dimensional, got shape {c.shape}")
    require_finite(c, name)
    if not isinstance(k, (int, np.integer)) or isinstance(k, bool) or k < 0:
        raise InvalidInputError(f"{name}: degree must be an integer >= 0, got {k!r}")
    return bs.validate_knots(u, c.size, int(k), name=f"{name} knots"), c, int(k)


def _on_breaks(f: tuple[NDArray, NDArray, int], breaks: NDArray) -> NDArray:
    """Bezier coefficients (m, k + 1) of a scalar spline on the pieces between ``breaks``."""
    u, c, k = f
    if k == 0:  # piecewise constant: its value on each piece
        mid = 0.5 * (breaks[:-1] + breaks[1:])
        return bs.evaluate(u, c, 0, mid)[:, None]
    for x in breaks[1:-1]:
        s = int(np.count_nonzero(u == x))
        if s < k:
            u, c = bs.insert_knot(u, c, k, float(x), k - s)
    br, seg = bs.bezier_segments(u, c, k)
    if br.shape != breaks.shape or not np.array_equal(br, breaks):
        raise InvalidInputError("factors: the Bezier pieces do not fit the common break points")
    return seg


def _elevate(seg: NDArray, q: int) -> NDArray:
    while seg.shape[1] - 1 < q:
        seg = bs.bezier_elevate(seg, axis=1)
    return seg


def motion_from_rotation_polynomials(r0: Spline, r1: Spline, u1: Spline, u2: Spline,
                                     u3: Spline | None = None) -> PlanarMotion:
    """The motion of the representation formula of Corollary 1 (Wagner eq. 16):

        M = [[u3 (r0^2 + r1^2), 0, 0],
             [u1, u3 (r0^2 - r1^2), -2 u3 r0 r1],
             [u2, 2 u3 r0 r1,        u3 (r0^2 - r1^2)]]

    (``tan(phi / 2) = r1 / r0``).  Each argument is a scalar B-spline ``(knots, coeffs,
    degree)``, all on the same domain; ``u3`` defaults to the constant 1.  The result is in
    Bezier form on the union of the factors' break points, of degree
    ``max(deg u3 + 2 max(deg r0, deg r1), deg u1, deg u2)``; its control positions come from the
    Bernstein product formula on each piece.
    """
    f = {"r0": r0, "r1": r1, "u1": u1, "u2": u2}
    sp = {k: _spline(v, k) for k, v in f.items()}
    if u3 is None:
        a, b = bs.domain(sp["r0"][0], sp["r0"][2])
        sp["u3"] = (np.array([a, b]), np.array([1.0]), 0)
    else:
        sp["u3"] = _spline(u3, "u3")
    doms = {k: bs.domain(v[0], v[2]) for k, v in sp.items()}
    a, b = doms["r0"]
    for k, (da, db) in doms.items():
        if not (np.isclose(da, a, rtol=1e-12, atol=0) and np.isclose(db, b, rtol=1e-12, atol=0)):
            raise InvalidInputError(f"{k}: domain [{da}, {db}] differs from r0's [{a}, {b}]")
    brk = np.unique(np.concatenate([bs.breakpoints(v[0], v[2]) for v in sp.values()]))
    brk = brk[(brk >= a) & (brk <= b)]
    brk[0], brk[-1] = a, b
    seg = {k: _on_breaks(v, brk) for k, v in sp.items()}
    lr = max(seg["r0"].shape[1], seg["r1"].shape[1]) - 1
    R0, R1 = _elevate(seg["r0"], lr), _elevate(seg["r1"], lr)
    mul = np.multiply
    p00, p11, p01 = (bs.bezier_product(x, y, mul, axis=1) for x, y in ((R0, R0), (R1, R1), (R0, R1)))
    U3 = seg["u3"]
    w, cc, ss = (bs.bezier_product(U3, x, mul, axis=1) for x in (p00 + p11, p00 - p11, 2.0 * p01))
    q = max(w.shape[1], seg["u1"].shape[1], seg["u2"].shape[1]) - 1
    w, cc, ss, U1, U2 = (_elevate(x, q) for x in (w, cc, ss, seg["u1"], seg["u2"]))
    z = np.zeros_like(w)
    ctrl = np.stack([np.stack([w, z, z], -1), np.stack([U1, cc, -ss], -1), np.stack([U2, ss, cc], -1)], -2)
    return PlanarMotion.from_bezier_segments(brk, ctrl)


def motion_from_power_basis(coeffs: ArrayLike, t_range: tuple[float, float]) -> PlanarMotion:
    """The rational Bezier motion ``M(t) = sum_j A_j t^j`` on ``t_range = (a, b)``.

    ``coeffs`` (k + 1, 3, 3) are the matrices ``A_j``; with ``t = a + h s``:
    ``M = sum_m c_m s^m``, ``c_m = h^m sum_{j >= m} C(j, m) a^(j - m) A_j``, and the Bezier
    control positions are ``E_i = sum_{m <= i} C(i, m) / C(k, m) c_m``.
    """
    A = float_array(coeffs, "coeffs")
    if A.ndim != 3 or A.shape[1:] != (3, 3) or A.shape[0] < 2:
        raise InvalidInputError(f"coeffs: expected shape (k + 1 >= 2, 3, 3), got {A.shape}")
    require_finite(A, "coeffs")
    try:
        a, b = (float(x) for x in t_range)
    except (TypeError, ValueError):
        raise InvalidInputError(f"t_range: expected two numbers (a, b), got {t_range!r}") from None
    if not (np.isfinite(a) and np.isfinite(b) and a < b):
        raise InvalidInputError(f"t_range: need finite a < b, got ({a}, {b})")
    k = A.shape[0] - 1
    h = b - a
    shift = np.array([[comb(j, m) * a ** (j - m) if j >= m else 0.0 for j in range(k + 1)]
                      for m in range(k + 1)])
    c = np.einsum("mj,jab->mab", shift, A) * (h ** np.arange(k + 1))[:, None, None]
    to_bern = np.array([[comb(i, m) / comb(k, m) if m <= i else 0.0 for m in range(k + 1)]
                        for i in range(k + 1)])
    E = np.einsum("im,mab->iab", to_bern, c)
    knots = np.concatenate([np.full(k + 1, a), np.full(k + 1, b)])
    return PlanarMotion(k, knots, E)


def change_frames(motion: PlanarMotion, fixed: ArrayLike | None = None, moving: ArrayLike | None = None) -> PlanarMotion:
    """The motion ``B M(t) A`` in other frames: ``fixed`` the pose (x, y, phi) of the old fixed
    frame in the new one (``B``), ``moving`` the pose of the new moving frame in the old one
    (``A``); control positions ``B E_i A`` (the control structure is linear)."""
    if not isinstance(motion, PlanarMotion):
        raise InvalidInputError(f"motion: expected a PlanarMotion, got {type(motion).__name__}")
    B = np.eye(3) if fixed is None else pose_to_matrix(np.reshape(float_array(fixed, "fixed"), 3))
    A = np.eye(3) if moving is None else pose_to_matrix(np.reshape(float_array(moving, "moving"), 3))
    return PlanarMotion(motion.degree, motion.knots, B @ motion.control @ A)


def _complex_parts(d: NDArray) -> tuple[NDArray, NDArray]:
    """``rho = d3 + i d0`` (rotation, ``2 e^{i phi / 2}`` for eq. 7) and ``sigma = d2 - i d1``
    (``u e^{-i phi / 2}`` with ``u = u1 + i u2``) of images (..., 4)."""
    return d[..., 3] + 1j * d[..., 0], d[..., 2] - 1j * d[..., 1]


def _from_complex(rho: NDArray, sigma: NDArray) -> NDArray:
    return np.stack([rho.imag, -sigma.imag, sigma.real, rho.real], axis=-1)


def image_product(d1: ArrayLike, d2: ArrayLike) -> NDArray:
    """The image of the product ``D(d1) D(d2)`` of two displacements (eq. 7), bilinear in the
    images: with ``rho = d3 + i d0`` and ``sigma = d2 - i d1``,
    ``(rho, sigma) = (rho1 rho2, rho1 sigma2 + sigma1 conj(rho2))`` (up to the scale of
    homogeneous images).  Shapes ``(..., 4)`` broadcast."""
    a = np.asarray(d1, dtype=float)
    b = np.asarray(d2, dtype=float)
    r1, s1 = _complex_parts(a)
    r2, s2 = _complex_parts(b)
    return _from_complex(r1 * r2, r1 * s2 + s1 * np.conj(r2))


def quasi_elliptic_map(fixed: ArrayLike | None = None, moving: ArrayLike | None = None) -> NDArray:
    """The quasi-elliptic map of the kinematic image induced by a change of frames (Wagner,
    after eq. 8): the 4x4 matrix ``Q`` with ``image(B D(d) A) = Q d`` up to scale, for every
    image ``d`` (``B``, ``A`` as in :func:`change_frames`, poses (..., 3) broadcasting, returns
    (..., 4, 4)).  ``Q`` fixes the absolute line ``d0 = d3 = 0`` and preserves the
    quasi-elliptic distance; ``D(Q d) = 16 B D(d) A`` for poses' images (eq. 7 has norm 2)."""
    fb = np.zeros(3) if fixed is None else np.asarray(float_array(fixed, "fixed"))
    fa = np.zeros(3) if moving is None else np.asarray(float_array(moving, "moving"))
    b = pose_to_image(fb)[..., None, :]
    a = pose_to_image(fa)[..., None, :]
    cols = image_product(image_product(b, np.eye(4)), a)  # (..., 4 basis, 4)
    return np.swapaxes(cols, -1, -2)
