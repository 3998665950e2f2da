"""``ratmotion certify-path`` and OMPL's path text (planning/scene/ompl_path.py).

Paths come from the wheel itself (``PathGeometric.printAsMatrix``, captured from the C-level
stdout); verdicts are compared with OMPL's own interpolation sampled densely and shapely or
python-fcl called directly.
"""

from __future__ import annotations

import json
import math
import os
import sys
import tempfile
from pathlib import Path

import fcl
import numpy as np
import pytest
import shapely
import shapely.affinity
from ompl import geometric as og
from ompl import util as ou
from shapely.geometry import Polygon

from ratmotion.cli.main import main
from ratmotion.errors import InvalidInputError
from ratmotion.planning.planner.motion_validator import certified_setup, scene_state_space, state_values
from ratmotion.planning.planner.ompl_adapter import set_seed
from ratmotion.planning.scene.loader import load_scene
from ratmotion.planning.scene.ompl_path import format_ompl_path, parse_ompl_path, read_ompl_path

ou.setLogLevel(ou.LOG_ERROR)

ROOT = Path(__file__).resolve().parents[1]
THIN_WALL = ROOT / "scenes" / "plan_thin_wall.toml"
WINDOW = ROOT / "scenes" / "plan_spatial_window.toml"
PLATE = np.array([[-0.03, -0.25], [0.03, -0.25], [0.03, 0.25], [-0.03, 0.25]])  # plan_thin_wall's body
WALL = Polygon([[10.0, 0.0], [10.002, 0.0], [10.002, 8.5], [10.0, 8.5]])


def print_as_matrix(path) -> str:
    """What ``path.printAsMatrix()`` writes on the C-level stdout."""
    sys.stdout.flush()
    saved = os.dup(1)
    with tempfile.TemporaryFile() as f:
        os.dup2(f.fileno(), 1)
        try:
            path.printAsMatrix()
        finally:
            sys.stdout.flush()
            os.dup2(saved, 1)
            os.close(saved)
        f.seek(0)
        return f.read().decode()


def set_state(s, v):
    if len(v) == 3:
        s.setXY(float(v[0]), float(v[1]))
        s.setYaw(float(v[2]))
    else:
        s.setXYZ(*(float(x) for x in v[:3]))
        r = s.rotation()
        r.x, r.y, r.z, r.w = (float(x) for x in v[3:])


def wheel_path(scene, states):
    """An ``og.PathGeometric`` of the wheel through ``states`` (and its SimpleSetup)."""
    ss = og.SimpleSetup(scene_state_space(scene))
    ss.setStateValidityChecker(lambda s: True)
    si = ss.getSpaceInformation()
    si.setup()
    space = ss.getStateSpace()
    objs = []
    for v in states:
        s = space.allocState()
        set_state(s, v)
        objs.append(s)
    return og.PathGeometric(si, objs), ss


def samples(space, a, b, n=10_000):
    """(n, d) values of the wheel's own interpolation from ``a`` to ``b``."""
    s1, s2, out = space.allocState(), space.allocState(), space.allocState()
    set_state(s1, a)
    set_state(s2, b)
    d = len(a)
    rows = np.empty((n, d))
    for i, t in enumerate(np.linspace(0.0, 1.0, n)):
        space.interpolate(s1, s2, float(t), out)
        rows[i] = state_values(out, d)
    return rows


def plate_contacts(poses, obstacle=WALL, body=PLATE):
    P = np.asarray(poses, float).reshape(-1, 3)
    c, s = np.cos(P[:, 2])[:, None], np.sin(P[:, 2])[:, None]
    ring = np.stack([P[:, :1] + c * body[:, 0] - s * body[:, 1],
                     P[:, 1:2] + s * body[:, 0] + c * body[:, 1]], axis=-1)
    return shapely.intersects(obstacle, shapely.polygons(ring))


def run_cli(capsys, *args):
    code = main(["certify-path", *map(str, args)])
    out = capsys.readouterr()
    return code, out.out, out.err


# ---------------------------------------------------------------------------------------------
# the text format


