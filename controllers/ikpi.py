"""IK-PI: differential inverse kinematics (mink + qpsolvers/daqp) driven by a Cartesian PI.

Each control step the PI law turns the end-effector error ``e = p* - p`` into a desired
Cartesian velocity ``u``; the IK finds joint velocities ``qdot`` solving

    min ||J qdot - u||^2 + w ||qdot dt||^2
    s.t. joint position and velocity limits, and  -sin(yaw) xdot + cos(yaw) ydot = 0,

the last row being the base's non-holonomic (no side-slip) constraint, which mink lacks.
The regularization is a mink ``DampingTask`` on the arm (``posture_gain = 0``, the default).
``posture_gain = 1`` (``ikpi-centralized-legacy``) regularizes with a ``PostureTask`` toward
the home pose at mink's default gain 1, the whole correction ``q_home - q`` asked for in one
step: with a dead arm it plans, every step, a homing motion that
saturates the joint velocities and that the base "cancels", a false fixed point far from the
optimum (``docs/controllers.md``).

* :class:`CentralizedIKPI` -- one whole-body IK on the global observation
  (:class:`LegacyCentralizedIKPI`: the same with the gain-1 posture task).
* :class:`BaseIKPI` + :class:`ArmIKPI` -- the decentralized pair, each on its local set:
  the base sees its pose, the end effector and the target, so it treats the arm as the rigid
  lever ``r = p_ee - p_base`` it observes and steers ``p_ee`` in the plane through
  ``d(p_ee)/dt = (cos yaw, sin yaw) v + omega * (-r_y, r_x)``; the arm sees only its joints,
  the end effector and the target: it moves the height, and takes the plane too when it sees
  that nothing else moves the hand, with the base yaw it estimates from its own observations
  (:class:`~decentral.controllers.hand.HandMotionObserver`).
* :class:`HeightArmIKPI` -- the height-only arm (the pair ``ikpi-decentralized-height``): it
  works on the one direction yaw does not rotate, the height ``z``, while holding the end
  effector's horizontal offset in its own mount frame at home (so the base's lever stays
  long); with the base dead it leaves the plane undone.
"""

from __future__ import annotations

from collections.abc import Mapping

import mink
import numpy as np
import qpsolvers

from decentral.control.interface import Controller, Task
from decentral.control.observability import Observation
from decentral.control.specs import drives
from decentral.controllers import mink_qp
from decentral.controllers.mink_terms import CommandRateLimit, NonHolonomicConstraint
from decentral.controllers.pi import CartesianPI
from decentral.episode.world import DEFAULT_CONTROL_DT
from decentral.robot import LIMITS, Kinematics, spec
from decentral.robot import mujoco_model as mjm

SOLVER = "daqp"
#: solve_ik's Levenberg-Marquardt damping on every DOF
DAMPING = 1e-6


