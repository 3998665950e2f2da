"""B-spline machinery against a naive Cox-de Boor recursion and Bernstein evaluation."""

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from common import bernstein_eval, cox_de_boor
from ratmotion.motions import bspline as bs
from ratmotion.errors import KnotVectorError


def random_spline(rng, degree, n, coeff_shape=(3, 3), repeated=True):
    inner = np.sort(rng.uniform(0.05, 0.95, n - degree - 1))
    if repeated and inner.size >= 2:
        inner[1] = inner[0]
    u = np.r_[[0.0] * (degree + 1), inner, [1.0] * (degree + 1)]
    return u, rng.normal(size=(n,) + coeff_shape)


@pytest.mark.parametrize("degree", [1, 2, 3, 4, 6])
def test_evaluate_matches_cox_de_boor(degree):
    rng = np.random.default_rng(degree)
    u, c = random_spline(rng, degree, degree + 5)
    t = np.r_[rng.uniform(0, 1, 20), 0.0, 1.0]
    assert np.allclose(bs.evaluate(u, c, degree, t), cox_de_boor(u, c, degree, t), atol=1e-12)


def test_shape_rule():
    rng = np.random.default_rng(0)
    u, c = random_spline(rng, 3, 7)
    t = rng.uniform(0, 1, (3, 4, 5))
    assert bs.evaluate(u, c, 3, t).shape == (3, 4, 5, 3, 3)


def test_partition_of_unity():
    rng = np.random.default_rng(1)
    u, _ = random_spline(rng, 3, 8)
    t = rng.uniform(0, 1, 50)
    assert np.allclose(bs.evaluate(u, np.ones(8), 3, t), 1.0)


@settings(deadline=None, max_examples=25)
@given(seed=st.integers(0, 10**6), degree=st.integers(1, 5), x=st.floats(0.01, 0.99), r=st.integers(1, 3))
def test_insert_knot_leaves_spline_unchanged(seed, degree, x, r):
    rng = np.random.default_rng(seed)
    u, c = random_spline(rng, degree, degree + 4, (2,))
    r = min(r, degree - int(np.count_nonzero(u == x))) if degree > 1 else 1
    if r < 1:
        return
    u2, c2 = bs.insert_knot(u, c, degree, x, r)
    t = rng.uniform(0, 1, 40)
    assert len(u2) == len(u) + r
    assert np.allclose(bs.evaluate(u2, c2, degree, t), cox_de_boor(u, c, degree, t), atol=1e-11)


def test_clamp_of_unclamped_knots():
    rng = np.random.default_rng(2)
    p, n = 3, 7
    u = np.sort(rng.uniform(-1, 2, n + p + 1))
    c = rng.normal(size=(n, 2))
    a, b = bs.domain(u, p)
    t = rng.uniform(a, b, 30)
    uc, cc = bs.clamp(u, c, p)
    assert np.all(uc[: p + 1] == a) and np.all(uc[-p - 1 :] == b)
    assert np.allclose(bs.evaluate(uc, cc, p, t), cox_de_boor(u, c, p, t), atol=1e-11)


def test_bezier_segments_match_bernstein():
    rng = np.random.default_rng(3)
    p = 4
    u, c = random_spline(rng, p, 9)
    br, seg = bs.bezier_segments(u, c, p)
    assert seg.shape[1:] == (p + 1, 3, 3)
    assert np.allclose(br, np.unique(u))
    for j in range(len(br) - 1):
        s = np.linspace(0, 1, 7)
        t = br[j] + s * (br[j + 1] - br[j])
        assert np.allclose(bernstein_eval(seg[j], s), cox_de_boor(u, c, p, t), atol=1e-11)


@settings(deadline=None, max_examples=40)
@given(st.integers(0, 6), st.integers(1, 5), st.integers(0, 10_000), st.sampled_from(["exact", "mixed", "low"]))
def test_bezier_segments_of_bezier_form_knots(p, spans, seed, layout):
    """Knot vectors already (or nearly) in Bezier form, the layouts the slicing fast path
    takes or must refuse: inner breaks of multiplicity exactly p, some of p + 1 (empty spans),
    some below p; degree 0 included.  Every segment against Cox-de Boor evaluation."""
    rng = np.random.default_rng(seed)
    breaks = np.sort(rng.choice(np.arange(1, 50), spans - 1, replace=False)).astype(float) / 50
    mult = {"exact": np.full(spans - 1, p), "mixed": p + rng.integers(0, 2, spans - 1),
            "low": np.maximum(1, p - rng.integers(0, 2, spans - 1))}[layout]
    if p == 0:
        mult = np.ones(spans - 1, dtype=int)
    u = np.concatenate([np.zeros(p + 1), np.repeat(breaks, mult), np.ones(p + 1)])
    n = len(u) - p - 1
    c = rng.normal(size=(n, 3, 3))
    br, seg = bs.bezier_segments(u, c, p)
    assert np.array_equal(br, np.unique(u))
    for j in range(len(br) - 1):
        s = np.linspace(0, 1, 7)[:6]  # not the right end: at a break of multiplicity > p it belongs to the next span
        t = br[j] + s * (br[j + 1] - br[j])
        assert np.allclose(bernstein_eval(seg[j], s), cox_de_boor(u, c, p, t), atol=1e-11)


