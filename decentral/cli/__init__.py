"""``decentral``: list, run, sweep, report, bench, export -- and what plug-ins add.

Errors decentral raises on purpose are printed as one line on stderr (exit 2 for bad
input, 1 otherwise); ``--debug`` shows the traceback instead, and the traceback of a failed
episode's controller. Warnings are one line each on stderr.

Plug-ins extend the command through three entry-point groups (the core imports none of them):

* ``decentral.cli``: ``NAME = "package.module:register"``, a callable ``register(app)``
  that adds commands to the root :class:`typer.Typer` ``app`` (``decentral train`` comes
  from ``decentral.learned.cli`` this way);
* ``decentral.benchmarks``: ``NAME = "package.module:function"`` becomes
  ``decentral bench NAME``: the function's keyword parameters are its options, its
  docstring its help, and the JSON-serialisable dict it returns is printed as JSON
  (``decentral bench ikpi`` is ``decentral.controllers.bench:ikpi``);
* ``decentral.exporters``: ``KIND = "package.module:function"`` becomes
  ``decentral export KIND SOURCE FILE``: ``function(source, path)`` writes the file and
  returns what to print (``decentral export onnx sarl sarl.onnx`` is
  ``decentral.learned.policy.export:export_onnx``).

A plug-in that fails to load costs one warning line on stderr; the rest works. Plug-ins
load when :func:`main` runs, not when this module is imported: a spawned worker process
imports the ``decentral`` script again, and must not load them all.

Ctrl-C prints one line (``interrupted: N kept, M to run; rerun the same command to resume``
during or after a sweep) and exits 130.
"""

from __future__ import annotations

import contextlib
import functools
import json
import math
import re
import signal
import sys
import textwrap
import warnings
from collections.abc import Callable, Sequence
from importlib.metadata import EntryPoint, entry_points
from pathlib import Path
from typing import Annotated

import typer
from rich.console import Console
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn
from rich.table import Table

from decentral.errors import ConfigError, DecentralError, interrupted
from decentral.task.reach import CONTROL_DT, EPISODE_DURATION

app = typer.Typer(
    help="Compare centralized and decentralized control of a Husky + Panda mobile manipulator.",
    no_args_is_help=True,
    pretty_exceptions_enable=False,
    add_completion=False,
)
bench_app = typer.Typer(help="Benchmarks that print figures as ratios to a baseline.")
app.add_typer(bench_app, name="bench")
console = Console()
err = Console(stderr=True)
_DEBUG = False  # set by main() from --debug
#: episodes kept and left to run by this command's finished sweep, for Ctrl-C's line
_SWEPT: dict[str, int] = {}


def _fmt(value, digits: int = 4) -> str:
    """A number for a table: ``digits`` decimals, never ``-0.000``; ``-`` for None."""
    if value is None:
        return "-"
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, float):
        if value != value:
            return "nan"
        text = f"{value:.{digits}f}"
        return text[1:] if text.startswith("-") and float(text) == 0 else text
    return str(value)


def _say(console_: Console, text: str) -> None:
    console_.print(text, markup=False, highlight=False, soft_wrap=True)


@app.command("list")
def list_() -> None:
    """Show registered controllers, conditions, observation sets and scenarios."""
    from decentral.control.observability import OBSERVATION_SETS
    from decentral.experiments.scenario import available_scenarios
    from decentral.faults.conditions import available_conditions, get_condition
    from decentral.registry import available_controllers, declared_runs

    table = Table(title="controllers (entry points 'decentral.controllers')")
    table.add_column("name")
    table.add_column("import path")
    table.add_column("runs (NAME@RUN)")
    for name, path in sorted(available_controllers().items()):
        table.add_row(name, path, ", ".join(f"@{r}" for r in declared_runs(name)))
    console.print(table)
    table = Table(title="conditions (entry points 'decentral.conditions'; compose with '+')")
    table.add_column("name")
    table.add_column("what happens")
    for name in available_conditions():
        try:
            description = get_condition(name).description
        except ConfigError as exc:  # a plug-in that fails to load: say so, list the rest
            description = f"(fails to load: {exc})"
        table.add_row(name, description)
    console.print(table)
    table = Table(title="observation sets")
    table.add_column("name")
    table.add_column("per agent")
    for name, obs in OBSERVATION_SETS.items():
        table.add_row(name, "; ".join(f"{a}: {', '.join(s)}" for a, s in obs.signals.items()))
    console.print(table)
    console.print("scenarios: " + ", ".join(available_scenarios()))


def _positive(value: float, name: str) -> float:
    if not value > 0 or value != value or value == float("inf"):
        raise ConfigError(f"{name} must be a positive finite number, got {value}")
    return value


