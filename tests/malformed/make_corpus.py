"""Regenerate the malformed-scene corpus in this folder (``python make_corpus.py``).

Each case is a scene file with exactly one problem and the substring its one error line must
contain; the manifest ``EXPECTED.tsv`` lists ``file<TAB>substring`` (not a ``.toml`` file, so
that a batch over this folder does not take it for a scene).  ``tests/test_scene.py`` checks
every entry.
"""

from __future__ import annotations

import json
import os
import shutil
from pathlib import Path

HERE = Path(__file__).resolve().parent

HEAD = 'format = "ratmotion-scene/1"\nname = "bad"\nspace = "planar"\n'
BOUNDS = '[workspace]\nbounds = [[0.0, 0.0], [10.0, 6.0]]\n'
BODY = '[body]\npolygon = [[-0.3, -0.2], [0.3, -0.2], [0.3, 0.2], [-0.3, 0.2]]\n'
OBST = '[[obstacles]]\npolygon = [[3.0, 1.2], [3.5, 1.2], [3.5, 3.0], [3.0, 3.0]]\n'
MOTION = '[motion]\nposes = [[0.5, 0.5, 0.0], [5.0, 3.0, 0.8], [9.5, 0.5, 1.6]]\n'
PLAN = '[plan]\nstart = [1.0, 1.0, 0.0]\ngoal = [9.0, 5.0, 1.0]\n'


def planar(*, head=HEAD, bounds=BOUNDS, body=BODY, obst=OBST, motion=MOTION, extra=""):
    return "\n".join(s for s in (head, bounds, body, obst, motion, extra) if s)


SHEAD = 'format = "ratmotion-scene/1"\nname = "bad3d"\nspace = "spatial"\n'
SBOUNDS = '[workspace]\nbounds = [[0.0, 0.0, 0.0], [10.0, 10.0, 10.0]]\n'
SBODY = '[body]\nbox = [0.5, 0.4, 0.3]\n'
SOBST = '[[obstacles]]\nsphere = 1.0\npose = [5.0, 5.0, 5.0, 0.0, 0.0, 0.0, 1.0]\n'
SMOTION = ('[motion]\nposes = [[1.0, 1.0, 1.0, 0.0, 0.0, 0.0, 1.0], '
           '[9.0, 9.0, 9.0, 0.0, 0.0, 0.0, 1.0]]\n')


def spatial(*, body=SBODY, obst=SOBST, motion=SMOTION, bounds=SBOUNDS, extra=""):
    return "\n".join(s for s in (SHEAD, bounds, body, obst, motion, extra) if s)


def motion_json(doc) -> str:
    return json.dumps(doc)


GOOD_JSON = {
    "format": "ratmotion-scene/1", "name": "bad", "space": "planar",
    "body": {"polygon": [[-0.3, -0.2], [0.3, -0.2], [0.3, 0.2], [-0.3, 0.2]]},
    "obstacles": [{"circle": {"center": [7.0, 0.9], "radius": 0.2}}],
    "motion": {"poses": [[0.5, 0.5, 0.0], [5.0, 3.0, 0.8]]},
}

