"""The robot as the learned controllers see it: the batched torch model
(:mod:`~decentral.learned.model.batched`), Gymnasium and PettingZoo envs over the MuJoCo world
(:mod:`~decentral.learned.model.envs`), and the networks, running statistics and action
scaling a policy is made of (:mod:`~decentral.learned.model.networks`).

Training and deployment both build on this part; it imports neither.
"""
