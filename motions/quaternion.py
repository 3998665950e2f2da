"""Quaternion helpers for spherical and spatial rational motions.

Quaternions are stored with the scalar LAST, ``Q = (Q1, Q2, Q3, Q4)`` with ``Q4`` the scalar
part, as in the source paper (ASME 1998, eq. 1) and in ``scipy.spatial.transform.Rotation``.
A homogeneous quaternion ``Q = v q`` (``v > 0``, ``q`` a unit quaternion) represents the same
rotation as ``q``.

Two matrix conventions meet here, and only here:

* the paper's **weight-last** 4x4 form ``H(Q) = [Q+][Q-] = |Q|^2 [[R, 0], [0, 1]]``, acting on
  points ``(p1, p2, p3, p4)`` with ``p4`` the weight (eqs. 3-5, 11);
* ratmotion's **weight-first** 4x4 form ``M = [[w, 0], [d, R_num]]`` acting on points
  ``(1, x, y, z)`` with ``M[0, 0] = w = |Q|^2`` the weight, ``R_num = |Q|^2 R`` and ``d`` the
  translation numerator (Wagner, Remark 3).  Every motion object exposes only this form.

:func:`h_matrix` and :func:`bezier_control_matrices` (``weight_first=False``) return the
weight-last form; :func:`weight_last_to_first` converts once; everything else is weight-first.

Rotations of unit quaternions have exactly one implementation each, here:
:func:`quaternion_to_matrix` (with :func:`rotation_numerator`, its homogeneous numerator),
:func:`rotation_angle` (with :func:`arc_angle`, the accurate angle between directions) and
:func:`align_signs`; the rest of the package calls them.

All functions are vectorized over leading axes.
"""

from __future__ import annotations

import math

from math import comb

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ratmotion.errors import InvalidInputError

__all__ = [
    "UNIT_TOLERANCE",
    "SPLIT_THRESHOLD",
    "quat_plus",
    "quat_minus",
    "h_matrix",
    "weight_last_to_first",
    "weight_first_to_last",
    "quat_multiply",
    "quat_conjugate",
    "rotation_numerator",
    "quaternion_to_matrix",
    "arc_angle",
    "rotation_angle",
    "motion_bilinear",
    "motion_matrix",
    "bilinear_bezier_coefficients",
    "bezier_control_matrices",
    "bezier_motion_matrices",
    "normalize_quaternions",
    "align_signs",
    "split_small_steps",
]

#: Quaternions whose norm differs from 1 by at most this much are normalized (with a warning
#: by the callers); larger deviations are errors.
UNIT_TOLERANCE = 1e-6
#: Consecutive sign-aligned orientations with ``q_i . q_{i+1}`` below this are split.
SPLIT_THRESHOLD = 1e-6

# weight-last index (p1, p2, p3, p4) -> weight-first (p4, p1, p2, p3)
_PERM = np.array([3, 0, 1, 2])
_INV_PERM = np.argsort(_PERM)


def _as_quat(q: ArrayLike, name: str = "q") -> NDArray[np.float64]:
    arr = np.asarray(q, dtype=float)
    if arr.ndim < 1 or arr.shape[-1] != 4:
        raise InvalidInputError(f"{name}: expected shape (..., 4), got {arr.shape}")
    return arr


# [Q+] and [Q-] (ASME 1998, eq. 4): entry [i, j] is SIGN[i, j] * q[_MULT_INDEX[i, j]]
_MULT_INDEX = np.array([[3, 2, 1, 0], [2, 3, 0, 1], [1, 0, 3, 2], [0, 1, 2, 3]])
_PLUS_SIGN = np.array([[1.0, -1, 1, 1], [1, 1, -1, 1], [-1, 1, 1, 1], [-1, -1, -1, 1]])
_MINUS_SIGN = np.array([[1.0, -1, 1, -1], [1, 1, -1, -1], [-1, 1, 1, -1], [1, 1, 1, 1]])


