"""Model predictive control (casadi): a centralized whole-body MPC and a decentralized pair.

Every MPC here solves, each control step, the multiple-shooting OCP (see ``docs/mpc.md``)

    min  sum_k ||r(x_{k+1}, u_k, u_{k-1})||^2 + ||r_N(x_N)||^2
    s.t. x_{k+1} = f(x_k, u_k),  x_0 = observed,  u in the velocity box, x in the joint box,
         |u_k - u_{k-1}| <= a_max * dt  (base acceleration)

over ``N`` stages of ``step`` seconds. The residuals ``r`` hold the end-effector error (stage
and terminal), the effort, the command rate and (whole body) a small posture term; ``f`` is the
unicycle base (midpoint yaw) and integrated arm joint velocities; the end effector comes from
the symbolic FK of :mod:`decentral.controllers.symbolic`.

* :class:`CentralizedMPC` -- one OCP over ``(v, omega, qdot_1..7)`` on the global observation.
* :class:`BaseMPC` -- the base agent (local set): the arm is the rigid lever it observes,
  ``r = R(-yaw) (p_ee - p_base)``, carried along with the base.
* :class:`ArmMPC` -- the arm agent (local set): the base is static and its yaw unknown, so the
  arm drives the one yaw-invariant coordinate, the height ``z``, and keeps its horizontal
  reach (in its own frame) where the base last saw it.

Solvers (the ``solver`` argument): ``"rti-osqp"`` (default) -- one Gauss-Newton SQP step per
control step (real-time iteration) solved as a sparse QP by OSQP; ``"rti-<qp>"`` for another
casadi QP plugin (``hpipm``, ``qrqp``, ``proxqp``, ...); ``"ipopt"`` -- the exact NLP solved
to convergence (warm started); ``"fatrop"`` -- the same NLP with the structure-exploiting
fatrop. Every plan warm-starts the next solve, shifted by one control step.

A failed or timed-out solve never raises: the controller applies the previous plan, shifted
(else a zero command), and counts it; :meth:`status` reports per step ``solver_failures``,
``fallbacks``, ``solve_time`` [s] and ``iterations``, so ``result.controller_stats`` carries
their episode sums. ``fail_at`` (step indices) injects failures for tests.
"""

from __future__ import annotations

import time
from collections.abc import Iterable, Mapping
from dataclasses import dataclass

import casadi as ca
import numpy as np

from decentral.controllers.symbolic import ee_function
from decentral.interface import Controller, Task
from decentral.observability import Observation
from decentral.robot import LIMITS, spec

DEFAULT_SOLVER = "rti-osqp"
_JOINT_MARGIN = 1e-3  # rad inside the URDF range, so the servo reference never saturates


@dataclass(frozen=True)
class Weights:
    """Cost weights (per stage; distances in m, velocities in SI units)."""

    position: float = 10.0  # stage end-effector error, 1/m^2
    terminal: float = 50.0  # terminal end-effector error, 1/m^2
    base_effort: tuple[float, float] = (0.05, 0.02)  # (v, omega)
    arm_effort: float = 0.02  # each joint velocity
    base_rate: tuple[float, float] = (0.5, 0.1)  # (dv, domega) per stage
    arm_rate: float = 0.05  # each joint-velocity change per stage
    posture: float = 1e-3  # whole body: ||q - q_home||^2 per stage
    lever: float = 10.0  # arm agent: horizontal reach kept where the base saw it


def _unicycle(x: ca.SX, u: ca.SX, h: float) -> ca.SX:
    """Exact-in-midpoint discretization of ``(x, y, yaw)`` under ``(v, omega)`` for ``h`` s."""
    heading = x[2] + 0.5 * h * u[1]
    return ca.vertcat(x[0] + h * u[0] * ca.cos(heading), x[1] + h * u[0] * ca.sin(heading), x[2] + h * u[1])


