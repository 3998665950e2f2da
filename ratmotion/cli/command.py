"""What the ``ratmotion`` subcommands share: registration with the top-level parser, the
scene argument, and problem lines on stderr.

Each ``ratmotion.cli.<name>`` module registers itself with :func:`subcommand` and
prints the problems of a :class:`~ratmotion.errors.RatmotionError` with
:func:`print_problems` (one line each) or, for a command on a scene file, :func:`emit_errors`
(``FILE: field: reason`` lines, also as ``{"scene", "errors"}`` on stdout with ``--json``).

The library names the argument a bad value was given as (``rel_gap: ...``); where a command
passes an option's value on, :func:`as_flags` writes that argument as the option
(``--rel-gap: ...``, table :data:`FLAGS`) in the lines it prints.

Every file or folder a command writes is checked first with :func:`check_output_path` (one
line naming the option, exit code 2, before any work): no folders are created for a file.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import sys
import tempfile
from collections.abc import Callable, Iterable
from typing import Any

from ratmotion.errors import InvalidInputError, file_prefixed

__all__ = ["FLAGS", "as_flags", "subcommand", "scene_argument", "print_problems",
           "file_prefixed", "emit_errors", "check_output_path"]

#: The command-line option of each library argument whose value a subcommand passes on
#: (check, sweep, plan).
FLAGS = {
    "tolerance": "--tolerance",
    "clearance": "--clearance",
    "clearance_gap": "--clearance-gap",
    "rel_gap": "--rel-gap",
    "planner": "--planner",
    "time_limit": "--time-limit",
    "seed": "--seed",
    "max_speed": "--max-speed",
    "max_acceleration": "--max-acceleration",
    "max_angular_speed": "--max-angular-speed",
    "max_angular_acceleration": "--max-angular-acceleration",
}


def as_flags(problems: Iterable[Any], fields: Iterable[str]) -> list[str]:
    """Problem lines with a leading ``field:`` of ``fields`` (arguments whose value the command
    took from its options) written as that option, ``--flag:`` (:data:`FLAGS`); other lines
    as they are."""
    wanted = {f"{f}:": f"{FLAGS[f]}:" for f in fields}
    out = []
    for line in problems:
        line = str(line)
        head, sep, rest = line.partition(" ")
        out.append(wanted[head] + sep + rest if head in wanted else line)
    return out


def subcommand(subparsers: Any, name: str, run: Callable[[argparse.Namespace], int], help: str,
               description: str) -> argparse.ArgumentParser:
    """Register subcommand ``name`` (its ``--help`` line and description) whose parsed
    arguments are run by ``run(args) -> exit code``; returns its parser."""
    p = subparsers.add_parser(name, help=help, description=description)
    p.set_defaults(run=run)
    return p


def input_path(text: str) -> str:
    """argparse ``type`` of an input file argument: a blank path is refused (it would name
    the current folder)."""
    if not text.strip():
        raise argparse.ArgumentTypeError(f"empty path {text!r}")
    return text


def scene_argument(p: argparse.ArgumentParser, what: str = "") -> None:
    """The positional ``SCENE`` argument, a scene file (TOML or JSON) ``what`` it holds."""
    p.add_argument("scene", metavar="SCENE", type=input_path,
                   help=f"scene file (TOML or JSON){' ' + what if what else ''}")


def print_problems(error: Any, stream: Any = None) -> None:
    """Print each problem of ``error`` (a RatmotionError) on its own line (stderr by default)."""
    stream = sys.stderr if stream is None else stream
    for line in getattr(error, "problems", (str(error),)):
        print(line, file=stream)


def emit_errors(scene_arg: str, error: Any, as_json: bool, flags: Iterable[str] = ()) -> int:
    """Print an error's problems, one ``FILE: field: reason`` line each (:func:`file_prefixed`)
    on stderr; also ``{"scene", "errors"}`` on stdout with --json.  ``flags``: the arguments
    whose value came from an option, named as that option (:func:`as_flags`).  Returns 2."""
    problems = file_prefixed(scene_arg, as_flags(getattr(error, "problems", (str(error),)), flags))
    for line in problems:
        print(line, file=sys.stderr)
    if as_json:
        print(json.dumps({"scene": scene_arg, "errors": problems}))
    return 2


def check_output_path(flag: str, path: str | os.PathLike | None, *, folder: bool = False) -> None:
    """Refuse an output path before any work, naming the option ``flag`` (InvalidInputError,
    one line): an empty path; for a file (``folder`` False) a path that is a folder, whose
    parent folder does not exist, or that cannot be written (the file or, when new, its
    folder); for a folder a path that is a file or whose nearest existing ancestor is not a
    writable folder (missing folders below it are created by the command).  None (the option
    not given) passes."""
    if path is None:
        return
    text = os.fspath(path)
    if not text.strip():
        raise InvalidInputError(f"{flag}: empty path")
    too_long = _name_too_long(text)
    if too_long:
        raise InvalidInputError(f"{flag}: {text[:60]}...: {too_long}")
    if folder:
        if os.path.exists(text) and not os.path.isdir(text):
            raise InvalidInputError(f"{flag}: {text} is a file, not a folder")
        probe = os.path.abspath(text)
        while not os.path.exists(probe):
            probe = os.path.dirname(probe)
        if not os.path.isdir(probe):
            raise InvalidInputError(f"{flag}: {text}: {probe} is a file, not a folder")
        if (not os.path.isdir(probe) or not os.access(probe, os.W_OK | os.X_OK)
                or not _folder_writable(probe)):
            raise InvalidInputError(f"{flag}: {text}: folder {probe} is not writable")
        return
    if os.path.isdir(text) or text.endswith(("/", os.sep)):
        raise InvalidInputError(f"{flag}: {text} is a folder, not a file")
    parent = os.path.dirname(text) or "."
    if not os.path.isdir(parent):
        raise InvalidInputError(f"{flag}: {text}: {parent} is a file, not a folder"
                                if os.path.exists(parent) else
                                f"{flag}: {text}: folder {parent} does not exist")
    if os.path.exists(text):
        if not os.access(text, os.W_OK) or not _opens(text, "r+b"):
            raise InvalidInputError(f"{flag}: {text} is not writable")
    elif os.path.lexists(text):  # a link to nowhere
        raise InvalidInputError(f"{flag}: {text} is a broken symbolic link")
    elif not os.access(parent, os.W_OK | os.X_OK) or not _opens(text, "xb", remove=True):
        raise InvalidInputError(f"{flag}: {text}: folder {parent} is not writable")


def _name_too_long(text: str) -> str | None:
    """Why the file system refuses ``text`` as a name (a part longer than it allows), or None."""
    try:
        limit = os.pathconf(os.path.dirname(os.path.abspath(text)) or "/", "PC_NAME_MAX")
    except (OSError, ValueError):
        limit = 255
    parts = [p for p in os.fspath(text).split(os.sep) if p]
    if any(len(os.fsencode(p)) > limit for p in parts):
        return f"a name longer than the file system allows ({limit} bytes)"
    return None


def _folder_writable(folder: str) -> bool:
    """Whether a file can be made in ``folder`` (made and removed at once)."""
    try:
        with tempfile.TemporaryFile(dir=folder):
            pass
    except OSError:
        return False
    return True


def _opens(path: str, mode: str, remove: bool = False) -> bool:
    """Whether ``path`` opens in ``mode`` (a real probe: permission bits say nothing to root,
    nor about /proc or a read-only mount); a file made by the probe is removed."""
    try:
        with open(path, mode):
            pass
    except OSError:
        return False
    if remove:
        with contextlib.suppress(OSError):
            os.unlink(path)
    return True
