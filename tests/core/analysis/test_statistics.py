"""Statistics over runs: rliable's estimators on method x run groups, the paper's claims
checked from data, and the report section."""

from __future__ import annotations

import math

import numpy as np
import pytest
from rliable import library as rly
from rliable import metrics as rlm

from decentral.analysis import statistics as st
from decentral.analysis.claims import (
    CONTRADICTED,
    OPEN,
    SUPPORTED,
    check_claims,
    claim_suffixes,
    missing_for_claims,
)
from decentral.analysis.runs import runs_section, to_html


def _row(controller, condition, target, rep, gap, *, diverged=False, success=None, ok=True):
    metrics = {
        "gap_to_optimum": gap,
        "diverged": diverged,
        "success": gap < 0.03 if success is None else success,
    }
    return {
        "controller": controller,
        "condition": condition,
        "target_label": target,
        "repetition": rep,
        "status": "ok" if ok else "failed",
        "metrics": metrics if ok else None,
    }


def _rows(gap_of, conditions=("nominal",), runs=("1", "2", "3"), tasks=6, **flags):
    """Rows of every method (``gap_of[method](run, task)``) x run x task."""
    rows = []
    for cond in conditions:
        for method, gap in gap_of.items():
            for run in runs:
                for t in range(tasks):
                    extra = {k: f(method, cond, run, t) for k, f in flags.items()}
                    rows.append(_row(f"{method}@{run}", cond, f"p{t % 3}", t // 3,
                                     gap(cond, run, t), **extra))  # fmt: skip
    return rows


def test_broadcast_probability_of_improvement_is_rliables():
    rng = np.random.default_rng(3)
    for _ in range(20):
        x = rng.integers(0, 4, (rng.integers(1, 6), 7)).astype(float)
        y = rng.integers(0, 4, (rng.integers(1, 6), 7)).astype(float)
        x[0, 0], y[-1, 1] = math.inf, math.inf
        assert st.probability_of_improvement(x, y) == pytest.approx(
            rlm.probability_of_improvement(x, y)
        )


def test_score_matrices_group_by_method_and_run_and_keep_common_tasks():
    rows = [
        _row("a@1", "nominal", "p1", 0, 0.1),
        _row("a@2", "nominal", "p1", 0, 0.2),
        _row("a@1", "nominal", "p2", 0, 0.3),
        _row("a@2", "nominal", "p2", 0, 0.0, ok=False),
        _row("a@2", "nominal", "p3", 0, 0.5),  # a@1 lacks p3: left out
        _row("b", "nominal", "p1", 0, 0.4),
        _row("b", "nominal", "p2", 0, math.nan),
        _row("b", "nominal", "p3", 0, 0.4),
    ]
    scores = st.score_matrices(rows)["nominal"]
    assert set(scores) == {"a", "b"}
    assert scores["a"].runs == ("1", "2") and scores["b"].runs == ("",)
    assert scores["a"].tasks == (("p1", 0), ("p2", 0))
    np.testing.assert_array_equal(scores["a"].values, [[0.1, 0.3], [0.2, math.inf]])
    np.testing.assert_array_equal(scores["b"].values, [[0.4, math.inf]])
    assert st.method_and_run("marl-partial@3") == ("marl-partial", "3")


def test_iqm_interval_is_over_runs():
    values = np.array([[1.0, 2.0, 3.0, 4.0], [2.0, 3.0, 4.0, 5.0], [10.0, 11.0, 12.0, 13.0]])
    scores = st.Scores(("1", "2", "3"), tuple((i,) for i in range(4)), values)
    est = st.iqm(scores, reps=300)
    # each run's IQM first (2.5, 3.5, 11.5), then their mean; the interval over 3 runs is
    # their range (a whole-run bootstrap draws every run 3 times, expanded to its ends)
    assert est.value == pytest.approx(np.mean([rlm.aggregate_iqm(v) for v in values]))
    assert (est.low, est.high) == pytest.approx((2.5, 11.5))
    assert est.runs == 3 and est.episodes == 12
    assert st.iqm(scores, reps=300) == est  # seeded: reproducible
    one = st.iqm(st.Scores(("1",), scores.tasks, values[:1]), reps=100)
    assert one.low == one.value == one.high  # one run: no between-run interval


