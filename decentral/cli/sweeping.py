"""``decentral sweep`` and the progress bar every sweeping command runs under."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from decentral.cli.options import (
    _ADDRESS_HELP,
    _BACKEND_HELP,
    _CONTROLLERS_HELP,
    _RAY_PIP_HELP,
    _check_overrides,
    _names,
    _specs,
)
from decentral.cli.root import _SWEPT, _say, app, console, err
from decentral.cli.tables import _check_all_failed, _print_summary
from decentral.errors import ConfigError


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
    backend: Annotated[str, typer.Option(help=_BACKEND_HELP)] = "local",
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
