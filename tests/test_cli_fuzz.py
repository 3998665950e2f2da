"""Fuzz of the ``ratmotion`` command line (issue 28): no traceback and no silent drop.

The options of every subcommand are read from the argparse parser itself
(:func:`ratmotion.cli.main.build_parser`), so that a new option is fuzzed without a change
here.  Hypothesis draws a few of them (positional arguments included) with adversarial values
('', ' ', 'nan', 'inf', '-inf', '-1', '0', '1e-300', '1e300', '1e309', 'abc', '0x10', a
400-digit number, paths under /proc, a path in a missing folder, a folder where a file is
expected, very long names, unicode, values with '=' or a leading '-', given as ``--opt V`` or
``--opt=V``) and runs ``ratmotion.cli.main.main(argv)`` in-process on small scenes.  Every run:

* raises nothing but argparse's ``SystemExit(2)``, exits with 0, 1, 2 or 3 and prints no
  traceback;
* with exit code 2 prints one line per problem on stderr, none empty or repeated, each naming
  an option, a positional argument or a file given on the command line (warnings and stage
  timings excepted), one of them an option or value that the fuzz gave (the runs on the bare base
  command lines are valid: each fuzz runs its base alone first);
* no silent drop: exits with 2 when a value is invalid for its option; and, the other way
  round, a run whose every value is valid does not exit with 2.

What is invalid is derived from the parser where it can be: argparse's own conversion (``type``),
``choices``, a flag given a value, a value that argparse reads as an option; and the option's
kind read off its metavar and help text (:func:`kind_of`).  An output file is refused when
blank, a folder, in a missing folder, under /proc, with a name longer than the file system
allows or with a suffix that its help does not list (``FILE.csv``; a picture: .png, .svg, .pdf;
GIF, MP4, HTML, STL, GLB; a picture format other than the one the option is named after is not
judged); an output folder when blank, a file, under a file, under /proc or too long; an input
file always (no adversarial value names a valid input); an option whose help begins "spatial
scenes:" on the planar base scenes; an option of another form of the command (an argument
group titled ``COMMAND MODE``, as ``fourbar approximate``) in the base's form (the bases are the
plain forms: ``fourbar approximate``, owned elsewhere and in progress, is not one).  Explicit
tables hold the rest: the numeric options (:data:`NUMBERS`, checked against the parser's
defaults and the ranges that the help states), the free text options (:data:`TEXTS`), the
options that need another one (:data:`NEEDS`).  :func:`test_tables_cover_the_parser` fails
when an option has no kind or rule, or a table entry is stale.

Bounded runs: where a subcommand has ``--time-limit``, ``--time-limit CAP`` is appended after
the fuzzed options so that it wins, unless the fuzz gave it an invalid value (which must be
refused).  Options whose valid values make a run long are drawn only with other values
(:data:`BOUNDED`, each with its reason).  Bugs found here and not fixed yet are listed in
:data:`KNOWN` (skipped in the fuzz, with a test pinning each); the bugs found so far are fixed
and their regression tests are at the end.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import re
import tempfile
import warnings
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from conftest import scaled_examples
from hypothesis import HealthCheck, assume, example, given, settings
from hypothesis import strategies as st

from ratmotion.cli.main import COMMANDS, build_parser, main
from ratmotion.pictures.drawing import PICTURE_SUFFIXES

ROOT = Path(__file__).resolve().parents[1]
SCENES = ROOT / "scenes"
#: Seconds of the time budget appended after the fuzzed options.
CAP = "0.3"
#: Bytes in one path component (Linux file systems).
NAME_MAX = 255
#: What argparse takes for a negative number rather than an option (argparse's own pattern).
NEGATIVE = re.compile(r"^-\d+$|^-\d*\.\d+$")

#: Values every option is given (paths relative to the run's folder, which holds ``folder/``
#: and ``file.txt`` and nothing else).
ADVERSARIAL = ("", " ", "nan", "inf", "-inf", "-1", "0", "1e-300", "1e300", "1e309", "abc",
               "0x10", "9" * 400, "/proc/ratmotion-fuzz/x", "/proc/self/status", "/proc",
               "missing/x", "folder", "folder/", "file.txt", "x" * 300, "ünï😀∆", "a=b", "-x",
               "--x=1")


# ---- tables ------------------------------------------------------------------------------
@dataclass(frozen=True)
class Rule:
    """Which values an option takes: ``valid(x)`` True, False (refused: exit code 2) or None
    (it depends on the scene, not asserted); ``examples`` are valid values drawn besides
    :data:`ADVERSARIAL` (and a boundary or two)."""

    valid: Callable[[Any], bool | None]
    examples: tuple[str, ...] = ()


def _open01(x: float) -> bool:
    return 0 < x < 1


def _positive_finite(x: float) -> bool:
    return 0 < x < math.inf


def _nonnegative_finite(x: float) -> bool:
    return 0 <= x < math.inf


def _budget(x: float) -> bool:
    return x > 0  # inf allowed (no budget), NaN not


def _limit(x: float) -> bool | None:
    """A plan speed or acceleration limit: finite and > 0; extreme ones may make the motion's
    duration unrepresentable for this scene (then refused, naming the option)."""
    if not _positive_finite(x):
        return False
    return None if not 1e-200 < x < 1e200 else True


def _rate(x: float) -> bool | None:
    """``plan --rate``: finite and > 0; a very high rate asks for more samples than an export
    writes (then refused)."""
    if not _positive_finite(x):
        return False
    return None if x > 1e5 else True


#: The numeric options: (subcommand, option) -> rule (the ranges of the help texts and of the
#: library checks the options are passed to).
NUMBERS: dict[tuple[str, str], Rule] = {
    ("check", "--tolerance"): Rule(_open01, ("0.5", "1e-3", "1")),
    ("check", "--clearance"): Rule(_nonnegative_finite, ("0.5", "2")),
    ("check", "--clearance-gap"): Rule(_open01, ("0.5", "1")),
    ("check", "--time-limit"): Rule(_budget, ("0.05",)),
    ("sweep", "--rel-gap"): Rule(_open01, ("0.5", "1")),
    ("sweep", "--time-limit"): Rule(_budget, ("0.05",)),
    ("plan", "--time-limit"): Rule(_positive_finite, ("0.2",)),
    ("plan", "--seed"): Rule(lambda n: 0 <= n <= 2**32 - 1, ("7", str(2**32 - 1), str(2**32))),
    ("plan", "--max-speed"): Rule(_limit, ("2",)),
    ("plan", "--max-acceleration"): Rule(_limit, ("2",)),
    ("plan", "--max-angular-speed"): Rule(_limit, ("2",)),
    ("plan", "--max-angular-acceleration"): Rule(_limit, ("2",)),
    ("plan", "--rate"): Rule(_rate, ("50",)),
    ("show", "--positions"): Rule(lambda n: 2 <= n <= 2000, ("2", "5", "1", "2001")),
    ("certify-path", "--clearance"): Rule(_nonnegative_finite, ("0.5",)),
    ("batch", "--jobs"): Rule(lambda n: n >= 1, ("1", "2")),
    ("batch", "--timeout"): Rule(_positive_finite, ("5",)),
    # fourbar approximate (refused with the base's four-bar file, the synthesis form)
    ("fourbar", "--link-angles"): Rule(lambda x: None if 0 < x < 180 else False, ("60",)),
    ("fourbar", "--tolerance"): Rule(_positive_finite, ("1e-3",)),
    ("fourbar", "--loop"): Rule(lambda n: None if n >= 0 else False, ("1",)),
    ("fourbar", "--point"): Rule(lambda x: math.isfinite(x), ("0.5",)),
    ("fourbar", "--radius"): Rule(_positive_finite, ("0.5",)),
}


def _planner(name: str) -> bool:
    from ratmotion.planning.planner.ompl_adapter import PLANNERS

    return name in PLANNERS


_BODY_ARITY = {"box": 3, "sphere": 1, "cylinder": 2, "capsule": 2}


def _body(spec: str) -> bool | None:
    """``import --body``, read off its help: box:LX,LY,LZ, sphere:R, cylinder:R,H, capsule:R,H
    (positive finite numbers) or mesh:PATH (not judged here: it depends on the file)."""
    kind, sep, rest = spec.partition(":")
    if kind == "mesh" and sep:
        return None if rest.strip() else False
    if kind not in _BODY_ARITY or not sep:
        return False
    try:
        values = [float(v) for v in rest.split(",")]
    except ValueError:
        return False
    return len(values) == _BODY_ARITY[kind] and all(math.isfinite(v) and v > 0 for v in values)


#: The options taking free text: (subcommand, option) -> rule.
TEXTS: dict[tuple[str, str], Rule] = {
    ("plan", "--planner"): Rule(_planner, ("RRTConnect", "RRT", "rrtconnect")),
    ("import", "--body"): Rule(_body, ("sphere:0.1", "box:1,2,3", "capsule:0.1,0.5",
                                       "cylinder:0.2,1", "sphere:-1", "sphere:nan", "sphere:1e309",
                                       "box:1,2", "cone:1,2", "mesh:", "sphere:")),
    # a non-blank address is judged by Dask (and only blank ones are drawn, see BOUNDED)
    ("batch", "--scheduler"): Rule(lambda v: False if not v.strip() else None),
}

#: Options that are refused unless one of the others is given too.
NEEDS: dict[tuple[str, str], tuple[str, ...]] = {
    ("plan", "--rate"): ("--export",),
    ("batch", "--resume"): ("--rows", "--report"),
}
#: Output options whose name rules go beyond the suffixes that the help lists.
OUTPUT_RULES: dict[tuple[str, str], Callable[[str], bool]] = {
    # import writes TOML: a .json scene file would be read as JSON
    ("import", "--out"): lambda path: os.path.splitext(path)[1].lower() != ".json",
}
#: Valid values of optional input files.
VALID_INPUTS: dict[tuple[str, str], str] = {("show", "--scene"): str(SCENES / "free.toml")}


def _not_number_above(limit: float) -> Callable[[str, bool | None], bool]:
    """Values refused anyway (quick), and numbers up to ``limit``."""
    def allowed(value: str, verdict: bool | None) -> bool:
        try:
            return verdict is False or not float(value) > limit
        except ValueError:
            return True
    return allowed


def _invalid_only(value: str, verdict: bool | None) -> bool:
    return verdict is False


#: Options drawn only with some of their values, to keep every run short (and clear of the
#: reported bugs): (subcommand, option) -> (reason, allowed(value, verdict)).
BOUNDED: dict[tuple[str, str], tuple[str, Callable[[str, bool | None], bool]]] = {
    ("batch", "--scheduler"): ("a valid address waits for a Dask scheduler, an invalid one "
                               "imports distributed (~1 s): only blank ones",
                               lambda value, verdict: not value.strip()),
    ("batch", "--render"): ("a valid folder gets a picture per scene, drawn in the workers "
                            "(1-2 s)", _invalid_only),
    ("batch", "--report"): ("an HTML report draws a thumbnail per scene (1-2 s)",
                            lambda value, verdict: not value.lower().endswith(".html")),
    ("batch", "--jobs"): ("a huge count builds a worker object per job before one runs "
                          "(reported: --jobs 1000000000 takes hours)",
                          _not_number_above(64)),
    ("batch", "--timeout"): ("a timeout above ~1e9 s overflows the workers' wait, a traceback "
                             "(reported: --timeout 1e300); one below a job's start-up makes every "
                             "row a timeout, a missing scene file's too (not an error)",
                             lambda value, verdict: verdict is False
                             or 1 <= float(value) <= 1e6),
    ("sweep", "--png"): ("a valid picture draws Figure 3 with its hulls (~1.5 s)", _invalid_only),
    ("sweep", "--svg"): ("a valid picture draws Figure 3 with its hulls (~1.5 s)", _invalid_only),
    ("show", "--positions"): ("up to 2000 positions are drawn (~2.5 s)", _not_number_above(50)),
    ("fourbar", "--png"): ("the picture takes ~0.5 s", _invalid_only),
    ("check", "--png"): ("the collision picture takes ~0.5 s", _invalid_only),
    ("check", "--svg"): ("the collision picture takes ~0.5 s", _invalid_only),
    # every command's animations and 3-D view
    ("*", "--gif"): ("an animation renders its frames (seconds)", _invalid_only),
    ("*", "--mp4"): ("an animation renders its frames (seconds)", _invalid_only),
    ("*", "--html"): ("the 3-D view (spatial scenes, refused on the planar bases)",
                      _invalid_only),
}

#: Reported bugs not fixed yet: (subcommand, option) -> (report, the values hit); the fuzz
#: skips its silent-drop assertion for these values.  (Empty: every bug found is fixed.)
KNOWN: dict[tuple[str, str], tuple[str, Callable[[str], bool]]] = {}


# ---- the options of the parser -------------------------------------------------------------
@dataclass(frozen=True)
class Option:
    """One argument of a subcommand as its parser declares it."""

    command: str
    name: str                       # the longest option string, or the positional's metavar
    flags: tuple[str, ...]          # option strings (() for a positional)
    position: int | None            # index among the positionals
    kind: str                       # flag, choice, number, text, file-in, file-out, folder-out
    convert: Any                    # argparse's type
    choices: tuple[str, ...] | None
    suffixes: tuple[str, ...] | None  # file-out: the suffixes its help lists (None: any)
    default: Any
    count: int = 1                  # values after the option (nargs=N: N, the same one N times)
    mode: str | None = None         # only in the form "COMMAND MODE ..." (its argument group)
    spatial: bool = False           # for spatial scenes only (help: "spatial scenes: ...")
    preferred: str | None = None    # a picture option's own format (--png: .png), else None

    @property
    def key(self) -> tuple[str, str]:
        return (self.command, self.name)


def subparsers() -> dict[str, argparse.ArgumentParser]:
    """The subcommands' parsers, by name."""
    parser = build_parser()
    action = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    return dict(action.choices)


