"""Batch checks of many scene files: discovery, one result row per scene, process pools, Dask.

A batch runs one task (``check``, ``sweep`` or ``plan``) on every scene found under the given
paths and returns one row per scene, sorted by path whatever the scheduling.  The task is the
library call of the command of the same name (:func:`ratmotion.planning.tasks.results.check_scene`,
:func:`~ratmotion.planning.tasks.results.sweep_scene`, :func:`ratmotion.planning.planner.keyframes.plan_scene`)
and its row is built from the result (:mod:`ratmotion.planning.batch.rows`).  Rows are plain
dicts with the fields of :data:`FIELDS`:

``path, name, verdict, t_free, t_hit, obstacle, lower, upper, gap, measure, clearance,
keyframes, motion, seconds, error, expect``

* check rows: ``verdict`` free | collision | undecided | timeout | error | skipped;
  ``clearance`` the certified lower bound of the clearance of a free motion;
* sweep rows: ok (converged) | undecided (refinement limit reached first; the bounds are still
  reported) | timeout | error | skipped;
* plan rows: the verdicts of ``ratmotion plan``, free (certified motion) | no_path | budget
  (keyframe budget spent without a certified motion) | timeout | error | skipped;
  ``keyframes`` the number of keyframes, ``clearance`` the certified clearance bound of the
  motion, ``motion`` the path of the motion JSON written under ``cmd_batch``'s ``--out DIR``
  (``DIR/<row>/motion.json``, None without ``--out``).

``seconds`` is the time the row took in its worker (loading the scene and running the task,
as the command's ``seconds_total``); ``--timeout`` counts from the moment a worker begins the
scene (start-up and imports of a worker are not counted); ``error`` holds the single-scene
command's problem lines joined by ``"; "`` (None when there is none); ``expect`` is the scene's
``[check] expect`` (check task only, else None).  A scene lacking the section its task needs
(``[motion]`` for check and sweep, ``[plan]`` for plan) is ``skipped``.

Every scene runs in a worker process (:mod:`ratmotion.planning.batch.workers`; never threads:
python-fcl and OMPL hold the GIL); a scene that exceeds the per-scene timeout gets its worker
killed and replaced, a worker that dies gives an
``error`` row, and no scene's failure changes another's row.  With a Dask scheduler, the scene
file's bytes and those of the motion and mesh files it references (by relative path) are
shipped to the workers (no shared disk is assumed) and the rows are rewritten to name the
original paths, so that they equal the rows of the local pool.  Absolute ``file`` / ``mesh``
paths and files that a mesh references itself (e.g. glTF buffers) are not shipped: they need
a path shared by the workers.
"""

from __future__ import annotations

import contextlib
import os
import sys
import tempfile
import threading
import uuid
import warnings
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from time import perf_counter
from typing import Any

from ratmotion.errors import InvalidInputError
from ratmotion.planning.batch.discovery import discover, parse_document, scene_references
from ratmotion.planning.batch.rows import (
    FIELDS,
    MOTION_DOC,
    NEEDS,
    TASKS,
    VERDICTS,
    check_row,
    empty_row,
    error_text,
    plan_row,
    sweep_row,
)
from ratmotion.planning.batch.workers import LocalPool, WorkerProcess, serve, timeout_problem

#: Draws a scene's PNG in a worker: ``(scene, motion, title, plan) -> bytes | None``.
Renderer = Callable[[Any, Any, str, "tuple | None"], "bytes | None"]

__all__ = [
    "FIELDS",
    "MOTION_DOC",
    "TASKS",
    "VERDICTS",
    "Shipment",
    "BatchResult",
    "scene_row",
    "ship",
    "run_shipped",
    "LocalPool",
    "run_dask",
    "run_batch",
    "mismatches",
    "batch_exit_code",
]

#: Modules a worker imports before its first scene, per task (start-up is paid once).
_PRELOAD = {
    "check": ("ratmotion.geometry.certify", "ratmotion.motions.interpolate",
              "ratmotion.motions.quartic"),
    "sweep": ("ratmotion.geometry.sweep", "ratmotion.motions.interpolate",
              "ratmotion.motions.quartic"),
    "plan": ("ratmotion.planning.planner.keyframes", "ratmotion.planning.planner.ompl_adapter"),
}


def _scratch() -> str | None:
    """Folder for short-lived files: /dev/shm (memory) when writable, else the default."""
    shm = "/dev/shm"
    return shm if os.path.isdir(shm) and os.access(shm, os.W_OK | os.X_OK) else None


# --------------------------------------------------------------------------------------------
# the row of one scene (in process)


