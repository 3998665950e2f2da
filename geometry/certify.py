"""Certified collision checking of planar rational motions (Wagner 1995, eq. 11, Figure 3).

If every control weight of a rational Bezier motion piece is positive, each convex part of the
moving figure stays inside the convex hull of the part's control positions over the whole
piece.  :func:`certify_planar` subdivides the motion's Bezier segments level by level (de
Casteljau at the midpoint; two to four bisections per round while few pieces are left),
bounds every piece by these hulls, tests all hulls of a level at once against the obstacles
(k-DOP bounds of the control points first, 32 directions, in numpy: hulls are built only
where no direction separates a piece from an obstacle by the clearance; prepared
``intersects`` tests on the pairs left, then exact distances for the rest) and

* drops a piece as *certified free* when every hull is farther than the clearance plus a
  rounding margin (:func:`ratmotion.geometry.hulls.rounding_margin`) from every obstacle;
* tests the real figure at sample times of the remaining pieces for a *witness* (an exact
  shapely intersection test, or a distance test against exact circles and for clearances),
  from the second subdivision level on (:data:`WITNESS_FROM`; the segments are bisected
  :data:`INITIAL_ROUNDS` times before the first level);
* stops with ``collision`` once the certified prefix [t_start, t_free] reaches within
  ``tolerance * range`` of the earliest witness t_hit, with ``free`` when no piece is left,
  and with ``undecided`` at the depth or piece limit or past the time budget ``time_limit``
  (with the prefix certified so far; at the limits: a grazing contact below resolution, or
  a witness whose first contact could not be located within the tolerance before the limit:
  then ``min_distance`` is 0).

The clearance bound of a ``free`` certificate (``min_distance``) is the exact smallest distance
from the certified pieces' hulls to the obstacles (minus offsets and margins), which every
position of the figure exceeds: the k-DOP separations order the candidate pairs and hulls are
built, in a branch and bound, only for the few that can still be nearest.  Candidates are the
pairs within a wide probe of the first level (:data:`FIRST_PROBE`; all pairs when few), within
:data:`DEEP_PROBE` on deeper levels; a search with a growing radius runs only when no
candidate is found.

Touching counts as collision.  With ``clearance = D`` every obstacle is grown by D exactly
(the Minkowski sum with a disk, through ``distance <= radius + D``), so ``collision`` then
means "closer than or exactly D" and ``free`` proves a clearance above D.

:func:`certify_bezier` is the functional core on Bezier segments (breaks, control) and a
prepared :class:`~ratmotion.geometry.figures.ObstacleSet`; it certifies any sub-range, for
callers (like a planner's motion validator) that check many short motions.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from time import perf_counter
from typing import Any, Iterable, NamedTuple

import numpy as np
import shapely
from numpy.typing import ArrayLike, NDArray

from ratmotion.geometry.figures import ObstacleSet, PlanarShape, place_shape, singular_values_2x2
from ratmotion.geometry.hulls import columns_to_sets, control_point_columns, evaluate_segments, hulls_of, rounding_margin
from ratmotion.geometry.inputs import (check_keywords, check_number, check_t_range, check_time_limit, planar_figure,
                                       planar_motion, planar_obstacles)
from ratmotion.geometry.pieces import BezierPieces, check_subdivision_options, checked_segments
from ratmotion.errors import InvalidInputError
from ratmotion.motions.rational import sorted_unique
from ratmotion.motions.tolerances import EPS

__all__ = [
    "CheckStats",
    "Certificate",
    "certify_planar",
    "certify_bezier",
    "figure_hits",
    "VERDICTS",
    "DEFAULT_TIME_LIMIT",
]

#: Default time budget of :func:`certify_planar` in seconds: past it the check stops with
#: ``undecided`` and the certified-free prefix proved so far.
DEFAULT_TIME_LIMIT = 30.0

#: The clock of the time budget (seconds); tests replace it by a deterministic one.
_now = perf_counter

VERDICTS = ("free", "collision", "undecided")
#: A hull whose box meets more obstacle boxes than this is subdivided before exact tests
#: (on the first ``DEFER_DEPTH`` levels only, so that dense clusters cannot multiply pieces).
DEFER_OVER = 24
DEFER_DEPTH = 6
#: Bisections of every Bezier segment before the first level: the whole segments' hulls are
#: rarely decisive, and numpy's per-call cost barely grows with the number of pieces
#: (on the benchmark one round makes the check about 1.7-1.9x faster among 1000 obstacles,
#: free or near contact, and costs about a fifth more among 10 obstacles).
INITIAL_ROUNDS = 1
#: Subdivision depth from which the real figure is tested for witnesses: the first level's
#: pieces (half segments) rarely touch an obstacle at their sample times even in colliding
#: scenes, and the test costs a fixed overhead per level (0.3 ms of 1.5 ms near contact).
WITNESS_FROM = 2
#: Sample times at most per level for witness tests (the earliest ones; later pieces are
#: tested on later levels if still alive): grazing slides keep thousands of pieces alive.
WITNESS_MAX = 1024
#: Sample times at most for the smallest distance reported with an ``undecided`` verdict.
UNDECIDED_SAMPLES = 2048
#: Set-obstacle pairs up to which the clearance bound takes all pairs as candidates at once: on
#: the first level (instead of the wide probe) and in the far search (instead of pairs within a
#: growing radius; measured: 10 obstacles 0.67 vs 0.84 ms, 100: 1.07 vs 0.81).
ALL_PAIRS_UP_TO = 512
#: Probes of the clearance bound, as fractions of the figure's diameter: obstacles this much
#: beyond the clearance are kept as candidates on the first level (FIRST_PROBE) and on the
#: deeper levels (DEEP_PROBE); a farther search runs only when none is found.
FIRST_PROBE = 0.25
DEEP_PROBE = 0.05
#: Sample times per round for the upper bound of a refined clearance (``clearance_gap``).
REFINE_SAMPLES = 64
#: Smaller clearance gaps are taken as this one: below it the hulls' rounding margins decide,
#: and the refinement would only run to the depth limit (measured: 1e-12 took 1.4 s on the
#: ring scene against 0.02 s for 1e-10, for the same bound to 6 digits).
MIN_CLEARANCE_GAP = 1e-10
#: Candidate pairs above which a prepared ``intersects`` query runs before exact distances.
INTERSECTS_OVER = 32


@dataclass(frozen=True)
class CheckStats:
    """Work done by a certified check.

    ``hull_tests``: hulls built and tested against the obstacle tree; ``subdivisions``: pieces
    split in two; ``max_depth``: deepest subdivision level reached.
    """

    hull_tests: int = 0
    subdivisions: int = 0
    max_depth: int = 0

    def as_dict(self) -> dict[str, int]:
        return {"hull_tests": self.hull_tests, "subdivisions": self.subdivisions, "max_depth": self.max_depth}


@dataclass(frozen=True)
class Certificate:
    """Result of a certified check (a frozen value with an explicit third state).

    Attributes
    ----------
    verdict : {"free", "collision", "undecided"}
    t_free : float or None
        End of the certified-free prefix [t_start, t_free]: ``t_end`` when free; None when no
        prefix is certified (the figure collides at, or within the tolerance of, the start).
    t_hit : float or None
        Witness time of a collision (the figure at t_hit touches ``obstacle``), else None.
    obstacle : int or None
        0-based index of the obstacle hit at t_hit, else None.
    min_distance : float
        A **lower bound** of the true minimum figure-obstacle distance over the motion, not
        the distance itself (also available as :attr:`distance_lower_bound`).  Free: the
        certified lower bound on the clearance (inf without obstacles); collision: 0 (also
        when the check was asked for a clearance D > 0 and the figure only comes within D: see
        ``ratmotion check --clearance``, which brackets the true minimum); undecided: the
        smallest figure-obstacle distance seen at the sample times (0 when a touching
        position was found but its first contact was not located within the tolerance
        before the depth or piece limit).
    stats : CheckStats
    seconds : float
        Time spent in the check.
    t_range : (float, float)
        The parameter range checked.
    """

    verdict: str
    t_free: float | None
    t_hit: float | None
    obstacle: int | None
    min_distance: float
    stats: CheckStats
    seconds: float
    t_range: tuple[float, float]

    @property
    def distance_lower_bound(self) -> float:
        """``min_distance`` by a name that says what it is: a lower bound of the true minimum
        distance (certified when the verdict is free)."""
        return self.min_distance

    def as_dict(self) -> dict[str, Any]:
        """JSON-friendly form (an infinite ``min_distance`` becomes None)."""
        md = self.min_distance
        return {
            "verdict": self.verdict,
            "t_free": self.t_free,
            "t_hit": self.t_hit,
            "obstacle": self.obstacle,
            "min_distance": float(md) if np.isfinite(md) else None,
            "stats": self.stats.as_dict(),
            "seconds": self.seconds,
        }


# ---- distance and witness tests ---------------------------------------------------------------
def _blocked(
    obs: ObstacleSet, cols: NDArray, off: NDArray, clearance: float, margin: NDArray, probe: float,
    defer_over: int | None = None,
) -> tuple[NDArray, tuple[NDArray, NDArray, NDArray], tuple[NDArray, NDArray]]:
    """Hull tests of one level, on point sets in column layout (K, N, 2) (see
    :func:`~ratmotion.geometry.hulls.control_point_columns`) whose convex hulls bound the
    figure.

    A k-DOP test first (support values along 32 directions, :meth:`ObstacleSet.dop_pairs`):
    a pair separated along one of them by more than the clearance plus offsets is certified
    without building the hull, and the separation is its lower bound.  Hulls are built (one
    vectorized call) only for the sets with pairs left.

    Returns ``(blocked, near, exact)``: ``blocked[i]`` where hull i (grown by ``off_i``) is
    within ``clearance + margin_i`` of some obstacle (not certified disjoint); ``near =
    (i, j, bound)`` the pairs certified by their k-DOP separation whose bound on the
    distance minus ``off_i + margin_i`` is below ``clearance + probe``; ``exact = (i, d)`` the
    pairs whose distance minus the offsets was computed exactly.  Every other pair is farther
    than ``clearance + probe`` plus the offsets (the query radius bounds the distance of
    every obstacle it does not return).  With ``defer_over``, a set whose box meets more than
    that many obstacle boxes is reported blocked without exact tests (it will be subdivided
    anyway; exact tests on large hulls in dense fields cost more than on their pieces).
    """
    n = cols.shape[1]
    blocked = np.zeros(n, dtype=bool)
    e_i, e_f = np.zeros(0, dtype=np.intp), np.zeros(0)
    near = (e_i, e_i, e_f)
    exact = (e_i, e_f)
    if len(obs) == 0 or n == 0:
        return blocked, near, exact
    q = off + margin + (clearance + obs.max_radius + probe)
    # k-DOP separations bound every hull-core distance from below: pairs beyond q are left out,
    # pairs separated by more than the clearance plus offsets are certified without a hull
    i, j, gap = obs.dop_pairs(cols, q)
    if i.size:
        adj = gap - obs.radii[j] - off[i] - margin[i]
        sep = adj > clearance
        close = sep & (adj < clearance + probe)
        near = (i[close], j[close], adj[close])
        i, j = i[~sep], j[~sep]
    if i.size and defer_over is not None:
        many = np.bincount(i, minlength=n) > defer_over
        if many.any():
            blocked[many] = True
            rest = ~many[i]
            i, j = i[rest], j[rest]
    if i.size:
        cand = sorted_unique(i)
        hulls = np.full(n, None, dtype=object)
        hulls[cand] = hulls_of(columns_to_sets(cols[:, cand]))
        if i.size > INTERSECTS_OVER:
            # a hull meeting an obstacle's core is blocked whatever the offsets: one prepared
            # 'intersects' query settles those, distances are computed for the others only
            # (for few pairs the distances alone are cheaper: 0 for a hull meeting a core)
            shapely.prepare(hulls[cand])
            blocked[i[shapely.intersects(hulls[i], obs.cores[j])]] = True
            rest = ~blocked[i]
            i, j = i[rest], j[rest]
        if i.size:
            d = shapely.distance(hulls[i], obs.cores[j]) - obs.radii[j] - off[i] - margin[i]
            blocked[i[d <= clearance]] = True
            exact = (i, d)
    return blocked, near, exact


def _clearance_from_pairs(obs: ObstacleSet, points: NDArray, j: NDArray, off: NDArray, bound: NDArray,
                          best: float, sets: NDArray | None = None) -> float:
    """``min(best, min over pairs of distance(hull(set_p), core_j) - radius_j - off_p)``
    for pairs with lower bounds ``bound``: exact in increasing order of the bound, in growing
    chunks, until the next bound reaches the best value (branch and bound).

    ``points`` (K, S, 2) are point sets in column layout; pair p uses set ``sets[p]`` (set p
    when ``sets`` is None).  Each set's hull is built once, when a chunk first needs it."""
    order = np.argsort(bound, kind="stable")
    sets = np.arange(len(j)) if sets is None else sets
    hulls = np.empty(points.shape[1], dtype=object)
    built = np.zeros(points.shape[1], dtype=bool)
    c0, size = 0, 4
    while c0 < len(order) and bound[order[c0]] < best:
        c = order[c0 : c0 + size]
        s = sets[c]
        new = s[~built[s]]
        if new.size:
            if new.size > 16:  # a set repeated in a small chunk is only built twice
                new = sorted_unique(new)
            hulls[new] = hulls_of(columns_to_sets(points[:, new]))
            built[new] = True
        d = shapely.distance(hulls[s], obs.cores[j[c]]) - obs.radii[j[c]] - off[c]
        best = min(best, float(d.min()))
        c0 += size
        size *= 4
    return best


