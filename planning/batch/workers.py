"""Local worker processes of a batch: child Pythons that answer pickled job frames on a pipe.

A worker is ``python -c "from ratmotion.planning.batch.runner import _child_main; _child_main(tasks)"``
(:func:`serve` is its loop): it imports what the rows of ``tasks`` need, sends a ``ready``
frame, then answers each job with a ``started`` frame (a job's time limit counts from there)
and an outcome frame.  Its standard input and output are the pipe; whatever the task itself
prints (OMPL's log, C-level output) goes to /dev/null.

This module imports only the standard library, so that ``ratmotion batch`` can start its
workers before it imports anything else: their start-up (about 0.3 s of imports each) then
runs while the command finds the scene files.  Processes, never threads: python-fcl and OMPL
hold the GIL.
"""

from __future__ import annotations

import contextlib
import os
import pickle
import queue
import select
import struct
import subprocess
import sys
import threading
from collections.abc import Callable, Sequence
from time import perf_counter
from typing import Any

__all__ = ["serve", "WorkerProcess", "LocalPool", "jobs_problem", "timeout_problem"]

_FRAME = struct.Struct("!Q")


def jobs_problem(jobs: int) -> str | None:
    """The line refusing a pool size (None: it is one)."""
    return None if jobs >= 1 else f"--jobs: must be >= 1, got {jobs}"


def timeout_problem(timeout: float) -> str | None:
    """The line refusing a per-scene time limit in seconds (None: it is one)."""
    return None if timeout > 0 and timeout != float("inf") else (
        f"--timeout: must be a finite number > 0, got {timeout!r}")


def _write_frame(fh: Any, obj: Any) -> None:
    data = pickle.dumps(obj, protocol=pickle.HIGHEST_PROTOCOL)
    fh.write(_FRAME.pack(len(data)) + data)
    fh.flush()


def _read_exact(fh: Any, n: int) -> bytes | None:
    chunks, got = [], 0
    while got < n:
        chunk = fh.read(n - got)
        if not chunk:
            return None
        chunks.append(chunk)
        got += len(chunk)
    return b"".join(chunks)


def serve(execute: Callable[[tuple], Any], preload: Callable[[], None]) -> None:  # pragma: no cover - in the worker
    """The worker loop: ``preload()``, a ``ready`` frame, then for each job frame read from
    standard input a ``started`` frame and ``("ok", execute(job))`` or ``("crash", message)``
    on the original standard output; returns when the input ends."""
    proto_out = os.fdopen(os.dup(1), "wb")
    proto_in = os.fdopen(os.dup(0), "rb")
    devnull = os.open(os.devnull, os.O_RDWR)
    os.dup2(devnull, 0)
    os.dup2(devnull, 1)
    preload()
    _write_frame(proto_out, ("ready", os.getpid()))
    while True:
        head = _read_exact(proto_in, _FRAME.size)
        if head is None:
            return
        body = _read_exact(proto_in, _FRAME.unpack(head)[0])
        if body is None:
            return
        job = pickle.loads(body)
        _write_frame(proto_out, ("started", os.getpid()))  # the task's own time starts here
        try:
            result = ("ok", execute(job))
        except BaseException as error:  # noqa: BLE001 - reported as an error row
            result = ("crash", f"{type(error).__name__}: {error}")
        _write_frame(proto_out, result)