class _MinkIK:
    """mink problem on the shared MuJoCo model: EE position task, regularization, limits.

    ``posture_gain = 0``: a ``DampingTask`` of ``posture_cost`` on the arm (minimum-norm joint
    velocities, no posture target); ``> 0``: a ``PostureTask`` toward the home pose with that
    gain (mink's default 1 asks for the whole correction in one step). ``base_damping``: the
    same damping on the base DOFs (0: the base moves for free). ``lm_damping``: mink's
    Levenberg-Marquardt damping of the position task (larger for larger errors): it keeps a
    stretched arm reaching for a point out of reach from chattering at the singularity.
    ``rate``: the acceleration and wheel-budget limits (:class:`CommandRateLimit`); when they
    leave no solution (a joint limit closer than the arm can stop) the step is solved
    without them, and the world's pipeline limits the command.
    """

    def __init__(
        self,
        position_cost,
        posture_cost: float,
        freeze_base: bool,
        posture_gain: float = 0.0,
        base_damping: float = 0.0,
        lm_damping: float = 0.0,
    ) -> None:
        self.model = mjm.shared_model()  # read only: the configuration has its own data
        self.configuration = mink.Configuration(self.model)
        self.ee_task = mink.FrameTask(
            mjm.EE_SITE,
            "site",
            position_cost=position_cost,
            orientation_cost=0.0,
            lm_damping=lm_damping,
        )
        posture = np.full(self.model.nv, posture_cost)
        posture[mjm.index("base_qvel")] = base_damping
        if posture_gain > 0:
            self.posture_task = mink.PostureTask(self.model, cost=posture, gain=posture_gain)
            q_home = np.zeros(self.model.nq)
            q_home[mjm.index("arm_qpos")] = spec.ARM_HOME
            self.posture_task.set_target(q_home)
        else:
            self.posture_task = mink.DampingTask(self.model, cost=posture)
        velocities = {j: LIMITS.arm_velocity[i] for i, j in enumerate(spec.ARM_JOINTS)}
        velocities.update(
            base_x=LIMITS.base_velocity[0],
            base_y=LIMITS.base_velocity[0],
            base_yaw=LIMITS.base_velocity[1],
        )
        self.limits = [
            mink.ConfigurationLimit(self.model),
            mink.VelocityLimit(self.model, velocities),
        ]
        if freeze_base:
            base_dofs = [self.model.joint(n).dofadr[0] for n in spec.BASE_JOINTS]
            self.constraints = [mink.DofFreezingTask(self.model, dof_indices=base_dofs)]
        else:
            self.constraints = [NonHolonomicConstraint(self.model)]
        self.rate = CommandRateLimit(self.model, DEFAULT_CONTROL_DT, with_base=not freeze_base)
        self._arm_q = mjm.span("arm_qpos")
        self._base_q = mjm.span("base_qpos")
        self.q = np.zeros(self.model.nq)
        self._qps: dict[bool, mink_qp.CachedQP | None] = {}  # by: with the rate limit

    def reset(self, control_dt: float) -> None:
        """A new episode: the robot at rest, commands every ``control_dt``."""
        self.rate.control_dt = control_dt
        self.rate.reset()

    def solve(self, base_pose, arm_q, desired_velocity: np.ndarray, dt: float) -> np.ndarray:
        """Tangent velocity (nv) that best moves the EE at ``desired_velocity`` [m/s]."""
        self.q[self._base_q] = base_pose
        self.q[self._arm_q] = arm_q
        self.configuration.update(self.q)
        # the EE pose with its position moved by desired_velocity dt, orientation kept
        goal = self.configuration.get_transform_frame_to_world(mjm.EE_SITE, "site").wxyz_xyz
        goal[4:] += desired_velocity * dt
        self.ee_task.set_target(mink.SE3(wxyz_xyz=goal))
        try:
            qdot = self._solve(dt, [*self.limits, self.rate])
        except mink.NoSolutionFound:
            qdot = self._solve(dt, self.limits)
        self.rate.remember(qdot, float(base_pose[2]))
        return qdot

    def __getstate__(self) -> dict:
        # a CachedQP's fill functions hold views of its buffers and this configuration: a
        # copy (pickle, deepcopy) builds its own on its first solve, to the same numbers
        return {**self.__dict__, "_qps": {}}

    def cached_qp(self, with_rate: bool = True) -> mink_qp.CachedQP | None:
        """The cached QP of the last solve with (or without) the rate limit; None before one
        or where its terms go through ``mink.solve_ik``."""
        return self._qps.get(with_rate)

    def _solve(self, dt: float, limits: list) -> np.ndarray:
        """``mink.solve_ik`` on the tasks, ``limits`` and constraints, through a
        :class:`~decentral.controllers.mink_qp.CachedQP` built once per set of terms."""
        tasks = [self.ee_task, self.posture_task]
        key = bool(limits) and limits[-1] is self.rate  # with or without the rate limit
        qp = self._qps.get(key)
        if qp is None or not qp.matches(tasks, limits, self.constraints):
            qp = mink_qp.build(self.configuration, tasks, limits, self.constraints, DAMPING, SOLVER)
            self._qps[key] = qp
        if qp is None:  # terms the cache does not know: mink builds the QP
            return mink.solve_ik(
                self.configuration,
                tasks,
                dt,
                SOLVER,
                damping=DAMPING,
                limits=limits,
                constraints=self.constraints,
            )
        return qp.solve(dt)


