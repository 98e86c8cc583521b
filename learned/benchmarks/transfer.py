"""``decentral bench transfer``: every shipped seed's nominal success on the validation set,
on each MuJoCo world.

The seeds train on the batched model and are judged in MuJoCo. This benchmark asks how much
of that competence each recipe keeps on the wheeled world, on the **validation set** (the 30
targets that decide competence, disjoint from every protocol target), so that a decision
between recipes never reads the protocol's targets or a fault (``docs/learned.md``, "The
randomised recipe and when it becomes the default"). The seed is the unit: one success
rate per seed and world, then the mean over seeds with a whole-seed bootstrap interval.

A plug-in benchmark (``decentral.benchmarks`` entry point): torch and the checkpoints are
read only when it runs. Finished evaluations are kept in ``--out`` (a run cut short and
started again evaluates only the rest).
"""

from __future__ import annotations

import hashlib
import json
import sys
from concurrent.futures import ProcessPoolExecutor, as_completed
from pathlib import Path
from typing import Any

from decentral.errors import ConfigError

#: the MuJoCo worlds a seed can be judged on
WORLDS = ("kinematic", "wheeled")


def _evaluate(job: tuple[str, str | None, int, str]) -> dict[str, Any]:
    from decentral.learned.policy import controller as policy
    from decentral.learned.policy.evaluate import evaluate

    algo, family, seed, world = job
    name = algo if family is None else f"{algo}-{family}"
    factory = getattr(policy, name.replace("-", "_"))
    result = evaluate(factory(run=str(seed)), simulator=world)
    return {"success_rate": result["success_rate"], "final_distance": result["final_distance"]}


def _digest(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()[:16]


def transfer(
    family: str = "", worlds: str = "kinematic,wheeled", workers: int = 2, out: str = ""
) -> dict[str, Any]:
    """Nominal success on the validation set per shipped seed and world, and per method the
    mean over seeds with its 95 % whole-seed bootstrap interval and the competent seeds
    (success >= 90 %). ``family``: a named recipe (``randomized``, ...; default the shipped
    seeds); ``worlds``: comma-separated, of kinematic, wheeled; ``workers``: processes;
    ``out``: where finished evaluations are kept (default ``runs/transfer/<family>.json``)."""
    from decentral.analysis.statistics import over_runs
    from decentral.learned.algorithms.recipes import FAMILIES
    from decentral.learned.algorithms.splits import ALGORITHMS
    from decentral.learned.policy.checkpoint import shipped_path, shipped_seeds
    from decentral.learned.policy.evaluate import COMPETENCE

    if family and family not in FAMILIES:
        raise ConfigError(f"unknown family {family!r}; accepted: {', '.join(FAMILIES)}")
    chosen = [w.strip() for w in worlds.split(",") if w.strip()]
    if not chosen or set(chosen) - set(WORLDS):
        raise ConfigError(f"--worlds {worlds!r}: accepted: a comma-separated list of "
                          f"{', '.join(WORLDS)}")  # fmt: skip
    if workers < 1:
        raise ConfigError(f"--workers must be >= 1, got {workers}")
    recipe = family or None
    store = Path(out or f"runs/transfer/{family or 'tuned'}.json")
    done: dict[str, Any] = json.loads(store.read_text()) if store.is_file() else {}
    jobs, keys = [], {}
    for algo in ALGORITHMS.names():
        for seed in shipped_seeds(algo, recipe):
            digest = _digest(shipped_path(algo, seed, recipe))
            for world in chosen:
                key = f"{algo}@{seed}/{world}/{digest}"
                keys[algo, seed, world] = key
                if key not in done:
                    jobs.append(((algo, recipe, seed, world), key))
    if not keys:
        raise ConfigError(f"no shipped seed of {family or 'the shipped recipe'}")
    store.parent.mkdir(parents=True, exist_ok=True)

    def keep(i: int, job: tuple, key: str, result: dict[str, Any]) -> None:
        done[key] = result
        store.write_text(json.dumps(done, indent=1))  # kept as each one finishes
        print(f"[transfer] {i}/{len(jobs)} {job[0]}@{job[2]} on {job[3]}: "
              f"{result['success_rate']:.0%}", file=sys.stderr)  # fmt: skip

    if workers == 1:
        for i, (job, key) in enumerate(jobs, 1):
            keep(i, job, key, _evaluate(job))
    else:
        with ProcessPoolExecutor(max_workers=workers) as pool:
            futures = {pool.submit(_evaluate, job): (job, key) for job, key in jobs}
            for i, future in enumerate(as_completed(futures), 1):
                keep(i, *futures[future], future.result())
    methods: dict[str, Any] = {}
    for algo in ALGORITHMS.names():
        seeds = shipped_seeds(algo, recipe)
        if not seeds:
            continue
        methods[algo] = {"seeds": seeds}
        for world in chosen:
            rates = [done[keys[algo, s, world]]["success_rate"] for s in seeds]
            est = over_runs(rates) if len(rates) > 1 else None
            methods[algo][world] = {
                "success_per_seed": rates,
                "mean": sum(rates) / len(rates),
                "interval": [est.low, est.high] if est else None,
                "competent": sum(r >= COMPETENCE for r in rates),
            }
    targets = "the validation set (30 targets, disjoint from the protocol's)"
    return {"family": family or "tuned", "targets": targets, "condition": "nominal",
            "methods": methods, "out": str(store)}  # fmt: skip


__all__ = ["WORLDS", "transfer"]
