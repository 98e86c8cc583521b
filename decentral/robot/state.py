"""The robot's state as the simulators, the faults and the trace share it (no physics here).

:class:`InitialState` is where an episode starts (a perturbed start is a fault that moves
it); :data:`ARM_TORQUE` names the applied joint torques a simulator reports beside the
signals. Both live here, with the robot, so the faults and the episode record read them
without loading a simulator.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class InitialState:
    """Where an episode starts: base pose ``(x, y, yaw)`` and arm joints."""

    base_pose: np.ndarray
    arm_q: np.ndarray


#: the name of the applied arm joint torques [N m] beside the signals: part of the true
#: state a simulator reports (for the torque metric), never an observable signal
ARM_TORQUE = "arm_torque"
