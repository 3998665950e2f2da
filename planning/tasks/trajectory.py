"""Trajectory export: a motion sampled into poses, written as CSV or as OMPL's path text.

* CSV (``*.csv``): a header ``t,x,y,yaw`` (planar) or ``t,x,y,z,qx,qy,qz,qw`` (spatial), then
  one row per sample, every value written in its shortest exact form (the file reads back to
  the same floats, :func:`read_trajectory_csv`).
* OMPL path text (``*.path``): the layout of ``PathGeometric.printAsMatrix``
  (:func:`ratmotion.planning.scene.ompl_path.format_ompl_path`, full precision), yaws in
  [-pi, pi) as OMPL's SE(2) bounds want them; ``ratmotion certify-path`` certifies the polyline
  of these states as OMPL interpolates it (it is not the rational motion itself, which
  ``ratmotion check`` certifies).

The samples are ``n`` poses at evenly spaced parameters over the motion's range
(:func:`sample_poses`): planar poses by :func:`ratmotion.motions.planar.matrix_to_pose`, spatial
ones by :func:`ratmotion.motions.spatial.matrix_to_pose` (unit quaternions, ``qw >= 0``).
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

__all__ = ["EXPORT_SAMPLES", "EXPORT_SUFFIXES", "sample_poses", "trajectory_csv",
           "read_trajectory_csv", "export_trajectory"]

#: Samples of an exported trajectory (both ends included).
EXPORT_SAMPLES = 201
#: File suffixes :func:`export_trajectory` writes.
EXPORT_SUFFIXES = (".csv", ".path")

_HEADER = {3: ("t", "x", "y", "yaw"), 7: ("t", "x", "y", "z", "qx", "qy", "qz", "qw")}


def sample_poses(motion: Any, n: int = EXPORT_SAMPLES) -> tuple[NDArray, NDArray]:
    """``(t (n,), poses (n, 3) or (n, 7))``: the motion at ``n`` evenly spaced parameters over
    its range (yaws in (-pi, pi]; quaternions scalar last)."""
    if not (isinstance(n, (int, np.integer)) and n >= 2):
        raise InvalidInputError(f"samples: expected an integer >= 2, got {n!r}")
    a, b = motion.t_range
    t = np.linspace(float(a), float(b), int(n))
    M = np.asarray(motion.matrices(t), dtype=float)
    if M.shape[-1] == 3:
        from ratmotion.motions.planar import matrix_to_pose
    else:
        from ratmotion.motions.spatial import matrix_to_pose
    return t, np.asarray(matrix_to_pose(M), dtype=float)


def trajectory_csv(t: NDArray, poses: NDArray) -> str:
    """CSV text of samples: the header of the pose size, one row per sample."""
    P = np.asarray(poses, dtype=float)
    if P.ndim != 2 or P.shape[1] not in _HEADER or len(t) != len(P):
        raise InvalidInputError(f"poses: expected (n, 3) or (n, 7) with one time each, got {P.shape}")
    rows = [",".join(_HEADER[P.shape[1]])]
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
    if not lines:
        raise InvalidInputError(f"{name}: empty file")
    header = tuple(lines[0].strip().split(","))
    size = {v: k for k, v in _HEADER.items()}.get(header)
    if size is None:
        raise InvalidInputError(f"{name}:1: header: expected {','.join(_HEADER[3])} or "
                                f"{','.join(_HEADER[7])}")
    rows, problems = [], []
    for number, line in enumerate(lines[1:], start=2):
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
                      name: str = "--export") -> tuple[NDArray, NDArray]:
    """Write ``n`` samples of ``motion`` to ``path`` (``.csv`` or ``.path`` by suffix) and
    return them ``(t, poses)`` (as written: for ``.path`` the yaws wrapped into [-pi, pi)).

    Raises
    ------
    InvalidInputError
        Another suffix, or a file that cannot be written (the message names ``name``).
    """
    p = Path(path)
    suffix = p.suffix.lower()
    if suffix not in EXPORT_SUFFIXES:
        raise InvalidInputError(f"{name}: expected a file ending in .csv or .path, got {str(p)!r}")
    t, poses = sample_poses(motion, n)
    if suffix == ".csv":
        text = trajectory_csv(t, poses)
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
