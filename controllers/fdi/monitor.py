"""Actuator health from observations only: is the commanded motion executed?

Each control step the monitor compares, per degree of freedom (base ``v``, base ``omega``,
arm joints 1-7), how far a healthy actuator would have moved for the command this controller
sent (``x``) with how far it did (``y``), by a **nominal** model of the robot
(:class:`~.nominal.NominalModel`: the published limits and estimated actuator dynamics, not
the simulator's):

* base -- ``x``: the command through the limits and a nominal first-order lag, run on the
  model's own previous state (a weak base must not pull its own expectation down);
  ``y = base_vel``;
* arm -- the position servos track a reference ``q*`` integrated from the commands; it is
  reconstructed from the measurements, ``q* ~ q + (d/k) q'``, and a healthy joint's
  reference moves by the limited command within the joint range:
  ``x = (clip(q*_prev + qd dt) - q*_prev) / dt`` against ``y = (q* - q*_prev) / dt``.
  Reconstructing the reference from the measured state, rather than simulating the servo
  from the commands, keeps the joints' inertial coupling out of the residual.

Both are smoothed by the same filters -- a two-step mean (it cancels a command alternating
every step), then a first-order filter (``smoothing``). Then, per DOF and per candidate
delay ``d = 0 .. max_delay`` control steps (``x`` delayed by ``d`` against ``y``), sums with
exponential forgetting (``forget``) give, **about their means**, the excitation
``C_xx = sum (x - x_bar)^2``, the gain ``g = C_xy / C_xx``, the amplitude ratio
``a = sqrt(C_yy / C_xx)`` and the correlation. Removing the means makes a constant offset
on an input (a drift, a bias) no evidence: a base that drifts by 0.05 m/s and is commanded
-0.05 m/s to hold still has moved as asked, not failed to. A DOF's **score** at a delay is
``max(g, min(a, 1))``: dead or weak means *moves less*, not *moves differently* (slowly, or
late, it has a low ``g`` but ``a ~ 1``). Evidence counts only from a DOF asked to move
(``C_xx`` above ``excitation``). A steady command is no evidence about the means, yet a
plan stalled on a dead DOF commands one: so the same score is also read about zero, from
the part of the command beyond what a bias could offset (``bias_allowance``, 10 % of the
DOF's velocity limit), and the healthier of the two readings counts. A verdict changes
after ``persistence`` consecutive excited steps agree:

* **dead** -- the score is below ``dead_below`` at every excited delay, after the DOF was
  asked to move for longer than ``max_delay``: no delay up to it explains any motion. A
  dead verdict thus waits for the longest delay the monitor tolerates (1.25 s: an arm late
  by up to 1 s is late, not dead). The planner freezes the DOF (health 0);
* **weak** -- asked as long, the score at the best-correlated delay is below
  ``weak_below`` and the motion is the command scaled (correlation above
  ``weak_correlation``; a turn that saturates on the wheeled world's ground, about 0.75,
  is not): the planner bounds the DOF's actual speed by ``g`` times its limit and commands
  ``planned / g`` (never beyond the limit); health ``g``;
* **late** -- the score about the means above ``healthy_above`` at a best-correlated
  delay of ``late_after`` steps or more (the delay kept when its correlation exceeds
  ``late_correlation`` and that of no delay by ``late_margin``); health 1, the delay
  reported (:meth:`HealthMonitor.arm_delay`). Only an arm joint is called late by default
  (``base_late_after=None``): a healthy skid-steering base trails the nominal first-order
  lag by 4-6 control steps while it turns (the wheeled world under ``nominal`` and
  ``random_start``, tuning-set measurements), the monitor cannot tell that from a late
  base, and nothing acts on a late base. A base fault is still judged at its best-fitting
  delay: dead, weak or healthy;
* **healthy** -- the score at the best delay above ``healthy_above`` (hysteresis).

No verdict latches. A dead DOF is no longer planned with, so the controller **probes** it:
it adds :meth:`HealthMonitor.probe`, a small zero-mean sine (``probe_amplitude`` times the
excitation threshold, period ``probe_period``), to the DOF's command. A DOF that really is
dead does not move and stays dead; one that recovered moves with the probe, its score rises
above ``healthy_above`` and it is healthy again (an intermittent ``disabled_base@1-4``).
"""

from __future__ import annotations

import math

import numpy as np

from decentral.controllers.fdi.nominal import NominalModel
from decentral.task.reach import CONTROL_DT

