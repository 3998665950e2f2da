"""Tests of ``ratmotion fourbar``: JSON keys and values against a known linkage, exit codes,
TOML and JSON files, validation messages (one line per problem, ``FILE: field: reason``)."""

from __future__ import annotations

import argparse
import json

import numpy as np
import pytest

from ratmotion.errors import InvalidInputError
from ratmotion.motions.fourbar import SphericalFourBar, representative_angles
from ratmotion.cli import fourbar as cmd_fourbar
from ratmotion.cli.fourbar import FourBarFileError, parse_fourbar

KEYS = {"dyads", "link_angles_deg", "type", "average_error_rad", "order_defect",
        "branch_defect", "free_inputs", "order", "residual", "seconds"}


def _main(argv):
    """Run the subcommand through an argparse tree holding only ``fourbar`` (the CLI's own
    dispatch is tested by the lead's test of cli.py; registration is checked below)."""
    p = argparse.ArgumentParser()
    sub = p.add_subparsers(dest="command")
    cmd_fourbar.add_parser(sub)
    args = p.parse_args(argv)
    return args.run(args)


def test_registered_in_cli():
    from ratmotion.cli import main as cli

    assert "fourbar" in cli.COMMANDS


def _ground_truth():
    a, b, c, g = np.radians([20.0, 70.0, 50.0, 75.0])  # crank-rocker
    lk = SphericalFourBar.from_link_angles(a, b, c, g, world=[0.1, 0.2, 0.3, 0.9], body=[0.3, -0.1, 0.2, 0.8])
    lp = lk.loops()[0]
    q = lk.loop_positions(lp, np.linspace(0.05, 0.45, 9))
    return lk, q


def _toml(q, extra=""):
    lines = ['format = "ratmotion-fourbar/1"']
    for i, x in enumerate(q):
        if i == 1:  # one displacement as an axis and an angle
            w = np.clip(x[3], -1, 1)
            ang = 2 * np.degrees(np.arccos(w))
            ax = x[:3] / np.linalg.norm(x[:3])
            lines += ["[[displacements]]", f"axis = [{', '.join(repr(float(v)) for v in ax)}]",
                      f"angle_deg = {float(ang)!r}"]
        else:
            lines += ["[[displacements]]", f"q = [{', '.join(repr(float(v)) for v in x)}]"]
    return "\n".join(lines) + "\n" + extra


