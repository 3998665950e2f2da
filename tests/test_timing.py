"""Certified derivative bounds, time scaling and quality figures (planning/timing.py) against
independent computations: direct Bernstein sums, finite differences of sampled poses, chord
sums of dense reference-point samples."""

from __future__ import annotations

import json
from math import comb
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from ratmotion.motions.interpolate import interpolate_poses
from ratmotion.motions.spatial import interpolate_spatial
from ratmotion.planning.planner import timing as tm
from ratmotion.cli.main import main

ROOT = Path(__file__).resolve().parents[1]


def _bern_eval(c, u):
    """Direct Bernstein sum sum_k C(n, k) u^k (1 - u)^(n - k) c_k, c (n+1,)."""
    n = len(c) - 1
    return sum(comb(n, k) * u**k * (1 - u) ** (n - k) * c[k] for k in range(n + 1))


def _fd_peaks(motion, n=40001):
    """Peaks of |x'|, |x''|, |phi'| / |omega|, |phi''| / |omega'| by central differences of
    sampled poses (planar: unwrapped angle; spatial: rotation matrices)."""
    a, b = motion.t_range
    t = np.linspace(a, b, n)
    h = t[1] - t[0]
    M = motion.matrices(t)
    x = M[:, 1:, 0]
    v = np.linalg.norm(np.diff(x, axis=0), axis=1) / h
    acc = np.linalg.norm(x[2:] - 2 * x[1:-1] + x[:-2], axis=1) / h**2
    if M.shape[-1] == 3:
        phi = np.unwrap(np.arctan2(M[:, 2, 1], M[:, 1, 1]))
        w = np.abs(np.diff(phi)) / h
        al = np.abs(phi[2:] - 2 * phi[1:-1] + phi[:-2]) / h**2
    else:
        R = M[:, 1:, 1:]
        rel = np.einsum("nij,nkj->nik", R[1:], R[:-1])  # R_{i+1} R_i^T
        ang = np.arccos(np.clip((np.trace(rel, axis1=1, axis2=2) - 1) / 2, -1, 1))
        w = ang / h
        al = np.abs(np.diff(w)) / h  # |d|omega|/dt| <= |omega'|: a lower estimate only
    return np.array([v.max(), acc.max(), w.max(), al.max()])


def _planar_motion(seed, n=5):
    rng = np.random.default_rng(seed)
    P = np.column_stack([np.cumsum(rng.uniform(0.5, 2.0, n)), rng.uniform(-1, 1, n),
                         np.cumsum(rng.uniform(-1.0, 1.0, n))])
    return interpolate_poses(P, scheme="classical").motion


def test_bernstein_product_matches_direct_evaluation():
    rng = np.random.default_rng(3)
    a = rng.normal(size=(2, 4))
    b = rng.normal(size=(2, 3))
    c = tm._bern_mul(a, b)
    assert c.shape == (2, 6)
    u = np.linspace(0, 1, 11)
    for s in range(2):
        assert np.allclose(_bern_eval(c[s], u), _bern_eval(a[s], u) * _bern_eval(b[s], u))
    d = tm._bern_diff(a)
    eps = 1e-6
    fd = (_bern_eval(a[0], u[1:-1] + eps) - _bern_eval(a[0], u[1:-1] - eps)) / (2 * eps)
    assert np.allclose(_bern_eval(d[0], u[1:-1]), fd, atol=1e-6)
    e = tm._elevate(a, 6)
    assert np.allclose(_bern_eval(e[1], u), _bern_eval(a[1], u))


@settings(deadline=None, max_examples=8)
@given(st.integers(0, 10_000))
def test_planar_bounds_are_upper_bounds_and_tight(seed):
    m = _planar_motion(seed)
    B = np.array(list(tm.derivative_bounds(m).as_dict().values()))
    fd = _fd_peaks(m)
    # upper bounds of the finite-difference peaks (which approach the true peaks from below
    # for the first derivatives; 1e-4 covers the second differences' truncation)
    assert np.all(B >= fd * (1 - 1e-4))
    # tight: within the refinement tolerance (0.4 %) and the differences' truncation, all four
    # (the angular acceleration bound bounds |phi''| itself, eq. T5)
    assert np.all(B <= fd * 1.01 + 1e-9)


