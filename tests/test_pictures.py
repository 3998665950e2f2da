"""Pictures (``ratmotion.pictures.drawing`` and the commands drawing them): structure, not
pixels.  The matplotlib figure each command draws is caught on its way to ``save_figure`` and
checked against the scene's own numbers: titles, axis labels with units, legends outside the
axes, distinct start / via / goal markers at the given poses, the planner polyline above the
reference curve, holes open (a point of the hole is outside the drawn patch), spheres and
cylinders drawn with their true outlines, the swept volume over the obstacles, and the files
written are valid PNG / SVG.  What the files show (pixels: contacts, arcs, thin walls) is
checked in ``test_pictures_content.py``."""

from __future__ import annotations

import xml.etree.ElementTree as ET
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest
from matplotlib.patches import PathPatch

from ratmotion.pictures.thumbnails import batch_picture
from ratmotion.cli import main as cli
from ratmotion.pictures import drawing as pictures
from ratmotion.pictures import figure_io
from ratmotion.pictures.spatial import OBLIQUE_PREFIX

ROOT = Path(__file__).resolve().parent.parent
SCENES = ROOT / "scenes"
HEAD = 'format = "ratmotion-scene/1"\n'


@pytest.fixture
def figures(monkeypatch):
    """The figures drawn during a test (each is still saved to its paths): every picture
    saves through ``figure_io.save_figure``."""
    caught = []
    original = figure_io.save_figure

    def catch(fig, paths):
        caught.append(fig)
        original(fig, paths)

    monkeypatch.setattr(figure_io, "save_figure", catch)
    return caught


def is_png(path) -> bool:
    return Path(path).read_bytes().startswith(b"\x89PNG\r\n\x1a\n")


def is_svg(path) -> bool:
    return ET.parse(path).getroot().tag == "{http://www.w3.org/2000/svg}svg"


def data_axes(fig):
    return [ax for ax in fig.axes if ax.axison and (ax.lines or ax.patches or ax.collections)]


def legends(fig):
    out = [leg for ax in fig.axes if (leg := ax.get_legend()) is not None]
    return out + list(fig.legends)


