r"""Decentralized PI versus a centralized LQG design on a MIMO plant.

The plant is a matrix of first-order-plus-dead-time (FOPTD) elements

.. math:: g_{ij}(s) = \frac{k_{ij} e^{-\theta_{ij} s}}{\tau_{ij} s + 1},

e.g. the Wood--Berry distillation column (:data:`WOOD_BERRY`, time in minutes).
Delays are replaced by Padé approximants wherever a finite-dimensional model is
needed (state space, closed-loop poles, simulation); frequency responses and loop
margins can also use the exact delays (:func:`plant_frequency_response`).

Everything MIMO is assembled from SISO blocks with plain matrices (no ``slycot``).
A controller is a :class:`LinearController` with inputs ``[r; y_meas]`` and
output ``u``:

.. math:: \dot x_k = A x_k + B_r r + B_y y_m, \qquad u = C x_k + D_r r + D_y y_m.

Faults are static masks: an actuator fault forces the plant input to zero,
:math:`u_p = F_a u`; a sensor fault replaces the measurement by a constant,
:math:`y_m = F_s y + (I - F_s) b` (``b = 0``: reads zero, ``b = y(t_f)``: frozen).
"""

from __future__ import annotations

import itertools
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import control as ct
import numpy as np
from scipy.optimize import brentq

__all__ = [
    "FOPTD",
    "WOOD_BERRY",
    "WOOD_BERRY_FEED",
    "Fault",
    "LinearController",
    "Margins",
    "Outcome",
    "PIGains",
    "PlantSS",
    "Scenario",
    "Simulation",
    "closed_loop",
    "closed_loop_poles",
    "dc_gain",
    "decentralized_pi",
    "fault_outcome",
    "loop_at_a_time",
    "loop_margins",
    "lqgi_controller",
    "mimo_state_space",
    "plant_frequency_response",
    "relative_gain_array",
    "simc_pi",
    "simulate",
]


@dataclass(frozen=True)
class FOPTD:
    r"""First-order plus dead time :math:`k e^{-\theta s} / (\tau s + 1)`."""

    gain: float
    tau: float
    delay: float

    def freq(self, w: np.ndarray) -> np.ndarray:
        """Exact frequency response at angular frequencies ``w`` (delay included)."""
        s = 1j * np.asarray(w, dtype=float)
        return self.gain * np.exp(-self.delay * s) / (self.tau * s + 1.0)

    def tf(self, pade_order: int) -> ct.TransferFunction:
        """Transfer function with the delay replaced by a Padé approximant of ``pade_order``."""
        lag = ct.tf([self.gain], [self.tau, 1.0])
        if self.delay == 0.0 or pade_order == 0:
            return lag
        num, den = ct.pade(self.delay, pade_order)
        return lag * ct.tf(num, den)


#: Wood--Berry column (Wood & Berry, 1973). Outputs: top and bottom methanol
#: compositions (mol %); inputs: reflux and steam flow (lb/min); time in minutes.
WOOD_BERRY: tuple[tuple[FOPTD, FOPTD], tuple[FOPTD, FOPTD]] = (
    (FOPTD(12.8, 16.7, 1.0), FOPTD(-18.9, 21.0, 3.0)),
    (FOPTD(6.6, 10.9, 7.0), FOPTD(-19.4, 14.4, 3.0)),
)

#: Feed-flow disturbance column of the Wood--Berry model.
WOOD_BERRY_FEED: tuple[FOPTD, FOPTD] = (FOPTD(3.8, 14.9, 8.1), FOPTD(4.9, 13.2, 3.4))


def dc_gain(models: Sequence[Sequence[FOPTD]]) -> np.ndarray:
    """Steady-state gain matrix :math:`K = G(0)`."""
    return np.array([[g.gain for g in row] for row in models], dtype=float)


def relative_gain_array(gain: np.ndarray) -> np.ndarray:
    r"""Bristol's relative gain array :math:`\Lambda = K \circ (K^{-1})^\top`.

    :math:`\lambda_{ij}` is the ratio of the gain from :math:`u_j` to :math:`y_i` with
    all other loops open to the same gain with all other loops perfectly closed;
    pair on elements close to 1 and never on negative ones.
    """
    gain = np.asarray(gain, dtype=float)
    return gain * np.linalg.inv(gain).T


