"""A race to competence: Stable-Baselines3 PPO against our trainer, in one run on one machine.

``decentral bench sb3-race`` (the ``sb3-race`` entry point of ``decentral.benchmarks``)
trains, one run after another in this one process (torch with one thread), for each seed
(in the order :func:`order` rotates with the seed):

1. **ours** -- :func:`decentral.learned.algorithms.train.train` (``"sarl"``, its default
   recipe: 512 batched robots, 64-64 networks);
2. **sb3-batched** -- SB3 PPO on our batched model wrapped as a ``VecEnv``
   (:class:`~decentral.learned.benchmarks.sb3_env.BatchedVecEnv`): the same simulator,
   so the algorithms and their implementations compete;
3. **sb3-mujoco** -- SB3 PPO on the Gymnasium env over the MuJoCo world
   (:class:`~decentral.learned.model.envs.ReachEnv`): what a user would do otherwise.

SB3 runs rl-baselines3-zoo's tuned PPO settings
(:data:`~decentral.learned.benchmarks.race_sides.ZOO_PPO`). Every side has the same task
(``sarl``'s model and reward configuration: observation, 9 normalised actions, episode
length, targets) and the same competence criterion, our trainer's:
:func:`decentral.learned.policy.evaluate.evaluate` on the validation set, competent when
``result["competent"]`` (>= 90 % of the nominal validation episodes within 3 cm),
evaluated every ``eval_every`` steps and at the cap, its time excluded from training time.
Every side stops at competence or at the step cap; the SB3 sides also at ``minutes`` of
training (ours has no time cap: ``train`` has none).

Printed: for each SB3 side, SB3 / ours in training time to competence and in steps to
competence: the geometric mean over seeds of the per-seed ratios (seed ``s`` of SB3
against seed ``s`` of ours, run minutes apart), with a 95 % interval from a whole-seed
bootstrap (:func:`decentral.analysis.statistics.over_runs` of the log ratios). A run that
never reaches competence is *censored*: its figure is the cap, a lower bound of the truth,
so a ratio with censored SB3 runs is a lower bound (and one with censored runs of ours an
upper bound; both: undetermined); ``is`` says which. Written to ``out``: ``race.json``
(every run with its evaluations), ``curves.csv`` / ``curves.png`` (validation success
rate against training time and steps), ``runs/`` (each run's record as it finishes),
``ours/`` (our trainer's output per seed) and ``provenance.json``.
"""

from __future__ import annotations

import csv
import json
import math
import sys
import time
from pathlib import Path
from typing import Annotated, Any

import numpy as np
import typer

from decentral.errors import ConfigError
from decentral.fingerprint import fingerprint

EXTRA = 'the SB3 race needs the "race" extra: pip install "decentral[race]"'
#: the sides, in the order each seed runs them
SIDES = ("ours", "sb3-batched", "sb3-mujoco")
#: the figures a ratio is taken of, by the run field holding them
FIGURES = {"time": "train_time_s", "steps": "steps"}
#: defaults of the race and of ``--quick`` (tiny budgets: one evaluation per run)
RACE = {"seeds": "1-3", "minutes": 30.0, "eval_every": 100_000}
QUICK = {"seeds": "1-3", "steps": 16_384, "minutes": 0.1}
RATIO_IS = ("SB3 / ours: geometric mean over seeds of SB3's figure to competence over ours "
            "(seed s against seed s); above 1: ours reaches competence sooner")  # fmt: skip


def order(seed: int) -> tuple[str, ...]:
    """The sides in the order seed ``seed`` runs them: :data:`SIDES` rotated by the seed,
    so that no side always runs first (or right after the same one)."""
    k = seed % len(SIDES)
    return SIDES[k:] + SIDES[:k]


def _say(text: str) -> None:
    print(f"[sb3-race] {text}", file=sys.stderr, flush=True)


def _sb3() -> Any:
    try:
        import stable_baselines3
    except ImportError:
        raise ConfigError(EXTRA) from None
    return stable_baselines3


