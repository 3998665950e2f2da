"""OMPL benchmark log files, as ``ompl_benchmark_statistics`` reads them into Planner Arena's
SQLite database.

The layout is that of ``ompl::tools::Benchmark::saveResultsToStream`` and the parser
``readBenchmarkLog`` (shipped in the ompl wheel as ``ompl/_benchmark_statistics.py``)::

    <library> version <version>
    Experiment <name>
    <k> experiment properties
    <name words> <TYPE> = <value>           (k lines)
    Running on <hostname>
    Starting at <date>
    <<<|
    <setup text>
    |>>>
    <<<|
    <cpu info>
    |>>>
    <seed> is the random seed
    <time limit> seconds per run
    <memory limit> MB per run
    <runs> runs per planner
    <total time> seconds spent to collect the data
    0 enum types
    <n> planners
    <planner name>                          (n blocks:)
    <c> common properties
    <name> = <value>                        (c lines)
    <p> properties for each run
    <name words> <TYPE>                     (p lines: the column's name, then its SQL type)
    <r> runs
    <v1>; <v2>; ...; <vp>;                  (r lines; an empty field, nan or inf is NULL)
    .

A run property is named in OMPL's convention: words then the SQL type, ``time REAL``,
``solved BOOLEAN``, ``certified free BOOLEAN``; the parser joins the words with ``_`` into
the ``runs`` table's column (``certified_free``).  Booleans are written ``0`` / ``1``.
"""

from __future__ import annotations

import math
import re
import socket
from collections.abc import Mapping, Sequence
from datetime import datetime, timezone
from pathlib import Path
from typing import Any

from ratmotion.errors import InvalidInputError

__all__ = ["SQL_TYPES", "property_key", "write_ompl_log", "ompl_log_text"]

#: The SQL types a property may declare (the parser passes the type to ``ALTER TABLE``).
SQL_TYPES = ("BOOLEAN", "INTEGER", "REAL", "TEXT", "ENUM")
_VARCHAR = re.compile(r"VARCHAR\(\d+\)")
_WORD = re.compile(r"[A-Za-z_][A-Za-z0-9_]*")


def _is_type(word: str) -> bool:
    return word in SQL_TYPES or bool(_VARCHAR.fullmatch(word))


def _infer_type(values: Sequence[Any]) -> str:
    for v in values:
        if v is None:
            continue
        if isinstance(v, bool):
            return "BOOLEAN"
        if isinstance(v, int):
            return "INTEGER"
        if isinstance(v, float):
            return "REAL"
        return "VARCHAR(512)"
    return "REAL"


def property_key(name: str, values: Sequence[Any] = ()) -> str:
    """The property line ``words TYPE`` of ``name``: kept when its last word is an SQL type
    (``"certified free BOOLEAN"``), else the type inferred from ``values`` (bool BOOLEAN, int
    INTEGER, float REAL, other VARCHAR(512); REAL when all are None) is appended.

    Raises
    ------
    InvalidInputError
        When a word is not an SQL identifier (the parser makes columns of them).
    """
    words = str(name).split()
    if not words:
        raise InvalidInputError("planners_runs: empty property name")
    if len(words) > 1 and _is_type(words[-1]):
        words, kind = words[:-1], words[-1]
    else:
        kind = _infer_type(values)
    for w in words:
        if not _WORD.fullmatch(w):
            raise InvalidInputError(f"planners_runs: property {name!r}: word {w!r} is not an "
                                    "identifier (letters, digits and _)")
    return " ".join([*words, kind])


def _value(v: Any, where: str) -> str:
    if v is None:
        return ""
    if isinstance(v, bool):
        return "1" if v else "0"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        return "nan" if math.isnan(v) else ("inf" if math.isinf(v) else repr(v))
    text = str(v)
    if "; " in text or "\n" in text or text != text.strip():
        raise InvalidInputError(f"{where}: {text!r} contains '; ', a newline or outer spaces "
                                "(the log's field separators)")
    return text


def _default_version() -> str:
    from importlib.metadata import PackageNotFoundError, version

    try:
        return f"ratmotion version {version('ratmotion')}"
    except PackageNotFoundError:
        return "ratmotion version 0.0.0"


def _one_line(text: str, what: str) -> str:
    text = str(text)
    if "\n" in text or not text.strip():
        raise InvalidInputError(f"{what}: must be one non-empty line, got {text!r}")
    return text.strip()


