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
requested error), :func:`synthesize_fourbar` (problem 2: least squares on eq. 16 with a seeded
global search; :func:`synthesize_from_motion` with a NURBS motion as the input),
:func:`constrained_motion` (problem 3: a NURBS motion through the displacements whose extra
control points keep the four-bar constraints) and :func:`synthesize_resampled` (the paper's
example: spline through the displacements, resampled, then problem 2).  Defects are decided
from the linkage, with either dyad as the input (:func:`branch_defects`,
:func:`orient_linkage`).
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
from .quaternion import align_signs, quaternion_to_matrix, rotation_angle
from .spatial import SphericalMotion, interpolate_spherical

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


# ------------------------------------------------------------------------------------------------
# Quaternion helpers (scalar last)


#: Rotation matrices of quaternions ``(..., 4)`` (scalar last, normalized), the one
#: implementation :func:`ratmotion.motions.quaternion.quaternion_to_matrix` under this
#: module's public name.
quat_to_matrix = quaternion_to_matrix


def matrix_to_quat(r: ArrayLike) -> NDArray:
    """Unit quaternions (..., 4), scalar last, of rotation matrices ``r`` (..., 3, 3)."""
    r = np.asarray(r, dtype=float)
    flat = r.reshape(-1, 3, 3)
    q = Rotation.from_matrix(flat).as_quat()
    return q.reshape(r.shape[:-2] + (4,))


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
        not assemble.  Signs are not aligned."""
        theta = np.asarray(theta, dtype=float)
        sigma = np.broadcast_to(np.asarray(sigma, dtype=float), theta.shape)
        p1w, al, be, k, s2 = _loop_closure(self.m1, self.m2, self.a, self.b, self.c, theta)
        ok = (k >= -1e-12) & (s2 > 1e-15)
        with np.errstate(invalid="ignore", divide="ignore"):
            gam = sigma * np.sqrt(np.where(ok, np.maximum(k, 0.0), 0.0) / np.where(ok, s2, 1.0))
        p2w = al[..., None] * self.m2 + be[..., None] * p1w + gam[..., None] * _cross(self.m2, p1w)
        ew = _frame(p1w, p2w)
        eb = _frame(self.p1, self.p2)
        r = ew @ eb.T
        shape = theta.shape
        r = np.where(ok[..., None, None], r, np.eye(3))
        q = matrix_to_quat(r.reshape(-1, 3, 3)).reshape(shape + (4,))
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

    def nearest(self, quats: ArrayLike, samples: int = 720, iters: int = 40) -> NearestPositions:
        """Nearest coupler positions to displacements (N, 4): dense sampling of every loop,
        then golden-section refinement of the loop parameter (vectorized over N)."""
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
        j = np.empty(len(q), dtype=int)
        d0 = np.empty(len(q))
        for s in range(0, len(q), 128):  # blocks bound the (block, samples, 4) temporaries
            dist = image_distance(q[s : s + 128, None, :], q_all[None, :, :])
            dist = np.where(np.isnan(dist), np.inf, dist)
            j[s : s + 128] = np.argmin(dist, axis=1)
            d0[s : s + 128] = np.min(dist, axis=1)
        u0, li = u_all[j], l_all[j]
        periods = np.array([lp.period for lp in loops])[li]
        h = periods / np.array([len(x) for x in us])[li]
        lo_u, hi_u = u0 - h, u0 + h

        def f(uu):
            out = np.empty(len(uu))
            for i, lp in enumerate(loops):
                sel = li == i
                if np.any(sel):
                    out[sel] = image_distance(q[sel], self.loop_positions(lp, uu[sel]))
            return np.where(np.isnan(out), np.inf, out)

        gr = (np.sqrt(5.0) - 1.0) / 2.0
        xa, xb = lo_u, hi_u
        xc, xd = xb - gr * (xb - xa), xa + gr * (xb - xa)
        fc, fd = f(xc), f(xd)
        for _ in range(iters):
            left = fc < fd  # the minimum lies in [xa, xd]
            xb = np.where(left, xd, xb)
            xa = np.where(left, xa, xc)
            x_new = np.where(left, xb - gr * (xb - xa), xa + gr * (xb - xa))
            f_new = f(x_new)
            xc, xd, fc, fd = (
                np.where(left, x_new, xd),
                np.where(left, xc, x_new),
                np.where(left, f_new, fd),
                np.where(left, fc, f_new),
            )
        lo_u, hi_u = xa, xb
        um = 0.5 * (lo_u + hi_u)
        dm = f(um)
        better = dm < d0
        u_best = np.mod(np.where(better, um, u0), periods)
        d_best = np.where(better, dm, d0)
        kinds = np.array([lp.kind == "rocker" for lp in loops])[li]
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


@dataclass(frozen=True, eq=False)
class FourBarApproximation:
    """Problem 1 result: ``motion`` (a spherical motion of a C2 cubic quaternion B-spline,
    parameter ``t`` in ``[0, L]``, ``L`` the image-space length of the loop) approximates loop
    ``loop`` of ``linkage``.  The coupler position matched with ``motion(t)`` is the loop position
    at ``u = loop_parameter(t)`` (piecewise linear through ``table_t``, ``table_u``: ``t`` is
    the arc length of the sampled loop).  ``error_rad``: max image-space distance between the
    two over ``check_points`` parameters; ``segments``: number of spline spans."""

    linkage: SphericalFourBar
    loop: Loop
    motion: SphericalMotion
    error_rad: float
    tolerance_rad: float
    segments: int
    check_points: int
    table_t: NDArray
    table_u: NDArray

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
) -> FourBarApproximation:
    """Problem 1 (§5): a C2 cubic quaternion B-spline motion approximating a coupler loop within
    ``tolerance_rad`` (image-space angle), doubling the number of spans until met.

    The loop (position analysis, :meth:`SphericalFourBar.loop_positions`) is parameterised by
    image-space arc length; the spline interpolates sign-aligned positions at uniform arc
    length (periodic when the quaternion loop closes with the same sign, not-a-knot ends
    otherwise), and the error is checked at ``check_factor`` parameters per span against the
    position analysis.  Raises :class:`InterpolationError` if ``max_segments`` spans do not
    suffice.
    """
    if not (np.isfinite(tolerance_rad) and tolerance_rad > 0):
        raise InvalidInputError(f"tolerance_rad: {tolerance_rad!r} must be > 0")
    loops = linkage.loops()
    if not (0 <= loop < len(loops)):
        raise InvalidInputError(f"loop: {loop} not in [0, {len(loops)})")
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
            return FourBarApproximation(
                linkage, lp, motion, err, float(tolerance_rad), m, len(tc), _ro(tt), _ro(tu)
            )
        m *= 2
    raise InterpolationError(
        f"tolerance_rad: {tolerance_rad!r} not met with {max_segments} spans (error {err:.3g})"
    )


# ------------------------------------------------------------------------------------------------
# Synthesis (problem 2)


def _tangent_basis(v: NDArray) -> NDArray:
    """Orthonormal tangent bases (..., 3, 2) at unit vectors ``v`` (..., 3)."""
    ax = np.where(np.abs(v[..., :1]) < 0.9, np.array([1.0, 0.0, 0.0]), np.array([0.0, 1.0, 0.0]))
    t1 = _unit(_cross(v, ax))
    t2 = _cross(v, t1)
    return np.stack([t1, t2], -1)


def _tangent_basis_toward(v: NDArray, ref: NDArray) -> NDArray:
    """Orthonormal tangent bases (..., 3, 2) at unit vectors ``v`` with the first vector normal
    to the plane of ``v`` and ``ref`` (equivariant: rotating ``v`` and ``ref`` together rotates
    the basis); the fixed-axis basis of :func:`_tangent_basis` where ``ref`` is nearly parallel."""
    c = _cross(v, ref)
    n = np.linalg.norm(c, axis=-1, keepdims=True)
    fallback = _tangent_basis(v)[..., 0]
    t1 = np.where(n > 1e-6, c / np.where(n > 1e-6, n, 1.0), fallback)
    t2 = _cross(v, t1)
    return np.stack([t1, t2], -1)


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


def _lm_dyads(rot: NDArray, p: NDArray, m: NDArray, c: NDArray, iters: int = 200, w: NDArray | None = None):
    """Batched Levenberg-Marquardt on residuals ``sqrt(w_i) ((R_i p) . m - c)`` (eq. 16) over
    starts (K,) with p, m on the unit sphere (tangent-space steps) and c free."""
    k = len(p)
    lam = np.full(k, 1e-3)
    sw = np.ones(rot.shape[0]) if w is None else np.sqrt(w)

    def resid(p, m, c):
        return sw * (np.einsum("nij,kj,ki->kn", rot, p, m) - c[:, None])

    r = resid(p, m, c)
    cost = np.sum(r * r, axis=1)
    for _ in range(iters):
        # the basis at p lives in the body frame; the one at m is built from the world vector
        # R_0 p, so that the iterates (Marquardt scaling included) rotate with the fixed frame
        tp, tm = _tangent_basis(p), _tangent_basis_toward(m, np.einsum("ij,kj->ki", rot[0], p))
        rtm = np.einsum("nji,kj->kni", rot, m)  # R_i^T m
        rp = np.einsum("nij,kj->kni", rot, p)  # R_i p
        jac = np.concatenate(
            [np.einsum("kni,kia->kna", rtm, tp), np.einsum("kni,kia->kna", rp, tm), -np.ones((k, rot.shape[0], 1))],
            axis=2,
        ) * sw[None, :, None]
        jtj = np.einsum("kna,knb->kab", jac, jac)
        jtr = np.einsum("kna,kn->ka", jac, r)
        h = jtj + lam[:, None, None] * (np.eye(5) * (np.einsum("kaa->ka", jtj)[:, :, None] + 1e-12))
        step = -np.linalg.solve(h, jtr[..., None])[..., 0]
        pn = _unit(p + np.einsum("kia,ka->ki", tp, step[:, :2]))
        mn = _unit(m + np.einsum("kia,ka->ki", tm, step[:, 2:4]))
        cn = c + step[:, 4]
        rn = resid(pn, mn, cn)
        costn = np.sum(rn * rn, axis=1)
        ok = costn < cost
        p = np.where(ok[:, None], pn, p)
        m = np.where(ok[:, None], mn, m)
        c = np.where(ok, cn, c)
        r = np.where(ok[:, None], rn, r)
        small = np.abs(cost - costn) <= 1e-30 + 1e-15 * cost
        cost = np.where(ok, costn, cost)
        lam = np.where(ok, lam / 3.0, lam * 4.0)
        lam = np.clip(lam, 1e-12, 1e12)
        if np.all(small | (lam >= 1e12)):
            break
    return p, m, c, cost


def fit_dyads(
    quats: ArrayLike,
    *,
    starts: int = 64,
    seed: int = 0,
    grid: int = 2000,
    max_dyads: int = 8,
    min_dyads: int = 4,
    exclusion: float = np.radians(10.0),
    weights: ArrayLike | None = None,
) -> list[tuple[Dyad, float]]:
    """RR dyads fitting displacements (N, 4) by least squares on eq. 16, best first.

    ``weights`` (N,), positive, default 1: a weighted least-squares fit (quadrature weights
    approximate the integral of the squared residual over a motion, see
    :func:`synthesize_from_motion`); RMS residuals are then weighted means.

    Global search: the eigenvalue objective ``E(p) = min_m,c sum_i ((R_i p) . m - c)^2`` (the
    best circle through the points ``R_i p`` is a plane fit) is evaluated on a Fibonacci grid of
    ``grid`` moving pivots; its best local minima, filled up to ``starts`` with seeded random
    pivots, start a batched Levenberg-Marquardt on (p, m, c).  Distinct minima modulo the dyad
    equivalences are returned with their RMS residual (at most ``max_dyads``).  When fewer
    than ``min_dyads`` are found (the objective may have a single basin), the best grid pivots
    at least ``exclusion`` (radians) from the moving pivots found are added with their optimal
    fixed pivot and link angle, so that pairs can still be formed.
    """
    q = _normalize_quats(quats)
    if len(q) < 5:
        raise InvalidInputError(f"quats: need at least 5 displacements, got {len(q)}")
    if int(starts) < 1:
        raise InvalidInputError(f"starts: {starts!r} must be >= 1")
    rot = quaternion_to_matrix(q)
    n = len(q)
    wt = _weights(weights, n)
    gp = _fibonacci_sphere(int(grid))
    gp = gp[gp[:, 2] >= 0.0]  # E(p) = E(-p)
    _, _, e = _plane_fit(np.einsum("nij,kj->kni", rot, gp), wt)
    tree = cKDTree(np.concatenate([gp, -gp]))
    ee = np.concatenate([e, e])
    _, nb = tree.query(gp, k=9)
    is_min = np.all(e[:, None] <= ee[nb[:, 1:]], axis=1)
    idx = np.flatnonzero(is_min)
    idx = idx[np.argsort(e[idx], kind="stable")][: int(starts)]
    p0 = gp[idx]
    extra = int(starts) - len(p0)
    if extra > 0:
        rng = np.random.default_rng(seed)
        p0 = np.concatenate([p0, _unit(rng.standard_normal((extra, 3)))])
    m0, c0, _ = _plane_fit(np.einsum("nij,kj->kni", rot, p0), wt)
    p, m, c, cost = _lm_dyads(rot, p0, m0, c0, w=wt)
    order = np.argsort(cost, kind="stable")
    found: list[tuple[Dyad, float]] = []
    for i in order:
        if not (abs(c[i]) < 1.0 - 1e-9) or not np.isfinite(cost[i]):
            continue
        rho = float(np.arccos(c[i]))
        cand = (m[i], p[i], rho)
        if any(dyad_distance(cand, (d.fixed_pivot, d.moving_pivot, d.link_angle)) < 1e-5 for d, _ in found):
            continue
        found.append((Dyad(m[i], p[i], rho), float(np.sqrt(cost[i] / n))))
        if len(found) >= max_dyads:
            break
    if len(found) < min_dyads:
        # few stationary dyads (E may have a single basin): add the best grid pivots at least
        # `exclusion` away from the moving pivots found, with their optimal (m, c)
        gm, gc, _ = _plane_fit(np.einsum("nij,kj->kni", rot, gp), wt)
        cos_ex = np.cos(exclusion)
        for i in np.argsort(e, kind="stable"):
            if len(found) >= min_dyads:
                break
            if not abs(gc[i]) < 1.0 - 1e-9:
                continue
            if any(abs(gp[i] @ d.moving_pivot) > cos_ex for d, _ in found):
                continue
            found.append((Dyad(gm[i], gp[i], float(np.arccos(gc[i]))), float(np.sqrt(max(e[i], 0.0) / n))))
    return found


@dataclass(frozen=True, eq=False)
class FourBarSynthesis:
    """Problem 2/3 result.

    ``linkage``: the chosen four-bar in its label-free form (:func:`orient_linkage`: the
    representative, driving dyad chosen from the linkage); ``link_angles_deg``: its (driving,
    coupler, driven, fixed) angles in degrees; ``type``; ``average_error_rad`` and
    ``order``/``order_defect``/``branch_defect`` with respect to the displacements
    ``evaluated`` (the given ones); ``branch_defect`` is True iff neither dyad as the input
    reaches them on one branch, ``free_inputs`` names the inputs (``"driving"``,
    ``"driven"``) that do; ``fitted``: the displacements the dyads were fitted to (the samples
    for problem 3); ``fit_error_rad``: average error on those; ``dyad_rms``: RMS residuals of
    eq. 16 of the two dyads.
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