_CONDITION_HELP = (
    "condition: a name from `decentral list` (entry points 'decentral.conditions' included) "
    "or package.module:NAME naming a Condition (./module.py is found too); compose with '+', "
    "e.g. nominal+mymod:speed_cap; a severity NAME(S) and a window NAME@ON or NAME@ON-OFF "
    "[s], e.g. 'weak_arm(0.5)@3', 'disabled_base@1-4' (docs/conditions_metrics.md)"
)


@app.command()
def run(
    controller: Annotated[
        str, typer.Option("--controller", "-c", help="NAME, module:Class, or base=NAME,arm=NAME")
    ],
    target: Annotated[str, typer.Option("--target", "-t", help="p1|p2|p3 or x,y,z")] = "p1",
    condition: Annotated[str, typer.Option(help=_CONDITION_HELP)] = "nominal",
    seed: int = 0,
    duration: Annotated[float, typer.Option(help="episode length \\[s]")] = EPISODE_DURATION,
    control_dt: Annotated[float, typer.Option(help="control period \\[s]")] = CONTROL_DT,
    out: Annotated[Path | None, typer.Option(help="write trace CSV, result JSON, plot")] = None,
    video: Annotated[
        Path | None, typer.Option(help="write an MP4 (needs the video extra) or GIF")
    ] = None,
    video_size: Annotated[
        str, typer.Option(help="video resolution WIDTHxHEIGHT in pixels")
    ] = "320x240",
    video_camera: Annotated[
        str,
        typer.Option(
            help="azimuth,elevation \\[deg] of the camera following the robot "
            "(0 = looking along +x; negative elevation looks down)"
        ),
    ] = "145,-28",
    dynamics: Annotated[str, typer.Option(help="simulator: kinematic | wheeled")] = "kinematic",
) -> None:
    """Run one episode and print its metrics."""
    from decentral.analysis.plots import plot_distance
    from decentral.episode.metrics import OPTIMUM_METRICS, unknown_optimum
    from decentral.episode.runner import run_episode
    from decentral.experiments.provenance import provenance
    from decentral.experiments.scenario import check_dynamics
    from decentral.experiments.storage import prepare_output_dir, write_json_atomic
    from decentral.faults.conditions import get_condition
    from decentral.registry import build_team
    from decentral.task.targets import parse_target

    _positive(duration, "--duration")
    _positive(control_dt, "--control-dt")
    check_dynamics(dynamics, "--dynamics")
    get_condition(condition)  # a bad name is one line before any folder or controller
    label, xyz = parse_target(target)
    size, camera = _video_size(video_size), _video_camera(video_camera)
    folder = prepare_output_dir(out) if out else None
    team = build_team(controller)
    if video:
        from decentral.episode.video import record_episode

        result, _ = record_episode(
            team, xyz, condition, seed, duration, control_dt, path=video, size=size,
            camera=camera, dynamics=dynamics,
        )  # fmt: skip
    else:
        result = run_episode(
            team, xyz, condition, seed=seed, duration=duration, control_dt=control_dt,
            simulator=dynamics,
        )  # fmt: skip
    _say(console, f"{controller} | {result.condition} | {label} {result.target}")
    table = Table()
    table.add_column("metric", no_wrap=True)
    table.add_column("value", justify="right", no_wrap=True)
    table.add_row("status", result.status)
    unknown = unknown_optimum(result.metrics)
    for key, value in result.metrics.items():
        shown = "unknown" if unknown and key in ("optimum", *OPTIMUM_METRICS) else _fmt(value)
        table.add_row(key, shown)
    for key, value in result.controller_stats.items():
        table.add_row(key, _fmt(value, 1))
    table.add_row(
        "controller time / step (ms)", _fmt(result.timing["controller_time_mean"] * 1e3, 3)
    )
    console.print(table)
    if result.reason:
        _say(console, f"failed: {result.reason}")
    if folder:
        config = dict(
            controller=controller,
            condition=condition,
            target=result.target,
            seed=seed,
            duration=duration,
            control_dt=control_dt,
            dynamics=dynamics,
        )
        result.trace.to_csv(folder / "trace.csv")
        write_json_atomic(
            folder / "result.json", {**result.to_dict(), "provenance": provenance(**config)}
        )
        plot_distance(
            [(controller, result.trace.time, result.trace.distance)],
            folder / "distance.png",
            title=f"{controller} | {result.condition} | {label}",
            optimum=result.metrics["optimum"],
        )
        console.print(f"wrote {folder}/trace.csv, result.json, distance.png")
    if video:
        console.print(f"wrote {video}")
    if result.status != "ok":
        if _DEBUG and result.traceback:
            _say(err, result.traceback.rstrip())
        raise typer.Exit(1)