def _clearance_sets(obs: ObstacleSet, cols: NDArray, off: NDArray, start: float) -> float:
    """``min`` over point sets i (column layout (K, N, 2)) and obstacles j of
    ``distance(hull_i, core_j) - radius_j - off_i``, exactly, when no core is within ``start``
    of any set.

    Branch and bound with k-DOP lower bounds (:func:`_clearance_from_pairs`, hulls built only
    for the closest few pairs): up to :data:`ALL_PAIRS_UP_TO` pairs all at once; more within a
    query radius R
    (:meth:`ObstacleSet.dop_pairs`), every pair left out being farther than
    ``R - max radius - max offset``; R starts at four times ``start`` and grows fourfold while no
    pair is found, or to the best value found when that is not yet proven smallest."""
    n = cols.shape[1]
    if len(obs) == 0 or n == 0:
        return np.inf
    if n * len(obs) <= ALL_PAIRS_UP_TO:  # few pairs: all of them at once
        i, j, gap = obs.dop_pairs(cols, np.inf)
        return _clearance_from_pairs(obs, cols, j, off[i], gap - obs.radii[j] - off[i], np.inf, i)
    x, y = cols[..., 0], cols[..., 1]
    b = obs.total_bounds
    extent = float(np.hypot(max(x.max(), b[2]) - min(x.min(), b[0]), max(y.max(), b[3]) - min(y.min(), b[1])))
    slack = obs.max_radius + float(np.max(off, initial=0.0))
    R = max(4.0 * start, 1e-9 * max(extent, 1e-300))
    while True:
        i, j, gap = obs.dop_pairs(cols, R)
        if i.size:
            best = _clearance_from_pairs(obs, cols, j, off[i], gap - obs.radii[j] - off[i], np.inf, i)
            if best <= R - slack:
                return best
            R = best + slack + 1e-12 * extent  # every pair closer than best is now returned
        elif R > 4.0 * extent:
            return np.inf
        else:
            R *= 4.0


