"""Where point trajectories of a planar rational motion meet each other, a line or a circle
(Wagner 1995, Remark 2), with certified brackets.

Remark 2: the linear control structure lets the standard algorithms for rational B-spline
curves compute the intersections of trajectories.  The trajectory of a body point p is the
NURBS curve with homogeneous control points ``E_i p`` (eq. 11); after
:meth:`~ratmotion.motions.rational.RationalMotion.with_positive_weights` and Bezier extraction
(knot insertion) it is a string of rational Bezier pieces with positive weights, each inside the
convex hull of its control points.  Two algorithms on those pieces:

* **A line or a circle** (:func:`line_crossings`, :func:`circle_crossings`).  With the
  homogeneous trajectory ``(W, X, Y)(t)`` the signed distance to the line
  ``l0 + l1 x + l2 y = 0`` is ``f / W`` with ``f = l0 W + l1 X + l2 Y``, a polynomial of the
  motion's degree k on each piece, and the power function of a circle is ``f / W^2`` with
  ``f = (X - c1 W)^2 + (Y - c2 W)^2 - r^2 W^2`` of degree 2k (Bernstein product formula).  As
  ``W > 0``, the crossings are the zeros of ``f``, which lies between the smallest and largest
  of its Bernstein coefficients: pieces whose coefficients are all of one sign (beyond the
  rounding bound) are pruned, the others are halved by de Casteljau until they are narrower
  than half the tolerance (:func:`bernstein_brackets`).
* **Two trajectories** (:func:`trajectory_meetings`, the parameter pairs (s, t) with
  ``P(s) = Q(t)``).  Pairs of pieces are pruned when their control points' bounding boxes or
  fat-line strips (the strip between two lines parallel to a piece's chord that holds its
  control points) are apart; the others are halved until both are narrower than a quarter of
  the tolerance (:func:`rational_bezier_meetings`).

Rounding: the homogeneous control points carry the errors of the project's one rounding
model (:func:`ratmotion.motions.tolerances.rounding_margin`, per piece and coordinate, with the
depth of the positive-weight halvings); the scalar case propagates them coefficient by
coefficient through ``f`` (the product weights are positive and sum to one) and through every
halving (convex combinations, plus the halving's own rounding), the two-curve case bounds the
dehomogenized control points by ``(e_XY + |x| e_W) / W``.  A value counts as nonzero, a box as
apart, only beyond these bounds.

Certificates:

* scalar case: ``f`` has certified opposite signs at the two ends of a bracket, so it holds an
  odd number of zeros (intermediate value theorem): status :data:`CROSSING`; ``simple`` where
  the bracket is one piece whose Bernstein coefficients change sign exactly once (Descartes'
  rule for the Bernstein basis: exactly one zero, a simple one).
* two curves: piece A runs from one side of B's strip to the other (its end points beyond the
  two lines of that strip) and B from one side of A's strip to the other.  Each then holds an
  arc crossing the parallelogram where the strips overlap between opposite sides, and two such
  arcs meet (Poincare-Miranda): status :data:`CROSSING`.  A pair that was certified at a
  coarser level passes its certificate to the bracket that contains all its surviving
  descendants.
* otherwise :data:`POSSIBLE`: the trajectory comes within the rounding bound (tangential
  touching, two nearly equal crossings, or a near miss); :data:`COINCIDENT` (scalar case): ``f``
  vanishes to rounding on so long a stretch that halving it would exceed the piece budget
  (the trajectory runs along the line or the circle there).

Every result is a cover: each meeting lies in one of the brackets, widened outwards by
``64 eps |t|`` for the rounding of the bisection points.  Brackets are at most ``tol`` wide
except where ``f`` is not certified nonzero over more than two pieces in a row (a tangency,
where ``f`` stays within rounding of zero over a stretch of width about
``sqrt(rounding / f'')``: a :data:`POSSIBLE` bracket of that width; a coincidence) or the
pair budget ran out (two trajectories along a common arc): the result's
``resolved`` says whether every bracket that is not coincident is within the tolerance.

Self-intersections of one trajectory are not supported (every pair of pieces near the diagonal
``s = t`` meets trivially): :func:`trajectory_meetings` refuses the same point of the same
motion.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ratmotion.errors import InvalidInputError
from . import bspline as bs
from .planar import PlanarMotion
from .rational import float_array, readonly_array, require_finite
from .tolerances import EPS, rounding_margin

__all__ = [
    "CROSSING",
    "POSSIBLE",
    "COINCIDENT",
    "ParameterBrackets",
    "TrajectoryMeetings",
    "line_through",
    "trajectory_bezier",
    "bernstein_brackets",
    "line_crossings",
    "circle_crossings",
    "rational_bezier_meetings",
    "trajectory_meetings",
]

#: A bracket in which a crossing is certified (a sign change, or a Poincare-Miranda box).
CROSSING = "crossing"
#: A bracket where a meeting is possible but not certified (tangential touching, a near miss).
POSSIBLE = "possible"
#: A bracket over which the trajectory lies on the line or circle to rounding.
COINCIDENT = "coincident"

#: De Casteljau levels below a Bezier piece after which a piece is recorded as it is.
MAX_DEPTH = 60
#: Outward widening of every bracket end, in units of ``EPS * max |domain end|``.
_WIDEN_UNITS = 64.0


# ---------------------------------------------------------------------------------------------
# results
# ---------------------------------------------------------------------------------------------
@dataclass(frozen=True, eq=False)
class ParameterBrackets:
    """Brackets of the parameters t where a trajectory meets a line or a circle.

    Attributes
    ----------
    lo, hi : (m,) arrays
        Bracket ends, sorted; every meeting lies in some ``[lo[i], hi[i]]``.
    status : (m,) array of str
        :data:`CROSSING`, :data:`POSSIBLE` or :data:`COINCIDENT` (see the module docstring).
    simple : (m,) bool array
        The bracket holds exactly one zero of ``f``, a simple one (crossings only).
    tolerance : float
        The requested bracket width.
    """

    lo: NDArray
    hi: NDArray
    status: NDArray
    simple: NDArray
    tolerance: float

    def __post_init__(self) -> None:
        for name in ("lo", "hi"):
            object.__setattr__(self, name, readonly_array(np.reshape(getattr(self, name), -1)))
        sim = np.array(self.simple, dtype=bool).reshape(-1)
        sim.setflags(write=False)
        object.__setattr__(self, "simple", sim)
        st = np.array(self.status, dtype="<U10")
        st.setflags(write=False)
        object.__setattr__(self, "status", st)

    def __len__(self) -> int:
        return int(self.lo.size)

    @property
    def crossings(self) -> NDArray:
        """Midpoints of the :data:`CROSSING` brackets, (c,)."""
        m = self.status == CROSSING
        return 0.5 * (self.lo[m] + self.hi[m])

    @property
    def resolved(self) -> bool:
        """Every bracket that is not :data:`COINCIDENT` is at most ``tolerance`` wide."""
        w = (self.hi - self.lo)[self.status != COINCIDENT]
        return bool(np.all(w <= self.tolerance))


@dataclass(frozen=True, eq=False)
class TrajectoryMeetings:
    """Boxes ``[s0, s1] x [t0, t1]`` of the parameter pairs where two trajectories meet.

    Attributes
    ----------
    s, t : (m, 2) arrays
        Bracket ends in the first trajectory's parameter s and the second's t; every meeting
        ``P(s) = Q(t)`` lies in some box.
    status : (m,) array of str
        :data:`CROSSING` (a meeting is certified in the box) or :data:`POSSIBLE`.
    tolerance : float
        The requested bracket width (in s and in t).
    """

    s: NDArray
    t: NDArray
    status: NDArray
    tolerance: float

    def __post_init__(self) -> None:
        for name in ("s", "t"):
            object.__setattr__(self, name, readonly_array(np.reshape(getattr(self, name), (-1, 2))))
        st = np.array(self.status, dtype="<U10")
        st.setflags(write=False)
        object.__setattr__(self, "status", st)

    def __len__(self) -> int:
        return int(self.status.size)

    @property
    def crossings(self) -> NDArray:
        """Box centres ``(s, t)`` of the :data:`CROSSING` boxes, (c, 2)."""
        m = self.status == CROSSING
        return np.stack([self.s[m].mean(axis=1), self.t[m].mean(axis=1)], axis=-1)

    @property
    def resolved(self) -> bool:
        """Every box is at most ``tolerance`` wide in s and in t."""
        return bool(np.all(np.diff(self.s, axis=1) <= self.tolerance)
                    and np.all(np.diff(self.t, axis=1) <= self.tolerance))


# ---------------------------------------------------------------------------------------------
# input checks and the trajectory's Bezier pieces
# ---------------------------------------------------------------------------------------------
def _tol(tol: float) -> float:
    try:
        v = float(tol)
    except (TypeError, ValueError):
        raise InvalidInputError(f"tol: not a number ({tol!r})") from None
    if not (np.isfinite(v) and v > 0):
        raise InvalidInputError(f"tol: must be a positive finite number, got {tol!r}")
    return v


def _vector(x: ArrayLike, n: int, name: str) -> NDArray:
    try:
        v = np.asarray(x, dtype=float).reshape(-1)
    except (TypeError, ValueError) as exc:
        raise InvalidInputError(f"{name}: not an array of numbers ({exc})") from None
    if v.shape != (n,):
        raise InvalidInputError(f"{name}: expected {n} numbers, got shape {np.shape(x)}")
    return require_finite(v, name)


def _motion(motion: object, name: str = "motion") -> PlanarMotion:
    if not isinstance(motion, PlanarMotion):
        raise InvalidInputError(f"{name}: expected a PlanarMotion, got {type(motion).__name__}")
    return motion


def line_through(a: ArrayLike, b: ArrayLike) -> NDArray:
    """Homogeneous coefficients ``(l0, l1, l2)`` (weight first) of the line through the points
    a and b, ``l0 + l1 x + l2 y = 0``, scaled so that ``(l1, l2)`` is a unit normal (then
    ``l . (1, x, y)`` is the signed distance)."""
    a = _vector(a, 2, "a")
    b = _vector(b, 2, "b")
    d = b - a
    n = float(np.hypot(d[0], d[1]))
    if n == 0:
        raise InvalidInputError("b: must differ from a (a line needs two distinct points)")
    nrm = np.array([-d[1], d[0]]) / n
    return np.array([-float(nrm @ a), nrm[0], nrm[1]])


def trajectory_bezier(motion: PlanarMotion, point: ArrayLike) -> tuple[NDArray, NDArray]:
    """The trajectory of a body point as rational Bezier pieces with positive weights
    (eq. 11 after knot insertion and positive-weight refinement).

    Returns ``(breaks (s + 1,), ctrl (s, k + 1, 3))``: homogeneous control points
    ``(w, w x, w y)`` weight first, piece j on ``[breaks[j], breaks[j + 1]]``.

    Raises
    ------
    AbsoluteLineError
        Where the motion's weight function vanishes (no positive-weight form).
    InvalidInputError
        For a point whose homogeneous weight ``(E_j p)_0`` is not positive (a control position
        with a first-row tail, accepted within the equiform tolerance, and a far point).
    """
    br, h, _ = _trajectory_pieces(motion, point)
    return br, h


def _trajectory_pieces(motion: PlanarMotion, point: ArrayLike) -> tuple[NDArray, NDArray, NDArray]:
    """:func:`trajectory_bezier` and the de Casteljau depth (s,) of each piece below its span
    of the given motion (the positive-weight refinement halves spans), for the rounding model."""
    m0 = _motion(motion)
    m = m0.with_positive_weights()
    p = _vector(point, 2, "point")
    br, seg = m.bezier_segments()
    h = seg @ np.concatenate([[1.0], p])  # (s, k+1, 3)
    if not np.all(h[..., 0] > 0):
        raise InvalidInputError(
            "point: its trajectory's control weights (E_j p)_0 are not all positive "
            "(the point is too far for the control positions' first-row tails)"
        )
    orig = bs.breakpoints(m0.knots, m0.degree)
    j = np.clip(np.searchsorted(orig, 0.5 * (br[:-1] + br[1:])) - 1, 0, orig.size - 2)
    depth = np.maximum(np.rint(np.log2(np.diff(orig)[j] / np.diff(br))), 0).astype(int)
    return br, h, depth


# ---------------------------------------------------------------------------------------------
# scalar case: zeros of a piecewise polynomial in Bernstein form
# ---------------------------------------------------------------------------------------------
def _sign(v: NDArray, err: NDArray) -> NDArray:
    return np.where(v > err, 1, np.where(v < -err, -1, 0))


def bernstein_brackets(breaks: ArrayLike, coeffs: ArrayLike, err: ArrayLike, *, tol: float = 1e-9,
                       max_depth: int = MAX_DEPTH, max_pieces: int = 4096) -> ParameterBrackets:
    """Certified brackets of the zeros of a piecewise polynomial given in Bernstein form.

    Parameters
    ----------
    breaks : (s + 1,) array
        Increasing break points; piece j lives on ``[breaks[j], breaks[j + 1]]``.
    coeffs : (s, n + 1) array
        Bernstein coefficients of each piece.
    err : float, (s,) or (s, n + 1) array
        Bounds on the rounding errors of the given coefficients.  Halving forms convex
        combinations, so the halves' bounds are the same combinations of these, plus
        ``(n + 1) eps max |c|`` per level for the halving's own rounding; a coefficient or end
        value counts as nonzero only beyond its bound.
    tol : float
        Bracket width; pieces are halved (de Casteljau) until at most ``tol / 2`` wide.
    max_depth : int
        Halvings after which a piece is recorded as it is.
    max_pieces : int
        Budget of live pieces: past it, the live pieces are recorded as they are (those on
        which ``f`` vanishes to rounding as :data:`COINCIDENT`) instead of being halved.

    Returns
    -------
    ParameterBrackets
        A cover of the zeros, statuses as in the module docstring.
    """
    tol = _tol(tol)
    br = float_array(breaks, "breaks")
    C = float_array(coeffs, "coeffs")
    if C.ndim != 2 or br.shape != (C.shape[0] + 1,):
        raise InvalidInputError(f"coeffs: expected shape (s, n + 1) with breaks (s + 1,), got {C.shape} "
                                f"and {br.shape}")
    e0 = float_array(err, "err")
    E = np.broadcast_to(e0[..., None] if e0.ndim == 1 else e0, C.shape).astype(float)
    n = C.shape[1] - 1
    lo, hi = br[:-1].copy(), br[1:].copy()
    rec: list[tuple[NDArray, ...]] = []
    target = 0.5 * tol
    for level in range(max_depth + 1):
        keep = ~(np.all(C > E, axis=1) | np.all(C < -E, axis=1))
        lo, hi, C, E = lo[keep], hi[keep], C[keep], E[keep]
        if lo.size == 0:
            break
        mid = 0.5 * (lo + hi)
        small = (hi - lo <= target) | (mid <= lo) | (mid >= hi)
        flat = np.all(np.abs(C) <= E, axis=1) & ~small
        # pieces on which f vanishes to rounding are halved too (a tangency resolves into a
        # short run of them) unless the halves would exceed the budget (a coincident stretch):
        # then every live piece is recorded as it is (still a cover)
        over = 2 * np.count_nonzero(~small) > max_pieces
        done = small | over | (level == max_depth)
        flat &= done
        if done.any():
            rec.append((lo[done], hi[done], C[done], E[done], flat[done]))
        go = ~done
        if not go.any():
            break
        L, R = bs.de_casteljau_split(C[go], 0.5, axis=1)
        EL, ER = bs.de_casteljau_split(E[go], 0.5, axis=1)
        step = ((n + 1) * EPS) * np.abs(C[go]).max(axis=1, keepdims=True)
        lo = np.concatenate([lo[go], mid[go]])
        hi = np.concatenate([mid[go], hi[go]])
        C = np.concatenate([L, R])
        E = np.concatenate([EL + step, ER + step])
    return _assemble_scalar(rec, tol, float(np.abs(br[[0, -1]]).max()))


def _assemble_scalar(rec: list[tuple[NDArray, ...]], tol: float, tmax: float) -> ParameterBrackets:
    """Cut the recorded pieces into brackets at the points where ``f`` has a certified sign."""
    if not rec:
        z = np.zeros(0)
        return ParameterBrackets(z, z, np.zeros(0, dtype="<U10"), np.zeros(0, dtype=bool), tol)
    lo = np.concatenate([r[0] for r in rec])
    hi = np.concatenate([r[1] for r in rec])
    C = np.concatenate([r[2] for r in rec])
    E = np.concatenate([r[3] for r in rec])
    flat = np.concatenate([r[4] for r in rec])
    order = np.argsort(lo, kind="stable")
    lo, hi, C, E, flat = lo[order], hi[order], C[order], E[order], flat[order]
    sL, sR = _sign(C[:, 0], E[:, 0]), _sign(C[:, -1], E[:, -1])
    # exactly one sign change among coefficients that are all certified nonzero
    sg = _sign(C, E)
    simple = np.all(sg != 0, axis=1) & (np.count_nonzero(np.diff(sg, axis=1), axis=1) == 1)
    x = np.unique(np.concatenate([lo, hi]))
    ilo, ihi = np.searchsorted(x, lo), np.searchsorted(x, hi)
    S_right = np.zeros(x.size, dtype=int)  # f's sign at x from the piece starting there
    S_left = np.zeros(x.size, dtype=int)  # ... and from the piece ending there
    S_right[ilo] = sL
    S_left[ihi] = sR
    S = np.where(S_right != 0, S_right, S_left)
    starts = np.zeros(x.size, dtype=bool)
    ends = np.zeros(x.size, dtype=bool)
    starts[ilo] = True
    ends[ihi] = True
    cut = np.flatnonzero((S != 0) | ~starts | ~ends)
    a, b = cut[:-1], cut[1:]
    covered = starts[a]
    a, b = a[covered], b[covered]
    # pieces covering point interval [i, i + 1]; a bracket [a, b] is coincident if any is flat
    flat_at = np.zeros(x.size, dtype=int)
    np.add.at(flat_at, ilo[flat], 1)
    cum = np.concatenate([[0], np.cumsum(flat_at)])
    coin = (cum[b] - cum[a]) > 0
    cross = S[a] * S[b] < 0
    status = np.where(coin, COINCIDENT, np.where(cross, CROSSING, POSSIBLE))
    one = b - a == 1
    piece_at = np.full(x.size, -1)
    piece_at[ilo] = np.arange(lo.size)
    simple_b = one & cross & ~coin & np.where(piece_at[a] >= 0, simple[np.maximum(piece_at[a], 0)], False)
    widen = _WIDEN_UNITS * EPS * max(1.0, tmax)
    return ParameterBrackets(x[a] - widen, x[b] + widen, status, simple_b, tol)


def _homogeneous_parts(h: NDArray) -> tuple[NDArray, NDArray, NDArray]:
    return h[..., 0], h[..., 1], h[..., 2]


def line_crossings(motion: PlanarMotion, point: ArrayLike, line: ArrayLike, *, tol: float = 1e-9,
                   max_depth: int = MAX_DEPTH) -> ParameterBrackets:
    """Parameters t where the trajectory of the body point ``point`` meets a line (Remark 2).

    Parameters
    ----------
    motion : PlanarMotion
    point : (2,) array
        Body point (moving-frame coordinates).
    line : (3,) array
        Homogeneous line ``(l0, l1, l2)``, weight first: ``l0 + l1 x + l2 y = 0`` (see
        :func:`line_through`); ``(l1, l2)`` must not vanish.
    tol : float
        Bracket width in t.

    Returns
    -------
    ParameterBrackets
        The zeros of ``f = l . (W, X, Y)(t)`` (the signed distance times ``W > 0``; degree k,
        Bernstein coefficients ``l . E_j p``) with certified brackets.
    """
    tol = _tol(tol)
    ln = _vector(line, 3, "line")
    if ln[1] == 0 and ln[2] == 0:
        raise InvalidInputError("line: (l1, l2) must not both be zero (not a line)")
    br, h, depth = _trajectory_pieces(motion, point)
    f = h @ ln
    eh = _homogeneous_error(h, depth)  # (s, 3)
    err = (eh @ np.abs(ln))[:, None] + 4 * EPS * (np.abs(h) @ np.abs(ln))
    return bernstein_brackets(br, f, err, tol=tol, max_depth=max_depth)


def circle_crossings(motion: PlanarMotion, point: ArrayLike, centre: ArrayLike, radius: float, *,
                     tol: float = 1e-9, max_depth: int = MAX_DEPTH) -> ParameterBrackets:
    """Parameters t where the trajectory of the body point ``point`` meets a circle (Remark 2).

    The power function ``|x(t) - c|^2 - r^2`` of the trajectory is ``f / W^2`` with
    ``f = (X - c1 W)^2 + (Y - c2 W)^2 - r^2 W^2`` of degree 2k, whose Bernstein coefficients
    follow from the product formula; its zeros are bracketed by :func:`bernstein_brackets`.

    Parameters
    ----------
    motion : PlanarMotion
    point : (2,) array
        Body point.
    centre : (2,) array
        Circle centre (fixed frame).
    radius : float
        Circle radius, > 0.
    tol : float
        Bracket width in t.
    """
    tol = _tol(tol)
    c = _vector(centre, 2, "centre")
    try:
        r = float(radius)
    except (TypeError, ValueError):
        raise InvalidInputError(f"radius: not a number ({radius!r})") from None
    if not (np.isfinite(r) and r > 0):
        raise InvalidInputError(f"radius: must be a positive finite number, got {radius!r}")
    br, h, depth = _trajectory_pieces(motion, point)
    W, X, Y = _homogeneous_parts(h)
    u, v = X - c[0] * W, Y - c[1] * W

    def prod(a: NDArray, b: NDArray) -> NDArray:
        return bs.bezier_product(a, b, np.multiply, axis=1)

    f = prod(u, u) + prod(v, v) - r * r * prod(W, W)
    # rounding: the homogeneous coordinates' errors (eW, eX, eY per piece) through u, v and
    # the products, coefficient by coefficient (the product weights are >= 0 and sum to 1)
    eh = _homogeneous_error(h, depth)
    eW, eX, eY = eh[:, :1], eh[:, 1:2], eh[:, 2:]
    eu = eX + abs(c[0]) * eW + 2 * EPS * (np.abs(X) + abs(c[0]) * np.abs(W))
    ev = eY + abs(c[1]) * eW + 2 * EPS * (np.abs(Y) + abs(c[1]) * np.abs(W))
    au, av, aw = np.abs(u), np.abs(v), np.abs(W)
    err = (prod(au, eu) * 2 + prod(eu, eu) + prod(av, ev) * 2 + prod(ev, ev)
           + r * r * (prod(aw, np.broadcast_to(eW, aw.shape)) * 2 + eW * eW)
           + (8 * (f.shape[1] + 1) * EPS) * (prod(au, au) + prod(av, av) + r * r * prod(aw, aw)))
    return bernstein_brackets(br, f, err, tol=tol, max_depth=max_depth)


def _homogeneous_error(h: NDArray, depth: NDArray) -> NDArray:
    """Rounding bound (s, 3) of the homogeneous trajectory control points h (s, k+1, 3) of the
    rounding model (:func:`~ratmotion.motions.tolerances.rounding_margin`): per piece and
    coordinate, relative to that coordinate's largest size on the piece (Bezier extraction and
    the positive-weight halvings mix the piece's control points), ``depth`` halvings deep."""
    size = np.abs(h).max(axis=1)  # (s, 3)
    return rounding_margin(size, degree=h.shape[1] - 1, depth=np.asarray(depth)[:, None])