def _name(action: argparse.Action) -> str:
    if action.option_strings:
        return max(action.option_strings, key=len)
    return action.metavar or action.dest


def kind_of(command: str, action: argparse.Action) -> str:
    """The kind of an argument, from its declaration, metavar and help text."""
    key = (command, _name(action))
    text = action.help or ""
    if action.nargs == 0:
        return "flag"
    if action.choices is not None:
        return "choice"
    if key in NUMBERS or action.type in (int, float):
        return "number"
    if key in TEXTS:
        return "text"
    if action.metavar == "DIR":
        return "folder-out"
    if not action.option_strings:
        return "file-in"
    if action.metavar == "FILE" or re.search(r"\b(write|output|append)", text):
        return "file-out"
    if re.search(r"\b(file|scene)\b", text):
        return "file-in"
    return "unknown"


def suffixes_of(action: argparse.Action) -> tuple[str, ...] | None:
    """The suffixes that an output file's help lists (``FILE.csv``; a picture), None: any."""
    text = f"{action.metavar or ''} {action.help or ''}"
    listed = re.findall(r"\bFILE(\.[a-z]+)\b", text)
    if listed:
        return tuple(listed)
    if re.search(r"\bpicture\b", text):
        return PICTURE_SUFFIXES
    formats = re.findall(r"\b(GIF|MP4|HTML|STL|GLB)\b", action.help or "")
    return tuple(dict.fromkeys(f".{f.lower()}" for f in formats)) or None


