import math

import numpy as np

from decentral.metrics import episode_metrics, mean_ci, summarize


def test_episode_metrics_on_a_known_trace():
    time = np.arange(0, 10.5, 0.5)
    distance = np.maximum(1.0 - 0.2 * time, 0.3)
    distance[-1] = 0.31
    m = episode_metrics(time, distance, optimum=0.3, success_tol=0.03)
    assert m["final_distance"] == 0.31 and m["min_distance"] == 0.3
    assert math.isclose(m["gap_to_optimum"], 0.01)
    assert m["reached_optimum"] and not m["success"] and not m["diverged"]
    assert m["time_to_converge"] == 3.5  # first time within 0.33 and staying there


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
