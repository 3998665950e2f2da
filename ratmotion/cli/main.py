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


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``ratmotion`` console script; returns the exit code."""
    import warnings

    warnings.showwarning = _show_warning
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "command", None):
        parser.print_help()
        return 2
    try:
        return int(args.run(args))
    except RatmotionError as error:
        print_problems(error)
        return 2
    except KeyboardInterrupt:  # Ctrl-C: one line, no traceback (the shell's code for SIGINT)
        name = getattr(args, "command", "ratmotion")
        print(f"ratmotion {name}: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:  # e.g. piped into `head`: stop quietly
        import os

        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
