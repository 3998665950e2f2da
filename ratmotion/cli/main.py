"""The ``ratmotion`` command line.

Each subcommand lives in its own module ``ratmotion.cli.<name>`` exposing
``add_parser(subparsers)`` (registers the subcommand with its ``--help`` through
:func:`ratmotion.cli.command.subcommand`) and ``run(args) -> int`` (the exit code).  Errors from ratmotion's exception hierarchy are printed
one line per problem on stderr, without a traceback, and give exit code 2.
"""

from __future__ import annotations

import argparse
import importlib
import sys
from collections.abc import Sequence
from typing import Any

from ratmotion import __version__
from ratmotion.errors import RatmotionError
from ratmotion.cli.command import print_problems

__all__ = ["main", "build_parser", "print_problems", "COMMANDS"]

#: Subcommand modules, in the order ``--help`` lists them.
COMMANDS: tuple[str, ...] = (
    "interpolate",
    "show",
    "plan",
    "import",
    "check",
    "certify-path",
    "sweep",
    "fourbar",
    "batch",
    "examples",
)
#: Subcommands whose module is not named after them (``import`` is a keyword).
_MODULE = {"import": "import_scene", "certify-path": "certify_path"}


class _Parser(argparse.ArgumentParser):
    """An ArgumentParser whose usage errors exit with code 2 and one line."""

    def error(self, message: str) -> None:  # pragma: no cover - exercised through main
        self.exit(2, f"{self.prog}: error: {message}\n")


def build_parser() -> argparse.ArgumentParser:
    """Build the top-level parser with every available subcommand."""
    parser = _Parser(
        prog="ratmotion",
        description="Collision-aware motion design with rational B-spline (NURBS) motions.",
    )
    parser.add_argument("--version", action="version", version=f"ratmotion {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    for name in COMMANDS:
        module = importlib.import_module(f"ratmotion.cli.{_MODULE.get(name, name)}")
        module.add_parser(sub)
    return parser


def _show_warning(message, category, filename, lineno, file=None, line=None) -> None:
    """Warnings (e.g. a normalized quaternion) as one plain line on stderr."""
    print(f"warning: {message}", file=sys.stderr if file is None else file)


#: Seconds between repeats of a Ctrl-C that some code swallowed (see :func:`_on_sigint`).
INTERRUPT_REPEAT = 0.1
_interrupted = False


def _in_import(frame: Any) -> bool:
    """Whether ``frame`` runs inside an import (a frame of importlib's bootstrap below it)."""
    while frame is not None:
        if frame.f_code.co_filename.startswith("<frozen importlib"):
            return True
        frame = frame.f_back
    return False


def _on_sigint(signum: int, frame: Any) -> None:
    """Ctrl-C: KeyboardInterrupt, though never inside an import, and raised again every
    :data:`INTERRUPT_REPEAT` s until it gets through.  Some libraries import their optional
    parts under ``except BaseException`` (trimesh has over a hundred): a KeyboardInterrupt
    raised there was swallowed (the command ran to its end and exited 0) or left a broken
    module behind (a TypeError and a traceback, exit 1)."""
    global _interrupted
    _interrupted = True
    import signal

    signal.setitimer(signal.ITIMER_REAL, INTERRUPT_REPEAT)
    if not _in_import(frame):
        raise KeyboardInterrupt


def _being_handled() -> bool:
    """Whether the exception being handled (in an ``except`` or ``finally`` block) is the
    KeyboardInterrupt or one raised while handling it (as the batch's ``BatchInterrupted``)."""
    exc = sys.exc_info()[1]
    seen = 0
    while exc is not None and seen < 16:
        if isinstance(exc, KeyboardInterrupt):
            return True
        exc = exc.__cause__ or exc.__context__
        seen += 1
    return False


def _on_sigalrm(signum: int, frame: Any) -> None:
    """The repeat of a Ctrl-C: raised again unless code is handling it (a batch writing its
    finished rows and report, a ``finally`` closing a pool), then looked at again later."""
    if _interrupted:
        import signal

        signal.setitimer(signal.ITIMER_REAL, INTERRUPT_REPEAT)
        if not _being_handled() and not _in_import(frame):
            raise KeyboardInterrupt


def _interrupt_handlers() -> list[tuple[int, object]]:
    """Install :func:`_on_sigint` where Ctrl-C has Python's default meaning (not where it is
    ignored, as in a background job, nor off the main thread); the handlers it replaced."""
    import signal
    import threading

    if threading.current_thread() is not threading.main_thread():
        return []
    if signal.getsignal(signal.SIGINT) is not signal.default_int_handler:
        return []
    if signal.getsignal(signal.SIGALRM) not in (signal.SIG_DFL, None):
        return []  # (someone else's alarm: leave Ctrl-C as it is)
    old = [(signal.SIGINT, signal.getsignal(signal.SIGINT)), (signal.SIGALRM, signal.getsignal(signal.SIGALRM))]
    signal.signal(signal.SIGALRM, _on_sigalrm)
    signal.signal(signal.SIGINT, _on_sigint)
    return old


def _restore(old: list[tuple[int, object]]) -> None:
    global _interrupted
    if not old:
        return
    import signal

    signal.setitimer(signal.ITIMER_REAL, 0.0)
    for sig, handler in old:
        signal.signal(sig, handler)
    _interrupted = False


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``ratmotion`` console script; returns the exit code."""
    old = _interrupt_handlers()
    command: list[str] = []
    try:
        code = _main(argv, command)
        if _interrupted:  # (a Ctrl-C swallowed to the end; normally it never gets here)
            raise KeyboardInterrupt
        return code
    except KeyboardInterrupt:  # Ctrl-C: one line, no traceback (the shell's code for SIGINT)
        print(f"ratmotion {command[0]}: interrupted" if command else "ratmotion: interrupted",
              file=sys.stderr)
        return 130
    finally:
        _restore(old)


def _main(argv: Sequence[str] | None, command: list[str]) -> int:
    import warnings

    warnings.showwarning = _show_warning
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "command", None):
        parser.print_help()
        return 2
    command.append(args.command)
    try:
        return int(args.run(args))
    except RatmotionError as error:
        print_problems(error)
        return 2
    except BrokenPipeError:  # e.g. piped into `head`: stop quietly
        import os

        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