def renderer_of(fig):
    """An Agg renderer of the figure, laid out (the figure is closed once saved)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    canvas = FigureCanvasAgg(fig)
    canvas.draw()
    return canvas.get_renderer()


def assert_legends_outside(fig):
    """Every legend's box is disjoint from every data axes' box (it hides no data)."""
    renderer = renderer_of(fig)
    legs = legends(fig)
    assert legs, "no legend"
    for leg in legs:
        lb = leg.get_window_extent(renderer)
        for ax in data_axes(fig):
            ab = ax.get_window_extent(renderer)
            overlap_w = min(lb.x1, ab.x1) - max(lb.x0, ab.x0)
            overlap_h = min(lb.y1, ab.y1) - max(lb.y0, ab.y0)
            assert overlap_w <= 0.5 or overlap_h <= 0.5, (lb, ab)


def assert_units(ax, units="scene units"):
    assert f"({units})" in ax.get_xlabel() and f"({units})" in ax.get_ylabel(), (
        ax.get_xlabel(), ax.get_ylabel())


def line(ax, label):
    found = [ln for ln in ax.lines if ln.get_label() == label]
    assert found, f"no line labelled {label!r}"
    return found[0]


def assert_pose_markers(ax, poses, i=0, j=1):
    """start, via and goal: each with its own marker, placed at the given poses."""
    p = np.asarray(poses, float)
    start, goal = line(ax, "start"), line(ax, "goal")
    np.testing.assert_allclose(np.c_[start.get_xdata(), start.get_ydata()], p[:1][:, [i, j]])
    np.testing.assert_allclose(np.c_[goal.get_xdata(), goal.get_ydata()], p[-1:][:, [i, j]])
    markers = {start.get_marker(), goal.get_marker()}
    if len(p) > 2:
        via = line(ax, "via")
        np.testing.assert_allclose(np.c_[via.get_xdata(), via.get_ydata()], p[1:-1][:, [i, j]])
        markers.add(via.get_marker())
    assert len(markers) == (3 if len(p) > 2 else 2), markers


def winding(path, point) -> int:
    """Winding number of ``point`` about a compound path (its closed sub-paths), the rule by
    which matplotlib fills a PathPatch (nonzero): each ring counts +1 or -1 by its orientation
    when it contains the point.  Shapely decides containment, the shoelace the orientation."""
    from shapely.geometry import Point, Polygon

    total = 0
    for ring in path.to_polygons(closed_only=True):
        x, y = ring[:, 0], ring[:, 1]
        signed = 0.5 * (x @ np.roll(y, -1) - y @ np.roll(x, -1))
        if Polygon(ring).contains(Point(point)):
            total += 1 if signed > 0 else -1
    return total


def patch_containing(ax, point):
    """The path patches that paint ``point`` (nonzero winding)."""
    return [p for p in ax.patches if isinstance(p, PathPatch) and p.get_fill()
            and winding(p.get_path(), point) != 0]


def assert_hole_open(ax, in_hole, in_ring, hole_ring):
    """The obstacle's patch holds the hole's ring as a sub-path oriented against the shell: a
    point of the ring is painted by it, a point of the hole is not."""
    ring_patches = patch_containing(ax, in_ring)
    assert ring_patches, "the ring is not drawn"
    patch = ring_patches[0]
    assert winding(patch.get_path(), in_hole) == 0
    verts = patch.get_path().vertices
    for v in np.asarray(hole_ring, float):
        assert (np.abs(verts - v).max(axis=1) < 1e-9).any(), f"hole vertex {v} not in the path"


FRAME = SimpleNamespace(kind="polygon", polygon=[[0, 0], [10, 0], [10, 10], [0, 10]],
                        holes=[[[2, 2], [8, 2], [8, 8], [2, 8]]])


def test_planar_motion_picture_structure(tmp_path, figures):
    from ratmotion.motions.interpolate import interpolate_poses

    poses = np.array([[3.0, 3.0, 0.0], [6.5, 4.0, 0.7], [4.0, 7.0, 1.5]])
    motion = interpolate_poses(poses).motion
    png, svg = tmp_path / "m.png", tmp_path / "m.svg"
    square = np.array([[-0.3, -0.2], [0.3, -0.2], [0.3, 0.2], [-0.3, 0.2]])
    pictures.draw_planar_motion(motion, square, [png, svg], poses=poses, obstacles=[FRAME],
                                title="three poses")
    (fig,) = figures
    (ax,) = data_axes(fig)
    assert ax.get_title() == "three poses"
    assert_units(ax)
    assert_legends_outside(fig)
    assert_pose_markers(ax, poses)
    assert_hole_open(ax, in_hole=(5.0, 5.0), in_ring=(1.0, 1.0), hole_ring=FRAME.holes[0])
    assert is_png(png) and is_svg(svg)


def test_show_draws_the_scene_holes_open(tmp_path, figures):
    motion = tmp_path / "ring.json"
    assert cli.main(["interpolate", str(SCENES / "ring.toml"), "-o", str(motion)]) == 0
    png = tmp_path / "show.png"
    assert cli.main(["show", str(motion), "--scene", str(SCENES / "ring.toml"), "--png", str(png)]) == 0
    (fig,) = figures
    (ax,) = data_axes(fig)
    assert ax.get_title().startswith("ring.json: planar motion")
    assert_units(ax)
    assert_legends_outside(fig)
    # ring.toml: a 10 x 10 square with a hole [2, 8]^2 and a disc of radius 1 at (5, 5)
    assert_hole_open(ax, in_hole=(3.0, 3.0), in_ring=(1.0, 1.0),
                     hole_ring=[[2, 2], [8, 2], [8, 8], [2, 8]])
    assert patch_containing(ax, (5.0, 5.0))  # the island is drawn
    assert is_png(png)


def test_plan_picture_polyline_above_the_curve_and_holes_open(tmp_path, figures, capsys):
    # a square in the hole of a frame, a wall to go round
    scene = tmp_path / "p.toml"
    scene.write_text(
        HEAD + 'name = "framed"\n[workspace]\nbounds = [[0.0, 0.0], [12.0, 12.0]]\n'
        "[body]\npolygon = [[-0.3, -0.3], [0.3, -0.3], [0.3, 0.3], [-0.3, 0.3]]\n"
        "[[obstacles]]\npolygon = [[0, 0], [12, 0], [12, 12], [0, 12]]\n"
        "holes = [[[1, 1], [11, 1], [11, 11], [1, 11]]]\n"
        "[[obstacles]]\npolygon = [[5.5, 1.0], [6.5, 1.0], [6.5, 8.0], [5.5, 8.0]]\n"
        "[plan]\nstart = [3.0, 3.0, 0.0]\nvia = [[6.0, 9.5, 0.0]]\ngoal = [9.0, 3.0, 0.0]\n"
        "time_limit = 5.0\n")
    out = tmp_path / "out"
    assert cli.main(["plan", str(scene), "--out", str(out)]) == 0, capsys.readouterr()
    (fig,) = figures
    (ax,) = data_axes(fig)
    assert ax.get_title().startswith("framed: free")
    assert_units(ax)
    assert_legends_outside(fig)
    assert_pose_markers(ax, [[3.0, 3.0], [6.0, 9.5], [9.0, 3.0]])
    polyline, curve = line(ax, "planner polyline"), line(ax, "reference point")
    assert polyline.get_zorder() > curve.get_zorder()
    assert polyline.get_zorder() > max(p.get_zorder() for p in ax.patches)
    assert_hole_open(ax, in_hole=(3.0, 6.0), in_ring=(0.5, 0.5),
                     hole_ring=[[1, 1], [11, 1], [11, 11], [1, 11]])
    assert is_png(out / "plan.png")


PRIMITIVES = HEAD + (
    'name = "primitives"\nspace = "spatial"\n'
    "[body]\nbox = [0.4, 0.3, 0.2]\n"
    "[[obstacles]]\nsphere = 0.6\npose = [2.0, 1.5, 0.0, 0.0, 0.0, 0.0, 1.0]\n"
    "[[obstacles]]\ncylinder = { radius = 0.3, height = 2.0 }\n"
    "pose = [3.5, -1.5, 0.0, 0.0, 0.0, 0.0, 1.0]\n"
    "[motion]\nposes = [[0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0], [2.5, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0],"
    " [5.0, 0.0, 0.5, 0.0, 0.0, 0.0, 1.0]]\n")


def views_by_title(fig):
    """The spatial picture's panels: the three axis-aligned views by title, then the oblique."""
    axes = {ax.get_title(): ax for ax in data_axes(fig)}
    ortho = [axes[name] for name, _, _ in pictures.SPATIAL_VIEWS]
    (oblique,) = [ax for t, ax in axes.items() if t.startswith(OBLIQUE_PREFIX)]
    assert len(axes) == 4, list(axes)
    return ortho, oblique


