"""The plateau test: a curve's change over the end of its budget, tested against a margin
over seeds."""

from __future__ import annotations

import numpy as np
import pytest

from decentral.analysis.plateau import (
    FALLING,
    INCONCLUSIVE,
    PLATEAU,
    RISING,
    plateau_test,
    window_change,
)
from decentral.errors import ConfigError

STEPS = np.linspace(50_000, 400_000, 8)


def _curves(slope: float, noise: float, seeds: int = 5, seed: int = 0):
    rng = np.random.default_rng(seed)
    return [(STEPS, -40.0 + slope * STEPS + rng.normal(0, noise, len(STEPS))) for _ in range(seeds)]


def test_the_change_is_the_fitted_slope_over_the_window():
    change, points, start, end = window_change(STEPS, 3.0 + 2e-5 * STEPS)
    assert (start, end) == (320_000, 400_000) and points == 2
    assert change == pytest.approx(2e-5 * 80_000)
    change, points, *_ = window_change(STEPS, 3.0 + 2e-5 * STEPS, fraction=0.5)
    assert points == 5 and change == pytest.approx(2e-5 * 200_000)  # 200 k .. 400 k


def test_flat_curves_are_a_plateau_and_rising_ones_are_not():
    assert plateau_test(_curves(0.0, 0.05), margin=1.0).verdict == PLATEAU
    rising = plateau_test(_curves(5e-5, 0.05), margin=1.0)  # 4 per window, margin 1
    assert rising.verdict == RISING and rising.test.low > 0
    assert rising.test.difference == pytest.approx(4, 0.1)
    assert plateau_test(_curves(-5e-5, 0.05), margin=1.0).verdict == FALLING
    # a small rise inside the margin still counts as a plateau (TOST, not "p > 0.05")
    assert plateau_test(_curves(2e-6, 0.01), margin=1.0).verdict == PLATEAU
    # too noisy to tell either way
    assert plateau_test(_curves(0.0, 3.0, seeds=3), margin=1.0).verdict == INCONCLUSIVE


def test_bad_input_is_refused_in_one_line():
    with pytest.raises(ConfigError, match="at least 2 seeds"):
        plateau_test(_curves(0.0, 0.1, seeds=1), margin=1.0)
    with pytest.raises(ConfigError, match="positive number"):
        plateau_test(_curves(0.0, 0.1), margin=0.0)
    with pytest.raises(ConfigError, match="holds 1 evaluation point"):
        window_change([100.0, 1000.0], [1.0, 2.0], fraction=0.5)
    with pytest.raises(ConfigError, match=r"fraction in \(0, 1\]"):
        window_change(STEPS, STEPS, fraction=1.5)
    with pytest.raises(ConfigError, match="no finite evaluation"):
        window_change(STEPS, np.full(len(STEPS), np.nan))
