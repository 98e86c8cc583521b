"""Trained policies as controllers: the checkpoint format and its checks
(:mod:`~decentral.learned.policy.checkpoint`), checkpoints as controllers
(:mod:`~decentral.learned.policy.controller`), the MuJoCo evaluation
(:mod:`~decentral.learned.policy.evaluate`) and ONNX export
(:mod:`~decentral.learned.policy.export`).

A policy is rebuilt from its checkpoint with the model's networks
(:mod:`decentral.learned.model.networks`); nothing here imports a trainer.
"""
