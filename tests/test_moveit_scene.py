"""MoveIt ``.scene`` files (:mod:`ratmotion.planning.scene.moveit`): the grammar of
docs/moveit_scene.md, import into spatial scenes, export, and one-line errors."""

from __future__ import annotations

import warnings

import numpy as np
import pytest
import trimesh
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from ratmotion.cli.main import main
from ratmotion.errors import InvalidInputError, SceneError
from ratmotion.planning.scene.loader import load_scene, parse_scene
from ratmotion.planning.scene.moveit import (
    compose_poses,
    import_moveit,
    moveit_to_scene_dict,
    parse_body_spec,
    parse_moveit_scene,
    scene_to_moveit,
)

S2 = 0.7071067811865476

#: A hand-written file in the new format: an object rotated 90 degrees about z at (1, 0, 0)
#: with a box and a cylinder, a subframe, and a tetrahedron mesh object.
NEW_FORMAT = f"""demo scene
* table top
1 0 0
0 0 {S2} {S2}
2
box
1 2 0.1
0 0 0.5
0 0 0 1
0.5 0.5 0.5 1
cylinder
0.1 0.4
0 1 0
0 0 0 1
0 0 0 0
1
top 0 0 1 0 0 0 1
* tetra
0 0 2
0 0 0 1
1
mesh
4 4
0 0 0
1 0 0
0 1 0
0 0 1
0 2 1
0 1 3
0 3 2
1 2 3
0 0 0
0 0 0 1
0 0 0 0
0
.
"""

#: The old format: no object pose, no subframes.
OLD_FORMAT = """old
* ball
1
sphere
0.25
1 2 3
0 0 0 1
1 0 0 1
* post
1
cylinder 0.5 2.0
0 0 1 0 0 0 1 0 0 0 0
.
"""


def _spatial(obstacles):
    return parse_scene({"format": "ratmotion-scene/1", "name": "rt", "space": "spatial",
                        "body": {"sphere": 0.1}, "obstacles": obstacles}, "rt.toml")


def _same_pose(a, b, tol=1e-12):
    a, b = np.asarray(a, float), np.asarray(b, float)
    return np.allclose(a[:3], b[:3], atol=tol) and \
        min(np.abs(a[3:] - b[3:]).max(), np.abs(a[3:] + b[3:]).max()) <= tol


def test_hand_written_new_format(tmp_path):
    ms = parse_moveit_scene(NEW_FORMAT, "demo.scene")
    assert ms.name == "demo scene" and ms.new_format
    assert [o.id for o in ms.objects] == ["table top", "tetra"]
    box, cyl = ms.objects[0].shapes
    assert (box.kind, box.values, box.line) == ("box", (1.0, 2.0, 0.1), 6)
    assert (cyl.kind, cyl.values) == ("cylinder", (0.1, 0.4))  # radius, then length
    doc = moveit_to_scene_dict(ms, tmp_path / "out.toml")
    o = doc["obstacles"]
    # rotation by 90 degrees about z maps the offsets (0, 0, 0.5) -> (0, 0, 0.5) and
    # (0, 1, 0) -> (-1, 0, 0); the object sits at (1, 0, 0)
    assert o[0]["box"] == [1.0, 2.0, 0.1]
    assert _same_pose(o[0]["pose"], [1, 0, 0.5, 0, 0, S2, S2])
    assert o[1]["cylinder"] == {"radius": 0.1, "height": 0.4}
    assert _same_pose(o[1]["pose"], [0, 0, 0, 0, 0, S2, S2], 1e-15)
    assert o[2]["mesh"] == "out.1.0.obj" and _same_pose(o[2]["pose"], [0, 0, 2, 0, 0, 0, 1])
    m = trimesh.load(tmp_path / "out.1.0.obj", force="mesh", process=False)
    assert np.array_equal(m.vertices, [[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]])
    assert np.array_equal(m.faces, [[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]])


def test_hand_written_old_format():
    ms = parse_moveit_scene(OLD_FORMAT, "old.scene")
    assert not ms.new_format
    doc = moveit_to_scene_dict(ms, None)
    assert doc["obstacles"] == [
        {"sphere": 0.25, "pose": [1.0, 2.0, 3.0, 0.0, 0.0, 0.0, 1.0]},
        {"cylinder": {"radius": 0.5, "height": 2.0}, "pose": [0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0]}]


