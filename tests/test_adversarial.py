"""Adversarial tests of the planar certificate: the inputs most likely to fool it.

Every accepted motion must be bounded as it is (nearly equiform control positions, first rows
not exactly (w, 0, 0), large offsets, tiny bodies far away, repeated knots, sign-flipped
weights), and every other input refused in one line.  The oracle is independent of the
library: scipy's BSpline evaluates the control matrices as given, and the real image of the
body at a time is computed point by point (a circle through 2048 boundary points).

``RATMOTION_ADVERSARIAL=1`` runs a larger profile (more examples).
"""

from __future__ import annotations

import json
import os
import subprocess
import sys

import numpy as np
import pytest
import shapely
from hypothesis import HealthCheck, given, settings, strategies as st
from scipy.interpolate import BSpline

from ratmotion.geometry import certify as certify_mod
from ratmotion.geometry import hulls as hulls_mod
from ratmotion.geometry.certify import certify_planar
from ratmotion.geometry.figures import ObstacleSet, PlanarShape
from ratmotion.errors import InvalidInputError
from ratmotion.motions.planar import PlanarMotion
from ratmotion.motions.tolerances import EQUIFORM_TOL

BIG = os.environ.get("RATMOTION_ADVERSARIAL") == "1"
N_EX = 200 if BIG else 25
EPS = np.finfo(float).eps


def _settings(n: int = N_EX):
    return settings(deadline=None, max_examples=n, suppress_health_check=[HealthCheck.too_slow])


# ---- the oracle --------------------------------------------------------------------------------
def real_matrices(knots, control, degree, t):
    """M(t) of the control matrices as given (scipy's de Boor evaluation), (T, 3, 3)."""
    c = np.asarray(control, float)
    spl = BSpline(np.asarray(knots, float), c.reshape(len(c), 9), degree, extrapolate=False)
    t = np.clip(np.asarray(t, float), knots[degree], np.nextafter(knots[len(c)], -np.inf))
    return spl(t).reshape(-1, 3, 3)


def real_image_points(M, body, count=2048):
    """Points of the real image of the body under each matrix (T, P, 2): polygon vertices, or
    ``count`` boundary points of a circle (all in the image, an inner bound of it)."""
    if body["kind"] == "circle":
        a = np.linspace(0, 2 * np.pi, count, endpoint=False)
        pts = np.asarray(body["center"]) + body["radius"] * np.stack([np.cos(a), np.sin(a)], 1)
    else:
        pts = np.asarray(body["polygon"], float)
    hom = np.concatenate([np.ones((len(pts), 1)), pts], axis=1)
    X = np.einsum("tij,pj->tpi", M, hom)
    return X[..., 1:] / X[..., :1]


def shape_of(body):
    if body["kind"] == "circle":
        return PlanarShape.from_circle(body["center"], body["radius"])
    return PlanarShape.from_polygon(body["polygon"])


# ---- generators --------------------------------------------------------------------------------
def _equiform(w, x, y, rho, theta):
    b, c = w * rho * np.cos(theta), w * rho * np.sin(theta)
    return np.array([[w, 0.0, 0.0], [w * x, b, -c], [w * y, c, b]])


