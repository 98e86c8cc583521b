"""Every shipped result matches today's code: the tables are what their episodes give, the
inputs are the recorded ones, and a seeded sample re-run gives the recorded numbers."""

from __future__ import annotations

import json
import shutil

import pytest

from decentral.experiments import shipped

pytestmark = pytest.mark.skipif(
    not shipped.DATA_DIR.is_dir(), reason="the shipped results live in a source checkout"
)


def _say(name: str, problems: list[str], command: str) -> str:
    return f"shipped {name} no longer matches today's code: {'; '.join(problems)}; " + (
        f"regenerate it with: {command}"
    )


@pytest.mark.parametrize("name", sorted(shipped.TABLES))
def test_a_shipped_table_is_todays(name):
    table = shipped.TABLES[name]
    problems = shipped.check_table(table, sample=1, seed=0)
    assert not problems, _say(name, problems, table.regenerate)


@pytest.mark.parametrize("name", sorted(shipped.plugin_results()))
def test_a_plugins_shipped_result_is_todays_or_declared_stale(name):
    item = shipped.plugin_results()[name]
    problems = item.check(1, 0)
    if item.stale:  # strict: once it is made again, its stale mark must go
        assert problems, f"{name} is marked stale ({item.stale}) but matches: drop the mark"
    else:
        assert not problems, _say(name, problems, item.regenerate)


@pytest.fixture
def copied(tmp_path):
    """robustness' three files, copied where a test may edit them."""
    table = shipped.TABLES["robustness"]
    for suffix in (".csv", ".episodes.csv", ".provenance.json"):
        shutil.copy(table.path(suffix), table.path(suffix, tmp_path))
    return table, tmp_path


def test_a_hand_edited_table_fails_the_check(copied):
    table, data = copied
    assert shipped.check_table(table, sample=0, data=data) == []
    path = table.path(".csv", data)
    lines = path.read_text().splitlines(keepends=True)
    cells = lines[3].split(",")
    cells[7] = f"{float(cells[7]) + 0.001:.5f}"  # gap_mean, one row
    lines[3] = ",".join(cells)
    path.write_text("".join(lines))
    problems = shipped.check_table(table, sample=0, data=data)
    assert problems == ["robustness.csv line 4 is not what its episodes give"]


def test_an_edited_episode_fails_the_rerun(copied):
    table, data = copied
    import pandas as pd

    episodes = pd.read_csv(table.path(".episodes.csv", data), keep_default_na=True)
    episodes["gap_to_optimum"] += 0.01  # whichever the sample draws: recorded numbers moved
    episodes["side"] = episodes["side"].fillna("")
    table.path(".episodes.csv", data).write_text(episodes.to_csv(index=False))
    problems = shipped.check_table(table, sample=1, data=data)
    assert any("gap_to_optimum is" in p for p in problems), problems


def test_changed_inputs_fail_the_check(copied):
    table, data = copied
    path = table.path(".provenance.json", data)
    record = json.loads(path.read_text())
    record["fingerprint"] = "0" * 16
    path.write_text(json.dumps(record))
    problems = shipped.check_table(table, sample=0, data=data)
    assert problems == ["robustness: its sweeps' scenario, targets or conditions changed"]


def test_every_table_records_its_commit_and_the_command_that_makes_it():
    for table in shipped.TABLES.values():
        record = json.loads(table.path(".provenance.json").read_text())
        assert len(record["git_commit"]) == 40
        assert record["command"] == f"decentral bench regenerate --only {table.name}"
        assert [s["folder"] for s in record["sweeps"]] == [s.folder for s in table.sweeps]


def _decentral(*args: str):
    import subprocess
    import sys
    from pathlib import Path

    exe = Path(sys.executable).with_name("decentral")
    return subprocess.run([str(exe), *args], capture_output=True, text=True, timeout=300)


def test_the_command_reports_a_declared_stale_result_without_failing(monkeypatch, capsys):
    from cli_helpers import run_cli

    def result(name: str, stale: str) -> shipped.Shipped:
        return shipped.Shipped(name, "a test result", "make it again",
                               check=lambda sample, seed: ["x moved"], stale=stale)  # fmt: skip

    plugins = {"known-old": result("known-old", "trained before the limits"),
               "broken": result("broken", "")}  # fmt: skip
    monkeypatch.setattr(shipped, "plugin_results", lambda: plugins)
    code, out, _ = run_cli(monkeypatch, capsys, "bench", "regenerate", "--check", "--only",
                           "known-old")  # fmt: skip
    assert code == 0 and "known-old: STALE (x moved); known: trained before the limits" in out
    code, out, _ = run_cli(monkeypatch, capsys, "bench", "regenerate", "--check", "--only",
                           "broken")  # fmt: skip
    assert code != 0 and "broken: STALE (x moved)" in out


def test_the_command_refuses_a_misspelled_name_before_any_work():
    done = _decentral("bench", "regenerate", "--only", "robustnes")
    assert done.returncode == 2
    assert done.stderr.count("\n") == 1 and "did you mean 'robustness'" in done.stderr
