"""The Python API a library user meets: the README's "Python API" examples run and print what
they say, and every public entry point (check, sweep, plan) takes shapely geometries and trimesh
meshes where it takes a body or obstacles, with results checked against independent
computations."""

from __future__ import annotations

import contextlib
import io
import re
from pathlib import Path

import numpy as np
import pytest
import shapely
import trimesh
from shapely.geometry import Point, box

from ratmotion.errors import InvalidInputError
from ratmotion.motions.interpolate import interpolate_poses
from ratmotion.motions.spatial import interpolate_spatial

ROOT = Path(__file__).resolve().parents[1]


def _api_examples() -> list[str]:
    """The python code blocks of the README's "Python API" section."""
    text = (ROOT / "README.md").read_text()
    m = re.search(r"^## Python API\n(.*?)(?=^## )", text, flags=re.S | re.M)
    assert m, "README.md has no '## Python API' section"
    return re.findall(r"```python\n(.*?)```", m.group(1), flags=re.S)


def test_readme_has_an_example_per_main_job():
    code = "\n".join(_api_examples())
    for call in ("certify_planar", "swept_area", "certify_spatial", "swept_volume",
                 "PlanProblem.from_geometry", "plan_problem", "load_scene", "plan_scene"):
        assert call in code


@pytest.mark.parametrize("index", range(4))
def test_readme_example_runs_and_prints_what_it_says(index, monkeypatch):
    blocks = _api_examples()
    assert len(blocks) == 4
    code = blocks[index]
    want = [line.split("# -> ", 1)[1].strip() for line in code.splitlines() if "# -> " in line]
    assert want, "every example shows its output"
    monkeypatch.chdir(ROOT)
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        exec(compile(code, f"README.md example {index}", "exec"), {"__name__": "__readme__"})
    assert out.getvalue().split("\n")[:-1] == want


# ---------------------------------------------------------------------------------------------
# check and sweep


def _translation(dx: float, planar: bool = True):
    if planar:
        return interpolate_poses([[0, 0, 0], [dx / 2, 0, 0], [dx, 0, 0]], [0, 0.5, 1]).motion
    poses = np.array([[0, 0, 0, 0, 0, 0, 1], [dx / 2, 0, 0, 0, 0, 0, 1], [dx, 0, 0, 0, 0, 0, 1]],
                     float)
    return interpolate_spatial(poses, np.array([0.0, 0.5, 1.0])).motion


def test_planar_check_and_sweep_take_shapely():
    from ratmotion.geometry import certify_planar, swept_area

    motion = _translation(2.0)
    body = box(-0.5, -0.5, 0.5, 0.5)
    # the square slides from x = 0 to 2: it stays 0.25 below the obstacle's bottom edge
    near = box(-1.0, 0.75, 3.0, 1.0)
    cert = certify_planar(motion, body, [near])
    assert cert.verdict == "free" and 0 < cert.min_distance <= 0.25 + 1e-9
    assert certify_planar(motion, body, [box(1.0, 0.4, 1.5, 1.0)]).verdict == "collision"
    res = swept_area(motion, body, rel_gap=0.01)
    assert res.lower <= 3.0 + 1e-9 <= res.upper + 2e-9  # a 3 x 1 rectangle


def test_spatial_check_and_sweep_take_trimesh():
    from ratmotion.geometry.certify3d import certify_spatial
    from ratmotion.geometry.sweep3d import swept_volume

    motion = _translation(2.0, planar=False)
    body = trimesh.creation.box(extents=[1.0, 1.0, 1.0])
    wall = trimesh.creation.box(extents=[4.0, 4.0, 0.5])
    wall.apply_translation([1.0, 0.0, 1.0])  # its bottom face at z = 0.75: 0.25 above the body
    cert = certify_spatial(motion, body, [wall])
    assert cert.verdict == "free" and 0 < cert.min_distance <= 0.25 + 1e-9
    low = trimesh.creation.box(extents=[0.5, 0.5, 0.5])
    low.apply_translation([1.0, 0.0, 0.0])
    assert certify_spatial(motion, body, [low]).verdict == "collision"
    vol = swept_volume(motion, body, rel_gap=0.05)
    assert vol.lower <= 3.0 + 1e-9 <= vol.upper + 1e-9  # a 3 x 1 x 1 box


def test_spatial_open_obstacle_mesh_is_a_surface_named_by_its_index():
    from ratmotion.errors import SceneWarning
    from ratmotion.geometry.certify3d import certify_spatial
    from ratmotion.geometry.solids import solid_from_mesh

    motion = _translation(1.0, planar=False)
    shut = trimesh.creation.box()
    shut.apply_translation([5, 5, 5])
    open_mesh = trimesh.creation.box()
    open_mesh.update_faces(np.arange(len(open_mesh.faces)) > 0)
    with pytest.warns(SceneWarning, match=r"^obstacles\[1\]\.mesh: the mesh is not closed"):
        certify_spatial(motion, trimesh.creation.box(), [shut, open_mesh])
    with pytest.raises(InvalidInputError, match=r"^obstacles\[1\]\.mesh: solid = true, but the mesh is not closed"):
        solid_from_mesh(open_mesh, name="obstacles[1]", solid=True)


