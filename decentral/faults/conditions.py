"""Fault injection as data: a condition is a named tuple of composable faults.

Each fault declares what it does -- the hooks and declarations of
:class:`~decentral.faults.base.Fault`: agents dropped, joints locked, the start moved,
commands filtered, signals corrupted, bodies pushed, what stays reachable -- and everything
that needs to know reads the declaration: the pipeline
(:class:`decentral.episode.world.World`), the batched training model and the geometric
optimum (:mod:`decentral.task.optimum`).

A condition is named by

* a registered name: the built-in ones, and those registered with :func:`register_condition`;
* an entry point of the group ``decentral.conditions`` (``NAME = "package.module:OBJ"``,
  ``OBJ`` a :class:`Condition`; loaded on first use);
* an import path ``package.module:NAME`` naming a :class:`Condition`; ``./module.py`` is
  found as controllers' ``module:Class`` are (:mod:`decentral.loader`).

Compose conditions with ``+``; give a family its severity in parentheses and any term a
window in time with ``@`` (:mod:`decentral.faults.syntax`, :data:`FAMILIES`)::

    get_condition("disabled_arm+sensor_noise")
    get_condition("nominal+mypkg.faults:speed_cap")
    get_condition("weak_arm(0.5)@3+latency")     # scale 0.5 from t = 3 s on
    get_condition("disabled_base@1-4")           # intermittent: inside [1, 4) s

A condition's :attr:`~Condition.fingerprint` hashes its faults' types and fields: it is part
of an episode's key, so a changed condition is run again, never resumed.

To add a fault, subclass :class:`Fault` (a frozen dataclass) and override what it changes.
"""

from __future__ import annotations

import dataclasses
from collections import deque
from collections.abc import Mapping
from dataclasses import dataclass
from types import MappingProxyType
from typing import Any

import numpy as np

from decentral.control.agents import AGENT_NAMES, AGENTS
from decentral.errors import ConfigError
from decentral.faults.base import CommandFilter, Fault, InitialState, check_agent
from decentral.faults.reachable import ReachEffect, of_faults
from decentral.faults.syntax import FORMS, Family, Term, parse_term, split_terms
from decentral.faults.timed import BaseDrift, SensorBias, Windowed
from decentral.fingerprint import canonical, fingerprint
from decentral.loader import load_attribute
from decentral.registry import CONDITION_GROUP, Registry
from decentral.robot import limits, spec


@dataclass(frozen=True)
class DisableAgent(Fault):
    """The agent's commands are dropped: its joints hold their current pose."""

    agent: str

    def __post_init__(self) -> None:
        check_agent(self.agent)

    @property
    def disabled_agents(self) -> frozenset[str]:  # type: ignore[override]
        return frozenset({self.agent})

    def reach(self) -> ReachEffect:
        return ReachEffect.removing_agent(self.agent)


@dataclass(frozen=True)
class PerturbArmStart(Fault):
    """Arm joints start at home + ``magnitude * u``, ``u ~ U[-1, 1]^7`` (seeded), in limits."""

    magnitude: float = 0.5  # rad

    def initial_state(self, state: InitialState, rng: np.random.Generator) -> InitialState:
        offset = self.magnitude * rng.uniform(-1.0, 1.0, size=state.arm_q.shape)
        return InitialState(state.base_pose, limits.LIMITS.clip_arm_position(state.arm_q + offset))

    def reach(self) -> ReachEffect:
        return ReachEffect.unchanged()  # the optimum is taken from the moved start


@dataclass(frozen=True)
class RandomBaseStart(Fault):
    """The base starts off the origin: ``x, y ~ U[-radius, radius]`` [m] added to the start,
    its yaw set to ``U[-pi, pi)`` (seeded). A centralized controller sees it in ``base_pose``;
    a decentralized arm knows it only through the declared prior ``base_start``."""

    radius: float = 1.0  # m

    def __post_init__(self) -> None:
        if not self.radius >= 0.0:
            raise ConfigError(f"RandomBaseStart radius {self.radius} m; accepted: >= 0")

    def initial_state(self, state: InitialState, rng: np.random.Generator) -> InitialState:
        x, y = state.base_pose[:2] + self.radius * rng.uniform(-1.0, 1.0, size=2)
        pose = np.array([x, y, rng.uniform(-np.pi, np.pi)])
        return InitialState(pose, state.arm_q)

    def reach(self) -> ReachEffect:
        return ReachEffect.unchanged()  # the optimum is taken from the moved start


