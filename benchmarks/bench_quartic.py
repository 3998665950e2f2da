"""Wagner's C2 quartic scheme on random data, and side by side with the classical scheme.

Data (fixed seed): ``--sets`` random data sets (default 1000) of 6-10 positions, rotation
monotone with steps uniform in (0, 2.5] rad (sign random), uniform times on [0, 1], random
translations in [-5, 5]^2, start angle in [-3, 3].

Part 1: the share of sets for which scheme "quartic" returns a valid motion (degree 4, all
weights > 0, every position interpolated to 1e-9, no loop: the turning over each given segment
equals Delta phi), how the lambda factors were found (eq. 31 directly, under the sign
constraint, by the velocity repair), and the errors; also with ``frame_independent=True``.

Part 2 (the first ``--compare`` sets where both schemes succeed): degree, number of control
positions, area swept by a rectangle 1 x 0.5 centred at the body origin (union of the figure
at 400 evenly spaced times, shapely), maximal |phi''| on 2000 evenly spaced times.

Run: ``.venv/bin/python benchmarks/bench_quartic.py [--sets N] [--compare M] [--quick]``.
"""

from __future__ import annotations

import argparse
import collections
import statistics
import sys
from time import perf_counter

import numpy as np
import shapely

from ratmotion.errors import InterpolationError
from ratmotion.motions.quartic import interpolate_quartic, quartic_construction

__all__ = ["main", "random_sets", "valid_motion"]

FIGURE = np.array([[-0.5, -0.25], [0.5, -0.25], [0.5, 0.25], [-0.5, 0.25]])


def random_sets(n_sets: int, seed: int = 20261213) -> list[np.ndarray]:
    """The benchmark's data sets: (n+1, 3) poses with 6-10 positions."""
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(n_sets):
        n_pos = int(rng.integers(6, 11))
        steps = np.maximum(rng.uniform(0.0, 2.5, n_pos - 1), 1e-3)
        phi = rng.uniform(-3, 3) + rng.choice([-1.0, 1.0]) * np.concatenate([[0.0], np.cumsum(steps)])
        out.append(np.column_stack([rng.uniform(-5, 5, (n_pos, 2)), phi]))
    return out


def valid_motion(motion, poses: np.ndarray, times: np.ndarray) -> bool:
    """Independent validity check of a returned motion (see the module docstring)."""
    if motion.degree != 4 or not np.all(motion.weights > 0):
        return False
    m = motion.matrices(times)
    err = max(
        np.abs(m[:, 1, 0] - poses[:, 0]).max(),
        np.abs(m[:, 2, 0] - poses[:, 1]).max(),
        np.abs(m[:, 1, 1] - np.cos(poses[:, 2])).max(),
        np.abs(m[:, 2, 1] - np.sin(poses[:, 2])).max(),
    )
    if err > 1e-9:
        return False
    s = np.linspace(0.0, 1.0, 201)
    ts = times[:-1, None] + s[None, :] * np.diff(times)[:, None]
    mm = motion.matrices(ts)
    ang = np.unwrap(np.arctan2(mm[..., 2, 1], mm[..., 1, 1]), axis=1)
    return bool(np.all(np.abs((ang[:, -1] - ang[:, 0]) - np.diff(poses[:, 2])) < 1e-8))


def swept_area(motion, n: int = 400) -> float:
    """Area of the union of the figure at n evenly spaced times (an inner approximation)."""
    a, b = motion.t_range
    pts = motion.transform_points(np.linspace(a, b, n), FIGURE)  # (n, 4, 2)
    return float(shapely.union_all(shapely.polygons(pts)).area)


def max_angular_acceleration(motion, n: int = 2000) -> float:
    a, b = motion.t_range
    return float(np.abs(motion.angular_acceleration(np.linspace(a, b, n))).max())


def part1(sets: list[np.ndarray], frame_independent: bool) -> None:
    how: collections.Counter = collections.Counter()
    errors: collections.Counter = collections.Counter()
    ok = 0
    estimates: collections.Counter = collections.Counter()
    inserted: list[int] = []
    sig: list[float] = []
    t0 = perf_counter()
    for p in sets:
        t = np.linspace(0.0, 1.0, p.shape[0])
        try:
            con = quartic_construction(p, t, frame_independent=frame_independent)
            res = interpolate_quartic(p, t, frame_independent=frame_independent)
        except InterpolationError as exc:
            key = str(exc).split("): ", 1)[-1].split(";")[0][:70]
            errors[key] += 1
            continue
        if valid_motion(res.motion, p, t):
            ok += 1
            how[con.lambda_how] += 1
            estimates[con.estimate] += 1
            inserted.append(len(res.inserted))
            if con.lambda_how == "velocity":
                sig.append(float(np.abs(np.log(con.velocity_scale)).max()))
        else:
            errors["returned an invalid motion"] += 1
    dt = perf_counter() - t0
    label = "quartic, frame_independent=True" if frame_independent else "quartic (spline estimate, eq. 23)"
    print(f"\n{label}: valid motions {ok}/{len(sets)} = {100.0 * ok / len(sets):.1f} %  ({dt:.1f} s)")
    print("  lambda found by: " + ", ".join(f"{k} {v}" for k, v in sorted(how.items())))
    print("  velocity estimate: " + ", ".join(f"{k} {v}" for k, v in sorted(estimates.items())))
    if inserted:
        print(f"  inserted positions per set: mean {statistics.mean(inserted):.2f}, max {max(inserted)}")
    if sig:
        q = np.exp(np.percentile(sig, [50, 90, 100]))
        print(f"  velocity repair, largest factor per set (max(sigma, 1/sigma)): median {q[0]:.2f}, "
              f"90 % {q[1]:.2f}, max {q[2]:.2f}")
    for k, v in errors.most_common():
        print(f"  error x{v}: {k}")


