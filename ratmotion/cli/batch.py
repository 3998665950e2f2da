"""``ratmotion batch PATH... [--task check|sweep|plan] [--jobs N] [--scheduler ADDRESS]
[--report FILE.json|FILE.csv|FILE.html] [--rows FILE.jsonl|FILE.csv] [--resume] [--render DIR]
[--out DIR] [--timeout S]``: many scenes at once.

Runs the task on every scene under the paths (see :func:`ratmotion.planning.batch.discovery.discover`)
in worker processes (or on a Dask cluster with ``--scheduler tcp://HOST:PORT``) and prints one
line per scene, sorted by path, then the mismatches with ``[check] expect`` and a summary.
Progress goes to stderr (a bar on a terminal, plain lines otherwise).

Exit code: 2 if any scene is invalid (the others are still run and reported); else 1 if any
verdict mismatches its ``expect``, or is collision, undecided or timeout without an
``expect``, or a plan is no_path or budget; else 0.  Skipped scenes (lacking the task's
section) never count.  ``--out DIR``: each scene's ``result.json`` (plan: ``ratmotion plan``'s,
with ``motion.json`` beside it), and ``picture.png`` when pictures are drawn, in
``DIR/<scene>/`` (the scene file's name, made unique when two share it: :func:`out_folders`).  ``--timeout S`` counts from the moment a
worker begins the scene.

Nothing finished is lost: every output path is checked before any scene runs (one line per
problem, exit 2); each row is appended to the rows file (``--rows``, default
``REPORT.rows.jsonl`` beside ``--report``) as its scene finishes, and its picture and motion
are written then too.  Ctrl-C prints the finished rows, writes the report of them and says
where the rows are; ``--resume`` runs only the scenes without a row in the rows file, and
gives the rows and report of one uninterrupted run.  No scene found is exit 2.

The command owns its options: it checks them all at once (the library's checks of the same
values name their arguments, ``jobs: ...``, which become the option's ``--jobs: ...`` here),
finds the scenes once, launches the fork server of its local workers before it imports the
batch runner (the server's imports then run while the command goes on) and hands the scene
list and the pool to :func:`ratmotion.planning.batch.runner.run_batch`.
"""

from __future__ import annotations

import argparse
import contextlib
import os
import sys
from collections import Counter
from collections.abc import Callable, Iterable
from typing import TYPE_CHECKING

from ratmotion.errors import InvalidInputError, RatmotionError
from ratmotion.cli.command import subcommand

if TYPE_CHECKING:
    from ratmotion.planning.batch.row_log import RowLog
    from ratmotion.planning.batch.runner import BatchInterrupted, BatchResult, Job, RowAndPicture
    from ratmotion.planning.batch.workers import LocalPool

__all__ = ["add_parser", "run", "argument_problems", "format_row", "write_outputs", "out_folders",
           "command_line", "rows_path"]


def command_line(args: argparse.Namespace) -> str:
    """The ``ratmotion batch`` command line that ``args`` stand for (options as parsed, shell
    quoted), shown in the HTML report's header."""
    import shlex

    argv = ["ratmotion", "batch", "--task", args.task]
    for option in ("jobs", "scheduler", "timeout", "report", "rows", "render", "out"):
        value = getattr(args, option, None)
        if value is not None:
            argv += [f"--{option}", format(value, "g") if isinstance(value, float) else str(value)]
    if getattr(args, "resume", False):
        argv.append("--resume")
    return shlex.join([*argv, "--", *map(str, args.paths)]
                      if any(str(p).startswith("-") for p in args.paths)
                      else [*argv, *map(str, args.paths)])


def out_folders(scenes: Iterable[str]) -> dict[str, str]:
    """The ``--out`` folder name of each scene: its file name without the suffix, and where
    two scenes share one, that name, ``-`` and the first 8 hex digits of the SHA-256 of the
    scene's path (so a scene's folder depends on the batch's scenes, never on the order in
    which they finish)."""
    import hashlib
    import re
    from collections import Counter
    from pathlib import Path

    scenes = list(scenes)

    def stem(path: str) -> str:
        return re.sub(r"[^A-Za-z0-9._-]", "_", Path(path).stem).lstrip(".") or "scene"

    seen = Counter(stem(p) for p in scenes)
    return {p: stem(p) if seen[stem(p)] == 1 else
            f"{stem(p)}-{hashlib.sha256(p.encode('utf-8', 'surrogateescape')).hexdigest()[:8]}"
            for p in scenes}