def _make_result(linkage, evaluated, fitted, rms, spline=None) -> FourBarSynthesis:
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
    )


def _weights(weights: ArrayLike | None, n: int) -> NDArray:
    """Positive weights (n,) scaled to mean 1 (default all 1)."""
    if weights is None:
        return np.ones(n)
    w = np.asarray(weights, dtype=float)
    if w.shape != (n,) or not np.all(np.isfinite(w)) or not np.all(w > 0):
        raise InvalidInputError(f"weights: expected {n} finite positive numbers")
    return w * (n / np.sum(w))


def _best_pair(dyads, fitted, weights: NDArray | None = None):
    """The pair of distinct dyads whose four-bar has the smallest average position error on
    ``fitted``.  Branch and bound: the coarse error (nearest of dense samples) of a candidate
    exceeds its refined error by at most the sample spacing ``h``, so candidates are refined in
    the order of ``coarse - h`` until that lower bound exceeds the best refined error; the
    result does not depend on the order in which the dyads were found (up to exact ties)."""
    cands = []
    for i in range(len(dyads)):
        for j in range(i + 1, len(dyads)):
            (d1, r1), (d2, r2) = dyads[i], dyads[j]
            try:
                lk = SphericalFourBar.from_dyads(d1, d2)
            except InvalidInputError:
                continue
            if not lk.loops():
                continue
            near = lk.nearest(fitted, iters=0)
            coarse = float(np.average(near.distance, weights=weights))
            cands.append((coarse - 1.0 * near.spacing, coarse, len(cands), lk, (r1, r2)))
    if not cands:
        return None
    cands.sort(key=lambda x: (x[0], x[1], x[2]))
    best = None
    for lb, _, _, lk, rms in cands:
        if best is not None and lb > best[0]:
            break
        err = float(np.average(lk.nearest(fitted).distance, weights=weights))
        if best is None or err < best[0] - 1e-15:
            best = (err, lk, rms)
    return best


