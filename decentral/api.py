"""The Python API, mirroring the CLI: build, run one episode, sweep, summarize, load.

>>> import decentral as dc
>>> result = dc.run("ikpi-decentralized", "p1", condition="disabled_arm", duration=10)
>>> result.metrics["gap_to_optimum"]   # doctest: +SKIP
"""

from __future__ import annotations

import dataclasses
import math
import warnings
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from decentral.control.agents import AGENT_NAMES
from decentral.control.interface import Team, controller_label
from decentral.control.specs import (
    available_controllers,
    build_team,
    check_spec,
    declared_agents,
    declared_runs,
    variant_of,
)
from decentral.episode.metrics import summarize
from decentral.episode.runner import EpisodeResult, run_episode
from decentral.errors import ConfigError
from decentral.experiments.execution import Execution
from decentral.experiments.results import check_results, load_frame
from decentral.experiments.scenario import EpisodeSpec, Scenario, check_dynamics, load_scenario
from decentral.experiments.sweep import Progress, SweepRows, run_sweep
from decentral.faults.conditions import get_condition
from decentral.faults.timed import check_windows
from decentral.task.reach import CONTROL_DT, EPISODE_DURATION
from decentral.task.targets import floor_warning, parse_target


def as_team(controller: Any, **params: Any) -> Team:
    """A :class:`Team` from a spec string, a Team, one controller object or a list of them.

    Args:
        controller: a spec string (``"ikpi-decentralized"``, ``"module:Class"``,
            ``"base=NAME,arm=NAME"``), a :class:`Team`, one controller object (with an
            ``agents`` tuple and an ``act()`` method) or a list of controllers, one per agent.
        **params: constructor arguments; accepted with a spec string only.

    Returns:
        The team, ready for :func:`~decentral.episode.runner.run_episode`.

    Raises:
        ConfigError: ``controller`` is none of the above, or ``params`` come with an object.
    """
    if isinstance(controller, Team):
        team = controller
    elif isinstance(controller, str):
        return build_team(controller, **params)
    elif isinstance(controller, (list, tuple)):
        team = Team(list(controller))
    elif callable(getattr(controller, "act", None)):
        team = Team([controller], name=controller_label(controller))
    else:
        raise ConfigError(
            f"controller {controller!r} is not a spec, a controller, a list of controllers "
            "or a Team; a controller has an 'agents' tuple and an act() method"
        )
    if params:
        raise ConfigError(
            f"controller parameters {sorted(params)} apply to a spec string only; "
            "give them to your controller's constructor"
        )
    return team


def run(
    controller: str | Team | Any,
    target: str | Any = "p1",
    condition: str = "nominal",
    seed: int = 0,
    duration: float = EPISODE_DURATION,
    control_dt: float = CONTROL_DT,
    dynamics: str = "kinematic",
    **params: Any,
) -> EpisodeResult:
    """One episode of ``controller`` reaching ``target``.

    Args:
        controller: a spec string (``params`` go to its constructor), a :class:`Team`, a
            controller object or a list of controllers (one per agent); see :func:`as_team`.
        target: a target label (``"p1"``), ``"x,y,z"``, or three numbers [m].
        condition: the fault condition by name, e.g. ``"disabled_arm"`` or ``"weak_arm(0.5)@3"``.
        seed: seeds the episode's randomness (start perturbation, sensor noise).
        duration: episode length [s].
        control_dt: control period [s].
        dynamics: the simulator backend, ``"kinematic"`` or ``"wheeled"``.
        **params: constructor arguments of a spec string's controllers.

    Returns:
        The episode's metrics, trace and status; a failed episode returns (``status``
        ``"failed"`` with its reason) rather than raising.

    Raises:
        ConfigError: an unknown controller, target, condition or backend.
    """
    check_dynamics(dynamics)
    team = as_team(controller, **params)
    if isinstance(target, str):
        xyz = parse_target(target)[1]
    else:
        xyz = np.asarray(target, dtype=float)
        floor_warning(xyz)
    return run_episode(
        team, xyz, condition, seed=seed, duration=duration, control_dt=control_dt,
        simulator=dynamics,
    )  # fmt: skip


def resolve_controllers(names: list[str] | tuple[str, ...]) -> list[str]:
    """Expand the wildcards of a controller list.

    ``"*"``: every registered controller that drives both agents on its own or is a
    composed pair; single-agent parts like ``ikpi-base`` and teaching variants or
    ablations (:func:`decentral.control.specs.variant_of`) are left out (what a controller
    drives is what it declares: see :func:`decentral.control.specs.declared_agents`).
    ``"NAME@*"``: ``NAME@K`` for every run ``K`` it declares
    (:func:`decentral.control.specs.runs`, e.g. every shipped seed). ``"*@*"``: what ``"*"``
    gives, each as all its runs.

    Args:
        names: controller specs, wildcards among them.

    Returns:
        The specs with every wildcard expanded, each once, in the order given.
    """
    out: list[str] = []

    def add(items: Iterable[str]) -> None:
        out.extend(n for n in items if n not in out)

    for name in names:
        if name in ("*", "*@*"):
            star = [
                n
                for n in sorted(available_controllers())
                if _drives_every_agent(n) and variant_of(n) is None
            ]
            add(star if name == "*" else [r for n in star for r in _every_run(n)])
        elif name.endswith("@*"):
            base = name[:-2].strip()
            every = _every_run(base)
            if every == [base]:
                raise ConfigError(
                    f"controller {base!r} has no runs (none declared or shipped); {name!r} is empty"
                )
            add(every)
        else:
            add([name])
    return out