def write_outputs(folder: str, row: dict, png: bytes | None) -> None:
    """Write a finished row's files into ``folder`` (made if missing): ``result.json`` (a plan
    row: ``ratmotion plan``'s document; else the row's fields), ``motion.json`` (a plan row's
    certified motion; the row's ``motion`` then names it) and ``picture.png`` (when drawn)."""
    import json
    from pathlib import Path

    from ratmotion.planning.batch.report import ROW_RESULT_FORMAT, report_row
    from ratmotion.planning.batch.rows import MOTION_DOC, RESULT_DOC

    target = Path(folder)
    motion = row.pop(MOTION_DOC, None)
    result = row.pop(RESULT_DOC, None)
    try:
        target.mkdir(parents=True, exist_ok=True)
        for name, data in (("motion.json", motion), ("picture.png", png)):
            if data is None:  # an earlier run's file would be taken for this row's
                (target / name).unlink(missing_ok=True)
        if motion is not None:
            (target / "motion.json").write_text(json.dumps(motion) + "\n", encoding="utf-8")
            row["motion"] = str(target / "motion.json")
        if result is None:
            result = {"format": ROW_RESULT_FORMAT, **report_row(row)}
        (target / "result.json").write_text(json.dumps(result, indent=2) + "\n",
                                            encoding="utf-8", errors="surrogateescape")
        if png is not None:
            (target / "picture.png").write_bytes(png)
    except OSError as error:
        raise InvalidInputError(f"--out: cannot write {error.filename or target} "
                                f"({error.strerror or error})") from None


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
    p.add_argument("--rows", default=None, metavar="FILE",
                   help="append each row as its scene finishes: FILE.jsonl or FILE.csv "
                        "(default with --report: REPORT.rows.jsonl)")
    p.add_argument("--resume", action="store_true",
                   help="run only the scenes without a row in the rows file")
    p.add_argument("--render", default=None, metavar="DIR",
                   help="write a PNG picture per scene into DIR")
    p.add_argument("--out", default=None, metavar="DIR",
                   help="write DIR/<scene>/result.json per scene (plan: and motion.json; "
                        "picture.png when pictures are drawn)")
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
_DRAWING = ("ratmotion.pictures.thumbnails", "ratmotion.pictures.drawing",
            "ratmotion.pictures.task_pictures", "ratmotion.pictures.spatial")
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


_ROWS_SUFFIXES = (".jsonl", ".csv")


def rows_path(args: argparse.Namespace) -> str | None:
    """The rows file: ``--rows``, else ``REPORT.rows.jsonl`` beside ``--report`` (its suffix
    replaced), else None."""
    if getattr(args, "rows", None) is not None:
        return args.rows
    if args.report is not None:
        return os.path.splitext(args.report)[0] + ".rows.jsonl"
    return None


def _path_problem(option: str, path: str | None, folder: bool = False) -> str | None:
    """:func:`ratmotion.cli.command.check_output_path`'s line for ``path`` (None: fine)."""
    from ratmotion.cli.command import check_output_path

    try:
        check_output_path(option, path, folder=folder)
    except InvalidInputError as error:
        return str(error)
    return None


def argument_problems(args: argparse.Namespace) -> list[str]:
    """One line per bad option of ``batch`` (before any scene runs): sizes and limits, and
    every output path (not empty, its folder existing and writable, a file where a file is
    expected)."""
    from ratmotion.planning.batch.workers import jobs_problem, timeout_problem

    problems = [None if args.jobs is None else jobs_problem(args.jobs),
                None if args.timeout is None else timeout_problem(args.timeout)]
    problems = [None if p is None else _as_option(p) for p in problems]
    problems += [f"PATH: {p!r}: empty path" for p in args.paths if not str(p).strip()]
    if args.report is not None:
        if args.report.strip() and (os.path.splitext(args.report)[1].lower()
                                    not in _REPORT_SUFFIXES):
            problems.append(f"--report: {args.report!r}: unknown report format (expected "
                            "FILE.json, FILE.csv or FILE.html)")
        else:
            problems.append(_path_problem("--report", args.report))
    report_ok = args.report is not None and problems[-1] is None
    rows = getattr(args, "rows", None)
    if rows is not None:
        if rows.strip() and os.path.splitext(rows)[1].lower() not in _ROWS_SUFFIXES:
            problems.append(f"--rows: {rows!r}: unknown rows format (expected FILE.jsonl or "
                            "FILE.csv)")
        else:
            problems.append(_path_problem("--rows", rows))
    elif report_ok:  # the rows file beside the report
        problems.append(_path_problem("--report", rows_path(args)))
    if getattr(args, "resume", False) and rows_path(args) is None:
        problems.append("--resume: needs the rows file to go on with (--rows FILE or "
                        "--report FILE)")
    for option, folder in (("--render", args.render), ("--out", args.out)):
        problems.append(_path_problem(option, folder, folder=True))
    if args.scheduler is not None and not str(args.scheduler).strip():
        problems.append("--scheduler: empty address (expected tcp://HOST:PORT)")
    return list(dict.fromkeys(p for p in problems if p))


