"""The certified spatial check, one-shot, against a lean python-fcl loop written out here.

The lean loop is what a python-fcl user writes, with every step of its set-up counted: fcl
geometry built from the raw shape data (``fcl.Box`` from extents, ``fcl.BVHModel`` from the
mesh's arrays), one ``fcl.CollisionObject`` each, a ``DynamicAABBTreeCollisionManager``, the
1000 evenly spaced poses of the motion evaluated in one vectorized call, then
``setTransform`` + ``collide`` per pose, stopping at the first hit.  It proves nothing (a
thin obstacle between two samples is missed); the certified check proves its verdict.

The certified side is also counted from raw data: the solids built from the same numbers
(the boxes by one ``solids_from_primitives`` call, the others by ``solid_from_primitive`` /
``solid_from_mesh``), every cache cleared, then
:func:`ratmotion.geometry.certify3d.certify_spatial`.  Beside the in-process time, the
``seconds`` that ``ratmotion check --json`` reports for the same scene written as a scene file
(the command's own figure: the check alone, after loading; the median of three runs).

Scenes: a box flying through free fields of 10, 100, 1000 and 10,000 boxes; a torus ring
(1536 triangles) sliding along a rod; a box hitting a wall within the first 10 % of its
motion.  With ``--omplapp DIR`` (OMPL.app's resources folder), two rows on OMPL.app's
Apartment (37k triangles) imported into a temporary folder: the straight motion from the
problem's start to its goal (colliding) and a short free straight move from the start; there
the certified side starts from the scene file (the scene and its meshes loaded, the solids
built, every cache cleared) and the lean loop from the same mesh files (loaded by trimesh,
placed by the scene's pose fields, BVHs built), both counted.  Run: ``.venv/bin/python
benchmarks/bench_lean_fcl.py [--quick] [--reps N] [--cpu] [--omplapp DIR [--omplapp-only]
[--profile]]``.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
from pathlib import Path
from time import perf_counter, process_time

import fcl
import numpy as np
import trimesh
from scipy.spatial import cKDTree
from scipy.spatial.transform import Rotation

from ratmotion.geometry import certify3d, prepared3d
from ratmotion.geometry.certify3d import certify_spatial
from ratmotion.geometry.solids import solid_from_mesh, solid_from_primitive, solids_from_primitives
from ratmotion.motions.spatial import interpolate_spatial

ROOT = Path(__file__).resolve().parent.parent
#: The clock of the in-process figures: wall time, or the process's CPU time with ``--cpu``
#: (steadier on a loaded machine: time spent waiting for a core is not counted).
_clock = perf_counter


# ---- scenes as raw data: ("box", extents, pose) | ("cylinder", radius, height, pose) |
#      ("mesh", vertices, faces, pose); poses (x, y, z, qx, qy, qz, qw) ----------------------
def box_field(n: int, rng: np.random.Generator) -> tuple:
    span = max(4.0, 2.0 * n ** (1 / 3))
    poses = np.array([[-span, 0, 0, 0, 0, 0, 1], [0, 0.5, 0.3, 0, 0, np.sin(0.2), np.cos(0.2)],
                      [span, 0, 0, 0, 0, np.sin(0.4), np.cos(0.4)]])
    motion = interpolate_spatial(poses).motion
    tree = cKDTree(motion.matrices(np.linspace(0, 1, 2000))[:, 1:, 0])
    obstacles: list = []
    while len(obstacles) < n:
        c = rng.uniform([-span, -span / 2, -span / 2], [span, span / 2, span / 2], (2 * n, 3))
        c = c[tree.query(c)[0] > 1.0][: n - len(obstacles)]
        for ci in c:
            pose = np.r_[ci, Rotation.random(random_state=rng).as_quat()]
            obstacles.append(("box", rng.uniform(0.2, 0.5, 3), pose))
    return poses, ("box", np.array([0.4, 0.3, 0.2]), None), obstacles


def scenes(quick: bool) -> list[tuple]:
    rng = np.random.default_rng(11)
    out = [(f"box among {n} boxes, free", *box_field(n, rng))
           for n in ((10, 100, 1000) if quick else (10, 100, 1000, 10000))]
    torus = trimesh.creation.torus(1.0, 0.25, 48, 16)
    out.append(("ring sliding on a rod, free",
                np.array([[0, 0, -3, 0, 0, 0, 1], [0.05, 0, 0, 0, 0, np.sin(0.3), np.cos(0.3)],
                          [0, 0.05, 3, 0, 0, np.sin(0.6), np.cos(0.6)]]),
                ("mesh", np.asarray(torus.vertices), np.asarray(torus.faces), None),
                [("cylinder", 0.4, 8.0, np.array([0, 0, 0, 0, 0, 0, 1.0]))]))
    out.append(("box hitting a wall at 5 %",
                np.array([[-3, 0, 0, 0, 0, 0, 1], [3, 0, 0, 0, 0, 0, 1.0]]),
                ("box", np.array([0.5, 0.5, 0.5]), None),
                [("box", np.array([0.5, 2, 2]), np.array([-2.2, 0, 0, 0, 0, 0, 1.0]))]))
    return out


# ---- the lean fcl loop ---------------------------------------------------------------------
def _fcl_shape(item: tuple):
    if item[0] == "box":
        return fcl.Box(*map(float, item[1])), item[2]
    if item[0] == "cylinder":
        return fcl.Cylinder(float(item[1]), float(item[2])), item[3]
    bvh = fcl.BVHModel()
    bvh.beginModel(len(item[2]), len(item[1]))
    bvh.addSubModel(item[1], item[2])
    bvh.endModel()
    return bvh, item[3]


def _fcl_tf(pose) -> fcl.Transform:
    if pose is None:
        return fcl.Transform()
    return fcl.Transform(Rotation.from_quat(pose[3:]).as_matrix(), np.asarray(pose[:3], float))


def _lean_loop(poses: np.ndarray, body: tuple, obstacles: list, n: int) -> bool:
    """The loop itself: fcl objects, manager, ``n`` poses, stop at the first hit."""
    motion = interpolate_spatial(poses).motion
    geom, _ = _fcl_shape(body)
    bo = fcl.CollisionObject(geom, fcl.Transform())
    objs = []
    for item in obstacles:
        g, pose = _fcl_shape(item)
        objs.append(fcl.CollisionObject(g, _fcl_tf(pose)))
    manager = fcl.DynamicAABBTreeCollisionManager()
    manager.registerObjects(objs)
    manager.setup()
    M = motion.matrices(np.linspace(*motion.t_range, n))
    R, T = np.ascontiguousarray(M[:, 1:, 1:]), np.ascontiguousarray(M[:, 1:, 0])
    for i in range(n):
        bo.setTransform(fcl.Transform(R[i], T[i]))
        data = fcl.CollisionData()
        manager.collide(bo, data, fcl.defaultCollisionCallback)
        if data.result.is_collision:
            return True
    return False


def lean_fcl(poses: np.ndarray, body: tuple, obstacles: list, n: int = 1000) -> tuple[bool, float]:
    """The lean loop, set-up counted: (hit, seconds)."""
    t0 = _clock()
    hit = _lean_loop(poses, body, obstacles, n)
    return hit, _clock() - t0


# ---- the certified check, one-shot from the same raw data ----------------------------------
def _solid(item: tuple):
    if item[0] == "box":
        return solid_from_primitive("box", extents=item[1], pose=item[2])
    if item[0] == "cylinder":
        return solid_from_primitive("cylinder", radius=item[1], height=item[2], pose=item[3])
    return solid_from_mesh(trimesh.Trimesh(item[1], item[2], process=False), pose=item[3])


def _solids(items: list) -> list:
    """The solids of raw items in their order: the boxes in one ``solids_from_primitives``
    call (the library's constructor of many primitives), the rest one by one."""
    out: list = [None] * len(items)
    boxes = [k for k, item in enumerate(items) if item[0] == "box"]
    if boxes:
        identity = np.array([0, 0, 0, 0, 0, 0, 1.0])
        made = solids_from_primitives("box", extents=np.array([items[k][1] for k in boxes]),
                                      poses=np.array([identity if items[k][2] is None else items[k][2]
                                                      for k in boxes]))
        for k, s in zip(boxes, made):
            out[k] = s
    for k, item in enumerate(items):
        if out[k] is None:
            out[k] = _solid(item)
    return out


def certified(poses: np.ndarray, body: tuple, obstacles: list) -> tuple[str, float, float]:
    """(verdict, seconds from raw data, seconds of ``certify_spatial`` alone on solids built
    beforehand); every cache cleared, so the check prepares its scene and body."""
    certify3d._SCENE_CACHE.clear()
    prepared3d._BODY_CACHE.clear()
    t0 = _clock()
    motion = interpolate_spatial(poses).motion
    solids = _solid(body), _solids(obstacles)
    t1 = _clock()
    cert = certify_spatial(motion, *solids)
    t2 = _clock()
    return cert.verdict, t2 - t0, t2 - t1


# ---- the same scene through `ratmotion check --json` ---------------------------------------
def _toml_shape(item: tuple, folder: Path, k: int) -> str:
    pose = "" if item[-1] is None else f"pose = {[float(v) for v in item[-1]]}\n"
    if item[0] == "box":
        return f"box = {[float(v) for v in item[1]]}\n{pose}"
    if item[0] == "cylinder":
        return f"cylinder = {{ radius = {float(item[1])}, height = {float(item[2])} }}\n{pose}"
    path = folder / f"mesh{k}.stl"
    trimesh.Trimesh(item[1], item[2], process=False).export(path)
    return f'mesh = "{path.name}"\n{pose}'


def command_seconds(poses: np.ndarray, body: tuple, obstacles: list, runs: int = 3) -> tuple[str, float]:
    """``ratmotion check --json`` on the scene as a file: (verdict, the median of its
    ``seconds`` over ``runs`` runs)."""
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        text = ['format = "ratmotion-scene/1"\nspace = "spatial"\n', "[body]\n",
                _toml_shape(body, folder, 0)]
        for k, o in enumerate(obstacles, 1):
            text += ["[[obstacles]]\n", _toml_shape(o, folder, k)]
        text.append(f"[motion]\nposes = {[[float(v) for v in p] for p in poses]}\n")
        scene = folder / "scene.toml"
        scene.write_text("".join(text))
        return file_command_seconds(scene, runs)


def file_command_seconds(scene: Path, runs: int = 3) -> tuple[str, float]:
    """``ratmotion check --json`` on a scene file: (verdict, the median of its ``seconds``
    over ``runs`` runs)."""
    seconds, verdict = [], ""
    for _ in range(runs):
        out = subprocess.run([str(ROOT / ".venv/bin/ratmotion"), "check", str(scene), "--json"],
                             capture_output=True, text=True)
        try:
            data = json.loads(out.stdout)
        except json.JSONDecodeError:
            return f"error: {out.stderr.strip()[:80]}", float("nan")
        verdict = str(data.get("verdict"))
        seconds.append(float(data.get("seconds", float("nan"))))
    return verdict, float(np.median(seconds))


# ---- OMPL.app's Apartment (37k triangles), from its mesh files -----------------------------
#: The free straight motion of the Apartment rows: the problem's start pose moved by this
#: translation (rotation kept); fcl finds no contact at 10^4 evenly spaced poses of it.
APARTMENT_FREE_SHIFT = (0.0, -30.0, 0.0)


def apartment_scenes(root: Path, tmp: Path) -> list[tuple[str, Path]]:
    """OMPL.app's ``3D/Apartment.cfg`` (``root`` = OMPL.app's resources folder) imported by
    :func:`ratmotion.planning.scene.omplapp.import_cfg` into ``tmp``, written twice with a
    ``[motion]``: (name, scene file) of the straight motion from start to goal (colliding)
    and of the start pose moved by :data:`APARTMENT_FREE_SHIFT` (free)."""
    import tomllib
    import warnings

    from ratmotion.planning.scene.omplapp import import_cfg

    imported = tmp / "Apartment.toml"
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        import_cfg(root / "3D" / "Apartment.cfg", imported)
    text = imported.read_text()
    plan = tomllib.loads(text)["plan"]
    start, goal = [float(v) for v in plan["start"]], [float(v) for v in plan["goal"]]
    free = [float(v) for v in np.r_[np.add(start[:3], APARTMENT_FREE_SHIFT), start[3:]]]
    out = []
    for k, (name, poses) in enumerate((("Apartment start to goal", [start, goal]),
                                       ("Apartment 30 along -y, free", [start, free]))):
        path = tmp / f"Apartment_motion{k}.toml"
        path.write_text(f"{text}\n[motion]\nposes = {poses}\n")
        out.append((name, path))
    return out


def _file_items(scene: Path) -> tuple[np.ndarray, tuple, list]:
    """(motion poses, body, obstacles) of a scene file of meshes as raw items: each mesh as
    ``trimesh.load`` reads it, its vertices moved by the scene's ``pose`` field (as
    bench_omplapp3d.py's ``_placed_mesh``)."""
    import tomllib

    doc = tomllib.loads(scene.read_text())

    def item(entry: dict) -> tuple:
        m = trimesh.load(str(scene.parent / entry["mesh"]), force="mesh")
        p = np.asarray(entry.get("pose", [0, 0, 0, 0, 0, 0, 1.0]), float)
        v = Rotation.from_quat(p[3:]).apply(np.asarray(m.vertices, float)) + p[:3]
        return ("mesh", np.ascontiguousarray(v), np.asarray(m.faces, np.int64), None)

    return (np.asarray(doc["motion"]["poses"], float), item(doc["body"]),
            [item(o) for o in doc["obstacles"]])


def lean_fcl_file(scene: Path, n: int = 1000) -> tuple[bool, float]:
    """The lean loop on a scene file of meshes, set-up counted (reading the file, loading and
    placing the meshes, building the BVHs): (hit, seconds)."""
    t0 = _clock()
    hit = _lean_loop(*_file_items(scene), n)
    return hit, _clock() - t0


def certified_file(scene: Path) -> tuple[str, float, float, float, object]:
    """The certified check of a scene file, every cache cleared: (verdict, seconds from the
    file (loading the scene and its meshes, building the solids, the check with its
    preparation), seconds of ``certify_spatial`` alone on the loaded solids (preparation
    counted), seconds of a second ``certify_spatial`` on the prepared scene and body (the
    caches warm), the certificate)."""
    from ratmotion.planning.scene.convert import scene_solids
    from ratmotion.planning.scene.loader import load_scene
    from ratmotion.planning.scene.motion import spatial_scene_motion

    certify3d._SCENE_CACHE.clear()
    prepared3d._BODY_CACHE.clear()
    t0 = _clock()
    sc = load_scene(scene)
    body, obstacles = scene_solids(sc)
    motion, _ = spatial_scene_motion(sc)
    t1 = _clock()
    cert = certify_spatial(motion, body, obstacles, tolerance=sc.check.tolerance)
    t2 = _clock()
    again = certify_spatial(motion, body, obstacles, tolerance=sc.check.tolerance)
    t3 = _clock()
    assert again.verdict == cert.verdict
    return cert.verdict, t2 - t0, t2 - t1, t3 - t2, cert


def profile_file(scene: Path, top: int = 25) -> None:
    """cProfile of :func:`certified_file`'s cold check (file to verdict, caches cleared):
    the ``top`` entries by cumulative and by own time."""
    import cProfile
    import pstats

    from ratmotion.planning.scene.convert import scene_solids
    from ratmotion.planning.scene.loader import load_scene
    from ratmotion.planning.scene.motion import spatial_scene_motion

    def cold() -> str:
        sc = load_scene(scene)
        body, obstacles = scene_solids(sc)
        motion, _ = spatial_scene_motion(sc)
        return certify_spatial(motion, body, obstacles, tolerance=sc.check.tolerance).verdict

    certify3d._SCENE_CACHE.clear()
    prepared3d._BODY_CACHE.clear()
    prof = cProfile.Profile()
    prof.enable()
    verdict = cold()
    prof.disable()
    print(f"\nprofile of {scene.name} (verdict {verdict}), file to verdict, caches cleared")
    st = pstats.Stats(prof)
    st.sort_stats("cumulative").print_stats(top)
    st.sort_stats("tottime").print_stats(top)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="fields up to 1000 boxes, 3 repetitions")
    ap.add_argument("--reps", type=int, default=None, help="interleaved repetitions (default 5)")
    ap.add_argument("--cpu", action="store_true",
                    help="in-process figures in CPU time (the --json column stays the command's wall time)")
    ap.add_argument("--omplapp", type=Path, default=None, metavar="DIR",
                    help="OMPL.app's resources folder: add the two Apartment rows (37k triangles)")
    ap.add_argument("--omplapp-only", action="store_true", help="only the Apartment rows")
    ap.add_argument("--profile", action="store_true",
                    help="with --omplapp: cProfile the colliding Apartment check")
    args = ap.parse_args(argv)
    global _clock
    _clock = process_time if args.cpu else perf_counter
    reps = args.reps or (3 if args.quick else 5)
    print("One-shot certified check vs the lean fcl loop (1000 poses), set-up counted on both "
          f"sides; medians of {reps} interleaved repetitions, {'CPU' if args.cpu else 'wall'} time")
    print("columns: certified verdict; ms from raw data (solids built, counted) and its ratio to the"
          " lean loop; ms of certify_spatial alone on solids built beforehand and its ratio; the"
          " lean loop's answer and ms; `ratmotion check --json` seconds and its ratio")
    print(f"{'scene':32s} {'certified':>10s} {'raw ms':>8s} {'ratio':>6s} {'check ms':>9s} {'ratio':>6s}"
          f" {'lean fcl':>9s} {'ms':>8s} {'--json ms':>10s} {'ratio':>6s}")
    for name, poses, body, obstacles in ([] if args.omplapp_only else scenes(args.quick)):
        c, f = [], []
        for _ in range(reps):
            c.append(certified(poses, body, obstacles))
            f.append(lean_fcl(poses, body, obstacles))
        tc = float(np.median([t for _, t, _ in c]))
        tk = float(np.median([t for _, _, t in c]))
        tf = float(np.median([t for _, t in f]))
        verdict, cmd = command_seconds(poses, body, obstacles)
        print(f"{name:32s} {c[0][0]:>10s} {tc * 1e3:8.1f} {tc / tf:5.2f}x {tk * 1e3:9.1f} {tk / tf:5.2f}x"
              f" {'hit' if f[0][0] else 'free':>9s} {tf * 1e3:8.1f} {cmd * 1e3:10.1f}"
              + ("    n/a" if args.cpu else f" {cmd / tf:5.2f}x")  # (wall time against CPU time: no ratio)
              + ("" if verdict == c[0][0] else f"  (command: {verdict})"))
        sys.stdout.flush()
    if args.omplapp is not None:
        with tempfile.TemporaryDirectory() as tmp:
            _apartment_rows(args, reps, Path(tmp))
    return 0


