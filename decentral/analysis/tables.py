"""Results folders summarised into tables: one row per controller x condition.

:func:`summarise` pools the runs of a trained method (``sarl@1``, ``sarl@2``, ...) into one
row per method; :func:`side_by_side` puts two summaries (two worlds, two versions) next to
each other with the change of each figure.
"""

from __future__ import annotations

from pathlib import Path

import pandas as pd

#: the figures :func:`side_by_side` compares
COMPARED = ("gap_mean", "gap_median", "gap_p90", "reached_optimum", "success", "failed")


def summarise(*results: str | Path) -> pd.DataFrame:
    """One row per controller x condition over the episodes of ``results`` folders: episodes,
    failed ones, the gap to the geometric optimum (mean, median, 90th percentile, maximum;
    ok episodes), the spread of the per-run mean gaps, reached-optimum and success rates,
    and for fault-aware controllers the episodes with an alarm and the median isolation
    time. Episodes whose optimum is unknown (NaN: a fault declares no effect on reach) are
    left out of the gap figures and the reached-optimum rate and counted in a
    ``gap_unknown`` column, there only when some are."""
    from decentral.api import load_results  # the front door loads the episode runner

    return summarise_frame(pd.concat([load_results(r) for r in results], ignore_index=True))


def summarise_frame(episodes: pd.DataFrame) -> pd.DataFrame:
    """:func:`summarise` of episodes already loaded (one row each, as :func:`load_results`
    gives them; the columns the summary reads are enough)."""
    df = episodes.copy()
    df["run"] = df["controller"]
    df["controller"] = df["controller"].str.split("@").str[0]
    ok = df[df["status"] == "ok"]
    rows = []
    for (controller, condition), g in ok.groupby(["controller", "condition"], sort=True):
        unknown = g["optimum"].isna() if "optimum" in g else pd.Series(False, index=g.index)
        known = g[~unknown]
        gap = known["gap_to_optimum"].astype(float)
        per_run = known.groupby("run")["gap_to_optimum"].mean()
        cell = df[(df.controller == controller) & (df.condition == condition)]
        row = {
            "controller": controller,
            "condition": condition,
            "runs": g["run"].nunique(),
            "episodes": len(g),
            "failed": int((cell["status"] != "ok").sum()),
            "run_mean_min": per_run.min(),
            "run_mean_max": per_run.max(),
            "gap_mean": gap.mean(),
            "gap_median": gap.median(),
            "gap_p90": gap.quantile(0.9),
            "gap_max": gap.max(),
            "reached_optimum": known["reached_optimum"].astype(float).mean(),
            "success": g["success"].astype(float).mean(),
        }
        if "fdi_detected_at_sum" in g and g["fdi_alarm_sum"].notna().all():
            alarmed = g["fdi_alarm_sum"].astype(float) > 0
            row["fdi_alarm_episodes"] = int(alarmed.sum())
            detected = g.loc[alarmed, "fdi_detected_at_sum"].astype(float)
            row["fdi_detected_at_median"] = detected.median() if len(detected) else float("nan")
        if unknown.any():
            row["gap_unknown"] = int(unknown.sum())
        rows.append(row)
    table = pd.DataFrame(rows)
    if "gap_unknown" in table:
        table["gap_unknown"] = table["gap_unknown"].fillna(0).astype(int)
    return table


def side_by_side(
    first: pd.DataFrame, second: pd.DataFrame, labels: tuple[str, str]
) -> pd.DataFrame:
    """``first`` and ``second`` (from :func:`summarise`) joined on controller and condition:
    each of :data:`COMPARED` as ``<figure>_<label>`` for both, and ``<figure>_change``
    (second minus first). Rows only one side has are kept (the other side empty)."""
    a, b = labels
    keys = ["controller", "condition"]
    cols = [c for c in COMPARED if c in first and c in second]
    left = first[keys + ["episodes", *cols]].rename(
        columns={c: f"{c}_{a}" for c in ["episodes", *cols]}
    )
    right = second[keys + ["episodes", *cols]].rename(
        columns={c: f"{c}_{b}" for c in ["episodes", *cols]}
    )
    table = left.merge(right, on=keys, how="outer")
    for c in cols:
        table[f"{c}_change"] = table[f"{c}_{b}"] - table[f"{c}_{a}"]
    return table.sort_values(keys, ignore_index=True)
