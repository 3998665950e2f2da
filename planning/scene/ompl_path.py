"""OMPL's path text: what ``PathGeometric.printAsMatrix`` writes, read and written.

``printAsMatrix`` writes one state per line, its values separated by single spaces with a
trailing space, then one empty line; the values come in the state space's own order:

* SE(2): ``x y yaw``;
* SE(3): ``x y z qx qy qz qw`` (the quaternion scalar last).

It prints with ``std::cout``'s default precision, six significant digits, so a printed path
is the path *as written*, not the one in memory (a quaternion printed that way is unit only to
about 1e-6).  :func:`format_ompl_path` writes the same layout, with ``precision=6`` the same
text byte for byte, and by default with every value's shortest exact representation (a path
written so reads back to the same floats).

:func:`parse_ompl_path` / :func:`read_ompl_path` accept that text (and blank lines anywhere,
``#`` comments, any whitespace between values) and refuse anything else with one
``FILE:LINE: field: reason`` problem per bad value: a wrong number of values, a value that is
not a finite number, a coordinate beyond :data:`~ratmotion.planning.scene.types.COORD_LIMIT`,
a quaternion whose norm is not 1 within :data:`QUATERNION_PRINT_TOL` (quaternions within it
are normalized), fewer than two states.  Nothing here imports OMPL.
"""

from __future__ import annotations

import math
import os
from pathlib import Path
from typing import Sequence

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ratmotion.errors import InvalidInputError
from ratmotion.planning.scene.types import COORD_LIMIT, MAX_FILE_BYTES

__all__ = [
    "FIELDS",
    "QUATERNION_PRINT_TOL",
    "MAX_PROBLEMS",
    "parse_ompl_path",
    "read_ompl_path",
    "format_ompl_path",
    "write_ompl_path",
]

#: The value names of a state line, by space.
FIELDS: dict[str, tuple[str, ...]] = {
    "planar": ("x", "y", "yaw"),
    "spatial": ("x", "y", "z", "qx", "qy", "qz", "qw"),
}
#: Largest deviation of a quaternion's norm from 1 that is accepted (and normalized): six
#: printed digits leave up to about 1e-6.
QUATERNION_PRINT_TOL = 1e-5
#: Problems reported at most (then one line says how many more there were).
MAX_PROBLEMS = 20

_BY_COUNT = {len(v): k for k, v in FIELDS.items()}


def parse_ompl_path(text: str, *, name: str = "path", space: str | None = None) -> NDArray:
    """The states (k, 3) or (k, 7) of an OMPL path text (see the module docstring).

    Parameters
    ----------
    text : str
        The text, as ``printAsMatrix`` writes it.
    name : str
        What messages call the text (the file name).
    space : {"planar", "spatial"}, optional
        The expected state space; by default the first state line decides (3 values planar,
        7 spatial).

    Returns
    -------
    (k, 3) or (k, 7) float
        Read-only; quaternions normalized.

    Raises
    ------
    InvalidInputError
        One problem per bad line or value, ``NAME:LINE: field: reason``.
    """
    if space is not None and space not in FIELDS:
        raise InvalidInputError(f"space: expected 'planar' or 'spatial', got {space!r}")
    problems: list[str] = []
    rows: list[list[float]] = []
    fields = FIELDS[space] if space is not None else None
    for number, raw in enumerate(text.splitlines(), start=1):
        line = raw.split("#", 1)[0].strip()
        if not line:
            continue
        words = line.split()
        if fields is None:
            kind = _BY_COUNT.get(len(words))
            if kind is None:
                problems.append(f"{name}:{number}: expected 3 values (x y yaw) or 7 values "
                                f"(x y z qx qy qz qw) per state, got {len(words)}")
                continue
            fields = FIELDS[kind]
        if len(words) != len(fields):
            what = "planar" if len(fields) == 3 else "spatial"
            problems.append(f"{name}:{number}: expected {len(fields)} values "
                            f"({' '.join(fields)}) for a {what} path, got {len(words)}")
            continue
        row, ok = [], True
        for field, word in zip(fields, words):
            try:
                v = float(word)
            except ValueError:
                problems.append(f"{name}:{number}: {field}: not a number ({word!r})")
                ok = False
                continue
            if not math.isfinite(v):
                problems.append(f"{name}:{number}: {field}: not finite ({word})")
                ok = False
            elif abs(v) > COORD_LIMIT:
                problems.append(f"{name}:{number}: {field}: {word} is beyond the limit "
                                f"{COORD_LIMIT:g}")
                ok = False
            row.append(v)
        if ok and len(fields) == 7:
            q = np.array(row[3:])
            norm = float(np.linalg.norm(q))
            if not abs(norm - 1.0) <= QUATERNION_PRINT_TOL:
                problems.append(f"{name}:{number}: qx qy qz qw: quaternion norm {norm:.9g} is not "
                                f"1 (within {QUATERNION_PRINT_TOL:g})")
                ok = False
            else:
                row[3:] = list(q / norm)
        if ok:
            rows.append(row)
    if not problems and len(rows) < 2:
        problems.append(f"{name}: a path needs at least 2 states, got {len(rows)}")
    if problems:
        extra = len(problems) - MAX_PROBLEMS
        shown = problems[:MAX_PROBLEMS]
        if extra > 0:
            shown.append(f"{name}: ... and {extra} more problems")
        raise InvalidInputError(*shown)
    out = np.array(rows, dtype=float)
    out.setflags(write=False)
    return out


