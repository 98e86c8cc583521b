"""Theorem 1 checked exactly: perturbation effects on a networked MDP vs. the bounds."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from decentral.teaching.networked_mdp import (
    infection_mdp,
    joint_transition,
    kappa_table,
    local_q_functions,
    max_perturbation_effect,
    neighbourhood,
    random_mdp,
)

TOL = 1e-9


def test_neighbourhood_on_line() -> None:
    assert neighbourhood(0, 0, 5) == [0]
    assert neighbourhood(2, 1, 5) == [1, 2, 3]
    assert neighbourhood(0, 10, 3) == [0, 1, 2]


def test_joint_kernel_is_stochastic() -> None:
    p = joint_transition(random_mdp(n=4, seed=3))
    assert p.shape == (16, 16, 16)
    assert np.allclose(p.sum(-1), 1.0)


def test_q_solves_bellman_equation_by_monte_carlo_free_check() -> None:
    mdp = random_mdp(n=3, seed=2)
    q = local_q_functions(mdp)
    # Q_i(s, a) = r_i + gamma * E_{s'} E_{a'~pi} Q_i(s', a')
    p = joint_transition(mdp)
    pi = np.ones((8, 8))
    for s_idx, s in enumerate(np.ndindex(2, 2, 2)):
        for a_idx, a in enumerate(np.ndindex(2, 2, 2)):
            pi[s_idx, a_idx] = np.prod([mdp.policies[i][s[i], a[i]] for i in range(3)])
    for i in range(3):
        v = (pi * q[i]).sum(1)
        r = np.array(
            [[mdp.rewards[i][s[i], a[i]] for a in np.ndindex(2, 2, 2)] for s in np.ndindex(2, 2, 2)]
        )
        assert np.allclose(q[i], r + mdp.gamma * p @ v)


@pytest.mark.parametrize(
    "mdp",
    [
        random_mdp(seed=0),
        random_mdp(concentration=1.0, seed=1),
        infection_mdp(),
        infection_mdp(gamma=0.5),
    ],
    ids=["random-sparse", "random-mixing", "infection-0.9", "infection-0.5"],
)
def test_local_q_effect_never_exceeds_bound(mdp) -> None:
    rows = kappa_table(mdp, agent=0)
    for row in rows:
        assert row.local_effect <= row.local_bound * (1 + TOL) + TOL, row
        assert row.global_effect <= row.valid_global_bound * (1 + TOL) + TOL, row
    # The check can fail: the effect is far from zero while something lies outside N_i^kappa.
    assert rows[0].local_effect > 0.1
    assert rows[1].local_effect > 0.01
    assert rows[-1].n_outside == 0 and rows[-1].local_effect == 0.0


def test_infection_mdp_attains_the_local_bound() -> None:
    for row in kappa_table(infection_mdp(n=5, gamma=0.8), agent=0)[:-1]:
        assert row.local_effect == pytest.approx(row.local_bound, rel=1e-9)


def test_effect_decays_with_kappa() -> None:
    effects = [row.local_effect for row in kappa_table(random_mdp(seed=0), agent=0)]
    assert all(b <= a + TOL for a, b in itertools.pairwise(effects))


def test_global_effect_can_exceed_the_stated_theorem_bound() -> None:
    """Documented finding: the averaged J is not bounded by c rho^(kappa+1)(/(1-gamma)).

    Agents inside the perturbed set feel the perturbation at t = 0, so the global
    average picks up terms the local argument does not control.
    """
    rows = kappa_table(infection_mdp(n=6, gamma=0.5), agent=0)
    assert rows[1].global_effect > rows[1].paper_global_bound  # 1.583 > 1.0
    assert rows[0].global_effect > rows[0].proof_global_bound
    assert rows[1].global_effect == pytest.approx(rows[1].valid_global_bound)


def test_max_effect_is_exhaustive_over_perturbations() -> None:
    mdp = random_mdp(n=3, seed=5)
    q = local_q_functions(mdp)[0]
    table = q.reshape((2,) * 6)  # s0 s1 s2 a0 a1 a2
    brute = 0.0
    for s0, s1, a0, a1 in np.ndindex(2, 2, 2, 2):
        values = table[s0, s1, :, a0, a1, :]
        brute = max(brute, float(values.max() - values.min()))
    assert max_perturbation_effect(q, mdp, [2]) == pytest.approx(brute)