def outline_points(ax, group):
    """The end points (k, 2) of the outline segments drawn for ``group`` (gid outline:group)."""
    (coll,) = [c for c in ax.collections if c.get_gid() == f"outline:{group}"]
    return np.concatenate([np.asarray(seg) for seg in coll.get_segments()])


@pytest.mark.parametrize("layout", ["row", "grid"])
def test_spatial_views_draw_spheres_and_cylinders_as_they_are(tmp_path, figures, layout):
    from ratmotion.planning.scene.loader import load_scene
    from ratmotion.planning.scene.motion import scene_motion

    path = tmp_path / "s.toml"
    path.write_text(PRIMITIVES)
    scene = load_scene(path)
    motion, _ = scene_motion(scene)
    png, svg = tmp_path / "s.png", tmp_path / "s.svg"
    pictures.draw_spatial_scene([png, svg], scene, motion, title="primitives", layout=layout)
    (fig,) = figures
    assert fig.get_suptitle() == "primitives"
    ortho, oblique = views_by_title(fig)
    assert_legends_outside(fig)
    assert any(c.get_gid() == "faces:obstacles" for c in oblique.collections)
    for ax, (_, i, j) in zip(ortho, pictures.SPATIAL_VIEWS):
        assert_units(ax)
        assert ax.get_xlabel()[0] == "xyz"[i] and ax.get_ylabel()[0] == "xyz"[j]
        assert_pose_markers(ax, scene.motion.poses, i, j)
        # the sphere (r 0.6 at (2, 1.5, 0)) is outlined by a circle in every view (its mesh is
        # inscribed: within 3 % of the radius), all the way round
        c = np.array([2.0, 1.5, 0.0])[[i, j]]
        d = outline_points(ax, "obstacle:0") - c
        r = np.hypot(*d.T)
        assert r.max() <= 0.6 + 1e-9 and r.min() >= 0.97 * 0.6
        gaps = np.diff(np.sort(np.arctan2(d[:, 1], d[:, 0])))
        assert gaps.max() < np.radians(25)
        # the cylinder (r 0.3, height 2 along z at (3.5, -1.5, 0)): a circle seen from the top,
        # the boundary of a 0.6 x 2 rectangle from the front and the side
        c = np.array([3.5, -1.5, 0.0])[[i, j]]
        d = outline_points(ax, "obstacle:1") - c
        if (i, j) == (0, 1):
            r = np.hypot(*d.T)
            assert r.max() <= 0.3 + 1e-9 and r.min() >= 0.97 * 0.3
        else:
            box = np.maximum(np.abs(d[:, 0]) / 0.3, np.abs(d[:, 1]) / 1.0)
            assert box.max() <= 1 + 1e-9 and box.min() >= 0.97
            assert np.ptp(d[:, 0]) > 0.58 and np.ptp(d[:, 1]) == pytest.approx(2.0)
        # the reference trajectory passes through the given positions
        ref = line(ax, "reference point")
        traj = np.c_[ref.get_xdata(), ref.get_ydata()]
        for p in np.asarray(scene.motion.poses)[:, [i, j]]:
            assert np.hypot(*(traj - p).T).min() < 1e-2
    assert is_png(png) and is_svg(svg)