@dataclass(frozen=True)
class LockJoint(Fault):
    """One arm joint (0-based index) is stuck at its initial angle."""

    joint: int

    def __post_init__(self) -> None:
        if not 0 <= self.joint < len(spec.ARM_JOINTS):
            raise ConfigError(f"LockJoint index {self.joint} out of range; accepted: 0..6")

    @property
    def locked_arm_joints(self) -> frozenset[int]:  # type: ignore[override]
        return frozenset({self.joint})

    def reach(self) -> ReachEffect:
        return ReachEffect.removing(f"arm_{self.joint}")


@dataclass(frozen=True)
class SensorNoise(Fault):
    """Gaussian noise of ``std`` on the named signals every control step."""

    std: float = 0.01
    signals: tuple[str, ...] = ("base_pose", "ee_pos", "arm_q")

    def observe(self, signals: dict[str, np.ndarray], rng: np.random.Generator) -> None:
        for name in self.signals:
            signals[name] = signals[name] + rng.normal(0.0, self.std, signals[name].shape)

    def reach(self) -> ReachEffect:
        return ReachEffect.unchanged()  # the controllers see worse, the robot reaches as far


@dataclass(frozen=True)
class Push(Fault):
    """A constant world-frame force on ``body`` during ``[start, start + duration)``.

    The default pushes the hand sideways: the base's wheels (stiff servos, no side slip)
    would shrug off a push on the chassis.
    """

    force: tuple[float, float, float] = (0.0, 60.0, 0.0)
    start: float = 5.0
    duration: float = 0.5
    body: str = "panda_hand"

    def external_force(self, time: float) -> np.ndarray | None:
        if self.start <= time < self.start + self.duration:
            return np.asarray(self.force, dtype=float)
        return None

    def reach(self) -> ReachEffect:
        return ReachEffect.unchanged()  # a push ends; the time after it is unlimited


@dataclass(frozen=True)
class ScaleCommands(Fault):
    """A weakened actuator: the agent's commands arrive multiplied by ``factor``. Above 0
    its reachable set is unchanged, so is the geometric optimum (it only gets there slower);
    at 0 the agent is as good as disabled."""

    agent: str
    factor: float = 0.3

    def __post_init__(self) -> None:
        check_agent(self.agent)
        if not 0.0 <= self.factor <= 1.0:
            raise ConfigError(f"ScaleCommands factor {self.factor}; accepted: 0 <= factor <= 1")

    def filter_commands(self, commands, time):
        if self.agent not in commands:
            return commands
        return {**commands, self.agent: self.factor * np.asarray(commands[self.agent])}

    def reach(self) -> ReachEffect:
        if self.factor == 0.0:
            return ReachEffect.removing_agent(self.agent)
        return ReachEffect.unchanged()


@dataclass(frozen=True)
class DelayCommands(Fault):
    """The agent's commands are applied ``delay`` seconds late (whole control steps); until
    the first one arrives the agent holds still. The geometric optimum is unchanged."""

    agent: str
    delay: float = 0.25

    def __post_init__(self) -> None:
        check_agent(self.agent)
        if not 0.0 <= self.delay <= 10.0:
            raise ConfigError(f"DelayCommands delay {self.delay} s; accepted: 0 to 10 s")

    def command_filter(self, control_dt: float) -> CommandFilter:
        steps = round(self.delay / control_dt)
        size = AGENTS[self.agent].command_size
        queue: deque[np.ndarray] = deque([np.zeros(size)] * steps)

        def delayed(commands, time):
            if self.agent not in commands or steps == 0:
                return commands
            queue.append(np.array(commands[self.agent], dtype=float))
            return {**commands, self.agent: queue.popleft()}

        return delayed

    def reach(self) -> ReachEffect:
        return ReachEffect.unchanged()