def _clearance_nearest(obs: ObstacleSet, geoms: NDArray, off: NDArray) -> float:
    """``min`` over geometries i and obstacles j of ``distance(g_i, core_j) - radius_j - off_i``,
    exactly, from the STRtree's nearest-neighbour search (for the rare undecided verdict:
    GEOS's search measures many candidates, about 36 us per hull among 1000 obstacles).

    The nearest core of each geometry (distance ``dc_i``) settles polygon obstacles; an
    obstacle of radius r can only be nearer if its core lies within ``dc_i + max_radius``
    (``d - r < dc_i`` needs ``d < dc_i + r``), so those cores are measured too."""
    if len(obs) == 0 or len(geoms) == 0:
        return np.inf
    i, j = obs.tree.query_nearest(geoms)
    dc = np.full(len(geoms), np.inf)
    np.minimum.at(dc, i, shapely.distance(geoms[i], obs.cores[j]))
    if obs.max_radius > 0:
        i, j = obs.tree.query(geoms, predicate="dwithin", distance=dc + obs.max_radius)
    d = shapely.distance(geoms[i], obs.cores[j]) - obs.radii[j] - off[i]
    return float(d.min())


def figure_hits(
    figure: PlanarShape, obstacles: ObstacleSet, matrices: ArrayLike, clearance: float = 0.0
) -> tuple[NDArray, NDArray]:
    """Exact witness test of the real figure at positions ``matrices`` (T, 3, 3) (normalized).

    Returns ``(hit (T,), obstacle (T,))``: whether the figure touches an obstacle grown by
    ``clearance`` and the smallest such obstacle index (-1 where none).  Polygon against
    polygon without clearance uses shapely's exact ``intersects`` predicate; circles and
    clearances use ``distance <= radius + clearance`` (touching counts).
    """
    geoms, rad = place_shape(figure, matrices)
    T = len(geoms)
    ob = np.full(T, -1, dtype=np.int64)
    if len(obstacles) == 0 or T == 0:
        return np.zeros(T, dtype=bool), ob
    q = rad + clearance + obstacles.max_radius
    if np.all(q == 0):
        i, j = obstacles.tree.query(geoms, predicate="intersects")
        hitp = np.ones(i.shape, dtype=bool)
    else:
        i, j = obstacles.tree.query(geoms, predicate="dwithin", distance=q)
        off = rad[i] + clearance + obstacles.radii[j]
        hitp = shapely.distance(geoms[i], obstacles.cores[j]) <= off
        zero = off == 0
        if zero.any():
            hitp[zero] = shapely.intersects(geoms[i[zero]], obstacles.cores[j[zero]])
    big = np.iinfo(np.int64).max
    best = np.full(T, big, dtype=np.int64)
    np.minimum.at(best, i[hitp], j[hitp])
    hit = best < big
    ob[hit] = best[hit]
    return hit, ob