class _OCP:
    """A multiple-shooting OCP, variables ordered stage by stage: ``w = (u0, x1, ..., xN)``.

    ``dynamics(x, u) -> x+``, ``stage(x+, u, u_prev, p) -> r``, ``terminal(xN, p) -> r``;
    the parameter vector is ``(x0, u_prev, p)``. Builds either one Gauss-Newton QP per call
    (``rti-*``) or an NLP solver (``ipopt``, ``fatrop``).
    """

    def __init__(
        self,
        nx: int,
        nu: int,
        n_params: int,
        dynamics,
        stage,
        terminal,
        horizon: int,
        u_bounds: tuple[np.ndarray, np.ndarray],
        x_bounds: tuple[np.ndarray, np.ndarray],
        rate_limit: np.ndarray,
        first_rate_limit: np.ndarray,
        solver: str,
        iterations: int = 1,
        time_limit: float | None = None,
        solver_options: Mapping | None = None,
    ) -> None:
        self.nx, self.nu, self.N = nx, nu, horizon
        self.solver = solver
        self.iterations = iterations
        x0 = ca.SX.sym("x0", nx)
        u_prev = ca.SX.sym("u_prev", nu)
        p = ca.SX.sym("p", n_params)
        self.n_par = nx + nu + n_params
        us = [ca.SX.sym(f"u{k}", nu) for k in range(horizon)]
        xs = [ca.SX.sym(f"x{k + 1}", nx) for k in range(horizon)]
        w, lbw, ubw, g, lbg, ubg, residuals = [], [], [], [], [], [], []
        rate_rows = np.flatnonzero(np.isfinite(rate_limit))
        x_prev, u_last = x0, u_prev
        for k in range(horizon):
            w += [us[k], xs[k]]
            lbw += [u_bounds[0], x_bounds[0]]
            ubw += [u_bounds[1], x_bounds[1]]
            limit = (first_rate_limit if k == 0 else rate_limit)[rate_rows]
            if k == 0:
                self._first_rows = slice(0, rate_rows.size)
                self._rate_rows = rate_rows
            if rate_rows.size:
                g.append((us[k] - u_last)[rate_rows.tolist()])
                lbg.append(-limit)
                ubg.append(limit)
            g.append(xs[k] - dynamics(x_prev, us[k]))
            lbg.append(np.zeros(nx))
            ubg.append(np.zeros(nx))
            residuals.append(stage(xs[k], us[k], u_last, p))
            x_prev, u_last = xs[k], us[k]
        residuals.append(terminal(xs[-1], p))
        self.w = ca.vertcat(*w)
        self.nw = self.w.numel()
        self.lbw, self.ubw = np.concatenate(lbw), np.concatenate(ubw)
        self.lbg, self.ubg = np.concatenate(lbg), np.concatenate(ubg)
        par = ca.vertcat(x0, u_prev, p)
        r = ca.vertcat(*residuals)
        gv = ca.vertcat(*g)
        self.ng = gv.numel()
        self.cost = ca.Function("cost", [self.w, par], [ca.sumsqr(r)])
        if solver.startswith("rti-"):
            jac_r = ca.jacobian(r, self.w)
            hess = 2 * ca.mtimes(jac_r.T, jac_r) + 1e-8 * ca.SX.eye(self.nw)
            grad = 2 * ca.mtimes(jac_r.T, r)
            jac_g = ca.jacobian(gv, self.w)
            self.qp_data = ca.Function("qp_data", [self.w, par], [hess, grad, jac_g, gv])
            plugin = solver[4:]
            options = {"error_on_fail": False}
            if plugin == "osqp":
                osqp = {"verbose": False, "eps_abs": 1e-5, "eps_rel": 1e-5, "max_iter": 4000}
                osqp["polish"] = True
                if time_limit:
                    osqp["time_limit"] = float(time_limit)
                options["osqp"] = osqp
            elif plugin in ("qrqp",):
                options["print_iter"] = False
                options["print_header"] = False
                options["print_info"] = False
            elif plugin == "hpipm":
                options["hpipm"] = {"iter_max": 100}
            options.update(solver_options or {})
            self.qp = ca.conic(
                "mpc_qp", plugin, {"h": hess.sparsity(), "a": jac_g.sparsity()}, options
            )
        elif solver in ("ipopt", "fatrop"):
            nlp = {"x": self.w, "p": par, "f": ca.sumsqr(r), "g": gv}
            options = {"print_time": False, "error_on_fail": False}
            if solver == "ipopt":
                options["ipopt"] = {
                    "print_level": 0,
                    "tol": 1e-8,
                    "max_iter": 200,
                    "warm_start_init_point": "yes",
                    "warm_start_bound_push": 1e-8,
                    "warm_start_mult_bound_push": 1e-8,
                    "mu_init": 1e-5,
                    "sb": "yes",
                }
                if time_limit:
                    options["ipopt"]["max_wall_time"] = float(time_limit)
            else:
                options["structure_detection"] = "auto"
                options["equality"] = [bool(e) for e in self.lbg == self.ubg]
                options["expand"] = True
                options["fatrop"] = {"print_level": 0, "tol": 1e-8, "mu_init": 1e-5}
                options["debug"] = False
            options.update(solver_options or {})
            self.nlp = ca.nlpsol("mpc_nlp", solver, nlp, options)
        else:
            raise ValueError(
                f"unknown MPC solver {solver!r}; use 'rti-osqp', 'rti-<casadi QP plugin>', "
                "'ipopt' or 'fatrop'"
            )
        self.lam_g = np.zeros(self.ng)
        self.lam_w = np.zeros(self.nw)

    def set_first_rate_limit(self, limit: np.ndarray) -> None:
        """Bound of ``|u_0 - u_prev|`` (the first command lasts one control step)."""
        limit = np.asarray(limit, dtype=float)[self._rate_rows]
        self.lbg[self._first_rows], self.ubg[self._first_rows] = -limit, limit

    def split(self, w: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(U[N, nu], X[N, nx])`` from the decision vector."""
        stages = w.reshape(self.N, self.nu + self.nx)
        return stages[:, : self.nu], stages[:, self.nu :]

    def solve(self, w0: np.ndarray, par: np.ndarray) -> tuple[np.ndarray, bool, int]:
        """Improve ``w0``; returns ``(w, success, iterations)``."""
        if self.solver.startswith("rti-"):
            w = w0.copy()
            total = 0
            for _ in range(self.iterations):
                hess, grad, jac_g, gv = self.qp_data(w, par)
                gv = np.asarray(gv).ravel()
                sol = self.qp(
                    h=hess,
                    g=grad,
                    a=jac_g,
                    lba=self.lbg - gv,
                    uba=self.ubg - gv,
                    lbx=self.lbw - w,
                    ubx=self.ubw - w,
                    x0=np.zeros(self.nw),
                    lam_x0=self.lam_w,
                    lam_a0=self.lam_g,
                )
                stats = self.qp.stats()
                total += max(int(stats.get("iter_count", -1)), 0)
                step = np.asarray(sol["x"]).ravel()
                if not stats.get("success", False) or not np.all(np.isfinite(step)):
                    return w0, False, total
                w = np.clip(w + step, self.lbw, self.ubw)
                self.lam_w = np.asarray(sol["lam_x"]).ravel()
                self.lam_g = np.asarray(sol["lam_a"]).ravel()
            return w, True, total
        sol = self.nlp(
            x0=w0,
            p=par,
            lbx=self.lbw,
            ubx=self.ubw,
            lbg=self.lbg,
            ubg=self.ubg,
            lam_x0=self.lam_w,
            lam_g0=self.lam_g,
        )
        stats = self.nlp.stats()
        w = np.asarray(sol["x"]).ravel()
        ok = bool(stats.get("success", False)) and np.all(np.isfinite(w))
        iterations = int(stats.get("iter_count", 0) or 0)
        if not ok:
            return w0, False, iterations
        self.lam_w = np.asarray(sol["lam_x"]).ravel()
        self.lam_g = np.asarray(sol["lam_g"]).ravel()
        return w, True, iterations


def _shift(values: np.ndarray, first: np.ndarray | None, fraction: float) -> np.ndarray:
    """Resample a stage trajectory ``values[N, n]`` ``fraction`` stages later (linear,
    holding the last value); ``first`` is the value before stage 0 (states) or None."""
    rows = values if first is None else np.vstack([first, values])
    grid = np.arange(len(rows), dtype=float)
    where = np.arange(len(values), dtype=float) + fraction + (0.0 if first is None else 1.0)
    return np.column_stack([np.interp(where, grid, rows[:, i]) for i in range(rows.shape[1])])


class _MPCController(Controller):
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
    ) -> None:
        """``horizon`` stages of ``step`` seconds; ``solver`` as in the module docstring;
        ``iterations`` SQP steps per control step (RTI solvers); ``time_limit`` [s] per solve
        (a solve past it counts as a failure); ``fail_at``: control-step indices at which the
        solve is treated as failed (fault injection for tests)."""
        if horizon < 1 or step <= 0:
            raise ValueError(f"horizon {horizon} must be >= 1 and step {step} > 0")
        self.horizon, self.step, self.solver = int(horizon), float(step), solver
        self.weights = weights or Weights()
        self.time_limit = time_limit
        self.fail_at = frozenset(int(k) for k in fail_at)
        self.ocp = self._build(iterations, time_limit, solver_options)
        self.control_dt = 0.05
        self._clear()

    # --- subclass hooks -----------------------------------------------------------------
    def _build(self, iterations, time_limit, solver_options) -> _OCP:
        raise NotImplementedError

    def _problem(self, obs: Mapping[str, Observation]) -> tuple[np.ndarray, np.ndarray]:
        """``(x0, p)`` from the observation."""
        raise NotImplementedError

    def _commands(self, u: np.ndarray) -> dict[str, np.ndarray]:
        raise NotImplementedError

    def _first_rate_limit(self, control_dt: float) -> np.ndarray:
        """Per command, the largest change of the first command (inf = none)."""
        return np.full(self.nu, np.inf)

    # --- episode ------------------------------------------------------------------------
    def _clear(self) -> None:
        self.k = 0
        self.plan: np.ndarray | None = None  # last decision vector (successful or shifted)
        self.plan_age = 0  # control steps since the plan was last solved
        self._plan_x0 = np.zeros(self.nx)
        self.u_last = np.zeros(self.nu)
        self.failures = 0
        self.fallbacks = 0
        self._status = {"solve_time": 0.0, "solver_failures": 0.0, "fallbacks": 0.0, "iterations": 0.0}
        self.ocp.lam_g[:] = 0.0
        self.ocp.lam_w[:] = 0.0

    def reset(self, task: Task) -> None:
        self.control_dt = task.control_dt
        self.ocp.set_first_rate_limit(self._first_rate_limit(task.control_dt))
        self._clear()

    def _warm_start(self, x0: np.ndarray) -> np.ndarray:
        if self.plan is None:
            u = np.tile(np.clip(self.u_last, self.ocp.lbw[: self.nu], self.ocp.ubw[: self.nu]), (self.horizon, 1))
            x = np.tile(x0, (self.horizon, 1))
        else:
            u, x = self.ocp.split(self.plan)
            fraction = self.control_dt / self.step
            x = _shift(x, self._plan_x0, fraction)
            u = _shift(u, None, fraction)
        w = np.hstack([u, x]).ravel()
        return np.clip(w, self.ocp.lbw, self.ocp.ubw)

    def act(self, obs: Mapping[str, Observation]) -> dict[str, np.ndarray]:
        x0, p = self._problem(obs)
        w0 = self._warm_start(x0)
        par = np.concatenate([x0, self.u_last, p])
        started = time.perf_counter()
        try:
            w, ok, iterations = self.ocp.solve(w0, par)
        except Exception:  # a solver plug-in raising is a failure like any other
            w, ok, iterations = w0, False, 0
        elapsed = time.perf_counter() - started
        if self.time_limit is not None and elapsed > self.time_limit:
            ok = False
        if self.k in self.fail_at:
            ok = False
        failure, fallback = 0.0, 0.0
        if ok:
            self.plan, self._plan_x0, self.plan_age = w, x0, 0
            u = self.ocp.split(w)[0][0]
        else:
            failure = 1.0
            self.failures += 1
            self.fallbacks += 1
            fallback = 1.0
            if self.plan is not None and self.plan_age * self.control_dt < self.horizon * self.step:
                # the previous plan, shifted to now (w0 is exactly that)
                self.plan, self._plan_x0 = w0, x0
                self.plan_age += 1
                u = self.ocp.split(w0)[0][0]
            else:
                self.plan = None
                u = np.zeros(self.nu)
            self.ocp.lam_g[:] = 0.0
            self.ocp.lam_w[:] = 0.0
        u = self._limit(u)
        self.u_last = u
        self.k += 1
        self._status = {
            "solve_time": elapsed,
            "solver_failures": failure,
            "fallbacks": fallback,
            "iterations": float(iterations),
        }
        return self._commands(u)

    def _limit(self, u: np.ndarray) -> np.ndarray:
        """Clip to the velocity box (QP tolerances) -- what the world would do anyway."""
        return np.clip(u, self.ocp.lbw[: self.nu], self.ocp.ubw[: self.nu])

    def status(self) -> dict[str, float]:
        return dict(self._status)

    def predicted(self) -> tuple[np.ndarray, np.ndarray] | None:
        """The current plan as ``(U[N, nu], X[N, nx])`` (None before the first success)."""
        return None if self.plan is None else self.ocp.split(self.plan)


def _base_rate_limits(step: float, control_dt: float) -> tuple[np.ndarray, np.ndarray]:
    return LIMITS.base_acceleration * step, LIMITS.base_acceleration * control_dt


def _sqrt(values) -> np.ndarray:
    return np.sqrt(np.asarray(values, dtype=float))


class CentralizedMPC(_MPCController):
    """Whole-body MPC on the global observation: state ``(x, y, yaw, q_1..7)``, commands
    ``(v, omega, qdot_1..7)``."""

    agents = ("base", "arm")
    observation_set = "global"
    name = "mpc-centralized"
    nx, nu = 10, 9

    def _build(self, iterations, time_limit, solver_options) -> _OCP:
        ee = ee_function()
        wts, h = self.weights, self.step
        home = spec.ARM_HOME

        def dynamics(x, u):
            return ca.vertcat(_unicycle(x[:3], u[:2], h), x[3:] + h * u[2:])

        def stage(x, u, u_prev, p):
            target, bias = p[:3], p[3:6]
            effort = np.concatenate([wts.base_effort, np.full(7, wts.arm_effort)])
            rate = np.concatenate([wts.base_rate, np.full(7, wts.arm_rate)])
            return ca.vertcat(
                np.sqrt(wts.position) * (ee(x[:3], x[3:]) + bias - target),
                _sqrt(effort) * u,
                _sqrt(rate) * (u - u_prev),
                np.sqrt(wts.posture) * (x[3:] - home),
            )

        def terminal(x, p):
            return np.sqrt(wts.terminal) * (ee(x[:3], x[3:]) + p[3:6] - p[:3])

        rate, first = _base_rate_limits(h, 0.05)
        inf7 = np.full(7, np.inf)
        return _OCP(
            self.nx,
            self.nu,
            6,
            dynamics,
            stage,
            terminal,
            self.horizon,
            (
                -np.concatenate([LIMITS.base_velocity, LIMITS.arm_velocity]),
                np.concatenate([LIMITS.base_velocity, LIMITS.arm_velocity]),
            ),
            (
                np.concatenate([[-np.inf] * 3, LIMITS.arm_lower + _JOINT_MARGIN]),
                np.concatenate([[np.inf] * 3, LIMITS.arm_upper - _JOINT_MARGIN]),
            ),
            np.concatenate([rate, inf7]),
            np.concatenate([first, inf7]),
            self.solver,
            iterations,
            time_limit,
            solver_options,
        )

    def _problem(self, obs):
        o = obs["base"]
        x0 = np.concatenate([o["base_pose"], o["arm_q"]])
        bias = o["ee_pos"] - np.asarray(ee_function()(x0[:3], x0[3:])).ravel()
        return x0, np.concatenate([o["target"], bias])

    def _commands(self, u):
        return {"base": u[:2].copy(), "arm": u[2:].copy()}

    def _first_rate_limit(self, control_dt):
        return np.concatenate([LIMITS.base_acceleration * control_dt, np.full(7, np.inf)])

    def _limit(self, u):
        u = super()._limit(u)
        u[:2] = LIMITS.clip_base(u[:2], self.u_last[:2], self.control_dt)
        return u


class BaseMPC(_MPCController):
    """The base agent (local set): drives ``(v, omega)`` and models the arm as the rigid
    lever ``r = R(-yaw) (p_ee - p_base)`` it observes this step, carried with the base."""

    agents = ("base",)
    observation_set = "local"
    name = "mpc-base"
    nx, nu = 3, 2

    def _build(self, iterations, time_limit, solver_options) -> _OCP:
        wts, h = self.weights, self.step

        def ee(x, lever):
            c, s = ca.cos(x[2]), ca.sin(x[2])
            return ca.vertcat(
                x[0] + c * lever[0] - s * lever[1], x[1] + s * lever[0] + c * lever[1], lever[2]
            )

        def stage(x, u, u_prev, p):
            target, lever = p[:3], p[3:6]
            return ca.vertcat(
                np.sqrt(wts.position) * (ee(x, lever) - target)[:2],
                _sqrt(wts.base_effort) * u,
                _sqrt(wts.base_rate) * (u - u_prev),
            )

        def terminal(x, p):
            return np.sqrt(wts.terminal) * (ee(x, p[3:6]) - p[:3])[:2]

        rate, first = _base_rate_limits(h, 0.05)
        return _OCP(
            self.nx,
            self.nu,
            6,
            lambda x, u: _unicycle(x, u, h),
            stage,
            terminal,
            self.horizon,
            (-LIMITS.base_velocity, LIMITS.base_velocity),
            (np.full(3, -np.inf), np.full(3, np.inf)),
            rate,
            first,
            self.solver,
            iterations,
            time_limit,
            solver_options,
        )

    def _problem(self, obs):
        o = obs["base"]
        pose, ee = o["base_pose"], o["ee_pos"]
        c, s = np.cos(pose[2]), np.sin(pose[2])
        dx, dy = ee[0] - pose[0], ee[1] - pose[1]
        lever = np.array([c * dx + s * dy, -s * dx + c * dy, ee[2]])
        return pose.copy(), np.concatenate([o["target"], lever])

    def _commands(self, u):
        return {"base": u.copy()}

    def _first_rate_limit(self, control_dt):
        return LIMITS.base_acceleration * control_dt

    def _limit(self, u):
        return LIMITS.clip_base(super()._limit(u), self.u_last, self.control_dt)


class ArmMPC(_MPCController):
    """The arm agent (local set): seven joint velocities, the base static, its yaw unknown.

    Height is the one end-effector coordinate yaw does not rotate (the base is planar), so
    the arm tracks ``z`` of the target (its FK corrected by the observed end-effector height)
    and keeps its horizontal reach ``(x, y)`` in its own frame where it was observed this step
    -- the rigid lever the base agent assumes -- leaving the plane to the base.
    """

    agents = ("arm",)
    observation_set = "local"
    name = "mpc-arm"
    nx, nu = 7, 7

    def _build(self, iterations, time_limit, solver_options) -> _OCP:
        ee = ee_function()
        wts, h = self.weights, self.step
        origin = ca.DM.zeros(3)
        home = spec.ARM_HOME

        def stage(x, u, u_prev, p):
            z_target, bias, reach = p[0], p[1], p[2:4]
            local = ee(origin, x)
            return ca.vertcat(
                np.sqrt(wts.position) * (local[2] + bias - z_target),
                np.sqrt(wts.lever) * (local[:2] - reach),
                np.sqrt(wts.arm_effort) * u,
                np.sqrt(wts.arm_rate) * (u - u_prev),
                np.sqrt(wts.posture) * (x - home),
            )

        def terminal(x, p):
            return np.sqrt(wts.terminal) * (ee(origin, x)[2] + p[1] - p[0])

        inf7 = np.full(7, np.inf)
        return _OCP(
            self.nx,
            self.nu,
            4,
            lambda x, u: x + h * u,
            stage,
            terminal,
            self.horizon,
            (-LIMITS.arm_velocity, LIMITS.arm_velocity),
            (LIMITS.arm_lower + _JOINT_MARGIN, LIMITS.arm_upper - _JOINT_MARGIN),
            inf7,
            inf7,
            self.solver,
            iterations,
            time_limit,
            solver_options,
        )

    def _problem(self, obs):
        o = obs["arm"]
        q = np.asarray(o["arm_q"], dtype=float)
        local = np.asarray(ee_function()(np.zeros(3), q)).ravel()
        bias = o["ee_pos"][2] - local[2]  # the base is planar: world z = arm-frame z
        return q.copy(), np.array([o["target"][2], bias, local[0], local[1]])

    def _commands(self, u):
        return {"arm": u.copy()}


def decentralized_mpc(**params) -> list[Controller]:
    """The decentralized MPC pair :class:`BaseMPC` + :class:`ArmMPC` (same parameters)."""
    return [BaseMPC(**params), ArmMPC(**params)]
