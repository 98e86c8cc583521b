"""Where long work runs: a backend by name, how many workers, a Ray cluster's address, and
whether that cluster's workers get decentral's pinned requirements.

:class:`Execution` is checked once, when it is made, so an episode sweep, a seed-training
run and an observability sweep refuse the same bad input with the same one-line error,
before any folder is made or any job starts.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from typing import Any

from decentral.errors import ConfigError
from decentral.experiments.backends import check_backend


@dataclass(frozen=True)
class Execution:
    """How jobs run. ``backend``: ``local`` (this process, or a pool of spawned processes)
    or ``ray``; ``workers``: jobs at once (0 = all cores, where a caller resolves it with
    :meth:`processes`); ``address``: a Ray cluster (``ray://HOST:PORT``, ``HOST:PORT`` or
    ``auto``; without it a local Ray is started); ``ray_pip``: the cluster's workers get
    decentral's pinned requirements through Ray's runtime_env."""

    backend: str = "local"
    workers: int = 1
    address: str | None = None
    ray_pip: bool = True

    def __post_init__(self) -> None:
        if isinstance(self.workers, bool) or not isinstance(self.workers, int):
            raise ConfigError(
                f"--workers must be a whole number (0 = all cores), got {self.workers!r}"
            )
        if self.workers < 0:
            raise ConfigError(f"--workers must be >= 1 (0 = all cores), got {self.workers}")
        check_backend(self.backend)
        address = self.address
        if address is None:
            return
        if self.backend != "ray":
            raise ConfigError(
                f"an address ({address!r}) is for the ray backend; add --backend ray "
                f"(backend={self.backend!r} runs on this machine)"
            )
        if not isinstance(address, str) or not address.strip():
            raise ConfigError(f"address {address!r}: expected ray://HOST:PORT, HOST:PORT or auto")
        object.__setattr__(self, "address", address.strip())

    def processes(self, jobs: int) -> int:
        """Workers for ``jobs`` jobs: ``workers`` (0: all cores), at most one per job, at
        least one.

        Args:
            jobs: how many jobs are to run.

        Returns:
            The number of worker processes (or local Ray CPUs) to use.
        """
        return min(self.workers or os.cpu_count() or 1, max(1, jobs))

    def options(self) -> dict[str, Any]:
        """The keyword options the backend takes beyond ``workers`` (Ray: ``address``,
        ``pip``; local: none)."""
        if self.backend != "ray":
            return {}
        return {"address": self.address, "pip": self.ray_pip}


__all__ = ["Execution"]
