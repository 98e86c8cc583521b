"""The tasks the observability sweep can run, with their paper-size and quick budgets.

:mod:`decentral.studies.observability.sweep` runs them and
:mod:`decentral.studies.observability.results` tabulates their runs; both read the tasks
here, so the results never import the sweep that writes them.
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
