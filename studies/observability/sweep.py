"""The observability sweep: how much must each agent see? (the paper's first experiment)

One job trains one observation *setting* with one seed and writes
``OUT/<task>/<setting>/seed<N>/`` (``curve.csv``, ``summary.json``, the policy); a job with
a ``summary.json`` is done, so an interrupted sweep resumes where it stopped. The tasks:

* ``simple-spread`` -- setting ``k``: each agent sees its k nearest agents (mpe2, N = 10);
* ``pursuit`` -- setting ``k``: each pursuer sees a k x k window (PettingZoo SISL);
* ``reach`` -- setting: an observation set of
  :data:`~decentral.control.observability.OBSERVABILITY_LADDER`; ``marl`` (MAPPO, one actor per
  agent) is trained on it, then evaluated in MuJoCo in nominal and under the faults.

The benchmark tasks train the discrete MAPPO of
:mod:`decentral.studies.observability.mappo` on a batched
task and are **evaluated on the real package** at evenly spaced points of training; their
learning curve is that evaluation's return (pursuit's on its tested twin: its package steps
at ~70 steps/s).
:func:`decentral.studies.observability.results.aggregate` turns the runs into curves
over seeds, the final-performance table and figures.
"""

from __future__ import annotations

import csv
import dataclasses
import json
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from decentral.errors import ConfigError, interrupted
from decentral.fingerprint import fingerprint
from decentral.studies.observability.catalogue import (
    REACH_CONDITIONS,
    Budget,
    SweepTask,
    get_task,
)
from decentral.studies.observability.results import write_rows


def parse_settings(task: SweepTask, text: str | None, quick: bool) -> tuple[Any, ...]:
    """``"2,4,8"`` (or the budget's default) checked against what ``task`` can take."""
    budget = task.quick if quick else task.full
    if text is None:
        for setting in budget.settings:
            task_config(task.name, setting)  # a missing package is named before any run
        return budget.settings
    items = [s.strip() for s in text.split(",") if s.strip()]
    if not items:
        raise ConfigError(f"--settings is empty; give e.g. {_example(task)}")
    settings: list[Any] = []
    for item in items:
        if task.name == "reach":
            from decentral.control.observability import get_observation_set

            get_observation_set(item)  # unknown -> one-line error naming the sets
            settings.append(item)
            continue
        try:
            value = int(item)
        except ValueError:
            raise ConfigError(
                f"setting {item!r} of {task.name} is not an integer {task.setting}; "
                f"give e.g. {_example(task)}"
            ) from None
        task_config(task.name, value)  # out of range -> the task's one-line error
        settings.append(value)
    return tuple(settings)


def _example(task: SweepTask) -> str:
    return ",".join(str(s) for s in task.full.settings)


def task_config(name: str, setting: Any) -> Any:
    """The task package's config for ``setting`` (a missing package names the extra)."""
    if name == "reach":
        return setting
    try:  # the task modules import their package lazily: ask for it up front
        if name == "simple-spread":
            import mpe2  # noqa: F401

            from decentral.studies.observability.tasks.simple_spread import SpreadConfig

            return SpreadConfig(k=int(setting))
        from pettingzoo.sisl.pursuit import pursuit_base  # noqa: F401 (needs pygame)

        from decentral.studies.observability.tasks.pursuit import PursuitConfig

        return PursuitConfig(obs_range=int(setting))
    except ImportError as exc:
        raise ConfigError(
            f"task {name!r} needs the package {exc.name!r}; install it with: "
            "pip install 'decentral[marl]'"
        ) from None


# --- one job -------------------------------------------------------------------------


@dataclass(frozen=True)
class Job:
    """One setting, one seed, trained into its own folder."""

    task: str
    setting: Any
    seed: int
    steps: int
    evals: int
    eval_episodes: int
    out: str

    @property
    def folder(self) -> Path:
        return Path(self.out) / self.task / str(self.setting) / f"seed{self.seed}"

    @property
    def done(self) -> bool:
        return (self.folder / "summary.json").is_file()


