"""Batch throughput: scenes per second with 1, 2 and all cores, and through a Dask LocalCluster.

Generates ``--scenes`` (default 240) small planar scenes (a random convex body, 3 to 7
obstacles, a 4- to 6-pose motion), then runs ``ratmotion batch``'s
:func:`~ratmotion.planning.batch.runner.run_batch` on them with a started pool
(:func:`~ratmotion.planning.batch.runner.local_pool`) of 1, 2 and all cores, and through a
``distributed.LocalCluster(processes=True, threads_per_worker=1)`` with as many workers as
cores.  Start-up is excluded: pools and clusters are started, and every worker has imported
and run a warm-up batch, before the clock starts; the runs are interleaved, repeated
``--repeat`` times (the machine may be shared), and the best and the median time of each are
printed, with the ratios of the best times and of the medians.  Dask's worker profiler is
switched off (it samples every thread each 10 ms, taking the GIL from compute-bound tasks).
Every run must give the same rows (checked).

Targets: >= 1.8x from 1 to 2 cores; Dask within 1.3x of the local pool with the same number
of processes.  The machine's load average and the cores each run obtained (CPU seconds of its
workers and of this process per wall second) are printed: on a shared machine the ratios are
only as good as the cores obtained; scenes/s/core is the load-independent efficiency.

Part 2, the command as a user runs it (start-up included): ``ratmotion batch --jobs 1`` and
``--jobs 2`` on the first ``--command-scenes`` (default 100) of the scenes, as fresh processes,
interleaved, ``--repeat`` times (best and median); also the same command on one scene, whose
time S is the command's start-up (the main process, the workers' imports) and one scene.
Target: >= 1.8x from 1 to 2 jobs.  With the work W = T1 - S of the 1-job time T1, no pool of
2 can do better than ``(S + W) / (S + W / 2)``; that bound is printed beside the ratio (from
the best times, and from the medians), and the work W for which the bound would reach 1.8x
(``W >= 8 S``).

Run: ``.venv/bin/python benchmarks/bench_batch.py [--scenes N] [--repeat R] [--command-scenes M]``.
"""

from __future__ import annotations

import argparse
import contextlib
import os
import resource
import shutil
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path
from time import perf_counter

import numpy as np
import tomli_w

from ratmotion.planning.batch import runner as batch
from ratmotion.planning.batch.runner import run_batch

__all__ = ["main", "generate_scenes", "command_speedup"]


def _convex(rng: np.random.Generator, center, radius: float, k: int) -> list:
    a = np.sort(rng.uniform(0.0, 2 * np.pi, k))
    r = radius * rng.uniform(0.7, 1.0, k)
    pts = np.column_stack([center[0] + r * np.cos(a), center[1] + r * np.sin(a)])
    import shapely

    hull = shapely.convex_hull(shapely.MultiPoint(pts))
    return [list(map(float, p)) for p in np.asarray(hull.exterior.coords)[:-1]]


def generate_scenes(folder: Path, n: int, seed: int = 0) -> list[str]:
    """Write ``n`` small planar scenes into ``folder``; their paths."""
    rng = np.random.default_rng(seed)
    folder.mkdir(parents=True, exist_ok=True)
    paths = []
    for i in range(n):
        k = int(rng.integers(4, 7))
        x = np.linspace(0.5, 9.5, k)
        y = rng.uniform(1.0, 5.0, k)
        phi = np.cumsum(rng.uniform(0.0, 0.8, k))
        obstacles = []
        for _ in range(int(rng.integers(3, 8))):
            c = rng.uniform([0.5, 0.0], [9.5, 6.0])
            if rng.random() < 0.3:
                obstacles.append({"circle": {"center": c.tolist(),
                                             "radius": float(rng.uniform(0.05, 0.25))}})
            else:
                obstacles.append({"polygon": _convex(rng, c, float(rng.uniform(0.1, 0.35)), 6)})
        doc = {
            "format": "ratmotion-scene/1",
            "name": f"s{i:04d}",
            "workspace": {"bounds": [[0.0, 0.0], [10.0, 6.0]]},
            "body": {"polygon": _convex(rng, (0.0, 0.0), 0.35, 5)},
            "obstacles": obstacles,
            "motion": {"poses": np.column_stack([x, y, phi]).tolist()},
        }
        p = folder / f"s{i:04d}.toml"
        p.write_text(tomli_w.dumps(doc))
        paths.append(str(p))
    return paths


def _strip(rows):
    return [{k: v for k, v in r.items() if k != "seconds"} for r in rows]


