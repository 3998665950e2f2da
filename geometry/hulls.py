"""Control-position hulls of rational Bezier motion pieces, vectorized.

A rational Bezier motion piece has control matrices ``E_0..E_k`` (shape (n, k+1, 3, 3) for n
pieces, weight first).  A body point p = (1, x, y) moves on the rational Bezier curve with
control points ``E_j p / w_j(p)`` and weights ``w_j(p) = (E_j p)_0`` (Wagner 1995, eq. 11; for
an equiform ``E_j`` the weight is ``(E_j)_00``, and dividing by each position's own first
entry bounds a matrix whose first row is only nearly ``(w, 0, 0)`` as it is).  If every
``w_j(p) > 0`` the curve lies in the convex hull of those points, and a map with positive
weights over a convex part takes it to the convex hull of its vertices' images, so the part
stays inside ``conv{E_j v_i / w_j(v_i)}`` over the whole piece; de Casteljau subdivision makes
these hulls converge to the swept area (Wagner, Figure 3).

Everything here works on whole arrays of pieces: no Python loop per piece or per hull.
"""

from __future__ import annotations

from functools import lru_cache
from math import comb

import numpy as np
import shapely
from numpy.typing import ArrayLike, NDArray

from ratmotion.motions.bspline import de_casteljau_split
from ratmotion.errors import InvalidInputError
from ratmotion.motions.tolerances import require_in_range
from ratmotion.motions.tolerances import rounding_margin as _margin

__all__ = [
    "TINY",
    "flush_tiny",
    "split_pieces",
    "split_uniform",
    "cut_pieces",
    "evaluate_pieces",
    "evaluate_segments",
    "control_positions",
    "part_hulls",
    "hulls_with_scale",
    "control_point_sets",
    "control_point_columns",
    "columns_to_sets",
    "hulls_of",
    "piece_scale",
    "rounding_margin",
]

def split_pieces(ctrl: ArrayLike, u: ArrayLike = 0.5) -> tuple[NDArray, NDArray]:
    """de Casteljau split of Bezier pieces (n, k+1, ...) at local parameters u (scalar or (n,)):
    :func:`ratmotion.motions.bspline.de_casteljau_split` along axis 1.

    Returns ``(left, right)``, both of shape (n, k+1, ...): the control points of the pieces
    on [0, u] and [u, 1].  The loop runs over the degree only.
    """
    return de_casteljau_split(ctrl, u, axis=1)


@lru_cache(maxsize=64)
def _subdivision_matrices(k: int, rounds: int) -> NDArray:
    """(2^rounds, k+1, k+1) matrices S_c with child c's control points = S_c @ parent's."""
    P = np.eye(k + 1)[None]  # control points = basis vectors
    for _ in range(rounds):
        L, R = split_pieces(P, 0.5)
        P = np.stack([L, R], axis=1).reshape((-1, k + 1, k + 1))
    P.setflags(write=False)
    return P


def split_uniform(ctrl: ArrayLike, rounds: int = 1) -> NDArray:
    """Split Bezier pieces (n, k+1, ...) into 2^rounds equal parts at once: (n * 2^rounds,
    k+1, ...), the children of piece i in order at rows i * 2^rounds + c.

    The same as ``rounds`` midpoint de Casteljau splits (the subdivision matrices have
    dyadic entries), applied as one tensor product instead of a loop over pieces or levels.
    """
    P = np.asarray(ctrl, dtype=float)
    n, k1 = P.shape[:2]
    S = _subdivision_matrices(k1 - 1, int(rounds))
    flat = P.reshape(n, 1, k1, -1)
    out = S[None] @ flat  # (n, c, k+1, x): matmul, much cheaper than einsum on small arrays
    return out.reshape((n * S.shape[0], k1) + P.shape[2:])


def cut_pieces(ctrl: ArrayLike, u0: ArrayLike, u1: ArrayLike) -> NDArray:
    """Control points of the sub-pieces on local [u0, u1] (per piece, 0 <= u0 < u1 <= 1)."""
    u0 = np.asarray(u0, dtype=float)
    u1 = np.asarray(u1, dtype=float)
    left, _ = split_pieces(ctrl, u1)
    _, right = split_pieces(left, np.where(u1 > 0, u0 / np.where(u1 > 0, u1, 1.0), 0.0))
    return right


@lru_cache(maxsize=32)
def _binomials(k: int) -> tuple[NDArray, NDArray]:
    j = np.arange(k + 1)
    c = np.array([comb(k, i) for i in j], dtype=float)
    j.setflags(write=False)
    c.setflags(write=False)
    return j, c


