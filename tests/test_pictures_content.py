"""What the picture files show, read back from their pixels: dimensions, not blank, the contact
witness (its magenta, used by nothing else) where an independent computation puts the contact,
the obstacle hit highlighted, a 1 mm wall visible in a 100 m strip, four-bar links on the
sphere as great-circle arcs, the swept region of a sweep's thumbnail; and the drawing helpers
(mesh simplification for drawing, progress lines) against closed forms.

Where a data point lands in a PNG is computed from the figure caught on its way to disk
(``figure_io.save_figure``): its axes' transforms at the saving resolution, shifted by the
tight bounding box the file is cropped to; the file's size must match that box.  A batch
picture is the full picture carrying its thumbnail (the same figure restyled once written):
the full picture's axes are caught as they were when it was written (:class:`Frozen`), the
thumbnail's are the figure's own afterwards, cropped to ``thumbnails.thumbnail_box``.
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
from ratmotion.planning.batch import report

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


class Frozen:
    """What the map from data to pixels needs of a figure as it was written at
    ``figure_io.SAVE_DPI`` (before a thumbnail restyles it): its tight box and, per axes, the
    title, limits, data transform, window extent and legend labels."""

    def __init__(self, fig):
        from types import SimpleNamespace

        from matplotlib.backends.backend_agg import FigureCanvasAgg

        fig.set_dpi(figure_io.SAVE_DPI)
        renderer = FigureCanvasAgg(fig).get_renderer()
        self.box = fig.get_tightbbox(renderer).padded(0.1).frozen()
        self.axes = []
        for ax in fig.axes:
            labels = ax.get_legend_handles_labels()[1]
            extent = ax.get_window_extent(renderer).frozen()
            self.axes.append(SimpleNamespace(
                transData=ax.transData.frozen(), labels=labels,
                get_title=lambda t=ax.get_title(): t, get_xlim=lambda v=ax.get_xlim(): v,
                get_ylim=lambda v=ax.get_ylim(): v, get_window_extent=lambda e=extent: e))


class Png:
    """A PNG written from ``fig``, with the map from data points of its axes to pixels: by
    default the tight box at ``figure_io.SAVE_DPI`` (a full picture), else the given ``dpi``
    and ``box`` (inches)."""

    def __init__(self, fig, data: bytes | Path, *, dpi: float | None = None, box=None):
        from matplotlib.backends.backend_agg import FigureCanvasAgg

        raw = data if isinstance(data, bytes) else Path(data).read_bytes()
        assert raw.startswith(b"\x89PNG\r\n\x1a\n")
        self.rgb = np.asarray(Image.open(io.BytesIO(raw)).convert("RGB")).astype(int)
        self.fig = fig
        self.dpi = figure_io.SAVE_DPI if dpi is None else dpi
        if box is None:
            fig.set_dpi(self.dpi)  # the layout of the save stands (it is the same at any dpi)
            box = fig.get_tightbbox(FigureCanvasAgg(fig).get_renderer()).padded(0.1)
        self.box = box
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
    (ax,) = [a for a in getattr(fig, "axes", fig) if a.get_title().startswith(start)]
    return ax


class DrawnTexts:
    """While the ``with`` block runs, the texts the Agg renderer draws, by figure draw:
    :attr:`last` holds those of the last draw that drew any, as (text, font size in pixels
    of that drawing, Text artist or None, renderer).  Hidden texts and tick labels outside
    the view are not drawn, so they do not count."""

    def __enter__(self):
        from matplotlib.backends.backend_agg import RendererAgg
        from matplotlib.figure import Figure

        self.draws: list[list] = []
        self._draw, self._text = Figure.draw, RendererAgg.draw_text
        draws, draw, text = self.draws, self._draw, self._text

        def figure_draw(fig, renderer):
            draws.append([])
            return draw(fig, renderer)

        def draw_text(renderer, gc, x, y, s, prop, angle, ismath=False, mtext=None):
            if draws and s.strip():
                draws[-1].append((s, prop.get_size_in_points() * renderer.dpi / 72.0, mtext,
                                  renderer))
            return text(renderer, gc, x, y, s, prop, angle, ismath=ismath, mtext=mtext)

        Figure.draw, RendererAgg.draw_text = figure_draw, draw_text
        return self

    def __exit__(self, *exc) -> None:
        from matplotlib.backends.backend_agg import RendererAgg
        from matplotlib.figure import Figure

        Figure.draw, RendererAgg.draw_text = self._draw, self._text

    @property
    def last(self) -> list:
        drawn = [d for d in self.draws if d]
        assert drawn, "no text drawn"
        return drawn[-1]


def caught_batch_picture(scene, motion, title, result):
    """``batch_picture``'s PNG, the full picture's figure as it was written (:class:`Frozen`),
    the figure itself (restyled for the thumbnail, when there is one) and the texts of its
    last drawing (:class:`DrawnTexts`: the thumbnail's, else the full picture's)."""
    from ratmotion.pictures.thumbnails import batch_picture

    written = []
    with DrawnTexts() as drawn, figure_io.on_save(
            lambda fig: written.append((fig, Frozen(fig)))):
        png = batch_picture(scene, motion, title, result)
    ((fig, frozen),) = written
    return png, frozen, fig, drawn.last


def batch_picture_parts(scene, motion, title, result):
    """``batch_picture``'s PNG split into (full picture, thumbnail), the full picture's figure
    as it was written (:class:`Frozen`), the figure restyled for the thumbnail and the texts
    drawn in the thumbnail."""
    from ratmotion.planning.batch.report import split_thumbnail

    png, frozen, fig, texts = caught_batch_picture(scene, motion, title, result)
    full, thumb = split_thumbnail(png)
    assert thumb is not None, "the batch picture carries no thumbnail"
    return full, thumb, frozen, fig, texts


def thumbnail_png_of(fig, thumb: bytes) -> "Png":
    """The thumbnail's pixels with the map of the restyled figure (drawn at its dpi, cropped
    as ``thumbnails.thumbnail_box`` says; closing a figure resets its dpi)."""
    from ratmotion.pictures import thumbnails

    fig.set_dpi(thumbnails.THUMBNAIL_DPI)
    return Png(fig, thumb, dpi=thumbnails.THUMBNAIL_DPI, box=thumbnails.thumbnail_box(fig))


def shown_text_sizes(texts: list, shown_png: bytes) -> list[tuple[str, float, float]]:
    """(text, font size, text height) in CSS pixels where the HTML report shows
    ``shown_png``, for the ``texts`` drawn into it (:attr:`DrawnTexts.last`): font sizes as
    drawn, heights from the Text artists' window extents at the drawing's resolution; pixels
    of the PNG become CSS pixels by the width the page gives the ``<img>`` over the PNG's own
    width.  The PNG must be as high as its figure's tight box at that resolution, give or take
    its margins (0.1 inch a side at most): it is that drawing."""
    from ratmotion.planning.batch.runner import FIELDS

    row = dict.fromkeys(FIELDS)
    row.update(path="s.toml", verdict="collision")
    page = report.rows_to_html([row], {"s.toml": shown_png})
    shown = int(re.search(r'<img [^>]*width="(\d+)"', page).group(1))
    natural, natural_h = Image.open(io.BytesIO(shown_png)).size
    renderer = texts[-1][3]
    fig = next(m for _, _, m, _ in texts if m is not None).get_figure(root=True)
    fig.set_dpi(renderer.dpi)
    tight = fig.get_tightbbox(renderer)
    assert abs(natural_h - tight.height * renderer.dpi) <= 0.25 * renderer.dpi, (
        natural_h, tight.height * renderer.dpi)
    scale = shown / natural
    out = []
    for s, px, mtext, r in texts:
        height = mtext.get_window_extent(r, dpi=r.dpi).height if mtext is not None else px
        out.append((s, px * scale, height * scale))
    return out


def shown_picture(png: bytes) -> bytes:
    """What the HTML report shows for the batch picture ``png``: its thumbnail, else itself."""
    full, thumb = report.split_thumbnail(png)
    return full if thumb is None else thumb


def assert_readable(texts: list, shown_png: bytes) -> None:
    """Every text drawn into ``shown_png`` (``texts``: :attr:`DrawnTexts.last`) at least 10
    CSS pixels high where the HTML report shows it."""
    sizes = shown_text_sizes(texts, shown_png)
    small = [(s, round(px, 1), round(h, 1)) for s, px, h in sizes if px < 10 or h < 10]
    assert not small, small


def test_thin_wall_collision_shows_the_contact_the_wall_and_a_zoom():
    """The batch picture of a check row that collides (what ``ratmotion batch`` draws): the
    full picture and its thumbnail both show the witness at the contact, the wall hit and the
    zoomed panel; the thumbnail's texts are readable at the size the report shows it."""
    import shapely
    from shapely.geometry import Polygon, box

    from ratmotion.planning.scene.loader import load_scene
    from ratmotion.planning.tasks.results import check_scene

    scene = load_scene(SCENES / "thin_wall.toml")
    check = check_scene(scene)
    cert = check.certificate
    assert cert.verdict == "collision" and cert.obstacle == 0
    full, thumb, frozen, fig, texts = batch_picture_parts(scene, check.motion,
                                                          "thin-wall: collision", check)
    # independently: the plate at t_hit (its corners moved by the motion) meets the wall there
    plate = np.array(scene.body.polygon, float)
    corners = check.motion.transform_points(np.array([cert.t_hit]), plate)[0]
    wall = box(49.932, 1.0, 49.933, 6.0)
    meet = Polygon(corners).intersection(wall)
    assert not meet.is_empty
    full_pic = Png(None, full, box=frozen.box)
    main, zoom = panel(frozen, "the motion"), panel(frozen, "first contact")
    assert {"obstacle hit", f"body at t_free = {cert.t_free:.6g}",
            f"body at t_hit = {cert.t_hit:.6g}", "contact witness"} <= set(main.labels)
    thumb_pic = thumbnail_png_of(fig, thumb)
    small_main, small_zoom = panel(fig, "motion"), panel(fig, "zoom")
    for pic, axes, star in ((full_pic, (main, zoom), 14), (thumb_pic, (small_main, small_zoom), 9)):
        pic.not_blank()
        red_pixels = pic.mask((176, 0, 0), 50)  # the hit obstacle's edge colour
        for ax in axes:
            (blob,) = pic.blobs(ax, MAGENTA, tol=30)  # the witness, once per panel
            at = pic.data(ax, blob)[0]
            per_pixel = np.ptp(ax.get_xlim()) / ax.get_window_extent().width
            assert shapely.distance(meet, shapely.Point(at)) < 3 * per_pixel, (at, per_pixel)
            if ax is small_main:  # a 5 m wall in 100 m, 200 px: under the witness's star
                continue
            # the wall (the obstacle hit) shows as a red line over its height, away from the body
            rows, cols = pic.window(ax)
            ys = np.linspace(1.2, 6.0, 40) if ax is main else np.linspace(*ax.get_ylim(), 40)
            px = pic.pixel(ax, np.c_[np.full_like(ys, 49.9325), ys]).round().astype(int)
            inside = ((px[:, 1] > rows.start) & (px[:, 1] < rows.stop)
                      & (np.hypot(*(px - blob).T) > star))  # not under the witness's star
            red = [red_pixels[r, c - 1:c + 2].any() for c, r in px[inside]]
            assert inside.sum() >= 5 and np.mean(red) > 0.9
        factor = np.ptp(axes[0].get_xlim()) / np.ptp(axes[1].get_xlim())
        assert factor > 50  # the zoom shows the 0.3 plate at the wall
    # the thumbnail: drawn for 400 px, titled with the verdict, readable, its legend the
    # marks of the collision
    assert fig.get_suptitle().startswith(f"{scene.name}: collision at t = {cert.t_hit:.4g}")
    legend_labels = [t.get_text() for leg in fig.legends for t in leg.get_texts()]
    assert legend_labels == ["contact", "t_free", "t_hit", "obstacle hit"]
    assert_readable(texts, thumb)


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