def _seed_dominated(rng, runs, tasks=30, seed_sd=1.0, episode_sd=0.3):
    """Gaps whose variance is mostly the seed's: ``truth + seed effect + episode noise``,
    both normal (symmetric: the truth is every run's expected IQM and the pooled IQM)."""
    return 1.0 + rng.normal(0, seed_sd, (runs, 1)) + rng.normal(0, episode_sd, (runs, tasks))


def _old_stratified_iqm(values, reps):
    """The former estimate: rliable's stratified bootstrap of the pooled IQM over the
    runs x tasks matrix (runs resampled independently for each task)."""
    with st._seeded(0):
        _, interval = rly.get_interval_estimates(
            {"m": values}, lambda s: np.array([rlm.aggregate_iqm(s)]), reps=reps
        )
    return interval["m"][:, 0]


def test_the_seed_is_the_unit_of_the_bootstrap():
    """Setting: 10 seeds x 30 tasks, gap = 1 + N(0, 1) per seed + N(0, 0.3) per episode,
    200 synthetic data sets (seeded), 500 bootstrap draws each. The run-level interval
    (each run's IQM, whole-run bootstrap, expanded percentile) covers the truth (1.0) in
    91.5 % of them; the former per-task stratified bootstrap of the pooled IQM in 30 %,
    and over 3 seeds (the issue's setting; 50 data sets) in 42 %."""
    rng = np.random.default_rng(7)
    tasks = tuple((t,) for t in range(30))
    new = old = old_3 = 0
    trials = 200
    for i in range(trials):
        values = _seed_dominated(rng, 10)
        est = st.iqm(st.Scores(tuple(map(str, range(10))), tasks, values), reps=500, seed=i)
        new += est.low <= 1.0 <= est.high
        low, high = _old_stratified_iqm(values, 200)
        old += low <= 1.0 <= high
        if i < 50:
            low, high = _old_stratified_iqm(values[:3], 200)
            old_3 += low <= 1.0 <= high
    assert new / trials >= 0.90, new / trials
    assert old / trials <= 0.5, old / trials
    assert old_3 / 50 <= 0.5, old_3 / 50


def test_few_runs_widen_the_percentile_interval():
    assert st.expanded_size(1) == st.CONFIDENCE
    assert st.expanded_size(10) == pytest.approx(0.983, abs=1e-3)
    assert st.expanded_size(1000) == pytest.approx(0.95, abs=1e-3)
    assert st.expanded_size(2) < 1


def test_degradation_is_paired_by_run():
    nominal = st.Scores(
        ("1", "2", "3"), ((0,), (1,)), np.array([[0.1, 0.1], [1.0, 1.0], [5.0, 5.0]])
    )
    fault = st.Scores(
        ("1", "2", "3", "4"),
        ((0,), (1,)),
        np.array([[0.3, 0.3], [1.2, 1.2], [5.2, 5.2], [9.0, 9.0]]),
    )
    est = st.degradation(fault, nominal, reps=200)
    assert est.value == pytest.approx(0.2) and est.runs == 3  # run 4 has no nominal
    assert est.low == pytest.approx(0.2) and est.high == pytest.approx(0.2)  # the seed cancels
    assert st.degradation(fault, st.Scores(("9",), nominal.tasks, nominal.values[:1])) is None


def test_improvement_and_pairwise_complement():
    rng = np.random.default_rng(0)
    good = st.Scores(("1", "2", "3", "4"), tuple((i,) for i in range(10)), rng.random((4, 10)))
    bad = st.Scores(good.runs, good.tasks, good.values + 1.0)
    est = st.improvement(good, bad, reps=200)
    assert est.value == 1.0 and est.low == 1.0  # lower is better: good always wins
    assert st.improvement(good, good, reps=200).value == pytest.approx(0.5)
    pairs = st.pairwise({"good": good, "bad": bad}, reps=200)
    assert pairs["bad", "good"].value == pytest.approx(1 - pairs["good", "bad"].value)


