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
* :func:`run_iqm` / :func:`run_mean` -- each run's own aggregate over its tasks;
* :func:`iqm` -- the mean over runs of each run's IQM, with a 95 % interval over runs;
* :func:`rate` -- the mean of a 0/1 metric (``diverged``, ``success``), same interval;
* :func:`degradation` -- each run's IQM under a condition minus the same run's in nominal,
  averaged over runs, same interval (paired by run);
* :func:`improvement` -- probability of improvement ``P(X < Y)`` for lower-is-better
  scores, per pair, with intervals over runs;
* :func:`profiles` -- performance profiles: fraction of episodes with score <= tau;
* :func:`curve_band` -- a learning-curve IQM over runs with its interval per step.

**The run is the unit.** The tasks are episodes of the same few trained policies, so the
episodes of one run are not independent draws: a bootstrap that resamples runs
independently per task (rliable's stratified bootstrap over a runs x tasks matrix) mixes
the seeds across tasks and gives intervals 2-3x too narrow when the seeds differ. Here
every estimate first aggregates each run over its tasks, then bootstraps over whole runs:
rliable's ``get_interval_estimates`` over a ``(runs x 1)`` matrix of run aggregates (one
stratum: resampling its rows is resampling whole runs), percentile intervals. Whole-run
rather than hierarchical (runs, then episodes within runs): a run's aggregate already
carries its episodes' noise, and resampling them again adds that within-run variance a
second time (a conservative interval); the quantity asked about is what a new seed of the
method would do, whose sampling unit is the seed. A plain percentile interval over ``n``
runs is too narrow for small ``n`` (its spread is the runs' with divisor ``n``, and a
normal rather than Student quantile); :func:`expanded_size` widens it as Hesterberg's
*expanded percentile* interval does. Even so, nothing rescues 3 runs (the interval is
then their range, which covers the truth ~3/4 of the time); the report says so for a
method with fewer than :data:`FEW_RUNS` runs.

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

from decentral.control.specs import split_run
from decentral.episode.metrics import OPTIMUM_METRICS, unknown_optimum

#: the interval estimates' coverage
CONFIDENCE = 0.95
#: fewer runs than this: the report warns that the interval over runs is unreliable
FEW_RUNS = 5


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


def run_iqm(values: np.ndarray) -> np.ndarray:
    """Each run's interquartile mean over its tasks (``values[run, task]`` -> ``[run]``);
    a failed episode (``inf``) in a run's top quarter is trimmed, more make it ``inf``."""
    with warnings.catch_warnings(), np.errstate(invalid="ignore"):
        warnings.simplefilter("ignore", RuntimeWarning)
        return np.atleast_1d(scipy.stats.trim_mean(values, proportiontocut=0.25, axis=1))


def run_mean(values: np.ndarray) -> np.ndarray:
    """Each run's mean over its tasks (a 0/1 metric: the run's rate)."""
    return np.mean(values, axis=1)


def expanded_size(runs: int, confidence: float = CONFIDENCE) -> float:
    """The percentile interval's size over ``runs`` runs that gives ``confidence``:
    Hesterberg's expanded percentile interval (Hesterberg 2015, "What teachers should
    know about the bootstrap"): the normal quantile ``sqrt(n / (n - 1)) t_{n-1}``, so
    that 10 runs take the 98.3 % percentile interval for a 95 % one."""
    if runs < 2:
        return confidence
    t = scipy.stats.t.ppf(0.5 + confidence / 2, runs - 1)
    size = 1 - 2 * scipy.stats.norm.cdf(-math.sqrt(runs / (runs - 1)) * t)
    return float(min(size, 1 - 1e-9))  # 2 runs: their range (arch wants size < 1)


def _mean_over_runs(s: np.ndarray) -> np.ndarray:
    return np.array([np.mean(s)])


def over_runs(per_run: np.ndarray, reps: int = 2000, seed: int = 0) -> Estimate:
    """The mean of the run aggregates ``per_run`` with a whole-run bootstrap interval:
    rliable's interval estimate over the ``(runs x 1)`` matrix (one stratum, so its rows,
    the runs, are resampled whole), expanded (:func:`expanded_size`)."""
    per_run = np.asarray(per_run, dtype=float)
    with _seeded(seed), warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # inf - inf in percentiles: NaN
        point, interval = rly.get_interval_estimates(
            {"m": per_run[:, None]}, _mean_over_runs, reps=reps,
            confidence_interval_size=expanded_size(len(per_run)),
        )  # fmt: skip
    value = float(point["m"][0])
    low, high = (math.inf if math.isnan(b) else float(b) for b in interval["m"][:, 0])
    return Estimate(value, low, high, len(per_run))


