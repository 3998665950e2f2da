"""Pictures of motions, obstacles, swept regions and linkages: the one module that uses
matplotlib (Agg backend).

Each ``draw_*`` function takes plain arrays or ratmotion objects, writes the files it is given
(PNG or SVG by suffix) and returns nothing.
"""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

__all__ = [
    "PICTURE_SUFFIXES",
    "save_figure",
    "draw_planar_motion",
    "draw_weight_positions",
    "draw_spatial_views",
    "draw_spatial_scene",
    "draw_scene_thumbnail",
    "draw_planar_scene",
    "draw_obstacles",
    "obstacle_geometry",
    "mark_poses",
    "legend_outside",
    "label_axes",
    "POSE_MARKERS",
    "OBSTACLE_STYLE",
    "SPATIAL_VIEWS",
    "draw_spatial_sweep",
    "draw_plan",
    "draw_fourbar",
    "draw_sweep",
]


#: Picture formats by suffix.
PICTURE_SUFFIXES = (".png", ".svg", ".pdf")


def save_figure(fig, paths) -> None:
    """Save ``fig`` to each path in ``paths`` (format from the suffix: .png, .svg or .pdf) and
    close it; a path that cannot be written raises InvalidInputError naming it."""
    from pathlib import Path

    from ratmotion.errors import InvalidInputError

    try:
        for path in paths:
            if path is None:
                continue
            path = Path(path)
            if path.suffix.lower() not in PICTURE_SUFFIXES:
                raise InvalidInputError(f"{path}: unknown picture format {path.suffix!r} "
                                        "(expected .png, .svg or .pdf)")
            try:
                path.parent.mkdir(parents=True, exist_ok=True)
                fig.savefig(path, dpi=110, bbox_inches="tight")
            except OSError as error:
                raise InvalidInputError(f"{path}: cannot write ({error.strerror or error})"
                                        ) from None
    finally:
        plt.close(fig)


# ---------------------------------------------------------------------------------------------
# One section per topic below, each headed "# === section: <topic> ===".


# === section: sweep (planar swept area, Wagner's Figure 3) ===
def _sweep_patch(geom, **kw):
    """A matplotlib PathPatch of a (multi)polygon, holes included; None for empty or
    non-areal geometries."""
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


def _sweep_add(ax, geoms, **kw) -> None:
    for g in geoms:
        if g is None:
            continue
        if g.geom_type in ("LineString", "Point", "MultiPoint"):
            xy = np.asarray(g.coords) if g.geom_type != "MultiPoint" else np.array([q.coords[0] for q in g.geoms])
            ax.plot(xy[:, 0], xy[:, 1], color=kw.get("edgecolor", "k"), lw=kw.get("linewidth", 1))
            continue
        patch = _sweep_patch(g, **kw)
        if patch is not None:
            ax.add_patch(patch)


