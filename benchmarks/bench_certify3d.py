"""Certified spatial check vs python-fcl's continuous collision and 1000-pose discrete checking.

Side by side, in process, on the same motions and scenes:

- ``certified``: :func:`ratmotion.geometry.certify3d.certify_spatial` (tolerance 1e-3);
- ``ccd naive``: ``fcl.continuousCollide`` with NAIVE + TRANS (FCL's default 10 samples) on
  each of 10 steps between 11 poses of the motion (TRANS ignores the rotation of a step);
- ``ccd ca-screw``: CONSERVATIVE_ADVANCEMENT + SCREW on the same steps, shape obstacles only
  (CA against meshes segfaults in python-fcl 0.7, see shared/notes/fcl.md; steps without
  rotation are skipped: SCREW is wrong for pure translations);
- ``discrete 1000``: ``fcl.collide`` of the body at 1000 evenly spaced poses against a
  DynamicAABBTree manager of the obstacles (plain fcl: meshes are triangle soups).

Ground truth: 20,000 evenly spaced poses tested exactly (fcl plus containment,
:class:`ratmotion.geometry.exact_scene.ExactScene`), plus the certified witness when there is one
(re-verified at t_hit).  A *miss* is a method answering "no collision" on a colliding motion; a
*false alarm* the reverse.  Run: ``.venv/bin/python benchmarks/bench_certify3d.py [--quick]``.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from time import perf_counter

import fcl
import numpy as np
import trimesh
from scipy.spatial.transform import Rotation

from ratmotion.geometry.certify3d import certify_spatial
from ratmotion.geometry.exact_scene import ExactScene
from ratmotion.geometry.fcl_objects import fcl_geometry, fcl_transform
from ratmotion.geometry.solids import solid_from_mesh, solid_from_primitive
from ratmotion.motions.spatial import interpolate_spatial

ROOT = Path(__file__).resolve().parent.parent


def _objects(body, obstacles):
    g, body_pose = fcl_geometry(body)
    bo = fcl.CollisionObject(g, fcl.Transform())
    objs, poses = [], []
    for s in obstacles:
        og, pose = fcl_geometry(s)
        objs.append(fcl.CollisionObject(og, fcl_transform(pose)))
        poses.append(pose)
    _objects.poses = poses
    return bo, body_pose, objs


def discrete(motion, body, obstacles, n=1000):
    """n evenly spaced poses against a DynamicAABBTree manager, timing the queries only (the
    manager is built first, untimed): ``(hit, seconds)``."""
    return fcl_sampling(motion, body, obstacles, n, manager=prepared_fcl(body, obstacles))


def ccd(motion, body, obstacles, solver, steps=10):
    bo, bp, objs = _objects(body, obstacles)
    t0 = perf_counter()
    Ms = motion.matrices(np.linspace(*motion.t_range, steps + 1)) @ bp
    if solver == "naive":
        req = fcl.ContinuousCollisionRequest(num_max_iterations=10, toc_err=0.1,
                                             ccd_motion_type=fcl.CCDMotionType.CCDM_TRANS,
                                             ccd_solver_type=fcl.CCDSolverType.CCDC_NAIVE)
    else:
        req = fcl.ContinuousCollisionRequest(ccd_motion_type=fcl.CCDMotionType.CCDM_SCREW,
                                             ccd_solver_type=fcl.CCDSolverType.CCDC_CONSERVATIVE_ADVANCEMENT)
    hit = False
    for i in range(steps):
        rot = np.linalg.norm(Ms[i + 1][1:, 1:] - Ms[i][1:, 1:]) > 1e-9
        for s, o, pose in zip(obstacles, objs, _objects.poses):
            if solver == "ca" and (s.kind == "mesh" and not s.convex or body.kind == "mesh"
                                   and not body.convex or not rot):
                continue  # segfaults (CA vs BVH) or wrong (SCREW without rotation)
            bo.setTransform(fcl_transform(Ms[i]))
            res = fcl.ContinuousCollisionResult()
            fcl.continuousCollide(bo, fcl_transform(Ms[i + 1]), o, fcl_transform(pose), req, res)
            if res.is_collide:
                hit = True
                break
        if hit:
            break
    return hit, perf_counter() - t0


def truth(motion, body, obstacles, cert, n=20000):
    sc = ExactScene(body, obstacles)
    Ms = motion.matrices(np.linspace(*motion.t_range, n))
    for M in Ms:
        if sc.hits(M):
            return True
    if cert.verdict == "collision":
        return bool(sc.hits(motion.matrices(np.array([cert.t_hit]))[0]))
    return False


def scenes(quick: bool):
    rng = np.random.default_rng(7)
    out = []
    from ratmotion.planning.scene.convert import scene_solids
    from ratmotion.planning.scene.motion import scene_motion
    from ratmotion.planning.scene.loader import load_scene

    for f in sorted((ROOT / "scenes").glob("spatial_*.toml")):
        sc = load_scene(f)
        body, obstacles = scene_solids(sc)
        out.append((f.stem, scene_motion(sc)[0], body, obstacles))
    # free space: a box flies between 30 (50) scattered spheres and boxes kept off its path
    for k in range(2 if quick else 5):
        poses = np.c_[rng.uniform(-3, 3, (4, 3)), Rotation.random(4, random_state=rng).as_quat()]
        motion = interpolate_spatial(poses).motion
        path = motion.matrices(np.linspace(0, 1, 400))[:, 1:, 0]
        obstacles = []
        while len(obstacles) < (30 if quick else 50):
            c = rng.uniform(-4, 4, 3)
            if np.min(np.linalg.norm(path - c, axis=1)) < 0.9:
                continue
            pose = np.r_[c, Rotation.random(random_state=rng).as_quat()]
            obstacles.append(solid_from_primitive("sphere", radius=0.3, pose=pose) if rng.uniform() < 0.5
                             else solid_from_primitive("box", extents=rng.uniform(0.2, 0.5, 3), pose=pose))
        out.append((f"free-{k}", motion, solid_from_primitive("box", extents=[0.4, 0.3, 0.2]), obstacles))
    # near contact / thin plates / meshes: random obstacles on the path
    for k in range(3 if quick else 10):
        poses = np.c_[rng.uniform(-2, 2, (3, 3)), Rotation.random(3, random_state=rng).as_quat()]
        motion = interpolate_spatial(poses).motion
        path = motion.matrices(np.linspace(0, 1, 9))[:, 1:, 0]
        obstacles = []
        for _ in range(4):
            c = path[rng.integers(len(path))] + rng.uniform(-0.5, 0.5, 3)
            pose = np.r_[c, Rotation.random(random_state=rng).as_quat()]
            kind = rng.choice(["plate", "sphere", "torus"])
            if kind == "plate":
                obstacles.append(solid_from_primitive("box", extents=[0.003, 1.2, 1.2], pose=pose))
            elif kind == "sphere":
                obstacles.append(solid_from_primitive("sphere", radius=0.15, pose=pose))
            else:
                obstacles.append(solid_from_mesh(trimesh.creation.torus(0.6, 0.15, 16, 8), pose=pose))
        out.append((f"cluttered-{k}", motion, solid_from_primitive("box", extents=[0.1, 0.1, 0.02]),
                    obstacles))
    return out


# ---- part 2: speed against fcl sampling, set-up counted -------------------------------------
def fcl_sampling(motion, body, obstacles, n=1000, manager=None):
    """1000 evenly spaced poses against a DynamicAABBTree manager: one-shot (objects and
    manager built here, counted) or prepared (``manager = (body object, body pose, manager)``
    built once outside).  Returns (hit, seconds)."""
    t0 = perf_counter()
    bo, bp, man = prepared_fcl(body, obstacles) if manager is None else manager

    def collides(M):
        bo.setTransform(fcl_transform(M))
        d = fcl.CollisionData()
        man.collide(bo, d, fcl.defaultCollisionCallback)
        return d.result.is_collision

    return _first_sampled_hit(motion, bp, n, collides), perf_counter() - t0


def _first_sampled_hit(motion, body_pose, n, collides):
    """Whether ``collides(M)`` holds at one of n evenly spaced placements (stops at the first)."""
    return any(collides(M) for M in motion.matrices(np.linspace(*motion.t_range, n)) @ body_pose)


def prepared_fcl(body, obstacles):
    bo, bp, objs = _objects(body, obstacles)
    man = fcl.DynamicAABBTreeCollisionManager()
    man.registerObjects(objs)
    man.setup()
    return bo, bp, man


# ---- coal (the successor of hpp-fcl), compared when installed (`make bench` installs it) --
try:
    import coal
except ImportError:  # pragma: no cover - optional
    coal = None


def coal_geometry(s):
    """The solid as coal geometry (as :func:`fcl_geometry`: primitives at their pose, convex
    meshes their hull, other meshes a BVH triangle soup) and its placement."""
    p = s.params
    if s.kind == "box":
        return coal.Box(*np.asarray(p["extents"], float)), s.pose
    if s.kind == "sphere":
        return coal.Sphere(p["radius"]), s.pose
    if s.kind == "cylinder":
        return coal.Cylinder(p["radius"], p["height"]), s.pose
    if s.kind == "capsule":
        return coal.Capsule(p["radius"], p["height"]), s.pose
    if s.convex:
        pts = coal.StdVec_Vec3s()
        for x in np.asarray(s.core, float):
            pts.append(x)
        return coal.Convex.convexHull(pts, False, ""), np.eye(4)
    bvh = coal.BVHModelOBBRSS()
    bvh.beginModel(len(s.mesh.faces), len(s.mesh.vertices))
    bvh.addVertices(np.asarray(s.mesh.vertices, float))
    bvh.addTriangles(np.asarray(s.mesh.faces, dtype=np.int64))
    bvh.endModel()
    return bvh, np.eye(4)


def _coal_tf(m):
    return coal.Transform3s(np.ascontiguousarray(m[1:, 1:]), np.ascontiguousarray(m[1:, 0]))


def prepared_coal(body, obstacles):
    g, bp = coal_geometry(body)
    bo = coal.CollisionObject(g, coal.Transform3s(np.eye(3), np.zeros(3)))
    man = coal.DynamicAABBTreeCollisionManager()
    for s in obstacles:
        og, pose = coal_geometry(s)
        o = coal.CollisionObject(og, _coal_tf(pose))
        o.computeAABB()
        man.registerObject(o)
    man.setup()
    return bo, bp, man


def coal_sampling(motion, body, obstacles, n=1000, manager=None):
    """:func:`fcl_sampling` with coal: 1000 poses against its DynamicAABBTree manager,
    one-shot or prepared.  Returns (hit, seconds)."""
    t0 = perf_counter()
    bo, bp, man = prepared_coal(body, obstacles) if manager is None else manager

    def collides(M):
        bo.setTransform(_coal_tf(M))
        bo.computeAABB()
        cb = coal.CollisionCallBackDefault()
        man.collide(bo, cb)
        return cb.data.result.isCollision()

    return _first_sampled_hit(motion, bp, n, collides), perf_counter() - t0


def box_field(n, rng):
    """A box flying along a gentle curve through a field of n boxes kept off its path."""
    span = max(4.0, 2.0 * n ** (1 / 3))
    poses = np.array([[-span, 0, 0, 0, 0, 0, 1], [0, 0.5, 0.3, 0, 0, np.sin(0.2), np.cos(0.2)],
                      [span, 0, 0, 0, 0, np.sin(0.4), np.cos(0.4)]])
    motion = interpolate_spatial(poses).motion
    path = motion.matrices(np.linspace(0, 1, 2000))[:, 1:, 0]
    from scipy.spatial import cKDTree

    tree = cKDTree(path)
    obstacles = []
    while len(obstacles) < n:
        c = rng.uniform([-span, -span / 2, -span / 2], [span, span / 2, span / 2], (2 * n, 3))
        d, _ = tree.query(c)
        c = c[d > 1.0][: n - len(obstacles)]
        for ci in c:
            pose = np.r_[ci, Rotation.random(random_state=rng).as_quat()]
            obstacles.append(solid_from_primitive("box", extents=rng.uniform(0.2, 0.5, 3), pose=pose))
    return motion, solid_from_primitive("box", extents=[0.4, 0.3, 0.2]), obstacles


def speed_scenes(quick: bool):
    rng = np.random.default_rng(11)
    out = []
    for n in ((10, 100, 1000) if quick else (10, 100, 1000, 10000)):
        out.append((f"box among {n} boxes", "free", *box_field(n, rng)))
    ring = solid_from_mesh(trimesh.creation.torus(1.0, 0.25, 48, 16))  # 1536 triangles
    rod = solid_from_primitive("cylinder", radius=0.4, height=8.0, pose=[0, 0, 0, 0, 0, 0, 1])
    slide = interpolate_spatial(np.array([[0, 0, -3, 0, 0, 0, 1], [0.05, 0, 0, 0, 0, np.sin(0.3), np.cos(0.3)],
                                          [0, 0.05, 3, 0, 0, np.sin(0.6), np.cos(0.6)]])).motion
    out.append(("ring sliding on a rod", "free", slide, ring, [rod]))
    hit = interpolate_spatial(np.array([[-3, 0, 0, 0, 0, 0, 1], [3, 0, 0, 0, 0, 0, 1]])).motion
    out.append(("box hitting a box", "collision", hit, solid_from_primitive("box", extents=[0.5, 0.5, 0.5]),
                [solid_from_primitive("box", extents=[0.5, 2, 2], pose=[1.0, 0, 0, 0, 0, 0, 1])]))
    plate = interpolate_spatial(np.array([[-5, 0, 0, 0, 0, 0, 1], [5.0, 0, 0, 0, 0, 0, 1]])).motion
    for k, x in enumerate((0.0013, 0.0047, 0.0081)):  # between the 1000 samples (step 0.01)
        out.append((f"1 mm plate between samples {k}", "collision", plate,
                    solid_from_primitive("box", extents=[0.0005, 0.3, 0.3]),
                    [solid_from_primitive("box", extents=[0.001, 2, 2], pose=[x, 0, 0, 0, 0, 0, 1])]))
    return out


def _median_time(f, reps):
    ts, res = [], None
    for _ in range(reps):
        res, t = f()
        ts.append(t)
    return res, float(np.median(ts))


def part_speed(quick: bool) -> None:
    from ratmotion.geometry import certify3d

    reps = 3 if quick else 5
    print("Part 2: speed, set-up counted on both sides; medians of interleaved repetitions")
    print(f"{'scene':30s} {'truth':9s} {'certified 1-shot':>22s} {'fcl 1000 1-shot':>18s} {'ratio':>6s} "
          f"{'certified prep.':>18s} {'fcl prep.':>12s} {'ratio':>6s}"
          + (f" {'coal 1-shot':>18s} {'ratio':>6s} {'coal prep.':>12s} {'ratio':>6s}" if coal else ""))
    from ratmotion.geometry import prepared3d

    prepare = prepared3d.prepare_scene3d
    for name, truth_v, motion, body, obstacles in speed_scenes(quick):
        def one_shot():
            certify3d._SCENE_CACHE.clear()  # nothing prepared: a one-shot check prepares all
            prepared3d._BODY_CACHE.clear()
            t0 = perf_counter()
            c = certify_spatial(motion, body, obstacles)
            return c.verdict, perf_counter() - t0

        prep = prepare(obstacles)  # prepared once, like the fcl manager below
        pbody = prepared3d.prepare_body3d(body)
        pf = prepared_fcl(body, obstacles)

        def prepared():
            t0 = perf_counter()
            c = certify_spatial(motion, pbody, prep)
            return c.verdict, perf_counter() - t0

        pc = prepared_coal(body, obstacles) if coal else None
        res = {k: [] for k in ("c1", "f1", "cp", "fp") + (("k1", "kp") if coal else ())}
        for _ in range(reps):  # interleaved
            res["c1"].append(one_shot())
            res["f1"].append(fcl_sampling(motion, body, obstacles))
            res["cp"].append(prepared())
            res["fp"].append(fcl_sampling(motion, body, obstacles, manager=pf))
            if coal:
                res["k1"].append(coal_sampling(motion, body, obstacles))
                res["kp"].append(coal_sampling(motion, body, obstacles, manager=pc))
        med = {k: float(np.median([t for _, t in v])) for k, v in res.items()}
        v1 = res["c1"][0][0]
        f1 = "hit" if res["f1"][0][0] else "free"
        line = (f"{name:30s} {truth_v:9s} {v1:>10s} {med['c1'] * 1e3:8.1f} ms {f1:>5s} {med['f1'] * 1e3:8.1f} ms "
                f"{med['c1'] / med['f1']:5.2f}x {med['cp'] * 1e3:15.1f} ms {med['fp'] * 1e3:9.1f} ms "
                f"{med['cp'] / med['fp']:5.2f}x")
        if coal:
            k1 = "hit" if res["k1"][0][0] else "free"
            line += (f" {k1:>5s} {med['k1'] * 1e3:9.1f} ms {med['c1'] / med['k1']:5.2f}x {med['kp'] * 1e3:9.1f} ms "
                     f"{med['cp'] / med['kp']:5.2f}x")
        print(line)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="fewer scenes")
    ap.add_argument("--part", type=int, choices=(1, 2), default=None,
                    help="1: misses and false alarms against fcl's methods; 2: speed (default both)")
    args = ap.parse_args(argv)
    if args.part in (None, 2):
        part_speed(args.quick)
        if args.part == 2:
            return 0
        print()
    rows = []
    for name, motion, body, obstacles in scenes(args.quick):
        t0 = perf_counter()
        cert = certify_spatial(motion, body, obstacles)
        t_cert = perf_counter() - t0
        true = truth(motion, body, obstacles, cert)
        d_hit, t_d = discrete(motion, body, obstacles)
        n_hit, t_n = ccd(motion, body, obstacles, "naive")
        c_hit, t_c = ccd(motion, body, obstacles, "ca")
        rows.append((name, true, cert.verdict, t_cert, d_hit, t_d, n_hit, t_n, c_hit, t_c))
    print(f"{'scene':22s} {'truth':9s} {'certified':>22s} {'discrete 1000':>18s} "
          f"{'ccd naive x10':>18s} {'ccd ca-screw':>18s}")
    for name, true, v, tc, dh, td, nh, tn, ch, tca in rows:
        f = lambda h: "hit " if h else "free"  # noqa: E731
        print(f"{name:22s} {'collision' if true else 'free':9s} {v:>12s} {tc * 1e3:8.1f} ms "
              f"{f(dh):>6s} {td * 1e3:8.1f} ms {f(nh):>6s} {tn * 1e3:8.1f} ms {f(ch):>6s} {tca * 1e3:8.1f} ms")
    print()
    for label, idx, tidx in (("certified", 2, 3), ("discrete 1000", 4, 5), ("ccd naive x10", 6, 7),
                             ("ccd ca-screw", 8, 9)):
        said_hit = [(r[idx] == "collision") if idx == 2 else bool(r[idx]) for r in rows]
        misses = sum(1 for r, h in zip(rows, said_hit) if r[1] and not h)
        false = sum(1 for r, h in zip(rows, said_hit) if not r[1] and h)
        undecided = sum(1 for r in rows if idx == 2 and r[2] == "undecided")
        free_t = [r[tidx] for r in rows if not r[1]]
        print(f"{label:14s}: misses {misses}/{sum(r[1] for r in rows)}, false alarms {false}, "
              f"undecided {undecided}, median time on free scenes "
              f"{np.median(free_t) * 1e3 if free_t else float('nan'):.1f} ms, total "
              f"{sum(r[tidx] for r in rows) * 1e3:.0f} ms")
    return 0


if __name__ == "__main__":
    sys.exit(main())
