"""The HTML batch report: header, task columns, rounding, wrapping, and its layout as headless
Chromium lays it out at 1400 px (no horizontal scrolling, a thumbnail in every row whose scene
loads, pictures not squashed, sorting and filtering by the inline script)."""

from __future__ import annotations

import base64
import html as html_lib
import io
import json
import re
import shutil
import subprocess
import tempfile
from pathlib import Path

import common
import pytest
from PIL import Image

from ratmotion import __version__
from ratmotion.cli import main as cli
from ratmotion.planning.batch import report

ROOT = Path(__file__).resolve().parent.parent
SCENES = ROOT / "scenes"
HEAD = 'format = "ratmotion-scene/1"\n'

CHROMIUM_FLAGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
                  "--disable-background-networking", "--disable-component-update",
                  "--disable-sync", "--hide-scrollbars", "--window-size=1400,900"]


# the measurements the page reports about itself once loaded, after a click on the "seconds"
# header and, separately, with the first verdict's filter box unticked
MEASURE = """
<script>
window.addEventListener("load", function () {
  var m = {innerWidth: window.innerWidth, scrollWidth: document.documentElement.scrollWidth,
           rows: []};
  var table = document.getElementById("rows");
  Array.prototype.forEach.call(table.tBodies, function (tb) {
    var img = tb.querySelector("img"), r = {verdict: tb.getAttribute("data-verdict"),
      path: tb.querySelector("td.scene code").textContent, img: !!img};
    if (img) {
      var b = img.getBoundingClientRect(), source = tb.querySelector("picture source");
      r.shown = [b.width, b.height]; r.natural = [img.naturalWidth, img.naturalHeight];
      r.right = b.right;
      r.fromSource = !!source && img.currentSrc === source.getAttribute("srcset");
      // a click opens the img's own source (the full picture) over the page, another closes it
      img.click();
      var full = document.getElementById("full-picture");
      r.opens = !!full && full.getAttribute("src") === img.getAttribute("src");
      if (full) full.click();
      r.closes = !document.getElementById("full-picture");
    }
    m.rows.push(r);
  });
  m.headLines = Array.prototype.map.call(table.tHead.rows[0].cells, function (c) {
    var range = document.createRange(); range.selectNodeContents(c);
    var tops = {}; Array.prototype.forEach.call(range.getClientRects(), function (q) {
      tops[Math.round(q.top)] = true; });
    return [c.textContent, Object.keys(tops).length, c.scrollWidth <= c.clientWidth]; });
  m.smallText = [];
  var walker = document.createTreeWalker(document.body, NodeFilter.SHOW_TEXT);
  while (walker.nextNode()) {
    var node = walker.currentNode, el = node.parentElement;
    if (!node.textContent.trim() || el.closest("script,style")) continue;
    var px = parseFloat(getComputedStyle(el).fontSize);
    if (px < 10) m.smallText.push([node.textContent.slice(0, 40), px]);
  }
  m.links = Array.prototype.map.call(document.querySelectorAll("td.scene .files a"),
    function (a) { return [a.textContent, a.getAttribute("href"),
                           a.closest("tbody").querySelector("td.scene code").textContent]; });
  var heads = Array.prototype.map.call(table.tHead.rows[0].cells, function (c) { return c.textContent; });
  var i = heads.indexOf("seconds");
  table.tHead.rows[0].cells[i].click();
  m.sorted = Array.prototype.map.call(table.tBodies, function (tb) {
    return parseFloat(tb.rows[0].cells[i].getAttribute("data-v")); });
  var box = document.querySelector(".filters input[data-verdict]");
  box.checked = false; box.dispatchEvent(new Event("change"));
  m.unticked = box.getAttribute("data-verdict");
  m.visible = Array.prototype.filter.call(table.tBodies, function (tb) {
    return tb.getBoundingClientRect().height > 0; }).map(function (tb) {
    return tb.getAttribute("data-verdict"); });
  m.shown = document.getElementById("shown").textContent;
  var pre = document.createElement("pre"); pre.id = "measure"; pre.textContent = JSON.stringify(m);
  document.body.appendChild(pre);
});
</script>
"""


def write(path: Path, text: str) -> str:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(text)
    return str(path)


