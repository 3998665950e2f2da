"""OMPL benchmark logs (:mod:`ratmotion.planning.batch.ompl_log`) read by the ompl wheel's own
``ompl_benchmark_statistics`` into a Planner Arena SQLite database."""

from __future__ import annotations

import math
import sqlite3
import subprocess
import sys

import pytest

from ratmotion.errors import InvalidInputError, RatmotionError
from ratmotion.planning.batch.ompl_log import ompl_log_text, property_key, write_ompl_log

RUNS = {
    "geometric_RRTConnect_certified": [
        {"time REAL": 0.125, "solved BOOLEAN": True, "length REAL": 9.5,
         "certified free BOOLEAN": True, "seed INTEGER": 0},
        {"time REAL": 2.0, "solved BOOLEAN": False, "length REAL": None,
         "certified free BOOLEAN": None, "seed INTEGER": 1},
    ],
    "geometric_RRTstar_discrete": [
        {"time REAL": 0.5, "solved BOOLEAN": True, "length REAL": 8.25,
         "certified free BOOLEAN": False, "seed INTEGER": 0},
    ],
}


def _statistics(tmp_path, *logs):
    db = tmp_path / "bench.db"
    run = subprocess.run([sys.executable, "-m", "ompl.ompl_benchmark_statistics",
                          "-d", str(db), *map(str, logs)],
                         capture_output=True, text=True, check=False, timeout=300)
    assert run.returncode == 0, run.stderr
    return sqlite3.connect(db)


def test_wheel_statistics_reads_runs_and_extra_property(tmp_path):
    log = write_ompl_log(tmp_path / "exp.log", "thin-wall", RUNS, time_limit=2.0, seed=7,
                         total_time=2.625, hostname="testhost", date="2026-01-01 00:00:00",
                         setup="scene thin-wall\nplanar", cpuinfo="2 cores",
                         planner_settings={"geometric_RRTConnect_certified": {"range": 0.5}},
                         experiment_properties={"scene kind VARCHAR(16)": "planar"})
    con = _statistics(tmp_path, log)
    cols = {row[1]: row[2] for row in con.execute("PRAGMA table_info(runs)")}
    assert cols["certified_free"] == "BOOLEAN"
    assert cols["time"] == "REAL" and cols["solved"] == "BOOLEAN" and cols["seed"] == "INTEGER"
    rows = con.execute(
        "SELECT p.name, r.time, r.solved, r.length, r.certified_free, r.seed FROM runs r "
        "JOIN plannerConfigs p ON p.id = r.plannerid ORDER BY r.id").fetchall()
    expected = [(name, r["time REAL"], int(r["solved BOOLEAN"]), r["length REAL"],
                 None if r["certified free BOOLEAN"] is None else int(r["certified free BOOLEAN"]),
                 r["seed INTEGER"])
                for name, runs in RUNS.items() for r in runs]
    assert rows == expected
    exp = con.execute("SELECT name, timelimit, seed, runcount, hostname, setup, cpuinfo, "
                      "totaltime, scenekind, version FROM experiments").fetchall()
    assert exp == [("thin-wall", 2.0, "7", -1, "testhost", "scene thin-wall\nplanar\n",
                    "2 cores\n", 2.625, "planar", exp[0][-1])]
    assert exp[0][-1].startswith("ratmotion ")
    settings = dict(con.execute("SELECT name, settings FROM plannerConfigs"))
    assert "range = 0.5" in settings["geometric_RRTConnect_certified"]
    # the views Planner Arena reads were computed: both planners, best first by solved rate
    best = con.execute("SELECT plannerid, avg_solved FROM bestPlannerConfigs").fetchall()
    assert sorted(round(a, 6) for _, a in best) == [0.5, 1.0]


def test_nan_and_inf_become_null_and_types_are_inferred(tmp_path):
    runs = {"geometric_RRT": [{"time": 1.5, "solved": True, "iterations": 10, "note": "ok"},
                              {"time": math.nan, "solved": False, "iterations": 3,
                               "note": "x"},
                              {"time": math.inf, "solved": False}]}
    log = write_ompl_log(tmp_path / "b.log", "infer", runs, time_limit=1.0)
    con = _statistics(tmp_path, log)
    cols = {row[1]: row[2] for row in con.execute("PRAGMA table_info(runs)")}
    assert (cols["time"], cols["solved"], cols["iterations"], cols["note"]) == \
        ("REAL", "BOOLEAN", "INTEGER", "VARCHAR(512)")
    assert con.execute("SELECT time, solved, iterations, note FROM runs ORDER BY id").fetchall() == \
        [(1.5, 1, 10, "ok"), (None, 0, 3, "x"), (None, 0, None, None)]
    assert con.execute("SELECT runcount FROM experiments").fetchone() == (3,)


def test_property_key():
    assert property_key("certified free BOOLEAN") == "certified free BOOLEAN"
    assert property_key("name VARCHAR(32)") == "name VARCHAR(32)"
    assert property_key("length", [None, 2.0]) == "length REAL"
    assert property_key("count", [3]) == "count INTEGER"
    assert property_key("free", [True]) == "free BOOLEAN"
    with pytest.raises(InvalidInputError, match="not an identifier"):
        property_key("bad-name REAL")


@pytest.mark.parametrize("kwargs, match", [
    ({"experiment": "a\nb"}, "experiment: must be one non-empty line"),
    ({"planners_runs": {}}, "planners_runs: no planners"),
    ({"planners_runs": {"p": [{"note": "a; b"}]}}, "contains '; '"),
    ({"time_limit": -1.0}, "time_limit: must be a finite number >= 0"),
    ({"version": "1.0"}, "version: expected '<library> version <number>'"),
    ({"planners_runs": {"p": [{"t REAL": 1.0, "t INTEGER": 2}]}}, "same column"),
])
def test_bad_arguments(kwargs, match):
    args = {"experiment": "e", "planners_runs": {"p": [{"time REAL": 1.0}]}, "time_limit": 1.0}
    args.update(kwargs)
    with pytest.raises(RatmotionError, match=match):
        ompl_log_text(args.pop("experiment"), args.pop("planners_runs"), **args)


def test_time_limit_required(tmp_path):
    with pytest.raises(InvalidInputError, match="time_limit: required"):
        write_ompl_log(tmp_path / "x.log", "e", {"p": []})
