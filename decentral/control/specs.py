"""Controllers by name: the :data:`CONTROLLERS` registry (the entry-point group
``decentral.controllers``), the spec grammar, and the teams specs build.

A controller spec is one of

* a registered name: ``ikpi-centralized``;
* an import path: ``package.module:Class`` (or a factory function);
* a per-agent mix: ``base=ikpi-base,arm=package.module:Class``;
* either of the first two with a run: ``NAME@RUN`` (e.g. one shipped seed of a trained
  policy, ``sarl@3``), for a factory that declares its runs (:func:`runs`).

A ``module:Class`` is imported as ``python -m`` would: the current directory is searched
first, so ``mymodule:MyController`` finds ``./mymodule.py`` from the ``decentral`` console
script too (the directory is on ``sys.path`` only for that import).

:func:`check_spec` checks a spec without building its controllers (a sweep checks every
spec before it starts); :func:`split_controllers` reads a list of specs, per-agent mixes
among them (``"ikpi-centralized;base=ikpi-base,arm=ikpi-arm"``).

An entry point may name a class or a factory; either returns a controller, or a list of
controllers that the core composes into a :class:`~decentral.control.interface.Team`. What it
drives is read without building it: a class's ``agents`` attribute, or the agents a
factory declares with :func:`drives`; one that declares nothing counts as driving every
agent.

A factory decorated with :func:`runs` is called with ``run="K"`` for ``NAME@K`` (and
without it for the plain name: its default run); a run it does not list is an
:class:`UnknownNameError` naming those it lists.
"""

from __future__ import annotations

import contextlib
import functools
from collections.abc import Callable, Iterable, Sequence
from typing import Any, TypeVar

from decentral.control.agents import AGENT_NAMES
from decentral.control.interface import Team, controller_label
from decentral.errors import ConfigError, UnknownNameError
from decentral.loader import load_attribute
from decentral.registry import CONTROLLER_GROUP, Registry

#: how a spec may name a controller beyond the registered names
IMPORT_PATH = "package.module:Class"
#: controller classes and factories by name: the ``decentral.controllers`` entry points,
#: scanned once per process (a scan costs 10-40 ms, and a sweep builds a team per episode)
CONTROLLERS: Registry[Callable[..., Any]] = Registry("controller", CONTROLLER_GROUP, (IMPORT_PATH,))


def available_controllers() -> dict[str, str]:
    """Registered controller names -> their import paths (scanned once per process; after
    installing a plug-in at run time, call ``available_controllers.cache_clear()``).

    Returns:
        ``{name: "package.module:Class"}`` in :meth:`Registry.names` order.
    """
    out = {}
    for name in CONTROLLERS.names():
        ep = CONTROLLERS.entry_point(name)
        obj = CONTROLLERS.registered.get(name)
        qualname = getattr(obj, "__qualname__", type(obj).__qualname__)
        out[name] = ep.value if ep else f"{obj.__module__}:{qualname}"
    return out


available_controllers.cache_clear = CONTROLLERS.rescan  # type: ignore[attr-defined]


F = TypeVar("F", bound=Callable[..., Any])


def drives(*agents: str) -> Callable[[F], F]:
    """Declare the agents the controllers a factory returns drive together (sets its
    ``agents`` attribute, as a controller class has one)::

        @drives("base", "arm")
        def my_pair():
            return [MyBase(), MyArm()]
    """
    unknown = [a for a in agents if a not in AGENT_NAMES]
    if not agents or unknown:
        raise ConfigError(
            f"drives() needs agent names out of {', '.join(AGENT_NAMES)}, got {agents!r}"
        )

    def declare(factory: F) -> F:
        factory.agents = tuple(agents)  # type: ignore[attr-defined]
        return factory

    return declare


def runs(lister: Callable[[], Sequence[str]], kind: str = "run") -> Callable[[F], F]:
    """Declare that a factory accepts ``run=`` (``NAME@RUN``) and which values: ``lister()``,
    read when a spec is checked, so what is installed now counts; ``kind`` names them in
    errors (``"shipped seed"``)."""

    def declare(factory: F) -> F:
        factory.runs = lister  # type: ignore[attr-defined]
        factory.run_kind = kind  # type: ignore[attr-defined]
        return factory

    return declare


