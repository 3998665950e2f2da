"""``ratmotion import``: OMPL.app problems from tiny .cfg/.dae files written by the tests."""

from __future__ import annotations

import json
import math

import numpy as np
import shapely
import trimesh

from ratmotion.planning.cli import main
from ratmotion.planning.scene import load_scene


def _box(extents, center):
    m = trimesh.creation.box(extents=extents)
    m.apply_translation(center)
    return m


def _write_dae(path, meshes):
    mesh = trimesh.util.concatenate(meshes)
    path.write_bytes(trimesh.exchange.dae.export_collada(mesh))


def _planar_problem(tmp_path, robot_parts=None, extra=""):
    # plane of motion = mesh x-z; y is the extrusion height
    robot = robot_parts or [_box([0.6, 1.0, 0.4], [0.0, 0.5, 0.0])]
    _write_dae(tmp_path / "robot.dae", robot)
    _write_dae(tmp_path / "world.dae", [
        _box([0.4, 1.0, 2.4], [4.8, 0.5, 1.2]),   # x in [4.6, 5.0], z in [0, 2.4]
        _box([0.4, 1.0, 2.4], [4.8, 0.5, 4.8]),   # z in [3.6, 6.0]
    ])
    cfg = tmp_path / "gap.cfg"
    cfg.write_text(
        "[problem]\nname=Gap problem\nrobot=robot.dae\nworld=world.dae\n"
        "start.x=1.0\nstart.y=1.0\nstart.theta=0.0\n"
        "goal.x=9.0\ngoal.y=5.0\ngoal.theta=1.5\n"
        "volume.min.x=0.0\nvolume.min.y=0.0\nvolume.max.x=10.0\nvolume.max.y=6.0\n" + extra
        + "\n[benchmark]\ntime_limit=5\n")
    return cfg


def test_planar_import_projects_x_z(tmp_path, capsys):
    cfg = _planar_problem(tmp_path)
    out = tmp_path / "scenes" / "gap.toml"
    assert main(["import", str(cfg), "-o", str(out)]) == 0
    scene = load_scene(out)
    assert scene.space == "planar" and scene.name == "Gap_problem"
    assert np.allclose(scene.bounds, [[0, 0], [10, 6]])
    body = shapely.Polygon(scene.body.polygon)
    assert body.symmetric_difference(shapely.box(-0.3, -0.2, 0.3, 0.2)).area < 1e-6
    obs = shapely.union_all([shapely.Polygon(o.polygon) for o in scene.obstacles])
    want = shapely.union_all([shapely.box(4.6, 0.0, 5.0, 2.4), shapely.box(4.6, 3.6, 5.0, 6.0)])
    assert len(scene.obstacles) == 2
    assert obs.symmetric_difference(want).area < 1e-6
    assert np.allclose(scene.plan.start, [1, 1, 0]) and np.allclose(scene.plan.goal, [9, 5, 1.5])
    # the imported scene plans to a certified motion
    code = main(["plan", str(out), "--out", str(tmp_path / "o"), "--json"])
    capsys.readouterr()
    assert code == 0
    doc = json.loads((tmp_path / "o" / "result.json").read_text())
    assert doc["verdict"] == "free"


def test_planar_import_without_volume_uses_world_bounds(tmp_path):
    cfg = _planar_problem(tmp_path)
    text = "\n".join(l for l in cfg.read_text().splitlines() if not l.startswith("volume"))
    cfg.write_text(text + "\n")
    out = tmp_path / "s.toml"
    assert main(["import", str(cfg), "-o", str(out)]) == 0
    r = math.hypot(0.3, 0.2)  # robot circumradius about its origin
    assert np.allclose(load_scene(out).bounds, [[1 - r, -r], [9 + r, 6 + r]], atol=1e-6)


def test_robot_in_two_pieces_is_rejected(tmp_path, capsys):
    cfg = _planar_problem(tmp_path, robot_parts=[_box([0.2, 1, 0.2], [0, 0.5, 0]),
                                                 _box([0.2, 1, 0.2], [1, 0.5, 0])])
    assert main(["import", str(cfg), "-o", str(tmp_path / "s.toml")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "problem.robot" in err[0] and "2 separate polygons" in err[0]
    assert not (tmp_path / "s.toml").exists()


def test_missing_keys_and_files(tmp_path, capsys):
    cfg = tmp_path / "bad.cfg"
    cfg.write_text("[problem]\nrobot=r.dae\n")
    assert main(["import", str(cfg), "-o", str(tmp_path / "s.toml")]) == 2
    assert "problem.world: missing" in capsys.readouterr().err
    cfg.write_text("[problem]\nrobot=r.dae\nworld=w.dae\n")
    assert main(["import", str(cfg), "-o", str(tmp_path / "s.toml")]) == 2
    assert "not found" in capsys.readouterr().err
    cfg.write_text("no section here\n")
    assert main(["import", str(cfg), "-o", str(tmp_path / "s.toml")]) == 2
    assert "not an OMPL.app problem file" in capsys.readouterr().err
    assert main(["import", str(tmp_path / "none.cfg"), "-o", str(tmp_path / "s.toml")]) == 2
    assert "no such file" in capsys.readouterr().err
    c2 = _planar_problem(tmp_path)
    c2.write_text(c2.read_text().replace("start.x=1.0", "start.x=abc"))
    assert main(["import", str(c2), "-o", str(tmp_path / "s.toml")]) == 2
    assert "problem.start.x: not a number" in capsys.readouterr().err


def test_spatial_import_keeps_meshes(tmp_path):
    _write_dae(tmp_path / "robot3.dae", [_box([0.2, 0.2, 0.2], [0, 0, 0])])
    _write_dae(tmp_path / "env3.dae", [_box([1, 1, 1], [3, 0, 0])])
    cfg = tmp_path / "cube.cfg"
    cfg.write_text(
        "[problem]\nrobot=robot3.dae\nworld=env3.dae\n"
        "start.x=0\nstart.y=0\nstart.z=0\nstart.theta=0\nstart.axis.x=0\nstart.axis.y=0\nstart.axis.z=1\n"
        "goal.x=5\ngoal.y=1\ngoal.z=0.5\ngoal.theta=1.2\ngoal.axis.x=0\ngoal.axis.y=2\ngoal.axis.z=0\n"
        "volume.min.x=-1\nvolume.min.y=-2\nvolume.min.z=-2\nvolume.max.x=6\nvolume.max.y=2\nvolume.max.z=2\n")
    out = tmp_path / "sub" / "cube.toml"
    assert main(["import", str(cfg), "-o", str(out)]) == 0
    scene = load_scene(out)
    assert scene.space == "spatial"
    assert scene.body.mesh_path.resolve() == (tmp_path / "robot3.dae").resolve()
    assert scene.obstacles[0].mesh_path.resolve() == (tmp_path / "env3.dae").resolve()
    assert np.allclose(scene.plan.start, [0, 0, 0, 0, 0, 0, 1])
    # rotation by 1.2 about +y: quaternion (0, sin 0.6, 0, cos 0.6)
    assert np.allclose(scene.plan.goal, [5, 1, 0.5, 0, math.sin(0.6), 0, math.cos(0.6)])
    assert np.allclose(scene.bounds, [[-1, -2, -2], [6, 2, 2]])
