"""Two-sided bounds on the area swept by a moving planar figure (Wagner 1995, Figure 3).

* Outer bound: the union, over the pieces of a refinement of the motion's Bezier segments, of
  the convex hulls of each convex part's control positions (eq. 11; every weight positive).
  Circles use their circumscribing polygon here.
* Inner bound: the union of the figure itself at sample times of every piece (each position
  lies inside the swept area).  Circles use their inscribed polygon here.

:func:`swept_area` refines adaptively: a piece's excess ``area(U_i) - area(L_i)`` (its hull
union minus its sample union) bounds its share of the gap, since
``area(U) - area(L) <= sum_i area(U_i \\ L_i)``; pieces whose excess is above their share of
the allowed gap are bisected until ``(upper - lower) / upper <= rel_gap``, the piece limit is
reached or the time budget ``time_limit`` runs out (a round is started only with as many new
pieces as the budget left can take, its unions costing up to the square of the pieces'
growth; every round's bracket is valid, so the one reached is returned).  Unions are computed
with shapely's vectorized ``union_all(..., axis=1)``.

Rounding: everything is computed in a local frame.  The control matrices are moved
by ``T(-origin) E T(body_ref)`` (origin near the swept region, body_ref the figure's box
centre) with error-free products and a compensated sum (:func:`to_local`), so they are the
exact moved matrices rounded once and no ``eps * |origin|`` is lost to cancellation; the
Bezier form, the hulls, the positions and the unions then see coordinates of the size of the
motion and figure only.  Unions are floating-point where GEOS's worst case (a displacement of
``g = 1e-8 * magnitude`` per overlay, :data:`GEOS_SNAP_MAX`) leaves the requested gap its room,
else snap-rounded on a grid ``g`` (a power of two near ``magnitude * 2**-44``, so GEOS never
falls back to its larger snapping tolerances), and

    delta = eps * (64 + (MAX_DEPTH + 2) * (degree + 1)) * scale + levels * g + second order

bounds every rounding displacement (the first term is
:func:`ratmotion.motions.tolerances.rounding_margin` at depth ``MAX_DEPTH + 2``; ``scale``: the
largest local control-position coordinate times the weight ratio, plus the figure's size;
``levels``: a bound on the depth of the cascaded unions).  The upper bound is ``area(U) + perimeter(U) delta + turning(U) delta^2 / 2``
(``pi delta^2`` for convex U) plus the area's own rounding; the inner figures are the convex
parts shrunk by ``delta`` (divided by the positions' scale), so the inner union lies in the
swept area without a perimeter term.  When the margins alone leave a gap of 0.9 rel_gap or
more the refinement stops (``stop_reason = "rounding"``).  The returned regions are moved
back to world coordinates (for pictures; their areas are those of the local regions).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from time import perf_counter
from typing import Any, NamedTuple

import numpy as np
import shapely
from numpy.typing import ArrayLike, NDArray
from shapely.geometry.base import BaseGeometry

from ratmotion.geometry.figures import PlanarShape, circle_polygon, singular_values_2x2
from ratmotion.geometry.hulls import control_point_columns, evaluate_segments, flush_tiny, part_hulls, split_pieces
from ratmotion.geometry.inputs import (check_integer, check_keywords, check_number, check_t_range, check_time_limit,
                                       planar_figure, planar_motion)
from ratmotion.geometry.pieces import BezierPieces, checked_segments
from ratmotion.errors import InvalidInputError, RatmotionError
from ratmotion.motions.tolerances import EPS, rounding_margin

__all__ = ["SweptArea", "SweepOptions", "swept_area", "sweep_bezier", "hull_levels", "circle_sides_for_gap", "to_local",
           "DEFAULT_TIME_LIMIT"]

#: Default time budget of :func:`swept_area` in seconds: past it the refinement stops with the
#: bracket reached so far (``stop_reason = "time"``, still valid).
DEFAULT_TIME_LIMIT = 30.0

#: The clock of the time budget (seconds); tests replace it by a deterministic one.
_now = perf_counter


@dataclass(frozen=True, eq=False)
class SweptArea:
    """Two-sided bound on a swept area.

    Attributes
    ----------
    lower, upper : float
        Areas of ``lower_region`` (inside the swept area) and ``upper_region`` (containing it).
    gap : float
        Relative gap ``(upper - lower) / upper``.
    lower_region, upper_region : shapely geometry
    converged : bool
        True when ``gap <= rel_gap`` was reached before the piece limit.
    rel_gap : float
        The requested relative gap.
    pieces, samples : int
        Number of motion pieces of the final refinement and of figure positions in the
        inner bound.
    seconds : float
    margin : float
        The rounding margin delta (a length, see the module docstring); ``upper_region``
        grown by ``margin`` contains the swept area.
    margin_gap : float
        The part of the relative gap that the margins alone cause.
    stop_reason : str
        "" when converged, else "pieces" (refinement limit), "rounding" (the margins leave
        no room for rel_gap), "depth" (no piece can be split further) or "time" (the time
        budget ``time_limit`` ran out).
    origin : (float, float)
        The local frame's origin in world coordinates.
    """

    lower: float
    upper: float
    gap: float
    lower_region: BaseGeometry
    upper_region: BaseGeometry
    converged: bool
    rel_gap: float
    pieces: int
    samples: int
    seconds: float
    margin: float = 0.0
    margin_gap: float = 0.0
    stop_reason: str = ""
    origin: tuple[float, float] = (0.0, 0.0)


def circle_sides_for_gap(rel_gap: float) -> int:
    """Polygon sides for circles such that circumscribed / inscribed areas differ by at most
    about ``rel_gap / 8`` (area ratio tan(x)/x * x/sin x cos x ~ 1 + x^2, x = pi / sides)."""
    return int(max(32, np.ceil(np.pi / np.sqrt(rel_gap / 8.0))))


# ---- rounding: the local frame and the margins ------------------------------------------------

_SPLIT = 134217729.0  # 2^27 + 1 (Dekker's splitting constant for binary64)

#: Subdivision depth beyond which a piece is not split again (2^-60 of a segment is below the
#: resolution of its parameter); the rounding margin budgets this many de Casteljau levels.
MAX_DEPTH = 60

#: Grid of the snap-rounded unions, relative to the local coordinate magnitude (a power of two
#: near ``magnitude * 2**-GRID_BITS``).
GRID_BITS = 44

#: The largest vertex displacement of one floating-point GEOS overlay, relative to the operands'
#: ordinate magnitude: OverlayNGRobust tries the floating noder, then snapping with tolerances
#: ``magnitude / 1e12`` times 1, 10, ..., 10^4 (``SNAP_TOL_FACTOR``, ``NUM_SNAP_TRIES = 5``),
#: then snap-rounding on a finer grid.  Floating unions (2-3x faster than grid ones, measured)
#: are used when ``levels`` such displacements still leave the requested gap its room
#: (:data:`FLOAT_UNION_SHARE`); otherwise the unions are snap-rounded on the grid.
GEOS_SNAP_MAX = 1e-8
#: Share of ``rel_gap * body size`` up to which the floating unions' worst-case displacement
#: is accepted.
FLOAT_UNION_SHARE = 0.05


def _two_sum(a: NDArray, b: NDArray) -> tuple[NDArray, NDArray]:
    s = a + b
    bb = s - a
    return s, (a - (s - bb)) + (b - bb)


def _two_prod(a: NDArray, b: NDArray) -> tuple[NDArray, NDArray]:
    """``a * b = p + e`` exactly (Dekker; no FMA needed)."""
    p = a * b
    ca = _SPLIT * a
    ah = ca - (ca - a)
    al = a - ah
    cb = _SPLIT * b
    bh = cb - (cb - b)
    bl = b - bh
    return p, ((ah * bh - p) + ah * bl + al * bh) + al * bl


def _sum2(terms: list[NDArray]) -> NDArray:
    """Compensated sum (Ogita, Rump, Oishi 2005, Sum2): as if summed in twice the precision and
    rounded once, error ``<= eps/2 |sum| + (n eps)^2 sum |terms|``."""
    s = terms[0]
    c = np.zeros_like(s)
    for t in terms[1:]:
        s, e = _two_sum(s, t)
        c = c + e
    return s + c


def to_local(control: ArrayLike, origin: ArrayLike, body_ref: ArrayLike) -> tuple[NDArray, NDArray]:
    """Control matrices of the same motion in a local frame: ``T(-origin) E T(body_ref)``.

    World points are shifted by ``-origin`` and body points by ``-body_ref``; every entry is
    evaluated with error-free products and a compensated sum, so the result is the exact one
    rounded once (relative to its own, small, size) instead of losing ``eps * |origin|`` to
    cancellation.  Returns ``(local control (..., 3, 3), bound (...,))`` where ``bound`` is the
    sum of the absolute values of the terms (for the second-order error term).
    """
    E = np.asarray(control, dtype=float)
    o = np.asarray(origin, dtype=float)
    v = np.asarray(body_ref, dtype=float)
    out = np.empty_like(E)
    vx, vy = v
    e00, e01, e02 = E[..., 0, 0], E[..., 0, 1], E[..., 0, 2]
    p1, q1 = _two_prod(e01, np.full_like(e01, vx))
    p2, q2 = _two_prod(e02, np.full_like(e02, vy))
    out[..., 0, 0] = _sum2([e00, p1, q1, p2, q2])
    out[..., 0, 1] = e01
    out[..., 0, 2] = e02
    size = np.abs(e00) + np.abs(e01 * vx) + np.abs(e02 * vy)
    for i in (1, 2):
        mo = np.full_like(e00, -o[i - 1])
        terms = [E[..., i, 0]]
        terms += _two_prod(E[..., i, 1], np.full_like(e00, vx))
        terms += _two_prod(E[..., i, 2], np.full_like(e00, vy))
        terms += _two_prod(mo, e00)
        for p, q in ((p1, q1), (p2, q2)):
            terms += _two_prod(mo, p)
            terms.append(mo * q)  # |error| <= eps |o q| <= eps^2 |o e0j v|: in the bound below
        out[..., i, 0] = _sum2(terms)
        for j in (1, 2):
            hi, lo = _two_prod(mo, E[..., 0, j])
            out[..., i, j] = _sum2([E[..., i, j], hi, lo])
        size = size + (np.abs(E[..., i, 0]) + np.abs(E[..., i, 1] * vx) + np.abs(E[..., i, 2] * vy)
                       + abs(o[i - 1]) * (np.abs(e00) + np.abs(e01 * vx) + np.abs(e02 * vy))
                       + np.abs(E[..., i, 1:]).sum(axis=-1) + abs(o[i - 1]) * (np.abs(e01) + np.abs(e02)))
    return out, size


def _reference(control: NDArray, figure: PlanarShape) -> tuple[NDArray, NDArray]:
    """(world origin, body reference) of the local frame: the body's bounding-box centre and
    the centre of the bounding box of its control positions (any nearby point would do; the
    local frame is exact up to one rounding)."""
    x0, y0, x1, y1 = figure.geometry.bounds
    v = np.array([(x0 + x1) / 2, (y0 + y1) / 2]) if not figure.is_circle else np.asarray(figure.center, float)
    E = np.asarray(control, dtype=float).reshape(-1, 3, 3)
    w = E[:, 0, 0]
    ok = w > 0
    pos = (E[ok, 1:, 0] + E[ok, 1:, 1:] @ v) / w[ok, None]
    pos = pos[np.all(np.isfinite(pos), axis=1)]
    if not len(pos):
        return np.zeros(2), v
    o = (pos.min(axis=0) + pos.max(axis=0)) / 2
    return o, v


def _ring_turning(geometry: BaseGeometry) -> tuple[float, int]:
    """(total absolute turning angle of all rings, number of vertices) of a polygonal geometry."""
    rings = shapely.get_rings(shapely.get_parts(np.asarray([geometry], dtype=object)))
    total, nv = 0.0, 0
    for r in rings:
        c = np.asarray(shapely.get_coordinates(r))[:-1]
        if len(c) < 3:
            continue
        e = np.roll(c, -1, axis=0) - c
        e2 = np.roll(e, -1, axis=0)
        ang = np.arctan2(e[:, 0] * e2[:, 1] - e[:, 1] * e2[:, 0], (e * e2).sum(axis=1))
        total += float(np.abs(ang).sum())
        nv += len(c)
    return total, nv


def _area_error(geometry: BaseGeometry, area: float, perimeter: float) -> float:
    """Bound on the rounding of a computed area (shoelace sum of n terms of size <= diameter x
    edge length)."""
    if geometry.is_empty:
        return 0.0
    x0, y0, x1, y1 = geometry.bounds
    n = int(shapely.get_num_coordinates(geometry))
    return 4.0 * (n + 4) * EPS * (float(np.hypot(x1 - x0, y1 - y0)) * perimeter + abs(area))


def _outer_margin(geometry: BaseGeometry, delta: float) -> float:
    """``area(X + delta B) - area(X) <= perimeter delta + turning delta^2 / 2`` for a polygonal X
    (the strips over its edges and the sectors at its vertices cover the added region; for a
    convex X the turning is 2 pi: perimeter delta + pi delta^2), plus the area's own rounding."""
    if geometry.is_empty:
        return 0.0
    perim = float(geometry.length)
    turning, _ = _ring_turning(geometry)
    return perim * delta + 0.5 * turning * delta * delta + _area_error(geometry, geometry.area, perim)


