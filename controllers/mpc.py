"""Model predictive control (casadi): a centralized whole-body MPC and a decentralized pair.

Every MPC here solves, each control step, the multiple-shooting OCP (``docs/mpc.md``)

    min  sum_{k<N} ||r(x_k, u_k, u_k - u_{k-1})||^2 + ||r_N(x_N)||^2
    s.t. x_{k+1} = f(x_k, u_k),  x_0 = observed,  u in the velocity box, x in the joint box,
         |u_k - u_{k-1}| <= a_max * dt  (base acceleration; dt = control_dt for k = 0)

over ``N`` stages of ``step`` seconds. The residuals hold the end-effector error (stage and
terminal), the effort, the command rate and (whole body) a small posture term; ``f`` is the
unicycle base (midpoint heading) and integrated arm joint velocities; the end effector comes
from the symbolic FK of :mod:`decentral.controllers.symbolic`.

* :class:`CentralizedMPC` -- one OCP over ``(v, omega, qdot_1..7)`` on the global observation.
* :class:`BaseMPC` -- the base agent (local set): the arm is the rigid lever it observes,
  ``r = R(-yaw) (p_ee - p_base)``, carried along with the base.
* :class:`ArmMPC` -- the arm agent (local set): the base is static and its yaw unknown, so the
  arm drives the one yaw-invariant coordinate, the height ``z``, and keeps its horizontal
  reach (in its own frame) where it was observed -- the lever the base agent assumes.

Solvers (the ``solver`` argument): ``"rti-osqp"`` (default) -- one Gauss-Newton SQP step per
control step (real-time iteration), its QP solved by OSQP; ``"rti-<qp>"`` for another casadi
QP plug-in (``qrqp``, ``hpipm``, ...: not tuned here, see ``docs/mpc.md``); ``"ipopt"`` -- the
exact NLP solved to convergence, warm started; ``"fatrop"`` -- the same NLP with the
structure-exploiting fatrop. Every plan warm-starts the next solve, shifted one control step.

A failed or late solve never raises: the controller applies the previous plan, shifted to now
(else a zero command), and counts it; :meth:`_MPCController.status` reports per step
``solver_failures`` and ``fallbacks`` (0/1), ``solve_time`` [s] and, for NLP solvers,
``iterations``, so ``result.controller_stats`` carries their episode sums (``*_sum``).
``fail_at`` (control-step indices) injects failures for tests.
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
    arm_rate: float = 0.0  # each joint-velocity change per stage (0: effort only)
    posture: float = 1e-3  # whole body: ||q - q_home||^2 per stage
    lever: float = 10.0  # arm agent: horizontal reach kept where the base saw it


def _unicycle(x: ca.SX, u: ca.SX, h: float) -> ca.SX:
    """Exact-in-midpoint discretization of ``(x, y, yaw)`` under ``(v, omega)`` for ``h`` s."""
    heading = x[2] + 0.5 * h * u[1]
    return ca.vertcat(
        x[0] + h * u[0] * ca.cos(heading), x[1] + h * u[0] * ca.sin(heading), x[2] + h * u[1]
    )


class _OCP:
    """A multiple-shooting OCP in the stage-wise form structure-exploiting solvers need.

    Each stage's state is ``z = (x, u_prev[rate])``: the model state and the previous value
    of the commands whose rate is costed or limited, so every cost and constraint couples one
    stage only. Variables ``w = (z0, u0, z1, u1, ..., zN)``, ``z0`` fixed by its bounds;
    constraints per stage ``[z_{k+1} - F(z_k, u_k) = 0, |u_k[rate] - u_prev_k| <= limit]``.

    ``dynamics(x, u) -> x+``; ``stage(x, u, du, p) -> r`` (``du = u[rate] - u_prev``);
    ``terminal(xN, p) -> r``; the cost is the sum of squared residuals. Builds one
    Gauss-Newton QP per call (``rti-*``) or an NLP solver (``ipopt``, ``fatrop``).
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
        rate_index: list[int],
        rate_limit: np.ndarray,
        solver: str,
        iterations: int = 1,
        time_limit: float | None = None,
        solver_options: Mapping | None = None,
    ) -> None:
        self.nx, self.nu, self.N = nx, nu, horizon
        self.rate_index = list(rate_index)
        nr = len(self.rate_index)
        self.nz = nz = nx + nr
        self.solver, self.iterations = solver, iterations
        p = ca.SX.sym("p", n_params)
        zs = [ca.SX.sym(f"z{k}", nz) for k in range(horizon + 1)]
        us = [ca.SX.sym(f"u{k}", nu) for k in range(horizon)]
        rate_limit = np.asarray(rate_limit, dtype=float)
        lin = np.flatnonzero(np.isfinite(rate_limit))  # rate rows that are constraints
        self._lin = lin
        z_lb = np.concatenate([x_bounds[0], np.asarray(u_bounds[0])[self.rate_index]])
        z_ub = np.concatenate([x_bounds[1], np.asarray(u_bounds[1])[self.rate_index]])
        w, lbw, ubw, g, lbg, ubg, residuals = [], [], [], [], [], [], []
        self._first_rows: list[int] = []
        for k in range(horizon):
            z, u = zs[k], us[k]
            x, u_prev = z[:nx], z[nx:]
            w += [z, u]
            lbw += [z_lb, u_bounds[0]]
            ubw += [z_ub, u_bounds[1]]
            du = u[self.rate_index] - u_prev if nr else ca.SX.zeros(0)
            g.append(zs[k + 1] - ca.vertcat(dynamics(x, u), u[self.rate_index]))
            lbg.append(np.zeros(nz))
            ubg.append(np.zeros(nz))
            if lin.size:
                if k == 0:
                    row = sum(len(b) for b in lbg)
                    self._first_rows = list(range(row, row + lin.size))
                g.append(du[lin.tolist()])
                lbg.append(-rate_limit[lin])
                ubg.append(rate_limit[lin])
            residuals.append(stage(x, u, du, p))
        w.append(zs[-1])
        lbw.append(z_lb)
        ubw.append(z_ub)
        residuals.append(terminal(zs[-1][:nx], p))
        self.w = ca.vertcat(*w)
        self.nw = self.w.numel()
        self.lbw, self.ubw = np.concatenate(lbw), np.concatenate(ubw)
        self.lbg, self.ubg = np.concatenate(lbg), np.concatenate(ubg)
        r = ca.vertcat(*residuals)
        gv = ca.vertcat(*g)
        self.ng = gv.numel()
        self.cost = ca.Function("cost", [self.w, p], [ca.sumsqr(r)])
        if solver.startswith("rti-"):
            jac_r = ca.jacobian(r, self.w)
            hess = 2 * ca.mtimes(jac_r.T, jac_r) + 1e-8 * ca.SX.eye(self.nw)
            grad = 2 * ca.mtimes(jac_r.T, r)
            jac_g = ca.jacobian(gv, self.w)
            self.qp_data = ca.Function("qp_data", [self.w, p], [hess, grad, jac_g, gv])
            plugin = solver[4:]
            options: dict = {"error_on_fail": False}
            if plugin == "osqp":
                osqp = {
                    "verbose": False,
                    "eps_abs": 1e-4,
                    "eps_rel": 1e-4,
                    "max_iter": 4000,
                    "scaling": 1,
                }
                osqp["polish"] = False  # (this OSQP build has no time_limit setting)
                options["osqp"] = osqp
            elif plugin == "qrqp":
                options.update(print_iter=False, print_header=False, print_info=False)
            elif plugin == "hpipm":
                options.update(
                    N=horizon,
                    nx=[nz] * (horizon + 1),
                    nu=[nu] * horizon + [0],
                    ng=[int(lin.size)] * horizon + [0],
                )
                options["hpipm"] = {"iter_max": 50, "mode": "speed"}
            options.update(solver_options or {})
            self.qp = ca.conic(
                "mpc_qp", plugin, {"h": hess.sparsity(), "a": jac_g.sparsity()}, options
            )
        elif solver in ("ipopt", "fatrop"):
            nlp = {"x": self.w, "p": p, "f": ca.sumsqr(r), "g": gv}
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
        """Bound of ``|u_0 - u_prev|`` per rate command (the first command lasts one control
        step, later ones one MPC step)."""
        if self._first_rows:
            limit = np.asarray(limit, dtype=float)[self._lin]
            self.lbg[self._first_rows], self.ubg[self._first_rows] = -limit, limit

    def split(self, w: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(U[N, nu], Z[N + 1, nz])`` from the decision vector."""
        stride = self.nz + self.nu
        stages = w[: self.N * stride].reshape(self.N, stride)
        z = np.vstack([stages[:, : self.nz], w[self.N * stride :]])
        return stages[:, self.nz :], z

    def join(self, u: np.ndarray, z: np.ndarray) -> np.ndarray:
        return np.concatenate([np.hstack([z[:-1], u]).ravel(), z[-1]])

    def solve(self, w0: np.ndarray, p: np.ndarray) -> tuple[np.ndarray, bool, int]:
        """Improve ``w0`` (its ``z0`` is the initial condition); ``(w, success, iterations)``."""
        lbw, ubw = self.lbw.copy(), self.ubw.copy()
        lbw[: self.nz] = ubw[: self.nz] = w0[: self.nz]
        if self.solver.startswith("rti-"):
            w = w0.copy()
            total = 0
            for _ in range(self.iterations):
                hess, grad, jac_g, gv = self.qp_data(w, p)
                gv = np.asarray(gv).ravel()
                sol = self.qp(
                    h=hess,
                    g=grad,
                    a=jac_g,
                    lba=self.lbg - gv,
                    uba=self.ubg - gv,
                    lbx=lbw - w,
                    ubx=ubw - w,
                    x0=np.zeros(self.nw),
                    lam_x0=self.lam_w,
                    lam_a0=self.lam_g,
                )
                stats = self.qp.stats()
                total += max(int(stats.get("iter_count", -1)), 0)
                step = np.asarray(sol["x"]).ravel()
                if not stats.get("success", False) or not np.all(np.isfinite(step)):
                    return w0, False, total
                w = np.clip(w + step, lbw, ubw)
                self.lam_w = np.asarray(sol["lam_x"]).ravel()
                self.lam_g = np.asarray(sol["lam_a"]).ravel()
            return w, True, total
        sol = self.nlp(
            x0=w0,
            p=p,
            lbx=lbw,
            ubx=ubw,
            lbg=self.lbg,
            ubg=self.ubg,
            lam_x0=self.lam_w,
            lam_g0=self.lam_g,
        )
        stats = self.nlp.stats()
        w = np.asarray(sol["x"]).ravel()
        ok = bool(stats.get("success", False)) and bool(np.all(np.isfinite(w)))
        iterations = int(stats.get("iter_count", 0) or 0)
        if not ok:
            return w0, False, iterations
        self.lam_w = np.asarray(sol["lam_x"]).ravel()
        self.lam_g = np.asarray(sol["lam_g"]).ravel()
        return w, True, iterations


def _resample(values: np.ndarray, fraction: float) -> np.ndarray:
    """Rows of a stage trajectory read ``fraction`` stages later (linear, last row held)."""
    grid = np.arange(len(values), dtype=float)
    where = np.minimum(grid + fraction, grid[-1])
    return np.column_stack([np.interp(where, grid, values[:, i]) for i in range(values.shape[1])])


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
        """``horizon`` stages of ``step`` seconds; ``solver``: ``"rti-osqp"`` (default, fast),
        ``"ipopt"`` (exact), ``"fatrop"`` (exact, structure-exploiting) or
        ``"rti-<casadi QP plug-in>"`` (experimental); ``weights``: the cost (:class:`Weights`);
        ``iterations``: Gauss-Newton steps per control step (RTI solvers); ``time_limit`` [s]:
        a solve taking longer counts as failed; ``solver_options``: casadi plug-in options,
        top-level keys replacing ours (e.g. ``{"osqp": {...}}``); ``fail_at``: control-step
        indices at which the solve is treated as failed (fault injection for tests)."""
        if horizon < 1 or step <= 0:
            raise ValueError(f"horizon {horizon} must be >= 1 and step {step} > 0")
        self.horizon, self.step, self.solver = int(horizon), float(step), solver
        self.weights = weights or Weights()
        self.time_limit = time_limit
        self.fail_at = frozenset(int(k) for k in fail_at)
        self.ocp = self._build(iterations, time_limit, solver_options)
        self.control_dt = 0.05
        self.ocp.set_first_rate_limit(self._first_rate_limit(self.control_dt))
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
        """Per rate command, the largest change of the first command (inf = none)."""
        return np.full(len(self.ocp.rate_index), np.inf)

    # --- episode ------------------------------------------------------------------------
    def _clear(self) -> None:
        self.k = 0
        self.plan: np.ndarray | None = None  # last decision vector (solved, or shifted)
        self.plan_age = 0  # control steps since the plan was last solved
        self.u_last = np.zeros(self.nu)
        self.failures = 0
        self.fallbacks = 0
        self._status = {"solve_time": 0.0, "solver_failures": 0.0, "fallbacks": 0.0}
        self.ocp.lam_g[:] = 0.0
        self.ocp.lam_w[:] = 0.0

    def reset(self, task: Task) -> None:
        self.control_dt = task.control_dt
        self.ocp.set_first_rate_limit(self._first_rate_limit(task.control_dt))
        self._clear()

    def _warm_start(self, x0: np.ndarray) -> np.ndarray:
        """The previous plan shifted by one control step (or a standstill guess), with
        ``z0 = (x0, u_last)``."""
        ocp = self.ocp
        lo, hi = ocp.lbw[ocp.nz : ocp.nz + self.nu], ocp.ubw[ocp.nz : ocp.nz + self.nu]
        if self.plan is None:
            u = np.tile(np.clip(self.u_last, lo, hi), (self.horizon, 1))
            x = np.tile(x0, (self.horizon + 1, 1))
        else:
            u, z = ocp.split(self.plan)
            fraction = self.control_dt / self.step
            u = np.clip(_resample(u, fraction), lo, hi)
            x = _resample(z[:, : self.nx], fraction)
        x[0] = x0
        previous = np.vstack([self.u_last, u])[:, ocp.rate_index]
        w = ocp.join(u, np.hstack([x, previous]))
        interior = np.clip(w[ocp.nz :], ocp.lbw[ocp.nz :], ocp.ubw[ocp.nz :])
        return np.concatenate([w[: ocp.nz], interior])

    def act(self, obs: Mapping[str, Observation]) -> dict[str, np.ndarray]:
        x0, p = self._problem(obs)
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
            u = self.ocp.split(w)[0][0]
        else:
            self.failures += 1
            self.fallbacks += 1
            if (
                self.plan is not None
                and (self.plan_age + 1) * self.control_dt < self.horizon * self.step
            ):
                # the previous plan, shifted to now (w0 is exactly that)
                self.plan, self.plan_age = w0, self.plan_age + 1
                u = self.ocp.split(w0)[0][0]
            else:
                self.plan, u = None, np.zeros(self.nu)
            self.ocp.lam_g[:] = 0.0
            self.ocp.lam_w[:] = 0.0
        u = self._limit(u)
        self.u_last = u
        self.k += 1
        self._status = {
            "solve_time": elapsed,
            "solver_failures": 0.0 if ok else 1.0,
            "fallbacks": 0.0 if ok else 1.0,
        }
        if iterations >= 0 and not self.solver.startswith("rti-osqp"):
            self._status["iterations"] = float(iterations)
        return self._commands(u)

    def _limit(self, u: np.ndarray) -> np.ndarray:
        """Clip to the velocity box (QP tolerances) -- what the world would do anyway."""
        ocp = self.ocp
        return np.clip(u, ocp.lbw[ocp.nz : ocp.nz + self.nu], ocp.ubw[ocp.nz : ocp.nz + self.nu])

    def status(self) -> dict[str, float]:
        """Per step: ``solve_time`` [s], ``solver_failures`` and ``fallbacks`` (0 or 1), and
        ``iterations`` where the solver reports them (not OSQP)."""
        return dict(self._status)

    def predicted(self) -> tuple[np.ndarray, np.ndarray] | None:
        """The current plan as ``(U[N, nu], X[N + 1, nx])`` (None before the first solve)."""
        if self.plan is None:
            return None
        u, z = self.ocp.split(self.plan)
        return u, z[:, : self.nx]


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
        arm_rate = wts.arm_rate > 0
        rate_index = [0, 1, *range(2, 9)] if arm_rate else [0, 1]
        rate_w = np.concatenate([wts.base_rate, np.full(7, wts.arm_rate)])[rate_index]
        rate_limit = np.concatenate([LIMITS.base_acceleration * h, np.full(7, np.inf)])
        effort = _sqrt(np.concatenate([wts.base_effort, np.full(7, wts.arm_effort)]))

        def dynamics(x, u):
            return ca.vertcat(_unicycle(x[:3], u[:2], h), x[3:] + h * u[2:])

        def stage(x, u, du, p):
            return ca.vertcat(
                np.sqrt(wts.position) * (ee(x[:3], x[3:]) + p[3:6] - p[:3]),
                effort * u,
                _sqrt(rate_w) * du,
                np.sqrt(wts.posture) * (x[3:] - home),
            )

        def terminal(x, p):
            return ca.vertcat(
                np.sqrt(wts.position + wts.terminal) * (ee(x[:3], x[3:]) + p[3:6] - p[:3]),
                np.sqrt(wts.posture) * (x[3:] - home),
            )

        bound = np.concatenate([LIMITS.base_velocity, LIMITS.arm_velocity])
        return _OCP(
            self.nx,
            self.nu,
            6,
            dynamics,
            stage,
            terminal,
            self.horizon,
            (-bound, bound),
            (
                np.concatenate([[-np.inf] * 3, LIMITS.arm_lower + _JOINT_MARGIN]),
                np.concatenate([[np.inf] * 3, LIMITS.arm_upper - _JOINT_MARGIN]),
            ),
            rate_index,
            rate_limit[rate_index],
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
        limit = np.concatenate([LIMITS.base_acceleration * control_dt, np.full(7, np.inf)])
        return limit[self.ocp.rate_index]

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

        def planar_ee(x, lever):
            c, s = ca.cos(x[2]), ca.sin(x[2])
            return ca.vertcat(
                x[0] + c * lever[0] - s * lever[1], x[1] + s * lever[0] + c * lever[1]
            )

        def stage(x, u, du, p):
            return ca.vertcat(
                np.sqrt(wts.position) * (planar_ee(x, p[2:4]) - p[:2]),
                _sqrt(wts.base_effort) * u,
                _sqrt(wts.base_rate) * du,
            )

        def terminal(x, p):
            return np.sqrt(wts.position + wts.terminal) * (planar_ee(x, p[2:4]) - p[:2])

        return _OCP(
            self.nx,
            self.nu,
            4,
            lambda x, u: _unicycle(x, u, h),
            stage,
            terminal,
            self.horizon,
            (-LIMITS.base_velocity, LIMITS.base_velocity),
            (np.full(3, -np.inf), np.full(3, np.inf)),
            [0, 1],
            LIMITS.base_acceleration * h,
            self.solver,
            iterations,
            time_limit,
            solver_options,
        )

    def _problem(self, obs):
        """The target's ``(x, y)`` and the observed lever in the base frame (its height does
        not matter to the base: it cannot change it)."""
        o = obs["base"]
        pose, ee = o["base_pose"], o["ee_pos"]
        c, s = np.cos(pose[2]), np.sin(pose[2])
        dx, dy = ee[0] - pose[0], ee[1] - pose[1]
        lever = np.array([c * dx + s * dy, -s * dx + c * dy])
        return pose.copy(), np.concatenate([o["target"][:2], lever])

    def _commands(self, u):
        return {"base": u.copy()}

    def _first_rate_limit(self, control_dt):
        return LIMITS.base_acceleration * control_dt

    def _limit(self, u):
        return LIMITS.clip_base(super()._limit(u), self.u_last, self.control_dt)


class ArmMPC(_MPCController):
    """The arm agent (local set): seven joint velocities, the base static, its yaw unknown.

    Height is the one end-effector coordinate yaw does not rotate (the base is planar), so
    the arm tracks the target's ``z`` (its FK corrected by the observed end-effector height)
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
        rate_index = list(range(7)) if wts.arm_rate > 0 else []

        def stage(x, u, du, p):
            local = ee(origin, x)
            return ca.vertcat(
                np.sqrt(wts.position) * (local[2] + p[1] - p[0]),
                np.sqrt(wts.lever) * (local[:2] - p[2:4]),
                np.sqrt(wts.arm_effort) * u,
                np.sqrt(wts.arm_rate) * du,
                np.sqrt(wts.posture) * (x - home),
            )

        def terminal(x, p):
            local = ee(origin, x)
            return ca.vertcat(
                np.sqrt(wts.position + wts.terminal) * (local[2] + p[1] - p[0]),
                np.sqrt(wts.lever) * (local[:2] - p[2:4]),
                np.sqrt(wts.posture) * (x - home),
            )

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
            rate_index,
            np.full(len(rate_index), np.inf),
            self.solver,
            iterations,
            time_limit,
            solver_options,
        )

    def _problem(self, obs):
        """The target height, the FK-to-observation height bias and the current reach."""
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
