"""Planar kinematic mappings and planar rational B-spline motions (Wagner 1995).

The frame convention is the package's (:mod:`ratmotion.motions`): a body point (x, y) is
``p = (1, x, y)``, ``M(t) @ p`` its world position at time t; a pose (x, y, phi) rotates by phi,
then translates by (x, y).

Equiform control positions are 3x3 matrices ``[[w, 0, 0], [a1, b, -c], [a2, c, b]]``
(similarities with weight ``w`` in entry [0, 0]); a planar rational B-spline motion is
``M(t) = sum_i N_{i,k}(t) E_i`` (eq. 9).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property
from typing import ClassVar

import numpy as np
from numpy.typing import ArrayLike, NDArray

from . import bspline as bs
from ratmotion.errors import AbsoluteLineError, InvalidInputError
from .rational import NurbsCurve, RationalMotion, require_finite
from .tolerances import EQUIFORM_TOL, require_dehomogenizable

__all__ = [
    "pose_to_image",
    "image_to_matrix",
    "image_to_pose",
    "pose_to_matrix",
    "matrix_to_pose",
    "quasi_elliptic_distance",
    "equiform_to_bv",
    "bv_to_equiform",
    "image_bilinear",
    "NurbsCurve",
    "PlanarMotion",
    "weight_positions",
    "weight_points",
    "rotation_centre",
    "translation_vector",
    "pose_rotation_centre",
]


def _as_poses(poses: ArrayLike, name: str = "poses") -> NDArray:
    try:
        p = np.asarray(poses, dtype=float)
    except (TypeError, ValueError) as exc:
        raise InvalidInputError(f"{name}: not an array of numbers ({exc})") from None
    if p.ndim < 1 or p.shape[-1] != 3:
        raise InvalidInputError(f"{name}: last axis must hold (x, y, phi), got shape {p.shape}")
    return require_finite(p, name)


def _require_equiform(c: NDArray) -> None:
    """Refuse control matrices (n, 3, 3) outside the accepted class (see
    :mod:`ratmotion.motions.tolerances`): the linear block a rotation-scaling and the first row
    ``(w, 0, 0)``, both relative to the block's own size, and finite dehomogenized entries
    below the coordinate limit.  What the tolerance lets through is bounded as given by the
    certified checks, so it never decides soundness."""
    L = c[:, 1:, 1:]
    size_l = np.abs(L).max(axis=(1, 2))
    dev_l = np.maximum(np.abs(L[:, 0, 0] - L[:, 1, 1]), np.abs(L[:, 0, 1] + L[:, 1, 0]))
    w = c[:, 0, 0]
    size_0 = np.maximum(np.abs(w), size_l)
    bad_l = dev_l > EQUIFORM_TOL * size_l
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        # a first-row tail g moves the image of a body point p by about |a / w| (g p) / w
        # against L p / w: judged with the translation's size in length units (a / w)
        reach = 1.0 + np.hypot(c[:, 1, 0], c[:, 2, 0]) / np.abs(w)
        row0 = np.hypot(c[:, 0, 1], c[:, 0, 2]) * np.where(w != 0, reach, np.inf)
    row0 = np.where(np.hypot(c[:, 0, 1], c[:, 0, 2]) == 0, 0.0, row0)
    bad_0 = ~(row0 <= EQUIFORM_TOL * size_0)
    for i in np.flatnonzero(bad_l | bad_0)[:1]:
        i = int(i)
        if bad_l[i]:
            raise InvalidInputError(
                f"control[{i}]: not an equiform position [[w,0,0],[a1,b,-c],[a2,c,b]]: the linear "
                f"block deviates from a rotation-scaling by {dev_l[i] / size_l[i]:.3g} of its size "
                f"(accepted: {EQUIFORM_TOL:g})"
            )
        raise InvalidInputError(
            f"control[{i}]: not an equiform position [[w,0,0],[a1,b,-c],[a2,c,b]]: the first row "
            f"is not (w, 0, 0) (|row[1:]| (1 + |translation|) is {row0[i] / size_0[i]:.3g} of "
            f"max(|w|, |linear block|), accepted: {EQUIFORM_TOL:g})"
        )
    require_dehomogenizable(c)


def pose_to_image(poses: ArrayLike) -> NDArray:
    """Blaschke-Gruenwald kinematic image of poses (x, y, phi) (Wagner eq. 7).

    ``d = (2 sin(phi/2), x sin(phi/2) - y cos(phi/2), x cos(phi/2) + y sin(phi/2), 2 cos(phi/2))``
    for poses of shape ``(..., 3)``; returns ``(..., 4)``.  The angle is taken as given: phi and
    phi + 2 pi give opposite images (the same displacement).
    """
    p = _as_poses(poses)
    x, y, phi = p[..., 0], p[..., 1], p[..., 2]
    s, c = np.sin(phi / 2), np.cos(phi / 2)
    return np.stack([2 * s, x * s - y * c, x * c + y * s, 2 * c], axis=-1)


def image_bilinear(a: ArrayLike, b: ArrayLike) -> NDArray:
    """Symmetric bilinear form B(a, b) of the quadratic map of eq. 8, so that B(d, d) = D(d).

    Shapes ``(..., 4)`` broadcast; returns ``(..., 3, 3)``.
    """
    a = np.asarray(a, dtype=float)
    b = np.asarray(b, dtype=float)
    a0, a1, a2, a3 = np.moveaxis(a, -1, 0)
    b0, b1, b2, b3 = np.moveaxis(b, -1, 0)
    z = np.zeros(np.broadcast_shapes(a0.shape, b0.shape))
    w = a0 * b0 + a3 * b3
    t1 = (a0 * b1 + b0 * a1) + (a2 * b3 + b2 * a3)
    t2 = (a0 * b2 + b0 * a2) - (a1 * b3 + b1 * a3)
    cc = a3 * b3 - a0 * b0
    ss = a0 * b3 + b0 * a3
    rows = [
        np.stack([w + z, z, z], axis=-1),
        np.stack([t1 + z, cc + z, -ss + z], axis=-1),
        np.stack([t2 + z, ss + z, cc + z], axis=-1),
    ]
    return np.stack(rows, axis=-2)


def image_to_matrix(d: ArrayLike) -> NDArray:
    """Displacement matrix of kinematic image points, quadratic in d (Wagner eq. 8).

    ``D(d) = [[d0^2 + d3^2, 0, 0], [2 (d0 d1 + d2 d3), d3^2 - d0^2, -2 d0 d3],
    [2 (d0 d2 - d1 d3), 2 d0 d3, d3^2 - d0^2]]`` for ``d`` of shape ``(..., 4)``; returns
    ``(..., 3, 3)``.  ``D(d) / 4`` is eq. 2 with u0 = 1 for images of eq. 7.

    Raises
    ------
    AbsoluteLineError
        For a point on the absolute line d0 = d3 = 0 (no displacement).
    """
    d = np.asarray(d, dtype=float)
    if d.ndim < 1 or d.shape[-1] != 4:
        raise InvalidInputError(f"d: last axis must have length 4, got shape {d.shape}")
    require_finite(d, "d")
    on_line = (d[..., 0] ** 2 + d[..., 3] ** 2) <= 1e-300
    if np.any(on_line):
        idx = np.argwhere(np.atleast_1d(on_line))[0]
        raise AbsoluteLineError(
            f"d{list(map(int, idx))}: image point lies on the absolute line (d0 = d3 = 0)"
        )
    return image_bilinear(d, d)


def pose_to_matrix(poses: ArrayLike) -> NDArray:
    """Homogeneous 3x3 matrices (weight 1) of poses ``(..., 3)``; returns ``(..., 3, 3)``."""
    p = _as_poses(poses)
    x, y, phi = p[..., 0], p[..., 1], p[..., 2]
    c, s = np.cos(phi), np.sin(phi)
    o, z = np.ones_like(x), np.zeros_like(x)
    return np.stack(
        [np.stack([o, z, z], -1), np.stack([x, c, -s], -1), np.stack([y, s, c], -1)], axis=-2
    )


def matrix_to_pose(m: ArrayLike) -> NDArray:
    """Poses (x, y, phi), phi in (-pi, pi], of equiform matrices ``(..., 3, 3)`` (weight first).

    The scale of the rotation block is ignored (it is the square of the weight's root for
    images of eq. 8)."""
    m = np.asarray(m, dtype=float)
    w = m[..., 0, 0]
    sg = np.where(w < 0, -1.0, 1.0)  # -M is the same displacement as M
    return np.stack(
        [m[..., 1, 0] / w, m[..., 2, 0] / w, np.arctan2(sg * m[..., 2, 1], sg * m[..., 1, 1])],
        axis=-1,
    )


def image_to_pose(d: ArrayLike) -> NDArray:
    """Pose (x, y, phi) of image points (inverse of eq. 7); phi = 2 atan2(d0, d3) in (-2pi, 2pi]."""
    d = np.asarray(d, dtype=float)
    m = image_to_matrix(d)
    pose = matrix_to_pose(m)
    pose[..., 2] = 2.0 * np.arctan2(d[..., 0], d[..., 3])
    return pose


def quasi_elliptic_distance(d1: ArrayLike, d2: ArrayLike) -> NDArray:
    """Quasi-elliptic distance of two image points: |phi1 - phi2| / 2 reduced to [0, pi/2]."""
    a = np.asarray(d1, dtype=float)
    b = np.asarray(d2, dtype=float)
    dot = np.abs(a[..., 0] * b[..., 0] + a[..., 3] * b[..., 3])
    n = np.hypot(a[..., 0], a[..., 3]) * np.hypot(b[..., 0], b[..., 3])
    return np.arccos(np.clip(dot / n, 0.0, 1.0))


def equiform_to_bv(m: ArrayLike) -> NDArray:
    """Bottema-Veldkamp image ``e = (a1/w, a2/w, c/w, b/w)`` of equiform matrices (eq. 14).

    ``m`` of shape ``(..., 3, 3)`` = ``[[w, 0, 0], [a1, b, -c], [a2, c, b]]``; returns ``(..., 4)``.
    """
    m = np.asarray(m, dtype=float)
    w = m[..., 0, 0]
    return np.stack([m[..., 1, 0], m[..., 2, 0], m[..., 2, 1], m[..., 1, 1]], axis=-1) / w[..., None]


def bv_to_equiform(e: ArrayLike, w: ArrayLike = 1.0) -> NDArray:
    """Equiform matrix of weight ``w`` with Bottema-Veldkamp image ``e`` (inverse of eq. 14)."""
    e = np.asarray(e, dtype=float)
    w = np.broadcast_to(np.asarray(w, dtype=float), e.shape[:-1])
    z = np.zeros_like(w)
    e1, e2, e3, e4 = np.moveaxis(e, -1, 0)
    return np.stack(
        [
            np.stack([w, z, z], -1),
            np.stack([w * e1, w * e4, -w * e3], -1),
            np.stack([w * e2, w * e3, w * e4], -1),
        ],
        axis=-2,
    )


@dataclass(frozen=True, eq=False, repr=False)
class PlanarMotion(RationalMotion):
    """A planar rational B-spline motion ``M(t) = sum_i N_{i,k}(t) E_i`` (Wagner eq. 9).

    ``PlanarMotion(degree, knots, control)`` as :class:`~ratmotion.motions.rational.
    RationalMotion` (which holds evaluation, derivatives, knot insertion, subdivision, Bezier
    form, positive weights and trajectories), with ``control`` (n, 3, 3) the equiform control
    positions ``[[w, 0, 0], [a1, b, -c], [a2, c, b]]``, weight first; ``motion(t)`` has shape
    ``shape(t) + (3, 3)``.  Immutable; every operation returns a new motion.
    """

    dim: ClassVar[int] = 2
    space: ClassVar[str] = "planar"

    def __post_init__(self) -> None:
        c = self._checked_control()
        _require_equiform(c)
        k, u = self._checked_knots(c.shape[0])
        bs.require_continuous(u, c, k)
        self._store(k, u, c)

    # ---- constructors ------------------------------------------------------------------
    @classmethod
    def from_control_positions(cls, degree: int, knots: ArrayLike, control: ArrayLike) -> "PlanarMotion":
        """The motion with the given equiform control positions (eq. 9)."""
        return cls(degree, np.asarray(knots, dtype=float), np.asarray(control, dtype=float))

    @classmethod
    def from_image_curve(cls, degree: int, knots: ArrayLike, images: ArrayLike) -> "PlanarMotion":
        """The motion ``D(m(t))`` of a B-spline image curve m of degree n in P3 (eq. 8).

        The result has degree 2n; its control positions come from the product of the image
        spline with itself under the bilinear form of eq. 8.
        """
        d = np.asarray(images, dtype=float)
        if d.ndim != 2 or d.shape[1] != 4:
            raise InvalidInputError(f"images: expected shape (n, 4), got {d.shape}")
        require_finite(d, "images")
        u = bs.validate_knots(knots, d.shape[0], degree)
        uu, cc, q = bs.product(u, d, degree, u, d, degree, op=image_bilinear)
        return cls(q, uu, cc)

    # ---- rotation ----------------------------------------------------------------------
    def _raw_angle(self, t: NDArray) -> NDArray:
        m = self(t)
        sg = np.where(m[..., 0, 0] < 0, -1.0, 1.0)
        return np.arctan2(sg * m[..., 2, 1], sg * m[..., 1, 1])

    @cached_property
    def _angle_pieces(self) -> tuple[NDArray, NDArray]:
        """Pieces of the parameter range on which the rotation angle varies by less than pi.

        The rotation block's (b, c) = (M11, M21) is a polynomial curve on each Bezier span; once
        all its control points lie in an open half-plane through the origin (normal d), so
        does the curve (convex hull property), and the angle stays within pi/2 of angle(d).
        Spans are halved (de Casteljau, level by level) until that holds.  Returns
        ``(starts (P+1,), ref (P,))``: piece boundaries and the continuous angle of each
        piece's d, so that ``angle(t) = raw(t) + 2 pi round((ref - raw) / 2 pi)`` exactly.
        """
        br, seg = self.bezier_segments()
        sg = -1.0 if self.weight(self.t_range[0]) < 0 else 1.0
        bc = sg * np.stack([seg[:, :, 1, 1], seg[:, :, 2, 1]], axis=-1)  # (s, k+1, 2)
        t0, t1 = br[:-1], br[1:]
        done_t0, done_t1, done_d = [], [], []
        for _ in range(60):
            nrm = np.linalg.norm(bc, axis=-1, keepdims=True)
            unit = bc / np.where(nrm > 0, nrm, 1.0)
            d = unit.sum(axis=1)
            dn = np.linalg.norm(d, axis=-1, keepdims=True)
            d = d / np.where(dn > 0, dn, 1.0)
            proj = np.einsum("skj,sj->sk", bc, d)
            ok = np.all(proj > 1e-12 * nrm[..., 0].max(axis=1, keepdims=True), axis=1) & (dn[:, 0] > 0)
            done_t0.append(t0[ok]); done_t1.append(t1[ok]); done_d.append(d[ok])
            if ok.all():
                break
            bad = ~ok
            L, R = bs.de_casteljau_split(bc[bad], 0.5, axis=1)
            mid = 0.5 * (t0[bad] + t1[bad])
            t0 = np.concatenate([t0[bad], mid])
            t1 = np.concatenate([mid, t1[bad]])
            bc = np.concatenate([L, R])
        else:
            raise AbsoluteLineError(
                "motion: the rotation is undefined (the motion passes through the absolute line)"
            )
        T0, T1 = np.concatenate(done_t0), np.concatenate(done_t1)
        D = np.concatenate(done_d)
        order = np.argsort(T0)
        T0, T1, D = T0[order], T1[order], D[order]
        raw0 = self._raw_angle(T0)
        raw1 = self._raw_angle(T1)
        ang_d = np.arctan2(D[:, 1], D[:, 0])
        wrap = lambda x: np.angle(np.exp(1j * x))  # noqa: E731
        turn = wrap(raw1 - raw0)  # exact: the piece turns by less than pi
        start = np.concatenate([[raw0[0]], raw0[0] + np.cumsum(turn)[:-1]])
        ref = start + wrap(ang_d - raw0)
        return np.concatenate([T0, T1[-1:]]), ref

    def angles(self, t: ArrayLike) -> NDArray:
        """Continuous rotation angle phi(t) (no wrap jumps), shape ``shape(t)``.

        The branch is fixed by phi(t_start) in (-pi, pi]; use differences for turning angles.
        Exact (no sampling): see ``_angle_pieces``.
        """
        t = self._t(t)
        starts, ref = self._angle_pieces
        raw = self._raw_angle(t)
        j = np.clip(np.searchsorted(starts, t, side="right") - 1, 0, len(ref) - 1)
        r = ref[j]
        return raw + 2 * np.pi * np.round((r - raw) / (2 * np.pi))

    def poses(self, t: ArrayLike) -> NDArray:
        """Poses (x, y, phi) of the normalized motion, phi continuous: ``shape(t) + (3,)``."""
        m = self.matrices(t)
        return np.stack([m[..., 1, 0], m[..., 2, 0], self.angles(t)], axis=-1)

    def angular_velocity(self, t: ArrayLike) -> NDArray:
        """phi'(t) = (b c' - c b') / (b^2 + c^2) from the homogeneous rotation block."""
        t = self._t(t)
        m, dm = self(t), self(t, nu=1)
        b, c = m[..., 1, 1], m[..., 2, 1]
        return (b * dm[..., 2, 1] - c * dm[..., 1, 1]) / (b * b + c * c)

    def angular_acceleration(self, t: ArrayLike) -> NDArray:
        """phi''(t), differentiating phi' = (b c' - c b') / (b^2 + c^2)."""
        t = self._t(t)
        m, d1, d2 = self(t), self(t, nu=1), self(t, nu=2)
        b, c = m[..., 1, 1], m[..., 2, 1]
        b1, c1, b2, c2 = d1[..., 1, 1], d1[..., 2, 1], d2[..., 1, 1], d2[..., 2, 1]
        r = b * b + c * c
        num = b * c1 - c * b1
        return (b * c2 - c * b2) / r - num * 2 * (b * b1 + c * c1) / (r * r)


