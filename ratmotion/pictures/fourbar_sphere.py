"""Pictures of spherical four-bars on the unit sphere, as a globe: an orthographic projection
seen from a direction chosen so that the linkage faces the viewer.

The links are great-circle arcs (the shorter arc between their joints, eq. (2) of the ASME
1998 paper: a spherical link keeps a constant arc angle between its joints), the coupler
curve is the trajectory of the coupler point on the sphere, fixed pivots are black
triangles, moving pivots white circles, the given positions numbered.  What lies on the
front hemisphere is drawn solid, what lies behind it dashed and faded, and the sphere's
outline and a graticule (every 30 degrees) frame it.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ratmotion.pictures import figure_io

import matplotlib.pyplot as plt  # noqa: E402

__all__ = ["great_circle_arc", "sphere_view", "project_on_sphere_view", "draw_fourbar",
           "LINK_LABELS"]

#: Legend labels of the four links.
LINK_LABELS = ("fixed link", "driving link", "coupler", "driven link")


def great_circle_arc(a: ArrayLike, b: ArrayLike, n: int = 64) -> NDArray:
    """Points (n, 3) of the shorter great-circle arc from unit vector ``a`` to unit vector
    ``b`` (spherical linear interpolation; a repeated point when they coincide)."""
    a = np.asarray(a, float) / np.linalg.norm(a)
    b = np.asarray(b, float) / np.linalg.norm(b)
    ang = float(np.arctan2(np.linalg.norm(np.cross(a, b)), a @ b))
    s = np.linspace(0.0, 1.0, n)[:, None]
    if ang < 1e-12:
        return np.repeat(a[None], n, axis=0)
    return (np.sin((1 - s) * ang) * a + np.sin(s * ang) * b) / np.sin(ang)


def _fibonacci_cap(centre: NDArray, n: int, max_angle: float) -> NDArray:
    """``n`` unit vectors spread evenly over the cap of half-angle ``max_angle`` about
    ``centre`` (a Fibonacci spiral), ``centre`` first."""
    k = np.arange(n)
    cos_t = 1.0 - (1.0 - np.cos(max_angle)) * k / max(n - 1, 1)
    sin_t = np.sqrt(np.clip(1.0 - cos_t ** 2, 0.0, None))
    phi = k * np.pi * (3.0 - np.sqrt(5.0))
    local = np.stack([sin_t * np.cos(phi), sin_t * np.sin(phi), cos_t], axis=1)
    z = centre / np.linalg.norm(centre)
    x = np.cross(z, [1.0, 0, 0] if abs(z[0]) < 0.9 else [0, 1.0, 0])
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    return local @ np.stack([x, y, z])


def sphere_view(points: ArrayLike, links: ArrayLike = (), others: ArrayLike = ()) -> NDArray:
    """The viewing frame (3, 3) (rows: right, up, toward the viewer) of a globe picture that
    shows the linkage from the front.

    Among 600 directions within 75 degrees of the mean direction of ``points`` (k, 3) (the
    pivots and given positions, on the unit sphere), the one with the largest score: the
    smallest depth of ``points`` (how far in front of the rim the nearest to it is, counted up
    to 0.5), plus 0.4 times the smallest ``|n . v|`` over the unit normals of the planes of
    ``links`` (l, 2, 3), pairs of joints (an arc seen edge-on looks like a straight chord),
    plus 0.3 times the share of ``others`` (such as coupler-curve samples) in front; in
    whole-array steps.  Up is the world's z axis as seen (or y when looking along z)."""
    p = np.asarray(points, float).reshape(-1, 3)
    mean = p.mean(axis=0)
    if np.linalg.norm(mean) < 1e-9:
        mean = np.array([1.0, -1.0, 0.6])
    cand = _fibonacci_cap(mean, 600, np.radians(75.0))
    score = np.minimum((p @ cand.T).min(axis=0), 0.5)
    pairs = np.asarray(links, float).reshape(-1, 2, 3)
    if len(pairs):
        n = np.cross(pairs[:, 0], pairs[:, 1])
        length = np.linalg.norm(n, axis=1)
        n = n[length > 1e-9] / length[length > 1e-9, None]
        if len(n):
            score = score + 0.4 * np.abs(n @ cand.T).min(axis=0)
    o = np.asarray(others, float).reshape(-1, 3)
    if len(o):
        score = score + 0.3 * (o @ cand.T > 0).mean(axis=0)
    v = cand[int(np.argmax(score))]
    up0 = np.array([0.0, 0.0, 1.0]) if abs(v[2]) < 0.95 else np.array([0.0, 1.0, 0.0])
    up = up0 - (up0 @ v) * v
    up /= np.linalg.norm(up)
    right = np.cross(up, v)
    return np.stack([right, up, v])


