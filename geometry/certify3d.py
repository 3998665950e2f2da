"""Certified collision checking of spatial rational motions (Wagner 1995, Remark 3; ASME 1998,
eqs. 11-12).

A spatial rational Bezier motion piece with positive weights maps every body point into the
convex hull of its control positions ``E_j p / w_j``; the ``E_j`` are affine, so for a convex
part ``P`` with vertex set ``V`` the whole piece's swept part lies in
``hull{E_j v / w_j : j, v in V}``.  :func:`certify_spatial` subdivides the Bezier segments
(de Casteljau at the midpoint) and the body's part hierarchy level by level, and for every
(piece, part) hull

* finds candidate obstacle parts with one k-d tree query of the prepared scene
  (:mod:`ratmotion.geometry.prepared3d`) and settles most pairs by box distances (numpy, for
  all hulls of a level at once);
* bounds the distance of each remaining (hull, obstacle part) pair from below by a
  separating-axis value evaluated exactly with support functions, along directions from a
  26-direction k-DOP, the direction to the part and Gilbert steps, batched over all pairs
  (:mod:`ratmotion.geometry.separation3d`); only pairs these leave open ask python-fcl (an
  overlap test, then the direction of its nearest points).  fcl only proposes directions, so
  its known errors (distance overestimates in symmetric poses, slightly small capsules and
  cylinders) can make a bound weaker but never wrong.  A pair is clear when the bound exceeds
  the parts' rounding radius + the clearance + a rounding margin; a hull is clear of a
  non-convex mesh obstacle when it is clear of every surface triangle and one of its points
  lies outside the mesh (fcl meshes are triangle soups);
* certifies the piece free when every pair is clear, else tests the real body at sample times
  for a witness (:class:`~ratmotion.geometry.solids.ExactScene`: fcl's exact primitives plus
  containment both ways) and subdivides the time piece or the body's part hierarchy.

Verdicts, fields and tolerance semantics are those of the planar check
(:mod:`ratmotion.geometry.certify`): ``free`` is certified; ``collision`` carries a witness
``t_hit`` verified exactly and a certified prefix ``[t_start, t_free]`` with
``t_hit - t_free <= tolerance * range``; ``undecided`` is a grazing contact below
resolution (or a touching position whose first contact was not located within the tolerance
before the depth or item limit, with distance 0).  Touching counts as collision.  With
``clearance = D`` a pair is clear only when its bound exceeds D, ``collision`` means
"closer than or exactly D" (witness: fcl's distance <= D) and ``free`` proves a clearance > D
(exactly: the bounds are distances, no obstacle is approximated).

Matrices as given.  Nothing assumes that the control positions, or ``M(t)``, are
rigid: the hull of mapped vertices bounds a polytope part under ANY affine maps, and a part
with a rounding radius (spheres, capsules) is grown by ``sigma * rounding`` where ``sigma``
bounds the largest singular value of ``A(t) / w(t)`` over the piece (:func:`stretch_bounds`,
exact Bernstein coefficients of ``A A^T - w^2 I``), so a nearly rigid motion accepted within
the motion class's tolerance, or raw Bezier pieces, are certified for the body they really
move.  The first row must be ``[w, 0, 0, 0]`` exactly (else the map is projective).

One frame per check: the hull bounds run in the prepared scene's ``x -> (x - centre) / scale``
(centre and power-of-two extent of the obstacles,
:func:`~ratmotion.geometry.prepared3d.prepare_scene3d`);
only the body moves, clearances divide by ``scale`` and the clearance bound is reported in
world units.  The rounding margin stays that of the world coordinates.  fcl is asked only for
directions, by bounded queries (``fcl.collide`` first, then the unsigned distance: the signed
query's EPA has no iteration cap and ran for minutes on kissing boxes at scale 1e6); a pair
fcl cannot settle is left to the numpy bound, and failing that, counts as not certified.

Non-convex bodies are bounded through their surface triangles (a hierarchy whose root is the
body's hull); the body's volume then follows from a containment test at the start: if the
surfaces never meet, whether an obstacle lies inside the body cannot change.
"""