# ---- the certified check ----------------------------------------------------------------------
def _check_options(tolerance: float, clearance: float, max_depth: int, max_pieces: int) -> None:
    check_subdivision_options(tolerance, clearance, max_depth)
    if isinstance(max_pieces, bool) or not isinstance(max_pieces, (int, np.integer)) or max_pieces < 1:
        raise InvalidInputError(f"max_pieces: must be an integer >= 1, got {max_pieces!r}")


def _circle_offsets(figure: PlanarShape, ctrl: NDArray) -> NDArray:
    """Radius bound of a moving circle per piece, for the control matrices as given.

    Each control position ``E_j`` maps the disc of centre c and radius r into the disc of
    centre ``X_j = E_j c / (E_j c)_0`` and radius ``R_j = r (sigma_j + |g_j| |X_j|) / (d_j - |g_j| r)``
    (``L_j`` the linear block with largest singular value ``sigma_j``, ``g_j`` the first row's
    tail, ``d_j = (E_j c)_0``: from ``E_j (1, c + u) = (d_j + g_j u, n_j + L_j u)``).  A point of
    the circle at time t is a convex combination (weights ``B_j(t) (E_j p)_0 > 0``) of its own
    control positions, so it lies within ``max_j R_j`` of the hull of the ``X_j``.  For an exact
    rotation-scaling ``sigma_j = sqrt(b^2 + c^2)`` and ``g_j = 0``: ``R_j = r sqrt(b^2 + c^2) / w``.
    """
    if not figure.is_circle:
        return np.zeros(ctrl.shape[0])
    L = ctrl[:, :, 1:, 1:]
    _, sigma = singular_values_2x2(L)
    g = ctrl[:, :, 0, 1:]
    c = np.asarray(figure.center, dtype=float)
    d = ctrl[:, :, 0, 0] + g @ c
    X = (ctrl[:, :, 1:, 0] + L @ c) / d[..., None]
    gn = np.hypot(g[..., 0], g[..., 1])
    # (minus what rounding of d and of |g| r can take off)
    den = d - gn * figure.radius - 8 * EPS * (np.abs(ctrl[:, :, 0, 0]) + gn * (np.hypot(*c) + figure.radius))
    if not den.min(initial=np.inf) > 0:
        raise InvalidInputError(
            "motion: a control position's weight is not positive over the circle body (the first "
            "row of a control matrix is too far from (w, 0, 0) for the body's size)"
        )
    R = figure.radius * (sigma + gn * np.hypot(X[..., 0], X[..., 1])) / den
    return R.max(axis=1) * (1.0 + 64 * EPS)




class _Problem(NamedTuple):
    """What every level of one check shares: the motion's Bezier segments (for witnesses),
    the figure and its convex parts, the obstacles and the options."""

    br: NDArray
    C: NDArray
    figure: PlanarShape
    parts: NDArray  # (p, m, 2)
    obstacles: ObstacleSet
    tolerance: float
    clearance: float
    max_depth: int
    max_pieces: int
    span: float  # length of the checked range
    deadline: float = math.inf  # the time budget's end, on the clock ``_now``


class _LevelTest(NamedTuple):
    """The hull tests of one level's pieces (:func:`_test_level`)."""

    points: NDArray  # point sets, column layout (K, n p, 2)
    blocked: NDArray  # (n,) pieces not certified free
    circle: NDArray  # (n,) circle offset per piece
    margin: NDArray  # (n,) rounding margin per piece
    off_h: NDArray  # (n p,) circle offset per set
    margin_h: NDArray  # (n p,) rounding margin per set
    near: tuple[NDArray, NDArray, NDArray]  # see _blocked
    exact: tuple[NDArray, NDArray]


