"""TOST on seed means: equivalence only when the seeds show it, at its stated error rate."""

import numpy as np
import pytest

from decentral.analysis import equivalence as eq
from decentral.errors import ConfigError


def test_alike_methods_are_equivalent_far_apart_ones_different():
    rng = np.random.default_rng(0)
    a, b = rng.normal(10.0, 0.2, 10), rng.normal(10.0, 0.2, 10)
    assert eq.tost(a, b, margin=0.5).verdict == eq.EQUIVALENT
    far = eq.tost(a, b + 2.0, margin=0.5)
    assert (
        far.verdict == eq.DIFFERENT
        and far.high < 0
        and far.difference == pytest.approx(a.mean() - b.mean() - 2.0)
    )


def test_few_noisy_seeds_are_inconclusive_not_equivalent():
    rng = np.random.default_rng(1)
    a, b = rng.normal(10.0, 3.0, 3), rng.normal(10.0, 3.0, 3)
    result = eq.tost(a, b, margin=0.5)
    assert result.verdict == eq.INCONCLUSIVE  # overlapping intervals are not equivalence
    assert result.tost_low < -0.5 or result.tost_high > 0.5


def test_equivalence_at_the_margin_is_declared_at_most_alpha_of_the_time():
    """The true difference equals the margin: TOST may call it equivalent in at most
    alpha = 5 % of data sets (measured 4.4 % over 2000 data sets of 10 seeds a side)."""
    rng = np.random.default_rng(2)
    hits = sum(
        eq.tost(rng.normal(1.0, 1.0, 10), rng.normal(0.0, 1.0, 10), margin=1.0).verdict
        == eq.EQUIVALENT
        for _ in range(2000)
    )
    assert hits / 2000 <= eq.ALPHA + 0.01, hits / 2000


def test_the_gain_margin_and_every_pair():
    assert eq.gain_margin([-40.0, -42.0], reference=-55.0) == pytest.approx(1.4)
    pairs = eq.pairwise_tost({"k1": [1, 2, 3], "k2": [1, 2, 3], "k3": [9, 10, 11]}, margin=1.0)
    assert list(pairs) == [("k1", "k2"), ("k1", "k3"), ("k2", "k3")]
    assert pairs[("k1", "k3")].verdict == eq.DIFFERENT


@pytest.mark.parametrize(
    ("x", "y", "margin", "message"),
    [
        ([1.0], [1.0, 2.0], 1.0, "at least 2 seeds a side"),
        ([1.0, np.nan], [1.0, 2.0], 1.0, "finite per-seed values"),
        ([1.0, 2.0], [1.0, 2.0], 0.0, "positive number"),
    ],
)
def test_bad_input_is_one_line(x, y, margin, message):
    with pytest.raises(ConfigError, match=message):
        eq.tost(x, y, margin)


def test_the_one_sample_form_tests_a_mean_against_zero():
    near_zero = eq.tost_one_sample([0.1, -0.1, 0.05, -0.02], margin=1.0)
    assert near_zero.verdict == eq.EQUIVALENT and near_zero.difference == pytest.approx(0.0075)
    assert eq.tost_one_sample([5.0, 5.2, 4.9, 5.1], margin=1.0).verdict == eq.DIFFERENT
    assert eq.tost_one_sample([3.0, -2.0, 1.0], margin=1.0).verdict == eq.INCONCLUSIVE
    with pytest.raises(ConfigError, match="at least 2 seeds"):
        eq.tost_one_sample([1.0], margin=1.0)
    with pytest.raises(ConfigError, match="positive number"):
        eq.tost_one_sample([1.0, 2.0], margin=-1.0)