# (file name, content (str | bytes | None for a directory), substring of the error line)
CASES: list[tuple[str, object, str]] = [
    # --- the whole file
    ("empty.toml", "", "empty file"),
    ("whitespace_only.toml", "  \n\t\n", "empty file"),
    ("binary_garbage.toml", bytes(range(256)) * 4, "not UTF-8"),
    ("binary_nul.toml", "format = \"ratmotion-scene/1\"\n\x00\x00\x00\n", "invalid TOML"),
    ("toml_unclosed_array.toml", HEAD + "[body]\npolygon = [[0, 0], [1, 0], [1, 1]\n",
     "invalid TOML"),
    ("toml_duplicate_key.toml", HEAD + 'name = "again"\n', "invalid TOML: Cannot overwrite"),
    ("toml_duplicate_table.toml", planar(extra=BODY), "invalid TOML"),
    ("toml_bad_string.toml", 'format = "ratmotion-scene/1\nname = "x"\n', "line 1"),
    ("json_trailing_comma.json", '{"format": "ratmotion-scene/1", "name": "x",}',
     "invalid JSON: Expecting property name"),
    ("json_duplicate_key.json",
     '{"format": "ratmotion-scene/1",\n "name": "a",\n "name": "b"}', "duplicate key 'name'"),
    ("json_top_level_array.json", "[1, 2, 3]", "expected a table (an object) at the top level"),
    ("json_truncated.json", '{"format": "ratmotion-scene/1", "body": {"polygon": [[0, 0]',
     "invalid JSON"),
    ("directory.toml", None, "is a directory"),
    ("json_deeply_nested.json", "[" * 5000 + "]" * 5000, "invalid JSON: nested too deeply"),
    ("toml_deeply_nested.toml", "format = " + "[" * 5000 + "]" * 5000,
     "invalid TOML: nested too deeply"),
    ("toml_integer_too_long.toml", HEAD + "[check]\ntolerance = 1" + "0" * 5000 + "\n",
     "invalid TOML: Exceeds the limit (4300 digits)"),
    ("utf16.toml", planar().encode("utf-16"), "not UTF-8 text (byte 0xff at offset 0)"),
    # --- top level
    ("missing_format.toml", planar(head='name = "bad"\nspace = "planar"\n'), "format: missing"),
    ("wrong_format.toml", planar(head=HEAD.replace("scene/1", "scene/2")),
     "format: unsupported 'ratmotion-scene/2'"),
    ("format_not_string.toml", planar(head=HEAD.replace('"ratmotion-scene/1"', "1")),
     "format: expected a string, got integer 1"),
    ("unknown_space.toml", planar(head=HEAD.replace('"planar"', '"planer"')),
     "space: unknown value 'planer'"),
    ("unknown_top_key.toml", planar(obst=OBST.replace("[[obstacles]]", "[[obstacle]]")),
     "obstacle: unknown key (did you mean 'obstacles'?)"),
    ("name_not_string.toml", planar(head=HEAD.replace('"bad"', "42")), "name: expected a string"),
    ("name_path_traversal.toml", planar(head=HEAD.replace('"bad"', '"../../etc"')),
     "name: '../../etc' is not a valid name"),
    ("body_not_table.toml", planar(body='body = "square"\n').replace(
        'body = "square"\n', "").replace('space = "planar"\n', 'space = "planar"\nbody = "sq"\n'),
     "body: expected a table, got string 'sq'"),
    ("obstacles_not_array.toml", planar(obst=OBST.replace("[[obstacles]]", "[obstacles]")),
     "obstacles: expected an array of tables"),
    # --- workspace
    ("bounds_min_ge_max.toml", planar(bounds=BOUNDS.replace("[10.0, 6.0]", "[10.0, -1.0]")),
     "workspace.bounds: min must be < max"),
    ("bounds_flat.toml", planar(bounds="[workspace]\nbounds = [0.0, 0.0, 10.0, 6.0]\n"),
     "workspace.bounds: expected [[min 2 numbers], [max 2 numbers]]"),
    ("bounds_inf.toml", planar(bounds=BOUNDS.replace("10.0", "inf")),
     "workspace.bounds[1][0]: not finite (inf)"),
    ("workspace_unknown_key.toml", planar(bounds=BOUNDS + "bound = 1.0\n"),
     "workspace.bound: unknown key (did you mean 'bounds'?)"),
    # --- planar shapes
    ("polygon_self_intersecting.toml",
     planar(body="[body]\npolygon = [[0.0, 0.0], [1.0, 1.0], [1.0, 0.0], [0.0, 1.0]]\n"),
     "body.polygon: invalid polygon: Self-intersection"),
    ("polygon_collinear.toml",
     planar(body="[body]\npolygon = [[0.0, 0.0], [1.0, 0.0], [2.0, 0.0]]\n"),
     "body.polygon: invalid polygon"),
    ("polygon_empty.toml", planar(body="[body]\npolygon = []\n"),
     "body.polygon: a polygon ring needs at least 3 distinct points, got 0"),
    ("polygon_two_points.toml", planar(body="[body]\npolygon = [[0.0, 0.0], [1.0, 0.0]]\n"),
     "at least 3 distinct points, got 2"),
    ("polygon_nan.toml", planar(obst=OBST.replace("[3.5, 1.2]", "[nan, 1.2]")),
     "obstacles[0].polygon[1][0]: not finite (nan)"),
    ("polygon_huge.toml", planar(obst=OBST.replace("[3.5, 3.0]", "[3.5e12, 3.0]")),
     "obstacles[0].polygon[2][0]: 3.5e+12 exceeds the limit"),
    ("polygon_huge_integer.toml",
     planar(obst=OBST.replace("[3.5, 3.0]", "[3" + "0" * 400 + ", 3.0]")),
     "obstacles[0].polygon[2][0]: ~1e400 exceeds the limit"),
    ("polygon_tiny.toml",
     planar(body="[body]\npolygon = [[0.0, 0.0], [1e-12, 0.0], [1e-12, 1e-12]]\n"),
     "body.polygon: polygon area 5e-25 is too small"),
    ("polygon_point_3d.toml", planar(obst=OBST.replace("[3.0, 1.2]", "[3.0, 1.2, 0.0]")),
     "obstacles[0].polygon[0]: expected 2 numbers, got 3"),
    ("polygon_string_coord.toml", planar(obst=OBST.replace("[3.5, 1.2]", '[3.5, "1.2"]')),
     "obstacles[0].polygon[1][1]: expected a number, got string '1.2'"),
    ("polygon_bool_coord.toml", planar(obst=OBST.replace("[3.5, 1.2]", "[true, 1.2]")),
     "obstacles[0].polygon[1][0]: expected a number, got boolean True"),
    ("polygon_not_array.toml", planar(body='[body]\npolygon = "square"\n'),
     "body.polygon: expected an array of points"),
    ("hole_outside_shell.toml",
     planar(obst=OBST + "holes = [[[5.0, 5.0], [6.0, 5.0], [6.0, 6.0]]]\n"),
     "obstacles[0].polygon: invalid polygon: Hole lies outside shell"),
    ("polygon_and_circle.toml", planar(body=BODY + "circle = { center = [0.0, 0.0], radius = 1.0 }\n"),
     "body: give exactly one of polygon, circle (got polygon and circle)"),
    ("shape_missing.toml", planar(body="[body]\n"), "body: give exactly one of polygon, circle"),
    ("circle_zero_radius.toml",
     planar(obst="[[obstacles]]\ncircle = { center = [7.0, 0.9], radius = 0.0 }\n"),
     "obstacles[0].circle.radius: must be > 0"),
    ("circle_negative_radius.toml",
     planar(obst="[[obstacles]]\ncircle = { center = [7.0, 0.9], radius = -1 }\n"),
     "obstacles[0].circle.radius: must be > 0, got -1"),
    ("circle_tiny_radius.toml",
     planar(obst="[[obstacles]]\ncircle = { center = [7.0, 0.9], radius = 1e-12 }\n"),
     "obstacles[0].circle.radius: 1e-12 is below the smallest admissible size"),
    ("circle_missing_center.toml", planar(obst="[[obstacles]]\ncircle = { radius = 1.0 }\n"),
     "obstacles[0].circle.center: missing"),
    ("circle_unknown_key.toml",
     planar(obst="[[obstacles]]\ncircle = { center = [7.0, 0.9], radious = 1.0 }\n"),
     "obstacles[0].circle.radious: unknown key (did you mean 'radius'?)"),
    ("obstacle_unknown_key.toml", planar(obst=OBST + "colour = \"red\"\n"),
     "obstacles[0].colour: unknown key"),
    ("obstacle_typo_key.toml", planar(obst=OBST.replace("polygon", "polgon")),
     "obstacles[0].polgon: unknown key (did you mean 'polygon'?)"),
    ("planar_box.toml", planar(body="[body]\nbox = [1.0, 1.0, 1.0]\n"),
     "body.box: not a planar shape key"),
    ("holes_with_circle.toml",
     planar(body="[body]\ncircle = { center = [0.0, 0.0], radius = 1.0 }\n"
                 "holes = [[[0, 0], [0.1, 0], [0, 0.1]]]\n"),
     "body.holes: only a polygon may have holes"),
    # --- motion
    ("motion_one_pose.toml", planar(motion="[motion]\nposes = [[0.5, 0.5, 0.0]]\n"),
     "motion.poses: expected at least 2 poses, got 1"),
    ("motion_no_poses.toml", planar(motion="[motion]\nposes = []\n"),
     "motion.poses: expected at least 2 poses, got 0"),
    ("motion_pose_length.toml", planar(motion="[motion]\nposes = [[0.5, 0.5], [5.0, 3.0]]\n"),
     "motion.poses: expected poses of 3 numbers [x, y, phi] each, got 2 each"),
    ("motion_poses_and_file.toml", planar(motion=MOTION + 'file = "motion.json"\n'),
     "motion: give exactly one of poses, file (got both)"),
    ("motion_neither.toml", planar(motion='[motion]\nscheme = "auto"\n'),
     "motion: give exactly one of poses, file (got neither)"),
    ("motion_times_length.toml", planar(motion=MOTION + "times = [0.0, 1.0]\n"),
     "motion.times: expected 3 times (one per pose), got 2"),
    ("motion_times_decreasing.toml", planar(motion=MOTION + "times = [0.0, 0.7, 0.5]\n"),
     "motion.times[2]: times must be strictly increasing"),
    ("motion_times_repeated.toml", planar(motion=MOTION + "times = [0.0, 0.5, 0.5]\n"),
     "motion.times[2]: times must be strictly increasing"),
    ("motion_times_nan.toml", planar(motion=MOTION + "times = [0.0, nan, 1.0]\n"),
     "motion.times[1]: not finite (nan)"),
    ("motion_scheme_unknown.toml", planar(motion=MOTION + 'scheme = "quadratic"\n'),
     "motion.scheme: unknown value 'quadratic'"),
    ("motion_missing_file.toml", planar(motion='[motion]\nfile = "no_such_motion.json"\n'),
     "motion.file: file 'no_such_motion.json' does not exist"),
    ("motion_garbage_file.toml", planar(motion='[motion]\nfile = "data/garbage_motion.json"\n'),
     "motion.file: garbage_motion.json: invalid JSON"),
    ("motion_file_wrong_fields.toml",
     planar(motion='[motion]\nfile = "data/wrong_fields_motion.json"\n'),
     "motion.file: wrong_fields_motion.json: knots: missing field"),
    ("motion_file_is_directory.toml", planar(motion='[motion]\nfile = "data"\n'),
     "motion.file: 'data' is not a regular file"),
    ("motion_file_not_string.toml", planar(motion="[motion]\nfile = 3\n"),
     "motion.file: expected a string, got integer 3"),
    ("motion_repeated_pose.toml",
     planar(motion="[motion]\nposes = [[0.5, 0.5, 0.0], [5.0, 3.0, 0.8], [5.0, 3.0, 0.8], "
                   "[9.5, 0.5, 1.6]]\n"),
     "motion.poses[2]: repeats the previous pose motion.poses[1]"),
    ("motion_zero_length.toml",
     planar(motion="[motion]\nposes = [[0.5, 0.5, 0.0], [0.5, 0.5, 0.0]]\n"),
     "motion.poses: all poses are equal (a zero-length motion)"),
    ("motion_inf_phi.toml",
     planar(motion="[motion]\nposes = [[0.5, 0.5, 0.0], [5.0, 3.0, -inf]]\n"),
     "motion.poses[1][2]: not finite (-inf)"),
    ("motion_huge_pose.toml",
     planar(motion="[motion]\nposes = [[0.5, 0.5, 0.0], [5.0e10, 3.0, 0.0]]\n"),
     "motion.poses[1][0]: 5e+10 exceeds the limit"),
    ("motion_not_table.toml", planar(motion="").replace(
        'space = "planar"\n', 'space = "planar"\nmotion = [1, 2]\n'),
     "motion: expected a table, got an array"),
    # --- check
    ("check_tolerance_zero.toml", planar(extra="[check]\ntolerance = 0.0\n"),
     "check.tolerance: must be > 0"),
    ("check_tolerance_one.toml", planar(extra="[check]\ntolerance = 1\n"),
     "check.tolerance: must be < 1, got 1"),
    ("check_tolerance_string.toml", planar(extra='[check]\ntolerance = "1e-3"\n'),
     "check.tolerance: expected a number, got string '1e-3'"),
    ("check_expect_unknown.toml", planar(extra='[check]\nexpect = "safe"\n'),
     "check.expect: unknown value 'safe'"),
    ("check_unknown_key.toml", planar(extra="[check]\ntolerence = 0.01\n"),
     "check.tolerence: unknown key (did you mean 'tolerance'?)"),
    # --- plan
    ("plan_missing_goal.toml", planar(extra="[plan]\nstart = [1.0, 1.0, 0.0]\n"),
     "plan.goal: missing"),
    ("plan_start_length.toml", planar(extra=PLAN.replace("[1.0, 1.0, 0.0]", "[1.0, 1.0]")),
     "plan.start: expected 3 numbers [x, y, phi], got 2"),
    ("plan_time_limit_negative.toml", planar(extra=PLAN + "time_limit = -5\n"),
     "plan.time_limit: must be > 0, got -5"),
    ("plan_seed_float.toml", planar(extra=PLAN + "seed = 1.5\n"),
     "plan.seed: expected an integer, got float 1.5"),
    ("plan_seed_negative.toml", planar(extra=PLAN + "seed = -1\n"),
     "plan.seed: must be in [0, 4294967295], got -1"),
    ("plan_simplify_string.toml", planar(extra=PLAN + 'simplify = "yes"\n'),
     "plan.simplify: expected true or false, got string 'yes'"),
    ("plan_unknown_key.toml", planar(extra=PLAN + 'planer = "RRT"\n'),
     "plan.planer: unknown key (did you mean 'planner'?)"),
    ("plan_start_out_of_bounds.toml",
     planar(extra=PLAN.replace("[1.0, 1.0, 0.0]", "[-1.0, 1.0, 0.0]")),
     "plan.start: position (-1, 1) outside workspace.bounds"),
    ("plan_max_keyframes_one.toml", planar(extra=PLAN + "max_keyframes = 1\n"),
     "plan.max_keyframes: must be >= 2, got 1"),
    ("plan_start_equals_goal.toml",
     planar(extra="[plan]\nstart = [1.0, 1.0, 0.0]\ngoal = [1.0, 1.0, 0.0]\n"),
     "plan.goal: equals the previous pose plan.start"),
    ("plan_via_not_poses.toml", planar(extra=PLAN + "via = [1.0, 2.0, 3.0]\n"),
     "plan.via: expected an array of poses (each an array of 3 numbers [x, y, phi]), got an array of floats"),
    ("plan_planner_iterations_zero.toml", planar(extra=PLAN + "planner_iterations = 0\n"),
     "plan.planner_iterations: must be >= 1, got 0"),
    # --- spatial
    ("spatial_missing_mesh.toml", spatial(body='[body]\nmesh = "no_such_body.stl"\n'),
     "body.mesh: file 'no_such_body.stl' does not exist"),
    ("spatial_garbage_mesh.toml", spatial(body='[body]\nmesh = "data/garbage.stl"\n'),
     "body.mesh: 'data/garbage.stl': not a valid STL file"),
    ("spatial_empty_mesh.toml", spatial(obst='[[obstacles]]\nmesh = "data/empty.obj"\n'),
     "obstacles[0].mesh: 'data/empty.obj': mesh file is empty"),
    ("spatial_mesh_unknown_format.toml", spatial(body='[body]\nmesh = "data/garbage_motion.json"\n'),
     "unsupported mesh format '.json'"),
    ("spatial_quaternion_zero.toml",
     spatial(obst=SOBST.replace("0.0, 0.0, 0.0, 1.0]", "0.0, 0.0, 0.0, 0.0]")),
     "obstacles[0].pose: zero quaternion"),
    ("spatial_quaternion_not_unit.toml",
     spatial(motion=SMOTION.replace("[9.0, 9.0, 9.0, 0.0, 0.0, 0.0, 1.0]",
                                    "[9.0, 9.0, 9.0, 0.0, 0.0, 0.0, 2.0]")),
     "motion.poses[1]: not a unit quaternion (norm 2"),
    ("spatial_pose_length.toml",
     spatial(motion="[motion]\nposes = [[1.0, 1.0, 1.0, 0.0, 0.0, 1.0], "
                    "[9.0, 9.0, 9.0, 0.0, 0.0, 0.0, 1.0]]\n"),
     "motion.poses[0]: expected 7 numbers [x, y, z, qx, qy, qz, qw], got 6"),
    ("spatial_box_negative.toml", spatial(body="[body]\nbox = [0.5, -0.4, 0.3]\n"),
     "body.box[1]: side length must be >="),
    ("spatial_polygon.toml", spatial(body=BODY), "body.polygon: not a spatial shape key"),
    ("spatial_scheme_quartic.toml", spatial(motion=SMOTION + 'scheme = "quartic"\n'),
     "motion.scheme: spatial scenes take scheme 'auto' only"),
    ("spatial_bounds_2d.toml", spatial(bounds=BOUNDS),
     "workspace.bounds: expected corners of 3 numbers each, got 2 each"),
    ("spatial_sphere_zero.toml", spatial(body="[body]\nsphere = 0\n"),
     "body.sphere: must be > 0, got 0"),
    ("spatial_cylinder_missing_height.toml", spatial(body="[body]\ncylinder = { radius = 0.2 }\n"),
     "body.cylinder.height: missing"),
    ("spatial_capsule_not_table.toml", spatial(body="[body]\ncapsule = 0.5\n"),
     "body.capsule: expected a table, got float 0.5"),
    ("spatial_two_shapes.toml", spatial(body="[body]\nsphere = 0.5\nbox = [1.0, 1.0, 1.0]\n"),
     "body: give exactly one of mesh, box, sphere, cylinder, capsule (got box and sphere)"),
    ("spatial_planar_motion_file.toml", spatial(motion='[motion]\nfile = "data/planar_motion.json"\n'),
     "motion.file: planar_motion.json: a 'planar' motion does not fit a 'spatial' scene"),
]