def test_subdivide_and_de_casteljau():
    rng = np.random.default_rng(4)
    p = 3
    u, c = random_spline(rng, p, 7, (2,))
    (ul, cl), (ur, cr) = bs.subdivide(u, c, p, 0.41)
    tl, tr = rng.uniform(0, 0.41, 20), rng.uniform(0.41, 1, 20)
    assert np.allclose(bs.evaluate(ul, cl, p, tl), cox_de_boor(u, c, p, tl), atol=1e-11)
    assert np.allclose(bs.evaluate(ur, cr, p, tr), cox_de_boor(u, c, p, tr), atol=1e-11)
    P = rng.normal(size=(5, 4, 2))  # 5 curves of degree 3 in the plane
    L, R = bs.de_casteljau_split(P, np.full(5, 0.3), axis=1)
    s = np.linspace(0, 1, 9)
    for i in range(5):
        assert np.allclose(bernstein_eval(L[i], s), bernstein_eval(P[i], 0.3 * s))
        assert np.allclose(bernstein_eval(R[i], s), bernstein_eval(P[i], 0.3 + 0.7 * s))


def test_elevate_degree_and_products():
    rng = np.random.default_rng(5)
    p = 3
    u, c = random_spline(rng, p, 8)
    t = rng.uniform(0, 1, 40)
    ue, ce = bs.elevate_degree(u, c, p)
    assert np.allclose(cox_de_boor(ue, ce, p + 1, t), cox_de_boor(u, c, p, t), atol=1e-10)
    uq, cq, q = bs.product(u, c, p, u, c, p, op=lambda A, B: A @ B)
    vals = cox_de_boor(u, c, p, t)
    assert q == 6
    assert np.allclose(cox_de_boor(uq, cq, q, t), vals @ vals, atol=1e-9)
    E = bs.bezier_elevate(c[:4])
    s = np.linspace(0, 1, 11)
    assert np.allclose(bernstein_eval(E, s), bernstein_eval(c[:4], s))
    Pm = bs.bezier_product(c[:4], c[1:5], lambda A, B: A @ B)
    assert np.allclose(bernstein_eval(Pm, s), bernstein_eval(c[:4], s) @ bernstein_eval(c[1:5], s))


@pytest.mark.parametrize(
    "knots, n, degree, text",
    [
        ([0, 0, 1, 1], 3, 1, "length"),
        ([0, 0, 0.5, 0.4, 1, 1], 4, 1, "non-decreasing"),
        ([0, 0, np.nan, 1, 1], 3, 1, "not finite"),
        ([0, 0, 0, 0, 0], 3, 1, "empty"),
        ([0, 0, 0.5, 0.5, 0.5, 1, 1], 5, 1, "multiplicity"),
    ],
)
def test_bad_knot_vectors(knots, n, degree, text):
    with pytest.raises(KnotVectorError, match=text):
        bs.validate_knots(knots, n, degree)
    assert issubclass(KnotVectorError, ValueError)


def test_unclamped_end_knots_and_right_end_value():
    rng = np.random.default_rng(7)
    p = 3
    u = np.array([0, 1, 2, 3, 4, 5, 6, 6, 7, 8.0])  # domain [3, 6], b repeated
    c = rng.normal(size=(6, 2))
    t = np.r_[np.linspace(3, 6, 13)]
    assert np.allclose(bs.evaluate(u, c, p, t), cox_de_boor(u, c, p, t), atol=1e-12)
    br, seg = bs.bezier_segments(u, c, p)
    s = np.linspace(0, 1, 5)
    for j in range(len(br) - 1):
        tt = br[j] + s * (br[j + 1] - br[j])
        assert np.allclose(bernstein_eval(seg[j], s), cox_de_boor(u, c, p, tt), atol=1e-11)
    (ul, cl), (ur, cr) = bs.subdivide(u, c, p, 4.0)  # at an existing knot
    assert np.allclose(bs.evaluate(ur, cr, p, [4.0, 5.5, 6.0]), cox_de_boor(u, c, p, [4.0, 5.5, 6.0]))
    with pytest.raises(KnotVectorError, match="multiplicity"):
        bs.validate_knots([0, 0, 0, 0, 1, 1, 1, 1, 1], 5, 3)


def test_jump_knots_survive_bezier_round_trip_products_and_elevation():
    rng = np.random.default_rng(8)
    p = 3
    u = np.array([0, 0, 0, 0, 0.5, 0.5, 0.5, 0.5, 1, 1, 1, 1.0])  # a jump at 0.5
    c = rng.normal(size=(8, 2))
    br, seg = bs.bezier_segments(u, c, p)
    u2, c2 = bs.from_bezier_segments(br, seg, p)
    assert np.array_equal(u2, u) and np.allclose(c2, c)
    t = np.r_[np.linspace(0, 0.49, 7), np.linspace(0.5, 1, 7)]
    ref = cox_de_boor(u, c, p, t)
    uq, cq, q = bs.product(u, c, p, u, c, p)
    assert np.allclose(cox_de_boor(uq, cq, q, t), ref**2, atol=1e-10)
    ue, ce = bs.elevate_degree(u, c, p)
    assert np.allclose(cox_de_boor(ue, ce, p + 1, t), ref, atol=1e-10)