# ---------------------------------------------------------------------------------------------
# planning


def _dense_clearance(motion, body, obstacles, n: int = 4001) -> float:
    """Smallest distance from the body to the obstacles at ``n`` poses (shapely)."""
    from shapely import affinity

    t0, t1 = motion.t_range
    P = motion.poses(np.linspace(t0, t1, n))
    placed = [affinity.translate(affinity.rotate(body, p[2], origin=(0, 0), use_radians=True),
                                 p[0], p[1]) for p in P]
    return float(min(shapely.distance(np.array(placed), o).min() for o in obstacles))


def test_plan_from_shapely_geometry():
    from ratmotion.planning import PlanProblem, plan_problem

    body = box(-0.3, -0.1, 0.3, 0.1)
    obstacles = [box(4, 0, 5, 6), Point(7, 7).buffer(1)]
    prob = PlanProblem.from_geometry(body, obstacles, start=(1, 1, 0), goal=(9, 1, 0.5),
                                     bounds=[[0, 0], [10, 10]], seed=3, time_limit=20.0)
    res = plan_problem(prob)
    assert res.verdict == "free"
    t0, t1 = res.motion.t_range
    ends = res.motion.poses(np.array([t0, t1]))
    assert np.allclose(ends[:, :2], [[1, 1], [9, 1]], atol=1e-9)
    assert np.allclose(np.exp(1j * ends[:, 2]), np.exp(1j * np.array([0.0, 0.5])), atol=1e-9)
    # the certified clearance bound is below the sampled clearance
    assert 0 < res.min_distance <= _dense_clearance(res.motion, body, obstacles) + 1e-9


def test_plan_from_trimesh():
    from ratmotion.planning import PlanProblem, plan_problem

    body = trimesh.creation.box(extents=[0.4, 0.2, 0.1])
    wall = trimesh.creation.box(extents=[0.2, 3.0, 4.0])
    wall.apply_translation([2.0, 1.5, 2.0])  # leaves y in [3, 4] open
    prob = PlanProblem.from_geometry(body, [wall], start=(0.5, 1, 1, 0, 0, 0, 1),
                                     goal=(3.5, 1, 1, 0, 0, 0, 1), bounds=[[0, 0, 0], [4, 4, 4]],
                                     time_limit=30.0)
    res = plan_problem(prob)
    assert res.verdict == "free"
    # the body's reference point passes the wall's plane (x = 2) above y = 3 - 0.2
    t0, t1 = res.motion.t_range
    M = res.motion.matrices(np.linspace(t0, t1, 2001))
    x = M[:, 1:, 0] / M[:, :1, 0]
    at_wall = np.abs(x[:, 0] - 2.0) < 0.11
    assert at_wall.any() and x[at_wall, 1].min() > 3.0 - 0.25


@pytest.mark.parametrize("kwargs, match", [
    ({"time_limit": -1.0}, r"plan\.time_limit: must be > 0"),
    ({"planner": "PRM"}, r"plan\.planner: PRM is not supported"),
    ({"bogus": 1}, r"plan\.bogus: unknown key"),
    ({"start": (1, 1)}, r"^start: expected a planar"),
    ({"goal": (20, 1, 0)}, r"plan\.goal: position \(20, 1\) outside workspace\.bounds"),
    ({"start": (4.5, 3, 0)}, r"plan\.start: the body at pose \(4\.5, 3, 0\) collides with "
                             r"obstacles\[0\]"),
])
def test_plan_from_geometry_refuses_bad_input_by_name(kwargs, match):
    from ratmotion.planning import PlanProblem

    args = {"start": (1, 1, 0), "goal": (9, 1, 0.5), "bounds": [[0, 0], [10, 10]]} | kwargs
    with pytest.raises(InvalidInputError, match=match):
        PlanProblem.from_geometry(box(-0.3, -0.1, 0.3, 0.1), [box(4, 0, 5, 6)], **args)


def test_plan_from_geometry_refuses_a_mesh_body_for_planar_poses():
    from ratmotion.planning import PlanProblem

    with pytest.raises(InvalidInputError, match=r"^body: expected a shapely Polygon"):
        PlanProblem.from_geometry(trimesh.creation.box(), [], start=(1, 1, 0), goal=(2, 1, 0),
                                  bounds=[[0, 0], [10, 10]])
