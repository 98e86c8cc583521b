"""Trained policies as controllers, loaded from checkpoints (the shipped ones by default).

* :func:`sarl` -- one controller driving base and arm from the global observation;
* :func:`marl_global`, :func:`marl_partial` -- ``[base controller, arm controller]``;
* :func:`marl_global_base`, :func:`marl_partial_arm`, ... -- one agent's part, to mix with
  any other controller, e.g. ``Team([marl_partial_base(), ArmIKPI()])``;
* :func:`sarl_paper_reward`, ... -- the reward ablation (the paper's exact reward).

Each loads a shipped seed (``run="3"``, the spec ``sarl@3``; default
:data:`~decentral.learned.checkpoint.DEFAULT_SEED`) or a ``checkpoint`` file.

Evaluation is deterministic: the command is the policy mean, clipped to the normalised
action box and scaled to command units; the world applies its limits on top.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
import torch

from decentral.agents import command_slices
from decentral.errors import CheckpointError
from decentral.interface import Controller
from decentral.learned.checkpoint import (
    DEFAULT_SEED,
    build_actor,
    load_checkpoint,
    shipped_path,
    shipped_seeds,
)
from decentral.observability import Observation
from decentral.registry import drives, runs


class PolicyController(Controller):
    """One actor of a checkpoint: normalise the observation, take the mean, scale it."""

    def __init__(self, actor: dict[str, Any], path: str, name: str) -> None:
        self.net = build_actor(actor, path)
        self.agents = tuple(actor["agents"])
        self.observation_set = str(actor["observation_set"])
        self.name = name
        self.checkpoint = path  # the file it came from (provenance of exports)
        self.layout = [(str(n), int(s)) for n, s in actor["layout"]]
        self.mean = actor["obs_mean"].double().numpy()
        self.std = np.sqrt(actor["obs_var"].double().numpy() + 1e-8)
        self.clip = float(actor["obs_clip"])
        self.scale = actor["action_scale"].double().numpy()
        self._splits = list(command_slices(self.agents).items())

    def action(self, vector: np.ndarray) -> np.ndarray:
        """Deterministic normalised action in [-1, 1] for one flat observation vector."""
        z = np.clip((np.asarray(vector, dtype=float) - self.mean) / self.std, -self.clip, self.clip)
        with torch.no_grad():
            mean = self.net(torch.as_tensor(z, dtype=torch.float32).unsqueeze(0))[0]
        return np.clip(mean.double().numpy(), -1.0, 1.0)

    def act(self, obs: Mapping[str, Observation]) -> dict[str, np.ndarray]:
        command = self.action(obs[self.agents[0]].vector()) * self.scale
        return {agent: command[part].copy() for agent, part in self._splits}


def load_controllers(
    checkpoint: str | Path, agents: tuple[str, ...] | None = None, label: str | None = None
) -> list[PolicyController]:
    """Controllers for every actor of ``checkpoint`` (or only the one driving ``agents``)."""
    data = load_checkpoint(checkpoint)
    path = data["path"]
    label = label or str(data.get("algo", Path(path).stem))
    actors = data["actors"]
    if agents is not None:
        actors = [a for a in actors if tuple(a["agents"]) == tuple(agents)]
        if not actors:
            split = " / ".join("+".join(a["agents"]) for a in data["actors"])
            raise CheckpointError(
                f"checkpoint {path} has no actor driving exactly {'+'.join(agents)}; "
                f"its agent split is {split}"
            )
    out = []
    for actor in actors:
        suffix = "" if len(data["actors"]) == 1 else "-" + "+".join(actor["agents"])
        out.append(PolicyController(actor, path, f"{label}{suffix}"))
    return out


def _expect(controllers: list[PolicyController], split: list[tuple[str, ...]], path) -> None:
    got = [c.agents for c in controllers]
    if got != split:
        raise CheckpointError(
            f"checkpoint {path} splits agents as {_split(got)}; expected {_split(split)}"
        )


def _split(split: list[tuple[str, ...]]) -> str:
    return " / ".join("+".join(agents) for agents in split)


def _checkpoint(algo: str, checkpoint: str | Path | None, run: str | None, family=None):
    """The file a factory loads: ``checkpoint`` as given, else the shipped seed ``run``
    (default :data:`~decentral.learned.checkpoint.DEFAULT_SEED`) of ``algo``."""
    if checkpoint is not None:
        if run is not None:
            raise CheckpointError(f"give a checkpoint or a shipped seed ({algo}@N), not both")
        return checkpoint
    seed = DEFAULT_SEED if run is None else int(run)
    return shipped_path(algo, seed, family)


def _label(algo: str, checkpoint: str | Path | None, run: str | None) -> str:
    return algo if checkpoint is not None else f"{algo}@{run or DEFAULT_SEED}"


def _seeds(algo: str, family: str | None = None):
    return lambda: [str(s) for s in shipped_seeds(algo, family)]


def _whole(algo: str, checkpoint, run, family=None, name=None) -> list[PolicyController]:
    """Every actor of a shipped (or given) checkpoint of ``algo``, checked for its split."""
    path = _checkpoint(algo, checkpoint, run, family)
    controllers = load_controllers(path, label=_label(name or algo, checkpoint, run))
    split = [("base", "arm")] if algo == "sarl" else [("base",), ("arm",)]
    _expect(controllers, split, path)
    return controllers


@drives("base", "arm")
@runs(_seeds("sarl"), kind="shipped seed")
def sarl(checkpoint: str | Path | None = None, run: str | None = None) -> PolicyController:
    """The single-agent policy: one controller for base and arm (global observation)."""
    return _whole("sarl", checkpoint, run)[0]


@drives("base", "arm")
@runs(_seeds("marl-global"), kind="shipped seed")
def marl_global(
    checkpoint: str | Path | None = None, run: str | None = None
) -> list[PolicyController]:
    """MARL with global observations: ``[base, arm]`` controllers."""
    return _whole("marl-global", checkpoint, run)


@drives("base", "arm")
@runs(_seeds("marl-partial"), kind="shipped seed")
def marl_partial(
    checkpoint: str | Path | None = None, run: str | None = None
) -> list[PolicyController]:
    """MARL with local observations: ``[base, arm]`` controllers."""
    return _whole("marl-partial", checkpoint, run)


def _part(algo: str, agent: str, checkpoint, run) -> PolicyController:
    path = _checkpoint(algo, checkpoint, run)
    return load_controllers(path, (agent,), label=_label(algo, checkpoint, run))[0]


@drives("base")
@runs(_seeds("marl-global"), kind="shipped seed")
def marl_global_base(checkpoint: str | Path | None = None, run: str | None = None):
    return _part("marl-global", "base", checkpoint, run)


@drives("arm")
@runs(_seeds("marl-global"), kind="shipped seed")
def marl_global_arm(checkpoint: str | Path | None = None, run: str | None = None):
    return _part("marl-global", "arm", checkpoint, run)


@drives("base")
@runs(_seeds("marl-partial"), kind="shipped seed")
def marl_partial_base(checkpoint: str | Path | None = None, run: str | None = None):
    return _part("marl-partial", "base", checkpoint, run)


@drives("arm")
@runs(_seeds("marl-partial"), kind="shipped seed")
def marl_partial_arm(checkpoint: str | Path | None = None, run: str | None = None):
    return _part("marl-partial", "arm", checkpoint, run)


# --- the reward ablation: the same methods trained with the paper's exact reward ----------

#: the folder (under ``checkpoints/``) and name suffix of the paper-reward ablation
PAPER_REWARD = "paper-reward"


def _paper_reward(algo: str):
    @drives("base", "arm")
    @runs(_seeds(algo, PAPER_REWARD), kind="shipped seed")
    def factory(run: str | None = None) -> list[PolicyController]:
        return _whole(algo, None, run, PAPER_REWARD, name=f"{algo}-{PAPER_REWARD}")

    factory.__doc__ = f"``{algo}`` trained with the paper's exact reward (an ablation)."
    factory.variant_of = algo  # an ablation: named, not in "*"
    return factory


sarl_paper_reward = _paper_reward("sarl")
marl_global_paper_reward = _paper_reward("marl-global")
marl_partial_paper_reward = _paper_reward("marl-partial")
