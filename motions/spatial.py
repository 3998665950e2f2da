"""Spherical and spatial rational B-spline motions (ASME 1998 eqs. 6-13; Wagner, Remark 3).

The frame convention is the package's (:mod:`ratmotion.motions`): a body point (x, y, z) is
``p = (1, x, y, z)``, ``M(t) @ p`` its world position at time t; a pose
``(x, y, z, qx, qy, qz, qw)`` rotates by the unit quaternion (scalar last, as scipy) and then
translates by ``(x, y, z)``.

A motion is the matrix B-spline ``M(t) = sum_i N_{i,k}(t) E_i`` with affine 4x4 control
positions ``E_i = [[w_i, 0], [d_i, A_i]]`` (weight in entry [0, 0]).  Motions built from
quaternion curves keep their *generator* (:class:`QuaternionCurve`): a B-spline quaternion
curve ``Q(t)`` of degree n (eq. 13) and, for spatial motions, a translation quaternion curve
``Q_d(t)`` of the same degree and knots, with

    M(t) = [[|Q|^2, 0], [vec(2 Q_d Q*), R_num(Q)]]       (eq. 5 + Wagner, Remark 3)

a rigid motion of degree 2n for every t.  Motions given only by matrices (e.g. read from a
JSON document without a generator) are checked for rigidity on every span exactly (at enough
points per span to determine the polynomial identity ``A A^T = w^2 I``).
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.interpolate import make_interp_spline
from scipy.spatial.transform import Rotation

from . import bspline as bs
from ratmotion.errors import InterpolationError, InvalidInputError, MotionJSONError, SchemeNotApplicableError
from .rational import MOTION_FORMAT, InterpolationResult, RationalMotion, checked_times
from .rational import float_array as _as_array
from .rational import readonly_array as _readonly
from .rational import require_finite as _finite
from .tolerances import require_dehomogenizable
from .quaternion import (
    align_signs,
    bezier_motion_matrices,
    motion_bilinear,
    motion_matrix,
    normalize_quaternions,
    quat_multiply,
    quaternion_to_matrix,
    split_small_steps,
)

__all__ = [
    "MOTION_FORMAT",
    "QuaternionNormalizedWarning",
    "StepSplitWarning",
    "pose_to_matrix",
    "matrix_to_pose",
    "QuaternionCurve",
    "SphericalMotion",
    "SpatialMotion",
    "motion3_from_json_dict",
    "prepare_orientations",
    "interpolate_spherical",
    "interpolate_spatial",
    "SPATIAL_SCHEMES",
]

_RIGID_TOL = 1e-8


class QuaternionNormalizedWarning(UserWarning):
    """Input quaternions within 1e-6 of unit length were normalized."""


class StepSplitWarning(UserWarning):
    """A half-turn step between consecutive orientations was split by an inserted pose."""


def _vee(s: NDArray) -> NDArray:
    """Axial vector of the skew part of 3x3 matrices ``(..., 3, 3)``."""
    return 0.5 * np.stack(
        [s[..., 2, 1] - s[..., 1, 2], s[..., 0, 2] - s[..., 2, 0], s[..., 1, 0] - s[..., 0, 1]],
        axis=-1,
    )


# ==== poses ===================================================================================


def pose_to_matrix(poses: ArrayLike) -> NDArray:
    """Weight-first 4x4 matrices (weight 1) of poses ``(..., 7)`` = (x, y, z, qx, qy, qz, qw).

    ``[[1, 0], [p, R(q / |q|)]]``: rotation by the quaternion (scalar last), then translation.

    Raises
    ------
    InvalidInputError
        For a wrong last axis, non-finite values or a zero quaternion.
    """
    p = _as_array(poses, "poses")
    if p.ndim < 1 or p.shape[-1] != 7:
        raise InvalidInputError(
            f"poses: last axis must hold (x, y, z, qx, qy, qz, qw), got shape {p.shape}"
        )
    _finite(p, "poses")
    q = p[..., 3:]
    n2 = np.sum(q * q, axis=-1)
    if np.any(n2 == 0.0):
        idx = np.argwhere(np.atleast_1d(n2 == 0.0))[0]
        raise InvalidInputError(f"poses{list(map(int, idx))}: zero quaternion")
    m = np.zeros(p.shape[:-1] + (4, 4))
    m[..., 0, 0] = 1.0
    m[..., 1:, 0] = p[..., :3]
    m[..., 1:, 1:] = quaternion_to_matrix(q, "poses")
    return m


def matrix_to_pose(m: ArrayLike) -> NDArray:
    """Poses ``(..., 7)`` of rigid weight-first matrices ``(..., 4, 4)`` (any weight).

    The quaternion comes from scipy's ``Rotation.from_matrix`` (``qw >= 0``).
    """
    m = _as_array(m, "m")
    if m.ndim < 2 or m.shape[-2:] != (4, 4):
        raise InvalidInputError(f"m: expected shape (..., 4, 4), got {m.shape}")
    n = m / m[..., :1, :1]
    r = n[..., 1:, 1:].reshape(-1, 3, 3)
    q = Rotation.from_matrix(r).as_quat(canonical=True).reshape(m.shape[:-2] + (4,))
    return np.concatenate([n[..., 1:, 0], q], axis=-1)


# ==== generator ===============================================================================


@dataclass(frozen=True, eq=False, repr=False)
class QuaternionCurve:
    """A B-spline quaternion curve ``Q(t) = sum_i N_{i,n}(t) Q_i`` (ASME 1998, eq. 13), with an
    optional translation quaternion curve ``Q_d(t) = sum_i N_{i,n}(t) D_i`` on the same knots.

    Parameters
    ----------
    degree : int
        Degree n of both curves.
    knots : (N + n + 1,) array
        Full knot vector (never normalized).
    quaternions : (N, 4) array
        Homogeneous control quaternions ``Q_i``, scalar last.  Never re-signed.
    translation : (N, 4) array or None
        Control quaternions ``D_i`` of ``Q_d`` (scalar last), or ``None`` for a spherical
        motion.  The motion translates by ``vec(2 Q_d(t) Q(t)*) / |Q(t)|^2``.
    """

    degree: int
    knots: NDArray
    quaternions: NDArray
    translation: NDArray | None = None

    def __post_init__(self) -> None:
        k = self.degree
        if not isinstance(k, (int, np.integer)) or isinstance(k, bool) or k < 1:
            raise InvalidInputError(f"degree: must be an integer >= 1, got {k!r}")
        q = _as_array(self.quaternions, "quaternions")
        if q.ndim != 2 or q.shape[1] != 4:
            raise InvalidInputError(f"quaternions: expected shape (n, 4), got {q.shape}")
        _finite(q, "quaternions")
        u = bs.validate_knots(self.knots, q.shape[0], int(k))
        object.__setattr__(self, "degree", int(k))
        object.__setattr__(self, "knots", _readonly(u))
        object.__setattr__(self, "quaternions", _readonly(q))
        if self.translation is not None:
            d = _as_array(self.translation, "translation")
            if d.shape != q.shape:
                raise InvalidInputError(
                    f"translation: expected shape {q.shape} (one per control quaternion), "
                    f"got {d.shape}"
                )
            _finite(d, "translation")
            object.__setattr__(self, "translation", _readonly(d))

    def __repr__(self) -> str:
        tr = None if self.translation is None else self.translation.tolist()
        return (
            f"QuaternionCurve(degree={self.degree}, knots={self.knots.tolist()!r}, "
            f"quaternions={self.quaternions.tolist()!r}, translation={tr!r})"
        )

    @property
    def t_range(self) -> tuple[float, float]:
        """Parameter domain."""
        return bs.domain(self.knots, self.degree)

    @property
    def _stacked(self) -> NDArray:
        """Control points of ``X = (Q, Q_d)``: (N, 8) (translation zero if absent)."""
        d = np.zeros_like(self.quaternions) if self.translation is None else self.translation
        return np.concatenate([self.quaternions, d], axis=1)

    def __call__(self, t: ArrayLike, nu: int = 0) -> NDArray:
        """``Q(t)`` (or its ``nu``-th derivative): ``shape(t) + (4,)``."""
        return bs.evaluate(self.knots, self.quaternions, self.degree, t, nu=nu)

    def translation_quaternion(self, t: ArrayLike, nu: int = 0) -> NDArray:
        """``Q_d(t)`` (zeros without a translation curve): ``shape(t) + (4,)``."""
        if self.translation is None:
            return np.zeros(np.shape(t) + (4,))
        return bs.evaluate(self.knots, self.translation, self.degree, t, nu=nu)

    def motion_matrices(self, t: ArrayLike) -> NDArray:
        """Weight-first ``M(t)`` by the direct product (eq. 5 + Remark 3): ``shape(t) + (4, 4)``."""
        qd = None if self.translation is None else self.translation_quaternion(t)
        return motion_matrix(self(t), qd)

    def motion_spline(self) -> tuple[NDArray, NDArray, int]:
        """The motion as a matrix B-spline of degree 2n: ``(knots, control (M, 4, 4), 2n)``.

        The product of the curve with itself under the bilinear form of
        :func:`~ratmotion.motions.quaternion.motion_bilinear` (eqs. 11-13 in B-spline form);
        at each inner break the motion keeps the curve's continuity.
        """
        x = self._stacked
        has_d = self.translation is not None

        def op(a: NDArray, b: NDArray) -> NDArray:
            return motion_bilinear(a[..., :4], b[..., :4], a[..., 4:] if has_d else None)

        uu, cc, q = bs.product(self.knots, x, self.degree, self.knots, x, self.degree, op=op)
        cc = np.array(cc)
        cc[:, 0, 1:] = 0.0
        if not has_d:
            cc[:, 1:, 0] = 0.0
        return uu, cc, q

    def bezier_quaternions(self) -> tuple[NDArray, NDArray, NDArray | None]:
        """De Boor to Bezier: ``(breaks (s+1,), Q (s, n+1, 4), Q_d (s, n+1, 4) or None)``."""
        br, seg = bs.bezier_segments(self.knots, self._stacked, self.degree)
        return br, seg[..., :4], (None if self.translation is None else seg[..., 4:])

    def bezier_control_matrices(self) -> tuple[NDArray, NDArray]:
        """Weight-first Bezier control matrices of every span (ASME 1998, eq. 11).

        Returns
        -------
        breaks : (s + 1,) float
        control : (s, 2n + 1, 4, 4) float
            ``M(t) = sum_k B^{2n}_k(s) control[j, k]`` on span j (eq. 12), ``s`` local.
        """
        br, q, d = self.bezier_quaternions()
        return br, bezier_motion_matrices(q, d)

    def insert_knot(self, x: float, r: int = 1) -> "QuaternionCurve":
        """Equal curve with the knot ``x`` inserted ``r`` times."""
        u, c = bs.insert_knot(self.knots, self._stacked, self.degree, x, r)
        return self._from_stacked(u, c)

    def subdivide(self, x: float) -> tuple["QuaternionCurve", "QuaternionCurve"]:
        """Split at an inner parameter ``x``: curves on ``[a, x]`` and ``[x, b]``."""
        (ul, cl), (ur, cr) = bs.subdivide(self.knots, self._stacked, self.degree, x)
        return self._from_stacked(ul, cl), self._from_stacked(ur, cr)

    def _from_stacked(self, u: NDArray, c: NDArray) -> "QuaternionCurve":
        tr = None if self.translation is None else c[:, 4:]
        return QuaternionCurve(self.degree, u, c[:, :4], tr)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dict ``{degree, knots, quaternions, translation}`` (exact floats)."""
        return {
            "degree": self.degree,
            "knots": self.knots.tolist(),
            "quaternions": self.quaternions.tolist(),
            "translation": None if self.translation is None else self.translation.tolist(),
        }

    @classmethod
    def from_dict(cls, d: Any) -> "QuaternionCurve":
        """Inverse of :meth:`to_dict`; raises :class:`MotionJSONError` on bad fields."""
        if not isinstance(d, dict):
            raise MotionJSONError("generator: must be an object")
        for key in ("degree", "knots", "quaternions"):
            if key not in d:
                raise MotionJSONError(f"generator.{key}: missing")
        deg = d["degree"]
        if not isinstance(deg, int) or isinstance(deg, bool):
            raise MotionJSONError(f"generator.degree: must be an integer, got {deg!r}")
        try:
            return cls(
                deg,
                _as_array(d["knots"], "generator.knots", MotionJSONError),
                _as_array(d["quaternions"], "generator.quaternions", MotionJSONError),
                None
                if d.get("translation") is None
                else _as_array(d["translation"], "generator.translation", MotionJSONError),
            )
        except MotionJSONError:
            raise
        except InvalidInputError as exc:
            raise MotionJSONError(*(f"generator.{p}" for p in exc.problems)) from None


