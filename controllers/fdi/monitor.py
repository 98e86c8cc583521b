"""Actuator health from observations only: is the commanded motion executed?

Each control step the monitor compares, per degree of freedom (base ``v``, base ``omega``,
arm joints 1-7), how far a healthy actuator would have moved for the command this controller
sent with how far it did, from ``base_vel``, ``arm_qd`` (free of ``sensor_noise``) and
``arm_q`` (noised: 0.01 rad):

* base -- the velocity servos are stiff: a healthy base moves at the command as the limits
  and the actuator lag pass it (:func:`decentral.episode.actuation.actuate` on the healthy model's
  own previous state, not the observed one: a weak base must not pull its own expectation
  down), against ``y = base_vel``;
* arm -- the position servos track a reference ``q*`` integrated from the commands (within
  the joint range), ``kp (q* - q) = kv q' + M q''``; between control steps the fast part has
  settled, so the reference is reconstructed from the measurements as ``q* ~ q + tau q'``
  (``tau = kv/kp = 0.1 s``). A healthy joint's reference moves by the command as the
  limits and the lag pass it: ``x = (clip(q*_prev + qd dt) - q*_prev) / dt`` against
  ``y = (q* - q*_prev) / dt``.
  Reconstructing the reference from the measured state, rather than simulating the servo
  from the commands, keeps the joints' inertial coupling out of the residual: an aggressive
  plan (an RTI MPC's commands flipping sign each step) makes every joint's velocity deviate
  from a per-joint model, not its reference.

Both are smoothed by the same filters -- a two-step mean, then a first-order filter
(``smoothing``) -- then each DOF's **gain** ``g = sum x y / sum x^2`` is estimated with
exponential forgetting (``forget``), only from DOFs asked to move (``sum x^2`` above
``excitation``). A healthy DOF has ``g ~ 1``, a dead one (disabled agent, stuck joint)
``g ~ 0``, a weakened one its scale (``weak_arm``: 0.3). A DOF that responds out of phase
(slowly, or late) has a low ``g`` but moves as much as asked, so a verdict judges
``max(g, a)`` with ``a = rms(y) / rms(x)`` the amplitude ratio (capped at 1): dead or weak
means *moves less*, not *moves differently*. A verdict changes only after ``persistence``
consecutive excited steps agree:

* **dead** -- below ``dead_below``: the planner freezes the DOF (health 0);
* **weak** -- below ``weak_below``: the planner bounds the DOF's actual speed by ``g`` times
  its limit and commands ``planned / g`` (never beyond the limit); health ``g``;
* **late** -- ``g`` healthy, but at a delay of ``late_after`` control steps or more: the
  monitor fits the expectation at each delay up to ``max_delay`` steps and keeps the
  best-correlated one when its correlation exceeds ``late_correlation`` and that of no
  delay by ``late_margin``, so a delayed actuator (``lagging_arm``) is not mistaken for a
  weak one; health 1, the delay reported (:meth:`HealthMonitor.arm_delay`);
* **healthy** -- ``g > healthy_above`` (hysteresis): health 1.

A dead DOF is no longer commanded, so no evidence comes back: the verdict latches for the
episode (the faults here are permanent; recovery would need a probing command).
"""

from __future__ import annotations

import numpy as np

from decentral.episode.actuation import ActuatorState, actuate
from decentral.robot import LIMITS
from decentral.task.reach import CONTROL_DT

#: the monitored degrees of freedom, in the order of ``HealthMonitor.health``
DOFS = ("base_v", "base_omega", *(f"arm{i}" for i in range(1, 8)))
BASE, ARM = slice(0, 2), slice(2, 9)
HEALTHY, WEAK, DEAD, LATE = 0, 1, 2, 3
VERDICTS = ("healthy", "weak", "dead", "late")


