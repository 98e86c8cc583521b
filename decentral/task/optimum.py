"""The geometric optimum: the smallest end-effector distance a condition leaves reachable.

What is reachable comes from the faults' declarations (:attr:`Condition.reach
<decentral.faults.conditions.Condition.reach>`,
:mod:`decentral.faults.reachable`). With the arm frozen at
``q0`` and the base free, the end effector is a rigid point on the base: it can reach any
``(x, y)`` but only the height ``z(q0)``, so the optimum is ``|z_target - z(q0)|``. In
general it is ``min ||FK(q_free, q_frozen) - p*||`` over the DOFs the condition leaves free
(arm joints within their limits and declared ranges; the base anywhere in the plane, on the
line of its start heading when its yaw is held, turning on the spot when its position is
held), found numerically. A condition with a fault that declares nothing has an unknown
optimum: NaN, with a warning once per condition.

A fault with an onset (:class:`~decentral.faults.timed.Windowed`) is taken in time
(:func:`episode_optimum`): the faults still acting when the episode ends count, from the
state at the latest of their onsets; a fault whose window closed before the end counts as
healed (the robot has the rest of the episode to recover).
"""

from __future__ import annotations

import math
import warnings

import numpy as np
from scipy.optimize import least_squares

from decentral.errors import ConfigError, UnknownOptimumWarning
from decentral.faults.conditions import Condition, InitialState
from decentral.faults.reachable import ARM_DOFS, ReachEffect
from decentral.faults.timed import EDGE_TOL, windows
from decentral.robot import LIMITS, Kinematics, spec

_KIN: Kinematics | None = None
_WARNED: set[str] = set()


def _kinematics() -> Kinematics:
    global _KIN
    if _KIN is None:
        _KIN = Kinematics()
    return _KIN


def _warn_unknown(condition: Condition) -> None:
    if condition.name in _WARNED:
        return
    _WARNED.add(condition.name)
    names = sorted({type(f).__name__ for f in condition.undeclared})
    faults = (
        f"fault {names[0]} declares" if len(names) == 1 else f"faults {', '.join(names)} declare"
    )
    warnings.warn(
        f"condition {condition.name!r}: its {faults} no effect on reach, so the geometric "
        "optimum and the gap are unknown (NaN); declare it by overriding Fault.reach() to "
        "return a decentral.faults.reachable.ReachEffect (ReachEffect.unchanged() if it only "
        "slows or "
        "disturbs)",
        UnknownOptimumWarning,
        stacklevel=3,
    )


class _Base:
    """The base poses the held base DOFs leave: ``pose(x)`` of ``size`` free variables."""

    def __init__(self, held: frozenset[str], start: np.ndarray) -> None:
        self.start = np.asarray(start, dtype=float)
        self.plane = not held  # the pose itself is the variable
        heading = np.array([math.cos(self.start[2]), math.sin(self.start[2])])
        if "yaw" in held:
            # a unicycle that cannot turn drives along its heading; a held x or y stops it
            # unless the heading has no component along that axis
            moves = all(heading["xy".index(c)] == 0.0 for c in held - {"yaw"})
            self.free: tuple[str, ...] = ("s",) if moves else ()
        else:
            self.free = tuple(c for c in ("x", "y", "yaw") if c not in held)
        self.heading = heading
        self.size = len(self.free)

    def pose(self, x: np.ndarray) -> np.ndarray:
        if self.plane:
            return x[:3]
        if self.free == ("s",):
            return np.array([*(self.start[:2] + x[0] * self.heading), self.start[2]])
        pose = self.start.copy()
        for i, c in enumerate(self.free):
            pose["xy".index(c) if c != "yaw" else 2] = x[i]
        return pose

    def first_guess(self, offset: np.ndarray) -> np.ndarray:
        """The free variables that move the start's hand by ``offset`` in the plane."""
        if self.plane:
            return np.array([offset[0], offset[1], 0.0])
        if self.free == ("s",):
            return np.array([float(offset[:2] @ self.heading)])
        guess = {"x": self.start[0] + offset[0], "y": self.start[1] + offset[1]}
        return np.array([guess.get(c, self.start[2]) for c in self.free])


def geometric_optimum(target: np.ndarray, condition: Condition, initial: InitialState) -> float:
    """Best reachable end-effector distance to ``target`` under ``condition`` [m]; NaN when
    a fault of the condition declares no effect on reach (the optimum is unknown)."""
    reach = condition.reach
    if reach is None:
        _warn_unknown(condition)
        return math.nan
    return reach_optimum(target, reach, initial)


