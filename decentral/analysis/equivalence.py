"""Equivalence between two methods' seed means: TOST, with a margin stated in advance.

"Every pair of intervals overlaps" is not evidence that two settings perform alike: with few
seeds every interval is wide and everything overlaps. Equivalence is a claim of its own,
tested with two one-sided tests (TOST, Schuirmann 1987; Lakens 2017, "Equivalence tests: a
practical primer", Soc. Psychol. Personal. Sci. 8(4)): the difference of the means lies
within ``[-margin, margin]`` when the ``1 - 2 alpha`` confidence interval of the difference
(Welch's, unequal variances) lies wholly inside it. The verdict of one pair is

* ``"equivalent"`` -- that interval lies inside the margin;
* ``"different"`` -- the two-sided ``1 - alpha`` interval excludes 0 (and they are not
  equivalent: a difference smaller than the margin is not a practical one);
* ``"inconclusive"`` -- neither: the seeds cannot tell.

The unit is the seed (one number per training run, e.g. its final return), so ``x`` and
``y`` are per-seed values. The margin is the caller's, stated before looking: for a learning
curve, a fraction (:data:`GAIN_FRACTION`) of what training gained over a reference policy
(:func:`gain_margin`).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence

import numpy as np
import scipy.stats

from decentral.errors import ConfigError

EQUIVALENT, DIFFERENT, INCONCLUSIVE = "equivalent", "different", "inconclusive"
#: the significance level of each one-sided test
ALPHA = 0.05
#: the default margin as a fraction of the learning gain
GAIN_FRACTION = 0.10


@dataclasses.dataclass(frozen=True)
class Equivalence:
    """One pair's test: the difference of means ``x - y``, its intervals, and the verdict."""

    difference: float
    #: the 1 - 2 alpha interval (TOST's)
    tost_low: float
    tost_high: float
    #: the two-sided 1 - alpha interval
    low: float
    high: float
    margin: float
    verdict: str

    def __str__(self) -> str:
        return (
            f"{self.verdict}: difference {self.difference:.3g} "
            f"[{self.tost_low:.3g}, {self.tost_high:.3g}] (90 %), margin ±{self.margin:.3g}"
        )


def _welch(x: np.ndarray, y: np.ndarray) -> tuple[float, float, float]:
    """The difference of the means, its standard error and Welch's degrees of freedom."""
    vx, vy = x.var(ddof=1) / len(x), y.var(ddof=1) / len(y)
    se = math.sqrt(vx + vy)
    if se == 0:
        return float(x.mean() - y.mean()), 0.0, math.inf
    df = (vx + vy) ** 2 / (vx**2 / (len(x) - 1) + vy**2 / (len(y) - 1))
    return float(x.mean() - y.mean()), se, df


def tost(
    x: Sequence[float], y: Sequence[float], margin: float, alpha: float = ALPHA
) -> Equivalence:
    """Test whether the means of ``x`` and ``y`` (one value per seed) differ by less than
    ``margin``.

    Args:
        x: one method's per-seed values (at least 2, finite).
        y: the other's.
        margin: the equivalence margin (> 0), in the values' unit.
        alpha: each one-sided test's level (the TOST interval is 1 - 2 alpha).

    Returns:
        The :class:`Equivalence` of the pair.

    Raises:
        ConfigError: fewer than 2 seeds a side, a value that is not finite, a margin that is
            not positive, or an alpha outside (0, 0.5).
    """
    xa, ya = np.asarray(x, float), np.asarray(y, float)
    if len(xa) < 2 or len(ya) < 2:
        raise ConfigError(f"TOST needs at least 2 seeds a side; got {len(xa)} and {len(ya)}")
    if not (np.all(np.isfinite(xa)) and np.all(np.isfinite(ya))):
        raise ConfigError("TOST needs finite per-seed values; a seed without one is unknown")
    _check(margin, alpha)
    return _judged(*_welch(xa, ya), margin, alpha)


def tost_one_sample(values: Sequence[float], margin: float, alpha: float = ALPHA) -> Equivalence:
    """Test whether the mean of ``values`` (one per seed) lies within ``margin`` of zero: the
    one-sample form of :func:`tost` (Student's interval, ``n - 1`` degrees of freedom).

    Raises:
        ConfigError: fewer than 2 values, one not finite, a margin that is not positive or
            an alpha outside (0, 0.5).
    """
    xa = np.asarray(values, float)
    if len(xa) < 2:
        raise ConfigError(f"a one-sample TOST needs at least 2 seeds; got {len(xa)}")
    if not np.all(np.isfinite(xa)):
        raise ConfigError("TOST needs finite per-seed values; a seed without one is unknown")
    _check(margin, alpha)
    return _judged(float(xa.mean()), float(xa.std(ddof=1)) / math.sqrt(len(xa)), len(xa) - 1,
                   margin, alpha)  # fmt: skip


def _check(margin: float, alpha: float) -> None:
    if not (margin > 0 and math.isfinite(margin)):
        raise ConfigError(f"the equivalence margin must be a positive number; got {margin}")
    if not 0 < alpha < 0.5:
        raise ConfigError(f"alpha must be in (0, 0.5); got {alpha}")


def _judged(diff: float, se: float, df: float, margin: float, alpha: float) -> Equivalence:
    """The verdict on a difference ``diff`` with standard error ``se`` and ``df`` degrees of
    freedom (the module docstring)."""
    t1 = scipy.stats.t.ppf(1 - alpha, df) if se else 0.0
    t2 = scipy.stats.t.ppf(1 - alpha / 2, df) if se else 0.0
    tost_low, tost_high = float(diff - t1 * se), float(diff + t1 * se)
    low, high = float(diff - t2 * se), float(diff + t2 * se)
    if -margin < tost_low and tost_high < margin:
        verdict = EQUIVALENT
    elif low > 0 or high < 0:
        verdict = DIFFERENT
    else:
        verdict = INCONCLUSIVE
    return Equivalence(diff, tost_low, tost_high, low, high, float(margin), verdict)


def gain_margin(
    trained: Sequence[float], reference: float, fraction: float = GAIN_FRACTION
) -> float:
    """``fraction`` of what training gained: ``|mean(trained) - reference|`` times it.

    Args:
        trained: the per-seed final values of every setting compared (pooled).
        reference: an untrained reference policy's value (e.g. a random policy's return).
        fraction: the share of the gain two settings may differ by and still be equivalent.

    Returns:
        The margin, in the values' unit.
    """
    return float(fraction * abs(float(np.mean(trained)) - reference))


def pairwise_tost(
    values: dict[str, Sequence[float]], margin: float, alpha: float = ALPHA
) -> dict[tuple[str, str], Equivalence]:
    """:func:`tost` for every pair of settings, in the order given."""
    names = list(values)
    return {
        (a, b): tost(values[a], values[b], margin, alpha)
        for i, a in enumerate(names)
        for b in names[i + 1 :]
    }


__all__ = [
    "ALPHA",
    "DIFFERENT",
    "EQUIVALENT",
    "GAIN_FRACTION",
    "INCONCLUSIVE",
    "Equivalence",
    "gain_margin",
    "pairwise_tost",
    "tost",
    "tost_one_sample",
]
