"""Training: PPO / MAPPO, the training loop, many seeds, learning curves."""