# ---- weight positions (Figure 2) and the rotation centre of a displacement (eqs. 4-5) ----------


def weight_positions(control: ArrayLike) -> NDArray:
    """Weight positions ``F_i = E_i + E_{i+1}``, i = 0..n-2, of control positions (n, 3, 3)
    (Wagner, Figure 2): returns (n - 1, 3, 3).

    The weight position ``F_i p`` of a body point p divides the edge ``E_i p, E_{i+1} p`` of the
    control polygon of its trajectory in the ratio of the neighbouring weights
    ``w_{i+1} : w_i`` (Farin's weight points); the weight positions of a figure are similar to it.
    """
    c = np.asarray(control, dtype=float)
    if c.ndim != 3 or c.shape[1:] != (3, 3) or len(c) < 2:
        raise InvalidInputError(f"control: expected shape (n >= 2, 3, 3), got {c.shape}")
    require_finite(c, "control")
    return c[:-1] + c[1:]


def weight_points(motion: PlanarMotion, points: ArrayLike) -> NDArray:
    """Dehomogenized weight positions ``F_i p`` of body points ``points`` (m, 2): (n - 1, m, 2)."""
    p = np.asarray(points, dtype=float)
    if p.ndim != 2 or p.shape[1] != 2:
        raise InvalidInputError(f"points: expected shape (m, 2), got {p.shape}")
    require_finite(p, "points")
    f = weight_positions(motion.control)
    h = np.einsum("nij,mj->nmi", f, np.concatenate([np.ones((len(p), 1)), p], axis=1))
    return h[..., 1:] / h[..., :1]


