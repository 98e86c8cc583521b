"""The pursuit twin: E environments of PettingZoo SISL pursuit stepped at once in numpy,
equal to the package's ``parallel_env`` step for step (the rules and seeds:
:mod:`decentral.studies.observability.tasks.pursuit`)."""

from __future__ import annotations

from typing import Any

import numpy as np
import torch

from decentral.errors import ConfigError
from decentral.studies.observability.tasks import TaskStep, check_actions, is_whole
from decentral.studies.observability.tasks.pursuit import (
    NUM_ACTIONS,
    PursuitConfig,
    episode_seed,
    grid_tables,
    package_kwargs,
)


class VecPursuit:
    """E pursuit environments stepped at once, equal to ``parallel_env`` step for step (see
    the module docstring), with auto-reset; implements
    :class:`decentral.studies.observability.tasks.MultiAgentTask`.

    The state is plain numpy: the cells ``x * y_size + y`` of the pursuers ``(E, N)`` and of
    the evaders ``(E, M)`` (:attr:`pursuers`, :attr:`evaders` give them as ``(x, y)``),
    ``alive (E, M)`` bool (evaders still in the game), ``frames (E,)``. The package's
    ``Pursuit`` object draws each reset and hands over its generator, which then draws that
    episode's evader moves. ``episodes[e]`` counts the episodes environment e has started and
    ``episode_seeds[e]`` is the seed of its current one. Observations, states and rewards
    come out as float32 tensors on ``device``.
    """

    num_actions: int = NUM_ACTIONS

    def __init__(
        self,
        config: PursuitConfig,
        num_envs: int,
        seed: int = 0,
        device: str | torch.device = "cpu",
    ) -> None:
        from pettingzoo.sisl.pursuit.pursuit_base import Pursuit

        if not is_whole(num_envs) or num_envs < 1:
            raise ConfigError(
                f"num_envs={num_envs!r} is not a positive whole number; accepted: 1, 2, ..."
            )
        episode_seed(seed, 0, 0)  # validates seed
        self.config = config
        self.seed = int(seed)
        self.num_envs = int(num_envs)
        self.num_agents = config.n_pursuers
        self.obs_size = config.obs_size
        self.state_size = config.state_size
        self.device = torch.device(device)
        self._package = Pursuit(**package_kwargs(config))  # draws every reset
        self.map_matrix = np.asarray(self._package.map_matrix)
        self._tables = grid_tables(config, self.map_matrix)
        e = self.num_envs
        self.pursuer_cells = np.zeros((e, config.n_pursuers), dtype=np.int64)
        self.evader_cells = np.zeros((e, config.n_evaders), dtype=np.int64)
        self.alive = np.zeros((e, config.n_evaders), dtype=bool)
        self.frames = np.zeros(e, dtype=np.int64)
        self.returns = np.zeros(e, dtype=np.float64)
        self.episodes = np.zeros(e, dtype=np.int64)
        self.episode_seeds = np.zeros(e, dtype=np.int64)
        self._rngs: list[Any] = [None] * e
        self._started = False

    @property
    def pursuers(self) -> np.ndarray:
        """The pursuers' ``(x, y)``, ``(E, N, 2)``."""
        return np.stack(np.divmod(self.pursuer_cells, self.config.y_size), axis=-1)

    @property
    def evaders(self) -> np.ndarray:
        """The evaders' ``(x, y)``, ``(E, M, 2)`` (those not ``alive`` are out of the game)."""
        return np.stack(np.divmod(self.evader_cells, self.config.y_size), axis=-1)

    # -- state --------------------------------------------------------------------------
    def _reset_env(self, index: int) -> None:
        """Start the next episode of environment ``index`` with the package's own reset."""
        package, ys = self._package, self.config.y_size
        seed = episode_seed(self.seed, index, int(self.episodes[index]))
        package._seed(seed)
        package.reset()
        self.pursuer_cells[index] = [
            a.current_pos[0] * ys + a.current_pos[1] for a in package.pursuers
        ]
        self.evader_cells[index] = [
            a.current_pos[0] * ys + a.current_pos[1] for a in package.evaders
        ]
        self.alive[index] = True
        self.frames[index] = 0
        self.returns[index] = 0.0
        self.episode_seeds[index] = seed
        self.episodes[index] += 1
        self._rngs[index] = package.np_random

    def observe(self) -> np.ndarray:
        """Every pursuer's observation, ``(E, N, 3 k^2)`` float32 numpy."""
        return self._tables.observe(self.pursuer_cells, self.evader_cells, self.alive)

    def global_state(self) -> np.ndarray:
        """The global state, ``(E, 3 X Y)`` float32 numpy (:func:`state_layout`)."""
        return self._tables.state(self.pursuer_cells, self.evader_cells, self.alive)

    def _tensor(self, array: np.ndarray) -> torch.Tensor:
        return torch.from_numpy(array).to(self.device)

    def cycle(self, actions: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """One package cycle for ``actions`` (E, N) int64 in 0..4, no reset; returns
        ``(reward (E, N) float64, terminated (E,), truncated (E,))``."""
        cfg, tab = self.config, self._tables
        n = cfg.n_pursuers
        env = np.arange(self.num_envs)
        old = self.pursuer_cells
        new = tab.move[old, actions]
        # 1. tag rewards: pursuer j has moved in the last N - j of the N substeps
        ev_count = tab.counts(self.evader_cells, self.alive.astype(np.float64), False)
        tag_old = cfg.tag_reward * ev_count[env[:, None, None], tab.neighbour[old]].sum(-1)
        tag_new = cfg.tag_reward * ev_count[env[:, None, None], tab.neighbour[new]].sum(-1)
        j = np.arange(n)
        reward = (j * tag_old + (n - j) * tag_new) / n
        # 2. catches, on the pursuers' new cells and the evaders' old ones
        held = tab.counts(new, None, False)
        ev = self.evader_cells
        catcher = np.zeros((self.num_envs, tab.cells), dtype=bool)
        if cfg.surround:
            nb, inside = tab.neighbour[ev], tab.neighbour_inside[ev]  # (E, M, 4)
            surrounded = (inside & (held[env[:, None, None], nb] > 0)).sum(-1)
            caught = self.alive & (surrounded == tab.need[ev])
            mark = caught[..., None] & inside
            catcher[np.broadcast_to(env[:, None, None], mark.shape)[mark], nb[mark]] = True
        else:
            caught = self.alive & (held[env[:, None], ev] >= cfg.n_catch)
            catcher[np.broadcast_to(env[:, None], caught.shape)[caught], ev[caught]] = True
        reward += cfg.catch_reward * catcher[env[:, None], new]
        reward += cfg.urgency_reward
        if cfg.shared_reward:
            reward = np.repeat(reward.mean(1, keepdims=True), n, axis=1)
        self.alive &= ~caught
        # 3. the remaining evaders move, drawn in the package's order
        if not cfg.freeze_evaders:
            ev_actions = np.full(ev.shape, 4, dtype=np.int64)
            for index in range(self.num_envs):
                left = self.alive[index]
                ev_actions[index, left] = self._rngs[index].integers(
                    NUM_ACTIONS, size=int(left.sum())
                )
            self.evader_cells = tab.move[ev, ev_actions]
        self.pursuer_cells = new
        self.frames += 1
        truncated = self.frames >= cfg.max_cycles
        terminated = ~truncated & ~self.alive.any(1)
        return reward, terminated, truncated

    # -- MultiAgentTask -----------------------------------------------------------------
    def reset(self) -> tuple[torch.Tensor, torch.Tensor]:
        """Start the next episode of every environment; ``(obs (E, N, 3 k^2), state (E, 3XY))``."""
        for index in range(self.num_envs):
            self._reset_env(index)
        self._started = True
        return self._tensor(self.observe()), self._tensor(self.global_state())

    def step(self, actions: torch.Tensor) -> TaskStep:
        """Step every environment with ``actions`` (E, N) int in 0..4; auto-reset the ended ones."""
        if not self._started:
            raise ConfigError("VecPursuit.step before reset; accepted: call reset() first")
        acts = torch.as_tensor(actions).detach().cpu().numpy()
        check_actions(acts, (self.num_envs, self.num_agents), NUM_ACTIONS)
        reward, terminated, truncated = self.cycle(acts.astype(np.int64))
        done = terminated | truncated
        self.returns += reward.mean(1)
        episode_returns = self.returns[done].tolist()
        state = self.global_state()
        if done.any():
            final_state = state
            for index in np.flatnonzero(done):
                self._reset_env(int(index))
            state = self.global_state()
        else:
            final_state = state.copy()
        return TaskStep(
            obs=self._tensor(self.observe()),
            state=self._tensor(state),
            reward=self._tensor(reward.astype(np.float32)),
            done=self._tensor(done),
            truncated=self._tensor(truncated),
            final_state=self._tensor(final_state),
            episode_returns=episode_returns,
        )


__all__ = ["VecPursuit"]
