"""What the unidentified physics parameters do (``decentral bench sensitivity``).

Each parameter of :data:`decentral.robot.ranges.PARAMETERS` is moved to the low and the
high end of its stated range, one at a time, every other parameter at its nominal value
(both read from :mod:`decentral.robot.ranges` when the run starts: nothing here is a
physics number). On each such wheeled world, and on the nominal one:

* **the turn**: the command :data:`TURN` held for :data:`TURN_DURATION` from rest through
  the whole pipeline (faults, limits, lag, simulator), averaged over its second half as
  :func:`~decentral.simulators.wheeled.steady_motion` does: the yaw ratio (achieved /
  commanded yaw rate) and the lateral slip speed of ``base_link``;
* **the reach**: each controller of :data:`CONTROLLERS` on each paper target, condition
  ``nominal`` (plus the latency, for that parameter), one seeded episode each: its final
  gap to the optimum and final distance.

A world that tips or lifts a wheel fails its episode (or turn) with the reason; the run goes
on. Every record is written to the output JSON as it ends, so an interrupted run resumes
where it stopped when run again with the same inputs at the same commit (the inputs'
fingerprint covers the ranges, the nominal values and the compiled nominal model).
"""

from __future__ import annotations

import hashlib
import time
import traceback
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from decentral.errors import ConfigError, DecentralError

#: the controllers compared (issue 25's list), built by registered name
CONTROLLERS = (
    "ikpi-centralized",
    "mpc-centralized",
    "ikpi-decentralized",
    "mpc-decentralized",
    "marl-partial",
)
#: the turn command ``(v [m/s], omega [rad/s])``: a moderate turn inside the side-speed budget
#: at every track of the range
TURN = (0.5, 0.8)
#: the turn's length [s], as the skid-steer measurements (``decentral bench wheeled --skid``)
TURN_DURATION = 4.0
#: the control period [s] of every world here
CONTROL_DT = 0.05


@dataclass(frozen=True)
class Plan:
    """How much is run: episode length [s], targets, and what a cut leaves out."""

    duration: float
    targets: tuple[str, ...]
    cut: str = ""


FULL = Plan(40.0, ("p1", "p2", "p3"))
QUICK = Plan(20.0, ("p1", "p2", "p3"), cut="episodes of 20 s instead of 40 s")


@dataclass(frozen=True)
class Setting:
    """One world: ``parameter`` at its ``end`` (``value``), or the nominal world."""

    parameter: str = ""
    end: str = "nominal"
    value: float | None = None

    @property
    def key(self) -> str:
        return "nominal" if not self.parameter else f"{self.parameter}-{self.end}"

    @property
    def overrides(self) -> dict[str, float]:
        return {self.parameter: self.value} if self.parameter else {}

    def identity(self) -> dict[str, Any]:
        return {"setting": self.key, "parameter": self.parameter or None, "end": self.end,
                "value": self.value}  # fmt: skip


def _world(setting: Setting, control_dt: float) -> Any:
    """The wheeled :class:`~decentral.episode.world.World` of ``setting``."""
    from decentral.episode.world import World
    from decentral.robot import ranges
    from decentral.simulators.wheeled import WheeledMuJoCo

    options = ranges.world_options(setting.overrides)
    simulator = WheeledMuJoCo(
        control_dt, contact=options["contact"], effective_track=options["effective_track"]
    )
    condition = ranges.condition_with_latency("nominal", options["latency_steps"])
    return World(condition, simulator=simulator, limits=options["limits"])


