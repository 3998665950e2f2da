"""Batch reports: JSON (a list of rows), CSV (one line per row) and a self-contained HTML page.

Rows are those of :mod:`ratmotion.planning.batch` (fields :data:`~ratmotion.planning.batch.FIELDS`).
The HTML page holds one table row per scene with its thumbnail inlined as a base64 PNG
(``data:`` URI, so that the file needs nothing else), the verdict, the numbers and the error.
"""

from __future__ import annotations

import base64
import csv
import hashlib
import html
import io
import json
import math
import os
import re
from collections import Counter
from collections.abc import Mapping, Sequence
from pathlib import Path

from ratmotion.motions.errors import InvalidInputError
from ratmotion.planning.batch import FIELDS, mismatches

__all__ = [
    "REPORT_FORMATS",
    "rows_to_json",
    "rows_to_csv",
    "rows_to_html",
    "write_report",
    "write_pictures",
    "picture_name",
]

#: Report formats by file suffix.
REPORT_FORMATS = (".json", ".csv", ".html")

_COLOURS = {"free": "#1a7f37", "ok": "#1a7f37", "collision": "#cf222e", "undecided": "#bf8700",
            "timeout": "#bf8700", "error": "#8250df", "skipped": "#6e7781"}


def _clean(value):
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def rows_to_json(rows: Sequence[Mapping]) -> str:
    """The JSON report: a list of rows (fields in :data:`FIELDS` order; non-finite -> null)."""
    return json.dumps([{k: _clean(r.get(k)) for k in FIELDS} for r in rows], indent=2) + "\n"


def rows_to_csv(rows: Sequence[Mapping]) -> str:
    """The CSV report: a header of :data:`FIELDS`, then one line per row (None -> empty)."""
    buf = io.StringIO()
    writer = csv.writer(buf, lineterminator="\n")
    writer.writerow(FIELDS)
    for r in rows:
        writer.writerow(["" if _clean(r.get(k)) is None else r.get(k) for k in FIELDS])
    return buf.getvalue()


def _fmt(value) -> str:
    value = _clean(value)
    if value is None:
        return ""
    if isinstance(value, float):
        return f"{value:.6g}"
    return str(value)


def rows_to_html(rows: Sequence[Mapping], pictures: Mapping[str, bytes] | None = None, *,
                 title: str = "ratmotion batch") -> str:
    """A self-contained HTML page: summary counts, mismatches, one table row per scene with
    its inline PNG thumbnail (``pictures[path]``, titled with the file name that
    :func:`write_pictures` gives it), verdict, numbers and error."""
    pictures = pictures or {}
    root = _picture_root(pictures)
    counts = Counter(r["verdict"] for r in rows)
    bad = {r["path"] for r in mismatches(rows)}
    esc = html.escape
    out = [
        "<!DOCTYPE html>",
        '<html lang="en"><head><meta charset="utf-8">',
        f"<title>{esc(title)}</title>",
        "<style>body{font-family:sans-serif;margin:1.5em}table{border-collapse:collapse}"
        "td,th{border:1px solid #d0d7de;padding:4px 8px;vertical-align:top;font-size:13px}"
        "th{background:#f6f8fa}td.num{text-align:right;font-family:monospace}"
        "td.err{max-width:36em;font-family:monospace;white-space:pre-wrap}"
        "img{width:220px;display:block}.v{font-weight:bold;color:#fff;padding:1px 6px;"
        "border-radius:3px}tr.mismatch{background:#fff1f0}</style>",
        "</head><body>",
        f"<h1>{esc(title)}</h1>",
        "<p>" + esc(f"{len(rows)} scenes: " + ", ".join(f"{n} {v}" for v, n in
                                                     sorted(counts.items()))) + "</p>",
    ]
    if bad:
        out.append("<p>Verdicts that differ from <code>expect</code>: "
                   + ", ".join(f"<code>{esc(p)}</code>" for p in sorted(bad)) + "</p>")
    numeric = ("t_free", "t_hit", "obstacle", "lower", "upper", "gap", "seconds")
    head = ["picture", "path", "name", "verdict", "expect", *numeric, "measure", "error"]
    out.append("<table><thead><tr>" + "".join(f"<th>{h}</th>" for h in head)
               + "</tr></thead><tbody>")
    for r in rows:
        png = pictures.get(r["path"])
        img = (f'<img alt="{esc(str(r["path"]))}" title="{esc(picture_name(r["path"], root))}" '
               f'src="data:image/png;base64,'
               f'{base64.b64encode(png).decode("ascii")}">' if png else "")
        colour = _COLOURS.get(r["verdict"], "#57606a")
        cells = [
            img,
            esc(str(r["path"])),
            esc(_fmt(r.get("name"))),
            f'<span class="v" style="background:{colour}">{esc(str(r["verdict"]))}</span>',
            esc(_fmt(r.get("expect"))),
            *(f'<td class="num">{esc(_fmt(r.get(k)))}' for k in numeric),
            esc(_fmt(r.get("measure"))),
            f'<td class="err">{esc(_fmt(r.get("error")))}',
        ]
        row_class = ' class="mismatch"' if r["path"] in bad else ""
        out.append(f"<tr{row_class}>" + "".join(c if c.startswith("<td") else f"<td>{c}"
                                                for c in cells) + "</tr>")
    out.append("</tbody></table></body></html>")
    return "\n".join(out) + "\n"


