"""OMPL planning with the certified motion validator against OMPL's discrete one.

For each planar scene (the bundled ``plan_thin_wall``, ``thin_wall`` and ``plan_narrow``, and
generated thin-wall and narrow-gap scenes) and each planner (RRTConnect, stopping at its first
solution; RRTstar for a short fixed time), over several seeds: a fresh ``SimpleSetup`` with the
exact state checker (``CertifiedStateValidityChecker``) and either

* ``certified``: :class:`~ratmotion.planning.planner.motion_validator.CertifiedMotionValidator`;
* ``discrete``: OMPL's default ``DiscreteMotionValidator`` at the default resolution (1 % of
  the space's extent),

then ``simplifySolution``.  Reported per row: exact solutions, the median solve time (solve
plus simplify), the fraction of exact solutions that are truly free, and the median path length
(``PathGeometric.length``, OMPL's SE(2) metric).  "Truly free" is judged by dense sampling:
10^5 states of OMPL's interpolation spread over the path by segment length (the numpy replica
:func:`~ratmotion.planning.planner.certified_segments.se2_interpolate`, which the tests check
value for value against the wheel's ``space.interpolate``), the body placed here with numpy and
tested with shapely against each obstacle polygon.

A second part times ``checkMotion`` on short, clearly free segments, near misses and colliding
segments, planar and spatial (called through OMPL's ``si.checkMotion``, so the Python call
from C++ is included).

With ``--omplapp DIR`` (a folder of OMPL.app's 2-D problems: ``*.cfg`` with their ``.dae``
meshes and, for some, a shipped solution ``<stem>.path`` in ``printAsMatrix`` form ``x y
yaw``), two more parts run on every planar problem of ``DIR`` (``control`` problems are
skipped), each imported with ``ratmotion import`` into a temporary folder:

* shipped paths: ``ratmotion certify-path`` on the problem's ``.path`` (its states used as they
  are: OMPL.app plans the robot shifted by its vertex mean, as the importer places the body,
  and the path's states, like ``start``/``goal``, place that shifted robot), compared segment by
  segment with dense sampling: 10^4 states per segment of OMPL's interpolation, computed by the
  wheel's ``SE2StateSpace.interpolate``, the body placed with numpy and tested with shapely.  A
  segment called free that sampling finds colliding is counted as ``WRONG`` (and makes the run
  exit with status 1);
* planning: RRTConnect and RRTstar with both validators on each problem, as above.

With ``--log FILE`` the planning runs of the bundled and generated scenes are also written as
OMPL benchmark logs, one experiment per scene (``FILE`` with the scene's name before its
suffix: ``runs.log`` gives ``runs.plan_thin_wall.log``, ...), which OMPL's
``ompl_benchmark_statistics`` reads into a Planner Arena database
(:mod:`ratmotion.planning.batch.ompl_log`).  Per run: ``time REAL`` (solve plus simplify),
``solved BOOLEAN`` (exact), ``length REAL``, ``certified free BOOLEAN`` (every segment of the
simplified path certified free as OMPL interpolates it, by
:func:`~ratmotion.planning.planner.certified_segments.certify_segment`; NULL without an exact
solution), ``dense free BOOLEAN`` (the dense-sampling judgement above) and ``seed INTEGER``;
planners are named ``geometric_<planner>_<validator>``.

Run: ``.venv/bin/python benchmarks/bench_validator.py [--seeds N] [--rrtstar-time S] [--quick]
[--log FILE] [--omplapp DIR [--omplapp-only]]``.
"""

from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys
import tempfile
import warnings
from pathlib import Path
from time import perf_counter

import numpy as np
import shapely
from ompl import base as ob
from ompl import geometric as og
from ompl import util as ou

from ratmotion.planning.batch.ompl_log import write_ompl_log
from ratmotion.planning.planner.certified_segments import (
    certify_segment,
    se2_interpolate,
    segment_geometry,
)
from ratmotion.planning.planner.motion_validator import (
    CertifiedMotionValidator,
    CertifiedStateValidityChecker,
    scene_state_space,
    state_values,
)
from ratmotion.planning.planner.ompl_adapter import set_seed
from ratmotion.planning.scene.convert import scene_geometry
from ratmotion.planning.scene.loader import load_scene, parse_scene

