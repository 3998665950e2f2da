"""Planar pictures (motions, scenes, Wagner's Figure 3 of a swept area, plans, batch
thumbnails) and, for the callers that import them from here, every picture of the package.

Each ``draw_*`` function takes plain arrays or ratmotion objects, writes the files it is given
(PNG, SVG or PDF by suffix) and returns nothing.  The modules of :mod:`ratmotion.pictures`:

* :mod:`~ratmotion.pictures.figure_io`: the Agg backend, ``save_figure``, progress lines;
* :mod:`~ratmotion.pictures.artists`: styles, markers, legends, geometries as patches;
* :mod:`~ratmotion.pictures.mesh_views`: meshes in 2-D panels (views, simplification, shading);
* :mod:`~ratmotion.pictures.spatial`: the four views of spatial scenes, sweeps and plans;
* :mod:`~ratmotion.pictures.fourbar_sphere`: spherical four-bars on the sphere;
* :mod:`~ratmotion.pictures.contacts`: the contact witness of a collision;
* :mod:`~ratmotion.pictures.task_pictures`: a check's collision and a sweep's region;
* this module: the planar pictures.
"""

from __future__ import annotations

import numpy as np

from ratmotion.pictures import figure_io
from ratmotion.pictures.artists import (
    OBSTACLE_STYLE,
    POSE_MARKERS,
    add_geometries as _sweep_add,
    balanced_limits,
    draw_obstacles,
    emphasize_thin,
    figure_outline as _figure_outline,
    label_axes,
    legend_outside,
    mark_poses,
    obstacle_geometry,
)
from ratmotion.pictures.figure_io import PICTURE_SUFFIXES
from ratmotion.pictures.fourbar_sphere import draw_fourbar
from ratmotion.pictures.spatial import (
    SPATIAL_VIEWS,
    draw_spatial_scene,
    draw_spatial_sweep,
    draw_spatial_views,
    placed_meshes,
)

import matplotlib  # noqa: E402
import matplotlib.pyplot as plt  # noqa: E402

__all__ = [
    "PICTURE_SUFFIXES",
    "save_figure",
    "draw_planar_motion",
    "planar_motion_axes",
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
    "shape_outline",
    "figure_parts",
    "plan_poses",
]


def save_figure(fig, paths) -> None:
    """:func:`ratmotion.pictures.figure_io.save_figure` (kept here for callers)."""
    figure_io.save_figure(fig, paths)


# === section: sweep (planar swept area, Wagner's Figure 3) ===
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
    figure_io.save_figure(fig, paths)



