"""The Pinocchio model of the composed robot: planar root joint (x, y, yaw) + 7 arm joints.

Pinocchio's planar joint stores ``q = (x, y, cos yaw, sin yaw)``; :func:`configuration`
converts from the ``(x, y, yaw)`` base pose every other part of decentral uses.
"""

from __future__ import annotations

import functools

import numpy as np
import pinocchio as pin

from decentral.robot import spec
from decentral.robot.description import composed_urdf


@functools.cache
def pinocchio_model() -> pin.Model:
    """The shared Pinocchio model (built once per process; treat as read-only)."""
    return pin.buildModelFromXML(composed_urdf(), pin.JointModelPlanar())


def ee_frame_id(model: pin.Model | None = None) -> int:
    return (model or pinocchio_model()).getFrameId(spec.EE_FRAME)


def configuration(base_pose: np.ndarray, arm_q: np.ndarray) -> np.ndarray:
    """Pinocchio ``q`` (nq = 11) from a base pose ``(x, y, yaw)`` and arm joints."""
    x, y, yaw = base_pose
    return np.concatenate(([x, y, np.cos(yaw), np.sin(yaw)], arm_q))


class Kinematics:
    """Forward kinematics and Jacobians of the end effector on the shared model.

    One instance owns its own ``pin.Data`` so several can run side by side.
    """

    def __init__(self) -> None:
        self.model = pinocchio_model()
        self.data = self.model.createData()
        self.ee = ee_frame_id(self.model)

    def ee_position(self, base_pose: np.ndarray, arm_q: np.ndarray) -> np.ndarray:
        q = configuration(base_pose, arm_q)
        pin.framesForwardKinematics(self.model, self.data, q)
        return self.data.oMf[self.ee].translation.copy()

    def ee_jacobian(self, base_pose: np.ndarray, arm_q: np.ndarray) -> np.ndarray:
        """3 x 10 world-aligned Jacobian w.r.t. ``(vx_body, vy_body, yaw_rate, qdot_arm)``."""
        q = configuration(base_pose, arm_q)
        jac = pin.computeFrameJacobian(
            self.model, self.data, q, self.ee, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
        )
        return jac[:3].copy()

    def arm_only_ee_position(self, arm_q: np.ndarray) -> np.ndarray:
        """End-effector position with the base at the origin facing +x."""
        return self.ee_position(np.zeros(3), arm_q)
