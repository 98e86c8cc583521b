"""Summarise a robustness sweep into the table the docs ship (docs/data/robustness.csv).

    decentral sweep robustness --workers 2 --out results/robustness
    python scripts/robustness_table.py results/robustness docs/data/robustness.csv

One row per controller x condition: episodes, the gap to the geometric optimum (mean,
median, 90th percentile, maximum), the reached-optimum rate (gap <= 1 cm), the success
rate, and for the fault-aware controllers the median detection time and the episodes with
an alarm (in nominal and sensor_noise every alarm is a false one).
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import pandas as pd

import decentral as dc


def summarise(results: str | Path) -> pd.DataFrame:
    df = dc.load_results(results)
    ok = df[df["status"] == "ok"]
    rows = []
    for (controller, condition), g in ok.groupby(["controller", "condition"], sort=True):
        gap = g["gap_to_optimum"].astype(float)
        row = {
            "controller": controller,
            "condition": condition,
            "episodes": len(g),
            "failed": int(
                (
                    df[(df.controller == controller) & (df.condition == condition)]["status"]
                    != "ok"
                ).sum()
            ),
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
    parser.add_argument("results", type=Path)
    parser.add_argument("out", type=Path)
    args = parser.parse_args()
    table = summarise(args.results)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    table.to_csv(args.out, index=False, float_format="%.5f")
    provenance = json.loads((args.results / "provenance.json").read_text())
    args.out.with_suffix(".provenance.json").write_text(json.dumps(provenance, indent=2))
    print(f"wrote {args.out} ({len(table)} rows) and its provenance")


if __name__ == "__main__":
    main()