def _video_size(text: str) -> tuple[int, int]:
    match = re.fullmatch(r"\s*(\d+)\s*[xX]\s*(\d+)\s*", text)
    if not match:
        raise ConfigError(f"--video-size {text!r}: expected WIDTHxHEIGHT, e.g. 640x480")
    width, height = int(match[1]), int(match[2])
    if not (16 <= width <= 4096 and 16 <= height <= 4096):
        raise ConfigError(f"--video-size {text!r}: width and height must be 16..4096 pixels")
    return width, height


def _video_camera(text: str) -> tuple[float, float]:
    try:
        azimuth, elevation = (float(v) for v in text.split(","))
    except ValueError:
        raise ConfigError(
            f"--video-camera {text!r}: expected AZIMUTH,ELEVATION in degrees, e.g. 145,-28"
        ) from None
    if not (math.isfinite(azimuth) and -90 < elevation < 90):
        raise ConfigError(
            f"--video-camera {text!r}: azimuth finite, elevation between -90 and 90 degrees"
        )
    return azimuth, elevation


def _sweep_with_progress(
    scenario,
    controllers: list[str] | None,
    conditions: list[str] | None,
    out: Path | None,
    workers: int,
    backend: str = "local",
    duration: float | None = None,
    reps: int | None = None,
    retry_failed: bool = False,
    dynamics: str | None = None,
    address: str | None = None,
    ray_pip: bool = True,
):
    """Check everything (before any folder or episode), then run with a progress bar;
    ``(plan, rows)``."""
    from decentral.api import plan_sweep
    from decentral.experiments.execution import Execution
    from decentral.experiments.progress import Bars
    from decentral.experiments.storage import prepare_output_dir
    from decentral.experiments.sweep import run_sweep

    plan = plan_sweep(scenario, controllers, conditions, duration, reps, dynamics)
    execution = Execution(backend, workers, address, ray_pip)  # one-line errors, before out
    if out is not None:
        prepare_output_dir(out)

    def resuming(counts: dict, console) -> None:
        if counts["skipped"] or counts["retried"] or counts["superseded"]:
            _say(console, _resume_message(out, counts, retry_failed))

    def last(row: dict) -> str:
        mark = "ok" if row.get("status") == "ok" else "FAILED"
        return f"{row['controller']} {row['condition']} {mark}"

    with Bars(describe=last, on_start=resuming, console=err) as progress:
        rows = run_sweep(plan.specs, out=out, progress=progress, config=plan.config,
                         retry_failed=retry_failed, execution=execution)  # fmt: skip
    kept = len(rows) if out is not None else 0  # for Ctrl-C during the report
    _SWEPT.update(kept=kept, todo=len(rows) - kept)
    return plan, rows


def _resume_message(out, counts: dict, retry_failed: bool) -> str:
    todo = counts["total"] - counts["skipped"]
    text = f"resuming {out}: {counts['finished']} finished episode(s) kept, "
    if retry_failed:
        text += f"{counts['retried']} failed one(s) run again"
    elif counts["failed"]:
        text += f"{counts['failed']} failed one(s) kept (--retry-failed runs them again)"
    else:
        text += "none failed"
    if counts["superseded"]:
        moved = counts["superseded"]
        text += f"; {moved} of an earlier condition definition moved to {out}/superseded/"
    return text + f"; {todo} to run"


#: (header, the cell from a summarize() entry, what the header means)
_SUMMARY_COLUMNS: tuple[tuple[str, Callable[[dict], str], str], ...] = (
    ("n", lambda e: str(e.get("episodes", "-")), "episodes"),
    ("fail", lambda e: str(e.get("failed", "-")), "failed episodes"),
    (
        "gap ± CI",
        lambda e: _gap(
            e, f"{_num(e.get('gap_to_optimum'))} ± {_num(e.get('gap_to_optimum_ci95'))}"
        ),
        "gap to the geometric optimum [m], mean ± 95 % CI",
    ),
    ("med", lambda e: _gap(e, _num(e.get("gap_median"))), "its median"),
    ("p90", lambda e: _gap(e, _num(e.get("gap_p90"))), "its 90th percentile"),
    ("opt", lambda e: _gap(e, _num(e.get("reached_optimum_rate"), 2)), "reached-optimum rate"),
    ("succ", lambda e: _num(e.get("success_rate"), 2), "success rate"),
    ("div", lambda e: str(e.get("diverged", "-")), "diverged episodes"),
    ("degr", lambda e: _gap(e, _num(e.get("degradation"))), "degradation vs nominal [m]"),
)


def _gap(entry: dict, cell: str) -> str:
    """``unknown`` for a figure read from the optimum when no ok episode has one known."""
    unknown = entry.get("gap_unknown", 0)
    ok = entry.get("episodes", 0) - entry.get("failed", 0)
    return "unknown" if unknown and unknown == ok else cell


