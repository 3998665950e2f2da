"""The ``check`` and ``sweep`` commands: JSON fields, exit codes, errors, pictures."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
import pytest
import shapely
from shapely import affinity

from ratmotion.cli import check as cmd_check
from ratmotion.cli import sweep as cmd_sweep

BODY = "[body]\npolygon = [[-0.3, -0.2], [0.3, -0.2], [0.3, 0.2], [-0.3, 0.2]]\n"
MOTION = '[motion]\nposes = [[0.5, 0.5, 0.0], [5.0, 3.0, 0.8], [9.5, 0.5, 1.6]]\nscheme = "auto"\n'
WALL = "[[obstacles]]\npolygon = [[3.0, 1.2], [3.5, 1.2], [3.5, 3.0], [3.0, 3.0]]\n"
DOT = "[[obstacles]]\ncircle = { center = [7.0, 0.9], radius = 0.2 }\n"
HEAD = 'format = "ratmotion-scene/1"\nname = "{name}"\nspace = "planar"\n'


def scene(tmp_path, name, *sections):
    p = tmp_path / f"{name}.toml"
    p.write_text(HEAD.format(name=name) + "".join(sections))
    return str(p)


def run(argv):
    parser = argparse.ArgumentParser()
    sub = parser.add_subparsers()
    cmd_check.add_parser(sub)
    cmd_sweep.add_parser(sub)
    args = parser.parse_args(argv)
    return args.run(args)


def run_json(capsys, argv):
    code = run(argv + ["--json"])
    out, err = capsys.readouterr()
    return code, json.loads(out), err


CHECK_FIELDS = {"scene", "name", "verdict", "t_free", "t_hit", "obstacle", "min_distance",
                "interpolation", "motion", "stats", "seconds", "seconds_total"}


def test_check_collision_json(tmp_path, capsys):
    path = scene(tmp_path, "gap", BODY, DOT, WALL, MOTION)
    code, out, _ = run_json(capsys, ["check", path])
    assert code == 1
    assert set(out) == CHECK_FIELDS
    assert out["scene"] == path and out["name"] == "gap" and out["verdict"] == "collision"
    assert out["obstacle"] == 1  # the wall is the second [[obstacles]] entry
    assert out["t_free"] <= out["t_hit"] and out["t_hit"] - out["t_free"] <= 1e-3
    assert out["min_distance"] == 0.0
    assert set(out["stats"]) == {"hull_tests", "subdivisions", "max_depth"}
    assert set(out["interpolation"]) == {"scheme", "requested", "inserted", "fallback_reason"}
    assert out["motion"]["space"] == "planar"
    assert 0 < out["seconds"] <= out["seconds_total"]
    # the witness is real: rebuild the motion from its JSON form and place the body
    from ratmotion.motions.motion_json import motion_from_json

    m = motion_from_json(out["motion"])
    M = m.matrices(np.array([out["t_hit"]]))[0]
    body = shapely.Polygon([[-0.3, -0.2], [0.3, -0.2], [0.3, 0.2], [-0.3, 0.2]])
    placed = affinity.affine_transform(body, [M[1, 1], M[1, 2], M[2, 1], M[2, 2], M[1, 0], M[2, 0]])
    assert placed.distance(shapely.box(3.0, 1.2, 3.5, 3.0)) <= 1e-9


def test_check_free_and_clearance(tmp_path, capsys):
    path = scene(tmp_path, "free", BODY, DOT, MOTION)
    code, out, _ = run_json(capsys, ["check", path])
    assert code == 0 and out["verdict"] == "free"
    assert out["t_free"] == 1.0 and out["t_hit"] is None and out["obstacle"] is None
    md = out["min_distance"]
    assert md > 0
    # asking for more clearance than the motion has must not be certified free
    code, out2, _ = run_json(capsys, ["check", path, "--clearance", "1.0"])
    assert code == 1 and out2["verdict"] == "collision" and out2["obstacle"] == 0
    code, out3, _ = run_json(capsys, ["check", path, "--clearance", str(md / 2)])
    assert code == 0 and out3["min_distance"] >= md / 2


def test_check_clearance_gap_refines_the_bound(tmp_path, capsys):
    """--clearance-gap: the same verdict, a bound never looser, within the gap of the distance
    sampled at 4001 poses (minus the distance a body point moves between samples), and never
    above that sampled distance."""
    from ratmotion.geometry.figures import ObstacleSet, PlanarShape, place_shape
    from ratmotion.motions.motion_json import motion_from_json

    path = scene(tmp_path, "free", BODY, DOT, MOTION)
    code, plain, _ = run_json(capsys, ["check", path])
    code2, fine, _ = run_json(capsys, ["check", path, "--clearance-gap", "0.01"])
    assert code == code2 == 0 and set(fine) == CHECK_FIELDS
    motion = motion_from_json(fine["motion"])
    t = np.linspace(*motion.t_range, 4001)
    placed, _ = place_shape(PlanarShape.from_polygon([[-0.3, -0.2], [0.3, -0.2], [0.3, 0.2], [-0.3, 0.2]]),
                            motion.matrices(t))
    dot = ObstacleSet.from_shapes([PlanarShape.from_circle([7.0, 0.9], 0.2)])
    d = shapely.distance(placed, dot.cores[0]) - 0.2
    corners = np.array([[-0.3, -0.2], [0.3, -0.2], [0.3, 0.2], [-0.3, 0.2]])
    M = motion.matrices(t)
    pts = M[:, None, 1:, 0] + np.einsum("tij,mj->tmi", M[:, 1:, 1:], corners)
    step = float(np.linalg.norm(np.diff(pts, axis=0), axis=-1).max())
    assert fine["min_distance"] >= plain["min_distance"]
    assert fine["min_distance"] <= d.min() + 1e-12
    assert fine["min_distance"] >= 0.99 * (d.min() - step) - 1e-12
    assert run(["check", path, "--clearance-gap", "0"]) == 2
    assert "--clearance-gap" in capsys.readouterr().err


def test_check_undecided_exit_3(tmp_path, capsys):
    lo = float(np.nextafter(np.nextafter(0.2, 1.0), 1.0))
    ob = f"[[obstacles]]\npolygon = [[0.99, {lo!r}], [1.01, {lo!r}], [1.01, 0.5], [0.99, 0.5]]\n"
    mo = '[motion]\nposes = [[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [2.0, 0.0, 0.0]]\nscheme = "classical"\n'
    path = scene(tmp_path, "graze", BODY, ob, mo)
    code, out, _ = run_json(capsys, ["check", path])
    assert code == 3 and out["verdict"] == "undecided" and out["t_hit"] is None


def test_check_motion_file_has_no_interpolation(tmp_path, capsys):
    from ratmotion.motions.interpolate import interpolate_poses
    from ratmotion.motions.motion_json import write_motion

    m = interpolate_poses(np.array([[0.5, 0.5, 0.0], [5.0, 3.0, 0.8], [9.5, 0.5, 1.6]])).motion
    write_motion(m, tmp_path / "m.json")
    path = scene(tmp_path, "file", BODY, DOT, '[motion]\nfile = "m.json"\n')
    code, out, _ = run_json(capsys, ["check", path])
    assert code == 0 and out["interpolation"] is None


def test_check_human_output(tmp_path, capsys):
    path = scene(tmp_path, "gap", BODY, DOT, WALL, MOTION)
    assert run(["check", path]) == 1
    out = capsys.readouterr().out
    assert "collision" in out and "obstacle 1" in out


@pytest.mark.parametrize(
    "sections, needle",
    [
        ((BODY, DOT), "motion: missing section"),
        ((DOT, MOTION), "body: missing section"),
        ((BODY, MOTION, "[[obstacles]]\npolygon = [[0, 0], [1, 1], [1, 0], [0, 1]]\n"), "obstacles[0]"),
        ((BODY, MOTION, "[check]\ntolerence = 0.1\n"), "tolerance"),
        ((BODY, '[motion]\nposes = [[0.0, 0.0, 0.0]]\n'), "motion.poses"),
    ],
)
def test_invalid_scenes_exit_2_with_lines(tmp_path, capsys, sections, needle):
    path = scene(tmp_path, "bad", *sections)
    for cmd in ("check", "sweep"):
        code = run([cmd, path, "--json"])
        out, err = capsys.readouterr()
        assert code == 2
        doc = json.loads(out)
        assert set(doc) == {"scene", "errors"} and doc["scene"] == path
        assert any(needle in line for line in doc["errors"])
        assert err.splitlines() == doc["errors"]
        assert "Traceback" not in err


def test_bad_options_exit_2(tmp_path, capsys):
    path = scene(tmp_path, "gap", BODY, DOT, MOTION)
    assert run(["check", path, "--tolerance", "2"]) == 2
    assert "--tolerance" in capsys.readouterr().err
    assert run(["check", path, "--clearance", "-1"]) == 2
    assert run(["sweep", path, "--rel-gap", "0"]) == 2
    assert "--rel-gap" in capsys.readouterr().err


def test_bad_options_name_the_argument_in_the_library_and_the_option_on_the_command_line(
        tmp_path, capsys):
    from ratmotion.errors import InvalidInputError
    from ratmotion.planning.scene.loader import load_scene
    from ratmotion.planning.tasks.results import check_scene, sweep_scene

    path = scene(tmp_path, "gap", BODY, DOT, MOTION)
    sc = load_scene(path)
    spatial = load_scene(Path(__file__).resolve().parent.parent / "scenes" / "spatial_hollow.toml")
    cases = [  # (library call, its message, the command line, its stderr line)
        (lambda: check_scene(sc, tolerance=2.0), "tolerance: must satisfy 0 < T < 1, got 2.0",
         ["check", path, "--tolerance", "2"], f"{path}: --tolerance: must satisfy 0 < T < 1, got 2.0"),
        (lambda: check_scene(sc, clearance=-1.0), "clearance: must be finite and >= 0, got -1.0",
         ["check", path, "--clearance", "-1"], f"{path}: --clearance: must be finite and >= 0, got -1.0"),
        (lambda: check_scene(sc, clearance_gap=0.0), "clearance_gap: must satisfy 0 < G < 1, got 0.0",
         ["check", path, "--clearance-gap", "0"],
         f"{path}: --clearance-gap: must satisfy 0 < G < 1, got 0.0"),
        (lambda: check_scene(spatial, clearance_gap=0.1),
         f"clearance_gap: planar scenes only ({spatial.path} is spatial)", None, None),
        (lambda: sweep_scene(sc, rel_gap=0.0), "rel_gap: must satisfy 0 < G < 1, got 0.0",
         ["sweep", path, "--rel-gap", "0"], f"{path}: --rel-gap: must satisfy 0 < G < 1, got 0.0"),
    ]
    for call, message, argv, line in cases:
        with pytest.raises(InvalidInputError) as info:
            call()
        assert info.value.problems == (message,)
        if argv is not None:
            assert run(argv) == 2
            assert capsys.readouterr().err.splitlines() == [line]


def test_as_flags_rewrites_only_the_given_arguments():
    from ratmotion.cli.command import FLAGS, as_flags

    lines = ["rel_gap: bad", "tolerance: bad", "s.toml: rel_gap: from the file", "rel_gapx: other"]
    assert as_flags(lines, ["rel_gap"]) == ["--rel-gap: bad", "tolerance: bad",
                                            "s.toml: rel_gap: from the file", "rel_gapx: other"]
    assert as_flags(lines, []) == lines
    # every option is the argument's name with dashes
    assert all(flag == "--" + field.replace("_", "-") for field, flag in FLAGS.items())


def test_sweep_json_and_pictures(tmp_path, capsys):
    path = scene(tmp_path, "gap", BODY, DOT, WALL, MOTION)
    png, svg = tmp_path / "out" / "s.png", tmp_path / "s.svg"
    png.parent.mkdir()  # an output's folder must exist (no folders are created for a file)
    code, out, _ = run_json(capsys, ["sweep", path, "--rel-gap", "0.02", "--png", str(png), "--svg", str(svg)])
    assert code == 0
    assert set(out) == {"scene", "name", "measure", "lower", "upper", "gap", "regions", "seconds", "seconds_total"}
    assert out["measure"] == "area" and out["lower"] <= out["upper"] and out["gap"] <= 0.02
    lower = shapely.from_geojson(json.dumps(out["regions"]["lower"]))
    upper = shapely.from_geojson(json.dumps(out["regions"]["upper"]))
    # the bounds are the regions' areas less / plus their rounding margins (small against the gap)
    assert out["lower"] <= lower.area <= out["lower"] * (1 + 1e-3)
    assert out["upper"] * (1 - 1e-3) <= upper.area <= out["upper"]
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert b"<svg" in svg.read_bytes()[:2000]


def test_sweep_refinement_limit_exit_3(tmp_path, capsys, monkeypatch):
    import ratmotion.geometry.sweep as sweep

    real = sweep.swept_area
    monkeypatch.setattr(sweep, "swept_area", lambda *a, **k: real(*a, **{**k, "max_pieces": 2}))
    path = scene(tmp_path, "gap", BODY, MOTION)
    code, out, _ = run_json(capsys, ["sweep", path, "--rel-gap", "0.0001"])
    assert code == 3 and out["gap"] > 1e-4 and out["lower"] <= out["upper"]


def test_sweep_human_output(tmp_path, capsys):
    path = scene(tmp_path, "circ", "[body]\ncircle = { center = [0.0, 0.0], radius = 0.3 }\n", MOTION)
    assert run(["sweep", path]) == 0
    assert "swept area in [" in capsys.readouterr().out


def test_workspace_warning_goes_to_stderr(tmp_path, capsys):
    ws = "[workspace]\nbounds = [[0.0, 0.0], [6.0, 6.0]]\n"
    path = scene(tmp_path, "ws", ws, BODY, DOT, MOTION)
    code, out, err = run_json(capsys, ["check", path])
    assert code == 0 and "outside workspace.bounds" in err


@pytest.mark.parametrize("name", ["collision.toml", "spatial_hollow.toml"])
def test_check_human_output_matches_the_json(name, capsys):
    """Planar and spatial scenes print the same summary lines, with the numbers of the JSON
    result (the obstacle index and t_hit of a collision, the free prefix)."""
    from pathlib import Path

    path = str(Path(__file__).resolve().parents[1] / "scenes" / name)
    code, out, _ = run_json(capsys, ["check", path])
    assert run(["check", path]) == code == 1
    text = capsys.readouterr().out.splitlines()
    assert text[0].endswith(": collision")
    assert f"hits obstacle {out['obstacle']} at t = {out['t_hit']:.9g}" in text[1]
    assert f"certified free on [0, {out['t_free']:.9g}]" in text[1]


NEAR_WALL = "[[obstacles]]\npolygon = [[3.0, 1.0], [3.5, 1.0], [3.5, 3.0], [3.0, 3.0]]\n"
NEAR_MOTION = "[motion]\nposes = [[0.5, 0.5, 0.0], [3.25, 0.617, 0.0], [6.0, 0.5, 0.0]]\n"


def _dense_min_distance(motion_doc, n=20001):
    """True minimum distance of the BODY box to the NEAR_WALL box, by dense shapely sampling
    of the motion rebuilt from its JSON form (independent of the check)."""
    from ratmotion.motions.motion_json import motion_from_json

    m = motion_from_json(motion_doc)
    M = m.matrices(np.linspace(0.0, 1.0, n))
    body = np.array([[-0.3, -0.2], [0.3, -0.2], [0.3, 0.2], [-0.3, 0.2]])
    pts = np.einsum("tij,nj->tni", M[:, 1:, 1:], body) + M[:, None, 1:, 0]
    placed = shapely.polygons(pts)
    return float(shapely.distance(placed, shapely.box(3.0, 1.0, 3.5, 3.0)).min())


def test_check_clearance_not_met_is_not_a_contact(tmp_path, capsys):
    path = scene(tmp_path, "near", BODY, DOT, NEAR_WALL, NEAR_MOTION)
    code, out, _ = run_json(capsys, ["check", path, "--clearance", "0.2"])
    assert code == 1 and out["verdict"] == "collision" and out["obstacle"] == 1
    assert out["contact"] is False and out["clearance"] == 0.2
    true_min = _dense_min_distance(out["motion"])
    assert 0.17 < true_min < 0.2
    lo, hi = out["distance_bounds"]
    assert lo <= true_min + 1e-12 and hi >= true_min - 1e-12 and hi - lo < 0.01 * true_min
    assert run(["check", path, "--clearance", "0.2"]) == 1
    text = capsys.readouterr().out.splitlines()
    assert text[0] == "scene near: collision (clearance not met, no contact)"
    assert (f"within the clearance 0.2 of obstacle 1 at t = {out['t_hit']:.9g} (not a contact)"
            in text[1])
    assert f"true minimum distance in [{lo:.6g}, {hi:.6g}]" in text[2] and "lower bound" in text[2]
    # a clearance the motion has: free, with the same bracket
    code, out2, _ = run_json(capsys, ["check", path, "--clearance", "0.1"])
    assert code == 0 and out2["contact"] is None
    assert out2["min_distance"] <= true_min + 1e-12 and out2["distance_bounds"][1] >= true_min - 1e-12


def test_check_clearance_with_a_real_contact(tmp_path, capsys):
    path = scene(tmp_path, "hit", BODY, DOT, WALL, MOTION)
    code, out, _ = run_json(capsys, ["check", path, "--clearance", "0.05"])
    assert code == 1 and out["contact"] is True and out["distance_bounds"] == [0.0, 0.0]
    assert out["contact_obstacle"] == 1
    assert run(["check", path, "--clearance", "0.05"]) == 1
    text = capsys.readouterr().out.splitlines()
    assert text[0] == "scene hit: collision" and "hits obstacle 1" in text[1]
    assert "a contact: true minimum distance 0" in text[2]
