"""OMPL.app's 3-D problems through ``ratmotion import``: check, shipped-path placement, planning.

For every 3-D problem file of an OMPL.app resources folder (``OMPLAPP_RESOURCES_DIR/3D``; the
files are read where they are, never copied), one row:

- triangles of the environment and of the robot (as trimesh loads the .dae files);
- the certified check (:func:`~ratmotion.planning.tasks.results.check_scene`) of the straight
  motion from the problem's start to its goal: verdict and seconds;
- the states of OMPL.app's shipped solution path (``NAME.path``, one ``x y z qx qy qz qw`` a
  line) that collide in the imported scene, counted twice: by python-fcl directly (BVH meshes
  built here from the .dae files, placed by the scene's own ``pose`` fields) and by
  :class:`~ratmotion.geometry.exact_scene.ExactScene` on the loaded scene;
- OMPL's plan time: RRTConnect on SE(3) with a python-fcl discrete validity checker at OMPL's
  default resolution, the median over the seeds (time limit: the ``.cfg``'s ``[benchmark]
  time_limit``, capped by ``--cap`` when given);
- whether OMPL's own solution paths (as ``solve`` returns them) are truly free: every segment
  certified (:func:`ompl_path_verdicts`) and sampled densely with python-fcl, a certified
  collision confirmed by fcl at its witness pose (in environments of at most
  ``--path-triangles`` triangles, default 20,000: in Apartment's 37k one segment of OMPL's raw
  path takes ~80 s to certify);
- ratmotion's plan time (:func:`~ratmotion.planning.planner.keyframes.plan_scene`, RRTConnect,
  the same seeds and limit), how many seeds ended certified free within the limit, and
  ratmotion / OMPL. Medians count a run that found nothing (or certified only after the limit)
  at its full time, so a ratio means a speed ratio only where both columns solved every seed.

When OMPL's first seed finds no exact solution within the limit, the other seeds and
ratmotion's planning are skipped (the row says so), except for the problems named by
``--all-seeds``; ``--budget`` caps the whole run (problems
past it are checked but not planned).  Run:
``.venv/bin/python benchmarks/bench_omplapp3d.py [OMPLAPP_RESOURCES_DIR] [--seeds 5]
[--check-limit 60] [--budget 1500] [--cap S] [--all-seeds NAME ...] [--only NAME ...]
[--ompl-cpu]`` (prints a Markdown table).  With ``--ompl-cpu`` OMPL's limit and times are CPU
seconds of the process, so that a planner on a loaded machine gets its whole limit.
"""

from __future__ import annotations

import argparse
import configparser
import os
import statistics
import sys
import tempfile
import time
import tomllib
import warnings
from pathlib import Path

import numpy as np

__all__ = ["PROBLEMS", "PATH_SAMPLES", "main", "shipped_path_collisions", "ompl_plan_seconds",
           "ompl_path_verdicts"]

#: The 3-D problems, in table order.
PROBLEMS = ("Easy", "Twistycool", "Twistycooler", "Apartment", "Apartment_hard", "Home",
            "cubicles", "cubicles_opt", "Abstract", "bugtrap", "alpha-1.0", "alpha-1.1",
            "alpha-1.2", "alpha-1.5", "spirelli", "escape", "pipedream")

IDENTITY = [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0]


def _bvh(vertices: np.ndarray, faces: np.ndarray):
    import fcl

    b = fcl.BVHModel()
    b.beginModel(len(faces), len(vertices))
    b.addSubModel(np.asarray(vertices, float), np.asarray(faces, np.int64))
    b.endModel()
    return b


def _placed_mesh(path: Path, pose) -> tuple[np.ndarray, np.ndarray]:
    """Vertices and faces of a mesh file as trimesh loads it, moved by a scene pose."""
    import trimesh
    from scipy.spatial.transform import Rotation

    m = trimesh.load(str(path), force="mesh")
    p = np.asarray(pose, float)
    return Rotation.from_quat(p[3:]).apply(m.vertices) + p[:3], np.asarray(m.faces)