def synthesize_fourbar(quats: ArrayLike, *, starts: int = 64, seed: int = 0, evaluate_on: ArrayLike | None = None) -> FourBarSynthesis | None:
    """Problem 2 (§5): a spherical four-bar approximating N >= 5 displacements (N, 4).

    Dyads from :func:`fit_dyads`; every pair of distinct dyads forms a candidate linkage and the
    one with the smallest average position error on the displacements is chosen (deterministic
    given ``seed``).  Returns None when no pair of distinct dyads assembles.
    """
    q = _normalize_quats(quats)
    dyads = fit_dyads(q, starts=starts, seed=seed)
    best = _best_pair(dyads, q)
    if best is None:
        return None
    ev = q if evaluate_on is None else _normalize_quats(evaluate_on, "evaluate_on")
    return _make_result(best[1], ev, q, best[2])


def synthesize_resampled(
    quats: ArrayLike,
    samples: int,
    *,
    times: ArrayLike | None = None,
    starts: int = 64,
    seed: int = 0,
) -> FourBarSynthesis | None:
    """Problem 3 (§5): interpolate the displacements by a C2 cubic quaternion B-spline, sample
    it (:func:`ratmotion.motions.spatial.interpolate_spherical`) at ``samples`` uniform parameters (the paper: 37 = 10 + 9 x 3) and synthesise from the
    samples, so that the order of the positions is kept.  Error, order and defects are reported
    for the given displacements."""
    q = _normalize_quats(quats)
    if int(samples) < 5:
        raise InvalidInputError(f"samples: {samples!r} must be >= 5")
    spl = interpolate_spherical(q, times)
    t0, t1 = spl.t_range
    s = spl.quaternions(np.linspace(t0, t1, int(samples)))
    dyads = fit_dyads(s, starts=starts, seed=seed)
    best = _best_pair(dyads, s)
    if best is None:
        return None
    return _make_result(best[1], q, s, best[2], spline=spl)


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
    """
    if not isinstance(motion, SphericalMotion):
        raise InvalidInputError(f"motion: expected a SphericalMotion, got {type(motion).__name__}")
    if fit not in MOTION_FITS:
        raise InvalidInputError(f"fit: {fit!r} not one of {', '.join(MOTION_FITS)}")
    if int(samples) < 5:
        raise InvalidInputError(f"samples: {samples!r} must be >= 5")
    _, ev = motion_samples(motion, samples)
    if fit == "samples":
        return synthesize_fourbar(ev, starts=starts, seed=seed)
    tn, wn = _gauss_nodes(motion, per_span)
    qn = motion.quaternions(tn)
    w = _weights(wn, len(qn))
    dyads = fit_dyads(qn, starts=starts, seed=seed, weights=w)
    best = _best_pair(dyads, qn, w)
    if best is None:
        return None
    res = _make_result(best[1], _normalize_quats(ev), qn, best[2])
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
