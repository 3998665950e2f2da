"""``ratmotion import``: OMPL.app problems from tiny .cfg/.dae files written by the tests."""

from __future__ import annotations

import json
import math
import re
import tomllib

import numpy as np
import shapely
import trimesh
from scipy.spatial.transform import Rotation

from ratmotion.cli.main import main
from ratmotion.planning.scene.loader import load_scene


def _box(extents, center):
    m = trimesh.creation.box(extents=extents)
    m.apply_translation(center)
    return m


def _write_dae(path, meshes, up="Z_UP"):
    """A Collada file with the given up axis (OMPL.app's files are Z_UP)."""
    mesh = trimesh.util.concatenate(meshes)
    text = trimesh.exchange.dae.export_collada(mesh).decode()
    text, n = re.subn(r"<up_axis>\w+</up_axis>", f"<up_axis>{up}</up_axis>", text)
    assert n == 1
    path.write_text(text)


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
    out.parent.mkdir()  # an output's folder must exist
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


def test_robot_in_two_pieces_is_one_body_of_two_polygons(tmp_path, capsys):
    cfg = _planar_problem(tmp_path, robot_parts=[_box([0.2, 1, 0.2], [0, 0.5, 0]),
                                                 _box([0.2, 1, 0.2], [1, 0.5, 0])])
    out = tmp_path / "s.toml"
    assert main(["import", str(cfg), "-o", str(out)]) == 0
    assert len(tomllib.loads(out.read_text())["body"]["polygons"]) == 2
    body = load_scene(out).body.to_shapely()  # shifted by the vertex mean (0.5, 0)
    want = shapely.union_all([shapely.box(-0.6, -0.1, -0.4, 0.1), shapely.box(0.4, -0.1, 0.6, 0.1)])
    assert body.geom_type == "MultiPolygon" and body.symmetric_difference(want).area < 1e-6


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
    out.parent.mkdir()  # an output's folder must exist
    assert main(["import", str(cfg), "-o", str(out)]) == 0
    scene = load_scene(out)
    assert scene.space == "spatial"
    assert scene.body.mesh_path.resolve() == (tmp_path / "robot3.dae").resolve()
    assert scene.obstacles[0].mesh_path.resolve() == (tmp_path / "env3.dae").resolve()
    assert np.allclose(scene.plan.start, [0, 0, 0, 0, 0, 0, 1])
    # rotation by 1.2 about +y: quaternion (0, sin 0.6, 0, cos 0.6)
    assert np.allclose(scene.plan.goal, [5, 1, 0.5, 0, math.sin(0.6), 0, math.cos(0.6)])
    assert np.allclose(scene.bounds, [[-1, -2, -2], [6, 2, 2]])


def _placed(polygon, poses):
    """``polygon`` (body frame) placed at each pose (x, y, phi), by shapely's affinity."""
    body = shapely.Polygon(polygon)
    return [shapely.affinity.translate(
        shapely.affinity.rotate(body, phi, origin=(0, 0), use_radians=True), x, y)
        for x, y, phi in poses]


def _poses_free(polygon, poses, obstacles):
    """Which poses place ``polygon`` clear of the shapely ``obstacles``."""
    return np.array([not b.intersects(obstacles) for b in _placed(polygon, poses)])