# === section: motion ===
def planar_motion_axes(ax, motion, figure_points, *, poses=None, n_positions: int = 9,
                       obstacles=None, control: bool = True, positions: bool = True,
                       units: str = "scene units") -> list:
    """Draw a planar motion on ``ax`` (the content of :func:`draw_planar_motion`): obstacles
    (holes open), vertex trajectories, the reference point's trajectory, with ``control`` the
    control structure, with ``positions`` the figure at ``n_positions`` parameter values, and
    the given ``poses``.  Returns the obstacles' shapely geometries (for
    :func:`~ratmotion.pictures.artists.emphasize_thin` once the limits are set)."""
    parts = figure_parts(figure_points)
    F = np.concatenate(parts)
    cuts = np.cumsum([len(p) for p in parts])[:-1]
    a, b = motion.t_range
    geoms = [obstacle_geometry(o) for o in (obstacles or ())]
    draw_obstacles(ax, geoms, label="obstacles")
    tt = np.linspace(a, b, 600)
    ref = motion.matrices(tt)[:, 1:, 0]
    verts = motion.transform_points(tt, F)  # (600, m, 2)
    for j in range(F.shape[0]):
        ax.plot(verts[:, j, 0], verts[:, j, 1], color="tab:blue", lw=0.5, alpha=0.35, zorder=2,
                label="vertex trajectories" if j == 0 else None)
    ax.plot(ref[:, 0], ref[:, 1], color="tab:red", lw=1.6, label="reference point", zorder=3)
    if control:
        w = motion.weights
        cp = motion.figure_control_points(F)
        for i in range(cp.shape[0]):
            if w[i] > 0:
                for part in np.split(cp[i], cuts):
                    ax.plot(*_figure_outline(part).T, color="tab:green", lw=0.7, ls="--",
                            alpha=0.8, zorder=2)
        rc = motion.trajectory([0.0, 0.0])
        ax.plot(rc.points[:, 0], rc.points[:, 1], "o:", color="tab:green", ms=3, lw=0.8,
                label="control structure", zorder=2)
    if positions:
        ts = np.linspace(a, b, n_positions)
        pos = motion.transform_points(ts, F)
        for k in range(n_positions):
            for j, part in enumerate(np.split(pos[k], cuts)):
                ax.fill(*_figure_outline(part).T, facecolor="tab:blue", alpha=0.18,
                        edgecolor="tab:blue", lw=1.0, zorder=4,
                        label="body positions" if k == 0 and j == 0 else None)
    if poses is not None:
        mark_poses(ax, poses)
    ax.set_aspect("equal")
    label_axes(ax, units)
    ax.grid(True, lw=0.3, alpha=0.5)
    return geoms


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
    with their holes open, thin ones outlined thickly so that they show; ``extra(ax)`` may
    draw more (labelled artists join the legend, limits it sets are kept).  Axis labels carry
    ``units``; the legend is outside the axes, right of them; ``view`` ``((xmin, ymin), (xmax,
    ymax))`` fixes the limits, else they fit the data, widened across for a long thin scene
    (:func:`~ratmotion.pictures.artists.balanced_limits`).  Writes every path of ``paths``.
    """
    fig, ax = plt.subplots(figsize=(8.5, 6))
    geoms = planar_motion_axes(ax, motion, figure_points, poses=poses, n_positions=n_positions,
                               obstacles=obstacles, units=units)
    if extra is not None:
        extra(ax)
    if view is not None:
        (x0, y0), (x1, y1) = view
        ax.set_xlim(x0, x1)
        ax.set_ylim(y0, y1)
    elif ax.get_autoscalex_on() and ax.get_autoscaley_on():
        balanced_limits(ax)
    emphasize_thin(ax, geoms)
    legend_outside(ax)
    ax.set_title(title or f"planar rational motion, degree {motion.degree}, "
                 f"{motion.control.shape[0]} control positions")
    figure_io.save_figure(fig, paths)


def draw_planar_scene(paths, *, body=None, obstacles=(), poses=None, bounds=None,
                      title: str = "", units: str = "scene units") -> None:
    """A planar scene without a motion: obstacles (holes open), the workspace bounds, and the
    body at the given ``poses`` (k, 3) (start, via, goal markers).  ``body`` is an outline
    (m, 2) or a scene shape; writes every path of ``paths``."""
    from shapely import affinity

    fig, ax = plt.subplots(figsize=(8.5, 6))
    geoms = [obstacle_geometry(o) for o in (obstacles or ())]
    draw_obstacles(ax, geoms, label="obstacles")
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
    balanced_limits(ax)
    emphasize_thin(ax, geoms)
    label_axes(ax, units)
    ax.grid(True, lw=0.3, alpha=0.5)
    legend_outside(ax)
    ax.set_title(title or "planar scene")
    figure_io.save_figure(fig, paths)


def plan_poses(scene):
    """The ``[plan]`` poses of a scene (start, vias, goal) as rows, or None without a plan."""
    plan = getattr(scene, "plan", None)
    if plan is None:
        return None
    return np.vstack([np.asarray(plan.start, float)[None], np.asarray(plan.via, float).reshape(
        -1, len(plan.start)), np.asarray(plan.goal, float)[None]])


def figure_parts(figure_points) -> list[np.ndarray]:
    """A drawn figure as its parts: an (m, 2) array is one part, a list of them a figure of
    several polygons (a body of ``polygons = [...]``, one rigid body)."""
    if isinstance(figure_points, (list, tuple)) and figure_points and np.ndim(figure_points[0]) == 2:
        return [np.asarray(p, dtype=float) for p in figure_points]
    return [np.asarray(figure_points, dtype=float)]


def shape_outline(shape) -> np.ndarray | list[np.ndarray]:
    """Outline (m, 2) of a planar scene shape's shell (circles as 64-gons); for a body of
    several polygons the list of their outer rings (:func:`figure_parts`)."""
    if shape.kind == "circle":
        a = np.linspace(0.0, 2 * np.pi, 64, endpoint=False)
        return np.asarray(shape.center, float) + shape.radius * np.stack([np.cos(a), np.sin(a)], 1)
    if getattr(shape, "parts", ()):
        return [np.asarray(p, float) for p in shape.parts]
    return np.asarray(shape.polygon, float)


def draw_scene_thumbnail(path, scene, motion=None, *, title: str = "", progress=False) -> None:
    """The picture of a scene for batch reports: planar, its motion among its obstacles
    (:func:`draw_planar_motion`, holes open) or, without a motion, the scene itself
    (:func:`draw_planar_scene`); spatial, four views in a 2 x 2 grid
    (:func:`~ratmotion.pictures.spatial.draw_spatial_scene`).  ``scene`` is a loaded scene;
    writes ``path``."""
    from ratmotion.planning.spaces import space_of

    if not space_of(scene).planar:
        draw_spatial_scene([path], scene, motion, title=title, layout="grid", n_positions=5,
                           progress=progress)
        return
    poses = scene.motion.poses if scene.motion is not None else None
    if poses is None:
        poses = plan_poses(scene)
    if motion is not None and scene.body is not None:
        draw_planar_motion(motion, shape_outline(scene.body), [path], poses=poses,
                           n_positions=6, title=title, obstacles=scene.obstacles)
    else:
        draw_planar_scene([path], body=scene.body, obstacles=scene.obstacles, poses=poses,
                          bounds=scene.bounds, title=title)


# === section: plan (keyframe search: polyline, keyframes, certified motion) ===
def _plan_outline(geom) -> np.ndarray | list[np.ndarray]:
    """Exterior ring (m, 2) of a polygon; of a multipolygon (a body of several polygons) the
    list of its parts' rings (:func:`figure_parts`)."""
    if geom.geom_type == "MultiPolygon":
        return [np.asarray(g.exterior.coords, dtype=float)[:-1] for g in geom.geoms]
    return np.asarray(geom.exterior.coords, dtype=float)[:-1]