def draw_sweep(
    paths,
    *,
    obstacles=(),
    positions=(),
    control_positions=(),
    hulls_by_level=None,
    lower_region=None,
    upper_region=None,
    title: str | None = None,
    units: str = "scene units",
) -> None:
    """Wagner's Figure 3 for a planar motion: two panels sharing the axes.

    Left: the obstacles, the figure at several positions, its control structure (the figure
    mapped by every control position) and the control-position hulls at subdivision levels
    0, 1, 2.  Right: the obstacles, the outer bound (union of hulls) and the inner bound (union
    of positions) of the swept area.  All inputs are shapely geometries in world coordinates;
    ``hulls_by_level`` maps a level to a sequence of hulls.  Writes each of ``paths``.
    """
    fig, axes = plt.subplots(1, 2, figsize=(13, 6), sharex=True, sharey=True, layout="constrained")
    left, right = axes
    level_colors = {0: "#9e9e9e", 1: "#ef8a17", 2: "#2e8b57"}
    for ax in axes:
        _sweep_add(ax, obstacles, facecolor="#555555", edgecolor="#222222", linewidth=0.8, zorder=5)
        ax.set_aspect("equal")
        ax.grid(True, lw=0.3, alpha=0.5)
        label_axes(ax, units)
    if obstacles:
        left.fill([], [], facecolor="#555555", edgecolor="#222222", label="obstacles")
    for level, hulls in sorted((hulls_by_level or {}).items()):
        color = level_colors.get(level, "#5b6bbf")
        _sweep_add(left, hulls, facecolor=matplotlib.colors.to_rgba(color, 0.10), edgecolor=color,
                   linewidth=1.4 if level == 0 else 0.9, linestyle="--" if level == 0 else "-",
                   zorder=2 + level)
        left.plot([], [], color=color, ls="--" if level == 0 else "-", label=f"hulls, level {level}")
    _sweep_add(left, control_positions, facecolor="none", edgecolor="#c0392b", linewidth=0.7,
               linestyle=":", zorder=6)
    left.plot([], [], color="#c0392b", ls=":", label="control positions")
    for ax in axes:
        _sweep_add(ax, positions, facecolor="#f4d03f", edgecolor="k", linewidth=0.8, alpha=0.85, zorder=7)
    left.plot([], [], color="k", label="figure positions")
    left.set_title("control structure and hulls")
    if upper_region is not None:
        _sweep_add(right, [upper_region], facecolor="#cfe3f5", edgecolor="#3b78b5", linewidth=0.8, zorder=1)
        right.plot([], [], color="#3b78b5", label="outer bound (hulls)")
    if lower_region is not None:
        _sweep_add(right, [lower_region], facecolor="#6fa8dc", edgecolor="none", zorder=2)
        right.plot([], [], color="#6fa8dc", lw=6, label="inner bound (positions)")
    right.set_title("swept area")
    for ax in axes:
        ax.autoscale_view()
    handles, labels = [], []
    for ax in axes:
        h, lab = ax.get_legend_handles_labels()
        handles += h
        labels += lab
    if handles:  # below both panels, outside the data
        fig.legend(handles, labels, loc="outside lower center", ncol=min(len(handles), 4),
                   fontsize=8, frameon=False)
    fig.suptitle(title or "swept area (Wagner, Figure 3)")
    save_figure(fig, paths)


# === section: fourbar (spherical four-bar: sphere, pivots, links, coupler curve) ===
def _fourbar_arc(a, b, n: int = 40):
    """Points (n, 3) of the shorter great-circle arc from unit vector a to unit vector b."""
    from ratmotion.motions.quaternion import arc_angle

    a = np.asarray(a, float)
    b = np.asarray(b, float)
    ang = float(arc_angle(a, b))
    s = np.linspace(0.0, 1.0, n)[:, None]
    if ang < 1e-9:
        return np.repeat(a[None], n, axis=0)
    return (np.sin((1 - s) * ang) * a + np.sin(s * ang) * b) / np.sin(ang)


