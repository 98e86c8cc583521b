"""The base of every fault: its declarations and hooks, each doing nothing by default.

The built-in faults live in :mod:`decentral.faults.conditions` (which re-exports :class:`Fault`),
the parameterised and timed ones in :mod:`decentral.faults.timed`.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping

import numpy as np

from decentral.control.agents import AGENT_NAMES
from decentral.errors import UnknownNameError
from decentral.faults.reachable import ReachEffect
from decentral.robot.state import InitialState

CommandFilter = Callable[[Mapping[str, np.ndarray], float], Mapping[str, np.ndarray]]


class Fault:
    """A fault's declarations and hooks; each defaults to doing nothing."""

    #: agents whose commands are dropped (they hold still)
    disabled_agents: frozenset[str] = frozenset()
    #: arm joints (0-based) held at their initial value
    locked_arm_joints: frozenset[int] = frozenset()

    def initial_state(self, state: InitialState, rng: np.random.Generator) -> InitialState:
        """Where the episode starts under this fault (a perturbed arm, ...).

        Args:
            state: the nominal start.
            rng: the episode's generator (seeded), for a random start.

        Returns:
            The start to use; by default ``state``.
        """
        return state

    def filter_commands(
        self, commands: Mapping[str, np.ndarray], time: float
    ) -> Mapping[str, np.ndarray]:
        """The commands as this fault lets them through at ``time`` (before the limits).

        Args:
            commands: agent -> command, as the controllers sent them.
            time: the episode time [s].

        Returns:
            Agent -> command; by default ``commands`` unchanged.
        """
        return commands

    def command_filter(self, control_dt: float) -> CommandFilter:
        """A fresh filter for one episode: ``filter(commands, time) -> commands``.

        Stateless faults override
        :meth:`filter_commands <decentral.faults.base.Fault.filter_commands>`; a fault with
        memory (a delay) overrides this and keeps its state in the returned object.

        Args:
            control_dt: the control period [s] (a delay counts it in steps).

        Returns:
            The filter; by default :meth:`~Fault.filter_commands` itself.
        """
        return self.filter_commands

    def observe(self, signals: dict[str, np.ndarray], rng: np.random.Generator) -> None:
        """Replace entries of ``signals`` (what controllers see, not what the metrics see);
        the arrays are read-only: assign new ones.

        Args:
            signals: signal name -> array, changed in place (by default not at all).
            rng: the episode's generator (seeded), for noise.
        """

    def observe_at(
        self, signals: dict[str, np.ndarray], rng: np.random.Generator, time: float
    ) -> None:
        """:meth:`~Fault.observe` at ``time`` (what the world calls; a fault with an onset,
        :class:`~decentral.faults.timed.Windowed`, overrides it).

        Args:
            signals: signal name -> array, changed in place.
            rng: the episode's generator (seeded).
            time: the episode time [s].
        """
        self.observe(signals, rng)

    def external_force(self, time: float) -> np.ndarray | None:
        """The external push of this fault.

        Args:
            time: the episode time [s].

        Returns:
            The world-frame force [N] on :attr:`~Fault.body` at ``time``, or None (the default):
            no force.
        """
        return None

    def reach(self) -> ReachEffect | None:
        """What this fault leaves reachable given unlimited time (the geometric optimum reads
        it, with ``disabled_agents`` and ``locked_arm_joints``), or None: not declared, the
        optimum is unknown. A fault that overrides no hook changes nothing else; one that
        does must say (``ReachEffect.unchanged()`` if it only slows or disturbs).

        Returns:
            What stays reachable, or None when that is not declared.
        """
        kind = type(self)
        hooks = (
            "initial_state", "filter_commands", "command_filter", "observe", "observe_at",
            "external_force",
        )  # fmt: skip
        if any(getattr(kind, h) is not getattr(Fault, h) for h in hooks):
            return None
        return ReachEffect.unchanged()

    #: the body an external force acts on
    body: str = "panda_hand"

    # what the pipeline must run each step: only the hooks a fault overrides
    @property
    def filters_commands(self) -> bool:
        kind = type(self)
        return (
            kind.filter_commands is not Fault.filter_commands
            or kind.command_filter is not Fault.command_filter
        )

    @property
    def corrupts_signals(self) -> bool:
        kind = type(self)
        return kind.observe is not Fault.observe or kind.observe_at is not Fault.observe_at

    @property
    def pushes(self) -> bool:
        return type(self).external_force is not Fault.external_force


def check_agent(agent: str) -> None:
    """A one-line error unless ``agent`` names an agent."""
    if agent not in AGENT_NAMES:
        raise UnknownNameError("agent", agent, AGENT_NAMES)


__all__ = ["CommandFilter", "Fault", "InitialState", "check_agent"]