class WorkerProcess:
    """One worker process; :meth:`call` runs a job with an optional time limit.

    :meth:`start` only launches the process (it returns at once); the first :meth:`call`
    waits for its ``ready`` frame, so that several workers start up side by side.
    """

    def __init__(self, tasks: Sequence[str] | None = None) -> None:
        self.proc: subprocess.Popen | None = None
        self.ready = False
        self.tasks = None if tasks is None else tuple(tasks)

    def start(self) -> None:
        """Launch the process (its imports run in the background)."""
        env = dict(os.environ, MPLBACKEND="Agg")
        arg = "" if self.tasks is None else repr(self.tasks)
        self.ready = False
        self.proc = subprocess.Popen(
            [sys.executable, "-c", "from ratmotion.planning.batch.runner import _child_main; "
                                   f"_child_main({arg})"],
            stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, env=env)

    def wait_ready(self, timeout: float = 120.0) -> None:
        """Wait for the ``ready`` frame; RuntimeError (and the process stopped) without it."""
        if self.proc is None:
            self.start()
        if self.ready:
            return
        status, value = self._receive(perf_counter() + timeout)
        if status != "ok" or value[0] != "ready":
            self.stop()
            raise RuntimeError(f"batch worker did not start ({value})")
        self.ready = True

    def _read(self, n: int, deadline: float | None) -> bytes | str:
        """``n`` bytes from the worker, "timeout" or "eof"."""
        fd = self.proc.stdout.fileno()
        chunks, got = [], 0
        while got < n:
            wait = None if deadline is None else max(0.0, deadline - perf_counter())
            ready, _, _ = select.select([fd], [], [], wait)
            if not ready:
                return "timeout"
            chunk = os.read(fd, min(n - got, 1 << 20))
            if not chunk:
                return "eof"
            chunks.append(chunk)
            got += len(chunk)
        return b"".join(chunks)

    def _receive(self, deadline: float | None) -> tuple[str, Any]:
        head = self._read(_FRAME.size, deadline)
        if isinstance(head, bytes):
            body = self._read(_FRAME.unpack(head)[0], deadline)
            if isinstance(body, bytes):
                return "ok", pickle.loads(body)
            head = body
        if head == "timeout":
            return "timeout", None
        code = self.proc.wait()
        return "crash", f"worker process died (exit code {code})"

    def call(self, job: tuple, timeout: float | None) -> tuple[str, Any]:
        """("ok", result) | ("timeout", None) | ("crash", message); restarts the worker
        after a timeout or a crash."""
        if self.proc is None or self.proc.poll() is not None:
            self.start()
        self.wait_ready()
        try:
            _write_frame(self.proc.stdin, job)
        except (BrokenPipeError, OSError) as error:
            self.stop()
            return "crash", f"worker process unavailable ({error})"
        # the limit counts from the worker's "started" frame (the task's own start)
        status, value = self._receive(None if timeout is None else perf_counter() + timeout + 60.0)
        if status == "ok" and value == ("started", self.proc.pid):
            deadline = None if timeout is None else perf_counter() + timeout
            status, value = self._receive(deadline)
        if status == "ok" and isinstance(value, tuple) and value and value[0] in ("ok", "crash"):
            return value
        self.stop()  # timeout or death: replace the worker
        return status, value

    def stop(self) -> None:
        """Kill the process (if running) and reap it."""
        if self.proc is None:
            return
        proc, self.proc, self.ready = self.proc, None, False
        with contextlib.suppress(OSError):
            proc.stdin.close()
        if proc.poll() is None:
            proc.kill()
        proc.wait()
        with contextlib.suppress(OSError):
            proc.stdout.close()


class LocalPool:
    """A pool of ``jobs`` worker processes (default: all cores) on this machine.

    As a context manager, the workers start and have imported what the rows of ``tasks``
    need (default: every task) on entry, so that :meth:`run` measures the batch alone.
    :meth:`start` launches them without waiting (:meth:`run` waits for each as it needs it).
    """

    def __init__(self, jobs: int | None = None, tasks: Sequence[str] | None = None) -> None:
        jobs = (os.cpu_count() or 1) if jobs is None else int(jobs)
        if jobs_problem(jobs):
            from ratmotion.errors import InvalidInputError

            raise InvalidInputError(jobs_problem(jobs))
        self.jobs = jobs
        self._workers = [WorkerProcess(tasks) for _ in range(jobs)]

    def start(self) -> "LocalPool":
        """Launch every worker that is not running; returns at once."""
        for w in self._workers:
            if w.proc is None:
                w.start()
        return self

    def __enter__(self) -> "LocalPool":
        self.start()
        try:
            for w in self._workers:
                w.wait_ready()
        except BaseException:
            self.close()
            raise
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    @property
    def pids(self) -> tuple[int, ...]:
        """Process ids of the running workers."""
        return tuple(w.proc.pid for w in self._workers if w.proc is not None)

    def close(self) -> None:
        """Stop every worker."""
        for w in self._workers:
            w.stop()

    def run(self, jobs: Sequence[tuple], timeout: float | None = None,
            on_result: Callable[[int, tuple], None] | None = None) -> list[tuple[str, Any]]:
        """Outcomes of ``jobs`` in their order; ``on_result(i, outcome)`` as each finishes.

        The first ``min(pool size, len(jobs))`` workers take jobs, each waiting for its
        worker's start-up if need be; a worker stopped by a crash or a timeout is started
        again when it is given a job."""
        todo: queue.Queue = queue.Queue()
        for i, job in enumerate(jobs):
            todo.put((i, job))
        done: queue.Queue = queue.Queue()

        def loop(worker: WorkerProcess) -> None:
            while True:
                try:
                    i, job = todo.get_nowait()
                except queue.Empty:
                    return
                try:
                    outcome = worker.call(job, timeout)
                except BaseException as error:  # noqa: BLE001 - never lose a row
                    worker.stop()
                    outcome = ("crash", f"{type(error).__name__}: {error}")
                done.put((i, outcome))

        threads = [threading.Thread(target=loop, args=(w,), daemon=True)
                   for w in self._workers[:max(1, min(len(self._workers), len(jobs)))]]
        for t in threads:
            t.start()
        out: list = [None] * len(jobs)
        for _ in range(len(jobs)):
            i, outcome = done.get()
            out[i] = outcome
            if on_result is not None:
                on_result(i, outcome)
        for t in threads:
            t.join()
        return out
