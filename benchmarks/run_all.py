"""Run every benchmark in this folder (``make bench``), one process each, side by side
comparisons inside each script; their outputs are collected in ``out/bench/``."""

from __future__ import annotations

import subprocess
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
#: Scripts run only when named on the command line (``run_all.py soak_spatial``), with their
#: arguments: the soak of the spatial check takes hours at full size (docs/benchmarks.md).
OPT_IN = {"soak_spatial": ["--cases", "200", "--poses", "20000", "--jobs", "1"]}


def main() -> int:
    out = HERE.parent / "out" / "bench"
    out.mkdir(parents=True, exist_ok=True)
    only = set(sys.argv[1:])
    scripts = sorted(HERE.glob("bench_*.py")) + [HERE / f"{n}.py" for n in OPT_IN if n in only]
    failed = []
    for script in scripts:
        if only and script.stem not in only:
            continue
        print(f"=== {script.stem} ===", flush=True)
        t0 = time.perf_counter()
        r = subprocess.run([sys.executable, str(script), *OPT_IN.get(script.stem, [])],
                           capture_output=True, text=True)
        (out / f"{script.stem}.txt").write_text(r.stdout + r.stderr)
        print(r.stdout, end="")
        if r.returncode != 0:
            failed.append(script.stem)
            print(r.stderr[-2000:], file=sys.stderr)
        print(f"--- {script.stem}: {time.perf_counter() - t0:.1f} s, exit {r.returncode}\n", flush=True)
    if failed:
        print("failed: " + ", ".join(failed), file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