def _shrunk_parts(parts: NDArray, r: float) -> NDArray:
    """Convex parts (p, m, 2) shrunk so that each lies inside its part eroded by ``r``: the
    homothety about the part's vertex mean c with factor 1 - r / rho, rho the distance from c to
    the nearest edge line (the disk B(c, rho) lies in the part, so by convexity a point
    c + lam (y - c) has the disk of radius (1 - lam) rho around it inside the part).  Rounding of
    rho and of the new vertices is absorbed by a slack of 16 eps of the parts' size; parts
    thinner than that are dropped."""
    P = np.asarray(parts, dtype=float)
    c = P.mean(axis=1)
    e = np.roll(P, -1, axis=1) - P
    L = np.hypot(e[..., 0], e[..., 1])
    d = np.abs(e[..., 0] * (c[:, None, 1] - P[..., 1]) - e[..., 1] * (c[:, None, 0] - P[..., 0]))
    with np.errstate(divide="ignore", invalid="ignore"):
        dist = np.where(L > 0, d / np.where(L > 0, L, 1.0), np.inf)
    size = float(np.abs(P).max())
    rho = dist.min(axis=1) * (1 - 1e-9) - 16 * EPS * size
    r_eff = r + 16 * EPS * size
    keep = np.isfinite(rho) & (rho > r_eff)
    lam = 1.0 - r_eff / rho[keep]
    return c[keep, None, :] + lam[:, None, None] * (P[keep] - c[keep, None, :])


