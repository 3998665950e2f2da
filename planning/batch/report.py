"""Batch reports: JSON (a header and the rows), CSV (one line per row) and a self-contained HTML
page.

The JSON report is one object ``{"ratmotion": version, "created": ISO 8601 UTC time, "command":
command line or null, "task": task or null, "scenes": number of rows, "rows": [...]}`` (the
bare list of rows of earlier versions is gone: read ``doc["rows"]``).

Rows are those of :mod:`ratmotion.planning.batch.runner` (fields :data:`~ratmotion.planning.batch.runner.FIELDS`).
The HTML page (:func:`rows_to_html`) has a header (task, command line, date, version, totals
by verdict) and one table row per scene with its thumbnail inlined as a base64 PNG (``data:``
URI, so that the file needs nothing else), the verdict and the columns of the task; an inline
script sorts by any column and filters by verdict, without a server.

Thumbnails are drawn for the size the page shows them at (:func:`display_size`): a batch
picture (``ratmotion.pictures.thumbnails.batch_picture``) is the full picture, as ``--render``
and ``--out`` write it, carrying its thumbnail in a private PNG chunk (:data:`THUMBNAIL_CHUNK`,
:func:`with_thumbnail`, :func:`split_thumbnail`; image viewers skip it).  The page shows the
thumbnail (the ``<source>`` of a ``<picture>``) and holds the picture as given as its
``<img>``'s ``src``, which a click opens: the page stays self-contained, and a picture read back
from ``--render`` or ``--out`` (a resumed row) keeps its thumbnail.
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
import struct
import zlib
from collections import Counter
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path

from ratmotion.errors import InvalidInputError
from ratmotion.planning.batch.runner import FIELDS, mismatches

__all__ = [
    "REPORT_FORMATS",
    "REPORT_FORMAT",
    "ROW_RESULT_FORMAT",
    "rows_to_json",
    "report_row",
    "rows_to_csv",
    "rows_to_html",
    "TASK_COLUMNS",
    "write_report",
    "write_pictures",
    "write_picture",
    "picture_name",
    "picture_root",
    "THUMBNAIL_CHUNK",
    "THUMB_BOX",
    "WIDE",
    "WIDE_BOX",
    "display_size",
    "with_thumbnail",
    "split_thumbnail",
]

#: Report formats by file suffix.
REPORT_FORMATS = (".json", ".csv", ".html")
#: ``format`` of the JSON report and of a row's ``result.json`` under ``batch --out`` (so
#: that a later batch of the same folder does not take them for scenes).
REPORT_FORMAT = "ratmotion-batch-report/1"
ROW_RESULT_FORMAT = "ratmotion-batch-row/1"

_COLOURS = {"free": "#1a7f37", "ok": "#1a7f37", "collision": "#cf222e", "undecided": "#bf8700",
            "timeout": "#bf8700", "error": "#8250df", "skipped": "#6e7781"}


def _clean(value):
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def report_row(row: Mapping) -> dict:
    """A row as the reports give it: the fields of :data:`FIELDS` in order, non-finite
    numbers as None (private keys left out)."""
    return {k: _clean(row.get(k)) for k in FIELDS}


def _now() -> str:
    import datetime

    return datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds")


def rows_to_json(rows: Sequence[Mapping], *, task: str | None = None,
                 command: str | None = None, created: str | None = None,
                 version: str | None = None) -> str:
    """The JSON report: ``{"ratmotion", "created", "command", "task", "scenes", "rows"}``
    (module docstring; rows by :func:`report_row`); ``created`` defaults to now (UTC),
    ``version`` to ratmotion's."""
    if version is None:
        from ratmotion import __version__ as version
    doc = {"format": REPORT_FORMAT, "ratmotion": version,
           "created": _now() if created is None else created,
           "command": command, "task": task, "scenes": len(rows),
           "rows": [report_row(r) for r in rows]}
    return json.dumps(doc, indent=2) + "\n"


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


#: HTML columns: key -> (header, tooltip, formatter). Numbers are rounded for reading; the
#: full value is the cell's ``title`` and its sort key.
def _round(spec: str, suffix: str = ""):
    def f(v):
        return format(v, spec) + suffix
    return f