@dataclass(frozen=True)
class PIGains:
    r"""PI controller :math:`c(s) = k_c (1 + 1 / (\tau_I s))`."""

    kc: float
    ti: float

    def freq(self, w: np.ndarray) -> np.ndarray:
        s = 1j * np.asarray(w, dtype=float)
        return self.kc * (1.0 + 1.0 / (self.ti * s))

    def tf(self) -> ct.TransferFunction:
        return ct.tf([self.kc * self.ti, self.kc], [self.ti, 0.0])


def simc_pi(model: FOPTD, tau_c: float | None = None) -> PIGains:
    r"""Skogestad's SIMC PI rule for an FOPTD model.

    .. math:: k_c = \frac{1}{k}\frac{\tau}{\tau_c + \theta}, \qquad
              \tau_I = \min(\tau,\ 4(\tau_c + \theta)),

    with the closed-loop time constant :math:`\tau_c` defaulting to :math:`\theta`
    (the "tight but robust" choice: gain margin about 3, phase margin about 50-60°).
    """
    tc = model.delay if tau_c is None else float(tau_c)
    kc = model.tau / (model.gain * (tc + model.delay))
    return PIGains(kc=kc, ti=min(model.tau, 4.0 * (tc + model.delay)))


@dataclass(frozen=True)
class PlantSS:
    r"""Strictly proper plant :math:`\dot x = A x + B_u u + B_d d`, :math:`y = C x`."""

    A: np.ndarray
    Bu: np.ndarray
    Bd: np.ndarray
    C: np.ndarray

    @property
    def n_inputs(self) -> int:
        return self.Bu.shape[1]

    @property
    def n_outputs(self) -> int:
        return self.C.shape[0]


def mimo_state_space(
    models: Sequence[Sequence[FOPTD]],
    disturbance: Sequence[FOPTD] | None = None,
    pade_order: int = 5,
) -> PlantSS:
    """Assemble the Padé state-space model of ``y = G u + g_d d`` from SISO realizations.

    Each element is realized on its own (SISO ``tf -> ss`` needs no ``slycot``); the
    blocks are stacked block-diagonally and wired by 0/1 input and output maps.
    """
    n_out, n_in = len(models), len(models[0])
    columns = [[models[i][j] for i in range(n_out)] for j in range(n_in)]
    if disturbance is not None:
        columns.append(list(disturbance))
    blocks: list[ct.StateSpace] = []
    in_map: list[int] = []
    out_map: list[int] = []
    for j, column in enumerate(columns):
        for i, element in enumerate(column):
            blocks.append(ct.ss(element.tf(pade_order)))
            in_map.append(j)
            out_map.append(i)
    stacked = ct.append(*blocks)
    if np.any(np.abs(stacked.D) > 0):
        raise ValueError("every element must be strictly proper")
    t_in = np.zeros((len(blocks), len(columns)))
    t_out = np.zeros((n_out, len(blocks)))
    t_in[np.arange(len(blocks)), in_map] = 1.0
    t_out[out_map, np.arange(len(blocks))] = 1.0
    b = np.asarray(stacked.B) @ t_in
    bd = b[:, n_in:] if disturbance is not None else np.zeros((b.shape[0], 0))
    return PlantSS(A=np.asarray(stacked.A), Bu=b[:, :n_in], Bd=bd, C=t_out @ stacked.C)


def plant_frequency_response(models: Sequence[Sequence[FOPTD]], w: np.ndarray) -> np.ndarray:
    """Exact (delay-including) response ``G(jw)``, shape ``(len(w), n_out, n_in)``."""
    return np.stack([np.stack([g.freq(w) for g in row], axis=-1) for row in models], axis=-2)


def _ss_freq(a: np.ndarray, b: np.ndarray, c: np.ndarray, d: np.ndarray, w: np.ndarray):
    r""":math:`C (j\omega I - A)^{-1} B + D` for every ``w``, shape ``(len(w), p, m)``."""
    eye = np.eye(a.shape[0])
    out = [c @ np.linalg.solve(1j * wk * eye - a, b) + d for wk in np.asarray(w, dtype=float)]
    return np.asarray(out)


@dataclass(frozen=True)
class LinearController:
    r"""LTI controller with inputs ``[r; y_m]`` and output ``u``.

    .. math:: \dot x_k = A x_k + B_r r + B_y y_m, \qquad u = C x_k + D_r r + D_y y_m.
    """

    A: np.ndarray
    Br: np.ndarray
    By: np.ndarray
    C: np.ndarray
    Dr: np.ndarray
    Dy: np.ndarray

    def feedback_freq(self, w: np.ndarray) -> np.ndarray:
        r"""Negative-feedback gain :math:`K(j\omega)` with :math:`u = -K y` (for ``r = 0``)."""
        return -_ss_freq(self.A, self.By, self.C, self.Dy, w)


