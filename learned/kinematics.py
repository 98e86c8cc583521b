"""Batched forward kinematics and a batched reaching model in torch, for fast training.

Both are generated from the shared Pinocchio model (:func:`decentral.robot.pinocchio_model`):
the planar root joint ``(x, y, yaw)``, then each arm joint's placement and rotation axis, then
the end-effector frame's placement -- nothing is typed in twice. :class:`BatchedReach` steps
thousands of robots at once with the same command limits as the MuJoCo world
(:class:`decentral.world.World`): the base's velocity box and acceleration rate limit, the
arm's velocity box and joint position clip, both at the world's control period.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin
import torch

from decentral.errors import ModelError
from decentral.observability import SIGNALS
from decentral.robot import LIMITS, spec
from decentral.robot.pinocchio_model import ee_frame_id, pinocchio_model
from decentral.world import DEFAULT_CONTROL_DT

_AXES = {"JointModelRX": 0, "JointModelRY": 1, "JointModelRZ": 2}


class TorchKinematics:
    """End-effector position of a batch of configurations, from the Pinocchio model.

    ``ee_position(base_pose (B, 3), arm_q (B, 7)) -> (B, 3)`` in the world frame.
    """

    def __init__(self, dtype: torch.dtype = torch.float32) -> None:
        model = pinocchio_model()
        frame = model.frames[ee_frame_id(model)]
        chain = []
        joint = frame.parentJoint
        while joint > 0:
            chain.append(joint)
            joint = model.parents[joint]
        chain.reverse()
        if model.joints[chain[0]].shortname() != "JointModelPlanar":
            raise ModelError("the shared model's root joint is not planar")
        self.placements = []  # (rotation (3, 3), translation (3,), axis) per arm joint
        for j in chain[1:]:
            kind = model.joints[j].shortname()
            if kind not in _AXES:
                raise ModelError(f"batched kinematics supports revolute X/Y/Z joints, not {kind}")
            m = model.jointPlacements[j]
            self.placements.append(
                (
                    torch.tensor(m.rotation, dtype=dtype),
                    torch.tensor(m.translation, dtype=dtype),
                    _AXES[kind],
                )
            )
        if len(self.placements) != len(spec.ARM_JOINTS):
            raise ModelError(f"expected {len(spec.ARM_JOINTS)} arm joints on the EE chain")
        self.root = torch.tensor(model.jointPlacements[chain[0]].translation, dtype=dtype)
        self.ee_offset = torch.tensor(frame.placement.translation, dtype=dtype)
        self.dtype = dtype

    def ee_position(self, base_pose: torch.Tensor, arm_q: torch.Tensor) -> torch.Tensor:
        batch = base_pose.shape[0]
        cos, sin = torch.cos(base_pose[:, 2]), torch.sin(base_pose[:, 2])
        zero, one = torch.zeros_like(cos), torch.ones_like(cos)
        rot = torch.stack([cos, -sin, zero, sin, cos, zero, zero, zero, one], dim=-1).reshape(
            batch, 3, 3
        )
        pos = torch.stack([base_pose[:, 0], base_pose[:, 1], zero], dim=-1) + self.root
        for i, (r_fixed, t_fixed, axis) in enumerate(self.placements):
            pos = pos + rot @ t_fixed
            rot = rot @ r_fixed @ _axis_rotation(arm_q[:, i], axis)
        return pos + rot @ self.ee_offset


def _axis_rotation(angle: torch.Tensor, axis: int) -> torch.Tensor:
    c, s = torch.cos(angle), torch.sin(angle)
    o, z = torch.ones_like(c), torch.zeros_like(c)
    if axis == 2:
        rows = [c, -s, z, s, c, z, z, z, o]
    elif axis == 1:
        rows = [c, z, s, z, o, z, -s, z, c]
    else:
        rows = [o, z, z, z, c, -s, z, s, c]
    return torch.stack(rows, dim=-1).reshape(*angle.shape, 3, 3)


def pinocchio_ee_position(base_pose: np.ndarray, arm_q: np.ndarray) -> np.ndarray:
    """Reference FK with Pinocchio itself (for tests)."""
    model = pinocchio_model()
    data = model.createData()
    x, y, yaw = base_pose
    q = np.concatenate(([x, y, np.cos(yaw), np.sin(yaw)], arm_q))
    pin.framesForwardKinematics(model, data, q)
    return data.oMf[ee_frame_id(model)].translation.copy()


@dataclass
class RewardConfig:
    """The paper's shared reward plus the shaping terms we tuned (each one documented).

    ``r = dist_coef * exp(-dist_scale * d) + precision_coef * exp(-d / precision_scale)
    + progress_coef * (d_prev - d) - action_coef * sum(a^2)
    - posture_coef * sum(w_i |q_i - q_n_i|)`` with ``a`` the normalised action in [-1, 1].
    """

    #: the paper's distance term 0.5 * exp(-1.2 d)
    dist_coef: float = 0.5
    dist_scale: float = 1.2
    #: a sharp bonus near the target (not in the paper): the paper's term is almost flat at
    #: centimetre scale, and success here means <= 3 cm
    precision_coef: float = 0.5
    precision_scale: float = 0.05
    #: potential-style progress term on the distance decrease per step (not in the paper)
    progress_coef: float = 5.0
    #: the paper's action penalty 0.01 * sum(a^2)
    action_coef: float = 0.01
    #: the paper's posture penalty is 0.06; it outweighs reaching low targets, so lowered
    posture_coef: float = 0.01
    posture_weights: tuple[float, ...] = (1.5, 1.0, 1.5, 1.0, 1.0, 2.0, 1.0)


@dataclass
class ModelConfig:
    """What the batched model simulates (units SI; ranges as in the paper's training)."""

    control_dt: float = DEFAULT_CONTROL_DT
    #: training episode length in control steps (10 s at 20 Hz)
    episode_steps: int = 200
    target_low: tuple[float, float, float] = (-3.0, -3.0, 0.2)
    target_high: tuple[float, float, float] = (3.0, 3.0, 1.2)
    #: arm action 1.0 maps to this joint speed [rad/s] (then clipped to the URDF limits)
    arm_action_scale: float = 1.0
    #: uniform noise [rad] on the arm's start around home (0 = always home)
    arm_start_noise: float = 0.05
    #: train under faults: fraction of episodes with the arm disabled (0 = nominal only)
    disabled_arm_fraction: float = 0.0


SIGNAL_ORDER = ("base_pose", "base_vel", "arm_q", "arm_qd", "ee_pos", "target")


def signal_slices() -> dict[str, slice]:
    """Where each signal sits in the flat global state vector the batched model returns."""
    out, start = {}, 0
    for name in SIGNAL_ORDER:
        size = SIGNALS[name][0]
        out[name] = slice(start, start + size)
        start += size
    return out


STATE_SIZE = sum(SIGNALS[s][0] for s in SIGNAL_ORDER)


class BatchedReach:
    """``num_envs`` robots reaching targets, stepped together (auto-resetting on time-out).

    Actions are normalised: ``a[:, :2]`` times the base velocity limits is ``(v, omega)``,
    ``a[:, 2:]`` times ``arm_action_scale`` is the joint velocity command.
    """

    action_size = 9

    def __init__(
        self,
        num_envs: int,
        model: ModelConfig | None = None,
        reward: RewardConfig | None = None,
        seed: int = 0,
    ) -> None:
        self.n = num_envs
        self.cfg = model or ModelConfig()
        self.rew = reward or RewardConfig()
        self.gen = torch.Generator().manual_seed(seed)
        self.kin = TorchKinematics()
        f = torch.float32
        self.v_max = torch.tensor(LIMITS.base_velocity, dtype=f)
        self.a_max = torch.tensor(LIMITS.base_acceleration, dtype=f)
        self.qd_max = torch.tensor(LIMITS.arm_velocity, dtype=f)
        self.q_low = torch.tensor(LIMITS.arm_lower, dtype=f)
        self.q_high = torch.tensor(LIMITS.arm_upper, dtype=f)
        self.home = torch.tensor(spec.ARM_HOME, dtype=f)
        self.weights = torch.tensor(self.rew.posture_weights, dtype=f)
        self.t_low = torch.tensor(self.cfg.target_low, dtype=f)
        self.t_high = torch.tensor(self.cfg.target_high, dtype=f)
        n = num_envs
        self.base_pose = torch.zeros(n, 3)
        self.base_vel = torch.zeros(n, 2)
        self.arm_q = self.home.repeat(n, 1)
        self.arm_qd = torch.zeros(n, 7)
        self.target = torch.zeros(n, 3)
        self.ee = torch.zeros(n, 3)
        self.arm_enabled = torch.ones(n, 1)
        self.steps = torch.zeros(n, dtype=torch.long)
        self.distance = torch.zeros(n)

    def _uniform(self, shape, low, high) -> torch.Tensor:
        return low + (high - low) * torch.rand(shape, generator=self.gen)

    def reset(self) -> torch.Tensor:
        """Reset every env; episode clocks start staggered so resets spread over time."""
        everything = torch.ones(self.n, dtype=torch.bool)
        self._reset(everything)
        self.steps = torch.randint(0, self.cfg.episode_steps, (self.n,), generator=self.gen)
        return self.state()

    def _reset(self, mask: torch.Tensor) -> None:
        k = int(mask.sum())
        if k == 0:
            return
        self.base_pose[mask] = 0.0
        self.base_vel[mask] = 0.0
        noise = self.cfg.arm_start_noise
        self.arm_q[mask] = torch.clamp(
            self.home + self._uniform((k, 7), -noise, noise), self.q_low, self.q_high
        )
        self.arm_qd[mask] = 0.0
        self.target[mask] = self._uniform((k, 3), self.t_low, self.t_high)
        disabled = torch.rand(k, generator=self.gen) < self.cfg.disabled_arm_fraction
        self.arm_enabled[mask] = (~disabled).float().unsqueeze(1)
        self.steps[mask] = 0
        self.ee[mask] = self.kin.ee_position(self.base_pose[mask], self.arm_q[mask])
        self.distance[mask] = torch.linalg.norm(self.ee[mask] - self.target[mask], dim=1)

    def state(self) -> torch.Tensor:
        """The flat global state ``(num_envs, STATE_SIZE)`` in :data:`SIGNAL_ORDER`."""
        return torch.cat(
            [self.base_pose, self.base_vel, self.arm_q, self.arm_qd, self.ee, self.target], dim=1
        )

    def step(self, action: torch.Tensor):
        """Advance one control step. Returns ``(state, reward, truncated, final_state)``;
        ``final_state`` is the pre-reset state of envs that timed out (for bootstrapping)."""
        dt = self.cfg.control_dt
        a = torch.clamp(action, -1.0, 1.0)
        # base: velocity box, then the acceleration rate limit (as World.apply)
        cmd = torch.clamp(a[:, :2] * self.v_max, -self.v_max, self.v_max)
        step = self.a_max * dt
        cmd = torch.minimum(torch.maximum(cmd, self.base_vel - step), self.base_vel + step)
        v, w = cmd[:, 0], cmd[:, 1]
        yaw_mid = self.base_pose[:, 2] + 0.5 * w * dt
        self.base_pose = self.base_pose + torch.stack(
            [v * torch.cos(yaw_mid) * dt, v * torch.sin(yaw_mid) * dt, w * dt], dim=1
        )
        self.base_vel = cmd
        # arm: velocity box, integrate the reference, clip to the joint range
        qd = torch.clamp(a[:, 2:] * self.cfg.arm_action_scale, -self.qd_max, self.qd_max)
        qd = qd * self.arm_enabled
        q_new = torch.clamp(self.arm_q + qd * dt, self.q_low, self.q_high)
        self.arm_qd = (q_new - self.arm_q) / dt
        self.arm_q = q_new
        self.ee = self.kin.ee_position(self.base_pose, self.arm_q)
        d = torch.linalg.norm(self.ee - self.target, dim=1)
        r = self.rew
        reward = (
            r.dist_coef * torch.exp(-r.dist_scale * d)
            + r.precision_coef * torch.exp(-d / r.precision_scale)
            + r.progress_coef * (self.distance - d)
            - r.action_coef * (a**2).sum(dim=1)
            - r.posture_coef * (self.weights * (self.arm_q - self.home).abs()).sum(dim=1)
        )
        self.distance = d
        self.steps += 1
        truncated = self.steps >= self.cfg.episode_steps
        final = self.state()
        self._reset(truncated)
        return self.state(), reward, truncated, final
