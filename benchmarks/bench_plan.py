"""Planning side by side, in process, on every bundled planning scene and the same seeds:

* **baseline** (uncertified): OMPL's RRTConnect with a validity checker for the real body
  (shapely planar, python-fcl spatial), OMPL's default discrete motion validator at its
  default resolution, ``simplifySolution``, ``PathSimplifier.smoothBSpline``, then a C2 cubic
  spline (scipy ``CubicSpline``, not-a-knot ends) through the smoothed states at chord-length
  parameters (chord ``|dx| + r |dphi|``, ``r`` the body's circumradius; spatially ``r`` times
  the rotation angle; quaternions componentwise after sign alignment, normalized);
* **ratmotion**: the certified keyframe search (``ratmotion.planning.planner.keyframes.plan_scene``):
  a C2 rational motion certified collision-free;
* with ``--compare REV``: the keyframe search of git revision REV as well (its
  ``planning/keyframes.py`` loaded as a module beside the current one), e.g. to compare with
  the code before a change in the same run.

Quality figures, computed here from dense samples (20001 parameter values) of each result,
never taken from the search's own report: keyframes (ratmotion) or states (baseline), the
vertex count of ratmotion's simplified polyline, control positions, the reference point's
path length ``L``, the dimensionless peak acceleration ``max|p''| T^2 / L`` (``T`` the time
range; invariant under uniform time scaling), the peak speed ratio ``max|p'| / min|p'|`` and the
clearance (ratmotion: the certified bound; baseline: the smallest sampled distance).  A result
collides when the body at dense poses (no body point moving more than ``GT_STEP`` between
neighbours planar, 4001 poses spatial) touches an obstacle.  Ratios are ratmotion over the
baseline, per scene the median over seeds (peak accelerations below ``ACC_FLOOR`` = 1 count as
1, so that two near-straight paths tie); the summary gives the median over scenes.

With ``--generated`` the scenes are those of ``benchmarks/gen_scenes.py`` (fixed, seeded),
one run each with the scene's own seed for both methods, and a table of every scene: the
peak-acceleration ratio and length ratio against the baseline, keyframes / polyline vertices
and the planning time over OMPL's plan + ``simplifySolution`` alone (the same seed), with
medians and 90th percentiles.

Run: ``.venv/bin/python benchmarks/bench_plan.py [--quick] [--compare REV] [--generated]``.
"""

from __future__ import annotations

import argparse
import importlib.util
import statistics
import subprocess
import sys
import tempfile
import types
from pathlib import Path
from time import perf_counter

import numpy as np
import shapely
from scipy.interpolate import CubicSpline

from ratmotion.geometry.certify import figure_hits
from ratmotion.geometry.figures import place_shape
from ratmotion.motions.planar import pose_to_matrix
from ratmotion.planning.scene import convert
from ratmotion.planning.planner import validity
from ratmotion.planning.planner import ompl_adapter as oa
from ratmotion.planning.planner import keyframes as kf_now
from ratmotion.planning.scene.loader import load_scene

__all__ = ["main", "path_quality"]

ROOT = Path(__file__).resolve().parents[1]
SCENES = ["plan_thin_wall.toml", "plan_narrow.toml", "plan_maze.toml", "plan_cluttered.toml",
          "default.toml", "plan_spatial_window.toml", "plan_spatial_pillars.toml"]
GT_STEP = 5e-4
SAMPLES = 20001
#: Peak accelerations below this count as this in ratios (a straight path at constant speed has
#: 0; 1 is less than one speed change of L / T over the time T): near-straight paths tie.
ACC_FLOOR = 1.0


def path_quality(t: np.ndarray, vel: np.ndarray, acc: np.ndarray) -> dict:
    """Length, dimensionless peak acceleration and speed ratio of a reference-point path from
    samples of its velocity (n, d) and acceleration (n, d) at increasing ``t`` (n,)."""
    speed = np.linalg.norm(vel, axis=1)
    L = float(np.sum(0.5 * (speed[1:] + speed[:-1]) * np.diff(t)))
    T = float(t[-1] - t[0])
    amax = float(np.linalg.norm(acc, axis=1).max())
    smin = float(speed.min())
    return {"length": L, "peak_acc": amax * T**2 / L if L > 0 else float("inf"),
            "speed_ratio": float(speed.max()) / smin if smin > 0 else float("inf")}


