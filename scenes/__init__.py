"""The bundled example scenes and meshes (package data of ``ratmotion.examples``); copy them
out with ``ratmotion examples DIR``, or open one where it is installed with :func:`path`.

``path("plan_cluttered.toml")`` works from any folder, in the source tree as after ``pip
install``: ``load_scene(ratmotion.examples.path("plan_cluttered.toml"))``.
"""

from __future__ import annotations

from importlib import resources
from pathlib import Path

from ratmotion.errors import InvalidInputError

__all__ = ["path", "names"]


def names() -> list[str]:
    """The bundled files that :func:`path` opens: scenes (``*.toml``), meshes
    (``meshes/...``) and four-bar inputs (``fourbar/...``), sorted."""
    root = resources.files(__name__)
    out = [e.name for e in root.iterdir() if e.is_file() and e.name.endswith(".toml")]
    for folder, suffixes in (("meshes", (".stl", ".obj")), ("fourbar", (".toml",))):
        sub = root / folder
        if sub.is_dir():
            out += [f"{folder}/{e.name}" for e in sub.iterdir()
                    if e.is_file() and e.name.endswith(suffixes)]
    return sorted(out)


def path(name: str) -> Path:
    """The file system path of a bundled example, e.g. ``path("default.toml")`` or
    ``path("fourbar/paper_like.toml")``.

    Raises
    ------
    InvalidInputError
        ``name`` is not a bundled example (the line lists the closest names), or the package
        is installed where its files have no path (a zip archive: copy them out with
        ``ratmotion examples DIR``).
    """
    known = names()
    if name not in known:
        import difflib

        close = difflib.get_close_matches(str(name), known, n=3)
        hint = f" (did you mean {', '.join(close)}?)" if close else f" (one of {', '.join(known)})"
        raise InvalidInputError(f"name: {name!r} is not a bundled example{hint}")
    found = Path(str(resources.files(__name__).joinpath(name)))
    if not found.is_file():
        raise InvalidInputError(f"name: {name!r}: the examples are not files here (a zipped "
                                "install); copy them out with `ratmotion examples DIR`")
    return found