def project_on_sphere_view(frame: NDArray, points: ArrayLike) -> tuple[NDArray, NDArray]:
    """Projected (k, 2) coordinates and depths (k,) (toward the viewer) of points (k, 3)."""
    q = np.asarray(points, float).reshape(-1, 3) @ np.asarray(frame, float).T
    return q[:, :2], q[:, 2]


def _front_back(ax, frame: NDArray, pts: NDArray, *, label: str | None = None, **style) -> None:
    """Draw a curve on the sphere: solid where it faces the viewer, dashed and faded behind
    (each part extended by one sample so that they meet on the rim)."""
    xy, depth = project_on_sphere_view(frame, pts)
    front = depth >= 0
    grow = front.copy()
    grow[1:] |= front[:-1]
    grow[:-1] |= front[1:]
    back = ~front
    back_g = back.copy()
    back_g[1:] |= back[:-1]
    back_g[:-1] |= back[1:]
    x_f = np.where(grow, xy[:, 0], np.nan)
    y_f = np.where(grow, xy[:, 1], np.nan)
    x_b = np.where(back_g, xy[:, 0], np.nan)
    y_b = np.where(back_g, xy[:, 1], np.nan)
    ax.plot(x_f, y_f, label=label, solid_capstyle="round", **style)
    faded = dict(style, alpha=0.35 * style.get("alpha", 1.0), ls=(0, (3, 2)))
    faded["lw"] = max(0.8, 0.6 * style.get("lw", 1.0))
    ax.plot(x_b, y_b, **faded)


def _mark(ax, frame: NDArray, pts: NDArray, *, label: str | None = None, zorder: float = 8,
          **style) -> None:
    """Markers at points on the sphere, faded where they are behind it."""
    xy, depth = project_on_sphere_view(frame, pts)
    front = depth >= 0
    ax.plot(xy[front, 0], xy[front, 1], ls="none", label=label, zorder=zorder, **style)
    if (~front).any():
        ax.plot(xy[~front, 0], xy[~front, 1], ls="none", alpha=0.35, zorder=zorder - 1, **style)
    if label is not None and not front.any():  # the legend keeps its entry
        ax.plot([], [], ls="none", label=label, **style)


def _globe(ax, frame: NDArray) -> None:
    """The sphere's outline, a light disc and the front half of a 30-degree graticule."""
    from matplotlib.patches import Circle

    ax.add_patch(Circle((0, 0), 1.0, facecolor="#f3f6fa", edgecolor="0.35", lw=1.2, zorder=0))
    s = np.linspace(0, 2 * np.pi, 181)
    for lat in np.radians([-60, -30, 0, 30, 60]):
        ring = np.stack([np.cos(lat) * np.cos(s), np.cos(lat) * np.sin(s),
                         np.full_like(s, np.sin(lat))], 1)
        xy, d = project_on_sphere_view(frame, ring)
        ax.plot(np.where(d >= 0, xy[:, 0], np.nan), np.where(d >= 0, xy[:, 1], np.nan),
                color="0.82", lw=0.5, zorder=0.5)
    h = np.linspace(-np.pi / 2, np.pi / 2, 91)
    for lon in np.radians(np.arange(0, 180, 30)):
        ring = np.concatenate([
            np.stack([np.cos(h) * np.cos(lon), np.cos(h) * np.sin(lon), np.sin(h)], 1),
            np.stack([-np.cos(h[::-1]) * np.cos(lon), -np.cos(h[::-1]) * np.sin(lon), np.sin(h[::-1])], 1)])
        xy, d = project_on_sphere_view(frame, ring)
        ax.plot(np.where(d >= 0, xy[:, 0], np.nan), np.where(d >= 0, xy[:, 1], np.nan),
                color="0.82", lw=0.5, zorder=0.5)


