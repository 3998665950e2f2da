"""``ratmotion batch PATH... [--task check|sweep|plan] [--jobs N] [--scheduler ADDRESS]
[--report FILE.json|FILE.csv|FILE.html] [--render DIR] [--out DIR] [--timeout S]``: many scenes
at once.

Runs the task on every scene under the paths (see :func:`ratmotion.planning.batch.discovery.discover`)
in worker processes (or on a Dask cluster with ``--scheduler tcp://HOST:PORT``) and prints one
line per scene, sorted by path, then the mismatches with ``[check] expect`` and a summary.
Progress goes to stderr (a bar on a terminal, plain lines otherwise).

Exit code: 2 if any scene is invalid (the others are still run and reported); else 1 if any
verdict mismatches its ``expect``, or is collision, undecided or timeout without an
``expect``, or a plan is no_path or budget; else 0.  Skipped scenes (lacking the task's
section) never count.  ``--out DIR`` (plan): each certified motion is written to
``DIR/<row>/motion.json`` (``<row>``: the row's picture name without suffix, unique per
path), as ``ratmotion plan --out`` writes it.  ``--timeout S`` counts from the moment a
worker begins the scene.

The command owns its options: it checks them all at once (the library's checks of the same
values name their arguments, ``jobs: ...``, which become the option's ``--jobs: ...`` here),
finds the scenes once, launches the fork server of its local workers before it imports the
batch runner (the server's imports then run while the command goes on) and hands the scene
list and the pool to :func:`ratmotion.planning.batch.runner.run_batch`.
"""

from __future__ import annotations

import argparse
import os
import sys
from collections import Counter
from collections.abc import Callable, Iterable
from typing import TYPE_CHECKING

from ratmotion.errors import InvalidInputError
from ratmotion.cli.command import subcommand

if TYPE_CHECKING:
    from ratmotion.planning.batch.runner import BatchResult, Job, RowAndPicture
    from ratmotion.planning.batch.workers import LocalPool

__all__ = ["add_parser", "run", "argument_problems", "format_row", "write_motions", "command_line"]


def command_line(args: argparse.Namespace) -> str:
    """The ``ratmotion batch`` command line that ``args`` stand for (options as parsed, shell
    quoted), shown in the HTML report's header."""
    import shlex

    argv = ["ratmotion", "batch", "--task", args.task]
    for option in ("jobs", "scheduler", "timeout", "report", "render", "out"):
        value = getattr(args, option, None)
        if value is not None:
            argv += [f"--{option}", format(value, "g") if isinstance(value, float) else str(value)]
    return shlex.join([*argv, "--", *map(str, args.paths)]
                      if any(str(p).startswith("-") for p in args.paths)
                      else [*argv, *map(str, args.paths)])


def write_motions(out_dir: str, rows: Iterable[dict]) -> None:
    """Write each row's planned motion (``batch.MOTION_DOC``) to ``out_dir/<row>/motion.json``
    and set the row's ``motion`` to that path; ``<row>`` is the row's picture name without its
    suffix (unique per path, :func:`ratmotion.planning.batch.report.picture_name`)."""
    import json
    from pathlib import Path

    from ratmotion.planning.batch.runner import MOTION_DOC
    from ratmotion.planning.batch.report import picture_name

    for row in rows:
        doc = row.get(MOTION_DOC)
        if doc is None:
            continue
        target = Path(out_dir) / Path(picture_name(row["path"])).stem / "motion.json"
        try:
            target.parent.mkdir(parents=True, exist_ok=True)
            target.write_text(json.dumps(doc) + "\n", encoding="utf-8")
        except OSError as error:
            raise InvalidInputError(f"--out: cannot write {target} ({error.strerror or error})"
                                    ) from None
        row["motion"] = str(target)


#: The ``--help`` description (argparse reflows it).
_DESCRIPTION = """
    Run a task on every scene file under the PATHs (files, directories searched recursively,
    glob patterns), one result row per scene sorted by path. Exit code 2 if any scene is
    invalid, else 1 if any verdict mismatches [check] expect or is collision, undecided or
    timeout without one, else 0.
"""