def bound(sb3_censored: int, ours_censored: int) -> str:
    """What a ratio SB3 / ours is when some runs are censored (their figure is the cap)."""
    if sb3_censored and ours_censored:
        return "undetermined"
    if sb3_censored:
        return "lower bound"
    return "upper bound" if ours_censored else "estimate"


def ratio(sb3: list[dict[str, Any]], ours: list[dict[str, Any]], figure: str) -> dict:
    """SB3 / ours in ``figure`` ("time" or "steps"): geometric mean of the per-seed ratios
    with a whole-seed bootstrap interval over the log ratios (module docstring)."""
    from decentral.analysis.statistics import FEW_RUNS, over_runs

    key = FIGURES[figure]
    mine = {r["seed"]: r for r in ours}
    pairs = [(r, mine[r["seed"]]) for r in sb3 if r["seed"] in mine]
    if not pairs:
        raise ConfigError("no seed ran on both sides; nothing to compare")
    per_seed = [float(s[key]) / float(o[key]) for s, o in pairs]
    est = over_runs(np.log(per_seed))
    censored = {"sb3": sum(s["censored"] for s, _ in pairs),
                "ours": sum(o["censored"] for _, o in pairs)}  # fmt: skip
    out = {
        "value": math.exp(est.value),
        "low": math.exp(est.low),
        "high": math.exp(est.high),
        "is": bound(censored["sb3"], censored["ours"]),
        "per_seed": dict(zip([s["seed"] for s, _ in pairs], per_seed, strict=True)),
        "seeds": len(pairs),
        "censored": censored,
    }
    if len(pairs) < FEW_RUNS:
        out["warning"] = f"{len(pairs)} seeds (< {FEW_RUNS}): the interval is about their range"
    return out


def _line(name: str, figures: dict[str, dict]) -> str:
    parts = []
    for figure, r in figures.items():
        sign = {"lower bound": ">= ", "upper bound": "<= "}.get(r["is"], "")
        text = f"{figure} {sign}{r['value']:.3g} [{r['low']:.3g}, {r['high']:.3g}]"
        if r["is"] != "estimate":
            c = r["censored"]
            text += (f" ({r['is']}: {c['sb3']} SB3 and {c['ours']} of our {r['seeds']} runs "
                     "never competent within the caps)")  # fmt: skip
        parts.append(text)
    return f"{name} / ours: " + "; ".join(parts)


