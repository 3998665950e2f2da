"""When the frames of an animation are: the frame schedule.

A frame schedule (:func:`frame_schedule`) turns the motion's timing into frames: a motion whose
parameter is time (a scene's ``[motion] times``, a time-scaled plan, ``timing.time_scale``,
eq. T3) is shown at that timing, uniform in its parameter; a plan re-timed by
``timing.optimal_retiming`` (``PlanResult.report["timing"]["retiming"]``) at the re-timing's
``s(t)``.  The animation lasts the motion's duration clipped to :data:`DURATION_RANGE` seconds,
at :data:`FPS` frames a second and at most :data:`MAX_FRAMES` frames.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ratmotion.errors import InvalidInputError

__all__ = ["MAX_FRAMES", "FPS", "DURATION_RANGE", "FrameSchedule", "frame_schedule"]

#: Default frame budget.
MAX_FRAMES = 120
#: Default frame rate (frames per second); lower when the frame budget binds.
FPS = 20.0
#: Shortest and longest animation (seconds): the motion's duration is clipped to it.
DURATION_RANGE = (2.0, 10.0)


@dataclass(frozen=True)
class FrameSchedule:
    """When each frame is.

    Attributes
    ----------
    parameters : (n,) float
        The motion's parameter at each frame (read-only).
    times : (n,) float
        The motion's time at each frame, from 0 to ``duration`` (seconds, read-only).
    duration : float
        The motion's duration (seconds): the re-timing's, else the parameter range.
    playback : float
        How long the animation plays (seconds, the last frame's hold not counted).
    frame_ms : int
        Display time of each frame (milliseconds, a multiple of 10 as GIF stores it).
    timing : str
        ``"retimed"`` (a re-timing's ``s(t)``) or ``"parameter"`` (uniform in the parameter,
        which is time for a time-scaled motion).
    """

    parameters: NDArray
    times: NDArray
    duration: float
    playback: float
    frame_ms: int
    timing: str

    def __post_init__(self) -> None:
        for name in ("parameters", "times"):
            a = np.array(getattr(self, name), dtype=float)
            a.setflags(write=False)
            object.__setattr__(self, name, a)

    @property
    def fps(self) -> float:
        """Frames per second."""
        return 1000.0 / self.frame_ms

    def __len__(self) -> int:
        return len(self.parameters)


def _retiming(result: Any):
    """The :class:`~ratmotion.planning.planner.timing.Retiming` a result carries, or None:
    a Retiming itself, a plan result (``report["timing"]["retiming"]``), a ``result.json``
    document (``["timing"]["retiming"]``) or a re-timing's ``as_dict()``."""
    from ratmotion.planning.planner.timing import Retiming

    if result is None or isinstance(result, Retiming):
        return result
    doc = result
    if not isinstance(doc, Mapping):
        doc = getattr(result, "report", None)
        if not isinstance(doc, Mapping):
            return None
    if "sdot" not in doc:
        timing = doc.get("timing")
        doc = timing.get("retiming") if isinstance(timing, Mapping) else None
        if not isinstance(doc, Mapping):
            return None
    try:
        arrays = [np.asarray(doc[k], dtype=float) for k in ("t", "s", "sdot", "sddot")]
        rt = Retiming(*arrays, float(doc["duration"]), bool(doc.get("uniform", False)))
    except (KeyError, TypeError, ValueError):
        raise InvalidInputError("result: timing.retiming: expected t, s, sdot, sddot and duration"
                                ) from None
    n = len(rt.s)
    if n < 2 or any(len(a) != n for a in (rt.t, rt.sdot)) or len(rt.sddot) != n - 1 or not (
            math.isfinite(rt.duration) and rt.duration > 0):
        raise InvalidInputError(f"result: timing.retiming: inconsistent samples ({n} parameters)")
    return rt


def frame_schedule(motion: Any, *, result: Any = None, frames: int = MAX_FRAMES,
                   fps: float = FPS, duration: float | None = None) -> FrameSchedule:
    """The frames of an animation of ``motion``.

    Parameters
    ----------
    motion : rational motion
        Anything with ``t_range``.
    result : optional
        A plan result, its ``result.json`` document, or a ``Retiming``: when it carries a
        re-timing ``s(t)`` the frames are equally spaced in time ``t`` and shown at
        ``s(t)``; otherwise they are equally spaced in the parameter.
    frames : int
        Frame budget (>= 2).
    fps : float
        Frame rate asked for (> 0); the frame budget may lower it.
    duration : float, optional
        Playback time (seconds); default the motion's duration clipped to
        :data:`DURATION_RANGE`.

    Raises
    ------
    InvalidInputError
        A bad ``frames``, ``fps`` or ``duration`` (the message names it), or a malformed
        re-timing in ``result``.
    """
    if isinstance(frames, bool) or not isinstance(frames, (int, np.integer)) or frames < 2:
        raise InvalidInputError(f"frames: must be an integer >= 2, got {frames!r}")
    for name, value in (("fps", fps), ("duration", duration)):
        if value is not None and not (isinstance(value, (int, float, np.number))
                                      and not isinstance(value, bool)
                                      and math.isfinite(value) and value > 0):
            raise InvalidInputError(f"{name}: must be a finite number > 0, got {value!r}")
    a, b = (float(x) for x in motion.t_range)
    rt = _retiming(result)
    span = rt.duration if rt is not None else b - a
    playback = float(duration) if duration is not None else float(np.clip(span, *DURATION_RANGE))
    frame_ms = max(20, int(round(1000.0 / float(fps) / 10.0)) * 10)
    n = int(min(frames, max(2, math.floor(playback * 1000.0 / frame_ms + 1e-9) + 1)))
    if (n - 1) * frame_ms < playback * 1000.0 - 1e-6:  # the budget binds: slower frames
        frame_ms = max(20, int(round(playback * 1000.0 / (n - 1) / 10.0)) * 10)
    times = np.linspace(0.0, span, n)
    if rt is not None:
        params = np.clip(rt.at(times)[0], a, b)
        timing = "retimed"
    else:
        params = a + times * ((b - a) / span) if span > 0 else np.full(n, a)
        timing = "parameter"
    return FrameSchedule(params, times, float(span), playback, int(frame_ms), timing)
