"""The agents one robot is split into: who owns which joints and what commands it sends."""

from __future__ import annotations

from dataclasses import dataclass

from decentral.robot import spec


@dataclass(frozen=True)
class Agent:
    """One agent: a name, the joints it owns and the names of its command channels."""

    name: str
    joints: tuple[str, ...]
    commands: tuple[str, ...]

    @property
    def command_size(self) -> int:
        """How many numbers one command of this agent holds."""
        return len(self.commands)


BASE = Agent("base", spec.BASE_JOINTS, ("v", "omega"))
ARM = Agent("arm", spec.ARM_JOINTS, tuple(f"qdot{i}" for i in range(1, 8)))
#: the agents by name: ``base`` (the Husky) and ``arm`` (the Panda)
AGENTS: dict[str, Agent] = {agent.name: agent for agent in (BASE, ARM)}
#: the agents' names, in the order of the flat command vector
AGENT_NAMES: tuple[str, ...] = tuple(AGENTS)


def command_slices(agents: tuple[str, ...] = AGENT_NAMES) -> dict[str, slice]:
    """Where each agent's commands sit in one flat command vector (agents in this order).

    Args:
        agents: the agents, in the order of the vector.

    Returns:
        Agent -> its slice of the vector.
    """
    out, start = {}, 0
    for name in agents:
        out[name] = slice(start, start + AGENTS[name].command_size)
        start += AGENTS[name].command_size
    return out


#: length of the whole robot's flat command vector: (v, omega, qdot_1..7)
COMMAND_SIZE = sum(agent.command_size for agent in AGENTS.values())
