"""Trajectory export: a motion sampled into poses, written as CSV or as OMPL's path text.

* CSV (``*.csv``): a header ``t,x,y,yaw`` (planar) or ``t,x,y,z,qx,qy,qz,qw`` (spatial), then
  one row per sample, every value written in its shortest exact form (the file reads back to
  the same floats, :func:`read_trajectory_csv`).
* OMPL path text (``*.path``): the layout of ``PathGeometric.printAsMatrix``
  (:func:`ratmotion.planning.scene.ompl_path.format_ompl_path`, full precision), yaws in
  [-pi, pi) as OMPL's SE(2) bounds want them; ``ratmotion certify-path`` certifies the polyline
  of these states as OMPL interpolates it (it is not the rational motion itself, which
  ``ratmotion check`` certifies).

The samples are ``n`` poses at evenly spaced parameters over the motion's range, or, with a
``rate`` (samples per second, for a time-scaled motion, whose parameter is time in seconds),
poses every ``1 / rate`` seconds from the start, the end included (:func:`sample_poses`).  A
CSV export may open with ``#`` note lines (:func:`export_trajectory`'s ``note``: that these
are samples of the motion, and which certificate the motion itself carries); the reader skips
them.  Planar poses come from :func:`ratmotion.motions.planar.matrix_to_pose`, spatial ones
from :func:`ratmotion.motions.spatial.matrix_to_pose` (unit quaternions, ``qw >= 0``).
"""

from __future__ import annotations

import math
import os
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ratmotion.errors import InvalidInputError
from ratmotion.planning.scene.ompl_path import format_ompl_path

__all__ = ["EXPORT_SAMPLES", "EXPORT_SUFFIXES", "MAX_EXPORT_SAMPLES", "sample_times", "sample_poses", "trajectory_csv",
           "read_trajectory_csv", "export_trajectory"]

#: Samples of an exported trajectory (both ends included).
EXPORT_SAMPLES = 201
#: File suffixes :func:`export_trajectory` writes.
EXPORT_SUFFIXES = (".csv", ".path")

_HEADER = {3: ("t", "x", "y", "yaw"), 7: ("t", "x", "y", "z", "qx", "qy", "qz", "qw")}


#: Most samples an export writes (a rate that asks for more is refused).
MAX_EXPORT_SAMPLES = 10_000_000


def sample_times(t_range: tuple[float, float], n: int = EXPORT_SAMPLES,
                 rate: float | None = None) -> NDArray:
    """The sample times: ``n`` evenly spaced over ``t_range``, or with ``rate`` (> 0, samples
    per second) every ``1 / rate`` from the start plus the end."""
    a, b = float(t_range[0]), float(t_range[1])
    if rate is None:
        if not (isinstance(n, (int, np.integer)) and n >= 2):
            raise InvalidInputError(f"samples: expected an integer >= 2, got {n!r}")
        return np.linspace(a, b, int(n))
    if isinstance(rate, bool) or not isinstance(rate, (int, float, np.integer, np.floating)) \
            or not (math.isfinite(rate) and rate > 0):
        raise InvalidInputError(f"rate: expected a finite number > 0 (samples per second), got {rate!r}")
    steps = (b - a) * float(rate)
    if not steps < MAX_EXPORT_SAMPLES:
        raise InvalidInputError(f"rate: {rate!r} samples per second over {b - a:.6g} s is more "
                                f"than {MAX_EXPORT_SAMPLES} samples")
    t = a + np.arange(int(math.floor(steps)) + 1) / float(rate)
    t = t[t < b]
    return np.append(t, b)


def sample_poses(motion: Any, n: int = EXPORT_SAMPLES, rate: float | None = None
                 ) -> tuple[NDArray, NDArray]:
    """``(t, poses (len(t), 3) or (len(t), 7))``: the motion at :func:`sample_times` (yaws in
    (-pi, pi]; quaternions scalar last)."""
    t = sample_times(motion.t_range, n, rate)
    M = np.asarray(motion.matrices(t), dtype=float)
    if M.shape[-1] == 3:
        from ratmotion.motions.planar import matrix_to_pose
    else:
        from ratmotion.motions.spatial import matrix_to_pose
    return t, np.asarray(matrix_to_pose(M), dtype=float)


