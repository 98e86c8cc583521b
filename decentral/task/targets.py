"""The paper's targets (world frame, robot starting at the origin facing +x; z up, the
floor at z = 0, metres)."""

from __future__ import annotations

import warnings

import numpy as np

from decentral.errors import ConfigError, UnknownNameError

#: the named reach targets: label -> world position ``(x, y, z)`` [m]
TARGETS: dict[str, tuple[float, float, float]] = {
    "p1": (0.4, -0.6, 0.5),
    "p2": (0.3, 2.0, 0.7),
    "p3": (-2.0, -1.0, 0.4),
}


def floor_warning(xyz, label: str | None = None) -> bool:
    """Warn (one line) if the target lies below the floor (z < 0); True if it does.

    Such a target is accepted -- the metrics stay defined -- but no end effector reaches
    it: the geometric optimum is at least its depth."""
    z = float(np.asarray(xyz, dtype=float)[2])
    if z < 0:
        name = f"target {label!r}" if label else f"target {np.asarray(xyz).tolist()}"
        warnings.warn(
            f"{name} is below the floor (z = {z:g} m < 0); the end effector cannot reach it",
            UserWarning,
            stacklevel=3,
        )
        return True
    return False


def parse_target(text: str) -> tuple[str, np.ndarray]:
    """``"p1"`` or ``"x,y,z"`` -> ``(label, xyz)``; warns if ``z < 0`` (below the floor).

    Args:
        text: a label of :data:`TARGETS` or three comma-separated numbers [m].

    Returns:
        The label (``text`` itself for numbers) and the position ``(x, y, z)`` [m].

    Raises:
        UnknownNameError: neither a label nor three numbers.
        ConfigError: numbers that do not parse or are not finite.
    """
    text = text.strip()
    if text in TARGETS:
        return text, np.array(TARGETS[text])
    parts = text.split(",")
    if len(parts) == 3:
        try:
            xyz = np.array([float(p) for p in parts])
        except ValueError:
            raise ConfigError(f"target {text!r} is not three numbers x,y,z") from None
        if not np.all(np.isfinite(xyz)):
            raise ConfigError(f"target {text!r} is not finite; give three finite numbers x,y,z")
        floor_warning(xyz, text)
        return text, xyz
    raise UnknownNameError("target", text, [*TARGETS, "x,y,z"])
