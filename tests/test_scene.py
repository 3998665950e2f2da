"""Tests of ratmotion.planning.scene.loader: the malformed corpus, bundled scenes, the format's
semantics (relative files, quaternions, defaults, equality of JSON and TOML), and fuzzing."""

from __future__ import annotations

import dataclasses
import json
import math
import pickle
import tomllib
import warnings
from pathlib import Path

import numpy as np
import pytest
import shapely
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from ratmotion.errors import RatmotionError
from ratmotion.motions.interpolate import interpolate_poses
from ratmotion.motions.motion_json import write_motion
from ratmotion.planning.scene.loader import (
    COORD_LIMIT,
    FORMAT,
    CheckSection,
    PlanSection,
    Scene,
    SceneError,
    SceneWarning,
    dump_scene,
    load_scene,
    outside_bounds,
    parse_scene,
    scene_to_dict,
)

ROOT = Path(__file__).resolve().parents[1]
SCENES = ROOT / "scenes"
CORPUS = Path(__file__).resolve().parent / "malformed"


def _manifest() -> list[tuple[str, str]]:
    rows = []
    for line in (CORPUS / "EXPECTED.tsv").read_text(encoding="utf-8").splitlines():
        if line and not line.startswith("#"):
            name, expected = line.split("\t")
            rows.append((name, expected))
    return rows


MANIFEST = _manifest()
# the bundled planar check/sweep scenes (planning-only and spatial scenes are tested elsewhere)
BUNDLED = sorted(p for p in SCENES.glob("*.toml")
                 if "[motion]" in p.read_text() and 'space = "spatial"' not in p.read_text())


def _write(tmp_path: Path, name: str, text: str) -> Path:
    path = tmp_path / name
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(text, encoding="utf-8")
    return path


def _problems(path_or_doc, path: Path | None = None) -> tuple[str, ...]:
    with pytest.raises(SceneError) as info:
        if path is None:
            load_scene(path_or_doc)
        else:
            parse_scene(path_or_doc, path)
    return info.value.problems


BASE = {
    "format": FORMAT,
    "name": "base",
    "space": "planar",
    "workspace": {"bounds": [[0.0, 0.0], [10.0, 6.0]]},
    "body": {"polygon": [[-0.3, -0.2], [0.3, -0.2], [0.3, 0.2], [-0.3, 0.2]]},
    "obstacles": [
        {"polygon": [[3.0, 1.2], [3.5, 1.2], [3.5, 3.0], [3.0, 3.0]]},
        {"circle": {"center": [7.0, 0.9], "radius": 0.2}},
    ],
    "motion": {"poses": [[0.5, 0.5, 0.0], [5.0, 3.0, 0.8], [9.5, 0.5, 1.6]],
               "times": [0.0, 0.4, 1.0], "scheme": "auto"},
    "check": {"tolerance": 1e-3, "expect": "free"},
    "plan": {"start": [1.0, 1.0, 0.0], "goal": [9.0, 5.0, 1.0]},
}


# ---------------------------------------------------------------------------------------------
# the malformed corpus


def test_corpus_size_and_manifest_complete():
    assert len(MANIFEST) >= 50
    names = {n for n, _ in MANIFEST}
    assert len(names) == len(MANIFEST)
    on_disk = {p.name for p in CORPUS.iterdir()
               if p.suffix in (".toml", ".json") and p.name != "EXPECTED.tsv"}
    assert on_disk == names  # every scene-like file of the corpus is in the manifest


@pytest.mark.parametrize("name,expected", MANIFEST, ids=[n for n, _ in MANIFEST])
def test_corpus_case_gives_its_one_line(name, expected):
    path = CORPUS / name
    problems = _problems(path)
    assert len(problems) == 1, problems
    line = problems[0]
    assert "\n" not in line
    assert line.startswith(f"{path}: ")
    assert expected in line, line


