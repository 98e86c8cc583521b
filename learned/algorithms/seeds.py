"""Many seeds of one algorithm: parse a seed spec, train every seed (a local process pool
or Ray) with one progress view, ship finished runs into the checkpoint layout, and time
each shipped seed to nominal success.

Training ``seeds`` into ``out`` writes ``out/<algo>/seed<N>/`` (what :func:`train` writes,
plus ``DONE``: wall time and ``success_at``); a seed whose folder holds a ``DONE`` run of
the same configuration is kept, so an interrupted command resumes when run again. Shipping
copies such a folder into ``checkpoints/[<family>/]<algo>/seed<N>.pt|.json|_curve.csv``.
"""

from __future__ import annotations

import json
import os
import queue as queue_module
import re
import shutil
import statistics
import time
from collections.abc import Sequence
from concurrent.futures import FIRST_COMPLETED, wait
from pathlib import Path
from typing import Any

from decentral.errors import ConfigError, interrupted
from decentral.learned.algorithms.ppo import ALGOS
from decentral.learned.policy.checkpoint import CHECKPOINT_DIR, shipped_dir, shipped_seeds

#: the accepted ways of writing seeds, for error messages
SEED_FORMS = "a seed N, a range A-B or a list such as 1,3,7 (mixable: 1-3,7)"
#: shipped ablation families (folders under ``checkpoints/``) and what they change
FAMILIES = {"paper-reward": "the paper's exact reward, RewardConfig.paper()"}
#: the goal for the median training time to nominal success, per seed [s]
SUCCESS_TIME_GOAL = 180.0


def parse_seeds(text: str) -> list[int]:
    """``"1-5"`` -> ``[1, 2, 3, 4, 5]``; ``"1,3,7"`` -> ``[1, 3, 7]``; a ConfigError
    naming :data:`SEED_FORMS` otherwise (seeds are integers >= 0, each once)."""
    seeds: list[int] = []
    for part in str(text).split(","):
        match = re.fullmatch(r"\s*(\d+)\s*(?:-\s*(\d+)\s*)?", part)
        if not match or (match[2] is not None and int(match[2]) < int(match[1])):
            raise ConfigError(f"bad seed spec {text!r}; expected {SEED_FORMS}")
        low, high = int(match[1]), int(match[2] or match[1])
        seeds += [s for s in range(low, high + 1) if s not in seeds]
    return seeds


def seed_dir(out: str | Path, algo: str, seed: int) -> Path:
    return Path(out) / algo / f"seed{seed}"


def _train_one(seed: int, algo: str, out: str, options: dict[str, Any], report: Any) -> dict:
    """One seed in a worker process: train, write ``DONE``; progress to ``report.put``."""
    import torch

    from decentral.learned.algorithms.train import train

    torch.set_num_threads(1)
    folder = seed_dir(out, algo, seed)
    started = time.time()

    def on_update(steps: int, row: dict[str, float]) -> None:
        report.put((seed, steps, float(row.get("final_distance_median", float("nan")))))

    summary = train(algo, folder, seed=seed, progress=False, on_update=on_update, **options)
    done = {"wall": time.time() - started, "success_at": summary["success_at"]}
    (folder / "DONE.tmp").write_text(json.dumps(done))
    (folder / "DONE.tmp").replace(folder / "DONE")  # whole, or not there: the run is kept
    return {k: summary[k] for k in ("seed", "steps", "train_time_s", "success_at", "checkpoint")}


#: :func:`train` arguments that are not :class:`PPOConfig` fields
_TRAIN_ARGUMENTS = ("total_steps", "train_under_faults", "eval_every", "stop_on_success",
                    "keep_best", "eval_seed")  # fmt: skip


def _kept_run(algo: str, seed: int, out: str, options: dict[str, Any]) -> dict | None:
    """What :func:`_train_one` returned for ``seed``, if its folder in ``out`` holds a
    finished run (``DONE``) trained with the configuration ``options`` give; else None."""
    from decentral.learned.algorithms.train import make_config
    from decentral.learned.policy.checkpoint import config_dict

    folder = seed_dir(out, algo, seed)
    try:
        summary = json.loads((folder / f"{algo}.json").read_text())
    except (OSError, ValueError):
        return None
    overrides = {k: v for k, v in options.items() if k not in _TRAIN_ARGUMENTS}
    config = make_config(algo, options.get("total_steps"), seed,
                         options.get("train_under_faults", False), **overrides)  # fmt: skip
    same = summary.get("config") == config_dict(config)
    if not ((folder / "DONE").is_file() and same
            and summary.get("eval_every") == options.get("eval_every")):  # fmt: skip
        return None
    kept = {k: summary[k] for k in ("seed", "steps", "train_time_s", "success_at")}
    return {**kept, "checkpoint": str(folder / summary["checkpoint"])}


