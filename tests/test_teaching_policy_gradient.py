"""Proposition 1: SARL gradient == sum/concatenation of MARL gradients, and its limits."""

from __future__ import annotations

import pytest

torch = pytest.importorskip("torch")

from decentral.teaching.policy_gradient import (  # noqa: E402
    CentralCategoricalPolicy,
    CentralGaussianPolicy,
    CoupledTask,
    best_linear_loss,
    compare_gradients,
    masked_gradient_gap,
    random_batch,
    split_into_agents,
    train_mlp_mean,
)


@pytest.mark.parametrize("cls", [CentralGaussianPolicy, CentralCategoricalPolicy])
@pytest.mark.parametrize("dtype", [torch.float32, torch.float64])
def test_factorized_gradients_agree(cls, dtype) -> None:
    torch.manual_seed(0)
    central = cls(obs_dim=8, action_dims=[2, 3, 1]).to(dtype)
    agents = split_into_agents(central)
    check = compare_gradients(central, agents, random_batch(central, 8, 256, seed=1))
    assert check.largest_gradient > 1e-3  # the gradients are not trivially zero
    assert check.max_abs_diff <= 1e-6


def test_non_factorized_policy_breaks_the_equality() -> None:
    torch.manual_seed(0)
    central = CentralGaussianPolicy(obs_dim=8, action_dims=[2, 3, 1], correlation=0.5).double()
    check = compare_gradients(central, split_into_agents(central), random_batch(central, 8, 256, 1))
    assert check.max_abs_diff > 1e-3


def test_local_observations_shrink_the_function_class() -> None:
    task = CoupledTask(dim=2, correlation=0.5)
    states, targets = task.sample(4000, seed=0)
    central = best_linear_loss(states, targets, task.observation_mask(local=False))
    local = best_linear_loss(states, targets, task.observation_mask(local=True))
    assert central < 1e-12
    assert local == pytest.approx(task.local_loss_theory, rel=0.05)
    # a nonlinear local policy cannot recover the unseen information either, while the same
    # training budget takes the full-observation MLP close to zero loss
    few = slice(0, 1000)
    mlp_local = train_mlp_mean(states[few], targets[few], local=True, dim=2, steps=150)
    mlp_full = train_mlp_mean(states[few], targets[few], local=False, dim=2, steps=150)
    assert mlp_local > 0.9 * local
    assert mlp_full < 0.1 * local


def test_local_optimum_is_not_stationary_for_the_central_class() -> None:
    task = CoupledTask(dim=2, correlation=0.5)
    states, targets = task.sample(4000, seed=0)
    gap = masked_gradient_gap(states, targets, task.observation_mask(local=True))
    assert gap["local_vs_central_allowed"] <= 1e-12
    assert gap["central_blocked_exact_norm"] == pytest.approx(2 * (1 - 0.25) * 2.0, rel=0.05)
    assert gap["central_blocked_norm"] > 10 * gap["local_norm"]
