"""Local worker processes of a batch: child processes that run a given function on jobs.

A pool is made of :class:`WorkerProcess` objects, each running :func:`serve` with the pool's
``execute`` function (a module-level function, pickled by reference) and its ``preload``
modules.  A worker imports ``preload``, sends a ``("ready", pid)`` message, then answers each
job with a ``("started", pid)`` message (a job's time limit counts from there) and an outcome,
``("ok", execute(job))`` or ``("crash", message)``.  Messages are pickled on a socket pair
(:class:`multiprocessing.connection.Connection`).  A worker's standard input is /dev/null; its
standard output and error go to a log file of its own (:attr:`WorkerProcess.log`, in memory
where /dev/shm exists), emptied when each job begins, so that whatever a task prints (OMPL's
log, C-level output) stays out of the pool's own output, and the tail of what the job that
crashed a worker wrote is in its crash message (:data:`TAIL_BYTES`).  A preload module that
fails to import is named in the worker's ``ready`` message (:attr:`LocalPool.import_failures`);
a worker that cannot start raises :class:`ratmotion.errors.BatchWorkerError` with its log's
tail.
A worker ignores SIGINT (its pool stops it: a Ctrl-C is the pool's process's to handle) and,
on Linux, is killed when its parent process ends (the fork server, which ends with the process
that made the pool).

Workers are forked by :mod:`multiprocessing`'s fork server, started once per process with the
pool's ``preload`` modules already imported, so that a worker pays no start-up (imports) of
its own: :func:`start_server` (:meth:`LocalPool.start`) launches the server without waiting
for it, so that its imports run while the caller goes on.  Forking from the server is safe:
importing the preload modules starts no thread but OpenBLAS's (numpy's), which handles a fork
itself; OMPL, python-fcl and matplotlib start none at import.  As :mod:`multiprocessing`
does, a worker of a script runs the script again (as ``__mp_main__``): a script that makes a
pool guards its own start with ``if __name__ == "__main__"``, and the modules it imports are
best among ``preload``.  Where :mod:`multiprocessing` may not make children (inside a daemonic
process, such as a Dask worker with its default ``distributed.worker.daemon``) or has no fork
server, a worker is a fresh Python (``python -m`` this module) that receives ``execute`` and
``preload`` as its first message and imports ``preload`` itself.

Processes, never threads: python-fcl and OMPL hold the GIL.  This module imports only the
standard library.
"""

from __future__ import annotations

import contextlib
import gc
import importlib
import multiprocessing
import os
import pickle
import signal
import socket
import subprocess
import sys
import tempfile
from collections import deque
from collections.abc import Callable, Sequence
from multiprocessing.connection import Connection, wait
from time import perf_counter
from typing import TYPE_CHECKING, Generic, Literal, TypeVar, Union

if TYPE_CHECKING:
    from multiprocessing.process import BaseProcess

__all__ = [
    "Outcome",
    "serve",
    "start_server",
    "WorkerProcess",
    "LocalPool",
    "jobs_problem",
    "timeout_problem",
    "START_LIMIT",
    "TAIL_BYTES",
    "log_tail",
    "with_tail",
    "scratch_folder",
]

J = TypeVar("J")
R = TypeVar("R")

#: What became of a job: its result, a crash (the worker's message) or a timeout.
Outcome = Union[tuple[Literal["ok"], R], tuple[Literal["crash"], str],
                tuple[Literal["timeout"], None]]

#: Seconds a worker may take from its launch to its ``ready`` message (its start-up and
#: imports; a worker that does not answer by then gives its job a ``crash`` outcome).
START_LIMIT = 120.0

#: Longest single wait for a worker's message, in seconds (a deadline further away, up to an
#: infinite one, is waited for in steps: the operating system's wait overflows near 1e9 s).
_LONGEST_WAIT = 3600.0

#: Bytes of a worker's log kept in a crash message (its last lines).
TAIL_BYTES = 1500

#: This module's name, the entry point of a worker that is a fresh Python (``python -m``).
_ENTRY = "ratmotion.planning.batch.workers"


