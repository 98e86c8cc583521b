"""Evaluate policies in the MuJoCo world (sim-to-sim: trained on the batched torch model).

The protocol of the benchmark: the paper's targets p1-p3 plus random targets from the
training range, each run for ``duration`` seconds under a condition; success = median final
distance <= 3 cm (:data:`decentral.episode.metrics.DEFAULT_SUCCESS_TOL`). Under a fault the
gap to the geometric optimum (:mod:`decentral.task.optimum`: the best distance the disabled arm's
pose allows) is the fairer figure; both are returned.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from decentral.control.interface import Team
from decentral.episode.metrics import DEFAULT_SUCCESS_TOL
from decentral.episode.runner import run_episode
from decentral.task.targets import TARGETS


def eval_targets(random_targets: int = 3, seed: int = 0) -> dict[str, np.ndarray]:
    """p1, p2, p3 and ``random_targets`` targets drawn from the training range."""
    targets = {name: np.array(xyz) for name, xyz in TARGETS.items()}
    rng = np.random.default_rng(seed)
    for i in range(random_targets):
        xyz = rng.uniform([-3.0, -3.0, 0.2], [3.0, 3.0, 1.2])
        targets[f"r{i + 1}"] = xyz
    return targets


def evaluate(
    controllers: Any,
    condition: str = "nominal",
    targets: dict[str, np.ndarray] | None = None,
    duration: float = 20.0,
    seed: int = 0,
) -> dict[str, Any]:
    """Final distances per target and their median for one team under one condition."""
    controllers = controllers if isinstance(controllers, list | tuple) else [controllers]
    team = Team(list(controllers))
    targets = targets if targets is not None else eval_targets()
    finals: dict[str, float] = {}
    gaps: dict[str, float] = {}
    for name, xyz in targets.items():
        result = run_episode(team, xyz, condition, seed=seed, duration=duration)
        failed = result.status == "failed"
        finals[name] = float("inf") if failed else float(result.metrics["final_distance"])
        gaps[name] = float("inf") if failed else float(result.metrics["gap_to_optimum"])
    median = float(np.median(list(finals.values())))
    return {
        "condition": condition,
        "final_distance": finals,
        "gap_to_optimum": gaps,
        "median_final_distance": median,
        "median_gap_to_optimum": float(np.median(list(gaps.values()))),
        "success": median <= DEFAULT_SUCCESS_TOL,
    }
