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

try:  # numpy's clip ufunc: one call where maximum + minimum take two (np.clip's own wrapper
    # costs more than both); it selects, never rounds, so the results are the same bits
    from numpy._core.umath import clip as _clip
except ImportError:  # pragma: no cover - private in numpy 2

    def _clip(x, lower, upper, out=None):
        out = np.maximum(x, lower, out=out)
        return np.minimum(out, upper, out=out)


def _clamp(x: float, lower: float, lower2: float, upper: float, upper2: float) -> float:
    """``min(max(x, lower, lower2), upper, upper2)`` without the builtins' call overhead; the
    first extreme wins ties, as in the builtins, so the result is the same float."""
    if lower > x:
        x = lower
    if lower2 > x:
        x = lower2
    if upper < x:
        x = upper
    if upper2 < x:
        x = upper2
    return x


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

    def __post_init__(self) -> None:
        # derived once, as the control loop clips every step (the limits are read here: to
        # change them, make a new Limits, e.g. with dataclasses.replace)
        derived = {
            # (v_max, omega_max, a_max, alpha_max) as plain floats
            "_base_box": (*map(float, self.base_velocity), *map(float, self.base_acceleration)),
            "_arm_vmin": -np.asarray(self.arm_velocity, dtype=float),
        }
        for name, value in derived.items():
            object.__setattr__(self, name, value)

    def clip_base(self, command: np.ndarray, previous: np.ndarray, dt: float) -> np.ndarray:
        """Clip ``(v, omega)`` to the velocity box, then rate-limit by the acceleration box."""
        v, omega = self.clip_base_values(
            float(command[0]), float(command[1]), float(previous[0]), float(previous[1]), dt
        )
        out = np.empty(2)
        out[0], out[1] = v, omega
        return out

    def clip_base_values(
        self, v: float, omega: float, prev_v: float, prev_omega: float, dt: float
    ) -> tuple[float, float]:
        """:meth:`clip_base` on plain floats (two scalars: numpy's per-call cost dominates)."""
        vmax, wmax, amax, alpha = self._base_box
        step_v, step_w = amax * dt, alpha * dt
        return (
            _clamp(v, -vmax, prev_v - step_v, vmax, prev_v + step_v),
            _clamp(omega, -wmax, prev_omega - step_w, wmax, prev_omega + step_w),
        )

    def clip_arm_velocity(self, command: np.ndarray) -> np.ndarray:
        """A new array: ``command`` within the joint velocity limits."""
        return _clip(command, self._arm_vmin, self.arm_velocity)

    def clip_arm_position(self, q: np.ndarray) -> np.ndarray:
        return np.minimum(np.maximum(q, self.arm_lower), self.arm_upper)

    def integrate_arm(
        self, reference: np.ndarray, velocity: np.ndarray, dt: float | np.ndarray
    ) -> np.ndarray:
        """A new reference ``clip_arm_position(reference + velocity * dt)``, fused in place
        (``dt`` may be an array of it: the same product, without a scalar conversion)."""
        out = np.multiply(velocity, dt)
        out += reference
        return _clip(out, self.arm_lower, self.arm_upper, out=out)


LIMITS = Limits()