@st.composite
def adversarial_case(draw, *, max_log_ratio: float = 12.0, attack: bool = False):
    """A motion near the edge of the accepted class, a body, and the ideal (exactly equiform)
    control matrices it was perturbed from."""
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    k = draw(st.integers(1, 3))
    n = draw(st.integers(k + 1, k + 3))
    inner = n - k - 1
    if inner:  # inner knots from a small set: repeated knots (multiplicity up to k) are common
        vals = np.sort(rng.choice([0.25, 0.5, 0.5, 0.75], size=inner))
        counts = np.unique(vals, return_counts=True)[1]
        if counts.max() > k:
            vals = np.linspace(0, 1, inner + 2)[1:-1]
    else:
        vals = np.zeros(0)
    knots = np.concatenate([np.zeros(k + 1), vals, np.ones(k + 1)])
    log_size = draw(st.floats(-3, 3))
    size = 10.0**log_size
    log_ratio = draw(st.floats(0, max_log_ratio))
    off = min(10.0 ** (log_size + log_ratio), 9e8) * rng.choice([-1, 1], 2) * rng.uniform(0.5, 1, 2)
    circle = draw(st.booleans())
    if circle:
        body = {"kind": "circle", "center": list(rng.uniform(-1, 1, 2) * size), "radius": size}
    else:
        w_, h_ = size, size * rng.uniform(0.2, 1)
        body = {"kind": "polygon", "polygon": [[-w_, -h_], [w_, -h_ * 0.5], [w_ * 0.7, h_], [-w_, h_]]}
    w = rng.uniform(0.3, 3, n)
    xy = off + size * rng.uniform(-3, 3, (n, 2))
    ideal = np.stack([_equiform(w[i], xy[i, 0], xy[i, 1], rng.uniform(0.8, 1.25), rng.uniform(-1.5, 1.5))
                      for i in range(n)])
    control = ideal.copy()
    top = np.log10(0.45 * EQUIFORM_TOL)
    d_l = 10.0 ** draw(st.floats(top - 1 if attack else -15, top))
    d_0 = 10.0 ** draw(st.floats(top - 1 if attack else -15, top))
    size_l = np.abs(ideal[:, 1:, 1:]).max(axis=(1, 2))
    control[:, 1:, 1:] += d_l * size_l[:, None, None] * rng.uniform(-1, 1, (n, 2, 2))
    reach = 1.0 + np.hypot(ideal[:, 1, 0], ideal[:, 2, 0]) / w
    size_0 = np.maximum(w, size_l)
    g = rng.normal(size=(n, 2))
    g /= np.linalg.norm(g, axis=1, keepdims=True)
    control[:, 0, 1:] = g * (d_0 * size_0 / reach)[:, None]
    if draw(st.booleans()):  # the same motion, every matrix times -1
        control, ideal = -control, -ideal
    return {"degree": k, "knots": knots, "control": control, "ideal": ideal, "body": body, "size": size}


def _support_gap(case, t):
    """Direction d, support point and the widths by which the real image at t reaches beyond
    the ideal image along d (the largest over 256 directions)."""
    k, u = case["degree"], case["knots"]
    Pr = real_image_points(real_matrices(u, case["control"], k, [t]), case["body"])[0]
    Pi = real_image_points(real_matrices(u, case["ideal"], k, [t]), case["body"])[0]
    a = np.linspace(0, 2 * np.pi, 256, endpoint=False)
    D = np.stack([np.cos(a), np.sin(a)], 1)
    ref = Pr.mean(axis=0)
    hr = ((Pr - ref) @ D.T).max(axis=0)
    hi = ((Pi - ref) @ D.T).max(axis=0)
    j = int(np.argmax(hr - hi))
    x_star = Pr[int(np.argmax((Pr - ref) @ D[j]))]
    return D[j], x_star, float(hr[j] - hi[j]), ref


def _square(center, d, half):
    e = np.array([-d[1], d[0]])
    return shapely.Polygon([center - half * d - half * e, center + half * d - half * e,
                            center + half * d + half * e, center - half * d + half * e])


def _attack_scene(case, t, depth_fraction=0.5):
    """An obstacle that overlaps the real image at t but misses the ideal one: its near face
    lies ``depth_fraction`` of the way from the real image's support line to the ideal one's."""
    d, x_star, gap, _ = _support_gap(case, t)
    half = 0.05 * case["size"]
    eps = depth_fraction * gap if gap > 0 else 0.01 * case["size"]  # no bulge: a plain overlap
    near_face = x_star - eps * d
    return _square(near_face + half * d, d, half), gap


def _truly_hit(case, obstacle, t):
    pts = real_image_points(real_matrices(case["knots"], case["control"], case["degree"], [t]), case["body"])[0]
    return bool(shapely.contains(obstacle, shapely.points(pts)).any() or
                shapely.intersects(obstacle, shapely.Polygon(pts).convex_hull))