def _num(value, digits: int = 3) -> str:
    if value is None or (isinstance(value, float) and not math.isfinite(value)):
        return "-"
    return _fmt(float(value), digits)


def summary_lines(entries: Sequence[dict], width: int = 80) -> list[str]:
    """The summary table as plain lines: each controller on a line of its own, its
    conditions indented below it, so names stay whole at any width; the short headers are
    explained below the table. Columns are two spaces apart, one where two would make a
    line longer than ``width``."""
    headers = ["condition", *(h for h, _, _ in _SUMMARY_COLUMNS)]
    rows = [["  " + e["condition"], *(f(e) for _, f, _ in _SUMMARY_COLUMNS)] for e in entries]
    widths = [max(len(r[i]) for r in [headers, *rows]) for i in range(len(headers))]
    gap = "  " if sum(widths) + 2 * (len(widths) - 1) <= width else " "

    def line(cells: list[str]) -> str:
        first = cells[0].ljust(widths[0])
        rest = (c.rjust(w) for c, w in zip(cells[1:], widths[1:], strict=True))
        return gap.join([first, *rest]).rstrip()

    lines = [line(headers)]
    controller = None
    for entry, row in zip(entries, rows, strict=True):
        if entry["controller"] != controller:
            controller = entry["controller"]
            lines.append(str(controller))
        lines.append(line(row))
    legend = "; ".join(f"{h}: {meaning}" for h, _, meaning in _SUMMARY_COLUMNS)
    lines += textwrap.wrap(legend, width=max(width, 40), break_on_hyphens=False)
    return lines


def _print_summary(rows: list[dict]) -> None:
    from decentral.episode.metrics import summarize

    _say(console, "summary")
    for text in summary_lines(summarize(rows), console.width):
        _say(console, text)
    failed = [r for r in rows if r.get("status") != "ok"]
    for row in failed[:10]:
        _say(err, f"failed: {row['key']}: {row.get('reason')}")
        if _DEBUG and row.get("traceback"):
            _say(err, row["traceback"].rstrip())
    if len(failed) > 10:
        _say(err, f"... and {len(failed) - 10} more failed episode(s)")


def _check_all_failed(rows: list[dict]) -> None:
    """Exit 1 when a sweep produced episodes and every one failed."""
    if rows and all(r.get("status") != "ok" for r in rows):
        _say(err, f"decentral: error: all {len(rows)} episodes failed; reasons above")
        raise typer.Exit(1)


def _specs(values: list[str] | None) -> list[str] | None:
    from decentral.registry import split_controllers

    return split_controllers(values)


def _names(values: list[str] | None) -> list[str] | None:
    if not values:
        return None
    names = [v.strip() for value in values for v in value.replace(";", ",").split(",")]
    return [n for n in names if n] or None


_ADDRESS_HELP = (
    "with --backend ray: the cluster to run on (ray://HEAD:10001, HEAD:6379, auto); its "
    "nodes need only Python and Ray: decentral and the plug-ins go there through Ray's "
    "runtime_env (default: a local Ray)"
)
_RAY_PIP_HELP = (
    "with --address: install decentral's requirements on the cluster, pinned to this "
    "machine's versions, through Ray's runtime_env pip (--no-ray-pip: the nodes have them)"
)

_CONTROLLERS_HELP = (
    "controllers: repeat the option or separate with ',' or ';'; a per-agent mix "
    "base=A,arm=B counts as one (default: the scenario's)"
)


@app.command("sweep")
def sweep_cmd(
    scenario: Annotated[
        str, typer.Argument(help="scenario name (see `decentral list`) or .toml path")
    ],
    controllers: Annotated[
        list[str] | None,
        typer.Option("--controllers", "--controller", "-c", help=_CONTROLLERS_HELP),
    ] = None,
    conditions: Annotated[
        list[str] | None,
        typer.Option(
            "--conditions",
            "--condition",
            help="conditions, repeated or ','-separated: names or package.module:NAME, "
            "composed with '+', with a severity and a window as in run (e.g. "
            "'lagging_arm(0.6)', 'disabled_base@5'; default: the scenario's)",
        ),
    ] = None,
    duration: Annotated[
        float | None, typer.Option(help="episode length \\[s] (default: the scenario's)")
    ] = None,
    reps: Annotated[
        int | None, typer.Option(help="repetitions per target (default: the scenario's)")
    ] = None,
    out: Annotated[Path | None, typer.Option(help="results folder (resumable)")] = None,
    retry_failed: Annotated[
        bool, typer.Option(help="run the failed episodes in --out again (default: keep them)")
    ] = False,
    workers: Annotated[int, typer.Option(help="parallel worker processes")] = 1,
    backend: Annotated[str, typer.Option(help="local | ray")] = "local",
    address: Annotated[str | None, typer.Option(help=_ADDRESS_HELP)] = None,
    ray_pip: Annotated[bool, typer.Option("--ray-pip/--no-ray-pip", help=_RAY_PIP_HELP)] = True,
    dynamics: Annotated[
        str | None,
        typer.Option(help="simulator: kinematic | wheeled (default: the scenario's, kinematic)"),
    ] = None,
) -> None:
    """Run a scenario over many controllers and episodes; print a summary table.

    Every controller and condition is checked before any episode runs.
    Exit code 1 when every episode failed."""
    if workers < 1:
        raise ConfigError(f"--workers must be >= 1, got {workers}")
    _check_overrides(duration, reps)
    _, rows = _sweep_with_progress(
        scenario, _specs(controllers), _names(conditions), out, workers, backend, duration,
        reps, retry_failed, dynamics, address, ray_pip,
    )  # fmt: skip
    _print_summary(rows)
    if out:
        console.print(f"results in {out}/episodes/*.json")
    _check_all_failed(rows)