def _run_task(task: str, scene: Any, row: dict, render: Renderer | None
              ) -> tuple[Any, bytes | None]:
    """Run ``task`` on a loaded scene and fill ``row`` from its result; (the motion to draw or
    None, the plan's own picture or None)."""
    if task == "check":
        from ratmotion.planning.tasks.results import check_scene

        check = check_scene(scene)
        check_row(row, check)
        return check.motion, None
    if task == "sweep":
        from ratmotion.planning.tasks.results import sweep_scene

        sweep = sweep_scene(scene)
        sweep_row(row, sweep)
        return sweep.motion, None
    from ratmotion.planning.planner.keyframes import plan_scene

    prob, result = plan_scene(scene)
    plan_row(row, result)
    return (result.motion or result.best_motion,
            _picture(render, scene, None, "", (prob, result)) if render else None)


def _row_and_picture(task: str, path: str, render: Renderer | None = None
                     ) -> tuple[dict, bytes | None]:
    """The row of one scene and, with a ``render``er, its PNG thumbnail; never raises."""
    from ratmotion.errors import RatmotionError
    from ratmotion.errors import file_prefixed
    from ratmotion.planning.scene.loader import SceneError, load_scene

    t0 = perf_counter()
    row = empty_row(path)
    if task not in TASKS:
        raise InvalidInputError(f"task: unknown {task!r} (expected one of {', '.join(TASKS)})")
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            scene = load_scene(path)
    except SceneError as error:
        row.update(verdict="error", error=error_text(error.problems),
                   seconds=perf_counter() - t0)
        return row, None
    except Exception as error:  # noqa: BLE001 - a batch never loses a row
        row.update(verdict="error", error=f"{path}: internal error: {type(error).__name__}: "
                                          f"{error}", seconds=perf_counter() - t0)
        return row, None
    row["name"] = scene.name
    if task == "check":
        row["expect"] = scene.check.expect
    need = NEEDS[task]
    if getattr(scene, need) is None:
        row.update(verdict="skipped", seconds=perf_counter() - t0,
                   error=f"{path}: {need}: missing section (skipped by task {task})")
        return row, (_render(render, scene, None, f"{scene.name}: skipped") if render else None)
    try:
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                motion, picture = _run_task(task, scene, row, render)
        except RatmotionError as error:  # the command's lines (ratmotion TASK --json)
            row.update(verdict="error", seconds=perf_counter() - t0,
                       error=error_text(file_prefixed(path, getattr(error, "problems",
                                                                     (str(error),)))))
            return row, (_render(render, scene, None, f"{scene.name}: error") if render else None)
        row["seconds"] = perf_counter() - t0
        if render and picture is None:
            picture = _render(render, scene, motion, f"{scene.name}: {row['verdict']}")
    except Exception as error:  # noqa: BLE001 - a batch never loses a row
        row.update(verdict="error", seconds=perf_counter() - t0,
                   error=f"{path}: internal error in {task}: {type(error).__name__}: {error}")
        return row, None
    return row, picture


def _picture(render: Renderer, scene: Any, motion: Any, title: str, plan: tuple | None = None
             ) -> bytes | None:
    """``render(scene, motion, title, plan)``, or None when drawing fails (a missing picture
    never changes a row)."""
    try:
        return render(scene, motion, title, plan)
    except Exception:  # noqa: BLE001 - a missing picture never changes a row
        return None


def _render(render: Renderer, scene: Any, motion: Any, title: str) -> bytes | None:
    """The thumbnail of a row whose scene loaded (None when drawing fails: a missing picture
    never changes a row); without ``motion``, the scene's own motion when it has one."""
    if motion is None and scene.motion is not None and scene.body is not None:
        try:  # a motion that cannot be made (an error row) leaves the scene alone to draw
            from ratmotion.planning.tasks.results import scene_motion

            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                motion, _ = scene_motion(scene)
        except Exception:  # noqa: BLE001
            motion = None
    return _picture(render, scene, motion, title)


def scene_row(task: str, path: str | os.PathLike) -> dict:
    """The result row of one scene file, computed in this process; never raises for any file
    content (invalid scenes give ``verdict = "error"`` with the loader's lines).

    Parameters
    ----------
    task : {"check", "sweep", "plan"}
    path : str or PathLike
        The scene file; the row's ``path`` is ``str(Path(path))``.
    """
    return _row_and_picture(task, str(Path(path)))[0]


# --------------------------------------------------------------------------------------------
# shipping scene files to workers without a shared disk