@dataclass(frozen=True)
class _Frame:
    """Everything the per-piece bounds need: the local motion and figure, the margin."""

    breaks: NDArray
    control: NDArray
    outer_parts: NDArray
    inner_parts: NDArray
    samples: int
    delta: float
    grid: float | None  # None: floating unions


def _piece_bounds(fr: _Frame, ctrl, a, b):
    hulls = part_hulls(ctrl, fr.outer_parts)
    g = fr.grid
    U = hulls[:, 0] if hulls.shape[1] == 1 else shapely.union_all(hulls, axis=1, grid_size=g)
    s = np.linspace(0.0, 1.0, fr.samples + 1)
    times = a[:, None] + (b - a)[:, None] * s[None, :]
    M = evaluate_segments(fr.breaks, fr.control, times.ravel())
    # each position's scale (1 for a rigid motion): the body-frame erosion r becomes r * scale
    # (the smallest singular value of the linear block; a first-row tail g, which the accepted
    # motions may carry up to the tolerance, lowers it to (sigma_min - |g| |X|) / (1 + |g| |p|))
    R = M[:, 1:, 1:]
    sigma_min, _ = singular_values_2x2(R)
    g_row = M[:, 0, 1:]
    gn = np.hypot(g_row[:, 0], g_row[:, 1])
    if np.any(gn > 0):
        x_max = float(np.abs(M[:, 1:, 0]).max()) + float(np.abs(R).max()) * float(np.abs(fr.inner_parts).max())
        x_max *= 2.0  # the denominators stay within a factor 2 of 1 for accepted matrices
        scale = (sigma_min - gn * x_max) / (1.0 + gn * float(np.abs(fr.inner_parts).max()))
    else:
        scale = sigma_min
    smin = float(scale.min()) if scale.size else 0.0
    G = _shrunk_parts(fr.inner_parts, fr.delta / smin * (1 + 1e-6)) if smin > 0 else fr.inner_parts[:0]
    n = len(a)
    if len(G) and np.all(np.isfinite(M)):
        pts = M[:, None, None, 1:, 0] + np.einsum("tij,pmj->tpmi", R, G)
        if np.any(gn > 0):  # each vertex divided by its own first entry (the map as given)
            pts = pts / (1.0 + np.einsum("tj,pmj->tpm", g_row, G))[..., None]
        polys = shapely.polygons(flush_tiny(pts.reshape(-1, G.shape[1], 2)))
        L = shapely.union_all(polys.reshape(n, -1), axis=1, grid_size=g)
    else:
        L = np.array([shapely.Polygon()] * n, dtype=object)
    e = np.maximum(shapely.area(U) - shapely.area(L), 0.0)
    return U, L, e


