"""The observability study's shipped tables as shipped results (``decentral.shipped`` entry
point ``observability``).

The runs ship their curves and summaries, not their policies (``docs/data/observability/
TASK/runs``), and the benchmark tasks their reference policies' evaluations
(``references.json``): what can be checked without training again is that the tables beside
them (``final.csv``, ``curves.csv``, ``equivalence.csv``, ``plateau.csv``) are exactly what
:func:`decentral.studies.observability.results.aggregate` makes of those runs today.
"""

from __future__ import annotations

import json
from collections.abc import Callable

from decentral.experiments.shipped import Shipped

#: the tasks whose tables ship under ``docs/data/observability``
TASKS = ("simple-spread", "pursuit", "reach")
#: the reference policies' evaluations beside a benchmark task's tables
REFERENCES = "references.json"


def _checker(task: str) -> Callable[[int, int], list[str]]:
    def check(sample: int, seed: int) -> list[str]:
        import shutil
        import tempfile
        from pathlib import Path

        from decentral.experiments.shipped import DATA_DIR
        from decentral.studies.observability.results import aggregate

        shipped = DATA_DIR / "observability" / task
        # the sweep's own order of settings (the table's row order)
        settings = json.loads((shipped / "provenance.json").read_text())["config"]["settings"]
        with tempfile.TemporaryDirectory() as tmp:
            folder = Path(tmp) / task
            shutil.copytree(shipped / "runs", folder)
            if (shipped / REFERENCES).is_file():  # the reference policies' evaluations
                shutil.copy2(shipped / REFERENCES, folder / REFERENCES)
            aggregate(tmp, task, settings)
            names = ["final.csv", "curves.csv"]
            for name in ("equivalence.csv", "plateau.csv"):
                if (shipped / name).is_file() or (folder / name).is_file():
                    names.append(name)
            return [
                f"observability/{task}/{name} is not what its runs give"
                for name in names
                if not (shipped / name).is_file()
                or (folder / name).read_text() != (shipped / name).read_text()
            ]

    return check


def shipped_results() -> list[Shipped]:
    """The study's shipped tables, one per task, each checked against its shipped runs.

    Returns:
        One :class:`~decentral.experiments.shipped.Shipped` per task of :data:`TASKS`.
    """
    return [
        Shipped(
            name=f"observability-{task}",
            description=f"the observability study on {task}: final table and curves",
            regenerate=(
                f"decentral bench observability {task} --out runs/observability, then "
                "python scripts/ship_observability.py (hours: 5 seeds per setting)"
            ),
            check=_checker(task),
        )
        for task in TASKS
    ]
