"""Writing pictures: the Agg backend, the picture formats, :func:`save_figure`, :func:`on_save`
(what else is made of every figure written, such as a batch row's thumbnail), and
:class:`Progress` (what a long picture prints on stderr while it is drawn).

Every module of :mod:`ratmotion.pictures` that draws imports this one first, so matplotlib is
always on its Agg backend (no display needed).  The pictures call ``figure_io.save_figure``
through the module, so a test can catch every figure on its way to disk by replacing that one
attribute.
"""

from __future__ import annotations

import sys
from contextlib import contextmanager
from contextvars import ContextVar
from pathlib import Path
from time import perf_counter
from typing import Callable, Iterable, Iterator, TextIO

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402

from ratmotion.errors import InvalidInputError  # noqa: E402

__all__ = ["PICTURE_SUFFIXES", "SAVE_DPI", "PROGRESS_AFTER", "save_figure", "on_save", "Progress",
           "as_progress"]

#: Picture formats by suffix.
PICTURE_SUFFIXES = (".png", ".svg", ".pdf")
#: Resolution of the raster pictures written (dots per inch).
SAVE_DPI = 110
#: Seconds after which a picture in the making says what it is doing (on stderr).
PROGRESS_AFTER = 2.0

#: The clock of :class:`Progress` (replaced in tests, never a sleep).
_now: Callable[[], float] = perf_counter
#: What :func:`save_figure` hands each figure to once it is written (:func:`on_save`); a context
#: variable, so that pictures drawn in other threads do not meet each other's callbacks.
_ON_SAVE: ContextVar[tuple] = ContextVar("ratmotion_on_save", default=())


@contextmanager
def on_save(callback: Callable[[object], None]) -> Iterator[None]:
    """While the ``with`` block runs, :func:`save_figure` calls ``callback(fig)`` with every
    figure it has written, before closing it (a batch row's thumbnail is the same figure
    restyled: :mod:`ratmotion.pictures.thumbnails`).  The callback may change the figure: it
    is written already and closed next."""
    token = _ON_SAVE.set(_ON_SAVE.get() + (callback,))
    try:
        yield
    finally:
        _ON_SAVE.reset(token)


def save_figure(fig, paths: Iterable) -> None:
    """Save ``fig`` to each path in ``paths`` (format from the suffix: .png, .svg or .pdf; None
    entries are skipped) at :data:`SAVE_DPI` with a tight bounding box, hand it to the
    callbacks of :func:`on_save`, and close it.

    Raises
    ------
    InvalidInputError
        A path with another suffix, or one that cannot be written (naming it).
    """
    try:
        for path in paths:
            if path is None:
                continue
            path = Path(path)
            if path.suffix.lower() not in PICTURE_SUFFIXES:
                raise InvalidInputError(f"{path}: unknown picture format {path.suffix!r} "
                                        "(expected .png, .svg or .pdf)")
            try:
                path.parent.mkdir(parents=True, exist_ok=True)
                fig.savefig(path, dpi=SAVE_DPI, bbox_inches="tight")
            except OSError as error:
                raise InvalidInputError(f"{path}: cannot write ({error.strerror or error})"
                                        ) from None
        for callback in _ON_SAVE.get():
            callback(fig)
    finally:
        plt.close(fig)


class Progress:
    """Progress lines of one picture on ``stream`` (default stderr), printed only once the
    picture has taken :data:`PROGRESS_AFTER` seconds: quick pictures stay silent, a slow one
    says which step it is in (``"picture NAME: STEP (3.1 s)"``) and, at :meth:`done`, how long
    it took.  ``enabled=False`` prints nothing (batch workers draw silently).

    Parameters
    ----------
    name : str
        What is drawn (the title or the file).
    enabled : bool
    stream : text stream, optional
    after : float
        Seconds before the first line.
    """

    def __init__(self, name: str, *, enabled: bool = True, stream: TextIO | None = None,
                 after: float = PROGRESS_AFTER) -> None:
        self.name = name
        self.enabled = bool(enabled)
        self.stream = stream
        self.after = float(after)
        self.start = _now()
        self.lines: list[str] = []

    def elapsed(self) -> float:
        """Seconds since the picture began."""
        return _now() - self.start

    def _say(self, text: str) -> None:
        line = f"picture {self.name}: {text} ({self.elapsed():.1f} s)"
        self.lines.append(line)
        print(line, file=self.stream if self.stream is not None else sys.stderr, flush=True)

    def step(self, text: str, *, big: bool = False) -> None:
        """Announce a step: printed when the picture has run past ``after`` seconds, or at
        once when ``big`` (a step known to be long, such as simplifying a mesh of 10^6
        triangles)."""
        if self.enabled and (big or self.elapsed() >= self.after):
            self._say(text)

    def done(self, text: str = "written") -> None:
        """The closing line (only when the picture took ``after`` seconds or more, or when a
        step was announced)."""
        if self.enabled and (self.lines or self.elapsed() >= self.after):
            self._say(text)


def as_progress(progress: "Progress | bool | None", name: str) -> Progress:
    """A :class:`Progress` from a caller's ``progress`` argument (an instance is used as is;
    True/None make a new one printing on stderr, False a silent one)."""
    if isinstance(progress, Progress):
        return progress
    return Progress(name, enabled=progress is not False)