def draw_fourbar(linkage, displacements, path, *, coupler_point=None, samples: int = 720,
                 title: str | None = None) -> None:
    """Picture of a spherical four-bar (``ratmotion.motions.fourbar.SphericalFourBar``): the
    unit sphere, fixed pivots and fixed link, the driving, coupler and driven links at the
    coupler position nearest the first displacement, the coupler curve (trajectory of
    ``coupler_point``, default the midpoint of the coupler arc, loop by loop) and the point's
    positions under the given ``displacements`` (n, 4), numbered from 0.  Titled ``title``
    (default: the linkage's link angles); axes in units of the sphere's radius with ticks at
    -1, 0 and 1 only (no overlapping tick labels), the legend outside the sphere.  Written to
    ``path``."""
    from ratmotion.motions.quaternion import quaternion_to_matrix

    q = None if displacements is None else np.asarray(displacements, float)
    c = np.asarray(coupler_point, float) if coupler_point is not None else linkage.p1 + linkage.p2
    c = c / np.linalg.norm(c)
    fig = plt.figure(figsize=(8.5, 6.5), layout="constrained")
    ax = fig.add_subplot(projection="3d")
    uu, vv = np.meshgrid(np.linspace(0, 2 * np.pi, 37), np.linspace(0, np.pi, 19))
    ax.plot_wireframe(np.cos(uu) * np.sin(vv), np.sin(uu) * np.sin(vv), np.cos(vv),
                      color="0.85", linewidth=0.4)
    for k, s in enumerate(linkage.sample(samples)):
        ok = np.all(np.isfinite(s), axis=1)
        pts = quaternion_to_matrix(s[ok]) @ c
        ax.plot(*pts.T, color="tab:purple", linewidth=1.2, label="coupler curve" if k == 0 else None)
    m1, m2 = linkage.m1, linkage.m2
    ax.plot(*_fourbar_arc(m1, m2).T, color="k", linewidth=2.5, label="fixed link")
    ax.scatter(*np.stack([m1, m2]).T, color="k", marker="^", s=50, depthshade=False)
    if q is not None and len(q):
        near = linkage.nearest(q[:1])
        lp = linkage.loops()[int(near.loop[0])]
        r = quaternion_to_matrix(linkage.loop_positions(lp, near.u[:1])[0])
        p1w, p2w = r @ linkage.p1, r @ linkage.p2
        ax.plot(*_fourbar_arc(m1, p1w).T, color="tab:blue", linewidth=2, label="driving link")
        ax.plot(*_fourbar_arc(p1w, p2w).T, color="tab:green", linewidth=2, label="coupler")
        ax.plot(*_fourbar_arc(p2w, m2).T, color="tab:red", linewidth=2, label="driven link")
        ax.scatter(*np.stack([p1w, p2w]).T, color="tab:green", s=30, depthshade=False)
        given = quaternion_to_matrix(q, "displacements") @ c
        ax.scatter(*given.T, color="tab:orange", s=25, depthshade=False, label="given positions")
        for i, g in enumerate(given):
            ax.text(*(1.06 * g), str(i), fontsize=7)
    look = given.mean(axis=0) if q is not None and len(q) else m1 + m2
    if np.linalg.norm(look) > 1e-9:  # look at the given positions from outside the sphere
        look = look / np.linalg.norm(look)
        ax.view_init(elev=float(np.degrees(np.arcsin(look[2]))),
                     azim=float(np.degrees(np.arctan2(look[1], look[0]))))
    ax.set_box_aspect((1, 1, 1))
    ax.set_xlim(-1, 1)
    ax.set_ylim(-1, 1)
    ax.set_zlim(-1, 1)
    for name, axis in zip("xyz", (ax.xaxis, ax.yaxis, ax.zaxis)):
        axis.set_ticks([-1.0, 0.0, 1.0])
        axis.set_label_text(f"{name} (sphere radii)")
    ax.tick_params(labelsize=7, pad=1)
    handles, labels = ax.get_legend_handles_labels()
    fig.legend(handles, labels, loc="outside right center", fontsize=8, frameon=False)
    if title is None:
        angles = ", ".join(f"{k} {np.degrees(getattr(linkage, k)):.1f} deg" for k in ("a", "b", "c", "g")
                           if isinstance(getattr(linkage, k, None), (float, np.floating)))
        title = "spherical four-bar" + (f": {angles}" if angles else "")
    ax.set_title(title, fontsize=10)
    save_figure(fig, [path])


# === section: motion ===
#: Markers of the given poses: (label, matplotlib marker style), shared by every picture.
POSE_MARKERS = {
    "start": dict(marker="o", color="tab:green", mec="k", ms=8, ls="none"),
    "via": dict(marker="D", color="k", mfc="white", ms=6, ls="none"),
    "goal": dict(marker="s", color="tab:red", mec="k", ms=8, ls="none"),
}
#: Face and edge colour of obstacles.
OBSTACLE_STYLE = dict(facecolor="0.62", edgecolor="0.3", linewidth=0.7)


def _figure_outline(figure_points: np.ndarray) -> np.ndarray:
    """Closed outline (m+1, 2) of a polygon given by its vertices (m, 2)."""
    return np.vstack([figure_points, figure_points[:1]])


def obstacle_geometry(obstacle):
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
        patch = _sweep_patch(obstacle_geometry(ob), zorder=zorder, **kw)
        if patch is not None:
            ax.add_patch(patch)
            out.append(patch)
    if out and label:
        out[0].set_label(label)
    return out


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


