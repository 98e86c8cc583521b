"""Episode jobs: one :class:`~decentral.experiments.scenario.EpisodeSpec` in, one result row out.

A row is a plain dict: the spec's identifying fields, then the episode's result (metrics,
distance trace, reason and ``traceback`` if it failed) and its wall-clock ``timing``.
:func:`run_spec` never raises: an episode that cannot start, or whose controller raises,
comes back as a failed row, so one bad episode never stops a sweep. Any backend runs
exactly this function.
"""

from __future__ import annotations

import contextlib
import time
import traceback
from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import Any

from decentral.control.observability import OBSERVATION_SETS, ObservationSet
from decentral.control.specs import build_team
from decentral.errors import DecentralError
from decentral.experiments.scenario import EpisodeSpec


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


__all__ = ["failed_row", "run_spec", "spec_row"]
