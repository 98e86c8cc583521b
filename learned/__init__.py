"""Learned controllers: PPO / MAPPO policies trained on a batched torch model of the robot.

Importing this package registers the Gymnasium env ``"decentral/Reach-v0"``. Three parts,
each importing only the ones before it:

* :mod:`~decentral.learned.model` -- the robot as the policies see it: the batched training
  model (``batched``), Gymnasium and PettingZoo envs over the MuJoCo world (``envs``), and
  the networks, running statistics and action scaling a policy is made of (``networks``);
* :mod:`~decentral.learned.algorithms` -- training: PPO (SARL) and MAPPO (MARL) (``ppo``),
  ``train(algo)`` with its curve and checkpoint (``train``, ``snapshot``), many seeds
  (``seeds``), learning curves over seeds (``curves``);
* :mod:`~decentral.learned.policy` -- trained policies: the checkpoint format
  (``checkpoint``), checkpoints as controllers (``controller``: ``sarl()``, ...), the MuJoCo
  evaluation (``evaluate``), ONNX export (``export``).

Beside them: :mod:`~decentral.learned.benchmarks` (``decentral bench sb3-race``, the policy
speed), :mod:`~decentral.learned.cli` (``decentral train``) and
:mod:`~decentral.learned.shipped` (the shipped checkpoints' check), all plugged in through
entry points.
"""

import gymnasium

ENV_ID = "decentral/Reach-v0"

if ENV_ID not in gymnasium.registry:
    gymnasium.register(id=ENV_ID, entry_point="decentral.learned.model.envs:ReachEnv")

__all__ = ["ENV_ID"]