def draw_planar_motion(
    motion,
    figure_points,
    paths,
    *,
    poses=None,
    n_positions: int = 9,
    title: str | None = None,
    obstacles=None,
    extra=None,
    units: str = "scene units",
    view=None,
) -> None:
    """Picture of a planar motion like Wagner's Figures 2 and 8.

    Draws the moving figure (polygon vertices ``figure_points`` (m, 2) in the body frame) at
    ``n_positions`` parameter values, the trajectory of the reference point and of every
    figure vertex, the control structure (the figure mapped by each control position, drawn
    where the weight is positive, and the control polygon of the reference point), and the
    given ``poses`` (k, 3) with distinct start, via and goal markers.  ``obstacles`` are
    outlines (m_i, 2), shapely geometries or scene shapes (:func:`obstacle_geometry`), drawn
    with their holes open; ``extra(ax)`` may draw more (labelled artists join the legend).
    Axis labels carry ``units``; the legend is outside the axes, right of them; ``view``
    ``((xmin, ymin), (xmax, ymax))`` fixes the limits.  Writes every path of ``paths``.
    """
    F = np.asarray(figure_points, dtype=float)
    a, b = motion.t_range
    fig, ax = plt.subplots(figsize=(8.5, 6))
    draw_obstacles(ax, obstacles, label="obstacles")
    tt = np.linspace(a, b, 600)
    ref = motion.matrices(tt)[:, 1:, 0]
    verts = motion.transform_points(tt, F)  # (600, m, 2)
    for j in range(F.shape[0]):
        ax.plot(verts[:, j, 0], verts[:, j, 1], color="tab:blue", lw=0.5, alpha=0.35, zorder=2,
                label="vertex trajectories" if j == 0 else None)
    ax.plot(ref[:, 0], ref[:, 1], color="tab:red", lw=1.6, label="reference point", zorder=3)
    # control structure
    w = motion.weights
    cp = motion.figure_control_points(F)
    for i in range(cp.shape[0]):
        if w[i] > 0:
            ax.plot(*_figure_outline(cp[i]).T, color="tab:green", lw=0.7, ls="--", alpha=0.8,
                    zorder=2)
    rc = motion.trajectory([0.0, 0.0])
    ax.plot(rc.points[:, 0], rc.points[:, 1], "o:", color="tab:green", ms=3, lw=0.8,
            label="control structure", zorder=2)
    ts = np.linspace(a, b, n_positions)
    pos = motion.transform_points(ts, F)
    for k in range(n_positions):
        ax.fill(*_figure_outline(pos[k]).T, facecolor="tab:blue", alpha=0.18, edgecolor="tab:blue",
                lw=1.0, zorder=4, label="body positions" if k == 0 else None)
    if poses is not None:
        mark_poses(ax, poses)
    if extra is not None:
        extra(ax)
    ax.set_aspect("equal")
    if view is not None:
        (x0, y0), (x1, y1) = view
        ax.set_xlim(x0, x1)
        ax.set_ylim(y0, y1)
    label_axes(ax, units)
    ax.grid(True, lw=0.3, alpha=0.5)
    legend_outside(ax)
    ax.set_title(title or f"planar rational motion, degree {motion.degree}, "
                 f"{motion.control.shape[0]} control positions")
    save_figure(fig, paths)


def draw_planar_scene(paths, *, body=None, obstacles=(), poses=None, bounds=None,
                      title: str = "", units: str = "scene units") -> None:
    """A planar scene without a motion: obstacles (holes open), the workspace bounds, and the
    body at the given ``poses`` (k, 3) (start, via, goal markers).  ``body`` is an outline
    (m, 2) or a scene shape; writes every path of ``paths``."""
    from shapely import affinity

    fig, ax = plt.subplots(figsize=(8.5, 6))
    draw_obstacles(ax, obstacles, label="obstacles")
    if bounds is not None:
        lo, hi = np.asarray(bounds, float)[:, :2]
        ax.plot([lo[0], hi[0], hi[0], lo[0], lo[0]], [lo[1], lo[1], hi[1], hi[1], lo[1]],
                color="0.3", lw=0.8, label="workspace")
    if poses is not None and body is not None:
        g = obstacle_geometry(body)
        for k, (x, y, phi) in enumerate(np.asarray(poses, float)[:, :3]):
            placed = affinity.translate(affinity.rotate(g, phi, origin=(0, 0), use_radians=True), x, y)
            _sweep_add(ax, [placed], facecolor=matplotlib.colors.to_rgba("tab:blue", 0.2),
                       edgecolor="tab:blue", linewidth=1.0, zorder=4)
        ax.plot([], [], color="tab:blue", lw=1.0, label="body at the poses")
    if poses is not None:
        mark_poses(ax, poses)
    ax.set_aspect("equal")
    ax.autoscale_view()
    label_axes(ax, units)
    ax.grid(True, lw=0.3, alpha=0.5)
    legend_outside(ax)
    ax.set_title(title or "planar scene")
    save_figure(fig, paths)


