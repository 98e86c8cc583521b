"""Distance-to-target plots (matplotlib, headless)."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np


def plot_distance(
    series: Sequence[tuple[str, np.ndarray, np.ndarray]],
    path: str | Path,
    title: str = "",
    optimum: float | None = None,
) -> Path:
    """Plot ``(label, time, distance)`` curves; dashed line at the geometric optimum."""
    fig, ax = plt.subplots(figsize=(6, 3.5), dpi=120)
    for label, time, distance in series:
        ax.plot(time, distance, label=label)
    if optimum is not None and np.isfinite(optimum):  # NaN: unknown, nothing to draw
        ax.axhline(optimum, ls="--", c="k", lw=0.8, label="geometric optimum")
    ax.set_xlabel("time [s]")
    ax.set_ylabel("distance to target [m]")
    ax.set_title(title)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    return save_figure(fig, path)


def save_figure(fig: plt.Figure, path: str | Path) -> Path:
    """Lay ``fig`` out, write it to ``path`` (making its folder) and close it; the path."""
    fig.tight_layout()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path)
    plt.close(fig)
    return path
