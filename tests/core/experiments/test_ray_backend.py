"""The Ray backend gives the records the jobs give, delivered to ``finish`` in the driver."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np
import pytest

from decentral.errors import ConfigError
from decentral.experiments.backends.ray import _pins, bring_back, in_scratch
from decentral.experiments.backends.ray import run_jobs as run_jobs_ray
from decentral.experiments.jobs import EpisodeJob, run_spec
from decentral.experiments.scenario import parse_scenario

SCENARIO = """
name = "ray-tiny"
controllers = ["ikpi-centralized"]
targets = ["p1", "p2"]
duration = 2.0
"""


def test_ray_rows_match_run_spec():
    pytest.importorskip("ray", reason="ray is not installed (pip install 'decentral[ray]')")
    specs = parse_scenario(SCENARIO).episodes()
    rows: list[dict] = []
    run_jobs_ray([EpisodeJob(s) for s in specs], lambda job, row: rows.append(row), workers=2)
    assert sorted(r["key"] for r in rows) == sorted(s.key for s in specs)
    for row in rows:
        direct = run_spec(next(s for s in specs if s.key == row["key"]))
        assert row["status"] == direct["status"] == "ok"
        np.testing.assert_equal(row["metrics"], direct["metrics"])  # NaN == NaN here
        assert row["distance"] == direct["distance"]
    import ray

    assert not ray.is_initialized()  # the local Ray it started is shut down


def test_missing_ray_is_a_config_error(monkeypatch):
    monkeypatch.setitem(sys.modules, "ray", None)  # import ray -> ImportError
    specs = parse_scenario(SCENARIO).episodes()
    with pytest.raises(ConfigError, match=r"ray is not installed; pip install 'decentral\[ray\]'"):
        run_jobs_ray([EpisodeJob(s) for s in specs], lambda job, row: None)


def test_no_specs_needs_no_ray(monkeypatch):
    monkeypatch.setitem(sys.modules, "ray", None)
    run_jobs_ray([], lambda job, row: None)


def _write_a_run(folder: str, name: str) -> dict:
    """A job as a worker runs it: files in its folder, paths to them in its answer."""
    run = Path(folder) / name / "seed1"
    run.mkdir(parents=True)
    (run / "policy.pt").write_bytes(b"\x80\x04" + folder.encode() + b"\xff")  # not text
    (run / "summary.json").write_text(json.dumps({"checkpoint": str(run / "policy.pt")}))
    return {"checkpoint": str(run / "policy.pt"), "steps": [1, 2]}


def test_a_workers_files_come_back_under_the_drivers_folder(tmp_path):
    answer = in_scratch(_write_a_run, "sarl")
    result, scratch, files = answer
    assert not Path(scratch).exists(), "the worker's scratch folder is removed"
    assert sorted(files) == ["sarl/seed1/policy.pt", "sarl/seed1/summary.json"]
    assert result["checkpoint"].startswith(scratch)

    out = tmp_path / "runs"
    back = bring_back(answer, out)
    checkpoint = out / "sarl" / "seed1" / "policy.pt"
    assert back == {"checkpoint": str(checkpoint), "steps": [1, 2]}
    summary = json.loads((out / "sarl" / "seed1" / "summary.json").read_text())
    assert summary["checkpoint"] == str(checkpoint)  # text files name the driver's folder
    assert checkpoint.read_bytes() == files["sarl/seed1/policy.pt"]  # binary files unchanged


def test_pins_include_the_named_extras_only():
    from importlib.metadata import distribution

    pins = {p.split("==")[0].lower() for p in _pins([distribution("decentral")])}
    with_marl = {p.split("==")[0].lower() for p in _pins([distribution("decentral")], ["marl"])}
    assert "numpy" in pins and "mpe2" not in pins and "pytest" not in pins
    assert with_marl - pins == {"mpe2", "pygame-ce"}
