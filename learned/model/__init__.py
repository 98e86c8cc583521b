"""The robot as the learned controllers see it: the batched torch model and the envs."""