from __future__ import annotations

from collections import OrderedDict
from functools import lru_cache
from itertools import chain
from math import comb
from time import perf_counter
from typing import Any, Sequence

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ratmotion.geometry.certify import Certificate, CheckStats
from ratmotion.geometry.hulls import cut_pieces, evaluate_segments, split_pieces, split_uniform
from ratmotion.geometry.prepared3d import PreparedBody3D, PreparedScene3D, prepare_body3d, prepare_scene3d
from ratmotion.geometry.separation3d import hull_dop_maxima, pair_lower_bounds
from ratmotion.geometry.solids import Solid
from ratmotion.motions.errors import InvalidInputError
from ratmotion.motions.tolerances import require_in_range

__all__ = [
    "certify_spatial",
    "certify_bezier3d",
    "check_scene",
    "scene_solids",
    "scene_motion3d",
    "control_points3d",
    "rounding_margin3d",
    "stretch_bounds",
    "Certificate",
    "CheckStats",
]

#: Probe of the broad phase beyond the reach, as a fraction of the body's diameter: obstacle
#: parts that near count toward the clearance bound of certified pieces (farther ones bound it
#: by reach + probe).
PROBE = 0.25
#: Gilbert steps of the batched bounds before a pair is handed to fcl (separated pairs settle
#: in a few; touching ones would crawl).
GILBERT_STEPS = 6

#: Relative rounding margin: hulls closer than ``REL_MARGIN * scale`` to an obstacle are not
#: counted as disjoint (covers de Casteljau rounding, dehomogenization and GJK's termination).
REL_MARGIN = 1e-10


def rounding_margin3d(scale: float) -> float:
    """The rounding margin ``REL_MARGIN * scale`` (``scale``: largest absolute coordinate of
    the control positions and obstacles plus the body's diameter)."""
    return REL_MARGIN * float(scale)


def control_points3d(ctrl: ArrayLike, verts: ArrayLike) -> NDArray[np.float64]:
    """Dehomogenized control positions ``(d_j + A_j v) / w_j`` of vertex sets.

    ctrl (n, k+1, 4, 4) weight first, verts (n, m, 3) -> (n, (k+1) m, 3).
    """
    C = np.asarray(ctrl, dtype=float)
    V = np.asarray(verts, dtype=float)
    num = C[:, :, None, 1:, 0] + np.einsum("njab,nmb->njma", C[:, :, 1:, 1:], V)
    X = num / C[:, :, 0, 0][:, :, None, None]
    return X.reshape(C.shape[0], -1, 3)


def _bulge(ctrl: NDArray, pts: NDArray) -> NDArray:
    """How far the control positions of the points ``pts`` (n, m, 3) under the pieces ``ctrl``
    (n, k+1, 4, 4) stray from the chords between their end positions: (n,)."""
    k1 = ctrl.shape[1]
    X = control_points3d(ctrl, pts).reshape(len(ctrl), k1, -1, 3)
    p0, pk = X[:, :1], X[:, -1:]
    d = pk - p0
    dd = np.einsum("nimj,nimj->nim", d, d)
    s = np.clip(np.einsum("nimj,nimj->nim", X - p0, d) / np.where(dd > 0, dd, 1.0), 0.0, 1.0)
    off = X - p0 - s[..., None] * d
    return np.sqrt(np.einsum("nimj,nimj->nim", off, off)).max(axis=(1, 2))


def _check_options(tolerance: float, clearance: float, max_depth: int) -> None:
    if not (np.isfinite(tolerance) and 0 < tolerance < 1):
        raise InvalidInputError(f"tolerance: must satisfy 0 < tolerance < 1, got {tolerance!r}")
    if not (np.isfinite(clearance) and clearance >= 0):
        raise InvalidInputError(f"clearance: must be finite and >= 0, got {clearance!r}")
    if isinstance(max_depth, bool) or not isinstance(max_depth, (int, np.integer)) or max_depth < 0:
        raise InvalidInputError(f"max_depth: must be an integer >= 0, got {max_depth!r}")


