"""Scene section parsers: workspace bounds, shapes, poses, motion, check and plan.

Each parser reads one part of a scene document (``[workspace]``, ``body`` and
``[[obstacles]]`` shapes, ``[motion]``, ``[check]``, ``[plan]``) with the field readers of
:mod:`ratmotion.planning.scene.fields`, reports every problem to the validation context and
returns the section's value object (see :mod:`ratmotion.planning.scene.types`), or None.
Referenced files are checked here too: mesh files by a cheap content sniff, motion files by
parsing them.

These are private helpers of :func:`ratmotion.planning.scene.loader.parse_scene`.

See Also
--------
ratmotion.planning.scene.loader : parse_scene, which calls these in document order.
"""

from __future__ import annotations

import dataclasses
import json
import os
import re
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import shapely

from ratmotion._fields import _MISSING, _Ctx, _DuplicateKey, _check_keys, _describe, _json_object
from ratmotion.errors import RatmotionError
from ratmotion.planning.scene.fields import _boolean, _integer, _real, _rows, _string, _table, _vector
from ratmotion.planning.scene.types import (
    _CHECK_KEYS,
    _EXPECT,
    _IDENTITY_POSE,
    _LAMBDA_RULES,
    _MOTION_KEYS,
    _PLAN_KEYS,
    _POSE_DIM,
    _SCHEMES,
    _WORKSPACE_KEYS,
    COORD_LIMIT,
    LENGTH_MIN,
    MESH_FORMATS,
    PLANAR_SHAPES,
    QUATERNION_TOL,
    SPATIAL_SHAPES,
    CheckSection,
    MotionSection,
    PlanSection,
    Shape,
)

# private helpers of parse_scene (exported to scene)
__all__ = [
    "_file_path",
    "_sniff_mesh",
    "_bounds",
    "_ring",
    "_planar_shape",
    "_check_polygons",
    "_quaternion_pose",
    "_pose",
    "_poses",
    "_same_pose",
    "_repeats",
    "_spatial_shape",
    "_shape",
    "_motion",
    "_motion_options",
    "_closes",
    "_check_motion_file",
    "_check",
    "_plan",
]


# --------------------------------------------------------------------------------------------
# sections


def _file_path(ctx: _Ctx, value: Any, where: str) -> Path | None:
    """A path relative to the scene's folder that names an existing, readable regular file."""
    text = _string(ctx, value, where)
    if text is None:
        return None
    if not text.strip() or "\x00" in text:
        ctx.add(where, "expected a file path, got an empty or invalid string")
        return None
    path = Path(os.path.abspath(ctx.base / Path(text).expanduser()))
    try:
        if not path.exists():
            ctx.add(where, f"file {text!r} does not exist (looked for {path})")
            return None
        if not path.is_file():
            ctx.add(where, f"{text!r} is not a regular file ({path})")
            return None
        with path.open("rb") as stream:
            stream.read(1)
    except OSError as error:
        ctx.add(where, f"cannot read {text!r}: {error.strerror or error}")
        return None
    return path