# ==== motions =================================================================================


def _rigidity_samples(knots: NDArray, degree: int) -> NDArray:
    """Per span, 2*degree + 1 interior points: enough to decide a degree-2k polynomial
    identity on the span (the rigidity conditions are quadratic in M)."""
    br = bs.breakpoints(knots, degree)
    m = 2 * degree + 1
    s = 0.5 - 0.5 * np.cos(np.pi * (np.arange(m) + 0.5) / m)  # Chebyshev points in (0, 1)
    return (br[:-1, None] + s[None, :] * np.diff(br)[:, None]).ravel()


def _rigidity_defect(m: NDArray) -> tuple[NDArray, NDArray]:
    """Relative defects of ``A A^T = w^2 I`` and ``det A = w^3`` for weight-first ``m``."""
    w = m[..., 0, 0]
    a = m[..., 1:, 1:]
    scale = np.maximum(np.abs(w), np.abs(a).max(axis=(-2, -1)))
    scale = np.where(scale > 0, scale, 1.0)
    an = a / scale[..., None, None]
    wn = w / scale
    orth = np.abs(an @ np.swapaxes(an, -1, -2) - (wn**2)[..., None, None] * np.eye(3)).max(
        axis=(-2, -1)
    )
    det = np.abs(np.linalg.det(an) - wn**3)
    return orth, det


