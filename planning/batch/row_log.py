"""The rows file of a batch: every row on disk as soon as its scene finishes.

A :class:`RowLog` appends each finished row to a file, JSON Lines (``*.jsonl``: a first line
``{"format": "ratmotion-rows/1", "task": TASK}``, then one JSON object per row with the fields
of :data:`~ratmotion.planning.batch.rows.FIELDS`) or CSV (``*.csv``: a first line
``# ratmotion-rows/1 task=TASK``, a header of the fields, then one line per row), and flushes
it, so that an interrupted or failed batch leaves every finished row on disk.  The task line
lets a resumed batch refuse the rows of another task.  File names that are not UTF-8 (Linux
paths are bytes) are kept by the ``surrogateescape`` rule.  When the batch ends, the
file is rewritten with its rows sorted by path, so that a batch interrupted and resumed
leaves the same file as one run in one go (the ``seconds`` aside).  With ``resume``, the rows
already in the file are read first (:attr:`RowLog.done`): their scenes are not run again.

Values are those of the JSON report (non-finite numbers as null); a CSV file gives back the
same values: empty cells are None, and the numeric fields are read as numbers
(:data:`NUMERIC`).  A last line cut short (the process killed while writing it) is dropped
when the file is read, so that its scene runs again.
"""

from __future__ import annotations

import contextlib
import csv
import io
import json
import math
import os
from collections.abc import Iterable, Mapping
from pathlib import Path

from ratmotion.errors import InvalidInputError
from ratmotion.planning.batch.rows import FIELDS

__all__ = ["ROW_FORMATS", "ROWS_FORMAT", "NUMERIC", "RowLog", "read_rows", "rows_task",
           "rows_format_problem"]

#: The ``format`` of a rows file (its first line).
ROWS_FORMAT = "ratmotion-rows/1"

#: Suffixes of rows files.
ROW_FORMATS = (".jsonl", ".csv")
#: Fields read back from CSV as numbers (``keyframes`` and ``obstacle`` as integers).
NUMERIC = {"t_free": float, "t_hit": float, "lower": float, "upper": float, "gap": float,
           "clearance": float, "seconds": float, "keyframes": int, "obstacle": int}


def rows_format_problem(path: str | os.PathLike, name: str = "rows") -> str | None:
    """The line refusing a rows file name by its suffix (None: it is one)."""
    if Path(path).suffix.lower() in ROW_FORMATS:
        return None
    return (f"{name}: {os.fspath(path)!r}: unknown rows format (expected FILE.jsonl or "
            "FILE.csv)")


def _clean(value: object) -> object:
    return None if isinstance(value, float) and not math.isfinite(value) else value


def _record(row: Mapping) -> dict:
    return {k: _clean(row.get(k)) for k in FIELDS}


def _csv_value(key: str, text: str) -> object:
    if text == "":
        return None
    kind = NUMERIC.get(key)
    if kind is None:
        return text
    try:
        return kind(text)
    except ValueError:
        return float(text) if kind is int else text


def _read_text(path: str | os.PathLike) -> str:
    problem = rows_format_problem(path)
    if problem:
        raise InvalidInputError(problem)
    try:
        return Path(path).read_text(encoding="utf-8", errors="surrogateescape")
    except OSError as error:
        raise InvalidInputError(f"rows: cannot read {os.fspath(path)} ({error})") from None


def _task_line(text: str, csv_format: bool) -> tuple[str | None, str]:
    """``(task named by the file's first line or None, the text after that line)``."""
    first, _, rest = text.partition("\n")
    if csv_format:
        head = first.strip()
        if head.startswith(f"# {ROWS_FORMAT} task="):
            return head.rsplit("=", 1)[1], rest
        return None, text
    try:
        doc = json.loads(first)
    except ValueError:
        return None, text
    if isinstance(doc, dict) and doc.get("format") == ROWS_FORMAT:
        return (doc.get("task") if isinstance(doc.get("task"), str) else None), rest
    return None, text


def rows_task(path: str | os.PathLike) -> str | None:
    """The task a rows file was written for (its first line), or None (an empty file, or one
    without the line)."""
    return _task_line(_read_text(path), Path(path).suffix.lower() == ".csv")[0]


