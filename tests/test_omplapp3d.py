"""``ratmotion import`` of 3-D OMPL.app problems whose meshes are open triangle soups.

The .cfg and .dae files are written here, shaped like OMPL.app's: an environment of hundreds
of separate open pieces, an open robot mesh, start and goal as position + axis + theta.  The
oracle is python-fcl's discrete ``collide`` of BVH meshes built from the .dae files as trimesh
loads them, placed with the written scene's poses by scipy, at 2000 poses along the motion's
path (checked to be the straight segment from start to goal).
"""

from __future__ import annotations

import re
import tomllib

import fcl
import numpy as np
import pytest
import trimesh
from scipy.spatial.transform import Rotation

from ratmotion.cli.main import main
from ratmotion.planning.scene.loader import load_scene


def _write_dae(path, mesh, up="Z_UP"):
    text = trimesh.exchange.dae.export_collada(mesh).decode()
    text, n = re.subn(r"<up_axis>\w+</up_axis>", f"<up_axis>{up}</up_axis>", text)
    assert n == 1
    path.write_text(text)


def _window_wall(x=2.0, half=2.0, tile=0.25, gap=0.01, window=0.4):
    """An open wall in the plane x (Y_UP file frame = the scene's frame) of separate square
    tiles, two triangles each, with a square window |y|, |z| < ``window`` left open."""
    V, F = [], []
    edges = np.arange(-half, half, tile)
    for y0 in edges:
        for z0 in edges:
            y1, z1 = y0 + tile - gap, z0 + tile - gap
            if y1 > -window and y0 < window and z1 > -window and z0 < window:
                continue  # the window
            k = 4 * len(V)
            V.append([[x, y0, z0], [x, y1, z0], [x, y1, z1], [x, y0, z1]])
            F += [[k, k + 1, k + 2], [k, k + 2, k + 3]]
    return trimesh.Trimesh(np.reshape(V, (-1, 3)), np.array(F), process=False)


def _open_box(extents, centre):
    b = trimesh.creation.box(extents=extents)
    b.apply_translation(centre)
    return trimesh.Trimesh(b.vertices, b.faces[:-2], process=False)  # no +x face


CFG = ("[problem]\nname=window\nrobot=robot.dae\nworld=env.dae\n"
       "start.x=0\nstart.y=0\nstart.z=0\nstart.theta=0\nstart.axis.x=0\nstart.axis.y=0\nstart.axis.z=1\n"
       "goal.x=4\ngoal.y=0\ngoal.z=0\ngoal.theta=0\ngoal.axis.x=0\ngoal.axis.y=0\ngoal.axis.z=1\n"
       "volume.min.x=-1\nvolume.min.y=-3\nvolume.min.z=-3\nvolume.max.x=5\nvolume.max.y=3\nvolume.max.z=3\n")


def _problem(tmp_path, extra="", world=None):
    wall = _window_wall()
    pieces = [_open_box([0.3, 0.3, 0.3], [3.0, y, 2.5]) for y in np.linspace(-2, 2, 9)]
    env = trimesh.util.concatenate([wall] + pieces) if world is None else world
    _write_dae(tmp_path / "env.dae", env, up="Y_UP")
    # the robot: an open box 0.3 on a side, written Z_UP off its centre (OMPL.app shifts it)
    _write_dae(tmp_path / "robot.dae", _open_box([0.3, 0.3, 0.3], [1.0, 2.0, 3.0]))
    cfg = tmp_path / "window.cfg"
    cfg.write_text(CFG + extra)
    return cfg


def _placed(path, pose, state=(0, 0, 0, 0, 0, 0, 1.0)):
    """The vertices and faces of a .dae as trimesh loads it, placed by a scene pose and a
    state (scipy rotations)."""
    m = trimesh.load(str(path), force="mesh")
    p, s = np.asarray(pose, float), np.asarray(state, float)
    v = Rotation.from_quat(p[3:]).apply(m.vertices) + p[:3]
    return Rotation.from_quat(s[3:]).apply(v) + s[:3], np.asarray(m.faces)


def _bvh(v, f):
    b = fcl.BVHModel()
    b.beginModel(len(f), len(v))
    b.addSubModel(np.asarray(v, float), np.asarray(f, np.int64))
    b.endModel()
    return b


def _fcl_contacts(tmp_path, doc, positions):
    """Whether the robot (identity orientation) touches the environment at each position."""
    identity = [0, 0, 0, 0, 0, 0, 1.0]
    bv, bf = _placed(tmp_path / "robot.dae", doc["body"].get("pose", identity))
    ov, of = _placed(tmp_path / "env.dae", doc["obstacles"][0].get("pose", identity))
    env = fcl.CollisionObject(_bvh(ov, of), fcl.Transform())
    robot = fcl.CollisionObject(_bvh(bv, bf), fcl.Transform())
    out = []
    for p in positions:
        robot.setTransform(fcl.Transform(np.asarray(p, float)))
        out.append(fcl.collide(robot, env, fcl.CollisionRequest(), fcl.CollisionResult()) > 0)
    return np.array(out)


