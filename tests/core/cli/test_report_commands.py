"""``decentral report`` with its subcommands: RESULTS (the folder's report), ``compare``
(two folders side by side) and ``table`` (the learned methods' closing-note figures)."""

from __future__ import annotations

import csv
import json

import pytest
from cli_helpers import run_cli as _cli


@pytest.fixture(scope="module")
def results(tmp_path_factory):
    """A tiny sweep: two learned methods and IK-PI, p1, nominal and disabled_arm, 0.3 s."""
    import decentral as dc

    root = tmp_path_factory.mktemp("report")
    scenario = root / "s.toml"
    scenario.write_text(
        'name = "s"\ntargets = ["p1"]\nconditions = ["nominal", "disabled_arm"]\n'
        "duration = 0.3\nrepetitions = 1\n"
    )
    out = root / "results"
    dc.sweep(str(scenario), ["sarl", "marl-partial", "ikpi-centralized"], out=out)
    return out


def test_report_of_a_folder_still_takes_the_folder_first(monkeypatch, capsys, results):
    code, out, err = _cli(monkeypatch, capsys, "report", str(results), "--csv")
    assert code == 0, err
    assert (results / "report.md").is_file() and (results / "episodes.csv").is_file()
    assert "wrote" in out


def test_compare_writes_both_sides_their_change_and_provenance(monkeypatch, capsys, results):
    table = results.parent / "out" / "compare.csv"
    args = ("report", "compare", str(results), str(results), str(table), "--labels", "a", "b")
    code, out, err = _cli(monkeypatch, capsys, *args)
    assert code == 0, err
    assert f"wrote {table} (6 rows) and its provenance" in out
    with open(table) as fh:
        rows = list(csv.DictReader(fh))
    assert {(r["controller"], r["condition"]) for r in rows} >= {("sarl", "nominal")}
    assert all(float(r["gap_mean_change"]) == 0.0 for r in rows)  # the same folder twice
    provenance = json.loads(table.with_suffix(".provenance.json").read_text())
    assert set(provenance) == {"a", "b"} and len(provenance["a"]) == 1


def test_table_prints_each_methods_figures_and_the_comparison(monkeypatch, capsys, results):
    code, out, err = _cli(monkeypatch, capsys, "report", "table", str(results))
    assert code == 0, err
    lines = out.splitlines()
    assert lines[0].startswith("sarl: runs") and "nominal success" in lines[0]
    assert any(line.startswith("  disabled_arm: IQM gap") for line in lines)
    assert any("P(marl-partial has a lower gap than sarl)" in line for line in lines)


@pytest.mark.parametrize(
    "args",
    [
        ("report", "no/such/folder"),
        ("report", "table", "no/such/folder"),
        ("report", "compare", "no/such/folder", "no/such/folder", "x.csv"),
    ],
)
def test_a_missing_folder_is_one_line_exit_2(monkeypatch, capsys, args):
    code, _, err = _cli(monkeypatch, capsys, *args)
    assert code == 2 and err.count("\n") == 1
    assert "results folder 'no/such/folder' does not exist" in err
