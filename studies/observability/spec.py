"""The observability sweep's specification: the tasks, their budgets and settings.

What one sweep trains (:class:`Budget`: settings x seeds, steps, evaluations) for each task
(:data:`TASKS`), and the checks of a ``--settings`` list against what a task can take; the
runs themselves are :mod:`decentral.studies.observability.run`.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from decentral.errors import ConfigError

#: the sweep's conditions for the reach task (the paper's faults)
REACH_CONDITIONS = ("nominal", "disabled_arm", "perturbed_start")


@dataclass(frozen=True)
class Budget:
    """How much one sweep trains: settings x seeds, steps per run, evaluations."""

    settings: tuple[Any, ...]
    seeds: tuple[int, ...]
    steps: int
    #: evaluations on the real package along training (the learning curve's points)
    evals: int
    #: episodes per evaluation
    eval_episodes: int


@dataclass(frozen=True)
class SweepTask:
    """A task the sweep can run, with its paper-size and quick budgets."""

    name: str
    #: what a setting is, for messages and tables
    setting: str
    full: Budget
    quick: Budget
    #: the extra that installs the task's package (named when it is missing)
    extra: str = ""
    #: hyperparameters of the trainer for this task (overrides of its config)
    trainer: dict[str, Any] = field(default_factory=dict)


#: MAPPO for the benchmark tasks: its defaults, but gamma 0.95 and no reward scaling -- on
#: simple-spread (N = 3 and 10) the running-return scaling collapsed the policy's entropy
#: and the return fell below the random policy's; gamma 0.95 learned faster than 0.99
_TRAINER: dict[str, Any] = {"num_envs": 128, "gamma": 0.95, "normalize_reward": False}

TASKS: dict[str, SweepTask] = {
    "simple-spread": SweepTask(
        "simple-spread",
        "k (nearest agents seen)",
        full=Budget((2, 4, 6, 8), (1, 2, 3, 4, 5), 400_000, 8, 20),
        quick=Budget((2, 8), (1, 2), 100_000, 4, 10),
        extra="marl",
        trainer=_TRAINER,
    ),
    "pursuit": SweepTask(
        "pursuit",
        "k (observation range)",
        full=Budget((7, 10, 14), (1, 2, 3, 4, 5), 200_000, 8, 5),
        quick=Budget((7, 14), (1, 2), 40_000, 3, 2),
        extra="marl",
        # package episodes are slow (~70 steps/s): the curve's points run on the twin
        trainer={**_TRAINER, "num_envs": 16, "curve_on": "twin"},
    ),
    "reach": SweepTask(
        "reach",
        "observation set",
        full=Budget(
            ("local-no-ee", "local", "local+arm-sees-base", "local+base-sees-arm", "global"),
            (1, 2, 3),
            4_010_000,
            8,
            10,
        ),
        quick=Budget(("local-no-ee", "local"), (1,), 100_000, 1, 4),
    ),
}


def get_task(name: str) -> SweepTask:
    if name not in TASKS:
        raise ConfigError(f"unknown task {name!r}; accepted: {', '.join(TASKS)}")
    return TASKS[name]


def parse_settings(task: SweepTask, text: str | None, quick: bool) -> tuple[Any, ...]:
    """``"2,4,8"`` (or the budget's default) checked against what ``task`` can take."""
    budget = task.quick if quick else task.full
    if text is None:
        for setting in budget.settings:
            task_config(task.name, setting)  # a missing package is named before any run
        return budget.settings
    items = [s.strip() for s in text.split(",") if s.strip()]
    if not items:
        raise ConfigError(f"--settings is empty; give e.g. {_example(task)}")
    settings: list[Any] = []
    for item in items:
        if task.name == "reach":
            from decentral.control.observability import get_observation_set

            get_observation_set(item)  # unknown -> one-line error naming the sets
            settings.append(item)
            continue
        try:
            value = int(item)
        except ValueError:
            raise ConfigError(
                f"setting {item!r} of {task.name} is not an integer {task.setting}; "
                f"give e.g. {_example(task)}"
            ) from None
        task_config(task.name, value)  # out of range -> the task's one-line error
        settings.append(value)
    return tuple(settings)


def _example(task: SweepTask) -> str:
    return ",".join(str(s) for s in task.full.settings)


def task_config(name: str, setting: Any) -> Any:
    """The task package's config for ``setting`` (a missing package names the extra)."""
    if name == "reach":
        return setting
    try:  # the task modules import their package lazily: ask for it up front
        if name == "simple-spread":
            import mpe2  # noqa: F401

            from decentral.studies.observability.tasks.simple_spread import SpreadConfig

            return SpreadConfig(k=int(setting))
        from pettingzoo.sisl.pursuit import pursuit_base  # noqa: F401 (needs pygame)

        from decentral.studies.observability.tasks.pursuit import PursuitConfig

        return PursuitConfig(obs_range=int(setting))
    except ImportError as exc:
        raise ConfigError(
            f"task {name!r} needs the package {exc.name!r}; install it with: "
            "pip install 'decentral[marl]'"
        ) from None
