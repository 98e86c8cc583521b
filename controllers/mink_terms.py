"""The base's terms for mink that mink lacks: the no-side-slip equality and the command-rate
limits (joint accelerations, base accelerations, the wheel-speed budget) as QP rows."""

from __future__ import annotations

import mink
import mujoco
import numpy as np

from decentral.robot import LIMITS, spec
from decentral.robot import mujoco_model as mjm


class NonHolonomicConstraint(mink.Task):
    """Equality ``-sin(yaw) xdot + cos(yaw) ydot = 0`` on the planar base's tangent space."""

    def __init__(self, model: mujoco.MjModel) -> None:
        super().__init__(cost=np.ones(1), gain=1.0)
        self._x, self._y, self._yaw = (model.joint(n).dofadr[0] for n in spec.BASE_JOINTS)
        self._yaw_q = model.joint("base_yaw").qposadr[0]
        self._nv = model.nv

    def compute_error(self, configuration: mink.Configuration) -> np.ndarray:
        return np.zeros(1)

    def compute_jacobian(self, configuration: mink.Configuration) -> np.ndarray:
        yaw = configuration.q[self._yaw_q]
        jac = np.zeros((1, self._nv))
        jac[0, self._x], jac[0, self._y] = -np.sin(yaw), np.cos(yaw)
        return jac


class CommandRateLimit(mink.Limit):
    """The robot's command limits that couple one step to the last, as QP inequalities on
    ``dq = qdot dt`` (mink's own limits cover position and velocity boxes):

    * each arm joint: ``|qdot_i - qdot_prev_i| <= qdd_max_i dt``;
    * the base (unless frozen), with ``v = cos(yaw) xdot + sin(yaw) ydot``:
      ``|v - v_prev| <= a_v dt``, ``|omega - omega_prev| <= a_omega dt`` and the wheel budget
      ``+-v +- omega B/2 <= w_max``.

    The previous command is this IK's last solution (zero after :meth:`reset`), so a plan
    never asks the actuators for more than the world's pipeline will pass.
    """

    def __init__(self, model: mujoco.MjModel, control_dt: float, with_base: bool) -> None:
        self.nv = model.nv
        self.control_dt = control_dt
        self.arm = mjm.index("arm_qvel")
        self.base = mjm.index("base_qvel")  # x, y, yaw
        self.yaw = int(mjm.index("base_qpos")[2])
        self.with_base = with_base
        self.reset()

    def reset(self) -> None:
        self.arm_previous = np.zeros(len(self.arm))
        self.base_previous = np.zeros(2)  # (v, omega)

    def remember(self, qdot: np.ndarray, yaw: float) -> None:
        """This step's solution, as the commands it becomes."""
        vx, vy, omega = qdot[self.base]
        self.base_previous = np.array([np.cos(yaw) * vx + np.sin(yaw) * vy, omega])
        self.arm_previous = qdot[self.arm].copy()

    def compute_qp_inequalities(
        self, configuration: mink.Configuration, dt: float
    ) -> mink.Constraint:
        step = self.control_dt
        rows, bounds = [], []

        def window(row: np.ndarray, now: float, change: float) -> None:
            rows.extend([row, -row])
            bounds.extend([(now + change) * dt, -(now - change) * dt])

        for i, dof in enumerate(self.arm):
            row = np.zeros(self.nv)
            row[dof] = 1.0
            window(row, self.arm_previous[i], LIMITS.arm_acceleration[i] * step)
        if self.with_base:
            yaw = configuration.q[self.yaw]
            forward, turn = np.zeros(self.nv), np.zeros(self.nv)
            forward[self.base[:2]] = np.cos(yaw), np.sin(yaw)
            turn[self.base[2]] = 1.0
            v_prev, w_prev = self.base_previous
            window(forward, v_prev, LIMITS.base_acceleration[0] * step)
            window(turn, w_prev, LIMITS.base_acceleration[1] * step)
            half = LIMITS.effective_track / 2
            for sv in (1.0, -1.0):
                for sw in (1.0, -1.0):
                    rows.append(sv * forward + sw * half * turn)
                    bounds.append(LIMITS.wheel_speed * dt)
        return mink.Constraint(G=np.array(rows), h=np.array(bounds))


__all__ = ["CommandRateLimit", "NonHolonomicConstraint"]