def rotation_centre(d: ArrayLike) -> NDArray:
    """Rotation centre of displacements with kinematic images ``d`` (..., 4) (Wagner eq. 4), as
    homogeneous points weight first: ``(d0, d1, d2)``, i.e. ``(d1 / d0, d2 / d0)`` for
    ``sin(phi / 2) != 0``.  For ``d0 = 0`` (a translation, eq. 5) it is the point at infinity
    ``(0, d1, d2)``, perpendicular to the translation vector (:func:`translation_vector`).
    Returns (..., 3)."""
    d = np.asarray(d, dtype=float)
    if d.ndim < 1 or d.shape[-1] != 4:
        raise InvalidInputError(f"d: last axis must have length 4, got shape {d.shape}")
    require_finite(d, "d")
    return d[..., :3].copy()


def translation_vector(d: ArrayLike) -> NDArray:
    """Displacement vector ``(2 d2 / d3, -2 d1 / d3)`` of translations (images with
    ``d0 = 0``, Wagner eq. 5): (..., 2).  Raises :class:`InvalidInputError` for an image with
    ``d0 != 0`` (a rotation: see :func:`rotation_centre`)."""
    d = np.asarray(d, dtype=float)
    if d.ndim < 1 or d.shape[-1] != 4:
        raise InvalidInputError(f"d: last axis must have length 4, got shape {d.shape}")
    require_finite(d, "d")
    rot = np.abs(d[..., 0]) > 1e-15 * np.abs(d[..., 3])
    if np.any(rot):
        idx = np.argwhere(np.atleast_1d(rot))[0]
        raise InvalidInputError(f"d{list(map(int, idx))}: not a translation (d0 != 0); use rotation_centre")
    return np.stack([2.0 * d[..., 2] / d[..., 3], -2.0 * d[..., 1] / d[..., 3]], axis=-1)


def pose_rotation_centre(poses: ArrayLike) -> NDArray:
    """Cartesian rotation centres (..., 2) of poses (x, y, phi) (eqs. 4 and 7): the fixed point
    of the displacement; NaN where phi is a multiple of 2 pi (a translation)."""
    c = rotation_centre(pose_to_image(poses))
    with np.errstate(divide="ignore", invalid="ignore"):
        out = c[..., 1:] / c[..., :1]
    return np.where(np.abs(c[..., :1]) > 1e-12, out, np.nan)
