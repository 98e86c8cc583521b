"""MAPPO for discrete-action benchmark tasks: one actor shared by every agent, one
centralized critic on the global state.

The same algorithm as the robot's (:mod:`decentral.learned.algorithms.ppo`), extended, not
copied: the advantage estimate (:func:`~decentral.learned.algorithms.ppo.gae`), the clipped
surrogate (:func:`~decentral.learned.algorithms.ppo.clipped_surrogate`) and the value loss
are that module's, the running normalisation and the network builder the model's
(:mod:`decentral.learned.model.networks`). What differs:

* actions are categorical (``num_actions`` logits), not Gaussian;
* the N agents share the actor's parameters (Yu et al.'s MAPPO); each sees only its own
  observation, plus a one-hot agent id if :attr:`MAPPOConfig.agent_id` (the paper's choice);
* the critic sees the task's global state; the reward is the team's (the mean over agents),
  so one value and one advantage serve every agent of an environment.

Training runs on any
:class:`~decentral.studies.observability.tasks.MultiAgentTask`. The saved policy
(:func:`save_policy`) carries its observation-normalisation statistics.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch
from torch import nn

from decentral.errors import ConfigError
from decentral.learned.algorithms.ppo import clipped_surrogate, gae, value_loss
from decentral.learned.model.networks import RunningMeanStd, mlp
from decentral.studies.observability.tasks import MultiAgentTask


@dataclass
class MAPPOConfig:
    """Hyperparameters (defaults: the MAPPO paper's for MPE where it gives one)."""

    #: seeds torch (the task seeds itself)
    seed: int = 1
    #: environment steps in total (summed over parallel envs; one step moves every agent)
    total_steps: int = 1_000_000
    #: steps per env per rollout
    num_steps: int = 25
    #: Adam learning rate (MAPPO: 7e-4)
    learning_rate: float = 7e-4
    #: linearly anneal the learning rate to 0
    anneal_lr: bool = False
    #: discount (MAPPO: 0.99)
    gamma: float = 0.99
    #: GAE lambda (MAPPO: 0.95)
    gae_lambda: float = 0.95
    #: minibatches per epoch (MAPPO on MPE: 1)
    num_minibatches: int = 1
    #: epochs over each rollout (MAPPO on MPE: 10)
    update_epochs: int = 10
    #: PPO ratio clip (MAPPO: 0.2)
    clip_coef: float = 0.2
    #: clip the value loss as well (MAPPO: yes)
    clip_vloss: bool = True
    #: entropy bonus (MAPPO: 0.01)
    ent_coef: float = 0.01
    #: value loss weight
    vf_coef: float = 1.0
    #: gradient norm clip (MAPPO: 10)
    max_grad_norm: float = 10.0
    #: hidden layer widths of actor and critic (MAPPO: 64-64)
    hidden: tuple[int, ...] = (64, 64)
    #: append a one-hot agent id to each agent's observation (parameter sharing)
    agent_id: bool = True
    #: normalise observations and state with running statistics (saved with the policy)
    normalize_obs: bool = True
    #: clip normalised observations to +-obs_clip
    obs_clip: float = 10.0
    #: scale rewards by the running std of the discounted return
    normalize_reward: bool = True
    #: torch CPU threads (None = leave torch's default)
    threads: int | None = None

    def __post_init__(self) -> None:
        for name in ("total_steps", "num_steps", "num_minibatches", "update_epochs"):
            if int(getattr(self, name)) < 1:
                raise ConfigError(f"MAPPO {name} must be >= 1, got {getattr(self, name)}")
        if not 0 < self.gamma <= 1 or not 0 <= self.gae_lambda <= 1:
            raise ConfigError(
                f"gamma must be in (0, 1] and gae_lambda in [0, 1], got {self.gamma}, "
                f"{self.gae_lambda}"
            )


class SharedActor(nn.Module):
    """A categorical policy shared by all agents: logits from one agent's observation."""

    def __init__(self, obs_size: int, num_actions: int, hidden: tuple[int, ...]) -> None:
        super().__init__()
        self.logits = mlp([obs_size, *hidden, num_actions], out_std=0.01)

    def dist(self, obs: torch.Tensor) -> torch.distributions.Categorical:
        return torch.distributions.Categorical(logits=self.logits(obs))


@dataclass
class MAPPOResult:
    """What :func:`learn_task` returns: the trained parts and the learning curve."""

    config: MAPPOConfig
    actor: SharedActor
    critic: nn.Sequential
    obs_rms: RunningMeanStd
    state_rms: RunningMeanStd
    num_agents: int
    curve: list[dict[str, float]]
    wall_time: float
    steps: int


class Normalizer:
    """Running-statistics normalisation, clipped (the robot's recipe)."""

    def __init__(self, rms: RunningMeanStd, enabled: bool, clip: float) -> None:
        self.rms, self.enabled, self.clip = rms, enabled, clip

    def __call__(self, x: torch.Tensor) -> torch.Tensor:
        if not self.enabled:
            return x
        z = (x.double() - self.rms.mean) / torch.sqrt(self.rms.var + 1e-8)
        return torch.clamp(z, -self.clip, self.clip).float()


def with_agent_id(obs: torch.Tensor, enabled: bool) -> torch.Tensor:
    """(E, N, O) -> (E, N, O + N) with each agent's one-hot id appended (if ``enabled``)."""
    if not enabled:
        return obs
    e, n, _ = obs.shape
    return torch.cat([obs, torch.eye(n).expand(e, n, n)], dim=2)


def learn_task(
    task: MultiAgentTask,
    config: MAPPOConfig,
    callback: Callable[[MAPPOResult, dict[str, float]], bool | None] | None = None,
) -> MAPPOResult:
    """Train one shared actor and a centralized critic on ``task``.

    After each update ``callback(result_so_far, curve_row)`` runs (its time is not counted
    in ``wall_time``); returning True stops training.
    """
    threads = torch.get_num_threads()
    if config.threads:
        torch.set_num_threads(config.threads)
    try:
        return _learn(task, config, callback)
    finally:
        torch.set_num_threads(threads)


def _learn(task: MultiAgentTask, cfg: MAPPOConfig, callback) -> MAPPOResult:
    torch.manual_seed(cfg.seed)
    e, n = task.num_envs, task.num_agents
    in_size = task.obs_size + (n if cfg.agent_id else 0)
    actor = SharedActor(in_size, task.num_actions, cfg.hidden)
    critic = mlp([task.state_size, *cfg.hidden, 1], out_std=1.0)
    params = list(actor.parameters()) + list(critic.parameters())
    optimizer = torch.optim.Adam(params, lr=cfg.learning_rate, eps=1e-5)
    obs_rms, state_rms, ret_rms = (
        RunningMeanStd(task.obs_size),
        RunningMeanStd(task.state_size),
        RunningMeanStd(()),
    )
    norm_obs = Normalizer(obs_rms, cfg.normalize_obs, cfg.obs_clip)
    norm_state = Normalizer(state_rms, cfg.normalize_obs, cfg.obs_clip)
    running_return = torch.zeros(e, dtype=torch.float64)

    t_steps = cfg.num_steps
    obs_buf = torch.zeros(t_steps, e, n, in_size)
    state_buf = torch.zeros(t_steps, e, task.state_size)
    act_buf = torch.zeros(t_steps, e, n, dtype=torch.long)
    logp_buf = torch.zeros(t_steps, e, n)
    rew_buf = torch.zeros(t_steps, e)
    done_buf = torch.zeros(t_steps, e)
    val_buf = torch.zeros(t_steps, e)

    def observe(obs: torch.Tensor, state: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        if cfg.normalize_obs:
            obs_rms.update(obs.reshape(-1, task.obs_size))
            state_rms.update(state)
        return with_agent_id(norm_obs(obs), cfg.agent_id), norm_state(state)

    obs, state = observe(*task.reset())
    batch = t_steps * e
    num_updates = max(1, cfg.total_steps // batch)
    minibatch = max(1, batch // cfg.num_minibatches)
    curve: list[dict[str, float]] = []
    finished: list[float] = []
    started, paused, global_step = time.perf_counter(), 0.0, 0
    for update in range(1, num_updates + 1):
        if cfg.anneal_lr:
            optimizer.param_groups[0]["lr"] = cfg.learning_rate * (1 - (update - 1) / num_updates)
        for t in range(t_steps):
            global_step += e
            with torch.no_grad():
                dist = actor.dist(obs)
                action = dist.sample()
                logp_buf[t] = dist.log_prob(action)
                val_buf[t] = critic(state).squeeze(1)
            obs_buf[t], state_buf[t], act_buf[t] = obs, state, action
            out = task.step(action)
            reward = out.reward.mean(1)  # the team's reward
            finished.extend(out.episode_returns)
            if cfg.normalize_reward:
                running_return = running_return * cfg.gamma + reward.double()
                ret_rms.update(running_return)
                reward = (reward.double() / torch.sqrt(ret_rms.var + 1e-8)).float()
                running_return[out.done] = 0.0
            if out.truncated.any():  # a time-out, not a failure: bootstrap from the final state
                with torch.no_grad():
                    final = norm_state(out.final_state[out.truncated])
                    reward[out.truncated] += cfg.gamma * critic(final).squeeze(1)
            rew_buf[t], done_buf[t] = reward, out.done.float()
            obs, state = observe(out.obs, out.state)

        with torch.no_grad():
            next_value = critic(state).squeeze(1)
            advantages = gae(rew_buf, val_buf, done_buf, next_value, cfg.gamma, cfg.gae_lambda)
            returns = advantages + val_buf

        b_obs, b_state = obs_buf.reshape(batch, n, in_size), state_buf.reshape(batch, -1)
        b_act, b_logp = act_buf.reshape(batch, n), logp_buf.reshape(batch, n)
        b_adv, b_ret, b_val = advantages.reshape(-1), returns.reshape(-1), val_buf.reshape(-1)
        stats: dict[str, float] = {}
        for _epoch in range(cfg.update_epochs):
            perm = torch.randperm(batch)
            for start in range(0, batch, minibatch):
                mb = perm[start : start + minibatch]
                adv = b_adv[mb]
                adv = ((adv - adv.mean()) / (adv.std() + 1e-8))[:, None].expand(-1, n)
                dist = actor.dist(b_obs[mb])
                log_ratio = dist.log_prob(b_act[mb]) - b_logp[mb]
                pg_loss, approx_kl = clipped_surrogate(log_ratio, adv, cfg.clip_coef)
                entropy = dist.entropy().mean()
                value = critic(b_state[mb]).squeeze(1)
                clip_v = cfg.clip_coef if cfg.clip_vloss else None
                v_loss = value_loss(value, b_val[mb], b_ret[mb], clip_v)
                loss = pg_loss - cfg.ent_coef * entropy + cfg.vf_coef * v_loss
                optimizer.zero_grad()
                loss.backward()
                nn.utils.clip_grad_norm_(params, cfg.max_grad_norm)
                optimizer.step()
                stats = {
                    "policy_loss": float(pg_loss.detach()),
                    "value_loss": float(v_loss.detach()),
                    "entropy": float(entropy.detach()),
                    "approx_kl": float(approx_kl),
                }
        row = {
            "step": global_step,
            "wall_time": time.perf_counter() - started - paused,
            "episode_return": float(np.mean(finished)) if finished else float("nan"),
            **stats,
        }
        curve.append(row)
        finished.clear()
        if callback is not None:
            t0 = time.perf_counter()
            partial = MAPPOResult(
                cfg, actor, critic, obs_rms, state_rms, n, curve, row["wall_time"], global_step
            )
            stop = callback(partial, row)
            paused += time.perf_counter() - t0
            if stop:
                break
    wall = time.perf_counter() - started - paused
    return MAPPOResult(cfg, actor, critic, obs_rms, state_rms, n, curve, wall, global_step)


class SharedPolicy:
    """A trained shared actor as ``policy(obs (N, obs_size)) -> actions (N,)``.

    Actions are sampled (``greedy=False``, seeded) or the most likely (``greedy=True``);
    observations are normalised with the statistics saved at training time.
    """

    def __init__(
        self,
        actor: SharedActor,
        obs_mean: torch.Tensor,
        obs_var: torch.Tensor,
        config: MAPPOConfig,
        seed: int = 0,
        greedy: bool = False,
    ) -> None:
        self.actor, self.config, self.greedy = actor, config, greedy
        rms = RunningMeanStd(obs_mean.shape)
        rms.mean, rms.var = obs_mean.double(), obs_var.double()
        self.normalize = Normalizer(rms, config.normalize_obs, config.obs_clip)
        self.generator = torch.Generator().manual_seed(seed)

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        """(N, obs_size) -> (N,) actions of one environment."""
        return self.batch(torch.as_tensor(np.asarray(obs, dtype=np.float32))[None])[0].numpy()

    def batch(self, obs: torch.Tensor) -> torch.Tensor:
        """(E, N, obs_size) -> (E, N) actions of E environments at once."""
        x = with_agent_id(self.normalize(obs), self.config.agent_id)
        with torch.no_grad():
            logits = self.actor.logits(x)
        if self.greedy:
            return logits.argmax(-1)
        probs = torch.softmax(logits, dim=-1).reshape(-1, logits.shape[-1])
        picks = torch.multinomial(probs, 1, generator=self.generator)
        return picks.reshape(logits.shape[:-1])


def save_policy(result: MAPPOResult, path: str | Path, extra: dict[str, Any] | None = None) -> Path:
    """Write the shared actor, its normalisation statistics and the config to ``path``."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    torch.save(
        {
            "format": "decentral-mappo",
            "actor": result.actor.state_dict(),
            "obs_size": int(result.obs_rms.mean.shape[0]),
            "num_actions": int(result.actor.logits[-1].out_features),
            "num_agents": result.num_agents,
            "obs_mean": result.obs_rms.mean.clone(),
            "obs_var": result.obs_rms.var.clone(),
            "config": asdict(result.config),
            "steps": result.steps,
            **(extra or {}),
        },
        path,
    )
    return path


def load_policy(path: str | Path, seed: int = 0, greedy: bool = False) -> SharedPolicy:
    """A :class:`SharedPolicy` from a file written by :func:`save_policy`."""
    data = torch.load(Path(path), weights_only=False)
    if data.get("format") != "decentral-mappo":
        raise ConfigError(f"{path} is not a decentral MAPPO policy (format {data.get('format')!r})")
    config = data["config"]
    config["hidden"] = tuple(config["hidden"])
    config = MAPPOConfig(**config)
    extra = data["num_agents"] if config.agent_id else 0
    actor = SharedActor(data["obs_size"] + extra, data["num_actions"], config.hidden)
    actor.load_state_dict(data["actor"])
    return SharedPolicy(actor, data["obs_mean"], data["obs_var"], config, seed, greedy)