@dataclass(frozen=True)
class Latency(Fault):
    """A control latency: every agent's commands arrive ``steps`` whole control steps late
    (the link between controllers and robot; until the first arrives the robot holds
    still). Unlike :class:`DelayCommands` it is counted in steps, so it means the same link
    at any control rate, and it delays every agent."""

    steps: int = 1

    def __post_init__(self) -> None:
        if isinstance(self.steps, bool) or not isinstance(self.steps, int):
            raise ConfigError(f"Latency steps {self.steps!r}; accepted: an int 0..100")
        if not 0 <= self.steps <= 100:
            raise ConfigError(f"Latency steps {self.steps}; accepted: 0..100 control steps")

    def command_filter(self, control_dt: float) -> CommandFilter:
        still = {agent: np.zeros(AGENTS[agent].command_size) for agent in AGENT_NAMES}
        queue: deque[Mapping[str, np.ndarray]] = deque([still] * self.steps)

        def late(commands, time):
            if self.steps == 0:
                return commands
            queue.append({k: np.array(v, dtype=float) for k, v in commands.items()})
            return queue.popleft()

        return late

    def reach(self) -> ReachEffect:
        return ReachEffect.unchanged()


@dataclass(frozen=True)
class StuckYaw(Fault):
    """The base's yaw-rate command is dropped: it drives along its start heading only."""

    def filter_commands(self, commands, time):
        if "base" not in commands:
            return commands
        base = np.array(commands["base"], dtype=float)
        base[1] = 0.0  # (v, yaw rate)
        return {**commands, "base": base}

    def reach(self) -> ReachEffect:
        return ReachEffect.removing("base_yaw")


@dataclass(frozen=True)
class Condition:
    """A named set of faults an episode runs under; ``a + b`` runs both sets.

    Attributes:
        name: the name episodes and results use (``"disabled_arm"``, ``"weak_arm(0.5)"``).
        faults: the faults, applied in this order.
        description: one line for listings and reports.
    """

    name: str
    faults: tuple[Fault, ...] = ()
    description: str = ""

    @property
    def disabled_agents(self) -> frozenset[str]:
        return frozenset().union(*(f.disabled_agents for f in self.faults))

    @property
    def locked_arm_joints(self) -> frozenset[int]:
        return frozenset().union(*(f.locked_arm_joints for f in self.faults))

    @property
    def reach(self) -> ReachEffect | None:
        """What the faults together leave reachable, or None if one declares nothing
        (:meth:`Fault.reach`); dropped agents and locked joints always count."""
        return of_faults(self.faults)

    @property
    def undeclared(self) -> tuple[Fault, ...]:
        """The faults that declare no effect on reach (they make the optimum unknown)."""
        return tuple(f for f in self.faults if f.reach() is None)

    def __add__(self, other: Condition) -> Condition:
        return Condition(
            f"{self.name}+{other.name}",
            self.faults + other.faults,
            "; ".join(d for d in (self.description, other.description) if d),
        )

    def definition(self) -> list[dict[str, Any]]:
        """The faults as JSON data: each one's type and fields, and what it declares (a
        plain :class:`Fault` subclass may declare ``disabled_agents`` as a class attribute)."""
        return [
            {
                "fault": canonical(f),
                "disabled_agents": sorted(f.disabled_agents),
                "locked_arm_joints": sorted(f.locked_arm_joints),
                "body": f.body,
            }
            for f in self.faults
        ]

    @property
    def fingerprint(self) -> str:
        """A digest of :meth:`definition`: the same in every process and on every machine;
        the name and description are not part of it."""
        return fingerprint(self.definition())


#: how the argument of :func:`get_condition` may name a condition beyond the listed names
IMPORT_PATH = "package.module:NAME"
#: conditions by name: the built-in ones, those of :func:`register_condition`, then the
#: ``decentral.conditions`` entry points (scanned on first use; one reusing a registered name
#: is left out with a warning)
CONDITION_REGISTRY: Registry[Condition] = Registry("condition", CONDITION_GROUP, (IMPORT_PATH,))
#: the conditions registered in Python by name (the built-in ones first)
CONDITIONS: dict[str, Condition] = CONDITION_REGISTRY.registered


