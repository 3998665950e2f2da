"""Certified planar check and swept area against sampling, side by side, in process.

Part 1: ``certify_planar`` against checking 1000 evenly spaced poses (placed with one
``shapely.transform`` call, queried with one ``STRtree.query(..., 'intersects')``) on the same
scenes: free space, near contact (obstacles 1e-3 outside a certified outer bound of the swept
area, so truly free) and two colliding kinds that sampling can miss (thin walls of width 1e-3
across the path; shallow contacts 1e-3 deep inside a certified inner bound).  Obstacle counts
10 to 10,000.  Misses: colliding scenes reported free.

Part 1b: the clearance bound with and without refinement (``clearance_gap = 0.01``) against
the distance sampled at 20,001 poses, on the free scenes of part 1.

Part 2: ``swept_area`` to a 1 % and a 0.1 % gap for a 10-segment motion of a 12-gon, beside
the union of N evenly spaced sampled poses alone (which bounds nothing) with N the smallest
N (found by bisection, to 1 %) whose union area reaches the same inner accuracy (area >= our
lower bound).

Run: ``.venv/bin/python benchmarks/bench_certify_planar.py [--quick]``.
"""

from __future__ import annotations

import argparse
import statistics
import sys
from time import perf_counter

import numpy as np
import shapely

from ratmotion.geometry.certify import certify_planar
from ratmotion.geometry.figures import ObstacleSet, PlanarShape, place_shape
from ratmotion.geometry.sweep import swept_area
from ratmotion.motions.interpolate import interpolate_poses

__all__ = ["main"]


def _motion(seed: int = 0):
    rng = np.random.default_rng(seed)
    x = np.linspace(1.0, 19.0, 11)
    y = np.linspace(1.0, 19.0, 11) + rng.uniform(-1.5, 1.5, 11) * np.r_[0, np.ones(9), 0]
    phi = np.cumsum(rng.uniform(0.2, 0.7, 11))
    return interpolate_poses(np.column_stack([x, y, phi])).motion


def _timeit(fn, repeat: int):
    ts, out = [], None
    for _ in range(repeat):
        t0 = perf_counter()
        out = fn()
        ts.append(perf_counter() - t0)
    return statistics.median(ts), out


def sampling_check(motion, body: PlanarShape, obstacles: ObstacleSet, n: int = 1000) -> bool:
    """True if any of n evenly spaced poses intersects an obstacle (vectorized shapely)."""
    t = np.linspace(*motion.t_range, n)
    placed, rad = place_shape(body, motion.matrices(t))
    if body.is_circle or obstacles.max_radius > 0:
        i, j = obstacles.tree.query(placed, predicate="dwithin", distance=rad + obstacles.max_radius)
        return bool(np.any(shapely.distance(placed[i], obstacles.cores[j]) <= rad[i] + obstacles.radii[j]))
    return bool(obstacles.tree.query(placed, predicate="intersects").size)


def sampling_clearance(motion, body: PlanarShape, obstacles: ObstacleSet, n: int = 1000) -> float:
    """The smallest distance of n evenly spaced poses to the obstacles (vectorized shapely: one
    nearest-core query, then the circles that could be nearer): the sampling counterpart of the
    certified clearance bound (an estimate from above, not a bound)."""
    t = np.linspace(*motion.t_range, n)
    placed, rad = place_shape(body, motion.matrices(t))
    i, j = obstacles.tree.query_nearest(placed)
    dc = np.full(n, np.inf)
    np.minimum.at(dc, i, shapely.distance(placed[i], obstacles.cores[j]))
    if obstacles.max_radius > 0:
        i, j = obstacles.tree.query(placed, predicate="dwithin", distance=dc + obstacles.max_radius)
    return float((shapely.distance(placed[i], obstacles.cores[j]) - obstacles.radii[j] - rad[i]).min())


def _field(rng, n, keep_out: shapely.Geometry) -> list:
    """n random small squares in [0, 20]^2 (size ~ 0.02..0.12 scaled by density), none
    touching ``keep_out``."""
    size = min(0.12, 2.0 / np.sqrt(n))
    out = []
    while len(out) < n:
        m = 2 * (n - len(out)) + 10
        c = rng.uniform(0, 20, (m, 2))
        s = rng.uniform(0.2, 1.0, m) * size
        boxes = shapely.box(c[:, 0] - s, c[:, 1] - s, c[:, 0] + s, c[:, 1] + s)
        ok = ~shapely.intersects(boxes, keep_out)
        out.extend(boxes[ok][: n - len(out)])
    return out


