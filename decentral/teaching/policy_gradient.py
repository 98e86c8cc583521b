r"""Proposition 1: a factorized single-agent policy gradient is the multi-agent one.

For a joint policy that factorizes over agents, :math:`\pi_\theta(a|s)=\prod_i\pi^i(a^i|s)`,

.. math:: \nabla_\theta \log\pi_\theta(a|s) = \sum_i \nabla_\theta \log\pi^i(a^i|s),

so the score-function gradient :math:`g = \mathbb{E}[\nabla_\theta\log\pi_\theta(a|s)A(s,a)]`
of the centralized (SARL) policy equals the per-agent (MARL) gradients with the shared
advantage: *concatenated* over each agent's own parameters and *summed* over parameters
that agents share (here a common trunk copied into every agent).

:class:`CentralGaussianPolicy` computes its joint log-density with one
``MultivariateNormal`` over the concatenated action, :class:`CentralCategoricalPolicy`
with one ``Categorical`` over the product action space, so the factorization is a
numerical fact checked by :func:`compare_gradients`, not a code identity.

With *local* observations agent :math:`i` sees only :math:`s^i`; :func:`best_linear_loss`
and :func:`masked_gradient_gap` quantify what that removes from the function class.
"""

from __future__ import annotations

import copy
import itertools
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import torch
from torch import nn
from torch.distributions import Categorical, MultivariateNormal, Normal

__all__ = [
    "AgentPolicy",
    "CentralCategoricalPolicy",
    "CentralGaussianPolicy",
    "CoupledTask",
    "GradientCheck",
    "PolicyGradientBatch",
    "best_linear_loss",
    "compare_gradients",
    "masked_gradient_gap",
    "pg_loss",
    "random_batch",
    "split_into_agents",
    "train_mlp_mean",
]


def _mlp(obs_dim: int, hidden: int) -> nn.Sequential:
    layers = [nn.Linear(obs_dim, hidden), nn.Tanh(), nn.Linear(hidden, hidden), nn.Tanh()]
    return nn.Sequential(*layers)


def _offsets(sizes: Sequence[int]) -> list[tuple[int, int]]:
    ends = np.cumsum([0, *sizes])
    return [(int(a), int(b)) for a, b in itertools.pairwise(ends)]


class CentralGaussianPolicy(nn.Module):
    r"""Centralized Gaussian policy :math:`\mathcal N(\mu_\theta(s), \mathrm{diag}\,\sigma^2)`.

    A shared trunk feeds one linear head whose output (and the log-std vector) is split
    into the per-agent blocks ``action_dims``. ``correlation`` (default 0) couples all
    action entries with an equicorrelation matrix :math:`R=(1-\rho)I+\rho\mathbf 1\mathbf 1^\top`,
    :math:`\Sigma=D R D`: a *non*-factorized policy, to show Assumption 2 matters.
    """

    def __init__(
        self, obs_dim: int, action_dims: Sequence[int], hidden: int = 32, correlation: float = 0.0
    ) -> None:
        super().__init__()
        self.action_dims = list(action_dims)
        m = sum(self.action_dims)
        self.trunk = _mlp(obs_dim, hidden)
        self.head = nn.Linear(hidden, m)
        self.log_std = nn.Parameter(0.3 * torch.randn(m))
        corr = (1.0 - correlation) * torch.eye(m) + correlation * torch.ones(m, m)
        self.register_buffer("corr_chol", torch.linalg.cholesky(corr))

    def _scale_tril(self) -> torch.Tensor:
        return torch.diag(self.log_std.exp()) @ self.corr_chol.to(self.log_std.dtype)

    def log_prob(self, obs: torch.Tensor, action: torch.Tensor) -> torch.Tensor:
        """Joint log-density of the concatenated action, one value per sample."""
        mean = self.head(self.trunk(obs))
        return MultivariateNormal(mean, scale_tril=self._scale_tril()).log_prob(action)

    def sample(self, obs: torch.Tensor) -> torch.Tensor:
        with torch.no_grad():
            mean = self.head(self.trunk(obs))
            return mean + torch.randn_like(mean) @ self._scale_tril().T


