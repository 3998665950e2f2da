"""Trajectory export (``--export FILE.csv|FILE.path`` of ``interpolate`` and ``plan``;
planning/tasks/trajectory.py): what is written reads back, and is the motion.

The oracle is the motion itself: the motion JSON the same command writes, evaluated at the
exported times, against the exported poses turned back into matrices by an independent
formula (rotation by yaw, or by the quaternion).
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from ratmotion.cli.main import main
from ratmotion.motions.motion_json import read_motion
from ratmotion.planning.scene.ompl_path import read_ompl_path
from ratmotion.planning.tasks.trajectory import EXPORT_SAMPLES, read_trajectory_csv

ROOT = Path(__file__).resolve().parents[1]


def planar_matrix(p):
    c, s = math.cos(p[2]), math.sin(p[2])
    return np.array([[1.0, 0, 0], [p[0], c, -s], [p[1], s, c]])


def spatial_matrix(p):
    x, y, z, w = p[3:] / np.linalg.norm(p[3:])
    R = np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                  [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                  [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])
    M = np.eye(4)
    M[1:, 0] = p[:3]
    M[1:, 1:] = R
    return M


def normalized(M):
    M = np.asarray(M, float)
    return M / M[:, :1, :1]


def test_interpolate_exports_csv_and_ompl_path_of_the_motion(tmp_path):
    scene = ROOT / "scenes" / "default.toml"
    out, csv, path = tmp_path / "m.json", tmp_path / "m.csv", tmp_path / "m.path"
    assert main(["interpolate", str(scene), "-o", str(out), "--export", str(csv)]) == 0
    assert main(["interpolate", str(scene), "-o", str(out), "--export", str(path)]) == 0
    motion = read_motion(out)
    t, poses = read_trajectory_csv(csv)
    a, b = motion.t_range
    assert len(t) == EXPORT_SAMPLES and np.array_equal(t, np.linspace(a, b, EXPORT_SAMPLES))
    want = normalized(motion.matrices(t))
    got = np.array([planar_matrix(p) for p in poses])
    assert np.allclose(got, want, rtol=0, atol=1e-12)
    # the OMPL text holds the same poses, yaws wrapped into [-pi, pi)
    states = read_ompl_path(path, space="planar")
    assert np.array_equal(states[:, :2], poses[:, :2])
    assert np.all((-math.pi <= states[:, 2]) & (states[:, 2] < math.pi))
    assert np.allclose(np.cos(states[:, 2]), np.cos(poses[:, 2]), atol=1e-15)
    assert np.allclose(np.sin(states[:, 2]), np.sin(poses[:, 2]), atol=1e-15)


def test_interpolate_exports_a_spatial_motion(tmp_path):
    scene = ROOT / "scenes" / "spatial_ring_rod.toml"
    out, csv = tmp_path / "m.json", tmp_path / "m.csv"
    assert main(["interpolate", str(scene), "-o", str(out), "--export", str(csv)]) == 0
    t, poses = read_trajectory_csv(csv)
    assert poses.shape == (EXPORT_SAMPLES, 7)
    assert np.allclose(np.linalg.norm(poses[:, 3:], axis=1), 1.0, atol=1e-14)
    want = normalized(read_motion(out).matrices(t))
    got = np.array([spatial_matrix(p) for p in poses])
    assert np.allclose(got, want, rtol=0, atol=1e-12)


def test_plan_exports_the_certified_motion_and_certify_path_reads_it(tmp_path, capsys):
    scene = ROOT / "scenes" / "plan_thin_wall.toml"
    out_dir, path = tmp_path / "out", tmp_path / "plan.path"
    code = main(["plan", str(scene), "--out", str(out_dir), "--export", str(path)])
    capsys.readouterr()
    assert code == 0
    motion = read_motion(out_dir / "motion.json")
    states = read_ompl_path(path, space="planar")
    a, b = motion.t_range
    want = normalized(motion.matrices(np.linspace(a, b, EXPORT_SAMPLES)))
    assert np.allclose(np.array([planar_matrix(p) for p in states]), want, rtol=0, atol=1e-12)
    # the exported polyline is certified as OMPL would interpolate it
    code = main(["certify-path", str(scene), str(path), "--json"])
    doc = json.loads(capsys.readouterr().out)
    assert code == {"free": 0, "collision": 1, "undecided": 3}[doc["verdict"]]
    assert len(doc["segments"]) == EXPORT_SAMPLES - 1


@pytest.mark.parametrize("command", ["interpolate", "plan"])
def test_a_bad_export_suffix_is_one_line(tmp_path, capsys, command):
    scene = ROOT / "scenes" / ("default.toml" if command == "interpolate" else "plan_thin_wall.toml")
    args = [command, str(scene), "--export", str(tmp_path / "m.txt")]
    if command == "plan":
        args += ["--out", str(tmp_path / "out")]
    else:
        args += ["-o", str(tmp_path / "m.json")]
    assert main(args) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--export: expected a file ending in .csv or .path" in err[0]
    assert not (tmp_path / "m.txt").exists()


def test_rate_samples_every_period_and_the_note_is_skipped(tmp_path):
    # a time-scaled motion's parameter is time: --rate samples every 1/rate s, end included
    from ratmotion.motions.interpolate import interpolate_poses
    from ratmotion.planning.tasks.trajectory import export_trajectory, read_trajectory_csv, sample_times

    t = sample_times((0.0, 1.0), rate=4.0)
    assert np.allclose(t, [0, 0.25, 0.5, 0.75, 1.0])
    t = sample_times((2.0, 3.1), rate=2.0)
    assert np.allclose(t, [2.0, 2.5, 3.0, 3.1])            # the end is always a sample
    motion = interpolate_poses([[0, 0, 0], [1, 0, 0.5], [2, 1, 1]]).motion
    path = tmp_path / "m.csv"
    tw, pw = export_trajectory(path, motion, rate=10.0, note="samples, not the motion\ncertified free")
    lines = path.read_text().splitlines()
    assert lines[:2] == ["# samples, not the motion", "# certified free"]
    tr, pr = read_trajectory_csv(path)
    assert np.array_equal(tr, tw) and np.array_equal(pr, pw)
    # the poses are the motion's own (independent: its matrices at the sample times)
    M = motion.matrices(tr)
    assert np.allclose(pr[:, :2], M[:, 1:, 0] / M[:, :1, 0], atol=1e-12)


@pytest.mark.parametrize("rate", [0.0, -1.0, float("inf"), float("nan"), "10", True])
def test_bad_rates_are_refused_by_name(rate):
    from ratmotion.errors import InvalidInputError
    from ratmotion.planning.tasks.trajectory import sample_times

    with pytest.raises(InvalidInputError, match="rate"):
        sample_times((0.0, 1.0), rate=rate)


def test_plan_export_at_a_rate_names_its_certificate(tmp_path, capsys):
    from ratmotion.planning.tasks.trajectory import read_trajectory_csv

    scene = ROOT / "scenes" / "default.toml"
    out_dir, path = tmp_path / "out", tmp_path / "plan.csv"
    code = main(["plan", str(scene), "--out", str(out_dir), "--export", str(path),
                 "--max-speed", "2.0", "--rate", "50"])
    capsys.readouterr()
    assert code == 0
    doc = json.loads((out_dir / "result.json").read_text())
    head = path.read_text().splitlines()[0]
    assert head.startswith("# samples of the planned motion") and doc["verdict"] in head
    t, poses = read_trajectory_csv(path)
    motion = read_motion(out_dir / "motion.json")
    assert t[0] == motion.t_range[0] and t[-1] == motion.t_range[1]
    assert np.allclose(np.diff(t)[:-1], 0.02)            # 50 samples per second of motion time
    # the speed limit holds between consecutive samples (chords are shorter than arcs)
    assert (np.linalg.norm(np.diff(poses[:, :2], axis=0), axis=1) / np.diff(t)).max() <= 2.0 + 1e-9
    assert main(["plan", str(scene), "--rate", "50"]) == 2
    assert "--rate: needs --export" in capsys.readouterr().err
