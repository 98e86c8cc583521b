"""The shared Husky + Panda model: one description, a Pinocchio model and a MuJoCo model.

The public names resolve on first use (PEP 562): ``from decentral.robot import spec`` reads
constants only, and MuJoCo, Pinocchio and the URDF load when a name that needs them is asked
for (``build_model``, ``Kinematics``, ``LIMITS`` ...).
"""

from __future__ import annotations

import importlib
import sys
import types
from typing import Any

#: each public name and the module that defines it
_SOURCES = {
    "LIMITS": "decentral.robot.limits",
    "Limits": "decentral.robot.limits",
    "PHYSICS_DT": "decentral.robot.mujoco_model",
    "build_model": "decentral.robot.mujoco_model",
    "export_mjcf": "decentral.robot.mujoco_model",
    "Kinematics": "decentral.robot.pinocchio_model",
    "pinocchio_model": "decentral.robot.pinocchio_model",
    "composed_urdf": "decentral.robot.description",
    "export_urdf": "decentral.robot.description",
}

__all__ = [
    "LIMITS",
    "PHYSICS_DT",
    "Kinematics",
    "Limits",
    "build_model",
    "composed_urdf",
    "export_mjcf",
    "export_urdf",
    "pinocchio_model",
    "spec",
]


def __getattr__(name: str) -> Any:
    """The public ``name``, imported from its module on first use and kept."""
    if name == "spec":
        value = importlib.import_module("decentral.robot.spec")
    elif name in _SOURCES:
        value = getattr(importlib.import_module(_SOURCES[name]), name)
    else:
        raise AttributeError(f"module 'decentral.robot' has no attribute {name!r}")
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted({*globals(), *__all__})


class _Package(types.ModuleType):
    """This package: the submodule ``pinocchio_model`` shares its name with the function it
    defines, and the import system sets that submodule on the package once it is loaded;
    the package keeps the public function under the name instead."""

    def __setattr__(self, name: str, value: Any) -> None:
        if isinstance(value, types.ModuleType) and _SOURCES.get(name) == value.__name__:
            value = getattr(value, name)
        super().__setattr__(name, value)


sys.modules[__name__].__class__ = _Package
