"""Swept-area bounds far from the origin.

A rectangle a x b turning by pi about its centre sweeps the disk of its half diagonal,
area pi (a^2 + b^2) / 4 (the rectangle is symmetric under a half turn, so the half turn shows
every orientation; the segment from the centre to a corner covers every direction).  The
motion interpolated through such poses keeps the centre up to rounding: the represented
motion's centre stays within d of it, d measured exactly (fractions) from the B-spline control
positions (convex hull property), so the true area lies in [pi (R - 2 d)^2, pi (R + d)^2].

A square translated along a straight line by a degree-1 motion (exact control matrices) sweeps
exactly (2h) ((x1 - x0) + 2h): its hull bound and its sampled bound both meet the truth, so
any rounding shows; these cases fail when the margins are removed (checked below).
"""

from __future__ import annotations

import json
import math
import os
from fractions import Fraction

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import ratmotion.geometry.sweep as sweep_mod
from ratmotion.geometry.figures import PlanarShape
from ratmotion.geometry.sweep import swept_area, to_local
from ratmotion.motions.interpolate import interpolate_poses
from ratmotion.motions.planar import PlanarMotion
from ratmotion.cli import main as cli

ADVERSARIAL = os.environ.get("RATMOTION_ADVERSARIAL") == "1"


def rectangle(a: float, b: float) -> PlanarShape:
    return PlanarShape.from_polygon([[-a / 2, -b / 2], [a / 2, -b / 2], [a / 2, b / 2], [-a / 2, b / 2]])


def centre_drift(motion, c) -> float:
    """max over the B-spline control positions of the body origin of their distance to c
    (exact; the origin's trajectory lies in their hull since every weight is positive)."""
    E = np.asarray(motion.control)
    assert np.all(E[:, 0, 0] > 0)
    d = 0.0
    for e in E:
        w = Fraction(float(e[0, 0]))
        dx = Fraction(float(e[1, 0])) / w - Fraction(float(c[0]))
        dy = Fraction(float(e[2, 0])) / w - Fraction(float(c[1]))
        d = max(d, math.hypot(float(dx), float(dy)))
    return d * (1 + 1e-9)


def half_turn(a, b, c, phi0):
    poses = np.array([[c[0], c[1], phi0], [c[0], c[1], phi0 + np.pi / 2], [c[0], c[1], phi0 + np.pi]])
    return interpolate_poses(poses).motion


def check_half_turn(a, b, c, phi0, rel_gap):
    motion = half_turn(a, b, c, phi0)
    sw = swept_area(motion, rectangle(a, b), rel_gap=rel_gap, max_pieces=4000)
    R = 0.5 * math.hypot(a, b)
    d = centre_drift(motion, c)
    # the linear block is a rotation up to a few eps: the body's size is kept to 1e-12
    lo_truth = math.pi * max(R * (1 - 1e-12) - 2 * d, 0.0) ** 2
    hi_truth = math.pi * (R * (1 + 1e-12) + d) ** 2
    assert sw.lower <= sw.upper
    assert sw.lower <= hi_truth, (sw.lower, hi_truth, sw)
    assert lo_truth <= sw.upper, (lo_truth, sw.upper, sw)
    if sw.converged:
        assert sw.gap <= rel_gap
    else:
        assert sw.stop_reason in ("pieces", "rounding", "depth")
    return sw


@settings(deadline=None, max_examples=60 if ADVERSARIAL else 15,
          suppress_health_check=[HealthCheck.too_slow])
@given(st.floats(0, 12), st.floats(-6, 2), st.floats(0.2, 1.0), st.floats(0, 2 * np.pi),
       st.floats(-np.pi, np.pi))
def test_half_turn_bracket_holds_at_any_coordinate_ratio(log_ratio, log_size, aspect, where, phi0):
    a = 10.0 ** log_size
    b = a * aspect
    r = 10.0 ** log_ratio * a
    c = (r * math.cos(where), r * math.sin(where))
    check_half_turn(a, b, c, phi0, 0.01)


@pytest.mark.parametrize("ratio", [1e0, 1e6, 1e8, 1e10, 1e12])
def test_half_turn_of_the_issue_scene(ratio):
    # 2e-5 x 1e-5 rectangle, centre at (ratio * 1e-5) * (1, 1): the hardest case is ratio 1e11
    sw = check_half_turn(2e-5, 1e-5, (ratio * 1e-5, ratio * 1e-5), 0.0, 0.001)
    assert sw.converged


def translation(h, x0, y0, length):
    E0 = np.array([[1.0, 0.0, 0.0], [x0, 1.0, 0.0], [y0, 0.0, 1.0]])
    E1 = E0.copy()
    E1[1, 0] = x0 + length
    return PlanarMotion(1, [0.0, 0.0, 1.0, 1.0], np.stack([E0, E1])), E1[1, 0]


def translation_cases(n=24, seed=7):
    rng = np.random.default_rng(seed)
    for _ in range(n):
        h = float(rng.uniform(0.01, 0.1))
        ratio = 10 ** rng.uniform(0, 12)
        yield (h, float(ratio * h * rng.uniform(-1, 1)), float(ratio * h * rng.uniform(-1, 1)),
               float(rng.uniform(0.1, 1.0)))


