"""Faults in time and the parameterised faults the fault zoo adds.

* :class:`Windowed` -- any fault acting only inside a window ``[start, end)`` of the
  episode [s]: an onset (``end`` infinite) or an intermittent fault. Written in a condition
  name as ``disabled_base@5`` or ``disabled_base@1-4`` (:mod:`decentral.faults.syntax`).
* :class:`BaseDrift` -- a constant velocity added to the base's commands.
* :class:`SensorBias` -- a constant offset on what the controllers measure.

A windowed fault declares the geometry of its fault while it acts (:meth:`Windowed.reach`);
the runner takes the optimum from the state at its onset, or the healthy optimum when the
window closes before the episode ends (:func:`decentral.task.optimum.episode_optimum`).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from decentral.errors import ConfigError
from decentral.faults.base import CommandFilter, Fault
from decentral.faults.reachable import ReachEffect, of_faults

#: the tolerance [s] of a window's edges, so that ``@0.15`` starts at the step at 0.15 s
#: whatever the rounding of ``k * control_dt``
EDGE_TOL = 1e-9


@dataclass(frozen=True)
class Windowed(Fault):
    """``fault`` acting only for ``start <= t < end`` [s] of the episode.

    Outside the window the commands pass untouched, the signals are true and no force acts.
    A dropped agent or a locked joint is dropped or locked only inside it (a joint locks at
    its angle at ``start``). A fault with memory (a delay) is fed every step, so inside the
    window it delivers what it would have; only its output is used there. A fault that moves
    the start (:class:`~decentral.faults.conditions.PerturbArmStart`) cannot have an onset.
    """

    fault: Fault
    start: float = 0.0
    end: float = math.inf

    def __post_init__(self) -> None:
        if not isinstance(self.fault, Fault) or isinstance(self.fault, Windowed):
            raise ConfigError(
                f"Windowed takes one fault that is not windowed, got {type(self.fault).__name__}"
            )
        if type(self.fault).initial_state is not Fault.initial_state:
            raise ConfigError(
                f"{type(self.fault).__name__} moves the start and cannot have an onset; "
                "accepted: a fault on commands, signals, forces, agents or joints"
            )
        start, end = float(self.start), float(self.end)
        if not (math.isfinite(start) and start >= 0.0 and end > start) or math.isnan(end):
            raise ConfigError(
                f"fault window [{self.start}, {self.end}) s; accepted: 0 <= start < end "
                "(end may be infinite)"
            )
        object.__setattr__(self, "start", start)
        object.__setattr__(self, "end", end)

    def active(self, time: float) -> bool:
        """Whether the fault acts at ``time`` [s]."""
        return self.start - EDGE_TOL <= time < self.end - EDGE_TOL

    def lasts(self, duration: float) -> bool:
        """Whether the fault still acts when an episode of ``duration`` [s] ends."""
        return self.end >= duration - EDGE_TOL

    # what the world runs: the inner fault's hooks, gated by the window
    @property
    def filters_commands(self) -> bool:
        return True  # also gates dropped agents and locked joints (the world's masks)

    @property
    def corrupts_signals(self) -> bool:
        return self.fault.corrupts_signals

    @property
    def pushes(self) -> bool:
        return self.fault.pushes

    @property
    def body(self) -> str:  # type: ignore[override]
        return self.fault.body

    @property
    def masks(self) -> bool:
        """Whether the inner fault drops an agent or locks a joint (the world gates them)."""
        return bool(self.fault.disabled_agents or self.fault.locked_arm_joints)

    def command_filter(self, control_dt: float) -> CommandFilter:
        inner = self.fault.command_filter(control_dt) if self.fault.filters_commands else None

        def gated(commands: Mapping[str, np.ndarray], time: float) -> Mapping[str, np.ndarray]:
            if inner is None:
                return commands
            out = inner(commands, time)
            return out if self.active(time) else commands

        return gated

    def observe_at(self, signals, rng, time) -> None:
        if self.active(time):
            self.fault.observe_at(signals, rng, time)

    def external_force(self, time: float) -> np.ndarray | None:
        return self.fault.external_force(time) if self.active(time) else None

    def reach(self) -> ReachEffect | None:
        """The inner fault's effect (with its dropped agents and locked joints) while it acts."""
        return of_faults([self.fault])


@dataclass(frozen=True)
class BaseDrift(Fault):
    """A drift on the base's inputs: ``forward`` [m/s] and ``yaw_rate`` [rad/s] are added to
    every base command (before the limits). Feedback can cancel it, so what is reachable is
    unchanged; a dropped base drops the drift too."""

    forward: float = 0.05
    yaw_rate: float = 0.0

    def __post_init__(self) -> None:
        if not (abs(self.forward) <= 1.0 and abs(self.yaw_rate) <= 1.0):
            raise ConfigError(
                f"BaseDrift ({self.forward}, {self.yaw_rate}); accepted: |forward| <= 1 m/s, "
                "|yaw_rate| <= 1 rad/s"
            )

    def filter_commands(self, commands, time):
        base = np.asarray(commands.get("base", np.zeros(2)), dtype=float)
        return {**commands, "base": base + np.array([self.forward, self.yaw_rate])}

    def reach(self) -> ReachEffect:
        return ReachEffect.unchanged()


@dataclass(frozen=True)
class SensorBias(Fault):
    """A constant ``bias`` added to every component of the named signals the controllers
    see (default: the end-effector position, so the hand reads ``bias`` m off on each axis);
    the metrics see the truth. The robot reaches as far: the optimum is unchanged."""

    bias: float = 0.02
    signals: tuple[str, ...] = ("ee_pos",)

    def __post_init__(self) -> None:
        if not abs(self.bias) <= 1.0:
            raise ConfigError(f"SensorBias bias {self.bias}; accepted: |bias| <= 1")

    def observe(self, signals: dict[str, np.ndarray], rng: np.random.Generator) -> None:
        for name in self.signals:
            signals[name] = signals[name] + self.bias

    def reach(self) -> ReachEffect:
        return ReachEffect.unchanged()


def windows(faults: tuple[Fault, ...]) -> tuple[Windowed, ...]:
    """The windowed faults among ``faults``."""
    return tuple(f for f in faults if isinstance(f, Windowed))


def check_windows(condition, duration: float) -> None:
    """A one-line error if a fault of ``condition`` starts at or after the end of an
    episode of ``duration`` [s] (it would never act)."""
    for fault in windows(condition.faults):
        if fault.start >= duration - EDGE_TOL:
            raise ConfigError(
                f"condition {condition.name!r}: {type(fault.fault).__name__} starts at "
                f"{fault.start:g} s, when the {duration:g} s episode is over; accepted: an "
                f"onset before {duration:g} s"
            )


__all__ = ["EDGE_TOL", "BaseDrift", "SensorBias", "Windowed", "check_windows", "windows"]
