import math

import numpy as np

from decentral.episode.metrics import episode_metrics, mean_ci, summarize


def test_episode_metrics_on_a_known_trace():
    time = np.arange(0, 10.5, 0.5)
    distance = np.maximum(1.0 - 0.2 * time, 0.3)
    distance[-1] = 0.308
    m = episode_metrics(time, distance, optimum=0.3, success_tol=0.03)
    assert m["final_distance"] == 0.308 and m["min_distance"] == 0.3
    assert math.isclose(m["gap_to_optimum"], 0.008)
    assert math.isclose(m["gap_regret"], 0.008)  # it was at the optimum, then drifted
    assert m["reached_optimum"] and not m["success"] and not m["diverged"]
    assert m["time_to_converge"] == 3.5  # first time within 0.33 and staying there
    # the time-averaged gap: a ramp from 0.7 to 0 over 3.5 s, then ~0 for 6.5 s
    assert 0.11 < m["gap_mean"] < 0.13
    assert not episode_metrics(time, distance + 0.005, optimum=0.3)["reached_optimum"]


def test_the_gap_never_goes_below_zero_and_divergence_is_against_the_optimum():
    time = np.linspace(0, 5, 11)
    below = episode_metrics(time, np.full(11, 0.3 - 1e-7), optimum=0.3)
    assert below["gap_to_optimum"] == 0.0 and below["reached_optimum"]
    # starting at the optimum and leaving it by 0.2 m diverges, whatever the raw distance
    away = episode_metrics(time, 0.5 + 0.04 * time, optimum=0.5)
    assert away["diverged"] and away["gap_to_optimum"] > 0.19


def test_divergence_and_non_convergence():
    time = np.linspace(0, 5, 11)
    m = episode_metrics(time, 1.0 + time, optimum=0.0)
    assert m["diverged"] and math.isnan(m["time_to_converge"]) and not m["success"]
    m = episode_metrics(time, np.full(11, np.nan), optimum=0.0)
    assert m["diverged"] and m["final_distance"] == math.inf


def test_mean_ci_matches_student_t():
    mean, half = mean_ci([1.0, 2.0, 3.0, 4.0])
    assert mean == 2.5 and math.isclose(half, 3.182446305284263 * np.std([1, 2, 3, 4], ddof=1) / 2)
    assert math.isnan(mean_ci([1.0])[1]) and math.isnan(mean_ci([])[0])


def _row(controller, condition, final, status="ok"):
    metrics = episode_metrics(np.array([0.0, 1.0]), np.array([1.0, final]), optimum=0.0)
    return {"controller": controller, "condition": condition, "status": status, "metrics": metrics}


def test_summarize_reports_degradation_against_nominal_and_counts_failures():
    rows = [
        _row("a", "nominal", 0.01),
        _row("a", "nominal", 0.03),
        _row("a", "disabled_arm", 0.5),
        _row("a", "disabled_arm", 0.7),
        _row("a", "disabled_arm", 0.0, status="failed"),
    ]
    table = {e["condition"]: e for e in summarize(rows)}
    assert table["nominal"]["degradation"] == 0.0
    assert math.isclose(table["disabled_arm"]["degradation"], 0.6 - 0.02)
    assert table["disabled_arm"]["failed"] == 1 and table["disabled_arm"]["episodes"] == 3
    assert table["nominal"]["success_rate"] == 1.0
    assert table["nominal"]["reached_optimum_rate"] == 0.5  # 1 cm: 0.01 in, 0.03 out
    arm = table["disabled_arm"]
    assert arm["gap_median"] == 0.6 and arm["gap_max"] == 0.7
    assert math.isclose(arm["gap_p90"], 0.68)


def test_degradation_is_a_gap_difference_not_a_distance():
    # under a fault with optimum 0.4, ending at the optimum is no degradation at all
    fault = episode_metrics(np.array([0.0, 1.0]), np.array([1.0, 0.4]), optimum=0.4)
    rows = [
        _row("a", "nominal", 0.0),
        {"controller": "a", "condition": "disabled_arm", "status": "ok", "metrics": fault},
    ]
    table = {e["condition"]: e for e in summarize(rows)}
    assert table["disabled_arm"]["final_distance"] == 0.4
    assert table["disabled_arm"]["degradation"] == 0.0