__all__ = ["main", "scenes", "truly_free", "placed_body", "dense_segment_hits", "omplapp_scenes",
           "certified_free", "log_paths"]

ROOT = Path(__file__).resolve().parents[1]
DENSE = 100_000
#: States per segment of the dense check of OMPL.app's shipped paths.
DENSE_SEGMENT = 10_000


def _doc(name, bounds, body, obstacles, start, goal):
    return parse_scene({"format": "ratmotion-scene/1", "name": name, "space": "planar",
                        "workspace": {"bounds": bounds}, "body": {"polygon": body},
                        "obstacles": [{"polygon": o} for o in obstacles],
                        "plan": {"start": list(start), "goal": list(goal)}}, f"{name}.toml")


def _generated() -> list:
    """Thin-wall and narrow-gap scenes (fixed layouts)."""
    plate = [[-0.01, -0.2], [0.01, -0.2], [0.01, 0.2], [-0.01, 0.2]]
    out = []
    # one 1e-3 wall with a 0.6 gap
    out.append(_doc("gen-thin-gap", [[0, 0], [10, 10]], plate,
                    [[[5.0, 0.0], [5.001, 0.0], [5.001, 6.2], [5.0, 6.2]],
                     [[5.0, 6.8], [5.001, 6.8], [5.001, 10.0], [5.0, 10.0]]],
                    (1.0, 2.0, 0.0), (9.0, 2.0, 0.0)))
    # two 1e-3 walls, gaps at opposite ends
    out.append(_doc("gen-thin-double", [[0, 0], [10, 10]], plate,
                    [[[3.3, 0.0], [3.301, 0.0], [3.301, 8.5], [3.3, 8.5]],
                     [[6.6, 1.5], [6.601, 1.5], [6.601, 10.0], [6.6, 10.0]]],
                    (1.0, 5.0, 0.0), (9.0, 5.0, 0.0)))
    # a 0.4 thick wall with a slot 0.08 wider than the bar's short side
    bar = [[-0.3, -0.1], [0.3, -0.1], [0.3, 0.1], [-0.3, 0.1]]
    out.append(_doc("gen-narrow-slot", [[0, 0], [10, 6]], bar,
                    [[[4.8, 0.0], [5.2, 0.0], [5.2, 2.86], [4.8, 2.86]],
                     [[4.8, 3.14], [5.2, 3.14], [5.2, 6.0], [4.8, 6.0]]],
                    (1.5, 1.5, 1.5707963267948966), (8.5, 4.5, 1.5707963267948966)))
    return out


def scenes() -> list:
    """The benchmark's scenes: bundled ones (``thin_wall`` planned from its first to its last
    motion pose) and generated ones."""
    out = [load_scene(ROOT / "scenes" / "plan_thin_wall.toml")]
    tw = load_scene(ROOT / "scenes" / "thin_wall.toml")
    doc = tw.to_dict()
    doc["plan"] = {"start": tw.motion.poses[0].tolist(), "goal": tw.motion.poses[-1].tolist()}
    doc.pop("motion")
    out.append(parse_scene(doc, tw.path))
    out.append(load_scene(ROOT / "scenes" / "plan_narrow.toml"))
    return out + _generated()


def placed_body(geometry, P: np.ndarray) -> np.ndarray:
    """The body ``geometry`` (a shapely Polygon or MultiPolygon in its own frame) at poses
    ``P`` (T, 3), ``world = R(yaw) body + (x, y)``, as an array of T shapely geometries."""
    P = np.asarray(P, float).reshape(-1, 3)
    T, nc = len(P), int(shapely.get_num_coordinates(geometry))
    c, s = np.cos(P[:, 2])[:, None], np.sin(P[:, 2])[:, None]

    def move(xy: np.ndarray) -> np.ndarray:
        q = xy.reshape(T, nc, 2)
        return np.stack([P[:, :1] + c * q[..., 0] - s * q[..., 1],
                         P[:, 1:2] + s * q[..., 0] + c * q[..., 1]], axis=-1).reshape(-1, 2)

    return shapely.transform(np.full(T, geometry, dtype=object), move)


