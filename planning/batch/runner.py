"""Batch checks of many scene files: discovery, one result row per scene, process pools, Dask.

A batch runs one task (``check``, ``sweep`` or ``plan``) on every scene of a list (such as the
sorted list of :func:`~ratmotion.planning.batch.discovery.discover`) and returns one row per
scene, in the order of the list whatever the scheduling.  The task is the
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
  motion, ``motion`` the path of the motion JSON that the caller writes (``ratmotion batch
  --out DIR`` writes ``DIR/<row>/motion.json``), else None.

``seconds`` is the time the row took in its worker (loading the scene and running the task,
as the command's ``seconds_total``); the ``timeout`` counts from the moment a worker begins the
scene (start-up and imports of a worker are not counted); ``error`` holds the single-scene
command's problem lines joined by ``"; "`` (None when there is none); ``expect`` is the scene's
``[check] expect`` (check task only, else None).  A scene lacking the section its task needs
(``[motion]`` for check and sweep, ``[plan]`` for plan) is ``skipped``.

Every scene runs in a worker process (:mod:`ratmotion.planning.batch.workers`, running
:func:`execute`; never threads: python-fcl and OMPL hold the GIL); a scene that exceeds the
per-scene timeout gets its worker killed and replaced, a worker that dies gives an ``error``
row, and no scene's failure changes another's row.  With a Dask scheduler, the scene
file's bytes and those of the motion and mesh files it references (by relative path) are
shipped to the workers (no shared disk is assumed) and the rows are rewritten to name the
original paths, so that they equal the rows of the local pool.  Absolute ``file`` / ``mesh``
paths and files that a mesh references itself (e.g. glTF buffers) are not shipped: they need
a path shared by the workers.
"""

from __future__ import annotations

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
from typing import TYPE_CHECKING, Literal, TextIO, Union

from ratmotion.errors import InvalidInputError, RatmotionError
from ratmotion.planning.batch.discovery import parse_document, scene_references
from ratmotion.planning.batch.preload import preload_modules
from ratmotion.planning.batch.row_log import RowLog
from ratmotion.planning.batch.rows import (
    FIELDS,
    MOTION_DOC,
    NEEDS,
    PICTURE_NOTE,
    TASKS,
    VERDICTS,
    check_row,
    empty_row,
    error_text,
    plan_row,
    sweep_row,
)
from ratmotion.planning.batch.workers import LocalPool, Outcome, scratch_folder, timeout_problem

if TYPE_CHECKING:
    from distributed import Client

    from ratmotion.motions.planar import PlanarMotion
    from ratmotion.motions.spatial import SpatialMotion, SphericalMotion
    from ratmotion.planning.planner.keyframes import PlanProblem, PlanResult
    from ratmotion.planning.scene.types import Scene
    from ratmotion.planning.tasks.results import SceneCheck, SceneSweep

#: A scene's motion.
Motion = Union["PlanarMotion", "SpatialMotion", "SphericalMotion"]
#: Draws a scene's PNG in a worker: ``(scene, motion, title, plan) -> bytes | None``.
Renderer = Callable[["Scene", "Motion | None", str, "tuple[PlanProblem, PlanResult] | None"],
                    "bytes | None"]
#: A job of a worker: ``("path", task, scene path, renderer)`` or ``("ship", task, shipment,
#: renderer)`` (see :func:`execute`).
Job = Union[tuple[Literal["path"], str, str, "Renderer | None"],
            tuple[Literal["ship"], str, "Shipment", "Renderer | None"]]
#: What :func:`execute` returns: a row and its PNG (None without a renderer).
RowAndPicture = tuple[dict, Union[bytes, None]]

__all__ = [
    "FIELDS",
    "MOTION_DOC",
    "TASKS",
    "VERDICTS",
    "Motion",
    "Renderer",
    "Job",
    "Shipment",
    "BatchResult",
    "BatchInterrupted",
    "scene_row",
    "ship",
    "run_shipped",
    "execute",
    "preload_modules",
    "LocalPool",
    "local_pool",
    "run_dask",
    "run_batch",
    "mismatches",
    "batch_exit_code",
]



# --------------------------------------------------------------------------------------------
# the row of one scene (in process)