def decentralized_pi(gains: Sequence[PIGains]) -> LinearController:
    r"""Diagonal PI, one loop per pair :math:`(u_i, y_i)`.

    .. math:: u_i = k_{c,i} (e_i + z_i / \tau_{I,i}), \qquad \dot z_i = e_i = r_i - y_i.
    """
    m = len(gains)
    kc = np.array([g.kc for g in gains])
    ti = np.array([g.ti for g in gains])
    eye = np.eye(m)
    return LinearController(
        A=np.zeros((m, m)), Br=eye, By=-eye, C=np.diag(kc / ti), Dr=np.diag(kc), Dy=-np.diag(kc)
    )


def lqgi_controller(
    plant: PlantSS,
    output_weight: float = 1.0,
    integral_weight: float = 0.01,
    input_weight: float = 1.0,
    process_noise: float = 1.0,
    sensor_noise: float = 1.0,
) -> LinearController:
    r"""Centralized LQG controller with integral action on the Padé model.

    LQR on the plant augmented with :math:`\dot z = r - y` minimizes
    :math:`\int q_y |y|^2 + q_z |z|^2 + r_u |u|^2\,dt`, giving
    :math:`u = -K_x \hat x - K_z z`; a Kalman filter (input noise of intensity
    ``process_noise``, sensor noise ``sensor_noise``) supplies :math:`\hat x` from both
    measurements and the *commanded* inputs. Each input uses every measurement.
    """
    a, b, c = plant.A, plant.Bu, plant.C
    n, m, p = a.shape[0], b.shape[1], c.shape[0]
    a_aug = np.block([[a, np.zeros((n, p))], [-c, np.zeros((p, p))]])
    b_aug = np.vstack([b, np.zeros((p, m))])
    q = np.zeros((n + p, n + p))
    q[:n, :n] = output_weight * c.T @ c
    q[n:, n:] = integral_weight * np.eye(p)
    k_aug, _, _ = ct.lqr(a_aug, b_aug, q, input_weight * np.eye(m), method="scipy")
    kx, kz = k_aug[:, :n], k_aug[:, n:]
    gain, _, _ = ct.lqe(
        a, b, c, process_noise * np.eye(m), sensor_noise * np.eye(p), method="scipy"
    )
    ak = np.block([[a - b @ kx - gain @ c, -b @ kz], [np.zeros((p, n)), np.zeros((p, p))]])
    return LinearController(
        A=ak,
        Br=np.vstack([np.zeros((n, p)), np.eye(p)]),
        By=np.vstack([gain, -np.eye(p)]),
        C=np.hstack([-kx, -kz]),
        Dr=np.zeros((m, p)),
        Dy=np.zeros((m, p)),
    )


@dataclass(frozen=True)
class Fault:
    """``kind`` is ``"none"``, ``"actuator"``, ``"sensor_zero"`` or ``"sensor_frozen"``."""

    kind: str = "none"
    channel: int = 0

    def masks(self, m: int, p: int) -> tuple[np.ndarray, np.ndarray]:
        """Actuator mask :math:`F_a` and sensor mask :math:`F_s` (identity = healthy)."""
        fa, fs = np.eye(m), np.eye(p)
        if self.kind == "actuator":
            fa[self.channel, self.channel] = 0.0
        elif self.kind in ("sensor_zero", "sensor_frozen"):
            fs[self.channel, self.channel] = 0.0
        elif self.kind != "none":
            raise ValueError(f"unknown fault kind {self.kind!r}")
        return fa, fs

    @property
    def label(self) -> str:
        if self.kind == "none":
            return "nominal"
        what = {"actuator": "actuator", "sensor_zero": "sensor", "sensor_frozen": "sensor"}
        how = {"actuator": "dead", "sensor_zero": "reads 0", "sensor_frozen": "frozen"}
        return f"{what[self.kind]} {self.channel + 1} {how[self.kind]}"