def split_run(spec: str) -> tuple[str, str | None]:
    """``"sarl@3"`` -> ``("sarl", "3")``; ``"sarl"`` -> ``("sarl", None)``."""
    name, sep, run = spec.strip().rpartition("@")
    return (name.strip(), run.strip()) if sep else (spec.strip(), None)


def declared_runs(name: str) -> list[str]:
    """The runs the registered controller (or ``module:attr``) ``name`` declares
    (:func:`runs`), in its order; ``[]`` if it declares none or cannot load."""
    try:
        factory = _load_factory(name)
    except ConfigError:
        return []
    lister = getattr(factory, "runs", None)
    return [str(v) for v in lister()] if callable(lister) else []


def _check_run(name: str, factory: Callable[..., Any], run: str) -> None:
    lister = getattr(factory, "runs", None)
    if not callable(lister):
        raise ConfigError(f"controller {name!r} declares no runs; use it as {name!r}, no '@'")
    accepted = [str(v) for v in lister()]
    if run not in accepted:
        kind = getattr(factory, "run_kind", "run")
        raise UnknownNameError(kind, f"{name}@{run}", [f"{name}@{v}" for v in accepted])


@functools.cache
def declared_agents(spec: str) -> tuple[str, ...]:
    """The agents the registered controller (or ``module:attr``) ``spec`` drives, as it
    declares them, without building it; every agent if it declares none or cannot load."""
    try:
        factory = _load_factory(split_run(spec)[0])
    except ConfigError:
        return AGENT_NAMES
    agents = getattr(factory, "agents", AGENT_NAMES)
    if isinstance(agents, str) or not isinstance(agents, (tuple, list)):
        return AGENT_NAMES  # e.g. a property: known only once built
    return tuple(agents)


@functools.cache
def variant_of(spec: str) -> str | None:
    """The controller a registered teaching variant varies (its ``variant_of`` attribute),
    or None. ``"*"`` leaves variants out: they are there to show a mechanism, not to
    compete; name them to run them."""
    try:
        factory = _load_factory(split_run(spec)[0])
    except ConfigError:
        return None
    parent = getattr(factory, "variant_of", None)
    return parent if isinstance(parent, str) else None


def _load_factory(spec: str) -> Callable[..., Any]:
    if ":" in spec:
        return load_attribute(spec, "controller")
    return CONTROLLERS.get(spec)


def _instances(spec: str, params: dict[str, Any]) -> list[Any]:
    name, run = split_run(spec)
    factory = _load_factory(name)
    if run is not None:
        _check_run(name, factory, run)
        params = {**params, "run": run}
    try:
        made = factory(**params)
    except TypeError as exc:
        raise ConfigError(f"controller {spec!r} does not accept {params}: {exc}") from exc
    made = list(made) if isinstance(made, (list, tuple)) else [made]
    for m in made:
        if not hasattr(m, "name"):
            with contextlib.suppress(AttributeError):
                m.name = spec
    return made


def _mix_parts(spec: str) -> list[tuple[str, str]]:
    """``"base=A,arm=B"`` -> ``[("base", "A"), ("arm", "B")]``; a bad part is a ConfigError."""
    parts = []
    for part in spec.split(","):
        agent, sep, sub = part.partition("=")
        agent, sub = agent.strip(), sub.strip()
        if not sep or agent not in AGENT_NAMES or not sub:
            raise ConfigError(
                f"bad per-agent spec {part.strip()!r} in {spec!r}; expected AGENT=CONTROLLER "
                f"with AGENT in {', '.join(AGENT_NAMES)}"
            )
        parts.append((agent, sub))
    return parts


