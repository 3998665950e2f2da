"""``ratmotion batch``: discovery, rows, exit codes, pools, Dask, timeouts, reports, fuzzing."""

from __future__ import annotations

import base64
import csv
import importlib.util
import io
import json
import math
import os
import re
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import shapely
import pytest
import tomli_w
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from ratmotion.pictures.thumbnails import batch_picture
from ratmotion.planning.batch import runner as batch
from ratmotion.cli import main as cli
from ratmotion.cli import batch as cmd_batch
from ratmotion.planning.batch import report
from ratmotion.planning.batch.runner import FIELDS, VERDICTS, LocalPool, run_batch, scene_row
from ratmotion.planning.batch.discovery import discover

import batch_tasks

ROOT = Path(__file__).resolve().parent.parent
MALFORMED = ROOT / "tests" / "malformed"
SCENES = ROOT / "scenes"
HEAD = 'format = "ratmotion-scene/1"\n'
SQUARE = "[body]\npolygon = [[-0.5, -0.5], [0.5, -0.5], [0.5, 0.5], [-0.5, 0.5]]\n"
WALL = "[[obstacles]]\npolygon = [[4.5, -2.0], [5.5, -2.0], [5.5, 2.0], [4.5, 2.0]]\n"
LINE = "[motion]\nposes = [[0.0, 0.0, 0.0], [3.0, 0.0, 0.0]]\n"       # stops before the wall
THROUGH = "[motion]\nposes = [[0.0, 0.0, 0.0], [9.0, 0.0, 0.0]]\n"    # drives through it


def expected_corpus() -> dict[str, str]:
    out = {}
    for line in (MALFORMED / "EXPECTED.tsv").read_text().splitlines():
        if line.startswith("#") or not line.strip():
            continue
        name, sub = line.split("\t")
        out[name] = sub
    return out


def expected_bundled() -> dict[str, str]:
    """``[check] expect`` of the bundled scenes that have a motion (their designed verdict)."""
    import tomllib

    out = {}
    for p in sorted(SCENES.glob("*.toml")):
        doc = tomllib.loads(p.read_text())
        if "motion" in doc and "expect" in doc.get("check", {}):
            out[p.name] = doc["check"]["expect"]
    return out


def some_bundled() -> list[str]:
    """A few quick bundled scenes (planar checks, and a planning scene: skipped by check)."""
    names = ["collision.toml", "free.toml", "thin_wall.toml", "plan_maze.toml"]
    return [str(SCENES / n) for n in names if (SCENES / n).exists()]


def write(path: Path, text: str) -> str:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(text)
    return str(path)


def strip(rows):
    return [{k: v for k, v in r.items() if k != "seconds"} for r in rows]


@pytest.fixture(scope="module")
def pool():
    with batch.local_pool(2) as p:
        yield p


def test_pools_run_the_runner_with_the_modules_of_their_task():
    # the fixture's workers have every task's modules; the pool is made of what it is given
    assert set(batch.preload_modules()) >= set(batch.preload_modules("check")) | set(
        batch.preload_modules("plan"))
    assert batch.local_pool(1)._workers[0].execute is batch.execute
    assert batch.local_pool(1)._preload[0] == batch.execute.__module__ == cmd_batch._RUNNER


# --------------------------------------------------------------------------------------------
# the malformed corpus as one batch, through the command line


def test_malformed_corpus_batch_cli(tmp_path, capsys):
    corpus = expected_corpus()
    bundled = expected_bundled()
    assert len(corpus) >= 50 and len(bundled) >= 3
    out_json = tmp_path / "rows.json"
    code = cli.main(["batch", str(MALFORMED), str(SCENES), "--jobs", "2",
                     "--report", str(out_json)])
    out, err = capsys.readouterr()
    assert code == 2
    assert "Traceback" not in out + err
    rows = json.loads(out_json.read_text())["rows"]
    by_path = {r["path"]: r for r in rows}
    assert len(by_path) == len(rows)
    assert [r["path"] for r in rows] == sorted(r["path"] for r in rows)
    # every corpus file is exactly one row, with its one error line naming the file
    for name, sub in corpus.items():
        label = str(MALFORMED / name)
        row = by_path[label]
        assert row["verdict"] == "error", row
        assert row["error"].startswith(label + ":") and sub in row["error"], row
        assert "\n" not in row["error"]
        assert f"{label}: error" in out
    # motion and mesh data files of the corpus are not scenes
    assert not any("/data/" in p for p in by_path)
    assert sum(p.startswith(str(MALFORMED)) for p in by_path) == len(corpus)
    # the valid bundled scenes in the same batch still get their designed verdicts
    for name, verdict in bundled.items():
        row = by_path[str(SCENES / name)]
        assert row["verdict"] == verdict and row["expect"] == verdict, row
        assert row["error"] is None and row["seconds"] > 0
        if verdict == "collision":
            assert 0 <= row["t_free"] <= row["t_hit"] and isinstance(row["obstacle"], int)
    assert set(rows[0]) == set(FIELDS)


def test_order_is_stable_across_jobs(tmp_path, pool):
    names = sorted(expected_corpus())[:12]
    paths = discover([str(MALFORMED / n) for n in names] + some_bundled())
    with batch.local_pool(1) as one:
        a = run_batch(paths, pool=one)
    b = run_batch(paths, pool=pool)
    # one worker, two workers and the in-process row: the same rows, in the given order
    assert strip(a.rows) == strip(b.rows) == strip(scene_row("check", p) for p in paths)
    assert [r["path"] for r in b.rows] == paths == sorted(paths)
    assert a.exit_code == b.exit_code == 2


# --------------------------------------------------------------------------------------------
# verdicts, skipped rows, expect and exit codes (against closed-form scenes)


def test_check_rows_and_exit_codes(tmp_path, pool):
    free = write(tmp_path / "a_free.toml", HEAD + SQUARE + WALL + LINE + '[check]\nexpect = "free"\n')
    hit = write(tmp_path / "b_hit.toml", HEAD + SQUARE + WALL + THROUGH + '[check]\nexpect = "collision"\n')
    res = run_batch([free, hit], pool=pool)
    assert res.exit_code == 0 and not res.mismatches
    f, h = res.rows
    assert f["verdict"] == "free" and f["t_free"] == 1.0 and f["t_hit"] is None
    # the square's right edge x + 0.5 reaches the wall's face x = 4.5 at x = 4: t = 4/9 on a
    # straight line; the parametrization is not uniform, so only check the certified order
    assert h["verdict"] == "collision" and h["obstacle"] == 0
    assert 0 < h["t_free"] <= h["t_hit"] < 1 and h["t_hit"] - h["t_free"] <= 1e-3 + 1e-12
    # a collision without expect -> 1
    plain = write(tmp_path / "c_plain.toml", HEAD + SQUARE + WALL + THROUGH)
    assert run_batch([free, plain], pool=pool).exit_code == 1
    # an expect mismatch -> 1 and listed
    wrong = write(tmp_path / "d_wrong.toml", HEAD + SQUARE + WALL + THROUGH + '[check]\nexpect = "free"\n')
    res = run_batch([free, wrong], pool=pool)
    assert res.exit_code == 1 and [r["path"] for r in res.mismatches] == [wrong]
    # an invalid scene -> 2, even with a mismatch, and the others are still reported (in the
    # order given)
    bad = write(tmp_path / "e_bad.toml", HEAD + "[body]\npolygon = []\n")
    res = run_batch([wrong, bad, free], pool=pool)
    assert res.exit_code == 2 and [r["verdict"] for r in res.rows] == ["collision", "error", "free"]
    assert [r["path"] for r in res.rows] == [wrong, bad, free]


