"""The retraction of a spatial gap (:mod:`ratmotion.planning.planner.retraction`) against closed
forms: a box in a slot between two walls, whose clearance is the distance of its corners to the
walls' planes (a lower bound of the true distance, exact inside the slot)."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh
from common import polyline_poses
from scipy.spatial.transform import Rotation

from ratmotion.planning.planner import retraction as rt
from ratmotion.planning.planner.keyframes import PlanProblem

#: The walls: y >= WALL and y <= -WALL for 0 <= x <= 4; the body: a box of these extents.
WALL = 0.35
EXTENTS = np.array([0.6, 0.2, 0.2])
MARGIN = 0.1


def _slot_problem() -> PlanProblem:
    walls = []
    for sign in (1.0, -1.0):
        w = trimesh.creation.box(extents=[4.0, 1.0, 2.0])
        w.apply_translation([2.0, sign * (WALL + 0.5), 0.0])
        walls.append(w)
    body = trimesh.creation.box(extents=EXTENTS)
    return PlanProblem.from_geometry(body, walls, [-1, 0, 0, 0, 0, 0, 1], [5, 0, 0, 0, 0, 0, 1],
                                     bounds=[[-2, -2, -2], [6, 2, 2]], margin=MARGIN)


def _corners(poses: np.ndarray) -> np.ndarray:
    """(n, 8, 3) corners of the body box at poses (n, 7)."""
    c = np.array(np.meshgrid([-1, 1], [-1, 1], [-1, 1], indexing="ij")).reshape(3, -1).T
    c = c * EXTENTS / 2
    R = Rotation.from_quat(poses[:, 3:]).as_matrix()
    return poses[:, None, :3] + np.einsum("nij,kj->nki", R, c)


def _plane_clearance(poses: np.ndarray) -> np.ndarray:
    """Lower bound of the body's distance to the walls at poses (n, 7): to the planes
    y = +-WALL (a wall lies beyond its plane; exact where the body is inside the slot)."""
    y = _corners(poses)[..., 1]
    return np.minimum(WALL - y.max(axis=1), y.min(axis=1) + WALL)


def _dense(path: np.ndarray, spacing: float) -> np.ndarray:
    """Poses along every segment of ``path``, at most ``spacing`` apart (the body's radius)."""
    return polyline_poses(path, float(np.linalg.norm(EXTENTS / 2)), spacing)


def _hugging_path() -> np.ndarray:
    """Start, two poses in the slot about 0.04 from the upper wall (turned slightly), goal (its
    quaternion given as -q: the same rotation)."""
    q = Rotation.from_rotvec([0.0, 0.0, 0.02]).as_quat()
    y = WALL - EXTENTS[1] / 2 - 0.05
    return np.array([[-1, 0, 0, 0, 0, 0, 1], [1.0, y, 0, *q], [3.0, y, 0, *q],
                     [5.0, 0.01, 0, 0, 0, 0, -1]])


def test_nearest_points_match_the_closed_form():
    prob = _slot_problem()
    d, pb, po = prob.checker.nearest(np.array([2.0, 0.1, 0.0, 0, 0, 0, 1]))
    assert d == pytest.approx(WALL - 0.1 - EXTENTS[1] / 2, abs=1e-9)  # to the upper wall
    assert pb[1] == pytest.approx(0.1 + EXTENTS[1] / 2, abs=1e-9)
    assert po[1] == pytest.approx(WALL, abs=1e-9)
    assert np.linalg.norm(pb - po) == pytest.approx(d, abs=1e-9)
    assert 2.0 - EXTENTS[0] / 2 - 1e-9 <= pb[0] <= 2.0 + EXTENTS[0] / 2 + 1e-9


def test_push_pose_reaches_the_target_clearance_by_the_closed_form():
    prob = _slot_problem()
    ch = prob.checker
    for y, turn in [(0.2, 0.0), (0.22, 0.05), (-0.2, -0.1), (0.1, 0.3)]:
        pose = np.array([2.0, y, 0.0, *Rotation.from_rotvec([0.1 * turn, 0.0, turn]).as_quat()])
        before = _plane_clearance(pose[None])[0]
        assert 0 < before < 2 * ch.delta  # a pose that needs pushing
        got, d = rt.push_pose(ch, pose, 2 * ch.delta)
        assert d >= 2 * ch.delta
        assert _plane_clearance(got[None])[0] >= 2 * ch.delta - 1e-6


def test_retracted_path_keeps_half_the_margin_where_the_hugging_one_does_not():
    prob = _slot_problem()
    ch = prob.checker
    P = _hugging_path()
    assert _plane_clearance(_dense(P, 0.01)).min() < 0.5 * ch.delta  # it needs the retraction
    got = rt.retract_path(ch, P)
    assert got is not None
    assert np.array_equal(got[0], P[0]) and np.array_equal(got[-1], P[-1])  # rows as given
    assert all(ch.segment_valid(a, b) for a, b in zip(got[:-1], got[1:]))
    assert _plane_clearance(_dense(got, 0.01)).min() >= 0.5 * ch.delta - 1e-9
    reduced = rt.reduce_doubling(ch, got)
    assert len(reduced) < len(got)
    assert np.array_equal(reduced[0], P[0]) and np.array_equal(reduced[-1], P[-1])
    assert _plane_clearance(_dense(reduced, 0.01)).min() >= 0.5 * ch.delta - 1e-9


def test_retracted_poses_stay_in_the_workspace_bounds():
    """Bounds y >= 0.08 forbid the push to the slot's middle: the poses are pushed only as far
    as the bounds allow (clearance up to 0.17, more than the margin), and the path keeps half
    the margin by the closed form."""
    prob = _slot_problem()
    ch = prob.checker
    P = _hugging_path()
    P[[0, -1], 1] = 0.1
    bounds = np.array([[-2.0, 0.08, -2.0], [6.0, 2.0, 2.0]])
    got = rt.retract_path(ch, P, bounds=bounds)
    assert got is not None
    assert np.all(got[:, 1] >= 0.08)
    assert _plane_clearance(_dense(got, 0.01)).min() >= 0.5 * ch.delta - 1e-9
    assert rt.retract_path(ch, P, deadline=0.0) is None  # a deadline passed: no path


def test_retraction_refuses_a_pose_that_cannot_be_pushed_clear():
    """A slot narrower than the body plus twice the margin: no pose inside keeps ``delta``, so
    the retraction of a segment through it gives up (None) instead of a path."""
    prob = _slot_problem()
    ch = prob.checker
    narrow = type(ch)(ch._scene.body, ch._scene.obstacles, delta=0.3)
    assert _plane_clearance(np.array([[2.0, 0, 0, 0, 0, 0, 1]]))[0] < 0.3
    assert rt.retract_path(narrow, np.array([[-1.0, 0, 0, 0, 0, 0, 1],
                                             [5.0, 0, 0, 0, 0, 0, 1]])) is None


class _IndexChecker:
    """A stub: poses are x positions on a line; a segment passes when it spans at most 3."""

    def segment_valid(self, a, b):
        return abs(float(b[0]) - float(a[0])) <= 3.0


@pytest.mark.parametrize("n", [2, 3, 7, 40])
def test_reduce_doubling_keeps_valid_segments_and_the_ends(n):
    path = np.zeros((n, 7))
    path[:, 0] = np.arange(n)
    path[:, 6] = 1.0
    got = rt.reduce_doubling(_IndexChecker(), path)
    assert got[0, 0] == 0 and got[-1, 0] == n - 1
    assert np.all(np.diff(got[:, 0]) > 0) and np.all(np.diff(got[:, 0]) <= 3)
    if n > 3:
        assert len(got) < n
