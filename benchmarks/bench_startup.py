"""Command-line start-up: ``ratmotion --version`` and a planar ``ratmotion check`` of a small
scene, each against ``python -c "import numpy, shapely"`` in the same environment.

Every command runs as a fresh process (``python -m ratmotion.cli ...``, what the
``ratmotion`` console script runs); the three commands are interleaved and the best of
``--repeat`` wall times is kept for each (the machine may be shared).  Also printed: the
median, and the CPU seconds of the best run (user + system of the child).

Targets (issue 15): ``--version`` within 1.6x and ``check scenes/free.toml`` within 2.5x of the
numpy + shapely import.

Run: ``.venv/bin/python benchmarks/bench_startup.py [--repeat R] [--scene FILE]``.
"""

from __future__ import annotations

import argparse
import os
import resource
import statistics
import subprocess
import sys
from pathlib import Path
from time import perf_counter

__all__ = ["main", "timed_run"]

ROOT = Path(__file__).resolve().parent.parent


def timed_run(argv: list[str]) -> tuple[float, float, int]:
    """Run ``argv`` to completion (output discarded); (wall seconds, CPU seconds of the child,
    exit code)."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = perf_counter()
    code = subprocess.run(argv, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                          cwd=ROOT).returncode
    wall = perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return wall, cpu, code


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--repeat", type=int, default=15, help="runs of each command (default 15)")
    parser.add_argument("--scene", default=str(ROOT / "scenes" / "free.toml"),
                        help="the planar scene checked (default scenes/free.toml)")
    args = parser.parse_args(argv)
    if args.repeat < 1:
        parser.error("--repeat must be >= 1")
    py = sys.executable
    commands = {
        "numpy+shapely": [py, "-c", "import numpy, shapely"],
        "--version": [py, "-m", "ratmotion.cli", "--version"],
        "check": [py, "-m", "ratmotion.cli", "check", args.scene],
        # for reference: what scipy.interpolate alone adds (the planar check path imports it)
        "+scipy.interp": [py, "-c", "import numpy, shapely, scipy.interpolate"],
    }
    runs: dict[str, list[tuple[float, float]]] = {name: [] for name in commands}
    codes: dict[str, set[int]] = {name: set() for name in commands}
    for _ in range(args.repeat):  # interleaved: a load change hits every command alike
        for name, cmd in commands.items():
            wall, cpu, code = timed_run(cmd)
            runs[name].append((wall, cpu))
            codes[name].add(code)
    print(f"{args.repeat} runs each, {os.cpu_count()} cores, load average "
          f"{', '.join(f'{x:.2f}' for x in os.getloadavg())}; check of {args.scene} "
          f"(exit codes {sorted(codes['check'])})")
    print(f"{'command':<15} {'best s':>8} {'median s':>9} {'cpu s (best)':>13} {'best ratio':>11} "
          f"{'cpu ratio':>10}")
    best = {name: min(r) for name, r in runs.items()}
    base, base_cpu = best["numpy+shapely"]
    for name, r in runs.items():
        wall, cpu = best[name]
        print(f"{name:<15} {wall:8.3f} {statistics.median(w for w, _ in r):9.3f} {cpu:13.3f} "
              f"{wall / base:11.2f} {cpu / max(base_cpu, 1e-9):10.2f}")
    # the CPU ratio is the load-independent one: on a shared machine the wall times include
    # waiting for a core
    print(f"--version / numpy+shapely: {best['--version'][0] / base:.2f}x wall, "
          f"{best['--version'][1] / base_cpu:.2f}x cpu (target <= 1.6x)")
    print(f"check / numpy+shapely: {best['check'][0] / base:.2f}x wall, "
          f"{best['check'][1] / base_cpu:.2f}x cpu (target <= 2.5x)")
    return 0 if codes["check"] == {0} and codes["--version"] == {0} else 1


if __name__ == "__main__":
    raise SystemExit(main())
