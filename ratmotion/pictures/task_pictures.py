"""Pictures of what a check or a sweep found: the collision and the swept region.

* :func:`draw_check`: a check's result (:class:`~ratmotion.planning.tasks.results.SceneCheck`)
  among the scene's obstacles.  A collision shows the body at the ends of the first contact's
  bracket, ``t_free`` (green, certified free up to there) and ``t_hit`` (red, touching), the
  contact witness (a magenta star, :mod:`ratmotion.pictures.contacts`) and the obstacle hit
  (red, hatched); planar pictures add a zoomed panel around the contact when it is small
  against the scene (a 0.3 plate at a 1 mm wall in a 100 m strip), and thin obstacles are
  outlined so that they show.  Free and undecided results show the motion (undecided: the
  body at the end of its certified prefix).
* :func:`draw_sweep_result`: a sweep's result (:class:`~ratmotion.planning.tasks.results.SceneSweep`):
  planar, the outer and inner bound of the swept area with the body's positions among the
  obstacles; spatial, the outer bound of the swept volume (:mod:`ratmotion.pictures.spatial`).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ratmotion.pictures import figure_io
from ratmotion.pictures.artists import (
    FREE_COLOR,
    HIT_COLOR,
    HIT_STYLE,
    SWEPT_COLOR,
    add_geometries,
    balanced_limits,
    draw_obstacles,
    emphasize_thin,
    label_axes,
    legend_outside,
    mark_contact,
    mark_poses,
    obstacle_geometry,
    rgba,
)
from ratmotion.pictures.contacts import Contact, contact_of, placed_solid_mesh

import matplotlib.pyplot as plt  # noqa: E402

__all__ = ["draw_check", "draw_sweep_result", "check_title", "planar_body_at", "ZOOM_BELOW"]

#: A planar contact gets a zoomed panel when the region around it (the body's extent, or the
#: way between t_free and t_hit) is below this fraction of the view.
ZOOM_BELOW = 0.2


def check_title(name: str, contact: Contact, min_distance: float | None = None) -> str:
    """``NAME: collision with obstacle K at t = T (free until F)``, ``NAME: free (distance >=
    D)`` or ``NAME: undecided (free until F)``."""
    if contact.verdict == "collision":
        free = "no free prefix" if contact.t_free is None else f"free until {contact.t_free:.6g}"
        return f"{name}: collision with obstacle {contact.obstacle} at t = {contact.t_hit:.6g} ({free})"
    if contact.verdict == "free":
        dist = "" if min_distance is None or not np.isfinite(min_distance) else f" (distance >= {min_distance:.3g})"
        return f"{name}: free{dist}"
    free = "nothing certified" if contact.t_free is None else f"free until {contact.t_free:.6g}"
    return f"{name}: undecided ({free})"


def planar_body_at(motion: Any, body: Any, t: float):
    """The planar body (``PlanarShape``) at time ``t`` as a shapely geometry (circles as
    128-gons)."""
    from ratmotion.geometry.figures import place_shape

    m = motion.matrices(np.array([float(t)]))
    return place_shape(body, m / m[:, :1, :1], sides=128)[0][0]


def _bracket(contact: Contact) -> list[tuple[float, str, str]]:
    """(time, colour, label) of the bodies a check picture marks."""
    out = []
    if contact.t_free is not None and contact.verdict != "free":
        out.append((float(contact.t_free), FREE_COLOR, f"body at t_free = {contact.t_free:.6g}"))
    if contact.verdict == "collision" and contact.t_hit is not None:
        out.append((float(contact.t_hit), HIT_COLOR, f"body at t_hit = {contact.t_hit:.6g}"))
    return out


def _planar_panel(ax, motion, body, scene, contact: Contact, *, positions: int,
                  trajectory: bool = True) -> list:
    """Obstacles (the one hit highlighted), the reference trajectory, ghost positions, the
    bracket bodies and the witness on ``ax``; returns the obstacles' geometries."""
    geoms = [obstacle_geometry(o) for o in scene.obstacles]
    draw_obstacles(ax, geoms, label="obstacles")
    if contact.obstacle is not None and contact.verdict == "collision":
        add_geometries(ax, [geoms[int(contact.obstacle)]], zorder=1.2, label="obstacle hit",
                       **HIT_STYLE)
    a, b = motion.t_range
    if trajectory:
        ref = motion.matrices(np.linspace(a, b, 600))[:, 1:, 0]
        ax.plot(ref[:, 0], ref[:, 1], color="tab:red", lw=1.2, alpha=0.8, zorder=3,
                label="reference point")
    if positions:
        from ratmotion.geometry.figures import place_shape

        m = motion.matrices(np.linspace(a, b, positions))
        ghosts, _ = place_shape(body, m / m[:, :1, :1], sides=96)
        for k, g in enumerate(ghosts):
            add_geometries(ax, [g], facecolor=rgba("tab:blue", 0.08), edgecolor=rgba("tab:blue", 0.6),
                           linewidth=0.7, zorder=3.5, label="body positions" if k == 0 else None)
    for t, color, label in _bracket(contact):  # t_hit filled, t_free dashed above it
        g = planar_body_at(motion, body, t)
        if color == HIT_COLOR:
            add_geometries(ax, [g], facecolor=rgba(color, 0.4), edgecolor=color, linewidth=1.6,
                           zorder=5, label=label)
        else:
            add_geometries(ax, [g], facecolor=rgba(color, 0.12), edgecolor=color, linewidth=1.8,
                           linestyle=(0, (4, 2)), zorder=5.5, label=label)
    if contact.point is not None:
        mark_contact(ax, contact.point)
    if scene.motion is not None and scene.motion.poses is not None:
        mark_poses(ax, scene.motion.poses)
    ax.set_aspect("equal")
    return geoms