def make_batch(tmp_path: Path) -> tuple[list[str], dict[str, str]]:
    """Scenes of every kind a report meets; returns (paths, expected verdict by path)."""
    scenes = {}
    for name in ("ring.toml", "spatial_thin_plate.toml"):  # a hole; a spatial scene (no mesh)
        shutil.copy(SCENES / name, tmp_path / name)
    scenes[str(tmp_path / "ring.toml")] = "free"
    scenes[str(tmp_path / "spatial_thin_plate.toml")] = "collision"
    wide = HEAD + (
        'name = "corridor"\n[workspace]\nbounds = [[0.0, 0.0], [40.0, 3.0]]\n'
        "[body]\npolygon = [[-0.5, -0.3], [0.5, -0.3], [0.5, 0.3], [-0.5, 0.3]]\n"
        "[[obstacles]]\npolygon = [[0.0, 2.5], [40.0, 2.5], [40.0, 3.0], [0.0, 3.0]]\n"
        "[motion]\nposes = [[1.0, 1.0, 0.0], [20.0, 1.5, 0.0], [39.0, 1.0, 0.0]]\n")
    scenes[write(tmp_path / "wide.toml", wide)] = "free"
    spatial = HEAD + (
        'name = "spatial-primitives"\nspace = "spatial"\n'
        "[body]\nbox = [0.4, 0.3, 0.2]\n"
        "[[obstacles]]\nsphere = 0.6\npose = [2.0, 1.5, 0.0, 0.0, 0.0, 0.0, 1.0]\n"
        "[[obstacles]]\ncylinder = { radius = 0.3, height = 2.0 }\n"
        "pose = [3.0, -1.0, 0.0, 0.0, 0.0, 0.0, 1.0]\n"
        "[motion]\nposes = [[0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0], [5.0, 0.0, 0.5, 0.0, 0.0, 0.0, 1.0]]\n")
    scenes[write(tmp_path / "spatial.toml", spatial)] = "free"
    # a plan scene has no [motion]: skipped by check, drawn all the same
    shutil.copy(SCENES / "plan_narrow.toml", tmp_path / "plan_narrow.toml")
    scenes[str(tmp_path / "plan_narrow.toml")] = "skipped"
    # an invalid file with a long path and many problems: one error row, wrapped
    deep = tmp_path / ("a_rather_long_folder_name_without_any_breaks_" * 3) / "nested"
    bad = HEAD + "[body]\ncircle = { center = [0, 0], radius = -1 }\n" + "".join(
        f"[[obstacles]]\npolygon = [[0, 0], [{i}, 0]]\n" for i in range(6))
    scenes[write(deep / "bad_scene_with_a_long_name_and_many_problems.toml", bad)] = "error"
    return sorted(scenes), scenes


