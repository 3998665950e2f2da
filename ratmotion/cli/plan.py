"""``ratmotion plan SCENE [--out DIR] [--planner NAME] [--time-limit S] [--seed N]
[--max-speed V] [--max-acceleration A] [--max-angular-speed W] [--max-angular-acceleration AL]
[--json]``.

Plans the scene's ``[plan]`` with the keyframe search (:mod:`ratmotion.planning.planner.keyframes`)
and writes into DIR (default ``out/<name>/``):

* ``motion.json``: the certified motion (only when one was found);
* ``result.json``: ``scene, name, verdict, message, motion, best_motion, collisions,
  keyframes, polyline, scheme, min_distance, planner, seed, margin, seconds, stage_seconds,
  iterations, duration, limits, peaks, binding_limit, quality, fairness, timing``
  (``timing``: ``mode``, ``uniform_duration`` and, with ``[plan] timing = "optimal"``, the
  ``optimal_duration`` and the ``retiming`` samples ``t, s, sdot, sddot`` of the motion's
  parameter; null without a search result): ``duration`` is the
  motion's time range (seconds when limits are given: the shortest uniform time scaling that
  respects them, ``binding_limit`` the limit it meets; else 1), ``peaks`` the certified upper
  bounds of speed, acceleration, angular speed and angular acceleration of the reference point
  over the motion as written (null without limits), ``quality`` the keyframe and control-position counts, path
  length, dimensionless peak acceleration, peak speed ratio and clearance bound;
* ``plan.png``: obstacles (holes open), the planner's polyline (above the reference curve),
  keyframes, start / via / goal markers, the body at several positions, the trajectory of its
  reference point and the control structure (spatial scenes: three orthographic views of the
  obstacles as meshed, body positions, polyline, keyframes and reference trajectory).

The files are written to a temporary folder next to DIR and moved into DIR when complete (a
stale ``motion.json`` is removed when no motion was found).

Exit codes: 0 certified motion found; 1 no path, or the budget was spent (``result.json``
holds ``best_motion`` and ``collisions``); 2 invalid input (including a start, goal or via
pose out of bounds or in collision for the real body, naming the pose and the obstacle).
With ``--json`` stdout carries ``result.json`` only (on invalid input ``{"scene", "errors"}``).
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import sys
import tempfile
from pathlib import Path
from time import perf_counter
from typing import Any

from ratmotion.errors import InvalidInputError, RatmotionError
from ratmotion.cli.command import check_output_path, emit_errors, scene_argument, subcommand
from ratmotion.cli.media import add_media_options, media_problems, write_media

__all__ = ["add_parser", "run", "write_outputs"]


#: The ``--help`` description (argparse reflows it).
_DESCRIPTION = """
    Plan the scene's [plan] problem: OMPL finds a polyline of poses for the body grown by a
    margin, its vertices become keyframes of a C2 rational motion, and keyframes are added
    where the certified check finds a collision, then removed while the motion stays
    certified free. Writes motion.json, result.json and plan.png. Exit code 0 certified
    motion, 1 no path or budget spent, 2 invalid input.