def test_print_as_matrix_layout_is_read_and_written():
    scene = load_scene(THIN_WALL)
    states = [(2.0, 2.0, 0.0), (3.123456789, 4.5, -3.0), (1e-5, 123456.7, math.pi / 3), (18.0, 2.0, 0.25)]
    path, ss = wheel_path(scene, states)
    text = print_as_matrix(path)
    assert text.endswith(" \n\n") and len(text.splitlines()) == len(states) + 1
    values = np.array([state_values(path.getState(i), 3) for i in range(path.getStateCount())])
    assert format_ompl_path(values, precision=6) == text  # the same bytes as the wheel
    got = parse_ompl_path(text, space="planar")
    assert np.allclose(got, values, rtol=1e-5, atol=1e-5)
    assert np.array_equal(parse_ompl_path(format_ompl_path(values)), values)  # exact by default

    spatial = load_scene(WINDOW)
    q = np.array([0.1, 0.2, 0.3, math.sqrt(1 - 0.14)])
    states3 = [(-2.0, -1.2, 1.0, 0.0, 0.0, 0.0, 1.0), (0.5, 0.25, -0.125, *q)]
    path3, ss3 = wheel_path(spatial, states3)
    text3 = print_as_matrix(path3)
    assert text3.splitlines()[1].split() == ["0.5", "0.25", "-0.125", "0.1", "0.2", "0.3", "0.927362"]
    values3 = np.array([state_values(path3.getState(i), 7) for i in range(2)])
    assert format_ompl_path(values3, precision=6) == text3
    got3 = parse_ompl_path(text3)
    assert got3.shape == (2, 7) and np.allclose(got3, values3, atol=1e-6)
    assert np.allclose(np.linalg.norm(got3[:, 3:], axis=1), 1.0, rtol=0, atol=1e-15)


def test_parse_problems_name_line_and_field(tmp_path):
    bad = "1 2 0\n\n1 2\n1 x 3\n1 2 nan\n# a comment\n1 2 3 4 5 6 7\n4 5 1e12\n"
    with pytest.raises(InvalidInputError) as info:
        parse_ompl_path(bad, name="p.txt", space="planar")
    problems = info.value.problems
    assert problems == (
        "p.txt:3: expected 3 values (x y yaw) for a planar path, got 2",
        "p.txt:4: y: not a number ('x')",
        "p.txt:5: yaw: not finite (nan)",
        "p.txt:7: expected 3 values (x y yaw) for a planar path, got 7",
        "p.txt:8: yaw: 1e12 is beyond the limit 1e+09",
    )
    with pytest.raises(InvalidInputError, match=r"p.txt:1: qx qy qz qw: quaternion norm 2"):
        parse_ompl_path("0 0 0 0 0 0 2\n0 0 0 0 0 0 1\n", name="p.txt", space="spatial")
    with pytest.raises(InvalidInputError, match="at least 2 states, got 1"):
        parse_ompl_path("1 2 3\n", name="p.txt")
    with pytest.raises(InvalidInputError, match="does-not-exist.txt: cannot read"):
        read_ompl_path(tmp_path / "does-not-exist.txt")
    (tmp_path / "bin.txt").write_bytes(b"\xff\xfe\x00")
    with pytest.raises(InvalidInputError, match="not UTF-8"):
        read_ompl_path(tmp_path / "bin.txt")


# ---------------------------------------------------------------------------------------------
# the command


def _planned_text(clearance=0.02, seed=1):
    """A path planned by RRTConnect with the certified checks on plan_thin_wall, as the wheel
    prints it."""
    scene = load_scene(THIN_WALL)
    set_seed(seed)
    ss = og.SimpleSetup(scene_state_space(scene))
    certified_setup(ss, scene, clearance=clearance, planner="RRTConnect")
    space = ss.getStateSpace()
    s0, s1 = space.allocState(), space.allocState()
    set_state(s0, scene.plan.start)
    set_state(s1, scene.plan.goal)
    ss.setStartAndGoalStates(s0, s1)
    ss.solve(10.0)
    assert ss.haveExactSolutionPath()
    ss.simplifySolution()
    path = og.PathGeometric(ss.getSolutionPath())
    path.interpolate(12)
    return print_as_matrix(path), space


