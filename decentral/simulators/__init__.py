"""Physics backends behind one protocol (:class:`Simulator`): reset, then step actuations.

* ``kinematic`` (:mod:`decentral.simulators.kinematic`) -- MuJoCo with a planar base on
  stiff velocity servos and position-servoed arm joints: the default.
* ``wheeled`` (:mod:`decentral.simulators.wheeled`) -- MuJoCo with the Husky on four wheels
  with friction (skid steering) and torque-limited arm servos: the physical world.
"""

from decentral.simulators.base import (
    ARM_TORQUE,
    SIMULATORS,
    Actuation,
    Force,
    InitialState,
    Simulator,
    available_simulators,
    make_simulator,
    register_simulator,
)
from decentral.simulators.kinematic import KinematicMuJoCo
from decentral.simulators.wheeled import WheeledMuJoCo

register_simulator("kinematic", KinematicMuJoCo)
register_simulator("wheeled", WheeledMuJoCo)

__all__ = [
    "ARM_TORQUE",
    "SIMULATORS",
    "Actuation",
    "Force",
    "InitialState",
    "KinematicMuJoCo",
    "Simulator",
    "available_simulators",
    "make_simulator",
    "register_simulator",
]
