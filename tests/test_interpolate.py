"""Interpolation of planar poses: exactness, turning, C2, schemes by name, bad input."""

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from common import bezier_end_derivatives, normalized_jets
from ratmotion.errors import InvalidInputError
from ratmotion.motions.interpolate import interpolate_classical, interpolate_poses
from ratmotion.motions.planar import pose_to_matrix


def _turning(motion, times):
    # independent of motion.angles: accumulate small rotation increments on a dense grid
    out = []
    for a, b in zip(times[:-1], times[1:]):
        tt = np.linspace(a, b, 4001)
        M = motion.matrices(tt)
        ang = np.arctan2(M[:, 2, 1], M[:, 1, 1])
        out.append(np.sum(np.angle(np.exp(1j * np.diff(ang)))))
    return np.array(out)


@settings(deadline=None, max_examples=30)
@given(
    seed=st.integers(0, 10**6),
    n=st.integers(2, 8),
    scale=st.sampled_from([1.0, 100.0]),
    uneven=st.booleans(),
)
def test_classical_interpolates_and_turns_as_given(seed, n, scale, uneven):
    rng = np.random.default_rng(seed)
    P = np.c_[rng.uniform(-scale, scale, (n, 2)), np.cumsum(rng.uniform(-3.0, 3.0, n))]
    t = np.r_[0, np.cumsum(rng.uniform(0.2, 4.0 if uneven else 1.0, n - 1))]
    res = interpolate_poses(P, t, scheme="classical")
    m = res.motion
    assert res.scheme == "classical" and m.degree == 6
    M = m.matrices(t)
    assert np.allclose(M, pose_to_matrix(P), rtol=1e-12, atol=1e-12 * scale * 10)
    assert np.allclose(_turning(m, res.times), np.diff(m.angles(res.times)), atol=1e-6)
    given_steps = np.diff(P[:, 2])
    assert np.allclose(m.angles(t[1:]) - m.angles(t[:-1]), given_steps, atol=1e-8)


def test_large_translation_does_not_add_a_turn():
    # MATH.md: sign-aligning images by the R^4 dot product turns these by -6.08 rad
    P = np.array([[10.0, 0, 0], [-10.0, 0, 0.1], [-10.0, 5, 0.2]])
    res = interpolate_poses(P, scheme="classical")
    assert np.allclose(_turning(res.motion, res.times), [0.1, 0.1], atol=1e-6)


def test_large_steps_are_split_and_reported():
    P = np.array([[0, 0, 0.0], [1, 0, 4.0], [2, 1, 4.5]])
    res = interpolate_poses(P, scheme="classical")
    assert res.inserted.shape[0] >= 1
    assert np.all(np.abs(np.diff(np.r_[0.0, res.inserted[:, 3], 4.0])) < np.pi)
    assert np.allclose(_turning(res.motion, [0, 0.5, 1.0]), [4.0, 0.5], atol=1e-6)


def test_winding_with_uneven_times_is_repaired():
    # without repair the image spline winds around the absolute line in
    # step 0, which then turns by -1.62 + 4 pi = 10.94 rad
    t = np.array([0.0, 0.4533, 0.5708, 0.5895, 0.6027])
    P = np.array([[0.627, 0.826, 1.148], [0.213, 0.459, -0.473], [0.087, 0.87, 1.342],
                  [0.632, -0.995, 1.55], [0.715, -0.933, 0.548]])
    motion, ins, tt = interpolate_classical(P, t)
    assert len(ins) >= 1 and np.all((ins[:, 0] > t[0]) & (ins[:, 0] < t[-1]))
    assert np.allclose(_turning(motion, t), np.diff(P[:, 2]), atol=1e-5)
    assert np.allclose(motion.matrices(t), pose_to_matrix(P), atol=1e-12)
    rng = np.random.default_rng(11)
    for _ in range(40):
        n = 5
        t = np.r_[0, np.cumsum(rng.uniform(0.1, 1, n - 1) ** 2)]
        P = np.c_[rng.uniform(-1, 1, (n, 2)), np.cumsum(rng.uniform(-2.5, 2.5, n))]
        motion, ins, tt = interpolate_classical(P, t)
        assert np.allclose(_turning(motion, t), np.diff(P[:, 2]), atol=1e-5)


def test_two_and_three_poses_and_shifted_times():
    for P in ([[0, 0, 0], [1, 2, 1.0]], [[0, 0, 0], [1, 2, 1.0], [3, 1, 0.5]]):
        for t in (None, 3.0 + 2.0 * np.arange(len(P))):
            res = interpolate_poses(P, t, scheme="classical")
            tt = np.linspace(0, 1, len(P)) if t is None else t
            assert res.motion.t_range == (tt[0], tt[-1])
            assert np.allclose(res.motion.matrices(tt), pose_to_matrix(P), rtol=1e-12, atol=1e-12)


def test_c2_of_the_classical_motion():
    rng = np.random.default_rng(5)
    P = np.c_[rng.uniform(-3, 3, (6, 2)), np.cumsum(rng.uniform(-1, 1, 6))]
    m = interpolate_poses(P, [0, 0.1, 0.3, 0.35, 0.8, 1.0], scheme="classical").motion
    br, seg = m.bezier_segments()
    for j in range(1, len(br) - 1):
        left = normalized_jets(*bezier_end_derivatives(seg[j - 1], br[j] - br[j - 1], 1))
        right = normalized_jets(*bezier_end_derivatives(seg[j], br[j + 1] - br[j], 0))
        for a, b in zip(left, right):
            assert np.allclose(a, b, rtol=1e-7, atol=1e-7)


@pytest.mark.parametrize(
    "poses, times, scheme, text",
    [
        ([[0, 0, 0]], None, "auto", "at least 2"),
        ([[0, 0, 0], [1, np.nan, 0]], None, "auto", r"poses\[1\]\[1\]"),
        ([[0, 0, 0], [1, 1, 0]], [0, 0], "auto", r"times\[1\]"),
        ([[0, 0, 0], [1, 1, 0]], [0, 1, 2], "auto", "one per pose"),
        ([[0, 0, 0], [1, 1, 0]], [0, np.inf], "auto", "not finite"),
        ([[0, 0], [1, 1]], None, "auto", "shape"),
        ([[0, 0, 0], [1, 1, 0]], None, "cubic", "unknown scheme"),
    ],
)
def test_bad_input(poses, times, scheme, text):
    with pytest.raises(InvalidInputError, match=text):
        interpolate_poses(poses, times, scheme=scheme)
