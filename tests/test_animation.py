"""Animations (ratmotion.pictures: animation, fourbar_animation, and frames, encoders and
frame_drawing beneath them): the frame schedule against closed forms, and the
GIF as pillow reads it back: frame count and size within their budgets, frames that differ, the
body's pixels where the motion puts it (centroid of body-coloured pixels against the start and
goal poses mapped by the frame's pixel map, itself checked on an obstacle's pixels), the trail
covering what the body swept and nothing else, the contact marked."""

from __future__ import annotations

import math

import numpy as np
import pytest
from PIL import Image

from ratmotion.errors import InvalidInputError
from ratmotion.pictures import animation as anim
from ratmotion.pictures import encoders, fourbar_animation, frame_drawing
from ratmotion.pictures.frames import FPS, MAX_FRAMES, frame_schedule
from ratmotion.pictures.picture_inputs import reported_contact
from ratmotion.planning.planner.timing import Retiming
from ratmotion.planning.scene.loader import parse_scene
from ratmotion.planning.scene.motion import scene_motion

HEAD = {"format": "ratmotion-scene/1"}
#: planar: a unit square from (1, 3) to (9, 3) in 2 s, turning by 1 rad; one obstacle above
PLANAR = dict(HEAD, name="anim-planar", space="planar",
              workspace={"bounds": [[0.0, 0.0], [10.0, 7.0]]},
              body={"polygon": [[-0.5, -0.5], [0.5, -0.5], [0.5, 0.5], [-0.5, 0.5]]},
              obstacles=[{"polygon": [[4.0, 5.0], [6.0, 5.0], [6.0, 6.5], [4.0, 6.5]]}],
              motion={"poses": [[1.0, 3.0, 0.0], [5.0, 3.0, 0.5], [9.0, 3.0, 1.0]],
                      "times": [0.0, 1.0, 2.0]})
#: spatial: a 0.4 cube from (-1, 0, 0) to (1, 0, 0) in 2 s, an obstacle beside the path
SPATIAL = dict(HEAD, name="anim-spatial", space="spatial",
               workspace={"bounds": [[-2.0, -1.0, -1.0], [2.0, 1.0, 1.0]]},
               body={"box": [0.4, 0.4, 0.4]},
               obstacles=[{"box": [0.3, 0.3, 0.3], "pose": [0.0, 0.7, 0.0, 0.0, 0.0, 0.0, 1.0]}],
               motion={"poses": [[-1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0],
                                 [0.0, 0.0, 0.1, 0.0, 0.0, 0.0, 1.0],
                                 [1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0]],
                       "times": [0.0, 1.0, 2.0]})
BODY = np.array(anim.COLORS["body"]) * 255
TRAIL_SEEN = 255 * ((1 - anim.TRAIL_ALPHA) + anim.TRAIL_ALPHA * np.array(anim.COLORS["trail"]))


def scene_of(doc, tmp_path):
    scene = parse_scene(doc, tmp_path / f"{doc['name']}.toml")
    return scene, scene_motion(scene)[0]


def frames_of(path) -> list[np.ndarray]:
    im = Image.open(path)
    out = []
    for k in range(im.n_frames):
        im.seek(k)
        out.append(np.asarray(im.convert("RGB"), dtype=float))
    return out


def centroid(mask: np.ndarray) -> np.ndarray:
    rows, cols = np.nonzero(mask)
    return np.array([cols.mean(), rows.mean()])


def largest_blob(mask: np.ndarray) -> np.ndarray:
    """The largest 4-connected component of a boolean image."""
    from scipy import ndimage

    labels, n = ndimage.label(mask)
    sizes = ndimage.sum(mask, labels, index=np.arange(1, n + 1))
    return labels == 1 + int(np.argmax(sizes))


def body_pixels(frame: np.ndarray) -> np.ndarray:
    """Pixels of the body's colour (shaded: the same hue, 0.45 to 1 times as bright)."""
    r, g, b = frame[..., 0], frame[..., 1], frame[..., 2]
    hue = (r > 0.4 * BODY[0]) & (np.abs(g / np.maximum(r, 1) - BODY[1] / BODY[0]) < 0.08) & (b < 0.3 * r)
    return hue


def pixel(a: encoders.Animation, xy) -> np.ndarray:
    return a.to_pixels @ np.r_[np.asarray(xy, float), 1.0]


# ---------------------------------------------------------------------------------------------
# the schedule