def _draws(args: argparse.Namespace) -> bool:
    """Whether the batch draws pictures (``--render``, or an HTML report)."""
    return args.render is not None or (args.report or "").lower().endswith(".html")


def _run_batch(args: argparse.Namespace, scenes: list[str],
               pool: LocalPool[Job, RowAndPicture] | None, log: RowLog | None,
               on_row: Callable[[dict, bytes | None], None]) -> BatchResult:
    """The batch's result on ``scenes`` (``pool``: the local workers, None with a scheduler
    or with nothing to run)."""
    from ratmotion.planning.batch.runner import run_batch

    render = None
    if _draws(args):
        from ratmotion.pictures.thumbnails import batch_picture

        render = batch_picture
    try:
        return run_batch(scenes, args.task, pool=pool, scheduler=args.scheduler,
                         timeout=args.timeout, render=render, progress=True, stream=sys.stderr,
                         rows_file=log, resume=args.resume, on_row=on_row)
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


class _Outputs:
    """What the command writes as each scene finishes: the row's files under ``--out``
    (:func:`write_outputs` into ``DIR/<scene>/``, :func:`out_folders`) and its picture under
    ``--render`` (names relative to the scenes' common folder); the pictures of rows resumed
    from the rows file are read back from there."""

    def __init__(self, args: argparse.Namespace, scenes: list[str]) -> None:
        from ratmotion.planning.batch.report import picture_root

        self.args = args
        self.root = picture_root(scenes)
        self.names: dict[str, str] = {}
        self.folders = out_folders(scenes) if args.out is not None else {}

    def __call__(self, row: dict, png: bytes | None) -> None:
        from ratmotion.planning.batch.report import picture_name, write_picture

        if self.args.out is not None:
            folder = os.path.join(self.args.out, self.folders[row["path"]])
            view = _spatial_view(row)
            write_outputs(folder, row, png)
            target = os.path.join(folder, "view.html")
            if view is None:
                with contextlib.suppress(OSError):
                    os.unlink(target)  # an earlier run's
            else:
                from ratmotion.pictures.viewer import write_viewer

                scene, motion = view
                try:
                    write_viewer(target, scene, motion)
                except RatmotionError as error:
                    print(f"warning: {row['path']}: no 3-D view ({error})", file=sys.stderr)
        if self.args.render is not None and png is not None:
            name = picture_name(row["path"], self.root)
            if self.names.setdefault(name, row["path"]) != row["path"]:
                raise InvalidInputError(f"--render: {row['path']} and {self.names[name]} would "
                                        f"share the picture name {name!r}")
            _written("--render", write_picture, self.args.render, row["path"], png, self.root)

    def files(self, rows: Iterable[dict]) -> dict[str, list[tuple[str, str]]]:
        """The files of each row on disk, ``(label, path)``: its picture under ``--render``,
        and ``result.json``, its ``motion.json`` (a row with a motion) and ``picture.png``
        under ``--out``."""
        from pathlib import Path

        from ratmotion.planning.batch.report import picture_name

        out: dict[str, list[tuple[str, str]]] = {}
        for row in rows:
            found = []
            if self.args.render is not None:
                found.append(("picture", Path(self.args.render)
                              / picture_name(row["path"], self.root)))
            if self.args.out is not None:
                folder = Path(self.args.out) / self.folders[row["path"]]
                found.append(("result", folder / "result.json"))
                found.append(("3-D view", folder / "view.html"))
                if row.get("motion"):
                    found.append(("motion", Path(row["motion"])))
                if self.args.render is None:
                    found.append(("picture", folder / "picture.png"))
            out[row["path"]] = [(label, str(f)) for label, f in found if f.is_file()]
        return out

    def resumed_pictures(self, rows: Iterable[dict], have: dict) -> dict:
        """``have`` with the pictures under ``--render`` of the rows that lack one."""
        from pathlib import Path

        from ratmotion.planning.batch.report import picture_name

        out = dict(have)
        for row in rows:
            if row["path"] in out:
                continue
            for target in ([Path(self.args.render) / picture_name(row["path"], self.root)]
                           if self.args.render is not None else []) + (
                    [Path(self.args.out) / self.folders[row["path"]] / "picture.png"]
                    if self.args.out is not None else []):
                if target.is_file():
                    out[row["path"]] = target.read_bytes()
                    break
        return out


def _spatial_view(row: dict) -> tuple | None:
    """``(scene, motion)`` for the 3-D view of a finished row of a spatial scene (the plan's
    motion, else the scene's own; None as motion without one), or None (a planar scene, or one
    that does not load)."""
    import warnings

    from ratmotion.planning.batch.rows import MOTION_DOC
    from ratmotion.planning.scene.loader import load_scene

    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            scene = load_scene(row["path"])
    except RatmotionError:
        return None
    if scene.space != "spatial" or scene.body is None:
        return None
    motion = None
    try:
        if row.get(MOTION_DOC) is not None:
            from ratmotion.motions.motion_json import motion_from_json

            motion = motion_from_json(row[MOTION_DOC])
        elif scene.motion is not None:
            from ratmotion.planning.tasks.results import scene_motion

            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                motion, _ = scene_motion(scene)
    except RatmotionError:
        motion = None
    return scene, motion


