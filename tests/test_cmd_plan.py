"""``ratmotion plan``: outputs, exit codes and messages of every failure mode, determinism."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from ratmotion.motions.motion_json import motion_from_json
from ratmotion.cli.main import main
from ratmotion.planning.planner import ompl_adapter as oa

ROOT = Path(__file__).resolve().parents[1]
CLUTTERED = ROOT / "scenes" / "plan_cluttered.toml"


def _scene(tmp_path, name, replace=(), base=CLUTTERED, append=""):
    text = base.read_text()
    for a, b in replace:
        assert a in text, a
        text = text.replace(a, b)
    path = tmp_path / name
    path.write_text(text + append)
    return path


def test_plan_writes_outputs(tmp_path, capsys):
    out = tmp_path / "o"
    code = main(["plan", str(CLUTTERED), "--out", str(out), "--json"])
    captured = capsys.readouterr()
    assert code == 0
    doc = json.loads(captured.out)  # stdout is result.json and nothing else
    assert sorted(p.name for p in out.iterdir()) == ["motion.json", "plan.png", "result.json"]
    assert json.loads((out / "result.json").read_text()) == doc
    for key in ("scene", "name", "verdict", "motion", "best_motion", "collisions", "keyframes",
                "min_distance", "planner", "seed", "margin", "seconds", "stage_seconds",
                "iterations", "duration", "limits", "peaks", "binding_limit", "quality",
                "fairness"):
        assert key in doc
    assert doc["verdict"] == "free" and doc["collisions"] == [] and doc["planner"] == "RRTConnect"
    assert set(doc["stage_seconds"]) == {"plan", "simplify", "interpolate", "certify", "prune",
                                         "fair", "time_scale"}
    # without limits the motion keeps its range [0, 1]
    assert doc["duration"] == 1.0 and doc["binding_limit"] is None
    m = motion_from_json(json.loads((out / "motion.json").read_text()))
    assert doc["motion"] == json.loads((out / "motion.json").read_text())
    assert np.allclose(m.poses(np.array([0.0]))[0], [1.0, 1.0, 0.0], atol=1e-9)
    assert (out / "plan.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    # no temporary folder left behind
    assert sorted(p.name for p in tmp_path.iterdir()) == ["o"]


def test_default_out_dir_and_text_output(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    code = main(["plan", str(ROOT / "scenes" / "default.toml")])
    assert code == 0
    assert (tmp_path / "out" / "gap" / "motion.json").is_file()
    assert "gap: free" in capsys.readouterr().out


def _expect_error(argv, capsys, *needles):
    code = main(argv + ["--json"])
    cap = capsys.readouterr()
    assert code == 2
    doc = json.loads(cap.out)
    assert set(doc) == {"scene", "errors"}
    lines = cap.err.strip().splitlines()
    assert lines == doc["errors"]
    text = "\n".join(lines)
    for n in needles:
        assert n in text, text
    return lines


def test_start_out_of_bounds(tmp_path, capsys):
    p = _scene(tmp_path, "oob.toml", [("start = [1.0, 1.0, 0.0]", "start = [11.0, 1.0, 0.0]")])
    _expect_error(["plan", str(p)], capsys, "plan.start", "outside workspace.bounds")


def test_start_in_collision_names_pose_and_obstacle(tmp_path, capsys):
    p = _scene(tmp_path, "hit.toml", [("start = [1.0, 1.0, 0.0]", "start = [2.5, 2.0, 0.0]")])
    lines = _expect_error(["plan", str(p)], capsys, "plan.start", "obstacles[0]", "collides")
    assert len(lines) == 1


def test_goal_and_via_in_collision(tmp_path, capsys):
    p = _scene(tmp_path, "hit2.toml", [("goal = [9.0, 7.0, 3.141592653589793]",
                                        "goal = [7.9, 3.4, 0.0]\nvia = [[4.6, 3.3, 0.0]]")])
    lines = _expect_error(["plan", str(p)], capsys, "plan.goal", "obstacles[9]",
                          "plan.via[0]", "obstacles[4]")
    assert len(lines) == 2


@pytest.mark.parametrize("name", ["PRM", "PRMstar"])
def test_prm_refused(tmp_path, capsys, name):
    lines = _expect_error(["plan", str(CLUTTERED), "--planner", name, "--out", str(tmp_path / "o")],
                          capsys, name, "deadlock")
    # the library names the argument (planner); the command names the option it came from
    assert lines[0].startswith(f"{CLUTTERED}: --planner: {name} is not supported")
    assert not (tmp_path / "o").exists()


def test_unknown_planner_option_names_the_option(tmp_path, capsys):
    lines = _expect_error(["plan", str(CLUTTERED), "--planner", "Nope", "--out", str(tmp_path / "o")],
                          capsys)
    assert lines == [f"{CLUTTERED}: --planner: unknown planner 'Nope' (available: "
                     f"{', '.join(oa.PLANNERS)})"]


def test_unknown_planner_in_scene(tmp_path, capsys):
    p = _scene(tmp_path, "bad.toml", [('planner = "RRTConnect"', 'planner = "Nope"')])
    _expect_error(["plan", str(p)], capsys, "plan.planner", "unknown planner 'Nope'")


def test_missing_plan_section(tmp_path, capsys):
    _expect_error(["plan", str(ROOT / "scenes" / "thin_wall.toml")], capsys, "plan: missing section")


def test_bad_time_limit(capsys):
    _expect_error(["plan", str(CLUTTERED), "--time-limit", "-1"], capsys, "--time-limit")


def test_no_path_exit_1(tmp_path, capsys):
    # a wall across the whole workspace: the goal cannot be reached
    p = _scene(tmp_path, "blocked.toml", base=ROOT / "scenes" / "plan_thin_wall.toml",
               replace=[("[10.002, 8.5], [10.0, 8.5]", "[10.002, 10.0], [10.0, 10.0]")])
    out = tmp_path / "o"
    out.mkdir()
    (out / "motion.json").write_text("stale")
    code = main(["plan", str(p), "--out", str(out), "--time-limit", "0.5", "--json"])
    doc = json.loads(capsys.readouterr().out)
    assert code == 1
    assert doc["verdict"] == "no_path" and doc["motion"] is None and doc["best_motion"] is None
    assert "no path" in doc["message"]
    assert (out / "plan.png").is_file()
    assert not (out / "motion.json").exists()  # the stale file is gone
    assert (out / "result.json").is_file()


def test_budget_spent_exit_1(tmp_path, capsys):
    p = _scene(tmp_path, "budget.toml", append="max_iterations = 0\n")
    out = tmp_path / "o"
    code = main(["plan", str(p), "--out", str(out), "--json"])
    doc = json.loads(capsys.readouterr().out)
    assert code == 1
    assert doc["verdict"] == "budget" and doc["motion"] is None
    assert doc["best_motion"] is not None and doc["collisions"]
    assert all(0 <= c["t_hit"] <= 1 and isinstance(c["obstacle"], int) for c in doc["collisions"])
    assert not (out / "motion.json").exists() and (out / "plan.png").is_file()
    # the reported first collision is real: the best motion's body touches that obstacle
    from ratmotion.geometry.certify import figure_hits
    from ratmotion.geometry.figures import ObstacleSet, PlanarShape
    from ratmotion.planning.scene.loader import load_scene

    scene = load_scene(p)
    m = motion_from_json(doc["best_motion"])
    c = doc["collisions"][0]
    hit, ob = figure_hits(PlanarShape.from_shape(scene.body), ObstacleSet.from_shapes(scene.obstacles),
                          m.matrices(np.array([c["t_hit"]])))
    assert hit[0] and ob[0] == c["obstacle"]


def test_deterministic_across_processes(tmp_path):
    env = dict(os.environ, PYTHONHASHSEED="random")
    outs = []
    for k in range(2):
        out = tmp_path / f"run{k}"
        r = subprocess.run([sys.executable, "-m", "ratmotion.cli", "plan", str(CLUTTERED),
                            "--out", str(out), "--seed", "7"], capture_output=True, env=env,
                           cwd=tmp_path, timeout=120)
        assert r.returncode == 0, r.stderr.decode()
        outs.append((out / "motion.json").read_bytes())
    assert outs[0] == outs[1]


def test_plan_shows_progress_with_elapsed_times(tmp_path, capsys):
    """Without --json, each stage prints one line on stderr as it ends, with the elapsed time;
    the fairing line agrees with result.json; --quiet and --json print none."""
    import re

    code = main(["plan", str(CLUTTERED), "--out", str(tmp_path / "o")])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 0
    parsed = [re.fullmatch(r"\[\s*(\d+\.\d\d) s\] (\w+): (.+)", line) for line in err]
    assert all(parsed), err
    stages = [m.group(2) for m in parsed]
    assert stages[0] == "straight" and stages[1] == "polyline" and "repair" in stages
    assert stages[-1] == "fair" and stages.index("prune") > stages.index("repair")
    times = [float(m.group(1)) for m in parsed]
    assert times == sorted(times)
    doc = json.loads((tmp_path / "o" / "result.json").read_text())
    fairing = doc["fairness"]
    assert parsed[-1].group(3).startswith(f"{fairing['accepted']} of {fairing['trials']} trials")
    steps = [m for m in parsed if m.group(2) == "fair" and "accepted (trial" in m.group(3)]
    assert len(steps) == fairing["accepted"]
    for argv in (["--quiet"], ["--json"]):  # (a scene the straight motion solves: quick)
        assert main(["plan", str(ROOT / "scenes" / "default.toml"), "--out", str(tmp_path / "q"),
                     *argv]) == 0
        assert capsys.readouterr().err == ""
