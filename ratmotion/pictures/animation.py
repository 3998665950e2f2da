"""Animations of motions: the body moving along its motion over the obstacles, with the trail of
the region it has swept so far (GIF; MP4 where an encoder is available).

A frame schedule (:func:`frame_schedule`) turns the motion's timing into frames: a motion whose
parameter is time (a scene's ``[motion] times``, a time-scaled plan, ``timing.time_scale``,
eq. T3) is shown at that timing, uniform in its parameter; a plan re-timed by
``timing.optimal_retiming`` (``PlanResult.report["timing"]["retiming"]``) at the re-timing's
``s(t)``.  The animation lasts the motion's duration clipped to :data:`DURATION_RANGE` seconds,
at :data:`FPS` frames a second and at most :data:`MAX_FRAMES` frames.

Each frame is composed from three layers drawn with matplotlib's Agg renderer on figures of one
size and one data transform, so that nothing static is drawn twice:

* the background (obstacles, workspace, the reference point's path, start and goal, the axes),
  drawn once;
* the trail, a coverage mask accumulated frame by frame (the pixel-wise maximum of the body's
  silhouettes at the frame's pose and at sub-sampled poses between frames, so that the mask is
  the union of the placed bodies so far), laid over the background in a light, translucent fill;
* the body at the frame's pose (planar: its region with holes open; spatial: its triangles
  shaded and painted far to near) and the time, drawn on a transparent overlay.

Placement is vectorized over all frames and sub-samples at once (``M(t) @ p`` for every pose
and body vertex).  Spatial scenes are drawn in an orthographic projection along a view
direction chosen to show the motion (:func:`view_direction`): the direction, among a grid on
the upper half sphere, along which the body's positions spread least, tie-broken towards an
oblique default view; obstacles are shaded, depth-sorted and translucent.

GIFs are written with pillow (one adaptive palette for all frames, so that unchanged pixels
stay unchanged and pillow stores only the changed rectangle of each frame); MP4 (H.264)
with the ffmpeg of imageio-ffmpeg.  A file larger
than ``max_bytes`` is rendered again at a lower resolution, then with fewer frames.
"""

from __future__ import annotations

import io
import math
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ratmotion.errors import InvalidInputError

__all__ = [
    "ANIMATION_SUFFIXES",
    "MAX_FRAMES",
    "MAX_BYTES",
    "FPS",
    "DURATION_RANGE",
    "COLORS",
    "FrameSchedule",
    "Animation",
    "frame_schedule",
    "view_direction",
    "view_basis",
    "decimate",
    "mp4_available",
    "write_animation",
    "FOURBAR_COLORS",
    "write_fourbar_animation",
]

#: Animation formats by suffix.
ANIMATION_SUFFIXES = (".gif", ".mp4")
#: Default frame budget.
MAX_FRAMES = 120
#: Default size limit of the written file (bytes).
MAX_BYTES = 2 * 2**20
#: Default frame rate (frames per second); lower when the frame budget binds.
FPS = 20.0
#: Shortest and longest animation (seconds): the motion's duration is clipped to it.
DURATION_RANGE = (2.0, 10.0)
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
#: Longest hold of the last frame (ms), so that a looping GIF shows where the motion ends.
END_HOLD_MS = 800
#: Bodies smaller than this many pixels are ringed by a marker that moves with them.
LOCATOR_PIXELS = 8.0
#: Fewest frames and lowest resolution the size limit may go down to.
MIN_FRAMES, MIN_DPI = 8, 30
#: Most triangles drawn of the spatial obstacles together, and of the body (per frame); larger
#: meshes are simplified for drawing (:func:`decimate`).
MAX_OBSTACLE_FACES, MAX_BODY_FACES = 60000, 8000
#: Largest step between the trail's sub-sampled poses, as a fraction of the body's size.
TRAIL_STEP = 0.04
#: Most triangles of the body drawn for the trail in one frame (spatial).
TRAIL_TRIANGLES = 12000


# ---------------------------------------------------------------------------------------------
# timing