def _body_parts(figure: PlanarShape, body_ref: NDArray, rel_gap: float, sides: int | None) -> tuple[NDArray, NDArray]:
    """(outer, inner) convex parts of the figure in the local body frame: a circle by its
    circumscribed and its inscribed polygon (``sides`` from ``rel_gap`` by default), any other
    figure by its own convex parts for both."""
    if figure.is_circle:
        sides = circle_sides_for_gap(rel_gap) if sides is None else int(sides)
        outer = figure.convex_parts(sides=sides) - body_ref
        ring = np.asarray(circle_polygon(figure.center, figure.radius, sides, kind="inner").exterior.coords)[:-1]
        return outer, (ring - body_ref)[None]
    outer = figure.convex_parts() - body_ref
    return outer, outer


def _frame(br: NDArray, C: NDArray, first: BezierPieces, outer: NDArray, inner: NDArray, opts: SweepOptions,
           extra: float) -> _Frame:
    """The per-piece bounds' frame with its rounding margin ``delta`` (module docstring) and
    union grid, from the first pieces ``first`` of the local motion: children's control
    positions are convex combinations of their parent's (positive weights), and their weight
    ratios no larger, so the first pieces' scale bounds every piece."""
    S, max_pieces = int(opts.samples_per_piece), int(opts.max_pieces)
    cols, piece_scale = control_point_columns(first.control, outer)
    body_size = float(np.abs(outer).max())
    scale = float(piece_scale.max()) * (1 + 1e-6) + body_size
    magnitude = max(scale, float(np.abs(C[..., 1:, 0] / C[..., :1, 0]).max()), body_size, 1e-300)
    n_geoms = max_pieces * (S + 1) * max(len(outer), len(inner)) + 2
    levels = 2 * int(np.ceil(np.log2(n_geoms))) + 8
    base = rounding_margin(scale, degree=first.degree, depth=MAX_DEPTH + 2) + extra
    # a floating union's worst case (GEOS's fallbacks), from the coordinates' own magnitude (the
    # hulls lie within the first pieces' control positions; placed figures inside them)
    coords = float(np.abs(cols).max()) + body_size
    float_step = GEOS_SNAP_MAX * coords
    if levels * float_step <= FLOAT_UNION_SHARE * opts.rel_gap * body_size:
        grid, step = None, float_step
    else:
        grid = 2.0 ** (np.ceil(np.log2(magnitude)) - GRID_BITS)
        step = grid
    delta = base + levels * step
    return _Frame(br, C, np.ascontiguousarray(outer), np.ascontiguousarray(inner), S, float(delta), grid)