def test_spatial_bounds_are_upper_bounds():
    rng = np.random.default_rng(1)
    q = rng.normal(size=(5, 4))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    q[np.sum(q * q[0], axis=1) < 0] *= -1
    q = q[0] + 0.4 * (q - q[0])
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    P = np.column_stack([np.cumsum(rng.uniform(0.5, 1.5, 5)), rng.uniform(-1, 1, (5, 2)), q])
    m = interpolate_spatial(P).motion
    B = np.array(list(tm.derivative_bounds(m).as_dict().values()))
    fd = _fd_peaks(m)
    assert np.all(B[:3] >= fd[:3] * (1 - 1e-4)) and B[3] >= fd[3] * (1 - 1e-3)
    assert np.all(B[:2] <= fd[:2] * 1.06 + 1e-9)
    # the angular speed against the library's own (analytic) angular velocity, sampled
    t = np.linspace(*m.t_range, 20001)
    assert B[2] >= np.linalg.norm(m.angular_velocity(t), axis=1).max() * (1 - 1e-9)


@pytest.mark.parametrize("limits", [{"max_speed": 0.7}, {"max_acceleration": 0.3},
                                    {"max_angular_speed": 0.2, "max_speed": 5.0},
                                    {"max_angular_acceleration": 0.05, "max_acceleration": 9.0}])
def test_time_scaling_respects_limits_and_keeps_the_path(limits):
    m = _planar_motion(7)
    ts = tm.time_scale(m, limits)
    assert ts.motion.t_range == pytest.approx((0.0, ts.duration))
    fd = _fd_peaks(ts.motion)
    for i, key in enumerate(tm.LIMIT_KEYS):
        if limits.get(key) is not None:
            assert fd[i] <= limits[key] * (1 + 1e-4)
            assert getattr(ts.peaks, ["speed", "acceleration", "angular_speed",
                                      "angular_acceleration"][i]) <= limits[key] * (1 + 1e-9)
    # the binding limit is met (within the bounds' refinement tolerance): the shortest scaling
    i = tm.LIMIT_KEYS.index(ts.binding)
    assert fd[i] >= limits[ts.binding] * (0.9 if i % 2 == 0 else 0.8)
    # the same curve of poses: p_scaled(s T) = p(s)
    s = np.linspace(0, 1, 101)
    assert np.allclose(ts.motion.matrices(s * ts.duration), m.matrices(s), atol=1e-9)


def test_time_scale_refuses_bad_limits():
    from ratmotion.errors import InvalidInputError

    with pytest.raises(InvalidInputError, match="max_speed: must be finite and > 0"):
        tm.time_scale(_planar_motion(0), {"max_speed": -1.0})


def test_quality_against_dense_chords():
    m = _planar_motion(11)
    q = tm.quality(m)
    a, b = m.t_range
    x = m.matrices(np.linspace(a, b, 200001))[:, 1:, 0]
    L = np.linalg.norm(np.diff(x, axis=0), axis=1).sum()
    assert q["path_length"] == pytest.approx(L, rel=1e-6)
    fd = _fd_peaks(m)
    assert q["peak_acceleration"] == pytest.approx(fd[1] * (b - a) ** 2 / L, rel=1e-3)
    # invariant under uniform time scaling
    q2 = tm.quality(tm.scale_motion(m, 37.0))
    assert q2["peak_acceleration"] == pytest.approx(q["peak_acceleration"], rel=1e-9)
    assert q2["speed_ratio"] == pytest.approx(q["speed_ratio"], rel=1e-9)


def _plan_scene_file(tmp_path, extra):
    text = (ROOT / "scenes" / "default.toml").read_text()
    path = tmp_path / "s.toml"
    path.write_text(text.replace("[plan]\n", "[plan]\n" + extra, 1))
    return path