def _sniff_mesh(path: Path) -> str | None:
    """A reason why ``path`` cannot be a mesh of its extension's format, or None.

    A cheap content check (magic numbers, sizes), not a parse: the geometry layer loads it.
    """
    ext = path.suffix.lower().lstrip(".")
    if ext not in MESH_FORMATS:
        return (f"unsupported mesh format {path.suffix or '(no extension)'!r} "
                f"(expected one of {', '.join('.' + e for e in MESH_FORMATS)})")
    size = path.stat().st_size
    if size == 0:
        return "mesh file is empty"
    with path.open("rb") as stream:
        head = stream.read(4096)
    if ext == "stl":
        if size >= 84:
            n = int.from_bytes(head[80:84], "little")
            if size == 84 + 50 * n and n > 0:
                return None
        if head.lstrip().lower().startswith(b"solid") and b"facet" in head.lower():
            return None
        return "not a valid STL file (neither ASCII 'solid ... facet' nor a binary STL size)"
    if ext == "glb":
        return None if head.startswith(b"glTF") else "not a valid GLB file (no 'glTF' magic)"
    if ext == "ply":
        return None if head.startswith(b"ply") else "not a valid PLY file (no 'ply' header)"
    try:
        text = head.decode("utf-8")
    except UnicodeDecodeError:
        if len(head) == 4096:  # a multi-byte character may be cut at the end
            try:
                text = head[:-4].decode("utf-8")
            except UnicodeDecodeError:
                return f"not a valid {ext.upper()} file (not text)"
        else:
            return f"not a valid {ext.upper()} file (not text)"
    stripped = text.lstrip()
    if ext == "off":
        ok = re.match(r"[A-Z]*OFF", stripped) is not None
    elif ext == "obj":
        ok = re.search(r"(?m)^\s*v\s+\S+\s+\S+\s+\S+", text) is not None
    elif ext == "gltf":
        ok = stripped.startswith("{")
    else:  # dae
        ok = stripped.startswith("<")
    return None if ok else f"not a valid {ext.upper()} file"


def _bounds(ctx: _Ctx, data: Mapping, d: int) -> np.ndarray | None:
    ws = data.get("workspace", _MISSING)
    if ws is _MISSING:
        return None
    ws = _table(ctx, ws, "workspace")
    if ws is None:
        return None
    hinted = _check_keys(ctx, ws, "workspace", _WORKSPACE_KEYS)
    if "bounds" not in ws:
        if "bounds" not in hinted:
            ctx.add("workspace.bounds", "missing")
        return None
    value = ws["bounds"]
    if not isinstance(value, list | tuple) or len(value) != 2:
        ctx.add("workspace.bounds", f"expected [[min {d} numbers], [max {d} numbers]], "
                                    f"got {_describe(value)}"
                + (f" of length {len(value)}" if isinstance(value, list | tuple) else ""))
        return None
    b = _rows(ctx, value, "workspace.bounds", d, "corners")
    if b is None:
        return None
    if np.any(b[0] >= b[1]):
        axis = int(np.argmax(b[0] >= b[1]))
        ctx.add("workspace.bounds", f"min must be < max on every axis "
                                    f"(axis {axis}: {b[0, axis]:g} >= {b[1, axis]:g})")
        return None
    return b


def _ring(ctx: _Ctx, value: Any, where: str) -> np.ndarray | None:
    pts = _rows(ctx, value, where, 2, "points")
    if pts is None:
        return None
    if len(pts) > 1 and np.array_equal(pts[0], pts[-1]):
        pts = pts[:-1]
    if len(pts) < 3:
        ctx.add(where, f"a polygon ring needs at least 3 distinct points, got {len(pts)}")
        return None
    return pts


def _planar_shape(ctx: _Ctx, table: Mapping, where: str) -> Shape | None:
    hinted = _check_keys(ctx, table, where,
                         ("polygon", "polygons", "holes", "circle") + SPATIAL_SHAPES + ("pose",))
    for key in SPATIAL_SHAPES + ("pose",):
        if key in table:
            ctx.add(f"{where}.{key}", "not a planar shape key (space is 'planar'; planar "
                                      "shapes: polygon with optional holes, or circle)")
    given = [k for k in PLANAR_SHAPES if k in table]
    if len(given) != 1:
        if not any(k in table for k in SPATIAL_SHAPES) and not (
                given == [] and hinted & set(PLANAR_SHAPES)):
            keys = "polygon, polygons, circle" if "polygons" in given else "polygon, circle"
            ctx.add(where, f"give exactly one of {keys}"
                           + (f" (got {' and '.join(given)})" if given else ""))
        return None
    if given[0] == "polygons":
        return _polygons_shape(ctx, table, where)
    if given[0] == "circle":
        if "holes" in table:
            ctx.add(f"{where}.holes", "only a polygon may have holes")
        circle = _table(ctx, table["circle"], f"{where}.circle")
        if circle is None:
            return None
        hinted = _check_keys(ctx, circle, f"{where}.circle", ("center", "radius"))
        center = radius = None
        for key in ("center", "radius"):
            if key not in circle and key not in hinted:
                ctx.add(f"{where}.circle.{key}", "missing")
        if "center" in circle:
            center = _vector(ctx, circle["center"], f"{where}.circle.center", 2)
        if "radius" in circle:
            radius = _real(ctx, circle["radius"], f"{where}.circle.radius", lo=0.0,
                           lo_open=True)
            if radius is not None and radius < LENGTH_MIN:
                ctx.add(f"{where}.circle.radius", f"{radius:g} is below the smallest "
                                                  f"admissible size {LENGTH_MIN:g}")
                radius = None
        if center is None or radius is None:
            return None
        if np.abs(center).max() + radius > COORD_LIMIT:
            ctx.add(f"{where}.circle", f"extends beyond the coordinate limit {COORD_LIMIT:g}")
            return None
        return Shape("circle", center=center, radius=radius)
    shell = _ring(ctx, table["polygon"], f"{where}.polygon")
    holes = _rings(ctx, table, "holes", where)
    if shell is None or holes is None:
        return None
    return Shape("polygon", polygon=shell, holes=tuple(holes))