def test_spatial_collision_marks_the_contact_in_every_view(tmp_path):
    """A spatial check row's batch picture (2 x 2 views) and its thumbnail: the witness where
    the contact is in every view, the ball hit highlighted; the thumbnail readable."""
    from ratmotion.pictures.spatial import OBLIQUE_PREFIX, SPATIAL_VIEWS
    from ratmotion.planning.scene.loader import load_scene
    from ratmotion.planning.tasks.results import check_scene

    path = tmp_path / "hit.toml"
    path.write_text(SPATIAL_HIT)
    scene = load_scene(path)
    check = check_scene(scene)
    assert check.certificate.verdict == "collision"
    full, thumb, frozen, fig, texts = batch_picture_parts(scene, check.motion, "box-into-ball",
                                                          check)
    # the box (half length 0.2) moves along x into the ball of radius 0.5 about (2.5, 0, 0):
    # the first contact is the ball's nearest point, (2, 0, 0)
    contact = np.array([2.0, 0.0, 0.0])
    full_pic, thumb_pic = Png(None, full, box=frozen.box), thumbnail_png_of(fig, thumb)
    oblique = panel(frozen, OBLIQUE_PREFIX)
    proj = {name: np.eye(3)[[i, j]] for name, i, j in SPATIAL_VIEWS}
    proj[OBLIQUE_PREFIX] = oblique_projection(oblique.get_title())
    for pic, axes, tol in ((full_pic, frozen, 5), (thumb_pic, fig, 4)):
        pic.not_blank()
        for name, p in proj.items():
            # the thumbnail's panels: "top (x-y)" for "top view (x-y)", "3-D view" as it was
            ax = panel(axes, name if axes is frozen else name.replace(" view (", " ("))
            (blob,) = pic.blobs(ax, MAGENTA, tol=30)
            want = pic.pixel(ax, p @ contact)[0]
            assert np.hypot(*(blob - want)) < tol, (ax.get_title(), blob, want)
        # the ball is highlighted as the obstacle hit: red where nothing moves over it
        top = panel(axes, "top")
        c, r = pic.pixel(top, [2.5, 0.38])[0].round().astype(int)
        red, green, blue = pic.rgb[r, c]
        assert red - green > 50 and red - blue > 50
    assert fig.get_suptitle() == f"box-into-ball: collision at t = {check.certificate.t_hit:.4g}"
    assert_readable(texts, thumb)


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