@dataclass(frozen=True)
class FrameSchedule:
    """When each frame is.

    Attributes
    ----------
    parameters : (n,) float
        The motion's parameter at each frame (read-only).
    times : (n,) float
        The motion's time at each frame, from 0 to ``duration`` (seconds, read-only).
    duration : float
        The motion's duration (seconds): the re-timing's, else the parameter range.
    playback : float
        How long the animation plays (seconds, the last frame's hold not counted).
    frame_ms : int
        Display time of each frame (milliseconds, a multiple of 10 as GIF stores it).
    timing : str
        ``"retimed"`` (a re-timing's ``s(t)``) or ``"parameter"`` (uniform in the parameter,
        which is time for a time-scaled motion).
    """

    parameters: NDArray
    times: NDArray
    duration: float
    playback: float
    frame_ms: int
    timing: str

    def __post_init__(self) -> None:
        for name in ("parameters", "times"):
            a = np.array(getattr(self, name), dtype=float)
            a.setflags(write=False)
            object.__setattr__(self, name, a)

    @property
    def fps(self) -> float:
        """Frames per second."""
        return 1000.0 / self.frame_ms

    def __len__(self) -> int:
        return len(self.parameters)


def _retiming(result: Any):
    """The :class:`~ratmotion.planning.planner.timing.Retiming` a result carries, or None:
    a Retiming itself, a plan result (``report["timing"]["retiming"]``), a ``result.json``
    document (``["timing"]["retiming"]``) or a re-timing's ``as_dict()``."""
    from ratmotion.planning.planner.timing import Retiming

    if result is None or isinstance(result, Retiming):
        return result
    doc = result
    if not isinstance(doc, Mapping):
        doc = getattr(result, "report", None)
        if not isinstance(doc, Mapping):
            return None
    if "sdot" not in doc:
        timing = doc.get("timing")
        doc = timing.get("retiming") if isinstance(timing, Mapping) else None
        if not isinstance(doc, Mapping):
            return None
    try:
        arrays = [np.asarray(doc[k], dtype=float) for k in ("t", "s", "sdot", "sddot")]
        rt = Retiming(*arrays, float(doc["duration"]), bool(doc.get("uniform", False)))
    except (KeyError, TypeError, ValueError):
        raise InvalidInputError("result: timing.retiming: expected t, s, sdot, sddot and duration"
                                ) from None
    n = len(rt.s)
    if n < 2 or any(len(a) != n for a in (rt.t, rt.sdot)) or len(rt.sddot) != n - 1 or not (
            math.isfinite(rt.duration) and rt.duration > 0):
        raise InvalidInputError(f"result: timing.retiming: inconsistent samples ({n} parameters)")
    return rt


def frame_schedule(motion: Any, *, result: Any = None, frames: int = MAX_FRAMES,
                   fps: float = FPS, duration: float | None = None) -> FrameSchedule:
    """The frames of an animation of ``motion``.

    Parameters
    ----------
    motion : rational motion
        Anything with ``t_range``.
    result : optional
        A plan result, its ``result.json`` document, or a ``Retiming``: when it carries a
        re-timing ``s(t)`` the frames are equally spaced in time ``t`` and shown at
        ``s(t)``; otherwise they are equally spaced in the parameter.
    frames : int
        Frame budget (>= 2).
    fps : float
        Frame rate asked for (> 0); the frame budget may lower it.
    duration : float, optional
        Playback time (seconds); default the motion's duration clipped to
        :data:`DURATION_RANGE`.

    Raises
    ------
    InvalidInputError
        A bad ``frames``, ``fps`` or ``duration`` (the message names it), or a malformed
        re-timing in ``result``.
    """
    if isinstance(frames, bool) or not isinstance(frames, (int, np.integer)) or frames < 2:
        raise InvalidInputError(f"frames: must be an integer >= 2, got {frames!r}")
    for name, value in (("fps", fps), ("duration", duration)):
        if value is not None and not (isinstance(value, (int, float, np.number))
                                      and not isinstance(value, bool)
                                      and math.isfinite(value) and value > 0):
            raise InvalidInputError(f"{name}: must be a finite number > 0, got {value!r}")
    a, b = (float(x) for x in motion.t_range)
    rt = _retiming(result)
    span = rt.duration if rt is not None else b - a
    playback = float(duration) if duration is not None else float(np.clip(span, *DURATION_RANGE))
    frame_ms = max(20, int(round(1000.0 / float(fps) / 10.0)) * 10)
    n = int(min(frames, max(2, math.floor(playback * 1000.0 / frame_ms + 1e-9) + 1)))
    if (n - 1) * frame_ms < playback * 1000.0 - 1e-6:  # the budget binds: slower frames
        frame_ms = max(20, int(round(playback * 1000.0 / (n - 1) / 10.0)) * 10)
    times = np.linspace(0.0, span, n)
    if rt is not None:
        params = np.clip(rt.at(times)[0], a, b)
        timing = "retimed"
    else:
        params = a + times * ((b - a) / span) if span > 0 else np.full(n, a)
        timing = "parameter"
    return FrameSchedule(params, times, float(span), playback, int(frame_ms), timing)