#: the monitored degrees of freedom, in the order of ``HealthMonitor.health``
DOFS = ("base_v", "base_omega", *(f"arm{i}" for i in range(1, 8)))
BASE, ARM = slice(0, 2), slice(2, 9)
HEALTHY, WEAK, DEAD, LATE = 0, 1, 2, 3
VERDICTS = ("healthy", "weak", "dead", "late")


class HealthMonitor:
    """Per-DOF gain estimates and dead / weak / late / healthy verdicts (module docstring)."""

    def __init__(
        self,
        forget: float = 0.95,
        excitation: tuple[float, float, float] = (0.03, 0.05, 0.15),
        smoothing: float = 0.3,
        dead_below: float = 0.15,
        weak_below: float = 0.5,
        healthy_above: float = 0.8,
        persistence: int = 8,
        max_delay: int = 25,
        late_after: int = 3,
        base_late_after: int | None = None,
        late_correlation: float = 0.6,
        late_margin: float = 0.2,
        weak_correlation: float = 0.9,
        bias_allowance: float = 0.1,
        probe_amplitude: float = 2.5,
        probe_period: float = 1.0,
        model: NominalModel | None = None,
        control_dt: float = CONTROL_DT,
    ) -> None:
        """``excitation``: the RMS velocity (v [m/s], omega [rad/s], each joint [rad/s]) about
        its mean a DOF must have been asked for, over the forgetting window, before its gain
        counts; ``smoothing``: the weight of the new sample in the filter on both signals;
        ``max_delay`` [control steps]: the longest command delay told from a dead DOF;
        ``persistence``: consecutive excited steps for a verdict to change;
        ``probe_amplitude``: a dead DOF's probe, in multiples of its ``excitation``;
        ``probe_period`` [s]; ``base_late_after``: the base's ``late_after`` (None: never late);
        ``bias_allowance``: the largest input offset taken for a
        bias, not a failure, as a fraction of each DOF's velocity limit; ``model``: the
        healthy robot (None: the nominal one); the other thresholds as in the module
        docstring."""
        self.forget, self.persistence = forget, persistence
        self.dead_below, self.weak_below, self.healthy_above = (
            dead_below,
            weak_below,
            healthy_above,
        )
        rms = np.array([excitation[0], excitation[1], *([excitation[2]] * 7)])
        self.min_energy = rms**2 / (1 - forget)
        self.probe_amplitude, self.probe_period = probe_amplitude * rms, probe_period
        self.model = model or NominalModel()
        self.dt = control_dt
        self.smoothing = smoothing
        self.max_delay, self.late_after = max_delay, late_after
        base_late = max_delay + 1 if base_late_after is None else base_late_after
        self._late_after = np.array([base_late] * 2 + [late_after] * 7)
        self.late_correlation, self.late_margin = late_correlation, late_margin
        self.weak_correlation = weak_correlation
        limit = np.concatenate([self.model.limits.base_velocity, self.model.limits.arm_velocity])
        self.allowance = bias_allowance * limit
        self.reset()

    def reset(self) -> None:
        n, rows = len(DOFS), self.max_delay + 1
        # forgetting sums, one row per candidate delay 0..max_delay (control steps)
        self.s0 = np.zeros(n)  # the forgetting weights' sum, per DOF (each restarts)
        self.sx, self.sxx, self.sxy = np.zeros((rows, n)), np.zeros((rows, n)), np.zeros((rows, n))
        self.sy, self.syy = np.zeros(n), np.zeros(n)
        self.bxx, self.bxy = np.zeros((rows, n)), np.zeros((rows, n))
        self._history = np.zeros((rows, n))  # smoothed expected, newest first
        self.delay = np.zeros(n, dtype=int)  # the best-fitting delay [steps]
        self._x, self._y = np.zeros(n), np.zeros(n)  # smoothed expected / observed
        self._last_x, self._last_y = np.zeros(n), np.zeros(n)
        self.gain = np.ones(n)  # the latest estimate at the best delay (1 until excited)
        self.amplitude = np.ones(n)  # RMS observed / RMS expected, about their means
        self.state = np.full(n, HEALTHY)
        self.health = np.ones(n)  # what the planner uses: 1, the weak gain, or 0
        self._votes = np.zeros(n, dtype=int)
        self._asked = np.zeros(n, dtype=int)  # excited steps (since the last dead verdict)
        self._candidate = np.full(n, HEALTHY)
        self.changed = False  # whether the last update changed a verdict
        self.steps = 0
        self.first_alarm_step: int | None = None

    @property
    def alarm(self) -> bool:
        return bool(np.any(self.state != HEALTHY))

    def probe(self) -> np.ndarray:
        """The probe to add to each DOF's command this step (0 unless it is dead)."""
        phase = 2 * math.pi * self.steps * self.dt / self.probe_period
        return np.where(self.state == DEAD, self.probe_amplitude * math.sin(phase), 0.0)

    def update(
        self,
        command: np.ndarray | None,
        base_vel: np.ndarray,
        arm_q: np.ndarray,
        arm_qd: np.ndarray,
    ) -> bool:
        """One step: ``command`` (9: v, omega, 7 joint velocities) is what this controller
        sent at the previous step (None on the first), the velocities are observed after it
        acted. Returns whether a verdict changed (the planner must re-plan)."""
        self.changed = False
        self.steps += 1
        reference = self.model.arm_reference(arm_q, arm_qd)
        base_vel = np.asarray(base_vel, dtype=float)
        if command is None:  # the model starts from what is observed
            self._base = (base_vel.copy(), base_vel.copy())
            self._arm_limited = np.zeros(len(reference))
            self._reference = reference
            return False
        command = np.asarray(command, dtype=float)
        self._base = self.model.base_step(command[BASE], *self._base, self.dt)
        previous = self._reference
        self._arm_limited, expected_reference = self.model.arm_step(
            command[ARM], self._arm_limited, previous, self.dt
        )
        # how far the arm's servo references should have moved, and how far they did
        expected = np.concatenate([self._base[1], (expected_reference - previous) / self.dt])
        observed = np.concatenate([base_vel, (reference - previous) / self.dt])
        self._reference = reference
        self._accumulate(expected, observed)
        dead = self.state == DEAD
        self._judge()
        for i in np.flatnonzero((self.state == DEAD) & ~dead):
            self._restart(i, observed[i])
        if self.alarm and self.first_alarm_step is None:
            self.first_alarm_step = self.steps
        return self.changed

    def _accumulate(self, expected: np.ndarray, observed: np.ndarray) -> None:
        a, lam = self.smoothing, self.forget
        pair_x, pair_y = 0.5 * (expected + self._last_x), 0.5 * (observed + self._last_y)
        self._last_x, self._last_y = expected, observed
        self._x = (1 - a) * self._x + a * pair_x
        self._y = (1 - a) * self._y + a * pair_y
        self._history = np.vstack([self._x, self._history[:-1]])
        x, y = self._history, self._y  # (delays, DOFs), (DOFs,)
        self.s0 = lam * self.s0 + 1.0
        self.sx = lam * self.sx + x
        self.sxx = lam * self.sxx + x * x
        self.sxy = lam * self.sxy + x * y
        self.sy = lam * self.sy + y
        self.syy = lam * self.syy + y * y
        # the command beyond what an input bias could offset, about zero
        beyond = np.sign(x) * np.maximum(np.abs(x) - self.allowance, 0.0)
        self.bxx = lam * self.bxx + beyond * beyond
        self.bxy = lam * self.bxy + beyond * y

    def _judge(self) -> None:
        # about the (forgetting-weighted) means: a constant offset is no evidence
        s0 = np.maximum(self.s0, 1e-12)
        cxx = np.maximum(self.sxx - self.sx**2 / s0, 0.0)
        cxy = self.sxy - self.sx * self.sy / s0
        cyy = np.maximum(self.syy - self.sy**2 / s0, 0.0)
        centred = cxx >= self.min_energy  # (delays, DOFs)
        safe = np.maximum(cxx, 1e-12)
        gain = cxy / safe
        amplitude = np.minimum(np.sqrt(cyy / safe), 1.0)
        shape = np.where(centred, np.maximum(gain, amplitude), 0.0)  # the only one that times
        # a steady command beyond any bias (a stalled plan on a dead DOF) is evidence too:
        # its gain (a slow DOF reaches a steady command). The healthier of the two readings
        # counts, but only by their gains: an amplitude (an energy ratio) remembers a DOF
        # that moved once for seconds after it stopped
        beyond = self.bxx >= self.min_energy
        steady = self.bxy / np.maximum(self.bxx, 1e-12)
        score = np.where(beyond, np.maximum(np.where(centred, gain, 0.0), steady), shape)
        excited = centred | beyond
        # per DOF the delay whose expected motion best explains the observed one, if it
        # correlates clearly better than none (else none)
        rho = np.where(centred, cxy / np.sqrt(np.maximum(cxx * cyy, 1e-12)), -np.inf)
        best = np.argmax(rho, axis=0)
        columns = np.arange(len(DOFS))
        clear = (
            centred[0]  # a delay is told only against no delay
            & (rho[best, columns] > self.late_correlation)
            & (rho[best, columns] > rho[0] + self.late_margin)
        )
        best = np.where(clear, best, 0)
        now = excited.any(axis=0)  # asked to move, now or up to max_delay ago
        fitted = centred[best, columns]
        self.gain = np.where(fitted, gain[best, columns], self.gain)
        self.amplitude = np.where(centred[0], np.sqrt(cyy / safe[0]), self.amplitude)
        self.delay = np.where(centred[0], best, self.delay)
        # asked to move for as long as the longest delay: a late DOF would have moved
        self._asked += now
        complete = self._asked > self.max_delay
        anywhere = score.max(axis=0)
        at_best = score[best, columns]
        # a weak DOF moves as asked, only less: its motion is the command scaled (a
        # saturating turn, or a window that mixes a fault's end with the recovery, is not)
        fits = fitted & (rho[best, columns] > self.weak_correlation)
        late = (best >= self._late_after) & (shape[best, columns] > self.healthy_above)
        for i in np.flatnonzero(now):
            self._vote(i, complete[i], anywhere[i], at_best[i], fits[i], late[i])
        weak = self.state == WEAK
        self.health = np.where(self.state == DEAD, 0.0, 1.0)
        self.health[weak] = np.clip(self.gain[weak], self.dead_below, 1.0)

    def _restart(self, i: int, observed: float) -> None:
        """Forget DOF ``i``'s evidence once it is declared dead: from now on it is commanded
        only its probe, and what it was commanded before would swamp the probe's evidence
        for seconds. The model's expectation restarts from what is observed."""
        for sums in (self.sx, self.sxx, self.sxy, self.bxx, self.bxy, self._history):
            sums[:, i] = 0.0
        for sums in (self.s0, self.sy, self.syy, self._x, self._y, self._last_x, self._last_y):
            sums[i] = 0.0
        self._asked[i] = 0
        if i < 2:
            limited, output = (a.copy() for a in self._base)
            limited[i] = output[i] = observed
            self._base = (limited, output)
        else:
            self._arm_limited[i - 2] = 0.0

    def _vote(
        self, i: int, complete: bool, anywhere: float, at_best: float, fits: bool, late: bool
    ) -> None:
        if complete and anywhere < self.dead_below:
            verdict = DEAD
        elif complete and fits and at_best < self.weak_below:
            verdict = WEAK
        elif late:
            verdict = LATE
        elif at_best > self.healthy_above or (self.state[i] == LATE and at_best >= self.weak_below):
            verdict = HEALTHY
        else:
            verdict = self.state[i]  # between the thresholds, or too little evidence
        if verdict == self.state[i]:
            self._votes[i] = 0
            return
        if verdict != self._candidate[i]:
            self._candidate[i], self._votes[i] = verdict, 0
        self._votes[i] += 1
        if self._votes[i] >= self.persistence:
            self.state[i], self._votes[i] = verdict, 0
            self.changed = True

    def arm_delay(self) -> int:
        """The arm's command delay [control steps]: the median over its late joints, else 0."""
        late = self.state[ARM] == LATE
        return int(np.median(self.delay[ARM][late])) if late.any() else 0

    def status(self) -> dict[str, float]:
        """Per step: ``fdi_alarm`` (1 while any DOF is not healthy), ``fdi_first_alarm``
        (1 on the step the first alarm is raised, so its episode sum counts episodes with an
        alarm and the step gives the detection delay), ``fdi_changes`` (verdicts changed this
        step), ``fdi_arm_delay`` [s] (the arm's estimated command delay, 0 unless late) and
        per DOF ``fdi_health_<dof>`` (1 healthy, the gain if weak, 0 dead)."""
        out = {
            "fdi_alarm": float(self.alarm),
            "fdi_first_alarm": float(self.first_alarm_step == self.steps),
            "fdi_changes": float(self.changed),
            "fdi_arm_delay": self.arm_delay() * self.dt,
        }
        health = zip(DOFS, self.health, strict=True)
        out.update({f"fdi_health_{name}": float(h) for name, h in health})
        return out