#: Rounding allowance of :func:`stretch_bounds`, relative to the magnitudes summed.
_STRETCH_ROUND = 1e-14
#: Pieces whose stretch bound reaches this are not certified (the linear block could be
#: close to singular); they are subdivided like touching pieces.
_STRETCH_MAX = 0.5


@lru_cache(maxsize=None)
def _product_coefficients(k: int) -> NDArray[np.float64]:
    """``K[i, j, m] = C(k, i) C(k, j) / C(2k, m)`` for ``i + j = m``: the Bernstein
    coefficients of a product of two degree-k Bernstein polynomials."""
    K = np.zeros((k + 1, k + 1, 2 * k + 1))
    for i in range(k + 1):
        for j in range(k + 1):
            K[i, j, i + j] = comb(k, i) * comb(k, j) / comb(2 * k, i + j)
    K.setflags(write=False)
    return K


def stretch_bounds(ctrl: ArrayLike) -> NDArray[np.float64]:
    """Certified bounds ``eps_i >= max_t ||A(t) A(t)^T / w(t)^2 - I||_2`` over Bezier pieces.

    ``ctrl`` (n, k+1, 4, 4), weight first, weights > 0.  ``G(t) = A A^T - w^2 I`` is a
    polynomial of degree 2k whose Bernstein coefficients ``G_m`` are exact products of the
    control matrices (:func:`_product_coefficients`); every entry of ``G(t)`` lies between
    the extreme coefficients, ``||G||_2 <= ||G||_F`` and ``w(t) >= min_j w_j``.  Rounding of
    the products is added (``_STRETCH_ROUND`` times their magnitudes).  For a rigid motion
    ``G`` vanishes identically, so ``eps`` is rounding; the singular values of ``A(t)/w(t)``
    lie in ``[sqrt(1 - eps), sqrt(1 + eps)]``.
    """
    C = np.asarray(ctrl, dtype=float)
    n, k1 = C.shape[:2]
    K = _product_coefficients(k1 - 1).reshape(k1 * k1, -1)  # (pairs i, j; m)
    A = C[:, :, 1:, 1:]
    w = C[:, :, 0, 0]
    ww = (w[:, :, None] * w[:, None, :]).reshape(n, -1, 1)
    eye = np.eye(3).ravel()
    At = A.transpose(0, 1, 3, 2)
    P = np.matmul(A[:, :, None], At[:, None]).reshape(n, k1 * k1, 9) - ww * eye  # A_i A_j^T - w_i w_j I
    aA = np.abs(A)
    mag = np.matmul(aA[:, :, None], aA.transpose(0, 1, 3, 2)[:, None]).reshape(n, k1 * k1, 9) + np.abs(ww) * eye
    G = np.matmul(P.transpose(0, 2, 1), K)  # (n, 9, 2k+1): Bernstein coefficients of G(t)
    Mg = np.matmul(mag.transpose(0, 2, 1), K)
    g = np.abs(G).max(axis=2) + _STRETCH_ROUND * (k1 + 1) * Mg.max(axis=2)
    wmin = w.min(axis=1)
    return np.sqrt((g * g).sum(axis=1)) / (wmin * wmin) * (1 + 1e-12)


