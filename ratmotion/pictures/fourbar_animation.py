"""Animations of spherical four-bars: the linkage moving through one cycle of its coupler
motion on the unit sphere, seen orthographically from outside it, with the coupler point's
trace so far (GIF; MP4 where an encoder is available), written by
:func:`write_fourbar_animation`.
"""

from __future__ import annotations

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
from ratmotion.pictures.frame_drawing import _adopt, _composite, _overlay, _pixel_map, view_basis
from ratmotion.pictures.frames import FPS, MAX_FRAMES, FrameSchedule, frame_schedule

__all__ = ["FOURBAR_COLORS", "write_fourbar_animation"]

#: Colours (RGB) of the four-bar animation: links, pivots, coupler point and its trace.
FOURBAR_COLORS = {
    "fixed": (0.0, 0.0, 0.0),
    "driving": (0.12, 0.47, 0.71),
    "coupler": (0.17, 0.63, 0.17),
    "driven": (0.84, 0.15, 0.16),
    "point": (0.8, 0.0, 0.6),
    "trace": (0.5, 0.35, 0.8),
    "given": (1.0, 0.5, 0.05),
}
#: Playback time of one cycle of a four-bar (seconds).
FOURBAR_PLAYBACK = 4.0


def _arcs(a: NDArray, b: NDArray, k: int = 33) -> NDArray:
    """Points (n, k, 3) of the shorter great-circle arcs from unit vectors ``a`` (n, 3) to
    ``b`` (n, 3) (spherical linear interpolation, vectorized over the n arcs)."""
    from ratmotion.motions.quaternion import arc_angle

    a, b = np.atleast_2d(a), np.atleast_2d(b)
    ang = np.asarray(arc_angle(a, b), dtype=float)[:, None, None]
    s = np.linspace(0.0, 1.0, k)[None, :, None]
    with np.errstate(invalid="ignore", divide="ignore"):
        out = (np.sin((1 - s) * ang) * a[:, None] + np.sin(s * ang) * b[:, None]) / np.sin(ang)
    tiny = ang[:, 0, 0] < 1e-9
    out[tiny] = a[tiny, None]
    return out


class _Range:
    """A parameter range standing for a motion in :func:`frame_schedule`."""

    def __init__(self, a: float, b: float) -> None:
        self.t_range = (float(a), float(b))


