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
  26-direction k-DOP, the direction to the part and GJK's points (with its simplex, so
  polytope pairs settle in a few steps and overlaps are found), batched over all pairs
  (:mod:`ratmotion.geometry.separation3d`).  GJK only proposes directions: a poor one makes
  a bound weaker, never wrong; a pair it leaves open counts as touching, and no fcl object
  is built for a hull.  A pair is clear when the bound exceeds
  the parts' rounding radius + the clearance + a rounding margin (a mesh obstacle that is not
  convex, solid or surface, is its triangles);
* certifies the piece free when every pair is clear, else tests the real body at sample times
  for a witness (:class:`~ratmotion.geometry.exact_scene.ExactScene`: fcl's exact geometries plus
  containment where a solid mesh is involved) and subdivides the time piece or the body's
  part hierarchy.

Early contacts are located before the whole motion is refined: the real body is tested at
the start and at ``EARLY_SAMPLES`` evenly spaced times (``EARLY_SAMPLES_MESH`` for a
non-convex mesh body) in one call; the first hit's bracket between the last free sample and
it is narrowed by more exact tests (:func:`_refine_witness`, to half the tolerance), and the
level loop starts from the pieces before it bisected toward the last free time, early first
(:func:`_graded_items`), so one level of hull tests usually certifies the prefix.  Exact tests
only ever give witnesses: the prefix is the hull tests' alone, and a contact missed between
samples (a thin obstacle) is found by the loop as before.  Items that start within the
tolerance before the witness are never tested (:func:`_moot`): the reported ``t_free`` is
then the start of the first of them at the latest, so the bracket ``[t_free, t_hit]`` is
certified and within the tolerance as documented, though often wider than the level loop's
own bisection would make it.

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
world units.  The rounding margin stays that of the world coordinates.  fcl tests witnesses
only, in the power-of-two frame of :class:`~ratmotion.geometry.exact_scene.ExactScene`.

