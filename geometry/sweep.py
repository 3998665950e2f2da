"""Two-sided bounds on the area swept by a moving planar figure (Wagner 1995, Figure 3).

* Outer bound: the union, over the pieces of a refinement of the motion's Bezier segments, of
  the convex hulls of each convex part's control positions (eq. 11; every weight positive).
  Circles use their circumscribing polygon here.
* Inner bound: the union of the figure itself at sample times of every piece (each position
  lies inside the swept area).  Circles use their inscribed polygon here.

:func:`swept_area` refines adaptively: a piece's excess ``area(U_i) - area(L_i)`` (its hull
union minus its sample union) bounds its share of the gap, since
``area(U) - area(L) <= sum_i area(U_i \\ L_i)``; pieces whose excess is above their share of
the allowed gap are bisected until ``(upper - lower) / upper <= rel_gap`` or the piece limit is
reached.  Unions are computed with shapely's vectorized ``union_all(..., axis=1)``.
"""

from __future__ import annotations

from dataclasses import dataclass
from time import perf_counter
from typing import Any

import numpy as np
import shapely
from numpy.typing import ArrayLike, NDArray
from shapely.geometry.base import BaseGeometry

from ratmotion.geometry.figures import PlanarShape, place_shape
from ratmotion.geometry.hulls import cut_pieces, evaluate_segments, part_hulls, split_pieces, split_uniform
from ratmotion.motions.errors import InvalidInputError

__all__ = ["SweptArea", "swept_area", "sweep_bezier", "hull_levels", "circle_sides_for_gap"]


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


def circle_sides_for_gap(rel_gap: float) -> int:
    """Polygon sides for circles such that circumscribed / inscribed areas differ by at most
    about ``rel_gap / 8`` (area ratio tan(x)/x * x/sin x cos x ~ 1 + x^2, x = pi / sides)."""
    return int(max(32, np.ceil(np.pi / np.sqrt(rel_gap / 8.0))))


def _piece_bounds(br, C, ctrl, a, b, parts, figure, samples, sides):
    hulls = part_hulls(ctrl, parts)
    U = hulls[:, 0] if hulls.shape[1] == 1 else shapely.union_all(hulls, axis=1)
    s = np.linspace(0.0, 1.0, samples + 1)
    times = a[:, None] + (b - a)[:, None] * s[None, :]
    placed, _ = place_shape(figure, evaluate_segments(br, C, times.ravel()), sides=sides)
    L = shapely.union_all(placed.reshape(times.shape), axis=1)
    e = np.maximum(shapely.area(U) - shapely.area(L), 0.0)
    return U, L, e