# ---------------------------------------------------------------------------------------------
# what a result says about a contact


def _contact_pair(t: Any, ob: Any) -> tuple[float, int | None]:
    """``(t_hit, obstacle)`` checked: a finite time and a non-negative obstacle index or None."""
    if isinstance(t, bool) or not isinstance(t, (int, float, np.number)) or not math.isfinite(t):
        raise InvalidInputError(f"result: t_hit: expected a finite number, got {t!r}")
    if ob is not None and (isinstance(ob, bool) or not isinstance(ob, (int, np.integer)) or ob < 0):
        raise InvalidInputError(f"result: obstacle: expected an index >= 0, got {ob!r}")
    return float(t), None if ob is None else int(ob)


def _contact(result: Any) -> tuple[float, int | None] | None:
    """``(t_hit, obstacle)`` of the first contact a result reports, or None: a certificate or a
    scene check with a ``collision`` verdict, a plan result that is not free (its first
    collision, which belongs to its best motion), or a mapping: ``check --json``'s payload
    (``t_hit`` and ``obstacle`` with a ``collision`` verdict), a plan's ``result.json`` (its
    first ``collisions`` entry when not free) or a plain ``{"t_hit", "obstacle"}``."""
    if result is None:
        return None
    if isinstance(result, Mapping):
        verdict = result.get("verdict")
        if "collisions" in result:
            if verdict == "free":
                return None
            first = next((c for c in result["collisions"] or () if c.get("t_hit") is not None), None)
            return None if first is None else _contact_pair(first["t_hit"], first.get("obstacle"))
        if verdict not in (None, "collision") or result.get("t_hit") is None:
            return None
        return _contact_pair(result["t_hit"], result.get("obstacle"))
    cert = getattr(result, "certificate", result)
    verdict = getattr(cert, "verdict", None)
    collisions = getattr(cert, "collisions", None)
    if collisions is not None:  # a plan result
        if verdict == "free":
            return None
        first = next(((t, o) for t, o in collisions if t is not None), None)
        return None if first is None else _contact_pair(*first)
    if verdict == "collision" and getattr(cert, "t_hit", None) is not None:
        return _contact_pair(cert.t_hit, getattr(cert, "obstacle", None))
    return None


# ---------------------------------------------------------------------------------------------
# geometry: the body and the obstacles as arrays


def _geometry(scene: Any) -> tuple[Any, Any, Any]:
    """``(space, body, obstacles)`` converted (:mod:`ratmotion.planning.spaces`) from a scene
    (its ``[body]`` and ``[[obstacles]]``) or from anything with ``space``, ``body`` and
    ``obstacles`` (a plan problem)."""
    from ratmotion.planning.scene.types import Scene
    from ratmotion.planning.spaces import space_of

    space = space_of(scene)
    if isinstance(scene, Scene):
        body, obstacles = space.scene_geometry(scene)
    else:
        body, obstacles = space.convert(scene.body, scene.obstacles)
    return space, body, obstacles


def _ring_path(geom) -> tuple[NDArray, NDArray]:
    """Vertices (m, 2) and matplotlib path codes (m,) of a (multi)polygon, shells
    counter-clockwise and holes clockwise, so that the nonzero rule leaves the holes open
    and a path of several placed copies fills their union."""
    import shapely
    from matplotlib.path import Path as MPath

    verts, codes = [], []
    for part in shapely.get_parts(shapely.orient_polygons(geom)):
        if part.geom_type != "Polygon" or part.is_empty:
            continue
        for ring in (part.exterior, *part.interiors):
            xy = np.asarray(ring.coords, dtype=float)
            verts.append(xy)
            codes.append(np.r_[MPath.MOVETO, np.full(len(xy) - 2, MPath.LINETO), MPath.CLOSEPOLY])
    if not verts:
        return np.zeros((0, 2)), np.zeros(0, dtype=np.uint8)
    return np.concatenate(verts), np.concatenate(codes).astype(np.uint8)


