"""Fragility curves: how a controller's gap to the optimum grows with a fault's severity.

A results folder that holds one family of a fault at several severities
(``lagging_arm(0.1)``, ``lagging_arm(0.5)``, ...; :data:`decentral.faults.conditions.FAMILIES`,
the bare name counting at its default) gets one figure per family,
``figures/fragility-<family>.png``: per controller (runs pooled), the mean final
``gap_to_optimum`` over its episodes against the severity, with bars of one standard error.
Episodes whose optimum is unknown are left out (and counted in the caption); conditions that
differ in anything but the severity (another onset, another companion fault) are separate
families.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from decentral.analysis.plots import save_figure
from decentral.control.specs import split_run
from decentral.faults.conditions import FAMILIES
from decentral.faults.syntax import severity


@dataclass
class FragilityFamily:
    """The rows of one family: per controller, per severity, the final gaps [m]."""

    family: str
    parameter: str
    gaps: dict[str, dict[float, list[float]]] = field(default_factory=dict)
    unknown: int = 0

    @property
    def severities(self) -> list[float]:
        return sorted({s for by in self.gaps.values() for s in by})


def families(rows: Sequence[dict[str, Any]]) -> dict[str, FragilityFamily]:
    """The families with at least two severities among ``rows`` (failed episodes count with
    their gap, as in the summary)."""
    found: dict[str, FragilityFamily] = {}
    for row in rows:
        parsed = severity(row.get("condition", ""), FAMILIES)
        if parsed is None:
            continue
        key, parameter, value = parsed
        fam = found.setdefault(key, FragilityFamily(key, parameter))
        gap = (row.get("metrics") or {}).get("gap_to_optimum")
        if gap is None or not math.isfinite(float(gap)):
            fam.unknown += 1
            continue
        controller = split_run(row["controller"])[0]
        fam.gaps.setdefault(controller, {}).setdefault(value, []).append(float(gap))
    return {k: f for k, f in sorted(found.items()) if len(f.severities) >= 2}


def _file_name(family: str) -> str:
    slug = "".join(c if c.isalnum() or c in "-_." else "-" for c in family.replace("(·)", ""))
    return f"fragility-{slug.strip('-')}.png"


def plot_family(fam: FragilityFamily, path: Path) -> Path:
    """One curve per controller: mean final gap [m] against the severity."""
    fig, ax = plt.subplots(figsize=(5.6, 3.6), dpi=110)
    for controller in sorted(fam.gaps):
        by = fam.gaps[controller]
        xs = sorted(by)
        means = [float(np.mean(by[x])) for x in xs]
        errors = [float(np.std(by[x], ddof=1) / math.sqrt(len(by[x]))) if len(by[x]) > 1
                  else 0.0 for x in xs]  # fmt: skip
        ax.errorbar(xs, means, yerr=errors, marker="o", ms=4, capsize=3, lw=1.4,
                    label=f"{controller} (n={sum(map(len, by.values()))})")  # fmt: skip
    ax.set_xlabel(fam.parameter)
    ax.set_ylabel("final gap to the optimum [m]")
    ax.set_title(f"fragility: {fam.family}", fontsize=10)
    ax.set_ylim(bottom=0.0)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7)
    return save_figure(fig, path)


def fragility_section(rows: Sequence[dict[str, Any]], folder: Path) -> tuple[list[str], dict]:
    """The markdown of the section below its heading (empty without a family) and the
    figures by name."""
    found = families(rows)
    if not found:
        return [], {}
    md = [
        "Per family of one fault at several severities: per controller, the mean final gap "
        "to the geometric optimum over its episodes, bars of one standard error.",
        "",
    ]
    paths = {}
    for key, fam in found.items():
        name = _file_name(key)
        paths[f"fragility_{key}"] = plot_family(fam, folder / "figures" / name)
        note = f" ({fam.unknown} episodes with an unknown optimum left out)" if fam.unknown else ""
        md += [f"![fragility {key}](figures/{name})", "", f"{key}: {fam.parameter}{note}.", ""]
    return md, paths


__all__ = ["FragilityFamily", "families", "fragility_section", "plot_family"]