class _Range:
    def __init__(self, a: float, b: float) -> None:
        self.t_range = (a, b)


def test_schedule_is_uniform_in_the_parameter_at_the_natural_rate():
    s = frame_schedule(_Range(1.0, 4.0))  # 3 s at 20 fps: 61 frames of 50 ms
    assert len(s) == 61 and s.frame_ms == 50 and s.fps == 20.0 and s.timing == "parameter"
    np.testing.assert_allclose(s.parameters, np.linspace(1.0, 4.0, 61), atol=1e-12)
    np.testing.assert_allclose(s.times, np.linspace(0.0, 3.0, 61), atol=1e-12)
    assert not s.parameters.flags.writeable
    # short motions last 2 s, long ones 10 s; the budget lowers the rate, never the duration
    short = frame_schedule(_Range(0.0, 0.5))
    assert short.playback == 2.0 and len(short) == 41 and short.duration == 0.5
    long = frame_schedule(_Range(0.0, 60.0))
    assert long.playback == 10.0 and len(long) == MAX_FRAMES
    assert long.frame_ms == 10 * round(10000 / (MAX_FRAMES - 1) / 10)
    few = frame_schedule(_Range(0.0, 3.0), frames=7)
    assert len(few) == 7 and few.frame_ms == 500  # 6 intervals over 3 s


def test_schedule_follows_a_retiming_in_time():
    # s(t) = t^2 / 2 on [0, 2] (constant sddot = 1): frames equally spaced in t
    rt = Retiming(np.array([0.0, 2.0]), np.array([0.0, 2.0]), np.array([0.0, 2.0]),
                  np.array([1.0]), 2.0, False)
    for result in (rt, {"timing": {"retiming": rt.as_dict()}}):
        s = frame_schedule(_Range(0.0, 2.0), result=result, frames=9, duration=4.0)
        t = np.linspace(0.0, 2.0, 9)
        assert s.timing == "retimed" and s.duration == 2.0 and s.frame_ms == 500
        np.testing.assert_allclose(s.times, t, atol=1e-12)
        np.testing.assert_allclose(s.parameters, t**2 / 2, atol=1e-12)


@pytest.mark.parametrize("kw, word", [({"frames": 1}, "frames"), ({"fps": 0}, "fps"),
                                      ({"duration": -1.0}, "duration"),
                                      ({"result": {"timing": {"retiming": {"t": [0.0]}}}}, "retiming")])
def test_schedule_refuses_bad_options(kw, word):
    with pytest.raises(InvalidInputError, match=word):
        frame_schedule(_Range(0.0, 1.0), **kw)


def test_view_direction_and_basis():
    rng = np.random.default_rng(0)
    flat = np.c_[rng.uniform(-1, 1, (200, 2)), np.zeros(200)]  # spread in x-y: seen from the top
    d = frame_drawing.view_direction(flat)
    assert d[2] > 0.97
    line = np.c_[np.linspace(-1, 1, 50), np.zeros((50, 2))]  # along x: seen across it
    assert abs(frame_drawing.view_direction(line)[0]) < 0.05
    for direction in ([0.3, -0.5, 0.8], [0.0, 0.0, 1.0], [1.0, 0.0, 0.0]):
        B = frame_drawing.view_basis(direction)
        np.testing.assert_allclose(B @ B.T, np.eye(3), atol=1e-12)
        np.testing.assert_allclose(np.cross(B[0], B[1]), B[2], atol=1e-12)
        np.testing.assert_allclose(B[2], np.array(direction) / np.linalg.norm(direction), atol=1e-12)


# ---------------------------------------------------------------------------------------------
# planar GIFs