def _with_motion(out, start, goal):
    text = out.read_text() + f"\n[motion]\nposes = [{list(start) + [0, 0, 0, 1]}, {list(goal) + [0, 0, 0, 1]}]\n"
    out.write_text(text)


def test_open_meshes_are_imported_as_surfaces_and_check(tmp_path, capsys):
    cfg = _problem(tmp_path)
    out = tmp_path / "window.toml"
    assert main(["import", str(cfg), "-o", str(out)]) == 0
    capsys.readouterr()
    doc = tomllib.loads(out.read_text())
    assert doc["body"]["solid"] is False and doc["obstacles"][0]["solid"] is False
    env = trimesh.load(str(tmp_path / "env.dae"), force="mesh")
    assert len(env.split(only_watertight=False)) >= 200  # hundreds of separate open pieces
    scene = load_scene(out)
    assert scene.body.solid is False and scene.obstacles[0].solid is False
    # through the window: free, and fcl sees no contact along the segment
    _with_motion(out, [0, 0, 0], [4, 0, 0])
    code = main(["check", str(out)])
    text = capsys.readouterr()
    assert "warning" not in text.err  # the surfaces are chosen: no warning
    from ratmotion.planning.tasks.results import scene_motion

    motion, _ = scene_motion(load_scene(out))
    a, b = motion.t_range
    P = motion.poses(np.linspace(a, b, 200))[:, :3]
    assert np.allclose(P[:, 1:], 0, atol=1e-9) and np.all(np.diff(P[:, 0]) >= -1e-12)  # the segment
    xs = np.linspace(0, 4, 2000)
    assert not _fcl_contacts(tmp_path, doc, np.c_[xs, 0 * xs, 0 * xs]).any()
    assert code == 0, text.out
    # beside the window, through the tiles: a collision, and fcl sees it too
    cfg2 = _problem(tmp_path)
    out2 = tmp_path / "tiles.toml"
    assert main(["import", str(cfg2), "-o", str(out2)]) == 0
    _with_motion(out2, [0, 1.0, 0.3], [4, 1.0, 0.3])
    capsys.readouterr()
    code = main(["check", str(out2)])
    text = capsys.readouterr()
    assert _fcl_contacts(tmp_path, doc, np.c_[xs, 0 * xs + 1.0, 0 * xs + 0.3]).any()
    assert code == 1, text.out


def test_closed_meshes_stay_solids(tmp_path, capsys):
    box = trimesh.creation.box(extents=[1, 1, 1])
    box.apply_translation([2, 0, 0])
    cfg = _problem(tmp_path, world=box)
    out = tmp_path / "closed.toml"
    assert main(["import", str(cfg), "-o", str(out)]) == 0
    doc = tomllib.loads(out.read_text())
    assert "solid" not in doc["obstacles"][0] and doc["body"]["solid"] is False
    # the open robot wholly inside the closed box: a contact (the box is a solid)
    _with_motion(out, [2, 0, 0], [2.05, 0, 0])
    capsys.readouterr()
    assert main(["check", str(out)]) == 1
    assert not _fcl_contacts(tmp_path, doc, [[2, 0, 0]]).any()  # (no triangle meets)


