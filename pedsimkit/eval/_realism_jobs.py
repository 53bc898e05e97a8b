"""The batches of realism runs, in this process or spread over worker processes (``realism --jobs``).

Every batch of a run (:class:`pedsimkit.eval._realism_sim.Batch`) is a world of its own with its
own generators, so the batches can run anywhere, in any order: the results are the same bit for
bit as in one process. Worker processes are started with the ``spawn`` method (no state of this
process is inherited: no numba or torch threads, no open files), each receives every scene once,
and the batches of all scenes are handed out largest first (longest batches of the densest scene
first), so that one long batch does not end up running alone while the other cores idle.

A worker ignores Ctrl-C once it has started (SIGINT reaches the whole foreground process group):
this process handles it, stops the workers and ends as interrupted. (A Ctrl-C in the second or so
while a worker process boots, before its first line of pedsimkit runs, may still print that
worker's KeyboardInterrupt traceback above the command's ``error: interrupted``; the exit status
is 130 either way.) An error in a batch is raised here as it was raised
there (a :class:`~pedsimkit.errors.PedsimkitError` keeps its one-line message); the other workers
are stopped at once.
"""

from __future__ import annotations

import multiprocessing
import os
import signal
import time
from collections.abc import Callable, Mapping
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from typing import Any

import numba

from pedsimkit.errors import ConfigError
from pedsimkit.eval._realism_sim import Batch, SceneRun
from pedsimkit.eval._realism_tracks import SceneTracks

__all__ = ["available_cores", "resolve_jobs", "run_batches"]

_SCENES: dict[str, SceneTracks] = {}
"""A worker's scenes, by the key of their run (set once when the worker starts)."""


def available_cores() -> int:
    """The cores this process may run on (its CPU affinity where the system tells, else the CPU count)."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # not on Linux
        return max(1, os.cpu_count() or 1)


def resolve_jobs(jobs: int) -> int:
    """The number of processes for ``jobs``: itself when positive, 0 for one per available core.

    Raises:
        ConfigError: ``jobs`` is negative.
    """
    if jobs < 0:
        raise ConfigError(f"jobs: must be >= 0 (0: one process per available core), got {jobs}")
    return jobs if jobs > 0 else available_cores()


def _start_worker(scenes: dict[str, SceneTracks]) -> None:
    # The parent handles Ctrl-C (a terminal sends it to every process of the group) and stops us.
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    # One worker per core: a worker's kernels on numba's whole thread pool oversubscribe the cores
    # (the five-scene default table on 2 cores: 209 s of wall with the pool, 150 s with one thread).
    numba.set_num_threads(1)
    _SCENES.update(scenes)


def _run_in_worker(key: str, batch: Batch) -> tuple[Any, float]:
    t0 = time.perf_counter()
    part = batch.run(_SCENES[key])
    return part, time.perf_counter() - t0


def run_batches(
    runs: Mapping[str, tuple[SceneTracks, SceneRun]],
    jobs: int,
    on_complete: Callable[[str, float], None],
) -> None:
    """Run every batch of ``runs`` (key -> (scene, its run)) and call ``on_complete(key, seconds)`` per run.

    Args:
        jobs: processes to use (>= 1); with 1, or a single batch in all, everything runs in this
            process, run after run, batch after batch.
        on_complete: called in this process as soon as a run has every batch's result (``seconds``:
            the wall time its batches took, summed); with several processes, in the order the runs
            complete.

    Raises:
        ConfigError: a worker process ended unexpectedly (killed, out of memory).
        Whatever a batch raised.
    """
    work = [(key, batch) for key, (_, run) in runs.items() for batch in run.batches]
    jobs = min(jobs, len(work))
    seconds = dict.fromkeys(runs, 0.0)
    if jobs <= 1:
        for key, (scene, run) in runs.items():
            for batch in run.batches:
                t0 = time.perf_counter()
                run.add(batch.index, batch.run(scene))
                seconds[key] += time.perf_counter() - t0
            on_complete(key, seconds[key])
        return
    work.sort(key=lambda item: -item[1].cost)  # largest first: the pool hands them out in this order
    executor = ProcessPoolExecutor(
        jobs,
        mp_context=multiprocessing.get_context("spawn"),
        initializer=_start_worker,
        initargs=({key: scene for key, (scene, _) in runs.items()},),
    )
    try:
        pending: dict[Future[tuple[Any, float]], tuple[str, Batch]] = {  # the first `jobs` start the workers
            executor.submit(_run_in_worker, key, batch): (key, batch) for key, batch in work
        }
        while pending:
            done, _ = wait(pending, return_when=FIRST_COMPLETED)
            for future in done:
                key, batch = pending.pop(future)
                try:
                    part, took = future.result()
                except BrokenProcessPool:
                    raise ConfigError(
                        "jobs: a worker process ended unexpectedly (killed, or out of memory?); "
                        "1 runs everything in this process"
                    ) from None
                run = runs[key][1]
                run.add(batch.index, part)
                seconds[key] += took
                if run.complete:
                    on_complete(key, seconds[key])
    except BaseException:
        _stop(executor)
        raise
    executor.shutdown(wait=True)


def _stop(executor: ProcessPoolExecutor) -> None:
    """End the workers now (not after their running batches), then the pool."""
    terminate = getattr(executor, "terminate_workers", None)  # Python >= 3.14
    if terminate is not None:
        terminate()
    else:
        # No public way before 3.14: the pool's own table of its worker processes.
        for process in list((getattr(executor, "_processes", None) or {}).values()):
            process.terminate()
    executor.shutdown(wait=True, cancel_futures=True)
