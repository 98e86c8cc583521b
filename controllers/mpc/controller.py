"""The receding-horizon MPC controllers: warm start, shift, fallback and status.

Each control step (period ``Δt``, 20 Hz by default) the controller

1. reads ``(x0, p)`` from the observation (the problem's ``*_parameters``);
2. warm-starts from the previous plan shifted by one control period -- the plan read
   ``Δt / h`` stages later, linearly resampled (the control period is half a stage), the last
   stage held -- or, before the first solve, a standstill at ``x0`` under the last command;
   the dual variables of the last successful solve are kept;
3. solves the OCP (:class:`~decentral.controllers.mpc.ocp.MultipleShootingOCP`) and applies the
   plan's first command, clipped to the limits the world enforces -- the base's velocity box,
   wheel budget and acceleration (``LIMITS.clip_base``), the arm's velocity and acceleration
   (``LIMITS.clip_arm``) -- which the plan itself respects up to the QP's tolerance.

A solve fails when the solver reports no success, returns non-finite values, raises, takes
longer than ``time_limit``, or its step is in ``fail_at`` (fault injection for tests). A failure
never raises: the controller applies the warm start it had prepared -- the previous plan,
shifted to now -- while that plan still covers the current time (``(age + 1) Δt < N h``), else
a zero command, and counts it. :meth:`RecedingHorizonMPC.status` reports per step
``solver_failures`` and ``fallbacks`` (0/1), ``solve_time`` [s] and, for the NLP solvers,
``iterations``, so ``result.controller_stats`` carries their episode sums (``*_sum``).

* :class:`CentralizedMPC` -- one whole-body OCP over ``(v, ω, q̇_1..7)`` on the global
  observation.
* :class:`BaseMPC` + :class:`ArmMPC` (:func:`decentralized_mpc`) -- one OCP per agent on the
  local observation set; what each assumes about the other is in
  :mod:`~decentral.controllers.mpc.problems`.
"""

from __future__ import annotations

import abc
import copy
import dataclasses
import time
from collections.abc import Iterable, Mapping

import numpy as np

from decentral.control.interface import Controller, Task
from decentral.control.observability import Observation
from decentral.control.specs import drives
from decentral.controllers.mpc import problems
from decentral.controllers.mpc.ocp import MultipleShootingOCP, OCPProblem, SolverOptions
from decentral.controllers.mpc.problems import Weights
from decentral.controllers.mpc.rti import same_bits
from decentral.controllers.mpc.solvers import DEFAULT_SOLVER
from decentral.controllers.mpc.warm_start import Shift, resample
from decentral.episode.world import DEFAULT_CONTROL_DT
from decentral.robot import LIMITS

#: the OCPs built in this process, by :meth:`RecedingHorizonMPC.problem_key` (a sweep builds
#: a team per episode; the symbolic build takes ~0.3 s, a copy of a built OCP a few ms);
#: None: that OCP's copies would share a solver memory, so each instance builds its own
_BUILT: dict[tuple, MultipleShootingOCP | None] = {}


def _built_ocp(controller: RecedingHorizonMPC, options: SolverOptions) -> MultipleShootingOCP:
    """The OCP ``controller`` defines: a copy of the one built for its key, with its own
    bounds and solver memory, where copies get their own memory (the HPIPM and compiled RTI
    paths); built anew otherwise (casadi's QP and NLP plug-ins keep a memory -- OSQP's warm
    start, for one -- inside the Function that copies would share, so one episode would
    leak into the next)."""
    key = controller.problem_key(options)
    try:
        hash(key)
    except TypeError:  # an unhashable part (a user's weights holding arrays): build anew
        key = None
    template = _BUILT.get(key) if key is not None else None
    if template is not None:
        return copy.deepcopy(template)
    ocp = MultipleShootingOCP(controller._define(), options)
    if key is not None and key not in _BUILT:
        _BUILT[key] = ocp if ocp.copies_own_solver else None
        if ocp.copies_own_solver:
            return copy.deepcopy(ocp)  # the template itself never runs
    return ocp