def test_profiles_are_fractions_at_or_below_tau():
    values = np.array([[0.0, 0.1, 0.2, math.inf]] * 2)
    scores = st.Scores(("1", "2"), tuple((i,) for i in range(4)), values)
    found = st.profiles({"m": scores}, np.array([0.0, 0.1, 0.15, 10.0]), reps=50)
    np.testing.assert_allclose(found["m"][0], [0.25, 0.5, 0.5, 0.75])
    assert found["m"][1].shape == (2, 4)


def test_curve_band_follows_the_runs():
    curves = [np.linspace(1, 0.1, 8) * k for k in (0.8, 1.0, 1.2, 1.5)]
    mid, low, high = st.curve_band(curves, reps=100)
    assert mid.shape == low.shape == high.shape == (8,)
    assert np.all(low <= mid + 1e-12) and np.all(mid <= high + 1e-12)
    assert mid[0] > mid[-1]


PAPER_LIKE = {
    "sarl": lambda c, r, t: 0.3 + 0.01 * t,
    "marl-global": lambda c, r, t: 1.5 + 0.01 * t,
    "marl-partial": lambda c, r, t: 0.005 + 0.001 * t,
}


def _claims_rows(gap_of, diverges):
    def success(m, c, r, t):  # the final distance <= 3 cm: everyone in nominal
        return m == "marl-partial" or c == "nominal"

    return _rows(
        gap_of, ("nominal", "disabled_arm", "perturbed_start"), runs=("1", "2", "3", "4"),
        diverged=lambda m, c, r, t: diverges(m), success=success,
    )  # fmt: skip


def test_the_papers_claims_are_judged_from_the_data():
    rows = _claims_rows(PAPER_LIKE, lambda m: m == "marl-global")
    verdicts = check_claims(rows, reps=200)[""]
    assert [v["verdict"] for v in verdicts] == [SUPPORTED] * 5, verdicts
    assert verdicts[0]["claim"].startswith("In nominal conditions, all three learned methods")
    # the opposite data: sarl diverges and is worst, marl-global is stable
    flipped = {"sarl": PAPER_LIKE["marl-global"], "marl-global": PAPER_LIKE["sarl"],
               "marl-partial": PAPER_LIKE["marl-partial"]}  # fmt: skip
    verdicts = check_claims(_claims_rows(flipped, lambda m: m == "sarl"), reps=200)[""]
    assert [v["verdict"] for v in verdicts[1:3]] == [CONTRADICTED, CONTRADICTED]
    assert "marl-global diverged in 0 %" in verdicts[1]["evidence"][0]


def test_success_under_a_fault_is_the_gap_to_the_optimum():
    """The final distance <= 3 cm never holds under the fault here (the optimum is
    farther), but marl-partial ends within 3 cm of the optimum: "only MARL (partial)
    consistently succeeds" is judged on the gap, and so is supported."""
    rows = _claims_rows(PAPER_LIKE, lambda m: m == "marl-global")
    for row in rows:
        if row["condition"] == "perturbed_start":
            row["metrics"]["success"] = False
    verdict = check_claims(rows, reps=200)[""][4]
    assert (
        verdict["claim"].startswith("Under the perturbed start") and verdict["verdict"] == SUPPORTED
    )
    assert "marl-partial gap to the optimum <= 3 cm in 100 %" in verdict["evidence"][0]


def test_the_nominal_claim_needs_every_method_competent():
    rows = _claims_rows(PAPER_LIKE, lambda m: m == "marl-global")
    for row in rows:  # sarl reaches the target in half its nominal episodes
        if row["controller"].startswith("sarl@") and row["condition"] == "nominal":
            row["metrics"]["success"] = row["repetition"] == 0
    nominal = check_claims(rows, reps=200)[""][0]
    assert nominal["verdict"] == CONTRADICTED
    assert "sarl success in 50 % [50 %, 50 %]" in nominal["evidence"][0]
    # one sarl seed competent, three not at all: the seed-level interval straddles 90 %
    for row in rows:
        if row["controller"].startswith("sarl@") and row["condition"] == "nominal":
            row["metrics"]["success"] = row["controller"] == "sarl@1"
    assert check_claims(rows, reps=200)[""][0]["verdict"] == OPEN


