"""The MuJoCo world: steps physics, applies commands through the limits, injects faults.

One control step: faults filter the commands (a disabled agent holds still), the limits
clip them (:mod:`decentral.robot.limits`), the base servos get ``(v, omega)``, the arm
reference integrates the joint velocities, and MuJoCo advances ``control_dt / PHYSICS_DT``
physics steps in one call.
"""

from __future__ import annotations

import math
from collections.abc import Mapping

import mujoco
import numpy as np

from decentral.conditions import Condition, Fault, InitialState, get_condition
from decentral.errors import ConfigError, SimulationError
from decentral.robot import LIMITS, spec
from decentral.robot import mujoco_model as mjm

DEFAULT_CONTROL_DT = 0.05  # 20 Hz
DEFAULT_DURATION = 40.0  # s, as in the paper
_ZERO_BASE = np.zeros(2)
_ZERO_ARM = np.zeros(7)


def _reader(array: np.ndarray, span: slice | np.ndarray, method: str = "copy"):
    """``lambda: array[span].copy()`` (or ``.tolist()``), with a slice resolved once into a
    live view: MuJoCo's buffers live as long as their MjData."""
    if isinstance(span, slice):
        return getattr(array[span], method)
    return lambda: getattr(array[span], method)()


def _addresses(span: slice | np.ndarray) -> list[int]:
    """The integer addresses of an :func:`~decentral.robot.mujoco_model.span`."""
    if isinstance(span, slice):
        return list(range(span.start, span.stop))
    return [int(i) for i in span]