class RecedingHorizonMPC(Controller):
    """Shared machinery: warm start, shift, fallback, status. Subclasses define the OCP."""

    nx: int
    nu: int

    def __init__(
        self,
        horizon: int = 20,
        step: float = 0.1,
        solver: str = DEFAULT_SOLVER,
        weights: Weights | None = None,
        iterations: int = 1,
        time_limit: float | None = None,
        solver_options: Mapping | None = None,
        fail_at: Iterable[int] = (),
        levenberg: float = 0.0,
        compiled: bool | None = None,
    ) -> None:
        """``horizon`` stages of ``step`` seconds; ``solver``: ``"rti-hpipm"`` (default, fast),
        ``"rti-osqp"``, ``"ipopt"`` (exact), ``"fatrop"`` (exact, structure-exploiting) or
        ``"rti-<casadi QP plug-in>"`` (experimental), else
        :class:`~decentral.errors.ConfigError`; ``weights``: the cost (:class:`Weights`);
        ``iterations``: Gauss-Newton steps per control step (RTI solvers); ``time_limit`` [s]:
        a solve taking longer counts as failed; ``solver_options``: casadi plug-in options,
        top-level keys replacing ours (e.g. ``{"osqp": {...}}``); ``fail_at``: control-step
        indices at which the solve is treated as failed (fault injection for tests);
        ``levenberg``: Levenberg-Marquardt damping of each RTI step (see
        :class:`~decentral.controllers.mpc.ocp.SolverOptions`; 0: none); ``compiled``: run
        the RTI phases as generated C (None: compiled unless ``DECENTRAL_MPC_COMPILED=0``;
        without a C compiler the interpreted path runs, with a one-line warning)."""
        if horizon < 1 or step <= 0:
            raise ValueError(f"horizon {horizon} must be >= 1 and step {step} > 0")
        options = SolverOptions(solver, iterations, time_limit, solver_options, levenberg, compiled)
        self.horizon, self.step, self.solver = int(horizon), float(step), solver
        self.weights = weights or Weights()
        self.time_limit = time_limit
        self.fail_at = frozenset(int(k) for k in fail_at)
        self.ocp = _built_ocp(self, options)
        if self.ocp.compiled:
            problems.ee_position(np.zeros(3), np.zeros(7), use_c=True)  # load it now
        self.control_dt = DEFAULT_CONTROL_DT
        self.ocp.set_first_rate_limit(self._first_rate_limit(self.control_dt))
        self._clear()

    # --- subclass hooks -----------------------------------------------------------------
    @abc.abstractmethod
    def _define(self) -> OCPProblem:
        """The OCP, from ``self.weights``, ``self.horizon`` and ``self.step`` only: it is
        built once per process for each :meth:`problem_key` and copied for every instance."""

    def problem_key(self, options: SolverOptions) -> tuple | None:
        """What ``_define`` and the transcription depend on: the class, the weights,
        the horizon and step, the solver options, where compiled code comes from and the HPIPM
        build (None: build this instance's OCP anew). A subclass whose OCP reads anything
        else adds it."""
        from decentral.controllers.mpc import compiled, hpipm_build, solvers

        resolved = solvers.compiled_default() if options.compiled is None else options.compiled
        return (
            type(self), self.weights, self.horizon, self.step,
            repr(dataclasses.astuple(options)), resolved,
            str(compiled.cache_dir()), compiled.compiler(), compiled.flags(),
            hpipm_build.find().name,
        )  # fmt: skip

    @abc.abstractmethod
    def _parameters(self, obs: Mapping[str, Observation]) -> tuple[np.ndarray, np.ndarray]:
        """``(x0, p)`` from the observation."""

    @abc.abstractmethod
    def _commands(self, u: np.ndarray) -> dict[str, np.ndarray]:
        """Per-agent commands of one OCP command vector."""

    @abc.abstractmethod
    def _first_rate_limit(self, control_dt: float) -> np.ndarray:
        """Per rate command, the largest change of the first command (inf = none)."""

    # --- episode ------------------------------------------------------------------------
    def _clear(self) -> None:
        self.k = 0
        self.plan: np.ndarray | None = None  # last decision vector (solved, or shifted)
        self.plan_age = 0  # control steps since the plan was last solved
        self.u_last = np.zeros(self.nu)
        self.failures = 0
        self.fallbacks = 0
        self._template = None  # the shifted plan and what it was made from (_shifted)
        self._shifter: Shift | None = None
        self._status = {
            "solve_time": 0.0,
            "feedback_time": 0.0,
            "preparation_time": 0.0,
            "solver_failures": 0.0,
            "fallbacks": 0.0,
        }
        self.ocp.lam_g[:] = 0.0
        self.ocp.lam_w[:] = 0.0

    def reset(self, task: Task) -> None:
        self.control_dt = task.control_dt
        self.ocp.set_first_rate_limit(self._first_rate_limit(task.control_dt))
        self._clear()

    def _command_box(self) -> tuple[np.ndarray, np.ndarray]:
        ocp = self.ocp
        return ocp.lbw[ocp.nz : ocp.nz + self.nu], ocp.ubw[ocp.nz : ocp.nz + self.nu]

    def _warm_start(self, x0: np.ndarray) -> np.ndarray:
        """The previous plan shifted by one control step (or a standstill guess), with
        ``z0 = (x0, u_last)``."""
        if self.plan is None:
            return self._shift(x0)
        w = self._shifted().copy()
        w[: self.nx] = x0
        return w

    def _shifted(self) -> np.ndarray:
        """The shifted plan with its own state at ``z0`` (what the preparation phase
        linearises), kept while the plan, the last command and the bounds stay as they were."""
        ocp = self.ocp
        key = (self.plan, self.control_dt, self.u_last, ocp.lbw, ocp.ubw)
        cached = self._template
        if (
            cached is not None
            and cached[0][0] is key[0]
            and cached[0][1] == key[1]
            and all(same_bits(a, b) for a, b in zip(cached[0][2:], key[2:], strict=True))
        ):
            return cached[1]
        w = self._shift(None)
        self._template = ((key[0], key[1], *(a.copy() for a in key[2:])), w)
        return w

    def _shift(self, x0: np.ndarray | None) -> np.ndarray:
        """The warm start: the plan resampled ``Δt / h`` stages later, its commands in the
        box; ``x0`` (None: the plan's own) at stage 0, ``u_last`` as the previous command."""
        ocp = self.ocp
        lo, hi = self._command_box()
        fraction = self.control_dt / self.step
        if self.plan is not None and x0 is None:
            if self._shifter is None or self._shifter.fraction != fraction:
                self._shifter = Shift(ocp, self.nx, fraction)
            return self._shifter(self.plan, self.u_last, lo, hi, ocp.lbw, ocp.ubw)
        if self.plan is None:
            u = np.tile(np.clip(self.u_last, lo, hi), (self.horizon, 1))
            x = np.tile(x0, (self.horizon + 1, 1))
        else:
            u, z = ocp.split(self.plan)
            u = np.clip(resample(u, fraction), lo, hi)
            x = resample(z[:, : self.nx], fraction)
        if x0 is not None:
            x[0] = x0
        previous = np.vstack([self.u_last, u])[:, ocp.rate_index]
        w = ocp.join(u, np.hstack([x, previous]))
        interior = np.clip(w[ocp.nz :], ocp.lbw[ocp.nz :], ocp.ubw[ocp.nz :])
        return np.concatenate([w[: ocp.nz], interior])

    def act(self, obs: Mapping[str, Observation]) -> dict[str, np.ndarray]:
        """The feedback phase (observation -> command), then the preparation of the next
        step (RTI solvers; its time is off the measurement-to-command path)."""
        measured = time.perf_counter()
        x0, p = self._parameters(obs)
        w0 = self._warm_start(x0)
        started = time.perf_counter()
        try:
            w, ok, iterations = self.ocp.solve(w0, p)
        except Exception:  # a solver plug-in raising is a failure like any other
            w, ok, iterations = w0, False, -1
        elapsed = time.perf_counter() - started
        if self.time_limit is not None and elapsed > self.time_limit:
            ok = False
        if self.k in self.fail_at:  # injected failure
            ok = False
        if ok:
            self.plan, self.plan_age = w, 0
            u = w[self.ocp.nz : self.ocp.nz + self.nu].copy()  # the first command
        else:
            u = self._fall_back(w0)
        u = self._limit(u)
        self.u_last = u
        self.k += 1
        commands = self._commands(u)
        feedback = time.perf_counter() - measured
        preparation = self._prepare_next()
        self._status = {
            "solve_time": elapsed + preparation,
            "feedback_time": feedback,
            "preparation_time": preparation,
            "solver_failures": 0.0 if ok else 1.0,
            "fallbacks": 0.0 if ok else 1.0,
        }
        if iterations >= 0 and not self.solver.startswith("rti-osqp"):
            self._status["iterations"] = float(iterations)
        return commands

    def _prepare_next(self) -> float:
        """The RTI preparation phase for the next step, on the shifted plan; its time [s]."""
        if self.plan is None or not self.ocp.is_rti:
            return 0.0
        started = time.perf_counter()
        try:
            self.ocp.prepare(self._shifted())
        except Exception:  # the feedback phase prepares again (and fails there if it must)
            self.ocp.rti.invalidate()
        return time.perf_counter() - started

    def _fall_back(self, w0: np.ndarray) -> np.ndarray:
        """Count a failure; the command of the previous plan shifted to now (``w0`` is exactly
        that) while it still covers the current time, else zero. Drops the duals."""
        self.failures += 1
        self.fallbacks += 1
        if (
            self.plan is not None
            and (self.plan_age + 1) * self.control_dt < self.horizon * self.step
        ):
            self.plan, self.plan_age = w0, self.plan_age + 1
            u = self.ocp.split(w0)[0][0]
        else:
            self.plan, u = None, np.zeros(self.nu)
        self.ocp.lam_g[:] = 0.0
        self.ocp.lam_w[:] = 0.0
        return u

    def _limit(self, u: np.ndarray) -> np.ndarray:
        """Clip to the velocity box (QP tolerances) -- what the world would do anyway."""
        lo, hi = self._command_box()
        return np.clip(u, lo, hi)

    def status(self) -> dict[str, float]:
        """Per step: ``feedback_time`` [s] (observation to command: parameters, warm start,
        the QP on the prepared linearisation), ``preparation_time`` [s] (the next step's
        linearisation, RTI solvers; 0 otherwise), ``solve_time`` [s] (the solver's share of
        both), ``solver_failures`` and ``fallbacks`` (0 or 1), and ``iterations`` where the
        solver reports them (not OSQP)."""
        return dict(self._status)

    def predicted(self) -> tuple[np.ndarray, np.ndarray] | None:
        """The current plan as ``(U[N, nu], X[N + 1, nx])`` (None before the first solve)."""
        if self.plan is None:
            return None
        u, z = self.ocp.split(self.plan)
        return u, z[:, : self.nx]