# ---------------------------------------------------------------------------------------------
# two curves: pairs of rational Bezier pieces
# ---------------------------------------------------------------------------------------------
def _strip(P: NDArray) -> tuple[NDArray, NDArray, NDArray, NDArray]:
    """Fat-line strip of pieces with Euclidean control points P (N, k+1, 2): origin P_0, unit
    normal n of the chord (or (1, 0) for a closed chord), and the control points' smallest and
    largest signed distance."""
    o = P[:, 0]
    d = P[:, -1] - o
    ln = np.hypot(d[:, 0], d[:, 1])
    ok = ln > 0
    n = np.where(ok[:, None], np.stack([-d[:, 1], d[:, 0]], axis=-1) / np.where(ok, ln, 1.0)[:, None],
                 np.array([1.0, 0.0]))
    dist = np.einsum("nkj,nj->nk", P - o[:, None], n)
    return o, n, dist.min(axis=1), dist.max(axis=1)


def _pair_tests(A: NDArray, B: NDArray, m: NDArray) -> tuple[NDArray, NDArray]:
    """``(apart, certified)`` for piece pairs with homogeneous control points A (N, k+1, 3),
    B (N, l+1, 3) and rounding margins m (N,)."""
    a = A[..., 1:] / A[..., :1]
    b = B[..., 1:] / B[..., :1]
    amin, amax = a.min(axis=1), a.max(axis=1)
    bmin, bmax = b.min(axis=1), b.max(axis=1)
    mm = m[:, None]
    apart = np.any((amax < bmin - mm) | (bmax < amin - mm), axis=1)
    oa, na, la, ha = _strip(a)
    ob, nb, lb, hb = _strip(b)
    db = np.einsum("nkj,nj->nk", b - oa[:, None], na)  # B's points in A's strip coordinate
    da = np.einsum("nkj,nj->nk", a - ob[:, None], nb)
    apart |= (db.min(axis=1) > ha + m) | (db.max(axis=1) < la - m)
    apart |= (da.min(axis=1) > hb + m) | (da.max(axis=1) < lb - m)
    # Poincare-Miranda: each piece's end points beyond opposite lines of the other's strip
    a_cross = ((da[:, 0] > hb + m) & (da[:, -1] < lb - m)) | ((da[:, 0] < lb - m) & (da[:, -1] > hb + m))
    b_cross = ((db[:, 0] > ha + m) & (db[:, -1] < la - m)) | ((db[:, 0] < la - m) & (db[:, -1] > ha + m))
    return apart, a_cross & b_cross & ~apart


