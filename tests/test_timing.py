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
    # tight: within the refinement tolerance, except the angular acceleration bound, which is
    # |R''|_F / sqrt(2) = sqrt(phi''^2 + phi'^4) >= |phi''| by construction
    assert np.all(B[:3] <= fd[:3] * 1.06 + 1e-9)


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