def test_import_writes_a_loadable_scene(tmp_path):
    src = tmp_path / "demo.scene"
    src.write_text(NEW_FORMAT)
    scene = import_moveit(src, tmp_path / "out" / "demo.toml", body="box:0.1,0.2,0.3")
    again = load_scene(tmp_path / "out" / "demo.toml")
    assert again == scene
    assert [s.kind for s in scene.obstacles] == ["box", "cylinder", "mesh"]
    assert scene.body.kind == "box" and np.array_equal(scene.body.box, [0.1, 0.2, 0.3])


def test_compose_poses_against_scipy():
    rng = np.random.default_rng(3)
    for _ in range(20):
        a = np.concatenate([rng.normal(size=3), Rotation.random(random_state=rng).as_quat()])
        b = np.concatenate([rng.normal(size=3), Rotation.random(random_state=rng).as_quat()])
        ra, rb = Rotation.from_quat(a[3:]), Rotation.from_quat(b[3:])
        want = np.concatenate([a[:3] + ra.apply(b[:3]), (ra * rb).as_quat()])
        assert _same_pose(compose_poses(a, b), want, 1e-12)


_pos = st.floats(-10, 10, allow_nan=False)
_size = st.floats(0.01, 5, allow_nan=False)


@settings(deadline=None, max_examples=25)
@given(kinds=st.lists(st.sampled_from(["box", "sphere", "cylinder"]), min_size=1, max_size=4),
       data=st.data())
def test_round_trip_of_primitives(kinds, data):
    obstacles = []
    for k in kinds:
        q = np.array(data.draw(st.lists(st.floats(-1, 1, allow_nan=False), min_size=4, max_size=4)))
        if np.linalg.norm(q) < 0.1:
            q = np.array([0.0, 0.0, 0.0, 1.0])
        for _ in range(8):  # unit to the last bit, so that the loader does not warn
            if np.array_equal(q / np.linalg.norm(q), q):
                break
            q = q / np.linalg.norm(q)
        pose = [data.draw(_pos) for _ in range(3)] + q.tolist()
        shape = {"box": [data.draw(_size) for _ in range(3)], "sphere": data.draw(_size),
                 "cylinder": {"radius": data.draw(_size), "height": data.draw(_size)}}[k]
        obstacles.append({k: shape, "pose": pose})
    scene = _spatial(obstacles)
    doc = moveit_to_scene_dict(parse_moveit_scene(scene_to_moveit(scene), "rt.scene"), None)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # the imported poses are unit quaternions as loaded
        back = parse_scene(doc, "back.toml")
    assert len(back.obstacles) == len(scene.obstacles)
    for a, b in zip(scene.obstacles, back.obstacles):
        assert a.kind == b.kind
        for attr in ("box", "radius", "height"):
            x, y = getattr(a, attr), getattr(b, attr)
            assert (x is None and y is None) or np.allclose(x, y, rtol=1e-15, atol=0)
        assert _same_pose(a.pose, b.pose, 1e-12)


def test_export_mesh_obstacle(tmp_path):
    m = trimesh.creation.box(extents=[1, 2, 3])
    m.export(tmp_path / "b.stl")
    scene = parse_scene({"format": "ratmotion-scene/1", "name": "m", "space": "spatial",
                         "body": {"sphere": 0.1},
                         "obstacles": [{"mesh": "b.stl", "pose": [1, 2, 3, 0, 0, 0, 1]}]},
                        tmp_path / "m.toml")
    ms = parse_moveit_scene(scene_to_moveit(scene), "m.scene")
    (obj,) = ms.objects
    (shape,) = obj.shapes
    assert shape.kind == "mesh" and _same_pose(obj.pose, [1, 2, 3, 0, 0, 0, 1])
    loaded = trimesh.load(tmp_path / "b.stl", force="mesh", process=False)
    assert np.array_equal(shape.vertices, loaded.vertices)
    assert np.array_equal(shape.triangles, loaded.faces)


