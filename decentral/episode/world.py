"""The world: one pipeline between controllers and any simulator backend.

One control step::

    commands -> faults (drop, freeze, filter, delay) -> limits -> lag
             -> simulator.step(actuation, forces)
    simulator signals (true state) -> sensor faults -> read-only observed signals

Faults come from the :class:`~decentral.faults.conditions.Condition` (data that says what each fault
does), limits from :mod:`decentral.robot.limits`, the physics from a
:class:`~decentral.simulators.Simulator` (``"kinematic"`` MuJoCo by default). Every step
returns one :class:`StepResult`; the runner, training envs and videos read only that.
"""

from __future__ import annotations

import warnings
from collections.abc import Mapping
from typing import NamedTuple

import numpy as np

from decentral.control.agents import AGENTS
from decentral.episode.actuation import ActuatorState, actuate, at_rest
from decentral.faults.conditions import Condition, get_condition
from decentral.faults.timed import windows
from decentral.robot import LIMITS, Limits, spec
from decentral.simulators import Actuation, InitialState, Simulator, make_simulator
from decentral.task.reach import CONTROL_DT, DEFAULT_SIMULATOR, EPISODE_DURATION

DEFAULT_CONTROL_DT = CONTROL_DT
DEFAULT_DURATION = EPISODE_DURATION
#: a command beyond this many times its velocity limit draws a warning (once per episode and
#: agent): it is clipped like any other, but it is likely a bug (a unit, a gain)
FAR_CLIP_FACTOR = 10.0


class StepResult(NamedTuple):
    """What one reset or step produced (immutable; its arrays are read-only)."""

    #: seconds since the episode began
    time: float
    #: what controllers may see: the signals after sensor faults, read-only
    observed: dict[str, np.ndarray]
    #: the true state as named signals (what metrics and traces use)
    true: dict[str, np.ndarray]
    #: the commands as applied, per agent, after faults and limits
    applied: dict[str, np.ndarray]


def _zero_command(agent: str) -> np.ndarray:
    return np.zeros(AGENTS[agent].command_size)


def _read_only(*signal_dicts: dict[str, np.ndarray]) -> None:
    # setflags: half the cost of assigning flags.writeable (a value met twice is set twice)
    for signals in signal_dicts:
        for value in signals.values():
            value.setflags(write=False)