class _PIController(Controller):
    """What the IK-PI family shares: the PI law, the control period, a per-step failure flag."""

    #: name of the traced per-step failure flag (summed per episode as ``<key>_sum``)
    failure_key = "ik_failures"

    def __init__(self, kp: float, ki: float) -> None:
        self.pi = CartesianPI(kp=kp, ki=ki)
        self.failed = 0  # 1 when this step's solve failed
        self.dt = DEFAULT_CONTROL_DT  # until reset() gives the task's control period

    def reset(self, task: Task) -> None:
        self.dt = task.control_dt
        self.pi.reset()
        self.failed = 0

    def status(self) -> dict[str, float]:
        return {self.failure_key: self.failed}


class CentralizedIKPI(_PIController):
    """Whole-body IK-PI on the global observation, driving base and arm.

    ``posture_gain``: 0 (default) regularizes the arm with a damping task; 1 is a posture
    task toward home at gain 1 (:class:`LegacyCentralizedIKPI`). ``lm_damping``: as the arm
    agents' (``_MinkIK``); without it, under the acceleration limits, the stretched arm
    reaching for a target above all reach keeps oscillating 2-18 cm off the optimum."""

    agents = ("base", "arm")
    observation_set = "global"
    name = "ikpi-centralized"

    def __init__(
        self,
        kp: float = 1.5,
        ki: float = 0.5,
        posture_cost: float = 1e-2,
        posture_gain: float = 0.0,
        base_damping: float = 0.0,
        lm_damping: float = 10.0,
    ) -> None:
        super().__init__(kp, ki)
        self.ik = _MinkIK(
            position_cost=1.0,
            posture_cost=posture_cost,
            freeze_base=False,
            posture_gain=posture_gain,
            base_damping=base_damping,
            lm_damping=lm_damping,
        )

    def reset(self, task: Task) -> None:
        super().reset(task)
        self.ik.reset(task.control_dt)

    def act(self, obs: Mapping[str, Observation]) -> dict[str, np.ndarray]:
        self.failed = 0
        o = obs["base"]
        pose = o["base_pose"]
        u = self.pi(o["target"] - o["ee_pos"], self.dt)
        try:
            self.ik.solve(pose, o["arm_q"], u, self.dt)
        except mink.NoSolutionFound:
            self.failed = 1
            return {"base": np.zeros(2), "arm": np.zeros(7)}
        # the IK's rate limit keeps this step's solution as commands: (v, omega) and the arm's
        rate = self.ik.rate
        return {"base": rate.base_previous.copy(), "arm": rate.arm_previous.copy()}


class LegacyCentralizedIKPI(CentralizedIKPI):
    """``ikpi-centralized-legacy``: the whole-body IK-PI with a posture task toward
    home at mink's default gain 1, which shows the false fixed point such a task creates when
    the arm is dead (``docs/controllers.md``)."""

    name = "ikpi-centralized-legacy"
    variant_of = "ikpi-centralized"  # teaching: not in "*"

    def __init__(self, kp: float = 1.5, ki: float = 0.5, posture_cost: float = 1e-2) -> None:
        super().__init__(kp, ki, posture_cost, posture_gain=1.0, lm_damping=0.0)