def _require_rigid_form(c: NDArray, translates: bool, name: str) -> None:
    """Refuse control matrices outside the accepted form: the first row is ``[w, 0, 0, 0]``
    EXACTLY (a non-zero entry makes the weight depend on the point, a projective map whose
    error grows with the body size times the world coordinates), and a motion that does not
    translate (``translates`` False: spherical) has no translation relative to its rotation
    block."""
    form = "[[w,0,0,0],[d,A]]" if translates else "[[w,0,0,0],[0,A]]"
    proj = np.argwhere(c[:, 0, 1:] != 0)
    if len(proj):
        i, j = (int(x) for x in proj[0])
        raise InvalidInputError(
            f"control[{i}]: entry [0, {j + 1}] is {c[i, 0, j + 1]!r}, not of the form {form} "
            f"({name}; the first row must be [w, 0, 0, 0] exactly)"
        )
    if not translates:
        rot = np.maximum(np.abs(c[:, 0, 0]), np.abs(c[:, 1:, 1:]).max(axis=(1, 2)))
        dev = np.abs(c[:, 1:, 0]).max(axis=1) / np.where(rot > 0, rot, 1.0)
        bad = np.flatnonzero(dev > 1e-12)
        if bad.size:
            raise InvalidInputError(f"control[{int(bad[0])}]: not of the form {form} "
                                    f"({name}; translation {dev[bad[0]]:.3g} relative to the "
                                    f"rotation block)")