def _spatial_result(*args, **kw):
    from ratmotion.motions.spatial import interpolate_spatial

    return interpolate_spatial(*args, **kw)


def _load_ref(rev: str):
    """The keyframes module of git revision ``rev`` (imported under another name).  Names it
    takes from ``ompl_adapter`` that now live in ``validity`` or ``convert`` (the checkers, the
    body radius) are found through one namespace of the three modules."""
    src = subprocess.run(["git", "-C", str(ROOT), "show", f"{rev}:planning/keyframes.py"],
                         check=True, capture_output=True, text=True).stdout
    shim = types.ModuleType("ratmotion.planning._ompl_ref")
    for m in (convert, validity, oa):
        shim.__dict__.update({k: v for k, v in vars(m).items() if not k.startswith("__")})
    sys.modules[shim.__name__] = shim
    src = (src.replace("from ratmotion.planning import ompl_adapter as oa",
                       "import ratmotion.planning._ompl_ref as oa")
           .replace("from ratmotion.planning.planner.ompl_adapter import", "from ratmotion.planning._ompl_ref import"))
    # interpolate_spatial returned the motion before it returned an InterpolationResult
    shim.interpolate_spatial = lambda *a, **k: _spatial_result(*a, **k).motion
    src = src.replace("from ratmotion.motions.spatial import interpolate_spatial",
                      "from ratmotion.planning._ompl_ref import interpolate_spatial")
    tmp = Path(tempfile.mkdtemp()) / "keyframes_ref.py"
    tmp.write_text(src)
    spec = importlib.util.spec_from_file_location(f"ratmotion.planning._keyframes_ref_{rev}", tmp)
    mod = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = mod
    spec.loader.exec_module(mod)
    return mod


class _World:
    """Ground truth for one scene: collisions and distances of the real body at poses."""

    def __init__(self, scene) -> None:
        self.space = scene.space
        body, obstacles = convert.scene_geometry(scene)
        self.radius = convert.body_radius(body)
        if scene.space == "planar":
            self.body, self.obstacles = body, obstacles
            self.checker = validity.PlanarChecker(body, obstacles, 0.0, step=1.0)
        else:
            from ratmotion.geometry.exact_scene import ExactScene

            self.exact = ExactScene(body, obstacles)
            self.checker = validity.SpatialChecker(body, obstacles, 0.0, step=1.0)

    def collides(self, poses: np.ndarray) -> bool:
        if self.space == "planar":
            for k in range(0, len(poses), 20000):
                hit, _ = figure_hits(self.body, self.obstacles, pose_to_matrix(poses[k:k + 20000]))
                if hit.any():
                    return True
            return False
        from ratmotion.motions.spatial import pose_to_matrix as pm3

        return any(self.exact.hits(m) for m in pm3(poses))

    def distance(self, poses: np.ndarray) -> float:
        if self.space == "planar":
            if not len(self.obstacles):
                return float("inf")
            geoms, rad = place_shape(self.body, pose_to_matrix(poses[::10]))
            d = [shapely.distance(geoms, c) - rad - r
                 for c, r in zip(self.obstacles.cores, self.obstacles.radii)]
            return float(np.min(d))
        from ratmotion.motions.spatial import pose_to_matrix as pm3

        return float(min(self.exact.min_distance(m) for m in pm3(poses[::20])))

    def dense(self, pose_fn, t0: float, t1: float) -> np.ndarray:
        """Poses at parameters spaced so that no body point moves more than GT_STEP (planar;
        estimated from 4001 samples) or at 4001 parameters (spatial)."""
        t = np.linspace(t0, t1, 4001)
        P = pose_fn(t)
        if self.space != "planar":
            return P
        step = (np.hypot(*np.diff(P[:, :2], axis=0).T) + self.radius * np.abs(np.diff(P[:, 2]))).max()
        n = int(min(2_000_000, max(4001, np.ceil(step * 4000 / GT_STEP))))
        return pose_fn(np.linspace(t0, t1, n))