class CentralizedMPC(RecedingHorizonMPC):
    """Whole-body MPC on the global observation: state ``(x, y, yaw, q_1..7)``, commands
    ``(v, omega, qdot_1..7)``."""

    agents = ("base", "arm")
    observation_set = "global"
    name = "mpc-centralized"
    nx, nu = 10, 9
    #: how far inside the reachable boundary an unreachable target is aimed at [m]
    #: (:func:`problems.reachable_goal`)
    reach_margin = 0.002
    #: whether the plan may count on the base to move (the fault-aware MPC says when not)
    _base_moves = True

    def _define(self) -> OCPProblem:
        return problems.whole_body_problem(self.weights, self.horizon, self.step)

    def _parameters(self, obs):
        o = obs["base"]
        goal = problems.reachable_goal(
            o["target"], o["base_pose"], self._base_moves, self.reach_margin
        )
        return problems.whole_body_parameters(
            o["base_pose"], o["arm_q"], o["ee_pos"], goal, self.ocp.compiled
        )

    def _commands(self, u):
        return {"base": u[:2].copy(), "arm": u[2:].copy()}

    def _first_rate_limit(self, control_dt):
        return problems.command_change_limit(control_dt)[self.ocp.rate_index]

    def _limit(self, u):
        u = super()._limit(u)
        u[:2] = LIMITS.clip_base(u[:2], self.u_last[:2], self.control_dt)
        u[2:] = LIMITS.clip_arm(u[2:], self.u_last[2:], self.control_dt)
        return u