class CentralCategoricalPolicy(nn.Module):
    r"""Centralized categorical policy over the product space :math:`\prod_i \mathcal A^i`.

    The head emits one logit block per agent; the joint logits are the outer sum of the
    per-agent log-softmaxes, indexed by the flattened joint action.
    """

    def __init__(self, obs_dim: int, action_dims: Sequence[int], hidden: int = 32) -> None:
        super().__init__()
        self.action_dims = list(action_dims)
        self.trunk = _mlp(obs_dim, hidden)
        self.head = nn.Linear(hidden, sum(self.action_dims))

    def _joint_logits(self, obs: torch.Tensor) -> torch.Tensor:
        logits = self.head(self.trunk(obs))
        joint = torch.zeros(obs.shape[0], *([1] * len(self.action_dims)), dtype=logits.dtype)
        for k, (a, b) in enumerate(_offsets(self.action_dims)):
            shape = [obs.shape[0]] + [1] * len(self.action_dims)
            shape[k + 1] = b - a
            joint = joint + torch.log_softmax(logits[:, a:b], dim=-1).reshape(shape)
        return joint.reshape(obs.shape[0], -1)

    def log_prob(self, obs: torch.Tensor, action: torch.Tensor) -> torch.Tensor:
        """``action`` holds one integer column per agent."""
        index = torch.zeros(action.shape[0], dtype=torch.long)
        for k, n in enumerate(self.action_dims):
            index = index * n + action[:, k].long()
        return Categorical(logits=self._joint_logits(obs)).log_prob(index)

    def sample(self, obs: torch.Tensor) -> torch.Tensor:
        with torch.no_grad():
            logits = self.head(self.trunk(obs))
            cols = [
                Categorical(logits=logits[:, a:b]).sample() for a, b in _offsets(self.action_dims)
            ]
            return torch.stack(cols, dim=1).to(logits.dtype)


class AgentPolicy(nn.Module):
    r"""Agent :math:`i`'s own policy :math:`\pi^i(a^i|s)` (diagonal Gaussian or categorical)."""

    def __init__(
        self, trunk: nn.Module, head: nn.Linear, log_std: torch.Tensor | None, gaussian: bool
    ) -> None:
        super().__init__()
        self.trunk, self.head, self.gaussian = trunk, head, gaussian
        self.log_std = nn.Parameter(log_std) if log_std is not None else None

    def log_prob(self, obs: torch.Tensor, action: torch.Tensor) -> torch.Tensor:
        out = self.head(self.trunk(obs))
        if self.gaussian:
            assert self.log_std is not None
            return Normal(out, self.log_std.exp()).log_prob(action).sum(-1)
        return Categorical(logits=out).log_prob(action[:, 0].long())


def split_into_agents(
    central: CentralGaussianPolicy | CentralCategoricalPolicy,
) -> list[AgentPolicy]:
    """Separate per-agent policies with parameters identical to ``central``'s.

    Every agent gets its own copy of the trunk, and the rows of the head (and entries of
    the log-std) that produce its action block.
    """
    gaussian = isinstance(central, CentralGaussianPolicy)
    agents = []
    for a, b in _offsets(central.action_dims):
        head = nn.Linear(central.head.in_features, b - a, dtype=central.head.weight.dtype)
        with torch.no_grad():
            head.weight.copy_(central.head.weight[a:b])
            head.bias.copy_(central.head.bias[a:b])
        log_std = central.log_std.detach()[a:b].clone() if gaussian else None
        agents.append(AgentPolicy(copy.deepcopy(central.trunk), head, log_std, gaussian))
    return agents


@dataclass(frozen=True)
class PolicyGradientBatch:
    """States ``obs``, joint actions ``actions`` (concatenated) and shared advantages."""

    obs: torch.Tensor
    actions: torch.Tensor
    advantages: torch.Tensor

    def agent_actions(self, action_dims: Sequence[int], gaussian: bool) -> list[torch.Tensor]:
        if gaussian:
            return [self.actions[:, a:b] for a, b in _offsets(action_dims)]
        return [self.actions[:, k : k + 1] for k in range(len(action_dims))]


def random_batch(
    policy: CentralGaussianPolicy | CentralCategoricalPolicy, obs_dim: int, size: int, seed: int
) -> PolicyGradientBatch:
    """Random states, actions sampled from ``policy`` and random advantages."""
    gen = torch.Generator().manual_seed(seed)
    dtype = policy.head.weight.dtype
    obs = torch.randn(size, obs_dim, generator=gen, dtype=dtype)
    torch.manual_seed(seed)
    actions = policy.sample(obs)
    advantages = torch.randn(size, generator=gen, dtype=dtype)
    return PolicyGradientBatch(obs, actions, advantages)


def pg_loss(log_prob: torch.Tensor, advantages: torch.Tensor) -> torch.Tensor:
    r"""Surrogate :math:`L(\theta) = -\frac1B\sum_b \log\pi_\theta(a_b|s_b) A_b`.

    Its negative gradient is the score-function estimate :math:`\hat g` of the policy gradient.
    """
    return -(log_prob * advantages).mean()


def _grads(module: nn.Module, loss: torch.Tensor) -> dict[str, torch.Tensor]:
    names, params = zip(*module.named_parameters(), strict=True)
    return dict(zip(names, torch.autograd.grad(loss, params), strict=True))