class _Totals(NamedTuple):
    """The two-sided bound of one refinement: areas with their margins, the relative gap and
    the part of it that the margins alone cause, and the regions."""

    lower: float
    upper: float
    gap: float
    margin_gap: float
    lower_region: BaseGeometry
    upper_region: BaseGeometry


def _totals(U: NDArray, L: NDArray, fr: _Frame) -> _Totals:
    """Union of the pieces' outer bounds ``U`` and inner bounds ``L``, with the outer margin
    (:func:`_outer_margin`) and the areas' rounding."""
    upper_region = shapely.union_all(U, grid_size=fr.grid)
    lower_region = shapely.union_all(L, grid_size=fr.grid)
    raw_upper, raw_lower = float(upper_region.area), float(lower_region.area)
    upper = raw_upper + _outer_margin(upper_region, fr.delta)
    lower = max(0.0, raw_lower - _area_error(lower_region, raw_lower, float(lower_region.length)))
    lower = min(lower, upper)
    gap = (upper - lower) / upper if upper > 0 else 0.0
    # what refinement cannot remove: the outer margin and the inner erosion (about the inner
    # region's perimeter times the erosion)
    margin_gap = ((upper - raw_upper) + float(lower_region.length) * fr.delta) / upper if upper > 0 else 0.0
    return _Totals(lower, upper, gap, margin_gap, lower_region, upper_region)


