"""The recipes that ship seeds: the shipped one behind ``sarl@N`` and the named ones
(``sarl-paper-reward@N``, ``sarl-randomized@N``, ...), each with the command that trains it.

One table for the CLI's help, ``scripts/ship_seeds.py``, the shipped-results check and
``decentral bench seeds --family``; it imports nothing heavy (the CLI reads it on start).
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Recipe:
    """How one shipped family of seeds is trained: the shipped seeds (``family`` None) or a
    named recipe, shipped under ``checkpoints/<family>/`` as the controllers
    ``<algo>-<family>@N`` (not in ``*``)."""

    family: str | None
    #: the folder under ``runs/seeds/`` its seeds train into (``scripts/ship_seeds.py``)
    runs: str
    #: ``decentral train`` options beyond the shared budget (steps, evaluation interval)
    options: str
    #: what it changes against the shipped recipe
    what: str


#: the faults the fault-trained recipe trains under: one of each agent's, neither of them a
#: fault the paper's protocol reports on (validation is not test)
TRAINING_FAULTS = ("disabled_base", "locked_elbow")
#: the budget every recipe shares (``docs/learned.md``, "The budget, and one trial per method")
BUDGET_OPTIONS = "--steps 20000000 --eval-every 2000000"
#: every recipe that ships seeds, by family (None: the shipped seeds behind ``sarl@N``, ...)
RECIPES: dict[str | None, Recipe] = {
    r.family: r
    for r in (
        Recipe(None, "tuned", "--seeds 1-10", "the shipped recipe"),
        Recipe("paper-reward", "paper", "--seeds 1-5 --reward paper",
               "the paper's exact reward, RewardConfig.paper()"),
        Recipe("randomized", "randomized", "--seeds 1-5 --randomize all",
               "domain randomisation over every range, ModelConfig(randomize=RANDOMIZABLE)"),
        # faults apart from those the paper's protocol reports (disabled_arm, perturbed_start)
        Recipe("fault-trained", "fault-trained",
               f"--seeds 1-5 --train-under-faults {','.join(TRAINING_FAULTS)}",
               "30 % of the episodes under " + " or ".join(TRAINING_FAULTS)),
    )
}  # fmt: skip
#: the named recipes (folders under ``checkpoints/``) and what they change
FAMILIES = {name: r.what for name, r in RECIPES.items() if name is not None}


def train_command(recipe: Recipe) -> str:
    """The command that trains a recipe's seeds (``ALGO`` for each method)."""
    return f"decentral train ALGO {BUDGET_OPTIONS} {recipe.options} --out runs/seeds/{recipe.runs}"


__all__ = ["BUDGET_OPTIONS", "FAMILIES", "RECIPES", "TRAINING_FAULTS", "Recipe", "train_command"]
