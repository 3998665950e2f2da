"""Spatial swept volumes of the bundled scenes: seconds to the requested gap, and the gap reached.

For every spatial scene in ``scenes/`` with a ``[motion]``, :func:`ratmotion.geometry.sweep3d.
swept_volume` at the command line's defaults (``rel_gap`` 0.01, time budget 25 s), beside the
same motion with positions alone (no fillers, the inner bound of sampled positions only), so the
table shows what the fillers and the piecewise unions buy.  Run:
``.venv/bin/python benchmarks/bench_sweep3d.py [--quick]`` (``--quick``: a 10 s budget).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from ratmotion.geometry import sweep3d
from ratmotion.planning.scene.convert import scene_solids
from ratmotion.planning.scene.motion import scene_motion
from ratmotion.planning.scene.loader import load_scene

__all__ = ["main"]

SCENES = Path(__file__).resolve().parent.parent / "scenes"


def _row(name: str, label: str, sv: sweep3d.SweptVolume) -> str:
    state = "converged" if sv.converged else f"stopped ({sv.stop_reason})"
    return (f"{name:<22} {label:<15} {sv.seconds:7.2f} s  gap {sv.gap:8.4%}  "
            f"[{sv.lower:.6g}, {sv.upper:.6g}]  level {sv.level}, {sv.hulls} hulls, "
            f"{sv.samples} positions, {sv.fillers} fillers  {state}")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true")
    args = ap.parse_args(argv)
    budget = 10.0 if args.quick else 25.0
    for path in sorted(SCENES.glob("*.toml")):
        scene = load_scene(path)
        if scene.space != "spatial" or scene.motion is None:
            continue
        body, _ = scene_solids(scene)
        motion, _ = scene_motion(scene)
        sv = sweep3d.swept_volume(motion, body, rel_gap=0.01, time_limit=budget, progress=False)
        print(_row(path.stem, "fillers", sv), flush=True)
        if body.convex:
            real = sweep3d.piece_fillers
            sweep3d.piece_fillers = lambda *a: []  # noqa: E731  positions alone
            try:
                sv = sweep3d.swept_volume(motion, body, rel_gap=0.01, time_limit=budget,
                                          progress=False)
            finally:
                sweep3d.piece_fillers = real
            print(_row(path.stem, "positions only", sv), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