def _cpu_seconds(pids) -> float:
    """User + system CPU seconds used so far by the processes ``pids`` (Linux /proc)."""
    tick = os.sysconf("SC_CLK_TCK")
    total = 0.0
    for pid in pids:
        try:
            with open(f"/proc/{pid}/stat") as fh:
                fields = fh.read().rsplit(")", 1)[1].split()
            total += (int(fields[11]) + int(fields[12])) / tick
        except (OSError, IndexError, ValueError):
            pass
    return total


def _timed(run, pids, times: list, cores: list) -> tuple:
    """Run once; record the wall time and the cores obtained (CPU seconds of the workers and
    of this process, which holds the Dask scheduler and client, per wall second)."""
    c0, p0 = _cpu_seconds(pids), sum(os.times()[:2])
    t0 = perf_counter()
    rows = run().rows
    wall = perf_counter() - t0
    times.append(wall)
    cores.append((_cpu_seconds(pids) - c0 + sum(os.times()[:2]) - p0) / wall)
    return rows


def _import_modules(names) -> None:
    """Import ``names`` (run on every Dask worker before the clock starts)."""
    import importlib

    for name in names:
        importlib.import_module(name)


def _adopt_orphans() -> bool:
    """Make this process the reaper of its descendants' orphans (Linux), so that the CPU time
    of processes that outlive a command (its workers' fork server) is counted; whether it is."""
    if not sys.platform.startswith("linux"):
        return False
    try:
        import ctypes

        return ctypes.CDLL(None, use_errno=True).prctl(36, 1) == 0  # PR_SET_CHILD_SUBREAPER
    except (OSError, AttributeError):
        return False


def _session_children(sid: int) -> list[int]:
    """This process's children in the session ``sid`` (Linux /proc)."""
    me, out = str(os.getpid()), []
    for entry in os.listdir("/proc"):
        if entry.isdigit():
            try:
                with open(f"/proc/{entry}/stat") as fh:
                    fields = fh.read().rsplit(")", 1)[1].split()
            except OSError:
                continue
            if fields[1] == me and int(fields[3]) == sid:
                out.append(int(entry))
    return out


def _command_run(argv: list[str], adopted: bool) -> tuple[float, float]:
    """Run a command (output discarded) in a session of its own; (wall seconds until the
    command has exited, CPU seconds of it and of all its descendants, the orphans among them
    reaped after the wall time is taken).  (With Linux's autogroup scheduling, a session of
    its own also gets its own share of the cores, as a command typed in a terminal does.)"""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = perf_counter()
    proc = subprocess.Popen(argv, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                            start_new_session=True)
    proc.wait()
    wall = perf_counter() - t0
    while adopted and (orphans := _session_children(proc.pid)):  # e.g. its fork server
        for pid in orphans:
            with contextlib.suppress(ChildProcessError):
                os.waitpid(pid, 0)
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    return wall, (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)