def quat_plus(q: ArrayLike) -> NDArray[np.float64]:
    """Left-multiplication matrix ``[Q+]`` (ASME 1998, eq. 4): ``[Q+] p = Q p`` (Hamilton).

    ``[[q4, -q3, q2, q1], [q3, q4, -q1, q2], [-q2, q1, q4, q3], [-q1, -q2, -q3, q4]]`` for
    quaternions ``q (..., 4)``, scalar last; returns ``(..., 4, 4)``.
    """
    return _as_quat(q)[..., _MULT_INDEX] * _PLUS_SIGN


def quat_minus(q: ArrayLike) -> NDArray[np.float64]:
    """Right-multiplication-by-conjugate matrix ``[Q-]`` (ASME 1998, eq. 4): ``[Q-] p = p Q*``.

    ``[[q4, -q3, q2, -q1], [q3, q4, -q1, -q2], [-q2, q1, q4, -q3], [q1, q2, q3, q4]]`` for
    quaternions ``q (..., 4)``, scalar last; returns ``(..., 4, 4)``.
    """
    return _as_quat(q)[..., _MULT_INDEX] * _MINUS_SIGN


def h_matrix(q: ArrayLike) -> NDArray[np.float64]:
    """``H(Q) = [Q+][Q-] = |Q|^2 [[R, 0], [0, 1]]``, WEIGHT LAST (ASME 1998, eqs. 4-5), of
    homogeneous quaternions ``q (..., 4)`` (scalar last): ``(..., 4, 4)`` acting on weight-last
    points ``(p1, p2, p3, p4)``."""
    return quat_plus(q) @ quat_minus(q)


def weight_last_to_first(h: ArrayLike) -> NDArray[np.float64]:
    """Convert weight-last 4x4 matrices ``h (..., 4, 4)`` (the paper's ``H``) to ratmotion's
    weight-first form: ``M = P H P^T`` with ``P (p1, p2, p3, p4) = (p4, p1, p2, p3)``."""
    h = np.asarray(h, dtype=float)
    return h[..., _PERM, :][..., :, _PERM]


def weight_first_to_last(m: ArrayLike) -> NDArray[np.float64]:
    """Inverse of :func:`weight_last_to_first` on ``m (..., 4, 4)``."""
    m = np.asarray(m, dtype=float)
    return m[..., _INV_PERM, :][..., :, _INV_PERM]


def quat_multiply(a: ArrayLike, b: ArrayLike) -> NDArray[np.float64]:
    """Hamilton product ``a b`` of quaternions ``(..., 4)`` with the scalar last (broadcasting):
    ``(..., 4)``."""
    a = _as_quat(a, "a")
    b = _as_quat(b, "b")
    av, aw = a[..., :3], a[..., 3:]
    bv, bw = b[..., :3], b[..., 3:]
    vec = aw * bv + bw * av + np.cross(av, bv)
    sca = aw * bw - np.sum(av * bv, axis=-1, keepdims=True)
    return np.concatenate([vec, sca], axis=-1)


def quat_conjugate(q: ArrayLike) -> NDArray[np.float64]:
    """Conjugate ``Q* = (-Q1, -Q2, -Q3, Q4)`` of quaternions ``(..., 4)``."""
    q = _as_quat(q).copy()
    q[..., :3] *= -1.0
    return q


def _numerator_and_norm2(q: NDArray) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """:func:`rotation_numerator` of checked quaternions ``q (..., 4)`` and ``|q|^2``, from one
    set of the ten products ``q_i q_j``."""
    x, y, z, w = np.moveaxis(q, -1, 0)
    xx, yy, zz, ww = x * x, y * y, z * z, w * w
    xy, xz, yz, xw, yw, zw = x * y, x * z, y * z, x * w, y * w, z * w
    r = np.stack(
        [
            ww + xx - yy - zz, 2 * (xy - zw), 2 * (xz + yw),
            2 * (xy + zw), ww - xx + yy - zz, 2 * (yz - xw),
            2 * (xz - yw), 2 * (yz + xw), ww - xx - yy + zz,
        ],
        -1,
    )
    return r.reshape(x.shape + (3, 3)), xx + yy + zz + ww