def _rings(ctx: _Ctx, table: Mapping, key: str, where: str) -> list[np.ndarray] | None:
    """The rings of ``table[key]`` (an array of rings; none when the key is absent), or None
    after reporting a bad one."""
    if key not in table:
        return []
    value = table[key]
    if not isinstance(value, list | tuple):
        ctx.add(f"{where}.{key}", f"expected an array of rings, got {_describe(value)}")
        return None
    rings, ok = [], True
    for i, ring in enumerate(value):
        r = _ring(ctx, ring, f"{where}.{key}[{i}]")
        ok &= r is not None
        if r is not None:
            rings.append(r)
    return rings if ok else None


def _polygons_shape(ctx: _Ctx, table: Mapping, where: str) -> Shape | None:
    """``polygons = [ring, ...]`` (with optional ``holes``, each inside one of them): a body
    of several polygons, one rigid body.  Only the body takes it (obstacles are separate
    ``[[obstacles]]`` tables)."""
    if where != "body":
        ctx.add(f"{where}.polygons", "only the body may be several polygons (give each "
                                     "obstacle polygon its own [[obstacles]] table)")
        return None
    if not isinstance(table["polygons"], list | tuple) or not table["polygons"]:
        ctx.add(f"{where}.polygons", "expected a non-empty array of rings [[[x, y], ...], ...], "
                                     f"got {_describe(table['polygons'])}")
        return None
    shells = _rings(ctx, table, "polygons", where)
    holes = _rings(ctx, table, "holes", where)
    if shells is None or holes is None:
        return None
    return Shape("polygon", polygon=shells[0], holes=tuple(holes), parts=tuple(shells))


def _check_polygons(ctx: _Ctx, shapes: list[tuple[str, Shape]]) -> None:
    """Shapely validity and the minimum area for all polygons at once (vectorized)."""
    polys = [(w, s) for w, s in shapes if s.kind == "polygon"]
    if not polys:
        return
    geoms = np.array([s.to_shapely() for _, s in polys], dtype=object)
    valid = shapely.is_valid(geoms)
    areas = shapely.area(geoms)
    key = ["polygons" if s.parts else "polygon" for _, s in polys]
    for i in np.flatnonzero(~valid):
        what = "invalid polygons (they must not overlap; holes inside them)" if polys[i][1].parts \
            else "invalid polygon"
        ctx.add(f"{polys[i][0]}.{key[i]}", f"{what}: {shapely.is_valid_reason(geoms[i])}")
    for i in np.flatnonzero(valid & (areas < LENGTH_MIN ** 2)):
        ctx.add(f"{polys[i][0]}.{key[i]}", f"polygon area {areas[i]:g} is too small "
                                           f"(at least {LENGTH_MIN ** 2:g})")
    for i in np.flatnonzero(valid & (areas >= LENGTH_MIN ** 2)):  # and so has every part
        for j, g in enumerate(getattr(geoms[i], "geoms", ())):
            if g.area < LENGTH_MIN ** 2:
                ctx.add(f"{polys[i][0]}.polygons[{j}]", f"polygon area {g.area:g} is too "
                                                        f"small (at least {LENGTH_MIN ** 2:g})")