def _every_run(name: str) -> list[str]:
    """``[NAME@K, ...]`` for the runs ``name`` declares, else ``[name]``."""
    return [f"{name}@{r}" for r in declared_runs(name)] or [name]


def _drives_every_agent(name: str) -> bool:
    return set(AGENT_NAMES) <= set(declared_agents(name))


@dataclasses.dataclass(frozen=True)
class SweepPlan:
    """A checked sweep: its scenario (overrides applied), controllers and episodes."""

    scenario: Scenario
    controllers: list[str]
    specs: list[EpisodeSpec]
    config: dict[str, Any]


def plan_sweep(
    scenario: str | Path | Scenario,
    controllers: Sequence[str] | None = None,
    conditions: Sequence[str] | None = None,
    duration: float | None = None,
    repetitions: int | None = None,
    dynamics: str | None = None,
) -> SweepPlan:
    """Check everything a sweep is given and list its episodes, before any work or file.

    ``controllers`` are specs (names, ``module:Class``, per-agent mixes, ``"*"``):
    episodes may run in other processes, so controller objects are refused (register the
    class, or give it as ``module:Class``). ``conditions`` replace the scenario's;
    ``duration`` [s] and ``repetitions`` override its own.

    Args:
        scenario: a scenario name (``"paper"``, ``"quick"``), a path to a scenario file, or
            a :class:`~decentral.experiments.scenario.Scenario`.
        controllers: controller specs; None: the scenario's own.
        conditions: condition names; None: the scenario's own.
        duration: episode length [s], in (0, 3600]; None: the scenario's.
        repetitions: episodes per (controller, condition, target), at least 1; None: the
            scenario's.
        dynamics: the simulator backend; None: the scenario's.

    Returns:
        The checked plan: the scenario with the overrides applied, the controller specs,
        every episode's spec, and the configuration recorded with the results.

    Raises:
        ConfigError: a bad value, naming what is accepted.
    """
    scn = load_scenario(scenario)
    if controllers is not None and (
        isinstance(controllers, str) or not isinstance(controllers, (list, tuple))
    ):
        controllers = [controllers]  # one spec, or one object (refused below)
    for given in controllers or ():
        if not isinstance(given, str):
            raise ConfigError(
                f"sweep controllers are specs (strings), got {type(given).__name__}: episodes "
                "run in other processes; give a registered name, 'package.module:Class' or "
                "'base=NAME,arm=NAME'"
            )
    # the scenario's own list is checked too ("*" is resolved by now)
    names = [check_spec(n) for n in resolve_controllers(list(controllers or scn.controllers))]
    if not names:
        raise ConfigError("no controllers to sweep; give at least one name or spec")
    changes: dict[str, Any] = {}
    if conditions:
        if isinstance(conditions, str):
            conditions = [conditions]
        for name in conditions:
            get_condition(name)
        changes["conditions"] = tuple(dict.fromkeys(c.strip() for c in conditions))
    if duration is not None:
        changes["duration"] = check_duration(duration)
    if repetitions is not None:
        changes["repetitions"] = check_repetitions(repetitions)
    if dynamics is not None:
        changes["dynamics"] = check_dynamics(dynamics)
    if changes:
        scn = dataclasses.replace(scn, **changes)
    for name in scn.conditions:  # a fault starting after the episode ends, before any runs
        check_windows(get_condition(name), scn.duration)
    specs = scn.episodes(names)
    config = {
        "scenario": scn.name,
        "source": scn.source,
        "seed": scn.seed,
        "controllers": names,
        "conditions": list(scn.conditions),
        "duration": scn.duration,
        "repetitions": scn.repetitions,
        "dynamics": scn.dynamics,
    }
    return SweepPlan(scn, names, specs, config)


def check_duration(duration: Any, name: str = "duration") -> float:
    """A sweep's episode length: ``duration`` [s] as a float if it is a number in (0, 3600],
    else a one-line :class:`ConfigError`.

    Args:
        duration: the value given.
        name: what the message calls it (the CLI: ``"--duration"``).

    Returns:
        ``float(duration)``.
    """
    if not (isinstance(duration, (int, float)) and 0 < duration <= 3600):
        raise ConfigError(f"{name} must be in (0, 3600] s, got {duration}")
    if isinstance(duration, float) and not math.isfinite(duration):
        raise ConfigError(f"{name} must be finite, got {duration}")
    return float(duration)