def race(seeds: list[int], steps: int, minutes: float, eval_every: int, out: str | Path,
         settings: dict[str, Any] | None = None) -> dict[str, Any]:  # fmt: skip
    """Train every side for every seed, one run after another; the ratios and the files.

    Args:
        seeds: the seeds each side trains (seed ``s`` of SB3 is compared with ours').
        steps: the step cap of every run.
        minutes: the training-time cap of the SB3 runs [min].
        eval_every: environment steps between evaluations (every side).
        out: the output folder.
        settings: SB3's PPO settings (default: rl-baselines3-zoo's, ``ZOO_PPO``).

    Returns:
        The figures: ``ratios`` per SB3 side and figure, each side's runs (without their
        evaluations, which ``race.json`` keeps) and the settings.
    """
    import torch

    from decentral.experiments.provenance import provenance
    from decentral.learned.algorithms.train import make_config
    from decentral.learned.benchmarks import race_sides as sides
    from decentral.learned.policy import evaluate as evaluation
    from decentral.learned.policy.checkpoint import config_dict

    sb3 = _sb3()
    folder = Path(out)
    (folder / "runs").mkdir(parents=True, exist_ok=True)
    settings = settings or sides.ZOO_PPO
    torch.set_num_threads(1)
    targets = evaluation.validation_set()
    started, load_start = time.perf_counter(), sides.load_average()
    _say(
        f"SB3 {sb3.__version__} PPO ({sides.ZOO_SOURCE}) on our batched model and on MuJoCo, "
        f"against ours (sarl); seeds {seeds}, caps {steps:,} steps and (SB3) {minutes:g} min "
        f"of training, evaluation every {eval_every:,} steps on {len(targets)} validation "
        f"targets; torch {torch.get_num_threads()} thread; load average {load_start:.1f}"
    )
    runs: list[dict[str, Any]] = []
    for seed in seeds:
        for side in order(seed):
            saved = folder / "runs" / f"{side}-seed{seed}.json"
            inputs = fingerprint({"side": side, "seed": seed, "steps": steps, "minutes": minutes,
                                  "eval_every": eval_every, "settings": settings,
                                  "targets": sorted(targets)})  # fmt: skip
            run = _finished_run(saved, inputs)
            if run is None:
                if side == "ours":
                    run = sides.train_ours(seed, steps, eval_every, folder / "ours" / f"seed{seed}")
                else:
                    simulator = side.removeprefix("sb3-")
                    run = sides.train_sb3(simulator, seed, steps, minutes, eval_every, settings)
                run.update(load_average_end=sides.load_average(), inputs=inputs)
                saved.write_text(json.dumps(run, indent=1))
            runs.append(run)
            state = "competent" if run["competent"] else f"censored ({run['stopped_by']})"
            _say(f"{side} seed {seed}: {state} at {run['steps']:,} steps, "
                 f"{run['train_time_s']:.1f} s of training ({run['evaluation_s']:.1f} s of "
                 f"evaluation, {len(run['evaluations'])} evaluations)"
                 + (" [finished before: kept]" if run.get("kept") else ""))  # fmt: skip
    by_side = {side: [r for r in runs if r["side"] == side] for side in SIDES}
    ratios = {side: {figure: ratio(by_side[side], by_side["ours"], figure) for figure in FIGURES}
              for side in SIDES[1:]}  # fmt: skip
    summary = {
        side: {"competent": sum(r["competent"] for r in rs), "runs": len(rs),
               "median_train_time_s": float(np.median([r["train_time_s"] for r in rs])),
               "median_steps": float(np.median([r["steps"] for r in rs]))}
        for side, rs in by_side.items()
    }  # fmt: skip
    record = {
        "benchmark": "sb3-race", "seeds": seeds, "steps": steps, "minutes": minutes,
        "eval_every": eval_every, "order": {seed: order(seed) for seed in seeds},
        "validation_targets": len(targets), "sb3_settings": settings,
        "sb3_settings_source": sides.ZOO_SOURCE, "sb3_version": sb3.__version__,
        "ours_config": config_dict(make_config("sarl")), "threads": torch.get_num_threads(),
        "load_average": [load_start, sides.load_average()],
    }  # fmt: skip
    figures = {
        "ratios": ratios,
        "ratio_is": RATIO_IS,
        "interval": "95 %, whole-seed bootstrap of the mean log ratio "
                    "(decentral.analysis.statistics.over_runs, expanded percentile)",
        "sides": summary,
        "runs": [{k: v for k, v in r.items() if k != "evaluations"} for r in runs],
        "wall_s": time.perf_counter() - started,
    }  # fmt: skip
    (folder / "race.json").write_text(json.dumps({**figures, "settings": record,
                                                  "runs": runs}, indent=1))  # fmt: skip
    paths = write_curves(folder, runs)
    prov = provenance(**record)
    (folder / "provenance.json").write_text(json.dumps(prov, indent=1, default=str))
    names = {"sb3-batched": "SB3 on our batched model", "sb3-mujoco": "SB3 on MuJoCo"}
    for side, r in ratios.items():
        _say(_line(names[side], r))
    _say(f"wrote {folder / 'race.json'}, {', '.join(map(str, paths))}, provenance.json "
         f"({figures['wall_s']:.0f} s)")  # fmt: skip
    return {**figures, "settings": record, "out": str(folder)}


def _finished_run(path: Path, inputs: str) -> dict[str, Any] | None:
    """The run saved at ``path`` if it finished with the same ``inputs`` (a race cut short
    and started again keeps its finished runs; each run's load average is in its record)."""
    try:
        run = json.loads(path.read_text())
    except (OSError, ValueError):
        return None
    return {**run, "kept": True} if run.get("inputs") == inputs else None