def preferred_of(action: argparse.Action, suffixes: tuple[str, ...] | None) -> str | None:
    """The format a picture option is named after (``--png``: .png) unless its help says the
    suffix decides."""
    own = f".{_name(action).lstrip('-')}"
    if suffixes != PICTURE_SUFFIXES or own not in suffixes or "by suffix" in (action.help or ""):
        return None
    return own


def options(command: str, parser: argparse.ArgumentParser | None = None) -> list[Option]:
    """Every argument of ``command`` but ``--help``, in the parser's order."""
    parser = subparsers()[command] if parser is None else parser
    modes = {id(a): g.title.split()[1] for g in parser._action_groups
             if re.fullmatch(rf"{re.escape(command)} \w+", g.title or "") for a in g._group_actions}
    out, position = [], 0
    for action in parser._actions:
        if isinstance(action, argparse._HelpAction):
            continue
        pos = None
        if not action.option_strings:
            pos, position = position, position + 1
        mode = modes.get(id(action))
        m = re.match(r"(\w+): ", action.help or "")
        if mode is None and pos is not None and m and m.group(1) in modes.values():
            mode = m.group(1)  # a positional of that form ("approximate: a linkage ...")
        kind = kind_of(command, action)
        suffixes = suffixes_of(action) if kind == "file-out" else None
        out.append(Option(command, _name(action), tuple(action.option_strings), pos, kind,
                          action.type,
                          None if action.choices is None else tuple(map(str, action.choices)),
                          suffixes, action.default,
                          action.nargs if isinstance(action.nargs, int) else 1, mode,
                          (action.help or "").startswith("spatial scenes:"),
                          preferred_of(action, suffixes)))
    return out