def _place(matrices: NDArray, points: NDArray) -> NDArray:
    """World positions (n, m, d) of body points ``points`` (m, d) under motion matrices
    ``matrices`` (n, d+1, d+1), weight first: ``M @ (1, p)`` divided by its first entry."""
    M = np.asarray(matrices, dtype=float)
    M = M / M[:, :1, :1]
    return np.einsum("nij,mj->nmi", M[:, 1:, 1:], points) + M[:, None, 1:, 0]


def view_basis(direction: NDArray) -> NDArray:
    """Rows ``(e1, e2, d)`` (3, 3) of the orthographic view looking along ``-d``: screen right
    ``e1``, screen up ``e2`` (the world's z axis as seen, or y when looking along z), with
    ``e1 x e2 = d`` pointing to the viewer."""
    d = np.asarray(direction, dtype=float)
    d = d / np.linalg.norm(d)
    up = np.array([0.0, 0.0, 1.0]) if abs(d[2]) < 0.99 else np.array([0.0, 1.0, 0.0])
    e2 = up - (up @ d) * d
    e2 /= np.linalg.norm(e2)
    return np.stack([np.cross(e2, d), e2, d])


#: The oblique default view direction (elevation 30 degrees, azimuth -60 degrees).
_DEFAULT_VIEW = np.array([math.cos(math.radians(30)) * math.cos(math.radians(-60)),
                          math.cos(math.radians(30)) * math.sin(math.radians(-60)),
                          math.sin(math.radians(30))])


def view_direction(points: NDArray, *, candidates: int = 600, prefer: float = 0.15) -> NDArray:
    """A view direction (unit, z >= 0) that shows how ``points`` (k, 3) spread: among
    ``candidates`` directions of a Fibonacci grid on the upper half sphere, the one minimizing
    ``d^T C d / tr C + prefer (1 - d . d0)`` (``C`` the points' covariance, ``d0`` the oblique
    default view), i.e. the plane across which the motion spreads most, seen as obliquely as it
    allows."""
    P = np.asarray(points, dtype=float).reshape(-1, 3)
    C = np.cov(P.T) if len(P) > 1 else np.zeros((3, 3))
    tr = float(np.trace(C))
    k = np.arange(candidates) + 0.5
    z = k / candidates  # uniform in z on the upper half sphere
    r = np.sqrt(1 - z**2)
    phi = np.pi * (3 - math.sqrt(5)) * k
    D = np.stack([r * np.cos(phi), r * np.sin(phi), z], axis=1)
    spread = np.einsum("ki,ij,kj->k", D, C, D) / tr if tr > 0 else np.zeros(len(D))
    score = spread + prefer * (1 - D @ _DEFAULT_VIEW)
    return D[int(np.argmin(score))]


def decimate(vertices: NDArray, faces: NDArray, max_faces: int) -> tuple[NDArray, NDArray]:
    """A mesh of at most about ``max_faces`` triangles for drawing (vertex clustering): the
    vertices are snapped to the finest grid of 2**k cells a side (k <= 10) that leaves at most
    ``max_faces`` non-degenerate triangles, one vertex (the mean) per cell, degenerate and
    repeated triangles dropped.  A mesh that is small enough is returned as it is.  Pictures
    only: the result neither contains nor is contained in the mesh."""
    V = np.asarray(vertices, dtype=float)
    F = np.asarray(faces, dtype=np.int64)
    if len(F) <= max_faces:
        return V, F
    lo = V.min(axis=0)
    span = float(max(V.max(axis=0) - lo)) or 1.0
    unit = (V - lo) / span  # in [0, 1]

    def cluster(cells: int) -> tuple[NDArray, NDArray]:
        k = np.minimum(np.floor(unit * cells).astype(np.int64), cells - 1)
        _, inverse = np.unique((k[:, 0] * cells + k[:, 1]) * cells + k[:, 2], return_inverse=True)
        f = inverse.ravel()[F]
        return inverse.ravel(), f[(f[:, 0] != f[:, 1]) & (f[:, 1] != f[:, 2]) & (f[:, 0] != f[:, 2])]

    chosen = None
    for cells in (2**k for k in range(3, 11)):
        inverse, f = cluster(cells)
        if len(f) > max_faces and chosen is not None:
            break
        chosen = inverse, f
    inverse, f = chosen
    if len(f):  # one of each repeated triangle, in its own orientation
        f = f[np.sort(np.unique(np.sort(f, axis=1), axis=0, return_index=True)[1])]
    count = np.bincount(inverse)[:, None]
    verts = np.zeros((len(count), 3))
    np.add.at(verts, inverse, V)
    return verts / np.maximum(count, 1), f