@dataclass(frozen=True)
class GradientCheck:
    """Max abs difference per parameter group between SARL and summed/concatenated MARL grads."""

    trunk: float
    head: float
    log_std: float
    largest_gradient: float

    @property
    def max_abs_diff(self) -> float:
        return max(self.trunk, self.head, self.log_std)


def compare_gradients(
    central: CentralGaussianPolicy | CentralCategoricalPolicy,
    agents: Sequence[AgentPolicy],
    batch: PolicyGradientBatch,
) -> GradientCheck:
    r"""Compare :math:`\nabla_\theta L_{\rm SARL}` with the per-agent :math:`\nabla_{\theta^i} L_i`.

    Trunk: central gradient vs. the *sum* over agents (shared parameters). Head rows and
    log-std entries: central block vs. each agent's own gradient (*concatenation*).
    """
    gaussian = isinstance(central, CentralGaussianPolicy)
    g_c = _grads(central, pg_loss(central.log_prob(batch.obs, batch.actions), batch.advantages))
    acts = batch.agent_actions(central.action_dims, gaussian)
    g_a = [
        _grads(agent, pg_loss(agent.log_prob(batch.obs, act), batch.advantages))
        for agent, act in zip(agents, acts, strict=True)
    ]
    trunk = max(
        float((g_c[k] - sum(g[k] for g in g_a)).abs().max()) for k in g_c if k.startswith("trunk")
    )
    head_c = torch.cat([g_c["head.weight"], g_c["head.bias"][:, None]], dim=1)
    head_a = torch.cat([torch.cat([g["head.weight"], g["head.bias"][:, None]], 1) for g in g_a])
    head = float((head_c - head_a).abs().max())
    log_std = 0.0
    if gaussian:
        log_std = float((g_c["log_std"] - torch.cat([g["log_std"] for g in g_a])).abs().max())
    largest = max(float(v.abs().max()) for v in g_c.values())
    return GradientCheck(trunk=trunk, head=head, log_std=log_std, largest_gradient=largest)


