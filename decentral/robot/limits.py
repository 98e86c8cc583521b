"""Every command limit, and the one function that enforces them.

Base: unicycle ``(v, omega)`` within the Husky's velocity and acceleration limits.
Arm: seven joint velocities within the Panda URDF's velocity limits, integrated into a
joint reference that never leaves the URDF's position range.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from decentral.robot import spec
from decentral.robot.panda import arm_joint_limits


def _arm(index: int) -> np.ndarray:
    return arm_joint_limits()[index].copy()


@dataclass(frozen=True)
class Limits:
    """Limits of the composed robot (SI units)."""

    base_velocity: np.ndarray = field(default_factory=lambda: spec.BASE_LIMITS.velocity)
    base_acceleration: np.ndarray = field(default_factory=lambda: spec.BASE_LIMITS.acceleration)
    arm_lower: np.ndarray = field(default_factory=lambda: _arm(0))
    arm_upper: np.ndarray = field(default_factory=lambda: _arm(1))
    arm_velocity: np.ndarray = field(default_factory=lambda: _arm(2))

    def clip_base(self, command: np.ndarray, previous: np.ndarray, dt: float) -> np.ndarray:
        """Clip ``(v, omega)`` to the velocity box, then rate-limit by the acceleration box."""
        # two scalars: plain floats beat numpy's per-call overhead in this hot loop
        out = np.empty(2)
        for i in (0, 1):
            step = float(self.base_acceleration[i]) * dt
            vmax = float(self.base_velocity[i])
            prev = float(previous[i])
            out[i] = min(max(float(command[i]), -vmax, prev - step), vmax, prev + step)
        return out

    def clip_arm_velocity(self, command: np.ndarray) -> np.ndarray:
        return np.minimum(np.maximum(command, -self.arm_velocity), self.arm_velocity)

    def clip_arm_position(self, q: np.ndarray) -> np.ndarray:
        return np.minimum(np.maximum(q, self.arm_lower), self.arm_upper)


LIMITS = Limits()