def _plan_poses(scene):
    plan = getattr(scene, "plan", None)
    if plan is None:
        return None
    return np.vstack([np.asarray(plan.start, float)[None], np.asarray(plan.via, float).reshape(
        -1, len(plan.start)), np.asarray(plan.goal, float)[None]])


def _shape_outline(shape) -> np.ndarray:
    """Outline (m, 2) of a planar scene shape's shell (circles as 64-gons)."""
    if shape.kind == "circle":
        a = np.linspace(0.0, 2 * np.pi, 64, endpoint=False)
        return np.asarray(shape.center, float) + shape.radius * np.stack([np.cos(a), np.sin(a)], 1)
    return np.asarray(shape.polygon, float)


def draw_scene_thumbnail(path, scene, motion=None, *, title: str = "") -> None:
    """The picture of a scene for batch reports: planar, its motion among its obstacles
    (:func:`draw_planar_motion`, holes open) or, without a motion, the scene itself
    (:func:`draw_planar_scene`); spatial, three orthographic views in a 2 x 2 grid
    (:func:`draw_spatial_scene`).  ``scene`` is a loaded scene; writes ``path``."""
    from ratmotion.planning.spaces import space_of

    if not space_of(scene).planar:
        draw_spatial_scene([path], scene, motion, title=title, layout="grid", n_positions=5)
        return
    poses = scene.motion.poses if scene.motion is not None else None
    if poses is None:
        poses = _plan_poses(scene)
    if motion is not None and scene.body is not None:
        draw_planar_motion(motion, _shape_outline(scene.body), [path], poses=poses,
                           n_positions=6, title=title, obstacles=scene.obstacles)
    else:
        draw_planar_scene([path], body=scene.body, obstacles=scene.obstacles, poses=poses,
                          bounds=scene.bounds, title=title)


# === section: plan (keyframe search: polyline, keyframes, certified motion) ===
def _plan_outline(geom) -> np.ndarray:
    """Exterior ring (m, 2) of a polygon, or of the largest part of a multipolygon."""
    if geom.geom_type == "MultiPolygon":
        geom = max(geom.geoms, key=lambda g: g.area)
    return np.asarray(geom.exterior.coords, dtype=float)[:-1]


