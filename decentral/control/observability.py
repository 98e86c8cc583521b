"""What each agent may see, as data.

The world publishes named **signals** every control step (see :data:`SIGNALS`). An
**observation set** says, per agent, which signals that agent sees and in which order.
Controllers receive an :class:`Observation` that refuses any signal outside its set, so
"decentralized" cannot silently peek at the other agent's state.

Add your own set without touching the core::

    register_observation_set(ObservationSet("base_blind", {"base": ("ee_pos", "target"),
                                                           "arm": ("arm_q", "target")}))
"""

from __future__ import annotations

from collections.abc import Iterator, Mapping
from dataclasses import dataclass

import numpy as np

from decentral.control.agents import AGENT_NAMES
from decentral.errors import ConfigError, ObservationError, UnknownNameError
from decentral.registry import Registry

#: every signal an observation may hold: name -> (size, meaning)
SIGNALS: dict[str, tuple[int, str]] = {
    "base_pose": (3, "base x, y [m] and yaw [rad] in the world frame"),
    "base_vel": (2, "base forward velocity [m/s] and yaw rate [rad/s]"),
    "arm_q": (7, "arm joint positions [rad]"),
    "arm_qd": (7, "arm joint velocities [rad/s]"),
    "ee_pos": (3, "end-effector position in the world frame [m]"),
    "target": (3, "target position in the world frame [m]"),
    "base_start": (3, "the base's x, y [m] and yaw [rad] at the episode's start (a prior)"),
}


@dataclass(frozen=True)
class ObservationSet:
    """Per agent, the ordered signals it observes.

    Attributes:
        name: what controllers name it by (their ``observation_set``).
        signals: agent -> the names of the signals it sees
            (:data:`SIGNALS`), in the order of its flat vector.
        description: one line for listings.

    Raises:
        UnknownNameError: an unknown agent or signal.
    """

    name: str
    signals: Mapping[str, tuple[str, ...]]
    description: str = ""

    def __post_init__(self) -> None:
        for agent, names in self.signals.items():
            if agent not in AGENT_NAMES:
                raise UnknownNameError("agent", agent, AGENT_NAMES)
            for signal in names:
                if signal not in SIGNALS:
                    raise UnknownNameError("signal", signal, list(SIGNALS))

    def of(self, agent: str) -> tuple[str, ...]:
        """The signals ``agent`` sees, in order.

        Args:
            agent: an agent's name.

        Returns:
            The signal names.

        Raises:
            ConfigError: the set says nothing about ``agent``.
        """
        try:
            return self.signals[agent]
        except KeyError:
            raise ConfigError(
                f"observation set {self.name!r} says nothing about agent {agent!r}; "
                f"it covers: {', '.join(self.signals)}"
            ) from None

    def layout(self, agent: str) -> list[tuple[str, int]]:
        """``[(signal, size), ...]`` -- the flat vector layout for ``agent``.

        Args:
            agent: an agent's name.

        Returns:
            Each signal with its size, in order.
        """
        return [(s, SIGNALS[s][0]) for s in self.of(agent)]

    def size(self, agent: str) -> int:
        """The length of ``agent``'s flat observation vector.

        Args:
            agent: an agent's name.

        Returns:
            The sum of its signals' sizes.
        """
        return sum(size for _, size in self.layout(agent))