_COLUMNS = {
    "expect": ("expect", "[check] expect of the scene", str),
    "t_free": ("t free", "end of the certified-free prefix (motion parameter)", _round(".4g")),
    "t_hit": ("t hit", "parameter of the verified collision witness", _round(".4g")),
    "obstacle": ("obstacle", "index of the obstacle hit", str),
    "clearance": ("clearance &ge;", "certified lower bound on the clearance (scene units)",
                  _round(".3g")),
    "measure": ("measure", "swept area (planar) or volume (spatial)", str),
    "lower": ("lower", "certified lower bound of the swept measure", _round(".5g")),
    "upper": ("upper", "certified upper bound of the swept measure", _round(".5g")),
    "gap": ("gap", "relative gap (upper - lower) / upper", _round(".2%")),
    "keyframes": ("keyframes", "keyframes of the planned motion", str),
    "motion": ("motion", "the planned motion's JSON file (batch --out DIR)", str),
    "seconds": ("seconds", "the command's own time", _round(".2f")),
    "error": ("error", "problem lines of the single-scene command", str),
}
#: Columns of each task, in order (after picture, scene and verdict); a column that is empty
#: in every row is left out, except ``seconds``.
TASK_COLUMNS = {
    "check": ("expect", "t_free", "t_hit", "obstacle", "clearance", "seconds", "error"),
    "sweep": ("measure", "lower", "upper", "gap", "seconds", "error"),
    "plan": ("keyframes", "clearance", "t_hit", "obstacle", "motion", "seconds", "error"),
}
_NUMERIC = {"t_free", "t_hit", "obstacle", "clearance", "lower", "upper", "gap", "keyframes",
            "seconds"}
_WRAPPED = {"motion", "error"}
#: Thumbnail box in CSS pixels: pictures are scaled (never stretched, never enlarged) to fit
#: it; a picture more than ``WIDE`` times as wide as high gets a row of its own below its
#: scene's row, fitted to ``WIDE_BOX`` (:func:`display_size`).
THUMB_BOX = (400, 300)
WIDE = 2.2
WIDE_BOX = (1280, 420)
#: The PNG chunk type of the thumbnail a batch picture carries: ancillary (lower case first
#: letter: decoders that do not know it skip it), private (lower case second), safe to copy.
THUMBNAIL_CHUNK = b"rmTh"

_CSS = """
body{font-family:system-ui,sans-serif;margin:16px 20px;color:#1f2328;font-size:13px}
h1{font-size:20px;margin:0 0 6px}
dl.meta{display:grid;grid-template-columns:max-content 1fr;gap:2px 12px;margin:0 0 10px}
dl.meta dt{color:#57606a}dl.meta dd{margin:0;overflow-wrap:anywhere}
code{font-family:ui-monospace,monospace;font-size:12px}
.v{font-weight:bold;color:#fff;padding:1px 6px;border-radius:3px;white-space:nowrap}
.filters label{margin-right:12px;white-space:nowrap;cursor:pointer}
table{border-collapse:collapse;width:100%;table-layout:fixed}
td,th{border:1px solid #d0d7de;padding:4px 6px;vertical-align:top;overflow-wrap:anywhere}
th{background:#f6f8fa;text-align:left;cursor:pointer;user-select:none;font-size:12px;
white-space:nowrap;overflow:hidden;text-overflow:ellipsis}
th[aria-sort=ascending]::after{content:" \\25B2"}th[aria-sort=descending]::after{content:" \\25BC"}
td.num{text-align:right;font-family:ui-monospace,monospace;white-space:nowrap}
td.wrap{font-family:ui-monospace,monospace;font-size:12px;white-space:pre-wrap}
td.scene b{display:block}td.scene code{color:#57606a}
td.scene .files{display:block;margin-top:4px;font-size:12px}td.scene .files a{margin-right:8px}
td.pic img,td.widepic img{display:block;cursor:zoom-in}
td.pic .none{color:#6e7781;font-style:italic}
tbody.mismatch td{background:#fff1f0}
img.big{position:fixed;inset:0;margin:auto;max-width:96vw;max-height:96vh;width:auto!important;
height:auto!important;background:#fff;box-shadow:0 0 0 100vmax rgba(0,0,0,.5);z-index:9;cursor:zoom-out}
"""