def test_corpus_error_is_a_ratmotion_value_error():
    with pytest.raises(ValueError) as info:
        load_scene(CORPUS / "polygon_self_intersecting.toml")
    assert isinstance(info.value, RatmotionError)
    assert str(info.value) == "\n".join(info.value.problems)


# ---------------------------------------------------------------------------------------------
# bundled scenes


def test_bundled_scenes_present():
    names = {p.stem for p in BUNDLED}
    assert {"default", "free", "collision", "thin_wall", "near_contact",
            "nonconvex_body"} <= names


@pytest.mark.parametrize("path", BUNDLED, ids=[p.stem for p in BUNDLED])
def test_bundled_scene_loads(path):
    scene = load_scene(path)
    assert scene.space == "planar"
    scene.require("body", "obstacles", "motion")
    assert scene.check.expect in ("free", "collision")
    assert scene.bounds is not None and scene.bounds.shape == (2, 2)
    # the round trip through the plain document gives an equal scene
    assert parse_scene(scene_to_dict(scene), path) == scene


def test_bundled_names_unique():
    names = [load_scene(p).name for p in BUNDLED]
    assert len(set(names)) == len(names)


def test_default_scene_has_a_plan():
    scene = load_scene(SCENES / "default.toml")
    scene.require("body", "obstacles", "motion", "plan")
    plan = scene.plan
    assert plan.start.shape == (3,) and plan.goal.shape == (3,) and plan.via.shape == (0, 3)
    assert np.all(plan.start[:2] >= scene.bounds[0]) and np.all(plan.goal[:2] <= scene.bounds[1])
    assert plan.planner == "RRTConnect" and plan.time_limit > 0
    assert outside_bounds(scene) == ()


def _placed(body, poses):
    """The body at each pose, built with numpy + shapely (independent of the loader)."""
    c, s = np.cos(poses[:, 2]), np.sin(poses[:, 2])
    if body.kind == "circle":
        cx = poses[:, 0] + c * body.center[0] - s * body.center[1]
        cy = poses[:, 1] + s * body.center[0] + c * body.center[1]
        return shapely.buffer(shapely.points(cx, cy), body.radius, quad_segs=64)
    v = body.polygon
    x = poses[:, None, 0] + c[:, None] * v[:, 0] - s[:, None] * v[:, 1]
    y = poses[:, None, 1] + s[:, None] * v[:, 0] + c[:, None] * v[:, 1]
    return shapely.polygons(np.stack([x, y], axis=-1))


def _obstacle(o):
    if o.kind == "circle":
        return shapely.Point(o.center).buffer(o.radius, quad_segs=64)
    return shapely.Polygon(o.polygon, o.holes)


def _min_distance(scene, n):
    motion = interpolate_poses(scene.motion.poses, scene.motion.times, scene.motion.scheme).motion
    a, b = motion.t_range
    poses = motion.poses(np.linspace(a, b, n))
    if scene.body.kind == "circle":  # exact: centre distance minus radius (0 when inside)
        centre = dataclasses.replace(scene.body, radius=0.0)
        c, s = np.cos(poses[:, 2]), np.sin(poses[:, 2])
        cx = poses[:, 0] + c * centre.center[0] - s * centre.center[1]
        cy = poses[:, 1] + s * centre.center[0] + c * centre.center[1]
        pts = shapely.points(cx, cy)
        return min(float(np.maximum(shapely.distance(pts, _obstacle(o)) - scene.body.radius,
                                    0.0).min()) for o in scene.obstacles)
    placed = _placed(scene.body, poses)
    return min(float(shapely.distance(placed, _obstacle(o)).min()) for o in scene.obstacles)


@pytest.mark.parametrize("path", BUNDLED, ids=[p.stem for p in BUNDLED])
def test_bundled_expectation_agrees_with_dense_sampling(path):
    """Dense sampling (20001 poses) is an oracle for collisions; for free scenes it gives the
    necessary condition of a positive sampled clearance (near-contact: about 2e-3)."""
    scene = load_scene(path)
    d = _min_distance(scene, 20001)
    if scene.check.expect == "collision":
        assert d == 0.0
    else:
        assert d > 1e-3


