"""Shipped results: every table under ``docs/data`` knows the sweeps that made it, and is
checked against today's code.

A :class:`SweepTable` is a recipe (the sweeps, each a scenario with its controllers and
overrides) and three files beside each other under ``docs/data``:

* ``NAME.csv`` -- the table the docs read (:func:`decentral.analysis.tables.summarise`, or two sides
  :func:`decentral.analysis.tables.side_by_side`);
* ``NAME.episodes.csv`` -- every episode it was built from (identity and the figures the
  table reads, at full precision);
* ``NAME.provenance.json`` -- the commit, the machine, the versions, each sweep's wall
  time, and a fingerprint of the inputs that decide the numbers (the sweeps' configurations,
  targets and condition definitions).

:func:`check_table` is what ``tests/core/experiments/test_shipped.py`` runs: the table must
be exactly what its episodes give (a hand edit fails), the recorded fingerprint must match
today's inputs, and a seeded sample of episodes, run again now, must give the recorded
numbers. Plug-ins add their own shipped results (checkpoints, study runs) through the
``decentral.shipped`` entry points: each a :class:`Shipped` with its own ``check``.
"""

from __future__ import annotations

import json
import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from decentral.fingerprint import fingerprint
from decentral.registry import SHIPPED_GROUP, Registry

#: where the shipped results lie in a source checkout
DATA_DIR = Path(__file__).resolve().parents[2] / "docs" / "data"
#: the figures of an episode a table reads, kept in ``NAME.episodes.csv``
EPISODE_FIGURES = (
    "status", "gap_to_optimum", "final_distance", "reached_optimum", "success",
    "fdi_alarm_sum", "fdi_detected_at_sum",
)  # fmt: skip
#: the identity of an episode within a table (with the sweep's folder)
EPISODE_IDENTITY = ("sweep", "controller", "condition", "target_label", "repetition")
#: how close a re-run figure must come to the recorded one [m, or a 0/1 rate]
TOLERANCE = 1e-6
#: the table's float format (what the docs print)
FLOAT_FORMAT = "%.5f"


@dataclass(frozen=True)
class Sweep:
    """One sweep of a table: a scenario with its controllers and overrides."""

    #: the results sub-folder (also the ``sweep`` column of the episodes file)
    folder: str
    scenario: str
    controllers: tuple[str, ...]
    dynamics: str | None = None
    repetitions: int | None = None

    def plan(self, controllers: Sequence[str] | None = None, conditions=None) -> Any:
        from decentral.api import plan_sweep

        return plan_sweep(
            self.scenario,
            list(controllers or self.controllers),
            conditions,
            repetitions=self.repetitions,
            dynamics=self.dynamics,
        )

    def command(self, out: Path) -> str:
        parts = [f"decentral sweep {self.scenario} -c '{','.join(self.controllers)}'"]
        if self.dynamics:
            parts.append(f"--dynamics {self.dynamics}")
        if self.repetitions:
            parts.append(f"--reps {self.repetitions}")
        return " ".join([*parts, f"--out {out / self.folder}"])


@dataclass(frozen=True)
class Shipped:
    """A shipped result a plug-in checks itself (``decentral.shipped`` entry points)."""

    name: str
    #: what it is, one line
    description: str
    #: the command that makes it again
    regenerate: str
    #: ``check(sample, seed) -> [problems]``: empty when today's code gives its numbers
    check: Callable[[int, int], list[str]]
    #: why it is known not to match today's code (then the check is expected to fail)
    stale: str = ""


@dataclass(frozen=True)
class SweepTable:
    """A table made from sweeps: one side (a summary) or two labelled sides (compared)."""

    name: str
    description: str
    sides: tuple[tuple[str, tuple[Sweep, ...]], ...]
    stale: str = ""
    sweeps: tuple[Sweep, ...] = field(init=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "sweeps", tuple(s for _, side in self.sides for s in side))

    def path(self, suffix: str, data: Path = DATA_DIR) -> Path:
        return data / f"{self.name}{suffix}"

    @property
    def regenerate(self) -> str:
        return f"decentral bench regenerate --only {self.name}"