def test_a_path_printed_by_the_wheel_round_trips(tmp_path, capsys):
    text, space = _planned_text()
    f = tmp_path / "path.txt"
    f.write_text(text)
    code, out, err = run_cli(capsys, THIN_WALL, f, "--json")
    assert code == 0, err
    doc = json.loads(out)
    states = parse_ompl_path(text)
    assert doc["verdict"] == "free" and doc["path"] == str(f)
    assert np.array_equal(np.array(doc["states"]), states)
    assert len(doc["segments"]) == len(states) - 1 == doc["summary"]["free"]
    for a, b in zip(states[:-1], states[1:]):  # independently: no sampled pose touches the wall
        assert not plate_contacts(samples(space, a, b)).any()
    # written at full precision by ratmotion, the same states certify the same way
    g = tmp_path / "exact.txt"
    g.write_text(format_ompl_path(states))
    assert np.array_equal(read_ompl_path(g), states)
    code, out, _ = run_cli(capsys, THIN_WALL, g)
    assert code == 0 and out.splitlines()[0].endswith(": free")
    assert sum(line.startswith("  segment ") and line.endswith("tests)") and "): free (" in line
               for line in out.splitlines()) == len(states) - 1


def test_a_path_through_the_wall_collides_with_a_certified_bracket(tmp_path, capsys):
    scene = load_scene(THIN_WALL)
    path, ss = wheel_path(scene, [(2.0, 2.0, 0.0), (7.0, 3.0, 0.4), (13.0, 3.5, -0.3), (18.0, 2.0, 0.0)])
    f = tmp_path / "through.txt"
    f.write_text(print_as_matrix(path))
    code, out, err = run_cli(capsys, THIN_WALL, f, "--json")
    assert code == 1, err
    doc = json.loads(out)
    assert [r["verdict"] for r in doc["segments"]] == ["free", "collision", "free"]
    rec = doc["segments"][1]
    a, b = np.array(doc["states"][1]), np.array(doc["states"][2])
    hit = plate_contacts(samples(ss.getStateSpace(), a, b))
    first = np.flatnonzero(hit)[0] / (len(hit) - 1)
    assert 0 < rec["t_lo"] < first and rec["t_hi"] - rec["t_lo"] < 1e-6
    s1, s2, out_state = (ss.getStateSpace().allocState() for _ in range(3))
    set_state(s1, a)
    set_state(s2, b)
    ss.getStateSpace().interpolate(s1, s2, rec["t_hi"], out_state)
    assert plate_contacts([state_values(out_state, 3)])[0]  # the pose at t_hi does touch the wall
    assert rec["obstacle"] == 0 and rec["contact"] is True
    code, out, _ = run_cli(capsys, THIN_WALL, f)
    assert code == 1 and "segment 1 (states 1 -> 2): collision with obstacle 0: first contact in (" in out


def test_a_spatial_path_printed_by_the_wheel(tmp_path, capsys):
    scene = load_scene(WINDOW)
    q = (0.0, 0.0, math.sin(0.4), math.cos(0.4))
    states = [(-2.0, -1.2, 1.0, 0, 0, 0, 1), (-0.8, 0.0, 0.0, *q), (0.8, 0.1, 0.05, *q),
              (2.0, 1.0, 1.0, 0, 0, 0.7071067811865476, 0.7071067811865476)]
    path, ss = wheel_path(scene, states)
    f = tmp_path / "window.txt"
    f.write_text(print_as_matrix(path))
    code, out, err = run_cli(capsys, WINDOW, f, "--json")
    doc = json.loads(out)
    # independently: fcl boxes built here, at the wheel's interpolated states
    body = fcl.CollisionObject(fcl.Box(*scene.body.box), fcl.Transform())
    obs = [fcl.CollisionObject(fcl.Box(*s.box), fcl.Transform(np.array(s.pose[:3]))) for s in scene.obstacles]
    P = np.array(doc["states"])
    for rec, a, b in zip(doc["segments"], P[:-1], P[1:]):
        S = samples(ss.getStateSpace(), a, b, n=3000)
        contact = False
        for p in S:
            qn = p[3:] / np.linalg.norm(p[3:])
            body.setTransform(fcl.Transform(np.array([qn[3], *qn[:3]]), np.array(p[:3])))
            if any(fcl.collide(body, o, fcl.CollisionRequest(), fcl.CollisionResult()) for o in obs):
                contact = True
                break
        if contact:
            assert rec["verdict"] == "collision"
        else:
            assert rec["verdict"] == "free", rec  # these are clear of the window's frame
    assert code == {"free": 0, "collision": 1}[doc["verdict"]]
    assert doc["space"] == "spatial" and len(doc["segments"]) == 3