def check_spec(spec: Any) -> str:
    """Check a controller spec without building any controller; return it stripped.

    Accepted: a registered name, an importable ``module:attr``, or a per-agent mix whose
    parts are such specs, each declaring the agent it is given (:func:`declared_agents`),
    that together drive every agent. Anything else is a :class:`ConfigError` naming what
    is accepted."""
    if not isinstance(spec, str):
        raise ConfigError(
            f"controller {spec!r} is a {type(spec).__name__}; a spec is a string: a registered "
            "name, package.module:Class, or base=NAME,arm=NAME"
        )
    spec = spec.strip()
    if not spec:
        raise ConfigError("empty controller spec; give a name, module:Class or base=...,arm=...")
    if "=" not in spec:
        _check_single(spec)
        return spec
    covered: list[str] = []
    for agent, sub in _mix_parts(spec):
        if "=" in sub or "," in sub:
            raise ConfigError(f"bad per-agent spec {agent}={sub!r} in {spec!r}")
        _check_single(sub)
        if agent not in declared_agents(sub):
            raise ConfigError(
                f"{sub!r} does not drive agent {agent!r} (it drives "
                f"{', '.join(declared_agents(sub))}); in {spec!r}"
            )
        covered.append(agent)
    missing = [a for a in AGENT_NAMES if a not in covered]
    if missing:
        raise ConfigError(
            f"per-agent spec {spec!r} gives no controller for {', '.join(missing)}; "
            f"expected {','.join(f'{a}=NAME' for a in AGENT_NAMES)}"
        )
    return spec


def _check_single(spec: str) -> None:
    name, run = split_run(spec)
    if ":" not in name and name not in CONTROLLERS:
        raise CONTROLLERS.unknown(name)
    if ":" in name or run is not None:
        factory = _load_factory(name)  # imports the module: builds nothing
        if run is not None:
            _check_run(name, factory, run)


def split_controllers(values: str | Iterable[str] | None) -> list[str] | None:
    """Controller specs from one or more list strings, in order, duplicates kept once.

    Specs are separated by ``;`` or ``,``; consecutive ``AGENT=CONTROLLER`` parts form one
    per-agent mix, and a part naming an agent the current mix has already starts a new one::

        "ikpi-centralized,base=ikpi-base,arm=mpc-arm,sarl"
        -> ["ikpi-centralized", "base=ikpi-base,arm=mpc-arm", "sarl"]
    """
    if values is None:
        return None
    if isinstance(values, str):
        values = [values]
    out: list[str] = []

    def add(spec: str) -> None:
        if spec and spec not in out:
            out.append(spec)

    for value in values:
        for chunk in value.split(";"):
            mix: list[tuple[str, str]] = []
            for token in (t.strip() for t in chunk.split(",")):
                if not token:
                    continue
                agent, sep, sub = token.partition("=")
                if not sep:
                    add(",".join(f"{a}={c}" for a, c in mix))
                    mix = []
                    add(token)
                    continue
                if any(agent.strip() == a for a, _ in mix):
                    add(",".join(f"{a}={c}" for a, c in mix))
                    mix = []
                mix.append((agent.strip(), sub.strip()))
            add(",".join(f"{a}={c}" for a, c in mix))
    return out or None


def build_team(spec: str, **params: Any) -> Team:
    """A ready-to-run team from a controller spec (see the module docstring).

    Args:
        spec: a registered name (``ikpi-centralized``, ``sarl@3``), ``module:Class``, or a
            per-agent mix ``base=A,arm=B``.
        **params: keyword arguments for the controllers' constructors.

    Returns:
        The :class:`~decentral.control.interface.Team` driving every agent once.

    Raises:
        ConfigError: an empty or malformed spec, or a mix where a part drives no such agent.
        UnknownNameError: a name no registry and no import path knows.
    """
    spec = spec.strip()
    if not spec:
        raise ConfigError("empty controller spec; give a name, module:Class or base=...,arm=...")
    if "=" in spec:
        controllers = []
        for agent, sub in _mix_parts(spec):
            made = _instances(sub, params)
            picked = [c for c in made if agent in getattr(c, "agents", ())]
            if not picked:
                labels = ", ".join(controller_label(c) for c in made)
                raise ConfigError(f"{sub!r} ({labels}) does not drive agent {agent!r}")
            controllers.extend(c for c in picked if c not in controllers)
        return Team(controllers, name=spec)
    return Team(_instances(spec, params), name=spec)