def _bernstein(k: int, u: NDArray) -> NDArray:
    """Bernstein basis B_{j,k}(u): shape(u) + (k+1,)."""
    j, c = _binomials(k)
    u = u[..., None]
    return c * u**j * (1.0 - u) ** (k - j)


def evaluate_pieces(ctrl: ArrayLike, u: ArrayLike) -> NDArray:
    """Homogeneous matrices of pieces (n, k+1, 3, 3) at local parameters u (n, j): (n, j, 3, 3)."""
    C = np.asarray(ctrl, dtype=float)
    B = _bernstein(C.shape[1] - 1, np.asarray(u, dtype=float))
    return np.einsum("nji,nirc->njrc", B, C)


def evaluate_segments(breaks: ArrayLike, ctrl: ArrayLike, t: ArrayLike) -> NDArray:
    """Normalized matrices M(t) / M(t)_00 of a Bezier-segment motion at global times t (T,).

    Each t is evaluated directly on its own segment (Bernstein form), independent of any
    subdivision.  Output (T, 3, 3).
    """
    br = np.asarray(breaks, dtype=float)
    C = np.asarray(ctrl, dtype=float)
    t = np.asarray(t, dtype=float).ravel()
    i = np.clip(np.searchsorted(br, t, side="right") - 1, 0, len(br) - 2)
    u = np.clip((t - br[i]) / (br[i + 1] - br[i]), 0.0, 1.0)
    B = _bernstein(C.shape[1] - 1, u)
    M = np.einsum("tj,tjrc->trc", B, C[i])
    return M / M[:, :1, :1]


def control_positions(ctrl: ArrayLike, points: ArrayLike) -> NDArray:
    """Dehomogenized control positions ``E_j p / w_j`` of body points (m, 2) (eq. 11).

    ctrl (..., k+1, 3, 3) -> (..., k+1, m, 2).
    """
    C = np.asarray(ctrl, dtype=float)
    P = np.asarray(points, dtype=float)
    num = C[..., None, 1:, 0] + np.swapaxes(C[..., 1:, 1:] @ P.T, -1, -2)
    den = C[..., None, 0, 0] + P @ np.swapaxes(C[..., 0:1, 1:], -1, -2)[..., 0]  # (E_j p)_0
    return num / den[..., None]


def control_point_sets(ctrl: ArrayLike, parts: ArrayLike) -> tuple[NDArray, NDArray]:
    """The point sets whose hulls bound each (piece, part), and the pieces' scales.

    ctrl (n, k+1, 3, 3), parts (p, m, 2) -> points (n * p, (k+1) * m, 2) (row i * p + j is
    part j of piece i) and scale (n,) (see :func:`piece_scale`): :func:`control_point_columns`
    in row layout.
    """
    cols, scale = control_point_columns(ctrl, parts)
    return columns_to_sets(cols), scale


def control_point_columns(ctrl: ArrayLike, parts: ArrayLike, *,
                          children_of_checked: bool | None = None) -> tuple[NDArray, NDArray]:
    """:func:`control_point_sets` in column layout: points (K, N, 2) with K = (k+1) * m and
    N = n * p (set i * p + j is part j of piece i, its point k at ``[k, i * p + j]``), and the
    pieces' scales (n,).

    ``children_of_checked``: the pieces are de Casteljau children of pieces already passed
    through this function (True: their first rows were all exactly (w, 0, 0); False: some were
    not), so the checks are skipped -- a child's control positions are convex combinations of
    its parent's (positive weights stay positive, coordinates stay below the limit, zero
    first-row tails stay zero).  Default None: check.

    One 2-D matrix product gives every homogeneous control position; reductions over the
    points of a set (boxes, support values) then run over the first axis, where numpy is fast.
    """
    C = np.asarray(ctrl, dtype=float)
    parts = np.asarray(parts, dtype=float)
    n, k1 = C.shape[:2]
    p, m = parts.shape[:2]
    Q = p * m
    hom = np.empty((3, Q))
    hom[0] = 1.0
    hom[1:] = parts.reshape(Q, 2).T
    X = (C.reshape(n * k1 * 3, 3) @ hom).reshape(n, k1, 3, Q)
    # each control position is dehomogenized by its own first entry (E_j p)_0: the matrices
    # are bounded as given, also where their first row is only nearly (w, 0, 0); when every
    # first row is exactly (w, 0, 0) (the usual case) that entry is w itself
    checked = children_of_checked is not None
    exact_rows = children_of_checked if checked else not C[:, :, 0, 1:].any()
    w = C[:, :, 0, 0][:, :, None] if exact_rows else X[:, :, 0, :]  # (n, k+1, 1 or Q)
    if not checked and not w.min(initial=np.inf) > 0:
        raise InvalidInputError(
            "motion: a control position's weight (E_j p)_0 is not positive at some point of the "
            "body (the first row of a control matrix is too far from (w, 0, 0) for the body's size)"
        )
    pos = X[:, :, 1:, :] / w[:, :, None, :]  # (n, k+1, 2, Q)
    cols = pos.reshape(n, k1, 2, p, m).transpose(1, 4, 0, 3, 2).reshape(k1 * m, n * p, 2)
    # reductions over the first axis (see above): the largest |coordinate| per set, per piece
    big = np.abs(cols).max(axis=0)
    scale = np.maximum(big[:, 0], big[:, 1])
    if p > 1:
        scale = scale.reshape(n, p).max(axis=1)
    if not checked:
        require_in_range(float(scale.max(initial=0.0)))  # (NaN fails too)
    wt = np.ascontiguousarray(w.transpose(1, 2, 0).reshape(-1, n))
    scale *= np.maximum(wt.max(axis=0) / wt.min(axis=0), 1.0)
    return cols, scale


