"""The numpy spline kernels of the planar check path against scipy as the independent oracle:
B-spline values and derivatives (``bspline.evaluate``), the not-a-knot cubic spline and the
null space of the quartic scheme; and the planar ``check`` command importing no scipy."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st
from scipy.interpolate import BSpline, CubicSpline
from scipy.linalg import null_space

from ratmotion.motions import bspline as bs
from ratmotion.errors import InvalidInputError, MotionJSONError
from ratmotion.motions.motion_json import read_motion
from ratmotion.motions.quartic import _null_space, not_a_knot_cubic

ROOT = Path(__file__).resolve().parent.parent
REL = 1e-12


def knot_vector(rng: np.random.Generator, degree: int, n: int) -> np.ndarray:
    """Clamped knots on a random interval with inner knots drawn from a few values, so that
    repeated inner knots (up to multiplicity degree + 1) are common."""
    a = rng.uniform(-3.0, 3.0)
    b = a + rng.uniform(0.1, 5.0)
    pool = a + (b - a) * np.sort(rng.uniform(0.02, 0.98, max(1, (n - degree - 1) // 2 + 1)))
    inner = np.sort(rng.choice(pool, n - degree - 1))
    vals, counts = np.unique(inner, return_counts=True)
    inner = np.repeat(vals, np.minimum(counts, degree + 1))
    inner = np.concatenate([inner, np.sort(rng.uniform(a + 0.01 * (b - a), b - 0.01 * (b - a),
                                                       n - degree - 1 - inner.size))])
    return np.concatenate([np.full(degree + 1, a), np.sort(inner), np.full(degree + 1, b)])


def close(got: np.ndarray, ref: np.ndarray, rel: float = REL) -> bool:
    """Equal up to ``rel`` relative to the largest value compared (1 at the least)."""
    scale = max(1.0, float(np.abs(ref).max(initial=0.0)))
    return got.shape == ref.shape and bool(np.all(np.abs(got - ref) <= rel * scale))


@settings(deadline=None, max_examples=60)
@given(seed=st.integers(0, 10**6), degree=st.integers(1, 5), extra=st.integers(0, 7),
       shape=st.sampled_from([(), (3,), (3, 3), (2, 4, 4)]))
def test_evaluate_matches_scipy_bspline(seed, degree, extra, shape):
    rng = np.random.default_rng(seed)
    n = degree + 1 + extra
    u = knot_vector(rng, degree, n)
    bs.validate_knots(u, n, degree)
    c = rng.normal(size=(n,) + shape) * rng.uniform(0.1, 100.0)
    a, b = bs.domain(u, degree)
    # every knot (the ends and repeated inner knots), points inside and just outside the domain
    t = np.concatenate([u, rng.uniform(a, b, 15), [a - 0.1 * (b - a), b + 0.1 * (b - a)]])
    ref_spline = BSpline(u, c, degree, extrapolate=True)
    for nu in range(degree + 2):
        got = bs.evaluate(u, c, degree, t, nu)
        ref = ref_spline(t, nu=nu)
        assert close(got, ref), (nu, np.abs(got - ref).max())


@pytest.mark.parametrize("degree", [0, 1, 2, 3, 4, 5])
def test_evaluate_at_the_ends_and_at_knots(degree):
    """The right end uses the last piece (left limit), an inner knot the piece on its right,
    as scipy does; the shapes follow shape(t) + coeffs.shape[1:]."""
    rng = np.random.default_rng(degree)
    n = degree + 6
    u = knot_vector(rng, degree, n)
    c = rng.normal(size=(n, 2, 3))
    ref_spline = BSpline(u, c, degree)
    for t in (u[0], u[-1], *u[degree + 1 : n], 0.5 * (u[0] + u[-1])):
        assert close(bs.evaluate(u, c, degree, t), ref_spline(t))
        assert bs.evaluate(u, c, degree, t).shape == (2, 3)
    tt = rng.uniform(u[0], u[-1], (4, 5))
    assert close(bs.evaluate(u, c, degree, tt, 1 if degree else 0),
                 ref_spline(tt, nu=1 if degree else 0))
    assert bs.evaluate(u, c, degree, np.empty(0)).shape == (0, 2, 3)
    assert np.array_equal(bs.evaluate(u, c, degree, tt, degree + 1), np.zeros((4, 5, 2, 3)))


def test_evaluate_unclamped_knots_and_a_jump():
    rng = np.random.default_rng(7)
    u = np.sort(rng.uniform(-1.0, 2.0, 12))  # degree 3, 8 coefficients, unclamped ends
    c = rng.normal(size=(8, 2))
    t = np.r_[np.linspace(u[3], u[8], 21), u[3:9]]
    for nu in range(3):
        assert close(bs.evaluate(u, c, 3, t, nu), BSpline(u, c, 3)(t, nu=nu))
    # an inner knot of multiplicity degree + 1: right-continuous there
    u = np.r_[[0.0] * 3, [0.5] * 3, [1.0] * 3]
    c = rng.normal(size=(6, 2))
    assert close(bs.evaluate(u, c, 2, [0.5, 1.0, 0.0]), BSpline(u, c, 2)([0.5, 1.0, 0.0]))
    assert close(bs.evaluate(u, c, 2, 0.5), c[3])


def test_evaluate_refuses_a_negative_derivative_order():
    with pytest.raises(InvalidInputError, match="nu"):
        bs.evaluate([0, 0, 1, 1], [0.0, 1.0], 1, 0.5, -1)


def test_basis_is_a_partition_of_unity_with_scipy_values():
    rng = np.random.default_rng(3)
    p, n = 4, 11
    u = knot_vector(rng, p, n)
    t = rng.uniform(u[0], u[-1], 30)
    first, N = bs.basis(u, p, t)
    assert N.shape == (30, p + 1) and np.allclose(N.sum(axis=1), 1.0, rtol=0, atol=1e-14)
    full = np.zeros((30, n))
    np.put_along_axis(full, first[:, None] + np.arange(p + 1), N, axis=1)
    assert close(full, BSpline.design_matrix(t, u, p).toarray())


@settings(deadline=None, max_examples=60)
@given(seed=st.integers(0, 10**6), n=st.integers(2, 30), dims=st.sampled_from([(), (1,), (3,)]))
def test_not_a_knot_cubic_matches_scipy(seed, n, dims):
    rng = np.random.default_rng(seed)
    x = np.cumsum(rng.uniform(0.05, 2.0, n)) - rng.uniform(0.0, 5.0)
    y = rng.normal(size=(n,) + dims) * rng.uniform(0.1, 50.0)
    ref = CubicSpline(x, y, axis=0, bc_type="not-a-knot")
    got = not_a_knot_cubic(x, y)
    assert close(got.c, ref.c)
    t = np.concatenate([x, rng.uniform(x[0] - 1.0, x[-1] + 1.0, 20)])
    for nu in range(4):
        assert close(got(t, nu), ref(t, nu)), nu


def test_not_a_knot_cubic_small_cases_and_errors():
    x = np.array([0.0, 1.0, 3.0])
    y = np.array([1.0, -2.0, 4.0])
    parabola = np.polyfit(x, y, 2)
    t = np.linspace(-1.0, 4.0, 11)
    assert np.allclose(not_a_knot_cubic(x, y)(t), np.polyval(parabola, t), rtol=0, atol=1e-12)
    line = not_a_knot_cubic([0.0, 2.0], [[1.0, 0.0], [3.0, 4.0]])
    assert np.allclose(line([1.0, 3.0]), [[2.0, 2.0], [4.0, 6.0]], rtol=0, atol=1e-14)
    with pytest.raises(InvalidInputError, match="strictly increasing"):
        not_a_knot_cubic([0.0, 1.0, 1.0], [0.0, 1.0, 2.0])
    with pytest.raises(InvalidInputError, match="at least 2"):
        not_a_knot_cubic([0.0], [1.0])
    with pytest.raises(InvalidInputError, match="rows"):
        not_a_knot_cubic([0.0, 1.0], [1.0, 2.0, 3.0])


@settings(deadline=None, max_examples=40)
@given(seed=st.integers(0, 10**6), m=st.integers(2, 12), rank_drop=st.booleans())
def test_null_space_spans_scipys(seed, m, rank_drop):
    rng = np.random.default_rng(seed)
    A = rng.normal(size=(int(rng.integers(1, m)), m))
    if rank_drop and A.shape[0] > 1:
        A[-1] = 2.0 * A[0]
    got, ref = _null_space(A), null_space(A, rcond=1e-10)
    assert got.shape == ref.shape
    assert np.allclose(got.T @ got, np.eye(got.shape[1]), rtol=0, atol=1e-12)
    assert np.allclose(got @ got.T, ref @ ref.T, rtol=0, atol=1e-12)  # the same projector


def test_read_motion_refuses_an_overlong_integer(tmp_path):
    p = tmp_path / "long.json"
    p.write_text('{"knots": [1' + "0" * 5000 + '], "control": []}')
    with pytest.raises(MotionJSONError, match="long.json: not valid JSON"):
        read_motion(p)


def test_planar_check_and_motion_reader_import_no_scipy():
    """The planar ``check`` of a small scene, and reading a planar motion JSON, run without
    importing scipy (or, for the reader, the spatial motions)."""
    code = (
        "import sys, json\n"
        "from ratmotion.cli.main import main\n"
        "code = main(['check', 'scenes/free.toml'])\n"
        "from ratmotion.motions.motion_json import motion_from_json\n"
        "print(json.dumps([code, sorted(m for m in sys.modules if m.split('.')[0] == 'scipy'"
        " or m == 'ratmotion.motions.spatial')]))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True,
                         check=True).stdout.strip().splitlines()[-1]
    code, loaded = json.loads(out)
    assert code == 0 and loaded == []
    reader = subprocess.run(
        [sys.executable, "-c", "import sys; import ratmotion.motions.motion_json; "
         "print(sorted(m for m in sys.modules if m.startswith(('ratmotion.motions.planar', "
         "'ratmotion.motions.spatial', 'scipy'))))"],
        cwd=ROOT, capture_output=True, text=True, check=True).stdout.strip()
    assert reader == "[]"


@settings(deadline=None, max_examples=40)
@given(seed=st.integers(0, 2**32 - 1), m=st.integers(1, 10), n=st.integers(1, 25), dependent=st.booleans())
def test_nonnegative_least_squares_meets_kkt_and_scipy(seed, m, n, dependent):
    """The residual is scipy's ``nnls`` residual (it is unique), and x satisfies the
    Karush-Kuhn-Tucker conditions: x >= 0, gradient A^T (b - A x) <= 0 where x = 0 and = 0
    where x > 0 (to rounding)."""
    from scipy.optimize import nnls

    from ratmotion.motions.quartic import nonnegative_least_squares

    rng = np.random.default_rng(seed)
    A = rng.normal(size=(m, n)) * 10 ** rng.uniform(-2, 2)
    if dependent and n > 1:
        A[:, -1] = A[:, 0] * rng.uniform(0.5, 2)
    b = rng.normal(size=m)
    x = nonnegative_least_squares(A, b)
    scale = np.abs(A).max() * (np.abs(b).max() + np.abs(A).max() * np.abs(x).max(initial=0.0))
    assert np.all(x >= 0)
    w = A.T @ (b - A @ x)
    assert np.all(w <= 1e-9 * scale) and np.all(np.abs(w[x > 0]) <= 1e-9 * scale)
    xs, _ = nnls(A, b)
    assert np.allclose(A @ x - b, A @ xs - b, rtol=0, atol=1e-10 * (np.abs(b).max() + 1))


@settings(deadline=None, max_examples=20)
@given(seed=st.integers(0, 2**32 - 1), degree=st.integers(1, 6), nu=st.integers(0, 3))
def test_large_and_small_evaluations_agree(seed, degree, nu):
    """``evaluate`` hands large parameter arrays to scipy's compiled BSpline and keeps small
    ones in numpy (no import cost): the two paths agree to rounding."""
    from ratmotion.motions.bspline import SCIPY_EVALUATION_SIZE, evaluate

    rng = np.random.default_rng(seed)
    n = degree + 1 + int(rng.integers(0, 8))
    inner = np.sort(rng.uniform(0, 1, n - degree - 1))
    if len(inner) > 2:
        inner[1] = inner[0]  # a repeated knot
    u = np.r_[np.zeros(degree + 1), inner, np.ones(degree + 1)]
    c = rng.normal(size=(n, 3, 3))
    t = np.r_[np.linspace(-0.1, 1.1, 2 * SCIPY_EVALUATION_SIZE), u]
    big = evaluate(u, c, degree, t, nu)
    small = np.concatenate([evaluate(u, c, degree, t[i:i + 7], nu) for i in range(0, len(t), 7)])
    assert big.shape == small.shape == t.shape + (3, 3)
    assert np.allclose(big, small, rtol=1e-11, atol=1e-11 * (np.abs(big).max() + 1))
