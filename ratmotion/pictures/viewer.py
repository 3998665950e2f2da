"""An interactive 3-D view of a spatial scene and motion: one self-contained HTML file.

The page shows the obstacles, the body, the reference point's path, the workspace and, when
given, the swept volume and the contact witness, each switchable by a checkbox, with orbit
controls (drag to turn, right-drag to pan, wheel to zoom) and a slider (and a play button) that
moves the body along the motion.

What the page holds:

* every mesh as binary glTF (``.glb``, written by trimesh), base64-encoded in a JSON block;
* the body's matrices at :data:`SAMPLES` parameter values, uniform over the motion's range:
  ratmotion's weight-first matrices ``[[1, 0], [x, R]]`` (``M(t) @ (1, p)``, divided by the
  weight) rewritten in the usual ``[[R, x], [0, 1]]`` form, row-major;
* three.js r187 (vendored in ``ratmotion/pictures/static/three`` from the npm package
  ``three@0.187.0`` with its MIT licence) and the viewer's own modules
  (``static/viewer/app.js``), gzip-compressed and base64-encoded; a small classic script
  (``static/viewer/boot.js``) inflates them in the browser (``DecompressionStream``), links
  their imports by blob URLs and runs them.  The page loads nothing from the network.

Opened with the fragment ``#selftest`` the page checks itself once loaded (no script errors,
the objects there, each checkbox switching its object, the slider setting the body's matrix to
the embedded one, the body's pixels where its projected box is at the first and last frame, none
when it is switched off) and writes the verdict as JSON into ``<pre id="selftest">``.  The
state is ``window.ratmotionViewer`` (``objects``, ``setFrame(i)``, ``bodyMatrix()``, ...).
"""

from __future__ import annotations

import base64
import functools
import gzip
import html
import json
import math
from collections.abc import Mapping
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ratmotion.errors import InvalidInputError
from ratmotion.pictures.picture_inputs import reported_contact, scene_arrays

__all__ = [
    "VIEWER_SUFFIXES",
    "SAMPLES",
    "MAX_FACES",
    "THREE_VERSION",
    "THREE_MODULES",
    "Viewer",
    "viewer_frames",
    "write_viewer",
]

#: Page formats by suffix.
VIEWER_SUFFIXES = (".html", ".htm")
#: Default number of body poses embedded for the slider.
SAMPLES = 200
#: The vendored three.js release.
THREE_VERSION = "0.187.0"
#: Page element id -> vendored file (``static/three``) of the modules the page embeds.
THREE_MODULES = {
    "mod-three-core": "three.core.js",
    "mod-three": "three.module.js",
    "mod-buffer-geometry-utils": "BufferGeometryUtils.js",
    "mod-skeleton-utils": "SkeletonUtils.js",
    "mod-gltf-loader": "GLTFLoader.js",
    "mod-orbit-controls": "OrbitControls.js",
}
#: Largest mesh embedded as it is; larger ones are simplified for viewing (vertex clustering,
#: ``frame_drawing.decimate``), so that a page stays below about 10 MB per mesh.
MAX_FACES = 300_000
#: Digits kept of the embedded matrices (float32 precision, as glTF holds the meshes).
_DIGITS = 9


@dataclass(frozen=True)
class Viewer:
    """What :func:`write_viewer` wrote: the ``path``, its size in ``bytes``, the ``objects``
    the page can switch (in the page's order), the number of ``frames`` of the slider and their
    parameters ``times`` (read-only)."""

    path: Path
    bytes: int
    objects: tuple[str, ...]
    frames: int
    times: NDArray

    def __post_init__(self) -> None:
        t = np.array(self.times, dtype=float)
        t.setflags(write=False)
        object.__setattr__(self, "times", t)


def _static(*parts: str) -> bytes:
    return resources.files("ratmotion.pictures").joinpath("static", *parts).read_bytes()


@functools.lru_cache(maxsize=None)
def _packed(*parts: str) -> str:
    """A vendored file, gzip-compressed (deterministic: no time stamp) and base64-encoded."""
    return base64.b64encode(gzip.compress(_static(*parts), compresslevel=9, mtime=0)).decode("ascii")


