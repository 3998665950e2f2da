"""The pictures of a batch run's rows, drawn in its workers and returned as PNG bytes: the full
picture, carrying its thumbnail for the HTML report.

A row's picture is drawn once, at full size (what ``--render`` and ``--out`` write); the same
figure is then restyled for the size at which the report shows it (:func:`thumbnail_png`): a
figure about :data:`THUMBNAIL_WIDTH` inches wide, saved at :data:`THUMBNAIL_DPI` (about twice
the pixels it is shown at) in 256 colours, a short title with the verdict, short panel titles,
no tick labels, axis labels or annotations, a compact legend of what marks a collision (the
contact witness, the body at ``t_free`` and ``t_hit``, the obstacle hit) and every text at
least :data:`MIN_TEXT_PX` pixels high where the report shows it
(:func:`ratmotion.planning.batch.report.display_size`).  Every mark of the full picture is kept: the witness, the bodies at ``t_free`` and ``t_hit``, the
obstacle hit, the zoomed panel, the swept region, the four views of a spatial scene.  The
thumbnail travels inside the full PNG, in a private chunk
(:func:`ratmotion.planning.batch.report.with_thumbnail`) that image viewers skip.
"""

from __future__ import annotations

import io
import os
import tempfile
import textwrap
from typing import Any

from ratmotion.planning.batch.report import (
    WIDE,
    display_size,
    with_thumbnail,
)
from ratmotion.planning.batch.workers import scratch_folder

__all__ = [
    "THUMBNAIL_DPI",
    "THUMBNAIL_WIDTH",
    "WIDE_THUMBNAIL_WIDTH",
    "MIN_TEXT_PX",
    "batch_picture",
    "thumbnail_png",
    "thumbnail_title",
    "panel_title",
    "thumbnail_box",
]

#: Resolution of thumbnails (dots per inch): a figure of :data:`THUMBNAIL_WIDTH` inches is
#: shown 400 px wide, so its PNG has twice the pixels it is shown at.
THUMBNAIL_DPI = 200
#: Width (inches) of a thumbnail's figure; its height is at most 3/4 of it.
THUMBNAIL_WIDTH = 4.0
#: Width (inches) of the figure of a thumbnail more than ``WIDE`` times as wide as high (the
#: report gives it a full-width row).
WIDE_THUMBNAIL_WIDTH = 8.0
#: The smallest font size, in pixels where the report shows the thumbnail, of any text in it.
MIN_TEXT_PX = 10.0
#: The font size aimed at (pixels where shown): a margin over :data:`MIN_TEXT_PX`.
_TEXT_PX = 11.0
#: Narrow thumbnails are at least this much wider than high (padded at the sides), so that
#: the report's 400 x 300 box shows them 400 px wide.
_MIN_ASPECT = 4 / 3
#: Marker sizes and line widths (in points) of the thumbnail against the full picture's: the
#: figure is about half as wide, its marks would be twice as large against the scene.
_MARK_SCALE = 0.6
_LINE_SCALE = 0.8
#: Titles are wrapped at this many characters (two lines at most).
_TITLE_CHARS = 46
#: The legend entries a thumbnail keeps (the marks of a collision), by how the full picture
#: labels them (a label starting so), with the thumbnail's shorter label.
_KEPT = (("contact witness", "contact"), ("body at t_free", "t_free"),
         ("body at t_hit", "t_hit"), ("obstacle hit", "obstacle hit"),
         ("swept area, inner", "swept (inner)"), ("swept area, outer", "swept (outer)"),
         ("swept volume", "swept volume"))


