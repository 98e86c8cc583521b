"""``decentral grade MODULE:CLASS``: the tutorials' assignment, graded on hidden conditions.

A plug-in command through the ``decentral.cli`` entry point group
(``grade = "decentral.controllers.grade:register"``). It runs the controller and the
library's baselines (``ikpi-decentralized``, ``ikpi-centralized``) on a fixed, seeded
set of targets and faults that no tutorial uses, reports ``gap_to_optimum`` per
condition and a grade. A controller that reads a signal outside its declared
observation set fails at the boundary with ``ObservationError``; the grade refuses it
in one line.

Scoring, per condition (mean ``gap_to_optimum`` over the targets, metres): 1 point if
the controller is within :data:`TOLERANCE` of the better baseline, 1/2 if within it of
the worse one, 0 otherwise (and 0 for a condition with a failed episode). The grade is
the share of points: A >= 90 %, B >= 70 %, C >= 50 %, D >= 30 %, else F.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass
from typing import Annotated, Any

import numpy as np
import typer
from rich.console import Console

#: the baselines every graded controller is compared with
BASELINES = ("ikpi-decentralized", "ikpi-centralized")
#: the graded faults (and nominal); the tutorial's sweep uses nominal and disabled_arm only
CONDITIONS = ("nominal", "disabled_arm", "disabled_base", "locked_elbow", "sensor_noise")
#: seconds per episode: short, so a grade takes well under a minute
DURATION = 10.0
#: metres of slack on the gap before a condition loses its point
TOLERANCE = 0.02
_SEED = 29
_N_TARGETS = 3


def hidden_targets() -> dict[str, tuple[float, float, float]]:
    """The graded targets: seeded, fixed, none of p1-p3 (1-2.2 m away, 0.35-0.75 m high)."""
    rng = np.random.default_rng(_SEED)
    out = {}
    for k in range(_N_TARGETS):
        radius, angle = rng.uniform(1.0, 2.2), rng.uniform(-np.pi, np.pi)
        height = rng.uniform(0.35, 0.75)
        out[f"g{k + 1}"] = (
            round(float(radius * np.cos(angle)), 3),
            round(float(radius * np.sin(angle)), 3),
            round(float(height), 3),
        )
    return out


def _scenario() -> Any:
    from decentral.experiments.scenario import parse_scenario

    targets = "\n".join(f"{k} = [{x}, {y}, {z}]" for k, (x, y, z) in hidden_targets().items())
    conditions = ", ".join(f'"{c}"' for c in CONDITIONS)
    return parse_scenario(
        f'name = "grade"\nconditions = [{conditions}]\nduration = {DURATION}\nseed = {_SEED}\n'
        f"[targets]\n{targets}\n",
        source="decentral grade",
    )


@dataclass(frozen=True)
class Grade:
    """Per condition: the controller's and the baselines' mean gap (m) and the points."""

    controller: str
    gaps: dict[str, dict[str, float]]
    points: dict[str, float]
    refused: str | None = None

    @property
    def score(self) -> float:
        return 0.0 if self.refused else 100.0 * sum(self.points.values()) / len(CONDITIONS)

    @property
    def letter(self) -> str:
        if self.refused:
            return "refused"
        for letter, floor in (("A", 90), ("B", 70), ("C", 50), ("D", 30)):
            if self.score >= floor - 1e-9:
                return letter
        return "F"


def _mean_gaps(rows: list[dict], controller: str) -> dict[str, float]:
    out = {}
    for condition in CONDITIONS:
        mine = [r for r in rows if r["controller"] == controller and r["condition"] == condition]
        ok = [r["metrics"]["gap_to_optimum"] for r in mine if r["status"] == "ok"]
        out[condition] = float(np.mean(ok)) if ok and len(ok) == len(mine) else math.nan
    return out


@functools.cache
def _baseline_rows(workers: int = 1) -> tuple[dict, ...]:
    from decentral.api import sweep

    return tuple(sweep(_scenario(), controllers=list(BASELINES), workers=workers))


def grade(controller: str, workers: int = 1) -> Grade:
    """Run ``controller`` on the hidden set (first: a refusal costs no baseline run), then
    the baselines (once per process), and grade it."""
    from decentral.api import sweep

    mine = [] if controller in BASELINES else sweep(_scenario(), [controller], workers=workers)
    for row in mine:
        if "ObservationError" in str(row.get("reason")):
            reason = str(row["reason"]).split("ObservationError: ", 1)[-1]
            return Grade(controller, {}, {}, refused=f"ObservationError: {reason}")
    rows = [*mine, *_baseline_rows(workers)]
    names = [controller, *[b for b in BASELINES if b != controller]]
    gaps = {name: _mean_gaps(rows, name) for name in names}
    points = {}
    for condition in CONDITIONS:
        mine = gaps[controller][condition]
        base = sorted(gaps[b][condition] for b in BASELINES)
        if math.isnan(mine):
            points[condition] = 0.0
        elif mine <= base[0] + TOLERANCE:
            points[condition] = 1.0
        elif mine <= base[-1] + TOLERANCE:
            points[condition] = 0.5
        else:
            points[condition] = 0.0
    return Grade(controller, gaps, points)


def grade_command(
    controller: Annotated[str, typer.Argument(help="module:Class (or a registered name)")],
    workers: Annotated[int, typer.Option(help="episodes run at once")] = 1,
) -> None:
    """Grade a controller on a hidden, seeded set of targets and faults against the baselines."""
    console = Console()
    result = grade(controller, workers=workers)
    if result.refused:
        console.print(
            f"refused: {controller} reads outside its declared observation set ({result.refused})",
            markup=False,
            soft_wrap=True,
        )
        raise typer.Exit(1)
    head = f"{'condition':15s} {'yours [m]':>10s} " + " ".join(f"{b:>19s}" for b in BASELINES)
    console.print("gap_to_optimum, mean over the hidden targets", markup=False)
    console.print(head + "  points", markup=False)
    for condition in CONDITIONS:
        line = f"{condition:15s} {result.gaps[controller][condition]:10.3f} "
        line += " ".join(f"{result.gaps[b][condition]:19.3f}" for b in BASELINES)
        console.print(f"{line}  {result.points[condition]:.1f}", markup=False)
    console.print(f"grade: {result.letter} ({result.score:.0f} %)", markup=False)


def register(app: typer.Typer) -> None:
    """Add ``grade`` to the ``decentral`` command."""
    app.command("grade")(grade_command)
