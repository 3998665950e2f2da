"""Bezier pieces (geometry/pieces.py) and the rounding model (motions/tolerances.py).

The oracle evaluates the Bernstein form directly, ``M(t) = sum_j C(k, j) u^j (1 - u)^(k-j) E_j``
with ``u = (t - t_i) / (t_{i+1} - t_i)`` on the segment holding t, independently of de Casteljau:
a piece on [a, b] must reproduce the motion at every time of its range, in 2-D (3x3 control
matrices) and 3-D (4x4).
"""

from __future__ import annotations

from math import comb

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from ratmotion.geometry.hulls import rounding_margin as hull_margin
from ratmotion.geometry.pieces import (
    BezierPieces,
    check_subdivision_options,
    checked_range,
    checked_segments,
    split_ranges,
)
from ratmotion.errors import InvalidInputError
from ratmotion.motions.tolerances import EPS, ITERATIVE_REL_MARGIN, ROUNDING_UNITS, rounding_margin


def _bernstein(ctrl, u):
    """Matrices of Bezier pieces ctrl (n, k+1, d, d) at local parameters u (n, T): (n, T, d, d)."""
    k = ctrl.shape[1] - 1
    B = np.stack([comb(k, j) * u**j * (1 - u) ** (k - j) for j in range(k + 1)], axis=-1)
    return np.einsum("ntj,njrc->ntrc", B, ctrl)


def _motion_at(breaks, control, t, i):
    """Matrices of segments i (T,) at global times t (T,): (T, d, d) (the segments of random
    control matrices need not meet, so each time is evaluated on the segment it is given)."""
    u = (t - breaks[i]) / (breaks[i + 1] - breaks[i])
    return np.stack([_bernstein(control[j][None], np.array([[uj]]))[0, 0] for j, uj in zip(i, u)])


def _segments(rng, s, k, d):
    breaks = np.cumsum(np.r_[0.0, rng.uniform(0.5, 2.0, s)])
    control = rng.normal(size=(s, k + 1, d, d))
    control[:, :, 0, 0] = rng.uniform(0.5, 2.0, (s, k + 1))
    return breaks, control


def _assert_reproduces(pieces, breaks, control, samples=7):
    """Every piece equals the motion over its range, at ``samples`` local parameters."""
    u = np.linspace(0.0, 1.0, samples)
    got = _bernstein(np.asarray(pieces.control), np.broadcast_to(u, (len(pieces), samples)))
    t = pieces.a[:, None] + (pieces.b - pieces.a)[:, None] * u
    seg = np.searchsorted(breaks, 0.5 * (pieces.a + pieces.b)) - 1  # the segment holding each piece
    want = _motion_at(breaks, control, t.ravel(), np.repeat(seg, samples)).reshape(got.shape)
    scale = np.abs(control).max()
    np.testing.assert_allclose(got, want, rtol=0, atol=1e-12 * scale)


@settings(deadline=None, max_examples=30)
@given(seed=st.integers(0, 2**32 - 1), s=st.integers(1, 4), k=st.integers(1, 5), d=st.sampled_from([3, 4]),
       lo=st.floats(0.0, 0.9), width=st.floats(0.05, 1.0), rounds=st.integers(1, 3))
def test_pieces_on_a_range_and_their_children_reproduce_the_motion(seed, s, k, d, lo, width, rounds):
    rng = np.random.default_rng(seed)
    breaks, control = _segments(rng, s, k, d)
    span = breaks[-1] - breaks[0]
    ta = breaks[0] + lo * span
    tb = min(breaks[-1], ta + width * span)
    pieces = BezierPieces.from_segments(breaks, control, (ta, tb))
    assert pieces.control.shape[1:] == (k + 1, d, d) and pieces.degree == k
    # the pieces tile the range: first starts at ta, last ends at tb, each starts where one ends
    assert pieces.a[0] == ta and pieces.b[-1] == tb and np.all(pieces.a[1:] == pieces.b[:-1])
    assert np.all(pieces.depth == 0)
    _assert_reproduces(pieces, breaks, control)
    kids = pieces.split(rounds)
    m = 2**rounds
    assert len(kids) == m * len(pieces) and np.all(kids.depth == rounds)
    # children of piece i at rows i m .. i m + m - 1, tiling [a_i, b_i] with its ends exact
    assert np.all(kids.a[::m] == pieces.a) and np.all(kids.b[m - 1 :: m] == pieces.b)
    assert np.all(kids.a[1:] == kids.b[:-1])
    np.testing.assert_allclose(kids.b - kids.a, np.repeat((pieces.b - pieces.a) / m, m), rtol=1e-12)
    _assert_reproduces(kids, breaks, control)


def test_the_whole_motion_is_every_segment_as_given():
    breaks, control = _segments(np.random.default_rng(1), 3, 2, 3)
    whole = BezierPieces.from_segments(breaks, control)
    assert np.array_equal(whole.control, control)
    assert np.array_equal(whole.a, breaks[:-1]) and np.array_equal(whole.b, breaks[1:])
    at_breaks = BezierPieces.from_segments(breaks, control, (breaks[1], breaks[3]))
    assert np.array_equal(at_breaks.control, control[1:3])  # a range ending at breaks cuts nothing


