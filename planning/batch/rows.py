"""Batch result rows built from library results.

A row is a plain dict with the fields of :data:`FIELDS` (see :mod:`ratmotion.planning.batch.runner`
for their meaning).  :func:`check_row`, :func:`sweep_row` and :func:`plan_row` fill a row from
:class:`~ratmotion.planning.tasks.results.SceneCheck`,
:class:`~ratmotion.planning.tasks.results.SceneSweep` and
:class:`~ratmotion.planning.planner.keyframes.PlanResult`; their values are those that ``ratmotion
check | sweep | plan --json`` print for the same scene (finite numbers as floats, None for
NaN and infinities).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING

from ratmotion.planning.tasks.results import finite_or_none

if TYPE_CHECKING:
    from ratmotion.planning.planner.keyframes import PlanResult
    from ratmotion.planning.tasks.results import SceneCheck, SceneSweep

__all__ = [
    "FIELDS",
    "MOTION_DOC",
    "PICTURE_NOTE",
    "RESULT_DOC",
    "TASKS",
    "VERDICTS",
    "NEEDS",
    "empty_row",
    "error_text",
    "check_row",
    "sweep_row",
    "plan_row",
]

#: Fields of a result row, in report order.
FIELDS = ("path", "name", "verdict", "t_free", "t_hit", "obstacle", "lower", "upper", "gap",
          "measure", "clearance", "keyframes", "motion", "seconds", "error", "expect")
#: Private row key: a plan row's motion JSON document (written under ``--out`` by the caller,
#: never reported).
MOTION_DOC = "_motion_doc"
#: Private row key: a plan row's ``result.json`` document (that of ``ratmotion plan``; written
#: under ``--out`` by the caller, never reported).
RESULT_DOC = "_result_doc"
#: Private row key: why the row's picture is missing or lacks its motion (printed by the
#: command as a warning, never reported).
PICTURE_NOTE = "_picture_note"
#: Tasks a batch can run (the single-scene command of the same name).
TASKS = ("check", "sweep", "plan")
#: Verdicts per task.
VERDICTS = {
    "check": ("free", "collision", "undecided", "timeout", "error", "skipped"),
    "sweep": ("ok", "undecided", "timeout", "error", "skipped"),
    "plan": ("free", "no_path", "budget", "timeout", "error", "skipped"),
}
#: The scene section each task needs (a scene without it is skipped).
NEEDS = {"check": "motion", "sweep": "motion", "plan": "plan"}


def empty_row(path: str) -> dict:
    """A row of ``path`` with every other field None."""
    row = dict.fromkeys(FIELDS)
    row["path"] = path
    return row


def error_text(lines: Sequence[object]) -> str:
    """Problem lines as one row ``error``: joined by ``"; "``, line breaks as spaces."""
    return "; ".join(str(line).replace("\n", " ") for line in lines)


def check_row(row: dict, check: SceneCheck) -> dict:
    """Fill ``row`` from a :class:`~ratmotion.planning.tasks.results.SceneCheck`: ``verdict``,
    ``t_free``, ``t_hit``, ``obstacle`` and, when free, ``clearance`` (the certified lower
    bound of the minimum distance)."""
    cert = check.certificate
    row.update(verdict=cert.verdict, t_free=finite_or_none(cert.t_free),
               t_hit=finite_or_none(cert.t_hit), obstacle=cert.obstacle,
               clearance=finite_or_none(cert.min_distance) if cert.verdict == "free" else None)
    return row


def sweep_row(row: dict, sweep: SceneSweep) -> dict:
    """Fill ``row`` from a :class:`~ratmotion.planning.tasks.results.SceneSweep`: ``verdict`` ok
    (converged) or undecided, ``lower``, ``upper``, ``gap``, ``measure``."""
    res = sweep.result
    row.update(verdict="ok" if sweep.exit_code == 0 else "undecided",
               lower=finite_or_none(res.lower), upper=finite_or_none(res.upper),
               gap=finite_or_none(res.gap), measure=sweep.measure)
    return row


def plan_row(row: dict, result: PlanResult) -> dict:
    """Fill ``row`` from a :class:`~ratmotion.planning.planner.keyframes.PlanResult`: ``verdict``,
    the first collision's ``t_hit`` and ``obstacle``, ``keyframes`` (their number),
    ``clearance`` (free) and the motion's JSON document under :data:`MOTION_DOC`."""
    from ratmotion.motions.motion_json import motion_to_json

    verdict = result.verdict
    row["verdict"] = verdict if verdict in VERDICTS["plan"] else (
        "free" if result.exit_code == 0 else "no_path")
    if result.collisions:
        t, obstacle = result.collisions[0]
        row.update(t_hit=finite_or_none(t), obstacle=obstacle)
    row["keyframes"] = len(result.keyframes)
    if row["verdict"] == "free":
        row["clearance"] = finite_or_none(result.min_distance)
    if result.motion is not None:
        row[MOTION_DOC] = motion_to_json(result.motion)
    row[RESULT_DOC] = result.as_dict(row["path"], row.get("name") or "")
    return row