def _glb(vertices: Any, faces: Any) -> str:
    """Base64 of a binary glTF of one triangle mesh (vertices and faces as given)."""
    import trimesh

    mesh = trimesh.Trimesh(np.asarray(vertices, dtype=float), np.asarray(faces, dtype=np.int64),
                           process=False)
    return base64.b64encode(mesh.export(file_type="glb")).decode("ascii")


def _mesh_arrays(mesh: Any, name: str) -> tuple[NDArray, NDArray]:
    """``(vertices (n, 3), faces (m, 3))`` of a trimesh mesh, a Solid, a ``(vertices, faces)``
    pair or a swept volume (its outer bound ``upper_mesh``)."""
    mesh = getattr(mesh, "upper_mesh", mesh)
    mesh = getattr(mesh, "mesh", mesh) if not hasattr(mesh, "faces") else mesh
    if hasattr(mesh, "vertices") and hasattr(mesh, "faces"):
        v, f = mesh.vertices, mesh.faces
    elif isinstance(mesh, (tuple, list)) and len(mesh) == 2:
        v, f = mesh
    else:
        raise InvalidInputError(f"{name}: expected a mesh or (vertices, faces), got "
                                f"{type(mesh).__name__}")
    v = np.asarray(v, dtype=float)
    f = np.asarray(f)
    if v.ndim != 2 or v.shape[1] != 3 or not np.all(np.isfinite(v)):
        raise InvalidInputError(f"{name}: vertices must be finite, of shape (n, 3), got {v.shape}")
    if f.ndim != 2 or f.shape[1] != 3 or not len(f) or not np.issubdtype(f.dtype, np.integer) or (
            f.min() < 0 or f.max() >= len(v)):
        raise InvalidInputError(f"{name}: faces must be (m, 3) integer indices of the vertices")
    if len(f) > MAX_FACES:  # a page of reasonable size: simplified for viewing
        from ratmotion.pictures.frame_drawing import decimate

        v, f = decimate(v, f, MAX_FACES)
    return v, f


def _conventional(M: NDArray) -> NDArray:
    """Row-major ``[[R, x], [0, 1]]`` matrices (..., 4, 4) of weight-first motion matrices
    ``[[w, 0], [x w, R w]]`` (divided by the weight)."""
    M = np.asarray(M, dtype=float)
    M = M / M[..., :1, :1]
    out = np.zeros(M.shape)
    out[..., :3, :3] = M[..., 1:, 1:]
    out[..., :3, 3] = M[..., 1:, 0]
    out[..., 3, 3] = 1.0
    return out


def viewer_frames(motion: Any, samples: int = SAMPLES) -> tuple[NDArray, NDArray]:
    """The slider's frames: parameters ``t`` (samples,) uniform over ``motion.t_range`` and the
    body's row-major ``[[R, x], [0, 1]]`` matrices (samples, 4, 4) there."""
    if isinstance(samples, bool) or not isinstance(samples, (int, np.integer)) or samples < 2:
        raise InvalidInputError(f"samples: must be an integer >= 2, got {samples!r}")
    a, b = (float(x) for x in motion.t_range)
    t = np.linspace(a, b, int(samples))
    return t, _conventional(motion.matrices(t))


def _witness(witness: Any, motion: Any, n_obstacles: int) -> dict | None:
    """The page's witness: the body's matrix at the contact time, the obstacle hit and contact
    points. ``witness`` is what reports a contact
    (:func:`~ratmotion.pictures.picture_inputs.reported_contact`: a certificate or scene
    check with a ``collision`` verdict, a plan result that is not free, a mapping with
    ``t_hit`` and ``obstacle``), a mapping may add ``points`` (k, 3); None when it reports
    none."""
    if witness is None:
        return None
    found = reported_contact(witness)
    points = witness.get("points") if isinstance(witness, Mapping) else None
    if found is None and points is None:
        return None
    t, ob = found if found is not None else (None, witness.get("obstacle"))
    out: dict = {"matrix": None, "obstacle": None, "points": []}
    if t is not None:
        if motion is None:
            raise InvalidInputError("witness: a contact time needs the motion")
        a, b = motion.t_range
        if not (math.isfinite(t) and a <= t <= b):
            raise InvalidInputError(f"witness: t_hit = {t!r} is outside the motion's range "
                                    f"[{a}, {b}]")
        out["t"] = t
        out["matrix"] = _round(_conventional(motion.matrices(np.array([t])))[0].ravel())
    if ob is not None:
        if isinstance(ob, bool) or not isinstance(ob, (int, np.integer)) or not 0 <= ob < n_obstacles:
            raise InvalidInputError(f"witness: obstacle must be an index in [0, {n_obstacles}), "
                                    f"got {ob!r}")
        out["obstacle"] = int(ob)
    if points is not None:
        p = np.asarray(points, dtype=float).reshape(-1, 3) if np.size(points) else np.zeros((0, 3))
        if not np.all(np.isfinite(p)):
            raise InvalidInputError("witness: points must be finite (k, 3)")
        out["points"] = [_round(q) for q in p]
    return out