def _splits(e: NDArray, depth: NDArray, share: float, room: int) -> tuple[NDArray, NDArray] | None:
    """Which pieces to cut and into how many parts: ``(indices, ways)`` (powers of two), the
    largest excesses ``e`` first, adding at most ``room`` pieces (at least one piece cut in
    two); None when no piece can be split further.

    A piece's excess shrinks like h^2: cutting it into k parts divides its total by ~k, so
    pieces far above their ``share`` of the allowed gap are cut into up to 16 at once."""
    ratio = e / share
    ratio[np.argmax(e)] = max(ratio.max(), 2.0)
    ratio[depth >= MAX_DEPTH] = 0.0
    idx = np.flatnonzero(ratio > 1.0)
    if not len(idx):
        return None
    ways = np.minimum(16, 2 ** np.ceil(np.log2(np.maximum(ratio[idx], 2.0)))).astype(int)
    ways = np.minimum(ways, 2 ** np.maximum(MAX_DEPTH - depth[idx], 1)).astype(int)
    order = np.argsort(-e[idx])
    idx, ways = idx[order], ways[order]
    fits = np.cumsum(ways - 1) <= room
    if not fits.any():  # near the piece limit: halve the largest, as many as there is room for
        k = max(1, min(room, len(idx)))
        return idx[:k], np.full(k, 2)
    return idx[fits], ways[fits]


def _refine(fr: _Frame, pieces: BezierPieces, rel_gap: float, max_pieces: int,
            deadline: float = np.inf) -> tuple[_Totals, int, str]:
    """Cut the pieces with the largest excess ``area(U_i) - area(L_i)`` until the gap is at
    most ``rel_gap``: ``(totals, pieces, stop_reason)`` with the reason "" (converged),
    "rounding", "pieces", "depth" or "time" (``_now()`` past ``deadline`` after a round; see
    :class:`SweptArea`).  Every round's totals bound the swept area from both sides, so a
    stop at any round returns a valid bracket."""
    t0 = _now()
    U, L, e = _piece_bounds(fr, pieces.control, pieces.a, pieces.b)
    while True:
        tot = _totals(U, L, fr)
        n = len(pieces)
        if tot.gap <= rel_gap:
            return tot, n, ""
        if tot.margin_gap >= 0.9 * rel_gap:
            return tot, n, "rounding"
        if n >= max_pieces:
            return tot, n, "pieces"
        now = _now()
        if now >= deadline:
            return tot, n, "time"
        # the next round's unions cost up to about (pieces ratio)^2 times this round's
        # (overlapping figures): the round adds no more pieces than the budget left can take
        spent = max(now - t0, 1e-9)
        affordable = n * math.sqrt((deadline - now) / spent)
        room = max_pieces - n if affordable >= max_pieces else min(max_pieces - n, int(affordable) - n)
        if room < 1:
            return tot, n, "time"
        chosen = _splits(e, pieces.depth, 0.5 * rel_gap * tot.upper / n, room)
        if chosen is None:
            return tot, n, "depth"
        idx, ways = chosen
        t0 = now
        keep = np.ones(n, dtype=bool)
        keep[idx] = False
        new = BezierPieces.concat([pieces.keep(idx[ways == kk]).split(int(np.log2(kk))) for kk in np.unique(ways)])
        nU, nL, ne = _piece_bounds(fr, new.control, new.a, new.b)
        pieces = BezierPieces.concat([pieces.keep(keep), new])
        U = np.concatenate([U[keep], nU])
        L = np.concatenate([L[keep], nL])
        e = np.concatenate([e[keep], ne])


