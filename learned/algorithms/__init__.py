"""Training: PPO / MAPPO on the batched model, the training loop, checkpoints written from a
training result, many seeds, learning curves over seeds.

The trainers import the model (:mod:`decentral.learned.model`) and the checkpoint format
(:mod:`decentral.learned.policy.checkpoint`); neither imports a trainer.
"""