def _run_task(task: str, scene: Scene, row: dict, render: Renderer | None
              ) -> tuple[Motion | SceneCheck | SceneSweep | None, bytes | None]:
    """Run ``task`` on a loaded scene and fill ``row`` from its result; (what to draw: the
    check's or sweep's result, which holds its motion, or the plan's motion, or None; the
    plan's own picture or None).  :func:`_render` hands a check's or sweep's result to the
    renderer (its picture shows the collision or the swept region)."""
    if task == "check":
        from ratmotion.planning.tasks.results import check_scene

        check = check_scene(scene)
        check_row(row, check)
        return check, None
    if task == "sweep":
        from ratmotion.planning.tasks.results import sweep_scene

        sweep = sweep_scene(scene)
        sweep_row(row, sweep)
        return sweep, None
    from ratmotion.planning.planner.keyframes import plan_scene

    prob, result = plan_scene(scene)
    plan_row(row, result)
    return (result.motion or result.best_motion,
            _picture(render, scene, None, "", row, (prob, result)) if render else None)


def _row_and_picture(task: str, path: str, render: Renderer | None = None
                     ) -> RowAndPicture:
    """The row of one scene and, with a ``render``er, its PNG thumbnail; never raises."""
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
        return row, (_render(render, scene, None, f"{scene.name}: skipped", row)
                     if render else None)
    try:
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                motion, picture = _run_task(task, scene, row, render)
        except RatmotionError as error:  # the command's lines (ratmotion TASK --json)
            row.update(verdict="error", seconds=perf_counter() - t0,
                       error=error_text(file_prefixed(path, getattr(error, "problems",
                                                                     (str(error),)))))
            return row, (_render(render, scene, None, f"{scene.name}: error", row)
                         if render else None)
        row["seconds"] = perf_counter() - t0
        if render and picture is None:
            picture = _render(render, scene, motion, f"{scene.name}: {row['verdict']}", row)
    except Exception as error:  # noqa: BLE001 - a batch never loses a row
        row.update(verdict="error", seconds=perf_counter() - t0,
                   error=f"{path}: internal error in {task}: {type(error).__name__}: {error}")
        return row, None
    return row, picture


def _note(row: dict, what: str, error: BaseException) -> None:
    """Record in ``row`` (:data:`PICTURE_NOTE`, never reported as a field) why its picture
    is missing or lacks its motion."""
    line = f"{row['path']}: {what} ({type(error).__name__}: {error})".replace("\n", " ")
    row[PICTURE_NOTE] = f"{row[PICTURE_NOTE]}; {line}" if row.get(PICTURE_NOTE) else line


def _picture(render: Renderer, scene: Scene, motion: Motion | None, title: str, row: dict,
             plan: tuple[PlanProblem, PlanResult] | None = None) -> bytes | None:
    """``render(scene, motion, title, plan)``, or None when drawing fails: a missing picture
    never changes a row's verdict; why it is missing is recorded in the row (:func:`_note`)."""
    try:
        return render(scene, motion, title, plan)
    except Exception as error:  # noqa: BLE001 - recorded in the row
        _note(row, "picture not drawn", error)
        return None


def _render(render: Renderer, scene: Scene, motion: Motion | SceneCheck | SceneSweep | None,
            title: str, row: dict) -> bytes | None:
    """The thumbnail of a row whose scene loaded (None when drawing fails, recorded in the
    row); without ``motion``, the scene's own motion when it has one.  A check's or sweep's
    result in place of the motion is passed to the renderer as its fourth argument, with its
    motion as the second."""
    from ratmotion.planning.tasks.results import SceneCheck, SceneSweep

    if isinstance(motion, (SceneCheck, SceneSweep)):
        return _picture(render, scene, motion.motion, title, row, motion)
    if motion is None and scene.motion is not None and scene.body is not None:
        from ratmotion.planning.tasks.results import scene_motion

        try:  # a motion that cannot be made (an error row) leaves the scene alone to draw
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                motion, _ = scene_motion(scene)
        except RatmotionError:  # the row's own error says why
            motion = None
        except Exception as error:  # noqa: BLE001 - recorded in the row
            _note(row, "picture drawn without its motion", error)
            motion = None
    return _picture(render, scene, motion, title, row)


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


