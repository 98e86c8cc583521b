"""Learned controllers: PPO / MAPPO policies trained on a batched torch model of the robot.

Importing this package registers the Gymnasium env ``"decentral/Reach-v0"``. Modules:

* :mod:`~decentral.learned.model.batched` -- the batched training model (torch);
* :mod:`~decentral.learned.model.envs` -- Gymnasium and PettingZoo envs over the MuJoCo world;
* :mod:`~decentral.learned.algorithms.ppo` -- PPO (SARL) and MAPPO (MARL) training;
* :mod:`~decentral.learned.algorithms.train` -- ``train(algo)``: progress bar, CSV, PNG, checkpoint;
* :mod:`~decentral.learned.policy.checkpoint` -- checkpoint format and validation;
* :mod:`~decentral.learned.policy.controller` -- checkpoints as controllers (``sarl()``, ...).
"""

import gymnasium

ENV_ID = "decentral/Reach-v0"

if ENV_ID not in gymnasium.registry:
    gymnasium.register(id=ENV_ID, entry_point="decentral.learned.model.envs:ReachEnv")

__all__ = ["ENV_ID"]