def train_seeds(
    algo: str,
    seeds: Sequence[int],
    out: str | Path = "runs/seeds",
    workers: int = 0,
    backend: str = "local",
    address: str | None = None,
    progress: bool = True,
    ray_pip: bool = True,
    **options: Any,
) -> list[dict[str, Any]]:
    """Train ``algo`` once per seed, ``workers`` at a time (0: all cores) on a local pool
    of spawned processes, or as Ray tasks (``backend="ray"``, a local Ray or the cluster
    at ``address``, whose nodes get decentral, and with ``ray_pip`` its pinned
    requirements, through Ray's runtime_env; each seed's folder comes back from the node
    that trained it); one rich progress bar per seed. ``options`` go to :func:`train`
    (``total_steps``, ``eval_every``, ``reward``, PPOConfig fields). Returns a summary per
    seed, in seed order. A seed already trained into ``out`` with the same configuration
    is kept, not trained again; Ctrl-C raises a KeyboardInterrupt with the counts of seeds
    kept and left to train (:func:`~decentral.errors.interrupted`), once the workers are
    stopped."""
    if algo not in ALGOS:
        raise ConfigError(f"unknown algorithm {algo!r}; accepted: {', '.join(ALGOS)}")
    from decentral.experiments.sweep import backend_options

    backend_options(backend, address, ray_pip)  # a known backend; an address needs ray
    out = str(Path(out).resolve())
    results = {s: run for s in seeds if (run := _kept_run(algo, s, out, options)) is not None}
    todo = [s for s in seeds if s not in results]
    workers = min(workers or os.cpu_count() or 1, max(1, len(todo)))
    with _ProgressView(algo, seeds, options.get("total_steps"), progress) as view:
        for seed in results:
            view.finish(seed)
        try:
            if todo and backend == "ray":
                _run_ray(algo, todo, out, options, workers, address, view, ray_pip, results)
            elif todo:
                _run_local(algo, todo, out, options, workers, view, results)
        except KeyboardInterrupt:
            kept = sum(_kept_run(algo, s, out, options) is not None for s in seeds)
            raise interrupted(kept, len(seeds) - kept) from None
    return [results[s] for s in seeds]


def _run_local(algo, seeds, out, options, workers, view, results: dict[int, dict]) -> None:
    from decentral.experiments.backends.local import spawn_manager, spawn_pool, submit_all

    with spawn_manager() as manager, spawn_pool(workers) as pool:
        report = manager.Queue()
        pending = submit_all(pool, _train_one, seeds, algo, out, options, report)
        while pending:
            finished, _ = wait(pending, timeout=0.5, return_when=FIRST_COMPLETED)
            view.drain(report)
            for future in finished:
                seed = pending.pop(future)
                results[seed] = future.result()
                view.finish(seed)


def _run_ray(algo, seeds, out, options, workers, address, view, pip, results) -> None:
    """Each seed as a Ray task (on a cluster: decentral reaches the nodes through the
    runtime_env, and each seed's folder comes back from the worker's disk)."""
    from decentral.experiments.backends.ray import bring_back, in_scratch, session

    with session([], workers, address, pip) as ray:
        from ray.util.queue import Queue

        report = Queue()
        task = ray.remote(num_cpus=1, max_retries=0)(in_scratch)
        refs = {task.remote(_train_into, algo, s, options, report): s for s in seeds}
        while refs:
            done, _ = ray.wait(list(refs), num_returns=1, timeout=0.5)
            view.drain(report)
            for ref in done:
                seed = refs.pop(ref)
                results[seed] = bring_back(ray.get(ref), out)
                view.finish(seed)


def _train_into(folder: str, algo: str, seed: int, options: dict[str, Any], report: Any) -> dict:
    return _train_one(seed, algo, folder, options, report)


