"""Trained policies as controllers: checkpoints, evaluation, export."""