def jobs_for(
    task: SweepTask, settings: Sequence[Any], seeds: Sequence[int], budget: Budget, out: Path
) -> list[Job]:
    """Every (setting, seed), seeds outermost: a cut-short sweep has whole seeds."""
    return [
        Job(task.name, s, seed, budget.steps, budget.evals, budget.eval_episodes, str(out))
        for seed in seeds
        for s in settings
    ]


def run_job(job: Job, report: Any = None) -> dict[str, Any]:
    """Train and evaluate one job; write its folder; return its summary. ``report`` (a
    queue) receives ``(job key, fraction done, latest return)`` as training goes."""
    job.folder.mkdir(parents=True, exist_ok=True)
    started, trained_with = time.time(), _run_provenance()  # before: commits may follow
    summary = _reach_job(job, report) if job.task == "reach" else _marl_job(job, report)
    summary.update(
        task=job.task, setting=job.setting, seed=job.seed, steps=job.steps,
        wall_time=time.time() - started, provenance=trained_with,
    )  # fmt: skip
    partial = job.folder / "summary.json.tmp"
    partial.write_text(json.dumps(summary, indent=1, default=str))
    partial.replace(job.folder / "summary.json")  # whole or not there: a job is done by it
    return summary


def _run_provenance() -> dict[str, Any]:
    """What this run was trained with (its commit, versions, machine, time): a sweep resumed
    over several sessions mixes commits, so the aggregate's own provenance cannot say."""
    from decentral.experiments.provenance import provenance

    meta = provenance()
    meta.pop("config", None)
    meta["versions"] = {**meta["versions"], **_task_packages()}  # a copy: provenance's is cached
    return meta


def _task_packages() -> dict[str, str]:
    """The installed versions of the benchmark tasks' packages (and torch)."""
    import contextlib
    from importlib.metadata import PackageNotFoundError, version

    packages = {}
    for name in ("mpe2", "pettingzoo", "torch"):
        with contextlib.suppress(PackageNotFoundError):
            packages[name] = version(name)
    return packages


def training_commits(summaries: Sequence[dict[str, Any]]) -> dict[str, int]:
    """How many runs each commit trained (``"unrecorded"``: runs from before runs recorded
    their provenance)."""
    counts: dict[str, int] = {}
    for summary in summaries:
        commit = summary.get("provenance", {}).get("git_commit", "unrecorded")
        counts[commit] = counts.get(commit, 0) + 1
    return counts


def _run_job_safely(job: Job, report: Any = None) -> dict[str, Any]:
    """:func:`run_job`, with an exception returned as ``{"failed": one line}`` (what crosses
    a process boundary is then always plain data)."""
    try:
        return run_job(job, report)
    except Exception as exc:
        return {"failed": " ".join(f"{type(exc).__name__}: {exc}".split())}


def _key(job: Job) -> str:
    return f"{job.setting}/seed{job.seed}"


def _task_module(name: str) -> Any:
    if name == "simple-spread":
        from decentral.studies.observability.tasks import simple_spread

        return simple_spread
    from decentral.studies.observability.tasks import pursuit

    return pursuit


def _make_task(job: Job, num_envs: int, seed: int) -> Any:
    module, config = _task_module(job.task), task_config(job.task, job.setting)
    batched = module.BatchedSpread if job.task == "simple-spread" else module.VecPursuit
    return batched(config, num_envs, seed=seed)


def evaluate_twin(job: Job, policy: Any, episodes: int, seed: int) -> list[float]:
    """Each of ``episodes`` batched-twin environments (seeded ``seed``) runs one episode
    under ``policy``; their returns (the package's definition; the twin is tested equal to
    the package step for step)."""
    task = _make_task(job, episodes, seed)
    obs, _ = task.reset()
    returns: dict[int, float] = {}
    running = np.zeros(episodes)
    while len(returns) < episodes:
        out = task.step(policy.batch(obs))
        running += out.reward.double().mean(1).numpy()
        for e in np.flatnonzero(out.done.numpy()):
            returns.setdefault(int(e), float(running[e]))
        running[out.done.numpy()] = 0.0
        obs = out.obs
    return [returns[e] for e in range(episodes)]