def draw_fourbar(linkage: Any, displacements, path, *, coupler_point=None, samples: int = 720,
                 title: str | None = None) -> None:
    """Picture of a spherical four-bar (``ratmotion.motions.fourbar.SphericalFourBar``) on the
    unit sphere seen from the front (:func:`sphere_view`): the fixed link between the fixed
    pivots, the driving, coupler and driven links at the coupler position nearest the first
    displacement, all as great-circle arcs (:func:`great_circle_arc`); the fixed pivots
    (black triangles) and the moving pivots (white circles); the coupler curve (trajectory of
    ``coupler_point``, default the midpoint of the coupler arc, loop by loop) and the point's
    positions under the given ``displacements`` (n, 4), numbered from 0.  Front parts solid,
    back parts dashed and faded.  Titled ``title`` (default: the linkage's link angles); the
    legend outside the sphere.  Written to ``path``."""
    from ratmotion.motions.quaternion import quaternion_to_matrix

    q = None if displacements is None else np.asarray(displacements, float).reshape(-1, 4)
    c = np.asarray(coupler_point, float) if coupler_point is not None else linkage.p1 + linkage.p2
    c = c / np.linalg.norm(c)
    m1, m2 = np.asarray(linkage.m1, float), np.asarray(linkage.m2, float)
    curves = []
    for s in linkage.sample(samples):
        ok = np.all(np.isfinite(s), axis=1)
        if ok.any():
            curves.append(quaternion_to_matrix(s[ok]) @ c)
    p1w = p2w = given = None
    if q is not None and len(q):
        near = linkage.nearest(q[:1])
        lp = linkage.loops()[int(near.loop[0])]
        r = quaternion_to_matrix(linkage.loop_positions(lp, near.u[:1])[0])
        p1w, p2w = r @ linkage.p1, r @ linkage.p2
        given = quaternion_to_matrix(q, "displacements") @ c
    key = [m1, m2] + ([p1w, p2w] if p1w is not None else [])
    pts = np.concatenate([np.stack(key)] + ([given] if given is not None else []))
    samples_on = [cv[:: max(len(cv) // 60, 1)] for cv in curves]
    links = [(m1, m2)] + ([(m1, p1w), (p1w, p2w), (p2w, m2)] if p1w is not None else [])
    frame = sphere_view(pts, np.asarray(links),
                        np.concatenate(samples_on) if samples_on else ())

    fig, ax = plt.subplots(figsize=(8.6, 6.8), layout="constrained")
    _globe(ax, frame)
    for k, cv in enumerate(curves):
        _front_back(ax, frame, cv, label="coupler curve" if k == 0 else None,
                    color="tab:purple", lw=1.3, zorder=2)
    styles = {"fixed link": dict(color="k", lw=3.0), "driving link": dict(color="tab:blue", lw=2.4),
              "coupler": dict(color="tab:green", lw=2.4), "driven link": dict(color="tab:red", lw=2.4)}
    for (a, b), name in zip(links, LINK_LABELS):
        _front_back(ax, frame, great_circle_arc(a, b), label=name, zorder=4, **styles[name])
    _mark(ax, frame, np.stack([m1, m2]), label="fixed pivots", marker="^", ms=10, color="k",
          mec="k")
    if p1w is not None:
        _mark(ax, frame, np.stack([p1w, p2w]), label="moving pivots", marker="o", ms=8,
              mfc="white", mec="k", mew=1.5, color="k")
    if given is not None:
        _mark(ax, frame, given, label="given positions", marker="o", ms=5, color="tab:orange",
              mec="0.2", mew=0.5, zorder=7)
        xy, depth = project_on_sphere_view(frame, given)
        for i, (g, d) in enumerate(zip(xy, depth)):
            ax.annotate(str(i), g, xytext=(4, 3), textcoords="offset points", fontsize=7,
                        alpha=1.0 if d >= 0 else 0.4)
    ax.set_aspect("equal")
    ax.set_xlim(-1.08, 1.08)
    ax.set_ylim(-1.08, 1.08)
    ax.set_xticks([])
    ax.set_yticks([])
    for spine in ax.spines.values():
        spine.set_visible(False)
    v = frame[2]
    az, el = np.degrees(np.arctan2(v[1], v[0])), np.degrees(np.arcsin(np.clip(v[2], -1, 1)))
    ax.set_xlabel(f"unit sphere seen from azimuth {az:.0f} deg, elevation {el:.0f} deg; "
                  "behind it: dashed", fontsize=8)
    handles, labels = ax.get_legend_handles_labels()
    fig.legend(handles, labels, loc="outside right center", fontsize=9, frameon=False)
    if title is None:
        angles = ", ".join(f"{k} {np.degrees(getattr(linkage, k)):.1f} deg" for k in ("a", "b", "c", "g")
                           if isinstance(getattr(linkage, k, None), (float, np.floating)))
        title = "spherical four-bar" + (f": {angles}" if angles else "")
    ax.set_title(title, fontsize=11)
    figure_io.save_figure(fig, [path])
