"""Spherical four-bar linkages as algebraic motions (ASME 1998, §4).

A spherical RR dyad is a fixed pivot ``m`` (a unit vector of the fixed sphere), a moving pivot
``p`` (a unit vector of the moving sphere, body coordinates) and a link angle ``rho``.  A
displacement (unit quaternion ``q = (qx, qy, qz, qw)``, scalar LAST as in scipy) satisfies the
dyad iff ``(R(q) p) . m = cos rho`` (eq. 16), the quadric ``Q^T [F(p, m, rho)] Q = 0`` of eq. 17
with the matrix of eq. 18.  Two dyads form a four-bar; the intersection of their quadrics is the
image curve of the coupler motion, computed here by position analysis (loop closure).

Conventions
-----------
* Driving dyad ``(m1, p1, a)``, driven dyad ``(m2, p2, c)``; coupler angle ``b = angle(p1, p2)``,
  fixed angle ``g = angle(m1, m2)``.  Link angles are in radians internally, in ``(0, pi)``.
* Input angle ``theta``: the angle at ``m1`` from the great-circle arc ``m1 -> m2`` to the driving
  link ``m1 -> P1`` (right-handed about ``m1``); ``P1, P2`` are the world positions of the moving
  pivots.  Assembly branch ``sigma = sign det[m2, P1, P2]``.
* Image-space distance of two displacements: the angle between the unit quaternions taken as
  points of the projective image space, ``d(q, r) = arccos |q . r|`` (half the rotation angle of
  ``q^-1 r``).

This module holds the quaternion helpers, the dyads (eqs. 16-18) and the linkage itself
(:class:`SphericalFourBar`, its loops and nearest positions, the spherical Grashof types).
The problems of §5 build on it, each in its own module, all importing this one (never the
other way round):

* :mod:`ratmotion.motions.fourbar_approximation`: problem 1, a C2 cubic quaternion B-spline
  within a requested error (``approximate_fourbar``) and its certified bound
  (``approximation_bound``);
* :mod:`ratmotion.motions.fourbar_synthesis`: problem 2, least squares on eq. 16 with a
  deterministic global search in the data's canonical frames (``synthesize_fourbar``,
  ``synthesize_from_motion`` with a NURBS motion as the input, ``synthesize_resampled`` the
  paper's example), and the order and branch defects decided from the linkage with either dyad
  as the input (``branch_defects``, ``orient_linkage``);
* :mod:`ratmotion.motions.fourbar_constrained`: problem 3, a NURBS motion through the
  displacements whose extra control points keep the four-bar constraints
  (``constrained_motion``), and the constraint residuals of eqs. 16-17.

Problem 2's fit minimises the algebraic residual of eq. 16 or, with ``residual="normal"``,
Ravani and Roth's normal distance (:mod:`ratmotion.motions.fourbar_fit`); the topology of the
image curve (ovals of the quartic of the first kind, read off the pencil of the two quadrics)
is :mod:`ratmotion.motions.fourbar_classify`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ratmotion.errors import InvalidInputError
from .fourbar_fit import _cross, _unit
from .quaternion import align_signs, quaternion_to_matrix, rotation_angle

__all__ = [
    "LINKAGE_TYPES",
    "quat_to_matrix",
    "matrix_to_quat",
    "image_distance",
    "dyad_matrix",
    "Dyad",
    "canonical_dyad",
    "dyad_equivalents",
    "dyad_distance",
    "SphericalFourBar",
    "Loop",
    "NearestPositions",
    "loop_discriminant",
    "crank_by_position_analysis",
    "joint_rotatable",
    "grashof_type",
    "representative_angles",
]

LINKAGE_TYPES: tuple[str, ...] = (
    "crank-rocker",
    "rocker-crank",
    "double-crank",
    "grashof-double-rocker",
    "non-grashof-double-rocker",
    "change-point",
)

_TWO_PI = 2.0 * np.pi


def _ro(a: ArrayLike, dtype=float) -> NDArray:
    arr = np.array(a, dtype=dtype)
    arr.setflags(write=False)
    return arr


# ------------------------------------------------------------------------------------------------
# Quaternion helpers (scalar last)


#: Rotation matrices of quaternions ``(..., 4)`` (scalar last, normalized), the one
#: implementation :func:`ratmotion.motions.quaternion.quaternion_to_matrix` under this
#: module's public name.
quat_to_matrix = quaternion_to_matrix


def matrix_to_quat(r: ArrayLike) -> NDArray:
    """Unit quaternions (..., 4), scalar last, of rotation matrices ``r`` (..., 3, 3).

    Shepperd's method: the quaternion component of largest magnitude is found from the
    diagonal (``4 q_k^2 = 1 + 2 R_kk - tr R`` for the vector part, ``4 w^2 = 1 + tr R``) and the
    other three from the off-diagonal sums and differences divided by it, so that no component
    is obtained from a cancelling square root.  The sign is not fixed (``q`` and ``-q`` are the
    same rotation).
    """
    r = np.asarray(r, dtype=float)
    shape = r.shape[:-2]
    m = r.reshape(-1, 3, 3)
    tr = m[:, 0, 0] + m[:, 1, 1] + m[:, 2, 2]
    one = 1.0 + 2.0 * np.stack([m[:, 0, 0], m[:, 1, 1], m[:, 2, 2]], -1) - tr[:, None]  # 4 q_k^2
    k = np.argmax(np.concatenate([one, 1.0 + tr[:, None]], -1), -1)
    s_x = m[:, 2, 1] - m[:, 1, 2]
    s_y = m[:, 0, 2] - m[:, 2, 0]
    s_z = m[:, 1, 0] - m[:, 0, 1]
    a_xy = m[:, 0, 1] + m[:, 1, 0]
    a_xz = m[:, 0, 2] + m[:, 2, 0]
    a_yz = m[:, 1, 2] + m[:, 2, 1]
    cand = np.stack([
        np.stack([one[:, 0], a_xy, a_xz, s_x], -1),
        np.stack([a_xy, one[:, 1], a_yz, s_y], -1),
        np.stack([a_xz, a_yz, one[:, 2], s_z], -1),
        np.stack([s_x, s_y, s_z, 1.0 + tr], -1),
    ], 1)
    q = cand[np.arange(len(m)), k]
    q = q / np.linalg.norm(q, axis=-1, keepdims=True)
    return q.reshape(shape + (4,))


def image_distance(q: ArrayLike, r: ArrayLike) -> NDArray:
    """Image-space distance ``arccos |q . r|`` of quaternions (broadcast over ``...``).

    Half the rotation angle of ``q^-1 r``: ``rotation_angle(q, r) / 2`` (computed as
    ``2 atan2(|q - s r|, |q + s r|)`` with ``s = sign(q . r)`` on the normalized quaternions,
    accurate for small distances).  Returns shape ``broadcast(q, r).shape[:-1]``.
    """
    return 0.5 * rotation_angle(q, r)


def _normalize_quats(quats: ArrayLike, name: str = "quats") -> NDArray:
    q = np.asarray(quats, dtype=float)
    if q.ndim != 2 or q.shape[1] != 4:
        raise InvalidInputError(f"{name}: expected shape (n, 4), got {q.shape}")
    if not np.all(np.isfinite(q)):
        bad = int(np.flatnonzero(~np.all(np.isfinite(q), axis=1))[0])
        raise InvalidInputError(f"{name}[{bad}]: not finite")
    n = np.linalg.norm(q, axis=1)
    if np.any(n < 1e-12):
        raise InvalidInputError(f"{name}[{int(np.flatnonzero(n < 1e-12)[0])}]: zero quaternion")
    return q / n[:, None]


# ------------------------------------------------------------------------------------------------
# Dyads (eqs. 16-18)


def dyad_matrix(p: ArrayLike, m: ArrayLike, rho: ArrayLike) -> NDArray:
    """The symmetric 4x4 matrix ``[F(p, m, rho)]`` of eq. 18 (weights p4 = m4 = 1).

    ``Q^T F Q = |Q|^2 ((R(Q) p) . m - cos rho)`` for a homogeneous quaternion ``Q`` scalar last
    (eq. 17).  Broadcasts: ``p, m`` (..., 3), ``rho`` (...) -> (..., 4, 4).
    """
    p = np.asarray(p, dtype=float)
    m = np.asarray(m, dtype=float)
    c = np.cos(np.asarray(rho, dtype=float))
    p1, p2, p3 = np.moveaxis(p, -1, 0)
    m1, m2, m3 = np.moveaxis(m, -1, 0)
    f11 = p1 * m1 - p2 * m2 - p3 * m3 - c
    f22 = -p1 * m1 + p2 * m2 - p3 * m3 - c
    f33 = -p1 * m1 - p2 * m2 + p3 * m3 - c
    f44 = p1 * m1 + p2 * m2 + p3 * m3 - c
    f12 = p2 * m1 + p1 * m2
    f13 = p3 * m1 + p1 * m3
    f14 = p2 * m3 - p3 * m2
    f23 = p3 * m2 + p2 * m3
    f24 = p3 * m1 - p1 * m3
    f34 = p1 * m2 - p2 * m1
    rows = [
        [f11, f12, f13, f14],
        [f12, f22, f23, f24],
        [f13, f23, f33, f34],
        [f14, f24, f34, f44],
    ]
    shape = np.broadcast_shapes(np.shape(f11), np.shape(c))
    return np.stack([np.stack([np.broadcast_to(v, shape) for v in r], -1) for r in rows], -2)


@dataclass(frozen=True, eq=False)
class Dyad:
    """A spherical RR dyad: fixed pivot ``m``, moving pivot ``p`` (unit 3-vectors), link angle
    ``rho`` in radians, constraint ``(R p) . m = cos rho`` (eq. 16)."""

    fixed_pivot: NDArray
    moving_pivot: NDArray
    link_angle: float

    def __post_init__(self) -> None:
        for name in ("fixed_pivot", "moving_pivot"):
            v = np.asarray(getattr(self, name), dtype=float)
            if v.shape != (3,) or not np.all(np.isfinite(v)) or np.linalg.norm(v) < 1e-12:
                raise InvalidInputError(f"{name}: expected a finite nonzero 3-vector")
            object.__setattr__(self, name, _ro(v / np.linalg.norm(v)))
        rho = float(self.link_angle)
        if not np.isfinite(rho) or not (0.0 < rho < np.pi):
            raise InvalidInputError(f"link_angle: {rho!r} not in (0, pi)")
        object.__setattr__(self, "link_angle", rho)

    def matrix(self) -> NDArray:
        """The quadric matrix of eq. 18."""
        return dyad_matrix(self.moving_pivot, self.fixed_pivot, self.link_angle)

    def residual(self, quats: ArrayLike) -> NDArray:
        """``(R(q) p) . m - cos rho`` for quaternions (..., 4) (eq. 16)."""
        r = quaternion_to_matrix(quats)
        return (r @ self.moving_pivot) @ self.fixed_pivot - np.cos(self.link_angle)

    def canonical(self) -> Dyad:
        """The canonical representative, see :func:`canonical_dyad`."""
        m, p, rho = canonical_dyad(self.fixed_pivot, self.moving_pivot, self.link_angle)
        return Dyad(m, p, rho)


def dyad_equivalents(m: ArrayLike, p: ArrayLike, rho: float) -> list[tuple[NDArray, NDArray, float]]:
    """The four descriptions ``(m, p, rho)``, ``(m, -p, pi - rho)``, ``(-m, p, pi - rho)``,
    ``(-m, -p, rho)`` of one dyad constraint (eq. 16 is invariant under them)."""
    m = np.asarray(m, dtype=float)
    p = np.asarray(p, dtype=float)
    return [(m, p, rho), (m, -p, np.pi - rho), (-m, p, np.pi - rho), (-m, -p, rho)]


def canonical_dyad(m: ArrayLike, p: ArrayLike, rho: float) -> tuple[NDArray, NDArray, float]:
    """Canonical form of a dyad: ``rho <= pi/2`` (replace ``m`` by ``-m`` otherwise) and the
    largest-magnitude component of ``m`` positive (replace ``(m, p)`` by ``(-m, -p)``)."""
    m = np.asarray(m, dtype=float)
    p = np.asarray(p, dtype=float)
    if rho > np.pi / 2:
        m, rho = -m, np.pi - rho
    if m[np.argmax(np.abs(m))] < 0:
        m, p = -m, -p
    return m, p, float(rho)


def dyad_distance(d1: tuple, d2: tuple) -> float:
    """Distance of two dyads ``(m, p, rho)`` modulo the equivalences: the minimum over the four
    equivalents of ``max(|m - m'|, |p - p'|, |rho - rho'|)`` (radians, chordal)."""
    m2, p2, r2 = (np.asarray(d2[0], float), np.asarray(d2[1], float), float(d2[2]))
    best = np.inf
    for m, p, r in dyad_equivalents(*d1):
        best = min(best, max(np.linalg.norm(m - m2), np.linalg.norm(p - p2), abs(r - r2)))
    return float(best)


# ------------------------------------------------------------------------------------------------
# Position analysis (loop closure)


def _loop_closure(m1, m2, a, b, c, theta):
    """Loop closure at input angles ``theta``: P1 (..., 3), the coefficients of
    ``P2 = alpha m2 + beta P1 + gamma (m2 x P1)`` and the discriminant ``k = gamma^2 |m2 x P1|^2``.

    P2 is found from ``P2 . m2 = cos c``, ``P2 . P1 = cos b``, ``|P2| = 1``; ``k >= 0`` iff the
    spherical triangle (m2, P1, P2) closes (the linkage assembles at ``theta``).
    """
    theta = np.asarray(theta, dtype=float)
    u = _unit(m2 - np.dot(m2, m1) * m1)
    w = _cross(m1, u)
    ct, st = np.cos(theta)[..., None], np.sin(theta)[..., None]
    p1w = np.cos(a) * m1 + np.sin(a) * (ct * u + st * w)
    d = p1w @ m2
    s2 = 1.0 - d * d
    with np.errstate(divide="ignore", invalid="ignore"):
        alpha = (np.cos(c) - np.cos(b) * d) / s2
        beta = (np.cos(b) - np.cos(c) * d) / s2
        k = 1.0 - (alpha * alpha + beta * beta + 2.0 * alpha * beta * d)
    return p1w, alpha, beta, k, s2


def loop_discriminant(g: float, a: float, b: float, c: float, theta: ArrayLike) -> NDArray:
    """Loop-closure discriminant of a four-bar with fixed, input, coupler and output angles
    ``(g, a, b, c)`` at input angles ``theta`` (pivots placed at m1 = e3, m2 in the xz-plane);
    the linkage assembles at ``theta`` iff the result is >= 0."""
    m1 = np.array([0.0, 0.0, 1.0])
    m2 = np.array([np.sin(g), 0.0, np.cos(g)])
    return _loop_closure(m1, m2, a, b, c, theta)[3]


def crank_by_position_analysis(g: float, a: float, b: float, c: float, n: int = 7201, tol: float = 1e-12) -> bool:
    """Whether the input link is a crank: loop closure holds at every input angle of a dense
    grid over the full turn (``n`` values including 0 and pi)."""
    theta = np.linspace(-np.pi, np.pi, n | 1)
    k = loop_discriminant(g, a, b, c, theta)
    return bool(np.all(np.nan_to_num(k, nan=-1.0) >= -tol))


def joint_rotatable(x: ArrayLike, y: ArrayLike, z: ArrayLike, w: ArrayLike, tol: float = 0.0) -> NDArray:
    """Closed-form spherical Grashof condition for the joint between links ``x`` and ``y``
    (the other two links ``z`` and ``w``, all angles in (0, pi)): fully rotatable iff

        |x - y| >= |z - w|   and   |pi - x - y| >= |pi - z - w|.

    (The diagonal opposite the joint sweeps [|x - y|, min(x + y, 2 pi - x - y)]; it must stay
    inside the range [|z - w|, min(z + w, 2 pi - z - w)] where the other triangle closes.)
    """
    x, y, z, w = (np.asarray(v, dtype=float) for v in (x, y, z, w))
    return (np.abs(x - y) >= np.abs(z - w) - tol) & (
        np.abs(np.pi - x - y) >= np.abs(np.pi - z - w) - tol
    )


def _change_point_gap(a, b, c, g) -> float:
    """min over signs of the distance of ``±a ±b ±c ±g`` to a multiple of 2 pi (0 at a change
    point, where the four pivots can lie on one great circle)."""
    s = np.array(np.meshgrid([1, -1], [1, -1], [1, -1], indexing="ij")).reshape(3, -1).T
    tot = a + s[:, 0] * b + s[:, 1] * c + s[:, 2] * g
    r = np.mod(tot, _TWO_PI)
    return float(np.min(np.minimum(r, _TWO_PI - r)))


def grashof_type(a: float, b: float, c: float, g: float, tol: float = 1e-9) -> str:
    """Linkage type from the closed-form spherical Grashof criterion (:func:`joint_rotatable`).

    ``a, b, c, g``: driving, coupler, driven and fixed link angles (radians).  Change point iff
    some ``±a ±b ±c ±g`` is a multiple of 2 pi (within ``tol``); otherwise input crank iff the
    joint (g, a) rotates, output crank iff the joint (g, c) rotates; with neither, a Grashof
    double rocker iff a coupler joint (a, b) or (b, c) rotates.
    """
    if _change_point_gap(a, b, c, g) <= tol:
        return "change-point"
    return _type_name(bool(joint_rotatable(g, a, b, c)), bool(joint_rotatable(g, c, a, b)),
                      lambda: bool(joint_rotatable(a, b, c, g) or joint_rotatable(b, c, g, a)))


def _type_name(input_crank: bool, output_crank: bool, coupler_turns) -> str:
    """The linkage type of a linkage that is not at a change point, from whether the input
    and output links turn fully and (asked only when neither does) whether a coupler joint
    does."""
    if input_crank and output_crank:
        return "double-crank"
    if input_crank:
        return "crank-rocker"
    if output_crank:
        return "rocker-crank"
    return "grashof-double-rocker" if coupler_turns() else "non-grashof-double-rocker"


def representative_angles(a: float, b: float, c: float, g: float) -> tuple[tuple[float, float, float, float], tuple[int, int, int, int]]:
    """The representative of the eight equivalent link-angle tuples with driving, coupler and
    fixed angles <= pi/2, and the pivot signs ``(s_m1, s_p1, s_p2, s_m2)`` (s_m1 = +1) producing it.

    Replacing a pivot by its antipode replaces the two link angles at it by their supplements.
    """
    s_m2 = 1 if g <= np.pi / 2 else -1
    g2 = g if s_m2 == 1 else np.pi - g
    s_p1 = 1 if a <= np.pi / 2 else -1
    a2 = a if s_p1 == 1 else np.pi - a
    b1 = b if s_p1 == 1 else np.pi - b
    s_p2 = 1 if b1 <= np.pi / 2 else -1
    b2 = b1 if s_p2 == 1 else np.pi - b1
    c2 = c if s_p2 * s_m2 == 1 else np.pi - c
    return (float(a2), float(b2), float(c2), float(g2)), (1, s_p1, s_p2, s_m2)


@dataclass(frozen=True)
class Loop:
    """One closed circuit of the coupler motion, parameterised by ``u`` in ``[0, period)``.

    ``kind == "crank"``: the input turns fully, ``theta = -pi + 2 pi u``, one assembly branch
    ``sigma`` (period 1).  ``kind == "rocker"``: the input rocks in ``[lo, hi]``,
    ``theta = lo + (hi - lo) (1 - cos(pi u)) / 2``, branch +1 for ``u < 1`` and -1 after
    (period 2; the branches meet at the input's limit positions u = 0, 1).
    """

    kind: Literal["crank", "rocker"]
    lo: float
    hi: float
    sigma: int = 1

    @property
    def period(self) -> float:
        return 1.0 if self.kind == "crank" else 2.0

    def theta_sigma(self, u: ArrayLike) -> tuple[NDArray, NDArray]:
        """Input angles and branch signs at loop parameters ``u``."""
        u = np.mod(np.asarray(u, dtype=float), self.period)
        if self.kind == "crank":
            return -np.pi + _TWO_PI * u, np.full(u.shape, float(self.sigma))
        theta = self.lo + (self.hi - self.lo) * (1.0 - np.cos(np.pi * u)) / 2.0
        return theta, np.where(u < 1.0, 1.0, -1.0)


@dataclass(frozen=True, eq=False)
class NearestPositions:
    """For each given displacement: the image-space distance to the nearest coupler position,
    its loop index, loop parameter ``u`` and branch piece (loop, sub-branch).  ``spacing``: the
    largest image-space step between consecutive samples of the search (the sampled minimum
    exceeds the true one by at most about this much)."""

    distance: NDArray
    loop: NDArray
    u: NDArray
    piece: NDArray
    spacing: float = float("nan")


@dataclass(frozen=True, eq=False)
class SphericalFourBar:
    """A spherical four-bar: driving dyad ``(m1, p1, a)`` and driven dyad ``(m2, p2, c)``.

    Fixed pivots ``m1, m2`` in world coordinates, moving pivots ``p1, p2`` in coupler (body)
    coordinates (unit 3-vectors, read-only), link angles ``a, c`` in radians.
    """

    m1: NDArray
    p1: NDArray
    a: float
    m2: NDArray
    p2: NDArray
    c: float

    def __post_init__(self) -> None:
        for name in ("m1", "p1", "m2", "p2"):
            v = np.asarray(getattr(self, name), dtype=float)
            if v.shape != (3,) or not np.all(np.isfinite(v)) or np.linalg.norm(v) < 1e-12:
                raise InvalidInputError(f"{name}: expected a finite nonzero 3-vector")
            object.__setattr__(self, name, _ro(v / np.linalg.norm(v)))
        for name in ("a", "c"):
            x = float(getattr(self, name))
            if not np.isfinite(x) or not (0.0 < x < np.pi):
                raise InvalidInputError(f"{name}: link angle {x!r} not in (0, pi)")
            object.__setattr__(self, name, x)
        if np.linalg.norm(_cross(self.m1, self.m2)) < 1e-9:
            raise InvalidInputError("m1, m2: fixed pivots coincide or are antipodal")
        if np.linalg.norm(_cross(self.p1, self.p2)) < 1e-9:
            raise InvalidInputError("p1, p2: moving pivots coincide or are antipodal")
        # constants of the position analysis: the tangent frame (u, w) at m1 with u toward m2,
        # the body frame of (p1, p2), cos/sin of the link angles
        u = _unit(self.m2 - np.dot(self.m2, self.m1) * self.m1)
        object.__setattr__(self, "_closure", (
            u, _cross(self.m1, u), _frame(self.p1, self.p2), np.cos(self.a), np.sin(self.a),
            float(np.clip(self.p1 @ self.p2, -1.0, 1.0)), np.cos(self.c)))

    # -- constructors ---------------------------------------------------------------------------
    @classmethod
    def from_dyads(cls, driving: Dyad, driven: Dyad) -> SphericalFourBar:
        """The four-bar of two dyads."""
        return cls(driving.fixed_pivot, driving.moving_pivot, driving.link_angle,
                   driven.fixed_pivot, driven.moving_pivot, driven.link_angle)

    @classmethod
    def from_link_angles(
        cls,
        a: float,
        b: float,
        c: float,
        g: float,
        *,
        theta: float | None = None,
        sigma: int = 1,
        world: ArrayLike = (0.0, 0.0, 0.0, 1.0),
        body: ArrayLike = (0.0, 0.0, 0.0, 1.0),
    ) -> SphericalFourBar:
        """A four-bar with driving, coupler, driven, fixed angles ``a, b, c, g`` (radians).

        The fixed pivots are ``m1 = e3`` and ``m2`` in the xz-plane, rotated by the quaternion
        ``world``; the coupler frame is chosen so that the configuration at input angle
        ``theta`` (default: the middle of the input's range) on branch ``sigma`` is the
        displacement ``body``.
        """
        m1 = np.array([0.0, 0.0, 1.0])
        m2 = np.array([np.sin(g), 0.0, np.cos(g)])
        if theta is None:
            lo, hi, full = _input_interval(g, a, b, c)
            if lo is None:
                raise InvalidInputError("link angles: the linkage cannot be assembled")
            theta = 0.0 if full else 0.5 * (lo + hi)
        p1w, al, be, k, s2 = _loop_closure(m1, m2, a, b, c, np.asarray(theta))
        if not (k >= -1e-12):
            raise InvalidInputError(f"theta: the linkage does not assemble at {theta!r}")
        gam = sigma * np.sqrt(max(float(k), 0.0) / s2)
        p2w = al * m2 + be * p1w + gam * _cross(m2, p1w)
        rw = quaternion_to_matrix(world, "world")
        rb = quaternion_to_matrix(body, "body")
        m1, m2, p1w, p2w = (rw @ v for v in (m1, m2, p1w, p2w))
        return cls(m1, rb.T @ p1w, a, m2, rb.T @ p2w, c)

    # -- properties -----------------------------------------------------------------------------
    @property
    def b(self) -> float:
        """Coupler angle ``angle(p1, p2)``."""
        return float(np.arccos(np.clip(self.p1 @ self.p2, -1.0, 1.0)))

    @property
    def g(self) -> float:
        """Fixed angle ``angle(m1, m2)``."""
        return float(np.arccos(np.clip(self.m1 @ self.m2, -1.0, 1.0)))

    @property
    def link_angles(self) -> tuple[float, float, float, float]:
        """``(driving, coupler, driven, fixed)`` in radians."""
        return (self.a, self.b, self.c, self.g)

    @property
    def driving(self) -> Dyad:
        return Dyad(self.m1, self.p1, self.a)

    @property
    def driven(self) -> Dyad:
        return Dyad(self.m2, self.p2, self.c)

    def representative(self) -> SphericalFourBar:
        """The equal-motion linkage with driving, coupler and fixed angles <= 90 degrees."""
        (a, b, c, g), (sm1, sp1, sp2, sm2) = representative_angles(*self.link_angles)
        return SphericalFourBar(sm1 * self.m1, sp1 * self.p1, a, sm2 * self.m2, sp2 * self.p2, c)

    def swapped(self) -> SphericalFourBar:
        """The same linkage with driving and driven dyads exchanged."""
        return SphericalFourBar(self.m2, self.p2, self.c, self.m1, self.p1, self.a)

    # -- quadrics (eqs. 17-18) ------------------------------------------------------------------
    def quadrics(self, quats: ArrayLike) -> NDArray:
        """``(Q^T F1 Q, Q^T F2 Q)`` for quaternions (..., 4): shape (..., 2)."""
        q = np.asarray(quats, dtype=float)
        f = np.stack([self.driving.matrix(), self.driven.matrix()])
        return np.einsum("...i,kij,...j->...k", q, f, q)

    # -- position analysis ----------------------------------------------------------------------
    def discriminant(self, theta: ArrayLike) -> NDArray:
        """Loop-closure discriminant at input angles ``theta`` (>= 0 iff assembled)."""
        return _loop_closure(self.m1, self.m2, self.a, self.b, self.c, theta)[3]

    def positions(self, theta: ArrayLike, sigma: ArrayLike = 1) -> NDArray:
        """Coupler displacements (unit quaternions, shape(theta) + (4,)) at input angles
        ``theta`` on assembly branches ``sigma`` (+-1, broadcast); NaN where the linkage does
        not assemble.  Signs are not aligned.

        Loop closure (:func:`_loop_closure`, inlined with the linkage's constants): ``P1`` at
        ``theta``, ``P2 = alpha m2 + beta P1 + gamma (m2 x P1)``; the coupler rotation maps the
        frame of ``(p1, p2)`` onto the frame of ``(P1, P2)``."""
        theta = np.asarray(theta, dtype=float)
        sigma = np.broadcast_to(np.asarray(sigma, dtype=float), theta.shape)
        u, w, eb, ca, sa, cb, cc = self._closure
        p1w = ca * self.m1 + sa * (np.cos(theta)[..., None] * u + np.sin(theta)[..., None] * w)
        d = p1w @ self.m2
        s2 = 1.0 - d * d
        ok = s2 > 1e-15
        s2 = np.where(ok, s2, 1.0)
        al = (cc - cb * d) / s2
        be = (cb - cc * d) / s2
        k = 1.0 - (al * al + be * be + 2.0 * al * be * d)
        ok &= k >= -1e-12
        gam = sigma * np.sqrt(np.where(ok, np.maximum(k, 0.0), 0.0) / s2)
        p2w = al[..., None] * self.m2 + be[..., None] * p1w + gam[..., None] * _cross(self.m2, p1w)
        v = p2w - np.sum(p2w * p1w, -1, keepdims=True) * p1w
        with np.errstate(invalid="ignore", divide="ignore"):  # NaN only where not assembled
            v = v / np.linalg.norm(v, axis=-1, keepdims=True)
        ew = np.stack([p1w, v, _cross(p1w, v)], -1)
        r = np.where(ok[..., None, None], ew @ eb.T, np.eye(3))
        q = matrix_to_quat(r)
        return np.where(ok[..., None], q, np.nan)

    def input_range(self) -> tuple[float | None, float | None, bool]:
        """``(lo, hi, full)``: the input rocks in ``[lo, hi]`` (and its mirror ``[-hi, -lo]``
        if ``lo > 0``); ``full`` when it turns fully; ``(None, None, False)`` if it never
        assembles (from the loop-closure condition on ``cos theta``)."""
        return _input_interval(self.g, self.a, self.b, self.c)

    def loops(self) -> tuple[Loop, ...]:
        """The closed circuits of the coupler motion (see :class:`Loop`)."""
        lo, hi, full = self.input_range()
        if lo is None:
            return ()
        if full:
            return (Loop("crank", -np.pi, np.pi, 1), Loop("crank", -np.pi, np.pi, -1))
        if lo < 0 or hi > np.pi:  # one interval through theta = 0 or theta = pi
            return (Loop("rocker", lo, hi),)
        return (Loop("rocker", lo, hi), Loop("rocker", -hi, -lo))

    def loop_positions(self, loop: Loop, u: ArrayLike) -> NDArray:
        """Unit quaternions at loop parameters ``u`` (shape(u) + (4,)), signs not aligned."""
        theta, sigma = loop.theta_sigma(u)
        return self.positions(theta, sigma)

    def sample(self, n: int = 360) -> list[NDArray]:
        """Image curve sampled loop by loop: a list of sign-aligned (n, 4) arrays (for a rocker
        loop, branch +1 then branch -1 back, ``n`` per loop)."""
        out = []
        for lp in self.loops():
            u = np.linspace(0.0, lp.period, int(n), endpoint=False)
            out.append(align_signs(self.loop_positions(lp, u)))
        return out

    def branches(self, n: int = 360) -> tuple[tuple[NDArray, int, NDArray], ...]:
        """The image curve branch by branch over the input's whole range: for each assembly
        branch of each input interval, ``(theta (n,), sigma, quats (n, 4))`` with
        sign-aligned unit quaternions (a rocker's interval includes its limit positions, where
        the two branches meet)."""
        lo, hi, full = self.input_range()
        if lo is None:
            return ()
        if full:
            intervals = [(-np.pi, np.pi)]
        elif lo < 0 or hi > np.pi:
            intervals = [(lo, hi)]
        else:
            intervals = [(lo, hi), (-hi, -lo)]
        out = []
        s = (1.0 - np.cos(np.linspace(0.0, np.pi, int(n)))) / 2.0  # dense near the limits
        for a, b in intervals:
            theta = np.linspace(a, b, int(n)) if full else a + (b - a) * s
            for sigma in (1, -1):
                out.append((_ro(theta), sigma, _ro(align_signs(self.positions(theta, sigma)))))
        return tuple(out)

    def linkage_type(self, tol: float = 1e-9) -> str:
        """Type by rotatability from position analysis: the input (output) link is a crank iff
        loop closure holds at every angle of it on a dense grid; for double rockers, Grashof iff
        a coupler joint turns fully (input crank of the inversion fixing the driving or driven
        link); change point iff the branches meet where the four pivots lie on one great circle
        (discriminant 0 at input angle 0 or pi)."""
        a, b, c, g = self.link_angles
        k_end = loop_discriminant(g, a, b, c, np.array([0.0, np.pi]))
        k_end2 = loop_discriminant(g, c, b, a, np.array([0.0, np.pi]))
        if np.nanmin(np.abs(np.concatenate([k_end, k_end2]))) <= tol:
            return "change-point"
        return _type_name(bool(crank_by_position_analysis(g, a, b, c)), bool(crank_by_position_analysis(g, c, b, a)),
                          lambda: bool(crank_by_position_analysis(a, b, c, g) or crank_by_position_analysis(c, b, a, g)))

    def nearest(self, quats: ArrayLike, samples: int = 720, iters: int = 8) -> NearestPositions:
        """Nearest coupler positions to displacements (N, 4): dense sampling of every loop
        (``samples`` per branch), then ``iters`` steps of safeguarded successive parabolic
        interpolation of the squared distance ``d(u)^2`` (smooth in the loop parameter ``u``,
        also where the distance reaches 0) inside the bracket of the best sample's neighbours,
        a golden-section step wherever the parabola is unusable (vectorized over N)."""
        q = _normalize_quats(quats)
        loops = self.loops()
        if not loops:
            raise InvalidInputError("linkage: cannot be assembled")
        us, ls, qs = [], [], []
        for i, lp in enumerate(loops):
            n = samples if lp.kind == "crank" else 2 * samples
            u = np.linspace(0.0, lp.period, n, endpoint=False)
            us.append(u)
            ls.append(np.full(n, i))
            qs.append(self.loop_positions(lp, u))
        u_all, l_all, q_all = np.concatenate(us), np.concatenate(ls), np.concatenate(qs)
        steps = [image_distance(x, np.roll(x, -1, axis=0)) for x in qs]
        spacing = float(np.nanmax(np.concatenate(steps)))
        # the nearest sample has the largest |q . x| (the distance is arccos of it); its
        # distance is then computed accurately
        dots = np.abs(q @ np.where(np.isnan(q_all), 0.0, q_all).T)
        dots[:, np.isnan(q_all[:, 0])] = -1.0
        j = np.argmax(dots, axis=1)
        d0 = image_distance(q, q_all[j])
        d0 = np.where(np.isnan(d0), np.inf, d0)
        u0, li = u_all[j], l_all[j]
        periods = np.array([lp.period for lp in loops])[li]
        kinds = np.array([lp.kind == "rocker" for lp in loops])[li]
        u_best, d_best = u0, d0
        if int(iters) > 0:
            h = periods / np.array([len(x) for x in us])[li]

            def g(uu):  # squared distance at loop parameters uu (one position analysis)
                theta, sigma = np.empty(len(uu)), np.empty(len(uu))
                for i, lp in enumerate(loops):
                    sel = li == i
                    theta[sel], sigma[sel] = lp.theta_sigma(uu[sel])
                d = image_distance(q, self.positions(theta, sigma))
                return np.where(np.isnan(d), np.inf, d * d)

            xa, xb, xc = u0 - h, u0, u0 + h  # the best sample and its neighbours: a bracket
            ga, gb, gc = g(xa), d0 * d0, g(xc)
            for _ in range(int(iters)):
                # vertex of the parabola through (xa, ga), (xb, gb), (xc, gc)
                p1, p2 = (xb - xa) * (gb - gc), (xb - xc) * (gb - ga)
                den = 2.0 * (p1 - p2)
                with np.errstate(divide="ignore", invalid="ignore"):
                    x = xb - ((xb - xa) * p1 - (xb - xc) * p2) / den
                wide_right = (xc - xb) > (xb - xa)
                golden = np.where(wide_right, xb + 0.381966 * (xc - xb), xb - 0.381966 * (xb - xa))
                ok = np.isfinite(x) & (x > xa) & (x < xc) & (np.abs(x - xb) > 1e-15 * np.abs(xc - xa))
                x = np.where(ok, x, golden)
                gx = g(x)
                better = gx < gb
                right = x > xb
                # keep a bracket (xa < xb < xc, gb the smallest) around the best point
                na = np.where(better & right, xb, np.where(~better & ~right, x, xa))
                nga = np.where(better & right, gb, np.where(~better & ~right, gx, ga))
                nc = np.where(better & ~right, xb, np.where(~better & right, x, xc))
                ngc = np.where(better & ~right, gb, np.where(~better & right, gx, gc))
                xb, gb = np.where(better, x, xb), np.where(better, gx, gb)
                xa, ga, xc, gc = na, nga, nc, ngc
            dm = np.sqrt(gb)
            better = dm < d0
            u_best = np.where(better, xb, u0)
            d_best = np.where(better, dm, d0)
        u_best = np.mod(u_best, periods)
        sub = np.where(kinds & (u_best >= 1.0), 1, 0)
        return NearestPositions(_ro(d_best), _ro(li, int), _ro(u_best), _ro(2 * li + sub, int), spacing)

    def average_error(self, quats: ArrayLike) -> float:
        """Average position error: the mean over the displacements of the image-space distance
        (an angle, radians) to the nearest position of the coupler motion."""
        return float(np.mean(self.nearest(quats).distance))


def _frame(e1: NDArray, e2: NDArray) -> NDArray:
    """Orthonormal frames (..., 3, 3) with columns e1, unit(e2 - (e2.e1) e1), their cross."""
    e1 = _unit(np.asarray(e1, float))
    e2 = np.asarray(e2, float)
    v = _unit(e2 - np.sum(e2 * e1, -1, keepdims=True) * e1)
    return np.stack([e1, v, _cross(e1, v)], -1)


def _input_interval(g, a, b, c):
    """Feasible input angles from loop closure: with cos(delta) = cos g cos a + sin g sin a
    cos(theta) the diagonal m2-P1, the triangle (m2, P1, P2) closes iff
    cos(b + c) <= cos(delta) <= cos(b - c).  Returns ``(lo, hi, full)``."""
    den = np.sin(g) * np.sin(a)
    lo_c = (np.cos(b + c) - np.cos(g) * np.cos(a)) / den
    hi_c = (np.cos(b - c) - np.cos(g) * np.cos(a)) / den
    lo_c, hi_c = max(lo_c, -1.0), min(hi_c, 1.0)
    if lo_c > hi_c:
        return None, None, False
    if lo_c <= -1.0 and hi_c >= 1.0:
        return -np.pi, np.pi, True
    lo, hi = float(np.arccos(hi_c)), float(np.arccos(lo_c))
    if lo_c <= -1.0:  # the range passes through theta = pi
        return lo, _TWO_PI - lo, False
    if hi_c >= 1.0:  # the range passes through theta = 0
        return -hi, hi, False
    return lo, hi, False