def _margin(C: NDArray, size: NDArray, D: NDArray, degree: int) -> NDArray:
    """Rounding bound (N,) of the dehomogenized control points ``x = (X, Y) / W`` of pieces
    C (N, k+1, 3) that descend, ``D`` halvings deep, from pieces whose homogeneous coordinates
    reach ``size`` (N, 3) per coordinate: with the model's homogeneous errors
    ``e = rounding_margin(size, ...)``, ``|dx| <= (max(e_X, e_Y) + |x| e_W) / W`` at each
    control point."""
    e = rounding_margin(size, degree=degree, depth=D[:, None])
    w = C[..., 0]
    x = np.abs(C[..., 1:] / w[..., None]).max(axis=2)
    return ((np.maximum(e[:, 1], e[:, 2])[:, None] + x * e[:, :1]) / w).max(axis=1)


def _halve(lo: NDArray, hi: NDArray, C: NDArray, mask: NDArray) -> tuple[NDArray, NDArray, NDArray, NDArray]:
    """Halve the pieces selected by mask; returns ``(lo, hi, C, parent)`` of the new list
    (unselected pieces kept once, selected ones replaced by their halves)."""
    idx = np.arange(lo.size)
    L, R = bs.de_casteljau_split(C[mask], 0.5, axis=1)
    mid = 0.5 * (lo[mask] + hi[mask])
    keep = ~mask
    return (np.concatenate([lo[keep], lo[mask], mid]), np.concatenate([hi[keep], mid, hi[mask]]),
            np.concatenate([C[keep], L, R]), np.concatenate([idx[keep], idx[mask], idx[mask]]))