def test_thin_wall_is_missed_by_1000_samples():
    scene = load_scene(SCENES / "thin_wall.toml")
    assert _min_distance(scene, 1000) > 0 and _min_distance(scene, 1001) > 0
    assert _min_distance(scene, 20001) == 0.0


def test_nonconvex_body_hull_would_collide():
    scene = load_scene(SCENES / "nonconvex_body.toml")
    motion = interpolate_poses(scene.motion.poses).motion
    poses = motion.poses(np.linspace(0, 1, 2001))
    hull = dataclasses.replace(
        scene.body, polygon=shapely.get_coordinates(
            shapely.convex_hull(shapely.Polygon(scene.body.polygon)))[:-1])
    assert shapely.intersects(_placed(hull, poses), _obstacle(scene.obstacles[0])).all()


# ---------------------------------------------------------------------------------------------
# semantics


def test_all_problems_collected(tmp_path):
    doc = json.loads(json.dumps(BASE))
    doc["format"] = "ratmotion-scene/9"
    doc["body"]["polygon"][1] = [math.nan, 0.0]
    doc["obstacles"][1]["circle"]["radius"] = -1.0
    doc["motion"]["times"] = [0.0, 1.0, 0.5]
    doc["check"]["tolerance"] = 2.0
    doc["plan"]["seed"] = "one"
    doc["extra"] = 1
    problems = _problems(doc, tmp_path / "s.toml")
    fields = [p.split(": ")[1] for p in problems]
    assert fields == ["extra", "format", "body.polygon[1][0]", "obstacles[1].circle.radius",
                      "motion.times[2]", "check.tolerance", "plan.seed"]
    assert all(p.startswith(f"{tmp_path / 's.toml'}: ") for p in problems)


def test_json_and_toml_load_equal(tmp_path):
    for src in BUNDLED:
        doc = tomllib.loads(src.read_text())
        j = _write(tmp_path, src.stem + ".json", json.dumps(doc))
        a, b = load_scene(src), load_scene(j)
        assert dataclasses.replace(b, path=a.path) == a
        assert b != a  # the paths differ


def test_json_nan_and_nested_duplicates(tmp_path):
    doc = json.dumps(BASE).replace("0.5, 0.5, 0.0", "NaN, 0.5, 0.0", 1)
    (line,) = _problems(_write(tmp_path, "nan.json", doc))
    assert "motion.poses[0][0]: not finite (nan)" in line
    text = '{"format": "ratmotion-scene/1",\n"body": {"circle": {"center": [0, 0],\n' \
           '"radius": 1, "radius": 2}}}'
    (line,) = _problems(_write(tmp_path, "dup.json", text))
    assert "duplicate key 'radius' (at line 3)" in line


def test_toml_syntax_error_names_the_line(tmp_path):
    text = f'format = "{FORMAT}"\nname = "x"\n[body]\npolygon = [[0, 0], [1, 0]] x\n'
    (line,) = _problems(_write(tmp_path, "bad.toml", text))
    assert "invalid TOML" in line and "line 4" in line


def test_missing_file_and_directory(tmp_path):
    assert _problems(tmp_path / "nope.toml") == (f"{tmp_path / 'nope.toml'}: no such file",)
    (line,) = _problems(tmp_path)
    assert "is a directory" in line


def test_special_and_oversized_files(tmp_path, monkeypatch):
    import ratmotion.planning.scene.loader as scene_module

    if Path("/dev/null").exists():
        assert _problems(Path("/dev/null")) == ("/dev/null: not a regular file",)
    path = _write(tmp_path, "big.toml", f'format = "{FORMAT}"\n' + "# padding\n" * 100)
    monkeypatch.setattr(scene_module, "MAX_FILE_BYTES", 100)
    (line,) = _problems(path)
    assert "too large for a scene file" in line