_SCRIPT = """
(function(){
var table=document.getElementById("rows");if(!table)return;
var heads=table.tHead.rows[0].cells;
function key(tb,i){var c=tb.rows[0].cells[i];var v=c.getAttribute("data-v");
 if(v===null)v=c.textContent;var n=parseFloat(v);return {n:isNaN(n)||v===""?null:n,s:v};}
Array.prototype.forEach.call(heads,function(th,i){th.addEventListener("click",function(){
 var dir=th.getAttribute("aria-sort")==="ascending"?-1:1;
 Array.prototype.forEach.call(heads,function(h){h.removeAttribute("aria-sort");});
 th.setAttribute("aria-sort",dir>0?"ascending":"descending");
 var bodies=Array.prototype.slice.call(table.tBodies);
 bodies.sort(function(a,b){var x=key(a,i),y=key(b,i);
  if(x.n!==null&&y.n!==null)return dir*(x.n-y.n);
  if(x.n!==null)return -1;if(y.n!==null)return 1;return dir*x.s.localeCompare(y.s);});
 bodies.forEach(function(b){table.appendChild(b);});});});
var boxes=document.querySelectorAll(".filters input[data-verdict]");
var shown=document.getElementById("shown");
function filter(){var on={};Array.prototype.forEach.call(boxes,function(b){on[b.getAttribute("data-verdict")]=b.checked;});
 var n=0;Array.prototype.forEach.call(table.tBodies,function(tb){var ok=on[tb.getAttribute("data-verdict")]!==false;
 tb.style.display=ok?"":"none";if(ok)n++;});if(shown)shown.textContent=n+" of "+table.tBodies.length+" shown";}
Array.prototype.forEach.call(boxes,function(b){b.addEventListener("change",filter);});
function closeFull(){var f=document.getElementById("full-picture");if(f)f.parentNode.removeChild(f);}
document.addEventListener("click",function(e){var t=e.target;
 if(t.id==="full-picture"){closeFull();return;}
 if(t.tagName==="IMG"&&t.closest("td.pic,td.widepic")){closeFull();
  var f=document.createElement("img");f.id="full-picture";f.className="big";f.alt=t.alt;f.src=t.getAttribute("src");
  document.body.appendChild(f);}});
document.addEventListener("keydown",function(e){if(e.key==="Escape")closeFull();});
filter();
})();
"""


def _png_size(png: bytes) -> tuple[int, int] | None:
    """Width and height of a PNG from its IHDR chunk (None if it is not a PNG)."""
    if len(png) < 24 or not png.startswith(b"\x89PNG\r\n\x1a\n") or png[12:16] != b"IHDR":
        return None
    return int.from_bytes(png[16:20], "big"), int.from_bytes(png[20:24], "big")


def _fit(size: tuple[int, int], box: tuple[int, int]) -> tuple[int, int]:
    """A display size of ``size`` scaled (aspect kept, never enlarged) to fit ``box``."""
    w, h = size
    s = min(box[0] / w, box[1] / h, 1.0)
    return max(1, round(w * s)), max(1, round(h * s))


def _is_wide(size: tuple[int, int]) -> bool:
    return size[0] > WIDE * size[1]


def display_size(size: tuple[int, int]) -> tuple[int, int]:
    """The CSS size at which the HTML page shows a picture of ``size`` (width, height) pixels:
    fitted to :data:`THUMB_BOX`, or to :data:`WIDE_BOX` when it is more than :data:`WIDE`
    times as wide as high (aspect kept, never enlarged)."""
    return _fit(size, WIDE_BOX if _is_wide(size) else THUMB_BOX)