def _fcl_pair(toml: Path):
    """python-fcl objects (robot, environment) built from the meshes a written scene names,
    placed by its ``pose`` fields."""
    import fcl

    doc = tomllib.loads(toml.read_text())
    base = toml.parent
    bv, bf = _placed_mesh(base / doc["body"]["mesh"], doc["body"].get("pose", IDENTITY))
    ov, of = _placed_mesh(base / doc["obstacles"][0]["mesh"], doc["obstacles"][0].get("pose", IDENTITY))
    env = fcl.CollisionObject(_bvh(ov, of), fcl.Transform())
    robot = fcl.CollisionObject(_bvh(bv, bf), fcl.Transform())
    return robot, env


def _wxyz(q) -> np.ndarray:
    q = np.asarray(q, float)
    q = q / np.linalg.norm(q)
    return np.array([q[3], q[0], q[1], q[2]])


def shipped_path_collisions(toml: Path, states: np.ndarray) -> tuple[int, int]:
    """(fcl, ratmotion): how many of ``states`` (n, 7) collide in the scene ``toml``."""
    import fcl
    from scipy.spatial.transform import Rotation

    from ratmotion.geometry.exact_scene import ExactScene
    from ratmotion.planning.scene.convert import scene_solids
    from ratmotion.planning.scene.loader import load_scene

    robot, env = _fcl_pair(toml)
    n_fcl = 0
    for s in states:
        robot.setTransform(fcl.Transform(_wxyz(s[3:7]), np.asarray(s[:3], float)))
        n_fcl += fcl.collide(robot, env, fcl.CollisionRequest(), fcl.CollisionResult()) > 0
    body, obstacles = scene_solids(load_scene(toml))
    exact = ExactScene(body, obstacles)
    n_rm = 0
    for s in states:
        m = np.eye(4)
        m[1:, 0] = s[:3]
        m[1:, 1:] = Rotation.from_quat(np.asarray(s[3:7], float) / np.linalg.norm(s[3:7])).as_matrix()
        n_rm += bool(exact.hits(m))
    return int(n_fcl), int(n_rm)


def ompl_plan_seconds(toml: Path, seed: int, time_limit: float, cpu: bool = False
                      ) -> tuple[float, bool, np.ndarray | None] | None:
    """OMPL RRTConnect on SE(3) within the scene's workspace bounds, python-fcl discrete
    validity at the default resolution: (seconds of ``solve``, exact solution found, the
    solution path's states (k, 7) ``x y z qx qy qz qw`` as ``solve`` returns it, unsimplified,
    or None); None without solving when the start or the goal collides.  With ``cpu``,
    ``time_limit`` and the seconds are this process's CPU time (a planner sharing a loaded
    machine is not cut short by the time it waits for a core)."""
    import fcl
    from ompl import base as ob, geometric as og, util as ou

    doc = tomllib.loads(toml.read_text())
    robot, env = _fcl_pair(toml)
    lo, hi = doc["workspace"]["bounds"]
    ou.setLogLevel(ou.LOG_NONE)
    ou.RNG.setSeed(int(seed))
    space = ob.SE3StateSpace()
    b = ob.RealVectorBounds(3)
    b.low, b.high = [float(x) for x in lo], [float(x) for x in hi]
    space.setBounds(b)
    ss = og.SimpleSetup(space)

    def valid(s) -> bool:
        r = s.rotation()
        robot.setTransform(fcl.Transform(np.array([r.w, r.x, r.y, r.z]),
                                         np.array([s.getX(), s.getY(), s.getZ()])))
        return bool(fcl.collide(robot, env, fcl.CollisionRequest(), fcl.CollisionResult()) == 0)

    ss.setStateValidityChecker(valid)
    states = []
    for pose in (doc["plan"]["start"], doc["plan"]["goal"]):
        st = space.allocState()
        st.setXYZ(*pose[:3])
        r = st.rotation()
        r.x, r.y, r.z, r.w = pose[3:7]
        states.append(st)
    ss.setStartAndGoalStates(states[0], states[1])
    if not all(valid(st) for st in states):  # RRTConnect would sleep until the limit, waiting
        return None                          # for a valid goal (no CPU time passes)
    ss.setPlanner(og.RRTConnect(ss.getSpaceInformation()))
    clock = time.process_time if cpu else time.perf_counter
    t0 = clock()
    if cpu:
        end = t0 + float(time_limit)
        wall_end = time.perf_counter() + 4.0 * float(time_limit)  # a guard: CPU time can stall
        ss.solve(ob.PlannerTerminationCondition(
            lambda: bool(clock() > end or time.perf_counter() > wall_end)))
    else:
        ss.solve(float(time_limit))
    seconds = clock() - t0
    if not ss.haveExactSolutionPath():
        return seconds, False, None
    path = ss.getSolutionPath()
    states = []
    for i in range(path.getStateCount()):
        st = path.getState(i)
        r = st.rotation()
        states.append([st.getX(), st.getY(), st.getZ(), r.x, r.y, r.z, r.w])
    return seconds, True, np.array(states, float)