def translation_violations():
    bad = []
    for h, x0, y0, length in translation_cases():
        motion, x1 = translation(h, x0, y0, length)
        sw = swept_area(motion, rectangle(2 * h, 2 * h), rel_gap=0.01)
        truth = Fraction(2 * h) * ((Fraction(x1) - Fraction(x0)) + Fraction(2 * h))
        if not (Fraction(sw.lower) <= truth <= Fraction(sw.upper)) or sw.lower > sw.upper:
            bad.append((h, x0, y0, length, sw.lower, sw.upper, float(truth)))
    return bad


def test_translation_bracket_holds_exactly():
    assert translation_violations() == []


def test_removing_the_margins_breaks_the_translation_bracket(monkeypatch):
    # the margins are what keeps the bracket: without them the rounded areas land on either side
    monkeypatch.setattr(sweep_mod, "_outer_margin", lambda geometry, delta: 0.0)
    monkeypatch.setattr(sweep_mod, "_area_error", lambda geometry, area, perimeter: 0.0)
    monkeypatch.setattr(sweep_mod, "_shrunk_parts", lambda parts, r: parts)
    assert len(translation_violations()) >= 5


def test_local_frame_is_exact_up_to_one_rounding():
    rng = np.random.default_rng(3)
    motion = half_turn(2e-5, 1e-5, (1e6 + 0.37, -3e6 + 0.11), 0.4)
    E = np.asarray(motion.control)
    o = np.array([1e6 + float(rng.uniform()), -3e6 + float(rng.uniform())])
    v = np.array([1e3 + 0.123, -2e3 + 0.456])
    L, _ = to_local(E, o, v)
    F = Fraction
    for e, l in zip(E, L):
        T1 = [[F(1), F(0), F(0)], [F(-o[0]), F(1), F(0)], [F(-o[1]), F(0), F(1)]]
        T2 = [[F(1), F(0), F(0)], [F(v[0]), F(1), F(0)], [F(v[1]), F(0), F(1)]]
        Ef = [[F(float(x)) for x in row] for row in e]
        mid = [[sum(T1[i][k] * Ef[k][j] for k in range(3)) for j in range(3)] for i in range(3)]
        exact = [[sum(mid[i][k] * T2[k][j] for k in range(3)) for j in range(3)] for i in range(3)]
        for i in range(3):
            for j in range(3):
                err = abs(F(float(l[i, j])) - exact[i][j])
                assert err <= abs(exact[i][j]) * F(2.3e-16) + F(1e-300), (i, j, float(err))


def write_scene(path, c, rel=""):
    path.write_text(
        'format = "ratmotion-scene/1"\nname = "far"\nspace = "planar"\n'
        f"[workspace]\nbounds = [[{c - 1}, {c - 1}], [{c + 1}, {c + 1}]]\n"
        "[body]\npolygon = [[-1e-5, -5e-6], [1e-5, -5e-6], [1e-5, 5e-6], [-1e-5, 5e-6]]\n"
        f"[motion]\nposes = [[{c!r}, {c!r}, 0.0], [{c!r}, {c!r}, 1.5707963267948966], "
        f"[{c!r}, {c!r}, 3.141592653589793]]\n")
    return str(path)


def test_cli_sweep_far_from_the_origin(tmp_path, capsys):
    scene = write_scene(tmp_path / "far.toml", 1e6)
    truth = math.pi * ((2e-5) ** 2 + (1e-5) ** 2) / 4
    assert cli.main(["sweep", scene, "--rel-gap", "0.001", "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["lower"] <= truth <= doc["upper"] and doc["gap"] <= 0.001
    assert set(doc) == {"scene", "name", "measure", "lower", "upper", "gap", "regions", "seconds",
                        "seconds_total"}


def test_cli_sweep_stops_when_the_margins_leave_no_room(tmp_path, capsys):
    scene = write_scene(tmp_path / "far.toml", 1e6)
    truth = math.pi * ((2e-5) ** 2 + (1e-5) ** 2) / 4
    assert cli.main(["sweep", scene, "--rel-gap", "1e-12", "--json"]) == 3
    captured = capsys.readouterr()
    doc = json.loads(captured.out)
    assert doc["lower"] <= truth <= doc["upper"] and doc["gap"] > 1e-12
    assert "requested gap unreachable: the rounding margins alone" in captured.err
    assert f"reached gap {doc['gap']:.3g}" in captured.err
    assert cli.main(["sweep", scene, "--rel-gap", "1e-12"]) == 3
    out, err = capsys.readouterr()
    assert "requested gap unreachable" in out and "rounding margins" in err
    sw = swept_area(half_turn(2e-5, 1e-5, (1e6, 1e6), 0.0), rectangle(2e-5, 1e-5), rel_gap=1e-12)
    assert not sw.converged and sw.stop_reason == "rounding" and sw.margin_gap >= 0.9e-12
    assert sw.lower <= truth <= sw.upper