def test_planar_gif_frames_size_and_body_path(tmp_path):
    scene, motion = scene_of(PLANAR, tmp_path)
    out = tmp_path / "a.gif"
    a = anim.write_animation(out, scene, motion, frames=12, dpi=40, max_bytes=400_000)
    frames = frames_of(out)
    assert a.frames == len(frames) == 12 and a.bytes == out.stat().st_size <= 400_000
    assert frames[0].shape == (a.height, a.width, 3)
    assert all(np.any(f != g) for f, g in zip(frames, frames[1:]))  # every frame moves
    # the pixel map, checked on the obstacle (the largest grey blob, away from body and trail)
    grey = np.all(np.abs(frames[0] - 255 * np.array(anim.COLORS["obstacle"])) < 14, axis=2)
    np.testing.assert_allclose(centroid(largest_blob(grey)), pixel(a, [5.0, 5.75]), atol=1.0)
    # the body (a square about its reference point) at the start and goal poses
    px = abs(a.to_pixels[0, 0])  # pixels per scene unit
    for k, xy in ((0, [1.0, 3.0]), (-1, [9.0, 3.0])):
        mask = largest_blob(body_pixels(frames[k]))
        assert 0.5 * px**2 < mask.sum() < 1.1 * px**2
        np.testing.assert_allclose(centroid(mask), pixel(a, xy), atol=1.0)
    # the frames are the schedule's, at the motion's timing: positions of the reference point
    M = motion(a.parameters)
    ref = M[:, 1:, 0] / M[:, :1, 0]
    mid = len(frames) // 2
    np.testing.assert_allclose(centroid(largest_blob(body_pixels(frames[mid]))), pixel(a, ref[mid]), atol=1.5)
    # the trail: the swept strip behind the body, nothing away from it
    def seen(frame, xy):
        c, r = np.round(pixel(a, xy)).astype(int)
        return frame[r, c]
    assert np.all(np.abs(seen(frames[0], [5.3, 3.3]) - 255) < 8)  # not swept yet
    np.testing.assert_allclose(seen(frames[-1], [5.3, 3.3]), TRAIL_SEEN, atol=12)
    assert np.all(np.abs(seen(frames[-1], [5.3, 1.2]) - 255) < 8)  # never swept


def test_planar_contact_is_marked(tmp_path):
    scene, motion = scene_of(PLANAR, tmp_path)
    out = tmp_path / "c.gif"
    a = anim.write_animation(out, scene, motion, frames=8, dpi=40, trail=False,
                             result={"t_hit": 1.0, "obstacle": 0})
    frames = frames_of(out)
    red = 255 * np.array(anim.COLORS["contact"])

    def reds(f):
        return np.all(np.abs(f - red) < 40, axis=2)
    # the obstacle hit is outlined in red from the start
    rows, cols = np.nonzero(reds(frames[0]))
    x0, y0 = pixel(a, [4.0, 6.5])
    x1, y1 = pixel(a, [6.0, 5.0])
    assert len(rows) and np.all((cols > x0 - 3) & (cols < x1 + 3) & (rows > y0 - 3) & (rows < y1 + 3))
    # the body at the contact time, outlined from the frame at t_hit on: around the pose at t = 1
    last = reds(frames[-1]) & ~reds(frames[0])
    M = motion(np.array([1.0]))[0]
    np.testing.assert_allclose(centroid(last), pixel(a, M[1:, 0] / M[0, 0]), atol=2.0)
    assert a.timing == "parameter"


# ---------------------------------------------------------------------------------------------
# spatial GIFs


def test_spatial_gif_seen_from_above_moves_the_body(tmp_path):
    scene, motion = scene_of(SPATIAL, tmp_path)
    out = tmp_path / "s.gif"
    a = anim.write_animation(out, scene, motion, frames=10, dpi=40, direction=[0.0, 0.0, 1.0])
    frames = frames_of(out)
    assert a.frames == len(frames) == 10 and a.bytes <= encoders.MAX_BYTES
    np.testing.assert_allclose(a.view, np.eye(3), atol=1e-12)  # e1 = x, e2 = y, d = z
    for k, xy in ((0, [-1.0, 0.0]), (-1, [1.0, 0.0])):
        mask = largest_blob(body_pixels(frames[k]))
        assert mask.sum() > 20
        np.testing.assert_allclose(centroid(mask), pixel(a, xy), atol=1.0)
    # the default view: the motion runs along x, so it is seen across x
    b = anim.write_animation(tmp_path / "d.gif", scene, motion, frames=4, dpi=30)
    assert abs(b.view[2, 0]) < 0.12 and b.view[2, 2] > 0


class _Noise:
    """A stand-in renderer: ``frames`` frames of random pixels (which no palette compresses),
    ``dpi / 10`` pixels a side, so that a GIF's size goes with dpi squared times frames."""

    def __init__(self, dpi: float, frames: int) -> None:
        side = int(dpi / 10) * 4
        rng = np.random.default_rng(1)
        self.images = rng.integers(0, 256, (frames, side, side, 3), dtype=np.uint8)
        self.to_pixels = np.eye(2, 3)
        self.calls = []

    def frame(self, i: int) -> np.ndarray:
        return self.images[i]

    def close(self) -> None:
        pass