def _rewrite(value: object, old_prefix: str, new_prefix: str, old_full: str, new_full: str
             ) -> object:
    if isinstance(value, str):
        return value.replace(old_full, new_full).replace(old_prefix, new_prefix)
    return value


def run_shipped(task: str, shipment: Shipment, render: Renderer | None = None
                ) -> RowAndPicture:
    """Materialize a :class:`Shipment` in a temporary folder, compute its row there and name
    the original paths in it (the row equals the row computed on the original files)."""
    with tempfile.TemporaryDirectory(prefix="ratmotion-ship-", dir=scratch_folder()) as tmp:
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


def execute(job: Job) -> RowAndPicture:
    """Run a worker's job: ``("path", task, path, render)`` gives the row (and picture) of the
    scene file ``path`` (:func:`scene_row`), ``("ship", task, shipment, render)`` that of a
    :class:`Shipment` (:func:`run_shipped`).  The function that :class:`LocalPool` workers
    run."""
    kind, task, what, render = job
    if kind == "ship":
        return run_shipped(task, what, render)
    return _row_and_picture(task, what, render)


def local_pool(jobs: int | None = None, task: str | None = None,
               preload: Sequence[str] = ()) -> LocalPool[Job, RowAndPicture]:
    """A :class:`LocalPool` of ``jobs`` workers (default: all cores) running :func:`execute`,
    with the modules of ``task`` (default: every task;
    :func:`~ratmotion.planning.batch.preload.preload_modules`) and ``preload`` imported once."""
    return LocalPool(jobs, execute=execute, preload=preload_modules(task) + tuple(preload))


# --------------------------------------------------------------------------------------------
# Dask


_local = threading.local()


def _dask_execute(job: Job, timeout: float | None) -> Outcome[RowAndPicture]:
    """Run a job on a Dask worker; with a timeout, in a child process of the worker (one per
    worker thread, kept for the next jobs)."""
    if timeout is None:
        try:
            return "ok", execute(job)
        except Exception as error:  # noqa: BLE001 - never lose a row
            return "crash", f"{type(error).__name__}: {error}"
    pool = getattr(_local, "pool", None)
    if pool is None:
        pool = _local.pool = local_pool(1, job[1])
    return pool.run([job], timeout)[0]


def _dask_execute_many(jobs: Sequence[Job], timeout: float | None
                       ) -> list[Outcome[RowAndPicture]]:
    """Run a chunk of jobs on a Dask worker (one outcome per job, in order)."""
    return [_dask_execute(job, timeout) for job in jobs]


