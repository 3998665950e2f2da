"""``ratmotion certify-path SCENE PATHFILE [--clearance C] [--json]``: certify an OMPL path.

Reads a path as OMPL's ``PathGeometric.printAsMatrix`` writes it (one state per line: ``x y
yaw`` in a planar scene, ``x y z qx qy qz qw`` in a spatial one;
:mod:`ratmotion.planning.scene.ompl_path`) and certifies every segment as OMPL interpolates it
(straight translation, shortest yaw turn or slerp) for the scene's ``[body]`` against its
``[[obstacles]]``, with :func:`ratmotion.planning.planner.certified_segments.certify_segment`.
Each segment is ``free`` (a proof for every pose of it), ``collision`` (a certified contact
bracket ``(t_lo, t_hi]`` in the segment's fraction: ``[0, t_lo]`` is certified free (when
``t_lo > 0``) and the body touches an obstacle at ``t_hi``, or comes within the clearance) or
``undecided`` (``[0, t_lo]`` certified free, no contact found).

Exit codes: 0 every segment free, 1 a collision, 2 invalid input (one ``FILE:LINE: field:
reason`` line per problem), 3 undecided (and no collision).  With ``--json`` stdout carries
one JSON object: ``scene, path, name, space, clearance, verdict, states, segments`` (per
segment ``index, from_state, to_state, verdict, t_lo, t_hi, obstacle, contact, tests,
depth``), ``summary`` (counts, translation length, tests), ``warnings``, ``seconds``; on
invalid input ``{"scene", "path", "errors"}``.
"""

from __future__ import annotations

import argparse
import json
import sys
from time import perf_counter
from typing import TYPE_CHECKING, Any

from ratmotion.cli.command import emit_errors, scene_argument, subcommand
from ratmotion.errors import InvalidInputError, RatmotionError

if TYPE_CHECKING:
    import numpy as np

__all__ = ["add_parser", "run", "certify_states", "EXIT_CODES"]

#: Exit code of each overall verdict.
EXIT_CODES = {"free": 0, "collision": 1, "undecided": 3}

_DESCRIPTION = """
    Certify a path written by OMPL's PathGeometric.printAsMatrix (one state per line: x y yaw
    planar, x y z qx qy qz qw spatial) segment by segment, as OMPL interpolates it, for the
    scene's [body] against its [[obstacles]]. Every segment is free (proved), a collision
    (with a certified bracket of the first contact) or undecided. Exit code 0 all free,
    1 a collision, 2 invalid input, 3 undecided.
"""


def add_parser(subparsers: Any) -> argparse.ArgumentParser:
    """Register ``certify-path`` with the top-level parser."""
    p = subcommand(subparsers, "certify-path", run,
                   "certify an OMPL path (printAsMatrix text) segment by segment", _DESCRIPTION)
    scene_argument(p, "with a [body]")
    p.add_argument("path", metavar="PATHFILE",
                   help="the path as PathGeometric.printAsMatrix writes it")
    p.add_argument("--clearance", metavar="C", type=float, default=0.0,
                   help="prove at least this distance to every obstacle (default 0: no contact)")
    p.add_argument("--json", action="store_true", help="print one JSON object on stdout")
    return p


def certify_states(geometry: Any, states: np.ndarray) -> list[dict]:
    """One record per segment of ``states`` (k, d): ``index, from_state, to_state, verdict,
    t_lo, t_hi, obstacle, contact, tests, depth`` (``t_lo`` the end of the certified-free
    prefix; for a collision ``t_hi`` the fraction of a colliding pose, ``obstacle`` the least
    obstacle there and ``contact`` whether the body touches it, not only comes within the
    clearance)."""
    import numpy as np

    from ratmotion.planning.planner.certified_segments import certify_segment

    out = []
    for i in range(len(states) - 1):
        a, b = states[i], states[i + 1]
        cert = certify_segment(geometry, a, b, first=True)
        rec: dict = {"index": i, "from_state": i, "to_state": i + 1, "verdict": cert.verdict,
                     "t_lo": cert.t_free, "t_hi": cert.t_hit, "obstacle": None, "contact": None,
                     "tests": cert.tests, "depth": cert.depth}
        if cert.verdict == "collision":
            pose = geometry.interpolate(a, b, np.array([cert.t_hit]))[0]
            hit = geometry.obstacles_hit(pose)
            rec["obstacle"] = hit[0] if hit else None
            rec["contact"] = bool(geometry.obstacles_hit(pose, 0.0)) if geometry.clearance > 0 else True
        out.append(rec)
    return out