def test_off_centre_robot_is_shifted_by_its_vertex_mean(tmp_path):
    # UniqueSolutionMaze-like: the robot mesh lies where the start state is, (5, 3) in the
    # plane (file x, z); the robot's height (file y in [2, 3]) is out of plane and dropped.
    robot = _box([0.6, 1.0, 0.4], [5.0, 2.5, 3.0])
    _write_dae(tmp_path / "robot.dae", [robot])
    walls = [_box([6.0, 1.0, 0.5], [6.0, 0.5, 2.45]),   # z in [2.2, 2.7]: below the corridor
             _box([6.0, 1.0, 0.5], [6.0, 0.5, 3.55])]   # z in [3.3, 3.8]: above it
    _write_dae(tmp_path / "world.dae", walls)
    cfg = tmp_path / "corridor.cfg"
    cfg.write_text("[problem]\nrobot=robot.dae\nworld=world.dae\n"
                   "start.x=5.0\nstart.y=3.0\nstart.theta=0.0\n"
                   "goal.x=7.0\ngoal.y=3.0\ngoal.theta=0.1\n"
                   "volume.min.x=0\nvolume.min.y=0\nvolume.max.x=10\nvolume.max.y=6\n")
    out = tmp_path / "corridor.toml"
    assert main(["import", str(cfg), "-o", str(out)]) == 0
    scene = load_scene(out)
    body = shapely.Polygon(scene.body.polygon)
    assert body.symmetric_difference(shapely.box(-0.3, -0.2, 0.3, 0.2)).area < 1e-6
    # a solution path along the corridor (the robot's 0.4 fits the corridor's 0.6)
    path = np.c_[np.linspace(5.0, 7.0, 21), np.full(21, 3.0), np.linspace(0.0, 0.1, 21)]
    world = shapely.union_all([shapely.box(3.0, 2.2, 9.0, 2.7), shapely.box(3.0, 3.3, 9.0, 3.8)])
    assert _poses_free(scene.body.polygon, path, world).all()
    # the unshifted mesh (body frame = file frame) is placed at twice the offset, (10, 6)
    # and beyond: every state would leave the workspace [0, 10] x [0, 6]
    unshifted = shapely.box(4.7, 2.8, 5.3, 3.2).exterior.coords[:-1]
    assert not any(shapely.box(0, 0, 10, 6).contains(b) for b in _placed(unshifted, path))
    assert np.allclose(scene.bounds, [[0, 0], [10, 6]])
    obs = shapely.union_all([shapely.Polygon(o.polygon) for o in scene.obstacles])
    assert obs.symmetric_difference(world).area < 1e-6


def test_y_up_files_move_in_the_file_x_y_plane(tmp_path):
    # Assimp keeps Y_UP files as they are: the plane of motion is then the file's x-y plane
    _write_dae(tmp_path / "robot.dae", [_box([0.6, 0.4, 1.0], [1.0, 2.0, 7.0])], up="Y_UP")
    _write_dae(tmp_path / "world.dae", [_box([0.4, 2.0, 1.0], [4.8, 1.0, 0.0])], up="Y_UP")
    cfg = tmp_path / "y.cfg"
    cfg.write_text("[problem]\nrobot=robot.dae\nworld=world.dae\nstart.x=1\nstart.y=2\n"
                   "start.theta=0\ngoal.x=8\ngoal.y=1\ngoal.theta=0\n")
    out = tmp_path / "y.toml"
    assert main(["import", str(cfg), "-o", str(out)]) == 0
    scene = load_scene(out)
    body = shapely.Polygon(scene.body.polygon)
    assert body.symmetric_difference(shapely.box(-0.3, -0.2, 0.3, 0.2)).area < 1e-6
    obs = shapely.Polygon(scene.obstacles[0].polygon)
    assert obs.symmetric_difference(shapely.box(4.6, 0.0, 5.0, 2.0)).area < 1e-6


def test_cfg_with_repeated_options_and_unknown_sections(tmp_path):
    cfg = _planar_problem(tmp_path, extra="objective = length\n")
    cfg.write_text(cfg.read_text() + "[planner]\naps=\naps.name=APS1\naps=\naps.name=APS4\n"
                   "[benchmark]\nrun_count=3\n[whatever]\nx = 1\n")
    out = tmp_path / "s.toml"
    assert main(["import", str(cfg), "-o", str(out)]) == 0
    assert np.allclose(load_scene(out).plan.goal, [9, 5, 1.5])


def test_written_scene_is_compact_with_short_float32_coordinates(tmp_path):
    cfg = _planar_problem(tmp_path)
    out = tmp_path / "s.toml"
    assert main(["import", str(cfg), "-o", str(out)]) == 0
    text = out.read_text()
    doc = tomllib.loads(text)
    # no line holds a lone number: arrays are written inline
    assert not [l for l in text.splitlines() if re.fullmatch(r"\s*-?[\d.e+-]+,?", l)]
    assert len(text.splitlines()) < 40
    assert "00000" not in text and "99999" not in text   # no float32 noise
    # every coordinate rounds to the float32 value of the mesh (the boxes' corners)
    want = {np.float32(v) for v in (4.6, 5.0, 0.0, 2.4, 3.6, 6.0, -0.3, 0.3, -0.2, 0.2)}
    coords = [c for o in doc["obstacles"] for p in o["polygon"] for c in p]
    coords += [c for p in doc["body"]["polygon"] for c in p]
    assert {np.float32(c) for c in coords} <= want
    tokens = re.findall(r"-?\d+\.\d+", text.split("[body]")[1].split("[plan]")[0])
    assert max(len(t) for t in tokens) <= 4   # "-0.3", "4.6": the shortest decimals


