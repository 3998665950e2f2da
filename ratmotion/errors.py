"""The exception hierarchy of ratmotion.

Every error that bad input can cause is a :class:`RatmotionError`, which subclasses
``ValueError``.  Messages name the offending argument, field, index or value and the reason.
The command line prints ``str(error)`` (one line per problem) and exits with code 2.
"""

from __future__ import annotations

import os
from collections.abc import Iterable
from typing import Any

__all__ = [
    "RatmotionError",
    "InvalidInputError",
    "KnotVectorError",
    "AbsoluteLineError",
    "MotionJSONError",
    "InterpolationError",
    "SchemeNotApplicableError",
    "SceneError",
    "FourBarFileError",
    "BatchWorkerError",
    "SceneWarning",
    "file_prefixed",
]


class RatmotionError(ValueError):
    """Root of ratmotion's errors (a ``ValueError``).

    ``problems`` holds one message per problem (a single one unless the error collects
    several, as scene validation does); ``str(error)`` joins them with newlines.
    """

    def __init__(self, *problems: str) -> None:
        self.problems: tuple[str, ...] = tuple(str(p) for p in problems) or ("invalid input",)
        super().__init__("\n".join(self.problems))


class InvalidInputError(RatmotionError):
    """An argument has the wrong shape, a non-finite value or violates a stated invariant."""


class KnotVectorError(InvalidInputError):
    """A knot vector does not fit the degree and number of coefficients, or decreases."""


class AbsoluteLineError(RatmotionError):
    """An image point lies on (or a motion passes through) the absolute line d0 = d3 = 0."""


class MotionJSONError(InvalidInputError):
    """A motion JSON document has missing, malformed or inconsistent fields."""


class InterpolationError(RatmotionError):
    """The data cannot be interpolated by the requested scheme (the message says why)."""


class SchemeNotApplicableError(InterpolationError):
    """The requested interpolation scheme cannot represent this data (e.g. a translational
    segment for the quartic scheme); ``segment`` names the offending segment index."""

    def __init__(self, *problems: str, segment: int | None = None) -> None:
        super().__init__(*problems)
        self.segment = segment


class SceneError(RatmotionError):
    """An invalid scene file; ``problems`` holds one ``FILE: field.path: reason`` line each."""


class FourBarFileError(InvalidInputError):
    """A four-bar file has missing, malformed or inconsistent fields (one problem per line,
    ``FILE: field: reason``)."""


class BatchWorkerError(RatmotionError):
    """A batch worker process could not be started, or ended before it was ready; the
    message holds the cause and the tail of what the worker wrote."""


class SceneWarning(UserWarning):
    """A scene was accepted after a harmless correction (e.g. a quaternion normalized)."""


def file_prefixed(scene_arg: str, problems: Iterable[Any]) -> list[str]:
    """Problems as ``FILE: field: reason`` lines: a line that does not start with the name of
    a file (the scene, or a motion or mesh file it refers to) gets the scene's."""
    out = []
    for line in problems:
        line = str(line)
        head = line.split(": ", 1)[0]
        if not (line.startswith(f"{scene_arg}:") or (": " in line and os.path.isfile(head))):
            line = f"{scene_arg}: {line}"
        out.append(line)
    return out