def run_dask(scheduler: str | Client, jobs: Sequence[Job], timeout: float | None = None,
             on_result: Callable[[int, Outcome[RowAndPicture]], None] | None = None,
             chunk: int | None = None) -> list[Outcome[RowAndPicture]]:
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
        raise InvalidInputError(f"scheduler: {scheduler}: invalid address ({error}; expected "
                                "tcp://HOST:PORT)") from None
    try:
        if chunk is None:
            threads = max(1, sum(client.nthreads().values()))
            chunk = max(1, min(16, len(jobs) // (4 * threads)))
        bounds = [(i, min(i + chunk, len(jobs))) for i in range(0, len(jobs), chunk)]
        tag = uuid.uuid4().hex
        futures = [client.submit(_dask_execute_many, list(jobs[i:j]), timeout,
                                 pure=False, key=f"ratmotion-batch-{tag}-{i}")
                   for i, j in bounds]
        chunks = {f.key: b for f, b in zip(futures, bounds)}
        out: list[Outcome[RowAndPicture] | None] = [None] * len(jobs)
        for future in as_completed(futures):
            i0, i1 = chunks[future.key]
            n = i1 - i0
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


def _outcome_row(task: str, label: str, outcome: Outcome[RowAndPicture],
                 timeout: float | None) -> RowAndPicture:
    """The row of a job's outcome: its own row, or a timeout or error row naming the scene."""
    status, value = outcome
    if status == "ok":
        return value
    row = empty_row(label)
    from ratmotion.planning.scene.loader import load_scene

    try:  # name and expect of a scene whose worker did not answer
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            scene = load_scene(label)
        row["name"] = scene.name
        if task == "check":
            row["expect"] = scene.check.expect
    except RatmotionError:  # an invalid scene: no name to give (its worker said more)
        pass
    except Exception as error:  # noqa: BLE001 - recorded in the row's error
        row["error"] = f"the scene does not load again ({type(error).__name__}: {error})"
    unread = f"; {row['error']}" if row["error"] else ""
    if status == "timeout":
        row.update(verdict="timeout", seconds=timeout,
                   error=f"{label}: timeout: no result within {timeout:g} s of the task's own "
                         f"start (measured from when its worker began the scene){unread}")
    else:
        row.update(verdict="error", error=f"{label}: {value}{unread}")
    return row, None


class BatchInterrupted(KeyboardInterrupt):
    """A batch stopped by Ctrl-C (a KeyboardInterrupt, also one raised by ``on_row``):
    ``rows`` are the rows finished (resumed ones included), in scene order; ``pictures`` the
    PNGs drawn for them in this run, by path; ``total`` the number of scenes; and
    ``rows_file`` the rows file that holds them (None without one).  Any other exception of
    a callback propagates as it is (the rows written so far stay in the rows file)."""

    def __init__(self, rows: Sequence[dict], total: int, rows_file: str | None,
                 pictures: dict | None = None) -> None:
        super().__init__(f"batch interrupted after {len(rows)} of {total} scenes")
        self.rows = tuple(rows)
        self.pictures = dict(pictures or {})
        self.total = total
        self.rows_file = rows_file


class _Progress:
    """Progress of a batch on ``stream``: a tqdm bar on a terminal, else one line per row
    (``done`` rows counted from the start: those resumed)."""

    def __init__(self, labels: Sequence[str], stream: TextIO | None, enabled: bool,
                 done: int = 0) -> None:
        self.labels = labels
        self.stream = stream if stream is not None else sys.stderr
        self.enabled = enabled
        self.count = done
        self.bar = None
        if enabled and hasattr(self.stream, "isatty") and self.stream.isatty():
            from tqdm import tqdm

            self.bar = tqdm(total=len(labels), initial=done, file=self.stream, unit="scene")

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


class _ShippedJobs(Sequence[Job]):
    """The jobs of a Dask batch, each shipment read only when its chunk is submitted."""

    def __init__(self, task: str, labels: Sequence[str], render: Renderer | None) -> None:
        self.task, self.labels, self.render = task, labels, render

    def __len__(self) -> int:
        return len(self.labels)

    def __getitem__(self, i: int | slice) -> Job | list[Job]:  # type: ignore[override]
        if isinstance(i, slice):
            return [self[k] for k in range(*i.indices(len(self)))]
        return ("ship", self.task, ship(self.labels[i]), self.render)


def run_batch(scenes: Iterable[str | os.PathLike], task: str = "check", *,
              pool: LocalPool[Job, RowAndPicture] | None = None, jobs: int | None = None,
              scheduler: str | Client | None = None, timeout: float | None = None,
              render: Renderer | None = None, progress: bool = False,
              stream: TextIO | None = None,
              rows_file: str | os.PathLike | RowLog | None = None, resume: bool = False,
              on_row: Callable[[dict, bytes | None], None] | None = None) -> BatchResult:
    """Run ``task`` on every scene of ``scenes``; one row per scene, in their order.

    Parameters
    ----------
    scenes : iterable of str or PathLike
        The scene files, such as :func:`~ratmotion.planning.batch.discovery.discover` finds
        them (a row's ``path`` is ``str(Path(scene))``).
    task : {"check", "sweep", "plan"}
    pool : LocalPool, optional
        The local workers (:func:`local_pool`; started or not); it stays open.
    jobs : int, optional
        Without ``pool`` and ``scheduler``: the size of the pool made for this batch
        (default: all cores; never more workers than scenes), closed at the end.
    scheduler : str or distributed.Client, optional
        A Dask scheduler address (``tcp://HOST:PORT``) or client instead of local workers:
        scenes are shipped as bytes.
    timeout : float, optional
        Per-scene limit in seconds from the scene's start in its worker; a scene exceeding it
        is ``timeout`` (its worker is replaced) and the batch goes on.
    render : Renderer, optional
        Draws a PNG of every scene that loads, ``render(scene, motion, title, plan) -> bytes``
        (``motion`` the scene's motion or None; ``plan`` the ``(problem, result)`` of a plan
        row, else None): ``BatchResult.pictures``.  It runs in the workers, so it is a
        module-level function (pickled by name), such as
        :func:`ratmotion.pictures.thumbnails.batch_picture`.
    progress : bool
        Report progress on ``stream`` (default stderr): a tqdm bar on a terminal, else one
        line per finished scene.
    rows_file : str, PathLike or RowLog, optional
        ``FILE.jsonl`` or ``FILE.csv`` (:mod:`ratmotion.planning.batch.row_log`): each row is
        appended and flushed as its scene finishes, and the file is rewritten sorted by path
        at the end.  An interrupted or failed batch leaves every finished row there.
    resume : bool
        With ``rows_file``: the scenes that already have a row in it are not run; their
        rows are taken from the file (so a resumed batch gives the rows of one run in one
        go, the ``seconds`` of the earlier run kept).
    on_row : callable, optional
        ``on_row(row, png)`` as each scene finishes, before its row is written (it may set
        the row's ``motion`` to the file it writes the motion to).

    Raises
    ------
    InvalidInputError
        ``task``, ``timeout``, ``jobs``, ``rows_file`` or ``resume`` out of range (the line
        names the argument).
    BatchInterrupted
        Ctrl-C (a KeyboardInterrupt, also from ``on_row``) during the batch; it holds the
        finished rows, which are also in ``rows_file``.  Another exception of ``on_row``
        propagates as it is.
    """
    if task not in TASKS:
        raise InvalidInputError(f"task: unknown {task!r} (expected one of {', '.join(TASKS)})")
    if timeout is not None:
        timeout = float(timeout)
        if timeout_problem(timeout):
            raise InvalidInputError(timeout_problem(timeout))
    if resume and rows_file is None:
        raise InvalidInputError("resume: needs rows_file (the rows file of the batch to go on "
                                "with)")
    if jobs is not None and pool is None and scheduler is None:
        from ratmotion.planning.batch.workers import jobs_problem

        if jobs_problem(int(jobs)):
            raise InvalidInputError(jobs_problem(int(jobs)))
    labels = [str(Path(scene)) for scene in scenes]
    log = (rows_file if isinstance(rows_file, RowLog) or rows_file is None
           else RowLog(rows_file, task=task, resume=resume))
    done = log.done if log is not None and resume else {}
    rows: list[dict | None] = [dict(done[label]) if label in done else None
                               for label in labels]
    todo = [i for i, row in enumerate(rows) if row is None]
    pictures: dict[str, bytes] = {}
    own = None
    bar = _Progress(labels, stream, progress, len(labels) - len(todo))

    def on_result(k: int, outcome: Outcome[RowAndPicture]) -> None:
        i = todo[k]
        row, png = _outcome_row(task, labels[i], outcome, timeout)
        if on_row is not None:
            on_row(row, png)
        rows[i] = row
        if log is not None:
            log.append(row)
        if png is not None:
            pictures[labels[i]] = png
        bar(i, row)

    try:
        if scheduler is None and pool is None and todo:
            own = pool = local_pool(None if jobs is None else min(int(jobs), len(todo)), task,
                                    () if render is None else (render.__module__,))
        if scheduler is not None and todo:  # shipped while the first chunks already run
            run_dask(scheduler, _ShippedJobs(task, [labels[i] for i in todo], render),
                     timeout, on_result)
        elif todo:
            pool.run([("path", task, labels[i], render) for i in todo], timeout, on_result)
    except KeyboardInterrupt:
        raise BatchInterrupted([r for r in rows if r is not None], len(labels),
                               None if log is None else str(log.path), pictures) from None
    finally:
        bar.close()
        if own is not None:
            own.close()
        if log is not None:
            log.close()
    if log is not None:
        log.finish(rows)
    return BatchResult(rows=tuple(rows), pictures=pictures, exit_code=batch_exit_code(rows),
                       task=task)