def _quaternion_pose(ctx: _Ctx, pose: np.ndarray, where: str) -> np.ndarray | None:
    """Check (and normalize within QUATERNION_TOL) the quaternion part of a 7-vector pose."""
    q = pose[3:]
    norm = float(np.linalg.norm(q))
    if norm == 0.0:
        ctx.add(where, "zero quaternion [qx, qy, qz, qw] (expected a unit quaternion)")
        return None
    if abs(norm - 1.0) > QUATERNION_TOL:
        ctx.add(where, f"not a unit quaternion (norm {norm:.9g}; expected 1 within "
                       f"{QUATERNION_TOL:g})")
        return None
    if norm != 1.0:
        normalized = q / norm
        if not np.array_equal(normalized, q):
            ctx.warn(where, f"quaternion normalized (norm was {norm:.17g})")
        pose = np.concatenate([pose[:3], normalized])
    return pose


def _pose(ctx: _Ctx, value: Any, where: str, space: str) -> np.ndarray | None:
    n = _POSE_DIM[space]
    what = "numbers [x, y, phi]" if n == 3 else "numbers [x, y, z, qx, qy, qz, qw]"
    p = _vector(ctx, value, where, n, what)
    if p is not None and n == 7:
        p = _quaternion_pose(ctx, p, where)
    return p


def _poses(ctx: _Ctx, value: Any, where: str, space: str, min_rows: int) -> np.ndarray | None:
    n = _POSE_DIM[space]
    item = "numbers [x, y, phi]" if n == 3 else "numbers [x, y, z, qx, qy, qz, qw]"
    return _rows(ctx, value, where, n, "poses", min_rows, item=item, noun="poses",
                 row=lambda c, v, w: _pose(c, v, w, space))


def _same_pose(a: np.ndarray, b: np.ndarray) -> bool:
    if len(a) == 3:
        return bool(np.array_equal(a, b))
    return bool(np.array_equal(a[:3], b[:3]) and abs(abs(float(a[3:] @ b[3:])) - 1.0) <= 1e-15)


def _repeats(ctx: _Ctx, poses: np.ndarray, names: Sequence[str]) -> bool:
    """Report consecutive equal poses (and an entirely stationary sequence); True if any."""
    same = [i for i in range(1, len(poses)) if _same_pose(poses[i - 1], poses[i])]
    if not same:
        return False
    if len(same) == len(poses) - 1:
        ctx.add(names[0].split("[")[0], "all poses are equal (a zero-length motion)")
    else:
        for i in same:
            ctx.add(names[i], f"repeats the previous pose {names[i - 1]} (consecutive poses "
                              "must differ)")
    return True