def scratch_folder() -> str | None:
    """Folder for short-lived files: /dev/shm (memory) when writable, else the default."""
    shm = "/dev/shm"
    return shm if os.path.isdir(shm) and os.access(shm, os.W_OK | os.X_OK) else None


def log_tail(source: str | int | None, limit: int = TAIL_BYTES) -> str:
    """The last ``limit`` bytes of a file (a path, or an open file descriptor) as one line
    (line breaks as `` | ``, whole lines only when it is cut), or "" when it is empty or
    unreadable."""
    if source is None:
        return ""
    try:
        if isinstance(source, int):
            size = os.fstat(source).st_size
            data = os.pread(source, limit, max(0, size - limit))
        else:
            with open(source, "rb") as fh:
                size = fh.seek(0, os.SEEK_END)
                fh.seek(max(0, size - limit))
                data = fh.read()
    except OSError:
        return ""
    if len(data) >= limit and b"\n" in data[:-1]:
        data = data[data.index(b"\n") + 1:]
    lines = [line.strip() for line in data.decode("utf-8", "replace").splitlines()]
    return " | ".join(line for line in lines if line)


def with_tail(message: str, tail: str) -> str:
    """A crash message with the worker's last output appended (when there is some)."""
    return f"{message}; the worker's last output: {tail}" if tail else message


def jobs_problem(jobs: int) -> str | None:
    """The line refusing a pool size (None: it is one)."""
    return None if jobs >= 1 else f"jobs: must be >= 1, got {jobs}"


def timeout_problem(timeout: float) -> str | None:
    """The line refusing a per-job time limit in seconds (None: it is one)."""
    return None if timeout > 0 and timeout != float("inf") else (
        f"timeout: must be a finite number > 0, got {timeout!r}")


# --------------------------------------------------------------------------------------------
# the worker side


def _detach(log: str | None) -> None:  # pragma: no cover - in the worker
    """Standard input from /dev/null, output and error to the file ``log`` (/dev/null when
    None), SIGINT ignored, and (Linux) death with the parent."""
    devnull = os.open(os.devnull, os.O_RDWR)
    out = devnull if log is None else os.open(log, os.O_WRONLY | os.O_CREAT | os.O_APPEND,
                                              0o600)
    os.dup2(devnull, 0)
    for fd in (1, 2):
        os.dup2(out, fd)
    os.close(devnull)
    if out != devnull:
        os.close(out)
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    if sys.platform.startswith("linux"):
        parent = os.getppid()
        with contextlib.suppress(Exception):
            import ctypes

            ctypes.CDLL(None, use_errno=True).prctl(1, signal.SIGKILL)  # PR_SET_PDEATHSIG
        if os.getppid() != parent:  # the parent ended before the request took effect
            os._exit(1)


def _leave_server() -> None:  # pragma: no cover - in the worker
    """Close a forked worker's copy of the fork server's "alive" pipe: the server then ends
    when the pool's process ends even while this worker runs a job, and the worker, whose
    parent is the server, is killed with it (see :func:`_detach`)."""
    from multiprocessing import forkserver

    server = getattr(forkserver, "_forkserver", None)
    fd = getattr(server, "_forkserver_alive_fd", None)
    if fd is not None and multiprocessing.parent_process() is not None:
        with contextlib.suppress(OSError):
            os.close(fd)
        server._forkserver_alive_fd = None


def _import(modules: Sequence[str]) -> tuple[str, ...]:
    """Import ``modules``; one line ``MODULE: Error: message`` per module that fails (the job
    that needs it then fails with its own error row)."""
    failures = []
    for name in modules:
        try:
            importlib.import_module(name)
        except Exception as error:  # noqa: BLE001 - reported in the ready message
            failures.append(f"{name}: {type(error).__name__}: {error}")
    return tuple(failures)


def _empty_log() -> None:  # pragma: no cover - in the worker
    """Flush the worker's streams and empty its log (a job's output starts afresh)."""
    for stream in (sys.stdout, sys.stderr):
        with contextlib.suppress(Exception):
            stream.flush()
    with contextlib.suppress(OSError):
        os.ftruncate(2, 0)


