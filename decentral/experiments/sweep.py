"""Many episodes: skip the finished ones, run the rest on a backend, write each as it ends.

``out/episodes/<key>.json`` holds one episode (metrics, distance trace, reason if failed),
see :mod:`decentral.experiments.results`. Re-running the same sweep skips every key already on disk
(a key holds the condition's fingerprint: a redefined condition runs again, and its old
episodes move to ``out/superseded/``); an interrupted sweep (Ctrl-C:
:func:`~decentral.errors.interrupted`; or a killed process) loses only the episodes still
running; ``retry_failed`` runs the failed ones again. One failing episode is recorded with its
reason and traceback and never stops the others
(:mod:`decentral.experiments.jobs`). The episodes run as jobs of
:mod:`decentral.experiments.runner`; where they run is the backend's business
(:mod:`decentral.experiments.backends`).
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

from decentral.experiments.execution import Execution
from decentral.experiments.jobs import EpisodeJob
from decentral.experiments.progress import Progress
from decentral.experiments.results import open_results, supersede, write_provenance
from decentral.experiments.runner import refuse_unguarded, run_jobs
from decentral.experiments.scenario import EpisodeSpec
from decentral.experiments.store import EpisodeLayout, ResultStore


class SweepRows(list):
    """A sweep's rows (plain dicts, in spec order) and whether every episode succeeded:
    ``failed`` holds the rows of those that did not, ``ok`` is True when none failed."""

    @property
    def failed(self) -> list[dict[str, Any]]:
        return [row for row in self if row.get("status") != "ok"]

    @property
    def ok(self) -> bool:
        return not self.failed


def run_sweep(
    specs: Sequence[EpisodeSpec],
    out: str | Path | None = None,
    workers: int = 1,
    progress: Progress | None = None,
    config: dict[str, Any] | None = None,
    backend: str = "local",
    retry_failed: bool = False,
    address: str | None = None,
    ray_pip: bool = True,
    execution: Execution | None = None,
) -> SweepRows:
    """Run ``specs`` (skipping finished ones in ``out``) and return all their rows.

    ``backend="local"`` uses a process pool of ``workers`` (0: all cores; one worker runs
    in this process); ``"ray"`` runs the same specs as
    Ray tasks: on the cluster at ``address`` (``"ray://head:10001"``; or ``RAY_ADDRESS``),
    which gets decentral, the plug-ins the specs name and, with ``ray_pip``, their pinned
    requirements through Ray's ``runtime_env``
    (:mod:`decentral.experiments.backends.ray`), else on a
    local Ray of ``workers`` CPUs started for the run. ``execution`` gives all four at once
    (:class:`~decentral.experiments.execution.Execution`; then they are not used). Either
    way this process writes each row to ``out`` as it arrives.
    ``retry_failed``: run the failed episodes found in ``out`` again (default: keep them).

    ``progress`` is called first with ``{"total", "skipped", "finished", "failed",
    "retried", "superseded"}`` (episodes in all; kept from ``out``; of those, OK and failed;
    failed ones on disk run again; episodes of a changed condition moved to
    ``out/superseded/``), then with each row as it ends.

    Ctrl-C raises a KeyboardInterrupt saying how many episodes are kept and how many are
    left to run (:func:`~decentral.errors.interrupted`), once the workers are stopped; every
    row that came back is written. Local workers spawned from a script's unguarded top level
    are a :class:`~decentral.errors.ConfigError`
    (:func:`~decentral.experiments.backends.main_guard.check_main_guarded`).
    """
    execution = execution or Execution(backend, workers, address, ray_pip)
    jobs = [EpisodeJob(spec) for spec in specs]
    refuse_unguarded(execution, len(jobs))  # before any folder or episode
    store = ResultStore(open_results(out), EpisodeLayout()) if out is not None else None

    def prepare() -> dict[str, Any]:
        if store is None:
            return {"superseded": 0}
        superseded = supersede(store.root, specs)
        write_provenance(store.root, config, specs)
        return {"superseded": superseded}

    rows = run_jobs(jobs, execution, store, progress, retry_failed, prepare)
    return SweepRows(rows[s.key] for s in specs)


__all__ = ["Progress", "SweepRows", "run_sweep"]
