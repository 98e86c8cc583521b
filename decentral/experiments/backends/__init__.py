"""Where jobs run: a backend runs :class:`~decentral.experiments.jobs.Job` objects.

A backend is a module with a function ``run_jobs(jobs, finish, workers, root, update,
**options)`` that runs every job (``job.run(scratch, report)``) and calls ``finish(job,
record)`` in the calling process as each record arrives (that is where records are written,
so any backend resumes alike). ``root`` is the folder the jobs' files belong under (a
backend whose workers write elsewhere brings the files back there); ``update``, when given,
is called here with what the jobs put in their ``report`` queue. It never raises for a job:
a failed job, or a worker that died, comes back as a failed record (``job.failed(reason)``).
Backends by name, each one module of this package (its name is the backend's):

* ``local`` -- in this process (``workers <= 1``) or a spawned process pool
  (:mod:`decentral.experiments.backends.local`);
* ``ray`` -- Ray tasks, locally or on a cluster (:mod:`decentral.experiments.backends.ray`).
"""

from __future__ import annotations

import importlib
import pkgutil
from collections.abc import Callable, Sequence
from typing import TYPE_CHECKING, Any, Protocol

from decentral.registry import Registry

if TYPE_CHECKING:  # the jobs' module imports the episode runner: not needed to pick a backend
    from decentral.experiments.jobs import Job

Finish = Callable[["Job", dict[str, Any]], None]
Update = Callable[[tuple[str, float, "float | None", str]], None]


class Backend(Protocol):
    """A backend's ``run_jobs`` (see the module docstring)."""

    def __call__(
        self,
        jobs: Sequence[Job],
        finish: Finish,
        workers: int,
        root: str | None = None,
        update: Update | None = None,
        **options: Any,
    ) -> None: ...


#: modules of this package that are not backends
_HELPERS = ("main_guard",)


def _backends() -> dict[str, str]:
    """Backend name -> its module: every module of this package but the helpers, so a new
    backend is one new file here (a module with ``run_jobs``)."""
    names = sorted(
        m.name for m in pkgutil.iter_modules(__path__)
        if not m.name.startswith("_") and m.name not in _HELPERS
    )  # fmt: skip
    return {name: f"{__name__}.{name}" for name in names}


#: backend name -> the module whose ``run_jobs`` it is (imported only when chosen)
BACKENDS: Registry[str] = Registry("backend")
for _name, _module in _backends().items():
    BACKENDS.register(_name, _module)
del _name, _module


def check_backend(name: str) -> str:
    """``name``, if a backend has it; else :class:`UnknownNameError` naming those accepted."""
    BACKENDS.get(name)
    return name


def get_backend(name: str) -> Backend:
    """The ``run_jobs`` function of the backend called ``name``."""
    return importlib.import_module(BACKENDS.get(name)).run_jobs


__all__ = ["BACKENDS", "Backend", "Finish", "Update", "check_backend", "get_backend"]
