"""mpe2's simple_spread with each agent seeing its k nearest agents (the observability sweep).

N agents (radius 0.15, mass 1, colliding with each other) and N landmarks (not colliding,
fixed) in the plane; the agents should cover the landmarks without bumping into each other.
Two implementations of the same task:

* the **package** -- mpe2's ``simple_spread`` ``parallel_env`` itself (``_v4``, or ``_v3``
  before mpe2 1.2: :mod:`~decentral.studies.observability.tasks.upstream`), observed through
  :func:`observe_k_nearest` (the wrapper :func:`evaluate_package` evaluates on);
* the **twin** -- :class:`BatchedSpread`, E environments stepped at once in torch (float64),
  the package's reset distribution, dynamics and rewards written out again for training;
  ``tests/studies/test_simple_spread.py`` checks it against the package step for step.

Observation of agent i (``obs_size = 4 + 2N + 2k``; :func:`observation_layout`)::

    [ v_i (2) | p_i (2) | l_0 - p_i, ..., l_{N-1} - p_i (2N) | p_j1 - p_i, ..., p_jk - p_i (2k) ]

with every 2-vector as (x, y); landmarks in the package's order (``world.landmarks``);
``j1, ..., jk`` the k other agents nearest to i, nearest first, ordered by the squared
distance ``dx^2 + dy^2`` in float64 with ties going to the lower agent index. This is the
package's own observation with ``num_agent_neighbors=k`` without its trailing 2k
communication slots (all zeros: simple_spread's agents are silent); relative = other - self
as in the package.

Global state for the centralized critic (``state_size = 6N``; :func:`state_layout`)::

    [ p_0, ..., p_{N-1} (2N) | v_0, ..., v_{N-1} (2N) | l_0, ..., l_{N-1} (2N) ]

Actions (Discrete(5), the package's): 0 no-op, 1 -x, 2 +x, 3 -y, 4 +y; the force is
``5.0 * direction`` (mpe2's sensitivity; agents have no ``accel``, no ``max_speed``, no noise).

Dynamics of one step (mpe2 ``World.step``; dt = 0.1, damping = 0.25, mass = 1, forces from
the positions *before* the step)::

    f_i  = u_i + sum_{j != i} c * (p_i - p_j) / d_ij * m * softplus(-(d_ij - 0.3) / m)
    p_i <- p_i + v_i * dt
    v_i <- v_i * (1 - damping) + f_i / mass * dt

with contact force c = 100, margin m = 1e-3, ``d_ij = |p_i - p_j|`` -- for *every* pair of agents,
touching or not (the softplus makes it vanish a few margins apart); landmarks take no part.
The position moves with the velocity from *before* the step's force, so an action first shows
in the position one step later: a step's reward never depends on that step's own action.

Rewards (after the step): ``r_i = (1 - local_ratio) * G + local_ratio * L_i`` with the shared
``G = -sum_l min_i |p_i - l|`` and ``L_i = -#{j != i : |p_i - p_j| < 0.3}``. An episode is
``max_cycles`` steps, then truncated (never terminated).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, NamedTuple

import numpy as np
import torch

from decentral.errors import ConfigError
from decentral.studies.observability.tasks import TaskStep, is_whole, package_returns
from decentral.studies.observability.tasks.upstream import SPREAD_MODULES, make_parallel_env

if TYPE_CHECKING:
    from mpe2._mpe_utils.core import World

__all__ = [
    "NUM_ACTIONS",
    "BatchedSpread",
    "SpreadConfig",
    "evaluate_package",
    "k_nearest_observation",
    "make_package_env",
    "observation_layout",
    "observe_k_nearest",
    "package_state",
    "state_layout",
]

#: mpe2's discrete moves: no-op, -x, +x, -y, +y
NUM_ACTIONS = 5
# the package's physical constants for simple_spread (mpe2/_mpe_utils/core.py, simple_env.py,
# simple_spread.py); written once here, checked against a live package world in the tests
AGENT_SIZE = 0.15
SENSITIVITY = 5.0
DT = 0.1
DAMPING = 0.25
MASS = 1.0
CONTACT_FORCE = 1e2
CONTACT_MARGIN = 1e-3
_DIRECTIONS = ((0.0, 0.0), (-1.0, 0.0), (1.0, 0.0), (0.0, -1.0), (0.0, 1.0))


@dataclass(frozen=True)
class SpreadConfig:
    """One simple-spread setting (the package's arguments plus the observation's k).

    The package's other arguments stay at their defaults: discrete actions,
    ``curriculum=False``, ``terminate_on_success=False``, full landmark observability
    (``dynamic_rescaling`` only affects rendering).
    """

    #: N, the number of agents and of landmarks (mpe2's ``N``)
    num_agents: int = 10
    #: how many of the other agents each agent sees, nearest first (1..N-1)
    k: int = 4
    #: steps per episode, then truncation (mpe2's ``max_cycles``)
    max_cycles: int = 25
    #: weight of the local collision penalty; the shared coverage reward gets 1 - local_ratio
    local_ratio: float = 0.5

    def __post_init__(self) -> None:
        n, k = self.num_agents, self.k
        if not is_whole(n) or n < 2:
            raise ConfigError(
                f"num_agents={n!r} is not a whole number of at least 2; accepted: 2, 3, ..."
            )
        if not is_whole(k):
            raise ConfigError(
                f"k={k!r} is not a whole number of other agents; accepted: 1..{n - 1}"
            )
        if k < 1:
            raise ConfigError(
                f"k={k} sees no other agent of simple-spread with N={n}; accepted: 1..{n - 1}"
            )
        if k > n - 1:
            raise ConfigError(
                f"k={k} is more than the {n - 1} other agents of simple-spread with N={n}; "
                f"accepted: 1..{n - 1}"
            )
        if not is_whole(self.max_cycles) or self.max_cycles < 1:
            raise ConfigError(
                f"max_cycles={self.max_cycles!r} is not a positive whole number; "
                "accepted: 1, 2, ..."
            )
        lr = self.local_ratio
        if (
            not isinstance(lr, (int, float, np.floating))
            or isinstance(lr, bool)
            or not 0 <= lr <= 1
        ):
            raise ConfigError(
                f"local_ratio={self.local_ratio!r} is not a proportion; accepted: 0.0..1.0"
            )

    @property
    def obs_size(self) -> int:
        """``4 + 2N + 2k``."""
        return 4 + 2 * self.num_agents + 2 * self.k

    @property
    def state_size(self) -> int:
        """``6N``."""
        return 6 * self.num_agents


def observation_layout(config: SpreadConfig) -> list[tuple[str, int]]:
    """The blocks of one agent's observation in order, as ``(name, size)``; each block is
    (x, y) pairs, per landmark in the package's order and per neighbour nearest first."""
    return [
        ("self_vel", 2),
        ("self_pos", 2),
        ("landmark_rel_pos", 2 * config.num_agents),
        ("nearest_agents_rel_pos", 2 * config.k),
    ]