def _spatial_shape(ctx: _Ctx, table: Mapping, where: str) -> Shape | None:
    hinted = _check_keys(ctx, table, where,
                         SPATIAL_SHAPES + ("pose", "solid") + PLANAR_SHAPES + ("holes",))
    for key in PLANAR_SHAPES + ("holes",):
        if key in table:
            ctx.add(f"{where}.{key}", "not a spatial shape key (space is 'spatial'; spatial "
                                      "shapes: mesh, box, sphere, cylinder, capsule)")
    pose = np.array(_IDENTITY_POSE)
    if "pose" in table:
        pose = _pose(ctx, table["pose"], f"{where}.pose", "spatial")
    given = [k for k in SPATIAL_SHAPES if k in table]
    if len(given) != 1:
        if not any(k in table for k in PLANAR_SHAPES + ("holes",)) and not (
                given == [] and hinted & set(SPATIAL_SHAPES)):
            ctx.add(where, "give exactly one of mesh, box, sphere, cylinder, capsule"
                           + (f" (got {' and '.join(given)})" if given else ""))
        return None
    kind = given[0]
    value = table[kind]
    here = f"{where}.{kind}"
    shape = None
    solid = None  # a mesh's semantics: solid (inside counts) or surface; None: by closedness
    if "solid" in table:
        solid = _boolean(ctx, table["solid"], f"{where}.solid")
        if kind != "mesh":
            ctx.add(f"{where}.solid", f"only a mesh takes solid (a {kind} is always a solid)")

    def size(v: Any, w: str) -> float | None:
        x = _real(ctx, v, w, lo=0.0, lo_open=True)
        if x is not None and x < LENGTH_MIN:
            ctx.add(w, f"{x:g} is below the smallest admissible size {LENGTH_MIN:g}")
            return None
        return x

    if kind == "mesh":
        path = _file_path(ctx, value, here)
        if path is not None:
            reason = _sniff_mesh(path)
            if reason is not None:
                ctx.add(here, f"{value!r}: {reason}")
            else:
                shape = Shape("mesh", mesh_path=path, solid=solid)
    elif kind == "box":
        b = _vector(ctx, value, here, 3, "side lengths [lx, ly, lz]")
        if b is not None:
            small = b < LENGTH_MIN
            if small.any():
                i = int(np.argmax(small))
                ctx.add(f"{here}[{i}]", f"side length must be >= {LENGTH_MIN:g}, got {b[i]:g}")
            else:
                shape = Shape("box", box=b)
    elif kind == "sphere":
        r = size(value, here)
        if r is not None:
            shape = Shape("sphere", radius=r)
    else:  # cylinder, capsule
        t = _table(ctx, value, here)
        if t is not None:
            hinted = _check_keys(ctx, t, here, ("radius", "height"))
            r = h = None
            for key in ("radius", "height"):
                if key not in t and key not in hinted:
                    ctx.add(f"{here}.{key}", "missing")
            if "radius" in t:
                r = size(t["radius"], f"{here}.radius")
            if "height" in t:
                h = size(t["height"], f"{here}.height")
            if r is not None and h is not None:
                shape = Shape(kind, radius=r, height=h)
    if shape is None or pose is None:
        return None
    return dataclasses.replace(shape, pose=pose)


def _shape(ctx: _Ctx, value: Any, where: str, space: str) -> Shape | None:
    table = _table(ctx, value, where)
    if table is None:
        return None
    return _SHAPE_READERS[space](ctx, table, where)


#: The shape reader of each ``space``.
_SHAPE_READERS = {"planar": _planar_shape, "spatial": _spatial_shape}
#: The ``[motion] scheme`` values of each ``space`` (spatial scenes: the C2 quaternion scheme).
_MOTION_SCHEMES = {"planar": _SCHEMES, "spatial": ("auto",)}