def batch_picture(scene: Any, motion: Any, title: str, result: Any = None) -> bytes:
    """A PNG of one batch row: the full picture, carrying its thumbnail (:func:`thumbnail_png`)
    in a private chunk (:func:`ratmotion.planning.batch.report.with_thumbnail`).

    ``result`` is what the row's task returned, when the runner passes it:

    * ``(problem, result)`` of a plan row: ``ratmotion plan``'s own picture;
    * a check's ``SceneCheck``: :func:`~ratmotion.pictures.task_pictures.draw_check` (a
      collision shows the body at t_free and t_hit, the contact witness and the obstacle hit;
      planar contacts small against the scene get a zoomed panel);
    * a sweep's ``SceneSweep``: :func:`~ratmotion.pictures.task_pictures.draw_sweep_result`
      (the swept region);
    * None: the scene's thumbnail, its motion among its obstacles (planar: positions,
      trajectories, control structure, holes open; spatial: four views), or without a motion
      the obstacles and, with a ``[plan]``, the body at its start, via and goal poses.

    Check and sweep pictures carry their own titles (the verdict with the contact's times,
    the bounds); ``title`` titles the others.  Spatial pictures are laid out in a 2 x 2 grid.
    The thumbnail's title is :func:`thumbnail_title`.  Drawing prints nothing.
    """
    from ratmotion.pictures import figure_io
    from ratmotion.pictures.drawing import draw_plan, draw_scene_thumbnail

    thumbs: list[bytes] = []
    short = thumbnail_title(scene, title, result)
    with tempfile.TemporaryDirectory(prefix="ratmotion-thumb-", dir=scratch_folder()) as tmp:
        target = os.path.join(tmp, "picture.png")
        with figure_io.on_save(lambda fig: thumbs.append(thumbnail_png(fig, short))):
            if isinstance(result, tuple):
                draw_plan(result[0], result[1], target)
            elif hasattr(result, "certificate"):
                from ratmotion.pictures.task_pictures import draw_check

                draw_check([target], scene, result, layout="grid", progress=False)
            elif hasattr(result, "measure"):
                from ratmotion.pictures.task_pictures import draw_sweep_result

                draw_sweep_result([target], scene, result, layout="grid", progress=False)
            else:
                draw_scene_thumbnail(target, scene, motion, title=title)
        with open(target, "rb") as fh:
            full = fh.read()
    return with_thumbnail(full, thumbs[-1]) if thumbs else full


def thumbnail_title(scene: Any, title: str, result: Any = None) -> str:
    """The short title of a row's thumbnail: ``NAME: collision at t = T``, ``NAME: free``,
    ``NAME: undecided`` (a check), ``NAME: area in [L, U]`` (a sweep), ``NAME: VERDICT`` (a
    plan), else ``title`` (the runner's ``NAME: VERDICT``)."""
    name = getattr(scene, "name", "") or ""
    if isinstance(result, tuple):
        return f"{getattr(result[0], 'name', name)}: {result[1].verdict}"
    cert = getattr(result, "certificate", None)
    if cert is not None:
        if cert.verdict == "collision" and cert.t_hit is not None:
            return f"{name}: collision at t = {cert.t_hit:.4g}"
        return f"{name}: {cert.verdict}"
    if hasattr(result, "measure"):
        res = result.result
        return f"{name}: {result.measure} in [{res.lower:.4g}, {res.upper:.4g}]"
    return title or name


def panel_title(text: str) -> str:
    """A panel's title shortened for a thumbnail: ``3-D view (azimuth ..)`` -> ``3-D view``,
    ``top view (x-y)`` -> ``top (x-y)``, ``first contact, zoomed 115 x`` -> ``zoom 115 x``,
    ``the motion among the obstacles`` -> ``motion``; others as they are."""
    if text.startswith("3-D view"):
        return "3-D view"
    if " view (" in text:
        return text.replace(" view (", " (")
    if text.startswith("first contact, zoomed"):
        return "zoom " + text[len("first contact, zoomed"):].strip()
    if text == "the motion among the obstacles":
        return "motion"
    return text


