"""Jobs: the unit of long work that every backend runs and every result store keeps.

A :class:`Job` has a ``key`` (its resume key: a name a result store turns into a file or
folder) and ``run(scratch, report)``, which never raises and returns a *record*: a plain,
JSON-able dict with at least ``status`` (``"ok"`` or ``"failed"``) and ``reason``. Episodes
(:class:`EpisodeJob`, here), training seeds (:mod:`decentral.learned.algorithms.seeds`) and
observability-study runs (:mod:`decentral.studies.observability.run`) are jobs.

An episode's record is its row: a plain dict: the spec's identifying fields, then the
episode's result (metrics, distance trace, reason and ``traceback`` if it failed) and its
wall-clock ``timing``.
:func:`run_spec` never raises: an episode that cannot start, or whose controller raises,
comes back as a failed row, so one bad episode never stops a sweep.
"""

from __future__ import annotations

import contextlib
import time
import traceback
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Protocol, runtime_checkable

from decentral.control.observability import OBSERVATION_SETS, ObservationSet
from decentral.control.specs import build_team
from decentral.errors import DecentralError
from decentral.experiments.scenario import EpisodeSpec


class Report(Protocol):
    """Where a running job puts ``(key, completed, total, info)`` as it goes (a queue: a
    worker's puts reach the driver's progress view)."""

    def put(self, item: tuple[str, float, float | None, str]) -> None: ...


@runtime_checkable
class Job(Protocol):
    """One piece of long work: run anywhere, kept by a result store under its ``key``."""

    @property
    def key(self) -> str:
        """The job's resume key: unique among the jobs of one store, file-safe (letters,
        digits, ``-_.+``; ``/`` separates folders)."""
        ...

    def run(self, scratch: str | None = None, report: Report | None = None) -> dict[str, Any]:
        """Do the work; never raises.

        Args:
            scratch: the folder the job writes its files under (its store's root, or a
                worker's scratch folder whose files a backend brings back); None for a job
                that writes none.
            report: where to put progress, or None.

        Returns:
            The job's record: JSON-able, with ``status`` ("ok" or "failed") and ``reason``.
        """
        ...

    def failed(self, reason: str) -> dict[str, Any]:
        """The record of this job when it produced none (its worker died).

        Args:
            reason: one line saying why.

        Returns:
            A record with ``status="failed"`` and ``reason``.
        """
        ...


def one_line(exc: BaseException) -> str:
    """``"Type: message"`` on one line: a failed record's reason."""
    return " ".join(f"{type(exc).__name__}: {exc}".split())


def spec_row(spec: EpisodeSpec) -> dict[str, Any]:
    """The identifying fields every row of ``spec`` starts with."""
    return {
        "key": spec.key,
        "controller": spec.controller,
        "condition": spec.condition,
        "target_label": spec.target_label,
        "repetition": spec.repetition,
        "spec": spec.identity(),
    }


def failed_row(spec: EpisodeSpec, reason: str) -> dict[str, Any]:
    """A row for an episode that produced no result (it could not start, or its worker died)."""
    return {**spec_row(spec), "status": "failed", "reason": reason, "metrics": None}


@contextlib.contextmanager
def _observation_sets(sets: Sequence[ObservationSet]) -> Iterator[None]:
    """The spec's observation sets registered while the episode runs, then the previous ones
    put back: a spawned worker lacks those its parent registered, the parent keeps its own."""
    missing = object()
    previous = {s.name: OBSERVATION_SETS.get(s.name, missing) for s in sets}
    OBSERVATION_SETS.update({s.name: s for s in sets})
    try:
        yield
    finally:
        for name, before in previous.items():
            if before is missing:
                OBSERVATION_SETS.pop(name, None)
            else:
                OBSERVATION_SETS[name] = before


def _format(exc: BaseException) -> str:
    return "".join(traceback.format_exception(type(exc), exc, exc.__traceback__))


def run_spec(spec: EpisodeSpec) -> dict[str, Any]:
    """Run one episode spec; never raises -- failures come back as a failed row."""
    from decentral.episode.runner import run_episode  # loads the simulators: not on import

    row = spec_row(spec)
    started = time.perf_counter()
    try:
        with _observation_sets(spec.observation_sets or ()):
            team = build_team(spec.controller)
            result = run_episode(
                team,
                spec.target,
                spec.condition_def or spec.condition,
                seed=spec.seed,
                duration=spec.duration,
                control_dt=spec.control_dt,
                success_tol=spec.success_tol,
                simulator=spec.dynamics,
            )
        row.update(result.to_dict())
        row["controller"] = spec.controller
    except DecentralError as exc:
        row.update(status="failed", reason=str(exc), metrics=None, traceback=_format(exc))
    except Exception as exc:  # a plug-in's bug must not stop the sweep
        last = traceback.extract_tb(exc.__traceback__)[-1]
        row.update(
            status="failed",
            reason=f"{type(exc).__name__}: {exc} ({Path(last.filename).name}:{last.lineno})",
            metrics=None,
            traceback=_format(exc),
        )
    row.setdefault("timing", {})["wall_time"] = time.perf_counter() - started
    return row


@dataclass(frozen=True)
class EpisodeJob:
    """One episode as a :class:`Job`: its record is :func:`run_spec`'s row."""

    spec: EpisodeSpec

    @property
    def key(self) -> str:
        return self.spec.key

    def run(self, scratch: str | None = None, report: Report | None = None) -> dict[str, Any]:
        """:func:`run_spec` (an episode writes no files: its row is written by the store)."""
        return run_spec(self.spec)

    def failed(self, reason: str) -> dict[str, Any]:
        """:func:`failed_row`."""
        return failed_row(self.spec, reason)


__all__ = ["EpisodeJob", "Job", "Report", "failed_row", "one_line", "run_spec", "spec_row"]