def _round(a: Any) -> list:
    return [float(f"{x:.{_DIGITS}g}") for x in np.asarray(a, dtype=float).ravel()]


_STYLE = """
html, body { margin: 0; height: 100%; overflow: hidden; background: #f2f2f2;
  font: 13px/1.4 system-ui, sans-serif; }
canvas { display: block; }
#panel { position: absolute; top: 10px; left: 10px; max-width: 340px; padding: 8px 12px;
  background: rgba(255, 255, 255, 0.9); border: 1px solid #ccc; border-radius: 6px; }
#panel h1 { font-size: 15px; margin: 0 0 6px; }
#toggles label { display: block; }
.row { display: flex; align-items: center; gap: 8px; margin-top: 6px; }
#frame { flex: 1; }
#time { font-variant-numeric: tabular-nums; min-width: 9em; }
.note { color: #555; font-size: 11px; margin: 6px 0 0; }
#status { position: absolute; bottom: 10px; left: 10px; color: #555; }
#status.error { color: #b00; font-weight: bold; white-space: pre-wrap; }
"""


def _script_safe(text: str, what: str) -> str:
    if "</script" in text.lower():
        raise AssertionError(f"{what} holds '</script'")
    return text


def write_viewer(path: str | Path, scene: Any, motion: Any = None, *, swept: Any = None,
                 witness: Any = None, samples: int = SAMPLES, title: str | None = None) -> Viewer:
    """Write the interactive 3-D view of a spatial scene and motion (module docstring).

    Parameters
    ----------
    path : str or Path
        The page (``.html`` or ``.htm``).
    scene : Scene or plan problem
        A loaded spatial scene (its ``[body]``, ``[[obstacles]]``, ``[workspace] bounds``) or
        anything with ``space``, ``body``, ``obstacles`` and ``bounds`` (a ``PlanProblem``).
    motion : SpatialMotion or SphericalMotion, optional
        The motion of the slider (without one the body stays in its own frame).
    swept : optional
        The swept volume: a swept-volume result (its outer bound ``upper_mesh``), a trimesh
        mesh or ``(vertices, faces)``.
    witness : optional
        The contact: a scene check or certificate (shown when its verdict is ``collision``:
        the body at ``t_hit``, the obstacle hit tinted), a plan result that is not free (its
        first collision, on the motion given) or a mapping with ``t_hit``, ``obstacle`` and
        ``points`` (k, 3) (contact points, drawn as dots).
    samples : int
        Body poses embedded for the slider (>= 2).
    title : str, optional
        Default: the scene's name.

    Returns
    -------
    Viewer

    Raises
    ------
    InvalidInputError
        A planar scene or motion, a bad suffix, mesh, witness or ``samples`` (the message
        names it), or a page that cannot be written.
    """
    if not isinstance(path, (str, Path)) or not str(path):
        raise InvalidInputError(f"path: expected a file name ending in .html, got {path!r}")
    target = Path(path)
    if target.suffix.lower() not in VIEWER_SUFFIXES:
        raise InvalidInputError(f"{target}: unknown viewer format {target.suffix!r} (expected .html)")
    space, body, obstacles = scene_arrays(scene)
    if space.planar:
        raise InvalidInputError(f"scene: the 3-D viewer shows spatial scenes, "
                                f"{getattr(scene, 'name', 'this scene')} is planar")
    if motion is not None and np.shape(getattr(motion, "control", ()))[-2:] != (4, 4):
        raise InvalidInputError(f"motion: expected a spatial or spherical motion, got "
                                f"{type(motion).__name__}")
    if motion is not None:
        t, mats = viewer_frames(motion, samples)
    else:
        t, mats = np.zeros(1), np.eye(4)[None]
    bv, bf = _mesh_arrays(body, "body")
    obs = [_mesh_arrays(o, f"obstacles[{k}]") for k, o in enumerate(obstacles)]
    sw = None if swept is None else _mesh_arrays(swept, "swept")
    wit = _witness(witness, motion, len(obs))
    placed = np.einsum("nij,mj->nmi", mats[:, :3, :3], bv) + mats[:, None, :3, 3]
    pts = [placed.reshape(-1, 3)] + [v for v, _ in obs] + ([sw[0]] if sw is not None else [])
    allp = np.concatenate(pts)
    bounds = getattr(scene, "bounds", None)
    focus = None
    if bounds is not None:
        bounds = np.asarray(bounds, dtype=float)
        focus = np.stack([np.minimum(bounds[0], placed.reshape(-1, 3).min(axis=0)),
                          np.maximum(bounds[1], placed.reshape(-1, 3).max(axis=0))])
    size = float(np.linalg.norm(allp.max(axis=0) - allp.min(axis=0)) if focus is None else
                 np.linalg.norm(focus[1] - focus[0]))
    names = ["obstacles", "body"] + (["path"] if len(t) > 1 else []) + (
        ["swept"] if sw is not None else []) + (["witness"] if wit is not None else []) + (
        ["workspace"] if bounds is not None else [])
    span = float(t[-1] - t[0])
    data = {
        "obstacles": [_glb(v, f) for v, f in obs],
        "body": _glb(bv, bf),
        "swept": None if sw is None else _glb(*sw),
        "witness": wit,
        "frames": {"times": _round(t), "matrices": [_round(m) for m in mats]},
        "playback": float(np.clip(span, 2.0, 10.0)) if span > 0 else 2.0,
        "bounds": None if bounds is None else [_round(bounds[0]), _round(bounds[1])],
        "focus": None if focus is None else [_round(focus[0]), _round(focus[1])],
        "size": size if size > 0 else 1.0,
        "expected": names,
    }
    name = getattr(scene, "name", None) or "spatial scene"
    title = title if title is not None else f"{name}"
    modules = "\n".join(f'<script type="text/plain" id="{eid}">{_packed("three", file)}</script>'
                        for eid, file in THREE_MODULES.items())
    app = _script_safe(_static("viewer", "app.js").decode("utf-8"), "app.js")
    boot = _script_safe(_static("viewer", "boot.js").decode("utf-8"), "boot.js")
    licence = _static("three", "LICENSE").decode("utf-8").replace("--", "- -")
    page = "\n".join([
        "<!DOCTYPE html>",
        '<html lang="en">',
        "<head>",
        '<meta charset="utf-8">',
        '<meta name="viewport" content="width=device-width, initial-scale=1">',
        f"<title>{html.escape(title)} - ratmotion 3-D view</title>",
        f"<!-- three.js r{THREE_VERSION.split('.')[1]} (npm three@{THREE_VERSION}), embedded "
        f"below:\n{licence}-->",
        f"<style>{_STYLE}</style>",
        "</head>",
        "<body>",
        '<div id="panel">',
        f"<h1>{html.escape(title)}</h1>",
        '<div id="toggles"></div>',
        '<div class="row"><button id="play" type="button">play</button>'
        '<input id="frame" type="range" min="0" max="0" step="1" value="0" aria-label="motion">'
        '</div>',
        '<div class="row"><span id="time"></span></div>',
        '<p class="note">drag: turn &middot; right-drag: pan &middot; wheel: zoom</p>',
        f'<p class="note">ratmotion &middot; three.js r{THREE_VERSION.split(".")[1]} (MIT)</p>',
        "</div>",
        '<div id="status">loading&hellip;</div>',
        '<script type="application/json" id="ratmotion-data">'
        + json.dumps(data, separators=(",", ":")).replace("</", "<\\/") + "</script>",
        modules,
        f'<script type="text/plain" id="ratmotion-app">{app}</script>',
        f"<script>{boot}</script>",
        "</body>",
        "</html>",
        "",
    ])
    try:
        target.parent.mkdir(parents=True, exist_ok=True)
        target.write_text(page, encoding="utf-8")
    except OSError as error:
        raise InvalidInputError(f"{target}: cannot write ({error.strerror or error})") from None
    return Viewer(target, len(page.encode("utf-8")), tuple(names), len(t), t)