def read_ompl_path(path: str | os.PathLike, *, space: str | None = None) -> NDArray:
    """The states of an OMPL path file (:func:`parse_ompl_path`; messages name the file as
    given).

    Raises
    ------
    InvalidInputError
        A missing, unreadable, too large (over ``MAX_FILE_BYTES``) or non-UTF-8 file, or
        what :func:`parse_ompl_path` refuses.
    """
    name = os.fspath(path)
    p = Path(name)
    try:
        size = p.stat().st_size
    except OSError as exc:
        raise InvalidInputError(f"{name}: cannot read the path file ({exc.strerror or exc})") from None
    if not p.is_file():
        raise InvalidInputError(f"{name}: not a regular file")
    if size > MAX_FILE_BYTES:
        raise InvalidInputError(f"{name}: file of {size} bytes is larger than the limit "
                                f"{MAX_FILE_BYTES}")
    try:
        data = p.read_bytes()
    except OSError as exc:
        raise InvalidInputError(f"{name}: cannot read the path file ({exc.strerror or exc})") from None
    try:
        text = data.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        raise InvalidInputError(f"{name}: not UTF-8 text (byte {exc.start})") from None
    return parse_ompl_path(text, name=name, space=space)


def _format_value(v: float, precision: int | None) -> str:
    if precision is None:
        return repr(float(v))
    return f"{float(v):.{int(precision)}g}"


def format_ompl_path(states: ArrayLike | Sequence[Sequence[float]], *, precision: int | None = None) -> str:
    """The text ``printAsMatrix`` writes for ``states`` (k, 3) or (k, 7): one line per state,
    values joined by spaces with a trailing space, then an empty line.

    ``precision=None`` writes each value's shortest exact representation (the text reads back
    to the same floats); an integer writes that many significant digits as C++ streams do
    (``precision=6`` gives ``printAsMatrix``'s own text).
    """
    S = np.asarray(states, dtype=float)
    if S.ndim != 2 or S.shape[1] not in _BY_COUNT:
        raise InvalidInputError(f"states: expected shape (k, 3) or (k, 7), got {S.shape}")
    if precision is not None and not (isinstance(precision, int) and 1 <= precision <= 17):
        raise InvalidInputError(f"precision: expected an integer in [1, 17] or None, got {precision!r}")
    lines = ["".join(_format_value(v, precision) + " " for v in row) for row in S]
    return "\n".join(lines) + "\n\n"


def write_ompl_path(path: str | os.PathLike, states: ArrayLike, *, precision: int | None = None) -> None:
    """Write :func:`format_ompl_path` of ``states`` to ``path``."""
    Path(path).write_text(format_ompl_path(states, precision=precision), encoding="utf-8")