def _print_rows(rows: Iterable[dict]) -> None:
    for row in rows:
        print(format_row(row))


def _interrupted(args: argparse.Namespace, stop: BatchInterrupted, outputs: _Outputs) -> None:
    """Ctrl-C: print the finished rows, write their report, say where the rows are."""
    _print_rows(stop.rows)
    sys.stdout.flush()
    done = f"{len(stop.rows)} of {stop.total} scenes finished"
    if args.report is not None and stop.rows:
        from ratmotion.planning.batch.report import write_report

        _written("--report", write_report, args.report, list(stop.rows),
                 outputs.resumed_pictures(stop.rows, stop.pictures), task=args.task,
                 command=command_line(args), root=outputs.root,
                 files=outputs.files(stop.rows))
        done += f"; the report of those is {args.report}"
    if stop.rows_file is not None:
        print(f"ratmotion batch: {done}; their rows are in {stop.rows_file} (go on with "
              "--resume)", file=sys.stderr)
    else:
        print(f"ratmotion batch: {done} (printed above; --rows FILE.jsonl keeps rows on disk "
              "for --resume)", file=sys.stderr)


def run(args: argparse.Namespace) -> int:
    """Run ``batch``; returns the exit code."""
    problems = argument_problems(args)
    if problems:
        raise InvalidInputError(*problems)
    from ratmotion.planning.batch.discovery import discover

    scenes = discover(args.paths)
    if not scenes:
        raise InvalidInputError(f"PATH: no scene files under {', '.join(map(str, args.paths))} "
                                "(expected *.toml or *.json scene files)")
    from ratmotion.planning.batch.row_log import RowLog

    target = rows_path(args)
    option = "--rows" if args.rows is not None else "--report"
    try:
        log = None if target is None else RowLog(target, task=args.task, resume=args.resume)
    except InvalidInputError as error:
        raise _options_error(error, {"rows": option}) from None
    pool = None
    remaining = [p for p in scenes if log is None or not args.resume or p not in log.done]
    if args.scheduler is None and remaining:  # the fork server first: its imports overlap
        from ratmotion.planning.batch.preload import preload_modules
        from ratmotion.planning.batch.workers import start_server

        drawing = _DRAWING if _draws(args) else ()
        start_server((*_SCRIPT, _RUNNER, *preload_modules(args.task), *drawing))
        from ratmotion.planning.batch.runner import local_pool

        # never more workers than scenes to run (a pool of 10**9 would build them all first)
        pool = local_pool(None if args.jobs is None else min(args.jobs, len(remaining)),
                          args.task, drawing)
    outputs = _Outputs(args, scenes)
    from ratmotion.planning.batch.runner import BatchInterrupted

    try:
        result = _run_batch(args, scenes, pool, log, outputs)
    except BatchInterrupted as stop:
        _interrupted(args, stop, outputs)
        raise KeyboardInterrupt from None
    except InvalidInputError as error:  # a failure after some rows: say where they are
        if log is not None and log.count:
            raise InvalidInputError(*error.problems, f"{option}: the {log.count} finished rows "
                                    f"are in {log.path} (go on with --resume)") from None
        raise
    finally:
        if pool is not None:
            pool.close()
        if log is not None:
            log.close()
    _print_rows(result.rows)
    bad = result.mismatches
    if bad:
        print(f"{len(bad)} verdict(s) differ from expect:")
        for row in bad:
            print(f"  {row['path']}: expected {row['expect']}, got {row['verdict']}")
    counts = Counter(r["verdict"] for r in result.rows)
    n = len(result.rows)
    print(f"{n} scene{'' if n == 1 else 's'}: "
          + ", ".join(f"{k} {v}" for v, k in sorted(counts.items())))
    for line in pool.import_failures if pool is not None else ():
        print(f"warning: a batch worker could not import {line}", file=sys.stderr)
    from ratmotion.planning.batch.rows import PICTURE_NOTE

    for row in result.rows:
        if row.get(PICTURE_NOTE):
            print(f"warning: {row[PICTURE_NOTE]}", file=sys.stderr)
    if args.report is not None:
        from ratmotion.planning.batch.report import write_report

        _written("--report", write_report, args.report, result.rows,
                 outputs.resumed_pictures(result.rows, result.pictures), task=result.task,
                 command=command_line(args), root=outputs.root,
                 files=outputs.files(result.rows))
    return result.exit_code
