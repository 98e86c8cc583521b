"""The one controller interface, and how controllers are composed into a team.

A controller declares the agents it drives and the observation set it needs. Each control
step it receives, for every agent it drives, an
:class:`~decentral.control.observability.Observation`
restricted to that set, and returns one command array per driven agent::

    class MyController(Controller):
        agents = ("base",)
        observation_set = "local"

        def act(self, obs):
            return {"base": np.array([0.2, 0.0])}   # (v [m/s], omega [rad/s])

Centralized = one controller driving every agent. Decentralized = one controller per agent,
composed by :class:`Team`; controllers from different families mix freely.
"""

from __future__ import annotations

import abc
import warnings
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from decentral.control.agents import AGENT_NAMES, AGENTS
from decentral.control.observability import Observation, get_observation_set
from decentral.errors import ConfigError, ControllerError, DecentralError


@dataclass(frozen=True)
class Task:
    """What a controller is told at reset: the target and the timing, never the fault.

    Attributes:
        target: the reach target ``(x, y, z)`` [m] in the world frame.
        control_dt: the control period [s]: ``act`` is called every ``control_dt``.
        duration: the episode's length [s].
        seed: the episode's seed, for a controller with randomness of its own.
    """

    target: np.ndarray
    control_dt: float
    duration: float
    seed: int = 0


class Controller(abc.ABC):
    """Base class for controllers (duck-typed objects with the same members work too)."""

    #: agents this controller drives, e.g. ``("base", "arm")`` or ``("arm",)``
    agents: tuple[str, ...] = AGENT_NAMES
    #: name of the observation set it needs (``"global"``, ``"local"`` or a registered one)
    observation_set: str = "global"

    def reset(self, task: Task) -> None:  # noqa: B027 - optional hook
        """Start a new episode: clear what the last one left (integrators, warm starts).

        Args:
            task: the target and the timing of the episode about to run.
        """

    @abc.abstractmethod
    def act(self, obs: Mapping[str, Observation]) -> Mapping[str, np.ndarray]:
        """Map per-agent observations to per-agent commands, once per control step.

        Args:
            obs: for every agent in :attr:`~Controller.agents`, its observation: the signals
                of :attr:`~Controller.observation_set` (read-only arrays; copy one before
                changing it).

        Returns:
            For every agent in :attr:`~Controller.agents`, its command: ``(v [m/s], omega [rad/s])``
            for ``"base"``, seven joint velocities [rad/s] for ``"arm"``. Commands for agents
            it does not drive are dropped with a warning.
        """

    def status(self) -> Mapping[str, float]:
        """Numbers worth tracing after each step (solver status, fallbacks, ...).

        Each is traced per step and summed per episode (``<key>_sum``). Keys ending in
        ``_time`` are wall-clock seconds: they are reported with the episode's timing, apart
        from the results, which stay bit-identical for a seed.

        Returns:
            Name -> number; empty (the default) when there is nothing to trace.
        """
        return {}


def controller_label(controller: Any) -> str:
    return getattr(controller, "name", None) or type(controller).__name__


