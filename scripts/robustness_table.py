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

from decentral.tables import summarise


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
