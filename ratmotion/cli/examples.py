"""``ratmotion examples DIR [--force]``: copy the bundled scenes and meshes into DIR.

The scenes (``*.toml``, their ``README.md``, ``meshes/`` and the four-bar input
``fourbar/paper_like.toml``) ship as the package data of
``ratmotion.examples``, so that after ``pip install ratmotion`` the commands of the README run
from any directory, e.g. ``ratmotion examples ex && ratmotion plan ex/default.toml``.  Existing
files are not overwritten without ``--force`` (exit code 2, one line per file).
"""

from __future__ import annotations

import argparse
from importlib import resources
from pathlib import Path
from typing import Any

from ratmotion.errors import InvalidInputError
from ratmotion.cli.command import check_output_path, subcommand

__all__ = ["add_parser", "run", "example_files"]

_PATTERNS = ("*.toml", "README.md", "meshes/*.stl", "meshes/*.obj", "fourbar/*.toml")


#: Sub-folders of the examples and the files taken from them: meshes, four-bar inputs.
_FOLDERS = {"meshes": (".stl", ".obj"), "fourbar": (".toml",)}


def example_files() -> list[tuple[str, bytes]]:
    """The bundled example files as (relative path, bytes), sorted by path."""
    root = resources.files("ratmotion.examples")
    out = []
    for entry in root.iterdir():
        if entry.is_file() and (entry.name.endswith(".toml") or entry.name == "README.md"):
            out.append((entry.name, entry.read_bytes()))
        elif entry.is_dir() and entry.name in _FOLDERS:
            out += [(f"{entry.name}/{m.name}", m.read_bytes()) for m in entry.iterdir()
                    if m.is_file() and m.name.endswith(_FOLDERS[entry.name])]
    return sorted(out)


def add_parser(subparsers: Any) -> argparse.ArgumentParser:
    """Register ``examples`` with the top-level parser."""
    p = subcommand(subparsers, "examples", run,
                   "copy the bundled example scenes and meshes into a folder",
                   "Copy the bundled scenes (*.toml, README.md) and meshes/ into DIR, e.g. "
                   "`ratmotion examples ex && ratmotion plan ex/default.toml`. Exit code 0 "
                   "copied, 2 a file exists (without --force) or cannot be written.")
    p.add_argument("dir", metavar="DIR", help="folder to copy into (created when missing)")
    p.add_argument("--force", action="store_true", help="overwrite existing files")
    return p


def run(args: argparse.Namespace) -> int:
    """Run ``examples``; returns the exit code."""
    check_output_path("DIR", args.dir, folder=True)  # ('' would write into the current folder)
    target = Path(args.dir)
    try:
        target.lstat()
    except FileNotFoundError:
        pass
    except OSError as error:  # e.g. a name longer than the file system allows
        raise InvalidInputError(f"DIR: {args.dir}: {error.strerror or error}") from None
    files = example_files()
    if not files:
        raise InvalidInputError("examples: no bundled scenes in this installation")
    if not args.force:
        clash = [str(target / rel) for rel, _ in files if (target / rel).exists()]
        if clash:
            raise InvalidInputError(*(f"{c}: exists (use --force to overwrite)" for c in clash))
    for rel, data in files:
        dest = target / rel
        try:
            dest.parent.mkdir(parents=True, exist_ok=True)
            dest.write_bytes(data)
        except OSError as error:
            raise InvalidInputError(f"{dest}: cannot write ({error.strerror or error})") from None
    n = sum(1 for rel, _ in files if rel.endswith(".toml"))
    print(f"{target}: {n} scene{'' if n == 1 else 's'} and {len(files) - n} other file"
          f"{'' if len(files) - n == 1 else 's'}; try: ratmotion plan {target / 'default.toml'}")
    return 0