def _test_level(scene: PreparedScene3D, cover: NDArray, body_round: float, ctrl: NDArray,
                clearance: float, margin: float,
                probe: float, eps: NDArray | None = None) -> tuple[NDArray, NDArray]:
    """Hull tests of one level, all (piece, body part) hulls at once.  Returns ``touch`` (n,)
    and ``lower`` (n,): for clear items a certified lower bound on the distance of the body
    part under the piece to every obstacle.

    A body part is ``hull(cover) + ball(rounding)``; under a linear block ``A/w`` whose
    singular values are at most ``sigma`` (:func:`stretch_bounds`) its image lies in the hull
    of the mapped cover grown by ``sigma * rounding`` (the hull of mapped vertices is exact
    for any affine map).  A hull is clear when every obstacle part is farther than ``reach =
    sigma * rounding + clearance + margin``, no mesh obstacle contains it and the piece's
    stretch bound is below ``_STRETCH_MAX``.

    The broad phase is one k-d tree query over the parts' box centres (radius: the hull's and
    the largest part's half diagonals plus reach plus ``probe``; a part not returned is
    farther than ``reach + probe``); box distances settle most pairs; the rest get batched
    separating-axis bounds (:func:`~ratmotion.geometry.separation3d.pair_lower_bounds`), and
    only pairs those cannot settle ask fcl for a direction (one ``fcl.Convex`` per such hull).
    """
    n = len(cover)
    field = scene.field
    eps = stretch_bounds(ctrl) if eps is None else eps  # (a piece's, shared by its body parts)
    rounding = np.sqrt(1.0 + eps) * body_round
    reach = rounding + clearance + margin
    X = control_points3d(ctrl, cover)
    lo, hi = X.min(axis=1), X.max(axis=1)
    touch = ~(eps < _STRETCH_MAX)
    lower = np.full(n, np.inf)
    if field.n_parts == 0:  # nothing to meet, whatever the maps
        return touch, lower
    mid = 0.5 * (lo + hi)
    hh = 0.5 * np.linalg.norm(hi - lo, axis=1)
    radius = hh + scene.max_half + reach + probe
    lists = scene.kdtree.query_ball_point(mid, radius)
    counts = np.fromiter(map(len, lists), dtype=np.int64, count=n)
    pi = np.repeat(np.arange(n), counts)
    pj = np.fromiter(chain.from_iterable(lists), dtype=np.int64, count=int(counts.sum()))
    lower[:] = reach + probe  # every part not returned is farther
    if len(pi):
        gap = np.maximum(np.maximum(field.lo[pj] - hi[pi], lo[pi] - field.hi[pj]), 0.0)
        bound = np.sqrt(np.einsum("ij,ij->i", gap, gap))
        e = np.flatnonzero((bound <= reach[pi]) & ~touch[pi])
        if len(e):
            ei, ej, er = pi[e], pj[e], reach[pi[e]]
            hs, inv = np.unique(ei, return_inverse=True)  # the hulls with pairs left
            b2, ub = pair_lower_bounds(field, X[hs], inv, ej, er, dop_hull=hull_dop_maxima(X[hs]),
                                       dop_part=scene.dop_rows(ej), iterations=GILBERT_STEPS)
            bound[e] = np.maximum(bound[e], b2)
            touch[ei[ub <= er]] = True  # really within reach (|v| bounds the distance)
            # the pairs left: one fcl overlap test per hull (overlapping: split), then fcl's
            # direction (a heuristic split of "deeply overlapping" pairs exploded on flat parts
            # near flat parts, whose separating directions Gilbert's steps find slowly)
            open_ = (bound[e] <= er) & ~touch[ei]
            for i in np.unique(ei[open_]):
                sel = e[open_ & (ei == i)]
                if field.hull_overlaps(X[i], pj[sel]):  # most pairs left overlap: one query
                    touch[i] = True
                    continue
                near, lb = field.hull_lower_bounds(X[i], pj[sel], float(reach[i]))
                if near or np.any(lb <= reach[i]):
                    touch[i] = True
                else:
                    bound[sel] = np.maximum(bound[sel], lb)
            touch[ei[bound[e] <= er]] = True
        np.minimum.at(lower, pi, bound)
    # containment: a hull clear of every surface triangle of a mesh obstacle lies entirely
    # inside or entirely outside it; test one point where the boxes overlap
    for j in field.containment:
        box = field.obstacle_aabb[j]
        idx = np.flatnonzero(~touch & np.all((lo <= box[1]) & (hi >= box[0]), axis=1))
        if len(idx):
            touch[idx[field.inside(j, X[idx, 0])]] = True
    return touch, lower - rounding


