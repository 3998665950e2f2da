"""What the picture files show, read back from their pixels: dimensions, not blank, the contact
witness (its magenta, used by nothing else) where an independent computation puts the contact,
the obstacle hit highlighted, a 1 mm wall visible in a 100 m strip, four-bar links on the
sphere as great-circle arcs, the swept region of a sweep's thumbnail; and the drawing helpers
(mesh simplification for drawing, progress lines) against closed forms.

Where a data point lands in a PNG is computed from the figure caught on its way to disk
(``figure_io.save_figure``): its axes' transforms at the saving resolution, shifted by the
tight bounding box the file is cropped to; the file's size must match that box.
"""

from __future__ import annotations

import io
import re
from pathlib import Path

import numpy as np
import pytest
from PIL import Image
from scipy import ndimage

from ratmotion.pictures import figure_io

ROOT = Path(__file__).resolve().parent.parent
SCENES = ROOT / "scenes"
MAGENTA = (255, 0, 255)


@pytest.fixture
def figures(monkeypatch):
    """The figures drawn during a test (each still saved to its paths)."""
    caught = []
    original = figure_io.save_figure

    def catch(fig, paths):
        caught.append(fig)
        original(fig, paths)

    monkeypatch.setattr(figure_io, "save_figure", catch)
    return caught