@dataclass(frozen=True)
class Shipment:
    """A scene file and the files it references, as bytes, for a worker without the disk.

    ``entries`` are ``(relative path, bytes or None)`` under a mirror root (None: a
    directory); ``scene`` is the scene's relative path there; ``label`` the original path and
    ``origin`` the absolute folder of the scene on the sending machine.
    """

    label: str
    scene: str
    entries: tuple[tuple[str, bytes | None], ...] = field(repr=False)
    origin: str = ""


def _read_entry(path: Path) -> tuple[bool, bytes | None]:
    try:
        if path.is_dir():
            return True, None
        if path.is_file():
            return True, path.read_bytes()
    except OSError:
        pass
    return False, None


def ship(label: str) -> Shipment:
    """Collect a scene file's bytes and those of its relative ``[motion] file`` and ``mesh``
    files (missing ones are left out, so that the worker reports them as the loader would)."""
    scene_path = Path(label)
    scene_ok, scene_data = _read_entry(scene_path)
    refs: list[str] = []
    if scene_data is not None and (b"file" in scene_data or b"mesh" in scene_data):
        refs = scene_references(parse_document(scene_path))
    found = []
    for ref in refs:
        if not ref or os.path.isabs(ref) or "\x00" in ref:
            continue
        p = scene_path.parent / ref
        ok, data = _read_entry(p)
        if ok:
            found.append((os.path.abspath(p), data))
    scene_abs = os.path.abspath(scene_path)
    root = os.path.commonpath([os.path.dirname(scene_abs)]
                              + [os.path.dirname(a) for a, _ in found])
    entries = [(os.path.relpath(a, root), d) for a, d in found]
    if scene_ok:
        entries.insert(0, (os.path.relpath(scene_abs, root), scene_data))
    return Shipment(label=str(scene_path), scene=os.path.relpath(scene_abs, root),
                    entries=tuple(entries), origin=os.path.dirname(scene_abs))


def _rewrite(value: Any, old_prefix: str, new_prefix: str, old_full: str, new_full: str) -> Any:
    if isinstance(value, str):
        return value.replace(old_full, new_full).replace(old_prefix, new_prefix)
    return value


def run_shipped(task: str, shipment: Shipment, render: Renderer | None = None
                ) -> tuple[dict, bytes | None]:
    """Materialize a :class:`Shipment` in a temporary folder, compute its row there and name
    the original paths in it (the row equals the row computed on the original files)."""
    with tempfile.TemporaryDirectory(prefix="ratmotion-ship-", dir=_scratch()) as tmp:
        root = Path(tmp) / "root"
        root.mkdir()
        for rel, data in shipment.entries:
            target = root / rel
            if data is None:
                target.mkdir(parents=True, exist_ok=True)
            else:
                target.parent.mkdir(parents=True, exist_ok=True)
                target.write_bytes(data)
        local = root / shipment.scene
        row, picture = _row_and_picture(task, str(local), render)
    # the scene's own path as given, then resolved paths (the loader makes them absolute)
    new_prefix = shipment.origin.rstrip(os.sep) + os.sep
    old_prefix = str(local.parent) + os.sep
    row = {k: _rewrite(v, old_prefix, new_prefix, str(local), shipment.label)
           for k, v in row.items()}
    row["path"] = shipment.label
    return row, picture


# --------------------------------------------------------------------------------------------
# worker processes


def _execute(job: tuple) -> tuple[dict, bytes | None]:
    """Run a job ``("path", task, label, render)`` or ``("ship", task, shipment, render)``."""
    kind, task, what, render = job
    if kind == "ship":
        return run_shipped(task, what, render)
    return _row_and_picture(task, what, render)


def _preload(tasks: Iterable[str] = TASKS) -> None:
    """Import what the rows of ``tasks`` need, so that start-up is paid once per worker."""
    import importlib

    names = ["ratmotion.planning.scene.loader", "ratmotion.planning.tasks.results",
             "ratmotion.planning.scene.convert", "ratmotion.motions.motion_json"]
    for task in tasks:
        names += [n for n in _PRELOAD.get(task, ()) if n not in names]
    for name in names:
        with contextlib.suppress(Exception):
            importlib.import_module(name)


def _child_main(tasks: Sequence[str] = TASKS) -> None:  # pragma: no cover - in the worker
    """A worker process of :class:`~ratmotion.planning.batch.workers.LocalPool` (its command line)."""
    serve(_execute, lambda: _preload(tasks))


# --------------------------------------------------------------------------------------------
# Dask


_local = threading.local()


