"""``decentral report``: the report and table exports of a results folder."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from decentral.cli.root import app, console
from decentral.cli.tables import _print_summary
from decentral.errors import ConfigError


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