def _wrap(text: str) -> str:
    lines = textwrap.wrap(text, _TITLE_CHARS) or [""]
    if len(lines) > 2:
        lines = [lines[0], textwrap.shorten(" ".join(lines[1:]), _TITLE_CHARS, placeholder=" ...")]
    return "\n".join(lines)


def _compact_legend(fig, legends: list, fontsize: float):
    """A one-row legend below the panels of the entries :data:`_KEPT` names (from the
    legends the full picture had), or None."""
    entries: dict[str, Any] = {}
    for leg in legends:
        for handle, text in zip(leg.legend_handles, leg.get_texts()):
            label = text.get_text()
            for start, short in _KEPT:
                if label.startswith(start) and short not in entries and handle is not None:
                    entries[short] = handle
    if not entries:
        return None
    order = [short for _, short in _KEPT if short in entries]
    return fig.legend([entries[k] for k in order], order, loc="outside lower center",
                      ncol=len(order), fontsize=fontsize, frameon=False, handlelength=1.3,
                      handletextpad=0.4, columnspacing=0.9, borderaxespad=0.2, markerscale=0.6)


def _restyle(fig, title: str) -> list:
    """Make the full picture's figure a thumbnail's (in place): legends replaced by the compact
    one, titles shortened, tick labels, axis labels and annotations dropped, marks and lines
    thinner; returns the texts left (whose size :func:`thumbnail_png` sets)."""
    panels = [ax for ax in fig.axes if ax.get_visible() and ax.axison]
    legends = [leg for ax in fig.axes if (leg := ax.get_legend()) is not None]
    legends += list(fig.legends)
    keep_legend = _compact_legend(fig, legends, 8.0)
    for leg in legends:
        leg.remove()
    for ax in fig.axes:  # marks and lines in points: a smaller figure, smaller marks
        for line in ax.lines:
            line.set_markersize(line.get_markersize() * _MARK_SCALE)
            line.set_markeredgewidth(line.get_markeredgewidth() * _MARK_SCALE)
            line.set_linewidth(line.get_linewidth() * _LINE_SCALE)
    texts = []
    if keep_legend is not None:
        texts += list(keep_legend.get_texts())
    titled = [ax for ax in panels if ax.get_title()]
    if fig.get_suptitle() or len(titled) != 1:
        texts.append(fig.suptitle(_wrap(title)))
        for ax in titled:
            ax.set_title(panel_title(ax.get_title()))
            texts.append(ax.title)
    else:
        titled[0].set_title(_wrap(title))
        texts.append(titled[0].title)
    for ax in fig.axes:
        for loc in ("left", "right"):
            ax.set_title("", loc=loc)
        ax.set_xlabel("")
        ax.set_ylabel("")
        ax.tick_params(which="both", labelbottom=False, labelleft=False, labeltop=False,
                       labelright=False, length=2.5)
        ax.xaxis.get_offset_text().set_visible(False)
        ax.yaxis.get_offset_text().set_visible(False)
        for t in ax.texts:  # annotations (the oblique view's axis triad): the full picture's
            t.set_visible(False)
    return texts


def thumbnail_box(fig, renderer=None):
    """The box (inches, a matplotlib ``Bbox``) of ``fig`` as last drawn that its thumbnail
    shows: the tight bounding box, padded at the sides to at least 4:3 when it is not wide.
    The thumbnail's pixels are those of the figure drawn at :data:`THUMBNAIL_DPI`, columns from
    ``round(x0 * dpi)``, rows from ``round(y1 * dpi)`` down (white where the box leaves the
    figure)."""
    from matplotlib.transforms import Bbox

    tight = fig.get_tightbbox(renderer).padded(0.04)
    w, h = tight.width, tight.height
    if w <= WIDE * h and w < _MIN_ASPECT * h:
        grow = (_MIN_ASPECT * h - w) / 2
        return Bbox([[tight.x0 - grow, tight.y0], [tight.x1 + grow, tight.y1]])
    return tight


