"""The end effector's kinematic chain, read once from the Pinocchio model, and its evaluators.

The chain is data: for every joint on the path from the root to ``panda_hand_tcp``, its
placement in the parent ``(R_j, t_j)`` and its motion (planar root, or a revolute axis),
then the tip frame's placement. Forward kinematics is one walk over it,

    oMi = oMparent * (R_j, t_j) * M_joint(q_j),      p_ee = oMn * t_tip,

written once (``_walk``) over a small table of array operations, so the same chain gives
a numpy, a casadi and a torch evaluator::

    ee_position(base_pose, arm_q)            # numpy, any batch shape (..., 3), (..., 7)
    casadi_ee_function()(base_pose, arm_q)   # casadi Function, for the MPC's OCP
    TorchKinematics().ee_position(b, q)      # torch, batched (B, 3), (B, 7), for training

``base_pose = (x, y, yaw)`` as everywhere in decentral (Pinocchio's planar joint stores
``cos yaw, sin yaw``). Tests check each evaluator against Pinocchio.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass
from types import SimpleNamespace
from typing import Any

import numpy as np

from decentral.errors import ModelError
from decentral.robot import spec
from decentral.robot.pinocchio_model import pinocchio_model

_REVOLUTE_AXES = {
    "JointModelRX": (1.0, 0.0, 0.0),
    "JointModelRY": (0.0, 1.0, 0.0),
    "JointModelRZ": (0.0, 0.0, 1.0),
}


@dataclass(frozen=True)
class ChainJoint:
    """One joint of the chain: its placement in the parent and how it moves."""

    name: str
    rotation: np.ndarray  # (3, 3), placement in the parent joint's frame
    translation: np.ndarray  # (3,)
    #: "planar" (the base: x, y, yaw) or "revolute"
    kind: str
    #: unit rotation axis of a revolute joint (None for the planar root)
    axis: tuple[float, float, float] | None = None


@dataclass(frozen=True)
class KinematicChain:
    """The root-to-tip joints of one frame, and the tip's translation in the last joint."""

    frame: str
    joints: tuple[ChainJoint, ...]
    tip: np.ndarray  # (3,)

    @property
    def arm_joints(self) -> tuple[ChainJoint, ...]:
        return tuple(j for j in self.joints if j.kind == "revolute")


def read_chain(model: Any, frame: str) -> KinematicChain:
    """Walk a Pinocchio ``model`` from ``frame`` back to the root (planar root + revolutes)."""
    frame_id = model.getFrameId(frame)
    if frame_id >= len(model.frames):
        raise ModelError(f"frame {frame!r} is not in the model")
    ids = []
    joint_id = model.frames[frame_id].parentJoint
    while joint_id > 0:
        ids.append(joint_id)
        joint_id = model.parents[joint_id]
    joints = []
    for j in reversed(ids):
        kind = model.joints[j].shortname()
        placement = model.jointPlacements[j]
        if kind == "JointModelPlanar":
            motion, axis = "planar", None
        elif kind in _REVOLUTE_AXES:
            motion, axis = "revolute", _REVOLUTE_AXES[kind]
        elif kind == "JointModelRevoluteUnaligned":
            motion, axis = "revolute", tuple(float(a) for a in model.joints[j].axis)
        else:
            raise ModelError(f"the kinematic chain has no rule for Pinocchio joint {kind}")
        joints.append(
            ChainJoint(
                model.names[j],
                np.array(placement.rotation),
                np.array(placement.translation),
                motion,
                axis,
            )
        )
    if not joints or joints[0].kind != "planar" or any(j.kind != "revolute" for j in joints[1:]):
        raise ModelError("the end-effector chain must be a planar root followed by revolutes")
    return KinematicChain(
        frame, tuple(joints), np.array(model.frames[frame_id].placement.translation)
    )


@functools.cache
def ee_chain() -> KinematicChain:
    """The chain of the shared model's end effector (``spec.EE_FRAME``)."""
    chain = read_chain(pinocchio_model(), spec.EE_FRAME)
    if len(chain.arm_joints) != len(spec.ARM_JOINTS):
        raise ModelError(f"expected {len(spec.ARM_JOINTS)} arm joints on the end-effector chain")
    return chain


# --- the one walk -----------------------------------------------------------------------
def _walk(chain: KinematicChain, ops: SimpleNamespace, base_pose: Any, arm_q: Any) -> Any:
    """``p_ee`` for one backend: ``ops`` builds constants, rotations and products."""
    rot, pos = ops.eye(), ops.zeros()
    arm = 0
    for joint in chain.joints:
        pos = pos + ops.matvec(rot, ops.const(joint.translation))
        rot = ops.matmul(rot, ops.const(joint.rotation))
        if joint.kind == "planar":
            x, y, yaw = ops.split3(base_pose)
            pos = pos + ops.matvec(rot, ops.planar(x, y))
            rot = ops.matmul(rot, ops.rot_axis((0.0, 0.0, 1.0), yaw))
        else:
            rot = ops.matmul(rot, ops.rot_axis(joint.axis, ops.column(arm_q, arm)))
            arm += 1
    return pos + ops.matvec(rot, ops.const(chain.tip))


def _rodrigues(axis, cos, sin, eye, const):
    """``I + sin K + (1 - cos) K^2`` for a unit ``axis`` (skew matrix ``K``)."""
    x, y, z = axis
    k = np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])
    return eye + sin * const(k) + (1 - cos) * const(k @ k)