def _run(case, obstacles, **kw):
    m = PlanarMotion(case["degree"], case["knots"], case["control"])
    return certify_planar(m, shape_of(case["body"]), ObstacleSet.from_shapes(obstacles), **kw)


# ---- the invariants ----------------------------------------------------------------------------
@_settings()
@given(adversarial_case(max_log_ratio=2.0, attack=True), st.floats(0.05, 0.95))
def test_an_obstacle_in_the_real_image_is_never_certified_free(case, t):
    obstacle, gap = _attack_scene(case, t)
    assert _truly_hit(case, obstacle, t)  # the oracle: the real body at t overlaps it
    cert = _run(case, [obstacle], bound_clearance=False)
    assert cert.verdict != "free"


@_settings(N_EX if BIG else 15)
@given(adversarial_case(), st.floats(0.05, 0.95), st.floats(-2.0, 2.0))
def test_free_verdicts_and_clearance_bounds_hold_under_dense_evaluation(case, t, shift):
    """Any scale (coordinate/size ratios up to 1e12): an obstacle near the real image at t,
    pushed off by ``shift`` body sizes; a free verdict must hold at 2001 evaluated times, and
    its clearance bound must not exceed the sampled distance (of inner bounds of the real
    images: never below the true distance)."""
    d, x_star, _, _ = _support_gap(case, t)
    half = 0.05 * case["size"]
    obstacle = _square(x_star + (shift * case["size"] * 0.1 + half) * d, d, half)
    cert = _run(case, [obstacle])
    ts = np.linspace(0, 1, 2001)
    pts = real_image_points(real_matrices(case["knots"], case["control"], case["degree"], ts), case["body"], 256)
    hulls = shapely.convex_hull(shapely.multipoints(pts))
    dist = shapely.distance(hulls, obstacle)
    coord = float(np.abs(pts).max())
    if cert.verdict == "free":
        assert dist.min() > 0
        assert cert.min_distance <= dist.min() + 64 * EPS * coord
    if (dist == 0).any():
        assert cert.verdict != "free"


@_settings(15)
@given(adversarial_case(max_log_ratio=2.0, attack=True))
def test_sign_flipped_motion_gets_the_same_verdict(case):
    obstacle, _ = _attack_scene(case, 0.5, depth_fraction=-50.0)  # a near miss or a hit
    flipped = dict(case, control=-case["control"])
    a = _run(case, [obstacle], bound_clearance=False)
    b = _run(flipped, [obstacle], bound_clearance=False)
    assert a.verdict == b.verdict and a.t_hit == b.t_hit


# ---- a broken margin model must be caught ------------------------------------------------------
def _old_circle_offsets(figure, ctrl):  # no margin: sqrt(b^2 + c^2) / w, first row ignored
    if not figure.is_circle:
        return np.zeros(ctrl.shape[0])
    s = np.hypot(ctrl[:, :, 1, 1], ctrl[:, :, 2, 1]) / ctrl[:, :, 0, 0]
    return figure.radius * s.max(axis=1) * (1.0 + 16 * EPS)


def _support(knots, control, degree, body, t, d):
    """Exact support value of the real image along d at times t: polygons by their vertices;
    circles (affine matrices only) by the ellipse's closed form d.c(t) + r |L(t)^T d|."""
    M = real_matrices(knots, control, degree, np.atleast_1d(t))
    if body["kind"] == "circle":
        assert np.all(M[:, 0, 1:] == 0)
        c = np.asarray(body["center"])
        ctr = (M[:, 1:, 0] + M[:, 1:, 1:] @ c) / M[:, :1, 0]
        L = M[:, 1:, 1:] / M[:, :1, :1]
        return ctr @ d + body["radius"] * np.linalg.norm(np.einsum("tji,j->ti", L, d), axis=1)
    return (real_image_points(M, body) @ d).max(axis=1)


def _max_over_t(f):
    from scipy.optimize import minimize_scalar

    ts = np.linspace(0, 1, 4001)
    v = f(ts)
    i = int(np.argmax(v))
    lo, hi = ts[max(i - 1, 0)], ts[min(i + 1, len(ts) - 1)]
    r = minimize_scalar(lambda x: -float(f(np.array([x]))[0]), bounds=(lo, hi), method="bounded",
                        options={"xatol": 1e-13})
    return (float(r.x), -float(r.fun)) if -r.fun > v[i] else (float(ts[i]), float(v[i]))