def register_condition(condition: Condition, replace: bool = False) -> Condition:
    """Register ``condition`` under its name. A built-in name takes only the built-in
    definition, unless ``replace=True``: a condition of your own gets a name of its own.

    Args:
        condition: the condition; its ``name`` is what it is registered under.
        replace: replace a built-in condition of that name by a different definition.

    Returns:
        ``condition``.
    """
    if not isinstance(condition, Condition):
        raise ConfigError(f"register_condition takes a Condition, got {type(condition).__name__}")
    builtin = _BUILTIN.get(condition.name)
    if not replace and builtin is not None and builtin.fingerprint != condition.fingerprint:
        raise ConfigError(
            f"condition {condition.name!r} is built in ({builtin.description}); register "
            "yours under a new name, or pass replace=True to replace it"
        )
    return CONDITION_REGISTRY.register(condition.name, condition, replace=True)


def available_conditions() -> list[str]:
    """The condition names accepted on their own: registered ones, then entry points (on
    top of these, any ``package.module:NAME``)."""
    return CONDITION_REGISTRY.names()


def _as_condition(value: Any, name: str, where: str) -> Condition:
    """``value`` named ``name`` (what the user wrote), or a ConfigError if not a Condition."""
    if not isinstance(value, Condition):
        raise ConfigError(
            f"{where} is not a Condition (got {type(value).__name__}); expected "
            "decentral.Condition(name, faults)"
        )
    return value if value.name == name else dataclasses.replace(value, name=name)


def _named(name: str) -> Condition:
    if name in CONDITIONS:
        return CONDITIONS[name]
    if ":" in name:
        return _as_condition(load_attribute(name, "condition"), name, f"condition {name!r}")
    value = CONDITION_REGISTRY.get(name)
    return _as_condition(value, name, CONDITION_REGISTRY.where(name))


def _one_condition(text: str) -> Condition:
    """One term: a name, with a family's severity and a window if written."""
    if text in CONDITIONS or not any(c in text for c in "(@"):
        return _named(text)
    term = parse_term(text)
    family = FAMILIES.get(term.name)
    if term.param is None:
        condition = _named(term.name)
    elif family is None:
        raise ConfigError(
            f"condition {text!r}: {term.name!r} takes no severity; accepted: "
            f"{', '.join(f'{n}(...)' for n in FAMILIES)}"
        )
    else:
        faults = family.build(family.check(term.param, text))
        condition = Condition(text, faults, f"{term.name} with {family.parameter} {term.param:g}")
    if term.timed:
        end = "" if term.end == float("inf") else f" until {term.end:g} s"
        try:
            faults = tuple(Windowed(f, term.start, term.end) for f in condition.faults)
        except ConfigError as exc:
            raise ConfigError(f"condition {text!r}: {exc}") from None
        text_time = f"{condition.description}, from {term.start:g} s{end}"
        condition = Condition(text, faults, text_time)
    return condition if condition.name == text else dataclasses.replace(condition, name=text)


def get_condition(name: str | Condition) -> Condition:
    """A condition by name (see the module docstring); ``a+b`` composes conditions.

    Args:
        name: a registered name, with an optional severity and time window
            (:data:`~decentral.faults.syntax.FORMS`: ``weak_arm(0.5)@3``), a
            ``package.module:NAME`` import path, or several of these joined by ``+``; a
            :class:`Condition` is returned as it is.

    Returns:
        The condition.

    Raises:
        UnknownNameError: a name that is none of these, with the accepted ones.
        ConfigError: a malformed severity or window, or an import path that names no
            condition.
    """
    if isinstance(name, Condition):
        return name
    parts = split_terms(str(name))
    condition = _one_condition(parts[0])
    for part in parts[1:]:
        condition = condition + _one_condition(part)
    return condition