def _dask_execute(job: tuple, timeout: float | None) -> tuple[str, Any]:
    """Run a job on a Dask worker; with a timeout, in a child process of the worker."""
    if timeout is None:
        try:
            return "ok", _execute(job)
        except Exception as error:  # noqa: BLE001 - never lose a row
            return "crash", f"{type(error).__name__}: {error}"
    runner = getattr(_local, "runner", None)
    if runner is None:
        runner = _local.runner = WorkerProcess()
    return runner.call(job, timeout)


def _dask_execute_many(jobs: Sequence[tuple], timeout: float | None) -> list[tuple[str, Any]]:
    """Run a chunk of jobs on a Dask worker (one outcome per job, in order)."""
    return [_dask_execute(job, timeout) for job in jobs]


def run_dask(scheduler: Any, jobs: Sequence[tuple], timeout: float | None = None,
             on_result: Callable[[int, tuple], None] | None = None,
             chunk: int | None = None) -> list[tuple[str, Any]]:
    """Outcomes of ``jobs`` computed on a Dask cluster, in their order.

    ``scheduler`` is an address ``tcp://HOST:PORT`` or a ``distributed.Client``.  Jobs are
    sent in chunks of ``chunk`` (default: about 4 chunks per worker thread, at most 16 jobs)
    to amortize Dask's per-task overhead; a worker failure gives error rows for its chunk
    (after Dask's own retries).
    """
    from distributed import Client, as_completed

    own = not hasattr(scheduler, "submit")
    try:
        client = Client(scheduler, timeout="15s") if own else scheduler
    except ValueError as error:  # e.g. no port: "missing port number in address"
        raise InvalidInputError(f"--scheduler: {scheduler}: invalid address ({error}; expected "
                                "tcp://HOST:PORT)") from None
    try:
        if chunk is None:
            threads = max(1, sum(client.nthreads().values()))
            chunk = max(1, min(16, len(jobs) // (4 * threads)))
        starts = list(range(0, len(jobs), chunk))
        tag = uuid.uuid4().hex
        futures = [client.submit(_dask_execute_many, list(jobs[i:i + chunk]), timeout,
                                 pure=False, key=f"ratmotion-batch-{tag}-{i}")
                   for i in starts]
        first = {f.key: i for f, i in zip(futures, starts)}
        out: list = [None] * len(jobs)
        for future in as_completed(futures):
            i0 = first[future.key]
            n = min(chunk, len(jobs) - i0)
            try:
                outcomes = future.result()
            except Exception as error:  # noqa: BLE001 - e.g. KilledWorker: never lose a row
                outcomes = [("crash", f"worker failed ({type(error).__name__}: {error})")] * n
            for k, outcome in enumerate(outcomes):
                out[i0 + k] = outcome
                if on_result is not None:
                    on_result(i0 + k, outcome)
            future.release()
        return out
    finally:
        if own:
            client.close()


# --------------------------------------------------------------------------------------------
# batch


@dataclass(frozen=True)
class BatchResult:
    """Rows (sorted by path), PNG thumbnails by path (with rendering), and the exit code."""

    rows: tuple[dict, ...]
    pictures: dict
    exit_code: int
    task: str

    @property
    def mismatches(self) -> list[dict]:
        """Rows whose verdict differs from their ``expect``."""
        return mismatches(self.rows)


def mismatches(rows: Iterable[dict]) -> list[dict]:
    """Rows with an ``expect`` that their verdict (other than skipped) does not meet."""
    return [r for r in rows if r.get("expect") is not None and r["verdict"] != "skipped"
            and r["verdict"] != r["expect"]]


def batch_exit_code(rows: Sequence[dict]) -> int:
    """2 if any scene is invalid; else 1 if any verdict mismatches its ``expect``, or is
    collision, undecided or timeout without an ``expect``; else 0 (skipped rows never count)."""
    if any(r["verdict"] == "error" for r in rows):
        return 2
    if mismatches(rows):
        return 1
    if any(r["verdict"] in ("collision", "undecided", "timeout", "no_path", "budget") and r.get("expect") is None
           for r in rows):
        return 1
    return 0


def _outcome_row(task: str, label: str, outcome: tuple[str, Any], timeout: float | None
                 ) -> tuple[dict, bytes | None]:
    status, value = outcome
    if status == "ok":
        return value
    row = empty_row(label)
    try:  # name and expect of a scene whose worker did not answer
        from ratmotion.planning.scene.loader import load_scene

        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            scene = load_scene(label)
        row["name"] = scene.name
        if task == "check":
            row["expect"] = scene.check.expect
    except Exception:  # noqa: BLE001
        pass
    if status == "timeout":
        row.update(verdict="timeout", seconds=timeout,
                   error=f"{label}: timeout: no result within {timeout:g} s of the task's own "
                         f"start (measured from when its worker began the scene)")
    else:
        row.update(verdict="error", error=f"{label}: {value}")
    return row, None


class _Progress:
    def __init__(self, labels: Sequence[str], stream: Any, enabled: bool) -> None:
        self.labels = labels
        self.stream = stream if stream is not None else sys.stderr
        self.enabled = enabled
        self.count = 0
        self.bar = None
        if enabled and hasattr(self.stream, "isatty") and self.stream.isatty():
            from tqdm import tqdm

            self.bar = tqdm(total=len(labels), file=self.stream, unit="scene")

    def __call__(self, i: int, row: dict) -> None:
        self.count += 1
        if not self.enabled:
            return
        if self.bar is not None:
            self.bar.update(1)
            self.bar.set_postfix_str(f"{Path(self.labels[i]).name}: {row['verdict']}")
        else:
            print(f"[{self.count}/{len(self.labels)}] {self.labels[i]}: {row['verdict']}",
                  file=self.stream, flush=True)

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()


class _ShippedJobs(Sequence):
    """The jobs of a Dask batch, each shipment read only when its chunk is submitted."""

    def __init__(self, task: str, labels: Sequence[str], render: Renderer | None) -> None:
        self.task, self.labels, self.render = task, labels, render

    def __len__(self) -> int:
        return len(self.labels)

    def __getitem__(self, i):
        if isinstance(i, slice):
            return [self[k] for k in range(*i.indices(len(self)))]
        return ("ship", self.task, ship(self.labels[i]), self.render)


def run_batch(paths: Iterable[str | os.PathLike], task: str = "check", *,
              jobs: int | None = None, scheduler: Any = None, timeout: float | None = None,
              render: Renderer | None = None, progress: bool = False, stream: Any = None,
              pool: LocalPool | None = None) -> BatchResult:
    """Run ``task`` on every scene under ``paths``; one row per scene, sorted by path.

    Parameters
    ----------
    paths : iterable of str or PathLike
        See :func:`~ratmotion.planning.batch.discovery.discover`.
    task : {"check", "sweep", "plan"}
    jobs : int, optional
        Local worker processes (default: all cores); ignored with ``scheduler`` or ``pool``.
    scheduler : str or distributed.Client, optional
        A Dask scheduler address (``tcp://HOST:PORT``) or client: scenes are shipped as bytes.
    timeout : float, optional
        Per-scene limit in seconds; a scene exceeding it is ``timeout`` (its worker is
        replaced) and the batch goes on.
    render : Renderer, optional
        Draws a PNG of every scene that loads, ``render(scene, motion, title, plan) -> bytes``
        (``motion`` the scene's motion or None; ``plan`` the ``(problem, result)`` of a plan
        row, else None): ``BatchResult.pictures``.  It runs in the workers, so it is a
        module-level function (pickled by name), such as
        :func:`ratmotion.pictures.thumbnails.batch_picture`.
    progress : bool
        Report progress on ``stream`` (default stderr): a tqdm bar on a terminal, else one
        line per finished scene.
    pool : LocalPool, optional
        An already started pool to use.
    """
    if task not in TASKS:
        raise InvalidInputError(f"--task: unknown {task!r} (expected one of {', '.join(TASKS)})")
    if timeout is not None:
        timeout = float(timeout)
        if timeout_problem(timeout):
            raise InvalidInputError(timeout_problem(timeout))
    labels = discover(paths)
    rows: list = [None] * len(labels)
    pictures: dict = {}
    bar = _Progress(labels, stream, progress)

    def on_result(i: int, outcome: tuple) -> None:
        row, png = _outcome_row(task, labels[i], outcome, timeout)
        rows[i] = row
        if png is not None:
            pictures[labels[i]] = png
        bar(i, row)

    try:
        if scheduler is not None:  # shipped while the first chunks already run
            work = _ShippedJobs(task, labels, render)
            run_dask(scheduler, work, timeout, on_result)
        else:
            work = [("path", task, label, render) for label in labels]
            if pool is not None:
                pool.run(work, timeout, on_result)
            elif labels:
                with LocalPool(min(jobs or os.cpu_count() or 1, len(labels)), (task,)) as own:
                    own.run(work, timeout, on_result)
    finally:
        bar.close()
    return BatchResult(rows=tuple(rows), pictures=pictures, exit_code=batch_exit_code(rows),
                       task=task)


if __name__ == "__main__":  # pragma: no cover
    _child_main()
