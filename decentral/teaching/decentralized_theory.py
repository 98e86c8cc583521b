r"""What decides whether decentralized control can work: exact tests beside the PI tutorial.

* :func:`niederlinski_index` and :func:`dic_check`: decentral integral controllability
  (DIC) of a pairing from the steady-state gain :math:`K` alone. A pairing is DIC when
  a decentralized controller with integral action in every loop exists that stays
  stable when each loop is detuned independently (gain :math:`\times\epsilon_i`,
  :math:`\epsilon_i\in[0,1]`) or taken out of service. In the low-gain limit the closed
  loop is :math:`\dot z = -\epsilon\tilde K D z` with :math:`\tilde K` the gain matrix
  with its diagonal made positive, so DIC holds iff every :math:`\tilde K D`,
  :math:`D=\mathrm{diag}(d_i)`, :math:`d_i\in[0,1]`, has its nonzero eigenvalues in the
  open right half plane. Necessary: :math:`\mathrm{NI} = \det K/\prod_i k_{ii} > 0`
  (Niederlinski 1971; Grosdidier, Morari & Holt 1985) and :math:`\lambda_{ii}\ge 0`;
  for 2x2 plants :math:`\lambda_{11}>0` is also sufficient.
* :func:`detuned_pole`: the largest closed-loop real part of the SIMC loops of a
  pairing, every gain scaled by ``factor`` (a non-DIC pairing keeps a right-half-plane
  pole however much it is detuned).
* :func:`disk_margin` and :func:`multiloop_disk_margin`: symmetric disk margins (skew
  0; Seiler, Packard & Gahinet 2020), loop by loop and for all inputs perturbed at once.
  The simultaneous one is :math:`1/\max_\omega\mu_\Delta(S - I/2)` with a diagonal complex
  :math:`\Delta`; :func:`mu_diagonal` computes the D-scaled upper bound
  :math:`\min_D\bar\sigma(DMD^{-1})`, which equals :math:`\mu` for up to three blocks.
* :func:`decentralized_fixed_modes`: Šiljak / Wang--Davison fixed modes by the
  Anderson--Clements rank test, with :data:`FIXED_MODE_EXAMPLE`, a 2-state plant whose
  unstable mode no decentralized static feedback moves.
* :func:`fault_class`: the "marginal" pole verdict split into its two behaviours.
"""

from __future__ import annotations

import itertools
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from scipy.optimize import minimize_scalar

from decentral.teaching import mimo_pi as mp

__all__ = [
    "DIC",
    "FIXED_MODE_EXAMPLE",
    "FixedModeExample",
    "decentralized_fixed_modes",
    "detuned_pole",
    "dic_check",
    "disk_margin",
    "disk_margin_phase",
    "fault_class",
    "mu_diagonal",
    "multiloop_disk_margin",
    "niederlinski_index",
    "paired",
]


def paired(models: Sequence[Sequence[mp.FOPTD]], inputs: Sequence[int]) -> tuple:
    """The plant with its inputs reordered so that output ``i`` is paired with ``inputs[i]``."""
    return tuple(tuple(row[j] for j in inputs) for row in models)


def niederlinski_index(gain: np.ndarray) -> float:
    r""":math:`\mathrm{NI} = \det K / \prod_i k_{ii}` for the diagonal pairing of ``gain``."""
    gain = np.asarray(gain, dtype=float)
    return float(np.linalg.det(gain) / np.prod(np.diag(gain)))


@dataclass(frozen=True)
class DIC:
    """Outcome of :func:`dic_check` for the diagonal pairing."""

    niederlinski: float
    rga_diagonal: tuple[float, ...]
    #: smallest real part of a nonzero eigenvalue of ``K~ D`` over the detuning grid
    worst_real_part: float
    #: the detuning ``(d_1, ..., d_n)`` where it occurs
    worst_detuning: tuple[float, ...]

    @property
    def dic(self) -> bool:
        return self.worst_real_part > 0.0