class BaseIKPI(_PIController):
    """The base agent: steers the observed end effector in the plane with ``(v, omega)``.

    QP: ``min ||J w - u_xy||^2 + damping ||w||^2`` over ``w = (v, omega)`` within the
    Husky's velocity box, its acceleration window around the last ``w`` and the wheel budget
    ``+-v +- omega B/2 <= w_max``, ``J = [[cos yaw, -r_y], [sin yaw, r_x]]`` (daqp).
    """

    agents = ("base",)
    observation_set = "local"
    name = "ikpi-base"
    failure_key = "qp_failures"

    def __init__(self, kp: float = 1.5, ki: float = 0.5, damping: float = 1e-4) -> None:
        super().__init__(kp, ki)
        self.damping = damping
        self.previous = np.zeros(2)
        half = LIMITS.effective_track / 2
        self._budget = np.array([[1.0, half], [1.0, -half], [-1.0, half], [-1.0, -half]])

    def reset(self, task: Task) -> None:
        super().reset(task)
        self.previous = np.zeros(2)

    def act(self, obs: Mapping[str, Observation]) -> dict[str, np.ndarray]:
        self.failed = 0
        o = obs["base"]
        x, y, yaw = o["base_pose"]
        ee, target = o["ee_pos"], o["target"]
        u = self.pi((target - ee)[:2], self.dt)
        rx, ry = ee[0] - x, ee[1] - y
        jac = np.array([[np.cos(yaw), -ry], [np.sin(yaw), rx]])
        hessian = jac.T @ jac + self.damping * np.eye(2)
        gradient = -jac.T @ u
        bound, step = LIMITS.base_velocity, LIMITS.base_acceleration * self.dt
        w = qpsolvers.solve_qp(
            hessian,
            gradient,
            G=self._budget,
            h=np.full(4, LIMITS.wheel_speed),
            lb=np.maximum(-bound, self.previous - step),
            ub=np.minimum(bound, self.previous + step),
            solver=SOLVER,
        )
        if w is None:
            self.failed = 1
            w = np.zeros(2)
        self.previous = w
        return {"base": w}


class HeightArmIKPI(_PIController):
    """The height-only arm agent: moves the end-effector height to the target's with mink.

    It cannot see the base, so it works in its own mount frame (base frozen at the origin):
    the height error comes from the observed end effector and target (height is
    yaw-invariant), and a softer task keeps the end effector's horizontal offset from the
    base at its home value -- the lever the base controller steers with stays well
    conditioned, and the arm never needs the base's yaw. With the base dead it leaves the
    plane undone (:class:`ArmIKPI` reaches in 3-D).
    """

    agents = ("arm",)
    observation_set = "local"
    name = "ikpi-arm-height"

    def __init__(
        self,
        kp: float = 1.5,
        ki: float = 0.5,
        posture_cost: float = 1e-2,
        lever_cost: float = 0.3,
        posture_gain: float = 0.0,
        hold_gain: float | None = 5.0,
        lm_damping: float = 10.0,
    ) -> None:
        super().__init__(kp, ki)
        self.hold_gain = hold_gain
        self.ik = _MinkIK(
            position_cost=[lever_cost, lever_cost, 1.0],
            posture_cost=posture_cost,
            freeze_base=True,
            posture_gain=posture_gain,
            lm_damping=lm_damping,
        )
        self._arm_v = mjm.span("arm_qvel")
        self._kinematics = Kinematics()
        self._home_offset = self._kinematics.arm_only_ee_position(spec.ARM_HOME)

    def reset(self, task: Task) -> None:
        super().reset(task)
        self.ik.reset(task.control_dt)

    def act(self, obs: Mapping[str, Observation]) -> dict[str, np.ndarray]:
        self.failed = 0
        o = obs["arm"]
        u_z = self.pi((o["target"] - o["ee_pos"]) * [0, 0, 1], self.dt)[2]
        here = self._kinematics.arm_only_ee_position(o["arm_q"])
        # horizontal: back toward the home lever; vertical: the PI velocity
        gain = 1.0 / self.dt if self.hold_gain is None else self.hold_gain
        desired = np.array([*(gain * (self._home_offset[:2] - here[:2])), u_z])
        return self._solve(self.ik, o["arm_q"], desired)

    def _solve(self, ik: _MinkIK, arm_q: np.ndarray, desired: np.ndarray) -> dict:
        try:
            qdot = ik.solve(np.zeros(3), arm_q, desired, self.dt)
        except mink.NoSolutionFound:
            self.failed = 1
            return {"arm": np.zeros(7)}
        return {"arm": qdot[self._arm_v]}


