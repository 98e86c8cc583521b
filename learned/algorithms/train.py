"""``train(algo)``: PPO / MAPPO on the batched model, with a progress bar, a learning-curve
CSV and PNG, a checkpoint, and (optionally) MuJoCo evaluations along the way.

Writes into ``out_dir``: ``<algo>.pt`` (the policy, normalisation statistics included),
``<algo>.json`` (config, seed, steps, wall time, MuJoCo figures), ``<algo>_curve.csv`` and
``<algo>_curve.png``. The MuJoCo evaluations run on the validation set
(:func:`decentral.learned.policy.evaluate.validation_set`), never on the protocol's targets:
they give the steps to competence and, only if asked (``keep_best``), the snapshot kept.
While it trains, ``<algo>.resume.pt`` holds the whole training state every ``resume_every``
steps (written atomically, removed at the end): a killed run started again into the same
folder with the same configuration continues from it and ends bit-identical to an
uninterrupted run (same machine, same threads); it loses at most the steps since that
checkpoint. A folder holding another configuration's resume file is refused.
"""

from __future__ import annotations

import csv
import dataclasses
import json
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from decentral.errors import ConfigError
from decentral.experiments.provenance import provenance
from decentral.fingerprint import fingerprint
from decentral.learned.algorithms.learner import learn
from decentral.learned.algorithms.ppo import PPOConfig, TrainResult
from decentral.learned.algorithms.resume import (
    RESUME_EVERY,
    load_resume,
    resume_path,
    save_resume,
)
from decentral.learned.algorithms.snapshot import checkpoint_payload, save_checkpoint
from decentral.learned.algorithms.splits import ALGORITHMS
from decentral.learned.model.batched import ModelConfig, RewardConfig
from decentral.learned.policy.checkpoint import config_dict
from decentral.task.reach import SUCCESS_TOL

#: fraction of training episodes under a fault when ``train_under_faults`` is set (split
#: evenly between the conditions it names)
FAULT_FRACTION = 0.3


def training_faults(faults: bool | str | Sequence[str]) -> tuple[tuple[str, float], ...]:
    """``ModelConfig.conditions`` for ``train_under_faults``: ``True`` is ``disabled_arm``; a
    comma-separated string or a sequence names conditions (``FAULT_FRACTION`` of the episodes,
    split evenly); ``False``, ``""`` or ``()`` none. Unknown names raise a one-line error."""
    from decentral.faults.conditions import get_condition

    if faults is True:
        faults = ("disabled_arm",)
    elif not faults:
        return ()
    names = [n.strip() for n in faults.split(",")] if isinstance(faults, str) else list(faults)
    names = [n for n in names if n]
    if not names:
        raise ConfigError("train_under_faults: name at least one condition, e.g. disabled_base")
    for name in names:
        get_condition(name)
    return tuple((name, FAULT_FRACTION / len(names)) for name in names)


def make_config(
    algo: str,
    total_steps: int | None = None,
    seed: int = 1,
    train_under_faults: bool | str | Sequence[str] = False,
    **overrides: Any,
) -> PPOConfig:
    """A :class:`PPOConfig` for ``algo`` with overrides (``model=``/``reward=`` accept dicts)."""
    ALGORITHMS.get(algo)  # unknown -> one-line error listing the algorithms
    fields = {f.name for f in dataclasses.fields(PPOConfig)}
    unknown = sorted(set(overrides) - fields)
    if unknown:
        raise ConfigError(
            f"unknown PPO option {unknown[0]!r}; accepted: {', '.join(sorted(fields))}"
        )
    model = overrides.pop("model", None)
    reward = overrides.pop("reward", None)
    model = ModelConfig(**model) if isinstance(model, dict) else model or ModelConfig()
    reward = RewardConfig(**reward) if isinstance(reward, dict) else reward or RewardConfig()
    if train_under_faults:
        model = dataclasses.replace(model, conditions=training_faults(train_under_faults))
    cfg = PPOConfig(algo=algo, seed=seed, model=model, reward=reward, **overrides)
    if total_steps is not None:
        cfg.total_steps = int(total_steps)
    return cfg


def run_inputs(cfg: PPOConfig, eval_every: int | None, keep_best: bool) -> dict[str, Any]:
    """What decides a run's numbers besides the code (its fingerprint names the run)."""
    return {"config": config_dict(cfg), "eval_every": eval_every, "keep_best": keep_best,
            "validation": "decentral.task.validation"}  # fmt: skip