def test_motion_file_relative_to_scene(tmp_path, monkeypatch):
    motion = interpolate_poses([[0.5, 0.5, 0.0], [5.0, 3.0, 0.8], [9.5, 0.5, 1.6]]).motion
    (tmp_path / "motions").mkdir()
    write_motion(motion, tmp_path / "motions" / "m.json")
    doc = dict(BASE, motion={"file": "../motions/m.json"})
    scene_path = _write(tmp_path, "scenes/s.toml", "")
    import tomli_w
    scene_path.write_text(tomli_w.dumps(doc))
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    monkeypatch.chdir(elsewhere)  # resolution must not depend on the working directory
    scene = load_scene(scene_path)
    assert scene.motion.file == (tmp_path / "motions" / "m.json").resolve()
    assert scene.motion.file.is_absolute()
    assert scene.motion.poses is None and scene.motion.times is None
    # the same relative path next to the wrong folder is reported
    (line,) = _problems(_write(tmp_path, "other/deeper/s.toml", scene_path.read_text()))
    assert "motion.file: file '../motions/m.json' does not exist" in line
    # written back elsewhere, the file reference is rewritten relative to the new place
    out = tmp_path / "copy" / "c.toml"
    out.parent.mkdir()
    dump_scene(scene, out)
    assert load_scene(out).motion.file == scene.motion.file


def test_motion_file_checked_for_content(tmp_path):
    _write(tmp_path, "m.json", json.dumps({"space": "planar", "degree": 1, "knots": [0, 0, 1, 1],
                                           "control": [[[1, 0, 0], [0, 1, 0], [0, 0, 1]]]}))
    doc = dict(BASE, motion={"file": "m.json"})
    (line,) = _problems(doc, tmp_path / "s.toml")
    assert line.startswith(f"{tmp_path / 's.toml'}: motion.file: m.json: knots")


def test_defaults_and_read_only(tmp_path):
    doc = {k: v for k, v in BASE.items() if k not in ("check", "workspace")}
    doc.pop("name")
    doc["motion"] = {"poses": BASE["motion"]["poses"]}
    scene = parse_scene(doc, tmp_path / "my scene!.toml")
    assert scene.name == "my_scene_"
    assert scene.check == CheckSection() and scene.check.tolerance == 1e-3
    assert scene.bounds is None and scene.motion.times is None and scene.motion.scheme == "auto"
    plan = scene.plan
    assert (plan.planner, plan.time_limit, plan.seed, plan.planner_iterations, plan.range,
            plan.simplify, plan.margin, plan.max_keyframes, plan.max_iterations) == (
        "RRTConnect", 10.0, 0, None, None, True, None, 100, 20)
    for arr in (scene.body.polygon, scene.motion.poses, plan.start, plan.goal, plan.via,
                scene.obstacles[1].center):
        with pytest.raises(ValueError):
            arr[0] = 1.0
    with pytest.raises(dataclasses.FrozenInstanceError):
        scene.name = "x"
    clone = pickle.loads(pickle.dumps(scene))
    assert clone == scene and not clone.body.polygon.flags.writeable


def test_require_messages(tmp_path):
    doc = {"format": FORMAT, "name": "n", "body": {"circle": {"center": [0, 0], "radius": 1}}}
    scene = parse_scene(doc, tmp_path / "s.toml")
    scene.require("body")
    with pytest.raises(SceneError) as info:
        scene.require("body", "motion", "obstacles", "plan")
    assert info.value.problems == (
        f"{tmp_path / 's.toml'}: motion: missing section",
        f"{tmp_path / 's.toml'}: obstacles: missing section (no [[obstacles]])",
        f"{tmp_path / 's.toml'}: plan: missing section",
        f"{tmp_path / 's.toml'}: workspace.bounds: missing section (needed by [plan])",
    )
    with pytest.raises(ValueError):
        scene.require("bodies")


