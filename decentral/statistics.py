"""Statistics over runs (``rliable``): interval estimates across runs, not episodes.

Episode rows are grouped by *method* and *run*: the controller spec ``NAME@RUN`` (e.g. one
shipped seed, ``sarl@3``) is run ``RUN`` of method ``NAME``; a spec without ``@`` is one
run of its own method. Within a condition, a *task* is one episode setting (target label
and repetition: the same jittered target for every controller), so a method's scores form
the ``(runs x tasks)`` matrix rliable expects. A failed episode, or a non-finite metric,
scores ``inf`` (worst; for a 0/1 rate, what the caller says); a task that some run lacks
is left out for every method, and so is one whose score is unknown (a metric read from the
optimum when a fault declares no effect on reach).

* :func:`score_matrices` -- those matrices per condition and method;
* :func:`iqm` -- interquartile mean with stratified-bootstrap 95 % intervals;
* :func:`rate` -- the mean of a 0/1 metric (``diverged``, ``success``), same intervals;
* :func:`improvement` -- probability of improvement ``P(X < Y)`` for lower-is-better
  scores, per pair, with intervals (rliable's bootstrap of :func:`probability_of_improvement`);
* :func:`profiles` -- performance profiles: fraction of episodes with score <= tau;
* :func:`curve_band` -- a learning-curve IQM over runs with its interval per step.

Bootstraps draw from numpy's global generator (rliable's own choice); each call here seeds
it (``seed``) and restores it afterwards, so a report is reproducible.
"""

from __future__ import annotations

import contextlib
import dataclasses
import itertools
import math
import warnings
from collections.abc import Iterator, Sequence
from typing import Any

import numpy as np
import scipy.stats
from rliable import library as rly
from rliable import metrics as rlm

from decentral.metrics import OPTIMUM_METRICS, unknown_optimum
from decentral.registry import split_run

#: the interval estimates' coverage
CONFIDENCE = 0.95


@dataclasses.dataclass(frozen=True)
class Scores:
    """One method's scores under one condition: ``values[run, task]``."""

    runs: tuple[str, ...]
    tasks: tuple[tuple[Any, ...], ...]
    values: np.ndarray

    @property
    def episodes(self) -> int:
        return int(self.values.size)


@dataclasses.dataclass(frozen=True)
class Estimate:
    """A point estimate with its bootstrap interval ``[low, high]``."""

    value: float
    low: float
    high: float
    runs: int = 0
    episodes: int = 0

    def __str__(self) -> str:
        return f"{_fmt(self.value)} [{_fmt(self.low)}, {_fmt(self.high)}]"


def _fmt(x: float) -> str:
    return "inf" if math.isinf(x) else f"{x:.3g}"


def method_and_run(controller: str) -> tuple[str, str]:
    """``"sarl@3"`` -> ``("sarl", "3")``; ``"ikpi-centralized"`` -> ``(it, "")``."""
    name, run = split_run(controller)
    return name, run or ""


def _score(row: dict[str, Any], metric: str, failed: float) -> float:
    """The row's score; NaN when it is unknown (then the task is left out)."""
    if metric in OPTIMUM_METRICS and unknown_optimum(row.get("metrics") or {}):
        return math.nan
    if row.get("status") != "ok" or not row.get("metrics"):
        return failed
    value = row["metrics"].get(metric)
    value = math.nan if value is None else float(value)
    return value if math.isfinite(value) else math.inf


def score_matrices(
    rows: Sequence[dict[str, Any]],
    metric: str = "gap_to_optimum",
    task_keys: Sequence[str] = ("target_label", "repetition"),
    failed: float = math.inf,
) -> dict[str, dict[str, Scores]]:
    """``{condition: {method: Scores}}`` of ``metric`` (booleans as 0/1) over runs x tasks;
    the tasks of a condition are those every run of every method has. A failed episode
    scores ``failed`` (a non-finite metric ``inf``)."""
    cells: dict[str, dict[str, dict[str, dict[tuple, float]]]] = {}
    for row in rows:
        method, run = method_and_run(row["controller"])
        task = tuple(row.get(k) for k in task_keys)
        score = _score(row, metric, failed)
        if math.isnan(score):
            continue
        runs = cells.setdefault(row["condition"], {}).setdefault(method, {})
        runs.setdefault(run, {})[task] = score
    out: dict[str, dict[str, Scores]] = {}
    for condition, methods in cells.items():
        common = set.intersection(*(set(t) for r in methods.values() for t in r.values()))
        tasks = tuple(sorted(common, key=repr))
        if not tasks:
            continue
        out[condition] = {
            method: Scores(
                runs=tuple(sorted(runs, key=_run_order)),
                tasks=tasks,
                values=np.array(
                    [[runs[r][t] for t in tasks] for r in sorted(runs, key=_run_order)]
                ),
            )
            for method, runs in sorted(methods.items())
        }
    return out