def dic_check(gain: np.ndarray, n_grid: int = 21) -> DIC:
    r"""Decentral integral controllability of the diagonal pairing of ``gain``.

    Scans :math:`D=\mathrm{diag}(d_i)` on a grid of :math:`[0,1]^n` (every loop detuned or
    switched off independently) and returns the worst real part of the nonzero
    eigenvalues of :math:`\tilde K D`, :math:`\tilde K = K\,\mathrm{diag}(\mathrm{sign}\,k_{ii})`.
    """
    gain = np.asarray(gain, dtype=float)
    k_tilde = gain @ np.diag(np.sign(np.diag(gain)))
    worst, where = np.inf, ()
    levels = np.linspace(0.0, 1.0, n_grid)
    for d in itertools.product(levels, repeat=gain.shape[0]):
        if not any(d):
            continue
        eig = np.linalg.eigvals(k_tilde @ np.diag(d))
        eig = eig[np.abs(eig) > 1e-12]
        if eig.size and eig.real.min() < worst:
            worst, where = float(eig.real.min()), tuple(float(x) for x in d)
    lam = mp.relative_gain_array(gain)
    return DIC(
        niederlinski=niederlinski_index(gain),
        rga_diagonal=tuple(float(x) for x in np.diag(lam)),
        worst_real_part=worst,
        worst_detuning=where,
    )


def detuned_pole(
    models: Sequence[Sequence[mp.FOPTD]],
    factor: float = 1.0,
    disturbance: Sequence[mp.FOPTD] | None = None,
    pade_order: int = 5,
) -> float:
    """Largest closed-loop real part (1/time) of diagonal SIMC PI loops, gains x ``factor``."""
    plant = mp.mimo_state_space(models, disturbance, pade_order)
    gains = [mp.simc_pi(models[i][i]) for i in range(len(models))]
    ctrl = mp.decentralized_pi([mp.PIGains(g.kc * factor, g.ti) for g in gains])
    return float(mp.closed_loop_poles(plant, ctrl).real.max())


def disk_margin(loop_freq: np.ndarray) -> float:
    r"""Symmetric disk margin :math:`\alpha = 1/\max_\omega|S - 1/2|` of a SISO loop response.

    The loop tolerates every gain/phase change :math:`f = (2+\delta)/(2-\delta)`,
    :math:`|\delta|<\alpha`, e.g. a phase change of :math:`\pm 2\arctan(\alpha/2)`.
    """
    s = 1.0 / (1.0 + np.asarray(loop_freq))
    return float(1.0 / np.abs(s - 0.5).max())


def disk_margin_phase(alpha: float) -> float:
    """The phase change (degrees) that a disk margin ``alpha`` guarantees on its own."""
    return float(np.degrees(2.0 * np.arctan(alpha / 2.0)))


def mu_diagonal(m: np.ndarray) -> float:
    r"""Upper bound :math:`\min_{D>0}\bar\sigma(DMD^{-1})` of :math:`\mu` for scalar complex blocks.

    Exact for two (and three) blocks. For two blocks the minimum is over one scale.
    """
    m = np.asarray(m, dtype=complex)
    n = m.shape[0]

    def scaled(logd: np.ndarray) -> float:
        d = np.exp(np.concatenate([logd, [0.0]]))
        return float(np.linalg.norm((d[:, None] * m) / d[None, :], 2))

    if n == 1:
        return float(abs(m[0, 0]))
    if n == 2:
        res = minimize_scalar(lambda x: scaled(np.array([x])), bounds=(-20, 20), method="bounded")
        return min(float(res.fun), scaled(np.zeros(1)))
    from scipy.optimize import minimize

    res = minimize(scaled, np.zeros(n - 1), method="Nelder-Mead")
    return min(float(res.fun), scaled(np.zeros(n - 1)))


def multiloop_disk_margin(open_loop: np.ndarray, w: np.ndarray) -> tuple[float, float]:
    r"""Simultaneous symmetric disk margin at the plant inputs and the frequency that limits it.

    ``open_loop`` is :math:`L(j\omega) = K(j\omega)G(j\omega)`, shape ``(len(w), m, m)``;
    every input may change by its own :math:`f_i=(2+\delta_i)/(2-\delta_i)` at once,
    :math:`|\delta_i|<\alpha`: :math:`\alpha = 1/\max_\omega\mu(S - I/2)`.
    """
    eye = np.eye(open_loop.shape[-1])
    mus = np.array([mu_diagonal(np.linalg.inv(eye + lk) - 0.5 * eye) for lk in open_loop])
    k = int(mus.argmax())
    return float(1.0 / mus[k]), float(np.asarray(w)[k])


