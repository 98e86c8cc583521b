"""Run jobs as Ray tasks, locally or on a cluster (``pip install 'decentral[ray]'``).

:func:`run_jobs` runs each :class:`~decentral.experiments.jobs.Job` as one task and hands
each record to ``finish`` in the driver as soon as it arrives, so records are written (and
a run is resumable) exactly as with the local process pool. A job that writes files runs
in a scratch folder on its worker (:func:`in_scratch`); they come back under the driver's
folder (:func:`bring_back`) before its record is finished.

Without an address a local Ray is started for the run (the workers share this machine's
Python). With one (``address``, or ``RAY_ADDRESS`` set), the tasks go to that cluster and
the workers get what they need through Ray's ``runtime_env`` (:func:`runtime_env`), so a
node needs only Python and Ray:

* ``py_modules``: decentral itself, as this process imports it (its folder with the
  ``controllers``, ``learned`` and ``scenarios`` subpackages in place, whether it is
  installed or runs from a checkout); every module outside decentral that the episodes
  (the jobs' ``spec``) name -- the ``module`` of a ``module:Class`` controller, the
  module of a registered controller or simulator that another distribution provides, the
  module of a fault class of a condition -- as its top-level package folder or its
  ``.py`` file; and the entry points (a minimal ``*.dist-info``) of decentral and of each
  such distribution, so that registered names resolve on the workers too;
* ``pip`` (``pip=True``, the default): the requirements of decentral (with the extras
  the jobs name in their ``extras``) and of those distributions, pinned to the versions
  installed here, so the workers compute with the same libraries (a node that has them
  already installs nothing).

Scenario files need nothing: they are parsed into the specs, which travel with the tasks.
"""

from __future__ import annotations

import contextlib
import importlib
import importlib.util
import logging
import os
import re
import shutil
import sys
import tempfile
from collections.abc import Callable, Iterator, Sequence
from importlib.metadata import Distribution, PackageNotFoundError, entry_points, version
from importlib.metadata import distribution as _distribution
from importlib.metadata import packages_distributions as _packages_distributions
from pathlib import Path
from typing import Any

from decentral.errors import ConfigError
from decentral.experiments.backends import Finish, Update
from decentral.experiments.backends.local import drain, run_job
from decentral.experiments.jobs import Job
from decentral.experiments.scenario import EpisodeSpec
from decentral.registry import CONTROLLER_GROUP, SIMULATOR_GROUP

#: files never shipped from a package folder
EXCLUDES = ["__pycache__", "*.pyc", "*.egg-info", ".git"]
_IGNORE = shutil.ignore_patterns(*EXCLUDES)
#: decentral's subpackages that a checkout keeps in top-level folders (see _source_tree)
_SUBPACKAGES = ("controllers", "learned", "scenarios")
#: distributions never pinned: the cluster's Ray must be the driver's already
_NOT_PINNED = {"ray", "decentral"}


def _import_ray() -> Any:
    try:
        import ray
    except ImportError:
        raise ConfigError(
            "ray is not installed; pip install 'decentral[ray]' (or pip install ray), "
            "or use the local process pool"
        ) from None
    return ray


def _normalize(name: str) -> str:
    return re.sub(r"[-_.]+", "-", name).lower()


def _controller_parts(spec: str) -> list[str]:
    """The controller names of a spec: mixes split, a run (``NAME@RUN``) dropped."""
    parts = [spec] if "=" not in spec else [part.partition("=")[2] for part in spec.split(",")]
    return [part.strip().partition("@")[0].strip() for part in parts]


def _entry_point(group: str, name: str) -> Any:
    return next((ep for ep in entry_points(group=group) if ep.name == name), None)


def _needs(specs: Sequence[EpisodeSpec]) -> tuple[list[str], list[Distribution]]:
    """``(modules, distributions)`` the episodes name beyond the standard library: the
    modules of their controllers, simulators and fault classes, and the distributions whose
    entry points registered them."""
    modules: list[str] = []
    dists: list[Distribution] = []

    def add_entry_point(ep: Any) -> None:
        modules.append(ep.value.partition(":")[0].strip())
        if getattr(ep, "dist", None) is not None:
            dists.append(ep.dist)

    for controller in dict.fromkeys(s.controller for s in specs):
        for part in _controller_parts(controller):
            if ":" in part:
                modules.append(part.partition(":")[0])
            elif (ep := _entry_point(CONTROLLER_GROUP, part)) is not None:
                add_entry_point(ep)
    for dynamics in dict.fromkeys(s.dynamics for s in specs):
        if (ep := _entry_point(SIMULATOR_GROUP, dynamics)) is not None:
            add_entry_point(ep)
    for spec in specs:
        if spec.condition_def is not None:
            modules.append(type(spec.condition_def).__module__)
            modules.extend(type(f).__module__ for f in spec.condition_def.faults)
        modules.extend(type(o).__module__ for o in spec.observation_sets or ())
    return list(dict.fromkeys(modules)), dists