def train(
    algo: str,
    out_dir: str | Path = "runs/train",
    total_steps: int | None = None,
    seed: int = 1,
    train_under_faults: bool | str | Sequence[str] = False,
    eval_every: int | None = None,
    stop_on_success: bool = False,
    keep_best: bool = False,
    progress: bool = True,
    on_update: Callable[[int, dict[str, float]], None] | None = None,
    resume_every: int | None = RESUME_EVERY,
    **overrides: Any,
) -> dict[str, Any]:
    """Train ``algo`` ("sarl", "marl-global", "marl-partial"); return a summary dict.

    ``eval_every`` (environment steps) runs the nominal MuJoCo evaluation of
    :mod:`decentral.learned.policy.evaluate` on the validation set periodically (its time is
    not counted as training); the first step at which it is competent is recorded
    (``competent_at``); with ``stop_on_success`` training ends there; with ``keep_best``
    the saved policy is the snapshot with the highest validation success rate (ties: lower
    median final distance), else the last one. ``on_update(steps, row)``
    is called after every PPO update (another progress view). Every ``resume_every``
    environment steps (None: never) the training state goes to ``<algo>.resume.pt``; a
    run finding one of the same configuration in ``out_dir`` continues from it (the module
    docstring). Extra keyword arguments
    override :class:`~decentral.learned.algorithms.ppo.PPOConfig` fields. The JSON records
    :func:`decentral.experiments.provenance.provenance` (versions, machine, git commit).
    """
    cfg = make_config(algo, total_steps, seed, train_under_faults, **overrides)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    evaluations: list[dict[str, Any]] = []
    state: dict[str, Any] = {"next_eval": eval_every or 0, "competent_at": None}
    state.update(best=None, best_step=None, next_resume=resume_every or 0)
    inputs = run_inputs(cfg, eval_every, keep_best)
    saved = load_resume(out, algo, inputs)
    if saved is not None:
        state.update(saved["train_state"])
        evaluations.extend(saved["evaluations"])

    def checkpoint(partial: TrainResult) -> None:
        if not resume_every or partial.steps < state["next_resume"]:
            return
        while state["next_resume"] <= partial.steps:
            state["next_resume"] += resume_every
        save_resume(resume_path(out, algo), {
            "fingerprint": fingerprint(inputs), "inputs": inputs, "train_state": dict(state),
            "evaluations": list(evaluations), "learner": partial.learner.state_dict(),
        })  # fmt: skip

    def maybe_evaluate(partial: TrainResult, row: dict[str, float]) -> bool:
        stop = evaluate_now(partial, row)
        if not stop:  # last: the state after this update's evaluation is the one resumed
            checkpoint(partial)
        return stop

    def evaluate_now(partial: TrainResult, row: dict[str, float]) -> bool:
        if on_update is not None:
            on_update(partial.steps, row)
        if not eval_every or partial.steps < state["next_eval"]:
            return False
        state["next_eval"] += eval_every
        return evaluate_at(partial, row)

    def evaluate_at(partial: TrainResult, row: dict[str, float]) -> bool:
        figures = _mujoco_eval(partial)
        figures.update(step=partial.steps, train_time=row["wall_time"])
        evaluations.append(figures)
        score = (figures["success_rate"], -figures["median_final_distance"])
        if keep_best and (state["best"] is None or score > tuple(state["best"])):
            state["best"] = score
            state["best_step"] = partial.steps
            save_checkpoint(partial, out / f"{algo}.pt")
        row["mujoco_median_final_distance"] = figures["median_final_distance"]
        row["validation_success_rate"] = figures["success_rate"]
        if figures["competent"] and state["competent_at"] is None:
            state["competent_at"] = {"step": partial.steps, "train_time": row["wall_time"]}
        return bool(stop_on_success and figures["competent"])

    resume = saved["learner"] if saved is not None else None
    start_step = resume["global_step"] if resume is not None else 0
    started = time.perf_counter()
    if progress:
        from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn

        columns = (
            TextColumn(f"[bold]{algo}"),
            BarColumn(),
            TextColumn("{task.completed:,.0f}/{task.total:,.0f} steps"),
            TextColumn("{task.fields[info]}"),
            TimeElapsedColumn(),
        )
        with Progress(*columns) as bar:
            total = max(1, cfg.total_steps // cfg.batch_size) * cfg.batch_size
            task = bar.add_task(algo, total=total, info="", completed=start_step)

            def callback(partial: TrainResult, row: dict[str, float]) -> bool:
                stop = maybe_evaluate(partial, row)
                info = f"return {row['episode_return']:.1f}  d {row['final_distance_median']:.3f} m"
                bar.update(task, completed=partial.steps, info=info)
                return stop

            result = learn(cfg, callback, resume)
    else:
        result = learn(cfg, maybe_evaluate, resume)
    if eval_every and result.curve and (not evaluations or evaluations[-1]["step"] != result.steps):
        evaluate_at(result, result.curve[-1])  # the shipped policy's own figures
    total_wall = time.perf_counter() - started

    ckpt = out / f"{algo}.pt"
    if state["best_step"] is None:
        save_checkpoint(result, ckpt)
    curve_csv = out / f"{algo}_curve.csv"
    write_curve(result.curve, curve_csv)
    curve_png = out / f"{algo}_curve.png"
    plot_curve(result.curve, curve_png, algo)
    summary = {
        "algo": algo,
        "seed": seed,
        "steps": result.steps,
        "train_time_s": round(result.wall_time, 2),
        "wall_time_s": round(total_wall, 2),
        "competent_at": state["competent_at"],
        "saved_step": state["best_step"] or result.steps,
        "eval_every": eval_every,
        "evaluations": evaluations,
        "config": config_dict(cfg),
        # what decides the numbers besides the code: a changed input is a different run
        "inputs_fingerprint": fingerprint(inputs),
        "provenance": provenance(
            algo=algo, seed=seed, total_steps=cfg.total_steps, **_randomized(cfg)
        ),
        "checkpoint": str(ckpt),
        "curve_csv": str(curve_csv),
        "curve_png": str(curve_png),
    }
    on_disk = dict(summary)
    for key in ("checkpoint", "curve_csv", "curve_png"):  # names relative to out_dir
        on_disk[key] = Path(summary[key]).name
    (out / f"{algo}.json").write_text(json.dumps(on_disk, indent=2, default=_jsonable))
    resume_path(out, algo).unlink(missing_ok=True)  # finished: nothing to resume
    return summary


def _randomized(cfg: PPOConfig) -> dict[str, Any]:
    """The domain randomisation for the provenance, only when set (else as before)."""
    return {"randomize": list(cfg.model.randomize)} if cfg.model.randomize else {}


def _jsonable(value: Any) -> Any:
    return float(value) if hasattr(value, "__float__") else str(value)


def _mujoco_eval(partial: TrainResult) -> dict[str, Any]:
    from decentral.learned.policy.controller import PolicyController
    from decentral.learned.policy.evaluate import evaluate, validation_set

    payload = checkpoint_payload(partial)
    controllers = [
        PolicyController(actor, "<training>", partial.config.algo) for actor in payload["actors"]
    ]
    model = partial.config.model
    return evaluate(controllers, "nominal", validation_set(model.target_low, model.target_high))


CURVE_COLUMNS = (
    "step",
    "wall_time",
    "episode_return",
    "final_distance_median",
    "success_rate",
    "action_std",
    "policy_loss",
    "value_loss",
    "approx_kl",
    "mujoco_median_final_distance",
    "validation_success_rate",
)


def write_curve(curve: list[dict[str, float]], path: str | Path) -> Path:
    with open(path, "w", newline="") as fh:
        writer = csv.DictWriter(fh, fieldnames=CURVE_COLUMNS, restval="")
        writer.writeheader()
        for row in curve:
            writer.writerow({k: row.get(k, "") for k in CURVE_COLUMNS})
    return Path(path)


def plot_curve(curve: list[dict[str, float]], path: str | Path, title: str) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    steps = [r["step"] / 1e6 for r in curve]
    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(9, 3.2))
    ax1.plot(steps, [r["episode_return"] for r in curve])
    ax1.set_xlabel("environment steps [M]")
    ax1.set_ylabel("episode return")
    ax2.semilogy(
        steps, [r["final_distance_median"] for r in curve], label="batched model (sampled actions)"
    )
    mj = [
        (r["step"] / 1e6, r["mujoco_median_final_distance"])
        for r in curve
        if "mujoco_median_final_distance" in r
    ]
    if mj:
        ax2.semilogy(*zip(*mj, strict=True), "o", label="MuJoCo (nominal)")
    ax2.axhline(SUCCESS_TOL, color="grey", ls="--", lw=0.8)
    ax2.set_xlabel("environment steps [M]")
    ax2.set_ylabel("median final distance [m]")
    ax2.legend(fontsize=8)
    fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=80)
    plt.close(fig)
    return Path(path)