def test_bad_input_is_one_line_per_problem(tmp_path, capsys):
    f = tmp_path / "bad.txt"
    f.write_text("2 2 0\n2 two 0\n3 3\n")
    code, out, err = run_cli(capsys, THIN_WALL, f)
    assert code == 2 and out == ""
    assert err.splitlines() == [f"{f}:2: y: not a number ('two')",
                                f"{f}:3: expected 3 values (x y yaw) for a planar path, got 2"]
    code, out, err = run_cli(capsys, THIN_WALL, f, "--json")
    assert code == 2 and json.loads(out) == {"scene": str(THIN_WALL), "path": str(f),
                                             "errors": err.splitlines()}
    # a spatial path for a planar scene, a missing file, a bad clearance, a bad scene
    g = tmp_path / "spatial.txt"
    g.write_text("0 0 0 0 0 0 1\n1 0 0 0 0 0 1\n")
    code, _, err = run_cli(capsys, THIN_WALL, g)
    assert code == 2 and err.splitlines()[0] == f"{g}:1: expected 3 values (x y yaw) for a planar path, got 7"
    code, _, err = run_cli(capsys, THIN_WALL, tmp_path / "nope.txt")
    assert code == 2 and "nope.txt: cannot read the path file" in err and len(err.splitlines()) == 1
    code, _, err = run_cli(capsys, THIN_WALL, f, "--clearance", "-1")
    assert code == 2 and err.strip() == f"{THIN_WALL}: --clearance: expected a finite number >= 0, got -1.0"
    scene = tmp_path / "scene.toml"
    scene.write_text('format = "ratmotion-scene/1"\nspace = "planar"\n')
    code, _, err = run_cli(capsys, scene, f)
    assert code == 2 and "body: missing section" in err
    assert "Traceback" not in err


def test_clearance_and_bounds_warnings(tmp_path, capsys):
    # the plate passes the wall's top at 0.05 from it (plate upright: its bottom at y = 8.55)
    f = tmp_path / "over.txt"
    f.write_text(format_ompl_path([(8.0, 8.8, 0.0), (12.0, 8.8, 0.0), (21.0, 8.8, 0.0)]))
    code, out, err = run_cli(capsys, THIN_WALL, f, "--json", "--clearance", "0.01")
    doc = json.loads(out)
    assert code == 0 and doc["verdict"] == "free"
    assert err.strip() == f"warning: {f}: state 2 lies outside the workspace bounds"
    assert doc["warnings"] == [f"{f}: state 2 lies outside the workspace bounds"]
    code, out, _ = run_cli(capsys, THIN_WALL, f, "--json", "--clearance", "0.1")
    doc = json.loads(out)
    rec = doc["segments"][0]
    assert code == 1 and rec["verdict"] == "collision" and rec["contact"] is False
    P = samples(scene_state_space(load_scene(THIN_WALL)), (8.0, 8.8, 0.0), (12.0, 8.8, 0.0))
    c, s = np.cos(P[:, 2])[:, None], np.sin(P[:, 2])[:, None]
    ring = np.stack([P[:, :1] + c * PLATE[:, 0] - s * PLATE[:, 1], P[:, 1:2] + s * PLATE[:, 0] + c * PLATE[:, 1]], -1)
    d = shapely.distance(WALL, shapely.polygons(ring))
    assert d.min() > 0.01 and d.min() < 0.1  # the oracle agrees with both verdicts
    assert 0 < rec["t_lo"] < np.flatnonzero(d <= 0.1)[0] / (len(d) - 1)


def test_undecided_exit_code(tmp_path, capsys):
    # a square slides along a block's top 1e-13 above it: below the rounding margin, never
    # touching, so neither free nor a collision can be proved
    scene = tmp_path / "slide.toml"
    scene.write_text('format = "ratmotion-scene/1"\nspace = "planar"\n'
                     'body = { polygon = [[-0.1, -0.1], [0.1, -0.1], [0.1, 0.1], [-0.1, 0.1]] }\n'
                     '[[obstacles]]\npolygon = [[0.0, 0.0], [10.0, 0.0], [10.0, 1.0], [0.0, 1.0]]\n')
    y = 1.1 + 1e-13
    f = tmp_path / "slide.txt"
    f.write_text(format_ompl_path([(1.0, y, 0.0), (9.0, y, 0.0)]))
    code, out, err = run_cli(capsys, scene, f, "--json")
    doc = json.loads(out)
    assert code == 3 and doc["verdict"] == "undecided", err
    block = Polygon([[0, 0], [10, 0], [10, 1], [0, 1]])
    xs = np.linspace(1.0, 9.0, 1001)
    squares = shapely.polygons(np.stack([np.column_stack([xs + dx, np.full_like(xs, y + dy)])
                                         for dx, dy in ((-0.1, -0.1), (0.1, -0.1), (0.1, 0.1), (-0.1, 0.1))], 1))
    assert not shapely.intersects(block, squares).any()  # indeed no contact
    code, out, _ = run_cli(capsys, scene, f)
    assert code == 3 and "undecided" in out.splitlines()[1]