class Observation(Mapping[str, np.ndarray]):
    """A read-only view of the signals one agent is allowed to see.

    A mapping signal name -> array; reading a signal outside the set is an
    :class:`~decentral.errors.ObservationError`.

    Args:
        signals: every signal by name.
        obs_set: the set that says what ``agent`` sees.
        agent: the agent this view is for.
    """

    __slots__ = ("_agent", "_allowed", "_set", "_signals")

    def __init__(self, signals: Mapping[str, np.ndarray], obs_set: ObservationSet, agent: str):
        self._signals = signals
        self._allowed = obs_set.of(agent)
        self._agent = agent
        self._set = obs_set.name

    @classmethod
    def _bind(cls, signals, allowed: tuple[str, ...], agent: str, set_name: str) -> Observation:
        """Fast constructor for the control loop (the set was validated once, up front)."""
        view = cls.__new__(cls)
        view._signals, view._allowed, view._agent, view._set = signals, allowed, agent, set_name
        return view

    def __getitem__(self, name: str) -> np.ndarray:
        if name not in self._allowed:
            raise ObservationError(
                f"agent {self._agent!r} with observation set {self._set!r} cannot see "
                f"{name!r}; it sees: {', '.join(self._allowed)}"
            )
        return self._signals[name]

    def __iter__(self) -> Iterator[str]:
        return iter(self._allowed)

    def __len__(self) -> int:
        return len(self._allowed)

    def vector(self) -> np.ndarray:
        """All allowed signals concatenated in the set's order (for learned policies).

        Returns:
            One flat array, laid out as :meth:`ObservationSet.layout` says.
        """
        return np.concatenate([self._signals[s] for s in self._allowed])


_EVERYTHING = ("base_pose", "base_vel", "arm_q", "arm_qd", "ee_pos", "target")
#: observation sets by name, in registration order
OBSERVATION_SET_REGISTRY: Registry[ObservationSet] = Registry("observation set")
#: the registered observation sets by name (the registry's live dict)
OBSERVATION_SETS: dict[str, ObservationSet] = OBSERVATION_SET_REGISTRY.registered


def register_observation_set(obs_set: ObservationSet) -> ObservationSet:
    """Make ``obs_set`` available by name to every controller (replaces a same-named one).

    Args:
        obs_set: the set; its ``name`` is what it is registered under.

    Returns:
        ``obs_set``.
    """
    return OBSERVATION_SET_REGISTRY.register(obs_set.name, obs_set, replace=True)


def get_observation_set(name: str) -> ObservationSet:
    """The observation set called ``name``.

    Args:
        name: a registered set's name.

    Returns:
        The set; an unknown name is an :class:`UnknownNameError` listing the registered ones.
    """
    return OBSERVATION_SET_REGISTRY.get(name)


register_observation_set(
    ObservationSet(
        "global", {a: _EVERYTHING for a in AGENT_NAMES}, "every agent sees the whole state"
    )
)
register_observation_set(
    ObservationSet(
        "local",
        {
            "base": ("base_pose", "ee_pos", "target"),
            "arm": ("arm_q", "arm_qd", "ee_pos", "target"),
        },
        "the paper's local sets: base pose / arm joints, plus end effector and target",
    )
)

# The observability ladder (issue 14): sets between ``local`` and ``global``, each one step
# more or less information than the paper's local sets, to measure what each agent must see.
_LOCAL_BASE = ("base_pose", "ee_pos", "target")
_LOCAL_ARM = ("arm_q", "arm_qd", "ee_pos", "target")
register_observation_set(
    ObservationSet(
        "local-no-ee",
        {"base": ("base_pose", "target"), "arm": ("arm_q", "arm_qd", "target")},
        "local minus the end effector: each agent sees only its own joints and the target",
    )
)
register_observation_set(
    ObservationSet(
        "local+arm-sees-base",
        {"base": _LOCAL_BASE, "arm": ("base_pose", *_LOCAL_ARM)},
        "local, and the arm also sees the base pose (x, y, yaw)",
    )
)
register_observation_set(
    ObservationSet(
        "local+base-sees-arm",
        {"base": ("base_pose", "arm_q", "ee_pos", "target"), "arm": _LOCAL_ARM},
        "local, and the base also sees the arm's joint positions",
    )
)
register_observation_set(
    ObservationSet(
        "local+start",
        {"base": _LOCAL_BASE, "arm": (*_LOCAL_ARM, "base_start")},
        "local, and the arm also knows where the base started (its heading prior)",
    )
)
#: the ladder from least to most information (every rung a registered set)
OBSERVABILITY_LADDER: tuple[str, ...] = (
    "local-no-ee",
    "local",
    "local+arm-sees-base",
    "local+base-sees-arm",
    "global",
)