#: Poses per segment of OMPL's own solution path sampled by :func:`ompl_path_verdicts` (the
#: segments' straight position and slerp, as OMPL interpolates SE(3)).
PATH_SAMPLES = 2000


def ompl_path_verdicts(toml: Path, states: np.ndarray) -> dict:
    """Whether OMPL's own solution path (``states`` (k, 7)) is truly free in the scene: each
    segment certified by :func:`~ratmotion.planning.planner.certified_segments.certify_segment`
    (``free`` / ``collision`` / ``undecided``), and, independently, sampled at
    :data:`PATH_SAMPLES` evenly spaced poses of OMPL's interpolation (numpy position, scipy's
    ``Slerp``) with python-fcl on the BVHs of :func:`_fcl_pair`; a certified collision is
    confirmed when fcl finds the contact at the certificate's witness pose.  Returns the
    counts ``free, collision, undecided``, ``confirmed`` (collisions whose witness fcl
    confirms), ``sampled_colliding`` (segments where sampling finds a contact) and
    ``free_but_sampled`` (segments certified free where sampling finds one: must be 0)."""
    import fcl
    from scipy.spatial.transform import Rotation, Slerp

    from ratmotion.planning.planner.certified_segments import certify_segment, segment_geometry
    from ratmotion.planning.scene.convert import scene_geometry
    from ratmotion.planning.scene.loader import load_scene

    robot, env = _fcl_pair(toml)
    geometry = segment_geometry(*scene_geometry(load_scene(toml)), 0.0)

    def fcl_hit(x, q) -> bool:
        robot.setTransform(fcl.Transform(_wxyz(q), np.asarray(x, float)))
        return fcl.collide(robot, env, fcl.CollisionRequest(), fcl.CollisionResult()) > 0

    out = dict.fromkeys(("free", "collision", "undecided", "confirmed", "sampled_colliding",
                         "free_but_sampled"), 0)
    u = np.linspace(0.0, 1.0, PATH_SAMPLES + 1)
    for a, b in zip(states[:-1], states[1:]):
        cert = certify_segment(geometry, a, b, first=True)
        out[cert.verdict] += 1
        rots = Rotation.from_quat(np.stack([a[3:7], b[3:7]]))
        R = Slerp([0.0, 1.0], rots)(u).as_quat()
        X = a[None, :3] + u[:, None] * (b[:3] - a[:3])[None]
        sampled = any(fcl_hit(x, q) for x, q in zip(X, R))
        out["sampled_colliding"] += sampled
        out["free_but_sampled"] += sampled and cert.verdict == "free"
        if cert.verdict == "collision":
            t = float(cert.t_hit)
            q = Slerp([0.0, 1.0], rots)([t]).as_quat()[0]
            out["confirmed"] += fcl_hit(a[:3] + t * (b[:3] - a[:3]), q)
    return out


def _time_limit(cfg: Path, cap: float) -> float:
    cp = configparser.ConfigParser(interpolation=None, strict=False)
    cp.read(cfg)
    try:
        return min(float(cp.get("benchmark", "time_limit")), cap)
    except (configparser.Error, ValueError):
        return cap


def _import_with_motion(cfg: Path, out: Path) -> Path:
    from ratmotion.planning.scene.omplapp import import_cfg

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        import_cfg(cfg, out)
    doc = tomllib.loads(out.read_text())
    with open(out, "a", encoding="utf-8") as fh:
        fh.write(f"\n[motion]\nposes = [{doc['plan']['start']}, {doc['plan']['goal']}]\n")
    return out