def values_of(opt: Option) -> list[str]:
    """The values drawn for ``opt``: :data:`ADVERSARIAL` and those of its kind."""
    pool = list(ADVERSARIAL)
    if opt.kind in ("number", "text"):
        rule = (NUMBERS if opt.kind == "number" else TEXTS).get(opt.key)
        pool += rule.examples if rule is not None else ()
    elif opt.kind == "choice":
        pool += list(opt.choices) + [c.upper() for c in opt.choices]
    elif opt.kind == "file-out":
        ends = list(opt.suffixes or ()) + ["", ".txt"]
        stems = ["out", "ünï😀", "a=b", "-1", "y" * 200, "x" * 300, "folder/out", "missing/out",
                 "/proc/ratmotion-fuzz/out"]
        pool += [s + e for s in stems for e in ends]
    elif opt.kind == "folder-out":
        pool += ["new", "new/sub", "ünï😀", "y" * 200, "file.txt/sub"]
    elif opt.kind == "file-in" and opt.key in VALID_INPUTS:
        pool.append(VALID_INPUTS[opt.key])
    return list(dict.fromkeys(pool))


# ---- the oracle ---------------------------------------------------------------------------
def _too_long(path: str) -> bool:
    return any(len(os.fsencode(part)) > NAME_MAX for part in path.split("/"))


def _output_file(opt: Option, path: str) -> bool | None:
    """Whether ``path`` (relative to the current folder) is a file the option can write (None:
    a picture format other than the option's own, which some commands take)."""
    parent = os.path.dirname(path) or "."
    rule = OUTPUT_RULES.get(opt.key)
    suffix = os.path.splitext(path)[1].lower()
    if (not path.strip() or path.endswith("/") or os.path.isdir(path) or _too_long(path)
            or not os.path.isdir(parent) or path.startswith("/proc")
            or (opt.suffixes is not None and suffix not in opt.suffixes)
            or (rule is not None and not rule(path))):
        return False
    return None if opt.preferred not in (None, suffix) else True


def _output_folder(path: str) -> bool:
    """Whether ``path`` is a folder the option can write into (missing folders are made)."""
    if not path.strip() or _too_long(path) or path.startswith("/proc"):
        return False
    probe = os.path.abspath(path)
    while not os.path.exists(probe):
        probe = os.path.dirname(probe)
    return os.path.isdir(probe)