def _checked_string(breaks: ArrayLike, ctrl: ArrayLike, depth: ArrayLike, name: str) -> tuple[NDArray, NDArray, NDArray]:
    c = float_array(ctrl, name)
    b = float_array(breaks, f"breaks of {name}")
    if c.ndim != 3 or c.shape[2] != 3 or b.shape != (c.shape[0] + 1,):
        raise InvalidInputError(f"{name}: expected shape (s, k + 1, 3) with breaks (s + 1,), got {c.shape} "
                                f"and {b.shape}")
    require_finite(c, name)
    if not np.all(c[..., 0] > 0):
        raise InvalidInputError(f"{name}: every control weight must be positive (convex-hull property)")
    return b, c, np.broadcast_to(np.asarray(depth, dtype=int), (c.shape[0],))


def rational_bezier_meetings(breaks_a: ArrayLike, ctrl_a: ArrayLike, breaks_b: ArrayLike, ctrl_b: ArrayLike,
                             *, tol: float = 1e-9, depth_a: ArrayLike = 0, depth_b: ArrayLike = 0,
                             max_depth: int = MAX_DEPTH, max_pairs: int = 4096) -> TrajectoryMeetings:
    """Certified boxes of the parameter pairs (s, t) where two planar rational Bezier strings
    meet (Remark 2: subdivision with the convex-hull property).

    Parameters
    ----------
    breaks_a, breaks_b : (sa + 1,), (sb + 1,) arrays
        Break points of the two strings.
    ctrl_a, ctrl_b : (sa, k + 1, 3), (sb, l + 1, 3) arrays
        Homogeneous control points ``(w, w x, w y)``, weight first, all weights > 0.
    tol : float
        Box width in s and t; pieces are halved until at most ``tol / 4`` wide.
    depth_a, depth_b : int or (s,) arrays
        Halvings the given pieces already went through (rounding model).
    max_depth : int
        Halvings after which a pair is recorded as it is.
    max_pairs : int
        Pair budget per level; when exceeded (two strings along a common arc) the pairs are
        recorded as they are, so that the result stays a cover, and ``resolved`` is False.
    """
    tol = _tol(tol)
    ba, A0, DA0 = _checked_string(breaks_a, ctrl_a, depth_a, "ctrl_a")
    bb, B0, DB0 = _checked_string(breaks_b, ctrl_b, depth_b, "ctrl_b")
    ka, kb = A0.shape[1] - 1, B0.shape[1] - 1
    sa, sb = A0.shape[0], B0.shape[0]
    I, J = np.repeat(np.arange(sa), sb), np.tile(np.arange(sb), sa)
    # per pair: pieces, intervals, homogeneous sizes and depths of the pieces' ancestors
    A, B = A0[I], B0[J]
    s0, s1, t0, t1 = ba[:-1][I], ba[1:][I], bb[:-1][J], bb[1:][J]
    HA, HB = np.abs(A0).max(axis=1)[I], np.abs(B0).max(axis=1)[J]  # (N, 3) coordinate sizes
    DA, DB = DA0[I].copy(), DB0[J].copy()
    cid = np.full(I.size, -1)  # id of the certified ancestor, -1 if none
    next_id = 0
    rec: list[tuple[NDArray, ...]] = []
    target = 0.25 * tol
    for level in range(max_depth + 1):
        M = _margin(A, HA, DA, ka) + _margin(B, HB, DB, kb)
        apart, cert = _pair_tests(A, B, M)
        keep = ~apart
        A, B, s0, s1, t0, t1, HA, HB, DA, DB, cid, cert = (
            v[keep] for v in (A, B, s0, s1, t0, t1, HA, HB, DA, DB, cid, cert))
        if cid.size == 0:
            break
        new = cert & (cid < 0)
        cid = cid.copy()
        cid[new] = next_id + np.arange(np.count_nonzero(new))
        next_id += int(np.count_nonzero(new))
        ms, mt = 0.5 * (s0 + s1), 0.5 * (t0 + t1)
        split_s = (s1 - s0 > target) & (ms > s0) & (ms < s1)
        split_t = (t1 - t0 > target) & (mt > t0) & (mt < t1)
        done = ~(split_s | split_t) | (level == max_depth)
        children = np.sum((1 + (split_s & ~done)) * (1 + (split_t & ~done)) * ~done)
        if children > max_pairs:
            done[:] = True
        if done.any():
            rec.append((s0[done], s1[done], t0[done], t1[done], cert[done], cid[done]))
        go = ~done
        if not go.any():
            break
        A, B, s0, s1, t0, t1, HA, HB, DA, DB, cid = (
            v[go] for v in (A, B, s0, s1, t0, t1, HA, HB, DA, DB, cid))
        ss, ts = split_s[go], split_t[go]
        DA = DA + ss
        s0, s1, A, par = _halve(s0, s1, A, ss)
        B, t0, t1, HA, HB, DA, DB, cid, ts = (v[par] for v in (B, t0, t1, HA, HB, DA, DB, cid, ts))
        DB = DB + ts
        t0, t1, B, par = _halve(t0, t1, B, ts)
        A, s0, s1, HA, HB, DA, DB, cid = (v[par] for v in (A, s0, s1, HA, HB, DA, DB, cid))
    tmax = float(max(np.abs(ba[[0, -1]]).max(), np.abs(bb[[0, -1]]).max(), 1.0))
    return _assemble_pairs(rec, tol, tmax)


