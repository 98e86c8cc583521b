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
from collections.abc import Callable, Sequence
from typing import Any, NamedTuple

import numpy as np

from decentral.errors import ConfigError, UnknownNameError
from decentral.registry import SIMULATOR_GROUP, Registry
from decentral.robot.state import ARM_TORQUE, InitialState  # noqa: F401  (the protocol's data)


class Actuation(NamedTuple):
    """What reaches the actuators after faults and limits (one control step)."""

    #: unicycle command ``(v [m/s], omega [rad/s])``
    base: np.ndarray
    #: arm joint velocities [rad/s] (what the reference moved by, per second)
    arm: np.ndarray
    #: arm joint position reference [rad] the servos track
    arm_reference: np.ndarray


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
#: simulator factories by name: those of :func:`register_simulator`, then the
#: ``decentral.simulators`` entry points (scanned on first use)
SIMULATORS: Registry[SimulatorFactory] = Registry("simulator", SIMULATOR_GROUP)


def register_simulator(name: str, factory: SimulatorFactory) -> SimulatorFactory:
    """Make ``factory(control_dt=..., **options) -> Simulator`` available by ``name``
    (replaces a same-named one).

    Args:
        name: the name :func:`make_simulator` takes.
        factory: a callable returning a :class:`Simulator`.

    Returns:
        ``factory``.
    """
    return SIMULATORS.register(name, factory, replace=True)


def available_simulators() -> list[str]:
    """Every simulator name :func:`make_simulator` takes, sorted."""
    return sorted(SIMULATORS.names())


def make_simulator(name: str, control_dt: float, **options: Any) -> Simulator:
    """A new simulator of the registered kind ``name``.

    Args:
        name: a name out of :func:`available_simulators`.
        control_dt: the control period [s].
        **options: passed on to the factory.

    Returns:
        The simulator; an unknown name is an :class:`UnknownNameError` listing the names.
    """
    if name not in SIMULATORS:
        raise UnknownNameError("simulator", name, available_simulators())
    return SIMULATORS.get(name)(control_dt=control_dt, **options)