class BaseMPC(RecedingHorizonMPC):
    """The base agent (local set): drives ``(v, omega)`` and models the arm as the rigid
    lever ``r = R(-yaw) (p_ee - p_base)`` it observes this step, carried with the base."""

    agents = ("base",)
    observation_set = "local"
    name = "mpc-base"
    nx, nu = 3, 2

    def _define(self) -> OCPProblem:
        return problems.base_lever_problem(self.weights, self.horizon, self.step)

    def _parameters(self, obs):
        o = obs["base"]
        return problems.base_lever_parameters(o["base_pose"], o["ee_pos"], o["target"])

    def _commands(self, u):
        return {"base": u.copy()}

    def _first_rate_limit(self, control_dt):
        return problems.command_change_limit(control_dt, arm=False)

    def _limit(self, u):
        return LIMITS.clip_base(super()._limit(u), self.u_last, self.control_dt)


class HeightArmMPC(RecedingHorizonMPC):
    """The height-only arm agent (local set): seven joint velocities, the base static, its
    yaw unknown.

    Height is the one end-effector coordinate yaw does not rotate (the base is planar), so
    the arm tracks the target's ``z`` (its FK corrected by the observed end-effector height)
    and keeps its horizontal reach ``(x, y)`` in its own frame where it was observed this step
    -- the rigid lever the base agent assumes -- leaving the plane to the base (with the base
    dead, undone: :class:`ArmMPC` reaches in 3-D).
    """

    agents = ("arm",)
    observation_set = "local"
    name = "mpc-arm-height"
    nx, nu = 7, 7

    def _define(self) -> OCPProblem:
        return problems.arm_height_problem(self.weights, self.horizon, self.step)

    def _parameters(self, obs):
        o = obs["arm"]
        return problems.arm_height_parameters(
            o["arm_q"], o["ee_pos"], o["target"], self.ocp.compiled
        )

    def _commands(self, u):
        return {"arm": u.copy()}

    def _first_rate_limit(self, control_dt):
        return problems.command_change_limit(control_dt, base=False)

    def _limit(self, u):
        return LIMITS.clip_arm(super()._limit(u), self.u_last, self.control_dt)