def verdict(opt: Option, value: str, joined: bool) -> bool | None:
    """Whether ``value`` given to ``opt`` (as ``--opt=value`` when ``joined``) is valid: True,
    False (exit code 2 expected) or None (not judged).  Called in the run's folder, before the
    run."""
    if opt.kind == "flag":
        return not joined
    if not joined and value.startswith("-") and not NEGATIVE.match(value):
        return False  # argparse reads it as an option: "expected one argument"
    if opt.kind == "choice":
        return value in opt.choices
    if opt.kind == "number":
        try:
            x = opt.convert(value)
        except (TypeError, ValueError):
            return False  # argparse: "invalid float value"
        rule = NUMBERS.get(opt.key)  # (a missing rule fails test_tables_cover_the_parser)
        return None if rule is None else rule.valid(x)
    if opt.kind == "text":
        rule = TEXTS.get(opt.key)
        return None if rule is None else rule.valid(value)
    if opt.kind == "file-in":
        return value == VALID_INPUTS.get(opt.key)
    if opt.kind == "file-out":
        return _output_file(opt, value)
    if opt.kind == "folder-out":
        return _output_folder(value)
    return None  # no kind: fails test_tables_cover_the_parser


def verdicts(picks: list[tuple[Option, str, bool]], base: list[str]) -> list[bool | None]:
    """:func:`verdict` of each pick on the command line ``base``, with the rules that involve
    other arguments: an option of another form of the command than the base's (``fourbar
    approximate``), one for spatial scenes only (the bases are planar), :data:`NEEDS`."""
    given = {o.name for o, _, _ in picks}
    first = next((v for o, v, _ in picks if o.position == 0), base[0])
    out = []
    for opt, value, joined in picks:
        v = verdict(opt, value, joined)
        if v is not False and (opt.spatial or opt.mode not in (None, first)):
            v = False
        needs = NEEDS.get(opt.key)
        if v is not False and needs and not given.intersection(needs):
            v = False
        out.append(v)
    return out


# ---- the runs ----------------------------------------------------------------------------
_PLAN_SCENE = """format = "ratmotion-scene/1"
name = "tiny"
space = "planar"
[workspace]
bounds = [[-2.0, -4.0], [12.0, 4.0]]
[body]
polygon = [[-0.5, -0.5], [0.5, -0.5], [0.5, 0.5], [-0.5, 0.5]]
[plan]
start = [0.0, 0.0, 0.0]
goal = [9.0, 0.0, 0.0]
time_limit = 1.0
"""
_MOVEIT_SCENE = ("demo\n* box1\n1 0 0\n0 0 0 1\n1\nbox\n1 2 0.1\n0 0 0.5\n0 0 0 1\n"
                 "0.5 0.5 0.5 1\n0\n.\n")


@pytest.fixture(scope="module")
def inputs(tmp_path_factory) -> dict[str, str]:
    """The input files of the base command lines (absolute paths, read only)."""
    from ratmotion.motions.fourbar import SphericalFourBar
    from ratmotion.motions.interpolate import interpolate_poses
    from ratmotion.motions.motion_json import write_motion

    d = tmp_path_factory.mktemp("cli-fuzz-inputs")
    (d / "plan.toml").write_text(_PLAN_SCENE)
    (d / "path.txt").write_text("1 3 0\n5 3 0.5\n9 3 0\n")   # free in scenes/free.toml
    (d / "demo.scene").write_text(_MOVEIT_SCENE)
    write_motion(interpolate_poses(np.array([[0.0, 0.0, 0.0], [2.0, 1.0, 0.5], [4.0, 0.0, 1.0]])
                                   ).motion, d / "motion.json")
    a, b, c, g = np.radians([20.0, 70.0, 50.0, 75.0])  # a crank-rocker's coupler positions
    lk = SphericalFourBar.from_link_angles(a, b, c, g, world=[0.1, 0.2, 0.3, 0.9],
                                           body=[0.3, -0.1, 0.2, 0.8])
    q = lk.loop_positions(lk.loops()[0], np.linspace(0.05, 0.45, 6))
    (d / "fourbar.json").write_text(json.dumps({
        "format": "ratmotion-fourbar/1", "displacements": [{"q": list(map(float, x))} for x in q],
        "synthesis": {"starts": 4}}))
    return {p.stem: str(p) for p in d.iterdir()}


def bases(inputs: dict[str, str]) -> dict[str, list[list[str]]]:
    """Valid, quick command lines of each subcommand (positionals first, in order)."""
    free, hit = str(SCENES / "free.toml"), str(SCENES / "collision.toml")
    return {
        "interpolate": [[hit]],
        "show": [[inputs["motion"], "--png", "base.png"]],
        "plan": [[inputs["plan"]]],
        "import": [[inputs["demo"], "-o", "base.toml"]],
        "check": [[free], [hit]],
        "certify-path": [[free, inputs["path"]]],
        "sweep": [[hit]],
        "fourbar": [[inputs["fourbar"]]],
        "batch": [[free, "--jobs", "1"]],
        "examples": [["ex"]],
    }


#: Declared examples per subcommand (the ci profile halves them, at least 5); the commands
#: whose every run draws a picture or plans get fewer.
EXAMPLES = {"plan": 3, "show": 3, "fourbar": 5, "batch": 5}

