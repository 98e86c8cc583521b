"""Many seeds of one algorithm: parse a seed spec, train every seed (as jobs of
:mod:`decentral.experiments.runner`: a local process pool or Ray) with one progress view,
ship finished runs into the checkpoint layout, and time each shipped seed to nominal
competence.

Training ``seeds`` into ``out`` writes ``out/<algo>/seed<N>/`` (what :func:`train` writes,
plus ``DONE``: wall time and ``competent_at``; ``FAILED`` with the reason if it failed); a
seed whose folder holds a ``DONE`` run of the same configuration is kept
(:class:`SeedLayout`), so an interrupted command resumes when run again: finished seeds
are kept, and a seed killed while training continues from its last resume checkpoint
(:mod:`decentral.learned.algorithms.train`; local backend: the seed trains in its folder).
Shipping copies such a folder into ``checkpoints/[<family>/]<algo>/seed<N>.pt|.json|_curve.csv``.
"""

from __future__ import annotations

import json
import re
import shutil
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from decentral.errors import ConfigError, DecentralError
from decentral.experiments.execution import Execution
from decentral.experiments.jobs import Report, one_line
from decentral.experiments.store import FolderLayout, Record
from decentral.learned.algorithms.ppo import ALGOS
from decentral.learned.algorithms.recipes import (
    BUDGET_OPTIONS,
    FAMILIES,
    RECIPES,
    Recipe,
    train_command,
)
from decentral.learned.algorithms.splits import ALGORITHMS
from decentral.learned.policy.checkpoint import CHECKPOINT_DIR, shipped_dir, shipped_seeds

#: the accepted ways of writing seeds, for error messages
SEED_FORMS = "a seed N, a range A-B or a list such as 1,3,7 (mixable: 1-3,7)"


def parse_seeds(text: str) -> list[int]:
    """``"1-5"`` -> ``[1, 2, 3, 4, 5]``; ``"1,3,7"`` -> ``[1, 3, 7]``; a ConfigError
    naming :data:`SEED_FORMS` otherwise (seeds are integers >= 0, each once)."""
    seeds: list[int] = []
    for part in str(text).split(","):
        match = re.fullmatch(r"\s*(\d+)\s*(?:-\s*(\d+)\s*)?", part)
        if not match or (match[2] is not None and int(match[2]) < int(match[1])):
            raise ConfigError(f"bad seed spec {text!r}; expected {SEED_FORMS}")
        low, high = int(match[1]), int(match[2] or match[1])
        seeds += [s for s in range(low, high + 1) if s not in seeds]
    return seeds


def seed_dir(out: str | Path, algo: str, seed: int) -> Path:
    return Path(out) / algo / f"seed{seed}"


#: :func:`train` arguments that are not :class:`PPOConfig` fields
_TRAIN_ARGUMENTS = ("total_steps", "train_under_faults", "eval_every", "stop_on_success",
                    "keep_best", "resume_every")  # fmt: skip
#: the fields of a seed's record that :func:`train_seeds` returns
_SUMMARY = ("seed", "steps", "train_time_s", "competent_at", "checkpoint")


def _config(algo: str, seed: int, options: dict[str, Any]) -> Any:
    """The :class:`PPOConfig` that ``options`` give for ``seed`` (a ConfigError if bad)."""
    from decentral.learned.algorithms.train import make_config

    overrides = {k: v for k, v in options.items() if k not in _TRAIN_ARGUMENTS}
    return make_config(algo, options.get("total_steps"), seed,
                       options.get("train_under_faults", False), **overrides)  # fmt: skip


def _check_resumable(root: Path, job: SeedJob) -> None:
    """A ConfigError if ``job``'s folder holds a resume checkpoint of other inputs."""
    import inspect

    from decentral.learned.algorithms.resume import load_resume
    from decentral.learned.algorithms.train import run_inputs, train

    defaults = {k: p.default for k, p in inspect.signature(train).parameters.items()}
    value = {k: job.options.get(k, defaults[k]) for k in ("eval_every", "keep_best")}
    inputs = run_inputs(_config(job.algo, job.seed, job.options), **value)
    load_resume(seed_dir(root, job.algo, job.seed), job.algo, inputs)


