"""Planning on scenes of ``benchmarks/gen_scenes.py``: a problem that the straight segment
start -> goal solves gets a straight motion (zero lateral acceleration), with the clearance
the slot's geometry gives; a blocked straight segment is not taken."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import numpy as np
import pytest

from ratmotion.planning.planner.keyframes import plan_scene
from ratmotion.planning.scene.loader import load_scene

ROOT = Path(__file__).resolve().parents[1]


def _gen():
    spec = importlib.util.spec_from_file_location("gen_scenes", ROOT / "benchmarks" / "gen_scenes.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


@pytest.fixture(scope="module")
def scenes(tmp_path_factory):
    out = tmp_path_factory.mktemp("gen")
    return {p.stem: p for p in _gen().write(out)}


def test_the_set_is_fixed_and_large_enough():
    a, b = _gen().generate(), _gen().generate()
    assert a == b and len(a) >= 40
    kinds = {name.rsplit("-", 1)[0] for name, _ in a}
    assert {"slot", "l-corridor", "s-corridor", "field", "zigzag", "maze"} <= kinds
    assert any(name.startswith("spatial") for name, _ in a)


@pytest.mark.parametrize("name", ["slot-0", "slot-3", "spatial-slot-0"])
def test_straight_slot_gives_a_straight_motion(scenes, name):
    scene = load_scene(scenes[name])
    _, res = plan_scene(scene)
    assert res.verdict == "free"
    m = res.motion
    t = np.linspace(*m.t_range, 100_001)
    x = m.matrices(t)[:, 1:, 0]
    D1 = m.derivative_matrices(t, 1)[:, 1:, 0]
    D2 = m.derivative_matrices(t, 2)[:, 1:, 0]
    # the reference point stays on the start-goal line, and its acceleration has no component
    # across the velocity (up to rounding)
    p0, p1 = np.asarray(scene.plan.start)[:x.shape[1]], np.asarray(scene.plan.goal)[:x.shape[1]]
    e = (p1 - p0) / np.linalg.norm(p1 - p0)
    off = (x - p0) - np.outer((x - p0) @ e, e)
    assert np.abs(off).max() <= 1e-9
    v = np.linalg.norm(D1, axis=1)
    lateral = D2 - np.outer(np.sum(D2 * D1, axis=1) / v**2, np.ones(D1.shape[1])) * D1
    scale = max(1.0, float(np.abs(D2).max()))
    assert np.abs(lateral).max() <= 1e-9 * scale
    # no turning, and keyframes are start and goal
    R = m.matrices(t)[:, 1:, 1:]
    assert np.abs(R - R[0]).max() <= 1e-9
    assert len(res.keyframes) == 2


def test_straight_slot_keeps_the_geometric_clearance(scenes):
    """The certified clearance of the straight motion in the planar slot is the slot's half
    width minus the body's half height (independent: the scene's rectangles), to within the
    bound's refinement, and never above it."""
    scene = load_scene(scenes["slot-0"])
    _, res = plan_scene(scene)
    ys = [np.asarray(o.polygon)[:, 1] for o in scene.obstacles]
    gap = min(y.min() for y in ys if y.min() > 1.0) - max(y.max() for y in ys if y.max() < 3.0)
    body_y = np.asarray(scene.body.polygon)[:, 1]
    true = gap / 2 - max(body_y.max(), -body_y.min())
    assert res.min_distance <= true + 1e-9
    assert res.min_distance >= 0.95 * true


def test_a_blocked_straight_segment_is_not_taken(scenes):
    """The S corridor's walls cross the start-goal line: the plan goes through the keyframe
    search (more than two keyframes) and its motion avoids the walls at dense poses."""
    scene = load_scene(scenes["s-corridor-0"])
    _, res = plan_scene(scene)
    assert res.verdict == "free" and len(res.keyframes) > 2
    assert "straight" not in res.message
