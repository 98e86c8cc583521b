"""The result store's one resume rule, its layouts over the shipped folders, and Execution's
checks (one line each, naming what is accepted)."""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import pytest

from decentral.errors import ConfigError
from decentral.experiments.execution import Execution
from decentral.experiments.results import write_episode
from decentral.experiments.runner import run_jobs
from decentral.experiments.shipped import DATA_DIR
from decentral.experiments.store import EpisodeLayout, FolderLayout, ResultStore
from decentral.learned.algorithms.seeds import SeedJob, SeedLayout
from decentral.learned.policy.checkpoint import CHECKPOINT_DIR
from decentral.studies.observability.run import StudyLayout, StudyRun


@dataclass(frozen=True)
class Toy:
    """A job that succeeds or fails as told, and counts its runs in its folder."""

    name: str
    ok: bool = True

    @property
    def key(self) -> str:
        return self.name

    def run(self, scratch: str | None = None, report=None) -> dict:
        folder = Path(scratch) / self.name
        folder.mkdir(parents=True, exist_ok=True)
        runs = folder / "runs"
        runs.write_text(str(int(runs.read_text()) + 1 if runs.exists() else 1))
        return {"status": "ok" if self.ok else "failed", "reason": "" if self.ok else "told to"}

    def failed(self, reason: str) -> dict:
        return {"status": "failed", "reason": reason}


def _runs(root: Path, name: str) -> int:
    return int((root / name / "runs").read_text())


def test_kept_iff_on_disk_and_ok_or_failed_ones_kept(tmp_path):
    store = ResultStore(tmp_path, FolderLayout())
    jobs = [Toy("a"), Toy("b", ok=False), Toy("c")]
    first = run_jobs(jobs[:2], Execution(), store)
    assert [first[k]["status"] for k in ("a", "b")] == ["ok", "failed"]
    assert (tmp_path / "a" / "DONE").is_file() and (tmp_path / "b" / "FAILED").is_file()
    resume = store.split(jobs)
    assert set(resume.kept) == {"a", "b"} and [j.key for j in resume.todo] == ["c"]
    assert resume.kept["b"] == {"status": "failed", "reason": "told to"}
    retry = store.split(jobs, retry_failed=True)
    assert set(retry.kept) == {"a"} and [j.key for j in retry.todo] == ["b", "c"]
    assert retry.retried == 1
    seen: list[dict] = []
    run_jobs(jobs, Execution(), store, seen.append, retry_failed=True)
    assert seen[0] == {"skipped": 1, "total": 3, "finished": 1, "failed": 0, "retried": 1}
    assert [e["key"] for e in seen[1:]] == ["b", "c"]
    assert (_runs(tmp_path, "a"), _runs(tmp_path, "b"), _runs(tmp_path, "c")) == (1, 2, 1)


def test_a_failed_job_that_succeeds_loses_its_failed_marker(tmp_path):
    store = ResultStore(tmp_path, FolderLayout())
    run_jobs([Toy("a", ok=False)], Execution(), store)
    run_jobs([Toy("a")], Execution(), store, retry_failed=True)
    assert (tmp_path / "a" / "DONE").is_file() and not (tmp_path / "a" / "FAILED").exists()
    assert not list(tmp_path.rglob("*.tmp"))


def test_episodes_written_before_are_read_as_records(tmp_path):
    row = {"key": "k1", "status": "failed", "reason": "x", "timing": {"wall_time": 1.0}}
    write_episode(tmp_path, row)
    before = (tmp_path / "episodes" / "k1.json").read_bytes()
    store = ResultStore(tmp_path, EpisodeLayout())
    job = Toy("k1")
    assert store.load(job) == {"key": "k1", "status": "failed", "reason": "x"}
    assert store.split([job]).kept and not store.split([job], retry_failed=True).kept
    store.save(job, row)  # the same row again: the same bytes
    assert (tmp_path / "episodes" / "k1.json").read_bytes() == before


def test_the_shipped_study_runs_are_all_kept():
    for task in ("reach", "simple-spread", "pursuit"):
        shipped = DATA_DIR / "observability" / task
        config = json.loads((shipped / "provenance.json").read_text())["config"]
        jobs = [StudyRun(task, s, seed, config["steps"], config["evals"], config["eval_episodes"])
                for seed in config["seeds"] for s in config["settings"]]  # fmt: skip
        resume = ResultStore(shipped / "runs", StudyLayout()).split(jobs)
        assert not resume.todo, [j.key for j in resume.todo]
        first = jobs[0].folder(shipped / "runs") / "summary.json"
        assert resume.kept[jobs[0].key]["summary"] == json.loads(first.read_text())


def test_a_shipped_seed_in_its_run_folder_is_kept_and_another_budget_is_not(tmp_path):
    summary = json.loads((CHECKPOINT_DIR / "sarl" / "seed1.json").read_text())
    run = tmp_path / "sarl" / "seed1"  # the run folder the seed was shipped from
    run.mkdir(parents=True)
    # the shipped seeds predate PPOConfig.observation_set; today's run writes it (None)
    config = {**summary["config"], "observation_set": None}
    (run / "sarl.json").write_text(json.dumps({**summary, "config": config,
                                               "checkpoint": "sarl.pt"}))  # fmt: skip
    (run / "DONE").write_text(json.dumps(summary["done"]))
    options = {"total_steps": config["total_steps"], "eval_every": summary["eval_every"],
               "threads": config["threads"]}  # fmt: skip
    store = ResultStore(tmp_path, SeedLayout())
    record = store.load(SeedJob("sarl", 1, options))
    assert record is not None and record["status"] == "ok"
    assert record["checkpoint"] == str(run / "sarl.pt") and record["done"] == summary["done"]
    assert store.load(SeedJob("sarl", 1, {**options, "total_steps": 1000})) is None
    (run / "DONE").unlink()
    assert store.load(SeedJob("sarl", 1, options)) is None  # not finished


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"workers": -1}, r"--workers must be >= 1 \(0 = all cores\), got -1"),
        ({"workers": 1.5}, r"--workers must be a whole number"),
        ({"backend": "dask"}, r"unknown backend 'dask'; accepted: local, ray"),
        ({"address": "head:6379"}, r"is for the ray backend; add --backend ray"),
        ({"backend": "ray", "address": " "}, r"expected ray://HOST:PORT, HOST:PORT or auto"),
    ],
)
def test_execution_refuses_bad_input_in_one_line(kwargs, message):
    with pytest.raises(ConfigError, match=message) as error:
        Execution(**kwargs)
    assert "\n" not in str(error.value)


def test_execution_options_and_processes():
    ray = Execution("ray", 0, " ray://head:10001 ", ray_pip=False)
    assert ray.address == "ray://head:10001"
    assert ray.options() == {"address": "ray://head:10001", "pip": False}
    assert Execution().options() == {} and Execution(workers=4).processes(2) == 2
    assert Execution(workers=0).processes(1) == 1 and Execution(workers=3).processes(0) == 1
