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

Run: ``.venv/bin/python benchmarks/bench_validator.py [--seeds N] [--rrtstar-time S] [--quick]``.
"""

from __future__ import annotations

import argparse
import statistics
import sys
from pathlib import Path
from time import perf_counter

import numpy as np
import shapely
from ompl import base as ob
from ompl import geometric as og
from ompl import util as ou

from ratmotion.planning.planner.certified_segments import se2_interpolate
from ratmotion.planning.planner.motion_validator import (
    CertifiedMotionValidator,
    CertifiedStateValidityChecker,
    scene_state_space,
    state_values,
)
from ratmotion.planning.planner.ompl_adapter import set_seed
from ratmotion.planning.scene.loader import load_scene, parse_scene

__all__ = ["main", "scenes", "truly_free"]

ROOT = Path(__file__).resolve().parents[1]
DENSE = 100_000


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


def truly_free(scene, states: np.ndarray, n: int = DENSE) -> bool:
    """Whether no sampled pose of the path's interpolation (``n`` states over the path, by
    segment length, at least 2 per segment) touches an obstacle (polygon obstacles)."""
    body = np.asarray(scene.body.polygon, float)
    polys = [shapely.Polygon(o.polygon, o.holes) for o in scene.obstacles]
    seg = np.linalg.norm(np.diff(states[:, :2], axis=0), axis=1) + 1e-9
    counts = np.maximum(2, np.round(n * seg / seg.sum()).astype(int))
    for a, b, k in zip(states[:-1], states[1:], counts):
        P = se2_interpolate(a, b, np.linspace(0.0, 1.0, int(k)))
        c, s = np.cos(P[:, 2])[:, None], np.sin(P[:, 2])[:, None]
        ring = np.stack([P[:, :1] + c * body[:, 0] - s * body[:, 1],
                         P[:, 1:2] + s * body[:, 0] + c * body[:, 1]], axis=-1)
        placed = shapely.polygons(ring)
        if any(shapely.intersects(o, placed).any() for o in polys):
            return False
    return True


def _run(scene, planner: str, validator: str, seed: int, seconds: float) -> dict:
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


def part_planning(seeds: int, rrtstar_time: float, rrtconnect_cap: float) -> None:
    rows = []
    for scene in scenes():
        for planner, seconds in (("RRTConnect", rrtconnect_cap), ("RRTstar", rrtstar_time)):
            for validator in ("certified", "discrete"):
                runs = [_run(scene, planner, validator, seed, seconds) for seed in range(seeds)]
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
    args = ap.parse_args(argv)
    ou.setLogLevel(ou.LOG_NONE)
    seeds, t_star = (3, 0.2) if args.quick else (args.seeds, args.rrtstar_time)
    t0 = perf_counter()
    part_planning(seeds, t_star, args.rrtconnect_cap)
    part_speed(5 if args.quick else 20)
    print(f"\ntotal {perf_counter() - t0:.0f} s", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
