"""The MuJoCo world: steps physics, applies commands through the limits, injects faults.

One control step: faults filter the commands (a disabled agent holds still), the limits
clip them (:mod:`decentral.robot.limits`), the base servos get ``(v, omega)``, the arm
reference integrates the joint velocities, and MuJoCo advances ``control_dt / PHYSICS_DT``
physics steps in one call.
"""

from __future__ import annotations

from collections.abc import Mapping

import mujoco
import numpy as np

from decentral.conditions import Condition, Fault, InitialState, get_condition
from decentral.errors import ConfigError, SimulationError
from decentral.robot import LIMITS, spec
from decentral.robot import mujoco_model as mjm

DEFAULT_CONTROL_DT = 0.05  # 20 Hz
DEFAULT_DURATION = 40.0  # s, as in the paper


class World:
    """A MuJoCo simulation of the robot under one condition."""

    def __init__(
        self,
        condition: str | Condition = "nominal",
        control_dt: float = DEFAULT_CONTROL_DT,
        model: mujoco.MjModel | None = None,
    ) -> None:
        self.condition = get_condition(condition)
        self.model = model or mjm.build_model()
        self.data = mujoco.MjData(self.model)
        substeps = control_dt / self.model.opt.timestep
        if control_dt <= 0 or abs(substeps - round(substeps)) > 1e-9:
            raise ConfigError(
                f"control_dt {control_dt} must be a positive multiple of the physics step "
                f"{self.model.opt.timestep}"
            )
        self.control_dt = control_dt
        self.substeps = int(round(substeps))
        self._base_qpos = mjm.index("base_qpos")
        self._base_qvel = mjm.index("base_qvel")
        self._arm_qpos = mjm.index("arm_qpos")
        self._arm_qvel = mjm.index("arm_qvel")
        self._base_ctrl = mjm.index("base_ctrl")
        self._arm_ctrl = mjm.index("arm_ctrl")
        self._ee_site = int(mjm.index("ee_site")[0])
        self._base_body = self.model.body(spec.BASE_LINK).id
        self._target_mocap = int(mjm.index("target_mocap")[0])
        self._disabled = self.condition.disabled_agents
        self._locked = sorted(self.condition.locked_arm_joints)
        # only faults that override a hook cost time in the loop
        self._observers = [f for f in self.condition.faults if type(f).observe is not Fault.observe]
        self._pushers = [
            f for f in self.condition.faults if type(f).external_force is not Fault.external_force
        ]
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
        self.time = 0.0
        self._warnings = 0
        return self.signals()

    def step(self, commands: Mapping[str, np.ndarray]) -> dict[str, np.ndarray]:
        """Apply one control step of commands and advance the physics."""
        applied = self.apply(commands)
        force = self._external_force()
        if force is not None:
            self.data.xfrc_applied[self._base_body, :3] = force
        mujoco.mj_step(self.model, self.data, nstep=self.substeps)
        if force is not None:
            self.data.xfrc_applied[self._base_body, :3] = 0.0
        self.time += self.control_dt
        self._check_stable()
        self.applied = applied
        return self.signals()

    def apply(self, commands: Mapping[str, np.ndarray]) -> dict[str, np.ndarray]:
        """Write commands to the actuators through the faults and limits; return them."""
        base = np.zeros(2) if "base" in self._disabled else commands.get("base", np.zeros(2))
        self.base_command = LIMITS.clip_base(base, self.base_command, self.control_dt)
        self.data.ctrl[self._base_ctrl] = (self.base_command[0], 0.0, self.base_command[1])
        if "arm" in self._disabled:
            arm = np.zeros(7)
        else:
            arm = LIMITS.clip_arm_velocity(commands.get("arm", np.zeros(7)))
            if self._locked:
                arm[self._locked] = 0.0
            self.arm_reference = LIMITS.clip_arm_position(self.arm_reference + arm * self.control_dt)
        self.data.ctrl[self._arm_ctrl] = self.arm_reference
        return {"base": self.base_command.copy(), "arm": arm}

    # --- what the world publishes -------------------------------------------------------
    def true_signals(self) -> dict[str, np.ndarray]:
        """The true state as named signals (what metrics use)."""
        qpos, qvel = self.data.qpos, self.data.qvel
        pose = qpos[self._base_qpos]
        vx, vy, yaw_rate = qvel[self._base_qvel]
        forward = np.cos(pose[2]) * vx + np.sin(pose[2]) * vy
        return {
            "base_pose": pose.copy(),
            "base_vel": np.array([forward, yaw_rate]),
            "arm_q": qpos[self._arm_qpos].copy(),
            "arm_qd": qvel[self._arm_qvel].copy(),
            "ee_pos": self.data.site_xpos[self._ee_site].copy(),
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

    def _external_force(self) -> np.ndarray | None:
        forces = [f.external_force(self.time) for f in self._pushers]
        forces = [f for f in forces if f is not None]
        return np.sum(forces, axis=0) if forces else None

    def _check_stable(self) -> None:
        warnings = int(self.data.warning.number.sum())
        if warnings > self._warnings or not np.all(np.isfinite(self.data.qpos)):
            kinds = [
                mujoco.mjtWarning(i).name
                for i, w in enumerate(self.data.warning)
                if w.number > 0
            ]
            raise SimulationError(
                f"simulation unstable at t = {self.time:.2f} s (MuJoCo warnings: "
                f"{', '.join(kinds) or 'none'}; non-finite state: "
                f"{not np.all(np.isfinite(self.data.qpos))})"
            )