def test_json_output_recovers_known_linkage(tmp_path, capsys):
    lk, q = _ground_truth()
    f = tmp_path / "fb.toml"
    f.write_text(_toml(q, "[synthesis]\nstarts = 10\nseed = 1\n"))
    png = tmp_path / "fb.png"
    assert _main(["fourbar", str(f), "--json", "--png", str(png)]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert set(doc) == KEYS
    assert doc["type"] == "crank-rocker"
    la = doc["link_angles_deg"]
    assert set(la) == {"driving", "coupler", "driven", "fixed"}
    want = np.degrees(representative_angles(*lk.link_angles)[0])
    assert np.allclose([la["driving"], la["coupler"], la["driven"], la["fixed"]], want, atol=1e-6)
    assert max(la["driving"], la["coupler"], la["fixed"]) <= 90.0
    assert doc["average_error_rad"] < 1e-8
    assert doc["order"] == list(range(9)) and doc["order_defect"] is False
    assert doc["branch_defect"] is False and doc["seconds"] > 0
    assert doc["free_inputs"] in (["driving"], ["driving", "driven"])  # the crank drives
    # the reported dyads satisfy eq. 16 at every displacement
    from scipy.spatial.transform import Rotation

    r = Rotation.from_quat(q).as_matrix()
    for d in doc["dyads"]:
        assert set(d) == {"fixed_pivot", "moving_pivot", "link_angle_deg"}
        res = (r @ np.array(d["moving_pivot"])) @ np.array(d["fixed_pivot"]) - np.cos(np.radians(d["link_angle_deg"]))
        assert np.max(np.abs(res)) < 1e-9
    assert doc["dyads"][0]["link_angle_deg"] == la["driving"]
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_json_file_and_resample_text_output(tmp_path, capsys):
    _, q = _ground_truth()
    f = tmp_path / "fb.json"
    f.write_text(json.dumps({"format": "ratmotion-fourbar/1",
                             "displacements": [{"q": list(map(float, x))} for x in q],
                             "synthesis": {"resample": 17, "starts": 8}}))
    assert _main(["fourbar", str(f)]) == 0
    out = capsys.readouterr().out
    assert "type: " in out and "average position error" in out and "order: " in out


def test_normal_residual_recovers_the_linkage_and_bad_values_are_named(tmp_path, capsys):
    lk, q = _ground_truth()
    f = tmp_path / "fb.toml"
    f.write_text(_toml(q, '[synthesis]\nstarts = 10\nseed = 1\nresidual = "normal"\n'))
    assert _main(["fourbar", str(f), "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["residual"] == "normal" and doc["average_error_rad"] < 1e-8
    la = doc["link_angles_deg"]
    want = np.degrees(representative_angles(*lk.link_angles)[0])
    assert np.allclose([la["driving"], la["coupler"], la["driven"], la["fixed"]], want, atol=1e-6)
    probs = _problems(_toml(q, '[synthesis]\nresidual = "geometric"\n'), tmp_path=tmp_path)
    assert any(p.startswith("FILE: synthesis.residual: expected \"algebraic\" or \"normal\"") for p in probs), probs


def test_exit_1_when_no_linkage(tmp_path, capsys):
    ang = np.linspace(0.0, 1.5, 7)  # rotations about one axis: every fixed pivot on the axis
    q = np.stack([np.zeros(7), np.zeros(7), np.sin(ang / 2), np.cos(ang / 2)], axis=1)
    f = tmp_path / "axis.toml"
    f.write_text(_toml(q, "[synthesis]\nstarts = 4\n"))
    assert _main(["fourbar", str(f), "--json"]) == 1
    doc = json.loads(capsys.readouterr().out)
    assert set(doc) == KEYS and doc["type"] is None and doc["dyads"] == []


def _problems(text, name="bad.toml", tmp_path=None):
    f = tmp_path / name
    f.write_text(text)
    with pytest.raises(FourBarFileError) as info:
        cmd_fourbar.load_fourbar_file(f)
    assert isinstance(info.value, InvalidInputError)
    return [p.replace(str(f), "FILE") for p in info.value.problems]


def test_validation_lists_every_problem(tmp_path, capsys):
    text = """format = "ratmotion-fourbar/2"
colour = "red"
[[displacements]]
q = [0.0, 0.0, 0.0]
[[displacements]]
q = [0.0, 0.0, 0.0, 2.0]
[[displacements]]
q = [0.0, 0.0, 0.0, 1.0]
axis = [0.0, 0.0, 1.0]
[[displacements]]
axis = [0.0, 0.0, 0.0]
angle_deg = 10.0
[[displacements]]
axis = [1.0, 0.0, 0.0]
[synthesis]
resample = 3
starts = 0
seed = -1
speed = 2
"""
    probs = _problems(text, tmp_path=tmp_path)
    assert all(p.startswith("FILE: ") for p in probs)
    fields = [p.split(": ")[1] for p in probs]
    for want in ["format", "colour", "displacements[0].q", "displacements[1].q", "displacements[2]",
                 "displacements[3].axis", "displacements[4].angle_deg", "synthesis.resample",
                 "synthesis.starts", "synthesis.seed", "synthesis.speed"]:
        assert want in fields, (want, probs)
    assert any("non-unit quaternion" in p for p in probs)
    # through the command: exit 2, one line per problem on stderr, no traceback
    f = tmp_path / "bad.toml"
    assert _main(["fourbar", str(f), "--json"]) == 2
    cap = capsys.readouterr()
    lines = cap.err.strip().splitlines()
    assert len(lines) == len(probs) and "Traceback" not in cap.err
    assert json.loads(cap.out)["errors"] == lines


@pytest.mark.parametrize("text,field", [
    ('format = "ratmotion-fourbar/1"\n', "displacements"),
    ('format = "ratmotion-fourbar/1"\n' + '[[displacements]]\nq = [0.0, 0.0, 0.0, 1.0]\n' * 4, "displacements"),
    ('displacements = 3\n', "format"),
    ('format = "ratmotion-fourbar/1"\nsynthesis = 5\n', "synthesis"),
])
def test_validation_single_problems(tmp_path, text, field):
    probs = _problems(text, tmp_path=tmp_path)
    assert any(p.split(": ")[1] == field for p in probs), probs


def test_syntax_errors_and_missing_files(tmp_path, capsys):
    assert _problems("format = [", tmp_path=tmp_path)[0].startswith("FILE: invalid TOML")
    assert _problems("{", name="x.json", tmp_path=tmp_path)[0].startswith("FILE: invalid JSON")
    assert _main(["fourbar", str(tmp_path / "missing.toml")]) == 2
    assert "cannot read file" in capsys.readouterr().err


def test_nearly_unit_quaternions_are_normalized_with_a_warning():
    q = [[0.0, 0.0, 0.0, 1.0 + 5e-7]] + [[0.0, 0.0, np.sin(x), np.cos(x)] for x in (0.1, 0.2, 0.3, 0.4)]
    inp = parse_fourbar({"format": "ratmotion-fourbar/1", "displacements": [{"q": x} for x in q]}, "f")
    assert np.allclose(np.linalg.norm(inp.quats, axis=1), 1.0, atol=1e-15)
    assert len(inp.warnings) == 1 and "displacements[0].q" in inp.warnings[0]
    assert (inp.resample, inp.starts, inp.seed) == (0, 64, 0)
    # an axis and an angle become the quaternion (axis sin(angle/2), cos(angle/2))
    inp = parse_fourbar({"format": "ratmotion-fourbar/1",
                         "displacements": [{"axis": [0, 0, 2], "angle_deg": 90}] * 5}, "f")
    assert np.allclose(inp.quats[0], [0, 0, np.sin(np.pi / 4), np.cos(np.pi / 4)])


def test_constrained_motion_in_the_json_output(tmp_path, capsys):
    from ratmotion.motions.motion_json import motion_from_json
    from scipy.spatial.transform import Rotation

    lk, q = _ground_truth()
    f = tmp_path / "fb.toml"
    f.write_text(_toml(q, "[synthesis]\nstarts = 10\nconstrained_motion = true\nconstrained_knots = 2\n"))
    assert _main(["fourbar", str(f), "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert set(doc) == KEYS | {"constrained_motion"}
    cm = doc["constrained_motion"]
    assert {"motion", "times", "residual", "interpolant_residual"} <= set(cm)
    motion = motion_from_json(cm["motion"])
    assert motion.degree == 6 and cm["extra_knots"] == 2
    times = np.array(cm["times"])
    assert np.allclose(times, np.arange(len(q)) / (len(q) - 1), atol=1e-15)
    # through the displacements at the times (rotation blocks against scipy's)
    r = motion.matrices(times)[:, 1:, 1:]
    assert np.max(np.abs(r - Rotation.from_quat(q).as_matrix())) < 1e-9
    # the residual of the true linkage's dyads, independently by dense sampling
    rr = motion.matrices(np.linspace(0.0, 1.0, 4001))[:, 1:, 1:]
    dense = max(np.max(np.abs((rr @ lk.p1) @ lk.m1 - np.cos(lk.a))), np.max(np.abs((rr @ lk.p2) @ lk.m2 - np.cos(lk.c))))
    assert dense <= 1.05 * cm["residual"] + 1e-12
    assert cm["residual"] <= 0.01 * cm["interpolant_residual"]


def _motion_file(tmp_path):
    from ratmotion.motions.fourbar_approximation import approximate_fourbar

    lk, _ = _ground_truth()
    ap = approximate_fourbar(lk, 1e-3)
    (tmp_path / "planned.json").write_text(json.dumps(ap.motion.to_json_dict()))
    return lk


@pytest.mark.parametrize("fit", ["samples", "continuous"])
def test_motion_file_as_input(tmp_path, capsys, fit):
    lk = _motion_file(tmp_path)
    f = tmp_path / "fb.toml"
    f.write_text('format = "ratmotion-fourbar/1"\nmotion = "planned.json"\n'
                 f'[synthesis]\nstarts = 10\nmotion_samples = 20\nmotion_fit = "{fit}"\n')
    assert _main(["fourbar", str(f), "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["type"] == "crank-rocker" and len(doc["order"]) == 20
    la = doc["link_angles_deg"]
    want = np.degrees(representative_angles(*lk.link_angles)[0])
    assert np.allclose([la["driving"], la["coupler"], la["driven"], la["fixed"]], want, atol=0.05)


def test_motion_file_problems(tmp_path):
    _motion_file(tmp_path)
    (tmp_path / "planar.json").write_text(json.dumps({
        "format": "ratmotion-motion/1", "space": "planar", "degree": 1, "knots": [0, 0, 1, 1],
        "control": [[[1, 0, 0], [0, 1, 0], [0, 0, 1]], [[1, 0, 0], [1, 1, 0], [0, 0, 1]]]}))
    (tmp_path / "broken.json").write_text('{"space": "spherical", "knots": [0, 1], "control": 3}')
    head = 'format = "ratmotion-fourbar/1"\n'
    cases = [
        (head + 'motion = "planar.json"\n', "motion", "expected a spherical motion"),
        (head + 'motion = "broken.json"\n', "motion", "broken.json: "),
        (head + 'motion = "missing.json"\n', "motion", "missing.json: "),
        (head + "motion = 3\n", "motion", "expected the path"),
        (head + 'motion = "planned.json"\n[[displacements]]\nq = [0.0, 0.0, 0.0, 1.0]\n', "motion", "not both"),
        (head + 'motion = "planned.json"\n[synthesis]\nresample = 9\n', "synthesis.resample", "not with motion"),
        (head + 'motion = "planned.json"\n[synthesis]\nmotion_fit = "best"\n', "synthesis.motion_fit", "continuous"),
        (head + 'motion = "planned.json"\n[synthesis]\nmotion_samples = 3\n', "synthesis.motion_samples", "[5, "),
        (head + '[[displacements]]\nq = [0.0, 0.0, 0.0, 1.0]\n' * 5 + '[synthesis]\nmotion_samples = 9\n',
         "synthesis.motion_samples", "only with motion"),
        (head + 'motion = "planned.json"\n[synthesis]\nconstrained_motion = "yes"\nconstrained_knots = 0\n',
         "synthesis.constrained_motion", "true or false"),
        (head + 'motion = "planned.json"\n[synthesis]\nconstrained_knots = 0\n', "synthesis.constrained_knots", "[1, 20]"),
    ]
    for text, field, reason in cases:
        probs = _problems(text, tmp_path=tmp_path)
        assert any(p.split(": ")[1] == field and reason in p for p in probs), (text, probs)


# --- fourbar approximate: problem 1 with its certified bound -------------------------------------

APPROX_KEYS = {"link_angles_deg", "type", "loop", "loop_kind", "tolerance_rad", "segments", "error_rad",
               "check_points", "error_bound_rad", "error_found_rad", "bound_intervals", "bound_converged",
               "point_metric", "point_bound", "point_found", "motion", "seconds"}


def test_approximate_reports_a_bound_that_holds(tmp_path, capsys):
    """The written motion against the linkage, independently of the matching: every dense
    motion sample is within the bound of a coupler position, and every coupler position within
    the bound (plus the samples' spacing) of a motion sample."""
    from scipy.spatial import cKDTree

    from ratmotion.motions.fourbar import image_distance
    from ratmotion.motions.motion_json import read_motion

    out = tmp_path / "motion.json"
    assert _main(["fourbar", "approximate", "--link-angles", "20", "70", "50", "75", "--tolerance", "1e-3",
                  "--radius", "2", "--write", str(out), "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert set(doc) == APPROX_KEYS and doc["type"] == "crank-rocker" and doc["motion"] == str(out)
    assert doc["error_rad"] <= doc["error_bound_rad"] <= 1.1 * doc["error_found_rad"]
    assert doc["point_metric"] == "radius" and doc["bound_converged"] is True
    assert abs(doc["point_bound"] - 4.0 * np.sin(doc["error_bound_rad"])) < 1e-12
    motion = read_motion(out)
    a, b = motion.t_range
    qm = motion.quaternions(np.linspace(a, b, 40001))
    lk = SphericalFourBar.from_link_angles(*np.radians([20.0, 70.0, 50.0, 75.0]))
    lp = lk.loops()[doc["loop"]]
    qx = lk.loop_positions(lp, np.linspace(0.0, lp.period, 40001))

    d_mx = image_distance(qm, qx[cKDTree(np.concatenate([qx, -qx])).query(qm)[1] % len(qx)])
    d_xm = image_distance(qx, qm[cKDTree(np.concatenate([qm, -qm])).query(qx)[1] % len(qm)])
    step = max(np.max(image_distance(qm[1:], qm[:-1])), np.max(image_distance(qx[1:], qx[:-1])))
    assert np.max(d_mx) <= doc["error_bound_rad"] + step
    assert np.max(d_xm) <= doc["error_bound_rad"] + step
    assert np.max(d_mx) >= 0.5 * doc["error_bound_rad"]  # not vacuous


def test_approximate_a_synthesised_linkage(tmp_path, capsys):
    _, q = _ground_truth()
    f = tmp_path / "fb.toml"
    f.write_text(_toml(q, "[synthesis]\nstarts = 8\n"))
    assert _main(["fourbar", str(f), "--json"]) == 0
    lk_file = tmp_path / "linkage.json"
    lk_file.write_text(capsys.readouterr().out)
    assert _main(["fourbar", "approximate", str(lk_file), "--tolerance", "1e-2", "--point", "0", "0", "1",
                  "--certified"]) == 0
    out = capsys.readouterr().out
    assert "certified bound: " in out and "certified bound for body points: " in out
    assert "link angles (deg) driving 20.0000, coupler 70.0000, driven 50.0000, fixed 75.0000" in out


@pytest.mark.parametrize("argv, line", [
    (["approximate"], "fourbar approximate: give LINKAGE (a JSON file) or --link-angles"),
    (["approximate", "--link-angles", "20", "70", "50", "200"], "--link-angles: expected four angles in (0, 180)"),
    (["approximate", "--link-angles", "10", "10", "10", "80"], "--link-angles: the linkage cannot be assembled"),
    (["approximate", "--link-angles", "20", "70", "50", "75", "--loop", "2"], "--loop: 2 not in [0, 2)"),
    (["approximate", "--link-angles", "20", "70", "50", "75", "--tolerance", "0"], "--tolerance: 0.0 must be > 0"),
    (["approximate", "--link-angles", "20", "70", "50", "75", "--radius", "1", "--point", "1", "0", "0"],
     "--point, --radius: give one of them"),
    (["fb.toml", "--tolerance", "1e-3"], "--tolerance: only with fourbar approximate"),
])
def test_approximate_problems(tmp_path, capsys, argv, line):
    assert _main(["fourbar"] + argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err == [line] or (len(err) == 1 and err[0].startswith(line))


def test_approximate_linkage_file_problems(tmp_path, capsys):
    f = tmp_path / "lk.json"
    f.write_text(json.dumps({"dyads": [{"fixed_pivot": [0, 0, 1], "moving_pivot": [1, 0], "link_angle_deg": 20},
                                       {"fixed_pivot": [0, 1, 0], "moving_pivot": [0, 1, 0], "link_angle_deg": "x"}]}))
    assert _main(["fourbar", "approximate", str(f)]) == 2
    assert capsys.readouterr().err.strip().splitlines() == [
        f"{f}: dyads[0].moving_pivot: expected 3 finite numbers", f"{f}: dyads[1].link_angle_deg: expected a number"]
    assert _main(["fourbar", "approximate", str(f), "--tolerance", "1e-14", "--json"]) == 2
    assert json.loads(capsys.readouterr().out)["file"] == str(f)