def _require_rigid(u: NDArray, c: NDArray, degree: int, ts: NDArray, m: NDArray) -> None:
    """Refuse a motion whose ``M(t)`` (``m`` at the samples ``ts`` of
    :func:`_rigidity_samples`) is not rigid within ``_RIGID_TOL`` relative to its rotation
    block ``[w, A]`` (translations never enter).  Soundness does not rest on ``_RIGID_TOL``:
    the certified check bounds the body under the matrices as given."""
    orth, det = _rigidity_defect(m)
    badt = np.flatnonzero(~((orth <= _RIGID_TOL) & (det <= _RIGID_TOL)))
    if badt.size:
        i = int(badt[0])
        span = int(np.clip(np.searchsorted(u, ts[i], side="right") - 1, degree, c.shape[0] - 1))
        raise InvalidInputError(
            f"control[{span - degree}..{span}]: M(t) is not a rigid motion at "
            f"t = {ts[i]:.6g} (orthogonality defect {orth[i]:.3g}, determinant defect "
            f"{det[i]:.3g} relative to the rotation block, tolerance {_RIGID_TOL:g}; need "
            "A A^T = w^2 I, det A = w^3)"
        )


@dataclass(frozen=True, eq=False, repr=False)
class _Motion3(RationalMotion):
    """Shared implementation of spherical and spatial rational B-spline motions.

    ``M(t) = sum_i N_{i,k}(t) E_i`` with weight-first affine control positions ``E_i``
    (Wagner, Remark 3; ASME 1998, eq. 12 in B-spline form).  Evaluation accepts arrays of t:
    ``motion(t)`` has shape ``shape(t) + (4, 4)``.  Immutable; every operation returns a new
    motion.  ``generator`` (optional) is a :class:`QuaternionCurve` describing the same motion;
    knot insertion, subdivision and positive-weight refinement keep (or split) it.
    """

    generator: QuaternionCurve | None = None

    dim: ClassVar[int] = 3
    #: Whether the control positions carry a translation column ``d`` (spatial) or not
    #: (spherical: rotations about the origin).
    translates: ClassVar[bool] = True
    _weight_zero: ClassVar[str] = "the quaternion curve passes through 0"

    def __post_init__(self) -> None:
        self._setup(check=True)

    def _setup(self, check: bool) -> None:
        name = type(self).__name__
        c = self._checked_control()
        k, u = self._checked_knots(c.shape[0])
        object.__setattr__(self, "degree", k)
        object.__setattr__(self, "knots", _readonly(u))
        object.__setattr__(self, "control", _readonly(c))
        g = self.generator
        if g is not None and not isinstance(g, QuaternionCurve):
            raise InvalidInputError(
                f"generator: expected a QuaternionCurve, got {type(g).__name__}"
            )
        if not check:
            return
        bs.require_continuous(u, c, k)
        require_dehomogenizable(c)
        _require_rigid_form(c, self.translates, name)
        ts = _rigidity_samples(u, k)
        m = bs.evaluate(u, c, k, ts)
        _require_rigid(u, c, k, ts, m)
        if g is not None:
            self._require_generator(g, ts, m)

    def _require_generator(self, g: QuaternionCurve, ts: NDArray, m: NDArray) -> None:
        """Refuse a generator that does not describe the motion ``m`` sampled at ``ts``."""
        if not self.translates and g.translation is not None and np.any(g.translation):
            raise InvalidInputError("generator: a spherical motion has no translation curve")
        ga, gb = g.t_range
        a, b = self.t_range
        if not np.allclose([ga, gb], [a, b], rtol=1e-12, atol=1e-12):
            raise InvalidInputError(
                f"generator: domain [{ga}, {gb}] differs from the motion's [{a}, {b}]"
            )
        mg = g.motion_matrices(ts)
        sc = np.maximum(np.abs(m).max(axis=(-2, -1)), 1e-300)
        err = np.abs(mg - m).max(axis=(-2, -1)) / sc
        if err.max() > 1e-9:
            i = int(np.argmax(err))
            raise InvalidInputError(
                f"generator: does not describe this motion (relative difference "
                f"{err[i]:.3g} at t = {ts[i]:.6g})"
            )

    @classmethod
    def _trusted(
        cls, degree: int, knots: NDArray, control: NDArray, generator: QuaternionCurve | None
    ):
        """Unchecked fast path for internal use (inputs already valid)."""
        obj = object.__new__(cls)
        object.__setattr__(obj, "degree", degree)
        object.__setattr__(obj, "knots", knots)
        object.__setattr__(obj, "control", control)
        object.__setattr__(obj, "generator", generator)
        obj._setup(check=False)
        return obj

    def _like(self, knots: NDArray, control: NDArray, generator: QuaternionCurve | None = None):
        return type(self)._trusted(self.degree, _readonly(knots), _readonly(control), generator)

    # ---- derived motions: the generator is kept, split or dropped ----------------------
    def _same_motion(self, knots: NDArray, control: NDArray):
        return self._like(knots, control, self.generator)

    def _negated(self):
        # a generator's weight |Q|^2 is never negative: a motion of negative weight has none
        return self._like(self.knots, -self.control, None)

    def _split_at(self, x: float, left: tuple, right: tuple):
        gl = gr = None
        if self.generator is not None:
            gl, gr = self.generator.subdivide(x)
        return self._like(*left, gl), self._like(*right, gr)

    def _repr_extra(self) -> str:
        return f", generator={self.generator!r}"

    # ---- rotation ----------------------------------------------------------------------
    def quaternions(self, t: ArrayLike) -> NDArray:
        """Unit orientation quaternions (scalar last) of ``M(t)``: ``shape(t) + (4,)``.

        With a generator, ``Q(t) / |Q(t)|`` (continuous in t).  Matrix-only motions convert the
        rotation block with scipy and align signs along the flattened ``t`` (continuous for
        increasing 1-D ``t``).
        """
        t = self._t(t)
        if self.generator is not None:
            q = self.generator(t)
            return q / np.linalg.norm(q, axis=-1, keepdims=True)
        r = self.matrices(t)[..., 1:, 1:]
        flat = Rotation.from_matrix(r.reshape(-1, 3, 3)).as_quat()
        return align_signs(flat).reshape(t.shape + (4,))

    def poses(self, t: ArrayLike) -> NDArray:
        """Poses ``(x, y, z, qx, qy, qz, qw)`` of the normalized motion: ``shape(t) + (7,)``."""
        m = self.matrices(t)
        return np.concatenate([m[..., 1:, 0], self.quaternions(t)], axis=-1)

    def angular_velocity(self, t: ArrayLike) -> NDArray:
        """World-frame angular velocity omega with ``R' R^T = [omega]_x``: ``shape(t) + (3,)``."""
        r = self.matrices(t)[..., 1:, 1:]
        dr = self.derivative_matrices(t, 1)[..., 1:, 1:]
        return _vee(dr @ np.swapaxes(r, -1, -2))

    def angular_acceleration(self, t: ArrayLike) -> NDArray:
        """``omega'(t)``: the axial vector of ``R'' R^T`` (``R' R'^T`` is symmetric)."""
        r = self.matrices(t)[..., 1:, 1:]
        ddr = self.derivative_matrices(t, 2)[..., 1:, 1:]
        return _vee(ddr @ np.swapaxes(r, -1, -2))

    # ---- control structure -------------------------------------------------------------
    @classmethod
    def from_bezier_segments(
        cls, breaks: ArrayLike, control: ArrayLike, generator: QuaternionCurve | None = None
    ):
        """Motion from Bezier control positions ``(s, k+1, 4, 4)`` on the spans of ``breaks``."""
        return cls(*cls._bezier_spline(breaks, control), generator)

    # ---- JSON form ---------------------------------------------------------------------
    def to_json_dict(self) -> dict[str, Any]:
        """The motion JSON form: ``{"format", "space", "degree", "knots", "control",
        "generator"?}``, control matrices weight first; floats are exact (``json`` writes
        ``repr`` floats)."""
        d = super().to_json_dict()
        if self.generator is not None:
            d["generator"] = self.generator.to_dict()
        return d

    @classmethod
    def from_json_dict(cls, d: Any):
        """Inverse of :meth:`to_json_dict` (exact).  Without ``generator`` the motion is
        matrix-only.  Raises :class:`MotionJSONError` naming the bad field."""
        if not isinstance(d, dict):
            raise MotionJSONError("motion: the document must be an object")
        fmt = d.get("format", MOTION_FORMAT)
        if fmt != MOTION_FORMAT:
            raise MotionJSONError(f"format: expected {MOTION_FORMAT!r}, got {fmt!r}")
        space = d.get("space")
        named = _JSON_CLASSES.get(space) if isinstance(space, str) else None
        if cls is _Motion3:
            if named is None:
                raise MotionJSONError(
                    f"space: expected 'spherical' or 'spatial', got {space!r}"
                )
            cls = named  # type: ignore[assignment]
        elif named is None or not issubclass(cls, named):
            raise MotionJSONError(f"space: expected {cls.space!r}, got {space!r}")
        for key in ("knots", "control"):
            if key not in d:
                raise MotionJSONError(f"{key}: missing")
        knots = _as_array(d["knots"], "knots", MotionJSONError)
        control = _as_array(d["control"], "control", MotionJSONError)
        # like the planar reader: an absent degree follows from the knot and control counts
        deg = d.get("degree", knots.size - (len(control) if control.ndim else 0) - 1)
        if not isinstance(deg, (int, np.integer)) or isinstance(deg, bool):
            raise MotionJSONError(f"degree: must be an integer, got {deg!r}")
        deg = int(deg)
        gen = None
        if d.get("generator") is not None:
            gen = QuaternionCurve.from_dict(d["generator"])
        try:
            return cls(deg, knots, control, gen)
        except MotionJSONError:
            raise
        except InvalidInputError as exc:
            raise MotionJSONError(*exc.problems) from None


