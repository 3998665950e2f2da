"""What planar, spherical and spatial rational B-spline motions share.

Frame convention (the one used everywhere in ratmotion, stated in full in
:mod:`ratmotion.motions` and CONTRIBUTING.md): a motion maps body coordinates to world
coordinates; points are homogeneous with the weight FIRST and ``M(t) @ p`` is the world position
of the body point ``p`` at time t, after division by its first entry.

A rational B-spline motion is the matrix B-spline ``M(t) = sum_i N_{i,k}(t) E_i`` (Wagner 1995,
eq. 9; its spatial form, Wagner Remark 3 and ASME 1998 eq. 12) with weight-first control
positions ``E_i`` of size ``(dim + 1) x (dim + 1)``, the weight ``w_i`` in entry ``[0, 0]``.
:class:`RationalMotion` holds the control structure (validation plumbing, evaluation,
derivatives, knot insertion, subdivision, Bezier form, positive weights, point trajectories);
:class:`~ratmotion.motions.planar.PlanarMotion` and the spherical and spatial motions of
:mod:`ratmotion.motions.spatial` add what differs (the accepted class of control positions,
angles or quaternions).  The module also holds the value types both sides return:
:class:`NurbsCurve` (point trajectories) and :class:`InterpolationResult` (interpolation).
"""

from __future__ import annotations

from dataclasses import dataclass
from math import comb
from typing import Any, ClassVar, TypeVar

import numpy as np
from numpy.typing import ArrayLike, NDArray

from . import bspline as bs
from ratmotion.errors import AbsoluteLineError, InvalidInputError

__all__ = [
    "MOTION_FORMAT",
    "readonly_array",
    "sorted_unique",
    "require_finite",
    "float_array",
    "checked_times",
    "NurbsCurve",
    "RationalMotion",
    "InterpolationResult",
]

#: The ``format`` tag of the motion JSON form (:mod:`ratmotion.motions.motion_json`).
MOTION_FORMAT = "ratmotion-motion/1"

_M = TypeVar("_M", bound="RationalMotion")


def readonly_array(a: ArrayLike) -> NDArray:
    """A read-only float copy of ``a``."""
    out = np.array(a, dtype=float)
    out.setflags(write=False)
    return out


def sorted_unique(a: ArrayLike) -> NDArray:
    """The distinct values of ``a`` (flattened), sorted, as ``np.unique(a)`` gives them for
    arrays without NaN (each NaN is kept here).  ``np.unique`` itself imports ``numpy.ma`` on
    its first plain call (numpy 2.4), about 30 ms of the first check in every new process."""
    s = np.sort(np.ravel(a))
    if s.size < 2:
        return s
    keep = np.empty(s.size, dtype=bool)
    keep[0] = True
    np.not_equal(s[1:], s[:-1], out=keep[1:])
    return s[keep]


def require_finite(a: NDArray, name: str) -> NDArray:
    """``a`` itself if every entry is finite; otherwise :class:`InvalidInputError` naming the
    first bad index of ``name`` and its value."""
    if not np.all(np.isfinite(a)):
        idx = np.argwhere(~np.isfinite(a))[0]
        raise InvalidInputError(f"{name}{list(map(int, idx))}: value is not finite ({a[tuple(idx)]})")
    return a


def float_array(x: Any, name: str, err: type[InvalidInputError] = InvalidInputError) -> NDArray:
    """``x`` as a float array; ``err`` (naming ``name``) if it is not an array of numbers."""
    try:
        return np.asarray(x, dtype=float)
    except (TypeError, ValueError) as exc:
        raise err(f"{name}: not an array of numbers ({exc})") from None