def test_cli_time_scaled_plan(tmp_path, capsys):
    path = _plan_scene_file(tmp_path, "max_speed = 0.8\n")
    out = tmp_path / "o"
    code = main(["plan", str(path), "--out", str(out), "--json", "--max-angular-speed", "0.05"])
    assert code == 0
    doc = json.loads(capsys.readouterr().out)
    from ratmotion.motions.motion_json import motion_from_json

    m = motion_from_json(json.loads((out / "motion.json").read_text()))
    assert m.t_range == pytest.approx((0.0, doc["duration"]))
    assert doc["limits"]["max_speed"] == 0.8 and doc["limits"]["max_angular_speed"] == 0.05
    fd = _fd_peaks(m)
    assert fd[0] <= 0.8 * (1 + 1e-4) and fd[2] <= 0.05 * (1 + 1e-4)
    assert doc["peaks"]["speed"] <= 0.8 * (1 + 1e-9)
    assert doc["keyframes"][-1][0] == pytest.approx(doc["duration"])
    q = doc["quality"]
    assert q["keyframes"] == len(doc["keyframes"]) and q["control_positions"] == len(m.control)
    assert q["min_clearance_bound"] == pytest.approx(doc["min_distance"])


@pytest.mark.parametrize("extra, line", [
    ("max_speed = -1.0\n", "plan.max_speed: must be > 0, got -1"),
    ("max_angular_acceleration = 0\n", "plan.max_angular_acceleration: must be > 0, got 0"),
    ("scheme = \"cubic\"\n", "plan.scheme: unknown value 'cubic'"),
])
def test_bad_limits_in_scene(tmp_path, capsys, extra, line):
    path = _plan_scene_file(tmp_path, extra)
    assert main(["plan", str(path), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith(f"{path}: {line}")


def test_bad_limit_option(tmp_path, capsys):
    path = _plan_scene_file(tmp_path, "")
    assert main(["plan", str(path), "--out", str(tmp_path / "o"), "--max-acceleration", "-2"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err == [f"{path}: --max-acceleration: must be finite and > 0, got -2.0"]


@settings(max_examples=20, deadline=None)
@given(st.lists(st.tuples(st.floats(-3, 3), st.floats(-3, 3), st.floats(-1.2, 1.2)),
                min_size=3, max_size=6), st.booleans())
def test_derivatives_match_central_differences(rows, spatial):
    """N' and N'' of the normalized motion against central differences of ``matrices`` (step
    1e-4 in a unit range, between knots), planar and spatial."""
    P = np.array(rows, float)
    P[:, :2] += np.arange(len(P))[:, None] * 2.0  # distinct poses
    t = np.linspace(0.0, 1.0, len(P))
    if spatial:
        half = P[:, 2] / 2
        Q = np.column_stack([P[:, :2], np.zeros(len(P)), np.zeros((len(P), 2)), np.sin(half),
                             np.cos(half)])
        m = interpolate_spatial(Q, t).motion
    else:
        m = interpolate_poses(P, t).motion
    s = 0.5 * (t[1:] + t[:-1])  # between the knots (the keyframe times), where N is smooth
    d1, d2 = tm.derivatives(m, s)
    h1, h2 = 1e-4, 1e-4
    fd1 = (m.matrices(s + h1) - m.matrices(s - h1)) / (2 * h1)
    fd2 = (m.matrices(s + h2) - 2 * m.matrices(s) + m.matrices(s - h2)) / h2**2
    scale1 = 1 + np.abs(fd1).max()
    scale2 = 1 + np.abs(fd2).max()
    assert np.abs(d1 - fd1).max() <= 1e-5 * scale1
    assert np.abs(d2 - fd2).max() <= 1e-3 * scale2


# --- tightness of the uniform scaling: each limit bounds the quantity it names -------------

DENSE = 100_001


def _spatial_motion(seed, n=5, spread=0.4):
    rng = np.random.default_rng(seed)
    q = rng.normal(size=(n, 4))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    q[np.sum(q * q[0], axis=1) < 0] *= -1
    q = q[0] + spread * (q - q[0])
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    P = np.column_stack([np.cumsum(rng.uniform(0.5, 1.5, n)), rng.uniform(-1, 1, (n, 2)), q])
    return interpolate_spatial(P).motion


def _dense_peaks(motion, n=DENSE):
    """Sampled ``[|x'|, |x''|, |omega|, |omega'|]`` maxima at ``n`` parameters: the analytic
    derivatives of the normalized matrices (``derivative_matrices``, Leibniz's rule on the
    evaluated spline), ``omega`` and ``omega'`` as the axial vectors of ``R' R^T`` and of
    the skew part of ``R'' R^T``; for a planar motion the angle's ``phi'`` and ``phi''``
    from ``phi = atan2(R10, R00)``: ``phi' = c s' - s c'`` and ``phi'' = c s'' - s c''``."""
    t = np.linspace(*motion.t_range, n)
    R = motion.matrices(t)[:, 1:, 1:]
    D1 = motion.derivative_matrices(t, 1)
    D2 = motion.derivative_matrices(t, 2)
    v = np.linalg.norm(D1[:, 1:, 0], axis=1)
    a = np.linalg.norm(D2[:, 1:, 0], axis=1)
    if R.shape[-1] == 2:
        c, s = R[:, 0, 0], R[:, 1, 0]
        w = np.abs(c * D1[:, 2, 1] - s * D1[:, 1, 1])
        al = np.abs(c * D2[:, 2, 1] - s * D2[:, 1, 1])
    else:
        def axial(X):
            return np.stack([X[:, 2, 1] - X[:, 1, 2], X[:, 0, 2] - X[:, 2, 0],
                             X[:, 1, 0] - X[:, 0, 1]], axis=1) / 2
        Rt = np.swapaxes(R, 1, 2)
        w = np.linalg.norm(axial(D1[:, 1:, 1:] @ Rt), axis=1)
        al = np.linalg.norm(axial(D2[:, 1:, 1:] @ Rt), axis=1)
    return np.array([v.max(), a.max(), w.max(), al.max()])


_MOTIONS = {"planar-3": lambda: _planar_motion(3), "planar-7": lambda: _planar_motion(7),
            "planar-21": lambda: _planar_motion(21, n=8),
            "spatial-1": lambda: _spatial_motion(1), "spatial-5": lambda: _spatial_motion(5, 6, 0.8)}
_LIMITS = {"max_speed": 0.7, "max_acceleration": 0.3, "max_angular_speed": 0.2,
           "max_angular_acceleration": 0.05}


def _reached(motion, key):
    """``(scaled peak / limit, all peaks / limits)`` of the motion scaled to ``key`` alone."""
    ts = tm.time_scale(motion, {key: _LIMITS[key]})
    assert ts.binding == key
    i = tm.LIMIT_KEYS.index(key)
    return _dense_peaks(ts.motion)[i] / _LIMITS[key], ts


@pytest.mark.parametrize("name", sorted(_MOTIONS))
@pytest.mark.parametrize("key", tm.LIMIT_KEYS)
def test_each_limit_holds_everywhere_and_is_reached(name, key):
    """10^5 samples of the scaled motion: the named quantity stays within its limit and
    reaches at least 0.99 of it (the scaling is within 1 % of the shortest uniform one)."""
    ratio, ts = _reached(_MOTIONS[name](), key)
    assert ratio <= 1 + 1e-9
    assert ratio >= 0.99
    field = ["speed", "acceleration", "angular_speed", "angular_acceleration"]
    assert getattr(ts.peaks, field[tm.LIMIT_KEYS.index(key)]) <= _LIMITS[key] * (1 + 1e-9)


@pytest.mark.parametrize("seed", [0, 4, 9])
def test_bounds_against_dense_peaks(seed):
    """The bounds are above the 10^5-sample peaks and within 1 % of them (planar, spatial)."""
    for m in (_planar_motion(seed, n=6), _spatial_motion(seed, 6, 0.6)):
        B = np.array(list(tm.derivative_bounds(m).as_dict().values()))
        fd = _dense_peaks(m)
        assert np.all(B >= fd * (1 - 1e-9))
        assert np.all(B <= fd * 1.01 + 1e-12)


@pytest.mark.parametrize("key", ["max_acceleration", "max_angular_acceleration"])
def test_a_loosened_bound_is_caught(monkeypatch, key):
    """The tightness check has teeth: bounds loosened by 3 % (what the previous
    ``|R''|_F / sqrt(2)`` bound does to the angular acceleration, and more) leave the scaled
    motion below 0.99 of its binding limit."""
    orig = tm.derivative_bounds
    i = tm.LIMIT_KEYS.index(key)

    def loose(motion, **kw):
        vals = list(orig(motion, **kw).as_dict().values())
        vals[i] *= 1.03
        return tm.DerivativeBounds(*vals)

    monkeypatch.setattr(tm, "derivative_bounds", loose)
    ratio, _ = _reached(_planar_motion(7), key)
    assert ratio < 0.99


def test_previous_angular_acceleration_bound_is_loose():
    """``|R''|_F / sqrt(2) = sqrt(phi''^2 + phi'^4)`` (the centripetal term included) is an
    upper bound of ``|phi''|`` that a pure angular-acceleration limit does not reach: on this
    motion it leaves ``|phi''|`` far below the limit, which the check above rejects."""
    m = _planar_motion(7)
    t = np.linspace(*m.t_range, DENSE)
    D2 = m.derivative_matrices(t, 2)
    loose = np.linalg.norm(D2[:, 1:, 1:], axis=(1, 2)).max() / np.sqrt(2)
    assert _dense_peaks(m)[3] < 0.99 * loose


# --- the time-optimal re-timing -------------------------------------------------------------


def _retimed_peaks(motion, rt, n=DENSE):
    """Peaks / limits of the re-timed trajectory at ``n`` times: ``s(t)`` piecewise quadratic
    from the samples (``Retiming.at``), the chain rule on the motion's analytic derivatives
    (``derivative_matrices``) for the velocity ``p_s sdot``, acceleration
    ``p_s sddot + p_ss sdot^2`` and the angular quantities (:func:`_dense_peaks`' formulas)."""
    T = np.linspace(0.0, rt.duration, n)
    s, sd, sdd = rt.at(T)
    R = motion.matrices(s)[:, 1:, 1:]
    D1, D2 = motion.derivative_matrices(s, 1), motion.derivative_matrices(s, 2)
    if R.shape[-1] == 2:
        c, sn = R[:, 0, 0], R[:, 1, 0]
        ws = (c * D1[:, 2, 1] - sn * D1[:, 1, 1])[:, None]
        wss = (c * D2[:, 2, 1] - sn * D2[:, 1, 1])[:, None]
    else:
        Rt = np.swapaxes(R, 1, 2)
        X1, X2 = D1[:, 1:, 1:] @ Rt, D2[:, 1:, 1:] @ Rt
        ws = np.stack([X1[:, 2, 1] - X1[:, 1, 2], X1[:, 0, 2] - X1[:, 2, 0], X1[:, 1, 0] - X1[:, 0, 1]], 1) / 2
        wss = np.stack([X2[:, 2, 1] - X2[:, 1, 2], X2[:, 0, 2] - X2[:, 2, 0], X2[:, 1, 0] - X2[:, 0, 1]], 1) / 2
    ps, pss = D1[:, 1:, 0], D2[:, 1:, 0]
    return {"max_speed": np.linalg.norm(ps * sd[:, None], axis=1).max(),
            "max_acceleration": np.linalg.norm(ps * sdd[:, None] + pss * sd[:, None] ** 2, axis=1).max(),
            "max_angular_speed": np.linalg.norm(ws * sd[:, None], axis=1).max(),
            "max_angular_acceleration": np.linalg.norm(ws * sdd[:, None] + wss * sd[:, None] ** 2, axis=1).max()}


@pytest.mark.parametrize("name", ["planar-7", "spatial-5"])
@pytest.mark.parametrize("limits", [{"max_acceleration": 0.3},
                                    {"max_angular_acceleration": 0.05, "max_speed": 0.7},
                                    {"max_speed": 0.7, "max_acceleration": 0.3,
                                     "max_angular_speed": 0.2, "max_angular_acceleration": 0.05}])
def test_optimal_retiming_is_no_slower_and_within_the_limits(name, limits):
    """Never slower than the uniform scaling; every limit holds at 10^5 samples of the
    re-timed trajectory (the discretization margin ``RETIME_MARGIN`` = 1 % is applied at the
    grid points and covers the intervals: no tolerance here beyond rounding), starts and ends
    no faster than the uniform scaling, and the parameter runs over the whole motion."""
    m = _MOTIONS[name]()
    ts = tm.time_scale(m, limits)
    rt = tm.optimal_retiming(m, limits)
    assert rt.duration <= ts.duration * (1 + 1e-12)
    got = _retimed_peaks(m, rt)
    for k, v in limits.items():
        assert got[k] <= v * (1 + 1e-9), (k, got[k] / v)
    r_uniform = (m.t_range[1] - m.t_range[0]) / ts.duration
    assert rt.sdot[0] <= r_uniform * (1 + 1e-9) and rt.sdot[-1] <= r_uniform * (1 + 1e-9)
    s, _, _ = rt.at([0.0, rt.duration])
    assert s == pytest.approx(m.t_range, abs=1e-9)
    # consistency of the samples: times from the rates (trapezoid in sdot over ds)
    ds = np.diff(rt.s)
    assert np.allclose(np.diff(rt.t), 2 * ds / (rt.sdot[1:] + rt.sdot[:-1]), rtol=1e-9)


def test_optimal_retiming_is_faster_where_the_limit_binds_once():
    """A limit reached at one place only leaves slack elsewhere: the optimal re-timing is
    markedly shorter than the uniform scaling (here under 0.8 of it) and some limit is
    reached to within 5 % by it (it is not slow everywhere)."""
    m = _planar_motion(7)
    limits = {"max_acceleration": 0.3}
    rt = tm.optimal_retiming(m, limits)
    assert not rt.uniform and rt.duration < 0.8 * tm.time_scale(m, limits).duration
    assert _retimed_peaks(m, rt)["max_acceleration"] >= 0.95 * 0.3


def test_optimal_retiming_needs_a_limit():
    from ratmotion.errors import InvalidInputError

    with pytest.raises(InvalidInputError, match="timing: 'optimal' needs"):
        tm.optimal_retiming(_planar_motion(0), {})


def test_cli_optimal_timing(tmp_path, capsys):
    """``[plan] timing = "optimal"``: result.json reports both durations and the re-timing
    samples; the motion (geometry, duration, certificate) is the uniform one."""
    path = _plan_scene_file(tmp_path, 'timing = "optimal"\nmax_speed = 0.8\nmax_acceleration = 0.5\n')
    out = tmp_path / "o"
    assert main(["plan", str(path), "--out", str(out), "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    t = doc["timing"]
    assert t["mode"] == "optimal" and t["uniform_duration"] == pytest.approx(doc["duration"])
    assert t["optimal_duration"] <= t["uniform_duration"]
    r = t["retiming"]
    assert r["t"][-1] == pytest.approx(t["optimal_duration"]) and len(r["s"]) == len(r["t"])
    assert r["s"][0] == pytest.approx(0.0) and r["s"][-1] == pytest.approx(doc["duration"])
    from ratmotion.motions.motion_json import motion_from_json

    m = motion_from_json(json.loads((out / "motion.json").read_text()))
    rt = tm.Retiming(*(np.array(r[k]) for k in ("t", "s", "sdot", "sddot")), r["duration"],
                     r["uniform"])
    got = _retimed_peaks(m, rt)
    assert got["max_speed"] <= 0.8 * (1 + 1e-9) and got["max_acceleration"] <= 0.5 * (1 + 1e-9)


def test_bad_timing_in_scene(tmp_path, capsys):
    path = _plan_scene_file(tmp_path, 'timing = "fast"\n')
    assert main(["plan", str(path), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith(f"{path}: plan.timing: unknown value 'fast'")


@pytest.mark.parametrize("limits, words", [
    ({"max_sped": 0.01}, ("max_sped", "did you mean max_speed")),
    ([0.01], ("limits", "mapping")),
    ({"max_speed": "1"}, ("max_speed", "number")),
    ({"max_speed": -1.0}, ("max_speed",)),
    ({"max_speed": 1e-200}, ("max_speed", "too small")),
    ({"max_speed": 1e300}, ("max_speed", "too large")),
])
def test_time_scale_refuses_wrong_limits_by_name(limits, words):
    # a misspelt key was dropped silently, 1e-200 overflowed: each is one named refusal now
    from ratmotion.errors import InvalidInputError
    from ratmotion.motions.interpolate import interpolate_poses
    from ratmotion.planning.planner.timing import time_scale

    motion = interpolate_poses([[0, 0, 0], [1, 0, 0.5], [2, 1, 1]]).motion
    with pytest.raises(InvalidInputError) as info:
        time_scale(motion, limits)
    assert all(w in str(info.value) for w in words), str(info.value)
