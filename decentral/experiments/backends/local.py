"""The local backend: episodes in this process, or in a pool of spawned worker processes.

Workers are spawned, not forked (fork is unsafe with torch's and MuJoCo's threads), and
ignore Ctrl-C: the parent handles it, keeps every row already back, cancels the jobs not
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

from decentral.experiments.backends.main_guard import check_main_guarded
from decentral.experiments.interrupts import sigint_held, sigint_ignored, worker_ignores_sigint
from decentral.experiments.jobs import failed_row, run_spec
from decentral.experiments.scenario import EpisodeSpec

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


def run_on_pool(
    pool: ProcessPoolExecutor, specs: Sequence[EpisodeSpec], finish: Callable[[dict], None]
) -> None:
    """Run every spec on ``pool``; call ``finish(row)`` here as rows arrive. A worker that
    died (killed, out of memory) gives a failed row for its spec. On Ctrl-C the rows
    already back are finished before the interrupt goes on."""
    pending = submit_all(pool, run_spec, specs)
    try:
        while pending:
            done, _ = wait(pending, return_when=FIRST_COMPLETED)
            with sigint_held():  # a row taken from pending is finished
                for future in done:
                    finish(_row(future, pending.pop(future)))
    except KeyboardInterrupt:
        with sigint_ignored():
            for future in pending:
                if future.done() and not future.cancelled() and future.exception() is None:
                    finish(future.result())
        raise


def _row(future: Future, spec: EpisodeSpec) -> dict[str, Any]:
    try:
        return future.result()
    except Exception as exc:  # a worker died (e.g. killed)
        return failed_row(spec, f"worker crashed: {type(exc).__name__}: {exc}")


def run_specs(
    specs: Sequence[EpisodeSpec], finish: Callable[[dict[str, Any]], None], workers: int = 1
) -> None:
    """Run every spec, serially with ``workers <= 1`` (or a single spec), else in a pool of
    ``workers`` spawned processes; call ``finish(row)`` here as rows arrive."""
    if workers <= 1 or len(specs) <= 1:
        for spec in specs:
            finish(run_spec(spec))
        return
    with spawn_pool(workers) as pool:
        run_on_pool(pool, specs, finish)