def draw_plan(problem, result, path, *, n_positions: int = 9) -> None:
    """Picture of a planning result (``problem``: a ``keyframes.PlanProblem``, ``result``: a
    ``keyframes.PlanResult``).

    Planar: the obstacles (holes open), the workspace, the planner's polyline (dashed, drawn
    above the reference curve), the keyframes (triangles), collisions found (crosses), the
    start, via and goal poses (distinct markers), and for the certified (or best) motion the
    body at ``n_positions`` positions, the trajectory of the reference point and the control
    structure (:func:`draw_planar_motion`); axis labels with units, legend outside the axes.
    Spatial: three orthographic views (:func:`draw_spatial_views`) of the obstacles as meshed,
    the body at ``n_positions`` positions, the reference trajectory, polyline, keyframes and
    poses.
    """
    poly = np.asarray(result.polyline, dtype=float)
    kf = np.asarray(result.keyframes, dtype=float)
    motion = result.motion if result.motion is not None else result.best_motion
    verdict = result.verdict
    title = (f"{problem.name}: {verdict}, {len(kf)} keyframes"
             + (f", {result.scheme} scheme" if result.scheme else ""))
    from ratmotion.planning.spaces import space_of

    if not space_of(problem).planar:
        positions, trajectory = [], None
        if motion is not None:
            a, b = motion.t_range
            positions = _placed(problem.body.mesh, motion.matrices(np.linspace(a, b, n_positions)))
            M = motion.matrices(np.linspace(a, b, 400))
            trajectory = M[:, 1:, 0] / M[:, :1, 0]
        draw_spatial_views([path], obstacles=[o.mesh for o in problem.obstacles],
                           positions=positions, trajectory=trajectory,
                           polyline=poly[:, 1:4] if poly.size else None,
                           keyframes=kf[:, 1:4] if kf.size else None,
                           poses=np.asarray(problem.poses, float), title=title)
        return

    def extra(ax):
        b = np.asarray(problem.bounds, dtype=float)
        ax.plot([b[0, 0], b[1, 0], b[1, 0], b[0, 0], b[0, 0]],
                [b[0, 1], b[0, 1], b[1, 1], b[1, 1], b[0, 1]], color="0.3", lw=0.8,
                label="workspace", zorder=1)
        if poly.size:  # above the reference curve (zorder 3) and the body positions (4)
            ax.plot(poly[:, 1], poly[:, 2], "--", color="tab:orange", lw=1.8, zorder=6,
                    label="planner polyline")
        if kf.size:
            ax.plot(kf[:, 1], kf[:, 2], "^", color="k", ms=6, zorder=7, label="keyframes")
        for n, (t, _) in enumerate(result.collisions):
            if motion is not None and t is not None:
                p = motion.matrices(np.array([t]))[0, 1:, 0]
                ax.plot(p[0], p[1], "x", color="red", ms=10, mew=2, zorder=9,
                        label="collision" if n == 0 else None)
        mark_poses(ax, np.asarray(problem.poses, dtype=float))
        # the workspace, not the far control positions of small weights, sets the view
        pad = 0.05 * float((b[1, :2] - b[0, :2]).max())
        ax.set_xlim(b[0, 0] - pad, b[1, 0] + pad)
        ax.set_ylim(b[0, 1] - pad, b[1, 1] + pad)

    F = _plan_outline(problem.body.region(kind="inner", sides=48))
    obstacles = [s.region(kind="inner", sides=64) for s in problem.obstacles.shapes]
    if motion is not None:
        draw_planar_motion(motion, F, [path], n_positions=n_positions, title=title,
                           obstacles=obstacles, extra=extra)
        return
    fig, ax = plt.subplots(figsize=(8.5, 6))
    draw_obstacles(ax, obstacles, label="obstacles")
    extra(ax)
    ax.set_aspect("equal")
    label_axes(ax)
    ax.grid(True, lw=0.3, alpha=0.5)
    legend_outside(ax)
    ax.set_title(title)
    save_figure(fig, [path])


# === section: spatial (3-D obstacles, sampled body positions, swept volume) ===


def draw_spatial_sweep(paths, *, obstacles=(), positions=(), swept=None, title: str = "",
                       max_faces: int = 4000) -> None:
    """Picture of a spatial sweep in three orthographic views (:func:`draw_spatial_views`):
    obstacles (grey silhouettes, holes open), sampled body positions (blue) and the swept
    volume's outer bound (orange, translucent); writes each path of ``paths`` (PNG or SVG).

    Parameters
    ----------
    paths : sequence of str or Path or None
    obstacles, positions : sequences of (vertices (n, 3), faces (m, 3)) or trimesh meshes
    swept : (vertices, faces) or mesh or None
    max_faces : int
        Kept for callers; silhouettes are exact unions of the projected triangles (meshes above
        20000 faces are thinned, pictures only).
    """
    draw_spatial_views([p for p in paths if p is not None], obstacles=obstacles,
                       positions=positions, swept=swept, title=title or "swept volume")


# === section: spatial views (three orthographic views of a spatial motion) ===
#: The three views of :func:`draw_spatial_views`: (title, horizontal axis, vertical axis).
SPATIAL_VIEWS = (("top view (x-y)", 0, 1), ("front view (x-z)", 0, 2), ("side view (y-z)", 1, 2))