class Png:
    """A PNG written from ``fig``, with the map from data points of its axes to pixels."""

    def __init__(self, fig, data: bytes | Path):
        from matplotlib.backends.backend_agg import FigureCanvasAgg

        raw = data if isinstance(data, bytes) else Path(data).read_bytes()
        assert raw.startswith(b"\x89PNG\r\n\x1a\n")
        self.rgb = np.asarray(Image.open(io.BytesIO(raw)).convert("RGB")).astype(int)
        self.fig = fig
        self.dpi = figure_io.SAVE_DPI
        fig.set_dpi(self.dpi)  # the layout of the save stands (it is the same at any dpi)
        self.box = fig.get_tightbbox(FigureCanvasAgg(fig).get_renderer()).padded(0.1)
        h, w = self.rgb.shape[:2]
        assert abs(w - self.box.width * self.dpi) <= 1.5 and abs(h - self.box.height * self.dpi) <= 1.5

    def pixel(self, ax, xy) -> np.ndarray:
        """(column, row) of data points (k, 2) of ``ax``."""
        d = ax.transData.transform(np.atleast_2d(np.asarray(xy, float)))
        return np.c_[d[:, 0] - self.box.x0 * self.dpi, self.box.y1 * self.dpi - d[:, 1]]

    def data(self, ax, colrow) -> np.ndarray:
        """Data point of ``ax`` at a (column, row) of the file."""
        c = np.atleast_2d(np.asarray(colrow, float))
        d = np.c_[c[:, 0] + self.box.x0 * self.dpi, self.box.y1 * self.dpi - c[:, 1]]
        return ax.transData.inverted().transform(d)

    def window(self, ax) -> tuple[slice, slice]:
        """Rows and columns of the file inside ``ax``."""
        e = ax.get_window_extent()
        c0, c1 = e.x0 - self.box.x0 * self.dpi, e.x1 - self.box.x0 * self.dpi
        r0, r1 = self.box.y1 * self.dpi - e.y1, self.box.y1 * self.dpi - e.y0
        return slice(int(np.ceil(r0)) + 1, int(r1) - 1), slice(int(np.ceil(c0)) + 1, int(c1) - 1)

    def mask(self, rgb, tol: int = 40) -> np.ndarray:
        return np.all(np.abs(self.rgb - np.asarray(rgb)) <= tol, axis=-1)

    def blobs(self, ax, rgb, tol: int = 40) -> list[np.ndarray]:
        """Centroids (column, row) of the connected areas of colour ``rgb`` inside ``ax``."""
        rows, cols = self.window(ax)
        m = np.zeros(self.rgb.shape[:2], bool)
        m[rows, cols] = self.mask(rgb, tol)[rows, cols]
        lab, n = ndimage.label(m)
        return [np.array(ndimage.center_of_mass(m, lab, k))[::-1] for k in range(1, n + 1)]

    def not_blank(self) -> None:
        flat = self.rgb.reshape(-1, 3)
        assert len(np.unique(flat[:: max(len(flat) // 20000, 1)], axis=0)) > 40
        assert (flat.sum(axis=1) < 600).mean() > 0.02  # more than a white page


def panel(fig, start: str):
    (ax,) = [a for a in fig.axes if a.get_title().startswith(start)]
    return ax


def test_thin_wall_collision_shows_the_contact_the_wall_and_a_zoom(figures):
    """The batch thumbnail of a check row that collides (what ``ratmotion batch`` draws)."""
    import shapely
    from shapely.geometry import Polygon, box

    from ratmotion.pictures.thumbnails import batch_picture
    from ratmotion.planning.scene.loader import load_scene
    from ratmotion.planning.tasks.results import check_scene

    scene = load_scene(SCENES / "thin_wall.toml")
    check = check_scene(scene)
    cert = check.certificate
    assert cert.verdict == "collision" and cert.obstacle == 0
    png = batch_picture(scene, check.motion, "thin-wall: collision", check)
    (fig,) = figures
    pic = Png(fig, png)
    pic.not_blank()
    main, zoom = panel(fig, "the motion"), panel(fig, "first contact")
    labels = set(main.get_legend_handles_labels()[1])
    assert {"obstacle hit", f"body at t_free = {cert.t_free:.6g}",
            f"body at t_hit = {cert.t_hit:.6g}", "contact witness"} <= labels
    # independently: the plate at t_hit (its corners moved by the motion) meets the wall there
    plate = np.array(scene.body.polygon, float)
    corners = check.motion.transform_points(np.array([cert.t_hit]), plate)[0]
    wall = box(49.932, 1.0, 49.933, 6.0)
    meet = Polygon(corners).intersection(wall)
    assert not meet.is_empty
    red_pixels = pic.mask((176, 0, 0), 50)  # the hit obstacle's edge colour
    for ax in (main, zoom):
        (blob,) = pic.blobs(ax, MAGENTA, tol=30)  # the witness, once per panel
        at = pic.data(ax, blob)[0]
        per_pixel = np.ptp(ax.get_xlim()) / ax.get_window_extent().width
        assert shapely.distance(meet, shapely.Point(at)) < 3 * per_pixel, (at, per_pixel)
        # the wall (the obstacle hit) shows as a red line over its height, away from the body
        rows, cols = pic.window(ax)
        ys = np.linspace(1.2, 6.0, 40) if ax is main else np.linspace(*ax.get_ylim(), 40)
        px = pic.pixel(ax, np.c_[np.full_like(ys, 49.9325), ys]).round().astype(int)
        inside = ((px[:, 1] > rows.start) & (px[:, 1] < rows.stop)
                  & (np.hypot(*(px - blob).T) > 14))  # not under the witness's star
        red = [red_pixels[r, c - 1:c + 2].any() for c, r in px[inside]]
        assert inside.sum() >= 5 and np.mean(red) > 0.9
    factor = np.ptp(main.get_xlim()) / np.ptp(zoom.get_xlim())
    assert factor > 50  # the zoom shows the 0.3 plate at the wall


SPATIAL_HIT = '''format = "ratmotion-scene/1"
name = "box-into-ball"
space = "spatial"
[body]
box = [0.4, 0.3, 0.2]
[[obstacles]]
sphere = 0.5
pose = [2.5, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0]
[motion]
poses = [[0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0], [1.5, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0],
         [3.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0]]
'''


def oblique_projection(title: str) -> np.ndarray:
    """The (2, 3) projection of an oblique panel from its title's azimuth and elevation: the
    viewer in direction (cos e cos a, cos e sin a, sin e), right (-sin a, cos a, 0), up the
    direction toward the viewer crossed with right."""
    a, e = np.radians([float(x) for x in re.findall(r"(-?\d+) deg", title)])
    toward = np.array([np.cos(e) * np.cos(a), np.cos(e) * np.sin(a), np.sin(e)])
    right = np.array([-np.sin(a), np.cos(a), 0.0])
    return np.stack([right, np.cross(toward, right)])


def test_spatial_collision_marks_the_contact_in_every_view(tmp_path, figures):
    from ratmotion.pictures.spatial import OBLIQUE_PREFIX, SPATIAL_VIEWS
    from ratmotion.pictures.task_pictures import draw_check
    from ratmotion.planning.scene.loader import load_scene
    from ratmotion.planning.tasks.results import check_scene

    path = tmp_path / "hit.toml"
    path.write_text(SPATIAL_HIT)
    scene = load_scene(path)
    check = check_scene(scene)
    assert check.certificate.verdict == "collision"
    png = tmp_path / "hit.png"
    draw_check([png], scene, check, layout="grid", progress=False)
    (fig,) = figures
    pic = Png(fig, png)
    pic.not_blank()
    # the box (half length 0.2) moves along x into the ball of radius 0.5 about (2.5, 0, 0):
    # the first contact is the ball's nearest point, (2, 0, 0)
    contact = np.array([2.0, 0.0, 0.0])
    panels = [(panel(fig, name), np.eye(3)[[i, j]]) for name, i, j in SPATIAL_VIEWS]
    oblique = panel(fig, OBLIQUE_PREFIX)
    panels.append((oblique, oblique_projection(oblique.get_title())))
    for ax, proj in panels:
        (blob,) = pic.blobs(ax, MAGENTA, tol=30)
        want = pic.pixel(ax, proj @ contact)[0]
        assert np.hypot(*(blob - want)) < 5, (ax.get_title(), blob, want)
    # the ball is highlighted as the obstacle hit: red where nothing moves over it
    top = panels[0][0]
    c, r = pic.pixel(top, [2.5, 0.38])[0].round().astype(int)
    red, green, blue = pic.rgb[r, c]
    assert red - green > 50 and red - blue > 50


def test_fourbar_links_are_great_circle_arcs_on_the_sphere(tmp_path, figures):
    from ratmotion.motions.fourbar import SphericalFourBar
    from ratmotion.motions.quaternion import quaternion_to_matrix
    from ratmotion.pictures.fourbar_sphere import draw_fourbar

    a, b, c, g = np.radians([25.0, 65.0, 55.0, 70.0])
    lk = SphericalFourBar.from_link_angles(a, b, c, g)
    lp = lk.loops()[0]
    q = lk.loop_positions(lp, np.linspace(0.05, 0.6, 6) * lp.period)
    png = tmp_path / "fb.png"
    draw_fourbar(lk, q, png)
    (fig,) = figures
    (ax,) = fig.axes
    lines = {ln.get_label(): ln for ln in ax.lines}
    # the orthographic projection, recovered from where the given positions and fixed pivots
    # are drawn (their 3-D places are known): P (2 x 3) with orthonormal rows
    cpt = (lk.p1 + lk.p2) / np.linalg.norm(lk.p1 + lk.p2)
    given3 = quaternion_to_matrix(q) @ cpt
    drawn = [ln for ln in ax.lines if ln.get_color() == "tab:orange" or ln.get_label() == "given positions"]
    given2 = np.concatenate([np.c_[ln.get_xdata(), ln.get_ydata()] for ln in drawn])
    pivots2 = np.c_[lines["fixed pivots"].get_xdata(), lines["fixed pivots"].get_ydata()]
    assert len(given2) == len(given3) and len(pivots2) == 2  # all in front: drawn once
    known3 = np.concatenate([given3, np.stack([lk.m1, lk.m2])])
    known2 = np.concatenate([given2, pivots2])
    P = np.linalg.lstsq(known3, known2, rcond=None)[0].T
    np.testing.assert_allclose(P @ P.T, np.eye(2), atol=1e-9)
    v = np.cross(P[0], P[1])
    for name in ("fixed link", "driving link", "coupler", "driven link"):
        xy = np.c_[lines[name].get_xdata(), lines[name].get_ydata()]  # the front part (solid)
        ok = np.isfinite(xy).all(axis=1)
        inner = ok.copy()  # without the samples just past the rim that join it to the back
        inner[1:] &= ok[:-1]
        inner[:-1] &= ok[1:]
        xy = xy[inner]
        r2 = (xy ** 2).sum(axis=1)
        assert len(xy) > 10 and r2.max() <= 1 + 1e-9  # inside the sphere's disc
        lifted = xy @ P + np.sqrt(np.clip(1 - r2, 0, None))[:, None] * v  # back onto the sphere
        n = np.cross(lifted[0], lifted[-1])
        n /= np.linalg.norm(n)
        # on the great circle through its ends: an arc (a chord's points, lifted, leave it)
        assert np.abs(lifted @ n).max() < 1e-6, name
    np.testing.assert_allclose(pivots2, np.stack([lk.m1, lk.m2]) @ P.T, atol=1e-9)
    # in the file: the driving link's blue lies inside the sphere's disc
    pic = Png(fig, png)
    pic.not_blank()
    centre = pic.pixel(ax, [0.0, 0.0])[0]
    radius = np.hypot(*(pic.pixel(ax, [1.0, 0.0])[0] - centre))
    rows, cols = pic.window(ax)
    blue = np.zeros(pic.rgb.shape[:2], bool)
    blue[rows, cols] = pic.mask((31, 119, 180), 25)[rows, cols]
    rr, cc = np.nonzero(blue)
    assert len(rr) > 30
    assert np.hypot(cc - centre[0], rr - centre[1]).max() <= radius + 3


def test_batch_thumbnail_of_a_sweep_shows_the_swept_region(figures):
    from ratmotion.pictures.thumbnails import batch_picture
    from ratmotion.planning.scene.loader import load_scene
    from ratmotion.planning.tasks.results import sweep_scene

    scene = load_scene(SCENES / "collision.toml")
    sweep = sweep_scene(scene, rel_gap=0.3)
    swept = batch_picture(scene, sweep.motion, "collision", sweep)
    (sweep_fig,) = figures
    # the sweep's thumbnail: its deep orange (the inner bound, over whatever lies under it)
    # covers the inner bound's share of the view
    pic = Png(sweep_fig, swept)
    (ax,) = [a for a in sweep_fig.axes if a.get_title()]
    rows, cols = pic.window(ax)
    r, g, b = np.moveaxis(pic.rgb[rows, cols], -1, 0)
    share = ((r > 200) & (r - b > 100) & (g > 120)).mean()
    x0, x1 = ax.get_xlim()
    y0, y1 = ax.get_ylim()
    want = sweep.result.lower_region.area / ((x1 - x0) * (y1 - y0))
    assert share == pytest.approx(want, rel=0.2)


def test_simplified_meshes_keep_their_shape():
    import trimesh

    from ratmotion.pictures.mesh_views import ORTHOGRAPHIC_VIEWS, DrawMesh, shaded_faces, MeshStyle

    sphere = trimesh.creation.icosphere(subdivisions=5, radius=1.0)  # 20480 faces
    d = DrawMesh.from_mesh(sphere, max_faces=1500)
    assert d.source_faces == 20480 and len(d.faces) <= 1500 and d.closed
    r = np.linalg.norm(d.vertices[np.unique(d.faces)], axis=1)
    assert r.max() <= 1 + 1e-9 and r.min() > 0.93
    for view in ORTHOGRAPHIC_VIEWS:  # the faces seen cover the unit disc once
        tri, rgba, _ = shaded_faces(d, view, MeshStyle("grey"))
        a, b = tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]
        area = 0.5 * np.abs(a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0]).sum()
        assert area == pytest.approx(np.pi, rel=0.04)
        assert np.all((rgba[:, :3] >= 0) & (rgba[:, :3] <= 1))


def test_progress_lines_only_for_slow_pictures(monkeypatch):
    now = [0.0]
    monkeypatch.setattr(figure_io, "_now", lambda: now[0])
    out = io.StringIO()
    prog = figure_io.Progress("p", stream=out)
    now[0] = 0.5
    prog.step("quick step")  # silent: under two seconds
    now[0] = 2.5
    prog.step("slow step")
    now[0] = 3.0
    prog.done()
    assert out.getvalue().splitlines() == ["picture p: slow step (2.5 s)", "picture p: written (3.0 s)"]
    now[0] = 0.0
    fast = figure_io.Progress("f", stream=out)
    now[0] = 1.0
    fast.step("x")
    fast.done()
    quiet = figure_io.Progress("q", stream=out, enabled=False)
    now[0] = 9.0
    quiet.step("x", big=True)
    quiet.done()
    assert len(out.getvalue().splitlines()) == 2  # neither the quick nor the silent one spoke
