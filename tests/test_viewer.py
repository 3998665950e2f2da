"""The interactive 3-D view (ratmotion.pictures.viewer): the page's structure (meshes read back
by trimesh from the embedded glTF, the slider's matrices against the motion's own evaluation and
its quaternions, three.js embedded byte for byte, nothing loaded from the network) and the page
in a real browser: headless Chromium opens it with ``#selftest`` and the page reports what it
found (no errors, the objects, the checkboxes, the slider setting the body's matrix, the body's
pixels where its projected box is, at the first and the last frame)."""

from __future__ import annotations

import base64
import gzip
import html as html_lib
import io
import json
import re
import subprocess
import tempfile
from pathlib import Path

import common
import numpy as np
import pytest
import trimesh
from scipy.spatial.transform import Rotation

from ratmotion.errors import InvalidInputError
from ratmotion.pictures import viewer
from ratmotion.planning.scene.convert import scene_solids
from ratmotion.planning.scene.loader import parse_scene
from ratmotion.planning.scene.motion import scene_motion

ROOT = Path(__file__).resolve().parent.parent
STATIC = ROOT / "ratmotion" / "pictures" / "static"
HEAD = {"format": "ratmotion-scene/1"}
#: a 0.5 x 0.3 x 0.2 box from (-1, 0, 0) to (1, 0.2, 0.3), turning by 90 degrees about z
SCENE = dict(HEAD, name="viewer-test", space="spatial",
             workspace={"bounds": [[-2.0, -1.0, -1.0], [2.0, 1.0, 1.0]]},
             body={"box": [0.5, 0.3, 0.2]},
             obstacles=[{"box": [0.3, 0.3, 0.3], "pose": [0.0, 0.7, 0.0, 0.0, 0.0, 0.0, 1.0]},
                        {"sphere": 0.2, "pose": [0.0, -0.7, 0.0, 0.0, 0.0, 0.0, 1.0]}],
             motion={"poses": [[-1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0],
                               [0.0, 0.1, 0.2, 0.0, 0.0, 0.3826834323650898, 0.9238795325112867],
                               [1.0, 0.2, 0.3, 0.0, 0.0, 0.7071067811865476, 0.7071067811865476]],
                     "times": [0.0, 1.0, 2.0]})
WITNESS = {"t_hit": 1.0, "obstacle": 0, "points": [[0.0, 0.55, 0.0]]}
CHROMIUM_FLAGS = ["--headless=new", "--no-sandbox", "--disable-gpu", "--no-first-run",
                  "--disable-background-networking", "--disable-component-update",
                  "--disable-sync", "--hide-scrollbars", "--window-size=800,600",
                  "--virtual-time-budget=20000"]


@pytest.fixture(scope="module")
def page(tmp_path_factory):
    """The scene, its motion, the page written for them (with a swept mesh and a witness) and
    the page's data block."""
    tmp = tmp_path_factory.mktemp("viewer")
    scene = parse_scene(SCENE, tmp / "viewer-test.toml")
    motion = scene_motion(scene)[0]
    swept = trimesh.creation.box(extents=[2.6, 0.8, 0.8])
    swept.apply_translation([0.0, 0.1, 0.15])
    out = tmp / "view.html"
    v = viewer.write_viewer(out, scene, motion, swept=swept, witness=WITNESS, samples=41)
    text = out.read_text(encoding="utf-8")
    block = re.search(r'<script type="application/json" id="ratmotion-data">(.*?)</script>', text, re.S)
    return scene, motion, swept, v, text, json.loads(block.group(1))


def glb_mesh(b64: str) -> trimesh.Trimesh:
    loaded = trimesh.load(io.BytesIO(base64.b64decode(b64)), file_type="glb", process=False)
    return loaded.to_mesh() if hasattr(loaded, "to_mesh") else loaded.dump(concatenate=True)


def test_page_meshes_frames_and_witness(page):
    scene, motion, swept, v, text, data = page
    body, obstacles = scene_solids(scene)
    assert v.objects == ("obstacles", "body", "path", "swept", "witness", "workspace")
    assert data["expected"] == list(v.objects) and v.frames == 41
    assert v.bytes == len(text.encode("utf-8"))
    # every mesh reads back from its glTF as it was given (float32)
    for b64, solid in [(data["body"], body)] + list(zip(data["obstacles"], obstacles)) + [
            (data["swept"], swept)]:
        m = glb_mesh(b64)
        np.testing.assert_allclose(m.vertices, solid.vertices, atol=1e-6)
        np.testing.assert_array_equal(m.faces, solid.faces)
    # the slider's matrices: [[R, x], [0, 1]] of the motion, from its homogeneous evaluation ...
    t = np.linspace(0.0, 2.0, 41)
    np.testing.assert_allclose(data["frames"]["times"], t, atol=1e-12)
    got = np.array(data["frames"]["matrices"]).reshape(-1, 4, 4)
    H = motion(t)
    H = H / H[:, :1, :1]
    np.testing.assert_allclose(got[:, :3, 3], H[:, 1:, 0], atol=1e-7)
    np.testing.assert_allclose(got[:, :3, :3], H[:, 1:, 1:], atol=1e-7)
    np.testing.assert_array_equal(got[:, 3], np.tile([0.0, 0.0, 0.0, 1.0], (41, 1)))
    # ... and its rotations those of its unit quaternions; the given poses at the given times
    q = motion.poses(t)[:, 3:]
    np.testing.assert_allclose(got[:, :3, :3], Rotation.from_quat(q).as_matrix(), atol=1e-6)
    poses = np.array(SCENE["motion"]["poses"])
    for k, i in enumerate((0, 20, 40)):
        np.testing.assert_allclose(got[i, :3, 3], poses[k, :3], atol=1e-7)
        np.testing.assert_allclose(got[i, :3, :3], Rotation.from_quat(poses[k, 3:]).as_matrix(),
                                   atol=1e-7)
    # the witness: the body at t = 1 (the middle pose), the obstacle hit, the contact point
    w = data["witness"]
    np.testing.assert_allclose(np.reshape(w["matrix"], (4, 4)), got[20], atol=1e-7)
    assert w["obstacle"] == 0 and w["points"] == [[0.0, 0.55, 0.0]]
    assert data["bounds"] == SCENE["workspace"]["bounds"]