def _boundary_points(region: shapely.Geometry, rng, k: int):
    ring = shapely.orient_polygons(max(shapely.get_parts(region), key=lambda g: g.area)).exterior
    xy = np.asarray(ring.coords)
    seg = rng.integers(0, len(xy) - 1, k)
    f = rng.uniform(0, 1, k)[:, None]
    p = xy[seg] + f * (xy[seg + 1] - xy[seg])
    d = xy[seg + 1] - xy[seg]
    nrm = np.stack([d[:, 1], -d[:, 0]], axis=1) / np.linalg.norm(d, axis=1)[:, None]
    return p, nrm  # outward normals (exterior ring counter-clockwise)


def scenes(motion, body, n_obstacles, rng, n_variants):
    """Yield (kind, truth, obstacles) per scene."""
    inner = swept_area(motion, body, rel_gap=2e-3)  # certified: lower_region inside, upper_region around the sweep
    keep_out = inner.upper_region.buffer(0.2)
    for v in range(n_variants):
        base = _field(rng, n_obstacles, keep_out)
        yield "free", "free", base
        p, nrm = _boundary_points(inner.upper_region, rng, 10)
        r = 0.05
        near = list(shapely.buffer(shapely.points(p + (1e-3 + r) * nrm), r, quad_segs=8))  # inscribed: stays outside
        yield "near-contact", "free", base[: max(0, n_obstacles - 10)] + near
        t = np.sort(rng.uniform(*motion.t_range, 3))
        M = motion.matrices(t)
        walls = []
        for m in M:
            d = m[1:, 1]  # body x axis in the world: wall along the body's y axis, through its centre
            c = m[1:, 0]
            e = np.array([-d[1], d[0]])
            walls.append(shapely.Polygon([c - 5e-4 * d - 2 * e, c + 5e-4 * d - 2 * e, c + 5e-4 * d + 2 * e, c - 5e-4 * d + 2 * e]))
        yield "thin-wall", "collision", base[: max(0, n_obstacles - 3)] + walls
        p, nrm = _boundary_points(inner.lower_region, rng, 3)
        shallow = list(shapely.buffer(shapely.points(p + (r - 1e-3) * nrm), r, quad_segs=8))
        yield "shallow", "collision", base[: max(0, n_obstacles - 3)] + shallow
        # tiny obstacles inside the certified inner bound but between the 1000 sampled poses
        tiny = _between_samples(motion, body, inner.lower_region, rng, 2)
        if tiny:
            yield "between", "collision", base[: max(0, n_obstacles - len(tiny))] + tiny


def _between_samples(motion, body, lower_region, rng, k):
    t = np.linspace(*motion.t_range, 1000)
    union = shapely.union_all(place_shape(body, motion.matrices(t))[0])
    gaps = shapely.difference(lower_region, union.buffer(2e-4))
    parts = [g for g in shapely.get_parts(gaps) if g.area > 0]
    if not parts:
        return []
    out = []
    for g in rng.choice(np.array(parts, dtype=object), size=min(k, len(parts)), replace=False):
        c = np.asarray(shapely.point_on_surface(g).coords[0])
        out.append(shapely.box(*(c - 1e-4), *(c + 1e-4)))
    return out