def test_batch_thumbnail_of_a_sweep_shows_the_swept_region():
    from ratmotion.planning.scene.loader import load_scene
    from ratmotion.planning.tasks.results import sweep_scene

    scene = load_scene(SCENES / "collision.toml")
    sweep = sweep_scene(scene, rel_gap=0.3)
    full, thumb, frozen, fig, texts = batch_picture_parts(scene, sweep.motion, "collision",
                                                          sweep)
    # the picture and its thumbnail: the deep orange (the inner bound, over whatever lies
    # under it) covers the inner bound's share of the view
    for pic, ax in ((Png(None, full, box=frozen.box), frozen.axes[0]),
                    (thumbnail_png_of(fig, thumb), fig.axes[0])):
        rows, cols = pic.window(ax)
        r, g, b = np.moveaxis(pic.rgb[rows, cols], -1, 0)
        share = ((r > 200) & (r - b > 100) & (g > 120)).mean()
        x0, x1 = ax.get_xlim()
        y0, y1 = ax.get_ylim()
        want = sweep.result.lower_region.area / ((x1 - x0) * (y1 - y0))
        assert share == pytest.approx(want, rel=0.2)
    assert fig.axes[0].get_title() == (f"{scene.name}: area in [{sweep.result.lower:.4g}, "
                                       f"{sweep.result.upper:.4g}]")
    assert_readable(texts, thumb)


