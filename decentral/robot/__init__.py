"""The shared Husky + Panda model: one description, a Pinocchio model and a MuJoCo model."""

from decentral.robot import spec
from decentral.robot.description import composed_urdf, export_urdf
from decentral.robot.limits import LIMITS, Limits
from decentral.robot.mujoco_model import PHYSICS_DT, build_model, export_mjcf
from decentral.robot.pinocchio_model import Kinematics, pinocchio_model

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