def test_skipped_rows(tmp_path, pool):
    free = write(tmp_path / "free.toml", HEAD + SQUARE + WALL + LINE)
    nomotion = write(tmp_path / "nomotion.toml", HEAD + SQUARE + WALL)
    res = run_batch([free, nomotion], pool=pool)
    assert [r["verdict"] for r in res.rows] == ["free", "skipped"]
    assert res.rows[1]["name"] == "nomotion" and "motion: missing section" in res.rows[1]["error"]
    assert res.exit_code == 0
    # plan: scenes without [plan] are skipped (whether or not the plan command exists)
    res = run_batch([free, nomotion], "plan", pool=pool)
    assert [r["verdict"] for r in res.rows] == ["skipped", "skipped"] and res.exit_code == 0


def test_sweep_rows_closed_form(tmp_path, pool):
    # a unit square translated by 3 along x sweeps exactly 1 + 3 = 4
    sq = write(tmp_path / "sq.toml", HEAD + SQUARE + LINE)
    nomotion = write(tmp_path / "z.toml", HEAD + SQUARE)
    res = run_batch([sq, nomotion], "sweep", pool=pool)
    row, skipped = res.rows
    assert row["verdict"] == "ok" and row["measure"] == "area"
    assert row["lower"] <= 4.0 + 1e-9 and row["upper"] >= 4.0 - 1e-9
    assert (row["upper"] - row["lower"]) / row["upper"] <= 0.01 + 1e-12
    assert math.isclose(row["gap"], (row["upper"] - row["lower"]) / row["upper"], rel_tol=1e-9,
                        abs_tol=1e-12)
    assert skipped["verdict"] == "skipped" and res.exit_code == 0
    assert set(VERDICTS["sweep"]) >= {r["verdict"] for r in res.rows}


@pytest.mark.skipif(importlib.util.find_spec("ratmotion.cli.plan") is None,
                    reason="the plan command is not there yet")
def test_plan_rows(tmp_path, pool):
    scene = write(tmp_path / "p.toml", HEAD + SQUARE + WALL.replace("2.0]", "1.0]")
                  + "[workspace]\nbounds = [[-2.0, -4.0], [12.0, 4.0]]\n"
                  + "[plan]\nstart = [0.0, 0.0, 0.0]\ngoal = [9.0, 0.0, 0.0]\ntime_limit = 1e5\n")
    # the wall leaves a 3-wide gap above it: an easy problem with a certified motion
    res = run_batch([scene], "plan", pool=pool, timeout=1e6)
    row = res.rows[0]
    assert row["verdict"] == "free" and row["error"] is None and row["seconds"] > 0, row
    assert res.exit_code == 0
    assert row["keyframes"] >= 2 and row["clearance"] > 0


def test_plan_rows_write_motions_and_share_plan_vocabulary(tmp_path, capsys):
    """batch --task plan --out DIR writes DIR/<scene>/result.json (plan's document), the
    motion beside it and the picture drawn; the motion starts and ends at [plan] start and
    goal, clears the wall by at least the row's clearance (dense shapely sampling), and a
    problem without a path is no_path as in ``plan``."""
    from ratmotion.motions.motion_json import read_motion

    wall = WALL.replace("2.0]", "1.0]")
    ok = write(tmp_path / "a_ok.toml", HEAD + SQUARE + wall
               + "[workspace]\nbounds = [[-2.0, -4.0], [12.0, 4.0]]\n"
               + "[plan]\nstart = [0.0, 0.0, 0.0]\ngoal = [9.0, 0.0, 0.0]\ntime_limit = 1e5\n")
    closed = write(tmp_path / "b_closed.toml", HEAD + SQUARE
                   + "[[obstacles]]\npolygon = [[4.5, -4.0], [5.5, -4.0], [5.5, 4.0], [4.5, 4.0]]\n"
                   + "[workspace]\nbounds = [[-2.0, -4.0], [12.0, 4.0]]\n"
                   + "[plan]\nstart = [0.0, 0.0, 0.0]\ngoal = [9.0, 0.0, 0.0]\ntime_limit = 0.5\n")
    out = tmp_path / "motions"
    code = cli.main(["batch", ok, closed, "--task", "plan", "--jobs", "1", "--out", str(out),
                     "--report", str(tmp_path / "r.json"), "--render", str(tmp_path / "pics")])
    text = capsys.readouterr().out
    assert code == 1
    # both rows have their picture (plan's own, drawn with or without a motion)
    pics = sorted((tmp_path / "pics").iterdir())
    assert [p.name for p in pics] == sorted(report.picture_name(s, str(tmp_path)) for s in (ok, closed))
    assert all(p.read_bytes().startswith(b"\x89PNG\r\n\x1a\n") for p in pics)
    rows = json.loads((tmp_path / "r.json").read_text())["rows"]
    a, b = rows
    assert a["verdict"] == "free" and b["verdict"] == "no_path" and b["motion"] is None
    assert a["motion"] == str(out / "a_ok" / "motion.json")
    assert sorted(p.name for p in (out / "a_ok").iterdir()) == ["motion.json", "picture.png",
                                                                "result.json"]
    assert sorted(p.name for p in (out / "b_closed").iterdir()) == ["picture.png", "result.json"]
    done = json.loads((out / "a_ok" / "result.json").read_text())
    assert (done["verdict"], done["scene"], done["name"]) == ("free", ok, "a_ok")
    assert done["min_distance"] == a["clearance"] and len(done["keyframes"]) == a["keyframes"]
    assert done["motion"] == json.loads((out / "a_ok" / "motion.json").read_text())
    assert json.loads((out / "b_closed" / "result.json").read_text())["verdict"] == "no_path"
    assert (out / "a_ok" / "picture.png").read_bytes() == next(
        p for p in pics if p.name == report.picture_name(ok, str(tmp_path))).read_bytes()
    assert "keyframes" in text and "2 scenes:" in text
    m = read_motion(a["motion"])
    t0, t1 = m.t_range
    M = m.matrices(np.linspace(t0, t1, 4001))
    assert np.allclose(M[0, 1:, 0], [0, 0], atol=1e-9) and np.allclose(M[-1, 1:, 0], [9, 0], atol=1e-9)
    sq = np.array([[-0.5, -0.5], [0.5, -0.5], [0.5, 0.5], [-0.5, 0.5]])
    placed = shapely.polygons(np.einsum("tij,nj->tni", M[:, 1:, 1:], sq) + M[:, None, 1:, 0])
    d = shapely.distance(placed, shapely.box(4.5, -2.0, 5.5, 1.0)).min()
    assert d >= a["clearance"] - 1e-9 and a["clearance"] > 0
    # the same scene through `plan` has the same verdict word
    assert cli.main(["plan", closed, "--out", str(tmp_path / "p"), "--json"]) == 1
    assert json.loads(capsys.readouterr().out.strip().splitlines()[-1])["verdict"] == "no_path"