def _hit_colors(geoms: list, contact: Contact) -> list:
    """The outline colour of each obstacle made visible when thin: the hit one red."""
    k = contact.obstacle if contact.verdict == "collision" else None
    return [HIT_STYLE["edgecolor"] if i == k else "0.15" for i in range(len(geoms))]


def _zoom_box(motion, body, contact: Contact) -> tuple[np.ndarray, float] | None:
    """Centre and half-width of the zoomed panel around a planar contact."""
    if contact.point is None:
        return None
    pts = [np.asarray(contact.point, float)[None]]
    for t, _, _ in _bracket(contact):
        g = planar_body_at(motion, body, t)
        x0, y0, x1, y1 = g.bounds
        pts.append(np.array([[x0, y0], [x1, y1]]))
    allp = np.concatenate(pts)
    centre = np.asarray(contact.point, float)
    half = float(np.abs(allp - centre).max()) * 1.6
    return centre, max(half, 1e-9)


def _draw_planar_check(paths, scene, check, body, obstacles, contact: Contact, title: str,
                       n_positions: int) -> None:
    motion = check.motion
    zoom = _zoom_box(motion, body, contact)
    geoms_all = [obstacle_geometry(o) for o in scene.obstacles]
    if zoom is not None:  # is the contact small against the scene (obstacles and path)?
        a, b = motion.t_range
        path = motion.matrices(np.linspace(a, b, 200))[:, 1:, 0]
        lo = np.min([g.bounds[:2] for g in geoms_all] + [zoom[0] - zoom[1], path.min(axis=0)], axis=0)
        hi = np.max([g.bounds[2:] for g in geoms_all] + [zoom[0] + zoom[1], path.max(axis=0)], axis=0)
        if zoom[1] >= ZOOM_BELOW * float((hi - lo).max()):
            zoom = None
    if zoom is not None:
        fig_main = plt.figure(figsize=(12.5, 6.2), layout="constrained")
        grid = fig_main.add_gridspec(1, 2, width_ratios=(2.3, 1))
        ax = fig_main.add_subplot(grid[0, 0])
        zax = fig_main.add_subplot(grid[0, 1])
    else:  # as draw_planar_motion: one panel, the legend right of it
        fig_main, ax = plt.subplots(figsize=(8.5, 6))
        zax = None
    if contact.verdict == "collision":
        geoms = _planar_panel(ax, motion, body, scene, contact, positions=n_positions)
    else:  # the motion as ratmotion draws it (control structure included), the prefix marked
        from ratmotion.pictures.drawing import planar_motion_axes, shape_outline

        geoms = planar_motion_axes(ax, motion, shape_outline(scene.body), obstacles=scene.obstacles,
                                   n_positions=n_positions,
                                   poses=None if scene.motion is None else scene.motion.poses)
        for t, color, label in _bracket(contact):
            add_geometries(ax, [planar_body_at(motion, body, t)], facecolor=rgba(color, 0.25),
                           edgecolor=color, linewidth=1.8, zorder=5, label=label)
    # a long thin scene stays long (a strip) unless a zoom sits beside it
    balanced_limits(ax, max_ratio=2.6 if zax is not None else 5.0)
    hit = _hit_colors(geoms, contact)
    emphasize_thin(ax, geoms, colors=hit)
    ax.grid(True, lw=0.3, alpha=0.5)
    label_axes(ax)
    if zax is None:
        legend_outside(ax, fontsize=9)
        ax.set_title(title, fontsize=11)
        figure_io.save_figure(fig_main, paths)
        return
    ax.set_title("the motion among the obstacles", fontsize=10)
    (x0, x1), (y0, y1) = ax.get_xlim(), ax.get_ylim()
    centre, half = zoom
    _planar_panel(zax, motion, body, scene, contact, positions=0)
    zax.set_xlim(centre[0] - half, centre[0] + half)
    zax.set_ylim(centre[1] - half, centre[1] + half)
    emphasize_thin(zax, geoms, fraction=0.01, colors=hit)
    label_axes(zax)
    zax.tick_params(labelsize=7)
    zax.grid(True, lw=0.3, alpha=0.5)
    factor = max(x1 - x0, y1 - y0) / (2 * half)
    zax.set_title(f"first contact, zoomed {factor:.3g} x", fontsize=10)
    ax.indicate_inset_zoom(zax, edgecolor="0.2")
    handles, labels = ax.get_legend_handles_labels()
    seen: dict = {}
    for h, lab in zip(handles, labels):
        seen.setdefault(lab, h)
    fig_main.legend(list(seen.values()), list(seen), loc="outside lower center",
                    ncol=min(len(seen), 5), fontsize=9, frameon=False)
    fig_main.suptitle(title, fontsize=12)
    figure_io.save_figure(fig_main, paths)


