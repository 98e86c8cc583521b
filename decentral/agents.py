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
        return len(self.commands)


BASE = Agent("base", spec.BASE_JOINTS, ("v", "omega"))
ARM = Agent("arm", spec.ARM_JOINTS, tuple(f"qdot{i}" for i in range(1, 8)))
AGENTS: dict[str, Agent] = {agent.name: agent for agent in (BASE, ARM)}
AGENT_NAMES: tuple[str, ...] = tuple(AGENTS)