def _bounds_warnings(scene: Any, states: np.ndarray, path: str) -> list[str]:
    import numpy as np

    if scene.bounds is None:
        return []
    d = scene.dim
    lo, hi = np.asarray(scene.bounds[0]), np.asarray(scene.bounds[1])
    bad = np.flatnonzero(~np.all((states[:, :d] >= lo) & (states[:, :d] <= hi), axis=1))
    return [f"{path}: state {int(i)} lies outside the workspace bounds" for i in bad]


def _overall(records: list[dict]) -> str:
    verdicts = {r["verdict"] for r in records}
    if "collision" in verdicts:
        return "collision"
    return "undecided" if "undecided" in verdicts else "free"


def _print_text(name: str, path: str, states: np.ndarray, payload: dict) -> None:
    s = payload["summary"]
    print(f"path {path} ({len(states)} states, {len(payload['segments'])} segments) in scene "
          f"{name}: {payload['verdict']}")
    clearance = payload["clearance"]
    for r in payload["segments"]:
        head = f"  segment {r['index']} (states {r['from_state']} -> {r['to_state']}): "
        if r["verdict"] == "free":
            extra = f" with clearance {clearance:g}" if clearance > 0 else ""
            print(f"{head}free{extra} ({r['tests']} tests)")
        elif r["verdict"] == "collision":
            what = "first contact" if r["contact"] or clearance == 0 else \
                f"first approach within {clearance:g} (no contact found)"
            obstacle = "" if r["obstacle"] is None else f" with obstacle {r['obstacle']}"
            if r["t_lo"] > 0:
                print(f"{head}collision{obstacle}: {what} in ({r['t_lo']:.9g}, {r['t_hi']:.9g}] "
                      f"of the segment; certified free on [0, {r['t_lo']:.9g}]")
            else:
                print(f"{head}collision{obstacle}: {what} in [0, {r['t_hi']:.9g}] of the segment; "
                      f"no certified-free prefix")
        else:
            prefix = f"certified free on [0, {r['t_lo']:.9g}]" if r["t_lo"] > 0 else \
                "no certified-free prefix"
            print(f"{head}undecided: {prefix} of the segment, no contact found "
                  f"({r['tests']} tests, depth {r['depth']})")
    print(f"  summary: {s['free']} free, {s['collision']} collision, {s['undecided']} undecided; "
          f"translation length {s['translation_length']:.6g}; {s['tests']} distance tests, "
          f"{payload['seconds'] * 1e3:.1f} ms")


def _path_errors(scene_arg: str, path_arg: str, error: Any, as_json: bool) -> int:
    problems = list(getattr(error, "problems", (str(error),)))
    for line in problems:
        print(line, file=sys.stderr)
    if as_json:
        print(json.dumps({"scene": scene_arg, "path": path_arg, "errors": problems}))
    return 2


def run(args: argparse.Namespace) -> int:
    """Run ``certify-path``; returns the exit code."""
    import numpy as np

    t0 = perf_counter()
    from ratmotion.planning.planner.certified_segments import segment_geometry
    from ratmotion.planning.scene.convert import scene_geometry
    from ratmotion.planning.scene.loader import load_scene
    from ratmotion.planning.scene.ompl_path import read_ompl_path

    try:
        scene = load_scene(args.scene)
        body, obstacles = scene_geometry(scene)
        if not (args.clearance >= 0 and np.isfinite(args.clearance)):
            raise InvalidInputError(f"--clearance: expected a finite number >= 0, got {args.clearance!r}")
        geometry = segment_geometry(body, obstacles, args.clearance)
    except RatmotionError as error:
        return emit_errors(args.scene, error, args.json)
    try:
        states = np.asarray(read_ompl_path(args.path, space=scene.space), dtype=float)
    except RatmotionError as error:
        return _path_errors(args.scene, args.path, error, args.json)
    warnings = _bounds_warnings(scene, states, args.path)
    for line in warnings:
        print(f"warning: {line}", file=sys.stderr)
    t1 = perf_counter()
    records = certify_states(geometry, states)
    verdict = _overall(records)
    counts = {k: sum(r["verdict"] == k for r in records) for k in ("free", "collision", "undecided")}
    d = scene.dim
    length = float(np.linalg.norm(np.diff(states[:, :d], axis=0), axis=1).sum())
    payload = {
        "scene": args.scene, "path": args.path, "name": scene.name, "space": scene.space,
        "clearance": float(args.clearance), "verdict": verdict, "states": states.tolist(),
        "segments": records,
        "summary": {**counts, "segments": len(records), "translation_length": length,
                    "tests": int(sum(r["tests"] for r in records))},
        "warnings": warnings, "seconds": perf_counter() - t1, "seconds_total": perf_counter() - t0,
    }
    if args.json:
        print(json.dumps(payload))
    else:
        _print_text(scene.name, args.path, states, payload)
    return EXIT_CODES[verdict]
