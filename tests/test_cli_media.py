"""The picture, animation and 3-D view options of the commands (``--png``/``--svg`` on
``check``; ``--gif``, ``--mp4``, ``--html`` on check, plan, sweep and interpolate; ``--gif`` on
fourbar): the files they write, and bad paths refused in one line before any work."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from ratmotion.cli.main import main

SCENES = Path(__file__).resolve().parent.parent / "scenes"


def test_check_writes_its_picture_and_animation(tmp_path, capsys):
    png, gif, mp4 = tmp_path / "c.png", tmp_path / "c.gif", tmp_path / "c.mp4"
    assert main(["check", str(SCENES / "thin_wall.toml"), "--png", str(png), "--gif", str(gif),
                 "--mp4", str(mp4)]) == 1
    capsys.readouterr()
    with Image.open(png) as im:
        rgb = np.asarray(im.convert("RGB"))
    assert rgb.shape[1] > 600 and (rgb < 250).any()  # drawn, not blank
    magenta = (rgb[..., 0] > 200) & (rgb[..., 1] < 80) & (rgb[..., 2] > 200)
    assert magenta.any()  # the contact witness's star
    with Image.open(gif) as im:
        n_frames = im.n_frames
        assert im.n_frames >= 8
        first = np.asarray(im.convert("RGB"))
        im.seek(im.n_frames // 2)
        middle = np.asarray(im.convert("RGB"))
    assert first.shape == middle.shape and (first != middle).any()  # the body moves
    import imageio_ffmpeg  # the MP4 as ffmpeg decodes it: as many frames, the same size (evened)

    reader = imageio_ffmpeg.read_frames(str(mp4))
    W, H = next(reader)["size"]
    assert (W, H) == (first.shape[1] + first.shape[1] % 2, first.shape[0] + first.shape[0] % 2)
    assert sum(1 for _ in reader) == n_frames


@pytest.mark.parametrize("argv, line", [
    (["check", "thin_wall.toml", "--gif", "x.png"], "--gif: 'x.png': expected a file name ending in .gif"),
    (["check", "thin_wall.toml", "--png", "x.svg"], "--png: 'x.svg': expected a file name ending in .png"),
    (["check", "thin_wall.toml", "--html", "v.html"], "--html: the interactive 3-D view is for spatial scenes"),
    (["plan", "default.toml", "--mp4", "nowhere/x.mp4"], "--mp4: nowhere/x.mp4: folder nowhere does not exist"),
    (["sweep", "free.toml", "--gif", ""], "--gif: empty path"),
    (["interpolate", "default.toml", "--html", "v.html"], "--html: the interactive 3-D view is for spatial"),
    (["fourbar", "approximate", "--link-angles", "30", "70", "30", "75", "--gif", "a.gif"],
     "--gif: only with fourbar FILE (synthesis)"),
])
def test_bad_media_paths_are_one_line_before_any_work(tmp_path, monkeypatch, capsys, argv, line):
    monkeypatch.chdir(tmp_path)
    argv = [argv[0]] + [str(SCENES / a) if a.endswith(".toml") else a for a in argv[1:]]
    assert main(argv) == 2
    out, err = capsys.readouterr()
    lines = err.strip().splitlines()
    assert len(lines) == 1 and line in lines[0] and "Traceback" not in err, lines
    assert list(tmp_path.iterdir()) == []  # nothing written, no out/ folder made


def test_spatial_interpolate_writes_a_viewer_with_the_motion(tmp_path, capsys):
    page = tmp_path / "v.html"
    assert main(["interpolate", str(SCENES / "spatial_thin_plate.toml"), "-o",
                 str(tmp_path / "m.json"), "--html", str(page)]) == 0
    capsys.readouterr()
    text = page.read_text()
    assert text.startswith("<!DOCTYPE html>") and "ratmotionViewer" in text
    assert "https://" not in text.split("<script", 1)[0]  # nothing fetched by the page head
    motion = json.loads((tmp_path / "m.json").read_text())
    assert motion["space"] in ("spatial", "spherical")