def _obstacle_union(scene):
    u = shapely.union_all([o.to_shapely() for o in scene.obstacles])
    shapely.prepare(u)
    return u


def truly_free(scene, states: np.ndarray, n: int = DENSE) -> bool:
    """Whether no sampled pose of the path's interpolation (``n`` states over the path, by
    segment length, at least 2 per segment) touches an obstacle (polygon obstacles; the body
    one polygon or several)."""
    body = scene.body.to_shapely()
    union = _obstacle_union(scene)
    seg = np.linalg.norm(np.diff(states[:, :2], axis=0), axis=1) + 1e-9
    counts = np.maximum(2, np.round(n * seg / seg.sum()).astype(int))
    for a, b, k in zip(states[:-1], states[1:], counts):
        P = se2_interpolate(a, b, np.linspace(0.0, 1.0, int(k)))
        if shapely.intersects(union, placed_body(body, P)).any():
            return False
    return True


def dense_segment_hits(scene, states: np.ndarray, n: int = DENSE_SEGMENT) -> list[bool]:
    """Per segment of ``states`` (k, 3): whether one of ``n`` evenly spaced states of OMPL's
    interpolation (the wheel's ``SE2StateSpace.interpolate``, fractions ``0 .. 1``) places the
    body on an obstacle (shapely ``intersects``: touching counts)."""
    space = scene_state_space(scene)
    space.setup()
    a, b, out = space.allocState(), space.allocState(), space.allocState()
    body = scene.body.to_shapely()
    union = _obstacle_union(scene)
    ts = np.linspace(0.0, 1.0, n).tolist()
    P = np.empty((n, 3))
    hits = []
    for u, v in zip(states[:-1], states[1:]):
        for s_, w in ((a, u), (b, v)):
            s_.setXY(float(w[0]), float(w[1]))
            s_.setYaw(float(w[2]))
        for i, t in enumerate(ts):
            space.interpolate(a, b, t, out)
            P[i] = (out.getX(), out.getY(), out.getYaw())
        hits.append(bool(shapely.intersects(union, placed_body(body, P)).any()))
    return hits


_GEOMETRY: dict = {}


def certified_free(scene, states: np.ndarray) -> bool:
    """Whether every segment of the path is certified free (a proof) as OMPL interpolates it."""
    key = id(scene)
    if key not in _GEOMETRY:
        _GEOMETRY[key] = (scene, segment_geometry(*scene_geometry(scene)))
    geometry = _GEOMETRY[key][1]
    return all(certify_segment(geometry, a, b, first=True).verdict == "free"
               for a, b in zip(states[:-1], states[1:]))


def log_paths(path: str | Path, names: list[str]) -> dict[str, Path]:
    """The log file of each scene: ``path`` with ``.<name>`` before its suffix."""
    path = Path(path)
    return {n: path.with_name(f"{path.stem}.{n}{path.suffix or '.log'}") for n in names}


def _run(scene, planner: str, validator: str, seed: int, seconds: float,
         certify: bool = False) -> dict:
    set_seed(seed)
    ss = og.SimpleSetup(scene_state_space(scene))
    si = ss.getSpaceInformation()
    ss.setStateValidityChecker(CertifiedStateValidityChecker(si, scene))
    if validator == "certified":
        si.setMotionValidator(CertifiedMotionValidator(si, scene))
    space = ss.getStateSpace()
    s0, s1 = space.allocState(), space.allocState()
    for s, v in ((s0, scene.plan.start), (s1, scene.plan.goal)):
        s.setXY(float(v[0]), float(v[1]))
        s.setYaw(float(v[2]))
    ss.setStartAndGoalStates(s0, s1)
    ss.setPlanner(getattr(og, planner)(si))
    t0 = perf_counter()
    deadline = t0 + seconds
    ss.solve(ob.PlannerTerminationCondition(lambda: bool(perf_counter() > deadline)))
    if not ss.haveExactSolutionPath():
        return {"exact": False, "seconds": perf_counter() - t0}
    ss.simplifySolution(1.0)
    t = perf_counter() - t0
    path = og.PathGeometric(ss.getSolutionPath())
    states = np.array([state_values(path.getState(i), 3) for i in range(path.getStateCount())])
    out = {"exact": True, "seconds": t, "length": float(path.length()),
           "free": truly_free(scene, states)}
    if certify:
        out["certified"] = certified_free(scene, states)
    del path
    return out


