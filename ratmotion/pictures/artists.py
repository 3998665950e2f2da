"""What every planar picture (and the 2-D panels of the spatial ones) draws the same way:
styles and colours, pose markers, legends outside the axes, axis labels with units, shapely
geometries as path patches with open holes, obstacles, thin obstacles made visible, and
view limits that keep a long thin scene readable."""

from __future__ import annotations

from typing import Any, Iterable, Sequence

import numpy as np

from ratmotion.pictures import figure_io  # noqa: F401  (the Agg backend first)

import matplotlib  # noqa: E402

__all__ = [
    "POSE_MARKERS",
    "OBSTACLE_STYLE",
    "HIT_STYLE",
    "CONTACT_COLOR",
    "CONTACT_MARKER",
    "FREE_COLOR",
    "HIT_COLOR",
    "SWEPT_COLOR",
    "BODY_COLOR",
    "figure_outline",
    "geometry_patch",
    "add_geometries",
    "obstacle_geometry",
    "draw_obstacles",
    "emphasize_thin",
    "balanced_limits",
    "mark_poses",
    "mark_contact",
    "legend_outside",
    "label_axes",
    "rgba",
]

#: Markers of the given poses: (label, matplotlib marker style), shared by every picture.
POSE_MARKERS = {
    "start": dict(marker="o", color="tab:green", mec="k", ms=8, ls="none"),
    "via": dict(marker="D", color="k", mfc="white", ms=6, ls="none"),
    "goal": dict(marker="s", color="tab:red", mec="k", ms=8, ls="none"),
}
#: Face and edge colour of obstacles.
OBSTACLE_STYLE = dict(facecolor="0.62", edgecolor="0.3", linewidth=0.7)
#: The obstacle a collision hits: drawn over its plain style.
HIT_STYLE = dict(facecolor="#f6a5a5", edgecolor="#b00000", linewidth=2.0, hatch="///")
#: The contact witness: a star of this colour (pure magenta, used by nothing else, so that a
#: picture's pixels tell where it is) with a black rim.
CONTACT_COLOR = "#ff00ff"
CONTACT_MARKER = dict(marker="*", ms=17, mfc=CONTACT_COLOR, mec="k", mew=0.8, ls="none")
#: The body at the end of the certified-free prefix (t_free) and at the witness time (t_hit).
FREE_COLOR = "#1f9e4a"
HIT_COLOR = "#d62728"
#: The swept region (outer bound) and the body along its motion.
SWEPT_COLOR = "#ff8c1a"
BODY_COLOR = "tab:blue"


def figure_outline(figure_points: np.ndarray) -> np.ndarray:
    """Closed outline (m+1, 2) of a polygon given by its vertices (m, 2)."""
    return np.vstack([figure_points, figure_points[:1]])


def geometry_patch(geom, **kw):
    """A matplotlib PathPatch of a (multi)polygon, holes included (each hole a sub-path
    oriented against its shell, so it stays open); None for empty or non-areal geometries."""
    import shapely
    from matplotlib.patches import PathPatch
    from matplotlib.path import Path as MPath

    verts, codes = [], []
    for part in shapely.get_parts(shapely.orient_polygons(geom)):
        if part.geom_type != "Polygon" or part.is_empty:
            continue
        for ring in (part.exterior, *part.interiors):
            xy = np.asarray(ring.coords)
            verts.extend(xy)
            codes.extend([MPath.MOVETO] + [MPath.LINETO] * (len(xy) - 2) + [MPath.CLOSEPOLY])
    if not verts:
        return None
    return PathPatch(MPath(np.asarray(verts), codes), **kw)


def add_geometries(ax, geoms: Iterable, **kw) -> list:
    """Draw shapely geometries on ``ax``: areas as path patches (:func:`geometry_patch`),
    lines and points as lines.  Returns the patches added."""
    out = []
    for g in geoms:
        if g is None:
            continue
        if g.geom_type in ("LineString", "Point", "MultiPoint"):
            xy = (np.asarray(g.coords) if g.geom_type != "MultiPoint"
                  else np.array([q.coords[0] for q in g.geoms]))
            ax.plot(xy[:, 0], xy[:, 1], color=kw.get("edgecolor", "k"), lw=kw.get("linewidth", 1))
            continue
        patch = geometry_patch(g, **kw)
        if patch is not None:
            ax.add_patch(patch)
            out.append(patch)
    return out


def obstacle_geometry(obstacle: Any):
    """A shapely geometry of a planar obstacle, holes kept.

    Parameters
    ----------
    obstacle : array (m, 2), shapely geometry, scene ``Shape`` or ``PlanarShape``
        An outline (a polygon without holes), a geometry (as is), a scene shape (``kind``
        "polygon" with ``polygon`` and ``holes``, or "circle" with ``center`` and ``radius``,
        drawn as a 128-gon) or a geometry-layer shape (its inner region with 128 sides).
    """
    import shapely
    from shapely.geometry import Point, Polygon

    if isinstance(obstacle, shapely.Geometry):
        return obstacle
    if hasattr(obstacle, "region"):
        return obstacle.region(kind="inner", sides=128)
    kind = getattr(obstacle, "kind", None)
    if kind == "circle":
        return Point(np.asarray(obstacle.center, float)).buffer(float(obstacle.radius), quad_segs=32)
    if kind == "polygon":
        return Polygon(np.asarray(obstacle.polygon, float),
                       [np.asarray(h, float) for h in (getattr(obstacle, "holes", None) or ())])
    return Polygon(np.asarray(obstacle, float))