def test_polygon_values_closing_point_and_area(tmp_path):
    ring = [[0.0, 0.0], [4.0, 0.0], [4.0, 3.0], [0.0, 3.0], [0.0, 0.0]]
    hole = [[1.0, 1.0], [2.0, 1.0], [2.0, 2.0]]
    doc = dict(BASE, body={"polygon": ring, "holes": [hole]})
    body = parse_scene(doc, tmp_path / "s.toml").body
    assert body.kind == "polygon" and body.polygon.shape == (4, 2)
    np.testing.assert_array_equal(body.polygon, ring[:4])
    # shoelace area of the shell minus the hole's (independent of shapely)
    assert body.to_shapely().area == pytest.approx(12.0 - 0.5, abs=1e-15)


def test_outside_bounds_warns_lines(tmp_path):
    doc = dict(BASE, motion={"poses": [[0.5, 0.5, 0.0], [11.0, 3.0, 0.0], [9.5, -1.0, 1.6]]})
    scene = parse_scene(doc, tmp_path / "s.toml")
    assert outside_bounds(scene) == (
        f"{tmp_path / 's.toml'}: motion.poses[1]: position (11, 3) outside workspace.bounds",
        f"{tmp_path / 's.toml'}: motion.poses[2]: position (9.5, -1) outside workspace.bounds",
    )


def test_coordinate_limit_is_inclusive(tmp_path):
    doc = dict(BASE, motion={"poses": [[0.0, 0.0, 0.0], [COORD_LIMIT, -COORD_LIMIT, 0.0]]})
    parse_scene(doc, tmp_path / "s.toml")
    doc["motion"]["poses"][1][0] = np.nextafter(COORD_LIMIT, np.inf)
    (line,) = _problems(doc, tmp_path / "s.toml")
    assert "motion.poses[1][0]" in line and "exceeds the limit" in line


# ---------------------------------------------------------------------------------------------
# spatial scenes


def _spatial_doc(tmp_path: Path) -> dict:
    import trimesh

    (tmp_path / "meshes").mkdir(exist_ok=True)
    trimesh.creation.box(extents=(1, 1, 1)).export(tmp_path / "meshes" / "cube.stl")
    trimesh.creation.icosphere(1).export(tmp_path / "meshes" / "ball.obj")
    return {
        "format": FORMAT, "name": "s3", "space": "spatial",
        "workspace": {"bounds": [[0, 0, 0], [10, 10, 10]]},
        "body": {"mesh": "meshes/cube.stl"},
        "obstacles": [
            {"box": [1, 2, 3], "pose": [5, 5, 5, 0, 0, 0.7071067811865476, 0.7071067811865476]},
            {"sphere": 0.5},
            {"cylinder": {"radius": 0.2, "height": 2.0}, "pose": [1, 1, 1, 0, 0, 0, 1]},
            {"capsule": {"radius": 0.2, "height": 1.0}},
            {"mesh": "meshes/ball.obj", "pose": [8, 8, 8, 1, 0, 0, 0]},
        ],
        "motion": {"poses": [[1, 1, 1, 0, 0, 0, 1], [9, 9, 9, 0, 0, 1, 0]]},
        "plan": {"start": [1, 1, 1, 0, 0, 0, 1], "goal": [9, 9, 9, 0, 0, 0, 1],
                 "via": [[5, 5, 1, 0, 0, 0, 1]]},
    }


def test_spatial_scene_values(tmp_path):
    doc = _spatial_doc(tmp_path)
    path = _write(tmp_path, "s3.toml", "")
    import tomli_w
    path.write_text(tomli_w.dumps(doc))
    scene = load_scene(path)
    assert scene.space == "spatial" and scene.dim == 3 and scene.bounds.shape == (2, 3)
    assert scene.body.kind == "mesh" and scene.body.mesh_path == tmp_path / "meshes" / "cube.stl"
    kinds = [o.kind for o in scene.obstacles]
    assert kinds == ["box", "sphere", "cylinder", "capsule", "mesh"]
    np.testing.assert_array_equal(scene.obstacles[0].box, [1, 2, 3])
    np.testing.assert_array_equal(scene.obstacles[1].pose, [0, 0, 0, 0, 0, 0, 1])  # identity
    assert scene.obstacles[1].radius == 0.5
    assert (scene.obstacles[3].radius, scene.obstacles[3].height) == (0.2, 1.0)
    assert scene.motion.poses.shape == (2, 7) and scene.plan.via.shape == (1, 7)
    assert parse_scene(scene_to_dict(scene), path) == scene
    out = tmp_path / "again.json"
    dump_scene(scene, out)
    assert dataclasses.replace(load_scene(out), path=path) == scene