def trajectory_csv(t: NDArray, poses: NDArray, note: str | None = None) -> str:
    """CSV text of samples: ``note``'s lines as ``#`` comments, the header of the pose size,
    one row per sample."""
    P = np.asarray(poses, dtype=float)
    if P.ndim != 2 or P.shape[1] not in _HEADER or len(t) != len(P):
        raise InvalidInputError(f"poses: expected (n, 3) or (n, 7) with one time each, got {P.shape}")
    rows = [f"# {line}" for line in (note or "").splitlines()]
    rows.append(",".join(_HEADER[P.shape[1]]))
    rows += [",".join(repr(float(v)) for v in (ti, *p)) for ti, p in zip(t, P)]
    return "\n".join(rows) + "\n"


def read_trajectory_csv(path: str | os.PathLike) -> tuple[NDArray, NDArray]:
    """``(t, poses)`` of a CSV written by :func:`trajectory_csv`.

    Raises
    ------
    InvalidInputError
        An unreadable file, an unknown header, a row of the wrong length or a value that is not
        a finite number (``FILE:LINE: field: reason``).
    """
    name = os.fspath(path)
    try:
        lines = Path(name).read_text(encoding="utf-8").splitlines()
    except (OSError, UnicodeDecodeError) as exc:
        raise InvalidInputError(f"{name}: cannot read the trajectory ({exc})") from None
    skip = 0
    while skip < len(lines) and lines[skip].startswith("#"):
        skip += 1
    if skip == len(lines):
        raise InvalidInputError(f"{name}: empty file")
    header = tuple(lines[skip].strip().split(","))
    size = {v: k for k, v in _HEADER.items()}.get(header)
    if size is None:
        raise InvalidInputError(f"{name}:{skip + 1}: header: expected {','.join(_HEADER[3])} or "
                                f"{','.join(_HEADER[7])}")
    rows, problems = [], []
    for number, line in enumerate(lines[skip + 1:], start=skip + 2):
        if not line.strip():
            continue
        words = line.split(",")
        if len(words) != size + 1:
            problems.append(f"{name}:{number}: expected {size + 1} values, got {len(words)}")
            continue
        try:
            row = [float(w) for w in words]
        except ValueError:
            problems.append(f"{name}:{number}: not a number in {line.strip()!r}")
            continue
        bad = [f for f, v in zip(header, row) if not math.isfinite(v)]
        if bad:
            problems.append(f"{name}:{number}: {bad[0]}: not finite")
            continue
        rows.append(row)
    if problems:
        raise InvalidInputError(*problems)
    A = np.array(rows, dtype=float).reshape(-1, size + 1)
    return A[:, 0], A[:, 1:]


def export_trajectory(path: str | os.PathLike, motion: Any, n: int = EXPORT_SAMPLES,
                      name: str = "--export", *, rate: float | None = None,
                      note: str | None = None) -> tuple[NDArray, NDArray]:
    """Write samples of ``motion`` (:func:`sample_times`: ``n`` evenly spaced, or every
    ``1 / rate`` seconds) to ``path`` (``.csv`` or ``.path`` by suffix) and return them
    ``(t, poses)`` (as written: for ``.path`` the yaws wrapped into [-pi, pi)).  ``note`` opens
    a CSV as ``#`` lines (OMPL's path text has no comments: it is not written there).

    Raises
    ------
    InvalidInputError
        Another suffix, or a file that cannot be written (the message names ``name``).
    """
    p = Path(path)
    suffix = p.suffix.lower()
    if suffix not in EXPORT_SUFFIXES:
        raise InvalidInputError(f"{name}: expected a file ending in .csv or .path, got {str(p)!r}")
    t, poses = sample_poses(motion, n, rate)
    if suffix == ".csv":
        text = trajectory_csv(t, poses, note)
    else:
        if poses.shape[1] == 3:
            yaw = np.mod(poses[:, 2] + math.pi, 2.0 * math.pi) - math.pi
            poses[:, 2] = np.where(yaw >= math.pi, yaw - 2.0 * math.pi, yaw)
        text = format_ompl_path(poses)
    try:
        p.parent.mkdir(parents=True, exist_ok=True)
        p.write_text(text, encoding="utf-8")
    except OSError as exc:
        raise InvalidInputError(f"{name}: cannot write {str(p)!r} ({exc.strerror or exc})") from None
    return t, poses
