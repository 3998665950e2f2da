"""Pictures of spatial scenes: a chosen oblique view and the three axis-aligned views (top,
front, side) of obstacles, body positions, swept volumes, trajectories, plans and contacts.

Meshes are drawn as Lambert-shaded faces (:mod:`ratmotion.pictures.mesh_views`), simplified
to a drawing budget first, so that meshes of 10^6 triangles draw in seconds.  Layers, bottom
to top: the obstacles (opaque, depth-sorted; one that encloses the scene, such as a hollow box
around it, is drawn see-through with its feature edges so that its inside shows), the swept
volume (translucent with its outline, over the obstacles, never hidden by them), the bodies
(opaque, depth-sorted among themselves, with their outlines), curves and markers, and the
contact witness on top: what moves is always shown over what stands still.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Sequence

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ratmotion.pictures import figure_io
from ratmotion.pictures.artists import (
    BODY_COLOR,
    CONTACT_MARKER,
    POSE_MARKERS,
    SWEPT_COLOR,
    mark_contact,
    mark_poses,
)
from ratmotion.pictures.mesh_views import (
    DRAW_FACES,
    ORTHOGRAPHIC_VIEWS,
    DrawMesh,
    MeshStyle,
    View,
    choose_oblique,
    draw_faces,
    draw_outlines,
)

import matplotlib.pyplot as plt  # noqa: E402

__all__ = [
    "SPATIAL_VIEWS",
    "OBLIQUE_PREFIX",
    "Marked",
    "draw_spatial_views",
    "draw_spatial_scene",
    "draw_spatial_sweep",
    "placed_meshes",
    "enclosing",
    "scene_views",
]

#: The three axis-aligned views of :func:`draw_spatial_views`: (title, horizontal axis,
#: vertical axis), as :data:`ratmotion.pictures.mesh_views.ORTHOGRAPHIC_VIEWS`.
SPATIAL_VIEWS = tuple((v.title, v.axes[0], v.axes[1]) for v in ORTHOGRAPHIC_VIEWS)
#: How the title of the oblique panel begins.
OBLIQUE_PREFIX = "3-D view"

_OBSTACLE_RGB = "#a9b3bf"
_OBSTACLE_EDGE = "0.30"
_HIT_RGB = "#f2846b"
_HIT_EDGE = "#b00000"
_ENCLOSING_ALPHA = 0.22
_SWEPT_ALPHA = 0.5
_SWEPT_EDGE = "#b34700"
_BODY_RGB = "#7fb0e0"
_GHOST_ALPHA = 0.4


@dataclass(frozen=True)
class Marked:
    """A body drawn at one time in its own colour (for example at ``t_free`` and ``t_hit`` of
    a collision): a mesh (anything :func:`~ratmotion.pictures.mesh_views.mesh_arrays`
    takes), a colour and a legend label."""

    mesh: Any
    color: Any
    label: str


def placed_meshes(mesh: Any, matrices: ArrayLike, max_faces: int = 4000) -> list[DrawMesh]:
    """``mesh`` (simplified once to ``max_faces``) at each spatial motion matrix (T, 4, 4),
    weight first."""
    base = DrawMesh.from_mesh(mesh, max_faces)
    return [base.placed(m) for m in np.asarray(matrices, float).reshape(-1, 4, 4)]


def enclosing(box: NDArray, focus: NDArray) -> bool:
    """Whether an obstacle's bounding box ``box`` (2, 3) contains the focus box (2, 3) (a
    hollow box or room around the scene, which would hide it)."""
    return bool(np.all(box[0] <= focus[0] + 1e-12) and np.all(box[1] >= focus[1] - 1e-12))


def _bounds(points: Sequence[NDArray]) -> NDArray | None:
    pts = [np.asarray(p, float).reshape(-1, 3) for p in points if p is not None and len(p)]
    if not pts:
        return None
    allp = np.concatenate(pts)
    return np.stack([allp.min(axis=0), allp.max(axis=0)])


def _corners(box: NDArray) -> NDArray:
    i = np.array([[a, b, c] for a in (0, 1) for b in (0, 1) for c in (0, 1)])
    return box[i, [0, 1, 2]]


@dataclass
class _Scene3:
    """Everything one spatial picture draws, prepared once for all its views."""

    obstacles: list = field(default_factory=list)       # (DrawMesh, MeshStyle), opaque
    around: list = field(default_factory=list)          # enclosing obstacles, translucent
    bodies: list = field(default_factory=list)          # (DrawMesh, MeshStyle)
    ghosts: list = field(default_factory=list)          # faded body positions
    swept: tuple | None = None                          # (DrawMesh, MeshStyle)
    curves: list = field(default_factory=list)          # (array (k, 3), plot kwargs)
    markers: list = field(default_factory=list)         # (array (k, 3), plot kwargs)
    poses: NDArray | None = None
    contact: NDArray | None = None
    box: NDArray | None = None                          # what the views must show
    occluders: list = field(default_factory=list)
    focus: NDArray | None = None


def scene_views(focus: NDArray, occluders: Sequence[DrawMesh]) -> list[View]:
    """The four views of a spatial picture: the oblique view chosen for ``focus``
    (:func:`~ratmotion.pictures.mesh_views.choose_oblique`) and the three axis-aligned ones."""
    return [choose_oblique(focus, occluders), *ORTHOGRAPHIC_VIEWS]


def _prepare(obstacles, positions, swept, marked, trajectory, polyline, keyframes, poses,
             contact, highlight, progress) -> _Scene3:
    sc = _Scene3()
    big = [len(m.faces) if hasattr(m, "faces") else len(np.asarray(m[1]))
           for m in [*obstacles, *([swept] if swept is not None else [])]]
    if big and max(big) > 200_000:
        progress.step(f"simplifying meshes of up to {max(big):,} triangles for drawing", big=True)
    bodies: list[DrawMesh] = [DrawMesh.from_mesh(m, 4000) for m in positions]
    for m in bodies:  # faded where marked bodies are the point of the picture
        (sc.ghosts if marked else sc.bodies).append(
            (m, MeshStyle(_BODY_RGB, 1.0, outline=None if marked else BODY_COLOR, group="body",
                          outline_width=0.6)))
    for k in marked:
        sc.bodies.append((DrawMesh.from_mesh(k.mesh, 6000),
                          MeshStyle(k.color, 1.0, outline=k.color, group=k.label,
                                    outline_width=1.1)))
    if swept is not None:
        progress.step("preparing the swept volume")
        sc.swept = (DrawMesh.from_mesh(swept, DRAW_FACES),
                    MeshStyle(SWEPT_COLOR, 1.0, outline=None, group="swept",
                              outline_width=0.8))
    curves = [np.asarray(a, float)[:, :3] for a in (trajectory, polyline) if a is not None and len(a)]
    pose_pts = None if poses is None or not len(poses) else np.asarray(poses, float)[:, :3]
    focus_parts = [m.vertices[m.faces.reshape(-1)] for m, _ in [*sc.bodies, *sc.ghosts]
                   if len(m.faces)]
    if sc.swept is not None:
        focus_parts.append(sc.swept[0].vertices)
    focus_parts += curves
    if pose_pts is not None:
        focus_parts.append(pose_pts)
    if contact is not None:
        focus_parts.append(np.repeat(np.asarray(contact, float).reshape(1, 3), 16, axis=0))
    focus_box = _bounds(focus_parts)
    drawn = [DrawMesh.from_mesh(m, DRAW_FACES) for m in obstacles]
    boxes = []
    for k, m in enumerate(drawn):
        box = m.bounds()
        around = focus_box is not None and enclosing(box, focus_box)
        hit = highlight is not None and k == highlight
        style = MeshStyle(_HIT_RGB if hit else _OBSTACLE_RGB, 1.0,
                          outline=_HIT_EDGE if hit else _OBSTACLE_EDGE, features=around or hit,
                          group=f"obstacle:{k}", outline_width=1.3 if hit else 0.6)
        (sc.around if around else sc.obstacles).append((m, style))
        if not around:  # an enclosing obstacle is the room: the views show what is inside
            sc.occluders.append(m)
            boxes.append(box)
    if trajectory is not None and len(trajectory):
        sc.curves.append((np.asarray(trajectory, float)[:, :3],
                          dict(color="tab:red", lw=1.6, zorder=4, label="reference point")))
    if polyline is not None and len(polyline):
        sc.curves.append((np.asarray(polyline, float)[:, :3],
                          dict(color="tab:orange", lw=1.4, ls="--", zorder=5, label="planner polyline")))
    if keyframes is not None and len(keyframes):
        sc.markers.append((np.asarray(keyframes, float)[:, :3],
                           dict(marker="^", color="k", ms=5, ls="none", zorder=6, label="keyframes")))
    sc.poses = None if poses is None or not len(poses) else np.asarray(poses, float)
    sc.contact = None if contact is None else np.asarray(contact, float).reshape(3)
    if focus_box is not None:
        boxes.append(focus_box)
    sc.box = _bounds([_corners(b) for b in boxes]) if boxes else None
    sc.focus = (np.concatenate(focus_parts) if focus_parts else
                (np.concatenate([m.vertices for m in drawn]) if drawn else np.zeros((0, 3))))
    return sc


def _draw_view(ax, sc: _Scene3, view: View, units: str) -> None:
    draw_faces(ax, sc.obstacles, view, zorder=1.0, gid="faces:obstacles")
    if sc.around:
        draw_faces(ax, sc.around, view, zorder=1.2, gid="faces:enclosing",
                   group_alpha=_ENCLOSING_ALPHA)
    for m, s in [*sc.obstacles, *sc.around]:
        draw_outlines(ax, m, s, view, zorder=1.5)
    if sc.swept is not None:
        draw_faces(ax, [sc.swept], view, zorder=2.0, gid="faces:swept", group_alpha=_SWEPT_ALPHA,
                   group_edge=_SWEPT_EDGE)
    if sc.ghosts:
        draw_faces(ax, sc.ghosts, view, zorder=2.55, gid="faces:ghosts",
                   group_alpha=_GHOST_ALPHA, group_edge=BODY_COLOR)
    draw_faces(ax, sc.bodies, view, zorder=2.6, gid="faces:bodies")
    for m, s in sc.bodies:
        draw_outlines(ax, m, s, view, zorder=3.0)
    r = view.rotation[:2]
    for pts, kw in sc.curves:
        q = pts @ r.T
        ax.plot(q[:, 0], q[:, 1], **kw)
    for pts, kw in sc.markers:
        q = pts @ r.T
        ax.plot(q[:, 0], q[:, 1], **kw)
    if sc.poses is not None:
        q = sc.poses[:, :3] @ r.T
        mark_poses(ax, q, 0, 1)
    if sc.contact is not None:
        q = r @ sc.contact
        mark_contact(ax, q)
    if sc.box is not None:
        c = _corners(sc.box) @ r.T
        lo, hi = c.min(axis=0), c.max(axis=0)
        pad = 0.05 * max(float((hi - lo).max()), 1e-9)
        ax.set_xlim(lo[0] - pad, hi[0] + pad)
        ax.set_ylim(lo[1] - pad, hi[1] + pad)
    ax.set_aspect("equal", adjustable="box")
    ax.set_title(view.title, fontsize=10)
    if view.axes is not None:
        i, j = view.axes
        ax.set_xlabel(f"{'xyz'[i]} ({units})")
        ax.set_ylabel(f"{'xyz'[j]} ({units})")
        ax.grid(True, lw=0.3, alpha=0.5)
        ax.set_axisbelow(True)
    else:
        ax.set_xticks([])
        ax.set_yticks([])
        _axis_triad(ax, view)


def _axis_triad(ax, view: View) -> None:
    """The world axes x, y, z as short arrows in the lower left corner of an oblique panel."""
    o = np.array([0.09, 0.11])
    for k, (name, color) in enumerate(zip("xyz", ("#c0392b", "#27ae60", "#2e6fd8"))):
        d = view.rotation[:2, k] * 0.07
        ax.annotate("", xy=o + d, xytext=o, xycoords="axes fraction",
                    arrowprops=dict(arrowstyle="-|>", color=color, lw=1.2))
        ax.text(*(o + 1.35 * d), name, transform=ax.transAxes, color=color, fontsize=8,
                ha="center", va="center")


def _legend_handles(sc: _Scene3, marked: Sequence[Marked], poses) -> list:
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    handles = [Patch(facecolor=_OBSTACLE_RGB, edgecolor=_OBSTACLE_EDGE, label="obstacles")]
    if sc.around:
        handles.append(Patch(facecolor=_OBSTACLE_RGB, alpha=_ENCLOSING_ALPHA, edgecolor=_OBSTACLE_EDGE,
                             label="enclosing obstacle (see-through)"))
    if any(s.outline == _HIT_EDGE for _, s in [*sc.obstacles, *sc.around]):
        handles.append(Patch(facecolor=_HIT_RGB, edgecolor=_HIT_EDGE, label="obstacle hit"))
    if any(s.group == "body" for _, s in sc.bodies):
        handles.append(Patch(facecolor=_BODY_RGB, edgecolor=BODY_COLOR,
                             label="body positions"))
    if sc.ghosts:
        handles.append(Patch(facecolor=_BODY_RGB, alpha=_GHOST_ALPHA, edgecolor=BODY_COLOR,
                             label="body positions"))
    for k in marked:
        handles.append(Patch(facecolor=k.color, edgecolor=k.color, label=k.label))
    if sc.swept is not None:
        handles.append(Patch(facecolor=SWEPT_COLOR, alpha=_SWEPT_ALPHA, edgecolor=_SWEPT_EDGE,
                             label="swept volume (outer bound)"))
    for _, kw in sc.curves:
        handles.append(Line2D([], [], **{k: v for k, v in kw.items() if k != "zorder"}))
    for _, kw in sc.markers:
        handles.append(Line2D([], [], **{k: v for k, v in kw.items() if k != "zorder"}))
    if poses is not None and len(poses):
        handles.append(Line2D([], [], label="start", **POSE_MARKERS["start"]))
        if len(poses) > 2:
            handles.append(Line2D([], [], label="via", **POSE_MARKERS["via"]))
        handles.append(Line2D([], [], label="goal", **POSE_MARKERS["goal"]))
    if sc.contact is not None:
        handles.append(Line2D([], [], label="contact witness", **CONTACT_MARKER))
    return handles


def draw_spatial_views(paths, *, obstacles=(), positions=(), trajectory=None, poses=None,
                       polyline=None, keyframes=None, swept=None, title: str = "",
                       units: str = "scene units", layout: str = "row",
                       marked: Sequence[Marked] = (), contact=None, highlight: int | None = None,
                       progress=True) -> None:
    """Four views of a spatial scene: an oblique view chosen to show the bodies, the swept
    volume and the contact (:func:`~ratmotion.pictures.mesh_views.choose_oblique`), and the
    top (x-y), front (x-z) and side (y-z) views.

    Obstacles are shaded faces (grey; the one hit, ``highlight``, in red with a red
    outline; one that encloses the scene translucent with its feature edges), body positions
    blue with their outlines, ``marked`` bodies in their own colours, the swept volume's outer
    bound translucent orange over everything, the reference point's trajectory (red), the
    planner's polyline (orange, dashed, above the trajectory), keyframes (black triangles),
    given poses (start: green circle, via: black diamonds, goal: red square) and the
    ``contact`` witness (magenta star).  Every mesh is first simplified to a drawing budget
    (pictures only), so that meshes of 10^6 triangles draw in seconds; a picture that takes
    more than two seconds says what it is doing on stderr (``progress``: True, False or a
    :class:`~ratmotion.pictures.figure_io.Progress`).

    Parameters
    ----------
    paths : sequence of str or Path
    obstacles, positions : sequences of trimesh meshes, Solids, DrawMeshes or
        (vertices (n, 3), faces (m, 3))
    trajectory, polyline, keyframes, poses : arrays (k, >=3) of positions (first three columns)
    swept : mesh or (vertices, faces) or None
    marked : sequence of :class:`Marked`
    contact : (3,) or None
    highlight : int or None
        Index of the obstacle hit.
    layout : {"row", "grid"}
        The four views side by side with the legend below (``"row"``) or in a 2 x 2 grid
        with the legend beside it (``"grid"``, for thumbnails: wider than tall).
    """
    name = title or "spatial picture"
    prog = figure_io.as_progress(progress, name)
    sc = _prepare(list(obstacles), list(positions), swept, list(marked), trajectory, polyline,
                  keyframes, poses, contact, highlight, prog)
    views = scene_views(sc.focus, sc.occluders)
    if layout == "grid":
        fig, grid = plt.subplots(2, 2, figsize=(12.5, 8.8), layout="constrained")
        axes = [grid[0, 1], grid[0, 0], grid[1, 0], grid[1, 1]]  # top above front, side beside it
    else:
        fig, axes = plt.subplots(1, 4, figsize=(18, 5.0), layout="constrained",
                                 gridspec_kw=dict(width_ratios=(1.45, 1, 1, 1)))
    for ax, view in zip(axes, views):
        prog.step(f"drawing the {view.title}")
        _draw_view(ax, sc, view, units)
    handles = _legend_handles(sc, marked, poses)
    if layout == "grid":  # beside the grid: the picture stays wider than tall
        fig.legend(handles=handles, loc="outside right center", fontsize=10, frameon=False)
    else:
        fig.legend(handles=handles, loc="outside lower center", ncol=min(len(handles), 8),
                   fontsize=9, frameon=False)
    fig.suptitle(title or "spatial motion", fontsize=13 if layout == "grid" else 12)
    prog.step("writing the picture")
    figure_io.save_figure(fig, [p for p in paths if p is not None])
    prog.done()


def draw_spatial_sweep(paths, *, obstacles=(), positions=(), swept=None, title: str = "",
                       max_faces: int = DRAW_FACES, layout: str = "row", progress=True) -> None:
    """Picture of a spatial sweep (:func:`draw_spatial_views`): obstacles (shaded), sampled
    body positions (blue) and the swept volume's outer bound (translucent orange, over the
    obstacles); writes each path of ``paths`` (PNG or SVG).

    Parameters
    ----------
    paths : sequence of str or Path or None
    obstacles, positions : sequences of (vertices (n, 3), faces (m, 3)) or trimesh meshes
    swept : (vertices, faces) or mesh or None
    max_faces : int
        Drawing budget of the swept mesh (it is simplified to it for the picture only).
    """
    prog = figure_io.as_progress(progress, title or "swept volume")
    if swept is not None:
        if len(swept.faces if hasattr(swept, "faces") else swept[1]) > 200_000:
            prog.step("simplifying the swept mesh for drawing", big=True)
        swept = DrawMesh.from_mesh(swept, max_faces)
    draw_spatial_views([p for p in paths if p is not None], obstacles=obstacles,
                       positions=positions, swept=swept, title=title or "swept volume",
                       layout=layout, progress=prog)


def _plan_poses(scene) -> NDArray | None:
    plan = getattr(scene, "plan", None)
    if plan is None:
        return None
    return np.vstack([np.asarray(plan.start, float)[None], np.asarray(plan.via, float).reshape(
        -1, len(plan.start)), np.asarray(plan.goal, float)[None]])


def draw_spatial_scene(paths, scene, motion=None, *, title: str = "", layout: str = "row",
                       n_positions: int = 7, polyline=None, keyframes=None, progress=True) -> None:
    """Four views of a spatial scene (:func:`draw_spatial_views`): obstacles as the meshes
    the geometry layer checks (spheres, cylinders, capsules as what they are), and with a
    ``motion`` the body at ``n_positions`` positions and the reference trajectory, else the
    body at the ``[plan]`` poses; the ``[motion]`` or ``[plan]`` poses are marked."""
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
        positions = placed_meshes(body.mesh, motion.matrices(np.linspace(a, b, n_positions)))
        M = motion.matrices(np.linspace(a, b, 400))
        trajectory = M[:, 1:, 0] / M[:, :1, 0]
    elif poses is not None:
        positions = placed_meshes(body.mesh, pose_to_matrix(np.asarray(poses, float)))
    draw_spatial_views(paths, obstacles=[o.mesh for o in obstacles], positions=positions,
                       trajectory=trajectory, poses=poses, polyline=polyline,
                       keyframes=keyframes, title=title, layout=layout, progress=progress)
