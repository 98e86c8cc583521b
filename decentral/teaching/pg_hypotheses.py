r"""Proposition 1's hypotheses beyond one gradient: tied, disjoint or copied parameters.

Proposition 1 equates one gradient. For the two frameworks to stay *the same algorithm*
over many updates, the multi-agent parameters must be a re-labelling of the single-agent
ones:

* **disjoint**: every parameter belongs to one agent (no shared trunk), or
* **tied**: a shared parameter is one tensor that every agent reads and that is updated
  once, with the sum of the agents' gradients (parameter sharing).

:func:`~decentral.teaching.policy_gradient.split_into_agents` does neither for the
trunk: every agent gets its own *copy*. The first gradient still agrees (the copies
are equal), but each copy then moves with its own agent's gradient only, the copies
part, and the policies drift apart (:func:`sgd_drift`). The discount factor is a
hypothesis too: the advantage :math:`A` is shared only if every agent uses the same
:math:`\gamma`.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass

import torch

from decentral.teaching import policy_gradient as pg

__all__ = ["Drift", "sgd_drift"]


@dataclass(frozen=True)
class Drift:
    """``max_abs_log_prob_gap[k]``: after ``k`` updates, max over the batch of
    :math:`|\\log\\pi_{\\rm SARL}(a|s) - \\sum_i\\log\\pi^i(a^i|s)|`."""

    sharing: str
    max_abs_log_prob_gap: tuple[float, ...]


def sgd_drift(
    central: pg.CentralGaussianPolicy | pg.CentralCategoricalPolicy,
    batch: pg.PolicyGradientBatch,
    steps: int = 5,
    lr: float = 0.05,
    sharing: str = "copied",
) -> Drift:
    """Train SARL and its split agents side by side with vanilla PG and plain SGD.

    ``sharing`` is ``"copied"`` (each agent updates its own copy of the trunk, as
    :func:`~decentral.teaching.policy_gradient.split_into_agents` builds them) or
    ``"tied"`` (one trunk, updated once with the summed gradient). Both sides take
    ``steps`` full-batch steps on the same batch and shared advantages.
    """
    if sharing not in ("copied", "tied"):
        raise ValueError(f"sharing must be 'copied' or 'tied', not {sharing!r}")
    central = copy.deepcopy(central)
    agents = pg.split_into_agents(central)
    if sharing == "tied":
        for agent in agents[1:]:
            agent.trunk = agents[0].trunk
    gaussian = isinstance(central, pg.CentralGaussianPolicy)
    acts = batch.agent_actions(central.action_dims, gaussian)
    unique = {id(p): p for agent in agents for p in agent.parameters()}
    opt_c = torch.optim.SGD(central.parameters(), lr=lr)
    opt_a = torch.optim.SGD(list(unique.values()), lr=lr)

    def gap() -> float:
        with torch.no_grad():
            joint = central.log_prob(batch.obs, batch.actions)
            split = sum(a.log_prob(batch.obs, x) for a, x in zip(agents, acts, strict=True))
            return float((joint - split).abs().max())

    gaps = [gap()]
    for _ in range(steps):
        opt_c.zero_grad()
        pg.pg_loss(central.log_prob(batch.obs, batch.actions), batch.advantages).backward()
        opt_c.step()
        opt_a.zero_grad()
        # one backward through the sum: a tied trunk gets the summed gradient once,
        # a copied trunk gets only its own agent's term
        loss = sum(
            pg.pg_loss(a.log_prob(batch.obs, x), batch.advantages)
            for a, x in zip(agents, acts, strict=True)
        )
        loss.backward()
        opt_a.step()
        gaps.append(gap())
    return Drift(sharing=sharing, max_abs_log_prob_gap=tuple(gaps))