def test_quaternion_normalized_with_warning(tmp_path):
    doc = _spatial_doc(tmp_path)
    doc["motion"]["poses"][1] = [9, 9, 9, 0, 0, 0, 1 + 5e-7]
    with pytest.warns(SceneWarning, match=r"motion.poses\[1\]: quaternion normalized"):
        scene = parse_scene(doc, tmp_path / "s.toml")
    assert np.linalg.norm(scene.motion.poses[1, 3:]) == pytest.approx(1.0, abs=1e-15)
    doc["motion"]["poses"][1] = [9, 9, 9, 0, 0, 0, 1 + 2e-6]
    (line,) = _problems(doc, tmp_path / "s.toml")
    assert "motion.poses[1]: not a unit quaternion" in line
    doc["motion"]["poses"][1] = [9, 9, 9, 0, 0, 0, 1]
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        parse_scene(doc, tmp_path / "s.toml")  # exactly unit: no warning


def test_spatial_repeated_orientation_up_to_sign(tmp_path):
    doc = _spatial_doc(tmp_path)
    doc["motion"]["poses"] = [[1, 1, 1, 0, 0, 0, 1], [1, 1, 1, 0, 0, 0, -1]]
    (line,) = _problems(doc, tmp_path / "s.toml")
    assert "all poses are equal" in line


def test_binary_stl_accepted_and_truncated_rejected(tmp_path):
    import trimesh

    doc = _spatial_doc(tmp_path)
    blob = trimesh.creation.box().export(file_type="stl")
    (tmp_path / "meshes" / "cube.stl").write_bytes(blob)
    parse_scene(doc, tmp_path / "s.toml")
    (tmp_path / "meshes" / "cube.stl").write_bytes(blob[:-7])
    (line,) = _problems(doc, tmp_path / "s.toml")
    assert "body.mesh: 'meshes/cube.stl': not a valid STL file" in line


# ---------------------------------------------------------------------------------------------
# fuzzing: only SceneError or success


KEYS = ["format", "name", "space", "workspace", "bounds", "body", "obstacles", "motion",
        "poses", "times", "scheme", "file", "check", "tolerance", "expect", "plan", "start",
        "goal", "via", "polygon", "holes", "circle", "center", "radius", "mesh", "box",
        "sphere", "cylinder", "capsule", "height", "pose", "seed", "margin", "x"]
SCALARS = st.one_of(
    st.none(), st.booleans(), st.sampled_from([10 ** 400, -10 ** 400, 2 ** 63, 10 ** 10]), st.integers(-5, 5),
    st.floats(allow_nan=True, allow_infinity=True), st.sampled_from(
        [FORMAT, "planar", "spatial", "auto", "free", "m.json", "", "\x00", "../x.stl"]),
    st.text(max_size=8))
VALUES = st.recursive(
    SCALARS,
    lambda inner: st.one_of(st.lists(inner, max_size=5),
                            st.dictionaries(st.sampled_from(KEYS), inner, max_size=5)),
    max_leaves=30)


def _only_scene_errors(call):
    try:
        result = call()
    except SceneError as error:
        assert error.problems and all(isinstance(p, str) and "\n" not in p
                                      for p in error.problems)
        return None
    assert isinstance(result, Scene)
    return result


FUZZ = settings(max_examples=60, deadline=None,
                suppress_health_check=[HealthCheck.function_scoped_fixture,
                                       HealthCheck.too_slow])


@FUZZ
@given(st.dictionaries(st.sampled_from(KEYS), VALUES, max_size=8))
def test_fuzz_random_documents(tmp_path, doc):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", SceneWarning)
        _only_scene_errors(lambda: parse_scene(doc, tmp_path / "f.toml"))