def state_layout(config: SpreadConfig) -> list[tuple[str, int]]:
    """The blocks of the global state in order, as ``(name, size)``; each block is the
    (x, y) pairs of agents 0..N-1 (landmarks 0..N-1) in the package's order."""
    n = config.num_agents
    return [("agent_pos", 2 * n), ("agent_vel", 2 * n), ("landmark_pos", 2 * n)]


# -- the package ---------------------------------------------------------------------------


def make_package_env(config: SpreadConfig, render_mode: str | None = None) -> Any:
    """The real mpe2 ``simple_spread`` ``parallel_env`` for ``config`` (discrete actions)."""
    return make_parallel_env(
        SPREAD_MODULES,
        N=config.num_agents,
        local_ratio=config.local_ratio,
        max_cycles=config.max_cycles,
        continuous_actions=False,
        render_mode=render_mode,
    )


def _world_arrays(world: World) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    pos = np.array([a.state.p_pos for a in world.agents], dtype=np.float64)
    vel = np.array([a.state.p_vel for a in world.agents], dtype=np.float64)
    landmarks = np.array([lm.state.p_pos for lm in world.landmarks], dtype=np.float64)
    return pos, vel, landmarks


def observe_k_nearest(world: World, k: int) -> np.ndarray:
    """Every agent's k-nearest observation of a package world, ``(N, 4 + 2N + 2k)`` float64,
    in the layout of :func:`observation_layout` (plain numpy, one agent at a time)."""
    pos, vel, landmarks = _world_arrays(world)
    n = len(pos)
    if not 1 <= k <= n - 1:
        raise ConfigError(
            f"k={k} is not between 1 and the {n - 1} other agents of this world; "
            f"accepted: 1..{n - 1}"
        )
    rows = []
    for i in range(n):
        rel = pos - pos[i]
        d2 = rel[:, 0] * rel[:, 0] + rel[:, 1] * rel[:, 1]
        nearest = sorted((j for j in range(n) if j != i), key=lambda j: (d2[j], j))[:k]
        rows.append(
            np.concatenate([vel[i], pos[i], (landmarks - pos[i]).ravel(), rel[nearest].ravel()])
        )
    return np.stack(rows)


