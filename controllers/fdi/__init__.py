"""Residual-based fault detection and isolation, and the observers behind it.

* :class:`HealthMonitor` (:mod:`.monitor`) -- per DOF (base ``v``, ``omega``, arm joints),
  is the commanded motion executed? Gain estimates from commanded vs observed velocities,
  dead / weak / healthy verdicts with persistence.
* :class:`FaultAwareIKPI` (``ikpi-fdi``) and :class:`FaultAwareMPC` (``mpc-fdi``)
  (:mod:`.controllers`) -- the centralized controllers re-planned on what still works.
* :class:`HandMotionObserver` (:mod:`.hand`) -- what the decentralized arm infers from its own
  observations: the base yaw, and whether anything but itself moves the hand (the base).
"""

from decentral.controllers.fdi.hand import HandMotionObserver
from decentral.controllers.fdi.monitor import DOFS, HealthMonitor

__all__ = [
    "DOFS",
    "FaultAwareIKPI",
    "FaultAwareMPC",
    "HandMotionObserver",
    "HealthMonitor",
]


def __getattr__(name: str):
    # the fault-aware controllers import the IK-PI and MPC modules, which import this
    # package's observer: load them on first use, not at package import
    if name in ("FaultAwareIKPI", "FaultAwareMPC"):
        from decentral.controllers.fdi import controllers

        return getattr(controllers, name)
    raise AttributeError(name)
