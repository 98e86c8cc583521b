"""Multi-agent benchmark tasks for the observability sweep (the paper's first experiment).

Each task is a batch of environments stepped at once, behind one small protocol
(:class:`MultiAgentTask`) that :mod:`decentral.learned.mappo` trains on:

* ``simple-spread`` -- mpe2's simple_spread, each agent seeing its k nearest agents
  (:mod:`decentral.learned.tasks.simple_spread`);
* ``pursuit`` -- PettingZoo SISL pursuit with an observation window of range k
  (:mod:`decentral.learned.tasks.pursuit`).

Evaluation always runs on the real package; a batched twin is used for training only where
a test shows it matches the package step for step.
"""

from __future__ import annotations

from typing import NamedTuple, Protocol

import torch


class TaskStep(NamedTuple):
    """What :meth:`MultiAgentTask.step` returns (E environments, N agents)."""

    #: (E, N, obs_size) float32 -- each agent's own observation (after auto-reset)
    obs: torch.Tensor
    #: (E, state_size) float32 -- the global state for the centralized critic (after reset)
    state: torch.Tensor
    #: (E, N) float32 -- each agent's reward for this step
    reward: torch.Tensor
    #: (E,) bool -- the episode ended this step (time limit or task end); then reset
    done: torch.Tensor
    #: (E,) bool -- of the ended ones, those ended by the time limit (bootstrap from these)
    truncated: torch.Tensor
    #: (E, state_size) float32 -- the global state before the reset (rows of done envs)
    final_state: torch.Tensor
    #: per ended episode: its return (summed over steps, averaged over agents)
    episode_returns: list[float]


class MultiAgentTask(Protocol):
    """A batch of cooperative multi-agent environments with discrete actions."""

    num_envs: int
    num_agents: int
    obs_size: int
    state_size: int
    num_actions: int

    def reset(self) -> tuple[torch.Tensor, torch.Tensor]:
        """Reset every environment; return ``(obs (E, N, obs_size), state (E, state_size))``."""
        ...

    def step(self, actions: torch.Tensor) -> TaskStep:
        """Step every environment with ``actions`` (E, N) int64; auto-reset ended ones."""
        ...
