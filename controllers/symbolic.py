"""Symbolic (casadi) forward kinematics generated from the shared Pinocchio model.

The pip ``pin`` wheel ships no ``pinocchio.casadi``, so the kinematic chain is rebuilt here
from the model's data: for every joint on the path from the root to the end-effector frame,
``oMi = oMparent * jointPlacement * M_joint(q)``, then ``oMf = oMi * frame.placement``. The
constant placements are read from :func:`decentral.robot.pinocchio_model`, never typed in,
so a change of mount or of the arm description reaches the MPCs automatically.

:func:`ee_function` returns the casadi ``Function`` ``ee(base_pose[3], arm_q[7]) -> p[3]``
(world frame), with ``base_pose = (x, y, yaw)`` as everywhere else in decentral (Pinocchio's
planar joint itself stores ``cos yaw, sin yaw``).
"""

from __future__ import annotations

import functools

import casadi as ca
import numpy as np
import pinocchio as pin

from decentral.robot import spec
from decentral.robot.pinocchio_model import pinocchio_model

_AXES = {"X": (1.0, 0.0, 0.0), "Y": (0.0, 1.0, 0.0), "Z": (0.0, 0.0, 1.0)}


def _rot_axis(axis, angle) -> ca.SX:
    """Rotation matrix about a unit ``axis`` by ``angle`` (Rodrigues), symbolic."""
    x, y, z = (float(a) for a in axis)
    c, s = ca.cos(angle), ca.sin(angle)
    k = np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])
    kk = k @ k
    if (x, y, z) == (0.0, 0.0, 1.0):  # the common case, kept exactly sparse
        return ca.vertcat(ca.horzcat(c, -s, 0), ca.horzcat(s, c, 0), ca.horzcat(0, 0, 1))
    return ca.DM(np.eye(3)) + s * ca.DM(k) + (1 - c) * ca.DM(kk)


def _joint_motion(joint: pin.JointModel, q: ca.SX) -> tuple[ca.SX, ca.SX]:
    """``(R, p)`` of one joint's motion for its slice ``q`` of the configuration."""
    name = joint.shortname()
    zero = ca.SX.zeros(3, 1)
    if name in ("JointModelRX", "JointModelRY", "JointModelRZ"):
        return _rot_axis(_AXES[name[-1]], q[0]), zero
    if name == "JointModelRevoluteUnaligned":
        return _rot_axis(np.asarray(joint.axis), q[0]), zero
    if name in ("JointModelPX", "JointModelPY", "JointModelPZ"):
        return ca.SX.eye(3), q[0] * ca.DM(_AXES[name[-1]])
    if name == "JointModelPlanar":  # q = (x, y, cos yaw, sin yaw)
        c, s = q[2], q[3]
        rot = ca.vertcat(ca.horzcat(c, -s, 0), ca.horzcat(s, c, 0), ca.horzcat(0, 0, 1))
        return rot, ca.vertcat(q[0], q[1], 0)
    raise NotImplementedError(f"symbolic FK has no rule for Pinocchio joint {name}")


def frame_position(model: pin.Model, frame: str, q: ca.SX) -> ca.SX:
    """World position of ``frame`` as a casadi expression of Pinocchio's ``q`` (nq)."""
    frame_id = model.getFrameId(frame)
    if frame_id >= len(model.frames):
        raise KeyError(f"frame {frame!r} is not in the model")
    chain = []
    joint_id = model.frames[frame_id].parentJoint
    while joint_id > 0:
        chain.append(joint_id)
        joint_id = model.parents[joint_id]
    rot, pos = ca.SX.eye(3), ca.SX.zeros(3, 1)
    for j in reversed(chain):
        placement = model.jointPlacements[j]
        pos = pos + rot @ ca.DM(placement.translation)
        rot = rot @ ca.DM(placement.rotation)
        joint = model.joints[j]
        jr, jp = _joint_motion(joint, q[joint.idx_q : joint.idx_q + joint.nq])
        pos = pos + rot @ jp
        rot = rot @ jr
    return pos + rot @ ca.DM(model.frames[frame_id].placement.translation)


@functools.cache
def ee_function() -> ca.Function:
    """``ee(base_pose[3], arm_q[7]) -> p[3]``: the end-effector (``panda_hand_tcp``) position."""
    model = pinocchio_model()
    base = ca.SX.sym("base_pose", 3)
    arm = ca.SX.sym("arm_q", model.nq - 4)
    q = ca.vertcat(base[0], base[1], ca.cos(base[2]), ca.sin(base[2]), arm)
    p = frame_position(model, spec.EE_FRAME, q)
    return ca.Function("ee", [base, arm], [p], ["base_pose", "arm_q"], ["p"])


@functools.cache
def ee_jacobian_function() -> ca.Function:
    """``ee_jac(base_pose[3], arm_q[7]) -> d p / d (base_pose, arm_q)`` (3 x 10)."""
    base = ca.SX.sym("base_pose", 3)
    arm = ca.SX.sym("arm_q", 7)
    p = ee_function()(base, arm)
    jac = ca.jacobian(p, ca.vertcat(base, arm))
    return ca.Function("ee_jac", [base, arm], [jac], ["base_pose", "arm_q"], ["jac"])


def ee_position(base_pose, arm_q) -> np.ndarray:
    """Numeric convenience: the end-effector position from the symbolic FK."""
    return np.asarray(ee_function()(base_pose, arm_q)).ravel()
