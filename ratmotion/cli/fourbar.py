"""``ratmotion fourbar FILE [--json] [--png FILE]``: spherical four-bar synthesis;
``ratmotion fourbar approximate (LINKAGE | --link-angles A B C G) [--tolerance RAD] ...``: a
NURBS motion approximating a four-bar's coupler loop, with its certified error bound.

FILE (TOML or JSON, format ``ratmotion-fourbar/1``) lists spherical displacements, each as a
quaternion ``q = [qx, qy, qz, qw]`` (scalar last; normalized with a warning on stderr if its
norm is within 1e-6 of 1, else rejected) or as ``axis = [x, y, z]`` and ``angle_deg``; the
optional ``[synthesis]`` table has ``resample`` (0: problem 2 on the given displacements; N >= 5:
problem 2 on N samples of a C2 quaternion spline through them, the paper's example),
``starts`` (global search starts, default 64; more starts never give a worse linkage),
``seed`` (default 0) and ``residual`` (``"algebraic"``, the default: the residual of eq. 17;
``"normal"``: its normal distance on S^3, Ravani-Roth fitting, ``motions.fourbar_fit``).  See ``docs/fourbar.md``.

Exit codes: 0 linkage found, 1 none found, 2 invalid input (one line per problem on stderr,
``FILE: field: reason``; with ``--json`` also ``{"file", "errors"}`` on stdout).  With ``--json``
stdout carries one object: ``dyads`` ([{fixed_pivot, moving_pivot, link_angle_deg}], driving
then driven), ``link_angles_deg`` ({driving, coupler, driven, fixed}: the representative with
driving, coupler and fixed angles <= 90 degrees), ``type``, ``average_error_rad``,
``order_defect``, ``branch_defect``, ``order``, ``residual`` (the fit's), ``seconds``.

``approximate`` (problem 1 of the paper, ``fourbar_approximation.approximate_fourbar``): the linkage is
LINKAGE, a JSON file as ``fourbar FILE --json`` prints it (its ``dyads``), or
``--link-angles`` (driving, coupler, driven, fixed, degrees; the standard placement of
``SphericalFourBar.from_link_angles``); ``--tolerance`` (rad, default 1e-3), ``--loop``,
``--certified`` (spans doubled until the certified bound meets the tolerance), ``--point X Y Z``
(repeatable) or ``--radius R`` for the body-point bound, ``--write FILE`` (the motion's JSON).
It prints the spans, the sampled error and the certified bound (``fourbar_approximation.approximation_bound``);
exit code 0, 1 when the tolerance is not met with the largest number of spans, 2 on invalid
input.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path
from time import perf_counter
from typing import Any

from ratmotion.errors import FourBarFileError, InvalidInputError, RatmotionError
from ratmotion.cli.command import subcommand

__all__ = [
    "FORMAT",
    "QUATERNION_TOL",
    "FourBarFileError",
    "FourBarInput",
    "load_fourbar_file",
    "parse_fourbar",
    "result_to_json",
    "constrained_to_json",
    "approximation_to_json",
    "load_linkage_file",
    "MOTION_SAMPLES",
    "add_parser",
    "run",
]

#: The value of the required top-level ``format`` key.
FORMAT = "ratmotion-fourbar/1"
#: Quaternions with | |q| - 1 | <= QUATERNION_TOL are normalized with a warning, others rejected.
QUATERNION_TOL = 1e-6
_LIMIT = 1e9
#: Deviations up to this (rounding of printed values) are normalized without a warning.
_SILENT = 1e-9
_TOP_KEYS = ("format", "displacements", "motion", "synthesis")
_SYN_KEYS = ("resample", "starts", "seed", "residual", "motion_samples", "motion_fit", "constrained_motion",
             "constrained_knots")
_DISPLACEMENT_KEYS = ("q", "axis", "angle_deg")
#: Default number of uniform parameters at which a ``motion`` file is sampled.
MOTION_SAMPLES = 64
_MAX_KNOTS = 20
_MAX_STARTS = 100_000
_MAX_RESAMPLE = 100_000


class FourBarInput:
    """Validated contents of a four-bar file: ``quats`` (n, 4) unit quaternions (scalar last;
    for a ``motion`` file its samples at ``times``), ``times`` (n,) (``i / (n - 1)`` for given
    displacements), ``motion`` (a ``SphericalMotion`` or None), ``motion_samples``,
    ``motion_fit``, ``resample``, ``starts``, ``seed``, ``residual``, ``constrained`` (bool),
    ``constrained_knots`` and ``warnings`` (lines for stderr)."""

    __slots__ = ("quats", "times", "motion", "motion_samples", "motion_fit", "resample", "starts",
                 "seed", "residual", "constrained", "constrained_knots", "warnings")

    def __init__(self, quats: Any, resample: int, starts: int, seed: int, warnings: tuple[str, ...],
                 *, times: Any = None, motion: Any = None, motion_samples: int = MOTION_SAMPLES,
                 motion_fit: str = "samples", constrained: bool = False, constrained_knots: int = 3,
                 residual: str = "algebraic"):
        import numpy as np

        q = np.array(quats, dtype=float)
        q.setflags(write=False)
        self.quats = q
        t = np.linspace(0.0, 1.0, len(q)) if times is None else np.array(times, dtype=float)
        t.setflags(write=False)
        self.times = t
        self.motion = motion
        self.motion_samples = int(motion_samples)
        self.motion_fit = str(motion_fit)
        self.resample = int(resample)
        self.starts = int(starts)
        self.seed = int(seed)
        self.residual = str(residual)
        self.constrained = bool(constrained)
        self.constrained_knots = int(constrained_knots)
        self.warnings = tuple(warnings)


# --------------------------------------------------------------------------------------------
# field readers (the ratmotion._fields protocol: report to the context, return the value or None)


def _numbers(ctx: Any, v: Any, where: str, n: int) -> list[float] | None:
    """A list of ``n`` finite numbers of at most ``_LIMIT`` in absolute value."""
    from ratmotion._fields import _is_number

    if not isinstance(v, list) or len(v) != n or not all(_is_number(x) for x in v):
        ctx.add(where, f"expected a list of {n} numbers")
        return None
    try:
        x = [float(a) for a in v]
    except OverflowError:
        x = [math.inf]
    if not all(math.isfinite(a) and abs(a) <= _LIMIT for a in x):
        ctx.add(where, f"numbers must be finite and at most {_LIMIT:g} in absolute value")
        return None
    return x


def _whole(ctx: Any, table: dict, key: str, lo: int, hi: int, default: int) -> int:
    """``table[key]`` as an integer in [lo, hi] (reported as ``synthesis.KEY``, and
    ``default`` returned, if not; ``default`` when absent)."""
    if key not in table:
        return default
    v = table[key]
    if isinstance(v, bool) or not isinstance(v, int):
        ctx.add(f"synthesis.{key}", f"expected an integer in [{lo}, {hi}], got {v!r}")
        return default
    if not lo <= v <= hi:
        ctx.add(f"synthesis.{key}", f"expected an integer in [{lo}, {hi}], got {v}")
        return default
    return v


def _unit_quaternion(ctx: Any, d: dict, where: str) -> list[float] | None:
    """The unit quaternion of ``q`` (normalized, with a warning above rounding, when its norm
    is within QUATERNION_TOL of 1)."""
    q = _numbers(ctx, d["q"], f"{where}.q", 4)
    if q is None:
        return None
    nrm = math.sqrt(sum(x * x for x in q))
    if abs(nrm - 1.0) > QUATERNION_TOL:
        what = "zero" if nrm == 0.0 else "non-unit"
        ctx.add(f"{where}.q", f"{what} quaternion (norm {nrm:.9g}, allowed deviation from 1 is "
                              f"{QUATERNION_TOL:g})")
        return None
    if abs(nrm - 1.0) > _SILENT:
        ctx.warn(f"{where}.q", f"quaternion normalized (norm {nrm:.12g})")
    return [x / nrm for x in q]


def _axis_angle(ctx: Any, d: dict, where: str) -> list[float] | None:
    """The unit quaternion of ``axis`` and ``angle_deg``."""
    ax = None
    if "axis" not in d:
        ctx.add(f"{where}.axis", "missing (with angle_deg)")
    else:
        ax = _numbers(ctx, d["axis"], f"{where}.axis", 3)
    ang = d.get("angle_deg")
    if ang is None:
        ctx.add(f"{where}.angle_deg", "missing (with axis)")
        return None
    from ratmotion._fields import _is_number

    if not _is_number(ang) or not math.isfinite(float(ang)) or abs(float(ang)) > _LIMIT:
        ctx.add(f"{where}.angle_deg", f"expected a finite number, got {ang!r}")
        return None
    if ax is None:
        return None
    n = math.sqrt(sum(x * x for x in ax))
    if n < 1e-12:
        ctx.add(f"{where}.axis", "zero axis")
        return None
    h = math.radians(float(ang)) / 2.0
    return [x / n * math.sin(h) for x in ax] + [math.cos(h)]


def _displacements(ctx: Any, disp: Any) -> list[list[float]]:
    """The unit quaternions of the ``displacements`` array (each ``q``, or ``axis`` and
    ``angle_deg``)."""
    from ratmotion._fields import _check_keys

    if not isinstance(disp, list) or not all(isinstance(d, dict) for d in disp):
        ctx.add("displacements", "expected an array of tables")
        return []
    if len(disp) < 5:
        ctx.add("displacements", f"need at least 5 displacements, got {len(disp)}")
    quats = []
    for i, d in enumerate(disp):
        where = f"displacements[{i}]"
        _check_keys(ctx, d, where, _DISPLACEMENT_KEYS, listing="q, or axis and angle_deg")
        if "q" in d and ("axis" in d or "angle_deg" in d):
            ctx.add(where, "give either q or axis and angle_deg, not both")
            continue
        if "q" in d:
            q = _unit_quaternion(ctx, d, where)
        elif "axis" in d or "angle_deg" in d:
            q = _axis_angle(ctx, d, where)
        else:
            ctx.add(where, "expected q, or axis and angle_deg")
            continue
        if q is not None:
            quats.append(q)
    return quats


def _read_motion_file(ctx: Any, value: Any) -> Any:
    """The spherical motion of a ``motion`` entry (a path relative to the four-bar file), or
    None after reporting the problem."""
    from ratmotion.motions.motion_json import read_motion
    from ratmotion.motions.spatial import SphericalMotion

    if not isinstance(value, str) or not value:
        ctx.add("motion", f"expected the path of a spherical motion JSON file, got {value!r}")
        return None
    path = Path(value)
    if not path.is_absolute() and ctx.base is not None:
        path = ctx.base / path
    try:
        motion = read_motion(path)
    except RatmotionError as exc:
        for p in exc.problems:
            p = p if p.startswith(str(path)) else f"{value}: {p}"
            ctx.add("motion", p.replace(str(path), value, 1))
        return None
    except OSError as exc:
        ctx.add("motion", f"{value}: cannot read file ({exc.__class__.__name__}: {exc})")
        return None
    if not isinstance(motion, SphericalMotion):
        ctx.add("motion", f"{value}: expected a spherical motion (space \"spherical\"), got a "
                          f"{type(motion).__name__}")
        return None
    return motion


def _synthesis(ctx: Any, data: dict) -> dict:
    """The ``[synthesis]`` options (defaults for those absent or invalid)."""
    from ratmotion._fields import _check_keys

    out = {"resample": 0, "starts": 64, "seed": 0, "motion_samples": MOTION_SAMPLES,
           "motion_fit": "samples", "constrained": False, "constrained_knots": 3, "residual": "algebraic"}
    syn = data.get("synthesis", {})
    if not isinstance(syn, dict):
        ctx.add("synthesis", "expected a table")
        return out
    _check_keys(ctx, syn, "synthesis", _SYN_KEYS, listing=", ".join(_SYN_KEYS))
    v = _whole(ctx, syn, "resample", 0, _MAX_RESAMPLE, 0)
    if 0 < v < 5:
        ctx.add("synthesis.resample", f"expected 0 or at least 5 samples, got {v}")
    else:
        out["resample"] = v
    out["starts"] = _whole(ctx, syn, "starts", 1, _MAX_STARTS, out["starts"])
    out["seed"] = _whole(ctx, syn, "seed", 0, 2**63 - 1, out["seed"])
    out["motion_samples"] = _whole(ctx, syn, "motion_samples", 5, _MAX_RESAMPLE, out["motion_samples"])
    for key, choices in (("motion_fit", ("samples", "continuous")), ("residual", ("algebraic", "normal"))):
        if key in syn:
            v = syn[key]
            if v not in choices:
                ctx.add(f"synthesis.{key}", f'expected "{choices[0]}" or "{choices[1]}", got {v!r}')
            else:
                out[key] = v
    for k in ("motion_samples", "motion_fit"):
        if k in syn and "motion" not in data:
            ctx.add(f"synthesis.{k}", "only with motion = FILE")
    if "motion" in data and out["resample"]:
        ctx.add("synthesis.resample", "not with motion = FILE (a motion is sampled by motion_samples)")
    if "constrained_motion" in syn:
        v = syn["constrained_motion"]
        if not isinstance(v, bool):
            ctx.add("synthesis.constrained_motion", f"expected true or false, got {v!r}")
        else:
            out["constrained"] = v
    out["constrained_knots"] = _whole(ctx, syn, "constrained_knots", 1, _MAX_KNOTS,
                                      out["constrained_knots"])
    return out


def parse_fourbar(data: Any, name: str = "<input>", base: Path | None = None) -> FourBarInput:
    """Validate a parsed four-bar document; raise :class:`FourBarFileError` listing every
    problem as ``NAME: field: reason``.  ``base``: the directory a relative ``motion`` path is
    taken from (default: the working directory)."""
    from ratmotion._fields import _check_keys, _Ctx

    ctx = _Ctx(name, base)
    if not isinstance(data, dict):
        raise FourBarFileError(f"{name}: expected a table at the top level")
    _check_keys(ctx, data, "", _TOP_KEYS, listing=", ".join(_TOP_KEYS))
    fmt = data.get("format")
    if fmt is None:
        ctx.add("format", f'missing (expected "{FORMAT}")')
    elif fmt != FORMAT:
        ctx.add("format", f'expected "{FORMAT}", got {fmt!r}')
    quats: list[list[float]] = []
    disp = data.get("displacements")
    motion = None
    if "motion" in data:
        if disp is not None:
            ctx.add("motion", "give either displacements or motion, not both")
        motion = _read_motion_file(ctx, data["motion"])
    elif disp is None:
        ctx.add("displacements", "missing (an array of at least 5 tables, or motion = FILE)")
    else:
        quats = _displacements(ctx, disp)
    syn = _synthesis(ctx, data)
    if ctx.problems:
        raise FourBarFileError(*ctx.problems)
    times = None
    if motion is not None:
        from ratmotion.motions.fourbar_synthesis import motion_samples

        times, q = motion_samples(motion, syn["motion_samples"])
    else:
        q = quats
    return FourBarInput(q, syn["resample"], syn["starts"], syn["seed"], tuple(ctx.warnings),
                        times=times, motion=motion, motion_samples=syn["motion_samples"],
                        motion_fit=syn["motion_fit"], constrained=syn["constrained"],
                        constrained_knots=syn["constrained_knots"], residual=syn["residual"])


def load_fourbar_file(path: str | Path) -> FourBarInput:
    """Read and validate a four-bar file (``.json`` as JSON, anything else as TOML)."""
    import tomllib

    from ratmotion._fields import _read_text

    path = Path(path)
    name = str(path)
    text = _read_text(path, name, FourBarFileError)
    try:
        if path.suffix.lower() == ".json":
            data = json.loads(text)
        else:
            data = tomllib.loads(text)
    except (json.JSONDecodeError, tomllib.TOMLDecodeError) as exc:
        kind = "JSON" if path.suffix.lower() == ".json" else "TOML"
        msg = str(exc).splitlines()[0] if str(exc) else exc.__class__.__name__
        raise FourBarFileError(f"{name}: invalid {kind}: {msg}") from None
    return parse_fourbar(data, name, path.parent)


def constrained_to_json(cm: Any) -> dict[str, Any]:
    """The ``constrained_motion`` member of the ``--json`` object (a
    ``fourbar_constrained.ConstrainedMotion``)."""
    return {
        "motion": cm.motion.to_json_dict(),
        "times": cm.times.tolist(),
        "residual": cm.residual,
        "interpolant_residual": cm.interpolant_residual,
        "displacement_residual": cm.lower_bound,
        "extra_knots": cm.extra_knots,
    }


def result_to_json(result: Any, seconds: float) -> dict[str, Any]:
    """The ``--json`` object of a synthesis result (None: no linkage found)."""
    if result is None:
        return {
            "dyads": [],
            "link_angles_deg": None,
            "type": None,
            "average_error_rad": None,
            "order_defect": None,
            "branch_defect": None,
            "free_inputs": [],
            "order": [],
            "residual": None,
            "seconds": seconds,
        }
    rep = result.linkage  # already the label-free representative (fourbar_synthesis.orient_linkage)
    a, b, c, g = result.link_angles_deg
    return {
        "dyads": [
            {"fixed_pivot": rep.m1.tolist(), "moving_pivot": rep.p1.tolist(), "link_angle_deg": a},
            {"fixed_pivot": rep.m2.tolist(), "moving_pivot": rep.p2.tolist(), "link_angle_deg": c},
        ],
        "link_angles_deg": {"driving": a, "coupler": b, "driven": c, "fixed": g},
        "type": result.type,
        "average_error_rad": result.average_error_rad,
        "order_defect": result.order_defect,
        "branch_defect": result.branch_defect,
        "free_inputs": list(result.free_inputs),
        "order": list(result.order),
        "residual": result.residual,
        "seconds": seconds,
    }


#: The ``--help`` description (argparse reflows it).
_DESCRIPTION = """
    Synthesise a spherical four-bar linkage approximating the displacements of FILE (format
    ratmotion-fourbar/1, TOML or JSON): least-squares RR dyads with a seeded global search;
    with [synthesis] resample = N, from N samples of a C2 quaternion spline through them.
    Exit code 0 linkage found, 1 none found, 2 invalid input.  `ratmotion fourbar approximate
    (LINKAGE | --link-angles A B C G)` approximates the linkage's coupler loop by a NURBS
    motion within --tolerance and prints its certified error bound (exit code 1 when the
    tolerance is not met).