def test_out_folders_are_named_after_the_scenes_and_unique():
    labels = ["a/x.toml", "b/x.toml", "b/y.json", "c/.hidden.toml", "d/spaced name.toml"]
    names = cmd_batch.out_folders(labels)
    assert names["b/y.json"] == "y" and names["d/spaced name.toml"] == "spaced_name"
    assert names["c/.hidden.toml"] == "hidden"
    assert names["a/x.toml"].startswith("x-") and names["b/x.toml"].startswith("x-")
    assert len(set(names.values())) == len(labels)
    # a scene's folder does not depend on the order of the scenes
    assert cmd_batch.out_folders(labels[::-1]) == names


# --------------------------------------------------------------------------------------------
# discovery


def test_discovery_rules(tmp_path):
    from ratmotion.motions.interpolate import interpolate_poses
    from ratmotion.motions.motion_json import write_motion

    d = tmp_path / "suite"
    s1 = write(d / "one.toml", HEAD + SQUARE + LINE)
    s2 = write(d / "sub" / "two.json", json.dumps({"format": "ratmotion-scene/1"}))
    motion = interpolate_poses(np.array([[0.0, 0, 0], [1, 1, 1], [2, 0, 2]])).motion
    write_motion(motion, d / "sub" / "motion.json")        # a motion JSON: not a scene
    write(d / "ref" / "m.json", "{}")                          # referenced as a [motion] file
    s3 = write(d / "uses.toml", HEAD + SQUARE + '[motion]\nfile = "ref/m.json"\n')
    (d / "folder.toml").mkdir()                               # a directory named like a scene
    write(d / "folder.toml" / "inner.toml", HEAD)             # ... is not searched
    write(d / ".hidden" / "h.toml", HEAD)
    write(d / "notes.txt", "x")
    got = discover([str(d)])
    assert got == sorted([s1, s2, s3, str(d / "folder.toml")])
    # named files are always scenes; duplicates are removed; missing paths are kept
    named = str(d / "sub" / "motion.json")
    missing = str(tmp_path / "nope.toml")
    got = discover([str(d), named, s1, missing])
    assert named in got and missing in got and got.count(s1) == 1
    # globs: matched files are scenes, matched directories searched, no match kept as a row
    assert discover([str(d / "*.toml")]) == sorted([s1, s3, str(d / "folder.toml")])
    assert discover([str(d / "**" / "two.json")]) == [s2]
    pattern = str(tmp_path / "none*.toml")
    assert discover([pattern]) == [pattern]


def test_batch_rows_of_discovered_specials(tmp_path, pool):
    d = tmp_path / "suite"
    (d / "folder.toml").mkdir(parents=True)
    missing = str(tmp_path / "nope.toml")
    pattern = str(tmp_path / "none*.toml")
    res = run_batch(discover([str(d), missing, pattern]), pool=pool)
    assert len(res.rows) == 3 and res.exit_code == 2
    assert discover([str(d / "folder.toml")]) == [str(d / "folder.toml")]
    errors = {r["path"]: r["error"] for r in res.rows}
    assert "is a directory" in errors[str(d / "folder.toml")]
    assert errors[missing] == f"{missing}: no such file"
    assert errors[pattern] == f"{pattern}: no such file"


# --------------------------------------------------------------------------------------------
# timeouts and crashes


def test_pool_argument_checks_name_the_arguments():
    with pytest.raises(Exception, match=r"^jobs: must be >= 1, got 0$"):
        batch.local_pool(0)
    for bad in (0, -1.0, float("inf"), float("nan")):
        with pytest.raises(Exception, match=r"^timeout: must be a finite number > 0"):
            run_batch([], timeout=bad)
    with pytest.raises(Exception, match=r"^task: unknown 'walk'"):
        run_batch([], "walk")


def test_timeout_row_and_batch_goes_on(tmp_path):
    # a scene that blocks forever, on a clock that runs only while it blocks: it is a timeout
    # after 0.5 of those seconds, and no other scene can reach its limit however slowly it runs
    block = write(tmp_path / "a_block.toml", HEAD + SQUARE + WALL + LINE)
    free = write(tmp_path / "b_free.toml", HEAD + SQUARE + WALL + LINE + '[check]\nexpect = "free"\n')
    bad = write(tmp_path / "c_bad.toml", "format = 1\n")
    clock = batch_tasks.RunningClock(tmp_path)
    one = LocalPool(1, execute=batch_tasks.execute, preload=batch.preload_modules("check"),
                    clock=clock)
    with one:  # one worker: the scenes after the timeout need its replacement
        first = one.pids
        res = run_batch([block, free, bad], timeout=0.5, pool=one)
        h, f, b = res.rows
        assert h["verdict"] == "timeout" and h["seconds"] == 0.5 and "timeout" in h["error"]
        assert "of the task's own start" in h["error"]
        assert h["name"] == "a_block"
        assert strip([f, b]) == strip([scene_row("check", free), scene_row("check", bad)])
        assert f["verdict"] == "free" and b["verdict"] == "error"
        assert res.exit_code == 2
        assert one.pids and one.pids != first  # the blocked worker was replaced
        assert clock() >= 0.5  # it ran while the scene blocked
        res = run_batch([block, free], timeout=0.5, pool=one)
        assert [r["verdict"] for r in res.rows] == ["timeout", "free"] and res.exit_code == 1
    assert not clock.running()  # every blocked worker is gone


def test_started_pool_is_used_before_its_workers_are_ready(tmp_path):
    # the command launches the fork server before its own imports; the workers are forked
    # when the batch needs them (never more than it has scenes)
    paths = some_bundled()
    pool = batch.local_pool(2).start()
    try:
        assert pool.pids == ()
        res = run_batch(paths, pool=pool)
        assert len(pool.pids) == 2
        assert strip(res.rows) == strip(scene_row("check", p) for p in paths)
        res = run_batch(paths[:1], pool=pool)  # fewer jobs than workers
        assert strip(res.rows) == strip([scene_row("check", paths[0])])
    finally:
        pool.close()
    assert pool.pids == ()
    alone = batch.local_pool(2)
    try:
        run_batch(paths[:1], pool=alone)
        assert len(alone.pids) == 1
    finally:
        alone.close()


def test_worker_crash_gives_error_row(tmp_path):
    free = write(tmp_path / "free.toml", HEAD + SQUARE + LINE)
    crash = write(tmp_path / "crash.toml", HEAD + SQUARE + LINE)
    with LocalPool(1, execute=batch_tasks.execute) as one:
        # the worker dies while it runs a scene: the scene's row says so, the pool recovers
        seen = []
        outcomes = one.run([("path", "check", crash, None), ("path", "check", free, None),
                            ("path", "check", crash, None)], None,
                           lambda i, outcome: seen.append(i))
        assert sorted(seen) == [0, 1, 2]
        # its row names the signal and holds the tail of what the job wrote to stderr
        assert outcomes[0] == outcomes[2] == (
            "crash", "worker process died (exit code -9); the worker's last output: "
                     f"something earlier | {batch_tasks.LAST_WORDS}")
        row, _ = batch._outcome_row("check", crash, outcomes[0], None)
        assert row["verdict"] == "error" and row["error"].startswith(f"{crash}: worker process")
        assert row["error"].endswith(batch_tasks.LAST_WORDS)
        assert row["name"] == "crash"
        status, (row, _) = outcomes[1]
        assert status == "ok" and strip([row]) == strip([scene_row("check", free)])