def decentralized_fixed_modes(
    a: np.ndarray,
    b_blocks: Sequence[np.ndarray],
    c_blocks: Sequence[np.ndarray],
    tol: float = 1e-9,
) -> list[complex]:
    r"""Eigenvalues of ``a`` that no block-diagonal static output feedback can move.

    Anderson & Clements (1981): :math:`\lambda` is a decentralized fixed mode of
    :math:`(A, [B_1 \dots B_N], [C_1; \dots; C_N])` iff for some split of the channels
    into :math:`I` and its complement :math:`J`,

    .. math:: \mathrm{rank}\begin{bmatrix} A - \lambda I & B_I \\ C_J & 0\end{bmatrix} < n.

    (:math:`I` empty or full: :math:`\lambda` is uncontrollable or unobservable centrally.)
    """
    a = np.asarray(a, dtype=float)
    n, channels = a.shape[0], range(len(b_blocks))
    fixed = []
    for lam in np.linalg.eigvals(a):
        for size in range(len(b_blocks) + 1):
            for group in itertools.combinations(channels, size):
                rest = [k for k in channels if k not in group]
                bi = np.hstack(
                    [np.atleast_2d(b_blocks[k]).reshape(n, -1) for k in group] or [np.zeros((n, 0))]
                )
                cj = np.vstack(
                    [np.atleast_2d(c_blocks[k]).reshape(-1, n) for k in rest] or [np.zeros((0, n))]
                )
                top = np.hstack([a - lam * np.eye(n), bi])
                bottom = np.hstack([cj, np.zeros((cj.shape[0], bi.shape[1]))])
                if np.linalg.matrix_rank(np.vstack([top, bottom]), tol=tol) < n:
                    fixed.append(complex(lam))
                    break
            else:
                continue
            break
    return fixed


@dataclass(frozen=True)
class FixedModeExample:
    r"""Two states, two channels: :math:`\dot x = A x + b_1 u_1 + b_2 u_2`, :math:`y_i = c_i x`."""

    A: np.ndarray
    b: tuple[np.ndarray, np.ndarray]
    c: tuple[np.ndarray, np.ndarray]

    def closed_loop(self, gain: np.ndarray) -> np.ndarray:
        """State matrix under static output feedback :math:`u = K y` (``gain`` 2x2)."""
        bmat, cmat = np.column_stack(self.b), np.vstack(self.c)
        return self.A + bmat @ np.asarray(gain, dtype=float) @ cmat


#: Agent 1 owns the only actuator (``u1`` drives both states) and measures the stable state;
#: agent 2 measures the unstable state but has no actuator (``b2 = 0``). Centrally
#: controllable and observable, so ``u1 = -k y2`` stabilizes it; with a diagonal gain the
#: eigenvalue +1 stays wherever ``k1, k2`` are.
FIXED_MODE_EXAMPLE = FixedModeExample(
    A=np.diag([1.0, -1.0]),
    b=(np.array([1.0, 1.0]), np.zeros(2)),
    c=(np.array([0.0, 1.0]), np.array([1.0, 0.0])),
)


def fault_class(
    outcome: mp.Outcome, sim: mp.Simulation, t_fault: float, bound: float = 10.0
) -> str:
    """Split a pole verdict by what the signals do after the fault.

    ``"marginal"`` (a pole at 0) covers two behaviours: an integrator whose loop the fault
    cut ramps its *input* while every output stays bounded, or a ramp that reaches an
    *output*. Here an output is "diverging" when it leaves ``[-bound, bound]``.
    """
    after = sim.t >= t_fault
    y_peak = float(np.abs(sim.y[:, after]).max())
    if outcome.verdict != "marginal":
        return outcome.verdict
    if y_peak > bound:
        return "marginal: output diverges"
    return "marginal: input ramps, outputs bounded" if outcome.u_drifting else "marginal: bounded"