def _exact_attack(case, d):
    """An obstacle (a large square) whose face, normal to d, lies halfway between the largest
    support value of the real motion and that of the ideal one: hit by the real body at the
    time t* of its largest support value, missed by the ideal motion at every time."""
    k, u, body = case["degree"], case["knots"], case["body"]
    t_r, h_r = _max_over_t(lambda t: _support(u, case["control"], k, body, t, d))
    _, h_i = _max_over_t(lambda t: _support(u, case["ideal"], k, body, t, d))
    gap = h_r - h_i
    M = real_matrices(u, case["control"], k, [t_r])
    if body["kind"] == "circle":  # the ellipse's support point
        c = np.asarray(body["center"])
        L = M[0, 1:, 1:] / M[0, 0, 0]
        v = L.T @ d
        x_star = (M[0, 1:, 0] + M[0, 1:, 1:] @ c) / M[0, 0, 0] + body["radius"] * L @ (v / np.linalg.norm(v))
    else:
        P = real_image_points(M, body)[0]
        x_star = P[int(np.argmax(P @ d))]
    half = 5.0 * case["size"]
    face = x_star - 0.5 * gap * d
    return _square(face + half * d, d, half), gap, t_r, x_star


def _false_frees(kind, count=12):
    """How many of ``count`` constructed attacks (bodies of the given kind, deviations at 0.9
    of the tolerance) are certified free; every attack is a true collision by construction."""
    found = tried = 0
    seeds = np.random.default_rng(11).integers(0, 2**32 - 1, count)
    for s in seeds:
        rng = np.random.default_rng(int(s))
        k, n = 2, 3
        w = rng.uniform(0.5, 2, n)
        xy = 5.0 + rng.uniform(-3, 3, (n, 2))
        ideal = np.stack([_equiform(w[i], xy[i, 0], xy[i, 1], 1.0, rng.uniform(-1, 1)) for i in range(n)])
        control = ideal.copy()
        if kind == "circle":
            control[:, 2, 2] *= 1 + 0.9 * EQUIFORM_TOL  # an ellipse, within the tolerance
            body = {"kind": "circle", "center": [0.0, 0.0], "radius": 1.0}
        else:
            g = rng.normal(size=(n, 2))
            g /= np.linalg.norm(g, axis=1, keepdims=True)
            reach = 1.0 + np.hypot(ideal[:, 1, 0], ideal[:, 2, 0]) / w
            size_0 = np.maximum(w, np.abs(ideal[:, 1:, 1:]).max(axis=(1, 2)))
            control[:, 0, 1:] = g * (0.9 * EQUIFORM_TOL * size_0 / reach)[:, None]
            body = {"kind": "polygon", "polygon": [[-1, -0.5], [1, -0.5], [1, 0.5], [-1, 0.5]]}
        case = {"degree": k, "knots": np.array([0, 0, 0, 1, 1, 1.0]), "control": control, "ideal": ideal,
                "body": body, "size": 1.0}
        best = None
        for a in rng.uniform(0, 2 * np.pi, 8):
            d = np.array([np.cos(a), np.sin(a)])
            att = _exact_attack(case, d)
            if best is None or att[1] > best[1]:
                best = att
        obstacle, gap, t_r, x_star = best
        if gap < 1e-11:  # no measurable bulge along the tried directions
            continue
        assert shapely.contains_xy(obstacle, *x_star)  # a point of the real body at t_r
        tried += 1
        found += _run(case, [obstacle], bound_clearance=False, max_pieces=2048).verdict == "free"
    assert tried >= count // 2
    return found


def test_the_circle_margin_is_needed(monkeypatch):
    assert _false_frees("circle") == 0
    monkeypatch.setattr(certify_mod, "_circle_offsets", _old_circle_offsets)
    assert _false_frees("circle") > 0  # the unmargined model is fooled: these tests can fail