def test_keep_and_concat_select_in_order():
    breaks, control = _segments(np.random.default_rng(2), 4, 3, 4)
    p = BezierPieces.from_segments(breaks, control).split(1)
    mask = np.array([True, False, False, True, True, False, False, True])
    kept = p.keep(mask)
    assert np.array_equal(kept.a, p.a[mask]) and np.array_equal(kept.control, p.control[mask])
    back = p.keep(np.array([5, 0]))
    assert np.array_equal(back.b, p.b[[5, 0]]) and np.array_equal(back.depth, [1, 1])
    both = BezierPieces.concat([kept, back])
    assert np.array_equal(both.a, np.r_[p.a[mask], p.a[[5, 0]]])
    assert np.array_equal(both.control, np.concatenate([p.control[mask], p.control[[5, 0]]]))
    assert BezierPieces.concat([kept]) is kept
    assert np.array_equal(p.sample_times(), np.unique(np.r_[p.a, (p.a + p.b) / 2, p.b]))


def test_pieces_are_frozen_and_leave_the_callers_arrays_alone():
    breaks, control = _segments(np.random.default_rng(3), 2, 2, 3)
    before = control.copy()
    p = BezierPieces.from_segments(breaks, control, (0.1, 2.0))
    p.split(2).keep(np.arange(3))
    BezierPieces.concat([p, p.split(1)])
    assert np.array_equal(control, before)
    with pytest.raises(AttributeError):
        p.a = p.b


def test_split_ranges_keeps_the_outer_ends_exact():
    a = np.array([0.1, 1 / 3])
    b = np.array([0.7, 2 / 3])
    lo, hi = split_ranges(a, b, 3)
    assert lo[0] == a[0] and hi[7] == b[0] and lo[8] == a[1] and hi[15] == b[1]
    np.testing.assert_allclose(hi - lo, np.repeat((b - a) / 8, 8), rtol=1e-13)


@pytest.mark.parametrize("breaks, control, match", [
    (np.arange(3.0), np.ones((2, 3, 4, 4)), r"control: expected shape \(s, k\+1, 3, 3\)"),
    (np.arange(2.0), np.ones((2, 3, 3, 3)), r"with breaks \(s\+1,\), got \(2, 3, 3, 3\), \(2,\)"),
    (np.arange(1.0), np.ones((0, 3, 3, 3)), "control: all weights must be > 0"),
    (np.arange(3.0), np.stack([np.eye(3)] * 6).reshape(2, 3, 3, 3) * [[[[1]]], [[[-1]]]], "weights must be > 0"),
    (np.arange(2.0), np.full((1, 2, 3, 3), np.nan), "weights must be > 0"),
])
def test_checked_segments_names_the_control(breaks, control, match):
    with pytest.raises(InvalidInputError, match=match):
        checked_segments(breaks, control, 3)


def test_checked_segments_accepts_spatial_segments():
    br, C = checked_segments([0, 1], np.broadcast_to(np.eye(4), (1, 3, 4, 4)), 4)
    assert C.shape == (1, 3, 4, 4) and br.dtype == float


@pytest.mark.parametrize("t_range", [(0.5, 0.5), (-0.1, 1.0), (0.2, 2.5), (0.9, 0.1), (np.nan, 1.0)])
def test_checked_range_names_t_range(t_range):
    with pytest.raises(InvalidInputError, match=r"t_range: must satisfy 0.0 <= a < b <= 2.0"):
        checked_range(np.array([0.0, 1.0, 2.0]), t_range)


def test_checked_range_defaults_to_the_whole_motion():
    assert checked_range(np.array([0.5, 1.0, 2.0]), None) == (0.5, 2.0)
    assert checked_range(np.array([0.5, 1.0, 2.0]), (0.75, 1.5)) == (0.75, 1.5)


@pytest.mark.parametrize("args, name", [
    ((0.0, 0.0, 3), "tolerance"), ((1.0, 0.0, 3), "tolerance"), ((np.nan, 0.0, 3), "tolerance"),
    ((1e-3, -1.0, 3), "clearance"), ((1e-3, np.inf, 3), "clearance"),
    ((1e-3, 0.0, -1), "max_depth"), ((1e-3, 0.0, 2.0), "max_depth"), ((1e-3, 0.0, True), "max_depth"),
])
def test_subdivision_options_are_refused_by_name(args, name):
    with pytest.raises(InvalidInputError, match=f"^{name}: "):
        check_subdivision_options(*args)
    check_subdivision_options(1e-3, 0.0, 0)


# ---- the rounding model ------------------------------------------------------------------------
@settings(deadline=None, max_examples=50)
@given(scale=st.floats(0.0, 1e100), k=st.integers(1, 12), depth=st.integers(0, 80))
def test_rounding_margin_is_the_documented_formula(scale, k, depth):
    want = 2.0**-52 * (64 + depth * (k + 1)) * scale
    got = float(rounding_margin(scale, degree=k, depth=depth))
    assert got == pytest.approx(want, rel=1e-14, abs=0)
    it = float(rounding_margin(scale, degree=k, depth=depth, iterative=True))
    assert it == pytest.approx(want + 1e-10 * scale, rel=1e-14, abs=0)
    assert EPS == 2.0**-52 and ROUNDING_UNITS == 64 and ITERATIVE_REL_MARGIN == 1e-10


def test_rounding_margin_grows_with_depth_and_broadcasts():
    m = rounding_margin(np.array([1.0, 2.0, 4.0]), degree=3, depth=np.array([0, 1, 2]))
    assert m.shape == (3,) and np.all(np.diff(m) > 0)
    assert m[0] == 64 * EPS and m[1] == 2.0 * (68 * EPS) and m[2] == 4.0 * (72 * EPS)


def test_the_planar_hull_margin_is_the_model_at_the_full_coordinate_size():
    scale = np.array([1.0, 3.0e6])
    got = hull_margin(scale, 0.5, 20.0, degree=4, depth=7)
    np.testing.assert_array_equal(got, rounding_margin(scale + 20.5, degree=4, depth=7))
    np.testing.assert_allclose(got, EPS * (64 + 7 * 5) * (scale + 20.5), rtol=1e-15)