def _check_overrides(duration: float | None, reps: int | None) -> None:
    if duration is not None:
        _positive(duration, "--duration")
    if reps is not None and reps < 1:
        raise ConfigError(f"--reps must be >= 1, got {reps}")


@app.command()
def report(
    results: Annotated[Path, typer.Argument(help="a results folder written by sweep/bench")],
    csv: Annotated[
        bool, typer.Option("--csv", help="also write episodes.csv: one row per episode")
    ] = False,
    parquet: Annotated[
        bool,
        typer.Option("--parquet", help="also write episodes.parquet (needs the parquet extra)"),
    ] = False,
) -> None:
    """Write report.md / report.html / figures for a results folder (and table exports)."""
    from decentral.analysis.report import write_report
    from decentral.experiments.results import export_table, has_episodes, load_rows

    if not results.exists():
        raise ConfigError(f"results folder {str(results)!r} does not exist")
    if not has_episodes(results):
        raise ConfigError(
            f"{results} holds no episodes/ folder; give a folder written by `decentral sweep --out`"
        )
    kinds = [kind for kind, wanted in (("csv", csv), ("parquet", parquet)) if wanted]
    exports = [export_table(results, kind) for kind in kinds]
    paths = write_report(results)
    _print_summary(load_rows(results))
    console.print("wrote " + ", ".join(str(p) for p in [*paths.values(), *exports]))


#: the benchmarks' controller option (one declaration for every bench command that takes it)
_BenchControllers = Annotated[
    list[str] | None,
    typer.Option(
        "--controllers",
        "--controller",
        "-c",
        help="controllers, repeated or ','/';'-separated (default: all registered)",
    ),
]


@bench_app.command("paper")
def bench_paper(
    controllers: _BenchControllers = None,
    conditions: Annotated[
        list[str] | None,
        typer.Option("--conditions", "--condition", help="conditions (default: the paper's)"),
    ] = None,
    reps: Annotated[int | None, typer.Option(help="repetitions per target (paper: 10)")] = None,
    quick: Annotated[bool, typer.Option(help="the quick variant: 3 repetitions of 20 s")] = False,
    workers: Annotated[
        int, typer.Option(help="parallel worker processes (default: all cores)")
    ] = 0,
    backend: Annotated[str, typer.Option(help="local | ray")] = "local",
    address: Annotated[str | None, typer.Option(help=_ADDRESS_HELP)] = None,
    ray_pip: Annotated[bool, typer.Option("--ray-pip/--no-ray-pip", help=_RAY_PIP_HELP)] = True,
    out: Annotated[Path, typer.Option(help="results folder (resumable)")] = Path("results/paper"),
    retry_failed: Annotated[
        bool, typer.Option(help="run the failed episodes in --out again (default: keep them)")
    ] = False,
    video: Annotated[
        str | None, typer.Option(help="also film one episode: CONTROLLER/CONDITION/TARGET\\[/REP]")
    ] = None,
    dynamics: Annotated[
        str | None,
        typer.Option(help="simulator: kinematic | wheeled (default: the scenario's, kinematic)"),
    ] = None,
) -> None:
    """The paper's protocol: every controller x conditions x p1-p3 x repetitions, then a report."""
    import os
    import time

    from decentral.analysis.report import write_report
    from decentral.experiments.execution import Execution

    _check_overrides(None, reps)
    workers = Execution(backend, workers, address, ray_pip).workers or os.cpu_count() or 1
    started = time.perf_counter()
    plan, rows = _sweep_with_progress(
        "quick" if quick else "paper", _specs(controllers), _names(conditions), out, workers,
        backend, None, reps, retry_failed, dynamics, address, ray_pip,
    )  # fmt: skip
    elapsed = time.perf_counter() - started
    _print_summary(rows)
    paths = write_report(out)
    where = f"on the Ray cluster at {address}" if address else f"with {workers} worker(s)"
    console.print(
        f"{len(rows)} episodes in {elapsed:.1f} s {where}; "
        f"report: {paths['html']} and {paths['markdown']}"
    )
    _check_all_failed(rows)
    if video:
        _film(plan.scenario, video, out)