#: argparse's one line (the subcommand's parser, or the top one for unrecognized arguments).
ARGPARSE = re.compile(r"^ratmotion(?: [\w-]+)?: error: ")
#: ``batch``'s progress (``[i/n] PATH: verdict``, naming the scene).
PROGRESS = re.compile(r"^\[\d+/\d+\] ")
#: Lines that report no problem: warnings and stage timings (``[  0.01 s] stage: ...``).
NOT_PROBLEMS = re.compile(r"^(warning: |\[\s*[\d.]+ s\] )")


def _argv(command: str, base: list[str], picks: list[tuple[Option, str, bool]],
          budget: Option | None, budget_ok: bool) -> list[str]:
    argv = [command, *base]
    given = next((i for i, t in enumerate(base) if t.startswith("-")), len(base))  # positionals
    for opt, value, joined in sorted(picks, key=lambda p: p[0].position is None):
        if opt.position is not None and opt.position < given:
            argv[1 + opt.position] = value
        elif opt.position is not None:  # an optional positional the base leaves out
            argv.insert(1 + given, value)
            given += 1
        elif opt.kind == "flag":
            argv.append(f"{opt.name}={value}" if joined else opt.flags[0])
        elif joined:
            argv.append(f"{opt.name}={value}")
        else:  # short and long spellings; nargs=N: the value N times
            argv += [opt.flags[len(value) % len(opt.flags)], *[value] * opt.count]
    if budget is not None and budget_ok:
        argv += [budget.name, CAP]
    return argv


def names_something(line: str, names: set[str], tokens: list[str]) -> bool:
    """Whether a problem line names an option or positional argument (``names``), or a file or
    value given on the command line (``tokens``), or an existing file."""
    if ARGPARSE.match(line):  # "argument --x: ...", "... required: SCENE", "unrecognized ...: -x"
        return any(n in line for n in names) or any(t.strip() and t in line for t in tokens)
    line = PROGRESS.sub("", line)
    if any(line.startswith(f"{t}:") for t in tokens):
        return True
    head = line.split(": ", 1)[0]
    if any(t.strip() and head.startswith(t.rstrip("/") + "/") for t in tokens):
        return True  # a file in a folder given
    return all(part in names for part in head.split("/")) or os.path.exists(head.split(":")[0])


def run_cli(argv: list[str], capsys) -> tuple[int, str, str]:
    """``main(argv)``: (exit code, stdout, stderr); argparse's SystemExit must carry 2."""
    try:
        code = main(argv)
    except SystemExit as stop:
        assert stop.code == 2, (argv, stop.code)
        code = 2
    out, err = capsys.readouterr()
    return code, out, err


def _known(opt: Option, value: str) -> bool:
    """Whether ``value`` hits a reported bug of ``opt`` (:data:`KNOWN`)."""
    known = KNOWN.get(opt.key)
    return known is not None and known[1](value)


def check_run(argv: list[str], picks: list[tuple[Option, str, bool]], found: list[bool | None],
              all_names: set[str], capsys) -> None:
    """Run ``argv`` and assert the rules of the module docstring (``found``: the
    :func:`verdicts` of ``picks``; both, and :func:`_known`, judged before the run, which may
    make files and folders)."""
    known = [_known(o, v) for o, v, _ in picks]
    code, out, err = run_cli(argv, capsys)
    what = f"ratmotion {' '.join(map(repr, argv))}: exit {code}\n{err}"
    assert code in (0, 1, 2, 3), what
    assert "Traceback" not in err and "Traceback" not in out, what
    if code == 2:
        lines = err.splitlines()
        problems = [ln for ln in lines if not NOT_PROBLEMS.match(ln)]
        assert problems and all(ln.strip() for ln in lines), what
        assert len(set(problems)) == len(problems), what
        given = argv[1:] + [x for _, v, _ in picks for x in (v, os.path.normpath(v or "."))]
        tokens = [t for t in given if t.strip()] + [t for t in given if not t.strip()]
        for line in problems:
            assert names_something(line, all_names, tokens), f"names nothing: {line!r}\n{what}"
        assert picks, f"the base command line is refused\n{what}"
        drawn = {n for o, _, _ in picks for n in (o.name, *o.flags)} | {
            x for _, v, _ in picks if v.strip() for x in (v, os.path.normpath(v))}
        if not any((o.position is not None and not v.strip()) or k
                   for (o, v, _), k in zip(picks, known)):  # (a blank positional: the path '.')
            assert any(ARGPARSE.match(ln) or any(n in ln for n in drawn) for ln in problems), what
    for (opt, value, _), v, k in zip(picks, found, known):
        if v is False and not k:
            assert code == 2, f"silent drop: {opt.name} {value!r}\n{what}"
    if picks and all(v is True for v in found):
        assert code != 2, f"a valid command line refused\n{what}"


