"""The scene files of a batch: :func:`discover` turns files, directories and glob patterns into
sorted labels, one per scene.

Standard library only (the motion-JSON test is imported when a JSON file is met), so that
``ratmotion batch`` knows how many workers to launch before it imports anything else.
"""

from __future__ import annotations

import glob
import json
import os
import tomllib
from collections.abc import Iterable
from pathlib import Path
from typing import Union

__all__ = ["Document", "OTHER_FORMATS", "discover", "parse_document", "scene_references"]

#: A parsed TOML or JSON document: a JSON value (TOML gives a table, a dict).
Document = Union[dict, list, str, int, float, bool, None]

_SKIP_DIRS = ("__pycache__",)


def parse_document(path: Path) -> Document:
    """The parsed TOML/JSON document of a file (same type rule as the loader), or None."""
    try:
        if path.stat().st_size > 64 * 2 ** 20:
            return None
        text = path.read_bytes().decode("utf-8").removeprefix("\ufeff")
    except (OSError, UnicodeDecodeError, ValueError):
        return None
    suffix = path.suffix.lower()
    try:
        if suffix == ".json" or (suffix != ".toml" and text.lstrip().startswith("{")):
            return json.loads(text)
        return tomllib.loads(text)
    except (ValueError, RecursionError):
        return None


def scene_references(doc: Document) -> list[str]:
    """The ``[motion] file`` and ``mesh`` strings of a scene document (unvalidated)."""
    if not isinstance(doc, dict):
        return []
    motion_file = _motion_file(doc)
    out: list[str] = [] if motion_file is None else [motion_file]
    shapes = [doc.get("body")]
    if isinstance(doc.get("obstacles"), list):
        shapes += doc["obstacles"]
    for s in shapes:
        if isinstance(s, dict) and isinstance(s.get("mesh"), str):
            out.append(s["mesh"])
    return out


def _motion_file(doc: Document) -> str | None:
    motion = doc.get("motion") if isinstance(doc, dict) else None
    if isinstance(motion, dict) and isinstance(motion.get("file"), str):
        return motion["file"]
    return None


#: ``format`` values of files that are not scenes (found in a directory, they are not batch
#: rows): the four-bar input of ``ratmotion fourbar``, a batch's JSON report and its
#: ``--out`` result files, and ``ratmotion plan``'s ``result.json``.
OTHER_FORMATS = ("ratmotion-fourbar/1", "ratmotion-batch-report/1", "ratmotion-batch-row/1",
                 "ratmotion-plan-result/1")


def _other_format(path: Path, doc: Document | None = None) -> bool:
    """Whether a file found in a directory declares another tool's ``format``
    (:data:`OTHER_FORMATS`); read only when its text names a format (``doc``: its parsed
    document, when already read)."""
    if doc is None:
        try:
            if path.stat().st_size > 64 * 2 ** 20 or b"format" not in path.read_bytes():
                return False
        except OSError:
            return False
        doc = parse_document(path)
    return isinstance(doc, dict) and doc.get("format") in OTHER_FORMATS


def _is_glob(text: str) -> bool:
    return any(c in text for c in "*?[")


def _file_candidate(name: str, folder: str, tomls: list[str], jsons: list[str]) -> bool:
    """Add ``folder/name`` to ``tomls`` or ``jsons`` when it is named like a scene
    (``*.toml``, ``*.json``, any case); whether it is."""
    low = name.lower()
    found = tomls if low.endswith(".toml") else jsons if low.endswith(".json") else None
    if found is not None:
        found.append(os.path.join(folder, name))
    return found is not None


def _walk(root: str) -> tuple[list[str], list[str]]:
    """Scene candidates under a directory: (toml-like, json) labels; directories named like a
    scene (``*.toml``, ``*.json``) are candidates, not searched.  Hidden entries are skipped."""
    tomls: list[str] = []
    jsons: list[str] = []
    for dirpath, dirnames, filenames in os.walk(root):
        dirnames[:] = [d for d in sorted(dirnames)
                       if not (d.startswith(".") or d in _SKIP_DIRS
                               or _file_candidate(d, dirpath, tomls, jsons))]
        for f in filenames:
            if not f.startswith("."):
                _file_candidate(f, dirpath, tomls, jsons)
    return tomls, jsons


def discover(paths: Iterable[str | os.PathLike]) -> list[str]:
    """The scene files of a batch, as labels (the paths as given, normalized), sorted.

    Parameters
    ----------
    paths : iterable of str or PathLike
        Scene files, directories (searched recursively; hidden entries skipped) or glob
        patterns (``**`` recursive).  In a directory, ``*.toml`` files are scenes, and a
        ``*.json`` file is a scene unless it parses as a motion JSON or is some scene's
        ``[motion] file``, and a ``*.toml`` file is not one when it declares another tool's
        ``format`` (:data:`OTHER_FORMATS`: a ``ratmotion fourbar`` input), nor a ``*.json`` file
        that does (a batch's report or result files, ``ratmotion plan``'s result); a directory named like a scene (``*.toml``, ``*.json``), found or
        given, is a scene (its row reports it).
        Files named on the command line, and files a glob matches, are always scenes; a
        directory a glob matches is searched (unless it is named like a scene).  A path that does not exist (or a glob that
        matches nothing) is kept as a scene, so that its row reports it.

    Returns
    -------
    list of str
        Unique labels (duplicates by absolute path removed), sorted.
    """
    named: list[str] = []
    tomls: list[str] = []
    jsons: list[str] = []
    for raw in paths:
        text = os.fspath(raw)
        if not os.path.lexists(text) and _is_glob(text):
            matches = sorted(glob.glob(text, recursive=True))
            if not matches:
                named.append(text)
            for m in matches:
                if os.path.isdir(m) and not m.lower().endswith((".toml", ".json")):
                    t, j = _walk(m)
                    tomls += t
                    jsons += j
                else:
                    named.append(m)
        elif os.path.isdir(text) and not text.lower().rstrip("/" + os.sep).endswith(
                (".toml", ".json")):
            t, j = _walk(text)
            tomls += t
            jsons += j
        else:
            named.append(text)
    # JSON files referenced as some scene's [motion] file are not scenes
    referenced: set[str] = set()
    for label in (named + tomls + jsons) if jsons else ():  # only JSON files can be excluded
        p = Path(label)
        if not p.is_file():
            continue
        try:
            if p.stat().st_size > 64 * 2 ** 20 or b"file" not in p.read_bytes():
                continue  # no [motion] file key: nothing to parse
        except OSError:
            continue
        ref = _motion_file(parse_document(p))
        if ref is not None:
            referenced.add(os.path.abspath(p.parent / ref))
    scenes = list(named) + [label for label in tomls if not _other_format(Path(label))]
    if jsons:
        from ratmotion.motions.motion_json import is_motion_json
    for label in jsons:
        p = Path(label)
        if p.is_file():
            if os.path.abspath(label) in referenced:
                continue
            doc = parse_document(p)
            if doc is not None and (is_motion_json(doc) or _other_format(p, doc)):
                continue
        scenes.append(label)
    seen: set[str] = set()
    out: list[str] = []
    for label in scenes:
        label = str(Path(label))
        key = os.path.abspath(label)
        if key in seen:
            continue
        seen.add(key)
        out.append(label)
    return sorted(out)