def command_speedup(paths: list[str], repeat: int) -> None:
    """Part 2: ``ratmotion batch`` as fresh processes with 1 and 2 jobs (start-up included)."""
    with tempfile.TemporaryDirectory(prefix="bench-batch-cmd-") as tmp:
        many, one = Path(tmp) / "many", Path(tmp) / "one"
        many.mkdir()
        one.mkdir()
        for p in paths:
            shutil.copy(p, many)
        shutil.copy(paths[0], one)
        cli = [sys.executable, "-m", "ratmotion.cli", "batch"]
        runs = {"1 scene, 1 job": cli + ["--jobs", "1", str(one)],
                f"{len(paths)} scenes, 1 job": cli + ["--jobs", "1", str(many)],
                f"{len(paths)} scenes, 2 jobs": cli + ["--jobs", "2", str(many)]}
        times: dict[str, list[tuple[float, float]]] = {name: [] for name in runs}
        adopted = _adopt_orphans()
        for _ in range(repeat):  # interleaved: the machine may be shared
            for name, argv in runs.items():
                times[name].append(_command_run(argv, adopted))
    print(f"ratmotion batch as a command (fresh processes, start-up included), load average "
          f"{', '.join(f'{x:.2f}' for x in os.getloadavg())}:")
    print(f"{'run':<22} {'best s':>8} {'median s':>9} {'cpu s (best)':>13}")
    best = {name: min(t) for name, t in times.items()}
    median = {name: statistics.median(w for w, _ in t) for name, t in times.items()}
    for name, t in times.items():
        print(f"{name:<22} {best[name][0]:8.3f} {median[name]:9.3f} {best[name][1]:13.3f}")
    single, jobs1, jobs2 = runs
    for label, start, t1, t2 in (("best", best[single][0], best[jobs1][0], best[jobs2][0]),
                                 ("median", median[single], median[jobs1], median[jobs2])):
        work = max(t1 - start, 0.0)
        bound = t1 / (start + work / 2)
        print(f"speed-up 1 -> 2 jobs (command, {label} times): {t1 / t2:.2f}x (target >= 1.8x); "
              f"start-up S = {start:.3f} s, work W = T1 - S = {work:.3f} s: at most "
              f"(S+W)/(S+W/2) = {bound:.2f}x; 1.8x needs W >= 8 S = {8 * start:.2f} s")


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--scenes", type=int, default=240)
    parser.add_argument("--repeat", type=int, default=3,
                        help="runs of each (best and median; default 3)")
    parser.add_argument("--command-scenes", type=int, default=100,
                        help="scenes of part 2, the command with 1 and 2 jobs (default 100; 0: skip)")
    args = parser.parse_args(argv)
    if args.scenes < 1:
        parser.error("--scenes must be >= 1")
    cores = os.cpu_count() or 1
    with tempfile.TemporaryDirectory(prefix="bench-batch-") as tmp:
        paths = generate_scenes(Path(tmp), args.scenes)
        print(f"{len(paths)} generated planar scenes, {cores} cores, load average "
              f"{', '.join(f'{x:.2f}' for x in os.getloadavg())}")
        import dask
        from distributed import Client, LocalCluster

        # compute-bound tasks: the worker's statistical profiler only steals the GIL
        dask.config.set({"distributed.worker.profile.enabled": False})
        counts = sorted({1, 2, cores})
        with contextlib.ExitStack() as stack:
            runs = {}
            for jobs in counts:
                pool = stack.enter_context(batch.local_pool(jobs, "check"))
                run_batch(paths[: 4 * jobs], pool=pool)  # warm-up (first geometry calls)
                runs[f"local {jobs}"] = (lambda pool=pool: run_batch(paths, pool=pool),
                                         pool.pids)
            cluster = stack.enter_context(LocalCluster(
                processes=True, threads_per_worker=1, n_workers=cores, dashboard_address=None))
            client = stack.enter_context(Client(cluster))
            client.run(_import_modules, batch.preload_modules("check"))
            run_batch(paths[: 4 * cores], scheduler=client)  # warm-up
            worker_pids = list(client.run(os.getpid).values())
            runs[f"dask {cores}"] = (lambda: run_batch(paths, scheduler=client), worker_pids)
            times = {name: [] for name in runs}
            obtained = {name: [] for name in runs}
            rows = {}
            for _ in range(args.repeat):  # interleaved: the machine may be shared
                for name, (run, pids) in runs.items():
                    rows[name] = _timed(run, pids, times[name], obtained[name])
        best = {name: int(np.argmin(times[name])) for name in runs}
        results = {name: (times[name][best[name]], rows[name]) for name in runs}
        median = {name: statistics.median(times[name]) for name in runs}
        got = {name: obtained[name][best[name]] for name in runs}
        verdicts = [r["verdict"] for r in results["local 1"][1]]
        print(f"verdicts: {statistics.multimode(verdicts)[0]} most common; "
              f"{verdicts.count('free')} free, {verdicts.count('collision')} collision, "
              f"{verdicts.count('undecided')} undecided, {verdicts.count('error')} error")
        reference = _strip(results["local 1"][1])
        for name, (_, rows) in results.items():
            assert _strip(rows) == reference, f"{name}: rows differ from the 1-core rows"
        print(f"{'run':<10} {'best s':>9} {'median s':>9} {'scenes/s':>10} {'cores obtained':>15} "
              f"{'scenes/s/core':>14}")
        for name, (secs, _) in results.items():
            rate = len(paths) / secs
            print(f"{name:<10} {secs:9.3f} {median[name]:9.3f} {rate:10.1f} {got[name]:15.2f} "
                  f"{rate / max(got[name], 1e-9):14.1f}")
        for label, t in (("best", {name: r[0] for name, r in results.items()}),
                         ("median", median)):
            s1, s2 = t["local 1"], t["local 2"]
            sl, sd = t[f"local {cores}"], t[f"dask {cores}"]
            print(f"{label} times: speed-up 1 -> 2 cores {s1 / s2:.2f}x (target >= 1.8x)"
                  + (f", 1 -> {cores} cores {s1 / sl:.2f}x" if cores > 2 else "")
                  + f"; Dask / local pool with {cores} processes {sd / sl:.2f} (target <= 1.3)")
        print(f"load average after: {', '.join(f'{x:.2f}' for x in os.getloadavg())}")
        if args.command_scenes > 0:
            command_speedup(paths[: args.command_scenes], args.repeat)
        if got["local 2"] < 1.8:
            print("note: the 2-core pool obtained fewer than 1.8 cores (other processes, or "
                  "the kernel's autogroup scheduling giving this session one share): the "
                  "speed-up is bounded by the cores obtained, see scenes/s/core")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
