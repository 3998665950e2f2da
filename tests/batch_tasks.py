"""Worker jobs for the batch pool tests: an ``execute`` that blocks, crashes or prints on cue,
and a clock that runs only while a blocking job runs.

:func:`execute` runs a batch job (:func:`ratmotion.planning.batch.runner.execute`) unless the
scene file's name contains

* ``block``: the job never ends (it writes ``<scene>.<pid>.running`` holding its pid first);
* ``crash``: the worker process writes :data:`LAST_WORDS` to its standard error, then kills
  itself (SIGKILL);
* ``loud``: it writes to the standard output and error (file descriptors and ``print``)
  before running the scene.

Workers import this module by name (the tests folder is on ``sys.path``).
"""

from __future__ import annotations

import os
import signal
import sys
import threading
from pathlib import Path
from time import perf_counter

from ratmotion.planning.batch import runner

__all__ = ["execute", "RunningClock", "LOUD", "LAST_WORDS", "loud_main", "failing_render"]

#: What a ``loud`` job writes.
LOUD = b"LOUD-OUTPUT-OF-A-WORKER"
#: What a ``crash`` job writes to its standard error before it dies.
LAST_WORDS = "Fatal: the last words of a worker"


def execute(job: runner.Job) -> runner.RowAndPicture:
    """See the module docstring."""
    kind, _, what, _ = job
    name = Path(what).name if kind == "path" else ""
    if "block" in name:
        Path(f"{what}.{os.getpid()}.running").write_text(str(os.getpid()))
        threading.Event().wait()
    if "crash" in name:
        os.write(2, f"something earlier\n{LAST_WORDS}\n".encode())
        os.kill(os.getpid(), signal.SIGKILL)
    if "loud" in name:
        os.write(1, LOUD + b" fd1\n")
        os.write(2, LOUD + b" fd2\n")
        print(LOUD.decode(), "print", flush=True)
        print(LOUD.decode(), "stderr", file=sys.stderr, flush=True)
    return runner.execute(job)


def _alive(pid: int) -> bool:
    if pid <= 0:  # the marker is being written
        return True
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    return True


class RunningClock:
    """Seconds that pass only while some ``block`` job of ``folder`` runs in a live worker.

    A pool on this clock can time out a blocking job (after its limit of real seconds while it
    blocks) but never any other job: while no blocking job runs, the clock stands still.
    """

    def __init__(self, folder: str | os.PathLike) -> None:
        self.folder = Path(folder)
        self.elapsed = 0.0
        self.last: float | None = None

    def running(self) -> bool:
        """Whether a blocking job runs (its marker names a live process)."""
        for marker in self.folder.glob("*.running"):
            text = marker.read_text().strip()
            if _alive(int(text) if text.isdigit() else 0):
                return True
        return False

    def __call__(self) -> float:
        now = perf_counter()
        running = self.running()
        if running and self.last is not None:
            self.elapsed += now - self.last
        self.last = now if running else None
        return self.elapsed


def loud_main(scene: str) -> None:
    """Run a ``loud`` scene's check in a one-worker pool and print its verdict alone."""
    pool = runner.LocalPool(1, execute=execute, preload=runner.preload_modules("check"))
    with pool:
        (outcome,) = pool.run([("path", "check", scene, None)])
    print(outcome[0], outcome[1][0]["verdict"] if outcome[0] == "ok" else outcome[1])


def failing_render(scene, motion, title, plan=None) -> bytes:
    """A batch renderer that always fails (a picture that cannot be drawn)."""
    raise RuntimeError("no canvas")