def _table(rows: list[dict]) -> None:
    head = f"{'scene':<18} {'planner':<10} {'validator':<9} {'exact':>6} {'median s':>9} " \
           f"{'p90 s':>7} {'truly free':>11} {'median length':>14}"
    print(head)
    print("-" * len(head))
    for r in rows:
        print(f"{r['scene']:<18} {r['planner']:<10} {r['validator']:<9} {r['exact']:>6} "
              f"{r['median']:>9.3f} {r['p90']:>7.3f} {r['free']:>11} {r['length']:>14}")


def omplapp_scenes(folder: Path, out: Path) -> list[tuple]:
    """``(scene file, scene, shipped path or None)`` for every planar problem ``*.cfg`` of
    ``folder`` (sorted; problems with a ``control`` key are skipped), imported with
    ``ratmotion import`` into ``out``."""
    from ratmotion.planning.scene.omplapp import import_cfg, read_cfg

    found = []
    for cfg in sorted(Path(folder).glob("*.cfg")):
        prob = read_cfg(cfg)
        if "control" in prob or "start.z" in prob:
            continue
        toml = out / f"{cfg.stem}.toml"
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            scene = import_cfg(cfg, toml)
        shipped = cfg.with_suffix(".path")
        found.append((toml, scene, shipped if shipped.is_file() else None))
    return found


def part_omplapp_paths(problems: list[tuple]) -> int:
    """``ratmotion certify-path`` on each shipped path, against dense sampling; 1 when a
    segment called free is found colliding by sampling, else 0."""
    from ratmotion.planning.scene.ompl_path import read_ompl_path

    head = (f"{'problem':<22} {'segs':>5} {'free':>5} {'coll':>5} {'undec':>6} {'cert s':>7} "
            f"{'dense hit':>9} {'free&hit':>8} {'coll&hit':>8} {'undec&hit':>9} {'dense s':>8}")
    print(f"\nOMPL.app shipped paths: certify-path vs {DENSE_SEGMENT} sampled states per segment")
    print(head)
    print("-" * len(head))
    wrong = 0
    for toml, scene, shipped in problems:
        if shipped is None:
            continue
        run = subprocess.run([sys.executable, "-m", "ratmotion.cli.main", "certify-path",
                              str(toml), str(shipped), "--json"],
                             capture_output=True, text=True, check=False)
        doc = json.loads(run.stdout)
        verdicts = [r["verdict"] for r in doc["segments"]]
        states = np.asarray(read_ompl_path(shipped, space="planar"), float)
        t0 = perf_counter()
        hits = dense_segment_hits(scene, states)
        t_dense = perf_counter() - t0
        both = {k: sum(v == k and h for v, h in zip(verdicts, hits))
                for k in ("free", "collision", "undecided")}
        wrong += both["free"]
        n = {k: verdicts.count(k) for k in ("free", "collision", "undecided")}
        print(f"{scene.name:<22} {len(verdicts):>5} {n['free']:>5} {n['collision']:>5} "
              f"{n['undecided']:>6} {doc['seconds']:>7.2f} {sum(hits):>9} "
              f"{both['free']:>8} {both['collision']:>8} {both['undecided']:>9} {t_dense:>8.1f}"
              + ("  WRONG" if both["free"] else ""), flush=True)
    return 1 if wrong else 0