def part0(sets: list[np.ndarray]) -> None:
    """The paper's own lambda (eq. 31 or its sign-constrained version) on the data after the
    insertions of eqs. 18 and 24, without the velocity repair or repair insertions."""
    from ratmotion.motions.quartic import estimate_spline, insert_positions, lambda_system, nearest_lambdas

    c: collections.Counter = collections.Counter()
    for p in sets:
        t = np.linspace(0.0, 1.0, p.shape[0])
        try:
            aug = insert_positions(p, t, estimate_spline(p, t))
        except InterpolationError:
            c["insertion failed"] += 1
            continue
        _, _, how = nearest_lambdas(lambda_system(aug.poses[:, 2], aug.times, aug.velocities[:, 2]))
        c[how] += 1
    n = len(sets)
    pct = {k: 100.0 * v / n for k, v in c.items()}
    print("\npaper's lambda alone (eqs. 27-31 after the insertions of eqs. 18, 24; no repair):")
    print(f"  eq. 31 positive {pct.get('nearest', 0):.1f} %, "
          f"sign-constrained {pct.get('constrained', 0):.1f} %, "
          f"no same-sign lambda {pct.get('none', 0):.1f} %")


def part2(sets: list[np.ndarray], n_compare: int) -> None:
    from ratmotion.motions.interpolate import interpolate_poses

    rows = []
    for p in sets:
        if len(rows) >= n_compare:
            break
        t = np.linspace(0.0, 1.0, p.shape[0])
        try:
            q = interpolate_quartic(p, t).motion
        except InterpolationError:
            continue
        c = interpolate_poses(p, t, scheme="classical").motion
        rows.append(
            (
                q.degree, c.degree,
                q.control.shape[0], c.control.shape[0],
                swept_area(q), swept_area(c),
                max_angular_acceleration(q), max_angular_acceleration(c),
            )
        )
    r = np.array(rows, dtype=float)
    print(f"\nquartic vs classical on the first {len(rows)} sets where quartic succeeds")
    print(f"  {'':34s}{'quartic':>12s}{'classical':>12s}")
    print(f"  {'degree':34s}{r[:, 0].mean():12.0f}{r[:, 1].mean():12.0f}")
    print(f"  {'control positions (mean)':34s}{r[:, 2].mean():12.1f}{r[:, 3].mean():12.1f}")
    area = "swept area of 1 x 0.5 rectangle"
    print(f"  {area:34s}{np.median(r[:, 4]):12.2f}{np.median(r[:, 5]):12.2f}  (median)")
    print(f"  {'max |phi double dot|':34s}{np.median(r[:, 6]):12.1f}{np.median(r[:, 7]):12.1f}  (median)")
    ratio_area = r[:, 4] / r[:, 5]
    ratio_acc = r[:, 6] / r[:, 7]
    print(f"  area quartic/classical: median {np.median(ratio_area):.3f}, "
          f"quartic smaller in {100 * np.mean(ratio_area < 1):.0f} % of sets")
    print(f"  max |phi''| quartic/classical: median {np.median(ratio_acc):.3f}, "
          f"quartic smaller in {100 * np.mean(ratio_acc < 1):.0f} % of sets")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sets", type=int, default=1000)
    ap.add_argument("--compare", type=int, default=200)
    ap.add_argument("--quick", action="store_true", help="100 sets, 50 compared")
    args = ap.parse_args(argv)
    n_sets, n_cmp = (100, 50) if args.quick else (args.sets, args.compare)
    sets = random_sets(n_sets)
    print(f"Wagner's quartic scheme: {n_sets} random sets (6-10 positions, monotone steps up to "
          "2.5 rad, uniform times)")
    part0(sets)
    part1(sets, frame_independent=False)
    part1(sets, frame_independent=True)
    part2(sets, n_cmp)
    return 0


if __name__ == "__main__":
    sys.exit(main())