def checked_times(times: ArrayLike, n: int) -> NDArray:
    """Parameter values of ``n`` poses: a float array of shape (n,), finite, strictly
    increasing (a new array).

    Raises
    ------
    InvalidInputError
        Naming ``times`` or its first bad index: not numbers, the wrong length, a non-finite
        value or a step that does not increase.
    """
    try:
        t = np.array(times, dtype=float)
    except (TypeError, ValueError) as exc:
        raise InvalidInputError(f"times: not an array of numbers ({exc})") from None
    if t.shape != (n,):
        raise InvalidInputError(f"times: expected shape ({n},) (one per pose), got {t.shape}")
    bad = np.flatnonzero(~np.isfinite(t))
    if bad.size:
        i = int(bad[0])
        raise InvalidInputError(f"times[{i}]: not finite ({t[i]})")
    dec = np.flatnonzero(np.diff(t) <= 0)
    if dec.size:
        i = int(dec[0])
        raise InvalidInputError(
            f"times[{i + 1}]: times must be strictly increasing ({t[i]} then {t[i + 1]})"
        )
    return t


@dataclass(frozen=True, eq=False)
class NurbsCurve:
    """A NURBS curve ``c(t) = sum N_i(t) w_i P_i / sum N_i(t) w_i`` in the plane or in space.

    ``points`` (n, dim) are the Euclidean control points, ``weights`` (n,) their weights.
    """

    degree: int
    knots: NDArray
    points: NDArray
    weights: NDArray

    def __post_init__(self) -> None:
        for name in ("knots", "points", "weights"):
            object.__setattr__(self, name, readonly_array(getattr(self, name)))

    def __call__(self, t: ArrayLike) -> NDArray:
        """Points of the curve at ``t``: shape ``shape(t) + (dim,)``."""
        t = np.asarray(t, dtype=float)
        a, b = bs.domain(self.knots, self.degree)
        if t.size and (np.min(t) < a or np.max(t) > b):
            raise InvalidInputError(f"t: parameter values must lie in [{a}, {b}]")
        hom = np.concatenate([self.weights[:, None], self.points * self.weights[:, None]], axis=1)
        v = bs.evaluate(self.knots, hom, self.degree, t)
        return v[..., 1:] / v[..., :1]


