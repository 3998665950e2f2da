"""Animations of motions: the body moving along its motion over the obstacles, with the trail of
the region it has swept so far (GIF; MP4 where an encoder is available), written by
:func:`write_animation`.

The frames follow the motion's timing (:func:`~ratmotion.pictures.frames.frame_schedule`).
Each frame is composed from three layers drawn with matplotlib's Agg renderer on figures of one
size and one data transform, so that nothing static is drawn twice
(:mod:`ratmotion.pictures.frame_drawing`):

* the background (obstacles, workspace, the reference point's path, start and goal, the axes),
  drawn once;
* the trail, a coverage mask accumulated frame by frame (the pixel-wise maximum of the body's
  silhouettes at the frame's pose and at sub-sampled poses between frames, so that the mask is
  the union of the placed bodies so far), laid over the background in a light, translucent fill;
* the body at the frame's pose (planar: its region with holes open; spatial: its triangles
  shaded and painted far to near) and the time, drawn on a transparent overlay.

Placement is vectorized over all frames and sub-samples at once (``M(t) @ p`` for every pose
and body vertex).  Spatial scenes are drawn in an orthographic projection along a view
direction chosen to show the motion
(:func:`~ratmotion.pictures.frame_drawing.view_direction`); obstacles are shaded, depth-sorted
and translucent.  The frames are encoded and written, within a size limit, by
:mod:`ratmotion.pictures.encoders`.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ratmotion.errors import InvalidInputError
from ratmotion.pictures.encoders import (
    MAX_BYTES,
    Animation,
    _check_options,
    _check_target,
    _write_frames,
)
from ratmotion.pictures.frame_drawing import (
    _adopt,
    _composite,
    _nonzero_box,
    _normals,
    _overlay,
    _pixel_map,
    _place,
    _ring_path,
    _shade,
    _union_path,
    decimate,
    view_basis,
    view_direction,
)
from ratmotion.pictures.frames import FPS, MAX_FRAMES, FrameSchedule, frame_schedule
from ratmotion.pictures.picture_inputs import reported_contact, scene_arrays

__all__ = ["COLORS", "write_animation"]

#: Colours (RGB in [0, 1]) of the layers: body, trail, obstacles, contact.
COLORS = {
    "body": (0.91, 0.47, 0.05),
    "body_edge": (0.45, 0.2, 0.0),
    "trail": (0.45, 0.65, 0.92),
    "obstacle": (0.55, 0.55, 0.55),
    "obstacle_edge": (0.3, 0.3, 0.3),
    "contact": (0.85, 0.05, 0.1),
    "path": (0.2, 0.2, 0.2),
}
#: Opacity of the trail over the background.
TRAIL_ALPHA = 0.6
#: Opacity of spatial obstacles.
OBSTACLE_ALPHA = 0.55
#: Bodies smaller than this many pixels are ringed by a marker that moves with them.
LOCATOR_PIXELS = 8.0
#: Most triangles drawn of the spatial obstacles together, and of the body (per frame); larger
#: meshes are simplified for drawing (:func:`decimate`).
MAX_OBSTACLE_FACES, MAX_BODY_FACES = 60000, 8000
#: Largest step between the trail's sub-sampled poses, as a fraction of the body's size.
TRAIL_STEP = 0.04
#: Most triangles of the body drawn for the trail in one frame (spatial).
TRAIL_TRIANGLES = 12000


# ---------------------------------------------------------------------------------------------
# the scene as drawn: a planar or a projected spatial scene


@dataclass(frozen=True)
class _Drawn:
    """What every frame needs, in the drawing plane (screen coordinates of the data axes)."""

    planar: bool
    extent: NDArray | None  # (2, 2) [[xmin, ymin], [xmax, ymax]] of obstacles and workspace
    size: float  # the body's diameter in the drawing plane (for the trail's sub-sampling)
    obstacles: list  # planar: (verts, codes) per obstacle; spatial: (view-frame triangles
    #                  (f, 3, 3), shades (f,), obstacle index) per obstacle
    bounds: NDArray | None  # planar: the workspace (2, 2); spatial: its projected edges (12, 2, 2)
    basis: NDArray | None  # spatial: the view basis rows (e1, e2, d)
    body_mesh: tuple  # planar: (verts (m, 2), codes (m,)); spatial: (vertices (m, 3),
    #                   faces (f, 3), face normals (f, 3), light (3,))
    closed: bool = False  # spatial: the body mesh is closed (back faces hidden)


def _planar(body, obstacles, bounds) -> _Drawn:
    """The drawing of a planar body (PlanarShape) and obstacles (ObstacleSet)."""
    V, codes = _ring_path(body.region(kind="inner", sides=64))
    obs = [_ring_path(s.region(kind="inner", sides=128)) for s in obstacles.shapes]
    pts = [v for v, _ in obs if len(v)]
    b = None if bounds is None else np.asarray(bounds, dtype=float)[:, :2]
    if b is not None:
        pts.append(b)
    ext = np.stack([np.min([p.min(axis=0) for p in pts], axis=0),
                    np.max([p.max(axis=0) for p in pts], axis=0)]) if pts else None
    lo, hi = V.min(axis=0), V.max(axis=0)
    size = float(np.hypot(*(hi - lo)))
    return _Drawn(True, ext, size, obs, b, None, (V, codes))


def _spatial(body, obstacles, bounds, motion, direction) -> _Drawn:
    """The drawing of a spatial body and obstacles (Solids) seen along ``direction`` (default
    :func:`view_direction` of the body's positions)."""
    a, b = motion.t_range
    V, F = decimate(body.mesh.vertices, body.mesh.faces, MAX_BODY_FACES)
    N = _normals(V, F)
    if direction is None:
        probe = _place(motion.matrices(np.linspace(a, b, 24)), V[:: max(1, len(V) // 64)])
        direction = view_direction(probe.reshape(-1, 3))
    basis = view_basis(direction)
    light = basis[2] + 0.35 * basis[1] + 0.2 * basis[0]
    light /= np.linalg.norm(light)
    obs = []
    total = sum(len(o.mesh.faces) for o in obstacles)
    for k, o in enumerate(obstacles):
        share = max(200, int(MAX_OBSTACLE_FACES * len(o.mesh.faces) / max(total, 1)))
        ov, of = decimate(o.mesh.vertices, o.mesh.faces, share)
        obs.append(((ov @ basis.T)[of], _shade(_normals(ov, of), light), k))
    box = None
    if bounds is not None:
        lo, hi = np.asarray(bounds, dtype=float)
        corners = np.array([[(hi if (c >> i) & 1 else lo)[i] for i in range(3)] for c in range(8)])
        edges = [(c, c | (1 << i)) for c in range(8) for i in range(3) if not (c >> i) & 1]
        box = (corners @ basis[:2].T)[np.array(edges)]
    pts = [t[..., :2].reshape(-1, 2) for t, _, _ in obs]
    if box is not None:
        pts.append(box.reshape(-1, 2))
    ext = np.stack([np.min([p.min(axis=0) for p in pts], axis=0),
                    np.max([p.max(axis=0) for p in pts], axis=0)]) if pts else None
    proj = V @ basis[:2].T
    size = float(np.hypot(*(proj.max(axis=0) - proj.min(axis=0))))
    closed = bool(getattr(body, "watertight", False)) and bool(
        getattr(body.mesh, "is_winding_consistent", False)) and len(F) == len(body.mesh.faces)
    return _Drawn(False, ext, size, obs, box, basis, (V, F, N, light), closed)


# ---------------------------------------------------------------------------------------------
# rendering


def _layout(extent: NDArray, figwidth: float) -> tuple[tuple[float, float], list[float], NDArray]:
    """Figure size (inches), axes box (figure fractions) and limits ``[[xmin, ymin], [xmax,
    ymax]]`` for a view of ``extent``: the height follows the extent's aspect, between 0.4 and
    1.1 times the width, and the limits grow about their centre to one scale on both axes."""
    w, h = np.maximum(extent[1] - extent[0], 1e-12)
    aspect = float(np.clip(h / w, 0.3, 1.1))
    left, right, bottom, top = 0.55, 0.15, 0.72, 0.32  # inches: tick labels, legend, title
    ax_w = figwidth - left - right
    ax_h = ax_w * aspect
    figheight = ax_h + bottom + top
    scale = max(w / ax_w, h / ax_h)  # data units per inch
    centre = extent.mean(axis=0)
    half = 0.5 * scale * np.array([ax_w, ax_h])
    box = [left / figwidth, bottom / figheight, ax_w / figwidth, ax_h / figheight]
    return (figwidth, figheight), box, np.stack([centre - half, centre + half])


class _Renderer:
    """Draws the frames of one animation (see the module docstring for the layers)."""

    def __init__(self, drawn: _Drawn, motion: Any, sched: FrameSchedule, *, dpi: float,
                 figwidth: float, trail: bool, title: str, contact: tuple | None,
                 view: Any = None) -> None:
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.figure import Figure

        self.drawn, self.motion, self.sched, self.trail = drawn, motion, sched, trail
        self.contact = contact
        params = sched.parameters
        # ---- sub-sampled poses between frames (trail), placement vectorized over all of them
        d = motion.matrices(params)
        ref_frames = self._ref(d)
        step = max(drawn.size * TRAIL_STEP, 1e-12)
        moved = np.linalg.norm(np.diff(ref_frames, axis=0), axis=1) if len(params) > 1 else np.zeros(0)
        # a far point of the body moves by at most |dx| + r |dphi| between frames
        moved = moved + self._rotation_sweep(d) * drawn.size
        cap = 32 if drawn.planar else max(1, min(16, TRAIL_TRIANGLES // max(1, len(drawn.body_mesh[1]))))
        counts = np.clip(np.ceil(moved / step), 1, cap).astype(int)
        idx = np.repeat(np.arange(len(params) - 1), counts)
        start = np.repeat(np.cumsum(counts) - counts, counts)
        frac = (np.arange(counts.sum()) - start + 1) / counts[idx]
        sub = params[idx] + frac * (params[idx + 1] - params[idx])
        self.sub_of_frame = np.concatenate([[0], np.cumsum(counts)])  # frame k>0: sub[a_k:b_k]
        allp = np.concatenate([params, sub])
        mats = motion.matrices(allp)
        self.ref = self._ref(mats)
        self.n = len(params)
        if drawn.planar:
            V, self.codes = drawn.body_mesh
            self.placed = _place(mats, V)  # (n + s, m, 2)
        else:
            V, F, N, light = drawn.body_mesh
            M = mats / mats[:, :1, :1]
            world = _place(M, V)  # (n + s, m, 3)
            B = drawn.basis
            self.placed = world @ B[:2].T  # (n + s, m, 2)
            self.depth = world @ B[2]  # (n + s, m)
            normals = np.einsum("nij,fj->nfi", M[:, 1:, 1:], N)
            normals /= np.maximum(np.linalg.norm(normals, axis=2, keepdims=True), 1e-300)
            self.shade = _shade(normals, light)  # (n + s, f)
            self.facing = normals @ B[2] >= 0  # (n + s, f)
            self.faces = F
            self.closed = bool(drawn.closed)
        ext = self._extent(view)
        figsize, box, ext = _layout(ext, figwidth)
        # ---- the background figure
        self.fig = Figure(figsize=figsize, dpi=dpi)
        FigureCanvasAgg(self.fig)
        ax = self.fig.add_axes(box)
        self.ax = ax
        self._background(ax, ext, title)
        self.fig.canvas.draw()
        self.ax_pos = ax.get_position().bounds
        self.xlim, self.ylim = ax.get_xlim(), ax.get_ylim()
        rgba = np.asarray(self.fig.canvas.buffer_rgba())
        self.height, self.width = rgba.shape[:2]
        self.base = rgba[..., :3].astype(np.float32) / 255.0
        # ---- the overlay figure: same size, same data transform, transparent
        self.ofig, self.oax, self.blank = _overlay(figsize, dpi, self.ax_pos, self.xlim, self.ylim)
        self.to_pixels = _pixel_map(ax, self.height)
        self._make_artists()
        self.mask = np.zeros((self.height, self.width), dtype=np.float32)
        trail_seen = tuple(1 - TRAIL_ALPHA + TRAIL_ALPHA * c for c in COLORS["trail"])
        self.key_colors = (COLORS["body"], COLORS["body_edge"], trail_seen, COLORS["obstacle"],
                           COLORS["contact"])
        self.trailed = rgba[..., :3].copy()  # the background with the trail so far

    # -- helpers of the construction
    def _ref(self, mats: NDArray) -> NDArray:
        M = np.asarray(mats, dtype=float)
        p = M[:, 1:, 0] / M[:, :1, 0]
        return p if self.drawn.planar else p @ self.drawn.basis[:2].T

    def _rotation_sweep(self, mats: NDArray) -> NDArray:
        """Angle (radians, an upper estimate) the body turns between consecutive frames."""
        M = np.asarray(mats, dtype=float)
        R = M[:, 1:, 1:] / M[:, :1, :1]
        rel = np.einsum("nji,njk->nik", R[:-1], R[1:])  # R_k^T R_{k+1}
        tr = np.trace(rel, axis1=1, axis2=2)
        # cos of the angle: tr / 2 for a planar rotation, (tr - 1) / 2 for a spatial one
        c = tr / 2 if R.shape[-1] == 2 else (tr - 1) / 2
        return np.arccos(np.clip(c, -1.0, 1.0))

    def _extent(self, view: Any) -> NDArray:
        if view is not None:
            v = np.asarray(view, dtype=float)
            if v.shape != (2, 2) or not np.all(np.isfinite(v)) or np.any(v[1] <= v[0]):
                raise InvalidInputError(f"view: expected ((xmin, ymin), (xmax, ymax)) with "
                                        f"min < max, got {np.asarray(view).tolist()!r}")
            return v
        P = self.placed.reshape(-1, 2)
        lo, hi = P.min(axis=0), P.max(axis=0)
        ext = self.drawn.extent
        if ext is not None:
            if self.drawn.planar and self.drawn.bounds is not None:
                ext = self.drawn.bounds  # the workspace, not far obstacles, sets the view
            lo, hi = np.minimum(lo, ext[0]), np.maximum(hi, ext[1])
        pad = 0.04 * float(max(hi - lo))
        return np.stack([lo - pad, hi + pad])

    def _background(self, ax, ext: NDArray, title: str) -> None:
        from matplotlib.collections import LineCollection, PolyCollection
        from matplotlib.lines import Line2D
        from matplotlib.patches import Patch, PathPatch
        from matplotlib.path import Path as MPath

        drawn = self.drawn
        hit = None if self.contact is None else self.contact[1]
        ax.set_xlim(ext[0, 0], ext[1, 0])
        ax.set_ylim(ext[0, 1], ext[1, 1])
        ax.set_aspect("auto")  # the limits have one scale on both axes (_layout)
        ax.tick_params(labelsize=7)
        if drawn.planar:
            ax.grid(True, lw=0.3, alpha=0.5)
            ax.set_xlabel("x (scene units)", fontsize=8)
            ax.set_ylabel("y (scene units)", fontsize=8)
            if drawn.bounds is not None:
                (x0, y0), (x1, y1) = drawn.bounds
                ax.plot([x0, x1, x1, x0, x0], [y0, y0, y1, y1, y0], color="0.4", lw=0.8)
            for k, (v, c) in enumerate(drawn.obstacles):
                if len(v):
                    red = k == hit
                    ax.add_patch(PathPatch(MPath(v, c), facecolor=COLORS["obstacle"],
                                           edgecolor=COLORS["contact"] if red else COLORS["obstacle_edge"],
                                           linewidth=2.0 if red else 0.7, zorder=2))
        else:
            ax.set_xticks([])
            ax.set_yticks([])
            if drawn.bounds is not None:
                ax.add_collection(LineCollection(drawn.bounds, colors="0.6", linewidths=0.6, zorder=1))
            tris = [t[..., :2] for t, _, _ in drawn.obstacles]
            if tris:
                tri = np.concatenate(tris)
                depth = np.concatenate([t[..., 2].mean(axis=1) for t, _, _ in drawn.obstacles])
                shade = np.concatenate([s for _, s, _ in drawn.obstacles])
                owner = np.concatenate([np.full(len(t), k) for t, _, k in drawn.obstacles])
                base = np.where((owner == hit)[:, None], np.array(COLORS["contact"]) * 0.6 + 0.35,
                                np.array(COLORS["obstacle"]))
                rgb = np.clip(base * (shade[:, None] / 0.8), 0, 1)
                order = np.argsort(depth, kind="stable")
                ax.add_collection(PolyCollection(tri[order], facecolors=np.c_[rgb[order], np.full(
                    len(order), OBSTACLE_ALPHA)], edgecolors="none", zorder=2))
            self._triad(ax)
        # the reference point's path (dense), start and goal
        a, b = self.motion.t_range
        path = self._ref(self.motion.matrices(np.linspace(a, b, 400)))
        ax.plot(path[:, 0], path[:, 1], ls=(0, (4, 2)), color=COLORS["path"], lw=0.9, zorder=4)
        ax.plot(*path[0], "o", mfc="none", mec="tab:green", mew=1.6, ms=7, zorder=4)
        ax.plot(*path[-1], "s", mfc="none", mec="k", mew=1.4, ms=7, zorder=4)
        handles = [Patch(facecolor=COLORS["obstacle"], edgecolor=COLORS["obstacle_edge"], label="obstacles"),
                   Patch(facecolor=COLORS["body"], edgecolor=COLORS["body_edge"], label="body")]
        if self.trail:
            seen = tuple(1 - TRAIL_ALPHA + TRAIL_ALPHA * c for c in COLORS["trail"])  # over white
            handles.append(Patch(facecolor=seen, label="swept so far"))
        handles += [Line2D([], [], ls=(0, (4, 2)), color=COLORS["path"], lw=0.9, label="reference point"),
                    Line2D([], [], marker="o", ls="none", mfc="none", mec="tab:green", label="start"),
                    Line2D([], [], marker="s", ls="none", mfc="none", mec="k", label="goal")]
        if self.contact is not None:
            handles.append(Patch(facecolor="none", edgecolor=COLORS["contact"], label="first contact"))
        self.fig.legend(handles=handles, loc="lower center", ncol=min(len(handles), 7), fontsize=6.5,
                        frameon=False, handlelength=1.6, columnspacing=1.0)
        ax.set_title(title, fontsize=9)

    def _triad(self, ax) -> None:
        """Arrows of the world axes as seen, in the lower left corner of the axes."""
        B = self.drawn.basis
        o = np.array([0.07, 0.1])
        for k, name in enumerate("xyz"):
            v = np.array([B[0, k], B[1, k]]) * 0.06
            if np.hypot(*v) < 0.006:
                ax.text(*o, name, transform=ax.transAxes, fontsize=7, ha="center", va="center")
                continue
            ax.annotate("", xy=o + v, xytext=o, xycoords="axes fraction",
                        arrowprops=dict(arrowstyle="-|>", lw=0.8, color="0.2", mutation_scale=7))
            ax.text(*(o + v * 1.35), name, transform=ax.transAxes, fontsize=7, ha="center",
                    va="center")

    def _make_artists(self) -> None:
        from matplotlib.collections import PolyCollection
        from matplotlib.patches import PathPatch
        from matplotlib.path import Path as MPath

        oax = self.oax
        if self.drawn.planar:
            zero = MPath(self.placed[0], self.codes)
            self.body_artist = PathPatch(zero, facecolor=COLORS["body"], edgecolor=COLORS["body_edge"],
                                         linewidth=1.0)
            self.ghost = PathPatch(zero, facecolor="none", edgecolor=COLORS["contact"], linewidth=1.6,
                                   linestyle=(0, (3, 2)))
            self.trail_artist = PathPatch(zero, facecolor="k", edgecolor="k", linewidth=0.4)
        else:
            self.body_artist = PolyCollection([], edgecolors="none")
            self.ghost = PathPatch(MPath(np.zeros((1, 2))), facecolor=(*COLORS["contact"], 0.3),
                                   edgecolor="none")
            self.trail_artist = PathPatch(MPath(np.zeros((1, 2))), facecolor="k", edgecolor="k",
                                          linewidth=0.4)
        for art in (self.body_artist, self.ghost, self.trail_artist):
            _adopt(art, oax)
        # a body smaller than a few pixels is ringed, so that it can be seen moving
        px = self.drawn.size * float(np.hypot(*self.to_pixels[:, 0]))
        self.locator = None
        if px < LOCATOR_PIXELS:
            from matplotlib.lines import Line2D

            self.locator = Line2D([], [], marker="o", ms=11, mfc="none", mec=COLORS["body"], mew=1.8,
                                  ls="none")
            _adopt(self.locator, oax)
        self.label = oax.text(0.01, 0.985, "", transform=oax.transAxes, fontsize=7.5, va="top",
                              ha="left", bbox=dict(facecolor="white", edgecolor="0.7", alpha=0.85,
                                                   pad=2.0))
        self.contact_index = None
        if self.contact is not None:
            t_hit = self.contact[0]
            self.contact_index = int(np.searchsorted(self.sched.parameters, t_hit))
            M = self.motion.matrices(np.array([t_hit]))
            if self.drawn.planar:
                self.ghost.set_path(MPath(_place(M, self.drawn.body_mesh[0])[0], self.codes))
            else:
                V, F, _, _ = self.drawn.body_mesh
                self.ghost.set_path(_union_path(_place(M, V)[0][F] @ self.drawn.basis[:2].T))

    def _tris(self, ks: NDArray, cull: bool = False) -> tuple[NDArray, NDArray, NDArray]:
        """Projected triangles (t, 3, 2), their depths (t,) and shades (t,) at placements
        ``ks`` (t = len(ks) * f, fewer with ``cull``: only the faces turned to the viewer,
        whose union is the silhouette of a closed mesh)."""
        P = self.placed[ks][:, self.faces]  # (k, f, 3, 2)
        depth = self.depth[ks][:, self.faces].mean(axis=2)  # (k, f)
        keep = self.facing[ks] if cull else np.ones(depth.shape, dtype=bool)
        return P[keep], depth[keep], self.shade[ks][keep]

    def _draw_trail(self, ks: NDArray) -> None:
        """Add the body's silhouettes at placements ``ks`` to the trail mask and lay the trail
        over the background where the mask grew (only inside the changed rectangle)."""
        from matplotlib.path import Path as MPath

        c = self.ofig.canvas
        c.restore_region(self.blank)
        if self.drawn.planar:
            V = self.placed[ks].reshape(-1, 2)
            self.trail_artist.set_path(MPath(V, np.tile(self.codes, len(ks))))
        else:
            self.trail_artist.set_path(_union_path(self._tris(ks, cull=self.closed)[0]))
        self.oax.draw_artist(self.trail_artist)
        alpha = np.asarray(c.buffer_rgba())[..., 3]
        box = _nonzero_box(alpha)
        if box is None:
            return
        r0, r1, c0, c1 = box
        m = np.maximum(self.mask[r0:r1, c0:c1], alpha[r0:r1, c0:c1].astype(np.float32) / 255.0)
        self.mask[r0:r1, c0:c1] = m
        w = (TRAIL_ALPHA * m)[..., None]
        region = self.base[r0:r1, c0:c1] * (1 - w) + np.asarray(COLORS["trail"], np.float32) * w
        self.trailed[r0:r1, c0:c1] = np.clip(region * 255.0 + 0.5, 0, 255).astype(np.uint8)

    def frame(self, i: int) -> NDArray:
        """The RGB frame ``i`` (height, width, 3) uint8."""
        if self.trail:
            if i == 0:
                ks = np.array([0])
            else:
                ks = np.r_[i, self.n + np.arange(self.sub_of_frame[i - 1], self.sub_of_frame[i])]
            self._draw_trail(ks)
        c = self.ofig.canvas
        c.restore_region(self.blank)
        touching = self.contact_index is not None and i >= self.contact_index
        if touching:
            self.oax.draw_artist(self.ghost)
        if self.drawn.planar:
            from matplotlib.path import Path as MPath

            self.body_artist.set_path(MPath(self.placed[i], self.codes))
        else:
            tri, depth, shade = self._tris(np.array([i]))
            order = np.argsort(depth, kind="stable")  # far to near
            self.body_artist.set_verts(tri[order])
            self.body_artist.set_facecolor(np.clip(np.array(COLORS["body"]) * shade[order, None], 0, 1))
        self.oax.draw_artist(self.body_artist)
        if self.locator is not None:
            self.locator.set_data(self.ref[i : i + 1, 0], self.ref[i : i + 1, 1])
            self.oax.draw_artist(self.locator)
        s = self.sched
        text = f"t = {s.times[i]:.2f} s of {s.duration:.2f} s"
        if touching:
            text += f"\nfirst contact at t = {self.contact[0]:.3f}"
        self.label.set_text(text)
        self.oax.draw_artist(self.label)
        return _composite(self.trailed, np.asarray(c.buffer_rgba()))

    def close(self) -> None:
        self.fig.clear()
        self.ofig.clear()


def write_animation(path: str | Path, scene: Any, motion: Any, *, result: Any = None,
                    frames: int = MAX_FRAMES, fps: float = FPS, duration: float | None = None,
                    trail: bool = True, max_bytes: int = MAX_BYTES, dpi: float = 90.0,
                    width: float = 6.4, title: str | None = None, view: Any = None,
                    direction: Any = None) -> Animation:
    """Write an animation of ``scene``'s body moving along ``motion`` over its obstacles.

    Parameters
    ----------
    path : str or Path
        ``.gif`` (pillow) or ``.mp4`` (H.264, by imageio-ffmpeg's ffmpeg).
    scene : Scene or plan problem
        A loaded scene (its ``[body]``, ``[[obstacles]]`` and ``[workspace] bounds``) or
        anything with ``space``, ``body``, ``obstacles`` and ``bounds`` (a ``PlanProblem``).
    motion : PlanarMotion, SpatialMotion or SphericalMotion
        The motion shown (``M(t) @ p`` places body point ``p``).
    result : optional
        What the motion came with: a plan result (``PlanResult``, its re-timing is used and,
        when it is not free, its first collision marked), a scene check (``SceneCheck``) or
        certificate (its contact ``t_hit`` and obstacle marked), a ``result.json`` document or
        a ``Retiming`` (:func:`frame_schedule`).
    frames, fps, duration
        Frame budget, frame rate and playback time (:func:`frame_schedule`).
    trail : bool
        Draw the region swept so far (the union of the placed bodies) in a light fill.
    max_bytes : int
        Size limit of the file: a larger file is drawn again at a lower resolution, then with
        fewer frames, down to :data:`~ratmotion.pictures.encoders.MIN_DPI` and
        :data:`~ratmotion.pictures.encoders.MIN_FRAMES`.
    dpi, width : float
        Resolution (dots per inch) and width (inches) of the frames; the height follows the
        view's aspect ratio.
    title : str, optional
        Default: the scene's name and the timing.
    view : ((xmin, ymin), (xmax, ymax)), optional
        Limits of the drawing plane (default: the workspace, the obstacles and the body's
        positions).
    direction : (3,) float, optional
        Spatial: the view direction (towards the viewer; default :func:`view_direction`).

    Returns
    -------
    Animation
        What was written (frames, sizes, the frame parameters and the pixel map).

    Raises
    ------
    InvalidInputError
        An unknown suffix, ``.mp4`` without ffmpeg (before anything is drawn), bad options
        (the message names them), a file that cannot be written, or one that stays above
        ``max_bytes`` at the smallest resolution and frame count.
    """
    target, suffix = _check_target(path)
    _check_options(max_bytes, dpi, width)
    if direction is not None:
        direction = np.asarray(direction, dtype=float)
        if direction.shape != (3,) or not np.all(np.isfinite(direction)) or not np.any(direction):
            raise InvalidInputError(f"direction: expected a non-zero vector (3,), got "
                                    f"{np.asarray(direction).tolist()!r}")
    space, body, obstacles = scene_arrays(scene)
    if _is_planar_motion(motion) != space.planar:
        raise InvalidInputError(f"motion: a {'planar' if space.planar else 'spatial'} scene needs a "
                                f"{'planar' if space.planar else 'spatial'} motion")
    bounds = getattr(scene, "bounds", None)
    if space.planar:
        drawn = _planar(body, obstacles, bounds)
    else:
        drawn = _spatial(body, obstacles, bounds, motion, direction)
    sched = frame_schedule(motion, result=result, frames=frames, fps=fps, duration=duration)
    contact = reported_contact(result)
    name = getattr(scene, "name", None) or "motion"
    if title is None:
        timing = {"retimed": "re-timed", "parameter": "uniform in t"}[sched.timing]
        title = f"{name}: {sched.duration:.2f} s, {timing}"

    def make(res: float, n: int) -> tuple[_Renderer, FrameSchedule]:
        sch = sched if n == len(sched) else frame_schedule(motion, result=result, frames=n,
                                                            fps=fps, duration=duration)
        return _Renderer(drawn, motion, sch, dpi=res, figwidth=float(width), trail=trail,
                         title=title, contact=contact, view=view), sch

    return _write_frames(target, suffix, make, len(sched), float(dpi), max_bytes,
                         view=drawn.basis)


def _is_planar_motion(motion: Any) -> bool:
    """Whether ``motion`` is planar (3 x 3 matrices) rather than spatial (4 x 4)."""
    control = getattr(motion, "control", None)
    if control is None or not hasattr(motion, "matrices") or not hasattr(motion, "t_range"):
        raise InvalidInputError(f"motion: expected a rational motion, got {type(motion).__name__}")
    return np.shape(control)[-1] == 3