def test_crash_message_holds_only_its_own_jobs_output(tmp_path):
    """A worker's log is emptied when each job begins: a crash names what its own job wrote,
    not what an earlier job of the same worker printed."""
    loud = write(tmp_path / "loud.toml", HEAD + SQUARE + LINE)
    crash = write(tmp_path / "crash.toml", HEAD + SQUARE + LINE)
    with LocalPool(1, execute=batch_tasks.execute) as one:
        (ok, _), (status, message) = one.run([("path", "check", loud, None),
                                              ("path", "check", crash, None)])
        # a ready worker's log is unlinked (only its open descriptors keep it): nothing is
        # left in the scratch folder, however the pool's process ends
        assert all(w.log is None for w in one._workers)
    assert ok == "ok" and status == "crash"
    assert batch_tasks.LAST_WORDS in message and batch_tasks.LOUD.decode() not in message


def test_log_tail_keeps_whole_last_lines(tmp_path):
    from ratmotion.planning.batch.workers import log_tail

    log = tmp_path / "w.log"
    lines = [f"line {k} " + "x" * (k % 7) for k in range(500)]
    log.write_text("\n".join(lines) + "\n\n")
    tail = log_tail(str(log), limit=200)
    kept = tail.split(" | ")
    assert kept == [line.strip() for line in lines[-len(kept):]] and 0 < len(tail) <= 200 + 3 * len(kept)
    assert log_tail(str(tmp_path / "missing.log")) == "" and log_tail(None) == ""