def rotation_numerator(q: ArrayLike) -> NDArray[np.float64]:
    """``R_num(Q) = |Q|^2 R(Q / |Q|)``, the upper-left 3x3 block of ``H(Q)`` (eq. 5).

    The closed form, quadratic in ``q = (x, y, z, w)`` (scalar last)::

        [[w2 + x2 - y2 - z2, 2 (xy - zw),        2 (xz + yw)],
         [2 (xy + zw),       w2 - x2 + y2 - z2,  2 (yz - xw)],
         [2 (xz - yw),       2 (yz + xw),        w2 - x2 - y2 + z2]]

    Parameters
    ----------
    q : (..., 4) float
        Homogeneous quaternions, scalar last.

    Returns
    -------
    (..., 3, 3) float
        For unit ``q`` the rotation matrix.
    """
    return _numerator_and_norm2(_as_quat(q))[0]


def _zero_index(name: str, zero: NDArray[np.bool_]) -> str:
    """``name[i, j]`` of the first True entry of ``zero`` (``name`` alone for a scalar)."""
    if zero.ndim == 0:
        return name
    return f"{name}[{', '.join(str(int(i)) for i in np.argwhere(zero)[0])}]"


def quaternion_to_matrix(q: ArrayLike, name: str = "q") -> NDArray[np.float64]:
    """Rotation matrices ``R(q / |q|)`` of homogeneous quaternions, scalar last.

    The quaternion is normalized: the result is :func:`rotation_numerator` divided by
    ``|q|^2`` (no square root), so ``q`` and ``v q`` (``v != 0``) give the same rotation and a
    unit ``q`` gives the usual matrix with ``R @ x = vec(q x q*)``.

    Parameters
    ----------
    q : (..., 4) float
        Nonzero quaternions ``(qx, qy, qz, qw)``; non-finite entries give non-finite rows.
    name : str
        Argument name used in error messages.

    Returns
    -------
    (..., 3, 3) float

    Raises
    ------
    InvalidInputError
        For a last axis other than 4 or a zero quaternion (naming its index).
    """
    r, n = _numerator_and_norm2(_as_quat(q, name))
    if not n.all():
        zero = np.asarray(n == 0.0)
        raise InvalidInputError(f"{_zero_index(name, zero)}: zero quaternion has no rotation")
    return r / n[..., None, None]


#: Vectors whose norm is within about this of 1 are unit to rounding and are used as they are.
_UNIT_TO_ROUNDING = 4.0 * np.finfo(float).eps


def _directions(a: ArrayLike, name: str, what: str = "vector") -> NDArray[np.float64]:
    """``a / |a|`` along the last axis; zero vectors are refused by index.

    Vectors unit to rounding (``| |a|^2 - 1 | <= 8 eps``, about ``| |a| - 1 | <= 4 eps``) are
    returned unchanged: dividing them would round every component, an error of about 1e-16
    across the direction that dominates the difference of two directions at tiny angles,
    whereas their own deviation from unit length is radial and enters the angle only
    quadratically.
    """
    a = np.asarray(a, dtype=float)
    if a.ndim < 1:
        raise InvalidInputError(f"{name}: expected a {what} (..., k), got a scalar")
    n2 = np.einsum("...i,...i->...", a, a)
    if not n2.all():
        zero = np.asarray(n2 == 0.0)
        raise InvalidInputError(f"{_zero_index(name, zero)}: zero {what} has no direction")
    off = np.abs(n2 - 1.0) > 2.0 * _UNIT_TO_ROUNDING  # | |a|^2 - 1 | ~ 2 | |a| - 1 |
    if off.any():
        a = a / np.where(off, np.sqrt(n2), 1.0)[..., None]
    return a


def _half_atan2(ua: NDArray, ub: NDArray) -> NDArray[np.float64]:
    """``atan2(|ua - ub|, |ua + ub|)``: half the angle between unit vectors."""
    d = ua - ub
    s = ua + ub
    return np.arctan2(
        np.sqrt(np.einsum("...i,...i->...", d, d)), np.sqrt(np.einsum("...i,...i->...", s, s))
    )


