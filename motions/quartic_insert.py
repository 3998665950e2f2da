"""Insertion of positions for Wagner's quartic scheme (Wagner 1995, eqs. 18 and 24, Figure 5).

Step 2 of :mod:`ratmotion.motions.quartic`: :func:`insert_positions` adds positions of
vanishing angular velocity (eq. 24, and segments whose end velocities both oppose the rotation)
and intermediate positions for steps ``|Delta phi| >= pi`` (eq. 18), taken from a velocity
estimate (:class:`~ratmotion.motions.quartic_estimate.Estimator`), until eqs. 18 and 24 hold on
every segment; the result is an :class:`AugmentedPositions`.  Translational segments
(``|Delta phi| < TRANSLATION_TOL``, Remark 8) are refused.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ratmotion.errors import InterpolationError, SchemeNotApplicableError
from ratmotion.motions.quartic_estimate import Estimator
from ratmotion.motions.rational import readonly_array

__all__ = ["TRANSLATION_TOL", "AugmentedPositions", "insert_positions"]

#: |phi_{i+1} - phi_i| below this is a translational segment (Remark 8), which the scheme
#: cannot represent.
TRANSLATION_TOL = 1e-9
_MAX_INSERT_ROUNDS = 40
_MAX_POSITIONS_FACTOR = 8
_SNAP_ANGLE = 1e-7


@dataclass(frozen=True)
class AugmentedPositions:
    """Positions after insertion: ``times`` (m+1,), ``poses`` (m+1, 3), ``velocities``
    (m+1, 3) [x', y', phi'], ``given`` (m+1,) bool, ``kind`` (m+1,) str ('given',
    'inflection', 'step', 'repair'), ``source`` (m,) data segment of each segment."""

    times: NDArray
    poses: NDArray
    velocities: NDArray
    given: NDArray
    kind: tuple[str, ...]
    source: NDArray


def _angular_tolerance(phi: NDArray, t: NDArray) -> float:
    return 1e-10 * float(np.max(np.abs(np.diff(phi)) / np.diff(t)))


def insert_positions(
    poses: ArrayLike,
    times: ArrayLike,
    estimator: Estimator,
    extra: ArrayLike = (),
) -> AugmentedPositions:
    """Add positions until eqs. 18 and 24 hold on every segment (Figure 5).

    Velocities at the given positions come from ``estimator``.  A segment is *valid* when both
    end angular velocities are zero or have the sign of ``Delta phi`` (this makes all weights of
    eq. 32 non-negative, see :func:`rotation_coefficients`).  An invalid segment gets the zeros
    of the estimated angular velocity inside it (one for ``phi'_i phi'_{i+1} < 0``, eq. 24; two
    where both end velocities oppose ``Delta phi``), with phi' set to 0 there.  A zero within
    1e-7 rad of an end instead sets that end's phi' to 0 (no near-translational sub-segment).
    If the estimate has no zero there (possible only for the quartics of Remark 5), the
    offending end's velocity field is set to zero.  A valid segment with
    ``|Delta phi| >= pi`` (eq. 18) gets its midpoint from the estimator.  ``extra`` are further
    times to insert (lambda repair).  Repeats until nothing changes.

    Raises
    ------
    SchemeNotApplicableError
        For a translational segment ``|Delta phi| < 1e-9`` (Remark 8), naming the data segment.
    InterpolationError
        If the insertion does not terminate.
    """
    p0 = np.asarray(poses, dtype=float)
    t0 = np.asarray(times, dtype=float)
    _refuse_translational(p0, t0)
    rows = _PositionRows(p0, t0, estimator)
    extra = np.sort(np.asarray(extra, dtype=float))
    if extra.size:
        rows.insert(extra, ["repair"] * extra.size, estimator)
    limit = _MAX_POSITIONS_FACTOR * len(rows.T) + 20
    for _ in range(_MAX_INSERT_ROUNDS):
        Ta, Pa, Va = np.array(rows.T), np.array(rows.P), np.array(rows.V)
        src = _data_segments(t0, Ta)
        d = np.diff(Pa[:, 2])
        tiny = np.flatnonzero(np.abs(d) < TRANSLATION_TOL)
        if tiny.size:
            j = int(src[tiny[0]])
            raise InterpolationError(
                f"segment {j} (t in [{t0[j]}, {t0[j + 1]}]): inserted positions would leave a "
                "sub-segment without rotation (Remark 8)"
            )
        pa, pb = Va[:-1, 2] * np.sign(d), Va[1:, 2] * np.sign(d)
        bad = (pa < 0) | (pb < 0)
        big = ~bad & (np.abs(d) >= np.pi)
        new_t: list[float] = []
        new_k: list[str] = []
        snapped = False
        for i in np.flatnonzero(bad | big):
            ts, ks, snap = _repair_segment(rows, int(i), Pa, pa[i], pb[i], bool(bad[i]), estimator)
            new_t += ts
            new_k += ks
            snapped |= snap
        if not new_t and not snapped:
            return AugmentedPositions(
                readonly_array(Ta),
                readonly_array(Pa),
                readonly_array(Va),
                np.array([k == "given" for k in rows.K]),
                tuple(rows.K),
                src,
            )
        if len(rows.T) + len(new_t) > limit:
            break
        rows.insert(np.array(new_t), new_k, estimator)
    raise _insertion_failure(t0, rows)


def _refuse_translational(p0: NDArray, t0: NDArray) -> None:
    """:class:`SchemeNotApplicableError` for the first data segment with ``|Delta phi| <
    TRANSLATION_TOL`` (Remark 8)."""
    d0 = np.diff(p0[:, 2])
    trans = np.flatnonzero(np.abs(d0) < TRANSLATION_TOL)
    if trans.size:
        i = int(trans[0])
        raise SchemeNotApplicableError(
            f"segment {i} (t in [{t0[i]}, {t0[i + 1]}]): translational segment, |phi_{i + 1} - phi_{i}| = "
            f"{abs(d0[i]):.3g} < {TRANSLATION_TOL}; the quartic scheme cannot represent it (Remark 8)",
            segment=i,
        )


def _data_segments(t0: NDArray, t: NDArray) -> NDArray:
    """The data segment (index into ``t0``) holding each segment that starts at ``t[:-1]``."""
    return np.clip(np.searchsorted(t0, t[:-1], side="right") - 1, 0, t0.size - 2)


class _PositionRows:
    """The positions of :func:`insert_positions` while it inserts: times ``T``, poses ``P``,
    velocities ``V`` (arrays (3,) that the repairs change) and kinds ``K``, sorted by time."""

    def __init__(self, p0: NDArray, t0: NDArray, estimator: Estimator) -> None:
        tol = _angular_tolerance(p0[:, 2], t0)
        vel0 = np.array(estimator.velocity(t0), dtype=float)
        vel0[np.abs(vel0[:, 2]) <= tol, 2] = 0.0
        self.T: list[float] = list(t0)
        self.P: list[NDArray] = list(p0)
        self.V: list[NDArray] = list(vel0)
        self.K: list[str] = ["given"] * len(self.T)

    def insert(self, times: NDArray, kinds: list[str], estimator: Estimator) -> None:
        """Insert the estimator's positions at ``times`` (sorted); phi' is 0 at inflections."""
        poses = np.asarray(estimator.pose(times))
        vels = np.array(estimator.velocity(times), dtype=float)
        for tt, pp, vv, kk in zip(times, poses, vels, kinds):
            if kk == "inflection":
                vv[2] = 0.0
            k = int(np.searchsorted(self.T, tt))
            self.T.insert(k, float(tt))
            self.P.insert(k, pp)
            self.V.insert(k, vv)
            self.K.insert(k, kk)


def _repair_segment(
    rows: _PositionRows, i: int, Pa: NDArray, pa: float, pb: float, bad: bool, estimator: Estimator
) -> tuple[list[float], list[str], bool]:
    """What segment i needs (see :func:`insert_positions`): ``(times, kinds, changed)``, the
    positions to insert and whether an end's angular velocity (or velocity field) was set to 0
    in ``rows``.  ``pa, pb`` are the end angular velocities times ``sign(Delta phi)``."""
    a, b = rows.T[i], rows.T[i + 1]
    snap = False
    roots = estimator.angular_roots(a, b) if bad else np.empty(0)
    if roots.size:
        # a zero next to an end (rotation below _SNAP_ANGLE in between): snap that end's
        # angular velocity to 0 instead of inserting a near-translational sub-segment
        pr = np.asarray(estimator.pose(roots))[:, 2]
        near_a = np.abs(pr - Pa[i, 2]) < _SNAP_ANGLE
        near_b = np.abs(Pa[i + 1, 2] - pr) < _SNAP_ANGLE
        if near_a.any() and pa < 0:
            rows.V[i][2] = 0.0
            snap = True
        if near_b.any() and pb < 0:
            rows.V[i + 1][2] = 0.0
            snap = True
        roots = roots[~near_a & ~near_b]
    if roots.size:
        return roots.tolist(), ["inflection"] * roots.size, snap
    if snap:
        return [], [], True
    if bad:
        # the estimate has no zero of phi' here (an estimating quartic turning the other way,
        # Remark 5): stop the offending end (velocity field scaled by 0, which is frame
        # independent); the position then has vanishing angular velocity
        if pa < 0:
            rows.V[i] = np.zeros(3)
        if pb < 0:
            rows.V[i + 1] = np.zeros(3)
        return [], [], True
    return [0.5 * (a + b)], ["step"], False


def _insertion_failure(t0: NDArray, rows: _PositionRows) -> InterpolationError:
    """The error of an insertion that did not terminate, naming the first offending segment."""
    Ta, Pa, Va = np.array(rows.T), np.array(rows.P), np.array(rows.V)
    src = _data_segments(t0, Ta)
    d = np.diff(Pa[:, 2])
    badseg = np.flatnonzero((Va[:-1, 2] * d < 0) | (Va[1:, 2] * d < 0) | (np.abs(d) >= np.pi))
    j = int(src[badseg[0]]) if badseg.size else 0
    return InterpolationError(
        f"segment {j} (t in [{t0[j]}, {t0[j + 1]}]): inserting positions of vanishing angular "
        "velocity did not satisfy eqs. 18 and 24"
    )