@dataclass(frozen=True)
class SeedJob:
    """One seed of ``algo`` trained with ``options`` (:func:`train`'s keyword arguments),
    a :class:`~decentral.experiments.jobs.Job` kept under ``<algo>/seed<N>``."""

    algo: str
    seed: int
    options: dict[str, Any] = field(default_factory=dict)

    @property
    def key(self) -> str:
        return f"{self.algo}/seed{self.seed}"

    def run(self, scratch: str | None = None, report: Report | None = None) -> Record:
        """Train into ``scratch/<algo>/seed<N>``; the record (``done``: what ``DONE``
        holds), or a failed one. Progress goes to ``report`` as steps done."""
        import torch

        from decentral.learned.algorithms.train import train

        torch.set_num_threads(1)
        total = self.options.get("total_steps")

        def on_update(steps: int, row: dict[str, float]) -> None:
            distance = float(row.get("final_distance_median", float("nan")))
            report.put((self.key, steps, total, f"d {distance:.3f} m"))

        try:
            started = time.time()
            summary = train(self.algo, seed_dir(scratch or ".", self.algo, self.seed),
                            seed=self.seed, progress=False,
                            on_update=on_update if report is not None else None,
                            **self.options)  # fmt: skip
        except Exception as exc:  # one seed's failure must not stop the others
            return self.failed(one_line(exc))
        done = {"wall": time.time() - started, "competent_at": summary["competent_at"]}
        return {"status": "ok", "reason": "", **{k: summary[k] for k in _SUMMARY}, "done": done}

    def failed(self, reason: str) -> Record:
        return {"status": "failed", "reason": reason, "seed": self.seed}


class SeedLayout(FolderLayout):
    """Training seeds in ``<algo>/seed<N>/``: done by ``DONE``, written last, when the
    folder's ``<algo>.json`` was trained with the job's configuration."""

    marker = "DONE"

    def ok_record(self, folder: Path, job: SeedJob) -> Record | None:
        from decentral.learned.policy.checkpoint import config_dict

        try:
            summary = json.loads((folder / f"{job.algo}.json").read_text())
            done = json.loads((folder / self.marker).read_text())
        except (OSError, ValueError):
            return None
        same = summary.get("config") == config_dict(_config(job.algo, job.seed, job.options))
        if not (same and summary.get("eval_every") == job.options.get("eval_every")):
            return None
        kept = {k: summary[k] for k in ("seed", "steps", "train_time_s")}
        kept["competent_at"] = summary.get("competent_at")  # None: never, or not measured
        checkpoint = str(folder / summary["checkpoint"])
        return {"status": "ok", "reason": "", **kept, "checkpoint": checkpoint, "done": done}

    def marker_text(self, record: Record) -> str:
        return json.dumps(record["done"])