_CLASSICAL = (
    "ikpi-centralized", "ikpi-decentralized", "ikpi-fdi",
    "mpc-centralized", "mpc-decentralized", "mpc-fdi",
)  # fmt: skip
_LEARNED = ("sarl@*", "marl-global@*", "marl-partial@*")
#: the same methods trained otherwise: named recipes, not in "*" (``learned/checkpoints/<family>``)
_RANDOMIZED = tuple(f"{m}-randomized@*" for m in ("sarl", "marl-global", "marl-partial"))
_PAPER_REWARD = tuple(f"{m}-paper-reward@*" for m in ("sarl", "marl-global", "marl-partial"))


def _world(dynamics: str) -> tuple[Sweep, ...]:
    # the MPC family runs 3 repetitions per target instead of 10 (its step is the costly one)
    return (
        Sweep(f"{dynamics}-ikpi", "paper", _CLASSICAL[:3], dynamics),
        Sweep(f"{dynamics}-mpc", "paper", _CLASSICAL[3:], dynamics, repetitions=3),
        Sweep(f"{dynamics}-learned", "paper", _LEARNED, dynamics),
        Sweep(f"{dynamics}-learned-randomized", "paper", _RANDOMIZED, dynamics),
    )


_TEACHING = ("ikpi-centralized-legacy", "ikpi-decentralized-height", "mpc-decentralized-height")
#: expert variants outside "*": the delay-aware MPC, with its declared 0.25 s arm delay in
#: every condition (a wrong prior everywhere but under ``lagging_arm``)
_VARIANTS = ("mpc-centralized-delay",)


def _robustness(dynamics: str | None = None) -> tuple[Sweep, ...]:
    return (
        Sweep("classical", "robustness", (*_CLASSICAL, *_TEACHING, *_VARIANTS), dynamics),
        Sweep("learned", "robustness", _LEARNED, dynamics),
    )


TABLES: dict[str, SweepTable] = {
    t.name: t
    for t in (
        SweepTable(
            "robustness",
            "every controller and the teaching variants under ten conditions, kinematic world",
            (("", _robustness()),),
        ),
        SweepTable(
            "robustness_wheeled",
            "the robustness scenario on the wheeled (skid-steering) world",
            (("", _robustness("wheeled")),),
        ),
        SweepTable(
            "sim_to_sim",
            "the paper's protocol on the kinematic and the wheeled world",
            (("kinematic", _world("kinematic")), ("wheeled", _world("wheeled"))),
        ),
        SweepTable(
            "reward_ablation",
            "the learned methods trained with the paper's exact reward, the paper's protocol",
            (("", (Sweep("paper-reward", "paper", _PAPER_REWARD),)),),
        ),
    )
}


# -- building ------------------------------------------------------------------------------


def episode_frame(table: SweepTable, results: Path) -> Any:
    """The episodes of ``table``'s sweeps in ``results`` (one folder per sweep), with their
    side and sweep, in a stable order."""
    import pandas as pd

    from decentral.api import load_results

    frames = []
    for label, sweeps in table.sides:
        for sweep in sweeps:
            df = load_results(results / sweep.folder)
            df.insert(0, "sweep", sweep.folder)
            df.insert(0, "side", label)
            frames.append(df)
    df = pd.concat(frames, ignore_index=True)
    for name in EPISODE_FIGURES:
        if name not in df:
            df[name] = float("nan")
    columns = ["side", *EPISODE_IDENTITY, *EPISODE_FIGURES]
    return df[columns].sort_values(["side", *EPISODE_IDENTITY], ignore_index=True)


def build_table(table: SweepTable, episodes: Any) -> Any:
    """The shipped table from its episodes."""
    from decentral.analysis.tables import side_by_side, summarise_frame

    if len(table.sides) == 1:
        return summarise_frame(episodes)
    (a, _), (b, _) = table.sides
    first = summarise_frame(episodes[episodes["side"] == a])
    second = summarise_frame(episodes[episodes["side"] == b])
    return side_by_side(first, second, (a, b))


