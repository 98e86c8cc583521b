"""The shipped checkpoints as shipped results (``decentral.shipped`` entry point).

A seed's JSON records the MuJoCo evaluation of every snapshot it evaluated, the kept one
among them (``saved_step``). The check loads a seeded sample of shipped seeds and runs that
evaluation again with today's code: the final distance on each evaluation target must be
the recorded one.
"""

from __future__ import annotations

import json
from typing import Any

import numpy as np

from decentral.experiments.shipped import TOLERANCE, Shipped
from decentral.learned.algorithms.recipes import RECIPES, train_command
from decentral.learned.algorithms.splits import ALGORITHMS

#: (family folder, methods) per shipped set; the family None is the main one
FAMILIES: dict[str, tuple[str | None, tuple[str, ...]]] = {
    "checkpoints" + (f"-{family}" if family else ""): (family, tuple(ALGORITHMS.names()))
    for family in RECIPES
}
#: why a set is known not to match today's code (none today)
STALE: dict[str, str] = {}


def _controller_name(algo: str, family: str | None) -> str:
    return algo if family is None else f"{algo}-{family}"


def check_seed(algo: str, seed: int, family: str | None = None) -> list[str]:
    """What differs between a shipped seed's recorded evaluation of its kept snapshot and
    the same evaluation today (empty: none)."""
    from decentral.learned.policy import controller as policy
    from decentral.learned.policy.checkpoint import shipped_path
    from decentral.learned.policy.evaluate import evaluate, validation_set

    record = json.loads(shipped_path(algo, seed, family, ".json").read_text())
    name = f"{_controller_name(algo, family)}@{seed}"
    kept = [e for e in record["evaluations"] if e["step"] == record["saved_step"]]
    if not kept:
        return [f"{name}: no evaluation of its kept snapshot (step {record['saved_step']})"]
    model = record["config"]["model"]
    targets = validation_set(model["target_low"], model["target_high"])
    if set(kept[0]["final_distance"]) != set(targets):
        return [f"{name}: evaluated on other targets than today's validation set"]
    factory = getattr(policy, _controller_name(algo, family).replace("-", "_"))
    now = evaluate(factory(run=str(seed)), kept[0]["condition"], targets)
    problems = []
    for target, then in kept[0]["final_distance"].items():
        today = now["final_distance"][target]
        if not abs(today - then) <= TOLERANCE:
            problems.append(f"{name} {target} final distance {today:.6g}, recorded {then:.6g}")
    return problems


def _checker(family: str | None, algos: tuple[str, ...]) -> Any:
    def check(sample: int, seed: int) -> list[str]:
        from decentral.learned.policy.checkpoint import shipped_seeds

        every = [(a, s) for a in algos for s in shipped_seeds(a, family)]
        rng = np.random.default_rng(seed)
        chosen = rng.choice(len(every), size=min(sample, len(every)), replace=False)
        return [p for i in chosen for p in check_seed(*every[int(i)], family)]

    return check


def shipped_results() -> list[Shipped]:
    """The shipped checkpoint sets, each checked on a sample of its seeds."""
    return [
        Shipped(
            name=name,
            description=f"the shipped seeds of {', '.join(algos)}"
            + (f" ({family})" if family else ""),
            regenerate=(
                f"{train_command(RECIPES[family])}, then python scripts/ship_seeds.py "
                "(about 8 min per seed on one core)"
            ),
            check=_checker(family, algos),
            stale=STALE.get(name, ""),
        )
        for name, (family, algos) in FAMILIES.items()
    ]