class _ProgressView:
    """One rich progress bar per seed (nothing when ``enabled`` is False)."""

    def __init__(self, algo: str, seeds: Sequence[int], total: int | None, enabled: bool):
        self.algo, self.seeds, self.total, self.enabled = algo, seeds, total, enabled
        self.tasks: dict[int, Any] = {}

    def __enter__(self) -> _ProgressView:
        if self.enabled:
            from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn

            self.bar = Progress(
                TextColumn("[bold]{task.description}"), BarColumn(),
                TextColumn("{task.completed:,.0f} steps"), TextColumn("{task.fields[info]}"),
                TimeElapsedColumn(),
            )  # fmt: skip
            self.bar.__enter__()
            for seed in self.seeds:
                self.tasks[seed] = self.bar.add_task(
                    f"{self.algo} seed {seed}", total=self.total, info="queued"
                )
        return self

    def drain(self, report: Any) -> None:
        while True:
            try:
                seed, steps, distance = report.get(block=False)
            except (queue_module.Empty, Exception):  # ray's Queue raises its own Empty
                return
            if self.enabled:
                self.bar.update(self.tasks[seed], completed=steps, info=f"d {distance:.3f} m")

    def finish(self, seed: int) -> None:
        if self.enabled:
            self.bar.update(self.tasks[seed], info="done")

    def __exit__(self, *exc: Any) -> None:
        if self.enabled:
            self.bar.__exit__(*exc)


# --- shipping ------------------------------------------------------------------------


def ship_run(
    run: str | Path,
    algo: str,
    seed: int,
    family: str | None = None,
    dest: str | Path = CHECKPOINT_DIR,
    provenance: dict[str, Any] | None = None,
    defaults: dict[str, Any] | None = None,
) -> list[Path]:
    """Copy a finished run folder (``<algo>.pt``, ``.json``, ``_curve.csv``, ``DONE``)
    into ``dest/[<family>/]<algo>/seed<N>.*``; the JSON gets the new file names, the
    ``DONE`` figures, ``provenance`` (merged into what training recorded) and the
    ``defaults`` fields it lacks."""
    run = Path(run)
    if not (run / "DONE").is_file():
        raise ConfigError(f"{run} has no DONE file: the run has not finished")
    folder = Path(dest) / family / algo if family else Path(dest) / algo
    folder.mkdir(parents=True, exist_ok=True)
    stem = f"seed{seed}"
    shutil.copyfile(run / f"{algo}.pt", folder / f"{stem}.pt")
    shutil.copyfile(run / f"{algo}_curve.csv", folder / f"{stem}_curve.csv")
    summary = json.loads((run / f"{algo}.json").read_text())
    summary.pop("curve_png", None)
    summary.update(checkpoint=f"{stem}.pt", curve_csv=f"{stem}_curve.csv", family=family)
    summary["done"] = json.loads((run / "DONE").read_text())
    summary["provenance"] = {**summary.get("provenance", {}), **(provenance or {})}
    for key, value in (defaults or {}).items():
        summary.setdefault(key, value)
    (folder / f"{stem}.json").write_text(json.dumps(summary, indent=1) + "\n")
    return [folder / f"{stem}{s}" for s in (".pt", ".json", "_curve.csv")]


def shipped_summaries(family: str | None = None) -> dict[str, list[dict[str, Any]]]:
    """Per algorithm, the JSON of every shipped seed (of ``family``), in seed order."""
    return {
        algo: [
            json.loads((shipped_dir(algo, family) / f"seed{s}.json").read_text())
            for s in shipped_seeds(algo, family)
        ]
        for algo in ALGOS
    }


# --- the benchmark -------------------------------------------------------------------


def time_to_success(family: str = "") -> dict[str, Any]:
    """Median training time per shipped seed to nominal success (``success_at`` of each
    seed's JSON: the first MuJoCo evaluation meeting the success criterion; evaluation
    time excluded) and steps, per method and over all seeds; a seed that never succeeded
    within its budget counts as infinitely slow. ``family``: an ablation (``paper-reward``)."""
    if family and family not in FAMILIES:
        raise ConfigError(f"unknown family {family!r}; accepted: {', '.join(FAMILIES)}")
    per_method: dict[str, Any] = {}
    every: list[float] = []
    for algo, summaries in shipped_summaries(family or None).items():
        times = [_success_time(s) for s in summaries]
        steps = [_success_time(s, "step") for s in summaries]
        every += times
        per_method[algo] = {
            "seeds": [s["seed"] for s in summaries],
            "success_time_s": [None if t == float("inf") else round(t, 1) for t in times],
            "success_step": [None if t == float("inf") else int(t) for t in steps],
            "succeeded": sum(t < float("inf") for t in times),
            "median_s": _median(times),
            "median_step": _median(steps),
            "budget_steps": sorted({s["steps"] for s in summaries}),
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
    hit = summary.get("success_at")
    return float(hit[key]) if isinstance(hit, dict) else float("inf")


def _median(times: list[float]) -> float | None:
    if not times:
        return None
    median = statistics.median(times)
    return None if median == float("inf") else round(median, 1)


__all__ = [
    "FAMILIES",
    "SEED_FORMS",
    "parse_seeds",
    "ship_run",
    "shipped_summaries",
    "time_to_success",
    "train_seeds",
]