_builtin: Mapping[str, tuple[tuple[Fault, ...], str]] = {
    "nominal": ((), "everything works"),
    "disabled_arm": ((DisableAgent("arm"),), "the arm's commands are dropped; it holds still"),
    "perturbed_start": (
        (DisableAgent("arm"), PerturbArmStart(0.5)),
        "arm disabled, its start moved from home by U[-0.5, 0.5] rad per joint (seeded)",
    ),
    "disabled_base": ((DisableAgent("base"),), "the base's commands are dropped"),
    "random_start": (
        (RandomBaseStart(1.0),),
        "the base starts at a random pose: x, y off the origin by U[-1, 1] m, yaw U[-pi, pi)",
    ),
    "locked_elbow": ((LockJoint(3),), "arm joint 4 (elbow) stuck at its start angle"),
    "sensor_noise": ((SensorNoise(0.01),), "N(0, 0.01) on base pose, end effector, joints"),
    "push": ((Push(),), "60 N sideways push on the hand at t = 5 s for 0.5 s"),
    "weak_arm": ((ScaleCommands("arm", 0.3),), "arm joint speeds scaled by 0.3"),
    "weak_base": ((ScaleCommands("base", 0.3),), "base velocities scaled by 0.3"),
    "lagging_arm": ((DelayCommands("arm", 0.25),), "arm commands applied 0.25 s late"),
    "latency": ((Latency(1),), "every command arrives one control step (50 ms) late"),
    "base_drift": ((BaseDrift(0.05),), "+0.05 m/s added to the base's forward command"),
    "sensor_bias": ((SensorBias(0.02),), "the measured hand position reads 0.02 m off per axis"),
}


def _scaled(agent: str):
    return lambda factor: (ScaleCommands(agent, factor),)


def _delayed(agent: str):
    return lambda delay: (DelayCommands(agent, delay),)


def _faults(kind: type[Fault]):
    return lambda value: (kind(value),)


def _perturbed(magnitude: float) -> tuple[Fault, ...]:
    return (DisableAgent("arm"), PerturbArmStart(magnitude))


#: the conditions that take a severity, ``NAME(value)``; the bare name is its default
FAMILIES: Mapping[str, Family] = MappingProxyType(
    {
        "weak_arm": Family("the arm's command scale", 0, 1, 0.3, _scaled("arm")),
        "weak_base": Family("the base's command scale", 0, 1, 0.3, _scaled("base")),
        "lagging_arm": Family("the arm's delay [s]", 0, 10, 0.25, _delayed("arm")),
        "latency": Family("the latency [steps]", 0, 100, 1, _faults(Latency), integer=True),
        "sensor_noise": Family("the noise std", 0, 1, 0.01, _faults(SensorNoise)),
        "perturbed_start": Family("the start perturbation [rad]", 0, 3, 0.5, _perturbed),
        "random_start": Family("the start's offset [m]", 0, 10, 1.0, _faults(RandomBaseStart)),
        "push": Family("the push [N]", 0, 1000, 60, lambda f: (Push((0.0, float(f), 0.0)),)),
        "base_drift": Family("the base's forward drift [m/s]", -1, 1, 0.05, _faults(BaseDrift)),
        "sensor_bias": Family("the hand position's bias [m]", -1, 1, 0.02, _faults(SensorBias)),
    }
)
_BUILTIN = {name: Condition(name, faults, text) for name, (faults, text) in _builtin.items()}
for _condition in _BUILTIN.values():
    CONDITION_REGISTRY.register(_condition.name, _condition)
#: the built-in conditions (read-only; :data:`CONDITIONS` holds them and the registered ones)
BUILTIN_CONDITIONS: Mapping[str, Condition] = MappingProxyType(_BUILTIN)

__all__ = [
    "BUILTIN_CONDITIONS",
    "CONDITIONS",
    "CONDITION_REGISTRY",
    "FAMILIES",
    "FORMS",
    "IMPORT_PATH",
    "BaseDrift",
    "CommandFilter",
    "Condition",
    "DelayCommands",
    "DisableAgent",
    "Fault",
    "InitialState",
    "Latency",
    "LockJoint",
    "PerturbArmStart",
    "Push",
    "RandomBaseStart",
    "ReachEffect",
    "ScaleCommands",
    "SensorBias",
    "SensorNoise",
    "StuckYaw",
    "Term",
    "Windowed",
    "available_conditions",
    "get_condition",
    "register_condition",
]