class _FourBarRenderer:
    """The frames of a spherical four-bar through one cycle, seen orthographically from outside
    the unit sphere: the sphere's outline and graticule, the fixed link and pivots, the whole
    coupler curve (faint) and the given positions in the background; the driving, coupler and
    driven links as great-circle arcs, the moving pivots, the coupler point and its trace so far
    on the overlay.  What lies behind the sphere is drawn faded and dashed."""

    def __init__(self, linkage: Any, loop: Any, sched: FrameSchedule, coupler: NDArray,
                 given: NDArray | None, basis: NDArray, *, dpi: float, figwidth: float,
                 title: str) -> None:
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.figure import Figure
        from matplotlib.lines import Line2D

        from ratmotion.motions.quaternion import quaternion_to_matrix

        self.sched, self.B = sched, basis
        R = quaternion_to_matrix(linkage.loop_positions(loop, sched.parameters))  # (n, 3, 3)
        self.p1 = R @ linkage.p1
        self.p2 = R @ linkage.p2
        self.point = R @ coupler
        m1 = np.broadcast_to(linkage.m1, self.p1.shape)
        m2 = np.broadcast_to(linkage.m2, self.p2.shape)
        self.links = {"driving": _arcs(m1, self.p1), "coupler": _arcs(self.p1, self.p2),
                      "driven": _arcs(self.p2, m2)}
        self.theta = loop.theta_sigma(sched.parameters)[0]
        figsize = (figwidth, figwidth * 0.9)
        self.fig = Figure(figsize=figsize, dpi=dpi)
        FigureCanvasAgg(self.fig)
        ax = self.fig.add_axes([0.02, 0.1, 0.96 * 0.9, 0.8])
        ax.set_aspect("equal", adjustable="box")
        ax.set_xlim(-1.08, 1.08)
        ax.set_ylim(-1.08, 1.08)
        ax.set_axis_off()
        # the sphere: outline and the front half of a graticule every 30 degrees
        w = np.linspace(0.0, 2 * np.pi, 181)
        ax.plot(np.cos(w), np.sin(w), color="0.35", lw=1.0)  # the sphere's outline
        w = w[:, None]
        lat = np.radians(np.arange(-60, 61, 30))[None, :]  # parallels
        lon = np.radians(np.arange(0, 180, 30))[None, :]  # meridians (whole great circles)
        parallels = np.stack([np.cos(lat) * np.cos(w), np.cos(lat) * np.sin(w),
                              np.sin(lat) + 0 * w], axis=-1)
        meridians = np.stack([np.cos(w) * np.cos(lon), np.cos(w) * np.sin(lon),
                              np.sin(w) + 0 * lon], axis=-1)
        for grid in (parallels, meridians):
            for k in range(grid.shape[1]):
                self._curve(ax, grid[:, k], dict(color="0.82", lw=0.5), back=None)
        self._curve(ax, _arcs(linkage.m1, linkage.m2, 65)[0], dict(color="k", lw=2.6),
                    dict(color="k", lw=1.0, ls="--", alpha=0.4))
        for m in (linkage.m1, linkage.m2):
            x, y = m @ basis[:2].T
            front = m @ basis[2] >= 0
            ax.plot(x, y, "^", color="k", ms=8, mfc="k" if front else "none", zorder=5)
        for k, samples in enumerate(linkage.sample(720)):
            ok = np.all(np.isfinite(samples), axis=1)
            curve = quaternion_to_matrix(samples[ok]) @ coupler
            self._curve(ax, np.vstack([curve, curve[:1]]), dict(color=FOURBAR_COLORS["trace"], lw=0.8,
                        alpha=0.45), dict(color=FOURBAR_COLORS["trace"], lw=0.6, alpha=0.2, ls=":"))
        if given is not None and len(given):
            gp = given @ basis.T
            front = gp[:, 2] >= 0
            ax.plot(gp[front, 0], gp[front, 1], "o", color=FOURBAR_COLORS["given"], ms=5, zorder=6)
            ax.plot(gp[~front, 0], gp[~front, 1], "o", mfc="none", mec=FOURBAR_COLORS["given"],
                    ms=5, zorder=6)
            for i, q in enumerate(gp):
                ax.text(1.07 * q[0], 1.07 * q[1], str(i), fontsize=7, ha="center", va="center")
        names = [("fixed", "fixed link and pivots"), ("driving", "driving link"),
                 ("coupler", "coupler"), ("driven", "driven link"), ("point", "coupler point"),
                 ("given", "given positions")]
        handles = [Line2D([], [], color=FOURBAR_COLORS[k], lw=2, label=lab,
                          marker="o" if k in ("point", "given") else None,
                          ls="none" if k in ("point", "given") else "-") for k, lab in names]
        self.fig.legend(handles=handles, loc="lower center", ncol=3, fontsize=7, frameon=False)
        ax.set_title(title, fontsize=9)
        self.fig.canvas.draw()
        rgba = np.asarray(self.fig.canvas.buffer_rgba())
        self.height, self.width = rgba.shape[:2]
        self.base = rgba[..., :3].copy()
        self.ofig, self.oax, self.blank = _overlay(figsize, dpi, ax.get_position().bounds,
                                                   ax.get_xlim(), ax.get_ylim())
        self.to_pixels = _pixel_map(ax, self.height)
        self.lines = {}
        for name in ("driving", "coupler", "driven"):
            self.lines[name] = (Line2D([], [], color=FOURBAR_COLORS[name], lw=2.4),
                                Line2D([], [], color=FOURBAR_COLORS[name], lw=1.0, ls="--", alpha=0.5))
        self.lines["trace"] = (Line2D([], [], color=FOURBAR_COLORS["trace"], lw=2.0),
                               Line2D([], [], color=FOURBAR_COLORS["trace"], lw=1.0, ls=":", alpha=0.6))
        self.key_colors = tuple(FOURBAR_COLORS.values())
        self.pivots = Line2D([], [], ls="none", marker="o", ms=5, color=FOURBAR_COLORS["coupler"])
        self.dot = Line2D([], [], ls="none", marker="o", ms=8, mec="k", mew=0.6,
                          color=FOURBAR_COLORS["point"])
        self.label = self.oax.text(0.0, 1.0, "", transform=self.oax.transAxes, fontsize=8,
                                   va="top", ha="left")
        for art in (*[a for pair in self.lines.values() for a in pair], self.pivots, self.dot):
            _adopt(art, self.oax)

    def _split(self, pts: NDArray) -> tuple[NDArray, NDArray]:
        """Projected (k, 2) points of a curve (k, 3): the front part and the back part (NaN
        elsewhere, so that each draws as broken lines)."""
        v = pts @ self.B.T
        front = v[:, 2] >= 0
        # keep a segment's both ends in the part of either end, so that the parts join
        f = front | np.r_[front[1:], False] | np.r_[False, front[:-1]]
        b = ~front | np.r_[~front[1:], False] | np.r_[False, ~front[:-1]]
        xy = v[:, :2]
        return np.where(f[:, None], xy, np.nan), np.where(b[:, None], xy, np.nan)

    def _curve(self, ax, pts: NDArray, front: dict, back: dict | None) -> None:
        f, b = self._split(pts)
        ax.plot(f[:, 0], f[:, 1], **front)
        if back is not None:
            ax.plot(b[:, 0], b[:, 1], **back)

    def frame(self, i: int) -> NDArray:
        c = self.ofig.canvas
        c.restore_region(self.blank)
        pieces = dict(self.links)
        pieces = {name: arcs[i] for name, arcs in pieces.items()}
        pieces["trace"] = self.point[: i + 1]
        for name, pts in pieces.items():
            f, b = self._split(pts)
            front, back = self.lines[name]
            back.set_data(b[:, 0], b[:, 1])
            front.set_data(f[:, 0], f[:, 1])
            self.oax.draw_artist(back)
        for name in pieces:
            self.oax.draw_artist(self.lines[name][0])
        piv = np.stack([self.p1[i], self.p2[i]]) @ self.B.T
        self.pivots.set_data(piv[:, 0], piv[:, 1])
        self.oax.draw_artist(self.pivots)
        q = self.point[i] @ self.B.T
        self.dot.set_data([q[0]], [q[1]])
        self.dot.set_markerfacecolor(FOURBAR_COLORS["point"] if q[2] >= 0 else "none")
        self.oax.draw_artist(self.dot)
        self.label.set_text(f"input angle {np.degrees(self.theta[i]):7.1f} deg")
        self.oax.draw_artist(self.label)
        return _composite(self.base, np.asarray(c.buffer_rgba()))

    def close(self) -> None:
        self.fig.clear()
        self.ofig.clear()