@dataclass(frozen=True, eq=False, repr=False)
class RationalMotion:
    """A rational B-spline motion ``M(t) = sum_i N_{i,k}(t) E_i`` (Wagner eq. 9, Remark 3).

    Parameters
    ----------
    degree : int
        Polynomial degree k of the B-spline basis.
    knots : (n + k + 1,) array
        Full, non-decreasing knot vector (kept exactly as given; never normalized).
    control : (n, dim + 1, dim + 1) array
        Weight-first control positions ``E_i`` (weight ``w_i = E_i[0, 0]``).

    Evaluation accepts arrays of t: ``motion(t)`` has shape ``shape(t) + (dim + 1, dim + 1)``.
    Immutable (frozen, read-only arrays); every operation returns a new motion.  Subclasses set
    ``dim`` and validate their class of control positions in ``__post_init__`` with
    :meth:`_checked_control` and :meth:`_checked_knots`.
    """

    degree: int
    knots: NDArray
    control: NDArray

    #: Dimension of the moved space (2 planar, 3 spherical and spatial).
    dim: ClassVar[int] = 0
    #: What a zero of the weight function means, for the errors of :meth:`with_positive_weights`.
    _weight_zero: ClassVar[str] = "the motion passes through the absolute line"

    # ---- validation plumbing -----------------------------------------------------------
    def _checked_control(self) -> NDArray:
        """``control`` as a finite float array of shape (n, dim + 1, dim + 1)."""
        c = float_array(self.control, "control")
        s = self.dim + 1
        if c.ndim != 3 or c.shape[1:] != (s, s):
            raise InvalidInputError(f"control: expected shape (n, {s}, {s}), got {c.shape}")
        return require_finite(c, "control")

    def _checked_knots(self, n_control: int) -> tuple[int, NDArray]:
        """``(degree, knots)`` checked against ``n_control`` control positions."""
        k = self.degree
        if not isinstance(k, (int, np.integer)) or isinstance(k, bool) or k < 1:
            raise InvalidInputError(f"degree: must be an integer >= 1, got {k!r}")
        return int(k), bs.validate_knots(self.knots, n_control, int(k))

    def _store(self, degree: int, knots: NDArray, control: NDArray) -> None:
        """Set the validated fields (read-only copies)."""
        object.__setattr__(self, "degree", int(degree))
        object.__setattr__(self, "knots", readonly_array(knots))
        object.__setattr__(self, "control", readonly_array(control))

    # ---- derived motions (subclasses that carry more than the matrices override these) --
    def _same_motion(self: _M, knots: NDArray, control: NDArray) -> _M:
        """This motion in another representation ``(knots, control)`` of the same degree."""
        return type(self)(self.degree, knots, control)

    def _negated(self: _M) -> _M:
        """The motion ``-M`` (the same displacements)."""
        return type(self)(self.degree, self.knots, -self.control)

    def _split_at(self: _M, x: float, left: tuple, right: tuple) -> tuple[_M, _M]:
        """The pieces on ``[a, x]`` and ``[x, b]`` from their ``(knots, control)``."""
        return type(self)(self.degree, *left), type(self)(self.degree, *right)

    # ---- basic properties --------------------------------------------------------------
    @property
    def weights(self) -> NDArray:
        """Control weights ``E_i[0, 0]``, shape (n,)."""
        return self.control[:, 0, 0]

    @property
    def t_range(self) -> tuple[float, float]:
        """Parameter domain ``(knots[k], knots[n])``."""
        return bs.domain(self.knots, self.degree)

    def _repr_extra(self) -> str:
        return ""

    def __repr__(self) -> str:
        return (
            f"{type(self).__name__}(degree={self.degree}, knots=np.array({self.knots.tolist()!r}), "
            f"control=np.array({self.control.tolist()!r}){self._repr_extra()})"
        )

    def __eq__(self, other: object) -> bool:
        return (
            type(other) is type(self)
            and self.degree == other.degree  # type: ignore[attr-defined]
            and np.array_equal(self.knots, other.knots)  # type: ignore[attr-defined]
            and np.array_equal(self.control, other.control)  # type: ignore[attr-defined]
        )

    __hash__ = None  # type: ignore[assignment]

    def _t(self, t: ArrayLike) -> NDArray:
        """Parameter values checked against the domain (within 1e-12 relative) and clipped."""
        t = np.asarray(t, dtype=float)
        a, b = self.t_range
        eps = 1e-12 * max(1.0, abs(a), abs(b))
        if t.size and (not np.all(np.isfinite(t)) or np.min(t) < a - eps or np.max(t) > b + eps):
            raise InvalidInputError(f"t: parameter values must be finite and lie in [{a}, {b}]")
        return np.clip(t, a, b)

    # ---- evaluation --------------------------------------------------------------------
    def __call__(self, t: ArrayLike, nu: int = 0) -> NDArray:
        """Homogeneous matrices ``M(t)`` (or their ``nu``-th derivative): ``shape(t) + (d, d)``."""
        return bs.evaluate(self.knots, self.control, self.degree, self._t(t), nu=nu)

    def weight(self, t: ArrayLike) -> NDArray:
        """The weight function ``M(t)[0, 0]``, shape ``shape(t)``."""
        return self(t)[..., 0, 0]

    def matrices(self, t: ArrayLike) -> NDArray:
        """Normalized matrices ``M(t) / M(t)[0, 0]``: ``shape(t) + (d, d)``."""
        m = self(t)
        return m / m[..., :1, :1]

    def derivative_matrices(self, t: ArrayLike, nu: int = 1) -> NDArray:
        """``nu``-th derivative of the normalized motion ``N = M / w``, analytically.

        From ``M = N w`` and Leibniz: ``N^(k) = (M^(k) - sum_{j<k} C(k, j) N^(j) w^(k-j)) / w``.
        """
        t = self._t(t)
        ms = [bs.evaluate(self.knots, self.control, self.degree, t, nu=j) for j in range(nu + 1)]
        w = [m[..., :1, :1] for m in ms]
        ns: list[NDArray] = []
        for k in range(nu + 1):
            acc = ms[k].copy()
            for j in range(k):
                acc -= comb(k, j) * ns[j] * w[k - j]
            ns.append(acc / w[0])
        return ns[nu]

    def velocity(self, t: ArrayLike) -> NDArray:
        """Velocity of the reference point (the body origin): ``shape(t) + (dim,)``."""
        return self.derivative_matrices(t, 1)[..., 1:, 0]

    def acceleration(self, t: ArrayLike) -> NDArray:
        """Acceleration of the reference point: ``shape(t) + (dim,)``."""
        return self.derivative_matrices(t, 2)[..., 1:, 0]

    def transform_points(self, t: ArrayLike, points: ArrayLike) -> NDArray:
        """World positions of body points ``(m, dim)``: ``shape(t) + (m, dim)``."""
        p = np.asarray(points, dtype=float)
        m = self.matrices(t)
        return m[..., None, 1:, 0] + np.einsum("...ij,mj->...mi", m[..., 1:, 1:], p)

    # ---- control structure -------------------------------------------------------------
    def trajectory(self, point: ArrayLike) -> NurbsCurve:
        """Trajectory of a body point as a NURBS curve of the motion's degree (Wagner eq. 11;
        ASME 1998 eqs. 8-10): control points ``E_i p / w_i(p)`` with weights
        ``w_i(p) = (E_i p)_0``."""
        p = np.asarray(point, dtype=float).reshape(-1)
        if p.shape != (self.dim,):
            raise InvalidInputError(f"point: expected {self.dim} coordinates, got shape {p.shape}")
        img = self.control @ np.concatenate([[1.0], p])
        w = img[:, 0]
        return NurbsCurve(self.degree, self.knots, img[:, 1:] / w[:, None], w.copy())

    def figure_control_points(self, points: ArrayLike) -> NDArray:
        """Control positions ``E_i F`` of body points ``F (m, dim)``, dehomogenized:
        ``(n, m, dim)``.

        By the convex-hull property (valid when all weights are > 0) the points' positions
        for t in span j lie in the convex hull of the control positions acting on that span.
        """
        pts = np.asarray(points, dtype=float)
        if pts.ndim != 2 or pts.shape[1] != self.dim:
            raise InvalidInputError(f"points: expected shape (m, {self.dim}), got {pts.shape}")
        c = self.control
        out = c[:, None, 1:, 0] + np.einsum("nij,mj->nmi", c[:, 1:, 1:], pts)
        return out / c[:, 0, 0][:, None, None]

    def insert_knot(self: _M, x: float, r: int = 1) -> _M:
        """Equal motion with the knot ``x`` inserted ``r`` times (Boehm)."""
        u, c = bs.insert_knot(self.knots, self.control, self.degree, x, r)
        return self._same_motion(u, c)

    def subdivide(self: _M, x: float) -> tuple[_M, _M]:
        """Split at an inner parameter ``x`` into motions on ``[a, x]`` and ``[x, b]``."""
        left, right = bs.subdivide(self.knots, self.control, self.degree, x)
        return self._split_at(x, left, right)

    def bezier_segments(self) -> tuple[NDArray, NDArray]:
        """``(breaks (s+1,), control (s, degree+1, d, d))``: Bezier control positions per span."""
        return bs.bezier_segments(self.knots, self.control, self.degree)

    @classmethod
    def _bezier_spline(cls, breaks: ArrayLike, control: ArrayLike) -> tuple[int, NDArray, NDArray]:
        """``(degree, knots, control)`` of the spline with the given Bezier segments."""
        c = np.asarray(control, dtype=float)
        s = cls.dim + 1
        if c.ndim != 4 or c.shape[2:] != (s, s):
            raise InvalidInputError(f"control: expected shape (s, k+1, {s}, {s}), got {c.shape}")
        u, cc = bs.from_bezier_segments(breaks, c, c.shape[1] - 1)
        return c.shape[1] - 1, u, cc

    @classmethod
    def from_bezier_segments(cls: type[_M], breaks: ArrayLike, control: ArrayLike) -> _M:
        """Motion from Bezier control positions ``(s, k+1, d, d)`` on the spans of ``breaks``."""
        return cls(*cls._bezier_spline(breaks, control))

    def has_positive_weights(self) -> bool:
        """True if every control weight is > 0."""
        return bool(np.all(self.weights > 0))

    def with_positive_weights(self: _M, max_depth: int = 40) -> _M:
        """An equal motion (Bezier form, refined by midpoint subdivision) whose control weights
        are all positive, so that the convex-hull property holds.  A motion whose weight
        function is negative is first multiplied by -1 (the same displacements).

        Raises
        ------
        AbsoluteLineError
            Where the weight function itself reaches zero or the weights stay non-positive
            after ``max_depth`` halvings.
        """
        if self.has_positive_weights():
            return self
        if self.weight(self.t_range[0]) < 0:  # -M is the same motion as M: normalize the sign
            return self._negated().with_positive_weights(max_depth)
        br, seg = self.bezier_segments()
        for _ in range(max_depth):
            w = seg[:, :, 0, 0]
            bad = np.any(w <= 0, axis=1)
            if not bad.any():
                u, c = bs.from_bezier_segments(br, seg, self.degree)
                return self._same_motion(u, c)
            # the weight function at the end points of bad segments: a zero there is fatal
            if np.any(w[bad, 0] <= 0) or np.any(w[bad, -1] <= 0):
                raise AbsoluteLineError(
                    f"motion: the weight function reaches zero ({self._weight_zero}); no "
                    "positive-weight representation exists"
                )
            br, seg = bs.halve_segments(br, seg, bad)
        raise AbsoluteLineError(
            f"motion: control weights stay non-positive after {max_depth} subdivisions "
            "(the weight function nearly vanishes)"
        )

    # ---- JSON form ---------------------------------------------------------------------
    space: ClassVar[str] = ""

    def to_json_dict(self) -> dict[str, Any]:
        """The motion JSON form ``{"format", "space", "degree", "knots", "control", ...}``,
        control matrices weight first; floats are exact (``json`` writes ``repr`` floats)."""
        return {
            "format": MOTION_FORMAT,
            "space": self.space,
            "degree": int(self.degree),
            "knots": self.knots.tolist(),
            "control": self.control.tolist(),
        }