def add_parser(subparsers: argparse._SubParsersAction) -> argparse.ArgumentParser:
    """Register ``batch`` with the top-level parser."""
    p = subcommand(subparsers, "batch", run,
                   "run check, sweep or plan on many scene files (processes or a Dask cluster)",
                   _DESCRIPTION)
    p.add_argument("paths", metavar="PATH", nargs="+", help="scene file, directory or glob")
    p.add_argument("--task", choices=("check", "sweep", "plan"), default="check",
                   help="the command run on each scene (default check)")
    p.add_argument("--jobs", type=int, default=None, metavar="N",
                   help="local worker processes (default: all cores)")
    p.add_argument("--scheduler", default=None, metavar="ADDRESS",
                   help="Dask scheduler address tcp://HOST:PORT (scene files are shipped)")
    p.add_argument("--report", default=None, metavar="FILE",
                   help="write a report: FILE.json, FILE.csv or FILE.html")
    p.add_argument("--render", default=None, metavar="DIR",
                   help="write a PNG picture per scene into DIR")
    p.add_argument("--out", default=None, metavar="DIR",
                   help="plan: write each planned motion to DIR/<row>/motion.json")
    p.add_argument("--timeout", type=float, default=None, metavar="S",
                   help="per-scene time limit in seconds, measured from the task's own start "
                        "in its worker (default none)")
    return p


def _num(x: float | None, spec: str = ".6g") -> str:
    return "-" if x is None else format(x, spec)


def format_row(row: dict) -> str:
    """One human-readable line for a row."""
    v = row["verdict"]
    head = f"{row['path']}: {v}"
    if row.get("expect") is not None and v != "skipped":
        head += f" (expect {row['expect']}{'' if v == row['expect'] else ', MISMATCH'})"
    if v in ("collision", "no_path", "budget") and row.get("t_hit") is not None:
        head += f", t_hit {_num(row['t_hit'], '.9g')}"
        if row.get("obstacle") is not None:
            head += f", obstacle {row['obstacle']}"
    if row.get("lower") is not None:
        head += (f", {row.get('measure') or 'measure'} [{_num(row['lower'], '.8g')}, "
                 f"{_num(row['upper'], '.8g')}], gap {_num(row['gap'], '.3%')}")
    if row.get("clearance") is not None:
        head += f", clearance >= {_num(row['clearance'], '.4g')}"
    if row.get("keyframes") is not None:
        n = row["keyframes"]
        head += f", {n} keyframe{'' if n == 1 else 's'}"
    if row.get("motion") is not None:
        head += f", motion {row['motion']}"
    if row.get("seconds") is not None:
        head += f", {row['seconds']:.3f} s"
    if v in ("error", "timeout") and row.get("error"):
        head += f"\n  {row['error']}"
    return head


_REPORT_SUFFIXES = (".json", ".csv", ".html")
#: The option of each argument that the library's problem lines name (``jobs: ...``).
_OPTIONS = {"jobs": "--jobs", "timeout": "--timeout", "task": "--task",
            "scheduler": "--scheduler"}
#: The modules that draw the pictures (imported once, before the workers are forked).
_DRAWING = ("ratmotion.pictures.thumbnails", "ratmotion.pictures.drawing")
#: The module of the workers' job function (:func:`ratmotion.planning.batch.runner.execute`),
#: named to the fork server before it is imported here.
_RUNNER = "ratmotion.planning.batch.runner"
#: What the ``ratmotion`` script imports: :mod:`multiprocessing` runs the script again (as
#: ``__mp_main__``) in each worker, which then finds it imported.
_SCRIPT = ("ratmotion.cli.main",)


def _as_option(line: str, options: dict[str, str] = _OPTIONS) -> str:
    """A library problem line ``ARGUMENT: reason`` as the option's ``--OPTION: reason``."""
    name, sep, rest = line.partition(": ")
    return f"{options[name]}: {rest}" if sep and name in options else line


def _options_error(error: InvalidInputError, options: dict[str, str] = _OPTIONS
                   ) -> InvalidInputError:
    """``error`` with its lines naming the command's options."""
    lines = getattr(error, "problems", (str(error),))
    return InvalidInputError(*(_as_option(line, options) for line in lines))


def _not_a_folder(option: str, path: str) -> str | None:
    """The problem with writing into the folder ``path`` (None: it is one or can be made)."""
    p = os.path.abspath(path)
    while not os.path.exists(p):  # the nearest existing ancestor must be a folder
        parent = os.path.dirname(p)
        if parent == p:
            break
        p = parent
    if os.path.exists(p) and not os.path.isdir(p):
        return f"{option}: {path}: {p} is not a folder"
    return None