#: Obstacle sets prepared by :func:`certify_spatial` for plain sequences of solids, by the
#: identity of the solids (a planner's many checks in one scene prepare it once).
_SCENE_CACHE: "OrderedDict[tuple[int, ...], tuple[tuple[Solid, ...], PreparedScene3D]]" = OrderedDict()
SCENE_CACHE_SIZE = 8


def _prepared_scene(obstacles: Sequence[Solid] | PreparedScene3D) -> PreparedScene3D:
    if isinstance(obstacles, PreparedScene3D):
        return obstacles
    obs = tuple(obstacles)
    key = tuple(id(o) for o in obs)
    hit = _SCENE_CACHE.get(key)
    if hit is not None and all(a is b for a, b in zip(hit[0], obs)):
        _SCENE_CACHE.move_to_end(key)
        return hit[1]
    prep = prepare_scene3d(obs)
    _SCENE_CACHE[key] = (obs, prep)  # (keeps the solids alive: their ids stay theirs)
    while len(_SCENE_CACHE) > SCENE_CACHE_SIZE:
        _SCENE_CACHE.popitem(last=False)
    return prep


def certify_bezier3d(
    breaks: ArrayLike,
    control: ArrayLike,
    body: Solid,
    obstacles: Sequence[Solid],
    *,
    tolerance: float = 1e-3,
    clearance: float = 0.0,
    max_depth: int = 30,
    max_items: int = 20_000,
    t_range: tuple[float, float] | None = None,
) -> Certificate:
    """Certified check of the spatial motion given by Bezier segments (functional core).

    Parameters
    ----------
    breaks : (s+1,) array
        Segment boundaries.
    control : (s, k+1, 4, 4) array
        Bezier control matrices, weight first, all weights > 0.
    body : Solid or PreparedBody3D
        The moving body in its own frame (prepared by
        :func:`~ratmotion.geometry.prepared3d.prepare_body3d`, which caches by content).
    obstacles : sequence of Solid or PreparedScene3D
        In the world frame; mesh obstacles must be watertight.  A plain sequence is prepared
        (:func:`~ratmotion.geometry.prepared3d.prepare_scene3d`) and kept for later calls with
        the same solids; pass a prepared scene to control its lifetime.
    tolerance : float
        Allowed gap ``t_hit - t_free`` as a fraction of the checked range, in (0, 1).
    clearance : float
        Obstacles are grown by this distance (>= 0).
    max_depth : int
        Maximum number of bisections of one Bezier segment.
    max_items : int
        Maximum number of (piece, part) hulls alive on one level.
    t_range : (a, b), optional
        Sub-range to certify (default: the whole motion).

    Returns
    -------
    Certificate
        Same verdicts and fields as the planar check; ``stats.hull_tests`` counts
        (piece, part) hulls tested.
    """
    start = perf_counter()
    _check_options(tolerance, clearance, max_depth)
    br = np.asarray(breaks, dtype=float)
    C = np.asarray(control, dtype=float)
    if C.ndim != 4 or C.shape[2:] != (4, 4) or br.shape != (C.shape[0] + 1,):
        raise InvalidInputError(f"control: expected shape (s, k+1, 4, 4) with breaks (s+1,), "
                                f"got {C.shape}, {br.shape}")
    if not np.all(np.isfinite(C)) or not np.all(np.isfinite(br)):
        raise InvalidInputError("control: non-finite entries")
    if not np.all(C[:, :, 0, 0] > 0):
        raise InvalidInputError("control: all weights must be > 0 (use motion.with_positive_weights())")
    proj = np.argwhere(C[:, :, 0, 1:] != 0)
    if len(proj):  # the weight of a point would depend on the point: not an affine map
        i, j, c = (int(x) for x in proj[0])
        raise InvalidInputError(f"control[{i}][{j}]: entry [0, {c + 1}] is {C[i, j, 0, c + 1]!r}; "
                                f"the first row must be [w, 0, 0, 0] exactly")
    ta, tb = (float(br[0]), float(br[-1])) if t_range is None else (float(t_range[0]), float(t_range[1]))
    if not (br[0] <= ta < tb <= br[-1]):
        raise InvalidInputError(f"t_range: must satisfy {br[0]} <= a < b <= {br[-1]}, got ({ta}, {tb})")
    span = tb - ta
    scene = _prepared_scene(obstacles)
    pbody = prepare_body3d(body)
    body = pbody.solid
    obstacles = scene.obstacles

    sel = np.flatnonzero((br[1:] > ta) & (br[:-1] < tb))
    h = br[sel + 1] - br[sel]
    ctrl = cut_pieces(C[sel], np.clip((ta - br[sel]) / h, 0, 1), np.clip((tb - br[sel]) / h, 0, 1))
    a = np.maximum(br[sel], ta)
    b = np.minimum(br[sel + 1], tb)

    exact = scene.exact(body)  # witnesses: the body in the world, as given
    pos = control_points3d(ctrl, np.broadcast_to(body.core, (len(a),) + body.core.shape))
    big = float(np.abs(pos).max())
    require_in_range(big)  # (children's positions stay in their parents' hulls)
    scale = big + scene.world_abs + body.diameter + clearance
    # hull bounds in the prepared scene's well-conditioned frame x -> (x - centre) / fs (fcl's
    # tolerances are absolute; fs is a power of two, so scaling is exact); the margin stays that
    # of the world coordinates (their rounding), in frame units
    centre, fs = scene.centre, scene.scale
    margin = rounding_margin3d(scale) / fs
    clear_f = clearance / fs
    probe = PROBE * body.diameter / fs
    ctrl = ctrl.copy()
    ctrl[..., 1:, 0] = (ctrl[..., 1:, 0] - ctrl[..., :1, 0] * centre) / fs
    body_round = pbody.rounding / fs
    children = pbody.children

    def hits_at(ts: NDArray) -> tuple[int, float, int]:
        """Earliest of sorted times ``ts`` where the body touches an obstacle."""
        ms = evaluate_segments(br, C, ts)
        for t, m in zip(ts, ms):
            hit = exact.hits(m, clearance)
            if hit:
                return 1, float(t), min(hit)
        return 0, np.inf, -1

    hull_tests = subdivisions = depth_reached = 0
    found, t_w, ob_w = hits_at(np.array([ta]))
    tested = np.array([ta])
    if found:
        stats = CheckStats(0, 0, 0)
        return Certificate("collision", None, t_w, ob_w, 0.0, stats, perf_counter() - start, (ta, tb))

    node = np.zeros(len(a), dtype=np.int64)
    eps = stretch_bounds(ctrl)  # per time piece; body-part splits copy it
    tdepth = np.zeros(len(a), dtype=np.int64)
    low = np.inf
    stuck_a: list[float] = []
    stuck_mid: list[float] = []
    stop = "free"
    while len(a):
        keep = a < t_w
        ctrl, a, b, node, tdepth, eps = ctrl[keep], a[keep], b[keep], node[keep], tdepth[keep], eps[keep]
        if len(a) == 0:
            break
        a_min = min(float(a.min()), min(stuck_a, default=np.inf))
        if np.isfinite(t_w) and t_w - a_min <= tolerance * span:
            stop = "collision"
            break
        if len(a) > max_items:
            stop = "limit"
            break
        touch, lower = _test_level(scene, pbody.covers(node)[0] / fs, body_round, ctrl, clear_f, margin,
                                   probe, eps)
        hull_tests += len(a)
        if (~touch).any():
            low = min(low, (float(lower[~touch].min()) - margin) * fs)
        ctrl, a, b, node, tdepth, eps = ctrl[touch], a[touch], b[touch], node[touch], tdepth[touch], eps[touch]
        if len(a) == 0:
            break
        ts = np.unique(np.concatenate([a, 0.5 * (a + b), b]))
        ts = ts[ts < t_w]
        ts = ts[~np.isin(ts, tested)]  # times tested on earlier levels (body-part splits keep theirs)
        tested = np.union1d(tested, ts)
        if ts.size:
            found, t, ob = hits_at(ts)
            if found:
                t_w, ob_w = t, ob
        live = a < t_w
        ctrl, a, b, node, tdepth, eps = ctrl[live], a[live], b[live], node[live], tdepth[live], eps[live]
        # split the body part when it is larger than the bulge of the piece (how far the
        # control positions of its cover stray from their chords: halving the time piece
        # shrinks the bulge, but not the hull of a straight sweep), else the time piece
        ch = children[node]
        cover, _, size = pbody.covers(node)
        split_node = (ch[:, 0] >= 0) & ((size > _bulge(ctrl, cover / fs) * fs) | (tdepth >= max_depth))
        split_time = ~split_node & (tdepth < max_depth)
        stuck = ~split_node & ~split_time
        stuck_a.extend(a[stuck].tolist())
        stuck_mid.extend((0.5 * (a[stuck] + b[stuck])).tolist())
        sn, st = np.flatnonzero(split_node), np.flatnonzero(split_time)
        s2 = sn[ch[sn, 1] != ch[sn, 0]]  # nodes with a second child (an odd last node has one)
        # few pieces left: split each into 2^r at once (r up to 3), saving per-level overhead
        r = 3 if len(a) <= 4 else (2 if len(a) <= 16 else 1)
        r = int(min(r, max_depth - int(tdepth[st].max(initial=0))) if len(st) else 1)
        r = max(r, 1)
        m = 2 ** r
        kids = split_uniform(ctrl[st], r) if len(st) else ctrl[:0]
        frac = np.arange(m + 1) / m
        edges = a[st, None] + (b[st] - a[st])[:, None] * frac
        edges[:, 0], edges[:, -1] = a[st], b[st]
        subdivisions += len(st) * (m - 1) + len(sn)
        depth_reached = max(depth_reached, int(tdepth[st].max() + r) if len(st) else 0)
        ctrl = np.concatenate([ctrl[sn], ctrl[s2], kids])
        a = np.concatenate([a[sn], a[s2], edges[:, :-1].ravel()])
        b = np.concatenate([b[sn], b[s2], edges[:, 1:].ravel()])
        node = np.concatenate([ch[sn, 0], ch[s2, 1], np.repeat(node[st], m)])
        tdepth = np.concatenate([tdepth[sn], tdepth[s2], np.repeat(tdepth[st] + r, m)])
        eps = np.concatenate([eps[sn], eps[s2], stretch_bounds(kids) if len(kids) else eps[:0]])
        order = np.argsort(a, kind="stable")
        ctrl, a, b, node, tdepth, eps = ctrl[order], a[order], b[order], node[order], tdepth[order], eps[order]

    stats = CheckStats(hull_tests=hull_tests, subdivisions=subdivisions, max_depth=depth_reached)
    open_a = [float(a.min())] if len(a) else []
    stuck_before = [s for s in stuck_a if s < t_w]
    a_min = min(open_a + stuck_before, default=t_w if np.isfinite(t_w) else tb)
    seconds = perf_counter() - start
    if np.isfinite(t_w) and t_w - min(a_min, t_w) <= tolerance * span:
        t_free = min(a_min, t_w)
        return Certificate("collision", t_free if t_free > ta else None, t_w, ob_w, 0.0, stats,
                           seconds, (ta, tb))
    if np.isfinite(t_w):  # touching, but the first contact is not located within the tolerance
        return Certificate("undecided", a_min if a_min > ta else None, None, None, 0.0, stats,
                           seconds, (ta, tb))
    if stop == "free" and not stuck_before:
        return Certificate("free", tb, None, None, low if obstacles else np.inf, stats, seconds,
                           (ta, tb))
    mids = np.array(sorted(stuck_mid)[:32] or [0.5 * (ta + tb)])
    md = min(exact.min_distance(m) for m in evaluate_segments(br, C, mids))
    return Certificate("undecided", a_min if a_min > ta else None, None, None, float(md), stats,
                       perf_counter() - start, (ta, tb))