@dataclass(frozen=True, eq=False)
class InterpolationResult:
    """The outcome of an interpolation scheme, planar
    (:func:`ratmotion.motions.interpolate.interpolate_poses`) or spatial
    (:func:`ratmotion.motions.spatial.interpolate_spatial`).

    Attributes
    ----------
    motion : RationalMotion
        A :class:`~ratmotion.motions.planar.PlanarMotion` or a
        :class:`~ratmotion.motions.spatial.SpatialMotion`.
    scheme : str
        The scheme used ("quartic" or "classical").
    requested : str
        The scheme asked for ("auto", "quartic" or "classical").
    inserted : (k, 1 + pose size) array
        Rows ``[t, *pose]`` (planar ``[t, x, y, phi]``, spatial
        ``[t, x, y, z, qx, qy, qz, qw]``) of positions the scheme inserted (large steps,
        inflections, repairs), sorted by t.
    fallback_reason : str or None
        Why "auto" did not use "quartic" (None otherwise).
    times : (m,) array
        Parameter values of every interpolated position (given and inserted).
    """

    motion: RationalMotion
    scheme: str
    requested: str
    inserted: NDArray
    fallback_reason: str | None
    times: NDArray

    def __post_init__(self) -> None:
        for name in ("inserted", "times"):
            object.__setattr__(self, name, readonly_array(getattr(self, name)))

    def as_dict(self) -> dict:
        """JSON-ready summary ``{scheme, requested, inserted, fallback_reason}``."""
        return {
            "scheme": self.scheme,
            "requested": self.requested,
            "inserted": [[float(v) for v in row] for row in self.inserted],
            "fallback_reason": self.fallback_reason,
        }