def _components(s0: NDArray, s1: NDArray, t0: NDArray, t1: NDArray) -> NDArray:
    """Labels of groups of boxes: boxes that touch (closed boxes intersect) share a group.
    Exact connected components (scipy's, on the touch graph) up to 3000 boxes; beyond, groups
    by gaps in s (coarser, still a cover)."""
    n = s0.size
    if n <= 3000:
        from scipy.sparse import coo_matrix
        from scipy.sparse.csgraph import connected_components

        touch = ((s0[:, None] <= s1[None, :]) & (s0[None, :] <= s1[:, None])
                 & (t0[:, None] <= t1[None, :]) & (t0[None, :] <= t1[:, None]))
        i, j = np.nonzero(touch)
        g = coo_matrix((np.ones(i.size), (i, j)), shape=(n, n))
        return connected_components(g, directed=False)[1]
    order = np.argsort(s0)
    run = np.maximum.accumulate(s1[order])
    lab = np.empty(n, dtype=int)
    lab[order] = np.concatenate([[0], np.cumsum(s0[order][1:] > run[:-1])])
    return lab


def _assemble_pairs(rec: list[tuple[NDArray, ...]], tol: float, tmax: float) -> TrajectoryMeetings:
    if not rec:
        return TrajectoryMeetings(np.zeros((0, 2)), np.zeros((0, 2)), np.zeros(0, dtype="<U10"), tol)
    s0, s1, t0, t1, cert, cid = (np.concatenate([r[k] for r in rec]) for k in range(6))
    lab = _components(s0, s1, t0, t1)
    ng = int(lab.max()) + 1
    S0 = np.full(ng, np.inf); np.minimum.at(S0, lab, s0)
    S1 = np.full(ng, -np.inf); np.maximum.at(S1, lab, s1)
    T0 = np.full(ng, np.inf); np.minimum.at(T0, lab, t0)
    T1 = np.full(ng, -np.inf); np.maximum.at(T1, lab, t1)
    ok = np.zeros(ng, dtype=bool)
    np.logical_or.at(ok, lab, cert)
    # an ancestor's certificate holds for the group that holds all its surviving descendants
    has = cid >= 0
    if has.any():
        pairs = np.unique(np.stack([cid[has], lab[has]], axis=1), axis=0)
        ids, counts = np.unique(pairs[:, 0], return_counts=True)
        single = ids[counts == 1]
        ok[pairs[np.isin(pairs[:, 0], single), 1]] = True
    order = np.lexsort((T0, S0))
    widen = _WIDEN_UNITS * EPS * tmax
    s = np.stack([S0 - widen, S1 + widen], axis=1)[order]
    t = np.stack([T0 - widen, T1 + widen], axis=1)[order]
    return TrajectoryMeetings(s, t, np.where(ok, CROSSING, POSSIBLE)[order], tol)