def _normals(V: NDArray, F: NDArray) -> NDArray:
    """Unit face normals (f, 3) of triangles ``V[F]`` (zero for degenerate ones)."""
    t = V[F]
    n = np.cross(t[:, 1] - t[:, 0], t[:, 2] - t[:, 0])
    return n / np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-300)


def _shade(normals: NDArray, light: NDArray) -> NDArray:
    """Two-sided Lambert shading in [0.45, 1] of unit ``normals`` (..., 3) lit along ``light``."""
    return 0.45 + 0.55 * np.abs(normals @ light)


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


@dataclass(frozen=True)
class Animation:
    """What :func:`write_animation` wrote.

    Attributes
    ----------
    path : Path
    frames : int
        Frames written.
    frame_ms : int
        Display time of each frame (ms; the last frame is held up to :data:`END_HOLD_MS` more).
    width, height : int
        Frame size in pixels.
    bytes : int
        File size.
    dpi : float
        Resolution the frames were drawn at.
    timing : str
        ``"retimed"`` or ``"parameter"`` (:class:`FrameSchedule`).
    parameters : (n,) float
        The motion's parameter at each frame (read-only).
    to_pixels : (2, 3) float
        The affine map from drawing-plane coordinates (planar: world x, y; spatial:
        ``view`` coordinates ``(e1 . p, e2 . p)``) to pixel coordinates (column, row from the
        top) of the frames.
    view : (3, 3) float or None
        Spatial: the view basis rows ``(e1, e2, d)`` (:func:`view_basis`); None when planar.
    """

    path: Path
    frames: int
    frame_ms: int
    width: int
    height: int
    bytes: int
    dpi: float
    timing: str
    parameters: NDArray
    to_pixels: NDArray
    view: NDArray | None

    def __post_init__(self) -> None:
        for name in ("parameters", "to_pixels", "view"):
            v = getattr(self, name)
            if v is not None:
                v = np.array(v, dtype=float)
                v.setflags(write=False)
                object.__setattr__(self, name, v)


def _ffmpeg_exe() -> str | None:
    """The ffmpeg executable for MP4: imageio-ffmpeg's (the system's ffmpeg where
    ``IMAGEIO_FFMPEG_EXE`` names one, else the binary its wheel ships), or None."""
    try:
        import imageio_ffmpeg

        return str(imageio_ffmpeg.get_ffmpeg_exe())
    except (ImportError, RuntimeError, OSError):
        return None


def mp4_available() -> bool:
    """Whether an MP4 encoder is there: the ffmpeg of imageio-ffmpeg (a dependency)."""
    return _ffmpeg_exe() is not None


def _check_target(path: Any) -> tuple[Path, str]:
    if not isinstance(path, (str, Path)) or not str(path):
        raise InvalidInputError(f"path: expected a file name ending in .gif or .mp4, got {path!r}")
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix not in ANIMATION_SUFFIXES:
        raise InvalidInputError(f"{path}: unknown animation format {path.suffix!r} "
                                "(expected .gif or .mp4)")
    if suffix == ".mp4" and not mp4_available():
        raise InvalidInputError(f"{path}: cannot write '.mp4': no MP4 encoder (imageio-ffmpeg "
                                "finds no ffmpeg); install imageio-ffmpeg or write a .gif")
    return path, suffix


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


def _composite(base: NDArray, over: NDArray) -> NDArray:
    """``base`` (h, w, 3) uint8 with the straight-alpha RGBA ``over`` (h, w, 4) uint8 laid over
    it, computed inside the rectangle where ``over`` is not transparent."""
    out = base.copy()
    box = _nonzero_box(over[..., 3])
    if box is not None:
        r0, r1, c0, c1 = box
        o = over[r0:r1, c0:c1].astype(np.float32) / 255.0
        a = o[..., 3:]
        region = out[r0:r1, c0:c1].astype(np.float32) * (1 - a) + o[..., :3] * (255.0 * a)
        out[r0:r1, c0:c1] = np.clip(region + 0.5, 0, 255).astype(np.uint8)
    return out