def test_export_refusals():
    capsule = _spatial([{"capsule": {"radius": 0.1, "height": 1.0}}])
    with pytest.raises(InvalidInputError, match=r"^obstacles\[0\]: a capsule cannot be exported"):
        scene_to_moveit(capsule)
    planar = parse_scene({"format": "ratmotion-scene/1", "name": "p",
                          "body": {"polygon": [[0, 0], [1, 0], [0, 1]]}, "obstacles": []}, "p.toml")
    with pytest.raises(InvalidInputError, match="planar scene cannot be exported"):
        scene_to_moveit(planar)


def _shape_file(shape_lines):
    return "\n".join(["s", "* o", "0 0 0", "0 0 0 1", "1", *shape_lines,
                      "0 0 0", "0 0 0 1", "0 0 0 0", "0", "."]) + "\n"


@pytest.mark.parametrize("text, line, reason", [
    ("", 1, "empty file"),
    ("s\n* o\n0 0 0\n0 0 0 1\n1\nbox\n1 2\n", 7, "unexpected end of file"),
    ("s\n* o\n0 0 0\n0 0 0 1\n1\nbox\n1 x 2\n", 7, "expected a number, found 'x'"),
    ("s\n+ o\n.\n", 2, "unknown marker '+'"),
    (_shape_file(["torus", "1 2"]), 6, "unknown shape type 'torus'"),
    (_shape_file(["box", "1 nan 1"]), 7, "not finite"),
    ("s\n* o\n0 0 0\n0 0 0 2\n0\n0\n.\n", 3, "has norm 2, not 1"),
    ("s\n* o\n0 0 0\n0 0 0 1\n-1\n.\n", 5, "expected a non-negative integer"),
    (_shape_file(["mesh", "3 1", "0 0 0", "1 0 0", "0 1 0", "0 1 3"]), 6,
     "triangle index 3 >= vertex count 3"),
    ("s\n* o\n0 0 0\n0 0 0 1\n0\n0\n.\nextra\n", 8, "text after the end marker"),
])
def test_malformed_files_give_one_line_errors(text, line, reason):
    with pytest.raises(SceneError) as info:
        parse_moveit_scene(text, "bad.scene")
    message = str(info.value)
    assert "\n" not in message
    assert message.startswith(f"bad.scene:{line}: ") and reason in message, message


@pytest.mark.parametrize("shape, kind", [(["cone", "0.5 1.0"], "cone"),
                                         (["plane", "0 0 1 0"], "plane")])
def test_cone_and_plane_are_refused(shape, kind):
    ms = parse_moveit_scene(_shape_file(shape), "c.scene")
    with pytest.raises(SceneError, match=rf"^c\.scene:6: object 'o' shape 0: a {kind} cannot be imported"):
        moveit_to_scene_dict(ms, None)


def test_body_spec():
    assert parse_body_spec("cylinder:0.1,2") == {"cylinder": {"radius": 0.1, "height": 2.0}}
    assert parse_body_spec("sphere:0.5") == {"sphere": 0.5}
    for bad in ("cone:1", "box:1,2", "sphere:-1", "sphere:x", "mesh:"):
        with pytest.raises(InvalidInputError, match="^--body: "):
            parse_body_spec(bad)


def test_cli_import(tmp_path, capsys):
    src = tmp_path / "demo.scene"
    src.write_text(NEW_FORMAT)
    out = tmp_path / "demo.toml"
    assert main(["import", str(src), "-o", str(out), "--body", "sphere:0.2"]) == 0
    scene = load_scene(out)
    assert scene.space == "spatial" and scene.body.radius == 0.2 and len(scene.obstacles) == 3
    assert main(["import", str(src), "-o", str(tmp_path / "d.toml")]) == 0
    assert load_scene(tmp_path / "d.toml").body.radius == 0.05  # the documented default
    capsys.readouterr()
    bad = tmp_path / "bad.scene"
    bad.write_text("s\n* o\n0 0 0\n0 0 0 1\n1\ncone\n1 2\n0 0 0\n0 0 0 1\n0 0 0 0\n0\n.\n")
    assert main(["import", str(bad), "-o", str(tmp_path / "b.toml")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith(f"{bad}:6: ") and "cone" in err[0]
    assert not (tmp_path / "b.toml").exists()