def test_a_claim_the_intervals_do_not_settle_is_not_resolved():
    half = _claims_rows(PAPER_LIKE, lambda m: False)
    for row in half:  # marl-global diverges in 2 of its 4 runs
        if row["controller"] in ("marl-global@1", "marl-global@2"):
            row["metrics"]["diverged"] = True
    assert check_claims(half, reps=200)[""][1]["verdict"] == OPEN
    single = [r for r in _claims_rows(PAPER_LIKE, lambda m: m == "marl-global")
              if r["controller"].endswith("@1")]  # fmt: skip
    verdicts = check_claims(single, reps=100)[""]
    assert [v["verdict"] for v in verdicts] == [OPEN] * 5  # one run: no interval over runs
    assert "one run: no interval over runs" in verdicts[0]["evidence"][0]


def test_claims_are_also_checked_for_an_ablation_suffix():
    tuned = ["sarl", "marl-global", "marl-partial"]
    methods = [*tuned, *(f"{m}-paper-reward" for m in tuned), "ikpi-centralized"]
    assert claim_suffixes(methods) == ["", "-paper-reward"]
    assert claim_suffixes(methods[:5]) == [""]


def test_report_section_has_iqm_pairs_profiles_and_claims(tmp_path):
    rows = _claims_rows(PAPER_LIKE, lambda m: m == "marl-global")
    rows += [_row("ikpi-centralized", "disabled_arm", f"p{t % 3}", t // 3, 0.2) for t in range(6)]
    section = runs_section(rows, tmp_path, reps=100)
    md = "\n".join(section.markdown)
    assert "| marl-partial | " in md and "(4×6)" in md and "(1 run × 6)" in md
    assert "**success** rate (gap to the optimum <= 3 cm)" in md and "**diverged** rate" in md
    assert "**reached the target (final distance <= 3 cm)** rate" in md
    assert "### Degradation relative to nominal" in md
    assert "**Warning: fewer than 5 runs** for marl-global (4), marl-partial (4), sarl (4)" in md
    assert "One run, no interval over runs: ikpi-centralized." in md
    assert "P(row has a lower gap than column)" in md
    assert "marl-partial < marl-global" in md and "marl-partial < sarl" in md
    assert (
        "Under the perturbed start, only MARL (partial) consistently succeeds. — **supported**"
        in md
    )
    assert section.figure.read_bytes()[:4] == b"\x89PNG"
    page = to_html(section.markdown, tmp_path)
    assert "<table>" in page and "data:image/png;base64," in page


def test_the_report_names_exactly_the_methods_the_claims_lack(tmp_path):
    rows = _claims_rows(PAPER_LIKE, lambda m: m == "marl-global")
    assert missing_for_claims(rows) == ""
    partial = [r for r in rows if not r["controller"].startswith("marl-global")]
    said = "The rows have no marl-global: the paper's claims that name them are not checked."
    assert missing_for_claims(partial) == said
    md = "\n".join(runs_section(partial, tmp_path, reps=50).markdown)
    assert said in md and "marl-partial," not in md and "sarl," not in md
    only_arm = [r for r in partial if r["condition"] == "disabled_arm" or "sarl" in r["controller"]]
    assert missing_for_claims(only_arm) == (
        "The rows have no marl-global and no marl-partial under nominal or perturbed_start: the "
        "paper's "
        "claims that name them are not checked."
    )
    assert missing_for_claims([r for r in rows if "marl-partial" in r["controller"]]) == (
        "The rows have no marl-global or sarl: the paper's claims that name them are not checked."
    )
    # every method there but one condition: the claims about the other are checked, and
    # the section says which methods the rest lack
    arm = [r for r in rows if r["condition"] == "disabled_arm"]
    md = "\n".join(runs_section(arm, tmp_path, reps=50).markdown)
    assert "Under the disabled arm, MARL (partial) does best." in md
    assert (
        "The rows have no marl-global, marl-partial or sarl under nominal or perturbed_start" in md
    )