def draw_check(paths, scene, check, *, title: str | None = None, layout: str = "row",
               n_positions: int = 6, progress=True) -> None:
    """Picture of a check's result (``check``: a ``SceneCheck`` of ``scene``): the motion
    among the obstacles and, for a collision, the body at ``t_free`` and ``t_hit``, the
    contact witness and the obstacle hit (see the module's docstring).  Planar: one panel and,
    when the contact is small against the scene, a zoomed one beside it; spatial: the four
    views of :func:`~ratmotion.pictures.spatial.draw_spatial_views` (``layout`` "row" or
    "grid").  Writes every path of ``paths``."""
    from ratmotion.planning.spaces import space_of

    space = space_of(scene)
    body, obstacles = space.scene_geometry(scene)
    cert = check.certificate
    contact = contact_of(cert, check.motion, body, obstacles, planar=space.planar)
    title = title or check_title(scene.name, contact, getattr(cert, "min_distance", None))
    if space.planar:
        _draw_planar_check([p for p in paths if p is not None], scene, check, body, obstacles,
                           contact, title, n_positions)
        return
    from ratmotion.pictures.spatial import Marked, draw_spatial_views, placed_meshes

    motion = check.motion
    a, b = motion.t_range
    marked = [Marked(placed_solid_mesh(body, motion.matrices(np.array([t]))[0]), color, label)
              for t, color, label in _bracket(contact)]
    positions = placed_meshes(body.mesh, motion.matrices(np.linspace(a, b, n_positions)))
    M = motion.matrices(np.linspace(a, b, 400))
    draw_spatial_views([p for p in paths if p is not None], obstacles=[o.mesh for o in obstacles],
                       positions=positions, trajectory=M[:, 1:, 0] / M[:, :1, 0],
                       poses=None if scene.motion is None else scene.motion.poses,
                       marked=marked, contact=contact.point,
                       highlight=contact.obstacle if contact.verdict == "collision" else None,
                       title=title, layout=layout, progress=progress)