DATA = {
    "garbage_motion.json": "this is not { a motion",
    "wrong_fields_motion.json": motion_json({"format": "ratmotion-motion/1", "degree": 2}),
    "planar_motion.json": motion_json({
        "format": "ratmotion-motion/1", "space": "planar", "degree": 1,
        "knots": [0.0, 0.0, 1.0, 1.0],
        "control": [[[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]],
                    [[1.0, 0.0, 0.0], [1.0, 1.0, 0.0], [0.0, 0.0, 1.0]]]}),
    "garbage.stl": "hello, I am not a mesh\n" * 3,
    "empty.obj": "",
}


def main() -> None:
    for old in HERE.iterdir():
        if old.name not in ("make_corpus.py", "__pycache__"):
            shutil.rmtree(old) if old.is_dir() else old.unlink()
    data = HERE / "data"
    data.mkdir()
    for name, text in DATA.items():
        (data / name).write_text(text, encoding="utf-8")
    lines = []
    for name, content, expected in CASES:
        path = HERE / name
        if content is None:
            path.mkdir()
            (path / "README").write_text("A directory named like a scene file.\n")
        elif isinstance(content, bytes):
            path.write_bytes(content)
        else:
            path.write_text(content, encoding="utf-8")
        assert "\t" not in expected and "\n" not in expected
        lines.append(f"{name}\t{expected}")
    (HERE / "EXPECTED.tsv").write_text(
        "# file<TAB>substring of its one error line (regenerate: python make_corpus.py)\n"
        + "\n".join(lines) + "\n", encoding="utf-8")
    print(f"{len(CASES)} cases written to {HERE}")


if __name__ == "__main__":
    os.chdir(HERE)
    main()