def test_size_limit_lowers_the_resolution_then_the_frames_then_refuses(tmp_path):
    made = []

    def make(dpi, n):
        made.append((dpi, n))
        return _Noise(dpi, n), frame_schedule(_Range(0.0, 1.0), frames=n)

    big = encoders._write_frames(tmp_path / "big.gif", ".gif", make, 20, 100.0, 10**9)
    assert (big.frames, big.dpi, big.width) == (20, 100.0, 40) and made == [(100.0, 20)]
    # a quarter of the size: the resolution goes down, the frames stay
    made.clear()
    small = encoders._write_frames(tmp_path / "small.gif", ".gif", make, 20, 100.0, big.bytes // 4)
    assert small.bytes == (tmp_path / "small.gif").stat().st_size <= big.bytes // 4
    assert small.frames == 20 and small.dpi < 55 and all(n == 20 for _, n in made)
    assert [d for d, _ in made] == sorted((d for d, _ in made), reverse=True)
    # below what the lowest resolution gives: fewer frames, never fewer than MIN_FRAMES
    made.clear()
    at_min = encoders._write_frames(tmp_path / "few.gif", ".gif", make, 40, 100.0, big.bytes // 8)
    assert at_min.dpi == encoders.MIN_DPI and encoders.MIN_FRAMES <= at_min.frames < 40
    assert at_min.bytes <= big.bytes // 8
    with pytest.raises(InvalidInputError, match="max_bytes = 100"):
        encoders._write_frames(tmp_path / "none.gif", ".gif", make, 20, 100.0, 100)
    assert not (tmp_path / "none.gif").exists()


def test_bad_targets_and_inputs(tmp_path):
    scene, motion = scene_of(PLANAR, tmp_path)
    with pytest.raises(InvalidInputError, match="unknown animation format"):
        anim.write_animation(tmp_path / "a.png", scene, motion)
    spatial, smotion = scene_of(SPATIAL, tmp_path)
    with pytest.raises(InvalidInputError, match="motion"):
        anim.write_animation(tmp_path / "a.gif", scene, smotion)
    with pytest.raises(InvalidInputError, match="direction"):
        anim.write_animation(tmp_path / "a.gif", spatial, smotion, direction=[0.0, 0.0, 0.0])
    with pytest.raises(InvalidInputError, match="max_bytes"):
        anim.write_animation(tmp_path / "a.gif", scene, motion, max_bytes=0)
    assert not (tmp_path / "a.gif").exists()
    assert math.isclose(FPS, 20.0)


# ---------------------------------------------------------------------------------------------
# what results say about a contact


def test_mp4_decodes_to_the_gif_frames(tmp_path):
    """The MP4 (imageio-ffmpeg, a dependency: always available) decoded by ffmpeg itself: the
    frame count, an even frame size covering the GIF's, the frame rate, and every frame close to
    the GIF's frame of the same schedule (H.264 is lossy: mean difference a few levels)."""
    import imageio_ffmpeg

    assert encoders.mp4_available()
    scene, motion = scene_of(PLANAR, tmp_path)
    g = anim.write_animation(tmp_path / "a.gif", scene, motion, frames=6, dpi=40)
    m = anim.write_animation(tmp_path / "a.mp4", scene, motion, frames=6, dpi=40)
    assert m.bytes == (tmp_path / "a.mp4").stat().st_size > 0 and (m.width, m.height) == (g.width, g.height)
    reader = imageio_ffmpeg.read_frames(str(tmp_path / "a.mp4"))
    meta = next(reader)
    W, H = meta["size"]
    assert (W, H) == (g.width + g.width % 2, g.height + g.height % 2)
    gif_ms = Image.open(tmp_path / "a.gif").info["duration"]  # the GIF's frame time, at the motion's timing
    assert meta["fps"] == pytest.approx(1000.0 / gif_ms, rel=0.01)
    decoded = [np.frombuffer(b, np.uint8).reshape(H, W, 3)[:g.height, :g.width].astype(float) for b in reader]
    want = frames_of(tmp_path / "a.gif")
    assert len(decoded) == len(want) == 6
    diffs = [np.abs(d - w).mean() for d, w in zip(decoded, want)]
    assert max(diffs) < 6.0, diffs
    # and frames differ from each other (a broken pipe repeating one frame would not)
    assert min(np.abs(a - b).mean() for a, b in zip(decoded, decoded[1:])) > 0.05


def test_contact_of_checks_plans_and_documents(tmp_path):
    from types import SimpleNamespace

    from ratmotion.planning.tasks.results import check_scene

    doc = dict(PLANAR, name="anim-hit", obstacles=[{"polygon": [[4.5, 2.0], [5.5, 2.0], [5.5, 4.0],
                                                                [4.5, 4.0]]}])
    check = check_scene(parse_scene(doc, tmp_path / "hit.toml"))
    cert = check.certificate
    assert cert.verdict == "collision" and 0.0 < cert.t_hit < 1.0  # the body reaches x = 4 first
    assert reported_contact(check) == reported_contact(cert) == (cert.t_hit, cert.obstacle) and cert.obstacle == 0
    assert reported_contact(check.payload()) == (cert.t_hit, 0)
    assert reported_contact({"verdict": "free", "t_hit": None}) is None
    assert reported_contact({"verdict": "undecided", "t_hit": 0.5}) is None
    plan = SimpleNamespace(verdict="no_path", collisions=((None, None), (0.25, 2)))
    assert reported_contact(plan) == (0.25, 2)
    assert reported_contact(SimpleNamespace(verdict="free", collisions=((0.25, 2),))) is None
    assert reported_contact({"verdict": "budget", "collisions": [{"t_hit": 0.5, "obstacle": 1}]}) == (0.5, 1)
    with pytest.raises(InvalidInputError, match="t_hit"):
        reported_contact({"t_hit": "soon"})


# ---------------------------------------------------------------------------------------------
# spherical four-bars


def test_fourbar_animation_follows_the_coupler_point(tmp_path):
    from scipy.spatial.transform import Rotation

    from ratmotion.motions.fourbar import SphericalFourBar

    linkage = SphericalFourBar.from_link_angles(0.5, 1.0, 1.1, 1.2)
    loop = linkage.loops()[0]
    given = linkage.loop_positions(loop, np.array([0.1, 0.3, 0.5]))
    out = tmp_path / "f.gif"
    a = fourbar_animation.write_fourbar_animation(out, linkage, given, frames=9, dpi=40, duration=2.0)
    frames = frames_of(out)
    assert a.frames == len(frames) == 9 and a.frame_ms == 250 and a.bytes <= encoders.MAX_BYTES
    c = (linkage.p1 + linkage.p2) / np.linalg.norm(linkage.p1 + linkage.p2)
    point = 255 * np.array(fourbar_animation.FOURBAR_COLORS["point"])
    checked = 0
    for k in range(9):  # one cycle from the first given position: u = 0.1 + k / 8
        q = linkage.loop_positions(loop, np.array([0.1 + k / 8]))[0]
        p = a.view @ Rotation.from_quat(q).apply(c)
        if p[2] < 0.2:  # behind the sphere (or near its rim): drawn hollow
            continue
        mask = largest_blob(np.all(np.abs(frames[k] - point) < 40, axis=2))
        np.testing.assert_allclose(centroid(mask), pixel(a, p[:2]), atol=1.0)
        checked += 1
    assert checked >= 3
    # the first frame's coupler point is the first given position's
    np.testing.assert_allclose(a.parameters[0], 0.1, atol=1e-6)


def test_decimate_keeps_the_shape_with_fewer_faces():
    import trimesh

    sphere = trimesh.creation.icosphere(subdivisions=5)  # 20480 faces
    V, F = frame_drawing.decimate(sphere.vertices, sphere.faces, 2000)
    assert 200 < len(F) <= 2000 and F.min() >= 0 and F.max() < len(V)
    assert np.all((F[:, 0] != F[:, 1]) & (F[:, 1] != F[:, 2]) & (F[:, 0] != F[:, 2]))
    assert np.abs(np.linalg.norm(V, axis=1) - 1).max() < 0.05  # cluster means near the sphere
    t = V[F]
    outward = np.einsum("ij,ij->i", np.cross(t[:, 1] - t[:, 0], t[:, 2] - t[:, 0]), t.mean(axis=1))
    assert np.mean(outward > 0) > 0.99  # orientation kept
    small = trimesh.creation.box()
    V2, F2 = frame_drawing.decimate(small.vertices, small.faces, 100)
    np.testing.assert_array_equal(F2, small.faces)