def columns_to_sets(columns: ArrayLike) -> NDArray:
    """Point sets (N, K, 2) from column layout (K, N, 2) (a contiguous copy)."""
    return np.ascontiguousarray(np.asarray(columns).transpose(1, 0, 2))


#: Coordinates below this magnitude are replaced by 0 before GEOS sees them: GEOS's orientation
#: predicates underflow on subnormal numbers (a hull then loses area).  The change, at most
#: 1e-290, is far below every rounding margin (which scales with the figure's diameter).
TINY = 1e-290


def flush_tiny(points: ArrayLike) -> NDArray:
    """``points`` with entries of magnitude below :data:`TINY` set to 0."""
    a = np.asarray(points, dtype=float)
    return np.where(np.abs(a) < TINY, 0.0, a)


def hulls_of(points: ArrayLike) -> NDArray:
    """Convex hulls of point sets (N, K, 2), K >= 2: one vectorized ``convex_hull`` call on
    linestrings through each set (the hull of a geometry is the hull of its coordinates, and
    linestrings are much cheaper to build than multipoints)."""
    return shapely.convex_hull(shapely.linestrings(flush_tiny(points)))


def hulls_with_scale(ctrl: ArrayLike, parts: ArrayLike) -> tuple[NDArray, NDArray]:
    """Convex hulls of the control positions of each convex part, per piece, and the pieces'
    coordinate scales (see :func:`piece_scale`), from one evaluation of the positions.

    ctrl (n, k+1, 3, 3), parts (p, m, 2) -> hulls (n, p) shapely geometries (Polygon, or
    LineString / Point for degenerate point sets, :func:`hulls_of`) and scale (n,).
    """
    points, scale = control_point_sets(ctrl, parts)
    return hulls_of(points).reshape(len(scale), -1), scale


def part_hulls(ctrl: ArrayLike, parts: ArrayLike) -> NDArray:
    """Convex hulls of the control positions of each convex part, per piece (eq. 11).

    ctrl (n, k+1, 3, 3), parts (p, m, 2) -> (n, p) shapely geometries.
    """
    return hulls_with_scale(ctrl, parts)[0]


def piece_scale(ctrl: ArrayLike, parts: ArrayLike) -> NDArray:
    """Coordinate scale of each piece for the rounding margin: the largest absolute control
    position coordinate times the ratio max w / min w of the piece's weights (dehomogenizing
    amplifies rounding in the numerators by up to that ratio).  Shape (n,)."""
    return control_point_columns(ctrl, parts)[1]


def rounding_margin(scale: ArrayLike, diameter: float, obstacle_scale: float, *, degree: int, depth: int) -> NDArray:
    """Distance below which a planar hull and an obstacle are not counted as disjoint:
    :func:`ratmotion.motions.tolerances.rounding_margin` of the coordinate size
    ``scale + diameter + obstacle_scale``, that is
    ``eps * (64 + depth * (degree + 1)) * (scale + diameter + obstacle_scale)``.

    ``scale`` (n,) are the pieces' scales (:func:`piece_scale`), ``diameter`` the figure's,
    ``obstacle_scale`` the obstacles' largest absolute coordinate; ``depth`` the pieces'
    de Casteljau levels below their Bezier segment.
    """
    s = np.asarray(scale, dtype=float)
    return _margin(s + (diameter + obstacle_scale), degree=degree, depth=depth)