def trajectory_meetings(motion: PlanarMotion, p: ArrayLike, q: ArrayLike, *, other: PlanarMotion | None = None,
                        tol: float = 1e-9, max_depth: int = MAX_DEPTH, max_pairs: int = 4096) -> TrajectoryMeetings:
    """Parameter pairs (s, t) where the trajectory of body point ``p`` under ``motion`` meets the
    trajectory of body point ``q`` under ``other`` (default: the same motion): ``M(s) p = N(t) q``
    (Wagner, Remark 2).

    Returns
    -------
    TrajectoryMeetings
        Boxes in (s, t) covering every meeting, :data:`CROSSING` where a meeting is certified
        (see :func:`rational_bezier_meetings` and the module docstring).

    Raises
    ------
    InvalidInputError
        For the same point of the same motion (self-intersections are not supported), a bad
        tolerance, or a point that is not two finite numbers.
    """
    m1 = _motion(motion)
    m2 = m1 if other is None else _motion(other, "other")
    pp, qq = _vector(p, 2, "p"), _vector(q, 2, "q")
    if m2 is m1 and np.array_equal(pp, qq):
        raise InvalidInputError("q: equals p on the same motion (self-intersections of one trajectory "
                                "are not supported)")
    ba, ca, da = _trajectory_pieces(m1, pp)
    bb, cb, db = _trajectory_pieces(m2, qq)
    return rational_bezier_meetings(ba, ca, bb, cb, tol=tol, depth_a=da, depth_b=db, max_depth=max_depth,
                                    max_pairs=max_pairs)
