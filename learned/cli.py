"""``decentral train``: a plug-in command, added through the entry-point group
``decentral.cli`` (``train = "decentral.learned.cli:register"``)."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Annotated

import typer
from rich.console import Console

from decentral.errors import ConfigError
from decentral.learned.algorithms.resume import RESUME_EVERY
from decentral.learned.algorithms.splits import ALGORITHMS

console = Console()


_RAY_PIP_HELP = (
    "with --address: the cluster's nodes get decentral's requirements pinned to this "
    "machine's versions through Ray's runtime_env pip (--no-ray-pip: the nodes have them)"
)


def train(
    algo: Annotated[str, typer.Argument(help=" | ".join(ALGORITHMS.names()))],
    out: Annotated[
        Path | None,
        typer.Option(help="folder [default: runs/train; with --seeds runs/seeds]"),
    ] = None,
    steps: Annotated[
        int | None, typer.Option(help="environment steps [default: the shipped seeds']")
    ] = None,
    seed: Annotated[
        int | None, typer.Option(help="one seed [default: the shipped default]")
    ] = None,
    seeds: Annotated[
        str | None,
        typer.Option(help="many seeds: 1-5, 1,3,7 or 1-3,7; each into OUT/ALGO/seedN/"),
    ] = None,
    workers: Annotated[
        int, typer.Option(help="with --seeds: seeds trained at once (0 = all cores)")
    ] = 0,
    backend: Annotated[str, typer.Option(help="with --seeds: local | ray")] = "local",
    address: Annotated[
        str | None, typer.Option(help="with --backend ray: a running cluster's address")
    ] = None,
    ray_pip: Annotated[bool, typer.Option("--ray-pip/--no-ray-pip", help=_RAY_PIP_HELP)] = True,
    reward: Annotated[
        str, typer.Option(help="tuned (ours) | paper (the paper's exact reward, the ablation)")
    ] = "tuned",
    eval_every: Annotated[
        int | None,
        typer.Option(help="MuJoCo evaluation every N steps; the best is kept [default: shipped]"),
    ] = None,
    randomize: Annotated[
        str | None,
        typer.Option(
            help="domain randomisation, drawn per episode in the ranges of "
            "decentral.robot.ranges: NAME[,NAME] or all (a bad name lists the accepted)"
        ),
    ] = None,
    under_faults: Annotated[
        str | None,
        typer.Option(
            "--train-under-faults",
            help="conditions trained in 30 % of the episodes, split evenly: NAME[,NAME] "
            "(e.g. disabled_base,locked_elbow; keep them apart from the faults you report on)",
        ),
    ] = None,
    resume_every: Annotated[
        int,
        typer.Option(
            help="steps between resume checkpoints (0: none); a killed run started again "
            "with the same options continues from its last one"
        ),
    ] = RESUME_EVERY,
) -> None:
    """Train a policy on the batched model, or many seeds of it (defaults: the shipped
    seeds' steps and evaluation interval).

    On the same machine, the same seed gives bit-identical weights, also when a killed run
    was resumed (OUT/ALGO.resume.pt; with --seeds OUT/ALGO/seedN/ALGO.resume.pt).
    On another machine, it gives a statistically equivalent policy: the weights may differ."""
    from decentral.experiments.execution import Execution
    from decentral.experiments.storage import prepare_output_dir
    from decentral.learned.algorithms.seeds import parse_seeds, train_seeds
    from decentral.learned.algorithms.train import train as run_training
    from decentral.learned.model.batched import ModelConfig
    from decentral.learned.policy.checkpoint import shipped_path
    from decentral.task.reach import RewardConfig

    rewards = {"tuned": None, "paper": "paper-reward"}
    if reward not in rewards:
        raise ConfigError(f"unknown reward {reward!r}; accepted: tuned, paper")
    if seed is not None and seeds is not None:
        raise ConfigError("give --seed N or --seeds SPEC, not both")
    shipped_file = shipped_path(algo, None, rewards[reward], ".json")
    if not shipped_file.is_file():  # the tuned seeds' defaults
        shipped_file = shipped_path(algo, None, None, ".json")
    if algo not in ALGORITHMS or not shipped_file.is_file():
        raise ALGORITHMS.unknown(algo)
    shipped = json.loads(shipped_file.read_text())
    steps = shipped["config"]["total_steps"] if steps is None else steps
    eval_every = _shipped_eval_every(shipped) if eval_every is None else eval_every
    if steps < 1 or eval_every < 1:
        raise ConfigError(f"--steps and --eval-every must be >= 1, got {steps} and {eval_every}")
    if resume_every < 0:
        raise ConfigError(
            f"--resume-every must be >= 0 (0: no resume checkpoints), got {resume_every}"
        )
    options = dict(total_steps=steps, eval_every=eval_every, resume_every=resume_every or None,
                   train_under_faults=under_faults or False)  # fmt: skip
    if reward == "paper":
        options["reward"] = RewardConfig.paper()
    if randomize is not None:
        options["model"] = ModelConfig(randomize=_randomized(randomize))
    if seeds is not None:
        chosen = parse_seeds(seeds)
        execution = Execution(backend, workers, address, ray_pip)
        out = out or Path("runs/seeds")
        done = train_seeds(algo, chosen, out, execution=execution, **options)
        console.print_json(json.dumps(done, default=str))
        console.print(f"wrote {out}/{algo}/seed{{{','.join(map(str, chosen))}}}/")
        return
    out = out or Path("runs/train")
    seed = shipped["seed"] if seed is None else seed
    prepare_output_dir(out)
    summary = run_training(algo, out_dir=out, seed=seed, **options)
    console.print_json(json.dumps(summary, default=str))
    console.print(f"wrote {out}/{algo}.pt, {algo}.json, {algo}_curve.csv, {algo}_curve.png")


def _randomized(spec: str) -> tuple[str, ...]:
    """The parameters ``--randomize`` names (``all``: every one the model randomises)."""
    from decentral.learned.model.randomization import RANDOMIZABLE

    names = [name.strip() for name in spec.split(",") if name.strip()]
    if not names:
        raise ConfigError(
            f"--randomize {spec!r}: accepted: all, or NAME[,NAME] of {', '.join(RANDOMIZABLE)}"
        )
    return RANDOMIZABLE if names == ["all"] else tuple(names)


def _shipped_eval_every(shipped: dict) -> int:
    """The interval of the shipped seed's MuJoCo evaluations (1 M steps if unknown)."""
    return int(shipped.get("eval_every") or 1_000_000)


def register(app: typer.Typer) -> None:
    """Add ``train`` to the ``decentral`` command.

    Args:
        app: the root ``decentral`` app.
    """
    app.command()(train)