def table_text(frame: Any) -> str:
    return frame.to_csv(index=False, float_format=FLOAT_FORMAT)


def inputs(table: SweepTable) -> dict[str, Any]:
    """What decides the table's numbers besides the code: each sweep's configuration, its
    targets, and the definitions of its conditions."""
    from decentral.faults.conditions import get_condition

    sweeps = {}
    for sweep in table.sweeps:
        plan = sweep.plan()
        scn = plan.scenario
        sweeps[sweep.folder] = {
            **plan.config,
            "source": Path(plan.config["source"]).name if plan.config["source"] else "",
            "targets": {k: list(v) for k, v in scn.targets.items()},
            "jitter": scn.jitter,
            "control_dt": scn.control_dt,
            "success_tol": scn.success_tol,
            "conditions_defined": {c: get_condition(c).definition() for c in scn.conditions},
        }
    return {"table": table.name, "sweeps": sweeps}


def write_table(
    table: SweepTable,
    results: Path,
    wall_s: dict[str, float],
    data: Path = DATA_DIR,
    resumed: dict[str, int] | None = None,
) -> Any:
    """Write ``table``'s three files from the sweeps in ``results``; the table frame.

    ``resumed``: per sweep, the episodes its folder held before this run (its ``wall_s``
    then covers only the rest; ``episode_s`` sums every episode's own wall time)."""
    from decentral.experiments.provenance import provenance
    from decentral.experiments.results import episode_seconds, load_provenance

    episodes = episode_frame(table, results)
    frame = build_table(table, episodes)
    data.mkdir(parents=True, exist_ok=True)
    table.path(".episodes.csv", data).write_text(episodes.to_csv(index=False))
    table.path(".csv", data).write_text(table_text(frame))
    given = inputs(table)
    record = {
        **provenance(),
        "table": table.name,
        "command": table.regenerate,
        # each sweep's episodes ran at the commit its own results folder records
        "sweeps": [
            {
                "folder": s.folder,
                "command": s.command(results),
                "wall_s": wall_s.get(s.folder),
                "resumed_episodes": (resumed or {}).get(s.folder, 0),
                "episode_s": _rounded(episode_seconds(results / s.folder)),
                "git_commit": load_provenance(results / s.folder).get("git_commit"),
            }
            for s in table.sweeps
        ],
        "wall_s": round(sum(v for v in wall_s.values() if v is not None), 1),
        "inputs": given,
        "fingerprint": fingerprint(given),
    }
    table.path(".provenance.json", data).write_text(json.dumps(record, indent=2) + "\n")
    return frame


# -- checking ------------------------------------------------------------------------------


def _read(table: SweepTable, data: Path) -> tuple[Any, str, dict[str, Any]]:
    import pandas as pd

    episodes = pd.read_csv(table.path(".episodes.csv", data), keep_default_na=True)
    episodes["side"] = episodes["side"].fillna("")
    text = table.path(".csv", data).read_text()
    record = json.loads(table.path(".provenance.json", data).read_text())
    return episodes, text, record