def _problem_row(root: Path, name: str, tmp: Path, args, planning: bool) -> dict:
    import trimesh

    from ratmotion.errors import RatmotionError
    from ratmotion.planning.planner.keyframes import plan_scene
    from ratmotion.planning.scene.loader import load_scene
    from ratmotion.planning.tasks.results import check_scene

    cfg = root / "3D" / f"{name}.cfg"
    row: dict = {"problem": name}
    try:
        toml = _import_with_motion(cfg, tmp / f"{name}.toml")
    except RatmotionError as exc:
        row["error"] = str(exc).splitlines()[0]
        return row
    doc = tomllib.loads(toml.read_text())
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        row["tri_env"] = len(trimesh.load(str(tmp / doc["obstacles"][0]["mesh"]), force="mesh").faces)
        row["tri_robot"] = len(trimesh.load(str(tmp / doc["body"]["mesh"]), force="mesh").faces)
    scene = load_scene(toml)
    t0 = time.perf_counter()
    res = check_scene(scene, time_limit=args.check_limit)
    row["check"] = res.verdict
    row["check_s"] = time.perf_counter() - t0
    path = root / "3D" / f"{name}.path"
    if path.is_file():
        states = np.loadtxt(path, ndmin=2)
        row["path_states"] = len(states)
        row["path_fcl"], row["path_rm"] = shipped_path_collisions(toml, states)
    if not planning:
        row["plan"] = "skipped (budget)"
        return row
    limit = _time_limit(cfg, args.cap)
    row["limit"] = limit
    ompl = []
    for seed in range(args.seeds):
        run = ompl_plan_seconds(toml, seed, limit, cpu=args.ompl_cpu)
        if run is None:
            row["plan"] = "skipped (the start or the goal collides, by fcl)"
            return row
        ompl.append(run)
        print(f"# {name} OMPL seed {seed}: {ompl[-1][0]:.2f} s, solved {ompl[-1][1]}",
              file=sys.stderr, flush=True)
        if seed == 0 and not ompl[0][1] and name not in args.all_seeds:
            break
    row["ompl_solved"] = sum(ok for _, ok, _ in ompl)
    row["ompl_runs"] = len(ompl)
    row["ompl_s"] = statistics.median(s for s, _, _ in ompl)
    big = row["tri_env"] > args.path_triangles
    verdicts = [] if big else [ompl_path_verdicts(toml, st) for _, ok, st in ompl if ok]
    row["ompl_paths_skipped"] = big
    row["ompl_paths"] = {k: sum(v[k] for v in verdicts) for k in verdicts[0]} if verdicts else None
    row["ompl_paths_free"] = sum(v["collision"] == 0 and v["undecided"] == 0 for v in verdicts)
    row["ompl_paths_colliding"] = sum(v["sampled_colliding"] > 0 or v["confirmed"] > 0 for v in verdicts)
    if row["ompl_solved"] == 0 or (not ompl[0][1] and name not in args.all_seeds):
        row["plan"] = ("skipped (OMPL found no exact path)" if row["ompl_solved"] == 0
                       else "skipped (OMPL seed 0 found no exact path)")
        return row
    rm = []
    for seed in range(args.seeds):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            _, pr = plan_scene(scene, planner="RRTConnect", time_limit=limit, seed=seed)
        # certified within the limit: a search whose last certified check ends after it counts
        # as a failure at its full time (as one that found nothing)
        late = pr.seconds > limit
        rm.append((min(pr.seconds, limit) if late else pr.seconds, pr.verdict == "free" and not late))
        print(f"# {name} ratmotion seed {seed}: {pr.seconds:.2f} s, {pr.verdict}"
              + (" (after the limit: not counted)" if late else ""), file=sys.stderr, flush=True)
    row["rm_s"] = statistics.median(s for s, _ in rm)
    row["rm_free"] = sum(ok for _, ok in rm)
    row["rm_runs"] = len(rm)
    row["ratio"] = row["rm_s"] / row["ompl_s"] if row["ompl_s"] > 0 else float("nan")
    return row