def _estimate(scores: Scores, per_run, reps: int, seed: int) -> Estimate:
    est = over_runs(per_run(scores.values), reps, seed)
    return dataclasses.replace(est, episodes=scores.episodes)


def iqm(scores: Scores, reps: int = 2000, seed: int = 0) -> Estimate:
    """Mean over runs of each run's IQM over its tasks, whole-run bootstrap interval."""
    return _estimate(scores, run_iqm, reps, seed)


def rate(scores: Scores, reps: int = 2000, seed: int = 0) -> Estimate:
    """Mean of a 0/1 metric (each run's rate, averaged over runs), whole-run interval."""
    return _estimate(scores, run_mean, reps, seed)


def degradation(
    scores: Scores, nominal: Scores, reps: int = 2000, seed: int = 0
) -> Estimate | None:
    """Per run, its IQM under ``scores``' condition minus the same run's IQM in nominal,
    averaged over the runs both have, whole-run bootstrap interval (paired by run: a
    seed's nominal skill cancels); None when no run is in both."""
    common = [r for r in scores.runs if r in nominal.runs]
    if not common:
        return None
    fault = dict(zip(scores.runs, run_iqm(scores.values), strict=True))
    base = dict(zip(nominal.runs, run_iqm(nominal.values), strict=True))
    with np.errstate(invalid="ignore"):
        diff = np.array([fault[r] - base[r] for r in common])
    diff = np.where(np.isnan(diff), math.inf, diff)  # inf - inf: both failed, unknown
    est = over_runs(diff, reps, seed)
    return dataclasses.replace(est, episodes=len(common) * len(scores.tasks))


def probability_of_improvement(scores_x: np.ndarray, scores_y: np.ndarray) -> float:
    """rliable's ``probability_of_improvement`` (higher is better: per task the
    Mann-Whitney ``P(X > Y) + P(X = Y) / 2`` over all run pairs, averaged over tasks),
    computed by broadcasting: the same number, fast enough to bootstrap."""
    x, y = scores_x[:, None, :], scores_y[None, :, :]
    per_task = np.mean((x > y) + 0.5 * (x == y), axis=(0, 1))
    return float(np.mean(per_task))


def run_pairs(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """``P[i, j]``: the probability that run ``i`` of ``x`` scores higher than run ``j`` of
    ``y`` on a random task (ties 1/2); its mean is :func:`probability_of_improvement`."""
    a, b = x[:, None, :], y[None, :, :]
    return np.mean((a > b) + 0.5 * (a == b), axis=2)


def improvement(
    x: Scores, y: Scores, reps: int = 1000, seed: int = 0, lower_is_better: bool = True
) -> Estimate:
    """Probability that method ``x`` improves on ``y`` (a lower score, if
    ``lower_is_better``) on a random task: the mean over run pairs of :func:`run_pairs`
    (rliable's estimator), with a whole-run bootstrap of each method's runs (rliable's
    interval estimate over the ``(runs x 1)`` matrices of run indices, expanded by the
    smaller method's runs)."""
    sign = -1.0 if lower_is_better else 1.0
    pairs = run_pairs(sign * x.values, sign * y.values)

    def mean_of_pairs(i: np.ndarray, j: np.ndarray) -> float:
        return float(np.mean(pairs[np.ix_(i[:, 0].astype(int), j[:, 0].astype(int))]))

    index_x = np.arange(len(x.runs), dtype=float)[:, None]
    index_y = np.arange(len(y.runs), dtype=float)[:, None]
    with _seeded(seed):
        point, interval = rly.get_interval_estimates(
            {"p": (index_x, index_y)}, mean_of_pairs, reps=reps,
            confidence_interval_size=expanded_size(min(len(x.runs), len(y.runs))),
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
    """Per method, the fraction of episodes with score <= tau at each ``taus`` (each run's
    fraction, averaged over runs) and its pointwise 95 % interval over runs (rows low,
    high): rliable's interval estimate over the ``(runs x taus)`` matrix of run fractions,
    each tau a stratum of whole runs."""
    taus = np.asarray(taus, dtype=float)
    out = {}
    for method, scores in methods.items():
        fractions = np.mean(scores.values[..., None] <= taus, axis=1)  # runs x taus
        with _seeded(seed):
            point, interval = rly.get_interval_estimates(
                {"m": fractions}, lambda s: np.mean(s, axis=0), reps=reps,
                confidence_interval_size=expanded_size(len(scores.runs)),
            )  # fmt: skip
        out[method] = (point["m"], interval["m"])
    return out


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