class ArmIKPI(HeightArmIKPI):
    """The arm agent that reaches in 3-D from its local observation.

    One mink IK on the 3-D hand position, base frozen at the origin of its mount frame. The
    height always follows the PI law on the target's height. The plane depends on who moves
    the hand, which a :class:`~decentral.controllers.hand.HandMotionObserver` tells from the
    arm's own observations: while the base moves it (the hand does not move as the arm's own
    joints move it), the arm leaves the plane to the base and holds the hand's offset from
    the base where it was when the base took over (home at the start; gain ``hold_gain``),
    so the lever the base steers with stays long and is not yanked; once nobody else moves
    the hand, the arm takes the plane too: the PI velocity on the 3-D error, turned into its
    mount frame by the base yaw the same observer estimates.
    With the base dead the arm alone reaches the target, or as close as its reach allows;
    with the base alive, at the end of the approach, it helps.
    """

    name = "ikpi-arm"
    #: the local set plus the base's start pose, the observer's heading prior
    observation_set = "local+start"

    def __init__(
        self,
        kp: float = 1.5,
        ki: float = 0.5,
        posture_cost: float = 1e-2,
        lever_cost: float = 0.3,
        posture_gain: float = 0.0,
        hold_gain: float = 5.0,
        lm_damping: float = 10.0,
        observer=None,
    ) -> None:
        from decentral.controllers.hand import HandMotionObserver

        super().__init__(kp, ki, posture_cost, lever_cost, posture_gain, hold_gain, lm_damping)
        self.reach_ik = _MinkIK(
            position_cost=1.0,
            posture_cost=posture_cost,
            freeze_base=True,
            posture_gain=posture_gain,
            lm_damping=lm_damping,
        )
        self.observer = observer or HandMotionObserver(kinematics=self._kinematics)
        self.reaching = 0
        self._anchor = self._home_offset[:2].copy()

    def reset(self, task: Task) -> None:
        super().reset(task)
        self.reach_ik.reset(task.control_dt)
        self.observer.reset()
        self.reaching = 0
        self._anchor = self._home_offset[:2].copy()

    def act(self, obs: Mapping[str, Observation]) -> dict[str, np.ndarray]:
        self.failed = 0
        o = obs["arm"]
        self.observer.update(o["arm_q"], o["ee_pos"], o["base_start"])
        self.reaching = int(self.observer.base_still)
        error = o["target"] - o["ee_pos"]
        here = self._kinematics.arm_only_ee_position(o["arm_q"])[:2]
        if self.reaching:
            desired = self.observer.to_base(self.pi(error, self.dt))
            self._anchor = here
        else:
            u_z = self.pi(error * [0, 0, 1], self.dt)[2]
            desired = np.array([*(self.hold_gain * (self._anchor - here)), u_z])
        return self._solve(self.reach_ik, o["arm_q"], desired)

    def status(self) -> dict[str, float]:
        return {**super().status(), "arm_reaching": self.reaching}


@drives("base", "arm")
def decentralized_ikpi() -> list[Controller]:
    """The decentralized IK-PI pair: :class:`BaseIKPI` + :class:`ArmIKPI` (3-D arm)."""
    return [BaseIKPI(), ArmIKPI()]


@drives("base", "arm")
def decentralized_ikpi_height() -> list[Controller]:
    """The height-only pair: :class:`BaseIKPI` + :class:`HeightArmIKPI`."""
    return [BaseIKPI(), HeightArmIKPI()]


decentralized_ikpi_height.variant_of = "ikpi-decentralized"  # teaching: not in "*"
