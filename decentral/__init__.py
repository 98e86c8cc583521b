"""decentral: centralized versus decentralized control of a Husky + Panda mobile manipulator.

The core (this package) knows no specific controller: controllers plug in through the
``decentral.controllers`` entry points, the built-in ones included.

``decentral.controllers``, ``decentral.learned`` and ``decentral.scenarios`` live in the
repository's top-level folders ``controllers/``, ``learned/`` and ``scenarios/``; the build
maps them into this package. When this package is imported from a source tree (a script
run from the repository root after a plain ``pip install .``: the local ``decentral/``
folder shadows the installed package), :mod:`decentral._source_tree` maps them the same way.
"""

import decentral._source_tree  # noqa: F401  (first: maps the plug-in folders)
from decentral.api import load_results, resolve_controllers, run, sweep
from decentral.control.agents import AGENT_NAMES, AGENTS, Agent
from decentral.control.interface import Controller, Task, Team
from decentral.control.observability import (
    OBSERVATION_SETS,
    SIGNALS,
    Observation,
    ObservationSet,
    get_observation_set,
    register_observation_set,
)
from decentral.control.specs import available_controllers, build_team
from decentral.episode.metrics import summarize
from decentral.episode.runner import EpisodeResult, run_episode
from decentral.episode.world import World
from decentral.errors import (
    CheckpointError,
    ConfigError,
    ControllerError,
    DecentralError,
    ModelError,
    ObservationError,
    ScenarioError,
    SimulationError,
    UnknownNameError,
)
from decentral.experiments.scenario import Scenario, load_scenario
from decentral.faults.conditions import CONDITIONS, Condition, get_condition, register_condition
from decentral.task.targets import TARGETS

__version__ = "0.1.0"

__all__ = [
    "AGENTS",
    "AGENT_NAMES",
    "CONDITIONS",
    "OBSERVATION_SETS",
    "SIGNALS",
    "TARGETS",
    "Agent",
    "CheckpointError",
    "Condition",
    "ConfigError",
    "Controller",
    "ControllerError",
    "DecentralError",
    "EpisodeResult",
    "ModelError",
    "Observation",
    "ObservationError",
    "ObservationSet",
    "Scenario",
    "ScenarioError",
    "SimulationError",
    "Task",
    "Team",
    "UnknownNameError",
    "World",
    "available_controllers",
    "build_team",
    "get_condition",
    "get_observation_set",
    "load_results",
    "load_scenario",
    "register_condition",
    "register_observation_set",
    "resolve_controllers",
    "run",
    "run_episode",
    "summarize",
    "sweep",
]