@dataclass(frozen=True)
class CoupledTask:
    r"""Two-agent task where each agent's best action depends on the *other's* state.

    States :math:`s=(s^1,s^2)\in\mathbb R^{2d}`, :math:`s^i\sim\mathcal N(0,I)` with
    :math:`\mathrm{corr}(s^1_k,s^2_k)=c`; target :math:`a^{1*}=s^2`, :math:`a^{2*}=s^1`;
    reward :math:`r=-\|a-a^*(s)\|^2`. For a Gaussian policy with mean :math:`\mu(s)` the
    expected loss is :math:`\mathbb E\|\mu(s)-a^*(s)\|^2+\sum\sigma^2` (we report the first
    term, the part the observation set decides).
    """

    dim: int = 2
    correlation: float = 0.5

    def sample(self, size: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
        rng = np.random.default_rng(seed)
        s1 = rng.standard_normal((size, self.dim))
        noise = rng.standard_normal((size, self.dim))
        s2 = self.correlation * s1 + np.sqrt(1.0 - self.correlation**2) * noise
        states = np.hstack([s1, s2])
        return states, np.hstack([s2, s1])

    @property
    def local_loss_theory(self) -> float:
        r"""Best loss with local observations: :math:`2d(1-c^2)` (residual of :math:`s^j|s^i`)."""
        return 2 * self.dim * (1.0 - self.correlation**2)

    def observation_mask(self, local: bool) -> np.ndarray:
        """``mask[k, l] = 1`` if output ``k`` may read state entry ``l``."""
        d = self.dim
        if not local:
            return np.ones((2 * d, 2 * d))
        mask = np.zeros((2 * d, 2 * d))
        mask[:d, :d] = 1.0
        mask[d:, d:] = 1.0
        return mask


def best_linear_loss(states: np.ndarray, targets: np.ndarray, mask: np.ndarray) -> float:
    r"""Smallest :math:`\frac1B\sum_b\|\mu(s_b)-a^*_b\|^2` over affine means using allowed inputs.

    Output :math:`k` is fitted by least squares on the state entries with ``mask[k] = 1``.
    """
    total = 0.0
    for k in range(targets.shape[1]):
        cols = np.nonzero(mask[k])[0]
        design = np.hstack([states[:, cols], np.ones((states.shape[0], 1))])
        coef, *_ = np.linalg.lstsq(design, targets[:, k], rcond=None)
        total += float(np.mean((design @ coef - targets[:, k]) ** 2))
    return total


def masked_gradient_gap(
    states: np.ndarray,
    targets: np.ndarray,
    mask: np.ndarray,
    n_action_samples: int = 8,
    sigma: float = 0.5,
    seed: int = 0,
) -> dict[str, float]:
    r"""Score-function gradients at the best *local* linear policy, seen by both classes.

    The local optimum :math:`W_\ell` (zero on masked entries) is embedded in a centralized
    linear-Gaussian policy :math:`\mathcal N(W s + b, \sigma^2 I)`. On one batch of sampled
    actions with advantage :math:`A = r - \bar r`, autograd gives the centralized gradient
    :math:`\hat g_c` over all of :math:`W`; the local agents' gradient is the same on the
    allowed entries (``local_vs_central_allowed``, a check that should be ~0) and does not
    exist on the others: the centralized class still sees a strong ascent direction there
    (``central_blocked_norm``) while the local one is at its optimum
    (``local_norm``, ~0 up to Monte-Carlo noise). ``central_blocked_exact_norm`` is the
    exact :math:`\nabla_W \mathbb E[r] = -\frac2B\sum_b(\mu(s_b)-a^*_b)s_b^\top` on the
    blocked entries, for comparison with the estimate.
    """
    dtype = torch.float64
    allowed = torch.tensor(mask, dtype=dtype)
    s = torch.tensor(states, dtype=dtype)
    target = torch.tensor(targets, dtype=dtype)
    w0 = np.zeros((targets.shape[1], states.shape[1]))
    b0 = np.zeros(targets.shape[1])
    for k in range(targets.shape[1]):
        cols = np.nonzero(mask[k])[0]
        design = np.hstack([states[:, cols], np.ones((states.shape[0], 1))])
        coef, *_ = np.linalg.lstsq(design, targets[:, k], rcond=None)
        w0[k, cols], b0[k] = coef[:-1], coef[-1]
    gen = torch.Generator().manual_seed(seed)
    s_rep = s.repeat(n_action_samples, 1)
    t_rep = target.repeat(n_action_samples, 1)
    mean0 = s_rep @ torch.tensor(w0, dtype=dtype).T + torch.tensor(b0, dtype=dtype)
    actions = mean0 + sigma * torch.randn(mean0.shape, generator=gen, dtype=dtype)
    reward = -((actions - t_rep) ** 2).sum(-1)
    adv = reward - reward.mean()

    def grad_w(local: bool) -> torch.Tensor:
        w = torch.tensor(w0, dtype=dtype, requires_grad=True)
        w_eff = w * allowed if local else w
        mean = s_rep @ w_eff.T + torch.tensor(b0, dtype=dtype)
        logp = Normal(mean, sigma).log_prob(actions).sum(-1)
        (g,) = torch.autograd.grad(-pg_loss(logp, adv), w)
        return g

    g_c, g_l = grad_w(False), grad_w(True)
    blocked = 1.0 - allowed
    residual = s @ torch.tensor(w0, dtype=dtype).T + torch.tensor(b0, dtype=dtype) - target
    exact = -2.0 * residual.T @ s / s.shape[0]
    return {
        "central_blocked_norm": float((g_c * blocked).norm()),
        "central_blocked_exact_norm": float((exact * blocked).norm()),
        "central_allowed_norm": float((g_c * allowed).norm()),
        "local_norm": float((g_l * allowed).norm()),
        "local_vs_central_allowed": float(((g_c - g_l) * allowed).abs().max()),
    }


def train_mlp_mean(
    states: np.ndarray,
    targets: np.ndarray,
    local: bool,
    dim: int,
    steps: int = 400,
    hidden: int = 32,
    seed: int = 0,
) -> float:
    r"""Fit per-agent MLP means by Adam on :math:`\|\mu(o)-a^*\|^2`; return the final loss.

    With ``local`` agent :math:`i` reads only :math:`s^i` (its ``dim`` entries), otherwise
    the full state; a nonlinear function class cannot recover information it never sees.
    """
    torch.manual_seed(seed)
    threads = torch.get_num_threads()
    torch.set_num_threads(1)  # tiny networks: threading only adds overhead
    try:
        return _fit(states, targets, local, dim, steps, hidden)
    finally:
        torch.set_num_threads(threads)


def _fit(
    states: np.ndarray, targets: np.ndarray, local: bool, dim: int, steps: int, hidden: int
) -> float:
    s = torch.tensor(states, dtype=torch.float32)
    target = torch.tensor(targets, dtype=torch.float32)
    views = [slice(0, dim), slice(dim, 2 * dim)] if local else [slice(None), slice(None)]
    nets = [
        nn.Sequential(nn.Linear(s[:, view].shape[1], hidden), nn.Tanh(), nn.Linear(hidden, dim))
        for view in views
    ]
    opt = torch.optim.Adam([p for net in nets for p in net.parameters()], lr=1e-2)
    for _ in range(steps):
        opt.zero_grad()
        mean = torch.cat([net(s[:, view]) for net, view in zip(nets, views, strict=True)], 1)
        loss = ((mean - target) ** 2).sum(-1).mean()
        loss.backward()
        opt.step()
    return float(loss.detach())