def _apartment_rows(args, reps: int, tmp: Path) -> None:
    """The Apartment rows (columns as above; the certified side from the scene file) and,
    after each, the warm check (prepared scene and body) and fcl's verdict at 10^4 poses."""
    rows = apartment_scenes(args.omplapp, tmp)
    for name, scene in rows:
        c, f = [], []
        for _ in range(reps):
            c.append(certified_file(scene))
            f.append(lean_fcl_file(scene))
        tc = float(np.median([r[1] for r in c]))
        tk = float(np.median([r[2] for r in c]))
        tw = float(np.median([r[3] for r in c]))
        tf = float(np.median([t for _, t in f]))
        verdict, cmd = file_command_seconds(scene)
        print(f"{name:32s} {c[0][0]:>10s} {tc * 1e3:8.1f} {tc / tf:5.2f}x {tk * 1e3:9.1f} {tk / tf:5.2f}x"
              f" {'hit' if f[0][0] else 'free':>9s} {tf * 1e3:8.1f} {cmd * 1e3:10.1f}"
              + ("    n/a" if args.cpu else f" {cmd / tf:5.2f}x")
              + ("" if verdict == c[0][0] else f"  (command: {verdict})"))
        cert = c[0][4]
        dense = _lean_loop(*_file_items(scene), 10_000)
        print(f"    prepared (caches warm) certify_spatial {tw * 1e3:.1f} ms, {tw / tf:.2f}x;"
              f" fcl at 10^4 poses: {'hit' if dense else 'free'};"
              f" certificate t_free {getattr(cert, 't_free', None)}, t_hit {getattr(cert, 't_hit', None)}")
        sys.stdout.flush()
    if args.profile:
        profile_file(rows[0][1])


if __name__ == "__main__":
    raise SystemExit(main())