def part1(quick: bool) -> None:
    motion = _motion()
    body = PlanarShape.from_polygon([[-0.3, -0.15], [0.3, -0.15], [0.3, 0.15], [-0.3, 0.15]])
    counts = (10, 100, 1000) if quick else (10, 100, 1000, 10000)
    variants = 2 if quick else 5
    rng = np.random.default_rng(1)
    print("Part 1: certified check vs 1000 evenly spaced poses (ms; median of 5 interleaved runs per scene, median over scenes)")
    print("  certified: certify_planar with the clearance bound (as `check` runs it); verdict-only:")
    print("  bound_clearance=False (what a planner's motion validator needs); misses: colliding")
    print("  scenes reported free, certified / sampled, of the scenes of that row.  Speed-ups:")
    print("  verdict-only / sampled verdict (like for like), certified / sampled verdict, and on free")
    print("  scenes certified / sampled verdict plus the smallest sampled distance (sampled+d, the")
    print("  sampling counterpart of the clearance bound); bound/d: certified bound over that distance")
    print(f"{'obstacles':>9} {'scene':>13} {'certified':>10} {'verdict':>8} {'sampled':>8} {'sampled+d':>10} "
          f"{'v/s':>6} {'c/s':>6} {'c/(s+d)':>8} {'bound/d':>8} {'verdicts (cert)':>16} {'misses cert/sampled':>20}")
    for n in counts:
        rows: dict[str, dict] = {}
        for kind, truth, obs in scenes(motion, body, n, rng, variants):
            ob = ObstacleSet.from_shapes([PlanarShape.from_geometry(g) for g in obs])
            # interleaved repeats, so that all three see the same machine load
            both = truth == "free"  # the sampled clearance only where a clearance is reported

            def sampled_with_distance():
                return sampling_check(motion, body, ob), sampling_clearance(motion, body, ob)

            runs = [(_timeit(lambda: certify_planar(motion, body, ob), 1),
                     _timeit(lambda: certify_planar(motion, body, ob, bound_clearance=False), 1),
                     _timeit(lambda: sampling_check(motion, body, ob), 1),
                     _timeit(sampled_with_distance, 1) if both else (np.nan, None)) for _ in range(5)]
            tc = statistics.median(r[0][0] for r in runs)
            tv = statistics.median(r[1][0] for r in runs)
            ts = statistics.median(r[2][0] for r in runs)
            td = statistics.median(r[3][0] for r in runs)
            cert, cert_v, hit = runs[0][0][1], runs[0][1][1], runs[0][2][1]
            assert cert_v.verdict == cert.verdict
            r = rows.setdefault(kind, {"tc": [], "tv": [], "ts": [], "td": [], "ratio_d": [], "verdicts": {},
                                       "miss_c": 0, "miss_s": 0, "truth": truth})
            r["tc"].append(tc)
            r["tv"].append(tv)
            r["ts"].append(ts)
            r["td"].append(td)
            if both and cert.verdict == "free":
                d_s = runs[0][3][1][1]
                if not cert.min_distance <= d_s + 1e-12:
                    raise AssertionError(f"{kind}: clearance bound {cert.min_distance} above the sampled {d_s}")
                r["ratio_d"].append(cert.min_distance / d_s)
            r["verdicts"][cert.verdict] = r["verdicts"].get(cert.verdict, 0) + 1
            if truth == "collision":
                r["miss_c"] += cert.verdict == "free"
                r["miss_s"] += not hit
            elif cert.verdict == "collision":
                raise AssertionError(f"{kind}: certified check reported a collision in a free scene")
        for kind, r in rows.items():
            tc, ts = statistics.median(r["tc"]) * 1e3, statistics.median(r["ts"]) * 1e3
            tv = statistics.median(r["tv"]) * 1e3
            td = statistics.median(r["td"]) * 1e3
            verd = ", ".join(f"{k} {v}" for k, v in sorted(r["verdicts"].items()))
            miss = f"{r['miss_c']}/{r['miss_s']} of {len(r['tc'])}" if r["truth"] == "collision" else "-"
            if r["truth"] == "free":
                extra = f"{td:>10.2f} {ts / tv:>5.1f}x {ts / tc:>5.1f}x {td / tc:>7.1f}x {statistics.median(r['ratio_d']):>8.2f}"
            else:
                extra = f"{'-':>10} {ts / tv:>5.1f}x {ts / tc:>5.1f}x {'-':>8} {'-':>8}"
            print(f"{n:>9} {kind:>13} {tc:>10.2f} {tv:>8.2f} {ts:>8.2f} {extra} {verd:>16} {miss:>20}")
        sys.stdout.flush()


