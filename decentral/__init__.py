"""decentral: centralized versus decentralized control of a Husky + Panda mobile manipulator.

The core (this package) knows no specific controller: controllers plug in through the
``decentral.controllers`` entry points, the built-in ones included.

``decentral.controllers``, ``decentral.learned`` and ``decentral.scenarios`` live in the
repository's top-level folders ``controllers/``, ``learned/`` and ``scenarios/``; the build
maps them into this package. When this package is imported from a source tree (a script
run from the repository root after a plain ``pip install .``: the local ``decentral/``
folder shadows the installed package), :mod:`decentral._source_tree` maps them the same way.
"""

import importlib
import importlib.util
from typing import Any

import decentral._source_tree  # noqa: F401  (first: maps the plug-in folders)

#: each public name and the module that defines it: imported on first use (PEP 562), so
#: ``import decentral`` loads neither MuJoCo nor Pinocchio nor the robot's URDF
_SOURCES = {
    **dict.fromkeys(("load_results", "resolve_controllers", "run", "sweep"), "decentral.api"),
    **dict.fromkeys(("AGENT_NAMES", "AGENTS", "Agent"), "decentral.control.agents"),
    **dict.fromkeys(("Controller", "Task", "Team"), "decentral.control.interface"),
    **dict.fromkeys(
        (
            "OBSERVATION_SETS",
            "SIGNALS",
            "Observation",
            "ObservationSet",
            "get_observation_set",
            "register_observation_set",
        ),
        "decentral.control.observability",
    ),
    "summarize": "decentral.episode.metrics",
    **dict.fromkeys(("EpisodeResult", "run_episode"), "decentral.episode.runner"),
    "World": "decentral.episode.world",
    **dict.fromkeys(
        (
            "CheckpointError",
            "ConfigError",
            "ControllerError",
            "DecentralError",
            "ModelError",
            "ObservationError",
            "ScenarioError",
            "SimulationError",
            "UnknownNameError",
        ),
        "decentral.errors",
    ),
    **dict.fromkeys(("Scenario", "load_scenario"), "decentral.experiments.scenario"),
    **dict.fromkeys(
        ("CONDITIONS", "Condition", "get_condition", "register_condition"),
        "decentral.faults.conditions",
    ),
    **dict.fromkeys(("available_controllers", "build_team"), "decentral.control.specs"),
    "TARGETS": "decentral.task.targets",
}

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


def __getattr__(name: str) -> Any:
    """The public ``name``, imported from its module on first use and kept; a subpackage
    (``decentral.robot``) is imported on first use too."""
    if name in _SOURCES:
        value = globals()[name] = getattr(importlib.import_module(_SOURCES[name]), name)
        return value
    if not name.startswith("_") and importlib.util.find_spec(f"{__name__}.{name}") is not None:
        return importlib.import_module(f"{__name__}.{name}")
    raise AttributeError(f"module 'decentral' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted({*globals(), *__all__})