def write_report(path: str | os.PathLike, rows: Sequence[Mapping],
                 pictures: Mapping[str, bytes] | None = None) -> None:
    """Write the report whose format the suffix of ``path`` names (.json, .csv or .html)."""
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix == ".json":
        text = rows_to_json(rows)
    elif suffix == ".csv":
        text = rows_to_csv(rows)
    elif suffix == ".html":
        text = rows_to_html(rows, pictures)
    else:
        raise InvalidInputError(f"--report: {str(path)!r}: unknown report format "
                                f"{suffix or '(no suffix)'!r} (expected .json, .csv or .html)")
    if path.parent != Path(""):
        path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(text, encoding="utf-8")


def _picture_root(pictures: Mapping[str, bytes]) -> str | None:
    """The scenes' common folder, relative to which pictures are named."""
    if not pictures:
        return None
    return os.path.commonpath([os.path.dirname(os.path.abspath(p)) for p in pictures])


def picture_name(path: str, root: str | None = None) -> str:
    """File name of a scene's picture: its path relative to ``root`` (default: as given),
    separators as ``__`` and other odd characters as ``_``, then ``-`` and the first 8 hex
    digits of the SHA-256 of the relative path (``/`` separators), then ``.png``.

    The readable part alone is not unique (``sub/x.toml`` and ``sub__x.toml`` both give
    ``sub__x.toml``); the hash of the path itself is, and depends on that row alone, so a
    scene's picture keeps its name whatever else is in the batch under the same root."""
    rel = os.path.relpath(os.path.abspath(path), root) if root else str(path)
    key = rel.replace(os.sep, "/")
    stem = re.sub(r"[^A-Za-z0-9._-]", "_", rel.replace(os.sep, "__")).lstrip(".")
    digest = hashlib.sha256(key.encode("utf-8", "surrogateescape")).hexdigest()[:8]
    return f"{stem or 'scene'}-{digest}.png"


def write_pictures(directory: str | os.PathLike, pictures: Mapping[str, bytes]) -> list[Path]:
    """Write one PNG per scene into ``directory``, named by :func:`picture_name` relative to
    the scenes' common folder (unique per scene path); returns the paths written."""
    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    if not pictures:
        return []
    root = _picture_root(pictures)
    written = []
    names: dict[str, str] = {}
    for scene_path, png in sorted(pictures.items()):
        name = picture_name(scene_path, root)
        if name in names:  # a hash collision of two different paths: never overwrite
            raise InvalidInputError(f"--render: {scene_path} and {names[name]} would share the "
                                    f"picture name {name!r}")
        names[name] = scene_path
        target = directory / name
        target.write_bytes(png)
        written.append(target)
    return written