def _sweep_local(br: NDArray, C: NDArray, figure: PlanarShape, origin: NDArray, body_ref: NDArray,
                 opts: SweepOptions, extra: float, start: float) -> SweptArea:
    """The refinement of :func:`sweep_bezier` on local control matrices ``C`` (world = local +
    ``origin``, body = local + ``body_ref``); ``extra`` is added to the rounding margin."""
    ta, tb = check_t_range(opts.t_range, float(br[0]), float(br[-1]))
    outer, inner = _body_parts(figure, body_ref, opts.rel_gap, opts.sides)
    first = BezierPieces.from_segments(br, C, (ta, tb))
    first = replace(first, depth=first.depth + 2)  # the cut to the range: two de Casteljau levels
    fr = _frame(br, C, first, outer, inner, opts, extra)
    tot, n, reason = _refine(fr, first, float(opts.rel_gap), int(opts.max_pieces), start + opts.time_limit)
    shift = np.asarray(origin, dtype=float)
    to_world = lambda c: c + shift  # noqa: E731 (regions for display: rounded to world coordinates)
    return SweptArea(
        lower=tot.lower, upper=tot.upper, gap=tot.gap,
        lower_region=shapely.transform(tot.lower_region, to_world),
        upper_region=shapely.transform(tot.upper_region, to_world),
        converged=not reason, rel_gap=float(opts.rel_gap), pieces=n, samples=n * (fr.samples + 1),
        seconds=_now() - start, margin=float(fr.delta), margin_gap=float(tot.margin_gap),
        stop_reason=reason, origin=(float(shift[0]), float(shift[1])),
    )


def _check_options(opts: "SweepOptions") -> None:
    """Refuse options that cannot work, naming the argument (numbers must be numbers)."""
    rel_gap = check_number("rel_gap", opts.rel_gap)
    if not 0 < rel_gap < 1:
        raise InvalidInputError(f"rel_gap: must satisfy 0 < rel_gap < 1, got {opts.rel_gap!r}")
    check_integer("samples_per_piece", opts.samples_per_piece, low=1)
    check_integer("max_pieces", opts.max_pieces, low=1)
    if opts.sides is not None:
        check_integer("sides", opts.sides, low=3)
    if opts.t_range is not None:
        check_t_range(opts.t_range, -np.inf, np.inf)
    check_time_limit(opts.time_limit)


@dataclass(frozen=True)
class SweepOptions:
    """Options of :func:`swept_area` and :func:`sweep_bezier`, checked on construction.

    Attributes
    ----------
    rel_gap : float
        Requested relative gap (upper - lower) / upper, in (0, 1); default 0.01.
    samples_per_piece : int
        Figure positions per piece in the inner bound (plus the piece's end), >= 1; default 4.
    max_pieces : int
        Refinement limit (default 20000); ``converged`` is False when it stops the refinement.
    sides : int, optional
        Polygon sides for a circular figure (default from ``rel_gap``,
        :func:`circle_sides_for_gap`).
    t_range : (a, b), optional
        Sub-range of the motion (default: all of it): exactly two finite numbers ``a < b``
        within the motion's range.
    time_limit : float
        Time budget in seconds (default :data:`DEFAULT_TIME_LIMIT`; ``inf``: none): past it
        the refinement stops after its current round with the bracket reached so far
        (``converged`` False, ``stop_reason = "time"``).
    """

    rel_gap: float = 0.01
    samples_per_piece: int = 4
    max_pieces: int = 20000
    sides: int | None = None
    t_range: tuple[float, float] | None = None
    time_limit: float = DEFAULT_TIME_LIMIT

    def __post_init__(self) -> None:
        _check_options(self)


_OPTION_NAMES = ("samples_per_piece", "max_pieces", "sides", "t_range", "time_limit")


def _options(rel_gap: Any, options: dict[str, Any], where: str) -> SweepOptions:
    """:class:`SweepOptions` from keyword options, unknown names refused with a did-you-mean."""
    check_keywords(options, _OPTION_NAMES, where)
    return SweepOptions(rel_gap=rel_gap, **options)


def _second_order(bound: NDArray, weights: NDArray) -> float:
    """Error term of :func:`to_local` beyond the final rounding: ``(24 eps)^2 sum |terms|``,
    relative to the weight (positions are numerators over weights)."""
    w = np.abs(np.asarray(weights, dtype=float))
    with np.errstate(divide="ignore", invalid="ignore"):
        r = np.where(w > 0, bound / np.where(w > 0, w, 1.0), 0.0)
    return float((24 * EPS) ** 2 * np.max(r, initial=0.0))