def read_rows(path: str | os.PathLike) -> list[dict]:
    """The rows of a rows file (JSON Lines or CSV, by suffix), in file order; a line that
    does not parse (a last line cut short) is dropped.

    Raises
    ------
    InvalidInputError
        The file's suffix is neither ``.jsonl`` nor ``.csv``, it cannot be read, or a CSV
        file's header is not the batch's fields.
    """
    csv_format = Path(path).suffix.lower() == ".csv"
    _, text = _task_line(_read_text(path), csv_format)
    rows: list[dict] = []
    if not csv_format:
        for line in text.splitlines():
            try:
                doc = json.loads(line)
            except ValueError:
                continue
            if isinstance(doc, dict) and isinstance(doc.get("path"), str):
                rows.append({k: doc.get(k) for k in FIELDS})
        return rows
    if not text.strip():
        return rows
    complete = text.endswith("\n")
    reader = csv.reader(io.StringIO(text))
    header = next(reader, None)
    if header != list(FIELDS):
        raise InvalidInputError(f"rows: {os.fspath(path)}: the CSV header is not the batch's "
                                f"fields ({', '.join(FIELDS)})")
    lines = list(reader)
    if lines and not complete:
        lines.pop()  # cut short while it was written
    for cells in lines:
        if len(cells) == len(FIELDS) and cells[0]:
            rows.append({k: _csv_value(k, v) for k, v in zip(FIELDS, cells)})
    return rows


def _encode(rows: Iterable[Mapping], csv_format: bool, header: str | None) -> str:
    """Rows as the file's text; with ``header`` (the task) the file's first lines before."""
    if not csv_format:
        head = "" if header is None else json.dumps({"format": ROWS_FORMAT, "task": header}) + "\n"
        return head + "".join(json.dumps(_record(r)) + "\n" for r in rows)
    buf = io.StringIO()
    writer = csv.writer(buf, lineterminator="\n")
    if header is not None:
        buf.write(f"# {ROWS_FORMAT} task={header}\n")
        writer.writerow(FIELDS)
    for r in rows:
        writer.writerow(["" if v is None else v for v in _record(r).values()])
    return buf.getvalue()


class RowLog:
    """A rows file that a batch appends to as its scenes finish.

    Parameters
    ----------
    path : str or PathLike
        ``FILE.jsonl`` or ``FILE.csv``; its folder must exist.
    task : {"check", "sweep", "plan"}
        The batch's task, written on the file's first line.
    resume : bool
        Keep the rows already in the file (:attr:`done`, by path) and append after them;
        otherwise the file starts empty.  A missing file resumes nothing.  The kept rows are
        written again to a temporary file that replaces the old one (a line cut short is
        gone, and an interruption meanwhile leaves the old file whole).

    Raises
    ------
    InvalidInputError
        A bad suffix, a file that cannot be read or written, or (resuming) a file written
        for another task (the line names ``rows``).
    """

    def __init__(self, path: str | os.PathLike, *, task: str = "check",
                 resume: bool = False) -> None:
        problem = rows_format_problem(path)
        if problem:
            raise InvalidInputError(problem)
        self.path = Path(path)
        self.task = task
        self.csv = self.path.suffix.lower() == ".csv"
        old: list[dict] = []
        if resume and self.path.exists():
            had = rows_task(self.path)
            if had is not None and had != task:
                raise InvalidInputError(f"rows: {self.path} holds the rows of a {had} batch, "
                                        f"not of {task} (resume the same task, or start afresh)")
            old = read_rows(self.path)
        #: Rows read from the file when resuming, by path (the last row of a path wins).
        self.done: dict[str, dict] = {r["path"]: r for r in old}
        self.count = len(self.done)
        self._replace(self.done.values())
        try:
            self._file = open(self.path, "a", encoding="utf-8", errors="surrogateescape",
                              newline="")
        except OSError as error:
            raise InvalidInputError(f"rows: cannot write {self.path} "
                                    f"({error.strerror or error})") from None

    def _replace(self, rows: Iterable[Mapping]) -> None:
        """Write the whole file (task line, ``rows``) to a temporary file beside it and move
        that over it."""
        tmp = self.path.with_name(self.path.name + ".tmp")
        try:
            tmp.write_text(_encode(rows, self.csv, header=self.task), encoding="utf-8",
                           errors="surrogateescape", newline="")
            os.replace(tmp, self.path)
        except OSError as error:
            with contextlib.suppress(OSError):
                tmp.unlink()
            raise InvalidInputError(f"rows: cannot write {self.path} "
                                    f"({error.strerror or error})") from None

    def append(self, row: Mapping) -> None:
        """Write one finished row and flush it."""
        self._file.write(_encode([row], self.csv, header=None))
        self._file.flush()
        self.count += 1

    def finish(self, rows: Iterable[Mapping]) -> None:
        """Rewrite the file with ``rows`` sorted by path, after those kept from earlier runs
        whose paths are not among them, and close it."""
        rows = list(rows)
        given = {r["path"] for r in rows}
        kept = [r for p, r in self.done.items() if p not in given]
        self.close()
        self._replace(sorted([*kept, *rows], key=lambda r: r["path"]))

    def close(self) -> None:
        """Close the file (the rows written so far stay)."""
        if not self._file.closed:
            self._file.close()