def test_html_report_layout_in_headless_chromium(tmp_path, capsys):
    browser = common.chromium()
    if browser is None:
        pytest.skip("chromium not found (Debian package 'chromium'; .ci/run installs it, "
                    "or set RATMOTION_CHROMIUM)")
    paths, expected = make_batch(tmp_path)
    page = tmp_path / "r.html"
    code = cli.main(["batch", *paths, "--jobs", "2", "--timeout", "120", "--report", str(page),
                     "--render", str(tmp_path / "pics"), "--out", str(tmp_path / "out")])
    capsys.readouterr()
    assert code == 2  # the invalid scene
    text = page.read_text()
    probe = tmp_path / "probe.html"
    probe.write_text(text.replace("</body>", MEASURE + "</body>"))
    with tempfile.TemporaryDirectory(prefix="ratmotion-chromium-") as profile:
        proc = subprocess.run([browser, *CHROMIUM_FLAGS, f"--user-data-dir={profile}",
                               "--dump-dom", probe.as_uri()],
                              capture_output=True, text=True, timeout=120)
    found = re.search(r'<pre id="measure">(.*?)</pre>', proc.stdout, re.S)
    assert found, proc.stderr[-2000:]
    m = json.loads(html_lib.unescape(found.group(1)))
    assert m["innerWidth"] == 1400
    # each row's <img> holds its picture as given (full picture and thumbnail chunk)
    sources = {}
    for body in re.findall(r"<tbody.*?</tbody>", text, re.S):
        scene = html_lib.unescape(re.search(r"<td class=\"scene\".*?<code>(.*?)</code>", body,
                                            re.S).group(1))
        sources[scene] = [base64.b64decode(x) for x in
                          re.findall(r'<img [^>]*src="data:image/png;base64,([^"]+)"', body)]
    # no horizontal scrolling at 1400 px, and every picture inside the window
    assert m["scrollWidth"] <= 1400, m["scrollWidth"]
    assert all(r["right"] <= 1400 for r in m["rows"] if r["img"])
    # one row per scene (batch never loses a row), in path order
    assert [r["path"] for r in m["rows"]] == paths
    for r in m["rows"]:
        assert r["verdict"] == expected[r["path"]], r
        if r["verdict"] == "error":  # the file does not load: nothing to draw
            assert not r["img"]
            continue
        # every row whose scene loads has its thumbnail, decoded, not stretched, not a strip
        assert r["img"], r
        (w, h), (nw, nh) = r["shown"], r["natural"]
        # what is shown is the thumbnail drawn for it (the <picture>'s source, carried by the
        # picture file), a click opens the full picture: the file under --render
        assert r["fromSource"] and r["opens"] and r["closes"], r
        picture = (tmp_path / "pics" / report.picture_name(r["path"], str(tmp_path))).read_bytes()
        full, thumb = report.split_thumbnail(picture)
        assert thumb is not None and (nw, nh) == Image.open(io.BytesIO(thumb)).size, r
        assert picture in sources[r["path"]]
        assert nw > 0 and nh > 0
        assert abs(w / h - nw / nh) <= 0.02 * nw / nh, r
        assert h >= 100 and w >= 150, r
        if nw <= 2.2 * nh:  # a thumbnail of its own column: readable, at least 320 px wide
            assert w >= min(320, nw), r
            assert Image.open(io.BytesIO(full)).size[0] > nw  # the full picture: larger
    # header words on one line each, inside their cells; no text under 10 px
    assert [h for h in m["headLines"] if h[1:] != [1, True]] == []
    assert m["smallText"] == []
    # each row links its full picture and result file, relative to the page, and they exist
    linked = {}
    for label, href, scene in m["links"]:
        assert (tmp_path / href).is_file(), (label, href)
        linked.setdefault(scene, set()).add(label)
    for path in paths:
        want = {"result"} if expected[path] == "error" else {"picture", "result"}
        assert want <= linked.get(path, set()), (path, linked.get(path))
        # spatial scenes link their interactive 3-D view (a page holding the motion), planar
        # ones none
        spatial = "spatial" in Path(path).name
        assert ("3-D view" in linked.get(path, set())) == spatial, path
    view = next(h for label, h, scene in m["links"] if label == "3-D view")
    assert "ratmotionViewer" in (tmp_path / view).read_text()
    # the corridor (13 x as wide as high) is not squashed into a strip: it gets a wide row
    corridor = next(r for r in m["rows"] if r["path"].endswith("wide.toml"))
    assert corridor["shown"][0] >= 900
    # sorting by seconds: ascending by the raw values
    assert m["sorted"] == sorted(m["sorted"])
    # filtering: unticking one verdict hides exactly its rows
    verdicts = [r["verdict"] for r in m["rows"]]
    assert sorted(m["visible"]) == sorted(v for v in verdicts if v != m["unticked"])
    assert m["shown"] == f"{len(m['visible'])} of {len(paths)} shown"


def _row(**kw):
    from ratmotion.planning.batch.runner import FIELDS

    row = dict.fromkeys(FIELDS)
    row.update(kw)
    return row


