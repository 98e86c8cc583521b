"""Where job records live, and the one rule by which long work resumes.

A :class:`ResultStore` is a folder and a :class:`Layout`: how a job's record is read from
and written to that folder. Every kind of job resumes by the same rule
(:meth:`ResultStore.split`):

    a job is kept, not run again, iff its record is on disk and either its status is
    ``ok`` or failed records are kept (``retry_failed`` False).

Records are written by the driver only, atomically, as each job ends (a record on disk is
whole). Each kind of job has its layout, the folder format its results have on disk:

* episodes (:class:`EpisodeLayout`): ``episodes/<key>.json`` and ``timing/<key>.json``
  (:mod:`decentral.experiments.results`);
* training seeds: ``<algo>/seed<N>/`` with ``DONE`` (:mod:`decentral.learned.algorithms.seeds`);
* observability runs: ``<setting>/seed<N>/`` with ``summary.json``, or ``FAILED``
  (:mod:`decentral.studies.observability.run`).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Protocol

from decentral.experiments.jobs import Job
from decentral.experiments.results import episode_path, write_episode
from decentral.experiments.storage import read_json, write_text_atomic

Record = dict[str, Any]


class Layout(Protocol):
    """How one kind of job's records sit in a store's folder."""

    def read(self, root: Path, job: Any) -> Record | None:
        """The record of ``job`` under ``root``, or None when there is none (or one of
        another configuration, which then runs again)."""
        ...

    def write(self, root: Path, job: Any, record: Record) -> None:
        """Write ``record`` of ``job`` under ``root``: atomically, its done marker last."""
        ...


class EpisodeLayout:
    """Episodes: a row is its own record, in ``episodes/<key>.json`` (with its timing)."""

    def read(self, root: Path, job: Job) -> Record | None:
        path = episode_path(root, job.key)
        return read_json(path) if path.is_file() else None

    def write(self, root: Path, job: Job, record: Record) -> None:
        write_episode(root, record)


class FolderLayout:
    """A folder per job, ``<root>/<key>/``: the job's own files, then a marker written last
    by the driver: :attr:`marker` when it succeeded (its text :meth:`marker_text`), or
    ``FAILED`` holding the reason. A subclass names the marker and reads an ok record back
    (:meth:`ok_record`)."""

    marker = "DONE"
    failed_marker = "FAILED"

    def folder(self, root: Path, job: Job) -> Path:
        """The folder of ``job``: ``root/<key>``."""
        return Path(root) / job.key

    def read(self, root: Path, job: Job) -> Record | None:
        folder = self.folder(root, job)
        if (folder / self.marker).is_file() and (record := self.ok_record(folder, job)):
            return record
        if (folder / self.failed_marker).is_file():
            reason = (folder / self.failed_marker).read_text().strip()
            return {**job.failed(reason), "status": "failed", "reason": reason}
        return None

    def write(self, root: Path, job: Job, record: Record) -> None:
        folder = self.folder(root, job)
        if is_ok(record):
            write_text_atomic(folder / self.marker, self.marker_text(record))
            (folder / self.failed_marker).unlink(missing_ok=True)
        else:
            write_text_atomic(folder / self.failed_marker, f"{record.get('reason', '')}\n")

    def ok_record(self, folder: Path, job: Job) -> Record | None:
        """The record of a job whose marker is in ``folder``; None when it does not count
        (another configuration's run: it runs again)."""
        return {"status": "ok", "reason": ""}

    def marker_text(self, record: Record) -> str:
        """What the marker of an ok ``record`` holds."""
        return ""


def is_ok(record: Record) -> bool:
    """Whether a record is of a job that succeeded."""
    return record.get("status") == "ok"


@dataclass(frozen=True)
class ResultStore:
    """Job records in ``root`` laid out by ``layout``."""

    root: Path
    layout: Layout

    def load(self, job: Job) -> Record | None:
        """The record of ``job`` on disk, or None.

        Args:
            job: the job.

        Returns:
            Its record, or None when it has none here.
        """
        return self.layout.read(self.root, job)

    def save(self, job: Job, record: Record) -> None:
        """Write the record of ``job`` (atomically; the driver calls this as a job ends).

        Args:
            job: the job.
            record: what its run returned.
        """
        self.layout.write(self.root, job, record)

    def split(self, jobs: Sequence[Job], retry_failed: bool = False) -> Resume:
        """The resume rule: which of ``jobs`` are kept and which run.

        Args:
            jobs: every job of the run.
            retry_failed: run the failed jobs on disk again (else keep their records).

        Returns:
            The records kept, the jobs still to run (in order) and how many of those run
            again after failing.
        """
        kept: dict[str, Record] = {}
        retried = 0
        for job in jobs:
            record = self.load(job)
            if record is not None and kept_on_rerun(record, retry_failed):
                kept[job.key] = record
            elif record is not None:
                retried += 1
        return Resume(kept, [job for job in jobs if job.key not in kept], retried)


@dataclass(frozen=True)
class Resume:
    """What :meth:`ResultStore.split` found: ``kept`` records by key, the jobs ``todo``,
    and how many of those were ``retried`` (failed on disk, run again)."""

    kept: dict[str, Record]
    todo: list[Job]
    retried: int = 0


def kept_on_rerun(record: Record, retry_failed: bool) -> bool:
    """Whether a record written now would be kept by a rerun (the rule of
    :meth:`ResultStore.split`)."""
    return is_ok(record) or not retry_failed


__all__ = [
    "EpisodeLayout",
    "FolderLayout",
    "Layout",
    "Record",
    "ResultStore",
    "Resume",
    "is_ok",
    "kept_on_rerun",
]