# ---------------------------------------------------------------------------------------------
# OMPL.app's paths on an imported problem: the states are used as they are


def _omplapp_problem(tmp_path):
    """A tiny OMPL.app problem (Z_UP Collada: the plane is the files' x-z plane): a robot of
    two 0.2 squares 1 apart (one body of two polygons), a 0.3 post."""
    import re

    import trimesh

    def write(path, boxes):
        mesh = trimesh.util.concatenate([trimesh.creation.box(extents=e).apply_translation(c)
                                         for e, c in boxes])
        text = trimesh.exchange.dae.export_collada(mesh).decode()
        path.write_text(re.sub(r"<up_axis>\w+</up_axis>", "<up_axis>Z_UP</up_axis>", text))
        return mesh

    robot = write(tmp_path / "robot.dae", [([0.2, 1.0, 0.2], [0.0, 0.5, 0.0]),
                                           ([0.2, 1.0, 0.2], [1.0, 0.5, 0.0])])
    write(tmp_path / "world.dae", [([0.3, 1.0, 0.3], [5.0, 0.5, 5.0])])
    (tmp_path / "p.cfg").write_text(
        "[problem]\nrobot=robot.dae\nworld=world.dae\nstart.x=5.0\nstart.y=2.0\n"
        "start.theta=0.0\ngoal.x=5.5\ngoal.y=2.0\ngoal.theta=0.0\nvolume.min.x=0.0\n"
        "volume.min.y=0.0\nvolume.max.x=10.0\nvolume.max.y=10.0\n")
    return robot


def placed_geometry(geometry, P):
    """``geometry`` at poses P (T, 3), ``R(yaw) p + (x, y)``, as T shapely geometries."""
    c, s = np.cos(P[:, 2])[:, None], np.sin(P[:, 2])[:, None]

    def move(xy):
        q = xy.reshape(len(P), -1, 2)
        return np.stack([P[:, :1] + c * q[..., 0] - s * q[..., 1],
                         P[:, 1:2] + s * q[..., 0] + c * q[..., 1]], axis=-1).reshape(-1, 2)

    return shapely.transform(np.full(len(P), geometry, dtype=object), move)


def test_omplapp_path_states_place_the_shifted_robot(tmp_path, capsys):
    robot = _omplapp_problem(tmp_path)
    assert main(["import", str(tmp_path / "p.cfg"), "-o", str(tmp_path / "p.toml")]) == 0
    capsys.readouterr()
    # the oracle: OMPL.app's robot is the projected mesh (file x, z) shifted by its vertex mean
    v = np.asarray(robot.vertices)[:, [0, 2]]
    shift = v.mean(axis=0)
    tri = v[np.asarray(robot.faces)] - shift
    tri = tri[np.abs(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])) > 1e-12]
    body = shapely.union_all(shapely.polygons(tri))
    assert body.geom_type == "MultiPolygon" and len(body.geoms) == 2
    post = shapely.box(4.85, 4.85, 5.15, 5.15)
    # through the gap (free only for the shifted robot), then back down with a part on the post
    states = np.array([[5.0, 2.0, 0.0], [5.0, 8.0, 0.05], [5.5, 2.0, 0.0]])
    (tmp_path / "p.path").write_text(format_ompl_path(states))
    code, out, _ = run_cli(capsys, tmp_path / "p.toml", tmp_path / "p.path", "--json")
    doc = json.loads(out)
    scene = load_scene(tmp_path / "p.toml")
    space = scene_state_space(scene)
    space.setup()
    verdicts = []
    for a, b in zip(states[:-1], states[1:]):
        P = samples(space, a, b)
        placed = placed_geometry(body, P)
        verdicts.append("collision" if shapely.intersects(post, placed).any() else "free")
    assert verdicts == ["free", "collision"]
    assert [r["verdict"] for r in doc["segments"]] == verdicts and code == 1
    # the unshifted robot would hit the post on the first segment: the shift matters here
    at = shapely.affinity.translate(shapely.union_all(shapely.polygons(tri + shift)), 5.0, 5.0)
    assert at.intersects(post)
