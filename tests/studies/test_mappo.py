"""The discrete MAPPO: learns a toy cooperative task, is reproducible, saves its statistics."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from decentral.errors import ConfigError
from decentral.studies.observability.mappo import MAPPOConfig, learn_task, load_policy, save_policy
from decentral.studies.observability.tasks import TaskStep


class Matching:
    """Each agent sees a one-hot cue (shifted by 3, scaled by 5, to exercise the
    normalisation) and is rewarded for the action the cue names; episodes last 4 steps."""

    num_actions = 3

    def __init__(self, num_envs: int = 16, num_agents: int = 2, seed: int = 0) -> None:
        self.num_envs, self.num_agents = num_envs, num_agents
        self.obs_size, self.state_size = 3, 3 * num_agents
        self.gen = torch.Generator().manual_seed(seed)
        self.t = torch.zeros(num_envs, dtype=torch.long)
        self.ret = torch.zeros(num_envs)

    def _draw(self) -> None:
        self.cue = torch.randint(0, 3, (self.num_envs, self.num_agents), generator=self.gen)

    def _obs(self):
        obs = torch.nn.functional.one_hot(self.cue, 3).float() * 5 + 3
        return obs, obs.reshape(self.num_envs, -1)

    def reset(self):
        self._draw()
        return self._obs()

    def step(self, actions: torch.Tensor) -> TaskStep:
        reward = (actions == self.cue).float()
        self.t += 1
        self.ret += reward.mean(1)
        done = self.t >= 4
        final_state = self._obs()[1]
        returns = self.ret[done].tolist()
        self.t[done], self.ret[done] = 0, 0.0
        self._draw()
        obs, state = self._obs()
        return TaskStep(obs, state, reward, done, done.clone(), final_state, returns)


def test_learns_the_toy_task_and_is_reproducible():
    config = MAPPOConfig(total_steps=16 * 8 * 40, num_steps=8, threads=1, seed=3)
    first = learn_task(Matching(), config)
    assert first.curve[-1]["episode_return"] > 3.5  # of 4: near-perfect matching
    assert first.curve[0]["episode_return"] < 2.5  # it did learn (chance is 4/3)
    again = learn_task(Matching(), config)
    assert [r["episode_return"] for r in again.curve] == [r["episode_return"] for r in first.curve]


def test_saved_policy_keeps_its_normalisation(tmp_path):
    config = MAPPOConfig(total_steps=16 * 8 * 40, num_steps=8, threads=1, seed=3)
    result = learn_task(Matching(), config)
    path = save_policy(result, tmp_path / "p.pt")
    policy = load_policy(path, greedy=True)
    assert torch.allclose(policy.normalize.rms.mean, result.obs_rms.mean)
    cues = np.array([[0, 1], [2, 0], [1, 2]])
    for cue in cues:
        obs = np.eye(3)[cue] * 5 + 3
        np.testing.assert_array_equal(policy(obs), cue)


def test_bad_config_is_one_line():
    with pytest.raises(ConfigError, match="total_steps must be >= 1"):
        MAPPOConfig(total_steps=0)