def test_html_header_and_columns_depend_on_the_task():
    rows = [
        _row(path="a.toml", name="a", verdict="free", keyframes=7, clearance=0.123456789,
             seconds=1.23456, motion="out/a-1234/motion.json"),
        _row(path="b.toml", name="b", verdict="no_path", seconds=10.0),
        _row(path="c.toml", verdict="error", seconds=0.001,
             error="c.toml: body.circle.radius: must be > 0; c.toml: obstacles[0]: bad; x"),
    ]
    page = report.rows_to_html(rows, task="plan", command="ratmotion batch --task plan x",
                               date="2024-01-02 03:04:05 UTC")
    heads = re.findall(r"<th(?: [^>]*)?>(.*?)</th>", page)
    # plan's columns only, and none that is empty in every row
    assert heads == ["picture", "scene", "verdict", "keyframes", "clearance &ge;", "motion",
                     "seconds", "error"]
    for absent in ("t free", "t hit", "lower", "upper", "gap", "measure", "expect", "obstacle"):
        assert absent not in heads
    # header: task, command line, date, version, totals by verdict
    meta = page[page.index('<dl class="meta">'):page.index("</dl>")]
    assert "<dd>plan</dd>" in meta and "ratmotion batch --task plan x" in meta
    assert "2024-01-02 03:04:05 UTC" in meta and f"ratmotion {__version__}" in meta
    assert "3 scenes" in meta
    for verdict in ("free", "no_path", "error"):
        assert re.search(rf'data-verdict="{verdict}".*?</span> 1</label>', meta)
    # numbers rounded for reading, the full value in the tooltip and the sort key
    assert '<td class="num" data-v="0.123456789" title="0.123456789">0.123</td>' in page
    assert ">1.23</td>" in page and ">10.00</td>" in page
    # the error wraps, one problem line per line (split only before the scene's path)
    err = re.search(r'<td class="wrap" data-v="c.toml: body[^"]*">(.*?)</td>', page, re.S).group(1)
    assert err.split("\n") == ["c.toml: body.circle.radius: must be &gt; 0",
                               "c.toml: obstacles[0]: bad; x"]
    # self-contained: no external resource, no server (an inline script only)
    assert not re.search(r'(src|href)="(?!data:)', page)
    assert "<script>" in page and "<script src" not in page
    # check and sweep choose their own columns
    check = report.rows_to_html([_row(path="d.toml", verdict="collision", t_free=0.25,
                                      t_hit=0.5, obstacle=1, seconds=0.1)], task="check")
    assert re.findall(r"<th(?: [^>]*)?>(.*?)</th>", check)[3:] == ["t free", "t hit", "obstacle",
                                                              "seconds"]
    sweep = report.rows_to_html([_row(path="e.toml", verdict="ok", measure="area", lower=1.0,
                                      upper=1.01, gap=0.0099, seconds=0.2)], task="sweep")
    assert re.findall(r"<th(?: [^>]*)?>(.*?)</th>", sweep)[3:] == ["measure", "lower", "upper", "gap",
                                                              "seconds"]
    assert ">0.99%</td>" in sweep


def _png(size, colour) -> bytes:
    buf = io.BytesIO()
    Image.new("RGB", size, colour).save(buf, "PNG")
    return buf.getvalue()


def test_a_picture_carries_its_thumbnail_and_the_page_shows_it():
    import numpy as np

    full, thumb = _png((900, 600), (10, 200, 30)), _png((640, 480), (200, 10, 30))
    both = report.with_thumbnail(full, thumb)
    # the picture's pixels are untouched (PIL decodes it, skipping the private chunk), the
    # thumbnail comes back, and the chunk sits before IEND
    decoded = np.asarray(Image.open(io.BytesIO(both)).convert("RGB"))
    assert decoded.shape == (600, 900, 3) and (decoded == (10, 200, 30)).all()
    assert report.split_thumbnail(both) == (full, thumb)
    assert both.endswith(b"IEND\xaeB`\x82") and both.index(b"rmTh") > both.index(b"IDAT")
    # a second thumbnail replaces the first; pictures without one, or not PNGs, as they are
    other = _png((400, 300), (0, 0, 255))
    assert report.split_thumbnail(report.with_thumbnail(both, other)) == (full, other)
    assert report.split_thumbnail(full) == (full, None)
    assert report.split_thumbnail(b"GIF89a...") == (b"GIF89a...", None)
    broken = bytearray(both)
    at = both.index(b"rmTh") + 4 + 100  # inside the chunk's data: its CRC no longer matches
    broken[at] ^= 0xFF
    assert report.split_thumbnail(bytes(broken))[1] is None
    with pytest.raises(ValueError, match="thumbnail: not a PNG"):
        report.with_thumbnail(full, b"not a png")
    # the page: a <picture> showing the thumbnail at the size it was drawn for (640 x 480 in
    # the 400 x 300 box), its <img> the picture as given (what a click opens); a plain picture
    # is an <img> as before
    row = _row(path="a.toml", verdict="free", seconds=0.1)
    page = report.rows_to_html([row], {"a.toml": both})
    b64 = lambda data: base64.b64encode(data).decode("ascii")  # noqa: E731
    pic = re.search(r"<picture><source srcset=\"data:image/png;base64,([^\"]+)\">(<img [^>]*>)"
                    r"</picture>", page)
    assert pic and pic.group(1) == b64(thumb)
    assert f'src="data:image/png;base64,{b64(both)}"' in pic.group(2)
    assert 'width="400" height="300"' in pic.group(2)
    plain = report.rows_to_html([row], {"a.toml": full})
    assert "<picture>" not in plain and 'width="400" height="267"' in plain
    assert report.display_size((640, 480)) == (400, 300)
    assert report.display_size((2000, 400)) == (1280, 256)  # wide: a row of its own