def argument_problems(args: argparse.Namespace) -> list[str]:
    """One line per bad option of ``batch`` (before any scene runs)."""
    from ratmotion.planning.batch.workers import jobs_problem, timeout_problem

    problems = [None if args.jobs is None else jobs_problem(args.jobs),
                None if args.timeout is None else timeout_problem(args.timeout)]
    problems = [None if p is None else _as_option(p) for p in problems]
    if args.report is not None:
        if os.path.splitext(args.report)[1].lower() not in _REPORT_SUFFIXES:
            problems.append(f"--report: {args.report!r}: unknown report format (expected "
                            "FILE.json, FILE.csv or FILE.html)")
        elif os.path.isdir(args.report):
            problems.append(f"--report: {args.report}: is a folder (expected a file name)")
        else:
            problems.append(_not_a_folder("--report", os.path.dirname(args.report) or "."))
    for option, folder in (("--render", args.render), ("--out", args.out)):
        if folder is not None:
            problems.append(_not_a_folder(option, folder))
    if args.scheduler is not None and not str(args.scheduler).strip():
        problems.append("--scheduler: empty address (expected tcp://HOST:PORT)")
    return [p for p in problems if p]


def _draws(args: argparse.Namespace) -> bool:
    """Whether the batch draws pictures (``--render``, or an HTML report)."""
    return args.render is not None or (args.report or "").lower().endswith(".html")


def _run_batch(args: argparse.Namespace, scenes: list[str],
               pool: LocalPool[Job, RowAndPicture] | None) -> BatchResult:
    """The batch's result on ``scenes`` (``pool``: the local workers, None with a scheduler
    or without scenes)."""
    from ratmotion.planning.batch.runner import run_batch

    render = None
    if _draws(args):
        from ratmotion.pictures.thumbnails import batch_picture

        render = batch_picture
    try:
        return run_batch(scenes, args.task, pool=pool, scheduler=args.scheduler,
                         timeout=args.timeout, render=render, progress=True, stream=sys.stderr)
    except InvalidInputError as error:
        raise _options_error(error) from None
    except OSError as error:  # an unreachable scheduler (local pool errors are not its)
        if args.scheduler is None:
            raise
        raise InvalidInputError(f"--scheduler: {args.scheduler}: cannot connect ({error})"
                                ) from None


def _written(option: str, write: Callable[..., object], *what: object, **options: object
             ) -> None:
    """``write(*what, **options)``, an OSError (or a problem of its first two arguments) as
    the option's one line."""
    try:
        write(*what, **options)
    except InvalidInputError as error:
        raise _options_error(error, {"path": option, "pictures": option}) from None
    except OSError as error:
        target = error.filename or what[0]
        raise InvalidInputError(f"{option}: cannot write {target} "
                                f"({error.strerror or error})") from None


def run(args: argparse.Namespace) -> int:
    """Run ``batch``; returns the exit code."""
    problems = argument_problems(args)
    if problems:
        raise InvalidInputError(*problems)
    from ratmotion.planning.batch.discovery import discover

    scenes = discover(args.paths)
    pool = None
    if args.scheduler is None and scenes:  # the fork server first: its imports overlap ours
        from ratmotion.planning.batch.preload import preload_modules
        from ratmotion.planning.batch.workers import start_server

        drawing = _DRAWING if _draws(args) else ()
        start_server((*_SCRIPT, _RUNNER, *preload_modules(args.task), *drawing))
        from ratmotion.planning.batch.runner import local_pool

        pool = local_pool(args.jobs, args.task, drawing)
    try:
        result = _run_batch(args, scenes, pool)
    finally:
        if pool is not None:
            pool.close()
    if args.out is not None:
        write_motions(args.out, result.rows)
    for row in result.rows:
        print(format_row(row))
    bad = result.mismatches
    if bad:
        print(f"{len(bad)} verdict(s) differ from expect:")
        for row in bad:
            print(f"  {row['path']}: expected {row['expect']}, got {row['verdict']}")
    counts = Counter(r["verdict"] for r in result.rows)
    n = len(result.rows)
    print(f"{n} scene{'' if n == 1 else 's'}: "
          + ", ".join(f"{k} {v}" for v, k in sorted(counts.items())))
    from ratmotion.planning.batch.report import write_pictures, write_report

    if args.report is not None:
        _written("--report", write_report, args.report, result.rows, result.pictures,
                 task=result.task, command=command_line(args))
    if args.render is not None:
        _written("--render", write_pictures, args.render, result.pictures)
    return result.exit_code
