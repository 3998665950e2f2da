"""Retraction of a spatial gap: poses along a segment pushed away from the obstacles.

An exploration that passes a narrow passage leaves a path that hugs its walls (shortcutting pulls
it taut), so its segments fail the segment test (clearance ``delta``) of
:class:`ratmotion.planning.planner.validity.SpatialChecker` even where the passage is wide enough
for it.  :func:`retract_path` replaces such a stretch of the path by a polyline near it: poses
along its segments, spaced by the margin, each moved (from where its predecessor's move puts it)
up the gradient of fcl's distance to the nearest obstacle until that distance reaches
``RETRACT_TARGET`` margins; then every segment between consecutive poses must pass
``segment_valid`` (a failing one is split at its middle, pushed too, ``RETRACT_DEPTH`` times at
most).  The result satisfies ``segment_valid`` on every segment, or is None: the guarantee is
the segment test's, the retraction only proposes poses.

The gradient: with the nearest points ``p`` (body) and ``o`` (obstacle) and
``n = (p - o) / |p - o|``, a translation ``dx`` and a small rotation ``w`` about the reference
point ``x`` change the distance by ``n . dx + (p - x) x n . w`` to first order; the step is
that gradient in the metric ``|dx|^2 + r^2 |w|^2`` (``r`` the body's radius about ``x``),
scaled to the distance missing and halved until the distance (the smallest over all
obstacles) grows.  Pushed poses stay in the workspace bounds given (the reference point's).
"""

from __future__ import annotations

from time import perf_counter
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray
from scipy.spatial.transform import Rotation

if TYPE_CHECKING:
    from ratmotion.planning.planner.validity import SpatialChecker

__all__ = ["retract_path", "push_pose", "reduce_doubling", "RETRACT_TARGET",
           "RETRACT_DEPTH", "PUSH_STEPS", "PUSH_TRIES"]

#: Clearance a retracted pose is pushed to, in margins ``delta``.
RETRACT_TARGET = 2.0
#: How often a segment between retracted poses that fails the segment test is split.
RETRACT_DEPTH = 4
#: Gradient steps per pose, and tries of a step (halved after each) that does not raise the
#: distance.
PUSH_STEPS = 12
PUSH_TRIES = 4


def _moved(pose: NDArray, dx: NDArray, w: NDArray) -> NDArray:
    """``pose`` translated by ``dx`` and turned by the rotation vector ``w`` (world frame, about
    its reference point)."""
    q = (Rotation.from_rotvec(w) * Rotation.from_quat(pose[3:])).as_quat()
    return np.concatenate([pose[:3] + dx, q])


def _inside(pose: NDArray, bounds: NDArray | None) -> bool:
    """Whether the reference point of ``pose`` lies in ``bounds`` (2, 3) (no bounds: True)."""
    return bounds is None or bool(np.all((pose[:3] >= bounds[0]) & (pose[:3] <= bounds[1])))


def push_pose(checker: "SpatialChecker", pose: NDArray, target: float, *,
              steps: int = PUSH_STEPS, bounds: NDArray | None = None) -> tuple[NDArray, float]:
    """``(pose', d)``: ``pose`` moved up the gradient of fcl's distance (module docstring) until
    the distance ``d`` reaches ``target`` or ``steps`` steps are spent; a step that would take
    the reference point out of ``bounds`` (2, 3) is halved like one that does not raise the
    distance.  ``d`` = 0 when the body touches an obstacle at ``pose`` (no direction there:
    the pose is returned as it is)."""
    p = np.asarray(pose, float)
    d, pb, po = checker.nearest(p)
    r2 = checker.radius ** 2
    for _ in range(steps):
        if d >= target or not d > 0:
            break
        gap = float(np.linalg.norm(pb - po))
        if not gap > 0:
            break
        n = (pb - po) / gap
        c = np.cross(pb - p[:3], n)
        gw = c / r2
        alpha = (target - d) / (1.0 + float(c @ c) / r2)  # first order: d + alpha |grad|^2
        for _ in range(PUSH_TRIES):
            q = _moved(p, alpha * n, alpha * gw)
            if _inside(q, bounds):
                dq, qb, qo = checker.nearest(q)
                if dq > d:
                    p, d, pb, po = q, dq, qb, qo
                    break
            alpha *= 0.5
        else:
            break
    return p, d