def draw_plan(problem, result, path, *, n_positions: int = 9) -> None:
    """Picture of a planning result (``problem``: a ``keyframes.PlanProblem``, ``result``: a
    ``keyframes.PlanResult``).

    Planar: the obstacles (holes open), the workspace, the planner's polyline (dashed, drawn
    above the reference curve), the keyframes (triangles), collisions found (crosses), the
    start, via and goal poses (distinct markers), and for the certified (or best) motion the
    body at ``n_positions`` positions, the trajectory of the reference point and the control
    structure (:func:`draw_planar_motion`); axis labels with units, legend outside the axes.
    Spatial: four views (:func:`draw_spatial_views`) of the obstacles as meshed,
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
            positions = placed_meshes(problem.body.mesh,
                                      motion.matrices(np.linspace(a, b, n_positions)))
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
    figure_io.save_figure(fig, [path])


# === section: weight positions and rotation centres (Wagner, Figure 2, eqs. 4-5) ===
def draw_weight_positions(ax, motion, figure_points, *, centres_at=None) -> None:
    """Draw on ``ax`` the weight positions ``F_i = E_i + E_{i+1}`` of the figure (broken
    lines, as in Wagner's Figure 2) and the weight points of the reference point's trajectory;
    with ``centres_at`` (parameters), the rotation centres of the motion's positions there
    (eq. 4; translations have none and are skipped)."""
    from ratmotion.motions.planar import pose_rotation_centre, weight_points

    parts = figure_parts(figure_points)
    F = np.concatenate(parts)
    cuts = np.cumsum([len(p) for p in parts])[:-1]
    wp = weight_points(motion, np.concatenate([F, [[0.0, 0.0]]]))
    for i in range(wp.shape[0]):
        for j, part in enumerate(np.split(wp[i, :-1], cuts)):
            if len(part):
                ax.plot(*_figure_outline(part).T, color="tab:purple", lw=0.7, ls=(0, (4, 3)),
                        alpha=0.8, label="weight positions" if i == 0 and j == 0 else None)
    ax.plot(wp[:, -1, 0], wp[:, -1, 1], "s", color="tab:purple", ms=3, label="weight points")
    if centres_at is not None:
        c = pose_rotation_centre(motion.poses(np.asarray(centres_at, dtype=float)))
        c = c[np.all(np.isfinite(c), axis=1)]
        ax.plot(c[:, 0], c[:, 1], "x", color="tab:orange", ms=6, label="rotation centres")