def certify_spatial(
    motion: Any,
    body: Solid | PreparedBody3D,
    obstacles: Sequence[Solid] | PreparedScene3D,
    *,
    tolerance: float = 1e-3,
    clearance: float = 0.0,
    max_depth: int = 30,
    max_items: int = 20_000,
    t_range: tuple[float, float] | None = None,
) -> Certificate:
    """Certified collision check of a spatial (or spherical) rational motion.

    Parameters
    ----------
    motion : SpatialMotion, SphericalMotion or (breaks, control)
        A motion is first made equal with positive weights (``with_positive_weights``) and split
        into Bezier segments; a ``(breaks (s+1,), control (s, k+1, 4, 4))`` pair is used as
        given (weights must be positive).
    body, obstacles, tolerance, clearance, max_depth, max_items, t_range
        See :func:`certify_bezier3d`.

    Returns
    -------
    Certificate
        ``free`` is certified: no position of the body over the range touches (or comes within
        ``clearance`` of) any obstacle.
    """
    start = perf_counter()
    if isinstance(motion, tuple):
        breaks, ctrl = motion
    else:
        breaks, ctrl = motion.with_positive_weights().bezier_segments()
    cert = certify_bezier3d(breaks, ctrl, body, obstacles, tolerance=tolerance,
                            clearance=clearance, max_depth=max_depth, max_items=max_items,
                            t_range=t_range)
    return Certificate(cert.verdict, cert.t_free, cert.t_hit, cert.obstacle, cert.min_distance,
                       cert.stats, perf_counter() - start, cert.t_range)