@dataclass(frozen=True, eq=False, repr=False)
class SphericalMotion(_Motion3):
    """A spherical rational B-spline motion: control positions ``[[w, 0], [0, A]]``.

    Normally built from a B-spline quaternion curve (ASME 1998, eq. 13) by
    :meth:`from_quaternion_curve`; its point trajectories are rational B-spline curves of
    degree 2n on spheres about the origin (eqs. 7-10).
    """

    space: ClassVar[str] = "spherical"
    translates: ClassVar[bool] = False

    @classmethod
    def from_quaternion_curve(
        cls, degree: int, knots: ArrayLike, quaternions: ArrayLike
    ) -> "SphericalMotion":
        """The motion ``H(Q(t))`` of a B-spline quaternion curve of degree n (eqs. 11-13);
        degree 2n, control positions from the product of the curve with itself."""
        g = QuaternionCurve(degree, np.asarray(knots, dtype=float), quaternions)
        uu, cc, q = g.motion_spline()
        # rigid by construction (collocation is exact up to rounding): no sampling check
        return cls._trusted(q, _readonly(uu), _readonly(cc), g)

    def bezier_control_matrices(self) -> tuple[NDArray, NDArray]:
        """Bezier control matrices of the generator's spans (eq. 11), weight first:
        ``(breaks (s+1,), (s, 2n+1, 4, 4))``.  Requires a generator."""
        if self.generator is None:
            raise InvalidInputError("motion: matrix-only motion has no quaternion generator")
        return self.generator.bezier_control_matrices()


