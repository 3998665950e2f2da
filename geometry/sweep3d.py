"""Two-sided bounds on the volume swept by a moving solid (Wagner 1995, Remark 3 and Figure 3,
carried to 3-D).

*Outer bound*: on every Bezier piece with positive weights each convex part ``P`` of the body
stays in the hull of its control positions ``E_j P / w_j`` (affine maps preserve hulls), so
the union of these hulls over the pieces of a refinement contains the swept volume; uniform
de Casteljau refinement makes it converge to the volume swept by the parts.  A convex body is
its own part (circumscribing polytopes for spheres, cylinders and capsules).  A non-convex
watertight body sweeps ``sweep(surface) + body(t_start)`` (a point covered later but not at
the start crosses the surface in between), so its parts are groups of surface triangles (the
surface hierarchy cut deeper at each level) and the start position joins the union.

*Inner bound*: the union of the body's *inscribed* mesh at many parameter values (each position
lies in the swept volume).

Both unions are watertight manifold3d meshes computed in float64 (``Mesh64``; trimesh's
boolean path casts to float32).  :func:`write_mesh` writes them to STL, GLB, OBJ or PLY.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from time import perf_counter
from typing import Any

import manifold3d
import numpy as np
import trimesh
from numpy.typing import NDArray

from ratmotion.geometry.certify3d import control_points3d
from ratmotion.geometry.hulls import evaluate_segments, split_pieces
from ratmotion.geometry.solids import Solid, as_solid, body_parts
from ratmotion.motions.errors import InvalidInputError
from ratmotion.motions.tolerances import require_in_range

__all__ = [
    "SweptVolume",
    "swept_volume",
    "sweep_bezier3d",
    "sweep_parts",
    "inner_mesh",
    "write_mesh",
    "manifold_from_mesh",
    "mesh_from_manifold",
]


@dataclass(frozen=True, eq=False)
class SweptVolume:
    """Two-sided bound on a swept volume.

    Attributes
    ----------
    lower, upper : float
        Volumes of the inner and outer bound (``lower <= swept volume <= upper``).
    gap : float
        ``(upper - lower) / upper`` (0 when both vanish).
    lower_mesh, upper_mesh : trimesh.Trimesh
        The two unions, watertight.
    converged : bool
        Whether ``gap <= rel_gap`` was reached before the refinement limit.
    level : int
        Bisection level of the final outer bound (pieces per Bezier segment: 2**level).
    hulls : int
        Hulls in the final outer union.
    samples : int
        Body positions in the final inner union.
    seconds : float
    """

    lower: float
    upper: float
    gap: float
    lower_mesh: trimesh.Trimesh
    upper_mesh: trimesh.Trimesh
    converged: bool
    level: int
    hulls: int
    samples: int
    seconds: float

    #: What the bounds measure (the planar sweep reports "area").
    measure = "volume"


def manifold_from_mesh(vertices: NDArray, faces: NDArray) -> manifold3d.Manifold:
    """A float64 manifold3d solid from a watertight triangle mesh."""
    return manifold3d.Manifold(manifold3d.Mesh64(
        vert_properties=np.ascontiguousarray(vertices, dtype=np.float64),
        tri_verts=np.ascontiguousarray(faces, dtype=np.uint64)))


def mesh_from_manifold(m: manifold3d.Manifold) -> trimesh.Trimesh:
    """The triangle mesh of a manifold3d solid (float64)."""
    mm = m.to_mesh64()
    v = np.asarray(mm.vert_properties, dtype=float)[:, :3]
    f = np.asarray(mm.tri_verts, dtype=np.int64).reshape(-1, 3)
    return trimesh.Trimesh(v, f, process=False)


def _circumscribed_sphere(radius: float, subdivisions: int) -> NDArray:
    ico = trimesh.creation.icosphere(subdivisions=subdivisions, radius=1.0)
    inr = np.min(np.einsum("ij,ij->i", ico.face_normals, ico.triangles[:, 0]))
    return np.asarray(ico.vertices) * (radius / inr) * (1 + 1e-12)


def sweep_parts(body: Solid, resolution: int = 3) -> list[NDArray[np.float64]]:
    """Convex vertex sets whose hulls cover the body's volume, with finer circumscribing
    polytopes than the certified check uses (``resolution``: icosphere subdivisions of sphere
    covers; cylinders get ``16 * 2**resolution // 2`` sections)."""
    kind, p = body.kind, body.params
    m = body.pose
    place = lambda x: x @ m[1:, 1:].T + m[1:, 0]  # noqa: E731
    if kind == "sphere":
        return [place(_circumscribed_sphere(p["radius"], resolution))]
    if kind == "capsule":
        s = _circumscribed_sphere(p["radius"], resolution)
        h = p["height"] / 2
        return [place(np.vstack([s + [0, 0, h], s - [0, 0, h]]))]
    if kind == "cylinder":
        n = 8 * 2**resolution
        a = 2 * np.pi * np.arange(n) / n
        rc = p["radius"] / np.cos(np.pi / n) * (1 + 1e-12)
        ring = np.c_[rc * np.cos(a), rc * np.sin(a)]
        h = p["height"] / 2
        return [place(np.vstack([np.c_[ring, np.full(n, -h)], np.c_[ring, np.full(n, h)]]))]
    return [np.asarray(body.core, float)]


def _surface_cut(tree, depth: int) -> list[NDArray[np.float64]]:
    """Vertex sets of the surface hierarchy's nodes at ``depth`` (and shallower leaves)."""
    out, stack = [], [0]
    while stack:
        i = stack.pop()
        l, r = tree.children[i]
        if l < 0 or tree.depth[i] >= depth:
            out.append(tree.vertices[i])
        else:
            stack.extend([int(l), int(r)])
    return out


def inner_mesh(body: Solid, resolution: int = 3) -> trimesh.Trimesh:
    """A mesh inscribed in the body (vertices on its surface), finer for round primitives."""
    kind, p = body.kind, body.params
    if kind == "sphere":
        mesh = trimesh.creation.icosphere(subdivisions=resolution, radius=p["radius"])
    elif kind == "capsule":
        ico = np.asarray(trimesh.creation.icosphere(subdivisions=resolution, radius=p["radius"]).vertices)
        h = p["height"] / 2
        mesh = trimesh.convex.convex_hull(np.vstack([ico + [0, 0, h], ico - [0, 0, h]]))
    elif kind == "cylinder":
        mesh = trimesh.creation.cylinder(radius=p["radius"], height=p["height"],
                                         sections=8 * 2**resolution)
    else:
        return body.mesh
    t = np.eye(4)
    t[:3, :3] = body.pose[1:, 1:]
    t[:3, 3] = body.pose[1:, 0]
    mesh.apply_transform(t)
    return mesh


def _union(ms: list[manifold3d.Manifold]) -> manifold3d.Manifold:
    ms = [m for m in ms if not m.is_empty()]
    if not ms:
        return manifold3d.Manifold()
    return manifold3d.Manifold.batch_boolean(ms, manifold3d.OpType.Add)


def sweep_bezier3d(
    breaks: NDArray,
    control: NDArray,
    body: Solid,
    *,
    rel_gap: float = 0.01,
    max_level: int = 5,
    max_hulls: int = 3000,
    samples_per_piece: int = 2,
    resolution: int = 3,
    progress: bool | None = None,
) -> SweptVolume:
    """Swept-volume bounds of the motion given by Bezier segments (functional core).

    Parameters
    ----------
    breaks : (s+1,) array
    control : (s, k+1, 4, 4) array
        Weight-first Bezier control matrices, all weights > 0.
    body : Solid
        Must be watertight (a volume).
    rel_gap : float
        Stop once ``(upper - lower) / upper <= rel_gap``, in (0, 1).
    max_level : int
        Largest bisection level of the outer bound.
    max_hulls : int
        Stop before a level would need more hulls than this.
    samples_per_piece : int
        Inner-bound positions per outer piece (at least 1).
    resolution : int
        Fineness of the circumscribing/inscribed meshes of round primitives.
    progress : bool, optional
        Show a progress bar (tqdm on stderr, one step per refinement level, with the gap
        reached); default: when stderr is a terminal.
    """
    start = perf_counter()
    if not (np.isfinite(rel_gap) and 0 < rel_gap < 1):
        raise InvalidInputError(f"rel_gap: must satisfy 0 < rel_gap < 1, got {rel_gap!r}")
    body = as_solid(body)
    if not body.watertight:
        raise InvalidInputError("body: mesh is not watertight, so the swept volume is undefined")
    br = np.asarray(breaks, dtype=float)
    C = np.asarray(control, dtype=float)
    if C.ndim != 4 or C.shape[2:] != (4, 4) or br.shape != (C.shape[0] + 1,):
        raise InvalidInputError(f"control: expected shape (s, k+1, 4, 4) with breaks (s+1,), "
                                f"got {C.shape}, {br.shape}")
    if not np.all(C[:, :, 0, 0] > 0):
        raise InvalidInputError("control: all weights must be > 0 (use motion.with_positive_weights())")
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        big = float((np.abs(C).max(axis=(2, 3)) / C[:, :, 0, 0]).max())
    require_in_range(big)
    convex = body.convex
    tree = None if convex else body_parts(body)
    inner = inner_mesh(body, resolution)
    iv, iff = np.asarray(inner.vertices, float), np.asarray(inner.faces)
    ta, tb = float(br[0]), float(br[-1])

    ctrl = C
    level = 0
    result = None
    lower_m = None
    bar = _progress(max_level + 1, progress)
    while True:
        n = len(ctrl)
        # outer: hull of every (piece, part); a non-convex body sweeps its surface (groups of
        # triangles, finer with the level) plus its start position: a point swept by the
        # body but not in it at the start crosses its surface (continuity)
        parts = sweep_parts(body, resolution) if convex else _surface_cut(tree, 3 + level)
        m_max = max(len(p) for p in parts)
        V = np.array([np.vstack([p, np.repeat(p[:1], m_max - len(p), axis=0)]) for p in parts])
        P = control_points3d(np.repeat(ctrl, len(parts), axis=0), np.tile(V, (n, 1, 1)))
        hulls = [manifold3d.Manifold.hull_points(x) for x in P]
        if not convex:
            M0 = evaluate_segments(br, C, np.array([ta]))[0]
            hulls.append(manifold_from_mesh(iv @ M0[1:, 1:].T + M0[1:, 0], iff))
        upper_m = _union(hulls)
        # inner: the body at samples_per_piece * n + 1 evenly spaced times; the times of the
        # previous level are every other one of these, so only the new ones are added
        ns = max(1, samples_per_piece) * n + 1
        ts = np.linspace(ta, tb, ns)
        new = ts if lower_m is None else ts[1::2]
        Ms = evaluate_segments(br, C, new)
        placed = np.einsum("tij,vj->tvi", Ms[:, 1:, 1:], iv) + Ms[:, None, 1:, 0]
        add = [manifold_from_mesh(x, iff) for x in placed]
        lower_m = _union(add if lower_m is None else [lower_m] + add)
        up, lo = float(upper_m.volume()), float(lower_m.volume())
        if not lo <= up * (1 + 1e-9) + 1e-300:  # a bracket that does not hold is no answer
            raise InvalidInputError(
                f"sweep: the outer bound ({up:.6g}) fell below the inner one ({lo:.6g}): the "
                "hulls are degenerate at this scale (no valid bracket)")
        gap = (up - lo) / up if up > 0 else 0.0
        result = (lo, up, gap, lower_m, upper_m, level, len(P), ns)
        if gap <= rel_gap:
            converged = True
            break
        if level >= max_level or 2 * len(P) > max_hulls:
            converged = False
            break
        if bar is not None:
            bar.set_postfix_str(f"gap {gap:.4f}")
            bar.update(1)
        L, R = split_pieces(ctrl, 0.5)
        ctrl = np.stack([L, R], axis=1).reshape((2 * n,) + ctrl.shape[1:])
        level += 1
    if bar is not None:
        bar.close()
    lo, up, gap, lower_m, upper_m, level, hulls, ns = result
    return SweptVolume(lo, up, gap, mesh_from_manifold(lower_m), mesh_from_manifold(upper_m),
                       converged, level, hulls, ns, perf_counter() - start)


def _progress(total: int, progress: bool | None):
    """A tqdm bar on stderr (when it is a terminal, or when asked), else None."""
    import sys

    if progress is None:
        progress = sys.stderr.isatty()
    if not progress:
        return None
    from tqdm import tqdm

    return tqdm(total=total, desc="swept volume", unit="level", leave=False, file=sys.stderr)


def swept_volume(motion: Any, body: Solid, *, rel_gap: float = 0.01, max_level: int = 5,
                 max_hulls: int = 3000, samples_per_piece: int = 2,
                 resolution: int = 3, progress: bool | None = None) -> SweptVolume:
    """Two-sided bound on the volume swept by ``body`` under a spatial motion.

    ``motion``: a ``SpatialMotion``/``SphericalMotion`` (made equal with positive weights and
    split into Bezier segments first) or a ``(breaks, control)`` pair.  See
    :func:`sweep_bezier3d` for the options.
    """
    if isinstance(motion, tuple):
        breaks, ctrl = motion
    else:
        breaks, ctrl = motion.with_positive_weights().bezier_segments()
    return sweep_bezier3d(breaks, ctrl, body, rel_gap=rel_gap, max_level=max_level,
                          max_hulls=max_hulls, samples_per_piece=samples_per_piece,
                          resolution=resolution, progress=progress)


def write_mesh(mesh: trimesh.Trimesh, path: str | Path) -> None:
    """Write a mesh; the format follows the suffix (``.stl``, ``.glb``, ``.obj``, ``.ply``)."""
    p = Path(path)
    suffix = p.suffix.lower().lstrip(".")
    if suffix not in ("stl", "glb", "obj", "ply"):
        raise InvalidInputError(f"{p}: unsupported mesh format {p.suffix!r} (use .stl, .glb, .obj or .ply)")
    p.parent.mkdir(parents=True, exist_ok=True)
    mesh.export(str(p), file_type=suffix)