def test_the_first_row_is_needed(monkeypatch):
    assert _false_frees("polygon") == 0
    real = hulls_mod.control_point_columns

    def old_columns(ctrl, parts, **kw):  # the model before: every position divided by E_j[0, 0]
        C = np.array(ctrl, dtype=float)
        C[:, :, 0, 1:] = 0.0
        return real(C, parts)

    monkeypatch.setattr(certify_mod, "control_point_columns", old_columns)
    assert _false_frees("polygon") > 0


# ---- refusals: one line each, exit 2 -----------------------------------------------------------
def _E(w, x, y, b=1.0, c=0.0, d11=None, g=0.0):
    d11 = b if d11 is None else d11
    return [[w, g, 0.0], [w * x, b, -c], [w * y, c, d11]]


def _write_scene(tmp_path, name, motion, body="circle = { center = [0.0, 0.0], radius = 1.0 }",
                 obstacle="polygon = [[5.0, -3.0], [5.2, -3.0], [5.2, 3.0], [5.0, 3.0]]"):
    (tmp_path / f"{name}.json").write_text(json.dumps(motion))
    scene = tmp_path / f"{name}.toml"
    scene.write_text(f'format = "ratmotion-scene/1"\nname = "{name}"\nspace = "planar"\n'
                     f'[workspace]\nbounds = [[-1e9, -1e9], [1e9, 1e9]]\n[body]\n{body}\n'
                     f'[[obstacles]]\n{obstacle}\n[motion]\nfile = "{name}.json"\n')
    return scene


def _cli(*args):
    """The command line in process (as the console script runs it): returncode, stdout, stderr."""
    import contextlib
    import io
    import types

    from ratmotion.cli.main import main

    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = main([str(a) for a in args])
    return types.SimpleNamespace(returncode=code, stdout=out.getvalue(), stderr=err.getvalue())


REFUSED = {
    # class 1: a stretched linear block at a large translation
    "stretched": ({"degree": 1, "knots": [0, 0, 1, 1],
                   "control": [_E(1, 999999999.0, 0, 1, 0, 1.99), _E(1, 999999999.05, 0, 1, 0, 1.99)]},
                  r"control\[0\]: not an equiform position.*linear block"),
    # class 2: a first row (w, 0.0009, 0) near x = 1e6
    "first row": ({"degree": 1, "knots": [0, 0, 1, 1],
                   "control": [_E(1, 1e6, 0, g=0.0009), _E(1, 1e6, 5, g=0.0009)]},
                  r"control\[0\]: not an equiform position.*first row"),
    # class 4: a jump across the wall
    "jump": ({"degree": 1, "knots": [0, 0, 0.5, 0.5, 1, 1],
              "control": [_E(1, 0, 0), _E(1, 0, 1), _E(1, 10, 1), _E(1, 10, 0)]},
             r"knots: inner knot 0.5 has multiplicity 2 .*jumps"),
    # class 6: a finite, positive, tiny weight
    "tiny weight": ({"degree": 1, "knots": [0, 0, 1, 1],
                     "control": [_E(1, 0, 0), [[1e-308, 0, 0], [1.0, 1.0, 0], [0.0, 0, 1.0]]]},
                    r"control\[1\]: weight 1e-308 is too small"),
}


@pytest.mark.parametrize("command", ["check", "sweep"])
@pytest.mark.parametrize("name", sorted(REFUSED))
def test_refused_inputs_give_one_line_and_exit_2(tmp_path, name, command):
    motion, pattern = REFUSED[name]
    scene = _write_scene(tmp_path, name.replace(" ", "_"), motion)
    r = _cli(command, scene)
    assert r.returncode == 2, (r.stdout, r.stderr)
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in r.stderr
    assert lines[0].startswith(f"{scene}: motion.file: ")
    import re

    assert re.search(pattern, lines[0]), lines[0]