# --- numpy (any batch shape) ------------------------------------------------------------
def _np_rot(axis, angle):
    c, s = np.cos(angle), np.sin(angle)
    if tuple(axis) == (0.0, 0.0, 1.0):
        o, z = np.ones_like(c), np.zeros_like(c)
        return np.stack([c, -s, z, s, c, z, z, z, o], -1).reshape(*np.shape(c), 3, 3)
    return _rodrigues(axis, c[..., None, None], s[..., None, None], np.eye(3), np.asarray)


_NUMPY = SimpleNamespace(
    eye=lambda: np.eye(3),
    zeros=lambda: np.zeros(3),
    const=np.asarray,
    matvec=lambda r, v: (r @ v[..., None])[..., 0],
    matmul=np.matmul,
    split3=lambda b: (b[..., 0], b[..., 1], b[..., 2]),
    planar=lambda x, y: np.stack([x, y, np.zeros_like(x)], -1),
    column=lambda q, i: q[..., i],
    rot_axis=_np_rot,
)


def ee_position(base_pose: np.ndarray, arm_q: np.ndarray) -> np.ndarray:
    """End-effector position(s) ``(..., 3)`` in the world frame, numpy."""
    base = np.asarray(base_pose, dtype=float)
    return _walk(ee_chain(), _NUMPY, base, np.asarray(arm_q, dtype=float))


# --- casadi -----------------------------------------------------------------------------
@functools.cache
def _casadi_ops() -> SimpleNamespace:
    import casadi as ca

    def rot(axis, angle):
        c, s = ca.cos(angle), ca.sin(angle)
        if tuple(axis) == (0.0, 0.0, 1.0):  # the common case, kept exactly sparse
            return ca.vertcat(ca.horzcat(c, -s, 0), ca.horzcat(s, c, 0), ca.horzcat(0, 0, 1))
        return _rodrigues(axis, c, s, ca.DM(np.eye(3)), ca.DM)

    return SimpleNamespace(
        eye=lambda: ca.SX.eye(3),
        zeros=lambda: ca.SX.zeros(3, 1),
        const=ca.DM,
        matvec=lambda r, v: r @ v,
        matmul=lambda a, b: a @ b,
        split3=lambda b: (b[0], b[1], b[2]),
        planar=lambda x, y: ca.vertcat(x, y, 0),
        column=lambda q, i: q[i],
        rot_axis=rot,
    )


@functools.cache
def casadi_ee_function() -> Any:
    """casadi ``ee(base_pose[3], arm_q[7]) -> p[3]`` of the end effector (world frame)."""
    import casadi as ca

    base = ca.SX.sym("base_pose", 3)
    arm = ca.SX.sym("arm_q", len(spec.ARM_JOINTS))
    p = _walk(ee_chain(), _casadi_ops(), base, arm)
    return ca.Function("ee", [base, arm], [p], ["base_pose", "arm_q"], ["p"])


@functools.cache
def casadi_ee_jacobian_function() -> Any:
    """casadi ``ee_jac(base_pose[3], arm_q[7]) -> d p / d (base_pose, arm_q)`` (3 x 10)."""
    import casadi as ca

    base = ca.SX.sym("base_pose", 3)
    arm = ca.SX.sym("arm_q", len(spec.ARM_JOINTS))
    jac = ca.jacobian(casadi_ee_function()(base, arm), ca.vertcat(base, arm))
    return ca.Function("ee_jac", [base, arm], [jac], ["base_pose", "arm_q"], ["jac"])


# --- torch (batched) --------------------------------------------------------------------
class TorchKinematics:
    """``ee_position(base_pose (B, 3), arm_q (B, 7)) -> (B, 3)``, the chain in torch."""

    def __init__(self, dtype: Any = None) -> None:
        import torch

        self.dtype = dtype or torch.float32
        self.chain = ee_chain()

        def rot(axis, angle):
            c, s = torch.cos(angle), torch.sin(angle)
            if tuple(axis) == (0.0, 0.0, 1.0):
                o, z = torch.ones_like(c), torch.zeros_like(c)
                rows = torch.stack([c, -s, z, s, c, z, z, z, o], dim=-1)
                return rows.reshape(*c.shape, 3, 3)
            return _rodrigues(
                axis, c[..., None, None], s[..., None, None], torch.eye(3, dtype=self.dtype), const
            )

        def const(value):
            return torch.as_tensor(np.asarray(value), dtype=self.dtype)

        self._ops = SimpleNamespace(
            eye=lambda: torch.eye(3, dtype=self.dtype),
            zeros=lambda: torch.zeros(3, dtype=self.dtype),
            const=const,
            matvec=lambda r, v: (r @ v.unsqueeze(-1)).squeeze(-1),
            matmul=torch.matmul,
            split3=lambda b: (b[..., 0], b[..., 1], b[..., 2]),
            planar=lambda x, y: torch.stack([x, y, torch.zeros_like(x)], dim=-1),
            column=lambda q, i: q[..., i],
            rot_axis=rot,
        )

    def ee_position(self, base_pose: Any, arm_q: Any) -> Any:
        return _walk(self.chain, self._ops, base_pose, arm_q)


__all__ = [
    "ChainJoint",
    "KinematicChain",
    "TorchKinematics",
    "casadi_ee_function",
    "casadi_ee_jacobian_function",
    "ee_chain",
    "ee_position",
    "read_chain",
]
