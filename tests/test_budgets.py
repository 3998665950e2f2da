"""Every long call is bounded by ``time_limit``, and what it returns past the budget is valid.

The clocks of the budgets (module-level ``_now``) are replaced by a fake clock that advances
by a fixed step per call, so every test here is deterministic (no test depends on how fast
the machine is).  Swept areas are compared with closed forms:

* a rectangle turning by theta about a point outside it: :func:`offset_area` (circles about
  the point meet it in arcs that the turn lengthens by theta);
* a 2 x h sliver turning by more than pi about its centre sweeps the disk of its half
  diagonal.
"""

from __future__ import annotations

import json
import math

import common
import numpy as np
import pytest
from shapely.geometry import box

import ratmotion.geometry.certify as certify_mod
import ratmotion.geometry.certify3d as certify3d_mod
import ratmotion.geometry.sweep as sweep_mod
import ratmotion.geometry.sweep3d as sweep3d_mod
from ratmotion.geometry.certify import certify_planar
from ratmotion.geometry.figures import PlanarShape
from ratmotion.geometry.sweep import swept_area
from ratmotion.motions.interpolate import interpolate_poses


class FakeClock:
    """Seconds that advance by ``step`` on every reading."""

    def __init__(self, step: float) -> None:
        self.step, self.t, self.calls = step, 0.0, 0

    def __call__(self) -> float:
        self.calls += 1
        self.t += self.step
        return self.t


def rectangle(x0: float, x1: float, h: float) -> PlanarShape:
    return PlanarShape.from_polygon([[x0, -h / 2], [x1, -h / 2], [x1, h / 2], [x0, h / 2]])


def turn(theta: float, n: int = 5):
    """A pure rotation about the origin from 0 to ``theta`` (poses without translation: the
    control matrices have zero translation columns, so no drift of the centre)."""
    poses = np.array([[0.0, 0.0, theta * k / (n - 1)] for k in range(n)])
    return interpolate_poses(poses).motion


def offset_area(x0: float, x1: float, h: float, theta: float) -> float:
    """Area swept by the rectangle [x0, x1] x [-h/2, h/2] (x0 > 0) turning by theta about the
    origin (0 < theta < 2 pi - the rectangle's angular width).

    A circle of radius rho meets the rectangle in one arc for rho <= x1, lengthened by theta;
    beyond x1 (up to the far corners' R) in two arcs with the gap ``2 acos(x1 / rho)`` between
    them, which the turn closes (theta is larger).  So the area is ``area + theta (R^2 - x0^2)
    / 2`` plus the integral of ``2 rho acos(x1 / rho)`` over [x1, R], which is ``R^2
    acos(x1 / R) - x1 h / 2`` (``acos(x1 / R) = atan2(h / 2, x1)``)."""
    R2 = x1 * x1 + h * h / 4
    gaps = R2 * math.atan2(h / 2, x1) - x1 * h / 2
    return (x1 - x0) * h + theta * ((x1 - x0) * (x1 + x0) + h * h / 4) / 2 + gaps


def test_sweep_stops_at_the_budget_with_a_valid_bracket(monkeypatch):
    clock = FakeClock(10.0)
    monkeypatch.setattr(sweep_mod, "_now", clock)
    # a 2 x 2e-6 sliver turning 6 rad about its centre: the unit disk (up to h^2)
    res = swept_area(turn(6.0), rectangle(-1.0, 1.0, 2e-6), time_limit=5.0)
    assert not res.converged and res.stop_reason == "time"
    disk = math.pi * (1.0 + 1e-12)
    assert res.lower <= disk * (1 + 1e-12) and res.upper >= disk * (1 - 1e-12)
    assert clock.calls <= 4  # one round: start, the round's clock reading, the result


@pytest.mark.parametrize("offset", [1e4, 1e6])
def test_far_offset_sweeps_end_within_their_budget(monkeypatch, offset):
    clock = FakeClock(0.5)
    monkeypatch.setattr(sweep_mod, "_now", clock)
    x0, x1, h, theta = offset - 0.5, offset + 0.5, 1.0, 6.0
    res = swept_area(turn(theta), rectangle(x0, x1, h), time_limit=3.0)
    assert not res.converged and res.stop_reason == "time"
    assert clock.calls <= 3.0 / 0.5 + 3
    exact = offset_area(x0, x1, h, theta)
    assert res.lower <= exact * (1 + 1e-9) and res.upper >= exact * (1 - 1e-9)
    assert 0 < res.lower < res.upper


def test_offset_sweep_converges_without_a_budget_problem():
    # the closed form itself: a square at distance 3 turning 1 rad, converged
    x0, x1, h, theta = 2.5, 3.5, 1.0, 1.0
    res = swept_area(turn(theta), rectangle(x0, x1, h), rel_gap=0.01, time_limit=math.inf)
    exact = offset_area(x0, x1, h, theta)
    assert res.converged and res.lower <= exact <= res.upper


def slide():
    poses = np.array([[0.0, 0.0, 0.0], [5.0, 0.0, 0.0], [10.0, 0.0, 0.0]])
    return interpolate_poses(poses).motion


SQUARE = rectangle(-0.5, 0.5, 1.0)
WALL = [box(7.8, -1.0, 8.2, 1.0)]