def test_negative_weight_motion_is_checked_like_the_positive_one(tmp_path):
    pos = {"degree": 1, "knots": [0, 0, 1, 1], "control": [_E(1, 0, 0), _E(1, 10, 0)]}
    neg = dict(pos, control=[[[-v for v in row] for row in m] for m in pos["control"]])
    outs = []
    for name, motion in (("pos", pos), ("neg", neg)):
        r = _cli("check", _write_scene(tmp_path, name, motion), "--json")
        assert r.returncode == 1, r.stderr  # the circle crosses the wall at x = 5
        outs.append(json.loads(r.stdout))
    assert outs[0]["t_hit"] == outs[1]["t_hit"] and outs[0]["obstacle"] == outs[1]["obstacle"]
    r = _cli("sweep", _write_scene(tmp_path, "neg", neg), "--json")
    assert r.returncode == 0, r.stderr


def test_errors_raised_during_a_check_name_the_scene(tmp_path):
    # a weight function that changes sign passes through the absolute line: refused, prefixed
    motion = {"degree": 1, "knots": [0, 0, 1, 1], "control": [_E(1, 0, 0), [[-1.0, 0, 0], [-10.0, -1.0, 0], [0.0, 0, -1.0]]]}
    r = _cli("check", _write_scene(tmp_path, "through", motion))
    assert r.returncode == 2
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(str(tmp_path / "through.toml") + ": motion: "), lines


def test_a_continuous_c0_joint_is_accepted():
    # multiplicity degree + 1 where the pieces meet (different weights, same displacement)
    c = [_E(1, 0, 0), _E(1, 1, 0), _E(2, 1, 0, b=2.0), _E(1, 2, 0)]
    m = PlanarMotion(1, [0, 0, 0.5, 0.5, 1, 1], np.array(c))
    assert np.allclose(m.matrices([0.5 - 1e-12])[0], m.matrices([0.5])[0], atol=1e-9)
    with pytest.raises(InvalidInputError, match="jumps"):
        PlanarMotion(1, [0, 0, 0.5, 0.5, 1, 1], np.array([_E(1, 0, 0), _E(1, 1, 0), _E(2, 1.5, 0), _E(1, 2, 0)]))


# ---- spatial motions: the same classes -----------------------------------------------------------
def _write_spatial(tmp_path, name, motion):
    (tmp_path / f"{name}.json").write_text(json.dumps(motion))
    scene = tmp_path / f"{name}.toml"
    scene.write_text(f'format = "ratmotion-scene/1"\nname = "{name}"\nspace = "spatial"\n'
                     f'[workspace]\nbounds = [[-10.0, -10.0, -10.0], [10.0, 10.0, 10.0]]\n'
                     f'[body]\nbox = [0.4, 0.4, 0.4]\n[[obstacles]]\nbox = [0.2, 4.0, 4.0]\n'
                     f'pose = [2.5, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0]\n[motion]\nfile = "{name}.json"\n')
    return scene


def _T(x):
    m = np.eye(4)
    m[1, 0] = x
    return m.tolist()


def test_spatial_jump_is_refused_in_one_line(tmp_path):
    # a jump from x = 0 to x = 5 across the wall at x = 2.5
    motion = {"space": "spatial", "degree": 1, "knots": [0, 0, 0.5, 0.5, 1, 1],
              "control": [_T(0), _T(0), _T(5), _T(5)]}
    scene = _write_spatial(tmp_path, "jump3", motion)
    for command in ("check", "sweep"):
        r = _cli(command, scene)
        assert r.returncode == 2, (r.stdout, r.stderr)
        lines = r.stderr.strip().splitlines()
        assert len(lines) == 1 and "jumps" in lines[0] and lines[0].startswith(f"{scene}: ")


def test_spatial_negative_weight_is_checked_like_the_positive_one(tmp_path):
    pos = {"space": "spatial", "degree": 1, "knots": [0, 0, 1, 1], "control": [_T(0), _T(5)]}
    neg = dict(pos, control=(-np.array(pos["control"])).tolist())
    outs = []
    for name, motion in (("pos3", pos), ("neg3", neg)):
        r = _cli("check", _write_spatial(tmp_path, name, motion), "--json")
        assert r.returncode == 1, r.stderr  # the box crosses the wall
        outs.append(json.loads(r.stdout))
    assert outs[0]["t_hit"] == outs[1]["t_hit"] and outs[0]["obstacle"] == outs[1]["obstacle"]