def _baseline_spline(P: np.ndarray, space: str, radius: float):
    """C2 cubic spline through states P at chord-length parameters on [0, 1]."""
    P = P.copy()
    if space == "planar":
        P[:, 2] = oa.unwrap_from(P[0, 2], P[:, 2])
        step = np.hypot(*np.diff(P[:, :2], axis=0).T) + radius * np.abs(np.diff(P[:, 2]))
    else:
        q = P[:, 3:] / np.linalg.norm(P[:, 3:], axis=1, keepdims=True)
        for i in range(1, len(q)):
            if np.dot(q[i], q[i - 1]) < 0:
                q[i] = -q[i]
        P[:, 3:] = q
        ang = 2 * np.arccos(np.clip(np.abs(np.sum(q[1:] * q[:-1], axis=1)), 0, 1))
        step = np.linalg.norm(np.diff(P[:, :3], axis=0), axis=1) + radius * ang
    keep = np.concatenate([[True], step > 1e-12])
    P, s = P[keep], np.concatenate([[0.0], np.cumsum(step[step > 1e-12])])
    s = s / s[-1]
    cs = CubicSpline(s, P, bc_type="not-a-knot" if len(s) >= 4 else "natural")

    def poses(t):
        out = cs(t)
        if space != "planar":
            out[:, 3:] /= np.linalg.norm(out[:, 3:], axis=1, keepdims=True)
        return out

    dim = 2 if space == "planar" else 3
    return poses, (lambda t: cs(t, 1)[:, :dim]), (lambda t: cs(t, 2)[:, :dim]), len(P)


def _run_baseline(world: _World, scene, seed: int, time_limit: float) -> dict:
    oa.set_seed(seed)
    t0 = perf_counter()
    st, poly, smooth, _ = oa.plan_baseline(world.checker, scene.bounds, scene.plan.start,
                                           scene.plan.goal, time_limit=time_limit, smooth=True)
    if st != "exact":
        return {"ok": False, "seconds": perf_counter() - t0}
    poses, vel, acc, n = _baseline_spline(smooth, scene.space, world.radius)
    seconds = perf_counter() - t0
    t = np.linspace(0, 1, SAMPLES)
    q = path_quality(t, vel(t), acc(t))
    dense = world.dense(poses, 0.0, 1.0)
    q.update(ok=True, seconds=seconds, keyframes=n, control=n, polyline=len(poly),
             collides=world.collides(dense), clearance=world.distance(dense))
    return q


def _run_ratmotion(mod, world: _World, scene, seed: int, time_limit: float) -> dict:
    _, res = mod.plan_scene(scene, seed=seed, time_limit=time_limit)
    if res.verdict != "free":
        return {"ok": False, "seconds": res.seconds}
    m = res.motion
    a, b = m.t_range
    t = np.linspace(a, b, SAMPLES)
    q = path_quality(t, m.velocity(t), m.acceleration(t))
    dense = world.dense(m.poses, a, b)
    md = res.min_distance
    q.update(ok=True, seconds=res.seconds, keyframes=len(res.keyframes), control=len(m.control),
             polyline=len(res.polyline), collides=world.collides(dense),
             clearance=float(md) if md is not None else float("inf"),
             control_array=np.array(m.control))
    return q


def _med(rows: list, key: str) -> float:
    vals = [r[key] for r in rows if r["ok"]]
    return statistics.median(vals) if vals else float("nan")


def _pct(vals: list, q: float) -> float:
    v = [x for x in vals if np.isfinite(x)]
    return float(np.percentile(v, q)) if v else float("nan")