def _module_paths(top: str) -> list[Path]:
    """The folder(s) of package ``top``, or its ``.py`` file; ``[]`` if it is neither (an
    extension module: it comes with its distribution through pip)."""
    from decentral.loader import import_from_cwd  # the way check_spec imported it

    try:
        module = sys.modules.get(top) or import_from_cwd(top)
    except ImportError as exc:
        raise ConfigError(f"cannot ship module {top!r} to the Ray workers: {exc}") from None
    if hasattr(module, "__path__"):
        return [Path(p).resolve() for p in module.__path__]
    origin = getattr(module, "__file__", None)
    return [Path(origin).resolve()] if origin and origin.endswith(".py") else []


def _stage_decentral(stage: Path) -> Path:
    """decentral as an installed package lays it out: its folder, with the subpackages a
    checkout keeps in top-level folders copied in (no ``__pycache__``)."""
    import decentral

    root = Path(decentral.__file__).resolve().parent
    target = stage / "decentral"
    shutil.copytree(root, target, ignore=_IGNORE)
    for sub in _SUBPACKAGES:
        found = importlib.util.find_spec(f"decentral.{sub}")
        if found is None or not found.submodule_search_locations:
            continue
        where = Path(next(iter(found.submodule_search_locations))).resolve()
        if where != root / sub:
            shutil.copytree(where, target / sub, ignore=_IGNORE, dirs_exist_ok=True)
    return target


def _stage_metadata(dist: Distribution, stage: Path) -> Path:
    """A minimal ``NAME-VERSION.dist-info`` for ``dist``: its name, version and entry
    points, which is what the workers need to resolve registered names."""
    name = dist.metadata["Name"]
    folder = stage / "metadata" / f"{re.sub(r'[-_.]+', '_', name)}-{dist.version}.dist-info"
    folder.mkdir(parents=True)
    (folder / "METADATA").write_text(
        f"Metadata-Version: 2.1\nName: {name}\nVersion: {dist.version}\n"
    )
    points = dist.read_text("entry_points.txt")
    if points:
        (folder / "entry_points.txt").write_text(points)
    return folder


_REQUIREMENT = re.compile(r"\s*([A-Za-z0-9][A-Za-z0-9._-]*)\s*(\[[^\]]*\])?\s*([^;]*)(;.*)?$")


_EXTRA = re.compile(r"""extra\s*==\s*['"]([^'"]+)['"]""")


def _own_extras(dist: Distribution, extras: Sequence[str]) -> set[str]:
    """``extras`` and the extras of ``dist`` they name in turn (``marl = ["decentral[x]"]``)."""
    own, wanted, grew = _normalize(dist.metadata["Name"]), set(extras), True
    while grew:
        grew = False
        for requirement in dist.requires or ():
            match = _REQUIREMENT.match(requirement)
            extra = _EXTRA.search(match[4] or "") if match else None
            if extra and extra[1] in wanted and match[2] and _normalize(match[1]) == own:
                named = {e.strip() for e in match[2].strip("[]").split(",")} - wanted
                wanted |= named
                grew = grew or bool(named)
    return wanted


def _pins(dists: Sequence[Distribution], extras: Sequence[str] = ()) -> list[str]:
    """``name==version`` for every requirement of ``dists`` installed here: the base ones
    and those of the named ``extras`` (requirements not installed here are not pinned)."""
    pins: dict[str, str] = {}
    for dist in dists:
        wanted = _own_extras(dist, extras)
        for requirement in dist.requires or ():
            match = _REQUIREMENT.match(requirement)
            if not match:
                continue
            extra = _EXTRA.search(match[4] or "")
            if extra and extra[1] not in wanted:
                continue
            name = match[1]
            if _normalize(name) in _NOT_PINNED:
                continue
            with contextlib.suppress(PackageNotFoundError):
                pins.setdefault(_normalize(name), f"{name}=={version(name)}")
    return sorted(pins.values())


def _pip_options(pins: Sequence[str]) -> list[str]:
    """pip's options for ``pins``: PyTorch's own index for a local build (``+cpu``)."""
    options = ["--disable-pip-version-check", "--no-cache-dir"]
    for pin in pins:
        name, _, pinned = pin.partition("==")
        label = pinned.partition("+")[2]
        if label and _normalize(name) in ("torch", "torchvision", "torchaudio"):
            url = f"https://download.pytorch.org/whl/{label}"
            if url not in options:
                options += ["--extra-index-url", url]
    return options