def write_curves(out: Path, runs: list[dict[str, Any]]) -> list[Path]:
    """``curves.csv`` and ``curves.png``: validation success rate of every run's evaluations
    against training time and steps."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from decentral.learned.policy.evaluate import COMPETENCE

    columns = ("side", "seed", "step", "train_time_s", "success_rate", "median_final_distance_m",
               "competent")  # fmt: skip
    with open(out / "curves.csv", "w", newline="") as fh:
        writer = csv.writer(fh)
        writer.writerow(columns)
        for run in runs:
            for e in run["evaluations"]:
                writer.writerow([run["side"], run["seed"], *(e[c] for c in columns[2:])])
    colours = dict(zip(SIDES, ("tab:blue", "tab:orange", "tab:green"), strict=True))
    fig, axes = plt.subplots(1, 2, figsize=(10, 3.6), sharey=True)
    for run in runs:
        rows = run["evaluations"]
        for ax, x in zip(axes, ("train_time_s", "step"), strict=True):
            ax.plot([e[x] for e in rows], [e["success_rate"] for e in rows], "-o", ms=3, lw=1,
                    color=colours[run["side"]], alpha=0.7)  # fmt: skip
    for side, colour in colours.items():
        axes[0].plot([], [], "-o", color=colour, label=side)
    for ax, label in zip(axes, ("training time [s]", "environment steps"), strict=True):
        ax.axhline(COMPETENCE, color="k", ls="--", lw=0.8)
        ax.set(xlabel=label, xscale="log")
    axes[0].set_ylabel("validation success rate")
    axes[0].legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(out / "curves.png", dpi=100)
    plt.close(fig)
    return [out / "curves.csv", out / "curves.png"]


def sb3_race(
    quick: Annotated[
        bool, typer.Option(help="tiny budgets (16 384 steps, 0.1 min): a smoke test")
    ] = False,
    seeds: Annotated[
        str | None, typer.Option(help="seeds per side: 1-3, 1,3,7", show_default="1-3")
    ] = None,
    steps: Annotated[
        int | None,
        typer.Option(help="step cap of every run", show_default="our recipe's total_steps"),
    ] = None,
    minutes: Annotated[
        float | None, typer.Option(help="training-time cap of each SB3 run", show_default="30")
    ] = None,
    eval_every: Annotated[
        int | None, typer.Option(help="steps between evaluations", show_default="100000")
    ] = None,
    out: Annotated[
        Path | None, typer.Option(help="output folder", show_default="runs/sb3-race")
    ] = None,
) -> dict[str, Any]:
    """SB3 PPO (rl-zoo settings) on our batched model and on MuJoCo against our trainer, to
    the same competence criterion, >= 2 seeds each, one run after another: the ratios SB3 /
    ours in training time and in steps to competence, with intervals over seeds. Started
    again with the same options, it keeps the runs that finished.
    \f
    Args:
        quick: tiny budgets (one evaluation per run); options given override them.
        seeds: the seeds each side trains.
        steps: the step cap of every run (default: our recipe's ``total_steps``).
        minutes: the training-time cap of each SB3 run.
        eval_every: environment steps between evaluations (default with ``quick``: the
            step cap, so that only the policy at the cap is evaluated).
        out: the output folder (default ``runs/sb3-race``, with ``quick`` ``-quick``).
    """
    from decentral.experiments.storage import prepare_output_dir
    from decentral.learned.algorithms.seeds import parse_seeds
    from decentral.learned.algorithms.train import make_config

    chosen = parse_seeds(seeds or (QUICK if quick else RACE)["seeds"])
    if steps is None:
        steps = QUICK["steps"] if quick else make_config("sarl").total_steps
    if minutes is None:
        minutes = QUICK["minutes"] if quick else RACE["minutes"]
    if eval_every is None:
        eval_every = steps if quick else RACE["eval_every"]
    if len(chosen) < 2:
        raise ConfigError(f"--seeds {seeds!r}: at least 2 seeds (an interval over seeds)")
    if steps < 1 or eval_every < 1 or not (0 < minutes < math.inf):
        raise ConfigError(f"--steps and --eval-every must be >= 1 and --minutes > 0; got "
                          f"{steps}, {eval_every} and {minutes}")  # fmt: skip
    _sb3()
    folder = prepare_output_dir(out or Path("runs/sb3-race-quick" if quick else "runs/sb3-race"))
    return race(chosen, steps, minutes, eval_every, folder)