def test_preload_failures_are_named_and_a_worker_that_cannot_start_raises(tmp_path,
                                                                         monkeypatch):
    """A preload module that fails to import is named (not swallowed); a worker that dies
    before it is ready raises the project's BatchWorkerError with what it wrote."""
    from ratmotion.errors import BatchWorkerError, RatmotionError

    (tmp_path / "rm_broken_mod.py").write_text("raise ImportError('broken on purpose')\n")
    (tmp_path / "rm_dying_mod.py").write_text(
        "import multiprocessing, os\n"
        "if multiprocessing.current_process().name == 'ratmotion-batch-worker':\n"
        "    os.write(2, b'cannot start: no licence\\n')\n"
        "    os._exit(3)\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    with LocalPool(1, execute=batch_tasks.execute, preload=["rm_broken_mod"]) as one:
        assert one.import_failures == ("rm_broken_mod: ImportError: broken on purpose",)
    with pytest.raises(BatchWorkerError) as caught:
        with LocalPool(1, execute=batch_tasks.execute, preload=["rm_dying_mod"]):
            pass
    assert isinstance(caught.value, RatmotionError)
    assert str(caught.value) == ("batch worker did not start (it ended); the worker's last "
                                 "output: cannot start: no licence")


def _seven_scenes(tmp_path: Path) -> list[str]:
    """Free, colliding and invalid scenes (every kind of row)."""
    out = [write(tmp_path / f"s{k}.toml", HEAD + SQUARE + WALL + (LINE if k % 2 else THROUGH))
           for k in range(5)]
    out.append(write(tmp_path / "s5_bad.toml", HEAD + SQUARE + "[motion]\nposes = 3\n"))
    out.append(write(tmp_path / "s6_skip.toml", HEAD + SQUARE + WALL))
    return out


@pytest.mark.parametrize("suffix", [".jsonl", ".csv"])
def test_interrupted_batch_keeps_its_rows_and_resume_completes_it(tmp_path, pool, suffix):
    """Rows are on disk as they finish: a batch stopped after 3 rows leaves those 3 in its
    rows file; --resume runs only the other scenes and leaves the rows (and file) of one
    uninterrupted run (seconds aside); a last line cut short is run again."""
    from ratmotion.planning.batch.row_log import read_rows

    scenes = _seven_scenes(tmp_path)
    whole = run_batch(scenes, pool=pool, rows_file=tmp_path / f"whole{suffix}")
    assert strip(read_rows(tmp_path / f"whole{suffix}")) == strip(whole.rows)
    assert strip(whole.rows) == strip(scene_row("check", p) for p in scenes)  # in process
    seen = []

    def stop_after_three(row, png):
        seen.append(row["path"])
        if len(seen) == 3:
            raise KeyboardInterrupt

    part = tmp_path / f"part{suffix}"
    with pytest.raises(batch.BatchInterrupted) as stopped:
        run_batch(scenes, pool=pool, rows_file=part, on_row=stop_after_three)
    kept = read_rows(part)
    assert [r["path"] for r in kept] == seen[:2]  # the third raised before it was written
    assert (stopped.value.total, stopped.value.rows_file) == (7, str(part))
    assert [r["path"] for r in stopped.value.rows] == sorted(seen[:2])
    if suffix == ".jsonl":  # a line cut short (killed while writing) is dropped
        with open(part, "a") as fh:
            fh.write('{"path": "' + scenes[-1] + '", "verd')
    ran = []
    resumed = run_batch(scenes, pool=pool, rows_file=part, resume=True,
                        on_row=lambda row, png: ran.append(row["path"]))
    assert sorted(ran) == sorted(set(scenes) - set(seen[:2]))
    assert strip(resumed.rows) == strip(whole.rows) and resumed.exit_code == whole.exit_code
    assert strip(read_rows(part)) == strip(read_rows(tmp_path / f"whole{suffix}"))
    earlier = {r["path"]: r["seconds"] for r in kept}  # resumed rows keep their own time
    assert {r["path"]: r["seconds"] for r in resumed.rows if r["path"] in earlier} == earlier
    # resuming a finished batch runs nothing and changes nothing
    again = run_batch(scenes, pool=pool, rows_file=part, resume=True,
                      on_row=lambda row, png: ran.append("again"))
    assert "again" not in ran and again.rows == resumed.rows


def test_rows_file_knows_its_task_and_odd_names(tmp_path, pool):
    """A rows file names its task: resuming it with another task is refused (the rows of a
    check are no sweep rows); bad arguments leave an existing rows file alone; a scene file
    name that is not UTF-8 survives the CSV rows file and the HTML report."""
    from ratmotion.errors import InvalidInputError
    from ratmotion.planning.batch.row_log import read_rows, rows_task

    scene = write(tmp_path / "a.toml", HEAD + SQUARE + WALL + THROUGH)
    rows = tmp_path / "r.csv"
    run_batch([scene], pool=pool, rows_file=rows)
    assert rows_task(rows) == "check" and len(read_rows(rows)) == 1
    before = rows.read_bytes()
    with pytest.raises(InvalidInputError, match="holds the rows of a check batch, not of sweep"):
        run_batch([scene], "sweep", pool=pool, rows_file=rows, resume=True)
    with pytest.raises(InvalidInputError, match="jobs: must be >= 1"):
        run_batch([scene], jobs=0, rows_file=rows)
    assert rows.read_bytes() == before
    odd = os.fsdecode(os.fsencode(str(tmp_path)) + b"/caf\xe9.toml")  # not UTF-8
    Path(odd).write_text(HEAD + SQUARE + WALL + LINE)
    res = run_batch([odd, scene], pool=pool, rows_file=tmp_path / "odd.csv",
                    render=batch_picture)
    back = read_rows(tmp_path / "odd.csv")
    assert [r["path"] for r in back] == sorted([odd, scene]) and back[0]["verdict"] == "collision"
    report.write_report(tmp_path / "odd.html", res.rows, res.pictures, task="check")
    page = (tmp_path / "odd.html").read_text(encoding="utf-8")
    assert page.count("<tbody") == 2 and "caf&#56553;.toml" in page


def test_resumed_report_out_folders_and_later_batches(tmp_path, capsys):
    """With --out alone, a resumed batch's HTML report has every thumbnail (the resumed row's
    read back from DIR/<scene>/picture.png); a row without a motion leaves no motion.json of
    an earlier run behind; the batch's own outputs are not scenes of a later batch of the
    same folder."""
    from ratmotion.planning import load_scene
    from ratmotion.planning.batch.row_log import RowLog

    site = tmp_path / "site"
    a = write(site / "a.toml", HEAD + SQUARE + WALL + LINE)
    b = write(site / "b.toml", HEAD + SQUARE + WALL + THROUGH)
    out, page = site / "out", site / "r.html"
    # the state an interrupted run leaves: a's row in the rows file, its files under --out
    log = RowLog(site / "r.rows.jsonl", task="check")
    log.append(scene_row("check", a))
    log.close()
    (out / "a").mkdir(parents=True)
    marker = batch_picture(load_scene(a), None, "a (resumed)")
    (out / "a" / "picture.png").write_bytes(marker)
    (out / "b").mkdir()
    (out / "b" / "motion.json").write_text("{}")  # a stale file of an earlier run
    assert cli.main(["batch", a, b, "--jobs", "1", "--out", str(out), "--report", str(page),
                     "--resume"]) == 1
    text = page.read_text()
    assert text.count('src="data:image/png') == 2
    assert base64.b64encode(marker).decode("ascii") in text  # a's, read back from --out
    assert not (out / "b" / "motion.json").exists() and "b/motion.json" not in text
    assert (out / "b" / "picture.png").is_file() and (out / "b" / "result.json").is_file()
    capsys.readouterr()
    assert sorted(discover([str(site)])) == [a, b]  # report, rows and result files left out


def test_rows_file_values_survive_both_formats(tmp_path):
    """Every field's value comes back from JSON Lines and CSV as written (types included)."""
    from ratmotion.planning.batch.row_log import RowLog, read_rows

    rows = [dict(zip(FIELDS, ("a.toml", "a", "collision", 0.25, 0.3125, 2, None, None, None,
                              None, None, 4, "m.json", 1.5e-3, "a.toml: x, \"y\"; z", "free"))),
            dict(zip(FIELDS, ("b.toml", None, "ok", None, None, None, 1.0, 2.0, 0.5, "area",
                              float("nan"), None, None, 0.1, None, None)))]
    for suffix in (".jsonl", ".csv"):
        log = RowLog(tmp_path / f"r{suffix}")
        for r in rows:
            log.append(r)
        log.close()
        back = read_rows(tmp_path / f"r{suffix}")
        want = [dict(r, clearance=None) if r["path"] == "b.toml" else r for r in rows]
        assert back == want, suffix
        assert [type(v) for v in back[0].values()] == [type(v) for v in want[0].values()]


def test_a_picture_that_fails_is_recorded_not_swallowed(tmp_path, pool):
    from ratmotion.planning.batch.rows import PICTURE_NOTE

    scene = write(tmp_path / "hit.toml", HEAD + SQUARE + WALL + THROUGH)
    res = run_batch([scene], pool=pool, render=batch_tasks.failing_render)
    (row,) = res.rows
    assert row[PICTURE_NOTE] == f"{scene}: picture not drawn (RuntimeError: no canvas)"
    assert res.pictures == {} and strip([row]) == strip([dict(scene_row("check", scene),
                                                              **{PICTURE_NOTE: row[PICTURE_NOTE]})])
    assert row["verdict"] == "collision"


def test_pool_interrupted_by_its_callback_stays_usable(tmp_path):
    # an exception in on_result (like a KeyboardInterrupt) stops the workers holding jobs:
    # no late result of the abandoned run reaches the next one
    scenes = [write(tmp_path / f"{k}.toml", HEAD + SQUARE + (WALL + LINE if k % 2 else THROUGH))
              for k in range(6)]

    def stop(i, outcome):
        raise KeyboardInterrupt

    with batch.local_pool(1, "check") as one:
        with pytest.raises(KeyboardInterrupt):
            one.run([("path", "check", p, None) for p in scenes], None, stop)
        outcomes = one.run([("path", "check", p, None) for p in reversed(scenes)])
    assert [o[0] for o in outcomes] == ["ok"] * 6
    assert strip(o[1][0] for o in outcomes) == strip(scene_row("check", p)
                                                    for p in reversed(scenes))


def test_worker_output_stays_out_of_the_pools_output(tmp_path):
    loud = write(tmp_path / "loud.toml", HEAD + SQUARE + WALL + LINE)
    code = ("import sys; sys.path.insert(0, sys.argv[1]); import batch_tasks; "
            "batch_tasks.loud_main(sys.argv[2])")
    done = subprocess.run([sys.executable, "-c", code, str(Path(__file__).parent), loud],
                          capture_output=True, cwd=tmp_path)
    assert done.returncode == 0, done.stderr
    assert done.stdout.decode().split() == ["ok", "free"]
    assert batch_tasks.LOUD not in done.stdout + done.stderr


def _session(sid: int) -> dict[int, int]:
    """Processes of the session ``sid`` (Linux /proc): pid -> parent pid."""
    out = {}
    for entry in os.listdir("/proc"):
        if not entry.isdigit():
            continue
        try:
            with open(f"/proc/{entry}/stat") as fh:
                fields = fh.read().rsplit(")", 1)[1].split()
        except OSError:
            continue
        if int(fields[3]) == sid and fields[0] != "Z":
            out[int(entry)] = int(fields[1])
    return out


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc")
@pytest.mark.parametrize("how", ["sigint", "sigint-group", "sigkill"])
def test_interrupted_command_leaves_no_process(tmp_path, how):
    """``ratmotion batch`` on scenes that never end (plans without a path and a time limit of
    days): Ctrl-C (SIGINT to the command, or to its process group as a terminal sends it)
    stops it with code 130, and then no process of it is left; nor after a SIGKILL."""
    closed = (HEAD + SQUARE
              + "[[obstacles]]\npolygon = [[4.5, -4.0], [5.5, -4.0], [5.5, 4.0], [4.5, 4.0]]\n"
              + "[workspace]\nbounds = [[-2.0, -4.0], [12.0, 4.0]]\n"
              + "[plan]\nstart = [0.0, 0.0, 0.0]\ngoal = [9.0, 0.0, 0.0]\ntime_limit = 1e5\n")
    scenes = [write(tmp_path / f"{k}.toml", closed) for k in "abc"]
    # SIGINT at its default in the command (a shell's background job, as under nohup or CI
    # scripts, inherits it ignored, and Python then installs no KeyboardInterrupt handler)
    proc = subprocess.Popen([sys.executable, "-m", "ratmotion.cli", "batch", "--task", "plan",
                             "--jobs", "2", *scenes], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, start_new_session=True,
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    try:
        give_up = time.monotonic() + 300  # only against a hang: nothing here is timed
        while len([p for p, parent in _session(proc.pid).items()
                   if parent not in (proc.pid, 1) and p != proc.pid]) < 2:
            assert proc.poll() is None and time.monotonic() < give_up, proc.stderr.read()
            time.sleep(0.05)
        seen = set(_session(proc.pid))
        assert len(seen) >= 4  # the command, its fork server and two workers (at least)
        if how == "sigkill":
            proc.kill()
        else:
            (os.killpg if how == "sigint-group" else os.kill)(proc.pid, signal.SIGINT)
        out, err = proc.communicate(timeout=300)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    if how == "sigkill":
        assert proc.returncode == -signal.SIGKILL
    else:
        assert proc.returncode == 130, err
        assert err.decode().strip().splitlines()[-1] == "ratmotion batch: interrupted"
        assert "Traceback" not in err.decode() and out == b""
    give_up = time.monotonic() + 300
    while _session(proc.pid):  # the fork server ends once the command has ended
        assert time.monotonic() < give_up, _session(proc.pid)
        time.sleep(0.05)


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc")
def test_ctrl_c_keeps_finished_rows_and_resume_finishes(tmp_path):
    """A real Ctrl-C to ``ratmotion batch --report``: the finished row is printed, kept in the
    rows file and in the report, and the command says where; ``--resume`` then runs only the
    scene without a row, and the finished row keeps its own values."""
    plan = ("[workspace]\nbounds = [[-2.0, -4.0], [12.0, 4.0]]\n"
            "[plan]\nstart = [0.0, 0.0, 0.0]\ngoal = [9.0, 0.0, 0.0]\ntime_limit = 1e5\n")
    gap = WALL.replace("2.0]", "1.0]")  # a 3-wide gap above the wall: quick to plan
    closed = "[[obstacles]]\npolygon = [[4.5, -4.0], [5.5, -4.0], [5.5, 4.0], [4.5, 4.0]]\n"
    quick = write(tmp_path / "a_quick.toml", HEAD + SQUARE + gap + plan)
    never = write(tmp_path / "b_never.toml", HEAD + SQUARE + closed + plan)  # no path, no end
    report_path, rows_path = tmp_path / "r.json", tmp_path / "r.rows.jsonl"
    command = [sys.executable, "-m", "ratmotion.cli", "batch", "--task", "plan", "--jobs", "1",
               "--report", str(report_path), quick, never]
    proc = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            start_new_session=True,
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    try:
        give_up = time.monotonic() + 300  # only against a hang: nothing here is timed
        while not (rows_path.exists() and rows_path.read_text().count("\n") >= 2):  # task, row
            assert proc.poll() is None and time.monotonic() < give_up, proc.stderr.read()
            time.sleep(0.05)
        os.kill(proc.pid, signal.SIGINT)
        out, err = proc.communicate(timeout=300)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    err = err.decode()
    assert proc.returncode == 130 and "Traceback" not in err, err
    assert err.strip().splitlines()[-2:] == [
        f"ratmotion batch: 1 of 2 scenes finished; the report of those is {report_path}; "
        f"their rows are in {rows_path} (go on with --resume)", "ratmotion batch: interrupted"]
    assert out.decode().startswith(f"{quick}: free")
    head, *lines = rows_path.read_text().splitlines()
    assert json.loads(head) == {"format": "ratmotion-rows/1", "task": "plan"}
    (first,) = [json.loads(line) for line in lines]
    assert first["path"] == quick and first["verdict"] == "free"
    assert json.loads(report_path.read_text())["rows"] == [first]
    # the user opens the way in the second scene and goes on: only that scene runs
    write(tmp_path / "b_never.toml", HEAD + SQUARE + gap + plan)
    done = subprocess.run(command + ["--resume"], capture_output=True, timeout=300)
    assert done.returncode == 0, done.stderr
    rows = json.loads(report_path.read_text())["rows"]
    assert [r["path"] for r in rows] == [quick, never] and rows[0] == first
    assert [r["verdict"] for r in rows] == ["free", "free"]
    assert [json.loads(line) for line in rows_path.read_text().splitlines()[1:]] == rows
    assert "[2/2]" in done.stderr.decode() and "[1/2]" not in done.stderr.decode()


# --------------------------------------------------------------------------------------------
# shipping and Dask


def scenes_with_files(tmp_path: Path) -> list[str]:
    from ratmotion.motions.interpolate import interpolate_poses
    from ratmotion.motions.motion_json import write_motion

    d = tmp_path / "site"
    motion = interpolate_poses(np.array([[0.0, 0, 0], [3, 0, 0]])).motion
    (d / "motions").mkdir(parents=True)
    write_motion(motion, d / "motions" / "line.json")
    s1 = write(d / "scenes" / "shared.toml",
               HEAD + SQUARE + WALL + '[motion]\nfile = "../motions/line.json"\n')
    s2 = write(d / "scenes" / "missing.toml",
               HEAD + SQUARE + '[motion]\nfile = "nowhere/x.json"\n')
    # spatial: a unit cube driven through a mesh box 0.5 wide at x = 5 (a collision) and a
    # mesh body driven along a line that stays 1.5 below it (free)
    import trimesh

    (d / "meshes").mkdir()
    trimesh.creation.box(extents=(0.5, 2.0, 2.0)).export(d / "meshes" / "wall.stl")
    trimesh.creation.box(extents=(1.0, 1.0, 1.0)).export(d / "meshes" / "cube.stl")
    spatial = (HEAD + 'space = "spatial"\n[body]\nmesh = "../meshes/cube.stl"\n'
               '[[obstacles]]\nmesh = "../meshes/wall.stl"\npose = [5.0, 0, 0, 0, 0, 0, 1]\n')
    s3 = write(d / "scenes" / "through.toml", spatial
               + "[motion]\nposes = [[0, 0, 0, 0, 0, 0, 1], [9, 0, 0, 0, 0, 0, 1]]\n")
    s4 = write(d / "scenes" / "below.toml", spatial
               + "[motion]\nposes = [[0, 0, -3, 0, 0, 0, 1], [9, 0, -3, 0, 0, 0, 1]]\n")
    return [s1, s2, s3, s4]


def test_shipment_needs_no_shared_disk(tmp_path):
    paths = scenes_with_files(tmp_path)
    before = [scene_row("check", s) for s in paths]
    assert [r["verdict"] for r in before] == ["free", "error", "collision", "free"]
    assert before[2]["obstacle"] == 0
    shipments = [batch.ship(s) for s in paths]
    assert {rel for rel, _ in shipments[0].entries} == {
        os.path.join("scenes", "shared.toml"), os.path.join("motions", "line.json")}
    assert {rel for rel, _ in shipments[2].entries} == {
        os.path.join("scenes", "through.toml"), os.path.join("meshes", "cube.stl"),
        os.path.join("meshes", "wall.stl")}
    shutil.move(str(tmp_path / "site"), str(tmp_path / "gone"))  # the worker has no disk
    after = [batch.run_shipped("check", s)[0] for s in shipments]
    assert strip(after) == strip(before)


def test_dask_cluster_gives_the_local_rows(tmp_path, pool):
    distributed = pytest.importorskip("distributed")
    paths = scenes_with_files(tmp_path) + some_bundled() + [
        str(MALFORMED / n) for n in ("motion_missing_file.toml", "motion_file_is_directory.toml",
                                     "spatial_garbage_mesh.toml", "directory.toml", "empty.toml",
                                     "motion_garbage_file.toml")]
    local = run_batch(paths, pool=pool)
    with distributed.LocalCluster(processes=True, threads_per_worker=1, n_workers=2,
                                  dashboard_address=None) as cluster:
        remote = run_batch(paths, scheduler=cluster.scheduler_address)
        with distributed.Client(cluster) as client:
            timed = run_batch(paths, scheduler=client, timeout=1e6)
    assert strip(remote.rows) == strip(local.rows) == strip(timed.rows)
    assert remote.exit_code == local.exit_code == 2
    assert {r["verdict"] for r in local.rows} >= {"free", "collision", "error"}


def test_progress_bar_on_a_terminal_and_lines_otherwise():
    class Terminal(io.StringIO):
        def isatty(self):
            return True

    row = {"verdict": "free"}
    term, plain = Terminal(), io.StringIO()
    for stream in (term, plain):
        progress = batch._Progress(["a.toml", "b.toml"], stream, True)
        progress(1, row)
        progress(0, row)
        progress.close()
    assert "2/2" in term.getvalue() and "scene" in term.getvalue()  # tqdm's bar
    assert plain.getvalue().splitlines() == ["[1/2] b.toml: free", "[2/2] a.toml: free"]


# --------------------------------------------------------------------------------------------
# reports


def test_reports_json_csv_html(tmp_path, pool):
    free = write(tmp_path / "free.toml", HEAD + SQUARE + WALL + LINE)
    hit = write(tmp_path / "hit.toml", HEAD + SQUARE + WALL + THROUGH + '[check]\nexpect = "free"\n')
    bad = write(tmp_path / "bad.toml", HEAD + "[body]\ncircle = { center = [0, 0], radius = -1 }\n")
    res = run_batch([free, hit, bad], render=batch_picture, pool=pool)
    assert set(res.pictures) == {free, hit}
    for png in res.pictures.values():
        assert png.startswith(b"\x89PNG\r\n\x1a\n")
    # JSON: a header (version, time, command, task, scene count), then the rows
    import datetime

    from ratmotion import __version__

    before = datetime.datetime.now(datetime.timezone.utc).replace(microsecond=0)
    report.write_report(tmp_path / "r.json", res.rows, task="check", command="ratmotion batch x")
    doc = json.loads((tmp_path / "r.json").read_text())
    assert list(doc) == ["format", "ratmotion", "created", "command", "task", "scenes", "rows"]
    assert doc["format"] == "ratmotion-batch-report/1"
    assert (doc["ratmotion"], doc["command"], doc["task"], doc["scenes"]) == (
        __version__, "ratmotion batch x", "check", 3)
    created = datetime.datetime.fromisoformat(doc["created"])
    assert before <= created <= datetime.datetime.now(datetime.timezone.utc)
    assert doc["rows"] == [{k: r[k] for k in FIELDS} for r in res.rows]
    # CSV: header and one line per row, numbers round-trip
    report.write_report(tmp_path / "r.csv", res.rows)
    lines = list(csv.DictReader(io.StringIO((tmp_path / "r.csv").read_text())))
    assert [tuple(x) for x in lines] == [FIELDS] * 3
    for line, row in zip(lines, res.rows):
        assert line["path"] == row["path"] and line["verdict"] == row["verdict"]
        for k in ("t_free", "t_hit", "seconds"):
            assert (line[k] == "") == (row[k] is None)
            if row[k] is not None:
                assert float(line[k]) == row[k]
    # HTML: self-contained, one row per scene, thumbnails inline
    report.write_report(tmp_path / "r.html", res.rows, res.pictures)
    page = (tmp_path / "r.html").read_text()
    assert page.count("<tbody") == 3  # one per scene (a wide picture adds a row of its own)
    assert not re.search(r'(src|href)="(?!data:)', page)
    images = re.findall(r'src="data:image/png;base64,([A-Za-z0-9+/=]+)"', page)
    assert sorted(base64.b64decode(i) for i in images) == sorted(res.pictures.values())
    assert "must be &gt; 0" in page and "mismatch" in page
    with pytest.raises(Exception, match="unknown report format"):
        report.write_report(tmp_path / "r.xml", res.rows)
    written = report.write_pictures(tmp_path / "pics", res.pictures)
    assert sorted(p.name for p in written) == sorted(
        report.picture_name(str(tmp_path / n), str(tmp_path)) for n in ("free.toml", "hit.toml"))
    assert all(re.fullmatch(r"(free|hit)\.toml-[0-9a-f]{8}\.png", p.name) for p in written)


def test_cli_report_and_render(tmp_path, capsys):
    free = write(tmp_path / "free.toml", HEAD + SQUARE + WALL + LINE + '[check]\nexpect = "free"\n')
    code = cli.main(["batch", free, "--jobs", "1", "--report", str(tmp_path / "r.html"),
                     "--render", str(tmp_path / "pics"), "--timeout", "1e6"])
    out, err = capsys.readouterr()
    assert code == 0 and f"{free}: free (expect free)" in out and "1 scene: 1 free" in out
    assert "[1/1]" in err  # plain progress lines when stderr is not a terminal
    name = report.picture_name(free, str(tmp_path))
    assert (tmp_path / "pics" / name).read_bytes().startswith(b"\x89PNG")
    page = (tmp_path / "r.html").read_text()
    assert "data:image/png;base64," in page and f'title="{name}"' in page
    assert cli.main(["batch", free, "--report", str(tmp_path / "r.txt")]) == 2
    assert "unknown report format" in capsys.readouterr().err


def test_cli_bad_options_one_line_each_before_any_scene_runs(tmp_path, capsys):
    free = write(tmp_path / "free.toml", HEAD + SQUARE + WALL + LINE)
    afile = write(tmp_path / "afile", "x")
    (tmp_path / "d.json").mkdir()
    cases = {  # option values -> the lines expected (in order), every one of them
        ("--jobs", "0", "--report", "x.txt", "--timeout", "-1"):
            ["--jobs: must be >= 1", "--timeout: must be a finite number > 0",
             "--report: 'x.txt': unknown report format"],
        ("--report", str(tmp_path / "d.json")):
            [f"--report: {tmp_path / 'd.json'} is a folder, not a file"],
        ("--report", str(tmp_path / "afile" / "r.json")):
            [f"--report: {tmp_path / 'afile' / 'r.json'}: {afile} is a file, not a folder"],
        ("--report", str(tmp_path / "nowhere" / "r.json")):  # no folder is made for it
            [f"--report: {tmp_path / 'nowhere' / 'r.json'}: folder {tmp_path / 'nowhere'} "
             "does not exist"],
        ("--report", "/proc/r.json"): ["--report: /proc/r.json: folder /proc is not writable"],
        ("--report", ""): ["--report: empty path"],
        ("--rows", "r.txt"): ["--rows: 'r.txt': unknown rows format (expected FILE.jsonl"],
        ("--rows", ""): ["--rows: empty path"],
        ("--resume",): ["--resume: needs the rows file to go on with"],
        ("--render", afile): [f"--render: {afile} is a file, not a folder"],
        ("--render", ""): ["--render: empty path"],
        ("--render", "/proc/pics"): ["--render: /proc/pics: folder /proc is not writable"],
        ("--out", str(tmp_path / "afile" / "sub")):
            [f"--out: {tmp_path / 'afile' / 'sub'}: {afile} is a file, not a folder"],
        ("--scheduler", "bogus"): ["--scheduler: bogus: invalid address"],
        ("--scheduler", " "): ["--scheduler: empty address"],
        ("",): ["PATH: '': empty path"],
    }
    for options, expected in cases.items():
        code = cli.main(["batch", free, *options])
        out, err = capsys.readouterr()
        lines = err.strip().splitlines()
        assert code == 2 and "Traceback" not in err and out == "", (options, err)
        assert len(lines) == (3 if options[0] == "--jobs" else 1), (options, lines)
        for want in expected:
            assert any(want in line for line in lines), (options, want, lines)
    assert not (tmp_path / "nowhere").exists()
    # the command's own suffix lists are the library's
    assert cmd_batch._REPORT_SUFFIXES == report.REPORT_FORMATS
    from ratmotion.planning.batch.row_log import ROW_FORMATS

    assert cmd_batch._ROWS_SUFFIXES == ROW_FORMATS


def test_cli_no_scenes_is_exit_2(tmp_path, capsys):
    (tmp_path / "empty").mkdir()
    (tmp_path / "empty" / "notes.txt").write_text("not a scene")
    code = cli.main(["batch", str(tmp_path / "empty")])
    out, err = capsys.readouterr()
    assert code == 2 and out == "" and err.strip().splitlines() == [
        f"PATH: no scene files under {tmp_path / 'empty'} (expected *.toml or *.json scene "
        "files)"]


def test_cli_write_failures_are_one_line(tmp_path, capsys, monkeypatch):
    free = write(tmp_path / "free.toml", HEAD + SQUARE + WALL + LINE)

    def refuse(*a, **k):
        raise PermissionError(13, "Permission denied", str(tmp_path / "r.json"))

    monkeypatch.setattr(report, "write_report", refuse)
    code = cli.main(["batch", free, "--jobs", "1", "--report", str(tmp_path / "r.json")])
    err = capsys.readouterr().err
    assert code == 2 and "Traceback" not in err
    assert err.strip().splitlines()[-1] == (f"--report: cannot write {tmp_path / 'r.json'} "
                                            "(Permission denied)")


def test_render_names_are_unique_per_row(tmp_path, capsys):
    # sub/x.toml and sub__x.toml must not both be drawn to sub__x.toml.png
    (tmp_path / "sub").mkdir()
    nested = write(tmp_path / "sub" / "x.toml", HEAD + SQUARE + WALL + LINE)
    flat = write(tmp_path / "sub__x.toml", HEAD + SQUARE + WALL + THROUGH)
    pics = tmp_path / "pics"
    code = cli.main(["batch", str(tmp_path / "sub" / "x.toml"), str(tmp_path / "sub__x.toml"),
                     "--jobs", "1", "--render", str(pics), "--report", str(tmp_path / "r.html"),
                     "--timeout", "1e6"])
    capsys.readouterr()
    assert code == 1  # the flat scene collides with the wall
    files = sorted(pics.iterdir())
    assert len(files) == 2, files
    names = {report.picture_name(p, str(tmp_path)) for p in (nested, flat)}
    assert {f.name for f in files} == names
    assert all(f.name.startswith("sub__x.toml-") for f in files)
    # the two rows' pictures differ (different motions and verdicts), and each file holds the
    # picture of its own row: the same bytes as the report's inline thumbnail with that title
    blobs = {f.name: f.read_bytes() for f in files}
    assert len(set(blobs.values())) == 2
    page = (tmp_path / "r.html").read_text()
    for name, png in blobs.items():
        m = re.search(r'title="' + re.escape(name) + r'"[^>]* src="data:image/png;base64,([A-Za-z0-9+/=]+)"', page)
        assert m and base64.b64decode(m.group(1)) == png
    # stable: the name depends on the row's own path, not on the other rows
    assert report.picture_name(nested, str(tmp_path)) == report.picture_name(nested, str(tmp_path))
    again = report.write_pictures(tmp_path / "one", {nested: blobs[report.picture_name(nested, str(tmp_path))],
                                                     str(tmp_path / "other.toml"): b"x"})
    assert report.picture_name(nested, str(tmp_path)) in {p.name for p in again}


# --------------------------------------------------------------------------------------------
# fuzzing the loader through the row function


BASE = {
    "format": "ratmotion-scene/1",
    "name": "fuzz",
    "workspace": {"bounds": [[-1.0, -1.0], [10.0, 2.0]]},
    "body": {"polygon": [[-0.5, -0.5], [0.5, -0.5], [0.5, 0.5], [-0.5, 0.5]]},
    "obstacles": [{"polygon": [[4.5, -2.0], [5.5, -2.0], [5.5, 2.0], [4.5, 2.0]]},
                  {"circle": {"center": [1.0, 1.6], "radius": 0.2}}],
    "motion": {"poses": [[0.0, 0.0, 0.0], [1.5, 0.2, 0.3], [3.0, 0.0, 0.0]], "scheme": "auto"},
    "check": {"tolerance": 1e-3},
}

values = st.recursive(
    st.none() | st.booleans() | st.integers(-10 ** 30, 10 ** 30)
    | st.floats(allow_nan=True, allow_infinity=True) | st.text(max_size=8),
    lambda inner: st.lists(inner, max_size=4) | st.dictionaries(st.text(max_size=6), inner,
                                                                max_size=3),
    max_leaves=8)


def _paths(doc, prefix=()):
    yield prefix
    if isinstance(doc, dict):
        for k, v in doc.items():
            yield from _paths(v, prefix + (k,))
    elif isinstance(doc, list):
        for i, v in enumerate(doc):
            yield from _paths(v, prefix + (i,))


ALL_PATHS = [p for p in _paths(BASE) if p]


def _replace(doc, path, value):
    if len(path) == 1:
        if value is None and isinstance(doc, dict):
            doc.pop(path[0])
        else:
            doc[path[0]] = value
        return
    _replace(doc[path[0]], path[1:], value)


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow,
                                                                HealthCheck.function_scoped_fixture])