def _layout(tmp_path: Path) -> Path:
    """A fresh folder for one run: ``folder/`` (empty) and ``file.txt`` (not a scene)."""
    work = Path(tempfile.mkdtemp(prefix="run-", dir=tmp_path))
    (work / "folder").mkdir()
    (work / "file.txt").write_text("x\n")
    return work


@pytest.mark.parametrize("command", COMMANDS)
def test_fuzz_cli_options(command, inputs, tmp_path, monkeypatch, capsys):
    """Hypothesis draws up to three arguments of ``command`` with adversarial values."""
    monkeypatch.setattr(warnings, "showwarning", warnings.showwarning)  # main() replaces it
    opts = options(command)
    all_names = {n for o in opts for n in (o.name, *o.flags)}
    budget = next((o for o in opts if o.name == "--time-limit"), None)
    base_lines = bases(inputs)[command]

    pick = st.sampled_from(opts).flatmap(lambda o: st.tuples(
        st.just(o), st.sampled_from(values_of(o)),
        st.booleans() if o.position is None and o.name.startswith("--") and o.count == 1
        else st.just(False)))

    @settings(max_examples=scaled_examples(EXAMPLES.get(command, 12)), deadline=None,
              suppress_health_check=[HealthCheck.filter_too_much, HealthCheck.too_slow])
    @given(base=st.sampled_from(base_lines),
           picks=st.lists(pick, min_size=1, max_size=3, unique_by=lambda p: p[0].name))
    @example(base=base_lines[0], picks=[])
    def fuzz(base, picks):
        work = _layout(tmp_path)
        monkeypatch.chdir(work)
        found = verdicts(picks, base)
        for (opt, value, _), v in zip(picks, found):
            bounded = BOUNDED.get(opt.key, BOUNDED.get(("*", opt.name)))
            assume(bounded is None or bounded[1](value, v))
        budget_ok = True
        for (opt, _, _), v in zip(picks, found):
            if opt is budget and v is False:
                budget_ok = False  # the invalid budget must be refused, not overridden
        argv = _argv(command, base, picks, budget, budget_ok)
        check_run(argv, picks, found, all_names, capsys)

    fuzz()


# ---- the tables against the parser ---------------------------------------------------------
def test_tables_cover_the_parser(inputs):
    """Every argument has a kind; every numeric and text option its rule, whose examples are
    valid or refused as declared, that accepts the parser's default and agrees with a range the
    help states (``0 < G < 1``); no table names an option that does not exist; every
    subcommand has a base command line."""
    every = {o.key: o for c in COMMANDS for o in options(c)}
    assert not [k for k, o in every.items() if o.kind == "unknown"]
    assert sorted(k for k, o in every.items() if o.kind == "number") == sorted(NUMBERS)
    assert sorted(k for k, o in every.items() if o.kind == "text") == sorted(TEXTS)
    for table in (NEEDS, OUTPUT_RULES, VALID_INPUTS, BOUNDED, KNOWN):
        assert {k for k in table if k[0] != "*"} <= set(every), set(table) - set(every)
        assert {k[1] for k in table} <= {k[1] for k in every}, table
    assert sorted(bases(inputs)) == sorted(COMMANDS)
    # the options for spatial scenes only are refused because every base scene is planar
    from ratmotion.planning.scene.loader import load_scene

    for command, lines in bases(inputs).items():
        if any(o.spatial for o in options(command)):
            assert all(load_scene(line[0]).space == "planar" for line in lines), command
    parsers = subparsers()
    for key, rule in NUMBERS.items():
        opt = every[key]
        if opt.default is not None:
            assert rule.valid(opt.default) is True, key
        action = next(a for a in parsers[key[0]]._actions if _name(a) == key[1])
        m = re.search(r"\((-?[\d.]+) < \w+ < (-?[\d.]+)", action.help or "")
        if m:
            lo, hi = float(m.group(1)), float(m.group(2))
            assert rule.valid(lo) is False and rule.valid(hi) is False, key
            assert rule.valid(0.5 * (lo + hi)) is True, key
    # the kinds read off the help texts, where a wrong reading would hide a silent drop
    assert every[("interpolate", "--export")].suffixes == (".csv", ".path")
    assert every[("batch", "--report")].suffixes == (".json", ".csv", ".html")
    assert every[("sweep", "--png")].suffixes == PICTURE_SUFFIXES
    assert every[("plan", "--out")].kind == "folder-out"
    assert every[("show", "--scene")].kind == "file-in"
    assert every[("import", "--out")].kind == "file-out"


