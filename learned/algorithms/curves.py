"""Learning curves across seeds: per method, the IQM over its shipped seeds at every step,
with a stratified-bootstrap 95 % interval (:func:`decentral.analysis.statistics.curve_band`)."""

from __future__ import annotations

import csv
import math
from pathlib import Path

import numpy as np

from decentral.analysis.statistics import curve_band
from decentral.learned.policy.checkpoint import shipped_dir, shipped_seeds
from decentral.task.reach import SUCCESS_TOL


def read_curve(path: str | Path) -> dict[str, np.ndarray]:
    """A learning-curve CSV as columns (an empty cell is NaN)."""
    with open(path, newline="") as fh:
        rows = list(csv.DictReader(fh))
    return {
        key: np.array([float(r[key]) if r[key] not in ("", None) else math.nan for r in rows])
        for key in (rows[0] if rows else {})
    }


def seed_curves(algo: str, family: str | None = None) -> list[dict[str, np.ndarray]]:
    """The curve of every shipped seed of ``algo``, in seed order."""
    folder = shipped_dir(algo, family)
    return [read_curve(folder / f"seed{s}_curve.csv") for s in shipped_seeds(algo, family)]


def _aligned(curves: list[dict[str, np.ndarray]], column: str) -> tuple[np.ndarray, np.ndarray]:
    """Steps where every seed has ``column``, and the seeds' values there (runs x steps)."""
    common = set.intersection(*(set(c["step"][np.isfinite(c[column])].tolist()) for c in curves))
    steps = np.array(sorted(common))
    values = [[c[column][np.nonzero(c["step"] == s)[0][0]] for s in steps] for c in curves]
    return steps, np.array(values, dtype=float)


def plot_seed_curves(algo: str, path: str | Path, family: str | None = None) -> Path | None:
    """Two panels: the batched model's median final distance at every update, and the
    MuJoCo median final distance at every evaluation; IQM over seeds with its interval,
    each seed thin. None if no seed is shipped."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    curves = seed_curves(algo, family)
    if not curves:
        return None
    fig, axes = plt.subplots(1, 2, figsize=(9, 3.2), dpi=90)
    panels = (
        ("final_distance_median", "batched model, sampled actions"),
        ("mujoco_median_final_distance", "MuJoCo evaluation (nominal)"),
    )
    for ax, (column, title) in zip(axes, panels, strict=True):
        steps, values = _aligned(curves, column)
        if len(steps) == 0:
            continue
        for run in values:
            ax.plot(steps / 1e6, run, color="grey", lw=0.5, alpha=0.6)
        mid, low, high = curve_band(list(values))
        ax.plot(steps / 1e6, mid, color="C0", lw=1.6, label=f"IQM over {len(curves)} seeds")
        ax.fill_between(steps / 1e6, low, high, color="C0", alpha=0.25, label="95 % interval")
        ax.axhline(SUCCESS_TOL, color="k", ls="--", lw=0.8, label="success (3 cm)")
        ax.set_yscale("log")
        ax.set_xlabel("environment steps [M]")
        ax.set_ylabel("median final distance [m]")
        ax.set_title(title, fontsize=9)
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=7)
    fig.suptitle(f"{algo}{' (' + family + ')' if family else ''}: learning curves across seeds")
    fig.tight_layout()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path)
    plt.close(fig)
    return path
