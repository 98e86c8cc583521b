"""Small, self-contained models behind the theory tutorials (``docs/tutorials``).

Each module is one idea and imports only numpy/scipy plus its own heavy dependency, so
importing this package costs nothing and the core never depends on it:

- :mod:`decentral.teaching.mimo_pi`: decentralized PI vs. centralized LQG on a MIMO plant
  (python-control), with actuator and sensor faults.
- :mod:`decentral.teaching.policy_gradient`: Proposition 1, single-agent vs. multi-agent
  policy gradients (torch), where PPO's clipped ratio breaks the equality, and what local
  observations remove.
- :mod:`decentral.teaching.networked_mdp`: Theorem 1, exact perturbation effects on a
  networked MDP against the exponential-decay bound (numpy).
- :mod:`decentral.teaching.decentralized_theory`: DIC and the Niederlinski index, a pairing
  that detuning cannot save, decentralized fixed modes, simultaneous disk margins (mu).
- :mod:`decentral.teaching.pg_hypotheses`: Proposition 1 over many updates (tied, disjoint
  or copied parameters).
- :mod:`decentral.teaching.exercises`: the tutorials' exercise checks (right or wrong and
  why, never the answer; answers in ``docs/tutorials/solutions.md``).
"""