def _film(scenario, choice: str, out: Path) -> None:
    from decentral.episode.video import record_episode
    from decentral.registry import build_team

    parts = choice.split("/")
    if len(parts) not in (3, 4):
        raise ConfigError(f"--video {choice!r}: expected CONTROLLER/CONDITION/TARGET[/REP]")
    controller, condition, label = parts[:3]
    rep = int(parts[3]) if len(parts) == 4 and parts[3].isdigit() else 0
    if label not in scenario.targets:
        raise ConfigError(f"--video target {label!r}; accepted: {', '.join(scenario.targets)}")
    target = scenario.jittered_target(label, rep)
    path = out / "videos" / f"{controller}_{condition}_{label}_r{rep}.mp4".replace(":", "-")
    path.parent.mkdir(parents=True, exist_ok=True)
    record_episode(
        build_team(controller),
        target,
        condition,
        scenario.episode_seed(label, rep),
        scenario.duration,
        scenario.control_dt,
        path=path,
        dynamics=scenario.dynamics,
    )
    console.print(f"video: {path}")


@bench_app.command("loop")
def bench_loop(seconds: float = 20.0) -> None:
    """Evaluation-loop throughput as a ratio to a bare mujoco.mj_step loop."""
    from decentral.bench import loop_throughput

    console.print_json(json.dumps(loop_throughput(seconds)))


@bench_app.command("workers")
def bench_workers(
    controllers: Annotated[
        list[str] | None,
        typer.Option("--controllers", "--controller", "-c", help="repeated or ','-separated"),
    ] = None,
    reps: int = 2,
    duration: float = 20.0,
) -> None:
    """Speed-up of a sweep with --workers 2 over --workers 1 (same episodes, same process)."""
    from decentral.bench import sweep_speedup

    console.print_json(json.dumps(sweep_speedup(_specs(controllers), reps, duration)))


@bench_app.command("protocol")
def bench_protocol(
    quick: Annotated[bool, typer.Option(help="the quick scenario: 3 repetitions of 20 s")] = False,
    reps: Annotated[
        int | None, typer.Option(help="repetitions per target (default: the scenario's)")
    ] = None,
    workers: Annotated[
        int, typer.Option(help="worker processes, for both sides (default 0: all cores)")
    ] = 0,
    controllers: _BenchControllers = None,
) -> None:
    """The full protocol's wall time as a ratio to its bare-physics floor, per family.

    The floor: the same number of mujoco.mj_step calls on the kinematic model,
    on the same worker processes, measured right after each controller family.
    Prints JSON, then a one-line summary; takes minutes (--quick --reps 1: about one)."""
    from decentral.bench import protocol_floor, protocol_summary
    from decentral.experiments.execution import Execution

    _check_overrides(None, reps)
    Execution(workers=workers)  # --workers >= 0, one line if not
    bar = Progress(TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(),
                   TimeElapsedColumn(), console=err)  # fmt: skip
    task = bar.add_task("", total=None)

    def progress(event: dict) -> None:
        if not bar.live.is_started:
            bar.start()  # at the first event: every option is checked by then
        family = event["family"].removeprefix("decentral.")
        bar.update(task, description=f"{event['phase']} {family}".rstrip(),
                   total=event["total"], completed=event["done"])  # fmt: skip

    try:
        figures = protocol_floor(quick, reps, workers, _specs(controllers), progress=progress)
    finally:
        if bar.live.is_started:
            bar.stop()
    console.print_json(json.dumps(figures))
    _say(console, protocol_summary(figures))