def _eval_points(steps: int, evals: int) -> list[int]:
    """Training steps after which to evaluate: evenly spaced, the last at the end."""
    return [round(steps * (i + 1) / evals) for i in range(evals)]


def _marl_job(job: Job, report: Any) -> dict[str, Any]:
    from decentral.studies.observability.mappo import (
        MAPPOConfig,
        SharedActor,
        SharedPolicy,
        learn_task,
        save_policy,
    )

    spec = get_task(job.task)
    overrides = dict(spec.trainer)
    num_envs = int(overrides.pop("num_envs", 64))
    curve_on = overrides.pop("curve_on", "package")
    task = _make_task(job, num_envs, job.seed)
    config = task_config(job.task, job.setting)
    cfg = MAPPOConfig(seed=job.seed, total_steps=job.steps, threads=1, **overrides)
    points = _eval_points(job.steps, job.evals)
    rows: list[dict[str, Any]] = []
    eval_seed = 10_000 + job.seed  # evaluation episodes never reuse training seeds

    def evaluation(actor: SharedActor, rms, on: str) -> list[float]:
        policy = SharedPolicy(actor, rms.mean, rms.var, cfg, seed=eval_seed)
        if on == "twin":
            return evaluate_twin(job, policy, job.eval_episodes, eval_seed)
        return _task_module(job.task).evaluate_package(policy, config, job.eval_episodes, eval_seed)

    last: dict[str, Any] = {}  # the latest curve evaluation: (step, returns)

    def callback(partial, row) -> bool:
        record = {"step": row["step"], "train_return": row["episode_return"]}
        if points and row["step"] >= points[0]:
            while points and row["step"] >= points[0]:
                points.pop(0)
            last.update(
                step=row["step"], returns=evaluation(partial.actor, partial.obs_rms, curve_on)
            )
            mean = float(np.mean(last["returns"]))
            record["eval_return"] = mean
            if report is not None:
                report.put((_key(job), row["step"] / job.steps, mean))
        rows.append(record)
        return False

    result = learn_task(task, cfg, callback)
    if curve_on == "package" and last.get("step") == result.steps:
        final_returns = last["returns"]  # the curve's last point is that evaluation already
    else:
        final_returns = evaluation(result.actor, result.obs_rms, "package")
    rows[-1]["package_return"] = float(np.mean(final_returns))
    columns = ("step", "train_return", "eval_return", "package_return")
    write_rows(job.folder / "curve.csv", rows, columns)
    save_policy(result, job.folder / "policy.pt", {"task": job.task, "setting": job.setting})
    return {
        "final_return": float(np.mean(final_returns)),
        "final_returns": final_returns,
        "final_return_on": "package",
        "curve_on": curve_on,
        "last_curve_return": rows[-1].get("eval_return"),
        "train_time": result.wall_time,
        "env_steps": result.steps,
        "config": {"mappo": _plain(cfg), "task": _plain(config)},
        "inputs_fingerprint": fingerprint(
            {"mappo": _plain(cfg), "task": _plain(config), "packages": _task_packages()}
        ),
    }


def _reach_job(job: Job, report: Any) -> dict[str, Any]:
    from decentral.learned.algorithms.train import train

    def on_update(steps: int, row: dict[str, float]) -> None:
        if report is not None:
            report.put((_key(job), steps / job.steps, row["final_distance_median"]))

    summary = train(
        "marl-partial", out_dir=job.folder, total_steps=job.steps, seed=job.seed,
        eval_every=reach_eval_every(job.steps, job.evals), progress=False, threads=1,
        observation_set=job.setting, on_update=on_update,
    )  # fmt: skip
    return evaluate_reach(job.folder, job.setting, job.eval_episodes, summary)