def check_table(
    table: SweepTable, sample: int = 1, seed: int = 0, data: Path = DATA_DIR
) -> list[str]:
    """What does not match (empty: the table agrees with today's code): the table against its
    episodes, the recorded inputs against today's, and ``sample`` episodes (drawn with
    ``seed``) run again."""
    import numpy as np

    from decentral.experiments.jobs import run_spec

    problems = []
    episodes, text, record = _read(table, data)
    rebuilt = table_text(build_table(table, episodes))
    if rebuilt != text:
        ours, theirs = rebuilt.splitlines(), text.splitlines()
        pairs = zip(ours, theirs, strict=False)
        line = next((i for i, (a, b) in enumerate(pairs) if a != b), min(len(ours), len(theirs)))
        problems.append(f"{table.name}.csv line {line + 1} is not what its episodes give")
    if record.get("fingerprint") != fingerprint(inputs(table)):
        problems.append(f"{table.name}: its sweeps' scenario, targets or conditions changed")
    rng = np.random.default_rng(seed)
    by_folder = {s.folder: s for s in table.sweeps}
    for index in rng.choice(len(episodes), size=min(sample, len(episodes)), replace=False):
        row = episodes.iloc[int(index)]
        plan = by_folder[row["sweep"]].plan([row["controller"]], [row["condition"]])
        spec = next(
            s
            for s in plan.specs
            if s.target_label == row["target_label"] and s.repetition == row["repetition"]
        )
        again = run_spec(spec)
        what = f"{row['controller']} {row['condition']} {row['target_label']} r{row['repetition']}"
        if again["status"] != row["status"]:
            problems.append(f"{table.name}: {what} is {again['status']}, recorded {row['status']}")
            continue
        for name in ("gap_to_optimum", "final_distance", "success"):
            now, then = _figure(again["metrics"][name]), float(row[name])
            if not matches(now, then):
                problems.append(
                    f"{table.name}: {what} {name} is {now:.6g}, recorded {then:.6g}"
                    + _builds_note(record)
                )
    return problems


def _builds_note(record: dict[str, Any]) -> str:
    """Where the native builds differ from the recorded ones, what they were (a different
    BLAS moves the last digits of every episode that uses it)."""
    from decentral.experiments.provenance import provenance

    then, now = record.get("builds"), provenance().get("builds")
    if then is None or then == now:
        return ""
    changed = sorted(k for k in {*then, *now} if then.get(k) != now.get(k))
    return (
        " (recorded with "
        + "; ".join(f"{k}: {then.get(k, 'none')}" for k in changed)
        + ("; today's: " + "; ".join(f"{k}: {now.get(k, 'none')}" for k in changed) + ")")
    )


def _figure(value: Any) -> float:
    """A figure as a float (an unknown one is NaN, stored as None)."""
    return math.nan if value is None else float(value)


def matches(now: Any, then: Any) -> bool:
    """Whether a figure run again (``now``) is the recorded one (``then``): within
    :data:`TOLERANCE`, or both unknown (NaN, or None as results files store it)."""
    now, then = _figure(now), _figure(then)
    return abs(now - then) <= TOLERANCE or (math.isnan(now) and math.isnan(then))


#: functions returning a plug-in's shipped results: the ``decentral.shipped`` entry points
SHIPPED_PLUGINS: Registry[Callable[[], list[Shipped]]] = Registry(
    "shipped-results plug-in", SHIPPED_GROUP
)


def plugin_results() -> dict[str, Shipped]:
    """The shipped results plug-ins declare (:data:`SHIPPED_PLUGINS`: each a function
    returning a list of :class:`Shipped`), by the name of each result."""
    found: dict[str, Shipped] = {}
    for name in SHIPPED_PLUGINS.names():
        for item in SHIPPED_PLUGINS.get(name)():
            found[item.name] = item
    return found


def _rounded(seconds: float | None) -> float | None:
    return None if seconds is None else round(seconds, 1)


def regenerate_table(
    table: SweepTable,
    results: Path,
    run: Callable[[Sweep, Path], None],
    data: Path = DATA_DIR,
) -> float:
    """Run (or resume) ``table``'s sweeps into ``results`` with ``run(sweep, folder)``, then
    write its files; the wall time [s]."""
    from decentral.experiments.results import finished_keys

    wall: dict[str, float] = {}
    resumed: dict[str, int] = {}
    for sweep in table.sweeps:
        resumed[sweep.folder] = len(finished_keys(results / sweep.folder))
        started = time.perf_counter()
        run(sweep, results / sweep.folder)
        wall[sweep.folder] = round(time.perf_counter() - started, 1)
    write_table(table, results, wall, data, resumed)
    return sum(wall.values())


__all__ = [
    "DATA_DIR", "TABLES", "Shipped", "Sweep", "SweepTable", "build_table", "check_table",
    "episode_frame", "inputs", "plugin_results",
    "regenerate_table", "write_table",
]  # fmt: skip
