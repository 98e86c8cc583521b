"""PPO (SARL) and MAPPO (MARL) on the batched reaching model, in one readable loop.

The three methods of the paper differ only in how the actors are split
(:data:`~decentral.learned.algorithms.splits.ACTOR_SPLITS`); everything else is shared:

* ``sarl``          one actor on the global observation drives base and arm;
* ``marl-global``   a base actor and an arm actor, each on the global observation;
* ``marl-partial``  a base actor and an arm actor, each on its local observation set.

Every variant has one centralized critic on the global state (for SARL that is plain PPO).
MAPPO clips each actor's probability ratio separately and sums the surrogate losses; the
advantage is shared because the reward is. The agents' actors are separate networks, so the
paper's one-hot agent id (needed there for parameter sharing) is not needed here.

The networks and the running statistics are the model's (:mod:`decentral.learned.model.networks`).
Observation normalisation is one running mean / variance over the global state; each actor's
checkpoint stores the slice for its own layout (:mod:`decentral.learned.algorithms.snapshot`
writes it, :mod:`decentral.learned.policy.checkpoint` reads it).
The loop follows CleanRL's ``ppo_continuous_action.py``; each hyperparameter is a documented
field of :class:`PPOConfig`.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
import torch
from torch import nn

from decentral.control.agents import command_slices
from decentral.control.observability import get_observation_set
from decentral.learned.algorithms.splits import ALGORITHMS
from decentral.learned.model.batched import (
    STATE_SIZE,
    BatchedReach,
    ModelConfig,
    RewardConfig,
    signal_slices,
)
from decentral.learned.model.networks import Actor, RunningMeanStd, mlp
from decentral.task.reach import SUCCESS_TOL

ALGOS = tuple(ALGORITHMS.names())
#: where each agent's commands sit in the whole robot's normalised action vector
ACTION_SLICES = command_slices()


@dataclass
class PPOConfig:
    """Hyperparameters (defaults: the paper's where it gives one, else tuned here)."""

    #: "sarl", "marl-global" or "marl-partial"
    algo: str = "sarl"
    #: replace the observation set of every actor of ``algo`` (e.g. a rung of
    #: :data:`~decentral.control.observability.OBSERVABILITY_LADDER`); None = the method's own
    observation_set: str | None = None
    #: seeds torch and the batched model
    seed: int = 1
    #: environment steps in total (summed over parallel envs)
    total_steps: int = 8_000_000
    #: parallel robots in the batched model
    num_envs: int = 512
    #: steps per env per rollout (the paper's horizon is 16)
    num_steps: int = 32
    #: Adam learning rate (paper 3e-4 with an adaptive schedule; higher learns faster here)
    learning_rate: float = 1e-3
    #: linearly anneal the learning rate to 0
    anneal_lr: bool = True
    #: discount; None = the paper's choice per method (0.95, and 0.90 for marl-partial)
    gamma: float | None = None
    #: GAE lambda (paper 0.95)
    gae_lambda: float = 0.95
    #: minibatches per epoch
    num_minibatches: int = 4
    #: epochs over each rollout
    update_epochs: int = 5
    #: PPO ratio clip (paper 0.2)
    clip_coef: float = 0.2
    #: clip the value loss as well
    clip_vloss: bool = False
    #: entropy bonus
    ent_coef: float = 0.0
    #: value loss weight
    vf_coef: float = 0.5
    #: gradient norm clip
    max_grad_norm: float = 0.5
    #: stop an update's epochs early above this approximate KL (paper: adaptive KL 0.008)
    target_kl: float | None = 0.02
    #: hidden layer widths of actors and critic (paper 512-256-128; small nets learn faster)
    hidden: tuple[int, ...] = (64, 64)
    #: initial log standard deviation of the Gaussian policies
    init_log_std: float = -0.5
    #: normalise observations with running statistics (saved with the policy)
    normalize_obs: bool = True
    #: clip normalised observations to +-obs_clip
    obs_clip: float = 10.0
    #: scale rewards by the running std of the discounted return
    normalize_reward: bool = True
    #: torch CPU threads (None = leave torch's default)
    threads: int | None = None
    #: the batched model (episode length, target ranges, arm speed scale, fault training)
    model: ModelConfig = field(default_factory=ModelConfig)
    #: the reward's coefficients
    reward: RewardConfig = field(default_factory=RewardConfig)

    def __post_init__(self) -> None:
        ALGORITHMS.get(self.algo)  # unknown -> one-line error listing the algorithms
        if self.observation_set is not None:
            get_observation_set(self.observation_set)  # unknown -> one-line error
        if self.gamma is None:
            self.gamma = 0.90 if self.algo == "marl-partial" else 0.95

    @property
    def batch_size(self) -> int:
        return self.num_envs * self.num_steps

    @property
    def minibatch_size(self) -> int:
        return self.batch_size // self.num_minibatches


@dataclass
class ActorSpec:
    """One actor of a method: who it drives, what it sees, where that sits in the state."""

    agents: tuple[str, ...]
    observation_set: str
    layout: list[tuple[str, int]]
    obs_index: torch.Tensor
    action_index: torch.Tensor


def actor_specs(algo: str, observation_set: str | None = None) -> list[ActorSpec]:
    """The actors of ``algo``, each on its method's set or on ``observation_set``."""
    slices = signal_slices()
    specs = []
    for agents, method_set in ALGORITHMS.get(algo):
        set_name = observation_set or method_set
        layout = get_observation_set(set_name).layout(agents[0])
        obs_index = torch.cat([torch.arange(slices[s].start, slices[s].stop) for s, _ in layout])
        action_index = torch.cat(
            [torch.arange(ACTION_SLICES[a].start, ACTION_SLICES[a].stop) for a in agents]
        )
        specs.append(ActorSpec(agents, set_name, layout, obs_index, action_index))
    return specs


@dataclass
class TrainResult:
    """What :func:`learn` returns: the trained parts and the learning curve."""

    config: PPOConfig
    specs: list[ActorSpec]
    actors: list[Actor]
    critic: nn.Sequential
    obs_rms: RunningMeanStd
    curve: list[dict[str, float]]
    wall_time: float
    steps: int


def learn(
    config: PPOConfig,
    callback: Callable[[TrainResult, dict[str, float]], bool | None] | None = None,
) -> TrainResult:
    """Train ``config.algo`` on the batched model.

    After each update ``callback(result_so_far, curve_row)`` runs (its own time is not
    counted in ``wall_time``); returning True stops training.
    """
    threads = torch.get_num_threads()
    if config.threads:
        torch.set_num_threads(config.threads)
    try:
        return _learn(config, callback)
    finally:
        torch.set_num_threads(threads)


def _learn(config: PPOConfig, callback) -> TrainResult:
    cfg = config
    torch.manual_seed(cfg.seed)
    np.random.seed(cfg.seed)
    env = BatchedReach(cfg.num_envs, cfg.model, cfg.reward, seed=cfg.seed)
    specs = actor_specs(cfg.algo, cfg.observation_set)
    actors = [
        Actor(len(s.obs_index), len(s.action_index), cfg.hidden, cfg.init_log_std) for s in specs
    ]
    critic = mlp([STATE_SIZE, *cfg.hidden, 1], out_std=1.0)
    params = [p for a in actors for p in a.parameters()] + list(critic.parameters())
    optimizer = torch.optim.Adam(params, lr=cfg.learning_rate, eps=1e-5)

    obs_rms = RunningMeanStd(STATE_SIZE)
    ret_rms = RunningMeanStd(())
    running_return = torch.zeros(cfg.num_envs, dtype=torch.float64)
    act_size = env.action_size

    def normalize(state: torch.Tensor) -> torch.Tensor:
        if not cfg.normalize_obs:
            return state
        z = (state.double() - obs_rms.mean) / torch.sqrt(obs_rms.var + 1e-8)
        return torch.clamp(z, -cfg.obs_clip, cfg.obs_clip).float()

    n, steps_per = cfg.num_envs, cfg.num_steps
    obs_buf = torch.zeros(steps_per, n, STATE_SIZE)
    act_buf = torch.zeros(steps_per, n, act_size)
    logp_buf = torch.zeros(steps_per, len(specs), n)
    rew_buf = torch.zeros(steps_per, n)
    done_buf = torch.zeros(steps_per, n)
    val_buf = torch.zeros(steps_per, n)

    state = env.reset()
    if cfg.normalize_obs:
        obs_rms.update(state)
    num_updates = max(1, cfg.total_steps // cfg.batch_size)
    curve: list[dict[str, float]] = []
    ep_returns = torch.zeros(n)
    finished_returns: list[float] = []
    finished_distances: list[float] = []
    started = time.perf_counter()
    paused = 0.0  # seconds spent in the callback, excluded from the training time
    global_step = 0
    for update in range(1, num_updates + 1):
        if cfg.anneal_lr:
            optimizer.param_groups[0]["lr"] = cfg.learning_rate * (1 - (update - 1) / num_updates)
        for step in range(steps_per):
            global_step += n
            with torch.no_grad():
                obs = normalize(state)
                action = torch.zeros(n, act_size)
                for i, (spec, actor) in enumerate(zip(specs, actors, strict=True)):
                    dist = actor.dist(obs[:, spec.obs_index])
                    sample = dist.sample()
                    action[:, spec.action_index] = sample
                    logp_buf[step, i] = dist.log_prob(sample).sum(1)
                val_buf[step] = critic(obs).squeeze(1)
            obs_buf[step] = obs
            act_buf[step] = action
            state, reward, truncated, final = env.step(action)
            ep_returns += reward
            if truncated.any():
                finished_returns.extend(ep_returns[truncated].tolist())
                finished_distances.extend(_distances(final[truncated]))
                ep_returns[truncated] = 0.0
            if cfg.normalize_reward:
                running_return = running_return * cfg.gamma + reward.double()
                ret_rms.update(running_return)
                reward = (reward.double() / torch.sqrt(ret_rms.var + 1e-8)).float()
                running_return[truncated] = 0.0
            if truncated.any():  # time-out, not failure: bootstrap from the final state
                with torch.no_grad():
                    reward[truncated] += cfg.gamma * critic(normalize(final[truncated])).squeeze(1)
            rew_buf[step] = reward
            done_buf[step] = truncated.float()
            if cfg.normalize_obs:
                obs_rms.update(state)

        with torch.no_grad():
            next_value = critic(normalize(state)).squeeze(1)
            advantages = gae(rew_buf, val_buf, done_buf, next_value, cfg.gamma, cfg.gae_lambda)
            returns = advantages + val_buf

        b_obs = obs_buf.reshape(-1, STATE_SIZE)
        b_act = act_buf.reshape(-1, act_size)
        b_logp = logp_buf.permute(1, 0, 2).reshape(len(specs), -1)
        b_adv, b_ret, b_val = advantages.reshape(-1), returns.reshape(-1), val_buf.reshape(-1)
        stats = {"policy_loss": 0.0, "value_loss": 0.0, "approx_kl": 0.0}
        for _epoch in range(cfg.update_epochs):
            perm = torch.randperm(cfg.batch_size)
            kl_epoch = []
            for start in range(0, cfg.batch_size, cfg.minibatch_size):
                mb = perm[start : start + cfg.minibatch_size]
                adv = b_adv[mb]
                adv = (adv - adv.mean()) / (adv.std() + 1e-8)
                pg_loss = torch.zeros(())
                entropy = torch.zeros(())
                approx_kl = torch.zeros(())
                for i, (spec, actor) in enumerate(zip(specs, actors, strict=True)):
                    dist = actor.dist(b_obs[mb][:, spec.obs_index])
                    logp = dist.log_prob(b_act[mb][:, spec.action_index]).sum(1)
                    surrogate, kl = clipped_surrogate(logp - b_logp[i, mb], adv, cfg.clip_coef)
                    pg_loss = pg_loss + surrogate
                    approx_kl = approx_kl + kl
                    entropy = entropy + dist.entropy().sum(1).mean()
                value = critic(b_obs[mb]).squeeze(1)
                clip_v = cfg.clip_coef if cfg.clip_vloss else None
                v_loss = value_loss(value, b_val[mb], b_ret[mb], clip_v)
                loss = pg_loss - cfg.ent_coef * entropy + cfg.vf_coef * v_loss
                optimizer.zero_grad()
                loss.backward()
                nn.utils.clip_grad_norm_(params, cfg.max_grad_norm)
                optimizer.step()
                kl_epoch.append(float(approx_kl))
                stats = {
                    "policy_loss": float(pg_loss.detach()),
                    "value_loss": float(v_loss.detach()),
                    "approx_kl": float(approx_kl),
                }
            if cfg.target_kl is not None and np.mean(kl_epoch) > cfg.target_kl:
                break

        row = {
            "step": global_step,
            "wall_time": time.perf_counter() - started - paused,
            "episode_return": float(np.mean(finished_returns)) if finished_returns else np.nan,
            "final_distance_median": float(np.median(finished_distances))
            if finished_distances
            else np.nan,
            "success_rate": float(np.mean(np.asarray(finished_distances) <= SUCCESS_TOL))
            if finished_distances
            else np.nan,
            "action_std": float(np.mean([a.log_std.exp().mean().item() for a in actors])),
            **stats,
        }
        curve.append(row)
        finished_returns.clear()
        finished_distances.clear()
        if callback is not None:
            t0 = time.perf_counter()
            partial = TrainResult(
                cfg, specs, actors, critic, obs_rms, curve, row["wall_time"], global_step
            )
            stop = callback(partial, row)
            paused += time.perf_counter() - t0
            if stop:
                break
    return TrainResult(
        cfg,
        specs,
        actors,
        critic,
        obs_rms,
        curve,
        time.perf_counter() - started - paused,
        global_step,
    )


# --- the algorithm's pieces, shared with the discrete MAPPO of
# :mod:`decentral.studies.observability.mappo`


def gae(
    rewards: torch.Tensor,
    values: torch.Tensor,
    dones: torch.Tensor,
    next_value: torch.Tensor,
    gamma: float,
    lam: float,
) -> torch.Tensor:
    """Generalized advantage estimates over a rollout (time first, any batch shape after).

    ``A_t = delta_t + gamma lam (1 - d_t) A_{t+1}``, ``delta_t = r_t + gamma (1 - d_t)
    V_{t+1} - V_t``; ``d_t`` marks a reset after step t (a time-out's bootstrap is already
    folded into ``r_t``).
    """
    advantages = torch.zeros_like(rewards)
    last = torch.zeros_like(next_value)
    steps = rewards.shape[0]
    for t in reversed(range(steps)):
        nonterminal = 1.0 - dones[t]
        value_next = next_value if t == steps - 1 else values[t + 1]
        delta = rewards[t] + gamma * value_next * nonterminal - values[t]
        last = delta + gamma * lam * nonterminal * last
        advantages[t] = last
    return advantages


def clipped_surrogate(
    log_ratio: torch.Tensor, advantages: torch.Tensor, clip: float
) -> tuple[torch.Tensor, torch.Tensor]:
    """PPO's clipped surrogate ``-min(rho A, clip(rho, 1-eps, 1+eps) A)`` (mean) and the
    approximate KL ``(rho - 1) - log rho`` (mean, no gradient); ``rho = exp(log_ratio)``."""
    ratio = log_ratio.exp()
    with torch.no_grad():
        approx_kl = ((ratio - 1) - log_ratio).mean()
    loss1 = -advantages * ratio
    loss2 = -advantages * torch.clamp(ratio, 1 - clip, 1 + clip)
    return torch.max(loss1, loss2).mean(), approx_kl


def value_loss(
    value: torch.Tensor, old_value: torch.Tensor, returns: torch.Tensor, clip: float | None
) -> torch.Tensor:
    """``0.5 (V - R)^2`` (mean), pessimistically clipped around ``old_value`` if ``clip``."""
    if clip is None:
        return 0.5 * ((value - returns) ** 2).mean()
    clipped = old_value + torch.clamp(value - old_value, -clip, clip)
    return 0.5 * torch.max((value - returns) ** 2, (clipped - returns) ** 2).mean()


_SLICES = signal_slices()


def _distances(state: torch.Tensor) -> list[float]:
    ee, target = state[:, _SLICES["ee_pos"]], state[:, _SLICES["target"]]
    return torch.linalg.norm(ee - target, dim=1).tolist()