def arc_angle(a: ArrayLike, b: ArrayLike) -> NDArray[np.float64]:
    """Angle in ``[0, pi]`` between the directions of vectors ``a`` and ``b`` (broadcasting).

    ``2 atan2(|a' - b'|, |a' + b'|)`` of the directions ``a' = a / |a|``, ``b' = b / |b|``
    (vectors unit to rounding are used as they are): accurate for every angle, where
    ``arccos(a' . b')`` loses half the digits near 0 and near pi (rounding the dot product
    alone moves ``arccos`` by up to about 1.5e-8 there).  Used for great-circle arcs of unit
    3-vectors and, through :func:`rotation_angle`, for unit quaternions.

    Parameters
    ----------
    a, b : (..., k) float
        Nonzero vectors of one length ``k``.

    Returns
    -------
    broadcast(a, b).shape[:-1] float
        Radians.

    Raises
    ------
    InvalidInputError
        For scalars, different lengths ``k`` or a zero vector (naming its index).
    """
    ua = _directions(a, "a")
    ub = _directions(b, "b")
    if ua.shape[-1] != ub.shape[-1]:
        raise InvalidInputError(f"a, b: vectors of lengths {ua.shape[-1]} and {ub.shape[-1]}")
    return 2.0 * _half_atan2(ua, ub)


def rotation_angle(qa: ArrayLike, qb: ArrayLike) -> NDArray[np.float64]:
    """Angle in ``[0, pi]`` of the relative rotation ``R(qa)^T R(qb)`` (broadcasting).

    With ``s = sign(qa . qb)`` (``+1`` at 0) the angle between the unit quaternions ``qa`` and
    ``s qb`` is half the rotation angle, so the result is
    ``2 arc_angle(qa, s qb) = 4 atan2(|qa' - s qb'|, |qa' + s qb'|)`` of the normalized
    quaternions: accurate to rounding from tiny angles (where ``2 arccos |qa . qb|`` is off by
    up to about 3e-8 from rounding the dot product) up to pi; ``q`` and ``-q`` (and any
    ``v q``, ``v != 0``) give the same angles.

    Parameters
    ----------
    qa, qb : (..., 4) float
        Nonzero quaternions, scalar last.

    Returns
    -------
    broadcast(qa, qb).shape[:-1] float
        Radians.

    Raises
    ------
    InvalidInputError
        For a last axis other than 4 or a zero quaternion.
    """
    if np.ndim(qa) == 1 and np.ndim(qb) == 1 and len(qa) == 4 and len(qb) == 4:
        return _rotation_angle_one(qa, qb)
    ua = _directions(_as_quat(qa, "qa"), "qa", "quaternion")
    ub = _directions(_as_quat(qb, "qb"), "qb", "quaternion")
    sb = np.where(np.einsum("...i,...i->...", ua, ub) < 0.0, -1.0, 1.0)[..., None] * ub
    return 4.0 * _half_atan2(ua, sb)


def _rotation_angle_one(qa: ArrayLike, qb: ArrayLike) -> np.float64:
    """:func:`rotation_angle` of one pair, in scalar arithmetic (the same formula; a planner's
    segment checks call it once per segment, where numpy's per-call overhead dominates)."""
    a = [float(x) for x in qa]
    b = [float(x) for x in qb]
    units = []
    for name, q in (("qa", a), ("qb", b)):
        n2 = q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3]
        if n2 == 0.0:
            raise InvalidInputError(f"{name}: zero quaternion has no direction")
        # as _directions: a quaternion unit to rounding is used as it is
        units.append(q if abs(n2 - 1.0) <= 2.0 * _UNIT_TO_ROUNDING else [x / math.sqrt(n2) for x in q])
    a, b = units
    if a[0] * b[0] + a[1] * b[1] + a[2] * b[2] + a[3] * b[3] < 0.0:
        b = [-x for x in b]
    minus = math.sqrt(sum((x - y) * (x - y) for x, y in zip(a, b)))
    plus = math.sqrt(sum((x + y) * (x + y) for x, y in zip(a, b)))
    return np.float64(4.0 * math.atan2(minus, plus))