def test_spatial_plan_and_sweep_are_drawn_in_four_views(tmp_path, figures, capsys):
    out = tmp_path / "plan"
    assert cli.main(["plan", str(SCENES / "plan_spatial_window.toml"), "--out", str(out)]) == 0
    path = tmp_path / "s.toml"
    path.write_text(PRIMITIVES)
    png = tmp_path / "sweep.png"
    cli.main(["sweep", str(path), "--rel-gap", "0.5", "--png", str(png)])
    capsys.readouterr()
    plan_fig, sweep_fig = figures
    for fig in (plan_fig, sweep_fig):
        ortho, _ = views_by_title(fig)
        for ax in ortho:
            assert_units(ax)
        assert_legends_outside(fig)
    assert plan_fig.get_suptitle().startswith("plan-spatial-window: free")
    assert sweep_fig.get_suptitle().startswith("primitives: swept volume")
    for ax in data_axes(plan_fig):  # the planner's polyline above the reference curve
        dashed = [ln for ln in ax.lines if ln.get_linestyle() == "--"]
        solid = [ln for ln in ax.lines if ln.get_linestyle() == "-"]
        assert dashed and solid and dashed[0].get_zorder() > solid[0].get_zorder()
    for ax in data_axes(sweep_fig):  # the swept volume over the obstacles, in every view
        z = {c.get_gid(): c.get_zorder() for c in ax.collections}
        assert z["faces:swept"] > z["faces:obstacles"]
    assert is_png(out / "plan.png") and is_png(png)


def test_planar_sweep_picture(tmp_path, figures, capsys):
    png, svg = tmp_path / "w.png", tmp_path / "w.svg"
    cli.main(["sweep", str(SCENES / "ring.toml"), "--rel-gap", "0.2", "--png", str(png),
              "--svg", str(svg)])
    capsys.readouterr()
    (fig,) = figures
    assert fig.get_suptitle().startswith("ring: swept area")
    axes = data_axes(fig)
    assert len(axes) == 2 and all(ax.get_title() for ax in axes)
    for ax in axes:
        assert_units(ax)
        assert_hole_open(ax, in_hole=(3.0, 3.0), in_ring=(1.0, 1.0),
                         hole_ring=[[2, 2], [8, 2], [8, 8], [2, 8]])
    assert_legends_outside(fig)
    assert is_png(png) and is_svg(svg)


def test_fourbar_picture_has_a_title_and_its_legend_outside_the_sphere(tmp_path, figures):
    from ratmotion.motions.fourbar import SphericalFourBar

    a, b, c, g = np.radians([20.0, 70.0, 50.0, 75.0])
    lk = SphericalFourBar.from_link_angles(a, b, c, g)
    lp = lk.loops()[0]
    q = lk.loop_positions(lp, np.linspace(0.1, 0.4, 5) * lp.period)
    png = tmp_path / "fb.png"
    pictures.draw_fourbar(lk, q, png)
    (fig,) = figures
    (ax,) = fig.axes
    assert ax.get_title().startswith("spherical four-bar: a 20.0 deg")
    assert_legends_outside(fig)
    labels = set(ax.get_legend_handles_labels()[1])
    assert {"fixed link", "driving link", "coupler", "driven link", "coupler curve",
            "fixed pivots", "moving pivots", "given positions"} <= labels
    assert is_png(png)


def test_batch_thumbnails_hold_holes_and_spatial_views(tmp_path, figures):
    from ratmotion.planning.batch.runner import run_batch

    path = tmp_path / "s.toml"
    path.write_text(PRIMITIVES)
    res = run_batch([str(SCENES / "ring.toml")], render=batch_picture, jobs=1)
    assert res.pictures and all(p.startswith(b"\x89PNG") for p in res.pictures.values())
    # the workers draw in their own processes; the same drawing in this one:
    from ratmotion.cli.check import scene_motion
    from ratmotion.planning.scene.loader import load_scene

    ring = load_scene(SCENES / "ring.toml")
    pictures.draw_scene_thumbnail(tmp_path / "t.png", ring, scene_motion(ring)[0], title="ring")
    spatial = load_scene(path)
    pictures.draw_scene_thumbnail(tmp_path / "u.png", spatial, None, title="primitives")
    flat, views = figures
    (ax,) = data_axes(flat)
    assert_hole_open(ax, in_hole=(3.0, 3.0), in_ring=(1.0, 1.0),
                     hole_ring=[[2, 2], [8, 2], [8, 8], [2, 8]])
    views_by_title(views)
    assert_legends_outside(views)