def sweep_bezier(breaks: ArrayLike, control: ArrayLike, figure: PlanarShape, *,
                 rel_gap: float = 0.01, **options: Any) -> SweptArea:
    """Two-sided swept-area bound of a motion in Bezier form (functional core of
    :func:`swept_area`); weights must be positive.  The control matrices are moved to a local
    frame first (:func:`to_local`).  ``rel_gap`` and the other keyword ``options``: see
    :class:`SweepOptions`."""
    start = _now()
    opts = _options(rel_gap, options, "sweep_bezier")
    br, C = checked_segments(breaks, control, 3)
    figure = planar_figure(figure)
    return _sweep_world(br, C, figure, _reference(C, figure), opts, start)


def _sweep_world(br: NDArray, C: NDArray, figure: PlanarShape, frame: tuple[NDArray, NDArray],
                 opts: SweepOptions, start: float, *, extracted: bool = False) -> SweptArea:
    """Bezier segments in world coordinates moved to the local frame ``frame = (origin,
    body_ref)``, then refined (:func:`_sweep_local`).  ``extracted``: the segments were
    extracted from a B-spline in world coordinates, whose rounding (``eps |origin|`` per
    operation, amplified by the weight ratio) joins the margin."""
    origin, ref = frame
    check_t_range(opts.t_range, float(br[0]), float(br[-1]))
    Cl, bound = to_local(C, origin, ref)
    extra = _second_order(bound, Cl[..., 0, 0])
    if extracted:
        w = C[..., 0, 0]
        ratio = float(w.max() / w.min()) if w.size and w.min() > 0 else 1.0
        extra += float(rounding_margin(float(np.abs(origin).max()), degree=C.shape[1] - 1, depth=0)) * ratio
    return _sweep_local(br, Cl, figure, origin, ref, opts, extra, start)


def swept_area(motion: Any, figure: Any, *, rel_gap: float = 0.01, **options: Any) -> SweptArea:
    """Lower and upper bound of the area swept by ``figure`` under ``motion``.

    The motion's B-spline control matrices are moved to a local frame near the swept region
    (:func:`to_local`, exact up to one rounding) before the Bezier form is extracted, so the
    bounds are as accurate far from the origin as near it.

    Parameters
    ----------
    motion : PlanarMotion
    figure : PlanarShape, scene Shape or shapely polygon
    rel_gap : float
        Requested relative gap (upper - lower) / upper, default 0.01 (keyword only, as in
        :func:`~ratmotion.geometry.sweep3d.swept_volume`).
    **options
        ``samples_per_piece``, ``max_pieces``, ``sides``, ``t_range``, ``time_limit``: see
        :class:`SweepOptions` (an unknown name is refused, with the closest known one).
    """
    start = _now()
    opts = _options(rel_gap, options, "swept_area")
    fig = planar_figure(figure)
    motion = planar_motion(motion)
    origin, ref = _reference(np.asarray(motion.control), fig)
    Cl, bound = to_local(motion.control, origin, ref)
    extra = _second_order(bound, Cl[..., 0, 0])
    try:
        local = type(motion)(motion.degree, motion.knots, Cl)
    except RatmotionError:
        # a first row (w, g) with g != 0 (within the accepted tolerance) can make the local
        # linear block leave the equiform class: extract the Bezier form in world coordinates
        # and budget that rounding (eps |origin| per operation)
        br, C = motion.with_positive_weights().bezier_segments()
        return _sweep_world(br, C, fig, (origin, ref), opts, start, extracted=True)
    br, Cb = local.with_positive_weights().bezier_segments()
    return _sweep_local(br, Cb, fig, origin, ref, opts, extra, start)


def hull_levels(motion: Any, figure: Any, levels=(0, 1, 2), *, sides: int = 64) -> dict[int, NDArray]:
    """Hulls of the control positions after uniform subdivision, per level.

    Level L bisects every Bezier segment L times; returns {level: (n_L * p,) geometries}, the
    unions of which contain the swept area (the paper's Figure 3)."""
    fig = planar_figure(figure)
    parts = fig.convex_parts(sides=sides) if fig.is_circle else fig.convex_parts()
    _, ctrl = planar_motion(motion).with_positive_weights().bezier_segments()
    out: dict[int, NDArray] = {}
    cur, level = ctrl, 0
    for want in sorted(levels):
        while level < want:
            Lc, Rc = split_pieces(cur, 0.5)
            cur = np.stack([Lc, Rc], axis=1).reshape((2 * len(cur),) + cur.shape[1:])
            level += 1
        out[want] = part_hulls(cur, parts).ravel()
    return out