def scene_solids(scene: Any) -> tuple[Solid, list[Solid]]:
    """Body and obstacles of a spatial scene (duck-typed: ``scene.path``, ``scene.body`` and
    ``scene.obstacles`` with the fields of the scene loader's ``Shape``; geometry does not
    import planning).  Messages are prefixed with the scene path; mesh obstacles must be
    watertight."""
    from ratmotion.geometry.solids import solid_from_params

    def conv(shape: Any, where: str) -> Solid:
        try:
            return solid_from_params(shape.kind, mesh_path=shape.mesh_path, box=shape.box,
                                     radius=shape.radius, height=shape.height, pose=shape.pose,
                                     name=where)
        except InvalidInputError as error:
            raise InvalidInputError(*(f"{scene.path}: {p}" for p in error.problems)) from None

    body = conv(scene.body, "body")
    obstacles = [conv(s, f"obstacles[{i}]") for i, s in enumerate(scene.obstacles)]
    bad = [f"{scene.path}: obstacles[{i}].mesh: mesh is not watertight (fcl treats meshes as "
           f"triangle soups; an obstacle needs an inside)"
           for i, s in enumerate(obstacles) if s.kind == "mesh" and not s.watertight]
    if bad:
        raise InvalidInputError(*bad)
    return body, obstacles