def _distributions_of(top: str) -> list[Distribution]:
    names = _packages_distributions().get(top, [])
    found = []
    for name in dict.fromkeys(names):
        with contextlib.suppress(PackageNotFoundError):
            found.append(_distribution(name))
    return found


def build_runtime_env(
    specs: Sequence[EpisodeSpec],
    stage: str | Path,
    pip: bool = True,
    extras: Sequence[str] = (),
) -> dict[str, Any]:
    """The ``runtime_env`` that gives Ray workers on other machines what ``specs`` need
    (see the module docstring), with the requirements of decentral's ``extras`` too (e.g.
    ``"marl"`` for the observability sweep's benchmark tasks); the folders it ships are
    staged under ``stage``, which must outlive the ``ray.init`` that uploads them."""
    stage = Path(stage)
    stdlib = set(getattr(sys, "stdlib_module_names", ())) | set(sys.builtin_module_names)
    modules, dists = _needs(specs)
    dists = [_distribution("decentral"), *dists]
    shipped: list[Path] = [_stage_decentral(stage)]
    for top in dict.fromkeys(m.split(".")[0] for m in modules):
        if top in ("decentral", "__main__", "builtins") or top in stdlib:
            continue  # __main__: cloudpickle sends its classes by value
        shipped.extend(p for p in _module_paths(top) if p not in shipped)
        dists.extend(_distributions_of(top))
    unique: dict[str, Distribution] = {}
    for dist in dists:
        unique.setdefault(_normalize(dist.metadata["Name"]), dist)
    metadata = [_stage_metadata(d, stage) for d in unique.values()]
    env: dict[str, Any] = {
        "py_modules": [str(p) for p in [*shipped, *metadata]],
        "excludes": list(EXCLUDES),
    }
    pins = _pins(list(unique.values()), extras) if pip else []
    if pins:
        env["pip"] = {
            "packages": pins,
            "pip_check": False,
            "pip_install_options": _pip_options(pins),
        }
    return env


@contextlib.contextmanager
def runtime_env(
    specs: Sequence[EpisodeSpec], pip: bool = True, extras: Sequence[str] = ()
) -> Iterator[dict[str, Any]]:
    """:func:`build_runtime_env` in a temporary folder removed on exit. For a Ray you
    connect yourself: ``with runtime_env(specs) as env: ray.init(address, runtime_env=env)``."""
    with tempfile.TemporaryDirectory(prefix="decentral-ray-") as stage:
        yield build_runtime_env(specs, stage, pip, extras)


def _first_line(exc: BaseException) -> str:
    text = " ".join(f"{type(exc).__name__}: {exc}".split())
    return text[:500]


def run_jobs(
    jobs: Sequence[Job],
    finish: Finish,
    workers: int | None = None,
    root: str | None = None,
    update: Update | None = None,
    address: str | None = None,
    pip: bool = True,
) -> None:
    """Run every job as a Ray task; call ``finish(job, record)`` in the driver as records
    arrive (a job's files first brought back under ``root``), ``update`` with the jobs'
    progress reports.

    With ``address`` (``"ray://head:10001"`` through Ray Client, ``"head:6379"`` or
    ``"auto"`` from a cluster node), or ``RAY_ADDRESS`` set, the tasks go to that cluster
    and ``workers`` is not used (the cluster's CPUs are); the workers get decentral, the
    plug-ins the jobs' episodes name and (``pip``) their pinned requirements through Ray's
    ``runtime_env`` (see the module docstring). Otherwise a local Ray with ``workers``
    CPUs (default: all) is started for the run. Either way Ray is shut down afterwards if
    this call started it; a Ray already initialised by the caller is used as it is (give
    it :func:`runtime_env` yourself). A task whose worker died comes back as a failed
    record.
    """
    if not jobs:
        return
    extras = tuple(dict.fromkeys(e for job in jobs for e in getattr(job, "extras", ())))
    with session(_specs(jobs), workers, address, pip, extras) as ray:
        _drain(ray, jobs, finish, root, update)


def _specs(jobs: Sequence[Job]) -> list[EpisodeSpec]:
    """The episode specs of ``jobs`` (their ``spec``): what names the plug-ins to ship."""
    return [spec for job in jobs if isinstance(spec := getattr(job, "spec", None), EpisodeSpec)]