def train_seeds(
    algo: str,
    seeds: Sequence[int],
    out: str | Path = "runs/seeds",
    workers: int = 0,
    backend: str = "local",
    address: str | None = None,
    progress: bool = True,
    ray_pip: bool = True,
    execution: Execution | None = None,
    **options: Any,
) -> list[dict[str, Any]]:
    """Train ``algo`` once per seed, ``workers`` at a time (0: all cores) on a local pool
    of spawned processes, or as Ray tasks (``backend="ray"``, a local Ray or the cluster
    at ``address``, whose nodes get decentral, and with ``ray_pip`` its pinned
    requirements, through Ray's runtime_env; each seed's folder comes back from the node
    that trained it); ``execution`` gives those four at once. One rich progress bar per
    seed. ``options`` go to :func:`train` (``total_steps``, ``eval_every``, ``reward``,
    PPOConfig fields). Returns a summary per seed, in seed order. A seed already trained
    into ``out`` with the same configuration is kept, not trained again; a seed that
    failed is trained again. Ctrl-C raises a KeyboardInterrupt with the counts of seeds
    kept and left to train (:func:`~decentral.errors.interrupted`), once the workers are
    stopped; a seed whose training raised is a DecentralError naming it, once the others
    are done."""
    from decentral.experiments.progress import Bars
    from decentral.experiments.runner import run_jobs
    from decentral.experiments.store import ResultStore

    ALGORITHMS.get(algo)  # unknown -> one-line error listing the algorithms
    execution = execution or Execution(backend, workers, address, ray_pip)
    for seed in seeds[:1]:
        _config(algo, seed, options)  # a bad option is one line before any seed trains
    jobs = [SeedJob(algo, s, options) for s in seeds]
    store = ResultStore(Path(out).resolve(), SeedLayout())
    for job in jobs:  # another configuration's half-trained seed: one line before any trains
        if store.load(job) is None:
            _check_resumable(store.root, job)
    labels = {job.key: f"{algo} seed {job.seed}" for job in jobs}
    with Bars(labels, enabled=progress) as view:
        records = run_jobs(jobs, execution, store, view, retry_failed=True)
    failed = [records[j.key] for j in jobs if records[j.key]["status"] != "ok"]
    if failed:
        raise DecentralError(
            f"{len(failed)} of {len(jobs)} seeds failed; seed {failed[0]['seed']}: "
            f"{failed[0]['reason']}"
        )
    return [{k: records[j.key][k] for k in _SUMMARY} for j in jobs]


# --- shipping ------------------------------------------------------------------------


def ship_run(
    run: str | Path,
    algo: str,
    seed: int,
    family: str | None = None,
    dest: str | Path = CHECKPOINT_DIR,
    provenance: dict[str, Any] | None = None,
    defaults: dict[str, Any] | None = None,
) -> list[Path]:
    """Copy a finished run folder (``<algo>.pt``, ``.json``, ``_curve.csv``, ``DONE``)
    into ``dest/[<family>/]<algo>/seed<N>.*``; the JSON gets the new file names, the
    ``DONE`` figures, ``provenance`` (merged into what training recorded) and the
    ``defaults`` fields it lacks."""
    run = Path(run)
    if not (run / "DONE").is_file():
        raise ConfigError(f"{run} has no DONE file: the run has not finished")
    folder = Path(dest) / family / algo if family else Path(dest) / algo
    folder.mkdir(parents=True, exist_ok=True)
    stem = f"seed{seed}"
    shutil.copyfile(run / f"{algo}.pt", folder / f"{stem}.pt")
    shutil.copyfile(run / f"{algo}_curve.csv", folder / f"{stem}_curve.csv")
    summary = json.loads((run / f"{algo}.json").read_text())
    summary.pop("curve_png", None)
    summary.update(checkpoint=f"{stem}.pt", curve_csv=f"{stem}_curve.csv", family=family)
    summary["done"] = json.loads((run / "DONE").read_text())
    summary["provenance"] = {**summary.get("provenance", {}), **(provenance or {})}
    for key, value in (defaults or {}).items():
        summary.setdefault(key, value)
    (folder / f"{stem}.json").write_text(json.dumps(summary, indent=1) + "\n")
    return [folder / f"{stem}{s}" for s in (".pt", ".json", "_curve.csv")]


def shipped_summaries(family: str | None = None) -> dict[str, list[dict[str, Any]]]:
    """Per algorithm, the JSON of every shipped seed (of ``family``), in seed order."""
    return {
        algo: [
            json.loads((shipped_dir(algo, family) / f"seed{s}.json").read_text())
            for s in shipped_seeds(algo, family)
        ]
        for algo in ALGOS
    }


__all__ = [
    "BUDGET_OPTIONS",
    "FAMILIES",
    "RECIPES",
    "SEED_FORMS",
    "Recipe",
    "parse_seeds",
    "ship_run",
    "shipped_summaries",
    "train_command",
    "train_seeds",
]