@dataclass(frozen=True, eq=False, repr=False)
class SpatialMotion(_Motion3):
    """A spatial rational B-spline motion: control positions ``[[w, 0], [d, A]]``
    (Wagner, Remark 3) whose every ``M(t)`` is rigid.

    Normally built by :meth:`from_quaternion_curve` from a rotation quaternion B-spline ``Q``
    and a translation quaternion B-spline ``Q_d`` (same degree n and knots):
    ``M(t) = [[|Q|^2, 0], [vec(2 Q_d Q*), R_num(Q)]]`` of degree 2n.
    """

    space: ClassVar[str] = "spatial"

    @classmethod
    def from_quaternion_curve(
        cls,
        degree: int,
        knots: ArrayLike,
        quaternions: ArrayLike,
        translation: ArrayLike | None = None,
    ) -> "SpatialMotion":
        """The motion of a rotation curve ``Q`` and a translation curve ``Q_d`` (degree 2n).

        Parameters
        ----------
        degree : int
            Degree n of both quaternion B-splines.
        knots : array
            Their common full knot vector.
        quaternions : (N, 4) array
            Control quaternions of ``Q`` (scalar last).
        translation : (N, 4) array or None
            Control quaternions of ``Q_d``; ``None`` means no translation.
        """
        q = np.asarray(quaternions, dtype=float)
        tr = np.zeros(q.shape) if translation is None else translation
        g = QuaternionCurve(degree, np.asarray(knots, dtype=float), q, tr)
        uu, cc, deg = g.motion_spline()
        return cls._trusted(deg, _readonly(uu), _readonly(cc), g)

    @classmethod
    def from_spherical(cls, motion: SphericalMotion) -> "SpatialMotion":
        """The same motion viewed as a spatial motion (zero translation)."""
        g = motion.generator
        if g is not None:
            g = QuaternionCurve(g.degree, g.knots, g.quaternions, np.zeros(g.quaternions.shape))
        return cls._trusted(motion.degree, motion.knots, motion.control, g)

    def bezier_control_matrices(self) -> tuple[NDArray, NDArray]:
        """Bezier control matrices of the generator's spans (eq. 11 + translation column),
        weight first: ``(breaks (s+1,), (s, 2n+1, 4, 4))``.  Requires a generator."""
        if self.generator is None:
            raise InvalidInputError("motion: matrix-only motion has no quaternion generator")
        return self.generator.bezier_control_matrices()


