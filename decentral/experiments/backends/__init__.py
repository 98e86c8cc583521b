"""Where a sweep's episodes run: a backend runs
:func:`decentral.experiments.jobs.run_spec` for specs.

A backend is a function ``run_specs(specs, finish, workers)`` that runs every spec and calls
``finish(row)`` in the calling process as each row arrives (that is where results are
written, so any backend resumes alike). It never raises for an episode: a failed episode,
or a worker that died, comes back as a failed row. Backends by name:

* ``local`` -- in this process (``workers <= 1``) or a spawned process pool
  (:mod:`decentral.experiments.backends.local`);
* ``ray`` -- Ray tasks, locally or on a cluster (:mod:`decentral.experiments.backends.ray`).
"""

from __future__ import annotations

import importlib
from collections.abc import Callable, Sequence
from typing import Any

from decentral.experiments.scenario import EpisodeSpec
from decentral.registry import Registry

Finish = Callable[[dict[str, Any]], None]
Backend = Callable[[Sequence[EpisodeSpec], Finish, int], None]

#: backend name -> the module whose ``run_specs`` it is (imported only when chosen)
BACKENDS: Registry[str] = Registry("backend")
BACKENDS.register("local", "decentral.experiments.backends.local")
BACKENDS.register("ray", "decentral.experiments.backends.ray")


def check_backend(name: str) -> str:
    """``name``, if a backend has it; else :class:`UnknownNameError` naming those accepted."""
    BACKENDS.get(name)
    return name


def get_backend(name: str) -> Backend:
    """The ``run_specs`` function of the backend called ``name``."""
    return importlib.import_module(BACKENDS.get(name)).run_specs


__all__ = ["BACKENDS", "Backend", "Finish", "check_backend", "get_backend"]