def package_state(world: World) -> np.ndarray:
    """The global state of a package world, ``(6N,)`` float64 (:func:`state_layout`)."""
    pos, vel, landmarks = _world_arrays(world)
    return np.concatenate([pos.ravel(), vel.ravel(), landmarks.ravel()])


def evaluate_package(
    policy: Callable[[np.ndarray], np.ndarray], config: SpreadConfig, episodes: int, seed: int
) -> list[float]:
    """Run ``policy`` on the real package for ``episodes`` episodes; return each episode's
    ``sum_t mean_i r_i(t)`` with the package's own rewards.

    ``policy(obs)`` gets ``(N, obs_size)`` float32 k-nearest observations and returns ``(N,)``
    integer actions in 0..4. The first reset is seeded with ``seed``, the later ones continue
    the package's generator, so a call is reproducible (given a deterministic policy).
    """
    env = make_package_env(config)
    world = env.unwrapped.world
    return package_returns(
        env, lambda _obs: observe_k_nearest(world, config.k).astype(np.float32), policy,
        episodes, lambda j: seed if j == 0 else None, NUM_ACTIONS,
    )  # fmt: skip


# -- the twin ------------------------------------------------------------------------------


def _squared_norm(d: torch.Tensor) -> torch.Tensor:
    """``dx^2 + dy^2`` over the last axis (as ``np.sum(np.square(d))``; faster than a sum)."""
    return d[..., 0] * d[..., 0] + d[..., 1] * d[..., 1]


def _softplus(z: torch.Tensor) -> torch.Tensor:
    """``log(1 + e^z) = max(z, 0) + log1p(e^-|z|)`` (numpy's ``logaddexp(0, z)`` to ~1e-16).

    ``-|z|`` is clamped at -300: far-apart agents have z of about -1000, where ``exp``
    underflows on a slow path (then most of a step's time); the term they get instead,
    ``e^-300 * margin``, is 1e-133 of a force.
    """
    return z.clamp(min=0.0) + torch.log1p(torch.exp((-z.abs()).clamp(min=-300.0)))


class _Geometry(NamedTuple):
    """Pairwise geometry of one set of positions, shared by the rewards and the observation."""

    delta: torch.Tensor  # (E, N, N, 2): p_i - p_j
    d2: torch.Tensor  # (E, N, N): |p_i - p_j|^2
    to_landmarks: torch.Tensor  # (E, N, L, 2): p_i - l


def _geometry(pos: torch.Tensor, landmarks: torch.Tensor) -> _Geometry:
    delta = pos.unsqueeze(2) - pos.unsqueeze(1)
    return _Geometry(delta, _squared_norm(delta), pos.unsqueeze(2) - landmarks.unsqueeze(1))