def reach_eval_every(steps: int, evals: int) -> int:
    """MuJoCo evaluations every ``steps / evals``, rounded down to 10 k steps (4.01 M / 8
    gives the shipped seeds' 500 k)."""
    return max(1, steps // evals // 10_000 * 10_000)


def evaluate_reach(
    folder: Path, setting: str, targets: int, train_summary: dict[str, Any]
) -> dict[str, Any]:
    """The MuJoCo figures of ``folder/marl-partial.pt`` under :data:`REACH_CONDITIONS` on
    p1-p3 plus ``targets - 3`` random targets (seed 1)."""
    from decentral.learned.policy.controller import load_controllers
    from decentral.learned.policy.evaluate import eval_targets, evaluate

    controllers = load_controllers(folder / "marl-partial.pt", label=f"marl[{setting}]")
    chosen = eval_targets(random_targets=targets - 3, seed=1)
    figures = {c: evaluate(controllers, c, chosen) for c in REACH_CONDITIONS}
    return {
        "gap_to_optimum": {c: f["gap_to_optimum"] for c, f in figures.items()},
        "final_distance": {c: f["final_distance"] for c, f in figures.items()},
        "success": {c: f["success"] for c, f in figures.items()},
        "train_summary": train_summary,
    }


def classical_ladder(
    settings: Sequence[str], targets: int = 10, controller: str = "ikpi-decentralized"
) -> list[dict[str, Any]]:
    """The classical decentralized pair on each rung: its controllers told to observe the
    rung's set (they read only the signals they need, so a rung that has those gives the
    same numbers; one that lacks one fails every episode, reported as not applicable)."""
    from decentral.control.interface import Team
    from decentral.control.specs import build_team
    from decentral.episode.runner import run_episode
    from decentral.learned.policy.evaluate import eval_targets, evaluate

    chosen = eval_targets(random_targets=targets - 3, seed=1)
    rows = []
    for setting in settings:
        controllers = build_team(controller).controllers
        for c in controllers:
            c.observation_set = setting
        probe = run_episode(Team(controllers), chosen["p1"], "nominal", duration=0.2)
        row: dict[str, Any] = {"setting": setting, "controller": controller}
        if probe.status == "failed":
            row["applies"] = f"no: {probe.reason}"
            rows.append(row)
            continue
        row["applies"] = "yes"
        for c in REACH_CONDITIONS:
            gaps = evaluate(controllers, c, chosen)["gap_to_optimum"]
            row[f"{c}_gap_mm"] = 1000 * float(np.median(list(gaps.values())))
        rows.append(row)
    return rows


def _plain(obj: Any) -> Any:
    return json.loads(json.dumps(dataclasses.asdict(obj), default=str))


def write_table(path: Path, rows: list[dict[str, Any]]) -> Path:
    """Rows with possibly different keys as one CSV (columns in first-seen order)."""
    columns = list(dict.fromkeys(k for r in rows for k in r))
    write_rows(path, rows, columns)
    return path


# --- running many ----------------------------------------------------------------------


def run_jobs(
    jobs: Sequence[Job],
    workers: int = 1,
    backend: str = "local",
    address: str | None = None,
    progress: bool = True,
    ray_pip: bool = True,
) -> dict[str, dict[str, Any]]:
    """Run the jobs not yet done (``workers`` at a time, locally or on Ray: on a cluster
    the nodes get decentral, and with ``ray_pip`` its pinned requirements, through Ray's
    runtime_env, and each job's folder comes back from the node that ran it); one failing
    job is recorded in its folder (``FAILED``) and never stops the others. Ctrl-C raises a
    KeyboardInterrupt with the counts of jobs done and left
    (:func:`~decentral.errors.interrupted`), once the workers are stopped."""
    from decentral.experiments.backends import check_backend

    todo = [j for j in jobs if not j.done]
    check_backend(backend)
    results: dict[str, dict[str, Any]] = {}
    if not todo:
        return results
    with _Progress([_key(j) for j in todo], progress) as view:
        try:
            if backend == "ray":
                _on_ray(todo, workers, address, view, results, ray_pip)
            else:
                _on_pool(todo, workers, view, results)
        except KeyboardInterrupt:
            kept = sum(j.done for j in jobs)
            raise interrupted(kept, len(jobs) - kept) from None
    return results


def _record(job: Job, outcome: dict[str, Any] | BaseException, results: dict) -> None:
    if isinstance(outcome, BaseException):
        outcome = {"failed": " ".join(f"{type(outcome).__name__}: {outcome}".split())}
    if "failed" in outcome:
        job.folder.mkdir(parents=True, exist_ok=True)
        text = outcome["failed"]
        (job.folder / "FAILED").write_text(text + "\n")
        results[_key(job)] = {"failed": text}
    else:
        (job.folder / "FAILED").unlink(missing_ok=True)
        results[_key(job)] = outcome


def _on_pool(todo: Sequence[Job], workers: int, view: _Progress, results: dict) -> None:
    from concurrent.futures import FIRST_COMPLETED, wait

    from decentral.experiments.backends.local import spawn_manager, spawn_pool, submit_all

    with spawn_manager() as manager, spawn_pool(workers) as pool:
        report = manager.Queue()
        pending = submit_all(pool, _run_job_safely, todo, report)
        while pending:
            done, _ = wait(pending, timeout=0.5, return_when=FIRST_COMPLETED)
            view.drain(report)
            for future in done:
                job = pending.pop(future)
                try:
                    _record(job, future.result(), results)
                except Exception as exc:  # the job raised, or its worker died
                    _record(job, exc, results)
                view.finish(_key(job), "failed" if "failed" in results[_key(job)] else "done")


def _on_ray(todo, workers, address, view, results, pip=True) -> None:
    from decentral.experiments.backends.ray import bring_back, in_scratch, session

    extras = ("marl",) if any(j.task != "reach" for j in todo) else ()  # mpe2, pygame
    with session([], workers, address, pip, extras) as ray:
        from ray.util.queue import Queue

        report = Queue()
        task = ray.remote(num_cpus=1, max_retries=0)(in_scratch)
        pending = {task.remote(_job_into, j, report): j for j in todo}
        while pending:
            done, _ = ray.wait(list(pending), num_returns=1, timeout=0.5)
            view.drain(report)
            for ref in done:
                job = pending.pop(ref)
                try:
                    _record(job, bring_back(ray.get(ref), job.out), results)
                except Exception as exc:
                    _record(job, exc, results)
                view.finish(_key(job), "failed" if "failed" in results[_key(job)] else "done")


def _job_into(folder: str, job: Job, report: Any) -> dict[str, Any]:
    """:func:`_run_job_safely` writing into ``folder`` instead of ``job.out``."""
    return _run_job_safely(dataclasses.replace(job, out=folder), report)


class _Progress:
    """One rich progress bar per job (nothing when disabled)."""

    def __init__(self, keys: Sequence[str], enabled: bool) -> None:
        self.keys, self.enabled, self.tasks = list(keys), enabled, {}

    def __enter__(self) -> _Progress:
        if self.enabled:
            from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn

            self.bar = Progress(
                TextColumn("[bold]{task.description}"), BarColumn(),
                TextColumn("{task.percentage:>3.0f} %"), TextColumn("{task.fields[info]}"),
                TimeElapsedColumn(),
            )  # fmt: skip
            self.bar.__enter__()
            for key in self.keys:
                self.tasks[key] = self.bar.add_task(key, total=1.0, info="queued")
        return self

    def drain(self, report: Any) -> None:
        while True:
            try:
                key, fraction, latest = report.get(block=False)
            except Exception:  # queue.Empty, or Ray's own Empty
                return
            if self.enabled and key in self.tasks:
                self.bar.update(self.tasks[key], completed=fraction, info=f"latest {latest:.3g}")

    def finish(self, key: str, info: str) -> None:
        if self.enabled:
            self.bar.update(self.tasks[key], completed=1.0, info=info)

    def __exit__(self, *exc: Any) -> None:
        if self.enabled:
            self.bar.__exit__(*exc)


# --- the whole sweep -------------------------------------------------------------------


def run_sweep(
    task: str,
    settings: str | None = None,
    seeds: str | None = None,
    steps: int | None = None,
    evals: int | None = None,
    eval_episodes: int | None = None,
    workers: int = 0,
    backend: str = "local",
    address: str | None = None,
    out: str | Path = "runs/observability",
    quick: bool = False,
    progress: bool = True,
    say: Any = print,
    ray_pip: bool = True,
) -> dict[str, Any]:
    """``decentral bench observability``: check the options, run the runs not yet done,
    aggregate, write provenance. Returns the final table's ``rows``, the ``failed`` runs
    and the ``files`` written (plus ``classical``, the classical pair's table, for reach)."""
    import os

    from decentral.experiments.provenance import provenance
    from decentral.experiments.storage import prepare_output_dir
    from decentral.experiments.sweep import backend_options
    from decentral.learned.algorithms.seeds import parse_seeds
    from decentral.studies.observability import results as obs_results

    spec = get_task(task)
    default = spec.quick if quick else spec.full
    chosen = parse_settings(spec, settings, quick)
    seed_list = tuple(parse_seeds(seeds)) if seeds is not None else default.seeds
    for name, value in (("--steps", steps), ("--evals", evals), ("--eval-episodes", eval_episodes)):
        if value is not None and value < 1:
            raise ConfigError(f"{name} must be >= 1, got {value}")
    if task == "reach" and eval_episodes is not None and eval_episodes < 4:
        raise ConfigError(
            f"--eval-episodes for reach must be >= 4 (p1-p3 + random), got {eval_episodes}"
        )
    if workers < 0:
        raise ConfigError(f"--workers must be >= 1 (0 = all cores), got {workers}")
    backend_options(backend, address, ray_pip)  # a known backend; an address needs ray
    budget = Budget(
        chosen, seed_list, steps or default.steps, evals or default.evals,
        eval_episodes or default.eval_episodes,
    )  # fmt: skip
    out = Path(out)
    folder = prepare_output_dir(out / spec.name)
    jobs = jobs_for(spec, chosen, seed_list, budget, out)
    done = sum(j.done for j in jobs)
    if done:
        say(f"resuming: {done} of {len(jobs)} runs already in {folder}/")
    results = run_jobs(jobs, workers or os.cpu_count() or 1, backend, address, progress, ray_pip)
    table = obs_results.aggregate(out, spec.name, chosen)
    files = ["final.csv", "curves.csv", "curves.png"]
    answer: dict[str, Any] = {"rows": table["rows"]}
    if spec.name == "reach":
        answer["classical"] = _classical_table(folder / "classical.csv", chosen, budget, say)
        files += ["robustness.png", "classical.csv"]
    meta = provenance(
        packages=_task_packages(), task=spec.name, settings=list(chosen), seeds=list(seed_list),
        steps=budget.steps, evals=budget.evals, eval_episodes=budget.eval_episodes,
        trainer=spec.trainer, quick=quick, backend=backend,
        training_commits=training_commits(table["summaries"]),  # the runs aggregated
    )  # fmt: skip
    (folder / "provenance.json").write_text(json.dumps(meta, indent=1, default=str))
    answer["failed"] = {k: v["failed"] for k, v in results.items() if "failed" in v}
    answer["files"] = [*files, "provenance.json"]
    return answer


def _classical_table(path: Path, settings: Sequence[str], budget: Budget, say: Any) -> str:
    """The classical pair on the rungs (:func:`classical_ladder`); rungs already in ``path``
    are kept, only new ones are run. Returns the chosen rungs' rows as CSV text."""
    known: dict[str, dict[str, Any]] = {}
    if path.is_file():
        with path.open() as f:
            known = {r["setting"]: r for r in csv.DictReader(f)}
    missing = [s for s in settings if s not in known]
    if missing:
        say(f"the classical decentralized pair (ikpi-decentralized) on {', '.join(missing)} ...")
        known.update({r["setting"]: r for r in classical_ladder(missing, budget.eval_episodes)})
        write_table(path, list(known.values()))
    import io

    rows = [known[s] for s in settings]
    text = io.StringIO()
    writer = csv.DictWriter(text, fieldnames=list(dict.fromkeys(k for r in rows for k in r)))
    writer.writeheader()
    writer.writerows(rows)
    return text.getvalue()