class HealthMonitor:
    """Per-DOF gain estimates and dead / weak / healthy verdicts (module docstring)."""

    def __init__(
        self,
        forget: float = 0.95,
        excitation: tuple[float, float, float] = (0.03, 0.05, 0.15),
        smoothing: float = 0.3,
        dead_below: float = 0.15,
        weak_below: float = 0.5,
        healthy_above: float = 0.8,
        persistence: int = 8,
        max_delay: int = 10,
        late_after: int = 3,
        late_correlation: float = 0.6,
        late_margin: float = 0.2,
        tau: float = 0.1,
        control_dt: float = CONTROL_DT,
    ) -> None:
        """``excitation``: the RMS velocity (v [m/s], omega [rad/s], each joint [rad/s]) a
        DOF must have been asked for, over the forgetting window, before its gain counts;
        ``smoothing``: the weight of the new sample in the filter on both signals; ``tau``
        [s]: the arm servos' lag ``kv/kp``; ``persistence``: consecutive excited steps for a
        verdict to change; the other thresholds as in the module docstring."""
        self.forget, self.persistence = forget, persistence
        self.dead_below, self.weak_below, self.healthy_above = (
            dead_below,
            weak_below,
            healthy_above,
        )
        rms = np.array([excitation[0], excitation[1], *([excitation[2]] * 7)])
        self.min_energy = rms**2 / (1 - forget)
        self.tau, self.dt = tau, control_dt
        self.smoothing = smoothing
        self.max_delay, self.late_after = max_delay, late_after
        self.late_correlation, self.late_margin = late_correlation, late_margin
        self.reset()

    def reset(self) -> None:
        n = len(DOFS)
        # one row per candidate delay 0..max_delay (control steps)
        self.sxx, self.sxy = np.zeros((self.max_delay + 1, n)), np.zeros((self.max_delay + 1, n))
        self.syy = np.zeros(n)
        self._history = np.zeros((self.max_delay + 1, n))  # smoothed expected, newest first
        self.delay = np.zeros(n, dtype=int)  # the best-fitting delay [steps]
        self._x, self._y = np.zeros(n), np.zeros(n)  # smoothed expected / observed
        self._last_x, self._last_y = np.zeros(n), np.zeros(n)
        self.gain = np.ones(n)  # the latest estimate (1 until excited)
        self.amplitude = np.ones(n)  # RMS observed / RMS expected
        self.state = np.full(n, HEALTHY)
        self.health = np.ones(n)  # what the planner uses: 1, the weak gain, or 0
        self._votes = np.zeros(n, dtype=int)
        self._candidate = np.full(n, HEALTHY)
        self.changed = False  # whether the last update changed a verdict
        self.steps = 0
        self.first_alarm_step: int | None = None

    @property
    def alarm(self) -> bool:
        return bool(np.any(self.state != HEALTHY))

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
        reference = np.asarray(arm_q, dtype=float) + self.tau * np.asarray(arm_qd, dtype=float)
        if command is None:
            base = np.array(base_vel, dtype=float)
            still = np.zeros(len(reference))
            self._model = ActuatorState(base, still, base, still, reference)
            self._reference = reference
            return False
        command = np.asarray(command, dtype=float)
        # the healthy actuators, their arm reference moved from the reconstructed one
        previous = self._reference
        self._model = actuate(
            LIMITS,
            self._model._replace(arm_reference=previous),
            command[BASE],
            command[ARM],
            None,
            None,
            self.dt,
        )
        base = self._model.base
        # the arm: how far the servo reference should have moved (integrated as the world
        # does, within the joint range) and how far it did
        arm = (self._model.arm_reference - previous) / self.dt
        moved = (reference - previous) / self.dt
        self._reference = reference
        expected = np.concatenate([base, arm])
        observed = np.concatenate([base_vel, moved])
        a = self.smoothing
        # a two-step mean (it cancels a command alternating every step, the chatter a QP
        # may produce), then a first-order filter, the same on both signals
        pair_x, pair_y = 0.5 * (expected + self._last_x), 0.5 * (observed + self._last_y)
        self._last_x, self._last_y = expected, observed
        self._x = (1 - a) * self._x + a * pair_x
        self._y = (1 - a) * self._y + a * pair_y
        self._history = np.vstack([self._x, self._history[:-1]])
        x, y = self._history, self._y  # (delays, DOFs), (DOFs,)
        self.sxx = self.forget * self.sxx + x * x
        self.sxy = self.forget * self.sxy + x * y
        self.syy = self.forget * self.syy + y * y
        # per DOF the delay whose expected velocity best explains the observed one, if it
        # correlates clearly better than none (else none)
        rho = self.sxy / np.sqrt(np.maximum(self.sxx * self.syy, 1e-12))
        best = np.argmax(rho, axis=0)
        columns = np.arange(len(DOFS))
        clear = (rho[best, columns] > self.late_correlation) & (
            rho[best, columns] > rho[0] + self.late_margin
        )
        best = np.where(clear, best, 0)
        sxx, sxy = self.sxx[best, columns], self.sxy[best, columns]
        # evidence only from DOFs asked to move, now (no delay) and at the chosen delay
        excited = (sxx >= self.min_energy) & (self.sxx[0] >= self.min_energy)
        self.gain = np.where(excited, sxy / np.maximum(sxx, 1e-12), self.gain)
        # how much the DOF moved at all, relative to what was asked: a slow or late actuator
        # moves out of phase (low gain) but not less (amplitude ~1); a dead one does not move
        self.amplitude = np.where(
            excited, np.sqrt(self.syy / np.maximum(self.sxx[0], 1e-12)), self.amplitude
        )
        self.delay = np.where(excited, best, self.delay)
        for i in np.flatnonzero(excited & (self.state != DEAD)):
            self._vote(i, max(self.gain[i], min(self.amplitude[i], 1.0)), self.delay[i])
        weak = self.state == WEAK
        self.health = np.where(self.state == DEAD, 0.0, 1.0)
        self.health[weak] = np.clip(self.gain[weak], self.dead_below, 1.0)
        if self.alarm and self.first_alarm_step is None:
            self.first_alarm_step = self.steps
        return self.changed

    def _vote(self, i: int, gain: float, delay: int) -> None:
        if gain < self.dead_below:
            verdict = DEAD
        elif gain < self.weak_below:
            verdict = WEAK
        elif gain > self.healthy_above or self.state[i] in (HEALTHY, LATE):
            verdict = LATE if delay >= self.late_after else HEALTHY
        else:
            verdict = self.state[i]  # between the thresholds: no evidence either way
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