class Team:
    """Controllers that together drive every agent exactly once.

    Args:
        controllers: objects with an ``agents`` tuple and an ``act()`` method
            (:class:`Controller` subclasses or duck-typed ones); every agent driven by
            exactly one of them.
        name: the team's label in results; None: the controllers' names joined by ``+``.

    Raises:
        ConfigError: an object that is no controller, an unknown agent, an agent driven
            twice or by none, or an observation set that does not cover an agent.
    """

    def __init__(self, controllers: Sequence[Any], name: str | None = None) -> None:
        if not controllers:
            raise ConfigError("a team needs at least one controller")
        owner: dict[str, str] = {}
        # (controller, [(agent, allowed signals, set name), ...])
        self._members: list[tuple[Any, list[tuple[str, tuple[str, ...], str]]]] = []
        for controller in controllers:
            label = controller_label(controller)
            agents = tuple(getattr(controller, "agents", ()))
            if not agents or not callable(getattr(controller, "act", None)):
                raise ConfigError(
                    f"{label} is not a controller: it needs an 'agents' tuple and an act() method"
                )
            obs_set = get_observation_set(getattr(controller, "observation_set", "global"))
            for agent in agents:
                if agent not in AGENTS:
                    raise ConfigError(
                        f"{label} drives unknown agent {agent!r}; agents: {', '.join(AGENT_NAMES)}"
                    )
                if agent in owner:
                    raise ConfigError(
                        f"agent {agent!r} is driven by both {owner[agent]} and {label}"
                    )
                owner[agent] = label
                obs_set.of(agent)  # fails early if the set does not cover the agent
            views = [(a, obs_set.of(a), obs_set.name) for a in agents]
            self._members.append((controller, views))
        missing = [a for a in AGENT_NAMES if a not in owner]
        if missing:
            raise ConfigError(
                f"no controller drives {', '.join(missing)}; give one controller per agent "
                "or one that drives all"
            )
        self.controllers = [c for c, _ in self._members]
        self.name = name or "+".join(controller_label(c) for c in self.controllers)
        self.owner = owner
        # (prefix, controller) for those whose status() may say something: the loop asks
        # every step, and the base class's status() is always empty
        prefix = len(self.controllers) > 1
        self._reporters = [
            (f"{controller_label(c)}." if prefix else "", c)
            for c in self.controllers
            if _may_report(c)
        ]
        self._warned: set[int] = set()  # controllers told that extra commands are dropped

    @property
    def centralized(self) -> bool:
        """True for one controller driving every agent."""
        return len(self.controllers) == 1

    def reset(self, task: Task) -> None:
        """Reset every controller for a new episode.

        Args:
            task: the episode's target and timing.

        Raises:
            ControllerError: a controller's ``reset`` raised.
        """
        for controller in self.controllers:
            if hasattr(controller, "reset"):
                self._guard(controller, controller.reset, task)

    def act(self, signals: Mapping[str, np.ndarray]) -> dict[str, np.ndarray]:
        """One control step: each controller sees its agents' observations and commands them.

        Args:
            signals: every observable signal by name (the world's ``observed`` signals).

        Returns:
            Agent -> command, each a finite float array of the agent's command size.

        Raises:
            ControllerError: a controller raised, or returned a missing, misshaped or
                non-finite command.
        """
        commands: dict[str, np.ndarray] = {}
        bind = Observation._bind
        for controller, views in self._members:
            obs = {a: bind(signals, allowed, a, name) for a, allowed, name in views}
            out = self._guard(controller, controller.act, obs)
            if not isinstance(out, Mapping):
                raise ControllerError(
                    f"{controller_label(controller)}.act returned {type(out).__name__}; "
                    "expected a dict agent -> array"
                )
            for agent, _, _ in views:
                if agent not in out:
                    raise ControllerError(
                        f"{controller_label(controller)}.act returned no command for agent "
                        f"{agent!r}; got: {', '.join(map(str, out)) or 'nothing'}"
                    )
                commands[agent] = _checked(controller, agent, out[agent])
            if len(out) > len(views) and id(controller) not in self._warned:
                self._warn_extra(controller, out, views)
        return commands

    def _warn_extra(self, controller: Any, out: Mapping[str, Any], views: list) -> None:
        """Say once per controller that the commands for agents it does not drive are
        dropped (e.g. an ``"arm"`` command from a base-only controller)."""
        self._warned.add(id(controller))
        driven = [agent for agent, _, _ in views]
        extra = [str(key) for key in out if key not in driven]
        warnings.warn(
            f"{controller_label(controller)} drives {', '.join(driven)} but also returned "
            f"commands for {', '.join(extra)}; they are ignored (declare them in 'agents' to "
            "drive them)",
            UserWarning,
            stacklevel=3,
        )

    def status(self) -> dict[str, float]:
        """Every controller's :meth:`Controller.status`, merged; in a team of several, each
        key is prefixed with its controller's name (``ikpi-base.solver_time``).

        Returns:
            Name -> number.
        """
        merged: dict[str, float] = {}
        for prefix, controller in self._reporters:
            for key, value in (getattr(controller, "status", dict)() or {}).items():
                merged[prefix + key] = float(value)
        return merged

    @staticmethod
    def _guard(controller: Any, method, *args):
        try:
            return method(*args)
        except DecentralError:
            raise
        except ValueError as exc:
            if "read-only" not in str(exc):
                raise ControllerError(
                    f"{controller_label(controller)}.{method.__name__} raised ValueError: {exc}"
                ) from exc
            raise ControllerError(
                f"{controller_label(controller)}.{method.__name__} tried to write into an "
                "observation; observations are read-only (copy an array before changing it)"
            ) from exc
        except Exception as exc:  # a user's controller may raise anything
            raise ControllerError(
                f"{controller_label(controller)}.{method.__name__} raised "
                f"{type(exc).__name__}: {exc}"
            ) from exc


def _may_report(controller: Any) -> bool:
    """False only for a controller whose status() is the base class's (always empty)."""
    own = getattr(controller, "__dict__", {})
    return "status" in own or getattr(type(controller), "status", None) is not Controller.status


def _checked(controller: Any, agent: str, value: Any) -> np.ndarray:
    """``value`` as a finite float64 command of the agent's size, or a ControllerError."""
    size = AGENTS[agent].command_size
    if (
        isinstance(value, np.ndarray)
        and value.dtype == np.float64
        and value.shape == (size,)
        and np.isfinite(value).all()
    ):
        return value
    label = controller_label(controller)
    try:
        command = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ControllerError(
            f"{label} returned a non-numeric command for {agent!r}; expected {size} floats"
        ) from None
    if command.shape != (size,):
        raise ControllerError(
            f"{label} returned shape {command.shape} for agent {agent!r}; expected ({size},) "
            f"= {', '.join(AGENTS[agent].commands)}"
        )
    if not np.isfinite(command).all():
        raise ControllerError(f"{label} returned a non-finite command for {agent!r}: {command}")
    return command