#: The class of each JSON ``"space"`` of a motion of this module.
_JSON_CLASSES: dict[str, type[_Motion3]] = {"spherical": SphericalMotion, "spatial": SpatialMotion}


def motion3_from_json_dict(d: Any) -> SphericalMotion | SpatialMotion:
    """Read a spherical or spatial motion from its JSON form, dispatching on ``"space"``."""
    return _Motion3.from_json_dict(d)


# ==== interpolation ===========================================================================


def _times(times: ArrayLike | None, n: int) -> NDArray:
    return np.linspace(0.0, 1.0, n) if times is None else checked_times(times, n)


def prepare_orientations(
    quats: ArrayLike,
    times: ArrayLike | None = None,
    positions: ArrayLike | None = None,
    *,
    name: str = "quaternions",
) -> tuple[NDArray, NDArray, NDArray | None, NDArray]:
    """Validate, normalize, sign-align and split a sequence of orientations.

    Quaternions within 1e-6 of unit are normalized with a :class:`QuaternionNormalizedWarning`;
    signs are aligned so that ``q_i . q_{i+1} >= 0``; steps with ``q_i . q_{i+1} < 1e-6`` are
    split by an inserted orientation (with a :class:`StepSplitWarning`).

    Returns
    -------
    quats : (m, 4), times : (m,), positions : (m, 3) or None, inserted : (m,) bool
    """
    q = _as_array(quats, name)
    if q.ndim != 2 or q.shape[1] != 4:
        raise InvalidInputError(f"{name}: expected shape (n, 4), got {q.shape}")
    if q.shape[0] < 2:
        raise InterpolationError(f"{name}: need at least 2 orientations, got {q.shape[0]}")
    unit, changed = normalize_quaternions(q, name=name)
    if changed.any():
        idx = np.flatnonzero(changed)
        warnings.warn(
            f"{name}[{int(idx[0])}]: quaternion normalized ({int(idx.size)} of {len(q)} not unit)",
            QuaternionNormalizedWarning,
            stacklevel=3,
        )
    t = _times(times, len(q))
    aligned = align_signs(unit)
    qs, ts, ps, inserted = split_small_steps(aligned, t, positions)
    if inserted.any():
        warnings.warn(
            f"{name}: {int(inserted.sum())} half-turn step(s) split by an inserted orientation "
            f"(first at t = {ts[np.flatnonzero(inserted)[0]]:.6g})",
            StepSplitWarning,
            stacklevel=3,
        )
    return qs, ts, ps, inserted


def _c2_cubic(ts: NDArray, values: NDArray) -> tuple[NDArray, NDArray]:
    """C2 cubic interpolant ``(knots, coeffs)``, chosen as in the planar classical scheme:
    not-a-knot from 4 data points, natural end conditions below that (2 points: the chord)."""
    bc = None if len(ts) >= 4 else "natural"
    spl = make_interp_spline(ts, values, k=3, bc_type=bc)
    return np.asarray(spl.t, dtype=float), np.asarray(spl.c, dtype=float)


def _check_weight(g: QuaternionCurve) -> None:
    a, b = g.t_range
    ts = np.linspace(a, b, 64 * max(1, len(g.quaternions)) + 1)
    nq = np.linalg.norm(g(ts), axis=-1)
    if nq.min() < 1e-6:
        i = int(np.argmin(nq))
        raise InterpolationError(
            f"orientations: the interpolating quaternion curve nearly passes through 0 at "
            f"t = {ts[i]:.6g} (|Q| = {nq[i]:.3g}); add intermediate poses"
        )


def _interpolate(
    quats: ArrayLike, times: ArrayLike | None, positions: NDArray | None, name: str
) -> tuple[QuaternionCurve, NDArray, NDArray]:
    """Generator of the C2 interpolant; returns ``(curve, times (m,), inserted (m,) bool)``."""
    qs, ts, ps, inserted = prepare_orientations(quats, times, positions, name=name)
    u, c = _c2_cubic(ts, qs)
    cd = None
    if ps is not None:
        pure = np.concatenate([ps, np.zeros((len(ps), 1))], axis=1)
        ud, cd = _c2_cubic(ts, 0.5 * quat_multiply(pure, qs))
        if not np.array_equal(u, ud):  # pragma: no cover - same sites give the same knots
            raise InterpolationError("internal: rotation and translation knots differ")
    g = QuaternionCurve(3, u, c, cd)
    _check_weight(g)
    return g, ts, inserted