def _test_level(pb: _Problem, pieces: BezierPieces, probe: float, defer: int | None,
                exact_rows: bool | None, depth: int) -> _LevelTest:
    """Hull tests of the pieces of one level (all ``depth`` levels deep): the control-position
    hulls of every convex part (eq. 11), grown by the circle offset and the rounding margin
    (:func:`~ratmotion.motions.tolerances.rounding_margin`), against the obstacles grown by
    the clearance (:func:`_blocked`).  ``exact_rows``: see
    :func:`~ratmotion.geometry.hulls.control_point_columns`."""
    n, p = len(pieces), pb.parts.shape[0]
    points, scale = control_point_columns(pieces.control, pb.parts, children_of_checked=exact_rows)
    margin = rounding_margin(scale, pb.figure.diameter, pb.obstacles.max_abs, degree=pieces.degree, depth=depth)
    rf = _circle_offsets(pb.figure, pieces.control)
    off_h = np.repeat(rf, p) if p > 1 else rf
    margin_h = np.repeat(margin, p) if p > 1 else margin
    blocked, near, exact = _blocked(pb.obstacles, points, off_h, pb.clearance, margin_h, probe, defer)
    if p > 1:
        blocked = blocked.reshape(n, p).any(axis=1)
    return _LevelTest(points, blocked, rf, margin, off_h, margin_h, near, exact)


class _Certified(NamedTuple):
    """What the clearance bound keeps of one level's certified pieces (the pieces themselves
    only for a refinement)."""

    points: NDArray  # the level's point sets, column layout (K, N, 2)
    clear: NDArray  # (n,) the level's certified pieces
    offsets: NDArray  # (n,) circle offset plus rounding margin per piece
    pieces: BezierPieces | None = None