@contextlib.contextmanager
def session(
    specs: Sequence[EpisodeSpec],
    workers: int | None = None,
    address: str | None = None,
    pip: bool = True,
    extras: Sequence[str] = (),
) -> Iterator[Any]:
    """The ``ray`` module, connected as :func:`run_jobs` describes (a cluster at
    ``address`` or ``RAY_ADDRESS`` with the runtime_env ``specs`` and decentral's
    ``extras`` need, else a local Ray of ``workers`` CPUs) and shut down on exit if this
    call started it; a Ray the caller initialised is used as it is."""
    ray = _import_ray()
    address = address or os.environ.get("RAY_ADDRESS") or None
    with contextlib.ExitStack() as stack:
        if not ray.is_initialized():
            try:
                if address is not None:
                    env = stack.enter_context(runtime_env(specs, pip, extras))
                    ray.init(
                        address=address,
                        runtime_env=env,
                        log_to_driver=False,
                        logging_level=logging.WARNING,  # not a line per uploaded package
                    )
                else:
                    ray.init(num_cpus=workers, include_dashboard=False, log_to_driver=False)
            except ConfigError:
                raise
            except Exception as exc:
                where = f"at {address!r}" if address else "locally"
                raise ConfigError(f"could not start Ray {where}: {_first_line(exc)}") from None
            stack.callback(ray.shutdown)
        yield ray


def _drain(
    ray: Any, jobs: Sequence[Job], finish: Finish, root: str | None, update: Update | None
) -> None:
    report = None
    if update is not None:
        from ray.util.queue import Queue

        report = Queue()
    if root is None:  # the jobs write no files
        task = ray.remote(num_cpus=1, max_retries=0)(run_job)
        pending = {task.remote(job, None, report): job for job in jobs}
    else:
        task = ray.remote(num_cpus=1, max_retries=0)(in_scratch)
        pending = {task.remote(_run_in, job, report): job for job in jobs}
    setup_error = ray.exceptions.RuntimeEnvSetupError
    while pending:
        done, _ = ray.wait(list(pending), num_returns=1, timeout=0.5 if update else None)
        drain(report, update)
        for ref in done:
            job = pending.pop(ref)
            try:
                answer = ray.get(ref)
            except setup_error as exc:  # every task would fail alike: stop, one line
                for other in pending:
                    ray.cancel(other)
                raise ConfigError(
                    "Ray could not set up the workers' environment (finished jobs are "
                    f"kept): {_first_line(exc)}"
                ) from None
            except ray.exceptions.RayError as exc:  # its worker died (killed, out of memory)
                record = job.failed(f"ray worker crashed: {_first_line(exc)}")
            else:
                record = answer if root is None else bring_back(answer, root)
            # anything else (the connection to the cluster lost) ends the run: the records
            # written so far are kept, and running it again resumes it
            finish(job, record)


def _run_in(scratch: str, job: Job, report: Any) -> dict[str, Any]:
    """``job.run(scratch, report)``, for :func:`in_scratch`."""
    return job.run(scratch, report)


def in_scratch(fn: Callable[..., Any], *args: Any) -> tuple[Any, str, dict[str, bytes]]:
    """Run ``fn(folder, *args)`` with a fresh scratch ``folder`` (on the worker) and return
    ``(result, folder, files)``: every file written there (relative path -> bytes), the
    folder removed. A cluster's workers write on their own disks; :func:`bring_back` puts
    what they wrote where the driver wants it."""
    with tempfile.TemporaryDirectory(prefix="decentral-job-") as scratch:
        result = fn(scratch, *args)
        root = Path(scratch)
        files = {
            p.relative_to(root).as_posix(): p.read_bytes()
            for p in sorted(root.rglob("*"))
            if p.is_file()
        }
    return result, scratch, files


def bring_back(answer: tuple[Any, str, dict[str, bytes]], out: str | Path) -> Any:
    """Write the files of an :func:`in_scratch` answer under ``out`` and return its
    result, the scratch folder's path replaced by ``out`` in the result's strings and in
    the text files (a summary naming its checkpoint names it under ``out``)."""
    result, scratch, files = answer
    out = Path(out)
    old, new = scratch.encode(), str(out).encode()
    for relative in sorted(files):
        data = files[relative]
        if old in data:
            with contextlib.suppress(UnicodeDecodeError):
                data.decode("utf-8")  # text only: a binary file keeps its bytes
                data = data.replace(old, new)
        path = out / relative
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_bytes(data)
    return _rebased(result, scratch, str(out))


def _rebased(value: Any, old: str, new: str) -> Any:
    if isinstance(value, str):
        return value.replace(old, new)
    if isinstance(value, dict):
        return {k: _rebased(v, old, new) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return type(value)(_rebased(v, old, new) for v in value)
    return value


__all__ = ["bring_back", "build_runtime_env", "in_scratch", "run_jobs", "runtime_env", "session"]