def _relative(p: NDArray, s: NDArray) -> tuple[NDArray, Rotation]:
    """The move that takes pose ``s`` to pose ``p`` (translation, world rotation)."""
    return p[:3] - s[:3], Rotation.from_quat(p[3:]) * Rotation.from_quat(s[3:]).inv()


def retract_path(checker: "SpatialChecker", path: NDArray, *, deadline: float = np.inf,
                 bounds: NDArray | None = None) -> NDArray | None:
    """A polyline (m, 7) from ``path[0]`` to ``path[-1]`` (those rows as given) whose every
    segment passes ``checker.segment_valid``, made of poses near the polyline ``path`` (k, 7)
    (its segments sampled at the margin's spacing, every pose but the ends pushed, the path's
    inner vertices too) pushed to clearance ``RETRACT_TARGET * delta`` (module docstring)
    without leaving ``bounds`` (2, 3) of the reference point; or None (a pose could not be
    pushed clear, a split segment still fails after ``RETRACT_DEPTH`` splits, or ``deadline``
    on ``perf_counter`` passed)."""
    path = np.asarray(path, float)
    bounds = None if bounds is None else np.asarray(bounds, float)
    delta = checker.delta
    if not delta > 0 or perf_counter() > deadline:
        return None
    target = RETRACT_TARGET * delta
    S = [path[:1]]
    for a, b in zip(path[:-1], path[1:]):
        n = max(1, int(np.ceil(checker.displacement_bound(a, b) / delta)))
        S.append(checker.along(a, b, np.linspace(0.0, 1.0, n + 1))[1:])
    S = np.concatenate(S)
    S[-1] = path[-1]  # (along gives b's rotation, maybe as -q, and b's position to an ulp)
    out = [S[0]]
    dx, rot = np.zeros(3), Rotation.identity()
    for s in S[1:-1]:
        if perf_counter() > deadline:
            return None
        start = np.concatenate([s[:3] + dx, (rot * Rotation.from_quat(s[3:])).as_quat()])
        p, d = push_pose(checker, start if _inside(start, bounds) else s, target, bounds=bounds)
        if not d > delta:
            p, d = push_pose(checker, s, target, bounds=bounds)  # from the segment itself
            if not d > delta:
                return None
        dx, rot = _relative(p, s)
        out.append(p)
    out.append(S[-1])
    joined = [S[0]]
    for u, v in zip(out[:-1], out[1:]):
        if perf_counter() > deadline:
            return None
        piece = _joined(checker, u, v, target, RETRACT_DEPTH, deadline, bounds)
        if piece is None:
            return None
        joined.extend(piece)
    return np.array(joined)


def _joined(checker: "SpatialChecker", u: NDArray, v: NDArray, target: float, depth: int,
            deadline: float, bounds: NDArray | None) -> list | None:
    """Poses after ``u`` up to ``v`` whose segments from ``u`` on pass ``segment_valid`` (the
    segment ``u``-``v`` split at its pushed middle where it fails), or None."""
    if checker.segment_valid(u, v):
        return [v]
    if depth == 0 or perf_counter() > deadline:
        return None
    mid = checker.along(u, v, np.array([0.5]))[0]
    m, d = push_pose(checker, mid, target, bounds=bounds)
    if not d > checker.delta:
        return None
    left = _joined(checker, u, m, target, depth - 1, deadline, bounds)
    if left is None:
        return None
    right = _joined(checker, m, v, target, depth - 1, deadline, bounds)
    return None if right is None else left + right


def reduce_doubling(checker: "SpatialChecker", path: NDArray, *,
                    deadline: float = np.inf) -> NDArray:
    """Vertices of ``path`` (k, 7) removed: from each kept vertex the next is the farthest
    later vertex reached by doubling the index step while ``segment_valid`` connects them
    (then the last one that did); a path whose segments all pass keeps passing, its ends kept.
    O(k log k) segment tests, where the greedy farthest-first reduction takes O(k^2)."""
    keep = [0]
    i, last = 0, len(path) - 1
    while i < last:
        j, step = i + 1, 1
        while perf_counter() < deadline:
            nxt = min(i + 2 * step, last)
            if nxt == j or not checker.segment_valid(path[i], path[nxt]):
                break
            j, step = nxt, 2 * step
        keep.append(j)
        i = j
    return path[keep]
