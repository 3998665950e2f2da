"""Frame independence, recovery and monotonicity in starts of the spherical four-bar synthesis
(ASME 1998, problem 2; ``ratmotion.motions.fourbar_synthesis.synthesize_fourbar``).

Data: the generator of ``tests/test_fourbar_frames.py`` (``random_cases``): ``--cases`` random
linkages (link angles uniform in [5, 85] degrees, random fixed and body frames), 10 positions
on one branch piece, exact and moved by 0.001 rad in image space; a random body-frame and a
random fixed-frame rotation per case.

Part 1, noisy data: the linkage for the displacements as given and for the displacements in
the rotated body frame (and in both rotated frames): the largest relative difference of the
link angles, and of the pivots after undoing the frame change.  Part 2, noise-free data: the
linkage is recovered (link angles to 1e-6 relative, either way round) at 16, 32 and the
default 64 starts.  Part 3: the average error against the number of starts (1 to 128): it
must never grow.  Seconds per synthesis are printed (they depend on the machine's load).

Run: ``.venv/bin/python benchmarks/bench_fourbar_frames.py [--cases N] [--seed S] [--quick]``.
Exit code 1 when a check fails.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from time import perf_counter

import numpy as np
from scipy.spatial.transform import Rotation

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "tests"))

from test_fourbar_frames import link_angles_match, random_cases, rotate_body, rotate_world  # noqa: E402

from ratmotion.motions.fourbar_synthesis import synthesize_fourbar  # noqa: E402

__all__ = ["main"]

STARTS = (1, 2, 4, 8, 16, 32, 64, 128)


def _pivot_gap(res, moved, body, world) -> float:
    """Largest difference of the moved result's pivots from the rotated original ones."""
    v, w = body.as_matrix(), world.as_matrix()
    return max(float(np.max(np.abs(getattr(moved.linkage, n) - f @ getattr(res.linkage, n))))
               for n, f in (("m1", w), ("m2", w), ("p1", v.T), ("p2", v.T)))


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cases", type=int, default=20)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--quick", action="store_true", help="5 cases, fewer start counts")
    args = ap.parse_args(argv)
    n = 5 if args.quick else args.cases
    starts = (1, 8, 64) if args.quick else STARTS
    cases = random_cases(n, seed=args.seed)
    failed = 0
    times = []

    def synth(q, **kw):
        t0 = perf_counter()
        r = synthesize_fourbar(q, **kw)
        times.append(perf_counter() - t0)
        return r

    print("part 1: noisy data (0.001 rad), default starts; relative link-angle difference and "
          "pivot difference after undoing the frame change")
    print(f"{'case':>4} {'link angles (deg)':>30} {'error':>9} {'body: rel':>10} {'pivots':>9} "
          f"{'both: rel':>10} {'pivots':>9}")
    for i, (lk, _, qn, body, world) in enumerate(cases):
        res = synth(qn)
        rb = synth(rotate_body(qn, body))
        rw = synth(rotate_world(rotate_body(qn, body), world))
        ref = np.abs(res.link_angles_deg)
        rel_b = float(np.max(np.abs(np.subtract(rb.link_angles_deg, res.link_angles_deg)) / ref))
        rel_w = float(np.max(np.abs(np.subtract(rw.link_angles_deg, res.link_angles_deg)) / ref))
        gap_b = _pivot_gap(res, rb, body, Rotation.identity())
        gap_w = _pivot_gap(res, rw, body, world)
        ok = rel_b <= 1e-6 and rel_w <= 1e-6
        failed += not ok
        la = " ".join(f"{x:6.2f}" for x in res.link_angles_deg)
        print(f"{i:4d} {la:>30} {res.average_error_rad:9.3g} {rel_b:10.1e} {gap_b:9.1e} {rel_w:10.1e} "
              f"{gap_w:9.1e}{'' if ok else '  DIFFERS'}")

    print("\npart 2: noise-free data, recovered (link angles to 1e-6 relative)")
    for s in (16, 32, 64):
        got = [link_angles_match(synth(q, starts=s).link_angles_deg, lk, 1e-6) for lk, q, _, _, _ in cases]
        bad = [i for i, g in enumerate(got) if not g]
        failed += s == 64 and bool(bad)
        print(f"  {s:3d} starts: {sum(got)} of {len(got)}" + (f" (not: {bad})" if bad else ""))

    print("\npart 3: noisy data, average error (rad) against the number of starts")
    print(f"{'case':>4} " + " ".join(f"{s:>9d}" for s in starts))
    for i, (_, _, qn, _, _) in enumerate(cases):
        errs = [synth(qn, starts=s).average_error_rad for s in starts]
        mono = all(b <= a * (1 + 1e-12) for a, b in zip(errs, errs[1:]))
        failed += not mono
        print(f"{i:4d} " + " ".join(f"{e:9.3g}" for e in errs) + ("" if mono else "  GREW"))
    t = np.array(times)
    print(f"\n{len(t)} syntheses, seconds each: median {np.median(t):.3f}, max {t.max():.3f}")
    print("all checks passed" if not failed else f"{failed} checks failed")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
