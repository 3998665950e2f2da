"""Write the small meshes used by the spatial scenes into ``scenes/meshes/``.

Every mesh is generated here (no third-party meshes): run
``python scenes/make_meshes.py`` (idempotent; the files are small and deterministic).

- ``ring.stl``: a torus ring (major radius 0.5, minor 0.12), a non-convex body;
- ``bracket.obj``: an L-shaped bracket (union of two boxes), a non-convex body;
- ``hollow_box.stl``: a closed box with a cubic cavity (outer 4, wall 0.3), a hollow obstacle;
- ``rock.stl``: a convex polyhedron (hull of 24 fixed points), a convex mesh obstacle.
"""

from __future__ import annotations

from pathlib import Path

import manifold3d
import numpy as np
import trimesh

HERE = Path(__file__).resolve().parent / "meshes"


def _from_manifold(m: manifold3d.Manifold) -> trimesh.Trimesh:
    mm = m.to_mesh64()
    return trimesh.Trimesh(np.asarray(mm.vert_properties)[:, :3], np.asarray(mm.tri_verts))


def ring() -> trimesh.Trimesh:
    return trimesh.creation.torus(0.5, 0.12, major_sections=24, minor_sections=10)


def bracket() -> trimesh.Trimesh:
    a = manifold3d.Manifold.cube([0.8, 0.2, 0.2])
    b = manifold3d.Manifold.cube([0.2, 0.8, 0.2])
    return _from_manifold((a + b).translate([-0.4, -0.4, -0.1]))


def hollow_box(outer: float = 4.0, wall: float = 0.3) -> trimesh.Trimesh:
    o = trimesh.creation.box(extents=[outer] * 3)
    i = trimesh.creation.box(extents=[outer - 2 * wall] * 3)
    i.invert()
    return trimesh.util.concatenate([o, i])


def rock() -> trimesh.Trimesh:
    rng = np.random.default_rng(20261213)
    d = rng.normal(size=(24, 3))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    return trimesh.convex.convex_hull(d * rng.uniform(0.3, 0.45, (24, 1)))


def main() -> None:
    HERE.mkdir(parents=True, exist_ok=True)
    for name, mesh in (("ring.stl", ring()), ("bracket.obj", bracket()),
                       ("hollow_box.stl", hollow_box()), ("rock.stl", rock())):
        assert mesh.is_watertight, name
        mesh.export(HERE / name)
        print(f"{HERE / name}: {len(mesh.faces)} triangles, volume {mesh.volume:.6g}")


if __name__ == "__main__":
    main()
