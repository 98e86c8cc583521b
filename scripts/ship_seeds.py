"""Ship finished seed runs: copy ``RUNS/<recipe>/<algo>/seed<N>/`` (those with a
``DONE`` file) into ``learned/checkpoints/[<family>/]<algo>/seed<N>.*`` and redraw each
method's across-seeds learning-curve figure (``curves.png`` beside its seeds).

    python scripts/ship_seeds.py [RUNS] [--commit SHA] [--eval-every N] [--only paper,...]
"""

from __future__ import annotations

import argparse
from pathlib import Path

from decentral.learned.algorithms.curves import plot_seed_curves
from decentral.learned.algorithms.ppo import ALGOS
from decentral.learned.algorithms.recipes import RECIPES
from decentral.learned.algorithms.seeds import ship_run
from decentral.learned.policy.checkpoint import CHECKPOINT_DIR, shipped_dir

#: run folder -> shipped family
FAMILIES = {recipe.runs: family for family, recipe in RECIPES.items()}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("runs", nargs="?", default="runs/seeds", type=Path)
    parser.add_argument("--commit", help="the git commit the runs were trained at")
    parser.add_argument("--eval-every", type=int, help="their evaluation interval, if unrecorded")
    parser.add_argument("--only", help="recipes' run folders to ship, e.g. paper,randomized")
    args = parser.parse_args()
    only = set(args.only.split(",")) if args.only else set(FAMILIES)
    if only - set(FAMILIES):
        parser.error(f"--only {args.only}: accepted: {', '.join(FAMILIES)}")
    extra = {"trained_at_commit": args.commit, "source": str(args.runs)} if args.commit else {}
    defaults = {"eval_every": args.eval_every} if args.eval_every else {}
    new: set[tuple[str, str | None]] = set()
    for folder, family in FAMILIES.items():
        if folder not in only:
            continue
        for algo in ALGOS:
            for run in sorted((args.runs / folder / algo).glob("seed*")):
                seed = run.name.removeprefix("seed")
                if not seed.isdigit() or not (run / "DONE").is_file():
                    print(f"skip {run} (not finished)")
                    continue
                shipped = shipped_dir(algo, family) / f"seed{seed}.json"
                if shipped.is_file() and shipped.stat().st_mtime >= (run / "DONE").stat().st_mtime:
                    continue  # shipped already
                ship_run(run, algo, int(seed), family, CHECKPOINT_DIR, extra, defaults)
                print(f"shipped {run} -> {shipped_dir(algo, family)}/seed{seed}.*")
                new.add((algo, family))
    for algo, family in sorted(new, key=str):
        figure = plot_seed_curves(algo, shipped_dir(algo, family) / "curves.png", family)
        print(f"drew {figure}")


if __name__ == "__main__":
    main()