def _silhouette(mesh, i: int, j: int, max_faces: int = 20000):
    """The orthographic silhouette of a mesh on axes (i, j): the union of its projected
    triangles (a shapely geometry; exact for the projection of a solid)."""
    import shapely

    v, f = (mesh.vertices, mesh.faces) if hasattr(mesh, "faces") else mesh
    tri = np.asarray(v, float)[np.asarray(f, int)][:, :, [i, j]]
    if len(tri) > max_faces:  # pictures only: a thinned subset of very large meshes
        tri = tri[:: int(np.ceil(len(tri) / max_faces))]
    a, b = tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]
    area = np.abs(a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0])
    keep = area > 1e-12 * max(float(np.abs(tri).max()), 1e-300) ** 2
    return shapely.union_all(shapely.polygons(tri[keep]))


def draw_spatial_views(paths, *, obstacles=(), positions=(), trajectory=None, poses=None,
                       polyline=None, keyframes=None, swept=None, title: str = "",
                       units: str = "scene units", layout: str = "row") -> None:
    """Three orthographic views (top x-y, front x-z, side y-z) of a spatial motion: obstacle
    silhouettes (grey, holes open), body positions (blue outlines), the reference point's
    trajectory (red), the planner's polyline (orange, drawn above the trajectory), keyframes
    (black triangles), given poses (start: green circle, via: black diamonds, goal: red
    square) and a swept-volume silhouette (orange, translucent).  Writes every path of
    ``paths`` (PNG or SVG by suffix).

    Parameters
    ----------
    paths : sequence of str or Path
    obstacles, positions : sequences of trimesh meshes or (vertices (n, 3), faces (m, 3))
    trajectory, polyline, keyframes, poses : arrays (k, >=3) of positions (first three columns)
    swept : mesh or (vertices, faces) or None
    layout : {"row", "grid"}
        The three views side by side with the legend below (``"row"``), or in a 2 x 2 grid
        whose fourth cell holds the legend (``"grid"``, for thumbnails).
    """
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    if layout == "grid":
        fig, grid = plt.subplots(2, 2, figsize=(9, 7.5), layout="constrained")
        axes = [grid[0, 0], grid[0, 1], grid[1, 0]]
        grid[1, 1].axis("off")
    else:
        fig, axes = plt.subplots(1, 3, figsize=(13, 4.8), layout="constrained")
    pts = []
    for ax, (name, i, j) in zip(axes, SPATIAL_VIEWS):
        for mesh in obstacles:
            _sweep_add(ax, [_silhouette(mesh, i, j)], facecolor="0.6", edgecolor="0.35",
                       linewidth=0.6, alpha=0.8, zorder=1)
        if swept is not None:
            _sweep_add(ax, [_silhouette(swept, i, j)], facecolor="tab:orange", edgecolor="none",
                       alpha=0.25, zorder=2)
        for mesh in positions:
            _sweep_add(ax, [_silhouette(mesh, i, j)], facecolor="tab:blue", edgecolor="tab:blue",
                       linewidth=0.8, alpha=0.25, zorder=3)
        for arr, style in ((trajectory, dict(color="tab:red", lw=1.6, zorder=4)),
                           (polyline, dict(color="tab:orange", lw=1.4, ls="--", zorder=5))):
            if arr is not None and len(arr):
                a = np.asarray(arr, float)
                ax.plot(a[:, i], a[:, j], **style)
                pts.append(a[:, :3])
        if keyframes is not None and len(keyframes):
            k = np.asarray(keyframes, float)
            ax.plot(k[:, i], k[:, j], "^", color="k", ms=5, zorder=6)
        if poses is not None and len(poses):
            p = np.asarray(poses, float)
            pts.append(p[:, :3])
            mark_poses(ax, p, i, j)
        ax.set_title(name, fontsize=10)
        ax.set_xlabel(f"{'xyz'[i]} ({units})")
        ax.set_ylabel(f"{'xyz'[j]} ({units})")
        ax.set_aspect("equal", adjustable="datalim")
        ax.autoscale_view()
        ax.grid(True, lw=0.3, alpha=0.5)
    handles = [Patch(facecolor="0.6", edgecolor="0.35", label="obstacles"),
               Patch(facecolor="tab:blue", alpha=0.25, edgecolor="tab:blue", label="body positions")]
    if swept is not None:
        handles.append(Patch(facecolor="tab:orange", alpha=0.25, label="swept volume (outer bound)"))
    if trajectory is not None:
        handles.append(Line2D([], [], color="tab:red", lw=1.6, label="reference point"))
    if polyline is not None:
        handles.append(Line2D([], [], color="tab:orange", ls="--", lw=1.4, label="planner polyline"))
    if keyframes is not None:
        handles.append(Line2D([], [], color="k", marker="^", ls="none", label="keyframes"))
    if poses is not None:
        handles.append(Line2D([], [], label="start", **POSE_MARKERS["start"]))
        if len(poses) > 2:
            handles.append(Line2D([], [], label="via", **POSE_MARKERS["via"]))
        handles.append(Line2D([], [], label="goal", **POSE_MARKERS["goal"]))
    if layout == "grid":
        grid[1, 1].legend(handles=handles, loc="center", fontsize=9, frameon=False)
    else:
        fig.legend(handles=handles, loc="outside lower center", ncol=min(len(handles), 8),
                   fontsize=8, frameon=False)
    fig.suptitle(title or "spatial motion")
    save_figure(fig, paths)


