"""What a fault leaves reachable: the declaration the geometric optimum reads.

A fault's :meth:`~decentral.faults.conditions.Fault.reach` says which degrees of freedom it takes
away given unlimited time, not how fast the robot gets anywhere. The DOFs are named by
:data:`DOFS`: the base's planar pose ``base_x``, ``base_y``, ``base_yaw`` and the arm joints
``arm_0`` ... ``arm_6`` (0-based like :class:`~decentral.faults.conditions.LockJoint`: ``arm_3``
is ``panda_joint4``).

* ``removed``: DOFs held at their start value all episode. The base is a unicycle, so with
  ``base_yaw`` held it drives along its start heading only (a line); with ``base_x`` and
  ``base_y`` held it turns on the spot; with all three it stands still.
* ``ranges``: arm joints confined to ``[low, high]`` rad (within their limits).

Effects compose with ``|`` (the union of what each removes, the intersection of ranges).
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass
from typing import Any

from decentral.control.agents import AGENT_NAMES
from decentral.errors import ConfigError, UnknownNameError

BASE_DOFS = ("base_x", "base_y", "base_yaw")
ARM_DOFS = tuple(f"arm_{i}" for i in range(7))
#: every degree of freedom a fault can remove
DOFS = BASE_DOFS + ARM_DOFS
_AGENT_DOFS = {"base": BASE_DOFS, "arm": ARM_DOFS}


@dataclass(frozen=True)
class ReachEffect:
    """The DOFs a fault removes and the arm joints it confines (module docstring).

    Build one with :meth:`unchanged`, :meth:`removing`, :meth:`removing_agent` or
    :meth:`confining`, and combine them with ``|``."""

    removed: frozenset[str] = frozenset()
    #: ``(arm DOF, low, high)``, one per confined joint, sorted
    ranges: tuple[tuple[str, float, float], ...] = ()

    def __post_init__(self) -> None:
        if isinstance(self.removed, str):
            raise ConfigError(
                f"ReachEffect removed={self.removed!r}; accepted: a set of names from {DOFS}"
            )
        removed = frozenset(self.removed)
        for name in sorted(removed):
            _check(name, DOFS, "degree of freedom")
        bounds: dict[str, tuple[float, float]] = {}
        for item in self.ranges:
            if len(item) != 3:
                raise ConfigError(f"ReachEffect range {item!r}; accepted: (arm DOF, low, high)")
            name, low, high = item[0], float(item[1]), float(item[2])
            _check(name, ARM_DOFS, "confinable degree of freedom")
            if not (math.isfinite(low) and math.isfinite(high) and low < high):
                raise ConfigError(
                    f"ReachEffect range of {name} [{low}, {high}]; accepted: finite low < high "
                    "(a joint held at one angle is removed)"
                )
            old = bounds.get(name, (-math.inf, math.inf))
            bounds[name] = (max(old[0], low), min(old[1], high))
            if bounds[name][0] >= bounds[name][1]:
                raise ConfigError(f"ReachEffect ranges of {name} do not overlap")
        object.__setattr__(self, "removed", removed)
        object.__setattr__(self, "ranges", tuple((n, *bounds[n]) for n in sorted(bounds)))

    @classmethod
    def unchanged(cls) -> ReachEffect:
        """A fault that only slows or disturbs (a scale > 0, a delay, noise, a push)."""
        return cls()

    @classmethod
    def removing(cls, *dofs: str) -> ReachEffect:
        """``dofs`` (names from :data:`DOFS`) held at their start value."""
        return cls(frozenset(dofs))

    @classmethod
    def removing_agent(cls, agent: str) -> ReachEffect:
        """Every DOF of ``agent`` held (its commands never arrive)."""
        if agent not in _AGENT_DOFS:
            raise UnknownNameError("agent", agent, AGENT_NAMES)
        return cls(frozenset(_AGENT_DOFS[agent]))

    @classmethod
    def confining(cls, dof: str, low: float, high: float) -> ReachEffect:
        """Arm joint ``dof`` (``arm_0`` ... ``arm_6``) confined to ``[low, high]`` rad."""
        return cls(ranges=((dof, low, high),))

    def __or__(self, other: ReachEffect) -> ReachEffect:
        if not isinstance(other, ReachEffect):
            return NotImplemented
        return ReachEffect(self.removed | other.removed, self.ranges + other.ranges)

    @property
    def arm_removed(self) -> tuple[bool, ...]:
        """Per arm joint, whether it is held."""
        return tuple(name in self.removed for name in ARM_DOFS)

    @property
    def base_removed(self) -> frozenset[str]:
        """The held base DOFs, without the ``base_`` prefix (``x``, ``y``, ``yaw``)."""
        return frozenset(name[5:] for name in BASE_DOFS if name in self.removed)


def _check(name: object, accepted: tuple[str, ...], kind: str) -> None:
    if name not in accepted:
        raise UnknownNameError(kind, str(name), accepted)


def combine(effects: Iterable[ReachEffect]) -> ReachEffect:
    """The effect of several faults at once."""
    out = ReachEffect.unchanged()
    for effect in effects:
        out = out | effect
    return out


def of_faults(faults: Iterable[Any]) -> ReachEffect | None:
    """The combined effect of ``faults`` (:class:`~decentral.faults.conditions.Fault` objects):
    each one's ``reach()`` with its ``disabled_agents`` and ``locked_arm_joints``; None if
    one declares nothing."""
    effects = []
    for fault in faults:
        effect = fault.reach()
        if effect is None:
            return None
        if not isinstance(effect, ReachEffect):
            raise ConfigError(
                f"{type(fault).__name__}.reach() returned {type(effect).__name__}; "
                "accepted: a decentral.faults.reachable.ReachEffect, or None (unknown)"
            )
        effects += [effect, *map(ReachEffect.removing_agent, sorted(fault.disabled_agents))]
        effects.append(ReachEffect.removing(*(f"arm_{j}" for j in fault.locked_arm_joints)))
    return combine(effects)


__all__ = ["ARM_DOFS", "BASE_DOFS", "DOFS", "ReachEffect", "combine", "of_faults"]