def _chunks(png: bytes) -> list[tuple[bytes, int, int]] | None:
    """(type, start, end) of each chunk of a PNG (``png[start:end]`` the whole chunk, length
    to CRC), or None when ``png`` is not a well-formed PNG."""
    if not png.startswith(b"\x89PNG\r\n\x1a\n"):
        return None
    out, at = [], 8
    while at + 12 <= len(png):
        (length,) = struct.unpack(">I", png[at:at + 4])
        end = at + 12 + length
        if end > len(png):
            return None
        out.append((png[at + 4:at + 8], at, end))
        at = end
        if out[-1][0] == b"IEND":
            return out
    return None


def with_thumbnail(png: bytes, thumbnail: bytes) -> bytes:
    """``png`` with ``thumbnail`` (PNG bytes) in a :data:`THUMBNAIL_CHUNK` chunk before its
    ``IEND`` (a thumbnail it held already is replaced); the pixels of ``png`` are unchanged.

    Raises
    ------
    InvalidInputError
        ``png`` or ``thumbnail`` is not a PNG.
    """
    if _chunks(bytes(thumbnail)) is None:
        raise InvalidInputError("thumbnail: not a PNG")
    full, _ = split_thumbnail(png)
    chunks = _chunks(full)
    if chunks is None:
        raise InvalidInputError("png: not a PNG")
    data = bytes(thumbnail)
    chunk = (struct.pack(">I", len(data)) + THUMBNAIL_CHUNK + data
             + struct.pack(">I", zlib.crc32(THUMBNAIL_CHUNK + data) & 0xFFFFFFFF))
    iend = chunks[-1][1]
    return full[:iend] + chunk + full[iend:]


def split_thumbnail(png: bytes) -> tuple[bytes, bytes | None]:
    """``(picture, thumbnail)``: ``png`` without its :data:`THUMBNAIL_CHUNK` chunk and the
    thumbnail it held (None without one, or when the chunk's CRC or content is not that of a
    PNG; bytes that are no PNG at all come back as they are)."""
    png = bytes(png)
    chunks = _chunks(png)
    if chunks is None:
        return png, None
    for kind, start, end in chunks:
        if kind == THUMBNAIL_CHUNK:
            data = png[start + 8:end - 4]
            (crc,) = struct.unpack(">I", png[end - 4:end])
            ok = crc == zlib.crc32(kind + data) & 0xFFFFFFFF and _chunks(data) is not None
            return png[:start] + png[end:], data if ok else None
    return png, None


def _columns(rows: Sequence[Mapping], task: str | None) -> list[str]:
    keys = TASK_COLUMNS.get(task) if task else None
    if keys is None:  # unknown task: every column some row fills
        keys = tuple(k for k in _COLUMNS)
    return [k for k in keys if k == "seconds" or any(_clean(r.get(k)) is not None for r in rows)]


def _cell(key: str, value, path: str) -> str:
    esc = html.escape
    value = _clean(value)
    if value is None:
        return '<td class="num"></td>' if key in _NUMERIC else "<td></td>"
    if key in _NUMERIC and isinstance(value, (int, float)) and not isinstance(value, bool):
        text = _COLUMNS[key][2](value)
        return (f'<td class="num" data-v="{esc(repr(value))}" title="{esc(repr(value))}">'
                f"{esc(text)}</td>")
    text = str(value)
    if key == "error":  # one problem line per line: each starts with the scene's path
        text = re.sub("; (?=" + re.escape(str(path)) + ":)", "\n", text)
    cls = ' class="wrap"' if key in _WRAPPED else ""
    return f'<td{cls} data-v="{esc(str(value))}">{esc(text)}</td>'


