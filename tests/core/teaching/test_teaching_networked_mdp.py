"""Theorem 1 checked exactly: perturbation effects on a networked MDP vs. the bounds."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from decentral.teaching.networked_mdp import (
    distance,
    distance_bound,
    finite_horizon_q,
    infection_mdp,
    joint_transition,
    kappa_table,
    largest_possible_effect,
    local_q_functions,
    max_perturbation_effect,
    neighbourhood,
    random_mdp,
    stated_bound_vacuous_until,
)

TOL = 1e-9

# Two- and three-state instances, with two and three actions, sparse and mixing kernels.
RANDOM = {
    "S2-sparse": random_mdp(seed=0),
    "S2-mixing": random_mdp(concentration=1.0, seed=1),
    "S3-sparse": random_mdp(n=5, n_states=3, seed=3),
    "S3A3": random_mdp(n=4, n_states=3, n_actions=3, seed=4),
}
INSTANCES = {**RANDOM, "infection-0.9": infection_mdp(), "infection-0.5": infection_mdp(gamma=0.5)}


@pytest.fixture(scope="module")
def q_tables() -> dict[str, np.ndarray]:
    return {name: local_q_functions(mdp) for name, mdp in INSTANCES.items()}


def test_neighbourhood_on_line() -> None:
    assert neighbourhood(0, 0, 5) == [0]
    assert neighbourhood(2, 1, 5) == [1, 2, 3]
    assert neighbourhood(0, 10, 3) == [0, 1, 2]
    assert distance(4, [0, 2]) == 2
    assert distance(1, [1, 3]) == 0


def test_joint_kernel_is_stochastic() -> None:
    p = joint_transition(random_mdp(n=4, seed=3))
    assert p.shape == (16, 16, 16)
    assert np.allclose(p.sum(-1), 1.0)
    p = joint_transition(random_mdp(n=3, n_states=3, n_actions=2, seed=1))
    assert p.shape == (27, 8, 27)
    assert np.allclose(p.sum(-1), 1.0)


@pytest.mark.parametrize("n_states", [2, 3])
def test_q_solves_bellman_equation(n_states) -> None:
    n = 3
    mdp = random_mdp(n=n, n_states=n_states, seed=2)
    q = local_q_functions(mdp)
    # Q_i(s, a) = r_i + gamma * E_{s'} E_{a'~pi} Q_i(s', a'), built here loop by loop
    p = joint_transition(mdp)
    states = list(np.ndindex(*(n_states,) * n))
    actions = list(np.ndindex(*(2,) * n))
    pi = np.array(
        [
            [np.prod([mdp.policies[i][s[i], a[i]] for i in range(n)]) for a in actions]
            for s in states
        ]
    )
    for i in range(n):
        v = (pi * q[i]).sum(1)
        r = np.array([[mdp.rewards[i][s[i], a[i]] for a in actions] for s in states])
        assert np.allclose(q[i], r + mdp.gamma * p @ v)
    # and the finite-horizon sums converge to it
    assert np.allclose(finite_horizon_q(mdp, 400), q, atol=1e-10)


@pytest.mark.parametrize("name", list(INSTANCES))
def test_local_q_effect_never_exceeds_bound(name, q_tables) -> None:
    mdp, q = INSTANCES[name], q_tables[name]
    for agent in range(mdp.n):  # ends and interior agents
        rows = kappa_table(mdp, agent=agent, q=q)
        for row in rows:
            assert row.local_effect <= row.local_bound * (1 + TOL) + TOL, (agent, row)
            assert row.global_effect <= row.distance_bound * (1 + TOL) + TOL, (agent, row)
            # The check can fail: the effect is not zero while something lies outside N_i^kappa.
            if row.n_outside:
                assert row.local_effect > 1e-6 * row.local_bound, (agent, row)
        assert rows[-1].n_outside == 0 and rows[-1].local_effect == 0.0


def test_infection_mdp_attains_the_local_bound() -> None:
    mdp = infection_mdp(n=5, gamma=0.8)
    q = local_q_functions(mdp)
    for agent in range(mdp.n):
        for row in kappa_table(mdp, agent=agent, q=q):
            if row.n_outside:
                assert row.local_effect == pytest.approx(row.local_bound, rel=1e-9)


@pytest.mark.parametrize("name", list(INSTANCES))
def test_single_agent_perturbation_obeys_its_distance(name, q_tables) -> None:
    """Non-nested perturbation sets: one agent j at a time, bound c * gamma^dist(i, j).

    Nothing here follows from set inclusion; it fails if the dynamics let a perturbation
    travel faster than one hop per step.
    """
    mdp, q = INSTANCES[name], q_tables[name]
    c = mdp.r_bar / (1.0 - mdp.gamma)
    for i, j in itertools.product(range(mdp.n), repeat=2):
        effect = max_perturbation_effect(q[i], mdp, [j])
        bound = c * mdp.gamma ** abs(i - j)
        assert effect <= bound * (1 + TOL), (i, j, effect, bound)
        if name.startswith("infection"):
            # exact decay: each extra hop multiplies the effect by exactly gamma
            assert effect == pytest.approx(bound, rel=1e-9), (i, j)


@pytest.mark.parametrize("name", list(RANDOM))
def test_perturbation_reaches_agent_exactly_at_its_distance(name) -> None:
    """The first step of the proof: agent i's first k rewards ignore an agent k hops away.

    The k-step value Q_i^(k) is unchanged (to round-off) by perturbing agent j with
    |i - j| = k, and Q_i^(k+1) is changed: the perturbation arrives at exactly t = k.
    """
    mdp = RANDOM[name]
    for k in range(1, mdp.n):
        before, arrived = finite_horizon_q(mdp, k), finite_horizon_q(mdp, k + 1)
        for i in range(mdp.n):
            for j in (i - k, i + k):
                if 0 <= j < mdp.n:
                    assert max_perturbation_effect(before[i], mdp, [j]) < 1e-12, (k, i, j)
                    assert max_perturbation_effect(arrived[i], mdp, [j]) > 1e-6, (k, i, j)


@pytest.mark.parametrize("name", list(RANDOM))
def test_distance_bound_holds_for_arbitrary_perturbation_sets(name, q_tables) -> None:
    """|dJ| <= r_bar / (n (1 - gamma)) sum_j gamma^dist(j, D) for every set D, not only balls."""
    mdp, q = RANDOM[name], q_tables[name]
    q_global = q.mean(0)
    for size in range(1, mdp.n):
        for perturbed in itertools.combinations(range(mdp.n), size):
            effect = max_perturbation_effect(q_global, mdp, list(perturbed))
            bound = distance_bound(list(perturbed), mdp.n, mdp.gamma, mdp.r_bar)
            assert 0.0 < effect <= bound * (1 + TOL), (perturbed, effect, bound)


@pytest.mark.parametrize("gamma", [0.5, 0.8, 0.9])
def test_distance_bound_is_attained(gamma) -> None:
    """Not trivially loose: the infection instance meets it with equality for every D."""
    mdp = infection_mdp(n=5, gamma=gamma)
    q_global = local_q_functions(mdp).mean(0)
    for size in range(1, mdp.n):
        for perturbed in itertools.combinations(range(mdp.n), size):
            effect = max_perturbation_effect(q_global, mdp, list(perturbed))
            bound = distance_bound(list(perturbed), mdp.n, gamma)
            assert effect == pytest.approx(bound, rel=1e-9), perturbed
            assert bound <= largest_possible_effect(mdp) * (1 + TOL)


def test_global_effect_can_exceed_the_stated_theorem_bound() -> None:
    """Documented finding: the averaged J is not bounded by c rho^(kappa+1)(/(1-gamma)).

    Agents inside the perturbed set feel the perturbation at t = 0, so the global
    average picks up terms the local argument does not control.
    """
    rows = kappa_table(infection_mdp(n=6, gamma=0.5), agent=0)
    assert rows[1].global_effect > rows[1].paper_global_bound  # 1.583 > 1.0
    assert rows[0].global_effect > rows[0].proof_global_bound
    assert rows[1].global_effect == pytest.approx(rows[1].distance_bound)
    # at gamma = 0.9 the proof's last line fails for every kappa with something outside
    rows = kappa_table(infection_mdp(n=6, gamma=0.9), agent=2)
    assert all(r.global_effect > r.proof_global_bound for r in rows if r.n_outside)


def test_stated_bound_is_vacuous_at_gamma_0_9_on_six_agents(q_tables) -> None:
    """Why gamma = 0.9, n = 6 shows no violation of the stated bound: it cannot."""
    assert stated_bound_vacuous_until(0.9) == 20
    assert stated_bound_vacuous_until(0.5) == 0
    assert stated_bound_vacuous_until(0.4) == -1
    for name in ("S2-sparse", "S2-mixing", "infection-0.9"):
        mdp = INSTANCES[name]
        assert largest_possible_effect(mdp) == pytest.approx(10.0)
        for agent in range(mdp.n):
            for row in kappa_table(mdp, agent=agent, q=q_tables[name]):
                assert row.global_effect <= row.largest_possible * (1 + TOL)
                assert row.paper_global_bound > 5 * row.largest_possible  # >= 53 vs 10

    # Since the infection instance attains the distance bound, the worst case over all
    # instances on a line is known in closed form: the first line (agent 0 at its end) on
    # which the stated bound can fail at gamma = 0.9 has 35 agents.
    def violated(n: int) -> bool:
        return any(
            distance_bound(list(range(k + 1, n)), n, 0.9) > 0.9 ** (k + 1) / 0.1**2
            for k in range(n - 1)
        )

    assert not any(violated(n) for n in range(2, 35))
    assert violated(35)


def test_max_effect_is_exhaustive_over_perturbations() -> None:
    mdp = random_mdp(n=3, n_states=3, seed=5)
    q = local_q_functions(mdp)[0]
    table = q.reshape((3, 3, 3, 2, 2, 2))  # s0 s1 s2 a0 a1 a2
    brute = 0.0
    for s0, s1, a0, a1 in np.ndindex(3, 3, 2, 2):
        values = table[s0, s1, :, a0, a1, :]
        brute = max(brute, float(values.max() - values.min()))
    assert max_perturbation_effect(q, mdp, [2]) == pytest.approx(brute)
    # and a perturbation of the middle agent, which splits the kept axes
    brute = 0.0
    for s0, s2, a0, a2 in np.ndindex(3, 3, 2, 2):
        values = table[s0, :, s2, a0, :, a2]
        brute = max(brute, float(values.max() - values.min()))
    assert max_perturbation_effect(q, mdp, [1]) == pytest.approx(brute)