def ompl_log_text(experiment: str, planners_runs: Mapping[str, Sequence[Mapping[str, Any]]], *,
                  time_limit: float, memory_limit: float = 0.0, seed: int = 0,
                  total_time: float | None = None, hostname: str | None = None,
                  date: str | None = None, setup: str = "", cpuinfo: str = "",
                  version: str | None = None,
                  planner_settings: Mapping[str, Mapping[str, Any]] | None = None,
                  experiment_properties: Mapping[str, Any] | None = None) -> str:
    """The text of an OMPL benchmark log; see :func:`write_ompl_log`."""
    experiment = _one_line(experiment, "experiment")
    host = _one_line(hostname or socket.gethostname() or "localhost", "hostname").replace(" ", "_")
    date = _one_line(date or datetime.now(timezone.utc).strftime("%Y-%m-%d %H:%M:%S"), "date")
    version = _one_line(version or _default_version(), "version")
    if len(version.split()) < 3 or version.split()[1] != "version":
        raise InvalidInputError(f"version: expected '<library> version <number>', got {version!r}")
    for what, x in (("time_limit", time_limit), ("memory_limit", memory_limit)):
        if not (isinstance(x, (int, float)) and math.isfinite(x) and x >= 0):
            raise InvalidInputError(f"{what}: must be a finite number >= 0, got {x!r}")
    if not planners_runs:
        raise InvalidInputError("planners_runs: no planners")
    counts = {len(r) for r in planners_runs.values()}
    lines = [version, f"Experiment {experiment}"]
    props = dict(experiment_properties or {})
    lines.append(f"{len(props)} experiment properties")
    for k, v in props.items():
        lines.append(f"{property_key(k, [v])} = {_value(v, f'experiment_properties[{k!r}]')}")
    lines += [f"Running on {host}", f"Starting at {date}",
              "<<<|", *([setup.rstrip("\n")] if setup.strip() else []), "|>>>",
              "<<<|", *([cpuinfo.rstrip("\n")] if cpuinfo.strip() else []), "|>>>",
              f"{int(seed)} is the random seed", f"{float(time_limit)!r} seconds per run",
              f"{float(memory_limit)!r} MB per run",
              f"{counts.pop() if len(counts) == 1 else -1} runs per planner",
              f"{float(total_time if total_time is not None else 0.0)!r} seconds spent to collect the data",
              "0 enum types", f"{len(planners_runs)} planners"]
    for planner, runs in planners_runs.items():
        planner = _one_line(planner, "planners_runs key (planner name)")
        settings = dict((planner_settings or {}).get(planner, {}))
        lines += [planner, f"{len(settings)} common properties"]
        lines += [f"{k} = {_value(v, f'planner_settings[{planner!r}][{k!r}]')}" for k, v in settings.items()]
        names: list[str] = []
        for run in runs:
            names += [k for k in run if k not in names]
        keys = [property_key(k, [run.get(k) for run in runs]) for k in names]
        cols = [" ".join(k.split()[:-1]) for k in keys]
        if len(set(cols)) != len(cols):
            raise InvalidInputError(f"planners_runs[{planner!r}]: two properties give the same column")
        lines.append(f"{len(keys)} properties for each run")
        lines += keys
        lines.append(f"{len(runs)} runs")
        for i, run in enumerate(runs):
            lines.append("".join(f"{_value(run.get(k), f'planners_runs[{planner!r}][{i}][{k!r}]')}; "
                                 for k in names))
        lines.append(".")
    return "\n".join(lines) + "\n"


def write_ompl_log(path: str | Path, experiment: str,
                   planners_runs: Mapping[str, Sequence[Mapping[str, Any]]], **options: Any) -> Path:
    """Write an OMPL benchmark log that ``ompl_benchmark_statistics`` reads.

    Parameters
    ----------
    path : path-like
        The log file to write.
    experiment : str
        The experiment's name (one line).
    planners_runs : mapping of str to sequence of mapping
        Per planner name (``geometric_RRTConnect``, ...), its runs: each a mapping of
        property name to value.  A name is OMPL's ``words TYPE`` (``"time REAL"``,
        ``"certified free BOOLEAN"``) or plain words whose type is inferred from the values;
        a value of None (or a missing key) is NULL, as are nan and inf.
    **options
        ``time_limit`` (required, seconds per run), ``memory_limit`` (MB), ``seed``,
        ``total_time``, ``hostname``, ``date``, ``setup``, ``cpuinfo``, ``version``
        (``"<library> version <number>"``, default ratmotion's), ``planner_settings`` (per planner a mapping of
        common properties) and ``experiment_properties``.

    Returns
    -------
    Path
        ``path``.

    Raises
    ------
    InvalidInputError
        Naming the argument and reason.
    """
    if "time_limit" not in options:
        raise InvalidInputError("time_limit: required (seconds per run)")
    text = ompl_log_text(experiment, planners_runs, **options)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(text, encoding="utf-8")
    return path