def write_fourbar_animation(path: str | Path, linkage: Any, displacements: Any = None, *,
                            coupler_point: Any = None, frames: int = MAX_FRAMES,
                            fps: float = FPS, duration: float = FOURBAR_PLAYBACK,
                            max_bytes: int = MAX_BYTES, dpi: float = 90.0, width: float = 5.6,
                            title: str | None = None, direction: Any = None) -> Animation:
    """Write an animation of a spherical four-bar through one cycle of its coupler motion.

    Parameters
    ----------
    path : str or Path
        ``.gif`` or ``.mp4`` (as :func:`~ratmotion.pictures.animation.write_animation`).
    linkage : SphericalFourBar
        The linkage (``ratmotion.motions.fourbar``).
    displacements : (n, 4) array, optional
        Given displacements (unit quaternions, scalar last): their coupler-point positions are
        marked and numbered, the cycle starts at the coupler position nearest the first one and
        runs along its loop; without them, the first loop from its start.
    coupler_point : (3,) array, optional
        The traced point of the coupler (body frame; default the midpoint of the coupler arc,
        as in ``drawing.draw_fourbar``).
    frames, fps : int, float
        Frame budget and rate (:func:`frame_schedule`); frames are uniform in the loop
        parameter (a linkage has no timing of its own).
    duration : float
        Playback time of the cycle (seconds).
    max_bytes, dpi, width, title
        As :func:`~ratmotion.pictures.animation.write_animation`.
    direction : (3,) float, optional
        View direction (towards the viewer; default the mean of the given positions' coupler
        points, else the middle of the fixed pivots).

    Raises
    ------
    InvalidInputError
        An unknown suffix or ``.mp4`` without ffmpeg, bad options, a linkage that cannot be
        assembled, bad displacements or coupler point (the message names them).
    """
    from ratmotion.motions.quaternion import quaternion_to_matrix

    target, suffix = _check_target(path)
    _check_options(max_bytes, dpi, width)
    loops = linkage.loops()
    if not loops:
        raise InvalidInputError("linkage: cannot be assembled")
    c = np.asarray(linkage.p1 + linkage.p2 if coupler_point is None else coupler_point, dtype=float)
    if c.shape != (3,) or not np.all(np.isfinite(c)) or np.linalg.norm(c) < 1e-12:
        raise InvalidInputError(f"coupler_point: expected a finite non-zero 3-vector, got "
                                f"{np.asarray(coupler_point).tolist()!r}")
    c = c / np.linalg.norm(c)
    given = None
    loop, u0 = loops[0], 0.0
    if displacements is not None:
        q = np.asarray(displacements, dtype=float)
        if q.ndim != 2 or q.shape[1] != 4 or not len(q) or not np.all(np.isfinite(q)):
            raise InvalidInputError(f"displacements: expected (n, 4) finite quaternions, got "
                                    f"shape {q.shape}")
        given = quaternion_to_matrix(q, "displacements") @ c
        near = linkage.nearest(q[:1])
        loop, u0 = loops[int(near.loop[0])], float(near.u[0])
    if direction is None:
        look = given.mean(axis=0) if given is not None else linkage.m1 + linkage.m2
        direction = look if np.linalg.norm(look) > 1e-9 else np.array([0.0, 0.0, 1.0])
    direction = np.asarray(direction, dtype=float)
    if direction.shape != (3,) or not np.all(np.isfinite(direction)) or not np.any(direction):
        raise InvalidInputError(f"direction: expected a non-zero vector (3,), got "
                                f"{np.asarray(direction).tolist()!r}")
    basis = view_basis(direction)
    cycle = _Range(u0, u0 + loop.period)
    if title is None:
        title = "spherical four-bar: " + ", ".join(
            f"{k} {np.degrees(v):.1f} deg" for k, v in zip("abcg", linkage.link_angles))

    def make(res: float, n: int) -> tuple[_FourBarRenderer, FrameSchedule]:
        sched = frame_schedule(cycle, frames=n, fps=fps, duration=duration)
        return _FourBarRenderer(linkage, loop, sched, c, given, basis, dpi=res,
                                figwidth=float(width), title=title), sched

    n = len(frame_schedule(cycle, frames=frames, fps=fps, duration=duration))
    return _write_frames(target, suffix, make, n, float(dpi), max_bytes, view=basis)
