"""The paper's targets (world frame, robot starting at the origin facing +x)."""

from __future__ import annotations

import numpy as np

from decentral.errors import ConfigError, UnknownNameError

TARGETS: dict[str, tuple[float, float, float]] = {
    "p1": (0.4, -0.6, 0.5),
    "p2": (0.3, 2.0, 0.7),
    "p3": (-2.0, -1.0, 0.4),
}


def parse_target(text: str) -> tuple[str, np.ndarray]:
    """``"p1"`` or ``"x,y,z"`` -> ``(label, xyz)``."""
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
        return text, xyz
    raise UnknownNameError("target", text, [*TARGETS, "x,y,z"])