def _display_px_per_point(box) -> float:
    """Pixels where the report shows it per point of the figure saved with ``box``."""
    size = (round(box.width * THUMBNAIL_DPI), round(box.height * THUMBNAIL_DPI))
    shown_w, _ = display_size(size)
    return shown_w / (box.width * 72.0)


def _height_slack(fig) -> float:
    """Inches of height that every equal-aspect panel of the drawn ``fig`` leaves unused in
    the room the layout gives it (0 when one fills its room's height)."""
    slack = []
    for ax in fig.axes:
        if not ax.get_visible():
            continue
        room, used = ax.get_position(original=True), ax.get_position(original=False)
        slack.append(max(room.height - used.height, 0.0) * fig.get_size_inches()[1])
    return min(slack, default=0.0)


def _crop(canvas, box):
    """The pixels of the drawn ``canvas`` inside ``box`` (inches; :func:`thumbnail_box`), white
    where the box leaves the figure, as an RGB PIL image."""
    import numpy as np
    from PIL import Image

    rgba = np.asarray(canvas.buffer_rgba())
    height, width = rgba.shape[:2]
    d = THUMBNAIL_DPI
    c0, r0 = round(box.x0 * d), height - round(box.y1 * d)
    w, h = round(box.width * d), round(box.height * d)
    out = np.full((h, w, 3), 255, np.uint8)
    rs, cs = slice(max(r0, 0), min(r0 + h, height)), slice(max(c0, 0), min(c0 + w, width))
    out[rs.start - r0:rs.stop - r0, cs.start - c0:cs.stop - c0] = rgba[rs, cs, :3]
    return Image.fromarray(out)


def thumbnail_png(fig, title: str) -> bytes:
    """The thumbnail of a picture's figure (restyled in place, so call it once the full
    picture is written): about :data:`THUMBNAIL_WIDTH` inches wide (wide pictures
    :data:`WIDE_THUMBNAIL_WIDTH`), titled ``title`` (wrapped), panel titles shortened
    (:func:`panel_title`), no tick or axis labels, a compact legend of the marks of a
    collision or a sweep, every text at least :data:`MIN_TEXT_PX` pixels high where the report
    shows it; drawn at :data:`THUMBNAIL_DPI`, cropped to :func:`thumbnail_box`, in 256
    colours."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    fig.set_layout_engine("constrained")
    texts = _restyle(fig, title)
    w0, h0 = fig.get_size_inches()
    width = THUMBNAIL_WIDTH
    fig.set_size_inches(width, min(width * h0 / w0, 0.75 * width))
    fig.set_dpi(THUMBNAIL_DPI)
    canvas = FigureCanvasAgg(fig)
    size, fitted = 8.0, False
    for _ in range(8):  # the font size the shown scale needs (the scale moves with the layout)
        for t in texts:
            t.set_fontsize(size)
        canvas.draw()
        box = thumbnail_box(fig, canvas.get_renderer())
        if box.width > WIDE * box.height and width != WIDE_THUMBNAIL_WIDTH:
            width = WIDE_THUMBNAIL_WIDTH
            fig.set_size_inches(width, width * h0 / w0)
            continue
        slack = _height_slack(fig)
        if not fitted and slack > 0.08:  # panels narrower than their room: no empty band
            fitted = True
            fig.set_size_inches(width, fig.get_size_inches()[1] - slack)
            continue
        need = _TEXT_PX / _display_px_per_point(box)
        if size >= need:
            break
        size = need * 1.02
    return _palette_png(_crop(canvas, box))


def _palette_png(image) -> bytes:
    """A PNG of ``image`` (PIL) with a palette of 256 colours (octree, no dithering): a
    quarter of the bytes, and the flat colours of marks (the witness's magenta) kept."""
    from PIL import Image

    out = io.BytesIO()
    image.quantize(256, method=Image.Quantize.FASTOCTREE, dither=Image.Dither.NONE).save(
        out, "PNG", optimize=True)
    return out.getvalue()