def sweep_bezier(
    breaks: ArrayLike,
    control: ArrayLike,
    figure: PlanarShape,
    rel_gap: float = 0.01,
    *,
    samples_per_piece: int = 4,
    max_pieces: int = 20000,
    sides: int | None = None,
    t_range: tuple[float, float] | None = None,
) -> SweptArea:
    """Two-sided swept-area bound of a motion in Bezier form (functional core of
    :func:`swept_area`); weights must be positive."""
    start = perf_counter()
    if not (np.isfinite(rel_gap) and 0 < rel_gap < 1):
        raise InvalidInputError(f"rel_gap: must satisfy 0 < rel_gap < 1, got {rel_gap!r}")
    if int(samples_per_piece) < 1:
        raise InvalidInputError(f"samples_per_piece: must be >= 1, got {samples_per_piece!r}")
    br = np.asarray(breaks, dtype=float)
    C = np.asarray(control, dtype=float)
    if not np.all(C[:, :, 0, 0] > 0):
        raise InvalidInputError("control: all weights must be > 0 (use motion.with_positive_weights())")
    ta, tb = (float(br[0]), float(br[-1])) if t_range is None else (float(t_range[0]), float(t_range[1]))
    if not (br[0] <= ta < tb <= br[-1]):
        raise InvalidInputError(f"t_range: must satisfy {br[0]} <= a < b <= {br[-1]}, got ({ta}, {tb})")
    S = int(samples_per_piece)
    if figure.is_circle:
        sides = circle_sides_for_gap(rel_gap) if sides is None else int(sides)
        parts = figure.convex_parts(sides=sides)
    else:
        parts = figure.convex_parts()

    sel = np.flatnonzero((br[1:] > ta) & (br[:-1] < tb))
    h = br[sel + 1] - br[sel]
    ctrl = cut_pieces(C[sel], np.clip((ta - br[sel]) / h, 0, 1), np.clip((tb - br[sel]) / h, 0, 1))
    a = np.maximum(br[sel], ta)
    b = np.minimum(br[sel + 1], tb)
    U, L, e = _piece_bounds(br, C, ctrl, a, b, parts, figure, S, sides)
    converged = False
    while True:
        upper_region = shapely.union_all(U)
        lower_region = shapely.union_all(L)
        upper, lower = float(upper_region.area), float(lower_region.area)
        gap = (upper - lower) / upper if upper > 0 else 0.0
        n = len(a)
        if gap <= rel_gap:
            converged = True
            break
        if n >= max_pieces:
            break
        # a piece's excess shrinks like h^2: cutting it into k parts divides its total by ~k,
        # so pieces far above their share of the allowed gap are cut into up to 16 at once
        share = 0.5 * rel_gap * upper / n
        ratio = e / share
        ratio[np.argmax(e)] = max(ratio.max(), 2.0)
        idx = np.flatnonzero(ratio > 1.0)
        ways = np.minimum(16, 2 ** np.ceil(np.log2(np.maximum(ratio[idx], 2.0)))).astype(int)
        order = np.argsort(-e[idx])
        idx, ways = idx[order], ways[order]
        room = max_pieces - n
        grow = np.cumsum(ways - 1)
        fits = grow <= room
        if not fits.any():
            idx, ways = idx[:1], np.array([2])
        else:
            idx, ways = idx[fits], ways[fits]
        keep = np.ones(n, dtype=bool)
        keep[idx] = False
        nc_list, na_list, nb_list = [], [], []
        for k in np.unique(ways):
            sel = idx[ways == k]
            edges = a[sel, None] + (b[sel] - a[sel])[:, None] * (np.arange(k + 1) / k)[None, :]
            edges[:, 0], edges[:, -1] = a[sel], b[sel]
            nc_list.append(split_uniform(ctrl[sel], int(np.log2(k))))
            na_list.append(edges[:, :-1].ravel())
            nb_list.append(edges[:, 1:].ravel())
        nc = np.concatenate(nc_list)
        na = np.concatenate(na_list)
        nb = np.concatenate(nb_list)
        nU, nL, ne = _piece_bounds(br, C, nc, na, nb, parts, figure, S, sides)
        ctrl = np.concatenate([ctrl[keep], nc])
        a = np.concatenate([a[keep], na])
        b = np.concatenate([b[keep], nb])
        U = np.concatenate([U[keep], nU])
        L = np.concatenate([L[keep], nL])
        e = np.concatenate([e[keep], ne])
    return SweptArea(
        lower=lower, upper=upper, gap=gap, lower_region=lower_region, upper_region=upper_region,
        converged=converged, rel_gap=float(rel_gap), pieces=len(a), samples=len(a) * (S + 1),
        seconds=perf_counter() - start,
    )


def swept_area(
    motion: Any,
    figure: Any,
    rel_gap: float = 0.01,
    *,
    samples_per_piece: int = 4,
    max_pieces: int = 20000,
    sides: int | None = None,
    t_range: tuple[float, float] | None = None,
) -> SweptArea:
    """Lower and upper bound of the area swept by ``figure`` under ``motion``.

    Parameters
    ----------
    motion : PlanarMotion
    figure : PlanarShape, scene Shape or shapely polygon
    rel_gap : float
        Requested relative gap (upper - lower) / upper, default 0.01.
    samples_per_piece : int
        Figure positions per piece in the inner bound (plus the piece's end).
    max_pieces : int
        Refinement limit; ``converged`` is False when it stops the refinement.
    sides : int, optional
        Polygon sides for a circular figure (default from ``rel_gap``).
    t_range : (a, b), optional
    """
    fig = PlanarShape.from_shape(figure, name="figure")
    breaks, ctrl = motion.with_positive_weights().bezier_segments()
    return sweep_bezier(
        breaks, ctrl, fig, rel_gap, samples_per_piece=samples_per_piece,
        max_pieces=max_pieces, sides=sides, t_range=t_range,
    )


def hull_levels(motion: Any, figure: Any, levels=(0, 1, 2), *, sides: int = 64) -> dict[int, NDArray]:
    """Hulls of the control positions after uniform subdivision, per level.

    Level L bisects every Bezier segment L times; returns {level: (n_L * p,) geometries}, the
    unions of which contain the swept area (the paper's Figure 3)."""
    fig = PlanarShape.from_shape(figure, name="figure")
    parts = fig.convex_parts(sides=sides) if fig.is_circle else fig.convex_parts()
    _, ctrl = motion.with_positive_weights().bezier_segments()
    out: dict[int, NDArray] = {}
    cur, level = ctrl, 0
    for want in sorted(levels):
        while level < want:
            Lc, Rc = split_pieces(cur, 0.5)
            cur = np.stack([Lc, Rc], axis=1).reshape((2 * len(cur),) + cur.shape[1:])
            level += 1
        out[want] = part_hulls(cur, parts).ravel()
    return out