class World:
    """A simulator of the robot under one condition, behind the one pipeline.

    ``limits`` are the robot's limits and actuator lag (:class:`~decentral.robot.Limits`).
    A control latency is a condition (``"latency"``, :class:`~decentral.faults.conditions.Latency`),
    so it composes with every fault.

    Args:
        condition: the fault condition, by name or as a
            :class:`~decentral.faults.conditions.Condition`.
        control_dt: the control period [s].
        simulator: a registered backend's name (``"kinematic"``, ``"wheeled"``) or a
            :class:`~decentral.simulators.base.Simulator`, whose own period then applies.
        limits: the robot's velocity and acceleration limits and actuator lag.
        **simulator_options: passed to the backend's factory.

    Raises:
        UnknownNameError: an unknown condition or simulator name.
    """

    def __init__(
        self,
        condition: str | Condition = "nominal",
        control_dt: float = DEFAULT_CONTROL_DT,
        simulator: str | Simulator = DEFAULT_SIMULATOR,
        limits: Limits = LIMITS,
        **simulator_options,
    ) -> None:
        self.condition = get_condition(condition)
        if isinstance(simulator, Simulator):
            self.simulator = simulator
        else:
            self.simulator = make_simulator(simulator, control_dt, **simulator_options)
        self.control_dt = self.simulator.control_dt
        self.limits = limits
        faults = self.condition.faults
        # the fault masks (None: all enabled, nothing to select per step)
        base_enabled = "base" not in self.condition.disabled_agents
        self._base_enabled = None if base_enabled else False
        arm_enabled = np.full(len(spec.ARM_JOINTS), "arm" not in self.condition.disabled_agents)
        arm_enabled[sorted(self.condition.locked_arm_joints)] = False
        self._arm_enabled = None if arm_enabled.all() else arm_enabled
        # faults with an onset that drop an agent or lock a joint: masks chosen each step
        self._timed_masks = [f for f in windows(faults) if f.masks]
        self._filtering = [f for f in faults if f.filters_commands]
        self._filters = []
        self._observers = [f for f in faults if f.corrupts_signals]
        self._pushers = [f for f in faults if f.pushes]
        # per enabled agent, the command magnitude beyond which clipping is worth a warning
        bounds = {"base": limits.base_velocity, "arm": limits.arm_velocity}
        self._far_bounds = {
            agent: (FAR_CLIP_FACTOR * np.asarray(bounds[agent], dtype=float)).tolist()
            for agent in bounds
            if agent not in self.condition.disabled_agents
        }
        self._unwarned = dict(self._far_bounds)  # the agents not warned this episode
        self._far_floor = {agent: min(bounds) for agent, bounds in self._far_bounds.items()}
        self.time = 0.0
        self.initial = InitialState(np.zeros(3), spec.ARM_HOME.copy())
        self._base_start = np.zeros(3)

    # --- episode ------------------------------------------------------------------------
    def reset(
        self,
        target: np.ndarray,
        seed: int = 0,
        base_pose: np.ndarray | None = None,
        arm_q: np.ndarray | None = None,
    ) -> StepResult:
        """Start an episode; faults may move the initial state (seeded by ``seed``).

        Args:
            target: the target ``(x, y, z)`` [m] in the world frame.
            seed: seeds the episode's generator (start perturbation, sensor noise).
            base_pose: the base's start ``(x, y, yaw)``; None: the origin.
            arm_q: the arm's start joints [rad]; None: home.

        Returns:
            The first step's signals (observed and true), at rest with zero commands.
        """
        self.rng = np.random.default_rng(seed)
        state = InitialState(
            np.zeros(3) if base_pose is None else np.asarray(base_pose, dtype=float),
            spec.ARM_HOME.copy() if arm_q is None else np.asarray(arm_q, dtype=float),
        )
        for fault in self.condition.faults:
            state = fault.initial_state(state, self.rng)
        self.initial = state
        # the "base_start" signal: a declared prior (observation set "local+start"), not a fault's
        self._base_start = np.array(state.base_pose, dtype=float)
        self._base_start.setflags(write=False)
        self._filters = [f.command_filter(self.control_dt) for f in self._filtering]
        self.target = np.asarray(target, dtype=float).copy()
        self.actuators: ActuatorState = at_rest(state.arm_q.copy())
        self._steps = 0
        self.time = 0.0
        self._unwarned = dict(self._far_bounds)
        true = self.simulator.reset(state, self.target)
        return self._result(true, {agent: _zero_command(agent) for agent in AGENTS})

    def step(self, commands: Mapping[str, np.ndarray]) -> StepResult:
        """Apply one control step of commands and advance the simulator.

        Args:
            commands: agent -> command, as the controllers sent them (a missing agent
                holds still).

        Returns:
            The signals after the step: what controllers observe (faults applied), the
            true state, and the commands applied.

        Raises:
            SimulationError: the simulator became unstable.
        """
        actuation = self.apply(commands)
        forces = [(f.body, f.external_force(self.time)) for f in self._pushers]
        true = self.simulator.step(actuation, [(b, f) for b, f in forces if f is not None])
        self._steps += 1
        self.time = self._steps * self.control_dt  # no drift from repeated addition
        return self._result(true, {"base": actuation.base, "arm": actuation.arm})

    def apply(self, commands: Mapping[str, np.ndarray]) -> Actuation:
        """Commands through the faults, the limits and the lag, as the actuators get them.

        Args:
            commands: agent -> command, as the controllers sent them.

        Returns:
            What reaches the actuators this step.
        """
        if self._unwarned:
            self._warn_far_clipping(commands)
        for command_filter in self._filters:
            commands = command_filter(commands, self.time)
        base_enabled, arm_enabled = self._base_enabled, self._arm_enabled
        if self._timed_masks:
            base_enabled, arm_enabled = self._masks_at(self.time)
        state = actuate(
            self.limits,
            self.actuators,
            commands.get("base", _zero_command("base")),
            commands.get("arm", _zero_command("arm")),
            base_enabled,
            arm_enabled,
            self.control_dt,
        )
        self.actuators = state
        return Actuation(state.base, state.arm, state.arm_reference)

    def _masks_at(self, time: float) -> tuple[bool | None, np.ndarray | None]:
        """The base and arm masks at ``time``: the permanent ones and the windowed faults
        acting then."""
        base = self._base_enabled is None
        arm = np.ones(len(spec.ARM_JOINTS), bool)
        if self._arm_enabled is not None:
            arm &= self._arm_enabled
        for fault in self._timed_masks:
            if fault.active(time):
                base = base and "base" not in fault.fault.disabled_agents
                arm[:] &= "arm" not in fault.fault.disabled_agents
                arm[sorted(fault.fault.locked_arm_joints)] = False
        return (None if base else False), (None if arm.all() else arm)

    def _warn_far_clipping(self, commands: Mapping[str, np.ndarray]) -> None:
        """Warn, once per episode and agent, when a requested command exceeds its velocity
        limit ``FAR_CLIP_FACTOR`` times over; what is applied does not change. (On Python
        floats: numpy's per-call overhead here would cost a few % of a step.)"""
        for agent, bounds in list(self._unwarned.items()):
            command = commands.get(agent)
            if command is None:
                continue
            floats = type(command) is np.ndarray and command.dtype.kind == "f"
            values = (command if floats else np.asarray(command, dtype=float)).tolist()
            if max(map(abs, values)) <= self._far_floor[agent]:  # the common case, one pass
                continue
            excess = [abs(v) / b for v, b in zip(values, bounds, strict=True)]
            worst = max(range(len(excess)), key=excess.__getitem__)
            if not excess[worst] > 1.0:
                continue
            del self._unwarned[agent]
            warnings.warn(
                f"the {agent} command {AGENTS[agent].commands[worst]} = {values[worst]:.3g} "
                f"at t = {self.time:.2f} s is {FAR_CLIP_FACTOR * excess[worst]:.3g}x its limit "
                f"{bounds[worst] / FAR_CLIP_FACTOR:g}; it is clipped to the limits (said once "
                "per episode and agent)",
                UserWarning,
                stacklevel=3,
            )

    @property
    def arm_reference(self) -> np.ndarray:
        """The arm's joint position reference (what its servos hold)."""
        return self.actuators.arm_reference

    def _result(self, true: dict[str, np.ndarray], applied: dict[str, np.ndarray]) -> StepResult:
        true["base_start"] = self._base_start
        observed = true
        if self._observers:
            observed = dict(true)
            for fault in self._observers:
                fault.observe_at(observed, self.rng, self.time)
        _read_only(true) if observed is true else _read_only(true, observed)
        return StepResult(self.time, observed, true, applied)
