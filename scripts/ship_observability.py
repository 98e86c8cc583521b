"""Copy an observability sweep's results into the docs: the aggregate files of each task and
every run's curve and summary (not its policy), so the page and a re-aggregation need no
rerun.

    python scripts/ship_observability.py [OUT=runs/observability] [DEST=docs/data/observability]
"""

from __future__ import annotations

import shutil
import sys
from pathlib import Path

AGGREGATES = ("final.csv", "curves.csv", "curves.png", "provenance.json", "robustness.png",
              "classical.csv", "reference.csv")  # fmt: skip
PER_RUN = ("curve.csv", "summary.json", "marl-partial_curve.csv")


def main() -> None:
    out = Path(sys.argv[1] if len(sys.argv) > 1 else "runs/observability")
    dest = Path(sys.argv[2] if len(sys.argv) > 2 else "docs/data/observability")
    for task in sorted(p for p in out.iterdir() if p.is_dir()):
        copied = 0
        for name in AGGREGATES:
            if (task / name).is_file():
                (dest / task.name).mkdir(parents=True, exist_ok=True)
                shutil.copy2(task / name, dest / task.name / name)
                copied += 1
        for run in sorted(task.glob("*/seed*")):
            if not (run / "summary.json").is_file():
                continue  # unfinished: not shipped
            target = dest / task.name / "runs" / run.parent.name / run.name
            target.mkdir(parents=True, exist_ok=True)
            for name in PER_RUN:
                if (run / name).is_file():
                    shutil.copy2(run / name, target / name)
                    copied += 1
        print(f"{task.name}: {copied} files -> {dest / task.name}")


if __name__ == "__main__":
    main()