HEADER = ("| problem | triangles env / robot | straight check | check s | shipped path colliding "
          "(fcl / ratmotion) | OMPL plan s (solved) | OMPL's paths truly free | ratmotion plan s (certified) "
          "| ratio |")


def _cell(row: dict) -> str:
    if "error" in row:
        return f"| {row['problem']} | {row['error']} | | | | | | | |"
    path = (f"{row['path_fcl']} / {row['path_rm']} of {row['path_states']}"
            if "path_states" in row else "no .path")
    if "ompl_s" in row:
        ompl = f"{row['ompl_s']:.2f} ({row['ompl_solved']}/{row['ompl_runs']}, limit {row['limit']:g})"
    else:
        ompl = row.get("plan", "")
    paths = ""
    if row.get("ompl_paths_skipped"):
        paths = "not checked (environment above --path-triangles)"
    if row.get("ompl_paths"):
        v = row["ompl_paths"]
        paths = (f"{row['ompl_paths_free']} of {row['ompl_solved']} certified free, "
                 f"{row['ompl_paths_colliding']} colliding (segments: {v['free']} free, "
                 f"{v['collision']} collision, {v['confirmed']} confirmed by fcl, {v['undecided']} "
                 f"undecided; sampled colliding {v['sampled_colliding']}, of them certified free "
                 f"{v['free_but_sampled']})")
    if "rm_s" in row:
        rm = f"{row['rm_s']:.2f} ({row['rm_free']}/{row['rm_runs']})"
        every = row["ompl_solved"] == row["ompl_runs"] and row["rm_free"] == row["rm_runs"]
        ratio = f"{row['ratio']:.1f}" if every else "-"  # a speed ratio only where both solved
    else:
        rm = row.get("plan", "") if "ompl_s" in row else ""
        ratio = ""
    return (f"| {row['problem']} | {row['tri_env']} / {row['tri_robot']} | {row['check']} | "
            f"{row['check_s']:.1f} | {path} | {ompl} | {paths} | {rm} | {ratio} |")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("resources", type=Path, nargs="?", default=None,
                    help="OMPL.app resources folder holding 3D/ (default: the environment "
                         "variable OMPLAPP_RESOURCES_DIR; neither: nothing to run, exit 0)")
    ap.add_argument("--seeds", type=int, default=5)
    ap.add_argument("--check-limit", type=float, default=60.0, help="seconds per check")
    ap.add_argument("--budget", type=float, default=1500.0,
                    help="seconds for the whole run; past it, problems are not planned")
    ap.add_argument("--cap", type=float, default=float("inf"),
                    help="largest plan time limit in seconds (default: the .cfg's own)")
    ap.add_argument("--all-seeds", nargs="*", default=[],
                    help="problems planned with every seed even when OMPL's seed 0 fails "
                         "(ratmotion plans them when OMPL solved any seed)")
    ap.add_argument("--only", nargs="*", default=None)
    ap.add_argument("--path-triangles", type=int, default=20000,
                    help="certify OMPL's own paths only in environments of at most this many "
                         "triangles (in Apartment's 37k a segment of OMPL's raw path takes ~80 s)")
    ap.add_argument("--ompl-cpu", action="store_true",
                    help="OMPL's time limit and times in CPU seconds (steady on a shared machine)")
    args = ap.parse_args(argv)
    if args.resources is None:
        if not os.environ.get("OMPLAPP_RESOURCES_DIR"):
            print("skipped: no OMPL.app resources (give the folder or set OMPLAPP_RESOURCES_DIR)")
            return 0
        args.resources = Path(os.environ["OMPLAPP_RESOURCES_DIR"])
    if not (args.resources / "3D").is_dir():
        print(f"{args.resources}: no 3D folder", file=sys.stderr)
        return 2
    names = [n for n in PROBLEMS if args.only is None or n in args.only]
    t_start = time.perf_counter()
    print(HEADER)
    print("|" + "---|" * 9)
    with tempfile.TemporaryDirectory() as tmp:
        for name in names:
            planning = time.perf_counter() - t_start < args.budget
            row = _problem_row(args.resources, name, Path(tmp), args, planning)
            print(_cell(row), flush=True)
    print(f"\ntotal {time.perf_counter() - t_start:.0f} s", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