def motion_bilinear(
    qa: ArrayLike, qb: ArrayLike, qda: ArrayLike | None = None
) -> NDArray[np.float64]:
    """Polarized (bilinear) form of :func:`motion_matrix`, weight first.

    ``B(X_a, X_b) = [[Qa . Qb, 0], [vec(2 Q_d,a Qb*), R([Qa+][Qb-])]]`` with ``X = (Q, Q_d)``:
    linear in ``X_a`` and in ``X_b``, and ``B(X, X) = motion_matrix(Q, Q_d)``.  The entries that
    vanish identically (the first row beyond the weight and, without ``qda``, the first
    column) are set to exact zeros.

    Parameters
    ----------
    qa, qb : (..., 4) float
        Rotation quaternions of the two arguments (broadcasting).
    qda : (..., 4) float or None
        Translation quaternion of the first argument.

    Returns
    -------
    (..., 4, 4) float
    """
    m = weight_last_to_first(quat_plus(qa) @ quat_minus(qb))
    m[..., 0, 1:] = 0.0
    m[..., 1:, 0] = 0.0
    if qda is not None:
        d = 2.0 * quat_multiply(qda, quat_conjugate(qb))[..., :3]
        m = m + np.zeros(d.shape[:-1] + (4, 4))
        m[..., 1:, 0] = d
    return m


def motion_matrix(q: ArrayLike, qd: ArrayLike | None = None) -> NDArray[np.float64]:
    """Weight-first rigid motion matrix of a homogeneous quaternion and a translation quaternion.

    ``M = [[|Q|^2, 0], [vec(2 Q_d Q*), R_num(Q)]]`` (Wagner, Remark 3, with eq. 5); normalized,
    it rotates by ``Q / |Q|`` and translates by ``vec(2 Q_d Q*) / |Q|^2``.  With
    ``Q_d = p Q / 2`` (``p`` a pure quaternion) the translation is exactly ``p``.

    Parameters
    ----------
    q : (..., 4) float
        Homogeneous rotation quaternions, scalar last.
    qd : (..., 4) float or None
        Translation quaternions (``None``: no translation, a spherical motion).

    Returns
    -------
    (..., 4, 4) float
        Weight first: ``M @ (1, x, y, z)``.
    """
    q = _as_quat(q)
    if qd is not None:
        qd = _as_quat(qd, "qd")
    return motion_bilinear(q, q, qd)


def bilinear_bezier_coefficients(n: int) -> NDArray[np.float64]:
    """Weights ``c[i, j, k] = C(n, i) C(n, j) / C(2n, k)`` if ``i + j = k``, else 0 (eq. 11).

    The product of two degree-``n`` Bezier polynomials with coefficients ``a_i`` and ``b_j``
    under a bilinear map ``f`` has degree-``2n`` Bezier coefficients
    ``sum_{ij} c[i, j, k] f(a_i, b_j)``.

    Parameters
    ----------
    n : int
        Degree of the factors.

    Returns
    -------
    (n + 1, n + 1, 2 n + 1) float
    """
    c = np.zeros((n + 1, n + 1, 2 * n + 1))
    for i in range(n + 1):
        for j in range(n + 1):
            c[i, j, i + j] = comb(n, i) * comb(n, j) / comb(2 * n, i + j)
    return c


def _bezier_quaternions(q: ArrayLike) -> NDArray[np.float64]:
    """Bezier control quaternions ``(..., n + 1, 4)`` checked (argument ``bezier_quaternions``)."""
    qb = _as_quat(q, "bezier_quaternions")
    if qb.ndim < 2:
        raise InvalidInputError(f"bezier_quaternions: expected shape (..., n + 1, 4), got {qb.shape}")
    return qb