def generated(time_limit: float) -> int:
    """The ``--generated`` table (module docstring)."""
    sys.path.insert(0, str(ROOT / "benchmarks"))
    import gen_scenes

    out = Path(tempfile.mkdtemp())
    rows = []
    print("planning on generated scenes: RRTConnect, the scene's seed, ground truth step "
          f"{GT_STEP}")
    print(f"{'scene':22s} {'ok':>3s} {'coll':>4s} {'acc_ratio':>9s} {'len_ratio':>9s} "
          f"{'kf':>4s} {'poly':>4s} {'kf/poly':>7s} {'ms':>8s} {'ompl_ms':>8s} {'t_ratio':>7s} "
          f"{'clear':>7s}")
    for path in gen_scenes.write(out):
        scene = load_scene(path)
        world = _World(scene)
        seed = scene.plan.seed
        oa.set_seed(seed)
        st, _, _, ompl_s = oa.plan_baseline(world.checker, scene.bounds, scene.plan.start,
                                            scene.plan.goal, time_limit=time_limit)
        b = _run_baseline(world, scene, seed, time_limit)
        r = _run_ratmotion(kf_now, world, scene, seed, time_limit)
        row = {"name": path.stem, "ok": r["ok"] and b["ok"], "r": r, "b": b}
        if row["ok"]:
            row["acc"] = max(r["peak_acc"], ACC_FLOOR) / max(b["peak_acc"], ACC_FLOOR)
            row["len"] = r["length"] / b["length"]
            row["kf"] = r["keyframes"] / r["polyline"]
            row["time"] = r["seconds"] / ompl_s if st == "exact" else float("nan")
            print(f"{path.stem:22s} {'yes':>3s} {'YES' if r['collides'] else 'no':>4s} "
                  f"{row['acc']:9.3f} {row['len']:9.3f} {r['keyframes']:4d} {r['polyline']:4d} "
                  f"{row['kf']:7.2f} {r['seconds'] * 1e3:8.1f} {ompl_s * 1e3:8.1f} "
                  f"{row['time']:7.2f} {r['clearance']:7.3g}")
        else:
            print(f"{path.stem:22s} {'no':>3s}  ratmotion {'ok' if r['ok'] else 'failed'}, "
                  f"baseline {'ok' if b['ok'] else 'failed'}")
        rows.append(row)
    ok = [r for r in rows if r["ok"]]
    print(f"== {len(ok)}/{len(rows)} scenes solved by both; "
          f"{sum(1 for r in ok if r['r']['collides'])} ratmotion motions collide")
    for key, what in (("acc", "peak-acc ratio"), ("len", "length ratio"),
                      ("kf", "keyframes / polyline vertices"), ("time", "plan time / OMPL")):
        vals = [r[key] for r in ok]
        print(f"  {what:30s} median {_pct(vals, 50):.3f}  p90 {_pct(vals, 90):.3f}")
    return 0


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="2 seeds instead of 5")
    ap.add_argument("--time-limit", type=float, default=10.0)
    ap.add_argument("--scene", action="append", choices=SCENES, help="only these scenes")
    ap.add_argument("--compare", metavar="REV", help="also run keyframes.py of git revision REV")
    ap.add_argument("--generated", action="store_true",
                    help="the scenes of benchmarks/gen_scenes.py, one seed each")
    args = ap.parse_args(argv)
    if args.generated:
        return generated(args.time_limit)
    seeds = [0, 1] if args.quick else [0, 1, 2, 3, 4]
    methods = {"ratmotion": kf_now}
    if args.compare:
        methods[f"ref {args.compare}"] = _load_ref(args.compare)
    print(f"planning benchmark: RRTConnect, seeds {seeds}, ground truth step {GT_STEP}")
    head = (f"{'method':14s} {'ms':>8s} {'ok':>4s} {'coll':>4s} {'kf':>5s} {'poly':>5s} "
            f"{'ctrl':>5s} {'length':>8s} {'peak_acc':>9s} {'spd_ratio':>9s} {'clear':>8s}")
    summary: dict[str, dict[str, list]] = {k: {"acc": [], "len": [], "kf": [], "time": []}
                                           for k in methods}
    determinism = {}
    for name in args.scene or SCENES:
        scene = load_scene(ROOT / "scenes" / name)
        world = _World(scene)
        rows = {"baseline": []} | {k: [] for k in methods}
        ompl_seconds = []
        for seed in seeds:
            oa.set_seed(seed)  # OMPL's plan + simplifySolution alone: the time reference
            st, _, _, ompl_s = oa.plan_baseline(world.checker, scene.bounds, scene.plan.start,
                                                scene.plan.goal, time_limit=args.time_limit)
            ompl_seconds.append(ompl_s if st == "exact" else float("nan"))
            rows["baseline"].append(_run_baseline(world, scene, seed, args.time_limit))
            for key, mod in methods.items():  # interleaved, so machine load hits all alike
                rows[key].append(_run_ratmotion(mod, world, scene, seed, args.time_limit))
        # determinism: seed 0 again
        again = _run_ratmotion(kf_now, world, scene, seeds[0], args.time_limit)
        first = rows["ratmotion"][0]
        determinism[name] = bool(first["ok"] and again["ok"]
                                 and np.array_equal(first["control_array"], again["control_array"]))
        print(f"-- {name}\n  {head}")
        for key, rs in rows.items():
            n_ok = sum(r["ok"] for r in rs)
            col = sum(1 for r in rs if r["ok"] and r["collides"])
            med_ms = statistics.median(r["seconds"] for r in rs) * 1e3
            print(f"  {key:14s} {med_ms:8.1f} {n_ok:>2d}/{len(rs)} {col:>4d} "
                  f"{_med(rs, 'keyframes'):5.0f} {_med(rs, 'polyline'):5.0f} "
                  f"{_med(rs, 'control'):5.0f} {_med(rs, 'length'):8.3f} "
                  f"{_med(rs, 'peak_acc'):9.3g} {_med(rs, 'speed_ratio'):9.3g} "
                  f"{_med(rs, 'clearance'):8.3g}")
        base = rows["baseline"]
        for key in methods:
            rs = rows[key]
            acc = statistics.median(max(r["peak_acc"], ACC_FLOOR) / max(b["peak_acc"], ACC_FLOOR)
                                    for r, b in zip(rs, base) if r["ok"] and b["ok"])
            ln = statistics.median(r["length"] / b["length"] for r, b in zip(rs, base)
                                   if r["ok"] and b["ok"])
            kfr = statistics.median(r["keyframes"] / r["polyline"] for r in rs if r["ok"])
            tm = statistics.median(r["seconds"] for r in rs)
            t_ratio = _pct([r["seconds"] / o for r, o in zip(rs, ompl_seconds) if r["ok"]], 50)
            summary[key].setdefault("t_ratio", []).append(t_ratio)
            summary[key]["acc"].append(acc)
            summary[key]["len"].append(ln)
            summary[key]["kf"].append(kfr)
            summary[key]["time"].append(tm)
            print(f"  {key}: peak_acc / baseline {acc:.3g}, length / baseline {ln:.3f}, "
                  f"keyframes / polyline vertices {kfr:.2f}, plan time / OMPL plan + simplify "
                  f"{t_ratio:.2f} (OMPL {_pct(ompl_seconds, 50) * 1e3:.1f} ms)")
    print("== medians over scenes")
    for key, s in summary.items():
        print(f"  {key:14s} peak_acc ratio {statistics.median(s['acc']):.3g}, length ratio "
              f"{statistics.median(s['len']):.3f}, keyframes / polyline "
              f"{statistics.median(s['kf']):.2f}, plan time / OMPL plan + simplify "
              f"{_pct(s['t_ratio'], 50):.2f} (p90 {_pct(s['t_ratio'], 90):.2f})")
    if len(methods) > 1:
        ref = [k for k in methods if k != "ratmotion"][0]
        ratio = [a / b for a, b in zip(summary["ratmotion"]["time"], summary[ref]["time"])]
        print(f"  planning time ratmotion / {ref} per scene: "
              + ", ".join(f"{r:.2f}" for r in ratio))
    print("  deterministic for seed " + str(seeds[0]) + ": "
          + ", ".join(f"{k.split('.')[0]} {'yes' if v else 'NO'}" for k, v in determinism.items()))
    return 0


if __name__ == "__main__":
    sys.exit(main())