def test_spatial_off_centre_robot_is_placed_as_ompl_app_does(tmp_path, capsys):
    # Z_UP files: Assimp's frame is (x, z, -y) of the file; the robot (file box 0.2 x 0.4 x 0.1
    # at (2, -1, 3)) is shifted by its vertex mean in that frame, all three components
    _write_dae(tmp_path / "robot3.dae", [_box([0.2, 0.4, 0.1], [2.0, -1.0, 3.0])])
    _write_dae(tmp_path / "env3.dae", [_box([0.5, 3.0, 3.0], [2.0, 0.0, 0.0])])  # a wall x in [1.75, 2.25]
    cfg = tmp_path / "wall.cfg"
    cfg.write_text(
        "[problem]\nrobot=robot3.dae\nworld=env3.dae\n"
        "start.x=0.5\nstart.y=0\nstart.z=0\nstart.theta=0\nstart.axis.x=0\nstart.axis.y=0\nstart.axis.z=1\n"
        "goal.x=3.5\ngoal.y=0\ngoal.z=0\ngoal.theta=0.5\ngoal.axis.x=0\ngoal.axis.y=0\ngoal.axis.z=1\n"
        "volume.min.x=0\nvolume.min.y=-3\nvolume.min.z=-3\nvolume.max.x=4\nvolume.max.y=3\nvolume.max.z=3\n")
    out = tmp_path / "wall.toml"
    assert main(["import", str(cfg), "-o", str(out)]) == 0
    scene = load_scene(out)
    assert scene.space == "spatial"

    def world_box(shape, mesh_file, state):
        # the shape's vertices in the world at a state (x, y, z, qx, qy, qz, qw)
        v = trimesh.load(str(tmp_path / mesh_file), force="mesh").vertices
        p = np.asarray(shape.pose)
        v = Rotation.from_quat(p[3:]).apply(v) + p[:3]
        v = Rotation.from_quat(state[3:]).apply(v) + state[:3]
        return v.min(axis=0), v.max(axis=0)

    lo, hi = world_box(scene.body, "robot3.dae", np.asarray(scene.plan.start))
    # file extents (0.2, 0.4, 0.1) become (0.2, 0.1, 0.4) in (x, z, -y), centred at the start
    assert np.allclose(lo, [0.4, -0.05, -0.2], atol=1e-6) and np.allclose(hi, [0.6, 0.05, 0.2], atol=1e-6)
    lo, hi = world_box(scene.obstacles[0], "env3.dae", np.array([0, 0, 0, 0, 0, 0, 1.0]))
    assert np.allclose(lo, [1.75, -1.5, -1.5], atol=1e-6) and np.allclose(hi, [2.25, 1.5, 1.5], atol=1e-6)
    # planned as a spatial scene: the motion goes around the wall (python-fcl boxes at 400 poses)
    code = main(["plan", str(out), "--out", str(tmp_path / "o"), "--json", "--time-limit", "5"])
    capsys.readouterr()
    assert code == 0
    import fcl

    from ratmotion.motions.motion_json import read_motion

    motion = read_motion(tmp_path / "o" / "motion.json")
    a, b = motion.t_range
    M = motion.matrices(np.linspace(a, b, 400))
    assert np.allclose(M[0, 1:, 0], [0.5, 0, 0]) and np.allclose(M[-1, 1:, 0], [3.5, 0, 0])
    wall = fcl.CollisionObject(fcl.Box(0.5, 3.0, 3.0), fcl.Transform(np.array([2.0, 0.0, 0.0])))
    robot = fcl.Box(0.2, 0.1, 0.4)   # the robot in the body frame, centred at its origin
    for m in M:
        obj = fcl.CollisionObject(robot, fcl.Transform(m[1:, 1:], m[1:, 0]))
        assert fcl.collide(obj, wall, fcl.CollisionRequest(), fcl.CollisionResult()) == 0