def test_check_stops_at_the_budget_undecided_with_its_proved_prefix(monkeypatch):
    m = slide()
    assert certify_planar(m, SQUARE, WALL).verdict == "collision"
    clock = FakeClock(1.0)
    monkeypatch.setattr(certify_mod, "_now", clock)
    cert = certify_planar(m, SQUARE, WALL, time_limit=2.5, tolerance=1e-9)
    assert cert.verdict == "undecided" and cert.t_hit is None
    assert clock.calls <= 6
    # the prefix reported is proved: the square's leading edge stays before the wall on it
    if cert.t_free is not None:
        a, _ = m.t_range
        ts = np.linspace(a, cert.t_free, 2001)
        M = m.matrices(ts)
        x = M[:, 1, 0] / M[:, 0, 0]
        assert np.all(x + 0.5 < 7.8)


def test_check_free_motion_is_not_cut_by_a_generous_budget(monkeypatch):
    monkeypatch.setattr(certify_mod, "_now", FakeClock(1e-6))
    cert = certify_planar(slide(), SQUARE, [box(20, 20, 21, 21)], time_limit=1.0)
    assert cert.verdict == "free"


def test_spatial_check_and_sweep_budgets(monkeypatch):
    from ratmotion.geometry.certify3d import certify_spatial
    from ratmotion.geometry.solids import solid_from_primitive
    from ratmotion.geometry.sweep3d import swept_volume

    ball = solid_from_primitive("sphere", radius=0.5)
    wall = solid_from_primitive("box", extents=[0.2, 4.0, 4.0], pose=[8.0, 0, 0, 0, 0, 0, 1])
    motion = common.translation([0, 0, 0], [10, 0, 0])
    monkeypatch.setattr(certify3d_mod, "_now", FakeClock(10.0))
    cert = certify_spatial(motion, ball, [wall], time_limit=1.0, tolerance=1e-9)
    assert cert.verdict == "undecided"
    monkeypatch.setattr(sweep3d_mod, "_now", FakeClock(10.0))
    sv = swept_volume(motion, ball, rel_gap=1e-6, time_limit=1.0, progress=False)
    assert not sv.converged and sv.stop_reason == "time"
    exact = math.pi * 0.25 * 10.0 + 4.0 / 3.0 * math.pi * 0.125  # a capsule
    assert sv.lower <= exact * (1 + 1e-9) and sv.upper >= exact * (1 - 1e-9)
    with pytest.warns(DeprecationWarning, match="max_seconds"):
        old = swept_volume(motion, ball, rel_gap=1e-6, max_seconds=1.0, progress=False)
    assert old.stop_reason == "time"


def test_spatial_check_past_its_budget_does_not_grade_the_whole_bracket(monkeypatch):
    """An early contact found when the budget is already spent: the bracket between the last
    sample tested free and the witness is not narrowed, and must not be cut into pieces of the
    tolerance's length ((t_w - t_lo) / tolerance of them: at tolerance 1e-9 that exhausted the
    memory).  The verdict is undecided with a prefix that the wall's position bounds."""
    from ratmotion.geometry.certify3d import certify_spatial
    from ratmotion.geometry.solids import solid_from_primitive

    ball = solid_from_primitive("sphere", radius=0.5)
    wall = solid_from_primitive("box", extents=[0.2, 4.0, 4.0], pose=[8.0, 0, 0, 0, 0, 0, 1])
    monkeypatch.setattr(certify3d_mod, "_now", FakeClock(10.0))
    cert = certify_spatial(common.translation([0, 0, 0], [10, 0, 0]), ball, [wall], time_limit=1.0,
                           tolerance=1e-6)
    assert cert.verdict == "undecided"
    assert cert.stats.subdivisions < 200, cert.stats
    assert cert.t_free is None or cert.t_free <= 0.74 + 1e-12  # the ball (radius 0.5) meets the wall's face x = 7.9 at t = 0.74


SCENE = """format = "ratmotion-scene/1"
name = "budget"
[body]
polygon = [[-1.0, -1e-6], [1.0, -1e-6], [1.0, 1e-6], [-1.0, 1e-6]]
[[obstacles]]
polygon = [[5.0, 5.0], [6.0, 5.0], [6.0, 6.0], [5.0, 6.0]]
[motion]
poses = [[0, 0, 0], [0, 0, 1.5], [0, 0, 3.0], [0, 0, 4.5], [0, 0, 6.0]]
"""


def test_cli_time_limit(tmp_path, capsys, monkeypatch):
    from ratmotion.cli import main as cli

    path = tmp_path / "s.toml"
    path.write_text(SCENE, encoding="utf-8")
    monkeypatch.setattr(sweep_mod, "_now", FakeClock(10.0))
    code = cli.main(["sweep", str(path), "--time-limit", "5", "--json"])
    out, err = capsys.readouterr()
    assert code == 3, err
    assert "time budget" in err
    res = json.loads(out)
    assert res["lower"] <= math.pi * (1 + 1e-9) <= res["upper"] * (1 + 1e-9)
    assert cli.main(["sweep", str(path), "--time-limit", "0"]) == 2
    assert capsys.readouterr().err.splitlines()[0].endswith("--time-limit: must be > 0, got 0.0")
    monkeypatch.setattr(certify_mod, "_now", FakeClock(10.0))
    assert cli.main(["check", str(path), "--time-limit", "5", "--tolerance", "1e-9"]) in (0, 3)
    assert cli.main(["check", str(path), "--time-limit", "-1"]) == 2
    assert "--time-limit:" in capsys.readouterr().err
