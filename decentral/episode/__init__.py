"""One episode: the command path, the world pipeline, the runner, its trace and metrics."""