def _page_head(rows: Sequence[Mapping], bad: set, title: str, task: str | None,
               command: str | None, date: str | None, version: str | None) -> list[str]:
    """The page's lines up to the table: head, title, task, command line, date, version,
    totals by verdict (a filter check box each) and the mismatches with ``expect``."""
    import datetime

    esc = html.escape
    if version is None:
        from ratmotion import __version__ as version
    if date is None:
        date = datetime.datetime.now(datetime.timezone.utc).strftime("%Y-%m-%d %H:%M:%S UTC")
    counts = Counter(r["verdict"] for r in rows)
    n = len(rows)
    heading = f"{title}: {task}" if task else title
    out = [
        "<!DOCTYPE html>",
        '<html lang="en"><head><meta charset="utf-8">',
        '<meta name="viewport" content="width=device-width, initial-scale=1">',
        f"<title>{esc(heading)}</title>",
        f"<style>{_CSS}</style>",
        "</head><body>",
        f"<h1>{esc(heading)}</h1>",
        '<dl class="meta">',
        f"<dt>task</dt><dd>{esc(task or 'unknown')}</dd>",
    ]
    if command:
        out.append(f"<dt>command</dt><dd><code>{esc(command)}</code></dd>")
    out += [f"<dt>date</dt><dd>{esc(date)}</dd>",
            f"<dt>version</dt><dd>ratmotion {esc(str(version))}</dd>",
            f"<dt>scenes</dt><dd>{n} scene{'' if n == 1 else 's'}"
            f' (<span id="shown">{n} of {n} shown</span>)</dd>',
            '<dt>verdicts</dt><dd class="filters">']
    for verdict, k in sorted(counts.items()):
        colour = _COLOURS.get(verdict, "#57606a")
        out.append(f'<label><input type="checkbox" checked data-verdict="{esc(verdict)}"> '
                   f'<span class="v" style="background:{colour}">{esc(verdict)}</span> {k}'
                   "</label>")
    out.append("</dd>")
    if bad:
        out.append("<dt>mismatch</dt><dd>verdicts that differ from <code>expect</code>: "
                   + ", ".join(f"<code>{esc(p)}</code>" for p in sorted(bad)) + "</dd>")
    out.append("</dl>")
    return out


def _table_head(columns: Sequence[str], sizes: Mapping[str, tuple[int, int] | None]) -> str:
    """The table's opening, column widths (the picture column as wide as the widest narrow
    thumbnail) and header row."""
    esc = html.escape
    narrow = [display_size(s) for s in sizes.values() if s and not _is_wide(s)]
    pic_width = max([w for w, _ in narrow] or [120]) + 14
    widths = {"expect": 80, "t_free": 72, "t_hit": 72, "obstacle": 80, "clearance": 108,
              "measure": 72, "lower": 96, "upper": 96, "gap": 64, "keyframes": 96,
              "seconds": 72, "motion": None, "error": None}
    cols = [f'<col style="width:{pic_width}px">', '<col style="width:16%">',
            '<col style="width:92px">']
    cols += [f'<col style="width:{widths[k]}px">' if widths.get(k) else "<col>" for k in columns]
    return ('<table id="rows"><colgroup>' + "".join(cols) + "</colgroup><thead><tr>"
            + '<th title="thumbnail (click for the full picture)">picture</th>'
            + '<th title="scene name and file">scene</th><th>verdict</th>'
            + "".join(f'<th title="{esc(_COLUMNS[k][1])}">{_COLUMNS[k][0]}</th>'
                      for k in columns)
            + "</tr></thead>")


