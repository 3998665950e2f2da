"""Spherical four-bar linkages as algebraic motions, and their approximation (ASME 1998, §4-5).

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

Problems of §5: :func:`approximate_fourbar` (problem 1: a C2 cubic quaternion B-spline within a
requested error, with the certified bound of :func:`approximation_bound`),
:func:`synthesize_fourbar` (problem 2: least squares on eq. 16 with a deterministic global
search in the data's canonical frames, :func:`canonical_frames`;
:func:`synthesize_from_motion` with a NURBS motion as the input),
:func:`constrained_motion` (problem 3: a NURBS motion through the displacements whose extra
control points keep the four-bar constraints) and :func:`synthesize_resampled` (the paper's
example: spline through the displacements, resampled, then problem 2).  Defects are decided
from the linkage, with either dyad as the input (:func:`branch_defects`,
:func:`orient_linkage`).  Problem 2's fit minimises the algebraic residual of eq. 16 or, with
``residual="normal"``, Ravani and Roth's normal distance (:mod:`ratmotion.motions.fourbar_fit`);
the topology of the image curve (ovals of the quartic of the first kind, read off the pencil of
the two quadrics) is :mod:`ratmotion.motions.fourbar_classify`.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.interpolate import make_interp_spline
from scipy.spatial import cKDTree
from scipy.spatial.transform import Rotation

from ratmotion.errors import InterpolationError, InvalidInputError
from .bspline import de_casteljau_split
from .fourbar_fit import (FIT_RESIDUALS, _cross, _damping_step, _tangent_basis, _unit, check_residual,
                          dyad_normal_residual, refine_normal)
from .quaternion import (align_signs, bezier_motion_matrices, quat_conjugate, quat_multiply, quaternion_to_matrix,
                         rotation_angle)
from .spatial import SphericalMotion, interpolate_spherical
from .tolerances import EPS, rounding_margin

__all__ = [
    "LINKAGE_TYPES",
    "RESIDUAL_SAMPLES",
    "WEIGHT_FLOOR",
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
    "FourBarApproximation",
    "approximate_fourbar",
    "BOUND_REL_GAP",
    "BOUND_MAX_DEPTH",
    "BOUND_MAX_INTERVALS",
    "BOUND_METRICS",
    "ApproximationBound",
    "coupler_speed_bound",
    "coupler_acceleration_bound",
    "approximation_bound",
    "canonical_frames",
    "START_SEPARATION",
    "PIVOT_SPREAD_MIN",
    "FIT_RESIDUALS",
    "fit_dyads",
    "reach_order",
    "branch_defects",
    "orient_linkage",
    "FourBarSynthesis",
    "synthesize_fourbar",
    "synthesize_resampled",
    "MOTION_FITS",
    "motion_samples",
    "synthesize_from_motion",
    "constraint_residual",
    "normal_constraint_residual",
    "motion_constraint_residual",
    "ConstrainedMotion",
    "constrained_motion",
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


# ------------------------------------------------------------------------------------------------
# Quaternion B-splines (problems 1 and 3)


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

    The loop (position analysis, :meth:`SphericalFourBar.loop_positions`) is parameterised by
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


# ------------------------------------------------------------------------------------------------
# Synthesis (problem 2)


def _plane_fit(pts: NDArray, w: NDArray | None = None) -> tuple[NDArray, NDArray, NDArray]:
    """Best circle ``m . x = c`` through points (K, N, 3) on the sphere (weights ``w`` (N,),
    default 1): ``m`` the smallest eigenvector of the weighted scatter matrix, ``c`` the
    weighted mean of ``m . x``; returns (m, c, weighted sum of squares)."""
    w = np.ones(pts.shape[1]) if w is None else w
    mean = np.einsum("n,kni->ki", w, pts)[:, None, :] / np.sum(w)
    d = pts - mean
    s = np.einsum("n,kni,knj->kij", w, d, d)
    w, v = np.linalg.eigh(s)
    m = v[..., :, 0]
    c = np.einsum("ki,ki->k", mean[:, 0, :], m)
    return m, c, w[:, 0]


def _fibonacci_sphere(n: int) -> NDArray:
    i = np.arange(n) + 0.5
    z = 1.0 - 2.0 * i / n
    r = np.sqrt(1.0 - z * z)
    phi = np.pi * (1.0 + np.sqrt(5.0)) * i
    return np.stack([r * np.cos(phi), r * np.sin(phi), z], -1)


def _lm_dyads(rot: NDArray, p: NDArray, w: NDArray, iters: int = 200):
    """Batched Levenberg-Marquardt on the moving pivots alone (variable projection): for each
    start (K,) the residuals ``sqrt(w_i) ((R_i p) . m - c)`` (eq. 16) with ``(m, c)`` the best
    plane fit of the points ``R_i p`` (:func:`_plane_fit`), so that the objective is ``E(p)``;
    the Jacobian is Kaufman's, the one with respect to ``p`` projected off the span of the
    derivatives with respect to ``(m, c)``; steps in the tangent plane at ``p``.

    Eliminating ``(m, c)`` removes the narrow curved valley in which a joint iteration on
    ``(p, m, c)`` crawls when the displacements span a small range of rotations.  Every start
    runs on its own: it stops (and is no longer updated) once its objective no longer
    decreases, so its result does not depend on the other starts of the batch.

    Returns ``(p, m, c, E)``, each with a leading axis K.
    """
    k, n = len(p), rot.shape[0]
    sw = np.sqrt(w)
    lam = np.full(k, 1e-3)

    def fit(p):
        pts = np.einsum("nij,kj->kni", rot, p)
        m, c, _ = _plane_fit(pts, w)
        # the objective from the residuals themselves (the eigenvalue is only accurate to
        # rounding of the scatter matrix's largest entries)
        r = np.einsum("kni,ki->kn", pts, m) - c[:, None]
        return pts, m, c, np.einsum("n,kn->k", w, r * r)

    pts, m, c, e = fit(p)
    active = np.ones(k, dtype=bool)
    ridge = 1e-30 * np.eye(3)
    for _ in range(iters):
        r = sw * (np.einsum("kni,ki->kn", pts, m) - c[:, None])
        tp, tm = _tangent_basis(p), _tangent_basis(m)
        jp = np.einsum("nji,kj,kia->kna", rot, m, tp) * sw[None, :, None]  # d r / d p: R_i^T m
        jmc = np.concatenate([np.einsum("kni,kia->kna", pts, tm), -np.ones((k, n, 1))], 2) * sw[None, :, None]
        coef = np.linalg.solve(np.einsum("kna,knb->kab", jmc, jmc) + ridge, np.einsum("kna,knb->kab", jmc, jp))
        jr = jp - np.einsum("kna,kab->knb", jmc, coef)
        jtj = np.einsum("kna,knb->kab", jr, jr)
        jtr = np.einsum("kna,kn->ka", jr, r)
        h = jtj + lam[:, None, None] * (np.eye(2) * np.einsum("kaa->ka", jtj)[:, :, None]) + ridge[:2, :2]
        step = -np.linalg.solve(h, jtr[..., None])[..., 0]
        pn = _unit(p + np.einsum("kia,ka->ki", tp, step))
        ptsn, mn, cn, en = fit(pn)
        ok = (en < e) & active
        p = np.where(ok[:, None], pn, p)
        m = np.where(ok[:, None], mn, m)
        c = np.where(ok, cn, c)
        pts = np.where(ok[:, None, None], ptsn, pts)
        e, lam, active = _damping_step(ok, e, en, lam, active)
        if not np.any(active):
            break
    return p, m, c, e


def canonical_frames(quats: ArrayLike, weights: ArrayLike | None = None) -> tuple[NDArray, NDArray]:
    """Rotations ``(A, B)`` taking displacements to a frame fixed by the data themselves.

    With ``R_i`` the rotations of ``quats`` (N, 4), the canonical displacements are
    ``A R_i B``: world coordinates ``x_c = A x``, body coordinates ``p_c = B^T p``.  If the
    displacements are given in other frames, ``W R_i V`` (a fixed-frame rotation ``W`` and a
    body-frame rotation ``V``), the canonical ones are the same (``A' = A W^T``,
    ``B' = V^T B``), so a fit done on them, mapped back by ``m = A^T m_c`` and ``p = B p_c``,
    rotates with the frames.

    ``R_bar``: the weighted mean rotation, the eigenvector of the largest eigenvalue of
    ``sum_i w_i q_i q_i^T`` (sign-free); ``w_i``: the rotation vectors of ``R_bar^T R_i``
    (body vectors: a body rotation ``V`` maps them to ``V^T w_i``).  The columns of ``B`` are
    the eigenvectors of ``sum_i w_i w_i w_i^T`` (largest eigenvalue first), the first two
    signed so that the third moment ``sum_i w_i (e_k . w_i)^3`` is >= 0, the third their cross
    product; ``A = B^T R_bar^T``.  Ties (equal eigenvalues, a vanishing third moment) leave the
    choice to rounding: displacements all about one axis, or symmetric about the mean.
    """
    q = _normalize_quats(quats)
    w = _weights(weights, len(q))
    _, vec = np.linalg.eigh(np.einsum("n,ni,nj->ij", w, q, q))
    mean = Rotation.from_quat(vec[:, -1])
    om = (mean.inv() * Rotation.from_quat(q)).as_rotvec()
    _, e = np.linalg.eigh(np.einsum("n,ni,nj->ij", w, om, om))
    e = e[:, ::-1]
    third = np.einsum("n,nk->k", w, (om @ e) ** 3)
    e1 = e[:, 0] * (1.0 if third[0] >= 0 else -1.0)
    e2 = e[:, 1] * (1.0 if third[1] >= 0 else -1.0)
    b = np.stack([e1, e2, _cross(e1, e2)], -1)
    a = b.T @ mean.as_matrix().T
    return a, b


def _start_pivots(gp: NDArray, e: NDArray, separation: float) -> NDArray:
    """Indices of grid pivots ``gp`` (on a hemisphere: ``p`` and ``-p`` are one pivot of ``E``)
    as starts: first the local minima of ``E`` over the 8 nearest grid neighbours, then the
    other grid pivots, each group in increasing ``E``, every pivot kept only if it is at least
    ``separation`` (radians, as lines) from every pivot kept before it (greedy)."""
    n = len(gp)
    tree = cKDTree(np.concatenate([gp, -gp]))
    ee = np.concatenate([e, e])
    _, nb = tree.query(gp, k=9)
    is_min = np.all(e[:, None] <= ee[nb[:, 1:]], axis=1)
    order = np.lexsort((e, ~is_min))  # minima first, each group by E
    chord = 2.0 * np.sin(min(float(separation), np.pi / 2) / 2.0)
    near = tree.query_ball_point(gp, chord)
    free = np.ones(n, dtype=bool)
    out = []
    for i in order:
        if free[i]:
            out.append(i)
            free[np.mod(near[i], n)] = False
    return np.array(out, dtype=int)


def _distinct_dyads(m: NDArray, p: NDArray, c: NDArray, ok: NDArray, tol: float = 1e-5) -> NDArray:
    """Indices of the dyads ``(m_k, p_k, arccos c_k)`` with ``ok``, in their given order,
    without those within ``tol`` of an earlier one modulo the equivalences
    (:func:`dyad_distance`), and without link angles of 0 or pi.  An earlier dyad is never
    replaced by a later one, so the dyads kept from a prefix of the input are a prefix of
    those kept from all of it."""
    ok = ok & (np.abs(c) < 1.0 - 1e-9)
    rho = np.arccos(np.clip(c, -1.0, 1.0))
    kept: list[int] = []
    for i in np.flatnonzero(ok):
        if kept:
            j = np.array(kept)
            best = np.full(len(j), np.inf)
            for sm, sp, flip in ((1, 1, False), (1, -1, True), (-1, 1, True), (-1, -1, False)):
                r = np.pi - rho[i] if flip else rho[i]
                d = np.maximum(np.maximum(np.linalg.norm(sm * m[i] - m[j], axis=1),
                                          np.linalg.norm(sp * p[i] - p[j], axis=1)), np.abs(r - rho[j]))
                best = np.minimum(best, d)
            if np.min(best) < tol:
                continue
        kept.append(int(i))
    return np.array(kept, dtype=int)


#: Angular separation (radians) of the grid pivots that start the global search of
#: :func:`fit_dyads`.
START_SEPARATION = np.radians(6.0)
#: A dyad is dropped by :func:`fit_dyads` when the points ``R_i p`` of its moving pivot, or the
#: points ``R_i^T m`` of its fixed pivot, stay within this RMS distance of their mean: the
#: other pivot is then free (any pivot at the right angle fits).
PIVOT_SPREAD_MIN = 1e-7


def _spread(pts: NDArray) -> NDArray:
    """RMS distance of points (K, N, 3) from their mean, per K."""
    d = pts - np.mean(pts, axis=1, keepdims=True)
    return np.sqrt(np.mean(np.sum(d * d, axis=-1), axis=1))


def fit_dyads(
    quats: ArrayLike,
    *,
    starts: int = 64,
    seed: int = 0,
    grid: int = 2000,
    max_dyads: int | None = None,
    min_dyads: int = 4,
    exclusion: float = np.radians(10.0),
    separation: float = START_SEPARATION,
    weights: ArrayLike | None = None,
    residual: str = "algebraic",
) -> list[tuple[Dyad, float]]:
    """RR dyads fitting displacements (N, 4) by least squares on eq. 16, best first.

    ``weights`` (N,), positive, default 1: a weighted least-squares fit (quadrature weights
    approximate the integral of the squared residual over a motion, see
    :func:`synthesize_from_motion`); RMS residuals are then weighted means.

    ``residual`` (:data:`FIT_RESIDUALS`): ``"algebraic"`` (default) minimises the residual of
    eq. 16, ``(R_i p) . m - cos rho`` (``Q^T F Q`` of eq. 17 on unit quaternions);
    ``"normal"`` minimises Ravani and Roth's normal distance, that residual divided by the norm
    of its gradient on the unit sphere of quaternions, ``(cos alpha_i - cos rho) /
    (2 sin alpha_i)`` with ``alpha_i = angle(R_i p, m)``, the first-order image-space distance
    of each displacement to the dyad's constraint surface
    (:mod:`ratmotion.motions.fourbar_fit`).  The normal fit starts from every dyad of the
    algebraic search below (the same starts) and refines each on its own
    (:func:`ratmotion.motions.fourbar_fit.refine_normal`; the grid dyads added whatever the
    starts keep their grid pivot and refine the other pivot and the link angle), so it keeps
    the properties stated here; the RMS residuals returned are then RMS normal residuals
    (radians).

    The fit runs in the canonical frames of the data (:func:`canonical_frames`) and maps its
    dyads back, so that the dyads found rotate with the fixed and with the body frame.
    Global search: the eigenvalue objective ``E(p) = min_m,c sum_i ((R_i p) . m - c)^2`` (the
    best circle through the points ``R_i p`` is a plane fit) is evaluated on a Fibonacci grid of
    ``grid`` moving pivots.  The starts are a fixed sequence, of which the first ``starts`` are
    used: the grid pivots in increasing ``E``, each at least ``separation`` from the earlier
    ones (so that a long flat valley of ``E`` gets starts along it), then pivots drawn from
    ``numpy.random.default_rng(seed)``.  Each starts a Levenberg-Marquardt on (p, m, c) that
    runs independently of the others.  Every distinct minimum (modulo the dyad equivalences)
    is returned with its RMS residual, and with them, whatever ``starts`` is, the
    ``min_dyads`` best grid pivots at least ``exclusion`` apart with their optimal fixed pivot
    and link angle (an objective with a single basin still gives pairs).  So the dyads found
    with ``n`` starts are among those found with more: a pair chosen from them can only get
    better with more starts.  ``max_dyads`` (default: all) keeps the best ones only, which
    gives that property up.
    """
    q = _normalize_quats(quats)
    check_residual(residual)
    if len(q) < 5:
        raise InvalidInputError(f"quats: need at least 5 displacements, got {len(q)}")
    if int(starts) < 1:
        raise InvalidInputError(f"starts: {starts!r} must be >= 1")
    n = len(q)
    wt = _weights(weights, n)
    fa, fb = canonical_frames(q, wt)
    rot = fa @ quaternion_to_matrix(q) @ fb
    gp = _fibonacci_sphere(int(grid))
    gp = gp[gp[:, 2] >= 0.0]  # E(p) = E(-p)
    # side 0 searches moving pivots (motion R_i), side 1 fixed pivots (inverse motion R_i^T:
    # (R_i p) . m = (R_i^T m) . p, the same residuals); the starts alternate between them
    sides = (rot, np.swapaxes(rot, 1, 2))
    fits = [_plane_fit(np.einsum("nij,kj->kni", r, gp), wt) for r in sides]
    seqs = [_start_pivots(gp, f[2], separation) for f in fits]
    k = int(starts)
    counts = ((k + 1) // 2, k // 2)
    rng = np.random.default_rng(seed)
    extra = [max(cnt - len(s), 0) for cnt, s in zip(counts, seqs)]
    draws = _unit(rng.standard_normal((2 * max(extra), 3))) if max(extra) else np.zeros((0, 3))
    # first the grid pivots added whatever the starts: on each side the best ones at least
    # `exclusion` apart, with their optimal plane fit
    found = []
    for side, (gn, gc, e) in enumerate(fits):
        fall = _start_pivots(gp, e, exclusion)[: int(min_dyads)]
        found.append((gp[fall], gn[fall], gc[fall], np.maximum(e[fall], 0.0)) if side == 0
                     else (gn[fall], gp[fall], gc[fall], np.maximum(e[fall], 0.0)))
    # then the local minima in the order of the starts (alternating sides), so that the
    # dyads kept for a number of starts are among those kept for more
    runs = []
    for side, (r, cnt, s) in enumerate(zip(sides, counts, seqs)):
        v0 = np.concatenate([gp[s[:cnt]], draws[side::2][: extra[side]]])
        v, nrm, c, cost = _lm_dyads(r, v0, wt) if cnt else (np.zeros((0, 3)),) * 2 + (np.zeros(0),) * 2
        runs.append((v, nrm, c, cost) if side == 0 else (nrm, v, c, cost))
    order = np.argsort(np.concatenate([2 * np.arange(counts[0]), 2 * np.arange(counts[1]) + 1]), kind="stable")
    found.append(tuple(np.concatenate([runs[0][i], runs[1][i]])[order] for i in range(4)))
    p, m, c, cost = (np.concatenate([f[i] for f in found]) for i in range(4))
    if residual == "normal":  # every candidate refined on its own, in the same order; the
        # grid dyads added whatever the starts keep their grid pivot (as in the algebraic fit)
        hold = np.concatenate([np.full(len(found[0][0]), 1), np.full(len(found[1][0]), 2),
                               np.zeros(len(found[2][0]), dtype=int)])
        p, m, c, cost = refine_normal(rot, p, m, wt, hold=hold)
    # a pivot whose points R_i p (or R_i^T m) all coincide leaves the other pivot free: the
    # dyad is not determined by the displacements (rotations about one axis and a pivot on it)
    spread = np.minimum(_spread(np.einsum("nij,kj->kni", rot, p)), _spread(np.einsum("nji,kj->kni", rot, m)))
    keep = _distinct_dyads(m, p, c, np.isfinite(cost) & (spread > PIVOT_SPREAD_MIN))
    keep = keep[np.argsort(cost[keep], kind="stable")]  # best first
    if max_dyads is not None:
        keep = keep[: int(max_dyads)]
    m_w, p_b = m[keep] @ fa, p[keep] @ fb.T  # back to the given frames: A^T m, B p
    return [(Dyad(m_w[i], p_b[i], float(np.arccos(c[k]))), float(np.sqrt(max(cost[k], 0.0) / n)))
            for i, k in enumerate(keep)]


@dataclass(frozen=True, eq=False)
class FourBarSynthesis:
    """Result of problem 2 (:func:`synthesize_fourbar`, :func:`synthesize_from_motion`) and of
    the resampled synthesis of the paper's example (:func:`synthesize_resampled`).

    ``linkage``: the chosen four-bar in its label-free form (:func:`orient_linkage`: the
    representative, driving dyad chosen from the linkage); ``link_angles_deg``: its (driving,
    coupler, driven, fixed) angles in degrees; ``type``; ``average_error_rad`` and
    ``order``/``order_defect``/``branch_defect`` with respect to the displacements
    ``evaluated`` (the given ones); ``branch_defect`` is True iff neither dyad as the input
    reaches them on one branch, ``free_inputs`` names the inputs (``"driving"``,
    ``"driven"``) that do; ``fitted``: the displacements the dyads were fitted to (the samples
    of the resampled synthesis); ``fit_error_rad``: average error on those; ``dyad_rms``: RMS residuals of
    eq. 16 of the two dyads (RMS normal residuals, radians, when ``residual == "normal"``);
    ``residual``: what the dyad fit minimised (:data:`FIT_RESIDUALS`, see :func:`fit_dyads`).
    """

    linkage: SphericalFourBar
    link_angles_deg: tuple[float, float, float, float]
    type: str
    average_error_rad: float
    order: tuple[int, ...]
    order_defect: bool
    branch_defect: bool
    evaluated: NDArray
    fitted: NDArray
    fit_error_rad: float
    dyad_rms: tuple[float, float]
    spline: SphericalMotion | None = field(default=None)
    free_inputs: tuple[str, ...] = ()
    residual: str = "algebraic"


def reach_order(linkage: SphericalFourBar, near: NearestPositions) -> tuple[tuple[int, ...], bool, bool]:
    """Order in which the linkage reaches displacements, and (order_defect, branch_defect).

    On one circuit (loop) the positions are visited cyclically from displacement 0 in the
    direction with fewer inversions; several circuits are visited circuit by circuit, ordered
    by the smallest displacement index on each (so the order depends on the coupler motion only,
    not on which dyad drives).  Branch defect *of the driving input*: the nearest positions lie on
    more than one branch piece (a crank loop, or one assembly branch of a rocker loop between the
    input's limit positions); :func:`branch_defects` tries both inputs.
    """
    n = len(near.u)
    loops = linkage.loops()
    periods = np.array([loops[i].period for i in near.loop])
    rel = np.mod(near.u - near.u[0], periods)
    # rank of each displacement's circuit: by the smallest displacement index on it
    first_index = {int(lp): int(np.min(np.flatnonzero(near.loop == lp))) for lp in np.unique(near.loop)}
    rank = np.array([first_index[int(lp)] for lp in near.loop])
    fwd = np.lexsort((rel, rank))
    bwd = np.lexsort((np.mod(-rel, periods), rank))

    def inv(o):
        o = np.asarray(o)
        i, j = np.triu_indices(n, 1)
        return int(np.sum(o[i] > o[j]))

    order = fwd if inv(fwd) <= inv(bwd) else bwd
    order_defect = bool(np.any(order != np.arange(n)))
    branch_defect = bool(len(np.unique(near.piece)) > 1)
    return tuple(int(i) for i in order), order_defect, branch_defect


def branch_defects(linkage: SphericalFourBar, quats: ArrayLike) -> tuple[bool, bool]:
    """Branch defect with the driving dyad as the input and with the driven dyad as the input.

    The coupler motion is the same either way; what changes is where it splits into branch
    pieces (a rocker input's limit positions are dead positions of that input).  A linkage
    reaches the displacements on one branch iff one of the two is False.
    """
    q = _normalize_quats(quats)
    d1 = reach_order(linkage, linkage.nearest(q))[2]
    sw = linkage.swapped()
    d2 = reach_order(sw, sw.nearest(q))[2]
    return d1, d2


def _input_is_crank(linkage: SphericalFourBar) -> bool:
    return linkage.linkage_type() in ("crank-rocker", "double-crank")


def orient_linkage(linkage: SphericalFourBar, quats: ArrayLike) -> tuple[SphericalFourBar, tuple[bool, bool]]:
    """The label-free form of a linkage for displacements (N, 4), and its branch defects.

    The driving dyad is chosen from the linkage itself, never from the order in which its dyads
    were found: (1) an input free of branch defects (:func:`branch_defects`); among equals
    (2) a crank input; then (3) the smaller folded link angle ``min(rho, pi - rho)``.  The
    result is the representative (driving, coupler and fixed angles <= 90 degrees,
    :meth:`SphericalFourBar.representative`) with the overall pivot sign (all four pivots
    negated describe the same constraints) fixed by ``det[m1, m2, R(q_j) p1] > 0`` at the
    displacement ``q_j`` where that determinant is largest in magnitude.  Every rule is
    invariant under a rotation of the fixed frame (pivots rotating with it).

    Returns
    -------
    linkage : SphericalFourBar
    defects : (bool, bool)
        Branch defect with the returned driving, resp. driven, dyad as the input.
    """
    q = _normalize_quats(quats)
    d1, d2 = branch_defects(linkage, q)
    sw = linkage.swapped()

    def key(lk, defect):
        a = min(lk.a, np.pi - lk.a)
        return (bool(defect), not _input_is_crank(lk), a)

    k1, k2 = key(linkage, d1), key(sw, d2)
    take_swapped = (k2[:2] < k1[:2]) or (k2[:2] == k1[:2] and k2[2] < k1[2] - 1e-9)
    if take_swapped:
        linkage, d1, d2 = sw, d2, d1
    rep = linkage.representative()
    det = np.linalg.det(np.stack(np.broadcast_arrays(rep.m1, rep.m2, quaternion_to_matrix(q) @ rep.p1), axis=-2))
    if det[int(np.argmax(np.abs(det)))] < 0:
        rep = SphericalFourBar(-rep.m1, -rep.p1, rep.a, -rep.m2, -rep.p2, rep.c)
    return rep, (d1, d2)


def _make_result(linkage, evaluated, fitted, rms, spline=None, residual: str = "algebraic") -> FourBarSynthesis:
    oriented, (bd1, bd2) = orient_linkage(linkage, evaluated)
    if dyad_distance((oriented.m1, oriented.p1, oriented.a), (linkage.m1, linkage.p1, linkage.a)) > 1e-9:
        rms = (rms[1], rms[0])
    linkage = oriented
    near = linkage.nearest(evaluated)
    order, od, _ = reach_order(linkage, near)
    fit_err = float(np.mean(linkage.nearest(fitted).distance)) if fitted is not evaluated else float(np.mean(near.distance))
    free = tuple(name for name, d in (("driving", bd1), ("driven", bd2)) if not d)
    return FourBarSynthesis(
        linkage=linkage,
        link_angles_deg=tuple(float(np.degrees(x)) for x in linkage.link_angles),
        type=linkage.linkage_type(),
        average_error_rad=float(np.mean(near.distance)),
        order=order,
        order_defect=od,
        branch_defect=bool(bd1 and bd2),
        evaluated=_ro(evaluated),
        fitted=_ro(fitted),
        fit_error_rad=fit_err,
        dyad_rms=rms,
        spline=spline,
        free_inputs=free,
        residual=residual,
    )


def _weights(weights: ArrayLike | None, n: int) -> NDArray:
    """Positive weights (n,) scaled to mean 1 (default all 1)."""
    if weights is None:
        return np.ones(n)
    w = np.asarray(weights, dtype=float)
    if w.shape != (n,) or not np.all(np.isfinite(w)) or not np.all(w > 0):
        raise InvalidInputError(f"weights: expected {n} finite positive numbers")
    return w * (n / np.sum(w))


def _pair_lower_bounds(dyads, fitted: NDArray, weights: NDArray | None) -> tuple[NDArray, NDArray, NDArray]:
    """Lower bounds of the average position error of every pair ``(i, j)``, ``i < j``, of
    dyads.  The displacements satisfying one dyad (eq. 16) are those that put ``R p`` on the
    circle of angular radius ``rho`` about ``m``; a rotation by ``psi`` moves a unit vector by
    at most the angle ``psi``, and ``R(q) p`` is the angle ``|angle(R(q) p, m) - rho|`` from that
    circle, so the image-space distance (half the rotation angle) of ``q`` to every displacement
    of the dyad is at least ``|angle(R(q) p, m) - rho| / 2`` (the normal distance of the dyad's
    constraint), and to the coupler motion, which satisfies both, at least the larger of the
    two.  Returns ``(i, j, bound)``."""
    rot = quaternion_to_matrix(fitted)
    mm = np.stack([d.fixed_pivot for d, _ in dyads])
    pp = np.stack([d.moving_pivot for d, _ in dyads])
    rho = np.array([d.link_angle for d, _ in dyads])
    x = np.einsum("nij,kj->kni", rot, pp)  # R(q_n) p_k, (D, N, 3)
    ang = np.arctan2(np.linalg.norm(_cross(x, mm[:, None, :]), axis=-1), np.einsum("kni,ki->kn", x, mm))
    r = np.abs(ang - rho[:, None]) / 2.0  # (D, N)
    i, j = np.triu_indices(len(dyads), 1)
    lb = np.maximum(r[i], r[j])
    w = np.ones(len(fitted)) if weights is None else weights
    return i, j, lb @ w / np.sum(w)


def _best_pair(dyads, fitted, weights: NDArray | None = None):
    """The pair of distinct dyads whose four-bar has the smallest average position error on
    ``fitted``, by branch and bound.  Two lower bounds of a candidate's refined error: the
    residual bound of :func:`_pair_lower_bounds` (cheap, all pairs at once) and the coarse error
    (nearest of dense samples) minus the sample spacing ``h``.  Candidates are taken in the
    order of the first bound until it exceeds the best refined error; a candidate is refined
    only if its second bound does not exceed it.  Every pair not refined is provably not
    better, so the result is the best refined pair, whatever the order in which the dyads were
    found (up to exact ties), and adding dyads can only make it better."""
    if len(dyads) < 2:
        return None
    ii, jj, lbs = _pair_lower_bounds(dyads, fitted, weights)
    best = None
    for k in np.argsort(lbs, kind="stable"):
        if best is not None and lbs[k] > best[0]:
            break
        (d1, r1), (d2, r2) = dyads[ii[k]], dyads[jj[k]]
        try:
            lk = SphericalFourBar.from_dyads(d1, d2)
        except InvalidInputError:
            continue
        if not lk.loops():
            continue
        err = float(np.average(lk.nearest(fitted).distance, weights=weights))
        if best is None or err < best[0] - 1e-15:
            best = (err, lk, (r1, r2))
    return best


def synthesize_fourbar(quats: ArrayLike, *, starts: int = 64, seed: int = 0, evaluate_on: ArrayLike | None = None,
                       residual: str = "algebraic") -> FourBarSynthesis | None:
    """Problem 2 (§5): a spherical four-bar approximating N >= 5 displacements (N, 4).

    Dyads from :func:`fit_dyads` (``residual``: ``"algebraic"``, least squares on eq. 16, or
    ``"normal"``, Ravani and Roth's normal distance, see :func:`fit_dyads`); every pair of
    distinct dyads forms a candidate linkage and the one with the smallest average position
    error on the displacements is chosen (deterministic given ``seed``).  Returns None when no
    pair of distinct dyads assembles.
    """
    q = _normalize_quats(quats)
    dyads = fit_dyads(q, starts=starts, seed=seed, residual=residual)
    best = _best_pair(dyads, q)
    if best is None:
        return None
    ev = q if evaluate_on is None else _normalize_quats(evaluate_on, "evaluate_on")
    return _make_result(best[1], ev, q, best[2], residual=residual)


def synthesize_resampled(
    quats: ArrayLike,
    samples: int,
    *,
    times: ArrayLike | None = None,
    starts: int = 64,
    seed: int = 0,
    residual: str = "algebraic",
) -> FourBarSynthesis | None:
    """The paper's example (§6): problem 2 on a NURBS motion through the displacements.  They
    are interpolated by a C2 cubic quaternion B-spline
    (:func:`ratmotion.motions.spatial.interpolate_spherical`), which is sampled at ``samples``
    uniform parameters (the paper: 37 = 10 + 9 x 3), and the four-bar is synthesised from the
    samples, so that the order of the positions is kept.  Error, order and defects are reported
    for the given displacements.  (Problem 3 of §5, a NURBS motion keeping a four-bar's
    constraints, is :func:`constrained_motion`.)  ``residual``: as in :func:`fit_dyads`."""
    q = _normalize_quats(quats)
    if int(samples) < 5:
        raise InvalidInputError(f"samples: {samples!r} must be >= 5")
    spl = interpolate_spherical(q, times)
    t0, t1 = spl.t_range
    s = spl.quaternions(np.linspace(t0, t1, int(samples)))
    dyads = fit_dyads(s, starts=starts, seed=seed, residual=residual)
    best = _best_pair(dyads, s)
    if best is None:
        return None
    return _make_result(best[1], q, s, best[2], spline=spl, residual=residual)


MOTION_FITS: tuple[str, ...] = ("samples", "continuous")


def motion_samples(motion: SphericalMotion, samples: int) -> tuple[NDArray, NDArray]:
    """``samples`` uniform parameters over the motion's range and its unit quaternions there:
    ``(t (samples,), quats (samples, 4))``.  Both ends are included unless the motion is closed
    (the same displacement at both ends, to 1e-9 in image space): then the end is left out,
    so that no displacement is given twice."""
    a, b = motion.t_range
    ends = motion.quaternions(np.array([a, b]))
    closed = bool(image_distance(ends[0], ends[1]) <= 1e-9)
    t = np.linspace(a, b, int(samples) + int(closed))[: int(samples)]
    return t, motion.quaternions(t)


def _gauss_nodes(motion: SphericalMotion, per_span: int) -> tuple[NDArray, NDArray]:
    """Gauss-Legendre nodes (``per_span`` per knot span) and weights (``dt`` measure)."""
    x, w = np.polynomial.legendre.leggauss(int(per_span))
    u = np.unique(motion.knots)
    a, b = motion.t_range
    u = u[(u >= a) & (u <= b)]
    h = np.diff(u)[:, None]
    t = (u[:-1, None] + h * (x + 1.0) / 2.0).ravel()
    return t, (h * w / 2.0).ravel()


def synthesize_from_motion(
    motion: SphericalMotion,
    *,
    samples: int = 64,
    fit: str = "samples",
    per_span: int = 8,
    starts: int = 64,
    seed: int = 0,
    residual: str = "algebraic",
) -> FourBarSynthesis | None:
    """Problem 2 of §5 as the paper states it: plan a desired motion with a NURBS motion, then
    fit a four-bar to it.

    ``fit = "samples"``: the motion is sampled at ``samples`` uniform parameters
    (:func:`motion_samples`) and problem 2 is solved on the samples.  ``fit = "continuous"``:
    the dyads minimise the integral over the parameter of the squared residual of eq. 16,
    ``int ((R(t) p) . m - cos rho)^2 dt``, by Gauss-Legendre quadrature (``per_span`` nodes per
    knot span, weighted least squares in :func:`fit_dyads`), and the pair minimises the
    quadrature-weighted average position error.  Either way error, order and defects are
    reported on the ``samples`` uniform samples (``evaluated``); ``fitted`` holds what was fitted.
    ``residual``: the residual the dyads minimise, as in :func:`fit_dyads` (with
    ``"normal"`` the continuous fit integrates the squared normal residual).
    """
    if not isinstance(motion, SphericalMotion):
        raise InvalidInputError(f"motion: expected a SphericalMotion, got {type(motion).__name__}")
    if fit not in MOTION_FITS:
        raise InvalidInputError(f"fit: {fit!r} not one of {', '.join(MOTION_FITS)}")
    check_residual(residual)
    if int(samples) < 5:
        raise InvalidInputError(f"samples: {samples!r} must be >= 5")
    _, ev = motion_samples(motion, samples)
    if fit == "samples":
        return synthesize_fourbar(ev, starts=starts, seed=seed, residual=residual)
    tn, wn = _gauss_nodes(motion, per_span)
    qn = motion.quaternions(tn)
    w = _weights(wn, len(qn))
    dyads = fit_dyads(qn, starts=starts, seed=seed, weights=w, residual=residual)
    best = _best_pair(dyads, qn, w)
    if best is None:
        return None
    res = _make_result(best[1], _normalize_quats(ev), qn, best[2], residual=residual)
    fit_err = float(np.average(res.linkage.nearest(qn).distance, weights=w))
    return FourBarSynthesis(**{**res.__dict__, "fit_error_rad": fit_err})


# ------------------------------------------------------------------------------------------------
# Constrained NURBS motion approximation (the third problem of §5)


def constraint_residual(linkage: SphericalFourBar, quats: ArrayLike) -> NDArray:
    """The two dyad quadrics of eq. 16, ``(R(q) p_k) . m_k - cos rho_k`` (k = driving, driven),
    on unit quaternions (..., 4): shape (..., 2).  Zero iff ``q`` is a coupler position
    (eq. 17: ``Q^T F_k Q / |Q|^2``)."""
    q = np.asarray(quats, dtype=float)
    return linkage.quadrics(q) / np.sum(q * q, axis=-1)[..., None]


def normal_constraint_residual(linkage: SphericalFourBar, quats: ArrayLike) -> NDArray:
    """The normal residuals of the two dyads (Ravani and Roth's normal distance): the residuals
    of :func:`constraint_residual` divided by the norms of their gradients on the unit sphere of
    quaternions, ``(cos alpha_k - cos rho_k) / (2 sin alpha_k)`` with
    ``alpha_k = angle(R(q) p_k, m_k)``, the first-order image-space distances of ``q`` to the
    two constraint surfaces (:func:`ratmotion.motions.fourbar_fit.dyad_normal_residual`).
    Quaternions (..., 4) -> (..., 2)."""
    q = np.asarray(quats, dtype=float)
    return np.stack([dyad_normal_residual(d.fixed_pivot, d.moving_pivot, d.link_angle, q)
                     for d in (linkage.driving, linkage.driven)], -1)


def motion_constraint_residual(linkage: SphericalFourBar, motion: SphericalMotion, per_span: int = 64) -> float:
    """Max over dense samples (``per_span`` per knot span, ends included) of the constraint
    residual (:func:`constraint_residual`) on the motion's unit quaternions."""
    u = np.unique(motion.knots)
    s = np.linspace(0.0, 1.0, int(per_span) + 1)[:-1]
    t = np.concatenate([(u[:-1, None] + np.diff(u)[:, None] * s).ravel(), u[-1:]])
    return float(np.max(np.abs(constraint_residual(linkage, motion.quaternions(t)))))


@dataclass(frozen=True, eq=False)
class ConstrainedMotion:
    """Result of :func:`constrained_motion`: ``motion`` (cubic quaternion B-spline, degree 6)
    through the displacements at ``times``, whose extra control points minimise the linkage's
    constraint residual; ``residual`` R and ``interpolant_residual`` R0 (the same for the plain
    C2 interpolant ``interpolant``, :func:`ratmotion.motions.spatial.interpolate_spherical`),
    the maximum found by :func:`_max_residual` (:data:`RESIDUAL_SAMPLES` samples per knot span,
    every local maximum of the samples refined by a bounded scalar search: a lower bound of
    the true maximum that equals it when the residual has at most one local maximum between
    neighbouring samples); ``lower_bound``: the residual at the displacements themselves (no
    motion through them does better).  ``min_weight``: the smallest ``|Q|^2`` (the motion's
    weight) at those samples, ``weight_ok`` whether it stayed above :data:`WEIGHT_FLOOR` / 4
    (else the fit could not keep the weight away from 0: the motion turns fast where it dips,
    and the residual there is only as good as the sampling)."""

    motion: SphericalMotion
    times: NDArray
    residual: float
    interpolant_residual: float
    interpolant: SphericalMotion
    lower_bound: float
    extra_knots: int
    min_weight: float = 1.0
    weight_ok: bool = True


#: Samples per knot span of :func:`_max_residual` (before the local refinement).
RESIDUAL_SAMPLES = 256
#: The fit of :func:`constrained_motion` keeps ``|Q|^2`` at or above this (the displacements
#: are unit quaternions, so the plain interpolant is near 1).
WEIGHT_FLOOR = 0.25


def _max_residual(linkage: SphericalFourBar, motion: SphericalMotion,
                  per_span: int = RESIDUAL_SAMPLES) -> tuple[float, float]:
    """``(max residual, min |Q|^2)`` of a quaternion B-spline motion: the largest
    :func:`constraint_residual` over ``per_span`` uniform samples per knot span (ends
    included), every local maximum of the samples refined by a bounded Brent search between
    its neighbouring samples (a maximum between samples counts), and the smallest squared
    norm of the quaternion curve at the samples."""
    from scipy.optimize import minimize_scalar

    u = np.unique(motion.knots)
    s = np.linspace(0.0, 1.0, int(per_span) + 1)[:-1]
    t = np.concatenate([(u[:-1, None] + np.diff(u)[:, None] * s).ravel(), u[-1:]])
    gen = motion.generator(t)
    w = np.sum(gen * gen, axis=1)
    r = np.max(np.abs(constraint_residual(linkage, gen)), axis=1)
    best = float(r.max())
    inner = np.flatnonzero((r[1:-1] >= r[:-2]) & (r[1:-1] >= r[2:])) + 1
    # the largest local maxima (a smooth residual peaks near its samples' largest values)
    inner = inner[np.argsort(-r[inner])][:16]
    inner = inner[r[inner] >= 0.5 * best]
    for i in inner:
        f = lambda x: -float(np.max(np.abs(constraint_residual(linkage, motion.generator(np.array([x]))))))  # noqa: E731
        opt = minimize_scalar(f, bounds=(float(t[i - 1]), float(t[i + 1])), method="bounded",
                              options={"xatol": 1e-13 * (float(u[-1]) - float(u[0]))})
        best = max(best, -float(opt.fun))
    return best, float(w.min())


def constrained_motion(
    linkage: SphericalFourBar,
    quats: ArrayLike,
    times: ArrayLike | None = None,
    *,
    extra_knots: int = 3,
    per_span: int = 12,
    regularization: float = 1e-3,
) -> ConstrainedMotion:
    """Problem 3 of §5: a NURBS motion through displacements (N, 4) at ``times`` keeping the
    kinematic constraints of ``linkage`` (eqs. 16-17).

    As the paper proposes, the motion first gets more control points than interpolation needs:
    a cubic quaternion B-spline (eq. 13) with clamped ends and ``extra_knots`` inner knots
    spaced evenly inside each interval ``[t_i, t_i+1]`` (``N + (N - 1) extra_knots + 1``
    control points).  The interpolation conditions ``Q(t_i) = q_i`` (sign-aligned unit
    quaternions) are linear, so the control points are ``C = C_0 + Z Y`` with ``Z`` a basis of
    their null space; the free ``Y`` (the extra control points) are chosen by Gauss-Newton
    least squares on the constraint residuals ``Q^T F_k Q / |Q|^2`` (eq. 17) at ``per_span``
    points of every span, with a small term ``regularization (|Q|^2 - 1)`` and a one-sided
    penalty that keeps the weight ``|Q|^2`` at or above :data:`WEIGHT_FLOOR` on a four times
    finer grid when the fit without it lets the weight dip below a quarter of the floor
    (made stronger, up to twice, while it still dips; ``weight_ok`` says whether that
    worked), starting from the least-squares copy of the
    plain C2 interpolant.  The motion reproduces every displacement exactly (up to
    rounding), whatever the fit does.  The residuals reported are the maxima found by
    :func:`_max_residual` (dense samples refined at their local maxima).
    """
    from scipy.interpolate import BSpline
    from scipy.optimize import least_squares

    q = align_signs(_normalize_quats(quats))
    n = len(q)
    if n < 2:
        raise InvalidInputError(f"quats: need at least 2 displacements, got {n}")
    k_extra = int(extra_knots)
    if k_extra < 1:
        raise InvalidInputError(f"extra_knots: {extra_knots!r} must be >= 1")
    plain = interpolate_spherical(q, times)
    t = np.linspace(0.0, 1.0, n) if times is None else np.asarray(times, dtype=float)
    frac = np.arange(k_extra + 1) / (k_extra + 1)
    breaks = np.concatenate([(t[:-1, None] + np.diff(t)[:, None] * frac).ravel(), t[-1:]])
    knots = np.concatenate([np.full(3, t[0]), breaks, np.full(3, t[-1])])
    m = len(knots) - 4
    b_data = BSpline.design_matrix(t, knots, 3).toarray()
    # the interpolation conditions B C = q: particular solution and null space
    c0 = np.linalg.lstsq(b_data, q, rcond=None)[0]
    _, sv, vt = np.linalg.svd(b_data)
    z = vt[int(np.sum(sv > 1e-12 * sv[0])):].T  # (m, m - n)
    s = np.linspace(0.0, 1.0, int(per_span) + 1)[:-1]
    ts = np.concatenate([(breaks[:-1, None] + np.diff(breaks)[:, None] * s).ravel(), breaks[-1:]])
    b_s = BSpline.design_matrix(ts, knots, 3).toarray()
    bz = b_s @ z
    q_s0 = b_s @ c0
    f = np.stack([linkage.driving.matrix(), linkage.driven.matrix()])  # (2, 4, 4), eq. 18
    mu = float(regularization)
    # the weight |Q|^2 is held above WEIGHT_FLOOR on a grid four times finer than the fit's
    # (a one-sided penalty, zero where the floor holds): where it dips towards 0 the motion
    # turns fast and the residual between the fit's points is not controlled
    sw = np.linspace(0.0, 1.0, 4 * int(per_span) + 1)[:-1]
    tw = np.concatenate([(breaks[:-1, None] + np.diff(breaks)[:, None] * sw).ravel(), breaks[-1:]])
    b_w = BSpline.design_matrix(tw, knots, 3).toarray()
    bzw, q_w0 = b_w @ z, b_w @ c0

    def fit(y0: NDArray, beta: float) -> NDArray:
        def residuals(y):
            yy = y.reshape(-1, 4)
            qq = q_s0 + bz @ yy
            nn = np.sum(qq * qq, axis=1)
            r = np.einsum("si,kij,sj->sk", qq, f, qq) / nn[:, None]
            if not beta:
                return np.concatenate([r.ravel(), mu * (nn - 1.0)])
            qw = q_w0 + bzw @ yy
            low = np.maximum(WEIGHT_FLOOR - np.sum(qw * qw, axis=1), 0.0)
            return np.concatenate([r.ravel(), mu * (nn - 1.0), beta * low])

        def jacobian(y):
            yy = y.reshape(-1, 4)
            qq = q_s0 + bz @ yy
            nn = np.sum(qq * qq, axis=1)
            fq = np.einsum("kij,sj->ski", f, qq)
            r = np.einsum("si,ski->sk", qq, fq) / nn[:, None]
            g = 2.0 * (fq - r[..., None] * qq[:, None, :]) / nn[:, None, None]  # d r / d Q
            jr = np.einsum("sj,ska->skja", bz, g).reshape(len(ts) * 2, -1)
            jn = np.einsum("sj,sa->sja", bz, 2.0 * mu * qq).reshape(len(ts), -1)
            if not beta:
                return np.concatenate([jr, jn])
            qw = q_w0 + bzw @ yy
            active = (np.sum(qw * qw, axis=1) < WEIGHT_FLOOR)[:, None]
            jw = np.einsum("sj,sa->sja", bzw, -2.0 * beta * qw * active).reshape(len(tw), -1)
            return np.concatenate([jr, jn, jw])

        return least_squares(residuals, y0, jac=jacobian, method="lm", xtol=1e-15, ftol=1e-15, gtol=1e-15,
                             max_nfev=200).x

    # start: the extra control points that copy the plain interpolant best
    y = np.linalg.lstsq(bz, plain.generator(ts) - q_s0, rcond=None)[0].ravel()
    for beta in (0.0, 1.0, 10.0, 100.0):  # the floor only while the weight dips, stronger each time
        y = fit(y, beta)
        motion = SphericalMotion.from_quaternion_curve(3, knots, c0 + z @ y.reshape(-1, 4))
        res, w_min = _max_residual(linkage, motion)
        if w_min >= WEIGHT_FLOOR / 4:
            break
    if w_min < WEIGHT_FLOOR / 4:
        import warnings

        warnings.warn(f"constrained_motion: the fitted weight |Q|^2 dips to {w_min:.3g} (below "
                      f"{WEIGHT_FLOOR / 4:g}); the motion turns fast there and its residual is "
                      "only as good as the sampling", stacklevel=2)
    res0, _ = _max_residual(linkage, plain)
    lower = float(np.max(np.abs(constraint_residual(linkage, q))))
    return ConstrainedMotion(motion, _ro(t), res, res0, plain, lower, k_extra, w_min, bool(w_min >= WEIGHT_FLOOR / 4))
