"""Wall-clock time on this CPU until each learned policy reaches nominal success in MuJoCo.

For each method (sarl, marl-global, marl-partial) train from scratch with
:func:`decentral.learned.algorithms.train.train`,
evaluating in MuJoCo every ``--eval-every`` steps on
p1, p2, p3 and random targets (20 s episodes); success = median final distance <= 3 cm.
Prints the training time (MuJoCo evaluations excluded) and steps at first success, then the
policy's final distances (40 s episodes) under nominal, disabled_arm and perturbed_start,
with the median gap to the geometric optimum (what the frozen arm's pose allows).

    python benchmarks/bench_learning.py                       # all three, ~10 min budget each
    python benchmarks/bench_learning.py --algos sarl --max-steps 20000000
    python benchmarks/bench_learning.py --shipped             # only evaluate shipped policies
"""

from __future__ import annotations

import argparse
import tempfile
import time

from decentral.episode.world import DEFAULT_DURATION
from decentral.learned.algorithms.ppo import ALGOS
from decentral.learned.algorithms.train import train
from decentral.learned.policy import controller as policy
from decentral.learned.policy.evaluate import evaluate

CONDITIONS = ("nominal", "disabled_arm", "perturbed_start")
FACTORIES = {
    "sarl": policy.sarl,
    "marl-global": policy.marl_global,
    "marl-partial": policy.marl_partial,
}


def report(label: str, controllers) -> None:
    for condition in CONDITIONS:
        t0 = time.perf_counter()
        result = evaluate(controllers, condition, duration=DEFAULT_DURATION)
        finals = "  ".join(f"{k} {v * 100:6.1f}" for k, v in result["final_distance"].items())
        gap = result["median_gap_to_optimum"] * 100
        print(
            f"  {label:13s} {condition:16s} median {result['median_final_distance'] * 100:6.1f} cm"
            f" (gap to optimum {gap:5.1f} cm)  [{finals}] cm  ({time.perf_counter() - t0:.0f} s)",
            flush=True,
        )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--algos", nargs="+", default=list(ALGOS), choices=ALGOS)
    parser.add_argument(
        "--max-steps",
        type=int,
        default=None,
        help="training budget per method (default: the config's total_steps)",
    )
    parser.add_argument("--eval-every", type=int, default=1_000_000)
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--threads", type=int, default=1, help="torch CPU threads for training")
    parser.add_argument("--shipped", action="store_true", help="only evaluate shipped policies")
    parser.add_argument("--dir", default=None, help="with --shipped: read <dir>/<algo>.pt instead")
    args = parser.parse_args()

    if args.shipped:
        for algo in args.algos:
            source = f"{args.dir}/{algo}.pt" if args.dir else algo
            report(algo, FACTORIES[algo](source))
        return
    for algo in args.algos:
        with tempfile.TemporaryDirectory() as out:
            summary = train(
                algo,
                out,
                total_steps=args.max_steps,
                seed=args.seed,
                eval_every=args.eval_every,
                stop_on_success=True,
                progress=False,
                threads=args.threads,
            )
            hit = summary["success_at"]
            if hit:
                print(
                    f"{algo}: nominal success after {hit['train_time']:.0f} s of training "
                    f"({hit['step'] / 1e6:.1f} M steps; wall incl. MuJoCo evals "
                    f"{summary['wall_time_s']:.0f} s)",
                    flush=True,
                )
            else:
                print(
                    f"{algo}: no nominal success within {summary['steps'] / 1e6:.1f} M steps "
                    f"({summary['train_time_s']:.0f} s of training)",
                    flush=True,
                )
            report(algo, FACTORIES[algo](summary["checkpoint"]))


if __name__ == "__main__":
    main()