"""


def add_parser(subparsers: Any) -> argparse.ArgumentParser:
    """Register ``plan`` with the top-level parser."""
    p = subcommand(subparsers, "plan", run,
                   "plan a certified collision-free C2 rational motion (OMPL keyframe search)",
                   _DESCRIPTION)
    scene_argument(p, "with a [plan]")
    p.add_argument("--out", metavar="DIR", default=None,
                   help="output folder (default out/<name>/)")
    p.add_argument("--planner", metavar="NAME", default=None,
                   help="OMPL geometric planner (default: [plan] planner, RRTConnect)")
    p.add_argument("--time-limit", metavar="S", type=float, default=None,
                   help="seconds for the whole search (default: [plan] time_limit, 10)")
    p.add_argument("--seed", metavar="N", type=int, default=None,
                   help="random seed (default: [plan] seed, 0)")
    for key, unit in (("max-speed", "length/s"), ("max-acceleration", "length/s^2"),
                      ("max-angular-speed", "rad/s"), ("max-angular-acceleration", "rad/s^2")):
        p.add_argument(f"--{key}", metavar="X", type=float, default=None,
                       help=f"limit in {unit} of the reference point (angular: of the body); the "
                            f"motion is time-scaled to respect every limit given (default: "
                            f"[plan] {key.replace('-', '_')}, none)")
    p.add_argument("--json", action="store_true", help="print result.json on stdout, nothing else")
    add_media_options(p)
    p.add_argument("--quiet", action="store_true",
                   help="no progress lines on stderr (--json prints none either)")
    p.add_argument("--export", metavar="FILE", help="also write the certified motion sampled at 201 "
                   "poses: FILE.csv (t and pose columns) or FILE.path (OMPL's printAsMatrix text)")
    p.add_argument("--rate", metavar="HZ", type=float, default=None,
                   help="with --export: samples per second of the time-scaled motion (default: 201 "
                        "evenly spaced samples)")
    return p


def _progress_printer(t0: float):
    """A progress hook of :func:`~ratmotion.planning.planner.keyframes.plan_scene` printing
    ``[   1.23 s] stage: what it did`` on stderr as each stage ends."""
    def say(stage: str, line: str) -> None:
        print(f"[{perf_counter() - t0:7.2f} s] {stage}: {line}", file=sys.stderr, flush=True)
    return say


def write_outputs(out_dir: Path, files: dict[str, bytes | None], picture: Any = None) -> None:
    """Write ``files`` (name -> bytes; None removes the name) into ``out_dir`` through a
    temporary folder next to it; ``picture(path)`` draws ``plan.png`` there first."""
    out_dir = Path(out_dir)
    out_dir.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{out_dir.name}.", dir=out_dir.parent))
    try:
        for name, data in files.items():
            if data is not None:
                (tmp / name).write_bytes(data)
        if picture is not None:
            picture(tmp / "plan.png")
        out_dir.mkdir(exist_ok=True)
        for name, data in files.items():
            if data is None:
                try:
                    (out_dir / name).unlink()
                except FileNotFoundError:
                    pass
        for f in sorted(tmp.iterdir()):
            os.replace(f, out_dir / f.name)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


def run(args: argparse.Namespace) -> int:
    """Run ``plan``; returns the exit code."""

    t0 = perf_counter()
    from ratmotion.motions.motion_json import dumps_motion
    from ratmotion.planning.planner.keyframes import plan_scene
    from ratmotion.planning.planner.timing import LIMIT_KEYS
    from ratmotion.planning.scene.loader import load_scene

    limits = {k: getattr(args, k, None) for k in LIMIT_KEYS}
    # the arguments of plan_scene given as options (their problems name the option)
    given = {"planner": args.planner, "time_limit": args.time_limit, "seed": args.seed, **limits}
    try:
        if args.time_limit is not None and not (0 < args.time_limit < float("inf")):
            raise InvalidInputError(f"--time-limit: must be finite and > 0, got {args.time_limit!r}")
        if args.seed is not None and not (0 <= args.seed <= 2**32 - 1):
            raise InvalidInputError(f"--seed: must be in [0, 2**32 - 1], got {args.seed!r}")
        for k, v in limits.items():
            if v is not None and not (0 < v < float("inf")):
                raise InvalidInputError(f"--{k.replace('_', '-')}: must be finite and > 0, got {v!r}")
        if getattr(args, "export", None) and Path(args.export).suffix.lower() not in (".csv", ".path"):
            raise InvalidInputError(f"--export: expected a file ending in .csv or .path, got {args.export!r}")
        check_output_path("--out", args.out, folder=True)
        check_output_path("--export", getattr(args, "export", None))
        rate = getattr(args, "rate", None)
        if rate is not None and not (0 < rate < float("inf")):
            raise InvalidInputError(f"--rate: must be finite and > 0, got {rate!r}")
        if rate is not None and not getattr(args, "export", None):
            raise InvalidInputError("--rate: needs --export FILE (the samples it sets the rate of)")
        problems = media_problems(args)
        if problems:
            raise InvalidInputError(*problems)
        scene = load_scene(args.scene)
        problems = media_problems(args, scene)
        if problems:
            raise InvalidInputError(*problems)
        quiet = args.json or getattr(args, "quiet", False)
        prob, res = plan_scene(scene, planner=args.planner, time_limit=args.time_limit,
                               seed=args.seed, limits=limits,
                               progress=None if quiet else _progress_printer(t0))
    except RatmotionError as error:
        return emit_errors(args.scene, error, args.json,
                           flags=[k for k, v in given.items() if v is not None])
    out_dir = Path(args.out) if args.out is not None else Path("out") / scene.name
    doc = res.as_dict(args.scene, scene.name)
    doc["seconds_total"] = perf_counter() - t0  # everything after start-up, before the files
    text = json.dumps(doc, indent=2, allow_nan=False) + "\n"
    files = {
        "result.json": text.encode(),
        "motion.json": (dumps_motion(res.motion) + "\n").encode() if res.motion is not None else None,
    }
    from ratmotion.pictures.drawing import draw_plan

    def picture(path: Path) -> None:
        draw_plan(prob, res, path)
    try:
        write_outputs(out_dir, files, picture)
    except OSError as error:
        return emit_errors(args.scene, InvalidInputError(
            f"--out: cannot write {out_dir}: {error.strerror or error}"), args.json)
    try:  # the motion found, else the best one (its first collision marked)
        write_media(args, prob, res.motion or res.best_motion, result=res, witness=res)
    except RatmotionError as error:
        return emit_errors(args.scene, error, args.json)
    if getattr(args, "export", None) and res.motion is not None:
        from ratmotion.planning.tasks.trajectory import export_trajectory

        try:
            md = res.min_distance
            note = ("samples of the planned motion, not the motion itself: the motion "
                    f"(motion.json) is certified {res.verdict}"
                    + (f" with clearance >= {md:.6g}" if md is not None else "")
                    + " by ratmotion plan; ratmotion check certifies it again")
            export_trajectory(args.export, res.motion, rate=getattr(args, "rate", None), note=note)
        except RatmotionError as error:
            return emit_errors(args.scene, error, args.json)
    if args.json:
        print(json.dumps(doc, allow_nan=False))
        return res.exit_code
    print(f"{scene.name}: {res.verdict}: {res.message}")
    if res.verdict == "free":
        md = res.min_distance
        bound = "no obstacles" if md is None or md == float("inf") else f"clearance >= {md:.4g}"
        print(f"  {len(res.keyframes)} keyframes, scheme {res.scheme}, {bound}, "
              f"{res.iterations} repair rounds, {res.seconds:.2f} s")
        rep = res.report
        if rep.get("binding"):
            print(f"  duration {rep['duration']:.4g} s ({rep['binding']} binding)")
            opt = (rep.get("timing") or {}).get("optimal_duration")
            if opt is not None:
                print(f"  time-optimal re-timing {opt:.4g} s")
    else:
        for t, o in res.collisions:
            where = f"obstacle {o}" if o is not None else "undecided"
            print(f"  collision at t = {t:.6g} ({where})")
    print(f"  wrote {out_dir}/")
    return res.exit_code
