"""Problem 2 of §5 (ASME 1998): a spherical four-bar approximating given displacements or a
NURBS motion (Ravani and Roth's curve fitting), and the order and branch defects.

:func:`fit_dyads` fits RR dyads by least squares on eq. 16 (or, with ``residual="normal"``, on
the normal distance of :mod:`ratmotion.motions.fourbar_fit`) with a deterministic global search
in the data's own frames (:func:`canonical_frames`); :func:`synthesize_fourbar` picks the best
pair of dyads by branch and bound (:class:`FourBarSynthesis`), :func:`synthesize_from_motion`
takes a NURBS motion as the input (:data:`MOTION_FITS`, :func:`motion_samples`) and
:func:`synthesize_resampled` is the paper's example (§6: a spline through the displacements,
resampled, then problem 2).  Defects are decided from the linkage with either dyad as the input
(:func:`reach_order`, :func:`branch_defects`, :func:`orient_linkage`).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.spatial import cKDTree
from scipy.spatial.transform import Rotation

from ratmotion.errors import InvalidInputError
from .fourbar import Dyad, NearestPositions, SphericalFourBar, _normalize_quats, _ro, dyad_distance, image_distance
from .fourbar_fit import _cross, _damping_step, _tangent_basis, _unit, check_residual, refine_normal
from .quaternion import quaternion_to_matrix
from .spatial import SphericalMotion, interpolate_spherical

__all__ = [
    "canonical_frames",
    "START_SEPARATION",
    "PIVOT_SPREAD_MIN",
    "fit_dyads",
    "reach_order",
    "branch_defects",
    "orient_linkage",
    "FourBarSynthesis",
    "synthesize_fourbar",
    "synthesize_resampled",
    "MOTION_FITS",
    "motion_samples",
    "synthesize_from_motion",
]


def _plane_fit(pts: NDArray, w: NDArray | None = None) -> tuple[NDArray, NDArray, NDArray]:
    """Best circle ``m . x = c`` through points (K, N, 3) on the sphere (weights ``w`` (N,),
    default 1): ``m`` the smallest eigenvector of the weighted scatter matrix, ``c`` the
    weighted mean of ``m . x``; returns (m, c, weighted sum of squares)."""
    w = np.ones(pts.shape[1]) if w is None else w
    mean = np.einsum("n,kni->ki", w, pts)[:, None, :] / np.sum(w)
    d = pts - mean
    s = np.einsum("n,kni,knj->kij", w, d, d)
    w, v = np.linalg.eigh(s)
    m = v[..., :, 0]
    c = np.einsum("ki,ki->k", mean[:, 0, :], m)
    return m, c, w[:, 0]


def _fibonacci_sphere(n: int) -> NDArray:
    i = np.arange(n) + 0.5
    z = 1.0 - 2.0 * i / n
    r = np.sqrt(1.0 - z * z)
    phi = np.pi * (1.0 + np.sqrt(5.0)) * i
    return np.stack([r * np.cos(phi), r * np.sin(phi), z], -1)


def _lm_dyads(rot: NDArray, p: NDArray, w: NDArray, iters: int = 200):
    """Batched Levenberg-Marquardt on the moving pivots alone (variable projection): for each
    start (K,) the residuals ``sqrt(w_i) ((R_i p) . m - c)`` (eq. 16) with ``(m, c)`` the best
    plane fit of the points ``R_i p`` (:func:`_plane_fit`), so that the objective is ``E(p)``;
    the Jacobian is Kaufman's, the one with respect to ``p`` projected off the span of the
    derivatives with respect to ``(m, c)``; steps in the tangent plane at ``p``.

    Eliminating ``(m, c)`` removes the narrow curved valley in which a joint iteration on
    ``(p, m, c)`` crawls when the displacements span a small range of rotations.  Every start
    runs on its own: it stops (and is no longer updated) once its objective no longer
    decreases, so its result does not depend on the other starts of the batch.

    Returns ``(p, m, c, E)``, each with a leading axis K.
    """
    k, n = len(p), rot.shape[0]
    sw = np.sqrt(w)
    lam = np.full(k, 1e-3)

    def fit(p):
        pts = np.einsum("nij,kj->kni", rot, p)
        m, c, _ = _plane_fit(pts, w)
        # the objective from the residuals themselves (the eigenvalue is only accurate to
        # rounding of the scatter matrix's largest entries)
        r = np.einsum("kni,ki->kn", pts, m) - c[:, None]
        return pts, m, c, np.einsum("n,kn->k", w, r * r)

    pts, m, c, e = fit(p)
    active = np.ones(k, dtype=bool)
    ridge = 1e-30 * np.eye(3)
    for _ in range(iters):
        r = sw * (np.einsum("kni,ki->kn", pts, m) - c[:, None])
        tp, tm = _tangent_basis(p), _tangent_basis(m)
        jp = np.einsum("nji,kj,kia->kna", rot, m, tp) * sw[None, :, None]  # d r / d p: R_i^T m
        jmc = np.concatenate([np.einsum("kni,kia->kna", pts, tm), -np.ones((k, n, 1))], 2) * sw[None, :, None]
        coef = np.linalg.solve(np.einsum("kna,knb->kab", jmc, jmc) + ridge, np.einsum("kna,knb->kab", jmc, jp))
        jr = jp - np.einsum("kna,kab->knb", jmc, coef)
        jtj = np.einsum("kna,knb->kab", jr, jr)
        jtr = np.einsum("kna,kn->ka", jr, r)
        h = jtj + lam[:, None, None] * (np.eye(2) * np.einsum("kaa->ka", jtj)[:, :, None]) + ridge[:2, :2]
        step = -np.linalg.solve(h, jtr[..., None])[..., 0]
        pn = _unit(p + np.einsum("kia,ka->ki", tp, step))
        ptsn, mn, cn, en = fit(pn)
        ok = (en < e) & active
        p = np.where(ok[:, None], pn, p)
        m = np.where(ok[:, None], mn, m)
        c = np.where(ok, cn, c)
        pts = np.where(ok[:, None, None], ptsn, pts)
        e, lam, active = _damping_step(ok, e, en, lam, active)
        if not np.any(active):
            break
    return p, m, c, e


def canonical_frames(quats: ArrayLike, weights: ArrayLike | None = None) -> tuple[NDArray, NDArray]:
    """Rotations ``(A, B)`` taking displacements to a frame fixed by the data themselves.

    With ``R_i`` the rotations of ``quats`` (N, 4), the canonical displacements are
    ``A R_i B``: world coordinates ``x_c = A x``, body coordinates ``p_c = B^T p``.  If the
    displacements are given in other frames, ``W R_i V`` (a fixed-frame rotation ``W`` and a
    body-frame rotation ``V``), the canonical ones are the same (``A' = A W^T``,
    ``B' = V^T B``), so a fit done on them, mapped back by ``m = A^T m_c`` and ``p = B p_c``,
    rotates with the frames.

    ``R_bar``: the weighted mean rotation, the eigenvector of the largest eigenvalue of
    ``sum_i w_i q_i q_i^T`` (sign-free); ``w_i``: the rotation vectors of ``R_bar^T R_i``
    (body vectors: a body rotation ``V`` maps them to ``V^T w_i``).  The columns of ``B`` are
    the eigenvectors of ``sum_i w_i w_i w_i^T`` (largest eigenvalue first), the first two
    signed so that the third moment ``sum_i w_i (e_k . w_i)^3`` is >= 0, the third their cross
    product; ``A = B^T R_bar^T``.  Ties (equal eigenvalues, a vanishing third moment) leave the
    choice to rounding: displacements all about one axis, or symmetric about the mean.
    """
    q = _normalize_quats(quats)
    w = _weights(weights, len(q))
    _, vec = np.linalg.eigh(np.einsum("n,ni,nj->ij", w, q, q))
    mean = Rotation.from_quat(vec[:, -1])
    om = (mean.inv() * Rotation.from_quat(q)).as_rotvec()
    _, e = np.linalg.eigh(np.einsum("n,ni,nj->ij", w, om, om))
    e = e[:, ::-1]
    third = np.einsum("n,nk->k", w, (om @ e) ** 3)
    e1 = e[:, 0] * (1.0 if third[0] >= 0 else -1.0)
    e2 = e[:, 1] * (1.0 if third[1] >= 0 else -1.0)
    b = np.stack([e1, e2, _cross(e1, e2)], -1)
    a = b.T @ mean.as_matrix().T
    return a, b


def _start_pivots(gp: NDArray, e: NDArray, separation: float) -> NDArray:
    """Indices of grid pivots ``gp`` (on a hemisphere: ``p`` and ``-p`` are one pivot of ``E``)
    as starts: first the local minima of ``E`` over the 8 nearest grid neighbours, then the
    other grid pivots, each group in increasing ``E``, every pivot kept only if it is at least
    ``separation`` (radians, as lines) from every pivot kept before it (greedy)."""
    n = len(gp)
    tree = cKDTree(np.concatenate([gp, -gp]))
    ee = np.concatenate([e, e])
    _, nb = tree.query(gp, k=9)
    is_min = np.all(e[:, None] <= ee[nb[:, 1:]], axis=1)
    order = np.lexsort((e, ~is_min))  # minima first, each group by E
    chord = 2.0 * np.sin(min(float(separation), np.pi / 2) / 2.0)
    near = tree.query_ball_point(gp, chord)
    free = np.ones(n, dtype=bool)
    out = []
    for i in order:
        if free[i]:
            out.append(i)
            free[np.mod(near[i], n)] = False
    return np.array(out, dtype=int)


def _distinct_dyads(m: NDArray, p: NDArray, c: NDArray, ok: NDArray, tol: float = 1e-5) -> NDArray:
    """Indices of the dyads ``(m_k, p_k, arccos c_k)`` with ``ok``, in their given order,
    without those within ``tol`` of an earlier one modulo the equivalences
    (:func:`~ratmotion.motions.fourbar.dyad_distance`), and without link angles of 0 or pi.  An earlier dyad is never
    replaced by a later one, so the dyads kept from a prefix of the input are a prefix of
    those kept from all of it."""
    ok = ok & (np.abs(c) < 1.0 - 1e-9)
    rho = np.arccos(np.clip(c, -1.0, 1.0))
    kept: list[int] = []
    for i in np.flatnonzero(ok):
        if kept:
            j = np.array(kept)
            best = np.full(len(j), np.inf)
            for sm, sp, flip in ((1, 1, False), (1, -1, True), (-1, 1, True), (-1, -1, False)):
                r = np.pi - rho[i] if flip else rho[i]
                d = np.maximum(np.maximum(np.linalg.norm(sm * m[i] - m[j], axis=1),
                                          np.linalg.norm(sp * p[i] - p[j], axis=1)), np.abs(r - rho[j]))
                best = np.minimum(best, d)
            if np.min(best) < tol:
                continue
        kept.append(int(i))
    return np.array(kept, dtype=int)


#: Angular separation (radians) of the grid pivots that start the global search of
#: :func:`fit_dyads`.
START_SEPARATION = np.radians(6.0)
#: A dyad is dropped by :func:`fit_dyads` when the points ``R_i p`` of its moving pivot, or the
#: points ``R_i^T m`` of its fixed pivot, stay within this RMS distance of their mean: the
#: other pivot is then free (any pivot at the right angle fits).
PIVOT_SPREAD_MIN = 1e-7


def _spread(pts: NDArray) -> NDArray:
    """RMS distance of points (K, N, 3) from their mean, per K."""
    d = pts - np.mean(pts, axis=1, keepdims=True)
    return np.sqrt(np.mean(np.sum(d * d, axis=-1), axis=1))


def fit_dyads(
    quats: ArrayLike,
    *,
    starts: int = 64,
    seed: int = 0,
    grid: int = 2000,
    max_dyads: int | None = None,
    min_dyads: int = 4,
    exclusion: float = np.radians(10.0),
    separation: float = START_SEPARATION,
    weights: ArrayLike | None = None,
    residual: str = "algebraic",
) -> list[tuple[Dyad, float]]:
    """RR dyads fitting displacements (N, 4) by least squares on eq. 16, best first.

    ``weights`` (N,), positive, default 1: a weighted least-squares fit (quadrature weights
    approximate the integral of the squared residual over a motion, see
    :func:`synthesize_from_motion`); RMS residuals are then weighted means.

    ``residual`` (:data:`~ratmotion.motions.fourbar_fit.FIT_RESIDUALS`): ``"algebraic"`` (default) minimises the residual of
    eq. 16, ``(R_i p) . m - cos rho`` (``Q^T F Q`` of eq. 17 on unit quaternions);
    ``"normal"`` minimises Ravani and Roth's normal distance, that residual divided by the norm
    of its gradient on the unit sphere of quaternions, ``(cos alpha_i - cos rho) /
    (2 sin alpha_i)`` with ``alpha_i = angle(R_i p, m)``, the first-order image-space distance
    of each displacement to the dyad's constraint surface
    (:mod:`ratmotion.motions.fourbar_fit`).  The normal fit starts from every dyad of the
    algebraic search below (the same starts) and refines each on its own
    (:func:`ratmotion.motions.fourbar_fit.refine_normal`; the grid dyads added whatever the
    starts keep their grid pivot and refine the other pivot and the link angle), so it keeps
    the properties stated here; the RMS residuals returned are then RMS normal residuals
    (radians).

    The fit runs in the canonical frames of the data (:func:`canonical_frames`) and maps its
    dyads back, so that the dyads found rotate with the fixed and with the body frame.
    Global search: the eigenvalue objective ``E(p) = min_m,c sum_i ((R_i p) . m - c)^2`` (the
    best circle through the points ``R_i p`` is a plane fit) is evaluated on a Fibonacci grid of
    ``grid`` moving pivots.  The starts are a fixed sequence, of which the first ``starts`` are
    used: the grid pivots in increasing ``E``, each at least ``separation`` from the earlier
    ones (so that a long flat valley of ``E`` gets starts along it), then pivots drawn from
    ``numpy.random.default_rng(seed)``.  Each starts a Levenberg-Marquardt on (p, m, c) that
    runs independently of the others.  Every distinct minimum (modulo the dyad equivalences)
    is returned with its RMS residual, and with them, whatever ``starts`` is, the
    ``min_dyads`` best grid pivots at least ``exclusion`` apart with their optimal fixed pivot
    and link angle (an objective with a single basin still gives pairs).  So the dyads found
    with ``n`` starts are among those found with more: a pair chosen from them can only get
    better with more starts.  ``max_dyads`` (default: all) keeps the best ones only, which
    gives that property up.
    """
    q = _normalize_quats(quats)
    check_residual(residual)
    if len(q) < 5:
        raise InvalidInputError(f"quats: need at least 5 displacements, got {len(q)}")
    if int(starts) < 1:
        raise InvalidInputError(f"starts: {starts!r} must be >= 1")
    n = len(q)
    wt = _weights(weights, n)
    fa, fb = canonical_frames(q, wt)
    rot = fa @ quaternion_to_matrix(q) @ fb
    gp = _fibonacci_sphere(int(grid))
    gp = gp[gp[:, 2] >= 0.0]  # E(p) = E(-p)
    # side 0 searches moving pivots (motion R_i), side 1 fixed pivots (inverse motion R_i^T:
    # (R_i p) . m = (R_i^T m) . p, the same residuals); the starts alternate between them
    sides = (rot, np.swapaxes(rot, 1, 2))
    fits = [_plane_fit(np.einsum("nij,kj->kni", r, gp), wt) for r in sides]
    seqs = [_start_pivots(gp, f[2], separation) for f in fits]
    k = int(starts)
    counts = ((k + 1) // 2, k // 2)
    rng = np.random.default_rng(seed)
    extra = [max(cnt - len(s), 0) for cnt, s in zip(counts, seqs)]
    draws = _unit(rng.standard_normal((2 * max(extra), 3))) if max(extra) else np.zeros((0, 3))
    # first the grid pivots added whatever the starts: on each side the best ones at least
    # `exclusion` apart, with their optimal plane fit
    found = []
    for side, (gn, gc, e) in enumerate(fits):
        fall = _start_pivots(gp, e, exclusion)[: int(min_dyads)]
        found.append((gp[fall], gn[fall], gc[fall], np.maximum(e[fall], 0.0)) if side == 0
                     else (gn[fall], gp[fall], gc[fall], np.maximum(e[fall], 0.0)))
    # then the local minima in the order of the starts (alternating sides), so that the
    # dyads kept for a number of starts are among those kept for more
    runs = []
    for side, (r, cnt, s) in enumerate(zip(sides, counts, seqs)):
        v0 = np.concatenate([gp[s[:cnt]], draws[side::2][: extra[side]]])
        v, nrm, c, cost = _lm_dyads(r, v0, wt) if cnt else (np.zeros((0, 3)),) * 2 + (np.zeros(0),) * 2
        runs.append((v, nrm, c, cost) if side == 0 else (nrm, v, c, cost))
    order = np.argsort(np.concatenate([2 * np.arange(counts[0]), 2 * np.arange(counts[1]) + 1]), kind="stable")
    found.append(tuple(np.concatenate([runs[0][i], runs[1][i]])[order] for i in range(4)))
    p, m, c, cost = (np.concatenate([f[i] for f in found]) for i in range(4))
    if residual == "normal":  # every candidate refined on its own, in the same order; the
        # grid dyads added whatever the starts keep their grid pivot (as in the algebraic fit)
        hold = np.concatenate([np.full(len(found[0][0]), 1), np.full(len(found[1][0]), 2),
                               np.zeros(len(found[2][0]), dtype=int)])
        p, m, c, cost = refine_normal(rot, p, m, wt, hold=hold)
    # a pivot whose points R_i p (or R_i^T m) all coincide leaves the other pivot free: the
    # dyad is not determined by the displacements (rotations about one axis and a pivot on it)
    spread = np.minimum(_spread(np.einsum("nij,kj->kni", rot, p)), _spread(np.einsum("nji,kj->kni", rot, m)))
    keep = _distinct_dyads(m, p, c, np.isfinite(cost) & (spread > PIVOT_SPREAD_MIN))
    keep = keep[np.argsort(cost[keep], kind="stable")]  # best first
    if max_dyads is not None:
        keep = keep[: int(max_dyads)]
    m_w, p_b = m[keep] @ fa, p[keep] @ fb.T  # back to the given frames: A^T m, B p
    return [(Dyad(m_w[i], p_b[i], float(np.arccos(c[k]))), float(np.sqrt(max(cost[k], 0.0) / n)))
            for i, k in enumerate(keep)]


@dataclass(frozen=True, eq=False)
class FourBarSynthesis:
    """Result of problem 2 (:func:`synthesize_fourbar`, :func:`synthesize_from_motion`) and of
    the resampled synthesis of the paper's example (:func:`synthesize_resampled`).

    ``linkage``: the chosen four-bar in its label-free form (:func:`orient_linkage`: the
    representative, driving dyad chosen from the linkage); ``link_angles_deg``: its (driving,
    coupler, driven, fixed) angles in degrees; ``type``; ``average_error_rad`` and
    ``order``/``order_defect``/``branch_defect`` with respect to the displacements
    ``evaluated`` (the given ones); ``branch_defect`` is True iff neither dyad as the input
    reaches them on one branch, ``free_inputs`` names the inputs (``"driving"``,
    ``"driven"``) that do; ``fitted``: the displacements the dyads were fitted to (the samples
    of the resampled synthesis); ``fit_error_rad``: average error on those; ``dyad_rms``: RMS residuals of
    eq. 16 of the two dyads (RMS normal residuals, radians, when ``residual == "normal"``);
    ``residual``: what the dyad fit minimised (:data:`~ratmotion.motions.fourbar_fit.FIT_RESIDUALS`, see :func:`fit_dyads`).
    """

    linkage: SphericalFourBar
    link_angles_deg: tuple[float, float, float, float]
    type: str
    average_error_rad: float
    order: tuple[int, ...]
    order_defect: bool
    branch_defect: bool
    evaluated: NDArray
    fitted: NDArray
    fit_error_rad: float
    dyad_rms: tuple[float, float]
    spline: SphericalMotion | None = field(default=None)
    free_inputs: tuple[str, ...] = ()
    residual: str = "algebraic"


def reach_order(linkage: SphericalFourBar, near: NearestPositions) -> tuple[tuple[int, ...], bool, bool]:
    """Order in which the linkage reaches displacements, and (order_defect, branch_defect).

    On one circuit (loop) the positions are visited cyclically from displacement 0 in the
    direction with fewer inversions; several circuits are visited circuit by circuit, ordered
    by the smallest displacement index on each (so the order depends on the coupler motion only,
    not on which dyad drives).  Branch defect *of the driving input*: the nearest positions lie on
    more than one branch piece (a crank loop, or one assembly branch of a rocker loop between the
    input's limit positions); :func:`branch_defects` tries both inputs.
    """
    n = len(near.u)
    loops = linkage.loops()
    periods = np.array([loops[i].period for i in near.loop])
    rel = np.mod(near.u - near.u[0], periods)
    # rank of each displacement's circuit: by the smallest displacement index on it
    first_index = {int(lp): int(np.min(np.flatnonzero(near.loop == lp))) for lp in np.unique(near.loop)}
    rank = np.array([first_index[int(lp)] for lp in near.loop])
    fwd = np.lexsort((rel, rank))
    bwd = np.lexsort((np.mod(-rel, periods), rank))

    def inv(o):
        o = np.asarray(o)
        i, j = np.triu_indices(n, 1)
        return int(np.sum(o[i] > o[j]))

    order = fwd if inv(fwd) <= inv(bwd) else bwd
    order_defect = bool(np.any(order != np.arange(n)))
    branch_defect = bool(len(np.unique(near.piece)) > 1)
    return tuple(int(i) for i in order), order_defect, branch_defect


def branch_defects(linkage: SphericalFourBar, quats: ArrayLike) -> tuple[bool, bool]:
    """Branch defect with the driving dyad as the input and with the driven dyad as the input.

    The coupler motion is the same either way; what changes is where it splits into branch
    pieces (a rocker input's limit positions are dead positions of that input).  A linkage
    reaches the displacements on one branch iff one of the two is False.
    """
    q = _normalize_quats(quats)
    d1 = reach_order(linkage, linkage.nearest(q))[2]
    sw = linkage.swapped()
    d2 = reach_order(sw, sw.nearest(q))[2]
    return d1, d2


def _input_is_crank(linkage: SphericalFourBar) -> bool:
    return linkage.linkage_type() in ("crank-rocker", "double-crank")


def orient_linkage(linkage: SphericalFourBar, quats: ArrayLike) -> tuple[SphericalFourBar, tuple[bool, bool]]:
    """The label-free form of a linkage for displacements (N, 4), and its branch defects.

    The driving dyad is chosen from the linkage itself, never from the order in which its dyads
    were found: (1) an input free of branch defects (:func:`branch_defects`); among equals
    (2) a crank input; then (3) the smaller folded link angle ``min(rho, pi - rho)``.  The
    result is the representative (driving, coupler and fixed angles <= 90 degrees,
    :meth:`~ratmotion.motions.fourbar.SphericalFourBar.representative`) with the overall pivot sign (all four pivots
    negated describe the same constraints) fixed by ``det[m1, m2, R(q_j) p1] > 0`` at the
    displacement ``q_j`` where that determinant is largest in magnitude.  Every rule is
    invariant under a rotation of the fixed frame (pivots rotating with it).

    Returns
    -------
    linkage : SphericalFourBar
    defects : (bool, bool)
        Branch defect with the returned driving, resp. driven, dyad as the input.
    """
    q = _normalize_quats(quats)
    d1, d2 = branch_defects(linkage, q)
    sw = linkage.swapped()

    def key(lk, defect):
        a = min(lk.a, np.pi - lk.a)
        return (bool(defect), not _input_is_crank(lk), a)

    k1, k2 = key(linkage, d1), key(sw, d2)
    take_swapped = (k2[:2] < k1[:2]) or (k2[:2] == k1[:2] and k2[2] < k1[2] - 1e-9)
    if take_swapped:
        linkage, d1, d2 = sw, d2, d1
    rep = linkage.representative()
    det = np.linalg.det(np.stack(np.broadcast_arrays(rep.m1, rep.m2, quaternion_to_matrix(q) @ rep.p1), axis=-2))
    if det[int(np.argmax(np.abs(det)))] < 0:
        rep = SphericalFourBar(-rep.m1, -rep.p1, rep.a, -rep.m2, -rep.p2, rep.c)
    return rep, (d1, d2)


def _make_result(linkage, evaluated, fitted, rms, spline=None, residual: str = "algebraic") -> FourBarSynthesis:
    oriented, (bd1, bd2) = orient_linkage(linkage, evaluated)
    if dyad_distance((oriented.m1, oriented.p1, oriented.a), (linkage.m1, linkage.p1, linkage.a)) > 1e-9:
        rms = (rms[1], rms[0])
    linkage = oriented
    near = linkage.nearest(evaluated)
    order, od, _ = reach_order(linkage, near)
    fit_err = float(np.mean(linkage.nearest(fitted).distance)) if fitted is not evaluated else float(np.mean(near.distance))
    free = tuple(name for name, d in (("driving", bd1), ("driven", bd2)) if not d)
    return FourBarSynthesis(
        linkage=linkage,
        link_angles_deg=tuple(float(np.degrees(x)) for x in linkage.link_angles),
        type=linkage.linkage_type(),
        average_error_rad=float(np.mean(near.distance)),
        order=order,
        order_defect=od,
        branch_defect=bool(bd1 and bd2),
        evaluated=_ro(evaluated),
        fitted=_ro(fitted),
        fit_error_rad=fit_err,
        dyad_rms=rms,
        spline=spline,
        free_inputs=free,
        residual=residual,
    )


def _weights(weights: ArrayLike | None, n: int) -> NDArray:
    """Positive weights (n,) scaled to mean 1 (default all 1)."""
    if weights is None:
        return np.ones(n)
    w = np.asarray(weights, dtype=float)
    if w.shape != (n,) or not np.all(np.isfinite(w)) or not np.all(w > 0):
        raise InvalidInputError(f"weights: expected {n} finite positive numbers")
    return w * (n / np.sum(w))


def _pair_lower_bounds(dyads, fitted: NDArray, weights: NDArray | None) -> tuple[NDArray, NDArray, NDArray]:
    """Lower bounds of the average position error of every pair ``(i, j)``, ``i < j``, of
    dyads.  The displacements satisfying one dyad (eq. 16) are those that put ``R p`` on the
    circle of angular radius ``rho`` about ``m``; a rotation by ``psi`` moves a unit vector by
    at most the angle ``psi``, and ``R(q) p`` is the angle ``|angle(R(q) p, m) - rho|`` from that
    circle, so the image-space distance (half the rotation angle) of ``q`` to every displacement
    of the dyad is at least ``|angle(R(q) p, m) - rho| / 2`` (the normal distance of the dyad's
    constraint), and to the coupler motion, which satisfies both, at least the larger of the
    two.  Returns ``(i, j, bound)``."""
    rot = quaternion_to_matrix(fitted)
    mm = np.stack([d.fixed_pivot for d, _ in dyads])
    pp = np.stack([d.moving_pivot for d, _ in dyads])
    rho = np.array([d.link_angle for d, _ in dyads])
    x = np.einsum("nij,kj->kni", rot, pp)  # R(q_n) p_k, (D, N, 3)
    ang = np.arctan2(np.linalg.norm(_cross(x, mm[:, None, :]), axis=-1), np.einsum("kni,ki->kn", x, mm))
    r = np.abs(ang - rho[:, None]) / 2.0  # (D, N)
    i, j = np.triu_indices(len(dyads), 1)
    lb = np.maximum(r[i], r[j])
    w = np.ones(len(fitted)) if weights is None else weights
    return i, j, lb @ w / np.sum(w)


def _best_pair(dyads, fitted, weights: NDArray | None = None):
    """The pair of distinct dyads whose four-bar has the smallest average position error on
    ``fitted``, by branch and bound.  Two lower bounds of a candidate's refined error: the
    residual bound of :func:`_pair_lower_bounds` (cheap, all pairs at once) and the coarse error
    (nearest of dense samples) minus the sample spacing ``h``.  Candidates are taken in the
    order of the first bound until it exceeds the best refined error; a candidate is refined
    only if its second bound does not exceed it.  Every pair not refined is provably not
    better, so the result is the best refined pair, whatever the order in which the dyads were
    found (up to exact ties), and adding dyads can only make it better."""
    if len(dyads) < 2:
        return None
    ii, jj, lbs = _pair_lower_bounds(dyads, fitted, weights)
    best = None
    for k in np.argsort(lbs, kind="stable"):
        if best is not None and lbs[k] > best[0]:
            break
        (d1, r1), (d2, r2) = dyads[ii[k]], dyads[jj[k]]
        try:
            lk = SphericalFourBar.from_dyads(d1, d2)
        except InvalidInputError:
            continue
        if not lk.loops():
            continue
        err = float(np.average(lk.nearest(fitted).distance, weights=weights))
        if best is None or err < best[0] - 1e-15:
            best = (err, lk, (r1, r2))
    return best


def synthesize_fourbar(quats: ArrayLike, *, starts: int = 64, seed: int = 0, evaluate_on: ArrayLike | None = None,
                       residual: str = "algebraic") -> FourBarSynthesis | None:
    """Problem 2 (§5): a spherical four-bar approximating N >= 5 displacements (N, 4).

    Dyads from :func:`fit_dyads` (``residual``: ``"algebraic"``, least squares on eq. 16, or
    ``"normal"``, Ravani and Roth's normal distance, see :func:`fit_dyads`); every pair of
    distinct dyads forms a candidate linkage and the one with the smallest average position
    error on the displacements is chosen (deterministic given ``seed``).  Returns None when no
    pair of distinct dyads assembles.
    """
    q = _normalize_quats(quats)
    dyads = fit_dyads(q, starts=starts, seed=seed, residual=residual)
    best = _best_pair(dyads, q)
    if best is None:
        return None
    ev = q if evaluate_on is None else _normalize_quats(evaluate_on, "evaluate_on")
    return _make_result(best[1], ev, q, best[2], residual=residual)


def synthesize_resampled(
    quats: ArrayLike,
    samples: int,
    *,
    times: ArrayLike | None = None,
    starts: int = 64,
    seed: int = 0,
    residual: str = "algebraic",
) -> FourBarSynthesis | None:
    """The paper's example (§6): problem 2 on a NURBS motion through the displacements.  They
    are interpolated by a C2 cubic quaternion B-spline
    (:func:`ratmotion.motions.spatial.interpolate_spherical`), which is sampled at ``samples``
    uniform parameters (the paper: 37 = 10 + 9 x 3), and the four-bar is synthesised from the
    samples, so that the order of the positions is kept.  Error, order and defects are reported
    for the given displacements.  (Problem 3 of §5, a NURBS motion keeping a four-bar's
    constraints, is :func:`~ratmotion.motions.fourbar_constrained.constrained_motion`.)  ``residual``: as in :func:`fit_dyads`."""
    q = _normalize_quats(quats)
    if int(samples) < 5:
        raise InvalidInputError(f"samples: {samples!r} must be >= 5")
    spl = interpolate_spherical(q, times)
    t0, t1 = spl.t_range
    s = spl.quaternions(np.linspace(t0, t1, int(samples)))
    dyads = fit_dyads(s, starts=starts, seed=seed, residual=residual)
    best = _best_pair(dyads, s)
    if best is None:
        return None
    return _make_result(best[1], q, s, best[2], spline=spl, residual=residual)


MOTION_FITS: tuple[str, ...] = ("samples", "continuous")


def motion_samples(motion: SphericalMotion, samples: int) -> tuple[NDArray, NDArray]:
    """``samples`` uniform parameters over the motion's range and its unit quaternions there:
    ``(t (samples,), quats (samples, 4))``.  Both ends are included unless the motion is closed
    (the same displacement at both ends, to 1e-9 in image space): then the end is left out,
    so that no displacement is given twice."""
    a, b = motion.t_range
    ends = motion.quaternions(np.array([a, b]))
    closed = bool(image_distance(ends[0], ends[1]) <= 1e-9)
    t = np.linspace(a, b, int(samples) + int(closed))[: int(samples)]
    return t, motion.quaternions(t)


def _gauss_nodes(motion: SphericalMotion, per_span: int) -> tuple[NDArray, NDArray]:
    """Gauss-Legendre nodes (``per_span`` per knot span) and weights (``dt`` measure)."""
    x, w = np.polynomial.legendre.leggauss(int(per_span))
    u = np.unique(motion.knots)
    a, b = motion.t_range
    u = u[(u >= a) & (u <= b)]
    h = np.diff(u)[:, None]
    t = (u[:-1, None] + h * (x + 1.0) / 2.0).ravel()
    return t, (h * w / 2.0).ravel()


def synthesize_from_motion(
    motion: SphericalMotion,
    *,
    samples: int = 64,
    fit: str = "samples",
    per_span: int = 8,
    starts: int = 64,
    seed: int = 0,
    residual: str = "algebraic",
) -> FourBarSynthesis | None:
    """Problem 2 of §5 as the paper states it: plan a desired motion with a NURBS motion, then
    fit a four-bar to it.

    ``fit = "samples"``: the motion is sampled at ``samples`` uniform parameters
    (:func:`motion_samples`) and problem 2 is solved on the samples.  ``fit = "continuous"``:
    the dyads minimise the integral over the parameter of the squared residual of eq. 16,
    ``int ((R(t) p) . m - cos rho)^2 dt``, by Gauss-Legendre quadrature (``per_span`` nodes per
    knot span, weighted least squares in :func:`fit_dyads`), and the pair minimises the
    quadrature-weighted average position error.  Either way error, order and defects are
    reported on the ``samples`` uniform samples (``evaluated``); ``fitted`` holds what was fitted.
    ``residual``: the residual the dyads minimise, as in :func:`fit_dyads` (with
    ``"normal"`` the continuous fit integrates the squared normal residual).
    """
    if not isinstance(motion, SphericalMotion):
        raise InvalidInputError(f"motion: expected a SphericalMotion, got {type(motion).__name__}")
    if fit not in MOTION_FITS:
        raise InvalidInputError(f"fit: {fit!r} not one of {', '.join(MOTION_FITS)}")
    check_residual(residual)
    if int(samples) < 5:
        raise InvalidInputError(f"samples: {samples!r} must be >= 5")
    _, ev = motion_samples(motion, samples)
    if fit == "samples":
        return synthesize_fourbar(ev, starts=starts, seed=seed, residual=residual)
    tn, wn = _gauss_nodes(motion, per_span)
    qn = motion.quaternions(tn)
    w = _weights(wn, len(qn))
    dyads = fit_dyads(qn, starts=starts, seed=seed, weights=w, residual=residual)
    best = _best_pair(dyads, qn, w)
    if best is None:
        return None
    res = _make_result(best[1], _normalize_quats(ev), qn, best[2], residual=residual)
    fit_err = float(np.average(res.linkage.nearest(qn).distance, weights=w))
    return FourBarSynthesis(**{**res.__dict__, "fit_error_rad": fit_err})