def part_omplapp_planning(problems: list[tuple], seeds: int, rrtstar_time: float,
                          rrtconnect_cap: float) -> None:
    """RRTConnect and RRTstar with both validators on each OMPL.app problem."""
    print(f"\nOMPL.app problems: RRTConnect (cap {rrtconnect_cap:g} s) and RRTstar "
          f"({rrtstar_time:g} s), {seeds} seeds; times are solve plus simplifySolution")
    part_planning(seeds, rrtstar_time, rrtconnect_cap, [scene for _, scene, _ in problems])


def _log_runs(runs: list[dict]) -> list[dict]:
    return [{"time REAL": r["seconds"], "solved BOOLEAN": r["exact"],
             "length REAL": r.get("length"), "certified free BOOLEAN": r.get("certified"),
             "dense free BOOLEAN": r.get("free"), "seed INTEGER": seed}
            for seed, r in enumerate(runs)]


def part_planning(seeds: int, rrtstar_time: float, rrtconnect_cap: float,
                  scene_list: list | None = None, log: str | None = None) -> None:
    rows = []
    all_scenes = scenes() if scene_list is None else scene_list
    paths = log_paths(log, [s.name for s in all_scenes]) if log else {}
    for scene in all_scenes:
        t_scene = perf_counter()
        logged: dict[str, list[dict]] = {}
        for planner, seconds in (("RRTConnect", rrtconnect_cap), ("RRTstar", rrtstar_time)):
            for validator in ("certified", "discrete"):
                runs = [_run(scene, planner, validator, seed, seconds, certify=bool(log))
                        for seed in range(seeds)]
                logged[f"geometric_{planner}_{validator}"] = _log_runs(runs)
                ok = [r for r in runs if r["exact"]]
                times = sorted(r["seconds"] for r in ok) or [float("nan")]
                rows.append({
                    "scene": scene.name, "planner": planner, "validator": validator,
                    "exact": f"{len(ok)}/{len(runs)}",
                    "median": statistics.median(times),
                    "p90": times[min(len(times) - 1, int(0.9 * len(times)))],
                    "free": f"{sum(r['free'] for r in ok)}/{len(ok)}",
                    "length": f"{statistics.median(r['length'] for r in ok):.3f}" if ok else "-",
                })
                print(f"  {scene.name} {planner} {validator}: {rows[-1]['exact']} exact, "
                      f"{rows[-1]['free']} truly free", file=sys.stderr, flush=True)
        if log:
            write_ompl_log(paths[scene.name], scene.name, logged,
                           time_limit=max(rrtconnect_cap, rrtstar_time), seed=0,
                           total_time=perf_counter() - t_scene,
                           setup=f"bench_validator: scene {scene.name}, seeds 0..{seeds - 1}, "
                                 f"RRTConnect cap {rrtconnect_cap} s, RRTstar {rrtstar_time} s")
            print(f"  wrote {paths[scene.name]}", file=sys.stderr, flush=True)
    _table(rows)