def bezier_control_matrices(
    bezier_quaternions: ArrayLike, *, weight_first: bool = True
) -> NDArray[np.float64]:
    """Bezier control matrices ``H_k`` of a Bezier quaternion curve (ASME 1998, eq. 11).

    ``H_k = (1 / C(2n, k)) sum_{i + j = k} C(n, i) C(n, j) [Q_i+][Q_j-]``, ``k = 0..2n``, so that
    ``H(Q(t)) = sum_k B^{2n}_k(t) H_k`` (eq. 12).

    Parameters
    ----------
    bezier_quaternions : (..., n + 1, 4) float
        Bezier control quaternions ``Q_0..Q_n`` (scalar last), leading axes e.g. segments.
    weight_first : bool
        Return ratmotion's weight-first form (default; structural zeros exact) or the paper's
        weight-last ``H_k``: ``(..., 2 n + 1, 4, 4)``.
    """
    qb = _bezier_quaternions(bezier_quaternions)
    if weight_first:
        return bezier_motion_matrices(qb, None)
    n = qb.shape[-2] - 1
    c = bilinear_bezier_coefficients(n)
    prod = np.einsum("...iab,...jbc->...ijac", quat_plus(qb), quat_minus(qb))
    return np.einsum("ijk,...ijac->...kac", c, prod)


def bezier_motion_matrices(
    bezier_quaternions: ArrayLike, bezier_translation: ArrayLike | None = None
) -> NDArray[np.float64]:
    """Weight-first Bezier control matrices of a spatial Bezier motion (eq. 11 + Remark 3).

    ``M_k = (1 / C(2n, k)) sum_{i + j = k} C(n, i) C(n, j) B(X_i, X_j)`` with the bilinear form
    ``B`` of :func:`motion_bilinear` (``X_i = (Q_i, Q_d,i)``): the rotation block and weight
    are eq. 11 in weight-first order, the translation column is
    ``d_k = sum_{i+j=k} C(n,i) C(n,j) / C(2n,k) vec(2 Q_d,i Q_j*)``; then
    ``motion_matrix(Q(t), Q_d(t)) = sum_k B^{2n}_k(t) M_k``.

    Parameters
    ----------
    bezier_quaternions : (..., n + 1, 4) float
        Bezier control quaternions of ``Q``.
    bezier_translation : (..., n + 1, 4) float or None
        Bezier control quaternions of ``Q_d`` (same shape), or ``None``.

    Returns ``(..., 2 n + 1, 4, 4)``.
    """
    qb = _bezier_quaternions(bezier_quaternions)
    qda = None
    if bezier_translation is not None:
        qd = _as_quat(bezier_translation, "bezier_translation")
        if qd.shape != qb.shape:
            raise InvalidInputError(
                f"bezier_translation: shape {qd.shape} differs from bezier_quaternions {qb.shape}"
            )
        qda = qd[..., :, None, :]
    n = qb.shape[-2] - 1
    c = bilinear_bezier_coefficients(n)
    pair = motion_bilinear(qb[..., :, None, :], qb[..., None, :, :], qda)
    return np.einsum("ijk,...ijab->...kab", c, pair)


def normalize_quaternions(
    q: ArrayLike, *, tol: float = UNIT_TOLERANCE, name: str = "quaternions"
) -> tuple[NDArray[np.float64], NDArray[np.bool_]]:
    """Check that quaternions are unit and normalize those within ``tol`` of unit length.

    Parameters
    ----------
    q : (n, 4) float
        Quaternions, scalar last.
    tol : float
        Allowed deviation ``| |q| - 1 |`` for silent repair (callers warn).
    name : str
        Argument name used in error messages.

    Returns
    -------
    unit : (n, 4) float
        Unit quaternions.
    changed : (n,) bool
        Which entries were not unit to rounding (``| |q| - 1 | > 1e-12``) and were normalized.

    Raises
    ------
    InvalidInputError
        Wrong shape, non-finite entries, zero or clearly non-unit quaternions; the message
        names the first offending index and its norm.
    """
    arr = np.asarray(q, dtype=float)
    if arr.ndim != 2 or arr.shape[1] != 4:
        raise InvalidInputError(f"{name}: expected shape (n, 4), got {arr.shape}")
    bad = ~np.all(np.isfinite(arr), axis=1)
    if bad.any():
        i = int(np.flatnonzero(bad)[0])
        raise InvalidInputError(f"{name}[{i}]: non-finite quaternion {arr[i].tolist()}")
    norm = np.linalg.norm(arr, axis=1)
    off = np.abs(norm - 1.0)
    bad = off > tol
    if bad.any():
        i = int(np.flatnonzero(bad)[0])
        what = "zero" if norm[i] == 0.0 else "non-unit"
        raise InvalidInputError(
            f"{name}[{i}]: {what} quaternion {arr[i].tolist()} (norm {norm[i]:.9g}, "
            f"allowed deviation from 1 is {tol:g})"
        )
    changed = off > 1e-12
    return arr / norm[:, None], changed


