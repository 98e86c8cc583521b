"""Has training stopped improving? A plateau test over seeds, with a margin stated in advance.

A learning curve that still rises at the end of its budget says nothing about what the
setting can learn, only about how fast it learns. The test reads each seed's curve over the
last ``fraction`` of its budget (the evaluation points at or after ``(1 - fraction)`` of the
last step) and turns it into one number: the change over that window that the least-squares
line through those points predicts (slope times window length). Across seeds, those changes
go through a one-sample TOST against zero
(:func:`~decentral.analysis.equivalence.tost_one_sample`):

* ``"plateau"`` -- the ``1 - 2 alpha`` interval of the mean change lies inside
  ``[-margin, margin]``: whatever change is left is smaller than the margin;
* ``"rising"`` or ``"falling"`` -- not that, and the two-sided ``1 - alpha`` interval
  excludes 0 on that side;
* ``"inconclusive"`` -- neither: the seeds cannot tell.

The seed is the unit (one change per training run). The margin is the caller's, fixed before
looking, e.g. the same share of the learning gain that two settings may differ by and still
be equivalent (:func:`~decentral.analysis.equivalence.gain_margin`).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence

import numpy as np

from decentral.analysis.equivalence import (
    ALPHA,
    DIFFERENT,
    EQUIVALENT,
    Equivalence,
    tost_one_sample,
)
from decentral.errors import ConfigError

PLATEAU, RISING, FALLING, INCONCLUSIVE = "plateau", "rising", "falling", "inconclusive"
#: the share of the budget at its end whose slope is tested (the issue's "last 20 %")
WINDOW_FRACTION = 0.2


@dataclasses.dataclass(frozen=True)
class Plateau:
    """One setting's test: the window, the TOST of the seeds' changes over it, the verdict."""

    seeds: int
    #: the window [steps]: from ``(1 - fraction)`` of the last step to the last step
    window_start: float
    window_end: float
    #: evaluation points per seed in the window (the fewest of any seed)
    points: int
    #: the one-sample TOST of the changes against zero (its ``difference`` is the mean change)
    test: Equivalence
    verdict: str


def window_change(
    steps: Sequence[float], values: Sequence[float], fraction: float = WINDOW_FRACTION
) -> tuple[float, int, float, float]:
    """One curve's change over its last ``fraction`` of steps: the least-squares line's slope
    through the points in the window, times the window's length.

    Returns:
        ``(change, points, window_start, window_end)``.

    Raises:
        ConfigError: a fraction outside (0, 1], or fewer than 2 finite points in the window.
    """
    if not 0 < fraction <= 1:
        raise ConfigError(f"the plateau window must be a fraction in (0, 1]; got {fraction}")
    x, y = np.asarray(steps, float), np.asarray(values, float)
    keep = np.isfinite(x) & np.isfinite(y)
    x, y = x[keep], y[keep]
    if not len(x):
        raise ConfigError("a learning curve with no finite evaluation has no plateau test")
    end = float(x.max())
    start = end * (1.0 - fraction)
    inside = x >= start - 1e-9 * max(end, 1.0)
    if np.count_nonzero(inside) < 2:
        raise ConfigError(
            f"the last {fraction:.0%} of the budget ({start:g}-{end:g} steps) holds "
            f"{np.count_nonzero(inside)} evaluation point; the plateau test needs 2 a seed"
        )
    slope = np.polyfit(x[inside], y[inside], 1)[0]
    return float(slope * (end - start)), int(np.count_nonzero(inside)), start, end


def plateau_test(
    curves: Sequence[tuple[Sequence[float], Sequence[float]]],
    margin: float,
    fraction: float = WINDOW_FRACTION,
    alpha: float = ALPHA,
) -> Plateau:
    """Whether the seeds' curves have stopped changing by more than ``margin``.

    Args:
        curves: per seed, ``(steps, values)`` of its evaluations (at least 2 seeds).
        margin: the change over the window that still counts as none (> 0), in the values'
            unit.
        fraction: the share of the budget at its end that is tested.
        alpha: each one-sided test's level (the TOST interval is ``1 - 2 alpha``).

    Returns:
        The :class:`Plateau`.

    Raises:
        ConfigError: fewer than 2 seeds, a margin that is not positive, a window with fewer
            than 2 points in some seed.
    """
    if len(curves) < 2:
        raise ConfigError(f"the plateau test needs at least 2 seeds; got {len(curves)}")
    if not (margin > 0 and math.isfinite(margin)):
        raise ConfigError(f"the plateau margin must be a positive number; got {margin}")
    found = [window_change(s, v, fraction) for s, v in curves]
    test = tost_one_sample([f[0] for f in found], margin, alpha)
    if test.verdict == EQUIVALENT:
        verdict = PLATEAU
    elif test.verdict == DIFFERENT:
        verdict = RISING if test.low > 0 else FALLING
    else:
        verdict = INCONCLUSIVE
    return Plateau(
        seeds=len(found), window_start=min(f[2] for f in found),
        window_end=max(f[3] for f in found), points=min(f[1] for f in found), test=test,
        verdict=verdict,
    )  # fmt: skip


__all__ = [
    "FALLING",
    "INCONCLUSIVE",
    "PLATEAU",
    "RISING",
    "WINDOW_FRACTION",
    "Plateau",
    "plateau_test",
    "window_change",
]
