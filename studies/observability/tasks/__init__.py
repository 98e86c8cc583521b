"""Multi-agent benchmark tasks for the observability sweep (the paper's first experiment).

Each task is a batch of environments stepped at once, behind one small protocol
(:class:`MultiAgentTask`) that :mod:`decentral.studies.observability.mappo` trains on:

* ``simple-spread`` -- mpe2's simple_spread, each agent seeing its k nearest agents
  (:mod:`decentral.studies.observability.tasks.simple_spread`);
* ``pursuit`` -- PettingZoo SISL pursuit with an observation window of range k
  (:mod:`decentral.studies.observability.tasks.pursuit`).

Evaluation always runs on the real package; a batched twin is used for training only where
a test shows it matches the package step for step.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, NamedTuple, Protocol

import numpy as np
import torch

from decentral.errors import ConfigError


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


def is_whole(value: Any) -> bool:
    """``value`` is an integer (Python or numpy), not a bool."""
    return isinstance(value, (int, np.integer)) and not isinstance(value, bool)


def check_actions(actions: Any, shape: tuple[int, ...], num_actions: int) -> np.ndarray:
    """``actions`` as an array if they are integers of ``shape`` in ``0..num_actions - 1``,
    else a one-line :class:`~decentral.errors.ConfigError` saying what was given."""
    actions = np.asarray(actions)
    accepted = f"accepted: shape {shape}, integers 0..{num_actions - 1}"
    if actions.shape != shape or not np.issubdtype(actions.dtype, np.integer):
        raise ConfigError(f"actions of shape {actions.shape} and dtype {actions.dtype}; {accepted}")
    if actions.size and (actions.min() < 0 or actions.max() >= num_actions):
        raise ConfigError(
            f"an action outside 0..{num_actions - 1} (min {actions.min()}, max "
            f"{actions.max()}); {accepted}"
        )
    return actions


def package_returns(
    env: Any,
    observe: Callable[[dict[str, Any]], np.ndarray],
    policy: Callable[[np.ndarray], np.ndarray],
    episodes: int,
    reset_seed: Callable[[int], int | None],
    num_actions: int,
) -> list[float]:
    """Run ``policy`` for ``episodes`` episodes of a PettingZoo parallel ``env`` (closed
    afterwards); return each episode's ``sum_t mean_i r_i(t)`` with the package's rewards.

    ``observe(obs_dict)`` gives the ``(N, obs_size)`` float32 observations the policy sees;
    episode ``j`` is reset with ``seed=reset_seed(j)``.
    """
    names = list(env.possible_agents)
    returns = []
    try:
        for episode in range(episodes):
            obs, _ = env.reset(seed=reset_seed(episode))
            total = 0.0
            while env.agents:
                actions = check_actions(policy(observe(obs)), (len(names),), num_actions)
                obs, rewards, _, _, _ = env.step(
                    {name: int(a) for name, a in zip(names, actions, strict=True)}
                )
                total += float(np.mean([rewards[name] for name in names]))
            returns.append(total)
    finally:
        env.close()
    return returns
