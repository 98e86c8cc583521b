"""Copy an observability sweep's results into the docs: the aggregate files of each task and
every run's curve and summary (not its policy), so the page and a re-aggregation need no
rerun.

    python scripts/ship_observability.py [OUT=runs/observability] [DEST=docs/data/observability]

With ``--references [DEST]`` it instead evaluates the reference policies of each shipped
benchmark task on the package (the settings, seeds and episodes its provenance records; those
already in ``references.json`` are kept) and rebuilds the task's shipped tables and figure
from its shipped runs, in place.
"""

from __future__ import annotations

import json
import shutil
import sys
import tempfile
from pathlib import Path

AGGREGATES = ("final.csv", "curves.csv", "curves.png", "provenance.json", "robustness.png",
              "classical.csv", "reference.csv", "references.json", "equivalence.csv",
              "plateau.csv")  # fmt: skip
PER_RUN = ("curve.csv", "summary.json", "marl-partial_curve.csv")


def ship(out: Path, dest: Path) -> None:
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


def references(dest: Path) -> None:
    from decentral.studies.observability.references import FILE, REFERENCES, update_references
    from decentral.studies.observability.results import aggregate

    for task in REFERENCES:
        shipped = dest / task
        config = json.loads((shipped / "provenance.json").read_text())["config"]
        settings, seeds = config["settings"], config["seeds"]
        update_references(shipped, task, settings, seeds, config["eval_episodes"])
        with tempfile.TemporaryDirectory() as tmp:
            folder = Path(tmp) / task
            shutil.copytree(shipped / "runs", folder)
            shutil.copy2(shipped / FILE, folder / FILE)
            aggregate(tmp, task, settings)
            for name in ("final.csv", "curves.csv", "curves.png", "equivalence.csv", "plateau.csv"):
                if (folder / name).is_file():
                    shutil.copy2(folder / name, shipped / name)
        print(f"{task}: references and tables -> {shipped}")


def main() -> None:
    args = sys.argv[1:]
    if args[:1] == ["--references"]:
        references(Path(args[1] if len(args) > 1 else "docs/data/observability"))
        return
    ship(Path(args[0] if args else "runs/observability"),
         Path(args[1] if len(args) > 1 else "docs/data/observability"))  # fmt: skip


if __name__ == "__main__":
    main()