def part_speed(repeat: int) -> None:
    scene = load_scene(ROOT / "scenes" / "plan_thin_wall.toml")
    ss = og.SimpleSetup(scene_state_space(scene))
    si = ss.getSpaceInformation()
    mv = CertifiedMotionValidator(si, scene)
    si.setMotionValidator(mv)
    ss.setStateValidityChecker(CertifiedStateValidityChecker(si, scene))
    si.setup()
    space = ss.getStateSpace()

    def state(x, y, yaw):
        s = space.allocState()
        s.setXY(x, y)
        s.setYaw(yaw)
        return s

    cases = {"short free segment (0.3 long, turn 0.2)": (state(2.0, 2.0, 0.0), state(2.25, 2.15, 0.2)),
             "long free segment (9 long)": (state(1.0, 9.5, 0.0), state(9.5, 9.0, 1.0)),
             "free, 0.01 from the wall": (state(9.94, 2.0, 0.0), state(9.94, 6.0, 0.0)),
             "colliding (through the wall)": (state(8.0, 2.0, 0.0), state(12.0, 2.5, 0.3))}
    # spatial: plan_spatial_window (a box plate and a wall with a window)
    scene3 = load_scene(ROOT / "scenes" / "plan_spatial_window.toml")
    ss3 = og.SimpleSetup(scene_state_space(scene3))
    si3 = ss3.getSpaceInformation()
    si3.setMotionValidator(CertifiedMotionValidator(si3, scene3))
    ss3.setStateValidityChecker(CertifiedStateValidityChecker(si3, scene3))
    si3.setup()
    space3 = ss3.getStateSpace()

    def state3(x, y, z, qz):
        s = space3.allocState()
        s.setXYZ(x, y, z)
        r = s.rotation()
        r.x, r.y, r.z, r.w = 0.0, 0.0, float(np.sin(qz / 2)), float(np.cos(qz / 2))
        return s

    spatial = {"SE3 short free segment (0.3 long, turn 0.2)": (state3(-2.0, -1.2, 1.0, 0.0),
                                                            state3(-1.8, -1.0, 1.1, 0.2)),
               "SE3 through the window": (state3(-1.0, 0.0, 0.0, 0.0), state3(1.0, 0.0, 0.0, 0.0)),
               "SE3 colliding (into the wall)": (state3(-1.0, -1.0, 0.0, 0.0), state3(1.0, -1.0, 0.0, 0.3))}
    print(f"\n{'checkMotion via si.checkMotion':<42} {'verdict':>8} {'median us':>10} {'min us':>8}")
    rows = [(si, name, ab) for name, ab in cases.items()] + [(si3, name, ab) for name, ab in spatial.items()]
    for si_, name, (a, b) in rows:
        verdict = si_.checkMotion(a, b)
        ts = []
        for _ in range(repeat):
            t0 = perf_counter()
            for _ in range(20):
                si_.checkMotion(a, b)
            ts.append((perf_counter() - t0) / 20)
        print(f"{name:<42} {str(verdict):>8} {statistics.median(ts) * 1e6:>10.1f} "
              f"{min(ts) * 1e6:>8.1f}")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=10)
    ap.add_argument("--rrtstar-time", type=float, default=0.5)
    ap.add_argument("--rrtconnect-cap", type=float, default=5.0,
                    help="time limit of RRTConnect (it stops at its first solution)")
    ap.add_argument("--quick", action="store_true", help="3 seeds, RRTstar 0.2 s")
    ap.add_argument("--log", metavar="FILE",
                    help="also write OMPL benchmark logs (one per scene, FILE with the scene "
                         "name before its suffix) for ompl_benchmark_statistics")
    ap.add_argument("--omplapp", metavar="DIR", type=Path,
                    help="also run on OMPL.app's 2-D problems in DIR (shipped paths, planning)")
    ap.add_argument("--omplapp-only", action="store_true",
                    help="with --omplapp: only the OMPL.app parts")
    ap.add_argument("--omplapp-rrtstar-time", type=float, default=0.5,
                    help="RRTstar's time on an OMPL.app problem")
    ap.add_argument("--omplapp-rrtconnect-cap", type=float, default=2.0,
                    help="RRTConnect's time limit on an OMPL.app problem")
    args = ap.parse_args(argv)
    ou.setLogLevel(ou.LOG_NONE)
    seeds, t_star = (3, 0.2) if args.quick else (args.seeds, args.rrtstar_time)
    t0 = perf_counter()
    status = 0
    if not (args.omplapp and args.omplapp_only):
        part_planning(seeds, t_star, args.rrtconnect_cap, log=args.log)
        part_speed(5 if args.quick else 20)
    if args.omplapp:
        with tempfile.TemporaryDirectory() as tmp:
            problems = omplapp_scenes(args.omplapp, Path(tmp))
            status = part_omplapp_paths(problems)
            part_omplapp_planning(problems, seeds, args.omplapp_rrtstar_time,
                                  args.omplapp_rrtconnect_cap)
    print(f"\ntotal {perf_counter() - t0:.0f} s", file=sys.stderr)
    return status


if __name__ == "__main__":
    sys.exit(main())