CORRIDOR = '''format = "ratmotion-scene/1"
name = "corridor"
[workspace]
bounds = [[0.0, 0.0], [40.0, 3.0]]
[body]
polygon = [[-0.5, -0.3], [0.5, -0.3], [0.5, 0.3], [-0.5, 0.3]]
[[obstacles]]
polygon = [[0.0, 2.5], [40.0, 2.5], [40.0, 3.0], [0.0, 3.0]]
[motion]
poses = [[1.0, 1.0, 0.0], [20.0, 1.5, 0.0], [39.0, 1.0, 0.0]]
'''


@pytest.mark.parametrize("kind", ["free check", "wide scene"])
def test_thumbnails_are_readable_where_the_report_shows_them(tmp_path, kind):
    """Every text of the picture the HTML report shows for a row (a free check's motion, a
    scene 13 times as wide as high with its motion) is at least 10 px high where the page
    shows it; the full picture is still the one drawn at full size
    (the file's size is the written figure's box); a narrow thumbnail is shown 400 px wide."""
    from ratmotion.planning.scene.loader import load_scene
    from ratmotion.planning.tasks.results import check_scene, scene_motion

    motion = result = None
    if kind == "free check":
        scene = load_scene(SCENES / "default.toml")
        result = check_scene(scene)
        assert result.certificate.verdict == "free"
        motion = result.motion
    else:
        (tmp_path / "c.toml").write_text(CORRIDOR)
        scene = load_scene(tmp_path / "c.toml")
        motion, _ = scene_motion(scene)
    png, frozen, fig, texts = caught_batch_picture(scene, motion, f"{scene.name}: verdict",
                                                   result)
    assert_readable(texts, shown_picture(png))
    full, thumb = report.split_thumbnail(png)
    Png(None, full, box=frozen.box)  # the full picture as written (its size checked)
    shown = report.display_size(Image.open(io.BytesIO(thumb)).size)
    if kind == "wide scene":
        assert shown[0] >= 900  # a row of its own, as wide as the page allows
    else:
        assert shown[0] == report.THUMB_BOX[0]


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