def _motion(ctx: _Ctx, data: Mapping, space: str) -> MotionSection | None:
    if "motion" not in data:
        return None
    m = _table(ctx, data["motion"], "motion")
    if m is None:
        return None
    hinted = _check_keys(ctx, m, "motion", _MOTION_KEYS)
    has_poses, has_file = "poses" in m, "file" in m
    if has_poses == has_file and not (not has_poses and hinted & {"poses", "file"}):
        ctx.add("motion", "give exactly one of poses, file"
                          + (" (got both)" if has_poses else " (got neither)"))
    scheme = "auto"
    if "scheme" in m:
        scheme = _string(ctx, m["scheme"], "motion.scheme", _SCHEMES)
        allowed = _MOTION_SCHEMES[space]
        if scheme is not None and scheme not in allowed:
            ctx.add("motion.scheme", f"{space} scenes take scheme "
                                     f"{' or '.join(map(repr, allowed))} only, got {scheme!r}")
            scheme = None
        if has_file and not has_poses:
            ctx.add("motion.scheme", "only with poses (a motion file is not interpolated)")
    if "times" in m and has_file and not has_poses:
        ctx.add("motion.times", "only with poses (a motion file carries its own knots)")
    closed, lambda_rule, options_ok = _motion_options(ctx, m, space, scheme, has_poses, has_file)
    poses = times = path = None
    ok = has_poses != has_file and scheme is not None and options_ok
    if has_poses:
        poses = _poses(ctx, m["poses"], "motion.poses", space, 2)
        if poses is not None and _repeats(
                ctx, poses, [f"motion.poses[{i}]" for i in range(len(poses))]):
            poses = None
        ok &= poses is not None
        if poses is not None and closed and space == "planar":
            ok &= _closes(ctx, poses)
        if "times" in m:
            value = m["times"]
            if not isinstance(value, list | tuple):
                ctx.add("motion.times", f"expected an array of numbers, got {_describe(value)}")
                ok = False
            else:
                n = len(value) if poses is None else len(poses)
                times = _vector(ctx, value, "motion.times", n, "times (one per pose)")
                if times is not None and np.any(np.diff(times) <= 0):
                    i = int(np.argmax(np.diff(times) <= 0)) + 1
                    ctx.add(f"motion.times[{i}]", f"times must be strictly increasing "
                                                  f"({times[i - 1]:g} then {times[i]:g})")
                    times = None
                ok &= times is not None
    if has_file and not has_poses:
        path = _file_path(ctx, m["file"], "motion.file")
        if path is not None:
            _check_motion_file(ctx, path, space)
        ok &= path is not None
    if not ok:
        return None
    return MotionSection(poses=poses, times=times, scheme=scheme, file=path, closed=closed,
                         lambda_rule=lambda_rule)


def _motion_options(ctx: _Ctx, m: Mapping, space: str, scheme: str | None, has_poses: bool,
                    has_file: bool) -> tuple[bool, str | None, bool]:
    """``[motion] closed`` and ``lambda_rule``: ``(closed, lambda_rule, ok)``.  Both need
    poses, a planar scene and the quartic scheme (``scheme = "quartic"`` or ``"auto"``)."""
    closed, rule, ok = False, None, True
    file_only = has_file and not has_poses
    if "closed" in m:
        value = _boolean(ctx, m["closed"], "motion.closed")
        ok &= value is not None
        closed = bool(value)
        if value and file_only:
            ctx.add("motion.closed", "only with poses (a motion file is not interpolated)")
            ok = False
        elif value and space != "planar":
            ctx.add("motion.closed", f"{space} scenes have no closed scheme (the C2 quaternion "
                                     "scheme interpolates open sequences only)")
            ok = False
        elif value and scheme == "classical":
            ctx.add("motion.closed", "the classical scheme interpolates open sequences only; "
                                     "use scheme 'quartic' or 'auto' for a closed motion")
            ok = False
    if "lambda_rule" in m:
        rule = _string(ctx, m["lambda_rule"], "motion.lambda_rule", _LAMBDA_RULES)
        ok &= rule is not None
        if rule is not None and file_only:
            ctx.add("motion.lambda_rule", "only with poses (a motion file is not interpolated)")
            ok = False
        elif rule is not None and space != "planar":
            ctx.add("motion.lambda_rule", f"only for the planar quartic scheme ({space} scene)")
            ok = False
        elif rule is not None and scheme == "classical":
            ctx.add("motion.lambda_rule", "only for the quartic scheme (scheme is 'classical')")
            ok = False
    return closed, rule, ok


