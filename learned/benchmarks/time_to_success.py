"""``decentral bench seeds``: how long the shipped seeds took to reach nominal competence.

A plug-in benchmark (``decentral.benchmarks`` entry point): the CLI imports it on every start,
so the shipped seeds (and torch) are read only when it runs.
"""

from __future__ import annotations

import statistics
from typing import Any

from decentral.errors import ConfigError

#: the goal for the median training time to nominal competence, per seed [s]
SUCCESS_TIME_GOAL = 180.0


def time_to_success(family: str = "") -> dict[str, Any]:
    """Median training time per shipped seed to nominal competence (``competent_at`` of each
    seed's JSON: the first MuJoCo evaluation meeting the success criterion; evaluation
    time excluded) and steps, per method and over all seeds; a seed that never succeeded
    within its budget counts as infinitely slow; one trained before the competence criterion
    (no ``competent_at``) is unknown, listed under ``not_measured`` and left out.
    ``family``: a named recipe (``paper-reward``, ``randomized``)."""
    from decentral.learned.algorithms.seeds import FAMILIES, shipped_summaries

    if family and family not in FAMILIES:
        raise ConfigError(f"unknown family {family!r}; accepted: {', '.join(FAMILIES)}")
    per_method: dict[str, Any] = {}
    every: list[float] = []
    for algo, every_seed in shipped_summaries(family or None).items():
        summaries = [s for s in every_seed if "competent_at" in s]
        times = [_success_time(s) for s in summaries]
        steps = [_success_time(s, "step") for s in summaries]
        every += times
        per_method[algo] = {
            "seeds": [s["seed"] for s in summaries],
            "not_measured": [s["seed"] for s in every_seed if "competent_at" not in s],
            "success_time_s": [None if t == float("inf") else round(t, 1) for t in times],
            "success_step": [None if t == float("inf") else int(t) for t in steps],
            "succeeded": sum(t < float("inf") for t in times),
            "median_s": _median(times),
            "median_step": _median(steps),
            "budget_steps": sorted({s["steps"] for s in every_seed}),
            "steps_to_competence": _over_seeds(steps),
        }
    median = _median(every)
    return {
        "family": family or "tuned",
        "methods": per_method,
        "median_s": median,
        "goal_s": SUCCESS_TIME_GOAL,
        "meets_goal": median is not None and median <= SUCCESS_TIME_GOAL,
        "note": "training wall time (evaluations excluded) as recorded when each seed "
        "trained, on a machine that may have been shared; steps do not depend on the load",
    }


def _success_time(summary: dict[str, Any], key: str = "train_time") -> float:
    hit = summary.get("competent_at")
    return float(hit[key]) if isinstance(hit, dict) else float("inf")


def _over_seeds(steps: list[float]) -> dict[str, Any]:
    """The mean steps to competence over the seeds that got there, with a whole-seed
    bootstrap interval, and how many never did (their steps are unknown, not the budget)."""
    from decentral.analysis.statistics import over_runs

    reached = [s for s in steps if s < float("inf")]
    if not reached:
        return {"competent_seeds": 0, "of": len(steps), "mean": None, "interval": None}
    est = over_runs(reached)
    interval = [round(est.low), round(est.high)] if len(reached) > 1 else None
    return {"competent_seeds": len(reached), "of": len(steps), "mean": round(est.value),
            "interval": interval}  # fmt: skip


def _median(times: list[float]) -> float | None:
    if not times:
        return None
    median = statistics.median(times)
    return None if median == float("inf") else round(median, 1)


__all__ = ["time_to_success"]