class _ClearanceBound:
    """The clearance bound of a free certificate, accumulated over the levels of the check.

    Every certified piece's hulls (grown by its offsets) are farther than the clearance from
    every obstacle, and together they contain every position of the figure (eq. 11), so the
    smallest hull-obstacle distance minus the offsets bounds the clearance from below.
    :meth:`add` keeps, per level, the certified pieces' point sets and offsets, the smallest
    exact distance that :func:`_blocked` computed for them, and the k-DOP pairs within the
    level's probe with their lower bounds; :meth:`bound` then settles the nearest pairs
    exactly (branch and bound, :func:`_clearance_from_pairs`) and searches farther
    (:func:`_clearance_sets`) only when nothing lies within the probes.
    """

    def __init__(self, parts: int, keep_pieces: bool) -> None:
        self.parts = parts
        self.keep_pieces = keep_pieces
        self.levels: list[_Certified] = []
        self.reach = np.inf  # the smallest probe of a level that certified pieces
        self.best_exact = np.inf  # smallest exact distance of a certified set (minus offsets)
        # pairs of certified sets within the probe: the point sets of each level that has
        # some, each pair's set as an index into their concatenation (count sets so far),
        # its obstacle, offset and k-DOP bound
        self.near_points: list[NDArray] = []
        self.near_sets: list[NDArray] = []
        self.near_count = 0
        self.near_j: list[NDArray] = []
        self.near_off: list[NDArray] = []
        self.near_bound: list[NDArray] = []

    def add(self, level: _LevelTest, pieces: BezierPieces, probe: float) -> None:
        """Keep what the bound needs of the pieces of ``level`` certified free (tested with
        ``probe``)."""
        clear = ~level.blocked
        if not clear.any():
            return
        p = self.parts
        kept = pieces.keep(clear) if self.keep_pieces else None
        self.levels.append(_Certified(level.points, clear, level.circle + level.margin, kept))
        self.reach = min(self.reach, probe)
        ex_i, ex_d = level.exact
        ok = clear[ex_i // p]
        if ok.any():
            self.best_exact = min(self.best_exact, float(ex_d[ok].min()))
        nr_i, nr_j, nr_b = level.near
        ok = clear[nr_i // p]
        if ok.any():
            self.near_points.append(level.points)
            self.near_sets.append(nr_i[ok] + self.near_count)
            self.near_count += level.points.shape[1]
            self.near_j.append(nr_j[ok])
            self.near_off.append(level.off_h[nr_i[ok]] + level.margin_h[nr_i[ok]])
            self.near_bound.append(nr_b[ok])

    def bound(self, obstacles: ObstacleSet, clearance: float) -> float:
        """The certified lower bound of the clearance (never below ``clearance``; inf when no
        piece was certified)."""
        if not self.levels:
            return np.inf
        md = self.best_exact
        if self.near_j:
            pts = self.near_points[0] if len(self.near_points) == 1 else np.concatenate(self.near_points, axis=1)
            md = _clearance_from_pairs(obstacles, pts, np.concatenate(self.near_j), np.concatenate(self.near_off),
                                       np.concatenate(self.near_bound), md, np.concatenate(self.near_sets))
        if not md < clearance + self.reach:  # nothing within the probes: the nearest obstacles
            p = self.parts
            pts = np.concatenate([lv.points[:, np.repeat(lv.clear, p)] for lv in self.levels], axis=1)
            off = np.concatenate([np.repeat(lv.offsets[lv.clear], p) for lv in self.levels])
            md = _clearance_sets(obstacles, pts, off, clearance + self.reach)
        return max(md, clearance)

    def pieces(self) -> BezierPieces:
        """The certified pieces of every level (kept with ``keep_pieces``), covering the range."""
        return BezierPieces.concat([lv.pieces for lv in self.levels])


def _upper_clearance(figure: PlanarShape, obstacles: ObstacleSet, br: NDArray, C: NDArray, ts: NDArray,
                     below: float) -> float:
    """The smallest distance of the real figure at times ``ts`` to the obstacles if below
    ``below`` (else ``below``): an upper bound on the clearance of the motion."""
    geoms, rad = place_shape(figure, evaluate_segments(br, C, ts))
    if not math.isfinite(below):
        return min(below, _clearance_nearest(obstacles, geoms, rad))
    i, j = obstacles.tree.query(geoms, predicate="dwithin", distance=below + rad + obstacles.max_radius)
    if i.size == 0:
        return below
    return min(below, float((shapely.distance(geoms[i], obstacles.cores[j]) - obstacles.radii[j] - rad[i]).min()))


def _refine_clearance(
    br: NDArray, C: NDArray, figure: PlanarShape, obstacles: ObstacleSet, pieces: BezierPieces,
    bound: float, gap: float, t_range: tuple[float, float], *, max_depth: int, max_pieces: int,
    deadline: float = math.inf,
) -> float:
    """A certified clearance bound of a free motion within ``gap`` of an upper bound U.

    ``pieces`` are the certified pieces, which cover the range, and ``bound`` their certified
    clearance bound.  U is the smallest distance of the real figure at sample times (evenly
    spaced, then the pieces' midpoints): every position is at least the true clearance away,
    so U bounds it from above.  With ``tau = (1 - gap) U``, the pieces whose hulls come within
    ``tau`` of an obstacle (the hull tests of the check, with ``tau`` as the clearance) are
    bisected and tested again; a piece whose hulls stay beyond ``tau`` is done (every position
    of it is farther), and a child's hulls lie inside its parent's, so each piece keeps the
    larger of its own and its parent's bound.  When no piece is left within ``tau``, the bound
    is ``tau``; at the depth or piece limit, the smallest bound of the pieces left.  Never
    below ``bound``.
    """
    gap = max(gap, MIN_CLEARANCE_GAP)
    parts = figure.convex_parts()
    p = parts.shape[0]
    lb = np.full(len(pieces), bound)  # a certified lower bound of each piece's clearance
    U = _upper_clearance(figure, obstacles, br, C, np.linspace(*t_range, REFINE_SAMPLES), np.inf)
    while True:
        tau = (1.0 - gap) * U
        if not bound < tau:
            return bound
        n = len(pieces)
        cols, scale = control_point_columns(pieces.control, parts)
        margin = rounding_margin(scale, figure.diameter, obstacles.max_abs, degree=pieces.degree, depth=pieces.depth)
        if tau - bound <= 2.0 * float(margin.max()):  # a gap below the rounding margin: no better bound
            return max(bound, min(tau, float(lb.min())))
        rf = _circle_offsets(figure, pieces.control)
        sets_in, _, (ex_i, ex_d) = _blocked(obstacles, cols, np.repeat(rf, p), tau, np.repeat(margin, p), 0.0)
        # each piece's own hull bound: its smallest exact distance; sets beyond tau do not lower
        # it.  A set within tau without an exact distance met a core (``_blocked`` then drops all
        # of that set's pairs): its own bound is -inf, and the parent's bound stands
        mins = np.full(n * p, np.inf)
        np.minimum.at(mins, ex_i, ex_d)
        own = np.where(sets_in & ~(mins <= tau), -np.inf, mins).reshape(n, p).min(axis=1)
        keep = sets_in.reshape(n, p).any(axis=1)  # pieces within tau
        if not keep.any():
            return max(bound, tau)
        lb = np.maximum(lb[keep], own[keep])
        pieces = pieces.keep(keep)
        if int(pieces.depth.max()) >= max_depth or 2 * len(pieces) > max_pieces or _now() >= deadline:
            return max(bound, min(tau, float(lb.min())))
        mid = 0.5 * (pieces.a + pieces.b)
        order = np.argsort(own[keep], kind="stable")[:REFINE_SAMPLES]  # the nearest pieces' midpoints
        U = _upper_clearance(figure, obstacles, br, C, np.sort(mid[order]), U)
        pieces = pieces.split(1)
        lb = np.repeat(lb, 2)


# ---- the verdict loop -------------------------------------------------------------------------
class _LoopEnd(NamedTuple):
    """How the verdict loop stopped: ``stop`` ("free", "collision" or "undecided"), the pieces
    left, the earliest witness (``t_w`` inf and ``ob_w`` -1 when none) and the work done."""

    stop: str
    pieces: BezierPieces
    t_w: float
    ob_w: int
    stats: CheckStats


def _rounds(n: int, depth: int, max_depth: int, max_pieces: int) -> int:
    """Bisections of the next round for n pieces left: two to four while few are left (saving
    per-level overhead), within the depth and piece limits."""
    rounds = 4 if n <= 4 else (3 if n <= 16 else (2 if n <= 64 else 1))
    while rounds > 1 and (depth + rounds > max_depth or (2**rounds) * n > max_pieces):
        rounds -= 1
    return rounds


def _earliest_witness(pb: _Problem, pieces: BezierPieces, t_w: float, ob_w: int) -> tuple[float, int]:
    """The earliest witness: the real figure tested at the pieces' ends and midpoints up to
    ``t_w`` (the earliest :data:`WITNESS_MAX` of them: they decide the first contact), kept
    when earlier than the witness ``(t_w, ob_w)`` found so far."""
    ts = pieces.sample_times()
    ts = ts[ts <= t_w][:WITNESS_MAX]
    if ts.size:
        hit, ob = figure_hits(pb.figure, pb.obstacles, evaluate_segments(pb.br, pb.C, ts), pb.clearance)
        if hit.any():
            first = int(np.flatnonzero(hit)[0])  # ts sorted: earliest hit
            if ts[first] < t_w:
                return float(ts[first]), int(ob[first])
    return t_w, ob_w


def _verdict_loop(pb: _Problem, pieces: BezierPieces, bound: _ClearanceBound | None) -> _LoopEnd:
    """Subdivide level by level until no piece is left (free), the certified prefix reaches
    within ``tolerance * span`` of the earliest witness (collision), or the depth or piece
    limit stops (undecided); ``bound`` (when given) accumulates the certified pieces."""
    r0 = min(INITIAL_ROUNDS, pb.max_depth)  # bisect the segments before the first level
    if r0:
        pieces = pieces.split(r0)
    p = pb.parts.shape[0]
    # pairs within the probe (beyond the clearance) are kept as candidates for the clearance
    # bound (a verdict alone needs none): far on the first level, whose few large pieces
    # usually all end there (free space), so that one query finds the nearest obstacles; near
    # on the deeper levels, which can hold thousands of pieces
    probe = FIRST_PROBE * pb.figure.diameter if bound is not None else 0.0
    probe_deep = DEEP_PROBE * pb.figure.diameter if bound is not None else 0.0
    if bound is not None and len(pieces) * p * len(pb.obstacles) <= ALL_PAIRS_UP_TO:
        probe = np.inf  # few pairs: all of them are candidates, no far search
    hull_tests = 0
    subdivisions = (len(pieces) // 2**r0) * (2**r0 - 1)
    depth = r0
    t_w, ob_w = np.inf, -1
    exact_rows = None  # checked on the first level, then known for every child
    while True:
        n = len(pieces)
        defer = DEFER_OVER if (depth < min(pb.max_depth, DEFER_DEPTH) and 16 * n <= pb.max_pieces) else None
        level = _test_level(pb, pieces, probe, defer, exact_rows, depth)
        if exact_rows is None:
            exact_rows = not pb.C[:, :, 0, 1:].any()
        hull_tests += n * p
        if bound is not None:
            bound.add(level, pieces, probe)
        pieces = pieces.keep(level.blocked)
        stop = ""
        if len(pieces) == 0 and not math.isfinite(t_w):
            stop = "free"
        else:
            last = depth >= pb.max_depth or 2 * len(pieces) > pb.max_pieces  # the loop stops after this level
            if len(pieces) and (depth >= WITNESS_FROM or last):
                t_w, ob_w = _earliest_witness(pb, pieces, t_w, ob_w)
            if np.isfinite(t_w):
                pieces = pieces.keep(pieces.a <= t_w)
                a_min = float(pieces.a.min()) if len(pieces) else t_w
                if t_w - a_min <= pb.tolerance * pb.span:
                    stop = "collision"
            if not stop and (depth >= pb.max_depth or 2 * len(pieces) > pb.max_pieces
                             or _now() >= pb.deadline):
                # a witness whose first contact is not located within the tolerance is not a
                # "collision" result (t_hit - t_free <= tolerance * range is part of that verdict);
                # past the time budget the prefix certified so far is reported
                stop = "undecided"
        if stop:
            stats = CheckStats(hull_tests=hull_tests, subdivisions=subdivisions, max_depth=depth)
            return _LoopEnd(stop, pieces, t_w, ob_w, stats)
        rounds = _rounds(len(pieces), depth, pb.max_depth, pb.max_pieces)
        subdivisions += len(pieces) * (2**rounds - 1)
        probe = probe_deep
        pieces = pieces.split(rounds)
        depth += rounds


def _free_clearance(pb: _Problem, bound: _ClearanceBound | None, clearance_gap: float | None,
                    t_range: tuple[float, float]) -> float:
    """``min_distance`` of a free certificate: inf without obstacles, the clearance itself
    without a bound, else the accumulated bound, refined to ``clearance_gap`` when given."""
    if len(pb.obstacles) == 0:
        return np.inf
    if bound is None:
        return float(pb.clearance)
    md = bound.bound(pb.obstacles, pb.clearance)
    if clearance_gap is not None and bound.levels and math.isfinite(md):
        md = _refine_clearance(pb.br, pb.C, pb.figure, pb.obstacles, bound.pieces(), md, clearance_gap, t_range,
                               max_depth=pb.max_depth, max_pieces=pb.max_pieces, deadline=pb.deadline)
    return md


def _open_certificate(pb: _Problem, end: _LoopEnd, t_range: tuple[float, float], start: float) -> Certificate:
    """The certificate of a check that stopped with pieces left: collision (a witness within
    the tolerance of the certified prefix) or undecided (with the smallest distance seen at
    the sample times of at most :data:`UNDECIDED_SAMPLES` of the pieces left, 0 when a
    witness was found)."""
    ta, tb = t_range
    a, t_w = end.pieces.a, end.t_w
    a_min = float(a.min()) if len(a) else (t_w if np.isfinite(t_w) else tb)
    t_free = a_min if a_min > ta else None
    if end.stop == "collision":
        t_free = min(t_free, t_w) if t_free is not None else None
        return Certificate("collision", t_free, t_w, end.ob_w, 0.0, end.stats, _now() - start, t_range)
    if np.isfinite(t_w):  # a witness was found: the smallest distance seen is 0
        md = 0.0
    else:
        ts = end.pieces.sample_times()
        if ts.size > UNDECIDED_SAMPLES:
            ts = ts[np.linspace(0, ts.size - 1, UNDECIDED_SAMPLES).astype(np.intp)]
        geoms, rad = place_shape(pb.figure, evaluate_segments(pb.br, pb.C, ts))
        md = float(max(_clearance_nearest(pb.obstacles, geoms, rad), 0.0))
    return Certificate("undecided", t_free, None, None, md, end.stats, _now() - start, t_range)


def certify_bezier(
    breaks: ArrayLike,
    control: ArrayLike,
    figure: PlanarShape,
    obstacles: ObstacleSet,
    *,
    tolerance: float = 1e-3,
    clearance: float = 0.0,
    max_depth: int = 40,
    max_pieces: int = 65536,
    t_range: tuple[float, float] | None = None,
    bound_clearance: bool = True,
    clearance_gap: float | None = None,
    time_limit: float = DEFAULT_TIME_LIMIT,
) -> Certificate:
    """Certified check of a planar motion in Bezier form (functional core).

    Parameters
    ----------
    breaks, control : (s+1,) and (s, k+1, 3, 3) arrays
        The motion's Bezier segments, control matrices weight first, every weight > 0
        (checked by :func:`~ratmotion.geometry.pieces.checked_segments`).
    figure : PlanarShape
    obstacles : ObstacleSet
    tolerance : float
        Allowed gap t_hit - t_free as a fraction of the checked range.
    clearance : float
        Obstacles are grown by this distance.
    max_depth : int
        Maximum number of bisections of one Bezier segment.
    max_pieces : int
        Maximum number of pieces alive on one level (guards grazing slides).
    t_range : (a, b), optional
        Sub-range to certify (default: the whole motion).
    bound_clearance : bool
        Compute the certified clearance bound of a free motion (``min_distance``); without,
        a free certificate reports ``min_distance = clearance`` (still a valid lower bound),
        which saves a nearest-obstacle search (for validators that need the verdict only).
    clearance_gap : float, optional
        Refine the clearance bound of a free motion until it is within this fraction of the
        true clearance, ``(U - bound) <= clearance_gap * U`` for a distance U of the real
        figure at some position (an upper bound on the clearance), or the depth or piece
        limit stops first (:func:`_refine_clearance`; gaps below :data:`MIN_CLEARANCE_GAP`
        are taken as that; ``stats`` count the check's own tests,
        not the refinement's).  Default: the bound of the pieces that certified the motion,
        unrefined.
    time_limit : float
        Time budget in seconds (default :data:`DEFAULT_TIME_LIMIT`; ``inf``: none).  Past it
        the check ends after its current level with ``undecided`` and the prefix certified so
        far (``t_free``); a clearance refinement past it keeps the bound reached.
    """
    start = _now()
    _check_options(tolerance, clearance, max_depth, max_pieces)
    if clearance_gap is not None:
        check_number("clearance_gap", clearance_gap, low=0.0, high=1.0, low_open=True, high_open=True)
    if not isinstance(bound_clearance, (bool, np.bool_)):
        raise InvalidInputError(f"bound_clearance: expected True or False, got {bound_clearance!r}")
    time_limit = check_time_limit(time_limit)
    br, C = checked_segments(breaks, control, 3)
    ta, tb = check_t_range(t_range, float(br[0]), float(br[-1]))
    figure, obstacles = planar_figure(figure), planar_obstacles(obstacles)
    pieces = BezierPieces.from_segments(br, C, None if t_range is None else (ta, tb))
    pb = _Problem(br, C, figure, figure.convex_parts(), obstacles, tolerance, clearance, max_depth, max_pieces,
                  tb - ta, start + time_limit)
    bound = _ClearanceBound(pb.parts.shape[0], clearance_gap is not None) if bound_clearance else None
    end = _verdict_loop(pb, pieces, bound)
    if end.stop == "free":
        md = _free_clearance(pb, bound, clearance_gap, (ta, tb))
        return Certificate("free", tb, None, None, md, end.stats, _now() - start, (ta, tb))
    return _open_certificate(pb, end, (ta, tb), start)


_CERTIFY_OPTIONS = ("tolerance", "clearance", "max_depth", "max_pieces", "t_range", "bound_clearance",
                    "clearance_gap", "time_limit")


def certify_planar(motion: Any, figure: Any, obstacles: ObstacleSet | Iterable[Any], **options: Any) -> Certificate:
    """Certified collision check of a planar motion (Wagner 1995, eq. 11 and Figure 3).

    Parameters
    ----------
    motion : PlanarMotion
        Made equal with positive weights (``with_positive_weights``) and split into Bezier
        segments first.
    figure : PlanarShape, scene Shape or shapely polygon
        The moving figure in body coordinates.
    obstacles : ObstacleSet or iterable of shapes
    **options
        The keyword options of :func:`certify_bezier`: ``tolerance``, ``clearance``,
        ``max_depth``, ``max_pieces``, ``t_range``, ``bound_clearance``, ``clearance_gap``,
        ``time_limit`` (an unknown name is refused, with the closest known one).

    Returns
    -------
    Certificate
        ``free`` is certified: no position over the range comes within ``clearance`` of (or
        touches) any obstacle.
    """
    start = perf_counter()
    check_keywords(options, _CERTIFY_OPTIONS, "certify_planar")
    fig = planar_figure(figure)
    obs = planar_obstacles(obstacles)
    m = planar_motion(motion).with_positive_weights()
    breaks, ctrl = m.bezier_segments()
    cert = certify_bezier(breaks, ctrl, fig, obs, **options)
    return Certificate(
        cert.verdict, cert.t_free, cert.t_hit, cert.obstacle, cert.min_distance,
        cert.stats, perf_counter() - start, cert.t_range,
    )