Few items on a level cost about as much as many (numpy's per-call overhead), so a level of at
most ``LOOKAHEAD_ITEMS`` items tests their children with them and goes two levels down at
once, and one of at most ``NODE_PAIR_ITEMS`` splits body parts into their grandchildren.

Mesh semantics (:mod:`ratmotion.geometry.mesh_semantics`): non-convex bodies and obstacles enter the
bounds through their triangles only (a body's in a hierarchy whose root covers its hull), so a
``free`` verdict of the level loop proves that no triangle of the body ever meets an obstacle
part, and the volumes follow from ONE containment test at the start of the range
(:meth:`~ratmotion.geometry.exact_scene.ExactScene.contained`, part of the witness test at
``t_start``): a point of every connected part of the body against every solid mesh obstacle,
and a point of every connected part of every obstacle against a solid mesh body.  This is
complete: while the surfaces do not meet, each connected part of one surface stays in one
component of the other's complement (its winding number cannot change), and two volumes
whose surfaces do not meet intersect exactly when a part of one surface lies in the other
volume.  So the start test decides containment for the whole range, whatever the order of
the parts, and no hull needs a containment test of its own.  A surface (``solid = false``)
takes no containment: a body wholly inside a closed surface touches nothing.
"""

from __future__ import annotations

from collections import OrderedDict
from dataclasses import dataclass
from functools import lru_cache
from math import comb
from time import perf_counter
from typing import Any, NamedTuple, Sequence

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ratmotion.geometry.certify import Certificate, CheckStats
from ratmotion.geometry.hulls import _subdivision_matrices, evaluate_segments
from ratmotion.geometry.inputs import (check_integer, check_keywords, check_t_range, check_time_limit,
                                       spatial_obstacle_list, spatial_segments)
from ratmotion.geometry.pieces import BezierPieces, check_subdivision_options, checked_segments
from ratmotion.geometry.prepared3d import (
    PreparedBody3D,
    PreparedScene3D,
    prepare_body3d,
    prepare_scene3d,
    scene_key,
)
from ratmotion.geometry.separation3d import hull_dop_maxima, pair_lower_bounds
from ratmotion.geometry.solids import Solid
from ratmotion.errors import InvalidInputError
from ratmotion.motions.rational import sorted_unique
from ratmotion.motions.tolerances import require_in_range, rounding_margin

__all__ = [
    "certify_spatial",
    "certify_bezier3d",
    "control_points3d",
    "stretch_bounds",
    "Certificate",
    "CheckStats",
    "DEFAULT_TIME_LIMIT",
]

#: Default time budget of :func:`certify_spatial` in seconds: past it the check stops with
#: ``undecided`` and the certified-free prefix proved so far.
DEFAULT_TIME_LIMIT = 30.0

#: The clock of the time budget (seconds); tests replace it by a deterministic one.
_now = perf_counter

#: Probe of the broad phase beyond the reach, as a fraction of the body's diameter: obstacle
#: parts that near count toward the clearance bound of certified pieces (farther ones bound it
#: by reach + probe).
PROBE = 0.25
#: GJK steps of the batched bounds at most (polytope pairs settle in a few; a pair left open
#: counts as touching).
GJK_STEPS = 24

def control_points3d(ctrl: ArrayLike, verts: ArrayLike) -> NDArray[np.float64]:
    """Dehomogenized control positions ``(d_j + A_j v) / w_j`` of vertex sets.

    ctrl (n, k+1, 4, 4) weight first, verts (n, m, 3) -> (n, (k+1) m, 3).
    """
    C = np.asarray(ctrl, dtype=float)
    V = np.asarray(verts, dtype=float)
    num = np.matmul(V[:, None], C[:, :, 1:, 1:].transpose(0, 1, 3, 2)) + C[:, :, None, 1:, 0]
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
    Ab = A.reshape(n, 3 * k1, 3)  # rows (i, a): all blocks A_i A_j^T in one product per piece

    def blocks(M: NDArray) -> NDArray:  # (n, 3k+3, 3k+3) -> (n, (k+1)^2, 9), pair (i, j) major
        return M.reshape(n, k1, 3, k1, 3).transpose(0, 1, 3, 2, 4).reshape(n, k1 * k1, 9)

    P = blocks(np.matmul(Ab, Ab.transpose(0, 2, 1))) - ww * eye  # A_i A_j^T - w_i w_j I
    aA = np.abs(Ab)
    mag = blocks(np.matmul(aA, aA.transpose(0, 2, 1))) + np.abs(ww) * eye
    G = np.matmul(P.transpose(0, 2, 1), K)  # (n, 9, 2k+1): Bernstein coefficients of G(t)
    Mg = np.matmul(mag.transpose(0, 2, 1), K)
    g = np.abs(G).max(axis=2) + _STRETCH_ROUND * (k1 + 1) * Mg.max(axis=2)
    wmin = w.min(axis=1)
    return np.sqrt((g * g).sum(axis=1)) / (wmin * wmin) * (1 + 1e-12)


def _test_level(scene: PreparedScene3D, cover: NDArray, body_round: float, ctrl: NDArray,
                clearance: float, margin: float,
                probe: float, eps: NDArray | None = None,
                may_skip: NDArray | None = None) -> tuple[NDArray, NDArray]:
    """Hull tests of one level, all (piece, body part) hulls at once.  Returns ``touch`` (n,)
    and ``lower`` (n,): for clear items a certified lower bound on the distance of the body
    part under the piece to every obstacle.  A hull of ``may_skip`` (n,) bool whose broad
    phase would return more than ``CROWDED_PARTS`` parts is taken as touching, untested (the
    look-ahead's parents: their children are tested with them, and a hull near that many
    parts is seldom clear).

    A body part is ``hull(cover) + ball(rounding)``; under a linear block ``A/w`` whose
    singular values are at most ``sigma`` (:func:`stretch_bounds`) its image lies in the hull
    of the mapped cover grown by ``sigma * rounding`` (the hull of mapped vertices is exact
    for any affine map).  A hull is clear when every obstacle part is farther than ``reach =
    sigma * rounding + clearance + margin`` and the piece's stretch bound is below
    ``_STRETCH_MAX`` (containment is the start test's, see the module docstring).

    The broad phase is a k-d tree query over the parts' box centres per size class (radius:
    the hull's and the class's largest part's half diagonals plus reach plus ``probe``; a
    part not returned is farther than ``reach + probe``;
    :meth:`~ratmotion.geometry.prepared3d.PreparedScene3D.near_pairs`); box distances settle most pairs; the rest get batched
    separating-axis bounds (:func:`~ratmotion.geometry.separation3d.pair_lower_bounds`: the
    k-DOP, then GJK), and a pair those leave unsettled makes its hull touching.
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
    extra = hh + reach + probe  # (each size class adds its largest part's half diagonal)
    if may_skip is not None and may_skip.any():
        k = np.flatnonzero(may_skip & ~touch)
        touch[k] |= scene.count_near(mid[k], extra[k]) > CROWDED_PARTS
    q = np.flatnonzero(~touch)  # (touching hulls need no broad phase)
    pi, pj = scene.near_pairs(q, mid[q], extra[q])
    lower[:] = reach + probe  # every part not returned is farther
    if len(pi):
        gap = np.maximum(np.maximum(field.lo[pj] - hi[pi], lo[pi] - field.hi[pj]), 0.0)
        bound = np.sqrt(np.einsum("ij,ij->i", gap, gap))
        e = np.flatnonzero((bound <= reach[pi]) & ~touch[pi])
        if len(e):
            ei, ej, er = pi[e], pj[e], reach[pi[e]]
            hs, inv = np.unique(ei, return_inverse=True)  # the hulls with pairs left
            b2, ub = pair_lower_bounds(field, X[hs], inv, ej, er, dop_hull=hull_dop_maxima(X[hs]),
                                       dop_part=scene.dop_rows(ej), iterations=GJK_STEPS)
            bound[e] = np.maximum(bound[e], b2)
            # pairs GJK found within reach or overlapping, and the few it left open (not
            # converged, or converged to within rounding of the reach), are not certified
            touch[ei[~(bound[e] > er)]] = True  # (a NaN bound proves nothing)
        np.minimum.at(lower, pi, bound)
    return touch, lower - rounding


#: Obstacle sets prepared by :func:`certify_spatial` for plain sequences of solids or trimesh
#: meshes, by their content (:func:`~ratmotion.geometry.prepared3d.scene_key`: one hash of
#: every mesh per call; a mesh changed in place is prepared anew).  A planner's many checks in
#: one scene pass a prepared scene and hash nothing.
#: Evenly spaced times at which the real body is tested before the certified loop (early
#: contacts); they only ever give witnesses, never a free verdict.
EARLY_SAMPLES = 32
#: The same for a body that is a non-convex mesh, whose exact test (fcl's triangle tree and
#: the containment test) costs about ten times as much near an obstacle.
EARLY_SAMPLES_MESH = 8
#: Exact tests per call at most when the bracket of the first sampled contact is narrowed
#: (:func:`_refine_witness`), down to ``REFINE_FRACTION`` of the tolerance (a call costs
#: about as much as ten tests of a body near an obstacle).
REFINE_SAMPLES = 8
REFINE_FRACTION = 0.5
#: Where the loop also tests the real body in the bracket between the last time tested free
#: and the witness, each level (fractions of the bracket): items within the tolerance before
#: the witness are never tested (:func:`_moot`), so the witness itself must come closer to
#: the first contact when an item just before that band keeps touching (a graze).
_BRACKET_FRACTIONS = np.arange(1, 8) / 8
#: Pieces graded toward a witness (:func:`_graded_items`) are at least this fraction of the
#: tolerance long.
GRADED_MIN = 0.25
#: A level of hull tests that took at least this long (seconds) is followed by as many exact
#: tests of the real body as the same time buys (at the measured seconds per pose), spread
#: evenly over the touching pieces, up to ``BALANCE_SAMPLES`` inside each: where a hull test
#: costs much more than an exact one (tens of thousands of triangles on both sides), a contact
#: is found by the exact tests long before the hulls could locate it.
#: The same time is never more than what is left of the budget, nor more than
#: ``BALANCE_MAX`` poses in one call.  Which times get these tests depends on the clock, so the
#: same input can end with another (always valid) witness, bracket or verdict on another
#: machine or load.
BALANCE_SECONDS = 0.05
BALANCE_SAMPLES = 64
BALANCE_MAX = 4096

_SCENE_CACHE: "OrderedDict[tuple[str, ...], PreparedScene3D]" = OrderedDict()
SCENE_CACHE_SIZE = 8


def _prepared_scene(obstacles: Sequence[Solid] | PreparedScene3D) -> PreparedScene3D:
    if isinstance(obstacles, PreparedScene3D):
        return obstacles
    obs = tuple(spatial_obstacle_list(obstacles))
    key = scene_key(obs)
    hit = _SCENE_CACHE.get(key) if key is not None else None
    if hit is not None:
        _SCENE_CACHE.move_to_end(key)
        return hit
    prep = prepare_scene3d(obs)
    if key is not None:
        _SCENE_CACHE[key] = prep
        while len(_SCENE_CACHE) > SCENE_CACHE_SIZE:
            _SCENE_CACHE.popitem(last=False)
    return prep


@dataclass(frozen=True, eq=False)
class _Problem3D:
    """What one check works with: the motion's segments (for witnesses), the prepared scene
    and body, the frame ``x -> (x - centre) / fs`` of the hull bounds and the options in
    frame units."""

    br: NDArray
    C: NDArray
    scene: PreparedScene3D
    pbody: PreparedBody3D
    exact: Any
    fs: float
    margin: float
    clear_f: float
    probe: float
    body_round: float
    clearance: float
    tolerance: float
    max_depth: int
    max_items: int
    span: float
    deadline: float = float("inf")  # the time budget's end, on the clock ``_now``

    def hits_at(self, ts: NDArray) -> tuple[float, int]:
        """``(t, obstacle)`` of the earliest of sorted times ``ts`` where the real body
        touches an obstacle, ``(inf, -1)`` when none."""
        k, ob = self.exact.first_hit(evaluate_segments(self.br, self.C, ts), self.clearance)
        return (float(ts[k]), ob) if k >= 0 else (np.inf, -1)

    def timed_hits_at(self, ts: NDArray) -> tuple[float, int, float]:
        """:meth:`hits_at` and the seconds it took per pose tested (the first hit stops it)."""
        t0 = _now()
        t, ob = self.hits_at(ts)
        done = int(np.searchsorted(ts, t)) + 1 if np.isfinite(t) else ts.size
        return t, ob, (_now() - t0) / done


@dataclass(frozen=True, eq=False)
class _Items:
    """The (time piece, body part) items alive on a level: the pieces, their body nodes and
    the stretch bounds of their pieces (a body-part split keeps its piece's)."""

    pieces: BezierPieces
    node: NDArray
    eps: NDArray

    def __len__(self) -> int:
        return len(self.node)

    def keep(self, index: NDArray) -> "_Items":
        return _Items(self.pieces.keep(index), self.node[index], self.eps[index])


def _problem3d(breaks: ArrayLike, control: ArrayLike, body: Solid | PreparedBody3D,
               obstacles: Sequence[Solid] | PreparedScene3D, options: dict) -> tuple[_Problem3D, _Items]:
    """Check the inputs (naming the argument), prepare the scene and the body, and move the
    pieces into the scene's frame: hull bounds run in ``x -> (x - centre) / fs`` (``fs`` is a
    power of two, so the scaling is exact) with the rounding margin of the world coordinates
    in frame units: the project's one model,
    :func:`ratmotion.motions.tolerances.rounding_margin` at the depth limit, ``iterative``
    (separating-axis values along GJK's directions)."""
    check_subdivision_options(options["tolerance"], options["clearance"], options["max_depth"])
    C0 = np.asarray(control, dtype=float)
    if C0.ndim == 4 and C0.shape[2:] == (4, 4) and not (np.all(np.isfinite(C0)) and
                                                       np.all(np.isfinite(np.asarray(breaks, float)))):
        raise InvalidInputError("control: non-finite entries")
    br, C = checked_segments(breaks, C0, 4)
    proj = np.argwhere(C[:, :, 0, 1:] != 0)
    if len(proj):  # the weight of a point would depend on the point: not an affine map
        i, j, c = (int(x) for x in proj[0])
        raise InvalidInputError(f"control[{i}][{j}]: entry [0, {c + 1}] is {C[i, j, 0, c + 1]!r}; "
                                f"the first row must be [w, 0, 0, 0] exactly")
    ta, tb = check_t_range(options["t_range"], float(br[0]), float(br[-1]))
    pieces = BezierPieces.from_segments(br, C, (ta, tb))
    scene = _prepared_scene(obstacles)
    pbody = prepare_body3d(body)
    solid = pbody.solid
    clearance = float(options["clearance"])
    pos = control_points3d(pieces.control, np.broadcast_to(solid.core, (len(pieces),) + solid.core.shape))
    big = float(np.abs(pos).max())
    require_in_range(big)  # (children's positions stay in their parents' hulls)
    centre, fs = scene.centre, scene.scale
    ctrl = pieces.control.copy()
    ctrl[..., 1:, 0] = (ctrl[..., 1:, 0] - ctrl[..., :1, 0] * centre) / fs
    pieces = BezierPieces(ctrl, pieces.a, pieces.b, pieces.depth)
    pb = _Problem3D(br, C, scene, pbody, scene.exact(solid, pbody.key), fs,
                    float(rounding_margin(big + scene.world_abs + solid.diameter + clearance,
                                          degree=pieces.degree, depth=int(options["max_depth"]),
                                          iterative=True)) / fs,
                    clearance / fs, PROBE * solid.diameter / fs, pbody.rounding / fs, clearance,
                    float(options["tolerance"]), int(options["max_depth"]), int(options["max_items"]), tb - ta,
                    options["deadline"])
    return pb, _Items(pieces, np.zeros(len(pieces), dtype=np.int64), stretch_bounds(ctrl))


#: Stretch bounds at most this small pass from a time piece to its children unchanged (a
#: bound over a piece holds over its parts; recomputing one of a rigid motion's rounding
#: level gains nothing).
_STRETCH_INHERIT = 1e-6


#: Levels with at most this many items test their children along with them (a level's fixed
#: cost is most of its cost when items are few).
LOOKAHEAD_ITEMS = 4
#: A look-ahead parent whose broad phase returns more parts than this is not tested.
CROWDED_PARTS = 256
#: Levels with at most this many items split body parts into their grandchildren at once.
NODE_PAIR_ITEMS = 8


def _refine_witness(pb: _Problem3D, t_lo: float, t_w: float, ob_w: int) -> tuple[float, int, float]:
    """An earlier witness in the bracket ``(t_lo, t_w]`` of a sampled first contact (``t_lo``
    a time where the real body was tested free, ``t_w`` one where it touches ``ob_w``): up to
    ``REFINE_SAMPLES`` evenly spaced exact tests per call, the bracket narrowed to the first
    hit, until it is at most ``REFINE_FRACTION * tolerance * range`` wide (or past the time
    budget).  Returns the earliest witness ``(t, obstacle)`` found and the last time tested
    free before it.

    The tests only ever give witnesses (the real body touches there); the certified prefix is
    the hull tests' alone, so a contact missed between samples (a thin obstacle) costs time,
    never a wrong result: the loop finds it as it would without this step."""
    goal = REFINE_FRACTION * pb.tolerance * pb.span
    while t_w - t_lo > goal and _now() < pb.deadline:
        ratio = (t_w - t_lo) / goal  # (calls cost more than samples: as few samples as the calls allow)
        calls = int(np.ceil(np.log(ratio) / np.log(REFINE_SAMPLES + 1) - 1e-9))
        m = min(REFINE_SAMPLES, max(int(np.ceil(ratio ** (1.0 / max(calls, 1)))) - 1, 1))
        ts = t_lo + (t_w - t_lo) * np.arange(1, m + 1) / (m + 1)
        ts = ts[(ts > t_lo) & (ts < t_w)]
        if ts.size == 0:
            break
        t, ob = pb.hits_at(ts)
        if np.isfinite(t):
            k = int(np.searchsorted(ts, t))
            t_lo, t_w, ob_w = (float(ts[k - 1]) if k > 0 else t_lo), t, ob
        else:
            t_lo = float(ts[-1])
    return t_w, ob_w, t_lo


def _graded_items(pb: _Problem3D, items: _Items, t_w: float,
                  t_lo: float) -> tuple[_Items, float, int, int]:
    """The pieces of ``items`` (depth 0) before a witness at ``t_w``, bisected toward
    ``t_lo`` (the last time before it where the real body was tested free), early first.

    A piece is kept when it ends at ``t_lo`` or before and at most its own length before it,
    or starts at ``t_lo`` or later, or is at most ``GRADED_MIN * tolerance * range`` long, or
    is at the depth limit; a piece
    that is moot (:func:`_moot`: it starts within the tolerance before the witness, or after
    it) is dropped untested; any other is halved.  So about two pieces per power of two lie
    between the range and the tolerance, and one level of hull tests can certify the prefix
    up to the contact, which plain bisection reaches only level by level.

    The halves are those of midpoint de Casteljau splits exactly as :meth:`BezierPieces.split`
    makes them (the same subdivision matrices, one level at a time, and the same parameter
    arithmetic), at their depth below the segment, so the rounding margin and the depth limit
    mean what they mean in the loop.  Returns the pieces (sorted by start, whole body),
    ``open_from`` (the earliest start of moot pieces before the witness, inf if none), the
    number of halvings and the deepest piece's depth."""
    P = items.pieces
    tol = pb.tolerance * pb.span
    small = GRADED_MIN * tol
    length = P.b - P.a
    moot = _moot_start(pb, P.a, t_w)
    late = moot & (P.a < t_w)
    open_from = float(P.a[late].min()) if late.any() else np.inf
    # (a piece starting at t_lo or later is kept whole: the bracket (t_lo, t_w) is narrower than
    # the tolerance unless the budget stopped _refine_witness, and then grading it to the
    # tolerance would make (t_w - t_lo) / tolerance pieces)
    done = ~moot & ((length <= small) | ((P.b <= t_lo) & (length <= t_lo - P.b)) | (P.a >= t_lo)
                    | (P.depth >= pb.max_depth))
    split = np.flatnonzero(~moot & ~done)
    keep = np.flatnonzero(done)
    if len(split) == 0:
        return items.keep(keep), open_from, 0, int(P.depth[keep].max(initial=0))
    k1 = P.control.shape[1]
    S = _subdivision_matrices(k1 - 1, 1)  # left and right halves, as BezierPieces.split
    src: list[int] = []
    ctrl: list[NDArray] = []
    ends: list[tuple[float, float, int]] = []
    halvings = 0
    for i in split.tolist():
        stack = [(float(P.a[i]), float(P.b[i]), int(P.depth[i]), P.control[i].reshape(k1, -1))]
        while stack:
            a, b, d, X = stack.pop()
            if _moot_start(pb, a, t_w):
                if a < t_w:
                    open_from = min(open_from, a)
                continue
            if b - a <= small or (b <= t_lo and b - a <= t_lo - b) or a >= t_lo or d >= pb.max_depth:
                src.append(i)
                ctrl.append(X)
                ends.append((a, b, d))
                continue
            m = a + (b - a) * 0.5
            halvings += 1
            stack.append((m, b, d + 1, S[1] @ X))
            stack.append((a, m, d + 1, S[0] @ X))
    e = np.array(ends).reshape(-1, 3)
    graded = BezierPieces(np.array(ctrl).reshape((len(ctrl),) + P.control.shape[1:]), e[:, 0], e[:, 1],
                          e[:, 2].astype(np.int64))
    src = np.array(src, dtype=np.int64)
    pieces = BezierPieces.concat([P.keep(keep), graded])
    node = np.concatenate([items.node[keep], items.node[src]])
    eps = np.concatenate([items.eps[keep], _children_stretch_at(items.eps[src], graded)])
    order = np.argsort(pieces.a, kind="stable")
    return (_Items(pieces, node, eps).keep(order), open_from, halvings,
            int(pieces.depth.max(initial=0)))


def _children_stretch_at(eps: NDArray, kids: BezierPieces) -> NDArray:
    """Stretch bounds of pieces ``kids`` cut from pieces of stretch bound ``eps`` (one each):
    the parent's where it is at most ``_STRETCH_INHERIT``, else :func:`stretch_bounds` of the
    piece (a bound over a piece holds over its parts)."""
    out = np.array(eps, dtype=float)
    redo = np.flatnonzero(out > _STRETCH_INHERIT)
    if len(redo):
        out[redo] = stretch_bounds(kids.control[redo])
    return out


def _children_stretch(eps: NDArray, kids: BezierPieces, per: int) -> NDArray:
    """Stretch bounds of the children ``kids`` (``per`` consecutive children of each piece of
    stretch bound ``eps``): the parent's where it is at most ``_STRETCH_INHERIT``, else
    :func:`stretch_bounds` of the child."""
    out = np.repeat(eps, per)
    redo = np.flatnonzero(out > _STRETCH_INHERIT)
    if len(redo):
        out[redo] = stretch_bounds(kids.control[redo])
    return out


def _subdivide(pb: _Problem3D, items: _Items, witnessed: bool) -> tuple[_Items, NDArray, NDArray]:
    """The children of touching items, the body part or the time piece of each split, the
    time piece into ``2^r`` at once when few are left (saving per-level overhead).

    Before a witness is found (proving ``free``), the body part is split when it is larger
    than the bulge of its piece (how far the control positions of its cover stray from their
    chords): halving the time piece shrinks the bulge but leaves the union of the halves'
    hulls that of a straight sweep, so near a long straight pass only body splits bring the
    covers off an obstacle.  Once a witness is found (locating the first contact), the body
    part is split only when it is larger than the travel of its centre over the piece: a
    part whose sweep really meets the obstacle touches however finely it is split, and only
    time splits bring the certified prefix up to the contact.  Returns the children (sorted
    by start), which items are stuck at the depth limit (neither can be split) and the
    parent of each child."""
    ch = pb.pbody.children[items.node]
    cover, centre, size = pb.pbody.covers(items.node)
    depth = items.pieces.depth
    if witnessed:
        reach = np.ptp(control_points3d(items.pieces.control, centre[:, None, :] / pb.fs), axis=1).max(axis=1)
    else:
        reach = _bulge(items.pieces.control, cover / pb.fs)
    split_node = (ch[:, 0] >= 0) & ((size > reach * pb.fs) | (depth >= pb.max_depth))
    split_time = ~split_node & (depth < pb.max_depth)
    sn, st = np.flatnonzero(split_node), np.flatnonzero(split_time)
    n = len(items)
    r = 4 if n <= 4 else (2 if n <= 16 else 1)
    r = max(int(min(r, pb.max_depth - int(depth[st].max(initial=0))) if len(st) else 1), 1)
    src, nodes = sn, items.node[sn]
    for _ in range(2 if n <= NODE_PAIR_ITEMS else 1):  # (few items: to the grandchildren at once)
        kids_of = pb.pbody.children[nodes]
        inner = kids_of[:, 0] >= 0
        two = inner & (kids_of[:, 1] != kids_of[:, 0])  # (an odd last node has one child)
        src = np.concatenate([src[~inner], src[inner], src[two]])
        nodes = np.concatenate([nodes[~inner], kids_of[inner, 0], kids_of[two, 1]])
    same = items.keep(src)
    kids = items.keep(st).pieces
    kids = kids.split(r) if len(st) else kids
    children = _Items(BezierPieces.concat([same.pieces, kids]),
                      np.concatenate([nodes, np.repeat(items.node[st], 2**r)]),
                      np.concatenate([same.eps, _children_stretch(items.eps[st], kids, 2**r)]))
    order = np.argsort(children.pieces.a, kind="stable")
    parent = np.concatenate([src, np.repeat(st, 2**r)])[order]
    return children.keep(order), ~split_node & ~split_time, parent


def _splits(parent: NDArray, n: int, of: NDArray | None = None) -> int:
    """Subdivisions that made the children of ``parent`` (index per child) from ``n`` items:
    each split item's child count less one, over the items ``of`` (default all)."""
    per = np.bincount(parent, minlength=n)
    split = per > 0 if of is None else of & (per > 0)
    return int((per - 1)[split].sum())


def _moot_start(pb: _Problem3D, a: Any, t_w: float) -> Any:
    """Whether an item starting at ``a`` (a float or an array) is moot given a witness at
    ``t_w``: ``t_w - a <= tolerance * range``, the loop's own test of a located contact."""
    return t_w - a <= pb.tolerance * pb.span


def _moot(pb: _Problem3D, items: _Items, t_w: float, open_from: float) -> tuple[_Items, float]:
    """The items that can still matter, and the earliest start of those that cannot.

    With a witness at ``t_w`` the check ends once every item starting more than the
    tolerance before it is certified (``t_w - a <= tolerance * range`` for the start ``a``
    of the earliest item left): items starting later (those after the witness included)
    never need a hull test.  They are dropped; the earliest start among those before the
    witness is kept in ``open_from`` (returned), where the certified prefix ends at the
    latest, so the bracket ``[t_free, t_hit]`` reported stays within the tolerance."""
    if not np.isfinite(t_w):
        return items, open_from
    a = items.pieces.a
    moot = _moot_start(pb, a, t_w)
    if not moot.any():
        return items, open_from
    late = moot & (a < t_w)
    if late.any():
        open_from = min(open_from, float(a[late].min()))
    return items.keep(~moot), open_from


class _LoopEnd(NamedTuple):
    """Where the level loop stopped: ``stop`` ("free", "collision" or "limit"), the items
    left, the witness ``(t_w, ob_w)`` ((inf, -1) without), the starts and midpoints of items
    stuck at the depth limit, the lowest clearance bound of certified items (world units),
    the stats and the earliest start of moot items dropped untested (:func:`_moot`)."""

    stop: str
    items: _Items
    t_w: float
    ob_w: int
    stuck_a: list
    stuck_mid: list
    low: float
    stats: CheckStats
    open_from: float = np.inf


def _balanced_times(pieces: BezierPieces, level_s: float, pose_s: float,
                    left_s: float = np.inf) -> NDArray:
    """Times inside ``pieces`` for exact tests costing about ``min(level_s, left_s)`` seconds
    at ``pose_s`` per pose (beyond their ends and midpoints, which are tested anyway), at most
    :data:`BALANCE_MAX` in all: none when a level was cheaper than :data:`BALANCE_SECONDS`
    or the budget is spent (``left_s``: seconds left of it)."""
    spend = min(level_s, left_s)
    if level_s < BALANCE_SECONDS or not spend > 0 or not pose_s > 0 or len(pieces) == 0:
        return np.empty(0)
    m = int(min(BALANCE_SAMPLES, spend / (pose_s * len(pieces)) - 3, BALANCE_MAX // len(pieces)))
    if m < 1:
        return np.empty(0)
    f = np.arange(1, m + 1) / (m + 1)
    return (pieces.a[:, None] + (pieces.b - pieces.a)[:, None] * f).ravel()


def _verdict_loop(pb: _Problem3D, items: _Items, t_w: float, ob_w: int, open_from: float = np.inf,
                  tested: NDArray | None = None, pose_s: float = 0.0) -> _LoopEnd:
    """Level by level: drop the items that cannot matter (:func:`_moot`), test the rest
    (:func:`_test_level`), keep the touching ones, look for an earlier witness at their ends
    and midpoints, and subdivide them (:func:`_subdivide`).  ``open_from``: the start of
    moot items dropped before the loop (:func:`_graded_items`); ``tested``: times already
    tested free (default the range's start)."""
    hull_tests = subdivisions = depth_reached = 0
    tested = items.pieces.a[:1].copy() if tested is None else tested
    low = np.inf
    level_s = 0.0
    stuck_a: list[float] = []
    stuck_mid: list[float] = []

    def note_stuck(stuck: _Items) -> None:  # (items at the depth limit that cannot be split)
        stuck_a.extend(stuck.pieces.a.tolist())
        stuck_mid.extend((0.5 * (stuck.pieces.a + stuck.pieces.b)).tolist())

    stop = "free"
    while len(items):
        items, open_from = _moot(pb, items, t_w, open_from)
        if len(items) == 0:
            break
        a_min = min(float(items.pieces.a.min()), min(stuck_a, default=np.inf), open_from)
        if np.isfinite(t_w) and t_w - a_min <= pb.tolerance * pb.span:
            stop = "collision"
            break
        if len(items) > pb.max_items or _now() >= pb.deadline:  # (past the time budget: undecided)
            stop = "limit"
            break
        look = len(items) <= LOOKAHEAD_ITEMS
        if look:  # few items: test their children with them, two levels for one's overhead
            kids, kid_stuck, parent = _subdivide(pb, items, bool(np.isfinite(t_w)))
            look = len(items) + len(kids) <= pb.max_items  # (the limit holds for hulls tested)
        if look:
            both = _Items(BezierPieces.concat([items.pieces, kids.pieces]),
                          np.concatenate([items.node, kids.node]), np.concatenate([items.eps, kids.eps]))
        else:
            both = items
        skip = np.concatenate([np.ones(len(items), bool), np.zeros(len(both) - len(items), bool)]) if look else None
        t_level = _now()
        touch, lower = _test_level(pb.scene, pb.pbody.covers(both.node)[0] / pb.fs, pb.body_round,
                                   both.pieces.control, pb.clear_f, pb.margin, pb.probe, both.eps, skip)
        level_s = _now() - t_level
        hull_tests += len(both)
        n = len(items)
        if look:  # the children of touching items stand for them; those of clear ones are moot
            counted = np.concatenate([np.ones(n, bool), touch[:n][parent]])
        else:
            counted = np.ones(n, bool)
        clear = counted & ~touch
        if clear.any():
            low = min(low, (float(lower[clear].min()) - pb.margin) * pb.fs)
        if look:
            hit = touch[:n]
            note_stuck(items.keep(hit & kid_stuck))
            subdivisions += _splits(parent, n, hit)
            used = hit[parent]  # (the children that stand for touching items, clear or not)
            depth_reached = max(depth_reached, int(kids.pieces.depth[used].max(initial=0)))
            items = kids.keep(used & touch[n:])
        else:
            items = items.keep(touch)
        items, open_from = _moot(pb, items, t_w, open_from)
        if len(items) == 0:
            break
        ts = items.pieces.sample_times()
        extra = _balanced_times(items.pieces, level_s, pose_s, pb.deadline - _now())
        if extra.size:
            ts = sorted_unique(np.concatenate([ts, extra]))
        if np.isfinite(t_w):  # (and the witness's own bracket: an earlier witness moves the moot band)
            free = tested[tested < t_w]  # (all tested free: first_hit stops at the first hit)
            if free.size:
                lo = float(free.max())
                ts = sorted_unique(np.concatenate([ts, lo + (t_w - lo) * _BRACKET_FRACTIONS]))
        ts = ts[(ts < t_w) & ~np.isin(ts, tested)]  # (body-part splits keep their times)
        tested = np.union1d(tested, ts)
        if ts.size:
            t, ob, pose_s = pb.timed_hits_at(ts)
            if np.isfinite(t):
                t_w, ob_w = t, ob
        items, open_from = _moot(pb, items, t_w, open_from)
        if len(items) == 0:
            break
        a_min = min(float(items.pieces.a.min()), min(stuck_a, default=np.inf), open_from)
        if np.isfinite(t_w) and t_w - a_min <= pb.tolerance * pb.span:
            stop = "collision"  # (located: no split needed)
            break
        prev = items
        items, is_stuck, parent = _subdivide(pb, prev, bool(np.isfinite(t_w)))
        subdivisions += _splits(parent, len(prev))
        depth_reached = max(depth_reached, int(items.pieces.depth.max(initial=0)))
        note_stuck(prev.keep(is_stuck))
    stats = CheckStats(hull_tests=hull_tests, subdivisions=subdivisions, max_depth=depth_reached)
    return _LoopEnd(stop, items, t_w, ob_w, stuck_a, stuck_mid, low, stats, open_from)


def _certificate(pb: _Problem3D, end: _LoopEnd, t_range: tuple[float, float], start: float) -> Certificate:
    """The verdict of a finished loop: ``collision`` when the witness is within the
    tolerance of the certified prefix, ``undecided`` when touching but not located (distance
    0) or when the item or depth limit stopped the loop (fcl's distance of the real body at
    up to 32 stuck midpoints), else ``free`` with the clearance bound."""
    ta, tb = t_range
    t_w, ob_w, stats = end.t_w, end.ob_w, end.stats
    open_a = ([float(end.items.pieces.a.min())] if len(end.items) else []) + \
        ([end.open_from] if np.isfinite(end.open_from) else [])
    stuck_before = [s for s in end.stuck_a if s < t_w]
    a_min = min(open_a + stuck_before, default=t_w if np.isfinite(t_w) else tb)
    seconds = _now() - start
    if np.isfinite(t_w) and t_w - min(a_min, t_w) <= pb.tolerance * pb.span:
        t_free = min(a_min, t_w)
        return Certificate("collision", t_free if t_free > ta else None, t_w, ob_w, 0.0, stats, seconds, t_range)
    if np.isfinite(t_w):  # touching, but the first contact is not located within the tolerance
        return Certificate("undecided", a_min if a_min > ta else None, None, None, 0.0, stats, seconds, t_range)
    if end.stop == "free" and not stuck_before:
        return Certificate("free", tb, None, None, end.low if len(pb.scene) else np.inf, stats, seconds, t_range)
    mids = np.array(sorted(end.stuck_mid)[:32] or [0.5 * (ta + tb)])
    md = min(pb.exact.min_distance(m) for m in evaluate_segments(pb.br, pb.C, mids))
    return Certificate("undecided", a_min if a_min > ta else None, None, None, float(md), stats,
                       _now() - start, t_range)


def certify_bezier3d(
    breaks: ArrayLike,
    control: ArrayLike,
    body: Solid | PreparedBody3D,
    obstacles: Sequence[Solid] | PreparedScene3D,
    *,
    tolerance: float = 1e-3,
    clearance: float = 0.0,
    max_depth: int = 30,
    max_items: int = 20_000,
    t_range: tuple[float, float] | None = None,
    time_limit: float = DEFAULT_TIME_LIMIT,
) -> Certificate:
    """Certified check of the spatial motion given by Bezier segments (functional core).

    Parameters
    ----------
    breaks : (s+1,) array
        Segment boundaries.
    control : (s, k+1, 4, 4) array
        Bezier control matrices, weight first, all weights > 0.
    body : Solid or PreparedBody3D
        The moving body in its own frame (a trimesh mesh is converted with the default
        semantics; prepared by :func:`~ratmotion.geometry.prepared3d.prepare_body3d`, which
        caches by content).
    obstacles : sequence of Solid or PreparedScene3D
        In the world frame, solids or surfaces (:mod:`ratmotion.geometry.mesh_semantics`).  A plain
        sequence is prepared (:func:`~ratmotion.geometry.prepared3d.prepare_scene3d`) and kept
        for later calls with the same content; pass a prepared scene to control its lifetime
        (and skip the hashing).
    tolerance : float
        Allowed gap ``t_hit - t_free`` as a fraction of the checked range, in (0, 1).
    clearance : float
        Obstacles are grown by this distance (>= 0).
    max_depth : int
        Maximum number of bisections of one Bezier segment.
    max_items : int
        Maximum number of (piece, part) hulls alive on one level.
    t_range : (a, b), optional
        Sub-range to certify (default: the whole motion): exactly two finite numbers
        ``a < b`` within the motion's range.
    time_limit : float
        Time budget in seconds (default :data:`DEFAULT_TIME_LIMIT`; ``inf``: none): past it
        the check ends after its current level with ``undecided`` and the prefix certified so
        far.

    Returns
    -------
    Certificate
        Same verdicts and fields as the planar check; ``stats.hull_tests`` counts
        (piece, part) hulls given to the hull tests (look-ahead children included, and
        look-ahead parents taken as touching for a crowded broad phase).
    """
    start = _now()
    check_integer("max_items", max_items, low=1)
    pb, items = _problem3d(breaks, control, body, obstacles,
                           dict(tolerance=tolerance, clearance=clearance, max_depth=max_depth,
                                max_items=max_items, t_range=t_range,
                                deadline=start + check_time_limit(time_limit)))
    ta, tb = float(items.pieces.a.min()), float(items.pieces.b.max())  # the range's ends, exactly
    # An early contact is found before the whole motion is refined: the real body is tested
    # at the start (with the containment test that decides the volumes, see the module
    # docstring) and at a few evenly spaced times, in one call; a free motion pays these few
    # tests.  The earliest hit is then located by exact tests in its bracket, and the certified
    # loop starts from pieces graded toward it (early first, small only near the contact).
    solid = pb.pbody.solid
    early = EARLY_SAMPLES_MESH if solid.kind == "mesh" and not solid.convex else EARLY_SAMPLES
    ts = ta + (tb - ta) * np.arange(early + 1) / early
    ts[0], ts[-1] = ta, tb
    t_w, ob_w, pose_s = pb.timed_hits_at(ts)
    if t_w == ta:
        return Certificate("collision", None, t_w, ob_w, 0.0, CheckStats(0, 0, 0), _now() - start, (ta, tb))
    if not np.isfinite(t_w):
        return _certificate(pb, _verdict_loop(pb, items, t_w, ob_w, tested=ts, pose_s=pose_s), (ta, tb), start)
    k = int(np.searchsorted(ts, t_w))
    t_w, ob_w, t_lo = _refine_witness(pb, float(ts[k - 1]), t_w, ob_w)
    items, open_from, halvings, depth = _graded_items(pb, items, t_w, t_lo)
    end = _verdict_loop(pb, items, t_w, ob_w, open_from, sorted_unique(np.append(ts[:k], t_lo)), pose_s)
    s0 = end.stats
    end = end._replace(stats=CheckStats(s0.hull_tests, s0.subdivisions + halvings, max(s0.max_depth, depth)))
    return _certificate(pb, end, (ta, tb), start)


def certify_spatial(motion: Any, body: Solid | PreparedBody3D, obstacles: Sequence[Solid] | PreparedScene3D,
                    **options: Any) -> Certificate:
    """Certified collision check of a spatial (or spherical) rational motion.

    Parameters
    ----------
    motion : SpatialMotion, SphericalMotion or (breaks, control)
        A motion is first made equal with positive weights (``with_positive_weights``) and split
        into Bezier segments; a ``(breaks (s+1,), control (s, k+1, 4, 4))`` pair is used as
        given (weights must be positive).
    body, obstacles
        See :func:`certify_bezier3d`.
    **options
        ``tolerance``, ``clearance``, ``max_depth``, ``max_items``, ``t_range``,
        ``time_limit`` of :func:`certify_bezier3d` (keywords; an unknown name is refused,
        with the closest known one).

    Returns
    -------
    Certificate
        ``free`` is certified: no position of the body over the range touches (or comes within
        ``clearance`` of) any obstacle.
    """
    start = perf_counter()
    check_keywords(options, ("tolerance", "clearance", "max_depth", "max_items", "t_range", "time_limit"),
                   "certify_spatial")
    breaks, ctrl = spatial_segments(motion)
    cert = certify_bezier3d(breaks, ctrl, body, obstacles, **options)
    return Certificate(cert.verdict, cert.t_free, cert.t_hit, cert.obstacle, cert.min_distance,
                       cert.stats, perf_counter() - start, cert.t_range)