def interpolate_spherical(quats: ArrayLike, times: ArrayLike | None = None) -> SphericalMotion:
    """C2 spherical motion through unit orientations at given (default ``i / n``) times.

    Orientations are normalized if within 1e-6 of unit (warning), sign-aligned and half-turn
    steps split (see :func:`prepare_orientations`), then interpolated by the C2 cubic
    B-spline in R^4 (the linear homogeneous-quaternion setting, eq. 13; end conditions as in
    the planar classical scheme); the motion ``H(Q(t))`` has degree 6 and reproduces every
    orientation exactly (``Q(t_i) = q_i``).

    Parameters
    ----------
    quats : (n, 4) array
        Unit quaternions, scalar last, n >= 2.
    times : (n,) array or None
        Strictly increasing parameter values (default ``linspace(0, 1, n)``).

    Raises
    ------
    InvalidInputError
        Malformed, non-finite, zero or non-unit quaternions, bad times (index named).
    InterpolationError
        Fewer than 2 orientations, or the quaternion curve nearly passes through 0.
    """
    g, _, _ = _interpolate(quats, times, None, "quaternions")
    uu, cc, deg = g.motion_spline()
    return SphericalMotion._trusted(deg, _readonly(uu), _readonly(cc), g)


def _spatial_interpolant(
    poses: ArrayLike, times: ArrayLike | None
) -> tuple[SpatialMotion, NDArray, NDArray]:
    """``(motion, times (m,), inserted (m,) bool)`` of :func:`interpolate_spatial`."""
    p = _as_array(poses, "poses")
    if p.ndim != 2 or p.shape[1] != 7:
        raise InvalidInputError(
            f"poses: expected shape (n, 7) of (x, y, z, qx, qy, qz, qw), got {p.shape}"
        )
    _finite(p, "poses")
    g, ts, inserted = _interpolate(p[:, 3:], times, p[:, :3], "poses[:, 3:]")
    uu, cc, deg = g.motion_spline()
    return SpatialMotion._trusted(deg, _readonly(uu), _readonly(cc), g), ts, inserted


#: Scheme names accepted by :func:`interpolate_spatial` ("auto" is "classical").
SPATIAL_SCHEMES: tuple[str, ...] = ("auto", "classical")


def interpolate_spatial(
    poses: ArrayLike, times: ArrayLike | None = None, scheme: str = "auto"
) -> InterpolationResult:
    """C2 spatial motion through poses ``(x, y, z, qx, qy, qz, qw)`` at given/default times,
    reported with the result type of the planar
    :func:`~ratmotion.motions.interpolate.interpolate_poses`.

    The rotation curve ``Q`` is the C2 cubic through the sign-aligned quaternions ``q_i`` (as in
    :func:`interpolate_spherical`); the translation curve ``Q_d`` is the C2 cubic on the same
    knots through ``p_i q_i / 2`` (``p_i`` the position as a pure quaternion), so that
    ``vec(2 Q_d(t_i) Q(t_i)*) / |Q(t_i)|^2 = p_i``: the degree-6 motion reproduces every pose
    exactly and is C2 (``Q`` does not vanish).

    Parameters
    ----------
    poses : (n, 7) array
        Positions and unit quaternions (scalar last), n >= 2.
    times : (n,) array or None
        Strictly increasing parameter values (default ``linspace(0, 1, n)``).
    scheme : {"auto", "classical"}
        The C2 cubic in the linear homogeneous-quaternion setting is the one spatial scheme;
        Wagner's quartic scheme is planar.

    Returns
    -------
    InterpolationResult
        ``motion`` (a :class:`SpatialMotion`), ``scheme = "classical"``, ``requested`` the
        scheme asked for, ``inserted`` rows ``[t, x, y, z, qx, qy, qz, qw]`` of the poses
        inserted at split half-turn steps, ``fallback_reason = None`` and ``times`` of every
        interpolated pose.

    Raises
    ------
    SchemeNotApplicableError
        For ``scheme = "quartic"``.
    InvalidInputError, InterpolationError
        An unknown scheme; as :func:`interpolate_spherical`; positions must be finite.
    """
    if scheme == "quartic":
        raise SchemeNotApplicableError(
            "scheme: the quartic scheme interpolates planar poses only; spatial poses use "
            "'classical' (or 'auto')"
        )
    if scheme not in SPATIAL_SCHEMES:
        raise InvalidInputError(
            f"scheme: unknown scheme {scheme!r} (valid: {', '.join(SPATIAL_SCHEMES)})"
        )
    motion, ts, inserted = _spatial_interpolant(poses, times)
    rows = np.concatenate([ts[inserted, None], motion.poses(ts[inserted])], axis=1)
    return InterpolationResult(motion, "classical", scheme, rows.reshape(-1, 8), None, ts)