def closed_loop(plant: PlantSS, ctrl: LinearController, fault: Fault = Fault()) -> ct.StateSpace:
    r"""Closed loop with inputs ``[r; d; b]`` and outputs ``[y; u_cmd]``, states ``[x; x_k]``.

    .. math:: u_p = F_a u, \quad y_m = F_s C x + (I - F_s) b.
    """
    a, bu, bd, c = plant.A, plant.Bu, plant.Bd, plant.C
    m, p = bu.shape[1], c.shape[0]
    fa, fs = fault.masks(m, p)
    nk = ctrl.A.shape[0]
    hold = np.eye(p) - fs
    bfa = bu @ fa
    a_cl = np.block([[a + bfa @ ctrl.Dy @ fs @ c, bfa @ ctrl.C], [ctrl.By @ fs @ c, ctrl.A]])
    b_cl = np.block(
        [
            [bfa @ ctrl.Dr, bd, bfa @ ctrl.Dy @ hold],
            [ctrl.Br, np.zeros((nk, bd.shape[1])), ctrl.By @ hold],
        ]
    )
    c_cl = np.block([[c, np.zeros((p, nk))], [ctrl.Dy @ fs @ c, ctrl.C]])
    d_cl = np.block(
        [
            [np.zeros((p, p + bd.shape[1] + p))],
            [ctrl.Dr, np.zeros((m, bd.shape[1])), ctrl.Dy @ hold],
        ]
    )
    return ct.ss(a_cl, b_cl, c_cl, d_cl)


def closed_loop_poles(plant: PlantSS, ctrl: LinearController, fault: Fault = Fault()) -> np.ndarray:
    """Eigenvalues of the closed-loop state matrix, sorted by decreasing real part."""
    poles = np.linalg.eigvals(np.asarray(closed_loop(plant, ctrl, fault).A))
    return poles[np.argsort(-poles.real)]


@dataclass(frozen=True)
class Margins:
    """Gain margin (ratio), phase margin (degrees) and their crossover frequencies (rad/min)."""

    gain_margin: float
    phase_margin: float
    w_phase_crossover: float
    w_gain_crossover: float


def _crossings(f: Callable[[float], float], logw: np.ndarray, values: np.ndarray) -> list[float]:
    idx = np.nonzero(np.sign(values[:-1]) * np.sign(values[1:]) < 0)[0]
    return [brentq(f, logw[k], logw[k + 1], xtol=1e-12) for k in idx]


def loop_margins(
    loop: Callable[[np.ndarray], np.ndarray], w_min: float = 1e-4, w_max: float = 1e2, n: int = 4000
) -> Margins:
    r"""Margins of a SISO negative-feedback loop :math:`L(j\omega)` given as a callable.

    ``loop`` maps an array of frequencies to the array of :math:`L(j\omega)`.
    GM is the smallest :math:`1/|L|` over phase crossovers (:math:`\Im L = 0`,
    :math:`\Re L < 0`); PM is the smallest :math:`180° + \angle L` over gain crossovers
    (:math:`|L| = 1`). Crossings are bracketed on a log grid and refined by Brent's method,
    so exact delays (irrational :math:`L`) are handled. ``inf`` when there is no crossing.
    """
    logw = np.linspace(np.log10(w_min), np.log10(w_max), n)
    grid = np.asarray(loop(10.0**logw)).ravel()

    def at(x: float) -> complex:
        return complex(np.asarray(loop(np.array([10.0**x]))).ravel()[0])

    gm, w_pc = np.inf, np.nan
    for x in _crossings(lambda x: at(x).imag, logw, grid.imag):
        value = at(x)
        if value.real < 0 and 1.0 / abs(value) < gm:
            gm, w_pc = 1.0 / abs(value), 10.0**x
    pm, w_gc = np.inf, np.nan
    for x in _crossings(lambda x: abs(at(x)) - 1.0, logw, np.abs(grid) - 1.0):
        phase = float(np.degrees(np.angle(-at(x))))
        if phase < pm:
            pm, w_gc = phase, 10.0**x
    return Margins(gain_margin=gm, phase_margin=pm, w_phase_crossover=w_pc, w_gain_crossover=w_gc)


def loop_at_a_time(open_loop: np.ndarray, channel: int) -> np.ndarray:
    r"""SISO loop seen at ``channel`` when all other loops stay closed.

    For a broken-loop matrix :math:`L` (e.g. :math:`K G` at the plant inputs, negative
    feedback), partitioned into the channel ``j`` and the rest ``o``:

    .. math:: \ell_j = L_{jj} - L_{jo} (I + L_{oo})^{-1} L_{oj}.

    ``open_loop`` has shape ``(len(w), m, m)``; returns shape ``(len(w),)``.
    """
    m = open_loop.shape[-1]
    rest = [k for k in range(m) if k != channel]
    l_jj = open_loop[:, channel, channel]
    if not rest:
        return l_jj
    l_jo = open_loop[:, channel, rest][:, None, :]
    l_oj = open_loop[:, rest, channel][:, :, None]
    l_oo = open_loop[:, rest][:, :, rest]
    inner = np.linalg.solve(np.eye(len(rest)) + l_oo, l_oj)
    return l_jj - (l_jo @ inner)[:, 0, 0]