def serve(conn: Connection, execute: Callable[[J], R], preload: Sequence[str],
          log: str | None = None) -> None:  # pragma: no cover - in the worker
    """The worker loop: import ``preload``, send ``("ready", pid, import failures)``, then for
    each job received on ``conn`` send ``("started", pid)`` and ``("ok", execute(job))`` or
    ``("crash", message)``; returns when ``conn`` ends.  Output goes to the file ``log``."""
    _detach(log)
    _leave_server()
    gc.freeze()  # what the worker inherits is never collected: its pages stay shared
    failures = _import(preload)
    pid = os.getpid()
    conn.send(("ready", pid, failures))
    while True:
        try:
            data = conn.recv_bytes()
        except (EOFError, OSError):
            return
        if log is not None:
            _empty_log()
        conn.send(("started", pid))  # the task's own time starts here
        try:
            message = pickle.dumps(("ok", execute(pickle.loads(data))),
                                   protocol=pickle.HIGHEST_PROTOCOL)
        except BaseException as error:  # noqa: BLE001 - reported as an error row
            message = pickle.dumps(("crash", f"{type(error).__name__}: {error}"))
        try:
            conn.send_bytes(message)
        except OSError:
            return


def _main() -> None:  # pragma: no cover - in the worker
    """A worker that is a fresh Python: its standard input is its end of the socket pair;
    the first message is ``(sys.path, pickled (execute, preload, log))``."""
    conn = Connection(os.dup(0))
    path, payload = conn.recv()
    sys.path[:] = path
    execute, preload, log = pickle.loads(payload)
    serve(conn, execute, preload, log)


# --------------------------------------------------------------------------------------------
# the pool side


def _forkserver_ok() -> bool:
    """Whether this process may have workers forked by :mod:`multiprocessing`'s fork server."""
    return ("forkserver" in multiprocessing.get_all_start_methods()
            and not multiprocessing.current_process().daemon)


def start_server(preload: Sequence[str] = ()) -> None:
    """Launch the fork server of this process's workers if it is not running (returns at
    once; its imports run in the background).  ``preload`` are the modules it imports before
    it forks a worker (with ``__main__``); they apply when the server is launched, so that
    the workers of a later pool with other modules import what the server lacks
    themselves."""
    if not _forkserver_ok():
        return
    from multiprocessing import forkserver, resource_tracker

    # ctypes: every worker's _detach uses it
    forkserver.set_forkserver_preload(["__main__", *dict.fromkeys(("ctypes", *preload))])
    # The server (and every worker it forks) inherits a blocked SIGINT: a Ctrl-C sent to the
    # whole process group, even while the server imports, is this process's alone to handle.
    # (The resource tracker that the server needs is launched first: its launch unblocks
    # SIGINT when it is done.)
    resource_tracker.ensure_running()
    mask = signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT})
    try:
        forkserver.ensure_running()
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, mask)