def _placed(mesh, matrices) -> list:
    """(vertices, faces) of ``mesh`` under each spatial motion matrix (4 x 4, weight first)."""
    v = np.asarray(mesh.vertices, float)
    out = []
    for M in np.asarray(matrices, float):
        M = M / M[0, 0]
        out.append((v @ M[1:, 1:].T + M[1:, 0], mesh.faces))
    return out


def draw_spatial_scene(paths, scene, motion=None, *, title: str = "", layout: str = "row",
                       n_positions: int = 7, polyline=None, keyframes=None) -> None:
    """Three orthographic views of a spatial scene (:func:`draw_spatial_views`): obstacles as
    the meshes the geometry layer checks (spheres, cylinders, capsules as what they are), and
    with a ``motion`` the body at ``n_positions`` positions and the reference trajectory, else
    the body at the ``[plan]`` poses; the ``[motion]`` or ``[plan]`` poses are marked."""
    from ratmotion.motions.spatial import pose_to_matrix
    from ratmotion.planning.scene.convert import scene_solids

    body, obstacles = scene_solids(scene)
    poses = scene.motion.poses if scene.motion is not None else None
    if poses is None:
        poses = _plan_poses(scene)
    trajectory = None
    positions: list = []
    if motion is not None:
        a, b = motion.t_range
        positions = _placed(body.mesh, motion.matrices(np.linspace(a, b, n_positions)))
        M = motion.matrices(np.linspace(a, b, 400))
        trajectory = M[:, 1:, 0] / M[:, :1, 0]
    elif poses is not None:
        positions = _placed(body.mesh, pose_to_matrix(np.asarray(poses, float)))
    draw_spatial_views(paths, obstacles=[o.mesh for o in obstacles], positions=positions,
                       trajectory=trajectory, poses=poses, polyline=polyline,
                       keyframes=keyframes, title=title, layout=layout)


# === section: weight positions and rotation centres (Wagner, Figure 2, eqs. 4-5) ===
def draw_weight_positions(ax, motion, figure_points, *, centres_at=None) -> None:
    """Draw on ``ax`` the weight positions ``F_i = E_i + E_{i+1}`` of the figure (broken
    lines, as in Wagner's Figure 2) and the weight points of the reference point's trajectory;
    with ``centres_at`` (parameters), the rotation centres of the motion's positions there
    (eq. 4; translations have none and are skipped)."""
    from ratmotion.motions.planar import pose_rotation_centre, weight_points

    F = np.asarray(figure_points, dtype=float)
    wp = weight_points(motion, np.concatenate([F, [[0.0, 0.0]]]))
    for i in range(wp.shape[0]):
        ax.plot(*_figure_outline(wp[i, :-1]).T, color="tab:purple", lw=0.7, ls=(0, (4, 3)), alpha=0.8,
                label="weight positions" if i == 0 else None)
    ax.plot(wp[:, -1, 0], wp[:, -1, 1], "s", color="tab:purple", ms=3, label="weight points")
    if centres_at is not None:
        c = pose_rotation_centre(motion.poses(np.asarray(centres_at, dtype=float)))
        c = c[np.all(np.isfinite(c), axis=1)]
        ax.plot(c[:, 0], c[:, 1], "x", color="tab:orange", ms=6, label="rotation centres")
