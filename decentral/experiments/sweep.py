"""Many episodes: skip the finished ones, run the rest on a backend, write each as it ends.

``out/episodes/<key>.json`` holds one episode (metrics, distance trace, reason if failed),
see :mod:`decentral.experiments.results`. Re-running the same sweep skips every key already on disk
(a key holds the condition's fingerprint: a redefined condition runs again, and its old
episodes move to ``out/superseded/``); an interrupted sweep (Ctrl-C:
:func:`~decentral.errors.interrupted`; or a killed process) loses only the episodes still
running; ``retry_failed`` runs the failed ones again. One failing episode is recorded with its
reason and traceback and never stops the others
(:mod:`decentral.experiments.jobs`). Where episodes run
is the backend's business (:mod:`decentral.experiments.backends`).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from decentral.errors import ConfigError, interrupted
from decentral.experiments.backends import check_backend, get_backend
from decentral.experiments.backends.main_guard import check_main_guarded
from decentral.experiments.interrupts import sigint_held
from decentral.experiments.results import (
    finished_keys,
    load_finished,
    open_results,
    supersede,
    write_episode,
    write_provenance,
)
from decentral.experiments.scenario import EpisodeSpec

Progress = Callable[[dict[str, Any]], None]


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
) -> SweepRows:
    """Run ``specs`` (skipping finished ones in ``out``) and return all their rows.

    ``backend="local"`` uses a process pool of ``workers``; ``"ray"`` runs the same specs as
    Ray tasks: on the cluster at ``address`` (``"ray://head:10001"``; or ``RAY_ADDRESS``),
    which gets decentral, the plug-ins the specs name and, with ``ray_pip``, their pinned
    requirements through Ray's ``runtime_env``
    (:mod:`decentral.experiments.backends.ray`), else on a
    local Ray of ``workers`` CPUs started for the run. Either way this process writes each
    row to ``out`` as it arrives.
    ``retry_failed``: run the failed episodes found in ``out`` again (default: keep them).

    ``progress`` is called first with ``{"total", "skipped", "finished", "failed",
    "retried", "superseded"}`` (episodes in all; kept from ``out``; of those, OK and failed;
    failed ones on disk run again; episodes of a changed condition moved to
    ``out/superseded/``), then with each row as it ends.

    Ctrl-C raises a KeyboardInterrupt saying how many episodes are kept and how many are
    left to run (:func:`~decentral.errors.interrupted`), once the workers are stopped; every
    row that came back is written. Local workers spawned from a script's unguarded top level
    are a :class:`ConfigError`
    (:func:`~decentral.experiments.backends.main_guard.check_main_guarded`).
    """
    run_specs = get_backend(backend)
    options = backend_options(backend, address, ray_pip)
    if backend == "local" and workers > 1:
        check_main_guarded()  # before any folder or episode
    folder = open_results(out) if out is not None else None
    rows: dict[str, dict[str, Any]] = {}
    try:
        todo = _resume(folder, specs, rows, config, retry_failed, progress)

        def finish(row: dict[str, Any]) -> None:
            with sigint_held():  # a row counted as kept is on disk
                rows[row["key"]] = row
                if folder is not None:
                    write_episode(folder, row)
            if progress:
                progress(row)

        run_specs(todo, finish, workers, **options)
    except KeyboardInterrupt:
        kept = _kept(folder, specs, rows, retry_failed)
        raise interrupted(kept, len(specs) - kept) from None
    return SweepRows(rows[s.key] for s in specs)


def _resume(
    folder: Path | None,
    specs: Sequence[EpisodeSpec],
    rows: dict[str, dict[str, Any]],
    config: dict[str, Any] | None,
    retry_failed: bool,
    progress: Progress | None,
) -> list[EpisodeSpec]:
    """Put the rows already in ``folder`` into ``rows``, record the provenance, give
    ``progress`` the first counts; the specs still to run."""
    todo: list[EpisodeSpec] = list(specs)
    retried = superseded = 0
    if folder is not None:
        superseded = supersede(folder, specs)
        on_disk = finished_keys(folder)
        kept, todo = load_finished(folder, specs, retry_failed=retry_failed)
        rows.update(kept)
        retried = sum(1 for s in todo if s.key in on_disk)
        write_provenance(folder, config, specs)
    if progress:
        failed = sum(1 for row in rows.values() if row.get("status") != "ok")
        progress(
            {
                "skipped": len(specs) - len(todo),
                "total": len(specs),
                "finished": len(rows) - failed,
                "failed": failed,
                "retried": retried,
                "superseded": superseded,
            }
        )
    return todo


def _kept(
    folder: Path | None,
    specs: Sequence[EpisodeSpec],
    rows: dict[str, dict[str, Any]],
    retry_failed: bool,
) -> int:
    """How many of ``specs`` a rerun would keep: those on disk (less the failed ones with
    ``retry_failed``); none without a folder."""
    if folder is None:
        return 0
    if retry_failed:
        return sum(1 for row in rows.values() if row.get("status") == "ok")
    keys = {s.key for s in specs}
    return len(finished_keys(folder) & keys)


def backend_options(backend: str, address: str | None, ray_pip: bool = True) -> dict[str, Any]:
    """The keyword options ``backend`` takes beyond ``workers``; an unknown backend, or an
    ``address`` for any backend but ``ray``, is a :class:`ConfigError`."""
    if check_backend(backend) != "ray":
        if address is not None:
            raise ConfigError(
                f"an address ({address!r}) is for the ray backend; add --backend ray "
                f"(backend={backend!r} runs on this machine)"
            )
        return {}
    if address is not None and (not isinstance(address, str) or not address.strip()):
        raise ConfigError(f"address {address!r}: expected ray://HOST:PORT, HOST:PORT or auto")
    return {"address": address.strip() if address else None, "pip": ray_pip}


__all__ = ["Progress", "SweepRows", "backend_options", "run_sweep"]
