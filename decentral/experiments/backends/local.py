"""The local backend: jobs in this process, or in a pool of spawned worker processes.

Workers are spawned, not forked (fork is unsafe with torch's and MuJoCo's threads), and
ignore Ctrl-C: the parent handles it, keeps every record already back, cancels the jobs not
started and ends the workers at once (:func:`spawn_pool`, :mod:`decentral.experiments.interrupts`).
"""

from __future__ import annotations

import contextlib
import multiprocessing
import os
import signal
import time
from collections.abc import Callable, Iterable, Iterator, Sequence
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from multiprocessing import resource_tracker
from pathlib import Path
from typing import Any

from decentral.experiments.backends import Finish, Update
from decentral.experiments.backends.main_guard import check_main_guarded
from decentral.experiments.interrupts import sigint_held, sigint_ignored, worker_ignores_sigint
from decentral.experiments.jobs import Job, Report

#: seconds a terminated worker gets to exit before it is killed
STOP_GRACE = 1.0


@contextlib.contextmanager
def _starting_processes() -> Iterator[None]:
    """:func:`sigint_held` around starting processes. multiprocessing's resource tracker,
    started on first need, unblocks SIGINT in this thread as it starts (processes started
    after it would get Ctrl-C in their start-up), so it is started before."""
    if os.name == "posix":
        resource_tracker.ensure_running()
    with sigint_held():
        yield


@contextlib.contextmanager
def spawn_pool(workers: int) -> Iterator[ProcessPoolExecutor]:
    """A pool of ``workers`` spawned processes that ignore Ctrl-C. Submit with
    :func:`submit_all`. Leaving the block by an exception (Ctrl-C included) cancels the
    jobs not started and ends the workers now, not after the running jobs; a script that
    would start workers from its unguarded top level is a ConfigError first."""
    check_main_guarded()
    with _starting_processes():
        pool = ProcessPoolExecutor(
            workers,
            mp_context=multiprocessing.get_context("spawn"),
            initializer=worker_ignores_sigint,
        )
    try:
        yield pool
        pool.shutdown()
    except BaseException:
        with sigint_ignored():
            stop(pool)
        raise


@contextlib.contextmanager
def spawn_manager() -> Iterator[Any]:
    """A spawned :class:`multiprocessing.managers.SyncManager` (for progress queues),
    started so that Ctrl-C cannot reach it during its start-up."""
    with _starting_processes():
        manager = multiprocessing.get_context("spawn").Manager()
    with manager:
        yield manager


def submit_all(
    pool: ProcessPoolExecutor, function: Callable[..., Any], items: Iterable[Any], *args: Any
) -> dict[Future, Any]:
    """``{future of function(item, *args): item}``. The pool spawns its workers as jobs are
    submitted, so they start here, with Ctrl-C held (they inherit it blocked)."""
    with _starting_processes():
        return {pool.submit(function, item, *args): item for item in items}


def stop(pool: ProcessPoolExecutor) -> None:
    """Cancel the jobs not started and end the workers and the processes they started:
    SIGTERM, SIGKILL after :data:`STOP_GRACE` seconds."""
    # the executor has no public list of its processes; CPython keeps them here
    processes = list((getattr(pool, "_processes", None) or {}).values())
    helpers = _descendants({p.pid for p in processes if p.pid is not None})
    pool.shutdown(wait=False, cancel_futures=True)
    for process in processes:
        process.terminate()
    for pid in helpers:
        with contextlib.suppress(OSError):
            os.kill(pid, signal.SIGTERM)
    deadline = time.monotonic() + STOP_GRACE
    for process in processes:
        process.join(max(0.0, deadline - time.monotonic()))
        if process.exitcode is None:
            process.kill()
            process.join(STOP_GRACE)


def _descendants(pids: set[int]) -> list[int]:
    """The processes started by ``pids`` and by those, read from ``/proc`` (Linux; none
    elsewhere). A worker stopped in its start-up may be running a helper (importing mujoco
    runs glfw's version check in a subprocess) that, orphaned, prints a BrokenPipeError."""
    parent_of = {}
    for stat in Path("/proc").glob("[0-9]*/stat"):
        with contextlib.suppress(OSError, ValueError, IndexError):
            # "pid (name) state ppid ...": the name may hold spaces and parentheses
            parent_of[int(stat.parent.name)] = int(stat.read_text().rpartition(")")[2].split()[1])
    found, frontier = [], set(pids)
    while frontier:
        frontier = {pid for pid, parent in parent_of.items() if parent in frontier}
        found += sorted(frontier)
    return found


def run_job(job: Job, root: str | None, report: Report | None) -> dict[str, Any]:
    """``job.run(root, report)``: what a worker runs (a module-level function pickles)."""
    return job.run(root, report)


def drain(report: Any, update: Update | None) -> None:
    """Hand every item waiting in ``report`` to ``update`` (a queue of multiprocessing, of
    Ray, or of this process)."""
    if report is None or update is None:
        return
    while True:
        try:
            item = report.get(block=False)
        except Exception:  # queue.Empty, or Ray's own Empty
            return
        update(item)


def run_on_pool(
    pool: ProcessPoolExecutor,
    jobs: Sequence[Job],
    finish: Finish,
    root: str | None = None,
    report: Any = None,
    update: Update | None = None,
) -> None:
    """Run every job on ``pool``; call ``finish(job, record)`` here as records arrive, and
    ``update`` with what the jobs put in ``report``. A worker that died (killed, out of
    memory) gives ``job.failed(reason)``. On Ctrl-C the records already back are finished
    before the interrupt goes on."""
    pending = submit_all(pool, run_job, jobs, root, report)
    try:
        while pending:
            done, _ = wait(pending, timeout=0.5 if update else None, return_when=FIRST_COMPLETED)
            drain(report, update)
            with sigint_held():  # a record taken from pending is finished
                for future in done:
                    job = pending.pop(future)
                    finish(job, _record(future, job))
    except KeyboardInterrupt:
        with sigint_ignored():
            for future, job in pending.items():
                if future.done() and not future.cancelled() and future.exception() is None:
                    finish(job, future.result())
        raise


def _record(future: Future, job: Job) -> dict[str, Any]:
    try:
        return future.result()
    except Exception as exc:  # a worker died (e.g. killed)
        return job.failed(f"worker crashed: {type(exc).__name__}: {exc}")


class _Direct:
    """A report that hands each item on at once (jobs run in this process)."""

    def __init__(self, update: Update) -> None:
        self.update = update

    def put(self, item: tuple[str, float, float | None, str]) -> None:
        self.update(item)


def run_jobs(
    jobs: Sequence[Job],
    finish: Finish,
    workers: int = 1,
    root: str | None = None,
    update: Update | None = None,
) -> None:
    """Run every job, serially with ``workers <= 1`` (or a single job), else in a pool of
    ``workers`` spawned processes; call ``finish(job, record)`` here as records arrive and
    ``update`` with the jobs' progress reports."""
    if workers <= 1 or len(jobs) <= 1:
        report = _Direct(update) if update is not None else None
        for job in jobs:
            finish(job, job.run(root, report))
        return
    with contextlib.ExitStack() as stack:
        manager = stack.enter_context(spawn_manager()) if update is not None else None
        pool = stack.enter_context(spawn_pool(workers))
        report = manager.Queue() if manager is not None else None
        run_on_pool(pool, jobs, finish, root, report, update)
