"""The geometric optimum: the smallest end-effector distance a condition leaves reachable.

With the arm frozen at ``q0`` the end effector is a rigid point on the base, so it can reach
any ``(x, y)`` but only the height ``z(q0)``: the optimum is ``|z_target - z(q0)|``. In
general the optimum is ``min ||FK(q_free, q_frozen) - p*||`` over the DOFs the condition
leaves free (arm within its joint limits, base anywhere in the plane), found numerically.
"""

from __future__ import annotations

import numpy as np
from scipy.optimize import least_squares

from decentral.conditions import Condition, InitialState
from decentral.robot import LIMITS, Kinematics, spec

_KIN: Kinematics | None = None


def _kinematics() -> Kinematics:
    global _KIN
    if _KIN is None:
        _KIN = Kinematics()
    return _KIN


def geometric_optimum(target: np.ndarray, condition: Condition, initial: InitialState) -> float:
    """Best reachable end-effector distance to ``target`` under ``condition`` [m]."""
    kin = _kinematics()
    target = np.asarray(target, dtype=float)
    base_free = "base" not in condition.disabled_agents
    arm_free = np.ones(7, dtype=bool)
    if "arm" in condition.disabled_agents:
        arm_free[:] = False
    arm_free[list(condition.locked_arm_joints)] = False
    if base_free and not arm_free.any():
        return float(abs(target[2] - kin.arm_only_ee_position(initial.arm_q)[2]))

    def unpack(x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        base = x[:3] if base_free else initial.base_pose
        arm = initial.arm_q.copy()
        arm[arm_free] = x[3 if base_free else 0 :]
        return base, arm

    def residual(x: np.ndarray) -> np.ndarray:
        return kin.ee_position(*unpack(x)) - target

    lower = np.concatenate(([-np.inf] * 3 if base_free else [], LIMITS.arm_lower[arm_free]))
    upper = np.concatenate(([np.inf] * 3 if base_free else [], LIMITS.arm_upper[arm_free]))
    best = np.inf
    rng = np.random.default_rng(0)  # deterministic multi-start
    starts = [initial.arm_q, spec.ARM_HOME] + [
        rng.uniform(LIMITS.arm_lower, LIMITS.arm_upper) for _ in range(4)
    ]
    for arm_start in starts:
        base_start = target - kin.arm_only_ee_position(initial.arm_q)
        base0 = np.array([base_start[0], base_start[1], 0.0]) if base_free else np.zeros(0)
        x0 = np.concatenate(
            (base0, np.clip(arm_start, LIMITS.arm_lower, LIMITS.arm_upper)[arm_free])
        )
        x0 = np.clip(x0, lower + 1e-9, upper - 1e-9)
        fit = least_squares(residual, x0, bounds=(lower, upper), xtol=1e-12, ftol=1e-12)
        best = min(best, float(np.linalg.norm(fit.fun)))
        if best < 1e-6:
            break
    return best
