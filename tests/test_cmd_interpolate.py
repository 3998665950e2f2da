"""``ratmotion interpolate`` on planar and spatial scenes: motion JSON through the given poses
(checked against scipy's rotations), pictures written, bad input as FILE: lines."""

from __future__ import annotations

import json

import numpy as np
from scipy.spatial.transform import Rotation

from ratmotion.motions.motion_json import read_motion
from ratmotion.cli.main import main

SPATIAL = """format = "ratmotion-scene/1"
name = "spatial-turn"
space = "spatial"
[workspace]
bounds = [[-1.0, -2.0, -2.0], [6.0, 2.0, 2.0]]
[body]
box = [0.4, 0.2, 0.1]
[[obstacles]]
sphere = 0.5
pose = [2.5, 1.2, 0.0, 0.0, 0.0, 0.0, 1.0]
[motion]
poses = [[0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0],
         [2.5, -0.5, 0.3, 0.0, 0.0, 0.3826834323650898, 0.9238795325112867],
         [5.0, 0.0, 0.0, 0.0, 0.7071067811865476, 0.0, 0.7071067811865476]]
times = [0.0, 0.4, 1.0]
"""


def test_spatial_interpolate_writes_spatial_json_and_views(tmp_path, capsys):
    scene = tmp_path / "s.toml"
    scene.write_text(SPATIAL)
    out, png = tmp_path / "o" / "m.json", tmp_path / "o" / "m.png"
    out.parent.mkdir()  # an output's folder must exist
    assert main(["interpolate", str(scene), "-o", str(out), "--png", str(png), "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["motion"]["space"] == "spatial" and doc["name"] == "spatial-turn"
    m = read_motion(out)
    M = m.matrices(np.array([0.0, 0.4, 1.0]))
    poses = np.array([[0, 0, 0, 0, 0, 0, 1], [2.5, -0.5, 0.3, 0, 0, 0.3826834323650898,
                      0.9238795325112867], [5, 0, 0, 0, 0.7071067811865476, 0, 0.7071067811865476]])
    assert np.allclose(M[:, 1:, 0], poses[:, :3], atol=1e-9)
    assert np.allclose(M[:, 1:, 1:], Rotation.from_quat(poses[:, 3:]).as_matrix(), atol=1e-9)
    data = png.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n"
    width = int.from_bytes(data[16:20], "big")
    assert width > 900   # three views side by side


def test_spatial_interpolate_svg_and_stdout(tmp_path, capsys):
    scene = tmp_path / "s.toml"
    scene.write_text(SPATIAL)
    svg = tmp_path / "m.svg"
    assert main(["interpolate", str(scene), "--png", str(svg)]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["space"] == "spatial" and len(doc["control"]) >= 3
    text = svg.read_text()
    for label in ("top view (x-y)", "front view (x-z)", "side view (y-z)", "x (scene units)"):
        assert label in text


def test_spatial_interpolate_bad_motion_file_is_one_prefixed_line(tmp_path, capsys):
    planar = tmp_path / "p.toml"
    planar.write_text('format = "ratmotion-scene/1"\n[motion]\nposes = [[0.0, 0.0, 0.0], [1.0, 0.0, 0.5]]\n')
    assert main(["interpolate", str(planar), "-o", str(tmp_path / "planar.json")]) == 0
    scene = tmp_path / "s.toml"
    scene.write_text(SPATIAL.split("[motion]")[0] + '[motion]\nfile = "planar.json"\n')
    capsys.readouterr()
    assert main(["interpolate", str(scene), "-o", str(tmp_path / "x.json")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith(f"{scene}: ") and "motion.file" in err[0]
    assert "Traceback" not in "".join(err) and not (tmp_path / "x.json").exists()