def part1b(quick: bool) -> None:
    """The refined clearance bound (``clearance_gap``) on the free scenes of part 1."""
    motion = _motion()
    body = PlanarShape.from_polygon([[-0.3, -0.15], [0.3, -0.15], [0.3, 0.15], [-0.3, 0.15]])
    counts = (10, 1000) if quick else (10, 100, 1000, 10000)
    rng = np.random.default_rng(1)
    t = np.linspace(*motion.t_range, 20001)
    placed, rad = place_shape(body, motion.matrices(t))
    print()
    print("Part 1b: certified clearance bound over the distance sampled at 20,001 poses, unrefined and")
    print("  with clearance_gap = 0.01 (ms: median of 3 runs per scene, medians over 3 scenes)")
    print(f"{'obstacles':>9} {'scene':>13} {'bound/d':>8} {'ms':>7} {'refined/d':>10} {'ms':>7}")
    for n in counts:
        rows: dict[str, list] = {}
        for kind, truth, obs in scenes(motion, body, n, rng, 3):
            if truth != "free":
                continue
            ob = ObstacleSet.from_shapes([PlanarShape.from_geometry(g) for g in obs])
            i, j = ob.tree.query_nearest(placed)
            d = float((shapely.distance(placed[i], ob.cores[j]) - ob.radii[j]).min())
            t0, c0 = _timeit(lambda: certify_planar(motion, body, ob), 3)
            t1, c1 = _timeit(lambda: certify_planar(motion, body, ob, clearance_gap=0.01), 3)
            if not (c0.min_distance <= c1.min_distance <= d + 1e-12):
                raise AssertionError(f"{kind}: refined bound {c1.min_distance} outside [{c0.min_distance}, {d}]")
            rows.setdefault(kind, []).append((c0.min_distance / d, t0, c1.min_distance / d, t1))
        for kind, r in rows.items():
            med = [statistics.median(x[q] for x in r) for q in range(4)]
            print(f"{n:>9} {kind:>13} {med[0]:>8.2f} {med[1] * 1e3:>7.2f} {med[2]:>10.3f} {med[3] * 1e3:>7.2f}")
        sys.stdout.flush()


def _union_area(motion, body, n: int) -> float:
    t = np.linspace(*motion.t_range, n)
    return float(shapely.union_all(place_shape(body, motion.matrices(t))[0]).area)


def _samples_for(motion, body, target: float) -> int:
    """Smallest N (to 1 %) whose union of N evenly spaced poses has area >= target."""
    hi = 64
    while _union_area(motion, body, hi) < target and hi < 2**20:
        hi *= 2
    lo = hi // 2
    while hi - lo > max(1, lo // 100):
        mid = (lo + hi) // 2
        if _union_area(motion, body, mid) >= target:
            hi = mid
        else:
            lo = mid
    return hi


def part2(quick: bool) -> None:
    motion = _motion(3)
    body = PlanarShape.from_geometry(shapely.Polygon(
        0.4 * np.stack([np.cos(np.arange(12) * np.pi / 6), np.sin(np.arange(12) * np.pi / 6)], axis=1)))
    print()
    print("Part 2: swept area of a 12-gon over a 10-segment motion "
          f"({motion.bezier_segments()[1].shape[0]} Bezier segments, degree {motion.degree})")
    print(f"{'gap':>6} {'two-sided (ms)':>15} {'lower':>10} {'upper':>10} {'pieces':>7} {'samples':>8} "
          f"{'N sampled':>10} {'sampled union (ms)':>19} {'ratio':>6}")
    for g in ((1e-2,) if quick else (1e-2, 3e-3, 1e-3)):
        tb, sw = _timeit(lambda: swept_area(motion, body, rel_gap=g), 1 if quick else 3)
        n = _samples_for(motion, body, sw.lower)

        def sampled_union():
            t = np.linspace(*motion.t_range, n)
            return shapely.union_all(place_shape(body, motion.matrices(t))[0]).area

        ts, _ = _timeit(sampled_union, 1 if quick else 3)
        print(f"{g:>6.0e} {tb * 1e3:>15.1f} {sw.lower:>10.5f} {sw.upper:>10.5f} {sw.pieces:>7} {sw.samples:>8} "
              f"{n:>10} {ts * 1e3:>19.1f} {tb / ts:>5.2f}x")


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="fewer obstacle counts and repeats")
    parser.add_argument("--part", type=int, choices=(1, 2), default=None)
    args = parser.parse_args(argv)
    if args.part in (None, 1):
        part1(args.quick)
        part1b(args.quick)
    if args.part in (None, 2):
        part2(args.quick)
    return 0


if __name__ == "__main__":
    sys.exit(main())