class World:
    """A MuJoCo simulation of the robot under one condition.

    The base's no-slip servo acts in the base frame at the start of each 5 ms physics step,
    so a turning base creeps sideways by ``v * omega * dt / 2`` (at most 0.5 % of the
    distance travelled, at full speed and full yaw rate): an integration artifact, not slip.
    """

    def __init__(
        self,
        condition: str | Condition = "nominal",
        control_dt: float = DEFAULT_CONTROL_DT,
        model: mujoco.MjModel | None = None,
    ) -> None:
        self.condition = get_condition(condition)
        self.model = model or mjm.build_model()
        self.data = mujoco.MjData(self.model)
        self._warning_counts = self.data.warning.number  # a live view
        substeps = control_dt / self.model.opt.timestep
        if control_dt <= 0 or abs(substeps - round(substeps)) > 1e-9:
            raise ConfigError(
                f"control_dt {control_dt} must be a positive multiple of the physics step "
                f"{self.model.opt.timestep}"
            )
        self.control_dt = control_dt
        self.substeps = round(substeps)
        self._base_qpos = mjm.span("base_qpos")
        self._base_qvel = mjm.span("base_qvel")
        self._arm_qpos = mjm.span("arm_qpos")
        self._arm_qvel = mjm.span("arm_qvel")
        self._base_ctrl = mjm.span("base_ctrl")
        self._arm_ctrl = mjm.span("arm_ctrl")
        self._ee_site = int(mjm.index("ee_site")[0])
        self._bodies = {f.body: self.model.body(f.body).id for f in self.condition.faults}
        self._target_mocap = int(mjm.index("target_mocap")[0])
        self._disabled = self.condition.disabled_agents
        self._locked = sorted(self.condition.locked_arm_joints)
        # only faults that override a hook cost time in the loop
        self._observers = [f for f in self.condition.faults if type(f).observe is not Fault.observe]
        self._pushers = [
            f for f in self.condition.faults if type(f).external_force is not Fault.external_force
        ]
        # the hot loop reads these every step: resolve them once (MjData's arrays are views
        # of buffers that live as long as ``self.data``)
        self._qpos, self._ctrl = self.data.qpos, self.data.ctrl
        qpos, qvel = self.data.qpos, self.data.qvel
        self._read_pose = _reader(qpos, self._base_qpos)
        self._read_base_qvel = _reader(qvel, self._base_qvel, "tolist")
        self._read_arm_q = _reader(qpos, self._arm_qpos)
        self._read_arm_qd = _reader(qvel, self._arm_qvel)
        self._read_ee = self.data.site_xpos[self._ee_site].copy  # a row: a live view
        self._base_ctrl_v, self._base_ctrl_y, self._base_ctrl_w = _addresses(self._base_ctrl)
        self._base_enabled = "base" not in self._disabled
        self._arm_enabled = "arm" not in self._disabled
        # velocity * dt as an array product: the same rounding, no scalar conversion
        self._dt_arm = np.full(len(spec.ARM_JOINTS), self.control_dt)
        self.time = 0.0
        self.target = np.zeros(3)
        self.initial = InitialState(np.zeros(3), spec.ARM_HOME.copy())

    # --- episode ------------------------------------------------------------------------
    def reset(
        self,
        target: np.ndarray,
        seed: int = 0,
        base_pose: np.ndarray | None = None,
        arm_q: np.ndarray | None = None,
    ) -> dict[str, np.ndarray]:
        """Start an episode; faults may move the initial state (seeded by ``seed``)."""
        self.rng = np.random.default_rng(seed)
        state = InitialState(
            np.zeros(3) if base_pose is None else np.asarray(base_pose, dtype=float),
            spec.ARM_HOME.copy() if arm_q is None else np.asarray(arm_q, dtype=float),
        )
        for fault in self.condition.faults:
            state = fault.initial_state(state, self.rng)
        self.initial = state
        self.target = np.asarray(target, dtype=float).copy()
        mjm.set_configuration(self.model, self.data, state.base_pose, state.arm_q)
        self.data.mocap_pos[self._target_mocap] = self.target
        mujoco.mj_forward(self.model, self.data)
        self.arm_reference = state.arm_q.copy()
        self.base_command = np.zeros(2)
        self._base_vw = (0.0, 0.0)  # base_command as plain floats, for the next clip
        self.time = 0.0
        self._steps = 0
        self._warnings = 0
        return self.signals()

    def step(self, commands: Mapping[str, np.ndarray]) -> dict[str, np.ndarray]:
        """Apply one control step of commands and advance the physics."""
        applied = self.apply(commands)
        pushes = self._external_forces() if self._pushers else ()
        for body, force in pushes:
            self.data.xfrc_applied[body, :3] += force
        mujoco.mj_step(self.model, self.data, self.substeps)  # positional: no kwargs parsing
        for body, _ in pushes:
            self.data.xfrc_applied[body, :3] = 0.0
        self._steps += 1
        self.time = self._steps * self.control_dt  # no drift from repeated addition
        self._check_stable()
        self.applied = applied
        return self.signals()

    def apply(self, commands: Mapping[str, np.ndarray]) -> dict[str, np.ndarray]:
        """Write commands to the actuators through the faults and limits; return them."""
        # the base: plain floats (two scalars), written straight into the servo inputs
        base = commands.get("base", _ZERO_BASE) if self._base_enabled else _ZERO_BASE
        if type(base) is np.ndarray and base.shape == (2,):
            v, omega = base.tolist()  # one call for two floats
        else:
            v, omega = float(base[0]), float(base[1])
        v, omega = LIMITS.clip_base_values(v, omega, *self._base_vw, self.control_dt)
        self._base_vw = v, omega
        self.base_command = applied_base = np.empty(2)
        applied_base[0], applied_base[1] = v, omega
        ctrl = self._ctrl
        ctrl[self._base_ctrl_v], ctrl[self._base_ctrl_y], ctrl[self._base_ctrl_w] = v, 0.0, omega
        if self._arm_enabled:
            arm = LIMITS.clip_arm_velocity(commands.get("arm", _ZERO_ARM))
            if self._locked:
                arm[self._locked] = 0.0
            self.arm_reference = LIMITS.integrate_arm(self.arm_reference, arm, self._dt_arm)
        else:
            arm = np.zeros(7)
        ctrl[self._arm_ctrl] = self.arm_reference
        return {"base": applied_base, "arm": arm}

    # --- what the world publishes -------------------------------------------------------
    def true_signals(self) -> dict[str, np.ndarray]:
        """The true state as named signals (what metrics use); fresh arrays every call."""
        pose = self._read_pose()
        vx, vy, yaw_rate = self._read_base_qvel()
        yaw = pose[2]  # a numpy float is a float: math.cos takes it as is
        base_vel = np.empty(2)  # two scalar writes beat np.array((a, b))
        base_vel[0], base_vel[1] = math.cos(yaw) * vx + math.sin(yaw) * vy, yaw_rate
        return {
            "base_pose": pose,
            "base_vel": base_vel,
            "arm_q": self._read_arm_q(),
            "arm_qd": self._read_arm_qd(),
            "ee_pos": self._read_ee(),
            "target": self.target.copy(),
        }

    def signals(self) -> dict[str, np.ndarray]:
        """What controllers may see: the true signals after sensor faults."""
        signals = self.true_signals()
        self.last_true = signals
        if self._observers:
            signals = dict(signals)
            for fault in self._observers:
                fault.observe(signals, self.rng)
        return signals

    @property
    def ee_position(self) -> np.ndarray:
        return self.data.site_xpos[self._ee_site].copy()

    def _external_forces(self) -> list[tuple[int, np.ndarray]]:
        forces = [(self._bodies[f.body], f.external_force(self.time)) for f in self._pushers]
        return [(body, force) for body, force in forces if force is not None]

    def _check_stable(self) -> None:
        # the sum of a non-finite state is non-finite; on a few numbers Python's sum of a
        # list beats numpy's reduction machinery several times over
        if sum(self._warning_counts.tolist()) > self._warnings or not math.isfinite(
            sum(self._qpos.tolist())
        ):
            kinds = [
                mujoco.mjtWarning(i).name for i, w in enumerate(self.data.warning) if w.number > 0
            ]
            raise SimulationError(
                f"simulation unstable at t = {self.time:.2f} s (MuJoCo warnings: "
                f"{', '.join(kinds) or 'none'}; non-finite state: "
                f"{not np.all(np.isfinite(self.data.qpos))})"
            )
