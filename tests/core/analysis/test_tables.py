"""Results folders summarised into tables, and two summaries side by side."""

import numpy as np

import decentral as dc
from decentral.analysis.tables import side_by_side, summarise


def _sweep(tmp_path, name, controllers):
    from decentral.experiments.scenario import parse_scenario

    spec = parse_scenario(
        f"""
name = "{name}"
targets = ["p1"]
conditions = ["nominal", "disabled_arm"]
repetitions = 1
duration = 1.0
controllers = {controllers!r}
"""
    )
    out = tmp_path / name
    dc.sweep(spec, out=out)
    return out


def test_summary_rows_and_side_by_side_changes(tmp_path):
    first = _sweep(tmp_path, "a", ["ikpi-centralized"])
    table = summarise(first)
    assert set(table.condition) == {"nominal", "disabled_arm"}
    assert table.episodes.tolist() == [1, 1] and table.failed.tolist() == [0, 0]
    both = side_by_side(table, table, ("x", "y"))
    assert np.allclose(both["gap_mean_change"], 0.0)
    assert {"gap_mean_x", "gap_mean_y", "success_change"} <= set(both.columns)
    # rows only one side has are kept
    shorter = side_by_side(table, table[table.condition == "nominal"], ("x", "y"))
    assert len(shorter) == 2 and shorter["gap_mean_y"].isna().sum() == 1