def align_signs(q: ArrayLike) -> NDArray[np.float64]:
    """Re-sign sequences of orientations so that ``q_i . q_{i+1} >= 0`` (ASME 1998, eq. 6).

    The first quaternion keeps its sign; ``s_{i+1} = s_i sign(q_i . q_{i+1})`` (``sign(0) = 1``),
    computed as a cumulative product.  Each step then turns by at most pi.  Every row is
    ``+-`` its input row (the same rotation), exactly.

    Parameters
    ----------
    q : (..., n, 4) float
        Sequences along the second-to-last axis (leading axes: independent sequences).

    Returns
    -------
    (..., n, 4) float

    Raises
    ------
    InvalidInputError
        For a last axis other than 4 or no sequence axis.
    """
    q = _as_quat(q)
    if q.ndim < 2:
        raise InvalidInputError(f"q: expected shape (..., n, 4), got {q.shape}")
    if q.shape[-2] < 2:
        return q.copy()
    dots = np.sum(q[..., :-1, :] * q[..., 1:, :], axis=-1)
    steps = np.where(dots < 0.0, -1.0, 1.0)
    signs = np.concatenate([np.ones(steps.shape[:-1] + (1,)), np.cumprod(steps, axis=-1)], axis=-1)
    return q * signs[..., None]


def split_small_steps(
    q: ArrayLike,
    times: ArrayLike,
    positions: ArrayLike | None = None,
    *,
    threshold: float = SPLIT_THRESHOLD,
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64] | None, NDArray[np.bool_]]:
    """Split steps of a sign-aligned unit orientation sequence with ``q_i . q_{i+1} < threshold``.

    A half-turn step (``q_i . q_{i+1} ~ 0``) would make the linear interpolant pass near the
    zero quaternion (weight ~ 0).  Each such step gets one inserted orientation, the normalized
    chord midpoint ``(q_i + q_{i+1}) / |q_i + q_{i+1}|`` (the slerp midpoint), at the mid time,
    with the midpoint position; the new steps have dot products >= cos(pi / 4).

    Parameters
    ----------
    q : (n, 4) float
        Sign-aligned unit quaternions (see :func:`align_signs`).
    times : (n,) float
        Increasing parameter values.
    positions : (n, k) float or None
        Values carried along (e.g. translations), interpolated linearly at inserted entries.
    threshold : float

    Returns
    -------
    q : (m, 4) float
    times : (m,) float
    positions : (m, k) float or None
    inserted : (m,) bool
        True at inserted entries.
    """
    q = _as_quat(q)
    t = np.asarray(times, dtype=float)
    dots = np.sum(q[:-1] * q[1:], axis=1)
    idx = np.flatnonzero(dots < threshold)
    inserted = np.zeros(len(q), dtype=bool)
    if idx.size == 0:
        pos = None if positions is None else np.asarray(positions, dtype=float).copy()
        return q.copy(), t.copy(), pos, inserted
    mid = q[idx] + q[idx + 1]
    mid = mid / np.linalg.norm(mid, axis=1, keepdims=True)
    q_new = np.insert(q, idx + 1, mid, axis=0)
    t_new = np.insert(t, idx + 1, 0.5 * (t[idx] + t[idx + 1]))
    ins = np.insert(inserted, idx + 1, True)
    pos_new = None
    if positions is not None:
        p = np.asarray(positions, dtype=float)
        pos_new = np.insert(p, idx + 1, 0.5 * (p[idx] + p[idx + 1]), axis=0)
    return q_new, t_new, pos_new, ins