"""


#: Options of ``fourbar approximate`` only (argument name -> option).
_APPROX_OPTIONS = {"linkage": "LINKAGE", "link_angles": "--link-angles", "tolerance": "--tolerance",
                   "loop": "--loop", "certified": "--certified", "point": "--point", "radius": "--radius",
                   "write": "--write"}


def add_parser(subparsers: Any) -> argparse.ArgumentParser:
    """Register ``fourbar`` (and its form ``fourbar approximate``) with the top-level parser."""
    p = subcommand(subparsers, "fourbar", run,
                   "synthesise a spherical four-bar for given displacements, or approximate "
                   "a four-bar's motion by a NURBS motion (fourbar approximate)",
                   _DESCRIPTION)
    p.add_argument("file", metavar="FILE",
                   help="four-bar file (TOML or JSON), or the word approximate")
    p.add_argument("linkage", metavar="LINKAGE", nargs="?", default=None,
                   help="approximate: a linkage as `fourbar FILE --json` prints it")
    p.add_argument("--json", action="store_true", help="print one JSON object on stdout")
    p.add_argument("--png", metavar="FILE", default=None,
                   help="write a picture: sphere, pivots, links, coupler curve, given positions")
    p.add_argument("--gif", metavar="FILE", default=None,
                   help="write an animation of the linkage moving through the positions (GIF)")
    g = p.add_argument_group("fourbar approximate")
    g.add_argument("--link-angles", nargs=4, type=float, metavar=("A", "B", "C", "G"), default=None,
                   help="driving, coupler, driven and fixed link angles in degrees (instead of LINKAGE)")
    g.add_argument("--tolerance", type=float, default=None, metavar="RAD",
                   help="image-space error to reach (radians, default 1e-3)")
    g.add_argument("--loop", type=int, default=None, help="the coupler loop (default 0)")
    g.add_argument("--certified", action="store_true", default=None,
                   help="double the spans until the certified bound meets the tolerance")
    g.add_argument("--point", nargs=3, type=float, action="append", metavar=("X", "Y", "Z"), default=None,
                   help="a body point for the body-point bound (repeatable)")
    g.add_argument("--radius", type=float, default=None,
                   help="bound the distance of every body point within this radius of the origin")
    g.add_argument("--write", metavar="FILE", default=None, help="write the NURBS motion (JSON)")
    return p


def _problems(args: argparse.Namespace, lines: list[str]) -> int:
    """Print problem lines (and ``{"file", "errors"}`` with ``--json``); exit code 2."""
    for line in lines:
        print(line, file=sys.stderr)
    if args.json:
        print(json.dumps({"file": args.file if args.file != "approximate" else args.linkage, "errors": lines}))
    return 2


def load_linkage_file(path: str | Path) -> Any:
    """The linkage of a JSON file as ``fourbar FILE --json`` prints it (its ``dyads``: two
    ``{fixed_pivot, moving_pivot, link_angle_deg}``, driving then driven), a
    ``fourbar.SphericalFourBar``; :class:`FourBarFileError` naming the field otherwise."""
    from ratmotion._fields import _read_text
    from ratmotion.motions.fourbar import SphericalFourBar

    name = str(path)
    text = _read_text(Path(path), name, FourBarFileError)
    try:
        data = json.loads(text)
    except json.JSONDecodeError as exc:
        raise FourBarFileError(f"{name}: invalid JSON: {str(exc).splitlines()[0]}") from None
    dyads = data.get("dyads") if isinstance(data, dict) else None
    if not isinstance(dyads, list) or len(dyads) != 2 or not all(isinstance(d, dict) for d in dyads):
        raise FourBarFileError(f"{name}: dyads: expected two tables (driving, driven) with fixed_pivot, "
                               "moving_pivot and link_angle_deg")
    from ratmotion._fields import _is_number

    problems, parts = [], []
    for i, d in enumerate(dyads):
        for key, n in (("fixed_pivot", 3), ("moving_pivot", 3), ("link_angle_deg", 1)):
            v = d.get(key)
            v = [v] if n == 1 else v
            if not isinstance(v, list) or len(v) != n or not all(_is_number(x) and math.isfinite(float(x)) for x in v):
                problems.append(f"{name}: dyads[{i}].{key}: expected {'a number' if n == 1 else f'{n} finite numbers'}")
            else:
                parts.append([float(x) for x in v])
    if problems:
        raise FourBarFileError(*problems)
    (m1, p1, a), (m2, p2, c) = parts[0:3], parts[3:6]
    try:
        return SphericalFourBar(m1, p1, math.radians(a[0]), m2, p2, math.radians(c[0]))
    except InvalidInputError as exc:
        raise FourBarFileError(*(f"{name}: dyads: {p}" for p in exc.problems)) from None


def approximation_to_json(ap: Any, seconds: float, write: str | None = None) -> dict[str, Any]:
    """The ``--json`` object of ``fourbar approximate`` (a ``fourbar_approximation.FourBarApproximation``)."""
    a, b, c, g = (math.degrees(x) for x in ap.linkage.link_angles)
    pb = ap.point_bound
    return {
        "link_angles_deg": {"driving": a, "coupler": b, "driven": c, "fixed": g},
        "type": ap.linkage.linkage_type(),
        "loop": ap.linkage.loops().index(ap.loop),
        "loop_kind": ap.loop.kind,
        "tolerance_rad": ap.tolerance_rad,
        "segments": ap.segments,
        "error_rad": ap.error_rad,
        "check_points": ap.check_points,
        "error_bound_rad": ap.bound.upper,
        "error_found_rad": ap.bound.lower,
        "bound_intervals": ap.bound.intervals,
        "bound_converged": ap.bound.converged,
        "point_metric": None if pb is None else pb.metric,
        "point_bound": None if pb is None else pb.upper,
        "point_found": None if pb is None else pb.lower,
        "motion": write,
        "seconds": seconds,
    }


def _run_approximate(args: argparse.Namespace) -> int:
    """``fourbar approximate``: problem 1 with its certified bound."""
    from ratmotion.cli.command import check_output_path
    from ratmotion.errors import InterpolationError
    from ratmotion.motions.fourbar import SphericalFourBar
    from ratmotion.motions.fourbar_approximation import approximate_fourbar

    t0 = perf_counter()
    if args.png is not None or getattr(args, "gif", None) is not None:
        return _problems(args, [f"{flag}: only with fourbar FILE (synthesis)"
                                for flag, v in (("--png", args.png), ("--gif", args.gif))
                                if v is not None])
    if (args.linkage is None) == (args.link_angles is None):
        return _problems(args, ["fourbar approximate: give LINKAGE (a JSON file) or --link-angles A B C G, "
                                "one of them"])
    if args.point is not None and args.radius is not None:
        return _problems(args, ["--point, --radius: give one of them, not both"])
    tol = 1e-3 if args.tolerance is None else args.tolerance
    try:
        check_output_path("--write", args.write)
        if args.link_angles is not None:
            if not all(math.isfinite(x) and 0.0 < x < 180.0 for x in args.link_angles):
                raise InvalidInputError("--link-angles: expected four angles in (0, 180) degrees")
            try:
                lk = SphericalFourBar.from_link_angles(*(math.radians(x) for x in args.link_angles))
            except InvalidInputError:
                raise InvalidInputError("--link-angles: the linkage cannot be assembled") from None
        else:
            lk = load_linkage_file(args.linkage)
        if not (math.isfinite(tol) and tol > 0):
            raise InvalidInputError(f"--tolerance: {tol!r} must be > 0")
        if args.radius is not None and not (math.isfinite(args.radius) and 0 < args.radius < 1e100):
            raise InvalidInputError(f"--radius: {args.radius!r} must be > 0 and below 1e100")
        if args.point is not None and not all(math.isfinite(x) and abs(x) < 1e100
                                              for p in args.point for x in p):
            raise InvalidInputError("--point: coordinates must be finite and below 1e100 in size")
        loops = lk.loops()
        loop = 0 if args.loop is None else args.loop
        if not 0 <= loop < len(loops):
            raise InvalidInputError(f"--loop: {loop} not in [0, {len(loops)})")
        try:
            ap = approximate_fourbar(lk, tol, loop=loop, certified=bool(args.certified),
                                     points=args.point, radius=args.radius)
        except ValueError as error:  # (not a RatmotionError: non-finite samples, e.g. near 180)
            if isinstance(error, RatmotionError):
                raise
            raise InvalidInputError(f"--link-angles: this linkage's coupler motion has no finite "
                                    f"approximation ({error})") from None
    except InterpolationError as error:
        for line in error.problems:
            print(line.replace("tolerance_rad:", "--tolerance:", 1), file=sys.stderr)
        if args.json:
            print(json.dumps({"file": args.linkage, "errors": list(error.problems)}))
        return 1
    except RatmotionError as error:
        return _problems(args, list(error.problems))
    if args.write is not None:
        from ratmotion.motions.motion_json import write_motion

        write_motion(ap.motion, args.write)
    seconds = perf_counter() - t0
    doc = approximation_to_json(ap, seconds, args.write)
    if args.json:
        print(json.dumps(doc))
        return 0
    la = doc["link_angles_deg"]
    print("linkage: link angles (deg) driving {driving:.4f}, coupler {coupler:.4f}, driven {driven:.4f}, "
          "fixed {fixed:.4f}".format(**la) + f" ({doc['type']}), loop {doc['loop']} ({doc['loop_kind']})")
    print(f"spans: {ap.segments} (C2 cubic quaternion B-spline, a degree-6 NURBS motion)")
    print(f"sampled error: {ap.error_rad:.6g} rad (image space, {ap.check_points} checks)")
    print(f"certified bound: {ap.bound.upper:.6g} rad (image space, every parameter; largest found "
          f"{ap.bound.lower:.6g}, {ap.bound.intervals} intervals)")
    if ap.point_bound is not None:
        what = "body points" if ap.point_bound.metric == "points" else f"body points within radius {args.radius:g}"
        print(f"certified bound for {what}: {ap.point_bound.upper:.6g} (largest found {ap.point_bound.lower:.6g})")
    if args.write is not None:
        print(f"motion written to {args.write}")
    print(f"seconds: {seconds:.3f}")
    return 0


def run(args: argparse.Namespace) -> int:
    """Run ``fourbar`` (or ``fourbar approximate``); returns the exit code."""
    from ratmotion.motions.fourbar_constrained import constrained_motion
    from ratmotion.motions.fourbar_synthesis import synthesize_fourbar, synthesize_from_motion, synthesize_resampled

    if args.file == "approximate":
        return _run_approximate(args)
    given = [opt for key, opt in _APPROX_OPTIONS.items() if getattr(args, key, None) is not None]
    if given:
        return _problems(args, [f"{opt}: only with fourbar approximate" for opt in given])
    t0 = perf_counter()
    try:
        from ratmotion.cli.command import check_output_path

        for flag, path, suffix in (("--gif", args.gif, ".gif"), ("--png", args.png, ".png")):
            check_output_path(flag, path)
            if path is not None and not path.lower().endswith(suffix):
                raise InvalidInputError(f"{flag}: {path!r}: expected a file name ending in {suffix}")
        inp = load_fourbar_file(args.file)
    except RatmotionError as error:
        problems = list(error.problems)
        for line in problems:
            print(line, file=sys.stderr)
        if args.json:
            print(json.dumps({"file": args.file, "errors": problems}))
        return 2
    for line in inp.warnings:
        print(f"warning: {line}", file=sys.stderr)
    if inp.motion is not None:
        result = synthesize_from_motion(inp.motion, samples=inp.motion_samples, fit=inp.motion_fit,
                                        starts=inp.starts, seed=inp.seed, residual=inp.residual)
    elif inp.resample:
        result = synthesize_resampled(inp.quats, inp.resample, starts=inp.starts, seed=inp.seed,
                                      residual=inp.residual)
    else:
        result = synthesize_fourbar(inp.quats, starts=inp.starts, seed=inp.seed, residual=inp.residual)
    cm = None
    if result is not None and inp.constrained:
        try:
            cm = constrained_motion(result.linkage, inp.quats, inp.times, extra_knots=inp.constrained_knots)
        except RatmotionError as error:
            for line in error.problems:
                print(f"{args.file}: constrained_motion: {line}", file=sys.stderr)
            return 2
    seconds = perf_counter() - t0
    if result is not None and args.png:
        from ratmotion.pictures.drawing import draw_fourbar

        draw_fourbar(result.linkage, inp.quats, args.png)
    if result is not None and args.gif:
        from ratmotion.pictures.fourbar_animation import write_fourbar_animation

        try:
            write_fourbar_animation(args.gif, result.linkage, inp.quats)
        except RatmotionError as error:
            return _problems(args, [f"--gif: {line}" for line in error.problems])
    doc = result_to_json(result, seconds)
    if inp.constrained:
        doc["constrained_motion"] = None if cm is None else constrained_to_json(cm)
    if args.json:
        print(json.dumps(doc))
    elif result is None:
        print(f"{args.file}: no four-bar linkage found")
    else:
        la = doc["link_angles_deg"]
        print(f"type: {doc['type']}")
        print("link angles (deg): driving {driving:.4f}, coupler {coupler:.4f}, "
              "driven {driven:.4f}, fixed {fixed:.4f}".format(**la))
        for name, d in zip(("driving", "driven"), doc["dyads"]):
            m = ", ".join(f"{x:.6f}" for x in d["fixed_pivot"])
            p = ", ".join(f"{x:.6f}" for x in d["moving_pivot"])
            print(f"{name} dyad: fixed pivot ({m}), moving pivot ({p})")
        print(f"average position error: {doc['average_error_rad']:.6g} rad")
        print(f"order: {' '.join(str(i) for i in doc['order'])}"
              f" (order defect: {'yes' if doc['order_defect'] else 'no'}, "
              f"branch defect: {'yes' if doc['branch_defect'] else 'no'})")
        if cm is not None:
            print(f"constrained motion: residual {cm.residual:.3g} (plain interpolant "
                  f"{cm.interpolant_residual:.3g}, at the displacements {cm.lower_bound:.3g})")
        print(f"seconds: {seconds:.3f}")
    return 0 if result is not None else 1