def _overlay(figsize: tuple, dpi: float, position: tuple, xlim: tuple, ylim: tuple):
    """A transparent figure whose axes have the data transform of the given ones:
    ``(figure, axes, blank region)``."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=figsize, dpi=dpi)
    FigureCanvasAgg(fig)
    fig.patch.set_alpha(0.0)
    ax = fig.add_axes(position)
    ax.set_xlim(*xlim)
    ax.set_ylim(*ylim)
    ax.set_axis_off()
    ax.patch.set_visible(False)
    fig.canvas.draw()
    return fig, ax, fig.canvas.copy_from_bbox(fig.bbox)


def _pixel_map(ax, height: int) -> NDArray:
    """The affine map (2, 3) from ``ax``'s data coordinates to pixel (column, row from the
    top) coordinates."""
    o = ax.transData.transform([[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]])
    return np.array([[o[1, 0] - o[0, 0], o[2, 0] - o[0, 0], o[0, 0]],
                     [-(o[1, 1] - o[0, 1]), -(o[2, 1] - o[0, 1]), height - o[0, 1]]])


def _adopt(artist, ax) -> None:
    """Make ``artist`` drawable by ``ax.draw_artist`` without adding it to ``ax``."""
    artist.set_figure(ax.figure)
    artist.axes = ax
    artist.set_transform(ax.transData)


def _union_path(tri: NDArray):
    """One matplotlib path of triangles (t, 3, 2), each turned counter-clockwise, so that the
    nonzero rule fills their union (the silhouette of a projected mesh)."""
    from matplotlib.path import Path as MPath

    tri = np.array(tri, dtype=float)
    a, b = tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]
    cw = a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0] < 0
    tri[cw] = tri[cw][:, ::-1]
    V = np.concatenate([tri, tri[:, :1]], axis=1).reshape(-1, 2)
    codes = np.tile(np.array([MPath.MOVETO, MPath.LINETO, MPath.LINETO, MPath.CLOSEPOLY],
                             dtype=np.uint8), len(tri))
    return MPath(V, codes)


def _nonzero_box(a: NDArray) -> tuple[int, int, int, int] | None:
    """``(row0, row1, col0, col1)`` of the smallest rectangle holding every non-zero entry of
    the 2-D array ``a`` (half-open), or None when all are zero."""
    rows = np.flatnonzero(a.any(axis=1))
    if not len(rows):
        return None
    cols = np.flatnonzero(a.any(axis=0))
    return int(rows[0]), int(rows[-1]) + 1, int(cols[0]), int(cols[-1]) + 1


def _encode_gif(frames: list[NDArray], frame_ms: int, key: tuple = ()) -> bytes:
    """A looping GIF of RGB frames with one adaptive palette (pillow, median cut over the
    first, middle and last frames and a swatch of each ``key`` colour (RGB in [0, 1]), so that
    small marks keep their colour)."""
    from PIL import Image

    n = len(frames)
    parts = [frames[0], frames[n // 2], frames[-1]]
    if key:
        w = frames[0].shape[1]
        rows = max(2, frames[0].shape[0] // 20)
        swatch = np.repeat(np.round(255 * np.asarray(key, dtype=float)).astype(np.uint8), rows, axis=0)
        parts.append(np.broadcast_to(swatch[:, None, :], (len(swatch), w, 3)))
    probe = np.ascontiguousarray(np.concatenate(parts, axis=0))
    palette = Image.fromarray(probe).quantize(colors=128, method=Image.Quantize.MEDIANCUT)
    images = [Image.fromarray(f).quantize(palette=palette, dither=Image.Dither.NONE) for f in frames]
    durations = [frame_ms] * n
    durations[-1] = frame_ms + END_HOLD_MS
    buf = io.BytesIO()
    images[0].save(buf, format="GIF", save_all=True, append_images=images[1:], duration=durations,
                   loop=0, optimize=False, disposal=1)
    return buf.getvalue()


def _encode_mp4(frames: list[NDArray], frame_ms: int, path: Path) -> None:
    """An H.264 MP4 (yuv420p) of RGB frames, piped to imageio-ffmpeg's ffmpeg (sides padded
    to even numbers with white, as yuv420p needs)."""
    import imageio_ffmpeg

    h, w = frames[0].shape[:2]
    H, W = h + h % 2, w + w % 2
    pad = np.full((H, W, 3), 255, dtype=np.uint8)
    gen = imageio_ffmpeg.write_frames(str(path), (W, H), fps=1000.0 / frame_ms, codec="libx264",
                                      pix_fmt_in="rgb24", pix_fmt_out="yuv420p",
                                      macro_block_size=1, ffmpeg_log_level="error")
    gen.send(None)
    try:
        for f in frames:
            pad[:h, :w] = f[..., :3]
            gen.send(np.ascontiguousarray(pad))
    finally:
        gen.close()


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
        fewer frames, down to :data:`MIN_DPI` and :data:`MIN_FRAMES`.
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
    space, body, obstacles = _geometry(scene)
    if _is_planar_motion(motion) != space.planar:
        raise InvalidInputError(f"motion: a {'planar' if space.planar else 'spatial'} scene needs a "
                                f"{'planar' if space.planar else 'spatial'} motion")
    bounds = getattr(scene, "bounds", None)
    if space.planar:
        drawn = _planar(body, obstacles, bounds)
    else:
        drawn = _spatial(body, obstacles, bounds, motion, direction)
    sched = frame_schedule(motion, result=result, frames=frames, fps=fps, duration=duration)
    contact = _contact(result)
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


def _write_frames(target: Path, suffix: str, make: Any, frames: int, dpi: float,
                  max_bytes: int, view: NDArray | None = None) -> Animation:
    """Draw the frames of ``make(dpi, frames) -> (renderer, schedule)``, encode them, and while
    the file is larger than ``max_bytes`` draw them again at a lower resolution (pixels go with
    dpi squared), then with fewer frames; write the file."""
    n, res = int(frames), float(dpi)
    while True:
        r, sched = make(res, n)
        try:
            images = [r.frame(i) for i in range(len(sched))]
        finally:
            r.close()
        if suffix == ".gif":
            data = _encode_gif(images, sched.frame_ms, getattr(r, "key_colors", ()))
            size = len(data)
        else:
            try:
                target.parent.mkdir(parents=True, exist_ok=True)
                _encode_mp4(images, sched.frame_ms, target)
            except OSError as error:
                raise InvalidInputError(f"{target}: cannot write ({error.strerror or error})") from None
            size = target.stat().st_size
        if size <= max_bytes:
            break
        ratio = max_bytes / size
        if res > MIN_DPI:
            res = max(MIN_DPI, res * math.sqrt(ratio) * 0.92)
        elif n > MIN_FRAMES:
            n = max(MIN_FRAMES, int(n * ratio * 0.9))
        else:
            if suffix != ".gif":
                target.unlink(missing_ok=True)
            raise InvalidInputError(f"{target}: the animation takes {size} bytes at {res:g} dpi "
                                    f"and {n} frames, above max_bytes = {max_bytes}")
    if suffix == ".gif":
        try:
            target.parent.mkdir(parents=True, exist_ok=True)
            target.write_bytes(data)
        except OSError as error:
            raise InvalidInputError(f"{target}: cannot write ({error.strerror or error})") from None
    h, w = images[0].shape[:2]
    return Animation(target, len(images), sched.frame_ms, w, h, size, res, sched.timing,
                     sched.parameters, r.to_pixels, view)


def _check_options(max_bytes: Any, dpi: Any, width: Any) -> None:
    if isinstance(max_bytes, bool) or not isinstance(max_bytes, (int, np.integer)) or max_bytes <= 0:
        raise InvalidInputError(f"max_bytes: must be an integer > 0, got {max_bytes!r}")
    for name, value in (("dpi", dpi), ("width", width)):
        if isinstance(value, bool) or not isinstance(value, (int, float, np.number)) or not (
                math.isfinite(value) and value > 0):
            raise InvalidInputError(f"{name}: must be a finite number > 0, got {value!r}")


def _is_planar_motion(motion: Any) -> bool:
    """Whether ``motion`` is planar (3 x 3 matrices) rather than spatial (4 x 4)."""
    control = getattr(motion, "control", None)
    if control is None or not hasattr(motion, "matrices") or not hasattr(motion, "t_range"):
        raise InvalidInputError(f"motion: expected a rational motion, got {type(motion).__name__}")
    return np.shape(control)[-1] == 3


# ---------------------------------------------------------------------------------------------
# spherical four-bars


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
        ``.gif`` or ``.mp4`` (as :func:`write_animation`).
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
        As :func:`write_animation`.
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