def draw_obstacles(ax, obstacles, *, zorder: float = 1, label: str | None = None,
                   **style) -> list:
    """Draw planar obstacles on ``ax`` as path patches whose holes stay open (each hole's ring
    is a sub-path of its patch, oriented against the shell); the first patch carries
    ``label``.  Returns the patches."""
    kw = dict(OBSTACLE_STYLE, **style)
    out = []
    for ob in obstacles or ():
        patch = geometry_patch(obstacle_geometry(ob), zorder=zorder, **kw)
        if patch is not None:
            ax.add_patch(patch)
            out.append(patch)
    if out and label:
        out[0].set_label(label)
    return out


def _narrow_width(geom) -> float:
    """Width of a geometry: the short side of its minimum rotated rectangle."""
    import shapely

    rect = shapely.minimum_rotated_rectangle(geom)
    if rect.geom_type != "Polygon":
        return 0.0
    xy = np.asarray(rect.exterior.coords)[:3]
    return float(min(np.hypot(*(xy[1] - xy[0])), np.hypot(*(xy[2] - xy[1]))))


def emphasize_thin(ax, geometries: Sequence, *, fraction: float = 0.006,
                   color: str = "0.15", colors: Sequence | None = None,
                   zorder: float = 1.5) -> int:
    """Outline with a thick line every geometry narrower than ``fraction`` of the current
    view's larger side (a 1 mm wall in a 100 m scene would be narrower than a pixel and
    invisible), in ``color`` or ``colors[k]`` for geometry k.  Call it once the limits are
    set; returns how many were outlined."""
    x0, x1 = ax.get_xlim()
    y0, y1 = ax.get_ylim()
    span = max(abs(x1 - x0), abs(y1 - y0))
    n = 0
    for k, g in enumerate(geometries):
        if g is None or g.is_empty or g.geom_type not in ("Polygon", "MultiPolygon"):
            continue
        if _narrow_width(g) < fraction * span:
            for part in getattr(g, "geoms", [g]):
                xy = np.asarray(part.exterior.coords)
                ax.plot(xy[:, 0], xy[:, 1], color=color if colors is None else colors[k],
                        lw=3.0, solid_capstyle="butt", zorder=zorder)
            n += 1
    return n


def balanced_limits(ax, *, max_ratio: float = 5.0, pad: float = 0.04) -> None:
    """Set the limits of an equal-aspect ``ax`` from its data, padded by ``pad`` of the larger
    side and, for a long thin scene, widened across so that its sides are at most
    ``max_ratio`` to one (with the default, a 100 x 7 strip is drawn 100 x 20: its obstacles
    get pixels, and it is still drawn as the strip it is)."""
    ax.relim()
    ax.autoscale_view()
    (x0, x1), (y0, y1) = ax.get_xlim(), ax.get_ylim()
    w, h = x1 - x0, y1 - y0
    big = max(w, h, 1e-12)
    w2, h2 = max(w, big / max_ratio), max(h, big / max_ratio)
    cx, cy = 0.5 * (x0 + x1), 0.5 * (y0 + y1)
    w2 += 2 * pad * big
    h2 += 2 * pad * big
    ax.set_xlim(cx - w2 / 2, cx + w2 / 2)
    ax.set_ylim(cy - h2 / 2, cy + h2 / 2)


def mark_poses(ax, poses, i: int = 0, j: int = 1, zorder: float = 8) -> None:
    """Mark given poses on ``ax`` (columns ``i``, ``j``): the first as start, the last as goal,
    the others as via, each with its own marker (:data:`POSE_MARKERS`) and legend label."""
    p = np.asarray(poses, float)
    if p.ndim != 2 or not len(p):
        return
    if len(p) > 2:
        ax.plot(p[1:-1, i], p[1:-1, j], label="via", zorder=zorder, **POSE_MARKERS["via"])
    ax.plot(p[:1, i], p[:1, j], label="start", zorder=zorder, **POSE_MARKERS["start"])
    if len(p) > 1:
        ax.plot(p[-1:, i], p[-1:, j], label="goal", zorder=zorder, **POSE_MARKERS["goal"])


def mark_contact(ax, xy, *, label: str | None = "contact witness", zorder: float = 12, **kw):
    """The contact witness at ``xy`` (2,): a magenta star (:data:`CONTACT_MARKER`)."""
    style = dict(CONTACT_MARKER, **kw)
    (line,) = ax.plot([xy[0]], [xy[1]], label=label, zorder=zorder, **style)
    return line


def legend_outside(ax, *, handles=None, fontsize: int = 8):
    """A legend right of the axes (outside the data), or None when nothing is labelled."""
    if handles is None:
        seen: dict = {}
        for h, lab in zip(*ax.get_legend_handles_labels()):
            seen.setdefault(lab, h)  # one entry per label
        labels, handles = list(seen), list(seen.values())
    else:
        labels = [h.get_label() for h in handles]
    if not handles:
        return None
    return ax.legend(handles, labels, loc="upper left", bbox_to_anchor=(1.02, 1.0),
                     borderaxespad=0.0, fontsize=fontsize, frameon=False)


def label_axes(ax, units: str = "scene units", names: str = "xy") -> None:
    """Axis labels with units: ``x (units)``, ``y (units)``."""
    ax.set_xlabel(f"{names[0]} ({units})")
    ax.set_ylabel(f"{names[1]} ({units})")


def rgba(color, alpha: float | None = None) -> tuple:
    """``matplotlib.colors.to_rgba``."""
    return matplotlib.colors.to_rgba(color, alpha)

