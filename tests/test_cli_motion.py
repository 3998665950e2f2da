"""The foundation commands: --version, --help, interpolate, show, errors without traceback."""

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from ratmotion.motions.motion_json import read_motion
from ratmotion.motions.planar import pose_to_matrix
from ratmotion.cli.main import COMMANDS, main

ROOT = Path(__file__).resolve().parents[1]
DEFAULT = ROOT / "scenes" / "default.toml"


def run_cli(*args):
    return subprocess.run([sys.executable, "-m", "ratmotion.cli", *args],
                          capture_output=True, text=True, timeout=300)


def test_version_and_help():
    r = run_cli("--version")
    assert r.returncode == 0 and "ratmotion" in r.stdout
    for name in COMMANDS:
        with pytest.raises(SystemExit) as info:
            main([name, "--help"])
        assert info.value.code == 0, name


def test_interpolate_and_show(tmp_path):
    out, png, png2 = tmp_path / "m.json", tmp_path / "m.png", tmp_path / "s.png"
    assert main(["interpolate", str(DEFAULT), "-o", str(out), "--png", str(png)]) == 0
    m = read_motion(out)
    import tomllib

    poses = np.array(tomllib.loads(DEFAULT.read_text())["motion"]["poses"])
    t = np.linspace(0, 1, len(poses))
    assert np.allclose(m.matrices(t), pose_to_matrix(poses), atol=1e-10)
    assert png.stat().st_size > 20_000
    assert main(["show", str(out), "--png", str(png2)]) == 0
    assert png2.stat().st_size > 20_000


def test_errors_exit_2_without_traceback(tmp_path):
    bad = tmp_path / "bad.json"
    bad.write_text('{"knots": [0, 1], "control": []}')
    r = run_cli("show", str(bad), "--png", str(tmp_path / "x.png"))
    assert r.returncode == 2 and "Traceback" not in r.stderr and "bad.json" in r.stderr
    r = run_cli("interpolate", str(tmp_path / "nope.toml"))
    assert r.returncode == 2 and "Traceback" not in r.stderr and "nope.toml" in r.stderr


def test_picture_and_mesh_outputs_that_cannot_be_written_are_one_line(tmp_path, capsys):
    out = tmp_path / "m.json"
    assert main(["interpolate", str(DEFAULT), "-o", str(out)]) == 0
    afile = tmp_path / "afile"
    afile.write_text("x")
    (tmp_path / "d.png").mkdir()
    (tmp_path / "d.stl").mkdir()
    spatial = ROOT / "scenes" / "spatial_hollow.toml"
    cases = [
        (["show", str(out), "--png", str(afile / "x.png")], str(afile / "x.png")),
        (["show", str(out), "--png", str(tmp_path / "d.png")], str(tmp_path / "d.png")),
        (["show", str(out), "--png", str(tmp_path / "x.txt")], "unknown picture format"),
        (["interpolate", str(DEFAULT), "--png", str(afile / "y.png")], str(afile / "y.png")),
        (["show", str(out), "--png", str(tmp_path / "s.png"), "--scene", str(spatial)],
         "--scene: "),
        (["show", str(out), "--png", str(tmp_path / "s.png"), "--positions", "100000000"],
         "--positions: must be between 2 and"),
        (["sweep", str(spatial), "--rel-gap", "0.5", "--stl", str(tmp_path / "d.stl")],
         str(tmp_path / "d.stl")),
    ]
    for argv, named in cases:
        code = main(argv)
        err = capsys.readouterr().err
        lines = [line for line in err.strip().splitlines() if not line.startswith("warning")]
        assert code == 2 and "Traceback" not in err, (argv, err)
        assert len(lines) == 1 and named in lines[0], (argv, lines)
    assert not (tmp_path / "s.png").exists()