def measure_turn(
    setting: Setting, duration: float = TURN_DURATION, control_dt: float = CONTROL_DT
) -> dict[str, float]:
    """The turn :data:`TURN` from rest on the world of ``setting``.

    Args:
        setting: the world.
        duration: how long the command is held [s]; the second half is averaged.
        control_dt: the control period [s].

    Returns:
        ``yaw_ratio`` (achieved / commanded yaw rate, after the side-speed budget),
        ``lateral`` (slip speed [m/s] in the base frame, + to the left), ``forward``
        [m/s], ``yaw_rate`` and ``commanded_yaw_rate`` [rad/s].

    Raises:
        SimulationError: the world tipped, lost a wheel or went unstable.
    """
    import numpy as np

    world = _world(setting, control_dt)
    world.reset(np.zeros(3))
    v, omega = TURN
    command = {"base": np.array([v, omega])}
    steps = round(duration / world.control_dt)
    rows = []
    for _ in range(steps):
        world.step(command)
        rows.append([*world.simulator.base_frame_velocity(), omega * world.simulator.speed_scale])
    forward, lateral, yaw_rate, commanded = np.mean(rows[steps // 2 :], axis=0)
    return {"yaw_ratio": float(yaw_rate / commanded), "lateral": float(lateral),
            "forward": float(forward), "yaw_rate": float(yaw_rate),
            "commanded_yaw_rate": float(commanded)}  # fmt: skip


def _failure(exc: BaseException) -> dict[str, Any]:
    if isinstance(exc, DecentralError):
        reason = f"{type(exc).__name__}: {exc}"
    else:  # a bug in a plug-in must not stop the run: say where
        last = traceback.extract_tb(exc.__traceback__)[-1]
        reason = f"{type(exc).__name__}: {exc} ({Path(last.filename).name}:{last.lineno})"
    return {"status": "failed", "reason": " ".join(reason.split())}


@dataclass(frozen=True)
class TurnJob:
    """The turn on one world, as a :class:`~decentral.experiments.jobs.Job`."""

    setting: Setting
    duration: float = TURN_DURATION
    control_dt: float = CONTROL_DT

    @property
    def key(self) -> str:
        return f"turn/{self.setting.key}"

    def run(self, scratch: str | None = None, report: Any = None) -> dict[str, Any]:
        """The turn's record (never raises: a failure is a failed record)."""
        record: dict[str, Any] = {"key": self.key, "kind": "turn", **self.setting.identity()}
        started = time.perf_counter()
        try:
            record.update(status="ok", reason="", **measure_turn(self.setting, self.duration,
                                                                 self.control_dt))  # fmt: skip
        except Exception as exc:
            record.update(_failure(exc))
        record["wall_s"] = round(time.perf_counter() - started, 3)
        return record

    def failed(self, reason: str) -> dict[str, Any]:
        """A failed record (its worker died)."""
        return {"key": self.key, "kind": "turn", **self.setting.identity(),
                "status": "failed", "reason": reason}  # fmt: skip


@dataclass(frozen=True)
class ReachJob:
    """One controller's episode on one target of one world, as a
    :class:`~decentral.experiments.jobs.Job`."""

    setting: Setting
    controller: str
    target: str
    duration: float
    seed: int = 0
    control_dt: float = CONTROL_DT

    @property
    def key(self) -> str:
        return f"reach/{self.setting.key}/{self.controller}/{self.target}"

    def _identity(self) -> dict[str, Any]:
        return {"key": self.key, "kind": "reach", **self.setting.identity(),
                "controller": self.controller, "target": self.target}  # fmt: skip

    def run(self, scratch: str | None = None, report: Any = None) -> dict[str, Any]:
        """The episode's record (never raises: a failure is a failed record)."""
        from decentral.control.specs import build_team
        from decentral.episode.runner import run_episode
        from decentral.task.targets import TARGETS

        record = self._identity()
        started = time.perf_counter()
        try:
            world = _world(self.setting, self.control_dt)
            result = run_episode(build_team(self.controller), TARGETS[self.target],
                                 world.condition, seed=self.seed, duration=self.duration,
                                 world=world)  # fmt: skip
            metrics = result.metrics
            record.update(condition=result.condition, status=result.status, reason=result.reason,
                          gap_to_optimum=metrics.get("gap_to_optimum"),
                          final_distance=metrics.get("final_distance"),
                          success=metrics.get("success"))  # fmt: skip
        except Exception as exc:
            record.update(_failure(exc))
        record["wall_s"] = round(time.perf_counter() - started, 3)
        return record

    def failed(self, reason: str) -> dict[str, Any]:
        """A failed record (its worker died)."""
        return {**self._identity(), "status": "failed", "reason": reason}


# -- the plan ------------------------------------------------------------------------------


def settings(only: Iterable[str] | None = None) -> list[Setting]:
    """The nominal world, then each parameter's low and high end (``only``: those named).

    Raises:
        UnknownNameError: a name in ``only`` that is no parameter.
    """
    from decentral.robot import ranges

    names = list(dict.fromkeys(only)) if only else list(ranges.PARAMETERS)
    chosen = [ranges.parameter(name) for name in names]  # one-line error for a bad name
    out = [Setting()]
    for rng in chosen:
        out += [Setting(rng.name, "low", rng.low), Setting(rng.name, "high", rng.high)]
    return out


def _same_as_nominal(setting: Setting) -> bool:
    from decentral.robot import ranges

    return (
        bool(setting.parameter) and setting.value == ranges.parameter(setting.parameter).nominal()
    )


def _model_digest() -> str:
    """A digest of the compiled nominal wheeled model: every numeric array of it and its
    options (every physics number), not the mesh files' paths, which name where the
    packages are installed, nor ``nbuffer``, the model buffer's size, which counts those
    paths' characters."""
    import numpy as np

    from decentral.robot import wheeled_model as wm

    model = wm.build_wheeled_model(wm.CONTACT)
    digest = hashlib.sha256()
    for holder, prefix in ((model, ""), (model.opt, "opt.")):
        for name in sorted(dir(holder)):
            if name.startswith("_") or "path" in name or name == "nbuffer":
                continue
            value = getattr(holder, name, None)
            if isinstance(value, (np.ndarray, int, float)) and not isinstance(value, bool):
                array = np.ascontiguousarray(value)
                digest.update(f"{prefix}{name}:{array.dtype}:{array.shape}".encode())
                digest.update(array.tobytes())
    return digest.hexdigest()[:16]


def inputs(plan: Plan, chosen: Sequence[Setting], controllers: Sequence[str], seed: int) -> dict:
    """What decides the numbers besides the controllers' code: the plan, the targets, the
    ranges and nominal values, the limits and contact model, and the compiled model."""
    from decentral.fingerprint import canonical
    from decentral.robot import ranges
    from decentral.robot.limits import LIMITS
    from decentral.robot.wheeled_model import CONTACT
    from decentral.task.targets import TARGETS

    names = list(dict.fromkeys(s.parameter for s in chosen if s.parameter))
    return {
        "duration": plan.duration,
        "targets": {t: list(TARGETS[t]) for t in plan.targets},
        "controllers": list(controllers),
        "seed": seed,
        "control_dt": CONTROL_DT,
        "turn": {"command": list(TURN), "duration": TURN_DURATION},
        "parameters": [parameter_record(ranges.parameter(n)) for n in names],
        "contact": canonical(CONTACT),
        "limits": canonical(LIMITS),
        "model": _model_digest(),
    }


def parameter_record(rng: Any) -> dict[str, Any]:
    """One :class:`~decentral.robot.ranges.ParameterRange` as data, with its nominal value."""
    return {"name": rng.name, "target": rng.target, "unit": rng.unit, "low": rng.low,
            "high": rng.high, "nominal": rng.nominal(), "why": rng.why}  # fmt: skip


# -- the output file, which is also the run's store ----------------------------------------


@dataclass
class _FileLayout:
    """Records kept in one JSON file (``turns`` and ``episodes``), rewritten atomically as
    each ends; records of another fingerprint or commit are not read."""

    head: dict[str, Any]
    records: dict[str, dict] = field(default_factory=dict)

    def load(self, path: Path) -> int:
        """Read the records of a previous run of the same inputs in ``path``; how many."""
        from decentral.experiments.storage import read_json

        try:
            old = read_json(path)
        except (OSError, ValueError):
            return 0
        same = (
            isinstance(old, dict)
            and old.get("fingerprint") == self.head["fingerprint"]
            and old.get("provenance", {}).get("git_commit") == self.head["provenance"]["git_commit"]
        )
        if same:
            rows = [*old.get("turns", []), *old.get("episodes", [])]
            self.records = {row["key"]: row for row in rows if "key" in row}
        return len(self.records)

    def read(self, root: Path, job: Any) -> dict | None:
        return self.records.get(job.key)

    def write(self, root: Path, job: Any, record: dict) -> None:
        self.records[job.key] = record
        self.save(Path(root), complete=False)

    def data(self, complete: bool, **more: Any) -> dict[str, Any]:
        """The file's content: the head, ``complete``, ``more`` and the records."""
        rows = list(self.records.values())
        return {**self.head, "complete": complete, **more,
                "turns": [r for r in rows if r.get("kind") == "turn"],
                "episodes": [r for r in rows if r.get("kind") == "reach"]}  # fmt: skip

    def save(self, path: Path, complete: bool, **more: Any) -> dict[str, Any]:
        """Write :meth:`data` to ``path`` (atomically); what was written."""
        from decentral.experiments.storage import write_json_atomic

        data = self.data(complete, **more)
        write_json_atomic(path, data)
        return data


@dataclass(frozen=True)
class Run:
    """A checked run, not started: its output file, execution, jobs and file head."""

    out: Path
    execution: Any
    jobs: tuple[Any, ...]
    head: dict[str, Any]


def prepare(
    out: Path,
    quick: bool = False,
    workers: int = 0,
    only: Sequence[str] | None = None,
    seed: int = 0,
    controllers: Sequence[str] = CONTROLLERS,
    plan: Plan | None = None,
) -> Run:
    """Check the options (one-line errors, before anything runs or is written) and plan
    the jobs.

    Args:
        out: the JSON file (written as records end, complete at the end).
        quick: the :data:`QUICK` plan instead of :data:`FULL`.
        workers: worker processes (0: all cores).
        only: the parameters to move (default: all of them).
        seed: every episode's seed.
        controllers: registered controller names.
        plan: a plan of its own (overrides ``quick``; tests use a short one).

    Returns:
        The run, for :func:`run_prepared`.
    """
    from decentral.control.specs import check_spec
    from decentral.experiments.execution import Execution
    from decentral.experiments.provenance import provenance
    from decentral.experiments.runner import refuse_unguarded
    from decentral.fingerprint import fingerprint

    plan = plan or (QUICK if quick else FULL)
    execution = Execution(workers=workers)  # one line for a bad --workers
    chosen = settings(only)
    for name in controllers:
        check_spec(name)
    if out.is_dir():
        raise ConfigError(f"--out {str(out)!r} is a folder; accepted: a JSON file's path")
    runs = [s for s in chosen if not _same_as_nominal(s)]
    jobs: list[Any] = [TurnJob(s) for s in runs]
    jobs += [ReachJob(s, c, t, plan.duration, seed) for s in runs for c in controllers
             for t in plan.targets]  # fmt: skip
    refuse_unguarded(execution, len(jobs))
    given = inputs(plan, chosen, controllers, seed)
    head = {
        "benchmark": "sensitivity",
        "quick": plan is QUICK,
        "cut": plan.cut,
        "fingerprint": fingerprint(given),
        "inputs": given,
        "provenance": provenance(controllers=list(controllers), condition="nominal"),
        "parameters": given["parameters"],
        "same_as_nominal": [s.key for s in chosen if _same_as_nominal(s)],
        # a nominal value someone moved out of its stated range: said, not hidden
        "nominal_outside_range": [
            p["name"] for p in given["parameters"] if not p["low"] <= p["nominal"] <= p["high"]
        ],
    }
    return Run(out, execution, tuple(jobs), head)


def run_prepared(
    run: Run,
    progress: Callable[[dict], None] | None = None,
    say: Callable[[str], None] = lambda text: None,
) -> dict[str, Any]:
    """Run a prepared run, resuming a run in its file of the same inputs and commit.

    Args:
        run: what :func:`prepare` made.
        progress: called with :func:`~decentral.experiments.runner.run_jobs`' events.
        say: where a one-line note goes (a resumed run).

    Returns:
        What the file holds: provenance, inputs, the turn and episode records and the
        summary ``table`` (:func:`~decentral.benchmarks.sensitivity_table.summary`).
    """
    from decentral.benchmarks.sensitivity_table import summary
    from decentral.experiments.runner import run_jobs
    from decentral.experiments.store import ResultStore

    layout = _FileLayout(run.head)
    if kept := layout.load(run.out):
        say(f"resuming {run.out}: {kept} record(s) of the same inputs and commit kept")
    elif run.out.exists():
        say(f"{run.out} holds another run's results (other inputs or commit): starting over")
    started = time.perf_counter()
    run_jobs(run.jobs, run.execution, ResultStore(run.out, layout), progress)
    wall = round(time.perf_counter() - started, 1)
    return layout.save(run.out, complete=True, wall_s=wall, table=summary(layout.data(True)))


def run_sensitivity(
    out: Path,
    *args: Any,
    progress: Callable[[dict], None] | None = None,
    say: Callable[[str], None] = lambda text: None,
    **options: Any,
) -> dict[str, Any]:
    """:func:`prepare` then :func:`run_prepared`: the benchmark, written to ``out``.

    Args:
        out: the JSON file.
        *args: :func:`prepare`'s other arguments.
        progress: as :func:`run_prepared`'s.
        say: as :func:`run_prepared`'s.
        **options: :func:`prepare`'s other arguments, by name.

    Returns:
        What ``out`` holds.
    """
    return run_prepared(prepare(out, *args, **options), progress, say)
