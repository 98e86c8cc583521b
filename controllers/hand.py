"""What the decentralized arm can infer about the base from its own local observations.

The arm agent sees its joints (``arm_q``), the hand (``ee_pos``, world frame) and the target --
not the base. With ``r(q)`` the hand in the base frame (its own FK; the mount is known) the
world hand is ``p = p_base + R(yaw) r``: three unknowns (base x, y, yaw) and two horizontal
equations, so one snapshot does not give the yaw. Three facts do:

1. **The start.** The arm knows where the base started: ``base_start``, a declared prior
   (observation set ``local+start``). Without it the start heading is not observable from
   the arm's observations while the base moves: every ``yaw0`` explains the hand's motion by
   some base motion, so only fact 3 (a still base) could tell, and only once the base stops.
2. **The wheels do not slip sideways.** The base moves along its heading only, so
   ``dp = v dt h(yaw) + dyaw (z x R(yaw) r) + R(yaw) dr``; in the base frame the lateral
   component of the unexplained motion ``R(-yaw) dp - dr`` is ``dyaw * r_x``: the yaw *rate*
   is observable wherever the hand is ahead of (or behind) the base (``|r_x|`` not small,
   which is also what the base agent's own 2x2 Jacobian needs). The observer dead-reckons
   ``yaw += [R(-yaw) dp - dr]_y / r_x`` every step (midpoint yaw, clipped to the Husky's yaw
   rate). The position noise does not accumulate: the increments telescope while the yaw
   changes slowly.
3. **A still base.** Over a window of ``window`` steps in which the base stands still, the
   hand moves only as the arm moves it: ``B = p(t) - p(t - W) = R(yaw) A`` with
   ``A = r(t) - r(t - W)``. The residual ``|B - R(yaw) A|`` tells *whether the base moved
   the hand* (``base_still``, with persistence), and a window in which the arm itself
   moved the hand at least ``min_motion`` corrects the yaw toward the window's own rotation
   ``angle(B) - angle(A)`` (weighted by how far the hand moved against the sensor noise).

Both displacements span whole steps or windows of positions, so ``sensor_noise`` (1 cm on
``ee_pos`` and ``arm_q``) does not grow with time. ``arm_qd`` (noise-free) is not used: sampled
at the end of each control step it misses ~20 % of the servo's motion within the step.
"""

from __future__ import annotations

from collections import deque

import numpy as np

from decentral.robot import LIMITS, Kinematics
from decentral.task.reach import CONTROL_DT


def _rotate(yaw: float, xy: np.ndarray) -> np.ndarray:
    c, s = np.cos(yaw), np.sin(yaw)
    return np.array([c * xy[0] - s * xy[1], s * xy[0] + c * xy[1]])


def _wrap(angle: float) -> float:
    return float(np.arctan2(np.sin(angle), np.cos(angle)))


class HandMotionObserver:
    """Base yaw and "is the base still?" from the arm's local observation (module docstring)."""

    def __init__(
        self,
        window: int = 20,
        still_tolerance: float = 0.05,
        still_steps: int = 10,
        min_motion: float = 0.02,
        noise: float = 0.02,
        min_lever: float = 0.15,
        correction: float = 1.0,
        control_dt: float = CONTROL_DT,
        kinematics: Kinematics | None = None,
    ) -> None:
        """``window`` steps per displacement pair; ``still_tolerance`` [m]: the largest
        ``|B - R(yaw) A|`` over a window for a still base (covers ``sensor_noise``, 1 cm per
        axis, and a few degrees of yaw error); ``still_steps``: consecutive windows to declare
        the base still (twice as many to declare it moving again); ``min_motion`` [m]: least
        arm motion in a window to correct the yaw; ``noise`` [m]: the displacement noise the
        correction weighs against; ``min_lever`` [m]: no dead reckoning while the hand is
        closer than this ahead of or behind the base (``r_x``)."""
        self.window, self.still_tolerance, self.still_steps = window, still_tolerance, still_steps
        self.min_motion, self.noise, self.min_lever = min_motion, noise, min_lever
        self.correction = correction
        self.max_turn = float(LIMITS.base_velocity[1]) * control_dt
        self.kinematics = kinematics or Kinematics()
        self.reset()

    def reset(self) -> None:
        #: estimated base yaw [rad]
        self.yaw = 0.0
        #: whether, over the last windows, nobody but the arm moved the hand
        self.base_still = False
        #: last window's ``|B - R(yaw) A|`` [m] (NaN until a window is full)
        self.residual = np.nan
        self._locals: deque[np.ndarray] = deque(maxlen=self.window + 1)  # hand xy, base frame
        self._hands: deque[np.ndarray] = deque(maxlen=self.window + 1)  # hand xy, world
        self._agree = 0  # consecutive windows for the opposite of the current verdict

    def local_hand(self, arm_q: np.ndarray) -> np.ndarray:
        """The hand in the base frame, from the arm's own joints."""
        return self.kinematics.arm_only_ee_position(arm_q)

    def update(self, arm_q: np.ndarray, ee_pos: np.ndarray, base_start: np.ndarray) -> None:
        """Take one step's observation; updates ``yaw`` and ``base_still``.

        Args:
            arm_q: the arm's joints [rad].
            ee_pos: the hand in the world frame [m].
            base_start: the base's start ``(x, y, yaw)`` (read at the first step only).
        """
        hand = np.array(ee_pos[:2], dtype=float)
        local = self.local_hand(arm_q)[:2]
        if not self._hands:
            self.yaw = _wrap(float(base_start[2]))
        else:
            self._dead_reckon(hand - self._hands[-1], local - self._locals[-1],
                              0.5 * (local + self._locals[-1]))  # fmt: skip
        self._locals.append(local)
        self._hands.append(hand)
        if len(self._hands) > self.window:
            self._window()

    def _dead_reckon(self, moved: np.ndarray, moved_arm: np.ndarray, lever: np.ndarray):
        if abs(lever[0]) < self.min_lever:
            return
        turn = 0.0
        for _ in range(2):  # the midpoint yaw of the step
            turn = (_rotate(-(self.yaw + 0.5 * turn), moved) - moved_arm)[1] / lever[0]
        self.yaw = _wrap(self.yaw + float(np.clip(turn, -self.max_turn, self.max_turn)))

    def _window(self) -> None:
        moved_arm = self._locals[-1] - self._locals[0]
        moved = self._hands[-1] - self._hands[0]
        self.residual = float(np.linalg.norm(moved - _rotate(self.yaw, moved_arm)))
        still = self.residual <= self.still_tolerance
        reach = float(np.linalg.norm(moved_arm))
        if still and reach >= self.min_motion and self.correction > 0:
            cross = moved_arm[0] * moved[1] - moved_arm[1] * moved[0]
            seen = np.arctan2(cross, moved_arm @ moved)
            weight = self.correction * reach**2 / (reach**2 + self.noise**2) / self.window
            self.yaw = _wrap(self.yaw + weight * _wrap(seen - self.yaw))
        if still != self.base_still:
            self._agree += 1
            # slower to leave "still" than to enter it: the arm's own reaching makes the
            # base move a little, which should not hand the plane back at once
            if self._agree >= self.still_steps * (2 if self.base_still else 1):
                self.base_still, self._agree = still, 0
        else:
            self._agree = 0

    def to_base(self, world_xyz: np.ndarray) -> np.ndarray:
        """A world-frame vector (velocity, displacement) in the base frame, by ``yaw``."""
        v = np.asarray(world_xyz, dtype=float)
        return np.array([*_rotate(-self.yaw, v[:2]), v[2]])