def test_ctrl_c_prints_one_line_and_no_traceback(tmp_path):
    import signal
    import time

    scenes = os.path.abspath(os.path.join(os.path.dirname(__file__), "..", "scenes"))
    scene = tmp_path / "long.toml"  # a spatial sweep that runs for seconds
    text = open(os.path.join(scenes, "spatial_ring_rod.toml")).read()
    scene.write_text(text.replace('mesh = "meshes/', f'mesh = "{scenes}/meshes/'))
    # (a job started in the background of a non-interactive shell inherits SIGINT ignored;
    # the command line is tested as a terminal runs it)
    p = subprocess.Popen([sys.executable, "-m", "ratmotion.cli", "sweep", str(scene)],
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                         preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    time.sleep(1.5)  # (imports or sweeping: a Ctrl-C inside an import waits for its end)
    p.send_signal(signal.SIGINT)
    out, err = p.communicate(timeout=60)
    assert p.returncode == 130, (p.returncode, err)
    assert "Traceback" not in err and err.strip().splitlines()[-1] == "ratmotion sweep: interrupted"
    assert len(err.strip().splitlines()) == 1


_SWALLOWER = """
import sys, time
import ratmotion.cli.check as check

def run(args):
    if sys.argv[1] == "import":  # an optional part imported under `except BaseException`
        sys.path.insert(0, ".")
        try:
            import slow_optional
        except BaseException:
            slow_optional = None
        slow_optional.ready  # (None if the import was interrupted: an AttributeError)
    else:  # a library loop that swallows everything
        for _ in range(3):
            try:
                time.sleep(1.0)
            except BaseException:
                pass
    time.sleep(4.0)
    return 0

check.run = run
from ratmotion.cli.main import main
print("ready", flush=True)
sys.exit(main(["check", "x.toml"]))
"""


@pytest.mark.parametrize("where", ["import", "loop"])
def test_ctrl_c_that_a_library_swallows_still_interrupts(tmp_path, where):
    """Ctrl-C inside code that swallows KeyboardInterrupt (trimesh imports its optional parts
    under ``except BaseException``): never raised inside an import (the module is imported
    whole), raised again until it gets through: exit 130 soon after, one line, not the
    command's own exit after it ran to its end, nor a traceback from a half-imported module."""
    import signal
    import time

    (tmp_path / "slow_optional.py").write_text("import time\ntime.sleep(1.5)\nready = True\n")
    p = subprocess.Popen([sys.executable, "-c", _SWALLOWER, where], stdout=subprocess.PIPE,
                         stderr=subprocess.PIPE, text=True, cwd=tmp_path,
                         preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    assert p.stdout.readline().strip() == "ready"
    time.sleep(0.3)
    t0 = time.monotonic()
    p.send_signal(signal.SIGINT)
    out, err = p.communicate(timeout=60)
    waited = time.monotonic() - t0
    assert p.returncode == 130, (p.returncode, err)
    assert err.strip().splitlines() == ["ratmotion check: interrupted"]
    assert waited < 4.0, waited  # (the run alone takes 5.5-7 s; a repeat comes each 0.1 s)


def test_spatial_tiny_weight_is_refused_in_one_line(tmp_path):
    tiny = (np.eye(4) * 1e-308)
    tiny[1, 0] = 1.0  # a translation of 1 over a weight of 1e-308: 1e308 when dehomogenized
    motion = {"space": "spatial", "degree": 1, "knots": [0, 0, 1, 1], "control": [_T(0), tiny.tolist()]}
    scene = _write_spatial(tmp_path, "tiny3", motion)
    for command in ("check", "sweep"):
        r = _cli(command, scene)
        assert r.returncode == 2, (r.stdout, r.stderr)
        lines = r.stderr.strip().splitlines()
        assert len(lines) == 1 and "too small" in lines[0] and "Traceback" not in r.stderr