class WorkerProcess(Generic[J, R]):
    """One worker process running ``execute`` on the jobs it is given (:class:`LocalPool`
    drives it with :meth:`launch`, :meth:`send`, :meth:`receive` and :meth:`stop`).

    Parameters
    ----------
    execute : callable
        ``execute(job) -> result``, a module-level function (pickled by reference).
    preload : sequence of str
        Modules the worker imports before its first job.
    clock : callable, optional
        Seconds on a monotonic clock (default :func:`time.perf_counter`): the time that time
        limits are measured on.
    """

    def __init__(self, execute: Callable[[J], R], preload: Sequence[str] = (),
                 clock: Callable[[], float] = perf_counter) -> None:
        self.execute = execute
        self.preload = tuple(preload)
        self.clock = clock
        self.conn: Connection | None = None
        self.pid: int | None = None
        self.ready = False
        self.launched = 0.0
        self.log: str | None = None
        self._log_fd: int | None = None  # kept open: the file is unlinked once the worker has it
        self.import_failures: tuple[str, ...] = ()
        self._proc: BaseProcess | subprocess.Popen | None = None

    @property
    def running(self) -> bool:
        """Whether the process is launched (and not stopped)."""
        return self._proc is not None

    def launch(self) -> None:
        """Start the process if it is not running; returns once it exists (it imports and
        sends its ``ready`` message in the background)."""
        if self._proc is not None:
            return
        self.ready = False
        self.launched = self.clock()
        self._log_fd, self.log = tempfile.mkstemp(prefix="ratmotion-worker-", suffix=".log",
                                                  dir=scratch_folder())
        if _forkserver_ok():
            start_server(self.preload)
            ours, theirs = multiprocessing.Pipe(duplex=True)
            proc = multiprocessing.get_context("forkserver").Process(
                target=serve, args=(theirs, self.execute, self.preload, self.log), daemon=True,
                name="ratmotion-batch-worker")
            try:
                proc.start()
            except BaseException:
                ours.close()
                raise
            finally:
                theirs.close()
            self.conn, self._proc, self.pid = ours, proc, proc.pid
            return
        ours_sock, theirs_sock = socket.socketpair()
        try:
            proc = subprocess.Popen([sys.executable, "-m", _ENTRY], stdin=theirs_sock.fileno(),
                                    stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                                    close_fds=True)
        except BaseException:
            ours_sock.close()
            raise
        finally:
            theirs_sock.close()
        self.conn, self._proc, self.pid = Connection(ours_sock.detach()), proc, proc.pid
        try:
            self.conn.send((list(sys.path), pickle.dumps((self.execute, self.preload,
                                                          self.log))))
        except OSError:
            pass  # it died already: its end of the pipe tells

    def send(self, job: J) -> bool:
        """Give the worker a job (launching it if need be); False if it is gone."""
        self.launch()
        try:
            self.conn.send(job)
        except OSError:
            return False
        return True

    def receive(self, timeout: float | None = 0.0
                ) -> tuple[str, object] | Literal["timeout", "died"]:
        """The worker's next message, ``"timeout"`` if none comes within ``timeout`` seconds
        (None: wait), or ``"died"`` if its end is closed (or the message is unreadable)."""
        if not self.conn.poll(timeout):
            return "timeout"
        try:
            message = self.conn.recv()
        except (EOFError, OSError):
            return "died"
        except Exception as error:  # noqa: BLE001 - an unpicklable result, its crash message
            return ("crash", f"unreadable result ({type(error).__name__}: {error})")
        if message[0] == "ready":
            self.ready = True
            self.import_failures = tuple(message[2]) if len(message) > 2 else ()
            self._unlink_log()  # the worker has opened it: no file is left behind, whatever ends
        elif message[0] == "crash":
            return ("crash", with_tail(message[1], self.tail()))
        return message

    def tail(self) -> str:
        """The last lines the worker wrote (its log: :func:`log_tail`)."""
        return log_tail(self._log_fd)

    def _unlink_log(self) -> None:
        if self.log is not None:
            with contextlib.suppress(OSError):
                os.unlink(self.log)
            self.log = None

    def exit_code(self) -> int | None:
        """The exit code of the process, once it has ended (it is killed if it has not ended
        within a few seconds of its end of the socket pair closing); None if not running."""
        proc = self._proc
        if proc is None:
            return None
        if isinstance(proc, subprocess.Popen):
            with contextlib.suppress(subprocess.TimeoutExpired):
                return proc.wait(5.0)
            proc.kill()
            return proc.wait()
        proc.join(5.0)
        if proc.exitcode is None:
            proc.kill()
            proc.join()
        return proc.exitcode

    def died(self) -> str:
        """The crash message of a worker whose end closed (and stop it)."""
        what = "worker process died" if self.ready else "batch worker did not start"
        message = with_tail(f"{what} (exit code {self.exit_code()})", self.tail())
        self.stop()
        return message

    def kill(self) -> None:
        """Send the process SIGKILL if it is running (:meth:`stop` reaps it)."""
        proc = self._proc
        # (the exit status is read first: never a signal to a process id already reaped)
        if isinstance(proc, subprocess.Popen) and proc.poll() is None:
            with contextlib.suppress(OSError):
                proc.kill()
        elif proc is not None and not isinstance(proc, subprocess.Popen) and proc.exitcode is None:
            with contextlib.suppress(OSError):
                proc.kill()

    def stop(self) -> None:
        """Kill the process (if running) and reap it."""
        self.kill()
        proc, conn = self._proc, self.conn
        self._proc = self.conn = self.pid = None
        self.ready = False
        if isinstance(proc, subprocess.Popen):
            proc.wait()
        elif proc is not None:
            proc.join()
            proc.close()
        if conn is not None:
            conn.close()
        self._unlink_log()
        if self._log_fd is not None:
            with contextlib.suppress(OSError):
                os.close(self._log_fd)
            self._log_fd = None