def _closes(ctx: _Ctx, poses: np.ndarray) -> bool:
    """A closed planar sequence ends at its first pose: x and y equal, the angle plus 2 pi k
    (within 1e-9 relative, as :func:`ratmotion.motions.quartic.validate_closed_positions`)."""
    n = len(poses) - 1
    if n < 2:
        ctx.add("motion.poses", f"a closed motion needs at least 3 poses (the last repeats the "
                                f"first), got {n + 1}")
        return False
    scale = 1.0 + float(np.abs(poses[:, :2]).max())
    turns = (poses[n, 2] - poses[0, 2]) / (2.0 * np.pi)
    if (np.abs(poses[n, :2] - poses[0, :2]).max() > 1e-9 * scale
            or abs(turns - round(turns)) > 1e-9 * (1.0 + abs(turns))):
        close = [float(poses[0, 0]), float(poses[0, 1]),
                 float(poses[0, 2] + 2.0 * np.pi * round(turns))]
        ctx.add(f"motion.poses[{n}]", "a closed motion ends at its first pose (x, y equal, phi "
                                      f"plus 2 pi k), got {poses[n].tolist()}; nearest closing "
                                      f"pose {close}")
        return False
    return True


def _check_motion_file(ctx: _Ctx, path: Path, space: str) -> None:
    """Parse the motion JSON file so that a garbage motion file is reported at load time."""
    try:
        raw = path.read_bytes()
        doc = json.loads(raw.decode("utf-8"), object_pairs_hook=_json_object)
    except UnicodeDecodeError:
        ctx.add("motion.file", f"{path.name}: not UTF-8 text (expected a motion JSON file)")
        return
    except _DuplicateKey as dup:
        ctx.add("motion.file", f"{path.name}: invalid JSON: duplicate key {dup.key!r}")
        return
    except json.JSONDecodeError as error:
        ctx.add("motion.file", f"{path.name}: invalid JSON: {error.msg} "
                               f"(at line {error.lineno}, column {error.colno})")
        return
    except (OSError, RecursionError, ValueError) as error:
        ctx.add("motion.file", f"{path.name}: cannot read: {error}")
        return
    if not isinstance(doc, dict):
        ctx.add("motion.file", f"{path.name}: expected a JSON object (a motion), "
                               f"got {_describe(doc)}")
        return
    file_space = doc.get("space", "planar")
    fits = {"planar": ("planar",), "spatial": ("spatial", "spherical")}[space]
    if isinstance(file_space, str) and file_space in ("planar", "spherical", "spatial") \
            and file_space not in fits:
        ctx.add("motion.file", f"{path.name}: a {file_space!r} motion does not fit a "
                               f"{space!r} scene")
        return
    from ratmotion.motions.motion_json import motion_from_json

    try:
        motion_from_json(doc, source=path.name)
    except RatmotionError as error:
        for line in error.problems:
            ctx.add("motion.file", line)
    except (TypeError, KeyError, IndexError, AttributeError) as error:
        ctx.add("motion.file", f"{path.name}: not a valid motion JSON document ({error})")


def _check(ctx: _Ctx, data: Mapping) -> CheckSection:
    if "check" not in data:
        return CheckSection()
    c = _table(ctx, data["check"], "check")
    if c is None:
        return CheckSection()
    _check_keys(ctx, c, "check", _CHECK_KEYS)
    tol = 1e-3
    if "tolerance" in c:
        tol = _real(ctx, c["tolerance"], "check.tolerance", lo=0.0, lo_open=True, hi=1.0,
                    hi_open=True)
        if tol is not None and tol < 1e-12:
            ctx.add("check.tolerance", f"{tol:g} is below the smallest admissible 1e-12")
        tol = 1e-3 if tol is None else tol
    expect = None
    if "expect" in c:
        expect = _string(ctx, c["expect"], "check.expect", _EXPECT)
    return CheckSection(tolerance=tol, expect=expect)


#: Interpolation schemes of the keyframe search (``[plan] scheme``).
_PLAN_SCHEMES = ("best", "classical", "auto", "quartic")
#: The ``[plan] scheme`` values of each ``space`` (spatial: one C2 scheme, which "best" takes).
_PLAN_SCHEMES_OF = {"planar": _PLAN_SCHEMES, "spatial": ("best", "classical")}
#: Limits of the time scaling (``[plan]`` keys; :data:`ratmotion.planning.planner.timing.LIMIT_KEYS`).
#: Time parametrizations of a planned motion (``[plan] timing``).
_TIMINGS = ("uniform", "optimal")
_LIMIT_KEYS = ("max_speed", "max_acceleration", "max_angular_speed", "max_angular_acceleration")


