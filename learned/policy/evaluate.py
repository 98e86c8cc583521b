"""Evaluate policies in the MuJoCo world (sim-to-sim: trained on the batched torch model).

Training evaluates on the **validation set** (:func:`validation_set`: targets from the
training range and around p1-p3, drawn with a seed no shipped scenario uses), never on the
protocol's targets: every checkpoint decision and every competence figure comes from it.
A policy is *competent* when at least :data:`COMPETENCE` of its nominal validation episodes
end within :data:`~decentral.episode.metrics.DEFAULT_SUCCESS_TOL` of the target, the
criterion the protocol then checks on its own targets. Under a fault the gap to the
geometric optimum (:mod:`decentral.task.optimum`) is the fairer figure; both are returned.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from decentral.control.interface import Team
from decentral.episode.metrics import DEFAULT_SUCCESS_TOL
from decentral.episode.runner import run_episode
from decentral.task.reach import TARGET_HIGH, TARGET_LOW
from decentral.task.targets import TARGETS
from decentral.task.validation import validation_targets

#: nominal success rate on the validation set that makes a policy competent
COMPETENCE = 0.9
#: validation episode length [s] (the quick protocol's)
VALIDATION_DURATION = 20.0


def validation_set(
    low: Sequence[float] = TARGET_LOW, high: Sequence[float] = TARGET_HIGH
) -> dict[str, np.ndarray]:
    """The validation targets for policies trained on the box ``low``-``high``."""
    return validation_targets(low, high)


def eval_targets(random_targets: int = 3, seed: int = 0) -> dict[str, np.ndarray]:
    """p1, p2, p3 and ``random_targets`` targets drawn from the training box: targets a
    study *reports* on (they include the protocol's own); never for selection or tuning,
    which use :func:`validation_set`."""
    targets = {name: np.array(xyz) for name, xyz in TARGETS.items()}
    rng = np.random.default_rng(seed)
    for i in range(random_targets):
        targets[f"r{i + 1}"] = rng.uniform(TARGET_LOW, TARGET_HIGH)
    return targets


def evaluate(
    controllers: Any,
    condition: str = "nominal",
    targets: dict[str, np.ndarray] | None = None,
    duration: float = VALIDATION_DURATION,
    seed: int = 0,
    simulator: str = "kinematic",
) -> dict[str, Any]:
    """Final distances per target for one team under one condition.

    Args:
        controllers: a controller or a list (one per agent).
        condition: a condition name.
        targets: ``{label: xyz}``; default: :func:`validation_set`.
        duration: episode length [s].
        seed: every episode's seed.
        simulator: the MuJoCo world (``"kinematic"``, the training evaluations', or
            ``"wheeled"``).

    Returns:
        ``final_distance`` and ``gap_to_optimum`` per target (inf for a failed episode),
        their medians, ``success_rate`` (fraction of episodes within the success
        tolerance), ``competent`` (that rate >= :data:`COMPETENCE`) and ``success`` (the
        median within it).
    """
    controllers = controllers if isinstance(controllers, list | tuple) else [controllers]
    team = Team(list(controllers))
    targets = targets if targets is not None else validation_set()
    finals: dict[str, float] = {}
    gaps: dict[str, float] = {}
    for name, xyz in targets.items():
        result = run_episode(team, xyz, condition, seed=seed, duration=duration,
                             simulator=simulator)  # fmt: skip
        failed = result.status == "failed"
        finals[name] = float("inf") if failed else float(result.metrics["final_distance"])
        gaps[name] = float("inf") if failed else float(result.metrics["gap_to_optimum"])
    values = np.array(list(finals.values()))
    median = float(np.median(values))
    rate = float(np.mean(values <= DEFAULT_SUCCESS_TOL))
    return {
        "condition": condition,
        **({"simulator": simulator} if simulator != "kinematic" else {}),
        "final_distance": finals,
        "gap_to_optimum": gaps,
        "median_final_distance": median,
        "median_gap_to_optimum": float(np.median(list(gaps.values()))),
        "success_rate": rate,
        "competent": rate >= COMPETENCE,
        "success": median <= DEFAULT_SUCCESS_TOL,
    }