class _Busy:
    """A job in a worker: its index and, once it started, its deadline."""

    __slots__ = ("index", "started", "deadline")

    def __init__(self, index: int, deadline: float | None) -> None:
        self.index = index
        self.started = False
        self.deadline = deadline


class LocalPool(Generic[J, R]):
    """A pool of up to ``jobs`` worker processes on this machine running ``execute``.

    Parameters
    ----------
    jobs : int, optional
        Largest number of workers (default: all cores); :meth:`run` uses no more workers
        than it has jobs.
    execute : callable
        ``execute(job) -> result``, a module-level function (pickled by reference), such as
        :func:`ratmotion.planning.batch.runner.execute`.
    preload : sequence of str
        Modules imported once, before any worker is forked (see the module docstring), after
        the module of ``execute``.
    clock : callable, optional
        Seconds on a monotonic clock that time limits are measured on (default
        :func:`time.perf_counter`).

    :meth:`start` launches the fork server without waiting; as a context manager, every
    worker is forked and ready on entry (so that :meth:`run` measures the jobs alone), and
    every worker is stopped on exit.  Not thread-safe: one :meth:`run` at a time.
    """

    #: Jobs a worker holds while more jobs wait than there are workers (the one it runs and
    #: the next ones, which it begins without waiting for this process).
    hold = 2

    def __init__(self, jobs: int | None = None, *, execute: Callable[[J], R],
                 preload: Sequence[str] = (), clock: Callable[[], float] = perf_counter) -> None:
        jobs = (os.cpu_count() or 1) if jobs is None else int(jobs)
        if jobs_problem(jobs):
            from ratmotion.errors import InvalidInputError

            raise InvalidInputError(jobs_problem(jobs))
        self.jobs = jobs
        self.clock = clock
        preload = tuple(dict.fromkeys((execute.__module__, *preload)))
        self._workers = [WorkerProcess(execute, preload, clock) for _ in range(jobs)]
        self._preload = preload

    def start(self) -> LocalPool[J, R]:
        """Launch the fork server of the workers (returns at once; see :func:`start_server`)."""
        start_server(self._preload)
        return self

    def __enter__(self) -> LocalPool[J, R]:
        try:
            for w in self._workers:
                w.launch()
            for w in self._workers:
                while not w.ready:
                    message = w.receive(max(0.0, w.launched + START_LIMIT - self.clock()))
                    if message in ("died", "timeout"):
                        from ratmotion.errors import BatchWorkerError

                        why = ("it ended" if message == "died"
                               else f"no answer within {START_LIMIT:g} s")
                        raise BatchWorkerError(with_tail(
                            f"batch worker did not start ({why})", w.tail()))
        except BaseException:
            self.close()
            raise
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    @property
    def import_failures(self) -> tuple[str, ...]:
        """Lines ``MODULE: Error: message`` of the preload modules that the running workers
        could not import (each once)."""
        return tuple(dict.fromkeys(f for w in self._workers for f in w.import_failures))

    @property
    def pids(self) -> tuple[int, ...]:
        """Process ids of the running workers."""
        return tuple(w.pid for w in self._workers if w.pid is not None)

    def close(self) -> None:
        """Stop every worker (all are sent SIGKILL before any is waited for)."""
        for w in self._workers:
            w.kill()
        for w in self._workers:
            w.stop()

    def run(self, jobs: Sequence[J], timeout: float | None = None,
            on_result: Callable[[int, Outcome[R]], None] | None = None) -> list[Outcome[R]]:
        """Outcomes of ``jobs`` in their order; ``on_result(i, outcome)`` as each finishes.

        ``min(pool size, len(jobs))`` workers take jobs in turn; while more jobs wait than
        there are workers, each worker holds :attr:`hold` jobs, and begins the next as soon as
        it ends one (no round trip to this process between jobs).  A job still running
        ``timeout`` seconds after its worker began it (its ``started`` message) is a
        ``("timeout", None)``; a worker that dies gives the job it runs a ``("crash",
        message)``; in both cases the worker is stopped (a job it held but had not begun goes
        back in line) and launched again for the next job.  If ``run`` ends early (an
        exception, e.g. KeyboardInterrupt, here or in ``on_result``), the workers still busy
        are stopped.
        """
        out: list[Outcome[R] | None] = [None] * len(jobs)
        todo = deque(range(len(jobs)))
        workers = self._workers[:max(1, min(len(self._workers), len(jobs)))]
        held: dict[WorkerProcess[J, R], deque[_Busy]] = {w: deque() for w in workers}

        def finish(w: WorkerProcess[J, R], outcome: Outcome[R]) -> None:
            i = held[w].popleft().index
            out[i] = outcome
            if on_result is not None:
                on_result(i, outcome)

        def replace(w: WorkerProcess[J, R], outcome: Outcome[R] | None = None) -> None:
            """Stop ``w``: the job it runs gets ``outcome`` (default: the crash message of its
            death), those it holds go back in line."""
            if outcome is None:
                outcome = ("crash", w.died())
            w.stop()
            finish(w, outcome)
            while held[w]:
                todo.appendleft(held[w].pop().index)

        def give(w: WorkerProcess[J, R]) -> None:
            """Jobs for ``w`` up to what it may hold."""
            while todo and len(held[w]) < (self.hold if len(todo) > len(workers) else 1):
                i = todo.popleft()
                if not w.send(jobs[i]):
                    if held[w]:  # it died holding jobs: the one it runs crashed
                        todo.appendleft(i)
                        replace(w)
                    else:  # it could not take its first job
                        w.stop()
                        held[w].append(_Busy(i, None))
                        finish(w, ("crash", "worker process unavailable"))
                    return
                # before its "ready" message, a worker has START_LIMIT from its launch
                held[w].append(_Busy(i, None if w.ready or held[w] else
                                     w.launched + START_LIMIT))

        try:
            while todo or any(held.values()):
                for w in workers:
                    give(w)
                busy = [w for w in workers if held[w]]
                deadlines = [held[w][0].deadline for w in busy
                             if held[w][0].deadline is not None]
                wait_for = None if not deadlines else min(max(0.0, min(deadlines) - self.clock()),
                                                          _LONGEST_WAIT)
                ready = set(wait([w.conn for w in busy], wait_for)) if busy else set()
                for w in busy:
                    while held[w] and w.conn in ready and w.conn.poll(0):
                        message = w.receive()
                        if message == "died":
                            replace(w)
                        elif message == "timeout":
                            break
                        elif message[0] == "ready":
                            held[w][0].deadline = None  # "started" follows: the job is there
                        elif message[0] == "started":
                            held[w][0].started = True
                            held[w][0].deadline = (None if timeout is None
                                                   else self.clock() + timeout)
                        else:
                            finish(w, message)
                now = self.clock()
                for w in workers:
                    job = held[w][0] if held[w] else None
                    if job is None or job.deadline is None or now < job.deadline:
                        continue
                    if w.conn.poll(0):
                        continue  # a message already there is read first
                    replace(w, ("timeout", None) if job.started
                            else ("crash", "batch worker did not start"))
        finally:
            for w in workers:  # interrupted: the jobs in flight are abandoned
                if held[w]:
                    w.stop()
        return out  # type: ignore[return-value]


if __name__ == "__main__":  # pragma: no cover - a worker that is a fresh Python
    _main()
