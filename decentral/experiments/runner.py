"""Run many jobs: keep the finished ones, run the rest on a backend, record each as it ends.

The one runner of long work: episode sweeps (:mod:`decentral.experiments.sweep`),
training seeds (:mod:`decentral.learned.algorithms.seeds`) and the observability study
(:mod:`decentral.studies.observability.sweep`) all run their
:class:`~decentral.experiments.jobs.Job` objects through :func:`run_jobs`. Which jobs are
kept is the store's one rule (:meth:`~decentral.experiments.store.ResultStore.split`);
where jobs run is the backend's business (:mod:`decentral.experiments.backends`); what is
shown is :mod:`decentral.experiments.progress`.

Ctrl-C stops the workers and raises :func:`~decentral.errors.interrupted` with the counts of
jobs a rerun keeps and those left to run; every record that came back is written first.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

from decentral.errors import interrupted
from decentral.experiments.backends import get_backend
from decentral.experiments.backends.main_guard import check_main_guarded
from decentral.experiments.execution import Execution
from decentral.experiments.interrupts import sigint_held
from decentral.experiments.jobs import Job
from decentral.experiments.progress import Progress
from decentral.experiments.store import Record, ResultStore, Resume, is_ok, kept_on_rerun


def refuse_unguarded(execution: Execution, jobs: int) -> None:
    """A ConfigError when local worker processes would start from a script's unguarded top
    level (:func:`~decentral.experiments.backends.main_guard.check_main_guarded`); call it
    before making any folder.

    Args:
        execution: how the jobs run.
        jobs: how many jobs there are at most.
    """
    if execution.backend == "local" and execution.processes(jobs) > 1:
        check_main_guarded()


def run_jobs(
    jobs: Sequence[Job],
    execution: Execution,
    store: ResultStore | None = None,
    progress: Progress | None = None,
    retry_failed: bool = False,
    prepare: Callable[[], dict[str, Any]] | None = None,
) -> dict[str, Record]:
    """Run the jobs ``store`` does not keep; return every job's record by key.

    Args:
        jobs: the jobs, keys unique.
        execution: the backend, workers (0: all cores, at most one per job to run) and
            Ray options.
        store: where records are kept and written (None: nothing is kept or written).
        progress: called with the events of :mod:`decentral.experiments.progress`.
        retry_failed: run the failed jobs in ``store`` again (default: keep them).
        prepare: called first, under the same Ctrl-C handling (an episode sweep moves
            superseded episodes and writes its provenance); what it returns is added to
            the first progress event.

    Returns:
        ``{key: record}`` of the jobs kept and run.
    """
    refuse_unguarded(execution, len(jobs))
    records: dict[str, Record] = {}
    resume: Resume | None = None

    def finish(job: Job, record: Record) -> None:
        with sigint_held():  # a record counted as kept is on disk
            records[job.key] = record
            if store is not None:
                store.save(job, record)
        if progress is not None:
            progress(record if record.get("key") == job.key else {**record, "key": job.key})

    def update(item: tuple[str, float, float | None, str]) -> None:
        key, completed, total, info = item
        progress({"update": key, "completed": completed, "total": total, "info": info})

    try:
        counts = prepare() if prepare is not None else {}
        resume = store.split(jobs, retry_failed) if store is not None else Resume({}, list(jobs))
        records.update(resume.kept)
        if progress is not None:
            failed = sum(1 for record in records.values() if not is_ok(record))
            progress({"skipped": len(resume.kept), "total": len(jobs),
                      "finished": len(records) - failed, "failed": failed,
                      "retried": resume.retried, **counts})  # fmt: skip
        wants = progress is not None and getattr(progress, "updates", False)
        root = str(store.root) if store is not None else None
        get_backend(execution.backend)(
            resume.todo, finish, execution.processes(len(resume.todo)), root,
            update if wants else None, **execution.options(),
        )  # fmt: skip
    except KeyboardInterrupt:
        kept = _kept(jobs, store, resume, records, retry_failed)
        raise interrupted(kept, len(jobs) - kept) from None
    return records


def _kept(
    jobs: Sequence[Job],
    store: ResultStore | None,
    resume: Resume | None,
    records: dict[str, Record],
    retry_failed: bool,
) -> int:
    """How many of ``jobs`` a rerun keeps, after Ctrl-C: the records kept and those written
    since (read from the store if it came before they were known); none without a store."""
    if store is None:
        return 0
    if resume is None:
        return len(store.split(jobs, retry_failed).kept)
    ran = [records[j.key] for j in resume.todo if j.key in records]
    return len(resume.kept) + sum(kept_on_rerun(r, retry_failed) for r in ran)


__all__ = ["refuse_unguarded", "run_jobs"]