@given(st.data())
def test_fuzz_loader_through_row(tmp_path, data):
    kind = data.draw(st.sampled_from(["field", "bytes", "cut"]))
    path = tmp_path / "fuzz.json"
    if kind == "field":
        doc = json.loads(json.dumps(BASE))
        for _ in range(data.draw(st.integers(1, 3))):
            where = data.draw(st.sampled_from(ALL_PATHS))
            try:
                _replace(doc, where, data.draw(values))
            except (KeyError, IndexError, TypeError):
                pass
        path.write_text(json.dumps(doc))
    elif kind == "bytes":
        path = tmp_path / "fuzz.toml"
        path.write_bytes(data.draw(st.binary(max_size=200)))
    else:  # a valid TOML text, cut and spliced with junk
        text = tomli_w.dumps(BASE)
        i = data.draw(st.integers(0, len(text)))
        junk = data.draw(st.text(max_size=10))
        path = tmp_path / "fuzz.toml"
        path.write_text(text[:i] + junk + text[i + data.draw(st.integers(0, 20)):])
    row = scene_row("check", path)
    assert set(row) == set(FIELDS) and row["path"] == str(path)
    assert row["verdict"] in VERDICTS["check"]
    if row["verdict"] == "error":
        assert row["error"].startswith(f"{path}:"), row
        assert "Traceback" not in row["error"] and "internal error" not in row["error"], row
    else:
        assert row["verdict"] in ("free", "collision", "undecided", "skipped"), row