@bench_app.command("regenerate")
def bench_regenerate(
    only: Annotated[
        list[str] | None, typer.Option(help="shipped results to make (default: every table)")
    ] = None,
    workers: Annotated[int, typer.Option(help="worker processes (0 = all cores)")] = 0,
    results: Annotated[Path, typer.Option(help="where the sweeps run (resumable)")] = Path(
        "results/regenerate"
    ),
    check: Annotated[
        bool, typer.Option(help="only check them against today's code (a seeded sample)")
    ] = False,
    sample: Annotated[int, typer.Option(help="with --check: episodes re-run per table")] = 1,
) -> None:
    """Make the shipped tables under docs/data again from today's code, or --check them.

    Each table's sweeps run (or resume) under --results, then the table, its episodes and
    its provenance (commit, inputs' fingerprint, wall time) are written; a source checkout
    only. Shipped results of plug-ins (checkpoints, study runs) are checked, and name the
    command that makes them again."""
    from decentral.errors import UnknownNameError
    from decentral.experiments import shipped
    from decentral.experiments.execution import Execution

    plugins = shipped.plugin_results()
    known = [*shipped.TABLES, *plugins]
    chosen = _names(only) or known
    for name in chosen:
        if name not in known:
            raise UnknownNameError("shipped result", name, known)
    Execution(workers=workers)  # --workers >= 0, one line if not
    if sample < 0:
        raise ConfigError(f"--sample must be >= 0 episodes per table, got {sample}")
    if not shipped.DATA_DIR.is_dir():
        raise ConfigError(
            f"{shipped.DATA_DIR} does not exist: the shipped results live in a source "
            "checkout (git clone, then pip install -e .)"
        )
    failed = False
    for name in chosen:
        if check or name in plugins:
            item = shipped.TABLES.get(name) or plugins[name]
            problems = (
                shipped.check_table(item, sample)
                if name in shipped.TABLES
                else item.check(sample, 0)
            )
            more = f"; {len(problems) - 3} more" if len(problems) > 3 else ""
            state = f"STALE ({'; '.join(problems[:3])}{more})" if problems else "ok"
            if problems and item.stale:
                state += f"; known: {item.stale}"
            _say(console, f"{name}: {state}; regenerate: {item.regenerate}")
            failed |= bool(problems) and not item.stale  # a declared one is reported, not failed
            continue
        table = shipped.TABLES[name]
        _say(err, f"{name}: {len(table.sweeps)} sweeps into {results / name}")

        def run(sweep: shipped.Sweep, out: Path) -> None:
            _sweep_with_progress(
                sweep.scenario, list(sweep.controllers), None, out, workers or 2,
                reps=sweep.repetitions, dynamics=sweep.dynamics,
            )  # fmt: skip

        seconds = shipped.regenerate_table(table, results / name, run)
        _say(console, f"{name}: wrote {table.path('.csv')} in {seconds:.0f} s")
    if failed:
        raise typer.Exit(1)


def _docs_script() -> Path:
    """``scripts/build_docs.sh`` of the source checkout this package was imported from, else
    (after a plain ``pip install .``) of the checkout holding the current folder; the first
    of those paths when neither has one."""
    here = Path(__file__).resolve().parents[2]
    for root in (here, Path.cwd(), *Path.cwd().parents):
        script = root / "scripts" / "build_docs.sh"
        try:
            project = (root / "pyproject.toml").read_text()
        except OSError:
            continue
        if 'name = "decentral"' in project and script.is_file():
            return script
    return here / "scripts" / "build_docs.sh"


@app.command()
def docs(
    out: Annotated[
        Path | None, typer.Option(help="HTML folder (default: docs/_build/html of the checkout)")
    ] = None,
    open_: Annotated[bool, typer.Option("--open", help="open index.html in a browser")] = False,
) -> None:
    """Build the documentation, executing every tutorial; print the path of index.html.

    Run it inside a source checkout (any install of the package will do), after
    pip install -r docs/requirements.txt; takes minutes."""
    import os
    import subprocess
    import webbrowser

    script = _docs_script()
    if not script.is_file():
        raise ConfigError(
            "decentral docs builds from a source checkout: run it inside a clone of the "
            "repository (pip install -r docs/requirements.txt there first)"
        )
    folder = (out or script.parents[1] / "docs" / "_build" / "html").resolve()
    env = {**os.environ, "PYTHON": sys.executable}
    done = subprocess.run(["bash", str(script), str(folder)], env=env, check=False)
    if done.returncode == 2:
        raise ConfigError(f"{script.name} found missing docs dependencies (see above)")
    if done.returncode != 0:
        raise DecentralError(f"the docs build failed (exit code {done.returncode}); see above")
    index = folder / "index.html"
    console.print(str(index))
    if open_:
        webbrowser.open(index.as_uri())


@app.command()
def export(
    kind: Annotated[str, typer.Argument(help="urdf | mjcf | a plug-in kind (onnx: POLICY FILE)")],
    args: Annotated[
        list[str], typer.Argument(metavar="[SOURCE] FILE", help="what to export (plug-ins), file")
    ],
) -> None:
    """Export the composed Husky + Panda model (urdf FILE, mjcf FILE), or what a plug-in
    of the decentral.exporters entry points exports (onnx POLICY FILE: a learned policy)."""
    from decentral.robot import export_mjcf, export_urdf

    writers = {"urdf": export_urdf, "mjcf": export_mjcf}
    plugins = {ep.name: ep for ep in _entry_points(EXPORT_GROUP) if ep.name not in writers}
    if kind not in writers and kind not in plugins:
        raise ConfigError(
            f"unknown export kind {kind!r}; accepted: {', '.join([*writers, *plugins])}"
        )
    usage = "FILE" if kind in writers else "SOURCE FILE"
    if len(args) != len(usage.split()):
        raise ConfigError(f"export {kind} takes {usage}, got {len(args)} argument(s)")
    if kind in plugins:
        message = plugins[kind].load()(args[0], Path(args[1]))
        console.print(message or f"wrote {args[1]}", markup=False, highlight=False, soft_wrap=True)
        return
    path = Path(args[0])
    try:
        writers[kind](path)
    except OSError as exc:
        raise ConfigError(f"cannot write {path}: {exc.strerror}") from None
    console.print(f"wrote {path}")