def _scene_body(r: Mapping, png: bytes | None, size: tuple[int, int] | None, root: str | None,
                columns: Sequence[str], mismatch: bool,
                links: Sequence[tuple[str, str]] = ()) -> list[str]:
    """One scene's ``<tbody>``: picture (or why there is none), name, path and links to its
    files, verdict, the task's columns; a picture much wider than high in a full-width row of
    its own.  A picture carrying a thumbnail (:func:`split_thumbnail`) is a ``<picture>``
    whose ``<source>`` is the thumbnail (what the page shows; ``size`` is the thumbnail's) and
    whose ``<img>`` has the picture as given for its ``src`` (what a click opens)."""
    esc = html.escape
    path = str(r["path"])
    img = widepic = ""
    if png is not None:
        _, thumb = split_thumbnail(png)
        is_wide = size is not None and _is_wide(size)
        w, h = display_size(size) if size else (THUMB_BOX[0], None)
        dims = f' width="{w}"' + (f' height="{h}"' if h else "")
        data = "data:image/png;base64,"
        tag = (f'<img alt="picture of {esc(path)}" title="{esc(picture_name(r["path"], root))}"'
               f'{dims} src="{data}{base64.b64encode(png).decode("ascii")}">')
        if thumb is not None:  # shown: the thumbnail; the img's own source: the picture
            tag = (f'<picture><source srcset="{data}{base64.b64encode(thumb).decode("ascii")}">'
                   f"{tag}</picture>")
        if is_wide:
            widepic = tag
            img = '<span class="none">wide picture below</span>'
        else:
            img = tag
    else:
        why = ("scene not loaded" if r["verdict"] == "error" and not r.get("name")
               else "no picture")
        img = f'<span class="none">{why}</span>'
    colour = _COLOURS.get(r["verdict"], "#57606a")
    name = _fmt(r.get("name"))
    cells = [
        f'<td class="pic">{img}</td>',
        f'<td class="scene" data-v="{esc(path)}">' + (f"<b>{esc(name)}</b>" if name else "")
        + f"<code>{esc(path)}</code>"
        + ('<span class="files">' + "".join(f'<a href="{esc(href)}">{esc(label)}</a>'
                                            for label, href in links) + "</span>"
           if links else "") + "</td>",
        f'<td data-v="{esc(str(r["verdict"]))}"><span class="v" style="background:{colour}">'
        f'{esc(str(r["verdict"]))}</span></td>',
        *(_cell(k, r.get(k), path) for k in columns),
    ]
    tb_class = ' class="mismatch"' if mismatch else ""
    out = [f'<tbody{tb_class} data-verdict="{esc(str(r["verdict"]))}"><tr>'
           + "".join(cells) + "</tr>"]
    if widepic:
        out.append(f'<tr><td class="widepic" colspan="{3 + len(columns)}">{widepic}</td></tr>')
    out.append("</tbody>")
    return out


def rows_to_html(rows: Sequence[Mapping], pictures: Mapping[str, bytes] | None = None, *,
                 title: str = "ratmotion batch", task: str | None = None,
                 command: str | None = None, date: str | None = None,
                 version: str | None = None, root: str | None = None,
                 links: Mapping[str, Sequence[tuple[str, str]]] | None = None) -> str:
    """A self-contained HTML page of a batch (no server, no network).

    Parameters
    ----------
    rows : sequence of mapping
        Result rows (fields :data:`FIELDS`).
    pictures : mapping of str to bytes, optional
        PNG pictures by scene path, inlined as ``data:`` URIs and titled with the file name
        that :func:`write_pictures` gives them; a row without one says why.  A picture
        carrying a thumbnail (:func:`with_thumbnail`) is shown as its thumbnail, a click opens
        the picture; another is shown scaled down, a click enlarges it.
    title : str
    task : {"check", "sweep", "plan"}, optional
        Chooses the columns (:data:`TASK_COLUMNS`; columns empty in every row are left out).
        Without it, every column that some row fills.
    command, date, version : str, optional
        Shown in the header; ``date`` defaults to now (UTC), ``version`` to ratmotion's.
    root : str, optional
        The folder the pictures' file names are relative to (:func:`picture_name`; default
        the common folder of the pictured scenes, as :func:`write_pictures` names them).
    links : mapping of str to sequence of (label, href), optional
        Links shown under each scene's path (its full picture, result and motion files),
        by scene path; ``href`` as it goes into the page (see :func:`write_report`).

    Returns
    -------
    str
        The page: a header (task, command line, date, version, totals by verdict with a
        filter check box each, the mismatches with ``expect``), then one ``<tbody>`` per scene
        (picture, scene name and path, verdict, the task's columns).  Numbers are rounded for
        reading (full value in the cell's tooltip and sort key), errors wrap, the table fits
        the window's width, pictures keep their aspect ratio (pictures much wider than high get
        a full-width row below their scene's row), a click on a picture opens the full picture
        over the page (a click or Escape closes it), a click on a column header sorts by it;
        a small inline script does the sorting and filtering.
    """
    pictures = pictures or {}
    bad = {r["path"] for r in mismatches(rows)}
    columns = _columns(rows, task)
    sizes = {p: _png_size(split_thumbnail(png)[1] or png) for p, png in pictures.items()}
    root = picture_root(pictures) if root is None else root
    out = _page_head(rows, bad, title, task, command, date, version)
    out.append(_table_head(columns, sizes))
    for r in rows:
        out += _scene_body(r, pictures.get(r["path"]), sizes.get(r["path"]), root, columns,
                           r["path"] in bad, (links or {}).get(r["path"], ()))
    out.append("</table>")
    out.append(f"<script>{_SCRIPT}</script>")
    out.append("</body></html>")
    return "\n".join(out) + "\n"


