"""Summarise a robustness sweep into the table the docs ship (docs/data/robustness.csv).

    decentral sweep robustness --workers 2 --out results/robustness
    python scripts/robustness_table.py results/robustness docs/data/robustness.csv
    # or the classical and the learned controllers' sweeps together:
    python scripts/robustness_table.py results/classical results/learned docs/data/robustness.csv

One row per controller x condition: episodes, the gap to the geometric optimum (mean,
median, 90th percentile, maximum), the reached-optimum rate (gap <= 1 cm), the success
rate, and for the fault-aware controllers the median detection time and the episodes with
an alarm (in nominal and sensor_noise every alarm is a false one). The runs of a trained
method (``sarl@1``, ``sarl@2``, ...) are pooled into one row per method; ``runs`` counts
them and ``run_mean_min`` / ``run_mean_max`` give the spread of the per-run mean gaps.
Several results folders may be given (e.g. the classical and the learned sweep).
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import pandas as pd

import decentral as dc


def summarise(*results: str | Path) -> pd.DataFrame:
    df = pd.concat([dc.load_results(r) for r in results], ignore_index=True)
    df["run"] = df["controller"]
    df["controller"] = df["controller"].str.split("@").str[0]
    ok = df[df["status"] == "ok"]
    rows = []
    for (controller, condition), g in ok.groupby(["controller", "condition"], sort=True):
        gap = g["gap_to_optimum"].astype(float)
        per_run = g.groupby("run")["gap_to_optimum"].mean()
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
            "reached_optimum": g["reached_optimum"].astype(float).mean(),
            "success": g["success"].astype(float).mean(),
        }
        if "fdi_detected_at_sum" in g and g["fdi_alarm_sum"].notna().all():
            alarmed = g["fdi_alarm_sum"].astype(float) > 0
            row["fdi_alarm_episodes"] = int(alarmed.sum())
            detected = g.loc[alarmed, "fdi_detected_at_sum"].astype(float)
            row["fdi_detected_at_median"] = detected.median() if len(detected) else float("nan")
        rows.append(row)
    return pd.DataFrame(rows)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("results", type=Path, nargs="+", help="results folders")
    parser.add_argument("out", type=Path, help="the CSV to write")
    args = parser.parse_args()
    table = summarise(*args.results)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    table.to_csv(args.out, index=False, float_format="%.5f")
    provenance = [json.loads((r / "provenance.json").read_text()) for r in args.results]
    args.out.with_suffix(".provenance.json").write_text(json.dumps(provenance, indent=2))
    print(f"wrote {args.out} ({len(table)} rows) and its provenance")


if __name__ == "__main__":
    main()