def scene_motion3d(scene: Any) -> tuple[Any, dict | None]:
    """The spatial motion of a scene's ``[motion]`` (poses interpolated by
    ``interpolate_spatial_result``, or a motion JSON file) and the interpolation summary
    (None for a file)."""
    from ratmotion.motions.motion_json import read_motion
    from ratmotion.motions.spatial import interpolate_spatial_result

    sec = scene.motion
    if sec.file is not None:
        motion = read_motion(sec.file)
        control = getattr(motion, "control", None)
        if control is None or np.shape(control)[1:] != (4, 4):
            raise InvalidInputError(f"{scene.path}: motion.file: {sec.file} is not a spatial or "
                                    f"spherical motion")
        return motion, None
    res = interpolate_spatial_result(sec.poses, sec.times)
    return res.motion, res.as_dict()


def check_scene(scene: Any, *, tolerance: float = 1e-3,
                clearance: float = 0.0) -> tuple[Certificate, Any, dict | None]:
    """Certified check of a spatial scene: ``(certificate, motion, interpolation or None)``
    (the interface ``ratmotion check`` calls)."""
    body, obstacles = scene_solids(scene)
    motion, interp = scene_motion3d(scene)
    cert = certify_spatial(motion, body, obstacles, tolerance=tolerance, clearance=clearance)
    return cert, motion, interp
