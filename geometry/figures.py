"""Planar figures and obstacles as shapely geometries.

A :class:`PlanarShape` is either polygonal (a ``Polygon`` or ``MultiPolygon``, holes allowed)
or a circle (a centre ``Point`` and a radius).  Circles are kept exact: distances to a circle
are distances to its centre minus the radius, so no polygonal approximation ever makes an
obstacle smaller.  Where a polygon is unavoidable (the hull bound of a moving circle, the
swept-area regions), :func:`circle_polygon` gives the circumscribing polygon for outer bounds
and the inscribed one for inner bounds (shapely's ``buffer`` is inscribed).

A moving figure is bounded through its *convex parts* (Wagner 1995, Figure 3 / eq. 11): the
hulls of the control positions of a non-convex figure converge to the area swept by its convex
hull, never to its own, so a non-convex polygon is split once into convex pieces
(:func:`convex_decomposition`: constrained Delaunay triangulation, then a greedy merge of
adjacent pieces whose union stays convex).

:class:`ObstacleSet` holds a list of obstacles with an STRtree over their cores.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property
from typing import Any, Iterable, Iterator, Sequence

import numpy as np
import shapely
from numpy.typing import ArrayLike, NDArray
from shapely.geometry import MultiPolygon, Point, Polygon
from shapely.geometry.base import BaseGeometry

from ratmotion.errors import InvalidInputError
from ratmotion.motions.tolerances import CIRCLE_SIDES_INNER

__all__ = [
    "PlanarShape",
    "ObstacleSet",
    "DOP_COUNT",
    "DOP_DIRECTIONS",
    "dop_support",
    "circle_polygon",
    "convex_decomposition",
    "pad_parts",
    "place_shape",
    "singular_values_2x2",
]


def circle_polygon(center: ArrayLike, radius: float, sides: int = 64, *, kind: str = "outer") -> Polygon:
    """Regular polygon around or inside the circle (centre, radius).

    ``kind="outer"`` gives the circumscribing polygon (vertices at radius
    ``radius / cos(pi / sides)``, every edge tangent to the circle), which contains the disk;
    ``kind="inner"`` the inscribed one (vertices on the circle), contained in the disk.
    """
    if kind not in ("outer", "inner"):
        raise InvalidInputError(f"kind: expected 'outer' or 'inner', got {kind!r}")
    sides = int(sides)
    if sides < 3:
        raise InvalidInputError(f"sides: need at least 3, got {sides}")
    c = np.asarray(center, dtype=float).reshape(2)
    r = float(radius)
    if kind == "outer":
        # one ulp-scale safety factor so rounding never puts an edge inside the circle
        r = r / np.cos(np.pi / sides) * (1.0 + 8 * np.finfo(float).eps)
    ang = 2 * np.pi * np.arange(sides) / sides
    xy = c + r * np.stack([np.cos(ang), np.sin(ang)], axis=1)
    return Polygon(xy)


def _is_convex(poly: Polygon) -> bool:
    if not isinstance(poly, Polygon) or len(poly.interiors):
        return False
    hull = poly.convex_hull
    return hull.area - poly.area <= 1e-12 * max(hull.area, 1e-300)


def convex_decomposition(geometry: BaseGeometry) -> list[NDArray]:
    """Split a polygonal region into convex pieces covering it exactly.

    Constrained Delaunay triangulation of the region (holes respected), then a greedy merge of
    neighbouring pieces while their union stays convex (Hertel-Mehlhorn style).  Returns a
    list of vertex arrays (m_i, 2), one per piece (exterior ring, without the closing vertex).
    A convex polygon without holes is returned as its single piece.
    """
    polys = _polygons(geometry)
    out: list[NDArray] = []
    for poly in polys:
        if _is_convex(poly):
            out.append(np.asarray(poly.exterior.coords, dtype=float)[:-1])
            continue
        tri = shapely.constrained_delaunay_triangles(poly)
        pieces = [g for g in shapely.get_parts(tri) if g.area > 0]
        merged = True
        while merged:
            merged = False
            tree = shapely.STRtree(pieces)
            for i in range(len(pieces)):
                for j in tree.query(pieces[i]):
                    j = int(j)
                    if j <= i:
                        continue
                    shared = pieces[i].intersection(pieces[j])
                    if shared.length <= 0:
                        continue
                    u = shapely.union(pieces[i], pieces[j])
                    if _is_convex(u):
                        pieces[i] = shapely.normalize(u)
                        del pieces[j]
                        merged = True
                        break
                if merged:
                    break
        out.extend(np.asarray(p.exterior.coords, dtype=float)[:-1] for p in pieces)
    return out


def pad_parts(parts: Sequence[NDArray]) -> NDArray:
    """Stack ragged vertex arrays into (p, m, 2) by repeating each part's last vertex (hulls
    are unchanged by repeated points)."""
    if not parts:
        raise InvalidInputError("parts: need at least one convex part")
    m = max(len(p) for p in parts)
    out = np.empty((len(parts), m, 2))
    for i, p in enumerate(parts):
        out[i, : len(p)] = p
        out[i, len(p) :] = p[-1]
    out.setflags(write=False)
    return out


def _polygons(geometry: BaseGeometry) -> list[Polygon]:
    if isinstance(geometry, Polygon):
        return [geometry]
    if isinstance(geometry, MultiPolygon):
        return list(geometry.geoms)
    raise InvalidInputError(f"geometry: expected a Polygon or MultiPolygon, got {geometry.geom_type}")


def _check_polygonal(geometry: BaseGeometry, name: str) -> None:
    if not shapely.is_valid(geometry):
        raise InvalidInputError(f"{name}: invalid polygon ({shapely.is_valid_reason(geometry)})")
    if geometry.is_empty or geometry.area <= 0:
        raise InvalidInputError(f"{name}: polygon has no area")


@dataclass(frozen=True, eq=False)
class PlanarShape:
    """A planar figure or obstacle: polygonal region or exact circle.

    Attributes
    ----------
    kind : {"polygon", "circle"}
    geometry : shapely geometry
        The polygonal region (Polygon / MultiPolygon) or, for a circle, its centre Point.
        Distances to the shape are ``distance(geometry, .) - radius``.
    radius : float
        Circle radius; 0 for polygonal shapes.
    """

    kind: str
    geometry: BaseGeometry
    radius: float = 0.0
    _cache: dict = field(default_factory=dict, repr=False, compare=False)

    # ---- constructors --------------------------------------------------------------------
    @classmethod
    def from_polygon(cls, shell: ArrayLike, holes: Iterable[ArrayLike] = (), *, name: str = "polygon") -> "PlanarShape":
        """A polygonal shape from its shell (m, 2) and optional holes; validated by shapely."""
        try:
            s = np.asarray(shell, dtype=float)
            hs = [np.asarray(h, dtype=float) for h in holes]
        except (TypeError, ValueError) as exc:
            raise InvalidInputError(f"{name}: not an array of numbers ({exc})") from None
        if s.ndim != 2 or s.shape[1] != 2 or s.shape[0] < 3:
            raise InvalidInputError(f"{name}: expected at least 3 points of shape (m, 2), got {s.shape}")
        for i, h in enumerate(hs):
            if h.ndim != 2 or h.shape[1] != 2 or h.shape[0] < 3:
                raise InvalidInputError(f"{name}.holes[{i}]: expected at least 3 points (m, 2), got {h.shape}")
        if not (np.all(np.isfinite(s)) and all(np.all(np.isfinite(h)) for h in hs)):
            raise InvalidInputError(f"{name}: coordinates must be finite")
        poly = Polygon(s, hs)
        _check_polygonal(poly, name)
        return cls("polygon", poly, 0.0)

    @classmethod
    def from_circle(cls, center: ArrayLike, radius: float, *, name: str = "circle") -> "PlanarShape":
        """An exact circle (disk) with the given centre (2,) and radius > 0."""
        c = np.asarray(center, dtype=float)
        if c.shape != (2,) or not np.all(np.isfinite(c)):
            raise InvalidInputError(f"{name}.center: expected two finite numbers, got {c.tolist()}")
        r = float(radius)
        if not np.isfinite(r) or r <= 0:
            raise InvalidInputError(f"{name}.radius: must be finite and > 0, got {radius!r}")
        return cls("circle", Point(c), r)

    @classmethod
    def from_geometry(cls, geometry: BaseGeometry, *, name: str = "geometry") -> "PlanarShape":
        """A polygonal shape from a shapely Polygon or MultiPolygon (validated)."""
        _polygons(geometry)
        _check_polygonal(geometry, name)
        return cls("polygon", geometry, 0.0)

    @classmethod
    def from_shape(cls, shape: Any, *, name: str = "shape") -> "PlanarShape":
        """From a scene ``Shape`` (attributes ``kind``, ``polygon``, ``holes``, ``center``,
        ``radius``; a body of several polygons, ``parts``, as the MultiPolygon of
        ``to_shapely()``) or an existing PlanarShape."""
        if isinstance(shape, PlanarShape):
            return shape
        if isinstance(shape, BaseGeometry):
            return cls.from_geometry(shape, name=name)
        kind = getattr(shape, "kind", None)
        if kind == "circle":
            return cls.from_circle(shape.center, shape.radius, name=name)
        if kind == "polygon" and getattr(shape, "parts", ()):  # a body of several polygons
            return cls.from_geometry(shape.to_shapely(), name=name)
        if kind == "polygon":
            return cls.from_polygon(shape.polygon, getattr(shape, "holes", ()) or (), name=name)
        raise InvalidInputError(f"{name}: unknown shape kind {kind!r}")

    # ---- properties ----------------------------------------------------------------------
    @property
    def is_circle(self) -> bool:
        return self.kind == "circle"

    @cached_property
    def center(self) -> NDArray:
        """Centre of a circle; for polygons the centroid (informational)."""
        c = np.asarray(self.geometry.centroid.coords[0], dtype=float)
        c.setflags(write=False)
        return c

    @cached_property
    def diameter(self) -> float:
        """Diameter (an upper bound for polygons: the bounding-box diagonal)."""
        if self.is_circle:
            return 2.0 * self.radius
        x0, y0, x1, y1 = self.geometry.bounds
        return float(np.hypot(x1 - x0, y1 - y0))

    @cached_property
    def max_abs(self) -> float:
        """Largest absolute coordinate of the shape (circle: centre plus radius)."""
        b = np.abs(np.asarray(self.geometry.bounds, dtype=float))
        return float(b.max() + self.radius)

    @cached_property
    def area(self) -> float:
        return float(np.pi * self.radius**2) if self.is_circle else float(self.geometry.area)

    def region(self, *, kind: str = "outer", sides: int = 64) -> BaseGeometry:
        """The region as a polygonal geometry: exact for polygons; for circles the
        circumscribing (``kind="outer"``) or inscribed (``"inner"``) ``sides``-gon."""
        if not self.is_circle:
            return self.geometry
        return circle_polygon(self.center, self.radius, sides, kind=kind)

    def convex_parts(self, *, sides: int | None = None) -> NDArray:
        """Convex pieces covering the shape, padded to (p, m, 2).

        Polygons: :func:`convex_decomposition` (computed once, cached).  Circles: with
        ``sides`` the circumscribing ``sides``-gon; without, the centre alone (1, 1, 2), to be
        used together with the radius as a distance offset (exact).
        """
        key = ("parts", sides)
        if key not in self._cache:
            if self.is_circle:
                if sides is None:
                    parts = [np.asarray(self.center, dtype=float)[None, :]]
                else:
                    parts = [np.asarray(self.region(kind="outer", sides=sides).exterior.coords)[:-1]]
            else:
                parts = convex_decomposition(self.geometry)
            self._cache[key] = pad_parts(parts)
        return self._cache[key]


def singular_values_2x2(L: ArrayLike) -> tuple[NDArray, NDArray]:
    """Smallest and largest singular values of 2x2 matrices ``L`` (..., 2, 2), in closed form:
    with ``h1 = |(p + s, r - q)|`` and ``h2 = |(p - s, r + q)|`` for ``L = [[p, q], [r, s]]``,
    ``sigma_max = (h1 + h2) / 2`` and ``sigma_min = |h1 - h2| / 2`` (for a rotation-scaling
    both are ``sqrt(b^2 + c^2)``)."""
    L = np.asarray(L, dtype=float)
    p_, q, r_, s_ = L[..., 0, 0], L[..., 0, 1], L[..., 1, 0], L[..., 1, 1]
    h1, h2 = np.hypot(p_ + s_, r_ - q), np.hypot(p_ - s_, r_ + q)
    return 0.5 * np.abs(h1 - h2), 0.5 * (h1 + h2)


def place_shape(shape: PlanarShape, matrices: ArrayLike, *, sides: int | None = None) -> tuple[NDArray, NDArray]:
    """The shape at the positions given by normalized matrices (T, 3, 3) (weight first), as
    the matrices map it: never larger than the real image (an inner bound), so that a contact
    of the placed shape is a contact of the real one.

    Returns ``(geometries (T,), radii (T,))``: the placed polygonal region (each vertex
    ``M p`` divided by its own first entry: a map with positive weights takes a polygon to the
    polygon of its vertices' images), or for a circle the placed centre with a radius: under an
    exact rotation-scaling ``radius * sqrt(b^2 + c^2)``, under any other matrix (a nearly
    equiform one, whose image of a circle is not a circle) the radius of the largest disc
    about the centre inside the image.  With ``sides`` (or where that disc is empty) a circle is
    placed as its inscribed ``sides``-gon (default :data:`CIRCLE_SIDES_INNER`; radius 0), an
    inner bound.  One vectorized ``shapely.transform`` call, no Python loop per position.
    """
    M = np.asarray(matrices, dtype=float)
    T = M.shape[0]
    A = M[:, 1:, 0]
    R = M[:, 1:, 1:]
    g = M[:, 0, 1:]
    projective = bool(np.any(g != 0))
    if shape.is_circle and sides is None:
        exact = (R[:, 0, 0] == R[:, 1, 1]) & (R[:, 0, 1] == -R[:, 1, 0]) & (M[:, 0, 0] == 1.0)
        if exact.all() and not projective:
            c = A + R @ shape.center
            return shapely.points(c), shape.radius * np.hypot(R[:, 0, 0], R[:, 1, 0])
        # any other matrix: the image of the disc (convex, bounded by the image of the circle)
        # contains the disc about the centre's image whose radius is the smallest distance of
        # that boundary from it, r (sigma_min - |g| |X|) / (d + |g| r)
        c = np.asarray(shape.center, dtype=float)
        d = M[:, 0, 0] + g @ c
        X = (A + R @ c) / d[:, None]
        smin, _ = singular_values_2x2(R)
        gn = np.hypot(g[:, 0], g[:, 1])
        rho = shape.radius * (smin - gn * np.hypot(X[:, 0], X[:, 1])) / (d + gn * shape.radius)
        rho *= 1.0 - 64 * np.finfo(float).eps
        if np.all(rho > 0) and np.all(d - gn * shape.radius > 0):
            return shapely.points(X), rho
        sides = CIRCLE_SIDES_INNER
    geom = shape.region(kind="inner", sides=sides) if shape.is_circle else shape.geometry
    nc = shapely.get_num_coordinates(geom)
    geoms = np.full(T, geom, dtype=object)
    w0 = M[:, 0, 0]

    def move(coords: NDArray) -> NDArray:
        c = coords.reshape(T, nc, 2)
        out = A[:, None, :] + np.einsum("tij,tnj->tni", R, c)
        if projective or not np.all(w0 == 1.0):
            out = out / (w0[:, None, None] + c @ g[:, :, None])
        out = out.reshape(-1, 2)
        return np.where(np.abs(out) < 1e-290, 0.0, out)  # GEOS underflows on subnormals

    return shapely.transform(geoms, move), np.zeros(T)


#: Unit directions of the k-DOP (discrete orientation polytope) bounds used to reject far
#: pairs before exact hull tests: 32 directions, pi / 16 apart, the four axis directions among
#: them (every ``DOP_COUNT // 4``-th), so the k-DOP test is never weaker than a box test.
#: (Measured: 32 directions cut the near-contact check by 5-10 % against 16; 8 were slower.)
DOP_COUNT = 32
DOP_DIRECTIONS = np.stack([np.cos(np.arange(DOP_COUNT) * 2 * np.pi / DOP_COUNT),
                           np.sin(np.arange(DOP_COUNT) * 2 * np.pi / DOP_COUNT)], axis=1)
DOP_DIRECTIONS.setflags(write=False)
_DOP_T = np.ascontiguousarray(DOP_DIRECTIONS.T)
_DOP_T.setflags(write=False)


def dop_support(columns: ArrayLike) -> NDArray:
    """Support values of point sets along :data:`DOP_DIRECTIONS`, from the sets in column
    layout (K, N, 2) (point k of set i at ``[k, i]``): (D, N).

    The layouts put the reduced axis first, where numpy reduces fastest (one 2-D matrix
    product, then a maximum over K rows of D * N values)."""
    c = np.asarray(columns, dtype=float)
    K, N = c.shape[:2]
    proj = (c.reshape(K * N, 2) @ _DOP_T).reshape(K, N, -1)
    return proj.max(axis=0).T


def _per_set(value: ArrayLike, n: int) -> NDArray:
    """``value`` as an (n,) float array (a scalar repeated; cheaper than ``broadcast_to``)."""
    v = np.asarray(value, dtype=float)
    return np.full(n, float(v)) if v.ndim == 0 else v.reshape(n)


@dataclass(frozen=True, eq=False)
class ObstacleSet:
    """Obstacles with an STRtree over their cores (polygons or circle centres).

    ``cores`` (n,) shapely geometries, ``radii`` (n,) (0 for polygons), ``tree`` the STRtree,
    ``max_abs`` the largest absolute coordinate.  The distance to obstacle j is
    ``distance(core_j, .) - radii[j]`` (exact for circles).
    """

    shapes: tuple[PlanarShape, ...]
    cores: NDArray
    radii: NDArray
    tree: shapely.STRtree
    max_abs: float

    @classmethod
    def from_shapes(cls, shapes: Iterable[Any]) -> "ObstacleSet":
        """From PlanarShapes, scene Shapes or shapely polygons."""
        sh = tuple(PlanarShape.from_shape(s, name=f"obstacles[{i}]") for i, s in enumerate(shapes))
        cores = np.array([s.geometry for s in sh] or [], dtype=object)
        radii = np.array([s.radius for s in sh], dtype=float)
        radii.setflags(write=False)
        max_abs = max([s.max_abs for s in sh], default=0.0)
        return cls(sh, cores, radii, shapely.STRtree(cores), float(max_abs))

    def __len__(self) -> int:
        return len(self.shapes)

    def __iter__(self) -> Iterator[PlanarShape]:
        """The obstacles as PlanarShapes, in order."""
        return iter(self.shapes)

    @cached_property
    def max_radius(self) -> float:
        """The largest obstacle radius (0 without circles)."""
        return float(self.radii.max(initial=0.0))

    @cached_property
    def bounds(self) -> NDArray:
        """Bounding boxes of the cores, (n, 4) rows ``(xmin, ymin, xmax, ymax)`` (read-only;
        computed once, for vectorized box tests without building shapely boxes)."""
        b = np.asarray(shapely.bounds(self.cores), dtype=float).reshape(-1, 4)
        b.setflags(write=False)
        return b

    @cached_property
    def total_bounds(self) -> NDArray:
        """``(xmin, ymin, xmax, ymax)`` of all cores (read-only; NaN when empty)."""
        b = np.asarray(shapely.total_bounds(self.cores), dtype=float)
        b.setflags(write=False)
        return b

    @cached_property
    def dop(self) -> NDArray:
        """Support values of the cores along :data:`DOP_DIRECTIONS`, (n, D) (read-only): row j
        holds ``max over core j of u_d . x``."""
        n = len(self)
        h = np.full((n, len(DOP_DIRECTIONS)), -np.inf)
        if n:
            # every vertex (holes lie inside, so they never raise a support value); a circle's
            # core is its centre
            xy, idx = shapely.get_coordinates(self.cores, return_index=True)
            np.maximum.at(h, idx, xy @ DOP_DIRECTIONS.T)
        h.setflags(write=False)
        return h

    @cached_property
    def _dop_low_rows(self) -> NDArray:
        """(n, D): ``-h_core_j(-u_d)``, the smallest value of ``u_d . x`` over core j (rows:
        gathering the rows of many pairs is a contiguous copy)."""
        half = len(DOP_DIRECTIONS) // 2
        o = np.ascontiguousarray(-np.roll(self.dop, half, axis=1))
        o.setflags(write=False)
        return o

    @cached_property
    def _dop_opposite(self) -> NDArray:
        """(D, n): :attr:`_dop_low_rows` transposed (for comparisons of all pairs at once)."""
        o = np.ascontiguousarray(self._dop_low_rows.T)
        o.setflags(write=False)
        return o

    def dop_pairs(self, columns: ArrayLike, grow: ArrayLike) -> tuple[NDArray, NDArray, NDArray]:
        """Pairs (i, j) of point sets (column layout (K, N, 2), see :func:`dop_support`) and
        cores whose k-DOP separation ``gap_ij = max_d (min over core j of u_d . x -
        max over set i of u_d . x)`` is at most ``grow_i``, with the gaps.

        ``gap_ij`` is a lower bound on the distance between the convex hull of set i and core j
        (no unit direction separates two sets by more than their distance); pairs left out
        are farther than ``grow_i`` apart.  Sorted by i.  Few pairs are compared all at once;
        for many, the box pairs come first (:meth:`box_pairs`, the STRtree), then the k-DOP
        directions on those."""
        c = np.asarray(columns, dtype=float)
        n = c.shape[1]
        g = _per_set(grow, n)
        if n == 0 or len(self) == 0:
            e = np.zeros(0, dtype=np.intp)
            return e, e, np.zeros(0)
        if n * len(self) <= 4096:  # few pairs: all of them at once (fewer numpy calls)
            h = dop_support(c)
            low = self._dop_opposite
            ax = DOP_COUNT // 4  # the four axis directions first
            box = (low[::ax, None, :] - h[::ax, :, None]).max(axis=0)
            i, j = np.nonzero(box <= g[:, None])
            gap = (low[:, j] - h[:, i]).max(axis=0)
            keep = gap <= g[i]
            return i[keep], j[keep], gap[keep]
        i, j = self.box_pairs(c.min(axis=0), c.max(axis=0), g)
        if i.size == 0:
            return i, j, np.zeros(0)
        first = np.empty(i.shape, dtype=bool)  # i is sorted: the sets with pairs, and each pair's set
        first[0] = True
        np.not_equal(i[1:], i[:-1], out=first[1:])
        if 2 * np.count_nonzero(first) >= n:  # most sets have pairs: support values of all
            h_rows = dop_support(c).T
            inv = i
        else:
            h_rows = dop_support(c[:, i[first]]).T
            inv = np.cumsum(first) - 1
        # gathered by rows (contiguous copies), reduced over the first axis after one
        # transposing copy: both several times cheaper in numpy than their strided forms
        diff = self._dop_low_rows.take(j, axis=0)
        diff -= h_rows.take(inv, axis=0)
        gap = np.ascontiguousarray(diff.T).max(axis=0)
        keep = gap <= g.take(i)
        return i[keep], j[keep], gap[keep]

    def box_pairs(self, lo: ArrayLike, hi: ArrayLike, grow: ArrayLike) -> tuple[NDArray, NDArray]:
        """Index pairs (i, j) where box i, ``[lo_i - grow_i, hi_i + grow_i]``, meets the box of
        core j: a superset of the pairs of geometries (inside box i) within ``grow_i`` of core
        j.  Sorted by i.  One STRtree query with shapely boxes (:meth:`dop_pairs` compares
        small problems in numpy itself)."""
        lo = np.asarray(lo, dtype=float).reshape(-1, 2)
        hi = np.asarray(hi, dtype=float).reshape(-1, 2)
        g = _per_set(grow, lo.shape[0])
        n = lo.shape[0]
        if n == 0 or len(self) == 0:
            e = np.zeros(0, dtype=np.intp)
            return e, e
        x0, y0 = lo[:, 0] - g, lo[:, 1] - g
        x1, y1 = hi[:, 0] + g, hi[:, 1] + g
        i, j = self.tree.query(shapely.box(x0, y0, x1, y1))
        return i, j