def _observation(vel: torch.Tensor, pos: torch.Tensor, g: _Geometry, k: int) -> torch.Tensor:
    e, n, _ = pos.shape
    eye = torch.eye(n, dtype=torch.bool, device=pos.device)
    nearest = torch.sort(g.d2.masked_fill(eye, float("inf")), dim=2, stable=True).indices[..., :k]
    # p_j - p_i and l - p_i: exact negations of the shared differences
    neighbours = -torch.gather(g.delta, 2, nearest.unsqueeze(-1).expand(e, n, k, 2))
    lm_rel = -g.to_landmarks
    return torch.cat([vel, pos, lm_rel.reshape(e, n, -1), neighbours.reshape(e, n, -1)], dim=2)


def k_nearest_observation(
    pos: torch.Tensor, vel: torch.Tensor, landmarks: torch.Tensor, k: int
) -> torch.Tensor:
    """Batched :func:`observe_k_nearest`: ``(E, N, 2)`` tensors in, ``(E, N, 4 + 2N + 2k)`` out
    (same dtype), neighbours by squared distance, ties to the lower index (stable sort)."""
    return _observation(vel, pos, _geometry(pos, landmarks), k)


class BatchedSpread:
    """E simple-spread environments in torch: the package's reset distribution, dynamics and
    rewards (see the module docstring), k-nearest observations, auto-reset at ``max_cycles``.

    Implements :class:`decentral.studies.observability.tasks.MultiAgentTask`.
    The state lives in float64
    tensors ``pos``, ``vel`` (agents) and ``landmarks``, all ``(E, N, 2)``, and ``steps`` (E,);
    observations, states and rewards are handed out as float32.
    """

    num_actions: int = NUM_ACTIONS

    def __init__(
        self, config: SpreadConfig, num_envs: int, seed: int = 0, device: str | torch.device = "cpu"
    ) -> None:
        if not is_whole(num_envs) or num_envs < 1:
            raise ConfigError(
                f"num_envs={num_envs!r} is not a positive whole number; accepted: 1, 2, ..."
            )
        self.config = config
        self.num_envs = int(num_envs)
        self.num_agents = config.num_agents
        self.obs_size = config.obs_size
        self.state_size = config.state_size
        self.device = torch.device(device)
        self.gen = torch.Generator(self.device).manual_seed(int(seed))
        shape = (self.num_envs, self.num_agents, 2)
        f64 = dict(dtype=torch.float64, device=self.device)
        self.pos = torch.zeros(shape, **f64)
        self.vel = torch.zeros(shape, **f64)
        self.landmarks = torch.zeros(shape, **f64)
        self.steps = torch.zeros(self.num_envs, dtype=torch.long, device=self.device)
        self.returns = torch.zeros(self.num_envs, **f64)
        self._directions = SENSITIVITY * torch.tensor(_DIRECTIONS, **f64)
        self._eye = torch.eye(self.num_agents, dtype=torch.bool, device=self.device)

    # -- state --------------------------------------------------------------------------
    def _reset(self, mask: torch.Tensor) -> None:
        """Fresh episodes where ``mask``: every agent, then every landmark ~ U[-1, 1)^2, at rest."""
        m = int(mask.sum())
        if m == 0:
            return
        n = self.num_agents
        u = torch.rand((m, 2 * n, 2), generator=self.gen, dtype=torch.float64, device=self.device)
        start = -1.0 + 2.0 * u
        self.pos[mask] = start[:, :n]
        self.landmarks[mask] = start[:, n:]
        self.vel[mask] = 0.0
        self.steps[mask] = 0
        self.returns[mask] = 0.0

    def load_from_package(self, env_index: int, world: World) -> None:
        """Copy a package world's positions, velocities and landmarks into environment
        ``env_index`` (its step count and return start over)."""
        pos, vel, landmarks = _world_arrays(world)
        if pos.shape != (self.num_agents, 2) or landmarks.shape != (self.num_agents, 2):
            raise ConfigError(
                f"the package world has {len(pos)} agents and {len(landmarks)} landmarks; "
                f"accepted: {self.num_agents} of each"
            )
        for name, value in (("pos", pos), ("vel", vel), ("landmarks", landmarks)):
            getattr(self, name)[env_index] = torch.as_tensor(value, dtype=torch.float64)
        self.steps[env_index] = 0
        self.returns[env_index] = 0.0

    def observe(self, geometry: _Geometry | None = None) -> torch.Tensor:
        """Every agent's observation, ``(E, N, obs_size)`` float64."""
        g = _geometry(self.pos, self.landmarks) if geometry is None else geometry
        return _observation(self.vel, self.pos, g, self.config.k)

    def global_state(self) -> torch.Tensor:
        """The global state, ``(E, 6N)`` float64 (:func:`state_layout`)."""
        e = self.num_envs
        return torch.cat(
            [self.pos.reshape(e, -1), self.vel.reshape(e, -1), self.landmarks.reshape(e, -1)], dim=1
        )

    def rewards(self, geometry: _Geometry | None = None) -> torch.Tensor:
        """Each agent's reward for the current positions, ``(E, N)`` float64."""
        g = _geometry(self.pos, self.landmarks) if geometry is None else geometry
        lr = self.config.local_ratio
        covered = torch.sqrt(_squared_norm(g.to_landmarks)).min(dim=1).values  # (E, L)
        coverage = -covered.sum(dim=1, keepdim=True)
        touching = (torch.sqrt(g.d2) < 2 * AGENT_SIZE) & ~self._eye
        collisions = -touching.sum(dim=2).to(torch.float64)
        return coverage * (1 - lr) + collisions * lr

    # -- MultiAgentTask -----------------------------------------------------------------
    def reset(self) -> tuple[torch.Tensor, torch.Tensor]:
        """Reset every environment; ``(obs (E, N, obs_size), state (E, 6N))`` float32."""
        self._reset(torch.ones(self.num_envs, dtype=torch.bool, device=self.device))
        return self.observe().float(), self.global_state().float()

    def physics_step(self, actions: torch.Tensor) -> None:
        """mpe2's ``World.step`` for discrete ``actions`` (E, N) in 0..4, no reset."""
        force = self._directions[actions]  # u_i
        delta = self.pos.unsqueeze(2) - self.pos.unsqueeze(1)  # delta[:, i, j] = p_i - p_j
        dist = torch.sqrt(_squared_norm(delta))
        dist = torch.where(self._eye, torch.ones_like(dist), dist)
        penetration = _softplus(-(dist - 2 * AGENT_SIZE) / CONTACT_MARGIN) * CONTACT_MARGIN
        pair = CONTACT_FORCE * delta / dist.unsqueeze(-1) * penetration.unsqueeze(-1)
        pair = pair.masked_fill(self._eye.unsqueeze(-1), 0.0)
        for j in range(self.num_agents):  # the package's summation order: other agent 0, 1, ...
            force = pair[:, :, j] + force
        self.pos = self.pos + self.vel * DT
        self.vel = self.vel * (1 - DAMPING)
        self.vel = self.vel + (force / MASS) * DT

    def step(self, actions: torch.Tensor) -> TaskStep:
        """Step every environment with ``actions`` (E, N) int64 in 0..4; auto-reset at
        ``max_cycles`` (those are ``done`` and ``truncated``)."""
        actions = torch.as_tensor(actions, device=self.device).long()
        if actions.shape != (self.num_envs, self.num_agents):
            raise ConfigError(
                f"actions of shape {tuple(actions.shape)}; "
                f"accepted: ({self.num_envs}, {self.num_agents})"
            )
        if bool(((actions < 0) | (actions >= NUM_ACTIONS)).any()):
            raise ConfigError(
                f"an action outside 0..{NUM_ACTIONS - 1}; accepted: 0..{NUM_ACTIONS - 1}"
            )
        self.physics_step(actions)
        geometry = _geometry(self.pos, self.landmarks)
        reward = self.rewards(geometry)
        self.returns += reward.mean(dim=1)
        self.steps += 1
        done = self.steps >= self.config.max_cycles
        final_state = self.global_state().float()
        episode_returns = self.returns[done].tolist()
        if bool(done.any()):
            self._reset(done)
            geometry = _geometry(self.pos, self.landmarks)
        return TaskStep(
            obs=self.observe(geometry).float(),
            state=self.global_state().float(),
            reward=reward.float(),
            done=done,
            truncated=done.clone(),
            final_state=final_state,
            episode_returns=episode_returns,
        )
