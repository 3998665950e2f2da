"""Spatial pictures in seconds: the spatial_hollow sweep picture and meshes of 10^6 triangles.

Part 1, ``ratmotion sweep scenes/spatial_hollow.toml --png`` as a user runs it (a fresh
process, start-up included), and in process the sweep alone and its picture alone
(:func:`ratmotion.cli.spatial_output.draw_scene_sweep`: obstacles, 7 body positions and the
34,724-triangle outer bound in four views), with the picture of the scene's check (the
collision with the plate: bodies at t_free and t_hit, the contact witness).  Before this
benchmark the picture took 397 s wall for 11.9 s of computing (the silhouette of every view
was a shapely union of the projected triangles: 330, 62 and 43 s); ``--old`` times that union
for the swept mesh's top view beside the new drawing (it takes minutes).

Part 2, a synthetic scene: an obstacle of 10^6 triangles (a wavy torus, a 1000 x 500 grid of
quads) and a swept volume of 1,310,720 (an icosphere of 8 subdivisions), with 7 body
positions, drawn with :func:`ratmotion.pictures.spatial.draw_spatial_sweep`; the
simplification for drawing (:func:`ratmotion.pictures.mesh_views.simplify_for_drawing`) is
timed on its own too.

Target: every picture within 10 s (the picture alone; part 1's command also sweeps).  Best and
median of ``--repeat`` runs (the machine may be shared; its load average is printed).

Run: ``.venv/bin/python benchmarks/bench_pictures.py [--repeat R] [--old]``.
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path
from time import perf_counter

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
HOLLOW = ROOT / "scenes" / "spatial_hollow.toml"
TARGET = 10.0

__all__ = ["main", "wavy_torus"]


def _times(label: str, runs: list[float], target: float | None = TARGET) -> None:
    best, med = min(runs), statistics.median(runs)
    verdict = "" if target is None else ("  (target < %.0f s: %s)" % (target, "met" if best < target else "MISSED"))
    print(f"  {label:<52} best {best:7.2f} s  median {med:7.2f} s{verdict}", flush=True)


def wavy_torus(n_major: int = 1000, n_minor: int = 500, R: float = 2.0, r: float = 0.6):
    """A closed torus of ``2 n_major n_minor`` triangles whose tube radius waves."""
    u = np.linspace(0, 2 * np.pi, n_major, endpoint=False)
    v = np.linspace(0, 2 * np.pi, n_minor, endpoint=False)
    U, V = np.meshgrid(u, v, indexing="ij")
    rr = r * (1 + 0.15 * np.sin(7 * U) * np.cos(3 * V))
    verts = np.stack([(R + rr * np.cos(V)) * np.cos(U), (R + rr * np.cos(V)) * np.sin(U),
                      rr * np.sin(V)], axis=-1).reshape(-1, 3)
    i, j = np.meshgrid(np.arange(n_major), np.arange(n_minor), indexing="ij")
    a = i * n_minor + j
    b = ((i + 1) % n_major) * n_minor + j
    c = ((i + 1) % n_major) * n_minor + (j + 1) % n_minor
    d = i * n_minor + (j + 1) % n_minor
    faces = np.concatenate([np.stack([a, b, c], -1).reshape(-1, 3), np.stack([a, c, d], -1).reshape(-1, 3)])
    return verts, faces


def part1(repeat: int, old: bool) -> None:
    from ratmotion.cli.spatial_output import draw_scene_sweep
    from ratmotion.pictures.task_pictures import draw_check
    from ratmotion.planning.scene.convert import scene_solids
    from ratmotion.planning.scene.loader import load_scene
    from ratmotion.planning.tasks.results import check_scene, sweep_scene

    print("part 1: spatial_hollow (34,724-triangle swept mesh)")
    with tempfile.TemporaryDirectory() as tmp:
        cmd, sweeps, pics, checks = [], [], [], []
        scene = load_scene(HOLLOW)
        _, obstacles = scene_solids(scene)
        sweep = None
        for _ in range(repeat):
            t0 = perf_counter()
            r = subprocess.run([sys.executable, "-m", "ratmotion.cli", "sweep", str(HOLLOW), "--png",
                                os.path.join(tmp, "cmd.png")], capture_output=True, text=True)
            cmd.append(perf_counter() - t0)
            assert r.returncode in (0, 3), r.stderr
            t0 = perf_counter()
            sweep = sweep_scene(scene)
            sweeps.append(perf_counter() - t0)
            t0 = perf_counter()
            draw_scene_sweep([os.path.join(tmp, "sweep.png")], scene, sweep.motion, sweep.body,
                             obstacles, sweep.result)
            pics.append(perf_counter() - t0)
            check = check_scene(scene)
            t0 = perf_counter()
            draw_check([os.path.join(tmp, "check.png")], scene, check)
            checks.append(perf_counter() - t0)
        _times("ratmotion sweep spatial_hollow.toml --png (command)", cmd, None)
        _times("  of which the sweep (in process)", sweeps, None)
        _times("the sweep picture alone (4 views)", pics)
        _times("the check picture (collision with the plate)", checks)
        print(f"  swept mesh: {len(sweep.result.upper_mesh.faces):,} triangles")
        if old:
            import shapely

            tri = np.asarray(sweep.result.upper_mesh.triangles)[:, :, :2]
            t0 = perf_counter()
            shapely.union_all(shapely.polygons(tri))
            print(f"  previous method, shapely.union_all of the top view's triangles: "
                  f"{perf_counter() - t0:.1f} s")


def part2(repeat: int) -> None:
    import trimesh

    from ratmotion.pictures.mesh_views import simplify_for_drawing
    from ratmotion.pictures.spatial import draw_spatial_sweep, placed_meshes
    from ratmotion.motions.spatial import pose_to_matrix

    print("part 2: synthetic meshes of 10^6 triangles")
    verts, faces = wavy_torus()
    ball = trimesh.creation.icosphere(subdivisions=8, radius=0.9)
    ball.apply_translation([2.0, 0.0, 0.4])
    body = trimesh.creation.box(extents=[0.5, 0.3, 0.2])
    poses = np.c_[np.linspace(1.0, 3.0, 7), np.zeros(7), np.full(7, 0.4), np.zeros((7, 3)), np.ones(7)]
    positions = placed_meshes(body, pose_to_matrix(poses))
    print(f"  obstacle: {len(faces):,} triangles, swept: {len(ball.faces):,} triangles")
    simp, pics = [], []
    with tempfile.TemporaryDirectory() as tmp:
        for _ in range(repeat):
            t0 = perf_counter()
            v2, f2 = simplify_for_drawing(verts, faces, 40000)
            simp.append(perf_counter() - t0)
            t0 = perf_counter()
            draw_spatial_sweep([os.path.join(tmp, "big.png")], obstacles=[(verts, faces)],
                               positions=positions, swept=ball, title="10^6 triangles",
                               progress=True)
            pics.append(perf_counter() - t0)
    _times("simplify 10^6 -> <= 40,000 triangles", simp, None)
    print(f"    kept {len(f2):,} triangles")
    _times("the picture (4 views, 2.3 x 10^6 triangles given)", pics)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--old", action="store_true", help="also time the previous silhouette union")
    args = ap.parse_args(argv)
    print(f"load average {os.getloadavg()[0]:.2f} on {os.cpu_count()} cores")
    part1(args.repeat, args.old)
    part2(args.repeat)
    return 0


if __name__ == "__main__":
    sys.exit(main())