def draw_sweep_result(paths, scene, sweep, *, title: str | None = None, layout: str = "row",
                      n_positions: int = 6, progress=True) -> None:
    """Picture of a sweep's result (``sweep``: a ``SceneSweep`` of ``scene``): planar, the
    obstacles, the outer bound (light orange) and inner bound (orange) of the swept area, the
    body at ``n_positions`` positions and the reference trajectory; spatial, the outer bound
    of the swept volume over the obstacles with the body's positions (four views)."""
    res = sweep.result
    title = title or (f"{scene.name}: swept {sweep.measure} in [{res.lower:.6g}, {res.upper:.6g}]")
    motion = sweep.motion
    a, b = motion.t_range
    if sweep.measure == "volume":
        from ratmotion.geometry.sweep3d import inner_mesh
        from ratmotion.pictures.spatial import draw_spatial_sweep, placed_meshes
        from ratmotion.planning.scene.convert import scene_solids

        _, obstacles = scene_solids(scene)
        positions = placed_meshes(inner_mesh(sweep.body, 2),
                                  motion.matrices(np.linspace(a, b, n_positions)))
        draw_spatial_sweep(paths, obstacles=[o.mesh for o in obstacles], positions=positions,
                           swept=res.upper_mesh, title=title, layout=layout, progress=progress)
        return
    from matplotlib.patches import Patch

    from ratmotion.geometry.figures import place_shape

    fig, ax = plt.subplots(figsize=(9, 6.2))
    geoms = [obstacle_geometry(o) for o in scene.obstacles]
    draw_obstacles(ax, geoms, label="obstacles")
    add_geometries(ax, [res.upper_region], facecolor=rgba(SWEPT_COLOR, 0.25),
                   edgecolor="#b34700", linewidth=0.9, zorder=2)
    add_geometries(ax, [res.lower_region], facecolor=rgba(SWEPT_COLOR, 0.6), edgecolor="none",
                   zorder=2.5)
    m = motion.matrices(np.linspace(a, b, n_positions))
    ghosts, _ = place_shape(sweep.body, m / m[:, :1, :1], sides=96)
    add_geometries(ax, list(ghosts), facecolor=rgba("tab:blue", 0.12),
                   edgecolor=rgba("tab:blue", 0.8), linewidth=0.8, zorder=3)
    ref = motion.matrices(np.linspace(a, b, 600))[:, 1:, 0]
    ax.plot(ref[:, 0], ref[:, 1], color="tab:red", lw=1.2, zorder=4, label="reference point")
    ax.set_aspect("equal")
    balanced_limits(ax)
    emphasize_thin(ax, geoms)
    label_axes(ax)
    ax.grid(True, lw=0.3, alpha=0.5)
    handles = [h for h, lab in zip(*ax.get_legend_handles_labels()) if lab == "obstacles"]
    handles += [Patch(facecolor=rgba(SWEPT_COLOR, 0.25), edgecolor="#b34700",
                      label="swept area, outer bound"),
                Patch(facecolor=rgba(SWEPT_COLOR, 0.6), label="swept area, inner bound"),
                Patch(facecolor=rgba("tab:blue", 0.12), edgecolor="tab:blue", label="body positions")]
    handles += [h for h, lab in zip(*ax.get_legend_handles_labels()) if lab == "reference point"]
    legend_outside(ax, handles=handles, fontsize=9)
    ax.set_title(title, fontsize=11)
    figure_io.save_figure(fig, [p for p in paths if p is not None])