def write_report(path: str | os.PathLike, rows: Sequence[Mapping],
                 pictures: Mapping[str, bytes] | None = None, *, task: str | None = None,
                 command: str | None = None, date: str | None = None,
                 root: str | None = None,
                 files: Mapping[str, Sequence[tuple[str, str]]] | None = None) -> None:
    """Write the report whose format the suffix of ``path`` names (.json, .csv or .html);
    ``task``, ``command``, ``date`` and ``root`` go to the HTML page (:func:`rows_to_html`),
    and ``files`` (by scene path, ``(label, file path)`` pairs) become its links, relative to
    the report's folder.  The folder of ``path`` must exist (none is made: an OSError)."""
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix == ".json":
        text = rows_to_json(rows, task=task, command=command, created=date)
    elif suffix == ".csv":
        text = rows_to_csv(rows)
    elif suffix == ".html":
        text = rows_to_html(rows, pictures, task=task, command=command, date=date, root=root,
                            links=_hrefs(files or {}, path.parent))
    else:
        raise InvalidInputError(f"path: {str(path)!r}: unknown report format "
                                f"{suffix or '(no suffix)'!r} (expected .json, .csv or .html)")
    # a scene path that is not UTF-8 (a Linux file name is bytes): a character reference in
    # the page, surrogate escapes elsewhere
    path.write_text(text, encoding="utf-8",
                    errors="xmlcharrefreplace" if suffix == ".html" else "surrogateescape")


def _hrefs(files: Mapping[str, Sequence[tuple[str, str]]], folder: Path
           ) -> dict[str, list[tuple[str, str]]]:
    """File paths as links from a page in ``folder``: relative, ``/``-separated, quoted."""
    from urllib.parse import quote

    base = os.path.abspath(folder)
    return {scene: [(label, quote(os.path.relpath(os.path.abspath(f), base).replace(os.sep, "/"),
                              errors="surrogateescape"))
                    for label, f in pairs] for scene, pairs in files.items()}


def picture_root(paths: Iterable[str]) -> str | None:
    """The scenes' common folder, relative to which pictures are named (None without
    scenes)."""
    folders = [os.path.dirname(os.path.abspath(p)) for p in paths]
    return os.path.commonpath(folders) if folders else None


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


def write_picture(directory: str | os.PathLike, scene_path: str, png: bytes,
                  root: str | None) -> Path:
    """Write one scene's PNG into ``directory`` (made if missing), named by
    :func:`picture_name` relative to ``root``; returns its path."""
    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    target = directory / picture_name(scene_path, root)
    target.write_bytes(png)
    return target


def write_pictures(directory: str | os.PathLike, pictures: Mapping[str, bytes],
                   root: str | None = None) -> list[Path]:
    """Write one PNG per scene into ``directory``, named by :func:`picture_name` relative to
    ``root`` (default: the pictured scenes' common folder; unique per scene path); returns
    the paths written."""
    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    if not pictures:
        return []
    root = picture_root(pictures) if root is None else root
    written = []
    names: dict[str, str] = {}
    for scene_path, png in sorted(pictures.items()):
        name = picture_name(scene_path, root)
        if name in names:  # a hash collision of two different paths: never overwrite
            raise InvalidInputError(f"pictures: {scene_path} and {names[name]} would share the "
                                    f"picture name {name!r}")
        names[name] = scene_path
        target = directory / name
        target.write_bytes(png)
        written.append(target)
    return written