def test_missing_and_empty_meshes_are_one_line_naming_the_file(tmp_path, capsys):
    cfg = _problem(tmp_path)
    (tmp_path / "env.dae").unlink()
    assert main(["import", str(cfg), "-o", str(tmp_path / "s.toml")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "problem.world" in err[0] and "env.dae" in err[0] and "not found" in err[0]
    (tmp_path / "env.dae").write_text("")
    assert main(["import", str(cfg), "-o", str(tmp_path / "s.toml")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "env.dae" in err[0] and "is empty" in err[0], err
    (tmp_path / "env.dae").write_text("<COLLADA>")
    assert main(["import", str(cfg), "-o", str(tmp_path / "s.toml")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "env.dae" in err[0] and "not a readable DAE file" in err[0], err
    assert "MalformedError" not in err[0]  # no exception class names
    assert not (tmp_path / "s.toml").exists()


@pytest.mark.filterwarnings("default")  # (the command prints warnings)
def test_control_key_is_reported_not_dropped(tmp_path, capsys):
    cfg = _problem(tmp_path, extra="control=kinematic_car\n")
    out = tmp_path / "car.toml"
    assert main(["import", str(cfg), "-o", str(out)]) == 0
    err = capsys.readouterr().err
    lines = [l for l in err.splitlines() if l.startswith("warning: ")]
    assert len(lines) == 1, err
    assert "problem.control = kinematic_car" in lines[0] and "the plan is geometric" in lines[0]


def _write_dae_with_lines(path, mesh, lines, up="Z_UP"):
    """A Collada file of ``mesh`` (one triangle set) plus one line set of the points
    ``lines`` (k, 2, 3) in a geometry of its own, as SketchUp writes edges, built with
    pycollada."""
    import collada
    from collada import geometry, scene, source

    col = collada.Collada()
    geoms, nodes = [], []
    for gid, pts, kind in (("tri", np.asarray(mesh.vertices, float), "tri"),
                           ("edges", np.reshape(lines, (-1, 3)).astype(float), "lines")):
        src = source.FloatSource(f"{gid}-pos", pts.ravel(), ("X", "Y", "Z"))
        g = geometry.Geometry(col, gid, gid, [src])
        inputs = source.InputList()
        inputs.addInput(0, "VERTEX", f"#{gid}-pos")
        if kind == "tri":
            prim = g.createTriangleSet(np.asarray(mesh.faces, np.int64).ravel(), inputs, "none")
        else:
            prim = g.createLineSet(np.arange(len(pts), dtype=np.int64), inputs, "none")
        g.primitives.append(prim)
        col.geometries.append(g)
        nodes.append(scene.Node(f"n-{gid}", children=[scene.GeometryNode(g, [])]))
    col.scenes.append(scene.Scene("s", nodes))
    col.scene = col.scenes[0]
    col.assetInfo.upaxis = collada.asset.UP_AXIS.Z_UP if up == "Z_UP" else collada.asset.UP_AXIS.Y_UP
    col.write(str(path))


def test_robot_shift_counts_line_vertices_as_ompl_app(tmp_path, capsys):
    """OMPL.app shifts the robot by Assimp's scene centre: the mean of each primitive's
    distinct vertices, the vertices of line sets included.  A robot whose triangles' vertex
    mean is (1, 2, 3) (file frame, Z_UP) with one edge of 2 points 2.5 further along +x: the
    centre is (8 * c + 2 * (c + (2.5, 0, 0))) / 10 = c + (0.5, 0, 0).  A plate at x = 0.1 of the
    state position is missed by the box under that shift (box x in [-0.65, -0.35]) and crossed
    under the shift by the triangles' mean alone (box x in [-0.15, 0.15])."""
    c = np.array([1.0, 2.0, 3.0])
    box = trimesh.creation.box(extents=[0.3, 0.3, 0.3])
    box.apply_translation(c)
    robot = trimesh.Trimesh(box.vertices, box.faces[:-2], process=False)  # open: a surface
    edge = np.array([[c + [2.5, -0.1, 0.0], c + [2.5, 0.1, 0.0]]])
    _write_dae_with_lines(tmp_path / "robot.dae", robot, edge, up="Z_UP")
    plate = trimesh.Trimesh([[2.1, -1, -1], [2.1, 1, -1], [2.1, 1, 1], [2.1, -1, 1]],
                            [[0, 1, 2], [0, 2, 3]], process=False)
    _write_dae(tmp_path / "env.dae", plate, up="Y_UP")
    cfg = tmp_path / "lines.cfg"
    cfg.write_text(CFG.replace("start.x=0\n", "start.x=2\n"))
    out = tmp_path / "lines.toml"
    assert main(["import", str(cfg), "-o", str(out)]) == 0
    doc = tomllib.loads(out.read_text())
    # the shift in Assimp's frame: Z_UP maps (x, y, z) to (x, z, -y)
    expected = (c + [0.5, 0.0, 0.0])[[0, 2, 1]] * [1, 1, -1]
    assert np.allclose(doc["body"]["pose"][:3], -expected, atol=1e-5)
    # fcl on the meshes, placed by the closed-form shift: free at x = 2; by the triangles'
    # mean alone: a contact
    right = _fcl_contacts(tmp_path, doc, [[2.0, 0, 0]])
    wrong_doc = {**doc, "body": {**doc["body"],
                                 "pose": list(-(c[[0, 2, 1]] * [1, 1, -1])) + doc["body"]["pose"][3:]}}
    wrong = _fcl_contacts(tmp_path, wrong_doc, [[2.0, 0, 0]])
    assert not right.any() and wrong.all()
    # ratmotion agrees: the motion from x = 2 back to x = 1.9 is free
    _with_motion(out, [2.0, 0, 0], [1.9, 0, 0])
    capsys.readouterr()
    assert main(["check", str(out)]) == 0, capsys.readouterr().out


def test_scene_centre_points_count_a_shared_vertex_per_primitive(tmp_path):
    """A vertex that a line set shares with the triangles counts once per primitive (Assimp
    joins identical vertices within a mesh only): the mean is (sum of the 8 box vertices +
    v0 + far) / 10, against the closed form."""
    from ratmotion.planning.scene.omplapp import collada_center_points

    box = trimesh.creation.box(extents=[1.0, 2.0, 3.0])
    v0, far = np.asarray(box.vertices[0], float), np.array([10.0, 0.0, 0.0])
    _write_dae_with_lines(tmp_path / "r.dae", box, np.array([[v0, far]]), up="Y_UP")
    pts = collada_center_points(tmp_path / "r.dae")
    assert len(pts) == 10
    expected = (np.asarray(box.vertices, float).sum(axis=0) + v0 + far) / 10
    assert np.allclose(pts.mean(axis=0), expected, atol=1e-12)