def _paths(obj, prefix=()):
    yield prefix
    if isinstance(obj, dict):
        for k, v in obj.items():
            yield from _paths(v, prefix + (k,))
    elif isinstance(obj, list):
        for i, v in enumerate(obj):
            yield from _paths(v, prefix + (i,))


BASE_PATHS = list(_paths(BASE))[1:]


@FUZZ
@given(st.lists(st.tuples(st.sampled_from(BASE_PATHS), VALUES), min_size=1, max_size=3))
def test_fuzz_mutated_valid_scene(tmp_path, edits):
    doc = json.loads(json.dumps(BASE))
    for path, value in edits:
        target = doc
        try:
            for key in path[:-1]:
                target = target[key]
            target[path[-1]] = value
        except (KeyError, IndexError, TypeError):
            continue  # an earlier edit removed this path
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", SceneWarning)
        _only_scene_errors(lambda: parse_scene(doc, tmp_path / "f.toml"))


@FUZZ
@given(st.binary(max_size=300), st.sampled_from([".toml", ".json", ".scene"]))
def test_fuzz_random_bytes(tmp_path, blob, suffix):
    path = tmp_path / f"f{suffix}"
    path.write_bytes(blob)
    _only_scene_errors(lambda: load_scene(path))


@FUZZ
@given(st.one_of(st.binary(max_size=200), VALUES.map(lambda v: json.dumps(v).encode())))
def test_fuzz_motion_file_contents(tmp_path, blob):
    (tmp_path / "m.json").write_bytes(blob)
    doc = dict(BASE, motion={"file": "m.json"})
    _only_scene_errors(lambda: parse_scene(doc, tmp_path / "s.toml"))


@FUZZ
@given(st.integers(0, 10 ** 6), st.sampled_from(sorted(SCENES.glob("*.toml"))))
def test_fuzz_truncated_and_corrupted_bundled_text(tmp_path, seed, src):
    rng = np.random.default_rng(seed)
    text = src.read_bytes()
    cut = int(rng.integers(0, len(text)))
    blob = bytearray(text[:cut] if seed % 2 else text)
    for _ in range(int(rng.integers(0, 4))):
        if blob:
            blob[int(rng.integers(0, len(blob)))] = int(rng.integers(0, 256))
    path = tmp_path / ("f.json" if seed % 3 == 0 else "f.toml")
    path.write_bytes(bytes(blob))
    _only_scene_errors(lambda: load_scene(path))


@settings(max_examples=30, deadline=None)
@given(st.integers(3, 12), st.floats(1e-3, 1e3), st.floats(-1e3, 1e3), st.floats(-1e3, 1e3),
       st.floats(0, 2 * math.pi))
def test_valid_regular_polygons_load_exactly(n, r, cx, cy, phase):
    a = phase + 2 * math.pi * np.arange(n) / n
    ring = np.column_stack([cx + r * np.cos(a), cy + r * np.sin(a)])
    doc = dict(BASE, body={"polygon": ring.tolist()})
    body = parse_scene(doc, Path("p.toml")).body
    np.testing.assert_array_equal(body.polygon, ring)
    area = 0.5 * n * r * r * math.sin(2 * math.pi / n)  # closed form
    assert shapely.area(body.to_shapely()) == pytest.approx(area, rel=1e-9)


def test_plan_section_defaults_match_dataclass():
    fields = {f.name: f.default for f in dataclasses.fields(PlanSection)
              if f.default is not dataclasses.MISSING}
    assert fields == {"planner": "RRTConnect", "time_limit": 10.0, "seed": 0,
                      "planner_iterations": None, "range": None, "simplify": True,
                      "margin": None, "max_keyframes": 100, "max_iterations": 20,
                      "scheme": "best", "max_speed": None, "max_acceleration": None,
                      "max_angular_speed": None, "max_angular_acceleration": None,
                      "timing": "uniform"}