def _plan(ctx: _Ctx, data: Mapping, space: str, bounds: np.ndarray | None
          ) -> PlanSection | None:
    if "plan" not in data:
        return None
    p = _table(ctx, data["plan"], "plan")
    if p is None:
        return None
    before = len(ctx.problems)
    hinted = _check_keys(ctx, p, "plan", _PLAN_KEYS)
    values: dict[str, Any] = {}
    for key in ("start", "goal"):
        if key not in p:
            if key not in hinted:
                ctx.add(f"plan.{key}", "missing")
        else:
            values[key] = _pose(ctx, p[key], f"plan.{key}", space)
    d = _POSE_DIM[space]
    via = np.zeros((0, d))
    if "via" in p:
        via = _poses(ctx, p["via"], "plan.via", space, 0)
    values["via"] = via
    if "planner" in p:
        name = _string(ctx, p["planner"], "plan.planner")
        if name is not None and not re.fullmatch(r"[A-Za-z][A-Za-z0-9_]*", name):
            ctx.add("plan.planner", f"{name!r} is not an OMPL planner name")
        values["planner"] = name
    if "time_limit" in p:
        values["time_limit"] = _real(ctx, p["time_limit"], "plan.time_limit", lo=0.0,
                                     lo_open=True, hi=1e6)
    if "seed" in p:
        values["seed"] = _integer(ctx, p["seed"], "plan.seed", lo=0, hi=2 ** 32 - 1)
    if "planner_iterations" in p:
        values["planner_iterations"] = _integer(ctx, p["planner_iterations"],
                                                "plan.planner_iterations", lo=1)
    if "range" in p:
        values["range"] = _real(ctx, p["range"], "plan.range", lo=0.0, lo_open=True)
    if "simplify" in p:
        values["simplify"] = _boolean(ctx, p["simplify"], "plan.simplify")
    if "margin" in p:
        values["margin"] = _real(ctx, p["margin"], "plan.margin", lo=0.0)
    if "max_keyframes" in p:
        values["max_keyframes"] = _integer(ctx, p["max_keyframes"], "plan.max_keyframes", lo=2)
    if "max_iterations" in p:
        values["max_iterations"] = _integer(ctx, p["max_iterations"], "plan.max_iterations",
                                            lo=0)
    if "scheme" in p:
        values["scheme"] = _string(ctx, p["scheme"], "plan.scheme", _PLAN_SCHEMES)
        allowed = _PLAN_SCHEMES_OF[space]
        if values["scheme"] is not None and values["scheme"] not in allowed:
            quoted = " or ".join(f'"{name}"' for name in allowed)
            ctx.add("plan.scheme", f"{space} scenes take {quoted} only")
    for key in _LIMIT_KEYS:
        if key in p:
            values[key] = _real(ctx, p[key], f"plan.{key}", lo=0.0, lo_open=True)
    if "timing" in p:
        values["timing"] = _string(ctx, p["timing"], "plan.timing", _TIMINGS)
    if len(ctx.problems) > before:
        return None
    # the sequence start, via..., goal: in bounds and without consecutive repeats
    seq = np.vstack([values["start"][None], via, values["goal"][None]])
    names = ["plan.start"] + [f"plan.via[{i}]" for i in range(len(via))] + ["plan.goal"]
    if bounds is not None:
        dim = bounds.shape[1]
        pos = seq[:, :dim]
        outside = np.any((pos < bounds[0]) | (pos > bounds[1]), axis=1)
        for i in np.flatnonzero(outside):
            coords = ", ".join(f"{c:g}" for c in pos[i])
            ctx.add(names[i], f"position ({coords}) outside workspace.bounds")
    same = [i for i in range(1, len(seq)) if _same_pose(seq[i - 1], seq[i])]
    for i in same:
        ctx.add(names[i], f"equals the previous pose {names[i - 1]}")
    if len(ctx.problems) > before:
        return None
    return PlanSection(**values)