def test_oracle_on_known_values(tmp_path, monkeypatch):
    """The oracle itself: a few values whose fate is clear from the help texts."""
    monkeypatch.chdir(_layout(tmp_path))
    every = {o.key: o for c in COMMANDS for o in options(c)}
    png = every[("sweep", "--png")]
    assert verdict(png, "out.png", False) and verdict(png, "folder/out.png", True)
    assert verdict(png, "out.svg", False) is None  # sweep takes it, check --png does not
    assert verdict(every[("interpolate", "--png")], "out.svg", False)  # "by suffix"
    for bad in ("", " ", "out", "out.txt", "folder", "folder/", "missing/out.png",
                "/proc/x.png", "x" * 300 + ".png", "-x"):
        assert verdict(png, bad, False) is False, bad
    assert verdict(png, "-x.png", True) is True  # --png=-x.png is a file name
    tol = every[("check", "--tolerance")]
    assert [verdict(tol, v, False) for v in ("0.5", "1", "nan", "-inf", "abc", "0x10")] == \
        [True, False, False, False, False, False]
    assert verdict(every[("check", "--json")], "1", True) is False
    out = every[("plan", "--out")]
    assert verdict(out, "new/sub", False) and verdict(out, "folder", False)
    assert verdict(out, "file.txt/sub", False) is False and verdict(out, "/proc/x", False) is False
    rate = every[("plan", "--rate")]
    assert verdicts([(rate, "50", False)], ["p.toml"]) == [False]
    assert verdicts([(rate, "50", False), (every[("plan", "--export")], "t.csv", False)],
                    ["p.toml"]) == [True, True]


# ---- regressions of the bugs the fuzz found (and fixed) -----------------------------------
def _fail_if_called(*args, **kwargs):
    raise AssertionError("the work ran before the option was refused")


def test_show_refuses_an_empty_scene(inputs, tmp_path, monkeypatch, capsys):
    """``show --scene ''`` was taken for "no --scene" (exit 0, the default figure)."""
    monkeypatch.chdir(tmp_path)
    code, _, err = run_cli(["show", inputs["motion"], "--png", "s.png", "--scene", ""], capsys)
    assert code == 2 and err.splitlines() == ["--scene: empty path"]
    assert not (tmp_path / "s.png").exists()


def test_import_refuses_an_empty_body_and_a_json_output(inputs, tmp_path, monkeypatch, capsys):
    """``import --body ''`` was taken for the default body; ``-o x.json`` wrote TOML into a
    file that the scene loader then read as JSON (and refused)."""
    monkeypatch.chdir(tmp_path)
    code, _, err = run_cli(["import", inputs["demo"], "-o", "s.toml", "--body", ""], capsys)
    assert code == 2 and err.startswith("--body: ''") and len(err.splitlines()) == 1
    code, _, err = run_cli(["import", inputs["demo"], "-o", "s.JSON"], capsys)
    assert code == 2 and err.startswith("-o: s.JSON: ") and len(err.splitlines()) == 1
    assert sorted(os.listdir(tmp_path)) == []
    # the same scene written as TOML loads (a name without .toml is read as TOML too)
    assert run_cli(["import", inputs["demo"], "-o", "scene"], capsys)[0] == 0
    from ratmotion.planning.scene.loader import load_scene

    assert load_scene(tmp_path / "scene").space == "spatial"


def test_examples_refuses_a_name_too_long(tmp_path, monkeypatch, capsys):
    """``examples DIR`` with a name longer than NAME_MAX raised OSError (a traceback); with
    ``--force`` it printed a line per file naming none of the arguments."""
    monkeypatch.chdir(tmp_path)
    for force in ([], ["--force"]):
        code, _, err = run_cli(["examples", "x" * 300, *force], capsys)
        assert code == 2 and err.startswith("DIR: xxx") and len(err.splitlines()) == 1
        assert os.listdir(tmp_path) == []


@pytest.mark.parametrize("argv", [["sweep", "{hit}", "--png", "a.txt"],
                                  ["sweep", "{hit}", "--svg", "b"],
                                  ["show", "{motion}", "--png", "c.jpg"]])
def test_picture_suffix_refused_before_any_work(argv, inputs, tmp_path, monkeypatch, capsys):
    """A picture path without a picture suffix is refused first, naming the option (it was
    refused by the drawing, after the sweep or the motion file, naming only the path)."""
    import ratmotion.motions.motion_json as motion_json
    import ratmotion.planning.tasks.results as results

    monkeypatch.setattr(results, "sweep_scene", _fail_if_called)
    monkeypatch.setattr(motion_json, "read_motion", _fail_if_called)
    monkeypatch.chdir(tmp_path)
    argv = [a.format(hit=SCENES / "collision.toml", motion=inputs["motion"]) for a in argv]
    code, _, err = run_cli(argv, capsys)
    assert code == 2 and len(err.splitlines()) == 1 and f"{argv[2]}: {argv[3]}: unknown picture " \
        "format" in err
    assert os.listdir(tmp_path) == []


# ---- bugs the fuzz found, fixed: their regression tests ----------------------------------
def test_fourbar_refuses_an_empty_picture_path(inputs, tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    code, _, err = run_cli(["fourbar", inputs["fourbar"], "--png", ""], capsys)
    assert code == 2 and "--png" in err


def test_batch_huge_timeout_is_no_traceback(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    code, _, err = run_cli(["batch", str(SCENES / "free.toml"), "--jobs", "1", "--timeout",
                            "1e300"], capsys)
    assert code in (0, 2) and "Traceback" not in err
