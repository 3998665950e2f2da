"""Planning side by side, in process, on the same scenes and seeds:

* **OMPL alone**: RRTConnect with a shapely validity checker for the real body, OMPL's default
  discrete motion validator at its default resolution, ``simplifySolution``; the result is a
  polyline of poses;
* **OMPL + smoothBSpline**: the same, then OMPL's ``PathSimplifier.smoothBSpline``;
* **ratmotion**: the certified keyframe search (``ratmotion.planning.keyframes.plan_scene``):
  a C2 rational motion certified collision-free.

Reported per method: median planning time, success rate, how many results actually collide
under a dense ground truth (the body placed at poses spaced so that no point moves more than
``GT_STEP`` between them, exact shapely intersection tests), and smoothness: the largest
linear and angular acceleration over [0, 1] with times by arc length (|dx| + r |dphi|, as
the keyframes).  A polyline has unbounded acceleration at its corners ("inf"); the smoothed
path is still a polyline, and its finite-difference value at its own vertices is given in
parentheses.

Run: ``.venv/bin/python benchmarks/bench_plan.py [--quick]``.
"""

from __future__ import annotations

import argparse
import statistics
import sys
from pathlib import Path

import numpy as np

from ratmotion.geometry.certify import figure_hits
from ratmotion.geometry.figures import ObstacleSet, PlanarShape
from ratmotion.motions.planar import pose_to_matrix
from ratmotion.planning import ompl_adapter as oa
from ratmotion.planning.keyframes import keyframe_times, plan_scene
from ratmotion.planning.scene import load_scene

__all__ = ["main"]

ROOT = Path(__file__).resolve().parents[1]
SCENES = ["plan_thin_wall.toml", "plan_narrow.toml", "plan_maze.toml", "plan_cluttered.toml",
          "default.toml"]
GT_STEP = 5e-4


def _polyline_dense(P: np.ndarray, radius: float, step: float) -> np.ndarray:
    """Poses along a polyline (OMPL's SE(2) interpolation) with point displacement <= step."""
    out = [P[:1]]
    for a, b in zip(P[:-1], P[1:]):
        dphi = float(oa.wrap_angle(b[2] - a[2]))
        n = max(1, int(np.ceil((np.hypot(*(b[:2] - a[:2])) + radius * abs(dphi)) / step)))
        s = np.linspace(0, 1, n + 1)[1:, None]
        out.append(np.column_stack([a[:2] + s * (b[:2] - a[:2]), a[2] + s[:, 0] * dphi]))
    return np.concatenate(out)


def _collides(body, obstacles, poses: np.ndarray) -> bool:
    for k in range(0, len(poses), 20000):
        hit, _ = figure_hits(body, obstacles, pose_to_matrix(poses[k:k + 20000]))
        if hit.any():
            return True
    return False


def _motion_collides(body, obstacles, motion, radius: float) -> bool:
    t = np.linspace(0, 1, 4001)
    P = motion.poses(t)
    v = (np.hypot(*np.diff(P[:, :2], axis=0).T) + radius * np.abs(np.diff(P[:, 2]))).max() * 4000
    n = int(min(2_000_000, max(4001, np.ceil(v / GT_STEP))))
    return _collides(body, obstacles, motion.poses(np.linspace(0, 1, n)))


def _fd_accel(P: np.ndarray, radius: float) -> tuple[float, float]:
    """Finite-difference accelerations at the vertices with arc-length times on [0, 1]."""
    if len(P) < 3:
        return 0.0, 0.0
    t = keyframe_times(P, radius)
    v = np.diff(P, axis=0) / np.diff(t)[:, None]
    a = np.diff(v, axis=0) / (0.5 * (t[2:] - t[:-2]))[:, None]
    return float(np.hypot(a[:, 0], a[:, 1]).max()), float(np.abs(a[:, 2]).max())


def run_scene(name: str, seeds: list[int], time_limit: float) -> dict:
    scene = load_scene(ROOT / "scenes" / name)
    body = PlanarShape.from_shape(scene.body)
    obstacles = ObstacleSet.from_shapes(scene.obstacles)
    radius = oa.body_radius(body)
    checker = oa.PlanarChecker(body, obstacles, 0.0, step=1.0)
    rows = {"ompl": [], "bspline": [], "ratmotion": []}
    for seed in seeds:
        oa.set_seed(seed)
        st, poly, smooth, sec = oa.plan_baseline(checker, scene.bounds, scene.plan.start,
                                                 scene.plan.goal, time_limit=time_limit, smooth=False)
        oa.set_seed(seed)
        st2, poly2, smooth2, sec2 = oa.plan_baseline(checker, scene.bounds, scene.plan.start,
                                                     scene.plan.goal, time_limit=time_limit, smooth=True)
        for key, ok, path, secs in (("ompl", st == "exact", poly, sec),
                                    ("bspline", st2 == "exact", smooth2, sec2)):
            if not ok:
                rows[key].append((secs, False, None, None))
                continue
            P = path.copy()
            P[:, 2] = oa.unwrap_from(P[0, 2], P[:, 2])
            col = _collides(body, obstacles, _polyline_dense(path, radius, GT_STEP))
            rows[key].append((secs, True, col, _fd_accel(P, radius)))
        _, res = plan_scene(scene, seed=seed, time_limit=time_limit)
        if res.verdict != "free":
            rows["ratmotion"].append((res.seconds, False, None, None))
            continue
        m = res.motion
        t = np.linspace(0, 1, 20001)
        acc = (float(np.hypot(*m.acceleration(t).T).max()), float(np.abs(m.angular_acceleration(t)).max()))
        rows["ratmotion"].append((res.seconds, True, _motion_collides(body, obstacles, m, radius), acc))
    return rows


def _fmt(rows: list, key: str) -> str:
    ok = [r for r in rows if r[1]]
    med = statistics.median(r[0] for r in rows)
    col = sum(1 for r in ok if r[2])
    if ok:
        la = max(r[3][0] for r in ok)
        aa = max(r[3][1] for r in ok)
        acc = (f"{la:10.3g} {aa:10.3g}" if key == "ratmotion"
               else f"{'inf':>10} {'inf':>10}  ({la:.3g}, {aa:.3g} discrete)")
    else:
        acc = "-"
    return f"{key:10s} {med * 1e3:9.1f} ms  {len(ok)}/{len(rows)} ok  {col} colliding  {acc}"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="2 seeds instead of 5")
    ap.add_argument("--time-limit", type=float, default=10.0)
    ap.add_argument("--scene", action="append", choices=SCENES, help="only these scenes")
    args = ap.parse_args(argv)
    seeds = [0, 1] if args.quick else [0, 1, 2, 3, 4]
    print(f"planning benchmark: RRTConnect, seeds {seeds}, ground truth step {GT_STEP}")
    print(f"{'method':10s} {'median':>12s}  success  colliding  max |a| lin / ang")
    ratios = []
    for name in args.scene or SCENES:
        rows = run_scene(name, seeds, args.time_limit)
        print(f"-- {name}")
        for key in ("ompl", "bspline", "ratmotion"):
            print("  " + _fmt(rows[key], key))
        ratios.append(statistics.median(r[0] for r in rows["ratmotion"])
                      / statistics.median(r[0] for r in rows["ompl"]))
    print(f"ratmotion / OMPL-alone median time ratio per scene: "
          + ", ".join(f"{r:.2f}" for r in ratios))
    return 0


if __name__ == "__main__":
    sys.exit(main())
