"""Proposition 1: SARL gradient == sum/concatenation of MARL gradients, and its limits."""

from __future__ import annotations

import pytest

torch = pytest.importorskip("torch")

from decentral.teaching.policy_gradient import (  # noqa: E402
    CentralCategoricalPolicy,
    CentralGaussianPolicy,
    CoupledTask,
    JointCategoricalPolicy,
    best_linear_loss,
    compare_gradients,
    finite_difference_check,
    masked_gradient_gap,
    pg_loss,
    ppo_clip_loss,
    ppo_comparison,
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


@pytest.mark.parametrize("dtype", [torch.float32, torch.float64])
def test_categorical_agrees_with_a_joint_softmax_built_independently(dtype) -> None:
    """The central categorical as one softmax over all 2*3*4 joint actions.

    Its code never splits by agent; the agents are split off the per-agent policy whose
    logit sums it was given. Agreement is the fact that a softmax of summed logits is the
    product of the per-agent softmaxes, not shared code.
    """
    torch.manual_seed(0)
    factors = CentralCategoricalPolicy(obs_dim=8, action_dims=[2, 3, 4]).to(dtype)
    joint = JointCategoricalPolicy.from_factors(factors)
    assert joint.joint_head.out_features == 24
    batch = random_batch(joint, 8, 512, seed=1)  # actions sampled from the joint softmax
    check = compare_gradients(joint, split_into_agents(factors), batch)
    assert check.largest_gradient > 1e-3
    assert check.max_abs_diff <= 1e-6
    # the same comparison fails once the joint logits are not a sum over agents
    coupled = JointCategoricalPolicy.from_factors(factors, interaction=0.5)
    assert compare_gradients(coupled, split_into_agents(factors), batch).max_abs_diff > 1e-3


@pytest.mark.parametrize("cls", [CentralGaussianPolicy, CentralCategoricalPolicy])
def test_gradient_identity_by_finite_differences(cls) -> None:
    """Directional derivatives of the SARL loss (no autograd) vs. the per-agent gradients."""
    torch.manual_seed(0)
    central = cls(obs_dim=8, action_dims=[2, 3, 1]).double()
    batch = random_batch(central, 8, 256, seed=1)
    assert finite_difference_check(central, split_into_agents(central), batch) < 1e-7
    correlated = CentralGaussianPolicy(obs_dim=8, action_dims=[2, 3, 1], correlation=0.5)
    correlated = correlated.double()
    batch = random_batch(correlated, 8, 256, seed=1)
    assert finite_difference_check(correlated, split_into_agents(correlated), batch) > 1e-3


def test_non_factorized_policy_breaks_the_equality() -> None:
    torch.manual_seed(0)
    central = CentralGaussianPolicy(obs_dim=8, action_dims=[2, 3, 1], correlation=0.5).double()
    check = compare_gradients(central, split_into_agents(central), random_batch(central, 8, 256, 1))
    assert check.max_abs_diff > 1e-3


def test_ppo_first_step_is_the_vanilla_gradient() -> None:
    torch.manual_seed(0)
    central = CentralGaussianPolicy(obs_dim=8, action_dims=[2, 3, 1]).double()
    batch = random_batch(central, 8, 256, seed=1)
    params = list(central.parameters())
    logp = central.log_prob(batch.obs, batch.actions)
    g_ppo = torch.autograd.grad(ppo_clip_loss(logp, logp.detach(), batch.advantages, 0.2), params)
    logp = central.log_prob(batch.obs, batch.actions)
    g_pg = torch.autograd.grad(pg_loss(logp, batch.advantages), params)
    assert all(torch.allclose(a, b, atol=1e-14) for a, b in zip(g_ppo, g_pg, strict=True))
    first = ppo_comparison(central, batch, steps=0)[0]
    assert first.joint_ratio_range == pytest.approx((1.0, 1.0))
    assert first.relative_diff < 1e-12


@pytest.mark.parametrize("cls", [CentralGaussianPolicy, CentralCategoricalPolicy])
def test_ppo_clipping_breaks_the_equivalence(cls) -> None:
    torch.manual_seed(0)
    central = cls(obs_dim=10, action_dims=[2, 3, 1]).double()
    batch = random_batch(central, 10, 1024, seed=1)
    checks = ppo_comparison(central, batch, steps=8, clip=0.2, lr=1e-3)
    inside = [c for c in checks[1:] if c.joint_outside == 0 and c.agent_outside == 0]
    outside = [c for c in checks if c.joint_outside > 0.02]
    assert inside and outside
    for c in inside:
        # no sample clipped: the only difference is the product of ratios, a few percent
        assert c.relative_diff == pytest.approx(c.relative_diff_unclipped, rel=1e-9)
        assert 1e-4 < c.relative_diff < 0.1
    for c in outside:
        # joint and per-agent ratios clip different samples: the updates differ by O(1)
        assert c.clipped_differently > 0.01
        assert c.relative_diff > 0.25
        assert c.relative_diff > 3 * c.relative_diff_unclipped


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
    # the local policy is the local optimum: the exact gradient on its own entries vanishes,
    # and the estimate there is of the size of its Monte-Carlo noise
    assert gap["local_exact_norm"] <= 1e-10
    assert gap["local_norm"] < 3 * gap["local_noise_norm"]
    # the estimate matches the exact gradient entry by entry within its noise
    assert gap["max_z_score"] < 4.0
    assert gap["blocked_relative_error"] < 0.15
    assert gap["central_blocked_exact_norm"] == pytest.approx(2 * (1 - 0.25) * 2.0, rel=0.05)
    assert gap["central_blocked_norm"] > 10 * gap["local_norm"]