CLI_GROUP = "decentral.cli"
BENCHMARK_GROUP = "decentral.benchmarks"
EXPORT_GROUP = "decentral.exporters"


def _entry_points(group: str) -> list[EntryPoint]:
    return sorted(entry_points(group=group), key=lambda ep: ep.name)


def _warn(ep: EntryPoint, exc: BaseException) -> None:
    reason = " ".join(f"{type(exc).__name__}: {exc}".split())
    err.print(
        f"decentral: warning: plug-in {ep.name!r} ({ep.group} = {ep.value}) failed to load "
        f"and is left out: {reason}",
        markup=False,
        highlight=False,
        soft_wrap=True,
    )


def _benchmark_command(function: Callable[..., dict]) -> Callable[..., None]:
    """A ``bench`` command printing what ``function`` returns as JSON; same options, help."""

    @functools.wraps(function)
    def command(**options) -> None:
        console.print_json(json.dumps(function(**options)))

    return command


def load_plugins(root: typer.Typer = app, bench: typer.Typer = bench_app) -> None:
    """Add the commands of the ``decentral.cli`` and ``decentral.benchmarks`` entry points
    (see the module docstring); one that fails to load is left out with a warning."""
    for ep in _entry_points(CLI_GROUP):
        try:
            ep.load()(root)
        except Exception as exc:
            _warn(ep, exc)
    taken = {info.name for info in bench.registered_commands}
    for ep in _entry_points(BENCHMARK_GROUP):
        try:
            if ep.name in taken:
                raise ValueError(f"'bench {ep.name}' exists already")
            function = ep.load()
            if not callable(function):
                raise TypeError(f"{ep.value} is not a function")
            bench.command(ep.name)(_benchmark_command(function))
            taken.add(ep.name)
        except Exception as exc:
            _warn(ep, exc)


_plugins_loaded = False


def _load_plugins_once() -> None:
    global _plugins_loaded
    if not _plugins_loaded:
        _plugins_loaded = True
        load_plugins()


def _one_line_warning(message, category, filename, lineno, file=None, line=None) -> None:
    _say(err, "decentral: warning: " + " ".join(str(message).split()))


def _interrupt_line(exc: KeyboardInterrupt) -> str:
    """What Ctrl-C stopped: the counts of a sweep or training that knows them."""
    if getattr(exc, "kept", None) is not None:  # see decentral.errors.interrupted
        return str(exc)
    if _SWEPT:  # after the sweep, e.g. while its report is written
        return str(interrupted(_SWEPT["kept"], _SWEPT["todo"]))
    return "interrupted"


def _interrupt_of(exc: BaseException | None) -> KeyboardInterrupt | None:
    """The Ctrl-C behind ``exc``: typer turns one raised in a command into exit 130."""
    while exc is not None and not isinstance(exc, KeyboardInterrupt):
        exc = exc.__cause__ or exc.__context__
    return exc


def _interrupted(exc: KeyboardInterrupt) -> None:
    with contextlib.suppress(ValueError):  # only the main thread sets handlers
        signal.signal(signal.SIGINT, signal.SIG_IGN)  # a second Ctrl-C while leaving
    _say(err, f"decentral: {_interrupt_line(exc)}")
    sys.exit(130)


def main() -> None:
    global _DEBUG
    debug = _DEBUG = "--debug" in sys.argv
    if debug:
        sys.argv.remove("--debug")
    _SWEPT.clear()
    try:
        _load_plugins_once()
        with warnings.catch_warnings():
            warnings.showwarning = _one_line_warning
            app()
    except DecentralError as exc:
        if debug:
            raise
        err.print(f"decentral: error: {exc}", markup=False, highlight=False, soft_wrap=True)
        sys.exit(2 if isinstance(exc, ConfigError) else 1)
    except KeyboardInterrupt as exc:  # outside a command
        _interrupted(exc)
    except SystemExit as exc:
        interrupt = _interrupt_of(exc) if exc.code == 130 else None
        if interrupt is None:
            raise
        _interrupted(interrupt)


if __name__ == "__main__":
    main()