def test_page_is_self_contained(page):
    text = page[4]
    # nothing from the network: no script or style sources, no links, no URLs in attributes
    assert not re.search(r"<script[^>]*\bsrc=", text) and "<link" not in text
    assert not re.search(r"""\b(?:src|href)\s*=\s*["']?(?:https?:)?//""", text)
    # three.js as vendored, byte for byte, and its licence in the page
    for eid, name in viewer.THREE_MODULES.items():
        found = re.search(rf'<script type="text/plain" id="{eid}">(.*?)</script>', text, re.S)
        assert gzip.decompress(base64.b64decode(found.group(1))) == (STATIC / "three" / name).read_bytes()
    assert "REVISION = '187'" in (STATIC / "three" / "three.core.js").read_text(encoding="utf-8")
    assert "Permission is hereby granted, free of charge" in text
    readme = (STATIC / "three" / "README.md").read_text(encoding="utf-8")
    assert f"three@{viewer.THREE_VERSION}" in readme


def test_page_in_headless_chromium(page, tmp_path):
    browser = common.chromium()
    if browser is None:
        pytest.skip("chromium not found (Debian package 'chromium'; .ci/run installs it, "
                    "or set RATMOTION_CHROMIUM)")
    v = page[3]
    with tempfile.TemporaryDirectory(prefix="ratmotion-chromium-") as profile:
        proc = subprocess.run([browser, *CHROMIUM_FLAGS, f"--user-data-dir={profile}",
                               "--dump-dom", v.path.as_uri() + "#selftest"],
                              capture_output=True, text=True, timeout=120)
    found = re.search(r'<pre id="selftest">(.*?)</pre>', proc.stdout, re.S)
    assert found, proc.stderr[-2000:]
    r = json.loads(html_lib.unescape(found.group(1)))
    assert r["errors"] == [], r["errors"]
    assert r["webgl"] is True
    # the objects, each switchable by its checkbox
    assert r["names"] == list(v.objects) == r["expected"]
    assert r["children"]["obstacles"] == ["obstacle 0", "obstacle 1"]
    assert r["switches"] == {name: True for name in v.objects}
    # the slider sets the body's matrix to the embedded one, first, middle and last
    assert r["frames"] == r["sliderMax"] + 1 == 41
    assert max(r["matrixError0"], r["matrixErrorMid"], r["matrixErrorLast"]) < 1e-6
    start, goal = np.array(SCENE["motion"]["poses"])[[0, -1], :3]
    assert abs(r["moved"] - np.linalg.norm(goal - start)) < 1e-6
    assert r["time0"] == "t = 0.000 of 2.000" and r["timeLast"] == "t = 2.000 of 2.000"
    # on the screen: the body's pixels inside its projected box, at both ends; none when off
    for shot, box in ((r["first"], r["firstBox"]), (r["last"], r["lastBox"])):
        assert shot["count"] > 100, shot
        assert box[0] <= shot["x"] <= box[2] and box[1] <= shot["y"] <= box[3], (shot, box)
    step = np.array([r["last"]["x"] - r["first"]["x"], r["last"]["y"] - r["first"]["y"]])
    box_step = (np.add(r["lastBox"][:2], r["lastBox"][2:]) - np.add(r["firstBox"][:2], r["firstBox"][2:])) / 2
    assert np.linalg.norm(step) > 50
    assert step @ box_step > 0.8 * np.linalg.norm(step) * np.linalg.norm(box_step)  # the same way
    assert r["hidden"]["count"] == 0


def test_viewer_refuses_what_it_cannot_show(page, tmp_path):
    scene, motion = page[0], page[1]
    planar = parse_scene(dict(HEAD, name="flat", space="planar",
                              body={"polygon": [[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]]}),
                         tmp_path / "flat.toml")
    with pytest.raises(InvalidInputError, match="spatial scenes"):
        viewer.write_viewer(tmp_path / "a.html", planar)
    with pytest.raises(InvalidInputError, match="unknown viewer format"):
        viewer.write_viewer(tmp_path / "a.png", scene, motion)
    with pytest.raises(InvalidInputError, match="samples"):
        viewer.write_viewer(tmp_path / "a.html", scene, motion, samples=1)
    with pytest.raises(InvalidInputError, match="obstacle"):
        viewer.write_viewer(tmp_path / "a.html", scene, motion, witness={"t_hit": 1.0, "obstacle": 5})
    with pytest.raises(InvalidInputError, match="outside"):
        viewer.write_viewer(tmp_path / "a.html", scene, motion, witness={"t_hit": 3.0})
    with pytest.raises(InvalidInputError, match="swept"):
        viewer.write_viewer(tmp_path / "a.html", scene, motion, swept="mesh")
    assert not (tmp_path / "a.html").exists()
    # without a motion: the scene alone, no path to follow
    still = viewer.write_viewer(tmp_path / "still.html", scene)
    assert still.objects == ("obstacles", "body", "workspace") and still.frames == 1
