"""The simulator protocol: what a physics backend must offer the one pipeline.

A simulator knows nothing of faults, limits or controllers. The pipeline
(:class:`decentral.episode.world.World`) hands it, every control step, an :class:`Actuation` --
commands already through the faults and the limits -- and any external forces, and it
returns the true state as named signals (:data:`decentral.control.observability.SIGNALS`)::

    reset(initial, target) -> signals        step(actuation, forces) -> signals

A new backend is one class here and one :func:`register_simulator` call (or an entry point
in the group ``decentral.simulators``); the runner, the metrics and the faults stay as they
are.
"""

from __future__ import annotations

import abc
import functools
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from importlib.metadata import entry_points
from typing import Any, NamedTuple

import numpy as np

from decentral.errors import ConfigError, UnknownNameError

GROUP = "decentral.simulators"


@dataclass(frozen=True)
class InitialState:
    """Where an episode starts: base pose ``(x, y, yaw)`` and arm joints."""

    base_pose: np.ndarray
    arm_q: np.ndarray


class Actuation(NamedTuple):
    """What reaches the actuators after faults and limits (one control step)."""

    #: unicycle command ``(v [m/s], omega [rad/s])``
    base: np.ndarray
    #: arm joint velocities [rad/s] (what the reference moved by, per second)
    arm: np.ndarray
    #: arm joint position reference [rad] the servos track
    arm_reference: np.ndarray


#: the name of the applied arm joint torques [N m] beside the signals: part of the true
#: state a simulator reports (for the torque metric), never an observable signal
ARM_TORQUE = "arm_torque"

#: an external force: (body name, world-frame force [N])
Force = tuple[str, np.ndarray]


class Simulator(abc.ABC):
    """A physics backend for one robot. ``control_dt`` is the period of :meth:`step`."""

    control_dt: float

    @abc.abstractmethod
    def reset(self, initial: InitialState, target: np.ndarray) -> dict[str, np.ndarray]:
        """Put the robot at ``initial`` at rest, the target marker at ``target``.

        Args:
            initial: the base pose and arm joints to start from.
            target: the target ``(x, y, z)`` [m] in the world frame.

        Returns:
            The true state as signals (:data:`~decentral.control.observability.SIGNALS`).
        """

    @abc.abstractmethod
    def step(self, actuation: Actuation, forces: Sequence[Force] = ()) -> dict[str, np.ndarray]:
        """Advance one control period under ``actuation`` (and ``forces`` throughout it).

        Args:
            actuation: what reaches the actuators this step, after faults and limits.
            forces: external forces held throughout the step.

        Returns:
            The true state as signals after the step (and, where the backend measures it,
            the applied arm torques under :data:`ARM_TORQUE`).

        Raises:
            SimulationError: the state became unstable.
        """


def physics_substeps(control_dt: float, timestep: float) -> int:
    """Physics steps per control step; a ConfigError unless ``control_dt`` is a positive
    whole multiple of the physics ``timestep``."""
    substeps = control_dt / timestep
    if control_dt <= 0 or abs(substeps - round(substeps)) > 1e-9:
        raise ConfigError(
            f"control_dt {control_dt} must be a positive multiple of the physics step {timestep}"
        )
    return round(substeps)


SimulatorFactory = Callable[..., Simulator]
_SIMULATORS: dict[str, SimulatorFactory] = {}


def register_simulator(name: str, factory: SimulatorFactory) -> SimulatorFactory:
    """Make ``factory(control_dt=..., **options) -> Simulator`` available by ``name``."""
    _SIMULATORS[name] = factory
    return factory


@functools.cache
def _entry_point_simulators() -> dict[str, Any]:
    return {ep.name: ep for ep in entry_points(group=GROUP)}


def available_simulators() -> list[str]:
    return sorted({*_SIMULATORS, *_entry_point_simulators()})


def make_simulator(name: str, control_dt: float, **options: Any) -> Simulator:
    """A new simulator of the registered kind ``name``."""
    if name not in _SIMULATORS and name in _entry_point_simulators():
        try:
            register_simulator(name, _entry_point_simulators()[name].load())
        except Exception as exc:
            raise ConfigError(f"simulator {name!r} failed to load: {exc}") from exc
    if name not in _SIMULATORS:
        raise UnknownNameError("simulator", name, available_simulators())
    return _SIMULATORS[name](control_dt=control_dt, **options)