def _run_order(run: str) -> tuple[int, str]:
    return (int(run), "") if run.isdigit() else (math.inf, run)  # type: ignore[return-value]


@contextlib.contextmanager
def _seeded(seed: int) -> Iterator[None]:
    state = np.random.get_state()
    np.random.seed(seed)
    try:
        yield
    finally:
        np.random.set_state(state)


def _estimate(scores: Scores, func, reps: int, seed: int) -> Estimate:
    with _seeded(seed), warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # inf - inf in percentiles: NaN
        point, interval = rly.get_interval_estimates(
            {"m": scores.values}, lambda s: np.array([func(s)]), reps=reps,
            confidence_interval_size=CONFIDENCE,
        )  # fmt: skip
    value = float(point["m"][0])
    low, high = (math.inf if math.isnan(b) else float(b) for b in interval["m"][:, 0])
    return Estimate(value, low, high, len(scores.runs), scores.episodes)


def iqm(scores: Scores, reps: int = 2000, seed: int = 0) -> Estimate:
    """Interquartile mean over all runs x tasks, stratified-bootstrap interval over runs."""
    return _estimate(scores, rlm.aggregate_iqm, reps, seed)


def rate(scores: Scores, reps: int = 2000, seed: int = 0) -> Estimate:
    """Mean of a 0/1 metric over runs x tasks, stratified-bootstrap interval over runs."""
    return _estimate(scores, rlm.aggregate_mean, reps, seed)


def probability_of_improvement(scores_x: np.ndarray, scores_y: np.ndarray) -> float:
    """rliable's ``probability_of_improvement`` (higher is better: per task the
    Mann-Whitney ``P(X > Y) + P(X = Y) / 2`` over all run pairs, averaged over tasks),
    computed by broadcasting: the same number, fast enough to bootstrap."""
    x, y = scores_x[:, None, :], scores_y[None, :, :]
    per_task = np.mean((x > y) + 0.5 * (x == y), axis=(0, 1))
    return float(np.mean(per_task))


def improvement(
    x: Scores, y: Scores, reps: int = 1000, seed: int = 0, lower_is_better: bool = True
) -> Estimate:
    """Probability that method ``x`` improves on ``y`` (a lower score, if
    ``lower_is_better``) on a random task, with an independent stratified bootstrap over
    each method's runs."""
    sign = -1.0 if lower_is_better else 1.0
    with _seeded(seed):
        point, interval = rly.get_interval_estimates(
            {"p": (sign * x.values, sign * y.values)}, probability_of_improvement, reps=reps,
            confidence_interval_size=CONFIDENCE,
        )  # fmt: skip
    low, high = np.ravel(interval["p"])
    return Estimate(float(point["p"]), float(low), float(high), len(x.runs) + len(y.runs))


def pairwise(
    methods: dict[str, Scores], reps: int = 1000, seed: int = 0
) -> dict[tuple[str, str], Estimate]:
    """:func:`improvement` for every ordered pair (one bootstrap per unordered pair; the
    reverse is its complement)."""
    out: dict[tuple[str, str], Estimate] = {}
    for a, b in itertools.combinations(sorted(methods), 2):
        est = improvement(methods[a], methods[b], reps, seed)
        out[a, b] = est
        out[b, a] = Estimate(1 - est.value, 1 - est.high, 1 - est.low, est.runs)
    return out


def profiles(
    methods: dict[str, Scores], taus: np.ndarray, reps: int = 1000, seed: int = 0
) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """Per method, the fraction of episodes with score <= tau at each ``taus`` and its
    95 % interval (rows low, high), by rliable's performance profile."""

    def below(scores: np.ndarray, tau_list: np.ndarray) -> np.ndarray:
        return np.mean(scores[..., None] <= np.asarray(tau_list), axis=(0, 1))

    with _seeded(seed):
        point, interval = rly.create_performance_profile(
            {m: s.values for m, s in methods.items()}, taus, custom_profile_func=below,
            reps=reps, confidence_interval_size=CONFIDENCE,
        )  # fmt: skip
    return {m: (point[m], interval[m]) for m in methods}


def curve_band(
    curves: Sequence[np.ndarray], reps: int = 500, seed: int = 0
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """IQM over runs at each step of equally long ``curves`` (one per run) and its 95 %
    interval: ``(iqm, low, high)``, each as long as the curves."""
    stack = np.asarray(curves, dtype=float)  # runs x steps

    def per_step(s: np.ndarray) -> np.ndarray:  # aggregate_iqm of each step's runs x 1 task
        return scipy.stats.trim_mean(s[:, 0, :], proportiontocut=0.25, axis=0)

    with _seeded(seed):
        point, interval = rly.get_interval_estimates(
            {"c": stack[:, None, :]}, per_step, reps=reps, confidence_interval_size=CONFIDENCE
        )
    return point["c"], interval["c"][0], interval["c"][1]