def episode_optimum(
    target: np.ndarray,
    condition: Condition,
    initial: InitialState,
    times: np.ndarray,
    base_poses: np.ndarray,
    arm_qs: np.ndarray,
    duration: float,
) -> float:
    """The optimum of one episode of ``duration`` [s] whose state was ``base_poses[k]``,
    ``arm_qs[k]`` at ``times[k]``. Without a fault in time it is :func:`geometric_optimum`
    from ``initial``. With one: the faults still acting at ``duration`` (permanent ones, and
    windows that end at or after it) from the recorded state at the latest onset among them
    (the first row at or after it; the last row if the episode ended earlier); the faults
    whose window ended before ``duration`` are left out (the robot recovers)."""
    timed = windows(condition.faults)
    if not timed:
        return geometric_optimum(target, condition, initial)
    lasting = tuple(f for f in condition.faults if f not in timed or f.lasts(duration))
    onset = max((f.start for f in windows(lasting)), default=0.0)
    state = initial
    if onset > 0.0 and len(times):
        k = int(np.searchsorted(times, onset - EDGE_TOL))
        k = min(k, len(times) - 1)
        pose, arm = np.array(base_poses[k], dtype=float), np.array(arm_qs[k], dtype=float)
        if not (np.all(np.isfinite(pose)) and np.all(np.isfinite(arm))):
            return math.nan  # the state went non-finite before the onset
        state = InitialState(pose, arm)
    return geometric_optimum(target, Condition(condition.name, lasting), state)


def reach_optimum(target: np.ndarray, reach: ReachEffect, initial: InitialState) -> float:
    """Best end-effector distance to ``target`` over what ``reach`` leaves free [m]."""
    kin = _kinematics()
    target = np.asarray(target, dtype=float)
    base = _Base(reach.base_removed, initial.base_pose)
    arm_free = ~np.array(reach.arm_removed)
    arm_lower, arm_upper = LIMITS.arm_lower.copy(), LIMITS.arm_upper.copy()
    for name, low, high in reach.ranges:
        j = ARM_DOFS.index(name)
        if not (low < LIMITS.arm_upper[j] and high > LIMITS.arm_lower[j]):
            raise ConfigError(
                f"the range of {name} [{low}, {high}] rad lies outside its limits "
                f"[{LIMITS.arm_lower[j]}, {LIMITS.arm_upper[j]}]; accepted: a range within them"
            )
        arm_lower[j], arm_upper[j] = max(arm_lower[j], low), min(arm_upper[j], high)
    if base.plane and not arm_free.any():
        return float(abs(target[2] - kin.arm_only_ee_position(initial.arm_q)[2]))
    if base.size == 0 and not arm_free.any():
        return float(np.linalg.norm(kin.ee_position(initial.base_pose, initial.arm_q) - target))

    def unpack(x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        pose = base.pose(x) if base.size else initial.base_pose
        arm = initial.arm_q.copy()
        arm[arm_free] = x[base.size :]
        return pose, arm

    def residual(x: np.ndarray) -> np.ndarray:
        return kin.ee_position(*unpack(x)) - target

    lower = np.concatenate(([-np.inf] * base.size, arm_lower[arm_free]))
    upper = np.concatenate(([np.inf] * base.size, arm_upper[arm_free]))
    best = np.inf
    rng = np.random.default_rng(0)  # deterministic multi-start
    starts = [initial.arm_q, spec.ARM_HOME] + [
        rng.uniform(LIMITS.arm_lower, LIMITS.arm_upper) for _ in range(4)
    ]
    if not arm_free.any():
        starts = starts[:1]  # the base alone: a distance to a line or a circle, one start
    if base.plane:
        offset = target - kin.arm_only_ee_position(initial.arm_q)
    else:  # a base that cannot go anywhere starts from where it is
        offset = target - kin.ee_position(initial.base_pose, initial.arm_q)
    base0 = base.first_guess(offset) if base.size else np.zeros(0)
    for arm_start in starts:
        x0 = np.concatenate(
            (base0, np.clip(arm_start, LIMITS.arm_lower, LIMITS.arm_upper)[arm_free])
        )
        x0 = np.clip(x0, lower + 1e-9, upper - 1e-9)
        fit = least_squares(residual, x0, bounds=(lower, upper), xtol=1e-12, ftol=1e-12)
        best = min(best, float(np.linalg.norm(fit.fun)))
        if best < 1e-6:
            break
    return best