@dataclass(frozen=True)
class Scenario:
    """Setpoint step at ``t=0``, fault at ``t_fault``, feed step at ``t_disturbance``."""

    setpoint: tuple[float, float] = (1.0, 1.0)
    t_fault: float = 300.0
    disturbance: float = 0.5
    t_disturbance: float = 400.0
    t_end: float = 900.0
    dt: float = 0.25


@dataclass(frozen=True)
class Simulation:
    """Time grid ``t`` (min); outputs ``y`` and commanded inputs ``u``, ``(channels, len(t))``."""

    t: np.ndarray
    y: np.ndarray
    u: np.ndarray


def simulate(
    plant: PlantSS, ctrl: LinearController, fault: Fault, scenario: Scenario = Scenario()
) -> Simulation:
    """Piecewise-LTI simulation of ``scenario``; the fault switches on at ``t_fault``."""
    p = plant.n_outputs
    events = sorted({0.0, scenario.t_fault, scenario.t_disturbance, scenario.t_end})
    events = [t for t in events if t <= scenario.t_end]
    healthy = closed_loop(plant, ctrl)
    faulty = closed_loop(plant, ctrl, fault)
    x = np.zeros(healthy.nstates)
    bias = np.zeros(p)
    ts, ys, us = [], [], []
    for start, stop in itertools.pairwise(events):
        system = faulty if start >= scenario.t_fault else healthy
        if start == scenario.t_fault and fault.kind == "sensor_frozen" and ys:
            bias[fault.channel] = ys[-1][fault.channel, -1]
        d = scenario.disturbance if start >= scenario.t_disturbance else 0.0
        exo = np.concatenate([scenario.setpoint, [d] * plant.Bd.shape[1], bias])
        t = np.arange(start, stop + scenario.dt / 2, scenario.dt)
        res = ct.forced_response(
            system, t, np.repeat(exo[:, None], t.size, axis=1), x, return_x=True
        )
        x = res.states[:, -1]
        out = np.asarray(res.outputs)
        ts.append(t[1:] if ts else t)
        ys.append(out[:p, 1:] if len(ys) else out[:p])
        us.append(out[p:, 1:] if len(us) else out[p:])
    return Simulation(t=np.concatenate(ts), y=np.hstack(ys), u=np.hstack(us))


@dataclass(frozen=True)
class Outcome:
    """Post-fault verdict: poles, whether ``y`` settles, final errors ``r - y`` and input drift."""

    label: str
    max_real_pole: float
    verdict: str
    settled: bool
    final_error: tuple[float, ...]
    max_abs_u: float
    u_drifting: bool


def fault_outcome(
    plant: PlantSS,
    ctrl: LinearController,
    fault: Fault,
    scenario: Scenario = Scenario(),
    pole_tol: float = 1e-7,
    settle_window: float = 50.0,
    settle_tol: float = 1e-3,
    sim: Simulation | None = None,
) -> Outcome:
    """Simulate ``scenario`` and classify the outcome after the fault.

    ``verdict``: ``"stable"`` if every post-fault closed-loop pole has real part below
    ``-pole_tol``, ``"unstable"`` if one is above ``pole_tol``, else ``"marginal"`` (a pole
    at 0: an integrator whose loop the fault cut keeps integrating a constant error).
    ``settled``: every output moved less than ``settle_tol`` over the last ``settle_window``.
    ``sim`` reuses a :func:`simulate` result of the same arguments.
    """
    poles = closed_loop_poles(plant, ctrl, fault)
    worst = float(poles.real.max())
    verdict = "stable" if worst < -pole_tol else ("unstable" if worst > pole_tol else "marginal")
    sim = simulate(plant, ctrl, fault, scenario) if sim is None else sim
    window = sim.t >= sim.t[-1] - settle_window
    y_tail, u_tail = sim.y[:, window], sim.u[:, window]
    settled = bool(np.all(np.ptp(y_tail, axis=1) < settle_tol))
    error = np.asarray(scenario.setpoint) - sim.y[:, -1]
    return Outcome(
        label=fault.label,
        max_real_pole=worst,
        verdict=verdict,
        settled=settled,
        final_error=tuple(float(e) for e in error),
        max_abs_u=float(np.abs(sim.u).max()),
        u_drifting=bool(np.any(np.ptp(u_tail, axis=1) > settle_tol)),
    )
