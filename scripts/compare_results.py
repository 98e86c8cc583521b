"""Two results folders side by side: the same protocol on two worlds, or before and after a
change (docs/data/sim_to_sim.csv, docs/data/limits_change.csv).

    decentral bench paper --out results/paper-kinematic
    decentral bench paper --dynamics wheeled --out results/paper-wheeled
    python scripts/compare_results.py results/paper-kinematic results/paper-wheeled \
        docs/data/sim_to_sim.csv --labels kinematic wheeled

Each side may be several folders, comma-separated (e.g. one per controller family). One row
per controller x condition with each figure of ``decentral.analysis.tables.COMPARED`` for
both folders and its change (second minus first); the trained methods' runs are pooled.
The two folders' provenance is written beside the CSV.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from decentral.analysis.tables import side_by_side, summarise


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("first", help="results folder(s), comma-separated")
    parser.add_argument("second", help="results folder(s), comma-separated")
    parser.add_argument("out", type=Path, help="the CSV to write")
    parser.add_argument("--labels", nargs=2, default=("first", "second"), metavar="LABEL")
    args = parser.parse_args()
    first, second = ([Path(p) for p in arg.split(",")] for arg in (args.first, args.second))
    table = side_by_side(summarise(*first), summarise(*second), tuple(args.labels))
    args.out.parent.mkdir(parents=True, exist_ok=True)
    table.to_csv(args.out, index=False, float_format="%.5f")
    provenance = {
        label: [json.loads((folder / "provenance.json").read_text()) for folder in folders]
        for label, folders in zip(args.labels, (first, second), strict=True)
    }
    args.out.with_suffix(".provenance.json").write_text(json.dumps(provenance, indent=2))
    print(f"wrote {args.out} ({len(table)} rows) and its provenance")


if __name__ == "__main__":
    main()