class ArmMPC(HeightArmMPC):
    """The arm agent (``local+start`` set) that reaches in 3-D.

    A :class:`~decentral.controllers.hand.HandMotionObserver` estimates the base yaw from the
    arm's own observations (the declared start pose, no-side-slip dead reckoning, still-base
    windows) and tells whether the base moves the hand. While it does, the arm solves the
    height problem (height tracked, horizontal reach kept where observed); once nobody else
    moves the hand it solves the 3-D reach problem: the goal in its own frame is the hand
    there plus the observed error turned by the estimated yaw
    (:func:`problems.arm_reach_problem`, one OCP whose parameter switches between the two).
    """

    name = "mpc-arm"
    #: the local set plus the base's start pose, the observer's heading prior
    observation_set = "local+start"
    #: the default cost: the shared weights with a heavier joint-velocity effort (0.5), which
    #: keeps the stretched arm from wandering along its near-singular directions when the
    #: target is out of reach
    default_weights = Weights(arm_effort=0.5)

    def __init__(self, *args, observer=None, weights: Weights | None = None, **kwargs) -> None:
        from decentral.controllers.hand import HandMotionObserver

        self.observer = observer or HandMotionObserver()
        self.reaching = 0
        super().__init__(*args, weights=weights or self.default_weights, **kwargs)

    def _define(self) -> OCPProblem:
        return problems.arm_reach_problem(self.weights, self.horizon, self.step)

    def _clear(self) -> None:
        super()._clear()
        self.observer.reset()
        self.reaching = 0

    def _parameters(self, obs):
        o = obs["arm"]
        self.observer.update(o["arm_q"], o["ee_pos"], o["base_start"])
        self.reaching = int(self.observer.base_still)
        return problems.arm_reach_parameters(
            o["arm_q"],
            o["ee_pos"],
            o["target"],
            self.observer.yaw,
            bool(self.reaching),
            use_c=self.ocp.compiled,
        )

    def status(self) -> dict[str, float]:
        return {**super().status(), "arm_reaching": float(self.reaching)}


@drives("base", "arm")
def decentralized_mpc(**params) -> list[Controller]:
    """The decentralized MPC pair :class:`BaseMPC` + :class:`ArmMPC` (3-D arm; same
    parameters)."""
    return [BaseMPC(**params), ArmMPC(**params)]


@drives("base", "arm")
def decentralized_mpc_height(**params) -> list[Controller]:
    """The height-only pair :class:`BaseMPC` + :class:`HeightArmMPC` (same parameters)."""
    return [BaseMPC(**params), HeightArmMPC(**params)]


decentralized_mpc_height.variant_of = "mpc-decentralized"  # teaching: not in "*"