def check_repetitions(repetitions: Any, name: str = "repetitions") -> int:
    """A sweep's repetitions per target: an integer >= 1, else a one-line :class:`ConfigError`.

    Args:
        repetitions: the value given.
        name: what the message calls it (the CLI: ``"--reps"``).

    Returns:
        ``repetitions``.
    """
    if isinstance(repetitions, bool) or not isinstance(repetitions, int) or repetitions < 1:
        raise ConfigError(f"{name} must be an integer >= 1, got {repetitions}")
    return repetitions


def sweep(
    scenario: str | Path | Scenario,
    controllers: Sequence[str] | None = None,
    conditions: Sequence[str] | None = None,
    out: str | Path | None = None,
    workers: int = 1,
    progress: Progress | None = None,
    backend: str = "local",
    duration: float | None = None,
    repetitions: int | None = None,
    retry_failed: bool = False,
    dynamics: str | None = None,
    address: str | None = None,
    ray_pip: bool = True,
) -> SweepRows:
    """Run a scenario (by name, path or object); its rows as plain dicts, in a list.

    Everything is checked first (:func:`plan_sweep`): a misspelled controller or condition
    is a :class:`ConfigError` before any episode runs or any folder is made.
    ``retry_failed`` runs the failed episodes already in ``out`` again.
    ``backend="ray", address="ray://head:10001"`` runs the episodes on a Ray cluster whose
    nodes need only Python and Ray: decentral, the plug-in modules the controllers name and
    (``ray_pip``, default) their pinned requirements go there through Ray's runtime_env;
    every episode file is written here as its row arrives (see
    :func:`~decentral.experiments.sweep.run_sweep`).

    Failed episodes do not raise: the list's ``ok`` is False, ``failed`` holds their rows
    (each with its ``reason``), and a warning gives their count.

    With ``workers > 1`` (the local backend) every worker process imports the script that
    called this again, so call it under ``if __name__ == "__main__":``; an unguarded call is
    a :class:`ConfigError` before any episode runs::

        if __name__ == "__main__":
            rows = dc.sweep("quick", out="results", workers=4)
            if not rows.ok:
                print(len(rows.failed), "episodes failed")

    Ctrl-C stops the workers and raises a KeyboardInterrupt whose message (and attributes
    ``kept``, ``todo``) give the counts: every finished episode is kept in ``out``, and the
    same call again runs only the others.

    Args:
        scenario: a scenario name, a path to a scenario file, or a
            :class:`~decentral.experiments.scenario.Scenario`.
        controllers: controller specs; None: the scenario's own.
        conditions: condition names; None: the scenario's own.
        out: the results folder (made if missing; resumed if it holds episodes); None: keep
            nothing on disk.
        workers: processes running episodes at once (local backend).
        progress: called first with the counts (``total``, ``skipped``, ...), then with each
            row as its episode ends; None: silent.
        backend: ``"local"`` or ``"ray"``.
        duration: episode length [s]; None: the scenario's.
        repetitions: episodes per (controller, condition, target); None: the scenario's.
        retry_failed: run the failed episodes already in ``out`` again.
        dynamics: the simulator backend; None: the scenario's.
        address: the Ray cluster's address (``backend="ray"``); None: ``RAY_ADDRESS``, else
            a local Ray of ``workers`` CPUs.
        ray_pip: ship the controllers' pinned requirements to the Ray nodes.

    Returns:
        One row (a dict: identity, status, metrics) per episode; ``ok`` and ``failed`` on
        the list tell which failed.

    Raises:
        ConfigError: a bad argument, before any episode runs.
        KeyboardInterrupt: on Ctrl-C, with the counts of kept and remaining episodes.
    """
    plan = plan_sweep(scenario, controllers, conditions, duration, repetitions, dynamics)
    execution = Execution(backend, workers, address, ray_pip)
    rows = run_sweep(
        plan.specs,
        out=out,
        progress=progress,
        config=plan.config,
        retry_failed=retry_failed,
        execution=execution,
    )
    if rows.failed:
        first = rows.failed[0]
        warnings.warn(
            f"{len(rows.failed)} of {len(rows)} episodes failed (rows.failed lists them); "
            f"the first, {first['key']}: {first.get('reason')}",
            stacklevel=2,
        )
    return rows


def load_results(out: str | Path) -> Any:
    """The episodes of a results folder as a :class:`pandas.DataFrame`: one row per episode
    (key, controller, condition, target_label, target_x/y/z, repetition, seed, duration,
    control_dt, success_tol, status, reason), every metric and controller statistic a
    column.

    Args:
        out: a results folder (``decentral sweep --out``, ``dc.sweep(out=...)``).

    Returns:
        A :class:`pandas.DataFrame`, one row per episode.

    Raises:
        ConfigError: ``out`` is not a results folder.
    """
    return load_frame(check_results(out))


__all__ = [
    "SweepPlan",
    "as_team",
    "build_team",
    "check_duration",
    "check_repetitions",
    "check_results",
    "load_results",
    "plan_sweep",
    "resolve_controllers",
    "run",
    "summarize",
    "sweep",
]
